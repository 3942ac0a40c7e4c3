//! Still water must stay still: 1-D over a submerged bump, 2-D around a dry island, both in
//! a bowl so the shorelines are part of the test. Also checks exact mass conservation.

use crate::support;
use support::*;

/// (largest speed, largest |surface − 0.4| among particles deeper than `deep`, largest speed among them).
fn lake<const D: usize>(run: &mut spate_scene::Run<D>, last: u64, deep: f64) -> (f64, f64, f64) {
    let n0 = run.state.fluid.len();
    let m0 = run.state.total_mass();
    let (mut vmax, mut smax, mut vdeep) = (0.0f64, 0.0f64, 0.0f64);
    run_to_output(run, last, |r, rep| {
        let f = &r.state.fluid;
        if rep.output.is_some() {
            let now = f.v.iter().map(|v| v.norm()).fold(0.0, f64::max);
            eprintln!("  t = {:5.1} s: max speed {now:.2e} m/s", r.state.time);
        }
        for i in 0..f.len() {
            let speed = f.v[i].norm();
            vmax = vmax.max(speed);
            let d = depth(r, i);
            if d > deep {
                smax = smax.max((d + f.bed[i] - 0.4).abs());
                vdeep = vdeep.max(speed);
            }
        }
    });
    assert!(all_finite(run));
    assert_eq!(run.state.fluid.len(), n0, "a particle was lost");
    assert_eq!(run.state.total_mass(), m0, "mass not conserved exactly");
    (vmax, smax, vdeep)
}

#[test]
fn lake_at_rest_1d_stays_at_rest() {
    let mut run = build1(&scene("lake-at-rest-1d"));
    let (vmax, smax, vdeep) = lake(&mut run, 10, 0.05);
    eprintln!("lake 1-D, 20 s: max speed {vmax:.2e} m/s (deeper than 5 cm: {vdeep:.2e}), max surface error {smax:.2e} m");
    // the well-balanced bed keeps it at round-off (the reference bed terms: 4 cm/s, 2 mm)
    assert!(vmax < 1e-8, "spurious speed {vmax}");
    assert!(vdeep < 1e-8, "spurious speed in deep water {vdeep}");
    assert!(smax < 1e-9, "surface moved by {smax} m");
}

#[test]
fn lake_at_rest_2d_with_dry_island_stays_at_rest() {
    let mut run = build2(&scene("lake-at-rest-2d"));
    let (vmax, smax, vdeep) = lake(&mut run, 10, 0.05);
    eprintln!("lake 2-D, 10 s: max speed {vmax:.2e} m/s (deeper than 5 cm: {vdeep:.2e}), max surface error {smax:.2e} m");
    // round-off with the well-balanced bed (the reference bed terms: 0.3 m/s, 4 mm)
    assert!(vmax < 1e-8, "spurious speed {vmax}");
    assert!(vdeep < 1e-8, "spurious speed in deep water {vdeep}");
    assert!(smax < 1e-9, "surface moved by {smax} m");
}
