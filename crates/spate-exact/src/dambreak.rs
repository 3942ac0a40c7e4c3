//! 1-D ideal dam breaks on a flat, frictionless bed: Stoker (wet downstream bed) and Ritter
//! (dry downstream bed).
//!
//! Both are self-similar solutions of the 1-D shallow-water equations
//! `d_t + (d u)_x = 0`, `(d u)_t + (d u² + g d²/2)_x = 0` for the Riemann initial data
//! `d = hl` for `x < x0`, `d = hr` for `x > x0`, `u = 0`, and depend only on `ξ = (x − x0)/t`.
//! With `c = √(g d)`:
//!
//! * **Rarefaction fan** (both cases), `−c_l ≤ ξ ≤ ξ_tail`: the left-going Riemann invariant
//!   `u + 2c = 2c_l` is constant and `ξ = u − c`, hence
//!   `u = 2(ξ + c_l)/3`, `d = (2c_l − ξ)²/(9g)`.
//! * **Ritter** (`hr = 0`): the fan reaches the dry bed, the front moves at `2c_l`
//!   (`ξ_tail = 2c_l`), the depth at the dam is `4hl/9` and the velocity there `2c_l/3`.
//! * **Stoker** (`hr > 0`): fan, a constant middle state `(h_m, u_m)` and a right-going shock.
//!   The middle depth solves
//!   `f(h_m) = 2(c_l − √(g h_m)) − (h_m − h_r)·√(g (h_m + h_r)/(2 h_m h_r)) = 0`
//!   (rarefaction invariant = Rankine–Hugoniot shock relation), `h_r < h_m < h_l`; then
//!   `u_m = 2(c_l − c_m)`, shock speed `s = h_m u_m/(h_m − h_r)`, fan tail `ξ_tail = u_m − c_m`.
//!   `f` is strictly decreasing on `(h_r, h_l)` with `f(h_r) > 0 > f(h_l)`; it is solved by a
//!   bracketed (safeguarded) Newton iteration to ≈ 1e-15 relative.
//!
//! Sampling conventions: for `t ≤ 0` the initial data are returned (the point `x = x0` belongs
//! to the deeper side); exactly on the shock (`ξ = s`) the downstream state is returned; on dry
//! bed the velocity is 0.

use crate::error::{finite, non_negative, positive, ExactError};
use crate::Exact1D;

/// Stoker's wet-bed dam break: depth `hl` left of the dam at `x0`, `hr > 0` right of it, both at
/// rest at `t = 0`, flat frictionless bed, gravity `g`.
///
/// If `hl < hr` the mirror-image problem is solved (the wave structure then runs to the left);
/// the accessors report speeds in the original frame. `hl == hr` is the trivial still state.
#[derive(Debug, Clone, PartialEq)]
pub struct Stoker {
    g: f64,
    hl: f64,
    hr: f64,
    x0: f64,
    /// Middle depth.
    hm: f64,
    /// Middle velocity in the "deep water on the left" frame.
    um: f64,
    /// Shock speed in the "deep water on the left" frame.
    s: f64,
    /// `true` when `hl < hr` (solution mirrored about `x0`).
    mirrored: bool,
}

impl Stoker {
    /// Builds the solution and solves for the middle state.
    ///
    /// Errors if `g`, `hl` or `hr` is not finite and > 0, or `x0` is not finite. For `hr = 0`
    /// use [`Ritter`]; very small `hr` (e.g. 1e-12·hl) is fine and tends to Ritter.
    pub fn new(g: f64, hl: f64, hr: f64, x0: f64) -> Result<Self, ExactError> {
        positive("g", g)?;
        positive("hl", hl)?;
        positive("hr", hr)?;
        finite("x0", x0)?;
        let mirrored = hl < hr;
        let (deep, shallow) = if mirrored { (hr, hl) } else { (hl, hr) };
        let (hm, um, s) = if deep == shallow {
            // No wave: the "shock" degenerates to a characteristic moving at c.
            (deep, 0.0, (g * deep).sqrt())
        } else {
            let hm = solve_middle_depth(g, deep, shallow);
            let um = 2.0 * ((g * deep).sqrt() - (g * hm).sqrt());
            let s = hm * um / (hm - shallow);
            (hm, um, s)
        };
        Ok(Stoker {
            g,
            hl,
            hr,
            x0,
            hm,
            um,
            s,
            mirrored,
        })
    }

    /// Left (initial) depth `hl`.
    pub fn hl(&self) -> f64 {
        self.hl
    }

