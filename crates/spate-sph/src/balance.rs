//! The well-balanced ("surface-gradient") form of the pressure and bed terms.
//!
//! Over an uneven bed the reference scheme (SCHEME.md §4.1, §5.3) balances two different
//! discretisations against each other: the variational pressure term `−g∇d` of the summation
//! depth (fluid kernel, grad-h factors) and the slope source `g∇b` of the bottom particles
//! (their own `h_b`, a corrected kernel gradient). They cancel only approximately, so a lake
//! at rest moves (pitfall 7). In the surface-gradient form (after Xia, Liang, Pastor, Zou &
//! Zhuang 2013, "Balancing the source terms in a SPH model for solving the shallow water
//! equations", Adv. Water Resour. 59, and the surface-gradient method of finite volumes)
//! the hydrostatic part of both is written as one gradient of the surface `η = d + b`:
//!
//! ```text
//! dv_i/dt = −g ∇η_i + Π_i − [(v_iᵀ H_i v_i + a'_i·∇b_i) / (1 + |∇b_i|²)] ∇b_i
//! ∇η_i    = L_i Σ_j V_j (η_j − η_i) ∇_iW_ij(h_i),     L_i = (Σ_j V_j ∇_iW_ij ⊗ (x_j − x_i))⁻¹
//! a'_i    = −g ∇η_i + Π_i
//! ```
//!
//! where `Π_i` is the stabilisation (Lax–Friedrichs or artificial viscosity) and the last
//! term is what remains of the bed-following source of §5.3 once its `g∇b` has moved into
//! `−g∇η` (substitute `a = a' + g∇b` into `[(g + vᵀHv + a·∇b)/(1 + |∇b|²)]∇b`). For a flat
//! surface at rest every difference `η_j − η_i` is zero and `v = 0`, so the acceleration is
//! zero to round-off over any bed, including steps and shorelines. A flat surface must also
//! *start* flat: [`balance_masses`] adjusts the initial masses so that the summation depth
//! reproduces the scene's depth at every particle.
//!
//! Wall ghosts carry the particle's own depth and bed (η_g = η_i), so they add no surface
//! difference (a zero normal surface gradient at the wall) but keep their share of the
//! density sum and the stabilisation. Buffer particles of open boundaries are taken to stand
//! on the bed under the particle they interact with (open boundaries sit where the bed is
//! flat in every shipped scene). The price: the difference form conserves linear momentum
//! only approximately (the reference form does so exactly for fluid pairs); flat-bed runs
//! are unaffected because the form is used only with a bed.

use crate::state::{Matrix, Vector};

/// Accumulates `Σ_j V_j (η_j − η_i) ∇_iW_ij(h_i)` and the correction matrix of one particle.
pub struct SurfaceGradient<const D: usize> {
    sum: Vector<D>,
    m: Matrix<D>,
}

impl<const D: usize> Default for SurfaceGradient<D> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const D: usize> SurfaceGradient<D> {
    /// An empty sum.
    #[inline(always)]
    pub fn new() -> Self {
        SurfaceGradient {
            sum: Vector::<D>::zeros(),
            m: Matrix::<D>::zeros(),
        }
    }

    /// Add a neighbour at `rv = x_i − x_j` with kernel gradient `grad = ∇_iW_ij(h_i)`,
    /// volume `vol` and surface difference `d_eta = η_j − η_i`.
    #[inline(always)]
    pub fn add(&mut self, rv: &Vector<D>, grad: &Vector<D>, vol: f64, d_eta: f64) {
        self.sum += grad * (vol * d_eta);
        self.m -= (grad * vol) * rv.transpose();
    }

