//! The two case-file layouts (1-D and 2-D), read in the generator's order and translated
//! field by field into a [`Scene`].

use super::reader::{LineReader, Value};
use super::sidefiles;
use super::{CaseDimension, CaseInput, ImportError, Imported, SideFile};
use crate::format::*;
use crate::validate::validate;
use std::fmt::Write;

/// Where a scene field came from: its case line, the value as written and what the line is.
struct Origin {
    field: String,
    line: usize,
    value: String,
    what: String,
}

/// Translation state: the reader, the origins of the fields, warnings and notes.
struct Ctx<'a> {
    input: &'a CaseInput<'a>,
    r: LineReader,
    origins: Vec<Origin>,
    warnings: Vec<String>,
    /// Sentences for the scene's description.
    notes: Vec<String>,
    side_files: Vec<SideFile>,
}

/// Domain margin behind an open boundary, in buffer spacings: the buffer zone is two rows
/// deep (SCHEME.md §8.2) and the scene's domain box must hold it; four spacings leave room
/// for buffer particles that move back before they are recycled.
const BUFFER_MARGIN: f64 = 4.0;

impl<'a> Ctx<'a> {
    fn new(input: &'a CaseInput<'a>) -> Ctx<'a> {
        Ctx {
            input,
            r: LineReader::new(input.path, input.text),
            origins: Vec::new(),
            warnings: Vec::new(),
            notes: Vec::new(),
            side_files: Vec::new(),
        }
    }

    fn origin(&mut self, field: impl Into<String>, v: &Value, what: &str) {
        self.origins.push(Origin {
            field: field.into(),
            line: v.line,
            value: v.text.clone(),
            what: what.to_string(),
        });
    }

    /// A real for scene field `field` (recorded for validation messages).
    fn real_for(&mut self, field: &str, what: &str) -> Result<f64, ImportError> {
        let (x, v) = self.r.real(what)?;
        self.origin(field, &v, what);
        Ok(x)
    }

    /// A real that must be > 0.
    fn positive_for(&mut self, field: &str, what: &str) -> Result<f64, ImportError> {
        let (x, v) = self
            .r
            .real_where(what, |x| x > 0.0, "expected a number > 0")?;
        self.origin(field, &v, what);
        Ok(x)
    }

    fn unsupported(&self, v: &Value, why: impl Into<String>) -> ImportError {
        ImportError::Unsupported {
            file: self.r.file().to_path_buf(),
            line: v.line,
            value: v.text.clone(),
            why: why.into(),
        }
    }

    /// The path of a file the case names (its folder joined with the name), for messages.
    fn beside_case(&self, name: &str) -> std::path::PathBuf {
        self.input
            .path
            .parent()
            .unwrap_or_else(|| std::path::Path::new(""))
            .join(name)
    }

    /// Read a file the case names (relative to the case's folder).
    fn named(&self, v: &Value, what: &str) -> Result<String, ImportError> {
        (self.input.read_named)(&v.text).map_err(|source| ImportError::Named {
            case: self.r.file().to_path_buf(),
            line: v.line,
            name: v.text.clone(),
            what: what.to_string(),
            source,
        })
    }

    /// Lines common to both layouts up to the Newton–Raphson block; `friction_line` reads the
    /// 2-D friction floor between α and MUSCL.
    fn head(&mut self, two_d: bool) -> Result<Head, ImportError> {
        let (restart, rv) = self.r.int("the start option (0 new run, 1 restart)")?;
        if restart < 0 {
            return Err(self.r.bad(
                &rv,
                "the start option",
                "expected 0 (new run) or 1 (restart)",
            ));
        }
        if restart >= 1 {
            let mode = if restart == 1 { 1 } else { 2 };
            self.warnings.push(format!(
                "line {}: the case asks for a restart (i_restartRun = {restart}). A scene describes the \
                 new run; Spate resumes from its own checkpoints instead of re-reading PART files: \
                 `spate run SCENE --out DIR --restart {mode}`",
                rv.line
            ));
            self.notes.push(format!(
                "The case was a restart (i_restartRun = {restart}); resume with `spate run --restart {mode}`."
            ));
        }
        self.r
            .yes_no("the debug option (1 detailed output every step, 0 no)")?;
        let rho_w = self.positive_for("physics.rho_w", "the fluid density (kg/m3)")?;
        let (ivisc, vv) = self.r.choice(
            "the stabilisation term",
            &[1, 2, 3],
            "1 (artificial viscosity), 2 (Lax-Friedrichs flux) or 3 (two-shock Riemann solver)",
        )?;
        self.origin("numerics.stabilisation", &vv, "the stabilisation term");
        let alpha = self.real_for(
            "numerics.stabilisation.alpha",
            "alpha of the artificial viscosity",
        )?;
        let friction_min_depth = if two_d {
            let (x, v) = self.r.real_where(
                "the minimum depth for the friction source term (m)",
                |x| x >= 0.0,
                "expected a depth ≥ 0",
            )?;
            self.origin(
                "friction.min_depth",
                &v,
                "the minimum depth for the friction term",
            );
            Some(x)
        } else {
            None
        };
        let (muscl, mv) = self
            .r
            .yes_no("the MUSCL option (0 no MUSCL reconstruction, 1 MUSCL)")?;
        self.origin("numerics.muscl", &mv, "the MUSCL option");
        let tolerance = self.positive_for(
            "numerics.newton_raphson.tolerance",
            "the Newton-Raphson tolerance",
        )?;
        let (every, ev) = self
            .r
            .int("the number of time steps between Newton-Raphson solves")?;
        if every < 1 {
            return Err(self.r.bad(
                &ev,
                "the number of time steps between Newton-Raphson solves",
                "expected an integer ≥ 1",
            ));
        }
        self.origin(
            "numerics.newton_raphson.every_steps",
            &ev,
            "the Newton-Raphson cadence",
        );
        let (max_it, mv2) = self
            .r
            .int("the maximum number of Newton-Raphson iterations")?;
        if max_it < 1 {
            return Err(self.r.bad(
                &mv2,
                "the maximum number of Newton-Raphson iterations",
                "expected an integer ≥ 1",
            ));
        }
        self.origin(
            "numerics.newton_raphson.max_iterations",
            &mv2,
            "the Newton-Raphson iteration cap",
        );
        let (var_dt, vd) = self.r.choice(
            "the variable time step option",
            &[1, 2],
            "1 (variable time step) or 2 (fixed)",
        )?;
        self.origin(
            "numerics.time_step.variable",
            &vd,
            "the variable time step option",
        );
        let dt = self.positive_for(
            "numerics.time_step.max",
            "the time step, or the largest one with a variable time step (s)",
        )?;
        let courant = self.real_for("numerics.time_step.courant", "the Courant number")?;
        let out = self.positive_for("time.output_interval", "the output interval (s)")?;
        let end = self.positive_for("time.end", "the end of the simulation (s)")?;
        let (trec, tv) = self.r.real_where(
            "the time of the first output (s)",
            |x| x >= 0.0,
            "expected a time ≥ 0",
        )?;
        if trec > 0.0 {
            self.warnings.push(format!(
                "line {}: the first output at {trec} s (trec_ini) is not applied: Spate writes frames at \
                 every k·{out} s from t = 0, so the frames before {trec} s are extra",
                tv.line
            ));
        }
        let coef = self.real_for(
            "numerics.h_coefficient",
            "the smoothing length coefficient h = coef·dx",
        )?;
        let stabilisation = match ivisc {
            1 => StabilisationSpec::ArtificialViscosity { alpha },
            2 => StabilisationSpec::LaxFriedrichs {},
            _ => StabilisationSpec::TwoShockRiemann {},
        };
        Ok(Head {
            rho_w,
            friction_min_depth,
            numerics: Numerics {
                stabilisation,
                muscl,
                newton_raphson: NewtonRaphson {
                    tolerance,
                    every_steps: u32::try_from(every).unwrap_or(u32::MAX),
                    max_iterations: u32::try_from(max_it).unwrap_or(u32::MAX),
                },
                time_step: TimeStep {
                    variable: var_dt == 1,
                    max: dt,
                    courant,
                    min: 1e-9,
                },
                h_coefficient: coef,
                h_cap_factor: 100.0,
                // the scene format's default (the balanced surface-gradient form), as in the
                // hand-written scenes of jobs/; "reference" would reproduce the Fortran's terms
                bed_balance: None,
                bed_lattice: None,
                exact_bed: None,
                film_absorption: None,
            },
            time: TimeControl {
                end,
                output_interval: out,
            },
        })
    }

    /// The compiler and precision lines that end every case file.
    fn tail(&mut self) -> Result<(), ImportError> {
        self.r.choice(
            "the compiler choice",
            &[1, 2, 3, 4],
            "1 (gfortran), 2 (ifort), 3 (Windows ifort/CVF) or 4 (Silverfrost FTN95)",
        )?;
        if self.r.at_end() {
            // the guide's 1-D case 3 listing ends here; precision does not matter to Spate
            self.notes.push(
                "The case file has no precision line (Spate computes in double precision).".into(),
            );
        } else {
            self.r.choice(
                "the precision",
                &[1, 2],
                "1 (single precision) or 2 (double precision)",
            )?;
        }
        if let Some(first) = self.r.rest().first() {
            self.warnings.push(format!(
                "lines {} to {} come after the last value the generator reads and are ignored",
                first.line,
                self.r.rest().last().map_or(first.line, |v| v.line)
            ));
        }
        Ok(())
    }

    /// Trace validation problems back to their case lines: the line of the field itself, or
    /// the lines of everything under it (a wall, a block), or of the nearest field above it.
    fn invalid(&self, problems: Vec<crate::Problem>) -> ImportError {
        let lines = problems
            .iter()
            .map(|p| {
                let exact: Vec<&Origin> =
                    self.origins.iter().filter(|o| o.field == p.field).collect();
                let under: Vec<&Origin> = self
                    .origins
                    .iter()
                    .filter(|o| o.field.starts_with(&format!("{}.", p.field)))
                    .collect();
                let above = self
                    .origins
                    .iter()
                    .filter(|o| p.field.starts_with(&format!("{}.", o.field)))
                    .max_by_key(|o| o.field.len());
                let scene = format!("{} = {}: {}", p.field, p.value, p.expected);
                match (exact.as_slice(), under.as_slice(), above) {
                    ([o], _, _) | ([], [o], _) => {
                        format!(
                            "  line {} ({}): `{}` gives {scene}",
                            o.line, o.what, o.value
                        )
                    }
                    ([], [], Some(o)) => {
                        format!(
                            "  line {} ({}): `{}` gives {scene}",
                            o.line, o.what, o.value
                        )
                    }
                    ([], [], None) => format!("  {scene}"),
                    (many, [], _) | ([], many, _) | (many, _, _) => {
                        let lo = many.iter().map(|o| o.line).min().unwrap_or(0);
                        let hi = many.iter().map(|o| o.line).max().unwrap_or(0);
                        format!("  lines {lo}-{hi}: {scene}")
                    }
                }
            })
            .collect();
        ImportError::Invalid {
            file: self.r.file().to_path_buf(),
            problems: lines,
        }
    }

    fn finish(self, mut scene: Scene, dimension: CaseDimension) -> Result<Imported, ImportError> {
        let mut d = format!(
            "Imported from the SWE-SPHysics {} case file `{}` by `spate import swe-sphysics`.",
            match dimension {
                CaseDimension::One => "1-D",
                CaseDimension::Two => "2-D",
            },
            self.input.path.file_name().map_or_else(
                || self.input.path.display().to_string(),
                |n| n.to_string_lossy().into_owned()
            )
        );
        for n in &self.notes {
            let _ = write!(d, " {n}");
        }
        scene.description = d;
        let problems = validate(&scene);
        if !problems.is_empty() {
            return Err(self.invalid(problems));
        }
        Ok(Imported {
            scene,
            dimension,
            side_files: self.side_files,
            warnings: self.warnings,
        })
    }
}

