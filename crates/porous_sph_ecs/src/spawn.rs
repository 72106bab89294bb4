//! Spawning particles and bodies into a `World` (used by scene loaders, tests and hosts).
//!
//! One path for every fluid particle ([`fluid_bundle`]: initial fluid, emitters, requests,
//! emission) and one for every body ([`BodyBuilder`]).

use crate::components::*;
use crate::elastic_stage::ElasticBody;
use crate::porous_stage::PorousSettings;
use crate::resources::SphConfig;
use bevy_ecs::prelude::*;
use glam::{Vec3, Vec3A};
use porous_sph_core::Phase;

/// The components of one fluid particle (its id is assigned when it is spawned).
pub fn fluid_bundle(
    position: Vec3A,
    velocity: Vec3A,
    mass: f64,
    h: f32,
) -> (Fluid, Position, Velocity, Mass, SmoothingLength) {
    (
        Fluid,
        Position(Vec3::from(position)),
        Velocity(Vec3::from(velocity)),
        Mass(mass),
        SmoothingLength(h),
    )
}

/// Spawns free fluid particles at `points` with the nominal mass and smoothing length of
/// [`SphConfig`]. Returns their entities.
pub fn spawn_fluid(world: &mut World, points: &[Vec3A], velocity: Vec3) -> Vec<Entity> {
    let cfg = world.resource::<SphConfig>().clone();
    let (m, h) = (cfg.nominal_fluid_mass(), cfg.nominal_h());
    points
        .iter()
        .map(|p| world.spawn(fluid_bundle(*p, velocity.into(), m, h)).id())
        .collect()
}

/// A body refused by [`BodyBuilder::spawn`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BodyError {
    /// Fluid is not a body kind: spawn fluid with [`spawn_fluid`].
    #[error("body `{0}`: fluid particles are not a body; spawn them with spawn_fluid")]
    FluidBody(String),
    /// A porous body names a material that is not registered in `PorousSettings::materials`.
    #[error(
        "body `{name}`: porous material {material} is not registered \
         (PorousSettings has {registered} materials; push one to PorousSettings::materials first)"
    )]
    UnknownMaterial {
        /// Body name.
        name: String,
        /// The material index asked for.
        material: u16,
        /// Materials registered.
        registered: usize,
    },
    /// A value out of its physical range.
    #[error("body `{name}`: {what}")]
    OutOfRange {
        /// Body name.
        name: String,
        /// What is wrong.
        what: String,
    },
}

/// Builds a complete body of any kind and spawns it: the body entity, and per point a
/// particle with its kind marker, mass, smoothing length, dynamics, velocity and (porous)
/// absorbed mass, saturation and permeability from its material.
///
/// ```
/// use bevy_ecs::prelude::*;
/// use porous_sph_ecs::{install, BodyBuilder, PorousSettings, Saturation};
/// use porous_sph_core::porous::PorousMaterial;
/// use porous_sph_core::Phase;
/// use glam::Vec3A;
///
/// let mut world = World::new();
/// install(&mut world);
/// world.resource_mut::<PorousSettings>().materials.push(PorousMaterial::default());
/// let points: Vec<Vec3A> = (0..8).map(|k| Vec3A::new(k as f32 * 0.01, 0.0, 0.0)).collect();
/// let sponge = BodyBuilder::new("sponge", Phase::Porous, &points)
///     .material(0)
///     .saturation(0.5)
///     .spawn(&mut world)
///     .expect("a registered material");
/// let s: Vec<f32> = world.query::<&Saturation>().iter(&world).map(|s| s.0).collect();
/// assert_eq!(s, vec![0.5; 8]);
/// # let _ = sponge;
/// ```
#[derive(Debug, Clone)]
pub struct BodyBuilder<'a> {
    name: String,
    phase: Phase,
    points: &'a [Vec3A],
    mass: Option<f64>,
    dynamics: Option<Dynamics>,
    velocity: Vec3,
    angular_velocity: Vec3,
    motion: Option<Motion>,
    elastic: Option<ElasticBody>,
    material: u16,
    saturation: f64,
    fixed: bool,
    water_level: Option<f64>,
    permeability: Option<&'a [[[f64; 3]; 3]]>,
    fixed_where: Option<&'a [bool]>,
    clamped: Option<&'a [bool]>,
    friction: Option<f32>,
}

impl<'a> BodyBuilder<'a> {
    /// A body named `name` of particles of `phase` at `points` (m).
    pub fn new(name: impl Into<String>, phase: Phase, points: &'a [Vec3A]) -> Self {
        Self {
            name: name.into(),
            phase,
            points,
            mass: None,
            dynamics: None,
            velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
            motion: None,
            elastic: None,
            material: 0,
            saturation: 0.0,
            fixed: false,
            water_level: None,
            permeability: None,
            fixed_where: None,
            clamped: None,
            friction: None,
        }
    }

