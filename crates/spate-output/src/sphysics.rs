//! SWE-SPHysics compatibility: `PART_nnnn` particle files, the `DT` file and `GRD_[duv]nnnn`
//! grid names, so the MATLAB post-processing written for the original code reads Spate runs.
//!
//! * 2-D `PART_nnnn`: one line per particle, `x y u v (d+b) A h flag` in Fortran format
//!   `(7e16.8,i8)` — exactly as the reference `poute` writes them (A = m/ρ, the area).
//! * 1-D `PART_nnnn`: `x u ρ (d+b) A` in `(5e16.8)`, the 1-D `IPART` layout of the guide
//!   (§3.2.1.3, "xp up rhop dw areap"; ρ = ρw·d is the SWE-SPH density).
//! * `DT`: one line `t Δt` per PART file (file k ↔ line k), floats in round-trip form.
//! * Numbering starts at `PART_0001` like the reference (4 digits; more past 9999).
//!
//! Resumable like [`crate::FrameWriter`]: [`PartWriter::open`] takes the number of PART files
//! already written at the checkpoint and trims `DT` and stale PART files past it.

use crate::atomic::{ensure_dir, write_atomic, write_atomic_bytes};
use crate::csv::read_complete_lines;
use crate::error::{io_err, OutputError, Result};
use crate::{push_f64, Frame};
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Formats `x` like Fortran's `Ew.d` edit descriptor (as gfortran does): right-justified in
/// `w` characters, `0.` then `d` digits, then `E±ee` — or `±eee` without the `E` when the
/// exponent has three digits. E.g. `fortran_e(12.345678, 16, 8)` is `"  0.12345678E+02"`.
/// Zero is `0.00000000E+00` (negative zero keeps its sign), NaN is `NaN` and infinities are
/// `Infinity`/`-Infinity`; a value that does not fit prints `w` asterisks, as Fortran does.
pub fn fortran_e(x: f64, w: usize, d: usize) -> String {
    let body = if x.is_nan() {
        "NaN".to_string()
    } else if x.is_infinite() {
        if x > 0.0 { "Infinity" } else { "-Infinity" }.to_string()
    } else {
        let sign = if x.is_sign_negative() { "-" } else { "" };
        let (digits, exp) = if x == 0.0 {
            ("0".repeat(d), 0i32)
        } else {
            // Round to d significant digits in decimal: "d.ddddddde±x".
            let s = format!("{:.*e}", d.saturating_sub(1), x.abs());
            let (mant, e) = s.split_once('e').unwrap_or((s.as_str(), "0"));
            let e: i32 = e.parse().unwrap_or(0);
            (mant.replace('.', ""), e + 1)
        };
        let exp_txt = if exp.abs() <= 99 {
            format!("E{}{:02}", if exp < 0 { '-' } else { '+' }, exp.abs())
        } else {
            format!("{}{:03}", if exp < 0 { '-' } else { '+' }, exp.abs())
        };
        let full = format!("{sign}0.{digits}{exp_txt}");
        if full.len() <= w {
            full
        } else {
            // Fortran drops the optional leading zero before giving up.
            let short = format!("{sign}.{digits}{exp_txt}");
            if short.len() <= w {
                short
            } else {
                "*".repeat(w)
            }
        }
    };
    if body.len() > w {
        "*".repeat(w)
    } else {
        format!("{body:>w$}")
    }
}

/// `fortran_e(x, 16, 8)`: the `e16.8` edit descriptor of the PART files.
pub fn e16_8(x: f64) -> String {
    fortran_e(x, 16, 8)
}

/// Name of the k-th (1-based) PART file: `PART_0001` … `PART_9999`, then `PART_10000` ….
pub fn part_file_name(k: u64) -> String {
    format!("PART_{k:04}")
}

/// Name of the k-th (1-based) grid file of `kind` `'d'`, `'u'` or `'v'`: `GRD_d0001`.
pub fn grd_file_name(kind: char, k: u64) -> String {
    format!("GRD_{kind}{k:04}")
}

/// Writes the three reference grid files `GRD_dNNNN`, `GRD_uNNNN`, `GRD_vNNNN` (number `k`,
/// 1-based like the PART files) into `dir` as Surfer DSAA text grids.
pub fn write_grd_set(
    dir: impl AsRef<Path>,
    k: u64,
    depth: &crate::Grid2,
    u: &crate::Grid2,
    v: &crate::Grid2,
) -> Result<[PathBuf; 3]> {
    let dir = dir.as_ref();
    ensure_dir(dir)?;
    let paths = [
        dir.join(grd_file_name('d', k)),
        dir.join(grd_file_name('u', k)),
        dir.join(grd_file_name('v', k)),
    ];
    for (p, g) in paths.iter().zip([depth, u, v]) {
        crate::write_dsaa(p, g)?;
    }
    Ok(paths)
}

/// Options for PART files.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PartOptions {
    /// Water density ρw (kg/m³), used when the frame has no `area`/`volume` (A = m/(ρw d))
    /// or, in 1-D, no `rho` column (ρ = ρw d).
    pub rho_w: f64,
}

impl Default for PartOptions {
    /// ρw = 1000 kg/m³ as in the reference code.
    fn default() -> Self {
        PartOptions { rho_w: 1000.0 }
    }
}

