//! Splitting and merging on hand-made states: daughter pattern and weights, exact mass, the
//! family velocity correction, the particle budget, mutual-nearest merging and the merged h.

use spate_sph::kernel::{w, w0};
use spate_sph::refine::*;
use spate_sph::{Fluid, RefinementLog, State, Vector};

#[test]
fn optimal_weight_2d_is_the_reference_value() {
    let lv = vertex_weight::<2>(0.4, 0.9);
    assert!((lv - 0.136882287617319).abs() < 2e-5, "λ_v = {lv}");
    let lc = 1.0 - 6.0 * lv;
    assert!((lc - 0.178705766141917).abs() < 1.2e-4, "λ_c = {lc}");
}

#[test]
fn optimal_weight_1d() {
    let lv = vertex_weight::<1>(0.4, 0.9);
    eprintln!("1-D λ_v = {lv:.6}, λ_c = {:.6}", 1.0 - 2.0 * lv);
    // the least-squares weight on the line, documented in the module and the scene docs
    assert!((lv - 0.217519).abs() < 1e-5, "λ_v = {lv}");
    assert!(1.0 - 2.0 * lv > 0.0);
}

fn one_particle_state(v: Vector<2>) -> State<2> {
    let mut f = Fluid::<2>::default();
    f.push_particle(0, Vector::<2>::zeros(), v, v, 1.0, 100.0, 0.12);
    f.alpha.push(0.0);
    let mut log = RefinementLog::new(0.12, 1.0, 1.0);
    log.reference_area = 0.001;
    State {
        initial_mass: 1.0,
        refinement: Some(log),
        ..State::at_start(f)
    }
}

fn refinement_everywhere() -> Refinement {
    Refinement {
        grid_origin: vec![-1.0, -1.0],
        grid_spacing: vec![0.1, 0.1],
        grid_end: vec![1.0, 1.0],
        split: Some(SplitParams {
            eta: 0.4,
            alpha: 0.9,
            limits: AreaLimits::Everywhere(0.9),
            min_depth: 0.0,
            min_mass: 0.0,
            vertex_weight: 0.136882287617319,
            orientation: SplitOrientation::Spread,
        }),
        merge: None,
        max_particles: 100,
        active_set: ScatterActiveSet::Exact,
    }
}

/// Smallest distance between daughters of different families, in units of the mothers' `h`.
fn closest_cousins(st: &State<2>, fams: &[Family<2>], h: f64) -> f64 {
    let mut best = f64::INFINITY;
    for (a, fa) in fams.iter().enumerate() {
        for fb in &fams[a + 1..] {
            for &i in &fa.members {
                for &j in &fb.members {
                    best = best.min((st.fluid.x[i] - st.fluid.x[j]).norm() / h);
                }
            }
        }
    }
    best
}

/// Two mothers 0.83 h apart (a lattice at h = 1.2 Δx) in a flow along the line joining them:
/// turned to the flow (the reference), a vertex of each lands 0.033 h from the other's; spread,
/// every daughter of one family stays at least 0.15 h from the other's.
#[test]
fn neighbouring_mothers_in_a_flow_get_hexagons_that_do_not_meet() {
    let v = Vector::<2>::new(1.0, 0.0);
    let two = || {
        let mut st = one_particle_state(v);
        st.fluid
            .push_particle(1, Vector::<2>::new(0.1, 0.0), v, v, 1.0, 100.0, 0.12);
        st.fluid.alpha.push(0.0);
        st
    };
    let mut gaps = Vec::new();
    for orientation in [SplitOrientation::Velocity, SplitOrientation::Spread] {
        let mut r = refinement_everywhere();
        if let Some(sp) = r.split.as_mut() {
            sp.orientation = orientation;
        }
        let mut st = two();
        let mut rho_pred = vec![100.0; 2];
        let fams = split(&r, 1000.0, &mut st, &mut rho_pred, &[]).expect("within budget");
        assert_eq!(fams.len(), 2);
        assert_eq!(st.fluid.len(), 14);
        // every vertex daughter at ε h from its centre, whatever the turn
        for fam in &fams {
            for &k in &fam.members[1..] {
                let d = (st.fluid.x[k] - st.fluid.x[fam.members[0]]).norm();
                assert!((d - 0.048).abs() < 1e-15, "{d}");
            }
        }
        gaps.push(closest_cousins(&st, &fams, 0.12));
    }
    assert!(
        (gaps[0] - 0.004 / 0.12).abs() < 1e-9,
        "turned to the flow: {}",
        gaps[0]
    );
    assert!(gaps[1] >= 0.15, "spread: {}", gaps[1]);
}

