//! Cross-crate integration tests: scenarios run through fov-sim, checked with fov-core's algebra.

mod adaptive;
mod inputs;
mod integrators;
mod kernel;
mod matlab;
mod nominal;
mod observer;
mod resilience;
mod threads;
