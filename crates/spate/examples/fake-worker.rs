//! A stand-in for `spate-worker` used by the CLI, runner and Slurm tests: it honours the worker
//! contract of docs/CONTRACTS.md with a trivial deterministic "simulation".
//!
//! `fake-worker --job DIR` reads `DIR/scene.json`:
//! `{"fake": {"steps": 200, "step_ms": 20, "dt": 0.01, "fail_at_step": null, "fail_code": 70}}`
//! and runs `steps` steps of `step_ms` each, mixing the step numbers into a 64-bit state. It
//! records its attempt in the manifest (host, pid, SLURM_JOB_ID, SLURM_RESTART_COUNT), writes
//! `log.jsonl` events (start, progress, checkpoint, end), checkpoints to
//! `checkpoints/ckpt-<step>.json` on SIGTERM/SIGINT/SIGUSR1, at the end of its budget and every
//! `checkpoint.every_wall_s`, and exits 75; it resumes from the newest checkpoint. At the end it
//! writes `output/result.json` (the final state, identical however often it was interrupted)
//! and exits 0. `fail_at_step` makes it exit `fail_code` there.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use spate_jobs::{hostname, write_atomic, JobDir, Progress, Timestamp};

fn log(job: &JobDir, v: serde_json::Value) {
    let mut v = v;
    if let Some(o) = v.as_object_mut() {
        o.insert("ts".into(), serde_json::json!(Timestamp::now().to_string()));
    }
    let _ = job.append_log(&v);
}

fn mix(acc: u64, step: u64) -> u64 {
    (acc ^ step)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .rotate_left(17)
        .wrapping_add(step)
}

