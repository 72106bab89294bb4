//! The ledger sees every particle that leaves, also those a host despawns itself.
//!
//! `Topology` books what it removes (outflow, or absorbed mass already moved into a body) and
//! marks those entities [`Booked`]. Any other removal of a particle (a host's `world.despawn`,
//! a despawned body taking its particles with it) is caught by an observer on the removal of
//! [`Particle`] and booked as outflow: a fluid particle's mass, a porous particle's absorbed
//! liquid (absorbed and pending emission). So `liquid_mass_rel_change` stays honest whatever the host does.

use crate::components::{AbsorbedMass, Fluid, Mass, Particle, Porous};
use crate::resources::SphLedger;
use bevy_ecs::lifecycle::Remove;
use bevy_ecs::prelude::*;

/// Marks a particle whose removal the pipeline has booked already.
#[derive(Component, Debug, Default, Clone, Copy)]
pub struct Booked;

/// What the observer reads of a particle being removed: mass, kind, absorbed liquid, porous
/// state and whether the pipeline booked it.
type RemovedParticle = (
    Option<&'static Mass>,
    Has<Fluid>,
    Option<&'static AbsorbedMass>,
    Option<&'static Porous>,
    Has<Booked>,
);

/// Observer: books the liquid of a particle removed outside the pipeline as outflow.
pub fn book_external_removal(
    ev: On<Remove<Particle>>,
    particles: Query<RemovedParticle>,
    ledger: Option<ResMut<SphLedger>>,
) {
    let Some(mut ledger) = ledger else { return };
    let Ok((mass, fluid, absorbed, porous, booked)) = particles.get(ev.entity) else {
        return;
    };
    if booked {
        return;
    }
    if fluid {
        ledger.outflow_mass += mass.map_or(0.0, |m| m.0);
    } else {
        // A porous particle's liquid: absorbed, and debited at a seepage face but not yet
        // emitted.
        ledger.outflow_mass +=
            absorbed.map_or(0.0, |a| a.0) + porous.map_or(0.0, |p| p.seep_pending);
    }
}
