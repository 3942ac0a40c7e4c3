//! The parts a scene can switch on.
//!
//! A run's model is chosen once, in [`crate::Solver::new`]. The stabilisation is a type and
//! MUSCL a `const bool` of the two pair sweeps (acceleration; Ω and gradients), the only code
//! monomorphised per model. Bed, friction, walls and open boundaries are run-time flags of
//! [`ModelChoice`] tested once per stage or per particle, never per pair, so a flat,
//! frictionless, wall-less scene still runs none of their sweeps and allocates none of
//! their arrays.

use crate::params::Stabilisation;

/// Stabilisation of the pair interaction (the Π term, or the Riemann pressure).
pub trait StabilisationTerm: Copy + Send + Sync + 'static {
    /// Whether the pair pressure comes from the two-shock Riemann solver (Π is then zero).
    const RIEMANN: bool;
    /// The term's value for a run (its coefficients come from the scene's choice).
    fn from_choice(choice: Stabilisation) -> Self;
    /// Π for a pair with reconstructed velocity jump projected on `r`: `s = r_ij·(v_R − v_L)`.
    fn pi(&self, s: f64, r2: f64, c_bar: f64, h_bar: f64, rho_bar: f64) -> f64;
}

/// Monaghan's artificial viscosity without the quadratic term, on approaching pairs only.
#[derive(Clone, Copy, Debug)]
pub struct ArtificialViscosity {
    /// Coefficient α.
    pub alpha: f64,
}

impl StabilisationTerm for ArtificialViscosity {
    const RIEMANN: bool = false;
    fn from_choice(choice: Stabilisation) -> Self {
        match choice {
            Stabilisation::ArtificialViscosity { alpha } => ArtificialViscosity { alpha },
            _ => unreachable!("the step was chosen for artificial viscosity"),
        }
    }
    #[inline(always)]
    fn pi(&self, s: f64, r2: f64, c_bar: f64, h_bar: f64, rho_bar: f64) -> f64 {
        if s < 0.0 {
            // η² = 0.01 h̄² (the reference fixes η from the initial h_max, SCHEME.md §14 item 9;
            // here it follows the pair's own h so it keeps its meaning as h grows).
            let eta2 = 0.01 * h_bar * h_bar;
            -self.alpha * c_bar * h_bar * s / ((r2 + eta2) * rho_bar)
        } else {
            0.0
        }
    }
}

/// Lax–Friedrichs flux (Ata & Soulaimani 2005), on every pair.
#[derive(Clone, Copy, Debug)]
pub struct LaxFriedrichs;

impl StabilisationTerm for LaxFriedrichs {
    const RIEMANN: bool = false;
    fn from_choice(_: Stabilisation) -> Self {
        LaxFriedrichs
    }
    #[inline(always)]
    fn pi(&self, s: f64, r2: f64, c_bar: f64, h_bar: f64, rho_bar: f64) -> f64 {
        let eta2 = 0.01 * h_bar * h_bar;
        -c_bar * s / (rho_bar * (r2 + eta2).sqrt())
    }
}

/// Toro's two-shock approximate Riemann solver (called "Balsara" in the reference file names).
#[derive(Clone, Copy, Debug)]
pub struct TwoShockRiemann;

impl StabilisationTerm for TwoShockRiemann {
    const RIEMANN: bool = true;
    fn from_choice(_: Stabilisation) -> Self {
        TwoShockRiemann
    }
    #[inline(always)]
    fn pi(&self, _: f64, _: f64, _: f64, _: f64, _: f64) -> f64 {
        0.0
    }
}