    /// Right (initial) depth `hr`.
    pub fn hr(&self) -> f64 {
        self.hr
    }

    /// Dam position `x0`.
    pub fn x0(&self) -> f64 {
        self.x0
    }

    /// Gravity `g` used.
    pub fn g(&self) -> f64 {
        self.g
    }

    /// Middle (plateau) depth `h_m` between the rarefaction tail and the shock.
    pub fn middle_depth(&self) -> f64 {
        self.hm
    }

    /// Middle (plateau) velocity `u_m = 2(c_l − c_m)` (negative when mirrored).
    pub fn middle_velocity(&self) -> f64 {
        self.sign() * self.um
    }

    /// Shock speed `s = h_m u_m/(h_m − h_r)` (negative when mirrored).
    pub fn shock_speed(&self) -> f64 {
        self.sign() * self.s
    }

    /// Speed of the rarefaction head, `−√(g hl)` (the wave entering the still deep water).
    pub fn head_speed(&self) -> f64 {
        -self.sign() * (self.g * self.deep()).sqrt()
    }

    /// Speed of the rarefaction tail, `u_m − √(g h_m)`.
    pub fn tail_speed(&self) -> f64 {
        self.sign() * (self.um - (self.g * self.hm).sqrt())
    }

    /// Shock position `x0 + s t`.
    pub fn shock_position(&self, t: f64) -> f64 {
        self.x0 + self.shock_speed() * t
    }

    /// Rarefaction-head position `x0 − √(g hl) t`.
    pub fn head_position(&self, t: f64) -> f64 {
        self.x0 + self.head_speed() * t
    }

    /// Rarefaction-tail position `x0 + (u_m − c_m) t`.
    pub fn tail_position(&self, t: f64) -> f64 {
        self.x0 + self.tail_speed() * t
    }

    /// Depth and velocity `(d, u)` at `(x, t)`.
    pub fn state(&self, x: f64, t: f64) -> (f64, f64) {
        let sg = self.sign();
        // Work in the frame with the deep water on the left.
        let xl = self.x0 + sg * (x - self.x0);
        let (d, u) = self.state_deep_left(xl, t);
        (d, sg * u)
    }

    fn sign(&self) -> f64 {
        if self.mirrored {
            -1.0
        } else {
            1.0
        }
    }

    fn deep(&self) -> f64 {
        self.hl.max(self.hr)
    }

    fn shallow(&self) -> f64 {
        self.hl.min(self.hr)
    }

    fn state_deep_left(&self, x: f64, t: f64) -> (f64, f64) {
        let (deep, shallow) = (self.deep(), self.shallow());
        if t <= 0.0 {
            return if x <= self.x0 {
                (deep, 0.0)
            } else {
                (shallow, 0.0)
            };
        }
        let xi = (x - self.x0) / t;
        let cl = (self.g * deep).sqrt();
        let cm = (self.g * self.hm).sqrt();
        if xi < -cl {
            (deep, 0.0)
        } else if xi < self.um - cm {
            fan(self.g, cl, xi)
        } else if xi < self.s {
            (self.hm, self.um)
        } else {
            (shallow, 0.0)
        }
    }
}

impl Exact1D for Stoker {
    fn depth(&self, x: f64, t: f64) -> f64 {
        self.state(x, t).0
    }
    fn velocity(&self, x: f64, t: f64) -> f64 {
        self.state(x, t).1
    }
}

/// Centred-rarefaction state for `ξ` in the fan of a left state with celerity `cl`.
fn fan(g: f64, cl: f64, xi: f64) -> (f64, f64) {
    let c = (2.0 * cl - xi) / 3.0;
    (c * c / g, 2.0 * (xi + cl) / 3.0)
}

/// The Stoker middle-depth function `f(h)` and its derivative `f'(h)`.
fn stoker_f(g: f64, hl: f64, hr: f64, h: f64) -> (f64, f64) {
    let cl = (g * hl).sqrt();
    let q = 0.5 * g * (1.0 / hr + 1.0 / h); // g (h + hr)/(2 h hr)
    let sq = q.sqrt();
    let f = 2.0 * (cl - (g * h).sqrt()) - (h - hr) * sq;
    let df = -(g / h).sqrt() - sq + (h - hr) * g / (4.0 * h * h * sq);
    (f, df)
}

