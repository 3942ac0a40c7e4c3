//! End-to-end tests of the queue commands on real processes and files: submit, list, show,
//! resume, cancel, logs, concurrency, and the clear errors (damaged manifest, unknown id,
//! read-only store).

use crate::common;

use std::os::unix::fs::PermissionsExt;
use std::process::Command;

use common::Env;
use spate_jobs::JobState;

#[test]
fn submit_list_show() {
    let e = Env::new();
    let sc = e.scene("dam-break", 10, 1, serde_json::json!({}));
    let id = e.submit(
        &sc,
        &[
            "--name",
            "dam 1",
            "--budget",
            "23h30m",
            "--checkpoint-every",
            "30m",
            "--restart",
            "3",
            "--max-attempts",
            "4",
        ],
    );
    assert_eq!(id, "1");
    let id2 = e.submit(&sc, &[]);
    assert_eq!(id2, "2");
    let m = e.manifest(&id);
    assert_eq!(m.name, "dam 1");
    assert_eq!(m.state, JobState::Queued);
    assert_eq!(m.budget_s, Some(84600));
    assert_eq!(m.checkpoint.every_wall_s, Some(1800));
    assert_eq!((m.restart, m.max_attempts), (3, 4));
    let job = e.store().job(&id).unwrap();
    assert!(
        job.scene_path().is_file() && job.checkpoints_dir().is_dir() && job.output_dir().is_dir()
    );
    let mode = std::fs::metadata(&e.home).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o700, "store is private");
    let mode = std::fs::metadata(job.manifest_path())
        .unwrap()
        .permissions()
        .mode()
        & 0o777;
    assert_eq!(mode, 0o600, "manifest is private");

    let table = e.ok(&["list"]);
    for h in [
        "ID",
        "NAME",
        "STATE",
        "PROGRESS",
        "SIM TIME",
        "ATTEMPTS",
        "UPDATED",
        "dam 1",
        "dam-break",
        "queued",
    ] {
        assert!(table.contains(h), "{h} missing in\n{table}");
    }
    let v: serde_json::Value = serde_json::from_str(&e.ok(&["list", "--json"])).unwrap();
    let arr = v.as_array().unwrap();
    assert_eq!(arr.len(), 2);
    for k in ["id", "name", "state", "progress"] {
        assert!(arr[0].get(k).is_some(), "{k} missing in {}", arr[0]);
    }
    assert_eq!(arr[1]["name"], "dam-break");
    let v: serde_json::Value =
        serde_json::from_str(&e.ok(&["list", "--state", "done", "--json"])).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 0);
    let o = e.run(&["list", "--state", "sleeping"]);
    assert_eq!(o.status.code(), Some(65));

    let show = e.ok(&["show", &id]);
    assert!(
        show.contains("dam 1") && show.contains("queued") && show.contains("23h30m"),
        "{show}"
    );
    let v: serde_json::Value = serde_json::from_str(&e.ok(&["show", &id, "--json"])).unwrap();
    assert_eq!(v["budget_s"], 84600);
    assert_eq!(v["state"], "queued");
}

#[test]
fn submit_refuses_bad_input() {
    let e = Env::new();
    let sc = e.scene("ok", 10, 1, serde_json::json!({}));
    for name in ["../evil", "a/b", "", "-x"] {
        let arg = format!("--name={name}");
        let o = e.run(&["submit", sc.to_str().unwrap(), &arg]);
        assert_eq!(o.status.code(), Some(65), "name {name:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("invalid job name"));
    }
    let o = e.run(&["submit", sc.to_str().unwrap(), "--budget", "soon"]);
    assert_eq!(o.status.code(), Some(65));
    assert!(String::from_utf8_lossy(&o.stderr).contains("invalid duration"));
    // A scene that reaches outside its folder.
    let dir = e.tmp.path().join("scenes");
    std::fs::write(e.tmp.path().join("secret.txt"), "x").unwrap();
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"bed": {"bed_file": "../secret.txt"}}"#).unwrap();
    let o = e.run(&["submit", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(65));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("../secret.txt") && err.contains("bed.bed_file"),
        "{err}"
    );
    // A missing scene is an I/O error naming it.
    // A usage error is EX_USAGE.
    let o = e.run(&["submit", sc.to_str().unwrap(), "--restart", "many"]);
    assert_eq!(o.status.code(), Some(64));
    let o = e.run(&["submit", "/nonexistent/scene.json"]);
    assert_eq!(o.status.code(), Some(74));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/scene.json"));
    // Nothing half-made was left behind.
    let v: serde_json::Value = serde_json::from_str(&e.ok(&["list", "--json"])).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 0);
}

