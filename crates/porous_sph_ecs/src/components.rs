//! Components: particles are entities; bodies are entities their particles point to.
//!
//! Outside a substep the components are the truth; between `Gather` and `Scatter` the packed
//! arrays of [`crate::SphState`] are (see [`crate::SphStepSystems`]).

use crate::resources::ParticleIds;
use bevy_ecs::lifecycle::{HookContext, Insert, Remove};
use bevy_ecs::prelude::*;
use bevy_ecs::world::DeferredWorld;
use glam::Vec3;
use porous_sph_core::state::NO_BODY;
use porous_sph_core::{DynamicsKind, Phase};

/// Every SPH particle has one; it is inserted with its defaults by any kind marker
/// ([`Fluid`], [`Boundary`], [`Porous`], [`Elastic`], [`Cloth`], [`Rigid`]), which is the one
/// place a particle's kind is set, as [`ParticleOf`] is for its body.
///
/// The fields are derived, kept by component hooks and observers, and read-only:
/// - `id()` is assigned when the component is added ([`crate::ParticleIds`]) and is stable
///   for the particle's life (unlike `Entity`, it does not depend on what else the host
///   spawns), so seeded randomness and particle files are reproducible;
/// - `phase()` follows the kind marker (a particle without one is an inert wall particle);
/// - `body()` follows [`ParticleOf`]: the target's [`Body::index`], or [`NO_BODY`].
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
#[component(on_add = Particle::assign_id)]
#[require(Position, Velocity, Mass, SmoothingLength)]
pub struct Particle {
    id: u64,
    phase: Phase,
    body: u32,
}

/// Id of a [`Particle`] whose id is not assigned yet (no [`crate::ParticleIds`] in the world).
pub const UNASSIGNED_ID: u64 = u64::MAX;

impl Default for Particle {
    fn default() -> Self {
        Self {
            id: UNASSIGNED_ID,
            phase: Phase::Boundary,
            body: NO_BODY,
        }
    }
}

impl Particle {
    /// Stable particle id.
    pub fn id(&self) -> u64 {
        self.id
    }

    /// What the particle is (from its kind marker).
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Index of its body ([`Body::index`]), or [`NO_BODY`].
    pub fn body(&self) -> u32 {
        self.body
    }

    fn assign_id(mut world: DeferredWorld, ctx: HookContext) {
        let Some(id) = world
            .get_resource_mut::<ParticleIds>()
            .map(|mut ids| ids.allocate())
        else {
            return;
        };
        // A particle that joins a body in the same spawn (its `ParticleOf` inserted first).
        let body = world
            .get::<ParticleOf>(ctx.entity)
            .and_then(|of| world.get::<Body>(of.0))
            .map_or(NO_BODY, |b| b.index);
        if let Some(mut p) = world.get_mut::<Particle>(ctx.entity) {
            p.id = id;
            p.body = body;
        }
    }
}

/// The hook of a kind marker: sets [`Particle::phase`].
fn set_phase(phase: Phase) -> impl Fn(DeferredWorld, HookContext) {
    move |mut world, ctx| {
        if let Some(mut p) = world.get_mut::<Particle>(ctx.entity) {
            p.phase = phase;
        }
    }
}

/// Observer: a particle's [`Particle::body`] follows its [`ParticleOf`] (the target's
/// [`Body::index`]; [`NO_BODY`] when the target is not a body).
pub fn follow_body(
    on: On<Insert<ParticleOf>>,
    mut particles: Query<(&ParticleOf, &mut Particle)>,
    bodies: Query<&Body>,
) {
    if let Ok((of, mut p)) = particles.get_mut(on.entity) {
        p.body = bodies.get(of.0).map_or(NO_BODY, |b| b.index);
    }
}

/// Observer: a particle that leaves its body ([`ParticleOf`] removed) has [`NO_BODY`].
pub fn leave_body(on: On<Remove<ParticleOf>>, mut particles: Query<&mut Particle>) {
    if let Ok(mut p) = particles.get_mut(on.entity) {
        p.body = NO_BODY;
    }
}

