//! Serde types of the RON scene schema, version 1.
//!
//! Every struct rejects unknown fields. Fields marked "required" must appear in the file; every
//! other field has the default given in its documentation. The ranges stated here are checked
//! after parsing; a value outside its range is an error, never silently clamped.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The scene schema version this build reads and writes.
pub const SCENE_VERSION: u32 = 1;

/// A whole simulation scene: what to simulate, for how long, how, and what to write.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Schema version. Required; must be [`SCENE_VERSION`] (1).
    pub version: u32,
    /// Name of the scene, used in reports and output. Required; must not be empty.
    pub name: String,
    /// Simulated time span in seconds. Required; in (0, 1e5] s.
    pub duration: f64,
    /// Output frames per simulated second, in 1/s. Default 30; in (0, 1e4].
    #[serde(default = "default_frame_rate")]
    pub frame_rate: f64,
    /// Particle spacing dx in metres (distance between neighbouring particles when sampled).
    /// Required; in [1e-5, 10] m.
    pub spacing: f64,
    /// Gravitational acceleration in m/s². Default (0, 0, -9.81); finite, |g| ≤ 1000 m/s².
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// Gravity is ramped in from zero over this many seconds with ½(sin((t/T − ½)π) + 1)
    /// (docs/validation.md T1: a column released from its lattice starts without an impulse).
    /// Default 0 (gravity from the start); in [0, duration].
    #[serde(default)]
    pub gravity_ramp: f64,
    /// Solver settings. Default: every [`Solver`] field at its default.
    #[serde(default)]
    pub solver: Solver,
    /// The free liquid. Default: water at every [`FluidMaterial`] default.
    #[serde(default)]
    pub fluid: FluidMaterial,
    /// Named materials that bodies refer to by name. Default empty; names must not be empty.
    #[serde(default)]
    pub materials: BTreeMap<String, Material>,
    /// Blocks of free liquid present at t = 0. Default empty.
    #[serde(default)]
    pub fluid_blocks: Vec<FluidBlock>,
    /// Bodies made of a material (sponges, porous slabs). Default empty; names unique.
    #[serde(default)]
    pub bodies: Vec<Body>,
    /// Static or scripted boundaries (tanks, walls, funnels). Default empty.
    #[serde(default)]
    pub boundaries: Vec<Boundary>,
    /// Nozzles that spawn liquid during the run. Default empty; names unique when given.
    #[serde(default)]
    pub emitters: Vec<Emitter>,
    /// Regions that remove liquid and count it as outflow. Default empty; names unique when given.
    #[serde(default)]
    pub sinks: Vec<Sink>,
    /// Simulation domain. Default `None`: unbounded.
    #[serde(default)]
    pub domain: Option<Domain>,
    /// What the run writes. Default: every [`Output`] field at its default.
    #[serde(default)]
    pub output: Output,
    /// Where the scene was read from (not part of the file): locates the errors found when
    /// the scene is built (a shape that samples to nothing, the memory refusal). Set by
    /// [`parse_scene`](super::parse_scene); comparisons ignore it.
    #[serde(skip)]
    pub origin: super::SceneOrigin,
}

fn default_frame_rate() -> f64 {
    30.0
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// Solver settings: kernel, equation of state, time stepping and the porous-flow model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Solver {
    /// Smoothing kernel. Default [`KernelChoice::WendlandC2`].
    pub kernel: KernelChoice,
    /// Smoothing length over spacing, h / dx (dimensionless; the support radius is 2h).
    /// Default 1.2; in [0.8, 3].
    pub smoothing_ratio: f64,
    /// Speed of sound c of the weakly compressible liquid, in m/s. Default 0 = automatic
    /// (the loader uses 10 √(2 g H) with H the initial liquid height); otherwise in (0, 1e4] m/s.
    pub sound_speed: f64,
    /// Equation of state of the liquid. Default `Tait(gamma: 7)`.
    pub eos: Eos,
    /// CFL factor of the adaptive time step (dimensionless). Default 0.4; in (0, 1].
    pub cfl: f64,
    /// Largest fluid time step in seconds. Default 1e-3 s; finite and > 0.
    pub max_dt: f64,
    /// Neighbour search method. Default [`NeighborSearch::Grid`].
    pub neighbor_search: NeighborSearch,
    /// Clamp negative liquid pressure to zero (avoids tensile instability). Default `true`.
    pub clamp_negative_pressure: bool,
    /// Porous-flow model. Default [`DiffusionModel::Darcy`].
    pub diffusion_model: DiffusionModel,
    /// Time step of the implicit porous solve, in seconds. Default 1e-3 s; in (0, 1] s.
    pub porous_dt: f64,
    /// Fraction of its nominal volume below which a shrinking fluid particle is removed
    /// (its remainder is placed into neighbours). Default 0.01; in (0, 0.5].
    pub volume_floor: f64,
    /// How the smoothing length of a shrinking fluid particle evolves.
    /// Default [`ShrinkPolicy::KeepNominalH`].
    pub shrink: ShrinkPolicy,
    /// Seed of every random choice (emission sampling). Default 0; any `u64`.
    pub seed: u64,
    /// Particle shifting after each drift. Default [`ParticleShifting::Off`]; turn it on for
    /// confined shear flows that plain WCSPH cannot hold (Taylor–Green).
    pub particle_shifting: ParticleShifting,
    /// How the liquid's pressure is found. Default [`PressureSolver::Wcsph`].
    pub pressure_solver: PressureSolver,
}

