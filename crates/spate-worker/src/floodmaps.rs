//! Flood maps: per-cell maxima, arrival time and duration wet, accumulated after every
//! step (never only at frames: a peak between two frames would be lost) on a raster grid
//! aligned with the terrain or named by the scene (`output.flood_maps`).
//!
//! ## What a cell holds
//!
//! At the centre `x_c` of every map cell, after every step (and for the initial state):
//!
//! - depth by SPH summation, the scheme's own depth definition:
//!   `d(x_c) = Σ_j (m_j/ρ_w) W(|x_c − x_j|, h_j)` (it goes to 0 smoothly at a front, where a
//!   Shepard-normalised depth would stay at the particles' depth);
//! - velocity by Shepard interpolation `v = Σ V_j v_j W / Σ V_j W`, `V_j = m_j/ρ_j`;
//! - the bed `b(x_c)` as the solver sees it (Shepard sum of the bottom particles; the flat
//!   elevation without them), for the surface `b + d`.
//!
//! A cell is *wet* when `d > threshold` (default 0.01 m). Then: maximum depth (and the time
//! it occurred), maximum speed `|v|`, maximum `d·|v|` (the largest product, not the product
//! of the maxima), maximum surface `b + d`, the arrival time (the first time wet) and the
//! duration wet (the sum of the steps `Δt` that ended wet). Cells never wet are nodata
//! (−9999) in every map, so a GIS draws them transparent.
//!
//! Each particle adds itself to the cells its support covers, bands of rows in parallel, so
//! every cell sums its particles in increasing index: the maps have the same bits whatever
//! the thread count. [`FloodMaps`] is part of the checkpoint, so a resumed run continues the
//! same accumulators and ends with the same bytes.
//!
//! ## Files (`output/flood_maps/`)
//!
//! `max_depth`, `max_speed`, `max_depth_speed`, `max_surface`, `arrival_time`,
//! `duration_wet`, `time_of_max_depth`, each as `.tif` (GeoTIFF, 64-bit float) and `.asc`
//! (ESRI ASCII grid) on the map grid, and `.png` (colour bar, units, axes in the raster's
//! coordinates); rewritten at every frame (the maps so far) and at the end.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use spate_output::plot::{plot_grid_map, MapOptions};
use spate_output::{Grid2, OutputError, DRY_VALUE};
use spate_raster::{Format, Raster};
use spate_sph::kernel::w;
use spate_sph::{State, Vector};

/// Nodata value of the flood maps.
pub const NODATA: f64 = -9999.0;

/// The folder of the flood maps inside the output folder.
pub const FLOOD_DIR: &str = "flood_maps";

/// The accumulators of the flood maps (what a checkpoint saves). Cell `k` is raster cell
/// `(k % ncols, k / ncols)`, row 0 = north, as in [`Raster`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FloodMaps {
    /// West edge of the grid (m).
    pub x_min: f64,
    /// South edge of the grid (m).
    pub y_min: f64,
    /// Cell width (m).
    pub dx: f64,
    /// Cell height (m).
    pub dy: f64,
    /// Columns.
    pub ncols: usize,
    /// Rows.
    pub nrows: usize,
    /// Wet threshold (m).
    pub threshold: f64,
    /// Largest depth while wet (m); NaN while never wet.
    pub max_depth: Vec<f64>,
    /// Time of the largest depth (s).
    pub time_of_max_depth: Vec<f64>,
    /// Largest speed while wet (m/s).
    pub max_speed: Vec<f64>,
    /// Largest depth × speed while wet (m²/s).
    pub max_depth_speed: Vec<f64>,
    /// Largest surface elevation b + d while wet (m).
    pub max_surface: Vec<f64>,
    /// First time wet (s).
    pub arrival_time: Vec<f64>,
    /// Total time wet (s).
    pub duration_wet: Vec<f64>,
    /// Time of the last state accumulated (s).
    pub time: f64,
}

/// One sample of a cell: depth, speed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellSample {
    /// Depth by SPH summation (m).
    pub depth: f64,
    /// Shepard speed (m/s).
    pub speed: f64,
}

