//! PNG plots a person looks at: 1-D depth/velocity profiles (with an optional exact solution),
//! 2-D depth maps (coloured particles or a gridded field, with a colour bar), gauge time
//! series (with optional measured data) and a log-log speed-versus-error chart.
//!
//! Drawing uses `plotters` with its bitmap backend; text is rendered by `ab_glyph` (pure Rust)
//! with DejaVu Sans embedded in the binary (the `dejavu` crate), so neither building nor
//! drawing needs freetype, fontconfig or a system font. Each PNG is drawn to a temporary file and renamed into
//! place, so a half-drawn image never replaces a good one. Non-finite values are skipped.

use crate::atomic::sync_dir;
use crate::error::{io_err, OutputError, Result};
use crate::{Frame, Grid2, DRY_VALUE};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Image size in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlotSize {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

impl Default for PlotSize {
    /// 1200 × 800 px: readable on screen and in a report.
    fn default() -> Self {
        PlotSize {
            width: 1200,
            height: 800,
        }
    }
}

/// A named curve: `(x, y)` points in drawing order.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Legend label.
    pub label: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
}

impl Curve {
    /// Makes a curve.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Curve {
            label: label.into(),
            points,
        }
    }
}

/// Options for [`plot_profile_1d`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ProfileOptions {
    /// Title; the frame time is appended ("… — t = 1.000 s").
    pub title: String,
    /// Image size.
    pub size: PlotSize,
    /// Exact water-surface elevation b + d (m) against x (= exact depth on a flat bed at 0).
    pub exact_surface: Option<Vec<(f64, f64)>>,
    /// Exact velocity u (m/s) against x.
    pub exact_velocity: Option<Vec<(f64, f64)>>,
    /// Label of the exact curves in the legend (default "exact").
    pub exact_label: Option<String>,
    /// x axis (m); default: the data's range, padded. Give the domain, and the two ranges
    /// below, to draw every frame of a run on the same axes (an axis still widens to show
    /// a value outside it: nothing is clipped).
    pub x_range: Option<(f64, f64)>,
    /// Elevation axis (m) of the upper panel; default: the data's range, padded.
    pub elevation_range: Option<(f64, f64)>,
    /// Velocity axis (m/s) of the lower panel; default: the data's range, padded.
    pub velocity_range: Option<(f64, f64)>,
}

/// Options for [`plot_depth_map`] and [`plot_grid_map`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MapOptions {
    /// Title; for particle maps the frame time is appended.
    pub title: String,
    /// Image size.
    pub size: PlotSize,
    /// Colour scale range (min, max); default: the data range.
    pub range: Option<(f64, f64)>,
    /// Name of the coloured quantity with unit, default "depth (m)".
    pub quantity: Option<String>,
    /// Particles with depth at or below this are drawn grey (dry); default 0.
    pub dry_depth: f64,
    /// Map extent `((x_min, x_max), (y_min, y_max))` in metres for [`plot_depth_map`]
    /// (widened to equal x/y scale); default: the particles' extent, padded. Give the
    /// domain box to draw every frame of a run on the same axes.
    pub extent: Option<((f64, f64), (f64, f64))>,
}

/// Options for [`plot_gauges`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GaugePlotOptions {
    /// Overall title.
    pub title: String,
    /// Image size (the height is shared by the stacked panels).
    pub size: PlotSize,
    /// y-axis label with unit, e.g. "surface elevation (m)".
    pub y_label: String,
}

/// One panel of [`plot_gauges`]: a simulated series and optional measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct GaugePanel {
    /// Gauge name shown on the panel.
    pub name: String,
    /// Simulated (time s, value) series, drawn as a line.
    pub simulated: Vec<(f64, f64)>,
    /// Measured (time s, value) data, drawn as markers.
    pub measured: Option<Vec<(f64, f64)>>,
}

/// Options for [`plot_speed_error`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SpeedErrorOptions {
    /// Title.
    pub title: String,
    /// Image size.
    pub size: PlotSize,
    /// x label, default "particle-steps per second".
    pub x_label: Option<String>,
    /// y label, default "L1 depth error".
    pub y_label: Option<String>,
}

