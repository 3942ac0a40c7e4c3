//! Building the initial solver state from a scene, as the SWE-SPHysics generator does.

use crate::error::SceneError;
use crate::format::*;
use spate_sph::kernel::w;
use spate_sph::open::{Buffer, Flow, OpenBoundaries, OpenBoundary};
use spate_sph::{
    bed_elevation_at, BedBalance, BottomParticles, ExactBed, Fluid, MassLedger, Params, Solver,
    Stabilisation, State, Vector, WallShape, Walls,
};
use std::path::Path;

/// A ready-to-run simulation of either dimension.
pub enum Simulation {
    /// A 1-D run.
    D1(Run<1>),
    /// A 2-D run.
    D2(Run<2>),
}

/// A solver and its state.
pub struct Run<const D: usize> {
    /// The solver assembled for the scene's model.
    pub solver: Solver<D>,
    /// The state (initial, or loaded from a checkpoint).
    pub state: State<D>,
}

/// Cells per direction of the generator, `int(L/Δ) + 1` (with a tolerance so that an exact
/// integer ratio is not lost to rounding), and the realised spacing `L/n`.
fn cells(length: f64, spacing: f64) -> (usize, f64) {
    let n = (length / spacing * (1.0 + 1e-12)).floor() as usize + 1;
    (n, length / n as f64)
}

/// Open boundaries of the scene with their initial buffer particles (SCHEME.md §8.2): `N`
/// columns (`N = int(L/Δo) + 1`, `Δo ← L/N`) of two rows at `ξ = −½Δo, −1½Δo` behind each
/// boundary, with mass `ρw·d_bc(0)·Δo^D/lattice`. `None` without open boundaries.
fn open_boundaries<const D: usize>(
    scene: &Scene,
    base: &Path,
    next_id: u64,
    bottom: Option<&BottomParticles<D>>,
) -> Result<Option<OpenBoundaries<D>>, SceneError> {
    if scene.open_boundaries.is_empty() {
        return Ok(None);
    }
    let rw = scene.physics.rho_w;
    let coef = scene.numerics.h_coefficient;
    let mut ob = OpenBoundaries::<D> {
        next_id,
        ..Default::default()
    };
    let mut buffer = Buffer::<D>::default();
    for (bi, spec) in scene.open_boundaries.iter().enumerate() {
        // width and midpoint of the boundary (hydrographs need them)
        let (width, mid) = match spec {
            OpenBoundarySpec::Segment { start, end, .. } => (
                ((end[0] - start[0]).powi(2) + (end[1] - start[1]).powi(2)).sqrt(),
                vector::<D>(&[0.5 * (start[0] + end[0]), 0.5 * (start[1] + end[1])]),
            ),
            OpenBoundarySpec::End { at, .. } => (1.0, vector::<D>(&[*at])),
        };
        let series = match spec.values() {
            BoundaryValues::Steady { depth, velocity } => {
                vec![
                    [0.0, *depth, *velocity],
                    [scene.time.end, *depth, *velocity],
                ]
            }
            BoundaryValues::Series(path) => {
                crate::seriesfile::read(&base.join(path), scene.time.end)?
            }
            BoundaryValues::Discharge { path, depth_rule } => crate::hydrograph::discharge(
                &base.join(path),
                scene.time.end,
                width,
                scene.physics.g,
                depth_rule,
            )?,
            BoundaryValues::Stage { path } => {
                let bed = match bottom {
                    Some(b) => bed_elevation_at(b, &[mid])[0].unwrap_or(flat_elevation(scene)),
                    None => flat_elevation(scene),
                };
                crate::hydrograph::stage(&base.join(path), scene.time.end, bed)?
            }
        };
        let (origin, normal, tangent, length, columns, spacing) = match spec {
            OpenBoundarySpec::Segment {
                start, end, normal, ..
            } => {
                let t = [end[0] - start[0], end[1] - start[1]];
                let len = (t[0] * t[0] + t[1] * t[1]).sqrt();
                let (n, dv) = cells(len, spec.spacing());
                (
                    vector::<D>(start),
                    vector::<D>(normal).normalize(),
                    vector::<D>(&[t[0] / len, t[1] / len]),
                    len,
                    n,
                    dv,
                )
            }
            OpenBoundarySpec::End { at, normal, .. } => (
                vector::<D>(&[*at]),
                vector::<D>(&[*normal]),
                Vector::<D>::zeros(),
                0.0,
                1,
                spec.spacing(),
            ),
        };
        let h0 = coef * spacing;
        let lattice = lattice_sum::<D>([spacing; D], h0);
        let boundary = OpenBoundary {
            flow: match spec.flow() {
                FlowKind::Inflow => Flow::Inflow,
                FlowKind::Outflow => Flow::Outflow,
            },
            origin,
            normal,
            tangent,
            length,
            spacing,
            min_distance: spec.min_distance(),
            mass_per_depth: rw * spacing.powi(D as i32) / lattice,
            h0,
            series,
        };
        let (d0, u0) = boundary.values_at(0.0);
        let v0 = match boundary.flow {
            Flow::Inflow => normal * u0,
            Flow::Outflow => Vector::<D>::zeros(),
        };
        for row in [0.5, 1.5] {
            for k in 0..columns {
                let along = if D == 1 {
                    0.0
                } else {
                    (k as f64 + 0.5) * spacing
                };
                let x = origin + tangent * along - normal * (row * spacing);
                buffer.push(bi as u32, x, v0, boundary.mass_per_depth * d0, rw * d0);
            }
        }
        ob.boundaries.push(boundary);
    }
    ob.buffer = buffer;
    Ok(Some(ob))
}

