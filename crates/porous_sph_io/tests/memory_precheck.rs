//! A scene too large for the machine is refused before its particles are sampled
//! (docs/design.md §4), and the pre-sampling estimate agrees with the sampled count.

use porous_sph_io::scene::parse_scene;
use porous_sph_io::spawn::{build_scene, estimate_particles, precheck_memory, SpawnError};
use std::path::Path;

fn scene(side: f64) -> porous_sph_io::scene::Scene {
    let text = format!(
        "(version: 1, name: \"m\", duration: 1.0, spacing: 0.01,
          materials: {{\"foam\": Porous(porosity: 0.7, permeability: Isotropic(1e-9))}},
          bodies: [(name: \"s\", shape: Sphere(center: (0, 0, 0.5), radius: 0.1), material: \"foam\")],
          fluid_blocks: [(shape: Box(min: (0, 0, 0), max: ({side}, {side}, {side})))],
          boundaries: [(shape: Container(min: (0, 0, 0), max: ({side}, {side}, 1.0)), layers: 3)])"
    );
    parse_scene(&text, Path::new("memory.ron")).expect("valid scene")
}

/// The estimate is within 5 % of the sampled count for boxes, a sphere and a container, and a
/// 1e9-particle scene is refused by the pre-check against 24 GiB, before sampling.
#[test]
fn estimate_matches_sampling_and_huge_scene_is_refused_before_sampling() {
    let s = scene(0.3);
    let sampled = build_scene(&s, Path::new("."))
        .expect("builds")
        .counts()
        .total();
    let estimated = estimate_particles(&s);
    let rel = (estimated as f64 / sampled as f64 - 1.0).abs();
    println!(
        "estimated {estimated}, sampled {sampled} ({:.2} %)",
        100.0 * rel
    );
    assert!(rel < 0.05, "estimate {estimated} vs sampled {sampled}");
    let huge = scene(10.0);
    match precheck_memory(&huge, 24 << 30) {
        Err(SpawnError::TooLarge { particles, .. }) => assert!(particles > 900_000_000),
        other => panic!("not refused: {other:?}"),
    }
    assert!(precheck_memory(&s, 24 << 30).is_ok());
}