/// The lines both layouts share.
struct Head {
    rho_w: f64,
    friction_min_depth: Option<f64>,
    numerics: Numerics,
    time: TimeControl,
}

fn scene_name(input: &CaseInput) -> String {
    input
        .path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.trim().is_empty())
        .unwrap_or_else(|| "imported".into())
}

fn output(surfer_grid: Option<GridCells>) -> Output {
    Output {
        csv: true,
        vtk: false,
        surfer_grid,
        // the reference writes PART_nnnn and DT at every output: keep them for its scripts
        swe_sphysics: true,
        gauges: Vec::new(),
        gauge_interval: None,
        plots: false,
        // the case files have no flood maps (SWE-SPHysics writes frames only)
        flood_maps: None,
    }
}

/// Translate a case file (see [`CaseInput`]).
pub fn translate(input: &CaseInput) -> Result<Imported, ImportError> {
    match input.dimension {
        Some(CaseDimension::One) => one_d(input),
        Some(CaseDimension::Two) => two_d(input),
        None => match (two_d(input), one_d(input)) {
            (Ok(i), Err(_)) | (Err(_), Ok(i)) => Ok(i),
            (Ok(_), Ok(_)) => Err(ImportError::Ambiguous {
                file: input.path.to_path_buf(),
            }),
            (Err(e2), Err(e1)) => {
                let (first, first_dim, second, other_dim) = if e2.line() >= e1.line() {
                    (e2, "2-D", e1, "1")
                } else {
                    (e1, "1-D", e2, "2")
                };
                Err(ImportError::Undetermined {
                    first: Box::new(first),
                    first_dim,
                    second: Box::new(second),
                    other_dim,
                })
            }
        },
    }
}

