//! Turning a validated [`Scene`] into particles: sampling every shape on the lattice of
//! spacing dx, the solver configuration, and spawning it all into a `World`.

use crate::scene::{self, BoundaryShape, Material, Region, Scene, Shape};
use bevy_ecs::prelude::*;
use glam::{Vec3, Vec3A};
use porous_sph_core::fluid::{Eos, FluidParams, IncompressibleSettings, PressureSolver, Shifting};
use porous_sph_core::integrate::TimestepParams;
use porous_sph_core::porous::{DiffusionModel, Permeability, PorousMaterial};
use porous_sph_core::sampling::{self, TriMesh};
use porous_sph_core::{Kernel, KernelKind, Periodicity, Phase};
use porous_sph_ecs::components::{AbsorbedMass, Emitter, Motion, Porous, Saturation, Sink};
use porous_sph_ecs::porous_stage::PorousFlow;
use porous_sph_ecs::resources::{NeighborSearch, SphConfig};
use porous_sph_ecs::spawn::{spawn_body, spawn_fluid};
use std::path::{Path, PathBuf};

/// Ratio of the automatic sound speed to the largest expected speed (weakly compressible
/// limit: density errors ≈ (v/c)² = 1 %).
pub const SOUND_SPEED_FACTOR: f64 = 10.0;

/// Bytes of memory per particle used by the memory estimate: packed arrays (~110 B), ECS
/// components (~90 B), the CSR list at ~60 neighbours (~240 B), porous state (~120 B) and
/// transient buffers; rounded up from the peak RSS measured by `porous-sph report`.
pub const BYTES_PER_PARTICLE: u64 = 800;

/// Errors of turning a scene into particles.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// A mesh file could not be read.
    #[error("{path}: cannot load mesh: {message}")]
    Mesh {
        /// The mesh path.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A shape (fluid block, porous body or solid boundary) samples to no particle at the
    /// scene's spacing.
    #[error("{what} samples to no particle at spacing {spacing} m: it is thinner than one spacing or lies outside the domain; enlarge it or refine `spacing`")]
    EmptyShape {
        /// Which shape (`fluid_blocks[0]`, `body \`sponge\``, `boundaries[2]`).
        what: String,
        /// The scene's spacing (m).
        spacing: f64,
    },
    /// The scene would need more memory than the machine has.
    #[error("scene needs about {needed_mib} MiB for {particles} particles but only {available_mib} MiB are available")]
    TooLarge {
        /// Particle count.
        particles: u64,
        /// Estimated need (MiB).
        needed_mib: u64,
        /// Available memory (MiB).
        available_mib: u64,
    },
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
}

/// Everything a scene becomes, before it is spawned.
#[derive(Debug, Clone)]
pub struct SceneBuild {
    /// Solver configuration.
    pub config: SphConfig,
    /// Fluid blocks: positions and velocity.
    pub fluid: Vec<(Vec<Vec3A>, Vec3)>,
    /// Boundary bodies: name, positions, motion.
    pub boundaries: Vec<(String, Vec<Vec3A>, Option<Motion>)>,
    /// Porous bodies.
    pub porous: Vec<PorousBody>,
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
}

