//! Incompressible pressure solve, the alternative to the Tait equation of state selected by
//! [`super::PressureSolver::Incompressible`].
//!
//! **Why.** Weakly compressible SPH must resolve sound: Δt ≤ λ h/(c + |v|), c ≈ 10 |v|max. An
//! incompressible solve replaces the equation of state by the condition that the density
//! predicted at the end of the step is ρ0, so Δt is bounded by the flow speed only
//! (Δt ≤ λ h/|v|): on the T2 dam break 9.6× fewer steps (benches/peers, CFL 0.5).
//!
//! **Predicted density.** With a^np the non-pressure acceleration (in `acc` on entry) and
//! v* = v + Δt a^np, a pressure p changes the velocity by −Δt ∇p/ρ and the density over the
//! step by ρ Δt² ∇·(∇p/ρ) (continuity). The step must end at ρ0:
//!
//! (1) Poisson problem ([CR99] Cummins & Rudman 1999, J. Comput. Phys. 152, 584–607; the
//! density-invariant source of [SL03] Shao & Lo 2003, Adv. Water Resour. 26, 787–800):
//! −ρ_i Δt² ∇·(∇p/ρ)_i = ρ_i − ρ0 + Δt Σ_j m_j (v*_i − v*_j)·∇_iW_ij, with the
//! Laplacian of the SPH literature ([CR99] Eq. 25; Brookshaw 1985)
//! ∇·(∇p/ρ)_i ≈ (1/κ) Σ_j m_j 8/(ρ_i+ρ_j)² (p_i − p_j) x_ij·∇_iW_ij/(r_ij² + η²),
//! κ the lattice factor ([`super::FluidParams::lattice_factor`]) and η² = 0.01 h². After
//! scaling row i by m_i/ρ_i the matrix is symmetric with a positive diagonal and is solved by
//! preconditioned conjugate gradients ([`crate::krylov::pcg`]), warm-started from the last
//! step's pressure.
//!
//! **Walls** (Neumann): a wall particle b carries the ghost pressure
//! p_b = p_i + ρ_i ((v*_i − v_b)·n̂_i)(n̂_i·(x_b − x_i))/Δt, the pressure that the condition
//! ∂p/∂n = ρ (v* − v_b)·n/Δt of the projection v = v* − Δt∇p/ρ gives (v·n = v_b·n at the wall),
//! with n̂_i = −Σ_b ρ0V_b∇W_ib/|…| the wall normal seen from i. It enters the Poisson problem
//! as a known term (p_i − p_b does not depend on p_i) and the pressure force below as
//! max(0, p_b); the liquid's own divergence gives the source (the walls' density
//! contribution is in ρ_i, their velocity in the ghost). Measured (tests): a still column
//! from rest gets ∂p/∂z = ρ0 g to 0.1 % in one step.
//!
//! **Free surface** (Dirichlet p = 0): (a) p ≥ 0 by an active set (rows whose pressure comes
//! out negative are released and held at 0; free rows left compressed beyond the tolerance
//! are taken in; at most [`MAX_ACTIVE_SET_PASSES`] passes), and (b) a row whose support is cut
//! by the surface (asymmetry |Σ V∇W|/Σ V|∇W| > [`SURFACE_ASYMMETRY`]) gets the missing
//! neighbours as a diagonal term at p = 0, weight ζ·Σ_full L (ζ the asymmetry, Σ_full L the
//! weight of a full lattice support): without it a settled surface had no Dirichlet row and
//! the system turned singular.
//!
//! (2) **Consistency sweeps.** The Laplacian is not the SPH divergence of the SPH gradient
//! that moves the particles, so (1) alone leaves local density errors (max 12 % on T2 at
//! L/20). [`IncompressibleSettings::consistency_sweeps`] relaxed Jacobi sweeps of \[ICS14\]
//! (Ihmsen, Cornelis, Solenthaler, Horvath & Teschner 2014, IISPH, Eq. 8–13: the same
//! continuity with a^p = −(1/κ)Σ_j m_j (p_i/ρ_i² + p_j/ρ_j²)∇_iW_ij − (1/κ)Σ_b ρ0V_b
//! (p_i/ρ_i² + p_b/ρ0²)∇_iW_ib, relaxation ω = 0.5, p ≥ 0) then start from the smooth
//! Poisson solution and remove them (T2 at L/20, CFL 0.4: max compression 12.3 % without,
//! 5.5 % with 2, 5.2 % with 3, 3.2 % with 5 sweeps). Why not IISPH alone:
//! its Jacobi sweeps converge over O(n_layers²) iterations on deep water and, solved
//! exactly, its operator admits a layer-wise checkerboard of the pressure and acceleration
//! (measured on a 20-layer column); the Poisson solve gives the smooth part in a few CG
//! iterations and the sweeps only the local one.
//!
//! The stop criterion is the mean predicted density error |ρ_final − ρ0|/ρ0 (its positive
//! part for a free row) of (1). The pressure acceleration is added to `acc`.

use super::FluidParams;
use crate::kernel::Kernel;
use crate::krylov;
use crate::neighbors::NeighborList;
use crate::periodic::Periodicity;
use crate::phase::DynamicsKind;
use crate::reduce;
use crate::state::ParticleArrays;
use glam::Vec3A;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Settings of the incompressible pressure solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IncompressibleSettings {
    /// Mean predicted density error at which the Poisson solve stops (dimensionless).
    /// Default 1e-3 (0.1 %), range (0, 0.1].
    pub tolerance: f32,
    /// Conjugate-gradient iterations at most per step, over all passes of the active set.
    /// Default 1000, range ≥ 1 (T2 needs 10 a step on average, but up to a few hundred at the
    /// impact; a budget of 100 let the energy rise 1.8 % there).
    pub max_iterations: u32,
    /// Fraction of the last step's pressure the solve starts from (dimensionless). Default
    /// 1, range [0, 1].
    pub warm_start: f32,
    /// Relaxed Jacobi sweeps on the consistent operator after the Poisson solve (module docs,
    /// (2)). Default 3 (each costs about two pair passes; module docs give the measured
    /// density errors for 0, 2, 3 and 5).
    pub consistency_sweeps: u32,
}

