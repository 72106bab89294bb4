//! Pore water of deforming saturated skeletons in the pipeline ([`crate::ElasticPlugin`],
//! porous elastic bodies under the Darcy model): the pore space follows the skeleton's J, and
//! the pore-water pressure of saturated particles is solved implicitly with the skeleton's
//! response every substep ([`porous_sph_core::porous::consolidation`]), plus surface loads
//! ([`SurfaceLoad`]) that push bodies.
//!
//! - `StageSystems::SkeletonPores` (in `Density`, after the porous density):
//!   [`skeleton_pore_space`] sets V = V0 J and φ = 1 − (1 − φ0)/J of every skeleton particle
//!   (incompressible grains, replacing Eq 5's φ0 ρ^s_0/ρ^s, which with V = V0 J would expel
//!   2φ0 times the volume lost), recomputes S, and marks the saturated ones coupled (the
//!   porous–porous solve then leaves them out), their P^w the last solve's.
//! - `ForceSystems::PoreWater` (after every other force): [`pore_water_solve`].

use crate::components::Body;
use crate::elastic_stage::{ElasticBody, ElasticRest};
use crate::porous_stage::{PorousFlow, PorousSettings};
use crate::resources::{SphConfig, SphFault, SphLedger, SphState, SphStats};
use bevy_ecs::prelude::*;
use glam::Vec3A;
use porous_sph_core::contact::ContactConstraint;
use porous_sph_core::porous::consolidation::{
    add_displacement_volume, solve_pore_water, PoreWaterBuffers, PoreWaterSettings, PoreWaterStep,
    Skeleton, CONSTRAINED_SATURATION, COUPLED_SATURATION,
};
use porous_sph_core::porous::emission::{lattice_weights_by_h, seepage_face, EmissionSettings};
use porous_sph_core::porous::state::{update_pressures_at, PorousContext, PorousState};
use porous_sph_core::porous::DiffusionModel;
use porous_sph_core::{DynamicsKind, Phase};
use rayon::prelude::*;
use std::time::Instant;

/// Smallest pore space, as a fraction of the solid volume V0 (1 − φ0) (dimensionless): a
/// smaller V would compress the grains (V_p = V − V0 (1 − φ0) ≤ 0).
const MIN_PORE_FRACTION: f64 = 1e-3;

/// Settings and counters of the pore-water solve.
#[derive(Resource, Debug, Clone, Default)]
pub struct PoreWater {
    /// Solver settings.
    pub settings: PoreWaterSettings,
    /// Solves so far.
    pub solves: u64,
    /// Unknowns (coupled particles) of the last solve.
    pub last_unknowns: usize,
    /// CG iterations of the last solve.
    pub last_iterations: usize,
    /// Final residual of the last solve (Pa).
    pub last_residual: f64,
    /// Particles released to P^w = 0 in the last solve.
    pub last_released: usize,
    /// The solve's per-pair arrays, kept between substeps.
    pub(crate) buffers: PoreWaterBuffers,
}

/// On a [`Body`] entity: a traction (Pa) on the body's particles inside a box, ramped
/// linearly from 0 at t = 0 to its full value at `ramp_time` (s). Each selected particle
/// carries `area` (m²) of the loaded face (default dx², right when the box selects one
/// lattice layer of a flat face). The particles are selected at the first substep.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct SurfaceLoad {
    /// Lower corner of the box (m).
    pub min: Vec3A,
    /// Upper corner of the box (m).
    pub max: Vec3A,
    /// Traction t (Pa): force per area of face, e.g. (0, 0, −q) for a pressure q on a top face.
    pub traction: Vec3A,
    /// Ramp time (s); 0: applied at once.
    pub ramp_time: f32,
    /// Face area per particle (m²); `None`: dx².
    pub area: Option<f32>,
    ids: Vec<u64>,
    selected: bool,
}

impl SurfaceLoad {
    /// A traction `traction` (Pa) on the particles inside [min, max], ramped over
    /// `ramp_time` (s).
    pub fn new(min: Vec3A, max: Vec3A, traction: Vec3A, ramp_time: f32) -> Self {
        Self {
            min,
            max,
            traction,
            ramp_time,
            area: None,
            ids: Vec::new(),
            selected: false,
        }
    }

    /// Ids of the loaded particles (after the first substep).
    pub fn particles(&self) -> &[u64] {
        &self.ids
    }
}

