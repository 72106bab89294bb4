//! Pure numerics of porous-sph, with no ECS: kernels, neighbour search, weakly compressible
//! SPH, boundaries, time-step control and the porous-flow formulas of
//! Lenaerts, Adams & Dutré 2008 ([LAD08]).
//!
//! Everything here works on slices of packed per-particle arrays so it can be tested and
//! benchmarked alone; the ECS crate gathers components into these arrays and scatters back.

pub mod contact;
pub mod elastic;
pub mod fluid;
pub mod integrate;
pub mod kernel;
pub mod krylov;
pub mod neighbors;
pub mod periodic;
pub mod phase;
pub mod porous;
pub mod reduce;
pub mod rng;
pub mod sampling;
pub mod state;
pub mod wall_guard;

pub use glam::Vec3A;
pub use kernel::{Kernel, KernelKind};
pub use neighbors::NeighborList;
pub use periodic::Periodicity;
pub use phase::{DynamicsKind, Phase};
