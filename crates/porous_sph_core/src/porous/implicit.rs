//! Porous–porous exchange of the `Darcy` model: backward Euler on the potential Ψ with
//! positions frozen, in the mass-conservative mixed form \[CBZ90\] (module docs of
//! [`crate::porous`] give the derivation).
//!
//! Unknown Ψ_i of every free porous particle; fixed particles are Dirichlet nodes. Residual
//!
//! R_i(Ψ) = ρ_f φ_iV_i (S_i(Ψ_i) − S^n_i) + Δt Σ_j T_ij λ_ij (Ψ_i − Ψ_j),
//!
//! T_ij the two-point transmissibility ([`super::state::transmissibility`]), λ_ij = S^β of the
//! upwind particle, S_i(Ψ) the inverse state law. Each iteration solves J δ = −R with
//! J = diag(ρ_f φV dS/dΨ) + Δt L_λ (+ the upwind dk_r/dΨ terms in Newton mode), by
//! Jacobi-preconditioned BiCGStab (Newton in k_r, default) or CG (Picard, k_r lagged,
//! symmetric positive definite), with a backtracking line search on max_i |R_i|/(ρ_f φ_iV_i).
//! The final update applies the limited, antisymmetric pair fluxes at the last iterate, so mass
//! is exact whatever the residual.
//!
//! # Cost
//! - Every solve runs on a compact system: its nodes (the porous particles taking part) and
//!   their interacting pairs (T_ij ≠ 0) in CSR form over node indices. T_ij is computed once
//!   per solve, or taken from a [`TransmissibilityCache`] kept across solves by particle id
//!   ([`exchange_porous_wet_cached`], what the ECS runs).
//! - One pass over the pairs per evaluated iterate gives its residual and its Jacobian
//!   together (k_r per node, upwinded where a pair is used); the Jacobian of the accepted
//!   line-search trial is the next iteration's.
//! - The Krylov matrix keeps only the couplings that can change a step (`NEGLIGIBLE_COUPLING`;
//!   in the sponge-pour bench 60 % of the pairs are left out, 35 % of all pairs being exactly
//!   zero because both ends are at S = 0), so a matrix–vector product costs a fraction of an
//!   evaluation.
//! - The flux limiter runs only when some particle would leave its bounds (otherwise all its
//!   factors are 1).
//! - Results do not depend on the thread count: per-pair passes are parallel over rows, each
//!   row summed in CSR order, and sums use fixed chunks. The solve runs inside the rayon pool
//!   ([`rayon::scope`]) so that its many short parallel passes do not each pay a hand-off from
//!   the calling thread, and short vectors are updated on one thread.
//!
//! Measured on the sponge-pour bench state (5272 nodes, 255 k pairs; 5 Newton and 34 BiCGStab
//! iterations): about 21 ms a solve on one thread (80 ms before this layout), half of it in the
//! six evaluations, a third in the Krylov solves, 6 % in the pair setup (cached) and 8 % in the
//! final flux update; 17–19 ms on two threads (the matrix–vector products are too short to
//! gain much from the second).

use super::constitutive as law;
use super::limiter;
use super::material::Permeability;
use super::state::{transmissibility, update_pressures_at, PorousContext, PorousState};
use crate::kernel::Kernel;
use crate::krylov::{self, dot};
use crate::neighbors::NeighborList;
use crate::periodic::Periodicity;
use crate::reduce;
use glam::Vec3A;
use rayon::prelude::*;

/// Settings of the implicit porous–porous solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImplicitSettings {
    /// Largest number of nonlinear (Picard/Newton) iterations, default 60.
    pub max_iterations: usize,
    /// Convergence: max_i |R_i| / (ρ_f φ_i V_i), in saturation units, default 1e−7.
    pub tolerance: f64,
    /// Convergence also needs max_i |R_i| / (ρ_f φ_i V_i dS/dΨ) below this (Pa), default 1:
    /// the potential error, which in saturated zones is K_w times the saturation residual.
    pub potential_tolerance: f64,
    /// Largest number of CG iterations per linear solve, default 2000.
    pub max_cg_iterations: usize,
    /// CG stops at ‖r‖₂ ≤ `cg_tolerance` ‖b‖₂, default 1e−4: an inexact Newton step
    /// \[Eisenstat & Walker 1996\] — the nonlinear tolerances above decide the accuracy, the
    /// final mass update is exact whatever the iterate, and a tighter linear solve only costs
    /// Krylov iterations (measured: T6/T7 results unchanged at 1e−4 and 1e−9, 15–20 % faster).
    pub cg_tolerance: f64,
    /// Halvings of the step in the line search, default 6.
    pub line_search_steps: usize,
    /// Newton also in k_r (upwind derivative in the Jacobian, BiCGStab), default true; false:
    /// Picard with k_r lagged (symmetric Jacobian, CG). Quadratic instead of linear
    /// convergence at a sharp front (β = 7: about 5 instead of 25 iterations a step).
    pub newton_relative_permeability: bool,
}

impl Default for ImplicitSettings {
    fn default() -> Self {
        Self {
            max_iterations: 60,
            tolerance: 1e-7,
            potential_tolerance: 1.0,
            max_cg_iterations: 2000,
            cg_tolerance: 1e-4,
            line_search_steps: 6,
            newton_relative_permeability: true,
        }
    }
}

/// What one implicit step did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImplicitStats {
    /// Nonlinear iterations performed.
    pub iterations: usize,
    /// CG iterations summed over the nonlinear iterations.
    pub cg_iterations: usize,
    /// Final max_i |R_i| / (ρ_f φ_i V_i) (saturation units).
    pub residual: f64,
    /// Final max_i |R_i| / (ρ_f φ_i V_i dS/dΨ) (Pa).
    pub potential_residual: f64,
    /// True when both residuals met their tolerances.
    pub converged: bool,
    /// Net liquid mass given by fixed particles to the body (kg; negative: taken out).
    pub boundary_inflow: f64,
    /// Particles whose fluxes the limiter scaled down.
    pub limited_particles: usize,
}

/// Rows per parallel task of the per-row passes (a row holds one particle's ~50 pairs).
const ROW_CHUNK: usize = 128;

/// The pairs of a block of consecutive rows: columns, T_ij, and the length of each row.
type RowBlock = (Vec<u32>, Vec<f64>, Vec<u32>);

/// The compact pair system of one solve: its nodes and their interacting pairs.
struct Pairs {
    /// Context index of every node (porous particles taking part), ascending.
    nodes: Vec<u32>,
    /// Pairs with T_ij ≠ 0 in node indices, each row in the neighbour order of the context
    /// (or of the context the transmissibility cache was built on).
    list: NeighborList,
    /// T_ij of every pair (kg/(s·Pa)), aligned with `list.indices`.
    t: Vec<f64>,
}

