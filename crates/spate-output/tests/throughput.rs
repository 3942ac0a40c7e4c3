//! Write throughput for a 10⁶-particle 2-D frame (CSV and binary VTU). Not a timed assertion:
//! run with `cargo test -p spate-output --release --test integration throughput:: -- --ignored --nocapture`.

use spate_output::{Frame, FrameWriter, VtuOptions, VtuSeries};
use std::time::Instant;

#[test]
#[ignore = "benchmark; run explicitly"]
fn million_particle_frame() {
    let n = 1_000_000;
    let x: Vec<f64> = (0..n).map(|i| (i % 1000) as f64 * 0.013 + 0.1).collect();
    let y: Vec<f64> = (0..n).map(|i| (i / 1000) as f64 * 0.017 + 0.2).collect();
    let f = Frame::new(2, 1.25)
        .with("x", x.clone())
        .with("y", y.clone())
        .with("u", x.iter().map(|v| v.sin()).collect())
        .with("v", y.iter().map(|v| v.cos()).collect())
        .with("depth", x.iter().map(|v| 1.0 / (1.0 + v)).collect())
        .with("h", vec![0.0325; n])
        .with("mass", x.iter().map(|v| 2.5 + v * 1e-3).collect())
        .with("elevation", y.iter().map(|v| 0.01 * v).collect());
    let dir = tempfile::tempdir().unwrap();
    let mut w = FrameWriter::open(dir.path(), 0).unwrap();
    let t = Instant::now();
    w.write(&f).unwrap();
    let csv = t.elapsed().as_secs_f64();
    let mut v = VtuSeries::open(dir.path(), "fluid", 0, VtuOptions::default()).unwrap();
    let t = Instant::now();
    let p = v.write(&f).unwrap();
    let vtu = t.elapsed().as_secs_f64();
    let size = |p: &std::path::Path| std::fs::metadata(p).unwrap().len() as f64 / 1e6;
    println!(
        "10^6 particles × 8 columns: CSV {csv:.2} s ({:.0} MB), VTU {vtu:.2} s ({:.0} MB)",
        size(&dir.path().join("frame_000000.csv")),
        size(&p)
    );
}
