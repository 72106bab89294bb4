//! `Forces`: fluid accelerations.

use super::check_finite_vec;
use crate::resources::{SphConfig, SphFault, SphState, SphStats};
use bevy_ecs::prelude::*;
use porous_sph_core::fluid::forces::fluid_accelerations;
use std::time::Instant;

/// Pressure, viscosity, cohesion and gravity into `acc` ([`fluid_accelerations`]).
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
    check_finite_vec(s, &mut fault, &s.particles.acc, "Forces", "acceleration");
    stats.last.forces = t0.elapsed();
}