/// Virtual wall particles of the scene (SCHEME.md §7.1), or `None` without walls.
fn walls<const D: usize>(scene: &Scene) -> Option<Walls<D>> {
    if scene.walls.is_empty() {
        return None;
    }
    let mut w = Walls::<D>::default();
    for wall in &scene.walls {
        match wall {
            Wall::Segment {
                start,
                end,
                normal,
                spacing,
                markers,
            } => {
                let t = [end[0] - start[0], end[1] - start[1]];
                let len = (t[0] * t[0] + t[1] * t[1]).sqrt();
                let (n, dv) = cells(len, *spacing);
                let first = if markers[0] { -1i64 } else { 0 };
                let last = n as i64 + i64::from(markers[1]);
                for k in first..=last {
                    let s = k as f64 * dv / len;
                    w.push(
                        vector(&[start[0] + s * t[0], start[1] + s * t[1]]),
                        vector(normal),
                        dv,
                    );
                }
            }
            Wall::Circle {
                center,
                radius,
                spacing,
            } => {
                let per_quadrant =
                    (0.5 * std::f64::consts::PI * radius / spacing).floor() as usize + 1;
                let step = 0.5 * std::f64::consts::PI / per_quadrant as f64;
                for k in 0..4 * per_quadrant {
                    let a = k as f64 * step;
                    let (c, s) = (a.cos(), a.sin());
                    w.push(
                        vector(&[center[0] + radius * c, center[1] + radius * s]),
                        vector(&[-c, -s]),
                        radius * step,
                    );
                }
            }
            Wall::End {
                at,
                normal,
                spacing,
            } => {
                w.push(vector(&[*at]), vector(&[*normal]), *spacing);
            }
        }
    }
    w.merge_duplicates();
    Some(w)
}