    /// Mass of each particle (kg). Default: walls ρ0 V0 of the liquid (unused by the wall
    /// model but kept for output), porous particles the material's `solid_density` × V0,
    /// other solids ρ0 V0 (V0 the nominal particle volume).
    pub fn mass(mut self, kg: f64) -> Self {
        self.mass = Some(kg);
        self
    }

    /// Dynamics of every particle (default: the kind's; kinematic with a motion).
    pub fn dynamics(mut self, d: Dynamics) -> Self {
        self.dynamics = Some(d);
        self
    }

    /// Initial velocity of every particle (m/s). A fixed body cannot move: a non-zero
    /// velocity makes the default dynamics kinematic.
    pub fn velocity(mut self, v: Vec3) -> Self {
        self.velocity = v;
        self
    }

    /// Initial angular velocity ω (rad/s) about the centroid c of the points: particle k
    /// starts with v + ω × (x_k − c).
    pub fn angular_velocity(mut self, omega: Vec3) -> Self {
        self.angular_velocity = omega;
        self
    }

    /// An elastic body ([`ElasticBody`] on the body entity): its particles default to free
    /// dynamics, and an elastic particle's default mass is the material's density × dx³.
    pub fn elastic(mut self, body: ElasticBody) -> Self {
        self.elastic = Some(body);
        self
    }

    /// Scripted motion of the body (its particles become kinematic).
    pub fn motion(mut self, m: Motion) -> Self {
        self.motion = Some(m);
        self
    }

    /// Porous material index into `PorousSettings::materials` (default 0).
    pub fn material(mut self, index: u16) -> Self {
        self.material = index;
        self
    }

    /// Initial saturation S ∈ [0, 1] (default 0, dry).
    pub fn saturation(mut self, s: f64) -> Self {
        self.saturation = s;
        self
    }

    /// A fixed-saturation body (source or reservoir) with an optional free-surface height (m).
    pub fn fixed_saturation(mut self, water_level: Option<f64>) -> Self {
        self.fixed = true;
        self.water_level = water_level;
        self
    }

    /// Fixed saturation for the particles marked `true` (one flag per point): a drained face
    /// at P^w = 0 or a source within an otherwise free porous body.
    pub fn fixed_saturation_where(mut self, fixed: &'a [bool]) -> Self {
        self.fixed_where = Some(fixed);
        self
    }

    /// The Coulomb friction coefficient μ (dimensionless, ≥ 0) of the body's surface
    /// ([`crate::SurfaceFriction`]); without it, [`crate::ContactSettings::friction`].
    pub fn friction(mut self, mu: f32) -> Self {
        self.friction = Some(mu);
        self
    }

    /// Particles held in place (`Dynamics::Fixed`) whatever the body's dynamics: the
    /// clamped edge or a rigid base of an elastic body (imposed at the clamp's face,
    /// `porous_sph_core::elastic::clamp`).
    pub fn clamped(mut self, clamped: &'a [bool]) -> Self {
        self.clamped = Some(clamped);
        self
    }

    /// Per-particle permeability tensors (m², one per point), overriding the material's.
    pub fn permeability(mut self, tensors: &'a [[[f64; 3]; 3]]) -> Self {
        self.permeability = Some(tensors);
        self
    }

