//! Surfer DSAA layout and Shepard gridding (against a brute-force sum over all particles).

use spate_output::{
    read_dsaa, shepard_grid, write_dsaa, Grid2, GridSpec, OutputError, ShepardInput, DRY_VALUE,
};
use std::fs;

fn cubic_2d(r: f64, h: f64) -> f64 {
    let q = r / h;
    let a = 10.0 / (7.0 * std::f64::consts::PI * h * h);
    if q < 1.0 {
        a * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
    } else if q < 2.0 {
        a * 0.25 * (2.0 - q).powi(3)
    } else {
        0.0
    }
}

fn cubic_1d(r: f64, h: f64) -> f64 {
    let q = r / h;
    let a = 2.0 / (3.0 * h);
    if q < 1.0 {
        a * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
    } else if q < 2.0 {
        a * 0.25 * (2.0 - q).powi(3)
    } else {
        0.0
    }
}

#[test]
fn dsaa_layout_exact_text() {
    let dir = tempfile::tempdir().unwrap();
    let g = Grid2 {
        x0: 0.25,
        y0: 0.5,
        dx: 0.5,
        dy: 1.0,
        nx: 3,
        ny: 2,
        values: vec![0.1, 0.2, DRY_VALUE, 1.5, -0.0, 2.0],
    };
    let p = dir.path().join("GRD_d0001");
    write_dsaa(&p, &g).unwrap();
    let text = fs::read_to_string(&p).unwrap();
    assert_eq!(
        text,
        "DSAA\n3 2\n0.25 1.25\n0.5 1.5\n-0.0 2.0\n0.1 0.2 -9999.0\n1.5 -0.0 2.0\n"
    );
    let back = read_dsaa(&p).unwrap();
    assert_eq!(back, g);
}

#[test]
fn dsaa_all_dry_and_bad_values() {
    let dir = tempfile::tempdir().unwrap();
    let g = Grid2 {
        x0: 0.0,
        y0: 0.0,
        dx: 1.0,
        dy: 1.0,
        nx: 2,
        ny: 1,
        values: vec![DRY_VALUE; 2],
    };
    let p = dir.path().join("g");
    write_dsaa(&p, &g).unwrap();
    let text = fs::read_to_string(&p).unwrap();
    assert!(
        text.starts_with("DSAA\n2 1\n0.0 1.0\n0.0 0.0\n0.0 0.0\n-9999.0 -9999.0\n"),
        "{text}"
    );
    let bad = Grid2 {
        values: vec![f64::NAN, 1.0],
        ..g.clone()
    };
    let err = write_dsaa(&p, &bad).unwrap_err();
    assert!(matches!(err, OutputError::Invalid(_)), "{err}");
    let ragged = Grid2 {
        values: vec![1.0],
        ..g
    };
    assert!(write_dsaa(&p, &ragged).is_err());
}

#[test]
fn cell_centres_like_reference() {
    let s = GridSpec::cell_centres(0.0, 0.0, 4.0, 2.0, 0.5, 0.5).unwrap();
    assert_eq!((s.nx, s.ny), (8, 4));
    assert_eq!((s.x0, s.y0), (0.25, 0.25));
    assert!(GridSpec::cell_centres(0.0, 0.0, 4.0, 2.0, 0.0, 0.5).is_err());
}

/// Pseudo-random particle cloud in [0, 10] × [0, 6] with varied h (one very large).
/// x, y, h, volume, field.
type Cloud = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

fn cloud() -> Cloud {
    let mut s: u64 = 12345;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let n = 3000;
    let (mut x, mut y, mut h, mut v, mut f) = (vec![], vec![], vec![], vec![], vec![]);
    for i in 0..n {
        let px = 10.0 * rnd();
        let py = 6.0 * rnd();
        x.push(px);
        y.push(py);
        h.push(if i == 7 { 2.5 } else { 0.1 + 0.1 * rnd() });
        v.push(0.02 * (0.5 + rnd()));
        f.push(1.0 + px + 2.0 * py);
    }
    (x, y, h, v, f)
}

#[test]
fn shepard_matches_brute_force_and_marks_dry() {
    let (x, y, h, v, f) = cloud();
    let spec = GridSpec::cell_centres(-2.0, -2.0, 14.0, 10.0, 0.25, 0.25).unwrap();
    let input = ShepardInput {
        x: &x,
        y: &y,
        h: &h,
        volume: &v,
    };
    let ones = vec![1.0; x.len()];
    let grids = shepard_grid(&spec, &input, &[&f, &ones], cubic_2d, 2.0, 0.5).unwrap();
    assert_eq!(grids.len(), 2);
    let mut dry = 0;
    let mut wet = 0;
    for j in 0..spec.ny {
        for i in 0..spec.nx {
            let (gx, gy) = grids[0].node(i, j);
            let (mut num, mut den) = (0.0, 0.0);
            for k in 0..x.len() {
                let r = ((gx - x[k]).powi(2) + (gy - y[k]).powi(2)).sqrt();
                if r < 2.0 * h[k] {
                    let w = v[k] * cubic_2d(r, h[k]);
                    num += w * f[k];
                    den += w;
                }
            }
            let got = grids[0].get(i, j);
            if den > 0.5 {
                wet += 1;
                let want = num / den;
                assert!(
                    (got - want).abs() <= 1e-12 * want.abs(),
                    "node ({i},{j}): {got} vs {want}"
                );
                // A Shepard average of a constant is the constant.
                assert!((grids[1].get(i, j) - 1.0).abs() < 1e-13);
            } else {
                dry += 1;
                assert_eq!(
                    got, DRY_VALUE,
                    "node ({i},{j}) should be dry (weight {den})"
                );
            }
        }
    }
    assert!(wet > 500 && dry > 100, "wet {wet}, dry {dry}");
}

#[test]
fn shepard_1d_on_one_row() {
    let n = 101;
    let dx = 0.1;
    let x: Vec<f64> = (0..n).map(|i| i as f64 * dx).collect();
    let y = vec![0.0; n];
    let h = vec![1.2 * dx; n];
    let v = vec![dx; n];
    let d: Vec<f64> = x.iter().map(|x| 2.0 + 0.5 * x).collect();
    let spec = GridSpec {
        x0: 5.5,
        y0: 0.0,
        dx: 0.05,
        dy: 1.0,
        nx: 100,
        ny: 1,
    };
    let input = ShepardInput {
        x: &x,
        y: &y,
        h: &h,
        volume: &v,
    };
    let g = shepard_grid(&spec, &input, &[&d], cubic_1d, 2.0, 0.5).unwrap();
    // Interior: a linear field on a uniform lattice is reproduced (symmetric weights).
    for i in 0..100 {
        let (gx, _) = g[0].node(i, 0);
        let val = g[0].get(i, 0);
        if gx < 9.5 {
            assert!((val - (2.0 + 0.5 * gx)).abs() < 2e-3, "x = {gx}: {val}");
        }
    }
    // Beyond the last particle's support: dry.
    assert_eq!(g[0].get(99, 0), DRY_VALUE);
}

#[test]
fn shepard_rejects_mismatched_inputs() {
    let input = ShepardInput {
        x: &[0.0, 1.0],
        y: &[0.0],
        h: &[0.1, 0.1],
        volume: &[1.0, 1.0],
    };
    let spec = GridSpec::cell_centres(0.0, 0.0, 1.0, 1.0, 0.5, 0.5).unwrap();
    assert!(shepard_grid(&spec, &input, &[], cubic_2d, 2.0, 0.5).is_err());
}
