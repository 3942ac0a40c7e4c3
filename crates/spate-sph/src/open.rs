//! Open (inflow/outflow) boundaries with buffer zones of particles (SCHEME.md §8).
//!
//! Each open boundary is a line (a point in 1-D) with a unit normal `n` pointing into the
//! water. Behind it lies a buffer zone: two rows of buffer particles at `ξ = −½Δo, −1½Δo`
//! (`ξ = (x − P0)·n`). Buffer particles act as neighbours of the fluid in every sum
//! (density, Ω, momentum, continuity, MUSCL gradients), never the other way round. Each step
//! their velocity and depth are Shepard-interpolated from the fluid and then corrected by the
//! boundary condition (imposed values plus a Riemann invariant, see [`OpenBoundaries::update`]);
//! they move along the normal only. A buffer particle that crosses the boundary into the
//! water becomes a fluid particle and a new one is spawned two rows behind; a fluid particle
//! that crosses into the buffer zone leaves the fluid (it becomes a buffer particle, or its
//! mass is discarded when a buffer particle is already within `min_distance`). Every such
//! transfer is counted with its mass, so the fluid mass balance
//! `M(t) = M0 + entered − left − removed` is exact.
//!
//! Deviations from the reference, each documented where it happens:
//! * the normal is always the inward normal and the regime tests use the direction of the
//!   flow through the boundary (the reference's table tests `u_n > c` at outflows, which only
//!   holds with an outward normal; with an inward one a supercritical outflow `u_n < −c` would
//!   be treated as subcritical and forced to the imposed depth);
//! * buffer masses use the same lattice correction as the fluid, so the water next to the
//!   boundary reads its nominal depth;
//! * a subcritical inflow imposes the discharge `q = d_bc·u_bc`, not the velocity `u_bc`: its
//!   depth `d` comes from the outgoing invariant `u_n − 2c` together with `u_n = q/d` (see
//!   [`subcritical_inflow_depth`]), so the particles it hands over carry `q` and weigh what
//!   the water beside them weighs;
//! * the water's state that the invariants start from is interpolated at the boundary point
//!   beside each buffer particle, not at the particle, so a column of buffer particles moves
//!   as one (see [`OpenBoundaries::update`]).

use crate::kernel::w;
use crate::neighbours::CellGrid;
use crate::state::{Fluid, Vector};
use serde::{Deserialize, Deserializer, Serialize};

/// What an open boundary imposes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Flow {
    /// Inflow: the normal velocity is imposed (and the depth too when supercritical).
    Inflow,
    /// Outflow: the depth is imposed while the flow is subcritical; a supercritical outflow
    /// takes everything from the water.
    Outflow,
}

/// One open boundary: geometry, imposed values and buffer constants (fixed for the run).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OpenBoundary<const D: usize> {
    /// Inflow or outflow.
    pub flow: Flow,
    /// Start point `P0` of the boundary (the boundary point itself in 1-D).
    pub origin: Vector<D>,
    /// Unit normal pointing into the water.
    pub normal: Vector<D>,
    /// Unit tangent from `origin` along the boundary (2-D; zero in 1-D).
    pub tangent: Vector<D>,
    /// Length of the boundary (2-D; 0 in 1-D, where the boundary is a point).
    pub length: f64,
    /// Buffer spacing `Δo` (realised: `L/N` in 2-D).
    pub spacing: f64,
    /// Buffer particles closer than this to another buffer particle are not created or are
    /// deleted (the reference's `distmin`).
    pub min_distance: f64,
    /// Mass of a buffer particle per metre of depth: `ρw·Δo^D / lattice` (the lattice factor
    /// is the one the fluid masses use, so the summation next to the boundary reads the
    /// nominal depth).
    pub mass_per_depth: f64,
    /// Reference smoothing length `coef·Δo` of the buffer particles (and of the fluid
    /// particles they become); they interpolate from the fluid with `2·h0`.
    pub h0: f64,
    /// Imposed values as rows `[t, depth, normal velocity]`, sorted by time, linearly
    /// interpolated (a steady boundary has two equal rows).
    pub series: Vec<[f64; 3]>,
}

