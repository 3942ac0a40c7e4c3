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
    /// The own-scale bed tabulated on a lattice (`None`: every reading sums the bottom
    /// particles).
    lattice: Option<BedLattice<D>>,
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
    /// Lay out the bottom particles for the sweep; with `lattice`, also tabulate the bed at
    /// their own scale on a [`BedLattice`].
    pub(crate) fn new(bot: &BottomParticles<D>, lattice: bool) -> Self {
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
        let mut sampler = BedSampler {
            points_per_cell,
            points,
            grid,
            position_of,
            reach,
            margin: STENCIL_MARGIN * reach,
            stencils: Vec::new(),
            lattice: None,
        };
        let h_b_min = bot.h.iter().cloned().fold(f64::INFINITY, f64::min);
        let spacing_max = bot
            .area
            .iter()
            .map(|a| a.powf(1.0 / D as f64))
            .fold(0.0, f64::max);
        if lattice && !bot.is_empty() && h_b_min >= LATTICE_MIN_WIDTH * spacing_max {
            let lattice = BedLattice::build(&sampler, &bot.x, h_b_min);
            sampler.lattice = lattice.worth_keeping().then_some(lattice);
        }
        sampler
    }

    /// The bed at `x` from the bottom particles themselves, at their own scale (what a
    /// lattice node holds); `scratch` holds the caller's reusable buffers.
    fn sample_direct(&self, x: &Vector<D>, scratch: &mut DirectScratch<D>) -> Option<BedSample<D>> {
        let radius = self.reach * (1.0 + 1e-9);
        let (near, hits) = scratch;
        near.clear();
        self.grid.for_each_candidate(x, radius, |k| {
            let p = self.position_of[k];
            if (x - self.points[p as usize].x).norm_squared() < radius * radius {
                near.push(p);
            }
        });
        near.sort_unstable();
        sample_one(&self.points, near, x, hits, |pt| pt.reading)
    }

    /// How many lattice cells read the bed from the lattice, and how many fall back to the
    /// bottom particles (`None`: no lattice).
    pub(crate) fn lattice_cells(&self) -> Option<(usize, usize)> {
        self.lattice.as_ref().map(|l| {
            let good = l.cell_ok.iter().filter(|&&ok| ok).count();
            (good, l.cell_ok.len() - good)
        })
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
    ///
    /// A particle read at the bottom particles' own scale takes the bed from the lattice
    /// where it has one and `direct` is false (see [`BedLattice`]); with `direct`, every
    /// reading sums the bottom particles.
    pub(crate) fn sample(
        &mut self,
        x: &[Vector<D>],
        widths: Option<&[f64]>,
        direct: bool,
    ) -> Vec<Option<BedSample<D>>> {
        self.stencils.resize_with(x.len(), Stencil::default);
        let (points, grid, position_of) = (&self.points, &self.grid, &self.position_of);
        let (reach, margin) = (self.reach, self.margin);
        let h_b_max = 0.5 * reach;
        let lattice = self.lattice.as_ref().filter(|_| !direct);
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
                if !wide {
                    if let Some(l) = lattice {
                        if let Some(b) = l.read(xi) {
                            return Some(b);
                        }
                    }
                }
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

/// One bottom particle the first pass of [`sample_one`] found within reach: its position in
/// the point array, `x_i − x_k`, `r²` and `(dW/dr)/r`.
type Hit<const D: usize> = (u32, Vector<D>, f64, f64);

/// Buffers of [`BedSampler::sample_direct`], kept per worker thread: the bottom particles
/// within reach, and [`sample_one`]'s hits.
type DirectScratch<const D: usize> = (Vec<u32>, Vec<Hit<D>>);

/// The bed at `xi` from the bottom particles of one stencil, each read with the kernel
/// constants `read` gives it (generic, so the reading at the bottom particles' own scale
/// pays nothing for the other).
#[inline(always)]
fn sample_one<const D: usize>(
    points: &[BedPoint<D>],
    stencil: &[u32],
    xi: &Vector<D>,
    hits: &mut Vec<Hit<D>>,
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

/// Lattice spacing as a fraction of the narrowest `h_b`. The direct sums vary over `h_b` (and
/// ripple at the bottom particles' spacing); at `h_b/12` the interpolation of a bump 0.3 m
/// high under kernels 4.8 spacings wide is within 2e-6 m and a slope of 5e-5 of them.
const LATTICE_NODES_PER_H: f64 = 12.0;
/// At most this many nodes per bottom particle (memory and build time stay of the order of
/// the bed's own); a wider spacing is taken where `h_b/12` would give more.
const LATTICE_MAX_NODES_PER_BOTTOM: f64 = 8.0;
/// A lattice cell serves readings only where its interpolation agrees with the direct sums at
/// three probe points (the centre and two quarter points on the diagonal), field by field:
/// elevation within this fraction of the narrowest `h_b`, ...
const LATTICE_TOL_ELEVATION: f64 = 1e-5;
/// ... slope within this plus [`LATTICE_TOL_RELATIVE`] of the slope there, Hessian within
/// [`LATTICE_TOL_RELATIVE`] over the narrowest `h_b` plus ten times that of the largest
/// Hessian entry there (the Hessian enters only as `vᵀHv` against `g`), ...
const LATTICE_TOL_SLOPE: f64 = 1e-5;
/// ... and Manning n within this fraction of the largest n (exactly, where every n is zero).
const LATTICE_TOL_RELATIVE: f64 = 1e-4;
/// A lattice is built only where every `h_b` is at least this many bottom-particle spacings:
/// narrower kernels (`h_b = 1.2 Δb`, as from a raster or the shipped analytic beds) leave
/// detail at the spacing itself in the direct sums, which no lattice coarser than the bottom
/// particles follows (Thacker, the shipped lakes and the valley raster: under 1 % of the
/// cells agreed; Okushiri: 2 %, the flat offshore part), and a large raster would pay the
/// build for nothing.
const LATTICE_MIN_WIDTH: f64 = 2.0;
/// The lattice is dropped when fewer than this fraction of its cells serve.
const LATTICE_MIN_SERVING: f64 = 0.01;

/// The bed at the bottom particles' own scale tabulated on a regular lattice, so that a fluid
/// particle reads it from the `4^D` nodes around it instead of summing the bottom particles
/// within `2 h_b` every step (on CADAM's smoothed step, `h_b = 4.8 Δb`, about 290 of them).
///
/// Each node holds the direct sums of [`sample_one`] there: elevation, Manning n, corrected
/// gradient and Hessian; a reading interpolates each field with Catmull–Rom cubics (exact for
/// quadratics, continuous with a continuous first derivative). A cell serves readings only
/// where its interpolation agrees with the direct sums at its probe points to the
/// `LATTICE_TOL_*` bounds; every other reading (cells at the bed's outer edge or over detail
/// at the bottom particles' own spacing, positions outside the lattice, a fluid particle read
/// at a wider scale) sums the bottom particles as before. The lattice is a function of the
/// bottom particles alone, built the same way on every start and resume, so readings are the
/// same bits for any thread count and after any restart.
struct BedLattice<const D: usize> {
    origin: Vector<D>,
    inv_spacing: f64,
    counts: [usize; D],
    /// Index step of each axis (axis 0 fastest).
    strides: [usize; D],
    /// The direct sums at each node; `elevation` is NaN where no bottom particle reaches.
    nodes: Vec<BedSample<D>>,
    /// For each node, whether the cell with that node as its lower corner serves readings
    /// (false where the `4^D` nodes round it are not all inside and defined).
    cell_ok: Vec<bool>,
}

impl<const D: usize> BedLattice<D> {
    /// Tabulate `sampler`'s own-scale bed over the box the bottom particles `x` reach.
    fn build(sampler: &BedSampler<D>, x: &[Vector<D>], h_b_min: f64) -> Self {
        let reach = sampler.reach;
        let mut lo = Vector::<D>::repeat(f64::INFINITY);
        let mut hi = Vector::<D>::repeat(f64::NEG_INFINITY);
        for p in x {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let origin = lo.add_scalar(-reach);
        let extent = (hi - lo).add_scalar(2.0 * reach);
        let mut spacing = h_b_min / LATTICE_NODES_PER_H;
        let cap = LATTICE_MAX_NODES_PER_BOTTOM * x.len() as f64;
        let nodes_at = |s: f64| extent.iter().map(|e| (e / s).ceil() + 1.0).product::<f64>();
        if nodes_at(spacing) > cap {
            spacing = (extent.iter().product::<f64>() / cap).powf(1.0 / D as f64);
            while nodes_at(spacing) > cap {
                spacing *= 1.01;
            }
        }
        let mut counts = [0usize; D];
        let mut strides = [0usize; D];
        let mut stride = 1;
        for d in 0..D {
            counts[d] = (extent[d] / spacing).ceil() as usize + 1;
            strides[d] = stride;
            stride *= counts[d];
        }
        let total = stride;
        let position = |idx: usize, offset: f64| {
            let mut p = origin;
            for d in 0..D {
                p[d] += ((idx / strides[d]) % counts[d]) as f64 * spacing + offset;
            }
            p
        };
        let undefined = || BedSample {
            elevation: f64::NAN,
            manning: 0.0,
            gradient: Vector::<D>::zeros(),
            hessian: Matrix::<D>::zeros(),
        };
        let nodes: Vec<BedSample<D>> = (0..total)
            .into_par_iter()
            .with_min_len(PAR_GRAIN)
            .map_init(DirectScratch::default, |scratch, idx| {
                sampler
                    .sample_direct(&position(idx, 0.0), scratch)
                    .unwrap_or_else(undefined)
            })
            .collect();
        let n_max = nodes.iter().map(|n| n.manning).fold(0.0, f64::max);
        let mut lattice = BedLattice {
            origin,
            inv_spacing: 1.0 / spacing,
            counts,
            strides,
            nodes,
            cell_ok: Vec::new(),
        };
        let tol_b = LATTICE_TOL_ELEVATION * h_b_min;
        let tol_n = LATTICE_TOL_RELATIVE * n_max;
        let cell_ok = (0..total)
            .into_par_iter()
            .with_min_len(PAR_GRAIN)
            .map_init(DirectScratch::default, |scratch, idx| {
                let inside = (0..D).all(|d| {
                    let k = (idx / strides[d]) % counts[d];
                    k >= 1 && k + 2 < counts[d]
                });
                let corners_defined = inside
                    && (0..1usize << (2 * D))
                        .all(|c| !lattice.nodes[lattice.node_round(idx, c)].elevation.is_nan());
                if !corners_defined {
                    return false;
                }
                // the centre first (the interpolation's error peaks there)
                let probes = [[0.5; D], [0.25; D], [0.75; D]];
                probes.into_iter().all(|t| {
                    let mut at = position(idx, 0.0);
                    for d in 0..D {
                        at[d] += t[d] * spacing;
                    }
                    let Some(direct) = sampler.sample_direct(&at, scratch) else {
                        return false;
                    };
                    let read = lattice.interpolate(idx, &t);
                    let tol_slope =
                        LATTICE_TOL_SLOPE + LATTICE_TOL_RELATIVE * direct.gradient.amax();
                    let tol_hess = LATTICE_TOL_RELATIVE / h_b_min
                        + 10.0 * LATTICE_TOL_RELATIVE * direct.hessian.amax();
                    (read.elevation - direct.elevation).abs() <= tol_b
                        && (read.gradient - direct.gradient).amax() <= tol_slope
                        && (read.hessian - direct.hessian).amax() <= tol_hess
                        && (read.manning - direct.manning).abs() <= tol_n
                })
            })
            .collect();
        lattice.cell_ok = cell_ok;
        lattice
    }

    /// Whether enough cells serve for the lattice to be worth its memory (a bed with detail
    /// at the bottom particles' own spacing, `h_b ≈ 1.2 Δb`, is too rough for any lattice
    /// coarser than the bottom particles: almost every cell falls back).
    fn worth_keeping(&self) -> bool {
        let good = self.cell_ok.iter().filter(|&&ok| ok).count();
        good as f64 >= LATTICE_MIN_SERVING * self.cell_ok.len() as f64
    }

    /// Index of node `c` of the `4^D` round the cell at node `base`: two bits per axis, the
    /// offset along it plus one (`0` is the node before the cell, `3` the second after).
    #[inline(always)]
    fn node_round(&self, base: usize, c: usize) -> usize {
        self.strides
            .iter()
            .enumerate()
            .fold(base, |n, (d, s)| n + ((c >> (2 * d)) & 3) * s - s)
    }

    /// The bed at `x` from the lattice, or `None` where the lattice does not serve (outside
    /// it, or a cell that failed its check).
    #[inline]
    fn read(&self, x: &Vector<D>) -> Option<BedSample<D>> {
        let mut base = 0;
        let mut t = [0.0; D];
        for d in 0..D {
            let s = (x[d] - self.origin[d]) * self.inv_spacing;
            let c = s.floor();
            // also false for a NaN position
            if !(c >= 1.0 && c + 2.0 < self.counts[d] as f64) {
                return None;
            }
            base += c as usize * self.strides[d];
            t[d] = s - c;
        }
        self.cell_ok[base].then(|| self.interpolate(base, &t))
    }

    /// Catmull–Rom interpolation of every field from the `4^D` nodes round the cell at node
    /// `base`, at fractional position `t` in it.
    #[inline(always)]
    fn interpolate(&self, base: usize, t: &[f64; D]) -> BedSample<D> {
        let weights: [[f64; 4]; D] = std::array::from_fn(|d| {
            let t = t[d];
            let (t2, t3) = (t * t, t * t * t);
            [
                0.5 * (-t3 + 2.0 * t2 - t),
                0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
                0.5 * (-3.0 * t3 + 4.0 * t2 + t),
                0.5 * (t3 - t2),
            ]
        });
        let mut out = BedSample {
            elevation: 0.0,
            manning: 0.0,
            gradient: Vector::<D>::zeros(),
            hessian: Matrix::<D>::zeros(),
        };
        for c in 0..1usize << (2 * D) {
            let w: f64 = weights
                .iter()
                .enumerate()
                .map(|(d, wd)| wd[(c >> (2 * d)) & 3])
                .product();
            let n = &self.nodes[self.node_round(base, c)];
            out.elevation += w * n.elevation;
            out.gradient += n.gradient * w;
            out.hessian += n.hessian * w;
            out.manning += w * n.manning;
        }
        out
    }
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
        let mut s = BedSampler::new(&bot, false);
        // the elevations at `x` read with `widths`
        let mut elevations = |widths: Option<&[f64]>| -> Vec<f64> {
            s.sample(&x, widths, false)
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

    /// Bottom particles on an `n × n` lattice at spacing `db`, `h_b = coef·db`, elevation `b`.
    fn bed_2d(n: usize, db: f64, coef: f64, b: impl Fn(f64, f64) -> f64) -> BottomParticles<2> {
        let x: Vec<Vector<2>> = (0..n * n)
            .map(|k| Vector::<2>::new(((k % n) as f64 + 0.5) * db, ((k / n) as f64 + 0.5) * db))
            .collect();
        BottomParticles {
            elevation: x.iter().map(|p| b(p[0], p[1])).collect(),
            manning: vec![0.01; n * n],
            h: vec![coef * db; n * n],
            area: vec![db * db; n * n],
            x,
        }
    }

    /// Points scattered over `[lo, hi]²` (a fixed low-discrepancy sequence).
    fn scattered(count: usize, lo: f64, hi: f64) -> Vec<Vector<2>> {
        (0..count)
            .map(|k| {
                let (u, v) = (
                    (k as f64 * 0.754_877_666).fract(),
                    (k as f64 * 0.569_840_29).fract(),
                );
                Vector::<2>::new(lo + (hi - lo) * u, lo + (hi - lo) * v)
            })
            .collect()
    }

    #[test]
    fn the_lattice_reads_a_smooth_wide_bed_within_its_bounds_and_leaves_a_rough_bed_alone() {
        // CADAM's kind of bed: kernels 4.8 spacings wide over a bump 0.3 m high, 0.5 m across
        let h_b = 4.8 * 0.05;
        let bot = bed_2d(60, 0.05, 4.8, |x, y| {
            0.3 * (-((x - 1.5).powi(2) + (y - 1.5).powi(2)) / 0.25).exp()
        });
        let x = scattered(2000, 0.6, 2.4);
        let direct = BedSampler::new(&bot, false).sample(&x, None, false);
        let mut with = BedSampler::new(&bot, true);
        let (serve, fall_back) = with
            .lattice_cells()
            .expect("a smooth bed keeps its lattice");
        // (the cells round the edge, where the bed sums thin out, fall back)
        assert!(
            serve > fall_back / 4,
            "{serve} cells serve, {fall_back} fall back"
        );
        let read = with.sample(&x, None, false);
        // and `direct` bypasses it: the bits of the sums
        let bypass = with.sample(&x, None, true);
        let mut from_lattice = 0;
        for ((d, l), b) in direct.iter().zip(&read).zip(&bypass) {
            let (d, l, b) = (
                d.as_ref().unwrap(),
                l.as_ref().unwrap(),
                b.as_ref().unwrap(),
            );
            assert_eq!(
                (d.elevation, d.gradient, d.hessian),
                (b.elevation, b.gradient, b.hessian)
            );
            if l.elevation != d.elevation {
                from_lattice += 1;
            }

            // the probe bounds, with room for points away from the probes
            assert!((l.elevation - d.elevation).abs() <= 4.0 * LATTICE_TOL_ELEVATION * h_b);
            assert!((l.gradient - d.gradient).amax() <= 4.0 * LATTICE_TOL_SLOPE);
            assert!((l.hessian - d.hessian).amax() <= 4.0 * LATTICE_TOL_RELATIVE / h_b);
            assert!((l.manning - d.manning).abs() <= 1e-12);
        }
        assert!(
            from_lattice > x.len() / 2,
            "{from_lattice} of {} read from the lattice",
            x.len()
        );

        // a bed with detail at its own spacing (h_b = 1.2 Δb, as from a raster): narrower than
        // LATTICE_MIN_WIDTH spacings, so no lattice is built and the readings are the sums'
        let bot = bed_2d(60, 0.05, 1.2, |x, y| {
            0.05 * ((37.0 * x).sin() * (41.0 * y).cos())
        });
        let mut rough = BedSampler::new(&bot, true);
        assert_eq!(rough.lattice_cells(), None);
        let direct = BedSampler::new(&bot, false).sample(&x, None, false);
        for (d, l) in direct.iter().zip(&rough.sample(&x, None, false)) {
            let (d, l) = (d.as_ref().unwrap(), l.as_ref().unwrap());
            assert_eq!((d.elevation, d.gradient), (l.elevation, l.gradient));
        }
    }
}
