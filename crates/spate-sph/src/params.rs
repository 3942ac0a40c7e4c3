//! Run constants of a scene, fixed for the whole run (never part of the time-dependent state).

use serde::{Deserialize, Serialize};

/// Which stabilisation term the momentum equation carries (SWE-SPHysics option 1, 2 or 3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Stabilisation {
    /// Monaghan artificial viscosity with coefficient `alpha`, active on approaching pairs only.
    ArtificialViscosity {
        /// The viscosity coefficient α (2.0 in every seed case).
        alpha: f64,
    },
    /// Lax–Friedrichs flux (Ata & Soulaimani), on approaching and receding pairs.
    LaxFriedrichs,
    /// Toro's two-shock approximate Riemann solver for the pair pressure.
    TwoShockRiemann,
}

/// How the pressure and bed-slope terms are discretised over a bed of bottom particles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum BedBalance {
    /// Well-balanced: the momentum equation carries `−g∇η` of the surface `η = d + b`, as a
    /// corrected SPH difference over the fluid neighbours, which is zero to round-off for a
    /// flat surface whatever the bed; the bed term keeps only the bed-following (curvature
    /// and slope) correction; the initial masses are adjusted so that the summation depth
    /// reproduces the scene's surface. The default.
    #[default]
    SurfaceGradient,
    /// SWE-SPHysics: the variationally consistent `−g∇d` of the summation depth plus the
    /// slope source with the corrected bed gradient of the bottom particles (SCHEME.md §5.3);
    /// still water over an uneven bed moves.
    Reference,
}

/// Constants of a run: physics, numerics and the output schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Gravity (m/s²).
    pub g: f64,
    /// Conventional water density ρw (kg/m³); `ρ = ρw·d`.
    pub rho_w: f64,
    /// Stabilisation option.
    pub stabilisation: Stabilisation,
    /// MUSCL reconstruction with the minmod limiter in the stabilisation term.
    pub muscl: bool,
    /// Smoothing-length coefficient `h0 = coef·Δx` of the fluid (sets the wall ghost mass).
    pub h_coefficient: f64,
    /// Newton–Raphson relative tolerance on `|ρ − Σ m W|/ρ`.
    pub nr_tolerance: f64,
    /// Newton–Raphson iteration cap.
    pub nr_max_iterations: u32,
    /// Run the Newton–Raphson solve every this many steps (1 = every step); other steps use the predictor.
    pub nr_every_steps: u32,
    /// Variable time step from the Courant condition (`true`) or the fixed `dt_max` (`false`).
    pub variable_dt: bool,
    /// Maximum (or fixed) time step (s).
    pub dt_max: f64,
    /// Courant number.
    pub courant: f64,
    /// Floor under which a collapsing time step is a numerical failure (s).
    pub dt_min: f64,
    /// Output interval (s); outputs at exact times `k·interval`.
    pub output_interval: f64,
    /// Simulated end time (s).
    pub end_time: f64,
    /// Manning coefficient of a flat bed (bottom particles carry their own otherwise).
    pub flat_manning: f64,
    /// Minimum depth in the Manning friction term (m).
    pub friction_min_depth: f64,
    /// A particle whose `h` exceeds `h_cap_factor · h0` is removed (near-dry blow-up).
    pub h_cap_factor: f64,
    /// Lower corner of the box outside which particles are removed.
    pub domain_min: Vec<f64>,
    /// Upper corner of the box outside which particles are removed.
    pub domain_max: Vec<f64>,
    /// Pressure / bed-slope discretisation when the run has a bed (no effect on a flat bed).
    #[serde(default)]
    pub bed_balance: BedBalance,
    /// Read the bed from a lattice of precomputed direct sums where it is accurate (see
    /// `bed.rs`, `BedLattice`) instead of summing the bottom particles at every particle and
    /// step; `false`: always the direct sums, as SWE-SPHysics does.
    #[serde(default = "yes")]
    pub bed_lattice: bool,
    /// The bed's formula, evaluated at every fluid particle instead of the bottom particles'
    /// sums (see `exact_bed.rs`); `None`: the sums (a bed from data, or as SWE-SPHysics).
    #[serde(default)]
    pub exact_bed: Option<crate::exact_bed::ExactBed>,
    /// Absorb film particles overrun by deeper water into a neighbour (see `absorb.rs`);
    /// `false`: keep them, as SWE-SPHysics does.
    #[serde(default = "yes")]
    pub film_absorption: bool,
    /// The walls' exact geometry, which every drift is checked against (empty: no walls).
    pub wall_shapes: Vec<crate::walls::WallShape>,
    /// Splitting and merging (variable resolution); `None`: no refinement code runs.
    #[serde(default)]
    pub refinement: Option<crate::refine::Refinement>,
}

fn yes() -> bool {
    true
}
