//! The one run loop: fresh start or resume, steps, frames, checkpoints, budget, signals,
//! progress events and the exit code.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use spate_checkpoint::{CheckpointError, CheckpointMeta, CheckpointStore, Expect};
use spate_output::{FrameWriter, OutputError};
use spate_scene::{Run, Scene, Simulation};
use spate_sph::{Solver, State, StepReport};
use tracing::{error, info, warn};

use crate::events::{self, JsonLines, EVENT_TARGET as EV};
use crate::exit::Exit;
use crate::floodmaps::{FloodMapper, FloodMaps};
use crate::frames::frame_of;
use crate::outputs::Outputs;
use crate::spec::{jobs_exit, signal_name, Control, Notice, Outcome, RunSpec};

/// Version written into checkpoint headers.
pub const SOLVER_VERSION: &str = env!("CARGO_PKG_VERSION");

/// What a checkpoint holds: the solver state, then (only when the scene has flood maps) the
/// flood-map accumulators. Without flood maps the payload is exactly the state's bytes, as
/// before flood maps existed; a checkpoint without the tail loads with `flood: None`.
#[derive(serde::Deserialize)]
struct Payload<const D: usize> {
    state: State<D>,
    #[serde(default, deserialize_with = "spate_sph::open::tolerant_tail")]
    flood: Option<FloodMaps>,
}

/// The borrowed form of [`Payload`] that saving writes (same bytes).
#[derive(serde::Serialize)]
struct PayloadRef<'a, const D: usize> {
    state: &'a State<D>,
    #[serde(skip_serializing_if = "Option::is_none")]
    flood: Option<&'a FloodMaps>,
}

/// A failure that ends the run with `exit`.
#[derive(Debug)]
struct Fail {
    exit: Exit,
    msg: String,
}

impl Fail {
    fn new(exit: Exit, msg: impl Into<String>) -> Fail {
        Fail {
            exit,
            msg: msg.into(),
        }
    }
}

fn ckpt_fail(e: &CheckpointError) -> Fail {
    let exit = if e.is_io() { Exit::Io } else { Exit::BadInput };
    Fail::new(exit, e.to_string())
}

fn output_fail(e: &OutputError) -> Fail {
    let exit = match e {
        OutputError::Io { .. } => Exit::Io,
        OutputError::Missing { .. } | OutputError::Parse { .. } => Exit::BadInput,
        _ => Exit::Numerical,
    };
    let hint = match e {
        OutputError::Missing { .. } => {
            " (frames written before the checkpoint were removed; restore them, or start a new run with --restart 0 --force)"
        }
        _ => "",
    };
    Fail::new(exit, format!("{e}{hint}"))
}

/// What the run reached, for the [`Outcome`] even when it fails.
#[derive(Debug, Default)]
struct Reached {
    step: Option<u64>,
    time: Option<f64>,
    end_time: Option<f64>,
    checkpoint: Option<PathBuf>,
    frames: u64,
    steps_this_attempt: u64,
}

/// Runs one attempt of `spec` to its end (done, checkpointed, or failed) and returns how it
/// ended. Never panics on bad input or I/O errors; every failure is an [`Outcome`] with its
/// exit code and a message naming the file or field concerned.
///
/// Logs go to `spec.dir/log.jsonl` (JSON lines) and stderr (see [`crate::events`]) through a
/// subscriber installed for the duration of the call on this thread. In job mode the
/// attempt is recorded in the manifest (start, progress, latest checkpoint, end).
pub fn run(spec: RunSpec, control: &Control) -> Outcome {
    let t0 = spec.started;
    let mut early: Option<Fail> = None;
    if let Err(e) = std::fs::create_dir_all(&spec.dir) {
        early = Some(Fail::new(
            Exit::Io,
            format!("cannot create run folder {}: {e}", spec.dir.display()),
        ));
    }
    let log = match early {
        None => match JsonLines::open(&spec.log_path()) {
            Ok(l) => Some(l),
            Err(e) => {
                early = Some(Fail::new(
                    Exit::Io,
                    format!(
                        "cannot open {} for appending: {e}",
                        spec.log_path().display()
                    ),
                ));
                None
            }
        },
        Some(_) => None,
    };
    let subscriber = events::subscriber(log, spec.stderr);
    tracing::subscriber::with_default(subscriber, || {
        let mut reached = Reached::default();
        let attempt = match (&early, &spec.job) {
            (None, Some(job)) => begin_attempt(job),
            _ => Ok(None),
        };
        let result = match (early, attempt) {
            (Some(f), _) => Err(f),
            (None, Err(f)) => Err(f),
            (None, Ok(attempt)) => {
                let attempt_no = match attempt {
                    Some(i) => i as u64 + 1,
                    None => count_starts(&spec.log_path()) + 1,
                };
                with_pool(spec.threads, || {
                    drive(&spec, control, attempt_no, attempt, &mut reached)
                })
                .and_then(|r| r)
                .map(|ok| (ok, attempt))
                .map_err(|f| (f, attempt))
                .map_or_else(
                    |(f, a)| {
                        finish_attempt(&spec, a, f.exit, &f.msg, &reached);
                        Err(f)
                    },
                    |((exit, why), a)| {
                        finish_attempt(&spec, a, exit, &why, &reached);
                        Ok((exit, why))
                    },
                )
            }
        };
        let (exit, reason) = match result {
            Ok(r) => r,
            Err(f) => (f.exit, f.msg),
        };
        let wall_s = t0.elapsed().as_secs_f64();
        let level_msg = format!("{exit}: {reason}");
        if exit == Exit::Done || exit == Exit::Checkpointed {
            info!(target: EV, event = "end", reason = %reason, exit_code = exit.code(),
                step = reached.step.unwrap_or(0), time = reached.time.unwrap_or(f64::NAN),
                steps_this_attempt = reached.steps_this_attempt, wall_s, "{level_msg}");
        } else {
            error!(target: EV, event = "end", reason = %reason, exit_code = exit.code(),
                step = reached.step.unwrap_or(0), time = reached.time.unwrap_or(f64::NAN),
                steps_this_attempt = reached.steps_this_attempt, wall_s,
                last_checkpoint = reached.checkpoint.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
                "{level_msg}");
            if let Some(c) = &reached.checkpoint {
                info!("the last good checkpoint is kept: {}", c.display());
            }
        }
        Outcome {
            exit,
            reason,
            step: reached.step,
            time: reached.time,
            end_time: reached.end_time,
            checkpoint: reached.checkpoint.clone(),
            output_dir: spec.output_dir(),
            frames: reached.frames,
            wall_s,
        }
    })
}

