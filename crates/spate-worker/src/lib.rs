//! # spate-worker — the one run loop
//!
//! [`run`] drives one attempt of a Spate simulation: it starts a new run or resumes from the
//! newest valid checkpoint, steps the solver, writes a frame at every output time, writes
//! checkpoints (the full `State<D>`, in the `spate-checkpoint` container) at wall-clock and/or
//! simulated-time intervals, when a stop signal arrives (SIGUSR1, SIGTERM, SIGINT: the step in
//! progress completes, then a checkpoint, exit 75), and before its wall-clock budget runs out
//! (reserving the measured checkpoint-write time plus a margin). It ends with one of the exit
//! codes of [`Exit`].
//!
//! The `spate-worker` binary and the foreground `spate run` both call [`run`], so the project
//! has exactly one loop that drives a run. A run stopped and resumed any number of times ends
//! bit-identical to the same run never stopped (the tests check it with real signals).
//!
//! ```no_run
//! use spate_worker::{run, Control, Exit, RunSpec};
//! let spec = RunSpec::new("jobs/dam-break-1d-wet.json", "runs/wet");
//! let control = Control::with_signals().expect("signal handlers");
//! let outcome = run(spec, &control);
//! if outcome.exit == Exit::Checkpointed {
//!     println!("stopped at step {:?}; run again to resume", outcome.step);
//! }
//! std::process::exit(outcome.exit.code());
//! ```

#![deny(missing_docs)]

mod driver;
pub mod events;
mod exit;
pub mod floodmaps;
pub mod frames;
pub mod outputs;
mod spec;

pub use driver::{run, SOLVER_VERSION};
pub use events::{StderrLog, EVENT_TARGET};
pub use exit::Exit;
pub use spec::{signal_name, Control, Notice, Outcome, RunSpec, STOP_SIGNALS};
