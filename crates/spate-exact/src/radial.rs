//! Radial (cylindrical) dam break: a fine, second-order 1-D finite-volume reference solution.
//!
//! ## Problem
//! A cylindrical column of water of radius `R0` and depth `h_in` at rest, surrounded by still
//! water of depth `h_out ≥ 0` (`0` = dry bed), flat frictionless bed. By symmetry the 2-D SWE
//! reduce to 1-D in `r`:
//! `h_t + (hu)_r = −hu/r`, `(hu)_t + (hu² + g h²/2)_r = −hu²/r`.
//! There is no closed form, so this module computes a high-accuracy numerical reference.
//!
//! ## Scheme
//! * **Conservative r-weighted form.** Multiplying by `r`:
//!   `(r h)_t + (r hu)_r = 0`, `(r hu)_t + (r (hu² + g h²/2))_r = g h²/2`.
//!   Uniform cells `[r_{i−½}, r_{i+½}]`, `r_{i±½} = (i + ½ ± ½) Δr`, `Δr = r_max/N`, with
//!   "volumes" `V_i = (r_{i+½}² − r_{i−½}²)/2`. The unknowns are the r-weighted (i.e. area)
//!   cell averages, updated by
//!   `V_i dU_i/dt = −(r_{i+½} F_{i+½} − r_{i−½} F_{i−½}) + (0, S_i)`.
//!   Mass `2π Σ V_i h_i` therefore changes only by the flux through `r_max` (the axis face has
//!   `r = 0`): it is conserved to round-off.
//! * **Geometric source, well balanced.** `S_i = (g/2) ∫ h(r)² dr` over the cell, integrated
//!   exactly for the linear reconstruction: `S_i = (g/2) Δr (h_−² + h_− h_+ + h_+²)/3`. For water
//!   at rest (`h` constant) the HLL face fluxes are exactly `(0, g h²/2)` and
//!   `(r_{i+½} − r_{i−½}) g h²/2 = S_i`, so still water stays still to round-off.
//! * **MUSCL reconstruction** of `h` and `u` linear about the cell's area centroid
//!   `r_c = (2/3)(r_{i+½}³ − r_{i−½}³)/(r_{i+½}² − r_{i−½}²)` (so the r-weighted mean of the
//!   reconstruction equals the cell average exactly), slopes from neighbouring centroids with a
//!   [`Limiter`], then clipped so that face values stay within the neighbouring averages
//!   (keeps `h ≥ 0` at faces). Axis: mirror ghost (`h` even, `u` odd). Outer boundary
//!   `r_max`: transmissive (zero gradient) — choose `r_max` beyond the reach of the waves.
//! * **HLL flux** with Einfeldt (HLLE) wave speeds `min(u_L − c_L, ũ − c̃)`,
//!   `max(u_R + c_R, ũ + c̃)` (Roe averages) and the dry-front speeds `u_L + 2c_L` /
//!   `u_R − 2c_R` when one side is dry. (In 1-D without tracers HLLC reduces to HLL.)
//! * **Time stepping**: SSP-RK2 (Heun), `Δt = cfl · min_i L_i/s_i` where `s_i` is the largest
//!   HLL wave speed at the cell's faces and `L_i` the positivity length of the MUSCL–HLL
//!   update in r-weighted form (`≈ Δr/2` away from the axis, `Δr/3` in the first cell); the
//!   default `cfl = 0.9` is a Courant number ≈ 0.45. Output times are hit exactly.
//! * **Dry states**: cells with `h < h_dry` have their discharge set to 0 and velocity 0; a
//!   negative depth (not expected under the CFL bound) would be clipped to 0 and the added
//!   mass reported in [`RadialSolution::clipped_mass`].
//!
//! ## Accuracy (measured; `g = 9.81`, `h_in = 10 m`, defaults: MC limiter, `cfl = 0.9`)
//! Second order in smooth regions, first order in L1 overall because of the shock, the
//! rarefaction kinks and the dry front, as for every shock-capturing scheme.
//! "rel L1" is [`RadialProfile::rel_l1_difference`]: `Σ|h_N − H_2N| / Σ|H_2N|` over all cells
//! of `[0, r_max]`, the `2N` solution restricted conservatively to the `N` grid.
//!
//! | case | times (s) | rel L1, N = 2000 vs 4000 | rel L1, N = 4000 vs 8000 |
//! |---|---|---|---|
//! | R0 = 1000, r_max = 2000, h_out = 1 | 5, 15, 30 | 1.5e-4, 1.6e-4, 1.6e-4 | 7.0e-5, 7.7e-5, 7.4e-5 |
//! | R0 = 1000, r_max = 2000, h_out = 0 | 5, 15, 30 | 1.3e-4, 1.2e-4, 1.2e-4 | 6.4e-5, 6.1e-5, 6.0e-5 |
//! | R0 = 100, r_max = 800, h_out = 1 | 10, 20, 30 | 6.9e-4, 3.8e-4, 6.6e-4 | 3.2e-4, 2.0e-4, 4.2e-4 |
//! | R0 = 100, r_max = 800, h_out = 0 | 10, 20, 30 | 1.1e-3, 4.3e-4, 5.4e-4 | 5.1e-4, 2.1e-4, 2.7e-4 |
//!
//! With first-order convergence the error of the `N = 8000` solution is about the 4000/8000
//! difference (Richardson), i.e. ≲ 1e-4 (large column) and ≲ 5e-4 (small column, after the
//! axis reflection). Mass drift (including outflow) is ≤ 1e-13 relative in every test; no depth
//! was ever clipped. Planar mode vs the exact Stoker/Ritter solutions (Δx = 1 / 0.5 m,
//! t = 10 s, window ±250 m): rel L1 1.3e-3 / 7.0e-4 (wet), 1.1e-3 / 5.6e-4 (dry).
//!
//! Cost: `N = 8000`, `r_max = 2000 m`, 30 s of a 10 m column ≈ 4000–5200 steps, ≈ 2 s on one
//! core in release; cost grows like `N² t`.
//!
//! Known limitation: like most finite-volume schemes the thin dry front lags the exact
//! `2√(g h_in)` front: in planar mode at Δx = 0.25 m and t = 10 s the `h = 1 cm` contour is
//! 1.6 m behind the exact one (3.9 m at Δx = 0.5 m, 9.2 m at Δx = 1 m: first order). Compare
//! front positions only with a resolution study, or with the analytic Ritter front.