impl Default for Solver {
    fn default() -> Self {
        Self {
            kernel: KernelChoice::default(),
            smoothing_ratio: 1.2,
            sound_speed: 0.0,
            eos: Eos::default(),
            cfl: 0.4,
            max_dt: 1e-3,
            neighbor_search: NeighborSearch::default(),
            clamp_negative_pressure: true,
            diffusion_model: DiffusionModel::default(),
            porous_dt: 1e-3,
            volume_floor: 0.01,
            shrink: ShrinkPolicy::default(),
            seed: 0,
            particle_shifting: ParticleShifting::default(),
            pressure_solver: PressureSolver::default(),
        }
    }
}

/// Smoothing kernel, written as a bare variant name (`kernel: CubicSpline`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum KernelChoice {
    /// Monaghan's cubic B-spline (M4).
    CubicSpline,
    /// Wendland's C2 kernel (no pairing instability). The default.
    #[default]
    WendlandC2,
}

/// Equation of state of the weakly compressible liquid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Eos {
    /// Tait: p = ρ0 c² / γ ((ρ/ρ0)^γ − 1). Written `Tait()` or `Tait(gamma: 7)`. The default.
    Tait {
        /// Exponent γ (dimensionless). Default 7; in [1, 10].
        #[serde(default = "default_tait_gamma")]
        gamma: f64,
    },
    /// Linear: p = c² (ρ − ρ0). Written `Linear`.
    Linear,
}

impl Default for Eos {
    fn default() -> Self {
        Self::Tait {
            gamma: default_tait_gamma(),
        }
    }
}

fn default_tait_gamma() -> f64 {
    7.0
}

/// Neighbour search method, written as a bare variant name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum NeighborSearch {
    /// Uniform grid with a counting sort by cell. The default.
    #[default]
    Grid,
    /// k-d tree.
    KdTree,
    /// All pairs (small scenes and tests only).
    BruteForce,
}

/// Porous-flow model (see `docs/design.md` §3 "Two porous-flow models").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum DiffusionModel {
    /// Two-point Darcy flux of one potential per particle, implicit in time. The default.
    #[default]
    Darcy,
    /// The paper's Eq 3, 7–9 as printed, explicit.
    Paper,
}

/// How the smoothing length of a fluid particle that loses mass evolves.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ShrinkPolicy {
    /// Keep the nominal h; only mass and volume shrink. Written `KeepNominalH`. The default.
    #[default]
    KeepNominalH,
    /// Shrink h with the volume, but not below `min_ratio` × the nominal h.
    /// Written `ClampH(min_ratio: 0.5)`.
    ClampH {
        /// Smallest h over the nominal h (dimensionless). Default 0.5; in [0.1, 1].
        #[serde(default = "default_min_ratio")]
        min_ratio: f64,
    },
}

fn default_min_ratio() -> f64 {
    0.5
}

/// Particle shifting (`porous_sph_core::fluid::shifting`): δ+-SPH Fickian shifting of Sun et
/// al. 2017 with the velocity corrected to the shifted position (Lind et al. 2012), disabled
/// at a free surface and tangential next to it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ParticleShifting {
    /// No shifting: plain WCSPH. Written `Off`. The default.
    #[default]
    Off,
    /// δ+-SPH shifting with diffusion coefficient D = 4 Ma c Δt h.
    /// Written `DeltaPlus(mach: 0.1)` or `DeltaPlus()`.
    DeltaPlus {
        /// Reference Mach number U/c of the flow (dimensionless). Default 0.1; in (0, 1].
        #[serde(default = "default_shifting_mach")]
        mach: f64,
    },
}

fn default_shifting_mach() -> f64 {
    0.1
}

