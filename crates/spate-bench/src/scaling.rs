//! `spate-bench scaling`: throughput of a 2-D dam break against particle count and threads.
//!
//! The scene is built in code: a square block of still water 10 m deep on the lower-left
//! part of a flat, frictionless box, dry elsewhere, Lax–Friedrichs with MUSCL and the
//! Newton–Raphson depth solve on every step (as the Fortran reference figure of issue 5).
//! The block is always 1000 m × 1000 m; only the spacing changes (10 m, 3.16 m, 1 m for
//! about 10⁴, 10⁵, 10⁶ particles), so every configuration covers the same motion measured
//! in steps. Each configuration is built and run inside its own rayon pool of 1 or 2
//! threads for a fixed number of steps after one untimed warm-up step; only the steps are
//! timed.
//!
//! The timed steps run through [`spate_sph::Solver::step_observed`] with a
//! [`StageClock`], which gives the time per stage (time step, neighbours, momentum,
//! integrate, density, gradients, checks; bed with a bed). Writing one CSV frame with
//! [`spate_output::FrameWriter`] is timed separately (assembling the
//! [`spate_output::Frame`] from the state, then the write with its fsyncs) and shown as the
//! "output" column of the same table.

use crate::cpu::{Elapsed, Stopwatch};
use crate::report::{sci, write_csv, write_text, Table};
use crate::stages::{self, StageClock};
use anyhow::Context;
use spate_output::{Frame, FrameWriter};
use spate_scene::{Run, Scene, Simulation};
use std::path::{Path, PathBuf};

/// Options of the `scaling` subcommand.
pub struct Options {
    /// Skip the 10⁶-particle configuration.
    pub quick: bool,
    /// Output folder.
    pub out: PathBuf,
    /// Timed steps at 10⁴ and 10⁵ particles.
    pub steps: u64,
    /// Timed steps at 10⁶ particles.
    pub big_steps: u64,
    /// Close the water in a walled channel (virtual boundary particles).
    pub walls: bool,
}

/// Side of the water block (m).
const BLOCK: f64 = 1000.0;

/// The closed channel `[0, 3·BLOCK] × [0, BLOCK]` around the water: four wall segments
/// (virtual particles at half the fluid spacing, corner markers), inward normals.
fn channel_walls(spacing: f64) -> serde_json::Value {
    let (x1, y1) = (3.0 * BLOCK, BLOCK);
    let seg = |a: [f64; 2], b: [f64; 2], n: [f64; 2]| {
        serde_json::json!({
            "type": "segment", "start": a, "end": b, "normal": n,
            "spacing": 0.5 * spacing, "markers": [true, true]
        })
    };
    serde_json::json!([
        seg([0.0, 0.0], [x1, 0.0], [0.0, 1.0]),
        seg([x1, 0.0], [x1, y1], [-1.0, 0.0]),
        seg([x1, y1], [0.0, y1], [0.0, -1.0]),
        seg([0.0, y1], [0.0, 0.0], [1.0, 0.0]),
    ])
}

/// The dam-break scene with the given particle spacing: open (the water spreads in all
/// directions over a dry bed) or, with `walls`, in a closed channel `3·BLOCK` long and
/// `BLOCK` wide whose first third is full.
fn scene(spacing: f64, walls: bool) -> anyhow::Result<Scene> {
    let (domain_min, domain_max) = if walls {
        ([0.0, 0.0], [3.0 * BLOCK, BLOCK])
    } else {
        ([-0.5 * BLOCK, -0.5 * BLOCK], [3.0 * BLOCK, 1.5 * BLOCK])
    };
    let mut json = serde_json::json!({
        "name": "scaling-dam-break-2d",
        "description": "2-D dam break on a flat dry bed (spate-bench scaling)",
        "dimension": 2,
        "physics": { "g": 9.81, "rho_w": 1000.0 },
        "numerics": {
            "stabilisation": { "kind": "lax_friedrichs" },
            "muscl": true,
            "newton_raphson": { "tolerance": 0.001, "every_steps": 1, "max_iterations": 50 },
            "time_step": { "variable": true, "max": 10.0, "courant": 0.4 },
            "h_coefficient": 1.2
        },
        "time": { "end": 1.0e6, "output_interval": 1.0e5 },
        "domain": { "min": domain_min, "max": domain_max },
        "bed": { "type": "flat", "elevation": 0.0 },
        "fluid": [{
            "type": "block_2d", "origin": [0.0, 0.0], "size": [BLOCK, BLOCK], "spacing": spacing,
            "surface": [10.0, 10.0, 10.0, 10.0],
            "u": [0.0, 0.0, 0.0, 0.0],
            "v": [0.0, 0.0, 0.0, 0.0]
        }]
    });
    if walls {
        json["walls"] = channel_walls(spacing);
    }
    Ok(Scene::from_json(
        &json.to_string(),
        Path::new("<scaling scene>"),
    )?)
}

