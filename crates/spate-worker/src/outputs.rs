//! The per-scene outputs besides the CSV frames: ParaView VTU/PVD, Surfer DSAA grids,
//! SWE-SPHysics `PART_nnnn`/`DT`, gauges and PNG plots, each switched on in the scene's
//! `output` section.
//!
//! [`Outputs`] is opened once per attempt. Every series resumes at the frame index stored in
//! the checkpoint (`state.next_output`), so a run stopped and resumed ends with the same
//! files, rows and frame numbers as a run never stopped. The CSV frames stay with the
//! driver's [`spate_output::FrameWriter`].
//!
//! ## Files (under the run's `output/` folder)
//!
//! | option | files |
//! |---|---|
//! | `vtk` | `fluid_000012.vtu` per frame, `fluid.pvd`, `bottom.vtu` (bed scenes) |
//! | `surfer_grid` | `GRD_d0013`, `GRD_u0013`, `GRD_v0013` (frame 12; numbered from 1 like the PART files) |
//! | `swe_sphysics` | `PART_0013` (frame 12), `DT` (one `t Δt` line per PART file, Δt = the step that led to the frame, 0 for frame 0) |
//! | `gauges` | `gauges.csv`, `gauges_positions.csv` |
//! | `plots` | `plots/profile_000012.png` (1-D) or `plots/depth_000012.png` (2-D), `plots/gauges.png` at the end |
//!
//! ## Gauge sampling
//!
//! Gauge rows sit exactly at the gauge times `t_k = k·gauge_interval` (`k` an integer,
//! `t_k` computed as `k as f64 * interval`, never accumulated), `k = 0, 1, …` while
//! `t_k` ≤ the end time. The solver does not cut its steps at gauge times, so the row at
//! `t_k` is the linear interpolation in time between the samples of the two states around
//! it: the state after the last step with `t_a < t_k` and the first with `t_b ≥ t_k`,
//! `f(t_k) = f_a + (t_k − t_a)/(t_b − t_a)·(f_b − f_a)`, each of depth, surface, u and v
//! separately. When `t_b = t_k` (a step that lands on it, as every step that ends at a frame
//! time does) the row is the sample of that state exactly. A step that passes several gauge
//! times gives one row for each, all interpolated between the same two samples.
//!
//! The state after every step is therefore sampled (O(particles × gauges), a small fraction
//! of a step) and the latest sample kept. Nothing else needs to be persisted: the
//! checkpoint's state *is* the state before the next gauge time, so on resume its sample is
//! recomputed from the loaded state — the same function of the same bits — the gauge file is
//! cut back to the rows at or before the checkpoint's time, and the rows continue with the
//! first `t_k` after it. A resumed run ends with the same rows and bytes as a run never
//! stopped.
//!
//! Values at a gauge are Shepard sums over the fluid particles that reach it (each with its
//! own smoothing length, support 2h): `f = Σ V_j f_j W(r_j, h_j) / Σ V_j W(r_j, h_j)` with
//! `V = m/ρ` for depth, surface b + d, u and v. A gauge that no particle reaches is dry:
//! depth 0, velocity 0, surface = the bed elevation there.
//!
//! ## Colour scale and axes of the plots
//!
//! The 2-D depth maps of a run share one colour scale: from 0 to the largest depth of the
//! scene's initial state, rounded up to 1, 2, 2.5 or 5 × 10ⁿ m (see [`depth_scale`]); depths
//! above it are drawn in the top colour. The 1-D profiles share their axes ([`PlotScales`]).
//! Both are computed from the initial state the scene builds, so they are the same in every
//! attempt of a run.

use std::path::{Path, PathBuf};

use spate_output::plot::{
    padded_range, plot_depth_map, plot_gauges, plot_profile_1d, GaugePanel, GaugePlotOptions,
    MapOptions, ProfileOptions,
};
use spate_output::{
    read_gauges, shepard_grid, write_grd_set, Frame, Gauge, GaugeResume, GaugeSample, GaugeWriter,
    GridSpec, OutputError, PartOptions, PartWriter, ShepardInput, VtuOptions, VtuSeries,
};
use spate_scene::{Bed, FluidRegion, Scene};
use spate_sph::kernel::w;
use spate_sph::{State, Vector};
use tracing::warn;

