//! Lake at rest: the trivial steady state `η = η0`, `u = 0` over an arbitrary bed.
//!
//! Depth `d = max(η0 − b, 0)`; velocity 0. A well-balanced scheme must keep it to round-off
//! (C-property), so it is the first test for any bed-gradient discretisation. Where the bed
//! pokes above `η0` the point is dry (islands / emerged shores).

use crate::{Exact1D, Exact2D};

/// 1-D lake at rest with still surface `eta0` over the bed `bed(x)`.
#[derive(Debug, Clone, Copy)]
pub struct LakeAtRest1D<B: Fn(f64) -> f64> {
    /// Still free-surface elevation η0 (m).
    pub eta0: f64,
    /// Bed elevation `b(x)` (m).
    pub bed: B,
}

impl<B: Fn(f64) -> f64> LakeAtRest1D<B> {
    /// Lake with surface `eta0` over `bed`.
    pub fn new(eta0: f64, bed: B) -> Self {
        LakeAtRest1D { eta0, bed }
    }
}

impl<B: Fn(f64) -> f64> Exact1D for LakeAtRest1D<B> {
    /// `max(η0 − b(x), 0)`, independent of `t`.
    fn depth(&self, x: f64, _t: f64) -> f64 {
        (self.eta0 - (self.bed)(x)).max(0.0)
    }
    fn velocity(&self, _x: f64, _t: f64) -> f64 {
        0.0
    }
    fn bed(&self, x: f64) -> f64 {
        (self.bed)(x)
    }
}

/// 2-D lake at rest with still surface `eta0` over the bed `bed(x, y)`.
#[derive(Debug, Clone, Copy)]
pub struct LakeAtRest2D<B: Fn(f64, f64) -> f64> {
    /// Still free-surface elevation η0 (m).
    pub eta0: f64,
    /// Bed elevation `b(x, y)` (m).
    pub bed: B,
}

impl<B: Fn(f64, f64) -> f64> LakeAtRest2D<B> {
    /// Lake with surface `eta0` over `bed`.
    pub fn new(eta0: f64, bed: B) -> Self {
        LakeAtRest2D { eta0, bed }
    }
}

impl<B: Fn(f64, f64) -> f64> Exact2D for LakeAtRest2D<B> {
    /// `max(η0 − b(x, y), 0)`, independent of `t`.
    fn depth(&self, x: f64, y: f64, _t: f64) -> f64 {
        (self.eta0 - (self.bed)(x, y)).max(0.0)
    }
    fn velocity(&self, _x: f64, _y: f64, _t: f64) -> [f64; 2] {
        [0.0, 0.0]
    }
    fn bed(&self, x: f64, y: f64) -> f64 {
        (self.bed)(x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lake_depth_and_dry_islands() {
        let bump = |x: f64| 0.2 - 0.05 * (x - 5.0) * (x - 5.0);
        let lake = LakeAtRest1D::new(0.1, |x: f64| bump(x).max(0.0));
        assert!((lake.depth(0.0, 3.0) - 0.1).abs() < 1e-15);
        assert_eq!(lake.depth(5.0, 0.0), 0.0); // crest 0.2 above η0 = 0.1
        assert_eq!(lake.velocity(1.0, 1.0), 0.0);
        assert!((lake.surface(0.0, 0.0) - 0.1).abs() < 1e-15);
        let lake2 = LakeAtRest2D::new(1.0, |x: f64, y: f64| 0.1 * (x * x + y * y));
        assert!((lake2.depth(1.0, 1.0, 7.0) - 0.8).abs() < 1e-15);
        assert_eq!(lake2.depth(10.0, 0.0, 0.0), 0.0);
        assert_eq!(lake2.velocity(0.0, 0.0, 0.0), [0.0, 0.0]);
    }
}
