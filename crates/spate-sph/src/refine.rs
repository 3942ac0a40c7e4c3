//! Variable resolution: particle splitting (SCHEME.md §9.1–9.2) and merging (§9.3).
//!
//! **Splitting.** After the drift, a particle whose area `A = m/ρ` exceeds the limit of the
//! refinement cell it is in (and whose depth exceeds `min_depth`) is replaced by a family: in
//! 2-D the mother stays at `x` as the centre daughter and six daughters sit on a hexagon of
//! radius `ε h`; in 1-D two daughters sit at `x ± ε h`. The reference turns every hexagon to
//! the flow direction ([`SplitOrientation::Velocity`]); on a lattice in a uniform flow that puts
//! a vertex of each of two neighbouring mothers (about `0.83 h` apart) `0.03 h` from each
//! other. By default ([`SplitOrientation::Spread`]) each hexagon takes, of twelve turns within
//! 60° of the flow's, the one whose vertices stand farthest from the particles around it and
//! from the daughters of the mothers split before it in the same step. Every
//! daughter gets `h = α h`, `h0 = α h0` (ρ0 unchanged), the mother's velocity and predicted
//! density. Masses are `λ_v m` for each vertex and `λ_c m = (1 − nλ_v) m` for the centre, so a
//! split conserves mass exactly up to one rounding (recorded in the ledger as
//! [`RefinementLog::split_residual`]). The weight `λ_v` is the one that makes the daughters'
//! kernel sum closest (least squares over the plane or the line) to the mother's:
//! [`vertex_weight`]; for ε = 0.4, α = 0.9 in 2-D it is the reference's 0.136882.
//! After that step's density solve the family's velocities are corrected so that each member
//! carries the same unit discharge and the family's `Σ d v A` (its momentum / ρw) is the
//! mother's ([`correct_velocities`]).
//!
//! New particles are appended in mother-index order, so the arrays (and the bits) do not
//! depend on the thread count. Their ids count up from [`RefinementLog::next_id`] (from
//! 2⁴⁰, so they never meet build-time or open-boundary ids).
//!
//! **Bounds.** A particle is not split when its vertex daughters would be lighter than the
//! mass floor (`min_mass`; the scene's `max_generations` sets it to `λ_v^G` times the
//! lightest initial particle), so splitting cannot run away; a split that would take the run
//! past its particle budget (`max_particles`) stops the run with [`BudgetExceeded`].
//!
//! **Merging.** Particles whose area is below the merge limit of their cell pair up when each
//! is the other's nearest such particle within `2h`; the pair becomes one particle at the
//! mass-weighted centre with the mass-weighted velocity and an `h` from matching its self
//! density to the pair's kernel sum there ([`merged_h`]). The merged particle takes the lower
//! index; the other is removed. A merged mass is never above `max_mass`, and particles split
//! in the same step do not merge.
//!
//! **Density.** With refinement on, the depth comes from the scatter form (each neighbour's
//! kernel with its own `h`) iterated as a global Jacobi fixed point (SCHEME.md §3.6):
//! [`scatter_density`].

use crate::kernel::{sigma, w, w0};
use crate::neighbours::{CellGrid, NeighbourLists};
use crate::open::OpenBoundaries;
use crate::solver::h_of_rho;
use crate::state::{Fluid, State, Vector};
use crate::walls::{GhostMass, WallShape, Walls};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// An axis-aligned box of the refinement grid and the area ratio it imposes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AreaBox {
    /// Lower corner (`D` components).
    pub min: Vec<f64>,
    /// Upper corner (`D` components).
    pub max: Vec<f64>,
    /// Limit on the particle area as a fraction of the reference area (largest initial area).
    pub ratio: f64,
}

/// Where on the refinement grid an area limit applies.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum AreaLimits {
    /// The same ratio everywhere in the domain (a flood does not know where it will go).
    Everywhere(f64),
    /// Only in cells whose centres lie strictly inside a box (the smallest ratio wins where
    /// boxes overlap); no limit elsewhere.
    Boxes(Vec<AreaBox>),
}

/// How a split turns its hexagon of vertex daughters (2-D; in 1-D they lie on the line).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum SplitOrientation {
    /// The reference's: a vertex along the mother's velocity (SCHEME.md §9.2).
    Velocity,
    /// Of [`SPREAD_TURNS`] turns `θ_v + k·60°/SPREAD_TURNS` (θ_v the velocity's), the one
    /// whose nearest vertex–particle distance is largest, counting the particles within
    /// `(1 + ε) h` of the mother and the daughters of mothers split before it this step
    /// (distances capped at `h`; ties keep the lower `k`, so `θ_v` wins where nothing is near).
    /// Against pairing of daughters (SCHEME.md pitfall 5).
    #[default]
    Spread,
}

/// Number of hexagon turns [`SplitOrientation::Spread`] tries (5° apart).
pub const SPREAD_TURNS: usize = 12;

