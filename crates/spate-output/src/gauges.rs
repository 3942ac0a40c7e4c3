//! Gauge time series as CSV: one row per sample time, `time` then four columns per gauge —
//! `NAME_depth` (m), `NAME_surface` (surface elevation b + d, m), `NAME_u`, `NAME_v` (m/s).
//! The gauge positions go to a sidecar file `STEM_positions.csv` (`name,x,y`).
//!
//! Rows are buffered; [`GaugeWriter::sync`] flushes and fsyncs them and must be called before
//! the solver saves a checkpoint, so that the row count (or time) stored in the checkpoint is
//! on disk. On resume ([`GaugeResume`]) rows written after the checkpoint are dropped, so a
//! resumed run ends with each sample exactly once. Interpolating the values at the gauge is
//! the caller's job (e.g. a Shepard sum); write [`crate::DRY_VALUE`] or 0 for a dry gauge as
//! you prefer — values are written in round-trip form, NaN explicitly.

use crate::atomic::write_atomic_bytes;
use crate::csv::read_complete_lines;
use crate::error::{io_err, OutputError, Result};
use crate::{check_name, parse_f64, push_f64};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A gauge: a named point where depth, surface and velocity are recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct Gauge {
    /// Name used in the column headers (no commas or spaces).
    pub name: String,
    /// x position, m.
    pub x: f64,
    /// y position, m (0 in 1-D).
    pub y: f64,
}

/// The values at one gauge at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaugeSample {
    /// Water depth d, m.
    pub depth: f64,
    /// Surface elevation b + d, m.
    pub surface: f64,
    /// Velocity x component, m/s.
    pub u: f64,
    /// Velocity y component, m/s (0 in 1-D).
    pub v: f64,
}

/// Where a gauge file continues when it is opened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GaugeResume {
    /// A fresh run: start a new file.
    Fresh,
    /// Keep exactly the first `n` rows (the count stored in the checkpoint).
    Rows(u64),
    /// Keep the rows with `time <= t` (the checkpoint's time).
    UpToTime(f64),
}

/// Appends gauge samples to a CSV file.
#[derive(Debug)]
pub struct GaugeWriter {
    path: PathBuf,
    out: BufWriter<File>,
    gauges: usize,
    rows: u64,
    last_time: Option<f64>,
}

fn header(gauges: &[Gauge]) -> String {
    let mut h = String::from("time");
    for g in gauges {
        for q in ["depth", "surface", "u", "v"] {
            h.push(',');
            h.push_str(&g.name);
            h.push('_');
            h.push_str(q);
        }
    }
    h
}

/// The sidecar file that lists the gauge positions for `path`.
pub fn positions_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "gauges".into());
    path.with_file_name(format!("{stem}_positions.csv"))
}

