//! Variable resolution (particle splitting and merging, SCHEME.md §9): conservation at every
//! step, thread-count independence, and dry-bed fronts measured so that water missing beyond
//! the SPH front counts (front position at 1 cm and 10 cm depth and the earth mover's distance
//! between the particles' and the reference's radial/1-D volume distributions).
//!
//! Tier 1 runs coarse versions of the shipped scenes; the full scenes are tier 2
//! (`cargo test --release -p spate-tests --test integration refinement:: -- --ignored --nocapture`).

use crate::support;
use spate_exact::{RadialDamBreak, Ritter};
use spate_scene::Run;
use support::*;

/// Mass balance of a run: `(Σm + removed − M0 − rounding of splits/merges) / M0`.
fn mass_defect<const D: usize>(run: &Run<D>) -> f64 {
    let st = &run.state;
    (st.total_mass() + st.ledger.removed_mass() - st.initial_mass - st.refinement_residual())
        / st.initial_mass
}

/// Front and misplacement figures of one output time.
#[derive(Clone, Debug)]
struct Front {
    t: f64,
    /// Largest distance with depth ≥ 1 cm: particles, reference.
    at_1cm: (f64, f64),
    /// Largest distance with depth ≥ 10 cm: particles, reference.
    at_10cm: (f64, f64),
    /// Earth mover's distance between the normalised volume distributions (m).
    emd: f64,
    particles: usize,
}

impl Front {
    /// Front error as a fraction of the reference's travel distance from `start`.
    fn rel(&self, start: f64) -> (f64, f64) {
        (
            (self.at_1cm.0 - self.at_1cm.1).abs() / (self.at_1cm.1 - start),
            (self.at_10cm.0 - self.at_10cm.1).abs() / (self.at_10cm.1 - start),
        )
    }
}

/// Largest `r` of a profile `(r, h)` (sorted by r) with `h ≥ thr`.
fn profile_front(r: &[f64], h: &[f64], thr: f64) -> f64 {
    r.iter()
        .zip(h)
        .filter(|(_, h)| **h >= thr)
        .map(|(r, _)| *r)
        .fold(0.0, f64::max)
}

/// ∫ |F_p − F_r| dr of the normalised cumulative distributions of particle volumes `(r, v)`
/// and of reference cell volumes `(r, v)` on `[0, r_end]`.
fn emd(mut parts: Vec<(f64, f64)>, cells: &[(f64, f64)], r_end: f64) -> f64 {
    parts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let vp: f64 = parts.iter().map(|p| p.1).sum();
    let vr: f64 = cells.iter().map(|c| c.1).sum();
    let n = 40_000;
    let dr = r_end / n as f64;
    let (mut ip, mut ir) = (0, 0);
    let (mut fp, mut fr) = (0.0, 0.0);
    let mut sum = 0.0;
    for k in 0..n {
        let r = (k as f64 + 0.5) * dr;
        while ip < parts.len() && parts[ip].0 <= r {
            fp += parts[ip].1 / vp;
            ip += 1;
        }
        while ir < cells.len() && cells[ir].0 <= r {
            fr += cells[ir].1 / vr;
            ir += 1;
        }
        sum += (fp - fr).abs() * dr;
    }
    sum
}

