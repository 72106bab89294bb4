//! Emission at a seepage face (\[LAD08\] §4.2) and the absorption volume floor (§4.1).
//!
//! **Seepage face.** A porous surface particle i (|∇c_i| h above a threshold, c the colour
//! field of porous matter, outward normal n = −∇c/|∇c|) emits into the air beyond its face.
//! The air is modelled as the lattice sites that i's neighbour sum misses (the full cubic
//! lattice of spacing dx minus the porous, solid and fluid neighbours present: the fluid ones
//! receive through [`super::darcy::exchange_fluid`]), each at zero pore-water and capillary pressure, so at the potential
//! Ψ_air(x) = −ρ_f g·x: the same two-point flux as between porous particles
//! ([`super::state::transmissibility`], K of the same material on both sides),
//!
//! q_i = k_r(S_i) ρ_f 2 K_n/μ V_i Σ_{j missing} w_ij (Ψ_i − Ψ_air(x_j)) · corr_i,
//! w_ij = dx³ |x_ij·∇W_ij| / (r² + 0.01 h²),
//!
//! and since Ψ_air is linear the sum is exact in two moments of the missing weights:
//! Σ w_ij = W_full − Σ_{present} w_ij and Σ w_ij x_ji = Σ_{present} w_ij x_ij (the full
//! lattice's first moment vanishes), i.e. q_i = k_r T_i (Ψ_i − Ψ_air(x̄_i)) with x̄_i the
//! weighted centroid of the missing sites. The boundary condition P^w = 0 belongs on the face,
//! not at the air sites: as in a two-point flux to a Dirichlet face, it is applied at the
//! point halfway to x̄_i ([`FACE_FRACTION`]) with the transmissibility of that half distance
//! (twice T_i). On a flat lattice face that point is the sampled body's face, so a sponge
//! hanging in air drains to S = 1 − (ρ g (z − z_face)/k_c)^(1/α) (test
//! `sponge_drain_scene_reaches_the_capillary_equilibrium_above_its_face`).
//! The rate is limited so that Ψ_i does not drop below Ψ_air at the face, and the mass is debited at
//! once into [`PorousState::seep_pending`] (still counted as liquid). When the pending mass
//! reaches [`EmissionSettings::min_spawn_fraction`] of the nominal mass, a spawn request is
//! produced at x_i + dx n, or — when another particle is closer than `min_distance_ratio`·dx —
//! at the first of `max_tries` random points in a sphere of half the particle radius around it
//! \[AHB07\], keyed by `SplitMix64::keyed(seed, id, step)`; never inside a solid or behind a
//! wall: the spawn point is below the wall guard's level of the solids' colour field
//! ([`crate::wall_guard::WALL_GUARD_LEVEL`]), and so is every point of the straight path from the
//! source to it for the solids of other bodies (so a droplet is never placed across a wall).
//!
//! **Volume floor.** [`absorption_floor`] places the remainder of fluid particles lighter than
//! the floor (default 1 % of nominal) into porous neighbours with room, else into the nearest
//! fluid particle, keeping totals exact, and lists the particles to despawn.

use super::state::{PorousContext, PorousState};
use crate::rng::SplitMix64;
use glam::Vec3A;
use rayon::prelude::*;

/// Points at which the straight path from an emitting particle to its droplet is tested
/// against other bodies' walls (every dx/4 of the dx-long path).
const PATH_SAMPLES: u32 = 4;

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

/// Where the seepage face lies between a surface particle (0) and the centroid of the air
/// sites its neighbour sum misses (1): halfway, the two-point-flux convention for a
/// boundary face (on a lattice-sampled flat face this is the sampled body's own face, half a
/// spacing outside the outer particles).
pub const FACE_FRACTION: f64 = 0.5;

/// A porous particle seeps only where the lattice sites missing from its neighbour sum carry
/// more than this fraction of the full lattice's weight (dimensionless): below it the deficit
/// is lattice jitter or deformation inside the bulk, not a face.
pub const MISSING_WEIGHT_FRACTION: f64 = 0.02;

/// (W, m) of a full cubic lattice of spacing `dx` around a site, smoothing length `h`:
/// W = Σ_j dx³ |x_ij·∇W_ij| / (r² + 0.01 h²) over every other site in the support, and
/// m = nᵀMn, the second moment of [`super::state::PorousState::second_moment`] along an axis
/// (the same along every axis for a cubic lattice).
pub fn full_lattice_weights(kernel: crate::kernel::Kernel, h: f32, dx: f32) -> (f64, f64) {
    lattice_pair_weights(kernel, h, dx)
        .iter()
        .fold((0.0, 0.0), |(w_full, m), (x, w)| {
            (w_full + w, m + w * (x.z as f64).powi(2))
        })
}

