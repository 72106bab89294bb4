//! Pore water of deforming saturated skeletons (Biot consolidation), solved implicitly every
//! substep together with the skeleton's response to it.
//!
//! Saturated pore water is nearly incompressible (K_w = 2.2e9 Pa against a sponge's E of
//! 1e4–1e6 Pa). Fed into the elastic stress explicitly, its undrained P-wave would need
//! Δt ≈ 6e-7 s; so the pore-water pressure p of every saturated particle of an elastic
//! skeleton (a *coupled* particle) is the multiplier of its pore-volume balance, found by one
//! linear solve per substep after all other forces are known (a pressure projection, as in
//! incompressible SPH, with the skeleton's inertia and the Darcy flow both relieving it).
//!
//! # The equations
//! Grains are incompressible, so a skeleton particle's pore volume changes by exactly its
//! bulk volume change: V_p = V − V0 (1 − φ0), φ = 1 − (1 − φ0) V0/V (the consistent form of
//! \[LAD08\] Eq 5; Eq 5 read with V = V0 J would give V_p = φ0 V0 J² and expel 2 φ0 = 1.4
//! times the volume lost at φ0 = 0.7). The bulk volume V of each particle follows the SPH
//! continuity equation in pair-antisymmetric form
//!
//! dV_k/dt = Σ_j b_kj · (v_j − v_k),  b_kj = V_k V_j w_kj Ḡ_kjᵀ (x_j − x_k),
//!
//! w_kj = −W′(r_kj)/r_kj over the body's rest neighbours at the current positions, Ḡ_kj the
//! pair mean of the per-particle correction of [`volume_rate_corrections`], which makes the
//! rate V_k ∇·v of the current configuration for a linear velocity field in the bulk at any
//! deformation, and reduces at rest to I/λ, λ = ⅓ Σ_j V0_j r_j² w_j of a bulk particle
//! (b_kj = V0_k V0_j w_kj (x_j − x_k)/λ).
//! Pairs give and take the same volume, so a region's volume changes by what crosses its
//! boundary: the load a drained face takes from the pore water is the water pressure times the
//! face's area. (The Bonet–Lok-corrected J of the elastic force is not conservative at a free
//! surface: moving a lattice column's top layer by δ changed Σ V0 J by 1.48 A δ, measured; with
//! it the base pore pressure of T11 came out 13 % low.)
//!
//! The pore pressure acts on the skeleton as Eq 12's −η p I; as the adjoint of the volume rate
//! (the derivative of −Σ_k η p_k V_k) it is the symmetric SPH pressure force
//! f_a = −Σ_j (η p_a + η p_j) b_aj, which conserves linear and angular momentum. With
//! symplectic Euler, v' = v* + Δt f(p)/m (v* = v + Δt a*, a* every other force) and
//! ΔV_u = Δt Σ_a ∂V_u/∂x_a · v'_a.
//!
//! Water mass of a coupled particle u: m' = m − Δt Σ_j T_uj (Ψ_u − Ψ_j) (the two-point Darcy
//! fluxes of [`super::state::transmissibility`] over the current neighbourhood, k_r = 1,
//! Ψ = p − P^c + gravity potential, P^c = 0 at S = 1), and its state law
//! m' = ρ_f V_p' (1 + p'/K_w), linearised:
//!
//! ρ_f ΔV_u(p) + ρ_f V_p,u p_u/K_w + Δt Σ_j T_uj (Ψ_u(p) − Ψ_j) = m_u − ρ_f V_p,u.
//!
//! The right-hand side is the actual water mass minus the pore volume's worth: a previous
//! step's residual is made good instead of accumulating. (V is integrated in f64 from the
//! velocities, so the S − 1 = p/K_w ≈ 5e-7 of a kPa is resolved; a J from f32 positions has
//! a rounding noise near 1e-6, 2 kPa of pressure at K_w = 2.2e9 Pa.)
//!
//! With ΔV = Δt B v* + Δt² B M⁻¹ Bᵀ η p this is linear in p, and symmetric positive
//! definite when η is uniform within each body: ρ_f Δt² η B M⁻¹ Bᵀ (the skeleton's inertia, a
//! wide-stencil Laplacian), the storage ρ_f V_p/K_w and the Darcy Laplacian Δt T.
//! Neighbours that are not coupled (unsaturated or fixed-saturation porous particles) enter
//! with their potential Ψ_j held (a Dirichlet value): a drained face is a fixed-saturation
//! layer at P^w = 0. Solved by Jacobi-preconditioned CG; p < 0 (the skeleton pulling on its
//! water) is not held: such particles are released to p = 0 and the system is solved again
//! (an active set), so an expanding body desaturates and sucks water in by its capillary
//! pressure through the ordinary porous solve instead. After the solve every skeleton
//! particle's V advances by Δt B v' ([`PoreWaterStep::volume_change`]).
//!
//! A coupled or constrained particle at a face open to air ([`SeepageFace`], the same face and
//! transmissibility as the explicit seepage of [`super::emission`]) drains into it implicitly:
//! Δt T_face (Ψ_u − Ψ_air) joins its row while Ψ_u > Ψ_air at the previous pressure, and what
//! leaves waits in `seep_pending` for the emission to spawn it as droplets.
//!
//! Liquid is conserved to round-off: every pair flux is given to one particle and taken from
//! the other (a fixed particle's share is booked as boundary inflow).

use super::emission::SeepageFace;
use super::state::{PorousContext, PorousState};
use crate::elastic::rest::outer;
use crate::elastic::RestState;
use crate::krylov;
use glam::{DMat3, DVec3, Mat3A, Vec3A};
use rayon::prelude::*;

/// Smallest saturation at which a skeleton particle's pore water is solved with its body's
/// mechanics (dimensionless). Below it the particle holds air, and its pore pressure is the
/// unsaturated law's (capillary suction) of the ordinary porous solve.
pub const COUPLED_SATURATION: f64 = 1.0 - 1e-4;

