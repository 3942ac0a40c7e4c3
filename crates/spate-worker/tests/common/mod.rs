//! Shared helpers of the worker's end-to-end tests: the real `spate-worker` binary, the test
//! scenes, uninterrupted reference runs, interruption loops with real signals, and
//! comparisons of final checkpoints and frames.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The worker binary built by cargo for these tests.
pub fn worker() -> &'static str {
    env!("CARGO_BIN_EXE_spate-worker")
}

/// A test scene in `tests/scenes/`.
pub fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenes")
        .join(format!("{name}.json"))
}

/// A small deterministic RNG (splitmix64); the seed is printed so a failure can be replayed
/// with `SPATE_TEST_SEED`.
pub struct Rng(u64);

impl Rng {
    /// Seeded from `SPATE_TEST_SEED` or the clock; prints the seed.
    pub fn new(label: &str) -> Rng {
        let seed = std::env::var("SPATE_TEST_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_nanos() as u64)
                    .unwrap_or(1)
            });
        eprintln!("{label}: SPATE_TEST_SEED={seed}");
        Rng(seed)
    }
    /// Next 64 random bits.
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `lo..hi`.
    pub fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next() % (hi - lo).max(1)
    }
}

/// A worker command in direct mode on `dir`, output captured.
pub fn cmd(scene_name: &str, dir: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(worker());
    c.arg("--scene")
        .arg(scene(scene_name))
        .arg("--dir")
        .arg(dir)
        .arg("-q")
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

/// Runs a command to its end; returns status and stderr.
pub fn output(mut c: Command) -> (ExitStatus, String) {
    let o = c.output().expect("run spate-worker");
    (o.status, String::from_utf8_lossy(&o.stderr).to_string())
}

/// Sends `sig` to `child`.
pub fn signal(child: &Child, sig: i32) {
    // SAFETY: plain kill(2) on our own child.
    unsafe {
        libc::kill(child.id() as libc::pid_t, sig);
    }
}

/// Sends `sig` to `child` as soon as `ready()` holds, polling every millisecond; panics
/// (naming `what`) if the child ends first or `ready` does not hold within 60 s. Tests stop
/// runs on an observed event rather than after a fixed sleep, which a fast machine outruns.
pub fn signal_when(child: &mut Child, sig: i32, what: &str, ready: impl Fn() -> bool) {
    let give_up = Instant::now() + Duration::from_secs(60);
    while !ready() {
        if let Some(st) = child.try_wait().expect("try_wait") {
            panic!("the run ended ({st}) before {what}: use a longer scene");
        }
        assert!(Instant::now() < give_up, "no {what} within 60 s");
        std::thread::sleep(Duration::from_millis(1));
    }
    signal(child, sig);
}

/// The durable `ckpt-*.spck` files in `dir/checkpoints`, oldest first (names sort by step).
pub fn durable_checkpoint_paths(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir.join("checkpoints"))
        .map(|rd| {
            rd.flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("ckpt-") && n.ends_with(".spck"))
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Number of durable `ckpt-*.spck` files in `dir/checkpoints`.
pub fn durable_checkpoints(dir: &Path) -> usize {
    durable_checkpoint_paths(dir).len()
}

/// Newest `ckpt-*.spck` in `dir/checkpoints`.
pub fn newest_checkpoint(dir: &Path) -> Option<PathBuf> {
    durable_checkpoint_paths(dir).pop()
}

/// All checkpoint files (name → bytes), temporary files included.
pub fn checkpoint_files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut m = BTreeMap::new();
    if let Ok(rd) = std::fs::read_dir(dir.join("checkpoints")) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            m.insert(name, std::fs::read(e.path()).unwrap_or_default());
        }
    }
    m
}

/// What a finished run leaves: the final checkpoint's bytes and every output file.
#[derive(Debug, Clone, PartialEq)]
pub struct Result_ {
    /// File name and bytes of the newest checkpoint (the final state).
    pub final_checkpoint: (String, Vec<u8>),
    /// `output/` file name → bytes (frames.csv and every frame).
    pub output: BTreeMap<String, Vec<u8>>,
}

/// Collects the result of a finished run in `dir`.
pub fn result(dir: &Path) -> Result_ {
    let ck = newest_checkpoint(dir).expect("a final checkpoint");
    let name = ck.file_name().unwrap().to_string_lossy().to_string();
    let bytes = std::fs::read(&ck).expect("read final checkpoint");
    let mut output = BTreeMap::new();
    for e in std::fs::read_dir(dir.join("output"))
        .expect("output dir")
        .flatten()
    {
        let n = e.file_name().to_string_lossy().to_string();
        output.insert(n, std::fs::read(e.path()).expect("read output"));
    }
    Result_ {
        final_checkpoint: (name, bytes),
        output,
    }
}

