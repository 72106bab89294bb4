//! Per-particle porous arrays and the stages that fill them: solid density, porosity, volume
//! (\[LAD08\] Eq 5), saturation (Eq 2), pressures (Eq 4, 6), potential Ψ, pore velocity (Eq 7),
//! bulk rest density (Eq 11) and wetness (Eq 13).
//!
//! Layout: structure of arrays, every array of length N (all particles of the packed arrays, in
//! the same cell-sorted order as positions); entries of non-porous particles are unused (zero).
//! The rejected alternative (compact porous-only arrays with an index map) saves memory but
//! every neighbour loop would need the map in both directions.

use super::constitutive as law;
use super::material::{Permeability, PorousMaterial};
use super::FLUX_EPS;
use crate::kernel::Kernel;
use crate::neighbors::NeighborList;
use crate::periodic::Periodicity;
use crate::phase::Phase;
use crate::reduce;
use glam::Vec3A;
use rayon::prelude::*;

/// Read-only geometry and constants of one substep.
#[derive(Debug, Clone, Copy)]
pub struct PorousContext<'a> {
    /// Positions (m), length N.
    pub pos: &'a [Vec3A],
    /// Velocities (m/s), length N.
    pub vel: &'a [Vec3A],
    /// Smoothing lengths (m), length N; the support is 2h.
    pub h: &'a [f32],
    /// Phase of each particle, length N.
    pub phase: &'a [Phase],
    /// Body index of each particle (`u32::MAX` for free fluid), length N.
    pub body: &'a [u32],
    /// Neighbour list of this substep.
    pub neighbors: &'a NeighborList,
    /// Periodic axes (minimum image). Gravity must be perpendicular to periodic axes.
    pub periodic: &'a Periodicity,
    /// Smoothing kernel.
    pub kernel: Kernel,
    /// Gravity (m/s²).
    pub gravity: Vec3A,
    /// Rest density of the liquid ρ_f (kg/m³).
    pub fluid_density: f64,
    /// Porous materials, indexed by [`PorousState::material`].
    pub materials: &'a [PorousMaterial],
}

impl PorousContext<'_> {
    /// Number of particles N.
    #[inline]
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when there are no particles.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// True for a porous particle.
    #[inline]
    pub fn is_porous(&self, i: usize) -> bool {
        self.phase[i] == Phase::Porous
    }

    /// True for a free-fluid particle.
    #[inline]
    pub fn is_fluid(&self, i: usize) -> bool {
        self.phase[i] == Phase::Fluid
    }

    /// −ρ_f g·x_i (Pa): the gravity part of the potential Ψ.
    #[inline]
    pub fn gravity_potential(&self, i: usize) -> f64 {
        let p = self.pos[i];
        let g = self.gravity;
        -self.fluid_density
            * (g.x as f64 * p.x as f64 + g.y as f64 * p.y as f64 + g.z as f64 * p.z as f64)
    }

    /// Minimum-image x_i − x_j and its length.
    #[inline]
    pub fn delta(&self, i: usize, j: usize) -> (Vec3A, f32) {
        let d = self.periodic.delta(self.pos[i], self.pos[j]);
        (d, d.length())
    }
}

