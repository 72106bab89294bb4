//! Fluid–porous exchange of the `Darcy` model: absorption (§4.1) and emission into touching fluid
//! (§4.2) through the same two-point flux as inside the body, explicit every fluid substep,
//! flux-limited, with a no-overshoot limit (module docs of [`crate::porous`]).
//!
//! A fluid particle f in contact with porous particle p has Ψ_f = P_f − ρ_f g·x_f (its SPH
//! pressure; free water has no suction), volume V_f = m_f/ρ_f, and takes p's permeability and
//! viscosity. k_r = 1 when the fluid gives, S_p^β when p gives. Bounds: a fluid particle keeps
//! 0 ≤ m_f ≤ max(m_f, nominal) (it grows up to nominal size, §4.2); a porous particle keeps
//! 0 ≤ m^p ≤ (1 + MAX_OVERFILL) ρ_f φV and, no-overshoot, its Ψ never crosses that of the
//! fluid it exchanges with (its mass stays between ρ_f φV S(Ψ_lowest receiver) and
//! ρ_f φV S(Ψ_highest donor)). Fixed particles are unbounded reservoirs; what they give is
//! reported as boundary inflow.

use super::constitutive as law;
use super::limiter;
use super::state::{transmissibility, update_pressures, PorousContext, PorousState};
use crate::reduce;
use glam::Vec3A;
use rayon::prelude::*;

/// What one fluid–porous exchange did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FluidExchange {
    /// Mass change of every fluid particle (kg), length N (zero for other phases); already
    /// added to the fluid masses.
    pub fluid_mass_delta: Vec<f64>,
    /// Momentum change of every fluid particle (kg·m/s), length N: −(mass given)·v_f +
    /// Σ(mass received)·v_solid. New velocity = (m_old v_old + Δp) / m_new.
    pub fluid_momentum_delta: Vec<[f64; 3]>,
    /// Liquid absorbed from fluid particles this call (kg).
    pub absorbed: f64,
    /// Liquid emitted into fluid particles this call (kg), including delivered seepage.
    pub emitted: f64,
    /// Net liquid given by fixed porous particles (kg; negative when they took liquid).
    pub boundary_inflow: f64,
    /// Momentum carried into each body by absorbed liquid, Σ Δm v_fluid (kg·m/s), sorted by body.
    pub body_momentum: Vec<(u32, [f64; 3])>,
    /// Liquid every porous particle received from fluid particles (kg), length N (zero for
    /// other phases); with [`Self::porous_momentum_in`] it sets a free particle's new velocity
    /// ([LAD08] Eq 11: the absorbed liquid's momentum goes to the body).
    pub porous_received: Vec<f64>,
    /// Momentum Σ Δm v_fluid the liquid received by every porous particle carried (kg·m/s),
    /// length N.
    pub porous_momentum_in: Vec<[f64; 3]>,
    /// Particles whose fluxes were scaled down.
    pub limited_particles: usize,
}

/// Read/write view of the fluid arrays used by the exchange.
#[derive(Debug)]
pub struct FluidArrays<'a> {
    /// Fluid particle masses (kg), length N; changed by the exchange.
    pub mass: &'a mut [f64],
    /// Fluid SPH pressure P_f (Pa), length N, read only.
    pub pressure: &'a [f32],
    /// Nominal fluid particle mass (kg): a receiving particle grows at most to this.
    pub nominal_mass: f64,
}

#[inline]
fn add3(a: &mut [f64; 3], v: Vec3A, s: f64) {
    a[0] += s * v.x as f64;
    a[1] += s * v.y as f64;
    a[2] += s * v.z as f64;
}

/// Explicit fluid–porous exchange over `dt` (s), every fluid substep. Also delivers pending
/// seepage mass ([`PorousState::seep_pending`]) to the nearest touching fluid particle.
/// Refreshes the porous pressures before and after.
pub fn exchange_fluid(
    ctx: &PorousContext,
    st: &mut PorousState,
    fluid: FluidArrays,
    dt: f64,
) -> FluidExchange {
    update_pressures(ctx, st);
    let n = ctx.len();
    let mut out = FluidExchange {
        fluid_mass_delta: vec![0.0; n],
        fluid_momentum_delta: vec![[0.0; 3]; n],
        porous_received: vec![0.0; n],
        porous_momentum_in: vec![[0.0; 3]; n],
        ..Default::default()
    };
    deliver_pending_seepage(ctx, st, fluid.mass, &mut out);
    let psi = exchange_potentials(ctx, st, &fluid);
    let flow = pair_flows(ctx, st, fluid.mass, &psi, dt);
    let (mass, lo, hi) = exchange_bounds(ctx, st, &fluid, &psi);
    let lim = limiter::limit(ctx.neighbors, &flow, &mass, &lo, &hi);
    let dm = limiter::apply(ctx.neighbors, &flow, &lim.factor);
    out.limited_particles = lim.limited_particles;
    book_exchange(ctx, st, fluid.mass, &flow, &lim.factor, &dm, &mut out);
    update_pressures(ctx, st);
    out
}

