//! The elastic force pass: deformation gradients, stresses, and the energy-consistent SPH
//! force with hourglass control.
//!
//! Derivation (total Lagrangian, [BIT09] §3–4 and [Gan15] §2): the discrete elastic energy is
//! E = Σ_k V0_k Ψ(F_k) with F_k = Σ_j x_kj ⊗ c_kj, c_kj = V0_j L_k ∇W_kj. Its derivative with
//! respect to x_a, using dF_k = Σ_j (dx_j − dx_k) ⊗ c_kj, P_k = ∂Ψ/∂F_k and the rest
//! relation c_ka = −V0_a L_k ∇W_ak, is
//!
//!   f_a = −∂E/∂x_a = Σ_j V0_a V0_j (P_a L_a + P_j L_j) ∇W_aj,
//!
//! the symmetric pair form of [BIT09] §4 (f_i = −Σ_j (f_ij − f_ji) with f_ji = −V0_i V0_j P_i L_i ∇W_ij,
//! their P_i = R_i σ_i for the corotated model) with the Bonet–Lok-corrected gradient. Each
//! pair term is antisymmetric under a ↔ j, so Σ_a f_a = 0 (linear momentum, to round-off);
//! Σ_a x_a × f_a is the axial vector of Σ_k V0_k F_k P_kᵀ's antisymmetric part, which is zero
//! for every model here (F Pᵀ = R S σ Rᵀ with S, σ commuting for the corotated law,
//! μ(FFᵀ − I) + λ ln J I for Neo-Hookean, J σ_v for Kelvin–Voigt), so angular momentum is
//! conserved too; a rigid motion gives F = R, ε = 0, P = 0 and no force.
//!
//! Implementation, for any rest coefficients c (the derivation above holds for every F that
//! is linear in the positions, F_k = Σ_j x_kj ⊗ c_kj, so also for the quadratic fit of
//! [`super::rest::GradientCorrection::Quadratic`]): P_a per particle (f64 stress, stored
//! f32), then f_a = V0_a P_a s_a − Σ_j P_j (V0_j c_ja) + f_a^HG with s_a = Σ_j c_aj and the
//! reverse coefficients V0_j c_ja precomputed at rest. Both passes are rayon maps over particles, each summing its own
//! neighbours in a fixed order: the result does not depend on the thread count.

use super::clamp::ClampMirror;
use super::deformation::{deformation_gradient, deformation_gradient_and_rate};
use super::hourglass;
use super::material::{ElasticMaterial, ElasticModel};
use super::rest::RestState;
use super::stress::{corotated, kelvin_voigt, neo_hookean, Lame};
use glam::{DMat3, Mat3A, Vec3A};
use rayon::prelude::*;
use std::fmt;

/// Why an elastic force pass failed.
#[derive(Debug, Clone, PartialEq)]
pub enum ElasticError {
    /// A per-particle slice has a different length from the rest state.
    LengthMismatch {
        /// Which slice.
        what: &'static str,
        /// The rest state's particle count.
        expected: usize,
        /// Its length.
        got: usize,
    },
    /// det F ≤ 0 under the Neo-Hookean model (the lowest such particle index is reported).
    Inverted {
        /// Particle index (in the rest state's order).
        particle: usize,
        /// Its det F.
        det_f: f64,
    },
    /// F or the stress is not finite (an exploding body).
    NonFinite {
        /// Particle index.
        particle: usize,
    },
}

impl ElasticError {
    fn particle(&self) -> usize {
        match self {
            Self::Inverted { particle, .. } | Self::NonFinite { particle } => *particle,
            Self::LengthMismatch { .. } => 0,
        }
    }
}

impl fmt::Display for ElasticError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::LengthMismatch {
                what,
                expected,
                got,
            } => write!(
                f,
                "elastic forces: {what} has {got} entries, the rest state {expected}"
            ),
            Self::Inverted { particle, det_f } => write!(
                f,
                "elastic forces: particle {particle} is inverted (det F = {det_f:.3e} <= 0) \
                 in the stress stage"
            ),
            Self::NonFinite { particle } => write!(
                f,
                "elastic forces: particle {particle} has a non-finite deformation gradient \
                 or stress (exploding body) in the stress stage"
            ),
        }
    }
}