/// The per-particle porous arrays (length N each; see the module docs for the layout).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PorousState {
    // ---- inputs (set at spawn, changed by the scene) ----
    /// Dry solid mass m_i (kg).
    pub solid_mass: Vec<f64>,
    /// Material index into [`PorousContext::materials`].
    pub material: Vec<u16>,
    /// Absorbed liquid mass m^p_i (kg), \[LAD08\] Eq 2.
    pub absorbed_mass: Vec<f64>,
    /// Rest solid density ρ^s_0,i (kg/m³), computed once at spawn by [`rest_solid_density`].
    pub rest_solid_density: Vec<f64>,
    /// Rest bulk volume V_0,i (m³), e.g. dx³ of the sampling lattice; 0 means "use
    /// m_i/ρ^s_i". With it, V_i = V_0,i ρ^s_0,i/ρ^s_i: the same deformation ratio as
    /// m_i/ρ^s_i, without the kernel-sum deficit of SPH density (Σ_j W_ij dx³ ≈ 1.017 on a
    /// cubic lattice at h = 1.2 dx, which otherwise biases fluxes per geometric area by 1.7 %).
    pub rest_volume: Vec<f64>,
    /// Per-particle permeability tensor (m²); regions may override the material's.
    pub permeability: Vec<Permeability>,
    /// Fixed-saturation source/sink particles: their m^p never changes; what they give or take
    /// is reported as boundary inflow.
    pub fixed: Vec<bool>,
    /// Prescribed pore-water pressure P^w of fixed particles (Pa), e.g. ρ_f g·depth for a
    /// hydrostatic reservoir; unused for free particles.
    pub fixed_pressure: Vec<f64>,
    /// Liquid already debited from a particle at a seepage face and waiting to be spawned as a
    /// droplet (kg); part of the liquid total.
    pub seep_pending: Vec<f64>,
    /// Liquid a fixed particle has given to its neighbours (kg, summed over every exchange
    /// since it was gathered; negative: taken). Zero for free particles. Per-body boundary
    /// inflow (a reservoir's supply, a sink's outflow) is the sum of this over the body.
    pub fixed_given: Vec<f64>,
    /// Saturated particles of deforming skeletons whose pore water is solved with their
    /// body's mechanics ([`super::consolidation`]), set every substep: the porous–porous
    /// solve leaves them (and their pairs) out.
    pub coupled: Vec<bool>,
    // ---- derived each substep ----
    /// Solid density ρ^s_i = Σ_{j ∈ body(i)} m_j W_ij (kg/m³), input of Eq 5.
    pub solid_density: Vec<f64>,
    /// Porosity φ_i (Eq 5), in (0, 1).
    pub porosity: Vec<f64>,
    /// Bulk volume V_i = m_i / ρ^s_i (m³), or V_0,i ρ^s_0,i/ρ^s_i when a rest volume is given.
    pub volume: Vec<f64>,
    /// Saturation S_i (Eq 2).
    pub saturation: Vec<f64>,
    /// Capillary pressure P^c_i (Eq 4), Pa.
    pub capillary_pressure: Vec<f64>,
    /// Pore pressure P^p_i (Eq 6), Pa.
    pub pore_pressure: Vec<f64>,
    /// Pore-water pressure P^w_i = P^p_i + K_w (S_i − 1)⁺ (or the prescribed value of a fixed
    /// particle), Pa.
    pub pore_water_pressure: Vec<f64>,
    /// Potential Ψ_i = P^w − P^c − ρ_f g·x (Pa).
    pub potential: Vec<f64>,
    /// Pore velocity v^p_i (Eq 7), m/s.
    pub pore_velocity: Vec<Vec3A>,
    /// Bulk rest density (Eq 11), kg/m³, for the SPH density of the body.
    pub bulk_rest_density: Vec<f64>,
    /// Wetness S_i φ_i (Eq 13) for rendering.
    pub wetness: Vec<f64>,
    /// Second moment M_i = −Σ_j V_j (x_ij·∇_iW_ij)/(r² + 0.01 h̄²) x_ij ⊗ x_ij over porous
    /// neighbours, stored as [xx, yy, zz, xy, xz, yz]; I in the continuum, about 0.92 I on a
    /// cubic lattice at h = 1.2 dx. Its projection renormalises the two-point flux.
    pub second_moment: Vec<[f64; 6]>,
}

