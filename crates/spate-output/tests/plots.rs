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
        ..Default::default()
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

// ---------------------------------------------------------------------------------------
// Plots checked by their pixels: the PNGs are decoded and the colours a reader relies on
// (the curves, the water, the dry ground, the colour bar) are looked for where they belong.

/// A decoded RGB image.
struct Img {
    w: usize,
    h: usize,
    px: Vec<[u8; 3]>,
}

impl Img {
    fn open(path: &Path) -> Img {
        let file = std::fs::File::open(path).unwrap();
        let mut reader = png::Decoder::new(file).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        let step = match info.color_type {
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            c => panic!("{}: unexpected colour type {c:?}", path.display()),
        };
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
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
    /// Mean column of the pixels near `c` in columns `xs` and rows `ys` (None if none).
    fn mean_x(
        &self,
        xs: std::ops::Range<usize>,
        ys: std::ops::Range<usize>,
        c: [u8; 3],
        tol: u8,
    ) -> Option<f64> {
        let near = |p: [u8; 3]| (0..3).all(|k| p[k].abs_diff(c[k]) <= tol);
        let (mut n, mut s) = (0usize, 0usize);
        for y in ys {
            for x in xs.clone() {
                if near(self.at(x, y)) {
                    n += 1;
                    s += x;
                }
            }
        }
        (n > 0).then(|| s as f64 / n as f64)
    }
}

const SPH_SURFACE: [u8; 3] = [31, 119, 180];
const SPH_VELOCITY: [u8; 3] = [214, 39, 40];
const BED_BROWN: [u8; 3] = [140, 90, 40];
const BLACK: [u8; 3] = [0, 0, 0];
const DRY: [u8; 3] = [200, 200, 200];
const VIRIDIS_LOW: [u8; 3] = [68, 1, 84];
const VIRIDIS_HIGH: [u8; 3] = [253, 231, 37];

fn ritter_frame() -> Frame {
    let n = 400;
    let x: Vec<f64> = (0..n).map(|i| -20.0 + 50.0 * i as f64 / n as f64).collect();
    let d: Vec<f64> = x
        .iter()
        .map(|&x| (ritter(x + 0.3, 1.0).0 * 0.98).max(0.0))
        .collect();
    let u: Vec<f64> = x.iter().map(|&x| ritter(x + 0.3, 1.0).1 * 0.97).collect();
    Frame::new(1, 1.0)
        .with("x", x)
        .with("u", u)
        .with("depth", d)
        .with("elevation", vec![0.0; n])
}

#[test]
fn profile_pixels_show_the_sph_and_exact_curves_in_their_panels() {
    let (_t, dir) = out_dir();
    let frame = ritter_frame();
    let ex: Vec<f64> = (0..=1000)
        .map(|i| -20.0 + 50.0 * i as f64 / 1000.0)
        .collect();
    let with = ProfileOptions {
        title: "Dry dam break (Ritter)".into(),
        exact_surface: Some(ex.iter().map(|&x| (x, ritter(x, 1.0).0)).collect()),
        exact_velocity: Some(ex.iter().map(|&x| (x, ritter(x, 1.0).1)).collect()),
        exact_label: Some("exact (Ritter)".into()),
        ..Default::default()
    };
    let without = ProfileOptions {
        title: "Dry dam break (Ritter)".into(),
        ..Default::default()
    };
    let (pa, pb) = (
        dir.join("pixels_profile_exact.png"),
        dir.join("pixels_profile_plain.png"),
    );
    plot_profile_1d(&pa, &frame, &with).unwrap();
    plot_profile_1d(&pb, &frame, &without).unwrap();
    let (a, b) = (Img::open(&pa), Img::open(&pb));
    assert_eq!((a.w, a.h), (1200, 800));
    let (top, bottom) = (0..a.h / 2, a.h / 2..a.h);
    // SPH surface dots (blue) in the upper panel only, velocity dots (red) in the lower.
    assert!(
        a.count(0..a.w, top.clone(), SPH_SURFACE, 2) > 2000,
        "surface dots"
    );
    assert!(a.count(0..a.w, bottom.clone(), SPH_SURFACE, 2) < 100);
    assert!(
        a.count(0..a.w, bottom.clone(), SPH_VELOCITY, 2) > 2000,
        "velocity dots"
    );
    assert!(a.count(0..a.w, top.clone(), SPH_VELOCITY, 2) < 100);
    // The bed line (brown) in the upper panel.
    assert!(a.count(0..a.w, top.clone(), BED_BROWN, 2) > 500, "bed line");
    // The exact curves (black lines) add many black pixels to both panels.
    for rows in [top, bottom] {
        let (ka, kb) = (
            a.count(0..a.w, rows.clone(), BLACK, 40),
            b.count(0..b.w, rows.clone(), BLACK, 40),
        );
        assert!(
            ka > kb + 1500,
            "exact curve: {ka} black pixels with, {kb} without"
        );
    }
}

/// A 2-D frame: a wet strip (x < 10 m, depth `d`) and a dry one (x ≥ 10 m).
fn half_wet_frame(t: f64, d: f64) -> Frame {
    let (mut x, mut y, mut depth) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..40 {
        for j in 0..20 {
            x.push(i as f64 * 0.5);
            y.push(j as f64 * 0.5);
            depth.push(if i < 20 { d } else { 0.0 });
        }
    }
    Frame::new(2, t)
        .with("x", x)
        .with("y", y)
        .with("depth", depth)
}

#[test]
fn depth_map_pixels_wet_where_water_dry_where_not_and_a_fixed_colour_bar() {
    let (_t, dir) = out_dir();
    let opts = MapOptions {
        title: "half wet".into(),
        range: Some((0.0, 2.0)),
        ..Default::default()
    };
    // At the top of the scale the water is yellow; at a quarter of it, dark blue-green.
    let (pa, pb) = (dir.join("pixels_map_a.png"), dir.join("pixels_map_b.png"));
    plot_depth_map(&pa, &half_wet_frame(0.0, 2.0), &opts).unwrap();
    plot_depth_map(&pb, &half_wet_frame(7.5, 0.5), &opts).unwrap();
    let (a, b) = (Img::open(&pa), Img::open(&pb));
    let bar_x = a.w - 150; // the colour bar strip (see map_layout)
    let rows = 60..a.h - 60;
    let wet_a = a.count(0..bar_x, rows.clone(), VIRIDIS_HIGH, 3);
    let dry_a = a.count(0..bar_x, rows.clone(), DRY, 0);
    assert!(
        wet_a > 20_000 && dry_a > 20_000,
        "wet {wet_a}, dry {dry_a} px"
    );
    let (xw, xd) = (
        a.mean_x(0..bar_x, rows.clone(), VIRIDIS_HIGH, 3).unwrap(),
        a.mean_x(0..bar_x, rows.clone(), DRY, 0).unwrap(),
    );
    assert!(
        xw < xd,
        "water (x < 10 m) drawn left of the dry ground: {xw} vs {xd}"
    );
    // Depth 0.5 of a 0..2 scale is not the top colour, and the map holds no yellow.
    assert!(b.count(0..bar_x, rows.clone(), VIRIDIS_HIGH, 3) < 50);
    let quarter = [59, 82, 139]; // viridis(0.25)
    assert!(
        b.count(0..bar_x, rows.clone(), quarter, 3) > 20_000,
        "0.5 m of 2 m"
    );
    // The colour bar shows both ends of the scale and is the same picture in both frames
    // (same range → frames can be compared); the titles (with the time) differ.
    assert!(a.count(bar_x..a.w, rows.clone(), VIRIDIS_LOW, 3) > 50);
    assert!(a.count(bar_x..a.w, rows.clone(), VIRIDIS_HIGH, 3) > 50);
    let strip = |m: &Img| -> Vec<[u8; 3]> {
        (50..m.h)
            .flat_map(|y| (bar_x..m.w).map(move |x| (x, y)))
            .map(|(x, y)| m.at(x, y))
            .collect()
    };
    assert!(strip(&a) == strip(&b), "colour bar differs between frames");
    let title = |m: &Img| -> Vec<[u8; 3]> {
        (0..40)
            .flat_map(|y| (0..m.w).map(move |x| (x, y)))
            .map(|(x, y)| m.at(x, y))
            .collect()
    };
    assert!(title(&a) != title(&b), "the title shows the time");
}

#[test]
fn gauge_plot_pixels_show_a_line_in_every_panel() {
    let (_t, dir) = out_dir();
    let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.1).collect();
    let panels: Vec<GaugePanel> = (0..3)
        .map(|g| GaugePanel {
            name: format!("G{}", g + 1),
            simulated: t.iter().map(|&t| (t, (t + g as f64).sin())).collect(),
            measured: None,
        })
        .collect();
    let p = dir.join("pixels_gauges.png");
    let opts = GaugePlotOptions {
        title: "gauges".into(),
        y_label: "surface elevation b + d (m)".into(),
        ..Default::default()
    };
    plot_gauges(&p, &panels, &opts).unwrap();
    let m = Img::open(&p);
    let title = 40;
    let ph = (m.h - title) / 3;
    for k in 0..3 {
        let rows = title + k * ph..title + (k + 1) * ph;
        let n = m.count(0..m.w, rows, SPH_SURFACE, 2);
        assert!(n > 1500, "panel {k}: {n} px of the simulated line");
    }
}

