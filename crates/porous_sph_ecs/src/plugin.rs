//! The plugins: [`PorousSphPlugins`], a group of one plugin per physics, each adding its own
//! systems into the public sets of [`SphSchedule`] and its own resources.
//!
//! | plugin | owns |
//! | --- | --- |
//! | [`SphCorePlugin`] | config, packed state, statistics, ledger, requests, ids, fault, messages; `SphSchedule` with its sets; Δt, gravity ramp, scripted motion, gather, neighbour list, drift, scatter, topology, diagnostics; the driver in the host schedule; `bevy_time`'s `TimePlugin` when missing |
//! | [`FluidPlugin`] | emitters, solid volumes and fluid density, equation of state and wall pressure, the forces (gravity, viscosity and cohesion, pressure or the incompressible solve), shifting, wall guard |
//! | [`PorousPlugin`] | [`PorousSettings`](crate::PorousSettings) (materials, model, settings) and [`PorousFlow`](crate::PorousFlow) (state, caches): zones, porous density, porosity, saturation, pressures, mass exchange, absorption, emission, porous scatter |
//! | [`ElasticPlugin`] | [`ContactSettings`](crate::ContactSettings); the elastic Δt bound, elastic forces over rest neighbourhoods ([`ElasticRest`](crate::ElasticRest) on each body), contacts, the fluid's reaction on free solids |
//!
//! Cloth and rigid bodies will be plugins of the same group, adding their forces to
//! [`ForceSystems::NonPressure`] and their particles to the drift by [`Dynamics`].
//!
//! [`Dynamics`]: crate::Dynamics

use crate::messages::{ParticleAbsorbed, ParticleEmitted, SphFaulted};
use crate::resources::SphFault;
use crate::schedule::{advance, install_core, ForceSystems, SphSchedule, SphSystems, StageSystems};
use crate::stages;
use bevy_app::{App, FixedUpdate, Plugin, PluginGroup, PluginGroupBuilder};
use bevy_ecs::intern::Interned;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{LogLevel, ScheduleLabel};
use bevy_time::{Time, TimePlugin};

/// Every built-in physics: [`SphCorePlugin`], [`FluidPlugin`], [`PorousPlugin`],
/// [`ElasticPlugin`]. Members can be
/// configured with `.set(SphCorePlugin { .. })` or left out with `.disable::<PorousPlugin>()`.
///
/// ```
/// use bevy_app::App;
/// use porous_sph_ecs::{PorousPlugin, PorousSphPlugins};
/// use bevy_app::PluginGroup;
/// let mut app = App::new();
/// app.add_plugins(PorousSphPlugins.build().disable::<PorousPlugin>());
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub struct PorousSphPlugins;

impl PluginGroup for PorousSphPlugins {
    fn build(self) -> PluginGroupBuilder {
        PluginGroupBuilder::start::<Self>()
            .add(SphCorePlugin::default())
            .add(FluidPlugin)
            .add(PorousPlugin)
            .add(ElasticPlugin)
    }
}

/// The core: resources, messages, `SphSchedule` with its sets and core systems, and a driver
/// system in [`SphSystems::Step`] of the host schedule (default `FixedUpdate`) that advances
/// the simulation by the host's Δt (`Res<Time>`) with as many adaptive substeps as needed.
///
/// `FixedUpdate` only runs with `bevy_time`'s `TimePlugin`: this plugin adds it when it is
/// not added yet (add `TimePlugin`, `MinimalPlugins` or `DefaultPlugins` *before* the group to
/// bring your own). Each `app.update()` then runs as many fixed steps as real time has
/// passed; `TimeUpdateStrategy::FixedTimesteps(n)` runs exactly `n` (tests, offline runs).
#[derive(Debug, Clone)]
pub struct SphCorePlugin {
    /// Host schedule the driver runs in.
    pub schedule: Interned<dyn ScheduleLabel>,
    /// Ambiguity detection for `SphSchedule` (default `Warn`, so two unordered user systems
    /// do not break the host's build; the crate's own systems are ambiguity-free).
    pub ambiguity: LogLevel,
}

impl Default for SphCorePlugin {
    fn default() -> Self {
        Self {
            schedule: FixedUpdate.intern(),
            ambiguity: LogLevel::Warn,
        }
    }
}

impl SphCorePlugin {
    /// Drive the simulation from another host schedule.
    pub fn in_schedule(schedule: impl ScheduleLabel) -> Self {
        Self {
            schedule: schedule.intern(),
            ..Default::default()
        }
    }
}

