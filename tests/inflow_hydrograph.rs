//! A discharge hydrograph at an inflow delivers its discharge and makes the wave it should: a
//! flat frictionless channel of still water 0.2 m deep (1-D, and 2-D 0.5 m wide between
//! walls, read on its centre line) is fed at x = 0 by a hydrograph
//! (`t,Q` CSV, `Q` rising linearly from 1e-4 to 0.05 m³/s over 4 s, then held; critical-depth
//! rule, so the boundary's pair is `(d_c, √(g d_c))`, subcritical), with a wall 10 m away that
//! the wave does not reach within the 6 s run. The exact solution is the simple wave whose
//! boundary depth carries the boundary's discharge `q(t) = d_bc(t)·u_bc(t)` on still water's
//! invariant (`spate_exact::SimpleWave::boundary_depth_for_discharge`); its breaking distance
//! here is over 20 m.
//!
//! Measured in 1-D (2026-12-24, this test): level RMS 0.015 / 0.011 / 0.004 cm over 1–6 s at
//! 0.1 / 0.5 / 2 m from the boundary, rise +0.5 / +0.8 / +0.0 % against the exact 3.196 cm;
//! entered mass −0.6 % of `∫ρw q dt` (a quarter of one particle). Three things had to change
//! for that (all 2026-12-24): the inflow imposes the discharge, not the velocity `u_bc`
//! (with `u_bc = √(g d_c)` the invariant gives 0.33 m at full discharge, not 0.235 m); the
//! buffer starts from the boundary condition on the water beside it, not from the
//! hydrograph's first pair (a 1 mm deep buffer let the water run out backwards at 1.3 m/s);
//! and the critical pair counts as subcritical whatever the rounding (at the rows it fell on
//! the supercritical side and imposed 0.063 m). Before: entered +56 %, level RMS 1.9–2.8 cm,
//! rise +52–118 %.

use spate_exact::SimpleWave;
use spate_scene::{Run, Scene, Simulation};
use spate_sph::open::OpenBoundary;

const STILL: f64 = 0.2;
const POINTS: [f64; 3] = [0.1, 0.5, 2.0];

/// A hydrograph CSV of `Q` rising linearly from `q_min` to `q_max` (m³/s) over `rise` s and
/// then held, rows every 0.1 s to `end`.
fn hydrograph(dir: &std::path::Path, q_min: f64, q_max: f64, rise: f64, end: f64) {
    let mut csv = String::from("t,Q\n");
    let rows = (end / 0.1).round() as u32;
    for k in 0..=rows {
        let t = 0.1 * f64::from(k);
        let q = q_min + (q_max - q_min) * (t / rise).min(1.0);
        csv.push_str(&format!("{t},{q}\n"));
    }
    std::fs::write(dir.join("q.csv"), csv).unwrap();
}

/// The 1-D channel (10 m, 0.02 m spacing, wall at 10 m; 6 s), its hydrograph written to
/// `dir`: `Q` from 1e-4 to 0.05 m³/s over 4 s.
fn channel_1d(dir: &std::path::Path) -> Scene {
    hydrograph(dir, 1e-4, 0.05, 4.0, 6.0);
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

/// The 2-D channel (6 × 0.5 m, 0.025 m spacing, walls on both sides and at 6 m; 4 s), its
/// hydrograph written to `dir`: `Q` from 5e-5 to 0.025 m³/s (q = Q/0.5 m) over 2 s.
fn channel_2d(dir: &std::path::Path) -> Scene {
    hydrograph(dir, 5e-5, 0.025, 2.0, 4.0);
    let text = r#"{
      "name": "inflow-hydrograph-2d",
      "description": "Flat 2-D channel 0.5 m wide, still water 0.2 m deep, a discharge hydrograph across x = 0 (inflow), walls on both sides and at 6 m (tests/inflow_hydrograph.rs)",
      "dimension": 2,
      "numerics": {"stabilisation": {"kind": "lax_friedrichs"}, "muscl": true,
        "newton_raphson": {"tolerance": 0.001, "every_steps": 1, "max_iterations": 50},
        "time_step": {"variable": true, "max": 10.0, "courant": 0.4}, "h_coefficient": 1.2},
      "time": {"end": 4.0, "output_interval": 0.5},
      "domain": {"min": [-0.1, -0.05], "max": [6.05, 0.55]},
      "bed": {"type": "flat", "elevation": 0.0},
      "walls": [
        {"type": "segment", "start": [0.0, 0.0], "end": [6.0, 0.0], "normal": [0.0, 1.0], "spacing": 0.0125, "markers": [true, true]},
        {"type": "segment", "start": [0.0, 0.5], "end": [6.0, 0.5], "normal": [0.0, -1.0], "spacing": 0.0125, "markers": [true, true]},
        {"type": "segment", "start": [6.0, 0.0], "end": [6.0, 0.5], "normal": [-1.0, 0.0], "spacing": 0.0125, "markers": [true, true]}],
      "open_boundaries": [{"type": "segment", "start": [0.0, 0.0], "end": [0.0, 0.5], "normal": [1.0, 0.0], "flow": "inflow",
        "spacing": 0.025, "values": {"discharge": {"path": "q.csv"}}}],
      "fluid": [{"type": "block_2d", "origin": [0.0, 0.0], "size": [6.0, 0.5], "spacing": 0.025,
        "surface": [0.2, 0.2, 0.2, 0.2], "u": [0, 0, 0, 0], "v": [0, 0, 0, 0]}]
    }"#;
    Scene::from_json(text, &dir.join("inflow-hydrograph-2d.json")).unwrap_or_else(|e| panic!("{e}"))
}

