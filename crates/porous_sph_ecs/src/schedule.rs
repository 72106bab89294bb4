//! `SphSchedule` (one substep), its ordered public sets, and the drivers that run it.

use crate::resources::*;
use crate::stages;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{LogLevel, ScheduleBuildSettings, ScheduleLabel};

/// The schedule that runs exactly one SPH substep. Run it with [`step`] or [`advance`]; in a
/// `bevy_app` host the [`crate::PorousSphPlugin`] drives it from the host schedule.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct SphSchedule;

/// Outer sets in the host schedule (default `FixedUpdate`), chained in this order. The driver
/// runs in `Step`; `First`/`Last` are empty hooks.
#[derive(SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
pub enum SphSystems {
    /// Empty hook before everything.
    First,
    /// Host-side preparation (user systems that set up the next frame).
    Prepare,
    /// Runs [`SphSchedule`] as many times as the adaptive Δt needs for the host's tick.
    Step,
    /// Host-side reads of the new state (rendering sync, metrics).
    Writeback,
    /// Empty hook after everything.
    Last,
}

/// The stages of one substep, chained in this order. Insert a system between two stages with
/// `.after(SphStepSystems::A).before(SphStepSystems::B)`, or into `First`/`Last`.
///
/// 1. `First` — empty hook.
/// 2. `Timestep` — ramps gravity in (`SphConfig::gravity_ramp`); reads last substep's speeds
///    and accelerations, writes `SphState::dt`; moves
///    scripted bodies (sets boundary velocities); emitters spawn inflow (commands).
/// 3. `Gather` — components → `SphState::particles`, sorted by grid cell; `slot_of` valid.
/// 4. `Neighbors` — `SphState::neighbors` (CSR) valid.
/// 5. `Density` — solid volumes, fluid `density` and `volume`; porous solid density, porosity
///    (Eq 5), saturation (Eq 2), bulk rest density (Eq 11).
/// 6. `Pressure` — fluid `pressure` (EOS), wall pressure and ghost velocity; pore pressure
///    (Eq 6), capillary pressure (Eq 4), potential.
/// 7. `PorousFlow` — porous mass exchange (Eq 3, 7–10, §4.1–4.2); fluid `mass` may change.
/// 8. `Forces` — `acc` valid, in the chained sets of [`ForceSystems`]: `Body` (gravity on every
///    free particle), `NonPressure` (viscosity, cohesion; solids' forces), `User` (user forces
///    add to `acc`), `Pressure` (the equation-of-state pressure, with the fluid's viscosity and
///    cohesion in the same pass, or the incompressible solve, which sees all of `acc`).
/// 9. `Integrate` — `vel`, `pos` advanced by Δt by each particle's dynamics (free, kinematic,
///    fixed); periodic wrap; then, only when
///    `FluidParams::shifting` is set, particle shifting (positions and velocities corrected);
///    then the wall guard (`porous_sph_core::wall_guard`): no fluid centre inside a solid;
///    last (elastic) the skeletons' bulk volume change of the guard's corrections.
/// 10. `Scatter` — arrays → components.
/// 11. `Topology` — spawn/despawn requests, sinks and domain outflow applied as commands.
/// 12. `Diagnostics` — `SphStats` updated, time advanced.
/// 13. `Last` — empty hook.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SphStepSystems {
    /// Empty hook.
    First,
    /// Choose Δt, scripted motion, emitters.
    Timestep,
    /// Components into packed arrays.
    Gather,
    /// Neighbour list.
    Neighbors,
    /// Densities, volumes, porosity, saturation.
    Density,
    /// Pressures and potentials.
    Pressure,
    /// Porous mass exchange.
    PorousFlow,
    /// Accelerations.
    Forces,
    /// Time integration.
    Integrate,
    /// Packed arrays back into components.
    Scatter,
    /// Spawns and despawns.
    Topology,
    /// Statistics.
    Diagnostics,
    /// Empty hook.
    Last,
}