/// Splitting constants.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitParams {
    /// ε: distance of the vertex daughters from the centre, in units of the mother's `h`.
    pub eta: f64,
    /// α: the daughters' `h` and `h0` as a fraction of the mother's.
    pub alpha: f64,
    /// Area limits (ratios of the reference area).
    pub limits: AreaLimits,
    /// Particles not deeper than this are not split (m).
    pub min_depth: f64,
    /// A particle is not split when its vertex daughters would be lighter than this (kg).
    pub min_mass: f64,
    /// λ_v from [`vertex_weight`] for `eta`, `alpha` and the dimension.
    pub vertex_weight: f64,
    /// How the hexagon of vertex daughters is turned (2-D).
    #[serde(default)]
    pub orientation: SplitOrientation,
}

/// Merging constants.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MergeParams {
    /// Area limits below which particles are merge candidates (ratios of the reference area).
    pub limits: AreaLimits,
    /// Particles not deeper than this are not merged (m).
    pub min_depth: f64,
    /// No merged particle is heavier than this (kg).
    pub max_mass: f64,
}

/// The refinement of a run: splitting and/or merging on a grid over the domain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Refinement {
    /// Origin of the refinement grid (the domain's lower corner).
    pub grid_origin: Vec<f64>,
    /// Cell size of the refinement grid per axis.
    pub grid_spacing: Vec<f64>,
    /// Upper corner of the gridded region (the domain's upper corner); no refinement outside.
    pub grid_end: Vec<f64>,
    /// Splitting, if on.
    pub split: Option<SplitParams>,
    /// Merging, if on.
    pub merge: Option<MergeParams>,
    /// Largest number of fluid particles the run may have.
    pub max_particles: usize,
    /// How the scatter depth solve picks the particles a pass sums ([`ScatterActiveSet`]).
    #[serde(default)]
    pub active_set: ScatterActiveSet,
}

/// Which particles a pass of the scatter depth solve ([`scatter_density`]) sums after the
/// first, besides the unconverged ones.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ScatterActiveSet {
    /// Those whose sum reads an unconverged particle's `h` (`r_ij < 2·h_j`, old or new), from
    /// exact distances: the solve can reuse the step's lists (default since 2026-12-25).
    #[default]
    Exact,
    /// Every neighbour in the unconverged particle's row of lists built fresh in the solve
    /// (`r < 2·1.25·max(h_i, h_j)` at the last build), as before 2026-12-25: kept so that a
    /// checkpoint written then resumes with the same bits.
    ListRows,
}

/// The refinement's part of the state: reference values and the ledger of splits and merges.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RefinementLog {
    /// Reference area `A_max,0` of the area ratios: the largest initial particle area at its
    /// nominal depth (`m/(ρw d0)`, set by the scene builder). The reference takes the area
    /// from the initial summation instead, which at a dry front or shoreline is up to about
    /// twice the interior's (a truncated kernel sum); "refine everywhere" would then wait
    /// until the interior particles had nearly doubled their area. If the builder leaves it
    /// at 0, initialisation sets the reference's value.
    pub reference_area: f64,
    /// Largest `h0` at build time (fixes the kill-box margin for resumed runs).
    pub initial_h0_max: f64,
    /// Lightest particle at build time (base of the generation cap).
    pub initial_min_mass: f64,
    /// Heaviest particle at build time (base of the merged-mass ceiling).
    pub initial_max_mass: f64,
    /// Number of particles split so far.
    pub splits: u64,
    /// Number of merges so far (each removes one particle).
    pub merges: u64,
    /// Σ over splits of `m − Σ daughters` (rounding only; the ledger keeps it so the mass
    /// balance is exact).
    pub split_residual: f64,
    /// Σ over merges of `m_a + m_b − m_M` (rounding only).
    pub merge_residual: f64,
    /// Id of the next particle made by splitting or merging.
    pub next_id: u64,
}

impl RefinementLog {
    /// A fresh log for a state about to be initialised.
    pub fn new(initial_h0_max: f64, initial_min_mass: f64, initial_max_mass: f64) -> Self {
        RefinementLog {
            initial_h0_max,
            initial_min_mass,
            initial_max_mass,
            next_id: 1 << 40,
            ..Default::default()
        }
    }
}

/// A split that would take the run beyond its particle budget.
#[derive(Clone, Debug, PartialEq)]
pub struct BudgetExceeded {
    /// Particles the split would leave.
    pub wanted: usize,
    /// The budget.
    pub max_particles: usize,
}

/// Number of vertex daughters in `D` dimensions.
pub const fn vertex_count<const D: usize>() -> usize {
    if D == 1 {
        2
    } else {
        6
    }
}

/// The flow direction `θ_v` of SCHEME.md §9.2 (0 for a particle at rest; unused in 1-D).
fn velocity_angle<const D: usize>(v: &Vector<D>) -> f64 {
    if D == 1 {
        return 0.0;
    }
    if v[0].abs() > 1e-3 || v[1].abs() > 1e-3 {
        v[1].atan2(v[0])
    } else {
        0.0
    }
}

/// Offsets of the vertex daughters in units of `ε h`: a hexagon turned to the flow direction
/// `θ_v` (SCHEME.md §9.2) in 2-D, `±1` in 1-D.
fn vertex_offsets<const D: usize>(v: &Vector<D>) -> [Vector<D>; 6] {
    hexagon::<D>(velocity_angle::<D>(v))
}

