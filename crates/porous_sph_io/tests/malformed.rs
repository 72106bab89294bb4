//! Every scene under `assets/scenes/malformed/` has exactly one defect; checking it (loading,
//! estimating and building it as `porous-sph check` and `run` do, against a fixed 1 GiB memory
//! budget so the result does not depend on the machine) must fail with the expected line,
//! column, field and message. The positions were counted by hand from the files, so a broken
//! locator fails here.

use std::path::PathBuf;

use porous_sph_io::check::{check_file, Budget};
use porous_sph_io::scene::load_scene;

/// The memory budget of the table (1 GiB) with the default work limits.
fn budget() -> Budget {
    Budget {
        bytes: 1 << 30,
        ..Budget::machine()
    }
}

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
         `saturation`, `velocity`, `angular_velocity`, `motion`, `permeability_regions`, `fixed_saturation`",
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
        "load_on_rigid_body.ron",
        15,
        19,
        "bodies[0].load",
        "a load deforms an elastic body; this body is rigid",
    ),
    case(
        "load_traction_huge.ron",
        15,
        80,
        "bodies[0].load.traction.z",
        "z must be in [-1e9, 1e9] Pa, got -1e12",
    ),
    case(
        "poisson_ratio_half.ron",
        10,
        28,
        "materials[\"rubber\"].poisson_ratio",
        "poisson_ratio must be in (-1, 0.5) exclusive, got 0.5",
    ),
    case(
        "youngs_modulus_zero.ron",
        11,
        39,
        "materials[\"foam\"].elastic.youngs_modulus",
        "youngs_modulus must be in (0, 1e13] Pa, got 0",
    ),
    case(
        "wet_youngs_modulus_negative.ron",
        11,
        64,
        "materials[\"foam\"].elastic.wet_youngs_modulus",
        "wet_youngs_modulus must be in (0, 1e13] Pa, got -1",
    ),
    case(
        "wet_modulus_on_impermeable.ron",
        11,
        33,
        "materials[\"rubber\"].wet_youngs_modulus",
        "an impermeable elastic material holds no water",
    ),
    case(
        "elastic_sheet_one_particle_thick.ron",
        14,
        20,
        "bodies[0].shape",
        "elastic body `sheet`: the particle at (0.0050, 0.0050, 0.1050) m has coplanar rest \
         neighbours (a body one particle thick)",
    ),
    case(
        "elastic_rod_too_thin.ron",
        14,
        20,
        "bodies[0].shape",
        "elastic body `rod`: the particle at (0.0050, 0.0050, 0.1050) m has 2 rest neighbours \
         within the kernel support 0.0240 m, fewer than the 6",
    ),
    case(
        "elastic_body_wraps_onto_itself.ron",
        14,
        20,
        "bodies[0].shape",
        "elastic body `bar`: its 250 samples overlap one another (its bounds hold 125 lattice \
         cells): it is longer than the periodic box along an axis",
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
    case(
        "periodic_container_huge_span.ron",
        9,
        35,
        "domain.max",
        "max reaches y = 1e30 m, beyond the extent cap of 65536 spacings (163.84 m at spacing \
         0.0025 m): single-precision positions there resolve less than 1/128 of a spacing, and \
         the lattices, neighbour grid and first Δt follow the extent; keep every object within \
         163.84 m of the origin",
    ),
    case(
        "periodic_container_memory.ron",
        9,
        18,
        "boundaries[0]",
        "scene needs about 44311 MiB for 5.81e7 particles but only 1024 MiB are available; the \
         largest part, boundaries[0], samples to about 5.81e7 particles (44311 MiB at 800 B a \
         particle): coarsen `spacing` or shrink it",
    ),
    case(
        "periodic_domain_too_long.ron",
        9,
        35,
        "domain.max",
        "max reaches y = 1e19 m, beyond the extent cap of 65536 spacings (163.84 m",
    ),
    case(
        "periodic_container_all_axes.ron",
        8,
        26,
        "boundaries[0].shape",
        "a container keeps no wall when the domain is periodic along x, y and z (the walls \
         normal to periodic axes are left out): remove it or make an axis non-periodic",
    ),
    case(
        "periodic_axis_too_thin.ron",
        8,
        46,
        "domain.max[2]",
        "the domain is periodic along z but only 0.01 m long there, less than the kernel \
         support 2h = 0.024 m: a particle would meet its own image; make it at least 0.024 m \
         long or turn that axis' periodicity off",
    ),
    case(
        "mesh_too_fine.ron",
        12,
        9,
        "bodies[0]",
        "scene needs about 762939 MiB for 1.00e9 particles but only 1024 MiB are available; the \
         largest part, bodies[0], samples to about 1.00e9 particles",
    ),
    case(
        "mesh_scale_huge.ron",
        13,
        57,
        "bodies[0].shape.scale",
        "the mesh scaled by 1e39 and offset by (0, 0, 0) reaches x = 1e39 m, beyond the extent \
         cap of 65536 spacings (655.36 m at spacing 0.01 m); keep every object within 655.36 m \
         of the origin",
    ),
    case(
        "deep_some.ron",
        5,
        94,
        "duration",
        "brackets nested deeper than 16 levels (a scene needs fewer than 10)",
    ),
    case(
        "long_string.ron",
        4,
        11,
        "name",
        "a string of 5000 characters; at most 4096 are accepted (names and mesh paths)",
    ),
    case(
        "duplicate_field.ron",
        7,
        5,
        "spacing",
        "field `spacing` is given more than once in `Scene`",
    ),
    case(
        "shape_samples_to_nothing.ron",
        13,
        20,
        "bodies[0].shape",
        "body `sheet` samples to no particle at spacing 0.01 m: it is thinner than one spacing \
         or lies outside the domain; enlarge it or refine `spacing`",
    ),
    case(
        "emitter_far_away.ron",
        8,
        27,
        "emitters[0].position",
        "position reaches z = 1e19 m, beyond the extent cap of 65536 spacings (655.36 m at \
         spacing 0.01 m)",
    ),
    case(
        "body_far_away.ron",
        13,
        29,
        "bodies[0].shape.min",
        "min reaches z = 1e19 m, beyond the extent cap of 65536 spacings",
    ),
    case(
        "porosity_tiny.ron",
        9,
        23,
        "materials[\"foam\"].porosity",
        "porosity must be at least 0.001 (got 1e-300): the pore volume φ dx³ is kept in single \
         precision, and below that the saturation no longer agrees with the absorbed mass",
    ),
    case(
        "first_dt_below_floor.ron",
        7,
        34,
        "fluid.kinematic_viscosity",
        "the first time step would be 1.440e-8 s, below the floor of 1e-7 s (more than 1e7 \
         substeps per simulated second); it is set by the viscous bound 0.1 h²/ν at h = \
         1.2000e-3 m",
    ),
    case(
        "fluid_block_too_fast.ron",
        7,
        81,
        "fluid_blocks[0].velocity",
        "velocity must have |v| <= 1000 m/s (the automatic sound speed, 10 |v|, is capped at \
         1e4 m/s), got |v| = 1e30 m/s",
    ),
    case(
        "fluid_inside_wall.ron",
        7,
        28,
        "fluid_blocks[0].shape",
        "fluid_blocks[0] lies entirely inside walls, solids or porous bodies: all its 300 \
         samples are within 0.5 spacing of a solid sample and were removed; move it into the \
         free space",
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
        match check_file(&path, budget()) {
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
