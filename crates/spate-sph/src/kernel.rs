//! Cubic B-spline kernel with support `2h`, normalised in 1-D and 2-D (SCHEME.md §2).

use std::f64::consts::PI;

/// Normalisation `σ_D` of the cubic spline for dimension `D`, without the `1/h^D` factor.
///
/// 1-D: `2/3`; 2-D: `10/(7π)`. Both integrate to one (checked in the tests).
#[inline(always)]
pub const fn sigma<const D: usize>() -> f64 {
    match D {
        1 => 2.0 / 3.0,
        2 => 10.0 / (7.0 * PI),
        _ => panic!("Spate supports D = 1 and D = 2 only"),
    }
}

/// `h^D`, computed without `powi` so the compiler sees one multiplication in 2-D.
#[inline(always)]
pub fn h_pow<const D: usize>(h: f64) -> f64 {
    if D == 1 {
        h
    } else {
        h * h
    }
}

/// Kernel value `W(r, h)`; zero for `r ≥ 2h`.
#[inline(always)]
pub fn w<const D: usize>(r: f64, h: f64) -> f64 {
    w_scaled(r / h, sigma::<D>() / h_pow::<D>(h))
}

/// Kernel value from `q = r/h` and the scale `s = σ_D/h^D`: the same operations as [`w`],
/// for sweeps that keep `s` per particle (the bed's bottom particles).
#[inline(always)]
pub fn w_scaled(q: f64, s: f64) -> f64 {
    if q < 1.0 {
        s * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
    } else if q < 2.0 {
        let t = 2.0 - q;
        s * 0.25 * t * t * t
    } else {
        0.0
    }
}

/// Radial derivative `∂W/∂r (r, h)` (non-positive); zero for `r ≥ 2h`.
#[inline(always)]
pub fn dw_dr<const D: usize>(r: f64, h: f64) -> f64 {
    dw_dr_scaled(r / h, sigma::<D>() / (h_pow::<D>(h) * h))
}

/// Radial derivative from `q = r/h` and the scale `s = σ_D/(h^D h)`: the same operations as
/// [`dw_dr`], for sweeps that keep `s` per particle.
#[inline(always)]
pub fn dw_dr_scaled(q: f64, s: f64) -> f64 {
    if q < 1.0 {
        s * (-3.0 * q + 2.25 * q * q)
    } else if q < 2.0 {
        let t = 2.0 - q;
        -s * 0.75 * t * t
    } else {
        0.0
    }
}

/// `∂W/∂h (r, h) = −(D·W + r·∂W/∂r)/h`, the derivative the grad-h (Ω) factor is built on.
#[inline(always)]
pub fn dw_dh<const D: usize>(r: f64, h: f64) -> f64 {
    -((D as f64) * w::<D>(r, h) + r * dw_dr::<D>(r, h)) / h
}

/// Self contribution `W(0, h)`.
#[inline(always)]
pub fn w0<const D: usize>(h: f64) -> f64 {
    sigma::<D>() / h_pow::<D>(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn integral<const D: usize>(h: f64) -> f64 {
        let n = 4000;
        let dr = 2.0 * h / n as f64;
        (0..n)
            .map(|k| {
                let r = (k as f64 + 0.5) * dr;
                let shell = if D == 1 { 2.0 } else { 2.0 * PI * r };
                w::<D>(r, h) * shell * dr
            })
            .sum()
    }

    #[test]
    fn kernel_integrates_to_one() {
        assert!((integral::<1>(0.7) - 1.0).abs() < 1e-6);
        assert!((integral::<2>(1.3) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn derivatives_match_finite_differences() {
        for &(r, h) in &[(0.3, 1.0), (1.4, 1.0), (0.9, 0.5), (0.05, 2.0)] {
            let e = 1e-6;
            let fd_r = (w::<2>(r + e, h) - w::<2>(r - e, h)) / (2.0 * e);
            let fd_h = (w::<2>(r, h + e) - w::<2>(r, h - e)) / (2.0 * e);
            assert!((fd_r - dw_dr::<2>(r, h)).abs() < 1e-6, "dW/dr at {r},{h}");
            assert!((fd_h - dw_dh::<2>(r, h)).abs() < 1e-6, "dW/dh at {r},{h}");
            let fd_h1 = (w::<1>(r, h + e) - w::<1>(r, h - e)) / (2.0 * e);
            assert!((fd_h1 - dw_dh::<1>(r, h)).abs() < 1e-6);
        }
        assert_eq!(w::<2>(2.0, 1.0), 0.0);
        assert_eq!(dw_dr::<1>(2.5, 1.0), 0.0);
        assert!((w0::<2>(1.0) - 10.0 / (7.0 * PI)).abs() < 1e-15);
    }
}

/// Per-particle kernel constants, so pair loops pay no division or power per pair.
#[derive(Clone, Copy, Debug)]
pub struct Scaled {
    /// `1/h`.
    pub inv_h: f64,
    /// `σ_D/h^D` (multiplies the value).
    pub w: f64,
    /// `σ_D/h^(D+1)` (multiplies the radial derivative).
    pub dw: f64,
}

impl Scaled {
    /// Constants for smoothing length `h`.
    #[inline(always)]
    pub fn new<const D: usize>(h: f64) -> Self {
        let inv_h = 1.0 / h;
        let w = sigma::<D>() / h_pow::<D>(h);
        Scaled {
            inv_h,
            w,
            dw: w * inv_h,
        }
    }

    /// `W(r, h)`, the same bits as [`w`] up to the reassociation of the constant.
    #[inline(always)]
    pub fn value(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q < 1.0 {
            self.w * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            self.w * 0.25 * t * t * t
        } else {
            0.0
        }
    }

    /// `∂W/∂r (r, h)`.
    #[inline(always)]
    pub fn slope(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q < 1.0 {
            self.dw * (-3.0 * q + 2.25 * q * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            -self.dw * 0.75 * t * t
        } else {
            0.0
        }
    }
}
