//! Components: particles are entities; bodies are entities their particles point to.
//!
//! Outside a substep the components are the truth; between `Gather` and `Scatter` the packed
//! arrays of [`crate::SphState`] are (see [`crate::SphStepSystems`]).

use bevy_ecs::prelude::*;
use glam::Vec3;
use porous_sph_core::Phase;

/// Every SPH particle has one. `id` is assigned by the plugin ([`crate::ParticleIds`]) and is
/// stable for the particle's life (unlike `Entity`, it does not depend on what else the host
/// spawns), so seeded randomness and particle files are reproducible.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct Particle {
    /// Stable particle id.
    pub id: u64,
    /// What the particle is.
    pub phase: Phase,
    /// Index of its body ([`Body::index`]), or [`porous_sph_core::state::NO_BODY`].
    pub body: u32,
}

/// Position (m).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct Position(pub Vec3);

/// Velocity (m/s). For boundary particles: the prescribed wall velocity.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct Velocity(pub Vec3);

/// Mass (kg), f64 so that mass bookkeeping holds to round-off. For a porous particle: the dry
/// solid mass m_i ([LAD08] Eq. 2 note); its absorbed liquid is [`AbsorbedMass`].
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct Mass(pub f64);

/// Smoothing length h (m); the kernel support radius is 2h.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct SmoothingLength(pub f32);

/// Marker: a free liquid particle.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Fluid;

/// Marker: a static or scripted impermeable boundary particle.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Boundary;

/// A porous particle ([LAD08] §3.1): `material` indexes [`crate::PorousMaterials`].
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct Porous {
    /// Index of the particle's porous material.
    pub material: u16,
    /// Fixed saturation (a source or reservoir particle): its absorbed mass never changes;
    /// what it gives or takes is counted as inflow or outflow.
    pub fixed: bool,
    /// For a fixed particle: free-surface height (m, along −g) of the reservoir it stands
    /// for; its pore-water pressure is hydrostatic below that level (0 above). `None`: 0.
    pub water_level: Option<f64>,
    /// Rest solid density ρ^s_0,i (kg/m³) of this particle in the rest configuration ([LAD08]
    /// Eq. 5–6 read per particle, docs/design.md §3); 0 until the first substep computes it.
    pub rest_solid_density: f64,
    /// Permeability tensor K (m²) of this particle, symmetric, row-major 3×3.
    pub permeability: [[f64; 3]; 3],
    /// Liquid already debited at a seepage face, waiting to be emitted as a droplet (kg); part
    /// of the liquid total.
    pub seep_pending: f64,
    /// For a fixed particle: liquid it has given to its neighbours since the start (kg;
    /// negative: taken), so a sink's outflow or a reservoir's supply is the sum over its body.
    pub fixed_given: f64,
}

/// Absorbed liquid mass m^p_i (kg) of a porous particle ([LAD08] Eq. 2).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct AbsorbedMass(pub f64);

/// Saturation S_i ∈ [0, 1] of a porous particle ([LAD08] Eq. 2), written by `Scatter`.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct Saturation(pub f32);

/// Marker: an elastic solid particle (stage not in this release).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Elastic;

/// Marker: a cloth particle (stage not in this release).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Cloth;

/// Marker: a rigid-body particle (stage not in this release).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Rigid;

/// A body (a sponge, a wall): its particles point to it with [`ParticleOf`].
#[derive(Component, Debug, Clone, PartialEq)]
pub struct Body {
    /// Name from the scene (unique).
    pub name: String,
    /// Index of the body in the packed arrays' `body` column.
    pub index: u32,
}

/// Relationship: this particle belongs to a body.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
#[relationship(relationship_target = BodyParticles)]
pub struct ParticleOf(pub Entity);

/// The particles of a body; despawning the body despawns them (`linked_spawn`).
#[derive(Component, Debug, Default)]
#[relationship_target(relationship = ParticleOf, linked_spawn)]
pub struct BodyParticles(Vec<Entity>);

impl BodyParticles {
    /// The body's particle entities.
    pub fn entities(&self) -> &[Entity] {
        &self.0
    }
}

/// Scripted kinematic motion of a body (its particles move with it; they are not integrated).
#[derive(Component, Debug, Clone, PartialEq)]
pub enum Motion {
    /// Constant velocity (m/s) between `start` and `stop` (s).
    Translate {
        /// Velocity (m/s).
        velocity: Vec3,
        /// Start time (s).
        start: f64,
        /// Stop time (s).
        stop: f64,
    },
    /// Rotation about `center` around unit `axis` at `angular_velocity` (rad/s).
    Rotate {
        /// Centre of rotation (m).
        center: Vec3,
        /// Unit axis.
        axis: Vec3,
        /// Angular speed (rad/s).
        angular_velocity: f32,
        /// Start time (s).
        start: f64,
        /// Stop time (s).
        stop: f64,
    },
    /// Piecewise-linear translation of the body's origin through keyframes (s, m).
    Keyframes {
        /// Increasing times (s).
        times: Vec<f64>,
        /// Offsets from the rest position at those times (m).
        positions: Vec<Vec3>,
    },
}

impl Motion {
    /// Velocity (m/s) of a point `x` of the body at time `t`.
    pub fn velocity_at(&self, x: Vec3, t: f64) -> Vec3 {
        match self {
            Motion::Translate {
                velocity,
                start,
                stop,
            } => {
                if t >= *start && t < *stop {
                    *velocity
                } else {
                    Vec3::ZERO
                }
            }
            Motion::Rotate {
                center,
                axis,
                angular_velocity,
                start,
                stop,
            } => {
                if t >= *start && t < *stop {
                    (*axis * *angular_velocity).cross(x - *center)
                } else {
                    Vec3::ZERO
                }
            }
            Motion::Keyframes { times, positions } => {
                for k in 1..times.len() {
                    if t >= times[k - 1] && t < times[k] {
                        return (positions[k] - positions[k - 1])
                            / (times[k] - times[k - 1]) as f32;
                    }
                }
                Vec3::ZERO
            }
        }
    }
}

/// A nozzle that spawns fluid particles in layers one spacing apart ([`crate::stages::emit`]).
#[derive(Component, Debug, Clone, PartialEq)]
pub struct Emitter {
    /// Nozzle centre (m).
    pub position: Vec3,
    /// Unit direction of the jet.
    pub direction: Vec3,
    /// Jet speed (m/s).
    pub speed: f32,
    /// Nozzle radius (m).
    pub radius: f32,
    /// Start time (s).
    pub start: f64,
    /// Stop time (s).
    pub stop: f64,
    /// Distance (m) the jet has advanced since the last layer was spawned.
    pub travelled: f32,
}

/// A region whose particles are removed and counted as outflow.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct Sink {
    /// Lower corner (m).
    pub min: Vec3,
    /// Upper corner (m).
    pub max: Vec3,
}