impl Default for IncompressibleSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-3,
            max_iterations: 1000,
            warm_start: 1.0,
            consistency_sweeps: 3,
        }
    }
}

/// Figures of one pressure solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IncompressibleStats {
    /// Conjugate-gradient iterations done.
    pub iterations: u32,
    /// Mean predicted density error of the Poisson solve at its end (module docs;
    /// dimensionless).
    pub density_error: f32,
}

/// Relaxation factor of the consistency sweeps (\[ICS14\] §3.3, ω = 0.5).
const JACOBI_OMEGA: f32 = 0.5;

/// The fluid rows of the neighbour list with, for every candidate pair, the kernel gradient,
/// the neighbour's weight (m_j, or ρ0 V_b for a solid), the Laplacian weight and, for a solid,
/// its distance along the row's wall normal; built once per solve, so each product reads
/// contiguous memory and evaluates no kernel. Each row has one slot per neighbour candidate:
/// its fluid pairs first, its solid pairs last, and the unused slots between them (candidates
/// outside the support) are never read, so the rows are filled in place in parallel.
struct PairSystem {
    /// Fluid particle of each row.
    rows: Vec<u32>,
    /// `offsets[k]..offsets[k+1]`: row k's slots.
    offsets: Vec<u32>,
    /// Per row: its fluid pairs are the first `fluid_len[k]` slots.
    fluid_len: Vec<u32>,
    /// Per row: its solid pairs are the last `solid_len[k]` slots.
    solid_len: Vec<u32>,
    /// Neighbour: its row for a fluid particle, its particle index for a solid.
    j: Vec<u32>,
    /// ∇_iW_ij (1/m⁴).
    grad: Vec<[f32; 3]>,
    /// m_j, or ρ0 V_b for a solid (kg).
    weight: Vec<f32>,
    /// L_ij = w_j 8/(ρ_i+ρ_j)² |x_ij·∇_iW_ij|/(r² + η²), the Laplacian weight of the pair
    /// (ρ_b = ρ0 for a solid; m³/kg per m², module docs).
    coef: Vec<f32>,
    /// Solid pair: n̂_i·(x_b − x_i), the wall particle's distance along the row's wall normal
    /// (m; negative: the normal points into the liquid). Fluid pair: 0.
    normal_dist: Vec<f32>,
    /// Per row: the Laplacian weight of the missing (void) part of the support, through which
    /// the free surface's p = 0 enters as a Dirichlet condition (module docs).
    void: Vec<f32>,
    /// Per row: the unit wall normal n̂ = −Σ_b ρ0V_b∇W_ib/|…| pointing into the liquid (zero
    /// without solid neighbours).
    normal: Vec<Vec3A>,
}

/// η²/h²: the regulariser of 1/r² in the Laplacian (Monaghan 1992, 0.01 h²).
const ETA2_OVER_H2: f32 = 0.01;

/// Asymmetry |Σ_j V_j∇W_ij| / Σ_j V_j|∇W_ij| of a support (solids included, V = w/ρ0) above
/// which a row is taken to be cut by a free surface (dimensionless): a disordered interior
/// stays at a few per cent, a flat free surface is at about 0.3–0.5.
const SURFACE_ASYMMETRY: f32 = 0.1;

/// Σ_j L_ij over the full support of a particle of smoothing length `h` and mass `m` (kg) in
/// a cubic lattice of its own volume m/ρ0 at rest density `rho0`: the Laplacian weight of an
/// uncut neighbourhood (as [`PairSystem::coef`]).
fn full_support_weight(kernel: Kernel, h: f32, m: f32, rho0: f32) -> f32 {
    let a = (m / rho0).cbrt();
    let reach = (2.0 * h / a).ceil() as i32;
    let c = m * 8.0 / (4.0 * rho0 * rho0);
    let mut sum = 0.0f32;
    for i in -reach..=reach {
        for j in -reach..=reach {
            for k in -reach..=reach {
                let d = Vec3A::new(i as f32, j as f32, k as f32) * a;
                let r = d.length();
                if r == 0.0 {
                    continue;
                }
                let grad = kernel.grad_sym(d, r, h, h);
                sum += c * d.dot(grad).abs() / (r * r + ETA2_OVER_H2 * h * h);
            }
        }
    }
    sum
}

/// The slots of one block of rows, split off the system's arrays.
struct BlockSlots<'a> {
    first_row: usize,
    j: &'a mut [u32],
    grad: &'a mut [[f32; 3]],
    weight: &'a mut [f32],
    coef: &'a mut [f32],
    normal_dist: &'a mut [f32],
}

/// Per-row results of a block: (fluid pairs, solid pairs, void weight, wall normal).
type RowSummary = (u32, u32, f32, Vec3A);

