//! A simple wave driven into still water by an imposed depth at one end of a flat channel.
//!
//! Still water of depth `d0` lies on a flat frictionless bed at `x > 0`; the depth at `x = 0`
//! follows a given series `d_b(t)`. With nothing coming back from the right, the invariant
//! `u − 2c` keeps its still-water value `−2c0` everywhere (`c = √(g d)`), so `u = 2(c − c0)`,
//! and the state is carried unchanged along straight characteristics of speed
//! `λ = u + c = 3c − 2c0`. The depth at `(x, t)` is therefore `d_b(τ)` for the boundary time
//! `τ` with `τ + x/λ(τ) = t`.
//!
//! That holds until characteristics cross (the wave front steepens into a bore), at the
//! breaking distance `x_b = min λ²/λ'` over the rising parts of the series; beyond it
//! [`SimpleWave::depth`] returns `None`.

use crate::error::ExactError;

/// The right-going simple wave of an imposed-depth series (see the module docs).
#[derive(Clone, Debug)]
pub struct SimpleWave {
    g: f64,
    c0: f64,
    /// `(t, d_b)` rows, sorted by time, linearly interpolated and held outside.
    series: Vec<(f64, f64)>,
    breaking_distance: f64,
    /// Smallest characteristic speed `3c − 2c0` over the series.
    slowest: f64,
}

impl SimpleWave {
    /// The wave of the depth series `series` (`(t, d_b)` rows) into still water `d0` deep.
    ///
    /// Errors when `g` or `d0` is not positive, when the series is empty, not sorted by time
    /// or has a depth that is not positive.
    pub fn new(g: f64, d0: f64, series: &[(f64, f64)]) -> Result<Self, ExactError> {
        let bad = |name, value, valid| ExactError::InvalidParameter { name, value, valid };
        if !(g > 0.0 && g.is_finite()) {
            return Err(bad("g", g, "finite and > 0"));
        }
        if !(d0 > 0.0 && d0.is_finite()) {
            return Err(bad("d0", d0, "finite and > 0"));
        }
        if series.is_empty() {
            return Err(bad("series length", 0.0, "at least one row"));
        }
        if let Some(w) = series
            .windows(2)
            .find(|w| w[1].0.partial_cmp(&w[0].0) != Some(std::cmp::Ordering::Greater))
        {
            return Err(bad("series time", w[1].0, "later than the row before"));
        }
        if let Some(r) = series.iter().find(|r| !(r.1 > 0.0 && r.1.is_finite())) {
            return Err(bad("series depth", r.1, "finite and > 0"));
        }
        let c0 = (g * d0).sqrt();
        // λ is piecewise a function of d(τ), itself linear per row: the breaking distance
        // λ²/(dλ/dτ) is smallest where λ' is largest; per segment λ' = 3 g d'/(2c).
        let mut breaking_distance = f64::INFINITY;
        for w in series.windows(2) {
            let slope = (w[1].1 - w[0].1) / (w[1].0 - w[0].0);
            if slope <= 0.0 {
                continue;
            }
            for d in [w[0].1, w[1].1] {
                let c = (g * d).sqrt();
                let lambda = 3.0 * c - 2.0 * c0;
                let dl = 1.5 * g * slope / c;
                if lambda > 0.0 {
                    breaking_distance = breaking_distance.min(lambda * lambda / dl);
                }
            }
        }
        let slowest = series
            .iter()
            .map(|r| 3.0 * (g * r.1).sqrt() - 2.0 * c0)
            .fold(f64::INFINITY, f64::min);
        Ok(Self {
            g,
            c0,
            series: series.to_vec(),
            breaking_distance,
            slowest,
        })
    }

    /// Distance from the boundary at which the first characteristics cross (a bore forms).
    pub fn breaking_distance(&self) -> f64 {
        self.breaking_distance
    }

    /// The imposed depth at time `t` (linear between rows, held outside).
    pub fn boundary_depth(&self, t: f64) -> f64 {
        let s = &self.series;
        if t <= s[0].0 {
            return s[0].1;
        }
        let k = s.partition_point(|r| r.0 < t);
        if k >= s.len() {
            return s[s.len() - 1].1;
        }
        let (a, b) = (s[k - 1], s[k]);
        a.1 + (t - a.0) / (b.0 - a.0) * (b.1 - a.1)
    }

    /// Characteristic speed `3c − 2c0` of the state imposed at time `tau`.
    fn speed(&self, tau: f64) -> f64 {
        3.0 * (self.g * self.boundary_depth(tau)).sqrt() - 2.0 * self.c0
    }

    /// Depth at `x ≥ 0` and time `t`, or `None` beyond the breaking distance or where a
    /// characteristic speed is not positive (the series drains the channel faster than a
    /// simple wave can carry).
    pub fn depth(&self, x: f64, t: f64) -> Option<f64> {
        if x < 0.0 || x >= self.breaking_distance || self.slowest <= 0.0 {
            return None;
        }
        if x == 0.0 {
            return Some(self.boundary_depth(t));
        }
        // the arrival time τ + x/λ(τ) grows with τ before breaking, and is at most t at
        // τ = t − x/λ_min and above t at τ = t: bisect for it = t
        let arrival = |tau: f64| tau + x / self.speed(tau);
        let (mut lo, mut hi) = (t - x / self.slowest, t);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if arrival(mid) < t {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo < 1e-13 * (1.0 + t.abs()) {
                break;
            }
        }
        Some(self.boundary_depth(0.5 * (lo + hi)))
    }

