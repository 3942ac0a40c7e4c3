//! The complete time-dependent state of a run: everything a later step depends on.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// A position or velocity in `D` dimensions.
pub type Vector<const D: usize> = SVector<f64, D>;
/// A `D × D` matrix (bed Hessian).
pub type Matrix<const D: usize> = SMatrix<f64, D, D>;

/// Fluid particles as a structure of arrays; index `i` is one particle in every array.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Fluid<const D: usize> {
    /// Stable particle identifier (assigned at build time, survives removal of others).
    pub id: Vec<u64>,
    /// Position `x^n`.
    pub x: Vec<Vector<D>>,
    /// Velocity at the integer level `v^n`.
    pub v: Vec<Vector<D>>,
    /// Velocity at the half level `v^{n−½}` (leap-frog).
    pub v_half: Vec<Vector<D>>,
    /// Mass (kg).
    pub mass: Vec<f64>,
    /// Area density `ρ = ρw·d` (kg/m² in 2-D, kg/m in 1-D).
    pub rho: Vec<f64>,
    /// Smoothing length `h`.
    pub h: Vec<f64>,
    /// Reference smoothing length `h0` of `h = h0 (ρ0/ρ)^(1/D)`.
    pub h0: Vec<f64>,
    /// Reference density `ρ0` of the same relation.
    pub rho0: Vec<f64>,
    /// `α = −Σ m_j r W'(r, h_i)`; the grad-h factor is `Ω = α/(Dρ)`.
    pub alpha: Vec<f64>,
    /// Bed elevation at the particle.
    pub bed: Vec<f64>,
    /// Bed gradient at the particle (zero on a flat bed).
    pub bed_grad: Vec<Vector<D>>,
    /// Bed Hessian at the particle (curvature term of the slope source).
    pub bed_hess: Vec<Matrix<D>>,
    /// Manning coefficient at the particle.
    pub manning: Vec<f64>,
    /// MUSCL gradients of the velocity components: column `c` of `grad_v[i]` is `∇v_c`
    /// (empty without MUSCL).
    pub grad_v: Vec<Matrix<D>>,
    /// MUSCL gradient of depth (only for the Riemann solver with MUSCL; empty otherwise).
    pub grad_d: Vec<Vector<D>>,
}

impl<const D: usize> Fluid<D> {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no particles left.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Keep only the particles for which `keep[i]` is true, in order, in every array.
    pub fn retain(&mut self, keep: &[bool]) {
        fn filter<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            if v.is_empty() {
                return;
            }
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                keep[k - 1]
            });
        }
        filter(&mut self.id, keep);
        filter(&mut self.x, keep);
        filter(&mut self.v, keep);
        filter(&mut self.v_half, keep);
        filter(&mut self.mass, keep);
        filter(&mut self.rho, keep);
        filter(&mut self.h, keep);
        filter(&mut self.h0, keep);
        filter(&mut self.rho0, keep);
        filter(&mut self.alpha, keep);
        filter(&mut self.bed, keep);
        filter(&mut self.bed_grad, keep);
        filter(&mut self.bed_hess, keep);
        filter(&mut self.manning, keep);
        filter(&mut self.grad_v, keep);
        filter(&mut self.grad_d, keep);
    }

    /// Append one particle with `h = h0` and `ρ0 = ρ` (the state of a particle that enters
    /// through an open boundary). Derived arrays (α, bed fields, MUSCL gradients) that are
    /// in use get a zero entry; the solver recomputes them before they are read.
    #[allow(clippy::too_many_arguments)]
    pub fn push_particle(
        &mut self,
        id: u64,
        x: Vector<D>,
        v: Vector<D>,
        v_half: Vector<D>,
        mass: f64,
        rho: f64,
        h0: f64,
    ) {
        let n = self.len();
        self.id.push(id);
        self.x.push(x);
        self.v.push(v);
        self.v_half.push(v_half);
        self.mass.push(mass);
        self.rho.push(rho);
        self.h.push(h0);
        self.h0.push(h0);
        self.rho0.push(rho);
        fn grow<T: Clone>(v: &mut Vec<T>, n: usize, zero: T) {
            if n > 0 && v.len() == n {
                v.push(zero);
            }
        }
        grow(&mut self.alpha, n, 0.0);
        grow(&mut self.bed, n, 0.0);
        grow(&mut self.bed_grad, n, Vector::<D>::zeros());
        grow(&mut self.bed_hess, n, Matrix::<D>::zeros());
        grow(&mut self.manning, n, 0.0);
        grow(&mut self.grad_v, n, Matrix::<D>::zeros());
        grow(&mut self.grad_d, n, Vector::<D>::zeros());
    }
}

