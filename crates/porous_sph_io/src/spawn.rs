//! Turning a validated [`Scene`] into particles: sampling every shape on the lattice of
//! spacing dx, the solver configuration, and spawning it all into a `World`.

use crate::scene::{self, BoundaryShape, Material, Region, Scene, SceneError, Shape};
use bevy_ecs::prelude::*;
use glam::{Vec3, Vec3A};
use porous_sph_core::elastic::{ElasticMaterial, ElasticModel, GradientCorrection};
use porous_sph_core::fluid::{Eos, FluidParams, IncompressibleSettings, PressureSolver, Shifting};
use porous_sph_core::integrate::TimestepParams;
use porous_sph_core::porous::{DiffusionModel, Permeability, PorousMaterial};
use porous_sph_core::sampling::{self, TriMesh};
use porous_sph_core::{Kernel, KernelKind, Periodicity, Phase};
use porous_sph_ecs::components::{Emitter, Motion, Sink};
use porous_sph_ecs::elastic_stage::ElasticBody;
use porous_sph_ecs::porous_stage::PorousSettings;
use porous_sph_ecs::resources::{NeighborSearch, SphConfig};
use porous_sph_ecs::spawn::{spawn_fluid, BodyBuilder, BodyError};
use std::path::{Path, PathBuf};

/// Ratio of the automatic sound speed to the largest expected speed (weakly compressible
/// limit: density errors ≈ (v/c)² = 1 %).
pub const SOUND_SPEED_FACTOR: f64 = 10.0;

/// Bytes of memory per particle used by the memory estimate: packed arrays (~110 B), ECS
/// components (~90 B), the CSR list at ~60 neighbours (~240 B), porous state (~120 B) and
/// transient buffers; rounded up from the peak RSS measured by `porous-sph report`.
pub const BYTES_PER_PARTICLE: u64 = 800;

/// Longest first Δt floor, in seconds: a scene whose first time step
/// ([`SceneBuild::first_dt`]) is shorter needs more than 10⁷ substeps per simulated second
/// and is refused with the bound that sets it (sound speed, viscosity, gravity, `max_dt`).
pub const MIN_FIRST_DT: f64 = 1e-7;

/// Most lattice points all shapes of a scene may walk while they are sampled (2^32, about
/// 4.3e9: tens of seconds of sampling), whatever they keep.
pub const MAX_SAMPLED_LATTICE_POINTS: f64 = 4_294_967_296.0;

/// Most permeability-region tests of building a scene (porous particles × region segments,
/// 2^32 ≈ 4.3e9: tens of seconds).
pub const MAX_REGION_TESTS: f64 = 4_294_967_296.0;

/// Most inside tests of mesh sampling (lattice points of a mesh's bounds × its triangles,
/// 2^36 ≈ 6.9e10: minutes of sampling).
pub const MAX_MESH_WORK: f64 = 68_719_476_736.0;

/// A fluid sample is removed at spawn when its centre lies within this fraction of a spacing
/// of a wall or porous sample in every axis (Chebyshev distance < 0.5 dx): inside the cube of
/// side dx that the solid sample stands for. A block resting on a floor keeps every particle
/// (its first layer is dx/2 above the floor plane, the wall's top layer dx/2 below: one full
/// spacing apart), while fluid written inside a wall, a solid or a porous body is removed,
/// whatever the offset between the two lattices.
pub const FLUID_CLEARANCE: f32 = 0.5;

/// Errors of turning a scene into particles. Each is located in the scene file (see
/// [`SpawnError::scene_error`]): its display is `FILE:LINE:COLUMN: FIELD: MESSAGE`.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// A mesh file could not be read.
    #[error("{error}")]
    Mesh {
        /// The mesh path.
        path: PathBuf,
        /// What went wrong.
        message: String,
        /// The located error.
        error: Box<SceneError>,
    },
    /// A shape (fluid block, porous body or solid boundary) samples to no particle at the
    /// scene's spacing, or a fluid block lies entirely inside walls or porous bodies.
    #[error("{error}")]
    EmptyShape {
        /// Which shape (`fluid_blocks[0]`, ``body `sponge` ``, `boundaries[2]`).
        what: String,
        /// The scene's spacing (m).
        spacing: f64,
        /// The located error.
        error: Box<SceneError>,
    },
    /// The scene would need more memory than is available.
    #[error("{error}")]
    TooLarge {
        /// Particle count.
        particles: u64,
        /// Estimated need (MiB).
        needed_mib: u64,
        /// Available memory (MiB).
        available_mib: u64,
        /// Path of the object that costs most (`boundaries[0]`).
        largest: String,
        /// The located error.
        error: Box<SceneError>,
    },
    /// The scene's predicted work is absurd: its shapes' lattices are too large to walk, or
    /// its first Δt is below [`MIN_FIRST_DT`].
    #[error("{error}")]
    TooMuchWork {
        /// The located error.
        error: Box<SceneError>,
    },
    /// An elastic body's rest neighbourhoods cannot carry a deformation gradient at the
    /// scene's spacing: a particle with fewer than
    /// [`porous_sph_core::elastic::DEFAULT_MIN_REST_NEIGHBORS`] rest neighbours, or with
    /// coplanar ones (a body one particle thick).
    #[error("{error}")]
    ThinElasticBody {
        /// The located error.
        error: Box<SceneError>,
    },
}

impl SpawnError {
    /// The located error: file, line, column, field and message.
    pub fn scene_error(&self) -> &SceneError {
        match self {
            Self::Mesh { error, .. }
            | Self::EmptyShape { error, .. }
            | Self::TooLarge { error, .. }
            | Self::TooMuchWork { error }
            | Self::ThinElasticBody { error } => error,
        }
    }
}

/// A porous body after sampling.
#[derive(Debug, Clone)]
pub struct PorousBody {
    /// Body name.
    pub name: String,
    /// Index of its material in [`SceneBuild::porous_materials`].
    pub material: u16,
    /// Particle positions.
    pub points: Vec<Vec3A>,
    /// Per-particle permeability tensor (m²) after regions.
    pub permeability: Vec<[[f64; 3]; 3]>,
    /// Initial saturation.
    pub saturation: f64,
    /// Fixed-saturation source.
    pub fixed: bool,
    /// Free-surface height of a fixed source's reservoir (m, along −g).
    pub water_level: Option<f64>,
    /// Scripted motion.
    pub motion: Option<Motion>,
    /// Initial velocity (m/s).
    pub velocity: Vec3,
    /// Initial angular velocity about the centroid (rad/s; elastic bodies).
    pub angular_velocity: Vec3,
    /// Elastic parameters (the skeleton deforms), or `None` for a rigid skeleton.
    pub elastic: Option<ElasticMaterial>,
    /// Deformation-gradient reconstruction of an elastic skeleton.
    pub correction: GradientCorrection,
    /// Per-particle fixed saturation (`fixed_saturation_region`); empty: none.
    pub fixed_where: Vec<bool>,
    /// Per-particle clamp (`clamped_region`); empty: none.
    pub clamped: Vec<bool>,
    /// Surface load: box corners (m), traction (Pa), ramp time (s).
    pub load: Option<(Vec3A, Vec3A, Vec3A, f32)>,
}

/// An impermeable elastic body of a scene.
#[derive(Debug, Clone)]
pub struct ElasticBodyBuild {
    /// Body name.
    pub name: String,
    /// Particle positions.
    pub points: Vec<Vec3A>,
    /// Material.
    pub material: ElasticMaterial,
    /// Deformation-gradient reconstruction.
    pub correction: GradientCorrection,
    /// Initial velocity (m/s).
    pub velocity: Vec3,
    /// Initial angular velocity about the centroid (rad/s).
    pub angular_velocity: Vec3,
    /// Per-particle clamp (`clamped_region`); empty: none.
    pub clamped: Vec<bool>,
    /// Surface load: box corners (m), traction (Pa), ramp time (s).
    pub load: Option<(Vec3A, Vec3A, Vec3A, f32)>,
}

/// The load of a scene body as box corners, traction and ramp time (validated: a box).
fn load_of(b: &scene::Body) -> Option<(Vec3A, Vec3A, Vec3A, f32)> {
    b.load.as_ref().and_then(|l| match l.region {
        Region::Box { min, max } => Some((v3(min), v3(max), v3(l.traction), l.ramp_time as f32)),
        _ => None,
    })
}