/// How the liquid's pressure is found.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum PressureSolver {
    /// Weakly compressible SPH: pressure from the equation of state `eos`, the time step
    /// resolves the speed of sound. Written `Wcsph`. The default.
    #[default]
    Wcsph,
    /// Incompressible: each step solves for the pressure that brings the density predicted
    /// at its end to the rest density (a pressure Poisson equation by conjugate gradients,
    /// then relaxation sweeps on the SPH divergence of the SPH pressure gradient); the time
    /// step follows the flow speed only (`sound_speed` then only scales the artificial
    /// viscosity) up to `max_dt`. Written `Incompressible(tolerance: 0.001)` or
    /// `Incompressible()`.
    Incompressible {
        /// Mean predicted compression at which the solve stops (dimensionless). Default 1e-3
        /// (0.1 %); in (0, 0.1].
        #[serde(default = "default_incompressible_tolerance")]
        tolerance: f64,
        /// Conjugate-gradient iterations at most per step. Default 1000; in 1..=10000.
        #[serde(default = "default_incompressible_iterations")]
        max_iterations: u32,
        /// Relaxation sweeps on the consistent operator after the Poisson solve. Default 3; in
        /// 0..=50.
        #[serde(default = "default_consistency_sweeps")]
        consistency_sweeps: u32,
    },
}

fn default_incompressible_tolerance() -> f64 {
    1e-3
}

fn default_incompressible_iterations() -> u32 {
    1000
}

fn default_consistency_sweeps() -> u32 {
    3
}

/// The free liquid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FluidMaterial {
    /// Rest density ρ0 in kg/m³. Default 1000; in [1, 1e5] kg/m³.
    pub density: f64,
    /// Monaghan artificial viscosity α (dimensionless). Default 0.02; in [0, 1].
    pub artificial_viscosity: f64,
    /// Kinematic viscosity ν of the laminar (Morris) term, in m²/s. Default 0 (off);
    /// in [0, 10] m²/s.
    pub kinematic_viscosity: f64,
    /// Becker–Teschner cohesion coefficient, in 1/s². Default 0 (off); in [0, 1e6] 1/s².
    pub cohesion: f64,
    /// Artificial viscosity α against walls (dimensionless). Default 0; in [0, 1].
    pub boundary_friction: f64,
    /// Apply the laminar viscosity against walls too (no-slip walls). Default `false`.
    pub no_slip: bool,
    /// Background pressure p_b added to the equation of state (Pa), for confined flows without
    /// a free surface (Taylor–Green). Default 0; range [0, 1e9].
    #[serde(default)]
    pub background_pressure: f64,
}

impl Default for FluidMaterial {
    fn default() -> Self {
        Self {
            density: 1000.0,
            artificial_viscosity: 0.02,
            kinematic_viscosity: 0.0,
            cohesion: 0.0,
            boundary_friction: 0.0,
            no_slip: false,
            background_pressure: 0.0,
        }
    }
}

/// A named material that bodies refer to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Material {
    /// A porous skeleton that absorbs and releases liquid (\[LAD08\]), rigid unless it has
    /// `elastic` parameters.
    /// Written `Porous(porosity: 0.7, permeability: Isotropic(1e-9))`.
    Porous(PorousMaterial),
    /// An impermeable SPH elastic solid (free dynamics, contacts, two-way coupled with the
    /// liquid). Written `Elastic(youngs_modulus: 1e5, poisson_ratio: 0.3, density: 500)`.
    Elastic(Elasticity),
}

/// Elastic parameters of a material (corotated SPH elasticity, docs/design.md §2.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Elasticity {
    /// Young's modulus E in Pa. Required; in (0, 1e13] Pa.
    pub youngs_modulus: f64,
    /// Poisson's ratio ν (dimensionless). Default 0.3; in (−1, 0.5) exclusive.
    #[serde(default = "default_poisson_ratio")]
    pub poisson_ratio: f64,
    /// Density of the solid in kg/m³. Default 1000; in [1, 1e5] kg/m³. Not allowed in a
    /// porous material, whose dry density is its `solid_density`.
    #[serde(default)]
    pub density: Option<f64>,
    /// Kelvin–Voigt viscosity η on the strain rate, in Pa·s. Default 0; finite and ≥ 0.
    #[serde(default)]
    pub damping: f64,
    /// Constitutive law. Default `Corotated`.
    #[serde(default)]
    pub model: ElasticLaw,
    /// Hourglass-control coefficient (Ganzenmüller 2015, dimensionless). Default 1
    /// (`DEFAULT_HOURGLASS`); in [0, 100].
    #[serde(default = "default_hourglass")]
    pub hourglass: f64,
    /// Reconstruction of the deformation gradient. Default `Linear` (Bonet–Lok).
    #[serde(default)]
    pub correction: Correction,
    /// Young's modulus when saturated, in Pa: a porous skeleton's modulus goes linearly from
    /// `youngs_modulus` (dry) to this (S = 1), ν unchanged ([LAD08] §7). Default `None` (no
    /// change); in (0, 1e13] Pa; only in a porous material's `elastic`.
    #[serde(default)]
    pub wet_youngs_modulus: Option<f64>,
}

