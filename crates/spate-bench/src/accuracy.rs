//! `spate-bench accuracy`: the exact-solution cases at several resolutions, speed against error.
//!
//! Each case loads its scene from `jobs/`, scales every fluid and bed spacing by a factor
//! (2, 1, ½, ¼ in 1-D; 2, 1, 0.7 for Thacker), runs the solver to the comparison time and
//! compares the particles' depth (and velocity) with the exact solution:
//!
//! | case | exact solution | time | particles compared |
//! |---|---|---|---|
//! | `dam-break-1d-wet` | Stoker, `h_l = 10`, `h_r = 5`, dam at 1000 m | 40 s | `650 ≤ x ≤ 1650` |
//! | `dam-break-1d-dry` | Ritter, `h_l = 10`, dam at 1000 m | 40 s | `650 ≤ x ≤` exact front |
//! | `thacker-2d` | Thacker planar, seed case | one period (scene end) | all (the wet set) |
//!
//! The 1-D domains have no walls at their ends yet, so rarefactions enter from the ends; the
//! windows stay clear of them at 40 s. Errors are the relative norms of
//! [`spate_exact::ErrorNorms`]: `L1 = Σ|d − d_e| / Σ|d_e|`, `L2 = √(Σ(d − d_e)² / Σ d_e²)`.
//! For Thacker the velocity error is taken against the exact uniform velocity of the wet
//! region, `|v − v_e|` summed over all particles divided by `N·|v_e|`.
//!
//! Only the stepping loop is timed (not building the scene, not the comparison). A
//! particle-step is one particle advanced by one step; the count uses the number of particles
//! at the start of each step.

use crate::cpu::{Elapsed, Stopwatch};
use crate::report::{pct, sci, write_csv, write_text, Table};
use anyhow::{bail, Context};
use spate_exact::{ErrorNorms, Exact1D, Ritter, Stoker, ThackerPlanar};
use spate_output::plot::{plot_speed_error, Curve, SpeedErrorOptions};
use spate_scene::{Run, Scene, Simulation};
use std::path::{Path, PathBuf};

/// Options of the `accuracy` subcommand.
pub struct Options {
    /// Only the coarser resolutions.
    pub quick: bool,
    /// Output folder.
    pub out: PathBuf,
    /// Folder with the scene files.
    pub jobs: PathBuf,
    /// Thread count asked for (printed only; the caller installs the pool).
    pub threads: Option<usize>,
    /// Run only these cases (all when empty).
    pub cases: Vec<String>,
    /// Write the compared particles of every run to `out/profiles/`.
    pub dump: bool,
}

/// Figures of the original SWE-SPHysics Fortran on this kind of machine (issue 2): the seed
/// Thacker case, one period, gfortran -O3, single precision, one core.
const FORTRAN_THACKER_PARTICLES: usize = 11_449;
/// Fortran particle-steps per CPU-second on the Thacker case.
const FORTRAN_THACKER_RATE: f64 = 4.6e5;
/// Fortran relative L1 depth error at one period.
const FORTRAN_THACKER_L1: f64 = 0.0013;

/// The exact solution a case is compared with.
enum Reference {
    Stoker(Stoker),
    Ritter(Ritter),
    Thacker(ThackerPlanar),
}

/// One benchmark case: a scene, its exact solution and where to compare.
struct Case {
    /// Scene name (file `jobs/<name>.json`).
    name: &'static str,
    /// Spacing factors, coarsest first.
    factors: Vec<f64>,
    /// Comparison time, or `None` for the scene's end time.
    t_compare: Option<f64>,
    /// Comparison window in x (1-D), inclusive.
    window: Option<(f64, f64)>,
    /// The exact solution.
    reference: Reference,
}