const FONT: &str = "sans-serif";

/// Registers the embedded DejaVu Sans as [`FONT`] once per process (plotters' ab_glyph text
/// path draws only registered fonts).
fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // the embedded font is a valid TrueType file: registration cannot fail on it
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];
const BED: RGBColor = RGBColor(140, 90, 40);

fn perr<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> OutputError + '_ {
    move |e| OutputError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Temporary PNG next to `path` (the extension must stay `.png` for the encoder).
fn tmp_png(path: &Path) -> PathBuf {
    let name = path
        .file_stem()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "plot".into());
    path.with_file_name(format!(".{name}.tmp.png"))
}

/// Draws into a temporary PNG with `draw`, then renames it to `path`.
fn render<F>(path: &Path, size: PlotSize, draw: F) -> Result<()>
where
    F: FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
{
    if size.width < 200 || size.height < 150 {
        return Err(OutputError::Invalid(format!(
            "plot size {}×{} px is too small to be readable (min 200×150) for {}",
            size.width,
            size.height,
            path.display()
        )));
    }
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(io_err("cannot create directory", dir))?;
        }
    }
    register_fonts();
    let tmp = tmp_png(path);
    let drawn = (|| {
        let root = BitMapBackend::new(&tmp, (size.width, size.height)).into_drawing_area();
        root.fill(&WHITE).map_err(perr(path))?;
        draw(&root)?;
        root.present().map_err(perr(path))
    })();
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(io_err("cannot rename into place", path))?;
    sync_dir(path);
    Ok(())
}

/// `fixed` when every finite value lies inside it, else the padded range of the values
/// widened to hold `fixed` too; the padded range of the values without `fixed`.
fn fixed_or_padded(fixed: Option<(f64, f64)>, vals: Vec<f64>) -> (f64, f64) {
    let Some((lo, hi)) = fixed.filter(|(lo, hi)| lo.is_finite() && hi.is_finite() && lo < hi)
    else {
        return padded_range(vals.into_iter());
    };
    if vals
        .iter()
        .filter(|v| v.is_finite())
        .all(|v| (lo..=hi).contains(v))
    {
        return (lo, hi);
    }
    let (a, b) = padded_range(vals.into_iter());
    (a.min(lo), b.max(hi))
}

/// (min, max) of the finite values, padded by 5 % (or ±1 / ±10 % when the range is empty):
/// the axis range every plot uses by default, public so that callers fixing an axis for a
/// whole run pick it the same way.
pub fn padded_range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * (hi.abs() + lo.abs()) || hi == lo {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// (min, max) of the finite values for a colour scale (no padding; a width when empty).
fn data_range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        padded_range([lo].into_iter())
    }
}

fn finite(points: &[(f64, f64)]) -> impl Iterator<Item = (f64, f64)> + '_ {
    points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
}

fn time_label(t: f64) -> String {
    format!("t = {t:.3} s")
}

fn title_with_time(title: &str, t: f64) -> String {
    if title.is_empty() {
        time_label(t)
    } else {
        format!("{title} — {}", time_label(t))
    }
}

