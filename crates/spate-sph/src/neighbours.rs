//! Neighbour search: uniform cell grids, one per level of smoothing length, plus a short
//! list of "large-h" particles, and per-particle neighbour lists sorted by index.
//!
//! Cells are not sized from the largest `h`: particles are split into levels by reach (cell
//! sides growing by 2 from 1.5 × the 75th percentile), each with its own grid, and a level with
//! only a few particles (e.g. near-dry particles whose `h` has grown 30–200×, SCHEME.md
//! pitfall 2) is a flat list that every query scans, so they no longer inflate the cells of
//! everyone else. Each
//! particle's list is sorted by neighbour index, so sums over it have one fixed order whatever
//! the grid or the thread count — the property bit-identical resume and thread-count
//! independence rest on.

use crate::state::Vector;
use crate::PAR_GRAIN;
use rayon::prelude::*;

/// How many particles at most are treated as "large-h" instead of sizing the cells.
const MAX_LARGE: usize = 48;
/// Upper bound on the number of cells relative to the number of particles.
const MAX_CELLS_PER_PARTICLE: usize = 4;

/// Rows built per work item by [`NeighbourLists::build`] and [`NeighbourLists::refresh`],
/// each into one buffer (few allocations), concatenated in order by `concat_rows`.
const ROW_CHUNK: usize = 512;

/// The displacement, as a share of its own `h`, a particle may make before its row is
/// rebuilt by [`NeighbourLists::refresh`] (the per-particle test of
/// [`NeighbourLists::ceiling`]). `1 + MOVE_SHARE/2` must not exceed the margin the rows are
/// rebuilt with (the solver's 1.25).
pub const MOVE_SHARE: f64 = 0.25;
const _: () = assert!(ROW_CHUNK >= PAR_GRAIN);

/// A uniform grid of square cells over the particles' bounding box.
pub struct CellGrid<const D: usize> {
    origin: Vector<D>,
    cell: f64,
    dims: [usize; D],
    /// `start[c]..start[c+1]` indexes `order` for cell `c`.
    start: Vec<u32>,
    /// Particle indices sorted by cell (stable: increasing index within a cell).
    order: Vec<u32>,
}

impl<const D: usize> CellGrid<D> {
    /// Build a grid of cells of side (at least) `cell` over the points `x`.
    pub fn build(x: &[Vector<D>], cell: f64) -> Self {
        Self::build_preferring(x, cell, cell)
    }

