//! The `Paper` porous-flow model: \[LAD08\] Eq 3 in its printed sum form, Eq 7 and Eq 8–9 made
//! buildable as docs/design.md §3 says, explicit (Eq 10) and pair-flux limited.
//!
//! - Eq 3 (and the same sum for ∇P^p): ∇A_i = Σ_j V_j A_j ∇_iW_ij over porous neighbours and
//!   the fluid particles touching the body. This sum form is not exact for constants: at a
//!   body surface it gives a spurious ∇P^c of order k_c/h (the trap; see
//!   [`capillary_gradient_sum_form`] and its test).
//! - Eq 7: v^p_i = −(K_i/(φ_i μ)) (∇P^p_i − ∇P^c_i − ρ_f g).
//! - Eq 8–9: mass flows from j to i at rate max(0, v^p_j·(x_i − x_j)/|x_i − x_j|) S_j^β V_j m^p_j
//!   ∇²W_visc(r, h̄) (Müller's viscosity-kernel Laplacian, positive), debited from j; the pair's
//!   net transfer is the difference of the two one-sided rates, so it is antisymmetric.
//! - §4.1–4.2: a fluid particle touching a porous particle acts as porous with φ = 1, V = m/ρ_f,
//!   m^p = m, S = 1 as a donor, and as an S = 0 receiver that grows up to nominal size; its
//!   P^c = 0 and P^p = 0 (free water has no suction), K and μ of its porous neighbours.

use super::constitutive as law;
use super::darcy::FluidArrays;
use super::limiter;
use super::state::{update_pressures, PorousContext, PorousState};
use crate::kernel::viscosity_laplacian;
use crate::reduce;
use glam::Vec3A;
use rayon::prelude::*;

/// What one `Paper` step did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PaperStats {
    /// Mass change of every particle this step (kg), length N; for fixed particles the
    /// change they would have had (their m^p is not changed).
    pub mass_delta: Vec<f64>,
    /// Liquid absorbed from fluid particles (kg).
    pub absorbed: f64,
    /// Liquid emitted into fluid particles (kg).
    pub emitted: f64,
    /// Net liquid given by fixed particles (kg).
    pub boundary_inflow: f64,
    /// Particles whose fluxes were limited.
    pub limited_particles: usize,
}

/// \[LAD08\] Eq 3 as printed: ∇P^c_i = Σ_j V_j P^c_j ∇_iW_ij over porous neighbours (for the
/// trap test and the `Paper` model).
pub fn capillary_gradient_sum_form(ctx: &PorousContext, st: &PorousState) -> Vec<Vec3A> {
    (0..ctx.len())
        .into_par_iter()
        .map(|i| {
            if !ctx.is_porous(i) {
                return Vec3A::ZERO;
            }
            let mut g = [0.0f64; 3];
            for &j in ctx.neighbors.of(i) {
                let j = j as usize;
                if ctx.is_porous(j) {
                    let (xij, r) = ctx.delta(i, j);
                    let gw = ctx.kernel.grad_sym(xij, r, ctx.h[i], ctx.h[j]);
                    let s = st.volume[j] * st.capillary_pressure[j];
                    g[0] += s * gw.x as f64;
                    g[1] += s * gw.y as f64;
                    g[2] += s * gw.z as f64;
                }
            }
            Vec3A::new(g[0] as f32, g[1] as f32, g[2] as f32)
        })
        .collect()
}

