//! `porous-sph run`: simulate a scene and write the output contract (docs/design.md §5).

use crate::gather::fill_solver_fields;
use crate::render::{PictureOptions, Renderer, RENDERS_DIR};
use crate::surfaces::{SurfaceOutput, SURFACES_DIR};
use anyhow::{anyhow, bail, Context, Result};
use bevy_ecs::world::World;
use indicatif::{ProgressBar, ProgressStyle};
use porous_sph_ecs::components::Body;
use porous_sph_ecs::{advance, install};
use porous_sph_io::output::{
    frame_file_name, framing_bounds, render_preview, write_bytes_atomically, write_ply, write_png,
    write_pvd, write_vtk, write_vtu, FrameMetrics, MetricsWriter, Only, PreviewColor,
    PreviewSettings, RunEnd, RunStatus, FRAMES_DIR, METRICS_FILE, PREVIEWS_DIR, TMP_SUFFIX,
};
use porous_sph_io::scene::{
    self, parse_scene, ColorBy, ExportFormat, MeshFormat, ParticleFilter, Scene,
};
use porous_sph_io::snapshot::{frame_metrics, particle_frame};
use porous_sph_io::spawn::{available_memory, build_scene, SceneBuild};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

/// Particle file format chosen on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportChoice {
    /// Binary PLY.
    Ply,
    /// Legacy binary VTK.
    Vtk,
    /// VTK XML unstructured grid with a `particles.pvd` time series (ParaView, meshio).
    Vtu,
    /// No particle files.
    None,
}

/// Which particles the particle files hold (`--only`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OnlyChoice {
    /// Every particle.
    All,
    /// Free liquid only.
    Fluid,
    /// Body particles only (not the walls, not the fluid).
    Bodies,
}

/// Surface mesh file format chosen on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MeshChoice {
    /// Binary PLY with normals and sRGB vertex colours.
    Ply,
    /// Wavefront OBJ, Z up, with vertex colours.
    Obj,
    /// Both.
    Both,
}

/// Name of the ParaView time series of the `.vtu` particle frames.
pub const PVD_FILE: &str = "particles.pvd";

/// Options of `run`.
///
/// Build it with struct update syntax from [`RunOptions::default`] so that new options do not
/// break callers: `RunOptions { scene: Some(path), frames: Some(2), ..RunOptions::default() }`.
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
    /// Particle filter override (`--only`).
    pub only: Option<OnlyChoice>,
    /// Write surface meshes (`--surface`), in addition to the scene's `output.surface`.
    pub surface: bool,
    /// Surface mesh format override.
    pub mesh_format: Option<MeshChoice>,
    /// Write rendered pictures (`--render`), in addition to the scene's `output.render`.
    pub render: bool,
    /// Camera, section and size of the rendered pictures (defaults from the scene).
    pub picture: PictureOptions,
    /// No progress output (neither the bar nor the plain lines).
    pub quiet: bool,
    /// Replace another run's output in `out` (its `frames/`, `previews/` and `metrics.jsonl`);
    /// without it such a folder is refused.
    pub overwrite: bool,
    /// Stop request, checked after each frame is written: once it is true the run writes the
    /// closing metrics line and returns an [`Interrupted`] error. The binary sets it from
    /// SIGINT and SIGTERM; `None` never stops.
    pub stop: Option<Arc<AtomicBool>>,
}

impl Default for RunOptions {
    /// The embedded default scene into `out/`, the scene's frames and format, all cores, with
    /// progress, no overwrite, no stop flag.
    fn default() -> Self {
        Self {
            scene: None,
            out: PathBuf::from("out"),
            frames: None,
            threads: None,
            export: None,
            only: None,
            surface: false,
            mesh_format: None,
            render: false,
            picture: PictureOptions::default(),
            quiet: false,
            overwrite: false,
            stop: None,
        }
    }
}