impl Pairs {
    /// The pairs among `nodes` (ascending porous context indices) of which at least one end is
    /// free, with their transmissibilities.
    fn build(ctx: &PorousContext, st: &PorousState, nodes: Vec<u32>) -> Self {
        let mut local = vec![u32::MAX; ctx.len()];
        for (k, &i) in nodes.iter().enumerate() {
            local[i as usize] = k as u32;
        }
        let nl = ctx.neighbors;
        let blocks: Vec<RowBlock> = nodes
            .par_chunks(ROW_CHUNK)
            .map(|rows| {
                let (mut cols, mut ts, mut lens) = (Vec::new(), Vec::new(), Vec::new());
                for &i in rows {
                    let i = i as usize;
                    let before = cols.len();
                    for &j in nl.of(i) {
                        let lj = local[j as usize];
                        if lj == u32::MAX || (st.fixed[i] && st.fixed[j as usize]) {
                            continue;
                        }
                        let t = pair_transmissibility(ctx, st, i, j as usize);
                        if t != 0.0 {
                            cols.push(lj);
                            ts.push(t);
                        }
                    }
                    lens.push((cols.len() - before) as u32);
                }
                (cols, ts, lens)
            })
            .collect();
        Self::assemble(nodes, blocks)
    }

    /// Concatenates per-block rows (columns, T, row lengths) into the CSR of `nodes`.
    fn assemble(nodes: Vec<u32>, blocks: Vec<RowBlock>) -> Self {
        let edges: usize = blocks.iter().map(|b| b.0.len()).sum();
        let mut offsets = Vec::with_capacity(nodes.len() + 1);
        let mut indices = Vec::with_capacity(edges);
        let mut t = Vec::with_capacity(edges);
        offsets.push(0u32);
        for (cols, ts, lens) in blocks {
            let mut end = indices.len() as u32;
            for len in lens {
                end += len;
                offsets.push(end);
            }
            indices.extend_from_slice(&cols);
            t.extend_from_slice(&ts);
        }
        Self {
            nodes,
            list: NeighborList { offsets, indices },
            t,
        }
    }

    fn len(&self) -> usize {
        self.nodes.len()
    }

    #[inline]
    fn row(&self, k: usize) -> std::ops::Range<usize> {
        self.list.offsets[k] as usize..self.list.offsets[k + 1] as usize
    }

    /// Per-pair storage `data` cut into the pieces of the row blocks
    /// [b·ROW_CHUNK, (b + 1)·ROW_CHUNK), for parallel passes over rows.
    fn blocks<'d, T>(&self, mut data: &'d mut [T]) -> Vec<&'d mut [T]> {
        let off = &self.list.offsets;
        let mut out = Vec::with_capacity(self.len().div_ceil(ROW_CHUNK));
        for k0 in (0..self.len()).step_by(ROW_CHUNK) {
            let k1 = (k0 + ROW_CHUNK).min(self.len());
            let (head, tail) = std::mem::take(&mut data).split_at_mut((off[k1] - off[k0]) as usize);
            out.push(head);
            data = tail;
        }
        out
    }

    /// `f(k, row of data)` for every row k, in parallel, on per-pair storage `data`; the
    /// per-row results of `f`, in row order.
    fn map_rows<R: Send>(
        &self,
        data: &mut [f64],
        f: impl Fn(usize, &mut [f64]) -> R + Sync,
    ) -> Vec<R> {
        let off = &self.list.offsets;
        let out: Vec<Vec<R>> = self
            .blocks(data)
            .into_par_iter()
            .enumerate()
            .map(|(b, piece)| {
                let k0 = b * ROW_CHUNK;
                let k1 = (k0 + ROW_CHUNK).min(self.len());
                let base = off[k0] as usize;
                (k0..k1)
                    .map(|k| {
                        let (a, b) = (off[k] as usize - base, off[k + 1] as usize - base);
                        f(k, &mut piece[a..b])
                    })
                    .collect()
            })
            .collect();
        out.into_iter().flatten().collect()
    }
}

/// T_ij of a pair of porous context particles i, j (0 when they do not interact).
pub(crate) fn pair_transmissibility(
    ctx: &PorousContext,
    st: &PorousState,
    i: usize,
    j: usize,
) -> f64 {
    let (mi, mj) = (
        &ctx.materials[st.material[i] as usize],
        &ctx.materials[st.material[j] as usize],
    );
    transmissibility(
        ctx,
        i,
        j,
        &st.permeability[i],
        &st.permeability[j],
        mi.liquid_viscosity,
        mj.liquid_viscosity,
        st.volume[i],
        st.volume[j],
        &st.second_moment[i],
        &st.second_moment[j],
    )
}

/// What T_ij depends on, per particle ([`transmissibility`]): a cached pair is reused only
/// while both of its particles still have exactly these inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PairInputs {
    pos: Vec3A,
    h: f32,
    permeability: Permeability,
    viscosity: f64,
    volume: f64,
    second_moment: [f64; 6],
}

impl PairInputs {
    fn of(ctx: &PorousContext, st: &PorousState, i: usize) -> Self {
        Self {
            pos: ctx.pos[i],
            h: ctx.h[i],
            permeability: st.permeability[i],
            viscosity: ctx.materials[st.material[i] as usize].liquid_viscosity,
            volume: st.volume[i],
            second_moment: st.second_moment[i],
        }
    }
}

/// The context constants T_ij depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PairConstants {
    kernel: Kernel,
    periodic: Periodicity,
    fluid_density: f64,
}

/// T_ij of every interacting porous pair, by stable particle id, kept across solves
/// ([`exchange_porous_wet_cached`]). For a body at rest T_ij (a pure function of the two
/// particles' positions, h, permeability, viscosity, volume and second moment) is the same
/// step after step, while the neighbour list and the particle order change at every list
/// rebuild. A solve reuses the cache when every solved particle still has the inputs recorded
/// at the build, compared exactly, so nothing can go stale: a moved, deformed or
/// re-parametrised particle, or one unknown to the cache, makes it rebuild (for bodies that
/// keep moving, only at the 1st, 2nd, 4th, … stale solve in a row; the others compute their
/// pairs directly). Rows keep the neighbour order of the context they were built on.
#[derive(Debug, Clone, Default)]
pub struct TransmissibilityCache {
    /// `offsets[id]..offsets[id + 1]` is the row of particle `id` in `neighbors` and `t`.
    offsets: Vec<u32>,
    /// Neighbour ids.
    neighbors: Vec<u64>,
    /// T_ij (kg/(s·Pa)), aligned with `neighbors`.
    t: Vec<f64>,
    /// Inputs of every id at the build (`None`: not a porous particle of that context).
    inputs: Vec<Option<PairInputs>>,
    constants: Option<PairConstants>,
    builds: u64,
    /// Solves in a row that found the cache stale.
    misses: u64,
}