/// Bottom particles carrying the bed (fixed for the run).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BottomParticles<const D: usize> {
    /// Position.
    pub x: Vec<Vector<D>>,
    /// Bed elevation.
    pub elevation: Vec<f64>,
    /// Manning coefficient.
    pub manning: Vec<f64>,
    /// Own smoothing length `h_b`.
    pub h: Vec<f64>,
    /// Area (2-D) or length (1-D) the particle stands for.
    pub area: Vec<f64>,
}

impl<const D: usize> BottomParticles<D> {
    /// Number of bottom particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// Why a particle was removed from the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum RemovalCause {
    /// It left the domain box.
    LeftDomain,
    /// Its smoothing length exceeded the cap (near-dry blow-up).
    HCap,
    /// No bottom particle reaches it any more.
    NoBedSupport,
}

/// Exact book-keeping of mass that left the run, per cause.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MassLedger {
    /// Mass removed by leaving the domain and the number of particles.
    pub left_domain: (f64, u64),
    /// Mass removed by the h cap and the number of particles.
    pub h_cap: (f64, u64),
    /// Mass removed for lack of bed support and the number of particles.
    pub no_bed: (f64, u64),
}

impl MassLedger {
    /// Record one removed particle.
    pub fn record(&mut self, cause: RemovalCause, mass: f64) {
        let slot = match cause {
            RemovalCause::LeftDomain => &mut self.left_domain,
            RemovalCause::HCap => &mut self.h_cap,
            RemovalCause::NoBedSupport => &mut self.no_bed,
        };
        slot.0 += mass;
        slot.1 += 1;
    }

    /// Total mass removed so far.
    pub fn removed_mass(&self) -> f64 {
        self.left_domain.0 + self.h_cap.0 + self.no_bed.0
    }

    /// Total number of particles removed so far.
    pub fn removed_count(&self) -> u64 {
        self.left_domain.1 + self.h_cap.1 + self.no_bed.1
    }
}

/// Everything needed to continue a run to the same bits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State<const D: usize> {
    /// Fluid particles.
    pub fluid: Fluid<D>,
    /// Bottom particles; `None` for a flat bed (no bed code runs).
    pub bottom: Option<BottomParticles<D>>,
    /// Virtual wall particles; `None` when the scene has no closed boundary (no wall code runs).
    #[serde(default)]
    pub walls: Option<crate::walls::Walls<D>>,
    /// Elevation of a flat bed (used when `bottom` is `None`).
    pub flat_elevation: f64,
    /// Simulated time (s).
    pub time: f64,
    /// Number of completed steps.
    pub step: u64,
    /// The previous time step `Δt^{n−1}` (0 before the first step: the first kick is a half kick).
    pub dt_prev: f64,
    /// Index `k` of the next output time `k·interval`.
    pub next_output: u64,
    /// Mass removed so far, per cause.
    pub ledger: MassLedger,
    /// Total fluid mass at the start of the run (for the conservation check).
    pub initial_mass: f64,
    /// Open boundaries and their buffer particles; `None` when the scene has none (no buffer
    /// code runs). Last field, read tolerantly: checkpoints written before open boundaries
    /// existed end before it and load with `None`.
    #[serde(default, deserialize_with = "crate::open::tolerant_tail")]
    pub open: Option<crate::open::OpenBoundaries<D>>,
    /// Splitting/merging reference values and ledger; `None` when the scene has no
    /// refinement. Read tolerantly like `open`: checkpoints of format version 1 end before it.
    #[serde(default, deserialize_with = "crate::open::tolerant_tail")]
    pub refinement: Option<crate::refine::RefinementLog>,
}

impl<const D: usize> State<D> {
    /// A state at t = 0 holding only `fluid`: no bottom particles, walls, open boundaries or
    /// refinement, a flat bed at 0, an empty ledger, the first output next. For tests and
    /// tools that set up a few particles by hand; override fields with `..State::at_start(f)`.
    pub fn at_start(fluid: Fluid<D>) -> Self {
        State {
            fluid,
            bottom: None,
            walls: None,
            open: None,
            refinement: None,
            flat_elevation: 0.0,
            time: 0.0,
            step: 0,
            dt_prev: 0.0,
            next_output: 1,
            ledger: Default::default(),
            initial_mass: 0.0,
        }
    }

    /// Total mass of the fluid particles still in the run.
    pub fn total_mass(&self) -> f64 {
        self.fluid.mass.iter().sum()
    }

    /// Mass the splits and merges added by rounding (zero up to round-off; 0 without refinement).
    pub fn refinement_residual(&self) -> f64 {
        self.refinement
            .as_ref()
            .map_or(0.0, |r| r.split_residual + r.merge_residual)
    }

    /// Depth `d = ρ/ρw` of particle `i`.
    pub fn depth(&self, i: usize, rho_w: f64) -> f64 {
        self.fluid.rho[i] / rho_w
    }

    /// Bed elevation under particle `i`.
    pub fn bed_at(&self, i: usize) -> f64 {
        self.fluid.bed[i]
    }
}
