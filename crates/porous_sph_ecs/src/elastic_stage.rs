//! Elastic solids in the pipeline ([`crate::ElasticPlugin`]): a body with an [`ElasticBody`]
//! gets the corotated (or Neo-Hookean) SPH elastic forces of `porous_sph_core::elastic` over
//! its rest neighbourhoods, contacts with other bodies and walls
//! ([`porous_sph_core::contact`]), the reaction of the fluid's wall forces (two-way
//! coupling, [`add_solid_reactions`]), and the elastic wave-speed bound on Δt.
//!
//! The rest state (neighbours, corrections, volumes) is built from the particles' positions
//! at the body's first substep, so the spawn configuration is the stress-free one. It is kept
//! in the body's [`ElasticRest`] component, with the particles listed by id; each substep
//! maps ids to packed slots (only when the packed order was rebuilt).

use crate::components::{AbsorbedMass, Body, BodyParticles, Mass};
use crate::porous_stage::{PorousFlow, PorousSettings};
use crate::resources::{SphConfig, SphError, SphFault, SphLedger, SphState, SphStats, StepLimits};
use bevy_ecs::prelude::*;
use glam::Vec3A;
use porous_sph_core::contact::{
    add_contact_accelerations, project_contact_velocities, ContactConstraint, ContactParams,
    SelfContact,
};
use porous_sph_core::elastic::{
    build_rest_state_with, clamp::ClampMirror, clamped_elastic_forces, elastic_forces,
    ElasticError, ElasticMaterial, ElasticScratch, GradientCorrection, RestState,
    DEFAULT_MIN_REST_NEIGHBORS,
};
use porous_sph_core::fluid::forces::{add_solid_reactions, PairTerms};
use porous_sph_core::porous::constitutive::effective_stress_pressure;
use porous_sph_core::porous::DiffusionModel;
use porous_sph_core::{DynamicsKind, Phase};
use std::time::Instant;

/// On a [`Body`] entity: its particles (elastic or porous) are an elastic solid of this
/// material. Its particles should be [`crate::Dynamics::Free`] ([`crate::BodyBuilder::elastic`]
/// does it); a fixed or kinematic elastic body feels its stresses but does not move by them.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
#[require(ElasticRest)]
pub struct ElasticBody {
    /// Material parameters (validated by [`ElasticMaterial::validate`] at spawn).
    pub material: ElasticMaterial,
    /// Gradient reconstruction of the deformation gradient. Default: Bonet–Lok
    /// ([`GradientCorrection::Linear`]). The quadratic fit bends thin bodies far better (T5
    /// period +8.6 % against +24 % at 4 particles across) but is not stable at the elastic
    /// bound C h / c_p, C = 0.3, in bodies with corners: a free 6³ cube's strain noise grew
    /// from 1e-5 to 9e-3 in 1.5 s (tests/elastic_bodies.rs measured it; the linear one stays
    /// at the 3e-5 of f32 rounding). Use it with a smaller `SphConfig::timestep.max_dt`.
    pub correction: GradientCorrection,
    /// Fewest rest neighbours a particle may have (default
    /// [`DEFAULT_MIN_REST_NEIGHBORS`]).
    pub min_rest_neighbors: usize,
}

impl ElasticBody {
    /// The Δt bound (s) at smoothing length `h` (m): [`ElasticMaterial::max_time_step`] (the
    /// P-wave speed √((λ + 2μ)/ρ)). A skeleton's pore term adds no stiffness of its own: it
    /// is P^w = 0 in open pores, solved implicitly once saturated (Darcy model), or k_p S
    /// (paper model), neither a function of the strain.
    pub fn max_time_step(&self, h: f64) -> f64 {
        self.material.max_time_step(h)
    }
}

impl ElasticBody {
    /// A body of `material` with the default correction and neighbour minimum.
    pub fn new(material: ElasticMaterial) -> Self {
        Self {
            material,
            correction: GradientCorrection::Linear,
            min_rest_neighbors: DEFAULT_MIN_REST_NEIGHBORS,
        }
    }
}

