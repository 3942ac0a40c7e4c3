//! The per-scene outputs wired into the run loop: a small 2-D scene with every output on
//! (`tests/scenes/outputs-2d.json`) runs through the library; the VTU/PVD series, the Surfer
//! grids, the PART/DT files, the gauge CSV and the PNG plots are checked, and a run stopped
//! twice (as by SIGTERM: checkpoint, exit 75) and resumed must end with exactly the files and
//! bytes of the run never stopped.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock, Weak};

use spate_output::{read_dsaa, read_gauges, read_index, read_pvd, DRY_VALUE};
use spate_worker::{run, Control, Exit, Notice, Outcome, RunSpec, StderrLog};

/// The runs of this file share the process: one at a time keeps them fast and quiet.
static SERIAL: Mutex<()> = Mutex::new(());

fn scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/outputs-2d.json")
}

fn spec(dir: &Path) -> RunSpec {
    let mut s = RunSpec::new(scene(), dir);
    s.stderr = StderrLog::Off;
    s.threads = Some(1);
    s
}

/// Runs one attempt; `stop_at` = stop (as SIGTERM would) after the step with this number.
fn attempt(dir: &Path, stop_at: Option<u64>) -> Outcome {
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
    run(spec(dir), &control)
}

fn append(path: &Path, text: &str) {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .expect("open for append");
    f.write_all(text.as_bytes()).expect("append");
}

/// Every file under `dir/output` (relative path → bytes).
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(d).expect("read output dir").flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).expect("prefix").display().to_string();
                out.insert(rel, std::fs::read(&p).expect("read output file"));
            }
        }
    }
    let root = dir.join("output");
    let mut m = BTreeMap::new();
    walk(&root, &root, &mut m);
    m
}

/// The uninterrupted run (once per process).
fn reference() -> &'static (tempfile::TempDir, BTreeMap<String, Vec<u8>>) {
    static R: OnceLock<(tempfile::TempDir, BTreeMap<String, Vec<u8>>)> = OnceLock::new();
    R.get_or_init(|| {
        let tmp = tempfile::tempdir().expect("tempdir");
        let o = attempt(tmp.path(), None);
        assert_eq!(o.exit, Exit::Done, "reference run: {}", o.reason);
        let f = files(tmp.path());
        (tmp, f)
    })
}

