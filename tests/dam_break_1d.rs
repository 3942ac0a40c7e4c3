//! 1-D dam breaks against their exact solutions: Stoker (wet bed, guide 4.2.1) and Ritter
//! (dry bed, guide 4.2.2), over the WHOLE channel at every output time of the seed case.
//!
//! The shipped scenes are closed channels (walls at x = 0 and x = 2000 m), a deviation from
//! the seed files whose 1-D domain has open ends: through open ends the water ran out and the
//! whole-domain error grew to 13.5 % (wet) and 15 % (dry) by t = 50 s. The exact solutions
//! hold in the closed channel while no wave reaches a wall: at t = 50 s the Stoker
//! rarefaction head is at 504.8 m and the shock at 1467.7 m, the Ritter front at 1990.5 m
//! (checked in `waves_stay_clear_of_the_walls`).
//!
//! The comparison is on a fixed grid of points (every metre), not at the particles: the
//! depth at a point is the Shepard interpolation of the particles' depths and 0 where no
//! particle's support reaches it, so water missing from a part of the channel counts.

use crate::support;
use spate_exact::{ErrorNorms, Ritter, Stoker};
use spate_scene::{Bed, BedBalanceSpec, BedBlock, Scene};
use support::*;

/// Output times of the seed cases (interval 10 s): outputs 1..=5 are 10..50 s.
const OUTPUTS: u64 = 5;
const LENGTH: f64 = 2000.0;

/// Relative depth errors over the whole channel, on a 1 m grid of points.
fn whole_domain(run: &spate_scene::Run<1>, exact: impl Fn(f64) -> f64) -> ErrorNorms {
    let n = LENGTH as usize;
    ErrorNorms::from_pairs((0..n).map(|k| {
        let x = k as f64 + 0.5;
        (shepard_depth(run, x), exact(x))
    }))
}

/// Whole-domain relative L1 at each output time 10..50 s, after scaling the spacing.
fn stoker_errors(factor: f64) -> Vec<f64> {
    let mut s = scene("dam-break-1d-wet");
    scale_spacing(&mut s, factor);
    let mut run = build1(&s);
    let exact = Stoker::new(9.81, 10.0, 5.0, 1000.0).unwrap();
    let mut out = Vec::new();
    for k in 1..=OUTPUTS {
        run_to_output(&mut run, k, |_, _| {});
        assert!(all_finite(&run));
        let t = run.state.time;
        out.push(whole_domain(&run, |x| exact.state(x, t).0).rel_l1);
    }
    out
}

fn ritter_errors(factor: f64) -> (Vec<f64>, f64) {
    let mut s = scene("dam-break-1d-dry");
    scale_spacing(&mut s, factor);
    ritter_errors_of(&s)
}

/// The shipped dry dam break over a flat bed carried by bottom particles (flat where the
/// water goes; a raised block behind the upstream wall, out of every kernel's reach, keeps
/// the bed from being recognised as uniform), so the bed terms of `balance` run.
fn ritter_over_bottom_particles(balance: BedBalanceSpec) -> Scene {
    let mut s = scene("dam-break-1d-dry");
    s.domain.min = vec![-100.0];
    let block = |lo: f64, hi: f64, elevation: f64| BedBlock {
        min: vec![lo],
        max: vec![hi],
        elevation,
        spacing: 10.0,
        h_coefficient: 1.2,
        manning: 0.0,
    };
    s.bed = Bed::Blocks {
        blocks: vec![block(-30.0, 2000.0, 0.0), block(-100.0, -30.0, 1.0)],
    };
    s.numerics.bed_balance = Some(balance);
    s
}

fn ritter_errors_of(s: &Scene) -> (Vec<f64>, f64) {
    let mut run = build1(s);
    let exact = Ritter::new(9.81, 10.0, 1000.0).unwrap();
    let mut max_front_excess = f64::NEG_INFINITY;
    let mut out = Vec::new();
    for k in 1..=OUTPUTS {
        run_to_output(&mut run, k, |r, _| {
            let front = r
                .state
                .fluid
                .x
                .iter()
                .map(|x| x[0])
                .fold(f64::MIN, f64::max);
            max_front_excess = max_front_excess.max(front - exact.front_position(r.state.time));
            assert!(all_finite(r), "non-finite value at t = {}", r.state.time);
        });
        let t = run.state.time;
        out.push(whole_domain(&run, |x| exact.state(x, t).0).rel_l1);
    }
    (out, max_front_excess)
}

#[test]
fn waves_stay_clear_of_the_walls() {
    let st = Stoker::new(9.81, 10.0, 5.0, 1000.0).unwrap();
    let ri = Ritter::new(9.81, 10.0, 1000.0).unwrap();
    let t = 10.0 * OUTPUTS as f64;
    assert!(st.head_position(t) > 0.0 && st.shock_position(t) < LENGTH);
    assert!(ri.head_position(t) > 0.0 && ri.front_position(t) < LENGTH);
    eprintln!(
        "t = {t} s: Stoker head {:.1} m, shock {:.1} m; Ritter head {:.1} m, front {:.1} m",
        st.head_position(t),
        st.shock_position(t),
        ri.head_position(t),
        ri.front_position(t)
    );
}