fn default_poisson_ratio() -> f64 {
    porous_sph_core::elastic::material::DEFAULT_POISSON_RATIO
}
fn default_hourglass() -> f64 {
    porous_sph_core::elastic::material::DEFAULT_HOURGLASS
}

/// Constitutive law of an elastic material.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ElasticLaw {
    /// Corotated linear elasticity (small strains at any rotation).
    #[default]
    Corotated,
    /// Compressible Neo-Hookean (large compression; a particle with det F ≤ 0 stops the run).
    NeoHookean,
}

/// Deformation-gradient reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Correction {
    /// Bonet–Lok kernel-gradient correction (exact for linear fields).
    #[default]
    Linear,
    /// Quadratic moving-least-squares fit (exact for bending; needs a smaller Δt in bodies
    /// with corners).
    Quadratic,
}

/// Parameters of a porous material (\[LAD08\] §3 and §6; symbols as in `docs/design.md` §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PorousMaterial {
    /// Rest porosity φ0, the pore fraction of the volume (dimensionless). Required;
    /// in (0, 1) exclusive.
    pub porosity: f64,
    /// Permeability K. Required; see [`Permeability`] for its range.
    pub permeability: Permeability,
    /// Capillary pressure scale k_c of Eq 4, in Pa. Default 15000 Pa; in [0, 1e8] Pa.
    #[serde(default = "default_capillary_pressure")]
    pub capillary_pressure: f64,
    /// Capillary exponent α of Eq 4 (dimensionless). Default 0.1; in (0, 1].
    #[serde(default = "default_capillary_alpha")]
    pub capillary_alpha: f64,
    /// Relative-permeability exponent β of Eq 9, k_r = S^β (dimensionless). Default 7; in (0, 50].
    #[serde(default = "default_beta")]
    pub beta: f64,
    /// Pore pressure stiffness k_p of Eq 6, in Pa. Default 5e4 Pa; finite and ≥ 0.
    #[serde(default = "default_pore_pressure")]
    pub pore_pressure: f64,
    /// Pore pressure exponent γ of Eq 6 (dimensionless). Default 7; in [1, 10].
    #[serde(default = "default_pore_gamma")]
    pub pore_gamma: f64,
    /// Effective-stress factor η of Eq 12 (dimensionless). Default 1; in [0, 1].
    #[serde(default = "default_eta")]
    pub eta: f64,
    /// Wet darkening δ of Eq 13 (dimensionless). Default 0.5; in (0, 1) exclusive.
    #[serde(default = "default_darkening")]
    pub darkening: f64,
    /// Dynamic viscosity μ of the liquid in the pores (Eq 7), in Pa·s. Default 1e-3 Pa·s
    /// (water); in (0, 1e3] Pa·s.
    #[serde(default = "default_liquid_viscosity")]
    pub liquid_viscosity: f64,
    /// Rest density of the dry skeleton ρ^s_0, in kg/m³. Default 100 kg/m³; in (0, 1e5] kg/m³.
    #[serde(default = "default_solid_density")]
    pub solid_density: f64,
    /// Elastic parameters: the body deforms (free dynamics) and its porosity follows
    /// (Eq 5, recomputed every substep). Default `None`: a rigid skeleton.
    #[serde(default)]
    pub elastic: Option<Elasticity>,
}

fn default_capillary_pressure() -> f64 {
    15_000.0
}
fn default_capillary_alpha() -> f64 {
    0.1
}
fn default_beta() -> f64 {
    7.0
}
fn default_pore_pressure() -> f64 {
    5e4
}
fn default_pore_gamma() -> f64 {
    7.0
}
fn default_eta() -> f64 {
    1.0
}
fn default_darkening() -> f64 {
    0.5
}
fn default_liquid_viscosity() -> f64 {
    1e-3
}
fn default_solid_density() -> f64 {
    100.0
}