/// The flags of `points` inside `region` (empty without a region).
fn flags(region: Option<&Region>, points: &[Vec3A]) -> Vec<bool> {
    region
        .map(|r| points.iter().map(|p| in_region(r, *p)).collect())
        .unwrap_or_default()
}

/// The numeric elastic material of a scene's elastic parameters, with the density `density`
/// (kg/m³) where the parameters do not give one (porous skeletons: `solid_density`).
pub fn core_elastic(e: &scene::Elasticity, density: f64) -> (ElasticMaterial, GradientCorrection) {
    let material = ElasticMaterial {
        youngs_modulus: e.youngs_modulus,
        poisson_ratio: e.poisson_ratio,
        density: e.density.unwrap_or(density),
        damping: e.damping,
        model: match e.model {
            scene::ElasticLaw::Corotated => ElasticModel::Corotated,
            scene::ElasticLaw::NeoHookean => ElasticModel::NeoHookean,
        },
        hourglass: e.hourglass,
        wet_youngs_modulus: e.wet_youngs_modulus,
    };
    let correction = match e.correction {
        scene::Correction::Linear => GradientCorrection::Linear,
        scene::Correction::Quadratic => GradientCorrection::Quadratic,
    };
    (material, correction)
}

/// A wall of a built scene: name, particles, scripted motion, surface friction coefficient
/// (`None`: the scene's contact friction).
pub type WallSpec = (String, Vec<Vec3A>, Option<Motion>, Option<f32>);

/// Everything a scene becomes, before it is spawned.
#[derive(Debug, Clone)]
pub struct SceneBuild {
    /// Solver configuration.
    pub config: SphConfig,
    /// Fluid blocks: positions and velocity.
    pub fluid: Vec<(Vec<Vec3A>, Vec3)>,
    /// Boundary bodies: name, positions, motion.
    /// Walls: name, particles, scripted motion, surface friction coefficient.
    pub boundaries: Vec<WallSpec>,
    /// Porous bodies.
    pub porous: Vec<PorousBody>,
    /// Impermeable elastic bodies.
    pub elastic: Vec<ElasticBodyBuild>,
    /// Porous materials in index order, with their names.
    pub porous_materials: Vec<(String, scene::PorousMaterial)>,
    /// Emitters.
    pub emitters: Vec<Emitter>,
    /// Sinks.
    pub sinks: Vec<Sink>,
    /// Diffusion model.
    pub diffusion_model: scene::DiffusionModel,
    /// Porous implicit time step (s).
    pub porous_dt: f64,
    /// Volume floor (fraction of nominal).
    pub volume_floor: f64,
    /// Shrinking policy.
    pub shrink: scene::ShrinkPolicy,
    /// Fluid samples removed at spawn per fluid block because they lay inside a wall, a solid
    /// or a porous body ([`FLUID_CLEARANCE`]).
    pub removed_fluid: Vec<u64>,
    /// Where the scene came from (locates [`SceneBuild::check_memory`]'s refusal).
    pub origin: scene::SceneOrigin,
}

/// Removes the fluid samples whose centre lies within [`FLUID_CLEARANCE`] spacing of a wall
/// or porous sample on every axis (inside the cube the solid sample stands for); returns how
/// many each block lost. Distances are plain (not through periodic wraps).
fn remove_fluid_in_solids(
    fluid: &mut [(Vec<Vec3A>, Vec3)],
    boundaries: &[WallSpec],
    porous: &[PorousBody],
    elastic: &[ElasticBodyBuild],
    dx: f32,
) -> Vec<u64> {
    use std::collections::HashMap;
    let cell = |p: Vec3A| -> [i64; 3] { [0, 1, 2].map(|a| (p[a] / dx).floor() as i64) };
    let mut grid: HashMap<[i64; 3], Vec<Vec3A>> = HashMap::new();
    let solids = boundaries
        .iter()
        .flat_map(|b| b.1.iter())
        .chain(porous.iter().flat_map(|b| b.points.iter()))
        .chain(elastic.iter().flat_map(|b| b.points.iter()));
    for &p in solids {
        grid.entry(cell(p)).or_default().push(p);
    }
    let reach = FLUID_CLEARANCE * dx;
    let blocked = |p: Vec3A| -> bool {
        let c = cell(p);
        for i in -1..=1 {
            for j in -1..=1 {
                for k in -1..=1 {
                    if let Some(list) = grid.get(&[c[0] + i, c[1] + j, c[2] + k]) {
                        if list.iter().any(|q| (p - *q).abs().max_element() < reach) {
                            return true;
                        }
                    }
                }
            }
        }
        false
    };
    fluid
        .iter_mut()
        .map(|(pts, _)| {
            if grid.is_empty() {
                return 0;
            }
            let before = pts.len();
            pts.retain(|p| !blocked(*p));
            (before - pts.len()) as u64
        })
        .collect()
}

/// Refuses a first Δt below [`MIN_FIRST_DT`], naming the bound that sets it and the field
/// behind that bound (`v_ref_src`: the object that sets the automatic sound speed).
fn first_dt_floor(
    scene: &Scene,
    config: &SphConfig,
    v_ref_src: &(String, String),
) -> Result<(), SpawnError> {
    let dt = f64::from(config.first_dt());
    if dt >= MIN_FIRST_DT {
        return Ok(());
    }
    let (h, fp, tp) = (
        f64::from(config.nominal_h()),
        &config.fluid,
        &config.timestep,
    );
    let mut bounds: Vec<(f64, String, String)> = vec![(
        f64::from(tp.max_dt),
        "solver.max_dt".into(),
        "`max_dt`".into(),
    )];
    if fp.pressure_solver.is_wcsph() {
        let c = f64::from(fp.sound_speed);
        let (path, why) = if scene.solver.sound_speed > 0.0 {
            ("solver.sound_speed".to_owned(), "as given".to_owned())
        } else {
            (
                v_ref_src.0.clone(),
                format!(
                    "automatic, {SOUND_SPEED_FACTOR} × the speed of {}",
                    v_ref_src.1
                ),
            )
        };
        bounds.push((
            f64::from(tp.cfl) * h / c,
            path,
            format!("the CFL bound cfl·h/c with the sound speed c = {c:.4e} m/s ({why})"),
        ));
    }
    if fp.kinematic_viscosity > 0.0 {
        bounds.push((
            f64::from(tp.viscous_factor) * h * h / f64::from(fp.kinematic_viscosity),
            "fluid.kinematic_viscosity".into(),
            "the viscous bound 0.1 h²/ν".into(),
        ));
    }
    let g = f64::from(fp.gravity.length());
    if g > 0.0 {
        bounds.push((
            f64::from(tp.force_factor) * (h / g).sqrt(),
            "gravity".into(),
            "the force bound 0.25 √(h/g)".into(),
        ));
    }
    let (_, path, what) = bounds
        .into_iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap_or((dt, String::new(), "the step bounds".into()));
    let message = format!(
        "the first time step would be {dt:.3e} s, below the floor of {MIN_FIRST_DT:e} s (more \
         than {:.0e} substeps per simulated second); it is set by {what} at h = {h:.4e} m",
        1.0 / MIN_FIRST_DT
    );
    Err(SpawnError::TooMuchWork {
        error: Box::new(scene.origin.error(&path, message)),
    })
}

fn v3(a: [f64; 3]) -> Vec3A {
    Vec3A::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

/// Checks that `path` reads as an OBJ mesh with at least one triangle; the error says why not.
pub(crate) fn check_mesh(path: &Path) -> Result<(), String> {
    mesh_info(path, 1.0, [0.0; 3]).map(|_| ())
}

/// Bounds, volume and size of a mesh file after `scale` and `offset`, in double precision
/// (for the extent cap and the pre-sampling estimate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshInfo {
    /// Lower corner of the bounds (m).
    pub min: [f64; 3],
    /// Upper corner of the bounds (m).
    pub max: [f64; 3],
    /// Enclosed volume (m³), |Σ signed tetrahedra| (exact for a closed mesh).
    pub volume: f64,
    /// Triangle count.
    pub triangles: u64,
}

fn read_obj(path: &Path) -> Result<Vec<tobj::Model>, String> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(path, &opts).map_err(|e| e.to_string())?;
    if models.iter().all(|m| m.mesh.indices.len() < 3) {
        return Err("the mesh has no triangles".into());
    }
    Ok(models)
}

