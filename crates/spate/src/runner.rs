//! The local runner behind `spate serve`.
//!
//! * Takes `queued` local jobs (oldest id first) up to `--slots`, claims each (`running`,
//!   runner host+pid in the manifest) and runs `spate-worker --job DIR` as a child in its own
//!   process group, stdout+stderr appended to `DIR/worker.log`.
//! * When a worker exits, closes its attempt if the worker did not (crash, signal), and
//!   requeues a job that ended `checkpointed` (exit 75) while it is auto-resumable (restart
//!   mode > 1, under `--max-attempts`, not cancelled). Other exits leave it `done`/`failed`
//!   with the reason.
//! * Forwards cancel requests (`spate cancel` sets one) as SIGTERM to the worker.
//! * On its own SIGTERM/SIGINT: SIGTERM to every worker, waits for all of them (they
//!   checkpoint and exit 75, so their jobs go back to `queued`), then exits 0.
//! * At start: jobs left `running` by a dead runner of this host (runner/worker pid not alive)
//!   are requeued from their checkpoints; a worker still alive from a dead runner is watched
//!   until it exits. One runner per store (`serve.lock`).

use std::collections::HashMap;
use std::fs::OpenOptions;
use std::os::unix::fs::OpenOptionsExt;
use std::os::unix::process::ExitStatusExt;
use std::path::PathBuf;
use std::process::{ExitCode, ExitStatus, Stdio};
use std::time::Duration;

use spate_jobs::{
    hostname, pid_alive, BackendKind, JobDir, JobState, LockGuard, RunnerClaim, Store, Timestamp,
};
use tokio::process::Command;
use tokio::signal::unix::{signal, SignalKind};
use tokio::sync::mpsc;

use crate::error::CliError;
use crate::util::send_signal;

/// Options of the runner.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Workers at once.
    pub slots: usize,
    /// Scan period.
    pub poll: Duration,
    /// Exit when nothing is queued or running.
    pub until_idle: bool,
    /// The worker binary.
    pub worker: PathBuf,
}

struct Exited {
    id: String,
    pid: u32,
    status: std::io::Result<ExitStatus>,
}

struct Running {
    dir: JobDir,
    pid: u32,
    term_sent: bool,
}

fn log(msg: impl AsRef<str>) {
    eprintln!("spate serve [{}]: {}", Timestamp::now(), msg.as_ref());
}

/// Runs the local runner until SIGTERM/SIGINT (or idle with `until_idle`).
pub async fn serve(store: Store, opts: ServeOptions) -> Result<ExitCode, CliError> {
    store.init()?;
    let lock_path = store.root().join("serve.lock");
    let Some(_lock) = LockGuard::try_exclusive(&lock_path)? else {
        return Err(CliError::with_code(
            75,
            format!(
                "another spate serve is running on this store (lock {} is held)",
                lock_path.display()
            ),
        ));
    };
    let host = hostname();
    let me = std::process::id();
    let mut sigterm = signal(SignalKind::terminate())
        .map_err(|e| CliError::io(format!("cannot handle SIGTERM: {e}")))?;
    let mut sigint = signal(SignalKind::interrupt())
        .map_err(|e| CliError::io(format!("cannot handle SIGINT: {e}")))?;
    let (tx, mut rx) = mpsc::unbounded_channel::<Exited>();
    let mut running: HashMap<String, Running> = HashMap::new();
    let mut adopted: HashMap<String, (JobDir, u32)> = HashMap::new();
    recover(&store, &host, &mut adopted);
    log(format!(
        "runner pid {me} on {host}: store {}, {} slot(s), worker {}",
        store.root().display(),
        opts.slots,
        opts.worker.display()
    ));
    let mut tick = tokio::time::interval(opts.poll);
    let shutdown = loop {
        tokio::select! {
            _ = sigterm.recv() => break "SIGTERM",
            _ = sigint.recv() => break "SIGINT",
            Some(ex) = rx.recv() => {
                if let Some(r) = running.remove(&ex.id) {
                    finish(&r.dir, &ex, &host, true);
                }
            }
            _ = tick.tick() => {
                forward_cancels(&mut running);
                watch_adopted(&mut adopted);
                let queued = start_jobs(&store, &opts, &host, me, &mut running, &tx);
                if opts.until_idle && running.is_empty() && adopted.is_empty() && queued == 0 {
                    log("nothing queued or running: exiting (--until-idle)");
                    return Ok(ExitCode::SUCCESS);
                }
            }
        }
    };
    log(format!(
        "{shutdown}: stopping {} worker(s) with SIGTERM and waiting for their checkpoints",
        running.len()
    ));
    for r in running.values_mut() {
        let _ = send_signal(r.pid, libc::SIGTERM);
        r.term_sent = true;
    }
    while !running.is_empty() {
        tokio::select! {
            Some(ex) = rx.recv() => {
                if let Some(r) = running.remove(&ex.id) {
                    finish(&r.dir, &ex, &host, true);
                }
            }
            _ = sigterm.recv() => { for r in running.values() { let _ = send_signal(r.pid, libc::SIGTERM); } }
            _ = sigint.recv() => { for r in running.values() { let _ = send_signal(r.pid, libc::SIGTERM); } }
        }
    }
    log("all workers stopped; exiting");
    Ok(ExitCode::SUCCESS)
}

