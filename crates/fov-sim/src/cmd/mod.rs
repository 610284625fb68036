//! The subcommands' implementations (the clap definitions stay in `main.rs`).

pub mod campaign;