    /// The corrected gradient `L Σ …`; the uncorrected sum where the correction matrix is
    /// ill-conditioned (`det M < 0.1`: a particle with few neighbours on one side, where the
    /// inverse would amplify noise; in the interior `M ≈ I`).
    #[inline(always)]
    pub fn gradient(&self) -> Vector<D> {
        let det = match D {
            1 => self.m[(0, 0)],
            _ => self.m[(0, 0)] * self.m[(1, 1)] - self.m[(0, 1)] * self.m[(1, 0)],
        };
        if det >= 0.1 {
            match crate::solver::correction(&self.m) {
                Some(l) => l * self.sum,
                None => self.sum,
            }
        } else {
            self.sum
        }
    }
}

/// Where a particle's kernel support is missing, and what lies beyond it.
///
/// The difference form `Σ V_j (η_j − η_i) ∇W` sees only the particles that exist. Inside the
/// water that is all there is; at the edge of the particle cloud the missing side is dry
/// ground. Where that ground lies *above* the particle's surface (a shoreline at rest, the
/// flank of an island) it adds nothing — like the hydrostatic reconstruction of finite
/// volumes, a dry cell higher than the water is a wall — and the difference form is right:
/// still water stays still. Where it lies *below* (a water front over dry land, the side of
/// a released block), the water must fall out onto it, and the difference form sees no drop
/// at all: a block of water over a bed would stand still. There the reference (symmetric)
/// pressure form takes over, whose one-sided kernel sum is that drop and which the dry
/// dam-break validations measure; it also keeps the front's sparse particles apart.
/// [`front_blend`] gives its share.
///
pub struct SupportDeficit<const D: usize> {
    /// `Σ n_j W_ij(h_i)` with `n_j` the neighbour's particle count (1; wall ghosts their mass
    /// over the particle's), the particle itself included.
    pub count: f64,
    /// `Σ n_j ∇_iW_ij(h_i)` (points into the water at an edge).
    pub count_gradient: Vector<D>,
    /// The Shepard sum of volumes `Σ V_j W_ij(h_i)`, the particle itself, its ghosts and
    /// buffer particles included: ≈ 1 for a sound particle distribution, well above 1 where
    /// particles crowd together ([`SupportDeficit::crowd`]).
    pub volume: f64,
}

/// Shepard sum of volumes ([`SupportDeficit::volume`]) up to which a support counts as
/// sound: a lake at rest, a front and a run-up stay below it (at most 1.06 on the Okushiri
/// tank before a collapse).
pub const CROWD_ONSET: f64 = 1.5;
/// Shepard sum of volumes at and above which the crowd weight is 1.
pub const CROWD_FULL: f64 = 3.0;

/// Edge indicator `e` below which a support counts as complete (no front: the interior of
/// a lake at rest on its lattice is at round-off); the front weight grows linearly to 1 at
/// [`FRONT_FULL`].
pub const FRONT_ONSET: f64 = 0.05;
/// Edge indicator `e` at and above which the front weight is 1.
pub const FRONT_FULL: f64 = 0.2;

impl<const D: usize> SupportDeficit<D> {
    /// An empty sum.
    #[inline(always)]
    pub fn new() -> Self {
        SupportDeficit {
            count: 0.0,
            count_gradient: Vector::<D>::zeros(),
            volume: 0.0,
        }
    }

    /// Add the particle itself, of volume `vol`: count 1 at `W(0, h_i)`.
    #[inline(always)]
    pub fn add_self(&mut self, w0: f64, vol: f64) {
        self.count += w0;
        self.volume += vol * w0;
    }

    /// Add a neighbour of particle count `n` and volume `vol` with kernel value `w` and
    /// gradient `grad = ∇_iW_ij(h_i)`.
    #[inline(always)]
    pub fn add(&mut self, n: f64, vol: f64, w: f64, grad: &Vector<D>) {
        self.count += n * w;
        self.count_gradient += grad * n;
        self.volume += vol * w;
    }

