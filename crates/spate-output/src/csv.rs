//! CSV frames: `DIR/frames.csv` (an index with header `frame,time,path`) plus one CSV file per
//! output time (`frame_000012.csv`) whose header names its columns.
//!
//! Floats are written with [`crate::fmt_f64`], so every value reads back to the same bits.
//! The index is appended (and fsynced) one row per frame *after* the frame file has been
//! written atomically, so after a crash every listed frame is complete; [`FrameWriter::open`]
//! with the checkpoint's frame count drops rows a crashed attempt wrote past the checkpoint.

use crate::atomic::{ensure_dir, write_atomic, write_atomic_bytes};
use crate::error::{io_err, OutputError, Result};
use crate::{parse_f64, push_f64, Column, Frame};
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// File name of the frame index inside an output directory.
pub const INDEX_FILE: &str = "frames.csv";
/// Header line of the frame index.
pub const INDEX_HEADER: &str = "frame,time,path";

/// File name used for frame number `frame` (`frame_000012.csv`; more digits past 999999).
pub fn frame_file_name(frame: u64) -> String {
    format!("frame_{frame:06}.csv")
}

/// One row of `frames.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexEntry {
    /// Frame number, 0-based and consecutive.
    pub frame: u64,
    /// Simulation time of the frame, seconds.
    pub time: f64,
    /// Path of the frame file relative to the output directory.
    pub path: String,
}

/// Writes a series of CSV frames into one directory, resumably.
#[derive(Debug)]
pub struct FrameWriter {
    dir: PathBuf,
    index_path: PathBuf,
    index: File,
    next: u64,
    last_time: Option<f64>,
}

impl FrameWriter {
    /// Opens (creating if needed) the output directory `dir` so that the next frame written
    /// gets number `next_frame`.
    ///
    /// * `next_frame == 0`: a fresh run; any existing index is replaced by an empty one.
    /// * `next_frame == N > 0`: a resumed run whose checkpoint had written frames `0..N`.
    ///   The index must list at least those (else [`OutputError::Missing`]); rows `≥ N` that a
    ///   crashed attempt wrote after the checkpoint are removed together with their files.
    pub fn open(dir: impl AsRef<Path>, next_frame: u64) -> Result<Self> {
        let dir = dir.as_ref().to_path_buf();
        ensure_dir(&dir)?;
        let index_path = dir.join(INDEX_FILE);
        let mut kept = Vec::new();
        if next_frame > 0 {
            let entries = if index_path.exists() {
                read_index_file(&index_path)?
            } else {
                Vec::new()
            };
            let found = entries.iter().take_while(|e| e.frame < next_frame).count() as u64;
            if found < next_frame {
                return Err(OutputError::Missing {
                    path: index_path,
                    next: next_frame,
                    found,
                });
            }
            for e in entries {
                if e.frame < next_frame {
                    kept.push(e);
                } else {
                    remove_stale(&dir, &e.path);
                }
            }
        } else if index_path.exists() {
            // A fresh run over an old directory: drop the old frames it lists.
            if let Ok(entries) = read_index_file(&index_path) {
                for e in entries {
                    remove_stale(&dir, &e.path);
                }
            }
        }
        let mut text = String::from(INDEX_HEADER);
        text.push('\n');
        for e in &kept {
            push_index_row(&mut text, e);
        }
        write_atomic_bytes(&index_path, text.as_bytes())?;
        let index = OpenOptions::new()
            .append(true)
            .open(&index_path)
            .map_err(io_err("cannot open for appending", &index_path))?;
        Ok(FrameWriter {
            dir,
            index_path,
            index,
            next: next_frame,
            last_time: kept.last().map(|e| e.time),
        })
    }

    /// The number the next frame will get (= frames written so far, including those before
    /// a resume). Store this in the checkpoint to resume later.
    pub fn next_frame(&self) -> u64 {
        self.next
    }

    /// The output directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Writes `frame` as the next frame file (atomically), then appends and fsyncs its index
    /// row. Times must increase strictly from frame to frame (a repeated time means a frame
    /// would be written twice).
    pub fn write(&mut self, frame: &Frame) -> Result<IndexEntry> {
        frame.validate()?;
        if let Some(last) = self.last_time {
            if frame.time <= last {
                return Err(OutputError::Invalid(format!(
                    "frame {} at t = {} does not come after the previous frame at t = {} ({})",
                    self.next,
                    frame.time,
                    last,
                    self.index_path.display()
                )));
            }
        }
        let name = frame_file_name(self.next);
        let path = self.dir.join(&name);
        write_frame_csv(&path, frame)?;
        let entry = IndexEntry {
            frame: self.next,
            time: frame.time,
            path: name,
        };
        let mut row = String::new();
        push_index_row(&mut row, &entry);
        self.index
            .write_all(row.as_bytes())
            .map_err(io_err("cannot append to", &self.index_path))?;
        self.index
            .sync_data()
            .map_err(io_err("cannot fsync", &self.index_path))?;
        self.next += 1;
        self.last_time = Some(frame.time);
        Ok(entry)
    }
}

/// Removes a stale frame file listed in an index, if it is a plain file name in `dir`.
fn remove_stale(dir: &Path, rel: &str) {
    if !rel.is_empty() && !rel.contains('/') && !rel.contains('\\') && rel != INDEX_FILE {
        let _ = fs::remove_file(dir.join(rel));
    }
}

fn push_index_row(out: &mut String, e: &IndexEntry) {
    out.push_str(&e.frame.to_string());
    out.push(',');
    push_f64(out, e.time);
    out.push(',');
    out.push_str(&e.path);
    out.push('\n');
}

