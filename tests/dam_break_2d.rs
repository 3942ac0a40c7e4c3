//! The guide's 2-D dam breaks with walls: Parma (dry bed through a gate, 4.3.3) and CADAM
//! (45° bend, 4.3.4), both without splitting, run to their end times without non-finite
//! values or leaks; the gate jet and the bend reflection are measured.

use crate::support;
use support::*;

#[test]
fn parma_gate_dam_break_runs_to_end_with_a_jet_through_the_gate() {
    let mut run = build2(&scene("parma-dam-break-2d"));
    let n0 = run.state.fluid.len();
    let m0 = run.state.total_mass();
    let mut fronts = Vec::new();
    let mut jet_width = Vec::new();
    run_to_output(&mut run, u64::MAX, |r, rep| {
        let f = &r.state.fluid;
        assert!(all_finite(r));
        for x in &f.x {
            assert!(
                x[0] >= 0.0 && x[0] <= 2.6 && x[1] >= 0.0 && x[1] <= 1.2,
                "leak at {x:?}, t = {}",
                r.state.time
            );
            assert!(
                !(x[0] > 0.8 && x[0] < 0.825) || (x[1] > 0.45 && x[1] < 0.75),
                "particle inside the dam wall at {x:?}"
            );
        }
        if let Some(k) = rep.output {
            if k % 5 == 0 {
                let front = f.x.iter().map(|x| x[0]).fold(0.0, f64::max);
                fronts.push((r.state.time, front));
                // lateral spread of the water that passed the gate, at x ∈ [0.9, 1.0]
                let ys: Vec<f64> =
                    f.x.iter()
                        .filter(|x| x[0] > 0.9 && x[0] < 1.0)
                        .map(|x| x[1])
                        .collect();
                if !ys.is_empty() {
                    let (lo, hi) = ys
                        .iter()
                        .fold((f64::MAX, f64::MIN), |a, y| (a.0.min(*y), a.1.max(*y)));
                    jet_width.push((r.state.time, hi - lo));
                }
            }
        }
    });
    assert!((run.state.time - 5.01).abs() < 1e-9);
    assert_eq!(
        run.state.fluid.len(),
        n0,
        "no particle may be lost in the closed flume"
    );
    assert_eq!(run.state.total_mass(), m0);
    eprintln!(
        "Parma front x(t): {}",
        fronts
            .iter()
            .map(|(t, x)| format!("{t:.1}s {x:.3}m"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    eprintln!(
        "Parma jet width at x 0.9–1.0 m: {}",
        jet_width
            .iter()
            .map(|(t, w)| format!("{t:.1}s {w:.3}m"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    // the jet leaves through the 0.30 m gate and spreads downstream; it reaches the far wall
    let at = |t: f64| {
        fronts
            .iter()
            .find(|(tt, _)| (tt - t).abs() < 1e-6)
            .map(|p| p.1)
            .unwrap()
    };
    assert!(
        at(0.5) > 0.95 && at(0.5) < 1.6,
        "front at 0.5 s: {}",
        at(0.5)
    );
    assert!(
        at(2.0) > at(1.0) && at(1.0) > at(0.5),
        "front must advance: {fronts:?}"
    );
    assert!(at(5.0) > 2.4, "front at 5 s: {}", at(5.0));
    let downstream = run.state.fluid.x.iter().filter(|x| x[0] > 0.825).count();
    assert!(
        downstream > n0 / 4,
        "only {downstream} of {n0} particles passed the gate"
    );
}

#[test]
#[ignore = "tier 2: CADAM to its end time (40 s)"]
fn tier2_cadam_bend_runs_to_end_and_reflects_at_the_bend() {
    let mut run = build2(&scene("cadam-bend-2d"));
    let mut bend_depth = Vec::new();
    let mut removed_mass = 0.0;
    run_to_output(&mut run, u64::MAX, |r, rep| {
        assert!(all_finite(r));
        if let Some(k) = rep.output {
            if k % 10 == 0 {
                // deepest water near the outer corner of the bend (6.64, 0.445)
                let f = &r.state.fluid;
                let d = (0..f.len())
                    .filter(|&i| {
                        ((f.x[i][0] - 6.5).powi(2) + (f.x[i][1] - 0.6).powi(2)).sqrt() < 0.25
                    })
                    .map(|i| depth(r, i))
                    .fold(0.0, f64::max);
                bend_depth.push((r.state.time, d));
            }
        }
        removed_mass = r.state.ledger.removed_mass();
    });
    eprintln!(
        "CADAM depth at the bend: {}",
        bend_depth
            .iter()
            .map(|(t, d)| format!("{t:.0}s {d:.3}m"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    eprintln!(
        "CADAM mass out through the channel end: {:.1} % of {:.1} kg",
        100.0 * removed_mass / run.state.initial_mass,
        run.state.initial_mass
    );
    assert!((run.state.time - 40.01).abs() < 1e-9);
    assert!(
        bend_depth.iter().any(|(_, d)| *d > 0.05),
        "no water reached the bend: {bend_depth:?}"
    );
}