/// One measured configuration.
struct Measured {
    target: &'static str,
    spacing: f64,
    particles: usize,
    threads: usize,
    steps: u64,
    particle_steps: u64,
    /// Particle-steps and time of the first `first_steps` timed steps (like for like across N).
    first: (u64, Elapsed),
    build_s: f64,
    time: Elapsed,
    frame_build_s: f64,
    frame_write_s: f64,
    frame_bytes: u64,
    /// Per-stage times of the timed steps.
    stages: StageClock,
}

impl Measured {
    fn rate(&self) -> f64 {
        self.particle_steps as f64 / self.time.wall
    }
    fn rate_cpu(&self) -> f64 {
        self.particle_steps as f64 / self.time.cpu
    }
    fn rate_first_cpu(&self) -> f64 {
        self.first.0 as f64 / self.first.1.cpu
    }
}

/// The frame the `spate run` CSV output writes for a 2-D state.
fn frame_of(run: &Run<2>, rho_w: f64) -> Frame {
    let f = &run.state.fluid;
    let col = |g: &dyn Fn(usize) -> f64| (0..f.len()).map(g).collect::<Vec<f64>>();
    Frame::new(2, run.state.time)
        .with("x", col(&|i| f.x[i][0]))
        .with("y", col(&|i| f.x[i][1]))
        .with("u", col(&|i| f.v[i][0]))
        .with("v", col(&|i| f.v[i][1]))
        .with("depth", col(&|i| f.rho[i] / rho_w))
        .with("h", col(&|i| f.h[i]))
        .with("mass", col(&|i| f.mass[i]))
        .with(
            "elevation",
            // a flat bed carries no per-particle bed column
            col(&|i| f.bed.get(i).copied().unwrap_or(run.state.flat_elevation)),
        )
}

fn measure(
    target: &'static str,
    spacing: f64,
    threads: usize,
    steps: u64,
    first_steps: u64,
    walls: bool,
    scratch: &Path,
) -> anyhow::Result<Measured> {
    let sc = scene(spacing, walls)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| {
        let built = Stopwatch::start();
        let Simulation::D2(mut run) = sc.build(Path::new("."))? else {
            anyhow::bail!("the scaling scene is 2-D");
        };
        let build_s = built.elapsed().wall;
        let particles = run.state.fluid.len();
        // one untimed warm-up step (first neighbour lists, caches, page faults)
        run.solver.step(&mut run.state).context("warm-up step")?;
        let mut particle_steps = 0u64;
        let mut first = (0u64, Elapsed::default());
        let mut stages = StageClock::default();
        let clock = Stopwatch::start();
        for k in 0..steps {
            particle_steps += run.state.fluid.len() as u64;
            run.solver
                .step_observed(&mut run.state, &mut stages)
                .with_context(|| format!("step {}", run.state.step))?;
            if k + 1 == first_steps.min(steps) {
                first = (particle_steps, clock.elapsed());
            }
        }
        let time = clock.elapsed();
        // one CSV frame
        let (frame_build_s, frame_write_s, frame_bytes) = {
            let dir = scratch.join(format!("frame-{target}-{threads}"));
            let t = Stopwatch::start();
            let frame = frame_of(&run, sc.physics.rho_w);
            let frame_build_s = t.elapsed().wall;
            let mut w = FrameWriter::open(&dir, 0)?;
            let t = Stopwatch::start();
            let entry = w.write(&frame)?;
            let frame_write_s = t.elapsed().wall;
            let bytes = std::fs::metadata(dir.join(&entry.path)).map_or(0, |m| m.len());
            drop(w);
            let _ = std::fs::remove_dir_all(&dir);
            (frame_build_s, frame_write_s, bytes)
        };
        Ok(Measured {
            target,
            spacing,
            particles,
            threads,
            steps,
            particle_steps,
            first,
            build_s,
            time,
            frame_build_s,
            frame_write_s,
            frame_bytes,
            stages,
        })
    })
}

