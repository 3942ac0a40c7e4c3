//! Thacker's planar (rotating-plane) solution in a paraboloid basin.
//!
//! Reference: W. C. Thacker, "Some exact solutions to the nonlinear shallow-water wave
//! equations", J. Fluid Mech. 107 (1981) 499–508; SWASHES benchmark "planar surface in a
//! paraboloid" (Delestre et al. 2013); SCHEME.md §13.4.
//!
//! ## Setting and derivation
//! Bed `b(x, y) = h0 r²/a²`, `r² = x′² + y′²`, with `(x′, y′) = (x − x_c, y − y_c)` measured from
//! the basin centre. Frictionless 2-D SWE with depth `d = η − b`:
//! `d_t + ∇·(d u) = 0`, `u_t + (u·∇)u = −g ∇η`.
//!
//! Try a spatially uniform velocity `u = (u(t), v(t))` and a planar free surface
//! `η = h0 + (ζ h0/a²)(2x′ cos ωt − 2y′ sin ωt − ζ)`.
//! * Momentum: `(u·∇)u = 0`, so `u̇ = −g η_x = −2gζh0/a² cos ωt` and
//!   `v̇ = −g η_y = +2gζh0/a² sin ωt`. With `ω² = 2 g h0/a²` this integrates to
//!   `u = −ζω sin ωt`, `v = −ζω cos ωt`.
//! * Mass: `d_t + u·∇d = η_t + u (η − b)_x + v (η − b)_y` (the divergence of `u` is zero) equals
//!   `(ζh0ω/a²)[−2x′ sin − 2y′ cos − 2ζ sin cos + 2x′ sin + 2ζ sin cos + 2y′ cos] = 0`.
//!
//! So the pair solves the SWE exactly wherever `d > 0`. The wet region `η > b` is
//! `(x′ − ζ cos ωt)² + (y′ + ζ sin ωt)² < a²`: a disc of radius `a` whose centre moves
//! clockwise on a circle of radius `ζ` around the basin centre, and in it the depth is the lens
//! `d = h0 (1 − R²/a²)`, `R` the distance from the moving centre. At the shoreline the
//! velocity of the disc centre equals the fluid velocity, so the moving front is consistent.
//! Period `T = 2π/ω`; the depth at the basin centre is the constant `h0 (1 − ζ²/a²)`.
//!
//! SWASHES writes the mirror image (`+2y′ sin ωt`, `v = +ζω cos ωt`, counter-clockwise); the
//! sign used here is the one of the SWE-SPHysics Thacker case (initial `v = −ζω`).

use crate::error::{finite, non_negative, positive, ExactError};
use crate::Exact2D;
use std::f64::consts::PI;

/// Thacker's planar free-surface oscillation in the paraboloid `b = h0 r²/a²`.
///
/// Fields are public parameters: `g` gravity, `a` basin radius where `b = h0`, `h0` depth of
/// the still lake at the basin centre, `zeta` (ζ) radius of the circle on which the wet disc's
/// centre moves, `centre` the basin centre `(x_c, y_c)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThackerPlanar {
    /// Gravity (m/s²).
    pub g: f64,
    /// Basin radius parameter `a` (m).
    pub a: f64,
    /// Central still-water depth `h0` (m).
    pub h0: f64,
    /// Orbit radius ζ of the wet-disc centre (m).
    pub zeta: f64,
    /// Basin centre `(x_c, y_c)` (m).
    pub centre: [f64; 2],
}

impl ThackerPlanar {
    /// Builds the solution; errors unless `g, a, h0 > 0`, `zeta ≥ 0` and the centre is finite.
    /// (`zeta < a` keeps the basin centre wet; larger values are still exact solutions.)
    pub fn new(g: f64, a: f64, h0: f64, zeta: f64, centre: [f64; 2]) -> Result<Self, ExactError> {
        positive("g", g)?;
        positive("a", a)?;
        positive("h0", h0)?;
        non_negative("zeta", zeta)?;
        finite("centre.x", centre[0])?;
        finite("centre.y", centre[1])?;
        Ok(ThackerPlanar {
            g,
            a,
            h0,
            zeta,
            centre,
        })
    }

