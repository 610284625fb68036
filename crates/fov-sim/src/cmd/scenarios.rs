//! `fov scenarios` and `fov show NAME`.

use anyhow::Result;
use fov_sim::scenario::{BUILTINS, builtin_list, builtin_text};
use std::process::ExitCode;

/// `fov scenarios`: one line per built-in.
pub fn list() -> Result<ExitCode> {
    for (name, desc) in builtin_list() {
        println!("{name:<22} {desc}");
    }
    Ok(ExitCode::SUCCESS)
}

/// `fov show NAME`: the built-in's TOML text.
pub fn show(name: &str) -> Result<ExitCode> {
    let text = builtin_text(name).ok_or_else(|| {
        anyhow::anyhow!(
            "unknown scenario `{name}`: expected one of {}",
            BUILTINS.iter().map(|b| b.0).collect::<Vec<_>>().join(", ")
        )
    })?;
    print!("{text}");
    Ok(ExitCode::SUCCESS)
}
