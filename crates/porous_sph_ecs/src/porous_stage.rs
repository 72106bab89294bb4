//! Porous-flow stages ([LAD08] §3–4) around the kernels of `porous_sph_core::porous`.
//!
//! Added to the schedule with run conditions on the presence of [`Porous`], so a scene
//! without porous bodies runs none of this (its `porous_flow` stage time stays zero).
//!
//! The porous kernels run on compact zones ([`Zone`]), not on the whole scene: the *porous
//! zone* (porous particles and their one-ring) and its *interface* (fluid particles touching
//! porous ones and those porous particles). Both are rebuilt whenever the neighbour list is
//! (the Verlet list keeps them valid in between), so the porous stages cost in proportion to
//! the porous bodies and to the wetted surface, not to the walls and the free fluid.
//!
//! Per substep: `Neighbors` (after the list) builds or refreshes the zones and packs the
//! porous components into [`PorousFlow::state`] (zone order); `Density` computes ρ^s, φ (Eq 5)
//! and V when the geometry changed (list rebuild, or every substep for deformable bodies), then
//! S (Eq 2) and the pressures (Eq 4, 6, pore water); `PorousFlow` runs the implicit
//! porous–porous solve (pair transmissibilities cached by particle id across list rebuilds)
//! and Eq 7 every `porous_dt` (multi-rate), the explicit fluid–porous exchange on the
//! interface every substep (absorption and emission into touching fluid) with the volume floor
//! (despawn requests), and seepage-face emission (spawn requests), all on a rayon worker (so
//! that their many short parallel passes are not each handed over from the ECS thread);
//! `Scatter` writes absorbed mass and saturation back.

use crate::components::{AbsorbedMass, Particle, Porous, Saturation};
use crate::resources::{
    SpawnParticle, SphConfig, SphError, SphFault, SphLedger, SphRequests, SphState, SphStats,
};
use bevy_ecs::prelude::*;
use glam::Vec3A;
use porous_sph_core::porous::darcy::{exchange_fluid, FluidArrays};
use porous_sph_core::porous::emission::{
    absorption_floor, seepage_spawns, EmissionSettings, DEFAULT_VOLUME_FLOOR,
};
use porous_sph_core::porous::implicit::{
    exchange_porous_wet_cached, ImplicitSettings, ImplicitStats, TransmissibilityCache, WetRegion,
};
use porous_sph_core::porous::state::{
    pore_velocity, rest_solid_density, update_density, update_pressures, PorousContext,
};
use porous_sph_core::porous::zone::{Zone, ZoneParent};
use porous_sph_core::porous::{paper, DiffusionModel, Permeability, PorousMaterial, PorousState};
use porous_sph_core::{DynamicsKind, Phase};
use std::time::Instant;

/// Porous-flow configuration: materials and solver settings. Edit it at run time (a material's
/// permeability, porosity, capillary law, …) and the next substep uses it: a change marks the
/// cached geometry, pressures and pair transmissibilities of [`PorousFlow`] stale.
#[derive(Resource, Debug, Clone)]
pub struct PorousSettings {
    /// Materials, indexed by [`Porous::material`].
    pub materials: Vec<PorousMaterial>,
    /// Which model.
    pub model: DiffusionModel,
    /// Time step of the implicit porous–porous solve (s): it runs every k fluid substeps with
    /// k Δt ≥ `porous_dt` (multi-rate), so the porous stage never shrinks the fluid's Δt.
    pub porous_dt: f64,
    /// Volume floor: fluid particles below this fraction of the nominal mass are removed and
    /// their remainder placed ([LAD08] §4.1, default [`DEFAULT_VOLUME_FLOOR`]).
    pub volume_floor: f64,
    /// Smoothing length of shrinking fluid particles: `None` keeps the nominal h (only mass and
    /// volume shrink); `Some(r)` sets h = h0 · max(r, (m/m0)^{1/3}) ([LAD08] §4.1: h from the
    /// particle radius, bounded below so Δt stays bounded).
    pub shrink_min_ratio: Option<f32>,
    /// Porous bodies deform (elastic solids): ρ^s, φ and V (Eq 5) and the second moments are
    /// recomputed every substep. When false (fixed and scripted rigid bodies, the default) they
    /// are recomputed at every neighbour-list rebuild only: within a rigid body the distances,
    /// hence ρ^s, do not change (only the second-moment terms between two bodies moving
    /// relative to each other lag by at most one rebuild interval).
    pub deformable: bool,
    /// Implicit solver settings.
    pub implicit: ImplicitSettings,
}

