//! Same scene, same bits: 1 thread and 2 threads must give bit-identical states.

use crate::support;
use support::*;

fn bits<const D: usize>(run: &spate_scene::Run<D>) -> Vec<u64> {
    let f = &run.state.fluid;
    let mut out: Vec<u64> = Vec::new();
    for i in 0..f.len() {
        out.extend(
            f.x[i]
                .iter()
                .chain(f.v[i].iter())
                .chain(f.v_half[i].iter())
                .map(|c| c.to_bits()),
        );
        out.extend([f.rho[i], f.h[i], f.alpha[i], f.mass[i]].map(f64::to_bits));
    }
    out.push(run.state.time.to_bits());
    out.push(run.state.step);
    out
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn two_dimensional_run_is_thread_count_independent() {
    let go = || {
        let mut run = build2(&scene("lake-at-rest-2d"));
        run_to_output(&mut run, 2, |_, _| {});
        bits(&run)
    };
    let one = in_pool(1, go);
    let two = in_pool(2, go);
    assert!(one == two, "1 and 2 threads differ");
    let dry = |n| {
        in_pool(n, || {
            let mut run = build2(&scene("radial-dam-break-2d"));
            run_to_output(&mut run, 1, |_, _| {});
            bits(&run)
        })
    };
    assert!(
        dry(1) == dry(2),
        "1 and 2 threads differ on the dry-bed dam break"
    );
}

#[test]
fn one_dimensional_run_is_thread_count_independent() {
    let go = || {
        let mut run = build1(&scene("dam-break-1d-dry"));
        run_to_output(&mut run, 3, |_, _| {});
        bits(&run)
    };
    assert!(in_pool(1, go) == in_pool(2, go), "1 and 2 threads differ");
}

/// `step_observed` (with an observer recording the stages) and `step` give the same bits, on
/// scenes with a bed (lake at rest), walls (sloshing tank) and friction (Parma).
#[test]
fn observed_steps_give_the_same_bits_as_plain_steps() {
    use spate_sph::{Stage, StageLog};
    for name in ["lake-at-rest-2d", "sloshing-tank-2d", "parma-dam-break-2d"] {
        let sc = scene(name);
        let mut plain = build2(&sc);
        let mut observed = build2(&sc);
        let mut log = StageLog::default();
        for _ in 0..25 {
            let a = plain.solver.step(&mut plain.state).unwrap();
            let b = observed
                .solver
                .step_observed(&mut observed.state, &mut log)
                .unwrap();
            assert_eq!(a, b, "{name}: reports differ");
        }
        assert!(bits(&plain) == bits(&observed), "{name}: states differ");
        assert_eq!(log.events.iter().filter(|e| e.is_none()).count(), 25);
        let bed = log.events.contains(&Some(Stage::Bed));
        assert_eq!(bed, plain.state.bottom.is_some(), "{name}: bed stage");
    }
}
