//! Unit tests of parsing, defaults, round trips and error mapping.

use std::path::Path;

use super::*;

/// A valid scene that sets (almost) every field to a non-default value.
const FULL: &str = r#"
#![enable(implicit_some)]
Scene(
    version: 1,
    name: "full",
    duration: 3.5,
    frame_rate: 24,
    spacing: 0.005,
    gravity: (0.5, 0, -9.0),
    solver: (
        kernel: CubicSpline,
        smoothing_ratio: 1.3,
        sound_speed: 25,
        eos: Linear,
        cfl: 0.3,
        max_dt: 5e-4,
        neighbor_search: KdTree,
        clamp_negative_pressure: false,
        diffusion_model: Paper,
        porous_dt: 2e-3,
        volume_floor: 0.02,
        shrink: ClampH(min_ratio: 0.4),
        seed: 42,
        particle_shifting: DeltaPlus(mach: 0.2),
    ),
    fluid: (
        density: 998.2,
        artificial_viscosity: 0.05,
        kinematic_viscosity: 1e-6,
        cohesion: 10,
        boundary_friction: 0.1,
        no_slip: true,
    ),
    materials: {
        "foam": Porous(
            porosity: 0.7,
            permeability: Isotropic(1e-9),
            capillary_pressure: 1000,
            capillary_alpha: 0.5,
            beta: 1,
            pore_pressure: 7.5e4,
            pore_gamma: 5,
            eta: 0.8,
            darkening: 0.3,
            liquid_viscosity: 0.01,
            solid_density: 50,
        ),
        "tilted": Porous(
            porosity: 0.4,
            permeability: Tensor(
                principal: (2e-9, 1e-9, 1e-10),
                axes: ((0.6, 0.8, 0), (-0.8, 0.6, 0), (0, 0, 1)),
            ),
        ),
    },
    fluid_blocks: [
        (shape: Box(min: (0, 0, 0), max: (0.1, 0.1, 0.05)), velocity: (0.1, 0, 0)),
        (shape: Mesh(path: "blob.obj", scale: 0.01, offset: (0, 0, 0.2))),
    ],
    bodies: [
        (
            name: "sponge",
            shape: Sphere(center: (0.2, 0, 0.1), radius: 0.03),
            material: "foam",
            saturation: 0.25,
            velocity: (0, 0, -0.5),
            motion: Keyframes(times: [0, 0.5, 1.5], positions: [(0, 0, 0), (0, 0, -0.01), (0, 0, 0)]),
            permeability_regions: [
                (region: Box(min: (0.18, -0.01, 0.09), max: (0.22, 0.01, 0.11)), permeability: Isotropic(2e-15)),
                (name: "core", region: Sphere(center: (0.2, 0, 0.1), radius: 0.01), permeability: Isotropic(1e-8)),
            ],
            fixed_saturation: true,
        ),
        (
            name: "slab",
            shape: Cylinder(base: (0.4, 0, 0), axis: (0, 0, 0.05), radius: 0.02),
            material: "tilted",
            motion: Rotate(center: (0.4, 0, 0), axis: (0, 0, 1), angular_velocity: -1.5, start: 0.5, stop: 1.0),
        ),
    ],
    boundaries: [
        (shape: Container(min: (-0.1, -0.1, -0.1), max: (0.6, 0.1, 0.4), open_top: false), layers: 4),
        (shape: Plane(point: (0, 0, -0.2), normal: (0, 0, 1), half_extent: 1)),
        (
            shape: Funnel(top_center: (0, 0, 0.3), top_radius: 0.1, bottom_radius: 0.01, height: 0.1),
            motion: Translate(velocity: (0, 0, 0.01), start: 0.1, stop: None),
        ),
        (shape: Solid(shape: Box(min: (0.3, -0.05, 0), max: (0.32, 0.05, 0.05))), layers: 1),
    ],
    emitters: [
        (name: "nozzle", position: (0, 0, 0.35), direction: (0, 0, -1), speed: 2, radius: 0.005, start: 0.2, stop: 1.2),
        (position: (0.1, 0, 0.35), direction: (0, 0, -1), speed: 1, radius: 0.004),
    ],
    sinks: [(name: "drain", min: (0.5, -0.1, -0.1), max: (0.6, 0.1, 0))],
    domain: (min: (-1, -1, -1), max: (1, 1, 1), periodic: (true, false, false)),
    output: (export: Vtk, preview: false, color_by: Kind, every: 3),
)
"#;

