//! `PorousSphPlugin`: drives [`SphSchedule`] from a host `bevy_app` schedule.

use crate::resources::SphFault;
use crate::schedule::{advance, install_with, SphSystems};
use bevy_app::{App, FixedUpdate, Plugin};
use bevy_ecs::intern::Interned;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{LogLevel, ScheduleLabel};
use bevy_time::Time;

/// The plugin: installs the resources and [`SphSchedule`], and adds a driver system in
/// [`SphSystems::Step`] of the host schedule (default `FixedUpdate`) that advances the
/// simulation by the host's Δt (`Res<Time>`) with as many adaptive substeps as needed.
///
/// ```
/// use bevy_app::App;
/// use porous_sph_ecs::PorousSphPlugin;
/// let mut app = App::new();
/// app.add_plugins(PorousSphPlugin::default());
/// ```
#[derive(Debug, Clone)]
pub struct PorousSphPlugin {
    /// Host schedule the driver runs in.
    pub schedule: Interned<dyn ScheduleLabel>,
    /// Ambiguity detection for `SphSchedule` (default `Warn`, so two unordered user systems
    /// do not break the host's build; the crate's own systems are ambiguity-free).
    pub ambiguity: LogLevel,
}

impl Default for PorousSphPlugin {
    fn default() -> Self {
        Self {
            schedule: FixedUpdate.intern(),
            ambiguity: LogLevel::Warn,
        }
    }
}

impl PorousSphPlugin {
    /// Drive the simulation from another host schedule.
    pub fn in_schedule(schedule: impl ScheduleLabel) -> Self {
        Self {
            schedule: schedule.intern(),
            ..Default::default()
        }
    }
}

impl Plugin for PorousSphPlugin {
    fn build(&self, app: &mut App) {
        install_with(app.world_mut(), self.ambiguity);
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

/// Advances the simulation by the host's `Time` delta. A stage fault is left in
/// [`SphFault`] for the host to read (the simulation stops advancing while it is set).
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