/// Every site x ≠ 0 of the cubic lattice of spacing `dx` (m) inside the support of `kernel` at
/// smoothing length `h`, with the two-point pair weight w = dx³ r|dW/dr|/(r² + 0.01 h²) a
/// particle there would have (the weight of [`super::state::transmissibility`] without K, μ
/// and the moment factor).
pub fn lattice_pair_weights(kernel: crate::kernel::Kernel, h: f32, dx: f32) -> Vec<(Vec3A, f64)> {
    let v0 = (dx as f64).powi(3);
    let reach = (kernel.support(h) / dx).ceil() as i32;
    let mut out = Vec::new();
    for a in -reach..=reach {
        for b in -reach..=reach {
            for c in -reach..=reach {
                if a == 0 && b == 0 && c == 0 {
                    continue;
                }
                let x = Vec3A::new(a as f32, b as f32, c as f32) * dx;
                let r = x.length();
                let dw = kernel.dw_dr(r, h) as f64;
                if dw == 0.0 {
                    continue;
                }
                let r = r as f64;
                out.push((
                    x,
                    v0 * (r * dw.abs()) / (r * r + super::FLUX_EPS * (h as f64).powi(2)),
                ));
            }
        }
    }
    out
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

/// A seepage face of a porous particle: where liquid leaves it into air.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeepageFace {
    /// Outward unit normal.
    pub normal: Vec3A,
    /// Transmissibility to the face (kg/(s·Pa)), without k_r: the pair formula of
    /// [`super::state::transmissibility`] with the particle's K on both sides (2K_n, free air
    /// has no flow resistance) over the distance to the face.
    pub transmissibility: f64,
    /// The air's potential at the face, Ψ_air = −ρ_f g·x_face (P^w = P^c = 0) (Pa).
    pub potential: f64,
}

/// (h, full-lattice weight, bulk moment) of each distinct porous smoothing length of `ctx`.
pub fn lattice_weights_by_h(ctx: &PorousContext, dx: f32) -> Vec<(f32, f64, f64)> {
    let mut lattice: Vec<(f32, f64, f64)> = Vec::new();
    for i in 0..ctx.len() {
        if ctx.is_porous(i) && !lattice.iter().any(|l| l.0 == ctx.h[i]) {
            let (w, m) = full_lattice_weights(ctx.kernel, ctx.h[i], dx);
            lattice.push((ctx.h[i], w, m));
        }
    }
    lattice
}