use crate::error::{non_negative, positive, ExactError};
use crate::{Exact1D, Exact2D};
use std::f64::consts::PI;

/// Slope limiter of the MUSCL reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limiter {
    /// Zero slopes: the first-order Godunov–HLL scheme (for comparisons only).
    FirstOrder,
    /// `minmod(Δ−, Δ+)`: most diffusive TVD limiter.
    Minmod,
    /// Monotonised central `minmod(2Δ−, (Δ− + Δ+)/2, 2Δ+)` (van Leer's MC): sharp, TVD; default.
    MonotonizedCentral,
}

/// Geometry of the 1-D computation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Geometry {
    /// Axisymmetric (cylindrical) dam break in `r` — the purpose of this module.
    Cylindrical,
    /// The same scheme on the planar 1-D problem `x ∈ [0, r_max]` (reflecting wall at 0, dam
    /// at `x = R0`): face weights 1, no geometric source. Until waves reach the wall or
    /// `r_max` this is exactly Stoker / Ritter, which verifies the numerics independently of
    /// the geometry terms.
    Planar,
}

/// Configuration of the radial dam-break reference computation.
///
/// Build with [`RadialDamBreak::new`] (which validates and sets defaults), adjust the public
/// numerical fields if needed, then call [`RadialDamBreak::solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct RadialDamBreak {
    /// Gravity (m/s²).
    pub g: f64,
    /// Initial column radius `R0` (m).
    pub r0: f64,
    /// Depth inside the column (m), `> 0`.
    pub h_in: f64,
    /// Depth outside the column (m), `≥ 0` (0 = dry bed).
    pub h_out: f64,
    /// Outer end of the computational domain (m), `> R0`.
    pub r_max: f64,
    /// Number of cells `N` on `[0, r_max]`.
    pub cells: usize,
    /// Geometry (default [`Geometry::Cylindrical`]).
    pub geometry: Geometry,
    /// Fraction of the positivity time-step bound (default 0.9, must be in (0, 1]).
    pub cfl: f64,
    /// Slope limiter (default [`Limiter::MonotonizedCentral`]).
    pub limiter: Limiter,
    /// Depth below which a cell is treated as dry (default `1e-10 · max(h_in, h_out)`).
    pub h_dry: f64,
    /// Safety limit on the number of time steps (default 10⁸).
    pub max_steps: u64,
}

/// Depth and radial-velocity profile at one time.
///
/// `r[i]` is the midpoint of cell `i`, `h[i]` its area-weighted average depth and `u[i]` the
/// velocity `(hu)_i/h_i` (0 where `h < h_dry`).
#[derive(Debug, Clone, PartialEq)]
pub struct RadialProfile {
    /// Time of the profile (s).
    pub t: f64,
    /// Geometry of the computation that produced it.
    pub geometry: Geometry,
    /// Cell midpoints (m).
    pub r: Vec<f64>,
    /// Cell-average depths (m).
    pub h: Vec<f64>,
    /// Cell radial velocities (m/s).
    pub u: Vec<f64>,
    /// Volume in the domain, `2π Σ V_i h_i` (m³; for [`Geometry::Planar`] `Σ Δx h_i`, m²).
    pub volume: f64,
    /// Cumulative volume that left through `r_max` up to `t` (same unit as `volume`).
    pub outflow: f64,
}

/// Result of [`RadialDamBreak::solve`]: profiles at the requested times, plus diagnostics.
///
/// Implements [`Exact2D`] (axisymmetric about `centre`) and [`Exact1D`] (with `x` = `r`); see
/// [`RadialSolution::sample`] for how times between stored profiles are treated.
#[derive(Debug, Clone, PartialEq)]
pub struct RadialSolution {
    /// Centre of the column in the 2-D plane, used by the [`Exact2D`] impl (default origin).
    pub centre: [f64; 2],
    /// Profiles at the requested times, in increasing time order.
    pub profiles: Vec<RadialProfile>,
    /// Initial volume `π R0² h_in + π (r_max² − R0²) h_out` (exact cell averages; planar:
    /// `R0 h_in + (r_max − R0) h_out`).
    pub initial_volume: f64,
    /// Volume added by clipping negative depths (0 in all tested runs).
    pub clipped_mass: f64,
    /// Number of time steps taken.
    pub steps: u64,
}

/// Precomputed geometry of the uniform radial grid.
struct Grid {
    dr: f64,
    /// Face radii, `n + 1`.
    rf: Vec<f64>,
    /// Face weights (`r` or 1), `n + 1`.
    wf: Vec<f64>,
    /// Geometric source factor (1 cylindrical, 0 planar).
    src: f64,
    /// Weighted cell sizes `V_i = ∫ w dr`.
    vol: Vec<f64>,
    /// Centroids.
    rc: Vec<f64>,
    /// Positivity lengths `L_i`.
    len: Vec<f64>,
}

impl Grid {
    fn new(r_max: f64, n: usize, geometry: Geometry) -> Self {
        let dr = r_max / n as f64;
        let rf: Vec<f64> = (0..=n).map(|i| i as f64 * dr).collect();
        if geometry == Geometry::Planar {
            return Grid {
                dr,
                wf: vec![1.0; n + 1],
                src: 0.0,
                vol: (0..n).map(|i| rf[i + 1] - rf[i]).collect(),
                rc: (0..n).map(|i| 0.5 * (rf[i] + rf[i + 1])).collect(),
                len: (0..n).map(|i| 0.5 * (rf[i + 1] - rf[i])).collect(),
                rf,
            };
        }
        let mut vol = Vec::with_capacity(n);
        let mut rc = Vec::with_capacity(n);
        let mut len = Vec::with_capacity(n);
        for i in 0..n {
            let (a, b) = (rf[i], rf[i + 1]);
            let v = 0.5 * (b * b - a * a);
            vol.push(v);
            rc.push((2.0 / 3.0) * (b * b * b - a * a * a) / (b * b - a * a));
            // Weights of the face values in the r-weighted mean of a linear profile:
            // V h̄ = Δr/6 [(a + 2m) h− + (b + 2m) h+], m the midpoint. Positivity of the
            // MUSCL–HLL update split into two half-cell first-order updates needs
            // Δt s ≤ (Δr (b + 2m)/6)/b and Δt s ≤ (Δr (a + 2m)/6)/m.
            let m = 0.5 * (a + b);
            let wr = (b - a) * (b + 2.0 * m) / 6.0 / b;
            let wl = (b - a) * (a + 2.0 * m) / 6.0 / m;
            len.push(wr.min(wl));
        }
        Grid {
            dr,
            wf: rf.clone(),
            rf,
            src: 1.0,
            vol,
            rc,
            len,
        }
    }
}

