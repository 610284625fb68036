//! # fov-core
//!
//! Distributed control of multi-robot systems whose robots see each other only through a
//! limited, triangular field of view (FOV): the geometry of the triangle $T_i$
//! ([`geometry`]), the potentials $\Phi$ (side barriers) and $\Psi$ (Gaussian quality map) with
//! analytic derivatives ([`potentials`]), directed-graph algebra (incidence, edge Laplacian, the
//! paper's Theorem 1; [`graph`]), the nominal and adaptive control laws ([`swarm`], [`adaptive`]),
//! faults ([`faults`]), the resilient observer and the H∞ design of its gains ([`hinf`]).
//!
//! The reference is Mukherjee, Santilli, Gasparri, Williams, *Distributed Adaptive and
//! Resilient Control of Multi-Robot Systems with Limited Field of View Interactions*,
//! IEEE RA-L 7(2), 2022. Where the paper is wrong or silent the crate documents the choice
//! made, and keeps the paper's variant behind a switch.
//!
//! The crate does no I/O. [`swarm::Swarm::step`] allocates nothing.
//!
//! # Layers
//!
//! The modules form floors, bottom first; a module imports only from the floors below its own
//! (tests excepted), so no two modules import each other:
//!
//! 1. [`error`]: the error types, and `isa` (private): which build of a hot loop this thread
//!    takes (AVX2 or generic); both import nothing of the crate.
//! 2. [`geometry`], [`faults`], [`graph`], [`hinf`]: plain math over floor 1.
//! 3. [`potentials`]: $\Phi$, $\Psi$ and their derivatives, over the triangle of [`geometry`].
//! 4. [`body`], [`formation`], [`adaptive`]: the body frame, formation generators, the
//!    adaptive gains' per-edge model and their configuration.
//! 5. `config` (private): every configuration type of the closed loop and what a step reports,
//!    as plain data with the checks that need no graph; [`swarm`] and [`detector`] re-export
//!    them where users meet them ([`swarm::SwarmConfig`], [`detector::DetectorConfig`], ...).
//! 6. [`network`]: the delivery model of the messages between the robots (send steps, loss,
//!    latency, what a receiver holds, the senders' histories), over `config` and [`faults`]'
//!    hash.
//! 7. [`step`] (the law as an ODE and its two evaluation orders: the phased f(t, x) and the
//!    fused step, the integrators; "kernel" in this crate means only the per-edge potential
//!    kernel of `step/lanes.rs`, whose arithmetic `SwarmConfig::kernel` chooses) and
//!    [`detector`] (residuals and tests, which read the loop through
//!    [`detector::ClosedLoop`]): each over floors 1–6, neither imports the other.
//! 8. [`swarm`]: the state, the public step, the monitor, and [`detector::ClosedLoop`] for
//!    [`step::Dynamics`]; it may import every floor.
//! 9. [`robot`]: the closed loop split by robot, a world that integrates the true poses and
//!    renders the measurements and one controller per robot, over the per-robot functions of
//!    [`step`]; the same numbers as [`swarm::Swarm::step`], which it does not import.
//!
//! # Formulas in these docs
//!
//! Formulas are written in LaTeX between `$...$` (inline) and `$$...$$` (display) and rendered
//! with KaTeX by `katex-header.html`, which `Cargo.toml` hands to rustdoc for docs.rs. For a local
//! build with rendered formulas, run from the workspace root:
//!
//! ```text
//! RUSTDOCFLAGS="--html-in-header $(pwd)/crates/fov-core/katex-header.html" cargo doc -p fov-core --no-deps
//! ```
//!
//! Without the header the LaTeX source is shown as is. Longer derivations stay in plain-text
//! blocks, which KaTeX leaves alone.

// Without the `sdp` feature the SDP entry points of `hinf` (solve_lmi, synthesize, design_observer, ...)
// do not exist, but the docs of the always-compiled items still name them.
#![cfg_attr(not(feature = "sdp"), allow(rustdoc::broken_intra_doc_links))]

pub mod adaptive;
pub mod body;
mod config;
pub mod detector;
pub mod error;
pub mod faults;
pub mod formation;
pub mod geometry;
pub mod graph;
pub mod hinf;
mod isa;
mod libm_lanes;
pub mod network;
pub mod potentials;
pub mod robot;
pub mod step;
pub mod swarm;

pub use error::ConfigError;
pub use geometry::Fov;
pub use graph::{DiGraph, Edge, GraphTooLarge};
pub use potentials::PotentialParams;