/// Smallest saturation at which an unsaturated skeleton particle still takes part in the
/// solve as a constraint, m ≤ ρ_f V_p with p ≥ 0 (dimensionless): a squeeze that fills its
/// pores within the substep then meets the pore water's resistance in that substep instead
/// of overfilling it by a whole step's compression (1 % at a strain rate of 70 /s and
/// Δt = 1.3e-4 s: 2e7 Pa of K_w (S − 1) the next step, which blew up squeezed sponges;
/// measured). Filling the remaining 10 % of the pores in one substep would take a strain rate
/// of 0.1/Δt. Its pressure drives Darcy fluxes to its neighbours and seepage at an open face
/// like a saturated particle's (its capillary and gravity flow between unsaturated particles
/// stays the porous solve's): held without them, a squeezed surface particle just below
/// saturation could relieve its pressure only by pushing the skeleton, and reached 38 kPa
/// where its saturated neighbours had 5 kPa (measured in the 0.2 m/s saturated squeeze).
pub const CONSTRAINED_SATURATION: f64 = 0.9;

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoreWaterSettings {
    /// Tolerance on each row's volume balance, as a saturation error (dimensionless): the
    /// solve stops when every |residual| ≤ tolerance · ρ_f V_p. What is left is not lost:
    /// the next step's balance starts from the actual water mass and pore volume.
    pub tolerance: f64,
    /// Most CG iterations per solve.
    pub max_iterations: usize,
}

impl Default for PoreWaterSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-8,
            max_iterations: 2000,
        }
    }
}

/// One elastic skeleton as the pore-water solve sees it; every array is in the body's rest
/// order.
#[derive(Debug, Clone, Copy)]
pub struct Skeleton<'a> {
    /// Rest neighbourhoods and coefficients.
    pub rest: &'a RestState,
    /// Positions at the substep (m).
    pub pos: &'a [Vec3A],
    /// λ of [`volume_rate_normalisation`].
    pub normalisation: f64,
    /// Bulk volume V of each particle at the substep (m³): the integrated volume whose rate
    /// the solve predicts ([`volume_rate_corrections`]).
    pub volume: &'a [f64],
    /// Rest moment M0 of each particle ([`rest_volume_moments`], constant for the body;
    /// empty: summed every solve).
    pub rest_moment: &'a [DMat3],
    /// Deformation gradient F of each particle at the substep (the elastic force pass's;
    /// empty: rotations taken as the identity), for the rotation of the rest moment in
    /// [`volume_rate_corrections`].
    pub deformation: &'a [Mat3A],
    /// 1/(dry + absorbed mass) (1/kg) of free particles, 0 for fixed and kinematic ones.
    pub inv_inertia: &'a [f64],
    /// Predicted velocity v + Δt a* (m/s) from every force but the pore water's.
    pub predicted_velocity: &'a [Vec3A],
    /// Unit normal of each particle's contact with a wall or kinematic plate
    /// ([`crate::contact::ContactConstraint`]; zero: none; empty: no contacts). The pore
    /// water's force may not move a pressed particle along it: the plate takes that
    /// component, so the volume change the solve predicts is the one the contact allows.
    pub constraint_normal: &'a [Vec3A],
    /// Porous-context index of each particle (`u32::MAX`: not in the context).
    pub context_index: &'a [u32],
    /// Biot coefficient η of the body (dimensionless).
    pub biot: f64,
}

/// What one solve did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PoreWaterStep {
    /// Pore-water pressure P^w (Pa) of each context particle: the solution for coupled ones,
    /// 0 for the others.
    pub pressure: Vec<f64>,
    /// Acceleration (m/s²) the pore water gives each skeleton particle, per skeleton in rest
    /// order.
    pub acceleration: Vec<Vec<Vec3A>>,
    /// The part of the pore water's acceleration (m/s²) the contact constraints took from
    /// each pressed particle (along its normal; the partner body receives it times the
    /// particle's inertia), per skeleton in rest order (empty where it took nothing).
    pub constrained_acceleration: Vec<Vec<Vec3A>>,
    /// Bulk volume change ΔV = Δt Σ_a ∂V_r/∂x_a · v'_a (m³) of every skeleton particle over
    /// the step, with the velocities after the pore water's force; per skeleton in rest
    /// order.
    pub volume_change: Vec<Vec<f64>>,
    /// Unknowns of the last pass.
    pub unknowns: usize,
    /// CG iterations over all passes.
    pub iterations: usize,
    /// Final max |residual|/(ρ_f V_p) (saturation units).
    pub residual: f64,
    /// Coupled particles at p = 0 in the solution (their water fits their pores: the
    /// skeleton would pull on it otherwise).
    pub released: usize,
    /// Net liquid given by fixed particles (kg; negative: taken, e.g. through a drained face).
    pub boundary_inflow: f64,
    /// Liquid that seeped into air through the coupled particles' open faces (kg), moved to
    /// their `seep_pending`.
    pub seepage: f64,
}

