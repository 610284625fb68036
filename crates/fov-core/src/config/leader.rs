//! The leaders of a swarm: which robots lead ([`Leader`]) and their exogenous input
//! ([`LeaderMotion`], with the turns of a unicycle leader, [`Turn`]).

use crate::error::{ConfigError, non_negative};
use crate::geometry::heading;
use nalgebra::{Vector2, Vector3};

/// A turn of a unicycle leader: yaw rate `yaw_rate_rps` on `start_s ≤ t < end_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Turn {
    /// Start (s).
    pub start_s: f64,
    /// End (s).
    pub end_s: f64,
    /// Yaw rate (rad/s).
    pub yaw_rate_rps: f64,
}

/// The exogenous input of a leader.
#[derive(Debug, Clone, PartialEq)]
pub enum LeaderMotion {
    /// Constant world-frame velocity and yaw rate.
    Velocity {
        /// ẋ (m/s).
        vx_mps: f64,
        /// ẏ (m/s).
        vy_mps: f64,
        /// θ̇ (rad/s).
        yaw_rate_rps: f64,
    },
    /// Unicycle: ṗ = speed·h(θ), θ̇ = the yaw rate of the turn active at t (0 between turns).
    Unicycle {
        /// Forward speed (m/s).
        speed_mps: f64,
        /// Turns, in any order (they must not overlap).
        turns: Vec<Turn>,
    },
}

impl LeaderMotion {
    /// The input (ẋ, ẏ, θ̇) at time `t_s` for heading `theta_rad`.
    #[inline]
    pub fn input(&self, t_s: f64, theta_rad: f64) -> Vector3<f64> {
        self.input_at_heading(t_s, heading(theta_rad))
    }

    /// [`LeaderMotion::input`] from the unit heading $h = (\cos\theta, \sin\theta)$, for a
    /// caller that has the trigonometry already.
    #[inline]
    pub fn input_at_heading(&self, t_s: f64, h: Vector2<f64>) -> Vector3<f64> {
        match self {
            Self::Velocity {
                vx_mps,
                vy_mps,
                yaw_rate_rps,
            } => Vector3::new(*vx_mps, *vy_mps, *yaw_rate_rps),
            Self::Unicycle { speed_mps, turns } => {
                let h = h * *speed_mps;
                let w = turns
                    .iter()
                    .find(|tr| t_s >= tr.start_s && t_s < tr.end_s)
                    .map_or(0.0, |tr| tr.yaw_rate_rps);
                Vector3::new(h.x, h.y, w)
            }
        }
    }

    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        let finite = |name: &str, v: f64| crate::error::finite(name, v).map(|_| ());
        match self {
            Self::Velocity {
                vx_mps,
                vy_mps,
                yaw_rate_rps,
            } => {
                finite("vx_mps", *vx_mps)?;
                finite("vy_mps", *vy_mps)?;
                finite("yaw_rate_rps", *yaw_rate_rps)
            }
            Self::Unicycle { speed_mps, turns } => {
                finite("speed_mps", *speed_mps)?;
                for (k, tr) in turns.iter().enumerate() {
                    let f = |e: ConfigError| e.within(&format!("turns[{k}]"));
                    non_negative("start_s", tr.start_s).map_err(f)?;
                    finite("yaw_rate_rps", tr.yaw_rate_rps).map_err(f)?;
                    if tr.end_s.is_nan() || tr.end_s <= tr.start_s {
                        return Err(f(ConfigError::new(
                            "end_s",
                            "an end after start_s",
                            tr.end_s,
                        )));
                    }
                }
                Ok(())
            }
        }
    }
}

/// A leader and its exogenous motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Leader {
    /// Robot (0-based).
    pub robot: usize,
    /// Its exogenous input.
    pub motion: LeaderMotion,
}
