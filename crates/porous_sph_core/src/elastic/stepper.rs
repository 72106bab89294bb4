//! Test-support time stepper (hidden from the documentation): symplectic Euler
//! v ← v + Δt f(x)/m, x ← x + Δt v, with positions and velocities kept in f64 (a 0.2 m plate
//! moving 1e-5 m a step would lose 1e-3 of each step to f32 rounding) and handed to the
//! f32 force pass each step. Symplectic Euler conserves linear and angular momentum exactly
//! for forces with zero sum and zero torque, and energy to O(Δt) without drift.

use super::clamp::ClampMirror;
use super::forces::{clamped_elastic_forces, elastic_forces, ElasticError, ElasticScratch};
use super::material::ElasticMaterial;
use super::rest::RestState;
use glam::{DVec3, Vec3A};

/// A kinematic constraint on one particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Constraint {
    /// Free.
    Free,
    /// Position fixed (velocity zero).
    Fixed,
    /// One coordinate (axis 0, 1, 2) prescribed by the caller, the others free.
    Axis(usize),
}

/// Symplectic Euler stepper over one rest state.
#[derive(Debug, Clone)]
pub struct Stepper {
    /// Positions (m).
    pub pos: Vec<DVec3>,
    /// Velocities (m/s).
    pub vel: Vec<DVec3>,
    /// Masses ρ V0 (kg).
    pub mass: Vec<f64>,
    /// Per-particle constraint.
    pub constraint: Vec<Constraint>,
    /// Body acceleration (m/s²).
    pub gravity: DVec3,
    /// Velocity drag rate (1/s) for dynamic relaxation: v ← v / (1 + drag Δt). 0 = none.
    pub drag: f64,
    /// Ghost displacements of the fixed particles that impose a clamp's face (see
    /// [`ClampMirror`]); `None`: fixed particles stay at their positions.
    pub mirror: Option<ClampMirror>,
    /// Elastic forces of the last step (N).
    pub forces: Vec<Vec3A>,
    /// Scratch of the force pass.
    pub scratch: ElasticScratch,
    /// Elapsed time (s).
    pub time: f64,
    pos32: Vec<Vec3A>,
    vel32: Vec<Vec3A>,
}

impl Stepper {
    /// A stepper at positions `pos` (m), at rest, with masses `density` × V0.
    pub fn new(rest: &RestState, pos: &[Vec3A], density: f64) -> Self {
        let n = rest.len();
        Self {
            pos: pos.iter().map(|p| p.as_dvec3()).collect(),
            vel: vec![DVec3::ZERO; n],
            mass: rest.volume.iter().map(|v| v * density).collect(),
            constraint: vec![Constraint::Free; n],
            gravity: DVec3::ZERO,
            drag: 0.0,
            mirror: None,
            forces: vec![Vec3A::ZERO; n],
            scratch: ElasticScratch::default(),
            time: 0.0,
            pos32: Vec::new(),
            vel32: Vec::new(),
        }
    }

    /// Evaluates the elastic forces at the current state into `self.forces`.
    pub fn eval_forces(
        &mut self,
        rest: &RestState,
        mat: &ElasticMaterial,
    ) -> Result<(), ElasticError> {
        let per = rest.periodic;
        self.pos32.clear();
        self.pos32
            .extend(self.pos.iter().map(|p| per.wrap(p.as_vec3a())));
        self.vel32.clear();
        self.vel32.extend(self.vel.iter().map(|v| v.as_vec3a()));
        if let Some(m) = &self.mirror {
            return clamped_elastic_forces(
                rest,
                mat,
                m,
                &mut self.pos32,
                &mut self.vel32,
                &mut self.scratch,
                &mut self.forces,
            );
        }
        elastic_forces(
            rest,
            mat,
            &self.pos32,
            &self.vel32,
            &mut self.scratch,
            &mut self.forces,
        )
    }

    /// One step of length `dt` (s).
    pub fn step(
        &mut self,
        rest: &RestState,
        mat: &ElasticMaterial,
        dt: f64,
    ) -> Result<(), ElasticError> {
        self.eval_forces(rest, mat)?;
        let damp = 1.0 / (1.0 + self.drag * dt);
        for i in 0..self.pos.len() {
            let a = self.forces[i].as_dvec3() / self.mass[i] + self.gravity;
            let mut v = (self.vel[i] + a * dt) * damp;
            match self.constraint[i] {
                Constraint::Free => {}
                Constraint::Fixed => v = DVec3::ZERO,
                Constraint::Axis(k) => v[k] = 0.0,
            }
            self.vel[i] = v;
            self.pos[i] += v * dt;
        }
        self.time += dt;
        Ok(())
    }

    /// Total linear momentum Σ m v (kg m/s), in index order.
    pub fn momentum(&self) -> DVec3 {
        self.vel.iter().zip(&self.mass).map(|(v, m)| *v * *m).sum()
    }

    /// Total angular momentum Σ m x × v about the origin (kg m²/s), in index order.
    pub fn angular_momentum(&self) -> DVec3 {
        (0..self.pos.len())
            .map(|i| self.pos[i].cross(self.vel[i]) * self.mass[i])
            .sum()
    }

    /// Kinetic energy ½ Σ m |v|² (J).
    pub fn kinetic_energy(&self) -> f64 {
        self.vel
            .iter()
            .zip(&self.mass)
            .map(|(v, m)| 0.5 * m * v.length_squared())
            .sum()
    }
}
