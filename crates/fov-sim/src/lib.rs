//! # fov-sim
//!
//! Scenarios in TOML, faults, the integrator loop, run summaries and the `fov` command
//! ([`cli::run`]), on top of [`fov_core`].

pub mod agents;
pub mod campaign;
pub mod cli;
#[cfg(feature = "deploy")]
pub mod deploy;
pub mod design;
pub mod detect;
pub mod env;
pub mod input;
pub mod interrupt;
pub mod log;
pub mod memory;
pub mod output;
pub mod recover;
pub mod run;
pub mod scenario;
pub mod words;

pub use run::{RunOptions, RunResult, Summary, run};
pub use scenario::{Scenario, ScenarioError};
