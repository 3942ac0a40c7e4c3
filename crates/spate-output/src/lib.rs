//! # spate-output — writers for Spate's results
//!
//! This crate turns neutral, solver-agnostic data ([`Frame`], [`Grid2`], gauge samples) into
//! the files flood modellers open: CSV frames that read back to the same bits, ParaView
//! VTU/PVD series, Surfer DSAA grids, SWE-SPHysics `PART_nnnn`/`DT` files for the existing
//! MATLAB post-processing, gauge time series, and PNG plots. It deliberately knows nothing of
//! the solver: the caller copies the particle fields it wants written into a [`Frame`].
//!
//! Every writer that produces a series (CSV frames, VTU/PVD, PART/DT, gauges) can *resume*:
//! the caller says how many entries were written before the checkpoint it restarted from, and
//! the writer drops anything a crashed attempt wrote past that point, so a resumed run ends with
//! no entry missing or written twice. Files are replaced atomically (temp file + fsync +
//! rename), and every I/O error names the file. See `docs/output.md` for the formats.

#![warn(missing_docs)]

mod atomic;
pub mod csv;
pub mod error;
pub mod gauges;
pub mod grid;
pub mod plot;
pub mod sphysics;
pub mod vtk;

pub use csv::{read_columns, read_frame, read_index, write_frame_csv, FrameWriter, IndexEntry};
pub use error::{OutputError, Result};
pub use gauges::{read_gauges, Gauge, GaugeResume, GaugeSample, GaugeSeries, GaugeWriter};
pub use grid::{read_dsaa, shepard_grid, write_dsaa, GridSpec, ShepardInput, DRY_VALUE};
pub use sphysics::{e16_8, fortran_e, write_grd_set, write_part, PartOptions, PartWriter};
pub use vtk::{read_pvd, write_vtu, VtuEncoding, VtuOptions, VtuSeries};

/// One named per-particle field (a column of a frame file).
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Column name, e.g. `"x"`, `"depth"`. Must be non-empty and free of commas, quotes,
    /// whitespace and control characters (it becomes a CSV header field and a VTK array name).
    pub name: String,
    /// One value per particle.
    pub values: Vec<f64>,
}

impl Column {
    /// Makes a column from a name and its values.
    pub fn new(name: impl Into<String>, values: Vec<f64>) -> Self {
        Column {
            name: name.into(),
            values,
        }
    }
}

/// A snapshot of particle data at one output time, in solver-neutral form.
///
/// By convention positions are in columns `x` (and `y` in 2-D), velocities in `u` (and `v`);
/// the frame writers in this crate recognise those names (for VTK points and vectors) and
/// write any other column as a plain scalar field.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Spatial dimension, 1 or 2.
    pub dim: usize,
    /// Simulation time of the snapshot, seconds.
    pub time: f64,
    /// The fields, all of the same length.
    pub columns: Vec<Column>,
}

impl Frame {
    /// An empty frame of dimension `dim` at `time`.
    pub fn new(dim: usize, time: f64) -> Self {
        Frame {
            dim,
            time,
            columns: Vec::new(),
        }
    }

    /// Adds a column (builder style).
    pub fn with(mut self, name: impl Into<String>, values: Vec<f64>) -> Self {
        self.columns.push(Column::new(name, values));
        self
    }

    /// Adds a column.
    pub fn push(&mut self, name: impl Into<String>, values: Vec<f64>) {
        self.columns.push(Column::new(name, values));
    }

