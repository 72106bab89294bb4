//! `Neighbors`: the CSR neighbour list every later pass reuses.

use crate::resources::{NeighborSearch, SphConfig, SphState, SphStats};
use bevy_ecs::prelude::*;
use porous_sph_core::kernel::SUPPORT_RATIO;
use porous_sph_core::neighbors;
use porous_sph_core::{DynamicsKind, Phase};
use std::time::Instant;

/// Builds `SphState::neighbors` with the configured search (the k-d tree falls back to the
/// grid on periodic domains, which it cannot represent).
pub fn find_neighbors(
    config: Res<SphConfig>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let state = &mut *state;
    if state.rebuild || config.neighbor_search != NeighborSearch::Grid {
        build_list(&config, state, &mut stats);
    }
    // The fluid's kernel passes run on its pairs inside the support now (the skin's pairs
    // would add exact zeros at the cost of a distance and a kernel call each). The passes
    // over solid rows (volumes, wall extrapolation, reactions) keep the Verlet list.
    let p = &state.particles;
    let phase = &p.phase;
    state.neighbors.retain_within_into(
        &p.pos,
        &p.h,
        SUPPORT_RATIO,
        &config.periodic,
        |i| phase[i] == Phase::Fluid,
        &mut state.support_neighbors,
    );
    stats.last.neighbors = t0.elapsed();
}

/// The skin (m) of the lists the configured search builds: the grid's Verlet skin (the k-d
/// tree falls back to the grid across periodic seams); the k-d tree and brute-force searches
/// build a list without skin.
pub(crate) fn list_skin(config: &SphConfig) -> f32 {
    match config.neighbor_search {
        NeighborSearch::BruteForce => 0.0,
        NeighborSearch::KdTree if !config.periodic.any() => 0.0,
        _ => config.verlet_skin(),
    }
}

/// A fresh `SphState::neighbors` with the configured search.
fn build_list(config: &SphConfig, state: &mut SphState, stats: &mut SphStats) {
    state.list_builds += 1;
    let skin = config.verlet_skin();
    let p = &state.particles;
    state.neighbors = match config.neighbor_search {
        NeighborSearch::KdTree if !config.periodic.any() => {
            neighbors::kd_tree(&p.pos, &p.h, SUPPORT_RATIO)
        }
        NeighborSearch::BruteForce => {
            neighbors::brute_force(&p.pos, &p.h, SUPPORT_RATIO, &config.periodic)
        }
        _ => {
            // Walls far from every fluid, porous and free particle need no list of their own
            // (a free solid needs its list for contacts and the fluid's reaction).
            let needs: Vec<bool> = p
                .phase
                .iter()
                .zip(&p.dynamics)
                .map(|(ph, d)| {
                    matches!(ph, Phase::Fluid | Phase::Porous) || *d == DynamicsKind::Free
                })
                .collect();
            // A wall's own list serves its volume ([AIS12], kept while the walls rest) and the
            // extrapolated wall pressure and ghost velocity ([AHA12]); the incompressible
            // solve gives each fluid–wall pair its own ghost pressure instead, so without
            // no-slip walls and with the volumes kept, no wall needs a list at all.
            let fp = &config.fluid;
            let mask = state.grid.active_mask(&p.pos, &needs);
            let walls_listless = !fp.pressure_solver.is_wcsph()
                && !fp.no_slip
                && super::density::solid_volumes_reusable(state, &mask);
            let active = if walls_listless { needs } else { mask };
            state.grid.verlet_list(
                &p.pos,
                &p.h,
                SUPPORT_RATIO,
                skin,
                &config.periodic,
                Some(&active),
            )
        }
    };
    stats.pairs = state.neighbors.pair_count() as u64;
}