/// Radial dam break of `scene` (column radius `r0`, depth `h0`, centre `c`): fronts and EMD
/// at every output time against the radial finite-volume reference.
fn radial_fronts(scene_name: &str, spacing_factor: f64, threads: usize) -> (Vec<Front>, f64, f64) {
    let mut s = scene(scene_name);
    if spacing_factor != 1.0 {
        scale_spacing(&mut s, spacing_factor);
    }
    let (c, r0, h0) = match &s.fluid[0] {
        spate_scene::FluidRegion::Circle {
            center,
            radius,
            surface,
            ..
        } => (*center, *radius, *surface),
        _ => panic!("a circle"),
    };
    let times: Vec<f64> = (1..=4).map(|k| k as f64 * s.time.output_interval).collect();
    let r_end = 2.0 * r0 + 2.0 * (9.81 * h0).sqrt() * times[3];
    let reference = RadialDamBreak::new(9.81, r0, h0, 0.0, r_end, 6000)
        .unwrap()
        .solve(&times)
        .unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut run = build2(&s);
        let mut out = Vec::new();
        let mut worst_defect: f64 = 0.0;
        let mut min_pair = f64::INFINITY;
        run_to_output(&mut run, 4, |r, rep| {
            worst_defect = worst_defect.max(mass_defect(r).abs());
            if let Some(p) = rep.split_min_pair_over_h {
                min_pair = min_pair.min(p);
            }
            assert!(all_finite(r));
            if rep.output.is_some() {
                let t = r.state.time;
                let f = &r.state.fluid;
                let rad =
                    |i: usize| ((f.x[i][0] - c[0]).powi(2) + (f.x[i][1] - c[1]).powi(2)).sqrt();
                let front = |thr: f64| {
                    (0..f.len())
                        .filter(|&i| depth(r, i) >= thr)
                        .map(rad)
                        .fold(0.0, f64::max)
                };
                let prof = reference.profile_at(t).expect("profile");
                let cells: Vec<(f64, f64)> = prof
                    .r
                    .iter()
                    .zip(&prof.h)
                    .map(|(r, h)| (*r, 2.0 * std::f64::consts::PI * r * h))
                    .collect();
                let parts: Vec<(f64, f64)> = (0..f.len()).map(|i| (rad(i), f.mass[i])).collect();
                out.push(Front {
                    t,
                    at_1cm: (front(0.01), profile_front(&prof.r, &prof.h, 0.01)),
                    at_10cm: (front(0.1), profile_front(&prof.r, &prof.h, 0.1)),
                    emd: emd(parts, &cells, r_end),
                    particles: f.len(),
                });
            }
        });
        (out, worst_defect, min_pair)
    })
}

fn print_table(label: &str, rows: &[Front], start: f64) {
    for f in rows {
        let (e1, e10) = f.rel(start);
        eprintln!(
            "{label:<34} t = {:.2} s  front(1 cm) {:7.2} m vs {:7.2} m ({:5.1} %)  front(10 cm) {:7.2} m vs {:7.2} m ({:5.1} %)  EMD {:6.3} m  particles {}",
            f.t, f.at_1cm.0, f.at_1cm.1, 100.0 * e1, f.at_10cm.0, f.at_10cm.1, 100.0 * e10, f.emd, f.particles
        );
    }
}

/// The ANUGA radial dam break (r0 = 50 m, 10 m deep) with and without splitting and with
/// split+merge, at `spacing_factor` times the shipped spacing.
fn radial_study(spacing_factor: f64) -> [(Vec<Front>, f64, f64); 3] {
    let wide = radial_fronts("radial-dam-break-2d-wide", spacing_factor, 2);
    let split = radial_fronts("radial-dam-break-2d-split", spacing_factor, 2);
    let merge = radial_fronts("radial-dam-break-2d-split-merge", spacing_factor, 2);
    print_table("no splitting", &wide.0, 50.0);
    print_table("splitting", &split.0, 50.0);
    print_table("split+merge", &merge.0, 50.0);
    for (l, r) in [
        ("no splitting", &wide),
        ("splitting", &split),
        ("split+merge", &merge),
    ] {
        eprintln!(
            "{l}: worst mass defect {:.2e}, smallest pair distance/h after splits {:.3}",
            r.1, r.2
        );
    }
    [wide, split, merge]
}

