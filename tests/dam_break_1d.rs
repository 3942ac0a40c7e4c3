//! 1-D dam breaks against their exact solutions: Stoker (wet bed, guide 4.2.1) and Ritter
//! (dry bed, guide 4.2.2), at the shipped resolution and at half the spacing.

mod support;
use spate_exact::{ErrorNorms, Ritter, Stoker};
use support::*;

const T: u64 = 4; // compare at output 4 = 40 s (interval 10 s)

/// Relative L1/L2 depth error against `exact` over particles with `lo < x < hi`.
fn errors(run: &spate_scene::Run<1>, exact: impl Fn(f64) -> f64, lo: f64, hi: f64) -> ErrorNorms {
    ErrorNorms::from_pairs(
        (0..run.state.fluid.len())
            .filter(|&i| (lo..hi).contains(&run.state.fluid.x[i][0]))
            .map(|i| (depth(run, i), exact(run.state.fluid.x[i][0]))),
    )
}

fn stoker_error(factor: f64) -> ErrorNorms {
    let mut s = scene("dam-break-1d-wet");
    scale_spacing(&mut s, factor);
    let mut run = build1(&s);
    run_to_output(&mut run, T, |_, _| {});
    assert!(all_finite(&run));
    let exact = Stoker::new(9.81, 10.0, 5.0, 1000.0).unwrap();
    // the domain ends have no walls: rarefactions enter from x = 0 and x = 2000 at
    // √(g h); the window [650, 1650] stays clear of them at t = 40 s
    errors(&run, |x| exact.state(x, 40.0).0, 650.0, 1650.0)
}

#[test]
fn stoker_wet_dam_break_error_is_small_and_shrinks_with_spacing() {
    let coarse = stoker_error(1.0);
    let fine = stoker_error(0.5);
    eprintln!(
        "Stoker rel L1: {:.4e} (Δx 10/20 m), {:.4e} (5/10 m); rel L2 {:.4e}, {:.4e}",
        coarse.rel_l1, fine.rel_l1, coarse.rel_l2, fine.rel_l2
    );
    assert!(
        coarse.rel_l1 < 0.023,
        "Stoker L1 {:.4e} at the shipped spacing",
        coarse.rel_l1
    );
    assert!(
        fine.rel_l1 < 0.014,
        "Stoker L1 {:.4e} at half spacing",
        fine.rel_l1
    );
    assert!(
        fine.rel_l1 < 0.8 * coarse.rel_l1,
        "error must shrink with spacing: {:.4e} → {:.4e}",
        coarse.rel_l1,
        fine.rel_l1
    );
}

#[test]
fn stoker_plateau_and_shock_position() {
    let mut run = build1(&scene("dam-break-1d-wet"));
    run_to_output(&mut run, T, |_, _| {});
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

fn ritter_error(factor: f64) -> (ErrorNorms, f64) {
    let mut s = scene("dam-break-1d-dry");
    scale_spacing(&mut s, factor);
    let mut run = build1(&s);
    let exact = Ritter::new(9.81, 10.0, 1000.0).unwrap();
    let mut max_front_excess = f64::NEG_INFINITY;
    run_to_output(&mut run, T, |r, _| {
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
    let front = exact.front_position(40.0);
    (
        errors(&run, |x| exact.state(x, 40.0).0, 650.0, front),
        max_front_excess,
    )
}

#[test]
fn ritter_dry_dam_break_front_never_outruns_exact_and_error_shrinks() {
    let (coarse, excess_c) = ritter_error(1.0);
    let (fine, excess_f) = ritter_error(0.5);
    eprintln!("Ritter rel L1: {:.4e} (Δx 10 m), {:.4e} (5 m); front ahead of exact by at most {excess_c:.2} / {excess_f:.2} m", coarse.rel_l1, fine.rel_l1);
    // the particle cloud's edge may sit up to one smoothing length ahead of the exact
    // front at the first steps (particles, not a contour); it must never run faster
    assert!(
        excess_c < 12.0 && excess_f < 6.0,
        "front ahead of exact: {excess_c}, {excess_f}"
    );
    assert!(coarse.rel_l1 < 0.009, "Ritter L1 {:.4e}", coarse.rel_l1);
    assert!(
        fine.rel_l1 < 0.8 * coarse.rel_l1,
        "error must shrink: {:.4e} → {:.4e}",
        coarse.rel_l1,
        fine.rel_l1
    );
}