/// Result alias of this module (errors name the file concerned).
pub type Result<T> = std::result::Result<T, OutputError>;

/// Name of the ParaView series: `fluid_NNNNNN.vtu` and `fluid.pvd`.
pub const VTU_SERIES: &str = "fluid";
/// The gauge file in the output folder.
pub const GAUGE_FILE: &str = "gauges.csv";
/// The folder of the PNG plots inside the output folder.
pub const PLOT_DIR: &str = "plots";
/// Shepard weight sum at or below which a grid node is dry (−9999), as in the reference.
pub const GRID_MIN_WEIGHT: f64 = 0.5;

/// The gauges of a run and where their sampling stands.
#[derive(Debug)]
struct Gauges {
    writer: GaugeWriter,
    points: Vec<[f64; 2]>,
    /// Bed elevation at each gauge (the surface of a dry gauge).
    bed: Vec<f64>,
    interval: f64,
    rho_w: f64,
    /// Index `k` of the next gauge time `k·interval` to write.
    next_k: u64,
    /// Time and gauge samples of the latest state seen (the state before the next gauge
    /// time once a step passes it).
    prev: (f64, Vec<GaugeSample>),
}

/// The 1-D dam-break exact solution drawn over the profile plots.
#[derive(Debug, Clone)]
struct Overlay {
    exact: spate_exact::DamBreak,
    x_min: f64,
    x_max: f64,
    label: String,
}

impl Overlay {
    /// The exact `(x, (surface, u))` at 801 points across the domain at time `t`.
    fn sample(&self, t: f64) -> Vec<(f64, (f64, f64))> {
        let n = 800;
        (0..=n)
            .map(|i| {
                let x = self.x_min + (self.x_max - self.x_min) * i as f64 / n as f64;
                (x, self.exact.state(x, t))
            })
            .collect()
    }
}

/// The outputs of one attempt, opened from the scene's `output` section.
#[derive(Debug)]
pub struct Outputs {
    dir: PathBuf,
    dim: usize,
    title: String,
    vtu: Option<VtuSeries>,
    grid: Option<GridSpec>,
    part: Option<PartWriter>,
    gauges: Option<Gauges>,
    /// Gauge positions (x, y), for the gauge plot's panel names.
    gauge_at: Vec<[f64; 2]>,
    plots: bool,
    overlay: Option<Overlay>,
    /// Colour scale of the 2-D depth maps and axes of the 1-D profiles, the same for every
    /// frame of the run.
    scales: PlotScales,
    /// x axis of the 1-D profiles: the scene's domain, the same for every frame.
    x_range: Option<(f64, f64)>,
    /// Axes of the 2-D depth maps: the scene's domain box, the same for every frame.
    extent: Option<((f64, f64), (f64, f64))>,
    /// Frames written so far (the next frame's index).
    next_frame: u64,
}

/// The gauge time `t_k = k·interval` (from the integer `k`, never accumulated).
fn gauge_time(k: u64, interval: f64) -> f64 {
    k as f64 * interval
}

/// The smallest `k` with `gauge_time(k) > t` (`strict`) or `≥ t`.
fn first_gauge_k(t: f64, interval: f64, strict: bool) -> u64 {
    let after = |k: u64| {
        let tk = gauge_time(k, interval);
        if strict {
            tk > t
        } else {
            tk >= t
        }
    };
    let mut k = (t / interval).floor().max(0.0) as u64;
    while k > 0 && after(k - 1) {
        k -= 1;
    }
    while !after(k) {
        k += 1;
    }
    k
}

/// The gauge values at `t` between the samples `a` (at `ta`) and `b` (at `tb`), with
/// `ta < t ≤ tb`: linear in time, and `b` itself (same bits) when `t = tb`.
fn interpolate(
    (ta, a): (f64, &[GaugeSample]),
    (tb, b): (f64, &[GaugeSample]),
    t: f64,
) -> Vec<GaugeSample> {
    if t >= tb || tb <= ta {
        return b.to_vec();
    }
    if t <= ta {
        return a.to_vec();
    }
    let w = (t - ta) / (tb - ta);
    let lerp = |x: f64, y: f64| x + w * (y - x);
    a.iter()
        .zip(b)
        .map(|(a, b)| GaugeSample {
            depth: lerp(a.depth, b.depth),
            surface: lerp(a.surface, b.surface),
            u: lerp(a.u, b.u),
            v: lerp(a.v, b.v),
        })
        .collect()
}