/// A valid minimal scene: only the required fields and one fluid block.
const MINIMAL: &str = r#"(
    version: 1,
    name: "dam",
    duration: 1,
    spacing: 0.01,
    fluid_blocks: [(shape: Box(min: (0, 0, 0), max: (0.1, 0.1, 0.2)))],
)"#;

fn parse(source: &str) -> Result<Scene, SceneError> {
    parse_scene(source, Path::new("test.ron"))
}

fn parse_err(source: &str) -> SceneError {
    match parse(source) {
        Ok(scene) => panic!("expected an error, parsed {scene:?}"),
        Err(e) => e,
    }
}

#[test]
fn full_scene_round_trips_through_ron() {
    let scene = parse(FULL).unwrap_or_else(|e| panic!("{e}"));
    let text = scene_to_ron(&scene).unwrap_or_else(|e| panic!("{e}"));
    let again = parse(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(scene, again, "\n{text}");
    // The values really are the written ones, not defaults.
    assert_eq!(scene.solver.eos, Eos::Linear);
    assert_eq!(scene.solver.shrink, ShrinkPolicy::ClampH { min_ratio: 0.4 });
    assert_eq!(
        scene.solver.particle_shifting,
        ParticleShifting::DeltaPlus { mach: 0.2 }
    );
    assert_eq!(scene.output.export, ExportFormat::Vtk);
    assert_eq!(
        scene.domain.as_ref().map(|d| d.periodic),
        Some([true, false, false])
    );
    assert_eq!(scene.emitters[0].stop, Some(1.2));
    assert_eq!(scene.emitters[1].name, None);
    assert_eq!(
        scene.bodies[0].permeability_regions[1].name.as_deref(),
        Some("core")
    );
    let Material::Porous(tilted) = &scene.materials["tilted"] else {
        panic!("a porous material")
    };
    let k = tilted.permeability.along([0.6, 0.8, 0.0]);
    assert!((k - 2e-9).abs() < 1e-22, "{k}");
}

#[test]
fn minimal_scene_gets_the_documented_defaults() {
    let scene = parse(MINIMAL).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.frame_rate, 30.0);
    assert_eq!(scene.gravity, [0.0, 0.0, -9.81]);
    assert_eq!(scene.solver, Solver::default());
    assert_eq!(scene.solver.kernel, KernelChoice::WendlandC2);
    assert_eq!(scene.solver.smoothing_ratio, 1.2);
    assert_eq!(scene.solver.sound_speed, 0.0);
    assert_eq!(scene.solver.eos, Eos::Tait { gamma: 7.0 });
    assert_eq!(scene.solver.cfl, 0.4);
    assert_eq!(scene.solver.max_dt, 1e-3);
    assert_eq!(scene.solver.neighbor_search, NeighborSearch::Grid);
    assert!(scene.solver.clamp_negative_pressure);
    assert_eq!(scene.solver.diffusion_model, DiffusionModel::Darcy);
    assert_eq!(scene.solver.porous_dt, 1e-3);
    assert_eq!(scene.solver.volume_floor, 0.01);
    assert_eq!(scene.solver.shrink, ShrinkPolicy::KeepNominalH);
    assert_eq!(scene.solver.seed, 0);
    assert_eq!(scene.solver.particle_shifting, ParticleShifting::Off);
    assert_eq!(scene.fluid, FluidMaterial::default());
    assert_eq!(scene.fluid.density, 1000.0);
    assert_eq!(scene.fluid.artificial_viscosity, 0.02);
    assert!(!scene.fluid.no_slip);
    assert!(scene.materials.is_empty() && scene.bodies.is_empty());
    assert_eq!(scene.domain, None);
    assert_eq!(scene.output, Output::default());
    assert_eq!(scene.output.export, ExportFormat::Ply);
    assert!(scene.output.preview);
    assert_eq!(scene.output.color_by, ColorBy::Auto);
    assert_eq!(scene.output.every, 1);
    assert_eq!(scene.fluid_blocks[0].velocity, [0.0; 3]);
}

