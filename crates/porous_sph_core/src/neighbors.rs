//! Neighbour search: a uniform cell grid with a counting sort (default), a k-d tree (kiddo) and a
//! brute-force oracle, all producing the same compact CSR neighbour list.
//!
//! A pair (i, j), i ≠ j, is listed when |x_i − x_j| < 2 max(h_i, h_j), the support of the
//! symmetric pair kernel. The list for particle i is `indices[offsets[i]..offsets[i+1]]`, sorted
//! in the grid's cell enumeration order (deterministic for any thread count). Every pass of a
//! substep reuses the one list; only indices are stored (4 bytes a pair), distances are
//! recomputed in each pass because that is cheaper than the memory traffic of storing them.
//!
//! Layout choice: the grid sorts particles by cell ([`CellGrid::build`] returns the permutation),
//! the caller gathers its arrays in that order, so neighbours are close in memory. The rejected
//! alternative, `Vec<Vec<u32>>` per particle, costs one allocation per particle per substep and
//! was measured slower (docs/design.md §2).

use crate::periodic::Periodicity;
use glam::Vec3A;
use rayon::prelude::*;

/// Particles per parallel work item; fixed so the output never depends on the thread count.
pub const CHUNK: usize = 512;

/// Compressed sparse row neighbour list.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NeighborList {
    /// `offsets[i]..offsets[i+1]` is particle i's range in `indices`; length N + 1.
    pub offsets: Vec<u32>,
    /// Neighbour indices, concatenated.
    pub indices: Vec<u32>,
}

impl NeighborList {
    /// Neighbours of particle `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when the list covers no particles.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total number of directed pairs.
    pub fn pair_count(&self) -> usize {
        self.indices.len()
    }

    /// Builds a list from per-chunk results (concatenated in chunk order).
    fn from_chunks(n: usize, chunks: Vec<(Vec<u32>, Vec<u32>)>) -> Self {
        let total: usize = chunks.iter().map(|c| c.1.len()).sum();
        let mut offsets = Vec::with_capacity(n + 1);
        let mut indices = Vec::with_capacity(total);
        offsets.push(0u32);
        for (counts, idx) in chunks {
            for c in counts {
                let last = *offsets.last().unwrap_or(&0);
                offsets.push(last + c);
            }
            indices.extend_from_slice(&idx);
        }
        Self { offsets, indices }
    }

