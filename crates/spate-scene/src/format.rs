//! The scene file format (JSON, SI units). Every struct denies unknown fields, so a misspelt
//! option is an error instead of being silently ignored.

use serde::{Deserialize, Serialize};

/// A complete scene: what to simulate, how, for how long, and what to write.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short name of the scene (used in job names and plot titles).
    pub name: String,
    /// Free text for people.
    #[serde(default)]
    pub description: String,
    /// Space dimension: 1 or 2.
    pub dimension: usize,
    /// Physical constants.
    #[serde(default)]
    pub physics: Physics,
    /// Numerical scheme options.
    pub numerics: Numerics,
    /// End time and output interval.
    pub time: TimeControl,
    /// The domain box (particles leaving it are removed).
    pub domain: Domain,
    /// The bed.
    pub bed: Bed,
    /// Manning friction; omitted means no friction.
    #[serde(default)]
    pub friction: Option<Friction>,
    /// Closed boundaries (walls); empty means none.
    #[serde(default)]
    pub walls: Vec<Wall>,
    /// Open boundaries (inflow/outflow buffer zones); empty means none. Not written when
    /// empty, so the canonical JSON (and the scene hash in checkpoints) of scenes without
    /// open boundaries is what it was before they existed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub open_boundaries: Vec<OpenBoundarySpec>,
    /// Variable resolution: particle splitting and merging. Omitted means none (and it is
    /// then not written, so the canonical JSON and scene hash of older scenes are unchanged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refinement: Option<RefinementSpec>,
    /// The water initially present.
    pub fluid: Vec<FluidRegion>,
    /// What to write.
    #[serde(default)]
    pub output: Output,
}

/// Physical constants.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Gravity (m/s²).
    #[serde(default = "default_g")]
    pub g: f64,
    /// Water density (kg/m³).
    #[serde(default = "default_rho_w")]
    pub rho_w: f64,
}

fn default_g() -> f64 {
    9.81
}
fn default_rho_w() -> f64 {
    1000.0
}

impl Default for Physics {
    fn default() -> Self {
        Physics {
            g: default_g(),
            rho_w: default_rho_w(),
        }
    }
}

/// Stabilisation option of the guide (1, 2 or 3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum StabilisationSpec {
    /// Option 1: artificial viscosity with coefficient `alpha`.
    ArtificialViscosity {
        /// Coefficient α (the guide suggests 2).
        alpha: f64,
    },
    /// Option 2: Lax–Friedrichs flux.
    LaxFriedrichs {},
    /// Option 3: two-shock Riemann solver.
    TwoShockRiemann {},
}

/// Numerical options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Numerics {
    /// Stabilisation term.
    pub stabilisation: StabilisationSpec,
    /// MUSCL reconstruction with minmod.
    pub muscl: bool,
    /// Newton–Raphson depth solve.
    #[serde(default)]
    pub newton_raphson: NewtonRaphson,
    /// Time step control.
    pub time_step: TimeStep,
    /// Smoothing-length coefficient: `h0 = coef·spacing` (the guide suggests 1.2).
    #[serde(default = "default_coef")]
    pub h_coefficient: f64,
    /// A particle with `h > h_cap_factor·h0` is removed (the reference uses 100).
    #[serde(default = "default_h_cap")]
    pub h_cap_factor: f64,
    /// Pressure / bed-slope discretisation over an uneven bed; omitted means
    /// `surface_gradient` (well-balanced), except under the two-shock Riemann solver, which
    /// has only the reference form. Not written when omitted, so the canonical JSON (and the
    /// scene hash in checkpoints) of scenes without it is what it was before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bed_balance: Option<BedBalanceSpec>,
    /// How the bed under the fluid is read: `true` (omitted) tabulates the bottom particles'
    /// bed on a fine lattice once and reads it from there wherever that agrees with the
    /// direct sums (only where every `h_b` is at least 2 bottom spacings; narrower beds keep
    /// the direct sums); `false` sums the bottom particles at every particle and step, as
    /// SWE-SPHysics does (for comparison; several times slower on a smooth wide bed). Not
    /// written when omitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bed_lattice: Option<bool>,
    /// How a bed given by a formula (`plane_slope`, `parabolic`, `paraboloid`) is read under
    /// the fluid: `true` evaluates the formula at each fluid particle (exact elevation, slope
    /// and curvature, no sum over the bottom particles); `false` sums the bottom particles,
    /// as SWE-SPHysics does. Omitted: the formula where it is smooth over the domain (the
    /// paraboloid), the sums where it has a kink inside the domain (a plane slope's foot, a
    /// parabola's edges: a kink's curvature sits on a point, which only the sums spread).
    /// Only for those beds: a bed from data (`file`, `blocks`, `raster`) has no formula, and
    /// `true` there is an error. Not written when omitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exact_bed: Option<bool>,
    /// What happens to a film particle overrun by deeper water (a shoreline particle of the
    /// still-water lattice, a fraction of a millimetre deep, under a wave running up): `true`
    /// (omitted) adds it to its nearest neighbour once its predicted `h` falls below a quarter
    /// of its `h0`, so it no longer holds the time step at a tenth; `false` keeps it, as
    /// SWE-SPHysics does. Not written when omitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub film_absorption: Option<bool>,
}