impl PorousState {
    /// Arrays for `n` particles, all zero, permeability from nothing (isotropic 1e−9).
    pub fn new(n: usize) -> Self {
        Self {
            solid_mass: vec![0.0; n],
            material: vec![0; n],
            absorbed_mass: vec![0.0; n],
            rest_solid_density: vec![0.0; n],
            rest_volume: vec![0.0; n],
            permeability: vec![Permeability::default(); n],
            fixed: vec![false; n],
            fixed_pressure: vec![0.0; n],
            seep_pending: vec![0.0; n],
            fixed_given: vec![0.0; n],
            coupled: vec![false; n],
            solid_density: vec![0.0; n],
            porosity: vec![0.0; n],
            volume: vec![0.0; n],
            saturation: vec![0.0; n],
            capillary_pressure: vec![0.0; n],
            pore_pressure: vec![0.0; n],
            pore_water_pressure: vec![0.0; n],
            potential: vec![0.0; n],
            pore_velocity: vec![Vec3A::ZERO; n],
            bulk_rest_density: vec![0.0; n],
            wetness: vec![0.0; n],
            second_moment: vec![[1.0, 1.0, 1.0, 0.0, 0.0, 0.0]; n],
        }
    }

    /// The entries `idx` (in that order) of every array: the state of a sub-zone
    /// ([`super::zone::Zone`]).
    pub fn select(&self, idx: &[u32]) -> Self {
        fn pick<T: Copy>(v: &[T], idx: &[u32]) -> Vec<T> {
            idx.iter().map(|&i| v[i as usize]).collect()
        }
        Self {
            solid_mass: pick(&self.solid_mass, idx),
            material: pick(&self.material, idx),
            absorbed_mass: pick(&self.absorbed_mass, idx),
            rest_solid_density: pick(&self.rest_solid_density, idx),
            rest_volume: pick(&self.rest_volume, idx),
            permeability: pick(&self.permeability, idx),
            fixed: pick(&self.fixed, idx),
            fixed_pressure: pick(&self.fixed_pressure, idx),
            seep_pending: pick(&self.seep_pending, idx),
            fixed_given: pick(&self.fixed_given, idx),
            coupled: pick(&self.coupled, idx),
            solid_density: pick(&self.solid_density, idx),
            porosity: pick(&self.porosity, idx),
            volume: pick(&self.volume, idx),
            saturation: pick(&self.saturation, idx),
            capillary_pressure: pick(&self.capillary_pressure, idx),
            pore_pressure: pick(&self.pore_pressure, idx),
            pore_water_pressure: pick(&self.pore_water_pressure, idx),
            potential: pick(&self.potential, idx),
            pore_velocity: pick(&self.pore_velocity, idx),
            bulk_rest_density: pick(&self.bulk_rest_density, idx),
            wetness: pick(&self.wetness, idx),
            second_moment: pick(&self.second_moment, idx),
        }
    }

    /// Writes back what a mass exchange on `sub = self.select(idx)` changed: absorbed and
    /// pending seepage mass, what fixed particles gave, and everything [`update_pressures`] derives from them.
    pub fn assign_exchanged(&mut self, sub: &Self, idx: &[u32]) {
        for (k, &i) in idx.iter().enumerate() {
            let i = i as usize;
            self.absorbed_mass[i] = sub.absorbed_mass[k];
            self.seep_pending[i] = sub.seep_pending[k];
            self.fixed_given[i] = sub.fixed_given[k];
            self.saturation[i] = sub.saturation[k];
            self.capillary_pressure[i] = sub.capillary_pressure[k];
            self.pore_pressure[i] = sub.pore_pressure[k];
            self.pore_water_pressure[i] = sub.pore_water_pressure[k];
            self.potential[i] = sub.potential[k];
            self.bulk_rest_density[i] = sub.bulk_rest_density[k];
            self.wetness[i] = sub.wetness[k];
        }
    }

    /// Pore volume φ_i V_i (m³).
    #[inline]
    pub fn pore_volume(&self, i: usize) -> f64 {
        self.porosity[i] * self.volume[i]
    }

    /// Largest absorbed mass the limiter allows, (1 + MAX_OVERFILL) ρ_f φ V (kg).
    #[inline]
    pub fn capacity(&self, i: usize, fluid_density: f64) -> f64 {
        (1.0 + super::MAX_OVERFILL) * fluid_density * self.pore_volume(i)
    }

