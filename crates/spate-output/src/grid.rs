//! Regular-grid fields: Shepard interpolation of particle values onto grid nodes, and Surfer
//! 6 text grids (DSAA), the format of SWE-SPHysics' `GRD_d/u/v` files.
//!
//! DSAA layout (Golden Software Surfer 6 ASCII grid):
//! ```text
//! DSAA
//! nx ny
//! xlo xhi        x of the first and last node column
//! ylo yhi        y of the first and last node row
//! zlo zhi        min and max of the values, dry nodes (-9999) excluded
//! z(1,1) z(2,1) … z(nx,1)        row 1 = lowest y
//! …
//! z(1,ny) … z(nx,ny)             row ny = highest y
//! ```
//! Differences from the reference code (fixed on purpose): the header gives the *node*
//! extents (the reference wrote the domain extents `0, vlx`, so grids read half a cell
//! off) and the true minimum (the reference wrote 0); values are written in round-trip
//! precision instead of `f18.4`, so small depths are not rounded away; a node that sits
//! exactly on a particle gets that particle's contribution (the reference skipped r = 0).

use crate::atomic::write_atomic;
use crate::error::{io_err, OutputError, Result};
use crate::{parse_f64, push_f64, Grid2};
use std::io::Write;
use std::path::Path;

/// Value written for nodes without water (as SWE-SPHysics does).
pub const DRY_VALUE: f64 = -9999.0;

/// Geometry of a regular grid of nodes (without values).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    /// x of node column 0, m.
    pub x0: f64,
    /// y of node row 0, m.
    pub y0: f64,
    /// Spacing in x, m.
    pub dx: f64,
    /// Spacing in y, m.
    pub dy: f64,
    /// Number of node columns.
    pub nx: usize,
    /// Number of node rows.
    pub ny: usize,
}

impl GridSpec {
    /// Nodes at the centres of `dx × dy` cells covering the rectangle
    /// `[x_min, x_min + width] × [y_min, y_min + height]`, i.e. at
    /// `(x_min + (i + ½)dx, y_min + (j + ½)dy)` as in the reference code; the number of cells
    /// is `floor(width/dx)` (at least 1). For a 1-D run pass `height = dy` (one row).
    pub fn cell_centres(
        x_min: f64,
        y_min: f64,
        width: f64,
        height: f64,
        dx: f64,
        dy: f64,
    ) -> Result<Self> {
        for (name, v) in [("width", width), ("height", height), ("dx", dx), ("dy", dy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(OutputError::Invalid(format!(
                    "grid {name} must be finite and > 0, got {v}"
                )));
            }
        }
        if !(x_min.is_finite() && y_min.is_finite()) {
            return Err(OutputError::Invalid("grid origin must be finite".into()));
        }
        let count = |len: f64, d: f64| ((len / d + 1e-9).floor() as usize).max(1);
        Ok(GridSpec {
            x0: x_min + 0.5 * dx,
            y0: y_min + 0.5 * dy,
            dx,
            dy,
            nx: count(width, dx),
            ny: count(height, dy),
        })
    }

    fn check(&self) -> Result<()> {
        if self.nx == 0
            || self.ny == 0
            || !(self.dx > 0.0 && self.dy > 0.0)
            || !self.x0.is_finite()
            || !self.y0.is_finite()
        {
            return Err(OutputError::Invalid(format!(
                "bad grid {self:?}: need nx, ny ≥ 1 and dx, dy > 0"
            )));
        }
        Ok(())
    }
}

/// Particle data needed for Shepard interpolation.
#[derive(Debug, Clone, Copy)]
pub struct ShepardInput<'a> {
    /// x positions, m.
    pub x: &'a [f64],
    /// y positions, m (all 0 for a 1-D run on a one-row grid).
    pub y: &'a [f64],
    /// Smoothing lengths, m.
    pub h: &'a [f64],
    /// Particle volumes (areas in 2-D, lengths in 1-D) `V = m/ρ`.
    pub volume: &'a [f64],
}

