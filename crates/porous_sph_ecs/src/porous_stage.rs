//! Porous-flow stages ([LAD08] §3–4) around the kernels of `porous_sph_core::porous`.
//!
//! Added to the schedule with run conditions on the presence of [`Porous`], so a scene
//! without porous bodies runs none of this (its `porous_flow` stage time stays zero).
//!
//! Per substep: `Gather` packs the porous components into a [`PorousState`] in the same cell
//! order as the particle arrays; `Density` computes ρ^s, φ (Eq 5), S (Eq 2) and the pressures
//! (Eq 4, 6, pore water); `PorousFlow` runs the implicit porous–porous solve every
//! `porous_dt` (multi-rate), the explicit fluid–porous exchange every substep (absorption and
//! emission into touching fluid), seepage-face emission (spawn requests), the volume floor
//! (despawn requests) and Eq 7; `Scatter` writes absorbed mass and saturation back.

use crate::components::{AbsorbedMass, Porous, Saturation};
use crate::resources::{SpawnParticle, SphConfig, SphLedger, SphRequests, SphState, SphStats};
use crate::schedule::SphStepSystems;
use bevy_ecs::prelude::*;
use glam::Vec3A;
use porous_sph_core::porous::darcy::{exchange_fluid, FluidArrays};
use porous_sph_core::porous::emission::{absorption_floor, seepage_spawns, EmissionSettings};
use porous_sph_core::porous::implicit::{exchange_porous, ImplicitSettings, ImplicitStats};
use porous_sph_core::porous::state::{
    pore_velocity, rest_solid_density, update_density, update_pressures, PorousContext,
};
use porous_sph_core::porous::{paper, DiffusionModel, Permeability, PorousMaterial, PorousState};
use porous_sph_core::Phase;
use std::time::Instant;

/// Porous-flow settings and the packed porous state of the current substep.
#[derive(Resource, Debug, Clone)]
pub struct PorousFlow {
    /// Materials, indexed by [`Porous::material`].
    pub materials: Vec<PorousMaterial>,
    /// Which model.
    pub model: DiffusionModel,
    /// Time step of the implicit porous–porous solve (s): it runs every k fluid substeps with
    /// k Δt ≥ `porous_dt` (multi-rate), so the porous stage never shrinks the fluid's Δt.
    pub porous_dt: f64,
    /// Volume floor: fluid particles below this fraction of the nominal mass are removed and
    /// their remainder placed ([LAD08] §4.1, default 0.01).
    pub volume_floor: f64,
    /// Smoothing length of shrinking fluid particles: `None` keeps the nominal h (only mass and
    /// volume shrink); `Some(r)` sets h = h0 · max(r, (m/m0)^{1/3}) ([LAD08] §4.1: h from the
    /// particle radius, bounded below so Δt stays bounded).
    pub shrink_min_ratio: Option<f32>,
    /// Implicit solver settings.
    pub implicit: ImplicitSettings,
    /// Packed porous arrays (cell order), valid between `Gather` and `Scatter`.
    pub state: PorousState,
    /// Time accumulated since the last implicit solve (s).
    pub pending_dt: f64,
    /// Stats of the last implicit solve.
    pub last_implicit: ImplicitStats,
    /// Implicit solves so far.
    pub implicit_solves: u64,
}

impl Default for PorousFlow {
    fn default() -> Self {
        Self {
            materials: Vec::new(),
            model: DiffusionModel::Darcy,
            porous_dt: 1e-3,
            volume_floor: 0.01,
            shrink_min_ratio: None,
            implicit: ImplicitSettings::default(),
            state: PorousState::default(),
            pending_dt: 0.0,
            last_implicit: ImplicitStats::default(),
            implicit_solves: 0,
        }
    }
}

fn context<'a>(
    s: &'a SphState,
    config: &'a SphConfig,
    materials: &'a [PorousMaterial],
) -> PorousContext<'a> {
    PorousContext {
        pos: &s.particles.pos,
        vel: &s.particles.vel,
        h: &s.particles.h,
        phase: &s.particles.phase,
        body: &s.particles.body,
        neighbors: &s.neighbors,
        periodic: &config.periodic,
        kernel: config.kernel,
        gravity: config.fluid.gravity,
        fluid_density: config.fluid.rest_density as f64,
        materials,
    }
}