#[test]
fn scene_files_are_copied() {
    let e = Env::new();
    let dir = e.tmp.path().join("case");
    std::fs::create_dir_all(dir.join("data")).unwrap();
    std::fs::write(dir.join("data/bed.txt"), "0 0 0\n").unwrap();
    let sc = dir.join("scene.json");
    std::fs::write(
        &sc,
        r#"{"bed": {"bed_file": "data/bed.txt"}, "fake": {"steps": 1}}"#,
    )
    .unwrap();
    let id = e.submit(&sc, &[]);
    let job = e.store().job(&id).unwrap();
    assert_eq!(
        std::fs::read_to_string(job.path().join("data/bed.txt")).unwrap(),
        "0 0 0\n"
    );
}

#[test]
fn fifty_concurrent_submits() {
    let e = Env::new();
    let sc = e.scene("many", 10, 1, serde_json::json!({}));
    let children: Vec<_> = (0..50)
        .map(|i| {
            e.cmd(&[
                "submit",
                sc.to_str().unwrap(),
                "--name",
                &format!("job-{i}"),
            ])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
        })
        .collect();
    let mut ids = Vec::new();
    for c in children {
        let o = c.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        ids.push(String::from_utf8_lossy(&o.stdout).trim().to_string());
    }
    ids.sort_by_key(|s| s.parse::<u64>().unwrap());
    ids.dedup();
    assert_eq!(ids.len(), 50, "50 distinct ids");
    let list = e.store().list().unwrap();
    assert_eq!(list.len(), 50);
    let mut names: Vec<String> = list
        .iter()
        .map(|l| l.manifest.as_ref().unwrap().name.clone())
        .collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), 50, "every submit kept its own manifest");
    let v: serde_json::Value = serde_json::from_str(&e.ok(&["list", "--json"])).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 50);
}