fn dv(v: Vec3A) -> DVec3 {
    DVec3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// λ = ⅓ Σ_j V0_j r_j² w_j (m²·m³/m³… dimensionless times volume: m³·1/m³ = 1) of the best
/// filled particle of `rest` at rest: the normalisation of the volume rate.
pub fn volume_rate_normalisation(rest: &RestState) -> f64 {
    (0..rest.len())
        .map(|i| {
            rest.range(i)
                .map(|k| {
                    let j = rest.neighbors[k] as usize;
                    let r = rest.rest_offset[k].length();
                    let dw = rest.kernel.dw_dr_sym(r, rest.h[i], rest.h[j]) as f64;
                    -rest.volume[j] * f64::from(r) * dw
                })
                .sum::<f64>()
                / 3.0
        })
        .fold(0.0, f64::max)
}

/// Smallest accepted det M / (tr M / 3)³ of a particle's current volume moment M in
/// [`volume_rate_corrections`] (dimensionless): below it (a neighbourhood flattened to a plane
/// or a line) M is not inverted and the scalar correction tr M0 / tr M is used instead.
const MIN_MOMENT_CONDITION: f64 = 1e-3;

/// The correction G_k (dimensionless 3×3) of every particle's volume rate at the positions
/// `pos` (m), bulk volumes `volume` (m³) and deformation gradients `deformation` (rest
/// order; empty: no rotation).
///
/// The rate dV_k/dt = Σ_j b_kj·(v_j − v_k) with b_kj = V_k V_j w_kj Ḡ_kjᵀ x_kj,
/// Ḡ_kj = ½(G_k + G_j), is the SPH divergence V_k ∇·v of the current configuration when
/// G_k = M_k⁻¹ Q_k, M_k = Σ_j V_j w_kj x_kj ⊗ x_kj (current positions and volumes, over the
/// rest neighbours) and Q_k = R_k M0_k R_kᵀ / λ (M0_k the same sum at rest with V0, R_k the
/// polar rotation of F_k): for a linear velocity v = D x the bulk rate is
/// V_k tr(M_k⁻¹ Q_k D M_k) = V_k tr D (Q = I in the bulk), whatever the deformation, and at
/// rest G = I/λ gives b_kj = V0_k V0_j w_kj x_kj/λ (surface particles included). Pairs stay
/// antisymmetric (b_jk = −b_kj), so the volume a region gains is what crosses its boundary.
/// The rest-frame coefficients alone (V0 and λ with the kernel at the current distances, the
/// form used until session 17) overstate the rate 2.9× at 50 % uniaxial compression (the
/// lattice and velocity gradient of tests/volume_rate.rs, measured), and the integrated V of
/// a squeezed sponge left its det F (V/V0 = 1.34 at det F = 0.55, measured; docs/design.md
/// §2.3).
pub fn volume_rate_corrections(
    rest: &RestState,
    pos: &[Vec3A],
    volume: &[f64],
    deformation: &[Mat3A],
    lambda: f64,
) -> Vec<DMat3> {
    corrections_into(rest, pos, volume, deformation, lambda, &[], &mut Vec::new())
}

/// M0_k = Σ_j V0_j w_kj x0_kj ⊗ x0_kj (m³·m²/m⁵ = dimensionless… volume-weighted second
/// moment of the rest offsets, m² · m³ · 1/m⁵) of every rest particle: the rest moment of
/// [`volume_rate_corrections`], constant for a body (compute it once and pass it as
/// [`Skeleton::rest_moment`]).
pub fn rest_volume_moments(rest: &RestState) -> Vec<DMat3> {
    (0..rest.len())
        .into_par_iter()
        .with_min_len(ROWS_PER_TASK)
        .map(|r| rest_moment_of(rest, r))
        .collect()
}

/// M0_r of [`rest_volume_moments`] for one rest particle.
fn rest_moment_of(rest: &RestState, r: usize) -> DMat3 {
    let mut m0 = DMat3::ZERO;
    for k in rest.range(r) {
        let j = rest.neighbors[k] as usize;
        let x0 = dv(rest.rest_offset[k]);
        let len0 = x0.length();
        if len0 > 0.0 {
            let dw = rest.kernel.dw_dr_sym(len0 as f32, rest.h[r], rest.h[j]) as f64;
            m0 += outer(x0, x0) * (-dw / len0 * rest.volume[j]);
        }
    }
    m0
}

/// The current offset x_rj (m) and −W′(r)/r (1/m⁵… the kernel's radial factor) of one rest
/// pair, shared by the moment M and the rate coefficient b.
#[derive(Debug, Clone, Copy, Default)]
struct PairGeometry {
    offset: DVec3,
    /// −W′(|x|)/|x|; 0 for coincident particles.
    radial: f64,
}

/// [`volume_rate_corrections`] with the pair geometry it used written into `geometry` (rest
/// pair order), with the rest moments `rest_moment` when given (empty: summed here).
fn corrections_into(
    rest: &RestState,
    pos: &[Vec3A],
    volume: &[f64],
    deformation: &[Mat3A],
    lambda: f64,
    rest_moment: &[DMat3],
    geometry: &mut Vec<PairGeometry>,
) -> Vec<DMat3> {
    let per = &rest.periodic;
    per_pair_into(
        rest,
        |r, k| {
            let j = rest.neighbors[k] as usize;
            let x = dv(per.delta(pos[j], pos[r]));
            let len = x.length();
            let radial = if len > 0.0 {
                -(rest.kernel.dw_dr_sym(len as f32, rest.h[r], rest.h[j]) as f64) / len
            } else {
                0.0
            };
            PairGeometry { offset: x, radial }
        },
        geometry,
    );
    let geo = &*geometry;
    (0..rest.len())
        .into_par_iter()
        .with_min_len(ROWS_PER_TASK)
        .map(|r| {
            let mut m = DMat3::ZERO;
            for k in rest.range(r) {
                let j = rest.neighbors[k] as usize;
                let pg = geo[k];
                m += outer(pg.offset, pg.offset) * (pg.radial * volume[j].max(0.0));
            }
            let m0 = rest_moment
                .get(r)
                .copied()
                .unwrap_or_else(|| rest_moment_of(rest, r));
            let rot = deformation.get(r).map_or(DMat3::IDENTITY, |f| {
                crate::elastic::polar::polar_rotation(glam::Mat3::from(*f).as_dmat3())
            });
            let q = rot * m0 * rot.transpose() * (1.0 / lambda);
            let tr = m.x_axis.x + m.y_axis.y + m.z_axis.z;
            if tr.is_nan() || tr <= 0.0 {
                return DMat3::ZERO;
            }
            let det = m.determinant();
            if det.is_finite() && det > MIN_MOMENT_CONDITION * (tr / 3.0).powi(3) {
                m.inverse() * q
            } else {
                let tr0 = m0.x_axis.x + m0.y_axis.y + m0.z_axis.z;
                DMat3::IDENTITY * (tr0 / (tr * lambda))
            }
        })
        .collect()
}

/// b_rj = ∂V_r/∂x_j (m²) of rest pair `k` = (r, j) ([`volume_rate_corrections`]) from its
/// geometry.
#[inline]
fn rate_coefficient(
    rest: &RestState,
    geometry: &[PairGeometry],
    volume: &[f64],
    g: &[DMat3],
    r: usize,
    k: usize,
) -> DVec3 {
    let j = rest.neighbors[k] as usize;
    let PairGeometry { offset, radial } = geometry[k];
    if radial == 0.0 {
        return DVec3::ZERO;
    }
    let gm = (g[r] + g[j]) * 0.5;
    gm.transpose() * offset * (radial * volume[r].max(0.0) * volume[j].max(0.0))
}

/// Adds to the bulk volumes `volume` (m³, rest order) of a skeleton the change its volume rate
/// gives for displacements its velocities did not make: `shifts` holds `(rest index, δ)` (m),
/// e.g. the wall guard's corrections of particles it stopped at a wall.
///
/// The bulk volume is integrated as dV_r/dt = Σ_j b_rj·(v_j − v_r) with the velocities, and a
/// position correction δ_a is a displacement without a velocity: left out, a particle held at
/// a wall by the guard while its velocity pushed into it integrated a volume change it never
/// had, every substep (measured: a dry ball at rest in a funnel gained 6 % pore volume in
/// 2 s at a constant det F). Each pair (a, j) of a shifted particle a changes V_a and V_j by
/// b_aj·(0 − δ_a), as the rate does for a velocity; b at the positions `pos` and the
/// deformation gradients `deformation` (rest order).
pub fn add_displacement_volume(
    rest: &RestState,
    pos: &[Vec3A],
    deformation: &[Mat3A],
    lambda: f64,
    shifts: &[(usize, Vec3A)],
    volume: &mut [f64],
) {
    let mut geometry = Vec::new();
    let g = corrections_into(rest, pos, volume, deformation, lambda, &[], &mut geometry);
    let before = volume.to_vec();
    for &(a, delta) in shifts {
        let da = dv(delta);
        for k in rest.range(a) {
            let j = rest.neighbors[k] as usize;
            let change = -rate_coefficient(rest, &geometry, &before, &g, a, k).dot(da);
            volume[a] += change;
            volume[j] += change;
        }
    }
}

/// Rows per parallel task of the operator passes (each row holds ~60 pairs).
const ROWS_PER_TASK: usize = 64;

/// `f(r, k)` for every rest pair k of every particle r into `out` (pair order, its
/// allocation reused), computed in parallel blocks of [`ROWS_PER_TASK`] rows written in place
/// (an indexed fill: rayon's collect of a flattened iterator goes through a list of vectors
/// and a copy).
fn per_pair_into<T: Send + Copy + Default>(
    rest: &RestState,
    f: impl Fn(usize, usize) -> T + Sync,
    out: &mut Vec<T>,
) {
    let n = rest.len();
    out.clear();
    out.resize(rest.neighbors.len(), T::default());
    let mut blocks: Vec<(usize, &mut [T])> = Vec::with_capacity(n.div_ceil(ROWS_PER_TASK));
    let mut tail = &mut out[..];
    let mut r0 = 0;
    while r0 < n {
        let r1 = (r0 + ROWS_PER_TASK).min(n);
        let len = (rest.offsets[r1] - rest.offsets[r0]) as usize;
        let (block, rest_of) = std::mem::take(&mut tail).split_at_mut(len);
        blocks.push((r0, block));
        tail = rest_of;
        r0 = r1;
    }
    blocks.into_par_iter().for_each(|(r0, block)| {
        let base = rest.offsets[r0] as usize;
        for r in r0..(r0 + ROWS_PER_TASK).min(n) {
            for k in rest.range(r) {
                block[k - base] = f(r, k);
            }
        }
    });
}

/// Per-pair arrays of the pore-water solve kept between solves (one set per skeleton), so
/// that each substep writes into memory already mapped instead of allocating megabytes
/// afresh (the allocator returned them to the system and every substep faulted them in
/// again: page faults and unmapping were about 8 % of a dry sponge's substep in perf, much
/// of it these arrays).
#[derive(Debug, Clone, Default)]
pub struct PoreWaterBuffers {
    bodies: Vec<BodyBuffers>,
}

#[derive(Debug, Clone, Default)]
struct BodyBuffers {
    geometry: Vec<PairGeometry>,
    pair: Vec<DVec3>,
}

/// Per-skeleton operator data: ∂V_r/∂x of every rest pair at the current positions.
struct Body<'a> {
    sk: Skeleton<'a>,
    /// ∂V_r/∂x_j = b_rj per rest pair (r, j) (m²).
    pair: Vec<DVec3>,
    /// ∂V_r/∂x_r = −Σ_j b_rj per rest particle (m²).
    own: Vec<DVec3>,
    /// Unknown index per rest particle (`u32::MAX`: not coupled in this pass).
    unknown: Vec<u32>,
    /// Rows with an unknown among themselves or their rest neighbours: the only ones the
    /// pore water's force reaches (the others' rows are exact zeros, not summed).
    touched: Vec<bool>,
}

