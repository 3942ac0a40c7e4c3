//! VTU/PVD output read back by an independent reader (Python `meshio`), compared bit for bit
//! with the same frames written as CSV.
//!
//! When `python3` or `meshio` is missing the test prints a loud SKIPPED message and passes,
//! unless `SPATE_REQUIRE_MESHIO=1` is set (CI sets it), in which case it fails.

use spate_output::csv::write_frame_csv;
use spate_output::{read_pvd, Frame, FrameWriter, VtuEncoding, VtuOptions, VtuSeries};
use std::path::Path;
use std::process::Command;

fn frame(dim: usize, time: f64, n: usize) -> Frame {
    let x: Vec<f64> = (0..n).map(|i| i as f64 * 0.1 + time).collect();
    let mut f = Frame::new(dim, time).with("x", x.clone());
    if dim == 2 {
        f.push("y", x.iter().map(|v| (v * 3.0).sin()).collect());
    }
    f.push("u", x.iter().map(|v| v * 1e-310).collect());
    if dim == 2 {
        f.push("v", vec![-0.0; n]);
    }
    f.push("depth", x.iter().map(|v| 1.0 / (1.0 + v)).collect());
    f.push("elevation", x.iter().map(|v| v * v).collect());
    f.push("h", vec![0.05; n]);
    f.push("mass", vec![1e300; n]);
    f
}

fn run_reader(dir: &Path, series: &str, z: Option<&str>) -> bool {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_vtk.py");
    let mut cmd = Command::new("python3");
    cmd.arg(&script).arg(dir).arg(series);
    if let Some(z) = z {
        cmd.arg(z);
    }
    let required = std::env::var("SPATE_REQUIRE_MESHIO").is_ok_and(|v| v == "1");
    let out = match cmd.output() {
        Ok(o) => o,
        Err(e) => {
            assert!(!required, "python3 not runnable: {e}");
            eprintln!(
                "\n*** SKIPPED VTU check: python3 not runnable ({e}); `pip install meshio` ***\n"
            );
            return false;
        }
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(3) {
        assert!(!required, "meshio required but missing: {stderr}");
        eprintln!(
            "\n*** SKIPPED VTU check: Python module meshio missing; run `pip install meshio` ***\n"
        );
        return false;
    }
    assert!(out.status.success(), "reader failed:\n{stdout}\n{stderr}");
    assert!(stdout.starts_with("OK"), "{stdout}");
    eprintln!("independent reader: {}", stdout.trim());
    true
}

fn write_series(dir: &Path, dim: usize, opts: VtuOptions, frames: usize) {
    let mut csv = FrameWriter::open(dir, 0).unwrap();
    let mut vtu = VtuSeries::open(dir, "fluid", 0, opts).unwrap();
    for k in 0..frames {
        let f = frame(dim, k as f64 * 0.25, 7 + k);
        csv.write(&f).unwrap();
        vtu.write(&f).unwrap();
    }
    let bottom = Frame::new(dim, 0.0)
        .with("x", vec![0.0, 1.0, 2.0])
        .with("elevation", vec![0.1, 0.2, -0.3])
        .with("h", vec![0.5; 3]);
    let bottom = if dim == 2 {
        bottom.with("y", vec![0.0, 0.5, 1.0])
    } else {
        bottom
    };
    write_frame_csv(&dir.join("bottom.csv"), &bottom).unwrap();
    vtu.write_static("bottom.vtu", &bottom).unwrap();
}

#[test]
fn binary_2d_series_reads_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    write_series(dir.path(), 2, VtuOptions::default(), 3);
    run_reader(dir.path(), "fluid", None);
}

#[test]
fn ascii_1d_series_reads_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let opts = VtuOptions {
        encoding: VtuEncoding::Ascii,
        z_column: None,
    };
    write_series(dir.path(), 1, opts, 2);
    run_reader(dir.path(), "fluid", None);
}

#[test]
fn z_from_elevation_column() {
    let dir = tempfile::tempdir().unwrap();
    let opts = VtuOptions {
        encoding: VtuEncoding::Binary,
        z_column: Some("elevation".into()),
    };
    let mut csv = FrameWriter::open(dir.path(), 0).unwrap();
    let mut vtu = VtuSeries::open(dir.path(), "fluid", 0, opts.clone()).unwrap();
    let f = frame(2, 1.0, 5);
    csv.write(&f).unwrap();
    vtu.write(&f).unwrap();
    let b = Frame::new(2, 0.0).with("x", vec![0.0]).with("y", vec![0.0]);
    write_frame_csv(&dir.path().join("bottom.csv"), &b).unwrap();
    VtuSeries::open(dir.path(), "bed", 0, VtuOptions::default())
        .unwrap()
        .write_static("bottom.vtu", &b)
        .unwrap();
    run_reader(dir.path(), "fluid", Some("elevation"));
}

#[test]
fn pvd_resume_drops_entries_past_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    {
        let mut v = VtuSeries::open(dir.path(), "fluid", 0, VtuOptions::default()).unwrap();
        for k in 0..4 {
            v.write(&frame(2, k as f64, 3)).unwrap();
        }
    }
    let mut v = VtuSeries::open(dir.path(), "fluid", 2, VtuOptions::default()).unwrap();
    assert_eq!(v.next_frame(), 2);
    assert!(!dir.path().join("fluid_000003.vtu").exists());
    v.write(&frame(2, 2.0, 3)).unwrap();
    let e = read_pvd(v.pvd_path()).unwrap();
    let times: Vec<f64> = e.iter().map(|x| x.0).collect();
    assert_eq!(times, vec![0.0, 1.0, 2.0]);
    assert_eq!(e[2].1, "fluid_000002.vtu");
    assert!(
        v.write(&frame(2, 2.0, 3)).is_err(),
        "same time twice is refused"
    );
    let err = VtuSeries::open(dir.path(), "fluid", 9, VtuOptions::default()).unwrap_err();
    assert!(err.to_string().contains("fluid.pvd"), "{err}");
}

#[test]
fn vtu_requires_positions() {
    let dir = tempfile::tempdir().unwrap();
    let f = Frame::new(2, 0.0).with("x", vec![1.0]);
    let err =
        spate_output::write_vtu(dir.path().join("a.vtu"), &f, &VtuOptions::default()).unwrap_err();
    assert!(err.to_string().contains("`y`"), "{err}");
}
