//! Accelerations of fluid particles: pressure, viscosity, cohesion and gravity.

use super::{FluidParams, R2_SOFTENING};
use crate::kernel::Kernel;
use crate::neighbors::NeighborList;
use crate::periodic::Periodicity;
use crate::phase::DynamicsKind;
use crate::state::ParticleArrays;
use glam::Vec3A;
use rayon::prelude::*;

/// Which terms [`add_pair_accelerations`] sums.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PairTerms {
    /// The pressure terms (weakly compressible; the incompressible solve supplies its own).
    pub pressure: bool,
    /// Viscosity (artificial and laminar, wall friction, no-slip) and cohesion.
    pub non_pressure: bool,
}

/// Body forces: `acc` = gravity for every [`DynamicsKind::Free`] particle, zero for the others
/// (the first pass of a substep's forces; later passes add to `acc`).
pub fn body_accelerations(p: &mut ParticleArrays, gravity: Vec3A) {
    let dynamics = &p.dynamics;
    p.acc.par_iter_mut().enumerate().for_each(|(i, acc)| {
        *acc = if dynamics[i] == DynamicsKind::Free {
            gravity
        } else {
            Vec3A::ZERO
        };
    });
}

/// Adds the pair accelerations of every fluid particle to `acc` (solids unchanged), the
/// chosen [`PairTerms`] in one neighbour pass:
/// - pressure, symmetric form a_i −= (1/κ) Σ_j m_j (p_i/ρ_i² + p_j/ρ_j²) ∇_iW_ij
///   (momentum-conserving; κ the lattice factor of [`FluidParams::lattice_factor`]),
///   walls with m_b = ρ0 V_b and their extrapolated pressure ([AIS12], [AHA12]);
/// - Monaghan artificial viscosity Π_ij = −α c̄ h̄ (v_ij·x_ij)/(ρ̄ (r² + 0.01 h̄²)) for
///   approaching pairs [Mon92];
/// - Morris laminar viscosity a_i += Σ_j m_j ν (1/ρ_i + 1/ρ_j) (x_ij·∇_iW_ij)/(r² + 0.01 h̄²) v_ij
///   [MFZ97] Eq. 8 (ν divided by the lattice factor κ of the operator), against walls with the
///   ghost velocity when `no_slip`;
/// - cohesion a_i −= κ Σ_j V_j x_ij W_ij [BT07] Eq. 13 (with V_j = m_j/ρ_j).
///
/// The sum is taken from zero and then added to `acc`, so body forces set before (and user
/// forces) change nothing in it. Pressure and the other terms share one pass because the
/// neighbour traversal and the kernel gradient are most of the cost (the forces are 58 % of a
/// substep of the T2 dam break).
pub fn add_pair_accelerations(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    kernel: Kernel,
    per: &Periodicity,
    fp: &FluidParams,
    terms: PairTerms,
) {
    let (pos, vel, h, phase, mass, rho, pres, vol, wall_vel) = (
        &p.pos,
        &p.vel,
        &p.h,
        &p.phase,
        &p.mass,
        &p.density,
        &p.pressure,
        &p.volume,
        &p.wall_vel,
    );
    let rho0 = fp.rest_density;
    let c = fp.sound_speed;
    let alpha = fp.artificial_viscosity;
    let alpha_b = fp.boundary_friction;
    let nu = fp.kinematic_viscosity / fp.lattice_factor;
    let with_pressure = terms.pressure;
    let inv_kappa = 1.0 / fp.lattice_factor;
    let (alpha, alpha_b, nu, kappa) = if terms.non_pressure {
        (alpha, alpha_b, nu, fp.cohesion)
    } else {
        (0.0, 0.0, 0.0, 0.0)
    };
    let rho0_wall_inv2 = 1.0 / (rho0 * rho0);
    p.acc.par_iter_mut().enumerate().for_each(|(i, acc)| {
        if phase[i].is_solid() {
            return;
        }
        let (xi, vi, hi, rhoi) = (pos[i], vel[i], h[i], rho[i]);
        let pi_r = pres[i] / (rhoi * rhoi);
        let mut a = Vec3A::ZERO;
        for &j in nl.of(i) {
            let j = j as usize;
            let d = per.delta(xi, pos[j]);
            let r2 = d.length_squared();
            let r = r2.sqrt();
            let hj = h[j];
            let grad = kernel.grad_sym(d, r, hi, hj);
            let hbar = 0.5 * (hi + hj);
            let soft = r2 + R2_SOFTENING * hbar * hbar;
            if phase[j].is_solid() {
                let mb = rho0 * vol[j];
                if with_pressure {
                    a -= wall_pressure_term(grad, inv_kappa * mb, pi_r, pres[j] * rho0_wall_inv2);
                }
                let vib = vi - vel[j];
                let vr = vib.dot(d);
                if alpha_b > 0.0 && vr < 0.0 {
                    a -= wall_friction_term(grad, mb, alpha_b * c, hbar * vr / soft, rhoi, rho0);
                }
                if fp.no_slip && nu > 0.0 {
                    a += no_slip_term(vi - wall_vel[j], mb * nu, rhoi, rho0, d.dot(grad), soft);
                }
            } else {
                let mj = mass[j] as f32;
                let rhoj = rho[j];
                if with_pressure {
                    a -= grad * (inv_kappa * mj * (pi_r + pres[j] / (rhoj * rhoj)));
                }
                let vij = vi - vel[j];
                let vr = vij.dot(d);
                if alpha > 0.0 && vr < 0.0 {
                    let mu = hbar * vr / soft;
                    let pi_ij = -alpha * c * mu / (0.5 * (rhoi + rhoj));
                    a -= grad * (mj * pi_ij);
                }
                if nu > 0.0 {
                    a += vij * (mj * nu * (1.0 / rhoi + 1.0 / rhoj) * d.dot(grad) / soft);
                }
                if kappa > 0.0 {
                    a -= d * (kappa * mj / rhoj * kernel.w_sym(r, hi, hj));
                }
            }
        }
        *acc += a;
    });
}