/// 1-D profile of a frame: water surface (b + d) and bed in the upper panel, velocity in the
/// lower one, SPH particles as dots and the exact solution, when given, as a black line.
///
/// Needs columns `x`, `depth` and `u`; `elevation` (bed) is optional (0 when absent).
pub fn plot_profile_1d(path: impl AsRef<Path>, frame: &Frame, opts: &ProfileOptions) -> Result<()> {
    let path = path.as_ref();
    frame.validate()?;
    let x = frame.require("x")?;
    let d = frame.require("depth")?;
    let u = frame.require("u")?;
    let b = frame.column("elevation");
    let n = x.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| x[i].total_cmp(&x[j]));
    let surface: Vec<(f64, f64)> = order
        .iter()
        .map(|&i| (x[i], d[i] + b.map_or(0.0, |b| b[i])))
        .collect();
    let bed: Option<Vec<(f64, f64)>> = b.map(|b| order.iter().map(|&i| (x[i], b[i])).collect());
    let vel: Vec<(f64, f64)> = order.iter().map(|&i| (x[i], u[i])).collect();
    let exact_label = opts.exact_label.clone().unwrap_or_else(|| "exact".into());
    let size = opts.size_or_default();
    let title = title_with_time(&opts.title, frame.time);
    render(path, size, |root| {
        let root = root.titled(&title, (FONT, 28)).map_err(perr(path))?;
        let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 / 2);
        let mut ys: Vec<f64> = surface.iter().map(|p| p.1).collect();
        if let Some(bed) = &bed {
            ys.extend(bed.iter().map(|p| p.1));
        }
        if let Some(e) = &opts.exact_surface {
            ys.extend(e.iter().map(|p| p.1));
        }
        let mut xs: Vec<f64> = x.to_vec();
        for e in [&opts.exact_surface, &opts.exact_velocity]
            .into_iter()
            .flatten()
        {
            xs.extend(e.iter().map(|p| p.0));
        }
        let xr = fixed_or_padded(opts.x_range, xs);
        let yr = fixed_or_padded(opts.elevation_range, ys);
        let mut series = Vec::new();
        if let Some(bed) = &bed {
            series.push(Drawn::line("bed elevation b", bed.clone(), BED));
        }
        series.push(Drawn::dots(
            "SPH water surface b + d",
            surface.clone(),
            PALETTE[0],
        ));
        if let Some(e) = &opts.exact_surface {
            series.push(Drawn::line(&exact_label, e.clone(), BLACK));
        }
        panel(path, &top, xr, yr, "x (m)", "elevation (m)", &series)?;
        let mut vs: Vec<f64> = vel.iter().map(|p| p.1).collect();
        if let Some(e) = &opts.exact_velocity {
            vs.extend(e.iter().map(|p| p.1));
        }
        let vr = fixed_or_padded(opts.velocity_range, vs);
        let mut series = vec![Drawn::dots("SPH velocity u", vel.clone(), PALETTE[1])];
        if let Some(e) = &opts.exact_velocity {
            series.push(Drawn::line(&exact_label, e.clone(), BLACK));
        }
        panel(path, &bottom, xr, vr, "x (m)", "velocity u (m/s)", &series)
    })
}

impl ProfileOptions {
    fn size_or_default(&self) -> PlotSize {
        nonzero(self.size)
    }
}

fn nonzero(s: PlotSize) -> PlotSize {
    if s.width == 0 || s.height == 0 {
        PlotSize::default()
    } else {
        s
    }
}

/// A series to draw in a linear panel.
struct Drawn {
    label: String,
    points: Vec<(f64, f64)>,
    color: RGBColor,
    style: Style,
}

#[derive(Clone, Copy, PartialEq)]
enum Style {
    Line,
    Dots,
    Markers,
}

impl Drawn {
    fn line(label: &str, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Drawn {
            label: label.into(),
            points,
            color,
            style: Style::Line,
        }
    }
    fn dots(label: &str, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Drawn {
            label: label.into(),
            points,
            color,
            style: Style::Dots,
        }
    }
    fn markers(label: &str, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Drawn {
            label: label.into(),
            points,
            color,
            style: Style::Markers,
        }
    }
}

/// Tick-label formatter for a linear axis over `[lo, hi]`: enough decimals to tell ticks
/// apart, scientific notation for very large or small magnitudes.
fn axis_fmt(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let span = (hi - lo).abs().max(f64::MIN_POSITIVE);
    let m = lo.abs().max(hi.abs());
    let sci = m >= 1e5 || (m > 0.0 && m < 1e-3);
    let sci_digits = ((m / span).log10().ceil() + 1.0).clamp(1.0, 8.0) as usize;
    let decimals = (-(span / 10.0).log10()).ceil().clamp(0.0, 8.0) as usize;
    move |v: &f64| {
        if sci {
            format!("{v:.sci_digits$e}")
        } else {
            let s = format!("{v:.decimals$}");
            // Avoid "-0.0" tick labels.
            if s.trim_start_matches('-')
                .chars()
                .all(|c| c == '0' || c == '.')
            {
                s.trim_start_matches('-').to_string()
            } else {
                s
            }
        }
    }
}