/// `numerics.bed_balance`: how still water over an uneven bed is kept still.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BedBalanceSpec {
    /// Well-balanced surface-gradient form (Xia et al. 2013 in spirit): `−g∇η` with
    /// `η = d + b`, zero for a flat surface over any bed; initial masses reproduce the surface.
    SurfaceGradient,
    /// The SWE-SPHysics form: `−g∇d` plus the bed slope source of the bottom particles.
    Reference,
}

fn default_coef() -> f64 {
    1.2
}
fn default_h_cap() -> f64 {
    100.0
}

/// Newton–Raphson controls.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewtonRaphson {
    /// Relative tolerance (the guide suggests 1e-3).
    pub tolerance: f64,
    /// Run it every this many steps; other steps integrate the continuity equation.
    pub every_steps: u32,
    /// Iteration cap.
    pub max_iterations: u32,
}

impl Default for NewtonRaphson {
    fn default() -> Self {
        NewtonRaphson {
            tolerance: 1e-3,
            every_steps: 1,
            max_iterations: 50,
        }
    }
}

/// Time step control.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeStep {
    /// Variable time step from the Courant condition.
    pub variable: bool,
    /// Maximum time step, or the fixed one when `variable` is false (s).
    pub max: f64,
    /// Courant number (0 < C < 1).
    pub courant: f64,
    /// A time step below this is a numerical failure (s).
    #[serde(default = "default_dt_min")]
    pub min: f64,
}

fn default_dt_min() -> f64 {
    1e-9
}

/// End time and output schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeControl {
    /// Simulated end time (s).
    pub end: f64,
    /// Output interval (s): frames at exactly `k·interval`.
    pub output_interval: f64,
}

/// The domain box, `min` and `max` corners with `dimension` components each.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower corner.
    pub min: Vec<f64>,
    /// Upper corner.
    pub max: Vec<f64>,
}

/// Manning friction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// Minimum depth used in the friction term (m); the guide uses 0.001.
    pub min_depth: f64,
}