impl Default for PorousSettings {
    fn default() -> Self {
        Self {
            materials: Vec::new(),
            model: DiffusionModel::Darcy,
            porous_dt: 1e-3,
            volume_floor: DEFAULT_VOLUME_FLOOR,
            shrink_min_ratio: None,
            deformable: false,
            implicit: ImplicitSettings::default(),
        }
    }
}

/// The zones, the packed porous state of the current substep, its caches and counters (the
/// configuration is [`PorousSettings`]).
#[derive(Resource, Debug, Clone)]
pub struct PorousFlow {
    /// The porous zone: porous particles and their one-ring; `slots` index the packed arrays.
    pub zone: Zone,
    /// The fluid–porous interface of the zone; `slots` index the zone.
    pub interface: Zone,
    /// Stable particle id of every zone member.
    pub zone_ids: Vec<u64>,
    /// Zone index of every packed slot (`u32::MAX` outside the zone).
    pub zone_of_slot: Vec<u32>,
    /// The pressures of [`PorousFlow::state`] must be recomputed (geometry or absorbed mass
    /// changed since the last evaluation).
    pub pressures_stale: bool,
    /// Packed porous arrays in zone order (entry k is zone member k), valid between
    /// `Neighbors` and `Scatter`.
    pub state: PorousState,
    /// ρ^s, φ, V and the second moments must be recomputed in this substep.
    pub geometry_dirty: bool,
    /// ρ^s, φ, V and the second moment [xx, yy, zz, xy, xz, yz] of every porous particle by
    /// id (NaN ρ^s: unknown), carried over list rebuilds for rigid bodies.
    pub geometry_by_id: Vec<[f64; 9]>,
    /// Geometry evaluations (ρ^s, φ, V, second moments) so far (diagnostics).
    pub geometry_updates: u64,
    /// Pair transmissibilities of the implicit solve by particle id, kept across list
    /// rebuilds while the particles' geometry is unchanged (it checks that itself).
    pub transmissibilities: TransmissibilityCache,
    /// Zone builds so far (diagnostics).
    pub zone_builds: u64,
    /// Time accumulated since the last implicit solve (s).
    pub pending_dt: f64,
    /// Stats of the last implicit solve.
    pub last_implicit: ImplicitStats,
    /// Implicit solves so far.
    pub implicit_solves: u64,
    /// Wet region of the last implicit solve.
    pub last_wet_region: WetRegion,
    /// Anisotropic permeabilities fitted to the lattice so far, by (tensor, h bits)
    /// ([`porous_sph_core::porous::anisotropy`]): a body has a handful of distinct tensors.
    pub permeability_fits: Vec<([[f64; 3]; 3], u32, Permeability)>,
}

/// Rings of dry porous particles around the wet ones that the implicit solve includes
/// ([`exchange_porous_wet_cached`]): the front moves far less than one spacing per porous step
/// in practice, and a solve whose front reaches the outer ring is redone on the whole body.
pub const WET_REGION_RINGS: usize = 2;

impl PorousFlow {
    /// The packed slot of every interface particle (interface order).
    pub fn interface_slots(&self) -> Vec<usize> {
        self.interface
            .slots
            .iter()
            .map(|&k| self.zone.slots[k as usize] as usize)
            .collect()
    }
}

impl Default for PorousFlow {
    fn default() -> Self {
        Self {
            zone: Zone::default(),
            interface: Zone::default(),
            zone_ids: Vec::new(),
            zone_of_slot: Vec::new(),
            pressures_stale: true,
            state: PorousState::default(),
            geometry_dirty: true,
            geometry_by_id: Vec::new(),
            geometry_updates: 0,
            transmissibilities: TransmissibilityCache::default(),
            zone_builds: 0,
            pending_dt: 0.0,
            last_implicit: ImplicitStats::default(),
            implicit_solves: 0,
            last_wet_region: WetRegion::default(),
            permeability_fits: Vec::new(),
        }
    }
}