/// One linear x–y panel with a mesh, axis labels and a legend. The y range gets 25 % extra
/// headroom so the legend (upper right) does not cover the data.
fn panel(
    path: &Path,
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    xr: (f64, f64),
    yr: (f64, f64),
    x_label: &str,
    y_label: &str,
    series: &[Drawn],
) -> Result<()> {
    let yr = (yr.0, yr.1 + 0.25 * (yr.1 - yr.0));
    let (xf, yf) = (axis_fmt(xr.0, xr.1), axis_fmt(yr.0, yr.1));
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(perr(path))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .label_style((FONT, 18))
        .axis_desc_style((FONT, 20))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(perr(path))?;
    for s in series {
        let c = s.color;
        match s.style {
            Style::Line => {
                chart
                    .draw_series(LineSeries::new(finite(&s.points), c.stroke_width(2)))
                    .map_err(perr(path))?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2))
                    });
            }
            Style::Dots => {
                let r = if s.points.len() > 2000 { 1 } else { 2 };
                chart
                    .draw_series(finite(&s.points).map(|p| Circle::new(p, r, c.filled())))
                    .map_err(perr(path))?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| Circle::new((x + 12, y), 4, c.filled()));
            }
            Style::Markers => {
                chart
                    .draw_series(finite(&s.points).map(|p| Cross::new(p, 5, c.stroke_width(2))))
                    .map_err(perr(path))?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| Cross::new((x + 12, y), 5, c.stroke_width(2)));
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 18))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(perr(path))?;
    Ok(())
}

/// A perceptually ordered colour scale (viridis, by linear interpolation of 9 anchors).
pub fn viridis(t: f64) -> RGBColor {
    const A: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 45, 123),
        (59, 82, 139),
        (44, 114, 142),
        (33, 145, 140),
        (40, 174, 128),
        (94, 201, 98),
        (173, 220, 48),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = t * (A.len() - 1) as f64;
    let k = (s.floor() as usize).min(A.len() - 2);
    let f = s - k as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    RGBColor(
        mix(A[k].0, A[k + 1].0),
        mix(A[k].1, A[k + 1].1),
        mix(A[k].2, A[k + 1].2),
    )
}

const DRY_GREY: RGBColor = RGBColor(200, 200, 200);

/// Splits `root` into the map area and a colour-bar strip, keeping the map's aspect ratio
/// equal to the data's (1 m in x = 1 m in y on screen).
fn map_layout<'a>(
    root: &DrawingArea<BitMapBackend<'a>, Shift>,
) -> (
    DrawingArea<BitMapBackend<'a>, Shift>,
    DrawingArea<BitMapBackend<'a>, Shift>,
) {
    let (w, _) = root.dim_in_pixel();
    let bar_w = 150.min(w / 4);
    root.split_horizontally(w - bar_w)
}

/// Adjusts x/y ranges so that the plot area has equal scales in x and y.
fn equal_aspect(xr: (f64, f64), yr: (f64, f64), px_w: f64, px_h: f64) -> ((f64, f64), (f64, f64)) {
    let (dx, dy) = (xr.1 - xr.0, yr.1 - yr.0);
    let scale = (dx / px_w).max(dy / px_h); // metres per pixel
    let (cx, cy) = (0.5 * (xr.0 + xr.1), 0.5 * (yr.0 + yr.1));
    let (hx, hy) = (0.5 * scale * px_w, 0.5 * scale * px_h);
    ((cx - hx, cx + hx), (cy - hy, cy + hy))
}

