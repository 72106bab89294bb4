//! `Gather`: components → packed arrays sorted by grid cell.

use crate::components::{Mass, Particle, Position, SmoothingLength, Velocity};
use crate::resources::{SphConfig, SphState, SphStats};
use bevy_ecs::prelude::*;
use glam::Vec3A;
use porous_sph_core::kernel::SUPPORT_RATIO;
use porous_sph_core::neighbors::CellGrid;
use std::time::Instant;

/// Copies every particle into `SphState::particles`, sorts the arrays by grid cell (cells no
/// smaller than the largest support radius) and rebuilds the id → slot map.
pub fn gather_particles(
    particles: Query<(Entity, &Particle, &Position, &Velocity, &Mass, &SmoothingLength)>,
    config: Res<SphConfig>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let state = &mut *state;
    state.particles.clear();
    state.entities.clear();
    for (e, p, x, v, m, h) in &particles {
        state.particles.push(p.id, p.phase, p.body, Vec3A::from(x.0), Vec3A::from(v.0), m.0, h.0);
        state.entities.push(e);
    }
    let cell = SUPPORT_RATIO * state.particles.max_h();
    let (grid, perm) = CellGrid::build(&state.particles.pos, cell, &config.periodic);
    state.particles.permute(&perm);
    state.entities = perm.iter().map(|&k| state.entities[k as usize]).collect();
    state.grid = grid;
    let max_id = state.particles.id.iter().copied().max().map_or(0, |m| m as usize + 1);
    state.slot_by_id.clear();
    state.slot_by_id.resize(max_id, u32::MAX);
    for (slot, &id) in state.particles.id.iter().enumerate() {
        state.slot_by_id[id as usize] = slot as u32;
    }
    stats.last.gather = t0.elapsed();
}
