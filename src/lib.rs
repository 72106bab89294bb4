//! # porous-sph
//!
//! Liquid flowing into, through and out of porous deformable bodies, after Lenaerts, Adams &
//! Dutré, *Porous Flow in Particle-Based Fluid Simulations* (SIGGRAPH 2008), as a `bevy_ecs`
//! plugin. This facade re-exports the workspace crates, each with its own pages:
//!
//! - [`core`]: pure numerics (kernels, neighbour search, WCSPH and the incompressible solve,
//!   porous flow, the wall guard), on packed arrays, without ECS;
//! - [`ecs`]: components, [`SphSchedule`] and its ordered sets, the plugin group
//!   [`PorousSphPlugins`] (one plugin per physics), [`BodyBuilder`](ecs::BodyBuilder);
//! - [`io`]: the scene files ([`io::scene`], the schema reference), particle files, metrics,
//!   previews, and [`load_scene`] in one call.
//!
//! The architecture, the equation map and the validation cases are in the repository's
//! `docs/` folder (`docs/design.md`, `docs/validation.md`).
//!
//! ```
//! use bevy_app::App;
//! use bevy_time::TimeUpdateStrategy;
//! use porous_sph::prelude::*;
//!
//! let mut app = App::new();
//! app.add_plugins(PorousSphPlugins); // brings bevy_time's TimePlugin when missing
//! // Exactly one fixed step (1/64 s of simulated time) per update, whatever the wall clock.
//! app.insert_resource(TimeUpdateStrategy::FixedTimesteps(1));
//! app.world_mut().resource_mut::<SphConfig>().spacing = 0.01;
//! spawn_fluid(app.world_mut(), &[glam::Vec3A::new(0.0, 0.0, 1.0)], glam::Vec3::ZERO);
//! for _ in 0..3 {
//!     app.update();
//! }
//! assert!(app.world().resource::<SphState>().time > 0.0);
//! ```

#[doc(inline)]
pub use porous_sph_core as core;
#[doc(inline)]
pub use porous_sph_ecs as ecs;
#[doc(inline)]
pub use porous_sph_io as io;

pub use porous_sph_ecs::{
    ElasticPlugin, FluidPlugin, PorousPlugin, PorousSphPlugins, SphCorePlugin, SphSchedule,
    SphStepSystems, SphSystems,
};
pub use porous_sph_io::spawn::{LoadError, LoadedScene};

use bevy_ecs::world::World;
use std::path::Path;

/// Loads a scene file (`assets/scenes/*.ron`) and spawns it into a world that has the plugin
/// installed, in one call ([`io::spawn::load_scene_into`]).
///
/// # Errors
/// The scene's file and line, the field and what is wrong.
pub fn load_scene(world: &mut World, path: impl AsRef<Path>) -> Result<LoadedScene, LoadError> {
    porous_sph_io::spawn::load_scene_into(world, path.as_ref())
}

/// `app.load_scene(path)`: [`load_scene`] into an `App`'s world.
pub trait LoadSceneExt {
    /// Loads the scene file at `path` into the app's world (after `PorousSphPlugins`).
    ///
    /// # Errors
    /// The scene's file and line, the field and what is wrong.
    fn load_scene(&mut self, path: impl AsRef<Path>) -> Result<LoadedScene, LoadError>;
}

impl LoadSceneExt for bevy_app::App {
    fn load_scene(&mut self, path: impl AsRef<Path>) -> Result<LoadedScene, LoadError> {
        load_scene(self.world_mut(), path)
    }
}

/// What the README uses: plugins, components, resources, sets, spawning and loading.
pub mod prelude {
    pub use crate::{load_scene, LoadSceneExt};
    pub use porous_sph_core::elastic::{ElasticMaterial, ElasticModel, GradientCorrection};
    pub use porous_sph_core::porous::PorousMaterial;
    pub use porous_sph_core::{DynamicsKind, Kernel, KernelKind, Phase};
    pub use porous_sph_ecs::{
        advance, fluid_bundle, install, spawn_boundary, spawn_fluid, step, AbsorbedMass, Body,
        BodyBuilder, BodyError, BodyParticles, Boundary, ContactSettings, Dynamics, Elastic,
        ElasticBody, ElasticPlugin, ElasticRest, Fluid, FluidPlugin, ForceSystems, Mass, Motion,
        Particle, ParticleAbsorbed, ParticleEmitted, ParticleOf, PoreWater, Porous, PorousFlow,
        PorousPlugin, PorousSettings, PorousSphPlugins, Position, Saturation, SmoothingLength,
        SphConfig, SphCorePlugin, SphError, SphFault, SphFaulted, SphLedger, SphRequests,
        SphSchedule, SphState, SphStats, SphStepSystems, SphSystems, StageSystems, SurfaceFriction,
        SurfaceLoad, Velocity,
    };
}

/// The README's code blocks, compiled and run as doctests so the documentation cannot drift.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