    /// The boundary depth that carries the discharge `q ≥ 0` (m²/s, into the water) in a
    /// simple wave into still water `d0` deep: the root `d ≥ d0` of `2d(√(g d) − √(g d0)) = q`
    /// (a wave driven by an inflow hydrograph is the wave of these depths). The left side
    /// grows and is convex for `d ≥ d0`, so Newton's method from a point right of the root
    /// falls monotonically to it.
    pub fn boundary_depth_for_discharge(g: f64, d0: f64, q: f64) -> f64 {
        let c0 = (g * d0).sqrt();
        let f = |d: f64| 2.0 * d * ((g * d).sqrt() - c0) - q;
        if q <= 0.0 {
            return d0;
        }
        let mut d = d0 + q / c0;
        while f(d) < 0.0 {
            d = d0 + 2.0 * (d - d0);
        }
        for _ in 0..100 {
            let slope = 3.0 * (g * d).sqrt() - 2.0 * c0;
            let step = f(d) / slope;
            d -= step;
            if step <= 1e-15 * d {
                break;
            }
        }
        d
    }

    /// Velocity `u = 2(c − c0)` where [`Self::depth`] is defined.
    pub fn velocity(&self, x: f64, t: f64) -> Option<f64> {
        self.depth(x, t)
            .map(|d| 2.0 * ((self.g * d).sqrt() - self.c0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_discharge_depth_carries_its_discharge() {
        let (g, d0) = (9.81f64, 0.2);
        assert_eq!(SimpleWave::boundary_depth_for_discharge(g, d0, 0.0), d0);
        for q in [1e-6, 0.01, 0.05, 0.5, 5.0] {
            let d = SimpleWave::boundary_depth_for_discharge(g, d0, q);
            let u = 2.0 * ((g * d).sqrt() - (g * d0).sqrt());
            assert!(
                (d * u - q).abs() < 1e-12 * (1.0 + q),
                "q = {q}: d = {d}, d·u = {}",
                d * u
            );
        }
        // small q: linear theory, d − d0 = q/c0
        let d = SimpleWave::boundary_depth_for_discharge(g, d0, 1e-6);
        assert!(((d - d0) * (g * d0).sqrt() / 1e-6 - 1.0).abs() < 1e-4);
    }

    #[test]
    fn a_constant_series_leaves_the_water_still() {
        let w = SimpleWave::new(9.81, 0.5, &[(0.0, 0.5), (10.0, 0.5)]).unwrap();
        assert_eq!(w.depth(3.0, 5.0), Some(0.5));
        assert_eq!(w.velocity(3.0, 5.0), Some(0.0));
        assert_eq!(w.breaking_distance(), f64::INFINITY);
    }

    #[test]
    fn a_small_wave_travels_at_the_still_water_speed() {
        // a 1e-6 m ramp: linear theory, d(x, t) = d_b(t − x/c0)
        let d0: f64 = 0.2;
        let c0 = (9.81f64 * d0).sqrt();
        let series: Vec<(f64, f64)> = (0..=100)
            .map(|k| {
                let t = 0.1 * k as f64;
                (t, d0 + 1e-6 * (0.7 * t).sin().powi(2))
            })
            .collect();
        let w = SimpleWave::new(9.81, d0, &series).unwrap();
        for (x, t) in [(1.0, 5.0), (2.5, 7.3), (4.0, 9.9)] {
            let lin = w.boundary_depth(t - x / c0);
            assert!((w.depth(x, t).unwrap() - lin).abs() < 1e-11, "x {x} t {t}");
        }
    }

    #[test]
    fn the_crest_travels_at_three_c_minus_two_c0_and_keeps_its_height() {
        let d0 = 0.1;
        let series = [(0.0, d0), (1.0, 0.11), (2.0, d0)];
        let w = SimpleWave::new(9.81, d0, &series).unwrap();
        let lambda = 3.0 * (9.81f64 * 0.11).sqrt() - 2.0 * (9.81f64 * d0).sqrt();
        let x = 0.5 * w.breaking_distance();
        let d = w.depth(x, 1.0 + x / lambda).unwrap();
        assert!((d - 0.11).abs() < 1e-9, "{d}");
        assert_eq!(w.depth(1.01 * w.breaking_distance(), 5.0), None);
    }

    #[test]
    fn bad_inputs_are_refused_with_the_value() {
        let e = SimpleWave::new(9.81, -1.0, &[(0.0, 1.0)]).unwrap_err();
        assert!(
            e.to_string().contains("d0") && e.to_string().contains("-1"),
            "{e}"
        );
        let e = SimpleWave::new(9.81, 1.0, &[(1.0, 1.0), (0.5, 1.0)]).unwrap_err();
        assert!(e.to_string().contains("0.5"), "{e}");
        assert!(SimpleWave::new(9.81, 1.0, &[]).is_err());
    }
}