/// Fixed plot axes of a run, from the scene's initial state (which every attempt rebuilds):
/// every frame of a run is drawn on the same axes, and a resumed run draws the same pictures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotScales {
    /// Colour scale of the 2-D depth maps ([`depth_scale`]).
    pub depth: (f64, f64),
    /// Elevation axis of the 1-D profiles: the lowest bed to the highest surface, padded 5 %
    /// ([`padded_range`], as the plots pad their own axes).
    pub elevation: (f64, f64),
    /// Velocity axis of the 1-D profiles: the initial velocities and 0, widened on both sides
    /// by `2√(g·d_max)`, the front speed of a dam break onto a dry bed (the fastest a flow
    /// from these depths reaches). A 1-D dam break with an exact overlay uses the exact
    /// solution's range at the end time instead.
    pub velocity: (f64, f64),
}

/// The [`PlotScales`] of a run whose initial state is `initial`.
pub fn plot_scales<const D: usize>(initial: &State<D>, rho_w: f64, g: f64) -> PlotScales {
    let f = &initial.fluid;
    let depth_max = f
        .rho
        .iter()
        .map(|r| r / rho_w)
        .filter(|d| d.is_finite())
        .fold(0.0_f64, f64::max);
    // the bed at the particles as the frames give it (the flat bed's elevation without
    // bottom particles), and the bottom particles themselves (dry ground too)
    let at_particles: Vec<f64> = if initial.bottom.is_some() && f.bed.len() == f.len() {
        f.bed.clone()
    } else {
        vec![initial.flat_elevation; f.len()]
    };
    let surface: Vec<f64> = at_particles
        .iter()
        .zip(&f.rho)
        .map(|(b, r)| b + r / rho_w)
        .collect();
    let bed = at_particles.into_iter().chain(
        initial
            .bottom
            .iter()
            .flat_map(|b| b.elevation.iter().copied()),
    );
    let c = 2.0 * (g * depth_max).sqrt();
    let (u_lo, u_hi) =
        f.v.iter()
            .map(|v| v[0])
            .filter(|u| u.is_finite())
            .fold((0.0_f64, 0.0_f64), |(a, b), u| (a.min(u), b.max(u)));
    PlotScales {
        depth: depth_scale(initial, rho_w),
        elevation: padded_range(bed.chain(surface)),
        velocity: (u_lo - c, u_hi + c),
    }
}

/// The colour scale of a run's 2-D depth maps: `(0, top)` with `top` the largest depth of
/// `initial` (the scene's initial state) rounded up to 1, 2, 2.5 or 5 × 10ⁿ m (or down, by
/// under 1 %); `(0, 1)` for a state without water.
pub fn depth_scale<const D: usize>(initial: &State<D>, rho_w: f64) -> (f64, f64) {
    let max = initial
        .fluid
        .rho
        .iter()
        .map(|r| r / rho_w)
        .filter(|d| d.is_finite())
        .fold(0.0_f64, f64::max);
    (0.0, nice_ceil(max))
}

/// The smallest of 1, 2, 2.5, 5 × 10ⁿ at or above `x`, or within 1 % below it (the depth
/// solve's tolerance makes a 0.1 m block 0.1003 m deep; its scale should end at 0.1 m, and
/// clipping by under 1 % is invisible); 1 for `x ≤ 0` or non-finite.
fn nice_ceil(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let e = (x * 0.99).log10().floor();
    let p = 10f64.powi(e as i32);
    for m in [1.0, 2.0, 2.5, 5.0, 10.0] {
        if m * p >= x * 0.99 {
            return m * p;
        }
    }
    10.0 * p
}

fn point<const D: usize>(p: &Vector<D>) -> [f64; 2] {
    [p[0], if D > 1 { p[1] } else { 0.0 }]
}

fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> OutputError {
    let path = path.to_path_buf();
    move |source| OutputError::Io {
        action,
        path,
        source,
    }
}

impl Outputs {
    /// Opens the outputs the scene switches on in `dir` (the run's `output/` folder) so that
    /// the next frame gets index `next_frame` (0 for a new run; `state.next_output` of the
    /// checkpoint on resume). `state` is the state the attempt starts from (the bed at the
    /// gauges and the bottom particles are taken from it; a new run writes its gauge row at
    /// t = 0 here). `scales` are the fixed plot axes: pass [`plot_scales`] of the scene's
    /// initial state (the one a new run starts from, rebuilt on resume), so that they are the
    /// same in every frame and attempt of the run. Files a crashed attempt wrote past the
    /// checkpoint are dropped.
    pub fn open<const D: usize>(
        scene: &Scene,
        dir: impl AsRef<Path>,
        next_frame: u64,
        state: &State<D>,
        scales: PlotScales,
    ) -> Result<Outputs> {
        let dir = dir.as_ref().to_path_buf();
        let o = &scene.output;
        let rho_w = scene.physics.rho_w;
        std::fs::create_dir_all(&dir).map_err(io("cannot create directory", &dir))?;
        let vtu = if o.vtk {
            let s = VtuSeries::open(&dir, VTU_SERIES, next_frame, VtuOptions::default())?;
            if let Some(b) = &state.bottom {
                if next_frame == 0 || !dir.join("bottom.vtu").exists() {
                    let mut f = Frame::new(D, 0.0);
                    let names = ["x", "y"];
                    for (c, name) in names.iter().enumerate().take(D) {
                        f.push(*name, b.x.iter().map(|p| p[c]).collect());
                    }
                    f.push("elevation", b.elevation.clone());
                    f.push("h", b.h.clone());
                    f.push("area", b.area.clone());
                    f.push("manning", b.manning.clone());
                    s.write_static("bottom.vtu", &f)?;
                }
            }
            Some(s)
        } else {
            None
        };
        let grid = match (&o.surfer_grid, D) {
            (Some(c), 2) => {
                let (lo, hi) = (&scene.domain.min, &scene.domain.max);
                let spec =
                    GridSpec::cell_centres(lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1], c.dx, c.dy)?;
                // Grids a crashed attempt wrote past the checkpoint.
                let mut k = next_frame + 1;
                while dir
                    .join(spate_output::sphysics::grd_file_name('d', k))
                    .exists()
                {
                    for kind in ['d', 'u', 'v'] {
                        let p = dir.join(spate_output::sphysics::grd_file_name(kind, k));
                        if p.exists() {
                            std::fs::remove_file(&p).map_err(io("cannot remove", &p))?;
                        }
                    }
                    k += 1;
                }
                Some(spec)
            }
            _ => None,
        };
        let part = if o.swe_sphysics {
            Some(PartWriter::open(&dir, next_frame, PartOptions { rho_w })?)
        } else {
            None
        };
        let gauges = if o.gauges.is_empty() {
            None
        } else {
            let list: Vec<Gauge> = o
                .gauges
                .iter()
                .map(|g| Gauge {
                    name: g.name.clone(),
                    x: g.at.first().copied().unwrap_or(0.0),
                    y: g.at.get(1).copied().unwrap_or(0.0),
                })
                .collect();
            let resume = if next_frame == 0 {
                GaugeResume::Fresh
            } else {
                GaugeResume::UpToTime(state.time)
            };
            let writer = GaugeWriter::open(dir.join(GAUGE_FILE), &list, resume)?;
            let bed = match &state.bottom {
                Some(b) => {
                    let pts: Vec<Vector<D>> = o
                        .gauges
                        .iter()
                        .map(|g| Vector::<D>::from_fn(|c, _| g.at.get(c).copied().unwrap_or(0.0)))
                        .collect();
                    spate_sph::bed_elevation_at(b, &pts)
                        .into_iter()
                        .map(|e| e.unwrap_or(state.flat_elevation))
                        .collect()
                }
                None => vec![state.flat_elevation; list.len()],
            };
            let interval = o.gauge_interval.unwrap_or(scene.time.output_interval);
            let points: Vec<[f64; 2]> = list.iter().map(|g| [g.x, g.y]).collect();
            let now = sample_gauges(state, rho_w, &points, &bed);
            let mut g = Gauges {
                writer,
                points,
                bed,
                interval,
                rho_w,
                // A new run writes the row at t_0 = 0 from its first state; a resumed one
                // has the rows up to the checkpoint's time on disk.
                next_k: first_gauge_k(state.time, interval, next_frame != 0),
                prev: (state.time, now.clone()),
            };
            g.rows_until((state.time, now))?;
            Some(g)
        };
        let gauge_at = gauges
            .as_ref()
            .map(|g| g.points.clone())
            .unwrap_or_default();
        let plots = o.plots;
        if plots {
            let p = dir.join(PLOT_DIR);
            std::fs::create_dir_all(&p).map_err(io("cannot create directory", &p))?;
        }
        let overlay = if plots && D == 1 {
            dam_break_overlay(scene)
        } else {
            None
        };
        let mut scales = scales;
        if let Some(o) = &overlay {
            // the exact solution bounds the velocity better than the front-speed estimate
            let us = o.sample(scene.time.end).into_iter().map(|(_, s)| s.1);
            scales.velocity = padded_range(us.chain([0.0]));
        }
        Ok(Outputs {
            dir,
            dim: D,
            title: scene.name.clone(),
            vtu,
            grid,
            part,
            gauges,
            gauge_at,
            plots,
            overlay,
            scales,
            x_range: match (scene.domain.min.as_slice(), scene.domain.max.as_slice()) {
                ([x0], [x1]) => Some((*x0, *x1)),
                _ => None,
            },
            extent: match (scene.domain.min.as_slice(), scene.domain.max.as_slice()) {
                ([x0, y0, ..], [x1, y1, ..]) => Some(((*x0, *x1), (*y0, *y1))),
                _ => None,
            },
            next_frame,
        })
    }

    /// Writes frame number `next_frame` (the frame of `state`, from
    /// [`crate::frames::frame_of`]) to every output switched on.
    /// `dt` is the time step written to `DT` next to the PART file.
    pub fn write_frame<const D: usize>(
        &mut self,
        frame: &Frame,
        state: &State<D>,
        dt: f64,
    ) -> Result<()> {
        let k = self.next_frame;
        if let Some(v) = self.vtu.as_mut() {
            v.write(frame)?;
        }
        if let Some(spec) = &self.grid {
            let x = frame.require("x")?;
            let y = frame.require("y")?;
            let h = frame.require("h")?;
            let d = frame.require("depth")?;
            let u = frame.require("u")?;
            let vv = frame.require("v")?;
            let volume: Vec<f64> = state
                .fluid
                .mass
                .iter()
                .zip(&state.fluid.rho)
                .map(|(m, r)| if *r > 0.0 { m / r } else { 0.0 })
                .collect();
            let input = ShepardInput {
                x,
                y,
                h,
                volume: &volume,
            };
            let g = shepard_grid(spec, &input, &[d, u, vv], w::<2>, 2.0, GRID_MIN_WEIGHT)?;
            write_grd_set(&self.dir, k + 1, &g[0], &g[1], &g[2])?;
        }
        if let Some(p) = self.part.as_mut() {
            p.write(frame, dt)?;
        }
        if self.plots {
            let (path, drawn) = if self.dim == 1 {
                let path = self.dir.join(PLOT_DIR).join(format!("profile_{k:06}.png"));
                let mut opts = ProfileOptions {
                    title: self.title.clone(),
                    x_range: self.x_range,
                    elevation_range: Some(self.scales.elevation),
                    velocity_range: Some(self.scales.velocity),
                    ..ProfileOptions::default()
                };
                if let Some(o) = &self.overlay {
                    let st = o.sample(frame.time);
                    opts.exact_surface = Some(st.iter().map(|(x, s)| (*x, s.0)).collect());
                    opts.exact_velocity = Some(st.iter().map(|(x, s)| (*x, s.1)).collect());
                    opts.exact_label = Some(o.label.clone());
                }
                let r = plot_profile_1d(&path, frame, &opts);
                (path, r)
            } else {
                let path = self.dir.join(PLOT_DIR).join(format!("depth_{k:06}.png"));
                let opts = MapOptions {
                    title: self.title.clone(),
                    range: Some(self.scales.depth),
                    extent: self.extent,
                    ..MapOptions::default()
                };
                let r = plot_depth_map(&path, frame, &opts);
                (path, r)
            };
            plot_result(&path, drawn)?;
        }
        self.next_frame += 1;
        Ok(())
    }

    /// Call after every step: samples the gauges in `state` and writes the rows of the
    /// gauge times the step reached (see the module docs). Does nothing without gauges.
    pub fn after_step<const D: usize>(&mut self, state: &State<D>) -> Result<()> {
        let Some(g) = self.gauges.as_mut() else {
            return Ok(());
        };
        let now = sample_gauges(state, g.rho_w, &g.points, &g.bed);
        g.rows_until((state.time, now))
    }

    /// Flushes and fsyncs the gauge file. Call before every checkpoint is saved, so that the
    /// rows up to the checkpoint's time are on disk (each row is also synced as it is
    /// written, so this is cheap).
    pub fn sync(&mut self) -> Result<()> {
        match self.gauges.as_mut() {
            Some(g) => g.writer.sync(),
            None => Ok(()),
        }
    }

    /// Ends the run's outputs: syncs the gauges and, with plots on, draws
    /// `plots/gauges.png` (surface elevation at every gauge over the whole run, one panel
    /// per gauge named with its position).
    pub fn finish(mut self) -> Result<()> {
        self.sync()?;
        if !self.plots || self.gauges.is_none() {
            return Ok(());
        }
        let data = read_gauges(self.dir.join(GAUGE_FILE))?;
        let panels: Vec<GaugePanel> = data
            .names
            .iter()
            .enumerate()
            .map(|(i, name)| GaugePanel {
                name: match (self.dim, self.gauge_at.get(i)) {
                    (1, Some(p)) => format!("{name} (x = {} m)", p[0]),
                    (_, Some(p)) => format!("{name} (x = {} m, y = {} m)", p[0], p[1]),
                    _ => name.clone(),
                },
                simulated: data.series(i, |s| s.surface),
                measured: None,
            })
            .collect();
        let path = self.dir.join(PLOT_DIR).join("gauges.png");
        let opts = GaugePlotOptions {
            title: format!("{} — gauges", self.title),
            y_label: "surface b + d (m)".into(),
            ..GaugePlotOptions::default()
        };
        let r = plot_gauges(&path, &panels, &opts);
        plot_result(&path, r)
    }
}