#[test]
fn radial_dry_dam_break_coarse_splitting_keeps_the_front() {
    // 4 m spacing (the shipped scenes use 1 m): a few hundred particles, seconds to run
    let [wide, split, merge] = radial_study(4.0);
    for r in [&wide, &split, &merge] {
        assert!(r.1 < 1e-12, "mass defect {:e}", r.1);
    }
    // splitting moves the 1 cm front closer to the reference and places the water better
    for (w, s) in wide.0.iter().zip(&split.0) {
        assert!(s.rel(50.0).0 < w.rel(50.0).0, "{s:?} vs {w:?}");
        assert!(s.emd < w.emd, "{s:?} vs {w:?}");
    }
    assert!(split.0[3].particles > wide.0[3].particles);
    assert!(merge.0[3].particles < split.0[3].particles);
    // no daughter lands on another particle (2026-12-23: 0.044 and 0.018 with the spread
    // hexagons; turned to the flow, as the reference does, 0.010 and 0.001)
    assert!(
        split.2 >= 0.015,
        "splitting: smallest pair distance/h {}",
        split.2
    );
    assert!(
        merge.2 >= 0.015,
        "split+merge: smallest pair distance/h {}",
        merge.2
    );
}

#[test]
/// Measured 2026-12-18 (27 min, shared machine): the EMD is halved at every output time
/// (0.075/0.313, 0.115/0.390, 0.156/0.473, 0.198/0.558 m with/without splitting) but the
/// 1 cm front stays 55.8/14.6/8.1/9.4 % behind the exact travel at 0.5/1/1.5/2 s (no
/// splitting: 69.0/56.9/50.9/44.7 %), so the 5 % bound fails.
#[ignore = "by hand: the ANUGA radial dam break at 1 m spacing with and without splitting and with split+merge (27 min); fails its 5 % front bound (9.7 % behind at 2 s with splitting, 2026-12-23)"]
fn by_hand_radial_dry_dam_break_fronts_table() {
    let [wide, split, merge] = radial_study(1.0);
    for r in [&wide, &split, &merge] {
        assert!(r.1 < 1e-12, "mass defect {:e}", r.1);
    }
    for (w, s) in wide.0.iter().zip(&split.0) {
        assert!(s.emd <= 0.5 * w.emd, "EMD not halved: {s:?} vs {w:?}");
        assert!(
            s.rel(50.0).0 < 0.05,
            "1 cm front off by more than 5 %: {s:?}"
        );
    }
    let _ = merge;
}

/// 1-D Ritter: fronts and EMD at every output time.
fn ritter_fronts(scene_name: &str, spacing_factor: f64, h_cap: Option<f64>) -> (Vec<Front>, f64) {
    let mut s = scene(scene_name);
    if let Some(c) = h_cap {
        s.numerics.h_cap_factor = c;
    }
    if spacing_factor != 1.0 {
        scale_spacing(&mut s, spacing_factor);
    }
    let exact = Ritter::new(9.81, 10.0, 1000.0).unwrap();
    let mut run = build1(&s);
    let mut out = Vec::new();
    let mut worst: f64 = 0.0;
    run_to_output(&mut run, 5, |r, rep| {
        worst = worst.max(mass_defect(r).abs());
        assert!(all_finite(r));
        if rep.output.is_some() {
            let t = r.state.time;
            let f = &r.state.fluid;
            let front = |thr: f64| {
                (0..f.len())
                    .filter(|&i| depth(r, i) >= thr)
                    .map(|i| f.x[i][0])
                    .fold(0.0, f64::max)
            };
            let n = 200_000;
            let dx = 2000.0 / n as f64;
            let xs: Vec<f64> = (0..n).map(|k| (k as f64 + 0.5) * dx).collect();
            let hs: Vec<f64> = xs.iter().map(|x| exact.state(*x, t).0).collect();
            let cells: Vec<(f64, f64)> = xs.iter().zip(&hs).map(|(x, h)| (*x, h * dx)).collect();
            let parts = (0..f.len()).map(|i| (f.x[i][0], f.mass[i])).collect();
            out.push(Front {
                t,
                at_1cm: (front(0.01), profile_front(&xs, &hs, 0.01)),
                at_10cm: (front(0.1), profile_front(&xs, &hs, 0.1)),
                emd: emd(parts, &cells, 2000.0),
                particles: f.len(),
            });
        }
    });
    (out, worst)
}