/// How a particle moves, whatever its kind: [`Dynamics::Free`] particles are advanced by their
/// accelerations, [`Dynamics::Kinematic`] ones by their prescribed [`Velocity`], and
/// [`Dynamics::Fixed`] ones not at all. Each kind marker brings its default (fluid free,
/// walls and porous bodies fixed); the scene loader and [`crate::BodyBuilder`] make the
/// particles of a body with a [`Motion`] kinematic.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Dynamics {
    /// Integrated from the forces.
    Free,
    /// Moves with its velocity only (scripted).
    Kinematic,
    /// Never moves.
    #[default]
    Fixed,
}

impl From<Dynamics> for DynamicsKind {
    fn from(d: Dynamics) -> Self {
        match d {
            Dynamics::Free => DynamicsKind::Free,
            Dynamics::Kinematic => DynamicsKind::Kinematic,
            Dynamics::Fixed => DynamicsKind::Fixed,
        }
    }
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

/// Marker: a liquid particle (free by default).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[component(on_add = set_phase(Phase::Fluid))]
#[require(Particle, Dynamics::Free)]
pub struct Fluid;

/// Marker: a static or scripted impermeable boundary particle (fixed by default).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[component(on_add = set_phase(Phase::Boundary))]
#[require(Particle, Dynamics::Fixed)]
pub struct Boundary;

/// A porous particle ([LAD08] §3.1): `material` indexes `PorousSettings::materials`. It cannot
/// exist without its [`AbsorbedMass`] and [`Saturation`] (required, dry by default); fixed by
/// default.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
#[component(on_add = set_phase(Phase::Porous))]
#[require(Particle, Dynamics::Fixed, AbsorbedMass, Saturation)]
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
    /// Permeability tensor K (m²) of this particle (symmetric, row-major 3×3) where it differs
    /// from its material's (a permeability region); `None`: the material's, read every
    /// substep, so an edit of the material applies.
    pub permeability: Option<[[f64; 3]; 3]>,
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

/// Marker: an elastic solid particle. Its elasticity comes from its body's
/// [`crate::ElasticBody`] ([`crate::ElasticPlugin`]); without one it is a wall for the fluid.
/// It moves by its [`Dynamics`] (fixed by default; [`crate::BodyBuilder::elastic`] makes it
/// free).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[component(on_add = set_phase(Phase::Elastic))]
#[require(Particle, Dynamics::Fixed)]
pub struct Elastic;

/// Marker: a cloth particle. Its force stage is not in this release: it acts as a wall for
/// the fluid and moves by its [`Dynamics`] (fixed by default).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[component(on_add = set_phase(Phase::Cloth))]
#[require(Particle, Dynamics::Fixed)]
pub struct Cloth;

/// Marker: a rigid-body particle. Its stage is not in this release: it acts as a wall for the
/// fluid and moves by its [`Dynamics`] (fixed by default).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[component(on_add = set_phase(Phase::Rigid))]
#[require(Particle, Dynamics::Fixed)]
pub struct Rigid;

/// A body (a sponge, a wall): its particles point to it with [`ParticleOf`]. Its index is
/// assigned when the component is added (sequential, [`BodyCount`]).
#[derive(Component, Debug, Clone, PartialEq)]
#[component(on_add = Body::assign_index)]
pub struct Body {
    /// Name from the scene (unique).
    pub name: String,
    index: u32,
}

/// Number of bodies spawned so far (the next body index).
#[derive(Resource, Debug, Default)]
pub struct BodyCount(pub u32);

impl Body {
    /// A body named `name` (its index is assigned when it is spawned).
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            index: NO_BODY,
        }
    }

    /// Index of the body in the packed arrays' `body` column.
    pub fn index(&self) -> u32 {
        self.index
    }

    fn assign_index(mut world: DeferredWorld, ctx: HookContext) {
        let index = match world.get_resource_mut::<BodyCount>() {
            Some(mut c) => {
                c.0 += 1;
                c.0 - 1
            }
            None => return,
        };
        if let Some(mut b) = world.get_mut::<Body>(ctx.entity) {
            b.index = index;
        }
    }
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