/// Bed description. Bottom particles carry it; a bed that turns out uniform runs as a flat bed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Bed {
    /// A flat bed at one elevation (no bed code runs).
    Flat {
        /// Elevation (m).
        elevation: f64,
        /// Manning coefficient.
        #[serde(default)]
        manning: f64,
    },
    /// 1-D plane slope: flat at `elevation` up to `flat_until`, then rising at `slope_degrees`.
    PlaneSlope {
        /// Bottom-particle spacing (m).
        spacing: f64,
        /// End of the flat part (m).
        flat_until: f64,
        /// Elevation of the flat part (m).
        elevation: f64,
        /// Slope beyond `flat_until` (degrees).
        slope_degrees: f64,
        /// Bottom-particle smoothing coefficient.
        #[serde(default = "default_coef")]
        h_coefficient: f64,
        /// Manning coefficient.
        #[serde(default)]
        manning: f64,
    },
    /// 1-D parabola `b − y0 = h0((x − x0)/a)²` for `|x − x0| ≤ a`, `y0 + h0` beyond.
    Parabolic {
        /// Bottom-particle spacing (m).
        spacing: f64,
        /// Vertex position (m).
        x0: f64,
        /// Vertex elevation (m).
        y0: f64,
        /// Half width (m).
        a: f64,
        /// Height change at `|x − x0| = a` (m); negative for a hump.
        h0: f64,
        /// Bottom-particle smoothing coefficient.
        #[serde(default = "default_coef")]
        h_coefficient: f64,
        /// Manning coefficient.
        #[serde(default)]
        manning: f64,
    },
    /// 2-D paraboloid basin `b = h0·r²/a²` about `center` (Thacker).
    Paraboloid {
        /// Bottom-particle spacing (m).
        spacing: f64,
        /// Basin centre.
        center: Vec<f64>,
        /// Radius at which `b = h0` (m).
        a: f64,
        /// Elevation at radius `a` (m).
        h0: f64,
        /// Bottom-particle smoothing coefficient.
        #[serde(default = "default_coef")]
        h_coefficient: f64,
        /// Manning coefficient.
        #[serde(default)]
        manning: f64,
    },
    /// Flat blocks of bottom particles, each with its own elevation, spacing, smoothing
    /// coefficient and Manning n (later blocks do not replace earlier ones; they add).
    Blocks {
        /// The blocks.
        blocks: Vec<BedBlock>,
    },
    /// Bottom particles from a text file: one row per particle, whitespace or comma separated,
    /// `x b n h_b length` in 1-D and `x y b n h_b area` in 2-D; `#` starts a comment; an
    /// optional first line with only the row count (SWE-SPHysics layout) is accepted.
    File {
        /// Path relative to the scene file's folder.
        path: String,
    },
    /// 2-D bed from a terrain raster (ESRI ASCII grid `.asc` or GeoTIFF `.tif`): one bottom
    /// particle at the centre of every cell with data (area `dx·dy`, `h_b =
    /// h_coefficient·(dx + dy)/2`), or, with `spacing`, one per cell of a coarser grid laid
    /// from the raster's south-west corner (elevation and Manning n the means of the raster
    /// cells whose centres fall in it, area the coarse cell's, `h_b` from the coarse
    /// spacing). Cells without data get no bottom particle; water over them is an error.
    Raster {
        /// Bed elevation raster, relative to the scene file's folder.
        path: String,
        /// Constant Manning coefficient (default 0); not with `manning_raster`.
        #[serde(default)]
        manning: Option<f64>,
        /// Manning n raster on the same grid as `path` (same origin, cell size and shape).
        #[serde(default)]
        manning_raster: Option<String>,
        /// Bottom-particle spacing coarser than the raster's cells (m); default: the cells.
        #[serde(default)]
        spacing: Option<f64>,
        /// Bottom-particle smoothing coefficient.
        #[serde(default = "default_coef")]
        h_coefficient: f64,
    },
}

/// One block of bottom particles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BedBlock {
    /// Lower corner.
    pub min: Vec<f64>,
    /// Upper corner.
    pub max: Vec<f64>,
    /// Elevation (m).
    pub elevation: f64,
    /// Spacing (m).
    pub spacing: f64,
    /// Smoothing coefficient.
    #[serde(default = "default_coef")]
    pub h_coefficient: f64,
    /// Manning coefficient.
    #[serde(default)]
    pub manning: f64,
}

/// A closed boundary made of virtual boundary particles (the guide's MVBP walls).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Wall {
    /// 2-D straight wall from `start` to `end`.
    Segment {
        /// First end point.
        start: [f64; 2],
        /// Second end point.
        end: [f64; 2],
        /// Unit normal pointing into the water.
        normal: [f64; 2],
        /// Virtual particle spacing Δv (the guide suggests half the fluid spacing).
        spacing: f64,
        /// Add one virtual particle beyond the start / the end (use at box corners whose
        /// water-side angle is below 180°, not at the edges of an opening).
        #[serde(default)]
        markers: [bool; 2],
    },
    /// 2-D circular wall with the water inside.
    Circle {
        /// Centre.
        center: [f64; 2],
        /// Radius (m).
        radius: f64,
        /// Virtual particle spacing Δv.
        spacing: f64,
    },
    /// 1-D closed end at `at` with the water on the side `normal` (+1 or −1) points to.
    End {
        /// Position of the wall (m).
        at: f64,
        /// +1 when the water is at larger x, −1 when at smaller x.
        normal: f64,
        /// Virtual particle spacing Δv (sets the ghost offsets; half the fluid spacing).
        spacing: f64,
    },
}