impl TransmissibilityCache {
    /// Times the cache was (re)built.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Records T_ij of every interacting pair of porous particles of `ctx` (`ids`: the stable
    /// id of every context particle).
    fn rebuild(&mut self, ctx: &PorousContext, st: &PorousState, ids: &[u64]) {
        let porous: Vec<u32> = (0..ctx.len() as u32)
            .filter(|&i| ctx.is_porous(i as usize))
            .collect();
        let nl = ctx.neighbors;
        let rows: Vec<(Vec<u64>, Vec<f64>, Vec<u32>)> = porous
            .par_chunks(ROW_CHUNK)
            .map(|chunk| {
                let (mut nbr, mut ts, mut lens) = (Vec::new(), Vec::new(), Vec::new());
                for &i in chunk {
                    let i = i as usize;
                    let before = nbr.len();
                    for &j in nl.of(i) {
                        let j = j as usize;
                        if !ctx.is_porous(j) {
                            continue;
                        }
                        let t = pair_transmissibility(ctx, st, i, j);
                        if t != 0.0 {
                            nbr.push(ids[j]);
                            ts.push(t);
                        }
                    }
                    lens.push((nbr.len() - before) as u32);
                }
                (nbr, ts, lens)
            })
            .collect();
        let size = porous
            .iter()
            .map(|&i| ids[i as usize] as usize + 1)
            .max()
            .unwrap_or(0);
        let mut len = vec![0u32; size + 1];
        let mut start = vec![0usize; porous.len()];
        let mut k = 0;
        let mut at = 0;
        for (_, _, lens) in &rows {
            for &l in lens {
                len[ids[porous[k] as usize] as usize] = l;
                start[k] = at;
                at += l as usize;
                k += 1;
            }
        }
        self.offsets.clear();
        self.offsets.push(0);
        let mut end = 0;
        for &l in &len[..size] {
            end += l;
            self.offsets.push(end);
        }
        let (all_nbr, all_t): (Vec<u64>, Vec<f64>) = rows
            .into_iter()
            .flat_map(|(nbr, ts, _)| nbr.into_iter().zip(ts))
            .unzip();
        self.neighbors = vec![0; at];
        self.t = vec![0.0; at];
        self.inputs = vec![None; size];
        for (k, &i) in porous.iter().enumerate() {
            let i = i as usize;
            let id = ids[i] as usize;
            let (a, l) = (self.offsets[id] as usize, len[id] as usize);
            self.neighbors[a..a + l].copy_from_slice(&all_nbr[start[k]..start[k] + l]);
            self.t[a..a + l].copy_from_slice(&all_t[start[k]..start[k] + l]);
            self.inputs[id] = Some(PairInputs::of(ctx, st, i));
        }
        self.constants = Some(PairConstants {
            kernel: ctx.kernel,
            periodic: *ctx.periodic,
            fluid_density: ctx.fluid_density,
        });
        self.builds += 1;
    }

    /// The pairs of `nodes` ([`Pairs::build`]) from the cache, or `None` when some node's
    /// inputs differ from those recorded (or it is unknown).
    fn pairs(
        &self,
        ctx: &PorousContext,
        st: &PorousState,
        ids: &[u64],
        nodes: &[u32],
    ) -> Option<Pairs> {
        let constants = PairConstants {
            kernel: ctx.kernel,
            periodic: *ctx.periodic,
            fluid_density: ctx.fluid_density,
        };
        if self.constants != Some(constants) {
            return None;
        }
        let size = self.inputs.len();
        // Node index of every cached id among the nodes, and whether that node is fixed.
        let mut slot = vec![u32::MAX; size];
        for (k, &i) in nodes.iter().enumerate() {
            let id = ids[i as usize] as usize;
            if id < size {
                slot[id] = k as u32;
            }
        }
        let fixed: Vec<bool> = nodes.iter().map(|&i| st.fixed[i as usize]).collect();
        let blocks: Option<Vec<RowBlock>> = nodes
            .par_chunks(ROW_CHUNK)
            .map(|rows| {
                let mut lens = Vec::with_capacity(rows.len());
                let mut cols = Vec::new();
                let mut ts = Vec::new();
                for &i in rows {
                    let i = i as usize;
                    let id = ids[i] as usize;
                    if id >= size || self.inputs[id] != Some(PairInputs::of(ctx, st, i)) {
                        return None;
                    }
                    let before = cols.len();
                    let row = self.offsets[id] as usize..self.offsets[id + 1] as usize;
                    cols.reserve(row.len());
                    ts.reserve(row.len());
                    let fixed_i = st.fixed[i];
                    for (&nid, &t) in self.neighbors[row.clone()].iter().zip(&self.t[row]) {
                        // Neighbours outside the nodes (or no longer in the context) drop out.
                        let lj = slot[nid as usize];
                        if lj == u32::MAX || (fixed_i && fixed[lj as usize]) {
                            continue;
                        }
                        cols.push(lj);
                        ts.push(t);
                    }
                    lens.push((cols.len() - before) as u32);
                }
                Some((cols, ts, lens))
            })
            .collect();
        Some(Pairs::assemble(nodes.to_vec(), blocks?))
    }
}

/// The pairs of `nodes` from `cache` when given (rebuilt when stale), else computed.
fn pairs_of(
    ctx: &PorousContext,
    st: &PorousState,
    nodes: Vec<u32>,
    cache: Option<(&[u64], &mut TransmissibilityCache)>,
) -> Pairs {
    let Some((ids, cache)) = cache else {
        return Pairs::build(ctx, st, nodes);
    };
    assert_eq!(ids.len(), ctx.len(), "one id per context particle");
    if let Some(p) = cache.pairs(ctx, st, ids, &nodes) {
        cache.misses = 0;
        return p;
    }
    // A body that moves or deforms changes its inputs at every solve: rebuilding the cache
    // (all porous particles) each time would cost more than computing the solved pairs, so
    // after a miss it is rebuilt only at the 1st, 2nd, 4th, 8th, … miss in a row.
    cache.misses += 1;
    if !cache.misses.is_power_of_two() {
        return Pairs::build(ctx, st, nodes);
    }
    cache.rebuild(ctx, st, ids);
    // Inputs that never compare equal (NaN) cannot be cached.
    cache
        .pairs(ctx, st, ids, &nodes)
        .unwrap_or_else(|| Pairs::build(ctx, st, nodes))
}