/// The solver constants of a scene.
pub fn params(scene: &Scene, h0_max: f64) -> Params {
    let n = &scene.numerics;
    let margin = 2.0 * h0_max;
    let flat_manning = match &scene.bed {
        Bed::Flat { manning, .. }
        | Bed::PlaneSlope { manning, .. }
        | Bed::Parabolic { manning, .. }
        | Bed::Paraboloid { manning, .. } => *manning,
        Bed::Blocks { .. } | Bed::File { .. } | Bed::Raster { .. } => 0.0,
    };
    Params {
        g: scene.physics.g,
        rho_w: scene.physics.rho_w,
        stabilisation: match n.stabilisation {
            StabilisationSpec::ArtificialViscosity { alpha } => {
                Stabilisation::ArtificialViscosity { alpha }
            }
            StabilisationSpec::LaxFriedrichs {} => Stabilisation::LaxFriedrichs,
            StabilisationSpec::TwoShockRiemann {} => Stabilisation::TwoShockRiemann,
        },
        muscl: n.muscl,
        h_coefficient: n.h_coefficient,
        nr_tolerance: n.newton_raphson.tolerance,
        nr_max_iterations: n.newton_raphson.max_iterations,
        nr_every_steps: n.newton_raphson.every_steps,
        variable_dt: n.time_step.variable,
        dt_max: n.time_step.max,
        courant: n.time_step.courant,
        dt_min: n.time_step.min,
        output_interval: scene.time.output_interval,
        end_time: scene.time.end,
        flat_manning,
        friction_min_depth: scene.friction.as_ref().map_or(0.0, |f| f.min_depth),
        h_cap_factor: n.h_cap_factor,
        domain_min: scene.domain.min.iter().map(|x| x - margin).collect(),
        domain_max: scene.domain.max.iter().map(|x| x + margin).collect(),
        bed_balance: match n.bed_balance {
            Some(BedBalanceSpec::Reference) => BedBalance::Reference,
            Some(BedBalanceSpec::SurfaceGradient) => BedBalance::SurfaceGradient,
            // the two-shock Riemann pressure has no surface-gradient form
            None if matches!(n.stabilisation, StabilisationSpec::TwoShockRiemann {}) => {
                BedBalance::Reference
            }
            None => BedBalance::SurfaceGradient,
        },
        bed_lattice: n.bed_lattice.unwrap_or(true),
        exact_bed: match n.exact_bed {
            Some(true) => exact_bed(&scene.bed),
            Some(false) => None,
            // omitted: the formula only where it is smooth (see `kinked`)
            None => exact_bed(&scene.bed).filter(|_| !kinked(scene)),
        },
        film_absorption: n.film_absorption.unwrap_or(true),
        wall_shapes: scene
            .walls
            .iter()
            .map(|w| match *w {
                Wall::Segment {
                    start, end, normal, ..
                } => WallShape::Segment { start, end, normal },
                Wall::Circle { center, radius, .. } => WallShape::Circle { center, radius },
                Wall::End { at, normal, .. } => WallShape::End { at, normal },
            })
            .collect(),
        // filled in by `solver_for`, which has the state's reference values
        refinement: None,
    }
}

/// One particle of the generator before depth and mass are known.
struct Seed<const D: usize> {
    /// Index of the scene's fluid region the particle comes from.
    region: usize,
    x: Vector<D>,
    surface: f64,
    v: Vector<D>,
    area: f64,
    h0: f64,
    /// Σ_k W(k·Δ, h0)·area over the infinite lattice of the particle's block: the depth a
    /// uniform interior lattice reads by summation, per unit nominal depth.
    lattice: f64,
}

/// `Σ_k W(|k∘Δ|, h)·ΠΔ` over an infinite lattice with spacings `delta`.
fn lattice_sum<const D: usize>(delta: [f64; D], h: f64) -> f64 {
    let reach: Vec<i64> = delta
        .iter()
        .map(|d| (2.0 * h / d).ceil() as i64 + 1)
        .collect();
    let area: f64 = delta.iter().product();
    let mut sum = 0.0;
    if D == 1 {
        for k in -reach[0]..=reach[0] {
            sum += w::<D>((k as f64 * delta[0]).abs(), h);
        }
    } else {
        for k in -reach[0]..=reach[0] {
            for l in -reach[1]..=reach[1] {
                let r = ((k as f64 * delta[0]).powi(2) + (l as f64 * delta[1]).powi(2)).sqrt();
                sum += w::<D>(r, h);
            }
        }
    }
    sum * area
}

fn vector<const D: usize>(c: &[f64]) -> Vector<D> {
    Vector::<D>::from_iterator(c.iter().copied())
}

