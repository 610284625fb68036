//! `fov design-observer`.

use super::Status;
use anyhow::Result;

/// Runs the H∞ design and prints its report.
pub fn command(a: &str, gamma: f64, r: f64, json: bool) -> Result<Status> {
    crate::design::command(a, gamma, r, json)?;
    Ok(0)
}