/// Part timer of the skeleton's pore space (`porous_flow`).
pub const SKELETON_TIMER: &str = "porous_flow.skeleton";
/// Part timer of the pore-water solve and its force (`forces`).
pub const PORE_WATER_TIMER: &str = "forces.pore_water";

/// Dry plus absorbed mass (kg) of packed slot `k` ([LAD08] Eq 11: a wet skeleton is heavier).
pub(crate) fn inertia(pores: Option<&PorousFlow>, state: &SphState, k: u32) -> f64 {
    let absorbed = pores
        .and_then(|flow| {
            let z = *flow.zone_of_slot.get(k as usize)?;
            flow.state.absorbed_mass.get(z as usize).copied()
        })
        .filter(|_| state.particles.phase[k as usize] == Phase::Porous)
        .unwrap_or(0.0);
    state.particles.mass[k as usize] + absorbed
}

/// The inertia (kg) of every packed slot that the fluid's reaction on free solids accelerates:
/// dry plus absorbed mass ([`inertia`]) for a free porous particle, 0 (its mass) for the
/// others; empty without porous flow.
pub(crate) fn free_porous_inertia(pores: Option<&PorousFlow>, state: &SphState) -> Vec<f64> {
    let Some(flow) = pores else {
        return Vec::new();
    };
    let p = &state.particles;
    (0..p.len() as u32)
        .map(|k| {
            let free_porous = p.phase[k as usize] == Phase::Porous
                && p.dynamics[k as usize] == DynamicsKind::Free;
            if free_porous {
                inertia(Some(flow), state, k)
            } else {
                0.0
            }
        })
        .collect()
}

/// `ForceSystems::NonPressure`, after the contacts: the surface loads' forces.
pub fn apply_surface_loads(
    mut loads: Query<(&Body, &mut SurfaceLoad)>,
    config: Res<SphConfig>,
    porous: Option<Res<PorousFlow>>,
    mut state: ResMut<SphState>,
) {
    let pores = porous.as_deref();
    for (body, mut load) in &mut loads {
        if !load.selected {
            let p = &state.particles;
            let (lo, hi) = (load.min, load.max);
            let mut ids: Vec<u64> = (0..p.len())
                .filter(|&k| p.body[k] == body.index())
                .filter(|&k| {
                    let x = p.pos[k];
                    x.cmpge(lo).all() && x.cmple(hi).all()
                })
                .map(|k| p.id[k])
                .collect();
            ids.sort_unstable();
            load.ids = ids;
            load.selected = true;
        }
        let t = state.time;
        let ramp = if load.ramp_time > 0.0 {
            (t / f64::from(load.ramp_time)).clamp(0.0, 1.0) as f32
        } else {
            1.0
        };
        let area = load.area.unwrap_or(config.spacing * config.spacing);
        let force = load.traction * (area * ramp);
        for &id in &load.ids {
            let Some(k) = state.slot_of(id) else {
                continue;
            };
            if state.particles.dynamics[k] != DynamicsKind::Free {
                continue;
            }
            let m = inertia(pores, &state, k as u32);
            state.particles.acc[k] += force / m as f32;
        }
    }
}

/// Zone index of each rest particle of a body (`u32::MAX`: not porous or not in the zone).
fn zone_indices(er: &ElasticRest, flow: &PorousFlow, state: &SphState) -> Vec<u32> {
    er.slots()
        .iter()
        .map(|&k| {
            let z = flow
                .zone_of_slot
                .get(k as usize)
                .copied()
                .unwrap_or(u32::MAX);
            if state.particles.phase[k as usize] == Phase::Porous {
                z
            } else {
                u32::MAX
            }
        })
        .collect()
}

