//! The loader's limits and rules (docs/loader.md): parser limits that fail fast, text
//! encodings, the pre-sampling estimate of periodic spans, meshes and emitters, fluid removed
//! inside solids, and the warning about scenes that create particles without a domain.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use porous_sph_io::check::{check_source, warnings, Budget};
use porous_sph_io::scene::{load_scene, parse_scene, MAX_SCENE_BYTES};
use porous_sph_io::spawn::{build_scene, estimate_costs, FLUID_CLEARANCE};

/// What a refusal of pathological text may take (the RON parser took 15.6 s and 11 s).
const FAST: Duration = Duration::from_millis(500);

fn scenes() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes")
}

fn refused_fast(text: &str, expect: &str) {
    let start = Instant::now();
    let e = parse_scene(text, Path::new("p.ron")).err();
    let took = start.elapsed();
    let e = e.unwrap_or_else(|| panic!("accepted"));
    assert!(e.to_string().contains(expect), "{e}");
    assert!(took < FAST, "{took:?} for {e}");
}

#[test]
fn pathological_text_is_refused_fast_and_located() {
    let n = 150_000;
    let deep = format!(
        "(version: 1, name: \"d\", duration: {}1.0{}, spacing: 0.01)",
        "Some(".repeat(n),
        ")".repeat(n)
    );
    refused_fast(
        &deep,
        "p.ron:1:114: duration: brackets nested deeper than 16 levels",
    );
    // 1 MiB of wrapper chains just within the nesting limit (13 + 2 deep) (the locator renames the entries
    // of every wrapper, RON looks ahead at every `(`): found by the long fuzz run at 3.5 s.
    let chain = format!("{}1{}", "Some(".repeat(13), ")".repeat(13));
    let chains = vec![chain; MAX_SCENE_BYTES / 80 - 20].join(",");
    let wide = format!("(version: 1, name: \"w\", duration: 1, spacing: 0.01, x: [{chains}])");
    assert!(wide.len() < MAX_SCENE_BYTES);
    refused_fast(&wide, "p.ron:1:53: x: unknown field `x` in `Scene`");
    let inside =
        format!("(version: 1, name: \"w\", duration: 1, spacing: 0.01, fluid_blocks: [{chains}])");
    refused_fast(&inside, "fluid_blocks[0]");
    let parens = format!("({}", "(".repeat(200_000));
    refused_fast(&parens, "brackets nested deeper than 16 levels");
    let emoji = format!(
        "(version: 1, name: \"{}\", duration: 1, spacing: 0.01)",
        "\\u{1F600}".repeat(5_000_000)
    );
    refused_fast(
        &emoji,
        &format!("p.ron:1:1: scene: the scene is 45000050 bytes; at most {MAX_SCENE_BYTES} bytes"),
    );
    let long = format!(
        "(version: 1, name: \"{}\", duration: 1, spacing: 0.01)",
        "\\u{1F600}".repeat(50_000)
    );
    refused_fast(&long, "p.ron:1:20: name: a string of 50000 characters");
    // A file larger than the limit is not read beyond it.
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let big = dir.path().join("big.ron");
    std::fs::write(&big, " ".repeat(3 * MAX_SCENE_BYTES)).unwrap_or_else(|e| panic!("{e}"));
    let e = load_scene(&big)
        .err()
        .map(|e| e.message)
        .unwrap_or_default();
    assert!(
        e.starts_with("the scene file is 3145728 bytes; at most 1048576"),
        "{e}"
    );
}