/// `Gather`: packs porous components into [`PorousFlow::state`] in cell order.
pub fn gather_porous(
    q: Query<(&Porous, &AbsorbedMass)>,
    state: Res<SphState>,
    config: Res<SphConfig>,
    mut pf: ResMut<PorousFlow>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let n = state.particles.len();
    let v0 = (config.spacing as f64).powi(3);
    let mut st = PorousState::new(n);
    for slot in 0..n {
        if state.particles.phase[slot] != Phase::Porous {
            continue;
        }
        if let Ok((p, m)) = q.get(state.entities[slot]) {
            st.solid_mass[slot] = state.particles.mass[slot];
            st.material[slot] = p.material;
            st.absorbed_mass[slot] = m.0;
            st.rest_solid_density[slot] = p.rest_solid_density;
            st.rest_volume[slot] = v0;
            st.permeability[slot] = Permeability(p.permeability);
            st.fixed[slot] = p.fixed;
            st.seep_pending[slot] = p.seep_pending;
        }
    }
    pf.state = st;
    stats.last.porous_flow = t0.elapsed();
}

/// `Density`: rest solid density on first sight, then ρ^s, φ (Eq 5), V, S (Eq 2) and the
/// pressures P^c (Eq 4), P^p (Eq 6), P^w and Ψ.
pub fn porous_density(
    state: Res<SphState>,
    config: Res<SphConfig>,
    mut pf: ResMut<PorousFlow>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let pf = &mut *pf;
    let ctx = context(&state, &config, &pf.materials);
    if (0..ctx.len()).any(|i| ctx.is_porous(i) && pf.state.rest_solid_density[i] <= 0.0) {
        let rest = rest_solid_density(&ctx, &pf.state.solid_mass);
        for (i, r) in rest.into_iter().enumerate() {
            if ctx.is_porous(i) && pf.state.rest_solid_density[i] <= 0.0 {
                pf.state.rest_solid_density[i] = r;
            }
        }
    }
    update_density(&ctx, &mut pf.state);
    update_pressures(&ctx, &mut pf.state);
    stats.last.porous_flow += t0.elapsed();
}