/// `StageSystems::SkeletonPores`: the pore space of every elastic skeleton from its integrated
/// bulk volume V (`ElasticRest::volumes`), and which particles are coupled (saturated, not
/// fixed; Darcy model only).
pub fn skeleton_pore_space(
    mut bodies: Query<(&Body, &ElasticBody, &mut ElasticRest)>,
    config: Res<SphConfig>,
    ps: Option<Res<PorousSettings>>,
    pf: Option<ResMut<PorousFlow>>,
    state: Res<SphState>,
    mut fault: ResMut<SphFault>,
    mut stats: ResMut<SphStats>,
) {
    let (Some(ps), Some(mut pf)) = (ps, pf) else {
        return;
    };
    let t0 = Instant::now();
    let pf = &mut *pf;
    pf.state.coupled.clear();
    pf.state.coupled.resize(pf.zone.len(), false);
    let ctx = crate::porous_stage::context(&pf.zone, &config, &ps.materials);
    for (body, _, mut er) in &mut bodies {
        let er = &mut *er;
        if er.rest().is_none() {
            continue;
        }
        if let Err(e) = er.refresh_slots(body, &state) {
            fault.0.get_or_insert(e);
            continue;
        }
        let zones = zone_indices(er, pf, &state);
        if zones.iter().all(|&z| z == u32::MAX) {
            continue;
        }
        let rest = er.rest().expect("checked above");
        let st = &mut pf.state;
        let darcy = ps.model == DiffusionModel::Darcy;
        let mut idx = Vec::new();
        for (r, &z) in zones.iter().enumerate() {
            if z == u32::MAX {
                continue;
            }
            let zi = z as usize;
            let phi0 = ps.materials[st.material[zi] as usize].porosity;
            let v0 = rest.volume[r];
            // Incompressible grains: the solid volume V0 (1 − φ0) is kept.
            let v = er.volume[r].max(v0 * (1.0 - phi0) * (1.0 + MIN_PORE_FRACTION));
            st.volume[zi] = v;
            st.porosity[zi] = 1.0 - (1.0 - phi0) * v0 / v;
            if darcy {
                // The compression is carried by the pore space itself (S rises as V_p
                // shrinks, and P^w is solved once saturated), so Eq 6's equation-of-state
                // stand-in for it is not added on top: ρ^s/ρ^s_0 = 1 makes P^p = 0
                // (docs/design.md §2.3).
                st.solid_density[zi] = st.rest_solid_density[zi];
            }
            idx.push(z);
        }
        update_pressures_at(&ctx, st, &idx);
        er.pore_water.resize(zones.len(), 0.0);
        for (r, &z) in zones.iter().enumerate() {
            let coupled = z != u32::MAX && darcy && {
                let zi = z as usize;
                !st.fixed[zi] && st.saturation[zi] >= COUPLED_SATURATION
            };
            if !coupled {
                er.pore_water[r] = 0.0;
                continue;
            }
            let zi = z as usize;
            st.coupled[zi] = true;
            let pw = er.pore_water[r];
            st.pore_water_pressure[zi] = pw;
            st.potential[zi] = pw - st.capillary_pressure[zi] + ctx.gravity_potential(zi);
        }
    }
    let elapsed = t0.elapsed();
    stats.last.porous_flow += elapsed;
    stats.last.add_part(SKELETON_TIMER, elapsed);
}

/// `Integrate`, after the wall guard: the bulk volume change of every skeleton particle
/// near one the guard moved ([`add_displacement_volume`]). The volume is integrated from the
/// velocities in [`pore_water_solve`]; the guard's corrections are displacements without a
/// velocity, and without this a body resting on a wall that the guard touched gained pore
/// volume every substep at a constant deformation (docs/design.md §2.3).
pub fn skeleton_guard_volumes(mut bodies: Query<&mut ElasticRest>, state: Res<SphState>) {
    if state.guard_body_shifts.is_empty() {
        return;
    }
    let shifted: std::collections::HashMap<u32, Vec3A> =
        state.guard_body_shifts.iter().copied().collect();
    for mut er in &mut bodies {
        let er = &mut *er;
        let Some(rest) = er.rest.as_ref() else {
            continue;
        };
        if er.slots.len() != er.ids.len() || er.volume.len() != er.slots.len() {
            continue;
        }
        let shifts: Vec<(usize, Vec3A)> = er
            .slots
            .iter()
            .enumerate()
            .filter_map(|(r, k)| shifted.get(k).map(|&d| (r, d)))
            .collect();
        if shifts.is_empty() {
            continue;
        }
        let pos: Vec<Vec3A> = er
            .slots
            .iter()
            .map(|&k| state.particles.pos[k as usize])
            .collect();
        add_displacement_volume(
            rest,
            &pos,
            &er.scratch.deformation,
            er.volume_normalisation,
            &shifts,
            &mut er.volume,
        );
    }
}

