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

/// One period at `factor` times the seed spacing; `exact`: the paraboloid read from its
/// formula (the default), else summed from the bottom particles as SWE-SPHysics does.
fn thacker(factor: f64, exact: bool) -> Result {
    let mut s = scene("thacker-2d");
    scale_spacing(&mut s, factor);
    s.numerics.exact_bed = Some(exact);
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
    let r = thacker(2.0, true);
    eprintln!(
        "Thacker 100 m: {} particles, rel L1 at one period {:.4e}, worst over the period {:.4e}, \
         mean-velocity error ≤ {:.4} m/s, wet-centre error ≤ {:.2} m, shoreline radius error ≤ {:.1} m",
        r.particles, r.l1_end, r.worst_l1, r.worst_speed_err, r.worst_centre_err, r.worst_shore_err
    );
    r.check(&COARSE, "100 m");
}

#[test]
#[ignore = "tier 2: Thacker at 100 m and 50 m, one period each"]
fn tier2_thacker_full_period_depth_velocity_and_shoreline() {
    let coarse = thacker(2.0, true);
    let base = thacker(1.0, true);
    // the bed summed from the bottom particles, side by side
    let summed = thacker(1.0, false);
    for (name, r) in [
        ("100 m", &coarse),
        ("50 m", &base),
        ("50 m, bed summed", &summed),
    ] {
        eprintln!(
            "Thacker {name}: {} particles, rel L1 at one period {:.4e}, worst over the period {:.4e}, \
             mean-velocity error ≤ {:.4} m/s, wet-centre error ≤ {:.2} m, shoreline radius error ≤ {:.1} m",
            r.particles, r.l1_end, r.worst_l1, r.worst_speed_err, r.worst_centre_err, r.worst_shore_err
        );
    }
    // the original Fortran reaches 0.13 % at one period at 50 m; the bed summed as it does,
    // 4.7e-4 (2026-12-25); read from its formula, 1.4e-5
    let formula = Bounds {
        l1_end: 2.0e-5,
        worst_l1: 2.5e-5,
        speed: 5e-4,
        centre: 0.05,
        shore: 25.0,
    };
    let sums = Bounds {
        l1_end: 1.0e-3,
        worst_l1: 1.2e-3,
        speed: 0.005,
        centre: 1.0,
        shore: 50.0,
    };
    base.check(&formula, "50 m");
    summed.check(&sums, "50 m, bed summed");
    assert!(
        base.l1_end < 0.7 * coarse.l1_end,
        "error must shrink: {:.4e} → {:.4e}",
        coarse.l1_end,
        base.l1_end
    );
}

// Bounds of the coarse tier-1 run, about 1.3× what it measures with the bed read from its
// formula (2026-12-25: rel L1 3.27e-5 at one period, worst 3.69e-5, mean velocity within
// 0.7 mm/s, centre within 0.06 m, shoreline within 35.6 m; summed from the bottom particles,
// 2026-12-17: 3.18e-3, 3.46e-3, 1.0 mm/s, 0.10 m, 62.9 m).
const COARSE: Bounds = Bounds {
    l1_end: 4.5e-5,
    worst_l1: 5.0e-5,
    speed: 0.001,
    centre: 0.1,
    shore: 45.0,
};

/// Upper bounds on a run's [`Result`] figures.
struct Bounds {
    l1_end: f64,
    worst_l1: f64,
    /// Mean velocity (m/s).
    speed: f64,
    /// Wet-disc centre (m).
    centre: f64,
    /// Shoreline radius (m).
    shore: f64,
}

impl Result {
    /// Assert every figure within `b` (`name`: the run, for the messages).
    fn check(&self, b: &Bounds, name: &str) {
        assert!(
            self.l1_end < b.l1_end,
            "{name}: L1 at one period {:.4e}",
            self.l1_end
        );
        assert!(
            self.worst_l1 < b.worst_l1,
            "{name}: worst L1 over the period {:.4e}",
            self.worst_l1
        );
        assert!(
            self.worst_speed_err < b.speed,
            "{name}: mean velocity off by {}",
            self.worst_speed_err
        );
        assert!(
            self.worst_centre_err < b.centre,
            "{name}: wet-disc centre off by {} m",
            self.worst_centre_err
        );
        assert!(
            self.worst_shore_err < b.shore,
            "{name}: shoreline radius off by {} m",
            self.worst_shore_err
        );
    }
}

/// The paraboloid read from its formula is the bed the bottom particles describe: the
/// bottom particles' Shepard sums read the same slope, and the same elevation less the
/// kernel's smoothing of a constant curvature (an offset of a few millimetres, nearly
/// uniform). A wrong centre, radius or height in the formula would show here. (The sums'
/// curvature is not compared: on this bed, `h_b = 1.2 Δb`, it is off by ten times the
/// formula's 2.2e-6 1/m.)
#[test]
fn thacker_bed_formula_matches_the_bottom_particles() {
    let bed_of = |exact: bool| {
        let mut s = scene("thacker-2d");
        s.numerics.exact_bed = Some(exact);
        let run = build2(&s);
        assert_eq!(run.solver.params().exact_bed.is_some(), exact);
        let f = &run.state.fluid;
        (f.bed.clone(), f.bed_grad.clone(), f.bed_hess.clone())
    };
    let (b_sum, g_sum, h_sum) = bed_of(false);
    let (b_exact, g_exact, h_exact) = bed_of(true);
    let offsets: Vec<f64> = b_sum.iter().zip(&b_exact).map(|(s, e)| s - e).collect();
    let (lo, hi) = offsets
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), o| {
            (l.min(*o), h.max(*o))
        });
    let slope = g_sum
        .iter()
        .zip(&g_exact)
        .map(|(s, e)| (s - e).norm())
        .fold(0.0, f64::max);
    let curvature = h_sum
        .iter()
        .zip(&h_exact)
        .map(|(s, e)| (s - e).abs().max())
        .fold(0.0, f64::max);
    eprintln!(
        "Thacker bed, sums − formula: elevation {lo:.3e} … {hi:.3e} m, slope ≤ {slope:.2e}, \
         curvature ≤ {curvature:.2e} 1/m (formula: slope ≤ {:.2e}, curvature {:.2e})",
        g_exact.iter().map(|g| g.norm()).fold(0.0, f64::max),
        h_exact[0][(0, 0)]
    );
    // measured 2026-12-25: 2.21e-3 … 2.96e-3 m, slope within 7.4e-7 (of up to 1e-2)
    assert!(lo > 1e-3 && hi < 4e-3, "offset {lo} … {hi} m");
    assert!(slope < 1e-5, "slope off by {slope}");
}