#[test]
fn material_body_and_boundary_defaults() {
    let src = r#"(
        version: 1, name: "d", duration: 1, spacing: 0.01,
        materials: {"foam": Porous(porosity: 0.7, permeability: Isotropic(1e-9))},
        bodies: [(name: "s", shape: Mesh(path: "m.obj"), material: "foam")],
        boundaries: [(shape: Container(min: (0, 0, 0), max: (1, 1, 1)))],
        solver: (eos: Tait(), shrink: ClampH()),
    )"#;
    let scene = parse(src).unwrap_or_else(|e| panic!("{e}"));
    let Material::Porous(m) = &scene.materials["foam"] else {
        panic!("a porous material")
    };
    assert_eq!(
        (
            m.capillary_pressure,
            m.capillary_alpha,
            m.beta,
            m.pore_pressure
        ),
        (15000.0, 0.1, 7.0, 5e4)
    );
    assert_eq!((m.pore_gamma, m.eta, m.darkening), (7.0, 1.0, 0.5));
    assert_eq!((m.liquid_viscosity, m.solid_density), (1e-3, 100.0));
    let body = &scene.bodies[0];
    assert_eq!((body.saturation, body.velocity), (0.0, [0.0; 3]));
    assert_eq!(body.motion, None);
    assert!(body.permeability_regions.is_empty() && !body.fixed_saturation);
    assert_eq!(
        body.shape,
        Shape::Mesh {
            path: "m.obj".into(),
            scale: 1.0,
            offset: [0.0; 3]
        }
    );
    let boundary = &scene.boundaries[0];
    assert_eq!(boundary.layers, 2);
    assert!(matches!(
        boundary.shape,
        BoundaryShape::Container { open_top: true, .. }
    ));
    assert_eq!(scene.solver.eos, Eos::Tait { gamma: 7.0 });
    assert_eq!(scene.solver.shrink, ShrinkPolicy::ClampH { min_ratio: 0.5 });
}

#[test]
fn directions_are_normalised() {
    let src = r#"(
        version: 1, name: "n", duration: 1, spacing: 0.01,
        emitters: [(position: (0, 0, 1), direction: (3, 0, -4), speed: 1, radius: 0.01)],
        boundaries: [(
            shape: Plane(point: (0, 0, 0), normal: (0, 0, 2), half_extent: 1),
            motion: Rotate(center: (0, 0, 0), axis: (0, 5, 0), angular_velocity: 1),
        )],
    )"#;
    let scene = parse(src).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.emitters[0].direction, [0.6, 0.0, -0.8]);
    assert!(matches!(
        scene.boundaries[0].shape,
        BoundaryShape::Plane {
            normal: [0.0, 0.0, 1.0],
            ..
        }
    ));
    assert!(matches!(
        scene.boundaries[0].motion,
        Some(Motion::Rotate {
            axis: [0.0, 1.0, 0.0],
            ..
        })
    ));
}

#[test]
fn error_display_is_file_line_column_field_message() {
    let src = MINIMAL.replace("spacing: 0.01", "spacing: -0.01");
    let e = parse_err(&src);
    assert_eq!(
        e.to_string(),
        "test.ron:5:14: spacing: spacing must be in [1e-5, 10] m, got -0.01"
    );
}

#[test]
fn unknown_field_is_named_with_the_expected_fields() {
    let src = MINIMAL.replace("duration: 1,", "duration: 1, colour: 3,");
    let e = parse_err(&src);
    assert_eq!((e.line, e.column, e.field.as_str()), (4, 18, "colour"));
    assert!(
        e.message
            .starts_with("unknown field `colour` in `Scene`; expected one of `version`, `name`"),
        "{}",
        e.message
    );
    assert!(e.message.contains("`output`"), "{}", e.message);
}

