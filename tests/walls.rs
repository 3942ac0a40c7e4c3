//! Closed boundaries (virtual boundary particles): still water stays still next to straight
//! and 45° walls, a long sloshing run leaks no particle, 1-D closed ends hold still water.

use crate::support;
use spate_scene::Scene;
use support::*;

/// (max speed, mean and max |d/d0 − 1| of the first row within `row` of a wall, interior max).
fn still<const D: usize>(
    run: &mut spate_scene::Run<D>,
    k: u64,
    wall_distance: impl Fn(&[f64]) -> f64,
    row: f64,
) -> (f64, f64, f64, f64) {
    let n0 = run.state.fluid.len();
    let m0 = run.state.total_mass();
    let mut vmax = 0.0f64;
    run_to_output(run, k, |r, _| {
        vmax = r
            .state
            .fluid
            .v
            .iter()
            .map(|v| v.norm())
            .fold(vmax, f64::max);
    });
    assert_eq!(run.state.fluid.len(), n0, "a particle left the tank");
    assert_eq!(run.state.total_mass(), m0);
    let f = &run.state.fluid;
    let (mut sum, mut cnt, mut worst, mut inner) = (0.0, 0usize, 0.0f64, 0.0f64);
    for i in 0..f.len() {
        let p: Vec<f64> = f.x[i].iter().copied().collect();
        let wd = wall_distance(&p);
        assert!(wd > 0.0, "particle {i} at {p:?} is outside the walls");
        let e = (depth(run, i) / 0.1 - 1.0).abs();
        if wd < row {
            sum += e;
            cnt += 1;
            worst = worst.max(e);
        } else if wd > 3.0 * row {
            inner = inner.max(e);
        }
    }
    let vend = f.v.iter().map(|v| v.norm()).fold(0.0, f64::max);
    assert!(vend < 5e-3, "spurious speed {vend} m/s after 5 s");
    (vmax, sum / cnt as f64, worst, inner)
}

#[test]
fn still_water_in_a_closed_box_and_a_45_degree_tank() {
    let mut boxed = build2(&scene("still-water-box-2d"));
    let b = still(
        &mut boxed,
        10,
        |p| p[0].min(p[1]).min(1.0 - p[0]).min(1.0 - p[1]),
        0.02,
    );
    let half = 0.8 * std::f64::consts::FRAC_1_SQRT_2;
    let mut diamond = build2(&scene("still-water-diamond-2d"));
    let d = still(
        &mut diamond,
        10,
        |p| (half - (p[0] - 1.0).abs() - (p[1] - 1.0).abs()) * std::f64::consts::FRAC_1_SQRT_2,
        0.02,
    );
    for (name, r) in [("axis-aligned box", b), ("45° tank", d)] {
        eprintln!("{name}, 5 s: max speed over the run {:.2e} m/s (below 5e-3 at the end); first-row depth error mean {:.2e}, max {:.2e}; interior max {:.2e}", r.0, r.1, r.2, r.3);
    }
    for r in [b, d] {
        assert!(
            r.0 < 0.04,
            "spurious speed {} (start-up transient included)",
            r.0
        );
        assert!(r.1 < 8e-3, "mean first-row depth error {}", r.1);
        assert!(r.2 < 0.035, "worst first-row depth error {}", r.2);
        assert!(r.3 < 6e-3, "interior depth error {}", r.3);
    }
    // the inclined walls must do as well as the axis-aligned ones (rotation-invariant clamp)
    assert!(
        d.1 < 1.5 * b.1,
        "45° walls worse than axis-aligned: {} vs {}",
        d.1,
        b.1
    );
}