impl<'a> Body<'a> {
    /// The operator of one skeleton, its per-pair arrays written into `buffers` (returned
    /// by [`Body::release`]).
    fn new(sk: Skeleton<'a>, buffers: &mut BodyBuffers) -> Self {
        let rest = sk.rest;
        let n = rest.len();
        let g = corrections_into(
            rest,
            sk.pos,
            sk.volume,
            sk.deformation,
            sk.normalisation,
            sk.rest_moment,
            &mut buffers.geometry,
        );
        let (g, geometry) = (&g, &buffers.geometry);
        let mut pair = std::mem::take(&mut buffers.pair);
        per_pair_into(
            rest,
            |r, k| rate_coefficient(rest, geometry, sk.volume, g, r, k),
            &mut pair,
        );
        let own = (0..n)
            .into_par_iter()
            .with_min_len(ROWS_PER_TASK)
            .map(|r| -rest.range(r).map(|k| pair[k]).sum::<DVec3>())
            .collect();
        Self {
            sk,
            pair,
            own,
            unknown: vec![u32::MAX; n],
            touched: vec![false; n],
        }
    }

    /// Gives the per-pair array back to `buffers` for the next solve.
    fn release(self, buffers: &mut BodyBuffers) {
        buffers.pair = self.pair;
    }

