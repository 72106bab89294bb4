//! SPH elastic solids, pure numerics (no ECS): rest neighbourhoods, corotated linear and
//! Neo-Hookean elasticity with the Bonet–Lok kernel-gradient correction, hourglass control,
//! Kelvin–Voigt damping and the elastic time-step bound.
//!
//! Layout:
//! - [`material`]: parameters with units, defaults, ranges, `validate()`, Lamé constants,
//!   P-wave speed and Δt bound;
//! - [`rest`]: rest neighbourhoods (CSR), rest offsets and volumes, correction matrices;
//! - [`clamp`]: clamped particles as ghosts that impose the clamp's face;
//! - [`deformation`]: F_i and Ḟ_i;
//! - [`polar`]: robust rotation extraction (polar decomposition via symmetric eigen / SVD);
//! - [`stress`]: P(F) of each model and the Kelvin–Voigt stress;
//! - [`hourglass`]: Ganzenmüller's zero-energy mode control;
//! - [`forces`]: the force pass and the elastic energy;
//! - `stepper` (hidden): a symplectic Euler stepper for tests and benchmarks.
//!
//! References: [BIT09] Becker, Ihmsen & Teschner 2009, "Corotated SPH for deformable solids",
//! Eurographics Workshop on Natural Phenomena; [BL99] Bonet & Lok 1999, "Variational and
//! momentum preservation aspects of SPH formulations", CMAME 180; [Gan15] Ganzenmüller 2015,
//! "An hourglass control algorithm for Lagrangian SPH", CMAME 286; [ITF04] Irving, Teran &
//! Fedkiw 2004, "Invertible finite elements for robust simulation of large deformation";
//! [BW08] Bonet & Wood 2008, "Nonlinear continuum mechanics for finite element analysis";
//! [GMS01] Gray, Monaghan & Swift 2001, "SPH elastic dynamics", CMAME 190 (the T5 plate).

pub mod clamp;
pub mod deformation;
pub mod forces;
pub mod hourglass;
pub mod material;
pub mod polar;
pub mod rest;
#[doc(hidden)]
pub mod stepper;
pub mod stress;

pub use forces::{
    clamped_elastic_forces, elastic_energy, elastic_forces, ElasticError, ElasticScratch,
};
pub use material::{ElasticMaterial, ElasticModel, MaterialError, ELASTIC_CFL};
pub use rest::{
    build_rest_state, build_rest_state_with, volumes_from_kernel_sum, volumes_from_mass,
    GradientCorrection, RestError, RestState, DEFAULT_MIN_REST_NEIGHBORS,
};
