//! Time integration and time-step control.

use crate::fluid::FluidParams;
use crate::periodic::Periodicity;
use crate::phase::{DynamicsKind, Phase};
use crate::reduce;
use crate::state::ParticleArrays;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Symplectic Euler (kick then drift) by each particle's [`DynamicsKind`], whatever its phase:
/// free particles v ← v + Δt a, x ← x + Δt v; kinematic ones drift with their prescribed
/// velocity; fixed ones stay. It is the variable-step form of leap-frog ([LAD08] §2: "when
/// using variable time steps we revert to a first order" scheme), symplectic for fixed Δt.
/// Positions are wrapped on periodic axes.
pub fn symplectic_euler(p: &mut ParticleArrays, dt: f32, per: &Periodicity) {
    let (dynamics, acc) = (&p.dynamics, &p.acc);
    p.vel
        .par_iter_mut()
        .zip(p.pos.par_iter_mut())
        .enumerate()
        .for_each(|(i, (v, x))| match dynamics[i] {
            DynamicsKind::Free => {
                *v += acc[i] * dt;
                *x = per.wrap(*x + *v * dt);
            }
            DynamicsKind::Kinematic => {
                if *v != glam::Vec3A::ZERO {
                    *x = per.wrap(*x + *v * dt);
                }
            }
            DynamicsKind::Fixed => {}
        });
}

/// Time-step controls (all dimensionless factors).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimestepParams {
    /// CFL factor λ in Δt ≤ λ h_min / (c + |v|max). Default 0.4, range (0, 1].
    pub cfl: f32,
    /// Force factor in Δt ≤ f √(h_min / |a|max) (Monaghan 1992). Default 0.25.
    pub force_factor: f32,
    /// Viscous factor in Δt ≤ f h_min² / ν. Default 0.1: the Gershgorin bound of the Morris
    /// operator on a lattice at h = 1.2 dx is 0.189 h²/ν in the interior, and no-slip walls
    /// (Adami ghost velocities, which feed a particle's own velocity back through the wall)
    /// lower it near walls: Morris et al.'s 0.125 was measured unstable next to a moving wall
    /// (transient Couette), 0.1 stable.
    pub viscous_factor: f32,
    /// Upper bound (s). Default 1e-3.
    pub max_dt: f32,
}

impl Default for TimestepParams {
    fn default() -> Self {
        Self {
            cfl: 0.4,
            force_factor: 0.25,
            viscous_factor: 0.1,
            max_dt: 1e-3,
        }
    }
}

/// Figures behind a time-step choice.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimestepInfo {
    /// Chosen Δt (s).
    pub dt: f32,
    /// Largest fluid speed (m/s).
    pub max_speed: f32,
    /// Largest fluid acceleration (m/s²).
    pub max_acc: f32,
}

/// ε of the incompressible solver's gravity bound ½ g Δt² ≤ ε h in [`choose_dt`] (fraction of
/// h, dimensionless).
pub const INCOMPRESSIBLE_GRAVITY_DISPLACEMENT: f32 = 0.005;

/// Chooses Δt from the CFL condition on the smallest fluid h, the force bound and the viscous
/// bound (and, for the incompressible solver, the gravity bound). The porous diffusion never
/// enters: it has its own multi-rate step (docs/design.md §2).
pub fn choose_dt(p: &ParticleArrays, fp: &FluidParams, tp: &TimestepParams) -> TimestepInfo {
    let n = p.len();
    let is_fluid = |i: usize| p.phase[i] == Phase::Fluid;
    let vmax = reduce::max_f32(
        n,
        0.0,
        |i| if is_fluid(i) { p.vel[i].length() } else { 0.0 },
    );
    let amax = reduce::max_f32(
        n,
        0.0,
        |i| if is_fluid(i) { p.acc[i].length() } else { 0.0 },
    );
    let Some(hmin) = p.min_fluid_h() else {
        return TimestepInfo {
            dt: tp.max_dt,
            max_speed: 0.0,
            max_acc: 0.0,
        };
    };
    TimestepInfo {
        dt: dt_bound(hmin, vmax, amax, fp, tp),
        max_speed: vmax,
        max_acc: amax,
    }
}

/// The bounds of [`choose_dt`] (s) for the smallest fluid h `h` (m), the largest fluid speed
/// `vmax` (m/s) and acceleration `amax` (m/s²): `max_dt`, CFL, force, incompressible
/// gravity and viscous bounds. Before the first substep, `vmax = 0` and `amax = |g|`.
pub fn dt_bound(h: f32, vmax: f32, amax: f32, fp: &FluidParams, tp: &TimestepParams) -> f32 {
    let mut dt = tp.max_dt;
    // Weakly compressible: sound must be resolved. Incompressible: the flow speed alone.
    let signal = if fp.pressure_solver.is_wcsph() {
        fp.sound_speed + vmax
    } else {
        vmax
    };
    if signal > 0.0 {
        dt = dt.min(tp.cfl * h / signal);
    }
    // The force bound keeps an explicit pressure stable; an incompressible solve's pressure
    // acceleration is whatever makes the step incompressible (at an impact it stops particles
    // within one step), so this bound only applies to the weakly compressible step (IISPH,
    // Ihmsen et al. 2014, uses the CFL condition alone); gravity gets its own bound below.
    if amax > 0.0 && fp.pressure_solver.is_wcsph() {
        dt = dt.min(tp.force_factor * (h / amax).sqrt());
    }
    // Incompressible: gravity alone must not compress the liquid by more than a fraction of h
    // within one step (½ g Δt² ≤ ε h). The density-invariant source then corrects errors of
    // the order of the solver's tolerance; at Δt = 5 ms on T2 at L/40 (½gΔt² = 2.8 % of h)
    // that correction did work: +1.2 % total energy in the first 33 ms, against −0.16 % at
    // the bound's 2.1 ms.
    let g = fp.gravity.length();
    if !fp.pressure_solver.is_wcsph() && g > 0.0 {
        dt = dt.min((2.0 * INCOMPRESSIBLE_GRAVITY_DISPLACEMENT * h / g).sqrt());
    }
    if fp.kinematic_viscosity > 0.0 {
        dt = dt.min(tp.viscous_factor * h * h / fp.kinematic_viscosity);
    }
    dt
}
