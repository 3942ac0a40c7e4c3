//! The bed under the fluid particles: Shepard elevation and Manning n, corrected bed gradient
//! and Hessian from the bottom particles (SCHEME.md §5.2), with the bottom particles laid out
//! for the sweep and a stencil per fluid particle kept between steps.
//!
//! The bottom particles never move, so what changes from step to step is only which of them a
//! fluid particle reaches. Each fluid particle keeps the bottom particles within the bed's
//! reach plus a margin of where it stood when its stencil was built; while it stays within
//! that margin the stencil still holds every bottom particle it reaches, and it is rebuilt
//! only when the particle has moved further. The sums run over the stencil in the bed grid's
//! cell order — the order a fresh grid query visits them in — and each term is computed with
//! the same operations as the kernel functions in [`crate::kernel`], so the results are the
//! same bits as a grid query every step, for any stencil history, thread count or resume.

use crate::kernel::{dw_dr_scaled, h_pow, sigma, w_scaled};
use crate::neighbours::CellGrid;
use crate::state::{BottomParticles, Matrix, Vector};
use crate::PAR_GRAIN;
use rayon::prelude::*;

/// Stencil margin as a fraction of the bed's reach `2 h_b,max`: a stencil is rebuilt after its
/// particle has moved this far, and holds the bottom particles within `(1 + margin)` reaches.
const STENCIL_MARGIN: f64 = 0.25;
/// Squared distance below which a bottom particle counts as under the fluid particle (no
/// gradient term), as in the solver's pair loops.
const COINCIDENT: f64 = 1e-24;

/// One bottom particle with the kernel constants of its own `h`, in the grid's cell order.
#[derive(Clone, Copy, Debug)]
struct BedPoint<const D: usize> {
    x: Vector<D>,
    elevation: f64,
    manning: f64,
    area: f64,
    /// `h_b`.
    h: f64,
    /// `4 h_b²`, the squared support radius.
    support2: f64,
    /// `σ_D / h_b^D`.
    w_scale: f64,
    /// `σ_D / (h_b^D h_b)`.
    dw_scale: f64,
    /// `0.01 h_b²`, the Hessian's regularisation.
    eta2: f64,
}

/// The bottom particles within reach of one fluid particle's anchor, as positions in the
/// cell-ordered point array (ascending, so the sums keep the grid's visiting order).
#[derive(Clone, Debug, Default)]
struct Stencil<const D: usize> {
    anchor: Option<Vector<D>>,
    points: Vec<u32>,
}

/// The bed as the fluid sweep reads it: bottom particles in cell order, their grid, and one
/// stencil per fluid particle index (a cache: never checkpointed, rebuilt on demand).
pub(crate) struct BedSampler<const D: usize> {
    points: Vec<BedPoint<D>>,
    /// Grid over the bottom particles' positions (also used by the front terms).
    grid: CellGrid<D>,
    /// Position in `points` of each bottom particle.
    position_of: Vec<u32>,
    /// `2 h_b,max`: no bottom particle reaches further.
    reach: f64,
    /// Distance a fluid particle may move before its stencil is rebuilt.
    margin: f64,
    stencils: Vec<Stencil<D>>,
    /// Mean number of bottom particles per occupied grid cell (to cost a grid query).
    points_per_cell: f64,
}

/// What the bed sweep gives one fluid particle.
pub(crate) struct BedSample<const D: usize> {
    /// Shepard elevation.
    pub elevation: f64,
    /// Shepard Manning n.
    pub manning: f64,
    /// Corrected bed gradient.
    pub gradient: Vector<D>,
    /// Bed Hessian.
    pub hessian: Matrix<D>,
}

impl<const D: usize> BedSampler<D> {
    /// Lay out the bottom particles for the sweep.
    pub(crate) fn new(bot: &BottomParticles<D>) -> Self {
        let h_max = bot.h.iter().cloned().fold(0.0, f64::max);
        let grid = CellGrid::build(&bot.x, h_max);
        let reach = 2.0 * h_max;
        // every bottom particle, in the order a grid query visits them
        let mut position_of = vec![0u32; bot.len()];
        let points = grid
            .order()
            .iter()
            .enumerate()
            .map(|(p, &k)| {
                let k = k as usize;
                position_of[k] = p as u32;
                let h = bot.h[k];
                BedPoint {
                    x: bot.x[k],
                    elevation: bot.elevation[k],
                    manning: bot.manning[k],
                    area: bot.area[k],
                    h,
                    support2: 4.0 * h * h,
                    w_scale: sigma::<D>() / h_pow::<D>(h),
                    dw_scale: sigma::<D>() / (h_pow::<D>(h) * h),
                    eta2: 0.01 * h * h,
                }
            })
            .collect();
        let points_per_cell = bot.len() as f64 / grid.occupied_cells().max(1) as f64;
        BedSampler {
            points_per_cell,
            points,
            grid,
            position_of,
            reach,
            margin: STENCIL_MARGIN * reach,
            stencils: Vec::new(),
        }
    }

