//! The job manifest (`manifest.json`) and the job life cycle.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::{JobsError, EX_DATAERR, EX_IOERR, EX_SOFTWARE, EX_TEMPFAIL};
use crate::time::Timestamp;

/// Schema version written by this build. Readers refuse newer versions.
pub const SCHEMA_VERSION: u32 = 1;

/// Where a job is in its life: `queued → running → checkpointed → running … → done | failed |
/// cancelled`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    /// Waiting for a runner slot (local) or for Slurm to start it.
    Queued,
    /// A worker attempt is (or is believed to be) running.
    Running,
    /// The last attempt stopped cleanly with a checkpoint (exit 75) and the job is not finished.
    Checkpointed,
    /// Finished: the simulation reached its end time.
    Done,
    /// Stopped for good: bad input, numerical failure, I/O failure, crash or attempt cap.
    Failed,
    /// Cancelled by the user; never requeued automatically.
    Cancelled,
}

impl JobState {
    /// All states, in life-cycle order.
    pub const ALL: [JobState; 6] = [
        JobState::Queued,
        JobState::Running,
        JobState::Checkpointed,
        JobState::Done,
        JobState::Failed,
        JobState::Cancelled,
    ];

    /// The lowercase name used in manifests and on the command line.
    pub fn as_str(&self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Checkpointed => "checkpointed",
            JobState::Done => "done",
            JobState::Failed => "failed",
            JobState::Cancelled => "cancelled",
        }
    }

    /// Parses a state name.
    pub fn parse(s: &str) -> Option<JobState> {
        JobState::ALL.into_iter().find(|st| st.as_str() == s)
    }

    /// `done`, `failed` or `cancelled`: nothing happens to the job unless a user resumes it.
    pub fn is_terminal(&self) -> bool {
        matches!(
            self,
            JobState::Done | JobState::Failed | JobState::Cancelled
        )
    }

    /// Whether the life cycle allows going from `self` to `to`.
    ///
    /// * `queued → running | cancelled`
    /// * `running → checkpointed | done | failed | cancelled | queued` (queued: the runner
    ///   that ran it died and the job is put back)
    /// * `checkpointed → running | queued | failed | cancelled` (running: Slurm restarted the
    ///   requeued batch job; failed: attempt cap)
    /// * `failed | cancelled → queued` (explicit `spate resume`)
    /// * `done →` nothing.
    pub fn can_go_to(&self, to: JobState) -> bool {
        use JobState::*;
        matches!(
            (self, to),
            (Queued, Running)
                | (Queued, Cancelled)
                | (Running, Checkpointed)
                | (Running, Done)
                | (Running, Failed)
                | (Running, Cancelled)
                | (Running, Queued)
                | (Checkpointed, Running)
                | (Checkpointed, Queued)
                | (Checkpointed, Failed)
                | (Checkpointed, Cancelled)
                | (Failed, Queued)
                | (Cancelled, Queued)
        )
    }
}

impl fmt::Display for JobState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Which system runs the job's attempts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// `spate serve` on this machine.
    #[default]
    Local,
    /// Slurm (`sbatch`), the worker `exec`ed as the batch script.
    Slurm,
}

impl fmt::Display for BackendKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BackendKind::Local => "local",
            BackendKind::Slurm => "slurm",
        })
    }
}

/// Backend of a job and what it knows about it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Backend {
    /// Local runner or Slurm.
    pub kind: BackendKind,
    /// Slurm job id (`123`, or `123_4` for an array task) of the current submission.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub job_id: Option<String>,
    /// Extra `sbatch` arguments given by the user, each one argv word.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub slurm_args: Vec<String>,
    /// Seconds before the time limit at which Slurm sends SIGUSR1 (`--signal=B:USR1@grace`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grace_s: Option<u64>,
    /// Last state Slurm reported (`PENDING`, `RUNNING`, `COMPLETED` ...), with its reason.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_seen_state: Option<String>,
}

/// When the worker writes interval checkpoints (it always writes one on a signal or at the end
/// of its budget).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct CheckpointPolicy {
    /// Wall-clock period in seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub every_wall_s: Option<u64>,
    /// Simulated-time period in seconds of simulated time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub every_sim_s: Option<f64>,
}

/// The runner that claimed the job (local backend), so a restarted runner can tell a job left
/// `running` by a dead runner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunnerClaim {
    /// Host name of the runner.
    pub host: String,
    /// Process id of the runner.
    pub pid: u32,
    /// When it claimed the job.
    pub at: Timestamp,
}

