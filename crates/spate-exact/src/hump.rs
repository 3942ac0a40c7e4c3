//! Steady 1-D flow over a bump (hump): the Bernoulli solution of the frictionless
//! shallow-water equations with a constant unit discharge.
//!
//! References: Goutal & Maurel (1997), *Proceedings of the 2nd workshop on dam-break wave
//! simulation*, EDF HE-43/97/016/B (the "flow over a bump" test); SWASHES (Delestre et al.
//! 2013) §3.1.1; SWE-SPHysics guide §4.2.3 (its case 3c); SCHEME.md §13.3.
//!
//! ## Setting
//! At steady state the 1-D SWE `d_t + (d u)_x = 0`, `(d u)_t + (d u² + g d²/2)_x = −g d b_x`
//! reduce to a constant unit discharge `q = d·u` and a constant total head (Bernoulli)
//!
//! `d + q²/(2 g d²) + b(x) = E`.
//!
//! At each `x` the specific energy `e(d) = d + q²/(2 g d²)` must equal `E − b(x)`. `e` has a
//! single minimum `e(d_c) = 3 d_c/2` at the critical depth `d_c = (q²/g)^{1/3}` (Froude
//! number 1), so for `E − b > 3d_c/2` there are two roots: a **subcritical** one in
//! `(d_c, E − b)` (deep, slow, `Fr < 1`) and a **supercritical** one in
//! `(q/√(2g(E − b)), d_c)` (shallow, fast, `Fr > 1`). Where `E − b < 3d_c/2` there is no
//! steady solution with that discharge: the flow is **choked** and a hydraulic jump moves
//! upstream — reported as [`ExactError::Choked`].
//!
//! Three regimes are covered, each with its own constructor:
//!
//! | regime | given | head `E` | branch |
//! |---|---|---|---|
//! | supercritical throughout | upstream depth and velocity at the left end | from the upstream state | supercritical everywhere |
//! | subcritical throughout | `q` and the downstream depth at the right end | from the downstream state | subcritical everywhere |
//! | transcritical, no jump | `q` | `b_max + 3d_c/2` (critical at the crest) | subcritical upstream of the crest, supercritical downstream |
//!
//! Each root is found on its own bracket by a safeguarded Newton iteration (Newton inside the
//! bracket, bisection otherwise) to about 1e-15 relative, so the wrong branch can never be
//! returned. The crest (the bed maximum over the span) is located by sampling the bed at
//! 20 001 points and refining the best sample by golden-section search; for a bed with one
//! smooth maximum (the parabolic bump) this finds it to round-off.
//!
//! ```
//! use spate_exact::{Exact1D, HumpFlow, Parabola, G_SPATE};
//!
//! // SWE-SPHysics case 3c: d = 0.1 m, u = 4 m/s upstream, b = 0.2 − 0.05 (x − 5)² on |x − 5| ≤ 2.
//! let bump = Parabola::SWE_SPHYSICS_HUMP;
//! let flow = HumpFlow::supercritical(G_SPATE, move |x| bump.elevation(x), (0.0, 10.0), 0.1, 4.0)
//!     .unwrap();
//! assert!((flow.energy() - 0.9155).abs() < 5e-5);
//! assert!((flow.depth(5.0, 0.0) - 0.1167).abs() < 5e-5);
//! ```

use crate::error::{finite, positive, ExactError};
use crate::Exact1D;

/// The parabolic bed of the scene format's `parabolic` bed (and of the guide's bed option 2):
/// `b = y0 + h0((x − x0)/a)²` for `|x − x0| ≤ a`, `y0 + h0` beyond.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parabola {
    /// Vertex position (m).
    pub x0: f64,
    /// Vertex elevation (m).
    pub y0: f64,
    /// Half width (m).
    pub a: f64,
    /// Elevation change at `|x − x0| = a` (m); negative for a hump.
    pub h0: f64,
}