/// `ForceSystems::PoreWater`: the implicit pore-water solve of every skeleton with coupled
/// particles, after all other forces: adds the pore water's force (Eq 12's −η P^w I) to
/// `acc`, moves the Darcy fluxes of the coupled particles (the porous solve left them out)
/// and books what fixed particles gave in [`SphLedger::inflow_mass`].
#[expect(clippy::too_many_arguments, reason = "a system's parameters")]
pub fn pore_water_solve(
    mut bodies: Query<(&Body, &ElasticBody, &mut ElasticRest)>,
    config: Res<SphConfig>,
    ps: Option<Res<PorousSettings>>,
    pf: Option<ResMut<PorousFlow>>,
    mut pw: ResMut<PoreWater>,
    contacts: Option<Res<crate::elastic_stage::ContactConstraints>>,
    mut state: ResMut<SphState>,
    mut ledger: ResMut<SphLedger>,
    mut stats: ResMut<SphStats>,
) {
    let (Some(ps), Some(mut pf)) = (ps, pf) else {
        return;
    };
    let t0 = Instant::now();
    let pf = &mut *pf;
    let dt = f64::from(state.dt);
    let n = pf.zone.len();
    let by_slot = contacts.as_deref().map_or(&[][..], |c| &c.by_slot[..]);
    let mut items: Vec<(Mut<ElasticRest>, SkeletonInput)> = Vec::new();
    for (_, _, er) in &mut bodies {
        if let Some(input) = skeleton_input(&er, pf, &ps, &state, by_slot) {
            items.push((er, input));
        }
    }
    if items.is_empty() {
        return;
    }
    let mut previous = vec![0.0; n];
    for (er, input) in &items {
        for (r, &z) in input.zones.iter().enumerate() {
            if z != u32::MAX {
                previous[z as usize] = er.pore_water.get(r).copied().unwrap_or(0.0);
            }
        }
    }
    let ctx = crate::porous_stage::context(&pf.zone, &config, &ps.materials);
    let coupled = pf.state.coupled.clone();
    // Unsaturated Darcy skeleton particles close to saturation: constraints of the solve.
    let constrained: Vec<bool> = {
        let st = &pf.state;
        let darcy = ps.model == DiffusionModel::Darcy;
        (0..n)
            .map(|z| {
                darcy && !coupled[z] && !st.fixed[z] && st.saturation[z] >= CONSTRAINED_SATURATION
            })
            .collect()
    };
    // Faces open to air of the coupled and constrained particles (seepage, solved with them).
    let emission = EmissionSettings::new(config.spacing, config.nominal_fluid_mass());
    let lattice = lattice_weights_by_h(&ctx, config.spacing);
    let faces: Vec<_> = (0..n)
        .into_par_iter()
        .map(|z| {
            (coupled[z] || constrained[z])
                .then(|| seepage_face(&ctx, &pf.state, z, &emission, &lattice))
                .flatten()
        })
        .collect();
    let before = pf.state.absorbed_mass.clone();
    let mut buffers = std::mem::take(&mut pw.buffers);
    let step = {
        let skeletons: Vec<Skeleton> = items.iter().map(|(er, input)| input.skeleton(er)).collect();
        solve_pore_water(
            &ctx,
            &mut pf.state,
            &coupled,
            &constrained,
            &previous,
            &faces,
            &skeletons,
            dt,
            &pw.settings,
            &mut buffers,
        )
    };
    pw.buffers = buffers;
    for (b, (er, input)) in items.iter_mut().enumerate() {
        let taken = apply_to_skeleton(
            er,
            input,
            &step,
            b,
            &coupled,
            &ctx,
            &mut pf.state,
            &mut state,
            by_slot,
            dt,
        );
        crate::elastic_stage::book_contact_impulses(&mut ledger, taken);
    }
    // Eq 11: the liquid the Darcy fluxes moved carries its momentum, and the forces act on
    // the inertia after the move.
    crate::porous_stage::carry_moved_momentum(
        &mut state.particles,
        &pf.zone.slots,
        &before,
        &pf.state.absorbed_mass,
        true,
    );
    ledger.inflow_mass += step.boundary_inflow;
    pf.pressures_stale = true;
    pw.solves += 1;
    pw.last_unknowns = step.unknowns;
    pw.last_iterations = step.iterations;
    pw.last_residual = step.residual;
    pw.last_released = step.released;
    let elapsed = t0.elapsed();
    stats.last.forces += elapsed;
    stats.last.add_part(PORE_WATER_TIMER, elapsed);
}

/// One skeleton's rest-order inputs to the solve: its zone indices and predicted motion.
struct SkeletonInput {
    zones: Vec<u32>,
    pos: Vec<Vec3A>,
    inv_inertia: Vec<f64>,
    predicted: Vec<Vec3A>,
    normals: Vec<Vec3A>,
    biot: f64,
}

