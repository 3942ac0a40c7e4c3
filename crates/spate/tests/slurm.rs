//! The Slurm backend against a real Slurm (start one with `.ci/slurm-up.sh`).
//!
//! Every test here is skipped — with a `SKIPPED:` line saying so — only when `sbatch` is not
//! installed. When `sbatch` exists but the cluster does not answer, the tests fail.
//! The worker is the fake worker (examples/fake-worker.rs), except in
//! `real_worker_end_to_end` and `tier2_real_worker_longer_than_its_slot` (tier 2, ignored),
//! which need the real `spate-worker`.

use crate::common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::{expected_acc, Env};
use spate_jobs::{JobState, Manifest};

/// `false` (and a SKIPPED line) when sbatch is absent; panics when Slurm does not answer.
fn have_slurm(test: &str) -> bool {
    if !Command::new("sbatch")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
    {
        eprintln!("SKIPPED: {test}: sbatch not found (install Slurm and run .ci/slurm-up.sh)");
        println!("SKIPPED: {test}: sbatch not found");
        return false;
    }
    let o = Command::new("sinfo").args(["-h", "-o", "%T"]).output();
    match o {
        Ok(o) if o.status.success() && !o.stdout.is_empty() => true,
        Ok(o) => panic!(
            "{test}: sbatch exists but Slurm does not answer (sinfo: {}); start it with .ci/slurm-up.sh",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => panic!("{test}: sbatch exists but sinfo cannot run: {e}"),
    }
}

fn slurm_state(job: &str) -> String {
    let o = Command::new("squeue")
        .args(["-h", "-t", "all", "-j", job, "-o", "%T"])
        .output()
        .expect("squeue");
    String::from_utf8_lossy(&o.stdout).trim().to_string()
}

fn describe(m: &Manifest) -> String {
    let mut s = String::new();
    for (i, a) in m.attempts.iter().enumerate() {
        let dur = a.end.map(|e| a.start.seconds_until(e)).unwrap_or(f64::NAN);
        s.push_str(&format!(
            "  attempt {}: start {} end {:?} ({dur:.1} s) job {:?} restart {:?} exit {:?} steps {:?} — {}\n",
            i + 1,
            a.start,
            a.end.map(|e| e.to_string()),
            a.backend_job_id,
            a.slurm_restart_count,
            a.exit_code,
            a.steps,
            a.reason.clone().unwrap_or_default()
        ));
    }
    s
}

fn job_out(e: &Env, id: &str) -> String {
    let dir = e.store().job(id).expect("job").path().to_path_buf();
    let mut s = String::new();
    for f in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        if f.file_name().to_string_lossy().starts_with("slurm-") {
            s.push_str(&std::fs::read_to_string(f.path()).unwrap_or_default());
        }
    }
    s
}

fn wait_running(e: &Env, id: &str, attempts: usize, secs: u64) -> Manifest {
    e.wait_for(id, secs, "attempt running", |m| {
        m.state == JobState::Running && m.attempts.len() == attempts && m.progress.is_some()
    })
}