    /// Marks the rows the pore water's force reaches: the unknowns and their rest
    /// neighbours (call after setting `unknown`).
    fn mark_touched(&mut self) {
        let rest = self.sk.rest;
        self.touched.fill(false);
        for r in 0..rest.len() {
            if self.unknown[r] != u32::MAX {
                self.touched[r] = true;
                for k in rest.range(r) {
                    self.touched[rest.neighbors[k] as usize] = true;
                }
            }
        }
    }

    /// g_a = Σ_k η p_k ∂V_k/∂x_a (N) for the pressures `p` of the unknowns (scattered from
    /// every coupled row).
    fn force(&self, p: &[f64], e: &mut Vec<f64>, out: &mut Vec<DVec3>) {
        let rest = self.sk.rest;
        let eta = self.sk.biot;
        e.clear();
        e.extend(self.unknown.iter().map(|&u| {
            if u == u32::MAX {
                0.0
            } else {
                eta * p[u as usize]
            }
        }));
        let e = &*e;
        out.clear();
        out.resize(rest.len(), DVec3::ZERO);
        out.par_iter_mut()
            .with_min_len(ROWS_PER_TASK)
            .enumerate()
            .for_each(|(a, g)| {
                if !self.touched[a] {
                    *g = DVec3::ZERO;
                    return;
                }
                let mut acc = self.own[a] * e[a];
                for k in rest.range(a) {
                    let j = rest.neighbors[k] as usize;
                    if e[j] != 0.0 {
                        acc += self.pair[rest.reverse_pair[k] as usize] * e[j];
                    }
                }
                *g = acc;
            });
    }

    /// (B w)_r = Σ_a ∂V_r/∂x_a · w_a of rest particle r for a velocity-like field w.
    fn volume_rate(&self, w: &[DVec3], r: usize) -> f64 {
        let rest = self.sk.rest;
        let mut s = self.own[r].dot(w[r]);
        for k in rest.range(r) {
            s += self.pair[k].dot(w[rest.neighbors[k] as usize]);
        }
        s
    }

    /// Σ_a |∂V_r/∂x_a|²/m_a: the skeleton's inertia diagonal of rest particle r.
    fn inertia_diagonal(&self, r: usize) -> f64 {
        let rest = self.sk.rest;
        let inv = self.sk.inv_inertia;
        let mut s = self.own[r].length_squared() * inv[r];
        for k in rest.range(r) {
            s += self.pair[k].length_squared() * inv[rest.neighbors[k] as usize];
        }
        s
    }
}

/// Removes from `a` (the pore water's acceleration of one particle) its component along the
/// contact normal `n` (zero: none) and returns what it removed.
#[inline]
fn constrain(a: &mut DVec3, n: Vec3A) -> DVec3 {
    if n == Vec3A::ZERO {
        return DVec3::ZERO;
    }
    let n = dv(n);
    let removed = n * a.dot(n);
    *a -= removed;
    removed
}

/// One coupled particle's place.
#[derive(Clone, Copy)]
struct Unknown {
    /// Context index.
    ctx: usize,
    /// Skeleton and rest index.
    body: usize,
    rest: usize,
}

/// Solves the pore-water pressure of the coupled particles (`coupled`, context order: each
/// must be a particle of exactly one of `skeletons`) over `dt` (s), starting from their
/// previous pressures `previous` (Pa, context order). Updates the absorbed mass of the coupled
/// particles and of their non-coupled porous neighbours (and `fixed_given` of fixed ones) by
/// the Darcy fluxes at the solution, and returns the pressures and the skeletons'
/// accelerations. `st` must hold this substep's geometry (volume, porosity, second moments)
/// and potentials of the non-coupled particles.
#[expect(
    clippy::too_many_arguments,
    reason = "the solve's inputs, each a different array"
)]
pub fn solve_pore_water(
    ctx: &PorousContext,
    st: &mut PorousState,
    coupled: &[bool],
    constrained: &[bool],
    previous: &[f64],
    faces: &[Option<SeepageFace>],
    skeletons: &[Skeleton],
    dt: f64,
    settings: &PoreWaterSettings,
    buffers: &mut PoreWaterBuffers,
) -> PoreWaterStep {
    let n = ctx.len();
    buffers
        .bodies
        .resize_with(skeletons.len().max(buffers.bodies.len()), Default::default);
    let mut bodies: Vec<Body> = skeletons
        .iter()
        .zip(buffers.bodies.iter_mut())
        .map(|(sk, buf)| Body::new(*sk, buf))
        .collect();
    let net = Network::new(
        ctx,
        st,
        coupled,
        constrained,
        previous,
        faces,
        skeletons,
        dt,
    );
    let mut out = PoreWaterStep {
        pressure: vec![0.0; n],
        acceleration: skeletons
            .iter()
            .map(|sk| vec![Vec3A::ZERO; sk.rest.len()])
            .collect(),
        ..Default::default()
    };
    let unknowns = net.assign_unknowns(&mut bodies);
    let p_unk = solve_pressures(&net, st, &bodies, &unknowns, previous, settings, &mut out);
    let pressure_of = |i: usize| {
        let u = unknowns.of_ctx[i];
        if u == u32::MAX {
            0.0
        } else {
            p_unk[u as usize].max(0.0)
        }
    };
    for u in &unknowns.list {
        out.pressure[u.ctx] = pressure_of(u.ctx);
    }
    let clamped: Vec<f64> = p_unk.iter().map(|p| p.max(0.0)).collect();
    skeleton_response(&bodies, &clamped, dt, &mut out);
    let potential = |i: usize| pressure_of(i) + net.base_potential(i);
    let flows = net.darcy_flows(&unknowns.list, &pressure_of, &potential);
    let mut dm = net.limited_exchange(st, &flows, &out.volume_change);
    // Seepage into air: debited into `seep_pending` (spawned as droplets by the emission).
    for u in &unknowns.list {
        if let Some((t, psi_air)) = net.face[u.ctx] {
            let out_flow = (dt * t * (potential(u.ctx) - psi_air)).max(0.0);
            dm[u.ctx] -= out_flow;
            st.seep_pending[u.ctx] += out_flow;
            out.seepage += out_flow;
        }
    }
    for (i, &d) in dm.iter().enumerate() {
        if d == 0.0 {
            continue;
        }
        if st.fixed[i] {
            st.fixed_given[i] -= d;
            out.boundary_inflow -= d;
        } else {
            st.absorbed_mass[i] += d;
        }
    }
    for (body, buf) in bodies.into_iter().zip(buffers.bodies.iter_mut()) {
        body.release(buf);
    }
    out
}