/// Intrinsic permeability K of a porous material, in m².
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Permeability {
    /// The same permeability in every direction, in m². Written `Isotropic(1e-9)`;
    /// in (0, 1e-3] m².
    Isotropic(f64),
    /// An anisotropic, symmetric positive definite tensor K = Σ_a k_a a aᵀ, given by its
    /// principal values and axes. Written
    /// `Tensor(principal: (1e-9, 1e-9, 1e-10), axes: ((1, 0, 0), (0, 1, 0), (0, 0, 1)))`.
    Tensor {
        /// Principal permeabilities k_a in m², one per axis. Required; each in (0, 1e-3] m²
        /// (positive definite).
        principal: [f64; 3],
        /// Principal axes, one per row. Required; orthonormal within 1e-6.
        axes: [[f64; 3]; 3],
    },
}

impl Permeability {
    /// The permeability tensor K = Σ_a k_a a aᵀ in m² (k I for an isotropic permeability).
    #[must_use]
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        match self {
            Self::Isotropic(k) => [[*k, 0.0, 0.0], [0.0, *k, 0.0], [0.0, 0.0, *k]],
            Self::Tensor { principal, axes } => {
                let mut m = [[0.0; 3]; 3];
                for (k, a) in principal.iter().zip(axes) {
                    for (row, ai) in m.iter_mut().zip(a) {
                        for (cell, aj) in row.iter_mut().zip(a) {
                            *cell += k * ai * aj;
                        }
                    }
                }
                m
            }
        }
    }

    /// The permeability along a direction, nᵀ K n in m², for a unit vector `unit`.
    #[must_use]
    pub fn along(&self, unit: [f64; 3]) -> f64 {
        let m = self.matrix();
        let mut sum = 0.0;
        for (row, ni) in m.iter().zip(unit) {
            for (cell, nj) in row.iter().zip(unit) {
                sum += ni * cell * nj;
            }
        }
        sum
    }
}

/// A solid shape in world coordinates (metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Shape {
    /// Axis-aligned box. Written `Box(min: (0, 0, 0), max: (1, 1, 1))`.
    Box {
        /// Lower corner in m. Required; finite, < `max` on every axis.
        min: [f64; 3],
        /// Upper corner in m. Required; finite.
        max: [f64; 3],
    },
    /// Ball. Written `Sphere(center: (0, 0, 0), radius: 0.1)`.
    Sphere {
        /// Centre in m. Required; finite.
        center: [f64; 3],
        /// Radius in m. Required; finite and > 0.
        radius: f64,
    },
    /// Solid circular cylinder from `base` to `base + axis`.
    /// Written `Cylinder(base: (0, 0, 0), axis: (0, 0, 0.1), radius: 0.02)`.
    Cylinder {
        /// Centre of the base disc in m. Required; finite.
        base: [f64; 3],
        /// Axis direction times length, in m. Required; finite and non-zero.
        axis: [f64; 3],
        /// Radius in m. Required; finite and > 0.
        radius: f64,
    },
    /// Closed triangle mesh from an OBJ file, filled with particles.
    /// Written `Mesh(path: "meshes/bunny.obj", scale: 0.01)`.
    Mesh {
        /// OBJ file, relative to the scene file's directory (made absolute or
        /// scene-relative by [`load_scene`](super::load_scene), which checks that it exists).
        /// Required; must not be empty.
        path: String,
        /// Uniform scale applied to the mesh coordinates (dimensionless). Default 1;
        /// finite and > 0.
        #[serde(default = "default_scale")]
        scale: f64,
        /// Translation applied after scaling, in m. Default (0, 0, 0); finite.
        #[serde(default)]
        offset: [f64; 3],
    },
}

fn default_scale() -> f64 {
    1.0
}

