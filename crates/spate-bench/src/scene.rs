//! `spate-bench scene PATH`: run any job scene from t = 0 to its end (or `--end`), without
//! writing any output of the scene, and report its throughput and per-stage times.
//!
//! Only the stepping loop is timed (not parsing or building the scene). Each step runs
//! through [`spate_sph::Solver::step_observed`] with a [`StageClock`]. The figures are the
//! steps, the particle-steps (Σ over steps of the particles at the start of the step), wall
//! and process CPU seconds (`getrusage`, all threads), particle-steps per wall second and
//! per CPU second, the wall time per stage and a hash of the final state (equal across
//! thread counts and builds when the results are the same bits). A scene with a recorded
//! figure of the original SWE-SPHysics Fortran ([`FORTRAN_REFERENCES`]) is compared with its
//! own figure; any other scene gets no "× Fortran" ratio.

use crate::cpu::{Elapsed, Stopwatch};
use crate::report::{sci, write_csv, write_text, Table};
use crate::stages::{self, StageClock};
use anyhow::Context;
use spate_scene::{Run, Scene, Simulation};
use std::path::{Path, PathBuf};

/// Options of the `scene` subcommand.
pub struct Options {
    /// The scene file.
    pub path: PathBuf,
    /// Worker threads (`None`: rayon's default, one per CPU).
    pub threads: Option<usize>,
    /// Stop at this simulated time instead of the scene's end.
    pub end: Option<f64>,
    /// Folder for `scene-NAME-tN.md` and `.csv`.
    pub out: PathBuf,
    /// Step without the per-stage clock (`Solver::step`, as the worker runs): no stage
    /// table, and none of its ten `getrusage` calls per step, which weigh on small scenes.
    pub no_stage_times: bool,
}

/// One recorded run of the original SWE-SPHysics Fortran on a seed case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FortranReference {
    /// The Spate scene (its `name`) that sets up the same case.
    pub scene: &'static str,
    /// What was run, for the report.
    pub case: &'static str,
    /// Simulated end time, s.
    pub t_end: f64,
    /// Process CPU seconds on one core.
    pub cpu_s: f64,
    /// Steps taken.
    pub steps: u64,
    /// Particle-steps per CPU-second.
    pub rate: f64,
}

/// The Fortran's figures per seed case (gfortran -O3, single precision, one core of this
/// machine kind, seed case files unchanged; measured for issues 13 and 10). Each scene is
/// compared with its own case, never with another's.
pub const FORTRAN_REFERENCES: [FortranReference; 3] = [
    FortranReference {
        scene: "thacker-2d",
        case: "Thacker basin, one period, 11,449 particles",
        t_end: 1350.1,
        cpu_s: 191.0,
        steps: 3589,
        rate: 2.15e5,
    },
    FortranReference {
        scene: "parma-dam-break-2d",
        case: "Parma dam break without splitting, 4,374 particles",
        t_end: 5.01,
        cpu_s: 157.0,
        steps: 1344,
        rate: 3.74e4,
    },
    FortranReference {
        scene: "parma-dam-break-2d-split",
        case: "Parma dam break with splitting, 4,374 → 18,786 particles",
        t_end: 5.01,
        cpu_s: 935.0,
        steps: 1836,
        rate: f64::NAN,
    },
];

/// The recorded Fortran figure for a scene, if there is one.
pub fn fortran_reference(scene: &str) -> Option<&'static FortranReference> {
    FORTRAN_REFERENCES.iter().find(|r| r.scene == scene)
}

/// What one run measured.
struct Outcome {
    particles_start: usize,
    particles_end: usize,
    steps: u64,
    particle_steps: u64,
    nr_not_converged: u64,
    /// Steps that ran the depth solve, the passes (iterations) they took in all, and the
    /// most any one step took: where the density stage's time goes.
    nr_steps: u64,
    nr_passes: u64,
    nr_passes_max: u32,
    removed: u64,
    t_end: f64,
    time: Elapsed,
    stages: StageClock,
    /// FNV-1a hash of the final state's bits (positions, velocities, depth, h, time), to
    /// compare runs: the same for any thread count.
    hash: u64,
}