/// A supercritical thin sheet (2 mm deep, 1.5 m/s towards x = 1 and 0.5 m/s towards y = 0,
/// Froude ≈ 11) slams into a corner of the closed box: the ghosts' repulsion scales with the
/// depth, so the sheet feels little of it, piles up at the walls and its particles' h shrinks
/// below the virtual particle spacing. Every drift is checked against the walls' geometry,
/// so no particle may ever end a step outside the box.
#[test]
fn a_thin_supercritical_sheet_slamming_into_a_corner_stays_inside() {
    let mut sc = scene("still-water-box-2d");
    sc.name = "thin-sheet-corner-2d".into();
    sc.time.end = 1.5;
    sc.time.output_interval = 0.5;
    sc.fluid = serde_json::from_str(
        r#"[{"type": "block_2d", "origin": [0.3, 0.2], "size": [0.6, 0.6], "spacing": 0.02,
             "surface": [0.002, 0.002, 0.002, 0.002], "u": [1.5, 1.5, 1.5, 1.5],
             "v": [-0.5, -0.5, -0.5, -0.5]}]"#,
    )
    .expect("fluid region");
    let mut run = build2(&sc);
    let n0 = run.state.fluid.len();
    let m0 = run.state.total_mass();
    let (mut outside, mut turned, mut steps) = (0usize, 0u64, 0u64);
    let h_start = run.state.fluid.h[0];
    let mut h_min = f64::INFINITY;
    run_to_output(&mut run, u64::MAX, |r, rep| {
        let f = &r.state.fluid;
        outside +=
            f.x.iter()
                .filter(|x| !(0.0..=1.0).contains(&x[0]) || !(0.0..=1.0).contains(&x[1]))
                .count();
        turned += u64::from(rep.wall_returns);
        steps += 1;
        h_min = f.h.iter().copied().fold(h_min, f64::min);
    });
    eprintln!(
        "thin sheet into a corner: {steps} steps, {turned} drifts turned back at a wall, h from {h_start:.4} down to {h_min:.4} m (wall spacing 0.01 m), {outside} particle-steps outside"
    );
    assert_eq!(outside, 0, "particles ended a step outside the box");
    assert!(turned > 0, "the sheet must actually reach the walls");
    assert_eq!(run.state.fluid.len(), n0);
    assert_eq!(run.state.total_mass(), m0);
    assert!(all_finite(&run));
}

#[test]
#[ignore = "tier 2: 60 s of sloshing"]
fn tier2_sloshing_tank_leaks_no_particle_in_sixty_seconds() {
    let mut run = build2(&scene("sloshing-tank-2d"));
    let n0 = run.state.fluid.len();
    let m0 = run.state.total_mass();
    let mut leaked = 0usize;
    let mut max_speed = 0.0f64;
    run_to_output(&mut run, 60, |r, _| {
        let f = &r.state.fluid;
        leaked = leaked.max(
            f.x.iter()
                .filter(|x| !(0.0..=2.0).contains(&x[0]) || !(0.0..=0.5).contains(&x[1]))
                .count(),
        );
        max_speed = f.v.iter().map(|v| v.norm()).fold(max_speed, f64::max);
    });
    eprintln!("sloshing 60 s: {} particles, {leaked} outside the tank at any output, max speed {max_speed:.3} m/s", run.state.fluid.len());
    assert_eq!(leaked, 0);
    assert_eq!(run.state.fluid.len(), n0);
    assert_eq!(run.state.total_mass(), m0, "mass must be conserved exactly");
    assert!(max_speed > 0.05, "the tank must actually slosh");
    assert!(all_finite(&run));
}

