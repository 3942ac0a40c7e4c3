//! Closed boundaries by modified virtual boundary particles (MVBP, SCHEME.md §7).
//!
//! Virtual particles sit on the walls and never move. Each fluid particle near a wall sees,
//! through every virtual particle within reach, two ghosts behind the wall: point reflections
//! of itself whose normal offset is clamped to `ℓ` and `3ℓ` (`ℓ = Δv·h/h0`), so the ghosts
//! stand in for the first two mirrored fluid rows. Ghosts carry the particle's own depth,
//! smoothing length and Ω, a free-slip velocity whose normal part vanishes linearly on the
//! wall, and the mass of the fluid cell it mirrors ([`GhostMass`]).
//!
//! Deviations from the reference, each a fix listed in SCHEME.md §14: the clamp acts on the
//! normal component only (rotation invariant; the component-wise clamp reads still water
//! 1.3 % too deep at a 45° wall), the ghost sound speed is `c_i` (the reference's
//! `0.5 + (c_i + c_g)` is a typo), and the wall time-step limit is `0.5·|r|²/|v·r|`. One
//! more of Spate's own (2026-12-24): in 2-D the ghost rows of a straight wall stay at least
//! `ℓ/4` and `3ℓ/4` behind it, where the reference's mirror images of a particle on the wall
//! fall on top of it ([`Walls::for_each_ghost`]).
//!
//! The ghosts' repulsion scales with the particle's own depth, so a near-dry particle at a
//! shoreline against a wall feels almost none and the reference lets such particles through
//! (1,213 on the Okushiri tank). Spate also checks every drift against the walls' exact
//! geometry ([`WallShape`], [`keep_in_front`]): a path that crosses a wall from its water side
//! is mirrored in it, so no particle ever ends a step behind a wall.

use crate::neighbours::CellGrid;
use crate::state::{Matrix, Vector};
use serde::{Deserialize, Serialize};

/// A frame axis within this cosine of the wall normal is the normal itself (a straight wall's
/// frame, `wall_frame`); a right-angled corner's axes are at 45° to its mean normal.
const NORMAL_AXIS: f64 = 1.0 - 1e-9;

/// Nearest that a 2-D ghost row may come behind a straight wall, in units of `ℓ` (the first
/// row; the second stands three times as far). A particle closer to the wall than `ℓ/4`
/// keeps its ghosts there instead of at its own mirror distance. Measured 2026-12-24: 1 (rows
/// always at `ℓ`, `3ℓ`) let split daughters of the coarse Parma case reach the side walls
/// (1.2e-6 m off, `tests/refinement.rs`), 0.5 too (8e-6 m); at 1/4 they stay 3.3 mm off.
const GHOST_ROW_FLOOR: f64 = 0.25;

/// The mass rule of a fluid particle's ghosts.
///
/// A ghost stands for one cell of the mirrored fluid: `2Δv` along the wall (point reflections
/// through virtual particles `Δv` apart) by `2ℓ` across it (rows at `ℓ` and `3ℓ`,
/// `ℓ = Δv·h/h0`), at the particle's density `ρ = ρ0 (h0/h)^D`, so its mass is
/// `ρ0 (2Δv)^D (h0/h)^(D−1)` ([`GhostMass::Density`]). The reference writes this as
/// `m0·(2·coef·Δv/h)^(D−1)` with the particle's creation mass `m0 = ρ0 Δx^D`
/// ([`GhostMass::Creation`], SCHEME.md §7.2), which is the same when the fluid lattice has
/// `Δx = 2Δv` and `h0 = coef·Δx` (the scenes' walls are placed so). A split daughter has a
/// smaller `h0` but the same walls: by `m0` its ghosts carry the mother's mass (the reference,
/// SCHEME.md §14 item 11: `1/α` too heavy) or a lattice particle's at its own `h0` (`α` too
/// light: the summation depth then dips at every wall, the thin front of the Parma case was
/// drawn into the side walls and parked on them); by `ρ0` they carry exactly the fluid they
/// mirror, for any generation and for merged particles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GhostMass {
    /// The reference's rule from a creation mass `m0` (kg).
    Creation(f64),
    /// The mirrored cell's mass from the particle's reference density `ρ0` (kg/m^D).
    Density(f64),
}

impl From<f64> for GhostMass {
    fn from(m0: f64) -> Self {
        GhostMass::Creation(m0)
    }
}

