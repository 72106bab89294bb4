//! Porous flow of \[LAD08\] (Lenaerts, Adams & Dutré 2008, "Porous Flow in Particle-Based Fluid
//! Simulations", §3–4): porous particles holding absorbed liquid, capillary and pore-water
//! pressure, Darcy flow between porous particles, absorption from and emission into free fluid.
//!
//! Pure numerics on packed, cell-sorted slices (no ECS). All masses are f64.
//!
//! # Citation keys
//! - \[LAD08\] Lenaerts, Adams, Dutré 2008, the paper this module implements.
//! - \[CM99\] Cleary & Monaghan 1999, conduction (∇·(k∇T)) with SPH: the two-point flux.
//! - \[CBZ90\] Celia, Bouloutas & Zarba 1990, the mass-conservative mixed form of Richards' equation.
//! - \[AHB07\] Adams, Keiser, Pauly, Guibas, Gross, Dutré 2007, adaptive sampling: the spawn distance rule.
//! - \[BL01\] Bonet & Lok 1999/2001, kernel-gradient correction.
//!
//! # Map of equations
//! | where | equation |
//! | --- | --- |
//! | [`constitutive::saturation`] | Eq 2: S_i = m^p_i / (ρ_f φ_i V_i) |
//! | [`paper`] | Eq 3 sum form ∇P^c_i = Σ_j V_j P^c_j ∇_iW_ij (only in the `Paper` model) |
//! | [`constitutive::capillary_pressure`] | Eq 4: P^c = k_c (1 − S)^α |
//! | [`state::update_density`] | Eq 5: φ_i = φ0 ρ^s_0,i / ρ^s_i, ρ^s_i = Σ_{j ∈ body(i)} m_j W_ij |
//! | [`constitutive::pore_pressure`] | Eq 6: P^p = k_p S ((ρ^s/ρ^s_0)^γ − 1) |
//! | [`state::pore_velocity`] | Eq 7: v^p = −K/(φμ) (∇P^p − ∇P^c − ρ_f g) = −K/(φμ) ∇Ψ |
//! | [`paper::step`] | Eq 8–10 made buildable (`Paper` model) |
//! | [`constitutive::bulk_rest_density`] | Eq 11 |
//! | [`constitutive::effective_stress_pressure`] | Eq 12 |
//! | [`constitutive::wetness`] | Eq 13 |
//!
//! # The `Darcy` model (default)
//!
//! **Continuum.** Mass of absorbed liquid per bulk volume is ρ_f φ S. Darcy's law with the
//! paper's pressures (Eq 7) gives the flux q = −(K k_r/μ) ∇Ψ with one potential
//!
//! Ψ = P^w − P^c − ρ_f g·x,  P^w = P^p + K_w (S − 1)⁺,
//!
//! and mass balance ∂(ρ_f φ S)/∂t = ∇·(ρ_f K k_r/μ ∇Ψ): Richards' equation. k_r = S^β is the
//! relative permeability; it plays the role of the paper's S_j^β (Eq 9).
//!
//! **Saturated zones.** Pore water is incompressible in reality; we give it its real bulk
//! modulus K_w = [`material::WATER_BULK_MODULUS`] (2.2e9 Pa, the field
//! [`material::PorousMaterial::pore_water_modulus`]). Overfilling the pores by S − 1 costs the
//! pressure K_w (S − 1), so at the few kPa of the validation cases S − 1 stays below 1e−6, and a
//! saturated region carries a real pressure field (the Darcy column with a ponded head works,
//! and it is continuous with the SPH pressure of touching free fluid). We chose this
//! "slightly compressible" form over a hard S ≤ 1 constraint with a pressure multiplier because
//! it keeps one state law p(S) for every particle (no variable switching), it is exactly the
//! physics, and the implicit solve below uses Ψ as its unknown, so the stiffness 1/K_w only
//! shows up as a tiny storage term (the saturated system is the elliptic pressure problem, well
//! conditioned for CG). The pair-flux limiter in addition caps S at 1 + [`MAX_OVERFILL`].
//!
//! Free fluid has no suction: a fluid particle has Ψ = P_f − ρ_f g·x (its SPH pressure).
//!
//! **Discrete operator \[CM99\].** For pair (i, j), x_ij = x_i − x_j, r = |x_ij|, ∇_iW_ij the
//! symmetric kernel gradient, the mass rate from i to j is
//!
//! F_ij = ρ_f (2 K_ij k_r / μ) V_i V_j (Ψ_i − Ψ_j) |x_ij·∇_iW_ij| / (r² + 0.01 h̄²) · c_ij,
//!
//! K_ij the harmonic mean of the two particles' pair permeabilities a_i(n), a_j(n) (n = x_ij/r;
//! a fluid particle takes its porous neighbour's K): a(n) = k for an isotropic K, and for an
//! anisotropic K the positive lattice-fitted law of [`anisotropy`] whose pair moment is K
//! (the projection nᵀKn would give (tr K·I + 2K)/5), k_r = S^β of the upwind (higher-Ψ) particle, 1 for a fluid donor. Dividing by
//! V_i gives Σ_j V_j 2K (Ψ_j − Ψ_i) |x·∇W|/r², which is Cleary & Monaghan's SPH ∇·(K∇Ψ).
//! c_ij = 2/(nᵀM_i n + nᵀM_j n) renormalises with the second moment
//! M_i = −Σ_j V_j (x_ij·∇_iW_ij)/(r² + 0.01h̄²) x_ij⊗x_ij (= I in the continuum, 0.92 I on a
//! cubic lattice at h = 1.2 dx), bounded to [1/1.25, 1.25] where M is truncated at a free
//! surface; with it the operator reproduces the Laplacian of a quadratic to 0.2 % and a Darcy
//! column's flux to 0.05 % (the test `flux_divergence_*`, `darcy_column_*`). Without it both
//! are 8 % low. With a rest volume V_0 (state field `rest_volume`), V_i = V_0 ρ^s_0/ρ^s, which
//! removes the 1.7 % kernel-sum deficit of V = m/ρ^s from fluxes per geometric area.
//! F_ij is bit-exactly antisymmetric (every factor is formed symmetrically), so
//! Σ_i dm_i/dt = 0 to round-off.
//!
//! **Porous–porous time stepping ([`implicit`]).** Backward Euler in the mixed form \[CBZ90\]
//! with Ψ the unknown and positions frozen: ρ_f φV (S(Ψ^{n+1}) − S^n) = −Δt Σ_j F_ij(Ψ^{n+1}),
//! k_r upwinded, the S(Ψ) law linearised each iteration (Newton). By default Newton includes
//! the derivative of the upwind k_r (nonsymmetric Jacobian, Jacobi-preconditioned BiCGStab):
//! at a sharp β = 7 front this converges in about 5 iterations a step where Picard with k_r
//! lagged (symmetric, Jacobi-preconditioned CG, `newton_relative_permeability = false`) needs
//! about 25. A backtracking line search on max_i |R_i|/(ρ_f φV) guards each step. S(Ψ) is
//! bounded by construction, so every iterate has S ∈ [0, 1 + p/K_w]. Convergence asks for the
//! saturation residual and the potential residual |R_i|/(ρ_f φV dS/dΨ) (Pa): in saturated zones
//! a saturation residual δS is a pressure error K_w δS. The final mass update uses the limited,
//! antisymmetric pair fluxes at the last iterate, so mass is conserved exactly even when the
//! nonlinear solve stops early. Its own Δt_porous (multi-rate).
//!
//! **Fluid–porous exchange ([`darcy::exchange_fluid`]).** The same flux, explicit each fluid
//! substep, with the fluid's Ψ frozen. In addition to the bounds, a no-overshoot limit: the
//! transfer never pushes a porous receiver's Ψ above its highest donor's, nor a porous donor's
//! below its lowest receiver's (no absorb/emit ping-pong; never needs a smaller Δt).
//!
//! **Bounds by pair-flux limiting ([`limiter`]).** Fluxes are scaled per pair (symmetric factor
//! min(donor's, receiver's)) so that no particle leaves [0, (1 + MAX_OVERFILL) ρ_f φ V]; no
//! particle is ever clamped afterwards.
//!
//! # The `Paper` model ([`paper`])
//! Eq 3 in sum form, Eq 7, Eq 8–9 as docs/design.md §3 makes them buildable; explicit; limited.
//!
//! # Call order per substep (what the ECS does)
//! Every kernel runs on a compact [`zone::Zone`] (porous particles and their one-ring, rebuilt
//! with the Verlet list), and the per-substep fluid exchange on its fluid–porous interface,
//! so the cost follows the porous bodies and the wetted surface, not the scene.
//! 1. `Neighbors`/`Density`: when the geometry changed (list rebuild of a deformable body, or
//!    the first time for rigid ones) [`state::update_density`] (ρ^s, φ, V, second moments),
//!    then [`state::update_pressures`] (S, P^c, P^p, P^w, Ψ, bulk rest density, wetness).
//! 2. `PorousFlow`: every k-th substep [`implicit::exchange_porous_wet`] with Δt_porous = kΔt
//!    on the wet region (or [`paper::step`] every substep), then [`state::pore_velocity`]
//!    (Eq 7); every substep [`darcy::exchange_fluid`] and [`emission::absorption_floor`] on the
//!    interface, then [`emission::seepage_spawns`] on the zone.
//! 3. `Topology`: despawn and spawn the requests.