/// `PorousFlow`: the mass exchange of the chosen model, seepage emission, volume floor, Eq 7.
pub fn exchange_pore_mass(
    mut state: ResMut<SphState>,
    config: Res<SphConfig>,
    mut pf: ResMut<PorousFlow>,
    mut ledger: ResMut<SphLedger>,
    mut requests: ResMut<SphRequests>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let pf = &mut *pf;
    let s = &mut *state;
    let dt = s.dt as f64;
    let nominal = config.nominal_fluid_mass();
    let mut mass = std::mem::take(&mut s.particles.mass);
    let mass_before: Vec<f64> = mass.clone();
    let (momentum, inflow, body_momentum) = {
        let ctx = context(s, &config, &pf.materials);
        match pf.model {
            DiffusionModel::Darcy => {
                pf.pending_dt += dt;
                let mut inflow = 0.0;
                if pf.pending_dt >= pf.porous_dt {
                    pf.last_implicit =
                        exchange_porous(&ctx, &mut pf.state, pf.pending_dt, &pf.implicit);
                    inflow += pf.last_implicit.boundary_inflow;
                    pf.implicit_solves += 1;
                    pf.pending_dt = 0.0;
                }
                let ex = exchange_fluid(
                    &ctx,
                    &mut pf.state,
                    FluidArrays {
                        mass: &mut mass,
                        pressure: &s.particles.pressure,
                        nominal_mass: nominal,
                    },
                    dt,
                );
                inflow += ex.boundary_inflow;
                (Some(ex.fluid_momentum_delta), inflow, ex.body_momentum)
            }
            DiffusionModel::Paper => {
                let _ = paper::step(
                    &ctx,
                    &mut pf.state,
                    FluidArrays {
                        mass: &mut mass,
                        pressure: &s.particles.pressure,
                        nominal_mass: nominal,
                    },
                    dt,
                );
                (None, 0.0, Vec::new())
            }
        }
    };
    ledger.inflow_mass += inflow;
    for (_, p) in body_momentum {
        for (acc, dp) in ledger.absorbed_momentum.iter_mut().zip(p) {
            *acc += dp;
        }
    }
    // Fluid velocities conserve momentum, m' v' = m v + Δp, written as
    // v' = v + (Δp − Δm v)/m' in f64: mass given away at the particle's own velocity leaves v
    // exactly unchanged (the naive (m v + Δp)/m' cancels catastrophically in f32 when m' ≪ m
    // and produced speeds that collapsed Δt).
    if let Some(dp) = momentum.as_ref() {
        for i in 0..mass.len() {
            if s.particles.phase[i] == Phase::Fluid && mass[i] != mass_before[i] && mass[i] > 0.0 {
                let dm = mass[i] - mass_before[i];
                let v = s.particles.vel[i];
                let excess = [
                    dp[i][0] - dm * v.x as f64,
                    dp[i][1] - dm * v.y as f64,
                    dp[i][2] - dm * v.z as f64,
                ];
                s.particles.vel[i] = v + Vec3A::new(
                    (excess[0] / mass[i]) as f32,
                    (excess[1] / mass[i]) as f32,
                    (excess[2] / mass[i]) as f32,
                );
            }
        }
    }
    {
        let ctx = context(s, &config, &pf.materials);
        if pf.model == DiffusionModel::Darcy {
            let mut settings = EmissionSettings::new(config.spacing, nominal);
            settings.seed = config.seed;
            settings.step = s.step;
            for r in seepage_spawns(&ctx, &mut pf.state, &s.particles.id, &settings, dt) {
                requests.spawn_emitted.push(SpawnParticle {
                    position: r.position,
                    velocity: r.velocity,
                    mass: r.mass,
                    h: config.nominal_h(),
                });
            }
        }
        let floor = absorption_floor(&ctx, &mut pf.state, &mut mass, nominal, pf.volume_floor);
        for i in floor.despawn {
            requests.despawn_emptied.push(s.particles.id[i]);
        }
        update_pressures(&ctx, &mut pf.state);
        pore_velocity(&ctx, &mut pf.state);
    }
    if let Some(r) = pf.shrink_min_ratio {
        let h0 = config.nominal_h();
        for ((h, m), phase) in s.particles.h.iter_mut().zip(&mass).zip(&s.particles.phase) {
            if *phase == Phase::Fluid {
                *h = h0 * ((m / nominal).max(0.0).cbrt() as f32).clamp(r, 1.0);
            }
        }
    }
    s.particles.mass = mass;
    stats.last.porous_flow += t0.elapsed();
}

/// `Scatter`: absorbed mass, saturation, rest density and pending seepage back to components.
pub fn scatter_porous(
    mut q: Query<(&mut Porous, &mut AbsorbedMass, &mut Saturation)>,
    state: Res<SphState>,
    pf: Res<PorousFlow>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    for (slot, &e) in state.entities.iter().enumerate() {
        if state.particles.phase[slot] != Phase::Porous {
            continue;
        }
        if let Ok((mut p, mut m, mut sat)) = q.get_mut(e) {
            m.0 = pf.state.absorbed_mass[slot];
            sat.0 = pf.state.saturation[slot] as f32;
            p.rest_solid_density = pf.state.rest_solid_density[slot];
            p.seep_pending = pf.state.seep_pending[slot];
        }
    }
    stats.last.porous_flow += t0.elapsed();
}

/// Adds the porous systems to the substep schedule, each after the stage's main system and
/// only when some [`Porous`] particle exists.
pub fn add_porous_systems(schedule: &mut Schedule) {
    use crate::stages;
    let has_porous = any_with_component::<Porous>;
    schedule.add_systems((
        gather_porous
            .in_set(SphStepSystems::Gather)
            .after(stages::gather::gather_particles)
            .run_if(has_porous),
        porous_density
            .in_set(SphStepSystems::Density)
            .after(stages::density::compute_density)
            .run_if(has_porous),
        exchange_pore_mass
            .in_set(SphStepSystems::PorousFlow)
            .run_if(has_porous),
        scatter_porous
            .in_set(SphStepSystems::Scatter)
            .after(stages::scatter::scatter_particles)
            .run_if(has_porous),
    ));
}

/// Inserts the porous resources.
pub fn init_porous_resources(world: &mut World) {
    world.init_resource::<PorousFlow>();
}