    /// The grid over the bottom particles (indices are those of [`BottomParticles`]).
    pub(crate) fn grid(&self) -> &CellGrid<D> {
        &self.grid
    }

    /// Call `mark(k)` for every bottom particle `k` (an index of [`BottomParticles`]) closer
    /// than `radius` to `x`, where `x` is fluid particle `i`'s position. Uses `i`'s stencil
    /// when it is still valid there and covers `radius`, else the grid; a particle may be
    /// marked more than once, so `mark` must be an idempotent OR.
    pub(crate) fn for_each_within(
        &self,
        i: usize,
        x: &Vector<D>,
        radius: f64,
        mut mark: impl FnMut(usize),
    ) {
        let r2max = radius * radius;
        // the stencil holds everything within the bed's reach: worth scanning instead of the
        // grid only when the grid query would visit more points (a fluid h well below the
        // bottom particles' reach, as in a smooth bed of wide kernels, favours the grid)
        let cells_visited =
            (2.0 * (radius / self.grid.cell()).ceil().max(1.0) + 1.0).powi(D as i32);
        let grid_points = cells_visited * self.points_per_cell;
        let stencil = self.stencils.get(i).and_then(|s| {
            let a = s.anchor?;
            let valid = (x - a).norm_squared() < self.margin * self.margin;
            (valid && radius <= self.reach && (s.points.len() as f64) < grid_points).then_some(s)
        });
        match stencil {
            Some(s) => {
                for &p in &s.points {
                    if (x - self.points[p as usize].x).norm_squared() < r2max {
                        mark(self.grid.order()[p as usize] as usize);
                    }
                }
            }
            None => self.grid.for_each_candidate(x, radius, |k| {
                if (x - self.points[self.position_of[k] as usize].x).norm_squared() < r2max {
                    mark(k);
                }
            }),
        }
    }

    /// The bed at every position of `x`; `None` where no bottom particle reaches.
    pub(crate) fn sample(&mut self, x: &[Vector<D>]) -> Vec<Option<BedSample<D>>> {
        self.stencils.resize_with(x.len(), Stencil::default);
        let (points, grid, position_of) = (&self.points, &self.grid, &self.position_of);
        let (reach, margin) = (self.reach, self.margin);
        let dplus2 = (D + 2) as f64;
        type Hit<const D: usize> = (u32, Vector<D>, f64, f64);
        x.par_iter()
            .zip(self.stencils.par_iter_mut())
            .with_min_len(PAR_GRAIN)
            .map_init(Vec::<Hit<D>>::new, |hits, (xi, stencil)| {
                let moved = stencil
                    .anchor
                    .is_none_or(|a| (xi - a).norm_squared() >= margin * margin);
                if moved {
                    // every bottom particle within reach of any point within the margin (and
                    // a hair more, so rounding in the distances can never drop one)
                    let radius = (reach + margin) * (1.0 + 1e-9);
                    stencil.points.clear();
                    grid.for_each_candidate(xi, radius, |k| {
                        if (xi - points[position_of[k] as usize].x).norm_squared() < radius * radius
                        {
                            stencil.points.push(position_of[k]);
                        }
                    });
                    // the grid visits cells, the sums want the one global order
                    stencil.points.sort_unstable();
                    stencil.anchor = Some(*xi);
                }
                hits.clear();
                let (mut s0, mut sb, mut sn) = (0.0, 0.0, 0.0);
                let mut m = Matrix::<D>::zeros();
                // one pass over the stencil; the second (gradient, Hessian) reuses the hits
                for &k in &stencil.points {
                    let pt = &points[k as usize];
                    let rv = xi - pt.x;
                    let r2 = rv.norm_squared();
                    if r2 < pt.support2 {
                        let r = r2.sqrt();
                        let q = r / pt.h;
                        let vw = pt.area * w_scaled(q, pt.w_scale);
                        s0 += vw;
                        sb += pt.elevation * vw;
                        sn += pt.manning * vw;
                        if r2 >= COINCIDENT {
                            let slope = dw_dr_scaled(q, pt.dw_scale);
                            let grad = rv * (pt.area * slope / r);
                            m += grad * (-rv).transpose();
                            hits.push((k, rv, r2, slope / r));
                        }
                    }
                }
                if s0 <= 0.0 {
                    return None;
                }
                let b = sb / s0;
                let l = crate::solver::correction(&m).unwrap_or_else(Matrix::<D>::identity);
                let mut gb = Vector::<D>::zeros();
                let mut hess = Matrix::<D>::zeros();
                for &(k, rv, r2, slope_over_r) in hits.iter() {
                    let pt = &points[k as usize];
                    let lg = l * (rv * slope_over_r);
                    let db = pt.elevation - b;
                    gb += lg * (pt.area * db);
                    let fk = -db * rv.dot(&lg) / (r2 + pt.eta2);
                    hess += (rv * rv.transpose() * (dplus2 / (r2 + pt.eta2))
                        - Matrix::<D>::identity())
                        * (pt.area * fk);
                }
                Some(BedSample {
                    elevation: b,
                    manning: sn / s0,
                    gradient: gb,
                    hessian: hess,
                })
            })
            .collect()
    }
}