/// The result of one run.
struct Outcome {
    case: &'static str,
    factor: f64,
    spacing: String,
    particles: usize,
    samples: usize,
    steps: u64,
    particle_steps: u64,
    /// Identical runs timed (particle-steps and times are totals over them).
    repeats: u32,
    time: Elapsed,
    t_end: f64,
    nr_not_converged: u64,
    removed: u64,
    depth: ErrorNorms,
    velocity: ErrorNorms,
    /// Compared particles: position (x, y), depth, exact depth, velocity (u, v), exact velocity (u, v).
    profile: Vec<[f64; 8]>,
}

impl Outcome {
    fn rate_wall(&self) -> f64 {
        self.particle_steps as f64 / self.time.wall
    }
    fn rate_cpu(&self) -> f64 {
        self.particle_steps as f64 / self.time.cpu
    }
}

fn cases(quick: bool) -> anyhow::Result<Vec<Case>> {
    let g = 9.81;
    let one_d = if quick {
        vec![2.0, 1.0, 0.5]
    } else {
        vec![2.0, 1.0, 0.5, 0.25]
    };
    let thacker = if quick {
        vec![2.0, 1.0]
    } else {
        vec![2.0, 1.0, 0.7]
    };
    let ritter = Ritter::new(g, 10.0, 1000.0).map_err(|e| anyhow::anyhow!("{e}"))?;
    let front = ritter.front_position(40.0);
    Ok(vec![
        Case {
            name: "dam-break-1d-wet",
            factors: one_d.clone(),
            t_compare: Some(40.0),
            window: Some((650.0, 1650.0)),
            reference: Reference::Stoker(
                Stoker::new(g, 10.0, 5.0, 1000.0).map_err(|e| anyhow::anyhow!("{e}"))?,
            ),
        },
        Case {
            name: "dam-break-1d-dry",
            factors: one_d,
            t_compare: Some(40.0),
            window: Some((650.0, front)),
            reference: Reference::Ritter(ritter),
        },
        Case {
            name: "thacker-2d",
            factors: thacker,
            t_compare: None,
            window: None,
            reference: Reference::Thacker(
                ThackerPlanar::seed_case(g).map_err(|e| anyhow::anyhow!("{e}"))?,
            ),
        },
    ])
}

/// The fluid spacings of a scene, e.g. "10/20".
fn spacings(scene: &Scene) -> String {
    let v: Vec<String> = scene
        .fluid
        .iter()
        .map(|r| format!("{}", r.spacing()))
        .collect();
    v.join("/")
}

/// Short runs are repeated until the timed total reaches this many seconds...
const MIN_TIMED_S: f64 = 1.0;
/// ...or this many repetitions.
const MAX_REPEATS: u32 = 200;

/// What the stepping loop counted (steps and NR failures of one run; particle-steps and
/// times summed over `repeats` identical runs).
struct Stepped {
    steps: u64,
    particle_steps: u64,
    nr_not_converged: u64,
    time: Elapsed,
    repeats: u32,
}

impl Stepped {
    /// Add the cost of one more identical run.
    fn add(&mut self, other: &Stepped) {
        self.particle_steps += other.particle_steps;
        self.time.wall += other.time.wall;
        self.time.cpu += other.time.cpu;
        self.repeats += other.repeats;
    }
}

/// Step `run` until output number `stop_output` is reached (or the end of the scene).
fn step_until<const D: usize>(
    run: &mut Run<D>,
    stop_output: Option<u64>,
) -> anyhow::Result<Stepped> {
    let mut s = Stepped {
        steps: 0,
        particle_steps: 0,
        nr_not_converged: 0,
        time: Elapsed::default(),
        repeats: 1,
    };
    let clock = Stopwatch::start();
    loop {
        s.particle_steps += run.state.fluid.len() as u64;
        let report = run
            .solver
            .step(&mut run.state)
            .with_context(|| format!("step {} failed", run.state.step))?;
        s.steps += 1;
        s.nr_not_converged += u64::from(report.nr_not_converged);
        if report.finished || (stop_output.is_some() && report.output == stop_output) {
            break;
        }
    }
    s.time = clock.elapsed();
    Ok(s)
}

