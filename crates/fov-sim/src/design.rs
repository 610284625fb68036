//! Observer gain design for scenarios and the `fov design-observer` command.

use crate::scenario::ObserverSection;
use fov_core::ConfigError;
use nalgebra::Matrix2;

/// Gains (F1, F2) of an `[observer]` section with `gains = "hinf"`.
pub fn scenario_gains(_o: &ObserverSection) -> Result<(Matrix2<f64>, Matrix2<f64>), ConfigError> {
    Err(ConfigError::new("gains", "`fixed` (H-infinity design not built yet)", "`hinf`"))
}

/// `fov design-observer`.
pub fn command(_a: &str, _gamma: f64, _r: f64, _json: bool) -> anyhow::Result<()> {
    anyhow::bail!("design-observer: not built yet")
}