#[test]
fn every_output_is_written_and_readable() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (tmp, f) = reference();
    let out = tmp.path().join("output");
    let index = read_index(&out).expect("frames.csv");
    let n = index.len();
    assert_eq!(n, 5, "frames at 0, 0.05, …, 0.2 s");

    // ParaView: n VTU files listed in the PVD in order, plus the bottom particles.
    let pvd = read_pvd(out.join("fluid.pvd")).expect("fluid.pvd");
    assert_eq!(pvd.len(), n);
    for (k, ((t, file), e)) in pvd.iter().zip(&index).enumerate() {
        assert_eq!(file, &format!("fluid_{k:06}.vtu"));
        assert_eq!(*t, e.time, "PVD time of frame {k}");
        let text = String::from_utf8_lossy(&f[file.as_str()]).to_string();
        assert!(text.contains("<VTKFile") && text.contains("UnstructuredGrid"));
    }
    assert!(
        f.contains_key("bottom.vtu"),
        "bottom particles written once"
    );
    assert_eq!(f.keys().filter(|k| k.ends_with(".vtu")).count(), n + 1);

    // Surfer grids: GRD_d/u/v0001..n, wet nodes near 0.1 m, -9999 where dry.
    for k in 1..=n {
        for kind in ['d', 'u', 'v'] {
            let name = format!("GRD_{kind}{k:04}");
            let g = read_dsaa(out.join(&name)).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(
                (g.nx, g.ny),
                (25, 20),
                "{name}: cells of 0.1 m over 2.5 m x 2 m"
            );
            assert!(g.values.contains(&DRY_VALUE), "{name} has dry nodes");
            assert!(
                g.values.iter().any(|&v| v != DRY_VALUE),
                "{name} has wet nodes"
            );
            if kind == 'd' {
                // node (0.55, 0.55) is inside the still block
                let d = g.get(10, 10);
                assert!((d - 0.1).abs() < 1e-3, "{name}: depth {d} at (0.55, 0.55)");
                // node (1.95, 1.45) is far from the water
                assert_eq!(g.get(24, 19), DRY_VALUE, "{name}: far corner dry");
            }
        }
    }
    assert_eq!(f.keys().filter(|k| k.starts_with("GRD_")).count(), 3 * n);

    // SWE-SPHysics: PART_0001..n and one DT line each.
    assert_eq!(f.keys().filter(|k| k.starts_with("PART_")).count(), n);
    for k in 1..=n {
        assert!(f.contains_key(&format!("PART_{k:04}")), "PART_{k:04}");
    }
    let dt = String::from_utf8_lossy(&f["DT"]).to_string();
    let dt_rows: Vec<&str> = dt.lines().collect();
    assert_eq!(dt_rows.len(), n);
    for (row, e) in dt_rows.iter().zip(&index) {
        let t: f64 = row
            .split_whitespace()
            .next()
            .unwrap_or("")
            .parse()
            .expect("DT t");
        assert_eq!(t, e.time);
    }

    // Gauges: a row at exactly t_k = k·0.02 s for every t_k up to the end (0.2 s), nothing
    // else; the steps are not cut at those times, so the rows are interpolated between the
    // steps around them, except at frame times (0, 0.1, 0.2 s), where a step ends exactly.
    let gs = read_gauges(out.join("gauges.csv")).expect("gauges.csv");
    assert_eq!(gs.names, ["centre", "edge", "dry"]);
    let interval = 0.02;
    let want_t: Vec<f64> = (0..=10u32).map(|k| k as f64 * interval).collect();
    assert_eq!(gs.times, want_t, "gauge rows at k·0.02 s exactly");
    // At a frame time the row is the Shepard sum over that frame's particles.
    let points = [[0.5, 0.5], [1.0, 0.5], [1.8, 1.3]];
    let mut checked = 0;
    for e in &index {
        let Some(row) = gs.times.iter().position(|&t| t == e.time) else {
            continue;
        };
        let fr = spate_output::read_frame(out.join(&e.path)).expect("frame");
        let col = |c: &str| fr.column(c).expect("column").to_vec();
        let (x, y, h, m, d, u) = (
            col("x"),
            col("y"),
            col("h"),
            col("mass"),
            col("depth"),
            col("u"),
        );
        for (g, p) in points.iter().enumerate() {
            let (mut s0, mut sd, mut su) = (0.0, 0.0, 0.0);
            for i in 0..x.len() {
                let r = ((x[i] - p[0]).powi(2) + (y[i] - p[1]).powi(2)).sqrt();
                if r < 2.0 * h[i] && d[i] > 0.0 {
                    let vw = m[i] / (d[i] * 1000.0) * spate_sph::kernel::w::<2>(r, h[i]);
                    s0 += vw;
                    sd += vw * d[i];
                    su += vw * u[i];
                }
            }
            let s = gs.samples[row][g];
            if s0 > 0.0 {
                assert!(
                    (s.depth - sd / s0).abs() <= 1e-12 && (s.u - su / s0).abs() <= 1e-12,
                    "gauge {g} at frame time {}: {s:?} vs depth {} u {}",
                    e.time,
                    sd / s0,
                    su / s0
                );
            } else {
                assert_eq!(s.depth, 0.0);
            }
        }
        checked += 1;
    }
    assert_eq!(checked, 3, "frames at 0, 0.1 and 0.2 s are gauge times");
    for (row, s) in gs.samples.iter().enumerate() {
        let c = s[0];
        assert!(
            (c.depth - 0.1).abs() <= 1e-3,
            "still-water gauge reads {} m at t = {} (row {row})",
            c.depth,
            gs.times[row]
        );
        assert!((c.surface - 0.1).abs() <= 1e-3);
        let d = s[2];
        assert_eq!((d.depth, d.u, d.v), (0.0, 0.0, 0.0), "dry gauge");
        assert!(
            (d.surface - 0.02).abs() < 1e-9,
            "dry gauge surface = bed {}",
            d.surface
        );
    }
    assert!(f.contains_key("gauges_positions.csv"));

    // Plots: one depth map per frame and the gauge plot, all decoded. The maps share one
    // colour scale (0 to 0.1 m, the initial depth): the colour bar is the same picture in
    // every frame; at t = 0 the still block is the top colour (yellow) and the rest of the
    // picture has none of it; later frames show the spreading water in lower colours.
    let maps: Vec<Img> = (0..n)
        .map(|k| {
            let name = format!("plots/depth_{k:06}.png");
            Img::decode(f.get(&name).unwrap_or_else(|| panic!("{name} missing")))
        })
        .collect();
    let bar_x = maps[0].w - 150;
    let bar = |m: &Img| -> Vec<[u8; 3]> {
        (50..m.h)
            .flat_map(|y| (bar_x..m.w).map(move |x| (x, y)))
            .map(|(x, y)| m.at(x, y))
            .collect()
    };
    for (k, m) in maps.iter().enumerate() {
        assert!(bar(m) == bar(&maps[0]), "frame {k}: a different colour bar");
    }
    let yellow = [253, 231, 37];
    let rows = 60..maps[0].h - 60;
    let top0 = maps[0].count(0..bar_x, rows.clone(), yellow, 12);
    assert!(top0 > 5000, "t = 0: {top0} px of 0.1 m water");
    let top_last = maps[n - 1].count(0..bar_x, rows.clone(), yellow, 12);
    assert!(
        top_last < top0 / 2,
        "the spread water is shallower: {top_last} vs {top0} px at the top colour"
    );
    let g = Img::decode(&f["plots/gauges.png"]);
    assert!(
        g.count(0..g.w, 0..g.h, [31, 119, 180], 2) > 1000,
        "gauge lines"
    );
    assert_eq!(f.keys().filter(|k| k.ends_with(".png")).count(), n + 1);
}

