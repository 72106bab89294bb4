//! Shared scene builders for the integration tests.

use bevy_ecs::prelude::*;
use glam::{Vec3, Vec3A};
use porous_sph::core::fluid::FluidParams;
use porous_sph::core::sampling::fill_box;
use porous_sph::core::Periodicity;
use porous_sph::ecs::spawn::{spawn_boundary, spawn_fluid};
use porous_sph::prelude::*;

/// A world with the plugin installed and `config`.
pub fn world_with(config: SphConfig) -> World {
    let mut w = World::new();
    install(&mut w);
    *w.resource_mut::<SphConfig>() = config;
    w
}

/// Wall particles of a slab tank [0, lx] × [0, ly(periodic)] × [0, ∞): a floor and two walls
/// normal to x, `layers` thick, up to `height`.
pub fn slab_tank_walls(lx: f32, ly: f32, height: f32, dx: f32, layers: u32) -> Vec<Vec3A> {
    let t = layers as f32 * dx;
    fill_box(Vec3A::new(-t, 0.0, -t), Vec3A::new(lx + t, ly, height), dx)
        .into_iter()
        .filter(|p| p.x < 0.0 || p.x > lx || p.z < 0.0)
        .collect()
}

/// Dam break world: column `l` wide, `2l` high in a tank `4l` wide, slab `layers_y` thick,
/// periodic in y; sound speed `c`.
pub fn dam_break(l: f32, dx: f32, c: f32, cfl: f32) -> World {
    let ly = 5.0 * dx;
    let mut config = SphConfig {
        spacing: dx,
        periodic: Periodicity::new(
            [false, true, false],
            Vec3A::ZERO,
            Vec3A::new(4.0 * l, ly, 10.0),
        ),
        fluid: FluidParams {
            sound_speed: c,
            artificial_viscosity: 0.02,
            ..Default::default()
        },
        ..Default::default()
    };
    config.timestep.cfl = cfl;
    let mut w = world_with(config);
    let fluid = fill_box(Vec3A::ZERO, Vec3A::new(l, ly, 2.0 * l), dx);
    spawn_fluid(&mut w, &fluid, Vec3::ZERO);
    spawn_boundary(
        &mut w,
        "tank",
        &slab_tank_walls(4.0 * l, ly, 2.5 * l, dx, 3),
    );
    w
}

/// Positions and velocities of all fluid particles.
pub fn fluid_state(w: &mut World) -> Vec<(Vec3, Vec3, f64)> {
    let mut q = w.query_filtered::<(&Position, &Velocity, &Mass), With<Fluid>>();
    q.iter(w).map(|(p, v, m)| (p.0, v.0, m.0)).collect()
}

/// Loads `assets/scenes/validation/<name>.ron` and spawns it into a fresh world.
pub fn load_validation(
    name: &str,
) -> (
    porous_sph::io::scene::Scene,
    porous_sph::io::spawn::SceneBuild,
    World,
) {
    load_validation_edited(name, &[])
}

/// [`load_validation`] with each `(from, to)` of `edits` replaced in the scene's text (each
/// `from` must occur, so a test never runs an unedited scene by mistake).
pub fn load_validation_edited(
    name: &str,
    edits: &[(&str, &str)],
) -> (
    porous_sph::io::scene::Scene,
    porous_sph::io::spawn::SceneBuild,
    World,
) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/validation");
    let path = dir.join(format!("{name}.ron"));
    let mut text = std::fs::read_to_string(&path).expect("scene file");
    for (from, to) in edits {
        assert!(text.contains(from), "`{from}` is not in {name}.ron");
        text = text.replace(from, to);
    }
    let scene =
        porous_sph::io::scene::parse_scene_in(&text, &path, &dir).unwrap_or_else(|e| panic!("{e}"));
    let build = porous_sph::io::spawn::build_scene(&scene, &dir).unwrap_or_else(|e| panic!("{e}"));
    let mut w = World::new();
    install(&mut w);
    build.spawn_into(&mut w).unwrap_or_else(|e| panic!("{e}"));
    (scene, build, w)
}

/// Total energy of the fluid, kinetic + potential + compression (J): the last is
/// Σ m e(ρ) ([`porous_sph::core::fluid::Eos::internal_energy`], densities of the last substep),
/// the energy a weakly compressible fluid stores when it is compressed (without it, KE + PE
/// rises by ~5e-4 in the first 0.02 s of a dam break while the total falls).
pub fn fluid_energy(w: &mut World) -> f64 {
    let config = w.resource::<SphConfig>().clone();
    let g = config.fluid.gravity;
    let mechanical: f64 = fluid_state(w)
        .iter()
        .map(|(x, v, m)| 0.5 * m * v.length_squared() as f64 - m * g.dot((*x).into()) as f64)
        .sum();
    let internal = porous_sph::core::fluid::internal_energy(
        &w.resource::<SphState>().particles,
        &config.fluid,
    );
    mechanical + internal
}
