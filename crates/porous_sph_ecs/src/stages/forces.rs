//! `Forces`: body forces, then the fluid's pair forces and pressure (sets [`ForceSystems`]).
//!
//! [`ForceSystems`]: crate::ForceSystems

use super::check_finite_vec;
use crate::resources::{SphConfig, SphFault, SphState, SphStats};
use bevy_ecs::prelude::*;
use porous_sph_core::fluid::forces::{add_pair_accelerations, body_accelerations, PairTerms};
use porous_sph_core::fluid::incompressible::solve_pressure;
use porous_sph_core::fluid::{FluidParams, PressureSolver};
use std::time::Instant;

/// Part timer of the fluid's forces, pressure solve included (`forces`).
pub const FLUID_FORCES_TIMER: &str = "forces.fluid";

/// `ForceSystems::Body`: `acc` = gravity for every free particle, zero for the others.
pub fn apply_body_forces(
    config: Res<SphConfig>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    body_accelerations(&mut state.particles, config.fluid.gravity);
    stats.last.forces = t0.elapsed();
}

/// Run condition: the incompressible pressure solver is chosen.
pub fn incompressible(config: Res<SphConfig>) -> bool {
    !config.fluid.pressure_solver.is_wcsph()
}

/// The fluid parameters of the force passes: `SphConfig::fluid` with the Laplacian's lattice
/// factor at the nominal h.
pub(crate) fn fluid_params(config: &SphConfig) -> FluidParams {
    let mut fp = config.fluid;
    fp.lattice_factor = config
        .kernel
        .laplacian_lattice_factor(config.nominal_h(), config.spacing);
    fp
}

/// `ForceSystems::NonPressure` with the incompressible solver: viscosity and cohesion of the
/// fluid added to `acc` ([`add_pair_accelerations`] without pressure), so that the pressure
/// solve sees them. With the weakly compressible solver they are summed in the pressure pass
/// ([`fluid_pressure_forces`]) instead: one neighbour pass for all pair terms.
pub fn fluid_non_pressure_forces(
    config: Res<SphConfig>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let s = &mut *state;
    let terms = PairTerms {
        pressure: false,
        non_pressure: true,
    };
    let fp = fluid_params(&config);
    add_pair_accelerations(
        &mut s.particles,
        &s.support_neighbors,
        config.kernel,
        &config.periodic,
        &fp,
        terms,
    );
    let elapsed = t0.elapsed();
    stats.last.forces += elapsed;
    stats.last.add_part(FLUID_FORCES_TIMER, elapsed);
}

/// `ForceSystems::Pressure`: the pressure acceleration, added to `acc` (which holds the body,
/// non-pressure and user forces). Weakly compressible: the equation-of-state pressure with
/// viscosity and cohesion in the same pass. Incompressible: [`solve_pressure`], which
/// predicts the density from `acc`, so it honours every force in `acc`; warm-started by
/// particle id.
pub fn fluid_pressure_forces(
    config: Res<SphConfig>,
    porous: Option<Res<crate::porous_stage::PorousFlow>>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
    mut fault: ResMut<SphFault>,
) {
    let t0 = Instant::now();
    let s = &mut *state;
    let fp = fluid_params(&config);
    match fp.pressure_solver {
        PressureSolver::Wcsph => {
            let terms = PairTerms {
                pressure: true,
                non_pressure: true,
            };
            add_pair_accelerations(
                &mut s.particles,
                &s.support_neighbors,
                config.kernel,
                &config.periodic,
                &fp,
                terms,
            );
        }
        PressureSolver::Incompressible(settings) => {
            // Warm start (scaled in the solve) from the last solve, by id.
            let p = &mut s.particles;
            for i in 0..p.len() {
                if !p.phase[i].is_solid() {
                    p.pressure[i] = s
                        .pressure_by_id
                        .get(p.id[i] as usize)
                        .copied()
                        .unwrap_or(0.0);
                }
            }
            // Eq 11: the reaction on a free porous particle accelerates its wet inertia.
            let free_porous = (0..s.particles.len()).any(|i| {
                s.particles.phase[i] == porous_sph_core::Phase::Porous
                    && s.particles.dynamics[i] == porous_sph_core::DynamicsKind::Free
            });
            let inertia = if free_porous {
                crate::pore_water_stage::free_porous_inertia(porous.as_deref(), s)
            } else {
                Vec::new()
            };
            let solve = solve_pressure(
                &mut s.particles,
                &s.support_neighbors,
                config.kernel,
                &config.periodic,
                &fp,
                &settings,
                s.dt,
                &inertia,
            );
            stats.pressure_iterations += u64::from(solve.iterations);
            stats.last_density_error = solve.density_error;
            let p = &s.particles;
            let max_id = p.id.iter().copied().max().map_or(0, |m| m as usize + 1);
            s.pressure_by_id.clear();
            s.pressure_by_id.resize(max_id, 0.0);
            for i in 0..p.len() {
                if !p.phase[i].is_solid() {
                    s.pressure_by_id[p.id[i] as usize] = p.pressure[i];
                }
            }
        }
    }
    check_finite_vec(s, &mut fault, &s.particles.acc, "Forces", "acceleration");
    let elapsed = t0.elapsed();
    stats.last.forces += elapsed;
    stats.last.add_part(FLUID_FORCES_TIMER, elapsed);
}
