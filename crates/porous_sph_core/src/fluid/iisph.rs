//! Implicit incompressible SPH pressure solve (IISPH, \[ICS14\] Ihmsen, Cornelis, Solenthaler,
//! Horvath & Teschner 2014, in the form of \[KBST19\] Koschier, Bender, Solenthaler & Teschner,
//! "Smoothed Particle Hydrodynamics Techniques for the Physics Based Simulation of Fluids and
//! Solids", Eurographics tutorial 2019, §3.2.3), the alternative to the Tait equation of
//! state selected by [`super::PressureSolver::Iisph`].
//!
//! **Why.** Weakly compressible SPH must resolve sound: Δt ≤ λ h/(c + |v|), c ≈ 10 |v|max. An
//! incompressible solve replaces the equation of state by the condition that the density
//! predicted at the end of the step is ρ0, so Δt is bounded by the flow speed only
//! (Δt ≤ λ h/|v|): about an order of magnitude fewer steps for a dam break, each with a few
//! relaxation sweeps.
//!
//! **Discrete system.** With a^np the non-pressure acceleration and v* = v + Δt a^np, the
//! density at the end of the step is predicted from the continuity equation:
//!
//! ρ_i^adv = ρ_i + Δt Σ_j m_j (v*_i − v*_j)·∇_iW_ij + Δt Σ_b ρ0 V_b (v*_i − v_b)·∇_iW_ib,
//!
//! and the pressure acceleration (the momentum-conserving form of [`super::forces`], with the
//! wall pressure mirrored from the fluid particle: p_b = p_i, \[AIS12\])
//!
//! a^p_i = −(1/κ) [Σ_j m_j (p_i/ρ_i² + p_j/ρ_j²) ∇_iW_ij + Σ_b ρ0 V_b p_i (1/ρ_i² + 1/ρ0²) ∇_iW_ib]
//!
//! must bring it to ρ0:  (A p)_i = Δt² [Σ_j m_j (a^p_i − a^p_j)·∇_iW_ij + Σ_b ρ0 V_b a^p_i·∇_iW_ib]
//! = ρ0 − ρ_i^adv. Relaxed Jacobi: p_i ← max(0, p_i + ω (ρ0 − ρ_i^adv − (A p)_i)/a_ii) with
//! the diagonal a_ii = Δt² [d_i·(Σ_j m_j ∇W_ij + Σ_b ρ0 V_b ∇W_ib) − (1/κ)(m_i/ρ_i²) Σ_j m_j |∇W_ij|²],
//! d_i = −(1/κ)[Σ_j m_j ∇W_ij/ρ_i² + Σ_b ρ0 V_b (1/ρ_i² + 1/ρ0²) ∇W_ib] (the coefficient of p_i
//! in a^p_i). Clamping p ≥ 0 is the free-surface condition (a particle whose predicted density
//! is below ρ0 takes no pressure). Iterates until the mean predicted density error is below
//! the tolerance: |ρ_i^adv + (A p)_i − ρ0|/ρ0 for a particle under pressure,
//! its positive part for one without. The sweeps start from p = 0 (a warm start from the last
//! step measured worse, see [`solve_pressure`]). κ is the lattice factor of the pressure gradient
//! ([`super::FluidParams::lattice_factor`]), the same as in the explicit force pass.

use super::FluidParams;
use crate::kernel::Kernel;
use crate::krylov;
use crate::neighbors::NeighborList;
use crate::periodic::Periodicity;
use crate::reduce;
use crate::state::ParticleArrays;
use glam::Vec3A;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Settings of the IISPH pressure solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IisphSettings {
    /// Mean predicted compression at which the solve stops (dimensionless). Default 1e-3
    /// (0.1 %), range (0, 0.1].
    pub tolerance: f32,
    /// BiCGStab iterations at most per step, over all passes of the active set (each costs
    /// two products with the pressure operator). Default 100, range ≥ 1.
    pub max_iterations: u32,
    /// Fraction of the last step's pressure the solve starts from (dimensionless). Default
    /// 1, range [0, 1].
    pub warm_start: f32,
}

impl Default for IisphSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-3,
            max_iterations: 100,
            warm_start: 1.0,
        }
    }
}

