//! # spate-sph — the SWE-SPH solver core
//!
//! Smoothed particle hydrodynamics for the shallow-water equations as in SWE-SPHysics
//! (Vacondio, Rogers, Stansby & Mignosa): variable smoothing length with a Newton–Raphson
//! depth solve and the grad-h (Ω) factor, three stabilisation options, MUSCL with minmod,
//! bed from bottom particles, Manning friction and a variable leap-frog time step.
//!
//! One code serves 1-D and 2-D: everything is generic over `const D: usize` with nalgebra
//! vectors. The crate never reads files, clocks, signals or the environment: the caller builds
//! a [`State`] (see `spate-scene`), assembles a [`Solver`] once and calls [`Solver::step`]
//! (or [`Solver::step_observed`], which reports each [`Stage`] to a [`StageObserver`] so the
//! caller can time the stages with its own clock).
//! Every sum over neighbours runs in a fixed order, so results are the same bits for any
//! thread count and across checkpoint/resume.

pub mod absorb;
pub mod balance;
mod bed;
pub mod exact_bed;
pub mod kernel;
pub mod model;
pub mod neighbours;
pub mod open;
pub mod params;
pub mod refine;
pub mod solver;
pub mod stage;
pub mod state;
pub mod walls;

/// Smallest number of particles (or cells) a parallel loop hands to one task. A loop over
/// fewer than twice this runs on the calling thread with no task, wake-up or futex, so a
/// small (e.g. 1-D) scene pays nothing for threads it cannot use; larger loops split into
/// pieces of at least this size, each a few hundred microseconds of work in 2-D. Splitting
/// never changes a result: every per-particle value is computed alone and the only
/// reductions across particles are min/max with index tie-breaks and integer counts.
pub const PAR_GRAIN: usize = 256;

pub use exact_bed::ExactBed;
pub use model::ModelChoice;
pub use open::{Flow, OpenBoundaries, OpenBoundary};
pub use params::{BedBalance, Params, Stabilisation};
pub use refine::{Refinement, RefinementLog};
pub use solver::{bed_elevation_at, DtLimiter, NumericalError, Solver, StepReport, TimeStepLimit};
pub use stage::{NoObserver, Stage, StageLog, StageObserver};
pub use state::{BottomParticles, Fluid, MassLedger, Matrix, RemovalCause, State, Vector};
pub use walls::{keep_in_front, GhostMass, WallShape, Walls};
