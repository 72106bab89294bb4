//! `Gather`: components → packed arrays sorted by grid cell.

use crate::components::{Dynamics, Mass, Particle, Position, SmoothingLength, Velocity};
use crate::resources::{NeighborSearch, SphConfig, SphState, SphStats};
use bevy_ecs::prelude::*;
use glam::Vec3A;
use porous_sph_core::kernel::SUPPORT_RATIO;
use porous_sph_core::neighbors::CellGrid;
use porous_sph_core::reduce;
use porous_sph_core::DynamicsKind;
use std::time::Instant;

/// What `Gather` reads of a particle.
type GatheredParticle = (
    Entity,
    &'static Particle,
    &'static Position,
    &'static Velocity,
    &'static Mass,
    &'static SmoothingLength,
    Option<&'static Dynamics>,
);

/// Copies every particle into `SphState::particles` in grid-cell order and rebuilds the
/// id → slot map. While the particle set is unchanged and no particle has moved more than half
/// the Verlet skin since the last list build, the previous order is kept and the list reused;
/// otherwise the arrays are re-sorted (counting sort, cells ≥ support + skin) and the
/// `Neighbors` stage rebuilds the list.
pub fn gather_particles(
    particles: Query<GatheredParticle>,
    config: Res<SphConfig>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let state = &mut *state;
    let skin = config.verlet_skin();
    let n = particles.iter().len();
    let reusable = skin > 0.0
        && config.neighbor_search == NeighborSearch::Grid
        && !state.rebuild_forced()
        && n == state.query_entities.len()
        && n == state.inv_perm.len()
        && n == state.particles.len();
    let mut rebuild = true;
    let mut in_place = false;
    if reusable {
        // Same particle set: write each entity straight into its slot of the last build.
        let p = &mut state.particles;
        in_place = true;
        for (q, (e, pa, x, v, m, h, d)) in particles.iter().enumerate() {
            if e != state.query_entities[q] {
                in_place = false;
                break;
            }
            let k = state.inv_perm[q] as usize;
            let vel = Vec3A::from(v.0);
            p.id[k] = pa.id();
            p.phase[k] = pa.phase();
            p.body[k] = pa.body();
            p.dynamics[k] = dynamics_of(d);
            p.pos[k] = Vec3A::from(x.0);
            p.vel[k] = vel;
            p.acc[k] = Vec3A::ZERO;
            p.mass[k] = m.0;
            p.h[k] = h.0;
            p.density[k] = 0.0;
            p.pressure[k] = 0.0;
            p.volume[k] = 0.0;
            p.wall_vel[k] = vel;
        }
    }
    if in_place {
        let p = &state.particles;
        let moved = reduce::max_f32(p.len(), 0.0, |i| {
            config.periodic.delta(p.pos[i], state.ref_pos[i]).length()
        });
        if moved < 0.5 * skin {
            rebuild = false;
        } else {
            // Re-sort from the current (last build's) order.
            let cell = SUPPORT_RATIO * state.particles.max_h() + skin;
            let (grid, perm) = CellGrid::build(&state.particles.pos, cell, &config.periodic);
            state.particles.permute(&perm);
            let old = std::mem::take(&mut state.perm);
            state.perm = perm.iter().map(|&k| old[k as usize]).collect();
            state.entities = state
                .perm
                .iter()
                .map(|&q| state.query_entities[q as usize])
                .collect();
            state.ref_pos = state.particles.pos.clone();
            state.grid = grid;
        }
    } else {
        state.particles.clear();
        state.entities.clear();
        for (e, p, x, v, m, h, d) in &particles {
            state.particles.push(
                p.id(),
                p.phase(),
                p.body(),
                Vec3A::from(x.0),
                Vec3A::from(v.0),
                m.0,
                h.0,
            );
            *state.particles.dynamics.last_mut().expect("pushed") = dynamics_of(d);
            state.entities.push(e);
        }
        // Id order first, so that the packed order (cells, then ids within a cell), hence
        // every sum's rounding, depends on the particles alone and not on how the ECS stores
        // them (its archetype and table order changes with unrelated spawns and resources).
        // The cell sort runs on the positions alone in id order, and the arrays are permuted
        // once by the composed order.
        let by_id = id_order(&state.particles.id);
        let pos_by_id: Vec<Vec3A> = by_id
            .iter()
            .map(|&q| state.particles.pos[q as usize])
            .collect();
        let cell = SUPPORT_RATIO * state.particles.max_h() + skin;
        let (grid, by_cell) = CellGrid::build(&pos_by_id, cell, &config.periodic);
        let perm: Vec<u32> = by_cell.iter().map(|&k| by_id[k as usize]).collect();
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
    if rebuild {
        let mut inverse = vec![0u32; state.perm.len()];
        for (k, &q) in state.perm.iter().enumerate() {
            inverse[q as usize] = k as u32;
        }
        state.inv_perm = inverse;
    }
    state.rebuild = rebuild;
    if !rebuild {
        stats.last.gather = t0.elapsed();
        return;
    }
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

/// A particle without [`Dynamics`] (no kind marker) is fixed.
fn dynamics_of(d: Option<&Dynamics>) -> DynamicsKind {
    d.copied().unwrap_or_default().into()
}

/// The permutation that orders `ids` increasingly (`new[k] = old[perm[k]]`): a counting
/// placement over the id range when the ids are dense (they are allocated sequentially),
/// else a sort.
fn id_order(ids: &[u64]) -> Vec<u32> {
    let max = ids.iter().copied().max().unwrap_or(0);
    if max < 4 * ids.len() as u64 + 1024 {
        let mut slot = vec![u32::MAX; max as usize + 1];
        for (q, &id) in ids.iter().enumerate() {
            slot[id as usize] = q as u32;
        }
        slot.into_iter().filter(|&q| q != u32::MAX).collect()
    } else {
        let mut perm: Vec<u32> = (0..ids.len() as u32).collect();
        perm.sort_unstable_by_key(|&q| ids[q as usize]);
        perm
    }
}