impl std::error::Error for ElasticError {}

/// Per-particle buffers of the force pass, reused between calls.
#[derive(Debug, Clone, Default)]
pub struct ElasticScratch {
    /// Deformation gradient F_i (dimensionless).
    pub deformation: Vec<Mat3A>,
    /// First Piola stress P_i (Pa), elastic plus viscous (minus the pore term when given).
    pub stress: Vec<Mat3A>,
    /// Pore term η_i p_i (Pa) of [LAD08] Eq. 12 per particle: the Biot coefficient times the
    /// pore pressure (P^w in the Darcy model, k_p S in the paper's). Empty: none. Read by
    /// [`compute_stresses`]: the total stress is σ = σ' − η p I, i.e. P = P'(F) − η p cof F
    /// (cof F = J F⁻ᵀ, the Piola transform of the isotropic pore stress), so a uniform pore
    /// pressure swells a free body by ΔV/V = 3(1 − 2ν) η p / E (small strain).
    pub pore_term: Vec<f32>,
    /// E(S)/E per particle ([`ElasticMaterial::wet_modulus_factor`]; a soaked skeleton's
    /// modulus). Empty: 1 everywhere. Scales the constitutive stress (not the Kelvin–Voigt
    /// viscosity or the pore term) and, pair-averaged, the hourglass force.
    pub modulus_scale: Vec<f32>,
    /// Particles held rigid by a clamp ([`ClampMirror`]): their stress is not part of the
    /// body's energy (set to zero after F is computed) and no hourglass pair joins two of
    /// them. Empty: none. Set by [`clamped_elastic_forces`].
    pub rigid: Vec<bool>,
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), ElasticError> {
    if expected == got {
        Ok(())
    } else {
        Err(ElasticError::LengthMismatch {
            what,
            expected,
            got,
        })
    }
}

/// First Piola stress P_i (Pa) of one particle from its F and Ḟ.
#[inline]
fn particle_stress(
    mat: &ElasticMaterial,
    lame: Lame,
    f: DMat3,
    f_dot: Option<DMat3>,
    i: usize,
    scale: f64,
) -> Result<DMat3, ElasticError> {
    let (p, r) = match mat.model {
        ElasticModel::Corotated => corotated(f, lame),
        ElasticModel::NeoHookean => {
            let p = neo_hookean(f, lame).ok_or(ElasticError::Inverted {
                particle: i,
                det_f: f.determinant(),
            })?;
            (p, DMat3::IDENTITY)
        }
    };
    // Both Lamé constants scale with E(S)/E, and P is linear in them in both models.
    let p = p * scale;
    let p = match f_dot {
        Some(fd) => {
            let r = if mat.model == ElasticModel::NeoHookean
                && f.determinant() <= super::stress::KV_MIN_DET
            {
                super::polar::polar_rotation(f)
            } else {
                r
            };
            p + kelvin_voigt(f, fd, mat.damping, r)
        }
        None => p,
    };
    if p.is_finite() {
        Ok(p)
    } else {
        Err(ElasticError::NonFinite { particle: i })
    }
}

