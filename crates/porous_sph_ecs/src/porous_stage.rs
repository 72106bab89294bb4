//! Porous-flow stages ([LAD08] §3–4): added to the schedule with run conditions on the
//! presence of [`crate::components::Porous`], so a scene without porous bodies runs none of it.

use bevy_ecs::prelude::*;

/// Adds the porous systems to the substep schedule.
pub fn add_porous_systems(_schedule: &mut Schedule) {}

/// Inserts the porous resources.
pub fn init_porous_resources(_world: &mut World) {}