    /// Writes into `out` the pairs of this list that lie inside the kernel support at `pos`:
    /// |x_i − x_j|² < (support_ratio · max(h_i, h_j) · (1 + [`SUPPORT_ROUNDING_MARGIN`]))²,
    /// in the same order. A Verlet list ([`CellGrid::verlet_list`]) keeps the pairs of its
    /// skin so it can be reused while particles move; every pair beyond the support adds an
    /// exact zero to a kernel sum, so the passes of a substep that neither move particles
    /// nor look past the support give the same bits on this list, at the cost of one distance
    /// per pair once a substep (measured, criterion `passes/*/97336` on one thread: the
    /// density pass costs 147 ms on a Verlet list with a 0.2 h skin, 56 ms on this one, the
    /// cut 66 ms; docs/design.md §2.0). The margin
    /// keeps every pair whose kernel could be non-zero after the rounding of r/h. Only the
    /// rows with `cut(i)` are written; the others are left empty (the passes that read them
    /// keep the Verlet list: a copy would cost about as much as the cut). `out`'s buffers are
    /// reused; the result does not depend on the thread count.
    pub fn retain_within_into(
        &self,
        pos: &[Vec3A],
        h: &[f32],
        support_ratio: f32,
        periodic: &Periodicity,
        cut: impl Fn(usize) -> bool + Sync,
        out: &mut NeighborList,
    ) {
        let n = self.len();
        let scale = support_ratio * (1.0 + SUPPORT_ROUNDING_MARGIN);
        // Each chunk filters into its own segment of `out.indices`, as long as the chunk's
        // cut rows in this list; the serial pass below closes the segments up. The buffer
        // keeps its contents between calls (every kept entry is written before it is read),
        // so only its growth is zeroed.
        let chunks = n.div_ceil(CHUNK);
        let rows = |c: usize| c * CHUNK..((c + 1) * CHUNK).min(n);
        let seg_len: Vec<usize> = (0..chunks)
            .map(|c| rows(c).filter(|&i| cut(i)).map(|i| self.of(i).len()).sum())
            .collect();
        out.indices.resize(seg_len.iter().sum(), 0);
        out.offsets.clear();
        out.offsets.resize(n + 1, 0);
        let mut segments = Vec::with_capacity(chunks);
        let mut rest = &mut out.indices[..];
        for &len in &seg_len {
            let (seg, tail) = rest.split_at_mut(len);
            segments.push(seg);
            rest = tail;
        }
        let kept: Vec<usize> = segments
            .into_par_iter()
            .zip(out.offsets[1..].par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (seg, counts))| {
                let mut k = 0usize;
                for (a, count) in counts.iter_mut().enumerate() {
                    let i = c * CHUNK + a;
                    if !cut(i) {
                        *count = 0;
                        continue;
                    }
                    let (pi, hi) = (pos[i], h[i]);
                    let before = k;
                    for &j in self.of(i) {
                        let d = periodic.delta(pi, pos[j as usize]);
                        let keep = within(d, hi, h[j as usize], scale);
                        // Branch-free filter: write always, advance only for a kept pair.
                        seg[k] = j;
                        k += usize::from(keep);
                    }
                    *count = (k - before) as u32;
                }
                k
            })
            .collect();
        let (mut start, mut write) = (0usize, 0usize);
        for (&k, &len) in kept.iter().zip(&seg_len) {
            out.indices.copy_within(start..start + k, write);
            start += len;
            write += k;
        }
        out.indices.truncate(write);
        for i in 0..n {
            out.offsets[i + 1] += out.offsets[i];
        }
    }

    /// The same list with each particle's neighbours sorted by index (for comparisons).
    pub fn sorted(&self) -> Self {
        let mut out = self.clone();
        for i in 0..self.len() {
            let (a, b) = (out.offsets[i] as usize, out.offsets[i + 1] as usize);
            out.indices[a..b].sort_unstable();
        }
        out
    }
}

#[inline]
fn within(d: Vec3A, hi: f32, hj: f32, support_ratio: f32) -> bool {
    let s = support_ratio * hi.max(hj);
    d.length_squared() < s * s
}

/// Relative widening of the support in [`NeighborList::retain_within_into`] (dimensionless): a
/// pair is kept up to (1 + margin) support radii, so that no pair whose kernel is non-zero
/// after f32 rounding of r/h (a few ulp, ~1e-7) is dropped.
pub const SUPPORT_ROUNDING_MARGIN: f32 = 1e-5;

/// Uniform grid of cubic-ish cells, particles sorted by cell.
#[derive(Debug, Clone, Default)]
pub struct CellGrid {
    origin: Vec3A,
    cell: Vec3A,
    dims: [i64; 3],
    /// `cell_start[c]..cell_start[c+1]` are the (sorted) particles in cell c.
    cell_start: Vec<u32>,
    periodic: [bool; 3],
}

/// Largest number of cells a grid may have per particle before cells are enlarged.
const MAX_CELLS_PER_PARTICLE: i64 = 8;

/// Particles per outlier that [`bulk_bounds`] may leave outside the grid's box on each side of
/// each axis (the most extreme ⌊n/OUTLIER_FRACTION⌋ + 1).
const OUTLIER_FRACTION: usize = 1000;

