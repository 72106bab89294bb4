//! The ECS layer of porous-sph: particles and bodies as entities, the one-substep
//! [`SphSchedule`] with its ordered public stage sets [`SphStepSystems`], and
//! [`PorousSphPlugins`] for `bevy_app` hosts ([`install`] for bare `World`s).
//!
//! Data path of a substep: `Gather` copies components into packed, cell-sorted arrays
//! ([`SphState`]); the stages run `porous_sph_core` kernels over them with rayon; `Scatter`
//! writes back; `Topology` applies spawns and despawns as commands.

pub mod components;
pub mod elastic_stage;
pub mod external_removal;
pub mod messages;
pub mod plugin;
pub mod pore_water_stage;
pub mod porous_stage;
pub mod resources;
pub mod schedule;
pub mod spawn;
pub mod stages;

pub use components::*;
pub use elastic_stage::{ContactSettings, ElasticBody, ElasticRest, SurfaceFriction};
pub use messages::{ParticleAbsorbed, ParticleEmitted, SphFaulted};
pub use plugin::{ElasticPlugin, FluidPlugin, PorousPlugin, PorousSphPlugins, SphCorePlugin};
pub use pore_water_stage::{PoreWater, SurfaceLoad};
pub use porous_stage::{PorousFlow, PorousSettings};
pub use resources::*;
pub use schedule::{
    advance, build_schedule, install, install_with, step, ForceSystems, SphSchedule,
    SphStepSystems, SphSystems, StageSystems,
};
pub use spawn::{fluid_bundle, spawn_boundary, spawn_fluid, BodyBuilder, BodyError};