impl PairSystem {
    fn build(
        p: &ParticleArrays,
        nl: &NeighborList,
        kernel: Kernel,
        per: &Periodicity,
        fp: &FluidParams,
    ) -> Self {
        let rho0 = fp.rest_density;
        let rows: Vec<u32> = (0..p.len() as u32)
            .filter(|&i| !p.phase[i as usize].is_solid())
            .collect();
        // The full-support weight of each distinct (h, m) (one or two in a scene).
        let mut fulls: Vec<(u32, u32, f32)> = Vec::new();
        for &i in &rows {
            let (h, m) = (p.h[i as usize], p.mass[i as usize] as f32);
            if !fulls
                .iter()
                .any(|f| f.0 == h.to_bits() && f.1 == m.to_bits())
            {
                fulls.push((
                    h.to_bits(),
                    m.to_bits(),
                    full_support_weight(kernel, h, m, rho0),
                ));
            }
        }
        let full_weight = |h: f32, m: f32| {
            fulls
                .iter()
                .find(|f| f.0 == h.to_bits() && f.1 == m.to_bits())
                .map_or(0.0, |f| f.2)
        };
        let mut row_of = vec![u32::MAX; p.len()];
        for (k, &i) in rows.iter().enumerate() {
            row_of[i as usize] = k as u32;
        }
        let mut offsets = Vec::with_capacity(rows.len() + 1);
        offsets.push(0u32);
        for &i in &rows {
            let last = *offsets.last().unwrap_or(&0);
            offsets.push(last + nl.of(i as usize).len() as u32);
        }
        let total = *offsets.last().unwrap_or(&0) as usize;
        let mut j = vec![0u32; total];
        // Zeroed allocations of primitives come from calloc: the pages are first touched by
        // the parallel fill below.
        let mut grad = vec![[0.0f32; 3]; total];
        let mut weight = vec![0.0f32; total];
        let mut coef = vec![0.0f32; total];
        let mut normal_dist = vec![0.0f32; total];
        // Split the arrays at the block boundaries (CHUNK rows each).
        let mut blocks = Vec::with_capacity(rows.len().div_ceil(CHUNK));
        {
            let (mut j, mut grad, mut weight, mut coef, mut normal_dist) = (
                &mut j[..],
                &mut grad[..],
                &mut weight[..],
                &mut coef[..],
                &mut normal_dist[..],
            );
            for first_row in (0..rows.len()).step_by(CHUNK) {
                let end = (first_row + CHUNK).min(rows.len());
                let len = (offsets[end] - offsets[first_row]) as usize;
                let (j0, j1) = std::mem::take(&mut j).split_at_mut(len);
                let (g0, g1) = std::mem::take(&mut grad).split_at_mut(len);
                let (w0, w1) = std::mem::take(&mut weight).split_at_mut(len);
                let (c0, c1) = std::mem::take(&mut coef).split_at_mut(len);
                let (n0, n1) = std::mem::take(&mut normal_dist).split_at_mut(len);
                blocks.push(BlockSlots {
                    first_row,
                    j: j0,
                    grad: g0,
                    weight: w0,
                    coef: c0,
                    normal_dist: n0,
                });
                (j, grad, weight, coef, normal_dist) = (j1, g1, w1, c1, n1);
            }
        }
        let summaries: Vec<Vec<RowSummary>> = blocks
            .into_par_iter()
            .map(|slots| {
                let end = (slots.first_row + CHUNK).min(rows.len());
                let base = offsets[slots.first_row] as usize;
                let mut out = Vec::with_capacity(end - slots.first_row);
                for k in slots.first_row..end {
                    let i = rows[k] as usize;
                    let lo = offsets[k] as usize - base;
                    let hi_slot = offsets[k + 1] as usize - base;
                    let (mut front, mut back) = (lo, hi_slot);
                    let (xi, hi, rhoi) = (p.pos[i], p.h[i], p.density[i]);
                    let (mut gamma, mut asym, mut lap_sum) = (Vec3A::ZERO, Vec3A::ZERO, 0.0f32);
                    for &jn in nl.of(i) {
                        let ju = jn as usize;
                        let d = per.delta(xi, p.pos[ju]);
                        let r = d.length();
                        let g = kernel.grad_sym(d, r, hi, p.h[ju]);
                        if g == Vec3A::ZERO {
                            continue;
                        }
                        let hij = 0.5 * (hi + p.h[ju]);
                        let f = d.dot(g).abs() / (r * r + ETA2_OVER_H2 * hij * hij);
                        let solid = p.phase[ju].is_solid();
                        let (w, rhoj) = if solid {
                            (rho0 * p.volume[ju], rho0)
                        } else {
                            (p.mass[ju] as f32, p.density[ju])
                        };
                        // The support's asymmetry Σ V∇W against Σ V|∇W| (V = w/ρ0).
                        asym += g * (w / rho0);
                        lap_sum += w / rho0 * g.length();
                        let slot = if solid {
                            gamma += g * w;
                            back -= 1;
                            // x_b − x_i = −d, projected on n̂ once the row is done.
                            slots.normal_dist[back] = 0.0;
                            slots.j[back] = jn;
                            back
                        } else {
                            slots.j[front] = row_of[ju];
                            front += 1;
                            front - 1
                        };
                        slots.grad[slot] = g.to_array();
                        slots.weight[slot] = w;
                        slots.coef[slot] = w * 8.0 / ((rhoi + rhoj) * (rhoi + rhoj)) * f;
                    }
                    let normal = -gamma.normalize_or_zero();
                    for slot in back..hi_slot {
                        let b = slots.j[slot] as usize;
                        slots.normal_dist[slot] = normal.dot(-per.delta(xi, p.pos[b]));
                    }
                    let zeta = if lap_sum > 0.0 {
                        asym.length() / lap_sum
                    } else {
                        1.0
                    };
                    let void = if zeta > SURFACE_ASYMMETRY {
                        zeta * full_weight(hi, p.mass[i] as f32)
                    } else {
                        0.0
                    };
                    out.push(((front - lo) as u32, (hi_slot - back) as u32, void, normal));
                }
                out
            })
            .collect();
        let n_rows = rows.len();
        let mut sys = Self {
            rows,
            offsets,
            fluid_len: Vec::with_capacity(n_rows),
            solid_len: Vec::with_capacity(n_rows),
            j,
            grad,
            weight,
            coef,
            normal_dist,
            void: Vec::with_capacity(n_rows),
            normal: Vec::with_capacity(n_rows),
        };
        for (nf, ns, void, normal) in summaries.into_iter().flatten() {
            sys.fluid_len.push(nf);
            sys.solid_len.push(ns);
            sys.void.push(void);
            sys.normal.push(normal);
        }
        sys
    }