/// The box the grid spans: per axis, the range of the particles without the few most extreme
/// on each side ([`OUTLIER_FRACTION`]), grown by one cell. Particles outside are clamped into
/// the edge cells; that keeps every pair within one cell of each other (clamping is monotone
/// and never moves two coordinates apart), so the lists stay exact, while a stray drop falling
/// far from the scene no longer stretches the box: with the plain bounding box the cells had
/// to grow with the box to keep their count bounded, and every list build then compared each
/// particle with hundreds of times more candidates.
fn bulk_bounds(pos: &[Vec3A], cell: f32) -> (Vec3A, Vec3A) {
    let n = pos.len();
    if n == 0 {
        return (Vec3A::ZERO, Vec3A::ZERO);
    }
    let k = (n / OUTLIER_FRACTION + 1).min((n - 1) / 2);
    let (mut lo, mut hi) = (Vec3A::ZERO, Vec3A::ZERO);
    let mut v: Vec<f32> = Vec::with_capacity(n);
    for a in 0..3 {
        v.clear();
        v.extend(pos.iter().map(|p| p[a]));
        let (_, &mut low, _) = v.select_nth_unstable_by(k, f32::total_cmp);
        let (_, &mut high, _) = v.select_nth_unstable_by(n - 1 - k, f32::total_cmp);
        let full = pos
            .iter()
            .fold((f32::MAX, f32::MIN), |(l, h), p| (l.min(p[a]), h.max(p[a])));
        // Outliers only: a box that loses no particle keeps its exact extent.
        lo[a] = if full.0 < low - cell {
            low - cell
        } else {
            full.0
        };
        hi[a] = if full.1 > high + cell {
            high + cell
        } else {
            full.1
        };
    }
    (lo, hi)
}