    /// The crowd weight in (0, 1], or `None` for a sound support.
    ///
    /// The difference form has no pressure between two particles of equal surface, so
    /// nothing keeps particles apart where they converge (a run-up stopping against rising
    /// ground): they clump, the summation depth of the clump grows, its `h` shrinks until the
    /// support holds the clump alone, which then sees no surface difference and stays
    /// (the balanced Okushiri run: depths of 0.02–1.4 m in water 2 mm deep). The reference
    /// form's symmetric pressure is a repulsion that grows with the depth, so it takes over
    /// where the volumes within the support add up to well over one: from
    /// [`CROWD_ONSET`] linearly to [`CROWD_FULL`].
    #[inline(always)]
    pub fn crowd(&self) -> Option<f64> {
        if self.volume.is_nan() || self.volume <= CROWD_ONSET {
            return None;
        }
        Some(((self.volume - CROWD_ONSET) / (CROWD_FULL - CROWD_ONSET)).min(1.0))
    }

    /// For smoothing length `h`: the front weight in (0, 1], or `None` where the support is
    /// complete.
    #[inline(always)]
    pub fn front(&self, h: f64) -> Option<f64> {
        let e = h * self.count_gradient.norm() / self.count;
        if e.is_nan() || e <= FRONT_ONSET {
            return None;
        }
        Some(((e - FRONT_ONSET) / (FRONT_FULL - FRONT_ONSET)).min(1.0))
    }
}

/// Share of the reference pressure form at an edge particle of front weight `weight`
/// ([`SupportDeficit::front`]), depth `depth` and surface `eta`, whose missing side has dry
/// ground at `bed_out`: `weight·(η − b_out)⁺/d`, at most `weight` (0 where the ground beyond
/// stands above the surface).
#[inline(always)]
pub fn front_blend(weight: f64, depth: f64, eta: f64, bed_out: f64) -> f64 {
    let drop = (eta - bed_out).min(depth);
    if drop <= 0.0 || depth <= 0.0 {
        return 0.0;
    }
    weight * drop / depth
}

impl<const D: usize> Default for SupportDeficit<D> {
    fn default() -> Self {
        Self::new()
    }
}

/// The bed-following slope source `[(g_n + vᵀHv + a·∇b)/(1 + |∇b|²)] ∇b` (SCHEME.md §5.3)
/// for the acceleration `a` summed so far: `g_n = g` in the reference form; `g_n = 0` in the
/// balanced form, whose `−g∇η` already holds the `g∇b` part. The one place all three paths
/// (reference, balanced, the front's blend) compute it.
#[inline(always)]
pub fn slope_source<const D: usize>(
    g_n: f64,
    a: &Vector<D>,
    v: &Vector<D>,
    grad_b: &Vector<D>,
    hess_b: &Matrix<D>,
) -> Vector<D> {
    let hv = hess_b * v;
    let s = (g_n + v.dot(&hv) + a.dot(grad_b)) / (1.0 + grad_b.norm_squared());
    grad_b * s
}

/// The increment of particle `i`'s acceleration from the balanced pressure and bed terms:
/// `−g∇η` less the [`slope_source`] without its `g` for `a' = a_stab − g∇η`, where `a_stab`
/// is the acceleration summed so far (stabilisation only).
#[inline(always)]
pub fn balanced_acceleration<const D: usize>(
    g: f64,
    grad_eta: Vector<D>,
    a_stab: &Vector<D>,
    v: &Vector<D>,
    grad_b: &Vector<D>,
    hess_b: &Matrix<D>,
) -> Vector<D> {
    let pressure = grad_eta * (-g);
    pressure - slope_source(0.0, &(a_stab + pressure), v, grad_b, hess_b)
}

/// The reference form's increment: the symmetric pressure `p_ref` less the
/// [`slope_source`] for `a = a_stab + p_ref`.
#[inline(always)]
pub fn reference_acceleration<const D: usize>(
    g: f64,
    p_ref: Vector<D>,
    a_stab: &Vector<D>,
    v: &Vector<D>,
    grad_b: &Vector<D>,
    hess_b: &Matrix<D>,
) -> Vector<D> {
    p_ref - slope_source(g, &(a_stab + p_ref), v, grad_b, hess_b)
}