pub(crate) fn context<'a>(
    zone: &'a Zone,
    config: &'a SphConfig,
    materials: &'a [PorousMaterial],
) -> PorousContext<'a> {
    zone.context(
        &config.periodic,
        config.kernel,
        config.fluid.gravity,
        config.fluid.rest_density as f64,
        materials,
    )
}

/// Pore-water pressure of a fixed particle that stands for a reservoir with its free surface
/// at `water_level` (height along −g): P^w = ρ_f |g| (level − height), hydrostatic below the
/// surface, 0 without gravity (Pa). Ψ = P^w − P^c − ρ_f g·x is then the same constant
/// ρ_f |g| level at every reservoir particle, as in still water; a reservoir particle above
/// its level keeps that Ψ too (clamping P^w at 0 there raised the head by about dx/2 when a
/// reservoir's top layer stuck out above its level: +1.3 % on the two-layer Darcy column).
fn reservoir_pressure(c: &Porous, x: Vec3A, config: &SphConfig) -> f64 {
    let (Some(level), true) = (c.water_level, c.fixed) else {
        return 0.0;
    };
    let g = config.fluid.gravity;
    let g_len = g.length() as f64;
    if g_len == 0.0 {
        return 0.0;
    }
    let height = -(g.dot(x) as f64) / g_len;
    config.fluid.rest_density as f64 * g_len * (level - height)
}

/// The permeability of a particle with tensor `tensor` (m²) and smoothing length `h` (m) with
/// its pair law: isotropic as is, anisotropic fitted to the scene's lattice once per distinct
/// (tensor, h) and looked up in `fits` after that.
fn pair_permeability(
    fits: &mut Vec<([[f64; 3]; 3], u32, Permeability)>,
    tensor: [[f64; 3]; 3],
    h: f32,
    config: &SphConfig,
) -> Permeability {
    let k = Permeability::new(tensor);
    if k.is_isotropic() {
        return k;
    }
    if let Some((_, _, fit)) = fits
        .iter()
        .find(|(t, hb, _)| *hb == h.to_bits() && *t == tensor)
    {
        return *fit;
    }
    let fit = k.fitted_to_lattice(config.kernel, h, config.spacing);
    fits.push((tensor, h.to_bits(), fit));
    fit
}

/// `Neighbors` (after the list is built): rebuilds the porous zone and its interface when the
/// list was rebuilt, else refreshes their positions, velocities and h; then packs the porous
/// components into [`PorousFlow::state`] in zone order.
pub fn gather_porous(
    q: Query<(&Particle, &Porous, &AbsorbedMass)>,
    state: Res<SphState>,
    config: Res<SphConfig>,
    ps: Res<PorousSettings>,
    mut pf: ResMut<PorousFlow>,
    mut stats: ResMut<SphStats>,
    mut fault: ResMut<SphFault>,
) {
    let t0 = Instant::now();
    let pf = &mut *pf;
    let p = &state.particles;
    if ps.is_changed() {
        // Materials or settings edited (or first run): nothing cached from the old ones holds.
        pf.geometry_dirty = true;
        pf.pressures_stale = true;
        pf.geometry_by_id.clear();
        pf.transmissibilities = TransmissibilityCache::default();
        pf.permeability_fits.clear();
    }
    let stale = pf.zone_builds == 0
        || state.rebuild
        || pf.zone.slots.last().is_some_and(|&s| s as usize >= p.len());
    if stale {
        pf.zone = Zone::porous(ZoneParent {
            pos: &p.pos,
            vel: &p.vel,
            h: &p.h,
            phase: &p.phase,
            body: &p.body,
            neighbors: &state.neighbors,
        });
        pf.interface = pf.zone.interface();
        pf.zone_ids = pf.zone.gather(&p.id);
        pf.zone_of_slot.clear();
        pf.zone_of_slot.resize(p.len(), u32::MAX);
        for (k, &slot) in pf.zone.slots.iter().enumerate() {
            pf.zone_of_slot[slot as usize] = k as u32;
        }
        pf.state = PorousState::new(pf.zone.len());
        pf.geometry_dirty = true;
        pf.zone_builds += 1;
    } else {
        pf.zone.refresh(&p.pos, &p.vel, &p.h);
        let z = &pf.zone;
        pf.interface.refresh(&z.pos, &z.vel, &z.h);
    }
    let v0 = (config.spacing as f64).powi(3);
    let st = &mut pf.state;
    let zone_of_slot = &pf.zone_of_slot;
    let fits = &mut pf.permeability_fits;
    let mut changed = stale;
    for (particle, c, m) in &q {
        let Some(slot) = state.slot_of(particle.id()) else {
            continue;
        };
        let Some(material) = ps.materials.get(c.material as usize) else {
            if fault.0.is_none() {
                fault.0 = Some(SphError::InvalidParticle {
                    particle: particle.id(),
                    stage: "Neighbors (porous zones)",
                    reason: format!(
                        "porous material {} is not registered (PorousSettings has {} \
                         materials)",
                        c.material,
                        ps.materials.len()
                    ),
                });
            }
            continue;
        };
        let k = zone_of_slot[slot] as usize;
        if k == u32::MAX as usize {
            continue;
        }
        // Ψ holds −ρ g·x: a moving body needs fresh pressures too.
        changed |= st.absorbed_mass[k] != m.0
            || st.seep_pending[k] != c.seep_pending
            || p.vel[slot] != Vec3A::ZERO;
        st.solid_mass[k] = p.mass[slot];
        st.material[k] = c.material;
        st.absorbed_mass[k] = m.0;
        st.rest_solid_density[k] = c.rest_solid_density;
        st.rest_volume[k] = v0;
        let tensor = c.permeability.unwrap_or(material.permeability.tensor);
        st.permeability[k] = pair_permeability(fits, tensor, p.h[slot], &config);
        st.fixed[k] = c.fixed;
        let fixed_pressure = reservoir_pressure(c, p.pos[slot], &config);
        changed |= st.fixed_pressure[k] != fixed_pressure;
        st.fixed_pressure[k] = fixed_pressure;
        st.seep_pending[k] = c.seep_pending;
        st.fixed_given[k] = c.fixed_given;
    }
    pf.pressures_stale |= changed;
    stats.last.porous_flow = t0.elapsed();
}

