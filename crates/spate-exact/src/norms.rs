//! Error norms of sampled depths (or any scalar) against an exact solution.
//!
//! Given `N` sample pairs `(d_i, e_i)` — computed value and exact value at the same point —
//! [`ErrorNorms`] holds (these are the definitions quoted in notes):
//!
//! | field | definition |
//! |---|---|
//! | `n` | `N` |
//! | `l1` | mean absolute error `(1/N) Σ |d_i − e_i|` (same unit as `d`) |
//! | `l2` | root-mean-square error `√((1/N) Σ (d_i − e_i)²)` |
//! | `linf` | `max |d_i − e_i|` |
//! | `rel_l1` | relative L1 `Σ |d_i − e_i| / Σ |e_i|` |
//! | `rel_l2` | relative L2 `√(Σ (d_i − e_i)² / Σ e_i²)` |
//! | `bias` | mean signed error `(1/N) Σ (d_i − e_i)` |
//!
//! [`velocity_errors_2d`] uses the same definitions with the Euclidean vector error.
//!
//! The sums are unweighted (every sample counts once, whatever area it represents); for
//! particle data sample at particle positions or on a regular grid. With `N = 0` every norm is
//! NaN (so an empty comparison can never pass a `< tol` check). If the exact values are all 0
//! the relative norms are 0 when the errors are 0 and +∞ otherwise.

use crate::{Exact1D, Exact2D};

/// Error norms of a set of samples; see the [module documentation](self) for the exact
/// definitions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorNorms {
    /// Number of samples `N`.
    pub n: usize,
    /// Mean absolute error `(1/N) Σ |d − e|`.
    pub l1: f64,
    /// Root-mean-square error `√((1/N) Σ (d − e)²)`.
    pub l2: f64,
    /// Maximum absolute error.
    pub linf: f64,
    /// Relative L1 error `Σ |d − e| / Σ |e|`.
    pub rel_l1: f64,
    /// Relative L2 error `√(Σ (d − e)² / Σ e²)`.
    pub rel_l2: f64,
    /// Mean signed error `(1/N) Σ (d − e)` (positive = computed too large).
    pub bias: f64,
}

impl ErrorNorms {
    /// Norms of `(computed, exact)` pairs.
    pub fn from_pairs<I: IntoIterator<Item = (f64, f64)>>(pairs: I) -> Self {
        let (mut n, mut s1, mut s2, mut sinf, mut e1, mut e2, mut sb) =
            (0usize, 0.0, 0.0, 0.0f64, 0.0, 0.0, 0.0);
        for (d, e) in pairs {
            let err = d - e;
            n += 1;
            s1 += err.abs();
            s2 += err * err;
            sinf = sinf.max(err.abs());
            e1 += e.abs();
            e2 += e * e;
            sb += err;
        }
        if n == 0 {
            return ErrorNorms {
                n,
                l1: f64::NAN,
                l2: f64::NAN,
                linf: f64::NAN,
                rel_l1: f64::NAN,
                rel_l2: f64::NAN,
                bias: f64::NAN,
            };
        }
        let ratio = |num: f64, den: f64| {
            if den > 0.0 {
                num / den
            } else if num == 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        };
        let nf = n as f64;
        ErrorNorms {
            n,
            l1: s1 / nf,
            l2: (s2 / nf).sqrt(),
            linf: sinf,
            rel_l1: ratio(s1, e1),
            rel_l2: ratio(s2, e2).sqrt(),
            bias: sb / nf,
        }
    }
}

/// Depth error norms of 1-D samples `(x_i, d_i)` at time `t` against `exact.depth(x_i, t)`.
pub fn depth_errors_1d<S: Exact1D + ?Sized>(
    exact: &S,
    t: f64,
    samples: &[(f64, f64)],
) -> ErrorNorms {
    ErrorNorms::from_pairs(samples.iter().map(|&(x, d)| (d, exact.depth(x, t))))
}

/// Velocity error norms of 1-D samples `(x_i, u_i)` at time `t` against `exact.velocity(x_i, t)`.
pub fn velocity_errors_1d<S: Exact1D + ?Sized>(
    exact: &S,
    t: f64,
    samples: &[(f64, f64)],
) -> ErrorNorms {
    ErrorNorms::from_pairs(samples.iter().map(|&(x, u)| (u, exact.velocity(x, t))))
}

/// Depth error norms of 2-D samples `([x_i, y_i], d_i)` at time `t` against
/// `exact.depth(x_i, y_i, t)`.
pub fn depth_errors_2d<S: Exact2D + ?Sized>(
    exact: &S,
    t: f64,
    samples: &[([f64; 2], f64)],
) -> ErrorNorms {
    ErrorNorms::from_pairs(samples.iter().map(|&([x, y], d)| (d, exact.depth(x, y, t))))
}

