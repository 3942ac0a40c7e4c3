//! Lake at rest over five beds, each in a closed box, in 2-D and 1-D: a smooth immersed
//! bump, an emerged bump (dry island), a step, a paraboloid shore and an island with steep
//! straight flanks. Still water must stay still: after the run the largest speed of any
//! particle (shoreline included) stays ≤ 1e-4 m/s, the surface `d + b` of every particle
//! stays within 1 mm of the still level, and no particle is lost.
//!
//! The scenes are built here (beds written as bottom-particle files into the test's target
//! folder), small: 2 601 particles in 2-D, 51 in 1-D. The 10⁴-step runs are tier 2; tier 1
//! runs 500 steps in 1-D and 150 in 2-D with the same bounds, which the reference bed terms
//! (`numerics.bed_balance: "reference"`) fail by orders of magnitude (checked below).
//!
//! The step is sharper than the fluid's kernel (bottom particles at `h_b = 0.024 m`, fluid
//! `h = 0.047 m`). Read at the bottom particles' scale, the t = 0 mass balance had to make
//! masses alternate from particle to particle across it (0.15 next to 0.93 where 0.38–0.77
//! is uniform) and a mode grew there by e every ~34 steps (1.1e-4 m/s after 600 steps); the
//! balanced form now reads the bed at the fluid's scale, and
//! `step_2d_600_steps_stays_at_round_off` checks that the mode is gone.

use serde_json::json;
use spate_scene::{Run, Scene, Simulation};
use std::fmt::Write as _;
use std::path::Path;

/// Still level (m).
const LEVEL: f64 = 0.5;
/// Box side (m).
const SIDE: f64 = 2.0;
/// Fluid spacing (m); the bottom particles are twice as dense.
const DX: f64 = 0.04;

/// The five beds, as functions of the position relative to the box centre.
#[derive(Clone, Copy, Debug)]
enum Bed {
    ImmersedBump,
    EmergedBump,
    Step,
    ParaboloidShore,
    SteepIsland,
}

const BEDS: [Bed; 5] = [
    Bed::ImmersedBump,
    Bed::EmergedBump,
    Bed::Step,
    Bed::ParaboloidShore,
    Bed::SteepIsland,
];

impl Bed {
    /// Elevation at offset `(x, y)` from the centre (`y = 0` in 1-D).
    fn elevation(self, x: f64, y: f64) -> f64 {
        let r2 = x * x + y * y;
        match self {
            Bed::ImmersedBump => 0.3 * (-r2 / 0.1).exp(),
            Bed::EmergedBump => 0.8 * (-r2 / 0.15).exp(),
            Bed::Step => {
                if x > 0.1 {
                    0.25
                } else {
                    0.0
                }
            }
            Bed::ParaboloidShore => 0.8 * r2,
            Bed::SteepIsland => {
                // a flat-topped island (0.9 m) whose straight flanks fall 2 m per metre
                let d = x.abs().max(y.abs());
                (0.9 - 2.0 * (d - 0.2)).clamp(0.0, 0.9)
            }
        }
    }

    fn name(self) -> &'static str {
        match self {
            Bed::ImmersedBump => "immersed-bump",
            Bed::EmergedBump => "emerged-bump",
            Bed::Step => "step",
            Bed::ParaboloidShore => "paraboloid-shore",
            Bed::SteepIsland => "steep-island",
        }
    }
}