/// Bed elevation of a 1-D analytic bed at `x` (as `build` computes it).
fn bed_1d_at(bed: &Bed, x: f64) -> f64 {
    match bed {
        Bed::PlaneSlope {
            flat_until,
            elevation,
            slope_degrees,
            ..
        } => {
            if x <= *flat_until {
                *elevation
            } else {
                elevation + (x - flat_until) * slope_degrees.to_radians().tan()
            }
        }
        Bed::Parabolic { x0, y0, a, h0, .. } => {
            let s = ((x - x0) / a).clamp(-1.0, 1.0);
            y0 + h0 * s * s
        }
        _ => 0.0,
    }
}

/// One 1-D open boundary as read (the surface is converted to a depth once the bed is known).
struct End1d {
    at: f64,
    normal: f64,
    flow: FlowKind,
    spacing: f64,
    surface: f64,
    surface_line: Value,
    velocity: f64,
}

fn one_d(input: &CaseInput) -> Result<Imported, ImportError> {
    let mut c = Ctx::new(input);
    let head = c.head(false)?;
    let length = c.positive_for("domain.max", "the length of the domain (m)")?;
    let (open, _) = c.r.choice(
        "the open boundaries",
        &[0, 1, 2, 3],
        "0 (none), 1 (upstream), 2 (downstream) or 3 (both)",
    )?;
    let mut ends: Vec<End1d> = Vec::new();
    for (side, kinds, at, normal) in [
        ("upstream", [2, 3], 0.0, 1.0),
        ("downstream", [4, 5], length, -1.0),
    ] {
        let wanted = match side {
            "upstream" => open == 1 || open == 3,
            _ => open == 2 || open == 3,
        };
        if !wanted {
            continue;
        }
        let k = ends.len();
        let (kind, kv) = c.r.choice(
            &format!("the kind of the {side} open boundary"),
            &kinds,
            &format!("{} (inflow) or {} (outflow)", kinds[0], kinds[1]),
        )?;
        c.origin(
            format!("open_boundaries[{k}].flow"),
            &kv,
            "the open boundary kind",
        );
        let spacing = c.positive_for(
            &format!("open_boundaries[{k}].spacing"),
            &format!("dx of the {side} open boundary (m)"),
        )?;
        let (surface, sv) = c.r.real(&format!(
            "the water surface elevation of the {side} open boundary (m)"
        ))?;
        c.origin(
            format!("open_boundaries[{k}].values.steady.depth"),
            &sv,
            "the open boundary surface elevation",
        );
        let velocity = c.real_for(
            &format!("open_boundaries[{k}].values.steady.velocity"),
            &format!("the velocity of the {side} open boundary (m/s)"),
        )?;
        ends.push(End1d {
            at,
            normal,
            flow: if kind == kinds[0] {
                FlowKind::Inflow
            } else {
                FlowKind::Outflow
            },
            spacing,
            surface,
            surface_line: sv,
            velocity,
        });
    }
    let coef = head.numerics.h_coefficient;
    let (bed_type, bv) = c.r.choice(
        "the bed profile",
        &[1, 2, 3],
        "1 (plane slope) or 2 (parabolic)",
    )?;
    let bed = match bed_type {
        1 => {
            let spacing =
                c.positive_for("bed.spacing", "the distance between bottom particles (m)")?;
            let flat_until = c.real_for("bed.flat_until", "xini, the end of the flat part (m)")?;
            let elevation = c.real_for("bed.elevation", "the elevation between 0 and xini (m)")?;
            let slope_degrees = c.real_for("bed.slope_degrees", "the beach slope (degrees)")?;
            Bed::PlaneSlope {
                spacing,
                flat_until,
                elevation,
                slope_degrees,
                h_coefficient: coef,
                manning: 0.0,
            }
        }
        2 => {
            let spacing =
                c.positive_for("bed.spacing", "the distance between bottom particles (m)")?;
            let x0 = c.real_for("bed.x0", "x0 of the parabola y - y0 = h0((x - x0)/a)^2 (m)")?;
            let y0 = c.real_for("bed.y0", "y0 of the parabola (m)")?;
            let a = c.positive_for("bed.a", "a of the parabola (m)")?;
            let h0 = c.real_for("bed.h0", "h0 of the parabola (m)")?;
            Bed::Parabolic {
                spacing,
                x0,
                y0,
                a,
                h0,
                h_coefficient: coef,
                manning: 0.0,
            }
        }
        _ => {
            return Err(c.unsupported(
                &bv,
                "a 1-D bed profile from a file: the 1-D generator's file layout is not documented \
                 (the guide lists only 1 = plane slope and 2 = parabolic in 1-D); write the bed as \
                 Spate's 1-D bed file (`x b n h_b length` rows) and name it in the scene's `bed`",
            ))
        }
    };
    let mut fluid = Vec::new();
    loop {
        let k = fluid.len();
        let n = k + 1;
        let from = c.real_for(
            &format!("fluid[{k}].from"),
            &format!("the start of fluid block {n} (m)"),
        )?;
        let to = c.real_for(
            &format!("fluid[{k}].to"),
            &format!("the end of fluid block {n} (m)"),
        )?;
        let s0 = c.real_for(
            &format!("fluid[{k}].surface"),
            &format!("the surface elevation at the start of fluid block {n} (m)"),
        )?;
        let s1 = c.real_for(
            &format!("fluid[{k}].surface"),
            &format!("the surface elevation at the end of fluid block {n} (m)"),
        )?;
        let u0 = c.real_for(
            &format!("fluid[{k}].velocity"),
            &format!("the velocity at the start of fluid block {n} (m/s)"),
        )?;
        let u1 = c.real_for(
            &format!("fluid[{k}].velocity"),
            &format!("the velocity at the end of fluid block {n} (m/s)"),
        )?;
        let spacing = c.positive_for(
            &format!("fluid[{k}].spacing"),
            &format!("the particle spacing of fluid block {n} (m)"),
        )?;
        fluid.push(FluidRegion::Block1d {
            from,
            to,
            spacing,
            surface: [s0, s1],
            velocity: [u0, u1],
        });
        let (more, _) =
            c.r.yes_no("whether another fluid block follows (1 yes, 0 no)")?;
        if !more {
            break;
        }
    }
    c.tail()?;
    let mut lo = 0.0f64;
    let mut hi = length;
    let mut open_boundaries = Vec::new();
    for e in &ends {
        let b = bed_1d_at(&bed, e.at);
        let depth = e.surface - b;
        if depth <= 0.0 {
            return Err(c.r.bad(
                &e.surface_line,
                "the water surface elevation of an open boundary",
                &format!("expected a surface above the bed there ({b} m)"),
            ));
        }
        if e.normal > 0.0 {
            lo = lo.min(e.at - BUFFER_MARGIN * e.spacing);
        } else {
            hi = hi.max(e.at + BUFFER_MARGIN * e.spacing);
        }
        open_boundaries.push(OpenBoundarySpec::End {
            at: e.at,
            normal: e.normal,
            flow: e.flow,
            spacing: e.spacing,
            min_distance: None,
            values: BoundaryValues::Steady {
                depth,
                velocity: e.velocity,
            },
        });
    }
    let scene = Scene {
        name: scene_name(input),
        description: String::new(),
        dimension: 1,
        physics: Physics {
            g: 9.81,
            rho_w: head.rho_w,
        },
        numerics: head.numerics,
        time: head.time,
        domain: Domain {
            min: vec![lo],
            max: vec![hi],
        },
        bed,
        friction: None,
        walls: Vec::new(),
        open_boundaries,
        fluid,
        output: output(None),
        refinement: None,
    };
    c.finish(scene, CaseDimension::One)
}