/// Slurm's own time limit: the slot ends, slurmctld's timer sends the warning signal, the job
/// checkpoints, exits 75, is requeued and resumes to a bit-identical result. Tier 2 since
/// 2026-12-24 (twentieth session): it waits out 1-minute slots (72–110 s), which made it the
/// longest test of tier 1 by 70 s; tier 1 keeps the same chain driven by an explicit
/// `scancel -s USR1` (`usr1_requeues_until_the_attempt_cap`, `real_worker_end_to_end`) and
/// the batch script's `--time` and `--signal` lines (`slurm::tests::time_and_render`).
#[test]
#[ignore = "tier 2: Slurm's own time-limit signal over 1-minute slots, 72-110 s"]
fn tier2_time_limit_signal_requeue_resume_bit_identical() {
    if !have_slurm("tier2_time_limit_signal_requeue_resume_bit_identical") {
        return;
    }
    let e = Env::new();
    // 45 s of work in a 1-minute slot with USR1 30 s before the end: Slurm signals it on its
    // next 30-s tick, it checkpoints, exits 75, is requeued (RequeueExit=75) and resumes.
    let steps = 450;
    let sc = e.scene("slot", steps, 100, serde_json::json!({}));
    let t0 = Instant::now();
    let id = e.submit(
        &sc,
        &[
            "--backend",
            "slurm",
            "--budget",
            "1m",
            "--grace",
            "30s",
            "--max-attempts",
            "6",
        ],
    );
    let m = e.manifest(&id);
    let job = m.backend.job_id.clone().expect("slurm job id");
    let script =
        std::fs::read_to_string(e.store().job(&id).unwrap().path().join("spate-job.sbatch"))
            .unwrap();
    assert!(
        script.contains("#SBATCH --time=0-00:01:00")
            && script.contains("#SBATCH --signal=B:USR1@30")
    );
    let m = e.wait_for(&id, 330, "done", |m| m.state.is_terminal());
    let total = t0.elapsed().as_secs_f64();
    eprintln!(
        "slurm job {job}: {} after {total:.1} s, {} attempts\n{}",
        m.state,
        m.attempts.len(),
        describe(&m)
    );
    assert_eq!(
        m.state,
        JobState::Done,
        "{}\n{}",
        describe(&m),
        job_out(&e, &id)
    );
    assert!(
        m.attempts.len() >= 2,
        "the slot was shorter than the work: expected a requeue\n{}",
        describe(&m)
    );
    for (i, a) in m.attempts.iter().enumerate() {
        assert_eq!(
            a.backend_job_id.as_deref(),
            Some(job.as_str()),
            "same Slurm job id across requeues"
        );
        assert_eq!(
            a.slurm_restart_count,
            if i == 0 { None } else { Some(i as u32) }
        );
        let want = if i + 1 == m.attempts.len() { 0 } else { 75 };
        assert_eq!(a.exit_code, Some(want), "{}", describe(&m));
    }
    assert_eq!(
        e.result(&id)["acc"].as_u64(),
        Some(expected_acc(steps)),
        "bit-identical to an uninterrupted run"
    );
    let out = job_out(&e, &id);
    assert!(
        out.contains("restart 1"),
        "--open-mode=append keeps every run's output:\n{out}"
    );
    let v: serde_json::Value = serde_json::from_str(&e.ok(&["list", "--json"])).unwrap();
    assert_eq!(v[0]["state"], "done");
}

#[test]
fn scancel_ends_the_job_and_is_not_requeued() {
    if !have_slurm("scancel_ends_the_job_and_is_not_requeued") {
        return;
    }
    let e = Env::new();
    let sc = e.scene("long", 3000, 100, serde_json::json!({}));
    // Through `spate cancel`.
    let a = e.submit(&sc, &["--backend", "slurm", "--budget", "10m"]);
    // With plain scancel, behind spate's back.
    let b = e.submit(&sc, &["--backend", "slurm", "--budget", "10m"]);
    wait_running(&e, &a, 1, 90);
    let mb = wait_running(&e, &b, 1, 90);
    let out = e.ok(&["cancel", &a]);
    assert!(out.contains("scancel"), "{out}");
    let jb = mb.backend.job_id.clone().unwrap();
    assert!(Command::new("scancel").arg(&jb).status().unwrap().success());
    let ma = e.wait_state(&a, JobState::Cancelled, 60);
    assert_eq!(
        ma.attempts[0].exit_code,
        Some(75),
        "it checkpointed on the SIGTERM"
    );
    assert!(ma.latest_checkpoint.is_some());
    // Longer than cred_expire + scheduling: a requeue would have started again by now.
    std::thread::sleep(Duration::from_secs(25));
    let v: serde_json::Value = serde_json::from_str(&e.ok(&["list", "--json"])).unwrap();
    for (id, row) in [(&a, &v[0]), (&b, &v[1])] {
        assert_eq!(row["state"], "cancelled", "job {id}: {row}");
        let m = e.manifest(id);
        assert_eq!(
            m.attempts.len(),
            1,
            "job {id} was requeued:\n{}",
            describe(&m)
        );
        let st = slurm_state(m.backend.job_id.as_deref().unwrap());
        assert!(st.starts_with("CANCELLED"), "job {id}: Slurm says {st}");
    }
}