    /// Spawns the body and its particles; returns the body entity.
    ///
    /// # Errors
    /// Fluid as a body kind, an unregistered porous material, a saturation outside [0, 1] or
    /// permeabilities of the wrong count.
    pub fn spawn(self, world: &mut World) -> Result<Entity, BodyError> {
        let out_of_range = |what: String| BodyError::OutOfRange {
            name: self.name.clone(),
            what,
        };
        if self.phase == Phase::Fluid {
            return Err(BodyError::FluidBody(self.name));
        }
        if !(0.0..=1.0).contains(&self.saturation) {
            return Err(out_of_range(format!(
                "saturation {} is outside [0, 1]",
                self.saturation
            )));
        }
        if let Some(mu) = self.friction {
            if !(mu.is_finite() && mu >= 0.0) {
                return Err(out_of_range(format!(
                    "friction coefficient {mu} is not a finite number ≥ 0"
                )));
            }
        }
        if let Some(k) = self.permeability {
            if k.len() != self.points.len() {
                return Err(out_of_range(format!(
                    "{} permeability tensors for {} particles",
                    k.len(),
                    self.points.len()
                )));
            }
        }
        for (what, mask) in [
            ("fixed-saturation flags", self.fixed_where),
            ("clamp flags", self.clamped),
        ] {
            if let Some(m) = mask {
                if m.len() != self.points.len() {
                    return Err(out_of_range(format!(
                        "{} {what} for {} particles",
                        m.len(),
                        self.points.len()
                    )));
                }
            }
        }
        if let Some(eb) = &self.elastic {
            eb.material
                .validate()
                .map_err(|e| out_of_range(format!("elastic material: {e}")))?;
        }
        let config = world.resource::<SphConfig>().clone();
        let (h, v0) = (config.nominal_h(), config.nominal_volume());
        let rho_f = config.fluid.rest_density as f64;
        let material = if self.phase == Phase::Porous {
            let materials = &world.resource::<PorousSettings>().materials;
            let Some(m) = materials.get(self.material as usize) else {
                return Err(BodyError::UnknownMaterial {
                    name: self.name,
                    material: self.material,
                    registered: materials.len(),
                });
            };
            Some(*m)
        } else {
            None
        };
        let mass = self.mass.unwrap_or(match (&material, &self.elastic) {
            (Some(m), _) => m.solid_density * v0,
            (None, Some(eb)) => eb.material.density * f64::from(config.spacing).powi(3),
            (None, None) => config.nominal_fluid_mass(),
        });
        let moving = self.velocity != Vec3::ZERO || self.angular_velocity != Vec3::ZERO;
        let dynamics = self.dynamics.unwrap_or(if self.motion.is_some() {
            Dynamics::Kinematic
        } else if self.elastic.is_some() {
            Dynamics::Free
        } else if moving {
            Dynamics::Kinematic
        } else {
            Dynamics::Fixed
        });
        let centroid = if self.points.is_empty() {
            Vec3::ZERO
        } else {
            self.points.iter().map(|p| Vec3::from(*p)).sum::<Vec3>() / self.points.len() as f32
        };
        let body = world.spawn(Body::new(self.name.clone())).id();
        if let Some(m) = self.motion {
            world.entity_mut(body).insert(m);
        }
        if let Some(eb) = self.elastic {
            world.entity_mut(body).insert(eb);
        }
        if let Some(mu) = self.friction {
            world
                .entity_mut(body)
                .insert(crate::elastic_stage::SurfaceFriction(mu));
        }
        for (k, p) in self.points.iter().enumerate() {
            let x = Vec3::from(*p);
            let mut e = world.spawn((
                Position(x),
                Velocity(self.velocity + self.angular_velocity.cross(x - centroid)),
                Mass(mass),
                SmoothingLength(h),
                if self.clamped.is_some_and(|c| c[k]) {
                    Dynamics::Fixed
                } else {
                    dynamics
                },
                ParticleOf(body),
            ));
            match self.phase {
                Phase::Boundary => {
                    e.insert(Boundary);
                }
                Phase::Porous => {
                    let m = material.as_ref().expect("checked above");
                    // m^p = S ρ_f φ0 V with the rest volume V = dx³ that the porous stage
                    // gives every particle (not the fluid's lattice volume v0 ≈ 0.98 dx³:
                    // with it a body set to S = 1 starts at S = 0.983, and a fixed
                    // reservoir then sucks with P^c > 0).
                    let pore_rest_volume = (config.spacing as f64).powi(3);
                    let m_p = self.saturation * rho_f * m.porosity * pore_rest_volume;
                    e.insert((
                        Porous {
                            material: self.material,
                            fixed: self.fixed || self.fixed_where.is_some_and(|f| f[k]),
                            water_level: self.water_level,
                            permeability: self
                                .permeability
                                .map(|t| t[k])
                                .filter(|t| *t != m.permeability.tensor),
                            ..Porous::default()
                        },
                        AbsorbedMass(m_p),
                        Saturation(self.saturation as f32),
                    ));
                }
                Phase::Elastic => {
                    e.insert(Elastic);
                }
                Phase::Cloth => {
                    e.insert(Cloth);
                }
                Phase::Rigid => {
                    e.insert(Rigid);
                }
                Phase::Fluid => unreachable!("refused above"),
            }
        }
        Ok(body)
    }
}

/// Spawns a static boundary body from sampled wall points (mass ρ0 V0 each, unused by the
/// Akinci wall model but kept for output).
pub fn spawn_boundary(world: &mut World, name: &str, points: &[Vec3A]) -> Entity {
    BodyBuilder::new(name, Phase::Boundary, points)
        .spawn(world)
        .expect("a boundary body has no material to miss")
}
