//! Fault injection with the real binary: SIGKILL during a checkpoint write, a full disk
//! (RLIMIT_FSIZE), damaged / foreign / newer checkpoints, restart-mode refusals, bad input
//! and a numerical failure — each with its exit code, its message, and the old checkpoints
//! intact.

use crate::common;

use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::*;
use spate_checkpoint::{CheckpointStore, Expect};

/// What a run of `scene_name` expects of its checkpoints.
fn expect_for(scene_name: &str) -> Expect {
    let path = scene(scene_name);
    let s = spate_scene::Scene::from_path(&path).expect("scene");
    let base = path.parent().expect("scene folder");
    let hash = spate_scene::scene_hash(&s, base).expect("hash");
    let tag = match s.build(base).expect("build") {
        spate_scene::Simulation::D1(r) => r.solver.model().tag(1),
        spate_scene::Simulation::D2(r) => r.solver.model().tag(2),
    };
    Expect::new(hash, tag)
}

/// The scene of the tests that stop a run part-way (long enough not to end first).
const STOPPABLE: &str = "wet-1d-stoppable";

/// Runs `scene_name` in `dir`, stops it with SIGTERM once it has written `checkpoints`
/// durable checkpoints, and expects exit 75.
fn run_and_stop(scene_name: &str, dir: &Path, extra: &[&str], checkpoints: usize) {
    let mut c = cmd(scene_name, dir, extra);
    c.stdout(Stdio::null());
    let mut child = c.spawn().expect("spawn");
    signal_when(&mut child, libc::SIGTERM, "the checkpoints", || {
        durable_checkpoints(dir) >= checkpoints
    });
    let o = child.wait_with_output().expect("wait");
    assert_eq!(
        o.status.code(),
        Some(75),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read_dir").flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).expect("copy");
        }
    }
}

#[test]
fn sigkill_during_checkpoint_write_leaves_a_loadable_checkpoint() {
    let want = reference("thacker-2d", &[]);
    let expect = expect_for("thacker-2d");
    let mut mid_write = 0;
    let trials = 4;
    for i in 0..trials {
        let tmp = tempfile::tempdir().expect("tempdir");
        let dir = tmp.path().join("run");
        let ck = dir.join("checkpoints");
        let mut c = cmd("thacker-2d", &dir, &["--checkpoint-every", "0s"]);
        c.stdout(Stdio::null()).stderr(Stdio::null());
        let mut child = c.spawn().expect("spawn");
        // wait for the (2i+1)-th write (a temporary file) after two durable checkpoints, then SIGKILL
        let t0 = Instant::now();
        let mut killed = false;
        let mut seen = 0;
        let mut was_writing = false;
        while t0.elapsed() < Duration::from_secs(20) {
            if child.try_wait().expect("try_wait").is_some() {
                break;
            }
            let names: Vec<String> = std::fs::read_dir(&ck)
                .map(|rd| {
                    rd.flatten()
                        .map(|e| e.file_name().to_string_lossy().to_string())
                        .collect()
                })
                .unwrap_or_default();
            let durable = names.iter().filter(|n| n.starts_with("ckpt-")).count();
            let writing = names.iter().any(|n| n.contains(".tmp-"));
            if writing && !was_writing && durable >= 2 {
                seen += 1; // a new write began
                if seen > 2 * i {
                    signal(&child, libc::SIGKILL);
                    killed = true;
                    break;
                }
            }
            was_writing = writing;
        }
        let st = child.wait().expect("wait");
        assert!(killed, "trial {i}: never saw a checkpoint being written");
        assert_eq!(st.signal(), Some(libc::SIGKILL), "trial {i}");
        let left: Vec<String> = checkpoint_files(&dir).into_keys().collect();
        if left.iter().any(|n| n.contains(".tmp-")) {
            mid_write += 1; // killed while the temporary file was being written
        }
        let store = CheckpointStore::new(&ck, 3);
        let loaded = store
            .load_latest::<spate_sph::State<2>>(&expect)
            .expect("load after SIGKILL")
            .expect("a checkpoint");
        assert!(
            loaded.warnings.is_empty(),
            "trial {i}: {:?}",
            loaded.warnings
        );
        // and the run resumes from it to the same bits
        let (st, err) = output(cmd("thacker-2d", &dir, &[]));
        assert_eq!(st.code(), Some(0), "{err}");
        assert_same(&format!("SIGKILL trial {i}"), &result(&dir), &want);
        assert!(
            !checkpoint_files(&dir).keys().any(|n| n.contains(".tmp-")),
            "the resumed run removes stale temporary files"
        );
    }
    eprintln!("SIGKILL: {trials} trials, {mid_write} killed with a temporary file on disk");
    assert!(mid_write >= 1, "no kill landed during a write");
}