/// The error of a run stopped by [`RunOptions::stop`] (SIGINT or SIGTERM in the binary): the
/// frame in progress was finished and written, then the closing metrics line.
#[derive(Debug, Clone, PartialEq)]
pub struct Interrupted {
    /// Last frame written.
    pub last_frame: u64,
    /// Its simulated time in s.
    pub time: f64,
    /// The output folder.
    pub out: PathBuf,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "interrupted after frame {} (t = {:.3} s): frames 0..={} and a closing \"interrupted\" line in {} are in {}",
            self.last_frame,
            self.time,
            self.last_frame,
            METRICS_FILE,
            self.out.display()
        )
    }
}

impl std::error::Error for Interrupted {}

/// Name of the run manifest inside the output folder.
pub const MANIFEST_FILE: &str = "manifest.json";
/// Name of the copy of the scene inside the output folder.
pub const SCENE_COPY_FILE: &str = "scene.ron";
/// Shortest time between two plain progress lines when stderr is not a terminal.
pub const PLAIN_PROGRESS_INTERVAL: Duration = Duration::from_secs(5);

/// `manifest.json`: how an output folder was made.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    /// Version of porous-sph that wrote the folder.
    pub version: String,
    /// The command line (`std::env::args`, the program first).
    pub command_line: Vec<String>,
    /// Working directory of the run (relative paths in the command line are relative to it).
    pub working_directory: String,
    /// The scene file as given, or the name of the embedded default scene.
    pub scene: String,
    /// The scene's `name`.
    pub scene_name: String,
    /// Byte copy of the scene file inside the folder ([`SCENE_COPY_FILE`]).
    pub scene_copy: String,
    /// Particle spacing in m.
    pub spacing: f64,
    /// Worker threads the run used.
    pub threads: usize,
    /// Frames requested after frame 0.
    pub frames: u64,
    /// Output frames per simulated second.
    pub frame_rate: f64,
    /// Particle file format: `ply`, `vtk` or `none`.
    pub export: String,
    /// Whether PNG previews are written.
    pub preview: bool,
    /// Which particles the particle files hold: `all`, `fluid` or `bodies`.
    #[serde(default)]
    pub only: String,
    /// Whether surface meshes are written (`surfaces/`).
    #[serde(default)]
    pub surface: bool,
    /// Whether rendered pictures are written (`renders/`).
    #[serde(default)]
    pub render: bool,
    /// The bodies of the world (walls and porous bodies) by index, for `porous-sph render`.
    #[serde(default)]
    pub bodies: Vec<BodyEntry>,
    /// Start of the run in seconds since the Unix epoch.
    pub started_unix_s: u64,
}

/// A body of the world in the manifest.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BodyEntry {
    /// Body index (the `body` column of the particle files).
    pub index: u32,
    /// Body name (the scene's body or boundary name).
    pub name: String,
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
///
/// # Errors
/// A body the world refuses ([`SceneBuild::spawn_into`]).
pub fn world_for(build: &SceneBuild) -> Result<World> {
    let mut world = World::new();
    install(&mut world);
    build.spawn_into(&mut world)?;
    Ok(world)
}

/// The fixed camera box of a scene's previews: the box spanned by its boundary particles and
/// its `domain` (if any), or, with neither, by the initial fluid, porous bodies and emitter
/// nozzles; with the margin of [`framing_bounds`]. It does not follow the particles, so one
/// stray far away never shrinks the scene (particles outside are clipped); moving boundaries
/// are framed where they start. `None` for a scene with nothing to frame.
pub fn preview_bounds(scene: &Scene, build: &SceneBuild) -> Option<([f32; 3], [f32; 3])> {
    let to_f32 = |a: [f64; 3]| a.map(|c| c as f32);
    let domain = scene
        .domain
        .iter()
        .flat_map(|d| [to_f32(d.min), to_f32(d.max)]);
    let walls = build
        .boundaries
        .iter()
        .flat_map(|(_, points, _, _)| points.iter().map(|p| p.to_array()));
    if scene.domain.is_some() || build.boundaries.iter().any(|(_, p, _, _)| !p.is_empty()) {
        return framing_bounds(walls.chain(domain));
    }
    let fluid = build
        .fluid
        .iter()
        .flat_map(|(points, _)| points.iter().map(|p| p.to_array()));
    let bodies = build
        .porous
        .iter()
        .flat_map(|b| b.points.iter().map(|p| p.to_array()));
    let nozzles = build.emitters.iter().map(|e| e.position.to_array());
    framing_bounds(fluid.chain(bodies).chain(nozzles))
}