/// The Darcy network of one solve: which context particles are unknowns, their pair
/// transmissibilities, open faces and the potentials held at their non-coupled neighbours.
struct Network<'a> {
    ctx: &'a PorousContext<'a>,
    dt: f64,
    /// Skeleton and rest index of each context particle (`u32::MAX`: in no skeleton).
    place: Vec<(u32, u32)>,
    /// Unknowns: every coupled or constrained particle (p ≥ 0 against m ≤ ρ_f V_p, its
    /// pressure driving Darcy fluxes).
    active: Vec<bool>,
    /// The saturated unknowns, which carry their whole flux.
    wet: Vec<bool>,
    /// Pair transmissibilities of every unknown with its porous neighbours.
    pairs: Vec<Vec<(usize, f64)>>,
    /// Seepage face open to air (k_r = 1) of each unknown: (transmissibility, Ψ_air).
    face: Vec<Option<(f64, f64)>>,
    /// Potential of each non-coupled particle held through the solve.
    held: Vec<f64>,
}

impl<'a> Network<'a> {
    /// The network of one solve, from [`solve_pore_water`]'s inputs.
    #[expect(
        clippy::too_many_arguments,
        reason = "the solve's inputs, each a different array"
    )]
    fn new(
        ctx: &'a PorousContext<'a>,
        st: &PorousState,
        coupled: &[bool],
        constrained: &[bool],
        previous: &[f64],
        faces: &[Option<SeepageFace>],
        skeletons: &[Skeleton],
        dt: f64,
    ) -> Self {
        let n = ctx.len();
        let mut place = vec![(u32::MAX, u32::MAX); n];
        for (b, sk) in skeletons.iter().enumerate() {
            for (r, &c) in sk.context_index.iter().enumerate() {
                if c != u32::MAX {
                    place[c as usize] = (b as u32, r as u32);
                }
            }
        }
        let member = |i: usize| place[i].0 != u32::MAX && !st.fixed[i];
        let active: Vec<bool> = (0..n)
            .map(|i| (coupled[i] || constrained.get(i).copied().unwrap_or(false)) && member(i))
            .collect();
        let wet: Vec<bool> = (0..n).map(|i| coupled[i] && member(i)).collect();
        let pairs = coupled_pairs(ctx, st, &active);
        // Seepage faces open to air (k_r = 1): outflow only, decided on the previous pressure.
        let face: Vec<Option<(f64, f64)>> = (0..n)
            .map(|i| {
                let f = faces.get(i).copied().flatten()?;
                let base = if wet[i] {
                    ctx.gravity_potential(i)
                } else {
                    st.potential[i]
                };
                let open = previous[i].max(0.0) + base > f.potential;
                (active[i] && open).then_some((f.transmissibility, f.potential))
            })
            .collect();
        let held = held_potentials(ctx, st, &wet, &pairs, dt);
        Self {
            ctx,
            dt,
            place,
            active,
            wet,
            pairs,
            face,
            held,
        }
    }

    /// Potential of a particle without its pore-water pressure: gravity for a saturated one,
    /// the held potential (capillary suction limited as in [`held_potentials`], and gravity)
    /// otherwise.
    fn base_potential(&self, i: usize) -> f64 {
        if self.wet[i] {
            self.ctx.gravity_potential(i)
        } else {
            self.held[i]
        }
    }

    /// Numbers the unknowns in context order and marks them, and the rows their force
    /// reaches, in their bodies.
    fn assign_unknowns(&self, bodies: &mut [Body]) -> Unknowns {
        let n = self.ctx.len();
        let mut list = Vec::new();
        let mut of_ctx = vec![u32::MAX; n];
        for body in bodies.iter_mut() {
            body.unknown.fill(u32::MAX);
        }
        for i in (0..n).filter(|&i| self.active[i]) {
            let (b, r) = (self.place[i].0 as usize, self.place[i].1 as usize);
            of_ctx[i] = list.len() as u32;
            bodies[b].unknown[r] = list.len() as u32;
            list.push(Unknown {
                ctx: i,
                body: b,
                rest: r,
            });
        }
        for body in bodies.iter_mut() {
            body.mark_touched();
        }
        Unknowns { list, of_ctx }
    }

    /// Δt T (Ψ_i − Ψ_j) (kg) from i to j of every pair at the pressures `pressure_of` and
    /// potentials `potential` (each pair of unknowns once, from its lower index).
    fn darcy_flows(
        &self,
        unknowns: &[Unknown],
        pressure_of: &impl Fn(usize) -> f64,
        potential: &impl Fn(usize) -> f64,
    ) -> Vec<(usize, usize, f64)> {
        let mut flows = Vec::new();
        for u in unknowns {
            let i = u.ctx;
            let psi_i = potential(i);
            for &(j, t) in &self.pairs[i] {
                if self.active[j] && j < i {
                    continue;
                }
                // Between two unsaturated particles only the pore water's share: their
                // capillary and gravity flow is the porous solve's.
                let f = if self.wet[i] || self.wet[j] {
                    psi_i - potential(j)
                } else {
                    pressure_of(i) - pressure_of(j)
                };
                flows.push((i, j, self.dt * t * f));
            }
        }
        flows
    }

    /// The mass change of every context particle by `flows`, limited pair-wise so that a
    /// non-coupled donor never gives more than it holds and a non-coupled receiver never
    /// takes more than its pores' room after this substep's `volume_change` (per skeleton):
    /// its flows scale by min(1, m_j / Σ outflow_j), or min(1, room_j / Σ inflow_j) (mass
    /// stays conserved; what a coupled particle could not give is its next step's residual).
    fn limited_exchange(
        &self,
        st: &PorousState,
        flows: &[(usize, usize, f64)],
        volume_change: &[Vec<f64>],
    ) -> Vec<f64> {
        let n = self.ctx.len();
        let rho = self.ctx.fluid_density;
        let mut outflow = vec![0.0; n];
        let mut inflow = vec![0.0; n];
        for &(_, j, f) in flows {
            if !self.active[j] && !st.fixed[j] {
                if f < 0.0 {
                    outflow[j] -= f;
                } else {
                    inflow[j] += f;
                }
            }
        }
        let room_after = |j: usize| {
            let dv = match self.place[j] {
                (b, r) if b != u32::MAX => volume_change[b as usize][r as usize],
                _ => 0.0,
            };
            (rho * (st.pore_volume(j) + dv) - st.absorbed_mass[j]).max(0.0)
        };
        let mut dm = vec![0.0; n];
        for &(i, j, f) in flows {
            let f = if self.active[j] || st.fixed[j] {
                f
            } else if f < 0.0 && outflow[j] > st.absorbed_mass[j] {
                f * (st.absorbed_mass[j].max(0.0) / outflow[j])
            } else if f > 0.0 && inflow[j] > room_after(j) {
                f * (room_after(j) / inflow[j])
            } else {
                f
            };
            dm[i] -= f;
            dm[j] += f;
        }
        dm
    }
}

