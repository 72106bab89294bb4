//! `Density`: solid volumes and fluid density.

use super::check_finite;
use crate::resources::{SphConfig, SphFault, SphState, SphStats};
use bevy_ecs::prelude::*;
use porous_sph_core::fluid::density::{fluid_density, solid_volumes};
use porous_sph_core::reduce;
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
    let (cached, static_solids) = cached_solid_volumes(s);
    if !cached {
        solid_volumes(
            &mut s.particles,
            &s.neighbors,
            config.kernel,
            &config.periodic,
            v_lattice,
        );
        // Only volumes of solids at rest may be reused next substep.
        if static_solids {
            store_solid_volumes(s);
        } else {
            s.solid_volume_count = 0;
        }
    }
    fluid_density(
        &mut s.particles,
        &s.support_neighbors,
        config.kernel,
        &config.periodic,
        config.fluid.rest_density,
    );
    check_finite(s, &mut fault, &s.particles.density, "Density", "density");
    stats.last.density = t0.elapsed();
}

/// True when the solid volumes of the last evaluation still hold for every solid (none moves,
/// none was added or removed): then no solid needs a neighbour list for them.
pub(crate) fn solid_volumes_reusable(s: &SphState) -> bool {
    let p = &s.particles;
    let n = p.len();
    let solids = reduce::sum_f64(n, |i| if p.phase[i].is_solid() { 1.0 } else { 0.0 }) as usize;
    if solids == 0 || solids != s.solid_volume_count {
        return false;
    }
    let moving = reduce::max_f32(n, 0.0, |i| {
        if p.phase[i].is_solid() {
            p.vel[i].length_squared()
        } else {
            0.0
        }
    });
    let cache = &s.solid_volume_by_id;
    moving == 0.0
        && (0..n).all(|i| {
            !p.phase[i].is_solid() || cache.get(p.id[i] as usize).is_some_and(|v| !v.is_nan())
        })
}

/// Static solids keep their volumes: [AIS12] Eq. 4 sums over solid neighbours only, so while no
/// solid particle moves and none is added or removed the volumes of the last evaluation are
/// exact. Fills `volume` from the cache by particle id and returns true when that holds; the
/// second value tells whether every solid is at rest now.
fn cached_solid_volumes(s: &mut SphState) -> (bool, bool) {
    let p = &s.particles;
    let n = p.len();
    let solids = reduce::sum_f64(n, |i| if p.phase[i].is_solid() { 1.0 } else { 0.0 }) as usize;
    let moving = reduce::max_f32(n, 0.0, |i| {
        if p.phase[i].is_solid() {
            p.vel[i].length_squared()
        } else {
            0.0
        }
    });
    if moving > 0.0 {
        return (false, false);
    }
    if solids == 0 || solids != s.solid_volume_count {
        return (false, true);
    }
    let cache = &s.solid_volume_by_id;
    let known = (0..n).all(|i| {
        !p.phase[i].is_solid() || cache.get(p.id[i] as usize).is_some_and(|v| !v.is_nan())
    });
    if !known {
        return (false, true);
    }
    let p = &mut s.particles;
    for i in 0..n {
        if p.phase[i].is_solid() {
            p.volume[i] = cache[p.id[i] as usize];
        }
    }
    (true, true)
}

/// Records the solid volumes just computed, by particle id.
fn store_solid_volumes(s: &mut SphState) {
    let p = &s.particles;
    let max_id = p.id.iter().copied().max().map_or(0, |m| m as usize + 1);
    s.solid_volume_by_id.clear();
    s.solid_volume_by_id.resize(max_id, f32::NAN);
    let mut count = 0;
    for i in 0..p.len() {
        if p.phase[i].is_solid() {
            s.solid_volume_by_id[p.id[i] as usize] = p.volume[i];
            count += 1;
        }
    }
    s.solid_volume_count = count;
}
