//! The cylindrical dam break on a dry flat bed against an independent fine 1-D radial
//! finite-volume solution (spate-exact), and its radial symmetry.

use crate::support;
use spate_exact::{ErrorNorms, RadialDamBreak};
use support::*;

#[test]
fn radial_dam_break_matches_radial_reference() {
    let s = scene("radial-dam-break-2d");
    let mut run = build2(&s);
    let reference = RadialDamBreak::new(9.81, 4.0, 1.0, 0.0, 12.0, 4000)
        .unwrap()
        .solve(&[1.0, 2.0])
        .unwrap();
    let mut results = Vec::new();
    run_to_output(&mut run, 4, |r, rep| {
        if let Some(k) = rep.output {
            if k == 2 || k == 4 {
                let t = r.state.time;
                let f = &r.state.fluid;
                let radius =
                    |i: usize| ((f.x[i][0] - 12.0).powi(2) + (f.x[i][1] - 12.0).powi(2)).sqrt();
                // compare inside the wet region of the reference (the front itself is a
                // truncated kernel sum in SPH, see the dry dam break)
                let norms = ErrorNorms::from_pairs((0..f.len()).filter_map(|i| {
                    let (h, _) = reference.sample(radius(i), t);
                    (h > 0.05).then(|| (depth(r, i), h))
                }));
                // symmetry: depth spread among particles at about the same radius
                let mut by_ring = std::collections::BTreeMap::<i64, (f64, f64)>::new();
                for i in 0..f.len() {
                    let e = by_ring
                        .entry((radius(i) / 0.25) as i64)
                        .or_insert((f64::MAX, f64::MIN));
                    e.0 = e.0.min(depth(r, i));
                    e.1 = e.1.max(depth(r, i));
                }
                let spread = by_ring.values().map(|(a, b)| b - a).fold(0.0, f64::max);
                results.push((t, norms.rel_l1, spread));
                assert!(all_finite(r));
            }
        }
    });
    for (t, l1, spread) in &results {
        eprintln!("radial dam break t = {t} s: rel L1 vs radial FV {l1:.4e}; largest depth spread in a 0.25 m ring {spread:.3} m");
    }
    assert!(results.len() == 2);
    assert!(results[0].1 < 0.032 && results[1].1 < 0.03, "{results:?}");
    assert!(
        results.iter().all(|r| r.2 < 0.1),
        "not radially symmetric: {results:?}"
    );
}