/// A Ritter profile frame at time `t`, depth and velocity times `scale` (a later, lower
/// frame), 400 particles on [−20, 30] m.
fn scaled_ritter_frame(t: f64, scale: f64) -> Frame {
    let n = 400;
    let x: Vec<f64> = (0..n).map(|i| -20.0 + 50.0 * i as f64 / n as f64).collect();
    let d: Vec<f64> = x.iter().map(|&x| scale * ritter(x, t).0).collect();
    let u: Vec<f64> = x.iter().map(|&x| scale * ritter(x, t).1).collect();
    Frame::new(1, t)
        .with("x", x)
        .with("u", u)
        .with("depth", d)
        .with("elevation", vec![0.0; n])
}

#[test]
fn profiles_with_fixed_axes_share_them_across_frames() {
    let (_t, dir) = out_dir();
    let fixed = ProfileOptions {
        title: "Ritter".into(),
        x_range: Some((-20.0, 30.0)),
        elevation_range: Some((-0.5, 10.5)),
        velocity_range: Some((-1.0, 20.0)),
        ..Default::default()
    };
    let free = ProfileOptions {
        title: "Ritter".into(),
        ..Default::default()
    };
    // the tick labels left of both panels, below the title (which carries the time)
    let axes = |p: &Path| {
        let img = Img::open(p);
        let strip: Vec<[u8; 3]> = (60..img.h)
            .flat_map(|y| (0..70).map(move |x| (x, y)))
            .map(|(x, y)| img.at(x, y))
            .collect();
        strip
    };
    let mut strips = Vec::new();
    for (name, opts) in [("fixed", &fixed), ("free", &free)] {
        for scale in [1.0, 0.5] {
            let p = dir.join(format!("profile_{name}_{scale}.png"));
            plot_profile_1d(&p, &scaled_ritter_frame(1.0, scale), opts).unwrap();
            strips.push(axes(&p));
        }
    }
    assert!(strips[0] == strips[1], "fixed axes changed between frames");
    // the data ranges differ between the frames: without fixed
    // axes the tick labels differ, so the comparison above can fail
    assert!(strips[2] != strips[3], "free axes did not follow the data");
    // a value outside a fixed axis widens it: nothing is clipped away
    let mut tight = fixed.clone();
    tight.velocity_range = Some((0.0, 1.0));
    let p = dir.join("profile_tight.png");
    plot_profile_1d(&p, &scaled_ritter_frame(1.0, 0.5), &tight).unwrap();
    assert!(axes(&p) != strips[1]);
}
