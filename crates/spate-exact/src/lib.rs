//! # spate-exact — exact and reference solutions for validating Spate
//!
//! This crate holds the analytic (and one high-accuracy numerical) solutions of the
//! shallow-water equations (SWE) that Spate's validation tests compare against. It is
//! deliberately **independent of the solver**: it depends on no other `spate-*` crate and on
//! no third-party crate, so a bug in the solver cannot leak into its own yardstick.
//!
//! All quantities are SI (m, s, m/s); the gravitational acceleration `g` is always an explicit
//! parameter (Spate uses [`G_SPATE`] = 9.81 m/s²).
//!
//! | solution | module | reference |
//! |---|---|---|
//! | Stoker wet-bed dam break (1-D) | [`dambreak::Stoker`] | Stoker (1957); SCHEME.md §13.1 |
//! | Ritter dry-bed dam break (1-D) | [`dambreak::Ritter`] | Ritter (1892); SCHEME.md §13.2 |
//! | Thacker planar surface in a paraboloid (2-D) | [`thacker::ThackerPlanar`] | Thacker (1981); SWASHES; SCHEME.md §13.4 |
//! | Lake at rest (1-D / 2-D) | [`lake`] | trivial steady state |
//! | Steady flow over a bump: supercritical, subcritical, transcritical (1-D) | [`hump::HumpFlow`] | Goutal & Maurel (1997); SWASHES; SCHEME.md §13.3 |
//! | Simple wave from an imposed depth series at one end of a flat channel (1-D) | [`simple_wave::SimpleWave`] | characteristics, Stoker (1957) ch. 10 |
//! | Radial (cylindrical) dam break, fine 1-D FV reference | [`radial`] | MUSCL–HLL in r-weighted conservative form |
//!
//! The sampler traits [`Exact1D`] and [`Exact2D`] give every solution a uniform interface, and
//! [`norms`] turns a set of sample points into L1 / L2 / L∞ error norms with documented
//! definitions (see [`norms::ErrorNorms`]). [`AlongX`] lifts a 1-D solution to 2-D (a dam
//! break in a channel along `x`).
//!
//! ```
//! use spate_exact::{depth_errors_1d, Exact1D, Stoker, G_SPATE};
//!
//! let stoker = Stoker::new(G_SPATE, 10.0, 5.0, 1000.0).unwrap();
//! assert!((stoker.middle_depth() - 7.2692).abs() < 5e-5);
//! // Compare (x, depth) samples of a run against it at t = 50 s.
//! let samples: Vec<(f64, f64)> = (0..200)
//!     .map(|i| 10.0 * i as f64)
//!     .map(|x| (x, stoker.depth(x, 50.0) * 1.01))
//!     .collect();
//! let err = depth_errors_1d(&stoker, 50.0, &samples);
//! assert!((err.rel_l1 - 0.01).abs() < 1e-12);
//! ```
#![warn(missing_docs)]

pub mod dambreak;
mod error;
pub mod hump;
pub mod lake;
pub mod norms;
pub mod radial;
pub mod simple_wave;
pub mod thacker;

pub use dambreak::{DamBreak, Ritter, Stoker};
pub use error::ExactError;
pub use hump::{HumpFlow, HumpRegime, Parabola};
pub use lake::{LakeAtRest1D, LakeAtRest2D};
pub use norms::{
    depth_errors_1d, depth_errors_2d, rise_time, velocity_errors_1d, velocity_errors_2d, ErrorNorms,
};
pub use radial::{Geometry, Limiter, RadialDamBreak, RadialProfile, RadialSolution};
pub use simple_wave::SimpleWave;
pub use thacker::ThackerPlanar;

/// Gravitational acceleration used by Spate (m/s²). The solutions take `g` as a parameter;
/// this constant is only a convenience so that tests and the solver agree on one value.
pub const G_SPATE: f64 = 9.81;

/// A 1-D solution of the shallow-water equations that can be sampled at any point and time.
///
/// `depth` is the water depth `d = η − b ≥ 0` (m) and `velocity` the depth-averaged velocity
/// `u` (m/s) at position `x` (m) and time `t` (s). Where the bed is dry the velocity is
/// reported as 0 by every implementation in this crate.
pub trait Exact1D {
    /// Water depth `d(x, t) ≥ 0` in metres.
    fn depth(&self, x: f64, t: f64) -> f64;
    /// Depth-averaged velocity `u(x, t)` in m/s (0 where dry).
    fn velocity(&self, x: f64, t: f64) -> f64;
    /// Bed elevation `b(x)` in metres; flat bed (0) unless the solution says otherwise.
    fn bed(&self, _x: f64) -> f64 {
        0.0
    }
    /// Free-surface elevation `η = d + b` in metres.
    fn surface(&self, x: f64, t: f64) -> f64 {
        self.depth(x, t) + self.bed(x)
    }
    /// Unit discharge `q = d·u` in m²/s.
    fn discharge(&self, x: f64, t: f64) -> f64 {
        self.depth(x, t) * self.velocity(x, t)
    }
}

/// A 2-D solution of the shallow-water equations that can be sampled at any point and time.
///
/// `depth` is the water depth `d = η − b ≥ 0` (m) and `velocity` the depth-averaged velocity
/// `(u, v)` (m/s) at `(x, y)` (m) and time `t` (s); 0 where dry.
pub trait Exact2D {
    /// Water depth `d(x, y, t) ≥ 0` in metres.
    fn depth(&self, x: f64, y: f64, t: f64) -> f64;
    /// Depth-averaged velocity `[u, v]` in m/s (zero where dry).
    fn velocity(&self, x: f64, y: f64, t: f64) -> [f64; 2];
    /// Bed elevation `b(x, y)` in metres; flat bed (0) unless the solution says otherwise.
    fn bed(&self, _x: f64, _y: f64) -> f64 {
        0.0
    }
    /// Free-surface elevation `η = d + b` in metres.
    fn surface(&self, x: f64, y: f64, t: f64) -> f64 {
        self.depth(x, y, t) + self.bed(x, y)
    }
}

/// A 1-D solution seen as a 2-D one that is uniform in `y`: `depth(x, y, t) = S.depth(x, t)`,
/// `velocity = [S.velocity(x, t), 0]`, `bed(x, y) = S.bed(x)`. Used to compare 2-D runs of
/// channel dam breaks (SCHEME.md §13.1/§13.2) with Stoker / Ritter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlongX<S>(pub S);

impl<S: Exact1D> Exact2D for AlongX<S> {
    fn depth(&self, x: f64, _y: f64, t: f64) -> f64 {
        self.0.depth(x, t)
    }
    fn velocity(&self, x: f64, _y: f64, t: f64) -> [f64; 2] {
        [self.0.velocity(x, t), 0.0]
    }
    fn bed(&self, x: f64, _y: f64) -> f64 {
        self.0.bed(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn along_x_lifts_1d_solutions() {
        let r = Ritter::new(G_SPATE, 10.0, 0.0).unwrap();
        let r2 = AlongX(r.clone());
        for &y in &[-5.0, 0.0, 3.0] {
            assert_eq!(r2.depth(12.0, y, 2.0), r.depth(12.0, 2.0));
            assert_eq!(r2.velocity(12.0, y, 2.0), [r.velocity(12.0, 2.0), 0.0]);
            assert_eq!(r2.surface(12.0, y, 2.0), r.depth(12.0, 2.0));
        }
    }
}
