//! `Integrate`: advance velocities and positions.

use super::check_finite_vec;
use crate::resources::{SphConfig, SphFault, SphLedger, SphState, SphStats};
use bevy_ecs::prelude::*;
use porous_sph_core::integrate::symplectic_euler;
use porous_sph_core::kernel::SUPPORT_RATIO;
use porous_sph_core::wall_guard::{guard_fluid, WALL_GUARD_LEVEL};
use std::time::Instant;

/// Symplectic Euler over Δt ([`symplectic_euler`]).
pub fn integrate_particles(
    config: Res<SphConfig>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
    mut fault: ResMut<SphFault>,
) {
    let t0 = Instant::now();
    let s = &mut *state;
    let dt = s.dt;
    s.prev_pos.clone_from(&s.particles.pos);
    s.guard_body_shifts.clear();
    symplectic_euler(&mut s.particles, dt, &config.periodic);
    check_finite_vec(s, &mut fault, &s.particles.vel, "Integrate", "velocity");
    check_finite_vec(s, &mut fault, &s.particles.pos, "Integrate", "position");
    stats.last.integrate = t0.elapsed();
    // The shifting pass (when enabled) runs after this one and overwrites its time.
    stats.last.shifting = std::time::Duration::ZERO;
}

/// Run condition of [`guard_walls`]: `SphConfig::wall_guard`.
pub fn wall_guard_enabled(config: Res<SphConfig>) -> bool {
    config.wall_guard
}

/// The wall guard after the drift and any shifting ([`guard_fluid`]): no fluid particle's
/// centre reaches the solids' colour-field level [`WALL_GUARD_LEVEL`] (their surface); the
/// momentum it takes from the fluid is booked to the solids' bodies in [`SphLedger`]. Its time
/// is added to the `integrate` stage time.
pub fn guard_walls(
    config: Res<SphConfig>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
    mut ledger: ResMut<SphLedger>,
) {
    let t0 = Instant::now();
    let s = &mut *state;
    if s.prev_pos.len() != s.particles.len() {
        return;
    }
    // Solids keep the nominal h: the list holds every fluid–solid pair within 2h of the
    // positions before the drift; the field reaches one spacing beyond the barrier.
    let reach = SUPPORT_RATIO * config.nominal_h() - config.spacing;
    let report = guard_fluid(
        &mut s.particles,
        config.kernel,
        &s.prev_pos,
        &s.neighbors,
        &config.periodic,
        WALL_GUARD_LEVEL,
        config.spacing,
        reach,
    );
    s.guard_body_shifts = report.body_shifts;
    stats.guard_hits += report.hits;
    stats.guard_pushed_out += report.pushed_out;
    stats.guard_clamped += report.clamped;
    let ledger = &mut *ledger;
    for (body, imp) in report.impulses {
        crate::resources::book_impulse(
            &mut ledger.guard_impulse_by_body,
            &mut ledger.guard_impulse_walls,
            body,
            imp,
        );
    }
    stats.last.integrate += t0.elapsed();
}