/// Step 1: pending seepage goes to the nearest touching fluid particle (with the porous
/// particle's velocity).
fn deliver_pending_seepage(
    ctx: &PorousContext,
    st: &mut PorousState,
    fluid_mass: &mut [f64],
    out: &mut FluidExchange,
) {
    let nl = ctx.neighbors;
    let nearest_fluid: Vec<u32> = (0..ctx.len())
        .into_par_iter()
        .map(|i| {
            if !ctx.is_porous(i) || st.seep_pending[i] <= 0.0 {
                return u32::MAX;
            }
            let mut best = (f32::MAX, u32::MAX);
            for &j in nl.of(i) {
                if ctx.is_fluid(j as usize) {
                    let r = ctx.delta(i, j as usize).1;
                    if r < best.0 {
                        best = (r, j);
                    }
                }
            }
            best.1
        })
        .collect();
    for (i, &f) in nearest_fluid.iter().enumerate() {
        if f != u32::MAX {
            let m = st.seep_pending[i];
            st.seep_pending[i] = 0.0;
            fluid_mass[f as usize] += m;
            out.fluid_mass_delta[f as usize] += m;
            add3(&mut out.fluid_momentum_delta[f as usize], ctx.vel[i], m);
            out.emitted += m;
        }
    }
}

/// Step 2a: potentials, porous from the state, fluid Ψ = P_f − ρ_f g·x (Pa).
fn exchange_potentials(ctx: &PorousContext, st: &PorousState, fluid: &FluidArrays) -> Vec<f64> {
    (0..ctx.len())
        .map(|i| {
            if ctx.is_porous(i) {
                st.potential[i]
            } else if ctx.is_fluid(i) {
                fluid.pressure[i] as f64 + ctx.gravity_potential(i)
            } else {
                0.0
            }
        })
        .collect()
}

/// Step 2b: the mass (kg) each fluid–porous pair would move over `dt` (s), per directed pair
/// of the list (positive: from the row's particle), the Darcy flux with the upwind relative
/// permeability.
fn pair_flows(
    ctx: &PorousContext,
    st: &PorousState,
    fmass: &[f64],
    psi: &[f64],
    dt: f64,
) -> Vec<f64> {
    let rho = ctx.fluid_density;
    let kr: Vec<f64> = (0..ctx.len())
        .map(|i| {
            if ctx.is_porous(i) {
                let beta = ctx.materials[st.material[i] as usize].relative_permeability_exponent;
                law::relative_permeability(st.saturation[i], beta)
            } else {
                1.0
            }
        })
        .collect();
    limiter::per_edge(ctx.neighbors, |i, j| {
        let (p, f) = if ctx.is_porous(i) && ctx.is_fluid(j) {
            (i, j)
        } else if ctx.is_fluid(i) && ctx.is_porous(j) {
            (j, i)
        } else {
            return 0.0;
        };
        if fmass[f] <= 0.0 {
            return 0.0;
        }
        let mat = &ctx.materials[st.material[p] as usize];
        let (vi, vj) = if i == p {
            (st.volume[p], fmass[f] / rho)
        } else {
            (fmass[f] / rho, st.volume[p])
        };
        let k = &st.permeability[p];
        let mp = &st.second_moment[p];
        let t = transmissibility(
            ctx,
            i,
            j,
            k,
            k,
            mat.liquid_viscosity,
            mat.liquid_viscosity,
            vi,
            vj,
            mp,
            mp,
        );
        let lam = if psi[i] > psi[j] { kr[i] } else { kr[j] };
        dt * (t * lam) * (psi[i] - psi[j])
    })
}

