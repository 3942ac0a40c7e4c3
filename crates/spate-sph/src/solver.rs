//! The run-time solver: one step for every model; only its pair sweeps are monomorphised, per stabilisation and MUSCL, and picked once.

use crate::kernel::{w, w0, Scaled};
use crate::model::{
    two_shock_depth, ArtificialViscosity, LaxFriedrichs, ModelChoice, StabilisationTerm,
    TwoShockRiemann,
};
use crate::neighbours::{CellGrid, NeighbourLists};
use crate::open::OpenBoundaries;
use crate::params::{Params, Stabilisation};
use crate::stage::{NoObserver, Stage, StageObserver};
use crate::state::{Matrix, RemovalCause, State, Vector};
use crate::walls::keep_in_front;
use crate::PAR_GRAIN;
use rayon::prelude::*;
use thiserror::Error;

/// Margin on `h` kept in the neighbour lists, so the depth iteration can grow `h` by this
/// factor without a rebuild.
const REACH_MARGIN: f64 = 1.25;

/// Squared distance below which two particles count as coincident (no gradient term).
const COINCIDENT: f64 = 1e-24;

/// A numerical failure that stops the run (the last good checkpoint stays valid).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum NumericalError {
    /// A particle got a non-finite position, velocity, depth or smoothing length.
    #[error(
        "particle {id} at {position:?} has a non-finite {field} at t = {time} s (step {step})"
    )]
    NonFinite {
        /// Particle id.
        id: u64,
        /// Its position.
        position: Vec<f64>,
        /// Which field.
        field: &'static str,
        /// Simulated time.
        time: f64,
        /// Step number.
        step: u64,
    },
    /// The time step collapsed below the floor `dt_min`.
    #[error("time step {dt:e} s fell below the floor {dt_min:e} s at t = {time} s (step {step}); fastest particle {id} at {position:?}")]
    DtCollapse {
        /// The time step.
        dt: f64,
        /// The floor.
        dt_min: f64,
        /// Simulated time.
        time: f64,
        /// Step number.
        step: u64,
        /// Particle limiting the step.
        id: u64,
        /// Its position.
        position: Vec<f64>,
    },
    /// Splitting would take the run past its particle budget.
    #[error("splitting at t = {time} s (step {step}) would make {wanted} particles, more than the budget of {max_particles} (refinement.max_particles in the scene: raise it, coarsen the refinement boxes or lower max_generations)")]
    ParticleBudget {
        /// Particles the split would have left.
        wanted: usize,
        /// The budget.
        max_particles: usize,
        /// Simulated time.
        time: f64,
        /// Step number.
        step: u64,
    },
    /// No fluid particle is left in the run.
    #[error("no fluid particle is left at t = {time} s (step {step})")]
    NoParticles {
        /// Simulated time.
        time: f64,
        /// Step number.
        step: u64,
    },
}

/// Which condition set a step's Δt (before any cut to land on an output time).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum TimeStepLimit {
    /// The Courant condition `CFL·h/(|v| + c)` of a fluid particle.
    #[default]
    Courant,
    /// The wall limit `CFL·0.5|r|²/|v·r|` of a particle and one of its ghosts.
    Wall,
    /// The Courant condition of an open boundary's buffer particles.
    OpenBoundary,
    /// The scene's maximum time step.
    Maximum,
    /// A fixed time step (`variable: false`).
    Fixed,
}

impl TimeStepLimit {
    /// The limit's name in progress events (`dt_limit`) and their message.
    pub fn name(self) -> &'static str {
        match self {
            TimeStepLimit::Courant => "Courant",
            TimeStepLimit::Wall => "wall",
            TimeStepLimit::OpenBoundary => "open-boundary Courant",
            TimeStepLimit::Maximum => "maximum time step",
            TimeStepLimit::Fixed => "fixed time step",
        }
    }
}

/// The fluid particle whose condition set a step's Δt ([`TimeStepLimit::Courant`] or
/// [`TimeStepLimit::Wall`]), as it was at the step's start: where a run that has slowed down
/// spends its steps (a fast jet, a near-dry particle with a tiny `h`, a particle pressed
/// against a wall).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DtLimiter {
    /// The particle's id (stable across steps; split daughters and merged particles get new ones).
    pub id: u64,
    /// Its position, m (`D` values).
    pub position: Vec<f64>,
    /// Its depth `ρ/ρ_w`, m.
    pub depth: f64,
    /// Its speed `|v|`, m/s.
    pub speed: f64,
    /// Its smoothing length, m.
    pub h: f64,
}

/// What one step did (for progress events and diagnostics).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepReport {
    /// The time step taken.
    pub dt: f64,
    /// The condition that set it.
    pub dt_limit: TimeStepLimit,
    /// The particle whose condition it was (`None` for the other limits).
    pub dt_limiter: Option<DtLimiter>,
    /// Whether this step ran the Newton–Raphson depth solve.
    pub newton_raphson: bool,
    /// Largest number of Newton–Raphson iterations a particle needed.
    pub nr_max_iterations: u32,
    /// Particles whose depth solve did not reach the tolerance within the cap.
    pub nr_not_converged: u32,
    /// Particles removed this step.
    pub removed: u32,
    /// Buffer particles of open boundaries that became fluid this step.
    pub entered: u32,
    /// Fluid particles that left through open boundaries this step.
    pub left: u32,
    /// Particles whose drift crossed a wall this step, turned back in front of it.
    pub wall_returns: u32,
    /// Fluid particles at the end of the step.
    pub particles: usize,
    /// Particles split this step (each adds 6 in 2-D, 2 in 1-D).
    pub splits: u32,
    /// Merges this step (each removes one particle).
    pub merges: u32,
    /// Overrun film particles absorbed by a neighbour this step (each removes one
    /// particle; mass and momentum kept: see `absorb.rs`).
    pub absorbed: u32,
    /// Smallest `r_ij/h_i` of this step's split daughters to any neighbour (pairing
    /// monitor); `None` on steps without splits.
    pub split_min_pair_over_h: Option<f64>,
    /// `Some(k)` when the step ended exactly on output time `k·interval`.
    pub output: Option<u64>,
    /// Whether the end time was reached.
    pub finished: bool,
}

/// Caches that are derived from the state and never need checkpointing.
struct Scratch<const D: usize> {
    /// Neighbour lists for the current positions (valid for the current `h`).
    lists: Option<NeighbourLists>,
    /// The bottom particles laid out for the bed sweep, with their grid and the fluid
    /// particles' bed stencils (the bed is fixed for the run).
    bed: Option<crate::bed::BedSampler<D>>,
    /// Grid over the virtual wall particles (fixed for the run).
    wall_grid: Option<CellGrid<D>>,
    /// Grid over the buffer particles of open boundaries (rebuilt whenever they move).
    open_grid: Option<CellGrid<D>>,
    /// What the initial mass balance of the well-balanced bed did (`None`: not run).
    mass_balance: Option<crate::balance::MassBalance>,
    /// Per fluid particle at its present position, the largest wall-ghost search radius
    /// (`2h`) known to find no wall particle, `-1` where one may be found (see
    /// [`wall_quiet`]); empty without walls.
    wall_quiet: Vec<f64>,
}

/// The solver of one run: its constants and the step chosen for its model.
pub struct Solver<const D: usize> {
    params: Params,
    model: ModelChoice,
    loops: PairLoops<D>,
    scratch: Scratch<D>,
}

/// One fluid particle's rates from the acceleration sweep: acceleration (pressure,
/// stabilisation, bed slope), continuity rate `ar`, and the Manning coefficient `k` of
/// `S_f = k·v` (applied semi-implicitly in the kick).
type Rate<const D: usize> = (Vector<D>, f64, f64);

/// The acceleration sweep for one stabilisation and MUSCL choice.
type MomentumFn<const D: usize> =
    fn(&Scratch<D>, &Params, ModelChoice, &State<D>, &NeighbourLists) -> Vec<Rate<D>>;

/// Ω and the MUSCL gradients after the depth solve, for one stabilisation and MUSCL choice.
type FinishFn<const D: usize> = fn(&mut Scratch<D>, &Params, &mut State<D>);

/// The pair loops of a model: the only code monomorphised per model part.
///
/// Only the choices that change the inner loop over neighbour pairs are compile-time (the
/// stabilisation term and MUSCL: 3 × 2 copies of two sweeps per dimension). Bed, friction,
/// walls and open boundaries are run-time flags tested once per stage or once per particle,
/// never per pair: a scene without them still runs none of their sweeps and allocates none
/// of their arrays, and the build compiles 12 sweeps per dimension instead of 192 whole steps.
#[derive(Clone, Copy)]
struct PairLoops<const D: usize> {
    momentum: MomentumFn<D>,
    finish: FinishFn<D>,
}

fn loops_for<const D: usize, S: StabilisationTerm, const MUSCL: bool>() -> PairLoops<D> {
    PairLoops {
        momentum: momentum_rates::<D, S, MUSCL>,
        finish: finish_density::<D, S, MUSCL>,
    }
}

fn loops_muscl<const D: usize, S: StabilisationTerm>(muscl: bool) -> PairLoops<D> {
    if muscl {
        loops_for::<D, S, true>()
    } else {
        loops_for::<D, S, false>()
    }
}

/// The pair loops for a model in `D` dimensions.
fn select<const D: usize>(model: ModelChoice) -> PairLoops<D> {
    match model.stabilisation {
        Stabilisation::ArtificialViscosity { .. } => {
            loops_muscl::<D, ArtificialViscosity>(model.muscl)
        }
        Stabilisation::LaxFriedrichs => loops_muscl::<D, LaxFriedrichs>(model.muscl),
        Stabilisation::TwoShockRiemann => loops_muscl::<D, TwoShockRiemann>(model.muscl),
    }
}

