//! Flood maps through the run loop: the maximum-depth and arrival-time maps of the 1-D
//! dry-bed dam break against Ritter's exact solution (its maximum over time, its front), the
//! 2-D maps of one period of Thacker's oscillation in a paraboloid against the exact
//! solution (maximum depth, speed, depth × speed and surface over time, first wetting and
//! duration wet, with a moving shoreline), and a run stopped
//! twice and resumed ends with the same map bytes as a run never stopped.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock, Weak};

use spate_exact::Ritter;
use spate_raster::Raster;
use spate_worker::{run, Control, Exit, Notice, Outcome, RunSpec, StderrLog};

static SERIAL: Mutex<()> = Mutex::new(());

fn scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/flood-1d.json")
}

fn attempt(dir: &Path, stop_at: Option<u64>, threads: usize) -> Outcome {
    attempt_scene(scene(), dir, stop_at, threads)
}

fn attempt_scene(scene: PathBuf, dir: &Path, stop_at: Option<u64>, threads: usize) -> Outcome {
    let cell: Arc<OnceLock<Weak<Control>>> = Arc::new(OnceLock::new());
    let c2 = Arc::clone(&cell);
    let control = Arc::new(Control::new().on_notice(move |n| {
        if let (Notice::Step { step, .. }, Some(at)) = (n, stop_at) {
            if *step == at {
                if let Some(c) = c2.get().and_then(Weak::upgrade) {
                    c.request_stop(libc::SIGTERM);
                }
            }
        }
    }));
    cell.set(Arc::downgrade(&control)).expect("set once");
    let mut s = RunSpec::new(scene, dir);
    s.stderr = StderrLog::Off;
    s.threads = Some(threads);
    run(s, &control)
}

fn maps(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let d = dir.join("output/flood_maps");
    let mut m = BTreeMap::new();
    for e in std::fs::read_dir(&d).expect("flood_maps folder").flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        m.insert(name, std::fs::read(e.path()).expect("read map"));
    }
    m
}

fn reference() -> &'static (tempfile::TempDir, BTreeMap<String, Vec<u8>>) {
    static R: OnceLock<(tempfile::TempDir, BTreeMap<String, Vec<u8>>)> = OnceLock::new();
    R.get_or_init(|| {
        let tmp = tempfile::tempdir().expect("tempdir");
        let o = attempt(tmp.path(), None, 1);
        assert_eq!(o.exit, Exit::Done, "reference run: {}", o.reason);
        let m = maps(tmp.path());
        (tmp, m)
    })
}

#[test]
fn maximum_depth_and_arrival_match_ritter() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (tmp, files) = reference();
    for stem in [
        "max_depth",
        "max_speed",
        "max_depth_speed",
        "max_surface",
        "arrival_time",
        "duration_wet",
        "time_of_max_depth",
    ] {
        for ext in ["tif", "asc", "png"] {
            assert!(files.contains_key(&format!("{stem}.{ext}")), "{stem}.{ext}");
        }
    }
    let dir = tmp.path().join("output/flood_maps");
    let depth = Raster::read(&dir.join("max_depth.asc")).expect("max depth");
    let arrival = Raster::read(&dir.join("arrival_time.tif")).expect("arrival");
    assert_eq!((depth.ncols, depth.nrows, depth.dx), (100, 1, 20.0));
    let (hl, x0, g, t_end, thr) = (10.0, 1000.0, 9.81, 40.0, 0.01);
    let exact = Ritter::new(g, hl, x0).expect("Ritter");
    // the maximum over time of the exact depth, by brute force over 4001 times
    let exact_max = |x: f64| {
        (0..=4000)
            .map(|k| exact.state(x, t_end * k as f64 / 4000.0).0)
            .fold(0.0_f64, f64::max)
    };
    // exact arrival of depth > thr: (2c − ξ/t)²/(9g) = thr  ⇒  t = ξ / (2c − 3√(g thr))
    let c = (g * hl).sqrt();
    let exact_arrival = |x: f64| (x - x0) / (2.0 * c - 3.0 * (g * thr).sqrt());
    let (mut worst_d, mut worst_a, mut n_a) = (0.0_f64, 0.0_f64, 0);
    let (mut sum_d, mut n_d) = (0.0, 0);
    for col in 0..depth.ncols {
        let (x, _) = depth.centre(col, 0);
        // away from the domain's open ends (rarefaction from x = 0 reaches 200 m at ~20 s)
        if !(300.0..=1500.0).contains(&x) {
            continue;
        }
        let want = exact_max(x);
        let got = depth.get(col, 0).expect("wet cell");
        let e = (got - want).abs() / hl;
        worst_d = worst_d.max(e);
        sum_d += e;
        n_d += 1;
        if x > x0 + 200.0 && x < x0 + 0.8 * 2.0 * c * t_end {
            let ta = arrival.get(col, 0).expect("arrived");
            let want_a = exact_arrival(x);
            worst_a = worst_a.max((ta - want_a).abs() / want_a);
            n_a += 1;
        }
    }
    eprintln!(
        "max depth vs max-over-time Ritter: mean |error|/hl {:.4}, worst {:.4} ({n_d} cells); arrival worst relative error {:.4} ({n_a} cells)",
        sum_d / n_d as f64,
        worst_d,
        worst_a
    );
    assert!(n_d > 50 && n_a >= 15, "{n_d} {n_a}");
    assert!(
        sum_d / (n_d as f64) < 0.02,
        "mean max-depth error {}",
        sum_d / n_d as f64
    );
    assert!(worst_d < 0.08, "worst max-depth error {worst_d}");
    assert!(worst_a < 0.15, "worst arrival error {worst_a}");
    // never-wet cells (beyond the front at 40 s) carry nodata
    let far = depth.cell_at(1990.0, 0.0).expect("cell");
    assert_eq!(depth.get(far.0, far.1), None);
    assert_eq!(arrival.get(far.0, far.1), None);
}

