//! `Gather`: components → packed arrays sorted by grid cell.

use crate::components::{Mass, Particle, Position, SmoothingLength, Velocity};
use crate::resources::{NeighborSearch, SphConfig, SphState, SphStats};
use bevy_ecs::prelude::*;
use glam::Vec3A;
use porous_sph_core::kernel::SUPPORT_RATIO;
use porous_sph_core::neighbors::CellGrid;
use porous_sph_core::reduce;
use std::time::Instant;

/// Copies every particle into `SphState::particles` in grid-cell order and rebuilds the
/// id → slot map. While the particle set is unchanged and no particle has moved more than half
/// the Verlet skin since the last list build, the previous order is kept and the list reused;
/// otherwise the arrays are re-sorted (counting sort, cells ≥ support + skin) and the
/// `Neighbors` stage rebuilds the list.
pub fn gather_particles(
    particles: Query<(
        Entity,
        &Particle,
        &Position,
        &Velocity,
        &Mass,
        &SmoothingLength,
    )>,
    config: Res<SphConfig>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let state = &mut *state;
    state.particles.clear();
    state.entities.clear();
    for (e, p, x, v, m, h) in &particles {
        state.particles.push(
            p.id,
            p.phase,
            p.body,
            Vec3A::from(x.0),
            Vec3A::from(v.0),
            m.0,
            h.0,
        );
        state.entities.push(e);
    }
    let skin = config.verlet_skin_ratio * config.nominal_h();
    let reusable = skin > 0.0
        && config.neighbor_search == NeighborSearch::Grid
        && !state.rebuild_forced()
        && state.entities == state.query_entities;
    let mut rebuild = true;
    if reusable {
        let perm = std::mem::take(&mut state.perm);
        state.particles.permute(&perm);
        let p = &state.particles;
        let moved = reduce::max_f32(p.len(), 0.0, |i| {
            config.periodic.delta(p.pos[i], state.ref_pos[i]).length()
        });
        state.perm = perm;
        if moved < 0.5 * skin {
            rebuild = false;
            state.entities = state
                .perm
                .iter()
                .map(|&k| state.query_entities[k as usize])
                .collect();
        } else {
            // Back to query order before the full sort.
            let mut inverse = vec![0u32; state.perm.len()];
            for (k, &q) in state.perm.iter().enumerate() {
                inverse[q as usize] = k as u32;
            }
            state.particles.permute(&inverse);
        }
    }
    if rebuild {
        let cell = SUPPORT_RATIO * state.particles.max_h() + skin;
        let (grid, perm) = CellGrid::build(&state.particles.pos, cell, &config.periodic);
        state.particles.permute(&perm);
        state.query_entities = std::mem::take(&mut state.entities);
        state.entities = perm
            .iter()
            .map(|&k| state.query_entities[k as usize])
            .collect();
        state.perm = perm;
        state.ref_pos = state.particles.pos.clone();
        state.grid = grid;
    }
    state.rebuild = rebuild;
    let max_id = state
        .particles
        .id
        .iter()
        .copied()
        .max()
        .map_or(0, |m| m as usize + 1);
    state.slot_by_id.clear();
    state.slot_by_id.resize(max_id, u32::MAX);
    for (slot, &id) in state.particles.id.iter().enumerate() {
        state.slot_by_id[id as usize] = slot as u32;
    }
    stats.last.gather = t0.elapsed();
}
