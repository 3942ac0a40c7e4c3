//! SWE-SPHysics compatibility files: Fortran E16.8 formatting (expected strings produced by
//! gfortran 12 with `write(*,'(e16.8)')`, and checkable by hand), PART layout, DT, resume.

use spate_output::sphysics::{grd_file_name, part_file_name};
use spate_output::{e16_8, fortran_e, write_part, Frame, OutputError, PartOptions, PartWriter};
use std::fs;

#[test]
fn e16_8_matches_gfortran() {
    let cases: &[(f64, &str)] = &[
        (1.2345678, "  0.12345678E+01"),
        (12.345678, "  0.12345678E+02"),
        (-12.345678, " -0.12345678E+02"),
        (0.0, "  0.00000000E+00"),
        (-0.0, " -0.00000000E+00"),
        (1.0, "  0.10000000E+01"),
        (0.1, "  0.10000000E+00"),
        (9.999999999, "  0.10000000E+02"),
        (123456789.0, "  0.12345679E+09"),
        (1.0e-310, "  0.10000000-309"),
        (1.0e100, "  0.10000000+101"),
        (1.0e-100, "  0.10000000E-99"),
        (5.0e-324, "  0.49406565-323"),
        (f64::MAX, "  0.17976931+309"),
        (0.123456785, "  0.12345678E+00"),
        (0.5, "  0.50000000E+00"),
        (-1.0e-5, " -0.10000000E-04"),
        (2.5, "  0.25000000E+01"),
        (99999999.5, "  0.10000000E+09"),
        (1.0e-99, "  0.10000000E-98"),
        (f64::NAN, "             NaN"),
        (f64::INFINITY, "        Infinity"),
        (f64::NEG_INFINITY, "       -Infinity"),
    ];
    for &(x, want) in cases {
        assert_eq!(e16_8(x), want, "e16.8 of {x:?}");
        assert_eq!(e16_8(x).len(), 16);
    }
    // Other widths: the optional leading zero goes first, then asterisks.
    // Other widths (also from gfortran): the optional leading zero goes first, then asterisks.
    assert_eq!(fortran_e(-1.5, 12, 4), " -0.1500E+01");
    assert_eq!(fortran_e(-1.5, 11, 4), "-0.1500E+01");
    assert_eq!(fortran_e(-1.5, 10, 4), "-.1500E+01");
    assert_eq!(fortran_e(-1.5, 9, 4), "*********");
    assert_eq!(fortran_e(1.5, 9, 4), ".1500E+01");
}

fn frame_2d() -> Frame {
    Frame::new(2, 0.5)
        .with("x", vec![1.0, 2.5])
        .with("y", vec![0.25, -3.0])
        .with("u", vec![0.0, -1.25])
        .with("v", vec![1e-3, 0.0])
        .with("depth", vec![0.5, 0.0])
        .with("elevation", vec![0.25, 1.0])
        .with("h", vec![0.1, 0.2])
        .with("mass", vec![50.0, 3.0])
        .with("flag", vec![1.0, 0.0])
}

#[test]
fn part_2d_layout() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("PART_0001");
    write_part(&p, &frame_2d(), &PartOptions::default()).unwrap();
    let text = fs::read_to_string(&p).unwrap();
    // x y u v (d+b) A h flag; A = m/(rho_w d) = 50/(1000*0.5) = 0.1; dry particle: A = 0.
    let want = "  0.10000000E+01  0.25000000E+00  0.00000000E+00  0.10000000E-02  0.75000000E+00  0.10000000E+00  0.10000000E+00       1\n\
                \x20 0.25000000E+01 -0.30000000E+01 -0.12500000E+01  0.00000000E+00  0.10000000E+01  0.00000000E+00  0.20000000E+00       0\n";
    assert_eq!(text, want);
    for line in text.lines() {
        assert_eq!(line.len(), 7 * 16 + 8);
    }
}

#[test]
fn part_2d_area_column_wins() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("PART_0001");
    let f = frame_2d().with("area", vec![0.0625, 0.03125]);
    write_part(&p, &f, &PartOptions::default()).unwrap();
    let text = fs::read_to_string(&p).unwrap();
    let a: Vec<&str> = text.lines().map(|l| &l[5 * 16..6 * 16]).collect();
    assert_eq!(a, vec!["  0.62500000E-01", "  0.31250000E-01"]);
}

#[test]
fn part_1d_layout() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("PART_0001");
    let f = Frame::new(1, 0.0)
        .with("x", vec![-2.0])
        .with("u", vec![3.5])
        .with("depth", vec![2.0])
        .with("mass", vec![200.0]);
    write_part(&p, &f, &PartOptions::default()).unwrap();
    // x u rho (d+b) A: rho = 1000*2, A = 200/(1000*2) = 0.1
    assert_eq!(
        fs::read_to_string(&p).unwrap(),
        " -0.20000000E+01  0.35000000E+01  0.20000000E+04  0.20000000E+01  0.10000000E+00\n"
    );
}

#[test]
fn part_series_dt_and_resume() {
    let dir = tempfile::tempdir().unwrap();
    {
        let mut w = PartWriter::open(dir.path(), 0, PartOptions::default()).unwrap();
        for k in 0..4 {
            let mut f = frame_2d();
            f.time = k as f64 * 0.5;
            w.write(&f, 1e-3 * (k + 1) as f64).unwrap();
        }
        assert_eq!(w.written(), 4);
    }
    assert_eq!(
        fs::read_to_string(dir.path().join("DT")).unwrap(),
        "0.0 0.001\n0.5 0.002\n1.0 0.003\n1.5 0.004\n"
    );
    assert!(dir.path().join("PART_0004").exists());
    // Resume after a checkpoint taken when 2 files existed.
    let mut w = PartWriter::open(dir.path(), 2, PartOptions::default()).unwrap();
    assert!(!dir.path().join("PART_0003").exists());
    assert!(!dir.path().join("PART_0004").exists());
    let mut f = frame_2d();
    f.time = 1.0;
    let p = w.write(&f, 0.01).unwrap();
    assert!(p.ends_with("PART_0003"));
    assert_eq!(
        fs::read_to_string(dir.path().join("DT")).unwrap(),
        "0.0 0.001\n0.5 0.002\n1.0 0.01\n"
    );
    let err = PartWriter::open(dir.path(), 7, PartOptions::default()).unwrap_err();
    assert!(
        matches!(
            err,
            OutputError::Missing {
                found: 3,
                next: 7,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn file_names() {
    assert_eq!(part_file_name(1), "PART_0001");
    assert_eq!(part_file_name(9999), "PART_9999");
    assert_eq!(part_file_name(10000), "PART_10000");
    assert_eq!(grd_file_name('d', 12), "GRD_d0012");
}

#[test]
fn grd_set_names_and_content() {
    let dir = tempfile::tempdir().unwrap();
    let g = spate_output::Grid2 {
        x0: 0.5,
        y0: 0.5,
        dx: 1.0,
        dy: 1.0,
        nx: 2,
        ny: 1,
        values: vec![1.0, spate_output::DRY_VALUE],
    };
    let paths = spate_output::write_grd_set(dir.path(), 3, &g, &g, &g).unwrap();
    assert!(
        paths[0].ends_with("GRD_d0003")
            && paths[1].ends_with("GRD_u0003")
            && paths[2].ends_with("GRD_v0003")
    );
    let text = fs::read_to_string(&paths[1]).unwrap();
    assert_eq!(text, "DSAA\n2 1\n0.5 1.5\n0.5 0.5\n1.0 1.0\n1.0 -9999.0\n");
}