    /// Row k's pairs, fluid then solid.
    #[inline]
    fn row(&self, k: usize) -> impl Iterator<Item = Pair> + '_ {
        let a = self.offsets[k] as usize;
        let b = self.offsets[k + 1] as usize;
        let fluid = a..a + self.fluid_len[k] as usize;
        let solid = b - self.solid_len[k] as usize..b;
        let n_fluid = fluid.len();
        fluid.chain(solid).enumerate().map(move |(q, s)| Pair {
            j: self.j[s] as usize,
            solid: q >= n_fluid,
            grad: Vec3A::from_array(self.grad[s]),
            weight: self.weight[s],
        })
    }
}

/// One pair of a row of [`PairSystem`].
struct Pair {
    /// The neighbour's row (fluid) or particle index (solid).
    j: usize,
    solid: bool,
    /// ∇_iW_ij.
    grad: Vec3A,
    /// m_j, or ρ0 V_b (kg).
    weight: f32,
}

/// Rows per parallel work item (fixed: results never depend on the thread count).
const CHUNK: usize = 256;

/// Passes of the active set (solve on the pressurised rows, release those whose pressure came
/// out negative, take in free rows left compressed) at most per step.
const MAX_ACTIVE_SET_PASSES: usize = 4;

/// The pressure operator in row space, symmetrised: (S x)_k = (m_k/ρ_k)(B x)_k with
/// (B x)_k = (Δt²ρ_k/κ) Σ_j L_kj (x_k − x_j) the density decrease that pressures x cause over
/// the step (module docs); S is symmetric with a positive diagonal (a graph Laplacian).
struct Operator<'a> {
    sys: &'a PairSystem,
    /// (m_k/ρ_k)·Δt²ρ_k/κ = m_k Δt²/κ of each row (kg s²).
    scale: Vec<f64>,
}

impl Operator<'_> {
    /// S x restricted to the rows of `active` (x is zero elsewhere, and so is the result).
    fn apply(&self, x: &[f64], active: &[bool], out: &mut Vec<f64>) {
        let sys = self.sys;
        out.clear();
        out.par_extend(
            (0..sys.rows.len())
                .into_par_iter()
                .with_min_len(CHUNK)
                .map(|k| {
                    if !active[k] {
                        return 0.0;
                    }
                    let xk = x[k];
                    let mut s = f64::from(sys.void[k]) * xk;
                    let a = sys.offsets[k] as usize;
                    let b = a + sys.fluid_len[k] as usize;
                    for (&j, &c) in sys.j[a..b].iter().zip(&sys.coef[a..b]) {
                        s += f64::from(c) * (xk - x[j as usize]);
                    }
                    self.scale[k] * s
                }),
        );
    }

    /// Diagonal of S (kg s² · m³/kg per m² = s² m).
    fn diagonal(&self) -> Vec<f64> {
        let sys = self.sys;
        (0..sys.rows.len())
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|k| {
                let a = sys.offsets[k] as usize;
                let s: f64 = sys.coef[a..a + sys.fluid_len[k] as usize]
                    .iter()
                    .map(|&c| f64::from(c))
                    .sum();
                self.scale[k] * (s + f64::from(sys.void[k]))
            })
            .collect()
    }
}

/// Mean relative density error of the predicted state, ((ρ_final − ρ0)/ρ0 of a pressurised
/// row, its positive part for a free one), from the residual of S and the row scales.
fn mean_error(res: &[f64], x: &[f64], to_density: &[f64], rho0: f64) -> f64 {
    let m = res.len();
    if m == 0 {
        return 0.0;
    }
    reduce::sum_f64(m, |k| {
        let e = res[k] * to_density[k] / rho0;
        if x[k] > 0.0 {
            e.abs()
        } else {
            e.max(0.0)
        }
    }) / m as f64
}

/// Solves for the pressures of the fluid particles over `dt` (s) and adds the pressure
/// acceleration to `acc`, which must hold the non-pressure accelerations (module docs).
/// `pressure` holds the warm start on entry (scaled by
/// [`IncompressibleSettings::warm_start`]) and the result on return (solids keep theirs).
/// The pressure's reaction on a free solid particle accelerates its `inertia` (kg, by slot;
/// empty, or 0 for a slot, means its mass): a soaked porous particle's dry plus absorbed mass
/// ([LAD08] Eq 11).
#[expect(
    clippy::too_many_arguments,
    reason = "the solve's inputs, each a different array"
)]
pub fn solve_pressure(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    kernel: Kernel,
    per: &Periodicity,
    fp: &FluidParams,
    settings: &IncompressibleSettings,
    dt: f32,
    inertia: &[f64],
) -> IncompressibleStats {
    let sys = PairSystem::build(p, nl, kernel, per, fp);
    let rows = &sys.rows;
    // v* = v + Δt a^np per row.
    let v_star: Vec<Vec3A> = rows
        .iter()
        .map(|&i| p.vel[i as usize] + p.acc[i as usize] * dt)
        .collect();
    let wall_offset = wall_offsets(p, &sys, &v_star, dt);
    let mut x: Vec<f64> = rows
        .iter()
        .map(|&i| f64::from(settings.warm_start * p.pressure[i as usize].max(0.0)))
        .collect();
    let stats = solve_poisson(p, &sys, fp, settings, &v_star, &wall_offset, dt, &mut x);
    let grad = PressureGradient {
        sys: &sys,
        inv_rho2: rows
            .iter()
            .map(|&i| 1.0 / (p.density[i as usize] * p.density[i as usize]))
            .collect(),
        wall_offset: &wall_offset,
        inv_rho0_2: 1.0 / (fp.rest_density * fp.rest_density),
        inv_kappa: 1.0 / fp.lattice_factor,
    };
    if settings.consistency_sweeps > 0 {
        consistency_sweeps(
            p,
            &grad,
            fp,
            &v_star,
            dt,
            settings.consistency_sweeps,
            &mut x,
        );
    }
    let ap = grad.accelerations(&x);
    let free_solids =
        (0..p.len()).any(|i| p.phase[i].is_solid() && p.dynamics[i] == DynamicsKind::Free);
    let reactions = if free_solids {
        grad.solid_reactions(&x, p)
    } else {
        Vec::new()
    };
    for (k, &i) in rows.iter().enumerate() {
        let i = i as usize;
        p.pressure[i] = x[k] as f32;
        p.acc[i] += ap[k];
    }
    for (b, f) in reactions {
        let m = match inertia.get(b) {
            Some(&m) if m > 0.0 => m,
            _ => p.mass[b],
        };
        p.acc[b] += f / m as f32;
    }
    stats
}