fn run_one(case: &Case, base: &Scene, dir: &Path, factor: f64) -> anyhow::Result<Outcome> {
    let mut scene = base.clone();
    scene.scale_spacing(factor);
    // Land exactly on the comparison time: make it the fourth output time.
    let stop_output = case.t_compare.map(|t| {
        scene.time.output_interval = t / 4.0;
        4
    });
    if let Some(t) = case.t_compare {
        if scene.time.end < t {
            bail!(
                "{}: scene ends at {} s, before {t} s",
                case.name,
                scene.time.end
            );
        }
    }
    let rho_w = scene.physics.rho_w;
    let build = || {
        scene
            .build(dir)
            .with_context(|| format!("cannot build {} at spacing ×{factor}", case.name))
    };
    let outcome = |stepped: Stepped, particles: usize, t_end: f64, removed: u64| Outcome {
        case: case.name,
        factor,
        spacing: spacings(&scene),
        particles,
        samples: 0,
        steps: stepped.steps,
        particle_steps: stepped.particle_steps,
        repeats: stepped.repeats,
        time: stepped.time,
        t_end,
        nr_not_converged: stepped.nr_not_converged,
        removed,
        depth: ErrorNorms::from_pairs(std::iter::empty()),
        velocity: ErrorNorms::from_pairs(std::iter::empty()),
        profile: Vec::new(),
    };
    match build()? {
        Simulation::D1(mut run) => {
            let n0 = run.state.fluid.len();
            let mut stepped = step_until(&mut run, stop_output)?;
            // A 1-D run takes milliseconds: repeat it (same bits every time) until the timed
            // total is long enough to be measured, and report the totals.
            while stepped.time.wall < MIN_TIMED_S && stepped.repeats < MAX_REPEATS {
                let Simulation::D1(mut again) = build()? else {
                    bail!("{}: dimension changed", case.name);
                };
                let more = step_until(&mut again, stop_output)?;
                stepped.add(&more);
                run = again;
            }
            let st = &run.state;
            let t = st.time;
            let (lo, hi) = case.window.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
            let exact: &dyn Exact1D = match &case.reference {
                Reference::Stoker(s) => s,
                Reference::Ritter(r) => r,
                Reference::Thacker(_) => bail!("{}: Thacker is 2-D", case.name),
            };
            let picked: Vec<usize> = (0..st.fluid.len())
                .filter(|&i| (lo..=hi).contains(&st.fluid.x[i][0]))
                .collect();
            let mut o = outcome(stepped, n0, t, st.ledger.removed_count());
            o.samples = picked.len();
            o.depth = ErrorNorms::from_pairs(
                picked
                    .iter()
                    .map(|&i| (st.fluid.rho[i] / rho_w, exact.depth(st.fluid.x[i][0], t))),
            );
            o.velocity = ErrorNorms::from_pairs(
                picked
                    .iter()
                    .map(|&i| (st.fluid.v[i][0], exact.velocity(st.fluid.x[i][0], t))),
            );
            o.profile = picked
                .iter()
                .map(|&i| {
                    let x = st.fluid.x[i][0];
                    let (d, u) = (st.fluid.rho[i] / rho_w, st.fluid.v[i][0]);
                    [
                        x,
                        0.0,
                        d,
                        exact.depth(x, t),
                        u,
                        0.0,
                        exact.velocity(x, t),
                        0.0,
                    ]
                })
                .collect();
            Ok(o)
        }
        Simulation::D2(mut run) => {
            let Reference::Thacker(th) = &case.reference else {
                bail!("{}: only Thacker is 2-D", case.name);
            };
            let n0 = run.state.fluid.len();
            let stepped = step_until(&mut run, stop_output)?;
            let st = &run.state;
            let t = st.time;
            let mut o = outcome(stepped, n0, t, st.ledger.removed_count());
            let n = st.fluid.len();
            o.samples = n;
            o.depth = ErrorNorms::from_pairs((0..n).map(|i| {
                let x = st.fluid.x[i];
                (st.fluid.rho[i] / rho_w, th.depth_at(x[0], x[1], t))
            }));
            // velocity error against the uniform velocity of the wet region
            let ve = th.uniform_velocity(t);
            let speed = (ve[0] * ve[0] + ve[1] * ve[1]).sqrt();
            o.velocity = ErrorNorms::from_pairs((0..n).map(|i| {
                let v = st.fluid.v[i];
                (
                    ((v[0] - ve[0]).powi(2) + (v[1] - ve[1]).powi(2)).sqrt(),
                    0.0,
                )
            }));
            // from_pairs with exact 0 gives absolute norms; make them relative to |v_e|
            o.velocity.rel_l1 = o.velocity.l1 / speed;
            o.velocity.rel_l2 = o.velocity.l2 / speed;
            o.profile = (0..n)
                .map(|i| {
                    let (x, v) = (st.fluid.x[i], st.fluid.v[i]);
                    let d = st.fluid.rho[i] / rho_w;
                    [
                        x[0],
                        x[1],
                        d,
                        th.depth_at(x[0], x[1], t),
                        v[0],
                        v[1],
                        ve[0],
                        ve[1],
                    ]
                })
                .collect();
            Ok(o)
        }
    }
}