/// Writes one PART file at `path` (atomically) from a frame.
///
/// Columns used: `x`, `u`, `depth`, optional `elevation` (b, default 0); in 2-D also `y`,
/// `v`, `h` and optional `flag` (default 1); the area A from `area` or `volume`, else
/// `mass/(ρw·depth)` (0 where the depth is 0); in 1-D ρ from `rho`, else `ρw·depth`.
pub fn write_part(path: impl AsRef<Path>, frame: &Frame, opts: &PartOptions) -> Result<()> {
    let path = path.as_ref();
    frame.validate()?;
    let n = frame.len();
    let x = frame.require("x")?;
    let u = frame.require("u")?;
    let d = frame.require("depth")?;
    let b = frame.column("elevation");
    let area: Vec<f64> = match frame.column("area").or(frame.column("volume")) {
        Some(a) => a.to_vec(),
        None => {
            let m = frame.require("mass").map_err(|_| {
                OutputError::Invalid(format!(
                    "PART file {} needs an `area`, `volume` or `mass` column for A",
                    path.display()
                ))
            })?;
            (0..n)
                .map(|i| {
                    if d[i] > 0.0 {
                        m[i] / (opts.rho_w * d[i])
                    } else {
                        0.0
                    }
                })
                .collect()
        }
    };
    let eta = |i: usize| d[i] + b.map_or(0.0, |b| b[i]);
    if frame.dim == 2 {
        let y = frame.require("y")?;
        let v = frame.require("v")?;
        let h = frame.require("h")?;
        let flag = frame.column("flag");
        write_atomic(path, |w| {
            let mut line = String::with_capacity(7 * 16 + 9);
            for i in 0..n {
                line.clear();
                for val in [x[i], y[i], u[i], v[i], eta(i), area[i], h[i]] {
                    line.push_str(&e16_8(val));
                }
                let f = flag.map_or(1, |f| f[i] as i64);
                line.push_str(&format!("{f:>8}\n"));
                w.write_all(line.as_bytes())?;
            }
            Ok(())
        })
    } else {
        let rho: Vec<f64> = match frame.column("rho") {
            Some(r) => r.to_vec(),
            None => d.iter().map(|d| opts.rho_w * d).collect(),
        };
        write_atomic(path, |w| {
            let mut line = String::with_capacity(5 * 16 + 1);
            for i in 0..n {
                line.clear();
                for val in [x[i], u[i], rho[i], eta(i), area[i]] {
                    line.push_str(&e16_8(val));
                }
                line.push('\n');
                w.write_all(line.as_bytes())?;
            }
            Ok(())
        })
    }
}

/// Writes the `PART_nnnn` series and the `DT` file of one run directory, resumably.
#[derive(Debug)]
pub struct PartWriter {
    dir: PathBuf,
    dt_path: PathBuf,
    dt: File,
    written: u64,
    opts: PartOptions,
}

impl PartWriter {
    /// Opens `dir` for a run that has already written `written` PART files (0 = fresh run,
    /// which replaces an old `DT`). `DT` must hold at least `written` lines, else
    /// [`OutputError::Missing`]; lines and PART files past `written` are removed.
    pub fn open(dir: impl AsRef<Path>, written: u64, opts: PartOptions) -> Result<Self> {
        let dir = dir.as_ref().to_path_buf();
        ensure_dir(&dir)?;
        let dt_path = dir.join("DT");
        let lines: Vec<String> = if written > 0 && dt_path.exists() {
            read_complete_lines(&dt_path)?
                .into_iter()
                .filter(|l| !l.trim().is_empty())
                .collect()
        } else {
            Vec::new()
        };
        if (lines.len() as u64) < written {
            return Err(OutputError::Missing {
                path: dt_path,
                next: written,
                found: lines.len() as u64,
            });
        }
        let mut k = written + 1;
        while dir.join(part_file_name(k)).exists() {
            let _ = fs::remove_file(dir.join(part_file_name(k)));
            k += 1;
        }
        let mut text = String::new();
        for l in lines.iter().take(written as usize) {
            text.push_str(l);
            text.push('\n');
        }
        write_atomic_bytes(&dt_path, text.as_bytes())?;
        let dt = OpenOptions::new()
            .append(true)
            .open(&dt_path)
            .map_err(io_err("cannot open for appending", &dt_path))?;
        Ok(PartWriter {
            dir,
            dt_path,
            dt,
            written,
            opts,
        })
    }

    /// Number of PART files written so far (store it in the checkpoint).
    pub fn written(&self) -> u64 {
        self.written
    }

    /// Writes the next `PART_nnnn` from `frame` and appends `t dt` to `DT` (fsynced);
    /// `dt` is the time step the solver will take next, as in the reference. Returns the path.
    pub fn write(&mut self, frame: &Frame, dt: f64) -> Result<PathBuf> {
        let path = self.dir.join(part_file_name(self.written + 1));
        write_part(&path, frame, &self.opts)?;
        let mut line = String::new();
        push_f64(&mut line, frame.time);
        line.push(' ');
        push_f64(&mut line, dt);
        line.push('\n');
        self.dt
            .write_all(line.as_bytes())
            .map_err(io_err("cannot append to", &self.dt_path))?;
        self.dt
            .sync_data()
            .map_err(io_err("cannot fsync", &self.dt_path))?;
        self.written += 1;
        Ok(path)
    }
}