/// Solves `f(h_m) = 0` on `(hr, hl)` by a safeguarded Newton iteration (the sign of `f`
/// maintains a bracket; Newton steps that leave it are replaced by bisection — geometric
/// while the bracket spans more than a factor 4, which makes tiny `hr` cheap).
/// Stops when the step or the bracket is below 1e-15 relative (well under the required 1e-14).
fn solve_middle_depth(g: f64, hl: f64, hr: f64) -> f64 {
    let (mut lo, mut hi) = (hr, hl); // f(lo) > 0 > f(hi)
    let mut h = if hi / lo > 4.0 {
        (lo * hi).sqrt()
    } else {
        0.5 * (lo + hi)
    };
    for _ in 0..400 {
        let (f, df) = stoker_f(g, hl, hr, h);
        if f == 0.0 {
            return h;
        }
        if f > 0.0 {
            lo = h;
        } else {
            hi = h;
        }
        let width = hi - lo;
        let newton = h - f / df;
        // Newton while it stays inside the bracket, bisection otherwise.
        let next = if df < 0.0 && newton > lo && newton < hi {
            newton
        } else if hi / lo > 4.0 {
            (lo * hi).sqrt()
        } else {
            0.5 * (lo + hi)
        };
        if (next - h).abs() <= 1e-15 * h || width <= 1e-15 * h {
            return next;
        }
        h = next;
    }
    h
}

/// Ritter's dry-bed dam break: depth `hl` for `x < x0`, dry bed for `x > x0`, at rest at
/// `t = 0`, flat frictionless bed.
///
/// For `t > 0`, with `c_l = √(g hl)` and `ξ = (x − x0)/t`: `d = hl, u = 0` for `ξ < −c_l`;
/// `d = (2c_l − ξ)²/(9g)`, `u = 2(ξ + c_l)/3` for `−c_l ≤ ξ ≤ 2c_l`; dry (`d = u = 0`) beyond
/// the front `x0 + 2c_l t`.
#[derive(Debug, Clone, PartialEq)]
pub struct Ritter {
    g: f64,
    hl: f64,
    x0: f64,
}

impl Ritter {
    /// Builds the solution. Errors if `g` or `hl` is not finite and > 0 or `x0` not finite.
    pub fn new(g: f64, hl: f64, x0: f64) -> Result<Self, ExactError> {
        positive("g", g)?;
        positive("hl", hl)?;
        finite("x0", x0)?;
        Ok(Ritter { g, hl, x0 })
    }

    /// Reservoir depth `hl`.
    pub fn hl(&self) -> f64 {
        self.hl
    }

    /// Dam position `x0`.
    pub fn x0(&self) -> f64 {
        self.x0
    }

    /// Front (wet/dry) speed `2√(g hl)`.
    pub fn front_speed(&self) -> f64 {
        2.0 * (self.g * self.hl).sqrt()
    }

    /// Rarefaction-head speed `−√(g hl)`.
    pub fn head_speed(&self) -> f64 {
        -(self.g * self.hl).sqrt()
    }

    /// Front position `x0 + 2√(g hl) t`.
    pub fn front_position(&self, t: f64) -> f64 {
        self.x0 + self.front_speed() * t.max(0.0)
    }

    /// Rarefaction-head position `x0 − √(g hl) t`.
    pub fn head_position(&self, t: f64) -> f64 {
        self.x0 + self.head_speed() * t.max(0.0)
    }

    /// Depth at the dam for `t > 0`: `4 hl/9` (velocity there `2√(g hl)/3`).
    pub fn dam_depth(&self) -> f64 {
        4.0 * self.hl / 9.0
    }

    /// Depth and velocity `(d, u)` at `(x, t)`.
    pub fn state(&self, x: f64, t: f64) -> (f64, f64) {
        if t <= 0.0 {
            return if x <= self.x0 {
                (self.hl, 0.0)
            } else {
                (0.0, 0.0)
            };
        }
        let cl = (self.g * self.hl).sqrt();
        let xi = (x - self.x0) / t;
        if xi < -cl {
            (self.hl, 0.0)
        } else if xi < 2.0 * cl {
            fan(self.g, cl, xi)
        } else {
            (0.0, 0.0)
        }
    }
}

impl Exact1D for Ritter {
    fn depth(&self, x: f64, t: f64) -> f64 {
        self.state(x, t).0
    }
    fn velocity(&self, x: f64, t: f64) -> f64 {
        self.state(x, t).1
    }
}

/// Dam break with either a wet or a dry downstream bed: [`Stoker`] when `hr > 0`, [`Ritter`]
/// when `hr = 0`. Convenient when the downstream depth is a parameter of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub enum DamBreak {
    /// Wet downstream bed.
    Wet(Stoker),
    /// Dry downstream bed.
    Dry(Ritter),
}

