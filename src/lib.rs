//! # porous-sph
//!
//! Liquid flowing into, through and out of porous deformable bodies, after Lenaerts, Adams &
//! Dutré, *Porous Flow in Particle-Based Fluid Simulations* (SIGGRAPH 2008), as a `bevy_ecs`
//! plugin. This facade re-exports the workspace crates:
//!
//! - [`core`]: pure numerics (kernels, neighbour search, WCSPH, porous flow);
//! - [`ecs`]: components, [`SphSchedule`] and its ordered sets, [`PorousSphPlugin`];
//! - [`io`]: scene files, particle files, metrics, previews.
//!
//! ```
//! use bevy_app::App;
//! use porous_sph::prelude::*;
//!
//! let mut app = App::new();
//! app.add_plugins(PorousSphPlugin::default());
//! ```

pub use porous_sph_core as core;
pub use porous_sph_ecs as ecs;
pub use porous_sph_io as io;

pub use porous_sph_ecs::{PorousSphPlugin, SphSchedule, SphStepSystems, SphSystems};

/// The most used items.
pub mod prelude {
    pub use porous_sph_core::{Kernel, KernelKind, Phase};
    pub use porous_sph_ecs::{
        advance, install, step, AbsorbedMass, Body, BodyParticles, Boundary, Fluid, Mass, Particle,
        ParticleOf, Porous, PorousSphPlugin, Position, Saturation, SmoothingLength, SphConfig,
        SphLedger, SphRequests, SphSchedule, SphState, SphStats, SphStepSystems, SphSystems,
        Velocity,
    };
}

/// The README's code blocks, compiled and run as doctests so the documentation cannot drift.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