impl Parabola {
    /// The bump of SWE-SPHysics case 3 (SCHEME.md §13.3): `x0 = 5, y0 = 0.2, a = 2, h0 = −0.2`,
    /// i.e. `b = 0.2 − 0.05(x − 5)²` on `|x − 5| ≤ 2`, 0 elsewhere.
    pub const SWE_SPHYSICS_HUMP: Parabola = Parabola {
        x0: 5.0,
        y0: 0.2,
        a: 2.0,
        h0: -0.2,
    };

    /// Bed elevation `b(x)` (m).
    pub fn elevation(&self, x: f64) -> f64 {
        let s = ((x - self.x0) / self.a).clamp(-1.0, 1.0);
        self.y0 + self.h0 * s * s
    }
}

/// Which steady regime a [`HumpFlow`] is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HumpRegime {
    /// Supercritical everywhere (`Fr > 1`), fixed by the upstream state.
    Supercritical,
    /// Subcritical everywhere (`Fr < 1`), fixed by the downstream depth.
    Subcritical,
    /// Subcritical upstream of the crest, critical at it, supercritical downstream (no jump).
    Transcritical,
}

/// Steady frictionless flow of unit discharge `q` over the bed `b(x)` on the span
/// `[x_left, x_right]` (flow in `+x`).
///
/// Sample it with [`HumpFlow::state`] (an error outside the span or where the flow would be
/// choked) or through [`Exact1D`] (time is ignored; NaN where [`HumpFlow::state`] errs).
#[derive(Debug, Clone, Copy)]
pub struct HumpFlow<B: Fn(f64) -> f64> {
    g: f64,
    q: f64,
    bed: B,
    span: (f64, f64),
    regime: HumpRegime,
    energy: f64,
    critical_depth: f64,
    crest: f64,
    crest_elevation: f64,
}

impl<B: Fn(f64) -> f64> HumpFlow<B> {
    /// Supercritical flow fixed by the upstream depth `depth` and velocity `velocity` (> 0) at
    /// `span.0` (SWE-SPHysics case 3c: 0.1 m and 4 m/s). Errors if the parameters are invalid,
    /// if the upstream state is not supercritical (`velocity ≤ √(g·depth)`), or if the flow
    /// chokes somewhere on the span.
    pub fn supercritical(
        g: f64,
        bed: B,
        span: (f64, f64),
        depth: f64,
        velocity: f64,
    ) -> Result<Self, ExactError> {
        positive("depth", depth)?;
        positive("velocity", velocity)?;
        if velocity * velocity <= g * depth {
            return Err(ExactError::InvalidParameter {
                name: "velocity",
                value: velocity,
                valid: "above √(g·depth) (a supercritical upstream state)",
            });
        }
        let q = depth * velocity;
        Self::build(g, q, bed, span, HumpRegime::Supercritical, |g, q, b| {
            depth + q * q / (2.0 * g * depth * depth) + b(span.0)
        })
    }

    /// Subcritical flow of unit discharge `q` fixed by the downstream depth `depth` at
    /// `span.1`. Errors if the parameters are invalid, if the downstream state is not
    /// subcritical (`depth ≤ d_c`), or if the flow chokes somewhere on the span.
    pub fn subcritical(
        g: f64,
        bed: B,
        span: (f64, f64),
        q: f64,
        depth: f64,
    ) -> Result<Self, ExactError> {
        positive("depth", depth)?;
        positive("q", q)?;
        positive("g", g)?;
        let dc = (q * q / g).cbrt();
        if depth <= dc {
            return Err(ExactError::InvalidParameter {
                name: "depth",
                value: depth,
                valid: "above the critical depth (q²/g)^(1/3) (a subcritical downstream state)",
            });
        }
        Self::build(g, q, bed, span, HumpRegime::Subcritical, |g, q, b| {
            depth + q * q / (2.0 * g * depth * depth) + b(span.1)
        })
    }