fn colour_bar(
    path: &Path,
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    range: (f64, f64),
    quantity: &str,
    show_dry: bool,
) -> Result<()> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(62)
        .margin_right(10)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, range.0..range.1)
        .map_err(perr(path))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .disable_x_axis()
        .y_desc(quantity)
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(perr(path))?;
    let steps = 200;
    let h = (range.1 - range.0) / steps as f64;
    chart
        .draw_series((0..steps).map(|k| {
            let y0 = range.0 + k as f64 * h;
            Rectangle::new(
                [(0.0, y0), (1.0, y0 + h)],
                viridis((k as f64 + 0.5) / steps as f64).filled(),
            )
        }))
        .map_err(perr(path))?;
    if show_dry {
        area.draw(&Text::new(
            "grey: dry",
            (10, area.dim_in_pixel().1 as i32 - 30),
            (FONT, 16),
        ))
        .map_err(perr(path))?;
    }
    Ok(())
}

/// 2-D map of a frame: each particle a dot coloured by depth (or another column), with a
/// colour bar, axes in metres at equal scale, dry particles in grey.
///
/// Needs `x`, `y` and the coloured column (`depth` unless [`MapOptions::quantity`] names
/// another — the column name is the part before the first space, e.g. "speed (m/s)").
pub fn plot_depth_map(path: impl AsRef<Path>, frame: &Frame, opts: &MapOptions) -> Result<()> {
    let path = path.as_ref();
    frame.validate()?;
    let x = frame.require("x")?;
    let y = frame.require("y")?;
    let quantity = opts.quantity.clone().unwrap_or_else(|| "depth (m)".into());
    let col_name = quantity
        .split_whitespace()
        .next()
        .unwrap_or("depth")
        .to_string();
    let q = frame.require(&col_name)?;
    let depth = frame.column("depth");
    let wet = |i: usize| depth.map_or(true, |d| d[i] > opts.dry_depth);
    let range = opts
        .range
        .unwrap_or_else(|| data_range((0..q.len()).filter(|&i| wet(i)).map(|i| q[i])));
    let size = nonzero(opts.size);
    let title = title_with_time(&opts.title, frame.time);
    let n = x.len();
    render(path, size, |root| {
        let root = root.titled(&title, (FONT, 28)).map_err(perr(path))?;
        let (map, bar) = map_layout(&root);
        let (mw, mh) = map.dim_in_pixel();
        let (xl, yl) = (80.0, 50.0);
        let (xr0, yr0) = match opts.extent {
            Some((xe, ye)) if xe.1 > xe.0 && ye.1 > ye.0 => (xe, ye),
            _ => (
                padded_range(x.iter().copied()),
                padded_range(y.iter().copied()),
            ),
        };
        let (xr, yr) = equal_aspect(xr0, yr0, mw as f64 - xl - 24.0, mh as f64 - yl - 24.0);
        let mut chart = ChartBuilder::on(&map)
            .margin(12)
            .x_label_area_size(yl as u32)
            .y_label_area_size(xl as u32)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(perr(path))?;
        let (xf, yf) = (axis_fmt(xr.0, xr.1), axis_fmt(yr.0, yr.1));
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .x_label_formatter(&xf)
            .y_label_formatter(&yf)
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 20))
            .light_line_style(RGBColor(240, 240, 240))
            .draw()
            .map_err(perr(path))?;
        // Dot radius: about half the mean particle spacing on screen, 1..6 px.
        let px_per_m = (mw as f64 - xl - 24.0) / (xr.1 - xr.0);
        let area = (xr0.1 - xr0.0) * (yr0.1 - yr0.0);
        let (px0, py0) = (
            padded_range(x.iter().copied()),
            padded_range(y.iter().copied()),
        );
        let area = area.min((px0.1 - px0.0) * (py0.1 - py0.0));
        let spacing = if n > 0 { (area / n as f64).sqrt() } else { 1.0 };
        let r = (0.6 * spacing * px_per_m).clamp(1.0, 6.0) as i32;
        let span = (range.1 - range.0).max(f64::MIN_POSITIVE);
        chart
            .draw_series(
                (0..n)
                    .filter(|&i| x[i].is_finite() && y[i].is_finite())
                    .map(|i| {
                        let c = if wet(i) && q[i].is_finite() {
                            viridis((q[i] - range.0) / span)
                        } else {
                            DRY_GREY
                        };
                        Circle::new((x[i], y[i]), r, c.filled())
                    }),
            )
            .map_err(perr(path))?;
        colour_bar(path, &bar, range, &quantity, depth.is_some())
    })
}