/// Reads a mesh's [`MeshInfo`].
///
/// # Errors
/// The file is not an OBJ mesh with at least one triangle (the message says why).
pub fn mesh_info(path: &Path, scale: f64, offset: [f64; 3]) -> Result<MeshInfo, String> {
    let models = read_obj(path)?;
    let mut info = MeshInfo {
        min: [f64::INFINITY; 3],
        max: [f64::NEG_INFINITY; 3],
        volume: 0.0,
        triangles: 0,
    };
    let mut signed = 0.0;
    for m in &models {
        let vertex = |i: u32| -> Option<[f64; 3]> {
            let k = 3 * i as usize;
            let v = m.mesh.positions.get(k..k + 3)?;
            Some([0, 1, 2].map(|a| f64::from(v[a]) * scale + offset[a]))
        };
        for v in m.mesh.positions.chunks_exact(3) {
            for a in 0..3 {
                let x = f64::from(v[a]) * scale + offset[a];
                info.min[a] = info.min[a].min(x);
                info.max[a] = info.max[a].max(x);
            }
        }
        for t in m.mesh.indices.chunks_exact(3) {
            info.triangles += 1;
            if let (Some(a), Some(b), Some(c)) = (vertex(t[0]), vertex(t[1]), vertex(t[2])) {
                signed += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]))
                    / 6.0;
            }
        }
    }
    info.volume = signed.abs();
    Ok(info)
}

fn load_mesh(path: &Path, scale: f64, offset: [f64; 3]) -> Result<TriMesh, String> {
    let models = read_obj(path)?;
    let mut mesh = TriMesh::default();
    for m in models {
        let base = mesh.vertices.len() as u32;
        for v in m.mesh.positions.chunks_exact(3) {
            mesh.vertices.push(v3([
                v[0] as f64 * scale + offset[0],
                v[1] as f64 * scale + offset[1],
                v[2] as f64 * scale + offset[2],
            ]));
        }
        for t in m.mesh.indices.chunks_exact(3) {
            mesh.triangles.push([base + t[0], base + t[1], base + t[2]]);
        }
    }
    Ok(mesh)
}

/// Lattice points of a shape (mesh paths relative to `dir`). Nothing checks the shape's
/// lattice size here: [`build_scene`] does before it samples.
///
/// # Errors
/// A mesh file that cannot be read (the message says why).
pub fn sample_shape(shape: &Shape, dx: f32, dir: &Path) -> Result<Vec<Vec3A>, String> {
    Ok(match shape {
        Shape::Box { min, max } => sampling::fill_box(v3(*min), v3(*max), dx),
        Shape::Sphere { center, radius } => sampling::fill_sphere(v3(*center), *radius as f32, dx),
        Shape::Cylinder { base, axis, radius } => {
            sampling::fill_cylinder(v3(*base), v3(*axis), *radius as f32, dx)
        }
        Shape::Mesh {
            path,
            scale,
            offset,
        } => {
            let p = if Path::new(path).is_absolute() {
                PathBuf::from(path)
            } else {
                dir.join(path)
            };
            load_mesh(&p, *scale, *offset)?.fill(dx)
        }
    })
}

fn in_region(r: &Region, p: Vec3A) -> bool {
    match r {
        Region::Box { min, max } => p.cmpge(v3(*min)).all() && p.cmple(v3(*max)).all(),
        Region::Sphere { center, radius } => (p - v3(*center)).length() <= *radius as f32,
        Region::Path { points, radius } => points.windows(2).any(|s| {
            let (a, b) = (v3(s[0]), v3(s[1]));
            let ab = b - a;
            let t = ((p - a).dot(ab) / ab.length_squared().max(1e-30)).clamp(0.0, 1.0);
            (p - (a + ab * t)).length() <= *radius as f32
        }),
    }
}

fn motion(m: &scene::Motion) -> Motion {
    match m {
        scene::Motion::Translate {
            velocity,
            start,
            stop,
        } => Motion::Translate {
            velocity: Vec3::from(v3(*velocity)),
            start: *start,
            stop: stop.unwrap_or(f64::INFINITY),
        },
        scene::Motion::Rotate {
            center,
            axis,
            angular_velocity,
            start,
            stop,
        } => Motion::Rotate {
            center: Vec3::from(v3(*center)),
            axis: Vec3::from(v3(*axis)).normalize(),
            angular_velocity: *angular_velocity as f32,
            start: *start,
            stop: stop.unwrap_or(f64::INFINITY),
        },
        scene::Motion::Keyframes { times, positions } => Motion::Keyframes {
            times: times.clone(),
            positions: positions.iter().map(|p| Vec3::from(v3(*p))).collect(),
        },
    }
}

/// Wall points of a container, omitting the walls normal to periodic axes (the container then
/// spans the periodic box along them).
fn container(
    min: Vec3A,
    max: Vec3A,
    dx: f32,
    layers: u32,
    open_top: bool,
    per: &Periodicity,
) -> Vec<Vec3A> {
    let t = layers as f32 * dx;
    let mut lo = min - Vec3A::splat(t);
    let mut hi = max + Vec3A::splat(t);
    if open_top {
        hi.z = max.z;
    }
    for a in 0..3 {
        if per.active[a] {
            lo[a] = per.min[a];
            hi[a] = per.min[a] + per.length[a];
        }
    }
    sampling::fill_box(lo, hi, dx)
        .into_iter()
        .filter(|p| {
            let inside = (0..3).all(|a| per.active[a] || (p[a] > min[a] && p[a] < max[a]));
            !inside
        })
        .collect()
}

/// What one object of a scene costs, estimated before anything is sampled.
#[derive(Debug, Clone, PartialEq)]
pub struct Cost {
    /// Path of the object in the scene (`fluid_blocks[0]`, `boundaries[1]`, `emitters[0]`).
    pub path: String,
    /// Particles it is expected to create (for emitters, over the run).
    pub particles: f64,
    /// Lattice points its sampling walks (its bounding lattice).
    pub lattice: f64,
    /// Inside tests its sampling makes beyond the lattice walk (mesh: lattice × triangles).
    pub mesh_work: f64,
    /// Permeability-region tests of a porous body (particles × region segments).
    pub region_tests: f64,
}

/// Lattice points per axis of [lo, hi] at spacing dx, as `sampling::fill_box` counts them, in
/// f64 (no overflow whatever the extent).
fn axis_points(lo: f64, hi: f64, dx: f64) -> f64 {
    let n = ((hi - lo) / dx).round();
    if n.is_nan() {
        f64::INFINITY
    } else {
        n.max(1.0)
    }
}

fn box_points(lo: [f64; 3], hi: [f64; 3], dx: f64) -> f64 {
    (0..3).map(|a| axis_points(lo[a], hi[a], dx)).product()
}

/// Estimated particles and walked lattice of a filled shape; meshes are read for their
/// volume and bounds (a mesh that cannot be read counts nothing: building reports it).
fn shape_cost(path: String, shape: &Shape, dx: f64, dir: &Path) -> Cost {
    let cell = dx * dx * dx;
    let (particles, lattice, mesh_work) = match shape {
        Shape::Box { min, max } => {
            let n = box_points(*min, *max, dx);
            (n, n, 0.0)
        }
        Shape::Sphere { center, radius } => {
            let lattice = box_points(center.map(|c| c - radius), center.map(|c| c + radius), dx);
            let v = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) / cell;
            (v.min(lattice), lattice, 0.0)
        }
        Shape::Cylinder { base, axis, radius } => {
            let top = [0, 1, 2].map(|a| base[a] + axis[a]);
            let lo = [0, 1, 2].map(|a| base[a].min(top[a]) - radius);
            let hi = [0, 1, 2].map(|a| base[a].max(top[a]) + radius);
            let lattice = box_points(lo, hi, dx);
            let len = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
            let v = std::f64::consts::PI * radius * radius * len / cell;
            (v.min(lattice), lattice, 0.0)
        }
        Shape::Mesh {
            path: file,
            scale,
            offset,
        } => {
            let p = if Path::new(file).is_absolute() {
                PathBuf::from(file)
            } else {
                dir.join(file)
            };
            match mesh_info(&p, *scale, *offset) {
                Ok(info) => {
                    let lattice = box_points(info.min, info.max, dx);
                    let v = info.volume / cell;
                    (v.min(lattice), lattice, lattice * info.triangles as f64)
                }
                Err(_) => (0.0, 0.0, 0.0),
            }
        }
    };
    Cost {
        path,
        particles,
        lattice,
        mesh_work,
        region_tests: 0.0,
    }
}