/// [`select`] behind a non-generic function: every monomorphised sweep is compiled once, in
/// this crate, instead of again in every crate that builds a `Solver<D>` (release builds do
/// not share generic instances between crates). `Solver::new` downcasts to its own `D`.
fn select_any(model: ModelChoice, dim: usize) -> Box<dyn std::any::Any> {
    match dim {
        1 => Box::new(select::<1>(model)),
        2 => Box::new(select::<2>(model)),
        _ => Box::new(()),
    }
}

impl<const D: usize> Solver<D> {
    /// Assemble the solver for a model. The bed part is on exactly when the state carries
    /// bottom particles; friction is on when `friction` is set.
    pub fn new(params: Params, friction: bool, state: &State<D>) -> Self {
        let model = ModelChoice {
            stabilisation: params.stabilisation,
            muscl: params.muscl,
            bed: state.bottom.is_some(),
            friction,
            walls: state.walls.is_some(),
            open: state.open.is_some(),
            balanced: state.bottom.is_some()
                && params.stabilisation != Stabilisation::TwoShockRiemann
                && params.bed_balance == crate::params::BedBalance::SurfaceGradient,
            bed_lattice: state.bottom.is_some() && params.bed_lattice,
            exact_bed: state.bottom.is_some() && params.exact_bed.is_some(),
            split_spread: D == 2
                && params
                    .refinement
                    .as_ref()
                    .and_then(|r| r.split.as_ref())
                    .is_some_and(|s| s.orientation == crate::refine::SplitOrientation::Spread),
            scatter_exact: params
                .refinement
                .as_ref()
                .is_some_and(|r| r.active_set == crate::refine::ScatterActiveSet::Exact),
        };
        let loops = *select_any(model, D)
            .downcast::<PairLoops<D>>()
            .unwrap_or_else(|_| panic!("the solver is built for D = 1 and 2, not {D}"));
        let wall_grid = state.walls.as_ref().map(|w| {
            let h0_max = state.fluid.h0.iter().cloned().fold(0.0, f64::max);
            CellGrid::build(&w.x, 2.0 * h0_max)
        });
        let bed = state
            .bottom
            .as_ref()
            // a bed read from its formula never reads the lattice: not built
            .map(|b| {
                crate::bed::BedSampler::new(b, params.bed_lattice && params.exact_bed.is_none())
            });
        Solver {
            params,
            model,
            loops,
            scratch: Scratch {
                lists: None,
                bed,
                wall_grid,
                open_grid: None,
                mass_balance: None,
                wall_quiet: Vec::new(),
            },
        }
    }

    /// What the initial mass balance of the well-balanced bed did in [`Solver::initialise`]
    /// (`None` when it did not run: flat bed, reference bed terms, or a resumed state).
    pub fn mass_balance(&self) -> Option<crate::balance::MassBalance> {
        self.scratch.mass_balance
    }

    /// Cells of the bed lattice that serve readings and cells that fall back to the direct
    /// sums (`None`: no bed, or `bed_lattice` off).
    pub fn bed_lattice_cells(&self) -> Option<(usize, usize)> {
        self.scratch.bed.as_ref()?.lattice_cells()
    }

    /// The run constants.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The model this solver runs.
    pub fn model(&self) -> ModelChoice {
        self.model
    }

    /// Bring a freshly built state to a consistent `t = 0`: bed at the particles, depth by
    /// summation (Newton–Raphson), Ω and MUSCL gradients.
    pub fn initialise(&mut self, state: &mut State<D>) {
        init_impl(
            &mut self.scratch,
            &self.params,
            self.model,
            self.loops,
            state,
        )
    }

    /// Advance one step; the step is cut to land exactly on the next output time or the end.
    pub fn step(&mut self, state: &mut State<D>) -> Result<StepReport, NumericalError> {
        self.step_observed(state, &mut NoObserver)
    }

    /// [`Solver::step`], telling `observer` when each [`Stage`] begins and, last, calling
    /// [`StageObserver::end_step`] (also when the step fails). The results are the same bits
    /// as `step`'s: the observer only costs a handful of dynamic calls per step.
    pub fn step_observed(
        &mut self,
        state: &mut State<D>,
        observer: &mut dyn StageObserver,
    ) -> Result<StepReport, NumericalError> {
        let r = step_impl(
            &mut self.scratch,
            &self.params,
            self.model,
            self.loops,
            state,
            observer,
        );
        observer.end_step();
        r
    }

    /// The time of output `k` (exact `k·interval`, never an accumulated sum).
    pub fn output_time(&self, k: u64) -> f64 {
        k as f64 * self.params.output_interval
    }
}

/// The walls and their grid when the model has walls (`None`: no wall code runs).
#[inline(always)]
fn wall_parts<'a, const D: usize>(
    sc: &'a Scratch<D>,
    st: &'a State<D>,
) -> Option<(&'a crate::walls::Walls<D>, &'a CellGrid<D>)> {
    st.walls.as_ref().zip(sc.wall_grid.as_ref())
}

/// For each particle at `x` with smoothing length `h`: `2·REACH_MARGIN·h` if the wall grid
/// has no wall particle in the cells within that radius, else `-1`. A wall-ghost query at
/// the same position with a radius `2h'` up to that value scans a subset of those cells
/// ([`CellGrid::for_each_candidate`]) and so finds nothing: skipping it gives the same
/// bits. Most particles of a channel or a 1-D run are far from every wall, and the sweeps
/// of a step query the walls several times at one position (the time-step limit and the
/// momentum before the drift; every depth iteration and the gradients after it).
fn wall_quiet<const D: usize>(grid: &CellGrid<D>, x: &[Vector<D>], h: &[f64]) -> Vec<f64> {
    x.par_iter()
        .with_min_len(PAR_GRAIN)
        .zip(h.par_iter().with_min_len(PAR_GRAIN))
        .map(|(xi, hi)| {
            let radius = 2.0 * REACH_MARGIN * hi;
            let mut any = false;
            grid.for_each_candidate_range(xi, radius, |_| any = true);
            if any {
                -1.0
            } else {
                radius
            }
        })
        .collect()
}

/// Whether particle `i`'s wall-ghost query with smoothing length `h` is known to find
/// nothing (see [`wall_quiet`]).
#[inline(always)]
fn walls_quiet(quiet: &[f64], i: usize, h: f64) -> bool {
    quiet.get(i).is_some_and(|&q| 2.0 * h <= q)
}

/// The open boundaries and their grid when the model has them (`None`: no buffer code runs).
#[inline(always)]
fn open_parts<'a, const D: usize>(
    sc: &'a Scratch<D>,
    st: &'a State<D>,
) -> Option<(&'a OpenBoundaries<D>, &'a CellGrid<D>)> {
    st.open.as_ref().zip(sc.open_grid.as_ref())
}

/// Rebuild the grid over the buffer particles (after they moved or changed).
fn rebuild_open_grid<const D: usize>(sc: &mut Scratch<D>, st: &State<D>) {
    if st.open.is_some() {
        sc.open_grid = st.open.as_ref().map(|o| o.grid());
    }
}

/// Mass rule of particle `i`'s wall ghosts: from its own mass, or in a refined run from its
/// reference density ([`crate::refine::ghost_base_mass`]).
#[inline(always)]
fn ghost_mass<const D: usize>(
    p: &Params,
    f: &crate::state::Fluid<D>,
    i: usize,
) -> crate::walls::GhostMass {
    if p.refinement.is_some() {
        crate::refine::ghost_base_mass(f, i)
    } else {
        crate::walls::GhostMass::Creation(f.mass[i])
    }
}

/// Per-particle constants of the acceleration sweep.
struct Aux<const D: usize> {
    k: Scaled,
    d: f64,
    /// Surface elevation `η = d + b` (the depth on a flat bed; used by the balanced form).
    eta: f64,
    wave: f64,
    beta: f64,
    vol: f64,
    /// `m g / (2 ρ_w)`, the balanced form's reference-pressure weight (one division per
    /// particle instead of one per pair; the same operations, so the same bits).
    half_weight: f64,
}

/// `β_i = 1/Ω_i = Dρ_i/α_i`, guarded for an isolated particle (α = 0 ⇒ Ω taken as 1).
#[inline(always)]
fn beta<const D: usize>(rho: f64, alpha: f64) -> f64 {
    if alpha > 1e-12 * rho {
        D as f64 * rho / alpha
    } else {
        1.0
    }
}

/// Largest density ratio `ρ/ρ0` the smoothing length follows: beyond it `h` stays at
/// `h0·(1/100)^(1/D)` (a tenth of `h0` in 2-D). A particle that starts in a film a fraction of
/// a millimetre deep (a shoreline particle of a balanced lake keeps its own tiny depth as
/// `ρ0`) and is then flooded would otherwise shrink its `h`, and the time step with it, by
/// the square root of the flood's depth over the film's: the Okushiri run-up took the step
/// below 1e-8 s that way. No validation case comes near the ratio.
pub const DENSITY_RATIO_MAX: f64 = 100.0;

/// Smoothing length from density by `h = h0 (ρ0/ρ)^(1/D)`, with `ρ/ρ0` at most
/// [`DENSITY_RATIO_MAX`] (the gather and the scatter depth solves both use it).
#[inline(always)]
pub(crate) fn h_of_rho<const D: usize>(h0: f64, rho0: f64, rho: f64) -> f64 {
    // the unfloored expressions keep their association (the same bits as before the floor)
    let floored = h_floored(rho0, rho);
    match (D, floored) {
        (1, false) => h0 * rho0 / rho,
        (1, true) => h0 / DENSITY_RATIO_MAX,
        (_, false) => h0 * (rho0 / rho).sqrt(),
        (_, true) => h0 * (1.0 / DENSITY_RATIO_MAX).sqrt(),
    }
}

/// Whether `h_of_rho` is at its floor for this density (see [`DENSITY_RATIO_MAX`]).
#[inline(always)]
fn h_floored(rho0: f64, rho: f64) -> bool {
    rho > DENSITY_RATIO_MAX * rho0
}