/// Writes one frame as CSV to `path` (atomically): a header naming the columns, then one
/// row per particle. Independent of any index; [`FrameWriter::write`] uses it.
pub fn write_frame_csv(path: &Path, frame: &Frame) -> Result<()> {
    frame.validate()?;
    let n = frame.len();
    write_atomic(path, |w| {
        let header: Vec<&str> = frame.column_names();
        writeln!(w, "{}", header.join(","))?;
        let mut line = String::with_capacity(32 * frame.columns.len());
        for i in 0..n {
            line.clear();
            for (k, c) in frame.columns.iter().enumerate() {
                if k > 0 {
                    line.push(',');
                }
                push_f64(&mut line, c.values[i]);
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        Ok(())
    })
}

/// Reads the complete lines of a text file. A last line without a terminating newline is
/// the trace of a write interrupted by a crash and is dropped.
pub(crate) fn read_complete_lines(path: &Path) -> Result<Vec<String>> {
    let text = fs::read_to_string(path).map_err(io_err("cannot read", path))?;
    let mut lines: Vec<String> = text
        .split('\n')
        .map(|l| l.trim_end_matches('\r').to_string())
        .collect();
    // After the final '\n' split yields an empty string; without a final '\n' the last piece
    // is a torn line. Either way the last piece is dropped.
    lines.pop();
    Ok(lines)
}

fn read_index_file(path: &Path) -> Result<Vec<IndexEntry>> {
    let lines = read_complete_lines(path)?;
    let bad = |line: usize, message: String| OutputError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    match lines.first() {
        Some(h) if h == INDEX_HEADER => {}
        Some(h) => {
            return Err(bad(
                1,
                format!("expected header `{INDEX_HEADER}`, found `{h}`"),
            ))
        }
        None => {
            return Err(bad(
                1,
                format!("empty file, expected header `{INDEX_HEADER}`"),
            ))
        }
    }
    let mut out: Vec<IndexEntry> = Vec::new();
    for (k, line) in lines.iter().enumerate().skip(1) {
        if line.is_empty() {
            continue;
        }
        let mut it = line.splitn(3, ',');
        let (f, t, p) = match (it.next(), it.next(), it.next()) {
            (Some(f), Some(t), Some(p)) => (f, t, p),
            _ => {
                return Err(bad(
                    k + 1,
                    format!("expected `frame,time,path`, found `{line}`"),
                ))
            }
        };
        let frame: u64 = f.trim().parse().map_err(|_| {
            bad(
                k + 1,
                format!("frame number `{f}` is not a non-negative integer"),
            )
        })?;
        let time = parse_f64(t).ok_or_else(|| bad(k + 1, format!("time `{t}` is not a number")))?;
        let expected = out.len() as u64;
        if frame != expected {
            return Err(bad(
                k + 1,
                format!("frame numbers must run 0, 1, 2, …: expected {expected}, found {frame}"),
            ));
        }
        out.push(IndexEntry {
            frame,
            time,
            path: p.to_string(),
        });
    }
    Ok(out)
}

/// Reads `DIR/frames.csv`: one entry per frame, in order.
pub fn read_index(dir: impl AsRef<Path>) -> Result<Vec<IndexEntry>> {
    read_index_file(&dir.as_ref().join(INDEX_FILE))
}

/// Reads the columns of one frame CSV file (header + rows).
pub fn read_columns(path: impl AsRef<Path>) -> Result<Vec<Column>> {
    let path = path.as_ref();
    let text = fs::read_to_string(path).map_err(io_err("cannot read", path))?;
    let bad = |line: usize, message: String| OutputError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut lines = text.lines();
    let header = lines
        .next()
        .ok_or_else(|| bad(1, "empty file, expected a header".into()))?;
    let mut cols: Vec<Column> = header
        .split(',')
        .map(|n| Column::new(n.trim(), Vec::new()))
        .collect();
    for (k, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let mut count = 0;
        for (c, field) in line.split(',').enumerate() {
            let col = cols.get_mut(c).ok_or_else(|| {
                bad(
                    k + 2,
                    format!(
                        "more fields than the {} header columns",
                        header.split(',').count()
                    ),
                )
            })?;
            let v = parse_f64(field).ok_or_else(|| {
                bad(
                    k + 2,
                    format!(
                        "field {} (`{}`) is not a number: `{field}`",
                        c + 1,
                        col.name
                    ),
                )
            })?;
            col.values.push(v);
            count += 1;
        }
        if count != cols.len() {
            return Err(bad(
                k + 2,
                format!("{count} fields, header has {}", cols.len()),
            ));
        }
    }
    Ok(cols)
}

/// Reads one frame file back into a [`Frame`]. The time comes from the `frames.csv` of the
/// file's directory (the frame file itself holds only columns); `dim` is 2 when there is a
/// `y` column, else 1.
pub fn read_frame(path: impl AsRef<Path>) -> Result<Frame> {
    let path = path.as_ref();
    let columns = read_columns(path)?;
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let index = read_index(dir)?;
    let entry = index
        .iter()
        .find(|e| e.path == name)
        .ok_or_else(|| OutputError::Parse {
            path: dir.join(INDEX_FILE),
            line: 0,
            message: format!("frame file `{name}` is not listed, so its time is unknown"),
        })?;
    let dim = if columns.iter().any(|c| c.name == "y") {
        2
    } else {
        1
    };
    Ok(Frame {
        dim,
        time: entry.time,
        columns,
    })
}