fn begin_attempt(job: &spate_jobs::JobDir) -> Result<Option<usize>, Fail> {
    let backend_id = match (
        std::env::var("SLURM_ARRAY_JOB_ID"),
        std::env::var("SLURM_ARRAY_TASK_ID"),
    ) {
        (Ok(a), Ok(t)) => Some(format!("{a}_{t}")),
        _ => std::env::var("SLURM_JOB_ID").ok(),
    };
    let restart_count = std::env::var("SLURM_RESTART_COUNT")
        .ok()
        .and_then(|s| s.parse().ok());
    job.begin_attempt(
        &spate_jobs::hostname(),
        std::process::id(),
        backend_id,
        restart_count,
    )
    .map(Some)
    .map_err(|e| {
        Fail::new(
            jobs_exit(&e),
            format!("not starting job {}: {e}", job.path().display()),
        )
    })
}

fn finish_attempt(
    spec: &RunSpec,
    attempt: Option<usize>,
    exit: Exit,
    why: &str,
    reached: &Reached,
) {
    let (Some(job), Some(i)) = (&spec.job, attempt) else {
        return;
    };
    if let (Some(step), Some(time), Some(end_time)) = (reached.step, reached.time, reached.end_time)
    {
        if let Err(e) = job.set_progress(spate_jobs::Progress {
            step,
            time,
            end_time,
        }) {
            warn!(
                "cannot record progress in {}: {e}",
                job.manifest_path().display()
            );
        }
    }
    if let Err(e) = job.end_attempt(i, exit.code(), why, reached.step, reached.time) {
        warn!(
            "cannot record the end of attempt {} in {}: {e}",
            i + 1,
            job.manifest_path().display()
        );
    }
}

fn count_starts(log: &Path) -> u64 {
    std::fs::read_to_string(log)
        .map(|t| {
            t.lines()
                .filter(|l| l.contains("\"event\":\"start\""))
                .count() as u64
        })
        .unwrap_or(0)
}

fn with_pool<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T, Fail> {
    match threads {
        None => Ok(f()),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n.max(1))
                .build()
                .map_err(|e| Fail::new(Exit::Io, format!("cannot start {n} threads: {e}")))?;
            // `install` runs `f` on a pool thread: carry this thread's log subscriber over.
            let dispatch = tracing::dispatcher::get_default(|d| d.clone());
            Ok(pool.install(|| tracing::dispatcher::with_default(&dispatch, f)))
        }
    }
}

fn drive(
    spec: &RunSpec,
    control: &Control,
    attempt: u64,
    attempt_index: Option<usize>,
    reached: &mut Reached,
) -> Result<(Exit, String), Fail> {
    let scene =
        Scene::from_path(&spec.scene).map_err(|e| Fail::new(Exit::BadInput, e.to_string()))?;
    let base = scene_base(&spec.scene);
    let hash = spate_scene::scene_hash(&scene, &base)
        .map_err(|e| Fail::new(Exit::BadInput, e.to_string()))?;
    let sim = scene
        .build(&base)
        .map_err(|e| Fail::new(Exit::BadInput, e.to_string()))?;
    match sim {
        Simulation::D1(run) => {
            Driver::<1>::new(spec, control, &scene, hash, attempt, attempt_index)?.go(run, reached)
        }
        Simulation::D2(run) => {
            Driver::<2>::new(spec, control, &scene, hash, attempt, attempt_index)?.go(run, reached)
        }
    }
}