/// The rest state of an elastic body (required by [`ElasticBody`]; built at its first
/// substep) and the buffers of its force pass.
#[derive(Component, Debug, Clone, Default)]
pub struct ElasticRest {
    pub(crate) rest: Option<RestState>,
    /// Particle ids in rest order.
    pub(crate) ids: Vec<u64>,
    /// Packed slot of each rest particle (valid for `slots_build`).
    pub(crate) slots: Vec<u32>,
    slots_build: u64,
    pub(crate) pos: Vec<Vec3A>,
    vel: Vec<Vec3A>,
    forces: Vec<Vec3A>,
    pub(crate) scratch: ElasticScratch,
    /// Pore-water pressure P^w (Pa) of each rest particle from the last pore-water solve
    /// (0 where not coupled), carried to the next substep.
    pub(crate) pore_water: Vec<f64>,
    /// Bulk volume V (m³) of each rest particle, advanced every substep by the pair-conservative
    /// SPH volume rate of the pore-water solve (its pore space is V − V0 (1 − φ0)).
    pub(crate) volume: Vec<f64>,
    /// λ of the volume rate (`consolidation::volume_rate_normalisation`).
    pub(crate) volume_normalisation: f64,
    /// Rest moment M0 of each rest particle (`consolidation::rest_volume_moments`).
    pub(crate) rest_moment: Vec<glam::DMat3>,
    /// The body's fixed particles as a clamp imposed at its face (ghosts that mirror the
    /// free particles' displacement, `porous_sph_core::elastic::clamp`); `None` when no
    /// particle is fixed or none is free.
    pub(crate) clamp: Option<ClampMirror>,
}

impl ElasticRest {
    /// The rest state, once built.
    pub fn rest(&self) -> Option<&RestState> {
        self.rest.as_ref()
    }

    /// Particle ids in rest order.
    pub fn ids(&self) -> &[u64] {
        &self.ids
    }

    /// Deformation gradients F of the last force pass, in rest order.
    pub fn deformation(&self) -> &[glam::Mat3A] {
        &self.scratch.deformation
    }

    /// Elastic forces (N) of the last pass, in rest order.
    pub fn forces(&self) -> &[Vec3A] {
        &self.forces
    }

    /// Pore-water pressure P^w (Pa) of each particle, in rest order, from the implicit
    /// pore-water solve of the last substep (0 where the particle is not saturated, or the
    /// body is not porous); empty before the first solve.
    pub fn pore_water(&self) -> &[f64] {
        &self.pore_water
    }

    /// Bulk volume V (m³) of each particle (rest order) of a porous skeleton: the rest volume
    /// advanced by the SPH continuity equation every substep; its pore space is
    /// V − V0 (1 − φ0) (incompressible grains).
    pub fn volumes(&self) -> &[f64] {
        &self.volume
    }

    /// Packed slots of the particles (rest order), valid after this substep's refresh.
    pub(crate) fn slots(&self) -> &[u32] {
        &self.slots
    }

    /// Maps the rest particles' ids to this substep's packed slots when the packed order was
    /// rebuilt since the last mapping.
    pub(crate) fn refresh_slots(&mut self, body: &Body, state: &SphState) -> Result<(), SphError> {
        if self.slots_build == state.list_builds && self.slots.len() == self.ids.len() {
            return Ok(());
        }
        let mut slots = std::mem::take(&mut self.slots);
        let res = slots_of(state, &self.ids, &mut slots);
        self.slots = slots;
        match res {
            Ok(()) => {
                self.slots_build = state.list_builds;
                Ok(())
            }
            Err(id) => Err(SphError::InvalidParticle {
                particle: id,
                stage: "ElasticForces",
                reason: format!(
                    "elastic body `{}` lost this particle (elastic bodies cannot lose \
                     particles: their rest state is fixed)",
                    body.name
                ),
            }),
        }
    }
}

/// On a [`Body`] entity: the Coulomb friction coefficient μ (dimensionless, ≥ 0) of its
/// surface. A contact takes the smaller of its two surfaces' coefficients (a smooth wall is
/// slippery for everything that touches it); bodies without one use
/// [`ContactSettings::friction`].
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct SurfaceFriction(pub f32);

/// Contact settings of the scene (the contact distance is the particle spacing).
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct ContactSettings {
    /// Coulomb friction coefficient μ (dimensionless).
    pub friction: f32,
    /// Damping ratio ζ of the contact spring (dimensionless).
    pub damping_ratio: f32,
}

