//! Helpers shared by the end-to-end tests: run the real `spate` binary against a temporary
//! store, with the fake worker (examples/fake-worker.rs) standing in for `spate-worker`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use spate_jobs::{JobState, Manifest, Store};

/// The `spate` binary under test.
pub fn spate_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_spate"))
}

/// The fake worker, built by `cargo test` as an example next to the binaries.
pub fn fake_worker() -> PathBuf {
    let p = spate_bin()
        .parent()
        .expect("bin dir")
        .join("examples")
        .join("fake-worker");
    assert!(
        p.is_file(),
        "fake worker not built at {} (cargo test builds examples)",
        p.display()
    );
    p
}

/// A temporary store and scene folder.
pub struct Env {
    pub tmp: tempfile::TempDir,
    pub home: PathBuf,
}

impl Env {
    pub fn new() -> Env {
        let tmp = tempfile::tempdir().expect("tempdir");
        let home = tmp.path().join("store");
        Env { tmp, home }
    }

    pub fn store(&self) -> Store {
        Store::at(&self.home)
    }

    /// A `spate` command on this store, with the fake worker as `$SPATE_WORKER`.
    pub fn cmd(&self, args: &[&str]) -> Command {
        let mut c = Command::new(spate_bin());
        c.args(args)
            .env("SPATE_HOME", &self.home)
            .env("SPATE_WORKER", fake_worker())
            .stdin(Stdio::null());
        c
    }

    /// Runs `spate ARGS` and returns its output.
    pub fn run(&self, args: &[&str]) -> Output {
        self.cmd(args).output().expect("run spate")
    }

    /// Runs `spate ARGS`, asserts success, returns stdout.
    pub fn ok(&self, args: &[&str]) -> String {
        let o = self.run(args);
        assert!(
            o.status.success(),
            "spate {args:?} failed: {}\nstdout: {}\nstderr: {}",
            o.status,
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).to_string()
    }

    /// Writes a fake scene with `steps` steps of `step_ms` and extra fake fields.
    pub fn scene(&self, name: &str, steps: u64, step_ms: u64, extra: serde_json::Value) -> PathBuf {
        let dir = self.tmp.path().join("scenes");
        std::fs::create_dir_all(&dir).expect("scene dir");
        let mut fake = serde_json::json!({"steps": steps, "step_ms": step_ms, "dt": 0.01});
        if let (Some(f), Some(e)) = (fake.as_object_mut(), extra.as_object()) {
            for (k, v) in e {
                f.insert(k.clone(), v.clone());
            }
        }
        let p = dir.join(format!("{name}.json"));
        std::fs::write(
            &p,
            serde_json::json!({"name": name, "fake": fake}).to_string(),
        )
        .expect("write scene");
        p
    }

    /// Submits a scene, returns the job id.
    pub fn submit(&self, scene: &Path, extra: &[&str]) -> String {
        let s = scene.to_str().expect("utf8");
        let mut args = vec!["submit", s];
        args.extend_from_slice(extra);
        self.ok(&args).trim().to_string()
    }

    pub fn manifest(&self, id: &str) -> Manifest {
        self.store()
            .job(id)
            .expect("job")
            .manifest()
            .expect("manifest")
    }