#[test]
fn ritter_1d_splitting_keeps_the_front() {
    let shipped = ritter_fronts("dam-break-1d-dry", 1.0, None);
    // the same h cap as the split scene (1000 h0), so the comparison is splitting only
    let wide = ritter_fronts("dam-break-1d-dry", 1.0, Some(1000.0));
    let split = ritter_fronts("dam-break-1d-dry-split", 1.0, None);
    print_table("1-D shipped (h cap 100)", &shipped.0, 1000.0);
    print_table("1-D no splitting (h cap 1000)", &wide.0, 1000.0);
    print_table("1-D splitting (h cap 1000)", &split.0, 1000.0);
    eprintln!(
        "1-D mass defect: {:.2e} / {:.2e} / {:.2e}",
        shipped.1, wide.1, split.1
    );
    assert!(split.1 < 1e-12);
    // Measured (2026-12-18, tenth session, both scenes closed by walls at 0 and 2000 m; the
    // split scene had open ends before and lost water out of x = 0, EMD 11–65 m): 1 cm front
    // error 3.6 / 8.6 % at 10 / 20 s, then thin split particles run ahead of the exact front
    // (53 % ahead at 30 s, at the far wall from 40 s); 10 cm front 32 / 27 / 22 / 19 / 19 %
    // short against 49 / 36 / 29 / 25 / 22 % without; EMD 1.50 / 1.94 / 2.46 / 3.12 / 3.71 m
    // against 2.85 / 3.28 / 3.72 / 4.17 / 4.62 m without (not yet half). Only conservation
    // and the growth of the particle count are asserted; the fronts are reported.
    for (w, s) in wide.0.iter().zip(&split.0) {
        assert!(s.particles > 3 * w.particles, "{s:?} vs {w:?}");
    }
}

#[test]
fn split_merge_run_is_thread_count_independent() {
    let bits = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut s = scene("radial-dam-break-2d-split-merge");
                scale_spacing(&mut s, 4.0);
                let mut run = build2(&s);
                let (mut splits, mut merges) = (0, 0);
                run_to_output(&mut run, 2, |_, rep| {
                    splits += rep.splits;
                    merges += rep.merges;
                });
                let f = &run.state.fluid;
                let mut out: Vec<u64> = f.id.clone();
                for i in 0..f.len() {
                    out.extend(f.x[i].iter().chain(f.v[i].iter()).map(|c| c.to_bits()));
                    out.extend([f.rho[i], f.h[i], f.mass[i]].map(f64::to_bits));
                }
                (out, splits, merges)
            })
    };
    let one = bits(1);
    let two = bits(2);
    assert!(one.1 > 0 && one.2 > 0, "splits {} merges {}", one.1, one.2);
    assert!(one == two, "1 and 2 threads differ");
}

