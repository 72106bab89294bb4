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
    /// Relaxation sweeps at most. Default 100, range ≥ 1.
    pub max_iterations: u32,
    /// Relaxation factor ω of the Jacobi sweeps (dimensionless). Default 0.5 (\[ICS14\]),
    /// range (0, 1].
    pub omega: f32,
    /// Fraction of the last step's pressure the sweeps start from (dimensionless). Default
    /// 0.5 (\[ICS14\] §4), range [0, 1].
    pub warm_start: f32,
}

impl Default for IisphSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-3,
            max_iterations: 100,
            omega: 0.5,
            warm_start: 0.0,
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

/// Sweeps always done, even when the warm start already meets the tolerance: one sweep can
/// show convergence that its own update then undoes.
const MIN_ITERATIONS: u32 = 2;

/// Marks a solid neighbour in [`PairSystem::j`].
const SOLID_BIT: u32 = 1 << 31;

/// The fluid rows of the neighbour list with the kernel gradient and the neighbour's weight
/// (m_j, or ρ0 V_b for a solid) of every pair inside the support, built once per solve: each
/// sweep then reads contiguous memory and evaluates no kernel.
struct PairSystem {
    /// Fluid particle of each row.
    rows: Vec<u32>,
    /// `offsets[k]..offsets[k+1]`: row k's pairs.
    offsets: Vec<u32>,
    /// Neighbour index, [`SOLID_BIT`] set for a solid.
    j: Vec<u32>,
    /// ∇_iW_ij.
    grad: Vec<glam::Vec3>,
    /// m_j, or ρ0 V_b for a solid (kg).
    weight: Vec<f32>,
}

impl PairSystem {
    fn build(
        p: &ParticleArrays,
        nl: &NeighborList,
        kernel: Kernel,
        per: &Periodicity,
        rho0: f32,
    ) -> Self {
        let rows: Vec<u32> = (0..p.len() as u32)
            .filter(|&i| !p.phase[i as usize].is_solid())
            .collect();
        type Chunk = (Vec<u32>, Vec<u32>, Vec<glam::Vec3>, Vec<f32>);
        let chunks: Vec<Chunk> = rows
            .par_chunks(CHUNK)
            .map(|chunk| {
                let mut counts = Vec::with_capacity(chunk.len());
                let mut js = Vec::with_capacity(chunk.len() * 64);
                let mut grads = Vec::with_capacity(chunk.len() * 64);
                let mut weights = Vec::with_capacity(chunk.len() * 64);
                for &i in chunk {
                    let i = i as usize;
                    let before = js.len();
                    let (xi, hi) = (p.pos[i], p.h[i]);
                    for &j in nl.of(i) {
                        let ju = j as usize;
                        let d = per.delta(xi, p.pos[ju]);
                        let grad = kernel.grad_sym(d, d.length(), hi, p.h[ju]);
                        if grad == Vec3A::ZERO {
                            continue;
                        }
                        grads.push(glam::Vec3::from(grad));
                        if p.phase[ju].is_solid() {
                            js.push(j | SOLID_BIT);
                            weights.push(rho0 * p.volume[ju]);
                        } else {
                            js.push(j);
                            weights.push(p.mass[ju] as f32);
                        }
                    }
                    counts.push((js.len() - before) as u32);
                }
                (counts, js, grads, weights)
            })
            .collect();
        let total: usize = chunks.iter().map(|c| c.1.len()).sum();
        let mut sys = Self {
            offsets: Vec::with_capacity(rows.len() + 1),
            rows,
            j: Vec::with_capacity(total),
            grad: Vec::with_capacity(total),
            weight: Vec::with_capacity(total),
        };
        sys.offsets.push(0);
        for (counts, js, grads, weights) in chunks {
            for c in counts {
                let last = *sys.offsets.last().unwrap_or(&0);
                sys.offsets.push(last + c);
            }
            sys.j.extend_from_slice(&js);
            sys.grad.extend_from_slice(&grads);
            sys.weight.extend_from_slice(&weights);
        }
        sys
    }

    /// Row k's pairs: (neighbour, solid, ∇W, weight).
    #[inline]
    fn row(&self, k: usize) -> impl Iterator<Item = (usize, bool, Vec3A, f32)> + '_ {
        let r = self.offsets[k] as usize..self.offsets[k + 1] as usize;
        self.j[r.clone()]
            .iter()
            .zip(&self.grad[r.clone()])
            .zip(&self.weight[r])
            .map(|((&j, &g), &w)| {
                (
                    (j & !SOLID_BIT) as usize,
                    j & SOLID_BIT != 0,
                    Vec3A::from(g),
                    w,
                )
            })
    }
}

/// Rows per parallel work item (fixed: results never depend on the thread count).
const CHUNK: usize = 256;

