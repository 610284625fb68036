//! `fov design-observer`.

use anyhow::Result;
use std::process::ExitCode;

/// Runs the H∞ design and prints its report.
pub fn command(a: &str, gamma: f64, r: f64, json: bool) -> Result<ExitCode> {
    fov_sim::design::command(a, gamma, r, json)?;
    Ok(ExitCode::SUCCESS)
}