/// Offsets of the vertex daughters in units of `ε h` for a hexagon with a vertex at angle
/// `theta` (2-D), `±1` in 1-D.
fn hexagon<const D: usize>(theta: f64) -> [Vector<D>; 6] {
    let mut out = [Vector::<D>::zeros(); 6];
    if D == 1 {
        out[0][0] = -1.0;
        out[1][0] = 1.0;
        return out;
    }
    for (k, o) in out.iter_mut().enumerate() {
        let a = theta + k as f64 * std::f64::consts::FRAC_PI_3;
        o[0] = a.cos();
        o[1] = a.sin();
    }
    out
}

/// The vertex weight λ_v that minimises `∫ (W(x, h) − λ_c W(x, αh) − λ_v Σ_k W(x − x_k, αh))² dx`
/// with `λ_c = 1 − nλ_v` (exact mass), by midpoint quadrature on a fine grid (units of h).
///
/// This is Vacondio et al.'s optimisation with the mass constraint built in; in 2-D with
/// ε = 0.4, α = 0.9 it gives the reference's λ_v = 0.136882 (checked in the tests). In 1-D
/// (daughters at ±εh) it gives λ_v = [`vertex_weight`]`::<1>(0.4, 0.9)` ≈ 0.2175, λ_c ≈ 0.5650 (test).
pub fn vertex_weight<const D: usize>(eta: f64, alpha: f64) -> f64 {
    let offsets = vertex_offsets::<D>(&Vector::<D>::zeros());
    let n = vertex_count::<D>();
    let (mut ab, mut bb) = (0.0, 0.0);
    let half = 2.0 + eta; // every kernel vanishes beyond this
    let mut eval = |x: Vector<D>| {
        let wm = w::<D>(x.norm(), 1.0);
        let wc = w::<D>(x.norm(), alpha);
        let wv: f64 = offsets[..n]
            .iter()
            .map(|o| w::<D>((x - o * eta).norm(), alpha))
            .sum();
        let a = wm - wc;
        let b = wv - n as f64 * wc;
        ab += a * b;
        bb += b * b;
    };
    if D == 1 {
        let m = 20_000;
        let dx = 2.0 * half / m as f64;
        for i in 0..m {
            let mut x = Vector::<D>::zeros();
            x[0] = -half + (i as f64 + 0.5) * dx;
            eval(x);
        }
    } else {
        let m = 800;
        let dx = 2.0 * half / m as f64;
        for i in 0..m {
            for j in 0..m {
                let mut x = Vector::<D>::zeros();
                x[0] = -half + (i as f64 + 0.5) * dx;
                x[1] = -half + (j as f64 + 0.5) * dx;
                eval(x);
            }
        }
    }
    ab / bb
}

/// Smoothing length of a merged particle: `m_M W(0, h_M) = Σ_{k=a,b} m_k W(|x_M − x_k|, h_k)`,
/// i.e. `h_M = (σ_D m_M / S)^(1/D)` with `σ_2 = 10/(7π)`, `σ_1 = 2/3` (the kernel's own
/// normalisation; PySPH writes 7π/10 in 2-D, which is not its kernel's constant).
pub fn merged_h<const D: usize>(m_m: f64, sum: f64) -> f64 {
    let t = sigma::<D>() * m_m / sum;
    if D == 1 {
        t
    } else {
        t.sqrt()
    }
}

impl Refinement {
    /// The cell centre of the refinement grid holding `x`, or `None` outside the grid.
    fn cell_centre<const D: usize>(&self, x: &Vector<D>) -> Option<Vector<D>> {
        let mut c = Vector::<D>::zeros();
        for d in 0..D {
            let (o, s, e) = (self.grid_origin[d], self.grid_spacing[d], self.grid_end[d]);
            if !(x[d] > o && x[d] < e) {
                return None;
            }
            let k = ((x[d] - o) / s).floor();
            c[d] = o + (k + 0.5) * s;
        }
        Some(c)
    }

    /// The area-ratio limit at `x` for `limits` (`None`: no limit there).
    fn ratio_at<const D: usize>(&self, limits: &AreaLimits, x: &Vector<D>) -> Option<f64> {
        let c = self.cell_centre(x)?;
        match limits {
            AreaLimits::Everywhere(r) => Some(*r),
            AreaLimits::Boxes(boxes) => boxes
                .iter()
                .filter(|b| (0..D).all(|d| c[d] > b.min[d] && c[d] < b.max[d]))
                .map(|b| b.ratio)
                .reduce(f64::min),
        }
    }
}

/// One family made by a split this step: the centre first, then the vertices.
#[derive(Clone, Debug, PartialEq)]
pub struct Family<const D: usize> {
    /// Indices of the members (centre first).
    pub members: Vec<usize>,
    /// The mother's mass before the split.
    pub mass: f64,
    /// The mother's velocity `v^{n+1}`.
    pub v: Vector<D>,
    /// The mother's velocity `v^{n+1/2}`.
    pub v_half: Vector<D>,
}