    /// Build a grid of cells of side `fine` over the points `x` if that stays within the
    /// cell-count bound, else of side (at least) `coarse` (a sparse cloud in a large box).
    pub fn build_preferring(x: &[Vector<D>], fine: f64, coarse: f64) -> Self {
        // bounding box: a min/max reduction, exact in any order
        let (mut lo, mut hi) = x
            .par_iter()
            .with_min_len(PAR_GRAIN)
            .fold(
                || {
                    (
                        Vector::<D>::repeat(f64::INFINITY),
                        Vector::<D>::repeat(f64::NEG_INFINITY),
                    )
                },
                |(lo, hi), p| (lo.inf(p), hi.sup(p)),
            )
            .reduce(
                || {
                    (
                        Vector::<D>::repeat(f64::INFINITY),
                        Vector::<D>::repeat(f64::NEG_INFINITY),
                    )
                },
                |a, b| (a.0.inf(&b.0), a.1.sup(&b.1)),
            );
        if x.is_empty() {
            lo = Vector::<D>::zeros();
            hi = Vector::<D>::zeros();
        }
        let valid = |c: f64| if c.is_finite() && c > 0.0 { c } else { 1.0 };
        let max_cells = MAX_CELLS_PER_PARTICLE * x.len() + 64;
        let count = |c: f64| {
            (0..D).fold(1usize, |t, d| {
                t.saturating_mul(((hi[d] - lo[d]) / c).floor() as usize + 1)
            })
        };
        let mut cell = if count(valid(fine)) <= max_cells {
            valid(fine)
        } else {
            valid(coarse)
        };
        while count(cell) > max_cells {
            cell *= 1.5;
        }
        let dims: [usize; D] =
            std::array::from_fn(|d| ((hi[d] - lo[d]) / cell).floor() as usize + 1);
        let ncell: usize = dims.iter().product();
        let cell_of: Vec<u32> = x
            .par_iter()
            .with_min_len(PAR_GRAIN)
            .map(|p| Self::linear(&dims, &Self::coords(&lo, cell, &dims, p)) as u32)
            .collect();
        let mut start = vec![0u32; ncell + 1];
        for &c in &cell_of {
            start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut order = vec![0u32; x.len()];
        for (i, &c) in cell_of.iter().enumerate() {
            order[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        CellGrid {
            origin: lo,
            cell,
            dims,
            start,
            order,
        }
    }

    /// Every point's index, sorted by cell and by index within a cell: the order in which
    /// [`CellGrid::for_each_candidate`] visits any subset of them.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// How many cells hold at least one point.
    pub fn occupied_cells(&self) -> usize {
        self.start.windows(2).filter(|w| w[1] > w[0]).count()
    }

    /// The cell side actually used (may exceed the requested one to bound the cell count).
    pub fn cell(&self) -> f64 {
        self.cell
    }

    fn coords(lo: &Vector<D>, cell: f64, dims: &[usize; D], p: &Vector<D>) -> [usize; D] {
        let mut c = [0usize; D];
        for d in 0..D {
            let k = ((p[d] - lo[d]) / cell).floor();
            c[d] = if k <= 0.0 {
                0
            } else {
                (k as usize).min(dims[d] - 1)
            };
        }
        c
    }

    fn linear(dims: &[usize; D], c: &[usize; D]) -> usize {
        let mut idx = 0;
        for d in (0..D).rev() {
            idx = idx * dims[d] + c[d];
        }
        idx
    }

    /// Call `f(j)` for every particle in the cells within `radius` of `p` (a superset of the
    /// particles within `radius`).
    #[inline]
    pub fn for_each_candidate(&self, p: &Vector<D>, radius: f64, mut f: impl FnMut(usize)) {
        self.for_each_candidate_range(p, radius, |range| {
            for &j in &self.order[range] {
                f(j as usize);
            }
        });
    }

    /// Call `f(range)` for each cell within `radius` of `p`, `range` being the cell's slice of
    /// [`Self::order`], in the order [`Self::for_each_candidate`] visits the cells: for sweeps
    /// that keep per-point data in grid order and read it contiguously.
    pub fn for_each_candidate_range(
        &self,
        p: &Vector<D>,
        radius: f64,
        mut f: impl FnMut(std::ops::Range<usize>),
    ) {
        let reach = (radius / self.cell).ceil().max(1.0);
        let mut lo = [0usize; D];
        let mut hi = [0usize; D];
        for d in 0..D {
            let k = ((p[d] - self.origin[d]) / self.cell).floor();
            let a = k - reach;
            let b = k + reach;
            let max = (self.dims[d] - 1) as f64;
            if b < 0.0 || a > max {
                return;
            }
            lo[d] = a.max(0.0) as usize;
            hi[d] = b.min(max) as usize;
        }
        let mut c = lo;
        loop {
            // the cells along axis 0 are adjacent in `start`: one range for the whole row
            let l = Self::linear(&self.dims, &c);
            let l_end = l + (hi[0] - lo[0]);
            let (a, b) = (self.start[l] as usize, self.start[l_end + 1] as usize);
            if b > a {
                f(a..b);
            }
            // odometer over axes 1.. of the box lo..=hi
            let mut d = 1;
            loop {
                if d >= D {
                    return;
                }
                if c[d] < hi[d] {
                    c[d] += 1;
                    break;
                }
                c[d] = lo[d];
                d += 1;
            }
        }
    }
}

/// One level of the search: a grid over the particles whose `2·reach` is at most `cell`.
struct Level<const D: usize> {
    grid: CellGrid<D>,
    /// Largest `2·reach` of the level's particles (every query scans at least this far).
    cell: f64,
    /// Global index, position and reach of the level's particles in the grid's order
    /// ([`CellGrid::order`]): the list build reads a cell's candidates contiguously.
    id: Vec<u32>,
    x: Vec<Vector<D>>,
    reach: Vec<f64>,
}

impl<const D: usize> Level<D> {
    /// A level over the particles `members` (all of them, in order, when `None`).
    fn new(
        x: &[Vector<D>],
        reach: &[f64],
        members: Option<&[u32]>,
        cell: f64,
        grid: CellGrid<D>,
    ) -> Self {
        let id: Vec<u32> = match members {
            None => grid.order().to_vec(),
            Some(m) => grid.order().par_iter().map(|&l| m[l as usize]).collect(),
        };
        let xs = id.par_iter().map(|&j| x[j as usize]).collect();
        let rs = id.par_iter().map(|&j| reach[j as usize]).collect();
        Level {
            grid,
            cell,
            id,
            x: xs,
            reach: rs,
        }
    }
}

/// The particles split by reach into levels whose cell sides grow by 2: level 0 holds those
/// with `2·reach ≤ c0` (`c0` is 1.5 × twice the 75th percentile of the reach, so that a
/// nearly uniform `h` stays on one level), level `k` those with
/// `c0·2^(k−1) < 2·reach ≤ c0·2^k`. Each level has a grid fitted to its own largest reach,
/// so the cells everyone scans are not inflated by the few particles with a large `h`
/// (near-dry particles at a front, SCHEME.md pitfall 2); levels above 0 with at most
/// `MAX_LARGE` particles are scanned as one flat list. A scene with a uniform `h` has one
/// level, one grid of cells `reach` (half the search radius `2·reach`, see `CELL_OF_RADIUS`).
struct Levels<const D: usize> {
    grids: Vec<Level<D>>,
    flat: Vec<u32>,
}

/// Quantile of the reach that sizes the cells of level 0.
const LEVEL0_QUANTILE: f64 = 0.75;
/// Level 0 takes reaches up to this factor above the quantile: with a nearly uniform `h`
/// (small variations from the depth solve) a second level would only double the cell visits.
const LEVEL0_SLACK: f64 = 1.5;
/// Cell side of a level's grid as a fraction of its smallest search radius: a query of
/// radius `R` then scans 5 × 5 cells of side `R/2` (area 6.25 R²) instead of 3 × 3 of side
/// `R` (9 R²), about 30 % fewer candidates in 2-D for 16 more (cheap) cell visits.
const CELL_OF_RADIUS: f64 = 0.5;
/// Highest level (cell side `c0·2^MAX_LEVEL`; anything larger lands there too).
const MAX_LEVEL: usize = 24;

impl<const D: usize> Levels<D> {
    fn new(x: &[Vector<D>], reach: &[f64]) -> Self {
        let n = x.len();
        let mut sorted: Vec<f64> = reach.to_vec();
        let pivot = ((n - 1) as f64 * LEVEL0_QUANTILE) as usize;
        let (_, q, _) = sorted.select_nth_unstable_by(pivot, |a, b| a.total_cmp(b));
        let c0 = 2.0 * *q * LEVEL0_SLACK;
        let level_of = |r: f64| -> usize {
            let s = 2.0 * r;
            if !(c0 > 0.0 && c0.is_finite()) || s <= c0 || s.is_nan() {
                0
            } else {
                ((s / c0).log2().ceil().max(1.0) as usize).min(MAX_LEVEL)
            }
        };
        let level: Vec<u8> = reach
            .par_iter()
            .with_min_len(PAR_GRAIN)
            .map(|&r| level_of(r) as u8)
            .collect();
        let top = level
            .par_iter()
            .with_min_len(PAR_GRAIN)
            .copied()
            .max()
            .unwrap_or(0) as usize;
        if top == 0 {
            let cell = reach
                .par_iter()
                .with_min_len(PAR_GRAIN)
                .map(|r| 2.0 * r)
                .reduce(|| 0.0, f64::max);
            let grid = CellGrid::build_preferring(x, cell * CELL_OF_RADIUS, cell);
            return Levels {
                grids: vec![Level::new(x, reach, None, cell, grid)],
                flat: Vec::new(),
            };
        }
        let mut grids = Vec::new();
        let mut flat = Vec::new();
        for k in 0..=top {
            let members: Vec<u32> = (0..n as u32)
                .into_par_iter()
                .with_min_len(PAR_GRAIN)
                .filter(|&j| level[j as usize] as usize == k)
                .collect();
            if members.is_empty() {
                continue;
            }
            if k > 0 && members.len() <= MAX_LARGE {
                flat.extend_from_slice(&members);
                continue;
            }
            let cell = members
                .par_iter()
                .with_min_len(PAR_GRAIN)
                .map(|&j| 2.0 * reach[j as usize])
                .reduce(|| 0.0, f64::max);
            let pos: Vec<Vector<D>> = members
                .par_iter()
                .with_min_len(PAR_GRAIN)
                .map(|&j| x[j as usize])
                .collect();
            let grid = CellGrid::build_preferring(&pos, cell * CELL_OF_RADIUS, cell);
            grids.push(Level::new(x, reach, Some(&members), cell, grid));
        }
        flat.sort_unstable();
        Levels { grids, flat }
    }

    /// Append particle `i`'s row (the pairs of [`Self::for_each_pair`], sorted, each once) to
    /// `buf` and return its length: one row of [`NeighbourLists::build`] or of a refresh.
    fn push_row(&self, i: usize, x: &[Vector<D>], reach: &[f64], buf: &mut Vec<u32>) -> u32 {
        let start = buf.len();
        self.for_each_pair(i, x, reach, |j| buf.push(j));
        let row = &mut buf[start..];
        row.sort_unstable();
        // a large-h particle can be found both in a cell and on the large list
        let mut len = 0;
        for k in 0..row.len() {
            if k == 0 || row[k] != row[k - 1] {
                row[len] = row[k];
                len += 1;
            }
        }
        buf.truncate(start + len);
        len as u32
    }

    /// Call `f(j)` for every particle `j ≠ i` with `|x_i − x_j|² < (2·max(reach_i, reach_j))²`
    /// (the pairs of [`NeighbourLists::build`]), testing the candidates of each cell from the
    /// levels' own copies in grid order (contiguous reads) instead of through their indices;
    /// the same test on the same values, so the same pairs as [`Self::for_each_candidate`].
    #[inline]
    fn for_each_pair(&self, i: usize, x: &[Vector<D>], reach: &[f64], mut f: impl FnMut(u32)) {
        let (xi, ri) = (&x[i], reach[i]);
        let i32 = i as u32;
        for lv in &self.grids {
            let radius = (2.0 * ri).max(lv.cell);
            lv.grid.for_each_candidate_range(xi, radius, |range| {
                let ids = &lv.id[range.clone()];
                let xs = &lv.x[range.clone()];
                let rs = &lv.reach[range];
                for ((&j, xj), &rj) in ids.iter().zip(xs).zip(rs) {
                    let lim = 2.0 * ri.max(rj);
                    if (xi - xj).norm_squared() < lim * lim && j != i32 {
                        f(j);
                    }
                }
            });
        }
        for &j in &self.flat {
            let lim = 2.0 * ri.max(reach[j as usize]);
            if j != i32 && (xi - x[j as usize]).norm_squared() < lim * lim {
                f(j);
            }
        }
    }
}

/// Compressed rows from chunks of consecutive rows, each chunk its row lengths and their
/// entries: the offsets, and the entries concatenated in chunk order (copied in parallel).
fn concat_rows(n: usize, chunks: &[(Vec<u32>, Vec<u32>)]) -> (Vec<u32>, Vec<u32>) {
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0u32);
    let mut total = 0u32;
    for (counts, _) in chunks {
        for c in counts {
            total += c;
            offsets.push(total);
        }
    }
    let mut indices = vec![0u32; total as usize];
    let mut parts: Vec<(&mut [u32], &[u32])> = Vec::with_capacity(chunks.len());
    let mut rest = &mut indices[..];
    for (_, buf) in chunks {
        let (head, tail) = rest.split_at_mut(buf.len());
        parts.push((head, buf));
        rest = tail;
    }
    parts
        .into_par_iter()
        .for_each(|(dst, src)| dst.copy_from_slice(src));
    (offsets, indices)
}

/// Per-particle neighbour lists in compressed rows, each row sorted by neighbour index.
#[derive(Default)]
pub struct NeighbourLists {
    offsets: Vec<u32>,
    indices: Vec<u32>,
    /// The search radius factor of each particle when the lists were built: the lists hold every
    /// pair with `r < 2·max(reach_i, reach_j)`.
    reach: Vec<f64>,
    /// Positions when the lists were built, flattened (`D` values per particle).
    anchor: Vec<f64>,
    /// The rows' buffer before the last [`NeighbourLists::refresh`], kept so the next one
    /// writes into memory already mapped.
    spare: Vec<u32>,
}

impl NeighbourLists {
    /// Build lists holding every pair `i ≠ j` with `r_ij < 2·max(reach_i, reach_j)`.
    ///
    /// `reach` is a smoothing length with a margin (e.g. `1.2·h`) so that the lists stay valid
    /// while `h` changes within it during the depth iteration.
    pub fn build<const D: usize>(x: &[Vector<D>], reach: &[f64]) -> Self {
        let n = x.len();
        if n == 0 {
            return NeighbourLists {
                offsets: vec![0],
                indices: Vec::new(),
                reach: Vec::new(),
                anchor: Vec::new(),
                spare: Vec::new(),
            };
        }
        let levels = Levels::new(x, reach);
        // Chunks of particles fill one buffer each (few allocations); concatenated in chunk
        // order, so the result does not depend on the thread count. A chunk is already a
        // grain of work (ROW_CHUNK ≥ PAR_GRAIN particles): the chunks are split one by one (with
        // a grain of PAR_GRAIN chunks, every scene below 131,072 particles built its lists
        // on one thread).
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(ROW_CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut counts = Vec::with_capacity(ROW_CHUNK);
                let mut buf: Vec<u32> = Vec::with_capacity(ROW_CHUNK * 40);
                for i in c * ROW_CHUNK..((c + 1) * ROW_CHUNK).min(n) {
                    counts.push(levels.push_row(i, x, reach, &mut buf));
                }
                (counts, buf)
            })
            .collect();
        let (offsets, indices) = concat_rows(n, &chunks);
        let mut anchor = vec![0.0; D * n];
        anchor
            .par_chunks_mut(D)
            .with_min_len(PAR_GRAIN)
            .zip(x.par_iter().with_min_len(PAR_GRAIN))
            .for_each(|(a, p)| a.copy_from_slice(p.as_slice()));
        NeighbourLists {
            offsets,
            indices,
            reach: reach.to_vec(),
            anchor,
            spare: Vec::new(),
        }
    }

    /// The neighbours of particle `i`, sorted by index.
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Number of particles the lists were built for.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Whether the lists are empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether the lists still hold every pair with `r < 2·max(h_i, h_j)` for the particles
    /// now at `x` with smoothing lengths `h` ([`Self::ceiling`] is `Some`).
    ///
    /// Every sum over a row tests the exact kernel support, so any valid lists give the same
    /// bits as freshly built ones: reusing them is invisible in the results.
    pub fn valid_for<const D: usize>(&self, x: &[Vector<D>], h: &[f64]) -> bool {
        self.ceiling(x, h).is_some()
    }

    /// If the lists are valid for the particles now at `x` with smoothing lengths `h`, the
    /// largest smoothing lengths `H ≥ h` they serve: they hold every pair with
    /// `r < 2·max(H_i, H_j)`, so also every pair any `h' ≤ H` needs. For loops that change
    /// `h` but not `x` (the scatter depth solve): computed once, it tells after each pass
    /// whether the lists still hold. `None` when they are not valid (or are for another
    /// particle count).
    ///
    /// A pair missing from the lists had anchors `|a_i − a_j| ≥ 2·max(reach_i, reach_j)`, so
    /// `r ≥ 2·reach_k − d_i − d_j` for `k` the one of the two with the larger `h` now (`d` the
    /// displacements since the anchors). It is outside both supports when
    /// `d_i + d_j ≤ 2·(reach_k − h_k)`, which either of two tests guarantees for every pair:
    /// - **per particle**: every `d_k ≤ c·h_k` and `h_k·(1 + c/2) + d_k/2 ≤ reach_k`, with
    ///   `c` = [`MOVE_SHARE`]: the partner, with the smaller `h`, moved at most `c·h_k`. A fast
    ///   front then invalidates only its own rows, however small the `h` elsewhere (split
    ///   daughters);
    /// - **global**: `h_k + (d_k + d_max)/2 ≤ reach_k`, `d_max` the largest displacement; a
    ///   particle that has barely moved needs only half the margin of the fastest one.
    pub fn ceiling<const D: usize>(&self, x: &[Vector<D>], h: &[f64]) -> Option<Vec<f64>> {
        if x.len() != self.reach.len() || h.len() != x.len() || self.anchor.len() != D * x.len() {
            return None;
        }
        let moved = self.displacements(x);
        let c = MOVE_SHARE;
        let per_particle = h
            .par_iter()
            .with_min_len(PAR_GRAIN)
            .zip(&moved)
            .zip(&self.reach)
            .all(|((h, d), reach)| *d <= c * h && h * (1.0 + 0.5 * c) + 0.5 * d <= *reach);
        if per_particle {
            // at H_k = (reach_k − d_k/2)/(1 + c/2) ≥ h_k the test still holds (d_k ≤ c·H_k)
            return Some(
                moved
                    .par_iter()
                    .with_min_len(PAR_GRAIN)
                    .zip(&self.reach)
                    .map(|(d, reach)| (reach - 0.5 * d) / (1.0 + 0.5 * c))
                    .collect(),
            );
        }
        let dmax = moved
            .par_iter()
            .with_min_len(PAR_GRAIN)
            .cloned()
            .reduce(|| 0.0, f64::max);
        let ceiling: Vec<f64> = moved
            .par_iter()
            .with_min_len(PAR_GRAIN)
            .zip(&self.reach)
            .map(|(d, reach)| reach - 0.5 * (d + dmax))
            .collect();
        h.par_iter()
            .with_min_len(PAR_GRAIN)
            .zip(&ceiling)
            .all(|(h, top)| h <= top)
            .then_some(ceiling)
    }

    /// Each particle's distance from its anchor.
    fn displacements<const D: usize>(&self, x: &[Vector<D>]) -> Vec<f64> {
        x.par_iter()
            .with_min_len(PAR_GRAIN)
            .enumerate()
            .map(|(i, p)| {
                let mut d2 = 0.0;
                for c in 0..D {
                    let e = p[c] - self.anchor[i * D + c];
                    d2 += e * e;
                }
                d2.sqrt()
            })
            .collect()
    }

    /// Add empty, not yet built rows for particles appended at the end of the arrays (split
    /// daughters at `x_new`), keeping every other row. The lists are not valid until the next
    /// [`Self::refresh`], which rebuilds the new rows (their reach is zero, so they are
    /// stale) and adds the new particles to their neighbours' rows; the kept rows still hold
    /// every pair among the old particles.
    pub fn append_unbuilt<const D: usize>(&mut self, x_new: &[Vector<D>]) {
        let end = *self.offsets.last().unwrap_or(&0);
        if self.offsets.is_empty() {
            self.offsets.push(0);
        }
        for p in x_new {
            self.offsets.push(end);
            self.reach.push(0.0);
            self.anchor.extend_from_slice(p.as_slice());
        }
    }

    /// Bring the lists up to date for the particles now at `x` with smoothing lengths `h`,
    /// rebuilding only the rows that need it; afterwards [`Self::valid_for`] holds. Returns
    /// the number of rows rebuilt (`n` for a whole new build).
    ///
    /// Each particle keeps its own anchor (where its row was built) and reach, and row `k`
    /// holds exactly the `j` with `|a_k − a_j| < 2·max(reach_k, reach_j)`, as a build at the
    /// anchors would: a pair is then missing only if it is that far apart, which is what
    /// [`Self::ceiling`]'s proof needs, whether the anchors are of one build or of several.
    /// The rows of the particles that fail its per-particle test (moved more than `c·h` from
    /// their anchor, or `h·(1 + c/2) + d/2 > reach`, `c` = [`MOVE_SHARE`]) are rebuilt at the
    /// present position with reach `margin·h`, against every other particle's anchor and
    /// reach; in the kept rows their old entries are replaced by where they are now in reach
    /// (rows do not grow with stale pairs). The kept rows pass the test by their choice, the
    /// rebuilt ones because `1 + c/2 ≤ margin`. Rows stay sorted and hold every pair a fresh
    /// build at the present positions would, so the sums over them are the same bits (every
    /// sum tests the exact support). When more than half the rows would be rebuilt,
    /// everything is. Rows appended by [`Self::append_unbuilt`] are built here.
    pub fn refresh<const D: usize>(&mut self, x: &[Vector<D>], h: &[f64], margin: f64) -> usize {
        let n = x.len();
        let full = |l: &mut Self| {
            let reach: Vec<f64> = h
                .par_iter()
                .with_min_len(PAR_GRAIN)
                .map(|h| h * margin)
                .collect();
            *l = NeighbourLists::build(x, &reach);
            n
        };
        if n == 0 || n != self.len() || h.len() != n || self.anchor.len() != D * n {
            return full(self);
        }
        debug_assert!(1.0 + 0.5 * MOVE_SHARE <= margin);
        let anchor_of = |a: &[f64], k: usize| Vector::<D>::from_column_slice(&a[k * D..k * D + D]);
        let moved = self.displacements(x);
        let c = MOVE_SHARE;
        let reach = &self.reach;
        let stale: Vec<u32> = (0..n as u32)
            .into_par_iter()
            .with_min_len(PAR_GRAIN)
            .filter(|&k| {
                let k = k as usize;
                let (d, h) = (moved[k], h[k]);
                !(d <= c * h && h * (1.0 + 0.5 * c) + 0.5 * d <= reach[k])
            })
            .collect();
        if stale.is_empty() {
            return 0;
        }
        if 2 * stale.len() > n {
            return full(self);
        }
        for &b in &stale {
            let b = b as usize;
            self.anchor[b * D..b * D + D].copy_from_slice(x[b].as_slice());
            self.reach[b] = margin * h[b];
        }
        let anchors: Vec<Vector<D>> = (0..n)
            .into_par_iter()
            .with_min_len(PAR_GRAIN)
            .map(|k| anchor_of(&self.anchor, k))
            .collect();
        let levels = Levels::new(&anchors, &self.reach);
        // the stale particles' rows, in stale order: ROW_CHUNK rows per buffer
        let stale_chunks: Vec<(Vec<u32>, Vec<u32>)> = stale
            .par_chunks(ROW_CHUNK)
            .map(|part| {
                let mut counts = Vec::with_capacity(part.len());
                let mut buf: Vec<u32> = Vec::with_capacity(part.len() * 64);
                for &b in part {
                    counts.push(levels.push_row(b as usize, &anchors, &self.reach, &mut buf));
                }
                (counts, buf)
            })
            .collect();
        let (row_start, row_entries) = concat_rows(stale.len(), &stale_chunks);
        drop(stale_chunks);
        let row_of = |r: usize| &row_entries[row_start[r] as usize..row_start[r + 1] as usize];
        let mut rebuilt: Vec<u32> = vec![u32::MAX; n];
        for (r, &b) in stale.iter().enumerate() {
            rebuilt[b as usize] = r as u32;
        }
        // the stale particles to add to each kept row, bucketed by row (a counting sort);
        // filled in ascending stale order, so each bucket is sorted
        let mut add_start = vec![0u32; n + 1];
        for r in 0..stale.len() {
            for &j in row_of(r) {
                if rebuilt[j as usize] == u32::MAX {
                    add_start[j as usize + 1] += 1;
                }
            }
        }
        for k in 0..n {
            add_start[k + 1] += add_start[k];
        }
        let mut fill = add_start.clone();
        let mut added = vec![0u32; add_start[n] as usize];
        for (r, &b) in stale.iter().enumerate() {
            for &j in row_of(r) {
                let j = j as usize;
                if rebuilt[j] == u32::MAX {
                    added[fill[j] as usize] = b;
                    fill[j] += 1;
                }
            }
        }
        drop(fill);
        // the new rows: their lengths, then each chunk of rows written in place into one
        // buffer (the previous rows' buffer of the last refresh, reused)
        let mut out = std::mem::take(&mut self.spare);
        let old = &*self;
        let lens: Vec<u32> = (0..n)
            .into_par_iter()
            .with_min_len(PAR_GRAIN)
            .map(|k| {
                let new = &added[add_start[k] as usize..add_start[k + 1] as usize];
                if rebuilt[k] != u32::MAX {
                    row_of(rebuilt[k] as usize).len() as u32
                } else {
                    let kept = old
                        .of(k)
                        .iter()
                        .filter(|&&j| rebuilt[j as usize] == u32::MAX);
                    (kept.count() + new.len()) as u32
                }
            })
            .collect();
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0u32);
        let mut total = 0u32;
        for l in &lens {
            total += l;
            offsets.push(total);
        }
        out.clear();
        out.resize(total as usize, 0);
        let mut parts: Vec<(usize, &mut [u32])> = Vec::with_capacity(n.div_ceil(ROW_CHUNK));
        let mut rest = &mut out[..];
        for c in 0..n.div_ceil(ROW_CHUNK) {
            let (first, last) = (c * ROW_CHUNK, ((c + 1) * ROW_CHUNK).min(n));
            let (head, tail) = rest.split_at_mut((offsets[last] - offsets[first]) as usize);
            parts.push((first, head));
            rest = tail;
        }
        let offs = &offsets;
        parts.into_par_iter().for_each(|(first, dst)| {
            let last = (first + ROW_CHUNK).min(n);
            let base = offs[first] as usize;
            for k in first..last {
                let row = &mut dst[offs[k] as usize - base..offs[k + 1] as usize - base];
                let new = &added[add_start[k] as usize..add_start[k + 1] as usize];
                if rebuilt[k] != u32::MAX {
                    row.copy_from_slice(row_of(rebuilt[k] as usize));
                    continue;
                }
                if new.is_empty() && row.len() == old.of(k).len() {
                    // no entry dropped, none added
                    row.copy_from_slice(old.of(k));
                    continue;
                }
                // the kept entries (the rebuilt particles' old ones dropped) merged with
                // the rebuilt particles now in reach: two sorted runs, disjoint
                let mut new = new.iter().copied().peekable();
                let mut w = 0;
                for &j in old.of(k) {
                    if rebuilt[j as usize] != u32::MAX {
                        continue;
                    }
                    while let Some(b) = new.next_if(|&b| b < j) {
                        row[w] = b;
                        w += 1;
                    }
                    row[w] = j;
                    w += 1;
                }
                for b in new {
                    row[w] = b;
                    w += 1;
                }
                debug_assert_eq!(w, row.len());
            }
        });
        self.spare = std::mem::replace(&mut self.indices, out);
        self.offsets = offsets;
        stale.len()
    }