/// k_r of the upwind (higher-Ψ) end of pair (k, j) with Ψ_k − Ψ_j = `dpsi`; the larger one
/// on a tie.
#[inline]
fn upwind(dpsi: f64, kr_k: f64, kr_j: f64) -> f64 {
    if dpsi > 0.0 {
        kr_k
    } else if dpsi < 0.0 {
        kr_j
    } else {
        kr_k.max(kr_j)
    }
}

/// Couplings |J_kj| ≤ `NEGLIGIBLE_COUPLING` · ρ_f φ_k V_k dS_k/dΨ (the storage term, at most
/// J_kk) are left out of the Krylov matrix (dimensionless): they change (J δ)_k by at most
/// that fraction of J_kk times Σ_j |δ_j| / |δ_k| — 1e−12 × ~50 pairs is eight orders below the
/// linear tolerance, i.e. round-off for the Newton step (measured: absorbed masses change by
/// 1e−15 of ρ_f φV, iteration counts not at all). Most pairs of a dry particle are such
/// (k_r = S^β of the upwind end, S ≪ 1) or exactly 0 (S = 0).
const NEGLIGIBLE_COUPLING: f64 = 1e-12;

/// The matrix J = diag − off of one nonlinear iteration. Row k keeps the couplings to free
/// nodes above [`NEGLIGIBLE_COUPLING`], in CSR order, in the first `len[k]` of its pair slots
/// (`cols`, `vals` are aligned with the pairs).
struct Jacobian {
    diag: Vec<f64>,
    len: Vec<u32>,
    cols: Vec<u32>,
    vals: Vec<f64>,
}

impl Jacobian {
    /// y = J v (v and y vanish on fixed nodes).
    fn matvec(&self, pairs: &Pairs, v: &[f64], y: &mut Vec<f64>) {
        (0..pairs.len())
            .into_par_iter()
            .with_min_len(ROW_CHUNK)
            .map(|k| {
                let a = pairs.list.offsets[k] as usize;
                let b = a + self.len[k] as usize;
                let mut y = self.diag[k] * v[k];
                for (&c, &col) in self.vals[a..b].iter().zip(&self.cols[a..b]) {
                    y -= c * v[col as usize];
                }
                y
            })
            .collect_into_vec(y);
    }

    /// 1/diag on free nodes with a positive diagonal, else 0 (Jacobi).
    fn jacobi(&self, active: &[bool]) -> Vec<f64> {
        (0..self.diag.len())
            .map(|k| {
                if active[k] && self.diag[k] > 0.0 {
                    1.0 / self.diag[k]
                } else {
                    0.0
                }
            })
            .collect()
    }
}

/// What the pair loops read of a neighbour: Ψ, k_r, dk_r/dΨ and whether it is free, in one
/// cache line.
#[derive(Debug, Clone, Copy, Default)]
#[repr(align(32))]
struct NodeLinear {
    psi: f64,
    kr: f64,
    dkr: f64,
    free: bool,
}

/// Per-node data of one solve (node index k, context index `pairs.nodes[k]`).
struct System<'a> {
    ctx: &'a PorousContext<'a>,
    st: &'a PorousState,
    pairs: &'a Pairs,
    /// Free (not fixed) nodes: the unknowns.
    active: Vec<bool>,
    /// ρ_f φ V (kg).
    pore_mass: Vec<f64>,
    s_old: Vec<f64>,
    /// Relative permeability exponent β of every node.
    beta: Vec<f64>,
    dt: f64,
}

impl System<'_> {
    fn n(&self) -> usize {
        self.pairs.len()
    }

    /// Evaluates the iterate `it.psi`: S, k_r, dS/dΨ and dk_r/dΨ of every node, then in one
    /// pass over the pairs the residual R_k (kg; 0 for fixed nodes), its norms, and the
    /// Jacobian `jac` at that Ψ (assembled here, before the iterate is accepted or the solve
    /// has converged, because it shares every per-pair term with the residual).
    fn evaluate(&self, settings: &ImplicitSettings, it: &mut Iterate, jac: &mut Jacobian) {
        let (ctx, st, p, dt) = (self.ctx, self.st, self.pairs, self.dt);
        let psi = &it.psi;
        let nodes: Vec<(f64, f64, NodeLinear)> = (0..self.n())
            .into_par_iter()
            .with_min_len(ROW_CHUNK)
            .map(|k| {
                let i = p.nodes[k] as usize;
                let free = self.active[k];
                let s = if free {
                    st.saturation_at_potential(ctx, i, psi[k])
                } else {
                    st.saturation[i]
                };
                let kr = law::relative_permeability(s, self.beta[k]);
                let (slope, dkr) = if free {
                    let m = &ctx.materials[st.material[i] as usize];
                    let pr = psi[k] - ctx.gravity_potential(i) - st.pore_pressure[i];
                    let slope = law::saturation_slope(
                        pr,
                        m.capillary_pressure,
                        m.capillary_exponent,
                        m.pore_water_modulus,
                    );
                    // d(S^β)/dΨ (Newton in k_r), 0 in Picard mode and where k_r is flat.
                    let dkr = if settings.newton_relative_permeability && s > 0.0 && s < 1.0 {
                        self.beta[k] * s.powf(self.beta[k] - 1.0) * slope
                    } else {
                        0.0
                    };
                    (slope, dkr)
                } else {
                    (0.0, 0.0)
                };
                let lin = NodeLinear {
                    psi: psi[k],
                    kr,
                    dkr,
                    free,
                };
                (s, slope, lin)
            })
            .collect();
        it.s.clear();
        it.slope.clear();
        it.lin.clear();
        for (s, slope, lin) in nodes {
            it.s.push(s);
            it.slope.push(slope);
            it.lin.push(lin);
        }
        let (lin, s, slope) = (&it.lin, &it.s, &it.slope);
        it.r.resize(self.n(), 0.0);
        // Row k: R_k = ρ_f φV (S_k − S^n_k) + Δt Σ_j T_kj λ_kj (Ψ_k − Ψ_j), and the Jacobian's
        // off-diagonal a_e (J_kj = −a_e) of every pair and its diagonal; the upwind k_r's
        // derivative enters row k through the pairs k is upwind of (diagonal) and through those
        // j is upwind of (off-diagonal).
        let Jacobian {
            diag,
            len,
            cols,
            vals,
        } = jac;
        p.blocks(cols)
            .into_par_iter()
            .zip(p.blocks(vals))
            .zip(diag.par_chunks_mut(ROW_CHUNK))
            .zip(len.par_chunks_mut(ROW_CHUNK))
            .zip(it.r.par_chunks_mut(ROW_CHUNK))
            .enumerate()
            .for_each(|(b, ((((cols, vals), diag), len), r))| {
                let k0 = b * ROW_CHUNK;
                let base = p.list.offsets[k0] as usize;
                let rows = diag.iter_mut().zip(len.iter_mut()).zip(r.iter_mut());
                for (k, ((d_k, len_k), r_k)) in (k0..).zip(rows) {
                    *len_k = 0;
                    if !self.active[k] {
                        *d_k = 0.0;
                        *r_k = 0.0;
                        continue;
                    }
                    let storage = self.pore_mass[k] * slope[k];
                    // Dropped couplings are below that fraction of the storage term, which is
                    // at most the diagonal.
                    let drop = NEGLIGIBLE_COUPLING * storage;
                    let mut d = storage;
                    let mut flux = 0.0;
                    let start = p.list.offsets[k] as usize - base;
                    let mut kept = start;
                    let me = lin[k];
                    let row = p.row(k);
                    for (&t, &j) in p.t[row.clone()].iter().zip(&p.list.indices[row]) {
                        let other = lin[j as usize];
                        // Ψ_j − Ψ_k is exactly −dpsi, and the terms of the end that is not
                        // upwind are exact zeros.
                        let dpsi = me.psi - other.psi;
                        let lam = upwind(dpsi, me.kr, other.kr);
                        flux += t * lam * dpsi;
                        let a = dt * t * lam;
                        d += a;
                        d += dt * t * dpsi.max(0.0) * me.dkr;
                        let a = a + dt * t * (-dpsi).max(0.0) * other.dkr;
                        // Branch-free compaction: the slot is overwritten unless kept.
                        cols[kept] = j;
                        vals[kept] = a;
                        kept += usize::from(other.free && a.abs() > drop);
                    }
                    *d_k = d;
                    *len_k = (kept - start) as u32;
                    *r_k = self.pore_mass[k] * (s[k] - self.s_old[k]) + dt * flux;
                }
            });
        let r = &it.r;
        let free = || (0..self.n()).filter(|&k| self.active[k]);
        it.norm = free()
            .map(|k| (r[k] / self.pore_mass[k]).abs())
            .fold(0.0, f64::max);
        // Residual as a potential error |R_k| / (ρ_f φV dS/dΨ) (Pa): in saturated zones a
        // saturation residual δS is a pressure error K_w δS.
        it.norm_psi = free()
            .map(|k| (r[k] / (self.pore_mass[k] * slope[k])).abs())
            .fold(0.0, f64::max);
    }
}

