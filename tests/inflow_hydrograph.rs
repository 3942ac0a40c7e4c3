//! A discharge hydrograph at an inflow delivers its discharge and makes the wave it should: a
//! flat frictionless 1-D channel of still water 0.2 m deep is fed at x = 0 by a hydrograph
//! (`t,Q` CSV, `Q` rising linearly from 1e-4 to 0.05 m³/s over 4 s, then held; critical-depth
//! rule, so the boundary's pair is `(d_c, √(g d_c))`, subcritical), with a wall 10 m away that
//! the wave does not reach within the 6 s run. The exact solution is the simple wave whose
//! boundary depth carries the boundary's discharge `q(t) = d_bc(t)·u_bc(t)` on still water's
//! invariant (`spate_exact::SimpleWave::boundary_depth_for_discharge`); its breaking distance
//! here is over 20 m.
//!
//! Measured (2026-12-24, this test): level RMS 0.015 / 0.011 / 0.004 cm over 1–6 s at
//! 0.1 / 0.5 / 2 m from the boundary, rise +0.5 / +0.8 / +0.0 % against the exact 3.196 cm;
//! entered mass −0.6 % of `∫ρw q dt` (a quarter of one particle). Three things had to change
//! for that (all 2026-12-24): the inflow imposes the discharge, not the velocity `u_bc`
//! (with `u_bc = √(g d_c)` the invariant gives 0.33 m at full discharge, not 0.235 m); the
//! buffer starts from the boundary condition on the water beside it, not from the
//! hydrograph's first pair (a 1 mm deep buffer let the water run out backwards at 1.3 m/s);
//! and the critical pair counts as subcritical whatever the rounding (at the rows it fell on
//! the supercritical side and imposed 0.063 m). Before: entered +56 %, level RMS 1.9–2.8 cm,
//! rise +52–118 %.

use crate::support::*;
use spate_exact::SimpleWave;
use spate_scene::{Run, Scene, Simulation};

const STILL: f64 = 0.2;
const END: f64 = 6.0;
const POINTS: [f64; 3] = [0.1, 0.5, 2.0];

/// The channel scene, its hydrograph written to `dir`.
fn channel(dir: &std::path::Path) -> Scene {
    let mut csv = String::from("t,Q\n");
    for k in 0..=80 {
        let t = 0.1 * f64::from(k);
        let q = if t < 4.0 {
            1e-4 + (0.05 - 1e-4) * t / 4.0
        } else {
            0.05
        };
        csv.push_str(&format!("{t},{q}\n"));
    }
    std::fs::write(dir.join("q.csv"), csv).unwrap();
    let text = r#"{
      "name": "inflow-hydrograph-1d",
      "description": "Flat 1-D channel, still water 0.2 m deep, a discharge hydrograph at x = 0 (inflow), wall at 10 m (tests/inflow_hydrograph.rs)",
      "dimension": 1,
      "numerics": {"stabilisation": {"kind": "lax_friedrichs"}, "muscl": true,
        "newton_raphson": {"tolerance": 0.001, "every_steps": 1, "max_iterations": 50},
        "time_step": {"variable": true, "max": 10.0, "courant": 0.4}, "h_coefficient": 1.2},
      "time": {"end": 6.0, "output_interval": 0.5},
      "domain": {"min": [-0.1], "max": [10.1]},
      "bed": {"type": "plane_slope", "spacing": 0.02, "flat_until": 0.0, "elevation": 0.0, "slope_degrees": 0.0},
      "walls": [{"type": "end", "at": 10.0, "normal": -1.0, "spacing": 0.01}],
      "open_boundaries": [{"type": "end", "at": 0.0, "normal": 1.0, "flow": "inflow", "spacing": 0.02,
        "values": {"discharge": {"path": "q.csv"}}}],
      "fluid": [{"type": "block_1d", "from": 0.0, "to": 10.0, "spacing": 0.02, "surface": [0.2, 0.2], "velocity": [0.0, 0.0]}]
    }"#;
    Scene::from_json(text, &dir.join("inflow-hydrograph-1d.json")).unwrap_or_else(|e| panic!("{e}"))
}

fn build(dir: &std::path::Path) -> Run<1> {
    match channel(dir).build(dir).unwrap_or_else(|e| panic!("{e}")) {
        Simulation::D1(r) => r,
        Simulation::D2(_) => unreachable!(),
    }
}

