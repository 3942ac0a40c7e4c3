//! The wall-clock budget: a run given a budget shorter than its work exits 75 before the
//! budget with a checkpoint, again and again, and the attempts add up to the full run
//! (bit-identical to the run never stopped).

use crate::common;

use std::time::Instant;

use common::*;

#[test]
fn short_budget_exits_75_in_time_and_attempts_add_up() {
    let want = reference("wet-1d-long", &[]);
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("run");
    let budget = 1.0;
    let mut walls = Vec::new();
    loop {
        assert!(walls.len() < 40, "too many attempts");
        let t = Instant::now();
        let (st, err) = output(cmd("wet-1d-long", &dir, &["--budget", "1s"]));
        let wall = t.elapsed().as_secs_f64();
        walls.push(wall);
        match st.code() {
            Some(75) => assert!(
                wall < budget,
                "attempt {} took {wall:.3} s of a {budget} s budget",
                walls.len()
            ),
            Some(0) => break,
            other => panic!("attempt {} ended {other:?}: {err}", walls.len()),
        }
    }
    assert!(
        walls.len() >= 3,
        "the budget should have cut the run at least twice: {walls:?}"
    );
    assert_same("budget", &result(&dir), &want);

    let ev = log_events(&dir.join("log.jsonl"));
    let starts: Vec<_> = ev.iter().filter(|e| e["event"] == "start").collect();
    let ends: Vec<_> = ev.iter().filter(|e| e["event"] == "end").collect();
    assert_eq!(starts.len(), walls.len());
    assert_eq!(ends.len(), walls.len());
    let mut total = 0;
    for (i, (s, e)) in starts.iter().zip(&ends).enumerate() {
        assert_eq!(s["attempt"], i as u64 + 1);
        let n = e["steps_this_attempt"]
            .as_u64()
            .expect("steps_this_attempt");
        assert!(n > 0, "attempt {} made progress", i + 1);
        assert_eq!(
            s["step"].as_u64().expect("start step"),
            total,
            "attempt {} resumes where the previous one checkpointed",
            i + 1
        );
        total += n;
        if i + 1 < ends.len() {
            assert_eq!(e["exit_code"], 75);
            assert!(e["reason"].as_str().unwrap_or("").contains("budget"));
            assert!(e["wall_s"].as_f64().unwrap_or(9.0) < budget);
        }
    }
    let final_step = ends
        .last()
        .and_then(|e| e["step"].as_u64())
        .expect("final step");
    assert_eq!(total, final_step, "the attempts add up to the full run");
    let budget_ckpts = ev
        .iter()
        .filter(|e| e["event"] == "checkpoint" && e["reason"] == "budget")
        .count();
    assert_eq!(
        budget_ckpts,
        walls.len() - 1,
        "one budget checkpoint per cut"
    );
    eprintln!(
        "budget {budget} s: {} attempts, walls {:?} s, {final_step} steps",
        walls.len(),
        walls
            .iter()
            .map(|w| (w * 1000.0).round() / 1000.0)
            .collect::<Vec<_>>()
    );
}