/// Write the compared particles of one run to `out/profiles/CASE-xFACTOR.csv`.
fn write_profile(out: &Path, o: &Outcome) -> anyhow::Result<PathBuf> {
    let dir = out.join("profiles");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let path = dir.join(format!("{}-x{}.csv", o.case, o.factor));
    let rows: Vec<Vec<String>> = o
        .profile
        .iter()
        .map(|r| r.iter().map(|v| format!("{v:?}")).collect())
        .collect();
    write_csv(
        &path,
        &[
            "x",
            "y",
            "depth",
            "depth_exact",
            "u",
            "v",
            "u_exact",
            "v_exact",
        ],
        &rows,
    )?;
    Ok(path)
}

const HEADER: [&str; 17] = [
    "case",
    "spacing x",
    "dx (m)",
    "particles",
    "compared",
    "steps",
    "runs",
    "wall s",
    "CPU s",
    "p-steps/s",
    "p-steps/CPU-s",
    "cores used",
    "L1 depth %",
    "L2 depth %",
    "L1 vel %",
    "t (s)",
    "NR fails",
];

fn row(o: &Outcome) -> Vec<String> {
    vec![
        o.case.to_string(),
        format!("{}", o.factor),
        o.spacing.clone(),
        o.particles.to_string(),
        o.samples.to_string(),
        o.steps.to_string(),
        o.repeats.to_string(),
        format!("{:.3}", o.time.wall / f64::from(o.repeats)),
        format!("{:.3}", o.time.cpu / f64::from(o.repeats)),
        sci(o.rate_wall()),
        sci(o.rate_cpu()),
        format!("{:.2}", o.time.cpu / o.time.wall),
        pct(o.depth.rel_l1),
        pct(o.depth.rel_l2),
        pct(o.velocity.rel_l1),
        format!("{:.2}", o.t_end),
        o.nr_not_converged.to_string(),
    ]
}

const CSV_HEADER: [&str; 21] = [
    "case",
    "spacing_factor",
    "spacing_m",
    "particles",
    "compared",
    "steps",
    "runs",
    "particle_steps_total",
    "wall_s_total",
    "cpu_s_total",
    "particle_steps_per_s",
    "particle_steps_per_cpu_s",
    "depth_rel_l1",
    "depth_rel_l2",
    "depth_linf_m",
    "depth_bias_m",
    "velocity_rel_l1",
    "velocity_rel_l2",
    "t_compare_s",
    "nr_not_converged",
    "removed",
];