/// One period of Thacker's planar oscillation (170 m particles, maps on a 250 m grid): the
/// maximum-depth map against the exact depth's maximum over 2,000 times of the period, and
/// the arrival map against the exact first wetting (depth > 1 cm) on the cells the moving
/// shoreline floods. Every cell counts where either the map or the exact solution is wet.
/// On the cells wet over 90 % of the period, the maximum speed against ζω (the exact speed
/// is uniform), depth × speed, the maximum surface and the duration wet.
#[test]
fn thacker_maps_match_the_exact_maximum_and_first_wetting() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tempdir");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/flood-2d-thacker.json");
    let o = attempt_scene(scene, tmp.path(), None, 2);
    assert_eq!(o.exit, Exit::Done, "{}", o.reason);
    let dir = tmp.path().join("output/flood_maps");
    let depth = Raster::read(&dir.join("max_depth.tif")).expect("max depth");
    let arrival = Raster::read(&dir.join("arrival_time.asc")).expect("arrival");
    let speed = Raster::read(&dir.join("max_speed.tif")).expect("max speed");
    let hazard = Raster::read(&dir.join("max_depth_speed.tif")).expect("max depth x speed");
    let surface = Raster::read(&dir.join("max_surface.tif")).expect("max surface");
    let duration = Raster::read(&dir.join("duration_wet.tif")).expect("duration wet");
    assert_eq!((depth.ncols, depth.nrows, depth.dx), (40, 40, 250.0));
    let exact = spate_exact::ThackerPlanar::seed_case(9.81).expect("Thacker");
    let (t_end, thr, h0) = (1345.71, 0.01, 10.0);
    let times: Vec<f64> = (0..=2000).map(|k| t_end * k as f64 / 2000.0).collect();
    let (mut sum_d, mut worst_d, mut n_d) = (0.0, 0.0_f64, 0);
    let (mut sum_a, mut n_a, mut wrong_wet) = (0.0, 0, 0);
    // speed, depth × speed, surface and duration on the cells wet over most of the period
    // (away from the shoreline band, where the kernel's reach dominates a 250 m cell)
    let (mut e_speed, mut e_hazard, mut e_surface, mut e_duration, mut n_in) =
        (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64, 0);
    let speed_exact = {
        let u = exact.uniform_velocity(0.0);
        (u[0] * u[0] + u[1] * u[1]).sqrt() // ζω, the same at every time
    };
    for row in 0..depth.nrows {
        for col in 0..depth.ncols {
            let (x, y) = depth.centre(col, row);
            let series: Vec<f64> = times.iter().map(|&t| exact.depth_at(x, y, t)).collect();
            let want = series.iter().cloned().fold(0.0_f64, f64::max);
            let got = depth.get(col, row);
            if want <= thr && got.is_none() {
                continue;
            }
            let e = (got.unwrap_or(0.0) - want).abs() / h0;
            sum_d += e;
            worst_d = worst_d.max(e);
            n_d += 1;
            // first wetting of a cell dry at t = 0 and wet later (the shoreline's sweep)
            let first = times
                .iter()
                .zip(&series)
                .find(|(_, d)| **d > thr)
                .map(|(t, _)| *t);
            let wet_time =
                series.iter().filter(|d| **d > thr).count() as f64 / series.len() as f64 * t_end;
            if want > 0.5 && wet_time > 0.9 * t_end {
                let eta_max = times
                    .iter()
                    .zip(&series)
                    .filter(|(_, d)| **d > thr)
                    .map(|(t, _)| exact.surface_plane(x, y, *t))
                    .fold(f64::MIN, f64::max);
                let rel = |got: Option<f64>, want: f64| (got.unwrap_or(0.0) - want).abs() / want;
                e_speed = e_speed.max(rel(speed.get(col, row), speed_exact));
                e_hazard = e_hazard.max(rel(hazard.get(col, row), speed_exact * want));
                e_surface =
                    e_surface.max((surface.get(col, row).unwrap_or(0.0) - eta_max).abs() / h0);
                e_duration = e_duration.max(rel(duration.get(col, row), wet_time));
                n_in += 1;
            }
            match (first, arrival.get(col, row)) {
                (Some(t_exact), Some(t_map)) if t_exact > 0.0 => {
                    sum_a += (t_map - t_exact).abs() / t_end;
                    n_a += 1;
                }
                (None, Some(_)) => wrong_wet += 1,
                _ => {}
            }
        }
    }
    let (mean_d, mean_a) = (sum_d / n_d as f64, sum_a / n_a as f64);
    eprintln!(
        "Thacker maps: max depth mean |error|/h0 {mean_d:.4}, worst {worst_d:.4} ({n_d} cells); arrival mean |error|/T {mean_a:.4} ({n_a} cells flooded after t = 0); {wrong_wet} cells wet in the map only"
    );
    eprintln!(
        "Thacker maps on {n_in} cells wet over 90 % of the period: worst max speed error {e_speed:.4} (exact ζω = {speed_exact:.4} m/s), max depth × speed {e_hazard:.4}, max surface {e_surface:.4}·h0, duration wet {e_duration:.4}"
    );
    assert!(
        n_d > 500 && n_a > 20 && n_in > 80,
        "{n_d} cells, {n_a} flooded later, {n_in} inside"
    );
    // measured 2026-12-18 on 120 cells: 0.0012, 0.0029, 0.0039·h0, 0.060
    assert!(e_speed < 0.01, "max speed off by {e_speed}");
    assert!(e_hazard < 0.02, "max depth × speed off by {e_hazard}");
    assert!(e_surface < 0.01, "max surface off by {e_surface}·h0");
    assert!(e_duration < 0.1, "duration wet off by {e_duration}");
    // measured 2026-12-18: 0.0023, 0.0194, 0.0404 (54 s), 76 of 1096 cells
    assert!(mean_d < 0.005, "mean max-depth error {mean_d}");
    assert!(worst_d < 0.04, "worst max-depth error {worst_d}");
    assert!(mean_a < 0.06, "mean arrival error {mean_a}");
    assert!(wrong_wet <= 120, "{wrong_wet} cells wet in the map only");
}

#[test]
fn a_stopped_and_resumed_run_writes_the_same_maps() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (_, want) = reference();
    let tmp = tempfile::tempdir().expect("tempdir");
    let first = attempt(tmp.path(), Some(13), 2);
    assert_eq!(first.exit, Exit::Checkpointed, "{}", first.reason);
    let second = attempt(tmp.path(), Some(first.step.expect("step") + 40), 1);
    assert_eq!(second.exit, Exit::Checkpointed, "{}", second.reason);
    let last = attempt(tmp.path(), None, 2);
    assert_eq!(last.exit, Exit::Done, "{}", last.reason);
    let got = maps(tmp.path());
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>()
    );
    for (k, v) in want {
        assert!(
            got.get(k) == Some(v),
            "{k} differs from the uninterrupted run"
        );
    }
}