/// One component of the MUSCL-limited velocity (or depth) jump `q_R − q_L` (SCHEME.md §4.3).
#[inline(always)]
fn limited_jump(delta: f64, grad_i_dot_r: f64, grad_j_dot_r: f64) -> f64 {
    if delta.abs() <= 1e-5 {
        return 0.0;
    }
    let phi = |r: f64| r.clamp(0.0, 1.0);
    delta * (1.0 - 0.5 * (phi(grad_i_dot_r / delta) + phi(grad_j_dot_r / delta)))
}

/// The time step from the Courant condition, and the particle that limits it.
fn courant_dt<const D: usize>(p: &Params, st: &State<D>, bed_h_min: f64) -> (f64, usize) {
    let f = &st.fluid;
    let (lim, idx) = (0..f.len())
        .into_par_iter()
        .with_min_len(PAR_GRAIN)
        .map(|i| {
            let c = (p.g * f.rho[i] / p.rho_w).sqrt();
            let h = if bed_h_min > 0.0 {
                f.h[i].min(bed_h_min)
            } else {
                f.h[i]
            };
            (h / (f.v[i].norm() + c), i)
        })
        .reduce(
            || (f64::INFINITY, usize::MAX),
            |a, b| {
                if b.0 < a.0 || (b.0 == a.0 && b.1 < a.1) {
                    b
                } else {
                    a
                }
            },
        );
    (p.courant * lim, idx)
}

fn position_vec<const D: usize>(x: &Vector<D>) -> Vec<f64> {
    x.iter().copied().collect()
}

fn init_impl<const D: usize>(
    sc: &mut Scratch<D>,
    p: &Params,
    model: ModelChoice,
    loops: PairLoops<D>,
    st: &mut State<D>,
) {
    if model.open {
        // the buffers start from the boundary conditions on the water laid out beside them
        // (an inflow hydrograph's first imposed pair need not be the water's state), before
        // their masses enter the summation below
        let (fl, time) = (&st.fluid, st.time);
        if let Some(ob) = st.open.as_mut() {
            ob.update(fl, time, p.g, p.rho_w);
        }
    }
    let n = st.fluid.len();
    st.fluid.alpha.resize(n, 0.0);
    if model.bed {
        // The builder set each depth from the bed at the bottom particles' own scale, summed
        // directly; the run may read the bed otherwise (from the lattice, and in the balanced
        // form at the fluid's scale). Keep the scene's surface: d + b is the same before and
        // after, so a lake at rest starts flat.
        interpolate_bed(sc, st, false, true, None);
        let own = st.fluid.bed.clone();
        interpolate_bed(sc, st, model.balanced, false, p.exact_bed.as_ref());
        let rw = p.rho_w;
        let f = &mut st.fluid;
        for ((rho, b), b_own) in f.rho.iter_mut().zip(&f.bed).zip(&own) {
            if b_own != b {
                let depth = *rho / rw + b_own - b;
                // a shoreline particle the smoother bed leaves dry keeps a film
                *rho = depth.max(1e-3 * *rho / rw) * rw;
            }
        }
    }
    rebuild_open_grid(sc, st);
    // Anchor the h–ρ relation on the summation at h0: ρ0 = ρ = Σ m W(h0), h = h0. Interior
    // particles read their nominal depth (masses were set for that); particles at a shoreline
    // or a dry front read a truncated sum, and anchoring there keeps their h at h0 instead of
    // shrinking it (a near-dry particle whose nominal depth is far below what its
    // neighbours' kernels give would otherwise get a tiny h and a tiny time step).
    let reach: Vec<f64> = st.fluid.h0.iter().map(|h| h * REACH_MARGIN).collect();
    let lists = NeighbourLists::build(&st.fluid.x, &reach);
    let mut lists = lists;
    if model.balanced {
        // a surface at rest must start flat: masses such that the summation reproduces the
        // scene's depth (the builder's ρ) at every particle, not only on an interior lattice
        let mut dropped = 0;
        let mut nominal = st.fluid.mass.clone();
        loop {
            let rows = summation_rows(sc, p, st, &lists);
            let target = st.fluid.rho.clone();
            let mut mb = crate::balance::balance_masses(
                &rows,
                &target,
                &mut st.fluid.mass,
                MASS_BALANCE_TOLERANCE,
                MASS_BALANCE_MAX_ITERATIONS,
            );
            // A shoreline particle whose neighbours alone already give more than its depth
            // would need a negative mass: its mass collapses. It stands where the
            // summation says the water is deeper than the scene's: it is dropped, like
            // a dry point of the generator, and the rest balanced again.
            let keep: Vec<bool> = (0..st.fluid.len())
                .map(|i| st.fluid.mass[i] >= MASS_BALANCE_DROP * nominal[i])
                .collect();
            let gone = keep.iter().filter(|k| !**k).count();
            mb.dropped = dropped;
            if gone == 0 || gone == keep.len() || dropped > st.fluid.len() {
                sc.mass_balance = Some(mb);
                break;
            }
            dropped += gone;
            st.fluid.retain(&keep);
            retain_vec(&mut nominal, &keep);
            let reach: Vec<f64> = st.fluid.h0.iter().map(|h| h * REACH_MARGIN).collect();
            lists = NeighbourLists::build(&st.fluid.x, &reach);
        }
    }
    let n = st.fluid.len();
    st.fluid.alpha.resize(n, 0.0);
    let f = &st.fluid;
    let walls = wall_parts(sc, st);
    let open = open_parts(sc, st);
    let sums: Vec<f64> = (0..n)
        .into_par_iter()
        .with_min_len(PAR_GRAIN)
        .map(|i| {
            let h = f.h0[i];
            let mut s = f.mass[i] * w0::<D>(h);
            for &j in lists.of(i) {
                let r = (f.x[i] - f.x[j as usize]).norm();
                s += f.mass[j as usize] * w::<D>(r, h);
            }
            if let Some((ob, og)) = open {
                ob.for_each_near(og, &f.x[i], h, |b, _, r2| {
                    s += ob.buffer.mass[b] * w::<D>(r2.sqrt(), h);
                });
            }
            if let Some((wl, grid)) = walls {
                wl.for_each_ghost(
                    grid,
                    &f.x[i],
                    &f.v[i],
                    h,
                    h,
                    ghost_mass(p, f, i),
                    p.h_coefficient,
                    |r, _, mg| {
                        s += mg * w::<D>(r.norm(), h);
                    },
                );
            }
            s
        })
        .collect();
    st.fluid.rho0.copy_from_slice(&sums);
    st.fluid.rho.copy_from_slice(&sums);
    let h0 = st.fluid.h0.clone();
    st.fluid.h.copy_from_slice(&h0);
    sc.lists = Some(lists);
    if model.open {
        let (fl, time) = (&st.fluid, st.time);
        if let Some(ob) = st.open.as_mut() {
            ob.update(fl, time, p.g, p.rho_w);
        }
    }
    (loops.finish)(sc, p, st);
    st.initial_mass = st.total_mass();
    if let Some(log) = st.refinement.as_mut().filter(|l| l.reference_area <= 0.0) {
        // A_max,0 when the builder did not set it: the largest area after initialisation
        let f = &st.fluid;
        log.reference_area = (0..f.len())
            .map(|i| f.mass[i] / f.rho[i])
            .fold(0.0, f64::max);
    }
}

/// Relative tolerance of the initial mass balance (well below any physical effect: a depth
/// error of 1e-13·d).
const MASS_BALANCE_TOLERANCE: f64 = 1e-13;
/// Iteration cap of the initial mass balance.
const MASS_BALANCE_MAX_ITERATIONS: u32 = 3000;
/// A particle whose balanced mass falls below this fraction of its nominal mass is dropped
/// at t = 0 (its neighbours already give more than its depth).
const MASS_BALANCE_DROP: f64 = 1e-2;

/// The summation of the initial state (`h = h0`) as rows for [`crate::balance::balance_masses`].
fn summation_rows<const D: usize>(
    sc: &Scratch<D>,
    p: &Params,
    st: &State<D>,
    lists: &NeighbourLists,
) -> crate::balance::SummationRows {
    let f = &st.fluid;
    let walls = wall_parts(sc, st);
    let open = open_parts(sc, st);
    type Row = (f64, Vec<(u32, f64)>, f64);
    let rows: Vec<Row> = (0..f.len())
        .into_par_iter()
        .map(|i| {
            let h = f.h0[i];
            let mut own = w0::<D>(h);
            let mut nb = Vec::with_capacity(lists.of(i).len());
            for &j in lists.of(i) {
                let r = (f.x[i] - f.x[j as usize]).norm();
                let wij = w::<D>(r, h);
                if wij > 0.0 {
                    nb.push((j, wij));
                }
            }
            if let Some((wl, grid)) = walls {
                // ghost mass is proportional to the particle's own: per unit mass here
                wl.for_each_ghost(
                    grid,
                    &f.x[i],
                    &f.v[i],
                    h,
                    h,
                    1.0,
                    p.h_coefficient,
                    |r, _, mg| {
                        own += mg * w::<D>(r.norm(), h);
                    },
                );
            }
            let mut fixed = 0.0;
            if let Some((ob, og)) = open {
                ob.for_each_near(og, &f.x[i], h, |b, _, r2| {
                    fixed += ob.buffer.mass[b] * w::<D>(r2.sqrt(), h);
                });
            }
            (own, nb, fixed)
        })
        .collect();
    let mut out = crate::balance::SummationRows {
        self_weight: Vec::with_capacity(rows.len()),
        neighbours: Vec::with_capacity(rows.len()),
        fixed: Vec::with_capacity(rows.len()),
    };
    for (own, nb, fixed) in rows {
        out.self_weight.push(own);
        out.neighbours.push(nb);
        out.fixed.push(fixed);
    }
    out
}