    /// Total number of stored pairs (diagnostics).
    pub fn pair_count(&self) -> usize {
        self.indices.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_match_brute_force_with_one_huge_particle() {
        let mut x = Vec::new();
        let mut reach = Vec::new();
        for i in 0..30 {
            for j in 0..20 {
                x.push(Vector::<2>::new(
                    i as f64 * 0.1 + 0.013 * j as f64,
                    j as f64 * 0.1,
                ));
                reach.push(0.12);
            }
        }
        reach[17] = 1.5; // a near-dry particle with a huge h
        reach[300] = 0.6;
        let lists = NeighbourLists::build(&x, &reach);
        for i in 0..x.len() {
            let want: Vec<u32> = (0..x.len())
                .filter(|&j| j != i && (x[i] - x[j]).norm() < 2.0 * reach[i].max(reach[j]))
                .map(|j| j as u32)
                .collect();
            assert_eq!(lists.of(i), &want[..], "row {i}");
        }
    }

    #[test]
    fn lists_match_brute_force_with_many_levels_of_h() {
        // reach from 0.05 to ~0.9 over the box, like a front of near-dry particles: several
        // levels with their own grids, and a flat list for the largest
        let mut x = Vec::new();
        let mut reach = Vec::new();
        for i in 0..60 {
            for j in 0..40 {
                let (a, b) = (i as f64 * 0.05, j as f64 * 0.05);
                x.push(Vector::<2>::new(a + 0.007 * (j % 3) as f64, b));
                let e = (a / 3.0).powi(4);
                reach.push(0.06 * (1.0 + 14.0 * e));
            }
        }
        reach[5] = 2.0;
        let lists = NeighbourLists::build(&x, &reach);
        let levels = Levels::new(&x, &reach);
        assert!(levels.grids.len() >= 2, "{} grids", levels.grids.len());
        assert!(!levels.flat.is_empty());
        for i in 0..x.len() {
            let want: Vec<u32> = (0..x.len())
                .filter(|&j| j != i && (x[i] - x[j]).norm() < 2.0 * reach[i].max(reach[j]))
                .map(|j| j as u32)
                .collect();
            assert_eq!(lists.of(i), &want[..], "row {i}");
        }
    }

    #[test]
    fn one_dimensional_lists() {
        let x: Vec<Vector<1>> = (0..100).map(|i| Vector::<1>::new(i as f64)).collect();
        let reach = vec![1.2; 100];
        let lists = NeighbourLists::build(&x, &reach);
        assert_eq!(lists.of(0), &[1, 2]);
        assert_eq!(lists.of(50), &[48, 49, 51, 52]);
    }

    /// Lists called valid after particles moved (some far, most little) and `h` changed must
    /// hold every pair within `2·max(h_i, h_j)`; and the per-particle test must accept more
    /// than the global one would (a still lattice beside one fast particle).
    #[test]
    fn valid_lists_hold_every_pair_after_uneven_moves() {
        let mut x = Vec::new();
        for i in 0..40 {
            for j in 0..30 {
                x.push(Vector::<2>::new(i as f64 * 0.1, j as f64 * 0.1));
            }
        }
        let h0 = vec![0.12; x.len()];
        let reach: Vec<f64> = h0.iter().map(|h| h * 1.25).collect();
        let lists = NeighbourLists::build(&x, &reach);
        let mut seed = 7u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut accepted_beyond_global = 0;
        for trial in 0..200 {
            let fast = trial % x.len();
            let mut y = x.clone();
            let mut h = h0.clone();
            for (k, p) in y.iter_mut().enumerate() {
                let scale = if k == fast {
                    0.05
                } else {
                    0.02 * (trial % 4) as f64 / 3.0
                };
                *p += Vector::<2>::new(rnd(), rnd()) * scale;
                h[k] *= 1.0 + 0.05 * rnd();
            }
            if !lists.valid_for(&y, &h) {
                continue;
            }
            let dmax = (0..y.len())
                .map(|k| (y[k] - x[k]).norm())
                .fold(0.0, f64::max);
            if (0..y.len()).any(|k| h[k] + dmax > reach[k]) {
                accepted_beyond_global += 1;
            }
            for i in 0..y.len() {
                for j in 0..y.len() {
                    if i != j && (y[i] - y[j]).norm() < 2.0 * h[i].max(h[j]) {
                        assert!(lists.of(i).contains(&(j as u32)), "trial {trial}: {i}-{j}");
                    }
                }
            }
        }
        assert!(
            accepted_beyond_global > 0,
            "the per-particle test accepted nothing more"
        );
    }

    /// Lists refreshed again and again as particles drift (a fast stream through a slow
    /// lattice, `h` changing) stay valid, hold every pair within `2·max(h_i, h_j)`, keep
    /// their rows sorted and duplicate-free, and rebuild only part of the rows.
    #[test]
    fn refreshed_lists_hold_every_pair_and_rebuild_only_stale_rows() {
        let mut x = Vec::new();
        for i in 0..40 {
            for j in 0..30 {
                x.push(Vector::<2>::new(i as f64 * 0.1, j as f64 * 0.1));
            }
        }
        let n = x.len();
        let mut h = vec![0.12; n];
        let margin = 1.25;
        let reach: Vec<f64> = h.iter().map(|h| h * margin).collect();
        let mut lists = NeighbourLists::build(&x, &reach);
        let mut seed = 11u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut partial, mut rows_rebuilt) = (0, 0);
        for step in 0..60 {
            for (k, p) in x.iter_mut().enumerate() {
                // rows 0..5 of the lattice stream fast along x, the rest creep
                let speed = if k % 30 < 5 { 0.02 } else { 0.002 };
                *p += Vector::<2>::new(speed + 0.2 * speed * rnd(), 0.2 * speed * rnd());
                h[k] *= 1.0 + 0.01 * rnd();
            }
            if lists.valid_for(&x, &h) {
                continue;
            }
            let rebuilt = lists.refresh(&x, &h, margin);
            if rebuilt < n {
                partial += 1;
                rows_rebuilt += rebuilt;
            }
            assert!(
                lists.valid_for(&x, &h),
                "step {step}: not valid after refresh"
            );
            for i in 0..n {
                let row = lists.of(i);
                assert!(row.windows(2).all(|w| w[0] < w[1]), "step {step}: row {i}");
                for j in 0..n {
                    if i != j && (x[i] - x[j]).norm() < 2.0 * h[i].max(h[j]) {
                        assert!(row.contains(&(j as u32)), "step {step}: {i}-{j} missing");
                    }
                }
            }
            assert_rows_match_anchors(&lists, step);
        }
        assert!(partial > 10, "{partial} partial refreshes");
        assert!(
            rows_rebuilt < partial * n / 3,
            "{rows_rebuilt} rows in {partial} refreshes of {n}"
        );
    }