/// Asserts `got` is bit-identical to `want`, with a readable message.
pub fn assert_same(label: &str, got: &Result_, want: &Result_) {
    assert_eq!(
        got.final_checkpoint.0, want.final_checkpoint.0,
        "{label}: final checkpoint step differs"
    );
    assert!(
        got.final_checkpoint.1 == want.final_checkpoint.1,
        "{label}: final state is NOT bit-identical to the uninterrupted run ({})",
        got.final_checkpoint.0
    );
    let names = |r: &Result_| r.output.keys().cloned().collect::<Vec<_>>();
    assert_eq!(
        names(got),
        names(want),
        "{label}: output files differ (missing or extra frames)"
    );
    for (k, v) in &want.output {
        assert!(
            got.output.get(k) == Some(v),
            "{label}: output file {k} differs from the uninterrupted run"
        );
    }
    // frames.csv lists 0..n consecutively, each once
    let idx = String::from_utf8_lossy(&got.output["frames.csv"]).to_string();
    for (i, line) in idx.lines().skip(1).enumerate() {
        assert!(
            line.starts_with(&format!("{i},")),
            "{label}: frames.csv row {i} is {line:?}"
        );
    }
}

static REFS: OnceLock<Mutex<BTreeMap<String, Result_>>> = OnceLock::new();

/// The result of an uninterrupted run of `scene_name` with `extra` args (cached per process).
pub fn reference(scene_name: &str, extra: &[&str]) -> Result_ {
    let key = format!("{scene_name} {}", extra.join(" "));
    let map = REFS.get_or_init(|| Mutex::new(BTreeMap::new()));
    if let Some(r) = map.lock().unwrap().get(&key) {
        return r.clone();
    }
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("ref");
    let (st, err) = output(cmd(scene_name, &dir, extra));
    assert_eq!(
        st.code(),
        Some(0),
        "reference run of {scene_name} failed: {err}"
    );
    let r = result(&dir);
    map.lock().unwrap().insert(key, r.clone());
    r
}

/// Statistics of one interrupted trial.
#[derive(Debug, Default, Clone)]
pub struct Trial {
    /// Worker processes started.
    pub attempts: u32,
    /// Attempts that ended with exit 75 after a signal.
    pub interrupted: u32,
    /// Attempts that got two signals in a row.
    pub double_signals: u32,
    /// Seconds of checkpoint writing over seconds of attempt wall time (log-based).
    pub ckpt_fraction: f64,
    /// Attempts whose stop was answered mid-step from the state before the step (fast stop).
    pub mid_step: u32,
}

/// When the random delay before a signal starts counting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DelayFrom {
    /// From the spawn of the worker process (signals can land during its setup).
    Spawn,
    /// From the attempt's `start` event in `log.jsonl` (setup done, the steps begin).
    Start,
}

/// Number of `start` events in a run directory's log.
pub fn start_events(dir: &Path) -> usize {
    log_events(&dir.join("log.jsonl"))
        .iter()
        .filter(|e| e["event"] == "start")
        .count()
}

