//! Bottom particles from terrain rasters (bed elevation, optional Manning n raster).

use crate::error::SceneError;
use spate_raster::Raster;
use spate_sph::{BottomParticles, Vector};
use std::path::Path;

/// Reads a raster named by scene field `field`.
pub fn read_raster(base: &Path, rel: &str, field: &str) -> Result<Raster, SceneError> {
    Raster::read(&base.join(rel)).map_err(|source| SceneError::Raster {
        field: field.to_string(),
        source,
    })
}

fn mismatch(field: &str, path: &Path, message: String) -> SceneError {
    SceneError::Raster {
        field: field.to_string(),
        source: spate_raster::RasterError::Invalid {
            path: path.to_path_buf(),
            message,
        },
    }
}

/// What a raster bed is made of.
pub struct RasterBed<'a> {
    /// The bed raster's path relative to the scene.
    pub path: &'a str,
    /// Constant Manning n (when no Manning raster).
    pub manning: f64,
    /// The Manning raster's path, if any.
    pub manning_raster: Option<&'a str>,
    /// Coarser bottom-particle spacing, if any.
    pub spacing: Option<f64>,
    /// Smoothing coefficient of the bottom particles.
    pub h_coefficient: f64,
}

/// Fills `out` with the bottom particles of a raster bed and returns the bed raster (the
/// caller checks the water against its nodata cells).
///
/// At the raster's resolution: one particle per cell with data at its centre, area
/// `dx·dy`, `h_b = coef·(dx + dy)/2`. With `spacing = s ≥ max(dx, dy)`: blocks of
/// `k × k` cells, `k = round(s / max(dx, dy))`, laid from the north-west corner; one particle
/// per block with data, at the mean centre of its cells with data, elevation and n their
/// means, area `(cells with data)·dx·dy` (so the areas add up to the raster's), and
/// `h_b = coef·k·(dx + dy)/2`.
pub fn raster_bottom<const D: usize>(
    spec: &RasterBed<'_>,
    base: &Path,
    out: &mut BottomParticles<D>,
) -> Result<Raster, SceneError> {
    let bed = read_raster(base, spec.path, "bed.path")?;
    let bed_path = base.join(spec.path);
    let manning = match spec.manning_raster {
        Some(rel) => {
            let m = read_raster(base, rel, "bed.manning_raster")?;
            if !m.same_grid(&bed) {
                return Err(mismatch(
                    "bed.manning_raster",
                    &base.join(rel),
                    format!(
                        "its grid ({} × {} cells of {} × {} m from ({}, {})) must be the bed raster's ({} × {} cells of {} × {} m from ({}, {}))",
                        m.ncols, m.nrows, m.dx, m.dy, m.x_min, m.y_min,
                        bed.ncols, bed.nrows, bed.dx, bed.dy, bed.x_min, bed.y_min
                    ),
                ));
            }
            Some((m, base.join(rel)))
        }
        None => None,
    };
    let n_at = |c: usize, r: usize| -> Result<f64, SceneError> {
        match &manning {
            None => Ok(spec.manning),
            Some((m, p)) => match m.get(c, r) {
                Some(n) if n >= 0.0 && n.is_finite() => Ok(n),
                Some(n) => Err(mismatch(
                    "bed.manning_raster",
                    p,
                    format!(
                        "cell (column {}, row {}) holds n = {n}; Manning n must be ≥ 0",
                        c + 1,
                        r + 1
                    ),
                )),
                None => {
                    let (x, y) = bed.centre(c, r);
                    Err(mismatch(
                        "bed.manning_raster",
                        p,
                        format!(
                            "cell (column {}, row {}) at ({x}, {y}) has no data where the bed raster has; give n for every bed cell",
                            c + 1,
                            r + 1
                        ),
                    ))
                }
            },
        }
    };
    let k = match spec.spacing {
        None => 1,
        Some(s) => {
            let cell = bed.dx.max(bed.dy);
            if s < cell * (1.0 - 1e-9) {
                return Err(mismatch(
                    "bed.spacing",
                    &bed_path,
                    format!("spacing {s} m is finer than the raster's cells ({} × {} m); omit it to use the cells", bed.dx, bed.dy),
                ));
            }
            ((s / cell).round() as usize).max(1)
        }
    };
    let h = spec.h_coefficient * k as f64 * 0.5 * (bed.dx + bed.dy);
    let cell_area = bed.dx * bed.dy;
    for br in (0..bed.nrows).step_by(k) {
        for bc in (0..bed.ncols).step_by(k) {
            let (mut count, mut sx, mut sy, mut sb, mut sn) = (0usize, 0.0, 0.0, 0.0, 0.0);
            for r in br..(br + k).min(bed.nrows) {
                for c in bc..(bc + k).min(bed.ncols) {
                    let Some(b) = bed.get(c, r) else { continue };
                    let (x, y) = bed.centre(c, r);
                    count += 1;
                    sx += x;
                    sy += y;
                    sb += b;
                    sn += n_at(c, r)?;
                }
            }
            if count == 0 {
                continue;
            }
            let m = count as f64;
            let (x, y) = if count == 1 {
                (sx, sy)
            } else {
                (sx / m, sy / m)
            };
            out.x
                .push(Vector::<D>::from_iterator([x, y].into_iter().take(D)));
            out.elevation.push(if count == 1 { sb } else { sb / m });
            out.manning.push(if count == 1 { sn } else { sn / m });
            out.h.push(h);
            out.area.push(m * cell_area);
        }
    }
    if out.is_empty() {
        return Err(mismatch(
            "bed.path",
            &bed_path,
            "every cell is nodata; the bed needs at least one cell with data".into(),
        ));
    }
    Ok(bed)
}