#[allow(clippy::too_many_lines)]
fn step_impl<const D: usize>(
    sc: &mut Scratch<D>,
    p: &Params,
    model: ModelChoice,
    loops: PairLoops<D>,
    st: &mut State<D>,
    obs: &mut dyn StageObserver,
) -> Result<StepReport, NumericalError> {
    obs.enter(Stage::TimeStep);
    if st.fluid.is_empty() {
        return Err(NumericalError::NoParticles {
            time: st.time,
            step: st.step,
        });
    }
    // ---- 1. time step, cut to the next output time or the end time -------------------
    let bed_h_min = if model.bed {
        st.bottom
            .as_ref()
            .map(|b| b.h.iter().cloned().fold(f64::INFINITY, f64::min))
            .unwrap_or(0.0)
    } else {
        0.0
    };
    let (mut cfl_dt, mut limiter) = courant_dt(p, st, bed_h_min);
    let mut dt_limit = TimeStepLimit::Courant;
    if let (Some(_), Some(grid)) = (st.walls.as_ref(), sc.wall_grid.as_ref()) {
        // positions and h are those of the time step and the momentum sweep
        sc.wall_quiet = wall_quiet(grid, &st.fluid.x, &st.fluid.h);
    }
    if let Some((wl, grid)) = wall_parts(sc, st) {
        // wall limit 0.5·|r|²/|v·r| over the ghosts (SCHEME.md §14 item 2, corrected)
        let f = &st.fluid;
        let quiet = &sc.wall_quiet;
        let refined = p.refinement.is_some();
        let (wdt, wi) = (0..f.len())
            .into_par_iter()
            .with_min_len(PAR_GRAIN)
            .map(|i| {
                let mut lim = f64::INFINITY;
                if walls_quiet(quiet, i, f.h[i]) {
                    return (f64::INFINITY, i);
                }
                wl.for_each_ghost(
                    grid,
                    &f.x[i],
                    &f.v[i],
                    f.h[i],
                    f.h0[i],
                    ghost_mass(p, f, i),
                    p.h_coefficient,
                    |r, vg, _| {
                        // refined runs: the approach speed of the particle and its ghost, whose
                        // velocity differs only in its normal part. The reference's `v_i·r`
                        // counts a particle sliding along the wall past a virtual particle
                        // (r is a point reflection through it) as approaching the wall: with
                        // the daughters' ghosts held on the wall this capped Δt at ~3e-4 s on
                        // the CADAM bend, and with the ghost density cap alone Parma with
                        // splitting took 1,712 steps to 1.5 s (510 with this limit)
                        let vr = if refined {
                            (f.v[i] - vg).dot(&r).abs()
                        } else {
                            f.v[i].dot(&r).abs()
                        };
                        if vr > 0.0 {
                            lim = lim.min(0.5 * r.norm_squared() / vr);
                        }
                    },
                );
                (p.courant * lim, i)
            })
            .reduce(
                || (f64::INFINITY, usize::MAX),
                |a, b| {
                    if b.0 < a.0 || (b.0 == a.0 && b.1 < a.1) {
                        b
                    } else {
                        a
                    }
                },
            );
        if wdt < cfl_dt {
            cfl_dt = wdt;
            limiter = wi;
            dt_limit = TimeStepLimit::Wall;
        }
    }
    if model.open {
        if sc.open_grid.is_none() {
            rebuild_open_grid(sc, st); // first step after a resume
        }
        if let Some(ob) = st.open.as_ref() {
            let odt = p.courant * ob.courant_limit(p.g, p.rho_w);
            if odt < cfl_dt {
                cfl_dt = odt;
                dt_limit = TimeStepLimit::OpenBoundary;
            }
        }
    }
    let mut dt = if !p.variable_dt {
        dt_limit = TimeStepLimit::Fixed;
        p.dt_max
    } else {
        if p.dt_max < cfl_dt || cfl_dt.is_nan() {
            dt_limit = TimeStepLimit::Maximum;
        }
        cfl_dt.min(p.dt_max)
    };
    let t_out = st.next_output as f64 * p.output_interval;
    let target = t_out.min(p.end_time);
    let mut hits_target = false;
    if st.time + dt >= target || target - (st.time + dt) < 1e-3 * dt {
        dt = target - st.time;
        hits_target = true;
    }
    if dt.is_nan() || dt < p.dt_min {
        let li = limiter.min(st.fluid.len() - 1);
        return Err(NumericalError::DtCollapse {
            dt,
            dt_min: p.dt_min,
            time: st.time,
            step: st.step,
            id: st.fluid.id[li],
            position: position_vec(&st.fluid.x[li]),
        });
    }

    let dt_limiter = matches!(dt_limit, TimeStepLimit::Courant | TimeStepLimit::Wall).then(|| {
        let f = &st.fluid;
        let li = limiter.min(f.len() - 1);
        DtLimiter {
            id: f.id[li],
            position: position_vec(&f.x[li]),
            depth: f.rho[li] / p.rho_w,
            speed: f.v[li].norm(),
            h: f.h[li],
        }
    });

    // ---- 2. accelerations and continuity rate at level n -----------------------------
    obs.enter(Stage::Neighbours);
    refresh_lists(&mut sc.lists, &st.fluid.x, &st.fluid.h);
    obs.enter(Stage::Momentum);
    let lists = sc.lists.as_ref().expect("lists were just built");
    let rates = (loops.momentum)(sc, p, model, st, lists);

    // ---- 3. kick and drift (leap-frog, velocity staggered) ---------------------------
    obs.enter(Stage::Integrate);
    let kick = 0.5 * (dt + st.dt_prev);
    let fric = model.friction;
    // no particle may end a step behind a wall: a near-dry particle feels almost no ghost
    // pressure, so every drift is checked against the walls' exact geometry
    let shapes: &[crate::walls::WallShape] = if model.walls { &p.wall_shapes } else { &[] };
    let wall_returns: u32 = {
        // per particle and independent: parallel, same bits for any thread count
        let fl = &mut st.fluid;
        (
            fl.v_half.par_iter_mut().with_min_len(PAR_GRAIN),
            fl.v.par_iter_mut().with_min_len(PAR_GRAIN),
            fl.x.par_iter_mut().with_min_len(PAR_GRAIN),
        )
            .into_par_iter()
            .with_min_len(PAR_GRAIN)
            .zip(rates.par_iter().with_min_len(PAR_GRAIN))
            .map(|((v_half, v, x), (a, _, k))| {
                if fric {
                    // semi-implicit Manning: stable for any k·Δt (the reference is explicit)
                    let vh = (*v_half + a * kick) / (1.0 + kick * k);
                    *v_half = vh;
                    *v = (vh + a * (0.5 * dt)) / (1.0 + 0.5 * dt * k);
                } else {
                    let vh = *v_half + a * kick;
                    *v_half = vh;
                    *v = vh + a * (0.5 * dt);
                }
                let from = *x;
                *x += *v_half * dt;
                u32::from(!shapes.is_empty() && keep_in_front(shapes, &from, x, v, v_half))
            })
            .sum()
    };

    // ---- 4. removals: domain box, h cap (on the predicted h), bed support ------------
    let mut rho_pred: Vec<f64> = rates
        .par_iter()
        .with_min_len(PAR_GRAIN)
        .zip(st.fluid.rho.par_iter().with_min_len(PAR_GRAIN))
        .map(|(r, rho)| rho * (dt * r.1).exp())
        .collect();
    drop(rates);
    let mut exchange = crate::open::Exchange::default();
    if model.open {
        obs.enter(Stage::OpenBoundaries);
        if let Some(ob) = st.open.as_mut() {
            ob.drift(dt);
            exchange = ob.exchange(
                &mut st.fluid,
                &mut rho_pred,
                p.rho_w,
                (&p.domain_min, &p.domain_max),
            );
            if exchange.entered > 0 || exchange.left > 0 {
                sc.lists = None; // indices shifted or particles added
            }
        }
        rebuild_open_grid(sc, st);
        obs.enter(Stage::Integrate);
    }
    let f = &st.fluid;
    // the tests run in parallel; the ledger is then written in index order, as before
    let gone: Vec<(usize, RemovalCause)> = (0..f.len())
        .into_par_iter()
        .with_min_len(PAR_GRAIN)
        .filter_map(|i| {
            let x = &f.x[i];
            let outside = (0..D).any(|d| x[d] < p.domain_min[d] || x[d] > p.domain_max[d]);
            if outside {
                Some((i, RemovalCause::LeftDomain))
            } else if h_of_rho::<D>(f.h0[i], f.rho0[i], rho_pred[i]) > p.h_cap_factor * f.h0[i] {
                Some((i, RemovalCause::HCap))
            } else {
                None
            }
        })
        .collect();
    let mut removed = gone.len() as u32;
    if removed > 0 {
        let mut keep = vec![true; st.fluid.len()];
        for &(i, c) in &gone {
            keep[i] = false;
            st.ledger.record(c, st.fluid.mass[i]);
        }
        st.fluid.retain(&keep);
        retain_vec(&mut rho_pred, &keep);
    }
    // ---- 4a. film particles overrun by deeper water, absorbed (see absorb.rs) ----------
    let absorbed = if p.film_absorption {
        crate::absorb::absorb_overrun(st, &mut rho_pred)
    } else {
        0
    };
    if absorbed > 0 {
        sc.lists = None; // indices shifted
    }
    // ---- 4b. variable resolution: split, then merge (new particles appended in order) --
    let (mut families, mut splits, mut merges) = (Vec::new(), 0u32, 0u32);
    if let Some(rf) = p.refinement.as_ref() {
        obs.enter(Stage::Refinement);
        (families, splits, merges) = refine_particles(rf, p, st, &mut rho_pred).map_err(|e| {
            NumericalError::ParticleBudget {
                wanted: e.wanted,
                max_particles: e.max_particles,
                time: st.time,
                step: st.step,
            }
        })?;
        if merges > 0 {
            sc.lists = None; // indices shifted
        } else if splits > 0 {
            // daughters appended after the mothers, which keep their index: their rows are
            // built at the next refresh
            let n_old = sc.lists.as_ref().map_or(0, NeighbourLists::len);
            match sc.lists.as_mut() {
                Some(l) if n_old <= st.fluid.len() => l.append_unbuilt(&st.fluid.x[n_old..]),
                _ => sc.lists = None,
            }
        }
        obs.enter(Stage::Integrate);
    }
    if model.bed {
        obs.enter(Stage::Bed);
        let lost = interpolate_bed(sc, st, model.balanced, false, p.exact_bed.as_ref());
        obs.enter(Stage::Integrate);
        if !lost.is_empty() {
            let mut keep = vec![true; st.fluid.len()];
            for &i in &lost {
                keep[i] = false;
                st.ledger
                    .record(RemovalCause::NoBedSupport, st.fluid.mass[i]);
            }
            removed += lost.len() as u32;
            st.fluid.retain(&keep);
            retain_vec(&mut rho_pred, &keep);
            crate::refine::retain_families(&mut families, &keep);
        }
    }
    if st.fluid.is_empty() {
        return Err(NumericalError::NoParticles {
            time: st.time + dt,
            step: st.step + 1,
        });
    }

    // ---- 5. depth: predictor, Newton–Raphson on its steps ----------------------------
    let nr = st.step.is_multiple_of(u64::from(p.nr_every_steps.max(1)));
    if removed > 0 {
        sc.lists = None; // indices shifted
    }
    if let (Some(_), Some(grid)) = (st.walls.as_ref(), sc.wall_grid.as_ref()) {
        // positions final for the step: the depth solve and the gradients read these
        sc.wall_quiet = wall_quiet(grid, &st.fluid.x, &st.fluid.h);
    }
    obs.enter(Stage::Density);
    let (nr_max, nr_fail) = if let (true, Some(rf)) = (nr, p.refinement.as_ref()) {
        // scatter form, Jacobi fixed point (SCHEME.md §3.6)
        // disjoint borrows: the walls and buffers are read, the fluid is written
        let walls = st.walls.as_ref().zip(sc.wall_grid.as_ref());
        let open = st.open.as_ref().zip(sc.open_grid.as_ref());
        let (lists, passes, fails) = crate::refine::scatter_density(
            &mut st.fluid,
            &rho_pred,
            sc.lists.take(),
            rf.active_set,
            walls,
            open,
            p.h_coefficient,
            p.nr_tolerance,
            p.nr_max_iterations,
        );
        sc.lists = Some(lists);
        (passes, fails)
    } else {
        density_solve::<D>(sc, p, st, &rho_pred, nr, obs)
    };
    if !families.is_empty() {
        obs.enter(Stage::Refinement);
        crate::refine::correct_velocities(&families, &mut st.fluid, p.rho_w);
        obs.enter(Stage::Density);
    }
    if model.open {
        obs.enter(Stage::OpenBoundaries);
        let fl = &st.fluid;
        let t_new = if hits_target { target } else { st.time + dt };
        if let Some(ob) = st.open.as_mut() {
            ob.update(fl, t_new, p.g, p.rho_w);
        }
    }
    obs.enter(Stage::Gradients);
    (loops.finish)(sc, p, st);
    let split_min_pair_over_h = if families.is_empty() {
        None
    } else {
        let members: Vec<usize> = families.iter().flat_map(|f| f.members.clone()).collect();
        let lists = sc.lists.as_ref().expect("density solve leaves lists");
        crate::refine::min_pair_over_h(&st.fluid, lists, &members)
    };

    // ---- 6. time, counters, checks ---------------------------------------------------
    obs.enter(Stage::Checks);
    st.step += 1;
    st.dt_prev = dt;
    let mut report = StepReport {
        dt,
        dt_limit,
        dt_limiter,
        newton_raphson: nr,
        nr_max_iterations: nr_max,
        nr_not_converged: nr_fail,
        removed,
        entered: exchange.entered,
        left: exchange.left,
        wall_returns,
        particles: st.fluid.len(),
        splits,
        merges,
        absorbed,
        split_min_pair_over_h,
        output: None,
        finished: false,
    };
    if hits_target {
        st.time = target;
        if target == t_out {
            report.output = Some(st.next_output);
            st.next_output += 1;
        }
        if target >= p.end_time {
            report.finished = true;
        }
    } else {
        st.time += dt;
    }
    check_finite(st)?;
    Ok(report)
}

