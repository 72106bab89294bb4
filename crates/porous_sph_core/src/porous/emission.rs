//! Emission at a seepage face (\[LAD08\] §4.2) and the absorption volume floor (§4.1).
//!
//! **Seepage face.** A porous surface particle i with no fluid particle in its support emits
//! when its potential exceeds the exterior's, Ψ_i > Ψ_ext = 0 − ρ_f g·x_ext at the point
//! x_ext = x_i + dx n one spacing outside along the outward normal n = −∇c/|∇c|,
//! ∇c_i = Σ_{j ∈ body(i)} V_j ∇_iW_ij (colour-field gradient). Ψ_i > Ψ_ext needs full pores
//! and P^w > 0 (plus the gravity drop to x_ext). The rate is the two-point flux to a virtual
//! nominal fluid particle at x_ext, limited so that Ψ_i does not drop below Ψ_ext; that mass
//! is debited at once into [`PorousState::seep_pending`] (still counted as liquid). When the
//! pending mass reaches [`EmissionSettings::min_spawn_fraction`] of the nominal mass, a spawn
//! request is produced at x_ext, or — when another particle is closer than
//! `min_distance_ratio`·dx — at the first of `max_tries` random points in a sphere of half the
//! particle radius around it \[AHB07\], keyed by `SplitMix64::keyed(seed, id, step)`; never within
//! `solid_clearance_ratio`·dx of a solid particle.
//!
//! **Volume floor.** [`absorption_floor`] places the remainder of fluid particles lighter than
//! the floor (default 1 % of nominal) into porous neighbours with room, else into the nearest
//! fluid particle, keeping totals exact, and lists the particles to despawn.

use super::state::{PorousContext, PorousState};
use crate::rng::SplitMix64;
use glam::Vec3A;
use rayon::prelude::*;

/// Settings of seepage emission.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmissionSettings {
    /// Particle spacing dx (m).
    pub dx: f32,
    /// Nominal fluid particle mass (kg).
    pub nominal_mass: f64,
    /// Pending mass, as a fraction of nominal, that triggers a spawn (default 0.05).
    pub min_spawn_fraction: f64,
    /// Spawn threshold distance to any existing particle, in dx (default 0.5) \[AHB07\].
    pub min_distance_ratio: f32,
    /// Smallest distance of a spawn to a solid particle, in dx (default 0.5).
    pub solid_clearance_ratio: f32,
    /// Random samples tried when the target is too close to a particle (default 16).
    pub max_tries: u32,
    /// |∇c| h above which a porous particle counts as a surface particle (dimensionless,
    /// default 0.2; ≈ 0 in the bulk, ≈ 0.5–1 on a flat face at h = 1.2 dx).
    pub surface_threshold: f32,
    /// Scene seed of the keyed random sampling.
    pub seed: u64,
    /// Step number (key of the sampling).
    pub step: u64,
}

impl EmissionSettings {
    /// Defaults for spacing `dx` and nominal mass `nominal_mass`.
    pub fn new(dx: f32, nominal_mass: f64) -> Self {
        Self {
            dx,
            nominal_mass,
            min_spawn_fraction: 0.05,
            min_distance_ratio: 0.5,
            solid_clearance_ratio: 0.5,
            max_tries: 16,
            surface_threshold: 0.2,
            seed: 0,
            step: 0,
        }
    }
}

/// A fluid particle the ECS must spawn (`Topology` stage).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpawnRequest {
    /// Position (m).
    pub position: Vec3A,
    /// Velocity (m/s): the solid's plus the Darcy flux φ v^p.
    pub velocity: Vec3A,
    /// Mass (kg), already debited from the source.
    pub mass: f64,
    /// Index of the emitting porous particle.
    pub source: usize,
}

/// Outward unit normal −∇c/|∇c| and |∇c| h of porous particle `i`, c the colour field of
/// porous matter of every body: a face where two porous bodies touch (a sponge standing in a
/// saturated reservoir, two sponges pressed together) is not a seepage face — liquid crosses it
/// by the porous–porous exchange — so it must not look like one.
pub fn surface_normal(ctx: &PorousContext, st: &PorousState, i: usize) -> (Vec3A, f32) {
    let mut g = Vec3A::ZERO;
    for &j in ctx.neighbors.of(i) {
        let j = j as usize;
        if ctx.is_porous(j) {
            let (xij, r) = ctx.delta(i, j);
            g += ctx.kernel.grad_sym(xij, r, ctx.h[i], ctx.h[j]) * st.volume[j] as f32;
        }
    }
    let len = g.length();
    if len > 0.0 {
        (-g / len, len * ctx.h[i])
    } else {
        (Vec3A::ZERO, 0.0)
    }
}

