//! `spate show ID`: everything about one job.

use std::process::ExitCode;

use clap::Args;
use spate_jobs::{format_duration, Store};

use crate::error::CliError;
use crate::slurm;
use crate::util::{last_particle_counts, print_json, print_table, progress_pct, short_f, sim_time};

/// Arguments of `spate show`.
#[derive(Debug, Args)]
pub struct ShowArgs {
    /// Job id.
    pub id: String,
    /// Print the whole manifest as JSON.
    #[arg(long)]
    pub json: bool,
    /// Do not ask Slurm for the job's state.
    #[arg(long)]
    pub no_refresh: bool,
}

/// Runs `spate show`.
pub fn run(store: &Store, a: ShowArgs) -> Result<ExitCode, CliError> {
    let dir = store.job(&a.id)?;
    let mut m = dir.manifest()?;
    if !a.no_refresh {
        if let Some(r) = slurm::refresh_one(&dir, &m) {
            m = r;
        }
    }
    if a.json {
        let mut v = serde_json::to_value(&m).map_err(|e| CliError::io(e.to_string()))?;
        if let Some(o) = v.as_object_mut() {
            o.insert(
                "dir".into(),
                serde_json::json!(dir.path().display().to_string()),
            );
        }
        print_json(&v)?;
        return Ok(ExitCode::SUCCESS);
    }
    let opt = |o: Option<String>| o.unwrap_or_else(|| "-".into());
    println!("job        {}  ({})", m.id, m.name);
    println!(
        "state      {}{}",
        m.state,
        m.state_reason
            .as_ref()
            .map(|r| format!(" — {r}"))
            .unwrap_or_default()
    );
    println!("folder     {}", dir.path().display());
    println!(
        "scene      {} (from {})",
        m.scene_file,
        opt(m.scene_source.clone())
    );
    println!(
        "progress   {}  sim time {}  step {}",
        progress_pct(&m),
        sim_time(&m),
        opt(m.progress.map(|p| p.step.to_string()))
    );
    if let Some(c) = last_particle_counts(&dir.log_path()) {
        println!("particles  {}", c.describe());
    }
    println!("budget     {}", opt(m.budget_s.map(format_duration)));
    println!(
        "checkpoint every {} wall / {} sim; latest {}",
        opt(m.checkpoint.every_wall_s.map(format_duration)),
        opt(m
            .checkpoint
            .every_sim_s
            .map(|s| format!("{} s", short_f(s)))),
        opt(m.latest_checkpoint.as_ref().map(|c| format!(
            "{} (step {}, t={}, {})",
            c.file,
            c.step,
            short_f(c.time),
            c.at
        )))
    );
    println!(
        "restart    {}   attempts {}/{} (max)",
        m.restart,
        m.counted_attempts(),
        m.max_attempts
    );
    println!(
        "backend    {}{}{}",
        m.backend.kind,
        m.backend
            .job_id
            .as_ref()
            .map(|j| format!(" job {j}"))
            .unwrap_or_default(),
        m.backend
            .last_seen_state
            .as_ref()
            .map(|s| format!(" ({s})"))
            .unwrap_or_default()
    );
    if !m.backend.slurm_args.is_empty() {
        println!("sbatch     {:?}", m.backend.slurm_args);
    }
    if m.cancel_requested {
        println!("cancel     requested");
    }
    println!("created    {}   updated {}", m.created, m.updated);
    if !m.attempts.is_empty() {
        println!();
        let mut rows = vec![[
            "#",
            "START",
            "END",
            "HOST",
            "PID",
            "BACKEND ID",
            "RESTART",
            "EXIT",
            "STEPS",
            "SIM TIME",
            "REASON",
        ]
        .map(String::from)
        .to_vec()];
        for (i, at) in m.attempts.iter().enumerate() {
            rows.push(vec![
                (i + 1).to_string(),
                at.start.to_string(),
                opt(at.end.map(|e| e.to_string())),
                at.host.clone(),
                opt(at.pid.map(|p| p.to_string())),
                opt(at.backend_job_id.clone()),
                opt(at.slurm_restart_count.map(|p| p.to_string())),
                match (at.exit_code, at.signal) {
                    (Some(c), _) => c.to_string(),
                    (None, Some(s)) => format!("sig {s}"),
                    _ => "-".into(),
                },
                opt(at.steps.map(|s| s.to_string())),
                opt(at.sim_time.map(short_f)),
                opt(at.reason.clone()),
            ]);
        }
        print_table(&rows);
    }
    Ok(ExitCode::SUCCESS)
}
