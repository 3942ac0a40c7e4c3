//! `spate resume ID`: a checkpointed, failed or cancelled job goes back to the queue.

use std::process::ExitCode;

use clap::Args;
use spate_jobs::{BackendKind, JobState, Store};

use crate::error::CliError;
use crate::slurm;

/// How long `spate resume` waits for a Slurm job that is ending (e.g. COMPLETING) to leave
/// the queue before it resubmits.
const ENDING_WAIT: std::time::Duration = std::time::Duration::from_secs(60);

/// Arguments of `spate resume`.
#[derive(Debug, Args)]
pub struct ResumeArgs {
    /// Job id.
    pub id: String,
}

/// Runs `spate resume`.
pub fn run(store: &Store, a: ResumeArgs) -> Result<ExitCode, CliError> {
    let dir = store.job(&a.id)?;
    let m0 = dir.manifest()?;
    let slurm = m0.backend.kind == BackendKind::Slurm;
    // A Slurm job still pending or running just continues; otherwise it is resubmitted, and
    // the old (finished) Slurm id is dropped so no refresh mistakes its end for this job's.
    // A cancelled job's Slurm job never runs again, and one that is ending (COMPLETING just
    // after its worker exited) is waited for, so the resubmission cannot overlap it.
    let alive = slurm && m0.state != JobState::Cancelled && slurm::job_will_run(&m0);
    if slurm && !alive && !slurm::wait_until_ended(&m0, ENDING_WAIT) {
        return Err(CliError::with_code(75, format!(
            "job {}: its Slurm job {} is still ending after {} s; run `spate resume {}` again once `squeue` no longer lists it",
            a.id,
            m0.backend.job_id.clone().unwrap_or_default(),
            ENDING_WAIT.as_secs(),
            a.id
        )));
    }
    let before = dir.update(|m| {
        let from = m.state;
        match from {
            JobState::Queued => return Ok(from),
            JobState::Running if m.cancel_requested => {
                return Err(spate_jobs::JobsError::NotRunnable {
                    id: m.id.clone(),
                    state: from,
                    why: "it is being cancelled; resume it once it is cancelled".into(),
                })
            }
            _ => {}
        }
        m.transition(JobState::Queued, Some("resumed by the user".into()))?;
        m.cancel_requested = false;
        if slurm && !alive {
            m.backend.job_id = None;
        }
        m.attempts_base = m.attempts.len();
        Ok(from)
    })?;
    if before == JobState::Queued {
        println!("job {} is already queued", a.id);
        return Ok(ExitCode::SUCCESS);
    }
    let m = dir.manifest()?;
    if slurm {
        if alive {
            println!(
                "job {} queued again (Slurm job {} is still in the queue)",
                a.id,
                m.backend.job_id.unwrap_or_default()
            );
        } else {
            let id = slurm::resubmit(store, &dir)?;
            println!("job {} resubmitted to Slurm as job {id}", a.id);
        }
    } else {
        println!("job {} queued again (was {before})", a.id);
    }
    Ok(ExitCode::SUCCESS)
}