fn csv_row(o: &Outcome) -> Vec<String> {
    vec![
        o.case.to_string(),
        format!("{}", o.factor),
        o.spacing.clone(),
        o.particles.to_string(),
        o.samples.to_string(),
        o.steps.to_string(),
        o.repeats.to_string(),
        o.particle_steps.to_string(),
        format!("{:.6}", o.time.wall),
        format!("{:.6}", o.time.cpu),
        format!("{:.6e}", o.rate_wall()),
        format!("{:.6e}", o.rate_cpu()),
        format!("{:.6e}", o.depth.rel_l1),
        format!("{:.6e}", o.depth.rel_l2),
        format!("{:.6e}", o.depth.linf),
        format!("{:.6e}", o.depth.bias),
        format!("{:.6e}", o.velocity.rel_l1),
        format!("{:.6e}", o.velocity.rel_l2),
        format!("{}", o.t_end),
        o.nr_not_converged.to_string(),
        o.removed.to_string(),
    ]
}

fn reference_lines() -> String {
    format!(
        "Reference figures (issue 2, measured on this kind of machine):\n\
         - SWE-SPHysics Fortran (gfortran -O3, single precision, 1 core): Thacker seed case, {} wet particles, \
         one period: {} particle-steps per CPU-second, L1 depth error {} % at one period.\n\
         - PySPH: 0.2–0.5×10⁵ particle-steps per second in 2-D.\n\
         - Aim: at least 2× the Fortran rate per core ({} per CPU-second) at the same or better error.\n",
        FORTRAN_THACKER_PARTICLES,
        sci(FORTRAN_THACKER_RATE),
        pct(FORTRAN_THACKER_L1),
        sci(2.0 * FORTRAN_THACKER_RATE),
    )
}

