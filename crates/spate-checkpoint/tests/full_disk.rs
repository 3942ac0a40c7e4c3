//! A full disk during a save: the save fails with an I/O error, no partial checkpoint or
//! temporary file is left, and the older checkpoints still load.
//!
//! The disk is "filled" with `RLIMIT_FSIZE` in a child process (this test binary re-run on
//! one ignored test): with `SIGXFSZ` ignored, a write past the limit returns `EFBIG`, which
//! is what a writer sees from a real full disk (`ENOSPC`) as far as error handling goes.
#![cfg(target_os = "linux")]

use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::Command;

use serde::{Deserialize, Serialize};
use spate_checkpoint::{CheckpointMeta, CheckpointStore, Expect};

const CHILD_ENV: &str = "SPATE_CKPT_FULL_DISK_DIR";
const LIMIT: u64 = 256 * 1024;

#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct State {
    x: Vec<f64>,
}

fn meta(step: u64) -> CheckpointMeta {
    CheckpointMeta {
        solver_version: "test".into(),
        scene_hash: [3; 32],
        model_tag: "1d".into(),
        step,
        time: step as f64,
    }
}

fn small(step: u64) -> State {
    State {
        x: vec![step as f64; 1000],
    }
}

#[test]
fn full_disk_fails_with_io_error_and_keeps_older_checkpoints() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = CheckpointStore::new(dir.path(), 3);
    store.save(&meta(1), &small(1)).expect("save 1");
    store.save(&meta(2), &small(2)).expect("save 2");
    let before: Vec<(String, Vec<u8>)> = snapshot(dir.path());

    let exe = std::env::current_exe().expect("current_exe");
    let mut cmd = Command::new(exe);
    cmd.args([
        "--exact",
        // the test's full name in this binary (tests/integration.rs: `mod full_disk;`)
        "full_disk::full_disk_child",
        "--ignored",
        "--nocapture",
        "--test-threads=1",
    ])
    .env(CHILD_ENV, dir.path());
    // SAFETY: only async-signal-safe calls (setrlimit, signal) between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: LIMIT as libc::rlim_t,
                rlim_max: LIMIT as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::signal(libc::SIGXFSZ, libc::SIG_IGN) == libc::SIG_ERR {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let out = cmd.output().expect("run child");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "child failed:\n{stdout}\n{stderr}");
    assert!(
        stdout.contains("1 passed"),
        "child did not run the test:\n{stdout}"
    );
    assert!(
        stdout.contains("full-disk error:"),
        "child printed no error:\n{stdout}"
    );

    // Nothing new, nothing changed, nothing left over.
    assert_eq!(snapshot(dir.path()), before);
    let loaded = store
        .load_latest::<State>(&Expect::new([3; 32], "1d"))
        .expect("load")
        .expect("some");
    assert_eq!(loaded.meta.step, 2);
    assert_eq!(loaded.value, small(2));
    assert!(loaded.warnings.is_empty());
}

/// Runs only inside the child started above (it needs the file-size limit).
#[test]
#[ignore = "child half of full_disk_fails_with_io_error_and_keeps_older_checkpoints"]
fn full_disk_child() {
    let Some(dir) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let store = CheckpointStore::new(Path::new(&dir), 3);
    let big = State {
        x: vec![1.0; (4 * LIMIT / 8) as usize],
    };
    let err = store
        .save(&meta(3), &big)
        .expect_err("save must fail past RLIMIT_FSIZE");
    println!("full-disk error: {err}");
    assert!(err.is_io(), "not an I/O error: {err}");
    let efbig = std::error::Error::source(&err)
        .and_then(|s| s.downcast_ref::<std::io::Error>())
        .and_then(|e| e.raw_os_error());
    assert_eq!(efbig, Some(libc::EFBIG), "{err}");
    assert!(
        err.to_string().contains(".ckpt-000000000003.spck.tmp-"),
        "{err}"
    );
}

fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .expect("read_dir")
        .map(|e| {
            let e = e.expect("entry");
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).expect("read"),
            )
        })
        .collect();
    v.sort();
    v
}