/// Write the bed as bottom particles (spacing DX/2 over the box and one h beyond it) into
/// `dir` and return the scene. Each run gets its own folder: tests run in parallel, and a
/// shared bed file could be read while another test rewrites it.
fn scene(bed: Bed, dim: usize, balance: &str, dir: &Path) -> Scene {
    let db = 0.5 * DX;
    let hb = 1.2 * db;
    let n = ((SIDE + 4.0 * hb) / db).round() as usize;
    let lo = -2.0 * hb;
    let mut text = String::new();
    let c = 0.5 * SIDE;
    if dim == 1 {
        for i in 0..n {
            let x = lo + (i as f64 + 0.5) * db;
            writeln!(text, "{x} {} 0 {hb} {db}", bed.elevation(x - c, 0.0)).unwrap();
        }
    } else {
        for j in 0..n {
            for i in 0..n {
                let x = lo + (i as f64 + 0.5) * db;
                let y = lo + (j as f64 + 0.5) * db;
                let e = bed.elevation(x - c, y - c);
                writeln!(text, "{x} {y} {e} 0 {hb} {}", db * db).unwrap();
            }
        }
    }
    let file = format!("{}-{dim}d.txt", bed.name());
    std::fs::write(dir.join(&file), text).unwrap();
    let dv = 0.5 * DX;
    let (walls, fluid, domain) = if dim == 1 {
        (
            json!([
                { "type": "end", "at": 0.0, "normal": 1.0, "spacing": dv },
                { "type": "end", "at": SIDE, "normal": -1.0, "spacing": dv }
            ]),
            json!([{ "type": "block_1d", "from": 0.0, "to": SIDE, "spacing": DX,
                     "surface": [LEVEL, LEVEL], "velocity": [0.0, 0.0] }]),
            json!({ "min": [0.0], "max": [SIDE] }),
        )
    } else {
        let seg = |s: [f64; 2], e: [f64; 2], nrm: [f64; 2]| {
            json!({ "type": "segment", "start": s, "end": e, "normal": nrm, "spacing": dv,
                    "markers": [true, true] })
        };
        (
            json!([
                seg([0.0, 0.0], [SIDE, 0.0], [0.0, 1.0]),
                seg([SIDE, 0.0], [SIDE, SIDE], [-1.0, 0.0]),
                seg([SIDE, SIDE], [0.0, SIDE], [0.0, -1.0]),
                seg([0.0, SIDE], [0.0, 0.0], [1.0, 0.0])
            ]),
            json!([{ "type": "block_2d", "origin": [0.0, 0.0], "size": [SIDE, SIDE],
                     "spacing": DX, "surface": [LEVEL, LEVEL, LEVEL, LEVEL], "u": [0.0, 0.0, 0.0, 0.0], "v": [0.0, 0.0, 0.0, 0.0] }]),
            json!({ "min": [0.0, 0.0], "max": [SIDE, SIDE] }),
        )
    };
    let s = json!({
        "name": format!("lake-{}-{dim}d", bed.name()),
        "dimension": dim,
        "numerics": {
            "stabilisation": { "kind": "lax_friedrichs" },
            "muscl": true,
            "newton_raphson": { "tolerance": 0.001, "every_steps": 1, "max_iterations": 50 },
            "time_step": { "variable": true, "max": 1.0, "courant": 0.4 },
            "h_coefficient": 1.2,
            "bed_balance": balance
        },
        "time": { "end": 1.0e6, "output_interval": 1.0e5 },
        "domain": domain,
        "bed": { "type": "file", "path": file },
        "walls": walls,
        "fluid": fluid
    });
    serde_json::from_value(s).unwrap()
}

/// What a run of `steps` steps showed.
#[derive(Debug)]
struct Rest {
    /// Largest speed of any particle at any step (m/s).
    speed: f64,
    /// Largest |d + b − level| of any particle at any step (m).
    surface: f64,
    /// Particles at the start and at the end.
    particles: (usize, usize),
    /// Largest relative mass-balance residual at t = 0.
    balance_residual: f64,
}

fn watch<const D: usize>(mut run: Run<D>, steps: usize) -> Rest {
    let rw = run.solver.params().rho_w;
    let n0 = run.state.fluid.len();
    let residual = run.solver.mass_balance().map_or(f64::NAN, |m| m.residual);
    let mut rest = Rest {
        speed: 0.0,
        surface: 0.0,
        particles: (n0, n0),
        balance_residual: residual,
    };
    let sample = |run: &Run<D>, rest: &mut Rest| {
        let f = &run.state.fluid;
        for i in 0..f.len() {
            rest.speed = rest.speed.max(f.v[i].norm());
            rest.surface = rest.surface.max((f.rho[i] / rw + f.bed[i] - LEVEL).abs());
        }
    };
    sample(&run, &mut rest);
    for _ in 0..steps {
        run.solver
            .step(&mut run.state)
            .unwrap_or_else(|e| panic!("numerical failure: {e}"));
        sample(&run, &mut rest);
    }
    rest.particles.1 = run.state.fluid.len();
    rest
}