/// The cost of every object of `scene` (mesh paths relative to `dir`), before anything is
/// sampled: filled shapes by their volume, walls by their shell, containers over the periodic
/// span they fill (they lose the walls normal to periodic axes and stretch across the
/// periodic box along them), meshes by their enclosed volume, emitters by what they add over
/// the duration.
pub fn estimate_costs(scene: &Scene, dir: &Path) -> Vec<Cost> {
    let dx = scene.spacing;
    let cell = dx * dx * dx;
    let periodic = scene.domain.as_ref().map(|d| (d.periodic, d.min, d.max));
    let mut costs = Vec::new();
    for (k, b) in scene.fluid_blocks.iter().enumerate() {
        costs.push(shape_cost(format!("fluid_blocks[{k}]"), &b.shape, dx, dir));
    }
    for (k, b) in scene.bodies.iter().enumerate() {
        let mut cost = shape_cost(format!("bodies[{k}]"), &b.shape, dx, dir);
        // Each particle is tested against every region (a path: every segment).
        let tests: f64 = b
            .permeability_regions
            .iter()
            .map(|r| match &r.region {
                Region::Path { points, .. } => points.len().saturating_sub(1).max(1) as f64,
                _ => 1.0,
            })
            .sum();
        cost.region_tests = cost.particles * tests;
        costs.push(cost);
    }
    for (k, b) in scene.boundaries.iter().enumerate() {
        let path = format!("boundaries[{k}]");
        let layers = f64::from(b.layers);
        let t = layers * dx;
        let cost = match &b.shape {
            BoundaryShape::Container { min, max, open_top } => {
                let mut lo = min.map(|x| x - t);
                let mut hi = max.map(|x| x + t);
                if *open_top {
                    hi[2] = max[2];
                }
                let mut inner = [0.0; 3];
                for a in 0..3 {
                    let per = periodic.filter(|p| p.0[a]);
                    if let Some((_, pmin, pmax)) = per {
                        lo[a] = pmin[a];
                        hi[a] = pmax[a];
                    }
                    inner[a] = if per.is_some() {
                        axis_points(lo[a], hi[a], dx)
                    } else {
                        ((max[a] - min[a]) / dx).round().max(0.0)
                    };
                }
                let lattice = box_points(lo, hi, dx);
                let interior: f64 = inner.iter().product();
                Cost {
                    path,
                    particles: (lattice - interior).max(0.0),
                    lattice,
                    mesh_work: 0.0,
                    region_tests: 0.0,
                }
            }
            BoundaryShape::Solid { shape } => shape_cost(path, shape, dx, dir),
            BoundaryShape::Plane { half_extent, .. } => {
                let side = 2.0 * (half_extent / dx).round();
                let n = side * side * layers;
                Cost {
                    path,
                    particles: n,
                    lattice: n,
                    mesh_work: 0.0,
                    region_tests: 0.0,
                }
            }
            BoundaryShape::Funnel {
                top_radius,
                bottom_radius,
                height,
                ..
            } => {
                let rmax = top_radius.max(*bottom_radius) + t;
                let lattice = axis_points(-rmax, rmax, dx).powi(2) * axis_points(0.0, *height, dx);
                let slant = ((top_radius - bottom_radius).powi(2) + height * height).sqrt();
                let shell = std::f64::consts::PI * (top_radius + bottom_radius) * slant * t / cell;
                Cost {
                    path,
                    particles: shell.min(lattice),
                    lattice,
                    mesh_work: 0.0,
                    region_tests: 0.0,
                }
            }
        };
        costs.push(cost);
    }
    for (k, e) in scene.emitters.iter().enumerate() {
        let active = (e.stop.unwrap_or(f64::INFINITY).min(scene.duration) - e.start).max(0.0);
        costs.push(Cost {
            path: format!("emitters[{k}]"),
            particles: std::f64::consts::PI * e.radius * e.radius * e.speed * active / cell,
            lattice: 0.0,
            mesh_work: 0.0,
            region_tests: 0.0,
        });
    }
    costs
}

/// Particle count of `scene` estimated from its shapes' volumes and areas before anything is
/// sampled, plus what emitters add over the duration ([`estimate_costs`], mesh paths as
/// [`load_scene`](crate::scene::load_scene) resolved them): a scene far too large for the
/// machine is refused by [`precheck_memory`] before its particles take the memory.
pub fn estimate_particles(scene: &Scene) -> u64 {
    let total: f64 = estimate_costs(scene, Path::new(""))
        .iter()
        .map(|c| c.particles)
        .sum();
    // Saturating float-to-int conversion.
    total.round() as u64
}

fn mib(bytes: f64) -> u64 {
    (bytes / f64::from(1u32 << 20)) as u64
}

/// Refuses `scene` when its estimated particles ([`estimate_costs`]) need more than
/// `available` bytes, before any particle is sampled; the error is located at the object that
/// costs most. Also refuses what [`check_work`] refuses.
///
/// # Errors
/// [`SpawnError::TooLarge`], [`SpawnError::TooMuchWork`].
pub fn precheck_memory(scene: &Scene, available: u64) -> Result<(), SpawnError> {
    precheck_memory_in(scene, Path::new(""), available)
}

/// [`precheck_memory`] with mesh paths relative to `dir`.
///
/// # Errors
/// [`SpawnError::TooLarge`], [`SpawnError::TooMuchWork`].
pub fn precheck_memory_in(scene: &Scene, dir: &Path, available: u64) -> Result<(), SpawnError> {
    let costs = check_work(scene, dir)?;
    memory_verdict(&scene.origin, &costs, available)
}

fn memory_verdict(
    origin: &scene::SceneOrigin,
    costs: &[Cost],
    available: u64,
) -> Result<(), SpawnError> {
    let particles: f64 = costs.iter().map(|c| c.particles).sum();
    let need = particles * BYTES_PER_PARTICLE as f64;
    if need <= available as f64 {
        return Ok(());
    }
    let largest = costs
        .iter()
        .max_by(|a, b| a.particles.total_cmp(&b.particles))
        .map_or_else(String::new, |c| c.path.clone());
    let part = costs
        .iter()
        .find(|c| c.path == largest)
        .map_or(0.0, |c| c.particles);
    let what = if largest.starts_with("emitters") {
        "emits over the run"
    } else {
        "samples to"
    };
    let message = format!(
        "scene needs about {} MiB for {} particles but only {} MiB are available; the largest \
         part, {largest}, {what} about {} particles ({} MiB at {} B a particle): coarsen \
         `spacing` or shrink it",
        mib(need),
        fmt_count(particles),
        available >> 20,
        fmt_count(part),
        mib(part * BYTES_PER_PARTICLE as f64),
        BYTES_PER_PARTICLE
    );
    Err(SpawnError::TooLarge {
        particles: particles.round() as u64,
        needed_mib: mib(need),
        available_mib: available >> 20,
        error: Box::new(origin.error(&largest, message)),
        largest,
    })
}

/// A count for messages: exact below 1e7, else as `2.7e14`.
fn fmt_count(x: f64) -> String {
    if x < 1e7 {
        format!("{}", x.round())
    } else {
        format!("{x:.2e}")
    }
}

/// Refuses a scene whose sampling would walk absurd lattices (more than
/// [`MAX_SAMPLED_LATTICE_POINTS`] in all, or more than [`MAX_MESH_WORK`] mesh inside tests),
/// naming the object that walks most; returns the costs otherwise.
///
/// # Errors
/// [`SpawnError::TooMuchWork`].
pub fn check_work(scene: &Scene, dir: &Path) -> Result<Vec<Cost>, SpawnError> {
    check_work_within(scene, dir, MAX_SAMPLED_LATTICE_POINTS, MAX_MESH_WORK)
}

