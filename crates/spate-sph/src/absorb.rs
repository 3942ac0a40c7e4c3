//! Film particles overrun by deeper water, absorbed by a neighbour.
//!
//! Still water over a bed is laid on a lattice, and at a shoreline the lattice particles stand
//! in a film a fraction of a millimetre deep: their masses are 1/100–1/1000 of a particle's
//! a few spacings out (the Okushiri tank: 2e-5–4e-4 kg against 0.047 kg). When a wave runs
//! up over them, their summation depth becomes the wave's, and with `h = h0 (ρ0/ρ)^(1/D)` a
//! particle that light has a support far smaller than its neighbours': its `h` sinks to the
//! floor (`h0/10` in 2-D) and its Courant limit holds the whole run at a tenth of its time
//! step (Okushiri's run-up from t ≈ 12 s: particles 2–14 cm deep at `h = 2.2 mm`, Δt 4e-4 to
//! 7e-4 s against 5.8e-3 s). The water of such a particle is the wave's water now; the
//! particle carries a mass too small to resolve anything at its neighbours' scale.
//!
//! So after the drift a particle whose predicted `h` has fallen below
//! [`OVERRUN_H_RATIO`] times its reference `h0` (in 2-D: a density 16 times its reference
//! one) is absorbed by its nearest neighbour within that neighbour's support `2h` that is not
//! itself overrun and is at least [`MASS_RATIO`] times as heavy (particles alike in mass,
//! compressed together, are kept: their `h` is their spacing): the mass and momentum are added to the neighbour, which keeps its place
//! (so no absorption can move a particle across a wall) and its `h0`, its `ρ0` scaled with its
//! mass (so `h` keeps its relation to the mass). A particle with no such neighbour stays.
//! Candidates and targets are found independently per particle, and the absorptions run in
//! index order: the same bits for any thread count, and nothing to checkpoint.
//!
//! The reference code keeps such particles; `numerics.film_absorption: false` does too.

use crate::neighbours::CellGrid;
use crate::solver::h_of_rho;
use crate::state::State;
use crate::PAR_GRAIN;
use rayon::prelude::*;

/// A particle is overrun when its predicted `h` is below this fraction of its `h0`.
pub const OVERRUN_H_RATIO: f64 = 0.25;
/// An overrun particle is absorbed only by a neighbour at least this many times heavier: a
/// sheet piled up against a wall is compressed as much, but its particles are alike, stand
/// as close together as their `h` says, and are kept (a 1 cm film into a wall lost 1,444 of
/// its 1,581 particles without this). At 10, and a third of them at 4, the film particles
/// jammed on the Okushiri tank's wall stayed: their sound neighbours are film particles only
/// 2–4 times heavier (docs/benchmarks.md, nineteenth session).
pub const MASS_RATIO: f64 = 2.0;