/// Solves for the pressures of the fluid particles over `dt` (s) and adds the pressure
/// acceleration to `acc`, which must hold the non-pressure accelerations (module docs).
/// `pressure` receives the result (solids keep theirs).
pub fn solve_pressure(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    kernel: Kernel,
    per: &Periodicity,
    fp: &FluidParams,
    settings: &IisphSettings,
    dt: f32,
) -> IisphStats {
    let n = p.len();
    let rho0 = fp.rest_density;
    let inv_kappa = 1.0 / fp.lattice_factor;
    let inv_rho0_2 = 1.0 / (rho0 * rho0);
    let dt2 = dt * dt;
    let sys = PairSystem::build(p, nl, kernel, per, rho0);
    let rows = &sys.rows;
    let m = rows.len();
    let (vel, mass, rho, acc) = (&p.vel, &p.mass, &p.density, &p.acc);
    // v* = v + Δt a^np for fluid (solids: their prescribed velocity).
    let v_star: Vec<Vec3A> = (0..n)
        .into_par_iter()
        .map(|i| {
            if p.phase[i].is_solid() {
                vel[i]
            } else {
                vel[i] + acc[i] * dt
            }
        })
        .collect();
    // Per row: source s = ρ0 − ρ_adv and diagonal a_ii (module docs), one pass.
    let setup: Vec<(f32, f32)> = (0..m)
        .into_par_iter()
        .with_min_len(CHUNK)
        .map(|k| {
            let i = rows[k] as usize;
            let rhoi = rho[i];
            let inv_rho2 = 1.0 / (rhoi * rhoi);
            let (mut g_fluid, mut g_wall) = (Vec3A::ZERO, Vec3A::ZERO);
            let (mut q, mut div) = (0.0f32, 0.0f32);
            for (j, solid, grad, w) in sys.row(k) {
                let vij = v_star[i] - v_star[j];
                div += w * vij.dot(grad);
                if solid {
                    g_wall += grad * w;
                } else {
                    g_fluid += grad * w;
                    q += w * grad.length_squared();
                }
            }
            let rho_adv = rhoi + dt * div;
            let d_ii = -(g_fluid * inv_rho2 + g_wall * (inv_rho2 + inv_rho0_2)) * inv_kappa;
            let a_ii =
                dt2 * (d_ii.dot(g_fluid + g_wall) - inv_kappa * mass[i] as f32 * inv_rho2 * q);
            (rho0 - rho_adv, a_ii)
        })
        .collect();
    // Pressures over all particles (solids 0: they are mirrored, not read).
    let mut pres = vec![0.0f32; n];
    for &i in rows {
        pres[i as usize] = settings.warm_start * p.pressure[i as usize].max(0.0);
    }
    let n_rows = m.max(1) as f64;
    // a^p of every row, scattered to the particle index.
    let pressure_acc = |pres: &[f32], ap: &mut Vec<Vec3A>| {
        let rowwise: Vec<Vec3A> = (0..m)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|k| {
                let i = rows[k] as usize;
                let rhoi = rho[i];
                let pi_r = pres[i] / (rhoi * rhoi);
                let pi_wall = pres[i] * (1.0 / (rhoi * rhoi) + inv_rho0_2);
                let mut a = Vec3A::ZERO;
                for (j, solid, grad, w) in sys.row(k) {
                    if solid {
                        a -= grad * (w * pi_wall);
                    } else {
                        let rhoj = rho[j];
                        a -= grad * (w * (pi_r + pres[j] / (rhoj * rhoj)));
                    }
                }
                a * inv_kappa
            })
            .collect();
        for (&i, a) in rows.iter().zip(rowwise) {
            ap[i as usize] = a;
        }
    };
    let mut stats = IisphStats::default();
    let mut ap = vec![Vec3A::ZERO; n];
    pressure_acc(&pres, &mut ap);
    for it in 0..settings.max_iterations {
        // (A p)_i, the Jacobi update and the predicted density error, from the same a^p.
        let updated: Vec<(f32, f32)> = (0..m)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|k| {
                let i = rows[k] as usize;
                let api = ap[i];
                let mut s = 0.0f32;
                for (j, solid, grad, w) in sys.row(k) {
                    if solid {
                        s += w * api.dot(grad);
                    } else {
                        s += w * (api - ap[j]).dot(grad);
                    }
                }
                let a_p = dt2 * s;
                let (source, a_ii) = setup[k];
                // Predicted relative density error: a pressurised particle must land on ρ0
                // (an over-pressurised one, expanding, counts too); one without pressure
                // only must not be compressed (free surface).
                let residual = (a_p - source) / rho0;
                let error = if pres[i] > 0.0 {
                    residual.abs()
                } else {
                    residual.max(0.0)
                };
                let next = if a_ii.abs() > f32::MIN_POSITIVE {
                    (pres[i] + settings.omega * (source - a_p) / a_ii).max(0.0)
                } else {
                    0.0
                };
                (next, error)
            })
            .collect();
        stats.iterations = it + 1;
        stats.density_error = (reduce::sum_f64(m, |k| updated[k].1 as f64) / n_rows) as f32;
        for (&i, u) in rows.iter().zip(&updated) {
            pres[i as usize] = u.0;
        }
        pressure_acc(&pres, &mut ap);
        if stats.iterations >= MIN_ITERATIONS && stats.density_error <= settings.tolerance {
            break;
        }
    }
    for &i in rows {
        let i = i as usize;
        p.pressure[i] = pres[i];
        p.acc[i] += ap[i];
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
        let (mut p, _, per, kernel, fp) = column(layers);
        let settings = IisphSettings::default();
        let dt = 1e-3f32;
        let mut worst_solve = 0.0f32;
        let mut sweeps = 0;
        for _ in 0..500 {
            let nl = brute_force(&p.pos, &p.h, 2.0, &per);
            fluid_density(&mut p, &nl, kernel, &per, fp.rest_density);
            fluid_accelerations(&mut p, &nl, kernel, &per, &fp);
            let st = solve_pressure(&mut p, &nl, kernel, &per, &fp, &settings, dt);
            worst_solve = worst_solve.max(st.density_error);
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
                omega: 0.5,
                warm_start: 0.0,
            };
            let st = solve_pressure(&mut p, &nl, kernel, &per, &fp, &s, 1e-3);
            let pmax = p.pressure.iter().copied().fold(0.0f32, f32::max);
            println!("its {its}: err {:.3e} pmax {pmax:.1}", st.density_error);
        }
    }
}