/// [`check_work`] with other limits: at most `max_lattice` lattice points walked and
/// `max_mesh_work` mesh inside tests (both at most the defaults make sense).
///
/// # Errors
/// [`SpawnError::TooMuchWork`].
pub fn check_work_within(
    scene: &Scene,
    dir: &Path,
    max_lattice: f64,
    max_mesh_work: f64,
) -> Result<Vec<Cost>, SpawnError> {
    let costs = estimate_costs(scene, dir);
    let lattice: f64 = costs.iter().map(|c| c.lattice).sum();
    let mesh: f64 = costs.iter().map(|c| c.mesh_work).sum();
    let worst = |key: fn(&Cost) -> f64| {
        costs
            .iter()
            .max_by(|a, b| key(a).total_cmp(&key(b)))
            .cloned()
    };
    let refuse = |c: Cost, message: String| SpawnError::TooMuchWork {
        error: Box::new(scene.origin.error(&c.path, message)),
    };
    if lattice.is_nan() || lattice > max_lattice {
        if let Some(c) = worst(|c| c.lattice) {
            let message = format!(
                "sampling the scene would walk {} lattice points (at most {} are walked); \
                 {} alone walks {} at spacing {} m: coarsen `spacing` or shrink it",
                fmt_count(lattice),
                fmt_count(max_lattice),
                c.path,
                fmt_count(c.lattice),
                scene.spacing
            );
            return Err(refuse(c, message));
        }
    }
    let regions: f64 = costs.iter().map(|c| c.region_tests).sum();
    if regions.is_nan() || regions > MAX_REGION_TESTS {
        if let Some(c) = worst(|c| c.region_tests) {
            let message = format!(
                "assigning the permeability regions would take {} tests (particles × region \
                 segments; at most {} are made): use fewer regions or path points, or coarsen \
                 `spacing`",
                fmt_count(regions),
                fmt_count(MAX_REGION_TESTS)
            );
            let path = format!("{}.permeability_regions", c.path);
            return Err(SpawnError::TooMuchWork {
                error: Box::new(scene.origin.error(&path, message)),
            });
        }
    }
    if mesh.is_nan() || mesh > max_mesh_work {
        if let Some(c) = worst(|c| c.mesh_work) {
            let message = format!(
                "sampling the mesh would take {} inside tests (lattice points of its bounds × \
                 triangles; at most {} are made): coarsen `spacing`, shrink the mesh or use \
                 fewer triangles",
                fmt_count(c.mesh_work),
                fmt_count(max_mesh_work)
            );
            return Err(refuse(c, message));
        }
    }
    Ok(costs)
}

/// Samples the scene and derives the solver configuration. `dir` resolves mesh paths.
///
/// Before sampling, [`check_work`] bounds the lattices walked; after, fluid samples inside
/// walls or porous bodies are removed ([`FLUID_CLEARANCE`]; counted in
/// [`SceneBuild::removed_fluid`]) and the first Δt is checked against [`MIN_FIRST_DT`].
///
/// # Errors
/// Located in the scene file: a mesh that cannot be read, a shape that samples to no
/// particle, a fluid block entirely inside solids, absurd work (lattices, first Δt).
pub fn build_scene(scene: &Scene, dir: &Path) -> Result<SceneBuild, SpawnError> {
    check_work(scene, dir)?;
    let g = v3(scene.gravity);
    let periodic = match &scene.domain {
        Some(d) => Periodicity::new(d.periodic, v3(d.min), v3(d.max)),
        None => Periodicity::none(),
    };
    let sampler = Sampler {
        scene,
        dir,
        dx: scene.spacing as f32,
    };
    let mut heights = Heights::along(g);
    let mut fluid = sample_fluid_blocks(&sampler, &mut heights)?;
    let boundaries = sample_boundaries(&sampler, &periodic, &mut heights)?;
    let porous_materials: Vec<(String, scene::PorousMaterial)> = scene
        .materials
        .iter()
        .filter_map(|(name, m)| match m {
            Material::Porous(p) => Some((name.clone(), p.clone())),
            Material::Elastic(_) => None,
        })
        .collect();
    let (porous, elastic) = sample_bodies(&sampler, &porous_materials, &periodic, &mut heights)?;
    let removed_fluid =
        remove_fluid_in_solids(&mut fluid, &boundaries, &porous, &elastic, sampler.dx);
    refuse_buried_fluid(scene, &fluid, &removed_fluid)?;
    let (v_ref, v_ref_src) = reference_speed(scene, g, heights, &fluid);
    let sound_speed = if scene.solver.sound_speed > 0.0 {
        scene.solver.sound_speed
    } else {
        (SOUND_SPEED_FACTOR * v_ref).max(1.0)
    };
    let config = solver_config(scene, g, periodic, sound_speed);
    first_dt_floor(scene, &config, &v_ref_src)?;
    Ok(SceneBuild {
        removed_fluid,
        origin: scene.origin.clone(),
        config,
        fluid,
        boundaries,
        porous,
        elastic,
        porous_materials,
        emitters: emitters_of(scene),
        sinks: scene
            .sinks
            .iter()
            .map(|s| Sink {
                min: Vec3::from(v3(s.min)),
                max: Vec3::from(v3(s.max)),
            })
            .collect(),
        diffusion_model: scene.solver.diffusion_model,
        porous_dt: scene.solver.porous_dt,
        volume_floor: scene.solver.volume_floor,
        shrink: scene.solver.shrink,
    })
}

/// Samples a scene's shapes at its spacing, with errors located in its file.
struct Sampler<'a> {
    scene: &'a Scene,
    /// Resolves mesh paths.
    dir: &'a Path,
    /// Spacing (m).
    dx: f32,
}

impl Sampler<'_> {
    /// The samples of `shape` (at scene path `path`: a mesh that cannot be read is refused
    /// there, at `path.path`).
    fn sample(&self, shape: &Shape, path: &str) -> Result<Vec<Vec3A>, SpawnError> {
        sample_shape(shape, self.dx, self.dir).map_err(|message| {
            let file = match shape {
                Shape::Mesh { path, .. } => PathBuf::from(path),
                _ => PathBuf::new(),
            };
            let error = Box::new(self.scene.origin.error(
                &format!("{path}.path"),
                format!("cannot load mesh `{}`: {message}", file.display()),
            ));
            SpawnError::Mesh {
                path: file,
                message,
                error,
            }
        })
    }

    /// The error for `what` (at scene path `path`) sampling to no particle.
    fn empty(&self, what: String, path: &str) -> SpawnError {
        let message = format!(
            "{what} samples to no particle at spacing {} m: it is thinner than one spacing or \
             lies outside the domain; enlarge it or refine `spacing`",
            self.scene.spacing
        );
        SpawnError::EmptyShape {
            what,
            spacing: self.scene.spacing,
            error: Box::new(self.scene.origin.error(path, message)),
        }
    }
}

/// Heights along −g (along z without gravity) of what the liquid may fall from and onto, for
/// the expected fall speed.
struct Heights {
    up: Vec3A,
    /// Lowest sample (m).
    lo: f32,
    /// Highest sample the liquid may fall from (m).
    hi: f32,
    /// The scene path of the object at the top of the fall (for the first-Δt message).
    hi_src: String,
}

impl Heights {
    fn along(g: Vec3A) -> Self {
        let up = if g.length() > 0.0 {
            -g / g.length()
        } else {
            Vec3A::Z
        };
        Heights {
            up,
            lo: f32::MAX,
            hi: f32::MIN,
            hi_src: String::new(),
        }
    }

    fn of(&self, p: Vec3A) -> f32 {
        self.up.dot(p)
    }

    /// Samples the liquid may land on.
    fn floor(&mut self, pts: &[Vec3A]) {
        for p in pts {
            self.lo = self.lo.min(self.of(*p));
        }
    }

    /// Samples the liquid may fall from (liquid itself, or a porous body releasing it) at
    /// scene path `src`.
    fn source(&mut self, pts: &[Vec3A], src: String) {
        let before = self.hi;
        for p in pts {
            self.lo = self.lo.min(self.of(*p));
            self.hi = self.hi.max(self.of(*p));
        }
        if self.hi > before {
            self.hi_src = src;
        }
    }
}

/// The fluid blocks' samples and initial velocities.
fn sample_fluid_blocks(
    sampler: &Sampler,
    heights: &mut Heights,
) -> Result<Vec<(Vec<Vec3A>, Vec3)>, SpawnError> {
    let mut fluid = Vec::new();
    for (k, b) in sampler.scene.fluid_blocks.iter().enumerate() {
        let path = format!("fluid_blocks[{k}].shape");
        let pts = sampler.sample(&b.shape, &path)?;
        if pts.is_empty() {
            return Err(sampler.empty(format!("fluid_blocks[{k}]"), &path));
        }
        heights.source(&pts, path);
        fluid.push((pts, Vec3::from(v3(b.velocity))));
    }
    Ok(fluid)
}

