//! Scene files: the RON scene schema v1, its validation, and errors located at file:line:column.
//!
//! One [RON](https://github.com/ron-rs/ron) file describes a whole scene: duration and frame
//! rate, particle spacing, gravity, solver settings, the free liquid, named porous materials,
//! blocks of liquid, bodies, boundaries, emitters, sinks, an optional domain and the output
//! settings. [`load_scene`] reads a file, [`parse_scene`] parses text; both check every value
//! against its physical range and return a [`SceneError`] naming the file, line, column and
//! field, and saying what would be valid.
//!
//! # Format
//!
//! - All quantities are SI: metres, seconds, kilograms, pascals. Each field's documentation in
//!   [`Scene`] and the types it contains gives its meaning, unit, default and valid range.
//! - Only `version`, `name`, `duration` and `spacing` are required at the top level; every other
//!   top-level field has a default, so a small scene stays short. Unknown fields are errors.
//! - Vectors are RON tuples `(x, y, z)`; integers are accepted where a number is expected.
//! - Choices are named enum variants: unit variants as a bare name (`kernel: CubicSpline`), the
//!   others with their fields in parentheses (`shape: Box(min: (0, 0, 0), max: (1, 1, 1))`,
//!   `eos: Tait(gamma: 7)`, `permeability: Isotropic(1e-9)`).
//! - The RON extensions `unwrap_variant_newtypes` and `implicit_some` are always on: a material
//!   is written `Porous(porosity: 0.7, ...)` rather than `Porous((porosity: 0.7, ...))`, and an
//!   optional value is written plainly (`stop: 2.0`; `Some(2.0)` and `None` work too).
//! - Comments (`// ...`, `/* ... */`) are allowed anywhere.
//! - Mesh paths are relative to the scene file's directory; [`load_scene`] resolves them and
//!   checks that the files exist.
//! - Direction vectors (emitter directions, rotation axes, plane normals) may have any non-zero
//!   length; the loader normalises them.
//!
//! A complete scene using every kind of object:
//!
//! ```
//! use std::path::Path;
//!
//! use porous_sph_io::scene::{parse_scene, Material, Permeability};
//!
//! let source = r#"
//! // A sponge under a pouring stream, in a tank.
//! (
//!     version: 1,
//!     name: "sponge_pour",
//!     duration: 2.0,               // s
//!     frame_rate: 30,              // frames per s
//!     spacing: 0.0025,             // particle spacing dx, m
//!     gravity: (0, 0, -9.81),      // m/s²
//!     gravity_ramp: 0.5,           // s: gravity ramped in from 0 (default 0: at once)
//!     solver: (
//!         kernel: WendlandC2,
//!         smoothing_ratio: 1.2,    // h / dx
//!         sound_speed: 0,          // 0 = automatic, 10 √(2 g H)
//!         eos: Tait(gamma: 7),
//!         cfl: 0.4,
//!         max_dt: 1e-3,
//!         neighbor_search: Grid,
//!         diffusion_model: Darcy,
//!         porous_dt: 1e-3,
//!         volume_floor: 0.01,
//!         shrink: ClampH(min_ratio: 0.5),
//!         seed: 7,
//!         particle_shifting: Off,  // or DeltaPlus(mach: 0.1)
//!         pressure_solver: Wcsph,  // or Incompressible(tolerance: 1e-3, consistency_sweeps: 3)
//!     ),
//!     fluid: (density: 1000, artificial_viscosity: 0.02, kinematic_viscosity: 1e-6),
//!     materials: {
//!         "foam": Porous(
//!             porosity: 0.7,
//!             permeability: Isotropic(1e-9),   // m²
//!             capillary_pressure: 15000,      // Pa
//!             capillary_alpha: 0.1,
//!             beta: 7,
//!             pore_pressure: 5e4,             // Pa
//!             liquid_viscosity: 0.01,         // Pa·s
//!         ),
//!         "layered": Porous(
//!             porosity: 0.5,
//!             permeability: Tensor(
//!                 principal: (1e-9, 1e-9, 1e-10),
//!                 axes: ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
//!             ),
//!         ),
//!     },
//!     fluid_blocks: [
//!         (shape: Box(min: (0.0, 0.0, 0.0), max: (0.1, 0.1, 0.02))),
//!     ],
//!     bodies: [
//!         (
//!             name: "sponge",
//!             shape: Box(min: (0.025, 0.025, 0.03), max: (0.075, 0.075, 0.08)),
//!             material: "foam",
//!             saturation: 0.0,
//!             motion: Translate(velocity: (0, 0, -0.05), start: 1.0, stop: 1.2),
//!             permeability_regions: [
//!                 (
//!                     name: "channel",
//!                     region: Path(points: [(0.03, 0.05, 0.05), (0.07, 0.05, 0.05)], radius: 0.005),
//!                     permeability: Isotropic(1e-8),
//!                 ),
//!             ],
//!         ),
//!         (
//!             name: "slab",
//!             shape: Cylinder(base: (0.2, 0.05, 0), axis: (0, 0, 0.02), radius: 0.03),
//!             material: "layered",
//!             saturation: 1.0,
//!             fixed_saturation: true,
//!         ),
//!     ],
//!     boundaries: [
//!         (shape: Container(min: (0, 0, 0), max: (0.3, 0.1, 0.15)), layers: 3),
//!         (
//!             shape: Funnel(top_center: (0.2, 0.05, 0.14), top_radius: 0.04, bottom_radius: 0.005, height: 0.03),
//!             motion: Rotate(center: (0.2, 0.05, 0), axis: (0, 0, 2), angular_velocity: 0.5),
//!         ),
//!         (shape: Solid(shape: Sphere(center: (0.25, 0.05, 0.05), radius: 0.01))),
//!     ],
//!     emitters: [
//!         (name: "nozzle", position: (0.05, 0.05, 0.12), direction: (0, 0, -1), speed: 0.5, radius: 0.004, stop: 1.0),
//!     ],
//!     sinks: [(name: "drain", min: (0.28, 0, 0), max: (0.3, 0.1, 0.01))],
//!     domain: (min: (-0.1, -0.1, -0.1), max: (0.4, 0.2, 0.3), periodic: (false, false, false)),
//!     output: (export: Ply, preview: true, color_by: Saturation, every: 2),
//! )
//! "#;
//!
//! let scene = parse_scene(source, Path::new("sponge_pour.ron"))?;
//! assert_eq!(scene.bodies[0].name, "sponge");
//! let Material::Porous(foam) = &scene.materials["foam"] else { unreachable!() };
//! assert_eq!(foam.permeability, Permeability::Isotropic(1e-9));
//! assert_eq!(foam.pore_gamma, 7.0); // a default
//! assert_eq!(scene.emitters[0].stop, Some(1.0));
//! # Ok::<(), porous_sph_io::scene::SceneError>(())
//! ```
//!
//! # Limits
//!
//! Checked before anything is allocated, so that no scene makes the loader panic, abort or
//! hang (docs/loader.md has the reasons and the fuzz harness that checks them):
//!
//! - the text: at most [`MAX_SCENE_BYTES`] (1 MiB), brackets nested at most [`MAX_NESTING`]
//!   (16) deep, strings of at most [`MAX_STRING_CHARS`] (4096) characters; a UTF-8
//!   byte-order mark is skipped and CR-only line ends read as line ends;
//! - the extent cap: every position and every point a shape reaches within
//!   [`MAX_EXTENT_SPACINGS`] (65536) spacings of the origin; a periodic axis at least one
//!   kernel support (2h) long; object speeds at most [`MAX_OBJECT_SPEED`] (1000 m/s);
//! - physical floors where single-precision arithmetic breaks: porosity ≥ [`MIN_POROSITY`],
//!   permeability ≥ [`MIN_PERMEABILITY`], pore-liquid viscosity ≥ [`MIN_LIQUID_VISCOSITY`],
//!   solid density ≥ [`MIN_SOLID_DENSITY`], capillary α ≥ [`MIN_CAPILLARY_ALPHA`], pore
//!   pressure ≤ [`MAX_PORE_PRESSURE`];
//! - when the scene is built ([`crate::spawn::build_scene`]): the lattices its shapes walk,
//!   the memory its particles need (periodic spans, meshes by volume, emitters over the run;
//!   the refusal names the object that costs most), the first Δt against
//!   [`crate::spawn::MIN_FIRST_DT`]; fluid sampled inside walls, solids or porous bodies is
//!   removed ([`crate::spawn::FLUID_CLEARANCE`]).
//!
//! # Errors
//!
//! A [`SceneError`] displays as `FILE:LINE:COLUMN: FIELD: MESSAGE`, for example
//!
//! ```text
//! scenes/pour.ron:12:23: materials["foam"].porosity: porosity must be in (0, 1) exclusive, got 1.2
//! ```
//!
//! The field is a path into the scene: fields joined with `.`, list elements as `[i]`, map
//! entries as `["key"]`; variant names do not appear (`bodies[0].shape.min`). Syntax and type
//! errors come from the RON parser with its position; range errors found afterwards are located
//! by a tolerant scan of the source text, at the offending value, or at the nearest enclosing
//! value written in the file when the value itself is a default. Errors found when the scene
//! is built (a shape that samples to nothing, the memory refusal) are located the same way
//! through [`Scene::origin`]. The checks run in the
//! declaration order of the schema, so the first problem reported is always the same one.

