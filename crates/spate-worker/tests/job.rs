//! Job mode (`spate-worker --job DIR`): the worker reads the manifest's policy and records its
//! attempts, progress and latest checkpoint in it; threads do not change the bits.

use crate::common;

use std::process::{Command, Stdio};

use common::*;
use spate_jobs::{JobSpec, JobState, Store};

#[test]
fn job_folder_attempts_are_recorded_in_the_manifest() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let store = Store::at(tmp.path().join("store"));
    store.init().expect("init");
    let job = store
        .create_job(
            &scene("wet-1d-stoppable"),
            JobSpec {
                name: "wet".into(),
                ..JobSpec::default()
            },
        )
        .expect("create job");
    let run = || {
        let mut c = Command::new(worker());
        c.arg("--job")
            .arg(job.path())
            .arg("-q")
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        c
    };
    let mut child = run().spawn().expect("spawn");
    signal_when(&mut child, libc::SIGUSR1, "the start event", || {
        start_events(job.path()) > 0
    });
    let o = child.wait_with_output().expect("wait");
    assert_eq!(
        o.status.code(),
        Some(75),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let m = job.manifest().expect("manifest");
    assert_eq!(m.state, JobState::Checkpointed);
    assert_eq!(m.attempts.len(), 1);
    assert_eq!(m.attempts[0].exit_code, Some(75));
    assert!(m.attempts[0]
        .reason
        .as_deref()
        .unwrap_or("")
        .contains("SIGUSR1"));
    let ck = m
        .latest_checkpoint
        .clone()
        .expect("latest checkpoint recorded");
    assert!(job.checkpoints_dir().join(&ck.file).is_file());

    let (st, err) = output(run());
    assert_eq!(st.code(), Some(0), "{err}");
    let m = job.manifest().expect("manifest");
    assert_eq!(m.state, JobState::Done);
    assert_eq!(m.attempts.len(), 2);
    assert_eq!(m.attempts[1].exit_code, Some(0));
    let p = m.progress.expect("progress");
    assert_eq!(p.time, p.end_time);
    let starts: Vec<_> = log_events(&job.log_path())
        .into_iter()
        .filter(|e| e["event"] == "start")
        .collect();
    assert_eq!(starts.len(), 2);
    assert_eq!(starts[1]["attempt"], 2);
    assert!(starts[1]["resumed_from"]
        .as_str()
        .unwrap_or("")
        .ends_with(&ck.file));
    assert_same(
        "job",
        &result(job.path()),
        &reference("wet-1d-stoppable", &[]),
    );

    // a finished job is not run again
    let (st, err) = output(run());
    assert_eq!(st.code(), Some(65), "{err}");
}

#[test]
fn one_and_two_threads_give_the_same_bits() {
    let want = reference("thacker-2d", &[]);
    for threads in ["1", "2"] {
        let tmp = tempfile::tempdir().expect("tempdir");
        let dir = tmp.path().join("run");
        let (st, err) = output(cmd("thacker-2d", &dir, &["--threads", threads]));
        assert_eq!(st.code(), Some(0), "{err}");
        assert_same(&format!("--threads {threads}"), &result(&dir), &want);
        let start = log_events(&dir.join("log.jsonl"))
            .into_iter()
            .find(|e| e["event"] == "start")
            .expect("start");
        assert_eq!(start["threads"].as_u64(), Some(threads.parse().unwrap()));
    }
}

#[test]
fn log_events_carry_the_contract_fields() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("run");
    let (st, err) = output(cmd(
        "wet-1d",
        &dir,
        &["--progress-every", "0s", "--budget", "1h"],
    ));
    assert_eq!(st.code(), Some(0), "{err}");
    let ev = log_events(&dir.join("log.jsonl"));
    for e in &ev {
        assert!(
            e["ts"].is_string() && e["level"].is_string() && e["event"].is_string(),
            "{e}"
        );
    }
    let start = ev.iter().find(|e| e["event"] == "start").expect("start");
    assert_eq!(start["attempt"], 1);
    assert!(start["resumed_from"].is_null());
    let p = ev
        .iter()
        .find(|e| e["event"] == "progress")
        .expect("progress");
    for k in [
        "step",
        "time",
        "end_time",
        "dt",
        "particles",
        "mass",
        "rate",
        "eta_s",
        "budget_left_s",
    ] {
        assert!(p[k].is_number(), "progress.{k} in {p}");
    }
    // what set the time step, and where (a Courant- or wall-limited step names its particle)
    let mut named = 0;
    for p in ev.iter().filter(|e| e["event"] == "progress") {
        let limit = p["dt_limit"]
            .as_str()
            .unwrap_or_else(|| panic!("progress.dt_limit in {p}"));
        assert!(
            p["message"]
                .as_str()
                .is_some_and(|m| m.contains("dt set by the")),
            "{p}"
        );
        if limit == "Courant" || limit == "wall" {
            assert!(
                p["limiter_id"].is_number() && p["limiter_position"].is_string(),
                "{p}"
            );
            assert!(
                p["limiter_depth"].is_number() && p["limiter_speed"].is_number(),
                "{p}"
            );
            named += 1;
        }
    }
    assert!(
        named > 0,
        "no progress event names the particle that set dt"
    );
    let c = ev
        .iter()
        .find(|e| e["event"] == "checkpoint")
        .expect("checkpoint");
    for k in ["file", "bytes", "seconds", "step", "time", "reason"] {
        assert!(!c[k].is_null(), "checkpoint.{k} in {c}");
    }
    let end = ev.last().expect("events");
    assert_eq!(end["event"], "end");
    assert_eq!(end["exit_code"], 0);
    assert!(end["reason"].as_str().unwrap_or("").contains("end time"));
}
