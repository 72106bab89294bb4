//! `Scatter`: packed arrays → components.

use crate::components::{Mass, Position, SmoothingLength, Velocity};
use crate::resources::{SphState, SphStats};
use bevy_ecs::prelude::*;
use glam::Vec3;
use std::time::Instant;

/// Writes position, velocity, mass and smoothing length of every slot back to its entity.
pub fn scatter_particles(
    mut q: Query<(
        &mut Position,
        &mut Velocity,
        &mut Mass,
        &mut SmoothingLength,
    )>,
    state: Res<SphState>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let p = &state.particles;
    for (slot, &e) in state.entities.iter().enumerate() {
        if let Ok((mut x, mut v, mut m, mut h)) = q.get_mut(e) {
            x.0 = Vec3::from(p.pos[slot]);
            v.0 = Vec3::from(p.vel[slot]);
            m.0 = p.mass[slot];
            h.0 = p.h[slot];
        }
    }
    stats.last.scatter = t0.elapsed();
}