impl GhostMass {
    /// The mass of one ghost of a particle with smoothing lengths `h`, `h0` through a virtual
    /// particle of spacing `dv`.
    #[inline(always)]
    fn of<const D: usize>(self, dv: f64, h: f64, h0: f64, coef: f64) -> f64 {
        match self {
            GhostMass::Creation(m0) => {
                if D == 1 {
                    m0
                } else {
                    m0 * 2.0 * coef * dv / h
                }
            }
            GhostMass::Density(rho0) => {
                let cell = 2.0 * dv;
                if D == 1 {
                    rho0 * cell
                } else {
                    rho0 * cell * cell * (h0 / h)
                }
            }
        }
    }
}

/// Virtual boundary particles: position, inward unit normal and spacing `Δv`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Walls<const D: usize> {
    /// Positions on the wall.
    pub x: Vec<Vector<D>>,
    /// Unit normals pointing into the fluid.
    pub normal: Vec<Vector<D>>,
    /// Spacing `Δv` of each virtual particle.
    pub spacing: Vec<f64>,
    /// Orthonormal frame (columns) the ghost clamp acts in: `(n, t)` on a straight wall, the
    /// two wall normals at a right-angled corner shared by two walls.
    pub frame: Vec<Matrix<D>>,
}

/// The clamp frame of a straight wall with normal `n`: `n` and its perpendicular.
fn wall_frame<const D: usize>(n: &Vector<D>) -> Matrix<D> {
    let mut m = Matrix::<D>::zeros();
    m.set_column(0, n);
    if D == 2 {
        m[(0, 1)] = -n[1];
        m[(1, 1)] = n[0];
    }
    m
}

impl<const D: usize> Walls<D> {
    /// Number of virtual particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Add one virtual particle.
    pub fn push(&mut self, x: Vector<D>, normal: Vector<D>, spacing: f64) {
        let n = normal.normalize();
        self.x.push(x);
        self.normal.push(n);
        self.spacing.push(spacing);
        self.frame.push(wall_frame(&n));
    }

    /// Merge virtual particles closer than half the smallest spacing (shared corners): the
    /// earlier one is dropped and the later one takes the normalised mean normal.
    #[allow(clippy::needless_range_loop)]
    pub fn merge_duplicates(&mut self) {
        let min_dv = self.spacing.iter().cloned().fold(f64::INFINITY, f64::min);
        let tol2 = (0.5 * min_dv).powi(2);
        let n = self.len();
        let mut keep = vec![true; n];
        for i in 0..n {
            for j in i + 1..n {
                if (self.x[i] - self.x[j]).norm_squared() < tol2 {
                    keep[i] = false;
                    let (a, b) = (self.normal[i], self.normal[j]);
                    let m = a + b;
                    if m.norm() > 1e-12 {
                        self.normal[j] = m.normalize();
                        // a right-angled corner clamps along each wall's own normal (the
                        // reference's component-wise clamp, in the walls' frame)
                        if D == 2 && a.dot(&b).abs() < 1e-6 {
                            let mut f = Matrix::<D>::zeros();
                            f.set_column(0, &a);
                            f.set_column(1, &b);
                            self.frame[j] = f;
                        } else {
                            self.frame[j] = wall_frame(&self.normal[j]);
                        }
                    }
                    break;
                }
            }
        }
        let mut k = 0;
        let keep2 = keep.clone();
        self.x.retain(|_| {
            k += 1;
            keep2[k - 1]
        });
        k = 0;
        self.normal.retain(|_| {
            k += 1;
            keep[k - 1]
        });
        k = 0;
        self.spacing.retain(|_| {
            k += 1;
            keep[k - 1]
        });
        k = 0;
        self.frame.retain(|_| {
            k += 1;
            keep[k - 1]
        });
    }