/// What an open boundary imposes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlowKind {
    /// The discharge `depth × velocity` along the inward normal is imposed, the depth
    /// following from the water's outgoing invariant (both values when the imposed pair is
    /// supercritical).
    Inflow,
    /// The depth is imposed while the flow through the boundary is subcritical; the velocity
    /// follows from the water (a supercritical outflow takes everything from the water).
    Outflow,
}

/// The values an open boundary imposes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum BoundaryValues {
    /// Constant in time.
    Steady {
        /// Water depth at the boundary (m).
        depth: f64,
        /// Speed along the inward normal (m/s; positive into the water). Used at inflows.
        velocity: f64,
    },
    /// A time series file, path relative to the scene's folder: an optional first line with
    /// the row count (SWE-SPHysics `*_obc` layout), then rows `t depth velocity` (whitespace
    /// or commas, `#` comments), times increasing, the last one at or after the end time;
    /// linearly interpolated.
    Series(String),
    /// An inflow hydrograph: a CSV file of rows `t, Q` (s, m³/s; an optional header line
    /// `t,Q`), converted to the boundary's depth and velocity by `depth_rule` with the
    /// discharge per unit width `q = Q / W`, `W` the boundary's length (1 m in 1-D, where Q
    /// is already per unit width). Linearly interpolated; must cover the whole run.
    Discharge {
        /// The CSV file, relative to the scene's folder.
        path: String,
        /// How the depth follows from `q` (default: critical depth).
        #[serde(default)]
        depth_rule: DepthRule,
    },
    /// An outflow stage hydrograph: a CSV file of rows `t, level` (s, m; an optional header
    /// line `t,level`), the water surface elevation at the boundary. The imposed depth is
    /// `level − b`, `b` the bed at the boundary's midpoint; the velocity follows from the water.
    Stage {
        /// The CSV file, relative to the scene's folder.
        path: String,
    },
}

/// How an inflow hydrograph's discharge per unit width `q` becomes a depth `d` and a
/// velocity `u = q/d`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum DepthRule {
    /// Critical depth `d = (q²/g)^(1/3)` (`u = √(g d)`): needs nothing but the boundary's
    /// width, and is the depth a free inflow from a steeper reach or a weir takes.
    #[default]
    Critical,
    /// Normal depth of a wide channel by Manning, `q = d^(5/3) √S / n`:
    /// `d = (q n / √S)^(3/5)`, for an inflow from a long uniform reach.
    Normal {
        /// Manning coefficient of the reach upstream.
        manning: f64,
        /// Bed slope of the reach upstream (m/m, > 0).
        slope: f64,
    },
}

/// An open boundary with a buffer zone of particles behind it (SCHEME.md §8): water enters
/// or leaves the domain through it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum OpenBoundarySpec {
    /// 2-D boundary along a straight line from `start` to `end`.
    Segment {
        /// First end point.
        start: [f64; 2],
        /// Second end point.
        end: [f64; 2],
        /// Unit normal pointing into the water.
        normal: [f64; 2],
        /// Inflow or outflow.
        flow: FlowKind,
        /// Buffer particle spacing Δo (the fluid spacing).
        spacing: f64,
        /// Buffer particles closer than this to another are not created (default: half the
        /// spacing, the reference's `distmin`).
        #[serde(default)]
        min_distance: Option<f64>,
        /// Imposed values.
        values: BoundaryValues,
    },
    /// 1-D boundary at `at` with the water on the side `normal` (+1 or −1) points to.
    End {
        /// Position (m).
        at: f64,
        /// +1 when the water is at larger x, −1 when at smaller x.
        normal: f64,
        /// Inflow or outflow.
        flow: FlowKind,
        /// Buffer particle spacing Δo.
        spacing: f64,
        /// Minimum distance between buffer particles (default: half the spacing).
        #[serde(default)]
        min_distance: Option<f64>,
        /// Imposed values.
        values: BoundaryValues,
    },
}

impl OpenBoundarySpec {
    /// Inflow or outflow.
    pub fn flow(&self) -> FlowKind {
        match self {
            OpenBoundarySpec::Segment { flow, .. } | OpenBoundarySpec::End { flow, .. } => *flow,
        }
    }