#[test]
fn a_discharge_hydrograph_delivers_its_water_as_the_simple_wave_of_its_discharge() {
    let dir = tempfile::tempdir().unwrap();
    let mut run = build(dir.path());
    let rho_w = run.solver.params().rho_w;
    let g = run.solver.params().g;
    let boundary = run.state.open.as_ref().unwrap().boundaries[0].clone();
    let q = |t: f64| {
        let (d, u) = boundary.values_at(t);
        d * u
    };
    // the exact wave: the boundary depth of q(t) every 0.01 s
    let series: Vec<(f64, f64)> = (0..=600)
        .map(|k| {
            let t = 0.01 * f64::from(k);
            (t, SimpleWave::boundary_depth_for_discharge(g, STILL, q(t)))
        })
        .collect();
    let exact = SimpleWave::new(g, STILL, &series).unwrap();
    assert!(exact.breaking_distance() > 5.0 * POINTS[2]);
    let mass0 = run.state.total_mass();
    let (mut sq, mut n) = ([0.0; 3], 0u32);
    let mut peaks = [(f64::MIN, f64::MIN); 3];
    let (mut delivered, mut t_prev) = (0.0, 0.0);
    let mut next = 1u64; // samples every 0.05 s from 1 s on
    loop {
        let rep = run
            .solver
            .step(&mut run.state)
            .unwrap_or_else(|e| panic!("numerical failure: {e}"));
        let t = run.state.time;
        delivered += rho_w * 0.5 * (q(t_prev) + q(t)) * (t - t_prev);
        t_prev = t;
        if t >= 1.0 && t >= next as f64 * 0.05 - 1e-9 {
            next = (t / 0.05).floor() as u64 + 1;
            n += 1;
            for (k, &x) in POINTS.iter().enumerate() {
                let d = shepard_depth(&run, x);
                let e = exact.depth(x, t).expect("before breaking");
                sq[k] += (d - e).powi(2);
                peaks[k].0 = peaks[k].0.max(d - STILL);
                peaks[k].1 = peaks[k].1.max(e - STILL);
            }
        }
        if rep.finished {
            break;
        }
    }
    assert!((run.state.time - END).abs() < 1e-9);
    let ob = run.state.open.as_ref().unwrap();
    let entered = ob.entered.0;
    // one entering particle at full discharge weighs ρw·d·Δo ≈ 4.7 kg per metre of width
    let particle = rho_w * exact.boundary_depth(END) * 0.02;
    eprintln!(
        "inflow hydrograph: entered {entered:.2} kg/m against ∫ρw q dt {delivered:.2} kg/m ({:+.2} %; one particle {particle:.2} kg/m); stored {mass0:.2} -> {:.2} kg/m",
        100.0 * (entered / delivered - 1.0),
        run.state.total_mass()
    );
    let mut failures = Vec::new();
    // measured −0.6 % (1.2 kg/m); with the buffer started from the hydrograph's first pair
    // and the critical pair taken as supercritical at the rows, +56 %
    if (entered - delivered).abs() > particle {
        failures.push(format!(
            "entered {entered:.2} kg/m against {delivered:.2} kg/m"
        ));
    }
    for (k, &x) in POINTS.iter().enumerate() {
        let rms = (sq[k] / f64::from(n)).sqrt();
        let rise = peaks[k].0 / peaks[k].1 - 1.0;
        eprintln!(
            "inflow hydrograph at x = {x} m: level RMS {:.3} cm against the simple wave over 1-{END} s ({n} samples), rise {:.3} cm against {:.3} cm ({:+.1} %)",
            100.0 * rms,
            100.0 * peaks[k].0,
            100.0 * peaks[k].1,
            100.0 * rise
        );
        // measured 0.015 / 0.011 / 0.004 cm and +0.5 / +0.8 / +0.0 %; before the fixes of
        // 2026-12-24, 1.9-2.8 cm and +52-118 %
        if rms > 0.0005 || rise.abs() > 0.03 {
            failures.push(format!(
                "x = {x}: RMS {:.3} cm, rise {:+.1} %",
                100.0 * rms,
                100.0 * rise
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("; "));
}
