//! Shared helpers of the validation tests: load the shipped scenes, vary their resolution,
//! run them to an output time.
#![allow(dead_code)]

use spate_scene::{Run, Scene, Simulation};
use spate_sph::StepReport;
use std::path::{Path, PathBuf};

/// The folder of the shipped scenes.
pub fn jobs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("jobs")
}

/// Load a shipped scene by name (without `.json`).
pub fn scene(name: &str) -> Scene {
    let path = jobs_dir().join(format!("{name}.json"));
    Scene::from_path(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Multiply every fluid and bed spacing by `factor` (2 = coarser, 0.5 = finer).
pub fn scale_spacing(scene: &mut Scene, factor: f64) {
    scene.scale_spacing(factor);
}

/// Build a 1-D run.
pub fn build1(scene: &Scene) -> Run<1> {
    match scene.build(&jobs_dir()).unwrap_or_else(|e| panic!("{e}")) {
        Simulation::D1(r) => r,
        Simulation::D2(_) => panic!("expected a 1-D scene"),
    }
}

/// Build a 2-D run.
pub fn build2(scene: &Scene) -> Run<2> {
    match scene.build(&jobs_dir()).unwrap_or_else(|e| panic!("{e}")) {
        Simulation::D2(r) => r,
        Simulation::D1(_) => panic!("expected a 2-D scene"),
    }
}

/// Step until output `k` (time `k·interval`) or the end; calls `each` after every step.
pub fn run_to_output<const D: usize>(
    run: &mut Run<D>,
    k: u64,
    mut each: impl FnMut(&Run<D>, &StepReport),
) -> u64 {
    let mut steps = 0;
    loop {
        let rep = run
            .solver
            .step(&mut run.state)
            .unwrap_or_else(|e| panic!("numerical failure: {e}"));
        steps += 1;
        each(run, &rep);
        if rep.output == Some(k) || rep.finished {
            return steps;
        }
    }
}

/// Depth of particle `i`.
pub fn depth<const D: usize>(run: &Run<D>, i: usize) -> f64 {
    run.state.fluid.rho[i] / run.solver.params().rho_w
}

/// Every value of the state is finite.
pub fn all_finite<const D: usize>(run: &Run<D>) -> bool {
    let f = &run.state.fluid;
    f.rho.iter().chain(&f.h).all(|v| v.is_finite())
        && f.x
            .iter()
            .chain(&f.v)
            .all(|p| p.iter().all(|c| c.is_finite()))
}

/// Shepard depth at `x` from the particles within 2h (cubic-spline weights as in the output
/// crate's gauges); 0 where no particle reaches.
pub fn shepard_depth(run: &Run<1>, x: f64) -> f64 {
    let f = &run.state.fluid;
    let (mut s0, mut sd) = (0.0, 0.0);
    for i in 0..f.len() {
        let r = (f.x[i][0] - x).abs();
        if r < 2.0 * f.h[i] && f.rho[i] > 0.0 {
            let vw = f.mass[i] / f.rho[i] * spate_sph::kernel::w::<1>(r, f.h[i]);
            s0 += vw;
            sd += vw * depth(run, i);
        }
    }
    if s0 > 0.0 {
        sd / s0
    } else {
        0.0
    }
}

/// Rows of numbers of a text file: whitespace or commas, `#` comments, blank lines skipped.
pub fn numeric_rows(path: &std::path::Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| l.split('#').next().unwrap_or("").trim().to_string())
        .filter(|l| !l.is_empty())
        .map(|l| {
            l.split(|c: char| c == ',' || c.is_whitespace())
                .filter(|s| !s.is_empty())
                .map(|s| {
                    s.parse()
                        .unwrap_or_else(|_| panic!("{s} in {}", path.display()))
                })
                .collect()
        })
        .collect()
}