    /// Call `f(r_ig, v_g, m_g)` for every ghost of a fluid particle that lies inside its
    /// kernel support (`r_ig = x_i − x_g`, `|r_ig| < 2h`); `mass` is the rule of `m_g`
    /// ([`GhostMass`]; a plain `f64` is the reference's creation mass `m0`).
    ///
    /// A particle closer to a wall than `ℓ` sees point mirror images of itself, at `2d` and
    /// `4d` for a distance `d`, as in the reference. In 2-D, on a straight wall, the rows stop
    /// at `ℓ/4` and `3ℓ/4` behind it ([`GHOST_ROW_FLOOR`]). Without that floor the ghosts of
    /// a particle pressed onto the wall (the drift check parks a particle there) sat on top of
    /// it: their push along the normal vanished with `d`, nothing lifted the particle off the
    /// wall, and their weight in its summation depth grew without bound as its `h` fell. A
    /// thin film's particles stayed parked on the wall at 8 times the depth of the water
    /// beside them (`tests/walls.rs`, the film impact). Particles at `d ≥ ℓ/4`, the lattice's
    /// rows at rest among them, see the reference's ghosts, bit for bit; 1-D ends keep the
    /// reference's mirror images.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn for_each_ghost(
        &self,
        grid: &CellGrid<D>,
        xi: &Vector<D>,
        vi: &Vector<D>,
        h: f64,
        h0: f64,
        mass: impl Into<GhostMass>,
        coef: f64,
        mut f: impl FnMut(Vector<D>, Vector<D>, f64),
    ) {
        let rule: GhostMass = mass.into();
        let support2 = 4.0 * h * h;
        grid.for_each_candidate(xi, 2.0 * h, |v| {
            let n = self.normal[v];
            let dv = self.spacing[v];
            let mut d = xi - self.x[v];
            let dist = d.norm();
            if dist >= 2.0 * h {
                return;
            }
            let floor = 0.2 * dv;
            if dist < floor {
                d = if dist > 0.0 {
                    d * (floor / dist)
                } else {
                    n * floor
                };
            }
            let dlen = d.norm();
            let ell = dv * h / h0;
            // offset of the first ghost behind the virtual particle, per frame axis: component
            // c is d_c·ℓ/max(ℓ, d_c·n_c) (a mirror image, at most ℓ deep); along a 2-D straight
            // wall's own normal also at least ℓ/4 deep (see `Walls::for_each_ghost`)
            let frame = &self.frame[v];
            let mut offset = Vector::<D>::zeros();
            let mut lifted = false;
            for c in 0..D {
                let e = frame.column(c);
                let dc = d.dot(&e);
                let nc = n.dot(&e);
                offset += if D > 1 && nc > NORMAL_AXIS && dc < GHOST_ROW_FLOOR * ell {
                    lifted = true;
                    e * (GHOST_ROW_FLOOR * ell)
                } else {
                    e * (dc * ell / ell.max(dc * nc))
                };
            }
            let mass = rule.of::<D>(dv, h, h0, coef);
            let vn = vi.dot(&n);
            let vt = vi - n * vn;
            for factor in [1.0, 3.0] {
                let xg = self.x[v] - offset * factor;
                let r = xi - xg;
                let r2 = r.norm_squared();
                if r2 < support2 {
                    // the normal part vanishes linearly on the wall; on a lifted row it is at
                    // most the mirror images' −vn (first row) and −3vn (second)
                    let along = 1.0 - r2.sqrt() / dlen;
                    let along = if lifted { along.max(-factor) } else { along };
                    f(r, vt + n * (vn * along), mass);
                }
            }
        });
    }
}

/// The exact geometry of one closed boundary as the scene gives it (the virtual particles
/// only sample it). Drifts are checked against it so that no particle crosses a wall.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum WallShape {
    /// A straight 2-D wall from `start` to `end`; the water is on the side of `normal`.
    Segment {
        /// First end point.
        start: [f64; 2],
        /// Second end point.
        end: [f64; 2],
        /// Normal pointing into the water (normalised when used).
        normal: [f64; 2],
    },
    /// A circular 2-D wall with the water inside.
    Circle {
        /// Centre.
        center: [f64; 2],
        /// Radius.
        radius: f64,
    },
    /// A 1-D closed end at `at`; the water is on the side of the sign of `normal`.
    End {
        /// Position of the end.
        at: f64,
        /// `+1` when the water lies at larger x, `−1` when at smaller x.
        normal: f64,
    },
}

/// Tangential tolerance of a segment hit, relative to its length: a path through the shared
/// end point of two walls (a corner) hits at least one of them.
const SEGMENT_END_TOLERANCE: f64 = 1e-9;