/// `Density`: rest solid density on first sight; ρ^s, φ (Eq 5), V and the second moments when
/// the geometry changed; then S (Eq 2) and the pressures P^c (Eq 4), P^p (Eq 6), P^w and Ψ.
pub fn porous_density(
    config: Res<SphConfig>,
    ps: Res<PorousSettings>,
    mut pf: ResMut<PorousFlow>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let pf = &mut *pf;
    if pf.geometry_dirty || ps.deformable {
        let ctx = context(&pf.zone, &config, &ps.materials);
        if (0..ctx.len()).any(|i| ctx.is_porous(i) && pf.state.rest_solid_density[i] <= 0.0) {
            let rest = rest_solid_density(&ctx, &pf.state.solid_mass);
            for (i, r) in rest.into_iter().enumerate() {
                if ctx.is_porous(i) && pf.state.rest_solid_density[i] <= 0.0 {
                    pf.state.rest_solid_density[i] = r;
                }
            }
        }
        if ps.deformable || !restore_geometry(pf) {
            let ctx = context(&pf.zone, &config, &ps.materials);
            update_density(&ctx, &mut pf.state);
            store_geometry(pf);
            pf.geometry_updates += 1;
        }
        pf.geometry_dirty = false;
        pf.pressures_stale = true;
    }
    if pf.pressures_stale {
        let ctx = context(&pf.zone, &config, &ps.materials);
        update_pressures(&ctx, &mut pf.state);
        pf.pressures_stale = false;
    }
    stats.last.porous_flow += t0.elapsed();
}

/// Restores ρ^s, φ, V and the second moments of the zone's porous particles from
/// [`PorousFlow::geometry_by_id`] when that is exact: every particle is known and the bodies
/// are rigid relative to each other (one porous body, or none of them moving). Returns false
/// when they must be recomputed.
fn restore_geometry(pf: &mut PorousFlow) -> bool {
    let z = &pf.zone;
    let porous = |k: &usize| z.phase[*k] == Phase::Porous;
    let mut bodies = (0..z.len()).filter(porous).map(|k| z.body[k]);
    let first = bodies.next();
    let several = first.is_some_and(|b| bodies.any(|c| c != b));
    let moving = (0..z.len()).filter(porous).any(|k| z.vel[k] != Vec3A::ZERO);
    if several && moving {
        return false;
    }
    let cache = &pf.geometry_by_id;
    let known = (0..z.len()).filter(porous).all(|k| {
        cache
            .get(pf.zone_ids[k] as usize)
            .is_some_and(|g| !g[0].is_nan())
    });
    if !known {
        return false;
    }
    let st = &mut pf.state;
    for k in (0..z.len()).filter(porous) {
        let g = &cache[pf.zone_ids[k] as usize];
        st.solid_density[k] = g[0];
        st.porosity[k] = g[1];
        st.volume[k] = g[2];
        st.second_moment[k].copy_from_slice(&g[3..9]);
    }
    true
}