#[test]
fn byte_order_marks_and_old_mac_line_ends_read_like_plain_text() {
    let path = scenes().join("sponge_pour.ron");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(text.contains("//"));
    let plain = parse_scene(&text, &path).unwrap_or_else(|e| panic!("{e}"));
    for variant in [
        format!("\u{feff}{text}"),
        text.replace('\n', "\r"),
        text.replace('\n', "\r\n"),
        format!("\u{feff}{}", text.replace('\n', "\r")),
    ] {
        let parsed = parse_scene(&variant, &path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(parsed, plain);
    }
    // Errors keep their place: CR-only text reports the lines an editor shows.
    let bad = "(\n  version: 1,\n  name: \"a\",\n  duration: -1, // s\n  spacing: 0.01,\n)";
    let lf = parse_scene(bad, Path::new("b.ron")).err();
    let cr = parse_scene(&bad.replace('\n', "\r"), Path::new("b.ron")).err();
    assert_eq!(
        lf.as_ref().map(ToString::to_string),
        cr.map(|e| e.to_string())
    );
    assert_eq!(
        lf.map(|e| e.to_string()).unwrap_or_default(),
        "b.ron:4:13: duration: duration must be in (0, 100000] s, got -1"
    );
}

fn scene(body: &str) -> porous_sph_io::scene::Scene {
    let text = format!(
        "(version: 1, name: \"s\", duration: 1.0, spacing: 0.01,
          materials: {{\"foam\": Porous(porosity: 0.7, permeability: Isotropic(1e-9))}},
          {body})"
    );
    parse_scene(&text, Path::new("s.ron")).unwrap_or_else(|e| panic!("{e}"))
}

fn removed(body: &str) -> (u64, u64) {
    let build = build_scene(&scene(body), Path::new(".")).unwrap_or_else(|e| panic!("{e}"));
    (build.removed_fluid.iter().sum(), build.counts().fluid)
}

/// A block resting on the floor keeps all its particles; a block overlapping a wall by two
/// spacings loses those two layers; sunk 0.4 dx into the floor it keeps its first layer, sunk
/// 0.6 dx it loses it; fluid written inside a sponge is removed where the sponge is.
#[test]
fn fluid_inside_walls_and_bodies_is_removed_at_spawn() {
    assert_eq!(FLUID_CLEARANCE, 0.5);
    let tank = "boundaries: [(shape: Container(min: (0, 0, 0), max: (0.1, 0.1, 0.2)), layers: 3)]";
    let block = |min: &str, max: &str| {
        format!("{tank}, fluid_blocks: [(shape: Box(min: ({min}), max: ({max})))]")
    };
    assert_eq!(removed(&block("0, 0, 0", "0.1, 0.1, 0.05")), (0, 500));
    assert_eq!(removed(&block("-0.02, 0, 0", "0.1, 0.1, 0.05")), (100, 500));
    assert_eq!(removed(&block("0, 0, -0.004", "0.1, 0.1, 0.046")), (0, 500));
    assert_eq!(
        removed(&block("0, 0, -0.006", "0.1, 0.1, 0.044")),
        (100, 400)
    );
    let sponge = "bodies: [(name: \"b\", shape: Box(min: (0.03, 0.03, 0.03), \
                  max: (0.07, 0.07, 0.07)), material: \"foam\")], \
                  fluid_blocks: [(shape: Box(min: (0, 0, 0), max: (0.1, 0.1, 0.1)))]";
    assert_eq!(removed(sponge), (64, 936));
}

/// The estimate before sampling counts a container over the periodic span it fills, a mesh
/// by its volume and an emitter by what it adds.
#[test]
fn the_estimate_covers_periodic_spans_meshes_and_emitters() {
    let periodic = scene(
        "boundaries: [(shape: Container(min: (0, 0, 0), max: (0.1, 0.1, 0.1)), layers: 2)],
         domain: (min: (0, 0, 0), max: (0.1, 5, 0.1), periodic: (false, true, false))",
    );
    let estimated = estimate_costs(&periodic, Path::new(""))[0].particles;
    let sampled = build_scene(&periodic, Path::new("."))
        .unwrap_or_else(|e| panic!("{e}"))
        .counts()
        .boundary as f64;
    assert!(
        (estimated / sampled - 1.0).abs() < 0.05,
        "{estimated} vs {sampled}"
    );
    assert!(sampled > 30_000.0, "{sampled}");
    let dir = scenes().join("malformed");
    let mesh = porous_sph_io::scene::parse_scene_in(
        "(version: 1, name: \"m\", duration: 1, spacing: 0.01,
          materials: {\"foam\": Porous(porosity: 0.7, permeability: Isotropic(1e-9))},
          bodies: [(name: \"c\", shape: Mesh(path: \"meshes/cube.obj\", scale: 0.1),
                    material: \"foam\")])",
        Path::new("m.ron"),
        &dir,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let costs = estimate_costs(&mesh, Path::new(""));
    assert!((costs[0].particles - 1000.0).abs() < 1.0, "{costs:?}");
    let emitter =
        scene("emitters: [(position: (0, 0, 0), direction: (0, 0, -1), speed: 1, radius: 0.01)]");
    let costs = estimate_costs(&emitter, Path::new(""));
    assert!((costs[0].particles - std::f64::consts::PI * 1e-4 / 1e-6).abs() < 1.0);
}

/// Every shipped scene that can create particles has a domain, and `check` warns when one
/// does not.
#[test]
fn scenes_that_create_particles_have_a_domain_or_a_warning() {
    for entry in std::fs::read_dir(scenes()).unwrap_or_else(|e| panic!("{e}")) {
        let path = entry.unwrap_or_else(|e| panic!("{e}")).path();
        if path.extension().is_some_and(|e| e == "ron") {
            let s = load_scene(&path).unwrap_or_else(|e| panic!("{e}"));
            if !(s.emitters.is_empty() && s.bodies.is_empty()) {
                assert!(s.domain.is_some(), "{} has no domain", path.display());
            }
            assert!(warnings(&s).is_empty(), "{:?}", warnings(&s));
        }
    }
    let text = "(version: 1, name: \"e\", duration: 1, spacing: 0.01,
        emitters: [(position: (0, 0, 0.1), direction: (0, 0, -1), speed: 1, radius: 0.01)])";
    let checked = check_source(text, Path::new("e.ron"), Path::new(""), Budget::machine())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        checked.warnings,
        [
            "warning: e.ron: the scene creates particles (1 emitter) but has no `domain`: \
          particles that leave are simulated forever; add `domain: (min: ..., max: ...)` to \
          remove them"
        ]
    );
}

/// A hand-made `SceneBuild` whose porous body names a material it does not register is refused
/// by `spawn_into` with the body and the index, not a panic.
#[test]
fn spawn_into_refuses_an_unregistered_material() {
    let path = scenes().join("sponge_pour.ron");
    let scene = load_scene(&path).expect("valid scene");
    let mut build = build_scene(&scene, &scenes()).expect("builds");
    assert!(!build.porous.is_empty(), "the scene has a porous body");
    let registered = build.porous_materials.len();
    build.porous[0].material = registered as u16 + 3;
    let mut world = bevy_ecs::world::World::new();
    porous_sph_ecs::install(&mut world);
    let e = build.spawn_into(&mut world).expect_err("refused");
    let text = e.to_string();
    assert!(
        text.contains("is not registered") && text.contains(&(registered + 3).to_string()),
        "{text}"
    );
}