/// Pressure term of a fluid particle against a wall or solid particle b ([AIS12] Eq. 10):
/// ∇W_ib (m_b/κ)(p_i/ρ_i² + p_b/ρ0²), subtracted from a_i. One function for the fluid's pass
/// and the solids' reaction, so that both evaluate the same rounding.
#[inline(always)]
fn wall_pressure_term(grad: Vec3A, mb_over_kappa: f32, pi_r: f32, pb_r: f32) -> Vec3A {
    grad * (mb_over_kappa * (pi_r + pb_r))
}

/// Monaghan wall friction of an approaching fluid–solid pair, ∇W_ib m_b Π_ib with
/// Π_ib = −α_b c μ_ib / ρ̄ ([AIS12] Eq. 13), subtracted from a_i.
#[inline(always)]
fn wall_friction_term(grad: Vec3A, mb: f32, alpha_c: f32, mu: f32, rhoi: f32, rho0: f32) -> Vec3A {
    let pi_ij = -alpha_c * mu / (0.5 * (rhoi + rho0));
    grad * (mb * pi_ij)
}

/// Morris no-slip term against a wall's ghost velocity ([AHA12] Eq. 23), added to a_i.
#[inline(always)]
fn no_slip_term(vg: Vec3A, mb_nu: f32, rhoi: f32, rho0: f32, x_grad: f32, soft: f32) -> Vec3A {
    vg * (mb_nu * (1.0 / rhoi + 1.0 / rho0) * x_grad / soft)
}

