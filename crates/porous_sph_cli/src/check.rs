//! `porous-sph check SCENE`: validate, count particles, estimate memory, first Δt; or the
//! first problem, located at file:line:column with its field.

use anyhow::Result;
use porous_sph_io::check::{self, Budget, Checked};
use porous_sph_io::scene::Scene;
use porous_sph_io::spawn::{self, available_memory, build_scene};
use std::fmt::Write as _;
use std::path::Path;

/// Checks the scene file at `path` against the machine's memory and prints the summary.
///
/// # Errors
/// The first problem of the scene, located (`FILE:LINE:COLUMN: FIELD: MESSAGE`).
pub fn check_path(path: &Path) -> Result<String> {
    let checked = check::check_file(path, Budget::machine())?;
    summary(&checked)
}

/// The summary `check` prints for a valid, already loaded scene (mesh paths relative to
/// `dir`).
///
/// # Errors
/// A mesh that cannot be read, absurd work, or a scene larger than the machine's memory
/// (located in the scene file).
pub fn check_summary(scene: &Scene, dir: &Path) -> Result<String> {
    if let Some(avail) = available_memory() {
        spawn::precheck_memory_in(scene, dir, avail)?;
    }
    let build = build_scene(scene, dir)?;
    if let Some(avail) = available_memory() {
        build.check_memory(scene.duration, avail)?;
    }
    summary(&Checked {
        scene: scene.clone(),
        build,
        warnings: check::warnings(scene),
    })
}

fn summary(checked: &Checked) -> Result<String> {
    let (scene, build) = (&checked.scene, &checked.build);
    let c = build.counts();
    let mem = build.memory_estimate(scene.duration);
    let mut s = String::new();
    writeln!(s, "scene `{}`: valid", scene.name)?;
    writeln!(
        s,
        "particles: fluid {}, boundary {}, porous {} (total {})",
        c.fluid,
        c.boundary,
        c.porous,
        c.total()
    )?;
    let removed: u64 = build.removed_fluid.iter().sum();
    if removed > 0 {
        let per_block: Vec<String> = build
            .removed_fluid
            .iter()
            .enumerate()
            .filter(|(_, n)| **n > 0)
            .map(|(k, n)| format!("fluid_blocks[{k}]: {n}"))
            .collect();
        writeln!(
            s,
            "fluid removed at spawn: {removed} samples inside walls, solids or porous bodies \
             ({})",
            per_block.join(", ")
        )?;
    }
    writeln!(
        s,
        "emitters: {}, sinks: {}",
        build.emitters.len(),
        build.sinks.len()
    )?;
    writeln!(
        s,
        "kernel {:?}, h/dx = {}, h = {:.4e} m, sound speed {:.2} m/s",
        build.config.kernel.kind,
        build.config.smoothing_ratio,
        build.config.nominal_h(),
        build.config.fluid.sound_speed
    )?;
    writeln!(
        s,
        "memory estimate: {:.1} MiB",
        mem as f64 / (1u64 << 20) as f64
    )?;
    writeln!(s, "first dt: {:.3e} s", build.first_dt())?;
    for w in &checked.warnings {
        writeln!(s, "{w}")?;
    }
    Ok(s)
}