/// Shepard (normalised kernel) interpolation of particle fields onto grid nodes:
/// `f(node) = Σ_j V_j f_j W(r_j, h_j) / Σ_j V_j W(r_j, h_j)`, with each particle's own
/// smoothing length, as the reference `poute_grid` does. Nodes where `Σ V W ≤ min_weight`
/// (the reference uses 0.5) are dry and get [`DRY_VALUE`].
///
/// For depth pass `f = d` (then `V d = m/ρw`, the reference's numerator). `kernel(r, h)` is
/// the solver's kernel (cubic spline, 1-D or 2-D normalisation to match the run) with support
/// radius `support · h` (2 for the cubic spline). The work is a scatter over the nodes within
/// each particle's support — O(N · (2h/Δx)²), independent of the number of grid cells and of
/// other particles' h. Returns one grid per field, in order.
pub fn shepard_grid<K>(
    spec: &GridSpec,
    particles: &ShepardInput<'_>,
    fields: &[&[f64]],
    kernel: K,
    support: f64,
    min_weight: f64,
) -> Result<Vec<Grid2>>
where
    K: Fn(f64, f64) -> f64,
{
    spec.check()?;
    let n = particles.x.len();
    let lens = [particles.y.len(), particles.h.len(), particles.volume.len()];
    if lens.iter().any(|&l| l != n) || fields.iter().any(|f| f.len() != n) {
        return Err(OutputError::Invalid(format!(
            "shepard_grid: x has {n} values but y/h/volume have {lens:?} and fields {:?}",
            fields.iter().map(|f| f.len()).collect::<Vec<_>>()
        )));
    }
    if !(support.is_finite() && support > 0.0) {
        return Err(OutputError::Invalid(format!(
            "kernel support must be > 0, got {support}"
        )));
    }
    let cells = spec.nx * spec.ny;
    let mut wsum = vec![0.0f64; cells];
    let mut num = vec![vec![0.0f64; cells]; fields.len()];
    let range = |c: f64, r: f64, o: f64, d: f64, m: usize| -> Option<(usize, usize)> {
        let lo = ((c - r - o) / d).ceil();
        let hi = ((c + r - o) / d).floor();
        if !(lo.is_finite() && hi.is_finite()) || hi < 0.0 || lo > (m - 1) as f64 || hi < lo {
            return None;
        }
        Some((lo.max(0.0) as usize, hi.min((m - 1) as f64) as usize))
    };
    for j in 0..n {
        let (xj, yj, hj, vj) = (
            particles.x[j],
            particles.y[j],
            particles.h[j],
            particles.volume[j],
        );
        if !(xj.is_finite() && yj.is_finite() && hj.is_finite() && hj > 0.0 && vj.is_finite()) {
            continue;
        }
        let r = support * hj;
        let Some((i0, i1)) = range(xj, r, spec.x0, spec.dx, spec.nx) else {
            continue;
        };
        let Some((k0, k1)) = range(yj, r, spec.y0, spec.dy, spec.ny) else {
            continue;
        };
        for k in k0..=k1 {
            let dy = spec.y0 + k as f64 * spec.dy - yj;
            for i in i0..=i1 {
                let dx = spec.x0 + i as f64 * spec.dx - xj;
                let rr = (dx * dx + dy * dy).sqrt();
                if rr >= r {
                    continue;
                }
                let w = vj * kernel(rr, hj);
                let c = k * spec.nx + i;
                wsum[c] += w;
                for (f, acc) in fields.iter().zip(num.iter_mut()) {
                    acc[c] += w * f[j];
                }
            }
        }
    }
    Ok(num
        .into_iter()
        .map(|acc| Grid2 {
            x0: spec.x0,
            y0: spec.y0,
            dx: spec.dx,
            dy: spec.dy,
            nx: spec.nx,
            ny: spec.ny,
            values: acc
                .iter()
                .zip(&wsum)
                .map(|(&a, &w)| if w > min_weight { a / w } else { DRY_VALUE })
                .collect(),
        })
        .collect())
}

