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
    // With an implicit solve the fluid pressures are those of the last solve (its warm start,
    // replaced in `Forces`).
    let eos = fp.pressure_solver.is_wcsph();
    s.particles
        .pressure
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, p)| {
            if eos && phase[i] == Phase::Fluid {
                let v = fp.eos.pressure(rho[i], fp.rest_density, fp.sound_speed);
                *p = if fp.clamp_negative_pressure {
                    v.max(0.0)
                } else {
                    v
                } + fp.background_pressure;
            }
        });
    if s.wall_rows_build != s.list_builds || s.wall_rows_len != s.particles.len() {
        // Solids with a fluid particle in their (Verlet) list: the only ones that can see
        // fluid before the next rebuild.
        let (nl, phase) = (&s.neighbors, &s.particles.phase);
        s.wall_rows = (0..s.particles.len() as u32)
            .into_par_iter()
            .filter(|&i| {
                phase[i as usize].is_solid()
                    && nl
                        .of(i as usize)
                        .iter()
                        .any(|&j| !phase[j as usize].is_solid())
            })
            .collect();
        s.wall_rows_build = s.list_builds;
        s.wall_rows_len = s.particles.len();
    }
    extrapolate_walls(
        &mut s.particles,
        &s.neighbors,
        config.kernel,
        &config.periodic,
        &fp,
        Some(&s.wall_rows),
    );
    stats.last.pressure = t0.elapsed();
}