#[test]
fn concurrent_resume_and_cancel_stay_consistent() {
    let e = Env::new();
    let sc = e.scene("race", 10, 1, serde_json::json!({}));
    let id = e.submit(&sc, &[]);
    let job = e.store().job(&id).unwrap();
    for round in 0..15 {
        // Put the job into a resumable state: failed.
        job.update(|m| {
            m.state = JobState::Failed;
            m.cancel_requested = false;
            Ok(())
        })
        .unwrap();
        let mut a = e
            .cmd(&["resume", &id])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut b = e
            .cmd(&["cancel", &id])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let (sa, sb) = (a.wait().unwrap(), b.wait().unwrap());
        assert!(sa.code().is_some() && sb.code().is_some());
        let m = job.manifest().unwrap();
        match m.state {
            // resume then cancel
            JobState::Cancelled => assert!(
                m.cancel_requested,
                "round {round}: cancelled without the flag"
            ),
            // cancel then resume (a cancelled job may be resumed)
            JobState::Queued => assert!(
                !m.cancel_requested,
                "round {round}: queued with a cancel flag"
            ),
            s => panic!("round {round}: inconsistent state {s}"),
        }
        assert!(sa.success() || sb.success(), "round {round}: both failed");
    }
    let leftovers: Vec<_> = std::fs::read_dir(job.path())
        .unwrap()
        .flatten()
        .filter(|f| f.file_name().to_string_lossy().contains(".tmp."))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn damaged_manifest_is_reported_and_the_rest_lists() {
    let e = Env::new();
    let sc = e.scene("x", 10, 1, serde_json::json!({}));
    let good = e.submit(&sc, &[]);
    let bad = e.submit(&sc, &[]);
    let path = e.store().job(&bad).unwrap().manifest_path();
    std::fs::write(
        &path,
        "{\n  \"schema_version\": 1,\n  \"id\": \"2\",\n  \"state\": \"sleepy\"\n}\n",
    )
    .unwrap();
    let o = e.run(&["list"]);
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(out.contains("DAMAGED") && out.contains("queued"), "{out}");
    assert!(
        err.contains(&path.display().to_string()) && err.contains("line"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_str(&e.ok(&["list", "--json"])).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 2);
    assert_eq!(v[0]["id"], good.as_str());
    assert_eq!(v[1]["state"], "damaged");
    let o = e.run(&["show", &bad]);
    assert_eq!(o.status.code(), Some(65));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("damaged manifest")
            && err.contains(&path.display().to_string())
            && err.contains("line 4"),
        "{err}"
    );
    // Garbage that is not JSON at all.
    std::fs::write(&path, "\u{0}\u{1}garbage").unwrap();
    let o = e.run(&["resume", &bad]);
    assert_eq!(o.status.code(), Some(65));
    assert!(String::from_utf8_lossy(&o.stderr).contains("damaged manifest"));
    // A manifest from a newer spate.
    std::fs::write(&path, r#"{"schema_version": 99}"#).unwrap();
    let o = e.run(&["show", &bad]);
    assert_eq!(o.status.code(), Some(65));
    assert!(String::from_utf8_lossy(&o.stderr).contains("schema version 99"));
}

#[test]
fn unknown_id_is_a_clear_error() {
    let e = Env::new();
    for cmd in ["show", "resume", "cancel", "logs"] {
        let o = e.run(&[cmd, "42"]);
        assert_eq!(o.status.code(), Some(65), "{cmd}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("unknown job id '42'") && err.contains(&e.home.display().to_string()),
            "{cmd}: {err}"
        );
    }
    let o = e.run(&["show", "../../etc"]);
    assert_eq!(o.status.code(), Some(65));
}

/// Makes `dir` read-only: a read-only bind mount as root (root ignores mode bits), else
/// chmod. Returns a guard that undoes it.
struct ReadOnly {
    dir: std::path::PathBuf,
    mounted: bool,
}

impl ReadOnly {
    fn new(dir: &std::path::Path) -> ReadOnly {
        let root = unsafe { libc::geteuid() } == 0;
        let mut mounted = false;
        if root {
            let d = dir.to_str().unwrap();
            let ok = Command::new("mount")
                .args(["--bind", "-o", "ro", d, d])
                .status()
                .map(|s| s.success())
                .unwrap_or(false);
            assert!(
                ok,
                "as root the test needs `mount --bind -o ro` to make the store read-only"
            );
            mounted = true;
        } else {
            for entry in walk(dir) {
                let mode = std::fs::metadata(&entry).unwrap().permissions().mode();
                std::fs::set_permissions(&entry, std::fs::Permissions::from_mode(mode & !0o222))
                    .unwrap();
            }
        }
        let probe = dir.join("jobs").join("probe");
        assert!(
            std::fs::create_dir(&probe).is_err(),
            "store is not read-only after all"
        );
        ReadOnly {
            dir: dir.to_path_buf(),
            mounted,
        }
    }
}

fn walk(d: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut v = vec![d.to_path_buf()];
    if d.is_dir() {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            v.extend(walk(&e.path()));
        }
    }
    v
}

impl Drop for ReadOnly {
    fn drop(&mut self) {
        if self.mounted {
            let _ = Command::new("umount").arg(&self.dir).status();
        } else {
            for entry in walk(&self.dir) {
                if let Ok(md) = std::fs::metadata(&entry) {
                    let _ = std::fs::set_permissions(
                        &entry,
                        std::fs::Permissions::from_mode(md.permissions().mode() | 0o200),
                    );
                }
            }
        }
    }
}

#[test]
fn read_only_store_is_a_clear_error() {
    let e = Env::new();
    let sc = e.scene("ro", 10, 1, serde_json::json!({}));
    let id = e.submit(&sc, &[]);
    let _ro = ReadOnly::new(&e.home);
    // Reading still works.
    let out = e.ok(&["list", "--json"]);
    assert!(out.contains("\"queued\""));
    e.ok(&["show", &id]);
    // Writing fails with exit 74 naming the path.
    for args in [
        vec!["submit", sc.to_str().unwrap()],
        vec!["cancel", &id],
        vec!["resume", &id],
    ] {
        let o = e.run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        if args[0] == "resume" {
            // queued already: nothing to write, says so
            assert!(
                o.status.success() || o.status.code() == Some(74),
                "{args:?}: {err}"
            );
            continue;
        }
        assert_eq!(o.status.code(), Some(74), "{args:?}: {err}");
        assert!(
            err.contains(&e.home.display().to_string()),
            "{args:?}: {err}"
        );
        assert!(
            err.contains("read-only") || err.contains("Read-only"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn logs_and_a_full_local_run() {
    let e = Env::new();
    let sc = e.scene("short", 30, 10, serde_json::json!({}));
    let id = e.submit(&sc, &[]);
    let mut serve = e.serve(&["--until-idle"]);
    let st = common::wait_child(&mut serve, 60);
    assert!(st.success(), "serve: {st}\n{}", e.serve_log());
    let m = e.manifest(&id);
    assert_eq!(m.state, JobState::Done, "{}", e.serve_log());
    assert_eq!(m.attempts.len(), 1);
    assert_eq!(m.attempts[0].exit_code, Some(0));
    assert_eq!(m.attempts[0].steps, Some(30));
    assert_eq!(
        e.result(&id)["acc"].as_u64(),
        Some(common::expected_acc(30))
    );
    let logs = e.ok(&["logs", &id]);
    assert!(
        logs.contains("start") && logs.contains("progress") && logs.contains("end"),
        "{logs}"
    );
    let raw = e.ok(&["logs", &id, "--raw"]);
    for line in raw.lines() {
        serde_json::from_str::<serde_json::Value>(line)
            .unwrap_or_else(|err| panic!("{line}: {err}"));
    }
    // -f on a finished job prints everything and returns.
    let f = e.ok(&["logs", &id, "-f", "--raw"]);
    assert_eq!(f, raw);
    let list: serde_json::Value = serde_json::from_str(&e.ok(&["list", "--json"])).unwrap();
    assert_eq!(list[0]["progress"], 100.0);
    // watch of a finished job ends at once
    e.ok(&["watch", &id]);
    let show = e.ok(&["show", &id]);
    assert!(
        show.contains("done") && show.contains("exit") || show.contains("EXIT"),
        "{show}"
    );
}

#[test]
fn logs_follow_a_running_job() {
    let e = Env::new();
    let sc = e.scene("follow", 40, 25, serde_json::json!({}));
    let id = e.submit(&sc, &[]);
    let follower = e
        .cmd(&["logs", &id, "-f", "--raw"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut serve = e.serve(&["--until-idle"]);
    assert!(common::wait_child(&mut serve, 60).success());
    let o = follower.wait_with_output().unwrap();
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("\"start\"") && text.contains("\"end\""),
        "{text}"
    );
}

#[test]
fn watch_shows_progress_until_the_job_ends() {
    let e = Env::new();
    let sc = e.scene("watched", 60, 25, serde_json::json!({}));
    let id = e.submit(&sc, &[]);
    let watcher = e
        .cmd(&["watch", "--interval-ms", "100"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut serve = e.serve(&["--until-idle"]);
    assert!(common::wait_child(&mut serve, 60).success());
    let o = watcher.wait_with_output().unwrap();
    assert!(o.status.success());
    // Not a terminal: plain progress lines.
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.lines().any(|l| l.starts_with(&format!("{id} watched"))
            && l.contains("running")
            && l.contains("step")),
        "{text}"
    );
    assert!(
        text.lines().last().unwrap_or("").contains("100.0%"),
        "{text}"
    );
    let o = e.run(&["watch"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("no queued or running jobs"));
}

#[test]
fn local_array_submits_one_job_per_scene() {
    let e = Env::new();
    let a = e.scene("a", 5, 1, serde_json::json!({}));
    let b = e.scene("b", 6, 1, serde_json::json!({}));
    let c = e.scene("c", 7, 1, serde_json::json!({}));
    let out = e.ok(&[
        "submit",
        a.to_str().unwrap(),
        "--array",
        b.to_str().unwrap(),
        c.to_str().unwrap(),
        "--name",
        "ens",
    ]);
    let ids: Vec<&str> = out.lines().collect();
    assert_eq!(ids, ["1", "2", "3"]);
    assert_eq!(e.manifest("3").name, "ens-2");
    let mut serve = e.serve(&["--slots", "3", "--until-idle"]);
    assert!(common::wait_child(&mut serve, 60).success());
    for (id, steps) in [("1", 5), ("2", 6), ("3", 7)] {
        assert_eq!(
            e.result(id)["acc"].as_u64(),
            Some(common::expected_acc(steps))
        );
    }
    // --slurm-arg without --backend slurm is refused.
    let o = e.run(&["submit", a.to_str().unwrap(), "--slurm-arg=--partition=x"]);
    assert_eq!(o.status.code(), Some(65));
}

#[test]
fn seed_scenes_submit_with_their_bed_files() {
    let e = Env::new();
    let jobs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../jobs");
    let mut n = 0;
    for f in std::fs::read_dir(&jobs).unwrap().flatten() {
        let p = f.path();
        if p.extension().and_then(|x| x.to_str()) != Some("json") {
            continue;
        }
        let id = e.submit(&p, &[]);
        let job = e.store().job(&id).unwrap();
        assert_eq!(
            std::fs::read(job.scene_path()).unwrap(),
            std::fs::read(&p).unwrap()
        );
        let text = std::fs::read_to_string(&p).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        for (_, rel) in spate_jobs::scene_file_refs(&v) {
            assert!(
                job.path().join(&rel).is_file(),
                "{}: {rel} not copied",
                p.display()
            );
        }
        n += 1;
    }
    assert!(n >= 1, "no seed scenes in {}", jobs.display());
    assert!(e.store().job("1").is_ok());
}

#[test]
fn show_and_watch_report_particles_splits_and_merges() {
    let e = Env::new();
    let sc = e.scene("refined", 5, 1, serde_json::json!({}));
    let id = e.submit(&sc, &[]);
    let mut serve = e.serve(&["--until-idle"]);
    let st = common::wait_child(&mut serve, 60);
    assert!(st.success(), "serve: {st}\n{}", e.serve_log());
    // the progress events a refining worker writes (splits and merges counted since t = 0);
    // the newest one counts, a line cut short by a crash is skipped
    let log = e.store().job(&id).expect("job").log_path();
    let mut text = std::fs::read_to_string(&log).unwrap_or_default();
    for (step, particles, splits, merges) in [(10, 4374, 0, 0), (20, 18786, 14412, 7)] {
        text.push_str(
            &serde_json::json!({"event": "progress", "step": step, "time": 0.1 * step as f64,
                "end_time": 5.0, "particles": particles, "splits": splits, "merges": merges})
            .to_string(),
        );
        text.push('\n');
    }
    text.push_str("{\"event\": \"progress\", \"particles\": 9");
    std::fs::write(&log, text).expect("write log");
    let show = e.ok(&["show", &id]);
    assert!(
        show.contains("particles  18786 particles (14412 splits, 7 merges so far)"),
        "{show}"
    );
    let watch = e.ok(&["watch", &id]);
    assert!(
        watch.contains("18786 particles (14412 splits, 7 merges so far)"),
        "{watch}"
    );
}
