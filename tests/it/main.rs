//! Cross-crate integration tests: scenarios run through fov-sim, checked with fov-core's algebra.

mod matlab;
mod nominal;
mod integrators;
