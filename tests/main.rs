//! Workspace integration tests: headless schedule runs and the acceptance cases of
//! docs/validation.md at their CI-scale rungs. One binary, modules inside.

mod common;
mod consolidation;
mod determinism;
mod elastic_bodies;
mod fluid_cases;
mod gripper;
mod porous_cases;
mod porous_columns;
mod schedule;
mod squeeze;
mod walls;
mod wet_weakening;