/// Run the scaling benchmark and write its files.
pub fn run(opts: &Options) -> anyhow::Result<()> {
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("cannot create {}", opts.out.display()))?;
    let mut configs: Vec<(&'static str, f64, u64)> = vec![
        ("1e4", BLOCK / 100.0, opts.steps),
        ("1e5", BLOCK / 316.0, opts.steps),
    ];
    if !opts.quick {
        configs.push(("1e6", BLOCK / 1000.0, opts.big_steps));
    }
    let stem = if opts.walls {
        "scaling-walls"
    } else {
        "scaling"
    };
    let setting = if opts.walls {
        "in a closed channel (walls)"
    } else {
        "open, no walls"
    };
    println!(
        "scaling benchmark: 2-D dam break on a flat dry bed, {BLOCK} m square block 10 m deep, \
         {setting}, LF + MUSCL, NR every step; one untimed warm-up step, then the timed steps"
    );
    let mut results: Vec<Measured> = Vec::new();
    for &(target, spacing, steps) in &configs {
        for threads in [1usize, 2] {
            eprint!("  {target} particles (spacing {spacing:.3} m), {threads} thread(s), {steps} steps ... ");
            let m = measure(
                target,
                spacing,
                threads,
                steps,
                opts.big_steps,
                opts.walls,
                &opts.out,
            )?;
            eprintln!("{:.2} s, {} particle-steps/s", m.time.wall, sci(m.rate()));
            results.push(m);
        }
    }

    let header = [
        "target",
        "particles",
        "threads",
        "steps",
        "wall s",
        "CPU s",
        "p-steps/s",
        "p-steps/CPU-s",
        "ns per p-step",
        "first-steps p-steps/CPU-s",
        "speed-up",
        "cores used",
        "build s",
    ];
    let mut table = Table::new(&header);
    let mut rows_csv = Vec::new();
    for m in &results {
        let one = results
            .iter()
            .find(|o| o.target == m.target && o.threads == 1)
            .map_or(f64::NAN, Measured::rate);
        let speedup = m.rate() / one;
        table.push(vec![
            m.target.to_string(),
            m.particles.to_string(),
            m.threads.to_string(),
            m.steps.to_string(),
            format!("{:.3}", m.time.wall),
            format!("{:.3}", m.time.cpu),
            sci(m.rate()),
            sci(m.rate_cpu()),
            format!("{:.0}", 1e9 / m.rate()),
            sci(m.rate_first_cpu()),
            format!("{speedup:.2}"),
            format!("{:.2}", m.time.cpu / m.time.wall),
            format!("{:.2}", m.build_s),
        ]);
        rows_csv.push(vec![
            m.target.to_string(),
            format!("{}", m.spacing),
            m.particles.to_string(),
            m.threads.to_string(),
            m.steps.to_string(),
            m.particle_steps.to_string(),
            format!("{:.6}", m.time.wall),
            format!("{:.6}", m.time.cpu),
            format!("{:.6e}", m.rate()),
            format!("{:.6e}", m.rate_cpu()),
            format!("{speedup:.4}"),
            format!("{:.6}", m.build_s),
            m.first.0.to_string(),
            format!("{:.6}", m.first.1.wall),
            format!("{:.6}", m.first.1.cpu),
            format!("{:.6}", m.frame_write_s),
        ]);
        if let Some(r) = rows_csv.last_mut() {
            r.extend(stages::csv_cells(&m.stages));
        }
    }
    let (stage_table, cores_table) = stage_tables(&results);
    let mut frames = Table::new(&[
        "target",
        "particles",
        "frame assembly s",
        "CSV write s",
        "MB",
        "MB/s",
        "write / one step (1 thread)",
    ]);
    for m in results.iter().filter(|m| m.threads == 1) {
        let step_s = m.time.wall / m.steps as f64;
        let mb = m.frame_bytes as f64 / 1e6;
        frames.push(vec![
            m.target.to_string(),
            m.particles.to_string(),
            format!("{:.4}", m.frame_build_s),
            format!("{:.4}", m.frame_write_s),
            format!("{mb:.1}"),
            format!("{:.0}", mb / m.frame_write_s),
            format!("{:.2}", m.frame_write_s / step_s),
        ]);
    }
    println!();
    print!("{}", table.to_text());
    println!();
    println!("Time per stage over the timed steps, s (% of the step); output = one CSV frame write, s (% of one step):");
    print!("{}", stage_table.to_text());
    println!();
    println!("Cores used per stage (process CPU s / wall s of the stage):");
    print!("{}", cores_table.to_text());
    println!();
    println!("Writing one CSV frame (x,y,u,v,depth,h,mass,elevation; round-trip floats; atomic + fsync):");
    print!("{}", frames.to_text());
    println!();
    let notes = &format!("first-steps p-steps/CPU-s: the rate over the first {} timed steps only, the same steps for every size.\n{}", opts.big_steps, "cores used = CPU s / wall s of the timed steps: below the thread count when other work shares the CPUs.\n\
                 Stages: from Solver::step_observed with an Instant-based observer (spate-bench src/stages.rs); neighbours = every list check and build, \
                 also those inside the depth solve; density excludes them.\n\
                 Reference (issue 5): SWE-SPHysics Fortran, Parma dam break without splitting, 8.8e4 particle-steps per \
                 CPU-second (walls and NR every step); aim 2× that per core (1.76e5).\n");
    print!("{notes}");

    write_csv(
        &opts.out.join(format!("{stem}.csv")),
        &[
            "target",
            "spacing_m",
            "particles",
            "threads",
            "steps",
            "particle_steps",
            "wall_s",
            "cpu_s",
            "particle_steps_per_s",
            "particle_steps_per_cpu_s",
            "speedup_vs_1_thread",
            "build_s",
            "first_particle_steps",
            "first_wall_s",
            "first_cpu_s",
            "frame_write_s",
        ]
        .into_iter()
        .map(String::from)
        .chain(stages::csv_header())
        .collect::<Vec<_>>()
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>(),
        &rows_csv,
    )?;
    let md = format!(
        "Scaling: 2-D dam break, flat dry bed, {setting}, LF + MUSCL, NR every step\n\n{}\nTime per stage over the timed steps, s (% of the step); output = one CSV frame write, s (% of one step):\n\n{}\nCores used per stage (CPU s / wall s):\n\n{}\nOne CSV frame:\n\n{}\n{}",
        table.to_markdown(),
        stage_table.to_markdown(),
        cores_table.to_markdown(),
        frames.to_markdown(),
        notes
    );
    write_text(&opts.out.join(format!("{stem}.md")), &md)?;
    println!(
        "wrote {} and {}",
        opts.out.join(format!("{stem}.csv")).display(),
        opts.out.join(format!("{stem}.md")).display()
    );
    Ok(())
}

