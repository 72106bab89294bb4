//! `Timestep`: choose Δt, move scripted bodies.

use crate::components::{BodyParticles, Motion, Position, Velocity};
use crate::resources::{
    SphConfig, SphError, SphFault, SphState, SphStats, StepLimits, DT_HISTORY_LEN,
};
use bevy_ecs::prelude::*;
use porous_sph_core::integrate::choose_dt;
use porous_sph_core::Phase;
use std::time::Instant;

/// Ramps gravity in over `SphConfig::gravity_ramp` seconds (nothing to do without a ramp).
pub fn ramp_gravity(state: Res<SphState>, mut config: ResMut<SphConfig>) {
    if config.gravity_ramp > 0.0 {
        let f = SphConfig::gravity_ramp_factor(config.gravity_ramp, state.time);
        config.fluid.gravity = config.full_gravity * f as f32;
    }
}

/// Chooses Δt (CFL on the smallest fluid h, force and viscous bounds, capped by `max_dt`, and
/// the plugins' [`StepLimits`]) from the previous substep's state and shortens it to land on the driver's target time.
pub fn choose_timestep(
    mut state: ResMut<SphState>,
    config: Res<SphConfig>,
    limits: Option<Res<StepLimits>>,
    mut stats: ResMut<SphStats>,
    mut fault: ResMut<SphFault>,
) {
    let t0 = Instant::now();
    stats.last.clear_parts();
    let tp = &config.timestep;
    let mut dt = if state.particles.is_empty() {
        config.first_dt()
    } else {
        choose_dt(&state.particles, &config.fluid, tp).dt
    };
    if let Some((_, bound)) = limits.as_deref().and_then(StepLimits::min) {
        dt = dt.min(bound);
    }
    let mut dt = dt as f64;
    if (dt as f32) < config.min_dt && fault.0.is_none() {
        fault.0 = Some(collapse_error(&state, &config, dt as f32));
        // Take the floor so that the stages after this one stay finite.
        dt = config.min_dt as f64;
    }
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
    let dt_now = state.dt;
    let history = &mut state.dt_history;
    if history.len() == DT_HISTORY_LEN {
        history.pop_front();
    }
    history.push_back(dt_now);
    stats.last.timestep = t0.elapsed();
}

/// Names the bound of [`choose_dt`] that collapsed Δt and the particle behind it.
fn collapse_error(state: &SphState, config: &SphConfig, dt: f32) -> SphError {
    let p = &state.particles;
    let fp = &config.fluid;
    let tp = &config.timestep;
    let fluid = (0..p.len()).filter(|&i| p.phase[i] == Phase::Fluid);
    let argmax = |f: &dyn Fn(usize) -> f32| {
        fluid
            .clone()
            .map(|i| (f(i), i))
            .fold((f32::MIN, 0), |a, b| if b.0 > a.0 { b } else { a })
    };
    let (vmax, iv) = argmax(&|i| p.vel[i].length());
    let (amax, ia) = argmax(&|i| p.acc[i].length());
    let (neg_h, ih) = argmax(&|i| -p.h[i]);
    let hmin = -neg_h;
    let signal = if fp.pressure_solver.is_wcsph() {
        fp.sound_speed + vmax
    } else {
        vmax
    };
    // Each bound of `choose_dt` with what sets it; the smallest is the culprit.
    let mut bounds = vec![(
        tp.cfl * hmin / signal.max(f32::MIN_POSITIVE),
        "CFL",
        "speed",
        vmax,
        iv,
    )];
    if fp.pressure_solver.is_wcsph() && amax > 0.0 {
        bounds.push((
            tp.force_factor * (hmin / amax).sqrt(),
            "force",
            "acceleration",
            amax,
            ia,
        ));
    }
    if fp.kinematic_viscosity > 0.0 {
        bounds.push((
            tp.viscous_factor * hmin * hmin / fp.kinematic_viscosity,
            "viscous",
            "h",
            hmin,
            ih,
        ));
    }
    let (_, bound, quantity, value, slot) = bounds
        .into_iter()
        .fold(
            None,
            |best: Option<(f32, &'static str, &'static str, f32, usize)>, b| match best {
                Some(x) if x.0 <= b.0 => Some(x),
                _ => Some(b),
            },
        )
        .expect("the CFL bound is always there");
    SphError::TimestepCollapsed {
        dt,
        min_dt: config.min_dt,
        bound,
        quantity,
        value,
        particle: p.id.get(slot).copied().unwrap_or(u64::MAX),
        step: state.step,
        time: state.time,
        history: state.dt_history.iter().copied().collect(),
    }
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