impl ContactSettings {
    /// The contact parameters for a particle spacing `spacing` (m), the contact distance.
    pub fn params(&self, spacing: f32) -> ContactParams {
        ContactParams {
            distance: spacing,
            friction: self.friction,
            damping_ratio: self.damping_ratio,
        }
    }
}

impl Default for ContactSettings {
    fn default() -> Self {
        let p = ContactParams::for_spacing(1.0);
        Self {
            friction: p.friction,
            damping_ratio: p.damping_ratio,
        }
    }
}

/// Run condition of the elastic systems: some body is elastic (a scene without one pays
/// nothing for them).
pub fn any_elastic_body(bodies: Query<(), With<ElasticBody>>) -> bool {
    !bodies.is_empty()
}

/// `StageSystems::StepLimits`: the elastic wave-speed bound Δt ≤ C h / c_p of the stiffest
/// body ([`ElasticMaterial::max_time_step`]), with the density of its lightest particle (dry
/// plus absorbed mass per dx³, [LAD08] Eq 11) where that exceeds the material's: a soaked
/// skeleton is slower to accelerate, so its waves are slower (T11: 4481 substeps instead of
/// 6714, U and the base pressure unchanged to 1e-3).
pub fn elastic_step_limit(
    bodies: Query<(&ElasticBody, Option<&BodyParticles>)>,
    particles: Query<(&Mass, Option<&AbsorbedMass>)>,
    config: Res<SphConfig>,
    mut limits: ResMut<StepLimits>,
) {
    let h = f64::from(config.nominal_h());
    let v0 = f64::from(config.spacing).powi(3);
    let dt = bodies
        .iter()
        .map(|(b, members)| {
            let mut b = *b;
            // Only a porous skeleton holds liquid: the others keep their material's density.
            let lightest = members
                .into_iter()
                .flat_map(|m| m.entities())
                .filter_map(|&e| particles.get(e).ok())
                .filter_map(|(m, a)| a.map(|a| (m.0 + a.0) / v0))
                .fold(f64::INFINITY, f64::min);
            if lightest.is_finite() && lightest > b.material.density {
                b.material.density = lightest;
            }
            b.max_time_step(h)
        })
        .fold(f64::INFINITY, f64::min);
    limits.set("elastic", dt as f32);
}

/// Largest stretch (largest singular value of F, dimensionless) an elastic particle may reach
/// before its body is declared exploding: a 20-fold stretch is no elastic solid any more
/// (corotated elasticity is meant for small strains; Neo-Hookean for compression).
pub const EXPLODED_STRETCH: f32 = 20.0;

/// The first particle (rest order) whose F stretches beyond [`EXPLODED_STRETCH`], with its
/// stretch (the Frobenius norm / √3 bounds the largest singular value from below and by
/// √3 times it from above; it is cheap and enough to tell an explosion).
fn exploded(deformation: &[glam::Mat3A]) -> Option<(usize, f32)> {
    deformation.iter().enumerate().find_map(|(r, f)| {
        let norm =
            (f.x_axis.length_squared() + f.y_axis.length_squared() + f.z_axis.length_squared())
                .sqrt();
        (norm > EXPLODED_STRETCH * 3f32.sqrt() || !norm.is_finite()).then_some((r, norm))
    })
}

/// The slots of a body's particles, by id. `None` names a missing id.
fn slots_of(state: &SphState, ids: &[u64], out: &mut Vec<u32>) -> Result<(), u64> {
    out.clear();
    for &id in ids {
        match state.slot_by_id.get(id as usize) {
            Some(&s) if s != u32::MAX && state.particles.id[s as usize] == id => out.push(s),
            _ => return Err(id),
        }
    }
    Ok(())
}