/// The folder a scene's relative paths resolve against (the scene file's folder).
fn scene_base(scene: &Path) -> PathBuf {
    match scene.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The state of one attempt's loop.
struct Driver<'a, const D: usize> {
    spec: &'a RunSpec,
    control: &'a Control,
    scene: &'a Scene,
    hash: [u8; 32],
    attempt: u64,
    store: CheckpointStore,
    frames: Option<FrameWriter>,
    /// VTU/PVD, Surfer grids, PART/DT, gauges and plots (the scene's `output` section).
    outputs: Option<Outputs>,
    /// Estimated seconds of one checkpoint write (the slowest recent one).
    ckpt_est: f64,
    /// Slowest recent step, seconds.
    step_max: f64,
    /// Film particles absorbed by a neighbour since this attempt started (`StepReport::absorbed`).
    absorbed_this_attempt: u64,
    /// Step of the newest durable checkpoint of this attempt.
    last_ckpt_step: Option<u64>,
    last_ckpt_at: Instant,
    next_sim_ckpt: u64,
    attempt_index: Option<usize>,
    fast: Option<Arc<FastStop<D>>>,
    /// The flood maps (`output.flood_maps`), accumulated after every step.
    flood: Option<FloodMapper<D>>,
}

/// Shared between the run loop and the fast-stop watcher thread.
struct FastStop<const D: usize> {
    /// The state before the step in progress (a consistent, resumable state).
    snapshot: Mutex<Option<(State<D>, Option<FloodMaps>)>>,
    /// Held by whoever writes frames or checkpoints.
    io: Mutex<()>,
    /// Whether the run loop is inside `Solver::step`.
    in_step: AtomicBool,
    /// Set by whoever answers the stop (the loop or the watcher), once.
    claimed: AtomicBool,
    /// The run loop has returned: the watcher ends.
    done: AtomicBool,
}

impl<'a, const D: usize> Driver<'a, D> {
    fn new(
        spec: &'a RunSpec,
        control: &'a Control,
        scene: &'a Scene,
        hash: [u8; 32],
        attempt: u64,
        attempt_index: Option<usize>,
    ) -> Result<Self, Fail> {
        Ok(Driver {
            spec,
            control,
            scene,
            hash,
            attempt,
            store: CheckpointStore::new(spec.checkpoints_dir(), spec.keep),
            frames: None,
            outputs: None,
            ckpt_est: 0.0,
            step_max: 0.0,
            absorbed_this_attempt: 0,
            last_ckpt_step: None,
            last_ckpt_at: Instant::now(),
            next_sim_ckpt: 0,
            attempt_index,
            fast: None,
            flood: None,
        })
    }

    fn meta(&self, tag: &str, state: &State<D>) -> CheckpointMeta {
        CheckpointMeta {
            solver_version: SOLVER_VERSION.into(),
            scene_hash: self.hash,
            model_tag: tag.to_string(),
            step: state.step,
            time: state.time,
        }
    }

    /// Loads the checkpoint to resume from (per the restart mode), or `None` for a new run.
    fn choose_start(
        &self,
        expect: &Expect,
    ) -> Result<Option<spate_checkpoint::Loaded<Payload<D>>>, Fail> {
        let existing = self.store.list().map_err(|e| ckpt_fail(&e))?;
        let dir = self.store.dir().display().to_string();
        match self.spec.restart {
            0 => {
                if !existing.is_empty() {
                    if !self.spec.force {
                        let newest = existing
                            .last()
                            .map(|e| e.path.display().to_string())
                            .unwrap_or_default();
                        return Err(Fail::new(
                            Exit::BadInput,
                            format!(
                                "restart mode 0 (new run) but {} checkpoint(s) exist in {dir} (newest {newest}); \
                                 resume with --restart 1 or 2, or start over with --force (deletes them)",
                                existing.len()
                            ),
                        ));
                    }
                    for e in &existing {
                        std::fs::remove_file(&e.path).map_err(|err| {
                            Fail::new(
                                Exit::Io,
                                format!(
                                    "--force: cannot remove old checkpoint {}: {err}",
                                    e.path.display()
                                ),
                            )
                        })?;
                    }
                    warn!(
                        "--force: removed {} old checkpoint(s) from {dir}",
                        existing.len()
                    );
                }
                Ok(None)
            }
            mode => {
                let loaded = self
                    .store
                    .load_latest::<Payload<D>>(expect)
                    .map_err(|e| ckpt_fail(&e))?;
                if loaded.is_none() && mode == 1 {
                    return Err(Fail::new(
                        Exit::BadInput,
                        format!("restart mode 1 (restart from a checkpoint) but there is no checkpoint in {dir}"),
                    ));
                }
                Ok(loaded)
            }
        }
    }