/// What [`balance_masses`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MassBalance {
    /// Applications of the summation operator: BiCGSTAB's, then the polishing Jacobi sweeps.
    pub iterations: u32,
    /// Largest remaining `|Σ m W − ρ_target| / ρ_target`.
    pub residual: f64,
    /// Shoreline particles dropped at t = 0 because they would have needed a negative mass.
    pub dropped: usize,
}

/// The summation operator of the initial state, one row per particle: `ρ_i = m_i·self_i +
/// Σ_j m_j w_ij + fixed_i` (self value plus wall ghosts, whose mass is proportional to the
/// particle's own, on the diagonal; fluid neighbours; buffer particles of open boundaries).
pub struct SummationRows {
    /// `W(0, h_i)` plus the ghosts' kernel sum per unit particle mass.
    pub self_weight: Vec<f64>,
    /// `(j, W(r_ij, h_i))` of each particle's fluid neighbours, in a fixed order.
    pub neighbours: Vec<Vec<(u32, f64)>>,
    /// Contributions that do not depend on the fluid masses (buffer particles).
    pub fixed: Vec<f64>,
}

/// Adjust `mass` until the summation depth of `rows` reproduces `target` at every particle,
/// to a relative `tolerance` (largest `|Σ m W − ρ_target| / ρ_target`), in at most `max_iter`
/// iterations (operator applications).
///
/// The system is badly conditioned for short waves (a kernel sum barely sees a mass pattern
/// that alternates from particle to particle), so the multiplicative Jacobi sweep
/// `m_i ← m_i·ρ_target,i/ρ_i` alone gains only about 1 % per sweep there: 2,300 sweeps on the
/// 2-D lake, 3,000 (its cap, residual 5e-9) on Thacker. The masses are therefore first solved
/// with BiCGSTAB on the system scaled by the target rows and the initial masses, with the
/// row sums as a diagonal preconditioner; Jacobi sweeps then polish what it leaves. Every
/// reduction runs over fixed chunks added in order, so the result is the same for any thread
/// count. A mass can come out negative (a shoreline particle whose neighbours alone already
/// give more than its depth); the caller drops such particles and balances again.
pub fn balance_masses(
    rows: &SummationRows,
    target: &[f64],
    mass: &mut [f64],
    tolerance: f64,
    max_iter: u32,
) -> MassBalance {
    use rayon::prelude::*;
    let residual_of = |s: &[f64]| -> f64 {
        s.par_iter()
            .zip(target.par_iter())
            .map(|(s, t)| ((s - t) / t).abs())
            .reduce(|| 0.0, f64::max)
    };
    let mut out = MassBalance::default();
    let krylov_budget = max_iter / 2;
    // BiCGSTAB goes a hundred times below the tolerance where it can: two nearly equal
    // inputs (a scene and its import) then get masses equal to 1e-13, not only sums
    out.iterations = krylov_solve(rows, target, mass, 1e-2 * tolerance, krylov_budget);
    loop {
        let s = summation(rows, mass);
        out.residual = residual_of(&s);
        if out.residual <= tolerance || out.iterations >= max_iter {
            return out;
        }
        if mass.iter().any(|m| *m <= 0.0) {
            // the multiplicative sweep cannot change a sign: the caller drops these
            return out;
        }
        mass.par_iter_mut()
            .zip(s.par_iter().zip(target.par_iter()))
            .for_each(|(m, (s, t))| *m *= t / s);
        out.iterations += 1;
    }
}

/// `Σ_j m_j W_ij` per row, with the self and fixed terms.
fn summation(rows: &SummationRows, m: &[f64]) -> Vec<f64> {
    use rayon::prelude::*;
    (0..m.len())
        .into_par_iter()
        .map(|i| {
            row_sum(rows, i, m[i] * rows.self_weight[i] + rows.fixed[i], |j| {
                m[j]
            })
        })
        .collect()
}