/// Two-way coupling ([AIS12] §4, Eq. 11 and 14): every [`DynamicsKind::Free`] solid particle b
/// gets the reaction of the fluid–wall forces the fluid particles feel from it,
/// a_b += −(1/m_b) Σ_f m_f a_{f←b}, with the same terms (and the same rounding of each term)
/// as [`add_pair_accelerations`] for the same [`PairTerms`]. Fluid plus free solids then
/// exchange momentum with equal and opposite forces (their sum is zero to f32 round-off of
/// the two summation orders). Fixed and kinematic solids are walls of infinite mass.
/// `inertia` (kg, by slot; empty, or 0 for a slot, means its mass) is what the reaction
/// accelerates: a soaked porous particle's dry plus absorbed mass ([LAD08] Eq 11).
pub fn add_solid_reactions(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    kernel: Kernel,
    per: &Periodicity,
    fp: &FluidParams,
    terms: PairTerms,
    inertia: &[f64],
) {
    let (pos, vel, h, phase, mass, rho, pres, vol, wall_vel, dynamics) = (
        &p.pos,
        &p.vel,
        &p.h,
        &p.phase,
        &p.mass,
        &p.density,
        &p.pressure,
        &p.volume,
        &p.wall_vel,
        &p.dynamics,
    );
    let rho0 = fp.rest_density;
    let c = fp.sound_speed;
    let inv_kappa = 1.0 / fp.lattice_factor;
    let nu = fp.kinematic_viscosity / fp.lattice_factor;
    let (alpha_b, nu) = if terms.non_pressure {
        (fp.boundary_friction, nu)
    } else {
        (0.0, 0.0)
    };
    let rho0_wall_inv2 = 1.0 / (rho0 * rho0);
    p.acc.par_iter_mut().enumerate().for_each(|(b, acc)| {
        if !phase[b].is_solid() || dynamics[b] != DynamicsKind::Free || nl.len() <= b {
            return;
        }
        let (xb, hb) = (pos[b], h[b]);
        let mb = rho0 * vol[b];
        let pb_r = pres[b] * rho0_wall_inv2;
        let mut force = Vec3A::ZERO;
        for &f in nl.of(b) {
            let f = f as usize;
            if phase[f].is_solid() {
                continue;
            }
            // Exactly the fluid's view of the pair: d = x_f − x_b, ∇_f W_fb.
            let d = per.delta(pos[f], xb);
            let r2 = d.length_squared();
            let r = r2.sqrt();
            let hf = h[f];
            let grad = kernel.grad_sym(d, r, hf, hb);
            let hbar = 0.5 * (hf + hb);
            let soft = r2 + R2_SOFTENING * hbar * hbar;
            let (vf, rhof) = (vel[f], rho[f]);
            let mut a = Vec3A::ZERO;
            if terms.pressure {
                let pf_r = pres[f] / (rhof * rhof);
                a -= wall_pressure_term(grad, inv_kappa * mb, pf_r, pb_r);
            }
            let vr = (vf - vel[b]).dot(d);
            if alpha_b > 0.0 && vr < 0.0 {
                a -= wall_friction_term(grad, mb, alpha_b * c, hbar * vr / soft, rhof, rho0);
            }
            if fp.no_slip && nu > 0.0 {
                a += no_slip_term(vf - wall_vel[b], mb * nu, rhof, rho0, d.dot(grad), soft);
            }
            force -= a * (mass[f] as f32);
        }
        let m = match inertia.get(b) {
            Some(&m) if m > 0.0 => m,
            _ => mass[b],
        };
        *acc += force / (m as f32);
    });
}

/// Every fluid force of a substep in one call: [`body_accelerations`] (gravity) then
/// [`add_pair_accelerations`] with the pressure terms for the weakly compressible solver and
/// without them for [`super::PressureSolver::Incompressible`], whose pressure acceleration
/// comes from [`super::incompressible::solve_pressure`] (which needs the others in `acc`).
pub fn fluid_accelerations(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    kernel: Kernel,
    per: &Periodicity,
    fp: &FluidParams,
) {
    body_accelerations(p, fp.gravity);
    let terms = PairTerms {
        pressure: fp.pressure_solver.is_wcsph(),
        non_pressure: true,
    };
    add_pair_accelerations(p, nl, kernel, per, fp, terms);
}