/// Records the geometry just computed, by particle id.
fn store_geometry(pf: &mut PorousFlow) {
    let z = &pf.zone;
    let max_id = pf
        .zone_ids
        .iter()
        .copied()
        .max()
        .map_or(0, |m| m as usize + 1);
    if pf.geometry_by_id.len() < max_id {
        pf.geometry_by_id.resize(max_id, [f64::NAN; 9]);
    }
    let st = &pf.state;
    for k in 0..z.len() {
        if z.phase[k] == Phase::Porous {
            let g = &mut pf.geometry_by_id[pf.zone_ids[k] as usize];
            g[0] = st.solid_density[k];
            g[1] = st.porosity[k];
            g[2] = st.volume[k];
            g[3..9].copy_from_slice(&st.second_moment[k]);
        }
    }
}

/// Fluid velocities conserve momentum, m' v' = m v + Δp, written as v' = v + (Δp − Δm v)/m'
/// in f64: mass given away at the particle's own velocity leaves v exactly unchanged (the
/// naive (m v + Δp)/m' cancels catastrophically in f32 when m' ≪ m and produced speeds that
/// collapsed Δt).
fn momentum_update(v: Vec3A, m_old: f64, m_new: f64, dp: [f64; 3]) -> Vec3A {
    let dm = m_new - m_old;
    let excess = [
        dp[0] - dm * v.x as f64,
        dp[1] - dm * v.y as f64,
        dp[2] - dm * v.z as f64,
    ];
    v + Vec3A::new(
        (excess[0] / m_new) as f32,
        (excess[1] / m_new) as f32,
        (excess[2] / m_new) as f32,
    )
}

/// [LAD08] Eq 11 for liquid moved between porous particles (the porous and pore-water
/// solves' Darcy fluxes): within each free body the liquid the donors gave (absorbed mass
/// `before` → `after`, by zone index, `slots` the particles' packed slots) carries their
/// mass-weighted mean velocity to the receivers, v' = (M v + Δm v̄)/(M + Δm), so the body's
/// momentum Σ (dry + absorbed) v is kept. Without it liquid soaking into a moving sponge's
/// interior, received at the receivers' velocity, changed the momentum of sponge plus liquid
/// by 1 % (measured, `porous_body_takes_up_the_momentum_of_the_liquid_it_absorbs` at
/// K = 1e-9 m²). With `rescale_acc` the accelerations already summed (forces over the
/// inertia before the move) are rescaled to the inertia after it, so each force still
/// changes the momentum by itself times Δt.
pub(crate) fn carry_moved_momentum(
    p: &mut porous_sph_core::state::ParticleArrays,
    slots: &[u32],
    before: &[f64],
    after: &[f64],
    rescale_acc: bool,
) {
    use std::collections::BTreeMap;
    let free = |g: usize| p.dynamics[g] == DynamicsKind::Free && p.phase[g] == Phase::Porous;
    // Per body: (mass given, momentum it carried).
    let mut given: BTreeMap<u32, (f64, [f64; 3])> = BTreeMap::new();
    for (z, &g) in slots.iter().enumerate() {
        let (g, dm) = (g as usize, after[z] - before[z]);
        if dm < 0.0 && free(g) {
            let e = given.entry(p.body[g]).or_insert((0.0, [0.0; 3]));
            e.0 -= dm;
            for (a, v) in e.1.iter_mut().zip(p.vel[g].to_array()) {
                *a -= dm * f64::from(v);
            }
        }
    }
    if given.is_empty() {
        return;
    }
    for (z, &g) in slots.iter().enumerate() {
        let (g, dm) = (g as usize, after[z] - before[z]);
        if rescale_acc && dm != 0.0 && free(g) {
            let (old, new) = (p.mass[g] + before[z], p.mass[g] + after[z]);
            p.acc[g] *= (old / new) as f32;
        }
        if dm <= 0.0 || !free(g) {
            continue;
        }
        let Some(&(m, mom)) = given.get(&p.body[g]) else {
            continue;
        };
        let mean = mom.map(|c| c / m);
        let m_new = p.mass[g] + after[z];
        p.vel[g] = momentum_update(p.vel[g], m_new - dm, m_new, mean.map(|c| c * dm));
    }
}