impl Plugin for SphCorePlugin {
    fn build(&self, app: &mut App) {
        if !app.is_plugin_added::<TimePlugin>() {
            log::info!(
                "porous-sph: adding bevy_time::TimePlugin (the simulation is driven by the \
                 host's Time); add it before PorousSphPlugins to configure it yourself"
            );
            app.add_plugins(TimePlugin);
        }
        install_core(app.world_mut(), self.ambiguity);
        app.add_message::<SphFaulted>()
            .add_message::<ParticleAbsorbed>()
            .add_message::<ParticleEmitted>();
        app.configure_sets(
            self.schedule,
            (
                SphSystems::First,
                SphSystems::Prepare,
                SphSystems::Step,
                SphSystems::Writeback,
                SphSystems::Last,
            )
                .chain(),
        );
        app.add_systems(self.schedule, drive_substeps.in_set(SphSystems::Step));
    }
}

/// The liquid: emitters, density, equation of state, forces, shifting, wall guard.
#[derive(Debug, Clone, Copy, Default)]
pub struct FluidPlugin;

impl Plugin for FluidPlugin {
    fn build(&self, app: &mut App) {
        let world = app.world_mut();
        init_fluid_timers(world);
        let mut schedules = world.resource_mut::<Schedules>();
        let schedule = schedules
            .get_mut(SphSchedule)
            .expect("FluidPlugin needs SphCorePlugin first (use PorousSphPlugins)");
        add_fluid_systems(schedule);
    }
}

/// Porous flow ([LAD08] §3–4).
#[derive(Debug, Clone, Copy, Default)]
pub struct PorousPlugin;

impl Plugin for PorousPlugin {
    fn build(&self, app: &mut App) {
        let world = app.world_mut();
        crate::porous_stage::init_porous_resources(world);
        let mut schedules = world.resource_mut::<Schedules>();
        let schedule = schedules
            .get_mut(SphSchedule)
            .expect("PorousPlugin needs SphCorePlugin first (use PorousSphPlugins)");
        crate::porous_stage::add_porous_systems(schedule);
    }
}

/// SPH elastic solids (issue 12, [BIT09] with the Bonet–Lok or quadratic gradient
/// correction): bodies with an [`ElasticBody`](crate::ElasticBody) get elastic forces, contacts
/// and the fluid's reaction, and bound Δt by their wave speed ([`crate::elastic_stage`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct ElasticPlugin;

impl Plugin for ElasticPlugin {
    fn build(&self, app: &mut App) {
        let world = app.world_mut();
        crate::elastic_stage::init_elastic_resources(world);
        let mut schedules = world.resource_mut::<Schedules>();
        let schedule = schedules
            .get_mut(SphSchedule)
            .expect("ElasticPlugin needs SphCorePlugin first (use PorousSphPlugins)");
        crate::elastic_stage::add_elastic_systems(schedule);
    }
}

/// The fluid plugin's part timers.
pub(crate) fn init_fluid_timers(world: &mut World) {
    world
        .resource_mut::<crate::resources::SphStats>()
        .register_part(stages::forces::FLUID_FORCES_TIMER);
}

/// The fluid's systems, each in its set.
pub(crate) fn add_fluid_systems(s: &mut Schedule) {
    use StageSystems as St;
    s.add_systems((
        stages::emit::emit_inflow.in_set(St::Emit),
        stages::density::compute_density.in_set(St::FluidDensity),
        stages::pressure::compute_pressure.in_set(St::FluidPressure),
        stages::forces::fluid_non_pressure_forces
            .run_if(stages::forces::incompressible)
            .in_set(ForceSystems::NonPressure),
        stages::forces::fluid_pressure_forces.in_set(ForceSystems::Pressure),
        stages::shifting::shift_positions
            .run_if(stages::shifting::shifting_enabled)
            .in_set(St::Shift),
        stages::integrate::guard_walls
            .run_if(stages::integrate::wall_guard_enabled)
            .in_set(St::WallGuard),
    ));
}

/// Advances the simulation by the host's `Time` delta. A fault is logged, sent as
/// [`SphFaulted`] and left in [`SphFault`]; the simulation stops advancing while it is set.
pub fn drive_substeps(world: &mut World) {
    if world.resource::<SphFault>().0.is_some() {
        return;
    }
    let dt = world
        .get_resource::<Time>()
        .map_or(0.0, |t| t.delta_secs_f64());
    if dt <= 0.0 {
        return;
    }
    if let Err(e) = advance(world, dt) {
        world.resource_mut::<SphFault>().0 = Some(e);
    }
}