/// p_b − p_k of every solid slot (Pa; 0 in the others): the Neumann ghost of the module docs.
fn wall_offsets(p: &ParticleArrays, sys: &PairSystem, v_star: &[Vec3A], dt: f32) -> Vec<f32> {
    let m = sys.rows.len();
    let mut out = vec![0.0f32; sys.j.len()];
    let mut rest = &mut out[..];
    let mut pieces = Vec::with_capacity(m);
    for k in 0..m {
        let len = (sys.offsets[k + 1] - sys.offsets[k]) as usize;
        let (row, tail) = std::mem::take(&mut rest).split_at_mut(len);
        pieces.push((k, row));
        rest = tail;
    }
    pieces
        .into_par_iter()
        .with_min_len(CHUNK)
        .for_each(|(k, row)| {
            let (a, b) = (sys.offsets[k] as usize, sys.offsets[k + 1] as usize);
            let c = p.density[sys.rows[k] as usize] / dt;
            for s in b - sys.solid_len[k] as usize..b {
                let vb = p.vel[sys.j[s] as usize];
                row[s - a] = c * (v_star[k] - vb).dot(sys.normal[k]) * sys.normal_dist[s];
            }
        });
    out
}

/// The Poisson problem (1) of the module docs on the active set, by conjugate gradients from
/// `x` (Pa per row), which receives the solution.
#[expect(clippy::too_many_arguments, reason = "the inputs of one solve")]
fn solve_poisson(
    p: &ParticleArrays,
    sys: &PairSystem,
    fp: &FluidParams,
    settings: &IncompressibleSettings,
    v_star: &[Vec3A],
    wall_offset: &[f32],
    dt: f32,
    x: &mut [f64],
) -> IncompressibleStats {
    let rows = &sys.rows;
    let m = rows.len();
    let dt2 = f64::from(dt) * f64::from(dt);
    let op = Operator {
        sys,
        scale: rows
            .iter()
            .map(|&i| p.mass[i as usize] * dt2 / f64::from(fp.lattice_factor))
            .collect(),
    };
    // ρ_k/m_k: from S's rows back to density units.
    let to_density: Vec<f64> = rows
        .iter()
        .map(|&i| f64::from(p.density[i as usize]) / p.mass[i as usize])
        .collect();
    // Right-hand side per row, in S's units: (m_k/ρ_k)(ρ_k − ρ0 + Δt Σ_j m_j v*_kj·∇W) +
    // (m_kΔt²/κ) Σ_b L_kb (p_b − p_k).
    let rho0 = fp.rest_density;
    let rhs: Vec<f64> = (0..m)
        .into_par_iter()
        .with_min_len(CHUNK)
        .map(|k| {
            let (a, b) = (sys.offsets[k] as usize, sys.offsets[k + 1] as usize);
            let mut div = 0.0f32;
            for s in a..a + sys.fluid_len[k] as usize {
                let vkj = v_star[k] - v_star[sys.j[s] as usize];
                div += sys.weight[s] * vkj.dot(Vec3A::from_array(sys.grad[s]));
            }
            let solids = b - sys.solid_len[k] as usize..b;
            let wall: f64 = sys.coef[solids.clone()]
                .iter()
                .zip(&wall_offset[solids])
                .map(|(&c, &o)| f64::from(c) * f64::from(o))
                .sum();
            let compression = p.density[rows[k] as usize] - rho0 + dt * div;
            f64::from(compression) / to_density[k] + op.scale[k] * wall
        })
        .collect();
    let diag = op.diagonal();
    let rho0 = f64::from(rho0);
    let tol = f64::from(settings.tolerance);
    let all = vec![true; m];
    // Residual of S over all rows: rhs − S x (S's units; ×ρ_k/m_k: ρ_final − ρ0).
    let residual = |x: &[f64], out: &mut Vec<f64>| {
        op.apply(x, &all, out);
        for (o, &bk) in out.iter_mut().zip(&rhs) {
            *o = bk - *o;
        }
    };
    let mut r = Vec::with_capacity(m);
    residual(x, &mut r);
    // Active set: rows under pressure, or not clearly under-dense. A row without fluid
    // neighbours cannot be pressurised.
    let mut active: Vec<bool> = (0..m)
        .map(|k| diag[k] > 0.0 && (x[k] > 0.0 || r[k] * to_density[k] > -tol * rho0))
        .collect();
    let mut stats = IncompressibleStats::default();
    let max_it = settings.max_iterations as usize;
    for _ in 0..MAX_ACTIVE_SET_PASSES {
        let inv: Vec<f64> = (0..m)
            .map(|k| if active[k] { 1.0 / diag[k] } else { 0.0 })
            .collect();
        for (xk, &a) in x.iter_mut().zip(&active) {
            if !a {
                *xk = 0.0;
            }
        }
        let b: Vec<f64> = (0..m)
            .map(|k| if active[k] { rhs[k] } else { 0.0 })
            .collect();
        // The solve on the active rows stops at half the tolerance, leaving the other half to
        // the rows that the active set then releases or takes in.
        let inner = 0.5 * tol * rho0 * m as f64;
        let budget = max_it.saturating_sub(stats.iterations as usize).max(1);
        let it = krylov::pcg(
            |v, out| op.apply(v, &active, out),
            &inv,
            &b,
            x,
            budget,
            |r| reduce::sum_f64(r.len(), |k| (r[k] * to_density[k]).abs()) <= inner,
        );
        stats.iterations += it as u32;
        // Release the rows pulled negative, take in the free rows left compressed.
        let mut changed = false;
        for (xk, a) in x.iter_mut().zip(active.iter_mut()) {
            if *xk < 0.0 {
                *xk = 0.0;
                *a = false;
                changed = true;
            }
        }
        residual(x, &mut r);
        for k in 0..m {
            if !active[k] && diag[k] > 0.0 && r[k] * to_density[k] > tol * rho0 {
                active[k] = true;
                changed = true;
            }
        }
        let error = mean_error(&r, x, &to_density, rho0);
        stats.density_error = error as f32;
        if !changed || error <= tol || stats.iterations as usize >= max_it {
            break;
        }
    }
    stats
}