fn v3(a: [f64; 3]) -> Vec3A {
    Vec3A::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

/// Checks that `path` reads as an OBJ mesh with at least one triangle; the error says why not.
pub(crate) fn check_mesh(path: &Path) -> Result<(), String> {
    match load_mesh(path, 1.0, [0.0; 3]) {
        Ok(_) => Ok(()),
        Err(SpawnError::Mesh { message, .. }) => Err(message),
        Err(e) => Err(e.to_string()),
    }
}

fn load_mesh(path: &Path, scale: f64, offset: [f64; 3]) -> Result<TriMesh, SpawnError> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(path, &opts).map_err(|e| SpawnError::Mesh {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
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
    if mesh.triangles.is_empty() {
        return Err(SpawnError::Mesh {
            path: path.to_path_buf(),
            message: "the mesh has no triangles".into(),
        });
    }
    Ok(mesh)
}

/// Lattice points of a shape (mesh paths relative to `dir`).
pub fn sample_shape(shape: &Shape, dx: f32, dir: &Path) -> Result<Vec<Vec3A>, SpawnError> {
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

/// Particle count of `scene` estimated from its shapes' volumes and areas before anything is
/// sampled (meshes count 0: their volume needs the file), plus what emitters add over the
/// duration: a scene far too large for the machine is refused by [`precheck_memory`] before
/// its particles take the memory.
pub fn estimate_particles(scene: &Scene) -> u64 {
    let dx = scene.spacing;
    let cell = dx * dx * dx;
    let volume = |shape: &Shape| -> f64 {
        match shape {
            Shape::Box { min, max } => (0..3).map(|a| (max[a] - min[a]).max(0.0)).product(),
            Shape::Sphere { radius, .. } => 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
            Shape::Cylinder { axis, radius, .. } => {
                std::f64::consts::PI
                    * radius
                    * radius
                    * (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt()
            }
            Shape::Mesh { .. } => 0.0,
        }
    };
    let mut particles = 0.0;
    for b in &scene.fluid_blocks {
        particles += volume(&b.shape) / cell;
    }
    for b in &scene.bodies {
        particles += volume(&b.shape) / cell;
    }
    for b in &scene.boundaries {
        let thickness = b.layers as f64 * dx;
        particles += match &b.shape {
            BoundaryShape::Container { min, max, open_top } => {
                let mut e: Vec<f64> = (0..3).map(|a| max[a] - min[a] + 2.0 * thickness).collect();
                if *open_top {
                    e[2] -= thickness;
                }
                let inner: f64 = (0..3).map(|a| max[a] - min[a]).product();
                (e[0] * e[1] * e[2] - inner).max(0.0) / cell
            }
            BoundaryShape::Solid { shape } => volume(shape) / cell,
            BoundaryShape::Plane { half_extent, .. } => {
                4.0 * half_extent * half_extent * thickness / cell
            }
            BoundaryShape::Funnel {
                top_radius,
                bottom_radius,
                height,
                ..
            } => {
                let slant = ((top_radius - bottom_radius).powi(2) + height * height).sqrt();
                std::f64::consts::PI * (top_radius + bottom_radius) * slant * thickness / cell
            }
        };
    }
    for e in &scene.emitters {
        let active = (e.stop.unwrap_or(f64::INFINITY).min(scene.duration) - e.start).max(0.0);
        particles += std::f64::consts::PI * e.radius * e.radius * e.speed * active / cell;
    }
    particles.round() as u64
}

/// Refuses `scene` when its estimated particle count ([`estimate_particles`]) needs more than
/// `available` bytes, before any particle is sampled.
///
/// # Errors
/// [`SpawnError::TooLarge`].
pub fn precheck_memory(scene: &Scene, available: u64) -> Result<(), SpawnError> {
    let particles = estimate_particles(scene);
    let need = particles.saturating_mul(BYTES_PER_PARTICLE);
    if need > available {
        return Err(SpawnError::TooLarge {
            particles,
            needed_mib: need >> 20,
            available_mib: available >> 20,
        });
    }
    Ok(())
}

/// Samples the scene and derives the solver configuration. `dir` resolves mesh paths.
///
/// # Errors
/// A mesh that cannot be read.
pub fn build_scene(scene: &Scene, dir: &Path) -> Result<SceneBuild, SpawnError> {
    let dx = scene.spacing as f32;
    let g = v3(scene.gravity);
    let periodic = match &scene.domain {
        Some(d) => Periodicity::new(d.periodic, v3(d.min), v3(d.max)),
        None => Periodicity::none(),
    };
    let mut fluid = Vec::new();
    // Heights along −g (along z without gravity) for the expected fall speed.
    let up = if g.length() > 0.0 {
        -g / g.length()
    } else {
        Vec3A::Z
    };
    let height = |p: &Vec3A| up.dot(*p);
    let mut z_lo = f32::MAX;
    let mut z_hi = f32::MIN;
    let empty = |what: String| SpawnError::EmptyShape {
        what,
        spacing: scene.spacing,
    };
    for (k, b) in scene.fluid_blocks.iter().enumerate() {
        let pts = sample_shape(&b.shape, dx, dir)?;
        if pts.is_empty() {
            return Err(empty(format!("fluid_blocks[{k}]")));
        }
        for p in &pts {
            z_lo = z_lo.min(height(p));
            z_hi = z_hi.max(height(p));
        }
        fluid.push((pts, Vec3::from(v3(b.velocity))));
    }
    let mut boundaries = Vec::new();
    for (k, b) in scene.boundaries.iter().enumerate() {
        let pts = match &b.shape {
            BoundaryShape::Container { min, max, open_top } => {
                container(v3(*min), v3(*max), dx, b.layers, *open_top, &periodic)
            }
            BoundaryShape::Solid { shape } => sample_shape(shape, dx, dir)?,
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
            return Err(empty(format!("boundaries[{k}]")));
        }
        for p in &pts {
            z_lo = z_lo.min(height(p));
        }
        boundaries.push((format!("boundary_{k}"), pts, b.motion.as_ref().map(motion)));
    }
    let porous_materials: Vec<(String, scene::PorousMaterial)> = scene
        .materials
        .iter()
        .map(|(name, m)| match m {
            Material::Porous(p) => (name.clone(), p.clone()),
        })
        .collect();
    let mut porous = Vec::new();
    for b in &scene.bodies {
        let material = porous_materials
            .iter()
            .position(|(n, _)| *n == b.material)
            .unwrap_or(0);
        let mat = &porous_materials[material].1;
        let points = sample_shape(&b.shape, dx, dir)?;
        if points.is_empty() {
            return Err(empty(format!("body `{}`", b.name)));
        }
        // Liquid can leave a porous body anywhere (seepage, dripping): it may fall from the
        // body's top.
        for p in &points {
            z_lo = z_lo.min(height(p));
            z_hi = z_hi.max(height(p));
        }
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
        porous.push(PorousBody {
            name: b.name.clone(),
            material: material as u16,
            points,
            permeability,
            saturation: b.saturation,
            fixed: b.fixed_saturation,
            water_level: b.water_level,
            motion: b.motion.as_ref().map(motion),
            velocity: Vec3::from(v3(b.velocity)),
        });
    }
    let emitters: Vec<Emitter> = scene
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
        .collect();
    // Largest expected speed: free fall over the height of the liquid and of the porous bodies
    // (which can release it), emitter jets falling to the lowest solid; heights along −g.
    let gmag = g.length() as f64;
    let mut v_ref = if z_hi > z_lo {
        (2.0 * gmag * (z_hi - z_lo) as f64).sqrt()
    } else {
        0.0
    };
    for e in &scene.emitters {
        let e_height = height(&v3(e.position));
        let drop = (e_height - z_lo.min(e_height)).max(0.0) as f64;
        v_ref = v_ref.max((e.speed * e.speed + 2.0 * gmag * drop).sqrt());
    }
    for (pts, v) in &fluid {
        if !pts.is_empty() {
            v_ref = v_ref.max(v.length() as f64);
        }
    }
    let sound_speed = if scene.solver.sound_speed > 0.0 {
        scene.solver.sound_speed
    } else {
        (SOUND_SPEED_FACTOR * v_ref).max(1.0)
    };
    let kernel = kernel_of(scene.solver.kernel);
    let config = SphConfig {
        kernel,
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
        spacing: dx,
        smoothing_ratio: scene.solver.smoothing_ratio as f32,
        seed: scene.solver.seed,
        gravity_ramp: scene.gravity_ramp,
        full_gravity: g,
        ..Default::default()
    };
    Ok(SceneBuild {
        config,
        fluid,
        boundaries,
        porous,
        porous_materials,
        emitters,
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

/// Particle counts by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Fluid particles at the start (emitters add more).
    pub fluid: u64,
    /// Boundary particles.
    pub boundary: u64,
    /// Porous particles.
    pub porous: u64,
}

impl Counts {
    /// Total.
    pub fn total(&self) -> u64 {
        self.fluid + self.boundary + self.porous
    }
}

impl SceneBuild {
    /// Particle counts by kind at the start.
    pub fn counts(&self) -> Counts {
        Counts {
            fluid: self.fluid.iter().map(|f| f.0.len() as u64).sum(),
            boundary: self.boundaries.iter().map(|b| b.1.len() as u64).sum(),
            porous: self.porous.iter().map(|b| b.points.len() as u64).sum(),
        }
    }

    /// Estimated peak memory (bytes), including fluid that emitters will add over `duration`.
    pub fn memory_estimate(&self, duration: f64) -> u64 {
        let dx = self.config.spacing as f64;
        let emitted: f64 = self
            .emitters
            .iter()
            .map(|e| {
                let active = (e.stop.min(duration) - e.start).max(0.0);
                std::f64::consts::PI * (e.radius as f64).powi(2) * e.speed as f64 * active
                    / dx.powi(3)
            })
            .sum();
        (self.counts().total() + emitted as u64) * BYTES_PER_PARTICLE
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
        let need = self.memory_estimate(duration);
        if need > available {
            return Err(SpawnError::TooLarge {
                particles: self.counts().total(),
                needed_mib: need >> 20,
                available_mib: available >> 20,
            });
        }
        Ok(())
    }

    /// Spawns everything into a world that has the plugin installed (replaces its config).
    pub fn spawn_into(&self, world: &mut World) {
        *world.resource_mut::<SphConfig>() = self.config.clone();
        for (pts, v) in &self.fluid {
            spawn_fluid(world, pts, *v);
        }
        let wall_mass = self.config.nominal_fluid_mass();
        for (name, pts, m) in &self.boundaries {
            let body = spawn_body(world, name, Phase::Boundary, pts, wall_mass, |_, _| {});
            if let Some(m) = m {
                world.entity_mut(body).insert(m.clone());
            }
        }
        let v0 = self.config.nominal_volume();
        let rho_f = self.config.fluid.rest_density as f64;
        for b in &self.porous {
            let mat = &self.porous_materials[b.material as usize].1;
            let m_solid = mat.solid_density * v0;
            // m^p = S ρ_f φ0 V with the rest volume V = dx³ that the porous stage gives every
            // particle (not the fluid's lattice volume v0 ≈ 0.98 dx³: with it a body set to
            // S = 1 starts at S = 0.983, and a fixed reservoir then sucks with P^c > 0).
            let pore_rest_volume = (self.config.spacing as f64).powi(3);
            let m_p = b.saturation * rho_f * mat.porosity * pore_rest_volume;
            let body = spawn_body(world, &b.name, Phase::Porous, &b.points, m_solid, |e, k| {
                e.insert((
                    Porous {
                        material: b.material,
                        fixed: b.fixed,
                        water_level: b.water_level,
                        rest_solid_density: 0.0,
                        seep_pending: 0.0,
                        fixed_given: 0.0,
                        permeability: b.permeability[k],
                    },
                    AbsorbedMass(m_p),
                    Saturation(b.saturation as f32),
                ));
            });
            if let Some(m) = &b.motion {
                world.entity_mut(body).insert(m.clone());
            }
        }
        if !self.porous.is_empty() {
            let mut pf = world.resource_mut::<PorousFlow>();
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
        }
        for e in &self.emitters {
            world.spawn(e.clone());
        }
        for s in &self.sinks {
            world.spawn(*s);
        }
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