/// The acceleration sweep at level n (SCHEME.md §4.1–4.6, §5.3–5.4): pressure and
/// stabilisation over fluid pairs, wall ghosts and buffer particles, then the bed slope
/// source and the Manning coefficient per particle. Generic only over what changes the pair
/// loop: the stabilisation term and MUSCL.
#[allow(clippy::too_many_lines)]
fn momentum_rates<const D: usize, S: StabilisationTerm, const MUSCL: bool>(
    sc: &Scratch<D>,
    p: &Params,
    model: ModelChoice,
    st: &State<D>,
    lists: &NeighbourLists,
) -> Vec<Rate<D>> {
    let stab = S::from_choice(p.stabilisation);
    let f = &st.fluid;
    let walls = wall_parts(sc, st);
    let quiet = &sc.wall_quiet;
    let open = open_parts(sc, st);
    let g = p.g;
    let rw = p.rho_w;
    // well-balanced bed terms (a run-time choice, fixed for the run; only with a bed)
    let balanced = model.balanced && !S::RIEMANN;
    // per-particle constants, so the pair loop pays no sqrt, division or power per pair
    let aux: Vec<Aux<D>> = (0..f.len())
        .into_par_iter()
        .with_min_len(PAR_GRAIN)
        .map(|i| {
            let d = f.rho[i] / rw;
            let c = (g * d).sqrt();
            Aux {
                k: Scaled::new::<D>(f.h[i]),
                d,
                eta: if balanced { d + f.bed[i] } else { d },
                wave: c + f.v[i].norm(),
                beta: beta::<D>(f.rho[i], f.alpha[i]),
                vol: f.mass[i] / f.rho[i],
                half_weight: f.mass[i] * g / (2.0 * rw),
            }
        })
        .collect();
    let (bed, fric) = (model.bed, model.friction);
    // which bottom particles lie under water (within h of a fluid particle): the dry ones
    // are the missing side of an edge particle (the front term, balance.rs)
    let wet_bed = if balanced {
        wet_bottom(sc, st)
    } else {
        Vec::new()
    };
    (0..f.len())
        .into_par_iter()
        .with_min_len(PAR_GRAIN)
        .map(|i| {
            let xi = f.x[i];
            let vi = f.v[i];
            let hi = f.h[i];
            let rhoi = f.rho[i];
            let ai = &aux[i];
            let (di, bi) = (ai.d, ai.beta);
            let mut acc = Vector::<D>::zeros();
            let mut ar = 0.0;
            // balanced form: Σ V_j (η_j − η_i) ∇W_ij(h_i) and its correction matrix
            let mut surf = crate::balance::SurfaceGradient::<D>::new();
            // and how much of the support is missing (the front term; see balance.rs)
            let mut deficit = crate::balance::SupportDeficit::<D>::new();
            // and the reference pressure, which takes over at a front (see balance.rs)
            let mut p_ref = Vector::<D>::zeros();
            if balanced {
                deficit.add_self(ai.k.value(0.0), ai.vol);
            }
            for &j in lists.of(i) {
                let j = j as usize;
                let rv = xi - f.x[j];
                let r2 = rv.norm_squared();
                if r2 < COINCIDENT {
                    continue;
                }
                let hj = f.h[j];
                let reach = 2.0 * hi.max(hj);
                if r2 >= reach * reach {
                    continue;
                }
                let aj = &aux[j];
                let r = r2.sqrt();
                let inv_r = 1.0 / r;
                let gi = rv * (ai.k.slope(r) * inv_r);
                let gj = rv * (aj.k.slope(r) * inv_r);
                let vj = f.v[j];
                let rhoj = f.rho[j];
                let (dj, bj) = (aj.d, aj.beta);
                let mj = f.mass[j];
                // velocity jump v_R − v_L (R = i, L = j), MUSCL-limited when on
                let mut jump = vi - vj;
                if MUSCL {
                    for c in 0..D {
                        jump[c] = limited_jump(
                            jump[c],
                            f.grad_v[i].column(c).dot(&rv),
                            f.grad_v[j].column(c).dot(&rv),
                        );
                    }
                }
                if S::RIEMANN {
                    let n = rv * inv_r;
                    let (mut d_l, mut d_r) = (dj, di);
                    if MUSCL {
                        let dd = di - dj;
                        if dd.abs() > 1e-5 {
                            let phi = |x: f64| x.clamp(0.0, 1.0);
                            d_l = dj + 0.5 * phi(f.grad_d[j].dot(&rv) / dd) * dd;
                            d_r = di - 0.5 * phi(f.grad_d[i].dot(&rv) / dd) * dd;
                        }
                    }
                    // reconstructed states about the pair's mean velocity
                    let mean = 0.5 * (vi + vj);
                    let u_r = (mean + 0.5 * jump).dot(&n);
                    let u_l = (mean - 0.5 * jump).dot(&n);
                    let ds = two_shock_depth(g, d_l, d_r, u_l, u_r);
                    let pstar = 0.5 * g * rw * ds * ds;
                    acc -= mj * pstar * (gi * (bi / (rhoi * rhoi)) + gj * (bj / (rhoj * rhoj)));
                } else {
                    let c_bar = ai.wave.max(aj.wave);
                    let h_bar = 0.5 * (hi + hj);
                    let rho_bar = 0.5 * rw * (di + dj);
                    let pi = stab.pi(rv.dot(&jump), r2, c_bar, h_bar, rho_bar);
                    if balanced {
                        // the pressure is −g∇η below; the pair keeps its stabilisation
                        surf.add(&rv, &gi, aj.vol, aj.eta - ai.eta);
                        deficit.add(1.0, aj.vol, ai.k.value(r), &gi);
                        p_ref -= (gi * bi + gj * bj) * aj.half_weight;
                        acc -= (gi + gj) * (0.5 * mj * pi);
                    } else {
                        acc -=
                            mj * ((gi * bi + gj * bj) * (g / (2.0 * rw)) + (gi + gj) * (0.5 * pi));
                    }
                }
                ar += aj.vol * (vi - vj).dot(&gi);
            }
            if let (Some((wl, grid)), false) = (walls, walls_quiet(quiet, i, hi)) {
                let ci = (g * di).sqrt();
                wl.for_each_ghost(
                    grid,
                    &xi,
                    &vi,
                    hi,
                    f.h0[i],
                    ghost_mass(p, f, i),
                    p.h_coefficient,
                    |r, vg, mg| {
                        let r2 = r.norm_squared();
                        if r2 < COINCIDENT {
                            return;
                        }
                        let rn = r2.sqrt();
                        let grad = r * (ai.k.slope(rn) / rn);
                        if S::RIEMANN {
                            let n = r / rn;
                            let ds = two_shock_depth(g, di, di, vg.dot(&n), vi.dot(&n));
                            let pstar = 0.5 * g * rw * ds * ds;
                            acc -= grad * (mg * pstar * 2.0 * bi / (rhoi * rhoi));
                        } else {
                            // ghost pair: ρ̄ = ρ_i, h̄ = h_i, c̄ = c_i (SCHEME.md §14 item 1)
                            let pi = stab.pi(r.dot(&(vi - vg)), r2, ci, hi, rhoi);
                            // balanced: the ghost carries η_g = η_i, no surface difference
                            let pressure = if balanced {
                                deficit.add(mg / f.mass[i], mg / rhoi, ai.k.value(rn), &grad);
                                p_ref -= grad * (mg * g / rw * bi);
                                0.0
                            } else {
                                g / rw * bi
                            };
                            acc -= grad * (mg * (pressure + pi));
                        }
                        ar += (mg / rhoi) * (vi - vg).dot(&grad);
                    },
                );
            }
            if let Some((ob, og)) = open {
                // buffer particles of open boundaries: both halves at h_i (SCHEME.md §8.2,
                // §14 item 12), β_b = 1 (α_b = Dρ_b), zero MUSCL gradient
                let buf = &ob.buffer;
                ob.for_each_near(og, &xi, hi, |b, rv, r2| {
                    if r2 < COINCIDENT {
                        return;
                    }
                    let r = r2.sqrt();
                    let gi = rv * (ai.k.slope(r) / r);
                    let (mb, rhob, vb) = (buf.mass[b], buf.rho[b], buf.v[b]);
                    let db = rhob / rw;
                    let mut jump = vi - vb;
                    if MUSCL {
                        for c in 0..D {
                            jump[c] = limited_jump(jump[c], f.grad_v[i].column(c).dot(&rv), 0.0);
                        }
                    }
                    if S::RIEMANN {
                        let n = rv / r;
                        let mut d_r = di;
                        if MUSCL {
                            let dd = di - db;
                            if dd.abs() > 1e-5 {
                                d_r = di - 0.5 * (f.grad_d[i].dot(&rv) / dd).clamp(0.0, 1.0) * dd;
                            }
                        }
                        let mean = 0.5 * (vi + vb);
                        let u_r = (mean + 0.5 * jump).dot(&n);
                        let u_l = (mean - 0.5 * jump).dot(&n);
                        let ds = two_shock_depth(g, db, d_r, u_l, u_r);
                        let pstar = 0.5 * g * rw * ds * ds;
                        acc -= gi * (mb * pstar * (bi / (rhoi * rhoi) + 1.0 / (rhob * rhob)));
                    } else {
                        let c_bar = ai.wave.max((g * db).sqrt() + vb.norm());
                        let rho_bar = 0.5 * rw * (di + db);
                        let pi = stab.pi(rv.dot(&jump), r2, c_bar, hi, rho_bar);
                        if balanced {
                            // a buffer particle stands on the bed under particle i (the
                            // boundaries sit where the bed is flat): η_b − η_i = d_b − d_i
                            surf.add(&rv, &gi, mb / rhob, db - di);
                            deficit.add(1.0, mb / rhob, ai.k.value(r), &gi);
                            p_ref -= gi * (mb * (bi + 1.0) * (g / (2.0 * rw)));
                            acc -= gi * (mb * pi);
                        } else {
                            acc -= gi * (mb * ((bi + 1.0) * (g / (2.0 * rw)) + pi));
                        }
                    }
                    ar += (mb / rhob) * (vi - vb).dot(&gi);
                });
            }
            // friction coefficient k with S_f = k·v (applied semi-implicitly in the kick)
            let k = if fric {
                let n = if bed { f.manning[i] } else { p.flat_manning };
                let dd = di.max(p.friction_min_depth);
                g * n * n * vi.norm() / dd.powf(4.0 / 3.0)
            } else {
                0.0
            };
            if balanced {
                // the missing side of an edge particle: the lowest dry bed in its support
                let front = match deficit.front(hi) {
                    Some(weight) => match lowest_dry_bed(sc, st, &wet_bed, &xi, hi) {
                        // a dry point less than the bed's rise over h below the surface
                        // is the shoreline between two particles, not a drop
                        Some(b_dry) => {
                            let bed_out = b_dry + f.bed_grad[i].norm() * hi;
                            crate::balance::front_blend(weight, di, ai.eta, bed_out)
                        }
                        None => 0.0,
                    },
                    None => 0.0,
                };
                // and where particles crowd together, whose repulsion only it has
                let blend = front.max(deficit.crowd().unwrap_or(0.0));
                let (gb, hb) = (&f.bed_grad[i], &f.bed_hess[i]);
                let a_bal =
                    crate::balance::balanced_acceleration(g, surf.gradient(), &acc, &vi, gb, hb);
                if blend > 0.0 {
                    let a_ref = crate::balance::reference_acceleration(g, p_ref, &acc, &vi, gb, hb);
                    acc += a_bal * (1.0 - blend) + a_ref * blend;
                } else {
                    acc += a_bal;
                }
            } else if bed {
                // slope source S_bed (SCHEME.md §5.3)
                acc -= crate::balance::slope_source(g, &acc, &vi, &f.bed_grad[i], &f.bed_hess[i]);
            }
            (acc, ar, k)
        })
        .collect()
}

