//! # spate-raster — georeferenced single-band rasters
//!
//! One small type, [`Raster`], for the terrain rasters a study starts from (bed elevation,
//! Manning n, initial surface) and the flood maps a run hands on (maximum depth, arrival
//! time, …), with readers and writers for the two formats every GIS opens:
//!
//! - **ESRI ASCII grid** (`.asc`): a header of `ncols`, `nrows`, `xllcorner|xllcenter`,
//!   `yllcorner|yllcenter`, `cellsize` (or `dx` and `dy`) and an optional `NODATA_value`,
//!   then `nrows` rows of `ncols` values, **north row first** ([`asc`]).
//! - **GeoTIFF**, one band, north up: the georeference in `ModelPixelScaleTag` (33550) and
//!   `ModelTiepointTag` (33922), `PixelIsArea` or `PixelIsPoint` from the GeoKey directory
//!   (34735), nodata in `GDAL_NODATA` (42113), as GDAL writes them ([`geotiff`]). Written
//!   as 64-bit floats, so every value reads back to the same bits.
//!
//! Values are stored north row first (row 0 is the northern edge), as both formats lay
//! them out; [`Raster::centre`] gives the map coordinates of a cell. A cell holds *no data*
//! when its value equals [`Raster::nodata`] or is NaN.
//!
//! Every read error names the file and the line (ASCII grid) or tag (GeoTIFF) and says what
//! was expected: a truncated file, a size that does not match the header, a bad number.

#![deny(missing_docs)]

pub mod asc;
pub mod geotiff;

use std::path::{Path, PathBuf};

/// Why a raster could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum RasterError {
    /// An operating-system error on the file.
    #[error("{action} {}: {source}", path.display())]
    Io {
        /// What was being done ("cannot read", "cannot write", …).
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a valid raster: `location` is a line (`line 7`) or a tag
    /// (`tag ModelPixelScaleTag (33550)`), `message` what was found and what was expected.
    #[error("{}: {location}: {message}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// Where in the file (a line or a tag).
        location: String,
        /// What is wrong and what would be valid.
        message: String,
    },
    /// The raster cannot be written as asked (no cells, values not matching the size, …).
    #[error("invalid raster for {}: {message}", path.display())]
    Invalid {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl RasterError {
    pub(crate) fn malformed(
        path: &Path,
        location: impl Into<String>,
        message: impl Into<String>,
    ) -> RasterError {
        RasterError::Malformed {
            path: path.to_path_buf(),
            location: location.into(),
            message: message.into(),
        }
    }

    pub(crate) fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.to_path_buf();
        move |source| RasterError::Io {
            action,
            path,
            source,
        }
    }
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, RasterError>;

/// A north-up georeferenced grid of `ncols × nrows` cells of `dx × dy` metres, its
/// south-west corner at `(x_min, y_min)`, values north row first.
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    /// x of the western edge of the grid (m).
    pub x_min: f64,
    /// y of the southern edge of the grid (m).
    pub y_min: f64,
    /// Cell width (m, > 0).
    pub dx: f64,
    /// Cell height (m, > 0).
    pub dy: f64,
    /// Number of columns (west to east).
    pub ncols: usize,
    /// Number of rows (north to south).
    pub nrows: usize,
    /// The value that marks a cell without data, if the raster has one.
    pub nodata: Option<f64>,
    /// `ncols · nrows` values, row 0 (north) first, west to east within a row.
    pub values: Vec<f64>,
}

/// The file formats this crate reads and writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// ESRI ASCII grid (`.asc`).
    Asc,
    /// GeoTIFF (`.tif`, `.tiff`).
    GeoTiff,
}

impl Format {
    /// The format a file name implies (`.asc`; `.tif`/`.tiff`), or `None`.
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "asc" => Some(Format::Asc),
            "tif" | "tiff" => Some(Format::GeoTiff),
            _ => None,
        }
    }
}

impl Raster {
    /// A raster of `ncols × nrows` cells, all `fill` (the georeference spelled out, as the
    /// formats' headers do).
    #[allow(clippy::too_many_arguments)]
    pub fn filled(
        x_min: f64,
        y_min: f64,
        dx: f64,
        dy: f64,
        ncols: usize,
        nrows: usize,
        nodata: Option<f64>,
        fill: f64,
    ) -> Raster {
        Raster {
            x_min,
            y_min,
            dx,
            dy,
            ncols,
            nrows,
            nodata,
            values: vec![fill; ncols * nrows],
        }
    }

    /// Reads a raster, choosing the format from the extension (`.asc`, `.tif`, `.tiff`).
    pub fn read(path: &Path) -> Result<Raster> {
        match Format::from_path(path) {
            Some(Format::Asc) => asc::read(path),
            Some(Format::GeoTiff) => geotiff::read(path),
            None => Err(RasterError::malformed(
                path,
                "file name",
                "has no raster extension: expected .asc (ESRI ASCII grid) or .tif/.tiff (GeoTIFF)",
            )),
        }
    }

    /// Writes the raster in `format`, atomically (temporary file, fsync, rename).
    pub fn write(&self, path: &Path, format: Format) -> Result<()> {
        match format {
            Format::Asc => asc::write(path, self),
            Format::GeoTiff => geotiff::write(path, self),
        }
    }

    /// x of the eastern edge.
    pub fn x_max(&self) -> f64 {
        self.x_min + self.ncols as f64 * self.dx
    }