impl CellGrid {
    /// Builds the grid over `pos` with cells no smaller than `min_cell` (m) and returns it with
    /// the permutation `perm` such that `pos[perm[k]]` is the k-th particle in cell order
    /// (stable counting sort). Along periodic axes the grid spans the periodic box exactly.
    pub fn build(pos: &[Vec3A], min_cell: f32, periodic: &Periodicity) -> (Self, Vec<u32>) {
        let n = pos.len();
        let (lo, hi) = bulk_bounds(pos, min_cell);
        let mut cell_len = min_cell.max(1e-9);
        let (mut origin, mut cell, mut dims);
        loop {
            origin = lo;
            cell = Vec3A::splat(cell_len);
            dims = [0i64; 3];
            for a in 0..3 {
                if periodic.active[a] {
                    let len = periodic.length[a];
                    let k = ((len / cell_len).floor() as i64).max(1);
                    origin[a] = periodic.min[a];
                    cell[a] = len / k as f32;
                    dims[a] = k;
                } else {
                    dims[a] = (((hi[a] - lo[a]) / cell_len).floor() as i64)
                        .saturating_add(1)
                        .max(1);
                }
            }
            // Checked: a particle flung far away (an exploding body before its stage stops
            // the run) must make the cells coarser, not overflow the count.
            let total = dims[0]
                .checked_mul(dims[1])
                .and_then(|d| d.checked_mul(dims[2]));
            if total.is_some_and(|t| t <= MAX_CELLS_PER_PARTICLE * (n as i64) + 1024) {
                break;
            }
            cell_len *= 2.0;
        }
        let mut grid = Self {
            origin,
            cell,
            dims,
            cell_start: Vec::new(),
            periodic: periodic.active,
        };
        let ncell = (dims[0] * dims[1] * dims[2]) as usize;
        let keys: Vec<u32> = pos.iter().map(|p| grid.cell_index(*p) as u32).collect();
        let mut start = vec![0u32; ncell + 1];
        for &k in &keys {
            start[k as usize + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut perm = vec![0u32; n];
        for (i, &k) in keys.iter().enumerate() {
            perm[fill[k as usize] as usize] = i as u32;
            fill[k as usize] += 1;
        }
        grid.cell_start = start;
        (grid, perm)
    }

    /// Edge lengths of a cell (m).
    pub fn cell_size(&self) -> Vec3A {
        self.cell
    }

    #[inline]
    fn coords(&self, p: Vec3A) -> [i64; 3] {
        let mut c = [0i64; 3];
        for a in 0..3 {
            let mut v = ((p[a] - self.origin[a]) / self.cell[a]).floor() as i64;
            if self.periodic[a] {
                v = v.rem_euclid(self.dims[a]);
            } else {
                v = v.clamp(0, self.dims[a] - 1);
            }
            c[a] = v;
        }
        c
    }

    #[inline]
    fn cell_index(&self, p: Vec3A) -> usize {
        let c = self.coords(p);
        ((c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]) as usize
    }

    /// The particle index ranges of the distinct neighbour cells (3×3×3 block, wrapped on
    /// periodic axes) of the cell of `p`. Cells adjacent along x are contiguous in the sorted
    /// order, so each (y, z) row of up to three cells is one range (9 ranges instead of 27).
    fn neighbor_ranges(&self, p: Vec3A, out: &mut Vec<(u32, u32)>) {
        out.clear();
        let c = self.coords(p);
        let mut ranges = [[0i64; 3]; 3];
        let mut counts = [0usize; 3];
        for a in 1..3 {
            for d in -1..=1i64 {
                let mut v = c[a] + d;
                if self.periodic[a] {
                    v = v.rem_euclid(self.dims[a]);
                } else if v < 0 || v >= self.dims[a] {
                    continue;
                }
                if !ranges[a][..counts[a]].contains(&v) {
                    ranges[a][counts[a]] = v;
                    counts[a] += 1;
                }
            }
        }
        // x: a contiguous run unless it wraps periodically.
        let nx = self.dims[0];
        let mut xruns = [(0i64, 0i64); 3];
        let mut nruns = 0;
        if self.periodic[0] && nx < 3 {
            xruns[0] = (0, nx - 1);
            nruns = 1;
        } else if self.periodic[0] {
            let (lo, hi) = (c[0] - 1, c[0] + 1);
            if lo < 0 {
                xruns[0] = (0, hi);
                xruns[1] = (nx - 1, nx - 1);
                nruns = 2;
            } else if hi >= nx {
                xruns[0] = (lo, nx - 1);
                xruns[1] = (0, 0);
                nruns = 2;
            } else {
                xruns[0] = (lo, hi);
                nruns = 1;
            }
        } else {
            xruns[0] = ((c[0] - 1).max(0), (c[0] + 1).min(nx - 1));
            nruns = nruns.max(1);
        }
        for &z in &ranges[2][..counts[2]] {
            for &y in &ranges[1][..counts[1]] {
                let row = (z * self.dims[1] + y) * nx;
                for &(x0, x1) in &xruns[..nruns] {
                    let a = self.cell_start[(row + x0) as usize];
                    let b = self.cell_start[(row + x1) as usize + 1];
                    if b > a {
                        out.push((a, b));
                    }
                }
            }
        }
    }

    /// Marks the particles (in sorted order) whose own list is needed: those with `needs[k]`
    /// (fluid, porous), and every other particle whose cell touches (3×3×3) a cell holding
    /// such a particle. A wall particle farther away is never within a support radius of a
    /// fluid or porous particle (cells are at least one support radius wide), so its list,
    /// volume and pressure are never read: deep wall layers then cost one flag each.
    pub fn active_mask(&self, sorted_pos: &[Vec3A], needs: &[bool]) -> Vec<bool> {
        let ncell = self.cell_start.len().saturating_sub(1);
        let mut marked = vec![false; ncell];
        let mut dilated = vec![false; ncell];
        let mut ranges = Vec::with_capacity(27);
        let mut cell = 0usize;
        for (k, p) in sorted_pos.iter().enumerate() {
            while self.cell_start[cell + 1] as usize <= k {
                cell += 1;
            }
            if needs[k] && !dilated[cell] {
                dilated[cell] = true;
                // Mark the cell ranges around this one: one lookup per touched cell row.
                self.neighbor_ranges(*p, &mut ranges);
                for &(a, b) in &ranges {
                    let (a, b) = (a as usize, b as usize);
                    let mut c = cell_of(&self.cell_start, a);
                    while c < ncell && (self.cell_start[c] as usize) < b {
                        marked[c] = true;
                        c += 1;
                    }
                }
                marked[cell] = true;
            }
        }
        let mut active = vec![false; sorted_pos.len()];
        for c in 0..ncell {
            if marked[c] {
                for a in &mut active[self.cell_start[c] as usize..self.cell_start[c + 1] as usize] {
                    *a = true;
                }
            }
        }
        active
    }

    /// Builds the CSR list over particles already sorted by this grid (`sorted_pos[k]` is
    /// `pos[perm[k]]`), with per-particle smoothing lengths `h` in the same order.
    pub fn neighbor_list(
        &self,
        sorted_pos: &[Vec3A],
        h: &[f32],
        support_ratio: f32,
        periodic: &Periodicity,
    ) -> NeighborList {
        self.neighbor_list_masked(sorted_pos, h, support_ratio, periodic, None)
    }

    /// [`CellGrid::neighbor_list`] where particles with `active[k] == false` get an empty list
    /// (they still appear in the lists of active particles).
    pub fn neighbor_list_masked(
        &self,
        sorted_pos: &[Vec3A],
        h: &[f32],
        support_ratio: f32,
        periodic: &Periodicity,
        active: Option<&[bool]>,
    ) -> NeighborList {
        self.verlet_list(sorted_pos, h, support_ratio, 0.0, periodic, active)
    }

    /// Verlet list: pairs closer than 2·max(h_i, h_j) + `skin` (m), so the list stays a superset
    /// of the true neighbours while no particle has moved more than skin/2 (the kernels vanish
    /// beyond the support, so extra pairs cost time, never accuracy). The grid's cells must be
    /// at least one support radius plus the skin wide.
    pub fn verlet_list(
        &self,
        sorted_pos: &[Vec3A],
        h: &[f32],
        support_ratio: f32,
        skin: f32,
        periodic: &Periodicity,
        active: Option<&[bool]>,
    ) -> NeighborList {
        let n = sorted_pos.len();
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let lo = c * CHUNK;
                let hi = (lo + CHUNK).min(n);
                let mut counts = Vec::with_capacity(hi - lo);
                let mut idx = Vec::with_capacity((hi - lo) * 64);
                let mut cells = Vec::with_capacity(27);
                for i in lo..hi {
                    let before = idx.len();
                    if active.is_some_and(|a| !a[i]) {
                        counts.push(0);
                        continue;
                    }
                    let pi = sorted_pos[i];
                    self.neighbor_ranges(pi, &mut cells);
                    for &(a, b) in &cells {
                        for j in a as usize..b as usize {
                            let s = support_ratio * h[i].max(h[j]) + skin;
                            if j != i && periodic.delta(pi, sorted_pos[j]).length_squared() < s * s
                            {
                                idx.push(j as u32);
                            }
                        }
                    }
                    counts.push((idx.len() - before) as u32);
                }
                (counts, idx)
            })
            .collect();
        NeighborList::from_chunks(n, chunks)
    }

