//! Plots: each writes a non-empty PNG of the requested size. Set `SPATE_PLOT_DIR` to keep
//! the images for a look (otherwise they go to a temporary directory).

use spate_output::plot::{
    plot_depth_map, plot_gauges, plot_grid_map, plot_profile_1d, plot_speed_error, Curve,
    GaugePanel, GaugePlotOptions, MapOptions, PlotSize, ProfileOptions, SpeedErrorOptions,
};
use spate_output::{shepard_grid, Frame, GridSpec, ShepardInput};
use std::path::{Path, PathBuf};

fn out_dir() -> (Option<tempfile::TempDir>, PathBuf) {
    match std::env::var("SPATE_PLOT_DIR") {
        Ok(d) => {
            std::fs::create_dir_all(&d).unwrap();
            (None, PathBuf::from(d))
        }
        Err(_) => {
            let t = tempfile::tempdir().unwrap();
            let p = t.path().to_path_buf();
            (Some(t), p)
        }
    }
}

/// Reads width and height from the PNG IHDR chunk and checks the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert!(
        b.len() > 1000,
        "{} is only {} bytes",
        path.display(),
        b.len()
    );
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&b[12..16], b"IHDR");
    let w = u32::from_be_bytes(b[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(b[20..24].try_into().unwrap());
    (w, h)
}

/// Ritter's dry dam break: h0 = 10 m at x < 0, t = 1 s.
fn ritter(x: f64, t: f64) -> (f64, f64) {
    let g: f64 = 9.81;
    let c0 = (g * 10.0).sqrt();
    if x < -c0 * t {
        (10.0, 0.0)
    } else if x > 2.0 * c0 * t {
        (0.0, 0.0)
    } else {
        let c = (2.0 * c0 - x / t) / 3.0;
        (c * c / g, 2.0 / 3.0 * (x / t + c0))
    }
}

#[test]
fn profile_1d_with_exact_overlay() {
    let (_t, dir) = out_dir();
    let n = 400;
    let x: Vec<f64> = (0..n).map(|i| -20.0 + 50.0 * i as f64 / n as f64).collect();
    let d: Vec<f64> = x
        .iter()
        .map(|&x| (ritter(x + 0.3, 1.0).0 * 0.98).max(0.0))
        .collect();
    let u: Vec<f64> = x.iter().map(|&x| ritter(x + 0.3, 1.0).1 * 0.97).collect();
    let frame = Frame::new(1, 1.0)
        .with("x", x.clone())
        .with("u", u)
        .with("depth", d)
        .with("elevation", vec![0.0; n]);
    let ex: Vec<f64> = (0..=1000)
        .map(|i| -20.0 + 50.0 * i as f64 / 1000.0)
        .collect();
    let opts = ProfileOptions {
        title: "Dry dam break (Ritter)".into(),
        size: PlotSize {
            width: 1000,
            height: 800,
        },
        exact_surface: Some(ex.iter().map(|&x| (x, ritter(x, 1.0).0)).collect()),
        exact_velocity: Some(ex.iter().map(|&x| (x, ritter(x, 1.0).1)).collect()),
        exact_label: Some("exact (Ritter)".into()),
    };
    let p = dir.join("profile_1d.png");
    plot_profile_1d(&p, &frame, &opts).unwrap();
    assert_eq!(png_size(&p), (1000, 800));
}

#[test]
fn profile_1d_with_bed_and_no_exact() {
    let (_t, dir) = out_dir();
    let n = 200;
    let x: Vec<f64> = (0..n).map(|i| i as f64 * 0.1).collect();
    let b: Vec<f64> = x
        .iter()
        .map(|&x| (0.2 - 0.05 * (x - 10.0) * (x - 10.0)).max(0.0))
        .collect();
    let d: Vec<f64> = b.iter().map(|&b| 0.5 - b).collect();
    let frame = Frame::new(1, 3.0)
        .with("x", x)
        .with("u", vec![1e-4; n])
        .with("depth", d)
        .with("elevation", b);
    let p = dir.join("profile_1d_bed.png");
    let opts = ProfileOptions {
        title: "Lake at rest over a bump".into(),
        ..Default::default()
    };
    plot_profile_1d(&p, &frame, &opts).unwrap();
    assert_eq!(png_size(&p), (1200, 800));
}

fn radial_frame() -> Frame {
    let mut x = Vec::new();
    let mut y = Vec::new();
    let mut d = Vec::new();
    let dx = 0.5;
    for i in 0..80 {
        for j in 0..60 {
            let (px, py) = (i as f64 * dx, j as f64 * dx);
            let r = ((px - 20.0).powi(2) + (py - 15.0).powi(2)).sqrt();
            x.push(px);
            y.push(py);
            d.push(if r < 12.0 {
                2.0 * (1.0 - r / 12.0) + 0.5
            } else {
                0.0
            });
        }
    }
    let n = x.len();
    Frame::new(2, 2.5)
        .with("x", x)
        .with("y", y)
        .with("u", vec![0.0; n])
        .with("v", vec![0.0; n])
        .with("depth", d)
        .with("volume", vec![dx * dx; n])
        .with("h", vec![1.3 * dx; n])
}

#[test]
fn depth_map_2d_scatter() {
    let (_t, dir) = out_dir();
    let p = dir.join("depth_map_2d.png");
    let opts = MapOptions {
        title: "Radial dam break".into(),
        ..Default::default()
    };
    plot_depth_map(&p, &radial_frame(), &opts).unwrap();
    assert_eq!(png_size(&p), (1200, 800));
}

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

#[test]
fn grid_map_from_shepard() {
    let (_t, dir) = out_dir();
    let f = radial_frame();
    let spec = GridSpec::cell_centres(0.0, 0.0, 40.0, 30.0, 0.4, 0.4).unwrap();
    let wet: Vec<usize> = (0..f.len())
        .filter(|&i| f.column("depth").unwrap()[i] > 0.0)
        .collect();
    let pick = |c: &str| -> Vec<f64> { wet.iter().map(|&i| f.column(c).unwrap()[i]).collect() };
    let (x, y, h, v, d) = (
        pick("x"),
        pick("y"),
        pick("h"),
        pick("volume"),
        pick("depth"),
    );
    let input = ShepardInput {
        x: &x,
        y: &y,
        h: &h,
        volume: &v,
    };
    let grids = shepard_grid(&spec, &input, &[&d], cubic_2d, 2.0, 0.5).unwrap();
    let p = dir.join("grid_map_2d.png");
    let opts = MapOptions {
        title: "Radial dam break, depth on a 0.4 m grid (Shepard)".into(),
        size: PlotSize {
            width: 900,
            height: 600,
        },
        ..Default::default()
    };
    plot_grid_map(&p, &grids[0], &opts).unwrap();
    assert_eq!(png_size(&p), (900, 600));
}

#[test]
fn gauge_time_series_with_measured() {
    let (_t, dir) = out_dir();
    let t: Vec<f64> = (0..500).map(|k| k as f64 * 0.05).collect();
    let panels: Vec<GaugePanel> = (0..3)
        .map(|g| GaugePanel {
            name: format!("G{}", g + 1),
            simulated: t
                .iter()
                .map(|&t| (t, 0.1 * (t - g as f64).max(0.0).sin()))
                .collect(),
            measured: if g < 2 {
                Some(
                    t.iter()
                        .step_by(10)
                        .map(|&t| (t, 0.1 * (t - g as f64 - 0.1).max(0.0).sin() + 0.005))
                        .collect(),
                )
            } else {
                None
            },
        })
        .collect();
    let p = dir.join("gauges.png");
    let opts = GaugePlotOptions {
        title: "Gauges: surface elevation".into(),
        size: PlotSize {
            width: 1200,
            height: 900,
        },
        y_label: "surface elevation (m)".into(),
    };
    plot_gauges(&p, &panels, &opts).unwrap();
    assert_eq!(png_size(&p), (1200, 900));
}

#[test]
fn speed_versus_error_log_log() {
    let (_t, dir) = out_dir();
    let series = vec![
        Curve::new(
            "dam-break-1d-wet",
            vec![
                (2.1e6, 4e-2),
                (1.9e6, 2.1e-2),
                (1.7e6, 1.0e-2),
                (1.5e6, 5.2e-3),
            ],
        ),
        Curve::new(
            "dam-break-1d-dry",
            vec![(1.8e6, 6e-2), (1.6e6, 3.5e-2), (1.5e6, 2e-2)],
        ),
        Curve::new(
            "thacker-2d",
            vec![(9.0e5, 5e-3), (8.5e5, 2.4e-3), (8.0e5, 1.3e-3)],
        ),
        Curve::new("Fortran reference (thacker)", vec![(4.6e5, 1.3e-3)]),
    ];
    let p = dir.join("speed_error.png");
    let opts = SpeedErrorOptions {
        title: "Speed versus accuracy".into(),
        y_label: Some("L1 depth error (relative)".into()),
        ..Default::default()
    };
    plot_speed_error(&p, &series, &opts).unwrap();
    assert_eq!(png_size(&p), (1200, 800));
}

#[test]
fn bad_plot_inputs_are_errors() {
    let (_t, dir) = out_dir();
    let f = Frame::new(1, 0.0).with("x", vec![0.0]);
    let err = plot_profile_1d(dir.join("a.png"), &f, &ProfileOptions::default()).unwrap_err();
    assert!(err.to_string().contains("depth"), "{err}");
    let err = plot_speed_error(
        dir.join("b.png"),
        &[Curve::new("a", vec![(0.0, 1.0)])],
        &SpeedErrorOptions::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("b.png"), "{err}");
}