/// `own + Σ_j mass(j) W_ij` over row `i`'s fluid neighbours, in their fixed order.
#[inline]
fn row_sum(rows: &SummationRows, i: usize, own: f64, mass: impl Fn(usize) -> f64) -> f64 {
    let mut s = own;
    for &(j, w) in &rows.neighbours[i] {
        s += mass(j as usize) * w;
    }
    s
}

/// Dot product over fixed chunks added in order: the same bits for any thread count.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    use rayon::prelude::*;
    const CHUNK: usize = 4096;
    let parts: Vec<f64> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(|(x, y)| x.iter().zip(y).map(|(x, y)| x * y).sum::<f64>())
        .collect();
    parts.iter().sum()
}

/// Preconditioned BiCGSTAB (van der Vorst 1992) for the masses: unknowns `y = m / m_start`,
/// rows divided by their target, so the system is `B y = c` with `B_ij = W_ij m_start,j / t_i`
/// and `c_i = 1 − fixed_i / t_i`, and `y = 1` is the start. The preconditioner is `B`'s row
/// sums (what the multiplicative Jacobi sweep divides by). Stops when the scaled residual's
/// largest entry is below `tolerance`, after `budget` operator applications, or on a
/// breakdown; writes the best iterate back to `mass`. Returns the operator applications.
fn krylov_solve(
    rows: &SummationRows,
    target: &[f64],
    mass: &mut [f64],
    tolerance: f64,
    budget: u32,
) -> u32 {
    use rayon::prelude::*;
    let n = mass.len();
    if n == 0 || budget < 2 {
        return 0;
    }
    let start: Vec<f64> = mass.to_vec();
    // B v: the summation of the masses start ∘ v (fixed terms excluded), over the target
    let apply = |v: &[f64]| -> Vec<f64> {
        (0..n)
            .into_par_iter()
            .map(|i| {
                let own = start[i] * v[i] * rows.self_weight[i];
                row_sum(rows, i, own, |j| start[j] * v[j]) / target[i]
            })
            .collect()
    };
    let c: Vec<f64> = (0..n).map(|i| 1.0 - rows.fixed[i] / target[i]).collect();
    let ones = vec![1.0; n];
    let diag = apply(&ones);
    if !diag.iter().all(|d| d.is_finite() && *d > 0.0) {
        return 1;
    }
    let max_abs = |v: &[f64]| v.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let mut y = ones;
    let mut r: Vec<f64> = c.iter().zip(&diag).map(|(c, d)| c - d).collect();
    let mut used = 1u32;
    let mut best = (max_abs(&r), y.clone());
    let r_hat = r.clone();
    let (mut rho, mut alpha, mut omega) = (1.0f64, 1.0f64, 1.0f64);
    let mut v = vec![0.0; n];
    let mut p = vec![0.0; n];
    // Within a hundred times the tolerance, stop when the best true residual has not fallen
    // by a tenth in `STALL_NEAR` applications (the rounding of the sums, about 1e-15). No
    // such rule far above it: there the largest residual is an over-full shoreline
    // particle's, which stays put for hundreds of applications while its mass turns
    // negative (stopping there dropped 244 Thacker particles instead of 170).
    const STALL_NEAR: u32 = 24;
    let mut tenth = (best.0, used);
    while used + 2 <= budget
        && best.0 > tolerance
        && (best.0 > 100.0 * tolerance || used - tenth.1 <= STALL_NEAR)
    {
        let rho_new = dot(&r_hat, &r);
        if rho_new == 0.0 || omega == 0.0 || !rho_new.is_finite() {
            break;
        }
        let beta = (rho_new / rho) * (alpha / omega);
        rho = rho_new;
        for i in 0..n {
            p[i] = r[i] + beta * (p[i] - omega * v[i]);
        }
        let p_pre: Vec<f64> = p.iter().zip(&diag).map(|(p, d)| p / d).collect();
        v = apply(&p_pre);
        let den = dot(&r_hat, &v);
        if den == 0.0 || !den.is_finite() {
            break;
        }
        alpha = rho / den;
        let s_vec: Vec<f64> = r.iter().zip(&v).map(|(r, v)| r - alpha * v).collect();
        let s_pre: Vec<f64> = s_vec.iter().zip(&diag).map(|(s, d)| s / d).collect();
        let t = apply(&s_pre);
        used += 2;
        let tt = dot(&t, &t);
        omega = if tt > 0.0 { dot(&t, &s_vec) / tt } else { 0.0 };
        for i in 0..n {
            y[i] += alpha * p_pre[i] + omega * s_pre[i];
            r[i] = s_vec[i] - omega * t[i];
        }
        let res = max_abs(&r);
        if !res.is_finite() {
            break;
        }
        if res < best.0 {
            // the recursive residual drifts from the true one: check the true one
            let by = apply(&y);
            used += 1;
            let true_res = max_abs(&by.iter().zip(&c).map(|(b, c)| c - b).collect::<Vec<_>>());
            if true_res < best.0 {
                best = (true_res, y.clone());
            }
            if true_res < 0.9 * tenth.0 || tenth.0 > 100.0 * tolerance {
                tenth = (true_res.min(tenth.0), used);
            }
        }
    }
    for (i, m) in mass.iter_mut().enumerate() {
        *m = start[i] * best.1[i];
    }
    used
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::Scaled;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn flat_surface_gives_zero_gradient_and_zero_acceleration_at_rest() {
        let mut s = SurfaceGradient::<2>::new();
        for (k, x) in [(1.0, 0.2), (-0.7, 0.4), (0.1, -0.9)].iter().enumerate() {
            let rv = Vector2::new(x.0, x.1);
            s.add(&rv, &(rv * -(k as f64 + 1.0)), 0.3, 0.0);
        }
        let ge = s.gradient();
        assert_eq!(ge, Vector2::zeros());
        let a = balanced_acceleration(
            9.81,
            ge,
            &Vector2::zeros(),
            &Vector2::zeros(),
            &Vector2::new(0.3, -0.2),
            &Matrix2::new(1.0, 0.1, 0.1, 2.0),
        );
        assert_eq!(a, Vector2::zeros());
    }

    #[test]
    fn linear_surface_gives_its_slope() {
        // a linear η on a jittered lattice (spacing 0.5, h = 0.6: the solver's h/Δx = 1.2):
        // the corrected sum is exact for a linear field wherever the correction applies
        let slope = Vector2::new(0.02, -0.01);
        let (dx, h) = (0.5, 0.6);
        let k = Scaled::new::<2>(h);
        let mut s = SurfaceGradient::<2>::new();
        for a in -3i32..=3 {
            for b in -3i32..=3 {
                if a == 0 && b == 0 {
                    continue;
                }
                let jitter = 0.07 * (((a * 7 + b * 13) % 5) as f64 - 2.0);
                let xj = Vector2::new(a as f64 * dx + jitter, b as f64 * dx - 0.5 * jitter);
                let rv = -xj; // x_i = 0
                let r = rv.norm();
                let grad = rv * (k.slope(r) / r);
                s.add(&rv, &grad, dx * dx, slope.dot(&xj));
            }
        }
        // round-off only (release builds contract to FMA differently from debug builds)
        let err = (s.gradient() - slope).norm();
        assert!(err < 1e-12, "{err:e} from {:?}", s.gradient());
    }

    #[test]
    fn sparse_support_falls_back_to_the_uncorrected_sum() {
        // five neighbours far apart: det M < 0.1, the raw sum is returned (not L·sum)
        let mut s = SurfaceGradient::<2>::new();
        let k = Scaled::new::<2>(1.0);
        let mut raw = Vector2::zeros();
        for x in [
            (0.5, 0.1),
            (-0.6, 0.3),
            (0.2, -0.8),
            (-0.3, -0.4),
            (0.9, 0.9),
        ] {
            let rv = -Vector2::new(x.0, x.1);
            let r = rv.norm();
            let grad = rv * (k.slope(r) / r);
            s.add(&rv, &grad, 0.25, 0.02 * x.0);
            raw += grad * (0.25 * 0.02 * x.0);
        }
        assert_eq!(s.gradient(), raw);
    }

    #[test]
    fn reference_form_takes_over_at_a_front_over_lower_ground_only() {
        // one-sided support: neighbours only at x < 0, as at the edge of a block
        let k = Scaled::new::<2>(0.6);
        let mut d = SupportDeficit::<2>::new();
        d.add_self(k.value(0.0), 0.25);
        for a in 0..=2 {
            for b in -2i32..=2 {
                if a == 0 && b == 0 {
                    continue;
                }
                let rv = Vector2::new(a as f64 * 0.5, b as f64 * 0.5); // x_i − x_j
                let r = rv.norm();
                d.add(1.0, 0.25, k.value(r), &(rv * (k.slope(r) / r)));
            }
        }
        let weight = d.front(0.6).expect("an edge particle");
        assert!(weight > 0.0 && weight <= 1.0);
        // surface 0.1 over a bed at 0 beyond: the reference form takes over in full
        assert_eq!(front_blend(weight, 0.1, 0.1, 0.0), weight);
        // the ground beyond stands above the surface (a shoreline at rest): nothing
        assert_eq!(front_blend(weight, 0.1, 0.1, 0.15), 0.0);
        // half the depth of drop: half the share; a deeper drop than the depth: full
        assert!((front_blend(weight, 0.1, 0.1, 0.05) - 0.5 * weight).abs() < 1e-15);
        assert_eq!(front_blend(weight, 0.1, 0.1, -5.0), weight);
        // a symmetric (full) support: no term
        let mut full = SupportDeficit::<2>::new();
        full.add_self(1.0, 0.5);
        full.add(1.0, 0.5, 0.5, &Vector2::new(0.3, 0.0));
        full.add(1.0, 0.5, 0.5, &Vector2::new(-0.3, 0.0));
        assert!(full.front(0.6).is_none());
    }

    /// Shepard sum of volumes of a square lattice of spacing `dx` around a particle with
    /// smoothing length `h`, each volume `vol`.
    fn lattice_volume(dx: f64, h: f64, vol: f64) -> SupportDeficit<2> {
        let k = Scaled::new::<2>(h);
        let mut d = SupportDeficit::<2>::new();
        d.add_self(k.value(0.0), vol);
        let n = (2.0 * h / dx).ceil() as i32;
        for a in -n..=n {
            for b in -n..=n {
                if a == 0 && b == 0 {
                    continue;
                }
                let rv = Vector2::new(a as f64 * dx, b as f64 * dx);
                let r = rv.norm();
                if r < 2.0 * h {
                    d.add(1.0, vol, k.value(r), &(rv * (k.slope(r) / r)));
                }
            }
        }
        d
    }

    #[test]
    fn crowd_weight_is_zero_on_a_sound_lattice_and_grows_where_particles_crowd() {
        // the scenes' lattice: h = 1.2 Δx, each particle's volume Δx²
        let sound = lattice_volume(0.1, 0.12, 0.01);
        assert!((sound.volume - 1.0).abs() < 0.02, "{}", sound.volume);
        assert!(sound.crowd().is_none());
        // the same neighbours each claiming twice their share of the area: half-way weight
        let crowded = lattice_volume(0.1, 0.12, 0.0225);
        let w = crowded.crowd().expect("crowded");
        assert!((w - (crowded.volume - CROWD_ONSET) / (CROWD_FULL - CROWD_ONSET)).abs() < 1e-15);
        assert!(w > 0.3 && w < 0.7, "{w}");
        // four times: full weight
        assert_eq!(lattice_volume(0.1, 0.12, 0.04).crowd(), Some(1.0));
    }

    /// Three particles in a row, neighbours weighted 0.2, self 0.6.
    fn three_in_a_row() -> SummationRows {
        SummationRows {
            self_weight: vec![0.6; 3],
            neighbours: vec![vec![(1, 0.2)], vec![(0, 0.2), (2, 0.2)], vec![(1, 0.2)]],
            fixed: vec![0.0; 3],
        }
    }

    #[test]
    fn masses_reproduce_the_target_summation() {
        let rows = three_in_a_row();
        let target = [1.0, 1.1, 1.3];
        let mut m = vec![1.0; 3];
        let r = balance_masses(&rows, &target, &mut m, 1e-13, 500);
        assert!(r.residual <= 1e-13, "{r:?}");
        let s0 = m[0] * 0.6 + m[1] * 0.2;
        assert!((s0 - 1.0).abs() < 1e-12);
    }

    /// The summation rows of a periodic `n × n` lattice (spacing 1, h = 1.2, the solver's
    /// ratio): the short waves of this operator are what the Jacobi sweep alone is slow on.
    fn lattice_rows(n: usize) -> SummationRows {
        let h = 1.2;
        let mut neighbours = vec![Vec::new(); n * n];
        for a in 0..n {
            for b in 0..n {
                for da in -3i64..=3 {
                    for db in -3i64..=3 {
                        let r = ((da * da + db * db) as f64).sqrt();
                        let w = crate::kernel::w::<2>(r, h);
                        if (da, db) == (0, 0) || w <= 0.0 {
                            continue;
                        }
                        let j = (a as i64 + da).rem_euclid(n as i64) as usize * n
                            + (b as i64 + db).rem_euclid(n as i64) as usize;
                        neighbours[a * n + b].push((j as u32, w));
                    }
                }
            }
        }
        SummationRows {
            self_weight: vec![crate::kernel::w0::<2>(h); n * n],
            neighbours,
            fixed: vec![0.0; n * n],
        }
    }

    #[test]
    fn short_waves_balance_in_a_few_hundred_iterations_the_same_for_any_thread_count() {
        let n = 40;
        let rows = lattice_rows(n);
        // a smooth depth plus a checkerboard of 1 part in 1000 (the slowest wave)
        let target: Vec<f64> = (0..n * n)
            .map(|k| {
                let (a, b) = (k / n, k % n);
                let sign = if (a + b) % 2 == 0 { 1.0 } else { -1.0 };
                1.0 + 0.1 * (a as f64 * 0.3).sin() + 1e-3 * sign
            })
            .collect();
        let solve = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut m = vec![1.0; n * n];
                let r = balance_masses(&rows, &target, &mut m, 1e-13, 3000);
                (r, m)
            })
        };
        let (r1, m1) = solve(1);
        let (r2, m2) = solve(2);
        assert!(r1.residual <= 1e-13, "{r1:?}");
        // the multiplicative Jacobi sweep alone, for comparison
        let mut m = vec![1.0; n * n];
        let mut sweeps = 0;
        loop {
            let s = summation(&rows, &m);
            let res = s
                .iter()
                .zip(&target)
                .map(|(s, t)| ((s - t) / t).abs())
                .fold(0.0, f64::max);
            if res <= 1e-13 || sweeps == 20_000 {
                break;
            }
            for k in 0..m.len() {
                m[k] *= target[k] / s[k];
            }
            sweeps += 1;
        }
        eprintln!(
            "{} iterations against {sweeps} Jacobi sweeps",
            r1.iterations
        );
        assert!(r1.iterations * 5 < sweeps, "{r1:?} against {sweeps} sweeps");
        assert_eq!(r1, r2);
        assert!(m1.iter().zip(&m2).all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn a_particle_its_neighbours_overfill_gets_a_negative_mass() {
        // the middle particle's target is below what its neighbours alone give it
        let rows = three_in_a_row();
        let target = [1.0, 0.1, 1.0];
        let mut m = vec![1.0; 3];
        balance_masses(&rows, &target, &mut m, 1e-13, 500);
        assert!(m[1] < 0.0, "{m:?}");
    }
}