/// Scratch buffers for one right-hand-side evaluation.
struct Work {
    u: Vec<f64>,
    hm: Vec<f64>,
    hp: Vec<f64>,
    um: Vec<f64>,
    up: Vec<f64>,
    /// Face fluxes (mass, momentum), `n + 1` (index 0 = axis, unused).
    fh: Vec<f64>,
    fq: Vec<f64>,
    /// Max wave speed at each face.
    sf: Vec<f64>,
}

impl Work {
    fn new(n: usize) -> Self {
        Work {
            u: vec![0.0; n],
            hm: vec![0.0; n],
            hp: vec![0.0; n],
            um: vec![0.0; n],
            up: vec![0.0; n],
            fh: vec![0.0; n + 1],
            fq: vec![0.0; n + 1],
            sf: vec![0.0; n + 1],
        }
    }
}

fn minmod2(a: f64, b: f64) -> f64 {
    if a * b <= 0.0 {
        0.0
    } else if a > 0.0 {
        a.min(b)
    } else {
        a.max(b)
    }
}

fn minmod3(a: f64, b: f64, c: f64) -> f64 {
    minmod2(a, minmod2(b, c))
}

/// HLL flux with Einfeldt / dry-front wave speeds. Returns (F_h, F_hu, max |s|).
fn hll(g: f64, h_dry: f64, hl: f64, ul: f64, hr: f64, ur: f64) -> (f64, f64, f64) {
    let l_wet = hl > h_dry;
    let r_wet = hr > h_dry;
    if !l_wet && !r_wet {
        return (0.0, 0.0, 0.0);
    }
    let (hl, ul) = if l_wet { (hl, ul) } else { (0.0, 0.0) };
    let (hr, ur) = if r_wet { (hr, ur) } else { (0.0, 0.0) };
    let cl = (g * hl).sqrt();
    let cr = (g * hr).sqrt();
    let (sl, sr) = if !r_wet {
        (ul - cl, ul + 2.0 * cl)
    } else if !l_wet {
        (ur - 2.0 * cr, ur + cr)
    } else {
        let (sql, sqr) = (hl.sqrt(), hr.sqrt());
        let ut = (sql * ul + sqr * ur) / (sql + sqr);
        let ct = (0.5 * g * (hl + hr)).sqrt();
        ((ul - cl).min(ut - ct), (ur + cr).max(ut + ct))
    };
    let (ql, qr) = (hl * ul, hr * ur);
    let (fl_h, fl_q) = (ql, ql * ul + 0.5 * g * hl * hl);
    let (fr_h, fr_q) = (qr, qr * ur + 0.5 * g * hr * hr);
    let smax = sl.abs().max(sr.abs());
    if sl >= 0.0 {
        (fl_h, fl_q, smax)
    } else if sr <= 0.0 {
        (fr_h, fr_q, smax)
    } else {
        let inv = 1.0 / (sr - sl);
        (
            (sr * fl_h - sl * fr_h + sl * sr * (hr - hl)) * inv,
            (sr * fl_q - sl * fr_q + sl * sr * (qr - ql)) * inv,
            smax,
        )
    }
}

impl RadialDamBreak {
    /// Validated configuration with default numerics (`cfl = 0.9`, MC limiter,
    /// `h_dry = 1e-10·max(h_in, h_out)`).
    ///
    /// Errors unless `g, r0, h_in > 0`, `h_out ≥ 0`, `r_max > r0` and `cells ≥ 8`.
    pub fn new(
        g: f64,
        r0: f64,
        h_in: f64,
        h_out: f64,
        r_max: f64,
        cells: usize,
    ) -> Result<Self, ExactError> {
        positive("g", g)?;
        positive("r0", r0)?;
        positive("h_in", h_in)?;
        non_negative("h_out", h_out)?;
        positive("r_max", r_max)?;
        if r_max <= r0 {
            return Err(ExactError::InvalidParameter {
                name: "r_max",
                value: r_max,
                valid: "greater than r0",
            });
        }
        if cells < 8 {
            return Err(ExactError::InvalidParameter {
                name: "cells",
                value: cells as f64,
                valid: "at least 8",
            });
        }
        Ok(RadialDamBreak {
            g,
            r0,
            h_in,
            h_out,
            r_max,
            cells,
            geometry: Geometry::Cylindrical,
            cfl: 0.9,
            limiter: Limiter::MonotonizedCentral,
            h_dry: 1e-10 * h_in.max(h_out),
            max_steps: 100_000_000,
        })
    }

    /// Exact initial cell averages (the cell containing `R0` gets the area-weighted mix).
    fn initial_state(&self, grid: &Grid) -> Vec<f64> {
        (0..self.cells)
            .map(|i| {
                let (a, b) = (grid.rf[i], grid.rf[i + 1]);
                if b <= self.r0 {
                    self.h_in
                } else if a >= self.r0 {
                    self.h_out
                } else if self.geometry == Geometry::Planar {
                    (self.h_in * (self.r0 - a) + self.h_out * (b - self.r0)) / (b - a)
                } else {
                    let r02 = self.r0 * self.r0;
                    (self.h_in * (r02 - a * a) + self.h_out * (b * b - r02)) / (b * b - a * a)
                }
            })
            .collect()
    }