/// A body: a shape made of a named material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// Name, used in metrics. Required; non-empty and unique among bodies.
    pub name: String,
    /// Shape sampled with particles at t = 0. Required.
    pub shape: Shape,
    /// Name of an entry of [`Scene::materials`]. Required.
    pub material: String,
    /// Initial saturation S (dimensionless). Default 0; in [0, 1].
    #[serde(default)]
    pub saturation: f64,
    /// Initial velocity in m/s. Default (0, 0, 0); finite. A rigid (non-elastic) body with a
    /// velocity moves with it (kinematic); an elastic body starts with it.
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Initial angular velocity about the body's centroid, in rad/s. Default (0, 0, 0);
    /// finite; elastic bodies only.
    #[serde(default)]
    pub angular_velocity: [f64; 3],
    /// Scripted kinematic motion. Default `None`: the body stays where it is.
    #[serde(default)]
    pub motion: Option<Motion>,
    /// Regions of the body with their own permeability (later entries win where regions
    /// overlap). Default empty; names unique within the body when given.
    #[serde(default)]
    pub permeability_regions: Vec<PermeabilityRegion>,
    /// Particles keep their saturation (a reservoir or source). Default `false`.
    #[serde(default)]
    pub fixed_saturation: bool,
    /// Free-surface height (m, along −g) of the water the fixed particles stand for: their
    /// pore-water pressure is hydrostatic, P^w = ρ_f |g| (level − height), so every one of
    /// them has the potential Ψ = ρ_f |g| level of still water at that level (docs/design.md §3: a
    /// reservoir continuous with the body). Default `None`: P^w = 0. Needs
    /// `fixed_saturation: true` and saturation 1; finite.
    #[serde(default)]
    pub water_level: Option<f64>,
    /// Particles of a porous body inside this region keep their saturation (a drained face at
    /// P^w = 0, or a source), the rest of the body is free. Default `None`; porous bodies
    /// only, not with `fixed_saturation: true`.
    #[serde(default)]
    pub fixed_saturation_region: Option<Region>,
    /// Particles of an elastic body inside this region do not move (a clamped edge, a rigid
    /// base). Default `None`; elastic bodies only.
    #[serde(default)]
    pub clamped_region: Option<Region>,
    /// A surface load on an elastic body. Default `None`.
    #[serde(default)]
    pub load: Option<SurfaceLoad>,
}

/// A traction on the particles of an elastic body inside a box (each carries dx² of the
/// loaded face, which is right when the box holds one lattice layer of a flat face), ramped
/// linearly from zero.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceLoad {
    /// The loaded particles: a `Box(min: .., max: ..)` around one layer of the face.
    /// Required; a box.
    pub region: Region,
    /// Traction in Pa (force per area of face), e.g. (0, 0, -1000) for a pressure of 1 kPa
    /// on a top face. Required; finite, each component at most 1e9 Pa.
    pub traction: [f64; 3],
    /// Time over which the load rises linearly from 0 to its full value, in s. Default 0
    /// (applied at once); finite and ≥ 0.
    #[serde(default)]
    pub ramp_time: f64,
}

/// A part of a body with its own permeability.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PermeabilityRegion {
    /// Optional name, for reports. Default `None`; non-empty and unique within the body
    /// when given.
    #[serde(default)]
    pub name: Option<String>,
    /// Where the permeability applies. Required.
    pub region: Region,
    /// Permeability inside the region. Required; see [`Permeability`].
    pub permeability: Permeability,
}

/// A region of space (metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Region {
    /// Axis-aligned box. Written `Box(min: (0, 0, 0), max: (1, 1, 1))`.
    Box {
        /// Lower corner in m. Required; finite, < `max` on every axis.
        min: [f64; 3],
        /// Upper corner in m. Required; finite.
        max: [f64; 3],
    },
    /// Ball. Written `Sphere(center: (0, 0, 0), radius: 0.1)`.
    Sphere {
        /// Centre in m. Required; finite.
        center: [f64; 3],
        /// Radius in m. Required; finite and > 0.
        radius: f64,
    },
    /// Tube of the given radius swept along a polyline.
    /// Written `Path(points: [(0, 0, 0), (0.1, 0, 0)], radius: 0.01)`.
    Path {
        /// Polyline vertices in m. Required; at least 2, finite.
        points: Vec<[f64; 3]>,
        /// Tube radius in m. Required; finite and > 0.
        radius: f64,
    },
}

/// A block of free liquid present at t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidBlock {
    /// Shape filled with liquid particles. Required.
    pub shape: Shape,
    /// Initial velocity in m/s. Default (0, 0, 0); finite.
    #[serde(default)]
    pub velocity: [f64; 3],
}

/// A wall made of boundary particles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boundary {
    /// Geometry of the wall. Required.
    pub shape: BoundaryShape,
    /// Number of particle layers across the wall. Default 2; in 1..=6.
    #[serde(default = "default_layers")]
    pub layers: u32,
    /// Scripted kinematic motion. Default `None`: static.
    #[serde(default)]
    pub motion: Option<Motion>,
    /// Coulomb friction coefficient μ of the wall's surface against elastic bodies
    /// (dimensionless; a contact takes the smaller of its two surfaces'). Default `None`: the
    /// scene's contact friction (0.5, rubber-like foam). In [0, 10]. Written `friction: 0.1`.
    #[serde(default)]
    pub friction: Option<f64>,
}

fn default_layers() -> u32 {
    2
}