/// `PorousFlow`: the mass exchange of the chosen model, the volume floor, seepage emission,
/// Eq 7.
pub fn exchange_pore_mass(
    mut state: ResMut<SphState>,
    config: Res<SphConfig>,
    ps: Res<PorousSettings>,
    mut pf: ResMut<PorousFlow>,
    mut ledger: ResMut<SphLedger>,
    mut requests: ResMut<SphRequests>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    let pf = &mut *pf;
    let s = &mut *state;
    let ledger = &mut *ledger;
    let requests = &mut *requests;
    let config = &*config;
    rayon::scope(|_| exchange_on_zones(s, config, &ps, pf, ledger, requests));
    stats.last.porous_flow += t0.elapsed();
}

/// The body of [`exchange_pore_mass`], run on a rayon worker: the kernels it calls make many
/// short parallel passes, each of which would otherwise be handed from the ECS thread to the
/// pool and back.
fn exchange_on_zones(
    s: &mut SphState,
    config: &SphConfig,
    ps: &PorousSettings,
    pf: &mut PorousFlow,
    ledger: &mut SphLedger,
    requests: &mut SphRequests,
) {
    match ps.model {
        DiffusionModel::Darcy => {
            darcy_porous_flow(s, config, ps, pf, ledger);
            if !pf.interface.is_empty() {
                interface_exchange(s, config, ps, pf, ledger, requests);
            }
            seepage_emission(s, config, ps, pf, requests);
        }
        DiffusionModel::Paper => paper_exchange(s, config, ps, pf, requests),
    }
    if let Some(r) = ps.shrink_min_ratio {
        let nominal = config.nominal_fluid_mass();
        let h0 = config.nominal_h();
        let p = &mut s.particles;
        for ((h, m), phase) in p.h.iter_mut().zip(&p.mass).zip(&p.phase) {
            if *phase == Phase::Fluid {
                *h = h0 * ((m / nominal).max(0.0).cbrt() as f32).clamp(r, 1.0);
            }
        }
    }
}

/// Darcy model: the implicit porous–porous solve on the wet region once `porous_dt` has
/// accumulated (the moved liquid carries its momentum), then the pore velocity of Eq 7.
fn darcy_porous_flow(
    s: &mut SphState,
    config: &SphConfig,
    ps: &PorousSettings,
    pf: &mut PorousFlow,
    ledger: &mut SphLedger,
) {
    pf.pending_dt += s.dt as f64;
    if pf.pending_dt < ps.porous_dt {
        return;
    }
    let zctx = context(&pf.zone, config, &ps.materials);
    let before = pf.state.absorbed_mass.clone();
    let (stats, region) = exchange_porous_wet_cached(
        &zctx,
        &mut pf.state,
        pf.pending_dt,
        &ps.implicit,
        WET_REGION_RINGS,
        &pf.zone_ids,
        &mut pf.transmissibilities,
    );
    pf.last_implicit = stats;
    pf.last_wet_region = region;
    carry_moved_momentum(
        &mut s.particles,
        &pf.zone.slots,
        &before,
        &pf.state.absorbed_mass,
        false,
    );
    ledger.inflow_mass += pf.last_implicit.boundary_inflow;
    pf.implicit_solves += 1;
    pf.pending_dt = 0.0;
    // [LAD08] Eq 7 at the cadence of the porous flow it describes.
    pore_velocity(&zctx, &mut pf.state);
}