/// One explicit `Paper` step over `dt` (s): porous–porous diffusion and exchange with the
/// touching fluid. Updates `st.pore_velocity` (Eq 7, sum form) and the fluid masses.
pub fn step(ctx: &PorousContext, st: &mut PorousState, fluid: FluidArrays, dt: f64) -> PaperStats {
    update_pressures(ctx, st);
    let n = ctx.len();
    let nl = ctx.neighbors;
    let rho = ctx.fluid_density;
    let fmass: &[f64] = fluid.mass;
    // Fluid participants: fluid particles with a porous neighbour.
    let part: Vec<bool> = (0..n)
        .map(|i| {
            ctx.is_porous(i)
                || (ctx.is_fluid(i)
                    && fmass[i] > 0.0
                    && nl.of(i).iter().any(|&j| ctx.is_porous(j as usize)))
        })
        .collect();
    // Per-particle (V, m^p, S, P^c, P^p, K scalar, μ) of participants.
    let props: Vec<[f64; 7]> = (0..n)
        .into_par_iter()
        .map(|i| {
            if ctx.is_porous(i) {
                let m = &ctx.materials[st.material[i] as usize];
                [
                    st.volume[i],
                    st.absorbed_mass[i],
                    st.saturation[i],
                    st.capillary_pressure[i],
                    st.pore_pressure[i],
                    st.permeability[i].mean(),
                    m.liquid_viscosity,
                ]
            } else if part[i] {
                let (mut k, mut mu, mut c) = (0.0, 0.0, 0.0);
                for &j in nl.of(i) {
                    let j = j as usize;
                    if ctx.is_porous(j) {
                        k += st.permeability[j].mean();
                        mu += ctx.materials[st.material[j] as usize].liquid_viscosity;
                        c += 1.0;
                    }
                }
                [fmass[i] / rho, fmass[i], 1.0, 0.0, 0.0, k / c, mu / c]
            } else {
                [0.0; 7]
            }
        })
        .collect();
    // Eq 3 sum form for ∇P^c and ∇P^p, then Eq 7.
    let vp: Vec<Vec3A> = (0..n)
        .into_par_iter()
        .map(|i| {
            if !part[i] {
                return Vec3A::ZERO;
            }
            let (mut gc, mut gp) = (Vec3A::ZERO, Vec3A::ZERO);
            for &j in nl.of(i) {
                let j = j as usize;
                if !part[j] {
                    continue;
                }
                let (xij, r) = ctx.delta(i, j);
                let gw = ctx.kernel.grad_sym(xij, r, ctx.h[i], ctx.h[j]);
                gc += gw * (props[j][0] * props[j][3]) as f32;
                gp += gw * (props[j][0] * props[j][4]) as f32;
            }
            let drive = gp - gc - ctx.gravity * rho as f32;
            let phi = if ctx.is_porous(i) {
                st.porosity[i]
            } else {
                1.0
            };
            let scale = -1.0 / (phi * props[i][6]);
            if ctx.is_porous(i) {
                st.permeability[i].apply(drive) * scale as f32
            } else {
                drive * (props[i][5] * scale) as f32
            }
        })
        .collect();
    for i in 0..n {
        if ctx.is_porous(i) {
            st.pore_velocity[i] = vp[i];
        }
    }
    let beta: Vec<f64> = (0..n)
        .map(|i| {
            if ctx.is_porous(i) {
                ctx.materials[st.material[i] as usize].relative_permeability_exponent
            } else {
                1.0
            }
        })
        .collect();
    // Donor factor S_a^β V_a m^p_a of Eq 8–9, once per particle (k_r is a power law).
    let donor: Vec<f64> = (0..n)
        .map(|a| law::relative_permeability(props[a][2], beta[a]) * props[a][0] * props[a][1])
        .collect();
    // One-sided rate D_{a→b} of Eq 8–9 made buildable.
    let one_sided = |a: usize, b: usize, r: f32, lap: f64| -> f64 {
        let x_ab = ctx.periodic.delta(ctx.pos[b], ctx.pos[a]);
        let d = (vp[a].dot(x_ab) / r).max(0.0) as f64;
        if d == 0.0 {
            return 0.0;
        }
        d * donor[a] * lap
    };
    let flow = limiter::per_edge(nl, |i, j| {
        if !part[i] || !part[j] || (ctx.is_fluid(i) && ctx.is_fluid(j)) {
            return 0.0;
        }
        let r = ctx.delta(i, j).1;
        let hbar = 0.5 * (ctx.h[i] + ctx.h[j]);
        let lap = viscosity_laplacian(r, hbar) as f64;
        dt * (one_sided(i, j, r, lap) - one_sided(j, i, r, lap))
    });
    let bounds: Vec<(f64, f64, f64)> = (0..n)
        .map(|i| {
            if ctx.is_fluid(i) {
                (fmass[i], 0.0, fmass[i].max(fluid.nominal_mass))
            } else if ctx.is_porous(i) && st.fixed[i] {
                (st.absorbed_mass[i], f64::NEG_INFINITY, f64::INFINITY)
            } else if ctx.is_porous(i) {
                (st.absorbed_mass[i], 0.0, st.capacity(i, rho))
            } else {
                (0.0, 0.0, 0.0)
            }
        })
        .collect();
    let mass: Vec<f64> = bounds.iter().map(|b| b.0).collect();
    let lo: Vec<f64> = bounds.iter().map(|b| b.1).collect();
    let hi: Vec<f64> = bounds.iter().map(|b| b.2).collect();
    let lim = limiter::limit(nl, &flow, &mass, &lo, &hi);
    let dm = limiter::apply(nl, &flow, &lim.factor);
    let mut stats = PaperStats {
        limited_particles: lim.limited_particles,
        ..Default::default()
    };
    stats.absorbed = -reduce::sum_f64(n, |i| if ctx.is_fluid(i) { dm[i].min(0.0) } else { 0.0 });
    stats.emitted = reduce::sum_f64(n, |i| if ctx.is_fluid(i) { dm[i].max(0.0) } else { 0.0 });
    stats.boundary_inflow = -reduce::sum_f64(n, |i| {
        if ctx.is_porous(i) && st.fixed[i] {
            dm[i]
        } else {
            0.0
        }
    });
    for i in 0..n {
        if ctx.is_fluid(i) {
            fluid.mass[i] += dm[i];
        } else if ctx.is_porous(i) && !st.fixed[i] {
            st.absorbed_mass[i] += dm[i];
        } else if ctx.is_porous(i) {
            st.fixed_given[i] -= dm[i];
        }
    }
    update_pressures(ctx, st);
    stats.mass_delta = dm;
    stats
}