/// Geometry of a boundary (metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum BoundaryShape {
    /// A box tank: walls sampled outside the region, which stays free.
    /// Written `Container(min: (0, 0, 0), max: (1, 1, 1))`.
    Container {
        /// Lower inner corner in m. Required; finite, < `max` on every axis.
        min: [f64; 3],
        /// Upper inner corner in m. Required; finite.
        max: [f64; 3],
        /// Leave the top (+z) side open. Default `true`.
        #[serde(default = "default_open_top")]
        open_top: bool,
    },
    /// A filled solid obstacle. Written `Solid(shape: Sphere(center: (0, 0, 0), radius: 0.1))`.
    Solid {
        /// The solid's shape. Required.
        shape: Shape,
    },
    /// A square wall patch. Written `Plane(point: (0, 0, 0), normal: (0, 0, 1), half_extent: 1)`.
    Plane {
        /// A point on the plane (the patch centre), in m. Required; finite.
        point: [f64; 3],
        /// Normal pointing into the fluid side (normalised by the loader). Required;
        /// finite and non-zero.
        normal: [f64; 3],
        /// Half the side length of the square patch, in m. Required; finite and > 0.
        half_extent: f64,
    },
    /// A cone shell with its axis along −z, wide at the top.
    /// Written `Funnel(top_center: (0, 0, 1), top_radius: 0.2, bottom_radius: 0.02, height: 0.3)`.
    Funnel {
        /// Centre of the top opening, in m. Required; finite.
        top_center: [f64; 3],
        /// Radius of the top opening, in m. Required; finite and > 0.
        top_radius: f64,
        /// Radius of the bottom opening, in m. Required; in (0, `top_radius`] m.
        bottom_radius: f64,
        /// Height from the top to the bottom opening, in m. Required; finite and > 0.
        height: f64,
    },
}

fn default_open_top() -> bool {
    true
}

/// Scripted kinematic motion of a body or boundary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Motion {
    /// Constant velocity between `start` and `stop`.
    /// Written `Translate(velocity: (0, 0, -0.1), start: 1, stop: 2)`.
    Translate {
        /// Velocity in m/s. Required; finite.
        velocity: [f64; 3],
        /// Start time in s. Default 0; finite and ≥ 0.
        #[serde(default)]
        start: f64,
        /// Stop time in s. Default `None`: never stops; when given, finite and > `start`.
        #[serde(default)]
        stop: Option<f64>,
    },
    /// Constant angular velocity about an axis through `center`, between `start` and `stop`.
    /// Written `Rotate(center: (0, 0, 0), axis: (0, 0, 1), angular_velocity: 1)`.
    Rotate {
        /// A point on the rotation axis, in m. Required; finite.
        center: [f64; 3],
        /// Axis direction (normalised by the loader to unit length). Required; finite and
        /// non-zero.
        axis: [f64; 3],
        /// Angular velocity in rad/s (right-handed about `axis`). Required; finite.
        angular_velocity: f64,
        /// Start time in s. Default 0; finite and ≥ 0.
        #[serde(default)]
        start: f64,
        /// Stop time in s. Default `None`: never stops; when given, finite and > `start`.
        #[serde(default)]
        stop: Option<f64>,
    },
    /// Piecewise-linear path through positions at given times (held before the first and
    /// after the last). Written `Keyframes(times: [0, 1], positions: [(0, 0, 0), (0, 0, 0.1)])`.
    Keyframes {
        /// Key times in s. Required; at least 2, finite and strictly increasing.
        times: Vec<f64>,
        /// Displacement of the object at each key time, in m. Required; finite, as many as
        /// `times`.
        positions: Vec<[f64; 3]>,
    },
}

/// A nozzle that spawns liquid during the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Emitter {
    /// Optional name, for reports. Default `None`; non-empty and unique among emitters
    /// when given.
    #[serde(default)]
    pub name: Option<String>,
    /// Nozzle centre in m. Required; finite.
    pub position: [f64; 3],
    /// Jet direction (normalised by the loader to unit length). Required; finite and non-zero.
    pub direction: [f64; 3],
    /// Jet speed in m/s. Required; in (0, 200] m/s.
    pub speed: f64,
    /// Nozzle radius in m. Required; finite and > 0.
    pub radius: f64,
    /// Time the jet starts, in s. Default 0; finite and ≥ 0.
    #[serde(default)]
    pub start: f64,
    /// Time the jet stops, in s. Default `None`: runs to the end; when given, finite and
    /// > `start`.
    #[serde(default)]
    pub stop: Option<f64>,
}

/// An axis-aligned box that removes entering liquid and counts it as outflow.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sink {
    /// Optional name, for reports. Default `None`; non-empty and unique among sinks
    /// when given.
    #[serde(default)]
    pub name: Option<String>,
    /// Lower corner in m. Required; finite, < `max` on every axis.
    pub min: [f64; 3],
    /// Upper corner in m. Required; finite.
    pub max: [f64; 3],
}