pub mod anisotropy;
pub mod consolidation;
pub mod constitutive;
#[expect(
    clippy::needless_range_loop,
    reason = "index loops over CSR rows and parallel per-particle arrays are the clearest form here"
)]
pub mod darcy;
pub mod emission;
pub mod implicit;
#[expect(
    clippy::needless_range_loop,
    reason = "index loops over CSR rows and parallel per-particle arrays are the clearest form here"
)]
pub mod limiter;
pub mod material;
#[expect(
    clippy::needless_range_loop,
    reason = "index loops over CSR rows and parallel per-particle arrays are the clearest form here"
)]
pub mod paper;
pub mod state;
pub mod zone;

pub use material::{Permeability, PorousMaterial};
pub use state::{PorousContext, PorousState};

/// Largest overfill S − 1 the flux limiter allows (dimensionless).
pub const MAX_OVERFILL: f64 = 1e-6;

/// Regularisation of the two-point flux denominator r² + ε h̄² (\[CM99\]), dimensionless ε.
pub const FLUX_EPS: f64 = 0.01;

/// Which porous-flow model a scene uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum DiffusionModel {
    /// Potential-based Darcy flow with implicit porous–porous exchange (default).
    #[default]
    Darcy,
    /// The paper's Eq 3 sum form and Eq 8–9, explicit.
    Paper,
}
