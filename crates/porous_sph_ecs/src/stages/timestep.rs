//! `Timestep`: choose Δt, move scripted bodies.

use crate::components::{BodyParticles, Motion, Position, Velocity};
use crate::resources::{SphConfig, SphState, SphStats};
use bevy_ecs::prelude::*;
use porous_sph_core::integrate::choose_dt;
use std::time::Instant;

/// Ramps gravity in over `SphConfig::gravity_ramp` seconds (nothing to do without a ramp).
pub fn ramp_gravity(state: Res<SphState>, mut config: ResMut<SphConfig>) {
    if config.gravity_ramp > 0.0 {
        let f = SphConfig::gravity_ramp_factor(config.gravity_ramp, state.time);
        config.fluid.gravity = config.full_gravity * f as f32;
    }
}

/// Chooses Δt (CFL on the smallest fluid h, force and viscous bounds, capped by `max_dt`) from
/// the previous substep's state and shortens it to land on the driver's target time.
pub fn choose_timestep(
    mut state: ResMut<SphState>,
    config: Res<SphConfig>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let tp = &config.timestep;
    let mut dt = if state.particles.is_empty() {
        config.first_dt()
    } else {
        choose_dt(&state.particles, &config.fluid, tp).dt
    } as f64;
    state.landing = false;
    if let Some(target) = state.target_time {
        let remaining = target - state.time;
        if remaining <= dt * 1.0001 {
            dt = remaining;
            state.landing = true;
        } else if remaining < 2.0 * dt {
            // Split the rest in two equal steps rather than leaving a sliver.
            dt = 0.5 * remaining;
        }
    }
    state.dt = dt.max(0.0) as f32;
    stats.last.timestep = t0.elapsed();
}

/// Sets the velocity of every particle of a scripted body from its [`Motion`] at the current
/// time (the particles then move in `Integrate`).
pub fn move_scripted_bodies(
    bodies: Query<(&Motion, &BodyParticles)>,
    mut particles: Query<(&Position, &mut Velocity)>,
    state: Res<SphState>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let t = state.time;
    for (motion, members) in &bodies {
        for &e in members.entities() {
            if let Ok((x, mut v)) = particles.get_mut(e) {
                v.0 = motion.velocity_at(x.0, t);
            }
        }
    }
    stats.last.timestep += t0.elapsed();
}
