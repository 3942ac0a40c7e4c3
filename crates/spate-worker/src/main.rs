//! `spate-worker`: runs one Spate job under a wall-clock budget, with checkpoints, signals and
//! the exit codes of docs/CONTRACTS.md (0 done, 75 checkpointed/resume me, 65 bad input,
//! 70 numerical failure, 74 I/O failure). See docs/worker.md.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use spate_worker::{run, Control, Exit, RunSpec, StderrLog};

/// Run one Spate job: a job folder prepared by the queue (`--job DIR`), or a scene directly
/// (`--scene SCENE.json --dir DIR`).
#[derive(Debug, Parser)]
#[command(name = "spate-worker", version, about, long_about = None)]
struct Args {
    /// A job folder (manifest.json, scene.json, checkpoints/, output/, log.jsonl); the budget,
    /// checkpoint policy and restart mode come from its manifest.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["scene", "dir", "restart", "force"])]
    job: Option<PathBuf>,
    /// The scene to run (direct mode, with --dir).
    #[arg(long, value_name = "SCENE.json", requires = "dir")]
    scene: Option<PathBuf>,
    /// Run folder for direct mode: created with checkpoints/, output/ (frames) and log.jsonl.
    #[arg(long, value_name = "DIR", requires = "scene")]
    dir: Option<PathBuf>,
    /// Wall-clock budget of this attempt (`23h30m`, `90m`, `01:30:00`, `45s`): the worker
    /// checkpoints and exits 75 before it runs out. Overrides the manifest's budget.
    #[arg(long, value_name = "DURATION")]
    budget: Option<String>,
    /// Checkpoint every this much wall-clock time (`30m`; `0s` = after every step).
    #[arg(long, value_name = "DURATION")]
    checkpoint_every: Option<String>,
    /// Checkpoint every this many seconds of simulated time.
    #[arg(long, value_name = "SECONDS")]
    checkpoint_every_sim: Option<f64>,
    /// Restart mode (SWE-SPHysics i_restartRun): 0 new run (refuses existing checkpoints
    /// unless --force), 1 restart once from the newest valid checkpoint, 2 or more resume if a
    /// checkpoint exists and run until the budget (exit 75), repeat.
    #[arg(long, value_name = "N", default_value_t = 2)]
    restart: u32,
    /// With --restart 0: delete existing checkpoints and start over.
    #[arg(long)]
    force: bool,
    /// Number of checkpoints kept.
    #[arg(long, value_name = "N", default_value_t = spate_checkpoint::DEFAULT_KEEP)]
    keep: usize,
    /// Worker threads (default: $SLURM_CPUS_PER_TASK, else rayon's default).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// Period of the progress events in log.jsonl and on stderr.
    #[arg(long, value_name = "DURATION", default_value = "10s")]
    progress_every: String,
    /// Fast stop: once a step takes at least this many milliseconds, keep the state before
    /// each step in memory, so that a stop signal arriving mid-step is answered at once (that
    /// state is checkpointed, exit 75; the abandoned step is recomputed on resume, to the same
    /// bits). Costs one copy of the state per step and twice its memory.
    #[arg(long, value_name = "MS", default_value_t = 500)]
    fast_stop_above_ms: u64,
    /// Always wait for the step in progress before answering a stop signal.
    #[arg(long)]
    no_fast_stop: bool,
    /// Only warnings and errors on stderr.
    #[arg(long, short)]
    quiet: bool,
}

fn duration(what: &str, s: &str) -> Result<Duration, String> {
    spate_jobs::parse_duration(s)
        .map(Duration::from_secs)
        .map_err(|e| format!("--{what}: {e}"))
}

fn spec(a: &Args, started: Instant) -> Result<RunSpec, (Exit, String)> {
    let bad = |m: String| (Exit::BadInput, m);
    let mut spec = match (&a.job, &a.scene, &a.dir) {
        (Some(job), _, _) => RunSpec::from_job(job)?,
        (None, Some(scene), Some(dir)) => {
            let mut s = RunSpec::new(scene, dir);
            s.restart = a.restart;
            s.force = a.force;
            s
        }
        _ => return Err(bad("give --job DIR, or --scene SCENE.json --dir DIR".into())),
    };
    spec.started = started;
    if let Some(b) = &a.budget {
        let b = duration("budget", b).map_err(bad)?;
        if b.is_zero() {
            return Err(bad("--budget must be longer than 0 s".into()));
        }
        spec.budget = Some(b);
    }
    if let Some(c) = &a.checkpoint_every {
        spec.checkpoint_every_wall = Some(duration("checkpoint-every", c).map_err(bad)?);
    }
    if let Some(s) = a.checkpoint_every_sim {
        if !(s.is_finite() && s > 0.0) {
            return Err(bad(format!(
                "--checkpoint-every-sim must be a positive number of seconds, got {s}"
            )));
        }
        spec.checkpoint_every_sim = Some(s);
    }
    if let Some(s) = spec.checkpoint_every_sim {
        if !(s.is_finite() && s > 0.0) {
            return Err(bad(format!(
                "checkpoint.every_sim_s in the manifest must be positive, got {s}"
            )));
        }
    }
    spec.keep = a.keep.max(1);
    spec.progress_every = duration("progress-every", &a.progress_every).map_err(bad)?;
    spec.threads = match a.threads {
        Some(0) => return Err(bad("--threads must be at least 1".into())),
        Some(n) => Some(n),
        None => std::env::var("SLURM_CPUS_PER_TASK")
            .ok()
            .and_then(|s| s.parse::<usize>().ok())
            .filter(|&n| n > 0),
    };
    spec.fast_stop_above = (!a.no_fast_stop).then(|| Duration::from_millis(a.fast_stop_above_ms));
    spec.stderr = if a.quiet {
        StderrLog::Human(tracing::Level::WARN)
    } else {
        StderrLog::Human(tracing::Level::INFO)
    };
    Ok(spec)
}

fn main() -> ExitCode {
    let started = Instant::now();
    // Signal handlers first: a SIGTERM that arrives while the scene loads is not lost.
    let control = match Control::with_signals() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("spate-worker: cannot install signal handlers: {e}");
            return ExitCode::from(Exit::Numerical.code() as u8);
        }
    };
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(Exit::BadInput.code() as u8)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let spec = match spec(&args, started) {
        Ok(s) => s,
        Err((exit, msg)) => {
            eprintln!("spate-worker: {msg}");
            return ExitCode::from(exit.code() as u8);
        }
    };
    let outcome = run(spec, &control);
    ExitCode::from(outcome.exit.code() as u8)
}
