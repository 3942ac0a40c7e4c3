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
/// A fluid particle reads the bed at its own scale only where its `h0` exceeds the widest
/// `h_b` by more than this factor: a bed generated at about the fluid's spacing (the humps,
/// where `h_b` and `h0` differ by 2e-4 from rounding the two lattices to their domains) keeps
/// the bottom particles' own reading, and its bits.
const FLUID_SCALE_ONSET: f64 = 1.1;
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
    /// The kernel constants of `h_b`.
    reading: Reading,
}

/// The kernel constants a bottom particle is read with: those of its own `h_b`, or of the
/// fluid particle's wider `h` (see [`BedSampler::sample`]).
#[derive(Clone, Copy, Debug)]
struct Reading {
    /// The kernel's `h`.
    h: f64,
    /// `4 h²`, the squared support radius.
    support2: f64,
    /// `σ_D / h^D`.
    w_scale: f64,
    /// `σ_D / (h^D h)`.
    dw_scale: f64,
    /// `0.01 h²`, the Hessian's regularisation.
    eta2: f64,
}

/// The bottom particles within reach of one fluid particle's anchor, as positions in the
/// cell-ordered point array (ascending, so the sums keep the grid's visiting order).
#[derive(Clone, Debug, Default)]
struct Stencil<const D: usize> {
    anchor: Option<Vector<D>>,
    /// The kernel width the stencil was gathered for (`0`: the bottom particles' own).
    width: f64,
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
                    reading: Reading {
                        h,
                        support2: 4.0 * h * h,
                        w_scale: sigma::<D>() / h_pow::<D>(h),
                        dw_scale: sigma::<D>() / (h_pow::<D>(h) * h),
                        eta2: 0.01 * h * h,
                    },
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
    ///
    /// With `widths`, fluid particle `i` sees the bed through kernels at least `widths[i]`
    /// wide: a bottom particle narrower than that is read with `h = widths[i]` instead of its
    /// own `h_b`. The fluid cannot resolve a bed feature narrower than its own `h` (a step
    /// sharper than the kernel makes the mass balance of a lake at rest oscillate from
    /// particle to particle, and the balanced form then grows a mode at the step); reading
    /// the bed at the fluid's scale removes what it cannot resolve. Where `widths[i]` is at
    /// most [`FLUID_SCALE_ONSET`] times the widest `h_b` the sums are the same bits as
    /// without.
    pub(crate) fn sample(
        &mut self,
        x: &[Vector<D>],
        widths: Option<&[f64]>,
    ) -> Vec<Option<BedSample<D>>> {
        self.stencils.resize_with(x.len(), Stencil::default);
        let (points, grid, position_of) = (&self.points, &self.grid, &self.position_of);
        let (reach, margin) = (self.reach, self.margin);
        let h_b_max = 0.5 * reach;
        type Hit<const D: usize> = (u32, Vector<D>, f64, f64);
        x.par_iter()
            .zip(self.stencils.par_iter_mut())
            .enumerate()
            .with_min_len(PAR_GRAIN)
            .map_init(Vec::<Hit<D>>::new, |hits, (i, (xi, stencil))| {
                // the width this particle reads the bed with (0: each bottom particle's own)
                let width = widths
                    .map(|w| w[i])
                    .filter(|&w| w > FLUID_SCALE_ONSET * h_b_max)
                    .unwrap_or(0.0);
                let wide = width > 0.0;
                let moved = stencil.width != width
                    || stencil
                        .anchor
                        .is_none_or(|a| (xi - a).norm_squared() >= margin * margin);
                if moved {
                    // every bottom particle within reach of any point within the margin (and
                    // a hair more, so rounding in the distances can never drop one)
                    let radius = (reach.max(2.0 * width) + margin) * (1.0 + 1e-9);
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
                    stencil.width = width;
                }
                // the kernel constants of a bottom particle narrower than `width`, read at it
                let widened = wide.then(|| Reading {
                    h: width,
                    support2: 4.0 * width * width,
                    w_scale: sigma::<D>() / h_pow::<D>(width),
                    dw_scale: sigma::<D>() / (h_pow::<D>(width) * width),
                    eta2: 0.01 * width * width,
                });
                match widened {
                    Some(w) => sample_one(points, &stencil.points, xi, hits, |pt| {
                        if pt.h < w.h {
                            w
                        } else {
                            pt.reading
                        }
                    }),
                    None => sample_one(points, &stencil.points, xi, hits, |pt| pt.reading),
                }
            })
            .collect()
    }
}

