//! Scene validation: collects every problem, each with field path, value and the valid range.

use crate::error::Problem;
use crate::format::*;

struct Check {
    problems: Vec<Problem>,
}

impl Check {
    fn fail(&mut self, field: impl Into<String>, value: impl std::fmt::Debug, expected: &str) {
        self.problems.push(Problem {
            field: field.into(),
            value: format!("{value:?}"),
            expected: expected.to_string(),
        });
    }

    fn positive(&mut self, field: impl Into<String>, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            self.fail(field, v, "must be a finite number > 0");
        }
    }

    fn non_negative(&mut self, field: impl Into<String>, v: f64) {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(field, v, "must be a finite number ≥ 0");
        }
    }

    fn finite(&mut self, field: impl Into<String>, v: f64) {
        if !v.is_finite() {
            self.fail(field, v, "must be a finite number");
        }
    }

    fn finite_all(&mut self, field: &str, v: &[f64]) {
        for (k, x) in v.iter().enumerate() {
            self.finite(format!("{field}[{k}]"), *x);
        }
    }

    fn len(&mut self, field: &str, v: &[f64], dim: usize) -> bool {
        if v.len() != dim {
            self.fail(
                field,
                v,
                &format!("must have {dim} components (the scene's dimension)"),
            );
            false
        } else {
            self.finite_all(field, v);
            true
        }
    }

    /// A 2-D segment `start → end` with a unit `normal` perpendicular to it (walls and
    /// open boundaries).
    fn segment(&mut self, f: &str, start: &[f64; 2], end: &[f64; 2], normal: &[f64; 2]) {
        self.finite_all(&format!("{f}.start"), start);
        self.finite_all(&format!("{f}.end"), end);
        let t = [end[0] - start[0], end[1] - start[1]];
        let len = (t[0] * t[0] + t[1] * t[1]).sqrt();
        let nl = (normal[0] * normal[0] + normal[1] * normal[1]).sqrt();
        if len.is_nan() || len <= 0.0 {
            self.fail(format!("{f}.end"), end, "must differ from start");
        } else if nl.is_nan() || (nl - 1.0).abs() >= 1e-3 {
            self.fail(format!("{f}.normal"), normal, "must be a unit vector");
        } else if (normal[0] * t[0] + normal[1] * t[1]).abs() / len > 1e-3 {
            self.fail(
                format!("{f}.normal"),
                normal,
                "must be perpendicular to the segment",
            );
        }
    }

    /// A raster file name: a safe relative path ending in `.asc`, `.tif` or `.tiff`.
    fn raster_path(&mut self, field: &str, path: &str) {
        if let Some(why) = crate::unsafe_relative_path(path) {
            self.fail(field, path, &why);
        } else if spate_raster::Format::from_path(std::path::Path::new(path)).is_none() {
            self.fail(
                field,
                path,
                "must name an ESRI ASCII grid (.asc) or a GeoTIFF (.tif, .tiff)",
            );
        }
    }

    fn coefficient(&mut self, field: impl Into<String>, v: f64) {
        if !(v.is_finite() && (0.5..=10.0).contains(&v)) {
            self.fail(
                field,
                v,
                "must be between 0.5 and 10 (the guide suggests 1.2)",
            );
        }
    }
}