impl SkeletonInput {
    /// The solve's view of the skeleton `er` with these inputs.
    fn skeleton<'a>(&'a self, er: &'a ElasticRest) -> Skeleton<'a> {
        Skeleton {
            rest: er.rest().expect("checked by skeleton_input"),
            pos: &self.pos,
            normalisation: er.volume_normalisation,
            rest_moment: &er.rest_moment,
            volume: &er.volume,
            deformation: er.deformation(),
            inv_inertia: &self.inv_inertia,
            predicted_velocity: &self.predicted,
            constraint_normal: &self.normals,
            context_index: &self.zones,
            biot: self.biot,
        }
    }
}

/// The inputs of a body with rest data and porous particles in the zone (None otherwise):
/// positions, 1/inertia (dry plus absorbed mass; 0 for fixed and kinematic particles),
/// predicted velocities v + Δt a, contact normals and the Biot coefficient.
fn skeleton_input(
    er: &ElasticRest,
    pf: &PorousFlow,
    ps: &PorousSettings,
    state: &SphState,
    by_slot: &[ContactConstraint],
) -> Option<SkeletonInput> {
    if er.rest().is_none() || er.slots().len() != er.ids().len() {
        return None;
    }
    let zones = zone_indices(er, pf, state);
    let st = &pf.state;
    let first = zones.iter().find(|&&z| z != u32::MAX)?;
    let biot = ps.materials[st.material[*first as usize] as usize].effective_stress_factor;
    let p = &state.particles;
    let inv_inertia = er
        .slots()
        .iter()
        .map(|&k| {
            if p.dynamics[k as usize] == DynamicsKind::Free {
                1.0 / inertia(Some(pf), state, k)
            } else {
                0.0
            }
        })
        .collect();
    // Fixed and kinematic particles keep their velocity whatever their acc says.
    let predicted = er
        .slots()
        .iter()
        .map(|&k| {
            let k = k as usize;
            if p.dynamics[k] == DynamicsKind::Free {
                p.vel[k] + p.acc[k] * state.dt
            } else {
                p.vel[k]
            }
        })
        .collect();
    let pos = er.slots().iter().map(|&k| p.pos[k as usize]).collect();
    // Pressed particles: the plate takes the pore force along their contact normal.
    let normals = if by_slot.is_empty() {
        Vec::new()
    } else {
        er.slots()
            .iter()
            .map(|&k| by_slot.get(k as usize).map_or(Vec3A::ZERO, |c| c.normal))
            .collect()
    };
    Some(SkeletonInput {
        zones,
        pos,
        inv_inertia,
        predicted,
        normals,
        biot,
    })
}

/// Applies skeleton `b`'s share of `step` to `er`, the particles and the porous state: the
/// pore water's acceleration, the volume change, and the new P^w (and Ψ of the coupled
/// particles). Returns the impulse (N·s) the contact constraints took from each pressed
/// particle, with the body that pressed it, for the momentum ledger.
#[expect(
    clippy::too_many_arguments,
    reason = "the solve's outputs and where they go"
)]
fn apply_to_skeleton(
    er: &mut ElasticRest,
    input: &SkeletonInput,
    step: &PoreWaterStep,
    b: usize,
    coupled: &[bool],
    ctx: &PorousContext,
    st: &mut PorousState,
    state: &mut SphState,
    by_slot: &[ContactConstraint],
    dt: f64,
) -> Vec<(u32, [f64; 3])> {
    let acc = &step.acceleration[b];
    for (r, &k) in er.slots().iter().enumerate() {
        state.particles.acc[k as usize] += acc[r];
    }
    // What the contact constraints took goes to the pressing body.
    let taken = step.constrained_acceleration[b]
        .iter()
        .enumerate()
        .filter(|&(r, a)| *a != Vec3A::ZERO && input.inv_inertia[r] > 0.0)
        .map(|(r, a)| {
            let imp = *a * (dt / input.inv_inertia[r]) as f32;
            let body = by_slot[er.slots()[r] as usize].body;
            (body, [f64::from(imp.x), f64::from(imp.y), f64::from(imp.z)])
        })
        .collect();
    for (v, dv) in er.volume.iter_mut().zip(&step.volume_change[b]) {
        *v += dv;
    }
    for (r, &z) in input.zones.iter().enumerate() {
        if z == u32::MAX {
            continue;
        }
        let zi = z as usize;
        let p = step.pressure[zi];
        er.pore_water[r] = p;
        if coupled[zi] {
            st.pore_water_pressure[zi] = p;
            st.potential[zi] = p - st.capillary_pressure[zi] + ctx.gravity_potential(zi);
        }
    }
    taken
}