/// Split, then merge (SCHEME.md §9); returns this step's families and the counts.
#[allow(clippy::type_complexity)]
fn refine_particles<const D: usize>(
    rf: &crate::refine::Refinement,
    p: &Params,
    st: &mut State<D>,
    rho_pred: &mut Vec<f64>,
) -> Result<(Vec<crate::refine::Family<D>>, u32, u32), crate::refine::BudgetExceeded> {
    let mut families = crate::refine::split(rf, p.rho_w, st, rho_pred, &p.wall_shapes)?;
    let splits = families.len() as u32;
    let mut busy = vec![false; st.fluid.len()];
    for fam in &families {
        for &k in &fam.members {
            busy[k] = true;
        }
    }
    let merges = crate::refine::merge(rf, p.rho_w, st, rho_pred, &busy, &mut families);
    Ok((families, splits, merges))
}

pub(crate) fn retain_vec(v: &mut Vec<f64>, keep: &[bool]) {
    let mut k = 0;
    v.retain(|_| {
        k += 1;
        keep[k - 1]
    });
}

/// Per-particle depth solve from the starting densities `rho_start`: Newton–Raphson when
/// `nr`, otherwise the predictor is final. Returns the largest iteration count and the number
/// of particles that did not converge. Leaves neighbour lists valid for the final `h`.
/// Runs inside [`Stage::Density`]; list checks and builds are reported to `obs` as
/// [`Stage::Neighbours`], followed by [`Stage::Density`] again.
fn density_solve<const D: usize>(
    sc: &mut Scratch<D>,
    p: &Params,
    st: &mut State<D>,
    rho_start: &[f64],
    nr: bool,
    obs: &mut dyn StageObserver,
) -> (u32, u32) {
    let f = &st.fluid;
    let h_start: Vec<f64> = (0..f.len())
        .into_par_iter()
        .with_min_len(PAR_GRAIN)
        .map(|i| h_of_rho::<D>(f.h0[i], f.rho0[i], rho_start[i]))
        .collect();
    // Lists from the previous step are reused while still valid (Verlet-style); results do
    // not depend on it, since every sum tests the exact kernel support.
    obs.enter(Stage::Neighbours);
    refresh_lists(&mut sc.lists, &f.x, &h_start);
    let reused = sc.lists.take();
    if !nr {
        let lists = reused.expect("lists were just refreshed");
        obs.enter(Stage::Density);
        sc.lists = Some(lists);
        st.fluid.rho.copy_from_slice(rho_start);
        st.fluid.h = h_start;
        return (0, 0);
    }
    let walls = wall_parts(sc, st);
    let quiet = &sc.wall_quiet;
    let open = open_parts(sc, st);
    let dim = D as f64;
    // one particle's Newton–Raphson from its start: (ρ, h, iterations, converged, largest h of
    // its iterates); it reads only its own row, so it is exact whenever the row held every
    // neighbour within 2·(largest h)
    let solve_one = |i: usize, lists: &NeighbourLists| -> (f64, f64, u32, bool, f64) {
        let xi = f.x[i];
        let (m, h0, rho0) = (f.mass[i], f.h0[i], f.rho0[i]);
        let mut rho = rho_start[i];
        let mut h = h_of_rho::<D>(h0, rho0, rho);
        let mut h_peak = h;
        let mut fixed_point = false;
        let mut converged = false;
        let mut iters = 0;
        while iters <= p.nr_max_iterations {
            iters += 1;
            h_peak = h_peak.max(h);
            let k = Scaled::new::<D>(h);
            let mut s = m * k.w;
            let mut alpha = 0.0;
            let lim = 4.0 * h * h;
            for &j in lists.of(i) {
                let j = j as usize;
                let r2 = (xi - f.x[j]).norm_squared();
                if r2 < lim {
                    let r = r2.sqrt();
                    s += f.mass[j] * k.value(r);
                    alpha -= f.mass[j] * r * k.slope(r);
                }
            }
            if let (Some((wl, grid)), false) = (walls, walls_quiet(quiet, i, h)) {
                wl.for_each_ghost(grid, &xi, &f.v[i], h, h0, m, p.h_coefficient, |r, _, mg| {
                    let r = r.norm();
                    s += mg * k.value(r);
                    alpha -= mg * r * k.slope(r);
                });
            }
            if let Some((ob, og)) = open {
                ob.for_each_near(og, &xi, h, |b, _, r2| {
                    let r = r2.sqrt();
                    s += ob.buffer.mass[b] * k.value(r);
                    alpha -= ob.buffer.mass[b] * r * k.slope(r);
                });
            }
            let res = rho - s;
            converged = res.abs() < p.nr_tolerance * rho;
            if !fixed_point && h_floored(rho0, rho) {
                // h at its floor does not follow ρ: the density is the sum at that h
                rho = s;
                h = h_of_rho::<D>(h0, rho0, rho);
            } else if !fixed_point {
                let next = rho * (1.0 - dim * res / (dim * res + alpha));
                if next > 0.0 && next.is_finite() {
                    rho = next;
                    h = h_of_rho::<D>(h0, rho0, rho);
                } else {
                    fixed_point = true;
                }
            }
            if fixed_point {
                // safeguard of the reference: fixed-point iteration with h ≥ h0
                rho = s;
                h = h_of_rho::<D>(h0, rho0, rho).max(h0);
            }
            if converged {
                break;
            }
        }
        (rho, h, iters, converged, h_peak.max(h))
    };
    let mut lists = reused.expect("lists were just refreshed");
    obs.enter(Stage::Density);
    let mut results: Vec<(f64, f64, u32, bool, f64)> = (0..f.len())
        .into_par_iter()
        .with_min_len(PAR_GRAIN)
        .map(|i| solve_one(i, &lists))
        .collect();
    // what the lists hold: every pair within 2·max(H_i, H_j)
    let mut held = h_start;
    loop {
        let ceiling = lists
            .ceiling(&f.x, &held)
            .expect("lists valid for the h they were refreshed for");
        // a particle whose iterates outgrew what its row is known to hold is solved again
        // from the same start with lists refreshed for them (deterministic: the same bits
        // as if the lists had been wide enough from the start)
        let redo: Vec<usize> = (0..f.len())
            .filter(|&i| results[i].4 > ceiling[i])
            .collect();
        if redo.is_empty() {
            break;
        }
        obs.enter(Stage::Neighbours);
        for &i in &redo {
            held[i] = held[i].max(results[i].4);
        }
        lists.refresh(&f.x, &held, REACH_MARGIN);
        obs.enter(Stage::Density);
        let again: Vec<(f64, f64, u32, bool, f64)> =
            redo.par_iter().map(|&i| solve_one(i, &lists)).collect();
        for (&i, r) in redo.iter().zip(again) {
            results[i] = r;
        }
    }
    // write back in parallel; the reductions are a max and an integer count (exact)
    let fl = &mut st.fluid;
    let (nmax, fails) = fl
        .rho
        .par_iter_mut()
        .with_min_len(PAR_GRAIN)
        .zip(fl.h.par_iter_mut().with_min_len(PAR_GRAIN))
        .zip(results.par_iter().with_min_len(PAR_GRAIN))
        .map(|((rho, h), r)| {
            *rho = r.0;
            *h = r.1;
            (r.2, u32::from(!r.3))
        })
        .reduce(|| (0, 0), |a, b| (a.0.max(b.0), a.1 + b.1));
    sc.lists = Some(lists);
    (nmax, fails)
}