use std::borrow::Cow;
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ron::error::{Error as RonError, Position, SpannedError};
use ron::extensions::Extensions;

mod locate;
mod schema;
mod validate;

pub use schema::{
    Body, Boundary, BoundaryShape, Camera, ColorBy, Correction, DiffusionModel, Domain, ElasticLaw,
    Elasticity, Emitter, Eos, ExportFormat, FluidBlock, FluidMaterial, KernelChoice, Material,
    MeshFormat, Motion, NeighborSearch, Output, ParticleFilter, ParticleShifting, Permeability,
    PermeabilityRegion, PorousMaterial, PressureSolver, Region, Scene, Section, Shape,
    ShrinkPolicy, Sink, Solver, DEFAULT_BODY_COLOR, SCENE_VERSION,
};

use locate::{Pos, SourceIndex};
use validate::Invalid;
pub use validate::{
    MAX_EXTENT_SPACINGS, MAX_OBJECT_SPEED, MAX_PORE_PRESSURE, MIN_CAPILLARY_ALPHA,
    MIN_LIQUID_VISCOSITY, MIN_PERMEABILITY, MIN_POROSITY, MIN_SOLID_DENSITY,
};

/// An invalid scene: where the problem is and what would be valid.
///
/// Displays as `{file}:{line}:{column}: {field}: {message}`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}:{line}:{column}: {field}: {message}", file.display())]
pub struct SceneError {
    /// The scene file (as given to [`load_scene`] or [`parse_scene`]).
    pub file: PathBuf,
    /// Line of the problem, from 1 (1 when the problem has no place in the text).
    pub line: usize,
    /// Column of the problem in characters, from 1.
    pub column: usize,
    /// Path of the offending field, such as `bodies[1].material` or
    /// `materials["foam"].porosity`; `scene` for the scene as a whole.
    pub field: String,
    /// What is wrong and what would be valid, e.g.
    /// "porosity must be in (0, 1) exclusive, got 1.2".
    pub message: String,
}

