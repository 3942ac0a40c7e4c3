//! ParaView output: one VTK XML UnstructuredGrid file (`.vtu`) per frame, particles as
//! `VTK_VERTEX` cells, plus a `.pvd` collection that lists the frames with their times so
//! ParaView plays them as a time series. Bottom (bed) particles go once into their own VTU.
//!
//! Data arrays are written, by default, as inline base64 binary (`format="binary"`, header
//! type `UInt64`, little-endian, uncompressed): exact `Float64` values in 10⅔ bytes each
//! (round-trip text takes up to 24), fast to parse for big runs, read by ParaView/VTK and
//! `meshio`.
//! ASCII (`format="ascii"`) is available for debugging ([`VtuEncoding::Ascii`]).
//!
//! Points are `(x, y, z)` with `y = 0` in 1-D and `z` taken from an optional column (none by
//! default, so `z = 0` as in SWE-SPHysics' PART2VTU; use ParaView's *Warp By Scalar* on
//! `elevation`, or set [`VtuOptions::z_column`] to `"elevation"` for a 3-D surface).
//! Point data: `velocity` (3 components, from `u` and `v`) and every other column as a scalar.

use crate::atomic::{ensure_dir, write_atomic, write_atomic_bytes};
use crate::csv::read_complete_lines;
use crate::error::{OutputError, Result};
use crate::{fmt_f64, parse_f64, push_f64, Frame};
use base64::engine::general_purpose::STANDARD as B64;
use base64::Engine;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// How VTU data arrays are encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VtuEncoding {
    /// Inline base64 of the raw little-endian bytes (default: exact and compact).
    #[default]
    Binary,
    /// Human-readable text, every float in round-trip form.
    Ascii,
}

/// Options for [`write_vtu`] and [`VtuSeries`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VtuOptions {
    /// Array encoding.
    pub encoding: VtuEncoding,
    /// Column used as the point's z coordinate (e.g. `"elevation"`); `None` puts points at
    /// z = 0. The column is still written as point data too.
    pub z_column: Option<String>,
}

/// Writes `frame` as a VTU file at `path` (atomically).
///
/// Needs an `x` column (and `y` when `frame.dim == 2`). `u`/`v` become the 3-component
/// `velocity` array (missing components are 0) instead of separate scalars; every other
/// column, `x`/`y` excepted, becomes a scalar point-data array of the same name.
pub fn write_vtu(path: impl AsRef<Path>, frame: &Frame, opts: &VtuOptions) -> Result<()> {
    let path = path.as_ref();
    frame.validate()?;
    let n = frame.len();
    let x = frame.require("x")?;
    let y = if frame.dim == 2 {
        Some(frame.require("y")?)
    } else {
        None
    };
    let z = match &opts.z_column {
        Some(name) => Some(frame.require(name)?),
        None => None,
    };
    let mut points = Vec::with_capacity(3 * n);
    for i in 0..n {
        points.push(x[i]);
        points.push(y.map_or(0.0, |c| c[i]));
        points.push(z.map_or(0.0, |c| c[i]));
    }
    let u = frame.column("u");
    let v = frame.column("v");
    let velocity = if u.is_some() || v.is_some() {
        let mut vel = Vec::with_capacity(3 * n);
        for i in 0..n {
            vel.push(u.map_or(0.0, |c| c[i]));
            vel.push(v.map_or(0.0, |c| c[i]));
            vel.push(0.0);
        }
        Some(vel)
    } else {
        None
    };
    let scalars: Vec<&crate::Column> = frame
        .columns
        .iter()
        .filter(|c| !matches!(c.name.as_str(), "x" | "y" | "u" | "v"))
        .collect();
    let enc = opts.encoding;
    write_atomic(path, |w| {
        writeln!(w, "<?xml version=\"1.0\"?>")?;
        writeln!(
            w,
            "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
        )?;
        writeln!(w, "  <UnstructuredGrid>")?;
        writeln!(
            w,
            "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">"
        )?;
        let mut attrs = String::new();
        if let Some(first) = scalars
            .iter()
            .find(|c| c.name == "depth")
            .or(scalars.first())
        {
            attrs.push_str(&format!(" Scalars=\"{}\"", first.name));
        }
        if velocity.is_some() {
            attrs.push_str(" Vectors=\"velocity\"");
        }
        writeln!(w, "      <PointData{attrs}>")?;
        if let Some(vel) = &velocity {
            f64_array(w, enc, "velocity", 3, vel)?;
        }
        for c in &scalars {
            f64_array(w, enc, &c.name, 1, &c.values)?;
        }
        writeln!(w, "      </PointData>")?;
        writeln!(w, "      <Points>")?;
        f64_array(w, enc, "Points", 3, &points)?;
        writeln!(w, "      </Points>")?;
        writeln!(w, "      <Cells>")?;
        let conn: Vec<i64> = (0..n as i64).collect();
        let offs: Vec<i64> = (1..=n as i64).collect();
        int_array(w, enc, "connectivity", "Int64", &conn, |x| {
            x.to_le_bytes().to_vec()
        })?;
        int_array(w, enc, "offsets", "Int64", &offs, |x| {
            x.to_le_bytes().to_vec()
        })?;
        let types = vec![1u8; n]; // VTK_VERTEX
        int_array(w, enc, "types", "UInt8", &types, |x| vec![*x])?;
        writeln!(w, "      </Cells>")?;
        writeln!(w, "    </Piece>")?;
        writeln!(w, "  </UnstructuredGrid>")?;
        writeln!(w, "</VTKFile>")?;
        Ok(())
    })
}

