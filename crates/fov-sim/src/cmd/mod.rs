//! The `fov` command's subcommands, one module each (the clap definitions stay in `main.rs`).

pub mod campaign;
pub mod design;
pub mod graph;
pub mod progress;
pub mod recover;
pub mod run;
pub mod scenarios;

/// `1 run`, `6 runs`: a count with its noun in the right number.
pub fn plural(n: u64, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}