    /// Transcritical flow of unit discharge `q` without a hydraulic jump: critical depth at
    /// the crest, subcritical upstream of it, supercritical downstream. The head is
    /// `E = b_max + 3d_c/2`, so the upstream and downstream depths follow from `q` alone.
    pub fn transcritical(g: f64, bed: B, span: (f64, f64), q: f64) -> Result<Self, ExactError> {
        positive("q", q)?;
        positive("g", g)?;
        let dc = (q * q / g).cbrt();
        Self::build(g, q, bed, span, HumpRegime::Transcritical, |_, _, _| {
            f64::NAN // replaced by b_max + 1.5 d_c in `build`
        })
        .map(|mut f| {
            f.energy = f.crest_elevation + 1.5 * dc;
            f
        })
    }

    fn build(
        g: f64,
        q: f64,
        bed: B,
        span: (f64, f64),
        regime: HumpRegime,
        head: impl Fn(f64, f64, &B) -> f64,
    ) -> Result<Self, ExactError> {
        positive("g", g)?;
        positive("q", q)?;
        finite("span.0", span.0)?;
        finite("span.1", span.1)?;
        if span.1 <= span.0 {
            return Err(ExactError::InvalidParameter {
                name: "span.1",
                value: span.1,
                valid: "greater than span.0",
            });
        }
        let (crest, crest_elevation) = bed_maximum(&bed, span)?;
        let critical_depth = (q * q / g).cbrt();
        let mut flow = HumpFlow {
            g,
            q,
            bed,
            span,
            regime,
            energy: 0.0,
            critical_depth,
            crest,
            crest_elevation,
        };
        flow.energy = head(g, q, &flow.bed);
        if regime != HumpRegime::Transcritical {
            finite("energy", flow.energy)?;
            let available = flow.energy - crest_elevation;
            if available < 1.5 * critical_depth {
                return Err(ExactError::Choked {
                    x: crest,
                    available,
                    required: 1.5 * critical_depth,
                });
            }
        }
        Ok(flow)
    }

    /// The regime.
    pub fn regime(&self) -> HumpRegime {
        self.regime
    }

    /// Unit discharge `q = d·u` (m²/s).
    pub fn q(&self) -> f64 {
        self.q
    }

    /// Gravity `g` used (m/s²).
    pub fn g(&self) -> f64 {
        self.g
    }

    /// Total head `E = d + q²/(2g d²) + b` (m), the same at every `x`.
    pub fn energy(&self) -> f64 {
        self.energy
    }

    /// Critical depth `d_c = (q²/g)^{1/3}` (m).
    pub fn critical_depth(&self) -> f64 {
        self.critical_depth
    }

    /// Position of the crest (bed maximum over the span) (m).
    pub fn crest(&self) -> f64 {
        self.crest
    }

    /// Bed elevation at the crest (m).
    pub fn crest_elevation(&self) -> f64 {
        self.crest_elevation
    }

    /// The span `(x_left, x_right)` on which the solution is defined.
    pub fn span(&self) -> (f64, f64) {
        self.span
    }

    /// Froude number `u/√(g d)` at `x` (NaN where [`HumpFlow::state`] errs).
    pub fn froude(&self, x: f64) -> f64 {
        match self.state(x) {
            Ok((d, u)) => u / (self.g * d).sqrt(),
            Err(_) => f64::NAN,
        }
    }