    /// Calls `f(i, j)` for every listed pair without materialising a list: the bare cell-list
    /// enumeration that is the floor a neighbour stage is measured against (docs/design.md §2).
    /// Returns the number of pairs found, summed over fixed chunks.
    pub fn for_each_pair_count(
        &self,
        sorted_pos: &[Vec3A],
        h: &[f32],
        support_ratio: f32,
        periodic: &Periodicity,
    ) -> u64 {
        let n = sorted_pos.len();
        (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let lo = c * CHUNK;
                let hi = (lo + CHUNK).min(n);
                let mut cells = Vec::with_capacity(27);
                let mut count = 0u64;
                for i in lo..hi {
                    let pi = sorted_pos[i];
                    self.neighbor_ranges(pi, &mut cells);
                    for &(a, b) in &cells {
                        for j in a as usize..b as usize {
                            if j != i
                                && within(
                                    periodic.delta(pi, sorted_pos[j]),
                                    h[i],
                                    h[j],
                                    support_ratio,
                                )
                            {
                                count += 1;
                            }
                        }
                    }
                }
                count
            })
            .collect::<Vec<u64>>()
            .iter()
            .sum()
    }
}

/// The cell holding sorted particle `k` (binary search in the cell starts).
fn cell_of(cell_start: &[u32], k: usize) -> usize {
    cell_start.partition_point(|&s| s as usize <= k) - 1
}

