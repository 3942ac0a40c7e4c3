//! Spate's job store: job manifests, the job life cycle and the on-disk store shared by the
//! queue CLI (`spate`) and the worker (`spate-worker`).
//!
//! A store (`$SPATE_HOME`, default `./.spate`, created 0700, files 0600) holds one folder per
//! job, `jobs/<id>/`, with `manifest.json`, `scene.json` (a copy, plus every file the scene
//! references), `checkpoints/`, `output/` and `log.jsonl`. Every manifest change is a
//! read-modify-write under the job's exclusive file lock (`.lock`), written atomically (temp
//! file, fsync, rename, fsync of the folder), so concurrent processes lose nothing and a reader
//! never sees half a file.
//!
//! The worker opens its folder directly:
//!
//! ```no_run
//! use spate_jobs::{JobDir, Progress};
//! # fn main() -> Result<(), spate_jobs::JobsError> {
//! let job = JobDir::open("/path/to/.spate/jobs/7")?;
//! let attempt = job.begin_attempt("node1", std::process::id(), None, None)?;
//! job.set_progress(Progress { step: 100, time: 1.5, end_time: 10.0 })?;
//! job.set_latest_checkpoint("ckpt-100.spck", 100, 1.5)?;
//! job.end_attempt(attempt, 75, "budget", Some(100), Some(1.5))?;
//! # Ok(()) }
//! ```

#![warn(missing_docs)]

mod error;
mod manifest;
mod paths;
mod store;
mod time;

pub use error::{JobsError, Result, EX_DATAERR, EX_IOERR, EX_SOFTWARE, EX_TEMPFAIL};
pub use manifest::{
    exit_reason, Attempt, Backend, BackendKind, CheckpointPolicy, CheckpointRef, JobSpec, JobState,
    Manifest, Progress, RunnerClaim, SCHEMA_VERSION,
};
pub use paths::{
    check_scene_paths, check_scene_ref, copy_scene_into, name_from_scene, scene_file_refs,
    validate_name, MAX_NAME_LEN,
};
pub use store::{
    create_private_dir, read_manifest, write_atomic, JobDir, Listed, LockGuard, Store, LOCK, LOG,
    MANIFEST,
};
pub use time::{format_duration, parse_duration, Timestamp};

/// This machine's host name (from `uname`), `"localhost"` if it cannot be read.
pub fn hostname() -> String {
    // SAFETY: utsname is plain data; uname fills it or fails.
    let mut u: libc::utsname = unsafe { std::mem::zeroed() };
    if unsafe { libc::uname(&mut u) } != 0 {
        return "localhost".into();
    }
    let bytes: Vec<u8> = u
        .nodename
        .iter()
        .take_while(|&&c| c != 0)
        .map(|&c| c as u8)
        .collect();
    match String::from_utf8(bytes) {
        Ok(s) if !s.is_empty() => s,
        _ => "localhost".into(),
    }
}

/// The Slurm identity of the current process from its environment: the backend job id
/// (`SLURM_ARRAY_JOB_ID_SLURM_ARRAY_TASK_ID` for array tasks, else `SLURM_JOB_ID`) and
/// `SLURM_RESTART_COUNT` (unset on a batch job's first run). Both `None` outside Slurm. For
/// the worker's [`JobDir::begin_attempt`].
pub fn slurm_env() -> (Option<String>, Option<u32>) {
    let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
    let id = match (var("SLURM_ARRAY_JOB_ID"), var("SLURM_ARRAY_TASK_ID")) {
        (Some(a), Some(t)) => Some(format!("{a}_{t}")),
        _ => var("SLURM_JOB_ID"),
    };
    (id, var("SLURM_RESTART_COUNT").and_then(|s| s.parse().ok()))
}

/// Whether process `pid` exists on this machine (`kill(pid, 0)`; EPERM counts as alive).
pub fn pid_alive(pid: u32) -> bool {
    if pid == 0 || pid > i32::MAX as u32 {
        return false;
    }
    // SAFETY: signal 0 only checks for existence.
    let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
    if r == 0 {
        // A zombie still "exists": treat it as dead.
        return !is_zombie(pid);
    }
    std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

fn is_zombie(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => s
            .rsplit_once(')')
            .map(|(_, rest)| rest.trim_start().starts_with('Z'))
            .unwrap_or(false),
        Err(_) => false,
    }
}