/// Split every particle that exceeds its cell's area limit; daughters are appended in
/// mother-index order and `rho_pred` (the predicted densities) grows with them. Returns the
/// families made, or the budget error (then the state is unchanged).
///
/// A particle whose daughters would stand closer to a wall than `η h` (a vertex path
/// `x → x + 2·η h·o` crosses one of `walls`) is not split. The reference splits it and may put
/// daughters behind or on the wall. (What drew the Parma case's daughters onto its side
/// walls was their ghost mass, see [`ghost_base_mass`].)
pub fn split<const D: usize>(
    r: &Refinement,
    rho_w: f64,
    st: &mut State<D>,
    rho_pred: &mut Vec<f64>,
    walls: &[WallShape],
) -> Result<Vec<Family<D>>, BudgetExceeded> {
    let Some(sp) = r.split.as_ref() else {
        return Ok(Vec::new());
    };
    let Some(log) = st.refinement.as_mut() else {
        return Ok(Vec::new());
    };
    let f = &st.fluid;
    let a_ref = log.reference_area;
    let lv = sp.vertex_weight;
    let mothers: Vec<usize> = (0..f.len())
        .into_par_iter()
        .filter(|&i| {
            let rho = f.rho[i];
            if rho / rho_w <= sp.min_depth || f.mass[i] * lv < sp.min_mass {
                return false;
            }
            match r.ratio_at(&sp.limits, &f.x[i]) {
                Some(ratio) => f.mass[i] / rho > ratio * a_ref,
                None => false,
            }
        })
        .collect();
    if mothers.is_empty() {
        return Ok(Vec::new());
    }
    let nv = vertex_count::<D>();
    // a mother is split only if its hexagon turned to the flow keeps its daughters clear of
    // the walls (whatever the orientation: a turn away from the flow's would let a mother
    // heading into a wall split, and its daughters then pile onto the wall); the spread
    // orientation then picks among the turns that are clear too, in index order
    let clear_of_walls = |i: usize, offsets: &[Vector<D>; 6]| {
        !offsets[..nv].iter().any(|o| {
            let reach = *o * (WALL_CLEARANCE * sp.eta * f.h[i]);
            crate::walls::crosses_any(walls, &f.x[i], &(f.x[i] + reach))
        })
    };
    let plan: Vec<(usize, [Vector<D>; 6])> = mothers
        .iter()
        .map(|&i| (i, vertex_offsets::<D>(&f.v[i])))
        .filter(|(i, o)| clear_of_walls(*i, o))
        .collect();
    let plan = if D == 1 || sp.orientation == SplitOrientation::Velocity || plan.is_empty() {
        plan
    } else {
        let mothers: Vec<usize> = plan.iter().map(|(i, _)| *i).collect();
        spread_orientations(f, &mothers, sp.eta, walls, clear_of_walls)
    };
    if plan.is_empty() {
        return Ok(Vec::new());
    }
    let mothers: Vec<usize> = plan.iter().map(|(i, _)| *i).collect();
    let wanted = f.len() + nv * mothers.len();
    if wanted > r.max_particles {
        return Err(BudgetExceeded {
            wanted,
            max_particles: r.max_particles,
        });
    }
    let fl = &mut st.fluid;
    let mut families = Vec::with_capacity(mothers.len());
    for (i, offsets) in plan {
        let m = fl.mass[i];
        let mv = lv * m;
        let mc = m - nv as f64 * mv;
        let mut sum = mc;
        for _ in 0..nv {
            sum += mv;
        }
        log.split_residual += m - sum;
        log.splits += 1;
        let (x, v, vh) = (fl.x[i], fl.v[i], fl.v_half[i]);
        let (h, h0, rho0) = (fl.h[i], fl.h0[i], fl.rho0[i]);
        let rho = fl.rho[i];
        fl.mass[i] = mc;
        fl.h[i] = sp.alpha * h;
        fl.h0[i] = sp.alpha * h0;
        let mut members = Vec::with_capacity(nv + 1);
        members.push(i);
        for o in &offsets[..nv] {
            members.push(fl.len());
            fl.push_particle(
                log.next_id,
                x + o * (sp.eta * h),
                v,
                vh,
                mv,
                rho,
                sp.alpha * h0,
            );
            log.next_id += 1;
            let k = fl.len() - 1;
            fl.rho0[k] = rho0;
            fl.h[k] = sp.alpha * h;
            copy_derived(fl, i, k);
            rho_pred.push(rho_pred[i]);
        }
        families.push(Family {
            members,
            mass: m,
            v,
            v_half: vh,
        });
    }
    Ok(families)
}