impl Gauges {
    /// Writes the rows of the gauge times up to `now.0` (interpolated between the previous
    /// sample and `now`) and keeps `now` as the previous sample.
    fn rows_until(&mut self, now: (f64, Vec<GaugeSample>)) -> Result<()> {
        let mut wrote = false;
        loop {
            let tk = gauge_time(self.next_k, self.interval);
            if tk > now.0 {
                break;
            }
            let row = interpolate((self.prev.0, &self.prev.1), (now.0, &now.1), tk);
            self.writer.write(tk, &row)?;
            self.next_k += 1;
            wrote = true;
        }
        if wrote {
            // Rows are made durable at once: a checkpoint may be saved by another thread
            // (the fast stop answers a signal from the state before the step in progress
            // and ends the process), and a row still buffered then would be missing after
            // the resume.
            self.writer.sync()?;
        }
        self.prev = now;
        Ok(())
    }
}

/// A plot that cannot be drawn (no font, backend error) is reported and skipped: plots are
/// for people and must not stop a simulation. I/O errors still end the run.
fn plot_result(path: &Path, r: Result<()>) -> Result<()> {
    match r {
        Err(OutputError::Plot { .. }) | Err(OutputError::Invalid(_)) => {
            if let Err(e) = r {
                warn!("plot {} skipped: {e}", path.display());
            }
            Ok(())
        }
        other => other,
    }
}

