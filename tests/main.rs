//! Workspace integration tests: headless schedule runs and the acceptance cases of
//! VALIDATION.md at their CI-scale rungs. One binary, modules inside.

mod common;
mod fluid_cases;
mod schedule;