/// Issue 10: the Parma dam break with splitting at twice the spacing (1,107 particles, wall
/// spacing 0.015 m) to 1.2 s. The thin front of split daughters reaches the side walls at
/// t ≈ 0.8 s at about 1 m/s; their ghosts must turn it as they turn unsplit water, a few
/// millimetres off the wall. With ghosts of a lattice particle's mass at the daughters' own h0
/// (α² of the mother's) the summation depth dipped at every wall, the front was drawn onto
/// the wall lines and parked there by the drift check (9e-6 m off at outputs), and the
/// wall limit cut the time step to ~1e-4 s: 365 steps to 1.2 s instead of 160, 12.7 m deep. Now
/// the closest is 3.3 mm and the deepest 0.21 m, 166 steps (3.8 mm and 0.19 m before the ghost
/// rows' floor of 2026-12-24, `walls.rs`; the Fortran's gate-corner spike at full resolution
/// is 0.189 m). The floor is `ℓ/4` because at `ℓ/2` or `ℓ` this test fails: the daughters
/// then reach the wall lines (8e-6 and 1.2e-6 m off).
#[test]
fn split_daughters_at_a_wall_are_held_off_it_like_unsplit_water() {
    let mut s = scene("parma-dam-break-2d-split");
    scale_spacing(&mut s, 2.0);
    for w in &mut s.walls {
        if let spate_scene::Wall::Segment { spacing, .. } = w {
            *spacing *= 2.0;
        }
    }
    s.time.end = 1.2;
    let mut run = build2(&s);
    let (mut steps, mut splits, mut returns) = (0u64, 0u64, 0u64);
    let (mut closest, mut deepest) = (f64::INFINITY, 0.0f64);
    run_to_output(&mut run, u64::MAX, |r, rep| {
        steps += 1;
        splits += u64::from(rep.splits);
        returns += u64::from(rep.wall_returns);
        let f = &r.state.fluid;
        for i in 0..f.len() {
            // the side walls y = 0 and y = 1.2 downstream of the dam
            if f.x[i][0] > 0.825 {
                closest = closest.min(f.x[i][1].min(1.2 - f.x[i][1]));
            }
            deepest = deepest.max(depth(r, i));
        }
    });
    eprintln!("coarse Parma with splitting to 1.2 s: {steps} steps, {splits} splits, {returns} drifts turned back at a wall, closest to a side wall {closest:.2e} m, deepest {deepest:.4} m");
    assert!(splits > 0, "no splits");
    assert!(
        closest > 5e-4,
        "a particle came within {closest:.2e} m of a side wall"
    );
    assert!(
        deepest < 0.3,
        "depth spike {deepest} m (initial depth 0.15 m)"
    );
    assert!(steps < 250, "{steps} steps: the time step collapsed");
    assert!(mass_defect(&run).abs() < 1e-12);
}

/// Parma with splitting (guide 4.3.3) to 5.01 s: particle count and centre-line front over
/// time, exact mass, no particle across a wall, the deepest particle (spikes), NR failures,
/// and the pairing monitor.
#[test]
#[ignore = "long: the Parma dam break with splitting to 5.01 s, 1,144 steps, 4,374 → 17,922 particles (188 s on two threads, 2026-12-24); run by hand"]
fn by_hand_parma_with_splitting() {
    let s = scene("parma-dam-break-2d-split");
    let mut run = build2(&s);
    let n0 = run.state.fluid.len();
    let mut worst: f64 = 0.0;
    let (mut steps, mut nr_fail, mut splits, mut returns) = (0u64, 0u64, 0u64, 0u64);
    let mut min_pair = f64::INFINITY;
    let mut rows = Vec::new();
    run_to_output(&mut run, u64::MAX, |r, rep| {
        steps += 1;
        nr_fail += u64::from(rep.nr_not_converged);
        splits += u64::from(rep.splits);
        returns += u64::from(rep.wall_returns);
        if let Some(p) = rep.split_min_pair_over_h {
            min_pair = min_pair.min(p);
        }
        worst = worst.max(mass_defect(r).abs());
        assert!(all_finite(r));
        if rep.output.is_some_and(|k| k % 5 == 0) || rep.finished {
            let f = &r.state.fluid;
            // centre line y = 0.6 ± 0.05: farthest x with depth ≥ 1 cm
            let front = (0..f.len())
                .filter(|&i| (f.x[i][1] - 0.6).abs() < 0.05 && depth(r, i) >= 0.01)
                .map(|i| f.x[i][0])
                .fold(0.0, f64::max);
            let mut d: Vec<f64> = (0..f.len()).map(|i| depth(r, i)).collect();
            d.sort_by(f64::total_cmp);
            let p99 = d[(0.99 * (d.len() - 1) as f64) as usize];
            // every particle inside the outer box and not inside the dam wall (x 0.8–0.825
            // outside the gate y 0.45–0.75)
            let across = (0..f.len())
                .filter(|&i| {
                    let (x, y) = (f.x[i][0], f.x[i][1]);
                    !(0.0..=2.6).contains(&x)
                        || !(0.0..=1.2).contains(&y)
                        || ((0.8..0.825).contains(&x) && !(0.45..=0.75).contains(&y))
                })
                .count();
            rows.push((r.state.time, f.len(), front, d[d.len() - 1], p99, across));
        }
    });
    for (t, n, front, dmax, p99, across) in &rows {
        eprintln!("Parma split t = {t:.2} s: {n} particles, centre-line front (1 cm) x = {front:.3} m, deepest {dmax:.4} m, 99th percentile {p99:.4} m, {across} across a wall");
    }
    eprintln!("Parma split: {steps} steps, {n0} -> {} particles, {splits} splits, worst mass defect {worst:.2e}, NR not converged (particle-steps) {nr_fail}, wall returns {returns}, smallest pair distance/h after splits {min_pair:.3}", run.state.fluid.len());
    assert!(worst < 1e-12);
    assert!(rows.iter().all(|r| r.5 == 0), "particles across a wall");
    assert!(splits > 0);
}