#[test]
fn a_split_makes_a_hexagon_with_exact_mass() {
    let v = Vector::<2>::new(1.0, 0.5);
    let mut st = one_particle_state(v);
    let mut rho_pred = vec![101.0];
    let r = refinement_everywhere();
    let fams = split(&r, 1000.0, &mut st, &mut rho_pred, &[]).expect("within budget");
    let f = &st.fluid;
    assert_eq!(fams.len(), 1);
    assert_eq!(fams[0].members, (0..7).collect::<Vec<_>>());
    assert_eq!(f.len(), 7);
    assert_eq!(rho_pred, vec![101.0; 7]);
    let total: f64 = f.mass.iter().sum();
    let log = st.refinement.as_ref().expect("log");
    assert!(
        (total + log.split_residual - 1.0).abs() <= 2.0 * f64::EPSILON,
        "{total}"
    );
    assert!((f.mass[0] - (1.0 - 6.0 * 0.136882287617319)).abs() < 1e-15);
    let theta = 0.5f64.atan2(1.0);
    for k in 1..7 {
        let d = f.x[k] - f.x[0];
        assert!((d.norm() - 0.4 * 0.12).abs() < 1e-15);
        let a = theta + (k - 1) as f64 * std::f64::consts::FRAC_PI_3;
        assert!((d[0] - 0.048 * a.cos()).abs() < 1e-15 && (d[1] - 0.048 * a.sin()).abs() < 1e-15);
        assert!((f.mass[k] - 0.136882287617319).abs() < 1e-15);
    }
    for k in 0..7 {
        assert!((f.h[k] - 0.108).abs() < 1e-15 && (f.h0[k] - 0.108).abs() < 1e-15);
        assert_eq!(f.rho0[k], 100.0);
        assert_eq!(f.v[k], v);
    }
    assert_eq!(log.splits, 1);
    assert!(f.id[1..].iter().all(|&id| id >= 1 << 40));
    // every daughter is still above the limit: splitting them all (7 + 42) exceeds a budget
    // of 10 and is refused as a whole
    let mut small = refinement_everywhere();
    small.max_particles = 10;
    let e = split(&small, 1000.0, &mut st, &mut rho_pred, &[]).expect_err("over budget");
    assert_eq!(e.wanted, 49);
    assert_eq!(st.fluid.len(), 7, "state unchanged by a refused split");
}

#[test]
fn the_mass_floor_stops_splitting() {
    let mut st = one_particle_state(Vector::<2>::zeros());
    let mut rho_pred = vec![100.0];
    let mut r = refinement_everywhere();
    if let Some(sp) = r.split.as_mut() {
        sp.min_mass = 0.2; // vertex daughters would weigh 0.137
    }
    let fams = split(&r, 1000.0, &mut st, &mut rho_pred, &[]).expect("ok");
    assert!(fams.is_empty() && st.fluid.len() == 1);
}