impl SceneError {
    fn at(file: &Path, pos: Pos, path: &str, message: String) -> Self {
        Self {
            file: file.to_owned(),
            line: pos.line,
            column: pos.col,
            field: if path.is_empty() {
                "scene".to_owned()
            } else {
                path.to_owned()
            },
            message,
        }
    }

    fn invalid(file: &Path, index: &SourceIndex, invalid: Invalid) -> Self {
        Self::at(
            file,
            index.locate(&invalid.path),
            &invalid.path,
            invalid.message,
        )
    }
}

/// Largest scene file read, in bytes (1 MiB): scenes are a few kB (meshes live in their own
/// files); anything larger is refused before it is parsed.
pub const MAX_SCENE_BYTES: usize = 1 << 20;

/// Deepest bracket nesting accepted (the shipped scenes nest at most 6 deep, 8 with every
/// optional value written `Some(...)`); deeper text is refused before the RON parser sees it
/// (which takes seconds on `Some(` nested 10⁵ deep), and the locator's work per wrapper chain
/// grows with the cube of the depth.
pub const MAX_NESTING: usize = 16;

/// Longest string accepted, in characters (names, mesh paths).
pub const MAX_STRING_CHARS: usize = 4096;

/// Where a scene came from, to locate errors found after parsing (see [`Scene::origin`]).
///
/// Every origin compares equal to every other: it is not part of the scene's content.
#[derive(Debug, Clone, Default)]
pub struct SceneOrigin {
    file: PathBuf,
    index: Option<Arc<SourceIndex>>,
}

impl PartialEq for SceneOrigin {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl SceneOrigin {
    /// The scene file (`scene` for a scene built in code).
    pub fn file(&self) -> &Path {
        if self.index.is_none() && self.file.as_os_str().is_empty() {
            Path::new("scene")
        } else {
            &self.file
        }
    }