/// The pressure acceleration of the module docs ((2), with the ghost wall pressure
/// max(0, p_k + offset)) and the density change it causes.
struct PressureGradient<'a> {
    sys: &'a PairSystem,
    /// 1/ρ_k² per row.
    inv_rho2: Vec<f32>,
    wall_offset: &'a [f32],
    inv_rho0_2: f32,
    inv_kappa: f32,
}

impl PressureGradient<'_> {
    /// a^p of every row for the row pressures `x` (Pa).
    fn accelerations(&self, x: &[f64]) -> Vec<Vec3A> {
        let sys = self.sys;
        (0..sys.rows.len())
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|k| {
                let (a, b) = (sys.offsets[k] as usize, sys.offsets[k + 1] as usize);
                let xk = x[k] as f32;
                let pk_r = xk * self.inv_rho2[k];
                let mut acc = Vec3A::ZERO;
                for s in a..a + sys.fluid_len[k] as usize {
                    let j = sys.j[s] as usize;
                    let pj_r = x[j] as f32 * self.inv_rho2[j];
                    acc -= Vec3A::from_array(sys.grad[s]) * (sys.weight[s] * (pk_r + pj_r));
                }
                for s in b - sys.solid_len[k] as usize..b {
                    let pb_r = (xk + self.wall_offset[s]).max(0.0) * self.inv_rho0_2;
                    acc -= Vec3A::from_array(sys.grad[s]) * (sys.weight[s] * (pk_r + pb_r));
                }
                acc * self.inv_kappa
            })
            .collect()
    }

    /// Two-way coupling ([AIS12] Eq. 11): the force (N) on every free solid particle, the
    /// reaction −m_k a^p_{k←b} of each fluid row's pressure acceleration from it (the same
    /// terms as [`Self::accelerations`]), summed per solid in row order.
    fn solid_reactions(&self, x: &[f64], p: &ParticleArrays) -> Vec<(usize, Vec3A)> {
        let sys = self.sys;
        let mut force = vec![Vec3A::ZERO; p.len()];
        let mut touched = Vec::new();
        for (k, (&xk, &row)) in x.iter().zip(&sys.rows).enumerate() {
            let b_end = sys.offsets[k + 1] as usize;
            let mk = p.mass[row as usize] as f32;
            let pk_r = xk as f32 * self.inv_rho2[k];
            for s in b_end - sys.solid_len[k] as usize..b_end {
                let b = sys.j[s] as usize;
                if p.dynamics[b] != DynamicsKind::Free {
                    continue;
                }
                let pb_r = (xk as f32 + self.wall_offset[s]).max(0.0) * self.inv_rho0_2;
                let a = Vec3A::from_array(sys.grad[s]) * (sys.weight[s] * (pk_r + pb_r));
                if force[b] == Vec3A::ZERO {
                    touched.push(b);
                }
                // The fluid gets −a/κ; the solid the opposite force.
                force[b] += a * (self.inv_kappa * mk);
            }
        }
        touched.sort_unstable();
        touched.into_iter().map(|b| (b, force[b])).collect()
    }

    /// Σ_j w_j (a_k − a_j)·∇W_kj + Σ_b w_b a_k·∇W_kb for the accelerations `ap`: the density
    /// change they cause over a step, divided by Δt² (kg/m³/s²).
    fn divergence(&self, ap: &[Vec3A], k: usize) -> f32 {
        let sys = self.sys;
        let (a, b) = (sys.offsets[k] as usize, sys.offsets[k + 1] as usize);
        let ak = ap[k];
        let mut s = 0.0f32;
        for q in a..a + sys.fluid_len[k] as usize {
            let akj = ak - ap[sys.j[q] as usize];
            s += sys.weight[q] * akj.dot(Vec3A::from_array(sys.grad[q]));
        }
        for q in b - sys.solid_len[k] as usize..b {
            s += sys.weight[q] * ak.dot(Vec3A::from_array(sys.grad[q]));
        }
        s
    }
}

