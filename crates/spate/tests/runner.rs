//! End-to-end tests of the local runner (`spate serve`) with real worker processes (the fake
//! worker of examples/fake-worker.rs, which honours the exit-code and signal contract).

use crate::common;

use std::time::Duration;

use common::{expected_acc, kill, wait_child, Env};
use spate_jobs::JobState;

fn worker_pid(m: &spate_jobs::Manifest) -> Option<u32> {
    m.open_attempt().and_then(|i| m.attempts[i].pid)
}

#[test]
fn preempted_worker_is_resumed_and_bit_identical() {
    let e = Env::new();
    let steps = 120;
    let sc = e.scene("preempt", steps, 20, serde_json::json!({}));
    let id = e.submit(&sc, &[]);
    let reference = e.submit(&sc, &["--name", "reference"]);
    let mut serve = e.serve(&["--slots", "2"]);
    // Interrupt the first job twice mid-run, as preemption would.
    for n in 1..=2 {
        let m = e.wait_for(&id, 30, "running with progress", |m| {
            m.state == JobState::Running
                && m.attempts.len() == n
                && m.progress.is_some_and(|p| p.step > 5)
                && worker_pid(m).is_some()
                // this attempt's worker is up (its signal handlers are installed)
                && common::start_events(&e, &id) >= n
        });
        kill(worker_pid(&m).unwrap(), libc::SIGTERM);
    }
    let m = e.wait_state(&id, JobState::Done, 60);
    e.wait_state(&reference, JobState::Done, 60);
    kill(serve.id(), libc::SIGTERM);
    assert!(wait_child(&mut serve, 30).success());
    assert_eq!(m.attempts.len(), 3, "{m:#?}");
    assert_eq!(m.attempts[0].exit_code, Some(75));
    assert_eq!(m.attempts[1].exit_code, Some(75));
    assert_eq!(m.attempts[2].exit_code, Some(0));
    assert!(m.attempts[0].steps.unwrap() > 5 && m.attempts[0].steps.unwrap() < steps);
    assert!(m.latest_checkpoint.is_some());
    let r = e.result(&id);
    assert_eq!(
        r,
        e.result(&reference),
        "interrupted run differs from the uninterrupted one"
    );
    assert_eq!(r["acc"].as_u64(), Some(expected_acc(steps)));
}

#[test]
fn failures_are_marked_with_their_reason() {
    let e = Env::new();
    let cases = [
        (65, "bad input"),
        (70, "numerical failure"),
        (74, "I/O failure"),
        (3, "crash (exit 3)"),
    ];
    let mut ids = Vec::new();
    for (code, _) in cases {
        let sc = e.scene(
            &format!("fail{code}"),
            50,
            5,
            serde_json::json!({"fail_at_step": 3, "fail_code": code}),
        );
        ids.push(e.submit(&sc, &[]));
    }
    let mut serve = e.serve(&["--slots", "2", "--until-idle"]);
    assert!(wait_child(&mut serve, 60).success(), "{}", e.serve_log());
    for (id, (code, why)) in ids.iter().zip(cases) {
        let m = e.manifest(id);
        assert_eq!(m.state, JobState::Failed, "exit {code}");
        assert_eq!(m.attempts.len(), 1, "exit {code} is not retried");
        assert_eq!(m.attempts[0].exit_code, Some(code));
        let reason = m.state_reason.clone().unwrap_or_default();
        assert!(reason.contains(why), "exit {code}: {reason}");
    }
}

#[test]
fn killed_worker_fails_with_the_signal() {
    let e = Env::new();
    let sc = e.scene("killed", 400, 20, serde_json::json!({}));
    let id = e.submit(&sc, &[]);
    let mut serve = e.serve(&["--until-idle"]);
    let m = e.wait_for(&id, 30, "running", |m| {
        worker_pid(m).is_some() && m.progress.is_some()
    });
    kill(worker_pid(&m).unwrap(), libc::SIGKILL);
    assert!(wait_child(&mut serve, 30).success());
    let m = e.manifest(&id);
    assert_eq!(m.state, JobState::Failed);
    assert_eq!(m.attempts[0].signal, Some(9));
    assert!(m.state_reason.unwrap_or_default().contains("signal 9"));
}