/// Figures of one pressure solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IisphStats {
    /// Relaxation sweeps done.
    pub iterations: u32,
    /// Mean predicted density error at the end (module docs; dimensionless).
    pub density_error: f32,
}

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
            if !fulls.iter().any(|f| f.0 == h.to_bits() && f.1 == m.to_bits()) {
                fulls.push((h.to_bits(), m.to_bits(), full_support_weight(kernel, h, m, rho0)));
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
            lap: self.coef[s],
            normal_dist: self.normal_dist[s],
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
    /// L_ij.
    lap: f32,
    /// n̂_i·(x_b − x_i) for a solid (m).
    normal_dist: f32,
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
/// `pressure` holds the warm start on entry (scaled by [`IisphSettings::warm_start`]) and the
/// result on return (solids keep theirs).
pub fn solve_pressure(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    kernel: Kernel,
    per: &Periodicity,
    fp: &FluidParams,
    settings: &IisphSettings,
    dt: f32,
) -> IisphStats {
    let rho0 = fp.rest_density;
    let inv_kappa = 1.0 / fp.lattice_factor;
    let t0 = std::time::Instant::now();
    let sys = PairSystem::build(p, nl, kernel, per, fp);
    let t_build = t0.elapsed();
    let m = sys.rows.len();
    let rows = &sys.rows;
    let dt2 = f64::from(dt) * f64::from(dt);
    let op = Operator {
        sys: &sys,
        scale: rows
            .iter()
            .map(|&i| p.mass[i as usize] * dt2 * f64::from(inv_kappa))
            .collect(),
    };
    // ρ_k/m_k: from S's rows back to density units.
    let to_density: Vec<f64> = rows
        .iter()
        .map(|&i| f64::from(p.density[i as usize]) / p.mass[i as usize])
        .collect();
    // v* = v + Δt a^np per row; solids move with their prescribed velocity.
    let v_star: Vec<Vec3A> = rows
        .iter()
        .map(|&i| p.vel[i as usize] + p.acc[i as usize] * dt)
        .collect();
    // Wall pressure of each solid pair: p_b = p_k + ρ_k (v*_k − v_b)·n̂ (n̂·(x_b − x_k))/Δt, the
    // ghost of the Neumann condition ∂p/∂n = ρ (v* − v_b)·n/Δt that the projection
    // v = v* − Δt∇p/ρ needs for v·n = v_b·n at the wall (module docs).
    let inv_dt = 1.0 / dt;
    let offset = |k: usize, q: &Pair| {
        let i = rows[k] as usize;
        p.density[i] * (v_star[k] - p.vel[q.j]).dot(sys.normal[k]) * q.normal_dist * inv_dt
    };
    // Right-hand side per row, in S's units: (m_k/ρ_k)(ρ_adv − ρ0) + (m_kΔt²/κ) Σ_b L_kb
    // (p_b − p_k), with ρ_adv from the liquid's own divergence (the walls enter through
    // their ghost pressures).
    let rhs: Vec<f64> = (0..m)
        .into_par_iter()
        .with_min_len(CHUNK)
        .map(|k| {
            let i = rows[k] as usize;
            let (mut div, mut wall) = (0.0f32, 0.0f64);
            for q in sys.row(k) {
                if q.solid {
                    wall += f64::from(q.lap) * f64::from(offset(k, &q));
                } else {
                    div += q.weight * (v_star[k] - v_star[q.j]).dot(q.grad);
                }
            }
            let compression = p.density[i] - rho0 + dt * div;
            f64::from(compression) / to_density[k] + op.scale[k] * wall
        })
        .collect();
    let t_rhs = t0.elapsed();
    let diag = op.diagonal();
    let rho0 = f64::from(rho0);
    let tol = f64::from(settings.tolerance);
    // Warm start from the last step's pressure (≥ 0).
    let mut x: Vec<f64> = rows
        .iter()
        .map(|&i| f64::from(settings.warm_start * p.pressure[i as usize].max(0.0)))
        .collect();
    let all = vec![true; m];
    // Residual of S over all rows: rhs − S x (S's units; ×ρ_k/m_k: ρ_final − ρ0).
    let residual = |x: &[f64], out: &mut Vec<f64>| {
        op.apply(x, &all, out);
        for (o, &bk) in out.iter_mut().zip(&rhs) {
            *o = bk - *o;
        }
    };
    let mut r = Vec::with_capacity(m);
    residual(&x, &mut r);
    // Active set: rows under pressure, or not clearly under-dense. A row without fluid
    // neighbours cannot be pressurised.
    let mut active: Vec<bool> = (0..m)
        .map(|k| diag[k] > 0.0 && (x[k] > 0.0 || r[k] * to_density[k] > -tol * rho0))
        .collect();
    let mut stats = IisphStats::default();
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
        let b: Vec<f64> = (0..m).map(|k| if active[k] { rhs[k] } else { 0.0 }).collect();
        // The solve on the active rows stops at half the tolerance, leaving the other half to
        // the rows that the active set then releases or takes in.
        let inner = 0.5 * tol * rho0 * m as f64;
        let budget = max_it.saturating_sub(stats.iterations as usize).max(1);
        let it = krylov::pcg(
            |v, out| op.apply(v, &active, out),
            &inv,
            &b,
            &mut x,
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
        residual(&x, &mut r);
        for k in 0..m {
            if !active[k] && diag[k] > 0.0 && r[k] * to_density[k] > tol * rho0 {
                active[k] = true;
                changed = true;
            }
        }
        let error = mean_error(&r, &x, &to_density, rho0);
        stats.density_error = error as f32;
        if std::env::var("IISPH_DEBUG").is_ok() {
            let act = active.iter().filter(|&&a| a).count();
            let nv = sys.void.iter().filter(|&&v| v > 0.0).count();
            eprintln!("pass: it {it} active {act}/{m} error {error:.3e} budget {budget} void rows {nv}");
        }
        if !changed || error <= tol || stats.iterations as usize >= max_it {
            break;
        }
    }
    // The pressure acceleration: the momentum-conserving gradient with the ghost wall pressure
    // p_b = max(0, p_k + offset) of the same Neumann condition (module docs).
    let inv_rho0_2 = 1.0 / (rho0 as f32 * rho0 as f32);
    // The ghost offset of every solid slot, fixed for the solve.
    let mut wall_offset = vec![0.0f32; sys.j.len()];
    {
        let mut rest = &mut wall_offset[..];
        let mut pieces = Vec::with_capacity(m);
        for k in 0..m {
            let len = (sys.offsets[k + 1] - sys.offsets[k]) as usize;
            let (row, tail) = std::mem::take(&mut rest).split_at_mut(len);
            pieces.push((k, row));
            rest = tail;
        }
        pieces.into_par_iter().with_min_len(CHUNK).for_each(|(k, row)| {
            let (a, b) = (sys.offsets[k] as usize, sys.offsets[k + 1] as usize);
            let i = rows[k] as usize;
            let c = p.density[i] * inv_dt;
            for s in b - sys.solid_len[k] as usize..b {
                let vb = p.vel[sys.j[s] as usize];
                row[s - a] = c * (v_star[k] - vb).dot(sys.normal[k]) * sys.normal_dist[s];
            }
        });
    }
    let inv_rho2: Vec<f32> = rows
        .iter()
        .map(|&i| 1.0 / (p.density[i as usize] * p.density[i as usize]))
        .collect();
    let accel = |x: &[f64]| -> Vec<Vec3A> {
        (0..m)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|k| {
                let (a, b) = (sys.offsets[k] as usize, sys.offsets[k + 1] as usize);
                let xk = x[k] as f32;
                let pk_r = xk * inv_rho2[k];
                let mut acc = Vec3A::ZERO;
                for s in a..a + sys.fluid_len[k] as usize {
                    let j = sys.j[s] as usize;
                    let pj_r = x[j] as f32 * inv_rho2[j];
                    acc -= Vec3A::from_array(sys.grad[s]) * (sys.weight[s] * (pk_r + pj_r));
                }
                for s in b - sys.solid_len[k] as usize..b {
                    let pb_r = (xk + wall_offset[s]).max(0.0) * inv_rho0_2;
                    acc -= Vec3A::from_array(sys.grad[s]) * (sys.weight[s] * (pk_r + pb_r));
                }
                acc * inv_kappa
            })
            .collect()
    };
    // Δt² Σ_j w_j (a_k − a_j)·∇W_kj + Δt² Σ_b w_b a_k·∇W_kb: the density change that the
    // accelerations `ap` cause over the step (kg/m³).
    let density_change = |ap: &[Vec3A], k: usize| -> f32 {
        let (a, b) = (sys.offsets[k] as usize, sys.offsets[k + 1] as usize);
        let ak = ap[k];
        let mut s = 0.0f32;
        for q in a..a + sys.fluid_len[k] as usize {
            s += sys.weight[q] * (ak - ap[sys.j[q] as usize]).dot(Vec3A::from_array(sys.grad[q]));
        }
        for q in b - sys.solid_len[k] as usize..b {
            s += sys.weight[q] * ak.dot(Vec3A::from_array(sys.grad[q]));
        }
        s * dt * dt
    };
    let t_cg = t0.elapsed();
    let sweeps: usize = std::env::var("IISPH_SWEEPS").map(|v| v.parse().unwrap()).unwrap_or(0);
    if sweeps > 0 {
        // Relaxed Jacobi on the consistent operator D·G (IISPH) from the Laplacian solution.
        let dt2f = dt * dt;
        let setup: Vec<(f32, f32)> = (0..m)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|k| {
                let i = rows[k] as usize;
                let rk = p.density[i];
                let inv_rho2 = 1.0 / (rk * rk);
                let (mut g_fluid, mut g_wall) = (Vec3A::ZERO, Vec3A::ZERO);
                let (mut qq, mut div) = (0.0f32, 0.0f32);
                for q in sys.row(k) {
                    if q.solid {
                        div += q.weight * (v_star[k] - p.vel[q.j]).dot(q.grad);
                        g_wall += q.grad * q.weight;
                    } else {
                        div += q.weight * (v_star[k] - v_star[q.j]).dot(q.grad);
                        g_fluid += q.grad * q.weight;
                        qq += q.weight * q.grad.length_squared();
                    }
                }
                let d_kk = -(g_fluid * inv_rho2 + g_wall * (inv_rho2 + inv_rho0_2)) * inv_kappa;
                let a_kk = dt2f
                    * (d_kk.dot(g_fluid + g_wall) - inv_kappa * p.mass[i] as f32 * inv_rho2 * qq);
                (rho0 as f32 - (rk + dt * div), a_kk)
            })
            .collect();
        let omega: f32 = std::env::var("IISPH_OMEGA").map(|v| v.parse().unwrap()).unwrap_or(0.5);
        for _ in 0..sweeps {
            let ap = accel(&x);
            x = (0..m)
                .into_par_iter()
                .with_min_len(CHUNK)
                .map(|k| {
                    let (src, a_kk) = setup[k];
                    if a_kk < 0.0 {
                        (x[k] + f64::from(omega * (src - density_change(&ap, k)) / a_kk)).max(0.0)
                    } else {
                        0.0
                    }
                })
                .collect();
        }
    }
    let t_sw = t0.elapsed();
    let t_solve = t_sw;
    let ap = accel(&x);
    if std::env::var("IISPH_TIME").is_ok() {
        eprintln!("time: build {:?} rhs {:?} solve {:?} accel {:?} sweeps {:?}", t_build, t_rhs - t_build, t_cg - t_rhs, t0.elapsed() - t_solve, t_sw - t_cg);
    }
    for (k, &i) in rows.iter().enumerate() {
        let i = i as usize;
        p.pressure[i] = x[k] as f32;
        p.acc[i] += ap[k];
    }
    stats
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

    /// A still column `layers` deep, periodic across (6 × 6), on a 3-layer wall.
    pub(super) fn column_pub(
        layers: usize,
    ) -> (
        ParticleArrays,
        NeighborList,
        Periodicity,
        Kernel,
        FluidParams,
    ) {
        column(layers)
    }

    fn column(
        layers: usize,
    ) -> (
        ParticleArrays,
        NeighborList,
        Periodicity,
        Kernel,
        FluidParams,
    ) {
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
                    let sh = if k < 3 && std::env::var("IISPH_SHIFT").is_ok() { 0.5 } else { 0.0 };
                    let x = Vec3A::new(i as f32 + 0.5 + sh, j as f32 + 0.5 + sh, k as f32 - 2.5) * DX;
                    let phase = if k < 3 { Phase::Boundary } else { Phase::Fluid };
                    p.push(id, phase, 0, x, Vec3A::ZERO, mass, h);
                    id += 1;
                }
            }
        }
        let nl = brute_force(&p.pos, &p.h, 2.0, &per);
        let fp = FluidParams {
            lattice_factor: kernel.laplacian_lattice_factor(h, DX),
            pressure_solver: PressureSolver::Iisph(IisphSettings::default()),
            ..FluidParams::default()
        };
        solid_volumes(&mut p, &nl, kernel, &per, v_lattice);
        fluid_density(&mut p, &nl, kernel, &per, fp.rest_density);
        (p, nl, per, kernel, fp)
    }

    /// Still water 20 layers deep, released from its lattice and run 0.5 s at Δt = 1 ms
    /// (symplectic Euler, density by summation each step): it settles with the pressure
    /// hydrostatic, p(z) = ρ0 g (H − z) within 5 % of ρ0 g H below the top two layers, the
    /// residual speed below 1 % of √(gH), and every solve converged to its tolerance.
    #[test]
    fn still_column_settles_to_hydrostatic_pressure() {
        let layers = 20;
        let (mut p, _, per, kernel, mut fp) = column(layers);
        if std::env::var("IISPH_G0").is_ok() {
            fp.gravity = Vec3A::ZERO;
            for i in 0..p.len() { if p.phase[i] == Phase::Fluid {
                let h = (i as u32).wrapping_mul(2654435761);
                p.vel[i] = Vec3A::new((h % 1000) as f32 / 1000.0 - 0.5, ((h / 1000) % 1000) as f32 / 1000.0 - 0.5, ((h / 1000000) % 1000) as f32 / 1000.0 - 0.5) * 1e-4;
            } }
        }
        let mut settings = IisphSettings::default();
        if let Ok(v) = std::env::var("IISPH_TOL") { settings.tolerance = v.parse().unwrap(); }
        if let Ok(v) = std::env::var("IISPH_WARM") { settings.warm_start = v.parse().unwrap(); }
        if let Ok(v) = std::env::var("IISPH_MAXIT") { settings.max_iterations = v.parse().unwrap(); }
        let dt: f32 = std::env::var("IISPH_DT").map(|v| v.parse().unwrap()).unwrap_or(1e-3);
        let t_end: f32 = std::env::var("IISPH_T").map(|v| v.parse().unwrap()).unwrap_or(0.5);
        let nsteps = (t_end / dt).round() as usize;
        let mut worst_solve = 0.0f32;
        let mut sweeps = 0;
        for step in 0..nsteps {
            if std::env::var("IISPH_TRACE").is_ok() && step % (nsteps / 20) == 0 {
                let mut vmax = 0.0f32; let mut pbot = 0.0f32; let mut zmax = 0.0f32; let mut rmax = 0.0f32;
                for i in 0..p.len() { if p.phase[i] != Phase::Fluid { continue; }
                    vmax = vmax.max(p.vel[i].length()); zmax = zmax.max(p.pos[i].z); rmax = rmax.max(p.density[i]);
                    if p.pos[i].z < 0.01 { pbot = pbot.max(p.pressure[i]); } }
                eprintln!("step {step}: vmax {vmax:.3e} p_bottom {pbot:.1} zmax {zmax:.4} rho_max {rmax:.2}");
                if step % 50 == 0 && (200..=300).contains(&step) {
                    let mut prof = vec![(0.0f32, 0.0f32, 0.0f32, 0.0f32, 0usize); 22];
                    for i in 0..p.len() { if p.phase[i] != Phase::Fluid { continue; }
                        let l = ((p.pos[i].z / DX).floor().max(0.0) as usize).min(21);
                        let e = &mut prof[l]; e.0 += p.vel[i].x; e.1 = e.1.max(p.vel[i].length()); e.2 += p.pressure[i]; e.3 += p.density[i]; e.4 += 1; }
                    for (l, e) in prof.iter().enumerate() { if e.4 > 0 { let c = e.4 as f32;
                        eprintln!("  layer {l}: n {} vx {:.3e} |v|max {:.3e} p {:.1} rho {:.2}", e.4, e.0 / c, e.1, e.2 / c, e.3 / c); } }
                }
            }
            let nl = brute_force(&p.pos, &p.h, 2.0, &per);
            fluid_density(&mut p, &nl, kernel, &per, fp.rest_density);
            if let Ok(v) = std::env::var("IISPH_RAMP") {
                let tr: f32 = v.parse().unwrap();
                let t = step as f32 * dt;
                let f = if t >= tr { 1.0 } else { 0.5 * ((t / tr - 0.5) * std::f32::consts::PI).sin() + 0.5 };
                fp.gravity = Vec3A::new(0.0, 0.0, -9.81 * f);
            }
            if let Ok(v) = std::env::var("IISPH_AV") { fp.artificial_viscosity = v.parse().unwrap(); }
            fluid_accelerations(&mut p, &nl, kernel, &per, &fp);
            let st = solve_pressure(&mut p, &nl, kernel, &per, &fp, &settings, dt);
            worst_solve = worst_solve.max(st.density_error);
            if std::env::var("IISPH_TRACE").is_ok() {
                let mut worst = (0.0f32, 0usize);
                for i in 0..p.len() { if p.phase[i] == Phase::Fluid && p.acc[i].length() > worst.0 { worst = (p.acc[i].length(), i); } }
                if worst.0 > 200.0 {
                    let i = worst.1;
                    let nf = nl.of(i).iter().filter(|&&j| p.phase[j as usize] == Phase::Fluid).count();
                    let ns = nl.of(i).len() - nf;
                    eprintln!("step {step}: |a| {:.1} at z {:.4} p {:.1} rho {:.1} v {:?} fluid nb {nf} solid nb {ns} iters {}", worst.0, p.pos[i].z, p.pressure[i], p.density[i], p.vel[i], st.iterations);
                }
            }
            sweeps += st.iterations;
            crate::integrate::symplectic_euler(&mut p, dt, &per);
        }
        let g = 9.81f32;
        let top = layers as f32 * DX;
        let mut worst = 0.0f32;
        let mut vmax = 0.0f32;
        for i in 0..p.len() {
            if p.phase[i] != Phase::Fluid {
                continue;
            }
            vmax = vmax.max(p.vel[i].length());
            let z = p.pos[i].z;
            if z < top - 2.0 * DX {
                let exact = 1000.0 * g * (top - z);
                worst = worst.max((p.pressure[i] - exact).abs() / (1000.0 * g * top));
            }
        }
        println!(
            "sweeps per step {:.1}, worst compression {worst_solve:.2e}, pressure error {worst:.3}, v_max {vmax:.2e}",
            sweeps as f32 / 500.0
        );
        assert!(worst_solve <= settings.tolerance);
        assert!(worst < 0.05, "pressure off by {worst} of ρgH");
        assert!(vmax < 0.01 * (g * top).sqrt(), "still moving at {vmax} m/s");
    }
}
#[cfg(test)]
mod probe {
    use super::*;
    #[test]
    fn probe_convergence() {
        let (mut p, nl, per, kernel, fp) = super::tests::column_pub(20);
        // Compress: velocity downward 0.1 m/s everywhere.
        for i in 0..p.len() {
            if !p.phase[i].is_solid() {
                p.vel[i] = Vec3A::new(0.0, 0.0, -0.5);
            }
        }
        crate::fluid::forces::fluid_accelerations(&mut p, &nl, kernel, &per, &fp);
        let acc0 = p.acc.clone();
        for its in [2u32, 5, 10, 20, 50, 100, 200, 500, 1000] {
            p.acc = acc0.clone();
            for x in p.pressure.iter_mut() {
                *x = 0.0;
            }
            let s = IisphSettings {
                tolerance: 1e-12,
                max_iterations: its,
                warm_start: 0.0,
            };
            let st = solve_pressure(&mut p, &nl, kernel, &per, &fp, &s, 1e-3);
            let pmax = p.pressure.iter().copied().fold(0.0f32, f32::max);
            println!("its {its}: err {:.3e} pmax {pmax:.1}", st.density_error);
        }
    }
}
#[cfg(test)]
mod probe2 {
    use super::*;
    #[test]
    fn one_step_from_rest() {
        let (mut p, nl, per, kernel, fp) = super::tests::column_pub(20);
        // perturb positions slightly to break the lattice
        if std::env::var("IISPH_JIT").is_ok() {
            for i in 0..p.len() { if p.phase[i] == crate::phase::Phase::Fluid {
                let h = (i as u32).wrapping_mul(2654435761);
                p.pos[i] += Vec3A::new((h % 1000) as f32 / 1000.0 - 0.5, ((h / 1000) % 1000) as f32 / 1000.0 - 0.5, ((h / 1000000) % 1000) as f32 / 1000.0 - 0.5) * 1e-3;
            } }
            crate::fluid::density::fluid_density(&mut p, &nl, kernel, &per, fp.rest_density);
        }
        crate::fluid::forces::fluid_accelerations(&mut p, &nl, kernel, &per, &fp);
        let tol: f32 = std::env::var("IISPH_TOL").map(|v| v.parse().unwrap()).unwrap_or(1e-6);
        let s = IisphSettings { tolerance: tol, max_iterations: 2000, warm_start: 0.0 };
        let dt = 1e-3f32;
        let st = solve_pressure(&mut p, &nl, kernel, &per, &fp, &s, dt);
        println!("its {} err {:.3e}", st.iterations, st.density_error);
        let v: Vec<Vec3A> = (0..p.len()).map(|i| if p.phase[i].is_solid() { p.vel[i] } else { p.vel[i] + p.acc[i] * dt }).collect();
        let mut prof = vec![(0.0f32, 0.0f32, 0.0f32, 0usize); 22];
        for i in 0..p.len() {
            if p.phase[i].is_solid() { continue; }
            let mut div = 0.0f32;
            for &j in nl.of(i) {
                let j = j as usize;
                let d = per.delta(p.pos[i], p.pos[j]);
                let g = kernel.grad_sym(d, d.length(), p.h[i], p.h[j]);
                let w = if p.phase[j].is_solid() { fp.rest_density * p.volume[j] } else { p.mass[j] as f32 };
                div += w * (v[i] - v[j]).dot(g);
            }
            let l = ((p.pos[i].z / 0.01).floor().max(0.0) as usize).min(21);
            let e = &mut prof[l];
            let drho = dt * div / fp.rest_density;
            e.0 += drho; e.1 = e.1.max(drho.abs()); e.2 += p.pressure[i]; e.3 += 1;
        }
        for (l, e) in prof.iter().enumerate() { if e.3 > 0 { let c = e.3 as f32;
            println!("layer {l}: mean drho/rho {:.3e} max {:.3e} p {:.1}", e.0 / c, e.1, e.2 / c); } }
    }
}
#[cfg(test)]
mod probe3 {
    use super::*;
    use crate::phase::Phase;
    #[test]
    fn wcsph_control() {
        let (mut p, _, per, kernel, mut fp) = super::tests::column_pub(20);
        fp.pressure_solver = super::super::PressureSolver::Wcsph;
        let dt = 2.4e-4f32;
        let t_end: f32 = std::env::var("IISPH_T").map(|v| v.parse().unwrap()).unwrap_or(0.5);
        let n = (t_end / dt) as usize;
        for step in 0..n {
            let nl = crate::neighbors::brute_force(&p.pos, &p.h, 2.0, &per);
            crate::fluid::density::fluid_density(&mut p, &nl, kernel, &per, fp.rest_density);
            for i in 0..p.len() { if p.phase[i] == Phase::Fluid {
                let v = fp.eos.pressure(p.density[i], fp.rest_density, fp.sound_speed);
                p.pressure[i] = if fp.clamp_negative_pressure { v.max(0.0) } else { v }; } }
            crate::fluid::boundary::extrapolate_walls(&mut p, &nl, kernel, &per, &fp, None);
            crate::fluid::forces::fluid_accelerations(&mut p, &nl, kernel, &per, &fp);
            crate::integrate::symplectic_euler(&mut p, dt, &per);
            if step % (n / 10) == 0 {
                let mut vmax = 0.0f32; let mut pb = 0.0f32;
                for i in 0..p.len() { if p.phase[i] == Phase::Fluid { vmax = vmax.max(p.vel[i].length()); if p.pos[i].z < 0.01 { pb = pb.max(p.pressure[i]); } } }
                eprintln!("wcsph t {:.3}: vmax {vmax:.3e} p_bottom {pb:.1}", step as f32 * dt);
            }
        }
    }
}
