//! Every scene under `assets/scenes/malformed/` has exactly one defect; loading it must fail
//! with the expected line, column, field and message. The positions were counted by hand from
//! the files, so a broken locator fails here.

use std::path::PathBuf;

use porous_sph_io::scene::load_scene;

/// One malformed scene and the error it must produce.
struct Case {
    /// File name under `assets/scenes/malformed/`.
    file: &'static str,
    /// Expected line and column of the error.
    line: usize,
    column: usize,
    /// Expected field path.
    field: &'static str,
    /// A substring the message must contain (usually the whole message).
    message: &'static str,
}

const fn case(
    file: &'static str,
    line: usize,
    column: usize,
    field: &'static str,
    message: &'static str,
) -> Case {
    Case {
        file,
        line,
        column,
        field,
        message,
    }
}

const CASES: &[Case] = &[
    case(
        "unknown_field.ron",
        18,
        13,
        "bodies[0].colour",
        "unknown field `colour` in `Body`; expected one of `name`, `shape`, `material`, \
         `saturation`, `velocity`, `motion`, `permeability_regions`, `fixed_saturation`",
    ),
    case(
        "wrong_type.ron",
        7,
        22,
        "fluid.no_slip",
        "expected `true` or `false`, found `\"yes\"`",
    ),
    case(
        "missing_required_field.ron",
        10,
        9,
        "materials[\"foam\"].permeability",
        "missing required field `permeability`",
    ),
    case(
        "unclosed_paren.ron",
        14,
        9,
        "bodies[0]",
        "unclosed `(`: expected `)` before the `]` at 18:5",
    ),
    case(
        "version_2.ron",
        3,
        14,
        "version",
        "version must be 1 (the scene schema this build reads), got 2",
    ),
    case(
        "negative_spacing.ron",
        6,
        14,
        "spacing",
        "spacing must be in [1e-5, 10] m, got -0.01",
    ),
    case(
        "porosity_above_one.ron",
        9,
        23,
        "materials[\"foam\"].porosity",
        "porosity must be in (0, 1) exclusive, got 1.2",
    ),
    case(
        "porosity_zero.ron",
        9,
        23,
        "materials[\"foam\"].porosity",
        "porosity must be in (0, 1) exclusive, got 0",
    ),
    case(
        "negative_permeability.ron",
        10,
        27,
        "materials[\"foam\"].permeability",
        "permeability must be in (0, 0.001] m², got -1e-9",
    ),
    case(
        "tensor_not_positive_definite.ron",
        11,
        28,
        "materials[\"foam\"].permeability.principal",
        "principal permeabilities must each be in (0, 0.001] m² (a positive definite tensor), \
         got (1e-9, 0, 1e-9)",
    ),
    case(
        "tensor_too_anisotropic_for_lattice.ron",
        12,
        27,
        "materials[\"foam\"].permeability",
        "this tensor (anisotropy 100:1) is too anisotropic for its orientation on the particle \
         lattice: the pair weights would carry the flux along its weakest axis 137.351 % off (at \
         most 1 % is accepted). Turn its principal axes onto the x, y, z axes (any anisotropy \
         works there) or keep the anisotropy below about 10:1",
    ),
    case(
        "tensor_axes_not_orthonormal.ron",
        12,
        23,
        "materials[\"foam\"].permeability.axes",
        "axes must be orthonormal within 1e-6 (unit length, mutually perpendicular), but \
         axes[0] · axes[1] = 0.1",
    ),
    case(
        "capillary_alpha_too_high.ron",
        11,
        30,
        "materials[\"foam\"].capillary_alpha",
        "capillary_alpha must be in (0, 1], got 1.5",
    ),
    case(
        "negative_capillary_pressure.ron",
        11,
        33,
        "materials[\"foam\"].capillary_pressure",
        "capillary_pressure must be in [0, 1e8] Pa, got -100",
    ),
    case(
        "zero_liquid_viscosity.ron",
        11,
        31,
        "materials[\"foam\"].liquid_viscosity",
        "liquid_viscosity must be in (0, 1000] Pa·s, got 0",
    ),
    case(
        "saturation_above_one.ron",
        18,
        25,
        "bodies[0].saturation",
        "saturation must be in [0, 1], got 1.5",
    ),
    case(
        "water_level_without_fixed_saturation.ron",
        19,
        26,
        "bodies[0].water_level",
        "a water level describes a reservoir: it needs `fixed_saturation: true`",
    ),
    case(
        "unknown_material.ron",
        17,
        23,
        "bodies[0].material",
        "material `fome` is not defined; defined materials: `foam`",
    ),
    case(
        "box_min_above_max.ron",
        16,
        29,
        "bodies[0].shape.min",
        "min must be < max on every axis, got min (0, 0, 0.1) and max (0.05, 0.05, 0.05)",
    ),
    case(
        "emitter_zero_direction.ron",
        21,
        44,
        "emitters[0].direction",
        "direction must be a finite, non-zero vector, got (0, 0, 0)",
    ),
    case(
        "missing_mesh.ron",
        16,
        31,
        "bodies[0].shape.path",
        "mesh file `meshes/missing.obj` not found",
    ),
    case(
        "mesh_without_triangles.ron",
        16,
        31,
        "bodies[0].shape.path",
        "mesh file `meshes/no_triangles.obj` cannot be used: the mesh has no triangles (an OBJ \
         file with at least one triangle is needed)",
    ),
    case(
        "duplicate_body_names.ron",
        20,
        19,
        "bodies[1].name",
        "body name `sponge` is already used by bodies[0]; body names must be unique",
    ),
    case(
        "cfl_too_high.ron",
        7,
        19,
        "solver.cfl",
        "cfl must be in (0, 1], got 2",
    ),
    case(
        "incompressible_tolerance_too_high.ron",
        7,
        57,
        "solver.pressure_solver.tolerance",
        "tolerance must be in (0, 0.1], got 0.5",
    ),
    case(
        "shifting_mach_too_high.ron",
        7,
        49,
        "solver.particle_shifting.mach",
        "mach must be in (0, 1], got 2",
    ),
    case(
        "nan_duration.ron",
        5,
        15,
        "duration",
        "duration must be in (0, 100000] s, got NaN",
    ),
    case(
        "string_for_number.ron",
        6,
        14,
        "spacing",
        "expected a number, found `\"0.01\"`",
    ),
    case(
        "keyframes_not_increasing.ron",
        19,
        31,
        "bodies[0].motion.times[2]",
        "times must be strictly increasing, but times[2] = 0.5 s does not exceed times[1] = 1 s",
    ),
    case(
        "unknown_variant.ron",
        7,
        22,
        "solver.kernel",
        "unknown variant `Gaussian`",
    ),
    case(
        "vector_two_components.ron",
        7,
        23,
        "gravity",
        "found 2 element(s) (a vector is written `(x, y, z)`)",
    ),
    case(
        "emitter_stop_before_start.ron",
        21,
        97,
        "emitters[0].stop",
        "stop must be finite and > start (1 s), got 0.5",
    ),
    case(
        "boundary_zero_layers.ron",
        21,
        80,
        "boundaries[0].layers",
        "layers must be in 1..=6, got 0",
    ),
    case(
        "duplicate_material.ron",
        12,
        9,
        "materials[\"foam\"]",
        "material \"foam\" is defined more than once; names must be unique",
    ),
    case(
        "no_particle_source.ron",
        2,
        1,
        "scene",
        "the scene has no particle source: add at least one fluid block, body, boundary or \
         emitter",
    ),
];