/// Seepage-face emission over `dt` (s): debits the seeping mass into `seep_pending` and
/// returns the spawn requests (pending reset to 0 for those). `ids` are the stable particle
/// ids (length N). Call after [`super::darcy::exchange_fluid`]; then refresh pressures.
pub fn seepage_spawns(
    ctx: &PorousContext,
    st: &mut PorousState,
    ids: &[u64],
    settings: &EmissionSettings,
    dt: f64,
) -> Vec<SpawnRequest> {
    let n = ctx.len();
    let rho = ctx.fluid_density;
    let dx = settings.dx;
    // Parallel pass: candidates and seeping mass.
    let cand: Vec<Option<(Vec3A, f64)>> = (0..n)
        .into_par_iter()
        .map(|i| {
            if !ctx.is_porous(i) || st.fixed[i] {
                return None;
            }
            // Cheap necessary condition first (most particles fail it: unsaturated pores have
            // P^w − P^c < 0): Ψ_i > Ψ_ext ≥ −ρ_f g·x_i − ρ_f |g| dx.
            let gravity_drop = rho * ctx.gravity.length() as f64 * dx as f64;
            if st.potential[i] - ctx.gravity_potential(i) <= -gravity_drop {
                return None;
            }
            if ctx
                .neighbors
                .of(i)
                .iter()
                .any(|&j| ctx.is_fluid(j as usize))
            {
                return None;
            }
            let (nrm, mag) = surface_normal(ctx, st, i);
            if mag < settings.surface_threshold {
                return None;
            }
            let x_ext = ctx.pos[i] + nrm * dx;
            let g = ctx.gravity;
            let psi_ext = -rho
                * (g.x as f64 * x_ext.x as f64
                    + g.y as f64 * x_ext.y as f64
                    + g.z as f64 * x_ext.z as f64);
            let dpsi = st.potential[i] - psi_ext;
            if dpsi <= 0.0 {
                return None;
            }
            let mat = &ctx.materials[st.material[i] as usize];
            // Two-point flux to a virtual nominal fluid particle at x_ext (same pair formula).
            let k = st.permeability[i].along(nrm);
            let h = ctx.h[i] as f64;
            let r = dx as f64;
            let dw = ctx.kernel.dw_dr(dx, ctx.h[i]).abs() as f64;
            let v_f = settings.nominal_mass / rho;
            let q = super::state::moment_along(&st.second_moment[i], nrm);
            let corr = if q > 0.0 {
                (1.0 / q).clamp(
                    1.0 / super::state::MAX_MOMENT_CORRECTION,
                    super::state::MAX_MOMENT_CORRECTION,
                )
            } else {
                1.0
            };
            let t = rho * 2.0 * k / mat.liquid_viscosity * st.volume[i] * v_f * (r * dw)
                / (r * r + super::FLUX_EPS * h * h)
                * corr;
            let kr = super::constitutive::relative_permeability(
                st.saturation[i],
                mat.relative_permeability_exponent,
            );
            let rate_mass = dt * t * kr * dpsi;
            // No overshoot: Ψ_i may not drop below Ψ_ext.
            let keep = rho * st.pore_volume(i) * st.saturation_at_potential(ctx, i, psi_ext);
            let m = (st.absorbed_mass[i] - keep)
                .max(0.0)
                .min(rate_mass)
                .min(st.absorbed_mass[i]);
            if m > 0.0 {
                Some((nrm, m))
            } else {
                None
            }
        })
        .collect();
    let mut out = Vec::new();
    let min_d = settings.min_distance_ratio * dx;
    let clear = settings.solid_clearance_ratio * dx;
    let radius = (3.0 * (settings.nominal_mass / rho) / (4.0 * std::f64::consts::PI)).cbrt() as f32;
    for i in 0..n {
        let Some((nrm, m)) = cand[i] else { continue };
        st.absorbed_mass[i] -= m;
        st.seep_pending[i] += m;
        if st.seep_pending[i] < settings.min_spawn_fraction * settings.nominal_mass {
            continue;
        }
        let target = ctx.pos[i] + nrm * dx;
        let ok = |p: Vec3A, out: &[SpawnRequest]| {
            for &j in ctx.neighbors.of(i) {
                let j = j as usize;
                let d = ctx.periodic.delta(p, ctx.pos[j]).length();
                if d < min_d || (ctx.phase[j].is_solid() && d < clear) {
                    return false;
                }
            }
            if ctx.periodic.delta(p, ctx.pos[i]).length() < clear.max(min_d) {
                return false;
            }
            out.iter()
                .all(|s| ctx.periodic.delta(p, s.position).length() >= min_d)
        };
        let mut pos = None;
        if ok(target, &out) {
            pos = Some(target);
        } else {
            let mut rng = SplitMix64::keyed(settings.seed, ids[i], settings.step);
            for _ in 0..settings.max_tries {
                // Uniform in the ball of radius r/2 by rejection from the cube.
                let v = loop {
                    let v = Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0
                        - Vec3A::ONE;
                    if v.length_squared() <= 1.0 {
                        break v;
                    }
                };
                let p = target + v * (0.5 * radius);
                if ok(p, &out) {
                    pos = Some(p);
                    break;
                }
            }
        }
        if let Some(p) = pos {
            let darcy_flux = st.pore_velocity[i] * st.porosity[i] as f32;
            out.push(SpawnRequest {
                position: ctx.periodic.wrap(p),
                velocity: ctx.vel[i] + darcy_flux,
                mass: st.seep_pending[i],
                source: i,
            });
            st.seep_pending[i] = 0.0;
        }
    }
    out
}