    /// Evaluates the face fluxes for state `(h, q)` into `w` (reconstruction + HLL).
    fn fluxes(&self, grid: &Grid, h: &[f64], q: &[f64], w: &mut Work) {
        let n = self.cells;
        let (g, h_dry) = (self.g, self.h_dry);
        for i in 0..n {
            w.u[i] = if h[i] > h_dry { q[i] / h[i] } else { 0.0 };
        }
        for i in 0..n {
            // Neighbours (mirror ghost at the axis, zero-gradient ghost at r_max).
            let (hl, ul, rl) = if i == 0 {
                (h[0], -w.u[0], -grid.rc[0])
            } else {
                (h[i - 1], w.u[i - 1], grid.rc[i - 1])
            };
            let (hr, ur, rr) = if i + 1 == n {
                (h[i], w.u[i], grid.rc[i] + grid.dr)
            } else {
                (h[i + 1], w.u[i + 1], grid.rc[i + 1])
            };
            let (dm, dp) = (grid.rc[i] - grid.rf[i], grid.rf[i + 1] - grid.rc[i]);
            let sh = self.slope(h[i], hl, hr, grid.rc[i], rl, rr, dm, dp);
            let su = self.slope(w.u[i], ul, ur, grid.rc[i], rl, rr, dm, dp);
            w.hm[i] = (h[i] - sh * dm).max(0.0);
            w.hp[i] = (h[i] + sh * dp).max(0.0);
            w.um[i] = w.u[i] - su * dm;
            w.up[i] = w.u[i] + su * dp;
        }
        // Axis / wall face against the mirror ghost (its weight is 0 in cylindrical geometry).
        let (fh, fq, s) = hll(g, h_dry, w.hm[0], -w.um[0], w.hm[0], w.um[0]);
        w.fh[0] = fh;
        w.fq[0] = fq;
        w.sf[0] = s.max(w.u[0].abs() + (g * h[0]).sqrt());
        for j in 1..=n {
            let (hl, ul) = (w.hp[j - 1], w.up[j - 1]);
            let (hr, ur) = if j == n { (hl, ul) } else { (w.hm[j], w.um[j]) };
            let (fh, fq, s) = hll(g, h_dry, hl, ul, hr, ur);
            w.fh[j] = fh;
            w.fq[j] = fq;
            w.sf[j] = s;
        }
    }

    /// Limited slope of a variable with value `c` at centroid `rc`, neighbours `l` at `rl` and
    /// `r` at `rr`; then clipped so the face values (distances `dm`, `dp`) stay between the
    /// neighbouring cell values.
    #[allow(clippy::too_many_arguments)]
    fn slope(&self, c: f64, l: f64, r: f64, rc: f64, rl: f64, rr: f64, dm: f64, dp: f64) -> f64 {
        let (dl, dr) = (c - l, r - c);
        let (gl, gr) = (dl / (rc - rl), dr / (rr - rc));
        let s = match self.limiter {
            Limiter::FirstOrder => return 0.0,
            Limiter::Minmod => minmod2(gl, gr),
            Limiter::MonotonizedCentral => minmod3(2.0 * gl, (r - l) / (rr - rl), 2.0 * gr),
        };
        if s == 0.0 {
            return 0.0;
        }
        let cap = (dl.abs() / dm).min(dr.abs() / dp);
        s.signum() * s.abs().min(cap)
    }

    /// Time step for the state whose fluxes are in `w`.
    fn time_step(&self, grid: &Grid, w: &Work) -> f64 {
        let mut dt = f64::INFINITY;
        for i in 0..self.cells {
            let s = w.sf[i].max(w.sf[i + 1]);
            if s > 0.0 {
                dt = dt.min(grid.len[i] / s);
            }
        }
        self.cfl * dt
    }

    /// Forward-Euler update `out = base + dt L(base)` using the fluxes in `w` (which must have
    /// been computed from `base`).
    #[allow(clippy::too_many_arguments)]
    fn euler(
        &self,
        grid: &Grid,
        w: &Work,
        dt: f64,
        base_h: &[f64],
        base_q: &[f64],
        out_h: &mut [f64],
        out_q: &mut [f64],
    ) {
        let g = self.g;
        for i in 0..self.cells {
            let (a, b) = (grid.wf[i], grid.wf[i + 1]);
            let inv_v = 1.0 / grid.vol[i];
            let (hm, hp) = (w.hm[i], w.hp[i]);
            let dr = grid.rf[i + 1] - grid.rf[i];
            let src = grid.src * 0.5 * g * dr * (hm * hm + hm * hp + hp * hp) / 3.0;
            let dh = -(b * w.fh[i + 1] - a * w.fh[i]) * inv_v;
            let dq = (-(b * w.fq[i + 1] - a * w.fq[i]) + src) * inv_v;
            out_h[i] = base_h[i] + dt * dh;
            out_q[i] = base_q[i] + dt * dq;
        }
    }

    /// Applies the dry floor; returns the (area-weighted, per 2π) volume added by clipping.
    fn floor(&self, grid: &Grid, h: &mut [f64], q: &mut [f64]) -> f64 {
        let mut added = 0.0;
        for i in 0..self.cells {
            if h[i] < self.h_dry {
                if h[i] < 0.0 {
                    added -= h[i] * grid.vol[i];
                    h[i] = 0.0;
                }
                q[i] = 0.0;
            }
        }
        added
    }