/// Step 3: each particle's mass (kg) and the bounds the limiter keeps it in, including the
/// no-overshoot limit (a porous particle fills or drains at most to the saturation at which
/// its potential meets its fluid neighbours' highest or lowest).
fn exchange_bounds(
    ctx: &PorousContext,
    st: &PorousState,
    fluid: &FluidArrays,
    psi: &[f64],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (nl, rho, fmass) = (ctx.neighbors, ctx.fluid_density, &*fluid.mass);
    let bounds: Vec<(f64, f64, f64)> = (0..ctx.len())
        .into_par_iter()
        .map(|i| {
            if ctx.is_fluid(i) {
                return (fmass[i], 0.0, fmass[i].max(fluid.nominal_mass));
            }
            if !ctx.is_porous(i) {
                return (0.0, 0.0, 0.0);
            }
            let m = st.absorbed_mass[i];
            if st.fixed[i] {
                return (m, f64::NEG_INFINITY, f64::INFINITY);
            }
            let (mut psi_hi, mut psi_lo) = (f64::NEG_INFINITY, f64::INFINITY);
            for &j in nl.of(i) {
                let j = j as usize;
                if ctx.is_fluid(j) && fmass[j] > 0.0 {
                    if psi[j] > psi[i] {
                        psi_hi = psi_hi.max(psi[j]);
                    } else if psi[j] < psi[i] {
                        psi_lo = psi_lo.min(psi[j]);
                    }
                }
            }
            let pm = rho * st.pore_volume(i);
            let cap = st.capacity(i, rho);
            let hi = if psi_hi.is_finite() {
                cap.min(pm * st.saturation_at_potential(ctx, i, psi_hi))
            } else {
                cap
            };
            let lo = if psi_lo.is_finite() {
                (pm * st.saturation_at_potential(ctx, i, psi_lo)).clamp(0.0, m.max(0.0))
            } else {
                0.0
            };
            (m, lo, hi)
        })
        .collect();
    (
        bounds.iter().map(|b| b.0).collect(),
        bounds.iter().map(|b| b.1).collect(),
        bounds.iter().map(|b| b.2).collect(),
    )
}

/// Step 4: bookkeeping per particle (gather form) of the limited flows `flow · factor`, then
/// the mass changes `dm` (kg) applied to the fluid, the porous particles and the fixed
/// saturation ones, with the momentum each side carries.
fn book_exchange(
    ctx: &PorousContext,
    st: &mut PorousState,
    fluid_mass: &mut [f64],
    flow: &[f64],
    factor: &[f64],
    dm: &[f64],
    out: &mut FluidExchange,
) {
    let (n, nl) = (ctx.len(), ctx.neighbors);
    let per: Vec<(f64, f64, [f64; 3])> = (0..n)
        .into_par_iter()
        .map(|i| {
            let (a, b) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
            let (mut gave, mut got, mut mom) = (0.0, 0.0, [0.0; 3]);
            for e in a..b {
                let x = flow[e] * factor[e];
                if x == 0.0 {
                    continue;
                }
                let j = nl.indices[e] as usize;
                if x > 0.0 {
                    gave += x;
                    if ctx.is_fluid(i) {
                        add3(&mut mom, ctx.vel[i], -x);
                    }
                } else {
                    got -= x;
                    // Fluid receives the solid's velocity; porous receives the fluid's momentum.
                    add3(&mut mom, ctx.vel[j], -x);
                }
            }
            (gave, got, mom)
        })
        .collect();
    out.absorbed = reduce::sum_f64(n, |i| if ctx.is_fluid(i) { per[i].0 } else { 0.0 });
    out.emitted += reduce::sum_f64(n, |i| if ctx.is_fluid(i) { per[i].1 } else { 0.0 });
    out.boundary_inflow = -reduce::sum_f64(n, |i| {
        if ctx.is_porous(i) && st.fixed[i] {
            dm[i]
        } else {
            0.0
        }
    });
    let mut bodies: std::collections::BTreeMap<u32, [f64; 3]> = std::collections::BTreeMap::new();
    for i in 0..n {
        if ctx.is_fluid(i) {
            fluid_mass[i] += dm[i];
            out.fluid_mass_delta[i] += dm[i];
            let m = &mut out.fluid_momentum_delta[i];
            for a in 0..3 {
                m[a] += per[i].2[a];
            }
        } else if ctx.is_porous(i) {
            if st.fixed[i] {
                st.fixed_given[i] -= dm[i];
            } else {
                st.absorbed_mass[i] += dm[i];
            }
            out.porous_received[i] = per[i].1;
            out.porous_momentum_in[i] = per[i].2;
            if per[i].1 > 0.0 {
                let e = bodies.entry(ctx.body[i]).or_insert([0.0; 3]);
                for a in 0..3 {
                    e[a] += per[i].2[a];
                }
            }
        }
    }
    out.body_momentum = bodies.into_iter().collect();
}