fn seeds<const D: usize>(scene: &Scene, base: &Path) -> Result<Vec<Seed<D>>, SceneError> {
    let coef = scene.numerics.h_coefficient;
    let mut out = Vec::new();
    for (region_index, region) in scene.fluid.iter().enumerate() {
        let region_start = out.len();
        match region {
            FluidRegion::Block1d {
                from,
                to,
                spacing,
                surface,
                velocity,
            } => {
                let (n, dx) = cells(to - from, *spacing);
                let h0 = coef * dx;
                let lattice = lattice_sum::<1>([dx], h0);
                for k in 0..n {
                    let x = from + (k as f64 + 0.5) * dx;
                    let s = (x - from) / (to - from);
                    out.push(Seed {
                        region: region_index,
                        x: vector(&[x]),
                        surface: surface[0] + s * (surface[1] - surface[0]),
                        v: vector(&[velocity[0] + s * (velocity[1] - velocity[0])]),
                        area: dx,
                        h0,
                        lattice,
                    });
                }
            }
            FluidRegion::Block2d {
                origin,
                size,
                spacing,
                surface,
                u,
                v,
                rotation_degrees,
            } => {
                let (cr, sr) = (
                    rotation_degrees.to_radians().cos(),
                    rotation_degrees.to_radians().sin(),
                );
                let (nx, dx) = cells(size[0], *spacing);
                let (ny, dy) = cells(size[1], *spacing);
                let h0 = coef * 0.5 * (dx + dy);
                let lattice = lattice_sum::<2>([dx, dy], h0);
                let bilinear = |c: &[f64; 4], s: f64, t: f64| {
                    (1.0 - s) * (1.0 - t) * c[0]
                        + s * (1.0 - t) * c[1]
                        + (1.0 - s) * t * c[2]
                        + s * t * c[3]
                };
                for j in 0..ny {
                    for i in 0..nx {
                        let x = origin[0] + (i as f64 + 0.5) * dx;
                        let y = origin[1] + (j as f64 + 0.5) * dy;
                        let s = (x - origin[0]) / size[0];
                        let t = (y - origin[1]) / size[1];
                        let (px, py) = (x - origin[0], y - origin[1]);
                        let (uu, vv) = (bilinear(u, s, t), bilinear(v, s, t));
                        out.push(Seed {
                            region: region_index,
                            x: vector(&[
                                origin[0] + cr * px - sr * py,
                                origin[1] + sr * px + cr * py,
                            ]),
                            surface: bilinear(surface, s, t),
                            v: vector(&[cr * uu - sr * vv, sr * uu + cr * vv]),
                            area: dx * dy,
                            h0,
                            lattice,
                        });
                    }
                }
            }
            FluidRegion::Circle {
                center,
                radius,
                spacing,
                surface,
                velocity,
            } => {
                let rings = ((radius / spacing).round() as usize).max(1);
                let dr = radius / rings as f64;
                let h0 = coef * dr;
                let lattice = lattice_sum::<2>([dr, dr], h0);
                for k in 0..rings {
                    let rk = (k as f64 + 0.5) * dr;
                    let count = ((2.0 * std::f64::consts::PI * rk / dr).round() as usize).max(1);
                    let area = 2.0 * std::f64::consts::PI * rk * dr / count as f64;
                    for q in 0..count {
                        // rotate every other ring by half a slot so rings do not line up radially
                        let th = 2.0 * std::f64::consts::PI * (q as f64 + 0.5 * (k % 2) as f64)
                            / count as f64;
                        out.push(Seed {
                            region: region_index,
                            x: vector(&[center[0] + rk * th.cos(), center[1] + rk * th.sin()]),
                            surface: *surface,
                            v: vector(&[velocity[0], velocity[1]]),
                            area,
                            h0,
                            lattice,
                        });
                    }
                }
            }
            FluidRegion::LevelFill {
                level,
                polygon,
                polygon_file,
                spacing,
                velocity,
            } => {
                let poly = match (polygon, polygon_file) {
                    (Some(ring), _) => crate::polygon::Polygon {
                        rings: vec![ring.clone()],
                    },
                    (None, Some(file)) => crate::polygon::Polygon::read_geojson(&base.join(file))?,
                    (None, None) => unreachable!("validation requires polygon or polygon_file"),
                };
                let (lo, hi) = poly.bounds();
                let (nx, dx) = cells(hi[0] - lo[0], *spacing);
                let (ny, dy) = cells(hi[1] - lo[1], *spacing);
                let h0 = coef * 0.5 * (dx + dy);
                let lattice = lattice_sum::<2>([dx, dy], h0);
                for j in 0..ny {
                    for i in 0..nx {
                        let p = [lo[0] + (i as f64 + 0.5) * dx, lo[1] + (j as f64 + 0.5) * dy];
                        if !poly.contains(p) {
                            continue;
                        }
                        out.push(Seed {
                            region: region_index,
                            x: vector(&p),
                            surface: *level,
                            v: vector(velocity),
                            area: dx * dy,
                            h0,
                            lattice,
                        });
                    }
                }
            }
            FluidRegion::SurfaceRaster { path, spacing } => {
                let field = format!("fluid[{region_index}].path");
                let r = crate::terrain::read_raster(base, path, &field)?;
                let lo = [
                    r.x_min.max(scene.domain.min[0]),
                    r.y_min.max(scene.domain.min[1]),
                ];
                let hi = [
                    r.x_max().min(scene.domain.max[0]),
                    r.y_max().min(scene.domain.max[1]),
                ];
                if hi[0] > lo[0] && hi[1] > lo[1] {
                    let (nx, dx) = cells(hi[0] - lo[0], *spacing);
                    let (ny, dy) = cells(hi[1] - lo[1], *spacing);
                    let h0 = coef * 0.5 * (dx + dy);
                    let lattice = lattice_sum::<2>([dx, dy], h0);
                    for j in 0..ny {
                        for i in 0..nx {
                            let p = [lo[0] + (i as f64 + 0.5) * dx, lo[1] + (j as f64 + 0.5) * dy];
                            let Some(surface) = r.value_at(p[0], p[1]) else {
                                continue; // no data: dry
                            };
                            out.push(Seed {
                                region: region_index,
                                x: vector(&p),
                                surface,
                                v: Vector::<D>::zeros(),
                                area: dx * dy,
                                h0,
                                lattice,
                            });
                        }
                    }
                }
            }
        }
        debug_assert!(out[region_start..].iter().all(|s| s.region == region_index));
    }
    Ok(out)
}

