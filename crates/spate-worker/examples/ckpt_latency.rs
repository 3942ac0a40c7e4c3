//! Checkpoint throughput and signal-to-durable-checkpoint latency of the worker, for 2-D
//! runs of 10⁴, 10⁵ and 10⁶ particles. Prints figures; asserts nothing about time.
//!
//! ```text
//! cargo build --release -p spate-worker --bin spate-worker --example ckpt_latency
//! target/release/examples/ckpt_latency [--sizes 10000,100000,1000000] [--dir /path/on/the/disk/to/test]
//! ```
//!
//! For each size it builds a flat-bed 2-D dam break (a square block of water, 1 m spacing,
//! 10 m deep) and measures:
//!
//! * in process: `CheckpointStore::save` of the full `State<2>` (encode + CRC + write +
//!   fsync + rename + directory fsync) and `load_latest` (read + CRC + decode), in MB/s;
//! * with the real `spate-worker` binary (next to this example's folder, or
//!   `$SPATE_WORKER`): SIGUSR1 sent at a random moment of a running attempt → process exit
//!   (exit 75), split into the rest of the step in progress and the checkpoint write (from
//!   the checkpoint event in `log.jsonl`).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use spate_checkpoint::{CheckpointMeta, CheckpointStore, Expect};

fn scene_json(n_side: usize) -> String {
    let l = n_side as f64;
    serde_json::json!({
        "name": format!("bench-{}", n_side * n_side),
        "description": "checkpoint benchmark: flat-bed 2-D dam break, square block of water",
        "dimension": 2,
        "physics": { "g": 9.81, "rho_w": 1000.0 },
        "numerics": {
            "stabilisation": { "kind": "lax_friedrichs" },
            "muscl": false,
            "newton_raphson": { "tolerance": 0.001, "every_steps": 10, "max_iterations": 50 },
            "time_step": { "variable": true, "max": 1.0, "courant": 0.4 },
            "h_coefficient": 1.2
        },
        "time": { "end": 1.0e6, "output_interval": 1.0e5 },
        "domain": { "min": [-l, -l], "max": [2.0 * l, 2.0 * l] },
        "bed": { "type": "flat", "elevation": 0.0 },
        "fluid": [{
            "type": "block_2d", "origin": [0.0, 0.0], "size": [l, l], "spacing": 1.0,
            "surface": [10.0, 10.0, 10.0, 10.0], "u": [0.0, 0.0, 0.0, 0.0], "v": [0.0, 0.0, 0.0, 0.0]
        }],
        "output": { "csv": false }
    })
    .to_string()
}