/// FNV-1a over the bits of the fluid's positions, velocities (both levels), densities and
/// smoothing lengths, and the time.
fn state_hash<const D: usize>(st: &spate_sph::State<D>) -> u64 {
    let f = &st.fluid;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |v: f64| {
        for b in v.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for i in 0..f.len() {
        f.x[i].iter().for_each(|&c| eat(c));
        f.v[i].iter().for_each(|&c| eat(c));
        f.v_half[i].iter().for_each(|&c| eat(c));
        eat(f.rho[i]);
        eat(f.h[i]);
    }
    eat(st.time);
    h
}

fn step_to_end<const D: usize>(run: &mut Run<D>, timed_stages: bool) -> anyhow::Result<Outcome> {
    let mut o = Outcome {
        particles_start: run.state.fluid.len(),
        particles_end: 0,
        steps: 0,
        particle_steps: 0,
        nr_not_converged: 0,
        nr_steps: 0,
        nr_passes: 0,
        nr_passes_max: 0,
        removed: 0,
        t_end: 0.0,
        time: Elapsed::default(),
        stages: StageClock::default(),
        hash: 0,
    };
    if let Some((serve, fall_back)) = run.solver.bed_lattice_cells() {
        eprintln!(
            "  bed lattice: {serve} cells read from the lattice, {fall_back} sum the bottom \
             particles"
        );
    }
    let clock = Stopwatch::start();
    loop {
        o.particle_steps += run.state.fluid.len() as u64;
        let report = if timed_stages {
            run.solver.step_observed(&mut run.state, &mut o.stages)
        } else {
            run.solver.step(&mut run.state)
        }
        .with_context(|| format!("step {} failed", run.state.step))?;
        o.steps += 1;
        o.nr_not_converged += u64::from(report.nr_not_converged);
        if report.newton_raphson {
            o.nr_steps += 1;
            o.nr_passes += u64::from(report.nr_max_iterations);
            o.nr_passes_max = o.nr_passes_max.max(report.nr_max_iterations);
        }
        o.removed += u64::from(report.removed);
        if report.finished {
            break;
        }
    }
    o.time = clock.elapsed();
    o.particles_end = run.state.fluid.len();
    o.t_end = run.state.time;
    o.hash = state_hash(&run.state);
    Ok(o)
}

/// Run the scene benchmark and write its files.
pub fn run(opts: &Options) -> anyhow::Result<()> {
    let mut scene = Scene::from_path(&opts.path)
        .with_context(|| format!("cannot load the scene {}", opts.path.display()))?;
    if let Some(end) = opts.end {
        if !(end.is_finite() && end > 0.0) {
            anyhow::bail!("--end must be a positive number of seconds, not {end}");
        }
        scene.time.end = end;
    }
    let base = opts
        .path
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let pool = {
        let mut b = rayon::ThreadPoolBuilder::new();
        if let Some(n) = opts.threads {
            b = b.num_threads(n);
        }
        b.build()?
    };
    let threads = pool.current_num_threads();
    println!(
        "scene benchmark: {} ({}), {threads} thread(s), t = 0 → {} s, no output files",
        scene.name,
        opts.path.display(),
        scene.time.end
    );
    let o = pool.install(|| -> anyhow::Result<Outcome> {
        let built = Stopwatch::start();
        let sim = scene
            .build(&base)
            .with_context(|| format!("cannot build the scene {}", opts.path.display()))?;
        let balance = match &sim {
            Simulation::D1(r) => r.solver.mass_balance(),
            Simulation::D2(r) => r.solver.mass_balance(),
        };
        let balance = balance
            .map(|b| {
                format!(
                    " (initial mass balance: {} iterations, residual {:.1e})",
                    b.iterations, b.residual
                )
            })
            .unwrap_or_default();
        eprintln!(
            "  built in {:.2} s{balance}; stepping ...",
            built.elapsed().wall
        );
        match sim {
            Simulation::D1(mut r) => step_to_end(&mut r, !opts.no_stage_times),
            Simulation::D2(mut r) => step_to_end(&mut r, !opts.no_stage_times),
        }
    })?;

    let reference = fortran_reference(&scene.name);
    let rate = o.particle_steps as f64 / o.time.wall;
    let rate_cpu = o.particle_steps as f64 / o.time.cpu;
    let mut summary = Table::new(&[
        "scene",
        "threads",
        "t end s",
        "particles (start → end)",
        "steps",
        "particle-steps",
        "wall s",
        "CPU s",
        "p-steps/s",
        "p-steps/CPU-s",
        "cores used",
        "× Fortran per CPU-s",
        "NR fails",
        "removed",
        "state hash",
    ]);
    summary.push(vec![
        scene.name.clone(),
        threads.to_string(),
        format!("{:.3}", o.t_end),
        format!("{} → {}", o.particles_start, o.particles_end),
        o.steps.to_string(),
        o.particle_steps.to_string(),
        format!("{:.3}", o.time.wall),
        format!("{:.3}", o.time.cpu),
        sci(rate),
        sci(rate_cpu),
        format!("{:.2}", o.time.cpu / o.time.wall),
        match reference {
            Some(r) if r.rate.is_finite() => format!("{:.2}", rate_cpu / r.rate),
            _ => "—".into(),
        },
        o.nr_not_converged.to_string(),
        o.removed.to_string(),
        format!("{:016x}", o.hash),
    ]);
    let cols = stages::columns([&o.stages]);
    let total = o.stages.total_wall();
    let mut st = Table::new(&["stage", "wall s", "% of step", "CPU s", "cores used"]);
    for s in &cols {
        let (w, c) = (o.stages.wall[s.index()], o.stages.cpu[s.index()]);
        st.push(vec![
            s.name().to_string(),
            format!("{w:.3}"),
            format!("{:.1}", 100.0 * w / total),
            format!("{c:.3}"),
            format!("{:.2}", c / w),
        ]);
    }
    st.push(vec![
        "step (all stages)".into(),
        format!("{total:.3}"),
        "100.0".into(),
        format!("{:.3}", o.stages.total_cpu()),
        format!("{:.2}", o.stages.total_cpu() / total),
    ]);
    let notes = match reference {
        Some(r) => format!(
            "Only the stepping loop is timed; no output is written. Reference: the SWE-SPHysics \
             Fortran runs this case ({}) to {} s in {} CPU-seconds and {} steps on one core{}; \
             this run: {:.1} CPU-seconds{} and {} steps ({:.2}× sooner per CPU-second of the \
             whole run, only comparable at the same end time and thread count 1).\n",
            r.case,
            r.t_end,
            r.cpu_s,
            r.steps,
            if r.rate.is_finite() {
                format!(", {} particle-steps per CPU-second", sci(r.rate))
            } else {
                String::new()
            },
            o.time.cpu,
            if threads == 1 { "" } else { " (all threads)" },
            o.steps,
            r.cpu_s / o.time.cpu,
        ),
        None => format!(
            "Only the stepping loop is timed; no output is written. No Fortran figure is recorded \
             for the scene {:?} (recorded: {}), so no ratio is given.\n",
            scene.name,
            FORTRAN_REFERENCES.map(|r| r.scene).join(", ")
        ),
    };
    let (stage_text, stage_md) = if opts.no_stage_times {
        let none = "(not measured: --no-stage-times)\n".to_string();
        (none.clone(), none)
    } else {
        (st.to_text(), st.to_markdown())
    };
    println!();
    print!("{}", summary.to_text());
    println!();
    println!("Time per stage:");
    print!("{stage_text}");
    println!();
    print!("{notes}");
    if o.nr_steps > 0 {
        println!(
            "Depth solve: {} steps ran it, {:.2} iterations per step on average (largest number \
             any particle needed), at most {}.",
            o.nr_steps,
            o.nr_passes as f64 / o.nr_steps as f64,
            o.nr_passes_max
        );
    }

    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("cannot create {}", opts.out.display()))?;
    let stem = format!("scene-{}-t{threads}", scene.name);
    let md = format!(
        "Scene benchmark: {} ({} thread(s), to {} s)\n\n{}\nTime per stage:\n\n{}\n{}",
        scene.name,
        threads,
        o.t_end,
        summary.to_markdown(),
        stage_md,
        notes
    );
    write_text(&opts.out.join(format!("{stem}.md")), &md)?;
    let mut header: Vec<String> = [
        "scene",
        "threads",
        "t_end_s",
        "particles_start",
        "particles_end",
        "steps",
        "particle_steps",
        "wall_s",
        "cpu_s",
        "particle_steps_per_s",
        "particle_steps_per_cpu_s",
        "nr_not_converged",
        "removed",
        "state_hash",
    ]
    .into_iter()
    .map(String::from)
    .collect();
    header.extend(stages::csv_header());
    let mut row = vec![
        scene.name.clone(),
        threads.to_string(),
        format!("{}", o.t_end),
        o.particles_start.to_string(),
        o.particles_end.to_string(),
        o.steps.to_string(),
        o.particle_steps.to_string(),
        format!("{:.6}", o.time.wall),
        format!("{:.6}", o.time.cpu),
        format!("{rate:.6e}"),
        format!("{rate_cpu:.6e}"),
        o.nr_not_converged.to_string(),
        o.removed.to_string(),
        format!("{:016x}", o.hash),
    ];
    if opts.no_stage_times {
        row.resize(header.len(), String::new()); // stage columns left empty: not measured
    } else {
        row.extend(stages::csv_cells(&o.stages));
    }
    let header_ref: Vec<&str> = header.iter().map(String::as_str).collect();
    write_csv(&opts.out.join(format!("{stem}.csv")), &header_ref, &[row])?;
    println!(
        "wrote {} and {}",
        opts.out.join(format!("{stem}.md")).display(),
        opts.out.join(format!("{stem}.csv")).display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_scene_is_compared_with_its_own_fortran_case_only() {
        let jobs = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../jobs"));
        for (file, cpu) in [
            ("thacker-2d.json", 191.0),
            ("parma-dam-break-2d.json", 157.0),
        ] {
            let scene = Scene::from_path(&jobs.join(file)).expect("shipped scene loads");
            let r = fortran_reference(&scene.name).expect("a recorded Fortran figure");
            assert_eq!(r.cpu_s, cpu, "{file} compared with the wrong case: {r:?}");
        }
        assert!(fortran_reference("radial-dam-break-2d").is_none());
        assert!(fortran_reference("okushiri-2d").is_none());
    }

    #[test]
    fn a_bad_end_time_and_a_missing_scene_are_errors_not_panics() {
        let jobs = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../jobs"));
        let out = std::env::temp_dir().join("spate-bench-scene-test");
        let bad_end = Options {
            path: jobs.join("dam-break-1d-wet.json"),
            threads: Some(1),
            end: Some(-1.0),
            out: out.clone(),
            no_stage_times: false,
        };
        assert!(run(&bad_end).is_err());
        let missing = Options {
            path: jobs.join("no-such-scene.json"),
            threads: Some(1),
            end: None,
            out: out.clone(),
            no_stage_times: false,
        };
        let e = run(&missing).unwrap_err();
        assert!(format!("{e:#}").contains("no-such-scene"));
    }

    #[test]
    fn a_short_run_writes_its_tables() {
        let jobs = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../jobs"));
        let out = std::env::temp_dir().join(format!("spate-bench-scene-{}", std::process::id()));
        let mut opts = Options {
            path: jobs.join("dam-break-1d-wet.json"),
            threads: Some(1),
            end: Some(2.0),
            out: out.clone(),
            no_stage_times: false,
        };
        run(&opts).unwrap();
        let md = std::fs::read_to_string(out.join("scene-dam-break-1d-wet-t1.md")).unwrap();
        assert!(md.contains("momentum") && md.contains("density"));
        let csv = std::fs::read_to_string(out.join("scene-dam-break-1d-wet-t1.csv")).unwrap();
        assert_eq!(csv.lines().count(), 2);
        let timed: Vec<String> = csv
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .map(String::from)
            .collect();
        let hash = timed[13].clone();
        assert!(
            timed[14..].iter().all(|c| c.parse::<f64>().is_ok()),
            "{csv}"
        );

        // without the stage clock: the same run (same hash), no stage table, empty stage cells
        opts.no_stage_times = true;
        run(&opts).unwrap();
        let md = std::fs::read_to_string(out.join("scene-dam-break-1d-wet-t1.md")).unwrap();
        assert!(md.contains("not measured: --no-stage-times") && !md.contains("momentum"));
        let csv = std::fs::read_to_string(out.join("scene-dam-break-1d-wet-t1.csv")).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let untimed: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
        assert_eq!(header[13], "state_hash");
        assert_eq!(untimed.len(), header.len());
        assert_eq!(untimed[13], hash, "the clock does not change the run");
        assert!(untimed[14..].iter().all(|c| c.is_empty()), "{csv}");
        let _ = std::fs::remove_dir_all(&out);
    }
}