/// Grid of bottom particles at cell centres of `[lo, hi]` with spacing about `spacing`.
fn bed_grid<const D: usize>(
    lo: &[f64],
    hi: &[f64],
    spacing: f64,
    mut f: impl FnMut(Vector<D>, f64),
) {
    let (nx, dx) = cells(hi[0] - lo[0], spacing);
    if D == 1 {
        for i in 0..nx {
            f(vector(&[lo[0] + (i as f64 + 0.5) * dx]), dx);
        }
    } else {
        let (ny, dy) = cells(hi[1] - lo[1], spacing);
        for j in 0..ny {
            for i in 0..nx {
                f(
                    vector(&[lo[0] + (i as f64 + 0.5) * dx, lo[1] + (j as f64 + 0.5) * dy]),
                    dx * dy,
                );
            }
        }
    }
}

/// Bottom particles of the scene's bed, or `None` for a flat (or uniform) bed.
fn bottom<const D: usize>(
    scene: &Scene,
    base: &Path,
) -> Result<(Option<BottomParticles<D>>, Option<spate_raster::Raster>), SceneError> {
    let mut b = BottomParticles::<D>::default();
    let mut raster = None;
    let lo = &scene.domain.min;
    let hi = &scene.domain.max;
    let push = |b: &mut BottomParticles<D>, x: Vector<D>, e: f64, n: f64, h: f64, a: f64| {
        b.x.push(x);
        b.elevation.push(e);
        b.manning.push(n);
        b.h.push(h);
        b.area.push(a);
    };
    match &scene.bed {
        Bed::Flat { .. } => return Ok((None, None)),
        Bed::PlaneSlope {
            spacing,
            flat_until,
            elevation,
            slope_degrees,
            h_coefficient,
            manning,
        } => {
            let tan = slope_degrees.to_radians().tan();
            let (_, dx) = cells(hi[0] - lo[0], *spacing);
            bed_grid::<D>(lo, hi, *spacing, |x, a| {
                let e = if x[0] <= *flat_until {
                    *elevation
                } else {
                    elevation + (x[0] - flat_until) * tan
                };
                push(&mut b, x, e, *manning, h_coefficient * dx, a);
            });
        }
        Bed::Parabolic {
            spacing,
            x0,
            y0,
            a,
            h0,
            h_coefficient,
            manning,
        } => {
            let (_, dx) = cells(hi[0] - lo[0], *spacing);
            bed_grid::<D>(lo, hi, *spacing, |x, area| {
                let s = ((x[0] - x0) / a).clamp(-1.0, 1.0);
                push(
                    &mut b,
                    x,
                    y0 + h0 * s * s,
                    *manning,
                    h_coefficient * dx,
                    area,
                );
            });
        }
        Bed::Paraboloid {
            spacing,
            center,
            a,
            h0,
            h_coefficient,
            manning,
        } => {
            // node-centred grid (i−1)Δ, i = 1..n+2 as the reference generator
            let (nx, dx) = cells(hi[0] - lo[0], *spacing);
            let (ny, dy) = cells(hi[1] - lo[1], *spacing);
            let h = h_coefficient * 0.5 * (dx + dy);
            for j in 0..ny + 2 {
                for i in 0..nx + 2 {
                    let x = lo[0] + i as f64 * dx;
                    let y = lo[1] + j as f64 * dy;
                    let r2 = (x - center[0]).powi(2) + (y - center[1]).powi(2);
                    push(
                        &mut b,
                        vector(&[x, y]),
                        h0 * r2 / (a * a),
                        *manning,
                        h,
                        dx * dy,
                    );
                }
            }
        }
        Bed::Blocks { blocks } => {
            for blk in blocks {
                let (_, dx) = cells(blk.max[0] - blk.min[0], blk.spacing);
                let dy = if D == 2 {
                    cells(blk.max[1] - blk.min[1], blk.spacing).1
                } else {
                    dx
                };
                let h = blk.h_coefficient * 0.5 * (dx + dy);
                bed_grid::<D>(&blk.min, &blk.max, blk.spacing, |x, a| {
                    push(&mut b, x, blk.elevation, blk.manning, h, a);
                });
            }
        }
        Bed::File { path } => {
            let file = base.join(path);
            crate::bedfile::read::<D>(&file, &mut b)?;
        }
        Bed::Raster {
            path,
            manning,
            manning_raster,
            spacing,
            h_coefficient,
        } => {
            let spec = crate::terrain::RasterBed {
                path,
                manning: manning.unwrap_or(0.0),
                manning_raster: manning_raster.as_deref(),
                spacing: *spacing,
                h_coefficient: *h_coefficient,
            };
            raster = Some(crate::terrain::raster_bottom::<D>(&spec, base, &mut b)?);
        }
    }
    let uniform =
        b.elevation.windows(2).all(|w| w[0] == w[1]) && b.manning.windows(2).all(|w| w[0] == w[1]);
    if uniform
        && !matches!(
            scene.bed,
            Bed::File { .. } | Bed::Blocks { .. } | Bed::Raster { .. }
        )
    {
        return Ok((None, None));
    }
    Ok((Some(b), raster))
}