fn binary_payload(bytes: &[u8]) -> String {
    let mut raw = Vec::with_capacity(8 + bytes.len());
    raw.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    raw.extend_from_slice(bytes);
    B64.encode(raw)
}

fn f64_array<W: Write>(
    w: &mut W,
    enc: VtuEncoding,
    name: &str,
    ncomp: usize,
    vals: &[f64],
) -> std::io::Result<()> {
    let fmt = match enc {
        VtuEncoding::Binary => "binary",
        VtuEncoding::Ascii => "ascii",
    };
    if ncomp == 1 {
        writeln!(
            w,
            "        <DataArray type=\"Float64\" Name=\"{name}\" format=\"{fmt}\">"
        )?;
    } else {
        writeln!(
            w,
            "        <DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{ncomp}\" format=\"{fmt}\">"
        )?;
    }
    match enc {
        VtuEncoding::Binary => {
            let mut bytes = Vec::with_capacity(8 * vals.len());
            for v in vals {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
            writeln!(w, "{}", binary_payload(&bytes))?;
        }
        VtuEncoding::Ascii => {
            let mut line = String::new();
            for chunk in vals.chunks(ncomp.max(1) * 4) {
                line.clear();
                for (k, v) in chunk.iter().enumerate() {
                    if k > 0 {
                        line.push(' ');
                    }
                    push_f64(&mut line, *v);
                }
                writeln!(w, "{line}")?;
            }
        }
    }
    writeln!(w, "        </DataArray>")
}

fn int_array<W: Write, T: std::fmt::Display>(
    w: &mut W,
    enc: VtuEncoding,
    name: &str,
    ty: &str,
    vals: &[T],
    le: impl Fn(&T) -> Vec<u8>,
) -> std::io::Result<()> {
    let fmt = match enc {
        VtuEncoding::Binary => "binary",
        VtuEncoding::Ascii => "ascii",
    };
    writeln!(
        w,
        "        <DataArray type=\"{ty}\" Name=\"{name}\" format=\"{fmt}\">"
    )?;
    match enc {
        VtuEncoding::Binary => {
            let mut bytes = Vec::new();
            for v in vals {
                bytes.extend_from_slice(&le(v));
            }
            writeln!(w, "{}", binary_payload(&bytes))?;
        }
        VtuEncoding::Ascii => {
            for chunk in vals.chunks(16) {
                let s: Vec<String> = chunk.iter().map(|v| v.to_string()).collect();
                writeln!(w, "{}", s.join(" "))?;
            }
        }
    }
    writeln!(w, "        </DataArray>")
}

/// A ParaView time series: `DIR/NAME_000012.vtu` per frame and `DIR/NAME.pvd` listing them.
///
/// The PVD is rewritten atomically after each frame file is in place, so it only ever lists
/// complete frames. Like [`crate::FrameWriter`] it resumes at a frame number given by the
/// caller, dropping entries (and files) a crashed attempt wrote past the checkpoint.
#[derive(Debug)]
pub struct VtuSeries {
    dir: PathBuf,
    name: String,
    opts: VtuOptions,
    entries: Vec<(f64, String)>,
}

impl VtuSeries {
    /// Opens the series `NAME` in `dir` so that the next frame gets number `next_frame`
    /// (0 = fresh run, replacing an old series). Errors with [`OutputError::Missing`] when
    /// the PVD on disk lists fewer than `next_frame` frames.
    pub fn open(
        dir: impl AsRef<Path>,
        name: &str,
        next_frame: u64,
        opts: VtuOptions,
    ) -> Result<Self> {
        crate::check_name(name)?;
        let dir = dir.as_ref().to_path_buf();
        ensure_dir(&dir)?;
        let pvd = dir.join(format!("{name}.pvd"));
        let old = if pvd.exists() {
            read_pvd(&pvd)?
        } else {
            Vec::new()
        };
        if (old.len() as u64) < next_frame {
            return Err(OutputError::Missing {
                path: pvd,
                next: next_frame,
                found: old.len() as u64,
            });
        }
        let mut entries = Vec::new();
        for (k, e) in old.into_iter().enumerate() {
            if (k as u64) < next_frame {
                entries.push(e);
            } else if !e.1.contains('/') && e.1.ends_with(".vtu") {
                let _ = fs::remove_file(dir.join(&e.1));
            }
        }
        let s = VtuSeries {
            dir,
            name: name.to_string(),
            opts,
            entries,
        };
        s.write_pvd()?;
        Ok(s)
    }

    /// The number the next frame will get.
    pub fn next_frame(&self) -> u64 {
        self.entries.len() as u64
    }

    /// Path of the PVD collection file.
    pub fn pvd_path(&self) -> PathBuf {
        self.dir.join(format!("{}.pvd", self.name))
    }

    /// Writes `frame` as the next VTU and adds it to the PVD; returns the VTU path.
    /// Times must increase strictly.
    pub fn write(&mut self, frame: &Frame) -> Result<PathBuf> {
        if let Some((last, _)) = self.entries.last() {
            if frame.time <= *last {
                return Err(OutputError::Invalid(format!(
                    "VTU frame at t = {} does not come after the previous one at t = {} ({})",
                    frame.time,
                    last,
                    self.pvd_path().display()
                )));
            }
        }
        let file = format!("{}_{:06}.vtu", self.name, self.entries.len());
        let path = self.dir.join(&file);
        write_vtu(&path, frame, &self.opts)?;
        self.entries.push((frame.time, file));
        if let Err(e) = self.write_pvd() {
            self.entries.pop();
            return Err(e);
        }
        Ok(path)
    }

    /// Writes a frame that does not change in time (the bottom particles) as
    /// `DIR/FILE_NAME` (e.g. `"bottom.vtu"`), outside the time series.
    pub fn write_static(&self, file_name: &str, frame: &Frame) -> Result<PathBuf> {
        let path = self.dir.join(file_name);
        write_vtu(&path, frame, &self.opts)?;
        Ok(path)
    }

    fn write_pvd(&self) -> Result<()> {
        let mut s = String::new();
        s.push_str("<?xml version=\"1.0\"?>\n");
        s.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
        s.push_str("  <Collection>\n");
        for (t, file) in &self.entries {
            s.push_str(&format!(
                "    <DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
                fmt_f64(*t),
                file
            ));
        }
        s.push_str("  </Collection>\n");
        s.push_str("</VTKFile>\n");
        write_atomic_bytes(&self.pvd_path(), s.as_bytes())
    }
}

/// Reads the `(timestep, file)` entries of a PVD written by [`VtuSeries`], in order.
pub fn read_pvd(path: impl AsRef<Path>) -> Result<Vec<(f64, String)>> {
    let path = path.as_ref();
    let mut out = Vec::new();
    for (k, line) in read_complete_lines(path)?.iter().enumerate() {
        if !line.contains("<DataSet") {
            continue;
        }
        let bad = |m: String| OutputError::Parse {
            path: path.to_path_buf(),
            line: k + 1,
            message: m,
        };
        let t = attr(line, "timestep").ok_or_else(|| bad("DataSet without timestep".into()))?;
        let t = parse_f64(t).ok_or_else(|| bad(format!("timestep `{t}` is not a number")))?;
        let f = attr(line, "file").ok_or_else(|| bad("DataSet without file".into()))?;
        out.push((t, f.to_string()));
    }
    Ok(out)
}

fn attr<'a>(line: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = line.find(&key)? + key.len();
    let end = line[start..].find('"')? + start;
    Some(&line[start..end])
}