impl FloodMaps {
    /// Empty accumulators on the grid of `grid` (its values are ignored).
    pub fn new(grid: &Raster, threshold: f64) -> FloodMaps {
        let n = grid.ncols * grid.nrows;
        FloodMaps {
            x_min: grid.x_min,
            y_min: grid.y_min,
            dx: grid.dx,
            dy: grid.dy,
            ncols: grid.ncols,
            nrows: grid.nrows,
            threshold,
            max_depth: vec![f64::NAN; n],
            time_of_max_depth: vec![f64::NAN; n],
            max_speed: vec![f64::NAN; n],
            max_depth_speed: vec![f64::NAN; n],
            max_surface: vec![f64::NAN; n],
            arrival_time: vec![f64::NAN; n],
            duration_wet: vec![0.0; n],
            time: f64::NAN,
        }
    }

    fn template(&self) -> Raster {
        Raster::filled(
            self.x_min,
            self.y_min,
            self.dx,
            self.dy,
            self.ncols,
            self.nrows,
            Some(NODATA),
            NODATA,
        )
    }

    /// Centres of the cells, in cell order.
    pub fn centres(&self) -> Vec<(f64, f64)> {
        let t = self.template();
        (0..self.nrows)
            .flat_map(|r| (0..self.ncols).map(move |c| (c, r)))
            .map(|(c, r)| t.centre(c, r))
            .collect()
    }

    /// Adds the samples of the state at time `t`, reached by a step of `dt` (0 for the
    /// initial state). `bed` is the bed elevation at each cell centre.
    pub fn accumulate(&mut self, t: f64, dt: f64, samples: &[CellSample], bed: &[f64]) {
        for (k, s) in samples.iter().enumerate() {
            let wet = s.depth > self.threshold; // false for NaN too
            if !wet {
                continue;
            }
            if self.arrival_time[k].is_nan() {
                self.arrival_time[k] = t;
            }
            self.duration_wet[k] += dt;
            let bigger = |old: f64, new: f64| old.is_nan() || new > old;
            if bigger(self.max_depth[k], s.depth) {
                self.max_depth[k] = s.depth;
                self.time_of_max_depth[k] = t;
            }
            if bigger(self.max_speed[k], s.speed) {
                self.max_speed[k] = s.speed;
            }
            let q = s.depth * s.speed;
            if bigger(self.max_depth_speed[k], q) {
                self.max_depth_speed[k] = q;
            }
            let eta = bed[k] + s.depth;
            if bigger(self.max_surface[k], eta) {
                self.max_surface[k] = eta;
            }
        }
        self.time = t;
    }

    /// The maps as rasters `(file stem, quantity with unit, raster)`; never-wet cells nodata.
    pub fn rasters(&self) -> Vec<(&'static str, &'static str, Raster)> {
        let wet: Vec<bool> = self.arrival_time.iter().map(|a| !a.is_nan()).collect();
        let map = |v: &[f64]| {
            let mut r = self.template();
            for (k, x) in v.iter().enumerate() {
                r.values[k] = if wet[k] && x.is_finite() { *x } else { NODATA };
            }
            r
        };
        vec![
            ("max_depth", "max depth (m)", map(&self.max_depth)),
            ("max_speed", "max speed (m/s)", map(&self.max_speed)),
            (
                "max_depth_speed",
                "max depth x speed (m2/s)",
                map(&self.max_depth_speed),
            ),
            (
                "max_surface",
                "max surface b + d (m)",
                map(&self.max_surface),
            ),
            ("arrival_time", "arrival time (s)", map(&self.arrival_time)),
            ("duration_wet", "duration wet (s)", map(&self.duration_wet)),
            (
                "time_of_max_depth",
                "time of max depth (s)",
                map(&self.time_of_max_depth),
            ),
        ]
    }
}

/// Raster rows per band of [`sample`]: bands are summed in parallel, each over the
/// particles whose support reaches one of its rows (most particles reach one band).
const BAND_ROWS: usize = 8;