/// Whether the scene's bed formula has a kink inside the domain (a plane slope's foot, a
/// parabola's edges): there its slope jumps and its curvature is concentrated on a point,
/// which no pointwise Hessian gives, while the scheme's bed-following term (SCHEME.md §5.3)
/// weighs the curvature by `|v|²`. The bottom particles' sums spread a kink's curvature over
/// `2 h_b` with the right integral; read pointwise, the supercritical hump's crest came out
/// 2.9 % shallow instead of 0.24 % (2026-12-25). Such beds keep the sums unless the scene
/// asks for the formula.
fn kinked(scene: &Scene) -> bool {
    let inside = |x: f64| x > scene.domain.min[0] && x < scene.domain.max[0];
    match &scene.bed {
        Bed::PlaneSlope {
            flat_until,
            slope_degrees,
            ..
        } => *slope_degrees != 0.0 && inside(*flat_until),
        Bed::Parabolic { x0, a, h0, .. } => *h0 != 0.0 && (inside(x0 - a) || inside(x0 + a)),
        _ => false,
    }
}

/// The formula of a bed given by one (`None` for a flat bed or a bed from data).
fn exact_bed(bed: &Bed) -> Option<ExactBed> {
    match bed {
        Bed::PlaneSlope {
            flat_until,
            elevation,
            slope_degrees,
            manning,
            ..
        } => Some(ExactBed::PlaneSlope {
            flat_until: *flat_until,
            elevation: *elevation,
            tan: slope_degrees.to_radians().tan(),
            manning: *manning,
        }),
        Bed::Parabolic {
            x0,
            y0,
            a,
            h0,
            manning,
            ..
        } => Some(ExactBed::Parabola {
            x0: *x0,
            y0: *y0,
            a: *a,
            h0: *h0,
            manning: *manning,
        }),
        Bed::Paraboloid {
            center,
            a,
            h0,
            manning,
            ..
        } => Some(ExactBed::Paraboloid {
            center: center.clone(),
            a: *a,
            h0: *h0,
            manning: *manning,
        }),
        Bed::Flat { .. } | Bed::Blocks { .. } | Bed::File { .. } | Bed::Raster { .. } => None,
    }
}