/// Runs `scene_name` in `dir` to the end, interrupting each attempt with a random stop
/// signal after a random delay in `delay_ms` (counted as `from` says), and resuming
/// (restart mode 2). Each attempt must exit 75 (interrupted) or 0 (done).
pub fn run_interrupted(
    scene_name: &str,
    dir: &Path,
    extra: &[&str],
    rng: &mut Rng,
    delay_ms: (u64, u64),
    max_interruptions: u32,
    from: DelayFrom,
) -> Trial {
    let mut t = Trial::default();
    loop {
        assert!(t.attempts < 60, "{scene_name}: too many attempts");
        let starts_before = start_events(dir);
        let mut c = cmd(scene_name, dir, extra);
        c.stdout(Stdio::null()).stderr(Stdio::piped());
        let mut child = c.spawn().expect("spawn worker");
        t.attempts += 1;
        let mut signalled = false;
        if t.interrupted < max_interruptions {
            if from == DelayFrom::Start {
                let give_up = Instant::now() + Duration::from_secs(60);
                while start_events(dir) == starts_before
                    && Instant::now() < give_up
                    && child.try_wait().expect("try_wait").is_none()
                {
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
            let delay = rng.range(delay_ms.0, delay_ms.1);
            let until = Instant::now() + Duration::from_millis(delay);
            while Instant::now() < until {
                if child.try_wait().expect("try_wait").is_some() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            if child.try_wait().expect("try_wait").is_none() {
                let sigs = [libc::SIGUSR1, libc::SIGTERM, libc::SIGINT];
                signal(&child, sigs[rng.range(0, 3) as usize]);
                signalled = true;
                if rng.range(0, 3) == 0 {
                    // a second signal while the first one's checkpoint is being written
                    std::thread::sleep(Duration::from_micros(rng.range(0, 3000)));
                    signal(&child, sigs[rng.range(0, 3) as usize]);
                    t.double_signals += 1;
                }
            }
        }
        let out = child.wait_with_output().expect("wait worker");
        let err = String::from_utf8_lossy(&out.stderr);
        match out.status.code() {
            Some(0) => break,
            Some(75) if signalled => t.interrupted += 1,
            other => panic!(
                "{scene_name}: attempt {} ended with {other:?} (signalled: {signalled}): {err}",
                t.attempts
            ),
        }
    }
    t.ckpt_fraction = checkpoint_time_fraction(&dir.join("log.jsonl"));
    t.mid_step = log_events(&dir.join("log.jsonl"))
        .iter()
        .filter(|e| {
            e["event"] == "end"
                && e["reason"]
                    .as_str()
                    .is_some_and(|r| r.contains("answered from the state before it"))
        })
        .count() as u32;
    t
}

/// Parses `log.jsonl` into JSON values.
pub fn log_events(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// Sum of checkpoint-write seconds over the sum of attempt wall seconds in a log.
pub fn checkpoint_time_fraction(log: &Path) -> f64 {
    let ev = log_events(log);
    let ck: f64 = ev
        .iter()
        .filter(|e| e["event"] == "checkpoint")
        .filter_map(|e| e["seconds"].as_f64())
        .sum();
    let wall: f64 = ev
        .iter()
        .filter(|e| e["event"] == "end")
        .filter_map(|e| e["wall_s"].as_f64())
        .sum();
    if wall > 0.0 {
        ck / wall
    } else {
        0.0
    }
}

/// Resumes the checkpoint `fixture/ckpt` (written by an earlier version, step `step`) with
/// this build's worker in a fresh run folder, beside the frames the earlier run had written
/// (`fixture/output`). Checks that the run resumed from that checkpoint (its start event: a
/// fresh start would end the same) and that every frame was written again byte for byte.
/// Returns the folder (kept alive by the `TempDir`) and the newest checkpoint path.
pub fn resume_fixture(fixture: &Path, ckpt: &str, step: u64) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("run");
    std::fs::create_dir_all(dir.join("checkpoints")).expect("mkdir");
    std::fs::copy(fixture.join(ckpt), dir.join("checkpoints").join(ckpt)).expect("copy");
    // the resume cuts back the frames after the checkpoint and writes them again
    std::fs::create_dir_all(dir.join("output")).expect("mkdir");
    let frames = fixture.join("output");
    let names: Vec<_> = std::fs::read_dir(&frames)
        .expect("fixture frames")
        .flatten()
        .map(|e| e.file_name())
        .collect();
    for name in &names {
        std::fs::copy(frames.join(name), dir.join("output").join(name)).expect("copy frame");
    }
    let mut c = Command::new(worker());
    c.arg("--scene")
        .arg(fixture.join("scene.json"))
        .arg("--dir")
        .arg(&dir)
        .args(["-q", "--restart", "1"]);
    let (status, stderr) = output(c);
    assert_eq!(status.code(), Some(0), "{stderr}");
    let start = log_events(&dir.join("log.jsonl"))
        .into_iter()
        .find(|e| e["event"] == "start")
        .expect("a start event");
    assert_eq!(start["step"], step, "{start}");
    assert!(
        start["resumed_from"]
            .as_str()
            .is_some_and(|f| f.ends_with(ckpt)),
        "{start}"
    );
    for name in &names {
        let new = std::fs::read(dir.join("output").join(name)).expect("resumed frame");
        let old = std::fs::read(frames.join(name)).expect("fixture frame");
        assert!(
            new == old,
            "{name:?} differs from the one the fixture's run wrote"
        );
    }
    let last = newest_checkpoint(&dir).expect("a final checkpoint");
    (tmp, last)
}
