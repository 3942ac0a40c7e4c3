//! Closed boundaries by modified virtual boundary particles (MVBP, SCHEME.md §7).
//!
//! Virtual particles sit on the walls and never move. Each fluid particle near a wall sees,
//! through every virtual particle within reach, two ghosts behind the wall: point reflections
//! of itself whose normal offset is clamped to `ℓ` and `3ℓ` (`ℓ = Δv·h/h0`), so the ghosts
//! stand in for the first two mirrored fluid rows. Ghosts carry the particle's own depth,
//! smoothing length and Ω, a free-slip velocity whose normal part vanishes linearly on the
//! wall, and the mass `m0·(2·coef·Δv/h)^(D−1)` (one mirrored row per ghost line).
//!
//! Deviations from the reference, each a fix listed in SCHEME.md §14: the clamp acts on the
//! normal component only (rotation invariant; the component-wise clamp reads still water
//! 1.3 % too deep at a 45° wall), the ghost sound speed is `c_i` (the reference's
//! `0.5 + (c_i + c_g)` is a typo), and the wall time-step limit is `0.5·|r|²/|v·r|`.

use crate::neighbours::CellGrid;
use crate::state::{Matrix, Vector};
use serde::{Deserialize, Serialize};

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

    /// Put a particle back in front of the wall when the drift carried it behind: if the
    /// nearest virtual particle within `reach` has the particle on its back side
    /// (`s = (x − x_v)·n < 0`; at a right-angled corner, on the back of either wall), mirror
    /// the position to `x − 2s·n` and drop the velocity component into the wall (both
    /// levels). Returns whether the particle was moved.
    ///
    /// The ghosts' repulsion scales with the particle's own depth, so a near-dry particle at a
    /// shoreline against a wall feels almost none; this keeps the "no particle crosses a
    /// wall" guarantee for them (the reference leaks 1,213 particles on the Okushiri tank).
    /// Only the nearest virtual particle decides, so a particle passing the free end of a
    /// wall (e.g. through a gate) is never caught by the wall's back.
    pub fn return_behind(
        &self,
        grid: &CellGrid<D>,
        x: &mut Vector<D>,
        v: &mut Vector<D>,
        v_half: &mut Vector<D>,
        reach: f64,
    ) -> bool {
        let mut best = (reach * reach, usize::MAX);
        grid.for_each_candidate(x, reach, |k| {
            let d2 = (*x - self.x[k]).norm_squared();
            if d2 < best.0 || (d2 == best.0 && k < best.1) {
                best = (d2, k);
            }
        });
        if best.1 == usize::MAX {
            return false;
        }
        let k = best.1;
        let n = self.normal[k];
        // at a right-angled corner the two walls' own normals (the clamp frame) decide, so
        // the wedge between them is closed; elsewhere the wall normal
        let frame = &self.frame[k];
        let corner = D == 2 && (frame.column(0).dot(&n) - 1.0).abs() > 1e-9;
        let axes: [Vector<D>; 2] = if corner {
            [frame.column(0).into_owned(), frame.column(1).into_owned()]
        } else {
            [n, Vector::<D>::zeros()]
        };
        let mut moved = false;
        for e in axes {
            if e == Vector::<D>::zeros() {
                continue;
            }
            let s = (*x - self.x[k]).dot(&e);
            if s < 0.0 {
                *x -= e * (2.0 * s);
                for vel in [&mut *v, &mut *v_half] {
                    let vn = vel.dot(&e);
                    if vn < 0.0 {
                        *vel -= e * vn;
                    }
                }
                moved = true;
            }
        }
        moved
    }

    /// Call `f(r_ig, v_g, m_g)` for every ghost of a fluid particle that lies inside its
    /// kernel support (`r_ig = x_i − x_g`, `|r_ig| < 2h`).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn for_each_ghost(
        &self,
        grid: &CellGrid<D>,
        xi: &Vector<D>,
        vi: &Vector<D>,
        h: f64,
        h0: f64,
        m0: f64,
        coef: f64,
        mut f: impl FnMut(Vector<D>, Vector<D>, f64),
    ) {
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
            // offset of the first ghost behind the virtual particle, clamped per frame axis:
            // component c is d_c·ℓ/max(ℓ, d_c·n_c) (a mirror image, at most ℓ deep)
            let frame = &self.frame[v];
            let mut offset = Vector::<D>::zeros();
            for c in 0..D {
                let e = frame.column(c);
                let dc = d.dot(&e);
                let nc = n.dot(&e);
                offset += e * (dc * ell / ell.max(dc * nc));
            }
            let mass = if D == 1 { m0 } else { m0 * 2.0 * coef * dv / h };
            let vn = vi.dot(&n);
            let vt = vi - n * vn;
            for factor in [1.0, 3.0] {
                let xg = self.x[v] - offset * factor;
                let r = xi - xg;
                let r2 = r.norm_squared();
                if r2 < support2 {
                    let vg = vt + n * (vn * (1.0 - r2.sqrt() / dlen));
                    f(r, vg, mass);
                }
            }
        });
    }
}