/// Shepard depth at `x` from the particles within 2h (cubic-spline weights).
fn level<const D: usize>(run: &Run<D>, x: [f64; D]) -> f64 {
    let f = &run.state.fluid;
    let rho_w = run.solver.params().rho_w;
    let (mut s0, mut sd) = (0.0, 0.0);
    for i in 0..f.len() {
        let r = (0..D)
            .map(|k| (f.x[i][k] - x[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        if r < 2.0 * f.h[i] && f.rho[i] > 0.0 {
            let vw = f.mass[i] / f.rho[i] * spate_sph::kernel::w::<D>(r, f.h[i]);
            s0 += vw;
            sd += vw * f.rho[i] / rho_w;
        }
    }
    if s0 > 0.0 {
        sd / s0
    } else {
        0.0
    }
}

/// What one run measured against its exact wave.
struct Measured {
    /// Mass that entered through the boundary and `∫ρw q W dt`, per the boundary's width `W`.
    entered: f64,
    delivered: f64,
    /// One entering particle's mass per unit width at the final discharge.
    particle: f64,
    /// Level RMS against the exact wave over 1 s to the end, and the largest rise with the
    /// exact one, at each of `POINTS`.
    rms: [f64; 3],
    rise: [(f64, f64); 3],
}

/// Run to the end, sampling the level every 0.05 s from 1 s on at `POINTS` (`at` makes the
/// point of a distance from the boundary) against the simple wave of the boundary's `q(t)`.
fn measure<const D: usize>(mut run: Run<D>, at: impl Fn(f64) -> [f64; D]) -> Measured {
    let rho_w = run.solver.params().rho_w;
    let g = run.solver.params().g;
    let end = run.solver.params().end_time;
    let boundary: OpenBoundary<D> = run.state.open.as_ref().unwrap().boundaries[0].clone();
    let width = if D == 1 { 1.0 } else { boundary.length };
    let q = |t: f64| {
        let (d, u) = boundary.values_at(t);
        d * u
    };
    // the exact wave: the boundary depth of q(t) every 0.01 s
    let series: Vec<(f64, f64)> = (0..=(end / 0.01).round() as u32)
        .map(|k| {
            let t = 0.01 * f64::from(k);
            (t, SimpleWave::boundary_depth_for_discharge(g, STILL, q(t)))
        })
        .collect();
    let exact = SimpleWave::new(g, STILL, &series).unwrap();
    assert!(
        exact.breaking_distance() > 2.0 * POINTS[2],
        "breaking distance {}",
        exact.breaking_distance()
    );
    let (mut sq, mut n) = ([0.0; 3], 0u32);
    let mut rise = [(f64::MIN, f64::MIN); 3];
    let (mut delivered, mut t_prev) = (0.0, 0.0);
    let mut next = 1u64;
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
                let d = level(&run, at(x));
                let e = exact.depth(x, t).expect("before breaking");
                sq[k] += (d - e).powi(2);
                rise[k].0 = rise[k].0.max(d - STILL);
                rise[k].1 = rise[k].1.max(e - STILL);
            }
        }
        if rep.finished {
            break;
        }
    }
    assert!((run.state.time - end).abs() < 1e-9);
    let ob = run.state.open.as_ref().unwrap();
    let spacing = boundary.spacing;
    Measured {
        entered: ob.entered.0 / width,
        delivered,
        particle: ob.buffer.mass.iter().cloned().fold(0.0, f64::max) / spacing.powi(D as i32 - 1),
        rms: sq.map(|s| (s / f64::from(n)).sqrt()),
        rise,
    }
}

