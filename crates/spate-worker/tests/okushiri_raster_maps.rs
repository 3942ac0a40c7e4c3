//! The Okushiri benchmark run from its terrain raster through the worker (gauges and flood
//! maps as a user gets them): the gauge series against the measured ones (the bounds of
//! tests/okushiri_2d.rs), and the run-up read from the maximum-surface map at the three
//! points of `OBS_RUNUP.txt`, printed beside the six measured runs and bounded on both sides:
//! each point reached within one cell at 80 % of the measured mean or more, and the map at
//! the point, where wet, at most 125 % of it. A full 22.5 s run (14.5 min on two threads
//! beside other work, 2026-12-24), so it is run by hand:
//!
//! ```sh
//! cargo test --release -p spate-worker --test integration okushiri_raster_maps:: -- --ignored --nocapture
//! ```
//!
//! The output folder is kept (its path is printed) for a look at the maps.

use std::path::{Path, PathBuf};

use spate_exact::rise_time;
use spate_output::read_gauges;
use spate_raster::Raster;
use spate_worker::{run, Control, Exit, RunSpec, StderrLog};

/// Still-water level in the scene's datum (the tank floor at x = 0).
const STILL: f64 = 0.13535;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Rows of numbers: whitespace or commas, `#` comments and lines with text skipped.
fn numeric_rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| l.split('#').next().unwrap_or("").trim().to_string())
        .filter_map(|l| {
            let v: Result<Vec<f64>, _> = l
                .split(|c: char| c == ',' || c.is_whitespace())
                .filter(|s| !s.is_empty())
                .map(str::parse)
                .collect();
            v.ok().filter(|v| !v.is_empty())
        })
        .collect()
}

/// Linear interpolation in a series of `(t, value)` sorted by time.
fn interpolate(series: &[(f64, f64)], t: f64) -> f64 {
    let j = series
        .partition_point(|s| s.0 <= t)
        .clamp(1, series.len() - 1);
    let (a, b) = (series[j - 1], series[j]);
    a.1 + ((t - a.0) / (b.0 - a.0)).clamp(0.0, 1.0) * (b.1 - a.1)
}

/// Largest value up to `until` and its time.
fn peak(series: &[(f64, f64)], until: f64) -> (f64, f64) {
    series
        .iter()
        .filter(|s| s.0 <= until)
        .fold(
            (f64::MIN, 0.0),
            |p, s| if s.1 > p.0 { (s.1, s.0) } else { p },
        )
}