    /// An error about the value at `path` (see [`SceneError::field`]), located at that value
    /// or the nearest enclosing value written in the file (1:1 for a scene built in code).
    pub fn error(&self, path: &str, message: impl Into<String>) -> SceneError {
        let pos = self.index.as_ref().map_or(Pos::START, |i| i.locate(path));
        SceneError::at(self.file(), pos, path, message.into())
    }
}

/// The RON options every scene is read and written with.
fn ron_options() -> ron::Options {
    ron::Options::default()
        .with_default_extension(Extensions::UNWRAP_VARIANT_NEWTYPES | Extensions::IMPLICIT_SOME)
}

/// Parses and validates a scene from RON text. `file` is only used in errors.
///
/// Direction vectors (emitter directions, rotation axes, plane normals) are normalised. Mesh
/// paths are left as written; [`load_scene`] resolves them.
///
/// # Errors
///
/// A [`SceneError`] at the first problem: a syntax or type error, an unknown or missing field,
/// a value out of range, or an inconsistency (an unknown material, a duplicate name, no particle
/// source).
pub fn parse_scene(source: &str, file: &Path) -> Result<Scene, SceneError> {
    if source.len() > MAX_SCENE_BYTES {
        let message = format!(
            "the scene is {} bytes; at most {MAX_SCENE_BYTES} bytes (1 MiB) are read (scenes are \
             a few kB, meshes live in their own files)",
            source.len()
        );
        return Err(SceneError::at(file, Pos::START, "", message));
    }
    let source = normalise_source(source);
    let source = source.as_ref();
    let index = SourceIndex::new(source);
    // Limits first: the RON parser is slow on pathological nesting and long strings.
    if let Some((pos, message)) = index.limit_error(MAX_NESTING, MAX_STRING_CHARS) {
        let path = index.path_at(pos).to_owned();
        return Err(SceneError::at(file, pos, &path, message));
    }
    // A newer schema may not parse at all as v1: say so before anything else. The version is
    // read off the index (a second RON pass that skips every other field took most of the
    // parse time on nested wrappers); a version that is not a plain integer is left to RON.
    if let Some(pos) = index.find("version") {
        if let Ok(version) = locate::token_text_at(source, pos).parse::<u64>() {
            validate::version(version).map_err(|e| SceneError::invalid(file, &index, e))?;
        }
    }
    let mut scene: Scene = ron_options()
        .from_str(source)
        .map_err(|e| ron_error(file, source, &index, &e))?;
    // serde keeps the last of two equal map keys: refuse them instead.
    if let Some((path, pos)) = index.duplicate_key("materials") {
        let name = path.trim_start_matches("materials[").trim_end_matches(']');
        let message = format!("material {name} is defined more than once; names must be unique");
        return Err(SceneError::at(file, pos, path, message));
    }
    validate::validate(&scene).map_err(|e| SceneError::invalid(file, &index, e))?;
    normalise_directions(&mut scene);
    scene.origin = SceneOrigin {
        file: file.to_owned(),
        index: Some(Arc::new(index)),
    };
    Ok(scene)
}

/// The text as the parser reads it: without a leading UTF-8 byte-order mark, and with
/// old-Mac line ends (a lone CR) as line feeds, so `//` comments end where the line does.
/// Lines and columns are those an editor shows.
fn normalise_source(source: &str) -> Cow<'_, str> {
    let source = source.strip_prefix('\u{feff}').unwrap_or(source);
    let bytes = source.as_bytes();
    let lone_cr = bytes
        .iter()
        .enumerate()
        .any(|(i, &b)| b == b'\r' && bytes.get(i + 1) != Some(&b'\n'));
    if !lone_cr {
        return Cow::Borrowed(source);
    }
    let mut out = String::with_capacity(source.len());
    let mut chars = source.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '\r' && chars.peek() != Some(&'\n') {
            out.push('\n');
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}

/// Reads, parses and validates a scene file, then resolves mesh paths relative to the file's
/// directory.
///
/// # Errors
///
/// A [`SceneError`] if the file cannot be read (at 1:1), for every problem [`parse_scene`]
/// reports, and if a mesh file does not exist or is not an OBJ mesh with triangles.
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    let cannot = |e: std::io::Error| {
        let message = format!("cannot read the scene file: {e}");
        SceneError::at(path, Pos::START, "", message)
    };
    // Never read more than the limit (plus one byte to tell that it is exceeded).
    let file = std::fs::File::open(path).map_err(cannot)?;
    let size = file.metadata().map_or(0, |m| m.len());
    if size > MAX_SCENE_BYTES as u64 {
        let message = format!(
            "the scene file is {size} bytes; at most {MAX_SCENE_BYTES} bytes (1 MiB) are read \
             (scenes are a few kB, meshes live in their own files)"
        );
        return Err(SceneError::at(path, Pos::START, "", message));
    }
    let mut source = String::new();
    file.take(MAX_SCENE_BYTES as u64 + 1)
        .read_to_string(&mut source)
        .map_err(cannot)?;
    let dir = path.parent().unwrap_or_else(|| Path::new(""));
    parse_scene_in(&source, path, dir)
}