/// Builds the rest state of a body from its particles' current positions.
fn build_rest(
    body: &Body,
    eb: &ElasticBody,
    er: &mut ElasticRest,
    state: &SphState,
    config: &SphConfig,
) -> Result<(), SphError> {
    let p = &state.particles;
    let mut slots: Vec<u32> = (0..p.len() as u32)
        .filter(|&k| p.body[k as usize] == body.index())
        .collect();
    slots.sort_unstable_by_key(|&k| p.id[k as usize]);
    let pos: Vec<Vec3A> = slots.iter().map(|&k| p.pos[k as usize]).collect();
    let h: Vec<f32> = slots.iter().map(|&k| p.h[k as usize]).collect();
    // Bodies are sampled on the scene's lattice: each particle stands for dx³.
    let volume = vec![f64::from(config.spacing).powi(3); slots.len()];
    let rest = build_rest_state_with(
        &pos,
        &volume,
        &h,
        config.kernel,
        &config.periodic,
        eb.min_rest_neighbors,
        eb.correction,
    )
    .map_err(|e| SphError::InvalidParticle {
        particle: slots.first().map_or(u64::MAX, |&k| p.id[k as usize]),
        stage: "ElasticRest",
        reason: format!("elastic body `{}`: {e}", body.name),
    })?;
    er.ids = slots.iter().map(|&k| p.id[k as usize]).collect();
    er.slots = slots;
    er.slots_build = state.list_builds;
    er.volume = rest.volume.clone();
    er.volume_normalisation =
        porous_sph_core::porous::consolidation::volume_rate_normalisation(&rest);
    er.rest_moment = porous_sph_core::porous::consolidation::rest_volume_moments(&rest);
    er.pore_water = vec![0.0; rest.len()];
    let fixed: Vec<bool> = er
        .slots
        .iter()
        .map(|&k| p.dynamics[k as usize] == DynamicsKind::Fixed)
        .collect();
    er.clamp = (fixed.iter().any(|&f| f) && !fixed.iter().all(|&f| f))
        .then(|| ClampMirror::build(&rest, &pos, &fixed));
    er.rest = Some(rest);
    Ok(())
}

/// The pore term η P of [LAD08] Eq. 12 of each rest particle of a porous skeleton (Pa): the
/// Biot coefficient η (`PorousMaterial::effective_stress_factor`) times the pore pressure:
/// P^w in the Darcy model, k_p S in the paper's model ([`effective_stress_pressure`]). Empty
/// when no particle of the body is porous.
///
/// In the Darcy model a skeleton's unsaturated pores are open to the air, so P^w = 0 there
/// (only a fixed-saturation particle carries its prescribed P^w); a saturated (coupled)
/// particle's P^w is solved implicitly with the body (`crate::pore_water_stage`) and added
/// there. Eq 6's P^p = k_p S ((ρ^s/ρ^s_0)^γ − 1), fed explicitly into the stress, is a bulk
/// stiffness of γ k_p S J^{−γ−1} (9e7 Pa at J = 0.5 for k_p = 5e4 Pa, γ = 7): it inverted
/// squeezed sponges and tore a poured one (measured); the pore-space change replaces it
/// (docs/design.md §2.3).
fn pore_terms(
    pores: Option<(&PorousFlow, &PorousSettings)>,
    slots: &[u32],
    p: &porous_sph_core::state::ParticleArrays,
    out: &mut Vec<f32>,
) {
    out.clear();
    let Some((flow, settings)) = pores else {
        return;
    };
    let zone_of = |k: u32| {
        flow.zone_of_slot
            .get(k as usize)
            .copied()
            .filter(|&z| z != u32::MAX && p.phase[k as usize] == Phase::Porous)
    };
    if !slots.iter().any(|&k| zone_of(k).is_some()) {
        return;
    }
    let st = &flow.state;
    out.extend(slots.iter().map(|&k| {
        let Some(z) = zone_of(k) else {
            return 0.0;
        };
        let z = z as usize;
        if st.coupled.get(z).copied().unwrap_or(false) {
            // Its pore water is solved implicitly with the body (crate::pore_water_stage).
            return 0.0;
        }
        let Some(m) = st
            .material
            .get(z)
            .and_then(|&m| settings.materials.get(m as usize))
        else {
            return 0.0;
        };
        let eta = m.effective_stress_factor;
        let term = match settings.model {
            // Open pores: P^w = 0 (its overfill K_w (S − 1)⁺ after this substep's
            // absorption is stiff and waits for the coupled solve); a fixed particle's is
            // prescribed.
            DiffusionModel::Darcy if st.fixed[z] => eta * st.fixed_pressure[z],
            DiffusionModel::Darcy => 0.0,
            DiffusionModel::Paper => {
                effective_stress_pressure(eta, m.pore_pressure_stiffness, st.saturation[z])
            }
        };
        term as f32
    }));
}