#[test]
fn a_stopped_and_resumed_run_ends_with_the_same_files() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (_, want) = reference();
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    // Stop twice (a step between gauge times, then one right after a frame), then finish.
    let first = attempt(dir, Some(7));
    assert_eq!(first.exit, Exit::Checkpointed, "{}", first.reason);
    assert_eq!(first.exit.code(), 75);
    let frames_then = first.frames;
    let second = attempt(dir, Some(first.step.expect("step") + 9));
    assert_eq!(second.exit, Exit::Checkpointed, "{}", second.reason);
    assert!(
        second.frames > frames_then,
        "the second attempt wrote frames"
    );
    // What a crashed attempt would leave past the checkpoint: a gauge row and a DT line.
    let out = dir.join("output");
    let t_ckpt = second.time.expect("time");
    let mut row = format!("{}", t_ckpt + 1e-6);
    for _ in 0..12 {
        row.push_str(",1.0");
    }
    append(&out.join("gauges.csv"), &format!("{row}\n"));
    append(&out.join("DT"), &format!("{} 0.001\n", t_ckpt + 1e-6));
    let last = attempt(dir, None);
    assert_eq!(last.exit, Exit::Done, "{}", last.reason);
    let got = files(dir);
    let names = |m: &BTreeMap<String, Vec<u8>>| m.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&got), names(want), "same output files");
    // Plots included: drawn from the same bits, they are the same bytes.
    for (k, v) in want.iter() {
        assert!(
            got.get(k) == Some(v),
            "{k} differs from the uninterrupted run"
        );
    }
    let rows =
        |m: &BTreeMap<String, Vec<u8>>| String::from_utf8_lossy(&m["gauges.csv"]).lines().count();
    assert_eq!(
        rows(&got),
        rows(want),
        "gauge rows: none missing or doubled"
    );
}