    /// Depth and velocity `(d, u)` at `x`. Errors outside the span and where
    /// `E − b(x) < 3d_c/2` (choked; construction already checked the crest, so this happens
    /// only for a bed whose maximum the crest search missed).
    pub fn state(&self, x: f64) -> Result<(f64, f64), ExactError> {
        finite("x", x)?;
        if x < self.span.0 || x > self.span.1 {
            return Err(ExactError::InvalidParameter {
                name: "x",
                value: x,
                valid: "inside the span of the solution",
            });
        }
        let e = self.energy - (self.bed)(x);
        let dc = self.critical_depth;
        let emin = 1.5 * dc;
        // At the crest of the transcritical solution e = 3d_c/2 up to round-off: the two
        // roots merge into d_c.
        if e <= emin * (1.0 + 1e-13) {
            if e >= emin * (1.0 - 1e-12) {
                return Ok((dc, self.q / dc));
            }
            return Err(ExactError::Choked {
                x,
                available: e,
                required: emin,
            });
        }
        let supercritical = match self.regime {
            HumpRegime::Supercritical => true,
            HumpRegime::Subcritical => false,
            HumpRegime::Transcritical => x > self.crest,
        };
        let d = if supercritical {
            // e(d) ≥ q²/(2g d²) puts the root above q/√(2ge); e(d_c) < e.
            let lo = self.q / (2.0 * self.g * e).sqrt();
            solve_branch(self.g, self.q, e, lo, dc, true)
        } else {
            // e(d) > d puts the root below e; e(d_c) < e.
            solve_branch(self.g, self.q, e, dc, e, false)
        };
        Ok((d, self.q / d))
    }
}

impl<B: Fn(f64) -> f64> Exact1D for HumpFlow<B> {
    /// Steady depth at `x` (any `t`); NaN outside the span.
    fn depth(&self, x: f64, _t: f64) -> f64 {
        self.state(x).map(|s| s.0).unwrap_or(f64::NAN)
    }
    /// Steady velocity `q/d` at `x` (any `t`); NaN outside the span.
    fn velocity(&self, x: f64, _t: f64) -> f64 {
        self.state(x).map(|s| s.1).unwrap_or(f64::NAN)
    }
    fn bed(&self, x: f64) -> f64 {
        (self.bed)(x)
    }
    fn discharge(&self, x: f64, _t: f64) -> f64 {
        if x >= self.span.0 && x <= self.span.1 {
            self.q
        } else {
            f64::NAN
        }
    }
}

/// Specific energy `e(d) = d + q²/(2g d²)` minus the target `e`, and its derivative.
fn residual(g: f64, q: f64, e: f64, d: f64) -> (f64, f64) {
    let k = q * q / (2.0 * g);
    (d + k / (d * d) - e, 1.0 - 2.0 * k / (d * d * d))
}

/// Root of `e(d) = e` on `[lo, hi]`, the supercritical branch (`e` decreasing in `d`) when
/// `supercritical`, the subcritical one (`e` increasing) otherwise. Safeguarded Newton: the
/// sign of the residual keeps the bracket, steps leaving it are bisections.
fn solve_branch(g: f64, q: f64, e: f64, mut lo: f64, mut hi: f64, supercritical: bool) -> f64 {
    let mut d = 0.5 * (lo + hi);
    for _ in 0..200 {
        let (f, df) = residual(g, q, e, d);
        if f == 0.0 {
            return d;
        }
        // Supercritical branch: f > 0 means d is too small; subcritical: too large.
        if (f > 0.0) == supercritical {
            lo = d;
        } else {
            hi = d;
        }
        let newton = d - f / df;
        let next = if df != 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if (next - d).abs() <= 1e-15 * d || hi - lo <= 1e-15 * d {
            return next;
        }
        d = next;
    }
    d
}