/// The hexagons of [`SplitOrientation::Spread`] for `mothers` (ascending indices), decided one
/// after another so each sees the vertices already placed: `(mother, offsets in units of εh)`
/// for those with a turn that `allowed` accepts. Near a wall only the turns that keep every
/// daughter at least as far from it as the flow's turn does are tried, so no daughter stands
/// nearer a wall than the reference would put it (without this the coarse Parma run of
/// `tests/refinement.rs` came within 1.1 mm of a side wall, against 3.6 mm turned to the flow
/// and 2.5 mm with it), and a wall counts as the vertex's own mirror image (twice its
/// distance to the wall), as the wall's virtual particles see it. Sequential, so the same for
/// any thread count.
fn spread_orientations<const D: usize>(
    f: &Fluid<D>,
    mothers: &[usize],
    eta: f64,
    walls: &[WallShape],
    allowed: impl Fn(usize, &[Vector<D>; 6]) -> bool,
) -> Vec<(usize, [Vector<D>; 6])> {
    let h_max = mothers.iter().map(|&i| f.h[i]).fold(0.0, f64::max);
    // a vertex's nearest particles: within (1 + ε) h of its mother (distances are capped at
    // h), plus the vertices of earlier mothers up to ε h_max farther out
    let grid = CellGrid::build(&f.x, (1.0 + 2.0 * eta) * h_max);
    let mut placed: Vec<u32> = vec![u32::MAX; f.len()];
    let mut vertices: Vec<[Vector<D>; 6]> = Vec::with_capacity(mothers.len());
    let mut plan = Vec::with_capacity(mothers.len());
    let mut near: Vec<Vector<D>> = Vec::new();
    let step = std::f64::consts::FRAC_PI_3 / SPREAD_TURNS as f64;
    for &i in mothers {
        let (xi, hi) = (f.x[i], f.h[i]);
        let radius = (1.0 + eta) * hi + eta * h_max;
        near.clear();
        grid.for_each_candidate(&xi, radius, |j| {
            if j == i || (f.x[j] - xi).norm_squared() >= radius * radius {
                return;
            }
            near.push(f.x[j]);
            if placed[j] != u32::MAX {
                near.extend_from_slice(&vertices[placed[j] as usize]);
            }
        });
        let theta_v = velocity_angle::<D>(&f.v[i]);
        // the flow's turn (k = 0) comes first and sets the nearest wall distance no other
        // turn may go below
        let mut flow_gap = f64::INFINITY;
        let mut best: Option<(f64, [Vector<D>; 6])> = None;
        for k in 0..SPREAD_TURNS {
            let offsets = hexagon::<D>(theta_v + k as f64 * step);
            let points = offsets.map(|o| xi + o * (eta * hi));
            let gap = points
                .iter()
                .map(|p| crate::walls::distance_to_nearest(walls, p))
                .fold(f64::INFINITY, f64::min);
            if k == 0 {
                flow_gap = gap;
            }
            if !allowed(i, &offsets) || gap < flow_gap {
                continue;
            }
            // a wall counts as the vertex's own mirror image
            let mut nearest2 = (hi * hi).min(4.0 * gap * gap);
            for p in &points {
                for q in &near {
                    nearest2 = nearest2.min((p - q).norm_squared());
                }
            }
            let better = match &best {
                Some((b, _)) => nearest2 > *b,
                None => true,
            };
            if better {
                best = Some((nearest2, offsets));
            }
        }
        if let Some((_, offsets)) = best {
            placed[i] = vertices.len() as u32;
            vertices.push(offsets.map(|o| xi + o * (eta * hi)));
            plan.push((i, offsets));
        }
    }
    plan
}

/// Give particle `k` the derived per-particle values of `i` (α, bed fields, gradients), so it
/// starts from its mother's; the solver recomputes them before they matter.
fn copy_derived<const D: usize>(f: &mut Fluid<D>, i: usize, k: usize) {
    fn cp<T: Copy>(v: &mut [T], i: usize, k: usize) {
        if v.len() > k {
            v[k] = v[i];
        }
    }
    cp(&mut f.alpha, i, k);
    cp(&mut f.bed, i, k);
    cp(&mut f.bed_grad, i, k);
    cp(&mut f.bed_hess, i, k);
    cp(&mut f.manning, i, k);
    cp(&mut f.grad_v, i, k);
    cp(&mut f.grad_d, i, k);
}

/// Follow a removal (`keep[i]` false: removed) in the families' indices; removed members
/// leave their family.
pub fn retain_families<const D: usize>(families: &mut [Family<D>], keep: &[bool]) {
    let mut new_index = vec![usize::MAX; keep.len()];
    let mut k = 0;
    for (i, &kp) in keep.iter().enumerate() {
        if kp {
            new_index[i] = k;
            k += 1;
        }
    }
    for fam in families.iter_mut() {
        // a family whose centre is gone loses its reference depth: it is dropped from the
        // correction (its members keep the mother's velocity)
        if !keep[fam.members[0]] {
            fam.members.clear();
            continue;
        }
        fam.members.retain(|&i| keep[i]);
        for i in fam.members.iter_mut() {
            *i = new_index[*i];
        }
    }
}

/// The per-family velocity correction after the density solve (SCHEME.md §9.2):
/// `c_A = (m_mother/(ρw d_c)) / Σ_k m_k/ρ_k`, `v_k = c_A (d_c/d_k) v_mother` for `v^{n+1}` and
/// `v^{n+1/2}`. Every member then carries the same unit discharge `d v` and the family's
/// `Σ d_k v_k A_k = m_mother v_mother/ρw`.
pub fn correct_velocities<const D: usize>(families: &[Family<D>], f: &mut Fluid<D>, rho_w: f64) {
    for fam in families {
        let Some(&c) = fam.members.first() else {
            continue;
        };
        let d_c = f.rho[c] / rho_w;
        let area: f64 = fam.members.iter().map(|&k| f.mass[k] / f.rho[k]).sum();
        let c_a = (fam.mass / (rho_w * d_c)) / area;
        for &k in &fam.members {
            let s = c_a * d_c / (f.rho[k] / rho_w);
            f.v[k] = fam.v * s;
            f.v_half[k] = fam.v_half * s;
        }
    }
}