#[test]
fn attempt_cap_stops_requeueing() {
    let e = Env::new();
    // Budget 2 s: each attempt checkpoints at its budget and exits 75.
    let sc = e.scene("capped", 10_000, 10, serde_json::json!({}));
    let id = e.submit(&sc, &["--budget", "2s", "--max-attempts", "2"]);
    let mut serve = e.serve(&["--until-idle"]);
    assert!(wait_child(&mut serve, 60).success(), "{}", e.serve_log());
    let m = e.manifest(&id);
    assert_eq!(m.state, JobState::Failed);
    assert_eq!(m.attempts.len(), 2);
    assert!(m.attempts.iter().all(|a| a.exit_code == Some(75)));
    assert!(
        m.state_reason
            .as_deref()
            .unwrap_or("")
            .contains("attempt cap"),
        "{:?}",
        m.state_reason
    );
    // Resume gives it a fresh allowance; the attempts keep adding up.
    e.ok(&["resume", &id]);
    let m = e.manifest(&id);
    assert_eq!((m.state, m.attempts_base), (JobState::Queued, 2));
    let steps_before = m.attempts[1].steps.unwrap();
    let mut serve = e.serve(&["--until-idle"]);
    assert!(wait_child(&mut serve, 60).success());
    let m = e.manifest(&id);
    assert_eq!(m.attempts.len(), 4);
    assert!(
        m.attempts[3].steps.unwrap() > steps_before,
        "resumed from the checkpoint"
    );
}

#[test]
fn restart_mode_0_runs_once_and_resume_continues() {
    let e = Env::new();
    let sc = e.scene("once", 150, 20, serde_json::json!({}));
    let id = e.submit(&sc, &["--restart", "0"]);
    let mut serve = e.serve(&["--until-idle"]);
    let m = e.wait_for(&id, 30, "running", |m| {
        worker_pid(m).is_some() && m.progress.is_some_and(|p| p.step > 3)
    });
    kill(worker_pid(&m).unwrap(), libc::SIGTERM);
    assert!(wait_child(&mut serve, 30).success());
    let m = e.manifest(&id);
    assert_eq!(m.state, JobState::Checkpointed, "restart 0 is not requeued");
    assert_eq!(m.attempts.len(), 1);
    e.ok(&["resume", &id]);
    let mut serve = e.serve(&["--until-idle"]);
    assert!(wait_child(&mut serve, 60).success());
    let m = e.manifest(&id);
    assert_eq!(m.state, JobState::Done);
    assert_eq!(e.result(&id)["acc"].as_u64(), Some(expected_acc(150)));
}

#[test]
fn cancel_running_job_checkpoints_and_is_never_requeued() {
    let e = Env::new();
    let sc = e.scene("cancel-me", 1000, 20, serde_json::json!({}));
    let id = e.submit(&sc, &[]);
    let mut serve = e.serve(&[]);
    e.wait_for(&id, 30, "running", |m| {
        worker_pid(m).is_some() && m.progress.is_some()
    });
    let out = e.ok(&["cancel", &id]);
    assert!(out.contains("SIGTERM"), "{out}");
    let m = e.wait_state(&id, JobState::Cancelled, 30);
    std::thread::sleep(Duration::from_millis(1500));
    let m2 = e.manifest(&id);
    assert_eq!(m2.state, JobState::Cancelled, "stays cancelled");
    assert_eq!(m2.attempts.len(), 1, "never requeued");
    assert_eq!(m.attempts[0].exit_code, Some(75));
    assert!(m.latest_checkpoint.is_some(), "it checkpointed");
    let out = e.ok(&["cancel", &id]);
    assert!(out.contains("already cancelled"));
    kill(serve.id(), libc::SIGTERM);
    assert!(wait_child(&mut serve, 30).success());
    // A queued job is cancelled at once; a done job cannot be.
    let q = e.submit(&sc, &[]);
    e.ok(&["cancel", &q]);
    assert_eq!(e.manifest(&q).state, JobState::Cancelled);
}

