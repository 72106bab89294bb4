//! `Diagnostics`: per-substep statistics; advances the clock.

use crate::resources::{SphState, SphStats};
use bevy_ecs::prelude::*;
use porous_sph_core::{reduce, Phase};

/// Accumulates stage times, Δt statistics and the largest fluid speed, then advances the
/// simulated time by Δt.
pub fn record_diagnostics(mut state: ResMut<SphState>, mut stats: ResMut<SphStats>) {
    let s = &mut *stats;
    s.total.add(&s.last);
    s.substeps += 1;
    s.dt_min = if s.substeps == 1 {
        state.dt
    } else {
        s.dt_min.min(state.dt)
    };
    s.dt_sum += state.dt as f64;
    let p = &state.particles;
    s.max_speed = reduce::max_f32(p.len(), 0.0, |i| {
        if p.phase[i] == Phase::Fluid {
            p.vel[i].length()
        } else {
            0.0
        }
    });
    state.time = match (state.landing, state.target_time) {
        (true, Some(target)) => target,
        _ => state.time + state.dt as f64,
    };
    state.step += 1;
}