/// Darcy model: the explicit fluid–porous exchange and the volume floor on the interface
/// (fluid particles beside porous ones), with the momentum of the liquid moved (Eq 11).
fn interface_exchange(
    s: &mut SphState,
    config: &SphConfig,
    ps: &PorousSettings,
    pf: &mut PorousFlow,
    ledger: &mut SphLedger,
    requests: &mut SphRequests,
) {
    let dt = s.dt as f64;
    let nominal = config.nominal_fluid_mass();
    let iz = &pf.interface;
    let global = pf.interface_slots();
    let mut sub = pf.state.select(&iz.slots);
    let mass_before: Vec<f64> = global.iter().map(|&g| s.particles.mass[g]).collect();
    let pressure: Vec<f32> = global.iter().map(|&g| s.particles.pressure[g]).collect();
    let mut mass = mass_before.clone();
    let ictx = context(iz, config, &ps.materials);
    let ex = exchange_fluid(
        &ictx,
        &mut sub,
        FluidArrays {
            mass: &mut mass,
            pressure: &pressure,
            nominal_mass: nominal,
        },
        dt,
    );
    ledger.inflow_mass += ex.boundary_inflow;
    // [LAD08] Eq 11: a free porous particle takes up the momentum of the liquid it
    // absorbs; what fixed and kinematic bodies take is booked.
    let mut received = ex.porous_received.clone();
    let mut momentum_in = ex.porous_momentum_in.clone();
    for (k, &g) in global.iter().enumerate() {
        if iz.phase[k] == Phase::Porous && s.particles.dynamics[g] != DynamicsKind::Free {
            for (acc, dp) in ledger.absorbed_momentum.iter_mut().zip(momentum_in[k]) {
                *acc += dp;
            }
        }
    }
    // A particle emptied below the volume floor is removed right after (its remainder
    // placed): its velocity is left alone. Dividing its momentum change by a remainder of
    // 1e-12 of its mass turned round-off into 1e4–1e5 m/s.
    let keep = ps.volume_floor * nominal;
    for (k, &g) in global.iter().enumerate() {
        if iz.phase[k] == Phase::Fluid && mass[k] != mass_before[k] && mass[k] >= keep {
            s.particles.vel[g] = momentum_update(
                s.particles.vel[g],
                mass_before[k],
                mass[k],
                ex.fluid_momentum_delta[k],
            );
        }
    }
    let floor = absorption_floor(&ictx, &mut sub, &mut mass, nominal, ps.volume_floor);
    for pl in &floor.placements {
        if iz.phase[pl.to] == Phase::Porous {
            let v = s.particles.vel[global[pl.from]];
            received[pl.to] += pl.mass;
            for (a, c) in momentum_in[pl.to].iter_mut().zip(v.to_array()) {
                *a += pl.mass * f64::from(c);
            }
        }
    }
    for (k, &g) in global.iter().enumerate() {
        if iz.phase[k] == Phase::Porous
            && s.particles.dynamics[g] == DynamicsKind::Free
            && received[k] > 0.0
        {
            let m_new = s.particles.mass[g] + sub.absorbed_mass[k];
            s.particles.vel[g] = momentum_update(
                s.particles.vel[g],
                m_new - received[k],
                m_new,
                momentum_in[k],
            );
        }
    }
    for k in floor.despawn {
        requests.despawn_emptied.push(s.particles.id[global[k]]);
    }
    update_pressures(&ictx, &mut sub);
    pf.state.assign_exchanged(&sub, &iz.slots);
    for (k, &g) in global.iter().enumerate() {
        if iz.phase[k] == Phase::Fluid {
            s.particles.mass[g] = mass[k];
        }
    }
}

/// Darcy model: liquid seeping out of open faces spawned as droplets (a free particle takes
/// the recoil), then the pressures of the particles it left.
fn seepage_emission(
    s: &mut SphState,
    config: &SphConfig,
    ps: &PorousSettings,
    pf: &mut PorousFlow,
    requests: &mut SphRequests,
) {
    let dt = s.dt as f64;
    let zctx = context(&pf.zone, config, &ps.materials);
    let mut settings = EmissionSettings::new(config.spacing, config.nominal_fluid_mass());
    settings.seed = config.seed;
    settings.step = s.step;
    let before: f64 = pf.state.absorbed_mass.iter().sum();
    for r in seepage_spawns(&zctx, &mut pf.state, &pf.zone_ids, &settings, dt) {
        // The droplet leaves with the Darcy flux on top of the particle's velocity: a free
        // particle takes the recoil, so the pair keeps its momentum.
        let g = pf.zone.slots[r.source] as usize;
        if s.particles.dynamics[g] == DynamicsKind::Free {
            let left = s.particles.mass[g] + pf.state.absorbed_mass[r.source];
            let v = s.particles.vel[g];
            s.particles.vel[g] = v - (r.velocity - v) * (r.mass / left) as f32;
        }
        requests.spawn_emitted.push(SpawnParticle {
            position: r.position,
            velocity: r.velocity,
            mass: r.mass,
            h: config.nominal_h(),
        });
    }
    // Seepage debited some particles: their S and pressures follow.
    if pf.state.absorbed_mass.iter().sum::<f64>() != before {
        update_pressures(&zctx, &mut pf.state);
    }
}