    /// Buffer spacing Δo as written.
    pub fn spacing(&self) -> f64 {
        match self {
            OpenBoundarySpec::Segment { spacing, .. } | OpenBoundarySpec::End { spacing, .. } => {
                *spacing
            }
        }
    }

    /// Minimum distance between buffer particles (default half the spacing).
    pub fn min_distance(&self) -> f64 {
        match self {
            OpenBoundarySpec::Segment { min_distance, .. }
            | OpenBoundarySpec::End { min_distance, .. } => {
                min_distance.unwrap_or(0.5 * self.spacing())
            }
        }
    }

    /// The imposed values.
    pub fn values(&self) -> &BoundaryValues {
        match self {
            OpenBoundarySpec::Segment { values, .. } | OpenBoundarySpec::End { values, .. } => {
                values
            }
        }
    }
}

/// A region of water at `t = 0`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum FluidRegion {
    /// 1-D block from `from` to `to`, surface and velocity linear between the ends.
    #[serde(rename = "block_1d")]
    Block1d {
        /// Start (m).
        from: f64,
        /// End (m).
        to: f64,
        /// Particle spacing (m).
        spacing: f64,
        /// Free-surface elevation at the start and the end (m).
        surface: [f64; 2],
        /// Velocity at the start and the end (m/s).
        velocity: [f64; 2],
    },
    /// 2-D rectangle with surface and velocity bilinear between the four corners
    /// (order south-west, south-east, north-west, north-east, as in the guide).
    #[serde(rename = "block_2d")]
    Block2d {
        /// South-west corner.
        origin: [f64; 2],
        /// Size in x and y (m).
        size: [f64; 2],
        /// Particle spacing (m).
        spacing: f64,
        /// Surface elevation at SW, SE, NW, NE (m).
        surface: [f64; 4],
        /// x velocity at SW, SE, NW, NE (m/s).
        u: [f64; 4],
        /// y velocity at SW, SE, NW, NE (m/s).
        v: [f64; 4],
        /// Turn the block (and its velocities) by this angle about `origin` (degrees,
        /// counter-clockwise), e.g. to fill a tank whose walls are not axis-aligned.
        #[serde(default)]
        rotation_degrees: f64,
    },
    /// 2-D disc of still or uniformly moving water on concentric rings (the guide's
    /// "circular distribution").
    Circle {
        /// Centre.
        center: [f64; 2],
        /// Radius (m).
        radius: f64,
        /// Ring spacing (m).
        spacing: f64,
        /// Surface elevation (m).
        surface: f64,
        /// Velocity (m/s).
        #[serde(default)]
        velocity: [f64; 2],
    },
    /// 2-D still water at `level` inside a polygon (a reservoir behind a dam): particles on a
    /// lattice of `spacing` over the polygon's bounding box, kept where they are inside the
    /// polygon and the bed is below `level`; dry elsewhere.
    LevelFill {
        /// Water surface elevation (m).
        level: f64,
        /// The polygon's vertices `[x, y]`, closed (the last vertex repeats the first).
        #[serde(default)]
        polygon: Option<Vec<[f64; 2]>>,
        /// A GeoJSON file holding the polygon (a `Polygon`, a `Feature` with one, or a
        /// `FeatureCollection` with exactly one polygon feature; holes are respected),
        /// relative to the scene's folder. Give this or `polygon`.
        #[serde(default)]
        polygon_file: Option<String>,
        /// Particle spacing (m).
        spacing: f64,
        /// Velocity (m/s).
        #[serde(default)]
        velocity: [f64; 2],
    },
    /// 2-D water whose surface elevation is a raster (`.asc` or `.tif`): particles on a
    /// lattice of `spacing` over the raster's extent (inside the domain), with the surface
    /// of the cell each lies in; cells without data, and points where the surface is not
    /// above the bed, are dry.
    SurfaceRaster {
        /// The surface elevation raster, relative to the scene's folder.
        path: String,
        /// Particle spacing (m).
        spacing: f64,
    },
}

impl FluidRegion {
    /// The particle spacing of the region.
    pub fn spacing(&self) -> f64 {
        match self {
            FluidRegion::Block1d { spacing, .. }
            | FluidRegion::Block2d { spacing, .. }
            | FluidRegion::Circle { spacing, .. }
            | FluidRegion::LevelFill { spacing, .. }
            | FluidRegion::SurfaceRaster { spacing, .. } => *spacing,
        }
    }
}