/// Absorb every overrun particle of `st` into its nearest sound neighbour (see the module
/// documentation). `rho_pred` is the predicted density, one entry per particle, kept in step
/// with the arrays. Returns the number of particles absorbed (each one fewer in the run).
pub fn absorb_overrun<const D: usize>(st: &mut State<D>, rho_pred: &mut Vec<f64>) -> u32 {
    let f = &st.fluid;
    let n = f.len();
    let overrun: Vec<bool> = (0..n)
        .into_par_iter()
        .with_min_len(PAR_GRAIN)
        .map(|i| h_of_rho::<D>(f.h0[i], f.rho0[i], rho_pred[i]) < OVERRUN_H_RATIO * f.h0[i])
        .collect();
    let candidates: Vec<usize> = (0..n).filter(|&i| overrun[i]).collect();
    if candidates.is_empty() || candidates.len() == n {
        return 0;
    }
    // the widest support among the possible targets bounds the search
    let reach = 2.0
        * (0..n)
            .filter(|&j| !overrun[j])
            .map(|j| f.h[j])
            .fold(0.0, f64::max);
    let grid = CellGrid::build(&f.x, reach);
    // nearest sound particle whose support holds the candidate (ties: lower index)
    let targets: Vec<Option<usize>> = candidates
        .par_iter()
        .map(|&i| {
            let mut best = (f64::INFINITY, usize::MAX);
            grid.for_each_candidate(&f.x[i], reach, |j| {
                if overrun[j] || f.mass[j] < MASS_RATIO * f.mass[i] {
                    return;
                }
                let r2 = (f.x[i] - f.x[j]).norm_squared();
                let support = 2.0 * f.h[j];
                if r2 < support * support && (r2 < best.0 || (r2 == best.0 && j < best.1)) {
                    best = (r2, j);
                }
            });
            (best.1 != usize::MAX).then_some(best.1)
        })
        .collect();
    let fl = &mut st.fluid;
    let mut keep = vec![true; n];
    let mut absorbed = 0u32;
    for (&i, target) in candidates.iter().zip(&targets) {
        let Some(j) = *target else { continue };
        let (mi, mj) = (fl.mass[i], fl.mass[j]);
        let m = mj + mi;
        fl.v[j] = (fl.v[j] * mj + fl.v[i] * mi) / m;
        fl.v_half[j] = (fl.v_half[j] * mj + fl.v_half[i] * mi) / m;
        fl.rho0[j] *= m / mj;
        fl.mass[j] = m;
        keep[i] = false;
        absorbed += 1;
    }
    if absorbed > 0 {
        fl.retain(&keep);
        crate::solver::retain_vec(rho_pred, &keep);
    }
    absorbed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::{Fluid, Vector};

    /// Two lattice particles 10 cm deep and a film particle between them, its predicted
    /// density `ratio` times its reference one.
    fn scene(ratio: f64) -> (State<2>, Vec<f64>) {
        let mut f = Fluid::<2>::default();
        let (h0, rho) = (0.012, 100.0);
        let m = rho * 1e-4; // Δx = 1 cm
        let v = |u: f64| Vector::<2>::new(u, 0.0);
        f.push_particle(1, Vector::<2>::new(0.0, 0.0), v(1.0), v(1.0), m, rho, h0);
        // the film particle, 4 mm from the second and 6 mm from the first
        f.push_particle(
            2,
            Vector::<2>::new(0.006, 0.0),
            v(3.0),
            v(2.0),
            m / 200.0,
            0.5,
            h0,
        );
        f.push_particle(3, Vector::<2>::new(0.010, 0.0), v(0.0), v(0.5), m, rho, h0);
        let rho_pred = vec![rho, 0.5 * ratio, rho];
        (State::at_start(f), rho_pred)
    }

    #[test]
    fn an_overrun_film_particle_goes_to_its_nearest_sound_neighbour_with_its_mass_and_momentum() {
        let (mut st, mut rho_pred) = scene(200.0);
        let (m_before, p_before) = (
            st.total_mass(),
            (0..3).fold(Vector::<2>::zeros(), |p, i| {
                p + st.fluid.v[i] * st.fluid.mass[i]
            }),
        );
        let (m3, rho0_3) = (st.fluid.mass[2], st.fluid.rho0[2]);
        assert_eq!(absorb_overrun(&mut st, &mut rho_pred), 1);
        let f = &st.fluid;
        assert_eq!(
            f.id,
            vec![1, 3],
            "the film particle joins the nearer particle"
        );
        assert_eq!(rho_pred.len(), 2);
        assert!((st.total_mass() - m_before).abs() <= 1e-15 * m_before);
        let p_after = f.v[0] * f.mass[0] + f.v[1] * f.mass[1];
        assert!((p_after - p_before).norm() <= 1e-15 * p_before.norm());
        // the target keeps its place and h0; ρ0 grows with the mass, so the relation
        // h = h0 (ρ0/ρ)^(1/2) holds for the new mass
        assert_eq!(f.x[1], Vector::<2>::new(0.010, 0.0));
        assert!((f.rho0[1] / rho0_3 - f.mass[1] / m3).abs() < 1e-15);
        let v_half = (0.5 * m3 + 2.0 * m3 / 200.0) / (m3 + m3 / 200.0);
        assert!((f.v_half[1][0] - v_half).abs() < 1e-15);
    }

    #[test]
    fn a_film_particle_only_compressed_a_little_stays() {
        // predicted h at 0.26 h0 (ρ/ρ0 = 14.8): not overrun
        let (mut st, mut rho_pred) = scene(1.0 / (0.26f64 * 0.26));
        assert_eq!(absorb_overrun(&mut st, &mut rho_pred), 0);
        assert_eq!(st.fluid.len(), 3);
        // nor one as heavy as its neighbours (a compressed sheet), however compressed
        let (mut st, mut rho_pred) = scene(200.0);
        st.fluid.mass[1] = 0.6 * st.fluid.mass[0];
        assert_eq!(absorb_overrun(&mut st, &mut rho_pred), 0);
        // nor one whose only neighbours are overrun too, or out of their reach
        let (mut st, mut rho_pred) = scene(200.0);
        st.fluid.x[0] = Vector::<2>::new(-1.0, 0.0);
        st.fluid.x[2] = Vector::<2>::new(1.0, 0.0);
        assert_eq!(absorb_overrun(&mut st, &mut rho_pred), 0);
    }
}