/// The folders of per-frame files a run writes.
const OUTPUT_DIRS: [&str; 4] = [FRAMES_DIR, PREVIEWS_DIR, SURFACES_DIR, RENDERS_DIR];

/// Extensions of the per-frame files a run writes.
const FRAME_EXTENSIONS: [&str; 5] = ["ply", "vtk", "vtu", "png", "obj"];

/// What a previous run leaves in an output folder: `frames/`, `previews/`, `surfaces/`,
/// `metrics.jsonl`.
fn previous_run_output(out: &Path) -> Vec<PathBuf> {
    let dirs = OUTPUT_DIRS
        .into_iter()
        .map(|d| out.join(d))
        .filter(|p| p.is_dir());
    let metrics = Some(out.join(METRICS_FILE)).filter(|p| p.symlink_metadata().is_ok());
    dirs.chain(metrics).collect()
}

/// Whether `name` is a file a run writes into `frames/`, `previews/` or `surfaces/` (a
/// sequence file `STEM_NNNNN.EXT`, at least five digits, or its temporary file).
fn is_frame_file(name: &str) -> bool {
    let name = name.strip_suffix(TMP_SUFFIX).unwrap_or(name);
    let Some((stem, ext)) = name.rsplit_once('.') else {
        return false;
    };
    let Some((prefix, digits)) = stem.rsplit_once('_') else {
        return false;
    };
    FRAME_EXTENSIONS.contains(&ext)
        && !prefix.is_empty()
        && digits.len() >= 5
        && digits.bytes().all(|b| b.is_ascii_digit())
}

/// Removes what a previous run wrote (`--overwrite`): the frame files (and leftover temporary
/// files) in `frames/` and `previews/`, those folders when that empties them, `metrics.jsonl`,
/// and the temporary files of the manifest and scene copy. Other files are left alone.
fn clear_previous_run(out: &Path) -> Result<()> {
    for dir in OUTPUT_DIRS.map(|d| out.join(d)) {
        if !dir.is_dir() {
            continue;
        }
        let entries =
            std::fs::read_dir(&dir).with_context(|| format!("listing {}", dir.display()))?;
        for entry in entries {
            let entry = entry.with_context(|| format!("listing {}", dir.display()))?;
            let path = entry.path();
            let ours = entry.file_name().to_str().is_some_and(is_frame_file)
                && entry.file_type().is_ok_and(|t| t.is_file());
            if ours {
                std::fs::remove_file(&path)
                    .with_context(|| format!("removing the old frame {}", path.display()))?;
            }
        }
        // Fails, and is left, when it still holds files that are not ours.
        let _ = std::fs::remove_dir(&dir);
    }
    let pvd = out.join(PVD_FILE);
    if pvd.is_file() {
        std::fs::remove_file(&pvd)
            .with_context(|| format!("removing the old {}", pvd.display()))?;
    }
    let files = [METRICS_FILE, MANIFEST_FILE, SCENE_COPY_FILE, PVD_FILE];
    for path in files.iter().map(|f| out.join(format!("{f}{TMP_SUFFIX}"))) {
        if path.is_file() {
            std::fs::remove_file(&path)
                .with_context(|| format!("removing the leftover {}", path.display()))?;
        }
    }
    let metrics = out.join(METRICS_FILE);
    if metrics.symlink_metadata().is_ok() {
        std::fs::remove_file(&metrics)
            .with_context(|| format!("removing the old {}", metrics.display()))?;
    }
    Ok(())
}