    /// Starts `spate serve` with extra arguments.
    pub fn serve(&self, extra: &[&str]) -> Child {
        let mut args = vec!["serve", "--poll-ms", "100"];
        args.extend_from_slice(extra);
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.tmp.path().join("serve.log"))
            .expect("serve log");
        let log2 = log.try_clone().expect("clone");
        self.cmd(&args)
            .stdout(log)
            .stderr(log2)
            .spawn()
            .expect("spawn serve")
    }

    /// Starts `spate serve` with another worker binary.
    pub fn serve_with_worker(&self, worker: &Path, extra: &[&str]) -> Child {
        let mut args = vec!["serve", "--poll-ms", "100"];
        args.extend_from_slice(extra);
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.tmp.path().join("serve.log"))
            .expect("serve log");
        let log2 = log.try_clone().expect("clone");
        self.cmd(&args)
            .env("SPATE_WORKER", worker)
            .stdout(log)
            .stderr(log2)
            .spawn()
            .expect("spawn serve")
    }

    pub fn serve_log(&self) -> String {
        std::fs::read_to_string(self.tmp.path().join("serve.log")).unwrap_or_default()
    }

    /// Waits until `pred(manifest)` or panics after `secs`.
    pub fn wait_for(
        &self,
        id: &str,
        secs: u64,
        what: &str,
        pred: impl Fn(&Manifest) -> bool,
    ) -> Manifest {
        let t0 = Instant::now();
        loop {
            if let Ok(m) = self.store().job(id).and_then(|j| j.manifest()) {
                if pred(&m) {
                    return m;
                }
                if t0.elapsed() > Duration::from_secs(secs) {
                    panic!(
                        "job {id}: timed out after {secs} s waiting for {what}; manifest: {}\nserve log:\n{}",
                        serde_json::to_string_pretty(&m).unwrap_or_default(),
                        self.serve_log()
                    );
                }
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    pub fn wait_state(&self, id: &str, st: JobState, secs: u64) -> Manifest {
        self.wait_for(id, secs, st.as_str(), |m| m.state == st)
    }

    /// The fake worker's final result of a job.
    pub fn result(&self, id: &str) -> serde_json::Value {
        let p = self
            .store()
            .job(id)
            .expect("job")
            .output_dir()
            .join("result.json");
        let t = std::fs::read_to_string(&p)
            .unwrap_or_else(|e| panic!("no result {}: {e}", p.display()));
        serde_json::from_str(&t).expect("result json")
    }
}

/// The fake worker's result for an uninterrupted run of `steps` steps.
pub fn expected_acc(steps: u64) -> u64 {
    let mut acc = 0u64;
    for step in 0..steps {
        acc = (acc ^ step)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .rotate_left(17)
            .wrapping_add(step);
    }
    acc
}

/// Waits for a child to exit, killing it after `secs`.
pub fn wait_child(c: &mut Child, secs: u64) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Ok(Some(s)) = c.try_wait() {
            return s;
        }
        if t0.elapsed() > Duration::from_secs(secs) {
            let _ = c.kill();
            panic!("process {} did not exit within {secs} s", c.id());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Sends a signal to a pid.
pub fn kill(pid: u32, sig: i32) {
    // SAFETY: plain kill(2) on a pid of a test's own child.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

/// The real `spate-worker` binary: `$SPATE_REAL_WORKER`, else next to `spate` (built by
/// `cargo test --workspace` / `cargo build -p spate-worker`). Panics with the build command
/// when it is missing: the real-worker tests must never pass without it.
pub fn real_worker() -> PathBuf {
    let p = std::env::var_os("SPATE_REAL_WORKER")
        .map(PathBuf::from)
        .unwrap_or_else(|| spate_bin().parent().expect("bin dir").join("spate-worker"));
    assert!(
        p.is_file(),
        "the real spate-worker is not built at {} (run `cargo build -p spate-worker` or `cargo test --workspace`, or set SPATE_REAL_WORKER)",
        p.display()
    );
    p
}

/// The scene the real-worker tests run: a few seconds of work.
pub fn real_scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/real-wet-1d-fine.json")
}

/// Runs the real worker uninterrupted on `scene` in `dir`; returns `dir/output`.
pub fn real_reference(worker: &Path, scene: &Path, dir: &Path) -> PathBuf {
    let st = Command::new(worker)
        .arg("--scene")
        .arg(scene)
        .arg("--dir")
        .arg(dir)
        .arg("-q")
        .status()
        .expect("run spate-worker");
    assert!(st.success(), "uninterrupted reference run failed: {st}");
    dir.join("output")
}

/// [`real_reference`], also returning the CPU seconds (user + system, all threads) the
/// worker used, from `wait4` on that one child: unlike wall time, this hardly depends on
/// what else the machine is doing.
#[allow(clippy::zombie_processes)] // reaped by wait4, which clippy does not see
pub fn real_reference_cpu(worker: &Path, scene: &Path, dir: &Path) -> (PathBuf, f64) {
    let child = Command::new(worker)
        .arg("--scene")
        .arg(scene)
        .arg("--dir")
        .arg(dir)
        .arg("-q")
        .spawn()
        .expect("run spate-worker");
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: rusage is plain data; wait4 fills it for our own child, which nothing else waits for
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4: {}", std::io::Error::last_os_error());
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "uninterrupted reference run failed: wait status {status}"
    );
    let secs = |t: libc::timeval| t.tv_sec as f64 + 1e-6 * t.tv_usec as f64;
    (
        dir.join("output"),
        secs(usage.ru_utime) + secs(usage.ru_stime),
    )
}

/// Number of `start` events in a job's log.
pub fn start_events(e: &Env, id: &str) -> usize {
    let p = e.store().job(id).expect("job").log_path();
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .lines()
        .filter(|l| l.contains("\"event\":\"start\""))
        .count()
}

/// Every file under `root`, recursively (sub-folders such as `plots/` included), as sorted
/// paths relative to `root` with `/` separators; hidden names (`.tmp` files) are skipped.
pub fn output_tree(root: &Path) -> Vec<String> {
    fn walk(root: &Path, d: &Path, out: &mut Vec<String>) {
        let entries = std::fs::read_dir(d).unwrap_or_else(|e| panic!("{}: {e}", d.display()));
        for f in entries.flatten() {
            if f.file_name().to_string_lossy().starts_with('.') {
                continue;
            }
            let p = f.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).expect("under the root");
                let parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                out.push(parts.join("/"));
            }
        }
    }
    let mut v = Vec::new();
    walk(root, root, &mut v);
    v.sort();
    v
}

/// Asserts the two output trees hold the same files (recursively: `plots/` and any other
/// sub-folder included) with the same bytes; names the first file that is missing, extra or
/// different, and for a difference the first differing byte.
pub fn same_outputs(reference: &Path, got: &Path) {
    let (a, b) = (output_tree(reference), output_tree(got));
    assert!(!a.is_empty(), "reference run wrote no output");
    if let Some(n) = a.iter().find(|n| !b.contains(n)) {
        panic!(
            "{n} is missing from {} (a frame or plot missing)\nreference: {a:?}\ngot: {b:?}",
            got.display()
        );
    }
    if let Some(n) = b.iter().find(|n| !a.contains(n)) {
        panic!(
            "{n} is in {} but not in the uninterrupted run (written twice or stale)\nreference: {a:?}\ngot: {b:?}",
            got.display()
        );
    }
    for n in &a {
        let x = std::fs::read(reference.join(n)).expect("read");
        let y = std::fs::read(got.join(n)).expect("read");
        if x != y {
            let at = x
                .iter()
                .zip(&y)
                .position(|(p, q)| p != q)
                .unwrap_or(x.len().min(y.len()));
            panic!(
                "{n} differs from the uninterrupted run: {} vs {} bytes, first difference at byte {at}",
                x.len(),
                y.len()
            );
        }
    }
}