/// The per-stage table (seconds and % of the step, output column last) and the cores-used
/// table, one row per configuration.
fn stage_tables(results: &[Measured]) -> (Table, Table) {
    let cols = stages::columns(results.iter().map(|m| &m.stages));
    let mut head: Vec<String> = vec!["target".into(), "particles".into(), "threads".into()];
    head.push("step s".into());
    head.extend(cols.iter().map(|s| s.name().to_string()));
    head.push("output (1 frame)".into());
    let head_ref: Vec<&str> = head.iter().map(String::as_str).collect();
    let mut t = Table::new(&head_ref);
    let mut head2: Vec<String> = vec!["target".into(), "particles".into(), "threads".into()];
    head2.push("step".into());
    head2.extend(cols.iter().map(|s| s.name().to_string()));
    let head2_ref: Vec<&str> = head2.iter().map(String::as_str).collect();
    let mut c = Table::new(&head2_ref);
    for m in results {
        let total = m.stages.total_wall();
        let mut row = vec![
            m.target.to_string(),
            m.particles.to_string(),
            m.threads.to_string(),
            format!("{total:.3}"),
        ];
        row.extend(
            cols.iter()
                .map(|s| stages::cell(m.stages.wall[s.index()], total)),
        );
        let one_step = total / m.steps.max(1) as f64;
        row.push(stages::cell(m.frame_write_s, one_step));
        t.push(row);
        let cores = |w: f64, cpu: f64| {
            if w > 0.0 {
                format!("{:.2}", cpu / w)
            } else {
                "-".into()
            }
        };
        let mut row = vec![
            m.target.to_string(),
            m.particles.to_string(),
            m.threads.to_string(),
            cores(total, m.stages.total_cpu()),
        ];
        row.extend(
            cols.iter()
                .map(|s| cores(m.stages.wall[s.index()], m.stages.cpu[s.index()])),
        );
        c.push(row);
    }
    (t, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_scene_has_about_ten_thousand_particles_at_10_m() {
        let s = scene(10.0, false).unwrap();
        let Simulation::D2(run) = s.build(Path::new(".")).unwrap() else {
            panic!("2-D scene");
        };
        assert_eq!(run.state.fluid.len(), 101 * 101);
        assert!(run.state.bottom.is_none(), "flat bed: no bed code");
        let f = frame_of(&run, s.physics.rho_w);
        assert_eq!(f.len(), run.state.fluid.len());
        assert!(f.validate().is_ok());
        let w = scene(10.0, true).unwrap();
        assert_eq!(w.walls.len(), 4);
        assert!(matches!(
            w.build(Path::new(".")).unwrap(),
            Simulation::D2(_)
        ));
    }
}