/// Paper model: Eq 3, 7–9 on the porous zone (explicit, pair-limited), then the volume
/// floor, the pressures and the pore velocity.
fn paper_exchange(
    s: &mut SphState,
    config: &SphConfig,
    ps: &PorousSettings,
    pf: &mut PorousFlow,
    requests: &mut SphRequests,
) {
    let nominal = config.nominal_fluid_mass();
    let zctx = context(&pf.zone, config, &ps.materials);
    let mut mass = pf.zone.gather(&s.particles.mass);
    let pressure = pf.zone.gather(&s.particles.pressure);
    let _ = paper::step(
        &zctx,
        &mut pf.state,
        FluidArrays {
            mass: &mut mass,
            pressure: &pressure,
            nominal_mass: nominal,
        },
        s.dt as f64,
    );
    let floor = absorption_floor(&zctx, &mut pf.state, &mut mass, nominal, ps.volume_floor);
    for k in floor.despawn {
        requests.despawn_emptied.push(pf.zone_ids[k]);
    }
    update_pressures(&zctx, &mut pf.state);
    pore_velocity(&zctx, &mut pf.state);
    for (k, &g) in pf.zone.slots.iter().enumerate() {
        if pf.zone.phase[k] == Phase::Fluid {
            s.particles.mass[g as usize] = mass[k];
        }
    }
}

/// `Scatter`: absorbed mass, saturation, rest density and pending seepage back to components.
pub fn scatter_porous(
    mut q: Query<(&Particle, &mut Porous, &mut AbsorbedMass, &mut Saturation)>,
    state: Res<SphState>,
    pf: Res<PorousFlow>,
    mut stats: ResMut<SphStats>,
) {
    let t0 = Instant::now();
    for (particle, mut p, mut m, mut sat) in &mut q {
        let Some(slot) = state.slot_of(particle.id()) else {
            continue;
        };
        let k = pf.zone_of_slot[slot] as usize;
        if k == u32::MAX as usize {
            continue;
        }
        m.0 = pf.state.absorbed_mass[k];
        sat.0 = pf.state.saturation[k] as f32;
        p.rest_solid_density = pf.state.rest_solid_density[k];
        p.seep_pending = pf.state.seep_pending[k];
        p.fixed_given = pf.state.fixed_given[k];
    }
    stats.last.porous_flow += t0.elapsed();
}

/// Adds the porous systems to the substep schedule, each in its set, and only when some
/// [`Porous`] particle exists.
pub fn add_porous_systems(schedule: &mut Schedule) {
    use crate::schedule::StageSystems as St;
    let has_porous = any_with_component::<Porous>;
    schedule.add_systems((
        gather_porous.in_set(St::PorousZones).run_if(has_porous),
        porous_density
            .in_set(St::PorousDensity)
            .run_if(has_porous)
            .run_if(no_fault),
        exchange_pore_mass
            .in_set(St::PorousExchange)
            .run_if(has_porous)
            .run_if(no_fault),
        scatter_porous
            .in_set(St::PorousScatter)
            .run_if(has_porous)
            .run_if(no_fault),
    ));
}

/// Run condition: no stage has reported a fault in this substep (the porous stages do not
/// run on a state that `gather_porous` refused).
pub fn no_fault(fault: Res<SphFault>) -> bool {
    fault.0.is_none()
}

/// Inserts the porous resources.
pub fn init_porous_resources(world: &mut World) {
    world.init_resource::<PorousSettings>();
    world.init_resource::<PorousFlow>();
}
