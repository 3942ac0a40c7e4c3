//! `spate list`: a table (or JSON) of the jobs in the store.

use std::process::ExitCode;

use clap::Args;
use spate_jobs::{JobState, Manifest, Store};

use crate::error::CliError;
use crate::slurm;
use crate::util::{ago, print_json, print_table, progress_pct, progress_value, sim_time};

/// Arguments of `spate list`.
#[derive(Debug, Args)]
pub struct ListArgs {
    /// Only jobs in these states (repeat or comma-separate: `--state running,queued`).
    #[arg(long, value_delimiter = ',')]
    pub state: Vec<String>,
    /// Print a JSON array of objects (id, name, state, progress, ...).
    #[arg(long)]
    pub json: bool,
    /// Do not ask Slurm (squeue/sacct) for the state of Slurm jobs.
    #[arg(long)]
    pub no_refresh: bool,
}

/// The JSON summary of one job used by `list --json`.
pub fn summary(m: &Manifest) -> serde_json::Value {
    serde_json::json!({
        "id": m.id,
        "name": m.name,
        "state": m.state,
        "state_reason": m.state_reason,
        "progress": progress_value(m),
        "step": m.progress.map(|p| p.step),
        "time": m.progress.map(|p| p.time),
        "end_time": m.progress.map(|p| p.end_time),
        "attempts": m.attempts.len(),
        "max_attempts": m.max_attempts,
        "backend": m.backend.kind,
        "backend_job_id": m.backend.job_id,
        "updated": m.updated,
    })
}

/// Runs `spate list`.
pub fn run(store: &Store, a: ListArgs) -> Result<ExitCode, CliError> {
    let mut states = Vec::new();
    for s in &a.state {
        let st = JobState::parse(s.trim()).ok_or_else(|| {
            CliError::data(format!(
                "unknown state {s:?}; states are: {}",
                JobState::ALL.map(|s| s.as_str()).join(", ")
            ))
        })?;
        states.push(st);
    }
    let mut listed = store.list()?;
    if !a.no_refresh {
        slurm::refresh(store, &mut listed);
    }
    let mut rows = vec![[
        "ID", "NAME", "STATE", "PROGRESS", "SIM TIME", "ATTEMPTS", "UPDATED",
    ]
    .map(String::from)
    .to_vec()];
    let mut json = Vec::new();
    let mut damaged = 0;
    for l in &listed {
        match &l.manifest {
            Ok(m) => {
                if !states.is_empty() && !states.contains(&m.state) {
                    continue;
                }
                json.push(summary(m));
                rows.push(vec![
                    m.id.clone(),
                    m.name.clone(),
                    m.state.to_string(),
                    progress_pct(m),
                    sim_time(m),
                    format!("{}/{}", m.counted_attempts(), m.max_attempts),
                    ago(m.updated),
                ]);
            }
            Err(e) => {
                damaged += 1;
                eprintln!("spate: warning: job {}: {e}", l.id);
                if states.is_empty() {
                    json.push(serde_json::json!({
                        "id": l.id, "name": null, "state": "damaged", "progress": null, "error": e.to_string(),
                    }));
                    rows.push(vec![
                        l.id.clone(),
                        "?".into(),
                        "DAMAGED".into(),
                        "-".into(),
                        "-".into(),
                        "-".into(),
                        "-".into(),
                    ]);
                }
            }
        }
    }
    if a.json {
        print_json(&serde_json::Value::Array(json))?;
    } else if rows.len() == 1 && damaged == 0 {
        println!("no jobs in {}", store.root().display());
    } else {
        print_table(&rows);
    }
    Ok(ExitCode::SUCCESS)
}
