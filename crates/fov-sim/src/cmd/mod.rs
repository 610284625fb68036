//! The `fov` command's subcommands, one module each (the clap definitions stay in `main.rs`).

pub mod campaign;
pub mod design;
pub mod graph;
pub mod progress;
pub mod run;
pub mod scenarios;