#[test]
fn usr1_requeues_until_the_attempt_cap() {
    if !have_slurm("usr1_requeues_until_the_attempt_cap") {
        return;
    }
    let e = Env::new();
    let sc = e.scene("capped", 3000, 100, serde_json::json!({}));
    let id = e.submit(
        &sc,
        &[
            "--backend",
            "slurm",
            "--budget",
            "10m",
            "--max-attempts",
            "2",
        ],
    );
    let job = e.manifest(&id).backend.job_id.unwrap();
    for n in 1..=2 {
        wait_running(&e, &id, n, 120);
        std::thread::sleep(Duration::from_millis(500));
        // The warning signal, delivered now (as --signal=B:USR1@grace would be).
        assert!(Command::new("scancel")
            .args(["-s", "USR1", "-b", &job])
            .status()
            .unwrap()
            .success());
    }
    let m = e.wait_state(&id, JobState::Failed, 60);
    eprintln!("attempt cap under Slurm:\n{}", describe(&m));
    assert_eq!(m.attempts.len(), 2, "{}", describe(&m));
    assert!(
        m.state_reason
            .as_deref()
            .unwrap_or("")
            .contains("attempt cap"),
        "{:?}",
        m.state_reason
    );
    assert!(
        m.attempts[1].steps > m.attempts[0].steps,
        "attempt 2 resumed from attempt 1's checkpoint"
    );
    // Slurm requeues exit 75 forever; the worker refuses a third attempt, so the job ends.
    let t0 = Instant::now();
    loop {
        let _ = e.ok(&["list"]);
        let st = slurm_state(&job);
        if !(st.is_empty()
            || ["PENDING", "RUNNING", "COMPLETING", "REQUEUED"].contains(&st.as_str()))
        {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(90),
            "Slurm job {job} still {st}"
        );
        std::thread::sleep(Duration::from_secs(1));
    }
    let m = e.manifest(&id);
    assert_eq!(m.state, JobState::Failed);
    assert_eq!(m.attempts.len(), 2, "no third attempt:\n{}", describe(&m));
}