fn malformed_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/malformed")
}

#[test]
fn every_malformed_scene_fails_at_the_expected_place_with_the_expected_message() {
    let mut failures = Vec::new();
    for c in CASES {
        let path = malformed_dir().join(c.file);
        match load_scene(&path) {
            Ok(_) => failures.push(format!("{}: loaded without error", c.file)),
            Err(e) => {
                let got = (e.line, e.column, e.field.as_str());
                let want = (c.line, c.column, c.field);
                if got != want || !e.message.contains(c.message) || e.file != path {
                    failures.push(format!(
                        "{}:\n  expected {}:{}: {}: …{}…\n  got      {}:{}: {}: {}",
                        c.file,
                        c.line,
                        c.column,
                        c.field,
                        c.message,
                        e.line,
                        e.column,
                        e.field,
                        e.message
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn every_malformed_file_is_in_the_table() {
    let mut files: Vec<String> = std::fs::read_dir(malformed_dir())
        .unwrap_or_else(|e| panic!("cannot list the malformed scenes: {e}"))
        .filter_map(|entry| entry.ok())
        .map(|entry| entry.file_name().to_string_lossy().into_owned())
        .filter(|name| name.ends_with(".ron"))
        .collect();
    files.sort();
    let mut listed: Vec<String> = CASES.iter().map(|c| c.file.to_owned()).collect();
    listed.sort();
    assert_eq!(files, listed);
    assert!(CASES.len() >= 18);
}

#[test]
fn the_display_starts_with_file_line_column_field() {
    let path = malformed_dir().join("porosity_above_one.ron");
    let e = load_scene(&path)
        .err()
        .unwrap_or_else(|| panic!("porosity_above_one.ron must fail"));
    assert_eq!(
        e.to_string(),
        format!(
            "{}:9:23: materials[\"foam\"].porosity: porosity must be in (0, 1) exclusive, got 1.2",
            path.display()
        )
    );
}