    /// Runs the computation and returns profiles at `times` (s, non-negative, sorted
    /// non-decreasing; `0` gives the initial condition).
    pub fn solve(&self, times: &[f64]) -> Result<RadialSolution, ExactError> {
        positive("cfl", self.cfl)?;
        if self.cfl > 1.0 {
            return Err(ExactError::InvalidParameter {
                name: "cfl",
                value: self.cfl,
                valid: "in (0, 1]",
            });
        }
        non_negative("h_dry", self.h_dry)?;
        for (k, &t) in times.iter().enumerate() {
            non_negative("times[k]", t)?;
            if k > 0 && t < times[k - 1] {
                return Err(ExactError::InvalidParameter {
                    name: "times",
                    value: t,
                    valid: "sorted in non-decreasing order",
                });
            }
        }
        let n = self.cells;
        let grid = Grid::new(self.r_max, n, self.geometry);
        let mut h = self.initial_state(&grid);
        let mut q = vec![0.0; n];
        let (mut h1, mut q1) = (vec![0.0; n], vec![0.0; n]);
        let (mut h2, mut q2) = (vec![0.0; n], vec![0.0; n]);
        let mut w = Work::new(n);
        // Volume factor: 2π (cylindrical, per-radian sums) or 1 (planar).
        let (two_pi, initial_volume) = match self.geometry {
            Geometry::Cylindrical => (
                2.0 * PI,
                PI * self.r0 * self.r0 * self.h_in
                    + PI * (self.r_max * self.r_max - self.r0 * self.r0) * self.h_out,
            ),
            Geometry::Planar => (
                1.0,
                self.r0 * self.h_in + (self.r_max - self.r0) * self.h_out,
            ),
        };
        let mut clipped = 0.0;
        let mut outflow = 0.0; // per 2π
        let mut t = 0.0;
        let mut steps = 0u64;
        let mut profiles = Vec::with_capacity(times.len());
        for &t_out in times {
            while t < t_out {
                if steps >= self.max_steps {
                    return Err(ExactError::Numerical(format!(
                        "radial dam break: more than {} steps before t = {t_out}",
                        self.max_steps
                    )));
                }
                self.fluxes(&grid, &h, &q, &mut w);
                let mut dt = self.time_step(&grid, &w);
                let last = t + dt >= t_out * (1.0 - 1e-14) || !dt.is_finite();
                if last {
                    dt = t_out - t;
                }
                let out0 = grid.wf[n] * w.fh[n];
                self.euler(&grid, &w, dt, &h, &q, &mut h1, &mut q1);
                clipped += self.floor(&grid, &mut h1, &mut q1);
                self.fluxes(&grid, &h1, &q1, &mut w);
                let out1 = grid.wf[n] * w.fh[n];
                self.euler(&grid, &w, dt, &h1, &q1, &mut h2, &mut q2);
                for i in 0..n {
                    h[i] = 0.5 * (h[i] + h2[i]);
                    q[i] = 0.5 * (q[i] + q2[i]);
                }
                clipped += self.floor(&grid, &mut h, &mut q);
                outflow += 0.5 * dt * (out0 + out1);
                t = if last { t_out } else { t + dt };
                steps += 1;
                if steps % 256 == 0 && !h.iter().chain(q.iter()).all(|v| v.is_finite()) {
                    return Err(ExactError::Numerical(format!(
                        "radial dam break: non-finite state at t = {t}"
                    )));
                }
            }
            if !h.iter().chain(q.iter()).all(|v| v.is_finite()) {
                return Err(ExactError::Numerical(format!(
                    "radial dam break: non-finite state at t = {t}"
                )));
            }
            let volume = two_pi * h.iter().zip(&grid.vol).map(|(a, b)| a * b).sum::<f64>();
            profiles.push(RadialProfile {
                t: t_out,
                geometry: self.geometry,
                r: (0..n).map(|i| (i as f64 + 0.5) * grid.dr).collect(),
                h: h.clone(),
                u: h.iter()
                    .zip(&q)
                    .map(|(&hh, &qq)| if hh > self.h_dry { qq / hh } else { 0.0 })
                    .collect(),
                volume,
                outflow: two_pi * outflow,
            });
        }
        Ok(RadialSolution {
            centre: [0.0, 0.0],
            profiles,
            initial_volume,
            clipped_mass: two_pi * clipped,
            steps,
        })
    }
}

impl RadialProfile {
    /// Depth and velocity at radius `r` by linear interpolation between cell midpoints
    /// (constant extrapolation below the first and beyond the last midpoint).
    pub fn sample(&self, r: f64) -> (f64, f64) {
        let n = self.r.len();
        let dr = self.r[1] - self.r[0];
        let x = r.abs() / dr - 0.5;
        if x <= 0.0 {
            return (self.h[0], self.u[0]);
        }
        let i = x.floor() as usize;
        if i + 1 >= n {
            return (self.h[n - 1], self.u[n - 1]);
        }
        let f = x - i as f64;
        (
            self.h[i] + f * (self.h[i + 1] - self.h[i]),
            self.u[i] + f * (self.u[i + 1] - self.u[i]),
        )
    }

    /// Relative L1 depth difference against a finer profile of the same domain whose cell
    /// count is an integer multiple `k` of this one:
    /// `Σ_i |h_i − H_i| / Σ_i |H_i|`, where `H_i` is the area-weighted (planar: plain) average
    /// of the `k` fine cells covering coarse cell `i` (conservative restriction). Equal cell widths make this
    /// the relative L1 norm `∫ |h − H| dr / ∫ |H| dr` over `[0, r_max]`.
    ///
    /// # Panics
    /// If the cell counts are not an integer multiple of each other.
    pub fn rel_l1_difference(&self, finer: &RadialProfile) -> f64 {
        let (nc, nf) = (self.h.len(), finer.h.len());
        assert!(
            nf % nc == 0,
            "fine cell count {nf} is not a multiple of {nc}"
        );
        let k = nf / nc;
        let dr = finer.r[1] - finer.r[0];
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..nc {
            let (mut vh, mut v) = (0.0, 0.0);
            for j in i * k..(i + 1) * k {
                let (a, b) = (j as f64 * dr, (j + 1) as f64 * dr);
                let vol = match self.geometry {
                    Geometry::Cylindrical => 0.5 * (b * b - a * a),
                    Geometry::Planar => b - a,
                };
                vh += vol * finer.h[j];
                v += vol;
            }
            let hf = vh / v;
            num += (self.h[i] - hf).abs();
            den += hf.abs();
        }
        num / den
    }
}

impl RadialSolution {
    /// Depth and radial velocity at radius `r` and time `t`.
    ///
    /// If `t` matches a stored profile time (to `1e-9·max(1, |t|)`) that profile is sampled;
    /// otherwise the two bracketing profiles are sampled and linearly interpolated in time
    /// (clamped to the first / last profile outside the stored range). Interpolation in time is
    /// only a convenience: request the times you compare at.
    ///
    /// # Panics
    /// If the solution holds no profile.
    pub fn sample(&self, r: f64, t: f64) -> (f64, f64) {
        let p = &self.profiles;
        assert!(!p.is_empty(), "RadialSolution has no profiles");
        let tol = 1e-9 * t.abs().max(1.0);
        if let Some(k) = p.iter().position(|pr| (pr.t - t).abs() <= tol) {
            return p[k].sample(r);
        }
        if t <= p[0].t {
            return p[0].sample(r);
        }
        if t >= p[p.len() - 1].t {
            return p[p.len() - 1].sample(r);
        }
        let k = p.iter().position(|pr| pr.t > t).unwrap_or(p.len() - 1);
        let (a, b) = (&p[k - 1], &p[k]);
        let f = (t - a.t) / (b.t - a.t);
        let (ha, ua) = a.sample(r);
        let (hb, ub) = b.sample(r);
        (ha + f * (hb - ha), ua + f * (ub - ua))
    }