/// Brute-force O(N²) neighbour list: the oracle the fast searches are tested against.
pub fn brute_force(
    pos: &[Vec3A],
    h: &[f32],
    support_ratio: f32,
    periodic: &Periodicity,
) -> NeighborList {
    let n = pos.len();
    let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let lo = c * CHUNK;
            let hi = (lo + CHUNK).min(n);
            let mut counts = Vec::new();
            let mut idx = Vec::new();
            for i in lo..hi {
                let before = idx.len();
                for j in 0..n {
                    if j != i && within(periodic.delta(pos[i], pos[j]), h[i], h[j], support_ratio) {
                        idx.push(j as u32);
                    }
                }
                counts.push((idx.len() - before) as u32);
            }
            (counts, idx)
        })
        .collect();
    NeighborList::from_chunks(n, chunks)
}

/// Neighbour list from a k-d tree (kiddo). Not periodic: callers use the grid for periodic
/// domains. Neighbours of each particle are sorted by index.
pub fn kd_tree(pos: &[Vec3A], h: &[f32], support_ratio: f32) -> NeighborList {
    use kiddo::{KdTree, SquaredEuclidean};
    let n = pos.len();
    let mut tree: KdTree<f32, 3> = KdTree::with_capacity(n.max(1));
    for (i, p) in pos.iter().enumerate() {
        tree.add(&[p.x, p.y, p.z], i as u64);
    }
    let h_max = h.iter().copied().fold(0.0f32, f32::max);
    let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let lo = c * CHUNK;
            let hi = (lo + CHUNK).min(n);
            let mut counts = Vec::new();
            let mut idx = Vec::new();
            for i in lo..hi {
                let r = support_ratio * h[i].max(h_max);
                let p = pos[i];
                let found = tree.within_unsorted::<SquaredEuclidean>(&[p.x, p.y, p.z], r * r);
                let before = idx.len();
                for nb in found {
                    let j = nb.item as usize;
                    if j != i && within(pos[i] - pos[j], h[i], h[j], support_ratio) {
                        idx.push(j as u32);
                    }
                }
                idx[before..].sort_unstable();
                counts.push((idx.len() - before) as u32);
            }
            (counts, idx)
        })
        .collect();
    NeighborList::from_chunks(n, chunks)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn cloud(n: usize, seed: u64, extent: f32) -> Vec<Vec3A> {
        let mut r = SplitMix64::new(seed);
        (0..n)
            .map(|_| {
                Vec3A::new(
                    r.next_f32() * extent,
                    r.next_f32() * extent,
                    r.next_f32() * extent,
                )
            })
            .collect()
    }

    fn grid_list(pos: &[Vec3A], h: &[f32], per: &Periodicity) -> NeighborList {
        let hmax = h.iter().copied().fold(0.0, f32::max);
        let (grid, perm) = CellGrid::build(pos, 2.0 * hmax, per);
        let sp: Vec<Vec3A> = perm.iter().map(|&k| pos[k as usize]).collect();
        let sh: Vec<f32> = perm.iter().map(|&k| h[k as usize]).collect();
        let list = grid.neighbor_list(&sp, &sh, 2.0, per);
        // Map back to original indices so lists are comparable.
        let mut inv = vec![0u32; pos.len()];
        for (k, &p) in perm.iter().enumerate() {
            inv[p as usize] = k as u32;
        }
        let mut offsets = vec![0u32];
        let mut indices = Vec::new();
        for &slot in &inv {
            let mut nb: Vec<u32> = list
                .of(slot as usize)
                .iter()
                .map(|&k| perm[k as usize])
                .collect();
            nb.sort_unstable();
            indices.extend(nb);
            offsets.push(indices.len() as u32);
        }
        NeighborList { offsets, indices }
    }

    #[test]
    fn grid_and_kdtree_equal_brute_force_with_mixed_h() {
        let pos = cloud(3000, 7, 1.0);
        let mut r = SplitMix64::new(99);
        let h: Vec<f32> = (0..pos.len()).map(|_| 0.04 + 0.05 * r.next_f32()).collect();
        let none = Periodicity::none();
        let brute = brute_force(&pos, &h, 2.0, &none).sorted();
        assert!(
            brute.pair_count() > 10 * pos.len(),
            "test needs real neighbourhoods"
        );
        assert_eq!(grid_list(&pos, &h, &none), brute);
        assert_eq!(kd_tree(&pos, &h, 2.0).sorted(), brute);
    }

    /// Stray particles far from the rest (a drop that fell through, one flung away) are
    /// clamped into the edge cells: the list still equals brute force, including the pair of
    /// strays next to each other, and the cells keep their size (with the plain bounding box
    /// the cell-count cap doubled them to 1.92 m here: the whole 0.5 m cloud in one cell, each
    /// particle compared with all 3000 instead of about 140).
    #[test]
    fn stray_particles_far_away_keep_the_cells_small_and_the_list_exact() {
        let mut pos = cloud(3000, 13, 0.5);
        pos.push(Vec3A::new(0.2, 0.3, -500.0));
        pos.push(Vec3A::new(0.21, 0.3, -500.0));
        pos.push(Vec3A::new(30.0, -7.0, 0.2));
        let h = vec![0.03f32; pos.len()];
        let none = Periodicity::none();
        let brute = brute_force(&pos, &h, 2.0, &none).sorted();
        assert_eq!(grid_list(&pos, &h, &none), brute);
        let stray = brute.of(3000);
        assert_eq!(stray, &[3001], "the two strays see each other");
        let (grid, _) = CellGrid::build(&pos, 0.06, &none);
        assert!(
            grid.cell_size().max_element() <= 0.06 * 1.0001,
            "cells grew to {}",
            grid.cell_size()
        );
    }

    /// The support list cut from a Verlet list after the particles moved (by less than half
    /// the skin) holds exactly the pairs of a fresh list without skin at the new positions
    /// (the rows not cut: empty),
    /// in the Verlet list's order, across a periodic seam, with mixed h, for any number of
    /// threads (the chunks' segments are closed up in order).
    #[test]
    fn support_list_cut_from_a_moved_verlet_list_equals_a_fresh_list() {
        let n = 3000;
        let mut pos = cloud(n, 17, 1.0);
        let mut r = SplitMix64::new(5);
        let h: Vec<f32> = (0..n).map(|_| 0.06 + 0.02 * r.next_f32()).collect();
        let per = Periodicity::new([true, false, false], Vec3A::ZERO, Vec3A::ONE);
        let skin = 0.02;
        let (grid, perm) = CellGrid::build(&pos, 0.16 + skin, &per);
        pos = perm.iter().map(|&k| pos[k as usize]).collect();
        let h: Vec<f32> = perm.iter().map(|&k| h[k as usize]).collect();
        let verlet = grid.verlet_list(&pos, &h, 2.0, skin, &per, None);
        let moved: Vec<Vec3A> = pos
            .iter()
            .map(|&p| {
                let d = Vec3A::new(r.next_f32(), r.next_f32(), r.next_f32()) - 0.5;
                per.wrap(p + d * (0.9 * skin / 3f32.sqrt()))
            })
            .collect();
        let mut cut = NeighborList::default();
        verlet.retain_within_into(&moved, &h, 2.0, &per, |i| i % 7 != 3, &mut cut);
        assert!(
            cut.pair_count() < verlet.pair_count(),
            "the skin must hold pairs"
        );
        assert!(cut.pair_count() > 10 * n, "test needs real neighbourhoods");
        let fresh = brute_force(&moved, &h, 2.0 * (1.0 + SUPPORT_ROUNDING_MARGIN), &per);
        let (cut_sorted, fresh) = (cut.sorted(), fresh.sorted());
        for i in 0..n {
            if i % 7 == 3 {
                assert!(cut.of(i).is_empty(), "uncut row {i}");
            } else {
                assert_eq!(cut_sorted.of(i), fresh.of(i), "pairs of particle {i}");
            }
        }
        for i in (0..n).filter(|i| i % 7 != 3) {
            let kept: Vec<u32> = verlet
                .of(i)
                .iter()
                .copied()
                .filter(|j| cut.of(i).contains(j))
                .collect();
            assert_eq!(cut.of(i), kept.as_slice(), "order of particle {i}");
        }
        let single = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("one-thread pool");
        let mut cut1 = NeighborList::default();
        single.install(|| {
            verlet.retain_within_into(&moved, &h, 2.0, &per, |i| i % 7 != 3, &mut cut1)
        });
        assert_eq!(cut1, cut);
    }

    #[test]
    fn periodic_grid_equals_periodic_brute_force_on_thin_slab() {
        // Slab only two supports thick in z: neighbour cells wrap onto each other.
        let mut pos = cloud(2000, 3, 1.0);
        for p in &mut pos {
            p.z *= 0.1;
        }
        let h = vec![0.025f32; pos.len()];
        let per = Periodicity::new([true, false, true], Vec3A::ZERO, Vec3A::new(1.0, 1.0, 0.1));
        let brute = brute_force(&pos, &h, 2.0, &per).sorted();
        assert_eq!(grid_list(&pos, &h, &per), brute);
    }

    #[test]
    fn periodic_grid_equals_brute_force_with_x_periodic_and_wrapping() {
        let pos = cloud(2500, 5, 1.0);
        let h = vec![0.06f32; pos.len()];
        let per = Periodicity::new([true, true, false], Vec3A::ZERO, Vec3A::ONE);
        let brute = brute_force(&pos, &h, 2.0, &per).sorted();
        assert_eq!(grid_list(&pos, &h, &per), brute);
    }

    #[test]
    fn masked_list_keeps_every_pair_of_a_needed_particle() {
        // Every neighbour of a "needed" particle must have its own full list too (so that
        // per-neighbour quantities such as wall volumes are available).
        let pos = cloud(4000, 21, 1.0);
        let h = vec![0.03f32; pos.len()];
        let none = Periodicity::none();
        let (grid, perm) = CellGrid::build(&pos, 0.06, &none);
        let sp: Vec<Vec3A> = perm.iter().map(|&k| pos[k as usize]).collect();
        let needs: Vec<bool> = sp.iter().map(|p| p.x < 0.3).collect();
        let active = grid.active_mask(&sp, &needs);
        let full = grid.neighbor_list(&sp, &h, 2.0, &none);
        let masked = grid.neighbor_list_masked(&sp, &h, 2.0, &none, Some(&active));
        let mut skipped = 0;
        for i in 0..sp.len() {
            if needs[i] {
                assert_eq!(masked.of(i), full.of(i));
                for &j in full.of(i) {
                    assert!(
                        active[j as usize],
                        "neighbour of a needed particle is inactive"
                    );
                    assert_eq!(masked.of(j as usize), full.of(j as usize));
                }
            }
            if !active[i] {
                skipped += 1;
            }
        }
        assert!(
            skipped > 1000,
            "the mask should skip far particles: {skipped}"
        );
    }

    #[test]
    fn list_is_identical_for_one_and_two_threads() {
        let pos = cloud(5000, 11, 1.0);
        let h = vec![0.03f32; pos.len()];
        let none = Periodicity::none();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let a = one.install(|| grid_list(&pos, &h, &none));
        let b = two.install(|| grid_list(&pos, &h, &none));
        assert_eq!(a, b);
    }
}
