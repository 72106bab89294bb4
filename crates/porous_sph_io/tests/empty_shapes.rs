//! A shape that samples to no particle is refused when the scene is built, naming the shape,
//! instead of running a body that does not exist (its per-body means would divide by zero).

use porous_sph_io::scene::parse_scene;
use porous_sph_io::spawn::{build_scene, SpawnError};
use std::path::Path;

fn scene_with(body: &str, block: &str) -> porous_sph_io::scene::Scene {
    let text = format!(
        "(version: 1, name: \"e\", duration: 1.0, spacing: 0.01,
          materials: {{\"foam\": Porous(porosity: 0.7, permeability: Isotropic(1e-9))}},
          bodies: [(name: \"sheet\", shape: {body}, material: \"foam\")],
          fluid_blocks: [(shape: {block})])"
    );
    parse_scene(&text, Path::new("empty.ron")).expect("valid scene")
}

/// A porous sphere of radius 2 mm and a fluid sphere of radius 1 mm at 10 mm spacing (their
/// boxes' single lattice point falls outside them) are refused with their names; a 30 mm thick
/// box builds. (A box always keeps at least one layer per axis.)
#[test]
fn shapes_thinner_than_one_spacing_are_refused_by_name() {
    let thin = "Sphere(center: (0.05, 0.05, 0.05), radius: 0.002)";
    let thick = "Box(min: (0, 0, 0), max: (0.1, 0.1, 0.03))";
    let drop = "Sphere(center: (0.5, 0.5, 0.5), radius: 0.001)";
    let block = "Box(min: (0, 0, 0.2), max: (0.1, 0.1, 0.3))";
    match build_scene(&scene_with(thin, block), Path::new(".")) {
        Err(e @ SpawnError::EmptyShape { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.starts_with("empty.ron:3:43: bodies[0].shape: body `sheet` samples to no particle at spacing 0.01 m"),
                "{msg}"
            );
        }
        other => panic!(
            "a 2 mm sphere was not refused: {:?}",
            other.map(|b| b.counts())
        ),
    }
    match build_scene(&scene_with(thick, drop), Path::new(".")) {
        Err(e @ SpawnError::EmptyShape { .. }) => {
            assert!(
                e.to_string()
                    .contains("fluid_blocks[0].shape: fluid_blocks[0] samples to no particle"),
                "{e}"
            );
        }
        other => panic!(
            "a 1 mm drop was not refused: {:?}",
            other.map(|b| b.counts())
        ),
    }
    assert!(build_scene(&scene_with(thick, block), Path::new(".")).is_ok());
}