/// A nonlinear iterate and what [`System::evaluate`] derives from it.
#[derive(Default)]
struct Iterate {
    psi: Vec<f64>,
    s: Vec<f64>,
    /// dS/dΨ (0 on fixed nodes).
    slope: Vec<f64>,
    lin: Vec<NodeLinear>,
    /// R_k (kg).
    r: Vec<f64>,
    /// max_k |R_k| / (ρ_f φV) (saturation units).
    norm: f64,
    /// max_k |R_k| / (ρ_f φV dS/dΨ) (Pa).
    norm_psi: f64,
}

/// Jacobi-preconditioned CG ([`krylov::pcg`]) for J x = b on the free nodes (J symmetric
/// positive definite in Picard mode), from x = 0. Returns iterations.
fn pcg(sys: &System, jac: &Jacobian, b: &[f64], x: &mut [f64], max_it: usize, tol: f64) -> usize {
    x.iter_mut().for_each(|v| *v = 0.0);
    let bnorm = dot(b, b).sqrt();
    if bnorm == 0.0 {
        return 0;
    }
    let inv = jac.jacobi(&sys.active);
    krylov::pcg(
        |v, out| jac.matvec(sys.pairs, v, out),
        &inv,
        b,
        x,
        max_it,
        |r| dot(r, r).sqrt() <= tol * bnorm,
    )
}

/// Jacobi-preconditioned BiCGStab ([`krylov::bicgstab`]) for the (nonsymmetric) Newton
/// Jacobian J x = b on the free nodes, from x = 0. Returns iterations.
fn bicgstab(
    sys: &System,
    jac: &Jacobian,
    b: &[f64],
    x: &mut [f64],
    max_it: usize,
    tol: f64,
) -> usize {
    x.iter_mut().for_each(|v| *v = 0.0);
    let bnorm = dot(b, b).sqrt();
    if bnorm == 0.0 {
        return 0;
    }
    let inv = jac.jacobi(&sys.active);
    krylov::bicgstab(
        |v, out| jac.matvec(sys.pairs, v, out),
        &inv,
        b,
        x,
        max_it,
        |r| dot(r, r).sqrt() <= tol * bnorm,
    )
}

/// Runs the solve on `pairs` and returns its stats and the mass change of every node (kg):
/// the limited pair fluxes at the last iterate (fixed nodes: what they gave, not applied).
/// Needs fresh pressures on the nodes. Runs on a rayon worker (see the module docs).
fn solve(
    ctx: &PorousContext,
    st: &PorousState,
    pairs: &Pairs,
    dt: f64,
    settings: &ImplicitSettings,
) -> (ImplicitStats, Vec<f64>) {
    rayon::scope(|_| solve_inner(ctx, st, pairs, dt, settings))
}

