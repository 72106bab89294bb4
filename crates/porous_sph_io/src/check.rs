//! Checking a scene without running it: load, validate, estimate, build within a budget.
//!
//! [`check_source`] is what `porous-sph check` does and what the fuzz harness
//! ([`crate::fuzz`]) drives: every rejection is a located [`SceneError`], and nothing is
//! sampled before checked arithmetic says it fits the [`Budget`].

use std::path::Path;

use crate::scene::{self, Scene, SceneError};
use crate::spawn::{self, SceneBuild, MAX_MESH_WORK, MAX_SAMPLED_LATTICE_POINTS};

/// What a check may spend before it refuses the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// Memory the scene's particles may take, in bytes (estimate, before and after sampling).
    pub bytes: u64,
    /// Lattice points all shapes may walk while sampled.
    pub lattice_points: f64,
    /// Mesh inside tests sampling may make (lattice points × triangles).
    pub mesh_work: f64,
}

impl Budget {
    /// The machine's available memory (`MemAvailable`, or unlimited where unknown) and the
    /// default work limits: what `check` and `run` use.
    pub fn machine() -> Self {
        Self {
            bytes: spawn::available_memory().unwrap_or(u64::MAX),
            lattice_points: MAX_SAMPLED_LATTICE_POINTS,
            mesh_work: MAX_MESH_WORK,
        }
    }
}

/// A scene that passed every check, built.
#[derive(Debug, Clone)]
pub struct Checked {
    /// The validated scene (mesh paths resolved).
    pub scene: Scene,
    /// Its particles and solver configuration.
    pub build: SceneBuild,
    /// Warnings: valid, but probably not what was meant.
    pub warnings: Vec<String>,
}

/// Loads and checks a scene file (see [`check_source`]).
///
/// # Errors
/// The first problem, located.
pub fn check_file(path: &Path, budget: Budget) -> Result<Checked, SceneError> {
    let scene = scene::load_scene(path)?;
    let dir = path.parent().unwrap_or_else(|| Path::new(""));
    check_scene(scene, dir, budget)
}

/// Parses, validates, estimates and builds a scene from text (`file` names it in errors,
/// `dir` resolves mesh paths): the work and memory estimates run before anything is sampled,
/// and the sampled counts are checked against `budget` again after.
///
/// # Errors
/// The first problem, located at file:line:column with its field.
pub fn check_source(
    source: &str,
    file: &Path,
    dir: &Path,
    budget: Budget,
) -> Result<Checked, SceneError> {
    let scene = scene::parse_scene_in(source, file, dir)?;
    check_scene(scene, dir, budget)
}

fn check_scene(scene: Scene, dir: &Path, budget: Budget) -> Result<Checked, SceneError> {
    let located = |e: spawn::SpawnError| e.scene_error().clone();
    spawn::check_work_within(&scene, dir, budget.lattice_points, budget.mesh_work)
        .map_err(located)?;
    spawn::precheck_memory_in(&scene, dir, budget.bytes).map_err(located)?;
    let build = spawn::build_scene(&scene, dir).map_err(located)?;
    build
        .check_memory(scene.duration, budget.bytes)
        .map_err(located)?;
    let warnings = warnings(&scene);
    Ok(Checked {
        scene,
        build,
        warnings,
    })
}

/// Warnings about a valid scene: a scene that can create particles (emitters, porous bodies,
/// which emit the liquid they hold) but has no `domain` to remove what leaves.
pub fn warnings(scene: &Scene) -> Vec<String> {
    let mut out = Vec::new();
    if scene.domain.is_none() && !(scene.emitters.is_empty() && scene.bodies.is_empty()) {
        let count =
            |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
        let emitters = count(scene.emitters.len(), "emitter", "emitters");
        let bodies = count(scene.bodies.len(), "porous body", "porous bodies");
        let what = match (scene.emitters.len(), scene.bodies.len()) {
            (0, 1) => format!("{bodies}, which emits the liquid it holds"),
            (0, _) => format!("{bodies}, which emit the liquid they hold"),
            (_, 0) => emitters,
            _ => format!("{emitters} and {bodies}"),
        };
        out.push(format!(
            "warning: {}: the scene creates particles ({what}) but has no `domain`: particles \
             that leave are simulated forever; add `domain: (min: ..., max: ...)` to remove \
             them",
            scene.origin.file().display()
        ));
    }
    out
}
