//! The guide's 1-D flow over a hump with open boundaries (4.2.3, SCHEME.md §13.3): run each
//! `jobs/hump-1d-*.json` scene to its steady state and compare with the Bernoulli solution
//! of `spate_exact::HumpFlow` — relative L1 depth error on [1, 9] m, the depth at the crest,
//! and the mass balance (inflow ≈ outflow ≈ ρw·q per unit time) once steady.
//!
//! The supercritical (guide case 3c), subcritical and transcritical runs reach the Bernoulli
//! solution to 0.2 % (relative L1), inflow = outflow once steady. Every hump scene, without
//! its `open_boundaries`, also builds with the bed, the particles and the initial surface of
//! the guide.

use crate::support;
use spate_exact::{depth_errors_1d, Exact1D, HumpFlow, Parabola, G_SPATE};
use spate_scene::Scene;
use std::collections::HashMap;
use support::*;

const SCENES: [&str; 3] = [
    "hump-1d-supercritical",
    "hump-1d-subcritical",
    "hump-1d-transcritical",
];

fn bump(x: f64) -> f64 {
    Parabola::SWE_SPHYSICS_HUMP.elevation(x)
}

/// The exact steady state each scene should reach (values as in the scene descriptions).
fn exact(name: &str) -> HumpFlow<fn(f64) -> f64> {
    let bed: fn(f64) -> f64 = bump;
    match name {
        "hump-1d-supercritical" => HumpFlow::supercritical(G_SPATE, bed, (0.0, 10.0), 0.1, 4.0),
        "hump-1d-subcritical" => HumpFlow::subcritical(G_SPATE, bed, (0.0, 10.0), 0.18, 0.5),
        "hump-1d-transcritical" => HumpFlow::transcritical(G_SPATE, bed, (0.0, 10.0), 0.18),
        _ => unreachable!(),
    }
    .unwrap()
}