#[test]
fn missing_field_names_its_full_path() {
    let src = MINIMAL.replace(
        "shape: Box(min: (0, 0, 0), max: (0.1, 0.1, 0.2))",
        "velocity: (0, 0, 0)",
    );
    let e = parse_err(&src);
    assert_eq!(e.field, "fluid_blocks[0].shape");
    assert_eq!(e.message, "missing required field `shape` in `FluidBlock`");
    assert_eq!(e.line, 6);
}

#[test]
fn wrong_vector_length_is_explained() {
    let src = MINIMAL.replace("max: (0.1, 0.1, 0.2)", "max: (0.1, 0.1)");
    let e = parse_err(&src);
    assert_eq!(e.field, "fluid_blocks[0].shape.max");
    assert!(
        e.message
            .contains("found 2 element(s) (a vector is written `(x, y, z)`)"),
        "{}",
        e.message
    );
}

#[test]
fn a_huge_version_is_echoed_exactly() {
    let src = MINIMAL.replace("version: 1,", "version: 99999999999,");
    let e = parse_err(&src);
    assert_eq!(e.field, "version");
    assert!(e.message.ends_with("got 99999999999"), "{}", e.message);
}

#[test]
fn a_newer_version_is_reported_before_schema_errors() {
    let src = MINIMAL.replace("version: 1,", "version: 2, new_field: 1,");
    let e = parse_err(&src);
    assert_eq!((e.line, e.field.as_str()), (2, "version"));
    assert_eq!(
        e.message,
        "version must be 1 (the scene schema this build reads), got 2"
    );
}

#[test]
fn duplicate_material_keys_are_refused() {
    let src = MINIMAL.replace(
        "spacing: 0.01,",
        "spacing: 0.01,\n    materials: {\"a\": Porous(porosity: 0.5, permeability: Isotropic(1e-9)),\n        \"a\": Porous(porosity: 0.6, permeability: Isotropic(1e-9))},",
    );
    let e = parse_err(&src);
    assert_eq!((e.line, e.column), (7, 9));
    assert_eq!(e.field, "materials[\"a\"]");
    assert!(
        e.message
            .contains("material \"a\" is defined more than once"),
        "{}",
        e.message
    );
}

#[test]
fn defaulted_values_fall_back_to_the_enclosing_location() {
    let src = r#"(
    version: 1, name: "f", duration: 1, spacing: 0.01,
    emitters: [
        (position: (0, 0, 1), direction: (0, 0, -1), speed: 1, radius: 0.01, stop: 0),
    ],
)"#;
    let e = parse_err(src);
    assert_eq!(e.field, "emitters[0].stop");
    assert_eq!((e.line, e.column), (4, 84));
    assert_eq!(e.message, "stop must be finite and > start (0 s), got 0");
    // `start` is not written: a negative stop is located at the written stop, an error on a
    // value that is not in the file at its enclosing value.
    let src = MINIMAL.replace("spacing: 0.01,", "spacing: 0.01, solver: (eos: Tait()),");
    assert!(parse(&src).is_ok());
}

#[test]
fn no_particle_source_is_a_scene_level_error() {
    let src = r#"(version: 1, name: "empty", duration: 1, spacing: 0.01)"#;
    let e = parse_err(src);
    assert_eq!((e.line, e.column, e.field.as_str()), (1, 1, "scene"));
    assert!(e.message.contains("no particle source"), "{}", e.message);
}

