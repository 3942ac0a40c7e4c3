//! `spate cancel ID`: stop a job for good.
//!
//! A job that is not running is marked `cancelled` at once. A running local job's worker (pid
//! in the manifest) gets SIGTERM: it checkpoints, exits 75, and because the manifest says a
//! cancel was requested the job ends `cancelled` and is never requeued. A Slurm job is
//! `scancel`led (Slurm never requeues a cancelled job with RequeueExit).

use std::process::ExitCode;

use clap::Args;
use spate_jobs::{hostname, BackendKind, JobState, Store};

use crate::error::CliError;
use crate::slurm;
use crate::util::send_signal;

/// Arguments of `spate cancel`.
#[derive(Debug, Args)]
pub struct CancelArgs {
    /// Job id.
    pub id: String,
}

enum Plan {
    Nothing(JobState),
    Done,
    Signal(Option<u32>),
}

/// Runs `spate cancel`.
pub fn run(store: &Store, a: CancelArgs) -> Result<ExitCode, CliError> {
    let dir = store.job(&a.id)?;
    let host = hostname();
    let plan = dir.update(|m| {
        match m.state {
            JobState::Cancelled => return Ok(Plan::Nothing(m.state)),
            JobState::Running => {
                m.cancel_requested = true;
                let pid = match m.open_attempt() {
                    Some(i) if m.attempts[i].host == host => m.attempts[i].pid,
                    _ => None,
                };
                return Ok(Plan::Signal(pid));
            }
            _ => {}
        }
        m.transition(JobState::Cancelled, Some("cancelled by the user".into()))?;
        m.cancel_requested = true;
        Ok(Plan::Done)
    })?;
    let m = dir.manifest()?;
    let slurm_job = (m.backend.kind == BackendKind::Slurm)
        .then(|| m.backend.job_id.clone())
        .flatten();
    if let Some(j) = &slurm_job {
        if !matches!(plan, Plan::Nothing(_)) {
            slurm::scancel(j)?;
        }
    }
    match plan {
        Plan::Nothing(s) => println!("job {} is already {s}", a.id),
        Plan::Done => println!("job {} cancelled", a.id),
        Plan::Signal(_) if slurm_job.is_some() => {
            println!(
                "job {} cancelling: Slurm job {} scancelled; the worker checkpoints and stops",
                a.id,
                slurm_job.unwrap_or_default()
            )
        }
        Plan::Signal(Some(pid)) => match send_signal(pid, libc::SIGTERM) {
            Ok(true) => println!(
                "job {} cancelling: sent SIGTERM to worker pid {pid}; it checkpoints and stops",
                a.id
            ),
            Ok(false) => {
                // The worker is gone: nothing will record the end, do it here.
                dir.update(|m| {
                    if m.state == JobState::Running {
                        m.abandon_attempt("worker not running when cancelled")?;
                    }
                    Ok(())
                })?;
                println!(
                    "job {} cancelled (its worker pid {pid} was not running)",
                    a.id
                );
            }
            Err(e) => {
                return Err(CliError::io(format!(
                    "cannot signal worker pid {pid} of job {}: {e}",
                    a.id
                )))
            }
        },
        Plan::Signal(None) => println!(
            "job {} cancel requested: no worker of it runs on this host yet; its runner stops it",
            a.id
        ),
    }
    Ok(ExitCode::SUCCESS)
}
