//! The `fov` command's subcommands, one module each.

pub mod design;
pub mod graph;
pub mod run;
pub mod scenarios;