fn solve_inner(
    ctx: &PorousContext,
    st: &PorousState,
    pairs: &Pairs,
    dt: f64,
    settings: &ImplicitSettings,
) -> (ImplicitStats, Vec<f64>) {
    let rho = ctx.fluid_density;
    let node = |k: usize| pairs.nodes[k] as usize;
    let n = pairs.len();
    let material = |k: usize| &ctx.materials[st.material[node(k)] as usize];
    let sys = System {
        ctx,
        st,
        pairs,
        active: (0..n).map(|k| !st.fixed[node(k)]).collect(),
        pore_mass: (0..n).map(|k| rho * st.pore_volume(node(k))).collect(),
        s_old: (0..n).map(|k| st.saturation[node(k)]).collect(),
        beta: (0..n)
            .map(|k| material(k).relative_permeability_exponent)
            .collect(),
        dt,
    };
    let mut stats = ImplicitStats::default();
    let mut jac = Jacobian {
        diag: vec![0.0; n],
        len: vec![0; n],
        cols: vec![0; pairs.t.len()],
        vals: vec![0.0; pairs.t.len()],
    };
    let mut cur = Iterate {
        psi: (0..n).map(|k| st.potential[node(k)]).collect(),
        ..Iterate::default()
    };
    sys.evaluate(settings, &mut cur, &mut jac);
    let mut trial = Iterate {
        psi: vec![0.0; n],
        ..Iterate::default()
    };
    let mut delta = vec![0.0; n];
    for it in 0..=settings.max_iterations {
        stats.residual = cur.norm;
        stats.potential_residual = cur.norm_psi;
        stats.iterations = it;
        if cur.norm <= settings.tolerance && cur.norm_psi <= settings.potential_tolerance {
            stats.converged = true;
            break;
        }
        if it == settings.max_iterations {
            break;
        }
        // `jac` is the Jacobian at `cur` (assembled with its residual).
        let rhs: Vec<f64> = cur.r.iter().map(|v| -v).collect();
        stats.cg_iterations += if settings.newton_relative_permeability {
            bicgstab(
                &sys,
                &jac,
                &rhs,
                &mut delta,
                settings.max_cg_iterations,
                settings.cg_tolerance,
            )
        } else {
            pcg(
                &sys,
                &jac,
                &rhs,
                &mut delta,
                settings.max_cg_iterations,
                settings.cg_tolerance,
            )
        };
        // Backtracking line search on the residual; the last trial is taken whatever its
        // residual, so `jac` (overwritten by each trial) ends at the accepted iterate.
        let mut omega = 1.0;
        for k in 0..=settings.line_search_steps {
            let steps = cur.psi.iter().zip(&delta).zip(&sys.active);
            for (t, ((&p, &d), &free)) in trial.psi.iter_mut().zip(steps) {
                *t = if free { p + omega * d } else { p };
            }
            sys.evaluate(settings, &mut trial, &mut jac);
            if trial.norm < cur.norm
                || trial.norm <= settings.tolerance
                || k == settings.line_search_steps
            {
                break;
            }
            omega *= 0.5;
        }
        std::mem::swap(&mut cur, &mut trial);
    }
    let lin = &cur.lin;
    // Final mass update from the antisymmetric pair fluxes at the last iterate.
    let mut flow = vec![0.0; pairs.t.len()];
    let unlimited = pairs.map_rows(&mut flow, |k, row| {
        // Net change −Σ_j F_kj in CSR order (as `limiter::apply` sums), and whether k gives
        // (receives) anything.
        let (mut d, mut gives, mut takes) = (0.0, false, false);
        let me = lin[k];
        for (f, e) in row.iter_mut().zip(pairs.row(k)) {
            let other = lin[pairs.list.indices[e] as usize];
            let dpsi = me.psi - other.psi;
            *f = dt * (pairs.t[e] * upwind(dpsi, me.kr, other.kr)) * dpsi;
            if *f != 0.0 {
                d -= *f;
            }
            gives |= *f > 0.0;
            takes |= *f < 0.0;
        }
        (d, gives, takes)
    });
    let mass: Vec<f64> = (0..n).map(|k| st.absorbed_mass[node(k)]).collect();
    let lo = |k: usize| {
        if sys.active[k] {
            0.0
        } else {
            f64::NEG_INFINITY
        }
    };
    let hi = |k: usize| {
        if sys.active[k] {
            st.capacity(node(k), rho)
        } else {
            f64::INFINITY
        }
    };
    // The limiter leaves every pair unscaled when no particle would leave its bounds: check
    // that first, with the limiter's own test.
    let within = unlimited.iter().enumerate().all(|(k, &(d, gives, takes))| {
        let new = mass[k] + d;
        let below = new < lo(k).min(mass[k]) && gives;
        let above = new > hi(k).max(mass[k]) && takes;
        !(below || above)
    });
    let dm: Vec<f64> = if within {
        unlimited.iter().map(|u| u.0).collect()
    } else {
        let lo: Vec<f64> = (0..n).map(lo).collect();
        let hi: Vec<f64> = (0..n).map(hi).collect();
        let lim = limiter::limit(&pairs.list, &flow, &mass, &lo, &hi);
        stats.limited_particles = lim.limited_particles;
        limiter::apply(&pairs.list, &flow, &lim.factor)
    };
    stats.boundary_inflow = -reduce::sum_f64(n, |k| if sys.active[k] { 0.0 } else { dm[k] });
    (stats, dm)
}

/// Adds the mass changes `dm` of a solve on `nodes` to the free nodes' absorbed mass; what
/// fixed nodes gave goes to [`PorousState::fixed_given`].
fn apply_mass(st: &mut PorousState, nodes: &[u32], dm: &[f64]) {
    for (&i, &d) in nodes.iter().zip(dm) {
        let i = i as usize;
        if st.fixed[i] {
            st.fixed_given[i] -= d;
        } else {
            st.absorbed_mass[i] += d;
        }
    }
}

/// Porous particles of the context, ascending.
fn porous_nodes(ctx: &PorousContext, st: &PorousState) -> Vec<u32> {
    (0..ctx.len() as u32)
        .filter(|&i| solved_here(ctx, st, i as usize))
        .collect()
}

/// A porous particle this solve handles: not one whose pore water is solved with its
/// skeleton's mechanics ([`super::consolidation`]).
#[inline]
fn solved_here(ctx: &PorousContext, st: &PorousState, i: usize) -> bool {
    ctx.is_porous(i) && !st.coupled.get(i).copied().unwrap_or(false)
}

/// One backward-Euler step of porous–porous Darcy exchange over `dt` (s) (multi-rate: the
/// caller passes k·Δt every k fluid substeps). Refreshes the pressures before and after;
/// call [`super::state::update_density`] first when positions changed.
pub fn exchange_porous(
    ctx: &PorousContext,
    st: &mut PorousState,
    dt: f64,
    settings: &ImplicitSettings,
) -> ImplicitStats {
    exchange_all(ctx, st, dt, settings, None)
}

fn exchange_all(
    ctx: &PorousContext,
    st: &mut PorousState,
    dt: f64,
    settings: &ImplicitSettings,
    cache: Option<(&[u64], &mut TransmissibilityCache)>,
) -> ImplicitStats {
    let nodes = porous_nodes(ctx, st);
    update_pressures_at(ctx, st, &nodes);
    let pairs = pairs_of(ctx, st, nodes, cache);
    let (stats, dm) = solve(ctx, st, &pairs, dt, settings);
    apply_mass(st, &pairs.nodes, &dm);
    update_pressures_at(ctx, st, &pairs.nodes);
    stats
}

/// Saturation below which a particle of the outer ring counts as still dry after a
/// wet-region solve ([`exchange_porous_wet`]): its upwind k_r = S^β towards the excluded dry
/// particles is then at most 1e−9^β, negligible against every retained flux.
pub const DRY_SATURATION: f64 = 1e-9;