/// One run of a worker on the job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Attempt {
    /// When it started.
    pub start: Timestamp,
    /// When it ended (None while running, or when it was lost without a record).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end: Option<Timestamp>,
    /// Host it ran on.
    pub host: String,
    /// Process id of the worker.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pid: Option<u32>,
    /// Backend job id (Slurm `SLURM_JOB_ID`, array tasks as `A_i`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub backend_job_id: Option<String>,
    /// Slurm's `SLURM_RESTART_COUNT` (unset on the first run of a batch job).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm_restart_count: Option<u32>,
    /// Exit code of the worker.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exit_code: Option<i32>,
    /// Signal that killed the worker, if it died of one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signal: Option<i32>,
    /// Human reason for the end ("done", "checkpointed (budget)", "numerical failure: ..." ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Solver steps reached at the end of the attempt.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u64>,
    /// Simulated time reached at the end of the attempt.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim_time: Option<f64>,
}

impl Attempt {
    /// Whether the attempt has no end recorded.
    pub fn is_open(&self) -> bool {
        self.end.is_none()
    }
}

/// Where the simulation is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Progress {
    /// Solver step.
    pub step: u64,
    /// Simulated time.
    pub time: f64,
    /// Simulated end time.
    pub end_time: f64,
}

impl Progress {
    /// Fraction done in `[0, 1]` (0 when the end time is not positive).
    pub fn fraction(&self) -> f64 {
        if self.end_time > 0.0 && self.time.is_finite() {
            (self.time / self.end_time).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

/// The latest checkpoint of the job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointRef {
    /// File name inside the job's `checkpoints/` folder.
    pub file: String,
    /// Solver step of the checkpoint.
    pub step: u64,
    /// Simulated time of the checkpoint.
    pub time: f64,
    /// When it was written.
    pub at: Timestamp,
}

/// `manifest.json`: everything the queue and the worker know about a job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`SCHEMA_VERSION`] of the writer.
    pub schema_version: u32,
    /// Job id (the folder name).
    pub id: String,
    /// Human name (validated, see [`crate::validate_name`]).
    pub name: String,
    /// File name of the scene copy inside the job folder (normally `scene.json`).
    pub scene_file: String,
    /// Where the scene was submitted from (informative only, never read again).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_source: Option<String>,
    /// Current state.
    pub state: JobState,
    /// Why the job is in its state (set on failure, cancel, requeue ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state_reason: Option<String>,
    /// Wall-clock budget of one attempt, seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget_s: Option<u64>,
    /// Interval checkpoints.
    #[serde(default)]
    pub checkpoint: CheckpointPolicy,
    /// SWE-SPHysics `i_restartRun`: 0 new run once, 1 restart once from the checkpoint, N>1
    /// checkpointing runs repeated until the end time.
    pub restart: u32,
    /// Cap on attempts (counted since the last `spate resume`).
    pub max_attempts: u32,
    /// Attempts that were there at the last `spate resume` (the cap counts from here).
    #[serde(default)]
    pub attempts_base: usize,
    /// Backend and its job id.
    #[serde(default)]
    pub backend: Backend,
    /// The user asked for a cancel; the running attempt ends the job `cancelled`.
    #[serde(default)]
    pub cancel_requested: bool,
    /// The local runner that claimed the job.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runner: Option<RunnerClaim>,
    /// Every attempt, oldest first.
    #[serde(default)]
    pub attempts: Vec<Attempt>,
    /// The newest checkpoint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latest_checkpoint: Option<CheckpointRef>,
    /// Last known progress.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub progress: Option<Progress>,
    /// Creation time.
    pub created: Timestamp,
    /// Time of the last change.
    pub updated: Timestamp,
}

/// The submit-time settings of a new job.
#[derive(Debug, Clone, PartialEq)]
pub struct JobSpec {
    /// Job name.
    pub name: String,
    /// Budget of one attempt, seconds.
    pub budget_s: Option<u64>,
    /// Interval checkpoints.
    pub checkpoint: CheckpointPolicy,
    /// Restart mode (`i_restartRun`).
    pub restart: u32,
    /// Attempt cap.
    pub max_attempts: u32,
    /// Backend.
    pub backend: Backend,
    /// Original scene path (informative).
    pub scene_source: Option<String>,
}

impl Default for JobSpec {
    fn default() -> Self {
        JobSpec {
            name: "job".into(),
            budget_s: None,
            checkpoint: CheckpointPolicy::default(),
            restart: 2,
            max_attempts: 10,
            backend: Backend::default(),
            scene_source: None,
        }
    }
}

/// Human reason for a worker exit code (the contract of CONTRACTS.md).
pub fn exit_reason(code: i32) -> String {
    match code {
        0 => "done".into(),
        EX_TEMPFAIL => "checkpointed, resume me (exit 75)".into(),
        EX_DATAERR => "bad input (exit 65)".into(),
        EX_SOFTWARE => "numerical failure (exit 70)".into(),
        EX_IOERR => "I/O failure (exit 74)".into(),
        other => format!("crash (exit {other})"),
    }
}

impl Manifest {
    /// A new `queued` manifest.
    pub fn new(id: String, spec: JobSpec) -> Self {
        let now = Timestamp::now();
        Manifest {
            schema_version: SCHEMA_VERSION,
            id,
            name: spec.name,
            scene_file: "scene.json".into(),
            scene_source: spec.scene_source,
            state: JobState::Queued,
            state_reason: None,
            budget_s: spec.budget_s,
            checkpoint: spec.checkpoint,
            restart: spec.restart,
            max_attempts: spec.max_attempts.max(1),
            attempts_base: 0,
            backend: spec.backend,
            cancel_requested: false,
            runner: None,
            attempts: Vec::new(),
            latest_checkpoint: None,
            progress: None,
            created: now,
            updated: now,
        }
    }