/// Writes `grid` as a Surfer 6 text grid (DSAA) at `path`, atomically. Values must be finite
/// ([`DRY_VALUE`] marks dry nodes and is left out of `zlo zhi`).
pub fn write_dsaa(path: impl AsRef<Path>, grid: &Grid2) -> Result<()> {
    let path = path.as_ref();
    if grid.nx == 0 || grid.ny == 0 || grid.values.len() != grid.nx * grid.ny {
        return Err(OutputError::Invalid(format!(
            "grid for {} has {} values, expected nx·ny = {}·{} > 0",
            path.display(),
            grid.values.len(),
            grid.nx,
            grid.ny
        )));
    }
    if let Some(k) = grid.values.iter().position(|v| !v.is_finite()) {
        return Err(OutputError::Invalid(format!(
            "grid for {}: node ({}, {}) is {} (use DRY_VALUE for no data)",
            path.display(),
            k % grid.nx,
            k / grid.nx,
            grid.values[k]
        )));
    }
    let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in grid.values.iter().filter(|&&v| v != DRY_VALUE) {
        zlo = zlo.min(v);
        zhi = zhi.max(v);
    }
    if zlo > zhi {
        (zlo, zhi) = (0.0, 0.0);
    }
    let xhi = grid.x0 + (grid.nx - 1) as f64 * grid.dx;
    let yhi = grid.y0 + (grid.ny - 1) as f64 * grid.dy;
    write_atomic(path, |w| {
        let mut s = String::new();
        s.push_str("DSAA\n");
        s.push_str(&format!("{} {}\n", grid.nx, grid.ny));
        for (a, b) in [(grid.x0, xhi), (grid.y0, yhi), (zlo, zhi)] {
            push_f64(&mut s, a);
            s.push(' ');
            push_f64(&mut s, b);
            s.push('\n');
        }
        w.write_all(s.as_bytes())?;
        for row in grid.values.chunks(grid.nx) {
            s.clear();
            for (k, &v) in row.iter().enumerate() {
                if k > 0 {
                    s.push(' ');
                }
                push_f64(&mut s, v);
            }
            s.push('\n');
            w.write_all(s.as_bytes())?;
        }
        Ok(())
    })
}

/// Reads a Surfer 6 text grid (any whitespace layout). Node spacing is derived from the
/// header extents (`dx = (xhi − xlo)/(nx − 1)`, 1 when `nx = 1`).
pub fn read_dsaa(path: impl AsRef<Path>) -> Result<Grid2> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(io_err("cannot read", path))?;
    let bad = |m: String| OutputError::Parse {
        path: path.to_path_buf(),
        line: 0,
        message: m,
    };
    let mut tok = text.split_whitespace();
    if tok.next() != Some("DSAA") {
        return Err(bad("does not start with DSAA".into()));
    }
    let mut int = || -> Result<usize> {
        let t = tok.next().ok_or_else(|| bad("header ends early".into()))?;
        t.parse().map_err(|_| bad(format!("`{t}` is not a count")))
    };
    let (nx, ny) = (int()?, int()?);
    let nums: Vec<f64> = tok
        .map(|t| parse_f64(t).ok_or_else(|| bad(format!("`{t}` is not a number"))))
        .collect::<Result<_>>()?;
    if nums.len() != 6 + nx * ny {
        return Err(bad(format!(
            "expected 6 header numbers and {} values, found {} numbers",
            nx * ny,
            nums.len()
        )));
    }
    let sp = |lo: f64, hi: f64, n: usize| {
        if n > 1 {
            (hi - lo) / (n - 1) as f64
        } else {
            1.0
        }
    };
    Ok(Grid2 {
        x0: nums[0],
        y0: nums[2],
        dx: sp(nums[0], nums[1], nx),
        dy: sp(nums[2], nums[3], ny),
        nx,
        ny,
        values: nums[6..].to_vec(),
    })
}
