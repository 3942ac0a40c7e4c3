//! CSV frames: bit-exact round trip, index, resume without duplicate or missing rows.

use spate_output::csv::{frame_file_name, write_frame_csv};
use spate_output::{read_columns, read_frame, read_index, Frame, FrameWriter, OutputError};
use std::fs;

fn tricky_values() -> Vec<f64> {
    vec![
        0.0,
        -0.0,
        1.0,
        -1.5,
        0.1,
        1.0 / 3.0,
        1e-310,            // subnormal
        f64::from_bits(1), // smallest subnormal 5e-324
        f64::MIN_POSITIVE, // smallest normal
        f64::MAX,
        -f64::MAX,
        1e300,
        -1e-300,
        1.234_567_890_123_456_8e17,
        1e23,
        std::f64::consts::PI,
        f64::EPSILON,
        2.0f64.powi(-1074) * 3.0,
        1e16,
        1e-5,
    ]
}

fn frame_2d(time: f64, n: usize, seed: f64) -> Frame {
    let xs: Vec<f64> = (0..n).map(|i| seed + i as f64 * 0.1).collect();
    let ys: Vec<f64> = (0..n).map(|i| (i as f64 * seed).sin()).collect();
    Frame::new(2, time)
        .with("x", xs.clone())
        .with("y", ys)
        .with("u", xs.iter().map(|x| x * 1e-7).collect())
        .with("v", vec![-0.0; n])
        .with("depth", xs.iter().map(|x| 1.0 / (1.0 + x)).collect())
}

#[test]
fn round_trip_same_bits_including_subnormals_and_negative_zero() {
    let dir = tempfile::tempdir().unwrap();
    let vals = tricky_values();
    let n = vals.len();
    let frame = Frame::new(1, 0.25)
        .with("x", vals.clone())
        .with("depth", vals.iter().rev().copied().collect());
    let mut w = FrameWriter::open(dir.path(), 0).unwrap();
    let e = w.write(&frame).unwrap();
    assert_eq!(e.path, "frame_000000.csv");
    let back = read_frame(dir.path().join(&e.path)).unwrap();
    assert_eq!(back.dim, 1);
    assert_eq!(back.time.to_bits(), 0.25f64.to_bits());
    assert_eq!(back.column_names(), vec!["x", "depth"]);
    for (c0, c1) in frame.columns.iter().zip(&back.columns) {
        assert_eq!(c1.values.len(), n);
        for (a, b) in c0.values.iter().zip(&c1.values) {
            assert_eq!(a.to_bits(), b.to_bits(), "{a:?} came back as {b:?}");
        }
    }
}

#[test]
fn round_trip_many_pseudo_random_bit_patterns() {
    let dir = tempfile::tempdir().unwrap();
    // xorshift over raw bit patterns: covers every exponent range.
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut vals = Vec::new();
    while vals.len() < 5000 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let v = f64::from_bits(s);
        if v.is_finite() {
            vals.push(v);
        }
    }
    let frame = Frame::new(1, 1.0).with("x", vals.clone());
    let path = dir.path().join("f.csv");
    write_frame_csv(&path, &frame).unwrap();
    let cols = read_columns(&path).unwrap();
    for (a, b) in vals.iter().zip(&cols[0].values) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
}

#[test]
fn non_finite_values_are_explicit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.csv");
    let frame = Frame::new(1, 0.0).with("x", vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
    write_frame_csv(&path, &frame).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    assert_eq!(text, "x\nNaN\ninf\n-inf\n");
    let cols = read_columns(&path).unwrap();
    assert!(cols[0].values[0].is_nan());
    assert_eq!(cols[0].values[1], f64::INFINITY);
    assert_eq!(cols[0].values[2], f64::NEG_INFINITY);
}

#[test]
fn index_lists_frames_with_relative_paths() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = FrameWriter::open(dir.path(), 0).unwrap();
    for k in 0..3 {
        w.write(&frame_2d(k as f64 * 0.5, 4, 1.0)).unwrap();
    }
    let text = fs::read_to_string(dir.path().join("frames.csv")).unwrap();
    assert_eq!(
        text,
        "frame,time,path\n0,0.0,frame_000000.csv\n1,0.5,frame_000001.csv\n2,1.0,frame_000002.csv\n"
    );
    let f = read_frame(dir.path().join("frame_000002.csv")).unwrap();
    assert_eq!(f.dim, 2);
    assert_eq!(f.time, 1.0);
    assert_eq!(f, frame_2d(1.0, 4, 1.0));
    // No temporary files left behind.
    let names: Vec<String> = fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
}