    /// Changes the state if the life cycle allows it, with a clear error otherwise.
    pub fn transition(&mut self, to: JobState, reason: Option<String>) -> Result<(), JobsError> {
        if !self.state.can_go_to(to) {
            let why = match (self.state, to) {
                (JobState::Done, _) => "the job is finished".to_string(),
                (a, b) if a == b => format!("it is already {a}"),
                (JobState::Running, _) => "a worker is running it; cancel it first".to_string(),
                _ => String::new(),
            };
            return Err(JobsError::BadTransition {
                id: self.id.clone(),
                from: self.state,
                to,
                why,
            });
        }
        self.state = to;
        self.state_reason = reason;
        Ok(())
    }

    /// Attempts counted against [`Manifest::max_attempts`] (those since the last resume).
    pub fn counted_attempts(&self) -> usize {
        self.attempts.len().saturating_sub(self.attempts_base)
    }

    /// Whether a checkpointed job continues by itself (restart mode > 1, under the cap, not
    /// cancelled).
    pub fn auto_resumable(&self) -> bool {
        self.restart > 1
            && !self.cancel_requested
            && self.counted_attempts() < self.max_attempts as usize
    }

    /// Index of the newest attempt if it is still open.
    pub fn open_attempt(&self) -> Option<usize> {
        match self.attempts.last() {
            Some(a) if a.is_open() => Some(self.attempts.len() - 1),
            _ => None,
        }
    }