/// Where a path `from → to` first crosses `shape` from its water side to its back: the
/// fraction `λ ∈ [0, 1]` of the path and the wall's inward normal at the crossing.
fn crossing<const D: usize>(
    shape: &WallShape,
    from: &Vector<D>,
    to: &Vector<D>,
) -> Option<(f64, Vector<D>)> {
    match *shape {
        WallShape::Segment { start, end, normal } if D == 2 => {
            let a = Vector::<D>::from_fn(|c, _| start[c]);
            let b = Vector::<D>::from_fn(|c, _| end[c]);
            let n = Vector::<D>::from_fn(|c, _| normal[c]).normalize();
            let s0 = (from - a).dot(&n);
            let s1 = (to - a).dot(&n);
            if !(s0 >= 0.0 && s1 < 0.0) {
                return None;
            }
            let lambda = s0 / (s0 - s1);
            let p = from + (to - from) * lambda;
            let t = b - a;
            let tau = (p - a).dot(&t) / t.norm_squared();
            (-SEGMENT_END_TOLERANCE..=1.0 + SEGMENT_END_TOLERANCE)
                .contains(&tau)
                .then_some((lambda, n))
        }
        WallShape::Circle { center, radius } if D == 2 => {
            let c = Vector::<D>::from_fn(|k, _| center[k]);
            let (r0, r1) = ((from - c).norm(), (to - c).norm());
            if !(r0 <= radius && r1 > radius) {
                return None;
            }
            // |from + λ·d − c| = R, the root in [0, 1] (the path leaves the disc once)
            let d = to - from;
            let f = from - c;
            let (qa, qb, qc) = (
                d.norm_squared(),
                2.0 * f.dot(&d),
                f.norm_squared() - radius * radius,
            );
            let disc = (qb * qb - 4.0 * qa * qc).max(0.0);
            let lambda = ((-qb + disc.sqrt()) / (2.0 * qa)).clamp(0.0, 1.0);
            let p = from + d * lambda;
            let out = p - c;
            let n = if out.norm() > 0.0 {
                -out.normalize()
            } else {
                -d.normalize()
            };
            Some((lambda, n))
        }
        WallShape::End { at, normal } if D == 1 => {
            let n = Vector::<D>::from_element(normal.signum());
            let s0 = (from[0] - at) * n[0];
            let s1 = (to[0] - at) * n[0];
            (s0 >= 0.0 && s1 < 0.0).then(|| (s0 / (s0 - s1), n))
        }
        _ => None,
    }
}

/// Distance from `p` to the nearest of `shapes` (a segment as a segment, with its ends; a
/// circle's rim; a 1-D end), `f64::INFINITY` when there are none.
pub fn distance_to_nearest<const D: usize>(shapes: &[WallShape], p: &Vector<D>) -> f64 {
    shapes
        .iter()
        .map(|s| match *s {
            WallShape::Segment { start, end, .. } if D == 2 => {
                let a = Vector::<D>::from_fn(|c, _| start[c]);
                let b = Vector::<D>::from_fn(|c, _| end[c]);
                let t = b - a;
                let tau = ((p - a).dot(&t) / t.norm_squared()).clamp(0.0, 1.0);
                (p - (a + t * tau)).norm()
            }
            WallShape::Circle { center, radius } if D == 2 => {
                let c = Vector::<D>::from_fn(|k, _| center[k]);
                ((p - c).norm() - radius).abs()
            }
            WallShape::End { at, .. } if D == 1 => (p[0] - at).abs(),
            _ => f64::INFINITY,
        })
        .fold(f64::INFINITY, f64::min)
}

/// Whether the straight path `from → to` crosses any of `shapes` from its water side.
pub fn crosses_any<const D: usize>(shapes: &[WallShape], from: &Vector<D>, to: &Vector<D>) -> bool {
    shapes.iter().any(|s| crossing(s, from, to).is_some())
}