#[test]
fn load_scene_resolves_meshes_next_to_the_scene() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    std::fs::create_dir(dir.path().join("meshes")).unwrap_or_else(|e| panic!("{e}"));
    let mesh = dir.path().join("meshes").join("cube.obj");
    std::fs::write(&mesh, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap_or_else(|e| panic!("{e}"));
    let file = dir.path().join("scene.ron");
    let src = MINIMAL.replace(
        "Box(min: (0, 0, 0), max: (0.1, 0.1, 0.2))",
        "Mesh(path: \"meshes/cube.obj\")",
    );
    std::fs::write(&file, &src).unwrap_or_else(|e| panic!("{e}"));
    let scene = load_scene(&file).unwrap_or_else(|e| panic!("{e}"));
    let Shape::Mesh { path, .. } = &scene.fluid_blocks[0].shape else {
        panic!("not a mesh: {:?}", scene.fluid_blocks[0].shape);
    };
    assert_eq!(Path::new(path), mesh);

    std::fs::remove_file(&mesh).unwrap_or_else(|e| panic!("{e}"));
    let e = load_scene(&file)
        .err()
        .unwrap_or_else(|| panic!("a missing mesh must fail"));
    assert_eq!((e.line, e.column), (6, 39));
    assert_eq!(e.field, "fluid_blocks[0].shape.path");
    assert!(
        e.message
            .starts_with("mesh file `meshes/cube.obj` not found"),
        "{}",
        e.message
    );
}

#[test]
fn load_scene_reports_a_missing_file() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let file = dir.path().join("nope.ron");
    let e = load_scene(&file)
        .err()
        .unwrap_or_else(|| panic!("a missing file must fail"));
    assert_eq!((e.line, e.column, e.field.as_str()), (1, 1, "scene"));
    assert!(
        e.message.starts_with("cannot read the scene file"),
        "{}",
        e.message
    );
    assert_eq!(e.file, file);
}

#[test]
fn bad_input_never_panics() {
    for src in [
        "",
        "(",
        ")",
        "(version: 1,",
        "\"",
        "/* open",
        "(version: 1, name: \"x\", duration: 1e400, spacing: 0.01)",
        "(version: 99999999999, name: \"x\")",
        &"(".repeat(100_000),
        "[[[[{{{{(((('",
        "(a: r#\"raw ) string\"#, b: 'c', c: b\"x\")",
    ] {
        assert!(parse(src).is_err(), "{src}");
    }
}

#[test]
fn unknown_fields_inside_variants_are_refused() {
    let src = MINIMAL.replace("max: (0.1, 0.1, 0.2)", "max: (0.1, 0.1, 0.2), size: 1");
    let e = parse_err(&src);
    assert_eq!(e.field, "fluid_blocks[0].shape.size");
    assert!(
        e.message.contains("unknown field `size`") && e.message.contains("`min`, `max`"),
        "{}",
        e.message
    );
    let src = MINIMAL.replace(
        "spacing: 0.01,",
        "spacing: 0.01, solver: (eos: Tait(gama: 7)),",
    );
    let e = parse_err(&src);
    assert_eq!(e.field, "solver.eos.gama");
    assert!(e.message.contains("expected `gamma`"), "{}", e.message);
}

/// A scene with one porous body of the given permeability (RON text).
fn porous_scene_with(permeability: &str) -> String {
    format!(
        r#"(
    version: 1,
    name: "k",
    duration: 1,
    spacing: 0.01,
    materials: {{ "foam": Porous(porosity: 0.7, permeability: {permeability}) }},
    bodies: [(name: "b", shape: Box(min: (0, 0, 0), max: (0.05, 0.05, 0.05)), material: "foam")],
)"#
    )
}

/// Anisotropic tensors the lattice pair law represents are accepted (1000:1 on the lattice
/// axes, 10:1 turned off them), one it cannot (100:1 turned 30° about z in a region) is refused
/// with the region's path, whatever the field order.
#[test]
fn anisotropic_tensors_are_accepted_when_the_lattice_represents_them() {
    let axes_on = "axes: ((1, 0, 0), (0, 1, 0), (0, 0, 1))";
    let axes_off = "axes: ((0.8660254, 0.5, 0), (-0.5, 0.8660254, 0), (0, 0, 1))";
    for ok in [
        format!("Tensor(principal: (1e-9, 1e-9, 1e-12), {axes_on})"),
        format!("Tensor(principal: (1e-9, 1e-10, 1e-10), {axes_off})"),
    ] {
        parse(&porous_scene_with(&ok)).unwrap_or_else(|e| panic!("{ok}: {e}"));
    }
    let region = format!(
        r#"(
    version: 1,
    name: "k",
    duration: 1,
    spacing: 0.01,
    materials: {{ "foam": Porous(porosity: 0.7, permeability: Isotropic(1e-9)) }},
    bodies: [(name: "b", shape: Box(min: (0, 0, 0), max: (0.05, 0.05, 0.05)), material: "foam",
              permeability_regions: [(region: Box(min: (0, 0, 0), max: (0.02, 0.05, 0.05)),
                                      permeability: Tensor(principal: (1e-9, 1e-11, 1e-11), {axes_off}))])],
)"#
    );
    let err = parse_err(&region).to_string();
    assert!(
        err.contains(
            "bodies[0].permeability_regions[0].permeability: this tensor (anisotropy 100:1)"
        ),
        "{err}"
    );
}

