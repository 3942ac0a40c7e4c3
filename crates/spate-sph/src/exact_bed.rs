//! Beds given by a formula, evaluated exactly at each fluid particle.
//!
//! A scene whose bed is a formula (Thacker's paraboloid, the humps' parabola, a plane slope)
//! still gets bottom particles — they give the initial depth, the dry bed beside a shoreline
//! and the time step's bed scale — but the elevation, slope, curvature and Manning n under a
//! fluid particle can come from the formula itself instead of a Shepard sum over the bottom
//! particles within `2 h_b`. That is exact where the sums carry the kernel's smoothing
//! (Thacker's paraboloid summed reads 2.2–3.0 mm high, and its summed curvature is off by ten
//! times its value), and a fraction of the cost: the sums were a quarter of a Thacker step.
//! SWE-SPHysics always sums; `numerics.exact_bed = false` keeps that. A formula with a kink
//! (a parabola's edges) has no pointwise curvature there, and the scene builder keeps the
//! sums for it unless the scene asks for the formula.

use crate::state::{Matrix, Vector};
use serde::{Deserialize, Serialize};

/// A bed formula (the scene's analytic bed types), in the scene's coordinates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ExactBed {
    /// Flat at `elevation` up to `x = flat_until` along the first axis, then rising with
    /// slope `tan` (the scene's `plane_slope`).
    PlaneSlope {
        /// End of the flat part (m).
        flat_until: f64,
        /// Elevation of the flat part (m).
        elevation: f64,
        /// Rise per metre beyond `flat_until`.
        tan: f64,
        /// Manning coefficient.
        manning: f64,
    },
    /// `b = y0 + h0·s²`, `s = (x − x0)/a` clamped to `[−1, 1]`, along the first axis (the
    /// scene's `parabolic`: a hump or a trough, flat beyond `|x − x0| = a`).
    Parabola {
        /// Vertex position (m).
        x0: f64,
        /// Vertex elevation (m).
        y0: f64,
        /// Half width (m).
        a: f64,
        /// Height change at `|x − x0| = a` (m).
        h0: f64,
        /// Manning coefficient.
        manning: f64,
    },
    /// `b = h0·|x − center|²/a²` (the scene's `paraboloid`, Thacker's basin).
    Paraboloid {
        /// Basin centre, one coordinate per dimension.
        center: Vec<f64>,
        /// Radius at which `b = h0` (m).
        a: f64,
        /// Elevation at radius `a` (m).
        h0: f64,
        /// Manning coefficient.
        manning: f64,
    },
}

/// The bed at one point: elevation, Manning n, gradient and Hessian of the elevation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExactSample<const D: usize> {
    /// Elevation (m).
    pub elevation: f64,
    /// Manning coefficient.
    pub manning: f64,
    /// `∇b`.
    pub gradient: Vector<D>,
    /// `∇∇b` (zero across a kink, where the formula's curvature is concentrated at a line).
    pub hessian: Matrix<D>,
}