    /// Every row is exactly what a build at the anchors with the stored reaches would hold:
    /// refreshed rows drop the pairs their particles moved out of.
    fn assert_rows_match_anchors(lists: &NeighbourLists, step: usize) {
        let n = lists.len();
        let a = |k: usize| Vector::<2>::new(lists.anchor[2 * k], lists.anchor[2 * k + 1]);
        for i in 0..n {
            let want: Vec<u32> = (0..n)
                .filter(|&j| {
                    let lim = 2.0 * lists.reach[i].max(lists.reach[j]);
                    j != i && (a(i) - a(j)).norm_squared() < lim * lim
                })
                .map(|j| j as u32)
                .collect();
            assert_eq!(lists.of(i), &want[..], "step {step}: row {i}");
        }
    }

    /// Particles appended after a build (split daughters) get their rows at the next
    /// refresh and are added to their neighbours' rows; until then the lists are not valid.
    #[test]
    fn appended_particles_are_listed_after_the_refresh() {
        let mut x = Vec::new();
        for i in 0..20 {
            for j in 0..20 {
                x.push(Vector::<2>::new(i as f64 * 0.1, j as f64 * 0.1));
            }
        }
        let mut h = vec![0.12; x.len()];
        let reach: Vec<f64> = h.iter().map(|h| h * 1.25).collect();
        let mut lists = NeighbourLists::build(&x, &reach);
        // six daughters around each of three mothers, whose h shrinks
        let mut new = Vec::new();
        for &m in &[21usize, 150, 377] {
            h[m] *= 0.9;
            for k in 0..6 {
                let t = k as f64 * std::f64::consts::PI / 3.0;
                new.push(x[m] + Vector::<2>::new(t.cos(), t.sin()) * 0.04);
            }
        }
        lists.append_unbuilt(&new);
        x.extend_from_slice(&new);
        h.resize(x.len(), 0.108);
        assert_eq!(lists.len(), x.len());
        assert!(
            !lists.valid_for(&x, &h),
            "unbuilt rows must not pass as valid"
        );
        let rebuilt = lists.refresh(&x, &h, 1.25);
        assert!(
            rebuilt >= new.len() && rebuilt < x.len() / 2,
            "{rebuilt} rows rebuilt"
        );
        assert!(lists.valid_for(&x, &h));
        for i in 0..x.len() {
            let row = lists.of(i);
            assert!(row.windows(2).all(|w| w[0] < w[1]), "row {i}");
            for j in 0..x.len() {
                if i != j && (x[i] - x[j]).norm() < 2.0 * h[i].max(h[j]) {
                    assert!(row.contains(&(j as u32)), "{i}-{j} missing");
                }
            }
        }
        assert_rows_match_anchors(&lists, 0);
    }

