//! `spate resume ID`: a checkpointed, failed or cancelled job goes back to the queue.

use std::process::ExitCode;

use clap::Args;
use spate_jobs::{BackendKind, JobState, Store};

use crate::error::CliError;
use crate::slurm;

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
    let alive = slurm && slurm::job_alive(&m0);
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