/// The boundaries' samples.
fn sample_boundaries(
    sampler: &Sampler,
    periodic: &Periodicity,
    heights: &mut Heights,
) -> Result<Vec<WallSpec>, SpawnError> {
    let dx = sampler.dx;
    let mut boundaries = Vec::new();
    for (k, b) in sampler.scene.boundaries.iter().enumerate() {
        let pts = match &b.shape {
            BoundaryShape::Container { min, max, open_top } => {
                container(v3(*min), v3(*max), dx, b.layers, *open_top, periodic)
            }
            BoundaryShape::Solid { shape } => {
                sampler.sample(shape, &format!("boundaries[{k}].shape.shape"))?
            }
            BoundaryShape::Plane {
                point,
                normal,
                half_extent,
            } => sampling::plane(v3(*point), v3(*normal), *half_extent as f32, dx, b.layers),
            BoundaryShape::Funnel {
                top_center,
                top_radius,
                bottom_radius,
                height,
            } => sampling::funnel(
                v3(*top_center),
                *top_radius as f32,
                *bottom_radius as f32,
                *height as f32,
                dx,
                b.layers,
            ),
        };
        if pts.is_empty() {
            let path = format!("boundaries[{k}].shape");
            return Err(sampler.empty(format!("boundaries[{k}]"), &path));
        }
        heights.floor(&pts);
        boundaries.push((
            format!("boundary_{k}"),
            pts,
            b.motion.as_ref().map(motion),
            b.friction.map(|mu| mu as f32),
        ));
    }
    Ok(boundaries)
}

/// The bodies' samples: porous bodies (with their material's index in `porous_materials`)
/// and non-porous elastic ones; an elastic body's rest neighbourhoods are checked.
fn sample_bodies(
    sampler: &Sampler,
    porous_materials: &[(String, scene::PorousMaterial)],
    periodic: &Periodicity,
    heights: &mut Heights,
) -> Result<(Vec<PorousBody>, Vec<ElasticBodyBuild>), SpawnError> {
    let scene = sampler.scene;
    let mut porous = Vec::new();
    let mut elastic = Vec::new();
    let kernel = kernel_of(scene.solver.kernel);
    let h = (scene.solver.smoothing_ratio * scene.spacing) as f32;
    for (k, b) in scene.bodies.iter().enumerate() {
        let path = format!("bodies[{k}].shape");
        let points = sampler.sample(&b.shape, &path)?;
        if points.is_empty() {
            return Err(sampler.empty(format!("body `{}`", b.name), &path));
        }
        let elasticity = match scene.materials.get(&b.material) {
            Some(Material::Elastic(e)) => Some(e),
            Some(Material::Porous(p)) => p.elastic.as_ref(),
            None => None,
        };
        if let Some(e) = elasticity {
            let correction = core_elastic(e, ElasticMaterial::default().density).1;
            check_rest_neighbourhoods(&points, sampler.dx, kernel, h, periodic, correction)
                .map_err(|message| SpawnError::ThinElasticBody {
                    error: Box::new(
                        scene
                            .origin
                            .error(&path, format!("elastic body `{}`: {message}", b.name)),
                    ),
                })?;
        }
        if let Some(Material::Elastic(e)) = scene.materials.get(&b.material) {
            heights.floor(&points);
            elastic.push(elastic_body(b, e, points));
            continue;
        }
        let material = porous_materials
            .iter()
            .position(|(n, _)| *n == b.material)
            .unwrap_or(0);
        // Liquid can leave a porous body anywhere (seepage, dripping): it may fall from the
        // body's top.
        heights.source(&points, path);
        porous.push(porous_body(
            b,
            material,
            &porous_materials[material].1,
            points,
        ));
    }
    Ok((porous, elastic))
}

/// A non-porous elastic body of material `e` sampled at `points`.
fn elastic_body(b: &scene::Body, e: &scene::Elasticity, points: Vec<Vec3A>) -> ElasticBodyBuild {
    let (material, correction) = core_elastic(e, ElasticMaterial::default().density);
    ElasticBodyBuild {
        name: b.name.clone(),
        clamped: flags(b.clamped_region.as_ref(), &points),
        load: load_of(b),
        points,
        material,
        correction,
        velocity: Vec3::from(v3(b.velocity)),
        angular_velocity: Vec3::from(v3(b.angular_velocity)),
    }
}

/// A porous body of material `mat` (index `material` among the porous materials) sampled at
/// `points`, with its permeability regions applied per particle.
fn porous_body(
    b: &scene::Body,
    material: usize,
    mat: &scene::PorousMaterial,
    points: Vec<Vec3A>,
) -> PorousBody {
    let permeability = points
        .iter()
        .map(|p| {
            let mut k = mat.permeability.matrix();
            for r in &b.permeability_regions {
                if in_region(&r.region, *p) {
                    k = r.permeability.matrix();
                }
            }
            k
        })
        .collect();
    let elastic = mat
        .elastic
        .as_ref()
        .map(|e| core_elastic(e, mat.solid_density));
    PorousBody {
        name: b.name.clone(),
        material: material as u16,
        fixed_where: flags(b.fixed_saturation_region.as_ref(), &points),
        clamped: flags(b.clamped_region.as_ref(), &points),
        points,
        permeability,
        saturation: b.saturation,
        fixed: b.fixed_saturation,
        water_level: b.water_level,
        motion: b.motion.as_ref().map(motion),
        velocity: Vec3::from(v3(b.velocity)),
        angular_velocity: Vec3::from(v3(b.angular_velocity)),
        load: load_of(b),
        elastic: elastic.map(|(m, _)| m),
        correction: elastic.map_or(GradientCorrection::Linear, |(_, c)| c),
    }
}

/// Refuses a fluid block whose every sample was removed inside solids (`removed` per block).
fn refuse_buried_fluid(
    scene: &Scene,
    fluid: &[(Vec<Vec3A>, Vec3)],
    removed: &[u64],
) -> Result<(), SpawnError> {
    for (k, (pts, _)) in fluid.iter().enumerate() {
        if pts.is_empty() {
            let message = format!(
                "fluid_blocks[{k}] lies entirely inside walls, solids or porous bodies: all its \
                 {} samples are within {FLUID_CLEARANCE} spacing of a solid sample and were \
                 removed; move it into the free space",
                removed[k]
            );
            return Err(SpawnError::EmptyShape {
                what: format!("fluid_blocks[{k}]"),
                spacing: scene.spacing,
                error: Box::new(
                    scene
                        .origin
                        .error(&format!("fluid_blocks[{k}].shape"), message),
                ),
            });
        }
    }
    Ok(())
}

/// The scene's emitters.
fn emitters_of(scene: &Scene) -> Vec<Emitter> {
    scene
        .emitters
        .iter()
        .map(|e| Emitter {
            position: Vec3::from(v3(e.position)),
            direction: Vec3::from(v3(e.direction)).normalize(),
            speed: e.speed as f32,
            radius: e.radius as f32,
            start: e.start,
            stop: e.stop.unwrap_or(f64::INFINITY),
            travelled: 0.0,
        })
        .collect()
}

/// Largest expected speed (m/s): free fall over the height of the liquid and of the porous
/// bodies (which can release it), emitter jets falling to the lowest solid, the blocks'
/// initial speeds; heights along −g. With what sets it, for the first-Δt message: a scene
/// path and a phrase.
fn reference_speed(
    scene: &Scene,
    g: Vec3A,
    heights: Heights,
    fluid: &[(Vec<Vec3A>, Vec3)],
) -> (f64, (String, String)) {
    let (z_lo, z_hi) = (heights.lo, heights.hi);
    let gmag = g.length() as f64;
    let mut v_ref = if z_hi > z_lo {
        (2.0 * gmag * (z_hi - z_lo) as f64).sqrt()
    } else {
        0.0
    };
    let mut v_ref_src = (
        heights.hi_src.clone(),
        format!(
            "the fall from the top of the liquid and porous bodies over {} m",
            z_hi - z_lo
        ),
    );
    for (k, e) in scene.emitters.iter().enumerate() {
        let e_height = heights.of(v3(e.position));
        let drop = (e_height - z_lo.min(e_height)).max(0.0) as f64;
        let v = (e.speed * e.speed + 2.0 * gmag * drop).sqrt();
        if v > v_ref {
            v_ref = v;
            v_ref_src = (
                format!("emitters[{k}].position"),
                format!("the jet of emitters[{k}] falling {drop:.4e} m to the lowest solid"),
            );
        }
    }
    for (k, (pts, v)) in fluid.iter().enumerate() {
        if !pts.is_empty() && v.length() as f64 > v_ref {
            v_ref = v.length() as f64;
            v_ref_src = (
                format!("fluid_blocks[{k}].velocity"),
                format!("the initial speed of fluid_blocks[{k}]"),
            );
        }
    }
    (v_ref, v_ref_src)
}