#[test]
fn stoker_whole_channel_error_at_every_output() {
    let e = stoker_errors(1.0);
    eprintln!("Stoker whole-domain rel L1 at 10..50 s (Δx 10/20 m): {e:.4?}");
    for (k, err) in e.iter().enumerate() {
        assert!(
            *err <= 0.015,
            "Stoker whole-domain L1 {err:.4e} at t = {} s",
            10 * (k + 1)
        );
    }
}

#[test]
fn ritter_whole_channel_error_at_every_output() {
    let (e, excess) = ritter_errors(1.0);
    eprintln!("Ritter whole-domain rel L1 at 10..50 s (Δx 10 m): {e:.4?}; front ahead of exact by at most {excess:.2} m");
    for (k, err) in e.iter().enumerate() {
        assert!(
            *err <= 0.02,
            "Ritter whole-domain L1 {err:.4e} at t = {} s",
            10 * (k + 1)
        );
    }
    // the particle cloud's edge may sit up to one smoothing length ahead of the exact
    // front at the first steps (particles, not a contour); it must never run faster
    assert!(excess < 12.0, "front ahead of exact by {excess} m");
}

/// A dry front over a bed of bottom particles: the balanced form must move the water out
/// over dry ground (its difference form alone sees no surface drop beyond the last particle;
/// the front term supplies it) as well as the reference form does.
#[test]
fn ritter_over_bottom_particles_both_bed_forms() {
    let (eb, xb) = ritter_errors_of(&ritter_over_bottom_particles(
        BedBalanceSpec::SurfaceGradient,
    ));
    let (er, xr) = ritter_errors_of(&ritter_over_bottom_particles(BedBalanceSpec::Reference));
    eprintln!("Ritter over bottom particles, rel L1 at 10..50 s: surface_gradient {eb:.4?} (front excess {xb:.2} m), reference {er:.4?} (front excess {xr:.2} m)");
    for (k, (b, r)) in eb.iter().zip(&er).enumerate() {
        let t = 10 * (k + 1);
        // measured 2026-12-18: 2.3–2.6 % (the sparse tip: 101 particles), reference 1.7 %
        assert!(*b <= 0.03, "surface_gradient: L1 {b:.4e} at t = {t} s");
        assert!(*r <= 0.02, "reference: L1 {r:.4e} at t = {t} s");
    }
    assert!(
        xb < 12.0 && xr < 12.0,
        "front ahead of exact: {xb} / {xr} m"
    );
}

#[test]
fn whole_channel_errors_shrink_with_spacing() {
    let (sc, sf) = (stoker_errors(1.0), stoker_errors(0.5));
    let (rc, rf) = (ritter_errors(1.0).0, ritter_errors(0.5).0);
    eprintln!(
        "rel L1 at 40 s, seed / half spacing: Stoker {:.4e} / {:.4e}, Ritter {:.4e} / {:.4e}",
        sc[3], sf[3], rc[3], rf[3]
    );
    assert!(sf[3] < 0.8 * sc[3], "Stoker: {:.4e} → {:.4e}", sc[3], sf[3]);
    assert!(rf[3] < 0.8 * rc[3], "Ritter: {:.4e} → {:.4e}", rc[3], rf[3]);
}

#[test]
fn stoker_plateau_and_shock_position() {
    let mut run = build1(&scene("dam-break-1d-wet"));
    run_to_output(&mut run, 4, |_, _| {});
    let exact = Stoker::new(9.81, 10.0, 5.0, 1000.0).unwrap();
    let f = &run.state.fluid;
    // middle state between the tail of the rarefaction and the shock
    let (tail, shock) = (exact.tail_position(40.0), exact.shock_position(40.0));
    let mid: Vec<usize> = (0..f.len())
        .filter(|&i| f.x[i][0] > tail + 120.0 && f.x[i][0] < shock - 100.0)
        .collect();
    assert!(mid.len() > 10);
    // the contact (where the 10 m and 20 m spacings meet, moving at u_m) carries a wiggle
    let contact = 1000.0 + exact.middle_velocity() * 40.0;
    for &i in &mid {
        let d = depth(&run, i);
        let tol = if (f.x[i][0] - contact).abs() < 50.0 {
            0.3
        } else {
            0.06
        };
        assert!(
            (d - exact.middle_depth()).abs() < tol,
            "plateau depth {d} at x = {}",
            f.x[i][0]
        );
        assert!(
            (f.v[i][0] - exact.middle_velocity()).abs() < 0.06,
            "plateau velocity {}",
            f.v[i][0]
        );
    }
    // the shock: where depth crosses the mean of the plateau and the downstream depth
    let level = 0.5 * (exact.middle_depth() + 5.0);
    let xs = (1..f.len())
        .find(|&i| f.x[i][0] > tail && depth(&run, i - 1) > level && depth(&run, i) <= level)
        .map(|i| f.x[i][0])
        .unwrap();
    assert!((xs - shock).abs() < 25.0, "shock at {xs}, exact {shock}");
}
