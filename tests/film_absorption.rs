//! Film particles overrun by deeper water are absorbed by a neighbour
//! (`crates/spate-sph/src/absorb.rs`, `numerics.film_absorption`).
//!
//! A 5 cm dam break in a walled channel runs over a still film 0.5 mm deep laid on the same
//! 1 cm lattice, so each film particle carries 1/100 of a reservoir particle's mass. Once the
//! bore has run over them, the film particles kept (the reference's way, `film_absorption:
//! false`) stand in the bore's water with `h` at its floor, a tenth of their `h0`, and set the
//! time step; absorbed, they leave no particle below a quarter of its `h0`, and the bore is
//! where it was.

use crate::support;
use spate_scene::Scene;
use support::*;

fn bore_over_film(absorb: bool) -> Scene {
    let text = r#"{
      "name": "bore-over-film-2d",
      "description": "A 5 cm dam break over a 0.5 mm film in a walled channel (tests/film_absorption.rs)",
      "dimension": 2,
      "numerics": {"stabilisation": {"kind": "lax_friedrichs"}, "muscl": true,
        "newton_raphson": {"tolerance": 0.001, "every_steps": 1, "max_iterations": 50},
        "time_step": {"variable": true, "max": 10.0, "courant": 0.4}, "h_coefficient": 1.2,
        "film_absorption": ABSORB},
      "time": {"end": 0.5, "output_interval": 0.5},
      "domain": {"min": [-0.1, -0.05], "max": [1.1, 0.25]},
      "bed": {"type": "flat", "elevation": 0.0},
      "walls": [
        {"type": "segment", "start": [0.0, 0.0], "end": [1.0, 0.0], "normal": [0.0, 1.0], "spacing": 0.005, "markers": [true, true]},
        {"type": "segment", "start": [1.0, 0.0], "end": [1.0, 0.2], "normal": [-1.0, 0.0], "spacing": 0.005, "markers": [true, true]},
        {"type": "segment", "start": [1.0, 0.2], "end": [0.0, 0.2], "normal": [0.0, -1.0], "spacing": 0.005, "markers": [true, true]},
        {"type": "segment", "start": [0.0, 0.2], "end": [0.0, 0.0], "normal": [1.0, 0.0], "spacing": 0.005, "markers": [true, true]}],
      "fluid": [
        {"type": "block_2d", "origin": [0.0, 0.0], "size": [0.3, 0.2], "spacing": 0.01,
         "surface": [0.05, 0.05, 0.05, 0.05], "u": [0, 0, 0, 0], "v": [0, 0, 0, 0]},
        {"type": "block_2d", "origin": [0.3, 0.0], "size": [0.7, 0.2], "spacing": 0.01,
         "surface": [0.0005, 0.0005, 0.0005, 0.0005], "u": [0, 0, 0, 0], "v": [0, 0, 0, 0]}]
    }"#
    .replace("ABSORB", if absorb { "true" } else { "false" });
    Scene::from_json(&text, &jobs_dir().join("bore-over-film-2d.json"))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// What a run of the scene shows at t = 0.5 s.
struct Outcome {
    steps: u64,
    /// Steps whose time step an overrun particle (`h < h0/4`) set.
    set_by_overrun: u64,
    absorbed: u64,
    particles: usize,
    /// Smallest `h/h0` of any particle.
    h_ratio_min: f64,
    /// Centre of the last 3 cm window whose water stands at half the bore's exact depth or more.
    front: f64,
    /// Earth mover's distance (m) between the water's distribution along the channel and
    /// Stoker's.
    l1: f64,
    /// Volume of water beyond x = 0.3 m (m³).
    volume_beyond: f64,
    mass_defect: f64,
    /// The state's bits (positions, velocities, masses, `h`), to compare thread counts.
    bits: Vec<u64>,
}