#[test]
fn a_1d_dam_break_gets_profile_plots_and_gauges() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tempdir");
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/wet-1d.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(src).expect("read wet-1d")).expect("json");
    v["time"]["end"] = serde_json::json!(10.05);
    v["output"] = serde_json::json!({
        "plots": true,
        "swe_sphysics": true,
        "gauges": [
            { "name": "upstream", "at": [500.0] },
            { "name": "dam", "at": [1000.0] }
        ],
        "gauge_interval": 1.0
    });
    let scene = tmp.path().join("wet-1d-plots.json");
    std::fs::write(&scene, v.to_string()).expect("write scene");
    let dir = tmp.path().join("run");
    let mut s = RunSpec::new(&scene, &dir);
    s.stderr = StderrLog::Off;
    let o = run(s, &Control::new());
    assert_eq!(o.exit, Exit::Done, "{}", o.reason);
    let f = files(&dir);
    for k in 0..3 {
        let name = format!("plots/profile_{k:06}.png");
        assert!(
            f.get(&name).is_some_and(|p| p.starts_with(b"\x89PNG")),
            "{name} missing"
        );
    }
    assert!(f.contains_key("plots/gauges.png"));
    // The profile at 5 s: SPH surface dots (blue) in the upper panel, velocity dots (red)
    // in the lower, and Stoker's solution (black lines) on top of both.
    let img = Img::decode(&f["plots/profile_000001.png"]);
    let (top, bottom) = (0..img.h / 2, img.h / 2..img.h);
    assert!(img.count(0..img.w, top.clone(), [31, 119, 180], 2) > 1000);
    assert!(img.count(0..img.w, bottom.clone(), [214, 39, 40], 2) > 1000);
    assert!(img.count(0..img.w, top, [0, 0, 0], 40) > 3000);
    assert!(img.count(0..img.w, bottom, [0, 0, 0], 40) > 3000);
    assert_eq!(f.keys().filter(|k| k.starts_with("PART_")).count(), 3);
    let gs = read_gauges(dir.join("output/gauges.csv")).expect("gauges.csv");
    // a row at exactly 0, 1, 2, …, 10 s
    let want_t: Vec<f64> = (0..=10u32).map(|k| k as f64).collect();
    assert_eq!(gs.times, want_t);
    for (t, s) in gs.times.iter().zip(&gs.samples) {
        // the rarefaction reaches x = 500 m only after about 50 s
        assert!(
            (s[0].depth - 10.0).abs() < 0.1,
            "upstream {} m at {t}",
            s[0].depth
        );
        assert!(
            s[1].depth > 4.9 && s[1].depth < 10.1,
            "dam {} m at {t}",
            s[1].depth
        );
    }
}

/// A decoded RGB PNG.
struct Img {
    w: usize,
    h: usize,
    px: Vec<[u8; 3]>,
}

impl Img {
    fn decode(bytes: &[u8]) -> Img {
        let mut reader = png::Decoder::new(bytes).read_info().expect("PNG header");
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).expect("PNG data");
        let step = match info.color_type {
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            c => panic!("unexpected colour type {c:?}"),
        };
        let px = buf[..info.buffer_size()]
            .chunks(step)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        Img {
            w: info.width as usize,
            h: info.height as usize,
            px,
        }
    }
    fn at(&self, x: usize, y: usize) -> [u8; 3] {
        self.px[y * self.w + x]
    }
    /// Pixels within `tol` (per channel) of `c` in columns `xs` and rows `ys`.
    fn count(
        &self,
        xs: std::ops::Range<usize>,
        ys: std::ops::Range<usize>,
        c: [u8; 3],
        tol: u8,
    ) -> usize {
        let near = |p: [u8; 3]| (0..3).all(|k| p[k].abs_diff(c[k]) <= tol);
        ys.flat_map(|y| xs.clone().map(move |x| (x, y)))
            .filter(|&(x, y)| near(self.at(x, y)))
            .count()
    }
}

/// Runs the worker binary on the test scene in `dir` until done, sending SIGTERM to each
/// attempt after `delays_ms[i]` (attempts past the list run to the end). Returns how many
/// attempts exited 75.
fn binary_with_sigterms(dir: &Path, extra: &[&str], delays_ms: &[u64]) -> u32 {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let mut stopped = 0;
    for attempt in 0..40 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_spate-worker"))
            .arg("--scene")
            .arg(scene())
            .arg("--dir")
            .arg(dir)
            .arg("-q")
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn spate-worker");
        if let Some(&ms) = delays_ms.get(attempt) {
            let until = Instant::now() + Duration::from_millis(ms);
            while Instant::now() < until && child.try_wait().expect("try_wait").is_none() {
                std::thread::sleep(Duration::from_millis(1));
            }
            if child.try_wait().expect("try_wait").is_none() {
                // SAFETY: plain kill(2) on our own child.
                unsafe {
                    libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
                }
            }
        }
        let out = child.wait_with_output().expect("wait");
        match out.status.code() {
            Some(0) => return stopped,
            Some(75) => stopped += 1,
            other => panic!(
                "attempt {attempt} ended {other:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            ),
        }
    }
    panic!("too many attempts");
}