/// `sweeps` relaxed Jacobi sweeps of \[ICS14\] on the consistent operator from `x` (module
/// docs, (2)): p_k ← max(0, p_k + ω (ρ0 − ρ_adv,k − Δt² D(a^p(p))_k)/a_kk), with ρ_adv from
/// the full continuity (walls included) and the diagonal a_kk of \[ICS14\] Eq. 12.
fn consistency_sweeps(
    p: &ParticleArrays,
    grad: &PressureGradient,
    fp: &FluidParams,
    v_star: &[Vec3A],
    dt: f32,
    sweeps: u32,
    x: &mut Vec<f64>,
) {
    let sys = grad.sys;
    let m = sys.rows.len();
    let dt2 = dt * dt;
    let rho0 = fp.rest_density;
    let (inv_kappa, inv_rho0_2) = (grad.inv_kappa, grad.inv_rho0_2);
    // Per row: source ρ0 − ρ_adv and diagonal a_kk.
    let setup: Vec<(f32, f32)> = (0..m)
        .into_par_iter()
        .with_min_len(CHUNK)
        .map(|k| {
            let i = sys.rows[k] as usize;
            let inv_rho2 = grad.inv_rho2[k];
            let (mut g_fluid, mut g_wall) = (Vec3A::ZERO, Vec3A::ZERO);
            let (mut q2, mut div) = (0.0f32, 0.0f32);
            for q in sys.row(k) {
                if q.solid {
                    div += q.weight * (v_star[k] - p.vel[q.j]).dot(q.grad);
                    g_wall += q.grad * q.weight;
                } else {
                    div += q.weight * (v_star[k] - v_star[q.j]).dot(q.grad);
                    g_fluid += q.grad * q.weight;
                    q2 += q.weight * q.grad.length_squared();
                }
            }
            let d_kk = -(g_fluid * inv_rho2 + g_wall * (inv_rho2 + inv_rho0_2)) * inv_kappa;
            let a_kk =
                dt2 * (d_kk.dot(g_fluid + g_wall) - inv_kappa * p.mass[i] as f32 * inv_rho2 * q2);
            (rho0 - (p.density[i] + dt * div), a_kk)
        })
        .collect();
    for _ in 0..sweeps {
        let ap = grad.accelerations(x);
        let next: Vec<f64> = (0..m)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|k| {
                let (source, a_kk) = setup[k];
                if a_kk < 0.0 {
                    let change = source - dt2 * grad.divergence(&ap, k);
                    (x[k] + f64::from(JACOBI_OMEGA * change / a_kk)).max(0.0)
                } else {
                    0.0
                }
            })
            .collect();
        *x = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid::density::{fluid_density, solid_volumes};
    use crate::fluid::forces::fluid_accelerations;
    use crate::fluid::PressureSolver;
    use crate::kernel::KernelKind;
    use crate::neighbors::brute_force;
    use crate::phase::Phase;

    const DX: f32 = 0.01;
    const G: f32 = 9.81;

    /// A still column `layers` deep on a lattice of spacing DX, periodic across (6 × 6), on a
    /// 3-layer wall, with volumes and densities evaluated.
    fn column(layers: usize) -> (ParticleArrays, Periodicity, Kernel, FluidParams) {
        let kernel = Kernel::new(KernelKind::WendlandC2);
        let h = 1.2 * DX;
        let side = 6;
        let per = Periodicity::new(
            [true, true, false],
            Vec3A::ZERO,
            Vec3A::new(side as f32 * DX, side as f32 * DX, 10.0),
        );
        let mut p = ParticleArrays::default();
        let v_lattice = 1.0 / kernel.lattice_sum(h, DX);
        let mass = 1000.0 * v_lattice as f64;
        let mut id = 0;
        for k in 0..layers + 3 {
            for j in 0..side {
                for i in 0..side {
                    let x = Vec3A::new(i as f32 + 0.5, j as f32 + 0.5, k as f32 - 2.5) * DX;
                    let phase = if k < 3 { Phase::Boundary } else { Phase::Fluid };
                    p.push(id, phase, 0, x, Vec3A::ZERO, mass, h);
                    id += 1;
                }
            }
        }
        let nl = brute_force(&p.pos, &p.h, 2.0, &per);
        let fp = FluidParams {
            lattice_factor: kernel.laplacian_lattice_factor(h, DX),
            pressure_solver: PressureSolver::Incompressible(IncompressibleSettings::default()),
            ..FluidParams::default()
        };
        solid_volumes(&mut p, &nl, kernel, &per, v_lattice);
        fluid_density(&mut p, &nl, kernel, &per, fp.rest_density);
        (p, per, kernel, fp)
    }

    /// Mean pressure and count of the fluid particles of each lattice layer.
    fn layer_pressures(p: &ParticleArrays, layers: usize) -> Vec<f64> {
        let mut sum = vec![(0.0f64, 0usize); layers + 2];
        for i in 0..p.len() {
            if p.phase[i] == Phase::Fluid {
                let l = ((p.pos[i].z / DX).floor().max(0.0) as usize).min(layers + 1);
                sum[l].0 += f64::from(p.pressure[i]);
                sum[l].1 += 1;
            }
        }
        sum.iter()
            .map(|&(s, n)| if n > 0 { s / n as f64 } else { 0.0 })
            .collect()
    }

    /// One step from rest of a 20-layer column under gravity (Δt = 1 ms, converged solve):
    /// the pressure must hold the whole column, so below the surface layers its gradient is
    /// ρ0 g (within 0.5 %, layers 0–15) and the interior particles end the step at rest
    /// (|a| < 0.5 % of g). The wall's Neumann ghost gives this slope; without it (mirrored
    /// walls) it was half, with the wall flux counted twice 1.5×.
    #[test]
    fn one_step_from_rest_gives_the_hydrostatic_gradient() {
        let layers = 20;
        let (mut p, per, kernel, fp) = column(layers);
        let nl = brute_force(&p.pos, &p.h, 2.0, &per);
        fluid_accelerations(&mut p, &nl, kernel, &per, &fp);
        let settings = IncompressibleSettings {
            tolerance: 1e-7,
            max_iterations: 2000,
            warm_start: 0.0,
            consistency_sweeps: 0,
        };
        let st = solve_pressure(&mut p, &nl, kernel, &per, &fp, &settings, 1e-3, &[]);
        assert!(st.density_error <= 1e-7, "solve error {}", st.density_error);
        let lp = layer_pressures(&p, layers);
        let slope = (lp[0] - lp[15]) / (15.0 * f64::from(DX));
        let exact = f64::from(fp.rest_density * G);
        println!(
            "dp/dz = {slope:.1} Pa/m (ρ0 g = {exact:.1}), {} CG iterations",
            st.iterations
        );
        assert!(
            (slope / exact - 1.0).abs() < 5e-3,
            "dp/dz {slope} vs {exact}"
        );
        for i in 0..p.len() {
            if p.phase[i] == Phase::Fluid && p.pos[i].z < 16.0 * DX {
                assert!(
                    p.acc[i].length() < 5e-3 * G,
                    "a = {} at z = {}",
                    p.acc[i],
                    p.pos[i].z
                );
            }
        }
    }

    /// Still water 20 layers deep released from its lattice under full gravity and run 2 s at
    /// Δt = 1 ms (symplectic Euler, density by summation) with the default settings except a
    /// tolerance of 1e-4: it stays bounded and compact (largest density 0.5 % over ρ0), the
    /// layer-mean pressure gradient over the last 0.5 s is ρ0 g within 5 %, and the residual
    /// speed at the end is below 5 % of √(gH). (The released lattice rearranges; a weakly
    /// compressible run in the same harness keeps 3 % of √(gH) at 1 s.)
    #[test]
    fn still_column_stays_hydrostatic() {
        let layers = 20;
        let (mut p, per, kernel, fp) = column(layers);
        let settings = IncompressibleSettings {
            tolerance: 1e-4,
            max_iterations: 200,
            ..IncompressibleSettings::default()
        };
        let dt = 1e-3f32;
        let steps = 2000;
        let mut mean = vec![0.0f64; layers + 2];
        let mut samples = 0;
        let mut rho_max = 0.0f32;
        for step in 0..steps {
            let nl = brute_force(&p.pos, &p.h, 2.0, &per);
            fluid_density(&mut p, &nl, kernel, &per, fp.rest_density);
            fluid_accelerations(&mut p, &nl, kernel, &per, &fp);
            solve_pressure(&mut p, &nl, kernel, &per, &fp, &settings, dt, &[]);
            crate::integrate::symplectic_euler(&mut p, dt, &per);
            for i in 0..p.len() {
                if p.phase[i] == Phase::Fluid {
                    rho_max = rho_max.max(p.density[i]);
                }
            }
            if step >= steps - 500 {
                for (m, l) in mean.iter_mut().zip(layer_pressures(&p, layers)) {
                    *m += l;
                }
                samples += 1;
            }
        }
        let slope = (mean[0] - mean[15]) / (samples as f64 * 15.0 * f64::from(DX));
        let exact = f64::from(fp.rest_density * G);
        let vmax = (0..p.len())
            .filter(|&i| p.phase[i] == Phase::Fluid)
            .map(|i| p.vel[i].length())
            .fold(0.0f32, f32::max);
        let bound = 0.05 * (G * layers as f32 * DX).sqrt();
        println!("dp/dz {slope:.1} Pa/m (ρ0 g {exact:.1}), ρ_max {rho_max:.2}, v_max {vmax:.2e}");
        assert!(rho_max < 1.005 * fp.rest_density, "compressed to {rho_max}");
        assert!(
            (slope / exact - 1.0).abs() < 0.05,
            "dp/dz {slope} vs {exact}"
        );
        assert!(vmax < bound, "still moving at {vmax} m/s (bound {bound})");
    }

    /// The consistency sweeps reduce the density error that the particles actually reach:
    /// on a column with jittered positions (±2.5 % of Δx), one step with 3 sweeps ends with a
    /// smaller largest compression, measured by the full SPH continuity with the applied
    /// accelerations, than the Poisson solve alone.
    #[test]
    fn consistency_sweeps_reduce_the_local_density_error() {
        let run = |sweeps: u32| {
            let (mut p, per, kernel, fp) = column(12);
            for i in 0..p.len() {
                if p.phase[i] == Phase::Fluid {
                    let mut rng = crate::rng::SplitMix64::keyed(0xC0FFEE, p.id[i], 0);
                    let mut u = || rng.next_f32() - 0.5;
                    p.pos[i] += Vec3A::new(u(), u(), u()) * (0.05 * DX);
                }
            }
            let nl = brute_force(&p.pos, &p.h, 2.0, &per);
            fluid_density(&mut p, &nl, kernel, &per, fp.rest_density);
            fluid_accelerations(&mut p, &nl, kernel, &per, &fp);
            let settings = IncompressibleSettings {
                consistency_sweeps: sweeps,
                warm_start: 0.0,
                ..IncompressibleSettings::default()
            };
            let dt = 1e-3;
            solve_pressure(&mut p, &nl, kernel, &per, &fp, &settings, dt, &[]);
            let v: Vec<Vec3A> = (0..p.len())
                .map(|i| {
                    if p.phase[i].is_solid() {
                        p.vel[i]
                    } else {
                        p.vel[i] + p.acc[i] * dt
                    }
                })
                .collect();
            let mut worst = 0.0f32;
            for i in 0..p.len() {
                if p.phase[i].is_solid() {
                    continue;
                }
                let mut div = 0.0f32;
                for &j in nl.of(i) {
                    let j = j as usize;
                    let d = per.delta(p.pos[i], p.pos[j]);
                    let g = kernel.grad_sym(d, d.length(), p.h[i], p.h[j]);
                    let w = if p.phase[j].is_solid() {
                        fp.rest_density * p.volume[j]
                    } else {
                        p.mass[j] as f32
                    };
                    div += w * (v[i] - v[j]).dot(g);
                }
                let rho_end = p.density[i] + dt * div;
                worst = worst.max(rho_end / fp.rest_density - 1.0);
            }
            worst
        };
        let (plain, swept) = (run(0), run(3));
        println!("largest compression after the step: Poisson {plain:.2e}, + 3 sweeps {swept:.2e}");
        assert!(swept < 0.7 * plain, "sweeps: {swept} vs {plain}");
    }
}
