//! `Forces`: fluid accelerations.

use super::check_finite_vec;
use crate::resources::{SphConfig, SphFault, SphState, SphStats};
use bevy_ecs::prelude::*;
use porous_sph_core::fluid::forces::fluid_accelerations;
use porous_sph_core::fluid::incompressible::solve_pressure;
use porous_sph_core::fluid::PressureSolver;
use std::time::Instant;

/// Pressure, viscosity, cohesion and gravity into `acc` ([`fluid_accelerations`]); with the
/// incompressible pressure solver the pressure part from [`solve_pressure`], warm-started by
/// particle id (user forces added after this stage are then not seen by the pressure solve).
pub fn compute_forces(
    config: Res<SphConfig>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
    mut fault: ResMut<SphFault>,
) {
    let t0 = Instant::now();
    let s = &mut *state;
    let mut fp = config.fluid;
    fp.lattice_factor = config
        .kernel
        .laplacian_lattice_factor(config.nominal_h(), config.spacing);
    fluid_accelerations(
        &mut s.particles,
        &s.neighbors,
        config.kernel,
        &config.periodic,
        &fp,
    );
    if let PressureSolver::Incompressible(settings) = fp.pressure_solver {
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
        let solve = solve_pressure(
            &mut s.particles,
            &s.neighbors,
            config.kernel,
            &config.periodic,
            &fp,
            &settings,
            s.dt,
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
    check_finite_vec(s, &mut fault, &s.particles.acc, "Forces", "acceleration");
    stats.last.forces = t0.elapsed();
}