/// Saturation of the porous particle in slot `k` (dimensionless), `None` for a particle that
/// is not porous or not in the porous context.
fn saturation_of(
    flow: Option<&PorousFlow>,
    p: &porous_sph_core::state::ParticleArrays,
    k: u32,
) -> Option<f64> {
    let flow = flow?;
    let z = *flow.zone_of_slot.get(k as usize)?;
    if z == u32::MAX || p.phase[k as usize] != Phase::Porous {
        return None;
    }
    flow.state.saturation.get(z as usize).copied()
}

/// E(S)/E of every particle of a body in rest order (`ElasticScratch::modulus_scale`): empty
/// when the material's modulus does not depend on the water.
fn modulus_scales(
    mat: &ElasticMaterial,
    flow: Option<&PorousFlow>,
    slots: &[u32],
    p: &porous_sph_core::state::ParticleArrays,
    out: &mut Vec<f32>,
) {
    out.clear();
    if mat.wet_youngs_modulus.is_none() || flow.is_none() {
        return;
    }
    out.extend(
        slots
            .iter()
            .map(|&k| saturation_of(flow, p, k).map_or(1.0, |s| mat.wet_modulus_factor(s) as f32)),
    );
}

/// `ForceSystems::NonPressure`: the elastic forces of every elastic body added to `acc`
/// (a = f/m with the particle's mass), the rest state built at a body's first substep.
pub fn elastic_body_forces(
    mut bodies: Query<(&Body, &ElasticBody, &mut ElasticRest)>,
    config: Res<SphConfig>,
    porous: Option<Res<PorousFlow>>,
    porous_settings: Option<Res<PorousSettings>>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
    mut fault: ResMut<SphFault>,
) {
    let pores = porous.as_deref().zip(porous_settings.as_deref());
    let t0 = Instant::now();
    for (body, eb, mut er) in &mut bodies {
        let er = &mut *er;
        if er.rest.is_none() {
            if let Err(e) = build_rest(body, eb, er, &state, &config) {
                fault.0.get_or_insert(e);
                continue;
            }
        } else if let Err(e) = er.refresh_slots(body, &state) {
            fault.0.get_or_insert(e);
            continue;
        }
        let rest = er.rest.as_ref().expect("built above");
        let p = &state.particles;
        er.pos.clear();
        er.pos.extend(er.slots.iter().map(|&k| p.pos[k as usize]));
        er.vel.clear();
        er.vel.extend(er.slots.iter().map(|&k| p.vel[k as usize]));
        er.forces.resize(er.slots.len(), Vec3A::ZERO);
        let mut terms = std::mem::take(&mut er.scratch.pore_term);
        pore_terms(pores, &er.slots, p, &mut terms);
        er.scratch.pore_term = terms;
        let mut scales = std::mem::take(&mut er.scratch.modulus_scale);
        modulus_scales(
            &eb.material,
            pores.map(|(f, _)| f),
            &er.slots,
            p,
            &mut scales,
        );
        er.scratch.modulus_scale = scales;
        let result = match &er.clamp {
            Some(clamp) => clamped_elastic_forces(
                rest,
                &eb.material,
                clamp,
                &mut er.pos,
                &mut er.vel,
                &mut er.scratch,
                &mut er.forces,
            ),
            None => elastic_forces(
                rest,
                &eb.material,
                &er.pos,
                &er.vel,
                &mut er.scratch,
                &mut er.forces,
            ),
        };
        if let Err(e) = result {
            let particle = match &e {
                ElasticError::Inverted { particle, .. } | ElasticError::NonFinite { particle } => {
                    er.ids[*particle]
                }
                ElasticError::LengthMismatch { .. } => u64::MAX,
            };
            fault.0.get_or_insert(SphError::InvalidParticle {
                particle,
                stage: "ElasticForces",
                reason: format!("elastic body `{}`: {e}", body.name),
            });
            continue;
        }
        if let Some((r, stretch)) = exploded(er.scratch.deformation.as_slice()) {
            fault.0.get_or_insert(SphError::InvalidParticle {
                particle: er.ids[r],
                stage: "ElasticForces",
                reason: format!(
                    "elastic body `{}` is exploding: this particle's deformation gradient stretches by {stretch:.3e} (more than {EXPLODED_STRETCH}); the time step or the loads are too large for the material",
                    body.name
                ),
            });
            continue;
        }
        // Inertia: the dry mass plus, for a porous skeleton, the liquid it holds ([LAD08]
        // Eq. 11: the wet body is heavier and slower to accelerate).
        let flow = pores.map(|(flow, _)| flow);
        let inertia: Vec<f64> = er
            .slots
            .iter()
            .map(|&k| crate::pore_water_stage::inertia(flow, &state, k))
            .collect();
        let p = &mut state.particles;
        for (r, &k) in er.slots.iter().enumerate() {
            p.acc[k as usize] += er.forces[r] / inertia[r] as f32;
        }
    }
    let elapsed = t0.elapsed();
    stats.last.forces += elapsed;
    stats.last.add_part(ELASTIC_TIMER, elapsed);
}