#[test]
fn the_velocity_correction_conserves_momentum_and_equalises_discharge() {
    let v = Vector::<2>::new(1.0, 0.5);
    let mut st = one_particle_state(v);
    let mut rho_pred = vec![100.0];
    let fams = split(
        &refinement_everywhere(),
        1000.0,
        &mut st,
        &mut rho_pred,
        &[],
    )
    .expect("ok");
    // the density solve gives the members different depths
    for (k, rho) in st.fluid.rho.iter_mut().enumerate() {
        *rho = 100.0 + 7.0 * k as f64;
    }
    correct_velocities(&fams, &mut st.fluid, 1000.0);
    let f = &st.fluid;
    let p: Vector<2> = (0..7).map(|k| f.v[k] * f.mass[k]).sum();
    assert!((p - v).norm() < 1e-14, "momentum {p:?}");
    // Σ d v A = m v / ρw
    let q: Vector<2> = (0..7)
        .map(|k| f.v[k] * (f.rho[k] / 1000.0) * (f.mass[k] / f.rho[k]))
        .sum();
    assert!((q - v / 1000.0).norm() < 1e-16);
    let d0v0 = f.v[0] * f.rho[0];
    for k in 1..7 {
        assert!(
            (f.v[k] * f.rho[k] - d0v0).norm() < 1e-12,
            "unit discharge differs"
        );
        assert_eq!(f.v_half[k], f.v[k]);
    }
    // without the correction (velocities copied) the discharge would not be equal
    assert!((v * f.rho[6] - v * f.rho[0]).norm() > 1.0);
}

#[test]
fn merging_joins_mutual_nearest_pairs_only() {
    let mut st = one_particle_state(Vector::<2>::zeros());
    let z = Vector::<2>::zeros();
    let f = &mut st.fluid;
    // a at 0, b at 0.05 (mutual nearest), c at 0.17 (its nearest is b, but b's is a)
    f.push_particle(
        1,
        Vector::<2>::new(0.05, 0.0),
        Vector::<2>::new(2.0, 0.0),
        z,
        3.0,
        100.0,
        0.12,
    );
    f.push_particle(2, Vector::<2>::new(0.17, 0.0), z, z, 1.0, 100.0, 0.12);
    st.refinement.as_mut().expect("log").reference_area = 1.0;
    let mut r = refinement_everywhere();
    r.split = None;
    r.merge = Some(MergeParams {
        limits: AreaLimits::Everywhere(0.5),
        min_depth: 0.0,
        max_mass: 10.0,
    });
    let mut rho_pred = vec![100.0, 104.0, 100.0];
    let n = merge(&r, 1000.0, &mut st, &mut rho_pred, &[false; 3], &mut []);
    assert_eq!(n, 1);
    let f = &st.fluid;
    assert_eq!(f.len(), 2);
    assert_eq!(f.mass, vec![4.0, 1.0]);
    assert!((f.x[0][0] - 0.0375).abs() < 1e-15);
    assert!((f.v[0][0] - 1.5).abs() < 1e-15);
    assert!((rho_pred[0] - 103.0).abs() < 1e-12);
    let s = 1.0 * w::<2>(0.0375, 0.12) + 3.0 * w::<2>(0.0125, 0.12);
    assert!((f.h[0] - merged_h::<2>(4.0, s)).abs() < 1e-15);
    assert!(f.h[0] > 0.12 && f.h[0] < 0.13, "h_M = {}", f.h[0]);
    assert_eq!(st.refinement.as_ref().expect("log").merges, 1);
}

#[test]
fn merged_h_matches_the_kernel_for_coincident_particles() {
    // two coincident particles of mass m and h: S = 2 m W(0, h) ⇒ h_M = h (2-D and 1-D)
    let (m, h) = (0.7, 0.05);
    let s2 = 2.0 * m * w0::<2>(h);
    assert!((merged_h::<2>(2.0 * m, s2) - h).abs() < 1e-15);
    let s1 = 2.0 * m * w0::<1>(h);
    assert!((merged_h::<1>(2.0 * m, s1) - h).abs() < 1e-15);
    // two particles h/2 apart merged at their centre: h_M ≈ 1.18 h (PySPH's constant
    // 7π/10 instead of 10/(7π) would give ≈ 2.5 h)
    let s = 2.0 * m * w::<2>(0.25 * h, h);
    let hm = merged_h::<2>(2.0 * m, s);
    assert!(hm > 1.0 * h && hm < 1.2 * h, "h_M/h = {}", hm / h);
}