fn two_d(input: &CaseInput) -> Result<Imported, ImportError> {
    let mut c = Ctx::new(input);
    let head = c.head(true)?;
    let vlx = c.positive_for("domain.max", "the x length of the domain (m)")?;
    let vly = c.positive_for("domain.max", "the y length of the domain (m)")?;
    let dx_grd = c.real_for("output.surfer_grid.dx", "the x size of the output grid (m)")?;
    let dy_grd = c.real_for("output.surfer_grid.dy", "the y size of the output grid (m)")?;
    let end_time = head.time.end;

    // open boundaries (subroutine open_boundary)
    let mut open_boundaries = Vec::new();
    let (open, _) = c.r.yes_no("the open boundaries option (1 yes, 0 no)")?;
    if open {
        let (distmin, dv) = c.r.real_where(
            "the minimum distance between particles in the buffer zone (m)",
            |x| x > 0.0,
            "expected a distance > 0",
        )?;
        let (count, cv) = c.r.int("the number of open boundaries")?;
        if count < 1 {
            return Err(c.r.bad(
                &cv,
                "the number of open boundaries",
                "expected an integer ≥ 1",
            ));
        }
        for k in 0..count as usize {
            let n = k + 1;
            let f = format!("open_boundaries[{k}]");
            c.origin(
                format!("{f}.min_distance"),
                &dv,
                "the minimum buffer distance",
            );
            let (kind, kv) = c.r.choice(
                &format!("the kind of open boundary {n}"),
                &[2, 3],
                "2 (inflow) or 3 (outflow)",
            )?;
            c.origin(format!("{f}.flow"), &kv, "the open boundary kind");
            let x0 = c.real_for(
                &format!("{f}.start"),
                &format!("the x start of open boundary {n} (m)"),
            )?;
            let y0 = c.real_for(
                &format!("{f}.start"),
                &format!("the y start of open boundary {n} (m)"),
            )?;
            let len = c.positive_for(
                &format!("{f}.end"),
                &format!("the length of open boundary {n} (m)"),
            )?;
            let nx = c.real_for(
                &format!("{f}.normal"),
                &format!("the x component of the normal of open boundary {n}"),
            )?;
            let ny = c.real_for(
                &format!("{f}.normal"),
                &format!("the y component of the normal of open boundary {n}"),
            )?;
            let (sigma, sv) = c.r.real_where(
                &format!("the orientation of open boundary {n} (1 if z exits the x-y plane, -1 if it enters)"),
                |s| s == 1.0 || s == -1.0,
                "expected 1 or -1",
            )?;
            c.origin(format!("{f}.end"), &sv, "the open boundary orientation");
            let spacing = c.positive_for(
                &format!("{f}.spacing"),
                &format!("dx of the particles of open boundary {n} (m)"),
            )?;
            let (steady, _) = c.r.choice(
                &format!("whether open boundary {n} is steady"),
                &[0, 1],
                "0 (steady) or 1 (a time series file)",
            )?;
            let values = if steady == 0 {
                let depth = c.real_for(
                    &format!("{f}.values.steady.depth"),
                    &format!("the water depth of open boundary {n} (m)"),
                )?;
                let velocity = c.real_for(
                    &format!("{f}.values.steady.velocity"),
                    &format!("the velocity of open boundary {n} (m/s)"),
                )?;
                BoundaryValues::Steady { depth, velocity }
            } else {
                let name = c.r.word(&format!("the series file of open boundary {n}"))?;
                let text = c.named(&name, "an open-boundary series")?;
                let path = c.beside_case(&name.text);
                let s = sidefiles::series(&path, &text, &name.text, end_time)?;
                if let Some(t) = s.extended_to {
                    c.warnings.push(format!(
                        "line {}: the series `{}` ends at {} s, before the end time {t} s; the \
                         reference keeps the last value after the series ends, so the imported \
                         series holds it with one more row at {t} s",
                        name.line, name.text, s.last_time
                    ));
                }
                let file = format!("{}.obc{n}.txt", input.side_prefix);
                c.side_files.push(SideFile {
                    name: file.clone(),
                    contents: s.text,
                });
                c.origin(format!("{f}.values.series"), &name, "the series file");
                BoundaryValues::Series(file)
            };
            // the boundary runs from P0 along σ·(−n_y, n_x) (SCHEME.md §8.1)
            let end = [x0 - sigma * ny * len, y0 + sigma * nx * len];
            open_boundaries.push(OpenBoundarySpec::Segment {
                start: [x0, y0],
                end,
                normal: [nx, ny],
                flow: if kind == 2 {
                    FlowKind::Inflow
                } else {
                    FlowKind::Outflow
                },
                spacing,
                min_distance: Some(distmin),
                values,
            });
        }
    }

    // closed boundaries (subroutine closed_boundary)
    let mut walls = Vec::new();
    let (closed, _) = c.r.yes_no("the closed boundaries option (1 yes, 0 no)")?;
    if closed {
        let (mut more, _) =
            c.r.yes_no("whether a straight closed boundary follows (1 yes, 0 no)")?;
        while more {
            let k = walls.len();
            let n = k + 1;
            let f = format!("walls[{k}]");
            let x0 = c.real_for(
                &format!("{f}.start"),
                &format!("the x start of closed boundary {n} (m)"),
            )?;
            let y0 = c.real_for(
                &format!("{f}.start"),
                &format!("the y start of closed boundary {n} (m)"),
            )?;
            let (m0, mv0) = c.r.yes_no(&format!(
                "the start marker of closed boundary {n} (1 adds a corner particle, 0 no)"
            ))?;
            c.origin(format!("{f}.markers"), &mv0, "the start marker");
            let x1 = c.real_for(
                &format!("{f}.end"),
                &format!("the x end of closed boundary {n} (m)"),
            )?;
            let y1 = c.real_for(
                &format!("{f}.end"),
                &format!("the y end of closed boundary {n} (m)"),
            )?;
            let (m1, mv1) = c.r.yes_no(&format!(
                "the end marker of closed boundary {n} (1 adds a corner particle, 0 no)"
            ))?;
            c.origin(format!("{f}.markers"), &mv1, "the end marker");
            let spacing = c.positive_for(
                &format!("{f}.spacing"),
                &format!("the distance between virtual particles of closed boundary {n} (m)"),
            )?;
            let nx = c.real_for(
                &format!("{f}.normal"),
                &format!("the x component of the inward normal of closed boundary {n}"),
            )?;
            let ny = c.real_for(
                &format!("{f}.normal"),
                &format!("the y component of the inward normal of closed boundary {n}"),
            )?;
            walls.push(Wall::Segment {
                start: [x0, y0],
                end: [x1, y1],
                normal: [nx, ny],
                spacing,
                markers: [m0, m1],
            });
            more =
                c.r.yes_no("whether another straight closed boundary follows (1 yes, 0 no)")?
                    .0;
        }
        let (mut more, _) =
            c.r.yes_no("whether a circular closed boundary follows (1 yes, 0 no)")?;
        while more {
            let k = walls.len();
            let n = k + 1;
            let f = format!("walls[{k}]");
            let xc = c.real_for(
                &format!("{f}.center"),
                &format!("the x centre of circular closed boundary {n} (m)"),
            )?;
            let yc = c.real_for(
                &format!("{f}.center"),
                &format!("the y centre of circular closed boundary {n} (m)"),
            )?;
            let radius = c.positive_for(
                &format!("{f}.radius"),
                &format!("the radius of circular closed boundary {n} (m)"),
            )?;
            let spacing = c.positive_for(
                &format!("{f}.spacing"),
                &format!(
                    "the distance between virtual particles of circular closed boundary {n} (m)"
                ),
            )?;
            walls.push(Wall::Circle {
                center: [xc, yc],
                radius,
                spacing,
            });
            more =
                c.r.yes_no("whether another circular closed boundary follows (1 yes, 0 no)")?
                    .0;
        }
    }

    // domain: the case's box, widened to hold every open boundary's buffer zone
    let mut lo = [0.0f64, 0.0];
    let mut hi = [vlx, vly];
    for b in &open_boundaries {
        if let OpenBoundarySpec::Segment {
            start,
            end,
            normal,
            spacing,
            ..
        } = b
        {
            for p in [start, end] {
                for (d, q) in [
                    p[0] - BUFFER_MARGIN * spacing * normal[0],
                    p[1] - BUFFER_MARGIN * spacing * normal[1],
                ]
                .into_iter()
                .enumerate()
                {
                    lo[d] = lo[d].min(q);
                    hi[d] = hi[d].max(q);
                }
            }
        }
    }
    if lo != [0.0, 0.0] || hi != [vlx, vly] {
        c.notes.push(format!(
            "The domain box [{}, {}] x [{}, {}] widens the case's {vlx} x {vly} m to hold the open boundaries' buffer zones.",
            lo[0], hi[0], lo[1], hi[1]
        ));
    }

    // bed (slopingBed = blocks, parabolicBed, read_bedProfile)
    let (bed_type, _) = c.r.choice(
        "the bed profile",
        &[0, 1, 2, 3],
        "1 (flat bed in blocks), 2 (parabolic basin) or 3 (bed profile from a file)",
    )?;
    let mut has_friction = false;
    let bed = match bed_type {
        0 => Bed::Flat {
            elevation: 0.0,
            manning: 0.0,
        },
        1 => {
            let mut blocks = Vec::new();
            loop {
                let k = blocks.len();
                let n = k + 1;
                let f = format!("bed.blocks[{k}]");
                let (x0, xv) = c.r.real(&format!("the x position of bed block {n} (m)"))?;
                c.origin(format!("{f}.min"), &xv, "the bed block position");
                let y0 = c.real_for(
                    &format!("{f}.min"),
                    &format!("the y position of bed block {n} (m)"),
                )?;
                let lx = c.positive_for(
                    &format!("{f}.max"),
                    &format!("the length of bed block {n} (m)"),
                )?;
                let ly = c.positive_for(
                    &format!("{f}.max"),
                    &format!("the height of bed block {n} (m)"),
                )?;
                let spacing = c.positive_for(
                    &format!("{f}.spacing"),
                    &format!("the bottom particle spacing of bed block {n} (m)"),
                )?;
                let h_coefficient = c.real_for(
                    &format!("{f}.h_coefficient"),
                    &format!("the smoothing length coefficient of bed block {n}"),
                )?;
                let (manning, mv) = c.r.real_where(
                    &format!("the Manning coefficient of bed block {n}"),
                    |x| x >= 0.0,
                    "expected a coefficient ≥ 0",
                )?;
                c.origin(format!("{f}.manning"), &mv, "the Manning coefficient");
                let elevation = c.real_for(
                    &format!("{f}.elevation"),
                    &format!("the elevation of bed block {n} (m)"),
                )?;
                has_friction |= manning > 0.0;
                blocks.push(BedBlock {
                    min: vec![x0, y0],
                    max: vec![x0 + lx, y0 + ly],
                    elevation,
                    spacing,
                    h_coefficient,
                    manning,
                });
                if !c
                    .r
                    .yes_no("whether another bed block follows (1 yes, 0 no)")?
                    .0
                {
                    break;
                }
            }
            let covers = |b: &BedBlock| {
                b.min[0] <= lo[0] && b.min[1] <= lo[1] && b.max[0] >= hi[0] && b.max[1] >= hi[1]
            };
            if blocks.len() == 1 && covers(&blocks[0]) {
                let b = &blocks[0];
                {
                    c.notes.push(format!(
                        "The case's one bed block covers the whole domain at one elevation and Manning \
                         coefficient, so it is imported as a flat bed (elevation {}, Manning {}; no bottom particles).",
                        b.elevation, b.manning
                    ));
                    Bed::Flat {
                        elevation: b.elevation,
                        manning: b.manning,
                    }
                }
            } else {
                Bed::Blocks { blocks }
            }
        }
        2 => {
            let a = c.positive_for("bed.a", "a of the basin b = h0 (x^2 + y^2)/a^2 (m)")?;
            let h0 = c.real_for("bed.h0", "h0 of the basin (m)")?;
            let (lxb, lv) = c.r.real_where(
                "the length of the basin's bed (m)",
                |x| x > 0.0,
                "expected a length > 0",
            )?;
            let (lyb, _) = c.r.real_where(
                "the height of the basin's bed (m)",
                |x| x > 0.0,
                "expected a length > 0",
            )?;
            let spacing = c.positive_for("bed.spacing", "the bottom particle spacing (m)")?;
            let h_coefficient = c.real_for(
                "bed.h_coefficient",
                "the bottom smoothing length coefficient",
            )?;
            let (manning, mv) = c.r.real_where(
                "the Manning coefficient",
                |x| x >= 0.0,
                "expected a coefficient ≥ 0",
            )?;
            c.origin("bed.manning", &mv, "the Manning coefficient");
            has_friction = manning > 0.0;
            if lo != [0.0, 0.0] || hi != [lxb, lyb] {
                return Err(c.unsupported(
                    &lv,
                    format!(
                        "the basin's bed covers {lxb} x {lyb} m from the origin, but the scene's \
                         paraboloid bed covers the domain box [{}, {}] x [{}, {}]; make them equal",
                        lo[0], hi[0], lo[1], hi[1]
                    ),
                ));
            }
            Bed::Paraboloid {
                spacing,
                center: vec![0.5 * lxb, 0.5 * lyb],
                a,
                h0,
                h_coefficient,
                manning,
            }
        }
        _ => {
            let name = c.r.word("the bed profile file name")?;
            let text = c.named(&name, "the bed profile")?;
            let p = sidefiles::bed_profile(&c.beside_case(&name.text), &text, &name.text)?;
            has_friction = p.has_friction;
            let file = format!("{}.bed.txt", input.side_prefix);
            c.side_files.push(SideFile {
                name: file.clone(),
                contents: p.text,
            });
            c.origin("bed.path", &name, "the bed profile file");
            c.notes.push(format!(
                "Bed: {} bottom particles from `{}`.",
                p.rows, name.text
            ));
            Bed::File { path: file }
        }
    };

    // fluid (surface_define, surface_circular)
    let (dist, dv) = c.r.choice(
        "the fluid particle distribution",
        &[1, 2],
        "1 (square blocks) or 2 (circular)",
    )?;
    let mut fluid = Vec::new();
    if dist == 1 {
        loop {
            let k = fluid.len();
            let n = k + 1;
            let f = format!("fluid[{k}]");
            let x0 = c.real_for(
                &format!("{f}.origin"),
                &format!("the x position of fluid block {n} (m)"),
            )?;
            let y0 = c.real_for(
                &format!("{f}.origin"),
                &format!("the y position of fluid block {n} (m)"),
            )?;
            let lx = c.positive_for(
                &format!("{f}.size"),
                &format!("the length of fluid block {n} (m)"),
            )?;
            let ly = c.positive_for(
                &format!("{f}.size"),
                &format!("the height of fluid block {n} (m)"),
            )?;
            let corners = ["South-West", "South-East", "North-West", "North-East"];
            let mut surface = [0.0; 4];
            for (q, corner) in corners.iter().enumerate() {
                surface[q] = c.real_for(
                    &format!("{f}.surface"),
                    &format!(
                        "the water surface elevation at the {corner} corner of fluid block {n} (m)"
                    ),
                )?;
            }
            let mut u = [0.0; 4];
            for (q, corner) in corners.iter().enumerate() {
                u[q] = c.real_for(
                    &format!("{f}.u"),
                    &format!("the x velocity at the {corner} corner of fluid block {n} (m/s)"),
                )?;
            }
            let mut v = [0.0; 4];
            for (q, corner) in corners.iter().enumerate() {
                v[q] = c.real_for(
                    &format!("{f}.v"),
                    &format!("the y velocity at the {corner} corner of fluid block {n} (m/s)"),
                )?;
            }
            let spacing = c.positive_for(
                &format!("{f}.spacing"),
                &format!("the particle spacing of fluid block {n} (m)"),
            )?;
            fluid.push(FluidRegion::Block2d {
                origin: [x0, y0],
                size: [lx, ly],
                spacing,
                surface,
                u,
                v,
                rotation_degrees: 0.0,
            });
            if !c
                .r
                .yes_no("whether another fluid block follows (1 yes, 0 no)")?
                .0
            {
                break;
            }
        }
    } else {
        let xc = c.real_for("fluid[0].center", "the x centre of the circle (m)")?;
        let yc = c.real_for("fluid[0].center", "the y centre of the circle (m)")?;
        let radius = c.positive_for("fluid[0].radius", "the radius of the inside circle (m)")?;
        let spacing = c.positive_for(
            "fluid[0].spacing",
            "the particle distance inside the circle (m)",
        )?;
        let surface = c.real_for(
            "fluid[0].surface",
            "the water surface elevation inside the circle (m)",
        )?;
        let u = c.real_for(
            "fluid[0].velocity",
            "the x velocity inside the circle (m/s)",
        )?;
        let v = c.real_for(
            "fluid[0].velocity",
            "the y velocity inside the circle (m/s)",
        )?;
        c.r.real("the particle distance outside the circle (m)")?;
        let (outside, ov) =
            c.r.real("the water surface elevation outside the circle (m; 0 for dry)")?;
        c.r.real("the x velocity outside the circle (m/s)")?;
        c.r.real("the y velocity outside the circle (m/s)")?;
        if outside > 0.0 {
            return Err(c.unsupported(
                &ov,
                "water outside the circle (rings out to the domain edge) has no counterpart in the \
                 scene format; use 0 (dry outside) or describe the outside water with block_2d regions",
            ));
        }
        c.warnings.push(format!(
            "line {}: the circular distribution becomes a `circle` region: Spate's rings hold \
             round(2πr/Δ) particles each, alternate rings offset by half a slot, where the reference \
             fills four quadrants of int(πr/2Δ)+1 particles; counts and positions differ",
            dv.line
        ));
        fluid.push(FluidRegion::Circle {
            center: [xc, yc],
            radius,
            spacing,
            surface,
            velocity: [u, v],
        });
    }

    // splitting (refinement, refim_param) -> the scene's `refinement.split`
    let (refine, _) =
        c.r.yes_no("the refinement (particle splitting) option (1 yes, 0 no)")?;
    let mut eta_alpha = (0.4, 0.9);
    if refine {
        let (eta, _) =
            c.r.real("eta, the distance coefficient of refined particles")?;
        let (alpha, _) =
            c.r.real("alpha, the smoothing length coefficient of refined particles")?;
        eta_alpha = (eta, alpha);
    }
    let (gx, _) = c.r.real("the x size of the refinement grid (m)")?;
    let (gy, _) = c.r.real("the y size of the refinement grid (m)")?;
    let (dmin, _) = c.r.real("the minimum water depth for splitting (m)")?;
    let mut refinement = None;
    if refine {
        let mut boxes = Vec::new();
        loop {
            let (x0, _) = c.r.real("x_min of the refinement box (m)")?;
            let (y0, _) = c.r.real("y_min of the refinement box (m)")?;
            let (x1, _) = c.r.real("x_max of the refinement box (m)")?;
            let (y1, _) = c.r.real("y_max of the refinement box (m)")?;
            let (ratio, _) = c.r.real("the area ratio for splitting in the box")?;
            boxes.push(AreaBoxSpec {
                min: vec![x0, y0],
                max: vec![x1, y1],
                area_ratio: ratio,
            });
            let (more, _) =
                c.r.yes_no("whether another refinement box follows (1 yes, 0 no)")?;
            if !more {
                break;
            }
        }
        refinement = Some(RefinementSpec {
            grid_spacing: vec![gx, gy],
            max_particles: 2_000_000,
            split: Some(SplitSpec {
                eta: eta_alpha.0,
                alpha: eta_alpha.1,
                min_depth: dmin,
                area_ratio: None,
                boxes,
                max_generations: 4,
                // Spate's default (hexagons turned away from their neighbours), as every
                // scene that omits it; "velocity" would be the seed's pattern
                orientation: None,
            }),
            merge: None,
            active_set: None,
        });
    }
    c.tail()?;

    let friction = match head.friction_min_depth {
        Some(min_depth) if has_friction => Some(Friction { min_depth }),
        _ => None,
    };
    let scene = Scene {
        name: scene_name(input),
        description: String::new(),
        dimension: 2,
        physics: Physics {
            g: 9.81,
            rho_w: head.rho_w,
        },
        numerics: head.numerics,
        time: head.time,
        domain: Domain {
            min: lo.to_vec(),
            max: hi.to_vec(),
        },
        bed,
        friction,
        walls,
        open_boundaries,
        fluid,
        output: output(Some(GridCells {
            dx: dx_grd,
            dy: dy_grd,
        })),
        refinement,
    };
    c.finish(scene, CaseDimension::Two)
}