impl<const D: usize> OpenBoundary<D> {
    /// Distance `ξ = (x − P0)·n` into the water (negative in the buffer zone).
    #[inline]
    pub fn xi(&self, x: &Vector<D>) -> f64 {
        (x - self.origin).dot(&self.normal)
    }

    /// Whether `x` lies beside the boundary (`0 < η < L` in 2-D; always in 1-D).
    #[inline]
    pub fn beside(&self, x: &Vector<D>) -> bool {
        if D == 1 {
            return true;
        }
        let eta = (x - self.origin).dot(&self.tangent);
        eta > 0.0 && eta < self.length
    }

    /// Imposed `(depth, normal velocity)` at time `t` (held constant outside the series).
    pub fn values_at(&self, t: f64) -> (f64, f64) {
        let s = &self.series;
        if s.is_empty() {
            return (0.0, 0.0);
        }
        if t <= s[0][0] {
            return (s[0][1], s[0][2]);
        }
        // first row with time ≥ t (rows are sorted)
        let k = s.partition_point(|r| r[0] < t);
        if k >= s.len() {
            let r = s[s.len() - 1];
            return (r[1], r[2]);
        }
        let (a, b) = (s[k - 1], s[k]);
        let span = b[0] - a[0];
        let f = if span > 0.0 { (t - a[0]) / span } else { 1.0 };
        (a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]))
    }
}

/// Buffer particles of every open boundary as a structure of arrays.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Buffer<const D: usize> {
    /// Index of the boundary each particle belongs to.
    pub boundary: Vec<u32>,
    /// Position.
    pub x: Vec<Vector<D>>,
    /// Velocity at the integer level.
    pub v: Vec<Vector<D>>,
    /// Velocity at the half level (moves the particle, along the normal only).
    pub v_half: Vec<Vector<D>>,
    /// Mass.
    pub mass: Vec<f64>,
    /// Density `ρw·d`.
    pub rho: Vec<f64>,
}

impl<const D: usize> Buffer<D> {
    /// Number of buffer particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Append one buffer particle.
    pub fn push(&mut self, boundary: u32, x: Vector<D>, v: Vector<D>, mass: f64, rho: f64) {
        self.boundary.push(boundary);
        self.x.push(x);
        self.v.push(v);
        self.v_half.push(v);
        self.mass.push(mass);
        self.rho.push(rho);
    }

    fn retain(&mut self, keep: &[bool]) {
        fn filter<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                keep[k - 1]
            });
        }
        filter(&mut self.boundary, keep);
        filter(&mut self.x, keep);
        filter(&mut self.v, keep);
        filter(&mut self.v_half, keep);
        filter(&mut self.mass, keep);
        filter(&mut self.rho, keep);
    }
}

/// Mass and number of particles of one kind of transfer.
pub type Tally = (f64, u64);

/// The open boundaries of a run and their buffer particles (part of the checkpointed state).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OpenBoundaries<const D: usize> {
    /// The boundaries.
    pub boundaries: Vec<OpenBoundary<D>>,
    /// Their buffer particles.
    pub buffer: Buffer<D>,
    /// Identifier the next fluid particle made from a buffer particle gets.
    pub next_id: u64,
    /// Buffer particles that became fluid: mass and count.
    pub entered: Tally,
    /// Fluid particles that crossed into a buffer zone: mass and count (converted to buffer
    /// particles or discarded).
    pub left: Tally,
    /// Of `left`, the part discarded because a buffer particle was within `min_distance`.
    pub discarded: Tally,
    /// Buffer particles deleted (behind the zone, outside the domain or too close to
    /// another): mass and count. Buffer mass is not fluid mass; kept for diagnostics.
    pub deleted: Tally,
}