fn flat_elevation(scene: &Scene) -> f64 {
    match &scene.bed {
        Bed::Flat { elevation, .. } => *elevation,
        Bed::PlaneSlope { elevation, .. } => *elevation,
        Bed::Parabolic { y0, h0, .. } => y0 + h0,
        _ => 0.0,
    }
}

/// Build the solver for a state of this scene (fresh or loaded from a checkpoint).
pub fn solver_for<const D: usize>(scene: &Scene, state: &State<D>) -> Solver<D> {
    // a refined run keeps its build-time h0_max in the state (splitting shrinks h0)
    let h0_max = match &state.refinement {
        Some(log) => log.initial_h0_max,
        None => state.fluid.h0.iter().cloned().fold(0.0, f64::max),
    };
    let friction = scene.friction.is_some()
        && match &state.bottom {
            Some(b) => b.manning.iter().any(|n| *n > 0.0),
            None => params(scene, 0.0).flat_manning > 0.0,
        };
    // the kill box margin is fixed from the initial h0 (stored in the state's h0 column)
    let mut p = params(scene, h0_max);
    p.refinement = refinement::<D>(scene, state);
    Solver::new(p, friction, state)
}

/// The solver's refinement constants from the scene's section and the state's reference
/// values (`None` without a `refinement` section).
pub fn refinement<const D: usize>(
    scene: &Scene,
    state: &State<D>,
) -> Option<spate_sph::Refinement> {
    use spate_sph::refine::{
        vertex_weight, AreaBox, AreaLimits, MergeParams, SplitOrientation, SplitParams,
    };
    let spec = scene.refinement.as_ref()?;
    let log = state.refinement.as_ref()?;
    let limits = |ratio: Option<f64>, boxes: &[crate::format::AreaBoxSpec], default: f64| {
        if boxes.is_empty() {
            AreaLimits::Everywhere(ratio.unwrap_or(default))
        } else {
            AreaLimits::Boxes(
                boxes
                    .iter()
                    .map(|b| AreaBox {
                        min: b.min.clone(),
                        max: b.max.clone(),
                        ratio: b.area_ratio,
                    })
                    .collect(),
            )
        }
    };
    let split = spec.split.as_ref().map(|sp| {
        let lv = vertex_weight::<D>(sp.eta, sp.alpha);
        SplitParams {
            eta: sp.eta,
            alpha: sp.alpha,
            limits: limits(sp.area_ratio, &sp.boxes, 0.9),
            min_depth: sp.min_depth,
            // generation cap as a mass floor: G splits of the lightest initial particle
            min_mass: log.initial_min_mass * lv.powi(sp.max_generations as i32) * (1.0 - 1e-9),
            vertex_weight: lv,
            orientation: match sp.orientation {
                Some(crate::format::SplitOrientationSpec::Velocity) => SplitOrientation::Velocity,
                Some(crate::format::SplitOrientationSpec::Spread) | None => {
                    SplitOrientation::Spread
                }
            },
        }
    });
    let merge = spec.merge.as_ref().map(|mp| MergeParams {
        limits: limits(mp.area_ratio, &mp.boxes, 0.0),
        min_depth: mp.min_depth,
        max_mass: log.initial_max_mass * mp.max_mass_ratio * (1.0 + 1e-9),
    });
    Some(spate_sph::Refinement {
        grid_origin: scene.domain.min.clone(),
        grid_spacing: spec.grid_spacing.clone(),
        grid_end: scene.domain.max.clone(),
        split,
        merge,
        max_particles: spec.max_particles,
        active_set: match spec.active_set {
            Some(crate::format::ActiveSetSpec::ListRows) => {
                spate_sph::refine::ScatterActiveSet::ListRows
            }
            Some(crate::format::ActiveSetSpec::Exact) | None => {
                spate_sph::refine::ScatterActiveSet::Exact
            }
        },
    })
}