    /// Starts a new attempt (or returns the open one of the same host and pid, so the runner
    /// and the worker it spawned may both record it, in either order). Refuses when the job is
    /// not runnable: finished, cancelled, at its attempt cap, or checkpointed with a restart
    /// mode that does not continue by itself. At the cap the job is marked `failed` here.
    pub fn begin_attempt(
        &mut self,
        host: &str,
        pid: Option<u32>,
        backend_job_id: Option<String>,
        restart_count: Option<u32>,
    ) -> Result<usize, JobsError> {
        if let Some(i) = self.open_attempt() {
            let a = &mut self.attempts[i];
            if self.state == JobState::Running && a.host == host && pid.is_some() && a.pid == pid {
                if a.backend_job_id.is_none() {
                    a.backend_job_id = backend_job_id;
                }
                if a.slurm_restart_count.is_none() {
                    a.slurm_restart_count = restart_count;
                }
                return Ok(i);
            }
        }
        let not_runnable = |m: &Manifest, why: String| JobsError::NotRunnable {
            id: m.id.clone(),
            state: m.state,
            why,
        };
        if self.cancel_requested {
            if self.state != JobState::Cancelled && self.state.can_go_to(JobState::Cancelled) {
                self.close_open_attempt(None, None, "cancelled before it started".into());
                self.state = JobState::Cancelled;
                self.state_reason = Some("cancelled by the user".into());
            }
            return Err(not_runnable(self, "the job was cancelled".into()));
        }
        match self.state {
            JobState::Queued | JobState::Running => {}
            JobState::Checkpointed if self.restart > 1 => {}
            JobState::Checkpointed => {
                return Err(not_runnable(
                    self,
                    format!(
                    "checkpointed with restart mode {} (runs once); `spate resume {}` to continue",
                    self.restart, self.id
                ),
                ))
            }
            s => {
                return Err(not_runnable(
                    self,
                    format!("the job is {s}; `spate resume` it first"),
                ))
            }
        }
        if self.counted_attempts() >= self.max_attempts as usize {
            let why = format!(
                "attempt cap reached ({} attempts, --max-attempts {}); the last checkpoint is kept, `spate resume {}` to continue",
                self.counted_attempts(),
                self.max_attempts,
                self.id
            );
            self.close_open_attempt(None, None, "lost: no end recorded".into());
            self.state = JobState::Failed;
            self.state_reason = Some(why.clone());
            return Err(not_runnable(self, why));
        }
        self.close_open_attempt(
            None,
            None,
            "lost: ended without a record (worker killed or node lost)".into(),
        );
        self.attempts.push(Attempt {
            start: Timestamp::now(),
            end: None,
            host: host.to_string(),
            pid,
            backend_job_id,
            slurm_restart_count: restart_count,
            exit_code: None,
            signal: None,
            reason: None,
            steps: None,
            sim_time: None,
        });
        self.state = JobState::Running;
        self.state_reason = None;
        Ok(self.attempts.len() - 1)
    }

    /// Gives up on a job whose worker is gone without a record (its runner died, Slurm lost
    /// it): the open attempt is closed with `reason` and the job goes back to `queued` (or to
    /// `cancelled` if a cancel was asked, or `failed` at the attempt cap). Returns the new state.
    pub fn abandon_attempt(&mut self, reason: &str) -> Result<JobState, JobsError> {
        self.close_open_attempt(None, None, format!("lost: {reason}"));
        self.runner = None;
        let (to, why) = if self.cancel_requested {
            (
                JobState::Cancelled,
                format!("cancelled by the user; {reason}"),
            )
        } else if self.counted_attempts() >= self.max_attempts as usize {
            (
                JobState::Failed,
                format!(
                    "{reason}; attempt cap reached (--max-attempts {})",
                    self.max_attempts
                ),
            )
        } else {
            (JobState::Queued, format!("requeued: {reason}"))
        };
        if self.state == to {
            return Ok(to);
        }
        self.transition(to, Some(why))?;
        Ok(to)
    }

    fn close_open_attempt(&mut self, exit_code: Option<i32>, signal: Option<i32>, reason: String) {
        let progress = self.progress;
        if let Some(i) = self.open_attempt() {
            let a = &mut self.attempts[i];
            a.end = Some(Timestamp::now());
            a.exit_code = exit_code;
            a.signal = signal;
            a.reason = Some(reason);
            if let Some(p) = progress {
                a.steps.get_or_insert(p.step);
                a.sim_time.get_or_insert(p.time);
            }
        }
    }