/// The packed contact modulus (Pa) and inertia (kg) of every free elastic particle: the
/// contact spring softens with the skeleton (E(S), [LAD08] §7) and a soaked particle's inertia
/// is its dry plus absorbed mass (Eq 11).
struct ContactMaterial {
    modulus: Vec<f32>,
    inertia: Vec<f64>,
    /// Surface friction coefficient of every packed particle (its body's
    /// [`SurfaceFriction`]); empty when no body sets one.
    friction: Vec<f32>,
}

/// The [`ContactMaterial`] `body_contacts` built, for `contact_constraints` later in the same
/// substep (nothing between them changes a modulus, an inertia or a friction coefficient).
#[derive(Resource, Default)]
pub struct ContactMaterialCache {
    /// (`SphStats::substeps`, `SphState::list_builds`) when built.
    stamp: (u64, u64),
    material: Option<ContactMaterial>,
}

/// The bodies that set their own surface friction.
type Frictions<'w, 's> = Query<'w, 's, (&'static Body, &'static SurfaceFriction)>;

/// Each packed particle's surface friction coefficient from its body's [`SurfaceFriction`]
/// (the scene's default elsewhere); empty when no body sets one.
fn surface_friction(frictions: &Frictions, default: f32, state: &SphState) -> Vec<f32> {
    let mut by_body: Vec<f32> = Vec::new();
    for (body, f) in frictions {
        let b = body.index() as usize;
        if b == porous_sph_core::state::NO_BODY as usize {
            continue;
        }
        if by_body.len() <= b {
            by_body.resize(b + 1, default);
        }
        by_body[b] = f.0;
    }
    if by_body.is_empty() {
        return Vec::new();
    }
    state
        .particles
        .body
        .iter()
        .map(|&b| by_body.get(b as usize).copied().unwrap_or(default))
        .collect()
}

/// Whether a body's packed slots are those of the current neighbour lists.
fn slots_current(er: &ElasticRest, state: &SphState) -> bool {
    er.slots.len() == er.ids.len() && er.slots_build == state.list_builds
}

/// The [`ContactMaterial`] of `bodies`; bodies whose slots are stale (a neighbour-list rebuild
/// since) are left out, `None` when no free particle remains.
fn contact_material<'a>(
    bodies: impl IntoIterator<Item = (&'a ElasticBody, &'a ElasticRest)>,
    porous: Option<&PorousFlow>,
    state: &SphState,
) -> Option<ContactMaterial> {
    let n = state.particles.len();
    let mut modulus = vec![0.0f32; n];
    let mut inertia = vec![0.0f64; n];
    let mut any = false;
    for (eb, er) in bodies {
        if !slots_current(er, state) {
            continue;
        }
        let wet = eb.material.wet_youngs_modulus.is_some();
        for &k in &er.slots {
            if state.particles.dynamics[k as usize] == DynamicsKind::Free {
                let factor = wet
                    .then(|| saturation_of(porous, &state.particles, k))
                    .flatten()
                    .map_or(1.0, |s| eb.material.wet_modulus_factor(s));
                modulus[k as usize] = (eb.material.youngs_modulus * factor) as f32;
                inertia[k as usize] = crate::pore_water_stage::inertia(porous, state, k);
                any = true;
            }
        }
    }
    any.then_some(ContactMaterial {
        modulus,
        inertia,
        friction: Vec::new(),
    })
}