/// The bed maximum over the span: the best of 20 001 samples, refined by golden-section
/// search between its neighbours.
fn bed_maximum<B: Fn(f64) -> f64>(bed: &B, span: (f64, f64)) -> Result<(f64, f64), ExactError> {
    const N: usize = 20_000;
    let dx = (span.1 - span.0) / N as f64;
    let mut best = (span.0, f64::NEG_INFINITY);
    for i in 0..=N {
        let x = span.0 + i as f64 * dx;
        let b = bed(x);
        if !b.is_finite() {
            return Err(ExactError::InvalidParameter {
                name: "bed(x)",
                value: b,
                valid: "finite on the span",
            });
        }
        if b > best.1 {
            best = (x, b);
        }
    }
    let (mut a, mut c) = ((best.0 - dx).max(span.0), (best.0 + dx).min(span.1));
    let r = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..100 {
        let x1 = c - r * (c - a);
        let x2 = a + r * (c - a);
        if bed(x1) >= bed(x2) {
            c = x2;
        } else {
            a = x1;
        }
    }
    let x = 0.5 * (a + c);
    let b = bed(x);
    Ok(if b >= best.1 { (x, b) } else { best })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::G_SPATE as G;

    const SPAN: (f64, f64) = (0.0, 10.0);

    fn bump(x: f64) -> f64 {
        Parabola::SWE_SPHYSICS_HUMP.elevation(x)
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// The Bernoulli head and q = u·d hold at every sample, to round-off.
    fn check_invariants<B: Fn(f64) -> f64>(f: &HumpFlow<B>) {
        for i in 0..=1000 {
            let x = SPAN.0 + (SPAN.1 - SPAN.0) * i as f64 / 1000.0;
            let (d, u) = f.state(x).unwrap();
            let e = d + u * u / (2.0 * f.g()) + bump(x);
            assert!(close(e, f.energy(), 1e-13), "head {e} at x = {x}");
            assert!(close(d * u, f.q(), 1e-14), "q = {} at x = {x}", d * u);
        }
    }

    #[test]
    fn parabola_matches_the_scene_bed() {
        let p = Parabola::SWE_SPHYSICS_HUMP;
        assert_eq!(p.elevation(5.0), 0.2);
        assert!(close(p.elevation(4.0), 0.15, 1e-15));
        assert!(close(p.elevation(7.0), 0.0, 1e-15));
        assert!(close(p.elevation(2.0), 0.0, 1e-15));
        assert!(close(p.elevation(9.5), 0.0, 1e-15));
    }

    #[test]
    fn case_3c_scheme_13_3_reference_numbers() {
        let f = HumpFlow::supercritical(G, bump, SPAN, 0.1, 4.0).unwrap();
        assert_eq!(f.regime(), HumpRegime::Supercritical);
        assert!(close(f.q(), 0.4, 1e-15));
        assert!(close(f.energy(), 0.9155, 5e-5), "E = {}", f.energy());
        assert!(
            close(f.critical_depth(), 0.2536, 5e-5),
            "d_c = {}",
            f.critical_depth()
        );
        assert!(close(f.crest(), 5.0, 1e-9) && close(f.crest_elevation(), 0.2, 1e-15));
        // E − b_max > 3d_c/2: no choking
        assert!(f.energy() - 0.2 > 1.5 * f.critical_depth());
        let (d, u) = f.state(5.0).unwrap();
        assert!(close(d, 0.1167, 5e-5), "crest depth {d}");
        assert!(close(f.surface(5.0, 0.0), 0.3167, 5e-5));
        assert!(close(u, 3.43, 5e-3), "crest velocity {u}");
        // upstream and downstream of the bump the state is the inflow state
        for &x in &[0.0, 2.5, 7.5, 10.0] {
            let (d, u) = f.state(x).unwrap();
            assert!(
                close(d, 0.1, 1e-14) && close(u, 4.0, 1e-12),
                "x = {x}: {d}, {u}"
            );
        }
        check_invariants(&f);
    }

    #[test]
    fn supercritical_never_picks_the_subcritical_root() {
        let f = HumpFlow::supercritical(G, bump, SPAN, 0.1, 4.0).unwrap();
        for i in 0..=200 {
            let x = 0.05 * i as f64;
            let (d, _) = f.state(x).unwrap();
            assert!(d < f.critical_depth(), "x = {x}: d = {d}");
            assert!(f.froude(x) > 1.0);
        }
        // supercritical: the water thickens over the bump (the subcritical root would thin)
        let (d4, _) = f.state(4.0).unwrap();
        let (d5, _) = f.state(5.0).unwrap();
        assert!(d5 > d4 && d4 > 0.1);
        // the other root of the same head at the crest is deep (≈ 0.70 m): far from ours
        let other = solve_branch(G, 0.4, f.energy() - 0.2, f.critical_depth(), 1.0, false);
        assert!(other > 0.6, "{other}");
    }

    #[test]
    fn subcritical_never_picks_the_supercritical_root() {
        let f = HumpFlow::subcritical(G, bump, SPAN, 0.18, 0.5).unwrap();
        assert_eq!(f.regime(), HumpRegime::Subcritical);
        check_invariants(&f);
        let (dn, _) = f.state(10.0).unwrap();
        assert!(close(dn, 0.5, 1e-14));
        for i in 0..=200 {
            let x = 0.05 * i as f64;
            assert!(f.state(x).unwrap().0 > f.critical_depth());
            assert!(f.froude(x) < 1.0);
        }
        // subcritical: the water thins and the surface dips over the bump
        let (dc, _) = f.state(5.0).unwrap();
        assert!(dc < f.state(4.0).unwrap().0);
        assert!(f.surface(5.0, 0.0) < f.surface(0.0, 0.0));
        assert!(dc > 0.25 && dc < 0.3, "crest depth {dc}");
        // without a bump upstream and downstream depths are equal
        assert!(close(f.state(0.0).unwrap().0, 0.5, 1e-14));
    }

    #[test]
    fn transcritical_switches_branch_at_the_crest() {
        let f = HumpFlow::transcritical(G, bump, SPAN, 0.18).unwrap();
        assert_eq!(f.regime(), HumpRegime::Transcritical);
        let dc = f.critical_depth();
        assert!(close(f.energy(), 0.2 + 1.5 * dc, 1e-15));
        check_invariants(&f);
        let (d5, u5) = f.state(5.0).unwrap();
        assert!(close(d5, dc, 1e-9) && close(u5 * u5, G * dc, 1e-7));
        // subcritical upstream, supercritical downstream, continuous through the crest
        for i in 0..=200 {
            let x = 0.05 * i as f64;
            let fr = f.froude(x);
            if x < 4.99 {
                assert!(fr < 1.0, "x = {x}: Fr = {fr}");
            } else if x > 5.01 {
                assert!(fr > 1.0, "x = {x}: Fr = {fr}");
            }
        }
        let (a, _) = f.state(5.0 - 1e-6).unwrap();
        let (b, _) = f.state(5.0 + 1e-6).unwrap();
        assert!(a > dc && b < dc && (a - b) < 1e-4);
        let (up, _) = f.state(0.0).unwrap();
        let (down, _) = f.state(10.0).unwrap();
        assert!(close(up, 0.41374, 5e-5), "upstream {up}");
        assert!(close(down, 0.068185, 5e-6), "downstream {down}");
    }

    #[test]
    fn choking_is_an_error() {
        // subcritical q = 0.4 with downstream depth 0.3: E − 0.2 = 0.19 m < 3d_c/2 = 0.38 m
        match HumpFlow::subcritical(G, bump, SPAN, 0.4, 0.3) {
            Err(ExactError::Choked {
                x,
                available,
                required,
            }) => {
                assert!(close(x, 5.0, 1e-9));
                assert!(available < required);
            }
            other => panic!("expected choking, got {:?}", other.map(|f| f.energy())),
        }
        // supercritical inflow too slow for the bump: 0.1 m at 1.1 m/s (Fr = 1.11)
        assert!(matches!(
            HumpFlow::supercritical(G, bump, SPAN, 0.1, 1.1),
            Err(ExactError::Choked { .. })
        ));
        // wrong-regime boundary data are parameter errors
        assert!(HumpFlow::supercritical(G, bump, SPAN, 0.5, 1.0).is_err());
        assert!(HumpFlow::subcritical(G, bump, SPAN, 0.4, 0.1).is_err());
        assert!(HumpFlow::transcritical(G, bump, SPAN, -1.0).is_err());
        assert!(HumpFlow::transcritical(G, bump, (1.0, 1.0), 0.1).is_err());
        let f = HumpFlow::transcritical(G, bump, SPAN, 0.18).unwrap();
        assert!(f.state(10.5).is_err() && f.depth(-1.0, 0.0).is_nan());
    }
}