#[test]
fn a_particle_whose_daughters_would_reach_a_wall_is_not_split() {
    use spate_sph::walls::WallShape;
    // one particle at the origin with h = 0.12, moving along x: its hexagon has vertices
    // η h = 0.048 away at 0°, ±60°, ±120° and 180°, so the lowest at y = −0.042; doubled
    // (the clearance) −0.083
    let wall_at = |y: f64| WallShape::Segment {
        start: [-1.0, y],
        end: [1.0, y],
        normal: [0.0, 1.0],
    };
    let r = refinement_everywhere();
    for (y, split_expected) in [(-0.03, false), (-0.08, false), (-0.2, true)] {
        let mut st = one_particle_state(Vector::<2>::new(1.0, 0.0));
        let mut rho_pred = vec![101.0];
        let fams = split(&r, 1000.0, &mut st, &mut rho_pred, &[wall_at(y)]).expect("ok");
        assert_eq!(
            !fams.is_empty(),
            split_expected,
            "wall {} below the particle",
            -y
        );
        let lowest = st
            .fluid
            .x
            .iter()
            .map(|x| x[1])
            .fold(f64::INFINITY, f64::min);
        assert!(
            lowest > y,
            "a daughter at y = {lowest} behind the wall at {y}"
        );
    }
}

/// Depth error the wall ghosts leave at a particle at distance `s` in front of a long
/// straight wall (virtual particles `dv` apart on y = 0) in fluid of density `rho`: their
/// depth `Σ_g m_g W(|x − x_g|, h)` less what the mirrored fluid gives in the continuum,
/// `ρ ∫_{y<0} W dA`, as a fraction of `ρ`.
fn ghost_depth_error(
    s: f64,
    h: f64,
    h0: f64,
    rho: f64,
    mass: spate_sph::GhostMass,
    dv: f64,
) -> f64 {
    use spate_sph::neighbours::CellGrid;
    let walls = flat_wall(dv, 200);
    let grid = CellGrid::build(&walls.x, 2.0 * h);
    // over one wall spacing of tangential positions (the ghosts follow the particle)
    let (nt, ng) = (8, 400);
    let mut ghosts = 0.0;
    for t in 0..nt {
        let x = Vector::<2>::new((t as f64 + 0.5) / nt as f64 * dv, s);
        walls.for_each_ghost(
            &grid,
            &x,
            &Vector::<2>::zeros(),
            h,
            h0,
            mass,
            1.2,
            |r, _, m| {
                ghosts += m * w::<2>(r.norm(), h);
            },
        );
    }
    ghosts /= nt as f64;
    // midpoint quadrature of the half plane behind the wall
    let d = 4.0 * h / ng as f64;
    let mut cont = 0.0;
    for a in 0..ng {
        for b in 0..ng / 2 {
            let p = Vector::<2>::new(-2.0 * h + (a as f64 + 0.5) * d, -(b as f64 + 0.5) * d);
            cont += w::<2>((p - Vector::<2>::new(0.0, s)).norm(), h) * d * d;
        }
    }
    ghosts / rho - cont
}