/// `ForceSystems::NonPressure`, after the elastic forces: contacts of free elastic particles
/// with the solid particles of other bodies and walls; the impulse given to fixed and
/// kinematic bodies is booked in [`SphLedger`].
pub fn body_contacts(
    bodies: Query<(&Body, &ElasticBody, &ElasticRest)>,
    frictions: Frictions,
    (config, settings): (Res<SphConfig>, Res<ContactSettings>),
    porous: Option<Res<PorousFlow>>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
    (mut ledger, mut cache): (ResMut<SphLedger>, ResMut<ContactMaterialCache>),
) {
    let t0 = Instant::now();
    cache.material = None;
    let Some(mut material) = contact_material(
        bodies.iter().map(|(_, eb, er)| (eb, er)),
        porous.as_deref(),
        &state,
    ) else {
        return;
    };
    material.friction = surface_friction(&frictions, settings.friction, &state);
    // Self-contact: each body's rest state, and every slot's rest index in it.
    let mut rest_index = vec![u32::MAX; state.particles.len()];
    let mut rests: Vec<Option<&porous_sph_core::elastic::RestState>> = Vec::new();
    for (body, _, er) in &bodies {
        if !slots_current(er, &state) {
            continue;
        }
        if let Some(rest) = er.rest() {
            let b = body.index() as usize;
            if rests.len() <= b {
                rests.resize(b + 1, None);
            }
            rests[b] = Some(rest);
            for (r, &k) in er.slots.iter().enumerate() {
                rest_index[k as usize] = r as u32;
            }
        }
    }
    let s = &mut *state;
    let params = settings.params(config.spacing);
    let report = add_contact_accelerations(
        &mut s.particles,
        &s.neighbors,
        &config.periodic,
        &material.modulus,
        &material.inertia,
        &material.friction,
        &params,
        s.dt,
        Some(&SelfContact {
            rest_index: &rest_index,
            rest: &rests,
        }),
    );
    book_contact_impulses(&mut ledger, report.impulses);
    cache.stamp = (stats.substeps, state.list_builds);
    cache.material = Some(material);
    let elapsed = t0.elapsed();
    stats.last.forces += elapsed;
    stats.last.add_part(CONTACTS_TIMER, elapsed);
}

/// The contact constraints of this substep's free body particles against walls and kinematic
/// plates ([`project_contact_velocities`]), indexed by packed slot; the pore-water solve keeps
/// its force off their normals. Empty when no particle touches one.
#[derive(Resource, Debug, Clone, Default)]
pub struct ContactConstraints {
    /// Constraint of every packed slot (its normal zero where there is none).
    pub by_slot: Vec<ContactConstraint>,
    /// Particles whose approach was removed in the last substep.
    pub projected: u64,
}

/// Books the impulse (N s) given to each fixed or kinematic body (by index) by the contacts.
pub(crate) fn book_contact_impulses(
    ledger: &mut SphLedger,
    impulses: impl IntoIterator<Item = (u32, [f64; 3])>,
) {
    for (body, imp) in impulses {
        crate::resources::book_impulse(
            &mut ledger.contact_impulse_by_body,
            &mut ledger.contact_impulse_walls,
            body,
            imp,
        );
    }
}

/// `ForceSystems::Contact`, after every force but the pore water's: the velocity-level
/// contact of free elastic particles with walls and kinematic bodies
/// ([`project_contact_velocities`]); the impulse given is booked in [`SphLedger`], and the
/// constraints are kept for the pore-water solve in [`ContactConstraints`].
pub fn contact_constraints(
    (bodies, frictions): (Query<(&ElasticBody, &ElasticRest)>, Frictions),
    (config, settings): (Res<SphConfig>, Res<ContactSettings>),
    porous: Option<Res<PorousFlow>>,
    mut state: ResMut<SphState>,
    mut constraints: ResMut<ContactConstraints>,
    mut stats: ResMut<SphStats>,
    (mut ledger, mut cache): (ResMut<SphLedger>, ResMut<ContactMaterialCache>),
) {
    let t0 = Instant::now();
    constraints.by_slot.clear();
    constraints.projected = 0;
    let cached = cache
        .material
        .take()
        .filter(|_| cache.stamp == (stats.substeps, state.list_builds));
    let Some(material) = cached.or_else(|| {
        let mut m = contact_material(bodies, porous.as_deref(), &state)?;
        m.friction = surface_friction(&frictions, settings.friction, &state);
        Some(m)
    }) else {
        return;
    };
    let s = &mut *state;
    let params = settings.params(config.spacing);
    let report = project_contact_velocities(
        &mut s.particles,
        &s.neighbors,
        &config.periodic,
        &material.modulus,
        &material.inertia,
        &material.friction,
        &params,
        s.dt,
    );
    book_contact_impulses(&mut ledger, report.impulses);
    constraints.projected = report.projected;
    if report.constraints.iter().any(|c| c.normal != Vec3A::ZERO) {
        constraints.by_slot = report.constraints;
    }
    let elapsed = t0.elapsed();
    stats.last.forces += elapsed;
    stats.last.add_part(CONTACTS_TIMER, elapsed);
}

