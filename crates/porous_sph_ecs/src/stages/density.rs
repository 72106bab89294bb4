//! `Density`: solid volumes and fluid density.

use super::check_finite;
use crate::resources::{SphConfig, SphFault, SphState, SphStats};
use bevy_ecs::prelude::*;
use glam::Vec3A;
use porous_sph_core::fluid::density::{fluid_density, solid_volumes, solid_volumes_where};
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
    let skin = super::neighbors::list_skin(&config);
    match cached_solid_volumes(s, skin) {
        CachedVolumes::All => {}
        CachedVolumes::Some(stale) => {
            solid_volumes_where(
                &mut s.particles,
                &s.neighbors,
                config.kernel,
                &config.periodic,
                v_lattice,
                &stale,
            );
            store_solid_volumes(s);
        }
        CachedVolumes::None => {
            solid_volumes(
                &mut s.particles,
                &s.neighbors,
                config.kernel,
                &config.periodic,
                v_lattice,
            );
            store_solid_volumes(s);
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

/// True when the solid volumes of the last evaluation still hold for every solid that
/// `active` (the list builder's mask: the particles that may be read until the next build)
/// marks: none moves, none was added or removed, and each marked one had its own neighbour
/// row when stored. Then no solid needs a neighbour list for them.
pub(crate) fn solid_volumes_reusable(s: &SphState, active: &[bool]) -> bool {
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
    moving == 0.0
        && (0..n).all(|i| {
            !p.phase[i].is_solid()
                || (cached_at(s, i).is_some() && (!active[i] || stored_with_row(s, i)))
        })
}

/// Whether the stored volume of the solid in slot `i` was computed with a neighbour row.
fn stored_with_row(s: &SphState, i: usize) -> bool {
    s.solid_volume_row_by_id.get(s.particles.id[i] as usize) == Some(&true)
}

/// The cached volume of the solid in slot `i` when it was computed at its present position.
fn cached_at(s: &SphState, i: usize) -> Option<f32> {
    let p = &s.particles;
    let id = p.id[i] as usize;
    let v = *s.solid_volume_by_id.get(id)?;
    (!v.is_nan() && s.solid_volume_pos_by_id.get(id) == Some(&p.pos[i])).then_some(v)
}

/// Which solid volumes the cache holds.
enum CachedVolumes {
    /// Every one (filled in).
    All,
    /// All but those marked (the others filled in).
    Some(Vec<bool>),
    /// None usable: the set of solids changed.
    None,
}

/// [AIS12] Eq. 4 sums over solid neighbours only, so a solid's volume of the last evaluation
/// is exact while neither it nor any solid in its list has moved since (a wall beside a
/// deforming body keeps most of its volumes). Fills `volume` from the cache by particle id
/// (with the position each was computed at) where that holds and returns which are stale.
///
/// A solid is stale when it moved, when a solid in its row moved, or when it has a row now
/// and had none when stored (the list builder leaves walls far from every fluid, porous and
/// free particle without one, and a volume summed over no row holds only while nothing
/// reads it). A solid that moved can also have left a neighbour's support; the present list
/// still holds that pair while it moved less than the list's `skin` (m) since its cached
/// position (the cache is stored on every substep a solid moves, and a list holds every pair
/// closer than the support plus the skin when built, and every pair inside the support while
/// it is kept). A larger step (or no skin), or a changed set of solids, recomputes every
/// solid.
fn cached_solid_volumes(s: &mut SphState, skin: f32) -> CachedVolumes {
    let p = &s.particles;
    let n = p.len();
    let solids = (0..n).filter(|&i| p.phase[i].is_solid()).count();
    if solids == 0 || solids != s.solid_volume_count {
        return CachedVolumes::None;
    }
    let known = |i: usize| {
        s.solid_volume_by_id
            .get(p.id[i] as usize)
            .is_some_and(|v| !v.is_nan())
    };
    if !(0..n).all(|i| !p.phase[i].is_solid() || known(i)) {
        return CachedVolumes::None;
    }
    let moved: Vec<bool> = (0..n)
        .map(|i| p.phase[i].is_solid() && cached_at(s, i).is_none())
        .collect();
    let within_skin = |i: usize| {
        let cached = s.solid_volume_pos_by_id[p.id[i] as usize];
        (p.pos[i] - cached).length() < skin
    };
    if !(0..n).all(|i| !moved[i] || within_skin(i)) {
        return CachedVolumes::None;
    }
    let nl = &s.neighbors;
    let any_moved = moved.iter().any(|&m| m);
    if !any_moved && s.list_builds == s.solid_volume_rows_checked {
        fill_cached(s, &[]);
        return CachedVolumes::All;
    }
    let stale: Vec<bool> = (0..n)
        .map(|i| {
            let row = nl.of(i);
            p.phase[i].is_solid()
                && (moved[i]
                    || (!row.is_empty() && !stored_with_row(s, i))
                    || (any_moved && row.iter().any(|&j| moved[j as usize])))
        })
        .collect();
    s.solid_volume_rows_checked = s.list_builds;
    fill_cached(s, &stale);
    if stale.iter().any(|&m| m) {
        CachedVolumes::Some(stale)
    } else {
        CachedVolumes::All
    }
}

/// Fills the volume of every solid not marked `stale` (empty: none) from the cache.
fn fill_cached(s: &mut SphState, stale: &[bool]) {
    let p = &mut s.particles;
    for i in 0..p.len() {
        if p.phase[i].is_solid() && stale.get(i) != Some(&true) {
            p.volume[i] = s.solid_volume_by_id[p.id[i] as usize];
        }
    }
}

/// Records the solid volumes just computed, by particle id, with the positions they hold for
/// and whether each had a neighbour row.
fn store_solid_volumes(s: &mut SphState) {
    let p = &s.particles;
    let max_id = p.id.iter().copied().max().map_or(0, |m| m as usize + 1);
    s.solid_volume_by_id.clear();
    s.solid_volume_by_id.resize(max_id, f32::NAN);
    s.solid_volume_pos_by_id.resize(max_id, Vec3A::ZERO);
    s.solid_volume_row_by_id.clear();
    s.solid_volume_row_by_id.resize(max_id, false);
    let mut count = 0;
    for i in 0..p.len() {
        if p.phase[i].is_solid() {
            let id = p.id[i] as usize;
            s.solid_volume_by_id[id] = p.volume[i];
            s.solid_volume_pos_by_id[id] = p.pos[i];
            s.solid_volume_row_by_id[id] = !s.neighbors.of(i).is_empty();
            count += 1;
        }
    }
    s.solid_volume_count = count;
    s.solid_volume_rows_checked = s.list_builds;
}