/// The solver configuration of `scene` with gravity `g` (m/s²), `periodic` and the chosen
/// `sound_speed` (m/s).
fn solver_config(scene: &Scene, g: Vec3A, periodic: Periodicity, sound_speed: f64) -> SphConfig {
    SphConfig {
        kernel: kernel_of(scene.solver.kernel),
        fluid: FluidParams {
            rest_density: scene.fluid.density as f32,
            sound_speed: sound_speed as f32,
            eos: match scene.solver.eos {
                scene::Eos::Tait { gamma } => Eos::Tait {
                    gamma: gamma as f32,
                },
                scene::Eos::Linear => Eos::Linear,
            },
            artificial_viscosity: scene.fluid.artificial_viscosity as f32,
            kinematic_viscosity: scene.fluid.kinematic_viscosity as f32,
            cohesion: scene.fluid.cohesion as f32,
            boundary_friction: scene.fluid.boundary_friction as f32,
            no_slip: scene.fluid.no_slip,
            clamp_negative_pressure: scene.solver.clamp_negative_pressure,
            background_pressure: scene.fluid.background_pressure as f32,
            lattice_factor: 1.0,
            gravity: g,
            shifting: match scene.solver.particle_shifting {
                scene::ParticleShifting::Off => None,
                scene::ParticleShifting::DeltaPlus { mach } => Some(Shifting {
                    mach: mach as f32,
                    correct_velocity: true,
                }),
            },
            pressure_solver: match scene.solver.pressure_solver {
                scene::PressureSolver::Wcsph => PressureSolver::Wcsph,
                scene::PressureSolver::Incompressible {
                    tolerance,
                    max_iterations,
                    consistency_sweeps,
                } => PressureSolver::Incompressible(IncompressibleSettings {
                    tolerance: tolerance as f32,
                    max_iterations,
                    consistency_sweeps,
                    ..IncompressibleSettings::default()
                }),
            },
        },
        timestep: TimestepParams {
            cfl: scene.solver.cfl as f32,
            max_dt: scene.solver.max_dt as f32,
            ..Default::default()
        },
        neighbor_search: match scene.solver.neighbor_search {
            scene::NeighborSearch::Grid => NeighborSearch::Grid,
            scene::NeighborSearch::KdTree => NeighborSearch::KdTree,
            scene::NeighborSearch::BruteForce => NeighborSearch::BruteForce,
        },
        periodic,
        domain: scene.domain.as_ref().map(|d| (v3(d.min), v3(d.max))),
        spacing: scene.spacing as f32,
        smoothing_ratio: scene.solver.smoothing_ratio as f32,
        seed: scene.solver.seed,
        gravity_ramp: scene.gravity_ramp,
        full_gravity: g,
        ..Default::default()
    }
}

/// Particle counts by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Fluid particles at the start (emitters add more).
    pub fluid: u64,
    /// Boundary particles.
    pub boundary: u64,
    /// Porous particles.
    pub porous: u64,
    /// Elastic (impermeable) particles.
    pub elastic: u64,
}

impl Counts {
    /// Total.
    pub fn total(&self) -> u64 {
        self.fluid + self.boundary + self.porous + self.elastic
    }
}

impl SceneBuild {
    /// Particle counts by kind at the start.
    pub fn counts(&self) -> Counts {
        Counts {
            fluid: self.fluid.iter().map(|f| f.0.len() as u64).sum(),
            boundary: self.boundaries.iter().map(|b| b.1.len() as u64).sum(),
            porous: self.porous.iter().map(|b| b.points.len() as u64).sum(),
            elastic: self.elastic.iter().map(|b| b.points.len() as u64).sum(),
        }
    }

    /// Estimated peak memory (bytes), including fluid that emitters will add over `duration`
    /// (saturating).
    pub fn memory_estimate(&self, duration: f64) -> u64 {
        let particles: f64 = self.costs(duration).iter().map(|c| c.particles).sum();
        // Saturating float-to-int conversion.
        (particles * BYTES_PER_PARTICLE as f64) as u64
    }

    /// Particles per object as sampled (emitters: what they add over `duration`), with the
    /// objects' paths in the scene.
    fn costs(&self, duration: f64) -> Vec<Cost> {
        let dx = self.config.spacing as f64;
        let cost = |path: String, particles: f64| Cost {
            path,
            particles,
            lattice: 0.0,
            mesh_work: 0.0,
            region_tests: 0.0,
        };
        let mut costs = Vec::new();
        for (k, f) in self.fluid.iter().enumerate() {
            costs.push(cost(format!("fluid_blocks[{k}]"), f.0.len() as f64));
        }
        for (k, b) in self.porous.iter().enumerate() {
            costs.push(cost(format!("bodies[{k}]"), b.points.len() as f64));
        }
        for b in &self.elastic {
            costs.push(cost(format!("body `{}`", b.name), b.points.len() as f64));
        }
        for (k, b) in self.boundaries.iter().enumerate() {
            costs.push(cost(format!("boundaries[{k}]"), b.1.len() as f64));
        }
        for (k, e) in self.emitters.iter().enumerate() {
            let active = (e.stop.min(duration) - e.start).max(0.0);
            let n = std::f64::consts::PI * (e.radius as f64).powi(2) * e.speed as f64 * active
                / dx.powi(3);
            costs.push(cost(format!("emitters[{k}]"), n));
        }
        costs
    }

    /// The first Δt (s): [`SphConfig::first_dt`], the bounds at the nominal h at rest.
    pub fn first_dt(&self) -> f64 {
        f64::from(self.config.first_dt())
    }

    /// Refuses the scene when its memory estimate exceeds `available` bytes.
    ///
    /// # Errors
    /// [`SpawnError::TooLarge`].
    pub fn check_memory(&self, duration: f64, available: u64) -> Result<(), SpawnError> {
        memory_verdict(&self.origin, &self.costs(duration), available)
    }