#[test]
fn closed_ends_hold_still_water_in_1d() {
    let text = r#"{
      "name": "closed-1d", "dimension": 1,
      "numerics": { "stabilisation": { "kind": "lax_friedrichs" }, "muscl": true,
                    "time_step": { "variable": true, "max": 1.0, "courant": 0.4 } },
      "time": { "end": 100.0, "output_interval": 10.0 },
      "domain": { "min": [0.0], "max": [100.0] },
      "bed": { "type": "flat", "elevation": 0.0 },
      "walls": [ { "type": "end", "at": 0.0, "normal": 1.0, "spacing": 0.5 },
                 { "type": "end", "at": 100.0, "normal": -1.0, "spacing": 0.5 } ],
      "fluid": [ { "type": "block_1d", "from": 0.0, "to": 100.0, "spacing": 1.0, "surface": [2.0, 2.0], "velocity": [0.0, 0.0] } ]
    }"#;
    let scene = Scene::from_json(text, std::path::Path::new("closed-1d.json")).unwrap();
    let mut run = build1(&scene);
    let n0 = run.state.fluid.len();
    let mut vmax = 0.0f64;
    run_to_output(&mut run, 10, |r, _| {
        vmax = r
            .state
            .fluid
            .v
            .iter()
            .map(|v| v.norm())
            .fold(vmax, f64::max)
    });
    let f = &run.state.fluid;
    let worst = (0..f.len())
        .map(|i| (depth(&run, i) / 2.0 - 1.0).abs())
        .fold(0.0, f64::max);
    let (lo, hi) =
        f.x.iter()
            .fold((f64::MAX, f64::MIN), |a, x| (a.0.min(x[0]), a.1.max(x[0])));
    eprintln!("1-D closed ends, 100 s: max speed {vmax:.2e} m/s, worst depth error {worst:.2e}, particles span [{lo:.3}, {hi:.3}]");
    assert_eq!(f.len(), n0);
    assert!(lo > 0.0 && hi < 100.0, "a particle crossed a closed end");
    assert!(vmax < 0.01, "spurious speed {vmax}");
    assert!(worst < 0.01, "depth error {worst}");
}

/// Every step names the particle whose condition set its Δt: on the Parma dam break (walls,
/// no bed) the Courant-limited steps name the particle with the smallest `h/(|v| + c)` at
/// the step's start, with its position, depth, speed and `h`; wall-limited steps name one
/// too, and the other limits none. A slowed-down run's progress events show this.
#[test]
fn each_step_names_the_particle_that_set_its_time_step() {
    use spate_sph::TimeStepLimit;
    let s = scene("parma-dam-break-2d");
    let mut run = build2(&s);
    let (g, rho_w, cfl) = {
        let p = run.solver.params();
        (p.g, p.rho_w, p.courant)
    };
    let mut seen = std::collections::BTreeMap::<String, u32>::new();
    for _ in 0..40 {
        let f = &run.state.fluid;
        let (want, lim) = (0..f.len())
            .map(|i| {
                let c = (g * f.rho[i] / rho_w).sqrt();
                (i, f.h[i] / (f.v[i].norm() + c))
            })
            .fold(
                (usize::MAX, f64::INFINITY),
                |a, b| if b.1 < a.1 { b } else { a },
            );
        let before = (
            f.id[want],
            f.x[want],
            f.rho[want] / rho_w,
            f.v[want].norm(),
            f.h[want],
        );
        let rep = run.solver.step(&mut run.state).expect("step");
        *seen.entry(format!("{:?}", rep.dt_limit)).or_default() += 1;
        match rep.dt_limit {
            TimeStepLimit::Courant => {
                let l = rep
                    .dt_limiter
                    .as_ref()
                    .expect("a Courant step names its particle");
                assert_eq!(l.id, before.0);
                assert_eq!(l.position, vec![before.1[0], before.1[1]]);
                assert_eq!((l.depth, l.speed, l.h), (before.2, before.3, before.4));
                if rep.output.is_none() {
                    assert!((rep.dt - cfl * lim).abs() <= 1e-12 * rep.dt, "{rep:?}");
                }
            }
            TimeStepLimit::Wall => {
                assert!(
                    rep.dt_limiter.is_some(),
                    "a wall-limited step names its particle"
                );
            }
            _ => assert!(rep.dt_limiter.is_none(), "{rep:?}"),
        }
    }
    assert!(
        seen.contains_key("Courant"),
        "no Courant-limited step in 40: {seen:?}"
    );
}