    /// The per-particle test keeps lists valid when one large-`h` particle has moved farther
    /// than the smallest `h` allows under the global test, and what [`NeighbourLists::ceiling`]
    /// returns is a bound the lists really serve: every pair within `2·max(H_i, H_j)` is held.
    #[test]
    fn the_ceiling_is_served_by_the_lists() {
        let mut x = Vec::new();
        let mut h = Vec::new();
        for i in 0..30 {
            for j in 0..30 {
                x.push(Vector::<2>::new(i as f64 * 0.05, j as f64 * 0.05));
                // a coarse half and a fine half
                h.push(if i < 15 { 0.12 } else { 0.03 });
            }
        }
        let reach: Vec<f64> = h.iter().map(|h| h * 1.25).collect();
        let lists = NeighbourLists::build(&x, &reach);
        // coarse particles move by 0.2 h, fine ones barely
        let mut y = x.clone();
        for (k, p) in y.iter_mut().enumerate() {
            let d = if h[k] > 0.1 { 0.2 * h[k] } else { 0.001 * h[k] };
            *p += Vector::<2>::new(d * 0.6, d * 0.8);
        }
        let dmax = (0..y.len())
            .map(|k| (y[k] - x[k]).norm())
            .fold(0.0, f64::max);
        assert!(
            (0..y.len()).any(|k| h[k] + 0.5 * dmax > reach[k]),
            "the global test alone would reject these lists"
        );
        let top = lists
            .ceiling(&y, &h)
            .expect("valid by the per-particle test");
        for i in 0..y.len() {
            assert!(top[i] >= h[i]);
            for j in 0..y.len() {
                if i != j && (y[i] - y[j]).norm() < 2.0 * top[i].max(top[j]) {
                    assert!(lists.of(i).contains(&(j as u32)), "{i}-{j} missing");
                }
            }
        }
    }
}