/// `ForceSystems::Pressure`, after the fluid's pressure: the reaction of the fluid's wall
/// forces on every free solid particle ([`add_solid_reactions`]). With the weakly
/// compressible solver both the pressure and the viscous terms; with the incompressible solve
/// the viscous terms (its pressure's reaction is added by the solve itself, which knows the
/// pair-wise ghost pressures).
pub fn fluid_reactions(
    config: Res<SphConfig>,
    porous: Option<Res<PorousFlow>>,
    mut state: ResMut<SphState>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let p = &state.particles;
    let free_solid =
        (0..p.len()).any(|i| p.phase[i].is_solid() && p.dynamics[i] == DynamicsKind::Free);
    if !free_solid {
        return;
    }
    // Eq 11: a free porous particle's inertia is its dry plus absorbed mass.
    let inertia = crate::pore_water_stage::free_porous_inertia(porous.as_deref(), &state);
    let s = &mut *state;
    let fp = crate::stages::forces::fluid_params(&config);
    let terms = PairTerms {
        pressure: fp.pressure_solver.is_wcsph(),
        non_pressure: true,
    };
    add_solid_reactions(
        &mut s.particles,
        &s.neighbors,
        config.kernel,
        &config.periodic,
        &fp,
        terms,
        &inertia,
    );
    let elapsed = t0.elapsed();
    stats.last.forces += elapsed;
    stats.last.add_part(REACTIONS_TIMER, elapsed);
}

/// The elastic plugin's resources and systems, each in its set.
pub(crate) fn add_elastic_systems(s: &mut Schedule) {
    use crate::schedule::{ForceSystems, StageSystems};
    use crate::stages::forces::{fluid_non_pressure_forces, fluid_pressure_forces};
    s.add_systems((
        elastic_step_limit.in_set(StageSystems::StepLimits),
        (
            elastic_body_forces,
            body_contacts,
            crate::pore_water_stage::apply_surface_loads,
        )
            .chain()
            .after(fluid_non_pressure_forces)
            .in_set(ForceSystems::NonPressure)
            .run_if(any_elastic_body),
        fluid_reactions
            .after(fluid_pressure_forces)
            .in_set(ForceSystems::Pressure)
            .run_if(any_elastic_body),
        contact_constraints
            .in_set(ForceSystems::Contact)
            .run_if(any_elastic_body),
        crate::pore_water_stage::skeleton_pore_space
            .in_set(StageSystems::SkeletonPores)
            .run_if(any_elastic_body),
        crate::pore_water_stage::pore_water_solve
            .in_set(ForceSystems::PoreWater)
            .run_if(any_elastic_body),
        crate::pore_water_stage::skeleton_guard_volumes
            .after(StageSystems::WallGuard)
            .in_set(crate::schedule::SphStepSystems::Integrate)
            .run_if(any_elastic_body),
    ));
}

/// Part timer of the elastic forces (`forces`).
pub const ELASTIC_TIMER: &str = "forces.elastic";
/// Part timer of the body contacts and contact constraints (`forces`).
pub const CONTACTS_TIMER: &str = "forces.contacts";
/// Part timer of the fluid's reaction on body particles (`forces`).
pub const REACTIONS_TIMER: &str = "forces.fluid_reactions";

/// Resources and part timers of the elastic plugin.
pub(crate) fn init_elastic_resources(world: &mut World) {
    let mut stats = world.resource_mut::<SphStats>();
    for name in [
        ELASTIC_TIMER,
        CONTACTS_TIMER,
        REACTIONS_TIMER,
        crate::pore_water_stage::SKELETON_TIMER,
        crate::pore_water_stage::PORE_WATER_TIMER,
    ] {
        stats.register_part(name);
    }
    world.init_resource::<ContactSettings>();
    world.init_resource::<ContactConstraints>();
    world.init_resource::<ContactMaterialCache>();
    world.init_resource::<crate::pore_water_stage::PoreWater>();
}