/// Star-region depth of the two-shock approximation for left/right depths and normal velocities.
///
/// Left is the neighbour `j`, right the particle `i`, the normal points from `j` to `i`
/// (SCHEME.md §4.6, with the run's own `g`: the reference hard-codes 9.806).
#[inline(always)]
pub fn two_shock_depth(g: f64, d_l: f64, d_r: f64, u_l: f64, u_r: f64) -> f64 {
    if d_l <= 0.0 || d_r <= 0.0 {
        return 0.0;
    }
    let c_l = (g * d_l).sqrt();
    let c_r = (g * d_r).sqrt();
    let guess = 0.5 * (c_l + c_r) + 0.25 * (u_l - u_r);
    if guess <= 0.0 {
        return 0.0; // the two rarefactions open a dry gap
    }
    let d0 = guess * guess / g;
    let g_l = (0.5 * g * (d0 + d_l) / (d0 * d_l)).sqrt();
    let g_r = (0.5 * g * (d0 + d_r) / (d0 * d_r)).sqrt();
    ((g_l * d_l + g_r * d_r + u_l - u_r) / (g_l + g_r)).max(0.0)
}

/// The combination of parts a scene asked for, as plain data (what [`crate::Solver::new`] matches on).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelChoice {
    /// Stabilisation option.
    pub stabilisation: Stabilisation,
    /// MUSCL reconstruction on/off.
    pub muscl: bool,
    /// Bed from bottom particles (`false`: flat bed, no bed code).
    pub bed: bool,
    /// Manning friction on/off.
    pub friction: bool,
    /// Closed boundaries (virtual wall particles) on/off.
    pub walls: bool,
    /// Open boundaries (buffer zones) on/off.
    pub open: bool,
    /// Well-balanced surface-gradient form of the pressure and bed terms (only with a bed).
    pub balanced: bool,
    /// The bed read from a lattice of precomputed sums where it is accurate (only with a bed;
    /// see [`crate::Params::bed_lattice`]).
    pub bed_lattice: bool,
    /// The bed read from its formula at each fluid particle (only with a bed; see
    /// [`crate::Params::exact_bed`]).
    pub exact_bed: bool,
    /// 2-D splitting that turns each hexagon away from the particles around it
    /// ([`crate::refine::SplitOrientation::Spread`]).
    pub split_spread: bool,
    /// A refined run whose scatter depth solve picks each pass's particles by exact
    /// distances ([`crate::refine::ScatterActiveSet::Exact`]).
    pub scatter_exact: bool,
}

impl ModelChoice {
    /// A short tag naming the model, stored in checkpoints so a checkpoint is never resumed
    /// under a different model.
    pub fn tag(&self, dim: usize) -> String {
        let stab = match self.stabilisation {
            Stabilisation::ArtificialViscosity { .. } => "av",
            Stabilisation::LaxFriedrichs => "lf",
            Stabilisation::TwoShockRiemann => "riemann",
        };
        // `/open=1` only when on, so tags of models without open boundaries (and their
        // checkpoints) are those of earlier versions
        let open = if self.open { "/open=1" } else { "" };
        // `/wb=1` only for the well-balanced bed, so a checkpoint of the reference bed terms
        // (all earlier versions) is never resumed under the surface-gradient form
        let wb = if self.balanced { "/wb=1" } else { "" };
        // `/lattice=1` only for the bed lattice, so a checkpoint of the direct bed sums (all
        // earlier versions) is resumed with them
        let lattice = if self.bed_lattice { "/lattice=1" } else { "" };
        // `/spread=1` only for the spread hexagons, so a checkpoint of a refined run of an
        // earlier version (hexagons turned to the flow) is resumed with them
        let spread = if self.split_spread { "/spread=1" } else { "" };
        // `/exact=1` only for a bed read from its formula, so a checkpoint of the summed bed
        // (all earlier versions) is resumed with the sums
        let exact = if self.exact_bed { "/exact=1" } else { "" };
        // `/active=1` only for a refined run with the exact active set, so a checkpoint of a
        // refined run of an earlier version (the list rows) is resumed with them
        let active = if self.scatter_exact { "/active=1" } else { "" };
        format!(
            "swe-sph/{dim}d/{stab}/muscl={}/bed={}/friction={}/walls={}{open}{wb}{lattice}{spread}{exact}{active}",
            self.muscl as u8, self.bed as u8, self.friction as u8, self.walls as u8
        )
    }
}