#[test]
#[ignore = "by hand: the full 22.5 s Okushiri run from the raster through the worker (about 15 min on two threads)"]
fn by_hand_okushiri_from_the_raster_gauges_and_runup() {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("okushiri-raster-run");
    let _ = std::fs::remove_dir_all(&out);
    let mut spec = RunSpec::new(repo().join("jobs/okushiri-2d-raster.json"), &out);
    spec.stderr = StderrLog::Off;
    let o = run(spec, &Control::new());
    assert_eq!(o.exit, Exit::Done, "{}", o.reason);
    eprintln!("okushiri-2d-raster: output in {}", out.display());

    // gauges 5/7/9 against the measured series (the bounds of tests/okushiri_2d.rs)
    let data = repo().join("tests/data/okushiri");
    let measured = numeric_rows(&data.join("gauges_ch5_ch7_ch9_m.csv"));
    let gauges = read_gauges(out.join("output/gauges.csv")).expect("gauges.csv");
    let mut failures = Vec::new();
    for (k, name) in ["ch5", "ch7", "ch9"].iter().enumerate() {
        let g = gauges
            .names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("gauge {name} in {:?}", gauges.names));
        let sim = gauges.series(g, |s| s.surface - STILL);
        let meas: Vec<(f64, f64)> = measured.iter().map(|r| (r[0], r[k + 1])).collect();
        let window: Vec<f64> = sim
            .iter()
            .filter(|s| s.0 >= 10.0 && s.0 <= 22.0)
            .map(|s| s.1 - interpolate(&meas, s.0))
            .collect();
        let rms = (window.iter().map(|e| e * e).sum::<f64>() / window.len() as f64).sqrt();
        let (p_sim, t_sim) = peak(&sim, 22.5);
        let (p_meas, t_meas) = peak(&meas, 22.5);
        let rel = (p_sim - p_meas) / p_meas;
        // a run that never rises through the level arrives infinitely late
        let late = rise_time(&sim, 0.5 * p_meas).unwrap_or(f64::INFINITY)
            - rise_time(&meas, 0.5 * p_meas)
                .expect("the measured wave rises through half its peak");
        eprintln!(
            "okushiri-2d-raster {name}: RMS 10–22 s {:.3} cm ({} samples); peak {:.2} cm at {t_sim:.2} s vs measured {:.2} cm at {t_meas:.2} s ({:+.0} %, {:+.2} s); arrival (half the measured peak) {late:+.2} s",
            100.0 * rms,
            window.len(),
            100.0 * p_sim,
            100.0 * p_meas,
            100.0 * rel,
            t_sim - t_meas
        );
        // the bounds of tests/okushiri_2d.rs since 2026-12-24 (Manning 0.01; this run from the
        // raster has the same bottom particles: RMS 0.425 / 0.370 / 0.389 cm, peaks
        // −7 / +1 / −6 % at +0.15 / 0.00 / −0.05 s, 2026-12-24): arrival within 0.3 s, the
        // highest sample within 0.5 s (gauge 5's crest is a plateau)
        if rms >= 0.0045 || rel.abs() >= 0.1 || late.abs() >= 0.3 || (t_sim - t_meas).abs() >= 0.5 {
            failures.push(format!(
                "{name}: RMS {:.3} cm, peak {:+.0} %, {:+.2} s, arrival {late:+.2} s",
                100.0 * rms,
                100.0 * rel,
                t_sim - t_meas
            ));
        }
    }

    // run-up: the maximum surface map at the observed points, over the still level
    let max_surface =
        Raster::read(&out.join("output/flood_maps/max_surface.tif")).expect("max_surface.tif");
    let runup = numeric_rows(&data.join("OBS_RUNUP.txt"));
    assert_eq!(runup.len(), 3, "three run-up points in OBS_RUNUP.txt");
    for r in &runup {
        let (x, y) = (r[0], r[1]);
        let obs = &r[2..];
        let mean = obs.iter().sum::<f64>() / obs.len() as f64;
        let (lo, hi) = obs
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        let (col, row) = max_surface
            .cell_at(x, y)
            .expect("run-up point inside the map");
        // the point and the cells around it within 1.5 cells (the point is approximate)
        let mut best: Option<f64> = None;
        for dr in -1i64..=1 {
            for dc in -1i64..=1 {
                let (c, rr) = (col as i64 + dc, row as i64 + dr);
                if c < 0 || rr < 0 {
                    continue;
                }
                if let Some(v) = max_surface.get(c as usize, rr as usize) {
                    best = Some(best.map_or(v, |b: f64| b.max(v)));
                }
            }
        }
        let at = max_surface.get(col, row).map(|v| v - STILL);
        let near = best.map(|v| v - STILL);
        eprintln!(
            "okushiri-2d-raster run-up at ({x}, {y}): map {} m at the point, {} m within one cell; measured {mean:.4} m (runs {lo}–{hi})",
            at.map_or("dry".into(), |v| format!("{v:.4}")),
            near.map_or("dry".into(), |v| format!("{v:.4}"))
        );
        match near {
            Some(v) if v >= 0.8 * mean => {}
            _ => failures.push(format!(
                "run-up at ({x}, {y}): {} within one cell, below 80 % of the measured {mean:.4} m",
                near.map_or("dry".into(), |v| format!("{v:.4} m"))
            )),
        }
        if let Some(v) = at.filter(|&v| v > 1.25 * mean) {
            failures.push(format!(
                "run-up at ({x}, {y}): {v:.4} m at the point, above 125 % of the measured {mean:.4} m"
            ));
        }
    }
    // With Manning 0.025 (2026-12-18) only the first point was reached (0.0769 m against
    // 0.0896 m). With 0.01, the whole run (2026-12-24, 867 s on two threads): 0.0921 / 0.0606 m
    // at the first two points (+3 / +0 %), the third dry at the point and 0.0533 m within one
    // cell (−4 %) (measured means 0.0896 / 0.0604 / 0.0558 m); the map at t = 18.4 s already
    // held these values.
    assert!(failures.is_empty(), "{}", failures.join("; "));
}