#[test]
fn a_daughters_wall_ghosts_carry_the_fluid_they_mirror() {
    // a lattice Δx = 2Δv with h0 = 1.2 Δx, as the scenes place walls; a mother at rest and
    // her daughters (h0 and h times α = 0.9, same depth), also after two generations and on
    // a thin front (h = 4 h0)
    let (dv, rho0) = (0.0075, 150.0);
    let dx = 2.0 * dv;
    let h0 = 1.2 * dx;
    let mut fluid = Fluid::<2>::default();
    fluid.push_particle(
        0,
        Vector::<2>::zeros(),
        Vector::<2>::zeros(),
        Vector::<2>::zeros(),
        rho0 * dx * dx,
        rho0,
        h0,
    );
    let mother_rule = spate_sph::GhostMass::Creation(fluid.mass[0]);
    for stretch in [1.0, 4.0] {
        let rho = rho0 / (stretch * stretch);
        // at and beyond the clamp distance ℓ = Δv·h/h0 (0.42–0.51 h here), where the ghost
        // rows stand still for the mirrored fluid (closer in they follow the particle)
        for s in [0.5, 0.6] {
            let h = stretch * h0;
            let mother = ghost_depth_error(s * h, h, h0, rho, mother_rule, dv);
            for generation in [1, 2] {
                let a = 0.9f64.powi(generation);
                let mut f = fluid.clone();
                f.h0[0] = a * h0;
                let rule = ghost_base_mass(&f, 0);
                let daughter = ghost_depth_error(s * a * h, a * h, a * h0, rho, rule, dv);
                // the previous rule: a lattice particle's mass at the daughter's own h0
                let lattice = spate_sph::GhostMass::Creation(rho0 * (a * h0 / 1.2).powi(2));
                let light = ghost_depth_error(s * a * h, a * h, a * h0, rho, lattice, dv);
                eprintln!("h/h0 {stretch}, s/h {s}: depth error of the ghosts, mother {mother:+.4}, generation {generation} {daughter:+.4} (lattice-mass rule {light:+.4})");
                // about as close to the mirrored fluid as the mother's; the lattice-mass rule
                // (α² of the mother's ghost mass after one generation) is not. (The two ghost
                // rows sample a narrower kernel more coarsely, ℓ/h = Δv/h0 grows by 1/α per
                // generation: up to 1 % of the depth more per generation, whatever the mass.)
                let tol = 0.01 * generation as f64;
                assert!(
                    light.abs() > mother.abs() + tol,
                    "lattice-mass rule {light:+.4}"
                );
                assert!(
                    daughter.abs() < mother.abs() + tol,
                    "generation {generation} at s/h = {s}, h/h0 = {stretch}: {daughter:+.4} vs the mother's {mother:+.4}"
                );
            }
        }
    }
}

/// Issue 10, the CADAM bend with splitting: a sheet of third-generation daughters
/// (`h0 = 0.9³ · 1.2 · 0.0495 m`, the walls' `Δv = 0.02475 m` laid out for the unsplit
/// lattice) sliding 1.4 mm off a wall. Both ghosts through each virtual particle lie on the
/// wall, inside the kernel core, and without a bound their part of the summation density
/// grows faster than the density itself: the scatter solve ran away to the density cap
/// (100 × ρ0: 8–150 m deep in a 2 cm sheet). The ghosts' part is now at most
/// `GHOST_DENSITY_CAP` (10) times the neighbours'.
#[test]
fn daughters_pressed_on_a_wall_keep_a_bounded_density() {
    use spate_sph::neighbours::CellGrid;
    let dv = 0.02475;
    let walls = flat_wall(dv, 40);
    let h0 = 0.9f64.powi(3) * 1.2 * 0.0495;
    let (s, rho0) = (0.01, 20.0); // a 2 cm sheet of daughters 1 cm apart along the wall
    let mut f = Fluid::<2>::default();
    for k in -20i32..=20 {
        let x = Vector::<2>::new(f64::from(k) * s, 0.0014);
        f.push_particle(
            (k + 100) as u64,
            x,
            Vector::zeros(),
            Vector::zeros(),
            rho0 * s * s,
            rho0,
            h0,
        );
    }
    let grid = CellGrid::build(&walls.x, 2.0 * h0);
    let start = vec![rho0; f.len()];
    let (_, passes, _) = scatter_density(
        &mut f,
        &start,
        None,
        ScatterActiveSet::Exact,
        Some((&walls, &grid)),
        None,
        1.2,
        1e-3,
        50,
    );
    let worst = f.rho.iter().map(|r| r / rho0).fold(0.0, f64::max);
    eprintln!(
        "daughters on a wall: largest ρ/ρ0 {worst:.3} after {passes} passes, h {:.4e} .. {:.4e}",
        f.h.iter().cloned().fold(f64::INFINITY, f64::min),
        f.h.iter().cloned().fold(0.0, f64::max)
    );
    assert!(f.rho.iter().all(|r| r.is_finite()));
    assert!(
        worst < 10.0,
        "summation density ran away at the wall: ρ/ρ0 up to {worst}"
    );
}

