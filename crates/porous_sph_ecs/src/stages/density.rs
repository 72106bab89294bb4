//! `Density`: solid volumes and fluid density.

use super::check_finite;
use crate::resources::{SphConfig, SphFault, SphState, SphStats};
use bevy_ecs::prelude::*;
use porous_sph_core::fluid::density::{fluid_density, solid_volumes};
use std::time::Instant;

/// Solid volumes ([AIS12] Eq. 4), then fluid density by summation ([LAD08] Eq. 1).
pub fn compute_density(
    config: Res<SphConfig>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
    mut fault: ResMut<SphFault>,
) {
    let t0 = Instant::now();
    let s = &mut *state;
    let v_lattice = 1.0
        / config
            .kernel
            .lattice_sum(config.nominal_h(), config.spacing);
    solid_volumes(
        &mut s.particles,
        &s.neighbors,
        config.kernel,
        &config.periodic,
        v_lattice,
    );
    fluid_density(
        &mut s.particles,
        &s.neighbors,
        config.kernel,
        &config.periodic,
        config.fluid.rest_density,
    );
    check_finite(s, &mut fault, &s.particles.density, "Density", "density");
    stats.last.density = t0.elapsed();
}