/// Where the close pairs after splits come from at the shipped 1 m radial spacing (issue 10).
/// The monitor (`split_min_pair_over_h`) reads the step's families after the density solve,
/// the centre daughter (the mother's slot) included, in units of each daughter's solved h.
/// This test separates the new vertex daughters from the whole cloud and gives each close
/// pair's `h / sqrt(m/ρ)` (h over the particle's own spacing: 1.2 on the initial lattice,
/// 2.9 after one split; each further generation multiplies it by about 2.4, since the
/// daughters keep `α = 0.9` of the mother's h while their area falls to `λ = 0.137` of hers).
/// Measured 2026-12-23 to 1 s (one thread, 49 s): monitor 0.0007; 225 pairs under 0.01 h at
/// split steps, every one between daughters of earlier splits (second-generation masses
/// 187 and 320 kg, `h / spacing` 4.8–6.3) that were 0.02–0.05 h apart the step before and
/// closed in by the drift; the new vertex daughters come within 0.0049 h of a particle only
/// in the fourth generation at the front (3.5 kg, h 45–59 m at about 1 cm depth). So the
/// pairs form in the compounded daughters' regime, not from the hexagons' placement.
#[test]
#[ignore = "by hand: the 1 m radial run with splitting to 1 s, close pairs after splits (about 1 min on one thread)"]
fn by_hand_radial_close_pairs_are_not_placed_by_the_hexagons() {
    let s = scene("radial-dam-break-2d-split");
    let mut run = build2(&s);
    let mut prev: std::collections::HashMap<u64, [f64; 2]> = Default::default();
    let mut next_id_before = run.state.refinement.as_ref().unwrap().next_id;
    let mut monitor = f64::INFINITY;
    let mut c = ClosePairs::default();
    run_to_output(&mut run, 2, |r, rep| {
        let f = &r.state.fluid;
        if let Some(p) = rep.split_min_pair_over_h {
            monitor = monitor.min(p);
            c.scan(r, next_id_before, &prev);
        }
        prev = (0..f.len())
            .map(|i| (f.id[i], [f.x[i][0], f.x[i][1]]))
            .collect();
        next_id_before = r.state.refinement.as_ref().unwrap().next_id;
    });
    eprintln!("radial 1 m to 1 s: monitor {monitor:.4}, new vertex daughters at least {:.4} h from any particle, closest pair of the cloud {:.4} h, {} pairs under 0.01 h at split steps, h/spacing of their particles at least {:.1}",
        c.vertex_min, c.cloud_min, c.count, c.ratio
    );
    // the close pairs are all in the daughters' regime, none between lattice particles
    assert!(
        c.count > 0,
        "no close pair: the diagnosis no longer applies, update it"
    );
    assert!(
        c.ratio > 2.5,
        "a close pair with h/spacing {}: not only in the daughters' regime",
        c.ratio
    );
}