/// Merge mutual-nearest pairs of small particles (see the module documentation). `busy[i]`
/// marks particles that may not merge this step (just split). `rho_pred` follows the
/// particle arrays. Returns the number of merges.
pub fn merge<const D: usize>(
    r: &Refinement,
    rho_w: f64,
    st: &mut State<D>,
    rho_pred: &mut Vec<f64>,
    busy: &[bool],
    families: &mut [Family<D>],
) -> u32 {
    let Some(mp) = r.merge.as_ref() else {
        return 0;
    };
    let Some(log) = st.refinement.as_mut() else {
        return 0;
    };
    let f = &st.fluid;
    let a_ref = log.reference_area;
    let n = f.len();
    let cand: Vec<bool> = (0..n)
        .into_par_iter()
        .map(|i| {
            if busy.get(i).copied().unwrap_or(false) || f.rho[i] / rho_w <= mp.min_depth {
                return false;
            }
            match r.ratio_at(&mp.limits, &f.x[i]) {
                Some(ratio) => f.mass[i] / f.rho[i] < ratio * a_ref,
                None => false,
            }
        })
        .collect();
    let idx: Vec<usize> = (0..n).filter(|&i| cand[i]).collect();
    if idx.len() < 2 {
        return 0;
    }
    let pts: Vec<Vector<D>> = idx.iter().map(|&i| f.x[i]).collect();
    let hmax = idx.iter().map(|&i| f.h[i]).fold(0.0, f64::max);
    let grid = CellGrid::build(&pts, 2.0 * hmax);
    // nearest candidate within 2h (ties: lower index), independent per particle
    let nearest: Vec<usize> = (0..idx.len())
        .into_par_iter()
        .map(|a| {
            let i = idx[a];
            let reach = 2.0 * f.h[i];
            let mut best = (f64::INFINITY, usize::MAX);
            grid.for_each_candidate(&pts[a], reach, |b| {
                if b == a {
                    return;
                }
                let j = idx[b];
                let r2 = (f.x[i] - f.x[j]).norm_squared();
                if r2 < reach * reach
                    && f.mass[i] + f.mass[j] <= mp.max_mass
                    && (r2 < best.0 || (r2 == best.0 && b < best.1))
                {
                    best = (r2, b);
                }
            });
            best.1
        })
        .collect();
    let mut keep = vec![true; n];
    let mut merges = 0u32;
    let fl = &mut st.fluid;
    for a in 0..idx.len() {
        let b = nearest[a];
        if b == usize::MAX || b <= a || nearest[b] != a {
            continue;
        }
        let (i, j) = (idx[a], idx[b]);
        let (ma, mb) = (fl.mass[i], fl.mass[j]);
        let m = ma + mb;
        let x = (fl.x[i] * ma + fl.x[j] * mb) / m;
        let sum =
            ma * w::<D>((x - fl.x[i]).norm(), fl.h[i]) + mb * w::<D>((x - fl.x[j]).norm(), fl.h[j]);
        let h = merged_h::<D>(m, sum);
        let rho = (rho_pred[i] * ma + rho_pred[j] * mb) / m;
        fl.v[i] = (fl.v[i] * ma + fl.v[j] * mb) / m;
        fl.v_half[i] = (fl.v_half[i] * ma + fl.v_half[j] * mb) / m;
        fl.x[i] = x;
        fl.mass[i] = m;
        fl.rho[i] = (fl.rho[i] * ma + fl.rho[j] * mb) / m;
        fl.h[i] = h;
        fl.h0[i] = h;
        fl.rho0[i] = rho;
        fl.id[i] = log.next_id;
        log.next_id += 1;
        rho_pred[i] = rho;
        keep[j] = false;
        log.merge_residual += (ma + mb) - m;
        log.merges += 1;
        merges += 1;
    }
    if merges > 0 {
        fl.retain(&keep);
        retain_families(families, &keep);
        let mut k = 0;
        rho_pred.retain(|_| {
            k += 1;
            keep[k - 1]
        });
    }
    merges
}

/// The mass rule of particle `i`'s wall ghosts in a refined run: the mass of the fluid cell
/// each ghost mirrors, from the particle's reference density ([`GhostMass::Density`]), so a
/// daughter of any generation (or a merged particle) next to a wall reads the wall's share
/// of its depth as an unsplit particle does. (The reference gives daughters their mother's
/// creation mass, SCHEME.md §14 item 11, `1/α` too heavy; a lattice particle's mass at the
/// daughter's own `h0` is `α` too light.)
#[inline(always)]
pub fn ghost_base_mass<const D: usize>(f: &Fluid<D>, i: usize) -> GhostMass {
    GhostMass::Density(f.rho0[i])
}