/// The unknowns of one solve.
struct Unknowns {
    list: Vec<Unknown>,
    /// Unknown index of each context particle (`u32::MAX`: none).
    of_ctx: Vec<u32>,
}

/// Pair transmissibilities of every `active` particle with its porous neighbours (empty rows
/// for the others).
fn coupled_pairs(ctx: &PorousContext, st: &PorousState, active: &[bool]) -> Vec<Vec<(usize, f64)>> {
    let nl = ctx.neighbors;
    (0..ctx.len())
        .into_par_iter()
        .map(|i| {
            if !active[i] {
                return Vec::new();
            }
            nl.of(i)
                .iter()
                .map(|&j| j as usize)
                .filter(|&j| ctx.is_porous(j))
                .filter_map(|j| {
                    let t = super::implicit::pair_transmissibility(ctx, st, i, j);
                    (t != 0.0).then_some((j, t))
                })
                .collect()
        })
        .collect()
}

/// Potential of the non-coupled neighbours, held through the solve. Its capillary suction
/// (Eq 4, stiff near S = 1 for small α: 6 kPa at S = 1 − 1e-4 for k_c = 1.5e4 Pa, α = 0.1)
/// is limited to what fills the neighbour's remaining pore room within this substep: held
/// at full strength it pulled a whole percent of pore volume into such a particle in one
/// substep (measured; 2e7 Pa of overfill at the next), a flux that in fact stops as the
/// particle fills.
fn held_potentials(
    ctx: &PorousContext,
    st: &PorousState,
    wet: &[bool],
    pairs: &[Vec<(usize, f64)>],
    dt: f64,
) -> Vec<f64> {
    let n = ctx.len();
    let rho = ctx.fluid_density;
    let mut conductance = vec![0.0; n];
    for i in (0..n).filter(|&i| wet[i]) {
        for &(j, t) in &pairs[i] {
            if !wet[j] && !st.fixed[j] {
                conductance[j] += dt * t;
            }
        }
    }
    (0..n)
        .map(|j| {
            if conductance[j] > 0.0 {
                let room = (rho * st.pore_volume(j) - st.absorbed_mass[j]).max(0.0);
                let pc = st.capillary_pressure[j].max(0.0);
                st.potential[j] + pc - pc.min(room / conductance[j])
            } else {
                st.potential[j]
            }
        })
        .collect()
}