/// A shipped scene with its `open_boundaries` removed (they do not parse before the feature
/// lands; after, this still gives the closed-off scene).
fn without_open_boundaries(name: &str) -> Scene {
    let path = jobs_dir().join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    json.as_object_mut().unwrap().remove("open_boundaries");
    Scene::from_json(&json.to_string(), &path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn hump_scenes_build_with_the_guide_bed_and_initial_state() {
    for name in SCENES {
        let scene = without_open_boundaries(name);
        let run = build1(&scene);
        let f = &run.state.fluid;
        let bottom = run
            .state
            .bottom
            .as_ref()
            .expect("the bump needs bottom particles");
        // fluid 0–10 m at 0.05 m: int(10/0.05) + 1 = 201 particles (realised 0.04975 m)
        assert_eq!(f.len(), 201, "{name}");
        // bed over the domain −0.2…10.2 m at 0.05 m (room for the buffers)
        assert_eq!(bottom.len(), 209, "{name}");
        for (x, b) in bottom.x.iter().zip(&bottom.elevation) {
            assert!(
                (b - bump(x[0])).abs() < 1e-12,
                "{name}: bed {b} at {}",
                x[0]
            );
        }
        let (s0, s1) = match &scene.fluid[0] {
            spate_scene::FluidRegion::Block1d { surface, .. } => (surface[0], surface[1]),
            _ => unreachable!(),
        };
        // the initial surface of the guide, away from the two open ends (where the kernel
        // sum is truncated until the buffers exist)
        let mut worst = (0.0f64, 0.0);
        for i in 0..f.len() {
            let x = f.x[i][0];
            if !(0.5..=9.5).contains(&x) {
                continue;
            }
            let surface = s0 + (s1 - s0) * x / 10.0;
            let err = (depth(&run, i) - (surface - bump(x))).abs();
            if err > worst.0 {
                worst = (err, x);
            }
        }
        // the summed depth smooths the kinks of the bed at |x − 5| = 2 a little
        assert!(
            worst.0 < 5e-3,
            "{name}: initial depth off by {} m at x = {}",
            worst.0,
            worst.1
        );
        let ex = exact(name);
        eprintln!(
            "{name}: {} fluid, {} bottom particles, initial depth within {:.1e} m (worst at x = {:.3} m); exact q = {} m2/s, E = {:.5} m, d_c = {:.5} m, crest depth {:.5} m, inflow depth {:.5} m, outflow depth {:.5} m",
            f.len(),
            bottom.len(),
            worst.0,
            worst.1,
            ex.q(),
            ex.energy(),
            ex.critical_depth(),
            ex.depth(5.0, 0.0),
            ex.depth(0.0, 0.0),
            ex.depth(10.0, 0.0)
        );
    }
}

/// Runs `name` to its end time; checks the steady state against the exact solution.
fn run_to_steady_state(name: &str, max_rel_l1: f64, max_crest_error: f64) {
    let ex = exact(name);
    let mut run = build1(&scene(name));
    let rho_w = run.solver.params().rho_w;
    let end = scene(name).time.end;
    // Mass through the boundaries over the last 10 s: particles that appear (inflow
    // buffer → fluid) and that disappear (fluid → outflow buffer or out of the box).
    let window = end - 10.0;
    let mut alive: HashMap<u64, f64> = HashMap::new();
    let (mut m_in, mut m_out) = (0.0, 0.0);
    let mut m_window_start = None;
    let mut profile_5s_before = None;
    run_to_output(&mut run, u64::MAX, |r, rep| {
        assert!(all_finite(r));
        let f = &r.state.fluid;
        let t = r.state.time;
        if t >= window {
            if m_window_start.is_none() {
                m_window_start = Some(r.state.total_mass());
            } else {
                let now: HashMap<u64, f64> = f.id.iter().copied().zip(f.mass.clone()).collect();
                m_in += now
                    .iter()
                    .filter(|(id, _)| !alive.contains_key(id))
                    .map(|(_, m)| m)
                    .sum::<f64>();
                m_out += alive
                    .iter()
                    .filter(|(id, _)| !now.contains_key(id))
                    .map(|(_, m)| m)
                    .sum::<f64>();
            }
            alive = f.id.iter().copied().zip(f.mass.clone()).collect();
        }
        if rep.output.is_some() && (t - (end - 5.0)).abs() < 1e-6 {
            profile_5s_before = Some(
                (0..=80)
                    .map(|k| shepard_depth(r, 1.0 + 0.1 * k as f64))
                    .collect::<Vec<_>>(),
            );
        }
    });
    assert!((run.state.time - end).abs() < 1e-9);
    let f = &run.state.fluid;
    let samples: Vec<(f64, f64)> = (0..f.len())
        .filter(|&i| f.x[i][0] >= 1.0 && f.x[i][0] <= 9.0)
        .map(|i| (f.x[i][0], depth(&run, i)))
        .collect();
    let err = depth_errors_1d(&ex, 0.0, &samples);
    let crest = shepard_depth(&run, 5.0);
    let crest_exact = ex.depth(5.0, 0.0);
    // steadiness: the largest depth change over the last 5 s
    let profile: Vec<f64> = (0..=80)
        .map(|k| shepard_depth(&run, 1.0 + 0.1 * k as f64))
        .collect();
    let drift = profile_5s_before
        .map(|p| {
            p.iter()
                .zip(&profile)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .unwrap_or(f64::NAN);
    let expected = rho_w * ex.q() * 10.0;
    let m_end = run.state.total_mass();
    eprintln!(
        "{name} at t = {end} s: depth on [1, 9] m rel L1 {:.3} %, max |err| {:.4} m (n = {}); crest depth {crest:.4} m vs exact {crest_exact:.4} m ({:+.2} %); largest change over the last 5 s {drift:.2e} m",
        100.0 * err.rel_l1,
        err.linf,
        err.n,
        100.0 * (crest - crest_exact) / crest_exact
    );
    eprintln!(
        "{name} mass over the last 10 s: in {m_in:.2}, out {m_out:.2}, rho_w q dt {expected:.2} kg/m; stored {:.2} -> {m_end:.2} kg/m",
        m_window_start.unwrap_or(f64::NAN)
    );
    assert!(err.rel_l1 < max_rel_l1, "{name}: rel L1 {}", err.rel_l1);
    assert!(
        (crest - crest_exact).abs() < max_crest_error * crest_exact,
        "{name}: crest depth {crest} vs {crest_exact}"
    );
    assert!(
        drift < 5e-3,
        "{name}: not steady, depth still changes by {drift} m"
    );
    assert!(
        (m_in - expected).abs() < 0.03 * expected,
        "{name}: inflow {m_in} vs rho_w q dt {expected}"
    );
    assert!(
        (m_out - m_in).abs() < 0.03 * expected,
        "{name}: outflow {m_out} vs inflow {m_in}"
    );
}

#[test]
fn supercritical_hump_reaches_the_bernoulli_solution() {
    // case 3c: E = 0.9155 m, crest depth 0.1167 m; measured rel L1 0.13 %, crest −0.24 %
    run_to_steady_state("hump-1d-supercritical", 0.005, 0.01);
}

#[test]
fn subcritical_hump_reaches_the_bernoulli_solution() {
    // E = 0.50661 m, crest depth 0.28648 m; measured rel L1 0.21 %, crest −0.15 %, largest
    // change over the last 5 s 1.1 mm (a seiche grew here, crest 0.298/0.242/0.268 m at
    // 90/95/100 s, while the inflow imposed u_bc and spawned with its invariant depth)
    run_to_steady_state("hump-1d-subcritical", 0.005, 0.02);
}

#[test]
fn transcritical_hump_reaches_the_bernoulli_solution() {
    // critical depth 0.14892 m at the crest; measured rel L1 0.14 %, crest −0.09 %
    run_to_steady_state("hump-1d-transcritical", 0.005, 0.01);
}

/// The transcritical transient (the linear initial surface draining to the Bernoulli
/// profile) stays within the water of the run: nothing in the exact transient is deeper than
/// the inflow's 0.41374 m (the flow only draws down from the initial surface), so the bound is
/// 1.5× that, checked at every step for two output intervals (the steps end on other times).
/// Found 2026-12-24 while a subcritical inflow spawned particles with the mass of the imposed
/// depth: with frames every 1 s a particle 0.028 m from the inflow passed the bound at
/// t = 3.05 s and one reached 66 m at 3.43 s (11,095 steps to 30 s); with frames every 0.1 s
/// the channel emptied at t = 15.6 s after 440,791 steps. Since the inflow imposes the
/// discharge (`spate_sph::open::subcritical_inflow_depth`): 4,791 and 4,943 steps, deepest
/// particle 0.414 m.
#[test]
fn transcritical_hump_transient_stays_within_the_inflow_depth() {
    let bound = 1.5 * 0.41374;
    let mut failures = Vec::new();
    for interval in [1.0, 0.1] {
        let mut sc = scene("hump-1d-transcritical");
        sc.time.output_interval = interval;
        sc.time.end = 30.0;
        let mut run = build1(&sc);
        let (mut deepest, mut at_x, mut at_t) = (0.0_f64, f64::NAN, f64::NAN);
        let mut first_over = None;
        let mut steps = 0u64;
        // Ok(end time reached) or Err(the numerical failure)
        let ended: Result<f64, String> = loop {
            match run.solver.step(&mut run.state) {
                Err(e) => {
                    break Err(format!(
                        "numerical failure at t = {} s: {e}",
                        run.state.time
                    ))
                }
                Ok(rep) => {
                    steps += 1;
                    let f = &run.state.fluid;
                    for i in 0..f.len() {
                        let d = depth(&run, i);
                        if d > deepest {
                            (deepest, at_x, at_t) = (d, f.x[i][0], run.state.time);
                        }
                        if d > bound && first_over.is_none() {
                            first_over = Some((run.state.time, f.x[i][0], d));
                        }
                    }
                    if rep.finished {
                        break Ok(run.state.time);
                    }
                }
            }
        };
        eprintln!(
            "transcritical hump, frames every {interval} s: {ended:?} after {steps} steps; deepest particle {deepest:.3} m at x = {at_x:.3} m, t = {at_t:.2} s; first over {bound:.3} m: {first_over:?}"
        );
        if let Some((t, x, d)) = first_over {
            failures.push(format!(
                "frames every {interval} s: {d:.3} m at x = {x:.3} m, t = {t:.2} s"
            ));
        }
        if let Err(e) = ended {
            failures.push(format!("frames every {interval} s: {e}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("; "));
}