    /// Spawns everything into a world that has the plugin installed (replaces its config and
    /// the porous settings).
    ///
    /// # Errors
    /// [`BodyError`] when a body is refused by [`BodyBuilder::spawn`]: a scene that passed
    /// validation cannot reach it (its materials are registered here and its values range
    /// checked), a hand-made `SceneBuild` can. Bodies spawned before the refused one stay.
    pub fn spawn_into(&self, world: &mut World) -> Result<(), BodyError> {
        *world.resource_mut::<SphConfig>() = self.config.clone();
        if !self.porous.is_empty() {
            let mut pf = world.resource_mut::<PorousSettings>();
            pf.materials = self
                .porous_materials
                .iter()
                .map(|(_, m)| core_material(m))
                .collect();
            pf.model = match self.diffusion_model {
                scene::DiffusionModel::Darcy => DiffusionModel::Darcy,
                scene::DiffusionModel::Paper => DiffusionModel::Paper,
            };
            pf.porous_dt = self.porous_dt;
            pf.volume_floor = self.volume_floor;
            pf.shrink_min_ratio = match self.shrink {
                scene::ShrinkPolicy::KeepNominalH => None,
                scene::ShrinkPolicy::ClampH { min_ratio } => Some(min_ratio as f32),
            };
            // An elastic skeleton moves: porosity and volumes every substep (Eq 5).
            pf.deformable = self.porous.iter().any(|b| b.elastic.is_some());
        }
        for (pts, v) in &self.fluid {
            spawn_fluid(world, pts, *v);
        }
        for (name, pts, m, mu) in &self.boundaries {
            let mut b = BodyBuilder::new(name.clone(), Phase::Boundary, pts);
            if let Some(m) = m {
                b = b.motion(m.clone());
            }
            if let Some(mu) = mu {
                b = b.friction(*mu);
            }
            b.spawn(world)?;
        }
        for b in &self.porous {
            let mut builder = BodyBuilder::new(b.name.clone(), Phase::Porous, &b.points)
                .material(b.material)
                .saturation(b.saturation)
                .velocity(b.velocity)
                .permeability(&b.permeability);
            if b.fixed {
                builder = builder.fixed_saturation(b.water_level);
            }
            if let Some(m) = &b.motion {
                builder = builder.motion(m.clone());
            }
            if let Some(e) = b.elastic {
                let mut eb = ElasticBody::new(e);
                eb.correction = b.correction;
                builder = builder.elastic(eb).angular_velocity(b.angular_velocity);
            }
            if !b.fixed_where.is_empty() {
                builder = builder.fixed_saturation_where(&b.fixed_where);
            }
            if !b.clamped.is_empty() {
                builder = builder.clamped(&b.clamped);
            }
            let body = builder.spawn(world)?;
            if let Some((min, max, traction, ramp)) = b.load {
                world
                    .entity_mut(body)
                    .insert(porous_sph_ecs::SurfaceLoad::new(min, max, traction, ramp));
            }
        }
        for b in &self.elastic {
            let mut eb = ElasticBody::new(b.material);
            eb.correction = b.correction;
            let mut builder = BodyBuilder::new(b.name.clone(), Phase::Elastic, &b.points)
                .elastic(eb)
                .velocity(b.velocity)
                .angular_velocity(b.angular_velocity);
            if !b.clamped.is_empty() {
                builder = builder.clamped(&b.clamped);
            }
            let body = builder.spawn(world)?;
            if let Some((min, max, traction, ramp)) = b.load {
                world
                    .entity_mut(body)
                    .insert(porous_sph_ecs::SurfaceLoad::new(min, max, traction, ramp));
            }
        }
        for e in &self.emitters {
            world.spawn(e.clone());
        }
        for s in &self.sinks {
            world.spawn(*s);
        }
        Ok(())
    }
}

/// Builds the rest state the elastic stage will build at the first substep (the same lattice
/// volume dx³, kernel, smoothing length `h` (m), periodicity, gradient correction and minimum
/// neighbour count) and
/// says what is wrong with it, naming the particle's position: a body too thin for SPH
/// elasticity at this spacing is refused at load instead of stopping the first substep.
fn check_rest_neighbourhoods(
    points: &[Vec3A],
    dx: f32,
    kernel: Kernel,
    h: f32,
    periodic: &Periodicity,
    correction: GradientCorrection,
) -> Result<(), String> {
    use porous_sph_core::elastic::{build_rest_state_with, RestError, DEFAULT_MIN_REST_NEIGHBORS};
    // Lattice samples fill at most one cell of dx³ each: more samples than the cells of their
    // (periodically wrapped) bounds means the body overlaps itself, which it does when it is
    // longer than the periodic box along an axis. Its rest neighbourhoods would then hold
    // every image (a 1 m column in a 3 cm periodic box: 200 copies, 21 s to build).
    let (lo, hi) = points.iter().fold(
        (Vec3A::splat(f32::MAX), Vec3A::splat(f32::MIN)),
        |(lo, hi), &p| {
            let q = periodic.wrap(p);
            (lo.min(q), hi.max(q))
        },
    );
    let cells: f64 = (0..3)
        .map(|a| (f64::from(hi[a] - lo[a]) / f64::from(dx)).round() + 1.0)
        .product();
    if points.len() as f64 > cells {
        return Err(format!(
            "its {} samples overlap one another (its bounds hold {cells} lattice cells): \
             it is longer than the periodic box along an axis and wraps onto itself; keep it \
             within one period",
            points.len()
        ));
    }
    // Bodies are sampled on the scene's lattice: each particle stands for dx³.
    let volume = vec![f64::from(dx).powi(3); points.len()];
    let hs = vec![h; points.len()];
    let at = |i: usize| {
        let p = points[i];
        format!("the particle at ({:.4}, {:.4}, {:.4}) m", p.x, p.y, p.z)
    };
    match build_rest_state_with(
        points,
        &volume,
        &hs,
        kernel,
        periodic,
        DEFAULT_MIN_REST_NEIGHBORS,
        correction,
    ) {
        Ok(_) => Ok(()),
        Err(RestError::TooFewNeighbors {
            particle,
            count,
            min,
        }) => Err(format!(
            "{} has {count} rest neighbours within the kernel support {:.4} m, fewer than \
             the {min} a deformation gradient needs: the body is too thin at this spacing; \
             thicken it or refine `spacing`",
            at(particle),
            2.0 * h
        )),
        Err(RestError::SingularCorrection { particle, .. }) => Err(format!(
            "{} has coplanar rest neighbours (a body one particle thick), so its \
             deformation gradient is undetermined across it; thicken it or refine `spacing`",
            at(particle)
        )),
        Err(e) => Err(e.to_string()),
    }
}

/// The numeric kernel of a scene's kernel choice.
pub fn kernel_of(choice: scene::KernelChoice) -> Kernel {
    Kernel::new(match choice {
        scene::KernelChoice::CubicSpline => KernelKind::CubicSpline,
        scene::KernelChoice::WendlandC2 => KernelKind::WendlandC2,
    })
}

/// The numeric material of a scene's porous material.
pub fn core_material(m: &scene::PorousMaterial) -> PorousMaterial {
    PorousMaterial {
        porosity: m.porosity,
        permeability: Permeability::new(m.permeability.matrix()),
        capillary_pressure: m.capillary_pressure,
        capillary_exponent: m.capillary_alpha,
        relative_permeability_exponent: m.beta,
        pore_pressure_stiffness: m.pore_pressure,
        pore_pressure_exponent: m.pore_gamma,
        effective_stress_factor: m.eta,
        darkening: m.darkening,
        liquid_viscosity: m.liquid_viscosity,
        solid_density: m.solid_density,
        ..PorousMaterial::default()
    }
}

/// Available memory (bytes) from `/proc/meminfo` (`MemAvailable`), or `None` elsewhere.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// A scene refused by [`load_scene_into`]: unreadable or invalid (with file, line, column and
/// field), or not spawnable (mesh, empty shape, memory, work; located the same way).
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// Reading, parsing or validating the scene file.
    #[error("{0}")]
    Scene(#[from] SceneError),
    /// Sampling or checking what the scene asks for.
    #[error("{0}")]
    Spawn(#[from] SpawnError),
    /// A body refused when spawned (see [`SceneBuild::spawn_into`]).
    #[error("{0}")]
    Body(#[from] BodyError),
}

/// What [`load_scene_into`] spawned.
#[derive(Debug, Clone)]
pub struct LoadedScene {
    /// The validated scene (duration, frame rate, output settings, …).
    pub scene: Scene,
    /// What it became (configuration, sampled particles, materials).
    pub build: SceneBuild,
}

/// Loads the scene file at `path` and spawns it into `world`, in one call: parse and validate
/// (errors located `FILE:LINE:COLUMN`), sample the shapes (meshes relative to the file's
/// folder), refuse scenes larger than the available memory, then replace the world's
/// [`SphConfig`] and porous settings and spawn every particle, body, emitter and sink. The
/// world needs the plugin installed ([`porous_sph_ecs::install`] or `PorousSphPlugins`).
///
/// # Errors
/// [`LoadError`]: the scene's file and line, the field and what is wrong.
pub fn load_scene_into(world: &mut World, path: &Path) -> Result<LoadedScene, LoadError> {
    let scene = crate::scene::load_scene(path)?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    spawn_scene_into(world, scene, &dir)
}

/// [`load_scene_into`] for a scene already parsed (meshes relative to `dir`).
///
/// # Errors
/// [`LoadError::Spawn`].
pub fn spawn_scene_into(
    world: &mut World,
    scene: Scene,
    dir: &Path,
) -> Result<LoadedScene, LoadError> {
    let avail = available_memory();
    if let Some(avail) = avail {
        precheck_memory_in(&scene, dir, avail)?;
    }
    let build = build_scene(&scene, dir)?;
    if let Some(avail) = avail {
        build.check_memory(scene.duration, avail)?;
    }
    build.spawn_into(world)?;
    Ok(LoadedScene { scene, build })
}