/// The bed at `xi` from the bottom particles of one stencil, each read with the kernel
/// constants `read` gives it (generic, so the reading at the bottom particles' own scale
/// pays nothing for the other).
#[inline(always)]
fn sample_one<const D: usize>(
    points: &[BedPoint<D>],
    stencil: &[u32],
    xi: &Vector<D>,
    hits: &mut Vec<(u32, Vector<D>, f64, f64)>,
    read: impl Fn(&BedPoint<D>) -> Reading,
) -> Option<BedSample<D>> {
    let dplus2 = (D + 2) as f64;
    hits.clear();
    let (mut s0, mut sb, mut sn) = (0.0, 0.0, 0.0);
    let mut m = Matrix::<D>::zeros();
    // one pass over the stencil; the second (gradient, Hessian) reuses the hits
    for &k in stencil {
        let pt = &points[k as usize];
        let c = read(pt);
        let rv = xi - pt.x;
        let r2 = rv.norm_squared();
        if r2 < c.support2 {
            let r = r2.sqrt();
            let q = r / c.h;
            let vw = pt.area * w_scaled(q, c.w_scale);
            s0 += vw;
            sb += pt.elevation * vw;
            sn += pt.manning * vw;
            if r2 >= COINCIDENT {
                let slope = dw_dr_scaled(q, c.dw_scale);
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
        let eta2 = read(pt).eta2;
        let lg = l * (rv * slope_over_r);
        let db = pt.elevation - b;
        gb += lg * (pt.area * db);
        let fk = -db * rv.dot(&lg) / (r2 + eta2);
        hess += (rv * rv.transpose() * (dplus2 / (r2 + eta2)) - Matrix::<D>::identity())
            * (pt.area * fk);
    }
    Some(BedSample {
        elevation: b,
        manning: sn / s0,
        gradient: gb,
        hessian: hess,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bottom particles on a line at spacing `db` (h_b = 1.2 db) carrying a step of 0.25 m at
    /// x = 1.1.
    fn step_bed(db: f64) -> BottomParticles<1> {
        let n = (2.2 / db).round() as usize;
        let x: Vec<Vector<1>> = (0..n)
            .map(|i| Vector::<1>::new((i as f64 + 0.5) * db))
            .collect();
        BottomParticles {
            elevation: x
                .iter()
                .map(|x| if x[0] > 1.1 { 0.25 } else { 0.0 })
                .collect(),
            manning: vec![0.0; n],
            h: vec![1.2 * db; n],
            area: vec![db; n],
            x,
        }
    }

    #[test]
    fn a_width_no_wider_than_h_b_gives_the_same_bits_and_a_wider_one_smooths_the_step() {
        let bot = step_bed(0.02);
        let x: Vec<Vector<1>> = (0..40)
            .map(|i| Vector::<1>::new(0.9 + 0.01 * i as f64))
            .collect();
        let mut s = BedSampler::new(&bot);
        // the elevations at `x` read with `widths`
        let mut elevations = |widths: Option<&[f64]>| -> Vec<f64> {
            s.sample(&x, widths)
                .iter()
                .map(|b| b.as_ref().expect("inside the bed").elevation)
                .collect()
        };
        let own = elevations(None);
        // widths up to 10 % above h_b change nothing
        assert_eq!(own, elevations(Some(&vec![1.09 * 1.2 * 0.02; x.len()])));
        // at twice h_b the step spreads over twice the distance: at 0.04 from the step the
        // own-scale bed is flat, the fluid-scale bed is not yet
        let smooth = elevations(Some(&vec![2.0 * 1.2 * 0.02; x.len()]));
        // and back at the own scale the stencils are rebuilt: the first bits again
        let back = elevations(None);
        let at = |v: &[f64], xq: f64| {
            let k = x.iter().position(|p| (p[0] - xq).abs() < 1e-9).unwrap();
            v[k]
        };
        assert_eq!(at(&own, 1.15), 0.25);
        assert!(at(&smooth, 1.15) < 0.25 - 1e-3, "{}", at(&smooth, 1.15));
        assert!(at(&smooth, 1.05) > 1e-3, "{}", at(&smooth, 1.05));
        assert_eq!(own, back);
    }
}