    /// The SWE-SPHysics / Spate seed case (SCHEME.md §13.4): `a = 3000`, `h0 = 10`,
    /// `ζ = 1500`, basin centre `(5000, 5000)` in a 10 km × 10 km domain.
    pub fn seed_case(g: f64) -> Result<Self, ExactError> {
        Self::new(g, 3000.0, 10.0, 1500.0, [5000.0, 5000.0])
    }

    /// Angular frequency `ω = √(2 g h0)/a`.
    pub fn omega(&self) -> f64 {
        (2.0 * self.g * self.h0).sqrt() / self.a
    }

    /// Period `T = 2π/ω`.
    pub fn period(&self) -> f64 {
        2.0 * PI / self.omega()
    }

    /// Bed elevation `b = h0 ((x − x_c)² + (y − y_c)²)/a²`.
    pub fn bed_at(&self, x: f64, y: f64) -> f64 {
        let (xp, yp) = (x - self.centre[0], y - self.centre[1]);
        self.h0 * (xp * xp + yp * yp) / (self.a * self.a)
    }

    /// Planar free surface `η = h0 + (ζ h0/a²)(2x′ cos ωt − 2y′ sin ωt − ζ)`, valid (as the
    /// analytic plane) everywhere; physical only where it lies above the bed.
    pub fn surface_plane(&self, x: f64, y: f64, t: f64) -> f64 {
        let (xp, yp) = (x - self.centre[0], y - self.centre[1]);
        let (s, c) = (self.omega() * t).sin_cos();
        self.h0
            + self.zeta * self.h0 / (self.a * self.a) * (2.0 * xp * c - 2.0 * yp * s - self.zeta)
    }

    /// Depth `d = max(η − b, 0)`; inside the wet disc equal to `h0 (1 − R²/a²)`.
    pub fn depth_at(&self, x: f64, y: f64, t: f64) -> f64 {
        (self.surface_plane(x, y, t) - self.bed_at(x, y)).max(0.0)
    }

    /// Spatially uniform velocity `(u, v) = (−ζω sin ωt, −ζω cos ωt)` of the wet region.
    pub fn uniform_velocity(&self, t: f64) -> [f64; 2] {
        let w = self.omega();
        let (s, c) = (w * t).sin_cos();
        [-self.zeta * w * s, -self.zeta * w * c]
    }

    /// Centre of the wet disc, `(x_c + ζ cos ωt, y_c − ζ sin ωt)`.
    pub fn wet_centre(&self, t: f64) -> [f64; 2] {
        let (s, c) = (self.omega() * t).sin_cos();
        [
            self.centre[0] + self.zeta * c,
            self.centre[1] - self.zeta * s,
        ]
    }

    /// Radius of the wet disc (constant, `a`).
    pub fn wet_radius(&self) -> f64 {
        self.a
    }

    /// Whether `(x, y)` lies strictly inside the wet disc at time `t`.
    pub fn is_wet(&self, x: f64, y: f64, t: f64) -> bool {
        let c = self.wet_centre(t);
        let (dx, dy) = (x - c[0], y - c[1]);
        dx * dx + dy * dy < self.a * self.a
    }

    /// Depth at the basin centre, constant in time: `h0 (1 − ζ²/a²)` (7.5 m in the seed case).
    pub fn depth_at_basin_centre(&self) -> f64 {
        self.h0 * (1.0 - (self.zeta / self.a).powi(2))
    }

    /// Initial free surface used by the scene: `η(x, y, 0) = h0 + (ζ h0/a²)(2x′ − ζ)`, linear in
    /// `x` (the scene gives it bilinearly by its four corner values).
    pub fn initial_surface(&self, x: f64, y: f64) -> f64 {
        self.surface_plane(x, y, 0.0)
    }

    /// Initial velocity `(0, −ζω)` (uniform).
    pub fn initial_velocity(&self) -> [f64; 2] {
        self.uniform_velocity(0.0)
    }

    /// Volume of water, `π a² h0 / 2` (constant: the lens is a paraboloid cap of height h0).
    pub fn volume(&self) -> f64 {
        0.5 * PI * self.a * self.a * self.h0
    }
}