fn latest_checkpoint(dir: &Path) -> Option<(u64, u64, String)> {
    let mut best: Option<(u64, u64, String)> = None;
    for e in std::fs::read_dir(dir).ok()?.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if !(name.starts_with("ckpt-") && name.ends_with(".json")) {
            continue;
        }
        let Ok(text) = std::fs::read_to_string(e.path()) else {
            continue;
        };
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
            continue;
        };
        let (Some(s), Some(a)) = (v["step"].as_u64(), v["acc"].as_u64()) else {
            continue;
        };
        if best.as_ref().map_or(true, |b| s > b.0) {
            best = Some((s, a, name));
        }
    }
    best
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(dir) = args
        .iter()
        .position(|a| a == "--job")
        .and_then(|i| args.get(i + 1))
    else {
        eprintln!("usage: fake-worker --job DIR");
        std::process::exit(65);
    };
    let job = match JobDir::open(dir) {
        Ok(j) => j,
        Err(e) => {
            eprintln!("fake-worker: {e}");
            std::process::exit(e.exit_code());
        }
    };
    let sig = Arc::new(AtomicUsize::new(0));
    for s in [
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGUSR1,
    ] {
        if signal_hook::flag::register_usize(s, Arc::clone(&sig), s as usize).is_err() {
            std::process::exit(70);
        }
    }
    let manifest = match job.manifest() {
        Ok(m) => m,
        Err(e) => {
            eprintln!("fake-worker: {e}");
            std::process::exit(e.exit_code());
        }
    };
    let scene: serde_json::Value =
        match std::fs::read_to_string(job.scene_path()).map(|t| serde_json::from_str(&t)) {
            Ok(Ok(v)) => v,
            _ => {
                eprintln!("fake-worker: cannot read the scene");
                std::process::exit(65);
            }
        };
    let f = &scene["fake"];
    let steps = f["steps"].as_u64().unwrap_or(100);
    let step_ms = f["step_ms"].as_u64().unwrap_or(10);
    let dt = f["dt"].as_f64().unwrap_or(0.01);
    let fail_at = f["fail_at_step"].as_u64();
    let fail_code = f["fail_code"].as_i64().unwrap_or(70) as i32;
    let (backend_id, restart_count) = spate_jobs::slurm_env();
    let attempt =
        match job.begin_attempt(&hostname(), std::process::id(), backend_id, restart_count) {
            Ok(i) => i,
            Err(e) => {
                eprintln!("fake-worker: not starting: {e}");
                std::process::exit(65);
            }
        };
    let ckdir = job.checkpoints_dir();
    let (mut step, mut acc, from) = match latest_checkpoint(&ckdir) {
        Some((s, a, n)) => (s, a, Some(n)),
        None => (0, 0, None),
    };
    log(
        &job,
        serde_json::json!({"event": "start", "attempt": attempt + 1, "resumed_from": from, "step": step}),
    );
    eprintln!(
        "fake-worker: attempt {} from step {step} of {steps}",
        attempt + 1
    );
    let t0 = Instant::now();
    let budget = manifest
        .budget_s
        .map(|b| Duration::from_secs(b).saturating_sub(Duration::from_millis(1500)));
    let every = manifest.checkpoint.every_wall_s.map(Duration::from_secs);
    let mut last_ck = Instant::now();
    let mut last_progress = Instant::now() - Duration::from_secs(1);
    let end_time = steps as f64 * dt;
    let checkpoint = |step: u64, acc: u64| {
        let name = format!("ckpt-{step}.json");
        let body = serde_json::json!({"step": step, "acc": acc}).to_string();
        if let Err(e) = write_atomic(&ckdir.join(&name), body.as_bytes()) {
            eprintln!("fake-worker: {e}");
            std::process::exit(74);
        }
        let _ = job.set_latest_checkpoint(&name, step, step as f64 * dt);
        log(
            &job,
            serde_json::json!({"event": "checkpoint", "file": name, "step": step}),
        );
    };
    let stop = |code: i32, reason: &str, step: u64| {
        let _ = job.set_progress(Progress {
            step,
            time: step as f64 * dt,
            end_time,
        });
        log(
            &job,
            serde_json::json!({"event": "end", "reason": reason, "exit_code": code, "step": step}),
        );
        if let Err(e) = job.end_attempt(attempt, code, reason, Some(step), Some(step as f64 * dt)) {
            eprintln!("fake-worker: {e}");
        }
        eprintln!("fake-worker: exit {code} ({reason}) at step {step}");
        std::process::exit(code);
    };
    while step < steps {
        let s = sig.load(Ordering::SeqCst);
        if s != 0 {
            checkpoint(step, acc);
            stop(75, &format!("signal {s}"), step);
        }
        if budget.is_some_and(|b| t0.elapsed() >= b) {
            checkpoint(step, acc);
            stop(75, "budget", step);
        }
        if every.is_some_and(|e| last_ck.elapsed() >= e) {
            checkpoint(step, acc);
            last_ck = Instant::now();
        }
        if fail_at == Some(step) {
            stop(fail_code, "injected failure", step);
        }
        std::thread::sleep(Duration::from_millis(step_ms));
        acc = mix(acc, step);
        step += 1;
        if last_progress.elapsed() >= Duration::from_millis(200) {
            last_progress = Instant::now();
            let time = step as f64 * dt;
            let _ = job.set_progress(Progress {
                step,
                time,
                end_time,
            });
            log(
                &job,
                serde_json::json!({"event": "progress", "step": step, "time": time, "end_time": end_time, "dt": dt,
                    "particles": 1, "mass": 1.0, "rate": 1000.0 / step_ms.max(1) as f64,
                    "eta_s": (steps - step) as f64 * step_ms as f64 / 1000.0, "budget_left_s": null}),
            );
        }
    }
    let out = job.output_dir().join("result.json");
    if let Err(e) = write_atomic(
        &out,
        serde_json::json!({"steps": step, "acc": acc})
            .to_string()
            .as_bytes(),
    ) {
        eprintln!("fake-worker: {e}");
        std::process::exit(74);
    }
    stop(0, "end time reached", step);
}