#[test]
fn real_sigterms_with_and_without_fast_stop_leave_the_same_files() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (_, want) = reference();
    let mut total = 0;
    for extra in [&[][..], &["--fast-stop-above-ms", "0"][..]] {
        for delays in [[40u64, 40, 40], [90, 15, 60]] {
            let tmp = tempfile::tempdir().expect("tempdir");
            total += binary_with_sigterms(tmp.path(), extra, &delays);
            let got = files(tmp.path());
            assert_eq!(
                got.keys().collect::<Vec<_>>(),
                want.keys().collect::<Vec<_>>(),
                "{extra:?} {delays:?}: same output files"
            );
            for (k, v) in want.iter() {
                assert!(got.get(k) == Some(v), "{extra:?} {delays:?}: {k} differs");
            }
        }
    }
    eprintln!("{total} attempts stopped by SIGTERM (exit 75) and resumed");
    assert!(
        total >= 2,
        "at least some SIGTERMs landed before the end ({total})"
    );
}

/// The rows between two steps are the straight line between the samples of those steps:
/// with a gauge interval much shorter than a step, the rows inside each step interval lie on
/// one line, and the lines of neighbouring step intervals meet at the step time (a
/// continuous, piecewise linear series). Writing the step's own value instead (sample and
/// hold) would give flat pieces with a jump at every step and fails this.
#[test]
fn gauge_rows_are_piecewise_linear_in_time_between_the_steps() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tempdir");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(scene()).expect("read scene")).expect("json");
    v["time"]["end"] = serde_json::json!(0.1);
    v["output"] = serde_json::json!({
        "csv": false,
        "gauges": [{ "name": "edge", "at": [1.0, 0.5] }],
        "gauge_interval": 0.0005
    });
    let sc = tmp.path().join("fine-gauges.json");
    std::fs::write(&sc, v.to_string()).expect("write scene");
    let steps: Arc<Mutex<Vec<f64>>> = Arc::new(Mutex::new(vec![0.0]));
    let s2 = Arc::clone(&steps);
    let control = Control::new().on_notice(move |n| {
        if let Notice::Step { time, .. } = n {
            s2.lock().expect("lock").push(*time);
        }
    });
    let dir = tmp.path().join("run");
    let mut s = RunSpec::new(&sc, &dir);
    s.stderr = StderrLog::Off;
    s.threads = Some(1);
    let o = run(s, &control);
    assert_eq!(o.exit, Exit::Done, "{}", o.reason);
    let steps = steps.lock().expect("lock").clone();
    let gs = read_gauges(dir.join("output/gauges.csv")).expect("gauges.csv");
    let want_t: Vec<f64> = (0..=200u32).map(|k| k as f64 * 0.0005).collect();
    assert_eq!(gs.times, want_t);
    let d: Vec<f64> = gs.samples.iter().map(|s| s[0].depth).collect();
    let range = d.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - d.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(
        range > 1e-3,
        "the edge gauge must change for this test to mean anything: {range}"
    );
    // Rows of each step interval (t_{s-1}, t_s], as (t, depth).
    let pieces: Vec<(f64, Vec<(f64, f64)>)> = steps
        .windows(2)
        .map(|w| {
            let rows = gs
                .times
                .iter()
                .zip(&d)
                .filter(|(t, _)| **t > w[0] && **t <= w[1])
                .map(|(t, d)| (*t, *d))
                .collect();
            (w[1], rows)
        })
        .collect();
    let line = |rows: &[(f64, f64)], t: f64| {
        let ((t0, d0), (t1, d1)) = (rows[0], rows[1]);
        d0 + (t - t0) * (d1 - d0) / (t1 - t0)
    };
    let (mut lines, mut joints) = (0, 0);
    for (k, (tb, rows)) in pieces.iter().enumerate() {
        if rows.len() < 2 {
            continue;
        }
        for &(t, dv) in &rows[2..] {
            let e = line(rows, t);
            assert!(
                (dv - e).abs() <= 1e-12,
                "row at {t}: {dv}, the line gives {e}"
            );
        }
        lines += 1;
        if let Some((_, next)) = pieces.get(k + 1) {
            if next.len() >= 2 {
                let (a, b) = (line(rows, *tb), line(next, *tb));
                assert!(
                    (a - b).abs() <= 1e-9,
                    "the pieces before and after the step at {tb} do not meet: {a} vs {b}"
                );
                joints += 1;
            }
        }
    }
    assert!(
        lines >= 5 && joints >= 5,
        "{lines} pieces, {joints} joints checked"
    );
}