/// A mother is split only if each daughter would stand at least `(WALL_CLEARANCE − 1)·η h`
/// in front of every wall (see [`split`]).
const WALL_CLEARANCE: f64 = 2.0;

/// Largest ratio of the wall ghosts' part of a particle's summation density to its
/// neighbours' part in the scatter solve.
///
/// For a particle at a distance `δ` well under the ghost row spacing `ℓ` from a wall, both
/// ghosts through each virtual particle lie on the wall (at `2δ` and `4δ`), inside its kernel
/// core, and their part of `ρ_i` grows like `ρ_i` itself (mass `∝ h0/h`, kernel `∝ 1/h²`) with
/// a gain of about `2·Δv/h0`. Split daughters have a smaller `h0` than the lattice the walls'
/// `Δv` was laid out for, the gain exceeds 1, and the fixed point of a daughter pressed on a
/// wall runs away to the density cap: on the CADAM bend with splitting, daughters sliding
/// along the 45° wall 1.4 mm off it reached 8–150 m of depth at t = 2.04–2.10 s and held Δt
/// at 2e-5–2e-4 s. The neighbours' part does not depend on `h_i` in the scatter form, so a
/// cap relative to it bounds the fixed point. The raised density near a wall is also what
/// holds particles off it (the ghosts carry the particle's own depth). Measured with the
/// refined wall limit (2026-12-18): a cap of 2 let the coarse Parma daughters reach the side
/// walls (379 steps to 1.2 s instead of 160, 2,925 drifts turned back at a wall); with 6, 10
/// and 20 they stay 2.9, 3.6 and 3.6 mm off (165–167 steps, none turned back, deepest 0.192,
/// 0.192, 0.253 m); Parma with splitting to 5.01 s turns 1,549, 626 and 121 drifts back
/// (77 without a cap) in 1,130, 1,119 and 1,102 steps (1,071); CADAM with splitting reaches
/// 2.3 s in 735–741 steps with any of them (2,570 without). 10 is the middle.
const GHOST_DENSITY_CAP: f64 = 10.0;

/// Margin on `h` kept in the neighbour lists of the scatter solve.
const REACH_MARGIN: f64 = 1.25;