    /// Sets m^p_i = S ρ_f φ_i V_i (needs [`update_density`] first).
    pub fn set_saturation(&mut self, i: usize, s: f64, fluid_density: f64) {
        self.absorbed_mass[i] = s * fluid_density * self.pore_volume(i);
    }

    /// Saturation S(Ψ) of particle `i` under the `Darcy` state law, with its pore pressure P^p
    /// held at the current value (positions frozen).
    #[inline]
    pub fn saturation_at_potential(&self, ctx: &PorousContext, i: usize, psi: f64) -> f64 {
        let m = &ctx.materials[self.material[i] as usize];
        let p = psi - ctx.gravity_potential(i) - self.pore_pressure[i];
        law::saturation_from_pressure(
            p,
            m.capillary_pressure,
            m.capillary_exponent,
            m.pore_water_modulus,
        )
    }

    /// Σ m^p over non-fixed porous particles plus pending seepage (kg), deterministic.
    pub fn absorbed_total(&self, ctx: &PorousContext) -> f64 {
        reduce::sum_f64(ctx.len(), |i| {
            if ctx.is_porous(i) && !self.fixed[i] {
                self.absorbed_mass[i] + self.seep_pending[i]
            } else {
                0.0
            }
        })
    }
}

/// ρ^s_i = Σ_{j porous, same body, incl. i} m_j W_ij: the input of Eq 5 (kg/m³).
fn solid_density_sum(ctx: &PorousContext, solid_mass: &[f64], i: usize) -> f64 {
    let hi = ctx.h[i];
    let mut rho = solid_mass[i] * ctx.kernel.w(0.0, hi) as f64;
    for &j in ctx.neighbors.of(i) {
        let j = j as usize;
        if ctx.is_porous(j) && ctx.body[j] == ctx.body[i] {
            let (_, r) = ctx.delta(i, j);
            rho += solid_mass[j] * ctx.kernel.w_sym(r, hi, ctx.h[j]) as f64;
        }
    }
    rho
}

/// The rest solid density ρ^s_0,i of every porous particle: the same sum as ρ^s_i over the
/// rest configuration (call once at spawn; 0 for other phases). \[LAD08\] Eq 5–6, read per
/// particle (docs/design.md §3 traps).
pub fn rest_solid_density(ctx: &PorousContext, solid_mass: &[f64]) -> Vec<f64> {
    (0..ctx.len())
        .into_par_iter()
        .map(|i| {
            if ctx.is_porous(i) {
                solid_density_sum(ctx, solid_mass, i)
            } else {
                0.0
            }
        })
        .collect()
}

