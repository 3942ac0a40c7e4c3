//! What a run is asked to do ([`RunSpec`]), how it is steered while it runs ([`Control`]) and
//! how it ended ([`Outcome`]).

use std::io::Read;
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use spate_jobs::JobDir;

use crate::events::StderrLog;
use crate::exit::Exit;

/// Everything one run (one attempt) needs to know.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The scene file; relative paths in it resolve against its folder.
    pub scene: PathBuf,
    /// The run folder: `checkpoints/`, `output/` and `log.jsonl` live here (a job folder in
    /// job mode).
    pub dir: PathBuf,
    /// The job whose manifest records this attempt (job mode), or `None` (direct mode).
    pub job: Option<JobDir>,
    /// Restart mode as SWE-SPHysics' `i_restartRun`: `0` new run (refused when checkpoints
    /// exist unless [`RunSpec::force`]), `1` restart once from the newest valid checkpoint
    /// (refused when there is none), `≥ 2` resume when a checkpoint exists, else start.
    pub restart: u32,
    /// With restart mode 0: delete existing checkpoints and start over.
    pub force: bool,
    /// Wall-clock budget of this attempt, measured from [`RunSpec::started`].
    pub budget: Option<Duration>,
    /// Checkpoint every this much wall-clock time.
    pub checkpoint_every_wall: Option<Duration>,
    /// Checkpoint every this much simulated time (seconds), at the first step past each
    /// multiple.
    pub checkpoint_every_sim: Option<f64>,
    /// How many checkpoints to keep.
    pub keep: usize,
    /// Period of the progress events.
    pub progress_every: Duration,
    /// Size of the rayon pool (`None`: rayon's default, `RAYON_NUM_THREADS` or all cores).
    pub threads: Option<usize>,
    /// What goes to stderr.
    pub stderr: StderrLog,
    /// When the budget clock started (process start for the binary).
    pub started: Instant,
    /// Fast stop: when the slowest recent step took at least this long, the state before
    /// each step is kept in memory, and a stop signal that arrives mid-step is answered at
    /// once — that state is checkpointed and **the process exits 75** without waiting for the
    /// step (which is recomputed on resume, to the same bits). `None`: a signal always waits
    /// for the step in progress. Only for a process that owns the run (the worker binary).
    pub fast_stop_above: Option<Duration>,
}

impl RunSpec {
    /// A direct-mode run of `scene` in `dir` with the defaults: restart mode 2, no budget, no
    /// interval checkpoints, keep 3, progress every 10 s, human logs at INFO on stderr.
    pub fn new(scene: impl Into<PathBuf>, dir: impl Into<PathBuf>) -> RunSpec {
        RunSpec {
            scene: scene.into(),
            dir: dir.into(),
            job: None,
            restart: 2,
            force: false,
            budget: None,
            checkpoint_every_wall: None,
            checkpoint_every_sim: None,
            keep: spate_checkpoint::DEFAULT_KEEP,
            progress_every: Duration::from_secs(10),
            threads: None,
            stderr: StderrLog::Human(tracing::Level::INFO),
            started: Instant::now(),
            fast_stop_above: None,
        }
    }

    /// A job-mode run of the job folder `dir` (prepared by the queue): scene, budget,
    /// checkpoint policy and restart mode come from its manifest. In job mode the run always
    /// resumes from the newest valid checkpoint when there is one (the folder belongs to one
    /// run; the restart mode only decides, in the queue, whether a checkpointed job continues
    /// by itself).
    pub fn from_job(dir: impl AsRef<Path>) -> Result<RunSpec, (Exit, String)> {
        let job = JobDir::open(dir.as_ref()).map_err(|e| (jobs_exit(&e), e.to_string()))?;
        let m = job.manifest().map_err(|e| (jobs_exit(&e), e.to_string()))?;
        let mut spec = RunSpec::new(job.path().join(&m.scene_file), job.path());
        spec.restart = 2;
        spec.budget = m.budget_s.map(Duration::from_secs);
        spec.checkpoint_every_wall = m.checkpoint.every_wall_s.map(Duration::from_secs);
        spec.checkpoint_every_sim = m.checkpoint.every_sim_s;
        spec.job = Some(job);
        Ok(spec)
    }

    /// `dir/checkpoints`.
    pub fn checkpoints_dir(&self) -> PathBuf {
        self.dir.join("checkpoints")
    }

    /// `dir/output` (frames).
    pub fn output_dir(&self) -> PathBuf {
        self.dir.join("output")
    }

    /// `dir/log.jsonl`.
    pub fn log_path(&self) -> PathBuf {
        self.dir.join("log.jsonl")
    }
}

/// The exit code for a job-store error (74 for I/O, 65 otherwise).
pub(crate) fn jobs_exit(e: &spate_jobs::JobsError) -> Exit {
    if e.exit_code() == spate_jobs::EX_IOERR {
        Exit::Io
    } else {
        Exit::BadInput
    }
}

/// Something the run tells its caller as it goes (for a progress bar; the logs get more).
#[derive(Debug, Clone, PartialEq)]
pub enum Notice {
    /// The run starts (or resumes) at `step`/`time`.
    Start {
        /// Step reached so far.
        step: u64,
        /// Simulated time reached so far (s).
        time: f64,
        /// End time (s).
        end_time: f64,
        /// The checkpoint resumed from, if any.
        resumed_from: Option<PathBuf>,
    },
    /// A step completed.
    Step {
        /// Steps completed.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// End time (s).
        end_time: f64,
        /// The time step just taken (s).
        dt: f64,
        /// Fluid particles.
        particles: usize,
    },
    /// A frame was written.
    Frame {
        /// Its number.
        index: u64,
        /// Its file.
        path: PathBuf,
    },
    /// A checkpoint is durable.
    Checkpoint {
        /// Its file.
        path: PathBuf,
        /// Its size.
        bytes: u64,
        /// Seconds the write took (including fsyncs).
        seconds: f64,
    },
}

