//! Weakly compressible SPH (WCSPH) for the free liquid and its walls.
//!
//! Citation keys: [BT07] Becker & Teschner 2007 (Tait EOS, cohesion); [Mon92]/[Mon05] Monaghan
//! (artificial viscosity); [MFZ97] Morris, Fox & Zhu 1997 (laminar viscosity); [AIS12] Akinci et
//! al. 2012 (boundary particle volumes); [AHA12] Adami, Hu & Adams 2012 (wall pressure and
//! velocity extrapolation); [LXSR12], [SCMZ17] particle shifting (see [`shifting`]).

pub mod boundary;
pub mod density;
pub mod eos;
pub mod forces;
pub mod incompressible;
pub mod shifting;

use glam::Vec3A;
use serde::{Deserialize, Serialize};

pub use eos::Eos;
pub use incompressible::IncompressibleSettings;
pub use shifting::Shifting;

/// Parameters of the liquid and its interaction with walls.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FluidParams {
    /// Rest density ρ0 (kg/m³). Default 1000, range [1, 1e5].
    pub rest_density: f32,
    /// Numerical speed of sound c (m/s); default 20; at least 10× the largest expected speed.
    pub sound_speed: f32,
    /// Equation of state.
    pub eos: Eos,
    /// Monaghan artificial viscosity α (dimensionless). Default 0.02, range [0, 1].
    pub artificial_viscosity: f32,
    /// Kinematic viscosity ν for the Morris laminar term (m²/s). Default 0, range [0, 10].
    pub kinematic_viscosity: f32,
    /// Becker–Teschner cohesion coefficient κ (1/s²), a_i = −κ Σ_j V_j x_ij W_ij. Default 0.
    pub cohesion: f32,
    /// Artificial viscosity α against walls (dimensionless). Default 0.
    pub boundary_friction: f32,
    /// No-slip walls: the laminar term acts against walls with the extrapolated wall velocity.
    pub no_slip: bool,
    /// Clamp negative pressures to zero (free-surface flows; avoids tensile clumping).
    pub clamp_negative_pressure: bool,
    /// Background pressure p_b (Pa) added to the EOS pressure, for confined flows without a
    /// free surface (e.g. Taylor–Green; Adami, Hu & Adams 2013). Default 0.
    pub background_pressure: f32,
    /// Gravity (m/s²).
    pub gravity: Vec3A,
    /// The lattice factor κ ([`crate::Kernel::laplacian_lattice_factor`]): on a cubic lattice
    /// at h = 1.2 dx both the SPH gradient (Σ_j V_j x_ij ⊗ ∇_iW_ij = −κ I) and the Brookshaw /
    /// Morris Laplacian are κ = 0.968 of the exact operators, so a still column carried a
    /// pressure 3–5 % above ρ g (H − z) and a Poiseuille profile ran 4 % fast. Pressure and
    /// laminar viscous accelerations are divided by κ; 1 disables the correction.
    pub lattice_factor: f32,
    /// Particle shifting after each drift ([`shifting::shift_particles`]); `None` (the
    /// default) disables it and the pass is not run at all. Disabled at a free surface and
    /// tangential next to it, but not energy-neutral: on the T2 dam break it added 1.6 % of the
    /// energy by T = 1.15, so it is meant for confined flows (Taylor–Green) for now.
    pub shifting: Option<Shifting>,
    /// How pressure is found: the Tait equation of state (weakly compressible, the default) or
    /// the incompressible pressure solve of [`incompressible`].
    pub pressure_solver: PressureSolver,
}

/// How the fluid's pressure is found.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum PressureSolver {
    /// Weakly compressible: p from the density by [`FluidParams::eos`]; Δt resolves sound
    /// (Δt ≤ λ h/(c + |v|)).
    #[default]
    Wcsph,
    /// Incompressible ([`incompressible`]): p from a pressure Poisson solve that brings the
    /// density predicted at the end of the step to ρ0; Δt ≤ λ h/|v| (no sound speed). The
    /// sound speed then only scales the artificial viscosity.
    Incompressible(IncompressibleSettings),
}

impl PressureSolver {
    /// True for the weakly compressible solver.
    pub fn is_wcsph(&self) -> bool {
        matches!(self, Self::Wcsph)
    }
}

impl Default for FluidParams {
    fn default() -> Self {
        Self {
            rest_density: 1000.0,
            sound_speed: 20.0,
            eos: Eos::Tait { gamma: 7.0 },
            artificial_viscosity: 0.02,
            kinematic_viscosity: 0.0,
            cohesion: 0.0,
            boundary_friction: 0.0,
            no_slip: false,
            clamp_negative_pressure: true,
            background_pressure: 0.0,
            gravity: Vec3A::new(0.0, 0.0, -9.81),
            lattice_factor: 1.0,
            shifting: None,
            pressure_solver: PressureSolver::Wcsph,
        }
    }
}

/// Σ m e(ρ) over the fluid particles of `p` (J): the compression energy of the weakly
/// compressible fluid ([`Eos::internal_energy`] with `fp`'s law, sound speed, background
/// pressure and clamping). Summed in index order (deterministic). Zero with the incompressible
/// solver: its pressure is a constraint force that does no work on an incompressible flow, and
/// there is no equation of state to store energy in.
pub fn internal_energy(p: &crate::state::ParticleArrays, fp: &FluidParams) -> f64 {
    if !fp.pressure_solver.is_wcsph() {
        return 0.0;
    }
    (0..p.len())
        .filter(|&i| p.phase[i] == crate::Phase::Fluid && p.density[i] > 0.0)
        .map(|i| {
            p.mass[i]
                * fp.eos.internal_energy(
                    p.density[i] as f64,
                    fp.rest_density as f64,
                    fp.sound_speed as f64,
                    fp.background_pressure as f64,
                    fp.clamp_negative_pressure,
                )
        })
        .sum()
}

/// Softening of 1/r² terms, as a fraction of h² (the classic 0.01 h² of [Mon92]).
pub const R2_SOFTENING: f32 = 0.01;