fn lake(bed: Bed, dim: usize, balance: &str, steps: usize) -> Rest {
    let dir = tempfile::tempdir().expect("a temporary folder for the bed file");
    let s = scene(bed, dim, balance, dir.path());
    let r = match s.build(dir.path()).unwrap_or_else(|e| panic!("{e}")) {
        Simulation::D1(r) => watch(r, steps),
        Simulation::D2(r) => watch(r, steps),
    };
    eprintln!(
        "{:>16} {dim}-D {balance:>16}, {steps} steps: max speed {:.2e} m/s, max |η − η0| {:.2e} m, particles {} → {}, t = 0 balance residual {:.1e}",
        bed.name(),
        r.speed,
        r.surface,
        r.particles.0,
        r.particles.1,
        r.balance_residual
    );
    r
}

fn assert_at_rest(bed: Bed, dim: usize, r: &Rest) {
    assert!(
        r.speed <= 1e-4,
        "{bed:?} {dim}-D: speed {:.3e} m/s",
        r.speed
    );
    assert!(
        r.surface <= 1e-3,
        "{bed:?} {dim}-D: surface off by {:.3e} m",
        r.surface
    );
    assert_eq!(
        r.particles.0, r.particles.1,
        "{bed:?} {dim}-D: particles lost"
    );
}

#[test]
fn lake_at_rest_1d_five_beds_500_steps() {
    for bed in BEDS {
        assert_at_rest(bed, 1, &lake(bed, 1, "surface_gradient", 500));
    }
}

#[test]
fn lake_at_rest_2d_five_beds_150_steps() {
    for bed in BEDS {
        assert_at_rest(bed, 2, &lake(bed, 2, "surface_gradient", 150));
    }
}

#[test]
fn reference_bed_terms_fail_the_same_bounds() {
    // the bounds above can fail: the reference form stirs every one of these lakes
    for bed in BEDS {
        let r = lake(bed, 2, "reference", 150);
        assert!(
            r.speed > 1e-3,
            "{bed:?}: the reference form stayed at {:.2e} m/s",
            r.speed
        );
    }
}

/// The step grew a mode at round-off (e every ~34 steps: 9.5e-10 m/s at 150 steps, 1.1e-4 m/s
/// at 600) while the balanced form read the bed at the bottom particles' scale; at the
/// fluid's scale it stays at round-off.
#[test]
fn step_2d_600_steps_stays_at_round_off() {
    let r = lake(Bed::Step, 2, "surface_gradient", 600);
    assert_at_rest(Bed::Step, 2, &r);
    assert!(
        r.speed <= 1e-10 && r.surface <= 1e-10,
        "step 2-D: speed {:.3e} m/s, surface off by {:.3e} m after 600 steps (round-off is ~1e-13)",
        r.speed,
        r.surface
    );
}

#[test]
#[ignore = "tier 2: 10^4 steps on five 1-D and five 2-D lakes (about 8 minutes)"]
fn tier2_lake_at_rest_five_beds_10k_steps() {
    for dim in [1, 2] {
        for bed in BEDS {
            assert_at_rest(bed, dim, &lake(bed, dim, "surface_gradient", 10_000));
        }
    }
}

#[test]
#[ignore = "by hand: 10^4 steps of the reference bed terms on the five 2-D lakes, printing the README's side-by-side figures (asserts nothing, so not a CI test)"]
fn by_hand_lake_at_rest_five_beds_10k_steps_reference() {
    for bed in BEDS {
        lake(bed, 2, "reference", 10_000);
    }
}