/// Stage 1: F_i and P_i of every particle into `scratch`.
pub fn compute_stresses(
    rest: &RestState,
    mat: &ElasticMaterial,
    pos: &[Vec3A],
    vel: &[Vec3A],
    scratch: &mut ElasticScratch,
) -> Result<(), ElasticError> {
    let n = rest.len();
    check_len("positions", n, pos.len())?;
    check_len("velocities", n, vel.len())?;
    if !scratch.pore_term.is_empty() {
        check_len("pore terms", n, scratch.pore_term.len())?;
    }
    if !scratch.modulus_scale.is_empty() {
        check_len("modulus scales", n, scratch.modulus_scale.len())?;
    }
    if !scratch.rigid.is_empty() {
        check_len("rigid flags", n, scratch.rigid.len())?;
    }
    scratch.deformation.resize(n, Mat3A::IDENTITY);
    scratch.stress.resize(n, Mat3A::ZERO);
    let pore = std::mem::take(&mut scratch.pore_term);
    let scales = std::mem::take(&mut scratch.modulus_scale);
    let rigid = std::mem::take(&mut scratch.rigid);
    let lame = Lame {
        mu: mat.shear_modulus(),
        lambda: mat.lame_lambda(),
    };
    let damped = mat.damping > 0.0;
    let err = scratch
        .deformation
        .par_iter_mut()
        .zip(scratch.stress.par_iter_mut())
        .enumerate()
        .filter_map(|(i, (f_out, b_out))| {
            let (f, fd) = if damped {
                let (f, fd) = deformation_gradient_and_rate(rest, pos, vel, i);
                (f, Some(fd))
            } else {
                (deformation_gradient(rest, pos, i), None)
            };
            *f_out = f;
            if rigid.get(i).copied().unwrap_or(false) {
                *b_out = Mat3A::ZERO;
                return None;
            }
            let f64m = glam::Mat3::from(f).as_dmat3();
            if !f64m.is_finite() {
                *b_out = Mat3A::ZERO;
                return Some(ElasticError::NonFinite { particle: i });
            }
            let fd64 = fd.map(|m| glam::Mat3::from(m).as_dmat3());
            let scale = scales.get(i).map_or(1.0, |&s| f64::from(s));
            match particle_stress(mat, lame, f64m, fd64, i, scale) {
                Ok(p) => {
                    let p = match pore.get(i) {
                        Some(&eta_p) if eta_p != 0.0 => {
                            // cof F = J F⁻ᵀ (Eq 12's −η p I in the reference configuration).
                            let cof = f64m.inverse().transpose() * f64m.determinant();
                            p - cof * f64::from(eta_p)
                        }
                        _ => p,
                    };
                    *b_out = Mat3A::from(p.as_mat3());
                    None
                }
                Err(e) => {
                    *b_out = Mat3A::ZERO;
                    Some(e)
                }
            }
        })
        .min_by_key(ElasticError::particle);
    scratch.pore_term = pore;
    scratch.modulus_scale = scales;
    scratch.rigid = rigid;
    match err {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Stage 2: the forces (N) from the stresses of stage 1, hourglass control included.
pub fn assemble_forces(
    rest: &RestState,
    mat: &ElasticMaterial,
    pos: &[Vec3A],
    scratch: &ElasticScratch,
    forces: &mut [Vec3A],
) -> Result<(), ElasticError> {
    let n = rest.len();
    check_len("positions", n, pos.len())?;
    check_len("forces", n, forces.len())?;
    let per = &rest.periodic;
    let (fs, ps) = (&scratch.deformation, &scratch.stress);
    // α E (Pa), the scale of [Gan15]'s pair force.
    let hg = (mat.hourglass * mat.youngs_modulus) as f32;
    forces.par_iter_mut().enumerate().for_each(|(a, out)| {
        let (xa, fa) = (pos[a], &fs[a]);
        let elastic = ps[a] * rest.coeff_sum[a];
        let mut hgf = Vec3A::ZERO;
        let mut reverse = Vec3A::ZERO;
        let scale_of = |i: usize| scratch.modulus_scale.get(i).copied().unwrap_or(1.0);
        let rigid = |i: usize| scratch.rigid.get(i).copied().unwrap_or(false);
        for k in rest.range(a) {
            let j = rest.neighbors[k] as usize;
            reverse += ps[j] * rest.reverse_coeff[k];
            if hg > 0.0 && !(rigid(a) && rigid(j)) {
                // The pair's mean E(S)/E keeps the pair force antisymmetric.
                let hg = hg * 0.5 * (scale_of(a) + scale_of(j));
                let xaj = per.delta(pos[j], xa);
                hgf += hourglass::pair_force(
                    fa,
                    &fs[j],
                    xaj,
                    rest.rest_offset[k],
                    rest.hourglass_weight[k],
                    hg,
                );
            }
        }
        *out = (elastic + hgf) * rest.volume[a] as f32 - reverse;
    });
    Ok(())
}

/// [`elastic_forces`] of a body with a clamp that imposes its face ([`ClampMirror`]): the
/// clamp's ghosts are placed in `pos` and `vel` (overwritten there), the clamped particles'
/// stresses leave the energy (a clamp is rigid: E = Σ over free particles of V0 Ψ(F), F of the
/// particles near the face read through the ghosts), and each ghost's force, −∂E/∂x_g, goes
/// to the free particles it reflects (x_g = X_g − Σ_s w_s (x_s − X_s), so
/// ∂E/∂x_s gains −w_s ∂E/∂x_g). The forces stay those of an energy: the stepping is as
/// stable as without a clamp. The clamped particles' own forces are the clamp's reaction.
pub fn clamped_elastic_forces(
    rest: &RestState,
    mat: &ElasticMaterial,
    clamp: &ClampMirror,
    pos: &mut [Vec3A],
    vel: &mut [Vec3A],
    scratch: &mut ElasticScratch,
    forces: &mut [Vec3A],
) -> Result<(), ElasticError> {
    check_len("positions", rest.len(), pos.len())?;
    clamp.apply(&rest.periodic, pos, vel);
    clamp.rigid_flags(&mut scratch.rigid);
    elastic_forces(rest, mat, pos, vel, scratch, forces)?;
    clamp.transfer(forces);
    Ok(())
}

/// Elastic forces f_i (N) on every particle of `rest` at positions `pos` (m) and velocities
/// `vel` (m/s): [`compute_stresses`] then [`assemble_forces`]. Fails with the lowest-index
/// inverted (Neo-Hookean, det F ≤ 0) or non-finite particle; `forces` is then unchanged.
/// `mat` is expected to have passed [`ElasticMaterial::validate`]; a stable explicit step is
/// at most [`ElasticMaterial::max_time_step`].
pub fn elastic_forces(
    rest: &RestState,
    mat: &ElasticMaterial,
    pos: &[Vec3A],
    vel: &[Vec3A],
    scratch: &mut ElasticScratch,
    forces: &mut [Vec3A],
) -> Result<(), ElasticError> {
    compute_stresses(rest, mat, pos, vel, scratch)?;
    assemble_forces(rest, mat, pos, scratch, forces)
}

/// Elastic energy Σ_i V0_i Ψ(F_i) (J) of the constitutive model (the hourglass term's own
/// energy is not included), summed in index order.
pub fn elastic_energy(rest: &RestState, mat: &ElasticMaterial, pos: &[Vec3A]) -> f64 {
    let (mu, lambda) = (mat.shear_modulus(), mat.lame_lambda());
    let psi: Vec<f64> = (0..rest.len())
        .into_par_iter()
        .map(|i| {
            let f = glam::Mat3::from(deformation_gradient(rest, pos, i)).as_dmat3();
            let v = rest.volume[i];
            match mat.model {
                ElasticModel::Corotated => {
                    let r = super::polar::polar_rotation(f);
                    let s = r.transpose() * f;
                    let e = (s + s.transpose()) * 0.5 - DMat3::IDENTITY;
                    let ee: f64 = e.to_cols_array().iter().map(|x| x * x).sum();
                    let tr = e.x_axis.x + e.y_axis.y + e.z_axis.z;
                    v * (mu * ee + 0.5 * lambda * tr * tr)
                }
                ElasticModel::NeoHookean => {
                    let j = f.determinant();
                    let i1: f64 = f.to_cols_array().iter().map(|x| x * x).sum();
                    let lj = j.ln();
                    v * (0.5 * mu * (i1 - 3.0) - mu * lj + 0.5 * lambda * lj * lj)
                }
            }
        })
        .collect();
    psi.iter().sum()
}