/// The seepage face of porous particle `i`, or `None` when it is not at a face open to air
/// (its neighbour sum misses less than [`MISSING_WEIGHT_FRACTION`] of the full lattice's
/// weight; porous particles of any body, solids and fluid particles count as present).
/// `lattice` is [`lattice_weights_by_h`].
pub fn seepage_face(
    ctx: &PorousContext,
    st: &PorousState,
    i: usize,
    settings: &EmissionSettings,
    lattice: &[(f32, f64, f64)],
) -> Option<SeepageFace> {
    let rho = ctx.fluid_density;
    let dx = settings.dx;
    let (nrm, mag) = surface_normal(ctx, st, i);
    if mag < settings.surface_threshold {
        return None;
    }
    // Moments of the neighbour weights present: porous particles of any body, solids,
    // and fluid particles (liquid touching the face takes its share through the
    // fluid–porous exchange, so the sites it occupies are not air).
    let (hi, v0) = (ctx.h[i], (dx as f64).powi(3));
    let (mut w_in, mut m1) = (0.0f64, [0.0f64; 3]);
    for &j in ctx.neighbors.of(i) {
        let j = j as usize;
        let porous = ctx.is_porous(j);
        let (xij, r) = ctx.delta(i, j);
        let dw = ctx.kernel.dw_dr_sym(r, hi, ctx.h[j]) as f64;
        if dw == 0.0 || r <= 0.0 {
            continue;
        }
        let vj = if porous { st.volume[j] } else { v0 };
        let hbar = 0.5 * (hi as f64 + ctx.h[j] as f64);
        let r = r as f64;
        let w = vj * (r * dw.abs()) / (r * r + super::FLUX_EPS * hbar * hbar);
        w_in += w;
        m1[0] += w * xij.x as f64;
        m1[1] += w * xij.y as f64;
        m1[2] += w * xij.z as f64;
    }
    let (w_full, m_bulk) = lattice
        .iter()
        .find(|l| l.0 == hi)
        .map_or_else(|| full_lattice_weights(ctx.kernel, hi, dx), |l| (l.1, l.2));
    let w_miss = w_full - w_in;
    if w_miss <= MISSING_WEIGHT_FRACTION * w_full {
        return None;
    }
    // The face: halfway between i and the centroid x̄ of the missing (air) sites; the
    // air's potential there is Ψ_air = −ρ_f g·x_face (P^w = P^c = 0).
    let xi = ctx.pos[i];
    let x_bar = [
        xi.x as f64 + FACE_FRACTION * m1[0] / w_miss,
        xi.y as f64 + FACE_FRACTION * m1[1] / w_miss,
        xi.z as f64 + FACE_FRACTION * m1[2] / w_miss,
    ];
    let g = ctx.gravity;
    let psi_ext = -rho * (g.x as f64 * x_bar[0] + g.y as f64 * x_bar[1] + g.z as f64 * x_bar[2]);
    let mat = &ctx.materials[st.material[i] as usize];
    // The pair formula of `transmissibility` with the same K on both sides (2K_n) and
    // the moment renormalisation 2/(nᵀM_i n + the full lattice's), over the distance
    // to the face: 1/FACE_FRACTION times the pairs' (free air has no flow resistance,
    // as the harmonic mean 2K of a reservoir pair).
    let k = st.permeability[i].along(nrm) / FACE_FRACTION;
    let q = super::state::moment_along(&st.second_moment[i], nrm) + m_bulk;
    let corr = if q > 0.0 {
        (2.0 / q).clamp(
            1.0 / super::state::MAX_MOMENT_CORRECTION,
            super::state::MAX_MOMENT_CORRECTION,
        )
    } else {
        1.0
    };
    let t = rho * 2.0 * k / mat.liquid_viscosity * st.volume[i] * w_miss * corr;
    Some(SeepageFace {
        normal: nrm,
        transmissibility: t,
        potential: psi_ext,
    })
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
    // Full-lattice weights for each distinct porous h (one, unless bodies differ).
    let lattice = lattice_weights_by_h(ctx, settings.dx);
    // Parallel pass: candidates and seeping mass.
    let cand: Vec<Option<(Vec3A, f64)>> = {
        let st = &*st;
        (0..n)
            .into_par_iter()
            .map(|i| seeping_mass(ctx, st, i, settings, &lattice, dt))
            .collect()
    };
    let sites = SpawnSites::new(ctx, settings);
    let mut out = Vec::new();
    for (i, c) in cand.into_iter().enumerate() {
        let Some((nrm, m)) = c else { continue };
        st.absorbed_mass[i] -= m;
        st.seep_pending[i] += m;
        if st.seep_pending[i] < settings.min_spawn_fraction * settings.nominal_mass {
            continue;
        }
        if let Some(p) = sites.place(i, nrm, ids[i], &out) {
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

/// The outward normal of porous particle `i`'s seepage face and the mass (kg) it seeps over
/// `dt` (s), if it seeps; mass 0 for a particle of the pore-water solve (which took its
/// seepage implicitly: only the spawn is left).
fn seeping_mass(
    ctx: &PorousContext,
    st: &PorousState,
    i: usize,
    settings: &EmissionSettings,
    lattice: &[(f32, f64, f64)],
    dt: f64,
) -> Option<(Vec3A, f64)> {
    if !ctx.is_porous(i) || st.fixed[i] {
        return None;
    }
    let rho = ctx.fluid_density;
    // Cheap necessary condition first (most particles fail it: unsaturated pores have
    // P^w − P^c < 0): Ψ_i > Ψ_air(x̄) ≥ −ρ_f g·x_i − ρ_f |g| 2h (x̄ is in the support).
    let reach = ctx.kernel.support(ctx.h[i]) as f64;
    let gravity_drop = rho * ctx.gravity.length() as f64 * reach;
    if st.potential[i] - ctx.gravity_potential(i) <= -gravity_drop {
        return None;
    }
    let face = seepage_face(ctx, st, i, settings, lattice)?;
    if st.coupled.get(i).copied().unwrap_or(false) {
        // Its seepage was taken implicitly by the pore-water solve (`consolidation`), into
        // `seep_pending`: only the spawn is left.
        return Some((face.normal, 0.0));
    }
    let dpsi = st.potential[i] - face.potential;
    if dpsi <= 0.0 {
        return None;
    }
    let mat = &ctx.materials[st.material[i] as usize];
    let kr = super::constitutive::relative_permeability(
        st.saturation[i],
        mat.relative_permeability_exponent,
    );
    let rate_mass = dt * face.transmissibility * kr * dpsi;
    // No overshoot: Ψ_i may not drop below Ψ_ext.
    let keep = rho * st.pore_volume(i) * st.saturation_at_potential(ctx, i, face.potential);
    let m = (st.absorbed_mass[i] - keep)
        .max(0.0)
        .min(rate_mass)
        .min(st.absorbed_mass[i]);
    (m > 0.0).then_some((face.normal, m))
}

/// Where a seeping particle's liquid may be spawned: outside every solid (the solids' colour
/// field φ below the wall guard's level), not through its own body on the way there, and
/// [`EmissionSettings::min_distance_ratio`] spacings from every neighbour and every spawn
/// already placed.
struct SpawnSites<'a> {
    ctx: &'a PorousContext<'a>,
    settings: &'a EmissionSettings,
    /// Smallest distance to another particle (m).
    min_d: f32,
    /// Radius of a nominal fluid particle's volume (m).
    radius: f32,
    /// Solids' volumes in the colour field: the lattice volume (m³) for each distinct h (m).
    lattice_volume: Vec<(f32, f32)>,
}

impl<'a> SpawnSites<'a> {
    fn new(ctx: &'a PorousContext<'a>, settings: &'a EmissionSettings) -> Self {
        let (rho, dx) = (ctx.fluid_density, settings.dx);
        let mut lattice_volume: Vec<(f32, f32)> = Vec::new();
        for j in 0..ctx.len() {
            if ctx.phase[j].is_solid() && !lattice_volume.iter().any(|l| l.0 == ctx.h[j]) {
                lattice_volume.push((ctx.h[j], 1.0 / ctx.kernel.lattice_sum(ctx.h[j], dx)));
            }
        }
        SpawnSites {
            ctx,
            settings,
            min_d: settings.min_distance_ratio * dx,
            radius: (3.0 * (settings.nominal_mass / rho) / (4.0 * std::f64::consts::PI)).cbrt()
                as f32,
            lattice_volume,
        }
    }

    fn volume_of(&self, j: usize) -> f32 {
        self.lattice_volume
            .iter()
            .find(|l| l.0 == self.ctx.h[j])
            .map_or(0.0, |l| l.1)
    }

    /// φ at `x` of the solids of `i`'s neighbourhood (`i` included), leaving out body `skip`.
    fn phi(&self, i: usize, x: Vec3A, skip: Option<u32>) -> f32 {
        let ctx = self.ctx;
        std::iter::once(i as u32)
            .chain(ctx.neighbors.of(i).iter().copied())
            .map(|j| j as usize)
            .filter(|&j| ctx.phase[j].is_solid() && skip.is_none_or(|b| ctx.body[j] != b))
            .map(|j| {
                self.volume_of(j)
                    * ctx
                        .kernel
                        .w(ctx.periodic.delta(x, ctx.pos[j]).length(), ctx.h[j])
            })
            .sum()
    }

    /// Whether `p` is a free site for particle `i`'s liquid, given the spawns `out`.
    fn free(&self, i: usize, p: Vec3A, out: &[SpawnRequest]) -> bool {
        let (ctx, min_d) = (self.ctx, self.min_d);
        let level = crate::wall_guard::WALL_GUARD_LEVEL;
        for &j in ctx.neighbors.of(i) {
            if ctx.periodic.delta(p, ctx.pos[j as usize]).length() < min_d {
                return false;
            }
        }
        if ctx.periodic.delta(p, ctx.pos[i]).length() < min_d || self.phi(i, p, None) >= level {
            return false;
        }
        let path = ctx.periodic.delta(p, ctx.pos[i]);
        if (1..=PATH_SAMPLES).any(|k| {
            let x = ctx.pos[i] + path * (k as f32 / PATH_SAMPLES as f32);
            self.phi(i, x, Some(ctx.body[i])) >= level
        }) {
            return false;
        }
        out.iter()
            .all(|s| ctx.periodic.delta(p, s.position).length() >= min_d)
    }

    /// A free site one spacing out along the face normal `nrm` of particle `i` (stable id
    /// `id`), or else the first free one of [`EmissionSettings::max_tries`] random tries in
    /// the ball of half a particle radius around it (seeded by id and step).
    fn place(&self, i: usize, nrm: Vec3A, id: u64, out: &[SpawnRequest]) -> Option<Vec3A> {
        let settings = self.settings;
        let target = self.ctx.pos[i] + nrm * settings.dx;
        if self.free(i, target, out) {
            return Some(target);
        }
        let mut rng = SplitMix64::keyed(settings.seed, id, settings.step);
        for _ in 0..settings.max_tries {
            // Uniform in the ball of radius r/2 by rejection from the cube.
            let v = loop {
                let v =
                    Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - Vec3A::ONE;
                if v.length_squared() <= 1.0 {
                    break v;
                }
            };
            let p = target + v * (0.5 * self.radius);
            if self.free(i, p, out) {
                return Some(p);
            }
        }
        None
    }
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