#[test]
fn four_scene_array() {
    if !have_slurm("four_scene_array") {
        return;
    }
    let e = Env::new();
    let scenes: Vec<_> = (0..4)
        .map(|i| {
            e.scene(
                &format!("member{i}"),
                20 + 10 * i,
                50,
                serde_json::json!({}),
            )
        })
        .collect();
    let s: Vec<&str> = scenes.iter().map(|p| p.to_str().unwrap()).collect();
    let out = e.ok(&[
        "submit",
        s[0],
        "--array",
        s[1],
        s[2],
        s[3],
        "--backend",
        "slurm",
        "--budget",
        "5m",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let t0 = Instant::now();
    let ids: Vec<String> = v["ids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect();
    let array = v["slurm_job_id"].as_str().unwrap().to_string();
    assert_eq!(ids.len(), 4);
    for (i, id) in ids.iter().enumerate() {
        let m = e.wait_state(id, JobState::Done, 180);
        let want = format!("{array}_{i}");
        assert_eq!(m.backend.job_id.as_deref(), Some(want.as_str()));
        assert_eq!(m.attempts[0].backend_job_id.as_deref(), Some(want.as_str()));
        assert_eq!(
            e.result(id)["acc"].as_u64(),
            Some(expected_acc(20 + 10 * i as u64))
        );
    }
    eprintln!(
        "4-task array {array}: all done {:.1} s after submit",
        t0.elapsed().as_secs_f64()
    );
}

/// The real worker under Slurm: Slurm's warning signal (USR1, sent here at once with
/// `scancel -s USR1 -b` instead of waiting for the slot's end) makes it checkpoint and exit 75,
/// Slurm requeues it (RequeueExit=75), it resumes and ends with output bit-identical to an
/// uninterrupted run, every attempt in the manifest.
#[test]
fn real_worker_end_to_end() {
    if !have_slurm("real_worker_end_to_end") {
        return;
    }
    let worker = common::real_worker();
    let scene = common::real_scene();
    let e = Env::new();
    let t0 = Instant::now();
    let reference = common::real_reference(&worker, &scene, &e.tmp.path().join("reference"));
    let ref_s = t0.elapsed().as_secs_f64();
    let run = |args: &[&str]| {
        let o = e.cmd(args).env("SPATE_WORKER", &worker).output().unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).trim().to_string()
    };
    let id = run(&[
        "submit",
        scene.to_str().unwrap(),
        "--backend",
        "slurm",
        "--budget",
        "10m",
        "--max-attempts",
        "5",
    ]);
    let job = e.manifest(&id).backend.job_id.unwrap();
    let t1 = Instant::now();
    e.wait_for(&id, 120, "the worker's start event", |m| {
        m.state == JobState::Running && start_events_ok(&e, &id, 1)
    });
    assert!(Command::new("scancel")
        .args(["-s", "USR1", "-b", &job])
        .status()
        .unwrap()
        .success());
    let m = e.wait_for(&id, 600, "terminal", |m| m.state.is_terminal());
    let total = t1.elapsed().as_secs_f64();
    eprintln!(
        "real worker under Slurm: reference {ref_s:.1} s; job {job} {} after {total:.1} s\n{}",
        m.state,
        describe(&m)
    );
    assert_eq!(
        m.state,
        JobState::Done,
        "{}\n{}",
        describe(&m),
        job_out(&e, &id)
    );
    assert!(
        m.attempts.len() >= 2,
        "the signal came after the run ended: make the scene longer\n{}",
        describe(&m)
    );
    assert_eq!(m.attempts[0].exit_code, Some(75));
    assert_eq!(m.attempts[1].slurm_restart_count, Some(1));
    assert!(m.latest_checkpoint.is_some());
    common::same_outputs(&reference, &e.store().job(&id).unwrap().output_dir());
}

fn start_events_ok(e: &Env, id: &str, n: usize) -> bool {
    common::start_events(e, id) >= n
}

#[test]
fn cancelled_job_resumes_by_resubmission_and_nothing_reaches_a_shell() {
    if !have_slurm("cancelled_job_resumes_by_resubmission_and_nothing_reaches_a_shell") {
        return;
    }
    let e = Env::new();
    let pwned = e.tmp.path().join("PWNED");
    let steps = 150;
    let sc = e.scene("resub", steps, 50, serde_json::json!({}));
    // Shell metacharacters in the name and in a --slurm-arg stay single argv words.
    // (a name cannot hold '/', so its payload is relative: checked in the job folder below)
    let name = "x$(touch PWNED)`touch PWNED`;touch PWNED".to_string();
    let comment = format!(
        "--slurm-arg=--comment=$(touch {});touch {}",
        pwned.display(),
        pwned.display()
    );
    let name_arg = format!("--name={name}");
    let id = e.submit(
        &sc,
        &["--backend", "slurm", "--budget", "5m", &name_arg, &comment],
    );
    let m = wait_running(&e, &id, 1, 90);
    assert!(m.progress.is_some());
    let first_job = m.backend.job_id.clone().unwrap();
    std::thread::sleep(Duration::from_secs(1));
    let t0 = Instant::now();
    e.ok(&["cancel", &id]);
    let m = e.wait_state(&id, JobState::Cancelled, 60);
    eprintln!(
        "spate cancel → cancelled after {:.2} s (worker checkpointed, exit 75)",
        t0.elapsed().as_secs_f64()
    );
    let done_steps = m.attempts[0].steps.unwrap();
    assert!(done_steps > 0 && done_steps < steps);
    let out = e.ok(&["resume", &id]);
    assert!(out.contains("resubmitted"), "{out}");
    let m = e.wait_state(&id, JobState::Done, 120);
    assert_eq!(m.attempts.len(), 2, "{}", describe(&m));
    let second = m.attempts[1].backend_job_id.clone().unwrap();
    assert_ne!(second, first_job, "a new Slurm job");
    assert_eq!(
        m.backend.slurm_args.len(),
        1,
        "the user's sbatch argument is kept as one word"
    );
    assert!(m.attempts[1].steps.unwrap() == steps);
    assert_eq!(e.result(&id)["acc"].as_u64(), Some(expected_acc(steps)));
    assert!(!pwned.exists(), "a manifest field reached a shell");
    let job_dir = e.store().job(&id).unwrap().path().to_path_buf();
    for d in [
        job_dir.clone(),
        e.home.clone(),
        std::env::current_dir().unwrap(),
    ] {
        assert!(
            !d.join("PWNED").exists(),
            "a job name reached a shell (PWNED in {})",
            d.display()
        );
    }
    assert_eq!(e.manifest(&id).name, name);
    let script =
        std::fs::read_to_string(e.store().job(&id).unwrap().path().join("spate-job.sbatch"))
            .unwrap();
    assert!(
        !script.contains("PWNED"),
        "nothing from the manifest is in the script"
    );
}

/// Writes the wet dam break of jobs/dam-break-1d-wet.json with its spacings divided by `f`.
fn refined_scene(dir: &std::path::Path, f: f64) -> std::path::PathBuf {
    let root =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../jobs/dam-break-1d-wet.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root).unwrap()).unwrap();
    v["name"] = serde_json::json!(format!("dam-break-1d-wet-x{f:.2}"));
    v["bed"]["spacing"] = serde_json::json!(10.0 / f);
    v["fluid"][0]["spacing"] = serde_json::json!(10.0 / f);
    v["fluid"][1]["spacing"] = serde_json::json!(20.0 / f);
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(format!("wet-x{f:.2}.json"));
    std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    p
}