    /// y of the northern edge.
    pub fn y_max(&self) -> f64 {
        self.y_min + self.nrows as f64 * self.dy
    }

    /// Index into [`Raster::values`] of column `col`, row `row` (row 0 = north).
    pub fn index(&self, col: usize, row: usize) -> usize {
        row * self.ncols + col
    }

    /// Map coordinates of the centre of cell (`col`, `row`), row 0 = north.
    pub fn centre(&self, col: usize, row: usize) -> (f64, f64) {
        (
            self.x_min + (col as f64 + 0.5) * self.dx,
            self.y_max() - (row as f64 + 0.5) * self.dy,
        )
    }

    /// Whether `v` marks no data (equal to [`Raster::nodata`], or NaN).
    pub fn is_nodata(&self, v: f64) -> bool {
        v.is_nan() || self.nodata == Some(v)
    }

    /// The value of cell (`col`, `row`), `None` for no data.
    pub fn get(&self, col: usize, row: usize) -> Option<f64> {
        let v = self.values[self.index(col, row)];
        (!self.is_nodata(v)).then_some(v)
    }

    /// The cell (`col`, `row`) containing the point `(x, y)`, `None` outside the raster.
    /// A point on an edge between two cells belongs to the eastern / southern one, except
    /// on the eastern and southern border of the raster.
    pub fn cell_at(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let fc = (x - self.x_min) / self.dx;
        let fr = (self.y_max() - y) / self.dy;
        if !(fc >= 0.0 && fr >= 0.0 && fc <= self.ncols as f64 && fr <= self.nrows as f64) {
            return None;
        }
        let col = (fc.floor() as usize).min(self.ncols - 1);
        let row = (fr.floor() as usize).min(self.nrows - 1);
        Some((col, row))
    }

    /// The value of the cell containing `(x, y)`; `None` outside or on no data.
    pub fn value_at(&self, x: f64, y: f64) -> Option<f64> {
        let (c, r) = self.cell_at(x, y)?;
        self.get(c, r)
    }

    /// Whether `other` has the same grid (origin, cell size and shape, to 1e-9 of a cell).
    pub fn same_grid(&self, other: &Raster) -> bool {
        let tol = 1e-9 * self.dx.abs().max(self.dy.abs());
        self.ncols == other.ncols
            && self.nrows == other.nrows
            && (self.x_min - other.x_min).abs() <= tol
            && (self.y_min - other.y_min).abs() <= tol
            && (self.dx - other.dx).abs() <= tol
            && (self.dy - other.dy).abs() <= tol
    }

    /// Checks the raster can be written: at least one cell, positive finite cell sizes, a
    /// finite origin and `ncols · nrows` values.
    pub fn check(&self, path: &Path) -> Result<()> {
        let bad = |message: String| {
            Err(RasterError::Invalid {
                path: path.to_path_buf(),
                message,
            })
        };
        if self.ncols == 0 || self.nrows == 0 {
            return bad(format!(
                "has {} × {} cells; needs at least one",
                self.ncols, self.nrows
            ));
        }
        if !(self.dx.is_finite() && self.dx > 0.0 && self.dy.is_finite() && self.dy > 0.0) {
            return bad(format!(
                "cell size {} × {} must be finite and > 0",
                self.dx, self.dy
            ));
        }
        if !(self.x_min.is_finite() && self.y_min.is_finite()) {
            return bad(format!(
                "origin ({}, {}) must be finite",
                self.x_min, self.y_min
            ));
        }
        if self.values.len() != self.ncols * self.nrows {
            return bad(format!(
                "has {} values for {} × {} cells",
                self.values.len(),
                self.ncols,
                self.nrows
            ));
        }
        if let Some(nd) = self.nodata {
            if !nd.is_finite() {
                return bad(format!("nodata value {nd} must be finite"));
            }
        }
        Ok(())
    }
}

/// Writes `path` atomically: `.NAME.tmp` next to it, fsync, rename, fsync the folder.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "raster".into());
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let mut f = std::fs::File::create(&tmp).map_err(RasterError::io("cannot create", &tmp))?;
    f.write_all(bytes)
        .map_err(RasterError::io("cannot write", &tmp))?;
    f.sync_all()
        .map_err(RasterError::io("cannot fsync", &tmp))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(RasterError::io("cannot rename into", path))?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if let Ok(d) = std::fs::File::open(dir) {
            d.sync_all().map_err(RasterError::io("cannot fsync", dir))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_lookup_and_centres_agree() {
        let mut r = Raster::filled(100.0, 200.0, 2.0, 3.0, 4, 3, Some(-9999.0), 1.0);
        let k = r.index(1, 0);
        r.values[k] = -9999.0;
        assert_eq!(r.centre(0, 0), (101.0, 207.5));
        assert_eq!(r.centre(3, 2), (107.0, 201.5));
        assert_eq!(r.cell_at(101.0, 207.5), Some((0, 0)));
        assert_eq!(r.cell_at(107.9, 200.1), Some((3, 2)));
        assert_eq!(r.cell_at(108.0, 200.0), Some((3, 2)));
        assert_eq!(r.cell_at(99.9, 201.0), None);
        assert_eq!(r.cell_at(101.0, 209.1), None);
        assert_eq!(r.value_at(103.0, 208.0), None, "nodata cell");
        assert_eq!(r.value_at(105.0, 208.0), Some(1.0));
    }
}
