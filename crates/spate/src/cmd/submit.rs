//! `spate submit SCENE.json`: create job folders and queue them (locally or on Slurm).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use spate_jobs::{
    name_from_scene, parse_duration, validate_name, Backend, BackendKind, CheckpointPolicy,
    JobSpec, Store,
};

use crate::error::CliError;
use crate::slurm;
use crate::util::print_json;

/// Backend choice on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// `spate serve` on this machine.
    Local,
    /// Slurm via sbatch.
    Slurm,
}

/// Arguments of `spate submit`.
#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// The scene file (its referenced files must sit in its folder).
    #[arg(value_name = "SCENE.json", required_unless_present = "array")]
    pub scene: Option<PathBuf>,
    /// More scenes: submit them together (on Slurm: one job array, one task per scene).
    #[arg(long, value_name = "SCENE", num_args = 1..)]
    pub array: Vec<PathBuf>,
    /// Job name (default: the scene's file name; array jobs get `-<index>` appended).
    #[arg(long)]
    pub name: Option<String>,
    /// Wall-clock budget of one attempt (`23h30m`, `90m`, `01:30:00`); on Slurm also `--time`.
    #[arg(long, value_name = "DURATION")]
    pub budget: Option<String>,
    /// Interval checkpoints every wall-clock period (`30m`).
    #[arg(long, value_name = "DURATION")]
    pub checkpoint_every: Option<String>,
    /// Interval checkpoints every simulated-time period (seconds of simulated time).
    #[arg(long, value_name = "SIM_SECONDS")]
    pub checkpoint_every_sim: Option<f64>,
    /// Restart mode (SWE-SPHysics i_restartRun): 0 new run once, 1 restart once from the
    /// checkpoint, N>1 checkpoint and continue automatically until the end time.
    #[arg(long, default_value_t = 2)]
    pub restart: u32,
    /// Most attempts before the job is marked failed (counted again from each `spate resume`).
    #[arg(long, default_value_t = 10)]
    pub max_attempts: u32,
    /// Where attempts run.
    #[arg(long, value_enum, default_value_t = BackendArg::Local)]
    pub backend: BackendArg,
    /// Extra sbatch argument, one argv word each (repeat: `--slurm-arg=--partition=long`).
    #[arg(long, value_name = "ARG", allow_hyphen_values = true)]
    pub slurm_arg: Vec<String>,
    /// Slurm warning time: SIGUSR1 this long before the time limit (default 5m, or half the
    /// budget when that is shorter). Must cover one checkpoint write plus margin.
    #[arg(long, value_name = "DURATION")]
    pub grace: Option<String>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `spate submit`.
pub fn run(store: &Store, a: SubmitArgs) -> Result<ExitCode, CliError> {
    let mut scenes: Vec<PathBuf> = a.scene.iter().cloned().collect();
    scenes.extend(a.array.iter().cloned());
    if scenes.is_empty() {
        return Err(CliError::data("no scene given"));
    }
    let budget_s = a.budget.as_deref().map(parse_duration).transpose()?;
    if budget_s == Some(0) {
        return Err(CliError::data("--budget must be longer than 0 s"));
    }
    let every = a
        .checkpoint_every
        .as_deref()
        .map(parse_duration)
        .transpose()?;
    if let Some(x) = a.checkpoint_every_sim {
        if !(x.is_finite() && x > 0.0) {
            return Err(CliError::data(format!(
                "--checkpoint-every-sim must be a positive number, got {x}"
            )));
        }
    }
    if a.max_attempts == 0 {
        return Err(CliError::data("--max-attempts must be at least 1"));
    }
    if let Some(n) = &a.name {
        validate_name(n)?;
    }
    let kind = match a.backend {
        BackendArg::Local => BackendKind::Local,
        BackendArg::Slurm => BackendKind::Slurm,
    };
    if kind == BackendKind::Local && !a.slurm_arg.is_empty() {
        return Err(CliError::data("--slurm-arg needs --backend slurm"));
    }
    let grace_s = match (&a.grace, budget_s) {
        (Some(g), _) => Some(parse_duration(g)?),
        (None, Some(b)) => Some(300.min((b / 2).max(1))),
        (None, None) => Some(300),
    };
    if kind == BackendKind::Slurm {
        slurm::check_sbatch()?;
        // The batch script needs the worker's absolute path: fail before creating any job.
        crate::util::worker_binary()?;
    }
    let array = scenes.len() > 1;
    let mut dirs = Vec::new();
    for (i, scene) in scenes.iter().enumerate() {
        let base = a.name.clone().unwrap_or_else(|| name_from_scene(scene));
        let name = if array && a.name.is_some() {
            format!("{base}-{i}")
        } else {
            base
        };
        let spec = JobSpec {
            name,
            budget_s,
            checkpoint: CheckpointPolicy {
                every_wall_s: every,
                every_sim_s: a.checkpoint_every_sim,
            },
            restart: a.restart,
            max_attempts: a.max_attempts,
            backend: Backend {
                kind,
                job_id: None,
                slurm_args: a.slurm_arg.clone(),
                grace_s: if kind == BackendKind::Slurm {
                    grace_s
                } else {
                    None
                },
                last_seen_state: None,
            },
            scene_source: Some(
                std::fs::canonicalize(scene)
                    .unwrap_or_else(|_| scene.clone())
                    .display()
                    .to_string(),
            ),
        };
        match store.create_job(scene, spec) {
            Ok(d) => dirs.push(d),
            Err(e) => {
                // Leave nothing half-submitted for an array.
                for d in &dirs {
                    let _ = std::fs::remove_dir_all(d.path());
                }
                return Err(e.into());
            }
        }
    }
    let ids: Vec<String> = dirs
        .iter()
        .map(|d| {
            d.path()
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("?")
                .to_string()
        })
        .collect();
    let mut slurm_id = None;
    if kind == BackendKind::Slurm {
        match slurm::submit(store, &dirs, &a.slurm_arg) {
            Ok(id) => slurm_id = Some(id),
            Err(e) => {
                for d in &dirs {
                    let _ = d.update(|m| {
                        m.transition(
                            spate_jobs::JobState::Failed,
                            Some(format!("sbatch failed: {}", e.message)),
                        )
                    });
                }
                return Err(e);
            }
        }
    }
    if a.json {
        print_json(&serde_json::json!({ "ids": ids, "slurm_job_id": slurm_id }))?;
    } else {
        for id in &ids {
            println!("{id}");
        }
        if let Some(s) = slurm_id {
            eprintln!("submitted to Slurm as job {s}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