/// Run the accuracy benchmark and write its files.
pub fn run(opts: &Options) -> anyhow::Result<()> {
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("cannot create {}", opts.out.display()))?;
    let threads = rayon::current_num_threads();
    println!(
        "accuracy benchmark: {} threads{}{}; only the stepping loop is timed",
        threads,
        if opts.threads.is_some() {
            " (--threads)"
        } else {
            ""
        },
        if opts.quick { "; --quick" } else { "" }
    );
    let mut results: Vec<Outcome> = Vec::new();
    let mut profiles = Vec::new();
    for case in cases(opts.quick)? {
        if !opts.cases.is_empty() && !opts.cases.iter().any(|c| c == case.name) {
            continue;
        }
        let path = opts.jobs.join(format!("{}.json", case.name));
        let scene =
            Scene::from_path(&path).with_context(|| format!("cannot load {}", path.display()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        for &f in &case.factors {
            eprint!("  running {} at spacing ×{f} ... ", case.name);
            let o = run_one(&case, &scene, dir, f)?;
            eprintln!(
                "{} particles, {} steps, {:.2} s per run, L1 {} %",
                o.particles,
                o.steps,
                o.time.wall / f64::from(o.repeats),
                pct(o.depth.rel_l1)
            );
            if opts.dump {
                profiles.push(write_profile(&opts.out, &o)?);
            }
            results.push(o);
        }
    }
    if results.is_empty() {
        bail!("no case matched {:?}", opts.cases);
    }

    let mut table = Table::new(&HEADER);
    for o in &results {
        table.push(row(o));
    }
    println!();
    print!("{}", table.to_text());
    println!();
    print!("{}", reference_lines());
    if let Some(o) = results
        .iter()
        .rfind(|o| o.case == "thacker-2d" && o.factor == 1.0)
    {
        println!(
            "Seed Thacker case here: {} particles, {} particle-steps per CPU-second = {:.2}× the Fortran rate per core, \
             L1 depth error {} % (Fortran {} %).",
            o.particles,
            sci(o.rate_cpu()),
            o.rate_cpu() / FORTRAN_THACKER_RATE,
            pct(o.depth.rel_l1),
            pct(FORTRAN_THACKER_L1)
        );
    }

    // files
    let csv = opts.out.join("accuracy.csv");
    let rows: Vec<Vec<String>> = results.iter().map(csv_row).collect();
    write_csv(&csv, &CSV_HEADER, &rows)?;
    let md = opts.out.join("accuracy.md");
    let mut text = format!(
        "Accuracy versus speed ({} threads; errors in % of Σ|d_e|; p-steps = particle-steps)\n\n",
        threads
    );
    text.push_str(&table.to_markdown());
    text.push('\n');
    text.push_str(&reference_lines());
    write_text(&md, &text)?;

    let mut series: Vec<Curve> = Vec::new();
    let mut series_cpu: Vec<Curve> = Vec::new();
    let mut names: Vec<&str> = results.iter().map(|o| o.case).collect();
    names.dedup();
    for name in names {
        let of = |rate: fn(&Outcome) -> f64| {
            results
                .iter()
                .filter(|o| o.case == name)
                .map(|o| (rate(o), o.depth.rel_l1))
                .collect::<Vec<_>>()
        };
        let factors: Vec<String> = results
            .iter()
            .filter(|o| o.case == name)
            .map(|o| format!("×{}", o.factor))
            .collect();
        let label = format!("{name} (spacing {})", factors.join(", "));
        series.push(Curve::new(label.clone(), of(Outcome::rate_wall)));
        series_cpu.push(Curve::new(label, of(Outcome::rate_cpu)));
    }
    let fortran = Curve::new(
        "SWE-SPHysics Fortran, Thacker (1 core)",
        vec![(FORTRAN_THACKER_RATE, FORTRAN_THACKER_L1)],
    );
    series.push(fortran.clone());
    series_cpu.push(fortran);
    let png = opts.out.join("speed-vs-error.png");
    plot_speed_error(
        &png,
        &series,
        &SpeedErrorOptions {
            title: format!(
                "Spate: speed vs error at 2, 1, ½… × the scene spacing ({threads} threads)"
            ),
            x_label: Some("particle-steps per wall-clock second".into()),
            y_label: Some("relative L1 depth error".into()),
            ..Default::default()
        },
    )
    .with_context(|| format!("cannot plot {}", png.display()))?;
    let png_cpu = opts.out.join("speed-vs-error-cpu.png");
    plot_speed_error(
        &png_cpu,
        &series_cpu,
        &SpeedErrorOptions {
            title: "Spate: speed per CPU-second vs error".into(),
            x_label: Some("particle-steps per CPU-second (all threads)".into()),
            y_label: Some("relative L1 depth error".into()),
            ..Default::default()
        },
    )
    .with_context(|| format!("cannot plot {}", png_cpu.display()))?;
    println!();
    for p in &profiles {
        println!("wrote {}", p.display());
    }
    println!(
        "wrote {}, {}, {} and {}",
        csv.display(),
        md.display(),
        png.display(),
        png_cpu.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use spate_scene::Bed;

    fn jobs() -> PathBuf {
        PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../jobs"))
    }

    #[test]
    fn spacing_scales_fluid_and_bed() {
        let mut s = Scene::from_path(&jobs().join("dam-break-1d-wet.json")).unwrap();
        assert_eq!(spacings(&s), "10/20");
        s.scale_spacing(0.5);
        assert_eq!(spacings(&s), "5/10");
        let Bed::PlaneSlope { spacing, .. } = s.bed else {
            panic!("the wet dam break has a plane-slope bed");
        };
        assert_eq!(spacing, 5.0);
        let mut t = Scene::from_path(&jobs().join("thacker-2d.json")).unwrap();
        t.scale_spacing(2.0);
        assert_eq!(spacings(&t), "100");
        assert!(matches!(t.bed, Bed::Paraboloid { spacing, .. } if spacing == 100.0));
    }

    #[test]
    fn every_case_has_its_scene_and_a_window_inside_the_domain() {
        for c in cases(false).unwrap() {
            let s = Scene::from_path(&jobs().join(format!("{}.json", c.name))).unwrap();
            if let Some(t) = c.t_compare {
                assert!(s.time.end >= t, "{}", c.name);
            }
            if let Some((lo, hi)) = c.window {
                assert!(s.domain.min[0] < lo && hi < s.domain.max[0], "{}", c.name);
            }
            assert!(c.factors.len() >= 3, "{}: 3-4 resolutions", c.name);
        }
    }
}