/// A straight wall along `y = 0` facing `+y`: virtual particles `dv` apart at
/// `x = k·dv`, `k = −half..=half`.
fn flat_wall(dv: f64, half: i32) -> spate_sph::Walls<2> {
    let mut walls = spate_sph::Walls::<2>::default();
    for k in -half..=half {
        walls.push(
            Vector::<2>::new(f64::from(k) * dv, 0.0),
            Vector::<2>::new(0.0, 1.0),
            dv,
        );
    }
    walls
}

/// The scatter depth solve gives the same bits whatever lists it is handed: none (built
/// there, as after a resume), lists of an earlier step at other positions (refreshed there),
/// or lists with rows still to build for appended daughters. Which particles each pass sums
/// is decided from exact distances, not from which pairs the lists happen to hold.
#[test]
fn the_scatter_solve_does_not_depend_on_the_lists_it_is_given() {
    use spate_sph::neighbours::NeighbourLists;
    // a sheet whose mass varies, so the fixed point takes several passes, and a few
    // daughters appended at the end with a smaller h
    let mut f = Fluid::<2>::default();
    let (s, rho0) = (0.02, 30.0);
    let mut id = 0;
    for i in 0..24 {
        for j in 0..18 {
            let x = Vector::<2>::new(f64::from(i) * s, f64::from(j) * s);
            let m = rho0 * s * s * (1.0 + 0.3 * (f64::from(i) * 0.7).sin());
            f.push_particle(id, x, Vector::zeros(), Vector::zeros(), m, rho0, 1.2 * s);
            id += 1;
        }
    }
    let n_mothers = f.len();
    for k in 0..6 {
        let t = f64::from(k) * std::f64::consts::PI / 3.0;
        let x = Vector::<2>::new(0.2, 0.15) + Vector::<2>::new(t.cos(), t.sin()) * 0.004;
        f.push_particle(
            id,
            x,
            Vector::zeros(),
            Vector::zeros(),
            0.002,
            rho0,
            0.9 * 1.2 * s,
        );
        id += 1;
    }
    let start: Vec<f64> = (0..f.len())
        .map(|k| rho0 * (1.0 + 0.02 * (k % 5) as f64))
        .collect();
    let solve = |lists: Option<NeighbourLists>| {
        let mut g = f.clone();
        let (l, passes, fails) = scatter_density(
            &mut g,
            &start,
            lists,
            ScatterActiveSet::Exact,
            None,
            None,
            1.2,
            1e-6,
            50,
        );
        assert_eq!(l.len(), g.len());
        (g.rho, g.h, passes, fails)
    };
    let fresh = solve(None);
    assert!(
        fresh.2 > 3,
        "{} passes: the test needs an iterated solve",
        fresh.2
    );
    // lists of the lattice at other positions and smoothing lengths, for all particles
    let shifted: Vec<Vector<2>> =
        f.x.iter()
            .enumerate()
            .map(|(k, x)| x + Vector::<2>::new(0.004 * ((k % 3) as f64), -0.003))
            .collect();
    let reach: Vec<f64> = f.h.iter().map(|h| 1.1 * h).collect();
    let old = NeighbourLists::build(&shifted, &reach);
    // and the mothers' lists with the daughters' rows still to build
    let mut appended = NeighbourLists::build(&f.x[..n_mothers], &reach[..n_mothers]);
    appended.append_unbuilt(&f.x[n_mothers..]);
    // and lists far wider than needed
    let wide: Vec<f64> = f.h.iter().map(|h| 2.0 * h).collect();
    let wide = NeighbourLists::build(&f.x, &wide);
    for (name, lists) in [("shifted", old), ("appended", appended), ("wide", wide)] {
        let got = solve(Some(lists));
        let same = got
            .0
            .iter()
            .zip(&fresh.0)
            .all(|(a, b)| a.to_bits() == b.to_bits())
            && got
                .1
                .iter()
                .zip(&fresh.1)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(
            same && got.2 == fresh.2 && got.3 == fresh.3,
            "{name} lists: other bits"
        );
    }
}