impl Exact2D for ThackerPlanar {
    fn depth(&self, x: f64, y: f64, t: f64) -> f64 {
        self.depth_at(x, y, t)
    }
    /// Uniform velocity inside the wet disc, zero on dry bed.
    fn velocity(&self, x: f64, y: f64, t: f64) -> [f64; 2] {
        if self.depth_at(x, y, t) > 0.0 {
            self.uniform_velocity(t)
        } else {
            [0.0, 0.0]
        }
    }
    fn bed(&self, x: f64, y: f64) -> f64 {
        self.bed_at(x, y)
    }
    /// `max(η_plane, b)`: the plane where wet, the bed where dry.
    fn surface(&self, x: f64, y: f64, t: f64) -> f64 {
        self.surface_plane(x, y, t).max(self.bed_at(x, y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::G_SPATE as G;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn seed_case_reference_numbers() {
        let th = ThackerPlanar::seed_case(G).unwrap();
        assert!(close(th.omega(), 4.66905e-3, 5e-9), "{}", th.omega());
        assert!(close(th.period(), 1345.71, 5e-3), "{}", th.period());
        assert!(close(th.zeta * th.omega(), 7.00357, 5e-6));
        // Corner surface values of the scene's fluid block (x 3000–10000, y 0–10000).
        for &y in &[0.0, 10_000.0] {
            assert!(close(th.initial_surface(10_000.0, y), 24.16667, 5e-6));
            assert!(close(th.initial_surface(3000.0, y), 0.83333, 5e-6));
        }
        let v0 = th.initial_velocity();
        assert_eq!(v0[0], 0.0);
        assert!(close(v0[1], -7.00357, 5e-6));
        // Depth at the basin centre is constant 7.5 m.
        for k in 0..40 {
            let t = k as f64 * 37.3;
            assert!(close(th.depth_at(5000.0, 5000.0, t), 7.5, 1e-12));
        }
        assert_eq!(th.depth_at_basin_centre(), 7.5);
        // Periodicity.
        let t = th.period();
        for &(x, y) in &[(3600.0, 5100.0), (6000.0, 7000.0), (8000.0, 4000.0)] {
            assert!(close(th.depth_at(x, y, t), th.depth_at(x, y, 0.0), 1e-9));
        }
    }

    #[test]
    fn wet_region_is_a_moving_disc_with_lens_depth() {
        let th = ThackerPlanar::seed_case(G).unwrap();
        for k in 0..12 {
            let t = k as f64 * th.period() / 12.0;
            let c = th.wet_centre(t);
            let r_orbit = ((c[0] - 5000.0).powi(2) + (c[1] - 5000.0).powi(2)).sqrt();
            assert!(close(r_orbit, 1500.0, 1e-9));
            for j in 0..16 {
                let phi = j as f64 * PI / 8.0;
                for &rr in &[0.0, 1000.0, 2500.0, 2999.0, 3001.0, 4000.0] {
                    let (x, y) = (c[0] + rr * phi.cos(), c[1] + rr * phi.sin());
                    let lens = (10.0 * (1.0 - rr * rr / 9e6)).max(0.0);
                    assert!(close(th.depth_at(x, y, t), lens, 1e-9), "t={t} r={rr}");
                    assert_eq!(th.is_wet(x, y, t), rr < 3000.0);
                }
            }
        }
        // Disc centre moves with the fluid velocity.
        let dt = 1e-3;
        let (c1, c2) = (th.wet_centre(100.0 - dt), th.wet_centre(100.0 + dt));
        let vel = th.uniform_velocity(100.0);
        assert!(close((c2[0] - c1[0]) / (2.0 * dt), vel[0], 1e-6));
        assert!(close((c2[1] - c1[1]) / (2.0 * dt), vel[1], 1e-6));
        // Volume by midpoint quadrature.
        let (n, l) = (1000, 10_000.0);
        let h = l / n as f64;
        let mut vol = 0.0;
        for i in 0..n {
            for j in 0..n {
                vol += th.depth_at((i as f64 + 0.5) * h, (j as f64 + 0.5) * h, 321.0) * h * h;
            }
        }
        assert!(close(vol / th.volume(), 1.0, 1e-4), "{}", vol / th.volume());
    }

    /// Finite-difference residuals of the conservative 2-D SWE
    /// `d_t + (du)_x + (dv)_y = 0`,
    /// `(du)_t + (du² + g d²/2)_x + (duv)_y = −g d b_x`,
    /// `(dv)_t + (duv)_x + (dv² + g d²/2)_y = −g d b_y`
    /// at interior wet points, central differences (space step 0.1 m, time step 0.005 s).
    /// `flip_v` flips the sign of `v` (a wrong solution) to show the test can fail.
    fn max_pde_residuals(flip_v: bool) -> (f64, f64) {
        let th = ThackerPlanar::seed_case(G).unwrap();
        let (hx, ht) = (0.1, 0.005);
        let sv = if flip_v { -1.0 } else { 1.0 };
        let q = |x: f64, y: f64, t: f64| {
            let d = th.depth_at(x, y, t);
            let [u, v] = th.velocity(x, y, t);
            let v = sv * v;
            (d, d * u, d * v, u, v)
        };
        let (mut max_mass, mut max_mom) = (0.0f64, 0.0f64);
        let mut checked = 0;
        for k in 0..9 {
            let t = 13.0 + k as f64 * 151.7;
            let c = th.wet_centre(t);
            for j in 0..8 {
                let phi = 0.3 + j as f64 * PI / 4.0;
                for &rr in &[0.0, 700.0, 1500.0, 2400.0] {
                    let (x, y) = (c[0] + rr * phi.cos(), c[1] + rr * phi.sin());
                    let flux_x = |x: f64, y: f64, t: f64| {
                        let (d, du, dv, u, _) = q(x, y, t);
                        (du, du * u + 0.5 * G * d * d, dv * u)
                    };
                    let flux_y = |x: f64, y: f64, t: f64| {
                        let (d, du, dv, _, v) = q(x, y, t);
                        (dv, du * v, dv * v + 0.5 * G * d * d)
                    };
                    let (qp, qm) = (q(x, y, t + ht), q(x, y, t - ht));
                    let (fxp, fxm) = (flux_x(x + hx, y, t), flux_x(x - hx, y, t));
                    let (fyp, fym) = (flux_y(x, y + hx, t), flux_y(x, y - hx, t));
                    let (d, ..) = q(x, y, t);
                    let bx = (th.bed_at(x + hx, y) - th.bed_at(x - hx, y)) / (2.0 * hx);
                    let by = (th.bed_at(x, y + hx) - th.bed_at(x, y - hx)) / (2.0 * hx);
                    let r_mass = (qp.0 - qm.0) / (2.0 * ht)
                        + (fxp.0 - fxm.0) / (2.0 * hx)
                        + (fyp.0 - fym.0) / (2.0 * hx);
                    let r_mx = (qp.1 - qm.1) / (2.0 * ht)
                        + (fxp.1 - fxm.1) / (2.0 * hx)
                        + (fyp.1 - fym.1) / (2.0 * hx)
                        + G * d * bx;
                    let r_my = (qp.2 - qm.2) / (2.0 * ht)
                        + (fxp.2 - fxm.2) / (2.0 * hx)
                        + (fyp.2 - fym.2) / (2.0 * hx)
                        + G * d * by;
                    // Scales: mass terms ~ h0 ζω/a ≈ 2.3e-2, momentum terms ~ g h0²/a ≈ 0.33.
                    let mass_scale = th.h0 * th.zeta * th.omega() / th.a;
                    let mom_scale = G * th.h0 * th.h0 / th.a;
                    max_mass = max_mass.max(r_mass.abs() / mass_scale);
                    max_mom = max_mom.max(r_mx.abs().max(r_my.abs()) / mom_scale);
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 9 * 8 * 4);
        (max_mass, max_mom)
    }

    #[test]
    fn satisfies_shallow_water_pdes() {
        let (mass, mom) = max_pde_residuals(false);
        eprintln!("Thacker max relative FD residuals: mass {mass:.2e}, momentum {mom:.2e}");
        assert!(mass < 1e-8, "relative mass residual {mass}");
        assert!(mom < 1e-8, "relative momentum residual {mom}");
        // Negative control: the mirrored velocity with this surface is not a solution.
        let (mass, mom) = max_pde_residuals(true);
        eprintln!("control (v mirrored): mass {mass:.2e}, momentum {mom:.2e}");
        assert!(mass > 1e-2 && mom > 1e-2, "control {mass} {mom}");
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(ThackerPlanar::new(G, 0.0, 1.0, 0.5, [0.0, 0.0]).is_err());
        assert!(ThackerPlanar::new(G, 1.0, 1.0, -0.5, [0.0, 0.0]).is_err());
        assert!(ThackerPlanar::new(G, 1.0, 1.0, 0.5, [f64::NAN, 0.0]).is_err());
    }
}
