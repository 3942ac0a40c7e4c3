//! # spate-bench — benchmarks of the Spate solver
//!
//! A binary, never a timed test: timings depend on the machine and on whatever else runs on
//! it, so they are printed and written to files for people to read, not asserted.
//!
//! * `spate-bench accuracy [--quick] [--out DIR]` runs the exact-solution cases (Stoker wet
//!   dam break, Ritter dry dam break, Thacker's planar oscillation in a paraboloid) at several
//!   resolutions and reports, per run, the particles, steps, wall and CPU seconds,
//!   particle-steps per second and per CPU-second, and the relative L1/L2 depth (and
//!   velocity) errors; it writes `DIR/accuracy.csv`, `DIR/accuracy.md` and the log-log chart
//!   `DIR/speed-vs-error.png`.
//! * `spate-bench scaling [--quick] [--out DIR]` runs a flat-bed 2-D dam break built in code at
//!   about 10⁴, 10⁵ and 10⁶ particles with 1 and 2 threads for a fixed number of steps and
//!   reports particle-steps per second, the speed-up, the time per solver stage and the time
//!   to write one CSV frame; it writes `DIR/scaling.csv` and `DIR/scaling.md`.
//! * `spate-bench scene PATH [--threads N] [--end T] [--out DIR]` runs any job scene from
//!   t = 0 to its end (or `T`) without writing its outputs and reports steps, particle-steps,
//!   wall and CPU seconds, the rates and the time per stage; it writes
//!   `DIR/scene-NAME-tN.md` and `.csv`.
//!
//! See `docs/benchmarks.md` for the figures measured on the project's machine.

mod accuracy;
mod cpu;
mod report;
mod scaling;
mod scene;
mod stages;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// Benchmarks of the Spate solver (accuracy versus speed; scaling in particles and threads).
#[derive(Parser, Debug)]
#[command(name = "spate-bench", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Exact-solution cases at several resolutions: speed and error table, CSV, Markdown, PNG.
    Accuracy {
        /// Only the coarser resolutions (a couple of minutes less).
        #[arg(long)]
        quick: bool,
        /// Folder for accuracy.csv, accuracy.md and speed-vs-error.png.
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
        /// Folder holding the scenes (dam-break-1d-wet.json, ...); default: the workspace's jobs/.
        #[arg(long)]
        jobs: Option<PathBuf>,
        /// Worker threads (default: rayon's default, one per CPU).
        #[arg(long)]
        threads: Option<usize>,
        /// Run only these cases (repeatable): dam-break-1d-wet, dam-break-1d-dry, thacker-2d.
        #[arg(long = "case")]
        cases: Vec<String>,
        /// Also write each run's compared particles (position, depth, exact depth, velocity)
        /// to DIR/profiles/CASE-xFACTOR.csv.
        #[arg(long)]
        dump: bool,
    },
    /// 2-D dam break at ~1e4, 1e5 (and 1e6) particles with 1 and 2 threads: particle-steps/s.
    Scaling {
        /// Skip the 10⁶-particle configuration.
        #[arg(long)]
        quick: bool,
        /// Folder for scaling.csv and scaling.md (scaling-walls.* with --walls; also a scratch
        /// folder for the frame write).
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
        /// Steps timed per configuration (10⁴ and 10⁵ particles).
        #[arg(long, default_value_t = 30)]
        steps: u64,
        /// Steps timed per configuration at 10⁶ particles (and the "first steps" rate of every
        /// size, for a like-for-like comparison across sizes).
        #[arg(long, default_value_t = 5)]
        big_steps: u64,
        /// Close the water in a walled channel (3000 m × 1000 m, virtual boundary particles)
        /// instead of letting it spread over an open dry bed.
        #[arg(long)]
        walls: bool,
    },
    /// Any job scene from t = 0 to its end: particle-steps per (CPU-)second and per-stage times.
    Scene {
        /// The scene file (e.g. jobs/parma-dam-break-2d.json).
        path: PathBuf,
        /// Worker threads (default: rayon's default, one per CPU).
        #[arg(long)]
        threads: Option<usize>,
        /// Stop at this simulated time (s) instead of the scene's end.
        #[arg(long)]
        end: Option<f64>,
        /// Folder for scene-NAME-tN.md and scene-NAME-tN.csv.
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
        /// Step without the per-stage clock, as the worker does (no stage table; its ten
        /// getrusage calls per step weigh on scenes of a few hundred particles).
        #[arg(long)]
        no_stage_times: bool,
    },
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    report::print_header();
    match cli.command {
        Command::Accuracy {
            quick,
            out,
            jobs,
            threads,
            cases,
            dump,
        } => {
            let jobs = jobs.unwrap_or_else(|| {
                PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../jobs"))
            });
            let opts = accuracy::Options {
                quick,
                out,
                jobs,
                threads,
                cases,
                dump,
            };
            match threads {
                Some(n) => rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()?
                    .install(|| accuracy::run(&opts)),
                None => accuracy::run(&opts),
            }
        }
        Command::Scaling {
            quick,
            out,
            steps,
            big_steps,
            walls,
        } => scaling::run(&scaling::Options {
            quick,
            out,
            steps,
            big_steps,
            walls,
        }),
        Command::Scene {
            path,
            threads,
            end,
            out,
            no_stage_times,
        } => scene::run(&scene::Options {
            path,
            threads,
            end,
            out,
            no_stage_times,
        }),
    }
}
