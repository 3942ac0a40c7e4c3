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
//! | Radial (cylindrical) dam break, fine 1-D FV reference | [`radial`] | MUSCL–HLL in r-weighted conservative form |
//!
//! The sampler traits [`Exact1D`] and [`Exact2D`] give every solution a uniform interface, and
//! [`norms`] turns a set of sample points into L1 / L2 / L∞ error norms with documented
//! definitions (see [`norms::ErrorNorms`]).
#![warn(missing_docs)]

pub mod dambreak;
mod error;
pub mod lake;
pub mod norms;
pub mod radial;
pub mod thacker;

pub use dambreak::{Ritter, Stoker};
pub use error::ExactError;
pub use lake::{LakeAtRest1D, LakeAtRest2D};
pub use norms::{depth_errors_1d, depth_errors_2d, ErrorNorms};
pub use radial::{RadialDamBreak, RadialProfile, RadialSolution};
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