/// [`parse_scene`], then resolves mesh paths relative to `dir` and checks the meshes as
/// [`load_scene`] does (files that exist, triangles, the extent cap).
///
/// # Errors
/// As [`load_scene`].
pub fn parse_scene_in(source: &str, file: &Path, dir: &Path) -> Result<Scene, SceneError> {
    let mut scene = parse_scene(source, file)?;
    let origin = scene.origin.clone();
    resolve_meshes(&mut scene, dir).map_err(|e| origin.error(&e.path, e.message))?;
    validate::mesh_extents(&scene).map_err(|e| origin.error(&e.path, e.message))?;
    Ok(scene)
}

/// Writes a scene as pretty RON that [`parse_scene`] reads back to an equal scene.
///
/// # Errors
///
/// Only if RON serialization itself fails (it does not for these types).
pub fn scene_to_ron(scene: &Scene) -> Result<String, ron::Error> {
    let config = ron::ser::PrettyConfig::default()
        .extensions(Extensions::UNWRAP_VARIANT_NEWTYPES | Extensions::IMPLICIT_SOME);
    ron_options().to_string_pretty(scene, config)
}

/// A RON parse error, located and explained.
fn ron_error(file: &Path, source: &str, index: &SourceIndex, err: &SpannedError) -> SceneError {
    // An unbalanced bracket or unterminated string makes the parser's own position misleading:
    // report the opening bracket instead.
    if let Some((pos, message)) = index.syntax_error() {
        let path = index.path_at(*pos).to_owned();
        return SceneError::at(file, *pos, &path, message.clone());
    }
    let Position { line, col } = err.span.start;
    let pos = locate::skip_blank(source, Pos { line, col });
    let path = index.path_at(pos).to_owned();
    let found = || {
        let text = locate::token_text_at(source, pos);
        if text.is_empty() {
            "the end of the file".to_owned()
        } else {
            format!("`{text}`")
        }
    };
    let expected = |names: &[&str]| {
        let quoted: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
        match quoted.as_slice() {
            [] => "there are none".to_owned(),
            [one] => format!("expected {one}"),
            _ => format!("expected one of {}", quoted.join(", ")),
        }
    };
    let within = |outer: &Option<String>| {
        outer
            .as_ref()
            .map_or_else(String::new, |o| format!(" in `{o}`"))
    };
    let (path, message) = match &err.code {
        RonError::NoSuchStructField {
            expected: names,
            found,
            outer,
        } => (
            path,
            format!(
                "unknown field `{found}`{}; {}",
                within(outer),
                expected(names)
            ),
        ),
        RonError::NoSuchEnumVariant {
            expected: names,
            found,
            outer,
        } => (
            path,
            format!(
                "unknown variant `{found}`{}; {}",
                within(outer),
                expected(names)
            ),
        ),
        RonError::MissingStructField { field, outer } => (
            locate::field(&path, field),
            format!("missing required field `{field}`{}", within(outer)),
        ),
        RonError::DuplicateStructField { field, outer } => (
            // The position is usually at the repeated field itself: name it once.
            if locate::last_field(&path) == *field {
                path
            } else {
                locate::field(&path, field)
            },
            format!("field `{field}` is given more than once{}", within(outer)),
        ),
        RonError::ExpectedFloat => (path, format!("expected a number, found {}", found())),
        RonError::ExpectedInteger => (path, format!("expected an integer, found {}", found())),
        RonError::IntegerOutOfBounds => (
            path,
            format!(
                "expected a non-negative integer that fits the field, found {}",
                found()
            ),
        ),
        RonError::ExpectedBoolean => (
            path,
            format!("expected `true` or `false`, found {}", found()),
        ),
        RonError::ExpectedString | RonError::ExpectedStringEnd => (
            path,
            format!("expected a string in double quotes, found {}", found()),
        ),
        RonError::ExpectedArray => (path, format!("expected a list `[...]`, found {}", found())),
        RonError::ExpectedMap => (path, format!("expected a map `{{...}}`, found {}", found())),
        RonError::ExpectedStructLike | RonError::ExpectedNamedStructLike(_) => (
            path,
            format!("expected `(` opening a struct or tuple, found {}", found()),
        ),
        RonError::ExpectedComma => (
            path,
            format!("expected `,` between items, found {}", found()),
        ),
        RonError::ExpectedIdentifier => (
            path,
            format!("expected a field or variant name, found {}", found()),
        ),
        RonError::ExpectedMapColon => (
            path,
            format!("expected `:` after the key, found {}", found()),
        ),
        RonError::ExpectedDifferentLength { expected, found } => {
            let hint = if expected.contains("length 3") {
                " (a vector is written `(x, y, z)`)"
            } else {
                ""
            };
            (
                path,
                format!("expected {expected}, found {found} element(s){hint}"),
            )
        }
        RonError::InvalidValueForType { expected, found } => {
            (path, format!("expected {expected}, found {found}"))
        }
        RonError::Eof => (path, "unexpected end of file".to_owned()),
        RonError::TrailingCharacters => (
            path,
            format!("unexpected text after the end of the scene: {}", found()),
        ),
        other => (path, format!("{other} (found {})", found())),
    };
    SceneError::at(file, pos, &path, message)
}