impl GaugeWriter {
    /// Opens the gauge file at `path` for `gauges`. With [`GaugeResume::Fresh`] the file is
    /// (re)created; otherwise the existing file must have the same header (same gauges) and
    /// enough rows, and rows past the resume point are cut off.
    pub fn open(path: impl AsRef<Path>, gauges: &[Gauge], resume: GaugeResume) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        if gauges.is_empty() {
            return Err(OutputError::Invalid(format!(
                "no gauges for {}",
                path.display()
            )));
        }
        for (k, g) in gauges.iter().enumerate() {
            check_name(&g.name)?;
            if gauges[..k].iter().any(|o| o.name == g.name) {
                return Err(OutputError::Invalid(format!(
                    "gauge name `{}` used twice",
                    g.name
                )));
            }
        }
        if let Some(dir) = path.parent() {
            if !dir.as_os_str().is_empty() {
                std::fs::create_dir_all(dir).map_err(io_err("cannot create directory", dir))?;
            }
        }
        let head = header(gauges);
        let mut kept: Vec<String> = Vec::new();
        if resume != GaugeResume::Fresh {
            let lines = if path.exists() {
                read_complete_lines(&path)?
            } else {
                Vec::new()
            };
            match lines.first() {
                Some(h) if *h == head => {}
                Some(h) => {
                    return Err(OutputError::Parse {
                        path: path.clone(),
                        line: 1,
                        message: format!("header `{h}` does not match the gauges (`{head}`)"),
                    })
                }
                None => {}
            }
            let rows: Vec<String> = lines
                .into_iter()
                .skip(1)
                .filter(|l| !l.is_empty())
                .collect();
            match resume {
                GaugeResume::Rows(n) => {
                    if (rows.len() as u64) < n {
                        return Err(OutputError::Missing {
                            path: path.clone(),
                            next: n,
                            found: rows.len() as u64,
                        });
                    }
                    kept = rows.into_iter().take(n as usize).collect();
                }
                GaugeResume::UpToTime(t) => {
                    for (k, r) in rows.into_iter().enumerate() {
                        let tt = r.split(',').next().and_then(parse_f64).ok_or_else(|| {
                            OutputError::Parse {
                                path: path.clone(),
                                line: k + 2,
                                message: format!("row does not start with a time: `{r}`"),
                            }
                        })?;
                        if tt <= t {
                            kept.push(r);
                        } else {
                            break;
                        }
                    }
                }
                GaugeResume::Fresh => {}
            }
        }
        let last_time = kept
            .last()
            .and_then(|r| r.split(',').next().and_then(parse_f64));
        let mut text = head;
        text.push('\n');
        for r in &kept {
            text.push_str(r);
            text.push('\n');
        }
        write_atomic_bytes(&path, text.as_bytes())?;
        let mut pos = String::from("name,x,y\n");
        for g in gauges {
            pos.push_str(&g.name);
            pos.push(',');
            push_f64(&mut pos, g.x);
            pos.push(',');
            push_f64(&mut pos, g.y);
            pos.push('\n');
        }
        write_atomic_bytes(&positions_path(&path), pos.as_bytes())?;
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(io_err("cannot open for appending", &path))?;
        Ok(GaugeWriter {
            path,
            out: BufWriter::new(file),
            gauges: gauges.len(),
            rows: kept.len() as u64,
            last_time,
        })
    }

    /// Rows written so far, including those kept on resume (store it in the checkpoint).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Appends one row: `samples` in the order of the gauges given to [`GaugeWriter::open`].
    /// Times must increase strictly.
    pub fn write(&mut self, time: f64, samples: &[GaugeSample]) -> Result<()> {
        if samples.len() != self.gauges {
            return Err(OutputError::Invalid(format!(
                "{} gauge samples for {} gauges ({})",
                samples.len(),
                self.gauges,
                self.path.display()
            )));
        }
        if !time.is_finite() || self.last_time.is_some_and(|l| time <= l) {
            return Err(OutputError::Invalid(format!(
                "gauge time {time} does not come after {:?} ({})",
                self.last_time,
                self.path.display()
            )));
        }
        let mut line = String::new();
        push_f64(&mut line, time);
        for s in samples {
            for v in [s.depth, s.surface, s.u, s.v] {
                line.push(',');
                push_f64(&mut line, v);
            }
        }
        line.push('\n');
        self.out
            .write_all(line.as_bytes())
            .map_err(io_err("cannot write", &self.path))?;
        self.rows += 1;
        self.last_time = Some(time);
        Ok(())
    }

    /// Flushes buffered rows and fsyncs the file. Call before saving a checkpoint.
    pub fn sync(&mut self) -> Result<()> {
        self.out
            .flush()
            .map_err(io_err("cannot write", &self.path))?;
        self.out
            .get_ref()
            .sync_data()
            .map_err(io_err("cannot fsync", &self.path))
    }
}

impl Drop for GaugeWriter {
    fn drop(&mut self) {
        let _ = self.out.flush();
    }
}

/// Gauge data read back from a file written by [`GaugeWriter`].
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeSeries {
    /// Gauge names in column order.
    pub names: Vec<String>,
    /// Sample times, s.
    pub times: Vec<f64>,
    /// `samples[k][g]`: gauge `g` at `times[k]`.
    pub samples: Vec<Vec<GaugeSample>>,
}

impl GaugeSeries {
    /// `(time, value)` points of gauge `g` for plotting; `pick` selects the quantity.
    pub fn series(&self, g: usize, pick: impl Fn(&GaugeSample) -> f64) -> Vec<(f64, f64)> {
        self.times
            .iter()
            .zip(&self.samples)
            .map(|(&t, s)| (t, pick(&s[g])))
            .collect()
    }
}

/// Reads a gauge CSV written by [`GaugeWriter`].
pub fn read_gauges(path: impl AsRef<Path>) -> Result<GaugeSeries> {
    let path = path.as_ref();
    let lines = read_complete_lines(path)?;
    let bad = |line: usize, message: String| OutputError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    let head = lines.first().ok_or_else(|| bad(1, "empty file".into()))?;
    let cols: Vec<&str> = head.split(',').collect();
    if cols.first() != Some(&"time") || (cols.len() - 1) % 4 != 0 {
        return Err(bad(1, format!("not a gauge header: `{head}`")));
    }
    let names: Vec<String> = cols[1..]
        .chunks(4)
        .map(|c| c[0].strip_suffix("_depth").unwrap_or(c[0]).to_string())
        .collect();
    let mut times = Vec::new();
    let mut samples = Vec::new();
    for (k, l) in lines.iter().enumerate().skip(1) {
        if l.is_empty() {
            continue;
        }
        let vals: Vec<f64> = l
            .split(',')
            .map(|f| parse_f64(f).ok_or_else(|| bad(k + 1, format!("`{f}` is not a number"))))
            .collect::<Result<_>>()?;
        if vals.len() != cols.len() {
            return Err(bad(
                k + 1,
                format!("{} fields, header has {}", vals.len(), cols.len()),
            ));
        }
        times.push(vals[0]);
        samples.push(
            vals[1..]
                .chunks(4)
                .map(|c| GaugeSample {
                    depth: c[0],
                    surface: c[1],
                    u: c[2],
                    v: c[3],
                })
                .collect(),
        );
    }
    Ok(GaugeSeries {
        names,
        times,
        samples,
    })
}