/// Shepard samples of depth, surface, u and v at `points` (see the module docs); `bed` is
/// the bed elevation at each point, the surface of a dry gauge.
fn sample_gauges<const D: usize>(
    state: &State<D>,
    rho_w: f64,
    points: &[[f64; 2]],
    bed: &[f64],
) -> Vec<GaugeSample> {
    let f = &state.fluid;
    let n = f.len();
    let with_bed = state.bottom.is_some() && f.bed.len() == n;
    points
        .iter()
        .zip(bed)
        .map(|(p, &b)| {
            let (mut s0, mut sd, mut sb, mut su, mut sv) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for i in 0..n {
                let q = point(&f.x[i]);
                let r = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
                let h = f.h[i];
                if !(r < 2.0 * h && f.rho[i] > 0.0) {
                    continue;
                }
                let vw = f.mass[i] / f.rho[i] * w::<D>(r, h);
                let bi = if with_bed {
                    f.bed[i]
                } else {
                    state.flat_elevation
                };
                s0 += vw;
                sd += vw * f.rho[i] / rho_w;
                sb += vw * bi;
                su += vw * f.v[i][0];
                if D > 1 {
                    sv += vw * f.v[i][1];
                }
            }
            if s0 > 0.0 {
                let depth = sd / s0;
                GaugeSample {
                    depth,
                    surface: depth + sb / s0,
                    u: su / s0,
                    v: sv / s0,
                }
            } else {
                GaugeSample {
                    depth: 0.0,
                    surface: b,
                    u: 0.0,
                    v: 0.0,
                }
            }
        })
        .collect()
}