#[test]
fn runner_sigterm_checkpoints_workers_and_restart_finishes() {
    let e = Env::new();
    let steps = 150;
    let sc = e.scene("drain", steps, 20, serde_json::json!({}));
    let a = e.submit(&sc, &[]);
    let b = e.submit(&sc, &[]);
    let mut serve = e.serve(&["--slots", "2"]);
    for id in [&a, &b] {
        e.wait_for(id, 30, "running", |m| {
            worker_pid(m).is_some() && m.progress.is_some_and(|p| p.step > 3)
        });
    }
    kill(serve.id(), libc::SIGTERM);
    assert!(wait_child(&mut serve, 30).success(), "{}", e.serve_log());
    for id in [&a, &b] {
        let m = e.manifest(id);
        assert_eq!(
            m.state,
            JobState::Queued,
            "job {id} back in the queue: {:?}",
            m.state_reason
        );
        assert_eq!(m.attempts[0].exit_code, Some(75));
        assert!(m.attempts.iter().all(|a| !a.is_open()));
    }
    let mut serve = e.serve(&["--slots", "2", "--until-idle"]);
    assert!(wait_child(&mut serve, 60).success());
    for id in [&a, &b] {
        assert_eq!(e.manifest(id).state, JobState::Done);
        assert_eq!(e.result(id)["acc"].as_u64(), Some(expected_acc(steps)));
    }
}

#[test]
fn killed_runner_loses_no_job() {
    let e = Env::new();
    let steps = 100;
    let sc = e.scene("orphans", steps, 20, serde_json::json!({}));
    let a = e.submit(&sc, &[]);
    let b = e.submit(&sc, &[]);
    let mut serve = e.serve(&["--slots", "2"]);
    let ma = e.wait_for(&a, 30, "running", |m| {
        worker_pid(m).is_some() && m.progress.is_some()
    });
    let mb = e.wait_for(&b, 30, "running", |m| {
        worker_pid(m).is_some() && m.progress.is_some()
    });
    // The runner dies hard; worker a dies with it, worker b survives as an orphan.
    kill(serve.id(), libc::SIGKILL);
    let _ = serve.wait();
    kill(worker_pid(&ma).unwrap(), libc::SIGKILL);
    let _ = mb;
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(
        e.manifest(&a).state,
        JobState::Running,
        "left running by the dead runner"
    );
    let mut serve = e.serve(&["--slots", "2", "--until-idle"]);
    assert!(wait_child(&mut serve, 90).success(), "{}", e.serve_log());
    let log = e.serve_log();
    assert!(log.contains("dead runner"), "{log}");
    for id in [&a, &b] {
        let m = e.manifest(id);
        assert_eq!(m.state, JobState::Done, "job {id}: {m:#?}");
        assert_eq!(e.result(id)["acc"].as_u64(), Some(expected_acc(steps)));
    }
    let ma = e.manifest(&a);
    assert!(ma.attempts.len() >= 2);
    assert!(
        ma.attempts[0]
            .reason
            .as_deref()
            .unwrap_or("")
            .contains("lost"),
        "{:?}",
        ma.attempts[0]
    );
}

#[test]
fn one_runner_per_store() {
    let e = Env::new();
    let mut first = e.serve(&[]);
    std::thread::sleep(Duration::from_millis(500));
    let o = e.run(&["serve"]);
    assert_eq!(o.status.code(), Some(75));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another spate serve"));
    kill(first.id(), libc::SIGTERM);
    assert!(wait_child(&mut first, 30).success());
}

/// The real worker under the local runner: SIGTERM mid-run (as preemption would), automatic
/// resume, output bit-identical to an uninterrupted run.
#[test]
fn real_worker_preempted_and_resumed_locally() {
    let worker = common::real_worker();
    let scene = common::real_scene();
    let e = Env::new();
    let reference = common::real_reference(&worker, &scene, &e.tmp.path().join("reference"));
    let id = e.submit(&scene, &[]);
    let mut serve = e.serve_with_worker(&worker, &["--until-idle"]);
    let m = e.wait_for(&id, 60, "the worker's start event", |m| {
        worker_pid(m).is_some() && common::start_events(&e, &id) >= 1
    });
    kill(worker_pid(&m).unwrap(), libc::SIGTERM);
    assert!(wait_child(&mut serve, 600).success(), "{}", e.serve_log());
    let m = e.manifest(&id);
    assert_eq!(m.state, JobState::Done, "{m:#?}\n{}", e.serve_log());
    assert!(
        m.attempts.len() >= 2,
        "the SIGTERM came after the run ended: make the scene longer"
    );
    assert_eq!(m.attempts[0].exit_code, Some(75));
    common::same_outputs(&reference, &e.store().job(&id).unwrap().output_dir());
}