impl ExactBed {
    /// The bed at `x`. At a kink (the end of a plane slope's flat part, a parabola's edge)
    /// the gradient and Hessian are the flat side's.
    pub fn sample<const D: usize>(&self, x: &Vector<D>) -> ExactSample<D> {
        let mut gradient = Vector::<D>::zeros();
        let mut hessian = Matrix::<D>::zeros();
        let (elevation, manning) = match self {
            ExactBed::PlaneSlope {
                flat_until,
                elevation,
                tan,
                manning,
            } => {
                let rise = x[0] - flat_until;
                if rise > 0.0 {
                    gradient[0] = *tan;
                    (elevation + rise * tan, *manning)
                } else {
                    (*elevation, *manning)
                }
            }
            ExactBed::Parabola {
                x0,
                y0,
                a,
                h0,
                manning,
            } => {
                let s = (x[0] - x0) / a;
                if s.abs() < 1.0 {
                    gradient[0] = 2.0 * h0 * s / a;
                    hessian[(0, 0)] = 2.0 * h0 / (a * a);
                    (y0 + h0 * s * s, *manning)
                } else {
                    (y0 + h0, *manning)
                }
            }
            ExactBed::Paraboloid {
                center,
                a,
                h0,
                manning,
            } => {
                let k = h0 / (a * a);
                let mut r2 = 0.0;
                for d in 0..D {
                    let off = x[d] - center.get(d).copied().unwrap_or(0.0);
                    r2 += off * off;
                    gradient[d] = 2.0 * k * off;
                    hessian[(d, d)] = 2.0 * k;
                }
                (k * r2, *manning)
            }
        };
        ExactSample {
            elevation,
            manning,
            gradient,
            hessian,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of the elevation (and of the gradient) against the formula's
    /// gradient and Hessian, away from kinks.
    fn check_derivatives<const D: usize>(bed: &ExactBed, x: Vector<D>) {
        let s = bed.sample(&x);
        let e = 1e-4;
        for d in 0..D {
            let mut up = x;
            let mut down = x;
            up[d] += e;
            down[d] -= e;
            let (su, sd) = (bed.sample(&up), bed.sample(&down));
            let fd = (su.elevation - sd.elevation) / (2.0 * e);
            assert!(
                (fd - s.gradient[d]).abs() < 1e-6,
                "{bed:?} at {x:?}: slope {d} {} against {fd}",
                s.gradient[d]
            );
            for c in 0..D {
                let fd2 = (su.gradient[c] - sd.gradient[c]) / (2.0 * e);
                assert!(
                    (fd2 - s.hessian[(c, d)]).abs() < 1e-6,
                    "{bed:?} at {x:?}: curvature ({c},{d}) {} against {fd2}",
                    s.hessian[(c, d)]
                );
            }
        }
    }

    #[test]
    fn gradients_and_hessians_are_the_formulas_derivatives() {
        let hump = ExactBed::Parabola {
            x0: 5.0,
            y0: 0.2,
            a: 2.0,
            h0: -0.2,
            manning: 0.0,
        };
        for x in [3.5, 4.2, 5.0, 6.9] {
            check_derivatives::<1>(&hump, Vector::<1>::new(x));
            check_derivatives::<2>(&hump, Vector::<2>::new(x, 0.3));
        }
        let basin = ExactBed::Paraboloid {
            center: vec![5000.0, 5000.0],
            a: 3000.0,
            h0: 10.0,
            manning: 0.0,
        };
        for (x, y) in [(5000.0, 5000.0), (6200.0, 3100.0), (100.0, 9000.0)] {
            check_derivatives::<2>(&basin, Vector::<2>::new(x, y));
        }
        let slope = ExactBed::PlaneSlope {
            flat_until: 10.0,
            elevation: -1.0,
            tan: 0.05,
            manning: 0.02,
        };
        for x in [2.0, 25.0] {
            check_derivatives::<1>(&slope, Vector::<1>::new(x));
        }
    }

    #[test]
    fn values_match_the_scene_formulas_and_are_continuous_at_the_kinks() {
        let hump = ExactBed::Parabola {
            x0: 5.0,
            y0: 0.2,
            a: 2.0,
            h0: -0.2,
            manning: 0.01,
        };
        let at = |x: f64| hump.sample(&Vector::<1>::new(x));
        assert!((at(5.0).elevation - 0.2).abs() < 1e-15, "the vertex");
        assert!((at(6.0).elevation - 0.15).abs() < 1e-15, "0.2 − 0.2·(1/2)²");
        assert_eq!(at(9.0).elevation, 0.0, "flat beyond the edge");
        assert_eq!(at(9.0).gradient[0], 0.0);
        assert!((at(7.0 - 1e-12).elevation - at(7.0 + 1e-12).elevation).abs() < 1e-12);
        assert_eq!(at(6.0).manning, 0.01);

        let basin = ExactBed::Paraboloid {
            center: vec![5000.0, 5000.0],
            a: 3000.0,
            h0: 10.0,
            manning: 0.0,
        };
        let b = basin.sample(&Vector::<2>::new(8000.0, 5000.0));
        assert!((b.elevation - 10.0).abs() < 1e-12, "h0 at radius a");
        assert!((b.gradient[0] - 2.0 * 10.0 / 3000.0).abs() < 1e-15);
        assert_eq!(b.gradient[1], 0.0);

        let slope = ExactBed::PlaneSlope {
            flat_until: 10.0,
            elevation: -1.0,
            tan: 0.05,
            manning: 0.0,
        };
        let s = |x: f64| slope.sample(&Vector::<1>::new(x)).elevation;
        assert_eq!(s(3.0), -1.0);
        assert!((s(30.0) - 0.0).abs() < 1e-15, "−1 + 20·0.05");
    }
}
