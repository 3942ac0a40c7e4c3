//! The Slurm backend: render the batch script, `sbatch` it, follow it with `squeue`/`sacct`,
//! `scancel` it, resubmit it.
//!
//! Nothing from a manifest is put into shell text: the script template only receives numbers,
//! the job folder and worker path go through the environment, and every sbatch option
//! (ours and the user's `--slurm-arg`s) is one argv word of `sbatch`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use spate_jobs::{
    create_private_dir, write_atomic, BackendKind, JobDir, JobState, Listed, Manifest, Store,
};

use crate::error::CliError;
use crate::util::worker_binary;

/// The default template (deploy/slurm/spate-job.sbatch.tmpl), compiled in.
pub const TEMPLATE: &str = include_str!("../../../deploy/slurm/spate-job.sbatch.tmpl");

/// Errors unless `sbatch` can be run.
pub fn check_sbatch() -> Result<(), CliError> {
    match Command::new("sbatch").arg("--version").output() {
        Ok(o) if o.status.success() => Ok(()),
        Ok(o) => Err(CliError::io(format!(
            "sbatch --version failed: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ))),
        Err(e) => Err(CliError::io(format!(
            "--backend slurm needs sbatch on $PATH: {e}"
        ))),
    }
}

/// Slurm `--time` for a budget in seconds: `D-HH:MM:SS`, rounded up to whole minutes (Slurm's
/// granularity).
pub fn slurm_time(budget_s: u64) -> String {
    let mins = budget_s.div_ceil(60).max(1);
    let (d, h, m) = (mins / 1440, (mins / 60) % 24, mins % 60);
    format!("{d}-{h:02}:{m:02}:00")
}

/// Renders the batch script: `{{TIME}}` and `{{GRACE}}` replaced; without a budget the
/// `--time` line is turned into a comment (the partition's default limit applies).
pub fn render(template: &str, budget_s: Option<u64>, grace_s: u64) -> String {
    let mut out = String::new();
    for line in template.lines() {
        let l = if line.contains("{{TIME}}") {
            match budget_s {
                Some(b) => line.replace("{{TIME}}", &slurm_time(b)),
                None => "# (no --budget: the partition's default time limit applies)".to_string(),
            }
        } else {
            line.to_string()
        };
        out.push_str(&l.replace("{{GRACE}}", &grace_s.to_string()));
        out.push('\n');
    }
    out
}

fn template() -> Result<String, CliError> {
    match std::env::var_os("SPATE_SLURM_TEMPLATE") {
        Some(p) if !p.is_empty() => std::fs::read_to_string(&p).map_err(|e| {
            CliError::io(format!(
                "cannot read $SPATE_SLURM_TEMPLATE {}: {e}",
                Path::new(&p).display()
            ))
        }),
        _ => Ok(TEMPLATE.to_string()),
    }
}

fn abs(p: &Path) -> Result<PathBuf, CliError> {
    std::fs::canonicalize(p)
        .map_err(|e| CliError::io(format!("cannot resolve {}: {e}", p.display())))
}

/// Submits job folders: one job, or a job array with one task per folder. Records the Slurm
/// job id (`A` or `A_i`) in each manifest and returns the Slurm job id.
pub fn submit(store: &Store, dirs: &[JobDir], user_args: &[String]) -> Result<String, CliError> {
    let first = dirs
        .first()
        .ok_or_else(|| CliError::data("nothing to submit"))?;
    let m = first.manifest()?;
    let worker = worker_binary()?;
    let worker = abs(&worker)?;
    let script = render(&template()?, m.budget_s, m.backend.grace_s.unwrap_or(300));
    let mut cmd = Command::new("sbatch");
    cmd.arg("--parsable")
        .env("SPATE_WORKER", &worker)
        .env("SPATE_HOME", abs(store.root())?);
    let script_path;
    if dirs.len() == 1 {
        let d = abs(first.path())?;
        script_path = d.join("spate-job.sbatch");
        cmd.arg(format!("--job-name={}", m.name))
            .arg(format!("--chdir={}", d.display()))
            .arg(format!("--output={}", d.join("slurm-%j.out").display()))
            .env("SPATE_JOB_DIR", &d)
            .env_remove("SPATE_ARRAY_LIST");
    } else {
        let ids: Vec<String> = dirs
            .iter()
            .map(|d| {
                d.path()
                    .file_name()
                    .map(|n| n.to_string_lossy().to_string())
                    .unwrap_or_default()
            })
            .collect();
        let adir =
            abs(store.root())?
                .join("arrays")
                .join(format!("{}-{}", ids[0], ids[ids.len() - 1]));
        create_private_dir(&adir)?;
        let mut list = String::new();
        for d in dirs {
            let p = abs(d.path())?;
            let s = p.to_str().ok_or_else(|| {
                CliError::data(format!("job folder {} is not UTF-8", p.display()))
            })?;
            if s.contains('\n') {
                return Err(CliError::data(format!(
                    "job folder {s:?} contains a newline"
                )));
            }
            list.push_str(s);
            list.push('\n');
        }
        let list_path = adir.join("jobs.list");
        write_atomic(&list_path, list.as_bytes())?;
        script_path = adir.join("spate-job.sbatch");
        cmd.arg(format!("--job-name={}", m.name))
            .arg(format!("--array=0-{}", dirs.len() - 1))
            .arg(format!("--chdir={}", adir.display()))
            .arg(format!(
                "--output={}",
                adir.join("slurm-%A_%a.out").display()
            ))
            .env("SPATE_ARRAY_LIST", &list_path)
            .env_remove("SPATE_JOB_DIR");
    }
    write_atomic(&script_path, script.as_bytes())?;
    cmd.args(user_args).arg(&script_path);
    let out = cmd
        .output()
        .map_err(|e| CliError::io(format!("cannot run sbatch: {e}")))?;
    if !out.status.success() {
        return Err(CliError::io(format!(
            "sbatch failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let job_id = stdout
        .trim()
        .split(';')
        .next()
        .filter(|s| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit()))
        .ok_or_else(|| CliError::io(format!("sbatch printed no job id: {stdout:?}")))?
        .to_string();
    for (i, d) in dirs.iter().enumerate() {
        let jid = if dirs.len() == 1 {
            job_id.clone()
        } else {
            format!("{job_id}_{i}")
        };
        d.update(|m| {
            m.backend.job_id = Some(jid);
            m.backend.last_seen_state = Some("PENDING (submitted)".into());
            Ok(())
        })?;
    }
    Ok(job_id)
}

/// Resubmits one (queued) job as a new single Slurm job.
pub fn resubmit(store: &Store, dir: &JobDir) -> Result<String, CliError> {
    let m = dir.manifest()?;
    check_sbatch()?;
    submit(store, std::slice::from_ref(dir), &m.backend.slurm_args)
}

/// `scancel JOB`.
pub fn scancel(job_id: &str) -> Result<(), CliError> {
    let out = Command::new("scancel")
        .arg(job_id)
        .output()
        .map_err(|e| CliError::io(format!("cannot run scancel: {e}")))?;
    if !out.status.success() {
        return Err(CliError::io(format!(
            "scancel {job_id} failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(())
}

/// Slurm's view of jobs: id → (state, reason), from `squeue` (recent jobs of all states),
/// then `sacct` for ids squeue no longer knows. `None` when Slurm cannot be asked.
fn query(ids: &[String]) -> Option<HashMap<String, (String, String)>> {
    let out = Command::new("squeue")
        .args(["-h", "-t", "all", "-o", "%i|%T|%r"])
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let mut map = HashMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let mut f = line.split('|');
        if let (Some(i), Some(s), Some(r)) = (f.next(), f.next(), f.next()) {
            map.insert(
                i.trim().to_string(),
                (s.trim().to_string(), r.trim().to_string()),
            );
        }
    }
    // Array tasks still pending together show as `A_[0-3]`.
    let pending_arrays: Vec<(String, (String, String))> = map
        .iter()
        .filter(|(k, _)| k.contains("_["))
        .map(|(k, v)| (k.split('_').next().unwrap_or("").to_string(), v.clone()))
        .collect();
    for id in ids {
        if map.contains_key(id) {
            continue;
        }
        if let Some((a, _)) = id.split_once('_') {
            if let Some((_, v)) = pending_arrays.iter().find(|(p, _)| p == a) {
                map.insert(id.clone(), v.clone());
            }
        }
    }
    let missing: Vec<&String> = ids.iter().filter(|i| !map.contains_key(*i)).collect();
    if !missing.is_empty() {
        let list = missing
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join(",");
        if let Ok(o) = Command::new("sacct")
            .args(["-n", "-P", "-X", "-o", "JobID,State", "-j", &list])
            .output()
        {
            if o.status.success() {
                for line in String::from_utf8_lossy(&o.stdout).lines() {
                    if let Some((i, s)) = line.split_once('|') {
                        let s = s.split_whitespace().next().unwrap_or("").to_string();
                        map.entry(i.to_string()).or_insert((s, String::new()));
                    }
                }
            }
        }
    }
    Some(map)
}

/// Whether Slurm still has the job pending or running.
pub fn job_alive(m: &Manifest) -> bool {
    let Some(id) = &m.backend.job_id else {
        return false;
    };
    match query(std::slice::from_ref(id)).and_then(|q| q.get(id).cloned()) {
        Some((s, _)) => is_active(&s),
        None => false,
    }
}

/// Whether Slurm still has the job and it will run (again): pending, running, requeued or
/// suspended, not one that is ending (completing, being signalled, staging out), which will
/// never run the worker again.
pub fn job_will_run(m: &Manifest) -> bool {
    let Some(id) = &m.backend.job_id else {
        return false;
    };
    match query(std::slice::from_ref(id)).and_then(|q| q.get(id).cloned()) {
        Some((s, _)) => is_active(&s) && !is_ending(&s),
        None => false,
    }
}

/// Waits (polling every half second, at most `timeout`) until Slurm no longer lists the job
/// as active; returns whether it did. A job the user cancelled lingers as COMPLETING for a
/// moment after its worker exits: a resubmission must wait for it, or two workers could
/// overlap on the same run folder.
pub fn wait_until_ended(m: &Manifest, timeout: std::time::Duration) -> bool {
    let t0 = std::time::Instant::now();
    loop {
        if !job_alive(m) {
            return true;
        }
        if t0.elapsed() >= timeout {
            return false;
        }
        std::thread::sleep(std::time::Duration::from_millis(500));
    }
}

fn is_ending(state: &str) -> bool {
    matches!(state, "COMPLETING" | "SIGNALING" | "STAGE_OUT")
}

fn is_active(state: &str) -> bool {
    matches!(
        state,
        "PENDING"
            | "RUNNING"
            | "REQUEUED"
            | "REQUEUE_FED"
            | "REQUEUE_HOLD"
            | "CONFIGURING"
            | "COMPLETING"
            | "SUSPENDED"
            | "RESIZING"
            | "SIGNALING"
            | "STAGE_OUT"
    )
}

/// Brings one Slurm job's manifest in line with what Slurm says; returns the new manifest
/// when it changed. Errors (read-only store, no Slurm) are ignored: this is best effort.
fn apply(store: Option<&Store>, dir: &JobDir, slurm_state: &str, reason: &str) -> Option<Manifest> {
    let seen = if reason.is_empty() || reason == "None" {
        slurm_state.to_string()
    } else {
        format!("{slurm_state} ({reason})")
    };
    let decide = |m: &mut Manifest| -> spate_jobs::Result<(bool, Option<String>)> {
        let mut resubmit = false;
        let mut cancel: Option<String> = None;
        m.backend.last_seen_state = Some(seen.clone());
        let active = is_active(slurm_state);
        if m.state.is_terminal() {
            if active && m.state != JobState::Done {
                // e.g. requeued by RequeueExit after the attempt cap: stop it.
                cancel = m.backend.job_id.clone();
            }
        } else if slurm_state.starts_with("CANCELLED") {
            m.cancel_requested = true;
            if m.state == JobState::Running {
                m.abandon_attempt("scancelled (Slurm state CANCELLED)")?;
            } else {
                m.transition(
                    JobState::Cancelled,
                    Some("scancelled (Slurm state CANCELLED)".into()),
                )?;
            }
        } else if !active {
            match m.state {
                JobState::Running if m.open_attempt().is_some() => {
                    let st = m.abandon_attempt(&format!(
                        "Slurm job ended {slurm_state} without a worker record"
                    ))?;
                    resubmit = st == JobState::Queued;
                }
                JobState::Checkpointed if m.auto_resumable() => {
                    m.transition(
                        JobState::Queued,
                        Some(format!(
                            "resubmitted: Slurm did not requeue it ({slurm_state})"
                        )),
                    )?;
                    resubmit = true;
                }
                JobState::Queued => {
                    // Slurm finished the job before any worker recorded an attempt.
                    m.transition(
                        JobState::Failed,
                        Some(format!(
                            "Slurm job ended {slurm_state} before the worker started (see slurm-*.out in the job folder)"
                        )),
                    )?;
                }
                _ => {}
            }
        }
        Ok((resubmit, cancel))
    };
    // Decide on a copy first: write (under the lock, deciding again) only if something changes,
    // so `spate list` does not touch every manifest.
    let current = dir.manifest().ok()?;
    let mut probe = current.clone();
    let (mut resubmit, mut cancel) = decide(&mut probe).ok()?;
    let mut changed = false;
    if probe != current {
        match dir.update(|m| decide(m)) {
            Ok((r, c)) => {
                resubmit = r;
                cancel = c;
                changed = true;
            }
            Err(_) => return None,
        }
    }
    if let Some(c) = cancel {
        let _ = scancel(&c);
    }
    if resubmit {
        if let Some(s) = store {
            if let Err(e) = submit(
                s,
                std::slice::from_ref(dir),
                &dir.manifest().ok()?.backend.slurm_args,
            ) {
                eprintln!(
                    "spate: warning: cannot resubmit {}: {}",
                    dir.path().display(),
                    e.message
                );
            }
        }
    }
    if changed || resubmit {
        dir.manifest().ok()
    } else {
        None
    }
}

fn store_of(dir: &JobDir) -> Option<Store> {
    // <root>/jobs/<id>
    dir.path().parent()?.parent().map(Store::at)
}

/// Refreshes one job from Slurm (see [`refresh`]); the updated manifest when it changed.
pub fn refresh_one(dir: &JobDir, m: &Manifest) -> Option<Manifest> {
    if m.backend.kind != BackendKind::Slurm {
        return None;
    }
    let id = m.backend.job_id.clone()?;
    let q = query(std::slice::from_ref(&id))?;
    let (s, r) = q.get(&id)?;
    apply(store_of(dir).as_ref(), dir, s, r)
}

/// Refreshes every Slurm job of a listing from `squeue`/`sacct` (when those exist): a job
/// Slurm cancelled becomes `cancelled`; a job Slurm finished while the manifest still says
/// running is closed (and resubmitted if it may continue); a checkpointed job Slurm did not
/// requeue is resubmitted; a job requeued past its cap is scancelled.
pub fn refresh(store: &Store, listed: &mut [Listed]) {
    let ids: Vec<String> = listed
        .iter()
        .filter_map(|l| l.manifest.as_ref().ok())
        .filter(|m| m.backend.kind == BackendKind::Slurm && m.state != JobState::Done)
        .filter_map(|m| m.backend.job_id.clone())
        .collect();
    if ids.is_empty() {
        return;
    }
    let Some(q) = query(&ids) else { return };
    for l in listed.iter_mut() {
        let Ok(m) = &l.manifest else { continue };
        if m.backend.kind != BackendKind::Slurm || m.state == JobState::Done {
            continue;
        }
        let Some(id) = &m.backend.job_id else {
            continue;
        };
        if let Some((s, r)) = q.get(id) {
            if let Some(nm) = apply(Some(store), &l.dir, s, r) {
                l.manifest = Ok(nm);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_and_render() {
        assert_eq!(slurm_time(60), "0-00:01:00");
        assert_eq!(slurm_time(61), "0-00:02:00");
        assert_eq!(slurm_time(84600), "0-23:30:00");
        assert_eq!(slurm_time(2 * 86400 + 3600), "2-01:00:00");
        let s = render(TEMPLATE, Some(3600), 300);
        assert!(s.contains("#SBATCH --time=0-01:00:00"));
        assert!(s.contains("#SBATCH --signal=B:USR1@300"));
        assert!(s.contains("#SBATCH --requeue") && s.contains("#SBATCH --open-mode=append"));
        assert!(s.contains("exec \"$SPATE_WORKER\" --job \"$SPATE_JOB_DIR\""));
        assert!(!s.contains("{{"));
        let s = render(TEMPLATE, None, 120);
        assert!(!s.contains("--time="));
    }
}