/// Normalises a direction vector unless it already has unit length (so already unit vectors
/// stay bit-identical and parsing is idempotent). Validation guarantees it is non-zero.
fn normalise(v: &mut [f64; 3]) {
    let n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    if (n2 - 1.0).abs() > 4.0 * f64::EPSILON {
        let n = n2.sqrt();
        for c in v {
            *c /= n;
        }
    }
}

fn normalise_motion(motion: Option<&mut Motion>) {
    if let Some(Motion::Rotate { axis, .. }) = motion {
        normalise(axis);
    }
}

fn normalise_directions(scene: &mut Scene) {
    for body in &mut scene.bodies {
        normalise_motion(body.motion.as_mut());
    }
    for boundary in &mut scene.boundaries {
        if let BoundaryShape::Plane { normal, .. } = &mut boundary.shape {
            normalise(normal);
        }
        normalise_motion(boundary.motion.as_mut());
    }
    for emitter in &mut scene.emitters {
        normalise(&mut emitter.direction);
    }
}

/// Makes a mesh path relative to `dir` (unless absolute) and checks that the file exists.
fn resolve_mesh(shape: &mut Shape, path: &str, dir: &Path) -> Result<(), Invalid> {
    let Shape::Mesh { path: file, .. } = shape else {
        return Ok(());
    };
    let field = locate::field(path, "path");
    let written = Path::new(file.as_str());
    // Absolute, so that building the scene later finds it whatever directory it is given.
    let joined = if written.is_absolute() {
        written.to_path_buf()
    } else {
        dir.join(written)
    };
    let resolved = std::path::absolute(&joined).unwrap_or(joined);
    if !resolved.is_file() {
        return Err(Invalid {
            path: field,
            message: format!(
                "mesh file `{file}` not found (looked for `{}`); mesh paths are relative to the \
                 scene file's directory",
                resolved.display()
            ),
        });
    }
    if let Err(why) = crate::spawn::check_mesh(&resolved) {
        return Err(Invalid {
            path: field,
            message: format!(
                "mesh file `{file}` cannot be used: {why} (an OBJ file with at least one \
                 triangle is needed)"
            ),
        });
    }
    match resolved.to_str() {
        Some(s) => {
            *file = s.to_owned();
            Ok(())
        }
        None => Err(Invalid {
            path: field,
            message: format!("mesh path `{}` is not valid UTF-8", resolved.display()),
        }),
    }
}

fn resolve_meshes(scene: &mut Scene, dir: &Path) -> Result<(), Invalid> {
    for (i, block) in scene.fluid_blocks.iter_mut().enumerate() {
        let path = locate::field(&locate::index("fluid_blocks", i), "shape");
        resolve_mesh(&mut block.shape, &path, dir)?;
    }
    for (i, body) in scene.bodies.iter_mut().enumerate() {
        let path = locate::field(&locate::index("bodies", i), "shape");
        resolve_mesh(&mut body.shape, &path, dir)?;
    }
    for (i, boundary) in scene.boundaries.iter_mut().enumerate() {
        if let BoundaryShape::Solid { shape } = &mut boundary.shape {
            let path = locate::field(&locate::index("boundaries", i), "shape.shape");
            resolve_mesh(shape, &path, dir)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