/// Refuses an output folder that is not a folder, or that holds another run's output without
/// [`RunOptions::overwrite`]. Runs before the scene is loaded, so a refusal is immediate.
fn check_out(opts: &RunOptions) -> Result<()> {
    let out = &opts.out;
    if out.exists() && !out.is_dir() {
        bail!(
            "the output folder {} is not a folder; choose another --out",
            out.display()
        );
    }
    let previous = previous_run_output(out);
    if !previous.is_empty() && !opts.overwrite {
        let names: Vec<String> = previous
            .iter()
            .filter_map(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .collect();
        bail!(
            "the output folder {} holds another run's output ({}); pass --overwrite to \
             replace it (removes those) or choose another --out",
            out.display(),
            names.join(", ")
        );
    }
    Ok(())
}

/// With [`RunOptions::overwrite`], clears another run's output (after the scene has loaded,
/// so a broken scene leaves the old output alone); creates the folder and its subfolders.
fn prepare_out(
    opts: &RunOptions,
    frames_dir: bool,
    previews_dir: bool,
    surfaces_dir: bool,
    renders_dir: bool,
) -> Result<()> {
    let out = &opts.out;
    check_out(opts)?;
    if opts.overwrite && !previous_run_output(out).is_empty() {
        clear_previous_run(out)?;
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("creating the output folder {}", out.display()))?;
    for (wanted, name) in [
        (frames_dir, FRAMES_DIR),
        (previews_dir, PREVIEWS_DIR),
        (surfaces_dir, SURFACES_DIR),
        (renders_dir, RENDERS_DIR),
    ] {
        let dir = out.join(name);
        if wanted {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("creating the {name} folder {}", dir.display()))?;
        }
    }
    Ok(())
}

/// Writes `manifest.json` and the byte copy `scene.ron` of the scene into `opts.out`.
fn write_manifest(opts: &RunOptions, manifest: &Manifest) -> Result<()> {
    let source: Vec<u8> = match &opts.scene {
        Some(p) => std::fs::read(p).with_context(|| {
            format!(
                "reading the scene {} to copy it into the output",
                p.display()
            )
        })?,
        None => crate::DEFAULT_SCENE.as_bytes().to_vec(),
    };
    write_bytes_atomically(&opts.out.join(SCENE_COPY_FILE), &source)?;
    let mut json = serde_json::to_vec_pretty(manifest).context("encoding the manifest")?;
    json.push(b'\n');
    write_bytes_atomically(&opts.out.join(MANIFEST_FILE), &json)?;
    Ok(())
}

/// Runs the scene and writes into `opts.out`: `manifest.json`, `scene.ron`, `metrics.jsonl`
/// (one line per frame and a closing line), particle frames and previews (each through a
/// temporary name and a rename). Returns a one-line summary.
///
/// An `out` that holds another run's `frames/`, `previews/` or `metrics.jsonl` is refused
/// unless [`RunOptions::overwrite`].
///
/// # Errors
/// Invalid scene; an output folder holding another run's output; unwritable output (the
/// message names the path and what was being done); a non-finite value during the run (the
/// message names the stage and the particle; frames written so far are kept); a stop request
/// ([`Interrupted`], after the frame in progress and the closing metrics line are written).
pub fn run(opts: &RunOptions) -> Result<String> {
    check_out(opts)?;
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
    pool.install(|| simulate(&scene, &dir, &build, opts))
}

/// How the run reports progress on stderr.
enum Progress {
    /// An indicatif bar (stderr is a terminal).
    Bar(ProgressBar),
    /// Plain lines at most every [`PLAIN_PROGRESS_INTERVAL`] (stderr is a pipe or a file).
    Lines {
        /// When the last line was printed.
        last: Option<Instant>,
    },
    /// Nothing (`quiet`).
    Off,
}

