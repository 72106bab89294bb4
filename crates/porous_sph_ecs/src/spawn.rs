//! Spawning particles and bodies into a `World` (used by scene loaders, tests and hosts).

use crate::components::*;
use crate::resources::{ParticleIds, SphConfig};
use bevy_ecs::prelude::*;
use glam::{Vec3, Vec3A};
use porous_sph_core::state::NO_BODY;
use porous_sph_core::Phase;

/// Spawns free fluid particles at `points` with the nominal mass ρ0 dx³ and smoothing length of
/// [`SphConfig`]. Returns their entities.
pub fn spawn_fluid(world: &mut World, points: &[Vec3A], velocity: Vec3) -> Vec<Entity> {
    let cfg = world.resource::<SphConfig>().clone();
    let (m, h) = (cfg.nominal_fluid_mass(), cfg.nominal_h());
    let mut out = Vec::with_capacity(points.len());
    for p in points {
        let id = world.resource_mut::<ParticleIds>().allocate();
        out.push(
            world
                .spawn((
                    Particle {
                        id,
                        phase: Phase::Fluid,
                        body: NO_BODY,
                    },
                    Fluid,
                    Position(Vec3::from(*p)),
                    Velocity(velocity),
                    Mass(m),
                    SmoothingLength(h),
                ))
                .id(),
        );
    }
    out
}

/// Number of bodies spawned so far (the next body index).
#[derive(Resource, Debug, Default)]
pub struct BodyCount(pub u32);

/// Spawns a body entity named `name` and its particles of `phase` at `points`, each with
/// `mass` (kg) and the nominal h; `extra` adds phase-specific components to each particle.
/// Returns the body entity.
pub fn spawn_body(
    world: &mut World,
    name: &str,
    phase: Phase,
    points: &[Vec3A],
    mass: f64,
    mut extra: impl FnMut(&mut EntityWorldMut, usize),
) -> Entity {
    let index = {
        let mut c = world.get_resource_or_insert_with(BodyCount::default);
        let i = c.0;
        c.0 += 1;
        i
    };
    let h = world.resource::<SphConfig>().nominal_h();
    let body = world
        .spawn(Body {
            name: name.to_string(),
            index,
        })
        .id();
    for (k, p) in points.iter().enumerate() {
        let id = world.resource_mut::<ParticleIds>().allocate();
        let mut e = world.spawn((
            Particle {
                id,
                phase,
                body: index,
            },
            Position(Vec3::from(*p)),
            Velocity(Vec3::ZERO),
            Mass(mass),
            SmoothingLength(h),
            ParticleOf(body),
        ));
        match phase {
            Phase::Boundary => {
                e.insert(Boundary);
            }
            Phase::Porous => {
                e.insert(Porous::default());
            }
            Phase::Elastic => {
                e.insert(Elastic);
            }
            Phase::Cloth => {
                e.insert(Cloth);
            }
            Phase::Rigid => {
                e.insert(Rigid);
            }
            Phase::Fluid => {
                e.insert(Fluid);
            }
        }
        extra(&mut e, k);
    }
    body
}

/// Spawns a static boundary body from sampled wall points (mass ρ0 dx³ each, unused by the
/// Akinci wall model but kept for output).
pub fn spawn_boundary(world: &mut World, name: &str, points: &[Vec3A]) -> Entity {
    let m = world.resource::<SphConfig>().nominal_fluid_mass();
    spawn_body(world, name, Phase::Boundary, points, m, |_, _| {})
}
