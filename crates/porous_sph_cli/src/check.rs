//! `porous-sph check SCENE`: validate, count particles, estimate memory, first Δt.

use anyhow::Result;
use porous_sph_io::scene::Scene;
use porous_sph_io::spawn::{available_memory, build_scene};
use std::fmt::Write as _;
use std::path::Path;

/// The summary `check` prints for a valid scene.
///
/// # Errors
/// A mesh that cannot be read, or a scene larger than the machine's memory.
pub fn check_summary(scene: &Scene, dir: &Path) -> Result<String> {
    if let Some(avail) = available_memory() {
        porous_sph_io::spawn::precheck_memory(scene, avail)?;
    }
    let build = build_scene(scene, dir)?;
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
    if let Some(avail) = available_memory() {
        build.check_memory(scene.duration, avail)?;
    }
    Ok(s)
}