/// The exact solution drawn over a 1-D scene's profile plots, if the scene is a dam break
/// like the shipped `dam-break-1d-*.json`: a flat bed (`flat`, or a `plane_slope` whose
/// slope is 0 or starts beyond the domain), no walls but at the domain's two ends, and either exactly two `block_1d`
/// regions that touch (the dam at their common end), each with a constant surface above
/// the bed and zero velocity, the upstream one (smaller x) deeper — Stoker's solution for
/// the two depths — or one such block with dry bed downstream of it — Ritter's solution.
/// Any other scene gets no overlay.
fn dam_break_overlay(scene: &Scene) -> Option<Overlay> {
    if scene.dimension != 1 {
        return None;
    }
    let (x_min, x_max) = (*scene.domain.min.first()?, *scene.domain.max.first()?);
    // walls only closing the channel's two ends (the shipped dam breaks): the exact solution
    // holds until a wave reaches them
    let at_ends = scene.walls.iter().all(|w| match w {
        spate_scene::Wall::End { at, .. } => *at == x_min || *at == x_max,
        _ => false,
    });
    if !at_ends {
        return None;
    }
    let bed = match &scene.bed {
        Bed::Flat { elevation, .. } => *elevation,
        Bed::PlaneSlope {
            elevation,
            slope_degrees,
            flat_until,
            ..
        } if *slope_degrees == 0.0 || *flat_until >= x_max => *elevation,
        _ => return None,
    };
    let mut blocks = Vec::new();
    for r in &scene.fluid {
        match r {
            FluidRegion::Block1d {
                from,
                to,
                surface,
                velocity,
                ..
            } if surface[0] == surface[1] && velocity == &[0.0, 0.0] => {
                blocks.push((from.min(*to), from.max(*to), surface[0] - bed));
            }
            _ => return None,
        }
    }
    blocks.sort_by(|a, b| a.0.total_cmp(&b.0));
    let g = scene.physics.g;
    let (exact, label) = match blocks.as_slice() {
        [(_, x0, hl)] if *hl > 0.0 => {
            (spate_exact::DamBreak::new(g, *hl, 0.0, *x0).ok()?, "Ritter")
        }
        [(_, x0, hl), (from, _, hr)]
            if (*x0 - *from).abs() <= 1e-9 * x0.abs().max(1.0) && *hl > *hr && *hr > 0.0 =>
        {
            (spate_exact::DamBreak::new(g, *hl, *hr, *x0).ok()?, "Stoker")
        }
        _ => return None,
    };
    Some(Overlay {
        exact,
        x_min,
        x_max,
        label: format!("exact ({label})"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauge_times_come_from_the_integer_schedule() {
        assert_eq!(first_gauge_k(0.0, 0.1, false), 0);
        assert_eq!(first_gauge_k(0.0, 0.1, true), 1);
        assert_eq!(first_gauge_k(0.1, 0.1, true), 2);
        assert_eq!(first_gauge_k(0.1, 0.1, false), 1);
        // 3·0.1 = 0.30000000000000004 > 0.3
        assert_eq!(first_gauge_k(0.3, 0.1, true), 3);
        assert_eq!(first_gauge_k(0.35, 0.1, true), 4);
        for t in [0.0, 0.05, 0.2, 0.3, 0.7, 1.0, 3.3] {
            for strict in [false, true] {
                let k = first_gauge_k(t, 0.1, strict);
                let tk = gauge_time(k, 0.1);
                assert!(if strict { tk > t } else { tk >= t });
                if k > 0 {
                    let tp = gauge_time(k - 1, 0.1);
                    assert!(if strict { tp <= t } else { tp < t }, "{t} {strict} {k}");
                }
            }
        }
        // no drift: the 1000th time is 1000·0.1, not a sum of 1000 increments
        assert_eq!(gauge_time(1000, 0.1), 100.0);
    }

    fn s(depth: f64, surface: f64, u: f64, v: f64) -> GaugeSample {
        GaugeSample {
            depth,
            surface,
            u,
            v,
        }
    }

    #[test]
    fn gauge_rows_are_linear_between_the_steps_around_them() {
        let a = [s(1.0, 1.5, -2.0, 0.0), s(0.0, 0.3, 0.0, 0.0)];
        let b = [s(2.0, 2.5, 2.0, 1.0), s(0.0, 0.3, 0.0, 0.0)];
        let r = interpolate((1.0, &a), (1.4, &b), 1.1);
        assert!((r[0].depth - 1.25).abs() < 1e-14, "{r:?}");
        assert!((r[0].surface - 1.75).abs() < 1e-14);
        assert!((r[0].u - -1.0).abs() < 1e-14);
        assert!((r[0].v - 0.25).abs() < 1e-14);
        // a dry gauge stays exactly dry at its bed
        assert_eq!(r[1], s(0.0, 0.3, 0.0, 0.0));
        // at the later step's time: that sample, same bits
        let b2 = [s(0.1 + 0.2, 1.0 / 3.0, 1e-300, -0.0), b[1]];
        assert_eq!(interpolate((1.0, &a), (1.4, &b2), 1.4), b2.to_vec());
    }

    #[test]
    fn depth_scale_is_rounded_up_to_a_readable_number() {
        assert_eq!(nice_ceil(10.0), 10.0);
        assert_eq!(nice_ceil(0.1), 0.1);
        assert_eq!(nice_ceil(0.1000000000000001), 0.1);
        assert_eq!(nice_ceil(0.1005), 0.1);
        assert_eq!(nice_ceil(0.102), 0.2);
        assert_eq!(nice_ceil(0.0999), 0.1);
        assert_eq!(nice_ceil(1.3), 2.0);
        assert_eq!(nice_ceil(2.5), 2.5);
        assert_eq!(nice_ceil(1000.0), 1000.0);
        assert!((nice_ceil(0.003) - 0.005).abs() < 1e-15);
        assert_eq!(nice_ceil(2.2), 2.5);
        assert_eq!(nice_ceil(3.0), 5.0);
        assert_eq!(nice_ceil(7.0), 10.0);
        assert_eq!(nice_ceil(0.0), 1.0);
        assert_eq!(nice_ceil(f64::NAN), 1.0);
    }

    #[test]
    fn shipped_dam_breaks_get_an_overlay_and_others_do_not() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../jobs");
        let load = |n: &str| Scene::from_path(&root.join(n)).expect("scene");
        let wet = dam_break_overlay(&load("dam-break-1d-wet.json")).expect("wet overlay");
        assert_eq!(wet.label, "exact (Stoker)");
        let dry = dam_break_overlay(&load("dam-break-1d-dry.json")).expect("dry overlay");
        assert_eq!(dry.label, "exact (Ritter)");
        assert!(dam_break_overlay(&load("lake-at-rest-1d.json")).is_none());
        assert!(dam_break_overlay(&load("thacker-2d.json")).is_none());
    }
}