type Observer = Box<dyn Fn(&Notice) + Send + Sync>;

/// Steering of a running run: the stop flag (set by signals or by [`Control::request_stop`])
/// and an optional observer of [`Notice`]s. The run checks the flag between steps.
pub struct Control {
    stop: Arc<AtomicUsize>,
    observer: Option<Observer>,
    /// Read end of a self-pipe the stop signals write a byte to (after setting `stop`), so
    /// a thread can sleep until a signal instead of polling the flag.
    wake: Option<Arc<UnixStream>>,
}

impl Default for Control {
    fn default() -> Self {
        Control::new()
    }
}

impl std::fmt::Debug for Control {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Control")
            .field("stop", &self.stop_requested())
            .field("observer", &self.observer.is_some())
            .finish()
    }
}

/// The signals that make a run checkpoint and exit 75.
pub const STOP_SIGNALS: [i32; 3] = [libc::SIGUSR1, libc::SIGTERM, libc::SIGINT];

impl Control {
    /// A control with no signal handlers (stop only through [`Control::request_stop`]).
    pub fn new() -> Control {
        Control {
            stop: Arc::new(AtomicUsize::new(0)),
            observer: None,
            wake: None,
        }
    }

    /// A control whose stop flag is set by SIGUSR1, SIGTERM and SIGINT (signal-hook flags:
    /// the handler only stores the signal number; a second signal changes nothing but the
    /// number). Also ignores SIGXFSZ, so a write past a file-size limit fails with `EFBIG`
    /// (exit 74) instead of killing the process. Process-wide: for the process that owns the
    /// run (the worker binary, `spate run`).
    pub fn with_signals() -> std::io::Result<Control> {
        let mut c = Control::new();
        let (rx, tx) = UnixStream::pair()?;
        for s in STOP_SIGNALS {
            // the flag first: a thread woken by the pipe must find it set
            signal_hook::flag::register_usize(s, Arc::clone(&c.stop), s as usize)?;
            signal_hook::low_level::pipe::register(s, tx.try_clone()?)?;
        }
        c.wake = Some(Arc::new(rx));
        // SAFETY: setting a signal's disposition to SIG_IGN has no preconditions.
        unsafe {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
        }
        Ok(c)
    }

    /// Adds an observer called with every [`Notice`] (on the run's thread; keep it cheap).
    pub fn on_notice(mut self, f: impl Fn(&Notice) + Send + Sync + 'static) -> Control {
        self.observer = Some(Box::new(f));
        self
    }

    /// Asks the run to checkpoint and stop after the step in progress, as if `signal` had
    /// arrived.
    pub fn request_stop(&self, signal: i32) {
        self.stop.store(signal.max(1) as usize, Ordering::SeqCst);
    }

    /// The signal number that asked for a stop, if any.
    pub fn stop_requested(&self) -> Option<i32> {
        match self.stop.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s as i32),
        }
    }

    pub(crate) fn stop_flag(&self) -> Arc<AtomicUsize> {
        Arc::clone(&self.stop)
    }

    /// Waits until a stop signal arrives or `timeout` passes (at once after a signal that
    /// came earlier and was not yet waited for). Without signal handlers it just sleeps.
    pub(crate) fn wait_for_signal(wake: Option<&UnixStream>, timeout: Duration) {
        let Some(mut rx) = wake else {
            std::thread::sleep(timeout);
            return;
        };
        let mut buf = [0u8; 16];
        let waited = rx.set_read_timeout(Some(timeout)).is_ok()
            && match rx.read(&mut buf) {
                Ok(n) => n > 0,
                Err(e) => matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::Interrupted
                ),
            };
        if !waited {
            // a wait that failed (or a closed pipe) must not turn into a busy loop
            std::thread::sleep(timeout);
        }
    }

    /// The read end of the stop signals' self-pipe, for [`Control::wait_for_signal`]
    /// (`None` without signal handlers).
    pub(crate) fn wake_pipe(&self) -> Option<Arc<UnixStream>> {
        self.wake.clone()
    }

    pub(crate) fn notify(&self, n: Notice) {
        if let Some(f) = &self.observer {
            f(&n);
        }
    }

    pub(crate) fn has_observer(&self) -> bool {
        self.observer.is_some()
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The exit code.
    pub exit: Exit,
    /// Why, for humans (the diagnostic for failures).
    pub reason: String,
    /// Steps completed when it ended (if the run got that far).
    pub step: Option<u64>,
    /// Simulated time reached (s).
    pub time: Option<f64>,
    /// End time of the scene (s).
    pub end_time: Option<f64>,
    /// The newest durable checkpoint.
    pub checkpoint: Option<PathBuf>,
    /// Where the frames are.
    pub output_dir: PathBuf,
    /// Frames on disk (index of the next frame).
    pub frames: u64,
    /// Wall-clock seconds of this attempt.
    pub wall_s: f64,
}

/// Name of a stop signal for messages (`SIGUSR1`, `SIGTERM`, `SIGINT`, else the number).
pub fn signal_name(sig: i32) -> String {
    match sig {
        libc::SIGUSR1 => "SIGUSR1".into(),
        libc::SIGTERM => "SIGTERM".into(),
        libc::SIGINT => "SIGINT".into(),
        s => format!("signal {s}"),
    }
}