/// Runs the worker with a file-size limit of `limit` bytes (SIGXFSZ: the worker ignores it).
fn run_with_fsize_limit(scene_name: &str, dir: &Path, extra: &[&str], limit: u64) -> (i32, String) {
    let mut c = cmd(scene_name, dir, extra);
    // SAFETY: only setrlimit (async-signal-safe) between fork and exec.
    unsafe {
        c.pre_exec(move || {
            let r = libc::rlimit {
                rlim_cur: limit,
                rlim_max: limit,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &r) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let (st, err) = output(c);
    (st.code().unwrap_or(-1), err)
}

#[test]
fn full_disk_gives_exit_74_and_keeps_old_checkpoints() {
    let want = reference(STOPPABLE, &[]);
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("run");
    run_and_stop(STOPPABLE, &dir, &["--checkpoint-every-sim", "5"], 1);
    let before = checkpoint_files(&dir);
    assert!(!before.is_empty());
    // every checkpoint of this scene is ~100 kB: a 64 kB limit makes the next one fail
    let (code, err) =
        run_with_fsize_limit(STOPPABLE, &dir, &["--checkpoint-every", "0s"], 64 * 1024);
    assert_eq!(code, 74, "{err}");
    assert!(err.contains("File too large"), "{err}");
    assert!(
        err.contains(&dir.display().to_string()),
        "names the file: {err}"
    );
    assert_eq!(
        checkpoint_files(&dir),
        before,
        "old checkpoints untouched, no temp file left"
    );
    // a fresh run on a full disk fails the same way
    let fresh = tmp.path().join("fresh");
    let (code, err) = run_with_fsize_limit(STOPPABLE, &fresh, &[], 4 * 1024);
    assert_eq!(code, 74, "{err}");
    // space again: the run resumes and ends bit-identical
    let (st, err) = output(cmd(STOPPABLE, &dir, &[]));
    assert_eq!(st.code(), Some(0), "{err}");
    assert_same("after full disk", &result(&dir), &want);
}

/// A run of the stoppable scene stopped after a few checkpoints, to damage in various ways.
fn stopped_run(root: &Path) -> std::path::PathBuf {
    let dir = root.join("base");
    run_and_stop(STOPPABLE, &dir, &["--checkpoint-every-sim", "2.5"], 2);
    let n = durable_checkpoints(&dir);
    assert!(n >= 2, "need two checkpoints, have {n}");
    dir
}

fn damage_newest(dir: &Path, how: &str) -> std::path::PathBuf {
    let p = newest_checkpoint(dir).expect("newest");
    let mut b = std::fs::read(&p).expect("read");
    match how {
        "truncate" => b.truncate(b.len() / 2),
        "flip" => {
            let i = b.len() - 100;
            b[i] ^= 0x10;
        }
        "magic" => b = b"this is not a checkpoint at all\n".to_vec(),
        _ => unreachable!(),
    }
    std::fs::write(&p, b).expect("write");
    p
}

#[test]
fn damaged_newest_checkpoint_falls_back_with_a_clear_warning() {
    let want = reference(STOPPABLE, &[]);
    let tmp = tempfile::tempdir().expect("tempdir");
    let base = stopped_run(tmp.path());
    for (how, says) in [
        ("truncate", "is truncated"),
        ("flip", "payload CRC-32"),
        ("magic", "is not a Spate checkpoint"),
    ] {
        let dir = tmp.path().join(how);
        copy_dir(&base, &dir);
        let bad = damage_newest(&dir, how);
        let (st, err) = output(cmd(STOPPABLE, &dir, &[]));
        assert_eq!(st.code(), Some(0), "{how}: {err}");
        let name = bad.display().to_string();
        assert!(
            err.contains(&name) && err.contains(says),
            "{how}: warning names file and reason: {err}"
        );
        assert!(err.contains("falling back"), "{how}: {err}");
        let mut aside = bad.clone().into_os_string();
        aside.push(".damaged");
        assert!(Path::new(&aside).exists(), "{how}: damaged file kept aside");
        let log = std::fs::read_to_string(dir.join("log.jsonl")).expect("log");
        assert!(
            log.contains("\"event\":\"checkpoint_fallback\""),
            "{how}: fallback in log.jsonl"
        );
        assert_same(&format!("fallback after {how}"), &result(&dir), &want);
    }
}

#[test]
fn unloadable_foreign_and_newer_checkpoints_are_refused_with_exit_65() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let base = stopped_run(tmp.path());

    // every file damaged: refuse, list every file, never start from scratch
    let dir = tmp.path().join("all-damaged");
    copy_dir(&base, &dir);
    let files: Vec<_> = checkpoint_files(&dir).into_keys().collect();
    for f in &files {
        std::fs::write(dir.join("checkpoints").join(f), b"junk").expect("write");
    }
    let before = checkpoint_files(&dir);
    let (st, err) = output(cmd(STOPPABLE, &dir, &[]));
    assert_eq!(st.code(), Some(65), "{err}");
    assert!(err.contains("none can be loaded"), "{err}");
    for f in &files {
        assert!(err.contains(f.as_str()), "names {f}: {err}");
    }
    assert_eq!(checkpoint_files(&dir), before, "nothing touched");

    // checkpoints of another scene
    let other = tmp.path().join("other");
    let (st, err) = output(cmd("dry-1d", &other, &[]));
    assert_eq!(st.code(), Some(0), "{err}");
    let dir = tmp.path().join("foreign");
    copy_dir(&base, &dir);
    std::fs::remove_dir_all(dir.join("checkpoints")).expect("rm");
    copy_dir(&other.join("checkpoints"), &dir.join("checkpoints"));
    let before = checkpoint_files(&dir);
    let (st, err) = output(cmd(STOPPABLE, &dir, &[]));
    assert_eq!(st.code(), Some(65), "{err}");
    assert!(err.contains("belongs to another scene"), "{err}");
    assert_eq!(checkpoint_files(&dir), before, "nothing touched");

    // a newer format version (intact file, header CRC fixed up)
    let dir = tmp.path().join("newer");
    copy_dir(&base, &dir);
    let p = newest_checkpoint(&dir).expect("newest");
    let mut b = std::fs::read(&p).expect("read");
    let newer = spate_checkpoint::FORMAT_VERSION + 1;
    b[8..12].copy_from_slice(&newer.to_le_bytes());
    let h = u32::from_le_bytes([b[12], b[13], b[14], b[15]]) as usize;
    let crc = crc32fast::hash(&b[..h - 4]);
    b[h - 4..h].copy_from_slice(&crc.to_le_bytes());
    std::fs::write(&p, &b).expect("write");
    let (st, err) = output(cmd(STOPPABLE, &dir, &[]));
    assert_eq!(st.code(), Some(65), "{err}");
    assert!(
        err.contains(&format!("format version {newer}")) && err.contains("upgrade spate"),
        "{err}"
    );
    assert!(p.exists(), "the newer file is kept");
}

#[test]
fn restart_modes() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let base = stopped_run(tmp.path());
    let before = checkpoint_files(&base);
    // 0: refuses existing checkpoints
    let (st, err) = output(cmd(STOPPABLE, &base, &["--restart", "0"]));
    assert_eq!(st.code(), Some(65), "{err}");
    assert!(err.contains("--force"), "{err}");
    assert_eq!(checkpoint_files(&base), before);
    // 1: needs a checkpoint
    let empty = tmp.path().join("empty");
    let (st, err) = output(cmd(STOPPABLE, &empty, &["--restart", "1"]));
    assert_eq!(st.code(), Some(65), "{err}");
    assert!(err.contains("no checkpoint"), "{err}");
    // 1: resumes from the newest
    let dir = tmp.path().join("r1");
    copy_dir(&base, &dir);
    let (st, err) = output(cmd(STOPPABLE, &dir, &["--restart", "1"]));
    assert_eq!(st.code(), Some(0), "{err}");
    assert_same("restart 1", &result(&dir), &reference(STOPPABLE, &[]));
    // 0 --force: starts over
    let (st, err) = output(cmd(STOPPABLE, &dir, &["--restart", "0", "--force"]));
    assert_eq!(st.code(), Some(0), "{err}");
    assert_same(
        "restart 0 --force",
        &result(&dir),
        &reference(STOPPABLE, &[]),
    );
    let starts = log_events(&dir.join("log.jsonl"))
        .into_iter()
        .filter(|e| e["event"] == "start")
        .collect::<Vec<_>>();
    assert_eq!(
        starts.last().map(|e| e["step"].clone()),
        Some(serde_json::json!(0))
    );
}

#[test]
fn bad_scene_and_arguments_give_exit_65() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(scene("wet-1d")).expect("scene");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v["numerics"]["time_step"]["courant"] = serde_json::json!(3.0);
    let bad = tmp.path().join("bad.json");
    std::fs::write(&bad, v.to_string()).expect("write");
    let o = std::process::Command::new(worker())
        .args(["--scene"])
        .arg(&bad)
        .arg("--dir")
        .arg(tmp.path().join("run"))
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(65), "{err}");
    assert!(
        err.contains("numerics.time_step.courant") && err.contains("bad.json"),
        "{err}"
    );

    let o = std::process::Command::new(worker())
        .args(["--scene", "/nonexistent/scene.json", "--dir"])
        .arg(tmp.path().join("run2"))
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(65), "{err}");
    assert!(err.contains("/nonexistent/scene.json"), "{err}");

    for args in [
        vec!["--scene", "x.json"],
        vec!["--job", "a", "--scene", "x.json", "--dir", "d"],
        vec!["--scene", "x.json", "--dir", "d", "--budget", "soon"],
        vec!["--bogus"],
    ] {
        let o = std::process::Command::new(worker())
            .args(&args)
            .current_dir(tmp.path())
            .output()
            .expect("run");
        assert_eq!(
            o.status.code(),
            Some(65),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let o = std::process::Command::new(worker())
        .args(["--job", "/nonexistent/job"])
        .output()
        .expect("run");
    assert!(matches!(o.status.code(), Some(65) | Some(74)), "{o:?}");
}

#[test]
fn numerical_failure_gives_exit_70_with_diagnostic_and_keeps_checkpoint() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(scene("wet-1d")).expect("scene");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    // a time-step floor above the Courant step: the first step collapses
    v["numerics"]["time_step"]["min"] = serde_json::json!(1.0);
    let sc = tmp.path().join("collapse.json");
    std::fs::write(&sc, v.to_string()).expect("write");
    let dir = tmp.path().join("run");
    let o = std::process::Command::new(worker())
        .arg("--scene")
        .arg(&sc)
        .arg("--dir")
        .arg(&dir)
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(70), "{err}");
    assert!(err.contains("fell below the floor"), "diagnostic: {err}");
    assert!(err.contains("last good checkpoint"), "{err}");
    let ck = newest_checkpoint(&dir).expect("the initial checkpoint is kept");
    spate_checkpoint::verify(&ck).expect("and it is intact");
    let end = log_events(&dir.join("log.jsonl"))
        .into_iter()
        .rfind(|e| e["event"] == "end")
        .expect("end event");
    assert_eq!(end["exit_code"], 70);
    assert!(end["reason"]
        .as_str()
        .unwrap_or("")
        .contains("fell below the floor"));
}