/// The systems each plugin adds, as sets, for ordering inside a stage (every stage set of
/// [`SphStepSystems`] is chained; within a stage these sets order the plugins' systems).
/// Insert a system relative to them, for example
/// `.in_set(SphStepSystems::Integrate).after(StageSystems::Drift)`.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StageSystems {
    /// `Timestep`: gravity ramp (core).
    GravityRamp,
    /// `Timestep`: physics plugins set their Δt bounds in [`crate::StepLimits`].
    StepLimits,
    /// `Timestep`: Δt choice (core).
    ChooseDt,
    /// `Timestep`: scripted bodies' velocities (core).
    ScriptedMotion,
    /// `Timestep`: emitters' inflow (fluid).
    Emit,
    /// `Gather` (core).
    Gather,
    /// `Neighbors`: the list (core).
    NeighborList,
    /// `Neighbors`: porous zones (porous).
    PorousZones,
    /// `Density`: solid volumes and fluid density (fluid).
    FluidDensity,
    /// `Density`: porous density, porosity, saturation, pressures (porous).
    PorousDensity,
    /// `Density`: the pore space of elastic skeletons from their J, and which of their
    /// particles are saturated and solved with the body (elastic).
    SkeletonPores,
    /// `Pressure`: equation of state and wall pressure (fluid).
    FluidPressure,
    /// `PorousFlow`: mass exchange (porous).
    PorousExchange,
    /// `Integrate`: the drift of every free and kinematic particle (core).
    Drift,
    /// `Integrate`: particle shifting (fluid).
    Shift,
    /// `Integrate`: the wall guard (fluid).
    WallGuard,
    /// `Scatter`: arrays into components (core).
    Scatter,
    /// `Scatter`: porous components (porous).
    PorousScatter,
    /// `Topology` (core).
    Topology,
    /// `Diagnostics` (core).
    Diagnostics,
}

/// The sets of the `Forces` stage, chained in this order. Non-pressure forces come first, so
/// the pressure solve (weakly compressible or incompressible) sees them all; a user force
/// goes in [`ForceSystems::User`] and adds to `SphState::particles.acc`.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ForceSystems {
    /// Clears `acc` and adds body forces (gravity) of every free particle.
    Body,
    /// Viscosity, cohesion and other non-pressure pair forces of the built-in physics.
    NonPressure,
    /// User forces: add to `acc` of the particles they act on (valid `density`, `volume`).
    User,
    /// The pressure force, from the equation of state or the incompressible solve.
    Pressure,
    /// Velocity-level contact of free solids with walls and kinematic bodies, from all the
    /// forces before it (their approach is removed; Coulomb friction).
    Contact,
    /// The pore-water pressure of saturated deforming skeletons, solved implicitly from all
    /// the forces before it (elastic).
    PoreWater,
}

/// Builds the substep schedule with its chained sets and the core systems (time step,
/// gather, neighbour list, drift, scatter, topology, diagnostics), a single-threaded executor
/// (parallelism lives inside stages, with rayon) and the given ambiguity detection level.
/// The physics plugins add their systems to it ([`crate::plugin`]).
pub fn build_schedule(ambiguity: LogLevel) -> Schedule {
    use SphStepSystems::*;
    use StageSystems as St;
    let mut s = Schedule::new(SphSchedule);
    s.set_executor(bevy_ecs::schedule::SingleThreadedExecutor::default());
    s.set_build_settings(ScheduleBuildSettings {
        ambiguity_detection: ambiguity,
        ..Default::default()
    });
    s.configure_sets(
        (
            First,
            Timestep,
            Gather,
            Neighbors,
            Density,
            Pressure,
            PorousFlow,
            Forces,
            Integrate,
            Scatter,
            Topology,
            Diagnostics,
            Last,
        )
            .chain(),
    );
    s.configure_sets((
        (
            St::GravityRamp,
            St::StepLimits,
            St::ChooseDt,
            St::ScriptedMotion,
            St::Emit,
        )
            .chain()
            .in_set(Timestep),
        St::Gather.in_set(Gather),
        (St::NeighborList, St::PorousZones)
            .chain()
            .in_set(Neighbors),
        (St::FluidDensity, St::PorousDensity, St::SkeletonPores)
            .chain()
            .in_set(Density),
        St::FluidPressure.in_set(Pressure),
        St::PorousExchange.in_set(PorousFlow),
        (
            ForceSystems::Body,
            ForceSystems::NonPressure,
            ForceSystems::User,
            ForceSystems::Pressure,
            ForceSystems::Contact,
            ForceSystems::PoreWater,
        )
            .chain()
            .in_set(Forces),
        (St::Drift, St::Shift, St::WallGuard)
            .chain()
            .in_set(Integrate),
        (St::Scatter, St::PorousScatter).chain().in_set(Scatter),
        St::Topology.in_set(Topology),
        St::Diagnostics.in_set(Diagnostics),
    ));
    s.add_systems((
        stages::timestep::ramp_gravity.in_set(St::GravityRamp),
        stages::timestep::choose_timestep.in_set(St::ChooseDt),
        stages::timestep::move_scripted_bodies.in_set(St::ScriptedMotion),
        stages::gather::gather_particles.in_set(St::Gather),
        stages::neighbors::find_neighbors.in_set(St::NeighborList),
        stages::forces::apply_body_forces.in_set(ForceSystems::Body),
        stages::integrate::integrate_particles.in_set(St::Drift),
        stages::scatter::scatter_particles.in_set(St::Scatter),
        stages::topology::apply_topology.in_set(St::Topology),
        stages::diagnostics::record_diagnostics.in_set(St::Diagnostics),
    ));
    s
}

