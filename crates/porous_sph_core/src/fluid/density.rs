//! SPH density and solid volumes.

use crate::kernel::Kernel;
use crate::neighbors::NeighborList;
use crate::periodic::Periodicity;
use crate::state::ParticleArrays;
use rayon::prelude::*;

/// Solid particle volumes V_b = min(1 / Σ_k W_bk, V_lattice) over solid neighbours k including
/// b itself [AIS12] Eq. 4. A wall sampled more densely than the lattice gets smaller volumes,
/// so its contribution to the fluid's density does not depend on how it was sampled. The cap
/// `max_volume` (the lattice volume 1/Σ_lattice W) matters for walls several layers thick:
/// their surface layer sees only a half space of wall neighbours, and the plain [AIS12] volume
/// would be ~1.6× too large there, which measured a 4 % density excess in the fluid next to it.
/// Fluid entries are left unchanged.
pub fn solid_volumes(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    kernel: Kernel,
    per: &Periodicity,
    max_volume: f32,
) {
    solid_volumes_where(p, nl, kernel, per, max_volume, &[]);
}

/// [`solid_volumes`] of the solids with `only[i]` set (empty: every solid); the other
/// entries are left unchanged.
pub fn solid_volumes_where(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    kernel: Kernel,
    per: &Periodicity,
    max_volume: f32,
    only: &[bool],
) {
    let (pos, h, phase) = (&p.pos, &p.h, &p.phase);
    p.volume.par_iter_mut().enumerate().for_each(|(i, v)| {
        if !phase[i].is_solid() || only.get(i) == Some(&false) {
            return;
        }
        let mut sum = kernel.w(0.0, h[i]);
        for &j in nl.of(i) {
            let j = j as usize;
            if phase[j].is_solid() {
                let d = per.delta(pos[i], pos[j]);
                sum += kernel.w_sym(d.length(), h[i], h[j]);
            }
        }
        *v = (1.0 / sum).min(max_volume);
    });
}

/// Fluid density by summation: ρ_i = Σ_j m_j W_ij over fluid (self included) plus
/// Σ_b ρ0 V_b W_ib over solids ([LAD08] Eq. 1 with [AIS12] Eq. 6), and fluid volumes m/ρ.
/// Solid entries get ρ0 (the density the fluid sees at a wall).
pub fn fluid_density(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    kernel: Kernel,
    per: &Periodicity,
    rho0: f32,
) {
    let (pos, h, phase, mass, vol) = (&p.pos, &p.h, &p.phase, &p.mass, &p.volume);
    p.density.par_iter_mut().enumerate().for_each(|(i, rho)| {
        if phase[i].is_solid() {
            *rho = rho0;
            return;
        }
        let mut sum = mass[i] as f32 * kernel.w(0.0, h[i]);
        for &j in nl.of(i) {
            let j = j as usize;
            let w = kernel.w_sym(per.delta(pos[i], pos[j]).length(), h[i], h[j]);
            if phase[j].is_solid() {
                sum += rho0 * vol[j] * w;
            } else {
                sum += mass[j] as f32 * w;
            }
        }
        *rho = sum;
    });
    let (phase, mass, density) = (&p.phase, &p.mass, &p.density);
    p.volume.par_iter_mut().enumerate().for_each(|(i, v)| {
        if !phase[i].is_solid() {
            *v = mass[i] as f32 / density[i];
        }
    });
}
