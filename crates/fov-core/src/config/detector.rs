//! The parameters of the fault and attack detector ([`DetectorConfig`]) and their validation
//! against the step.

use crate::error::{ConfigError, positive};

/// The noise model of the detector's tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DetectorNoise {
    /// White noise of the configured σ_p and σ_c: S ~ χ²_{2c} (default).
    #[default]
    Given,
    /// Every residual estimates its own level and lag-one correlation online from the windows
    /// that did not fire, and is tested against a scaled χ² with the matching degrees of
    /// freedom (`detector/estimate.rs`).
    Estimated,
}

/// Samples a window needs at least for the noise estimate (the mean-removed statistics of a
/// shorter window say too little).
pub const ESTIMATE_MIN_WINDOW_STEPS: f64 = 10.0;

/// Parameters of the detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// Window of the χ² test T_w (s).
    pub window_s: f64,
    /// Design false-alarm rate of the whole swarm λ (per hour of simulated time).
    pub false_alarms_per_hour: f64,
    /// Standard deviation σ_p of the absolute position measurement per axis (m).
    pub sensor_sigma_m: f64,
    /// Standard deviation σ_c of the FOV measurement per body axis (m).
    pub camera_sigma_m: f64,
    /// Time constant τ of the dead-reckoning filter of the motion residual (s).
    pub motion_time_constant_s: f64,
    /// A fixed χ² threshold per test instead of the one derived from λ (must be positive).
    pub threshold: Option<f64>,
    /// The noise model: given (white, σ_p and σ_c) or estimated per residual.
    pub noise: DetectorNoise,
}

impl Default for DetectorConfig {
    /// 1 s windows, 0.01 false alarms per hour, σ_p = σ_c = 0.01 m, τ = 1 s.
    fn default() -> Self {
        Self {
            window_s: 1.0,
            false_alarms_per_hour: 0.01,
            sensor_sigma_m: 0.01,
            camera_sigma_m: 0.01,
            motion_time_constant_s: 1.0,
            threshold: None,
            noise: DetectorNoise::Given,
        }
    }
}

impl DetectorConfig {
    /// Checks every field against the step `dt_s`.
    pub fn validate(&self, dt_s: f64) -> Result<(), ConfigError> {
        positive("window_s", self.window_s)?;
        positive("false_alarms_per_hour", self.false_alarms_per_hour)?;
        positive("sensor_sigma_m", self.sensor_sigma_m)?;
        positive("camera_sigma_m", self.camera_sigma_m)?;
        positive("motion_time_constant_s", self.motion_time_constant_s)?;
        if let Some(t) = self.threshold {
            positive("threshold", t)?;
        }
        if self.window_s < dt_s {
            return Err(ConfigError::new(
                "window_s",
                format!("at least one step (dt_s = {dt_s} s)"),
                self.window_s,
            ));
        }
        if self.window_s / dt_s > 1e6 {
            return Err(ConfigError::new(
                "window_s",
                format!("at most 10^6 steps of dt_s = {dt_s} s"),
                self.window_s,
            ));
        }
        if self.noise == DetectorNoise::Estimated {
            if self.threshold.is_some() {
                return Err(ConfigError::new(
                    "threshold",
                    "no fixed threshold with noise = \"estimated\" (its thresholds follow the estimate)",
                    format!("threshold = {}", self.threshold.unwrap_or_default()),
                ));
            }
            if self.window_s / dt_s < ESTIMATE_MIN_WINDOW_STEPS - 1e-9 {
                return Err(ConfigError::new(
                    "window_s",
                    format!(
                        "at least {ESTIMATE_MIN_WINDOW_STEPS} steps of dt_s = {dt_s} s with noise = \"estimated\""
                    ),
                    self.window_s,
                ));
            }
        }
        if self.motion_time_constant_s < dt_s {
            return Err(ConfigError::new(
                "motion_time_constant_s",
                format!("at least one step (dt_s = {dt_s} s)"),
                self.motion_time_constant_s,
            ));
        }
        Ok(())
    }
}
