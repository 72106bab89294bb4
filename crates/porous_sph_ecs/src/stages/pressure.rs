//! `Pressure`: fluid equation of state and wall extrapolation.

use crate::resources::{SphConfig, SphState, SphStats};
use bevy_ecs::prelude::*;
use porous_sph_core::fluid::boundary::extrapolate_walls;
use porous_sph_core::Phase;
use rayon::prelude::*;
use std::time::Instant;

/// Fluid pressure from the EOS (negative values clamped to 0 when configured), then wall
/// pressures and ghost velocities ([AHA12]).
pub fn compute_pressure(
    config: Res<SphConfig>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let s = &mut *state;
    let fp = config.fluid;
    let (phase, rho) = (&s.particles.phase, &s.particles.density);
    s.particles
        .pressure
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, p)| {
            if phase[i] == Phase::Fluid {
                let v = fp.eos.pressure(rho[i], fp.rest_density, fp.sound_speed);
                *p = if fp.clamp_negative_pressure {
                    v.max(0.0)
                } else {
                    v
                } + fp.background_pressure;
            }
        });
    extrapolate_walls(
        &mut s.particles,
        &s.neighbors,
        config.kernel,
        &config.periodic,
        &fp,
    );
    stats.last.pressure = t0.elapsed();
}
