//! Runs interrupted at random moments by real signals (SIGUSR1, SIGTERM, SIGINT, sometimes
//! two in a row) and resumed until done end bit-identical to the uninterrupted run: the
//! final checkpoint (header + full `State<D>` payload) byte for byte, and every output file
//! (frames.csv and each frame) byte for byte — so no frame is missing or written twice.
//!
//! Half of the trials checkpoint after every step (`--checkpoint-every 0s`), so that most
//! of the wall time is spent writing checkpoints and most signals land during a write; the
//! test prints the measured fraction.

use crate::common;

use common::*;

/// One family of trials: `n` runs of `scene` with `extra` options, each interrupted up to
/// `max_int` times after a random delay in `delay_ms`.
fn trials(scene: &str, extra: &[&str], n: u32, delay_ms: (u64, u64), max_int: u32) -> u32 {
    trials_from(scene, extra, n, delay_ms, max_int, DelayFrom::Spawn)
}

/// [`trials`] with the delays counted as `from` says.
fn trials_from(
    scene: &str,
    extra: &[&str],
    n: u32,
    delay_ms: (u64, u64),
    max_int: u32,
    from: DelayFrom,
) -> u32 {
    let want = reference(scene, &[]);
    // Signals must land while the run is going on whatever the build and machine speed:
    // cap the random delays at 60 % of an uninterrupted run with the same options (counted
    // from its start event when the delays are).
    let probe = tempfile::tempdir().expect("tempdir");
    let t0 = std::time::Instant::now();
    let (st, err) = output(cmd(scene, &probe.path().join("probe"), extra));
    assert_eq!(
        st.code(),
        Some(0),
        "uninterrupted {scene} run failed: {err}"
    );
    let mut run_ms = t0.elapsed().as_millis() as u64;
    if from == DelayFrom::Start {
        run_ms = stepping_ms(&probe.path().join("probe")).unwrap_or(run_ms);
    }
    let hi = delay_ms.1.min(run_ms * 6 / 10).max(10);
    let delay_ms = (delay_ms.0.min(hi / 3).max(2), hi);
    let mut rng = Rng::new(&format!("{scene} {extra:?}"));
    let (mut ints, mut doubles, mut attempts, mut frac, mut mid) = (0, 0, 0, 0.0, 0);
    for i in 0..n {
        let tmp = tempfile::tempdir().expect("tempdir");
        let dir = tmp.path().join("run");
        let t = run_interrupted(scene, &dir, extra, &mut rng, delay_ms, max_int, from);
        let got = result(&dir);
        assert_same(&format!("{scene} {extra:?} trial {i}"), &got, &want);
        ints += t.interrupted;
        doubles += t.double_signals;
        attempts += t.attempts;
        frac += t.ckpt_fraction;
        mid += t.mid_step;
    }
    eprintln!(
        "{scene} {extra:?}: {n} trials bit-identical, {attempts} attempts, {ints} interruptions \
         ({doubles} with a second signal, {mid} answered mid-step), {:.0} % of wall time in \
         checkpoint writes",
        100.0 * frac / n as f64
    );
    assert!(
        ints >= n,
        "{scene}: too few interruptions landed ({ints} in {n} trials)"
    );
    mid
}

/// Milliseconds from the `start` event to the `end` event of a finished run's log.
fn stepping_ms(dir: &std::path::Path) -> Option<u64> {
    let ev = log_events(&dir.join("log.jsonl"));
    let ts = |name: &str| {
        ev.iter()
            .find(|e| e["event"] == name)
            .and_then(|e| e["ts"].as_str())
            .and_then(clock_ms)
    };
    Some(ts("end")?.saturating_sub(ts("start")?))
}

/// Milliseconds since midnight of an RFC 3339 UTC time stamp `...THH:MM:SS.mmmZ` (the runs
/// here last seconds; a run across midnight gives `None`).
fn clock_ms(t: &str) -> Option<u64> {
    let clock = t.split('T').nth(1)?.trim_end_matches('Z');
    let mut parts = clock.split(':');
    let h: u64 = parts.next()?.parse().ok()?;
    let m: u64 = parts.next()?.parse().ok()?;
    let s: f64 = parts.next()?.parse().ok()?;
    Some(h * 3_600_000 + m * 60_000 + (s * 1000.0) as u64)
}

#[test]
fn one_d_interrupted_at_random_resumes_bit_identical() {
    trials(
        "wet-1d",
        &["--checkpoint-every-sim", "2.5"],
        6,
        (15, 160),
        3,
    );
}

#[test]
fn one_d_interrupted_during_checkpoint_writes_resumes_bit_identical() {
    trials("wet-1d", &["--checkpoint-every", "0s"], 6, (15, 300), 3);
}

#[test]
fn two_d_interrupted_at_random_resumes_bit_identical() {
    trials(
        "thacker-2d",
        &["--checkpoint-every-sim", "40"],
        5,
        (10, 300),
        4,
    );
}

#[test]
fn two_d_interrupted_during_checkpoint_writes_resumes_bit_identical() {
    trials("thacker-2d", &["--checkpoint-every", "0s"], 5, (10, 450), 4);
}

#[test]
fn two_d_fast_stop_mid_step_resumes_bit_identical() {
    // every step keeps a snapshot, so a signal mid-step is answered from the state before it;
    // the delays count from the attempt's start event: the setup before it (the balanced
    // bed's t = 0 mass adjustment) takes longer than the steps of this small scene, and a
    // stop there is not mid-step
    let mid = trials_from(
        "thacker-2d",
        &["--fast-stop-above-ms", "0"],
        5,
        (0, 2000),
        4,
        DelayFrom::Start,
    );
    assert!(mid >= 1, "no stop was answered mid-step");
}

#[test]
fn split_merge_interrupted_at_random_resumes_bit_identical() {
    // particles are split and merged in almost every step: the refinement ledger, the new
    // particles' ids and the array order must all survive the checkpoint
    // (a signal before 150 ms can land before the worker has installed its handlers on a
    // loaded machine and kill it outright, which is not what this test is about)
    trials(
        "split-merge-2d",
        &["--checkpoint-every-sim", "0.15"],
        4,
        (150, 2500),
        3,
    );
}