/// What [`exchange_porous_wet`] did besides the solve.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WetRegion {
    /// Porous particles in the solved region.
    pub solved: usize,
    /// Porous particles in the context.
    pub porous: usize,
    /// The region had to be widened to the whole body (the front crossed the outer ring).
    pub widened: bool,
}

/// [`exchange_porous`] restricted to the wet region: porous particles with S ≥
/// [`DRY_SATURATION`] (or fixed sources) and `rings` rings of porous neighbours around them;
/// the rest of the body is dry (S below that) and has only such neighbours, so every pair flux
/// it would take part in carries k_r ≤ DRY_SATURATION^β and it is left unchanged (an implicit
/// step spreads vanishing amounts, 1e−30 and less, over the whole body: they are not a wet
/// region). Exact as long as the outermost ring stays dry
/// (S < [`DRY_SATURATION`]); otherwise the step is redone on the whole context. Mass is
/// conserved either way (only pair fluxes inside the region move liquid). The solve runs on
/// the region's nodes and their interacting pairs only.
pub fn exchange_porous_wet(
    ctx: &PorousContext,
    st: &mut PorousState,
    dt: f64,
    settings: &ImplicitSettings,
    rings: usize,
) -> (ImplicitStats, WetRegion) {
    exchange_wet(ctx, st, dt, settings, rings, None)
}

/// [`exchange_porous_wet`] with the pair transmissibilities taken from `cache` (rebuilt
/// whenever some solved particle's inputs changed, see [`TransmissibilityCache`]); `ids` is
/// the stable id of every context particle. Same results up to the summation order of each
/// particle's pairs (the cache keeps the neighbour order of the context it was built on).
pub fn exchange_porous_wet_cached(
    ctx: &PorousContext,
    st: &mut PorousState,
    dt: f64,
    settings: &ImplicitSettings,
    rings: usize,
    ids: &[u64],
    cache: &mut TransmissibilityCache,
) -> (ImplicitStats, WetRegion) {
    exchange_wet(ctx, st, dt, settings, rings, Some((ids, cache)))
}

