//! `porous-sph run`: simulate a scene and write the output contract (DESIGN §5).

use anyhow::{anyhow, Context, Result};
use bevy_ecs::world::World;
use indicatif::{ProgressBar, ProgressStyle};
use porous_sph_ecs::{advance, install};
use porous_sph_io::output::{
    frame_file_name, render_preview, write_ply, write_png, write_vtk, MetricsWriter, PreviewColor,
    PreviewSettings, FRAMES_DIR, METRICS_FILE, PREVIEWS_DIR,
};
use porous_sph_io::scene::{self, parse_scene, ColorBy, ExportFormat, Scene};
use porous_sph_io::snapshot::{frame_metrics, particle_frame};
use porous_sph_io::spawn::{available_memory, build_scene, SceneBuild};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Particle file format chosen on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportChoice {
    /// Binary PLY.
    Ply,
    /// Legacy binary VTK.
    Vtk,
    /// No particle files.
    None,
}

/// Options of `run`.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Scene file, or the embedded default scene.
    pub scene: Option<PathBuf>,
    /// Output folder.
    pub out: PathBuf,
    /// Frames to simulate (default from the scene).
    pub frames: Option<u64>,
    /// Worker threads.
    pub threads: Option<usize>,
    /// Particle format override.
    pub export: Option<ExportChoice>,
    /// No progress bar.
    pub quiet: bool,
}

/// Loads the scene of the options (file or embedded default) and its directory.
///
/// # Errors
/// Unreadable or invalid scene (file, line, column and field in the message).
pub fn load(opts: &RunOptions) -> Result<(Scene, PathBuf)> {
    match &opts.scene {
        Some(p) => {
            let s = scene::load_scene(p)?;
            Ok((s, p.parent().map(PathBuf::from).unwrap_or_default()))
        }
        None => Ok((
            parse_scene(crate::DEFAULT_SCENE, Path::new(crate::DEFAULT_SCENE_NAME))?,
            PathBuf::from("."),
        )),
    }
}

/// A world with the plugin installed and the scene spawned.
pub fn world_for(build: &SceneBuild) -> World {
    let mut world = World::new();
    install(&mut world);
    build.spawn_into(&mut world);
    world
}

/// Runs the scene and writes `metrics.jsonl`, particle frames and previews into `opts.out`.
/// Returns a one-line summary.
///
/// # Errors
/// Invalid scene, unwritable output, or a non-finite value during the run (the message names
/// the stage and the particle; frames written so far are kept).
pub fn run(opts: &RunOptions) -> Result<String> {
    let (scene, dir) = load(opts)?;
    if let Some(avail) = available_memory() {
        porous_sph_io::spawn::precheck_memory(&scene, avail)?;
    }
    let build = build_scene(&scene, &dir)?;
    if let Some(avail) = available_memory() {
        build.check_memory(scene.duration, avail)?;
    }
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = opts.threads {
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("building the thread pool")?;
    pool.install(|| simulate(&scene, &build, opts))
}

fn simulate(scene: &Scene, build: &SceneBuild, opts: &RunOptions) -> Result<String> {
    let frames = opts
        .frames
        .unwrap_or((scene.duration * scene.frame_rate).round() as u64);
    let export = match opts.export {
        Some(ExportChoice::Ply) => ExportFormat::Ply,
        Some(ExportChoice::Vtk) => ExportFormat::Vtk,
        Some(ExportChoice::None) => ExportFormat::None,
        None => scene.output.export,
    };
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    if export != ExportFormat::None {
        std::fs::create_dir_all(opts.out.join(FRAMES_DIR))?;
    }
    if scene.output.preview {
        std::fs::create_dir_all(opts.out.join(PREVIEWS_DIR))?;
    }
    let mut world = world_for(build);
    let porosity: Vec<f32> = build
        .porous_materials
        .iter()
        .map(|(_, m)| m.porosity as f32)
        .collect();
    let porosity_of = |k: u16| porosity.get(k as usize).copied().unwrap_or(0.0);
    let mut metrics = MetricsWriter::create(&opts.out.join(METRICS_FILE))?;
    let color = match scene.output.color_by {
        ColorBy::Speed => PreviewColor::Speed { max: None },
        ColorBy::Kind => PreviewColor::Kind,
        ColorBy::Saturation => PreviewColor::Saturation,
        ColorBy::Auto if build.porous.is_empty() => PreviewColor::Speed { max: None },
        ColorBy::Auto => PreviewColor::Saturation,
    };
    let preview = PreviewSettings {
        color_by: color,
        spacing: Some(build.config.spacing),
        ..Default::default()
    };
    let bar = if !opts.quiet && std::io::stderr().is_terminal() {
        let b = ProgressBar::new(frames);
        b.set_style(
            ProgressStyle::with_template(
                "{bar:40} {pos}/{len} frames  {elapsed} / eta {eta}  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Some(b)
    } else {
        None
    };
    let start = Instant::now();
    let frame_dt = 1.0 / scene.frame_rate;
    let mut baseline = None;
    let mut last = None;
    for frame in 0..=frames {
        if frame > 0 {
            if let Err(e) = advance(&mut world, frame_dt) {
                if let Some(b) = &bar {
                    b.abandon();
                }
                return Err(anyhow!(
                    "simulation stopped at frame {frame}: {e}; frames 0..{} are in {}",
                    frame - 1,
                    opts.out.display()
                ));
            }
        }
        let (m, b) = frame_metrics(
            &mut world,
            frame,
            start.elapsed().as_secs_f64(),
            baseline.as_ref(),
        );
        metrics.write(&m)?;
        baseline = Some(b);
        let every = scene.output.every.max(1) as u64;
        if frame % every == 0 && (export != ExportFormat::None || scene.output.preview) {
            let pf = particle_frame(&mut world, porosity_of);
            match export {
                ExportFormat::Ply => write_ply(
                    &opts
                        .out
                        .join(FRAMES_DIR)
                        .join(frame_file_name(frame, "ply")),
                    &pf.view(),
                )?,
                ExportFormat::Vtk => write_vtk(
                    &opts
                        .out
                        .join(FRAMES_DIR)
                        .join(frame_file_name(frame, "vtk")),
                    &pf.view(),
                )?,
                ExportFormat::None => {}
            }
            if scene.output.preview {
                let img = render_preview(&pf.view(), &preview);
                write_png(
                    &opts
                        .out
                        .join(PREVIEWS_DIR)
                        .join(frame_file_name(frame, "png")),
                    &img,
                )?;
            }
        }
        if let Some(b) = &bar {
            b.set_position(frame);
            b.set_message(format!("t = {:.3} s, {} substeps", m.time, m.substeps));
        }
        last = Some(m);
    }
    if let Some(b) = &bar {
        b.finish();
    }
    let m = last.unwrap_or_default();
    Ok(format!(
        "{}: {} frames, t = {:.3} s, {} substeps, {:.1} s wall, {} fluid particles, liquid mass change {:.2e}",
        scene.name,
        frames,
        m.time,
        m.substeps,
        start.elapsed().as_secs_f64(),
        m.fluid,
        m.liquid_mass_rel_change
    ))
}