/// What one exchange between fluid and buffers did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Exchange {
    /// Buffer particles that became fluid.
    pub entered: u32,
    /// Fluid particles that left into a buffer zone.
    pub left: u32,
}

impl<const D: usize> OpenBoundaries<D> {
    /// Call `f(k, r_ik, |r_ik|²)` for every buffer particle `k` within `2h` of `xi`, in a
    /// fixed order (`grid` must be built over the current buffer positions).
    #[inline]
    pub fn for_each_near(
        &self,
        grid: &CellGrid<D>,
        xi: &Vector<D>,
        h: f64,
        mut f: impl FnMut(usize, Vector<D>, f64),
    ) {
        let lim = 4.0 * h * h;
        grid.for_each_candidate(xi, 2.0 * h, |k| {
            let rv = xi - self.buffer.x[k];
            let r2 = rv.norm_squared();
            if r2 < lim {
                f(k, rv, r2);
            }
        });
    }

    /// A grid over the buffer particles, for [`Self::for_each_near`].
    pub fn grid(&self) -> CellGrid<D> {
        let h = self.boundaries.iter().map(|b| b.h0).fold(0.0, f64::max);
        CellGrid::build(&self.buffer.x, 2.0 * h)
    }

    /// Smallest `h0/(|v| + c)` over the buffer particles (their Courant limit before the
    /// Courant number).
    pub fn courant_limit(&self, g: f64, rho_w: f64) -> f64 {
        let b = &self.buffer;
        (0..b.len())
            .map(|k| {
                let h0 = self.boundaries[b.boundary[k] as usize].h0;
                h0 / (b.v[k].norm() + (g * b.rho[k] / rho_w).sqrt())
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Move the buffer particles by `dt` along their boundary's normal.
    pub fn drift(&mut self, dt: f64) {
        let b = &mut self.buffer;
        for k in 0..b.len() {
            let n = self.boundaries[b.boundary[k] as usize].normal;
            b.x[k] += n * (dt * b.v_half[k].dot(&n));
        }
    }

    /// Whether a buffer particle of boundary `bi` lies within `min_distance` of `x`.
    fn crowded(&self, bi: u32, x: &Vector<D>) -> bool {
        let dmin = self.boundaries[bi as usize].min_distance;
        let b = &self.buffer;
        (0..b.len()).any(|k| b.boundary[k] == bi && (b.x[k] - x).norm_squared() < dmin * dmin)
    }

    /// Exchange particles between the fluid and the buffers after the drift (SCHEME.md §8.3):
    /// buffer particles past the boundary become fluid (and a new buffer particle is spawned
    /// two rows behind), fluid particles inside a buffer zone leave the fluid, stale buffer
    /// particles are deleted. `rho_start` (the fluid's starting densities for the depth solve)
    /// is kept in step with the fluid arrays. Runs serially in index order (deterministic).
    ///
    /// The spawned particle takes the density (and the mass for it) of the buffer particle it
    /// replaces, as in the reference; a subcritical inflow delivers its discharge through the
    /// velocity `q/d` that [`Self::update`] gives its buffer.
    pub fn exchange(
        &mut self,
        fluid: &mut Fluid<D>,
        rho_start: &mut Vec<f64>,
        rho_w: f64,
        domain: (&[f64], &[f64]),
    ) -> Exchange {
        let mut out = Exchange::default();
        // 1. buffer → fluid, spawning a replacement two rows behind
        let n_buf = self.buffer.len();
        let mut keep_buf = vec![true; n_buf];
        let mut spawned: Vec<(u32, Vector<D>, Vector<D>, f64)> = Vec::new();
        for (k, keep) in keep_buf.iter_mut().enumerate() {
            let bi = self.buffer.boundary[k];
            let bd = &self.boundaries[bi as usize];
            let x = self.buffer.x[k];
            if bd.xi(&x) > 0.0 && bd.beside(&x) {
                *keep = false;
                let rho = self.buffer.rho[k];
                let m = self.buffer.mass[k];
                fluid.push_particle(
                    self.next_id,
                    x,
                    self.buffer.v[k],
                    self.buffer.v_half[k],
                    m,
                    rho,
                    bd.h0,
                );
                rho_start.push(rho);
                self.next_id += 1;
                self.entered.0 += m;
                self.entered.1 += 1;
                out.entered += 1;
                // the new buffer particle takes the depth of the one it replaces (the depth
                // at spawn time); its velocity is set by the next update
                let xs = x - bd.normal * (2.0 * bd.spacing);
                spawned.push((bi, xs, self.buffer.v[k], rho));
            }
        }
        self.buffer.retain(&keep_buf);
        for (bi, xs, v, rho) in spawned {
            if !self.crowded(bi, &xs) {
                let m = self.boundaries[bi as usize].mass_per_depth * rho / rho_w;
                self.buffer.push(bi, xs, v, m, rho);
            }
        }
        // 2. fluid → buffer (or discarded)
        let mut keep = vec![true; fluid.len()];
        for i in 0..fluid.len() {
            let x = fluid.x[i];
            let Some(bi) = self
                .boundaries
                .iter()
                .position(|bd| bd.xi(&x) < 0.0 && bd.beside(&x))
            else {
                continue;
            };
            keep[i] = false;
            let m = fluid.mass[i];
            self.left.0 += m;
            self.left.1 += 1;
            out.left += 1;
            let bi = bi as u32;
            if self.crowded(bi, &x) {
                self.discarded.0 += m;
                self.discarded.1 += 1;
            } else {
                self.buffer.push(bi, x, fluid.v[i], m, rho_start[i]);
                let k = self.buffer.len() - 1;
                self.buffer.v_half[k] = fluid.v_half[i];
            }
        }
        if out.left > 0 {
            fluid.retain(&keep);
            let mut k = 0;
            rho_start.retain(|_| {
                k += 1;
                keep[k - 1]
            });
        }
        // 3. delete buffer particles behind the zone, outside the domain or crowded
        let n_buf = self.buffer.len();
        let mut keep_buf = vec![true; n_buf];
        for k in 0..n_buf {
            let bi = self.buffer.boundary[k];
            let bd = &self.boundaries[bi as usize];
            let x = self.buffer.x[k];
            let behind = bd.xi(&x) < -2.0 * bd.spacing && bd.beside(&x);
            let outside = (0..D).any(|d| x[d] < domain.0[d] || x[d] > domain.1[d]);
            // of two crowded particles the later one goes (the earlier is kept)
            let dmin2 = bd.min_distance * bd.min_distance;
            let crowded = (0..k).any(|j| {
                keep_buf[j]
                    && self.buffer.boundary[j] == bi
                    && (self.buffer.x[j] - x).norm_squared() < dmin2
            });
            if behind || outside || crowded {
                keep_buf[k] = false;
                self.deleted.0 += self.buffer.mass[k];
                self.deleted.1 += 1;
            }
        }
        if keep_buf.iter().any(|k| !k) {
            self.buffer.retain(&keep_buf);
        }
        out
    }

    /// Set the buffer particles' velocities and depths from the water and the boundary
    /// conditions at time `t` (SCHEME.md §8.2): Shepard interpolation from the fluid with
    /// `2·h0` at the boundary point beside the buffer particle (`x − ξ n`, see below), then,
    /// in the boundary's frame (`u_n = v·n` inward, `u_t` along it):
    ///
    /// | boundary | regime | imposed | from the water |
    /// |---|---|---|---|
    /// | inflow | `u_bc > √(g d_bc)` | `u_n = u_bc`, `u_t = 0`, `d = d_bc` | – |
    /// | inflow | subcritical | `d·u_n = d_bc·u_bc`, `u_t = 0` | `u_n − 2√(g d) = u_I,n − 2√(g d_I)` |
    /// | outflow | `−u_I,n > √(g d_I)` | – | `d = d_I`, `v = v_I` |
    /// | outflow | subcritical | `d = d_bc` | `u_n = u_I,n − 2√g(√d_I − √d_bc)`, `u_t = u_I,t` |
    ///
    /// Deviation from the reference at a subcritical inflow, which imposes `u_n = u_bc` and
    /// takes `√d = √d_I + (u_bc − u_I,n)/(2√g)`: that delivers `d·u_bc`, not the discharge the
    /// imposed pair stands for, whenever the water beside the boundary is not at `d_bc`.
    /// Landed first (2026-12-15) as particles spawned with the mass of `d_bc` at the invariant's
    /// density: heavier than the water, they were squeezed to 66 m depth next to the inflow of
    /// the transcritical hump, whose initial surface drains faster than it is fed. Imposing
    /// `q` keeps the steady states and the subcritical hump's seiche as small as that rule
    /// did (`tests/hump_1d.rs`).
    ///
    /// Both velocity levels get the same treatment. Each buffer particle is independent,
    /// and the fluid particles are visited in a fixed order, so the result is deterministic.
    ///
    /// Deviation from the reference, which interpolates at the buffer particle itself: the
    /// water's state `(d_I, v_I)` is read at the boundary point beside the particle, so the
    /// buffer particles of one column (same position along the boundary) share it and move
    /// together. Read at each particle, the two rows sampled the water at different depths
    /// into it, got different invariant velocities, and squeezed and stretched between each
    /// other; the particles they handed over then set off a ripple of about 16 spacings. On a
    /// flat 1-D channel driven by the Okushiri input wave (imposed level), the level's RMS
    /// error 0.1 m from the boundary against the exact simple wave fell from 0.076 to 0.032 cm
    /// (`tests/open_boundary_wave.rs`).
    pub fn update(&mut self, fluid: &Fluid<D>, t: f64, g: f64, rho_w: f64) {
        if self.buffer.is_empty() {
            return;
        }
        // only the water within the interpolation kernel's reach (4·h0) of a boundary point
        let reach_max = self
            .boundaries
            .iter()
            .map(|b| 4.0 * b.h0)
            .fold(0.0, f64::max);
        let near: Vec<usize> = (0..fluid.len())
            .filter(|&j| {
                self.boundaries.iter().any(|b| {
                    let xi = b.xi(&fluid.x[j]);
                    xi > -4.0 * b.h0 && xi < 4.0 * b.h0
                })
            })
            .collect();
        let pts: Vec<Vector<D>> = near.iter().map(|&j| fluid.x[j]).collect();
        let grid = CellGrid::build(&pts, reach_max);
        let values: Vec<(f64, f64)> = self.boundaries.iter().map(|b| b.values_at(t)).collect();
        let sg = g.sqrt();
        let b = &mut self.buffer;
        for k in 0..b.len() {
            let bd = &self.boundaries[b.boundary[k] as usize];
            let (d_bc, u_bc) = values[b.boundary[k] as usize];
            let hb = 2.0 * bd.h0;
            // the boundary point beside the buffer particle
            let xk = b.x[k] - bd.normal * bd.xi(&b.x[k]);
            let (mut s0, mut sd) = (0.0, 0.0);
            let mut sv = Vector::<D>::zeros();
            let mut svh = Vector::<D>::zeros();
            grid.for_each_candidate(&xk, 2.0 * hb, |q| {
                let j = near[q];
                let r = (xk - fluid.x[j]).norm();
                if r < 2.0 * hb {
                    let vw = fluid.mass[j] / fluid.rho[j] * w::<D>(r, hb);
                    s0 += vw;
                    sd += vw * fluid.rho[j] / rho_w;
                    sv += fluid.v[j] * vw;
                    svh += fluid.v_half[j] * vw;
                }
            });
            let (d_i, v_i, vh_i) = if s0 > 0.0 {
                (sd / s0, sv / s0, svh / s0)
            } else {
                (d_bc, Vector::<D>::zeros(), Vector::<D>::zeros())
            };
            let n = bd.normal;
            let d_i = d_i.max(0.0);
            let (d, v, vh) = match bd.flow {
                Flow::Inflow => {
                    // a pair within rounding of critical (a hydrograph's critical-depth rule)
                    // is subcritical: the water decides between drowned and free inflow
                    if u_bc * u_bc > g * d_bc * (1.0 + 1e-9) {
                        (d_bc, n * u_bc, n * u_bc)
                    } else {
                        let q = d_bc * u_bc;
                        let outgoing = v_i.dot(&n) - 2.0 * (g * d_i).sqrt();
                        let d = subcritical_inflow_depth(q, outgoing, g);
                        let u = n * (q / d);
                        (d, u, u)
                    }
                }
                Flow::Outflow => {
                    let un = v_i.dot(&n);
                    if -un > (g * d_i).sqrt() {
                        (d_i, v_i, vh_i)
                    } else {
                        let corr = 2.0 * sg * (d_i.sqrt() - d_bc.sqrt());
                        let fix = |v: Vector<D>| {
                            let vn = v.dot(&n);
                            v + n * ((vn - corr) - vn)
                        };
                        (d_bc, fix(v_i), fix(vh_i))
                    }
                }
            };
            b.v[k] = v;
            b.v_half[k] = vh;
            // a buffer particle keeps a small positive depth so that c and V = m/ρ stay finite
            b.rho[k] = rho_w * d.max(1e-9);
            if bd.flow == Flow::Inflow {
                // an inflow's particles weigh the depth they carry (their volume is the
                // lattice's), so they read that depth in the water's sums and hand it over
                b.mass[k] = bd.mass_per_depth * d.max(1e-9);
            }
        }
    }
}

/// Depth of a subcritical inflow that carries the discharge `q` (m²/s, along the inward
/// normal) into water whose outgoing invariant is `u_n − 2√(g d) = outgoing`: the root of
/// `q/d − 2√(g d) = outgoing`, never below the critical depth `(q²/g)^⅓` (a subcritical
/// inflow cannot be shallower). In `s = √d` the left side is convex and falls from +∞ to −∞,
/// so Newton's method started at the critical `s` climbs monotonically to the root.
pub fn subcritical_inflow_depth(q: f64, outgoing: f64, g: f64) -> f64 {
    let sg = g.sqrt();
    let d_crit = (q * q / g).cbrt();
    let f = |s: f64| q / (s * s) - 2.0 * sg * s - outgoing;
    let mut s = d_crit.sqrt();
    if q.is_nan() || q <= 0.0 || f(s) <= 0.0 {
        return d_crit;
    }
    for _ in 0..100 {
        let step = f(s) / (2.0 * q / (s * s * s) + 2.0 * sg);
        s += step;
        if step <= 1e-15 * s {
            break;
        }
    }
    s * s
}

/// Deserialize the last field of [`crate::State`] so that checkpoints written before open
/// boundaries existed (whose payload simply ends before this field) load with `None`.
///
/// The payload's checksum is verified before decoding, so running out of bytes here can only
/// mean that older layout; a present but malformed value leaves bytes unread, which the
/// checkpoint codec reports as an error.
pub fn tolerant_tail<'de, De, T>(deserializer: De) -> Result<Option<T>, De::Error>
where
    De: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Ok(Option::<T>::deserialize(deserializer).unwrap_or(None))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boundary_1d(flow: Flow, n: f64) -> OpenBoundary<1> {
        OpenBoundary {
            flow,
            origin: Vector::<1>::new(0.0),
            normal: Vector::<1>::new(n),
            tangent: Vector::<1>::zeros(),
            length: 0.0,
            spacing: 0.1,
            min_distance: 0.05,
            mass_per_depth: 100.0,
            h0: 0.12,
            series: vec![[0.0, 1.0, 2.0], [10.0, 3.0, 4.0]],
        }
    }

    #[test]
    fn series_is_interpolated_and_held_outside() {
        let b = boundary_1d(Flow::Inflow, 1.0);
        assert_eq!(b.values_at(-1.0), (1.0, 2.0));
        assert_eq!(b.values_at(5.0), (2.0, 3.0));
        assert_eq!(b.values_at(10.0), (3.0, 4.0));
        assert_eq!(b.values_at(99.0), (3.0, 4.0));
    }

    #[test]
    fn exchange_moves_particles_across_the_boundary_and_counts_mass() {
        let mut ob = OpenBoundaries {
            boundaries: vec![boundary_1d(Flow::Inflow, 1.0)],
            next_id: 10,
            ..Default::default()
        };
        // one buffer particle already past the boundary, one in place
        ob.buffer.push(
            0,
            Vector::<1>::new(0.01),
            Vector::<1>::new(1.0),
            100.0,
            1000.0,
        );
        ob.buffer.push(
            0,
            Vector::<1>::new(-0.15),
            Vector::<1>::new(1.0),
            100.0,
            1000.0,
        );
        let mut fluid = Fluid::<1>::default();
        // one fluid particle that went back into the buffer zone, one in the water
        fluid.push_particle(
            0,
            Vector::<1>::new(-0.02),
            Vector::<1>::new(-1.0),
            Vector::<1>::new(-1.0),
            50.0,
            500.0,
            0.12,
        );
        fluid.push_particle(
            1,
            Vector::<1>::new(0.5),
            Vector::<1>::zeros(),
            Vector::<1>::zeros(),
            70.0,
            700.0,
            0.12,
        );
        let mut rho = fluid.rho.clone();
        let ex = ob.exchange(&mut fluid, &mut rho, 1000.0, (&[-1.0], &[1.0]));
        assert_eq!(
            ex,
            Exchange {
                entered: 1,
                left: 1
            }
        );
        assert_eq!(fluid.id, vec![1, 10]);
        assert_eq!(rho, vec![700.0, 1000.0]);
        assert_eq!(ob.entered, (100.0, 1));
        assert_eq!(ob.left, (50.0, 1));
        // the spawned particle (at −0.19) and the in-place one (−0.15) are 0.04 apart, closer
        // than min_distance 0.05, so no spawn; the returning fluid particle at −0.02 is free
        assert_eq!(ob.buffer.len(), 2);
        assert_eq!(ob.discarded, (0.0, 0));
        assert_eq!(fluid.mass.iter().sum::<f64>(), 170.0);
    }

    #[test]
    fn inflow_and_outflow_conditions_follow_the_invariants() {
        let g = 9.81f64;
        // still water 1 m deep everywhere near the boundary
        let mut fluid = Fluid::<1>::default();
        for k in 0..20 {
            let x = 0.05 + 0.1 * k as f64;
            fluid.push_particle(
                k,
                Vector::<1>::new(x),
                Vector::<1>::zeros(),
                Vector::<1>::zeros(),
                100.0,
                1000.0,
                0.12,
            );
        }
        // subcritical inflow of 2 m/s into water at rest: depth from u − 2c
        let mut ob = OpenBoundaries {
            boundaries: vec![boundary_1d(Flow::Inflow, 1.0)],
            ..Default::default()
        };
        ob.boundaries[0].series = vec![[0.0, 1.0, 2.0], [1.0, 1.0, 2.0]];
        ob.buffer.push(
            0,
            Vector::<1>::new(-0.05),
            Vector::<1>::zeros(),
            100.0,
            1000.0,
        );
        ob.update(&fluid, 0.5, g, 1000.0);
        // it carries the imposed discharge q = 1 m × 2 m/s on the outgoing invariant of the
        // water at rest (u − 2c = −2√g): q/d − 2√(g d) = −2√g
        let d = ob.buffer.rho[0] / 1000.0;
        assert!((2.0 / d - 2.0 * (g * d).sqrt() + 2.0 * g.sqrt()).abs() < 1e-12);
        assert!((ob.buffer.v[0][0] * d - 2.0).abs() < 1e-12);
        assert!(d > 1.0 && d < (1.0f64 + 2.0 / (2.0 * g.sqrt())).powi(2));
        // subcritical outflow imposing 1.21 m on water at rest: u_n = −2√g(1 − 1.1) > 0
        let mut ob = OpenBoundaries {
            boundaries: vec![boundary_1d(Flow::Outflow, 1.0)],
            ..Default::default()
        };
        ob.boundaries[0].series = vec![[0.0, 1.21, 0.0], [1.0, 1.21, 0.0]];
        ob.buffer.push(
            0,
            Vector::<1>::new(-0.05),
            Vector::<1>::zeros(),
            100.0,
            1000.0,
        );
        ob.update(&fluid, 0.5, g, 1000.0);
        assert!((ob.buffer.rho[0] / 1000.0 - 1.21).abs() < 1e-12);
        assert!((ob.buffer.v[0][0] - 2.0 * g.sqrt() * 0.1).abs() < 1e-12);
    }

    #[test]
    fn supercritical_outflow_takes_the_water_state() {
        let g = 9.81;
        let mut fluid = Fluid::<1>::default();
        // water leaving through a boundary at x = 0 whose inward normal is +x, at 5 m/s
        for k in 0..20 {
            let x = 0.05 + 0.1 * k as f64;
            let v = Vector::<1>::new(-5.0);
            fluid.push_particle(k, Vector::<1>::new(x), v, v, 100.0, 500.0, 0.12);
        }
        let mut ob = OpenBoundaries {
            boundaries: vec![boundary_1d(Flow::Outflow, 1.0)],
            ..Default::default()
        };
        ob.buffer.push(
            0,
            Vector::<1>::new(-0.05),
            Vector::<1>::zeros(),
            100.0,
            1000.0,
        );
        ob.update(&fluid, 0.5, g, 1000.0);
        assert!((ob.buffer.rho[0] - 500.0).abs() < 1e-9);
        assert!((ob.buffer.v[0][0] + 5.0).abs() < 1e-12);
    }
    #[test]
    fn subcritical_inflow_depth_solves_the_discharge_and_the_invariant() {
        let g = 9.81f64;
        // steady water of the imposed state: its own depth comes back
        let (d0, u0) = (0.41374, 0.43506);
        let d = subcritical_inflow_depth(d0 * u0, u0 - 2.0 * (g * d0).sqrt(), g);
        assert!((d - d0).abs() < 1e-12, "{d}");
        // water draining away faster than it is fed (the transcritical hump's start): a
        // shallower inflow, still subcritical, still carrying the discharge
        for (d_i, u_i) in [(0.3, 0.9), (0.2, 1.2), (0.45, -0.3)] {
            let out = u_i - 2.0 * (g * d_i).sqrt();
            let d = subcritical_inflow_depth(0.18, out, g);
            let u = 0.18 / d;
            assert!(
                (u - 2.0 * (g * d).sqrt() - out).abs() < 1e-12,
                "{d_i} {u_i}: {d}"
            );
            assert!(
                u <= (g * d).sqrt() * (1.0 + 1e-12),
                "{d_i} {u_i}: supercritical {d}"
            );
        }
        // an invariant no subcritical state of that discharge can meet: the critical depth
        let d_crit = (0.18f64 * 0.18 / g).cbrt();
        assert_eq!(subcritical_inflow_depth(0.18, 5.0, g), d_crit);
    }
}