    /// The stored profile at time `t` (within `1e-9·max(1, |t|)`), if any.
    pub fn profile_at(&self, t: f64) -> Option<&RadialProfile> {
        let tol = 1e-9 * t.abs().max(1.0);
        self.profiles.iter().find(|p| (p.t - t).abs() <= tol)
    }

    /// Places the column centre at `centre` for the [`Exact2D`] impl.
    pub fn with_centre(mut self, centre: [f64; 2]) -> Self {
        self.centre = centre;
        self
    }
}

impl Exact1D for RadialSolution {
    /// Depth at radius `x` (see [`RadialSolution::sample`]).
    fn depth(&self, x: f64, t: f64) -> f64 {
        self.sample(x, t).0
    }
    /// Radial velocity at radius `x`.
    fn velocity(&self, x: f64, t: f64) -> f64 {
        self.sample(x, t).1
    }
}

impl Exact2D for RadialSolution {
    /// Depth at distance `|(x, y) − centre|`.
    fn depth(&self, x: f64, y: f64, t: f64) -> f64 {
        let r = (x - self.centre[0]).hypot(y - self.centre[1]);
        self.sample(r, t).0
    }
    /// Radial velocity times the unit vector from the centre (zero at the centre).
    fn velocity(&self, x: f64, y: f64, t: f64) -> [f64; 2] {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let r = dx.hypot(dy);
        if r == 0.0 {
            return [0.0, 0.0];
        }
        let u = self.sample(r, t).1;
        [u * dx / r, u * dy / r]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::norms::ErrorNorms;
    use crate::G_SPATE as G;

    fn rel_mass_drift(sol: &RadialSolution) -> f64 {
        sol.profiles
            .iter()
            .map(|p| ((p.volume + p.outflow - sol.initial_volume) / sol.initial_volume).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn radial_lake_at_rest_is_preserved() {
        let cfg = RadialDamBreak::new(G, 3.0, 2.0, 2.0, 10.0, 200).unwrap();
        let sol = cfg.solve(&[1.0, 5.0]).unwrap();
        for p in &sol.profiles {
            for (&h, &u) in p.h.iter().zip(&p.u) {
                assert!((h - 2.0).abs() < 1e-13, "h = {h}");
                assert!(u.abs() < 1e-12, "u = {u}");
            }
        }
    }

    #[test]
    fn radial_initial_condition_and_sampling() {
        let cfg = RadialDamBreak::new(G, 1.05, 1.0, 0.0, 4.0, 40).unwrap();
        let sol = cfg.solve(&[0.0]).unwrap().with_centre([10.0, 20.0]);
        let p = &sol.profiles[0];
        // Cell [1.0, 1.1] is half-area wet: (1.05² − 1²)/(1.1² − 1²).
        let mix = (1.05f64.powi(2) - 1.0) / (1.1f64.powi(2) - 1.0);
        assert!((p.h[10] - mix).abs() < 1e-14);
        assert_eq!(p.h[9], 1.0);
        assert_eq!(p.h[11], 0.0);
        assert!((p.volume - sol.initial_volume).abs() < 1e-13 * sol.initial_volume);
        assert_eq!(Exact2D::depth(&sol, 10.5, 20.0, 0.0), 1.0);
        assert_eq!(Exact2D::depth(&sol, 10.0, 23.0, 0.0), 0.0);
        assert_eq!(Exact2D::velocity(&sol, 10.0, 20.0, 0.0), [0.0, 0.0]);
        assert!(RadialDamBreak::new(G, 2.0, 1.0, 0.0, 1.0, 40).is_err());
        assert!(RadialDamBreak::new(G, 0.5, 1.0, -1.0, 1.0, 40).is_err());
        assert!(cfg.solve(&[2.0, 1.0]).is_err());
    }

    #[test]
    fn radial_mass_conservation_wet_dry_and_outflow() {
        // Waves stay inside (no outflow) and a short domain that the front leaves through.
        for &(h_out, r_max, n) in &[
            (1.0, 400.0, 800),
            (0.0, 400.0, 800),
            (0.0, 160.0, 320),
            (2.0, 160.0, 320),
        ] {
            let cfg = RadialDamBreak::new(G, 100.0, 10.0, h_out, r_max, n).unwrap();
            let sol = cfg.solve(&[1.0, 4.0, 8.0, 12.0]).unwrap();
            let drift = rel_mass_drift(&sol);
            assert!(
                drift < 1e-13,
                "h_out {h_out} r_max {r_max}: drift {drift:e}"
            );
            assert_eq!(sol.clipped_mass, 0.0);
            let last = sol.profiles.last().unwrap();
            if r_max < 200.0 {
                assert!(last.outflow > 1e-3 * sol.initial_volume, "expected outflow");
            } else {
                assert!(last.outflow.abs() < 1e-12 * sol.initial_volume);
            }
            for p in &sol.profiles {
                assert!(p.h.iter().all(|&h| (0.0..=10.0 + 1e-12).contains(&h)));
            }
        }
        // Planar geometry conserves too.
        let mut cfg = RadialDamBreak::new(G, 100.0, 10.0, 0.0, 400.0, 800).unwrap();
        cfg.geometry = Geometry::Planar;
        let sol = cfg.solve(&[5.0, 12.0]).unwrap();
        assert!(rel_mass_drift(&sol) < 1e-13);
    }

    #[test]
    fn radial_planar_mode_reproduces_stoker_and_ritter() {
        let r0 = 1000.0;
        for &h_out in &[1.0, 0.0] {
            let exact = crate::dambreak::DamBreak::new(G, 10.0, h_out, r0).unwrap();
            let mut errs = Vec::new();
            for &n in &[1200usize, 2400] {
                let mut cfg = RadialDamBreak::new(G, r0, 10.0, h_out, r0 + 200.0, n).unwrap();
                cfg.geometry = Geometry::Planar;
                let sol = cfg.solve(&[10.0]).unwrap();
                let p = &sol.profiles[0];
                let e = ErrorNorms::from_pairs(
                    p.r.iter()
                        .zip(&p.h)
                        .filter(|(r, _)| (**r - r0).abs() < 250.0)
                        .map(|(&r, &h)| (h, exact.depth(r, 10.0))),
                );
                errs.push(e.rel_l1);
            }
            // Measured: 1.30e-3, 7.0e-4 (wet); 1.13e-3, 5.6e-4 (dry): first order in L1.
            assert!(errs[0] < 1.5e-3, "h_out {h_out}: {errs:?}");
            assert!(errs[0] / errs[1] > 1.7, "h_out {h_out}: {errs:?}");
        }
    }

    /// Relative L1 differences between successive refinements `N, 2N, 4N, …` at each time.
    fn refinement_differences(
        base: &RadialDamBreak,
        cells: &[usize],
        times: &[f64],
    ) -> Vec<Vec<f64>> {
        let sols: Vec<RadialSolution> = cells
            .iter()
            .map(|&n| {
                RadialDamBreak {
                    cells: n,
                    ..base.clone()
                }
                .solve(times)
                .unwrap()
            })
            .collect();
        for s in &sols {
            assert!(rel_mass_drift(s) < 1e-13);
            assert_eq!(s.clipped_mass, 0.0);
        }
        sols.windows(2)
            .map(|w| {
                w[0].profiles
                    .iter()
                    .zip(&w[1].profiles)
                    .map(|(a, b)| a.rel_l1_difference(b))
                    .collect()
            })
            .collect()
    }

    /// Small column (R0 = 100 m) until after the rarefaction has reflected off the axis, wet and
    /// dry outer bed, N = 400, 800, 1600: the differences shrink at least like N^-0.6
    /// (measured ≈ N^-1, the L1 order of shock-capturing schemes at discontinuities/kinks).
    #[test]
    fn radial_convergence_under_refinement() {
        for &h_out in &[1.0, 0.0] {
            let base = RadialDamBreak::new(G, 100.0, 10.0, h_out, 400.0, 400).unwrap();
            let d = refinement_differences(&base, &[400, 800, 1600], &[4.0, 12.0]);
            eprintln!("h_out {h_out}: rel L1 (400/800, 800/1600) at t = 4, 12: {d:?}");
            for k in 0..2 {
                assert!(d[0][k] < 2e-2, "{d:?}");
                assert!(d[0][k] / d[1][k] > 1.5, "h_out {h_out}: {d:?}");
            }
        }
    }

    /// Away from the axis and at early times the cylindrical dam break is locally the planar
    /// one: the deviation from Stoker / Ritter (relative L1 over the wave region at t = 10 s,
    /// Δr = 0.5 m) scales like 1/R0, i.e. like the curvature term hu/r, and vanishes as R0 → ∞
    /// (equivalently as t → 0 at fixed R0).
    #[test]
    fn radial_early_time_approaches_stoker_and_ritter() {
        for &h_out in &[1.0, 0.0] {
            let mut dev = Vec::new();
            for &r0 in &[1000.0, 2000.0] {
                let cells = ((r0 + 200.0) / 0.5) as usize;
                let cfg = RadialDamBreak::new(G, r0, 10.0, h_out, r0 + 200.0, cells).unwrap();
                let sol = cfg.solve(&[10.0]).unwrap();
                let exact = crate::dambreak::DamBreak::new(G, 10.0, h_out, r0).unwrap();
                let p = &sol.profiles[0];
                let e = ErrorNorms::from_pairs(
                    p.r.iter()
                        .zip(&p.h)
                        .filter(|(r, _)| (**r - r0).abs() < 250.0)
                        .map(|(&r, &h)| (h, exact.depth(r, 10.0))),
                );
                dev.push(e.rel_l1);
            }
            eprintln!("h_out {h_out}: rel L1 vs 1-D at R0 = 1000, 2000: {dev:?}");
            // Measured: 8.6e-3, 4.3e-3 (wet); 9.5e-3, 4.8e-3 (dry).
            assert!(dev[0] < 1.2e-2, "{dev:?}");
            let ratio = dev[0] / dev[1];
            assert!(
                ratio > 1.7 && ratio < 2.3,
                "deviation should scale like 1/R0: {dev:?}"
            );
        }
    }

    #[test]
    fn radial_muscl_beats_first_order() {
        let base = RadialDamBreak::new(G, 100.0, 10.0, 0.5, 300.0, 1600).unwrap();
        let fine = base.solve(&[8.0]).unwrap();
        let muscl = RadialDamBreak {
            cells: 400,
            ..base.clone()
        }
        .solve(&[8.0])
        .unwrap();
        let first = RadialDamBreak {
            cells: 400,
            limiter: Limiter::FirstOrder,
            ..base.clone()
        }
        .solve(&[8.0])
        .unwrap();
        let minmod = RadialDamBreak {
            cells: 400,
            limiter: Limiter::Minmod,
            ..base
        }
        .solve(&[8.0])
        .unwrap();
        let e = |s: &RadialSolution| s.profiles[0].rel_l1_difference(&fine.profiles[0]);
        let (em, emm, e1) = (e(&muscl), e(&minmod), e(&first));
        eprintln!("N=400 vs 1600: MC {em:.2e}, minmod {emm:.2e}, first order {e1:.2e}");
        assert!(em < emm && emm < e1 && 3.0 * em < e1, "{em} {emm} {e1}");
    }

    #[test]
    fn radial_solution_2d_sampling_is_axisymmetric() {
        let cfg = RadialDamBreak::new(G, 50.0, 4.0, 0.0, 200.0, 400).unwrap();
        let sol = cfg.solve(&[3.0, 6.0]).unwrap().with_centre([500.0, 500.0]);
        for &t in &[3.0, 6.0] {
            for k in 0..8 {
                let phi = k as f64 * 0.7;
                let (x, y) = (500.0 + 60.0 * phi.cos(), 500.0 + 60.0 * phi.sin());
                let (h, u) = sol.sample(60.0, t);
                assert!(h > 0.0 && u > 0.0);
                assert!((Exact2D::depth(&sol, x, y, t) - h).abs() < 1e-10);
                let v = Exact2D::velocity(&sol, x, y, t);
                assert!((v[0] - u * phi.cos()).abs() < 1e-9 && (v[1] - u * phi.sin()).abs() < 1e-9);
            }
        }
        // Time interpolation between stored profiles, clamping outside.
        let (h3, _) = sol.sample(60.0, 3.0);
        let (h6, _) = sol.sample(60.0, 6.0);
        let (h45, _) = sol.sample(60.0, 4.5);
        assert!((h45 - 0.5 * (h3 + h6)).abs() < 1e-12);
        assert_eq!(sol.sample(60.0, 100.0).0, h6);
        assert!(sol.profile_at(6.0).is_some() && sol.profile_at(5.0).is_none());
        assert_eq!(Exact1D::depth(&sol, 60.0, 3.0), h3);
    }

    /// Independent discretisation of the *non-conservative* radial form quoted in the brief,
    /// `U_t + F(U)_r = −(hu/r, hu²/r)`: first-order HLL on the planar flux, pointwise source at
    /// the cell midpoints, Heun in time. Returns cell-midpoint depths at `t`.
    fn source_form_reference(cfg: &RadialDamBreak, t_end: f64) -> Vec<f64> {
        let n = cfg.cells;
        let dr = cfg.r_max / n as f64;
        let r: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) * dr).collect();
        let init = RadialDamBreak {
            geometry: Geometry::Cylindrical,
            ..cfg.clone()
        };
        let grid = Grid::new(cfg.r_max, n, Geometry::Cylindrical);
        let mut h = init.initial_state(&grid);
        let mut q = vec![0.0; n];
        let rhs = |h: &[f64], q: &[f64], dh: &mut [f64], dq: &mut [f64]| -> f64 {
            let u: Vec<f64> = (0..n)
                .map(|i| if h[i] > cfg.h_dry { q[i] / h[i] } else { 0.0 })
                .collect();
            let mut fh = vec![0.0; n + 1];
            let mut fq = vec![0.0; n + 1];
            let mut smax = 0.0f64;
            for j in 0..=n {
                let (hl, ul) = if j == 0 {
                    (h[0], -u[0])
                } else {
                    (h[j - 1], u[j - 1])
                };
                let (hr, ur) = if j == n { (hl, ul) } else { (h[j], u[j]) };
                let (a, b, s) = hll(cfg.g, cfg.h_dry, hl, ul, hr, ur);
                fh[j] = a;
                fq[j] = b;
                smax = smax.max(s);
            }
            for i in 0..n {
                dh[i] = -(fh[i + 1] - fh[i]) / dr - h[i] * u[i] / r[i];
                dq[i] = -(fq[i + 1] - fq[i]) / dr - h[i] * u[i] * u[i] / r[i];
            }
            smax
        };
        let (mut dh, mut dq) = (vec![0.0; n], vec![0.0; n]);
        let (mut dh2, mut dq2) = (vec![0.0; n], vec![0.0; n]);
        let mut t = 0.0;
        while t < t_end {
            let smax = rhs(&h, &q, &mut dh, &mut dq);
            let dt = (0.4 * dr / smax).min(t_end - t);
            let h1: Vec<f64> = (0..n).map(|i| (h[i] + dt * dh[i]).max(0.0)).collect();
            let q1: Vec<f64> = (0..n).map(|i| q[i] + dt * dq[i]).collect();
            rhs(&h1, &q1, &mut dh2, &mut dq2);
            for i in 0..n {
                h[i] = (0.5 * (h[i] + h1[i] + dt * dh2[i])).max(0.0);
                q[i] = 0.5 * (q[i] + q1[i] + dt * dq2[i]);
                if h[i] < cfg.h_dry {
                    q[i] = 0.0;
                }
            }
            t += dt;
        }
        h
    }

    /// The r-weighted conservative scheme and the independent source-form scheme converge to
    /// the same solution: their difference (relative L1 over r ≥ 10 m) shrinks under
    /// refinement and is small on the finer grid.
    #[test]
    fn radial_agrees_with_independent_source_form_discretisation() {
        for &h_out in &[1.0, 0.0] {
            let mut diffs = Vec::new();
            for &n in &[800usize, 1600] {
                let cfg = RadialDamBreak::new(G, 100.0, 10.0, h_out, 400.0, n).unwrap();
                let t = 12.0; // after the rarefaction reflected from the axis
                let ours = cfg.solve(&[t]).unwrap();
                let alt = source_form_reference(&cfg, t);
                let p = &ours.profiles[0];
                let e = ErrorNorms::from_pairs(
                    p.r.iter()
                        .zip(p.h.iter().zip(&alt))
                        .filter(|(r, _)| **r >= 10.0)
                        .map(|(_, (&a, &b))| (b, a)),
                );
                diffs.push(e.rel_l1);
            }
            eprintln!(
                "h_out {h_out}: source-form vs conservative rel L1 at N = 800, 1600: {diffs:?}"
            );
            // Measured (N = 800, 1600, 3200, 6400): wet 7.5e-3, 4.7e-3, 2.9e-3, 1.8e-3; dry
            // 1.18e-2, 7.7e-3, 4.8e-3, 3.0e-3 (the first-order scheme converges like N^-0.7).
            assert!(diffs[0] / diffs[1] > 1.3 && diffs[1] < 1e-2, "{diffs:?}");
        }
    }

    /// The accuracy figure quoted in the docs: relative L1 difference between N = 4000 and
    /// N = 8000 (and 2000/4000) for the two documented configurations. Heavy in debug builds:
    /// `cargo test --release -p spate-exact -- --ignored radial_accuracy` (tier 2).
    #[test]
    #[ignore = "tier 2: the radial reference at N = 2000, 4000 and 8000 (20 s)"]
    fn tier2_radial_accuracy_4000_vs_8000() {
        for &(r0, r_max, h_out, times) in &[
            (1000.0, 2000.0, 1.0, [5.0, 15.0, 30.0]),
            (1000.0, 2000.0, 0.0, [5.0, 15.0, 30.0]),
            (100.0, 800.0, 1.0, [10.0, 20.0, 30.0]),
            (100.0, 800.0, 0.0, [10.0, 20.0, 30.0]),
        ] {
            let base = RadialDamBreak::new(G, r0, 10.0, h_out, r_max, 2000).unwrap();
            let d = refinement_differences(&base, &[2000, 4000, 8000], &times);
            eprintln!(
                "R0 {r0} r_max {r_max} h_out {h_out} t {times:?}: 2000/4000 {:?}, 4000/8000 {:?}",
                d[0], d[1]
            );
            for &x in &d[1] {
                assert!(x < 1e-3, "{d:?}");
            }
        }
    }
}