fn run(absorb: bool) -> Outcome {
    let mut run = build2(&bore_over_film(absorb));
    let m0 = run.state.total_mass();
    let (mut absorbed, mut set_by_overrun) = (0u64, 0u64);
    // every particle of the scene has h0 = 1.2 × 0.01 m
    let steps = run_to_output(&mut run, 1, |_, rep| {
        absorbed += u64::from(rep.absorbed);
        if rep.dt_limiter.as_ref().is_some_and(|l| l.h < 0.25 * 0.012) {
            set_by_overrun += 1;
        }
    });
    let f = &run.state.fluid;
    let rho_w = run.solver.params().rho_w;
    let mut out = Outcome {
        steps,
        set_by_overrun,
        absorbed,
        particles: f.len(),
        h_ratio_min: f64::INFINITY,
        front: 0.0,
        l1: 0.0,
        volume_beyond: 0.0,
        mass_defect: (run.state.total_mass() - m0) / m0,
        bits: Vec::new(),
    };
    // where the water is: the distance (earth mover's, m) between the distribution of its
    // volume along the channel and Stoker's, so water missing anywhere counts
    let mut along: Vec<(f64, f64)> = (0..f.len())
        .map(|i| {
            out.h_ratio_min = out.h_ratio_min.min(f.h[i] / f.h0[i]);
            (f.x[i][0], f.mass[i] / rho_w)
        })
        .collect();
    along.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = along.iter().map(|p| p.1).sum();
    out.volume_beyond = along.iter().filter(|p| p.0 > 0.3).map(|p| p.1).sum();
    let exact = stoker();
    let dx = 1e-3;
    let exact_depth: Vec<f64> = (0..1000)
        .map(|k| exact.state((k as f64 + 0.5) * dx, 0.5).0)
        .collect();
    let exact_total: f64 = exact_depth.iter().sum::<f64>() * dx;
    let (mut c_sph, mut c_exact, mut next) = (0.0, 0.0, 0);
    for (k, d) in exact_depth.iter().enumerate() {
        let x = (k + 1) as f64 * dx;
        while next < along.len() && along[next].0 < x {
            c_sph += along[next].1 / total;
            next += 1;
        }
        c_exact += d * dx / exact_total;
        out.l1 += (c_sph - c_exact).abs() * dx;
    }
    // the bore's front: the last 3 cm window holding half the bore's exact depth or more
    let width = 0.2;
    for k in 0..100 {
        let (lo, hi) = (k as f64 * 0.01, k as f64 * 0.01 + 0.03);
        let v: f64 = along
            .iter()
            .filter(|p| p.0 >= lo && p.0 < hi)
            .map(|p| p.1)
            .sum();
        if v / (0.03 * width) >= 0.5 * exact.middle_depth() {
            out.front = hi - 0.015;
        }
    }
    for i in 0..f.len() {
        out.bits
            .extend(f.x[i].iter().chain(f.v_half[i].iter()).map(|c| c.to_bits()));
        out.bits
            .extend([f.mass[i], f.h[i], f.rho[i]].map(f64::to_bits));
    }
    out
}

/// The 1-D exact solution of the scene's dam break (valid until the rarefaction, reflected
/// at x = 0 from t = 0.43 s, comes back past x = 0.1 m).
fn stoker() -> spate_exact::Stoker {
    spate_exact::Stoker::new(9.81, 0.05, 0.0005, 0.3).expect("a Stoker solution")
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
        .install(f)
}

#[test]
fn a_bore_over_a_film_absorbs_the_film_particles_and_keeps_its_front() {
    let on = in_pool(2, || run(true));
    let off = run(false);
    for (label, o) in [("absorbed", &on), ("kept", &off)] {
        eprintln!(
            "bore over a film, t = 0.5 s, film particles {label}: {} steps ({} set by a particle with h < h0/4), {} absorbed, {} particles, smallest h/h0 {:.3}, bore front at x = {:.3} m (exact {:.3} m), earth mover's distance from Stoker {:.4} m, {:.4e} m³ beyond x = 0.3 m, mass defect {:.1e}",
            o.steps, o.set_by_overrun, o.absorbed, o.particles, o.h_ratio_min, o.front, stoker().shock_position(0.5), o.l1, o.volume_beyond, o.mass_defect
        );
    }
    // kept, the overrun film particles sit at the h floor (h0/10) and set the time step
    assert!(
        off.h_ratio_min < 0.15,
        "kept: smallest h/h0 {}",
        off.h_ratio_min
    );
    assert_eq!(off.absorbed, 0);
    assert!(
        off.set_by_overrun > 50,
        "kept: {} steps set by an overrun particle",
        off.set_by_overrun
    );
    // absorbed: no particle left below a quarter of its h0 at the end, the time step set by
    // an overrun particle a quarter as often or less, mass exact
    assert!(on.absorbed > 100, "{} absorbed", on.absorbed);
    assert!(
        on.h_ratio_min > 0.2,
        "absorbed: smallest h/h0 {}",
        on.h_ratio_min
    );
    assert!(
        4 * on.set_by_overrun < off.set_by_overrun,
        "absorbed: {} steps set by an overrun particle against {} kept",
        on.set_by_overrun,
        off.set_by_overrun
    );
    assert!(on.mass_defect.abs() < 1e-13 && off.mass_defect.abs() < 1e-13);
    // the water is where it was: the bore's front within two bins, the depth no further from
    // Stoker's, the volume past the dam within 1 %
    assert!(
        (on.front - off.front).abs() < 0.02,
        "front {} against {}",
        on.front,
        off.front
    );
    assert!(
        on.l1 < 1.1 * off.l1 && on.l1 < 0.2,
        "L1 {} against {} kept",
        on.l1,
        off.l1
    );
    assert!(
        (on.volume_beyond / off.volume_beyond - 1.0).abs() < 0.01,
        "volume beyond the dam {} against {}",
        on.volume_beyond,
        off.volume_beyond
    );
    // absorptions run in index order: the same bits on one thread
    assert!(
        in_pool(1, || run(true)).bits == on.bits,
        "1 and 2 threads differ"
    );
}