/// SPH samples of depth and speed at the cell centres `points` of the map grid of `maps`
/// (`points[k]` is the centre of cell `k`, see [`FloodMaps::centres`]; see the module docs).
///
/// Each particle scatters into the cells its support `2·h_j` covers, so the work is the
/// number of (cell, particle) pairs within reach and nothing more: no cell scans candidates
/// that a few near-dry particles with a grown `h` drag in, and dry cells cost nothing. The
/// bands of rows are summed in parallel, each over its particles in increasing index, so
/// every cell's sums have one order whatever the thread count.
pub fn sample<const D: usize>(
    state: &State<D>,
    rho_w: f64,
    maps: &FloodMaps,
    points: &[Vector<D>],
) -> Vec<CellSample> {
    let f = &state.fluid;
    let (ncols, nrows) = (maps.ncols, maps.nrows);
    debug_assert_eq!(points.len(), ncols * nrows);
    if points.is_empty() {
        return Vec::new();
    }
    let y_max = maps.y_min + nrows as f64 * maps.dy;
    // index range [lo, hi] of the cells whose centres can lie within [a, b] along an axis
    // whose cell k is centred at `origin + (k + 0.5)·step` (a superset; the distance test
    // below decides)
    let span = |a: f64, b: f64, n: usize| -> Option<(usize, usize)> {
        let (lo, hi) = (a.floor(), b.floor());
        if !(lo.is_finite() && hi.is_finite()) || hi < 0.0 || lo > (n - 1) as f64 {
            return None;
        }
        Some((lo.max(0.0) as usize, hi.min((n - 1) as f64) as usize))
    };
    let rows_of = |j: usize| -> Option<(usize, usize)> {
        if D < 2 {
            return Some((0, nrows - 1));
        }
        let (y, r) = (f.x[j][1], 2.0 * f.h[j]);
        span((y_max - y - r) / maps.dy, (y_max - y + r) / maps.dy, nrows)
    };
    let nbands = nrows.div_ceil(BAND_ROWS);
    let mut band_of: Vec<Vec<u32>> = vec![Vec::new(); nbands];
    for j in 0..f.len() {
        if !(f.rho[j] > 0.0 && f.h[j] > 0.0) {
            continue;
        }
        if let Some((r0, r1)) = rows_of(j) {
            for list in &mut band_of[r0 / BAND_ROWS..=r1 / BAND_ROWS] {
                list.push(j as u32);
            }
        }
    }
    let mut sums = vec![(0.0, 0.0, Vector::<D>::zeros()); points.len()];
    sums.par_chunks_mut(BAND_ROWS * ncols)
        .zip(band_of.par_iter())
        .enumerate()
        .for_each(|(band, (cells, list))| {
            let row0 = band * BAND_ROWS;
            let band_rows = cells.len() / ncols;
            for &j in list {
                let j = j as usize;
                let (xj, h) = (f.x[j], f.h[j]);
                let r = 2.0 * h;
                let Some((c0, c1)) = span(
                    (xj[0] - r - maps.x_min) / maps.dx,
                    (xj[0] + r - maps.x_min) / maps.dx,
                    ncols,
                ) else {
                    continue;
                };
                let Some((r0, r1)) = rows_of(j) else {
                    continue;
                };
                let (r0, r1) = (r0.max(row0), r1.min(row0 + band_rows - 1));
                let dj = f.mass[j] / rho_w;
                let vj = f.mass[j] / f.rho[j];
                for row in r0..=r1 {
                    let k0 = row * ncols;
                    for c in c0..=c1 {
                        let r2 = (points[k0 + c] - xj).norm_squared();
                        if r2 < r * r {
                            let wk = w::<D>(r2.sqrt(), h);
                            let cell = &mut cells[(row - row0) * ncols + c];
                            cell.0 += dj * wk;
                            cell.1 += vj * wk;
                            cell.2 += f.v[j] * (vj * wk);
                        }
                    }
                }
            }
        });
    sums.into_iter()
        .map(|(sd, s0, sv)| CellSample {
            depth: sd,
            speed: if s0 > 0.0 { (sv / s0).norm() } else { 0.0 },
        })
        .collect()
}

/// The flood maps of a run: the accumulators, the cell centres and bed, and where to write.
#[derive(Debug)]
pub struct FloodMapper<const D: usize> {
    /// The accumulators (checkpointed).
    pub maps: FloodMaps,
    points: Vec<Vector<D>>,
    bed: Vec<f64>,
    rho_w: f64,
    dir: PathBuf,
    png: bool,
    title: String,
}