/// `1h 02m 03s`, `2m 05s` or `7 s`.
fn format_duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, (s / 60) % 60, s % 60) {
        (0, 0, sec) => format!("{sec} s"),
        (0, m, sec) => format!("{m}m {sec:02}s"),
        (h, m, sec) => format!("{h}h {m:02}m {sec:02}s"),
    }
}

impl Progress {
    fn new(quiet: bool, frames: u64) -> Self {
        if quiet {
            return Progress::Off;
        }
        if !std::io::stderr().is_terminal() {
            return Progress::Lines { last: None };
        }
        let b = ProgressBar::new(frames);
        b.set_style(
            ProgressStyle::with_template(
                "{bar:40} {pos}/{len} frames  {elapsed} / eta {eta}  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Progress::Bar(b)
    }

    /// Reports frame `m.frame` of `frames`, `elapsed` s after the start.
    fn frame(&mut self, m: &FrameMetrics, frames: u64, elapsed: f64) {
        match self {
            Progress::Bar(b) => {
                b.set_position(m.frame);
                b.set_message(format!("t = {:.3} s, {} substeps", m.time, m.substeps));
            }
            Progress::Lines { last } => {
                let due = last.is_none_or(|t| t.elapsed() >= PLAIN_PROGRESS_INTERVAL);
                if !(due || m.frame == frames) {
                    return;
                }
                *last = Some(Instant::now());
                let eta = if m.frame == 0 {
                    "-".to_owned()
                } else {
                    format_duration(elapsed / m.frame as f64 * (frames - m.frame) as f64)
                };
                eprintln!(
                    "frame {}/{frames}  t = {:.3} s  {} substeps  {} elapsed  ETA {eta}",
                    m.frame,
                    m.time,
                    m.substeps,
                    format_duration(elapsed)
                );
            }
            Progress::Off => {}
        }
    }

    fn finish(&self, completed: bool) {
        if let Progress::Bar(b) = self {
            if completed {
                b.finish();
            } else {
                b.abandon();
            }
        }
    }
}

/// How the frame loop ended without an error.
enum Ending {
    Completed,
    Interrupted,
}

/// `(index, name)` of every body in the world.
fn body_names(world: &mut World) -> Vec<(u32, String)> {
    let mut q = world.query::<&Body>();
    let mut names: Vec<(u32, String)> =
        q.iter(world).map(|b| (b.index(), b.name.clone())).collect();
    names.sort();
    names
}

fn simulate(
    scene: &Scene,
    scene_dir: &Path,
    build: &SceneBuild,
    opts: &RunOptions,
) -> Result<String> {
    let frames = opts
        .frames
        .unwrap_or((scene.duration * scene.frame_rate).round() as u64);
    let export = match opts.export {
        Some(ExportChoice::Ply) => ExportFormat::Ply,
        Some(ExportChoice::Vtk) => ExportFormat::Vtk,
        Some(ExportChoice::Vtu) => ExportFormat::Vtu,
        Some(ExportChoice::None) => ExportFormat::None,
        None => scene.output.export,
    };
    let only = match opts.only {
        Some(OnlyChoice::All) => Only::All,
        Some(OnlyChoice::Fluid) => Only::Fluid,
        Some(OnlyChoice::Bodies) => Only::Bodies,
        None => match scene.output.only {
            ParticleFilter::All => Only::All,
            ParticleFilter::Fluid => Only::Fluid,
            ParticleFilter::Bodies => Only::Bodies,
        },
    };
    let mesh_format = match opts.mesh_format {
        Some(MeshChoice::Ply) => MeshFormat::Ply,
        Some(MeshChoice::Obj) => MeshFormat::Obj,
        Some(MeshChoice::Both) => MeshFormat::Both,
        None => scene.output.mesh_format,
    };
    let render = opts.render || scene.output.render;
    let surface = opts.surface || scene.output.surface || render;
    let started_unix_s = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    prepare_out(
        opts,
        export != ExportFormat::None,
        scene.output.preview,
        surface,
        render,
    )?;
    let mut world = world_for(build)?;
    let manifest = Manifest {
        version: env!("CARGO_PKG_VERSION").to_owned(),
        command_line: std::env::args().collect(),
        working_directory: std::env::current_dir()
            .map(|d| d.display().to_string())
            .unwrap_or_default(),
        scene: opts.scene.as_ref().map_or_else(
            || crate::DEFAULT_SCENE_NAME.to_owned(),
            |p| p.display().to_string(),
        ),
        scene_name: scene.name.clone(),
        scene_copy: SCENE_COPY_FILE.to_owned(),
        spacing: scene.spacing,
        threads: rayon::current_num_threads(),
        frames,
        frame_rate: scene.frame_rate,
        export: match export {
            ExportFormat::Ply => "ply",
            ExportFormat::Vtk => "vtk",
            ExportFormat::Vtu => "vtu",
            ExportFormat::None => "none",
        }
        .to_owned(),
        preview: scene.output.preview,
        only: match only {
            Only::All => "all",
            Only::Fluid => "fluid",
            Only::Bodies => "bodies",
        }
        .to_owned(),
        surface,
        render,
        bodies: body_names(&mut world)
            .into_iter()
            .map(|(index, name)| BodyEntry { index, name })
            .collect(),
        started_unix_s,
    };
    write_manifest(opts, &manifest)?;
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
    let mut preview = PreviewSettings {
        color_by: color,
        spacing: Some(build.config.spacing),
        bounds: preview_bounds(scene, build),
        camera: opts
            .picture
            .camera
            .or_else(|| crate::render::scene_camera(scene)),
        section: opts
            .picture
            .section
            .or_else(|| crate::render::scene_section(scene)),
        legend: true,
        ..Default::default()
    };
    let mut progress = Progress::new(opts.quiet, frames);
    let start = Instant::now();
    let frame_dt = 1.0 / scene.frame_rate;
    let every = scene.output.every.max(1) as u64;
    let stop_requested = || opts.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst));
    let mut baseline = None;
    let mut last: Option<FrameMetrics> = None;
    let mut pvd_entries: Vec<(f64, String)> = Vec::new();
    let mut surfaces: Option<(SurfaceOutput, Option<Renderer>)> = None;
    let mut frame_loop = || -> Result<Ending> {
        for frame in 0..=frames {
            if frame > 0 {
                advance(&mut world, frame_dt).map_err(|e| {
                    anyhow!(
                        "simulation stopped at frame {frame}: {e}; frames 0..{} are in {}",
                        frame - 1,
                        opts.out.display()
                    )
                })?;
            }
            let (m, b) = frame_metrics(
                &mut world,
                frame,
                start.elapsed().as_secs_f64(),
                baseline.as_ref(),
            );
            baseline = Some(b);
            if frame % every == 0
                && (export != ExportFormat::None || scene.output.preview || surface)
            {
                let mut pf = particle_frame(&mut world, porosity_of);
                fill_solver_fields(&mut world, &mut pf);
                let frame_path =
                    |dir: &str, ext: &str| opts.out.join(dir).join(frame_file_name(frame, ext));
                let filtered;
                let files = if only == Only::All {
                    &pf
                } else {
                    filtered = pf.filtered(only);
                    &filtered
                };
                match export {
                    ExportFormat::Ply => write_ply(&frame_path(FRAMES_DIR, "ply"), &files.view())?,
                    ExportFormat::Vtk => write_vtk(&frame_path(FRAMES_DIR, "vtk"), &files.view())?,
                    ExportFormat::Vtu => {
                        write_vtu(&frame_path(FRAMES_DIR, "vtu"), &files.view())?;
                        pvd_entries.push((
                            m.time,
                            format!("{FRAMES_DIR}/{}", frame_file_name(frame, "vtu")),
                        ));
                        write_pvd(&opts.out.join(PVD_FILE), &pvd_entries)?;
                    }
                    ExportFormat::None => {}
                }
                if surface {
                    if surfaces.is_none() {
                        let names = body_names(&mut world);
                        let output = SurfaceOutput::new(
                            scene,
                            scene_dir,
                            &pf,
                            &names,
                            &opts.out,
                            mesh_format,
                        )?;
                        let renderer = if render {
                            Some(Renderer::new(scene, scene_dir, &pf, &opts.picture)?)
                        } else {
                            None
                        };
                        surfaces = Some((output, renderer));
                    }
                    if let Some((s, renderer)) = &surfaces {
                        let meshes = s
                            .compute(&pf)
                            .with_context(|| format!("surfaces of frame {frame}"))?;
                        s.write(frame, &meshes)?;
                        if let Some(r) = renderer {
                            r.write(&opts.out, frame, &pf, &meshes, m.time)?;
                        }
                    }
                }
                if scene.output.preview {
                    preview.label = Some(format!("t = {:.3} s", m.time));
                    let img = render_preview(&pf.view(), &preview);
                    write_png(&frame_path(PREVIEWS_DIR, "png"), &img)?;
                }
            }
            // The metrics line last: a frame whose line is written has all its files.
            metrics.write(&m)?;
            progress.frame(&m, frames, start.elapsed().as_secs_f64());
            last = Some(m);
            if frame < frames && stop_requested() {
                return Ok(Ending::Interrupted);
            }
        }
        Ok(Ending::Completed)
    };
    let ending = frame_loop();
    progress.finish(matches!(ending, Ok(Ending::Completed)));
    let (status, message) = match &ending {
        Ok(Ending::Completed) => (RunStatus::Completed, String::new()),
        Ok(Ending::Interrupted) => (
            RunStatus::Interrupted,
            "stop requested (SIGINT or SIGTERM)".to_owned(),
        ),
        Err(e) => (RunStatus::Failed, format!("{e:#}")),
    };
    let last_frame = last.as_ref().map(|m| m.frame);
    let m = last.unwrap_or_default();
    let closing = metrics.finish(&RunEnd {
        end: status,
        last_frame,
        time: m.time,
        substeps: m.substeps,
        wall_s: start.elapsed().as_secs_f64(),
        message,
    });
    match ending {
        Err(e) => return Err(e),
        Ok(Ending::Interrupted) => {
            closing?;
            return Err(anyhow::Error::new(Interrupted {
                last_frame: m.frame,
                time: m.time,
                out: opts.out.clone(),
            }));
        }
        Ok(Ending::Completed) => closing?,
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_frame_files_and_their_temporaries_are_ours() {
        for name in [
            "frame_00000.ply",
            "frame_00012.vtk",
            "frame_123456.png",
            "frame_00003.ply.tmp",
            "frame_00004.vtu",
            "fluid_00002.obj",
            "body_sponge_00010.ply.tmp",
        ] {
            assert!(is_frame_file(name), "{name}");
        }
        for name in [
            "README",
            "frame_notes.txt",
            "my.ply",
            "frame_00001.ply.bak",
            "_00001.ply",
            "fluid_0001.ply",
            "scene_00001.ron",
        ] {
            assert!(!is_frame_file(name), "{name}");
        }
    }

    #[test]
    fn durations_read_as_seconds_minutes_and_hours() {
        assert_eq!(format_duration(7.4), "7 s");
        assert_eq!(format_duration(125.0), "2m 05s");
        assert_eq!(format_duration(3723.0), "1h 02m 03s");
        assert_eq!(format_duration(-1.0), "0 s");
    }
}