/// Keep a drift from carrying a particle through a wall. If the straight path from `from`
/// (the position before the drift) to `*x` crosses a wall from its water side, the rest of
/// the path is mirrored in the wall at the crossing and the velocity component into that wall
/// is dropped (both levels of the leap-frog); the mirrored path is checked again, so a path
/// into a corner is turned by both walls. A circular wall mirrors the rest radially.
/// Returns whether the particle was moved.
///
/// Paths that start behind a wall, or pass a wall's free end, are left alone: only a real
/// crossing of the wall line between its end points counts, so water flowing through a gate
/// is never caught.
pub fn keep_in_front<const D: usize>(
    shapes: &[WallShape],
    from: &Vector<D>,
    x: &mut Vector<D>,
    v: &mut Vector<D>,
    v_half: &mut Vector<D>,
) -> bool {
    let mut start = *from;
    let mut moved = false;
    // a path is turned at most once per wall it crosses; corners need two, the cap is a guard
    for _ in 0..8 {
        let mut first: Option<(f64, usize, Vector<D>)> = None;
        for (k, shape) in shapes.iter().enumerate() {
            if let Some((lambda, n)) = crossing(shape, &start, x) {
                if first.is_none_or(|(l, _, _)| lambda < l) {
                    first = Some((lambda, k, n));
                }
            }
        }
        let Some((lambda, k, n)) = first else {
            break;
        };
        let p = start + (*x - start) * lambda;
        match shapes[k] {
            WallShape::Circle { center, radius } => {
                let c = Vector::<D>::from_fn(|j, _| center[j]);
                let r1 = (*x - c).norm();
                *x = c + (*x - c) * ((2.0 * radius - r1).max(0.0) / r1);
            }
            WallShape::Segment { start: a, .. } => {
                // distance behind the wall line itself (not from `p`, which carries round-off)
                let a = Vector::<D>::from_fn(|j, _| a[j]);
                let s1 = (*x - a).dot(&n);
                *x -= n * (2.0 * s1.min(0.0));
            }
            WallShape::End { at, .. } => {
                let s1 = (x[0] - at) * n[0];
                *x -= n * (2.0 * s1.min(0.0));
            }
        }
        for vel in [&mut *v, &mut *v_half] {
            let vn = vel.dot(&n);
            if vn < 0.0 {
                *vel -= n * vn;
            }
        }
        start = p;
        moved = true;
    }
    moved
}

#[cfg(test)]
mod tests {
    use super::*;

    type V2 = Vector<2>;

    /// The Okushiri tank's far corner: walls y = 0 (water above) and x = 5.488 (water left).
    fn corner() -> Vec<WallShape> {
        vec![
            WallShape::Segment {
                start: [0.0, 0.0],
                end: [5.488, 0.0],
                normal: [0.0, 1.0],
            },
            WallShape::Segment {
                start: [5.488, 0.0],
                end: [5.488, 3.402],
                normal: [-1.0, 0.0],
            },
        ]
    }

    /// The normal offsets `r·n` of a particle's ghosts through a straight wall y = 0 of
    /// virtual particles `dv` apart, at height `d` above the virtual particle at x = 0.
    fn ghost_heights(d: f64, h: f64, h0: f64, dv: f64) -> Vec<(f64, f64)> {
        let mut w = Walls::<2>::default();
        for k in -20..=20 {
            w.push(V2::new(f64::from(k) * dv, 0.0), V2::new(0.0, 1.0), dv);
        }
        let grid = CellGrid::build(&w.x, 2.0 * h);
        let mut out = Vec::new();
        let v = V2::new(0.1, -0.2);
        w.for_each_ghost(&grid, &V2::new(0.0, d), &v, h, h0, 1.0, 1.2, |r, vg, _| {
            if r[0].abs() < 1e-12 {
                out.push((r[1], vg[1])); // the ghosts through the virtual particle below
            }
        });
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out
    }

    #[test]
    fn ghosts_of_a_particle_on_a_wall_stay_a_quarter_row_behind_it() {
        let (dv, h0) = (0.01, 0.024);
        // h = h0, so ℓ = Δv; at d ≥ ℓ/4 the reference's mirror images: 2d and 4d from the
        // particle, −vn and −3vn
        let ell = dv;
        let g = ghost_heights(0.5 * ell, h0, h0, dv);
        assert_eq!(g.len(), 2);
        assert!(
            (g[0].0 - ell).abs() < 1e-15 && (g[1].0 - 2.0 * ell).abs() < 1e-15,
            "{g:?}"
        );
        assert!(
            (g[0].1 - 0.2).abs() < 1e-15 && (g[1].1 - 0.6).abs() < 1e-15,
            "{g:?}"
        );
        // just inside ℓ/4: rows lifted to ℓ/4 and 3ℓ/4 behind the wall, normal velocities
        // capped at the mirror images' −vn and −3vn
        let d = 0.22 * ell;
        let g = ghost_heights(d, h0, h0, dv);
        assert_eq!(g.len(), 2);
        assert!((g[0].0 - (d + 0.25 * ell)).abs() < 1e-15, "{g:?}");
        assert!((g[1].0 - (d + 0.75 * ell)).abs() < 1e-15, "{g:?}");
        assert!(
            (g[0].1 - 0.2).abs() < 1e-15 && (g[1].1 - 0.6).abs() < 1e-15,
            "{g:?}"
        );
        // a particle on the wall line: its ghosts stay ℓ/4 and 3ℓ/4 off it (the reference
        // put them at 0.2ℓ and 0.6ℓ, from its floor on the distance, and at 2d, 4d above it)
        let d = 1e-9 * ell;
        let g = ghost_heights(d, h0, h0, dv);
        assert_eq!(g.len(), 2);
        assert!((g[0].0 - (d + 0.25 * ell)).abs() < 1e-15, "{g:?}");
        assert!((g[1].0 - (d + 0.75 * ell)).abs() < 1e-15, "{g:?}");
        assert!(g.iter().all(|x| x.1.abs() <= 0.6), "{g:?}");
    }