fn exchange_wet(
    ctx: &PorousContext,
    st: &mut PorousState,
    dt: f64,
    settings: &ImplicitSettings,
    rings: usize,
    mut cache: Option<(&[u64], &mut TransmissibilityCache)>,
) -> (ImplicitStats, WetRegion) {
    let n = ctx.len();
    let nl = ctx.neighbors;
    let porous = (0..n).filter(|&i| solved_here(ctx, st, i)).count();
    // Ring index of every porous particle: 0 = wet seed, k = k-th ring, MAX = outside.
    let mut ring = vec![usize::MAX; n];
    let mut frontier: Vec<usize> = (0..n)
        .filter(|&i| solved_here(ctx, st, i) && (st.fixed[i] || st.saturation[i] >= DRY_SATURATION))
        .collect();
    for &i in &frontier {
        ring[i] = 0;
    }
    for k in 1..=rings {
        let mut next = Vec::new();
        for &i in &frontier {
            for &j in nl.of(i) {
                let j = j as usize;
                if solved_here(ctx, st, j) && ring[j] == usize::MAX {
                    ring[j] = k;
                    next.push(j);
                }
            }
        }
        frontier = next;
    }
    let region: Vec<u32> = (0..n as u32)
        .filter(|&i| ring[i as usize] != usize::MAX)
        .collect();
    let whole_region = region.len() == porous;
    update_pressures_at(ctx, st, &region);
    let pairs = pairs_of(
        ctx,
        st,
        region,
        cache.as_mut().map(|(ids, c)| (*ids, &mut **c)),
    );
    let (stats, dm) = solve(ctx, st, &pairs, dt, settings);
    let rho = ctx.fluid_density;
    let crossed = !whole_region
        && pairs.nodes.iter().zip(&dm).any(|(&i, &d)| {
            let i = i as usize;
            let m = if st.fixed[i] {
                st.absorbed_mass[i]
            } else {
                st.absorbed_mass[i] + d
            };
            ring[i] == rings
                && law::saturation(m, rho, st.porosity[i], st.volume[i]) >= DRY_SATURATION
        });
    if crossed {
        let stats = exchange_all(ctx, st, dt, settings, cache);
        return (
            stats,
            WetRegion {
                solved: porous,
                porous,
                widened: true,
            },
        );
    }
    apply_mass(st, &pairs.nodes, &dm);
    update_pressures_at(ctx, st, &pairs.nodes);
    (
        stats,
        WetRegion {
            solved: pairs.len(),
            porous,
            widened: false,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::KernelKind;
    use crate::neighbors::brute_force;
    use crate::phase::Phase;
    use crate::porous::state::{rest_solid_density, update_density, update_pressures};
    use crate::porous::PorousMaterial;

    /// A small owned porous-only scene for this test (the validation crate's `PorousScene`
    /// depends on this crate, so it cannot be used here): h = 1.2 dx, Wendland C2, dry solid
    /// density 300 kg/m³, liquid 1000 kg/m³.
    struct PorousScene {
        pos: Vec<Vec3A>,
        vel: Vec<Vec3A>,
        h: Vec<f32>,
        phase: Vec<Phase>,
        body: Vec<u32>,
        neighbors: NeighborList,
        periodic: Periodicity,
        kernel: Kernel,
        gravity: Vec3A,
        materials: Vec<PorousMaterial>,
        state: PorousState,
    }

    impl PorousScene {
        /// Porous particles of material 0 at `pos`, spacing `dx`, with solid masses, rest
        /// densities, volumes and pressures set.
        fn new(pos: Vec<Vec3A>, materials: Vec<PorousMaterial>, dx: f32, gravity: Vec3A) -> Self {
            let n = pos.len();
            let h0 = 1.2 * dx;
            let h = vec![h0; n];
            let periodic = Periodicity::none();
            let neighbors = brute_force(&pos, &h, 2.0, &periodic);
            let kernel = Kernel::new(KernelKind::WendlandC2);
            let mut state = PorousState::new(n);
            for i in 0..n {
                state.solid_mass[i] = 300.0 * (dx as f64).powi(3);
                state.rest_volume[i] = (dx as f64).powi(3);
                state.permeability[i] = materials[0].permeability.fitted_to_lattice(kernel, h0, dx);
            }
            let mut scene = Self {
                pos,
                vel: vec![Vec3A::ZERO; n],
                h,
                phase: vec![Phase::Porous; n],
                body: vec![0; n],
                neighbors,
                periodic,
                kernel,
                gravity,
                materials,
                state,
            };
            let (ctx, st) = scene.split();
            st.rest_solid_density = rest_solid_density(&ctx, &st.solid_mass);
            update_density(&ctx, st);
            update_pressures(&ctx, st);
            scene
        }

        fn split(&mut self) -> (PorousContext<'_>, &mut PorousState) {
            (
                PorousContext {
                    pos: &self.pos,
                    vel: &self.vel,
                    h: &self.h,
                    phase: &self.phase,
                    body: &self.body,
                    neighbors: &self.neighbors,
                    periodic: &self.periodic,
                    kernel: self.kernel,
                    gravity: self.gravity,
                    fluid_density: 1000.0,
                    materials: &self.materials,
                },
                &mut self.state,
            )
        }
    }

    /// Cell centres origin + (i + ½, j + ½, k + ½) dx of an nx × ny × nz lattice.
    fn lattice(n: [usize; 3], dx: f32, origin: Vec3A) -> Vec<Vec3A> {
        let mut out = Vec::with_capacity(n[0] * n[1] * n[2]);
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    out.push(
                        origin + Vec3A::new(i as f32 + 0.5, j as f32 + 0.5, k as f32 + 0.5) * dx,
                    );
                }
            }
        }
        out
    }

    /// A 12 × 4 × 4 bar of foam (dx = 2.5 mm), dry, with a fixed S = 1 source layer at x < 0
    /// and gravity along −z: a front soaks in along x within a few steps.
    fn bar() -> PorousScene {
        let dx = 0.0025f32;
        let pos = lattice([13, 4, 4], dx, Vec3A::new(-dx, 0.0, 0.0));
        let n = pos.len();
        let mat = PorousMaterial {
            porosity: 0.7,
            permeability: Permeability::isotropic(1e-8),
            capillary_pressure: 1000.0,
            capillary_exponent: 0.5,
            relative_permeability_exponent: 3.0,
            liquid_viscosity: 1e-3,
            pore_pressure_stiffness: 0.0,
            ..PorousMaterial::default()
        };
        let mut sc = PorousScene::new(pos, vec![mat], dx, Vec3A::new(0.0, 0.0, -9.81));
        for i in 0..n {
            if sc.pos[i].x < 0.0 {
                sc.state.fixed[i] = true;
                sc.state.set_saturation(i, 1.0, 1000.0);
            }
        }
        let (ctx, st) = sc.split();
        update_pressures_at(&ctx, st, &porous_nodes(&ctx, st));
        sc
    }

    fn max_difference(a: &PorousState, b: &PorousState) -> f64 {
        (0..a.absorbed_mass.len())
            .map(|i| (a.absorbed_mass[i] - b.absorbed_mass[i]).abs() / (1000.0 * a.pore_volume(i)))
            .fold(0.0, f64::max)
    }

    /// The cached solve is built once and reused while nothing changes, follows the particles
    /// by id when the context is reordered (a list rebuild), is rebuilt when an input changes
    /// (with the back-off for a particle that keeps moving), and agrees with the direct solve
    /// to round-off (1e−12 of ρ_f φV) at every step.
    #[test]
    fn cached_transmissibilities_follow_ids_rebuild_on_change_and_match_the_direct_solve() {
        let settings = ImplicitSettings::default();
        let (mut direct, mut cached) = (bar(), bar());
        let n = direct.pos.len();
        let mut ids: Vec<u64> = (0..n as u64).collect();
        let mut cache = TransmissibilityCache::default();
        let step = |sc: &mut PorousScene, cache: Option<(&[u64], &mut TransmissibilityCache)>| {
            let (ctx, st) = sc.split();
            match cache {
                Some((ids, c)) => exchange_porous_wet_cached(&ctx, st, 2e-3, &settings, 2, ids, c),
                None => exchange_porous_wet(&ctx, st, 2e-3, &settings, 2),
            }
        };
        for _ in 0..3 {
            step(&mut direct, None);
            step(&mut cached, Some((&ids, &mut cache)));
            assert!(max_difference(&direct.state, &cached.state) < 1e-12);
        }
        assert_eq!(cache.builds(), 1, "nothing changed: one build");
        // Reorder the cached scene (reversed), as a list rebuild does; ids follow particles.
        let perm: Vec<u32> = (0..n as u32).rev().collect();
        let state = cached.state.select(&perm);
        let pos: Vec<Vec3A> = perm.iter().map(|&i| cached.pos[i as usize]).collect();
        let mut reordered = PorousScene::new(pos, cached.materials.clone(), 0.0025, cached.gravity);
        reordered.state = state;
        ids = perm.iter().map(|&i| i as u64).collect();
        for _ in 0..3 {
            step(&mut direct, None);
            step(&mut reordered, Some((&ids, &mut cache)));
            let back = direct.state.select(&perm);
            assert!(max_difference(&back, &reordered.state) < 1e-12);
        }
        assert_eq!(cache.builds(), 1, "reordering alone keeps the cache");
        // A changed permeability rebuilds it.
        let k = Permeability::isotropic(2e-8);
        direct.state.permeability[n / 2] = k;
        reordered.state.permeability[n - 1 - n / 2] = k;
        step(&mut direct, None);
        step(&mut reordered, Some((&ids, &mut cache)));
        assert_eq!(cache.builds(), 2, "a changed input rebuilds the cache");
        assert!(max_difference(&direct.state.select(&perm), &reordered.state) < 1e-12);
        // A particle that keeps moving: the cache is rebuilt at the 1st and 2nd stale solve
        // in a row, not the 3rd; once it is at rest, at the 4th, and then reused.
        step(&mut direct, None);
        step(&mut reordered, Some((&ids, &mut cache)));
        assert_eq!(cache.builds(), 2, "reused after the rebuild");
        let (moving, moving_reordered) = (n / 2 + 1, n - 2 - n / 2);
        for (step_index, builds) in [(0, 3), (1, 4), (2, 4), (3, 5), (4, 5)] {
            if step_index < 3 {
                let shift = Vec3A::new(0.0, 0.0, 1e-5);
                direct.pos[moving] += shift;
                reordered.pos[moving_reordered] += shift;
            }
            step(&mut direct, None);
            step(&mut reordered, Some((&ids, &mut cache)));
            assert_eq!(
                cache.builds(),
                builds,
                "step {step_index} of the moving particle"
            );
            assert!(max_difference(&direct.state.select(&perm), &reordered.state) < 1e-12);
        }
        let wet = (0..n)
            .filter(|&i| !direct.state.fixed[i] && direct.state.saturation[i] > 0.01)
            .count();
        assert!(wet > 16, "the front did not soak in ({wet} wet particles)");
    }
}