/// Velocity error norms of 2-D samples `([x_i, y_i], [u_i, v_i])` at time `t`, using the
/// Euclidean error `e_i = |v_i − v_e(x_i, y_i, t)|` and the exact speed `s_i = |v_e|`:
/// `l1 = (1/N) Σ e_i`, `l2 = √((1/N) Σ e_i²)`, `linf = max e_i`, `rel_l1 = Σ e_i / Σ s_i`,
/// `rel_l2 = √(Σ e_i² / Σ s_i²)`, `bias = (1/N) Σ (|v_i| − s_i)` (speed bias).
pub fn velocity_errors_2d<S: Exact2D + ?Sized>(
    exact: &S,
    t: f64,
    samples: &[([f64; 2], [f64; 2])],
) -> ErrorNorms {
    let n = samples.len();
    if n == 0 {
        return ErrorNorms::from_pairs(std::iter::empty());
    }
    let (mut s1, mut s2, mut sinf, mut e1, mut e2, mut sb) = (0.0, 0.0, 0.0f64, 0.0, 0.0, 0.0);
    for &([x, y], [u, v]) in samples {
        let [ue, ve] = exact.velocity(x, y, t);
        let err = ((u - ue).powi(2) + (v - ve).powi(2)).sqrt();
        let speed = (ue * ue + ve * ve).sqrt();
        s1 += err;
        s2 += err * err;
        sinf = sinf.max(err);
        e1 += speed;
        e2 += speed * speed;
        sb += (u * u + v * v).sqrt() - speed;
    }
    let nf = n as f64;
    let ratio = |num: f64, den: f64| {
        if den > 0.0 {
            num / den
        } else if num == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    };
    ErrorNorms {
        n,
        l1: s1 / nf,
        l2: (s2 / nf).sqrt(),
        linf: sinf,
        rel_l1: ratio(s1, e1),
        rel_l2: ratio(s2, e2).sqrt(),
        bias: sb / nf,
    }
}

/// First time a sampled series `(t, value)` rises through `level`: the first pair of
/// consecutive samples with `value < level` then `value ≥ level`, interpolated linearly
/// between them; `None` if it never does. The arrival of a wave at a gauge, compared between
/// a run and a measurement at the same level (e.g. half the measured peak), does not depend
/// on how flat the crest is, as the time of the highest sample does.
pub fn rise_time(series: &[(f64, f64)], level: f64) -> Option<f64> {
    series
        .windows(2)
        .find(|w| w[0].1 < level && w[1].1 >= level)
        .map(|w| w[0].0 + (level - w[0].1) / (w[1].1 - w[0].1) * (w[1].0 - w[0].0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dambreak::Ritter;
    use crate::thacker::ThackerPlanar;

    #[test]
    fn norm_definitions() {
        let e = ErrorNorms::from_pairs([(1.0, 2.0), (3.0, 2.0), (2.0, 2.0), (6.0, 2.0)]);
        assert_eq!(e.n, 4);
        assert!((e.l1 - 6.0 / 4.0).abs() < 1e-15);
        assert!((e.l2 - (18.0f64 / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!(e.linf, 4.0);
        assert!((e.rel_l1 - 6.0 / 8.0).abs() < 1e-15);
        assert!((e.rel_l2 - (18.0f64 / 16.0).sqrt()).abs() < 1e-15);
        assert!((e.bias - 4.0 / 4.0).abs() < 1e-15);
        let empty = ErrorNorms::from_pairs(std::iter::empty());
        assert!(empty.l1.is_nan() && empty.rel_l1.is_nan());
        let zero = ErrorNorms::from_pairs([(0.0, 0.0)]);
        assert_eq!(zero.rel_l1, 0.0);
        assert_eq!(ErrorNorms::from_pairs([(1.0, 0.0)]).rel_l1, f64::INFINITY);
    }

    #[test]
    fn samplers_against_solutions() {
        let r = Ritter::new(9.81, 10.0, 0.0).unwrap();
        let samples: Vec<(f64, f64)> = (0..100)
            .map(|i| i as f64 - 50.0)
            .map(|x| (x, r.depth(x, 3.0)))
            .collect();
        let e = depth_errors_1d(&r, 3.0, &samples);
        assert_eq!((e.l1, e.rel_l1), (0.0, 0.0));
        let shifted: Vec<(f64, f64)> = samples.iter().map(|&(x, d)| (x, d * 1.01)).collect();
        let e = depth_errors_1d(&r, 3.0, &shifted);
        assert!((e.rel_l1 - 0.01).abs() < 1e-12);
        let ev = velocity_errors_1d(&r, 3.0, &[(10.0, r.velocity(10.0, 3.0))]);
        assert_eq!(ev.linf, 0.0);
        let th = ThackerPlanar::seed_case(9.81).unwrap();
        let s2 = [
            ([5000.0, 5000.0], 7.5 * 1.1),
            ([6000.0, 5000.0], th.depth_at(6000.0, 5000.0, 0.0)),
        ];
        let e2 = depth_errors_2d(&th, 0.0, &s2);
        assert!((e2.linf - 0.75).abs() < 1e-12);
        let v = th.uniform_velocity(0.0);
        let ev2 = velocity_errors_2d(&th, 0.0, &[([5000.0, 5000.0], [v[0] + 3.0, v[1] + 4.0])]);
        assert!((ev2.l1 - 5.0).abs() < 1e-12);
    }

    #[test]
    fn rise_time_interpolates_the_first_upward_crossing() {
        let s = [(0.0, 0.0), (1.0, 2.0), (2.0, 0.0), (3.0, 4.0)];
        assert_eq!(rise_time(&s, 1.0), Some(0.5));
        // a level first reached on the second rise
        assert_eq!(rise_time(&s, 3.0), Some(2.75));
        assert_eq!(rise_time(&s, 5.0), None);
        // a series already above the level does not "rise" through it
        assert_eq!(rise_time(&[(0.0, 2.0), (1.0, 3.0)], 1.0), None);
    }
}