/// Where the remainder of one sub-floor fluid particle went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// The fluid particle to despawn.
    pub from: usize,
    /// Receiver (porous or fluid particle index).
    pub to: usize,
    /// Mass moved (kg).
    pub mass: f64,
}

/// Result of [`absorption_floor`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FloorOutcome {
    /// Fluid particles to despawn (their mass is now 0), ascending.
    pub despawn: Vec<usize>,
    /// Where their remainders went.
    pub placements: Vec<Placement>,
    /// Sub-floor particles kept because nothing could take their mass.
    pub kept: Vec<usize>,
}

/// Default volume floor: 1 % of nominal (\[LAD08\] §4.1).
pub const DEFAULT_VOLUME_FLOOR: f64 = 0.01;

/// Places the remainder of every fluid particle below `floor_fraction`·`nominal_mass`: first
/// into porous neighbours with free pore volume (nearest first, up to their capacity), the rest
/// merged into the nearest fluid neighbour that is not itself below the floor. Masses move
/// exactly (totals unchanged). Sequential in index order (rare; deterministic).
pub fn absorption_floor(
    ctx: &PorousContext,
    st: &mut PorousState,
    fluid_mass: &mut [f64],
    nominal_mass: f64,
    floor_fraction: f64,
) -> FloorOutcome {
    let n = ctx.len();
    let floor = floor_fraction * nominal_mass;
    let below: Vec<bool> = (0..n)
        .map(|i| ctx.is_fluid(i) && fluid_mass[i] < floor)
        .collect();
    let mut out = FloorOutcome::default();
    for i in 0..n {
        if !below[i] || fluid_mass[i] <= 0.0 {
            if below[i] {
                out.despawn.push(i);
            }
            continue;
        }
        let mut nb: Vec<(f32, usize)> = ctx
            .neighbors
            .of(i)
            .iter()
            .map(|&j| (ctx.delta(i, j as usize).1, j as usize))
            .collect();
        nb.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut left = fluid_mass[i];
        let mut moves = Vec::new();
        for &(_, j) in &nb {
            if left <= 0.0 {
                break;
            }
            if ctx.is_porous(j) && !st.fixed[j] {
                let room = (st.capacity(j, ctx.fluid_density) - st.absorbed_mass[j]).max(0.0);
                let m = room.min(left);
                if m > 0.0 {
                    moves.push((j, m));
                    left -= m;
                }
            }
        }
        if left > 0.0 {
            if let Some(&(_, j)) = nb.iter().find(|&&(_, j)| ctx.is_fluid(j) && !below[j]) {
                moves.push((j, left));
                left = 0.0;
            }
        }
        if left > 0.0 {
            out.kept.push(i);
            continue;
        }
        for (j, m) in moves {
            if ctx.is_porous(j) {
                st.absorbed_mass[j] += m;
            } else {
                fluid_mass[j] += m;
            }
            out.placements.push(Placement {
                from: i,
                to: j,
                mass: m,
            });
        }
        fluid_mass[i] = 0.0;
        out.despawn.push(i);
    }
    out
}
