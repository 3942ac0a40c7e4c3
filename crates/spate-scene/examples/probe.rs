//! Development probe: run a scene to a time and print the particles (`x depth u h` in 1-D,
//! `x y depth u v elevation` in 2-D) to stdout, a summary to stderr. Used for profiling:
//! `cargo run --release -p spate-scene --example probe -- jobs/thacker-2d.json`.
use spate_scene::{Scene, Simulation};
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = Path::new(&args[1]);
    let until: f64 = args
        .get(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(f64::INFINITY);
    let scene = Scene::from_path(path).unwrap_or_else(|e| panic!("{e}"));
    let t0 = std::time::Instant::now();
    match scene.build(path.parent().unwrap()).unwrap() {
        Simulation::D1(mut run) => {
            let mut steps = 0u64;
            while run.state.time < until.min(scene.time.end) - 1e-12 {
                let r = run
                    .solver
                    .step(&mut run.state)
                    .unwrap_or_else(|e| panic!("{e}"));
                steps += 1;
                if r.nr_not_converged > 0 {
                    eprintln!("step {steps}: {} not converged", r.nr_not_converged);
                }
                if r.finished {
                    break;
                }
            }
            eprintln!(
                "steps {steps} t {} n {} mass {} / {} wall {:?}",
                run.state.time,
                run.state.fluid.len(),
                run.state.total_mass(),
                run.state.initial_mass,
                t0.elapsed()
            );
            for i in 0..run.state.fluid.len() {
                println!(
                    "{} {} {} {}",
                    run.state.fluid.x[i][0],
                    run.state.fluid.rho[i] / 1000.0,
                    run.state.fluid.v[i][0],
                    run.state.fluid.h[i]
                );
            }
        }
        Simulation::D2(mut run) => {
            let mut steps = 0u64;
            while run.state.time < until.min(scene.time.end) - 1e-12 {
                let r = run
                    .solver
                    .step(&mut run.state)
                    .unwrap_or_else(|e| panic!("{e}"));
                steps += 1;
                if steps.is_multiple_of(100) {
                    eprintln!(
                        "step {steps} t {} dt {} n {} nrfail {}",
                        run.state.time,
                        r.dt,
                        run.state.fluid.len(),
                        r.nr_not_converged
                    );
                }
                if r.finished {
                    break;
                }
            }
            eprintln!(
                "steps {steps} t {} n {} mass {} / {} wall {:?}",
                run.state.time,
                run.state.fluid.len(),
                run.state.total_mass(),
                run.state.initial_mass,
                t0.elapsed()
            );
            for i in 0..run.state.fluid.len() {
                println!(
                    "{} {} {} {} {} {} {}",
                    run.state.fluid.x[i][0],
                    run.state.fluid.x[i][1],
                    run.state.fluid.rho[i] / 1000.0,
                    run.state.fluid.v[i][0],
                    run.state.fluid.v[i][1],
                    run.state
                        .fluid
                        .bed
                        .get(i)
                        .copied()
                        .unwrap_or(run.state.flat_elevation),
                    run.state.fluid.h[i]
                );
            }
        }
    }
}