/// Installs the resources, messages and `SphSchedule` with every built-in physics (core, fluid,
/// porous, elastic) into a bare `World` (hosts without `bevy_app`), with ambiguity detection `Warn`
/// for user systems added later. In a `bevy_app` host add [`crate::PorousSphPlugins`]
/// instead. Messages are not cleared between frames in a bare `World`: read them with a
/// `MessageCursor`, or call `Messages::update` yourself.
pub fn install(world: &mut World) {
    install_with(world, LogLevel::Warn);
}

/// [`install`] with a chosen ambiguity detection level.
pub fn install_with(world: &mut World, ambiguity: LogLevel) {
    install_core(world, ambiguity);
    let mut schedules = world.resource_mut::<Schedules>();
    let mut schedule = schedules.remove(SphSchedule).expect("installed above");
    crate::plugin::add_fluid_systems(&mut schedule);
    crate::porous_stage::add_porous_systems(&mut schedule);
    crate::elastic_stage::add_elastic_systems(&mut schedule);
    world.add_schedule(schedule);
    crate::plugin::init_fluid_timers(world);
    crate::porous_stage::init_porous_resources(world);
    crate::elastic_stage::init_elastic_resources(world);
}

/// The core resources, messages, observers and the schedule with the core systems.
pub(crate) fn install_core(world: &mut World, ambiguity: LogLevel) {
    world.init_resource::<SphConfig>();
    world.init_resource::<SphState>();
    world.init_resource::<SphStats>();
    world.init_resource::<SphRequests>();
    world.init_resource::<SphLedger>();
    world.init_resource::<ParticleIds>();
    world.init_resource::<SphFault>();
    world.init_resource::<StepLimits>();
    world.init_resource::<crate::components::BodyCount>();
    crate::messages::init_messages(world);
    world.add_observer(crate::external_removal::book_external_removal);
    world.add_observer(crate::components::follow_body);
    world.add_observer(crate::components::leave_body);
    world.add_schedule(build_schedule(ambiguity));
}

/// Runs one substep. Returns the Δt taken (s).
///
/// # Errors
/// A non-finite value found between stages, naming the stage and the particle.
pub fn step(world: &mut World) -> Result<f32, SphError> {
    world.run_schedule(SphSchedule);
    if let Some(e) = world.resource_mut::<SphFault>().0.take() {
        crate::messages::report_fault(world, &e);
        return Err(e);
    }
    Ok(world.resource::<SphState>().dt)
}

/// Advances the simulation by `duration` seconds with adaptive substeps, landing exactly on the
/// end time. Returns the number of substeps taken.
///
/// # Errors
/// A non-finite value (stage and particle named) or a collapsed time step.
pub fn advance(world: &mut World, duration: f64) -> Result<u32, SphError> {
    let target = world.resource::<SphState>().time + duration;
    world.resource_mut::<SphState>().target_time = Some(target);
    let limit = world.resource::<SphConfig>().max_substeps_per_advance;
    let mut n = 0u32;
    while world.resource::<SphState>().time < target {
        step(world)?;
        n += 1;
        if n > limit {
            let e = SphError::TooManySubsteps(limit);
            crate::messages::report_fault(world, &e);
            return Err(e);
        }
    }
    world.resource_mut::<SphState>().target_time = None;
    Ok(n)
}
