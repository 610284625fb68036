//! # fov-core
//!
//! Distributed control of multi-robot systems whose robots see each other only through a
//! limited, triangular field of view (FOV): the geometry of the triangle T_i, the potentials
//! Φ (side barriers) and Ψ (Gaussian quality map) with analytic derivatives, directed-graph
//! algebra (incidence, edge Laplacian, the paper's Theorem 1), the nominal and adaptive control
//! laws, faults, the resilient observer and the H∞ design of its gains.
//!
//! The reference is Mukherjee, Santilli, Gasparri, Williams, *Distributed Adaptive and
//! Resilient Control of Multi-Robot Systems with Limited Field of View Interactions*,
//! IEEE RA-L 7(2), 2022. Where the paper is wrong or silent the crate documents the choice
//! made, and keeps the paper's variant behind a switch.
//!
//! The crate does no I/O. [`swarm::Swarm::step`] allocates nothing.

pub mod adaptive;
pub mod error;
pub mod faults;
pub mod geometry;
pub mod graph;
pub mod hinf;
pub mod potentials;
pub mod swarm;

pub use error::ConfigError;
pub use geometry::Fov;
pub use graph::{DiGraph, Edge};
pub use potentials::PotentialParams;