/// Outputs of a run. Each is switched on here; the CSV frames are on unless turned off.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// CSV frames (`frames.csv` plus one CSV per output time).
    #[serde(default = "default_true")]
    pub csv: bool,
    /// ParaView: one VTU per frame, a PVD time series, the bottom particles once.
    #[serde(default)]
    pub vtk: bool,
    /// Surfer DSAA grids `GRD_d/u/v` at each frame (2-D only), Shepard-interpolated on a
    /// regular grid of this cell size (the guide's `dx_grd, dy_grd`).
    #[serde(default)]
    pub surfer_grid: Option<GridCells>,
    /// SWE-SPHysics `PART_nnnn` files and the `DT` file, for the existing MATLAB scripts.
    #[serde(default)]
    pub swe_sphysics: bool,
    /// Gauges: time series of depth, surface elevation and velocity at points, one row at
    /// each `k·gauge_interval` (interpolated in time between the steps around it).
    #[serde(default)]
    pub gauges: Vec<GaugeSpec>,
    /// Sampling interval of the gauges (s); default: the output interval.
    #[serde(default)]
    pub gauge_interval: Option<f64>,
    /// PNG plots per frame (1-D profile with the exact solution where the scene has one,
    /// 2-D depth map) and of the gauge series at the end.
    #[serde(default)]
    pub plots: bool,
    /// Flood maps: per-cell maxima, arrival time and duration wet over every step, written
    /// as GeoTIFF, ESRI ASCII grid and PNG at each frame and at the end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flood_maps: Option<FloodMapSpec>,
}

/// The grid and threshold of the flood maps. Without `dx` the grid is the bed raster's own
/// (same origin, cells and shape); a scene without a raster bed must give `dx`. With `dx`
/// the grid starts at `origin` (default: the bed raster's south-west corner, else the
/// domain's) and covers the domain box.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloodMapSpec {
    /// Cell width (m).
    #[serde(default)]
    pub dx: Option<f64>,
    /// Cell height (m); default `dx`. In 1-D the grid is one row.
    #[serde(default)]
    pub dy: Option<f64>,
    /// South-west corner of the grid `[x, y]` (in 1-D `[x]`).
    #[serde(default)]
    pub origin: Option<Vec<f64>>,
    /// A cell is wet when its depth exceeds this (m; default 0.01, 1 cm): the arrival time
    /// is the first time it is wet, the duration the total time wet.
    #[serde(default = "default_wet_threshold")]
    pub threshold: f64,
    /// PNG maps beside the rasters (default on).
    #[serde(default = "default_true")]
    pub png: bool,
}

fn default_wet_threshold() -> f64 {
    0.01
}

/// Cell size of an output grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridCells {
    /// Cell size in x (m).
    pub dx: f64,
    /// Cell size in y (m).
    pub dy: f64,
}

/// A gauge: a named point where depth, surface and velocity are recorded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaugeSpec {
    /// Name (a CSV column prefix: letters, digits, `_` and `-`).
    pub name: String,
    /// Position, `dimension` components.
    pub at: Vec<f64>,
}

fn default_true() -> bool {
    true
}

impl Default for Output {
    fn default() -> Self {
        Output {
            csv: true,
            vtk: false,
            surfer_grid: None,
            swe_sphysics: false,
            gauges: Vec::new(),
            gauge_interval: None,
            plots: false,
            flood_maps: None,
        }
    }
}

/// Variable resolution (SCHEME.md §9): particles split where their area grows past a limit
/// and (optionally) merge where it falls below one, on a refinement grid over the domain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefinementSpec {
    /// Cell size of the refinement grid per axis (`dimension` values; the guide's
    /// `dxx_ref, dyy_ref`). Limits apply per cell, decided by the cell centre.
    pub grid_spacing: Vec<f64>,
    /// Largest number of fluid particles the run may have; a split that would exceed it stops
    /// the run with a clear error (exit 70). Default 2,000,000 (about 1.5 GB of state).
    #[serde(default = "default_max_particles")]
    pub max_particles: usize,
    /// Splitting; omitted means none.
    #[serde(default)]
    pub split: Option<SplitSpec>,
    /// Merging (coalescing); omitted means none.
    #[serde(default)]
    pub merge: Option<MergeSpec>,
    /// Which particles each pass of the scatter depth solve sums: `"exact"` (default: those
    /// whose sum reads a changed `h`, by exact distances) or `"list_rows"` (every list
    /// neighbour of an unconverged particle, the solve before 2026-12-25). Omitted is not
    /// written back, so older scene files keep their hash.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub active_set: Option<ActiveSetSpec>,
}