    /// Ends attempt `index` with the worker's exit code (or the signal that killed it) and moves
    /// the job on: 0 → `done`; 75 → `checkpointed` (or `cancelled` when a cancel was asked, or
    /// `failed` at the attempt cap of a restart-mode > 1 job); anything else → `failed` with the
    /// reason. Returns the new state.
    pub fn end_attempt(
        &mut self,
        index: usize,
        exit_code: Option<i32>,
        signal: Option<i32>,
        reason: Option<String>,
        steps: Option<u64>,
        time: Option<f64>,
    ) -> Result<JobState, JobsError> {
        let progress = self.progress;
        let a = match self.attempts.get_mut(index) {
            Some(a) if a.is_open() => a,
            _ => {
                return Err(JobsError::BadAttempt {
                    id: self.id.clone(),
                    index,
                })
            }
        };
        let base = match (exit_code, signal) {
            (Some(c), _) => exit_reason(c),
            (None, Some(s)) => format!("killed by signal {s}"),
            (None, None) => "ended, exit status unknown".into(),
        };
        let full = match reason {
            Some(r) if !r.is_empty() => format!("{base}: {r}"),
            _ => base,
        };
        a.end = Some(Timestamp::now());
        a.exit_code = exit_code;
        a.signal = signal;
        a.reason = Some(full.clone());
        a.steps = steps.or(a.steps).or(progress.map(|p| p.step));
        a.sim_time = time.or(a.sim_time).or(progress.map(|p| p.time));
        let is_last = index + 1 == self.attempts.len();
        if !is_last || self.state != JobState::Running {
            // An older attempt closed late: record it, leave the state alone.
            return Ok(self.state);
        }
        self.runner = None;
        let (to, why) = match exit_code {
            Some(0) => (JobState::Done, None),
            _ if self.cancel_requested => (
                JobState::Cancelled,
                Some(format!("cancelled by the user ({full})")),
            ),
            Some(EX_TEMPFAIL) => {
                if self.restart > 1 && self.counted_attempts() >= self.max_attempts as usize {
                    (
                        JobState::Failed,
                        Some(format!(
                            "attempt cap reached ({} of --max-attempts {}); the last checkpoint is kept, `spate resume {}` to continue",
                            self.counted_attempts(),
                            self.max_attempts,
                            self.id
                        )),
                    )
                } else {
                    (JobState::Checkpointed, Some(full))
                }
            }
            _ => (JobState::Failed, Some(full)),
        };
        self.transition(to, why)?;
        Ok(to)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m() -> Manifest {
        Manifest::new("1".into(), JobSpec::default())
    }

    #[test]
    fn transitions_follow_the_life_cycle() {
        let mut j = m();
        assert!(j.transition(JobState::Done, None).is_err());
        assert!(j.transition(JobState::Checkpointed, None).is_err());
        j.transition(JobState::Running, None).unwrap();
        j.transition(JobState::Checkpointed, None).unwrap();
        j.transition(JobState::Running, None).unwrap();
        j.transition(JobState::Done, None).unwrap();
        let e = j
            .transition(JobState::Queued, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("from done to queued"), "{e}");
        assert!(e.contains("finished"), "{e}");
    }

    #[test]
    fn attempts_and_exit_codes() {
        let mut j = m();
        let i = j.begin_attempt("h", Some(10), None, None).unwrap();
        assert_eq!(
            j.begin_attempt("h", Some(10), None, None).unwrap(),
            i,
            "same pid reuses"
        );
        assert_eq!(
            j.end_attempt(i, Some(75), None, None, Some(5), Some(0.5))
                .unwrap(),
            JobState::Checkpointed
        );
        let i = j
            .begin_attempt("h", Some(11), Some("7".into()), Some(1))
            .unwrap();
        assert_eq!(i, 1);
        assert_eq!(
            j.end_attempt(i, Some(70), None, Some("NaN".into()), None, None)
                .unwrap(),
            JobState::Failed
        );
        assert!(j
            .state_reason
            .as_deref()
            .unwrap_or("")
            .contains("numerical failure"));
        assert!(j.begin_attempt("h", Some(12), None, None).is_err());
        assert!(
            j.end_attempt(0, Some(0), None, None, None, None).is_err(),
            "closed attempt"
        );
    }

    #[test]
    fn attempt_cap_and_cancel() {
        let mut j = m();
        j.max_attempts = 2;
        for pid in [1, 2] {
            let i = j.begin_attempt("h", Some(pid), None, None).unwrap();
            j.end_attempt(i, Some(75), None, None, None, None).unwrap();
        }
        assert_eq!(j.state, JobState::Failed);
        assert!(j.begin_attempt("h", Some(3), None, None).is_err());
        let mut j = m();
        let i = j.begin_attempt("h", Some(1), None, None).unwrap();
        j.cancel_requested = true;
        assert_eq!(
            j.end_attempt(i, Some(75), None, None, None, None).unwrap(),
            JobState::Cancelled
        );
        let mut j = m();
        j.restart = 0;
        let i = j.begin_attempt("h", Some(1), None, None).unwrap();
        j.end_attempt(i, Some(75), None, None, None, None).unwrap();
        assert!(!j.auto_resumable());
        assert!(
            j.begin_attempt("h", Some(2), None, None).is_err(),
            "restart 0 runs once"
        );
    }

    #[test]
    fn lost_attempt_is_closed_on_restart() {
        let mut j = m();
        j.begin_attempt("h", Some(1), Some("5".into()), None)
            .unwrap();
        let i = j
            .begin_attempt("h", Some(2), Some("5".into()), Some(1))
            .unwrap();
        assert_eq!(i, 1);
        assert!(j.attempts[0]
            .reason
            .as_deref()
            .unwrap_or("")
            .starts_with("lost"));
    }
}