fn worker_binary() -> PathBuf {
    if let Some(p) = std::env::var_os("SPATE_WORKER") {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().expect("current_exe");
    exe.parent()
        .and_then(Path::parent)
        .map(|d| d.join("spate-worker"))
        .expect("target dir")
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn events(log: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let sizes: Vec<usize> = arg("--sizes")
        .unwrap_or_else(|| "10000,100000,1000000".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let root = arg("--dir").map(PathBuf::from);
    let tmp = match &root {
        Some(r) => tempfile::tempdir_in(r),
        None => tempfile::tempdir(),
    }
    .expect("temporary directory");
    let worker = worker_binary();
    println!(
        "checkpoint benchmark in {} ({} threads); worker {}",
        tmp.path().display(),
        rayon::current_num_threads(),
        worker.display()
    );
    println!(
        "{:>9} {:>9} {:>10} {:>10} {:>10} {:>9} {:>11} {:>10} {:>10}",
        "particles",
        "MB",
        "save ms",
        "save MB/s",
        "load MB/s",
        "step ms",
        "sig→exit ms",
        "of which",
        "max ms"
    );
    println!(
        "{:>9} {:>9} {:>10} {:>10} {:>10} {:>9} {:>11} {:>10} {:>10}",
        "", "", "", "", "", "", "(median)", "ckpt ms", ""
    );
    for &n in &sizes {
        let side = (n as f64).sqrt().round() as usize;
        let dir = tmp.path().join(format!("n{n}"));
        std::fs::create_dir_all(&dir).expect("mkdir");
        let scene_path = dir.join("scene.json");
        std::fs::write(&scene_path, scene_json(side)).expect("write scene");
        let scene = spate_scene::Scene::from_path(&scene_path).expect("scene");
        let hash = spate_scene::scene_hash(&scene, &dir).expect("hash");
        let run = match scene.build(&dir).expect("build") {
            spate_scene::Simulation::D2(r) => r,
            spate_scene::Simulation::D1(_) => unreachable!("2-D scene"),
        };
        let tag = run.solver.model().tag(2);
        let particles = run.state.fluid.len();

        // in-process save / load
        let store = CheckpointStore::new(dir.join("inproc"), 2);
        let meta = CheckpointMeta {
            solver_version: spate_worker::SOLVER_VERSION.into(),
            scene_hash: hash,
            model_tag: tag.clone(),
            step: 0,
            time: 0.0,
        };
        let (mut saves, mut loads, mut bytes) = (Vec::new(), Vec::new(), 0);
        for rep in 0..3u64 {
            let meta = CheckpointMeta {
                step: rep,
                ..meta.clone()
            };
            let t = Instant::now();
            let saved = store.save(&meta, &run.state).expect("save");
            saves.push(t.elapsed().as_secs_f64());
            bytes = saved.bytes;
            let t = Instant::now();
            let loaded = store
                .load_latest::<spate_sph::State<2>>(&Expect::new(hash, tag.clone()))
                .expect("load")
                .expect("a checkpoint");
            loads.push(t.elapsed().as_secs_f64());
            assert!(loaded.value == run.state, "round trip");
        }
        drop(run);
        let mb = bytes as f64 / 1e6;
        let save = median(&mut saves);
        let load = median(&mut loads);

        // the real worker: SIGUSR1 at a random moment → exit
        let reps = if n >= 1_000_000 { 3 } else { 5 };
        let (mut lat, mut ck, mut steps) = (Vec::new(), Vec::new(), Vec::new());
        for rep in 0..reps {
            let rdir = dir.join(format!("worker{rep}"));
            let mut child = Command::new(&worker)
                .arg("--scene")
                .arg(&scene_path)
                .arg("--dir")
                .arg(&rdir)
                .args(["-q", "--progress-every", "1s"])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("spawn spate-worker");
            let log = rdir.join("log.jsonl");
            // wait for the first progress event (the run is stepping), then a random delay
            let t0 = Instant::now();
            while !events(&log).iter().any(|e| e["event"] == "progress") {
                assert!(
                    t0.elapsed() < Duration::from_secs(600),
                    "worker never progressed"
                );
                assert!(
                    child.try_wait().expect("try_wait").is_none(),
                    "worker ended early"
                );
                std::thread::sleep(Duration::from_millis(20));
            }
            let ev = events(&log);
            let sps = ev
                .iter()
                .rev()
                .find(|e| e["event"] == "progress")
                .and_then(|e| e["steps_per_s"].as_f64())
                .unwrap_or(f64::NAN);
            let step_s = 1.0 / sps;
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.subsec_nanos())
                .unwrap_or(0);
            let frac = (nanos % 1000) as f64 / 1000.0;
            std::thread::sleep(Duration::from_secs_f64((step_s * (1.0 + frac)).min(5.0)));
            let t = Instant::now();
            // SAFETY: kill(2) on our child.
            unsafe {
                libc::kill(child.id() as libc::pid_t, libc::SIGUSR1);
            }
            let st = child.wait().expect("wait");
            let latency = t.elapsed().as_secs_f64();
            assert_eq!(st.code(), Some(75), "worker exit");
            let write = events(&log)
                .iter()
                .rev()
                .find(|e| e["event"] == "checkpoint" && e["reason"] == "signal")
                .and_then(|e| e["seconds"].as_f64())
                .unwrap_or(f64::NAN);
            lat.push(latency);
            ck.push(write);
            steps.push(step_s);
            let _ = std::fs::remove_dir_all(&rdir);
        }
        let max = lat.iter().cloned().fold(0.0, f64::max);
        println!(
            "{:>9} {:>9.1} {:>10.1} {:>10.0} {:>10.0} {:>9.1} {:>11.1} {:>10.1} {:>10.1}",
            particles,
            mb,
            save * 1e3,
            mb / save,
            mb / load,
            median(&mut steps) * 1e3,
            median(&mut lat) * 1e3,
            median(&mut ck) * 1e3,
            max * 1e3
        );
    }
}