/// `gravity_ramp` defaults to 0, is read in seconds, and may not outlast the run.
#[test]
fn gravity_ramp_is_optional_and_bounded_by_the_duration() {
    assert_eq!(
        parse(MINIMAL)
            .unwrap_or_else(|e| panic!("{e}"))
            .gravity_ramp,
        0.0
    );
    let ramped = MINIMAL.replace("duration: 1,", "duration: 1, gravity_ramp: 0.5,");
    assert_eq!(
        parse(&ramped)
            .unwrap_or_else(|e| panic!("{e}"))
            .gravity_ramp,
        0.5
    );
    let long = MINIMAL.replace("duration: 1,", "duration: 1, gravity_ramp: 2,");
    let err = parse_err(&long).to_string();
    assert!(
        err.contains("gravity_ramp must be in [0, 1] s, got 2"),
        "{err}"
    );
}

#[test]
fn output_surface_camera_and_section_parse_and_bad_values_are_located() {
    let src = MINIMAL.replace(
        "    fluid_blocks:",
        "    output: (export: Vtu, only: Fluid, surface: true, mesh_format: Both, render: true,\n        camera: (position: (0.5, -1, 0.4), target: (0.05, 0.05, 0.1)),\n        section: (point: (0.05, 0.05, 0), normal: (0, -1, 0))),\n    fluid_blocks:",
    );
    let scene = parse(&src).unwrap();
    assert_eq!(scene.output.export, ExportFormat::Vtu);
    assert_eq!(scene.output.only, ParticleFilter::Fluid);
    assert!(scene.output.surface && scene.output.render);
    assert_eq!(scene.output.mesh_format, MeshFormat::Both);
    assert_eq!(scene.output.camera.unwrap().fov, 40.0);
    assert_eq!(scene.output.section.unwrap().normal, [0.0, -1.0, 0.0]);

    let bad = src.replace("target: (0.05, 0.05, 0.1)", "target: (0.5, -1, 0.4)");
    let e = parse_err(&bad);
    assert_eq!((e.line, e.field.as_str()), (7, "output.camera.target"));
    assert!(
        e.message.contains("must differ from its position"),
        "{}",
        e.message
    );

    let bad = src.replace("(0.05, 0.05, 0.1))", "(0.05, 0.05, 0.1), fov: 0)");
    let e = parse_err(&bad);
    assert_eq!((e.line, e.field.as_str()), (7, "output.camera.fov"));

    let bad = src.replace("normal: (0, -1, 0)", "normal: (0, 0, 0)");
    let e = parse_err(&bad);
    assert_eq!((e.line, e.field.as_str()), (8, "output.section.normal"));
}

#[test]
fn wall_friction_parses_and_out_of_range_values_are_located() {
    let src = FULL.replace("half_extent: 1)),", "half_extent: 1), friction: 0.15),");
    let scene = parse(&src).unwrap();
    assert_eq!(scene.boundaries[1].friction, Some(0.15));
    for bad in ["friction: -0.15", "friction: 11"] {
        let e = parse_err(&src.replace("friction: 0.15", bad));
        assert_eq!(e.field, "boundaries[1].friction", "{bad}: {e}");
        assert!(e.message.contains("[0, 10]"), "{bad}: {}", e.message);
    }
}