/// Requeues jobs left `running` by a dead runner of this host; adopts live orphan workers.
fn recover(store: &Store, host: &str, adopted: &mut HashMap<String, (JobDir, u32)>) {
    let Ok(list) = store.list() else { return };
    for l in list {
        let Ok(m) = &l.manifest else { continue };
        if m.backend.kind != BackendKind::Local {
            continue;
        }
        if m.state == JobState::Checkpointed && m.auto_resumable() {
            let _ = l.dir.update(|m| {
                if m.state == JobState::Checkpointed && m.auto_resumable() {
                    m.transition(
                        JobState::Queued,
                        Some("requeued by the runner after a restart".into()),
                    )?;
                }
                Ok(())
            });
            continue;
        }
        if m.state != JobState::Running {
            continue;
        }
        let worker = m
            .open_attempt()
            .map(|i| (m.attempts[i].host.clone(), m.attempts[i].pid));
        let (whost, wpid) = match (&worker, &m.runner) {
            (Some((h, Some(p))), _) => (h.clone(), *p),
            (_, Some(RunnerClaim { host, pid, .. })) => (host.clone(), *pid),
            _ => (host.to_string(), 0),
        };
        if whost != host {
            log(format!(
                "job {}: running on another host ({whost}), left alone",
                l.id
            ));
            continue;
        }
        if worker.is_some() && pid_alive(wpid) {
            log(format!(
                "job {}: worker pid {wpid} of a previous runner still runs; watching it",
                l.id
            ));
            adopted.insert(l.id.clone(), (l.dir.clone(), wpid));
            continue;
        }
        match l.dir.update(|m| {
            if m.state == JobState::Running {
                m.abandon_attempt("its runner died").map(Some)
            } else {
                Ok(None)
            }
        }) {
            Ok(Some(st)) => log(format!(
                "job {}: left running by a dead runner → {st}",
                l.id
            )),
            Ok(None) => {}
            Err(e) => log(format!("job {}: cannot recover: {e}", l.id)),
        }
    }
}

fn watch_adopted(adopted: &mut HashMap<String, (JobDir, u32)>) {
    adopted.retain(|id, (dir, pid)| {
        if pid_alive(*pid) {
            return true;
        }
        let pid = *pid;
        let r = dir.update(|m| {
            if m.state == JobState::Running
                && m.open_attempt().map(|i| m.attempts[i].pid) == Some(Some(pid))
            {
                m.abandon_attempt("worker of a dead runner exited without a record")?;
            } else if m.state == JobState::Checkpointed && m.auto_resumable() {
                m.transition(JobState::Queued, Some("requeued after exit 75".into()))?;
            }
            Ok(m.state)
        });
        match r {
            Ok(st) => log(format!("job {id}: adopted worker {pid} ended → {st}")),
            Err(e) => log(format!("job {id}: {e}")),
        }
        false
    });
}

fn forward_cancels(running: &mut HashMap<String, Running>) {
    for (id, r) in running.iter_mut() {
        if r.term_sent {
            continue;
        }
        if let Ok(m) = r.dir.manifest() {
            if m.cancel_requested {
                log(format!(
                    "job {id}: cancel requested, SIGTERM to worker {}",
                    r.pid
                ));
                let _ = send_signal(r.pid, libc::SIGTERM);
                r.term_sent = true;
            }
        }
    }
}