/// Build the initial state and its solver.
pub fn build_run<const D: usize>(scene: &Scene, base: &Path) -> Result<Run<D>, SceneError> {
    let (bottom, bed_raster) = bottom::<D>(scene, base)?;
    let seeds = seeds::<D>(scene, base)?;
    if let Some(r) = &bed_raster {
        // water over a cell without data (or off the raster) has no bed: an error, not a
        // silently dropped particle
        let mut problems = Vec::new();
        for s in &seeds {
            let (x, y) = (s.x[0], if D > 1 { s.x[1] } else { 0.0 });
            let why = match r.cell_at(x, y) {
                None => "lies outside the bed raster".to_string(),
                Some((c, row)) if r.get(c, row).is_none() => format!(
                    "lies on a nodata cell of the bed raster (column {}, row {})",
                    c + 1,
                    row + 1
                ),
                Some(_) => continue,
            };
            if problems.len() < 5 {
                problems.push(crate::error::Problem {
                    field: format!("fluid[{}]", s.region),
                    value: format!("point ({x}, {y})"),
                    expected: format!(
                        "{why}; the water must lie where the bed raster has data (shrink the region or fill the DEM)"
                    ),
                });
            }
        }
        if !problems.is_empty() {
            return Err(SceneError::Invalid {
                path: base.to_path_buf(),
                problems,
            });
        }
    }
    let beds: Vec<Option<f64>> = match &bottom {
        Some(b) => bed_elevation_at(b, &seeds.iter().map(|s| s.x).collect::<Vec<_>>()),
        None => vec![Some(flat_elevation(scene)); seeds.len()],
    };
    let rw = scene.physics.rho_w;
    let mut f = Fluid::<D>::default();
    for (s, b) in seeds.iter().zip(&beds) {
        let Some(b) = b else { continue };
        let d = s.surface - b;
        if d <= 0.0 {
            continue; // dry at t = 0: below the bed, dropped as in the guide
        }
        f.id.push(f.id.len() as u64);
        f.x.push(s.x);
        f.v.push(s.v);
        f.v_half.push(s.v);
        // mass so that summation on the interior lattice reads the nominal depth
        f.mass.push(rw * d * s.area / s.lattice);
        f.rho.push(rw * d);
        f.rho0.push(rw * d);
        f.h.push(s.h0);
        f.h0.push(s.h0);
    }
    if f.is_empty() {
        return Err(SceneError::Invalid {
            path: base.to_path_buf(),
            problems: vec![crate::error::Problem {
                field: "fluid".into(),
                value: format!("{} lattice points", seeds.len()),
                expected: "must put some water above the bed (every point is dry)".into(),
            }],
        });
    }
    let walls = walls::<D>(scene);
    let open = open_boundaries::<D>(scene, base, f.id.len() as u64, bottom.as_ref())?;
    // (largest h0, lightest and heaviest mass, largest nominal area) at build time: the
    // refinement's references
    let f_stats = (
        f.h0.iter().cloned().fold(0.0, f64::max),
        f.mass.iter().cloned().fold(f64::INFINITY, f64::min),
        f.mass.iter().cloned().fold(0.0, f64::max),
        // largest area at the nominal depth (ρ is still ρw·d here)
        (0..f.len())
            .map(|i| f.mass[i] / f.rho[i])
            .fold(0.0, f64::max),
    );
    let mut state = State {
        fluid: f,
        bottom,
        walls,
        flat_elevation: flat_elevation(scene),
        time: 0.0,
        step: 0,
        dt_prev: 0.0,
        next_output: 1,
        ledger: MassLedger::default(),
        initial_mass: 0.0,
        open,
        refinement: scene.refinement.as_ref().map(|_| {
            let (h0, m_min, m_max, area) = f_stats;
            let mut log = spate_sph::RefinementLog::new(h0, m_min, m_max);
            log.reference_area = area;
            log
        }),
    };
    let mut solver = solver_for(scene, &state);
    solver.initialise(&mut state);
    Ok(Run { solver, state })
}