/// The simulation domain: particles leaving a non-periodic side are removed and counted as
/// outflow; periodic sides wrap around.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower corner in m. Required; finite, < `max` on every axis.
    pub min: [f64; 3],
    /// Upper corner in m. Required; finite.
    pub max: [f64; 3],
    /// Periodicity per axis (x, y, z). Default (false, false, false).
    #[serde(default)]
    pub periodic: [bool; 3],
}

/// What a run writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Particle frame format. Default [`ExportFormat::Ply`].
    pub export: ExportFormat,
    /// Write PNG previews. Default `true`.
    pub preview: bool,
    /// Colouring of the previews. Default [`ColorBy::Auto`].
    pub color_by: ColorBy,
    /// Write every n-th frame (metrics are written for every frame). Default 1; ≥ 1.
    pub every: u32,
    /// Which particles the particle files hold. Default [`ParticleFilter::All`].
    pub only: ParticleFilter,
    /// Write surface meshes per frame: the fluid's reconstructed surface and each body's
    /// embedded mesh with wet colours (`surfaces/`). Default `false`.
    pub surface: bool,
    /// File format of the surface meshes. Default [`MeshFormat::Ply`].
    pub mesh_format: MeshFormat,
    /// Dry colour of the bodies' surfaces, sRGB components in [0, 1]. Default
    /// (0.85, 0.72, 0.45), a sponge's yellow.
    pub body_color: [f64; 3],
    /// Camera of the rendered frames and previews. Default: none (framed on the boundaries).
    pub camera: Option<Camera>,
    /// Section plane of the rendered frames and previews: what lies on the side its normal
    /// points to is cut away. Default: none.
    pub section: Option<Section>,
    /// Write a shaded picture of the surfaces per frame (`renders/`; implies `surface`).
    /// Default `false`.
    pub render: bool,
}

/// Default dry body colour (sRGB), a sponge's yellow.
pub const DEFAULT_BODY_COLOR: [f64; 3] = [0.85, 0.72, 0.45];

impl Default for Output {
    fn default() -> Self {
        Self {
            export: ExportFormat::default(),
            preview: true,
            color_by: ColorBy::default(),
            every: 1,
            only: ParticleFilter::default(),
            surface: false,
            mesh_format: MeshFormat::default(),
            body_color: DEFAULT_BODY_COLOR,
            camera: None,
            section: None,
            render: false,
        }
    }
}

/// Which particles the particle files hold, written as a bare variant name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ParticleFilter {
    /// Every particle. The default.
    #[default]
    All,
    /// Free liquid only.
    Fluid,
    /// Body particles only (porous, elastic, cloth, rigid; not walls, not fluid).
    Bodies,
}

/// Surface mesh file format, written as a bare variant name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum MeshFormat {
    /// Binary PLY with normals and sRGB vertex colours. The default.
    #[default]
    Ply,
    /// Wavefront OBJ (Z up) with `v x y z r g b` vertex colours.
    Obj,
    /// Both.
    Both,
}

/// A pinhole camera. Written `(position: (0.5, -1, 0.4), target: (0, 0, 0.1), fov: 40)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Eye position in m. Required; finite, away from `target`.
    pub position: [f64; 3],
    /// Point looked at, in m. Required; finite.
    pub target: [f64; 3],
    /// Vertical field of view in degrees. Default 40; in (0, 170].
    #[serde(default = "default_fov")]
    pub fov: f64,
}

fn default_fov() -> f64 {
    40.0
}

/// A section plane through `point` with normal `normal`: the half space the normal points
/// into is cut away. Written `(point: (0.05, 0.05, 0), normal: (0, -1, 0))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Section {
    /// A point of the plane in m. Required; finite.
    pub point: [f64; 3],
    /// Normal of the plane (any length). Required; finite and non-zero.
    pub normal: [f64; 3],
}

/// Particle frame format, written as a bare variant name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ExportFormat {
    /// Binary PLY. The default.
    #[default]
    Ply,
    /// Legacy binary VTK.
    Vtk,
    /// VTK XML unstructured grid (`.vtu`, read by ParaView and meshio) with a `particles.pvd`
    /// time series.
    Vtu,
    /// No particle frames.
    None,
}

/// Preview colouring, written as a bare variant name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ColorBy {
    /// Fluid by speed, bodies by saturation. The default.
    #[default]
    Auto,
    /// Every particle by speed.
    Speed,
    /// Every particle by kind.
    Kind,
    /// Every particle by saturation.
    Saturation,
}