/// Starts queued jobs into free slots; returns how many local jobs are still queued.
fn start_jobs(
    store: &Store,
    opts: &ServeOptions,
    host: &str,
    me: u32,
    running: &mut HashMap<String, Running>,
    tx: &mpsc::UnboundedSender<Exited>,
) -> usize {
    let Ok(list) = store.list() else { return 0 };
    let mut queued = 0;
    for l in list {
        let Ok(m) = &l.manifest else { continue };
        if m.state != JobState::Queued
            || m.backend.kind != BackendKind::Local
            || running.contains_key(&l.id)
        {
            continue;
        }
        if running.len() >= opts.slots {
            queued += 1;
            continue;
        }
        let claimed = l.dir.update(|m| {
            if m.state != JobState::Queued || m.backend.kind != BackendKind::Local {
                return Ok(false);
            }
            m.transition(
                JobState::Running,
                Some(format!("started by runner {me} on {host}")),
            )?;
            m.runner = Some(RunnerClaim {
                host: host.to_string(),
                pid: me,
                at: Timestamp::now(),
            });
            Ok(true)
        });
        match claimed {
            Ok(true) => {}
            Ok(false) => continue,
            Err(e) => {
                log(format!("job {}: cannot claim: {e}", l.id));
                continue;
            }
        }
        match spawn(&l.dir, &opts.worker, &l.id, tx) {
            Ok(pid) => {
                log(format!("job {}: worker pid {pid} started", l.id));
                // The worker records its attempt too; whoever comes second reuses it (also when
                // the worker already ended it).
                let registered = l.dir.update(|m| {
                    if let Some(last) = m.attempts.last() {
                        if last.host == host && last.pid == Some(pid) {
                            return Ok(Ok(m.attempts.len() - 1));
                        }
                    }
                    Ok(m.begin_attempt(host, Some(pid), None, None))
                });
                if let Err(e) = registered.and_then(|r| r) {
                    log(format!("job {}: {e}; stopping worker {pid}", l.id));
                    let _ = send_signal(pid, libc::SIGTERM);
                }
                running.insert(
                    l.id.clone(),
                    Running {
                        dir: l.dir.clone(),
                        pid,
                        term_sent: false,
                    },
                );
            }
            Err(e) => {
                log(format!("job {}: cannot start the worker: {e}", l.id));
                let _ = l.dir.update(|m| {
                    m.runner = None;
                    m.transition(
                        JobState::Failed,
                        Some(format!("cannot start the worker: {e}")),
                    )
                });
            }
        }
    }
    queued
}

fn spawn(
    dir: &JobDir,
    worker: &PathBuf,
    id: &str,
    tx: &mpsc::UnboundedSender<Exited>,
) -> std::io::Result<u32> {
    let log_path = dir.path().join("worker.log");
    let out = OpenOptions::new()
        .append(true)
        .create(true)
        .mode(0o600)
        .open(&log_path)?;
    let err = out.try_clone()?;
    let mut child = Command::new(worker)
        .arg("--job")
        .arg(dir.path())
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .process_group(0)
        .kill_on_drop(false)
        .spawn()?;
    let pid = child.id().unwrap_or(0);
    let tx = tx.clone();
    let id = id.to_string();
    tokio::spawn(async move {
        let status = child.wait().await;
        let _ = tx.send(Exited { id, pid, status });
    });
    Ok(pid)
}

/// Records the outcome of a worker exit and requeues when the job continues by itself.
fn finish(dir: &JobDir, ex: &Exited, host: &str, requeue: bool) {
    let (code, sig) = match &ex.status {
        Ok(s) => (s.code(), s.signal()),
        Err(_) => (None, None),
    };
    let id = &ex.id;
    let pid = ex.pid;
    let r = dir.update(|m| {
        let idx = m
            .attempts
            .iter()
            .rposition(|a| a.pid == Some(pid) && a.host == host);
        match idx {
            Some(i) if m.attempts[i].is_open() => {
                m.end_attempt(
                    i,
                    code,
                    sig,
                    Some("recorded by the runner".into()),
                    None,
                    None,
                )?;
            }
            Some(_) => {}
            None if m.state == JobState::Running => {
                // The worker never started an attempt record (died at once).
                m.runner = None;
                let why = match (code, sig) {
                    (Some(c), _) => spate_jobs::exit_reason(c),
                    (None, Some(s)) => format!("killed by signal {s}"),
                    _ => "exit status unknown".into(),
                };
                let to = if m.cancel_requested {
                    JobState::Cancelled
                } else {
                    JobState::Failed
                };
                m.transition(
                    to,
                    Some(format!("worker ended before recording an attempt: {why}")),
                )?;
            }
            None => {}
        }
        if m.state == JobState::Running && m.open_attempt().is_none() {
            m.runner = None;
            m.transition(
                JobState::Failed,
                Some("worker exited but the job is still running".into()),
            )?;
        }
        if requeue && m.state == JobState::Checkpointed && m.auto_resumable() {
            let n = m.counted_attempts();
            m.transition(
                JobState::Queued,
                Some(format!(
                    "requeued after exit 75 (attempt {n} of at most {})",
                    m.max_attempts
                )),
            )?;
        }
        Ok(m.state)
    });
    match r {
        Ok(st) => log(format!(
            "job {id}: worker {pid} exited ({}) → {st}",
            match (code, sig) {
                (Some(c), _) => format!("code {c}"),
                (None, Some(s)) => format!("signal {s}"),
                _ => "unknown".into(),
            }
        )),
        Err(e) => log(format!(
            "job {id}: cannot record the exit of worker {pid}: {e}"
        )),
    }
}