impl DamBreak {
    /// Builds [`Stoker`] if `hr > 0`, [`Ritter`] if `hr == 0` (error if `hr < 0`). Requires
    /// `hl > 0` (deep water on the left).
    pub fn new(g: f64, hl: f64, hr: f64, x0: f64) -> Result<Self, ExactError> {
        non_negative("hr", hr)?;
        if hr == 0.0 {
            Ok(DamBreak::Dry(Ritter::new(g, hl, x0)?))
        } else {
            Ok(DamBreak::Wet(Stoker::new(g, hl, hr, x0)?))
        }
    }

    /// Depth and velocity `(d, u)` at `(x, t)`.
    pub fn state(&self, x: f64, t: f64) -> (f64, f64) {
        match self {
            DamBreak::Wet(s) => s.state(x, t),
            DamBreak::Dry(r) => r.state(x, t),
        }
    }
}

impl Exact1D for DamBreak {
    fn depth(&self, x: f64, t: f64) -> f64 {
        self.state(x, t).0
    }
    fn velocity(&self, x: f64, t: f64) -> f64 {
        self.state(x, t).1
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
    fn stoker_scheme_13_1_reference_numbers() {
        let s = Stoker::new(G, 10.0, 5.0, 1000.0).unwrap();
        assert!(
            close(s.middle_depth(), 7.2692, 5e-5),
            "{}",
            s.middle_depth()
        );
        assert!(
            close(s.middle_velocity(), 2.9199, 5e-5),
            "{}",
            s.middle_velocity()
        );
        assert!(close(s.shock_speed(), 9.3538, 5e-5), "{}", s.shock_speed());
        assert!(close(s.head_speed(), -9.9045, 5e-5), "{}", s.head_speed());
        assert!(close(s.tail_speed(), -5.5246, 5e-5), "{}", s.tail_speed());
        assert!(close(s.shock_position(50.0), 1467.7, 0.05));
        assert!(close(s.head_position(50.0), 504.8, 0.05));
    }

    #[test]
    fn stoker_root_is_tight_and_satisfies_jump_conditions() {
        for &(hl, hr) in &[
            (10.0, 5.0),
            (10.0, 1.0),
            (1.0, 0.999),
            (10.0, 1e-6),
            (3.0, 1e-12),
        ] {
            let s = Stoker::new(G, hl, hr, 0.0).unwrap();
            let (hm, um, sp) = (s.middle_depth(), s.middle_velocity(), s.shock_speed());
            assert!(hm > hr && hm < hl);
            let (f, _) = stoker_f(G, hl, hr, hm);
            // |f| is at round-off level of its terms (2 c_l).
            assert!(f.abs() <= 1e-13 * (G * hl).sqrt(), "f = {f} for {hl},{hr}");
            // Rankine–Hugoniot, mass and momentum across the shock (right state at rest).
            let mass = sp * (hm - hr) - hm * um;
            let mom = sp * hm * um - (hm * um * um + 0.5 * G * (hm * hm - hr * hr));
            assert!(mass.abs() <= 1e-12 * hl * (G * hl).sqrt(), "mass {mass}");
            assert!(mom.abs() <= 1e-12 * G * hl * hl, "mom {mom}");
            // Riemann invariant across the fan.
            assert!(close(
                um + 2.0 * (G * hm).sqrt(),
                2.0 * (G * hl).sqrt(),
                1e-12 * hl
            ));
        }
    }

    #[test]
    fn stoker_profile_sampling() {
        let s = Stoker::new(G, 10.0, 5.0, 1000.0).unwrap();
        let t = 50.0;
        assert_eq!(s.state(400.0, t), (10.0, 0.0));
        assert_eq!(s.state(1500.0, t), (5.0, 0.0));
        let (d, u) = s.state(1400.0, t);
        assert!(close(d, s.middle_depth(), 1e-12) && close(u, s.middle_velocity(), 1e-12));
        // Fan is continuous at head and tail.
        let eps = 1e-9;
        let (dh, uh) = s.state(s.head_position(t) + eps, t);
        assert!(close(dh, 10.0, 1e-6) && close(uh, 0.0, 1e-6));
        let (dt, ut) = s.state(s.tail_position(t) - eps, t);
        assert!(close(dt, s.middle_depth(), 1e-6) && close(ut, s.middle_velocity(), 1e-6));
        // Initial state.
        assert_eq!(s.state(1000.0, 0.0), (10.0, 0.0));
        assert_eq!(s.state(1000.1, 0.0), (5.0, 0.0));
        // Mass conservation: ∫ d dx over a window containing the waves is unchanged.
        let (a, b, n) = (0.0, 2000.0, 200_000);
        let dx = (b - a) / n as f64;
        let m: f64 = (0..n)
            .map(|i| s.depth(a + (i as f64 + 0.5) * dx, t) * dx)
            .sum();
        assert!(close(m, 10.0 * 1000.0 + 5.0 * 1000.0, 0.05), "mass {m}");
    }

    #[test]
    fn stoker_mirrored_and_trivial() {
        let a = Stoker::new(G, 10.0, 5.0, 100.0).unwrap();
        let b = Stoker::new(G, 5.0, 10.0, 100.0).unwrap();
        assert!(close(b.shock_speed(), -a.shock_speed(), 1e-12));
        for &x in &[-400.0, -200.0, 0.0, 50.0, 150.0, 300.0, 500.0] {
            let (da, ua) = a.state(x, 30.0);
            let (db, ub) = b.state(200.0 - x, 30.0);
            assert!(close(da, db, 1e-12) && close(ua, -ub, 1e-12));
        }
        let c = Stoker::new(G, 2.0, 2.0, 0.0).unwrap();
        assert_eq!(c.state(1.0, 1.0), (2.0, 0.0));
        assert!(Stoker::new(G, 1.0, 0.0, 0.0).is_err());
        assert!(Stoker::new(-1.0, 1.0, 1.0, 0.0).is_err());
    }

    #[test]
    fn ritter_scheme_13_2_reference_numbers() {
        let r = Ritter::new(G, 10.0, 1000.0).unwrap();
        assert!(close(r.front_speed(), 19.809, 5e-4));
        for &(t, x) in &[
            (10.0, 1198.1),
            (20.0, 1396.2),
            (30.0, 1594.3),
            (50.0, 1990.5),
        ] {
            assert!(close(r.front_position(t), x, 0.05), "t={t}");
        }
        assert!(close(r.head_speed(), -9.9045, 5e-5));
        for &t in &[1.0, 10.0, 50.0] {
            let (d, u) = r.state(1000.0, t);
            assert!(close(d, 40.0 / 9.0, 1e-12) && close(d, 4.444, 5e-4));
            assert!(close(u, 2.0 * (G * 10.0).sqrt() / 3.0, 1e-12));
        }
        assert_eq!(r.state(r.front_position(10.0) + 1e-6, 10.0), (0.0, 0.0));
        // Mass conservation.
        let (a, b, n, t) = (0.0, 2000.0, 200_000, 50.0);
        let dx = (b - a) / n as f64;
        let m: f64 = (0..n)
            .map(|i| r.depth(a + (i as f64 + 0.5) * dx, t) * dx)
            .sum();
        assert!(close(m, 10_000.0, 0.05), "mass {m}");
    }

    #[test]
    fn stoker_tends_to_ritter_as_hr_vanishes() {
        let r = Ritter::new(G, 10.0, 0.0).unwrap();
        let t = 10.0;
        let mut prev = f64::INFINITY;
        for &hr in &[1e-2, 1e-4, 1e-6, 1e-8, 1e-10] {
            let s = Stoker::new(G, 10.0, hr, 0.0).unwrap();
            // L1 distance of depth over the wave region, midpoint rule.
            let n = 20_000;
            let (a, b) = (-150.0, 250.0);
            let dx = (b - a) / n as f64;
            let l1: f64 = (0..n)
                .map(|i| {
                    let x = a + (i as f64 + 0.5) * dx;
                    (s.depth(x, t) - r.depth(x, t)).abs() * dx
                })
                .sum();
            assert!(l1 < prev, "hr={hr}: {l1} !< {prev}");
            prev = l1;
            assert!(s.shock_speed() < r.front_speed());
        }
        assert!(prev < 0.05, "L1 at hr=1e-10: {prev}");
        let s = Stoker::new(G, 10.0, 1e-12, 0.0).unwrap();
        assert!(close(
            s.shock_speed(),
            r.front_speed(),
            0.05 * r.front_speed()
        ));
    }

    #[test]
    fn dambreak_dispatch() {
        assert!(matches!(
            DamBreak::new(G, 1.0, 0.0, 0.0),
            Ok(DamBreak::Dry(_))
        ));
        assert!(matches!(
            DamBreak::new(G, 1.0, 0.5, 0.0),
            Ok(DamBreak::Wet(_))
        ));
        assert!(DamBreak::new(G, 1.0, -0.5, 0.0).is_err());
    }
}
