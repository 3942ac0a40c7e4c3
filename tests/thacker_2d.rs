//! Thacker's planar surface in a paraboloid (guide 4.3.1, SCHEME.md §13.4): depth,
//! velocity and the moving shoreline through one full period, at two resolutions.

use crate::support;
use spate_exact::{ErrorNorms, ThackerPlanar};
use support::*;

struct Result {
    l1_end: f64,
    worst_l1: f64,
    worst_speed_err: f64,
    worst_centre_err: f64,
    worst_shore_err: f64,
    particles: usize,
}

fn thacker(factor: f64) -> Result {
    let mut s = scene("thacker-2d");
    scale_spacing(&mut s, factor);
    let exact = ThackerPlanar::seed_case(9.81).unwrap();
    let mut run = build2(&s);
    let n0 = run.state.fluid.len();
    let m0 = run.state.total_mass();
    let (mut worst_l1, mut worst_speed, mut worst_centre, mut l1_end) =
        (0.0f64, 0.0f64, 0.0f64, 0.0);
    let mut worst_shore = 0.0f64;
    run_to_output(&mut run, 20, |r, rep| {
        if rep.output.is_none() {
            return;
        }
        let t = r.state.time;
        let f = &r.state.fluid;
        let norms = ErrorNorms::from_pairs(
            (0..f.len()).map(|i| (depth(r, i), exact.depth_at(f.x[i][0], f.x[i][1], t))),
        );
        // velocity is uniform in the exact solution: compare the mass-weighted mean
        let m: f64 = f.mass.iter().sum();
        let mean =
            f.v.iter()
                .zip(&f.mass)
                .fold(nalgebra::Vector2::zeros(), |a, (v, mi)| a + v * *mi)
                / m;
        let ue = exact.uniform_velocity(t);
        let speed_err = ((mean[0] - ue[0]).powi(2) + (mean[1] - ue[1]).powi(2)).sqrt();
        // shoreline: the wet disc's centre is the volume centroid of the lens
        let c =
            f.x.iter()
                .zip(&f.mass)
                .fold(nalgebra::Vector2::zeros(), |a, (x, mi)| a + x * *mi)
                / m;
        let ce = exact.wet_centre(t);
        let centre_err = ((c[0] - ce[0]).powi(2) + (c[1] - ce[1]).powi(2)).sqrt();
        // shoreline radius: the outermost particle's distance from the exact wet centre
        let reach =
            f.x.iter()
                .map(|x| ((x[0] - ce[0]).powi(2) + (x[1] - ce[1]).powi(2)).sqrt())
                .fold(0.0, f64::max);
        worst_shore = worst_shore.max((reach - exact.wet_radius()).abs());
        worst_l1 = worst_l1.max(norms.rel_l1);
        worst_speed = worst_speed.max(speed_err);
        worst_centre = worst_centre.max(centre_err);
        l1_end = norms.rel_l1;
        assert!(all_finite(r));
    });
    assert!(
        (run.state.time - exact.period()).abs() < 0.01,
        "ran to {}",
        run.state.time
    );
    assert_eq!(
        run.state.fluid.len(),
        n0,
        "no particle may be lost in the closed basin"
    );
    assert_eq!(run.state.total_mass(), m0, "mass must be conserved exactly");
    Result {
        l1_end,
        worst_l1,
        worst_speed_err: worst_speed,
        worst_centre_err: worst_centre,
        worst_shore_err: worst_shore,
        particles: n0,
    }
}

/// Tier 1: the coarse (100 m) run alone, one full period: paraboloid bed, a moving shoreline
/// and the Ω/NR path, in a few seconds.
#[test]
fn thacker_coarse_full_period_depth_velocity_and_shoreline() {
    let r = thacker(2.0);
    eprintln!(
        "Thacker 100 m: {} particles, rel L1 at one period {:.4e}, worst over the period {:.4e}, \
         mean-velocity error ≤ {:.4} m/s, wet-centre error ≤ {:.2} m, shoreline radius error ≤ {:.1} m",
        r.particles, r.l1_end, r.worst_l1, r.worst_speed_err, r.worst_centre_err, r.worst_shore_err
    );
    assert!(
        r.l1_end < COARSE_L1_END,
        "L1 at one period {:.4e}",
        r.l1_end
    );
    assert!(r.worst_l1 < COARSE_WORST_L1, "worst L1 {:.4e}", r.worst_l1);
    assert!(
        r.worst_speed_err < COARSE_SPEED,
        "mean velocity off by {}",
        r.worst_speed_err
    );
    assert!(
        r.worst_centre_err < COARSE_CENTRE,
        "wet-disc centre off by {} m",
        r.worst_centre_err
    );
    assert!(
        r.worst_shore_err < 100.0,
        "shoreline radius off by {} m (spacing 100 m)",
        r.worst_shore_err
    );
}

#[test]
#[ignore = "tier 2: Thacker at 100 m and 50 m, one period each"]
fn tier2_thacker_full_period_depth_velocity_and_shoreline() {
    let coarse = thacker(2.0);
    let base = thacker(1.0);
    for (name, r) in [("100 m", &coarse), ("50 m", &base)] {
        eprintln!(
            "Thacker {name}: {} particles, rel L1 at one period {:.4e}, worst over the period {:.4e}, \
             mean-velocity error ≤ {:.4} m/s, wet-centre error ≤ {:.2} m, shoreline radius error ≤ {:.1} m",
            r.particles, r.l1_end, r.worst_l1, r.worst_speed_err, r.worst_centre_err, r.worst_shore_err
        );
    }
    // the original Fortran reaches 0.13 % at one period at 50 m
    assert!(base.l1_end < 1.0e-3, "L1 at one period {:.4e}", base.l1_end);
    assert!(
        base.worst_l1 < 1.2e-3,
        "worst L1 over the period {:.4e}",
        base.worst_l1
    );
    assert!(
        base.worst_speed_err < 0.005,
        "mean velocity off by {}",
        base.worst_speed_err
    );
    assert!(
        base.worst_centre_err < 1.0,
        "wet-disc centre off by {} m",
        base.worst_centre_err
    );
    assert!(
        base.worst_shore_err < 50.0,
        "shoreline radius off by {} m (spacing 50 m)",
        base.worst_shore_err
    );
    assert!(
        base.l1_end < 0.7 * coarse.l1_end,
        "error must shrink: {:.4e} → {:.4e}",
        coarse.l1_end,
        base.l1_end
    );
}

// Bounds of the coarse tier-1 run, about 1.25× what it measures (2026-12-17: rel L1 3.18e-3 at
// one period, worst 3.46e-3, mean velocity within 1.0 mm/s, centre within 0.10 m, shoreline
// within 62.9 m).
const COARSE_L1_END: f64 = 4.0e-3;
const COARSE_WORST_L1: f64 = 4.3e-3;
const COARSE_SPEED: f64 = 0.003;
const COARSE_CENTRE: f64 = 0.5;
