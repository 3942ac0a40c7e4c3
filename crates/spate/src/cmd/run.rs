//! `spate run SCENE.json --out DIR [--threads N]`: the foreground run, on the same run loop
//! as `spate-worker` (`spate_worker::run`), with a progress bar.
//!
//! The run folder `DIR` gets `output/` (frames), `checkpoints/` and `log.jsonl`, exactly like a
//! job folder. Ctrl-C (SIGINT), SIGTERM and SIGUSR1 finish the step in progress, write a
//! checkpoint and exit 75; `spate run SCENE --out DIR --restart 1` continues from it.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use spate_worker::{Control, Exit, Notice, RunSpec, StderrLog};

use crate::error::CliError;

/// Arguments of `spate run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scene to run.
    pub scene: PathBuf,
    /// Run folder: frames in DIR/output/, checkpoints in DIR/checkpoints/, log in
    /// DIR/log.jsonl (default: ./<scene name>.run).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores, or $RAYON_NUM_THREADS).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Restart mode: 0 new run (refuses existing checkpoints unless --force), 1 continue
    /// from the newest valid checkpoint, 2 continue if there is one, else start.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub restart: u32,
    /// With --restart 0: delete existing checkpoints in DIR and start over.
    #[arg(long)]
    pub force: bool,
    /// Stop (checkpoint, exit 75) before this much wall-clock time (`2h`, `90m`, `45s`).
    #[arg(long, value_name = "DURATION")]
    pub budget: Option<String>,
    /// Checkpoint every this much wall-clock time (`30m`).
    #[arg(long, value_name = "DURATION")]
    pub checkpoint_every: Option<String>,
    /// Checkpoint every this many seconds of simulated time.
    #[arg(long, value_name = "SECONDS")]
    pub checkpoint_every_sim: Option<f64>,
}

fn duration(flag: &str, s: &str) -> Result<Duration, CliError> {
    spate_jobs::parse_duration(s)
        .map(Duration::from_secs)
        .map_err(|e| CliError::data(format!("--{flag}: {e}")))
}

/// Runs the scene in the foreground; the exit code is the worker's (0, 75, 65, 70, 74).
pub fn run(args: RunArgs) -> Result<ExitCode, CliError> {
    let started = Instant::now();
    let dir = match &args.out {
        Some(d) => d.clone(),
        None => PathBuf::from(format!("{}.run", spate_jobs::name_from_scene(&args.scene))),
    };
    let mut spec = RunSpec::new(&args.scene, &dir);
    spec.started = started;
    spec.restart = args.restart;
    spec.force = args.force;
    spec.threads = match args.threads {
        Some(0) => return Err(CliError::data("--threads must be at least 1")),
        t => t,
    };
    if let Some(b) = &args.budget {
        let b = duration("budget", b)?;
        if b.is_zero() {
            return Err(CliError::data("--budget must be longer than 0 s"));
        }
        spec.budget = Some(b);
    }
    if let Some(c) = &args.checkpoint_every {
        spec.checkpoint_every_wall = Some(duration("checkpoint-every", c)?);
    }
    if let Some(s) = args.checkpoint_every_sim {
        if !(s.is_finite() && s > 0.0) {
            return Err(CliError::data(format!(
                "--checkpoint-every-sim must be a positive number of seconds, got {s}"
            )));
        }
        spec.checkpoint_every_sim = Some(s);
    }
    let tty = std::io::stderr().is_terminal();
    spec.progress_every = Duration::from_secs(10);
    spec.stderr = if tty {
        StderrLog::Human(tracing::Level::WARN)
    } else {
        StderrLog::Human(tracing::Level::INFO)
    };

    let bar = if tty {
        ProgressBar::new(1_000_000)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {percent:>3}% {msg} ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.enable_steady_tick(Duration::from_millis(200));
    let pb = bar.clone();
    let rate = Mutex::new((Instant::now(), 0u64, 0.0f64));
    let control = Control::with_signals()
        .map_err(|e| CliError::with_code(70, format!("cannot install signal handlers: {e}")))?
        .on_notice(move |n| match n {
            Notice::Start {
                step,
                time,
                end_time,
                resumed_from,
            } => {
                if let Some(p) = resumed_from {
                    pb.println(format!(
                        "resuming from {} (step {step}, t = {time} s)",
                        p.display()
                    ));
                }
                if let Ok(mut r) = rate.lock() {
                    *r = (Instant::now(), *step, 0.0);
                }
                pb.set_position(((time / end_time) * 1e6) as u64);
                pb.reset_eta();
            }
            Notice::Step {
                step,
                time,
                end_time,
                ..
            } => {
                pb.set_position(((time / end_time).min(1.0) * 1e6) as u64);
                if let Ok(mut r) = rate.lock() {
                    let dt = r.0.elapsed().as_secs_f64();
                    if dt >= 0.5 {
                        r.2 = (step - r.1) as f64 / dt;
                        *r = (Instant::now(), *step, r.2);
                    }
                    pb.set_message(format!(
                        "t = {time:.3}/{end_time} s, step {step}, {:.0} steps/s",
                        r.2
                    ));
                }
            }
            Notice::Checkpoint { path, .. } => {
                pb.set_message(format!("checkpoint {}", path.display()));
            }
            Notice::Frame { .. } => {}
        });
    let outcome = spate_worker::run(spec, &control);
    bar.finish_and_clear();

    let out = outcome.output_dir.display();
    match outcome.exit {
        Exit::Done => {
            println!(
                "done: {} frames in {out} (index {out}/frames.csv), checkpoints in {}, log {}",
                outcome.frames,
                dir.join("checkpoints").display(),
                dir.join("log.jsonl").display()
            );
        }
        Exit::Checkpointed => {
            println!(
                "stopped ({}) at t = {} s; checkpoint {}; {} frames so far in {out}\n\
                 continue with: spate run {} --out {} --restart 1",
                outcome.reason,
                outcome.time.unwrap_or(0.0),
                outcome
                    .checkpoint
                    .as_ref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_else(|| "-".into()),
                outcome.frames,
                args.scene.display(),
                dir.display()
            );
        }
        _ => {
            eprintln!("spate: error: {}", outcome.reason);
        }
    }
    Ok(ExitCode::from(outcome.exit.code() as u8))
}