    fn go(mut self, fresh: Run<D>, reached: &mut Reached) -> Result<(Exit, String), Fail> {
        let mut tag = fresh.solver.model().tag(D);
        // Checkpoints of earlier versions ran without the features introduced since, each
        // of which adds a suffix to the model tag: the scatter solve's exact active set
        // (`/active=1`, newest), the bed read from its formula (`/exact=1`), the spread split
        // hexagons (`/spread=1`), the bed lattice (`/lattice=1`) and the balanced bed form
        // (`/wb=1`, oldest). A scene that omits a feature's field resumes such a checkpoint with what it
        // ran (the same bits as the run that wrote it), not with the newer default. A field
        // the scene sets explicitly rules out the versions before it (they refused it).
        let mut legacy_scene: Option<Scene> = None;
        if self.spec.restart != 0 {
            let newest = self
                .store
                .latest()
                .ok()
                .flatten()
                .and_then(|e| spate_checkpoint::inspect(&e.path).ok())
                .map(|i| i.meta.model_tag);
            let n = &self.scene.numerics;
            let orientation_omitted = self
                .scene
                .refinement
                .as_ref()
                .and_then(|r| r.split.as_ref())
                .is_some_and(|sp| sp.orientation.is_none());
            let active_set_omitted = self
                .scene
                .refinement
                .as_ref()
                .is_some_and(|r| r.active_set.is_none());
            type Apply = fn(&mut Scene);
            let levels: [(&str, bool, Apply, &str, &str); 5] = [
                (
                    "/active=1",
                    active_set_omitted,
                    |s| {
                        if let Some(r) = s.refinement.as_mut() {
                            r.active_set = Some(spate_scene::ActiveSetSpec::ListRows);
                        }
                    },
                    "the exact active set of the scatter depth solve",
                    "the list rows' active set",
                ),
                (
                    "/exact=1",
                    n.exact_bed.is_none(),
                    |s| s.numerics.exact_bed = Some(false),
                    "the bed read from its formula",
                    "the bed summed from the bottom particles",
                ),
                (
                    "/spread=1",
                    orientation_omitted,
                    |s| {
                        if let Some(sp) = s.refinement.as_mut().and_then(|r| r.split.as_mut()) {
                            sp.orientation = Some(spate_scene::SplitOrientationSpec::Velocity);
                        }
                    },
                    "the spread split hexagons",
                    "hexagons turned to the flow",
                ),
                (
                    "/lattice=1",
                    n.bed_lattice.is_none(),
                    |s| s.numerics.bed_lattice = Some(false),
                    "the bed lattice",
                    "the direct bed sums",
                ),
                (
                    "/wb=1",
                    n.bed_balance.is_none(),
                    |s| s.numerics.bed_balance = Some(spate_scene::BedBalanceSpec::Reference),
                    "the balanced bed form",
                    "the reference bed terms",
                ),
            ];
            let mut old = tag.clone();
            let mut s = self.scene.clone();
            let mut kept: Vec<&str> = Vec::new();
            for (suffix, omitted, apply, feature, former) in levels {
                let Some(stripped) = old.strip_suffix(suffix) else {
                    continue; // not in this model: the earlier versions' tags are the same
                };
                if !omitted {
                    break;
                }
                old = stripped.to_string();
                apply(&mut s);
                kept.push(former);
                if newest.as_deref() == Some(old.as_str()) {
                    warn!(
                        "the newest checkpoint was written before {feature} (model {old}): \
                         resuming it with what it ran ({}); a new run of this scene uses the \
                         newer default",
                        kept.join(", ")
                    );
                    legacy_scene = Some(s);
                    tag = old;
                    break;
                }
            }
        }
        let expect = Expect::new(self.hash, tag.clone());
        let end_time = fresh.solver.params().end_time;
        let rho_w = fresh.solver.params().rho_w;
        reached.end_time = Some(end_time);
        let load_t = Instant::now();
        let start = self.choose_start(&expect)?;
        let write_frames = self.scene.output.csv;
        // From the scene's initial state, which every attempt rebuilds: the same plot axes and
        // colour scale for the whole run.
        let scales = crate::outputs::plot_scales(&fresh.state, rho_w, fresh.solver.params().g);
        let mut resumed_flood = None;
        let (mut solver, mut state, resumed_from): (Solver<D>, State<D>, Option<PathBuf>) =
            match start {
                None => (fresh.solver, fresh.state, None),
                Some(loaded) => {
                    for w in &loaded.warnings {
                        warn!(target: EV, event = "checkpoint_fallback", "{w}");
                    }
                    if !loaded.warnings.is_empty() {
                        self.quarantine_after(loaded.meta.step)?;
                    }
                    drop(fresh);
                    let state = loaded.value.state;
                    resumed_flood = loaded.value.flood;
                    let scene = legacy_scene.as_ref().unwrap_or(self.scene);
                    let solver = spate_scene::solver_for::<D>(scene, &state);
                    let t = solver.model().tag(D);
                    if t != tag {
                        return Err(Fail::new(
                            Exit::BadInput,
                            format!(
                                "checkpoint {} rebuilds as model {t} but the scene is model {tag}",
                                loaded.path.display()
                            ),
                        ));
                    }
                    // Until a write is measured, a load is the best guess of a write's cost.
                    self.ckpt_est = 2.0 * load_t.elapsed().as_secs_f64();
                    (solver, state, Some(loaded.path))
                }
            };
        reached.step = Some(state.step);
        reached.time = Some(state.time);
        reached.checkpoint = resumed_from.clone();
        if resumed_from.is_some() {
            self.last_ckpt_step = Some(state.step); // the state we resume from is durable
        }
        if let Some(every) = self.spec.checkpoint_every_sim {
            self.next_sim_ckpt = (state.time / every).floor() as u64 + 1;
        }

        let particles = state.fluid.len();
        info!(target: EV, event = "start", attempt = self.attempt,
            resumed_from = resumed_from.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
            step = state.step, time = state.time, end_time, particles,
            dimension = D as u64, model = %tag, restart = self.spec.restart as u64,
            threads = rayon::current_num_threads() as u64,
            budget_s = self.spec.budget.map(|b| b.as_secs_f64()).unwrap_or(f64::NAN),
            scene = %self.spec.scene.display(), dir = %self.spec.dir.display(),
            host = %spate_jobs::hostname(), pid = std::process::id() as u64,
            "attempt {} {} {} ({particles} particles, {D}-D, {tag}) at step {}, t = {} of {end_time} s",
            self.attempt,
            if resumed_from.is_some() { "resumes" } else { "starts" },
            self.spec.scene.display(),
            state.step, state.time);
        self.control.notify(Notice::Start {
            step: state.step,
            time: state.time,
            end_time,
            resumed_from: resumed_from.clone(),
        });

        if write_frames {
            let next = if resumed_from.is_some() {
                state.next_output
            } else {
                0
            };
            self.frames =
                Some(FrameWriter::open(self.spec.output_dir(), next).map_err(|e| output_fail(&e))?);
        }
        let next = if resumed_from.is_some() {
            state.next_output
        } else {
            0
        };
        self.outputs = Some(
            Outputs::open(self.scene, self.spec.output_dir(), next, &state, scales)
                .map_err(|e| output_fail(&e))?,
        );
        if let Some(grid) = spate_scene::flood_map_grid(self.scene, &scene_base(&self.spec.scene))
            .map_err(|e| Fail::new(Exit::BadInput, e.to_string()))?
        {
            let fm = self.scene.output.flood_maps.as_ref();
            if resumed_from.is_some() && resumed_flood.is_none() {
                warn!("the checkpoint holds no flood maps (written before they were switched on?): the maps start at t = {} s", state.time);
            }
            let mapper = FloodMapper::open(
                &grid,
                fm.map_or(0.01, |f| f.threshold),
                fm.map_or(true, |f| f.png),
                &self.scene.name,
                &self.spec.output_dir(),
                &state,
                rho_w,
                resumed_flood.take(),
            )
            .map_err(|e| output_fail(&e))?;
            self.flood = Some(mapper);
        }
        reached.frames = state.next_output;
        if resumed_from.is_none() {
            // A new run: frame 0 at t = 0 and a first checkpoint (which also measures the
            // write time the budget must reserve).
            self.frame(&state, rho_w)?;
            self.checkpoint(&tag, &state, "initial", reached)?;
        }
        if state.time >= end_time {
            return Ok((
                Exit::Done,
                "end time reached (the newest checkpoint is already at the end)".into(),
            ));
        }

        if let Some(threshold) = self.spec.fast_stop_above {
            self.start_watcher(&tag, threshold);
        }
        let result = self.steps(&tag, &mut solver, &mut state, end_time, rho_w, reached);
        if let Some(f) = &self.fast {
            f.done.store(true, Ordering::SeqCst);
        }
        result
    }