/// `Density` stage: ρ^s_i, φ_i (\[LAD08\] Eq 5) and V_i = m_i/ρ^s_i of every porous particle.
pub fn update_density(ctx: &PorousContext, st: &mut PorousState) {
    let out: Vec<(f64, f64, f64)> = (0..ctx.len())
        .into_par_iter()
        .map(|i| {
            if !ctx.is_porous(i) {
                return (0.0, 0.0, 0.0);
            }
            let rho = solid_density_sum(ctx, &st.solid_mass, i);
            let m = &ctx.materials[st.material[i] as usize];
            // [LAD08] Eq 5, clamped to (0, 1).
            let phi = law::porosity(m.porosity, st.rest_solid_density[i], rho);
            let v = if st.rest_volume[i] > 0.0 {
                st.rest_volume[i] * st.rest_solid_density[i] / rho
            } else {
                st.solid_mass[i] / rho
            };
            (rho, phi, v)
        })
        .collect();
    for (i, (rho, phi, v)) in out.into_iter().enumerate() {
        st.solid_density[i] = rho;
        st.porosity[i] = phi;
        st.volume[i] = v;
    }
    let volume = &st.volume;
    st.second_moment = (0..ctx.len())
        .into_par_iter()
        .map(|i| {
            let mut m = [0.0f64; 6];
            if !ctx.is_porous(i) {
                return [1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
            }
            for &j in ctx.neighbors.of(i) {
                let j = j as usize;
                if !ctx.is_porous(j) {
                    continue;
                }
                let (xij, r) = ctx.delta(i, j);
                let dw = ctx.kernel.dw_dr_sym(r, ctx.h[i], ctx.h[j]) as f64;
                let r = r as f64;
                let hbar = 0.5 * (ctx.h[i] as f64 + ctx.h[j] as f64);
                let w = -volume[j] * (r * dw) / (r * r + FLUX_EPS * hbar * hbar);
                let (x, y, z) = (xij.x as f64, xij.y as f64, xij.z as f64);
                m[0] += w * x * x;
                m[1] += w * y * y;
                m[2] += w * z * z;
                m[3] += w * x * y;
                m[4] += w * x * z;
                m[5] += w * y * z;
            }
            m
        })
        .collect();
}

/// Largest factor by which the second-moment renormalisation may change a pair's
/// transmissibility (dimensionless): it corrects the lattice deficit in the bulk (≈ 8 % at
/// h = 1.2 dx) and is bounded where the moment is truncated at a free surface.
pub const MAX_MOMENT_CORRECTION: f64 = 1.25;

/// nᵀ M n for a unit vector n and a second moment stored as [xx, yy, zz, xy, xz, yz].
#[inline]
pub fn moment_along(m: &[f64; 6], n: Vec3A) -> f64 {
    let (x, y, z) = (n.x as f64, n.y as f64, n.z as f64);
    m[0] * (x * x)
        + m[1] * (y * y)
        + m[2] * (z * z)
        + 2.0 * (m[3] * (x * y) + m[4] * (x * z) + m[5] * (y * z))
}

/// `Pressure` stage: S (Eq 2), P^c (Eq 4), P^p (Eq 6), P^w, Ψ, bulk rest density (Eq 11) and
/// wetness (Eq 13) from the current absorbed masses. O(N), no neighbour sums.
pub fn update_pressures(ctx: &PorousContext, st: &mut PorousState) {
    let st_ro = &*st;
    let derived: Vec<[f64; 7]> = (0..ctx.len())
        .into_par_iter()
        .with_min_len(PRESSURE_CHUNK)
        .map(|i| {
            if ctx.is_porous(i) {
                derived_pressures(ctx, st_ro, i)
            } else {
                [0.0; 7]
            }
        })
        .collect();
    for (i, d) in derived.into_iter().enumerate() {
        if ctx.is_porous(i) {
            store_pressures(st, i, &d);
        }
    }
}

/// [`update_pressures`] on the porous particles `idx` only (the others are left as they are).
pub fn update_pressures_at(ctx: &PorousContext, st: &mut PorousState, idx: &[u32]) {
    let st_ro = &*st;
    let derived: Vec<[f64; 7]> = idx
        .par_iter()
        .with_min_len(PRESSURE_CHUNK)
        .map(|&i| derived_pressures(ctx, st_ro, i as usize))
        .collect();
    for (&i, d) in idx.iter().zip(&derived) {
        store_pressures(st, i as usize, d);
    }
}

/// S, P^c, P^p, P^w, Ψ, bulk rest density and wetness of porous particle `i`.
#[inline]
fn derived_pressures(ctx: &PorousContext, st: &PorousState, i: usize) -> [f64; 7] {
    let rho_f = ctx.fluid_density;
    let m = &ctx.materials[st.material[i] as usize];
    // [LAD08] Eq 2.
    let s = law::saturation(st.absorbed_mass[i], rho_f, st.porosity[i], st.volume[i]);
    // [LAD08] Eq 4.
    let pc = law::capillary_pressure(m.capillary_pressure, m.capillary_exponent, s);
    // [LAD08] Eq 6 (S clamped: overfill is carried by the pore-water term).
    let pp = law::pore_pressure(
        m.pore_pressure_stiffness,
        m.pore_pressure_exponent,
        s.min(1.0),
        st.solid_density[i],
        st.rest_solid_density[i],
    );
    let pw = if st.fixed[i] {
        pp + st.fixed_pressure[i]
    } else {
        pp + law::overfill_pressure(m.pore_water_modulus, s)
    };
    [
        s,
        pc,
        pp,
        pw,
        pw - pc + ctx.gravity_potential(i),
        // [LAD08] Eq 11 with the particle's own dry rest density ρ^s_0,i.
        law::bulk_rest_density(st.rest_solid_density[i], s, st.porosity[i], rho_f),
        // [LAD08] Eq 13.
        law::wetness(s, st.porosity[i]),
    ]
}

#[inline]
fn store_pressures(st: &mut PorousState, i: usize, d: &[f64; 7]) {
    st.saturation[i] = d[0];
    st.capillary_pressure[i] = d[1];
    st.pore_pressure[i] = d[2];
    st.pore_water_pressure[i] = d[3];
    st.potential[i] = d[4];
    st.bulk_rest_density[i] = d[5];
    st.wetness[i] = d[6];
}

/// Smallest number of particles per parallel task of [`update_pressures`] (below it the
/// task overhead exceeds the work: a few `powf` per particle).
const PRESSURE_CHUNK: usize = 1024;

/// Difference-form SPH gradient over porous neighbours, ∇A_i = L_i Σ_j V_j (A_j − A_i) ∇_iW_ij,
/// with the kernel-gradient correction L_i = (Σ_j V_j (x_j − x_i) ⊗ ∇_iW_ij)⁻¹ \[BL01\] where it
/// is well conditioned. Exact for constants everywhere and for linear fields wherever L_i is
/// used (docs/design.md §3: never the sum form outside the `Paper` model).
/// Only particles for which `include` is true take part (as centre or neighbour).
pub fn gradient_difference_form(
    ctx: &PorousContext,
    st: &PorousState,
    values: &[f64],
    include: impl Fn(usize) -> bool + Sync,
) -> Vec<Vec3A> {
    (0..ctx.len())
        .into_par_iter()
        .map(|i| {
            if !include(i) {
                return Vec3A::ZERO;
            }
            let mut g = [0.0f64; 3];
            let mut m = [[0.0f64; 3]; 3];
            for &j in ctx.neighbors.of(i) {
                let j = j as usize;
                if !include(j) {
                    continue;
                }
                let (xij, r) = ctx.delta(i, j);
                let gw = ctx.kernel.grad_sym(xij, r, ctx.h[i], ctx.h[j]);
                let vj = st.volume[j];
                let da = values[j] - values[i];
                let gw = [gw.x as f64, gw.y as f64, gw.z as f64];
                let xji = [-xij.x as f64, -xij.y as f64, -xij.z as f64];
                for a in 0..3 {
                    g[a] += vj * da * gw[a];
                    for b in 0..3 {
                        m[a][b] += vj * gw[a] * xji[b];
                    }
                }
            }
            // Σ V_j ∇W ⊗ (x_j − x_i) = I in the interior; correct with its inverse.
            let g = match invert3(&m) {
                Some(inv) => [
                    inv[0][0] * g[0] + inv[1][0] * g[1] + inv[2][0] * g[2],
                    inv[0][1] * g[0] + inv[1][1] * g[1] + inv[2][1] * g[2],
                    inv[0][2] * g[0] + inv[1][2] * g[1] + inv[2][2] * g[2],
                ],
                None => g,
            };
            Vec3A::new(g[0] as f32, g[1] as f32, g[2] as f32)
        })
        .collect()
}

/// Saturation below which a particle holds no mobile pore water for [`pore_velocity`].
pub const WET_SATURATION: f64 = 1e-3;

/// Smallest |det| of the correction matrix accepted for inversion (dimensionless; 1 in the bulk).
const MIN_CORRECTION_DET: f64 = 0.05;

fn invert3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if det.abs() < MIN_CORRECTION_DET || !det.is_finite() {
        return None;
    }
    let d = 1.0 / det;
    Some([
        [
            (m[1][1] * m[2][2] - m[1][2] * m[2][1]) * d,
            (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * d,
            (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * d,
        ],
        [
            (m[1][2] * m[2][0] - m[1][0] * m[2][2]) * d,
            (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * d,
            (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * d,
        ],
        [
            (m[1][0] * m[2][1] - m[1][1] * m[2][0]) * d,
            (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * d,
            (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * d,
        ],
    ])
}

/// \[LAD08\] Eq 7 in potential form: v^p_i = −(K_i/(φ_i μ)) (∇P^p − ∇P^c − ρ_f g)
/// = −(K_i/(φ_i μ)) ∇Ψ_i, with the difference-form gradient of Ψ (exactly zero in any
/// hydrostatic or capillary equilibrium, also at surfaces). Ψ is a pore-water potential and
/// exists only where there is pore water: particles with S ≤ [`WET_SATURATION`] take no part
/// in the gradient and have v^p = 0. Call after [`update_pressures`].
pub fn pore_velocity(ctx: &PorousContext, st: &mut PorousState) {
    let wet = |i: usize| ctx.is_porous(i) && st.saturation[i] > WET_SATURATION;
    let grad = gradient_difference_form(ctx, st, &st.potential, wet);
    for (i, g) in grad.into_iter().enumerate() {
        if !ctx.is_porous(i) {
            continue;
        }
        let m = &ctx.materials[st.material[i] as usize];
        let scale = -1.0 / (st.porosity[i] * m.liquid_viscosity);
        st.pore_velocity[i] = st.permeability[i].apply(g) * scale as f32;
    }
}

/// Two-point transmissibility of pair (i, j) (\[CM99\], module docs):
/// ρ_f 2 K_ij / μ_ij · V_i V_j |x_ij·∇_iW_ij| / (r² + 0.01 h̄²) (kg/(s·Pa)), without k_r.
/// `ki`, `kj` are the permeability tensors, `mu_i`, `mu_j` the liquid viscosities and `vi`,
/// `vj` the volumes, `mi`, `mj` the second moments: the pair is renormalised by
/// 2 / (nᵀM_i n + nᵀM_j n) (bounded by [`MAX_MOMENT_CORRECTION`]) so that the operator
/// reproduces the continuum Laplacian exactly for quadratic fields on a lattice.
/// Bit-exactly symmetric under i ↔ j.
#[expect(
    clippy::too_many_arguments,
    reason = "a pure pair formula; grouping would hide it"
)]
#[inline]
pub fn transmissibility(
    ctx: &PorousContext,
    i: usize,
    j: usize,
    ki: &Permeability,
    kj: &Permeability,
    mu_i: f64,
    mu_j: f64,
    vi: f64,
    vj: f64,
    mi: &[f64; 6],
    mj: &[f64; 6],
) -> f64 {
    let (xij, r) = ctx.delta(i, j);
    if r <= 0.0 {
        return 0.0;
    }
    let (hi, hj) = (ctx.h[i], ctx.h[j]);
    let dw = ctx.kernel.dw_dr_sym(r, hi, hj) as f64;
    if dw == 0.0 {
        return 0.0;
    }
    let n = xij / r;
    let (a, b) = (ki.pair(n), kj.pair(n));
    // Products are formed so that swapping i and j gives bit-identical results.
    let k_hm = if a + b > 0.0 {
        2.0 * (a * b) / (a + b)
    } else {
        0.0
    };
    let mu = 0.5 * (mu_i + mu_j);
    let r = r as f64;
    let hbar = 0.5 * (hi as f64 + hj as f64);
    // |x_ij·∇_iW_ij| = r |dW/dr|.
    let vv = vi * vj;
    let q = moment_along(mi, n) + moment_along(mj, n);
    let corr = if q > 0.0 {
        (2.0 / q).clamp(1.0 / MAX_MOMENT_CORRECTION, MAX_MOMENT_CORRECTION)
    } else {
        1.0
    };
    ctx.fluid_density * 2.0 * k_hm / mu * vv * (r * dw.abs()) / (r * r + FLUX_EPS * hbar * hbar)
        * corr
}