/// Print `m` and list what is off: the entered mass by more than `particles` particles, a
/// level RMS above `max_rms` (m) or a rise off by more than `max_rise` (relative).
fn judge(label: &str, m: &Measured, particles: f64, max_rms: f64, max_rise: f64) -> Vec<String> {
    let mut failures = Vec::new();
    eprintln!(
        "{label}: entered {:.2} kg/m against ∫ρw q dt {:.2} kg/m ({:+.2} %; one particle {:.2} kg/m)",
        m.entered,
        m.delivered,
        100.0 * (m.entered / m.delivered - 1.0),
        m.particle
    );
    if (m.entered - m.delivered).abs() > particles * m.particle {
        failures.push(format!(
            "{label}: entered {:.2} kg/m against {:.2} kg/m",
            m.entered, m.delivered
        ));
    }
    for (k, &x) in POINTS.iter().enumerate() {
        let rel = m.rise[k].0 / m.rise[k].1 - 1.0;
        eprintln!(
            "{label} at x = {x} m: level RMS {:.3} cm against the simple wave from 1 s, rise {:.3} cm against {:.3} cm ({:+.1} %)",
            100.0 * m.rms[k],
            100.0 * m.rise[k].0,
            100.0 * m.rise[k].1,
            100.0 * rel
        );
        if m.rms[k] > max_rms || rel.abs() > max_rise {
            failures.push(format!(
                "{label} at x = {x}: RMS {:.3} cm, rise {:+.1} %",
                100.0 * m.rms[k],
                100.0 * rel
            ));
        }
    }
    failures
}

#[test]
fn a_discharge_hydrograph_delivers_its_water_as_the_simple_wave_of_its_discharge() {
    let dir = tempfile::tempdir().unwrap();
    let run = match channel_1d(dir.path()).build(dir.path()) {
        Ok(Simulation::D1(r)) => r,
        other => panic!("expected a 1-D run: {:?}", other.err()),
    };
    let m = measure(run, |x| [x]);
    // measured −0.6 % (a quarter of a particle), RMS 0.015 / 0.011 / 0.004 cm, rise +0.5 /
    // +0.8 / +0.0 %; before the fixes of 2026-12-24, +56 %, 1.9-2.8 cm and +52-118 %
    let failures = judge("inflow hydrograph 1-D", &m, 1.0, 0.0005, 0.03);
    assert!(failures.is_empty(), "{}", failures.join("; "));
}

/// Known deviation (2026-12-24, not fixed): in 2-D the mass is right (−0.9 %), but the level
/// at 0.1 / 0.5 / 2 m is 0.27 / 0.26 / 0.13 cm RMS off the simple wave and its rise +13 /
/// +13 / +6 % high, the same at half the spacing (+10 / +13 / +6 %), so not resolution. The
/// water next to the side walls is slow: at x = 1 m, t = 4 s the velocity is 0.17 m/s next
/// to the walls and 0.22 m/s on the centre line (exact 0.216 m/s everywhere), and the slowed
/// water stands higher. In a 2 m wide channel the centre line is within 0.1 cm; without
/// MUSCL the whole channel is slow (0.20 m/s) and 0.6 cm high. Not the inflow's corners
/// (walls carried 0.06 m behind the boundary: the same). The cause is the ghosts' tangential
/// pull; a fix is on branch `exp/wall-band` and in `docs/experiments/wall-band-s17.diff`
/// (RMS 0.035–0.042 cm, rise within 2.2 %), not yet landed. The bounds below hold the
/// deviation where it is; the 1-D figures are the target (docs/benchmarks.md, seventeenth
/// session).
#[test]
fn a_discharge_hydrograph_in_a_2d_channel_delivers_its_water() {
    let dir = tempfile::tempdir().unwrap();
    let run = match channel_2d(dir.path()).build(dir.path()) {
        Ok(Simulation::D2(r)) => r,
        other => panic!("expected a 2-D run: {:?}", other.err()),
    };
    let m = measure(run, |x| [x, 0.25]);
    let failures = judge("inflow hydrograph 2-D", &m, 1.0, 0.0035, 0.16);
    assert!(failures.is_empty(), "{}", failures.join("; "));
}