    /// Starts the fast-stop watcher thread (see [`RunSpec::fast_stop_above`]): when a stop
    /// signal arrives while the loop is inside a step that started from a kept snapshot, it
    /// checkpoints the snapshot (the state before that step) and ends the process with 75.
    fn start_watcher(&mut self, tag: &str, _threshold: Duration) {
        let fast = Arc::new(FastStop {
            snapshot: Mutex::new(None),
            io: Mutex::new(()),
            in_step: AtomicBool::new(false),
            claimed: AtomicBool::new(false),
            done: AtomicBool::new(false),
        });
        self.fast = Some(Arc::clone(&fast));
        let flag = self.control.stop_flag();
        let wake = self.control.wake_pipe();
        let store = self.store.clone();
        let meta0 = CheckpointMeta {
            solver_version: SOLVER_VERSION.into(),
            scene_hash: self.hash,
            model_tag: tag.to_string(),
            step: 0,
            time: 0.0,
        };
        let job = self.spec.job.clone();
        let attempt_index = self.attempt_index;
        let started = self.spec.started;
        let dispatch = tracing::dispatcher::get_default(|d| d.clone());
        let spawned = std::thread::Builder::new()
            .name("spate-fast-stop".into())
            .spawn(move || {
                tracing::dispatcher::with_default(&dispatch, || loop {
                    // woken at once by a stop signal; the timeout notices `done` and stops
                    // asked for without a signal (`Control::request_stop`)
                    Control::wait_for_signal(wake.as_deref(), Duration::from_millis(5));
                    if fast.done.load(Ordering::SeqCst) {
                        return;
                    }
                    let sig = flag.load(Ordering::SeqCst);
                    if sig == 0 || !fast.in_step.load(Ordering::SeqCst) {
                        continue;
                    }
                    if fast.claimed.swap(true, Ordering::SeqCst) {
                        return; // the run loop answers this stop itself
                    }
                    // From here on the run loop can neither write nor stop by itself.
                    let io = fast.io.lock().unwrap_or_else(|p| p.into_inner());
                    let snap = fast
                        .snapshot
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .take();
                    let Some((state, maps)) = snap else {
                        fast.claimed.store(false, Ordering::SeqCst);
                        drop(io);
                        continue;
                    };
                    let why = format!(
                        "{} received during step {} (answered from the state before it)",
                        signal_name(sig as i32),
                        state.step + 1
                    );
                    let meta = CheckpointMeta {
                        step: state.step,
                        time: state.time,
                        ..meta0.clone()
                    };
                    let t = Instant::now();
                    let payload = PayloadRef {
                        state: &state,
                        flood: maps.as_ref(),
                    };
                    let (code, reason) = match store.save(&meta, &payload) {
                        Ok(saved) => {
                            let seconds = t.elapsed().as_secs_f64();
                            info!(target: EV, event = "checkpoint", file = %saved.path.display(), bytes = saved.bytes,
                                seconds, step = state.step, time = state.time, reason = "signal",
                                mb_per_s = saved.bytes as f64 / 1e6 / seconds.max(1e-9),
                                "checkpoint {} ({:.2} MB in {seconds:.3} s, signal; the step in progress is abandoned)",
                                saved.path.display(), saved.bytes as f64 / 1e6);
                            if let Some(job) = &job {
                                let name = saved
                                    .path
                                    .file_name()
                                    .map(|n| n.to_string_lossy().to_string())
                                    .unwrap_or_default();
                                if let Err(e) =
                                    job.set_latest_checkpoint(&name, state.step, state.time)
                                {
                                    warn!("cannot record the checkpoint in {}: {e}", job.manifest_path().display());
                                }
                            }
                            (Exit::Checkpointed, why)
                        }
                        Err(e) if e.is_io() => (
                            Exit::Io,
                            format!("checkpoint of step {} failed: {e}", state.step),
                        ),
                        Err(e) => (
                            Exit::Numerical,
                            format!("checkpoint of step {} failed: {e}", state.step),
                        ),
                    };
                    let wall_s = started.elapsed().as_secs_f64();
                    info!(target: EV, event = "end", reason = %reason, exit_code = code.code(),
                        step = state.step, time = state.time, wall_s, "{code}: {reason}");
                    if let (Some(job), Some(i)) = (&job, attempt_index) {
                        if let Err(e) = job.end_attempt(
                            i,
                            code.code(),
                            &reason,
                            Some(state.step),
                            Some(state.time),
                        ) {
                            warn!("cannot record the end of attempt {} in {}: {e}", i + 1, job.manifest_path().display());
                        }
                    }
                    std::process::exit(code.code());
                })
            });
        if let Err(e) = spawned {
            warn!("fast stop disabled: cannot start its thread: {e}");
            self.fast = None;
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn steps(
        &mut self,
        tag: &str,
        solver: &mut Solver<D>,
        state: &mut State<D>,
        end_time: f64,
        rho_w: f64,
        reached: &mut Reached,
    ) -> Result<(Exit, String), Fail> {
        let tag = tag.to_string();
        let mut last_prog = Instant::now();
        let (mut prog_step, mut prog_time) = (state.step, state.time);
        loop {
            if let Some(sig) = self.control.stop_requested() {
                if let Some(f) = &self.fast {
                    if f.claimed.swap(true, Ordering::SeqCst) {
                        // the watcher is writing the checkpoint and ends the process
                        loop {
                            std::thread::park();
                        }
                    }
                }
                let why = format!("{} received", signal_name(sig));

                self.checkpoint(&tag, state, "signal", reached)?;
                return Ok((Exit::Checkpointed, why));
            }
            if let Some(budget) = self.spec.budget {
                let elapsed = self.spec.started.elapsed().as_secs_f64();
                let left = budget.as_secs_f64() - elapsed;
                if left <= self.reserve(budget) {
                    let why = format!(
                        "wall-clock budget: {left:.1} s left of {:.0} s, reserving {:.2} s for the checkpoint",
                        budget.as_secs_f64(),
                        self.reserve(budget)
                    );
                    self.checkpoint(&tag, state, "budget", reached)?;
                    return Ok((Exit::Checkpointed, why));
                }
            }

            if let (Some(f), Some(threshold)) = (&self.fast, self.spec.fast_stop_above) {
                if self.step_max >= threshold.as_secs_f64() {
                    let copy = state.clone();
                    let maps = self.flood.as_ref().map(|m| m.maps.clone());
                    *f.snapshot.lock().unwrap_or_else(|p| p.into_inner()) = Some((copy, maps));
                    f.in_step.store(true, Ordering::SeqCst);
                }
            }
            let ts = Instant::now();
            let stepped = solver.step(state);
            if let Some(f) = &self.fast {
                f.in_step.store(false, Ordering::SeqCst);
            }
            let report = match stepped {
                Ok(r) => r,
                Err(e) => {
                    return Err(Fail::new(
                        Exit::Numerical,
                        format!("numerical failure: {e}"),
                    ));
                }
            };
            let step_s = ts.elapsed().as_secs_f64();
            self.step_max = step_s.max(self.step_max * 0.99);
            reached.steps_this_attempt += 1;
            self.absorbed_this_attempt += u64::from(report.absorbed);
            reached.step = Some(state.step);
            reached.time = Some(state.time);
            if report.nr_not_converged > 0 {
                warn!(target: EV, event = "nr_not_converged", step = state.step, time = state.time,
                    particles = report.nr_not_converged as u64,
                    "step {}: the depth solve did not converge for {} particle(s)", state.step, report.nr_not_converged);
            }
            if self.control.has_observer() {
                self.control.notify(Notice::Step {
                    step: state.step,
                    time: state.time,
                    end_time,
                    dt: report.dt,
                    particles: state.fluid.len(),
                });
            }
            if let Some(o) = self.outputs.as_mut() {
                o.after_step(state).map_err(|e| output_fail(&e))?;
            }
            if let Some(fm) = self.flood.as_mut() {
                fm.after_step(state, report.dt);
            }
            if let Some(k) = report.output {
                debug_assert_eq!(k + 1, state.next_output);
                self.frame(state, rho_w)?;
                reached.frames = state.next_output;
            }
            if report.finished {
                if let Some(fm) = &self.flood {
                    fm.write().map_err(|e| output_fail(&e))?;
                }
                self.checkpoint(&tag, state, "final", reached)?;
                if let Some(o) = self.outputs.take() {
                    o.finish().map_err(|e| output_fail(&e))?;
                }
                self.progress(
                    state,
                    end_time,
                    &report,
                    &mut last_prog,
                    &mut prog_step,
                    &mut prog_time,
                    true,
                );
                return Ok((
                    Exit::Done,
                    format!("end time {end_time} s reached at step {}", state.step),
                ));
            }
            let mut due = None;
            if let Some(every) = self.spec.checkpoint_every_wall {
                if self.last_ckpt_at.elapsed() >= every {
                    due = Some("interval-wall");
                }
            }
            if let Some(every) = self.spec.checkpoint_every_sim {
                if state.time >= self.next_sim_ckpt as f64 * every {
                    due = Some("interval-sim");
                }
            }
            if let Some(why) = due {
                self.checkpoint(&tag, state, why, reached)?;
            }
            if last_prog.elapsed() >= self.spec.progress_every {
                self.progress(
                    state,
                    end_time,
                    &report,
                    &mut last_prog,
                    &mut prog_step,
                    &mut prog_time,
                    false,
                );
            }
        }
    }

    /// Seconds kept in hand at the end of the budget: the slowest recent checkpoint write
    /// (×1.5), the slowest recent step (a step in progress cannot be cut short) and a margin
    /// of 1 % of the budget, at least 0.25 s and at most 60 s.
    fn reserve(&self, budget: Duration) -> f64 {
        let margin = (budget.as_secs_f64() * 0.01).clamp(0.25, 60.0);
        1.5 * self.ckpt_est + self.step_max + margin
    }

    #[allow(clippy::too_many_arguments)]
    fn progress(
        &self,
        state: &State<D>,
        end_time: f64,
        report: &StepReport,
        last: &mut Instant,
        last_step: &mut u64,
        last_time: &mut f64,
        final_: bool,
    ) {
        let wall = last.elapsed().as_secs_f64().max(1e-9);
        let dt = report.dt;
        let particles = state.fluid.len();
        let dsteps = state.step.saturating_sub(*last_step);
        let rate = dsteps as f64 * particles as f64 / wall;
        let sim_rate = (state.time - *last_time) / wall;
        let eta_s = if final_ {
            0.0
        } else if sim_rate > 0.0 {
            (end_time - state.time) / sim_rate
        } else {
            f64::NAN
        };
        let budget_left_s = self
            .spec
            .budget
            .map(|b| b.as_secs_f64() - self.spec.started.elapsed().as_secs_f64())
            .unwrap_or(f64::NAN);
        let mass = state.total_mass();
        // mass through open boundaries (0 without them): M = M0 + entered − left − removed
        let (entered_mass, left_mass) = state
            .open
            .as_ref()
            .map_or((0.0, 0.0), |o| (o.entered.0, o.left.0));
        let mut flows = if state.open.is_some() {
            format!(", open boundaries: {entered_mass:.4e} kg in, {left_mass:.4e} kg out")
        } else {
            String::new()
        };
        // splitting and merging so far (0 without refinement), and their rounding in the ledger
        let (splits, merges) = state
            .refinement
            .as_ref()
            .map_or((0, 0), |r| (r.splits, r.merges));
        let refinement_residual = state.refinement_residual();
        if state.refinement.is_some() {
            flows.push_str(&format!(", {splits} splits, {merges} merges so far"));
        }
        // film particles overrun by deeper water and absorbed (numerics.film_absorption)
        let absorbed = self.absorbed_this_attempt;
        if absorbed > 0 {
            flows.push_str(&format!(
                ", {absorbed} film particles absorbed this attempt"
            ));
        }
        // what set the last step's Δt, and where: the first thing to look at when a run slows
        let dt_limit = report.dt_limit.name();
        let lim = report.dt_limiter.as_ref();
        flows.push_str(&match lim {
            Some(l) => {
                let at: Vec<String> = l.position.iter().map(|c| format!("{c:.3}")).collect();
                format!(
                    ", dt set by the {dt_limit} limit of particle {} at ({}) m (depth {:.3e} m, speed {:.3} m/s, h {:.3e} m)",
                    l.id,
                    at.join(", "),
                    l.depth,
                    l.speed,
                    l.h
                )
            }
            None => format!(", dt set by the {dt_limit} limit"),
        });
        let limiter_position = lim.map(|l| format!("{:?}", l.position));
        info!(target: EV, event = "progress", step = state.step, time = state.time, end_time, dt,
            dt_limit, limiter_id = lim.map(|l| l.id), limiter_position,
            limiter_depth = lim.map(|l| l.depth), limiter_speed = lim.map(|l| l.speed),
            particles = particles as u64, mass, removed_mass = state.ledger.removed_mass(),
            entered_mass, left_mass, splits, merges, refinement_residual, absorbed_this_attempt = absorbed,
            rate, steps_per_s = dsteps as f64 / wall, eta_s, budget_left_s,
            "step {} t = {:.4} / {end_time} s ({:.1} %), dt = {dt:.3e} s, {particles} particles, {:.3e} particle-steps/s, ETA {}{flows}",
            state.step, state.time, 100.0 * state.time / end_time, rate,
            if eta_s.is_finite() { spate_jobs::format_duration(eta_s.round() as u64) } else { "?".into() });
        if let Some(job) = &self.spec.job {
            if let Err(e) = job.set_progress(spate_jobs::Progress {
                step: state.step,
                time: state.time,
                end_time,
            }) {
                warn!(
                    "cannot record progress in {}: {e}",
                    job.manifest_path().display()
                );
            }
        }
        *last = Instant::now();
        *last_step = state.step;
        *last_time = state.time;
    }

    fn frame(&mut self, state: &State<D>, rho_w: f64) -> Result<(), Fail> {
        let fast = self.fast.clone();
        let _io = fast
            .as_ref()
            .map(|f| f.io.lock().unwrap_or_else(|p| p.into_inner()));
        let frame = frame_of(state, rho_w);
        if let Some(fm) = &self.flood {
            fm.write().map_err(|e| output_fail(&e))?;
        }
        if let Some(o) = self.outputs.as_mut() {
            o.write_frame(&frame, state, state.dt_prev)
                .map_err(|e| output_fail(&e))?;
        }
        let Some(w) = self.frames.as_mut() else {
            return Ok(());
        };
        let index = w.next_frame();
        let entry = w.write(&frame).map_err(|e| output_fail(&e))?;
        let path = w.dir().join(&entry.path);
        tracing::debug!("frame {index} at t = {} s: {}", state.time, path.display());
        self.control.notify(Notice::Frame { index, path });
        Ok(())
    }

    fn checkpoint(
        &mut self,
        tag: &str,
        state: &State<D>,
        why: &str,
        reached: &mut Reached,
    ) -> Result<(), Fail> {
        let fast = self.fast.clone();
        let _io = fast
            .as_ref()
            .map(|f| f.io.lock().unwrap_or_else(|p| p.into_inner()));
        if let Some(o) = self.outputs.as_mut() {
            o.sync().map_err(|e| output_fail(&e))?; // gauge rows up to this state on disk
        }
        if self.last_ckpt_step == Some(state.step) {
            return Ok(()); // this very state is already durable
        }
        let meta = self.meta(tag, state);
        let t = Instant::now();
        let payload = PayloadRef {
            state,
            flood: self.flood.as_ref().map(|f| &f.maps),
        };
        let saved = match self.store.save(&meta, &payload) {
            Ok(s) => s,
            Err(CheckpointError::Rotate {
                saved,
                path,
                source,
            }) => {
                warn!(target: EV, event = "rotation_failed", file = %path.display(),
                    "checkpoint {} is durable, but the old checkpoint {} could not be removed: {source}",
                    saved.display(), path.display());
                let bytes = std::fs::metadata(&saved).map(|m| m.len()).unwrap_or(0);
                spate_checkpoint::Saved {
                    path: saved,
                    bytes,
                    removed: Vec::new(),
                }
            }
            Err(e) if e.is_io() => {
                return Err(Fail::new(
                    Exit::Io,
                    format!("checkpoint of step {} failed: {e}", state.step),
                ));
            }
            Err(e) => {
                return Err(Fail::new(
                    Exit::Numerical,
                    format!("checkpoint of step {} failed: {e}", state.step),
                ));
            }
        };
        let seconds = t.elapsed().as_secs_f64();
        self.ckpt_est = seconds.max(0.7 * self.ckpt_est);
        self.last_ckpt_step = Some(state.step);
        self.last_ckpt_at = Instant::now();
        if let Some(every) = self.spec.checkpoint_every_sim {
            self.next_sim_ckpt = (state.time / every).floor() as u64 + 1;
        }
        reached.checkpoint = Some(saved.path.clone());
        let mb = saved.bytes as f64 / 1e6;
        info!(target: EV, event = "checkpoint", file = %saved.path.display(), bytes = saved.bytes, seconds,
            step = state.step, time = state.time, reason = why,
            mb_per_s = mb / seconds.max(1e-9),
            "checkpoint {} ({mb:.2} MB in {seconds:.3} s, {why})", saved.path.display());
        if let Some(job) = &self.spec.job {
            let name = saved
                .path
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            if let Err(e) = job.set_latest_checkpoint(&name, state.step, state.time) {
                warn!(
                    "cannot record the checkpoint in {}: {e}",
                    job.manifest_path().display()
                );
            }
        }
        self.control.notify(Notice::Checkpoint {
            path: saved.path,
            bytes: saved.bytes,
            seconds,
        });
        Ok(())
    }

    /// After a fallback, renames the damaged newer checkpoints to `<name>.damaged` (kept for
    /// inspection, ignored by loading), so that this run's new checkpoints are not mixed
    /// with them.
    fn quarantine_after(&self, step: u64) -> Result<(), Fail> {
        for e in self.store.list().map_err(|e| ckpt_fail(&e))? {
            if e.step > step {
                let mut to = e.path.clone().into_os_string();
                to.push(".damaged");
                std::fs::rename(&e.path, &to).map_err(|err| {
                    Fail::new(
                        Exit::Io,
                        format!(
                            "cannot move damaged checkpoint {} aside: {err}",
                            e.path.display()
                        ),
                    )
                })?;
                warn!(target: EV, event = "checkpoint_quarantined", file = %e.path.display(),
                    "damaged checkpoint {} moved aside to {}", e.path.display(), PathBuf::from(&to).display());
            }
        }
        Ok(())
    }
}