/// Check a parsed scene; returns every problem found (empty when valid).
pub fn validate(s: &Scene) -> Vec<Problem> {
    let mut c = Check {
        problems: Vec::new(),
    };
    let dim = s.dimension;
    if dim != 1 && dim != 2 {
        c.fail("dimension", dim, "must be 1 or 2");
        return c.problems;
    }
    if s.name.trim().is_empty() {
        c.fail("name", &s.name, "must not be empty");
    }
    c.positive("physics.g", s.physics.g);
    c.positive("physics.rho_w", s.physics.rho_w);
    let n = &s.numerics;
    if let StabilisationSpec::ArtificialViscosity { alpha } = n.stabilisation {
        c.positive("numerics.stabilisation.alpha", alpha);
    }
    let nr = &n.newton_raphson;
    if !(nr.tolerance.is_finite() && nr.tolerance > 0.0 && nr.tolerance < 0.5) {
        c.fail(
            "numerics.newton_raphson.tolerance",
            nr.tolerance,
            "must be in (0, 0.5); the guide suggests 1e-3",
        );
    }
    if nr.every_steps == 0 {
        c.fail(
            "numerics.newton_raphson.every_steps",
            nr.every_steps,
            "must be ≥ 1 (1 = every step)",
        );
    }
    if nr.max_iterations == 0 || nr.max_iterations > 10_000 {
        c.fail(
            "numerics.newton_raphson.max_iterations",
            nr.max_iterations,
            "must be between 1 and 10000",
        );
    }
    let ts = &n.time_step;
    c.positive("numerics.time_step.max", ts.max);
    if !(ts.courant.is_finite() && ts.courant > 0.0 && ts.courant < 1.0) {
        c.fail(
            "numerics.time_step.courant",
            ts.courant,
            "must be in (0, 1); the guide uses 0.4",
        );
    }
    if !(ts.min.is_finite() && ts.min > 0.0 && ts.min < ts.max) {
        c.fail(
            "numerics.time_step.min",
            ts.min,
            "must be > 0 and below numerics.time_step.max",
        );
    }
    c.coefficient("numerics.h_coefficient", n.h_coefficient);
    if !(n.h_cap_factor.is_finite() && n.h_cap_factor > 1.0) {
        c.fail(
            "numerics.h_cap_factor",
            n.h_cap_factor,
            "must be > 1 (the reference uses 100)",
        );
    }
    if n.bed_balance == Some(BedBalanceSpec::SurfaceGradient)
        && matches!(n.stabilisation, StabilisationSpec::TwoShockRiemann {})
    {
        c.fail(
            "numerics.bed_balance",
            "surface_gradient",
            "the two-shock Riemann solver has only \"reference\"; use \"reference\" or a \
             lax_friedrichs / artificial_viscosity stabilisation",
        );
    }
    c.positive("time.end", s.time.end);
    c.positive("time.output_interval", s.time.output_interval);
    if s.time.output_interval.is_finite()
        && s.time.end.is_finite()
        && s.time.output_interval > 0.0
        && s.time.end / s.time.output_interval > 1e7
    {
        c.fail(
            "time.output_interval",
            s.time.output_interval,
            "gives more than 10^7 frames; use a longer interval",
        );
    }
    let dom_ok = c.len("domain.min", &s.domain.min, dim) & c.len("domain.max", &s.domain.max, dim);
    if dom_ok {
        for d in 0..dim {
            if s.domain.max[d] <= s.domain.min[d] {
                c.fail(
                    format!("domain.max[{d}]"),
                    s.domain.max[d],
                    &format!("must exceed domain.min[{d}] = {}", s.domain.min[d]),
                );
            }
        }
    }
    let inside = |p: &[f64]| {
        dom_ok
            && p.iter()
                .enumerate()
                .all(|(d, x)| *x >= s.domain.min[d] - 1e-9 && *x <= s.domain.max[d] + 1e-9)
    };
    if s.numerics.exact_bed == Some(true)
        && matches!(
            s.bed,
            Bed::File { .. } | Bed::Blocks { .. } | Bed::Raster { .. }
        )
    {
        let kind = match s.bed {
            Bed::File { .. } => "file",
            Bed::Blocks { .. } => "blocks",
            _ => "raster",
        };
        c.fail(
            "numerics.exact_bed",
            true,
            &format!(
                "needs a bed given by a formula (plane_slope, parabolic, paraboloid); this \
                 scene's bed is of type \"{kind}\": omit the field or set it to false"
            ),
        );
    }
    match &s.bed {
        Bed::Flat { elevation, manning } => {
            c.finite("bed.elevation", *elevation);
            c.non_negative("bed.manning", *manning);
        }
        Bed::PlaneSlope {
            spacing,
            flat_until,
            elevation,
            slope_degrees,
            h_coefficient,
            manning,
        } => {
            if dim != 1 {
                c.fail(
                    "bed.type",
                    "plane_slope",
                    "is a 1-D bed; use blocks, paraboloid or file in 2-D",
                );
            }
            c.positive("bed.spacing", *spacing);
            c.finite("bed.flat_until", *flat_until);
            c.finite("bed.elevation", *elevation);
            if !(slope_degrees.is_finite() && slope_degrees.abs() < 89.0) {
                c.fail(
                    "bed.slope_degrees",
                    slope_degrees,
                    "must be between -89 and 89 degrees",
                );
            }
            c.coefficient("bed.h_coefficient", *h_coefficient);
            c.non_negative("bed.manning", *manning);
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
            if dim != 1 {
                c.fail(
                    "bed.type",
                    "parabolic",
                    "is a 1-D bed; use paraboloid in 2-D",
                );
            }
            c.positive("bed.spacing", *spacing);
            c.finite("bed.x0", *x0);
            c.finite("bed.y0", *y0);
            c.positive("bed.a", *a);
            c.finite("bed.h0", *h0);
            c.coefficient("bed.h_coefficient", *h_coefficient);
            c.non_negative("bed.manning", *manning);
        }
        Bed::Paraboloid {
            spacing,
            center,
            a,
            h0,
            h_coefficient,
            manning,
        } => {
            if dim != 2 {
                c.fail(
                    "bed.type",
                    "paraboloid",
                    "is a 2-D bed; use parabolic in 1-D",
                );
            }
            c.positive("bed.spacing", *spacing);
            c.len("bed.center", center, 2);
            c.positive("bed.a", *a);
            c.finite("bed.h0", *h0);
            c.coefficient("bed.h_coefficient", *h_coefficient);
            c.non_negative("bed.manning", *manning);
        }
        Bed::Blocks { blocks } => {
            if blocks.is_empty() {
                c.fail("bed.blocks", "[]", "must list at least one block");
            }
            for (k, b) in blocks.iter().enumerate() {
                let f = format!("bed.blocks[{k}]");
                if c.len(&format!("{f}.min"), &b.min, dim) & c.len(&format!("{f}.max"), &b.max, dim)
                {
                    for d in 0..dim {
                        if b.max[d] <= b.min[d] {
                            c.fail(
                                format!("{f}.max[{d}]"),
                                b.max[d],
                                &format!("must exceed {f}.min[{d}] = {}", b.min[d]),
                            );
                        }
                    }
                }
                c.finite(format!("{f}.elevation"), b.elevation);
                c.positive(format!("{f}.spacing"), b.spacing);
                c.coefficient(format!("{f}.h_coefficient"), b.h_coefficient);
                c.non_negative(format!("{f}.manning"), b.manning);
            }
        }
        Bed::File { path } => {
            if let Some(why) = crate::unsafe_relative_path(path) {
                c.fail("bed.path", path, &why);
            }
        }
        Bed::Raster {
            path,
            manning,
            manning_raster,
            spacing,
            h_coefficient,
        } => {
            if dim != 2 {
                c.fail(
                    "bed.type",
                    "raster",
                    "is a 2-D bed; use plane_slope, parabolic or file in 1-D",
                );
            }
            c.raster_path("bed.path", path);
            if let Some(m) = manning_raster {
                c.raster_path("bed.manning_raster", m);
                if manning.is_some() {
                    c.fail(
                        "bed.manning",
                        manning,
                        "give either `manning` (a constant) or `manning_raster`, not both",
                    );
                }
            }
            if let Some(n) = manning {
                c.non_negative("bed.manning", *n);
            }
            if let Some(s) = spacing {
                c.positive("bed.spacing", *s);
            }
            c.coefficient("bed.h_coefficient", *h_coefficient);
        }
    }
    for (k, w) in s.walls.iter().enumerate() {
        let f = format!("walls[{k}]");
        match w {
            Wall::Segment {
                start,
                end,
                normal,
                spacing,
                ..
            } => {
                if dim != 2 {
                    c.fail(
                        format!("{f}.type"),
                        "segment",
                        "is a 2-D wall; use `end` in 1-D",
                    );
                    continue;
                }
                c.segment(&f, start, end, normal);
                c.positive(format!("{f}.spacing"), *spacing);
                if !inside(start) || !inside(end) {
                    c.fail(f.clone(), (start, end), "must lie inside the domain box");
                }
            }
            Wall::Circle {
                center,
                radius,
                spacing,
            } => {
                if dim != 2 {
                    c.fail(
                        format!("{f}.type"),
                        "circle",
                        "is a 2-D wall; use `end` in 1-D",
                    );
                    continue;
                }
                c.finite_all(&format!("{f}.center"), center);
                c.positive(format!("{f}.radius"), *radius);
                c.positive(format!("{f}.spacing"), *spacing);
            }
            Wall::End {
                at,
                normal,
                spacing,
            } => {
                if dim != 1 {
                    c.fail(
                        format!("{f}.type"),
                        "end",
                        "is a 1-D wall; use `segment` or `circle` in 2-D",
                    );
                    continue;
                }
                c.finite(format!("{f}.at"), *at);
                c.positive(format!("{f}.spacing"), *spacing);
                if *normal != 1.0 && *normal != -1.0 {
                    c.fail(
                        format!("{f}.normal"),
                        normal,
                        "must be +1 (water at larger x) or -1",
                    );
                }
                if !inside(&[*at]) {
                    c.fail(format!("{f}.at"), at, "must lie inside the domain box");
                }
            }
        }
    }
    for (k, b) in s.open_boundaries.iter().enumerate() {
        let f = format!("open_boundaries[{k}]");
        let spacing = b.spacing();
        c.positive(format!("{f}.spacing"), spacing);
        let dmin = b.min_distance();
        if spacing > 0.0 && !(dmin > 0.0 && dmin <= spacing) {
            c.fail(
                format!("{f}.min_distance"),
                dmin,
                "must be > 0 and at most the spacing (default: half the spacing)",
            );
        }
        match b.values() {
            BoundaryValues::Steady { depth, velocity } => {
                c.positive(format!("{f}.values.steady.depth"), *depth);
                c.finite(format!("{f}.values.steady.velocity"), *velocity);
                if b.flow() == FlowKind::Inflow && (velocity.is_nan() || *velocity <= 0.0) {
                    c.fail(
                        format!("{f}.values.steady.velocity"),
                        velocity,
                        "must be > 0 at an inflow (the speed along the inward normal)",
                    );
                }
            }
            BoundaryValues::Series(path) => {
                if let Some(why) = crate::unsafe_relative_path(path) {
                    c.fail(format!("{f}.values.series"), path, &why);
                }
            }
            BoundaryValues::Discharge { path, depth_rule } => {
                if let Some(why) = crate::unsafe_relative_path(path) {
                    c.fail(format!("{f}.values.discharge.path"), path, &why);
                }
                if b.flow() != FlowKind::Inflow {
                    c.fail(
                        format!("{f}.values"),
                        "discharge",
                        "a discharge hydrograph drives an inflow; use `stage` (or `series`) at an outflow",
                    );
                }
                if let DepthRule::Normal { manning, slope } = depth_rule {
                    c.positive(
                        format!("{f}.values.discharge.depth_rule.normal.manning"),
                        *manning,
                    );
                    c.positive(
                        format!("{f}.values.discharge.depth_rule.normal.slope"),
                        *slope,
                    );
                }
            }
            BoundaryValues::Stage { path } => {
                if let Some(why) = crate::unsafe_relative_path(path) {
                    c.fail(format!("{f}.values.stage.path"), path, &why);
                }
                if b.flow() != FlowKind::Outflow {
                    c.fail(
                        format!("{f}.values"),
                        "stage",
                        "a stage hydrograph drives an outflow; use `discharge` (or `series`) at an inflow",
                    );
                }
            }
        }
        // the buffer zone, two rows behind the boundary, must lie inside the domain box
        let behind = 2.0 * spacing;
        match b {
            OpenBoundarySpec::Segment {
                start, end, normal, ..
            } => {
                if dim != 2 {
                    c.fail(
                        format!("{f}.type"),
                        "segment",
                        "is a 2-D boundary; use `end` in 1-D",
                    );
                    continue;
                }
                c.segment(&f, start, end, normal);
                let back = |p: &[f64; 2]| [p[0] - behind * normal[0], p[1] - behind * normal[1]];
                if !inside(start) || !inside(end) || !inside(&back(start)) || !inside(&back(end)) {
                    c.fail(
                        f.clone(),
                        (start, end),
                        "must lie inside the domain box with its buffer zone (2 spacings behind the boundary)",
                    );
                }
            }
            OpenBoundarySpec::End { at, normal, .. } => {
                if dim != 1 {
                    c.fail(
                        format!("{f}.type"),
                        "end",
                        "is a 1-D boundary; use `segment` in 2-D",
                    );
                    continue;
                }
                c.finite(format!("{f}.at"), *at);
                if *normal != 1.0 && *normal != -1.0 {
                    c.fail(
                        format!("{f}.normal"),
                        normal,
                        "must be +1 (water at larger x) or -1",
                    );
                } else if !inside(&[*at]) || !inside(&[at - behind * normal]) {
                    c.fail(
                        format!("{f}.at"),
                        at,
                        "must lie inside the domain box with its buffer zone (2 spacings behind the boundary)",
                    );
                }
            }
        }
    }
    if let Some(r) = &s.refinement {
        refinement(&mut c, r, s, dim, dom_ok);
    }
    let o = &s.output;
    if let Some(g) = &o.surfer_grid {
        if dim != 2 {
            c.fail(
                "output.surfer_grid",
                "…",
                "Surfer grids are 2-D; remove it from a 1-D scene",
            );
        }
        c.positive("output.surfer_grid.dx", g.dx);
        c.positive("output.surfer_grid.dy", g.dy);
        if dom_ok && g.dx > 0.0 && g.dy > 0.0 {
            let cells = (s.domain.max[0] - s.domain.min[0]) / g.dx
                * (s.domain.max[1] - s.domain.min[1]).max(0.0)
                / g.dy;
            if cells > 4e7 {
                c.fail(
                    "output.surfer_grid",
                    (g.dx, g.dy),
                    "gives more than 4·10^7 grid cells; use larger cells",
                );
            }
        }
    }
    if let Some(fm) = &o.flood_maps {
        let f = "output.flood_maps";
        if let Some(dx) = fm.dx {
            c.positive(format!("{f}.dx"), dx);
        } else if !matches!(s.bed, Bed::Raster { .. }) {
            c.fail(
                format!("{f}.dx"),
                "null",
                "is needed without a raster bed (the maps are on the bed raster's grid otherwise)",
            );
        }
        if let Some(dy) = fm.dy {
            c.positive(format!("{f}.dy"), dy);
            if fm.dx.is_none() {
                c.fail(format!("{f}.dy"), dy, "needs `dx` too");
            }
        }
        if let Some(o) = &fm.origin {
            if c.len(&format!("{f}.origin"), o, dim) && fm.dx.is_none() {
                c.fail(format!("{f}.origin"), o, "needs `dx` too");
            }
        }
        c.positive(format!("{f}.threshold"), fm.threshold);
        if let (Some(dx), true) = (fm.dx, dom_ok) {
            let dy = fm.dy.unwrap_or(dx);
            if dx > 0.0 && dy > 0.0 {
                let cells = (s.domain.max[0] - s.domain.min[0]) / dx
                    * if dim == 2 {
                        (s.domain.max[1] - s.domain.min[1]) / dy
                    } else {
                        1.0
                    };
                if cells > 4e7 {
                    c.fail(
                        format!("{f}.dx"),
                        dx,
                        "gives more than 4·10^7 map cells; use larger cells",
                    );
                }
            }
        }
    }
    if let Some(gi) = o.gauge_interval {
        c.positive("output.gauge_interval", gi);
    }
    let mut names = std::collections::BTreeSet::new();
    for (k, g) in o.gauges.iter().enumerate() {
        let f = format!("output.gauges[{k}]");
        if g.name.is_empty()
            || !g
                .name
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
        {
            c.fail(
                format!("{f}.name"),
                &g.name,
                "must be non-empty letters, digits, `_` or `-`",
            );
        }
        if !names.insert(g.name.clone()) {
            c.fail(format!("{f}.name"), &g.name, "must be unique");
        }
        if c.len(&format!("{f}.at"), &g.at, dim) && !inside(&g.at) {
            c.fail(format!("{f}.at"), &g.at, "must lie inside the domain box");
        }
    }
    if let Some(fr) = &s.friction {
        c.positive("friction.min_depth", fr.min_depth);
    }
    if s.fluid.is_empty() {
        c.fail("fluid", "[]", "must list at least one region of water");
    }
    for (k, r) in s.fluid.iter().enumerate() {
        let f = format!("fluid[{k}]");
        match r {
            FluidRegion::Block1d {
                from,
                to,
                spacing,
                surface,
                velocity,
            } => {
                if dim != 1 {
                    c.fail(
                        format!("{f}.type"),
                        "block_1d",
                        "is a 1-D region; use block_2d or circle in 2-D",
                    );
                    continue;
                }
                c.positive(format!("{f}.spacing"), *spacing);
                c.finite_all(&format!("{f}.surface"), surface);
                c.finite_all(&format!("{f}.velocity"), velocity);
                if to <= from {
                    c.fail(
                        format!("{f}.to"),
                        to,
                        &format!("must exceed {f}.from = {from}"),
                    );
                }
                if !inside(&[*from]) || !inside(&[*to]) {
                    c.fail(f.clone(), [from, to], "must lie inside the domain box");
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
                if dim != 2 {
                    c.fail(
                        format!("{f}.type"),
                        "block_2d",
                        "is a 2-D region; use block_1d in 1-D",
                    );
                    continue;
                }
                c.positive(format!("{f}.spacing"), *spacing);
                c.finite_all(&format!("{f}.origin"), origin);
                c.positive(format!("{f}.size[0]"), size[0]);
                c.positive(format!("{f}.size[1]"), size[1]);
                c.finite_all(&format!("{f}.surface"), surface);
                c.finite_all(&format!("{f}.u"), u);
                c.finite_all(&format!("{f}.v"), v);
                c.finite(format!("{f}.rotation_degrees"), *rotation_degrees);
                let (cr, sr) = (
                    rotation_degrees.to_radians().cos(),
                    rotation_degrees.to_radians().sin(),
                );
                let corner =
                    |a: f64, b: f64| [origin[0] + cr * a - sr * b, origin[1] + sr * a + cr * b];
                let corners = [
                    corner(0.0, 0.0),
                    corner(size[0], 0.0),
                    corner(0.0, size[1]),
                    corner(size[0], size[1]),
                ];
                if corners.iter().any(|p| !inside(p)) {
                    c.fail(f.clone(), corners, "must lie inside the domain box");
                }
            }
            FluidRegion::Circle {
                center,
                radius,
                spacing,
                surface,
                velocity,
            } => {
                if dim != 2 {
                    c.fail(
                        format!("{f}.type"),
                        "circle",
                        "is a 2-D region; use block_1d in 1-D",
                    );
                    continue;
                }
                c.positive(format!("{f}.radius"), *radius);
                c.positive(format!("{f}.spacing"), *spacing);
                c.finite(format!("{f}.surface"), *surface);
                c.finite_all(&format!("{f}.velocity"), velocity);
                c.finite_all(&format!("{f}.center"), center);
                let lo = [center[0] - radius, center[1] - radius];
                let hi = [center[0] + radius, center[1] + radius];
                if !inside(&lo) || !inside(&hi) {
                    c.fail(
                        f.clone(),
                        (center, radius),
                        "must lie inside the domain box",
                    );
                }
            }
            FluidRegion::LevelFill {
                level,
                polygon,
                polygon_file,
                spacing,
                velocity,
            } => {
                if dim != 2 {
                    c.fail(
                        format!("{f}.type"),
                        "level_fill",
                        "is a 2-D region; use block_1d in 1-D",
                    );
                    continue;
                }
                c.finite(format!("{f}.level"), *level);
                c.positive(format!("{f}.spacing"), *spacing);
                c.finite_all(&format!("{f}.velocity"), velocity);
                match (polygon, polygon_file) {
                    (Some(ring), None) => {
                        if let Some(why) = crate::polygon::ring_problem(ring) {
                            c.fail(format!("{f}.polygon"), ring, &format!("the polygon {why}"));
                        } else if ring.iter().any(|p| !inside(p)) {
                            c.fail(
                                format!("{f}.polygon"),
                                ring,
                                "must lie inside the domain box",
                            );
                        }
                    }
                    (None, Some(file)) => {
                        if let Some(why) = crate::unsafe_relative_path(file) {
                            c.fail(format!("{f}.polygon_file"), file, &why);
                        }
                    }
                    (Some(_), Some(file)) => c.fail(
                        format!("{f}.polygon_file"),
                        file,
                        "give either `polygon` or `polygon_file`, not both",
                    ),
                    (None, None) => c.fail(
                        f.clone(),
                        "no polygon",
                        "needs `polygon` (closed list of [x, y]) or `polygon_file` (GeoJSON)",
                    ),
                }
            }
            FluidRegion::SurfaceRaster { path, spacing } => {
                if dim != 2 {
                    c.fail(
                        format!("{f}.type"),
                        "surface_raster",
                        "is a 2-D region; use block_1d in 1-D",
                    );
                    continue;
                }
                c.raster_path(&format!("{f}.path"), path);
                c.positive(format!("{f}.spacing"), *spacing);
            }
        }
        let spacing = r.spacing();
        if dom_ok && spacing.is_finite() && spacing > 0.0 {
            let cells: f64 = (0..dim)
                .map(|d| (s.domain.max[d] - s.domain.min[d]) / spacing)
                .product();
            if cells > 5e7 {
                c.fail(
                    format!("{f}.spacing"),
                    spacing,
                    "would create more than 5·10^7 particles; use a coarser spacing",
                );
            }
        }
    }
    c.problems
}

/// The `refinement` section: grid, budget, split and merge limits and their boxes.
fn refinement(c: &mut Check, r: &RefinementSpec, s: &Scene, dim: usize, dom_ok: bool) {
    let f = "refinement";
    if c.len(&format!("{f}.grid_spacing"), &r.grid_spacing, dim) {
        for (k, g) in r.grid_spacing.iter().enumerate() {
            c.positive(format!("{f}.grid_spacing[{k}]"), *g);
        }
        if dom_ok && r.grid_spacing.iter().all(|g| *g > 0.0) {
            let cells: f64 = (0..dim)
                .map(|d| (s.domain.max[d] - s.domain.min[d]) / r.grid_spacing[d])
                .product();
            if cells > 1e12 {
                c.fail(
                    format!("{f}.grid_spacing"),
                    &r.grid_spacing,
                    "gives more than 10^12 refinement cells; use larger cells",
                );
            }
        }
    }
    if r.max_particles == 0 {
        c.fail(
            format!("{f}.max_particles"),
            r.max_particles,
            "must be ≥ 1 (the largest number of particles splitting may make)",
        );
    }
    if r.split.is_none() && r.merge.is_none() {
        c.fail(
            f,
            "{}",
            "must have `split`, `merge` or both (remove the section for a run without refinement)",
        );
    }
    let boxes = |c: &mut Check, field: &str, boxes: &[AreaBoxSpec]| {
        for (k, b) in boxes.iter().enumerate() {
            let bf = format!("{field}.boxes[{k}]");
            let ok =
                c.len(&format!("{bf}.min"), &b.min, dim) & c.len(&format!("{bf}.max"), &b.max, dim);
            if ok && (0..dim).any(|d| b.min[d] >= b.max[d]) {
                c.fail(
                    format!("{bf}.max"),
                    &b.max,
                    "must be larger than min in every component",
                );
            }
            if !(b.area_ratio.is_finite() && b.area_ratio > 0.0) {
                c.fail(
                    format!("{bf}.area_ratio"),
                    b.area_ratio,
                    "must be a finite number > 0 (the guide uses 0.9)",
                );
            }
        }
    };
    let ratio_or_boxes = |c: &mut Check, field: &str, ratio: Option<f64>, n_boxes: usize| {
        if let Some(a) = ratio {
            if n_boxes > 0 {
                c.fail(
                    format!("{field}.area_ratio"),
                    a,
                    "must not be given together with boxes (each box has its own area_ratio)",
                );
            } else if !(a.is_finite() && a > 0.0) {
                c.fail(
                    format!("{field}.area_ratio"),
                    a,
                    "must be a finite number > 0",
                );
            }
        }
    };
    let mut split_min_ratio = f64::INFINITY;
    if let Some(sp) = &r.split {
        let sf = format!("{f}.split");
        if !(sp.eta.is_finite() && sp.eta > 0.0 && sp.eta < 1.0) {
            c.fail(
                format!("{sf}.eta"),
                sp.eta,
                "must be in (0, 1); the guide suggests 0.4",
            );
        }
        if !(sp.alpha.is_finite() && sp.alpha > 0.0 && sp.alpha <= 1.0) {
            c.fail(
                format!("{sf}.alpha"),
                sp.alpha,
                "must be in (0, 1]; the guide suggests 0.9",
            );
        }
        c.non_negative(format!("{sf}.min_depth"), sp.min_depth);
        if sp.max_generations == 0 || sp.max_generations > 20 {
            c.fail(
                format!("{sf}.max_generations"),
                sp.max_generations,
                "must be between 1 and 20",
            );
        }
        ratio_or_boxes(c, &sf, sp.area_ratio, sp.boxes.len());
        boxes(c, &sf, &sp.boxes);
        split_min_ratio = if sp.boxes.is_empty() {
            sp.area_ratio.unwrap_or(0.9)
        } else {
            sp.boxes
                .iter()
                .map(|b| b.area_ratio)
                .fold(f64::INFINITY, f64::min)
        };
    }
    if let Some(mp) = &r.merge {
        let mf = format!("{f}.merge");
        if mp.area_ratio.is_none() && mp.boxes.is_empty() {
            c.fail(
                format!("{mf}.area_ratio"),
                "none",
                "must be given (a fraction of the largest initial area, e.g. 0.2) or boxes must be",
            );
        }
        ratio_or_boxes(c, &mf, mp.area_ratio, mp.boxes.len());
        boxes(c, &mf, &mp.boxes);
        c.non_negative(format!("{mf}.min_depth"), mp.min_depth);
        if !(mp.max_mass_ratio.is_finite() && mp.max_mass_ratio > 0.0) {
            c.fail(
                format!("{mf}.max_mass_ratio"),
                mp.max_mass_ratio,
                "must be a finite number > 0",
            );
        }
        let merge_max_ratio = mp
            .area_ratio
            .into_iter()
            .chain(mp.boxes.iter().map(|b| b.area_ratio))
            .fold(0.0, f64::max);
        // a merged pair has about twice the area: it must not be split again at once
        if 2.0 * merge_max_ratio >= split_min_ratio {
            c.fail(
                format!("{mf}.area_ratio"),
                merge_max_ratio,
                &format!(
                    "must be below half the smallest split area_ratio ({split_min_ratio}), or merged pairs would split again at once"
                ),
            );
        }
    }
}