/// 2-D map of a gridded field (e.g. the depth grid written to Surfer): each node a filled
/// cell coloured by value, [`DRY_VALUE`] nodes left white, with a colour bar.
pub fn plot_grid_map(path: impl AsRef<Path>, grid: &Grid2, opts: &MapOptions) -> Result<()> {
    let path = path.as_ref();
    if grid.values.len() != grid.nx * grid.ny || grid.nx == 0 || grid.ny == 0 {
        return Err(OutputError::Invalid(format!(
            "grid has {} values, expected nx·ny = {}·{} > 0",
            grid.values.len(),
            grid.nx,
            grid.ny
        )));
    }
    let has = |v: f64| v.is_finite() && v != DRY_VALUE;
    let range = opts
        .range
        .unwrap_or_else(|| data_range(grid.values.iter().copied().filter(|&v| has(v))));
    let quantity = opts.quantity.clone().unwrap_or_else(|| "depth (m)".into());
    let size = nonzero(opts.size);
    let title = if opts.title.is_empty() {
        "gridded field".to_string()
    } else {
        opts.title.clone()
    };
    render(path, size, |root| {
        let root = root.titled(&title, (FONT, 28)).map_err(perr(path))?;
        let (map, bar) = map_layout(&root);
        let (mw, mh) = map.dim_in_pixel();
        let (hx, hy) = (
            0.5 * grid.dx,
            0.5 * if grid.ny > 1 { grid.dy } else { grid.dx },
        );
        let xr0 = (grid.x0 - hx, grid.x0 + (grid.nx - 1) as f64 * grid.dx + hx);
        let yr0 = (grid.y0 - hy, grid.y0 + (grid.ny - 1) as f64 * grid.dy + hy);
        let (xr, yr) = equal_aspect(xr0, yr0, mw as f64 - 104.0, mh as f64 - 74.0);
        let mut chart = ChartBuilder::on(&map)
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(perr(path))?;
        let (xf, yf) = (axis_fmt(xr.0, xr.1), axis_fmt(yr.0, yr.1));
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .x_label_formatter(&xf)
            .y_label_formatter(&yf)
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 20))
            .disable_mesh()
            .draw()
            .map_err(perr(path))?;
        let span = (range.1 - range.0).max(f64::MIN_POSITIVE);
        chart
            .draw_series(
                (0..grid.ny)
                    .flat_map(|j| (0..grid.nx).map(move |i| (i, j)))
                    .filter_map(|(i, j)| {
                        let v = grid.get(i, j);
                        if !has(v) {
                            return None;
                        }
                        let (cx, cy) = grid.node(i, j);
                        Some(Rectangle::new(
                            [(cx - hx, cy - hy), (cx + hx, cy + hy)],
                            viridis((v - range.0) / span).filled(),
                        ))
                    }),
            )
            .map_err(perr(path))?;
        colour_bar(path, &bar, range, &quantity, false)
    })
}

/// Gauge time series: one stacked panel per gauge, the simulation as a line and measured
/// data, when given, as crosses; time in seconds on the x axis.
pub fn plot_gauges(
    path: impl AsRef<Path>,
    panels: &[GaugePanel],
    opts: &GaugePlotOptions,
) -> Result<()> {
    let path = path.as_ref();
    if panels.is_empty() {
        return Err(OutputError::Invalid(format!(
            "no gauges to plot in {}",
            path.display()
        )));
    }
    let size = nonzero(opts.size);
    let y_label = if opts.y_label.is_empty() {
        "value".to_string()
    } else {
        opts.y_label.clone()
    };
    let title = if opts.title.is_empty() {
        "gauges".to_string()
    } else {
        opts.title.clone()
    };
    let all_t = panels.iter().flat_map(|p| {
        p.simulated
            .iter()
            .chain(p.measured.iter().flatten())
            .map(|q| q.0)
    });
    let tr = padded_range(all_t);
    render(path, size, |root| {
        let root = root.titled(&title, (FONT, 28)).map_err(perr(path))?;
        let areas = root.split_evenly((panels.len(), 1));
        for (p, area) in panels.iter().zip(&areas) {
            let ys = p
                .simulated
                .iter()
                .chain(p.measured.iter().flatten())
                .map(|q| q.1);
            let yr = padded_range(ys);
            let label = if p.measured.is_some() {
                format!("{} simulated", p.name)
            } else {
                p.name.clone()
            };
            let mut series = vec![Drawn::line(&label, p.simulated.clone(), PALETTE[0])];
            if let Some(m) = &p.measured {
                series.push(Drawn::markers(
                    &format!("{} measured", p.name),
                    m.clone(),
                    PALETTE[1],
                ));
            }
            panel(path, area, tr, yr, "time (s)", &y_label, &series)?;
        }
        Ok(())
    })
}