/// Scatter-form depth solve (SCHEME.md §3.6) from the predicted densities `rho_start`:
/// `ρ_i = m_i W(0,h_i) + Σ_j m_j W(r_ij, h_j) + ghosts(h_i) + buffer(h_i)`, iterated as a
/// global Jacobi fixed point (all ρ, then all h) until `max |ρ^k − S|/ρ^k < tol` or the
/// iteration cap. After the first pass only the particles whose own residual was above the
/// tolerance, and those whose sum reads such a particle's `h` (`r_ij < 2·h_j` before or after
/// its update), are iterated: the reference likewise skips cells whose particles and
/// neighbouring cells' particles have converged. Returns lists valid for the final `h`, the
/// number of passes and the number of particles whose last residual was above the tolerance.
///
/// `lists` are the step's lists if it has any (from the momentum sweep, or with rows for
/// this step's split daughters still to build): they are brought up to date here
/// ([`NeighbourLists::refresh`]) rather than built anew. The results do not depend on which
/// lists were passed: every sum and the choice of the next pass's particles test exact
/// distances against `h` over rows sorted by index, so a run resumed from a checkpoint (which
/// builds fresh lists) has the same bits.
///
/// With [`ScatterActiveSet::ListRows`] the solve is the one before 2026-12-25: lists built
/// fresh here (again whenever an `h` outgrows its reach), and every row neighbour of an
/// unconverged particle summed in the next pass; `lists` is then not used.
#[allow(clippy::too_many_arguments)]
pub fn scatter_density<const D: usize>(
    f: &mut Fluid<D>,
    rho_start: &[f64],
    lists: Option<NeighbourLists>,
    active_set: ScatterActiveSet,
    walls: Option<(&Walls<D>, &CellGrid<D>)>,
    open: Option<(&OpenBoundaries<D>, &CellGrid<D>)>,
    coef: f64,
    tol: f64,
    max_iterations: u32,
) -> (NeighbourLists, u32, u32) {
    let n = f.len();
    let mut rho = rho_start.to_vec();
    let mut h: Vec<f64> = (0..n)
        .into_par_iter()
        .map(|i| h_of_rho::<D>(f.h0[i], f.rho0[i], rho[i]))
        .collect();
    // lists valid for the positions and the starting h, and the largest h they serve (no
    // particle moves here, so they hold while every h stays below it)
    let by_rows = active_set == ScatterActiveSet::ListRows;
    let fresh = |h: &[f64]| {
        let reach: Vec<f64> = h.par_iter().map(|h| h * REACH_MARGIN).collect();
        NeighbourLists::build(&f.x, &reach)
    };
    let mut l = match lists {
        Some(mut l) if l.len() == n && !by_rows => {
            if !l.valid_for(&f.x, &h) {
                l.refresh(&f.x, &h, REACH_MARGIN);
            }
            l
        }
        _ => fresh(&h),
    };
    let mut ceiling = l
        .ceiling(&f.x, &h)
        .expect("lists valid for these particles");
    // the h the lists were last built with (`ListRows` only)
    let mut built_h = h.clone();
    let mut passes = 0;
    let mut not_converged = 0;
    let mut active = vec![true; n];
    let mut changed_before: Vec<usize> = Vec::new();
    while passes <= max_iterations {
        passes += 1;
        if by_rows
            && changed_before
                .iter()
                .any(|&i| h[i] > REACH_MARGIN * built_h[i])
        {
            // the solve before 2026-12-25: built anew when an h outgrew its reach
            l = fresh(&h);
            built_h.copy_from_slice(&h);
        }
        let fr = &*f;
        let (hr, rr, act, lr) = (&h, &rho, &active, &l);
        let sums: Vec<f64> = (0..n)
            .into_par_iter()
            .map(|i| {
                if !act[i] {
                    return rr[i];
                }
                let xi = fr.x[i];
                let hi = hr[i];
                let own = fr.mass[i] * w0::<D>(hi);
                let mut s = own;
                for &j in lr.of(i) {
                    let j = j as usize;
                    let hj = hr[j];
                    let r2 = (xi - fr.x[j]).norm_squared();
                    if r2 < 4.0 * hj * hj {
                        s += fr.mass[j] * w::<D>(r2.sqrt(), hj);
                    }
                }
                if let Some((wl, grid)) = walls {
                    let m0 = ghost_base_mass(fr, i);
                    let fluid = s;
                    let mut ghosts = 0.0;
                    wl.for_each_ghost(grid, &xi, &fr.v[i], hi, fr.h0[i], m0, coef, |r, _, mg| {
                        let c = mg * w::<D>(r.norm(), hi);
                        s += c;
                        ghosts += c;
                    });
                    // the ghosts' share is bounded by the neighbours' (see GHOST_DENSITY_CAP)
                    let cap = GHOST_DENSITY_CAP * (fluid - own);
                    if ghosts > cap {
                        s = fluid + cap;
                    }
                }
                if let Some((ob, og)) = open {
                    ob.for_each_near(og, &xi, hi, |b, _, r2| {
                        s += ob.buffer.mass[b] * w::<D>(r2.sqrt(), hi);
                    });
                }
                s
            })
            .collect();
        // (a NaN residual counts as unconverged)
        let converged = |i: usize| (rr[i] - sums[i]).abs() < tol * rr[i];
        let unconverged: Vec<usize> = (0..n).into_par_iter().filter(|&i| !converged(i)).collect();
        not_converged = unconverged.len() as u32;
        rho = sums;
        // an inactive particle keeps its ρ, so its h (a function of ρ alone) is unchanged;
        // `reads` is the larger of each particle's h before and after the pass
        let changed: Vec<usize> = (0..n).filter(|&i| active[i]).collect();
        let mut reads = h.clone();
        {
            let (fr, rr) = (&*f, &rho);
            let new_h: Vec<f64> = changed
                .par_iter()
                .map(|&i| h_of_rho::<D>(fr.h0[i], fr.rho0[i], rr[i]))
                .collect();
            for (&i, hi) in changed.iter().zip(new_h) {
                h[i] = hi;
                reads[i] = reads[i].max(hi);
            }
        }
        if !by_rows && changed.iter().any(|&i| reads[i] > ceiling[i]) {
            // the lists then hold every pair with r < 2·max(reads_i, reads_j)
            l.refresh(&f.x, &reads, REACH_MARGIN);
            ceiling = l.ceiling(&f.x, &reads).expect("refreshed for these h");
        }
        if not_converged == 0 {
            break;
        }
        // the next pass sums the unconverged particles and every particle whose sum reads
        // an unconverged particle's h, old or new (r < 2·h_j): exact distances, so the set
        // does not depend on which valid lists hold the pairs
        active.iter_mut().for_each(|a| *a = false);
        for &j in &unconverged {
            active[j] = true;
            if by_rows {
                // (the lists are symmetric: this finds every row that holds j)
                for &k in l.of(j) {
                    active[k as usize] = true;
                }
                continue;
            }
            let reach2 = 4.0 * reads[j] * reads[j];
            for &k in l.of(j) {
                let k = k as usize;
                if (f.x[j] - f.x[k]).norm_squared() < reach2 {
                    active[k] = true;
                }
            }
        }
        changed_before = changed;
    }
    if by_rows && !l.valid_for(&f.x, &h) {
        l = fresh(&h);
    }
    f.rho.copy_from_slice(&rho);
    f.h = h;
    (l, passes, not_converged)
}

/// Smallest `r_ij / h_i` over the particles `members` (their nearest neighbour in units of
/// their own `h`): the pairing monitor after splits (SCHEME.md pitfall 5).
pub fn min_pair_over_h<const D: usize>(
    f: &Fluid<D>,
    lists: &NeighbourLists,
    members: &[usize],
) -> Option<f64> {
    members
        .par_iter()
        .map(|&i| {
            lists
                .of(i)
                .iter()
                .map(|&j| (f.x[i] - f.x[j as usize]).norm() / f.h[i])
                .fold(f64::INFINITY, f64::min)
        })
        .reduce_with(f64::min)
}