impl<const D: usize> FloodMapper<D> {
    /// Opens the maps on `grid` in `out_dir/flood_maps`. `resumed`: the accumulators from
    /// the checkpoint; otherwise new ones that take in `state` (the initial state) at once.
    #[allow(clippy::too_many_arguments)]
    pub fn open(
        grid: &Raster,
        threshold: f64,
        png: bool,
        title: &str,
        out_dir: &Path,
        state: &State<D>,
        rho_w: f64,
        resumed: Option<FloodMaps>,
    ) -> Result<Self, OutputError> {
        let dir = out_dir.join(FLOOD_DIR);
        std::fs::create_dir_all(&dir).map_err(|source| OutputError::Io {
            action: "cannot create directory",
            path: dir.clone(),
            source,
        })?;
        let fresh = resumed.is_none();
        let maps = resumed.unwrap_or_else(|| FloodMaps::new(grid, threshold));
        let points: Vec<Vector<D>> = maps
            .centres()
            .into_iter()
            .map(|(x, y)| Vector::<D>::from_iterator([x, y].into_iter().take(D)))
            .collect();
        let bed = match &state.bottom {
            Some(b) => spate_sph::bed_elevation_at(b, &points)
                .into_iter()
                .map(|e| e.unwrap_or(state.flat_elevation))
                .collect(),
            None => vec![state.flat_elevation; points.len()],
        };
        let mut m = FloodMapper {
            maps,
            points,
            bed,
            rho_w,
            dir,
            png,
            title: title.to_string(),
        };
        if fresh {
            m.after_step(state, 0.0);
        }
        Ok(m)
    }

    /// Takes in the state after a step of `dt`.
    pub fn after_step(&mut self, state: &State<D>, dt: f64) {
        let s = sample(state, self.rho_w, &self.maps, &self.points);
        self.maps.accumulate(state.time, dt, &s, &self.bed);
    }

    /// Writes every map (GeoTIFF, ASCII grid, PNG) as it stands.
    pub fn write(&self) -> Result<(), OutputError> {
        let raster_err = |e: spate_raster::RasterError| match e {
            spate_raster::RasterError::Io {
                action,
                path,
                source,
            } => OutputError::Io {
                action,
                path,
                source,
            },
            other => OutputError::Invalid(other.to_string()),
        };
        for (stem, quantity, r) in self.maps.rasters() {
            r.write(&self.dir.join(format!("{stem}.tif")), Format::GeoTiff)
                .map_err(raster_err)?;
            r.write(&self.dir.join(format!("{stem}.asc")), Format::Asc)
                .map_err(raster_err)?;
            if self.png {
                let path = self.dir.join(format!("{stem}.png"));
                let grid = to_grid2(&r);
                let opts = MapOptions {
                    title: format!("{} — {quantity}, t ≤ {:.4} s", self.title, self.maps.time),
                    quantity: Some(quantity.to_string()),
                    ..MapOptions::default()
                };
                // a plot that cannot be drawn (no font) is skipped; I/O errors end the run
                match plot_grid_map(&path, &grid, &opts) {
                    Ok(()) => {}
                    Err(e @ OutputError::Io { .. }) => return Err(e),
                    Err(e) => tracing::warn!("plot {} skipped: {e}", path.display()),
                }
            }
        }
        Ok(())
    }
}