/// Lists valid for particles at `x` with smoothing lengths `h`: the previous ones as they
/// are while still valid (Verlet-style), else with the stale rows rebuilt
/// ([`NeighbourLists::refresh`]), or built anew when there are none. The results do not
/// depend on which: every sum tests the exact kernel support over sorted rows.
fn refresh_lists<const D: usize>(lists: &mut Option<NeighbourLists>, x: &[Vector<D>], h: &[f64]) {
    match lists {
        Some(l) if l.valid_for(x, h) => {}
        Some(l) => {
            l.refresh(x, h, REACH_MARGIN);
        }
        None => {
            let reach: Vec<f64> = h
                .par_iter()
                .with_min_len(PAR_GRAIN)
                .map(|h| h * REACH_MARGIN)
                .collect();
            *lists = Some(NeighbourLists::build(x, &reach));
        }
    }
}

/// After the depth is final: α (Ω), and the MUSCL gradients (with the kernel-gradient
/// correction matrix) the next step's stabilisation uses.
fn finish_density<const D: usize, S: StabilisationTerm, const MUSCL: bool>(
    sc: &mut Scratch<D>,
    p: &Params,
    st: &mut State<D>,
) {
    let lists = sc.lists.as_ref().expect("density solve leaves lists");
    let f = &st.fluid;
    let rw = p.rho_w;
    let walls = wall_parts(sc, st);
    let quiet = &sc.wall_quiet;
    let open = open_parts(sc, st);
    type Grads<const D: usize> = (Matrix<D>, Vector<D>);
    // each particle's volume once, not once per pair (the same division: the same bits)
    let volume: Vec<f64> = if MUSCL {
        f.mass
            .par_iter()
            .with_min_len(PAR_GRAIN)
            .zip(f.rho.par_iter().with_min_len(PAR_GRAIN))
            .map(|(m, rho)| m / rho)
            .collect()
    } else {
        Vec::new()
    };
    let out: Vec<(f64, Grads<D>)> = (0..f.len())
        .into_par_iter()
        .with_min_len(PAR_GRAIN)
        .map(|i| {
            let xi = f.x[i];
            let h = f.h[i];
            let mut alpha = 0.0;
            let mut m = Matrix::<D>::zeros();
            let mut gv = Matrix::<D>::zeros();
            let mut gd = Vector::<D>::zeros();
            let k = Scaled::new::<D>(h);
            let lim = 4.0 * h * h;
            for &j in lists.of(i) {
                let j = j as usize;
                let rv = xi - f.x[j];
                let r2 = rv.norm_squared();
                if r2 < lim {
                    let r = r2.sqrt();
                    let dw = k.slope(r);
                    alpha -= f.mass[j] * r * dw;
                    if MUSCL && r * r >= COINCIDENT {
                        let vj = volume[j];
                        let grad = rv * (dw / r);
                        m += (grad * vj) * (-rv).transpose();
                        let dv = f.v[j] - f.v[i];
                        gv += (grad * vj) * dv.transpose();
                        if S::RIEMANN {
                            gd += grad * (vj * (f.rho[j] - f.rho[i]) / rw);
                        }
                    }
                }
            }
            if let (Some((wl, grid)), false) = (walls, walls_quiet(quiet, i, h)) {
                wl.for_each_ghost(
                    grid,
                    &xi,
                    &f.v[i],
                    h,
                    f.h0[i],
                    ghost_mass(p, f, i),
                    p.h_coefficient,
                    |r, _, mg| {
                        let r = r.norm();
                        alpha -= mg * r * k.slope(r);
                    },
                );
            }
            if let Some((ob, og)) = open {
                let buf = &ob.buffer;
                ob.for_each_near(og, &xi, h, |b, rv, r2| {
                    let r = r2.sqrt();
                    let dw = k.slope(r);
                    alpha -= buf.mass[b] * r * dw;
                    if MUSCL && r2 >= COINCIDENT {
                        let vb = buf.mass[b] / buf.rho[b];
                        let grad = rv * (dw / r);
                        m += (grad * vb) * (-rv).transpose();
                        gv += (grad * vb) * (buf.v[b] - f.v[i]).transpose();
                        if S::RIEMANN {
                            gd += grad * (vb * (buf.rho[b] - f.rho[i]) / rw);
                        }
                    }
                });
            }
            if MUSCL {
                if let Some(l) = correction(&m) {
                    gv = l * gv;
                    gd = l * gd;
                }
            }
            (alpha, (gv, gd))
        })
        .collect();
    // written back in parallel (per particle, no reduction)
    let fl = &mut st.fluid;
    let n = out.len();
    fl.alpha.resize(n, 0.0);
    if MUSCL {
        fl.grad_v.resize(n, Matrix::<D>::zeros());
        fl.grad_d
            .resize(if S::RIEMANN { n } else { 0 }, Vector::<D>::zeros());
        let dst = (
            fl.alpha.par_iter_mut().with_min_len(PAR_GRAIN),
            fl.grad_v.par_iter_mut().with_min_len(PAR_GRAIN),
        );
        dst.into_par_iter()
            .with_min_len(PAR_GRAIN)
            .zip(out.par_iter().with_min_len(PAR_GRAIN))
            .for_each(|((a, v), (oa, (ov, _)))| (*a, *v) = (*oa, *ov));
        if S::RIEMANN {
            fl.grad_d
                .par_iter_mut()
                .with_min_len(PAR_GRAIN)
                .zip(out.par_iter().with_min_len(PAR_GRAIN))
                .for_each(|(d, (_, (_, od)))| *d = *od);
        }
    } else {
        fl.alpha
            .par_iter_mut()
            .with_min_len(PAR_GRAIN)
            .zip(out.par_iter().with_min_len(PAR_GRAIN))
            .for_each(|(a, (oa, _))| *a = *oa);
    }
}