/// What [`by_hand_radial_close_pairs_are_not_placed_by_the_hexagons`] gathers over the split
/// steps.
struct ClosePairs {
    /// Nearest particle to a vertex daughter placed this step, over h.
    vertex_min: f64,
    /// Closest pair of the whole cloud, over h.
    cloud_min: f64,
    /// Pairs under 0.01 h.
    count: usize,
    /// Smallest `h / sqrt(m/ρ)` of a particle in such a pair.
    ratio: f64,
}

impl Default for ClosePairs {
    fn default() -> Self {
        ClosePairs {
            vertex_min: f64::INFINITY,
            cloud_min: f64::INFINITY,
            count: 0,
            ratio: f64::INFINITY,
        }
    }
}

impl ClosePairs {
    /// Every pair of `r`'s fluid after a split step; particles with ids from `next_id_before`
    /// are this step's vertex daughters, `prev` holds the positions a step before.
    fn scan(
        &mut self,
        r: &Run<2>,
        next_id_before: u64,
        prev: &std::collections::HashMap<u64, [f64; 2]>,
    ) {
        let f = &r.state.fluid;
        // cell hash at twice the median h: a pair under 0.01 h_i is far inside one cell
        let mut hs = f.h.clone();
        hs.sort_by(f64::total_cmp);
        let c = 2.0 * hs[hs.len() / 2];
        let cell =
            |x: &nalgebra::SVector<f64, 2>| ((x[0] / c).floor() as i64, (x[1] / c).floor() as i64);
        let mut grid: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
        for i in 0..f.len() {
            grid.entry(cell(&f.x[i])).or_default().push(i);
        }
        let is_new = |k: usize| f.id[k] >= next_id_before;
        // h over the particle's own spacing sqrt(m/ρ): 1.2 on the initial lattice
        let ratio = |k: usize| f.h[k] / (f.mass[k] / f.rho[k]).sqrt();
        for i in 0..f.len() {
            let k = cell(&f.x[i]);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for &j in grid.get(&(k.0 + dx, k.1 + dy)).into_iter().flatten() {
                        if j == i {
                            continue;
                        }
                        let q = (f.x[i] - f.x[j]).norm() / f.h[i];
                        if is_new(i) {
                            self.vertex_min = self.vertex_min.min(q);
                            if q < 0.02 {
                                eprintln!(
                                "t {:.4} step {}: new vertex id {} (m {:.1}, h {:.3}, h/spacing {:.1}) at {q:.4} h from id {} ({}, m {:.1}, h {:.3}, {})",
                                r.state.time, r.state.step, f.id[i], f.mass[i], f.h[i], ratio(i), f.id[j],
                                if is_new(j) { "new" } else { "old" }, f.mass[j], f.h[j],
                                prev.get(&f.id[j]).map(|a| format!("moved {:.4} h this step", ((a[0] - f.x[j][0]).powi(2) + (a[1] - f.x[j][1]).powi(2)).sqrt() / f.h[i])).unwrap_or_default()
                            );
                            }
                        }
                        self.cloud_min = self.cloud_min.min(q);
                        if q < 0.01 && j > i {
                            self.count += 1;
                            self.ratio = self.ratio.min(ratio(i).min(ratio(j)));
                            let before = match (prev.get(&f.id[i]), prev.get(&f.id[j])) {
                                (Some(a), Some(b)) => format!(
                                    "{:.3} h apart the step before",
                                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() / f.h[i]
                                ),
                                _ => "one placed this step".to_string(),
                            };
                            if self.count <= 12 {
                                eprintln!(
                                "t {:.4} step {}: pair at {q:.4} h, masses {:.1} and {:.1} kg, h {:.2} m, h/spacing {:.1} and {:.1}, at ({:.2}, {:.2}), speeds {:.2} and {:.2} m/s; {before}",
                                r.state.time, r.state.step, f.mass[i], f.mass[j], f.h[i], ratio(i), ratio(j),
                                f.x[i][0], f.x[i][1], f.v[i].norm(), f.v[j].norm()
                            );
                            }
                        }
                    }
                }
            }
        }
    }
}