/// `refinement.active_set`: how the scatter depth solve picks the particles of each pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActiveSetSpec {
    /// The unconverged particles and those within `2·h_j` of one (`j` the unconverged
    /// particle, its `h` before or after the pass): lists are reused from the step.
    Exact,
    /// The unconverged particles and every neighbour in their rows of lists built fresh in
    /// the solve (reach `1.25·h`): the results of a run before 2026-12-25.
    ListRows,
}

fn default_max_particles() -> usize {
    2_000_000
}

/// Splitting of a particle into a family: hexagon plus centre in 2-D (7 particles), centre
/// plus two at `±ε h` in 1-D (3 particles).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitSpec {
    /// ε: daughters' distance from the centre in units of the mother's h (guide: 0.4).
    #[serde(default = "default_eta")]
    pub eta: f64,
    /// α: daughters' h as a fraction of the mother's (guide: 0.9).
    #[serde(default = "default_alpha")]
    pub alpha: f64,
    /// Particles not deeper than this are not split (m; the guide's `dw_min_ref`).
    #[serde(default)]
    pub min_depth: f64,
    /// Where there are no boxes: split when the area exceeds this fraction of the largest
    /// initial particle area, everywhere (default 0.9). Not allowed together with `boxes`.
    #[serde(default)]
    pub area_ratio: Option<f64>,
    /// Refinement boxes, each with its area ratio; a cell splits only if its centre lies
    /// strictly inside a box. Omitted or empty: split everywhere with `area_ratio`.
    #[serde(default)]
    pub boxes: Vec<AreaBoxSpec>,
    /// Generation cap: no daughter lighter than `λ_v^G` times the lightest initial particle
    /// (λ_v = 0.1369 in 2-D, 0.2175 in 1-D for ε 0.4, α 0.9). Default 4.
    #[serde(default = "default_generations")]
    pub max_generations: u32,
    /// How the hexagon of vertex daughters is turned (2-D): `"spread"` (default: away from
    /// the particles around it) or `"velocity"` (the guide's: a vertex along the flow).
    /// Omitted is not written back, so older scene files keep their hash.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<SplitOrientationSpec>,
}

/// `refinement.split.orientation`: how a 2-D split turns its hexagon of daughters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SplitOrientationSpec {
    /// Of twelve turns within 60° of the flow direction, the one whose vertices stand
    /// farthest from the particles around (and the daughters placed before it): no two
    /// daughters of neighbouring mothers land on each other.
    Spread,
    /// The SWE-SPHysics pattern: one vertex along the mother's velocity.
    Velocity,
}

fn default_eta() -> f64 {
    0.4
}
fn default_alpha() -> f64 {
    0.9
}
fn default_generations() -> u32 {
    4
}

/// Merging (coalescing) of mutual-nearest pairs of small particles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MergeSpec {
    /// Where there are no boxes: merge candidates have an area below this fraction of the
    /// largest initial particle area, everywhere. Not allowed together with `boxes`.
    #[serde(default)]
    pub area_ratio: Option<f64>,
    /// Merge boxes with their area ratio (cells decided by their centres, as for splitting).
    #[serde(default)]
    pub boxes: Vec<AreaBoxSpec>,
    /// Particles not deeper than this are not merged (m).
    #[serde(default)]
    pub min_depth: f64,
    /// No merged particle is heavier than this multiple of the heaviest initial particle
    /// (default 1: merging never coarsens past the initial resolution).
    #[serde(default = "default_mass_ratio")]
    pub max_mass_ratio: f64,
}

fn default_mass_ratio() -> f64 {
    1.0
}

/// A box of the refinement grid and its area ratio.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AreaBoxSpec {
    /// Lower corner (`dimension` values).
    pub min: Vec<f64>,
    /// Upper corner.
    pub max: Vec<f64>,
    /// Area limit as a fraction of the largest initial particle area (the guide's "ratio",
    /// 0.9 in its cases).
    pub area_ratio: f64,
}
