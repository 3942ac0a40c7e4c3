//! An open boundary that imposes a time-varying level makes the wave it should: a flat 1-D
//! channel of still water 0.13535 m deep is driven at x = 0 by the Okushiri benchmark's input
//! wave (`jobs/data/okushiri-wave.txt`, a 0.3 cm trough then a 1.6 cm crest) through an
//! outflow-type boundary (the depth imposed, the velocity from the water's outgoing invariant,
//! as in `jobs/okushiri-2d.json`), with a wall 10 m away whose reflection does not come back
//! within the run. The exact solution is the simple wave of the imposed depths
//! (`spate_exact::SimpleWave`, breaking distance 15 m here).
//!
//! Measured level against it near the boundary (2026-12-24, this test, one thread):
//!
//! | | 0.1 m | 0.3 m | 1.0 m |
//! |---|---|---|---|
//! | RMS over 5–14.5 s, the water read at each buffer particle (before) | 0.076 cm | 0.071 cm | 0.056 cm |
//! | peak against the exact 1.619 cm (before) | +13.0 % | +11.8 % | +9.0 % |
//! | RMS, the water read at the boundary point beside it (now) | 0.032 cm | 0.029 cm | 0.025 cm |
//! | peak (now) | +2.1 % | +2.7 % | +1.4 % |

use crate::support::*;
use spate_exact::SimpleWave;
use spate_scene::Scene;

const STILL: f64 = 0.13535;
const END: f64 = 14.5;
const POINTS: [f64; 3] = [0.1, 0.3, 1.0];

fn channel() -> Scene {
    let text = r#"{
      "name": "open-boundary-wave-1d",
      "description": "Flat 1-D channel, still water 0.13535 m deep, the Okushiri input wave imposed as a level at x = 0 (outflow type), wall at 10 m (tests/open_boundary_wave.rs)",
      "dimension": 1,
      "numerics": {"bed_balance": "reference", "stabilisation": {"kind": "lax_friedrichs"}, "muscl": true,
        "newton_raphson": {"tolerance": 0.001, "every_steps": 1, "max_iterations": 50},
        "time_step": {"variable": true, "max": 10.0, "courant": 0.4}, "h_coefficient": 1.2},
      "time": {"end": 14.5, "output_interval": 0.5},
      "domain": {"min": [-0.1], "max": [10.1]},
      "bed": {"type": "plane_slope", "spacing": 0.01875, "flat_until": 0.0, "elevation": 0.0, "slope_degrees": 0.0},
      "walls": [{"type": "end", "at": 10.0, "normal": -1.0, "spacing": 0.009375}],
      "open_boundaries": [{"type": "end", "at": 0.0, "normal": 1.0, "flow": "outflow", "spacing": 0.01875,
        "values": {"series": "data/okushiri-wave.txt"}}],
      "fluid": [{"type": "block_1d", "from": 0.0, "to": 10.0, "spacing": 0.01875, "surface": [0.13535, 0.13535], "velocity": [0.0, 0.0]}]
    }"#;
    Scene::from_json(text, &jobs_dir().join("open-boundary-wave-1d.json"))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The imposed depths `(t, d)` of the shipped series (its first row is the row count).
fn imposed_series() -> Vec<(f64, f64)> {
    numeric_rows(&jobs_dir().join("data/okushiri-wave.txt"))
        .into_iter()
        .filter(|r| r.len() == 3)
        .map(|r| (r[0], r[1]))
        .collect()
}

#[test]
fn an_imposed_level_makes_the_simple_wave_of_its_series() {
    let exact = SimpleWave::new(9.81, STILL, &imposed_series()).unwrap();
    assert!(exact.breaking_distance() > 5.0 * POINTS[2]);
    let mut run = build1(&channel());
    let mut sq = [0.0; 3];
    let mut peaks = [(f64::MIN, f64::MIN); 3];
    let mut n = 0u32;
    let mut next = (5.0 / 0.05) as u64;
    loop {
        let rep = run
            .solver
            .step(&mut run.state)
            .unwrap_or_else(|e| panic!("numerical failure: {e}"));
        let t = run.state.time;
        if t >= next as f64 * 0.05 - 1e-9 {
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
        if t >= END || rep.finished {
            break;
        }
    }
    let mut failures = Vec::new();
    for (k, &x) in POINTS.iter().enumerate() {
        let rms = (sq[k] / f64::from(n)).sqrt();
        let peak = peaks[k].0 / peaks[k].1 - 1.0;
        eprintln!(
            "open boundary wave at x = {x} m: level RMS {:.4} cm against the simple wave over 5-{END} s ({n} samples), peak {:.3} cm against {:.3} cm ({:+.1} %)",
            100.0 * rms,
            100.0 * peaks[k].0,
            100.0 * peaks[k].1,
            100.0 * peak
        );
        // measured 0.032-0.025 cm and +1.4-2.7 %; reading the water at each buffer particle
        // gave 0.076-0.056 cm and +9-13 %
        if rms > 0.0005 || peak.abs() > 0.05 {
            failures.push(format!(
                "x = {x}: RMS {:.4} cm, peak {:+.1} %",
                100.0 * rms,
                100.0 * peak
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("; "));
}