/// The empty grid (all cells no data, nodata −9999) of a scene's flood maps, or `None`
/// without `output.flood_maps`. Without `dx` it is the bed raster's grid; with `dx` it
/// starts at `origin` (default: the bed raster's south-west corner, else the domain's
/// lower corner) and covers the domain box; a 1-D scene's grid is one row centred on y = 0.
pub fn flood_map_grid(scene: &crate::Scene, base: &Path) -> Result<Option<Raster>, SceneError> {
    let Some(fm) = &scene.output.flood_maps else {
        return Ok(None);
    };
    let bed_raster = match &scene.bed {
        crate::Bed::Raster { path, .. } => Some(path),
        _ => None,
    };
    const NODATA: f64 = -9999.0;
    let Some(dx) = fm.dx else {
        let rel = bed_raster.ok_or_else(|| SceneError::Invalid {
            path: base.to_path_buf(),
            problems: vec![crate::Problem {
                field: "output.flood_maps.dx".into(),
                value: "null".into(),
                expected: "is needed without a raster bed".into(),
            }],
        })?;
        let r = read_raster(base, rel, "bed.path")?;
        return Ok(Some(Raster::filled(
            r.x_min,
            r.y_min,
            r.dx,
            r.dy,
            r.ncols,
            r.nrows,
            Some(NODATA),
            NODATA,
        )));
    };
    let dy = fm.dy.unwrap_or(dx);
    let lo = &scene.domain.min;
    let hi = &scene.domain.max;
    let origin: Vec<f64> = match (&fm.origin, bed_raster) {
        (Some(o), _) => o.clone(),
        (None, Some(rel)) => {
            let r = read_raster(base, rel, "bed.path")?;
            vec![r.x_min, r.y_min]
        }
        (None, None) => lo.clone(),
    };
    let count = |from: f64, to: f64, d: f64| (((to - from) / d - 1e-9).ceil().max(1.0)) as usize;
    let ncols = count(origin[0], hi[0], dx);
    let (y_min, nrows) = if scene.dimension == 1 {
        (-0.5 * dy, 1)
    } else {
        (origin[1], count(origin[1], hi[1], dy))
    };
    Ok(Some(Raster::filled(
        origin[0],
        y_min,
        dx,
        dy,
        ncols,
        nrows,
        Some(NODATA),
        NODATA,
    )))
}