/// Tick label for a log axis: `2e5`, `1e-3`; mantissas other than 1, 2 and 5 are left
/// blank so the axis stays readable.
fn log_label(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    let e = v.log10().floor();
    let m = v / 10f64.powf(e);
    let m_round = m.round();
    if (m - m_round).abs() > 1e-6 * m || ![1.0, 2.0, 5.0].contains(&m_round) {
        return String::new();
    }
    format!("{}e{}", m_round as i64, e as i64)
}

/// Log-log chart of speed (particle-steps per second) against error, one labelled series per
/// case (points joined in the given order, e.g. by resolution). Non-positive values, which a
/// log axis cannot show, are skipped.
pub fn plot_speed_error(
    path: impl AsRef<Path>,
    series: &[Curve],
    opts: &SpeedErrorOptions,
) -> Result<()> {
    let path = path.as_ref();
    let pos = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite() && p.0 > 0.0 && p.1 > 0.0;
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(pos)
        .collect();
    if pts.is_empty() {
        return Err(OutputError::Invalid(format!(
            "no positive (speed, error) points to plot in {}",
            path.display()
        )));
    }
    let log_range = |vals: Vec<f64>| {
        let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (l, h) = (lo.log10().floor(), hi.log10().ceil());
        let h = if h <= l { l + 1.0 } else { h };
        // A hair wider than the decades so the end labels are drawn.
        (10f64.powf(l) * 0.999, 10f64.powf(h) * 1.001)
    };
    let xr = log_range(pts.iter().map(|p| p.0).collect());
    let yr = log_range(pts.iter().map(|p| p.1).collect());
    let x_label = opts
        .x_label
        .clone()
        .unwrap_or_else(|| "particle-steps per second".into());
    let y_label = opts
        .y_label
        .clone()
        .unwrap_or_else(|| "L1 depth error".into());
    let title = if opts.title.is_empty() {
        "speed versus error".to_string()
    } else {
        opts.title.clone()
    };
    render(path, nonzero(opts.size), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(&title, (FONT, 28))
            .margin(16)
            .x_label_area_size(55)
            .y_label_area_size(90)
            .build_cartesian_2d((xr.0..xr.1).log_scale(), (yr.0..yr.1).log_scale())
            .map_err(perr(path))?;
        chart
            .configure_mesh()
            .x_desc(x_label.as_str())
            .y_desc(y_label.as_str())
            .x_labels(60)
            .y_labels(60)
            .x_label_formatter(&|v| log_label(*v))
            .y_label_formatter(&|v| log_label(*v))
            .max_light_lines(0)
            .bold_line_style(RGBColor(225, 225, 225))
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 20))
            .draw()
            .map_err(perr(path))?;
        for (k, s) in series.iter().enumerate() {
            let c = PALETTE[k % PALETTE.len()];
            let p: Vec<(f64, f64)> = s.points.iter().copied().filter(pos).collect();
            chart
                .draw_series(LineSeries::new(p.clone(), c.stroke_width(2)))
                .map_err(perr(path))?;
            chart
                .draw_series(p.iter().map(|&q| Circle::new(q, 6, c.filled())))
                .map_err(perr(path))?
                .label(s.label.as_str())
                .legend(move |(x, y)| Circle::new((x + 12, y), 6, c.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 18))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(perr(path))?;
        Ok(())
    })
}