/// Kernel-gradient correction `L = M⁻¹`, or `None` (identity) when `|det M| ≤ 1e-6`.
pub(crate) fn correction<const D: usize>(m: &Matrix<D>) -> Option<Matrix<D>> {
    let mut inv = Matrix::<D>::zeros();
    match D {
        1 => {
            let det = m[(0, 0)];
            if det.abs() <= 1e-6 {
                return None;
            }
            inv[(0, 0)] = 1.0 / det;
        }
        2 => {
            let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
            if det.abs() <= 1e-6 {
                return None;
            }
            inv[(0, 0)] = m[(1, 1)] / det;
            inv[(1, 1)] = m[(0, 0)] / det;
            inv[(0, 1)] = -m[(0, 1)] / det;
            inv[(1, 0)] = -m[(1, 0)] / det;
        }
        _ => unreachable!("D is 1 or 2"),
    }
    Some(inv)
}

/// Shepard bed elevation, Manning n, corrected bed gradient and Hessian at every fluid
/// particle (SCHEME.md §5.2). Returns the particles no bottom particle reaches.
///
/// With `fluid_scale` (the balanced form) each particle reads the bed through kernels at least
/// its own `h0` wide ([`crate::bed::BedSampler::sample`]); with `direct`, every particle sums
/// the bottom particles (no lattice). With `formula`, the bed's formula at every particle
/// instead of any sum ([`crate::exact_bed`]).
fn interpolate_bed<const D: usize>(
    sc: &mut Scratch<D>,
    st: &mut State<D>,
    fluid_scale: bool,
    direct: bool,
    formula: Option<&crate::exact_bed::ExactBed>,
) -> Vec<usize> {
    let (Some(_), Some(bed)) = (st.bottom.as_ref(), sc.bed.as_mut()) else {
        return Vec::new();
    };
    if let Some(formula) = formula {
        // the formula reaches everywhere: no particle loses its bed
        let fl = &mut st.fluid;
        let samples: Vec<_> =
            fl.x.par_iter()
                .with_min_len(PAR_GRAIN)
                .map(|x| formula.sample(x))
                .collect();
        fl.bed = samples.iter().map(|s| s.elevation).collect();
        fl.manning = samples.iter().map(|s| s.manning).collect();
        fl.bed_grad = samples.iter().map(|s| s.gradient).collect();
        fl.bed_hess = samples.iter().map(|s| s.hessian).collect();
        return Vec::new();
    }
    let widths = fluid_scale.then_some(st.fluid.h0.as_slice());
    let res = bed.sample(&st.fluid.x, widths, direct);
    let mut lost = Vec::new();
    let fl = &mut st.fluid;
    let n = fl.len();
    fl.bed.resize(n, 0.0);
    fl.manning.resize(n, 0.0);
    fl.bed_grad.resize(n, Vector::<D>::zeros());
    fl.bed_hess.resize(n, Matrix::<D>::zeros());
    for (i, r) in res.into_iter().enumerate() {
        match r {
            Some(b) => {
                fl.bed[i] = b.elevation;
                fl.manning[i] = b.manning;
                fl.bed_grad[i] = b.gradient;
                fl.bed_hess[i] = b.hessian;
            }
            None => lost.push(i),
        }
    }
    lost
}

/// For each bottom particle, whether it lies under water: within its own `h` of a fluid
/// particle, within the largest fluid `h` of a buffer particle of an open boundary (the
/// water continues there), or within twice that of a virtual wall particle (the wall closes
/// the support; what lies behind it is not the missing side). A lattice of fluid particles at
/// spacing `h/1.2` covers every point between them, so the dry bottom particles are those
/// beyond the water's edge.
fn wet_bottom<const D: usize>(sc: &Scratch<D>, st: &State<D>) -> Vec<bool> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let (Some(bot), Some(sampler)) = (st.bottom.as_ref(), sc.bed.as_ref()) else {
        return Vec::new();
    };
    let grid = sampler.grid();
    let wet: Vec<AtomicBool> = (0..bot.len()).map(|_| AtomicBool::new(false)).collect();
    // a boolean OR: the result does not depend on the order of the stores
    let mark = |x: &Vector<D>, radius: f64| {
        grid.for_each_candidate(x, radius, |k| {
            if (x - bot.x[k]).norm_squared() < radius * radius {
                wet[k].store(true, Ordering::Relaxed);
            }
        });
    };
    let f = &st.fluid;
    (0..f.len())
        .into_par_iter()
        .with_min_len(PAR_GRAIN)
        .for_each(|i| {
            sampler.for_each_within(i, &f.x[i], f.h[i], |k| {
                wet[k].store(true, Ordering::Relaxed);
            });
        });
    let h_max = f.h.iter().cloned().fold(0.0, f64::max);
    if let Some(ob) = st.open.as_ref() {
        ob.buffer
            .x
            .par_iter()
            .with_min_len(PAR_GRAIN)
            .for_each(|x| mark(x, h_max));
    }
    if let Some(wl) = st.walls.as_ref() {
        wl.x.par_iter()
            .with_min_len(PAR_GRAIN)
            .for_each(|x| mark(x, 2.0 * h_max));
    }
    wet.into_iter().map(AtomicBool::into_inner).collect()
}

/// The lowest elevation of the dry bottom particles (see [`wet_bottom`]) within the fluid
/// kernel's reach `2h` of `x` (`None`: no dry bed there, the support is cut by walls or
/// buffers only).
fn lowest_dry_bed<const D: usize>(
    sc: &Scratch<D>,
    st: &State<D>,
    wet: &[bool],
    x: &Vector<D>,
    h: f64,
) -> Option<f64> {
    let (bot, grid) = (st.bottom.as_ref()?, sc.bed.as_ref()?.grid());
    let reach2 = 4.0 * h * h;
    let mut lowest: Option<f64> = None;
    grid.for_each_candidate(x, 2.0 * h, |k| {
        if !wet[k] && (x - bot.x[k]).norm_squared() < reach2 {
            let b = bot.elevation[k];
            lowest = Some(lowest.map_or(b, |l| l.min(b)));
        }
    });
    lowest
}

fn check_finite<const D: usize>(st: &State<D>) -> Result<(), NumericalError> {
    let f = &st.fluid;
    let bad = (0..f.len())
        .into_par_iter()
        .with_min_len(PAR_GRAIN)
        .find_first(|&i| {
            !(f.rho[i].is_finite()
                && f.h[i].is_finite()
                && f.x[i].iter().all(|c| c.is_finite())
                && f.v[i].iter().all(|c| c.is_finite()))
        });
    if let Some(i) = bad {
        let field = if !f.rho[i].is_finite() {
            "depth"
        } else if !f.h[i].is_finite() {
            "smoothing length"
        } else if !f.x[i].iter().all(|c| c.is_finite()) {
            "position"
        } else {
            "velocity"
        };
        return Err(NumericalError::NonFinite {
            id: f.id[i],
            position: position_vec(&f.x[i]),
            field,
            time: st.time,
            step: st.step,
        });
    }
    Ok(())
}

/// Shepard-interpolated bed elevation of `bottom` at arbitrary points (`None` where no bottom
/// particle reaches). Used to turn an initial free surface into depth.
pub fn bed_elevation_at<const D: usize>(
    bottom: &crate::state::BottomParticles<D>,
    points: &[Vector<D>],
) -> Vec<Option<f64>> {
    let hmax = bottom.h.iter().cloned().fold(0.0, f64::max);
    let grid = CellGrid::build(&bottom.x, 2.0 * hmax);
    points
        .par_iter()
        .with_min_len(PAR_GRAIN)
        .map(|xi| {
            let (mut s0, mut sb) = (0.0, 0.0);
            grid.for_each_candidate(xi, 2.0 * hmax, |k| {
                let r = (xi - bottom.x[k]).norm();
                let vw = bottom.area[k] * w::<D>(r, bottom.h[k]);
                s0 += vw;
                sb += bottom.elevation[k] * vw;
            });
            (s0 > 0.0).then(|| sb / s0)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walls::Walls;

    /// A particle called quiet finds no ghost at any `h` up to its quiet radius, a particle
    /// next to the wall is never called quiet, and particles far off are (so the skip is
    /// both exact and used).
    #[test]
    fn wall_quiet_particles_find_no_ghost_within_their_radius() {
        let (dv, h) = (0.01, 0.024);
        let mut w = Walls::<2>::default();
        for k in 0..200 {
            w.push(
                Vector::<2>::new(f64::from(k) * dv, 0.0),
                Vector::<2>::new(0.0, 1.0),
                dv,
            );
        }
        let grid = CellGrid::build(&w.x, 2.0 * h);
        let x: Vec<Vector<2>> = (0..60)
            .map(|k| Vector::<2>::new(0.05 + 0.03 * f64::from(k), 0.004 * f64::from(k)))
            .collect();
        let hs = vec![h; x.len()];
        let quiet = wall_quiet(&grid, &x, &hs);
        let v = Vector::<2>::new(0.1, -0.2);
        let mut quiet_count = 0;
        for (i, xi) in x.iter().enumerate() {
            let ghosts_at = |hq: f64| {
                let mut n = 0;
                w.for_each_ghost(&grid, xi, &v, hq, h, 1.0, 1.2, |_, _, _| n += 1);
                n
            };
            if quiet[i] > 0.0 {
                quiet_count += 1;
                for s in [0.5, 0.9, 1.0, 1.2, REACH_MARGIN] {
                    assert!(walls_quiet(&quiet, i, s * h));
                    assert_eq!(ghosts_at(s * h), 0, "particle {i} at {xi:?}, h {}", s * h);
                }
            } else if xi[1] < h {
                // its mirror ghost, 2d behind it, is within its support
                assert!(ghosts_at(h) > 0, "particle {i} at {xi:?} sees the wall");
            }
            if xi[1] < 2.0 * REACH_MARGIN * h {
                assert!(
                    quiet[i] < 0.0,
                    "particle {i} at {xi:?} is within reach of the wall"
                );
            }
        }
        assert!(quiet_count > 10, "{quiet_count} quiet particles");
        // an h beyond the quiet radius is never skipped
        assert!(!walls_quiet(&quiet, 59, 1.01 * REACH_MARGIN * h));
    }
}