/// The headline test with the real worker: a scene whose work is longer than its 1-minute
/// slot. Slurm's `--signal=B:USR1@30` reaches the worker, it checkpoints and exits 75, Slurm
/// requeues it, it resumes, and the output is bit-identical to an uninterrupted run. The scene
/// is refined until the uninterrupted run needs at least 40 s of wall time even on all the
/// machine's cores: its CPU seconds divided by the core count, a lower bound on the wall
/// time of the same work under Slurm whatever else runs on the machine (a bound from wall
/// time alone fails when the calibration runs on a busy machine and the job on an idle one).
///
/// Tier 2: it needs >= 40 s of the machine's cores twice (the calibration, then the job) plus
/// the slots and requeues, ~2 min of wall time with both cores busy (5 min on a loaded
/// machine). Its two halves: `tier2_time_limit_signal_requeue_resume_bit_identical`
/// (Slurm's own time-limit signal, exit 75, requeue, resume, bit-identical, with the test
/// worker) and, in tier 1, `real_worker_end_to_end` (the real worker signalled under Slurm, requeued,
/// resumed, every output file identical).
#[test]
#[ignore = "tier 2: real worker through 1-minute Slurm slots, ~2 min with both cores busy"]
fn tier2_real_worker_longer_than_its_slot() {
    if !have_slurm("tier2_real_worker_longer_than_its_slot") {
        return;
    }
    let worker = common::real_worker();
    let e = Env::new();
    let scenes = e.tmp.path().join("scenes");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    let mut f = 5.0;
    let (scene, reference, wall) = loop {
        let scene = refined_scene(&scenes, f);
        let dir = e.tmp.path().join(format!("reference-{f:.2}"));
        let t0 = Instant::now();
        let (out, cpu) = common::real_reference_cpu(&worker, &scene, &dir);
        let w = t0.elapsed().as_secs_f64();
        let least = cpu / cores;
        eprintln!(
            "spacing / {f:.2}: uninterrupted run {w:.1} s, {cpu:.1} CPU-s: at least {least:.1} s on {cores} cores"
        );
        if least >= 40.0 {
            break (scene, out, w);
        }
        assert!(
            f < 500.0,
            "cannot make the scene long enough (spacing / {f:.0} took {cpu:.1} CPU-s)"
        );
        // work ~ f^2 (particles x steps)
        f *= ((48.0 / least.max(0.25)).sqrt()).clamp(1.1, 4.0);
    };
    let run = |args: &[&str]| {
        let o = e.cmd(args).env("SPATE_WORKER", &worker).output().unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).trim().to_string()
    };
    let t1 = Instant::now();
    let id = run(&[
        "submit",
        scene.to_str().unwrap(),
        "--backend",
        "slurm",
        "--budget",
        "1m",
        "--grace",
        "30s",
        "--max-attempts",
        "12",
    ]);
    let m = e.wait_for(&id, 900, "terminal", |m| m.state.is_terminal());
    eprintln!(
        "real worker, {wall:.1} s of work in 1-minute slots: {} after {:.1} s\n{}",
        m.state,
        t1.elapsed().as_secs_f64(),
        describe(&m)
    );
    assert_eq!(
        m.state,
        JobState::Done,
        "{}\n{}",
        describe(&m),
        job_out(&e, &id)
    );
    assert!(
        m.attempts.len() >= 2,
        "expected at least one requeue:\n{}",
        describe(&m)
    );
    let job = m.backend.job_id.clone().unwrap();
    for (i, a) in m.attempts.iter().enumerate() {
        assert_eq!(a.backend_job_id.as_deref(), Some(job.as_str()));
        assert_eq!(
            a.slurm_restart_count,
            if i == 0 { None } else { Some(i as u32) }
        );
        let want = if i + 1 == m.attempts.len() { 0 } else { 75 };
        assert_eq!(a.exit_code, Some(want), "{}", describe(&m));
    }
    common::same_outputs(&reference, &e.store().job(&id).unwrap().output_dir());
}