/// A thin fast film (1 cm deep at 4 m/s, Froude 13) runs into a wall, piles up against it and
/// flows back. No particle may stay parked on the wall deeper than the water beside it. While
/// the ghosts of a particle closer to the wall than `ℓ/4` were its point mirror images (as in
/// the reference), they sat on top of a particle pressed onto the wall: at t = 0.6 s the
/// particles within 5 mm of the wall stood at 0.096 m (median) beside water 0.010–0.012 m
/// deep 2–5 cm out, `h` at 0.15 `h0`, and the run took 1,377 steps. With the ghost rows' floor
/// at `ℓ/4` (2026-12-24, `walls.rs`): 0.0099 m beside 0.0099 m, 798 steps.
#[test]
fn a_fast_film_running_into_a_wall_leaves_no_particle_parked_on_it() {
    let text = r#"{
      "name": "film-impact-2d",
      "description": "A 1 cm film at 4 m/s runs into the wall at x = 1 m (tests/walls.rs)",
      "dimension": 2,
      "numerics": {"stabilisation": {"kind": "lax_friedrichs"}, "muscl": true,
        "newton_raphson": {"tolerance": 0.001, "every_steps": 1, "max_iterations": 50},
        "time_step": {"variable": true, "max": 10.0, "courant": 0.4}, "h_coefficient": 1.2},
      "time": {"end": 0.6, "output_interval": 0.6},
      "domain": {"min": [-0.1, -0.05], "max": [1.1, 0.35]},
      "bed": {"type": "flat", "elevation": 0.0},
      "walls": [
        {"type": "segment", "start": [0.0, 0.0], "end": [1.0, 0.0], "normal": [0.0, 1.0], "spacing": 0.005, "markers": [true, true]},
        {"type": "segment", "start": [1.0, 0.0], "end": [1.0, 0.3], "normal": [-1.0, 0.0], "spacing": 0.005, "markers": [true, true]},
        {"type": "segment", "start": [1.0, 0.3], "end": [0.0, 0.3], "normal": [0.0, -1.0], "spacing": 0.005, "markers": [true, true]},
        {"type": "segment", "start": [0.0, 0.3], "end": [0.0, 0.0], "normal": [1.0, 0.0], "spacing": 0.005, "markers": [true, true]}],
      "fluid": [{"type": "block_2d", "origin": [0.0, 0.0], "size": [0.5, 0.3], "spacing": 0.01,
        "surface": [0.01, 0.01, 0.01, 0.01], "u": [4.0, 4.0, 4.0, 4.0], "v": [0, 0, 0, 0]}]
    }"#;
    let scene = Scene::from_json(text, &jobs_dir().join("film-impact-2d.json"))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut run = build2(&scene);
    let (n0, m0) = (run.state.fluid.len(), run.state.total_mass());
    let mut steps = 0u64;
    run_to_output(&mut run, 1, |_, _| steps += 1);
    assert_eq!(run.state.fluid.len(), n0, "a particle left the tank");
    assert_eq!(run.state.total_mass(), m0);
    // depths across the middle of the channel (away from the side walls' corners)
    let (mut on_wall, mut beside) = (Vec::new(), Vec::new());
    for i in 0..run.state.fluid.len() {
        let x = run.state.fluid.x[i];
        if !(0.05..=0.25).contains(&x[1]) {
            continue;
        }
        let gap = 1.0 - x[0];
        if gap < 0.005 {
            on_wall.push(depth(&run, i));
        } else if (0.02..0.05).contains(&gap) {
            beside.push(depth(&run, i));
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    assert!(
        !on_wall.is_empty() && !beside.is_empty(),
        "no water at the wall at t = 0.6 s"
    );
    let (dw, db) = (median(&mut on_wall), median(&mut beside));
    eprintln!(
        "film into a wall, t = 0.6 s: median depth {dw:.4} m within 5 mm of the wall ({} particles), {db:.4} m 2-5 cm out ({}); {steps} steps",
        on_wall.len(),
        beside.len()
    );
    assert!(
        dw < 1.5 * db,
        "particles parked on the wall at {dw} m beside water {db} m deep"
    );
}