/// Simulates: attempt 1 writes frames 0..5, checkpoints after frame 2 (next = 3), crashes;
/// attempt 2 resumes at 3 and writes 3..6. The final index must be 0..6 exactly once each,
/// and the frames past the checkpoint must hold attempt 2's data.
#[test]
fn resume_truncates_rows_past_checkpoint_and_continues() {
    let dir = tempfile::tempdir().unwrap();
    {
        let mut w = FrameWriter::open(dir.path(), 0).unwrap();
        for k in 0..5 {
            w.write(&frame_2d(k as f64, 3, 1.0)).unwrap();
        }
        // crash: writer dropped without anything else
    }
    // A torn half row from the crash.
    let idx = dir.path().join("frames.csv");
    let mut text = fs::read_to_string(&idx).unwrap();
    text.push_str("5,5.0,frame_0000");
    fs::write(&idx, text).unwrap();

    let mut w = FrameWriter::open(dir.path(), 3).unwrap();
    assert_eq!(w.next_frame(), 3);
    assert!(
        !dir.path().join("frame_000004.csv").exists(),
        "stale frame removed"
    );
    for k in 3..6 {
        w.write(&frame_2d(k as f64, 3, 2.0)).unwrap();
    }
    let index = read_index(dir.path()).unwrap();
    let frames: Vec<u64> = index.iter().map(|e| e.frame).collect();
    assert_eq!(frames, vec![0, 1, 2, 3, 4, 5]);
    let times: Vec<f64> = index.iter().map(|e| e.time).collect();
    assert_eq!(times, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    for e in &index {
        let f = read_frame(dir.path().join(&e.path)).unwrap();
        let seed = if e.frame < 3 { 1.0 } else { 2.0 };
        assert_eq!(f, frame_2d(e.time, 3, seed), "frame {}", e.frame);
    }
    // Resuming exactly at the end is a no-op.
    drop(w);
    let w = FrameWriter::open(dir.path(), 6).unwrap();
    assert_eq!(w.next_frame(), 6);
    assert_eq!(read_index(dir.path()).unwrap().len(), 6);
}

#[test]
fn resume_with_missing_frames_is_an_error_naming_the_index() {
    let dir = tempfile::tempdir().unwrap();
    {
        let mut w = FrameWriter::open(dir.path(), 0).unwrap();
        w.write(&frame_2d(0.0, 2, 1.0)).unwrap();
    }
    let err = FrameWriter::open(dir.path(), 4).unwrap_err();
    assert!(
        matches!(
            err,
            OutputError::Missing {
                found: 1,
                next: 4,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("frames.csv"), "{err}");
    // No index at all but a resume requested.
    let empty = tempfile::tempdir().unwrap();
    let err = FrameWriter::open(empty.path(), 2).unwrap_err();
    assert!(
        matches!(err, OutputError::Missing { found: 0, .. }),
        "{err}"
    );
}

#[test]
fn fresh_open_replaces_old_output() {
    let dir = tempfile::tempdir().unwrap();
    {
        let mut w = FrameWriter::open(dir.path(), 0).unwrap();
        w.write(&frame_2d(0.0, 2, 1.0)).unwrap();
        w.write(&frame_2d(1.0, 2, 1.0)).unwrap();
    }
    let mut w = FrameWriter::open(dir.path(), 0).unwrap();
    assert!(read_index(dir.path()).unwrap().is_empty());
    assert!(!dir.path().join(frame_file_name(1)).exists());
    w.write(&frame_2d(0.0, 2, 3.0)).unwrap();
    assert_eq!(read_index(dir.path()).unwrap().len(), 1);
}

#[test]
fn rejects_bad_frames() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = FrameWriter::open(dir.path(), 0).unwrap();
    let ragged = Frame::new(1, 0.0)
        .with("x", vec![1.0, 2.0])
        .with("u", vec![1.0]);
    assert!(matches!(w.write(&ragged), Err(OutputError::Invalid(_))));
    let bad_name = Frame::new(1, 0.0).with("a,b", vec![1.0]);
    assert!(matches!(w.write(&bad_name), Err(OutputError::Invalid(_))));
    let dup = Frame::new(1, 0.0).with("x", vec![1.0]).with("x", vec![1.0]);
    assert!(matches!(w.write(&dup), Err(OutputError::Invalid(_))));
    let nan_time = Frame::new(1, f64::NAN).with("x", vec![1.0]);
    assert!(matches!(w.write(&nan_time), Err(OutputError::Invalid(_))));
    w.write(&Frame::new(1, 1.0).with("x", vec![1.0])).unwrap();
    let same_time = Frame::new(1, 1.0).with("x", vec![1.0]);
    assert!(matches!(w.write(&same_time), Err(OutputError::Invalid(_))));
    assert_eq!(w.next_frame(), 1);
}

#[test]
fn io_errors_name_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("plainfile");
    fs::write(&file, "x").unwrap();
    let err = FrameWriter::open(file.join("sub"), 0).unwrap_err();
    assert!(err.to_string().contains("plainfile"), "{err}");
    let err = read_columns(dir.path().join("nope.csv")).unwrap_err();
    assert!(err.to_string().contains("nope.csv"), "{err}");
}

#[test]
fn malformed_frame_file_reports_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.csv");
    fs::write(&p, "x,u\n1.0,2.0\n3.0,abc\n").unwrap();
    let err = read_columns(&p).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("f.csv:3"), "{msg}");
    assert!(msg.contains("abc"), "{msg}");
}