    /// The values of the column called `name`, if any.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.values.as_slice())
    }

    /// Like [`Frame::column`] but an [`OutputError::Invalid`] naming the missing column.
    pub fn require(&self, name: &str) -> Result<&[f64]> {
        self.column(name).ok_or_else(|| {
            OutputError::Invalid(format!(
                "frame has no column `{name}` (columns: {})",
                self.column_names().join(",")
            ))
        })
    }

    /// The column names in order.
    pub fn column_names(&self) -> Vec<&str> {
        self.columns.iter().map(|c| c.name.as_str()).collect()
    }

    /// Number of particles (rows); 0 for a frame without columns.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, |c| c.values.len())
    }

    /// True when the frame has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Checks what every writer relies on: `dim` is 1 or 2, the time is finite, column names
    /// are valid and unique, and all columns have the same length.
    pub fn validate(&self) -> Result<()> {
        if self.dim != 1 && self.dim != 2 {
            return Err(OutputError::Invalid(format!(
                "frame dim must be 1 or 2, got {}",
                self.dim
            )));
        }
        if !self.time.is_finite() {
            return Err(OutputError::Invalid(format!(
                "frame time must be finite, got {}",
                self.time
            )));
        }
        let n = self.len();
        for (k, c) in self.columns.iter().enumerate() {
            check_name(&c.name)?;
            if self.columns[..k].iter().any(|o| o.name == c.name) {
                return Err(OutputError::Invalid(format!(
                    "column `{}` appears twice",
                    c.name
                )));
            }
            if c.values.len() != n {
                return Err(OutputError::Invalid(format!(
                    "column `{}` has {} values but column `{}` has {}",
                    c.name,
                    c.values.len(),
                    self.columns[0].name,
                    n
                )));
            }
        }
        Ok(())
    }
}

/// Validates a column or gauge name for use as a CSV header field / VTK array name.
pub(crate) fn check_name(name: &str) -> Result<()> {
    if name.is_empty()
        || name.chars().any(|ch| {
            ch == ','
                || ch == '"'
                || ch == '<'
                || ch == '>'
                || ch == '&'
                || ch.is_whitespace()
                || ch.is_control()
        })
    {
        return Err(OutputError::Invalid(format!(
            "name {name:?} is empty or contains a comma, quote, <, >, &, whitespace or control character"
        )));
    }
    Ok(())
}

/// Values on a regular 2-D grid of nodes, e.g. depth interpolated for a Surfer file.
///
/// Node `(i, j)` (0-based) sits at `(x0 + i·dx, y0 + j·dy)`; `values[j * nx + i]` holds its
/// value, so rows run from the lowest `y` upwards and `x` varies fastest — the order Surfer
/// DSAA files use. Nodes without data (dry) hold [`DRY_VALUE`] (−9999).
#[derive(Debug, Clone, PartialEq)]
pub struct Grid2 {
    /// x of the first node (column 0), m.
    pub x0: f64,
    /// y of the first node (row 0), m.
    pub y0: f64,
    /// Node spacing in x, m (> 0).
    pub dx: f64,
    /// Node spacing in y, m (> 0; any positive value when `ny == 1`).
    pub dy: f64,
    /// Number of nodes in x.
    pub nx: usize,
    /// Number of nodes in y.
    pub ny: usize,
    /// `nx * ny` values, row-major with x fastest.
    pub values: Vec<f64>,
}

impl Grid2 {
    /// The value at node `(i, j)`.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.values[j * self.nx + i]
    }

    /// The coordinates of node `(i, j)`.
    pub fn node(&self, i: usize, j: usize) -> (f64, f64) {
        (self.x0 + i as f64 * self.dx, self.y0 + j as f64 * self.dy)
    }
}

/// Formats a float so that parsing the text gives back exactly the same bits (Rust's shortest
/// round-trip representation; `-0.0`, subnormals and large exponents included). Non-finite
/// values are written explicitly as `NaN`, `inf` and `-inf`, which Rust, Python and pandas all
/// parse back (a NaN's payload bits are not preserved).
pub fn fmt_f64(x: f64) -> String {
    let mut s = String::new();
    push_f64(&mut s, x);
    s
}

/// Appends the [`fmt_f64`] text of `x` to `out`.
pub(crate) fn push_f64(out: &mut String, x: f64) {
    use std::fmt::Write;
    if x.is_nan() {
        out.push_str("NaN");
    } else if x.is_infinite() {
        out.push_str(if x > 0.0 { "inf" } else { "-inf" });
    } else {
        // `{:?}` is the shortest representation that round-trips (e.g. "0.1", "-0.0",
        // "5e-324", "1e300"); writing into a String cannot fail.
        let _ = write!(out, "{x:?}");
    }
}

/// Parses text written by [`fmt_f64`] (or any decimal float Rust accepts, plus `NaN`/`inf`).
pub(crate) fn parse_f64(s: &str) -> Option<f64> {
    let t = s.trim();
    match t {
        "NaN" | "nan" => Some(f64::NAN),
        _ => t.parse::<f64>().ok(),
    }
}