/// A raster (north row first) as the plots' node grid (south row first), nodata as
/// [`DRY_VALUE`].
fn to_grid2(r: &Raster) -> Grid2 {
    let mut values = Vec::with_capacity(r.values.len());
    for row in (0..r.nrows).rev() {
        for c in 0..r.ncols {
            values.push(r.get(c, row).unwrap_or(DRY_VALUE));
        }
    }
    let (x0, y0) = r.centre(0, r.nrows - 1);
    Grid2 {
        x0,
        y0,
        dx: r.dx,
        dy: r.dy,
        nx: r.ncols,
        ny: r.nrows,
        values,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A state of `n` particles on a jittered lattice, `h` growing from 0.05 to ~1.5 towards
    /// one side (near-dry particles), some particles outside the map.
    fn cloud<const D: usize>(n: usize) -> State<D> {
        let mut fluid = spate_sph::Fluid::<D>::default();
        for k in 0..n {
            let a = (k % 40) as f64 * 0.07 - 0.3 + 0.013 * ((k * 7) % 5) as f64;
            let b = (k / 40) as f64 * 0.07 - 0.2;
            let x = Vector::<D>::from_iterator([a, b].into_iter().take(D));
            let v = Vector::<D>::from_iterator([0.3 * b, -0.2 * a].into_iter().take(D));
            let rho = 1000.0 * (0.2 + 0.1 * ((k * 3) % 7) as f64);
            fluid.push_particle(k as u64, x, v, v, 4.0 + (k % 3) as f64, rho, 0.05);
            fluid.h[k] = 0.05 * (1.0 + 29.0 * (a.max(0.0) / 2.5).powi(6));
        }
        State {
            next_output: 0,
            ..State::at_start(fluid)
        }
    }

    /// The gather the samples are defined by (module docs), particle by particle.
    fn brute_force<const D: usize>(state: &State<D>, p: &Vector<D>) -> CellSample {
        let f = &state.fluid;
        let (mut sd, mut s0) = (0.0, 0.0);
        let mut sv = Vector::<D>::zeros();
        for j in 0..f.len() {
            let r = (p - f.x[j]).norm();
            if r < 2.0 * f.h[j] {
                let wk = w::<D>(r, f.h[j]);
                sd += f.mass[j] / 1000.0 * wk;
                s0 += f.mass[j] / f.rho[j] * wk;
                sv += f.v[j] * (f.mass[j] / f.rho[j] * wk);
            }
        }
        CellSample {
            depth: sd,
            speed: if s0 > 0.0 { (sv / s0).norm() } else { 0.0 },
        }
    }

    fn check_against_brute_force<const D: usize>(nrows: usize) {
        let state = cloud::<D>(1200);
        // 130 columns of 0.023 m from x = -0.75 m (cells smaller than the smallest support):
        // cells inside, at the edge and outside the cloud
        let grid = Raster::filled(-0.75, -0.1, 0.023, 0.019, 130, nrows, Some(NODATA), NODATA);
        let maps = FloodMaps::new(&grid, 0.01);
        let points: Vec<Vector<D>> = maps
            .centres()
            .into_iter()
            .map(|(x, y)| Vector::<D>::from_iterator([x, y].into_iter().take(D)))
            .collect();
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool")
                .install(|| sample(&state, 1000.0, &maps, &points))
        };
        let got = on(1);
        assert_eq!(got, on(2), "the same bits on one and two threads");
        let mut wet = 0;
        for (k, (g, p)) in got.iter().zip(&points).enumerate() {
            let want = brute_force(&state, p);
            wet += usize::from(want.depth > 0.0);
            assert!(
                (g.depth - want.depth).abs() <= 1e-12 * want.depth.max(1e-3)
                    && (g.speed - want.speed).abs() <= 1e-12 * want.speed.max(1e-3),
                "cell {k} at {p:?}: {g:?} against {want:?}"
            );
        }
        assert!(
            wet > got.len() / 3 && wet < got.len(),
            "{wet} of {} cells wet",
            got.len()
        );
    }

    #[test]
    fn samples_are_the_sph_sums_at_the_cell_centres_in_2d() {
        check_against_brute_force::<2>(37);
    }

    #[test]
    fn samples_are_the_sph_sums_at_the_cell_centres_in_1d() {
        check_against_brute_force::<1>(2);
    }

    #[test]
    fn maxima_arrival_and_duration_follow_the_samples() {
        let grid = Raster::filled(0.0, 0.0, 1.0, 1.0, 2, 1, Some(NODATA), NODATA);
        let mut m = FloodMaps::new(&grid, 0.01);
        let s = |d: f64, v: f64| CellSample { depth: d, speed: v };
        let bed = [1.0, 2.0];
        m.accumulate(0.0, 0.0, &[s(0.0, 0.0), s(0.5, 0.0)], &bed);
        m.accumulate(1.0, 1.0, &[s(0.005, 9.0), s(0.2, 3.0)], &bed);
        m.accumulate(1.5, 0.5, &[s(0.3, 1.0), s(0.6, 1.0)], &bed);
        m.accumulate(2.0, 0.5, &[s(0.1, 4.0), s(0.001, 50.0)], &bed);
        assert_eq!(m.arrival_time, vec![1.5, 0.0]);
        // a step counts as wet when it ends wet: cell 1 is dry again at t = 2
        assert_eq!(m.duration_wet, vec![1.0, 1.5]);
        assert_eq!(m.max_depth, vec![0.3, 0.6]);
        assert_eq!(m.time_of_max_depth, vec![1.5, 1.5]);
        assert_eq!(
            m.max_speed,
            vec![4.0, 3.0],
            "speeds of dry samples do not count"
        );
        // 0.2 × 3.0 is 0.6000000000000001 in f64
        for (got, want) in m.max_depth_speed.iter().zip([0.4, 0.6]) {
            assert!((got - want).abs() < 1e-15, "{:?}", m.max_depth_speed);
        }
        assert_eq!(m.max_surface, vec![1.3, 2.6]);
        let r = m.rasters();
        assert_eq!(r[0].2.values, vec![0.3, 0.6]);
        let never = FloodMaps::new(&grid, 0.01);
        assert!(never
            .rasters()
            .iter()
            .all(|(_, _, r)| r.values == vec![NODATA; 2]));
    }
}