/// The pressures of the `unknowns` (Pa, unknown order; negative entries are at the bound,
/// p = 0) by MPRGP from the previous ones; fills `out`'s unknowns, iterations, residual and
/// released count.
fn solve_pressures(
    net: &Network,
    st: &PorousState,
    bodies: &[Body],
    unknowns: &Unknowns,
    previous: &[f64],
    settings: &PoreWaterSettings,
    out: &mut PoreWaterStep,
) -> Vec<f64> {
    let (ctx, dt) = (net.ctx, net.dt);
    let rho = ctx.fluid_density;
    let list = &unknowns.list;
    let m = list.len();
    out.unknowns = m;
    if m == 0 {
        return Vec::new();
    }
    // Row data: storage ρ_f V_p/K_w, Darcy diagonal, right-hand side.
    let storage: Vec<f64> = list
        .iter()
        .map(|u| {
            let k_w = ctx.materials[st.material[u.ctx] as usize].pore_water_modulus;
            rho * st.pore_volume(u.ctx) / k_w
        })
        .collect();
    // Predicted volume rates B v* per body.
    let w: Vec<Vec<DVec3>> = bodies
        .iter()
        .map(|body| body.sk.predicted_velocity.iter().map(|&v| dv(v)).collect())
        .collect();
    let mut rhs = vec![0.0; m];
    let mut diag = vec![0.0; m];
    for (k, u) in list.iter().enumerate() {
        let body = &bodies[u.body];
        // m' = ρ_f V_p' (1 + p'/K_w) from the actual state: an earlier step's residual (or
        // linearisation error) is made good here rather than carried on.
        let mut b = st.absorbed_mass[u.ctx]
            - rho * st.pore_volume(u.ctx)
            - rho * dt * body.volume_rate(&w[u.body], u.rest);
        let mut d = storage[k] + rho * dt * dt * body.sk.biot * body.inertia_diagonal(u.rest);
        let gu = net.base_potential(u.ctx);
        if let Some((t, psi_air)) = net.face[u.ctx] {
            d += dt * t;
            b -= dt * t * (gu - psi_air);
        }
        for &(j, t) in &net.pairs[u.ctx] {
            d += dt * t;
            if net.wet[u.ctx] || net.wet[j] {
                b -= dt * t * (gu - net.base_potential(j));
            }
        }
        rhs[k] = b;
        diag[k] = d;
    }
    let inv_diag: Vec<f64> = diag
        .iter()
        .map(|&d| if d > 0.0 { 1.0 / d } else { 0.0 })
        .collect();
    let mut p_unk: Vec<f64> = list.iter().map(|u| previous[u.ctx].max(0.0)).collect();
    let (mut g, mut e) = (Vec::new(), Vec::new());
    let mut acc: Vec<Vec<DVec3>> = vec![Vec::new(); bodies.len()];
    let mut matvec = |x: &[f64], y: &mut Vec<f64>| {
        y.clear();
        y.resize(m, 0.0);
        for (body, a) in bodies.iter().zip(acc.iter_mut()) {
            body.force(x, &mut e, &mut g);
            let inv = body.sk.inv_inertia;
            let normals = body.sk.constraint_normal;
            a.clear();
            a.extend(g.iter().zip(inv).enumerate().map(|(r, (&f, &im))| {
                let mut acc = f * im;
                if let Some(&n) = normals.get(r) {
                    constrain(&mut acc, n);
                }
                acc
            }));
        }
        let acc = &acc;
        y.par_iter_mut()
            .with_min_len(ROWS_PER_TASK)
            .enumerate()
            .for_each(|(k, out)| {
                let u = &list[k];
                let body = &bodies[u.body];
                let mut s =
                    storage[k] * x[k] + rho * dt * dt * body.volume_rate(&acc[u.body], u.rest);
                if let Some((t, _)) = net.face[u.ctx] {
                    s += dt * t * x[k];
                }
                for &(j, t) in &net.pairs[u.ctx] {
                    let uj = unknowns.of_ctx[j];
                    let xj = if uj != u32::MAX { x[uj as usize] } else { 0.0 };
                    s += dt * t * (x[k] - xj);
                }
                *out = s;
            });
    };
    let limit: Vec<f64> = list
        .iter()
        .map(|u| settings.tolerance * rho * st.pore_volume(u.ctx))
        .collect();
    // MPRGP hands `converged` the projected residual (b − A p where p > 0, max(b − A p, 0)
    // at p = 0, where the water only has to fit): the last one it saw is the result's.
    let last_residual = std::cell::Cell::new(f64::INFINITY);
    let converged = |r: &[f64]| {
        let worst = r
            .iter()
            .zip(list)
            .map(|(&r, u)| r.abs() / (rho * st.pore_volume(u.ctx)))
            .fold(0.0, f64::max);
        last_residual.set(worst);
        r.iter().zip(&limit).all(|(&r, &l)| r.abs() <= l)
    };
    let iterations = krylov::mprgp(
        &mut matvec,
        &inv_diag,
        &rhs,
        &mut p_unk,
        settings.max_iterations,
        converged,
    );
    out.iterations += iterations;
    out.residual = if iterations < settings.max_iterations {
        last_residual.get()
    } else {
        // Stopped by the iteration limit after a step it did not check: the residual of
        // the result itself.
        let mut y = Vec::new();
        matvec(&p_unk, &mut y);
        (0..m)
            .map(|k| {
                let r = (rhs[k] - y[k]) / (rho * st.pore_volume(list[k].ctx));
                if p_unk[k] > 0.0 {
                    r.abs()
                } else {
                    r.max(0.0)
                }
            })
            .fold(0.0, f64::max)
    };
    out.released = p_unk.iter().filter(|&&p| p <= 0.0).count();
    p_unk
}

/// The skeletons' accelerations from the pore water at the pressures `clamped` (Pa, unknown
/// order, ≥ 0), what the contact constraints took of them, and the bulk volume change with
/// the final velocities, into `out`.
fn skeleton_response(bodies: &[Body], clamped: &[f64], dt: f64, out: &mut PoreWaterStep) {
    let mut force = Vec::new();
    for (b, body) in bodies.iter().enumerate() {
        let inv = body.sk.inv_inertia;
        let mut vel: Vec<DVec3> = body.sk.predicted_velocity.iter().map(|&v| dv(v)).collect();
        let mut taken = Vec::new();
        if !clamped.is_empty() {
            body.force(clamped, &mut Vec::new(), &mut force);
            let normals = body.sk.constraint_normal;
            for (a, (f, &im)) in force.iter().zip(inv).enumerate() {
                let mut acc = *f * im;
                if let Some(&n) = normals.get(a) {
                    let removed = constrain(&mut acc, n);
                    if removed != DVec3::ZERO {
                        taken.resize(body.sk.rest.len(), Vec3A::ZERO);
                        taken[a] = Vec3A::new(removed.x as f32, removed.y as f32, removed.z as f32);
                    }
                }
                out.acceleration[b][a] = Vec3A::new(acc.x as f32, acc.y as f32, acc.z as f32);
                vel[a] += acc * dt;
            }
        }
        out.constrained_acceleration.push(taken);
        out.volume_change.push(
            (0..body.sk.rest.len())
                .map(|r| dt * body.volume_rate(&vel, r))
                .collect(),
        );
    }
}