    fn drift(shapes: &[WallShape], from: V2, to: V2, v: V2) -> (bool, V2, V2) {
        let (mut x, mut v1, mut vh) = (to, v, v);
        let moved = keep_in_front(shapes, &from, &mut x, &mut v1, &mut vh);
        assert_eq!(v1, vh);
        (moved, x, v1)
    }

    #[test]
    fn a_path_through_a_wall_is_mirrored_and_loses_its_normal_velocity() {
        let (moved, x, v) = drift(
            &corner(),
            V2::new(2.0, 0.004),
            V2::new(2.01, -0.003),
            V2::new(1.0, -0.7),
        );
        assert!(moved);
        assert!((x - V2::new(2.01, 0.003)).norm() < 1e-15, "{x}");
        assert_eq!(v, V2::new(1.0, 0.0));
    }

    #[test]
    fn a_path_into_a_corner_is_turned_by_both_walls() {
        let (moved, x, v) = drift(
            &corner(),
            V2::new(5.485, 0.002),
            V2::new(5.495, -0.004),
            V2::new(1.0, -0.6),
        );
        assert!(moved);
        assert!((x - V2::new(5.481, 0.004)).norm() < 1e-12, "{x}");
        assert!(x[0] <= 5.488 && x[1] >= 0.0);
        assert_eq!(v, V2::zeros());
    }

    #[test]
    fn paths_in_front_past_a_free_end_or_from_behind_are_left_alone() {
        let shapes = corner();
        let v = V2::new(0.3, -0.2);
        // in front all the way
        assert!(!drift(&shapes, V2::new(1.0, 0.01), V2::new(1.01, 0.001), v).0);
        // past the free end x = 0 of the wall y = 0
        assert!(!drift(&shapes, V2::new(-0.001, 0.002), V2::new(-0.002, -0.01), v).0);
        // from behind the wall towards the water
        assert!(!drift(&shapes, V2::new(1.0, -0.01), V2::new(1.0, 0.01), v).0);
        // exactly onto the wall line is not behind it
        assert!(!drift(&shapes, V2::new(1.0, 0.01), V2::new(1.0, 0.0), v).0);
    }

    #[test]
    fn a_path_out_of_a_circular_wall_is_mirrored_back_inside() {
        let shapes = [WallShape::Circle {
            center: [1.0, 1.0],
            radius: 0.5,
        }];
        let (moved, x, v) = drift(
            &shapes,
            V2::new(1.49, 1.0),
            V2::new(1.52, 1.0),
            V2::new(2.0, 0.5),
        );
        assert!(moved);
        assert!((x - V2::new(1.48, 1.0)).norm() < 1e-12, "{x}");
        assert!((v - V2::new(0.0, 0.5)).norm() < 1e-12, "{v}");
        assert!(!drift(&shapes, V2::new(1.2, 1.0), V2::new(1.3, 1.1), v).0);
    }

    #[test]
    fn a_1d_closed_end_mirrors_the_drift() {
        let shapes = [
            WallShape::End {
                at: 0.0,
                normal: 1.0,
            },
            WallShape::End {
                at: 10.0,
                normal: -1.0,
            },
        ];
        let (mut x, mut v, mut vh) = (
            Vector::<1>::new(-0.02),
            Vector::<1>::new(-3.0),
            Vector::<1>::new(-3.0),
        );
        assert!(keep_in_front(
            &shapes,
            &Vector::<1>::new(0.01),
            &mut x,
            &mut v,
            &mut vh
        ));
        assert!((x[0] - 0.02).abs() < 1e-15 && v[0] == 0.0 && vh[0] == 0.0);
        let mut y = Vector::<1>::new(9.99);
        assert!(!keep_in_front(
            &shapes,
            &Vector::<1>::new(9.9),
            &mut y,
            &mut v,
            &mut vh
        ));
    }
}
