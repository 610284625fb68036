//! What the robots do when the detector raises an alarm ([`ReactionConfig`]).

use crate::error::{ConfigError, positive};

/// How the tail of an edge under a camera alarm replaces its FOV measurement $z_{ij}$.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CameraReaction {
    /// The broadcast form $\hat z_{ij} = R(\theta_i)^\top(\hat p_j - \hat p_i)$ from the
    /// absolute measurements (the head's, as received, advanced by its broadcast commanded
    /// velocity over the message's age).
    #[default]
    Broadcast,
    /// No reaction: the tail keeps its camera.
    Off,
}

/// How the others treat a robot under a sensor alarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SensorReaction {
    /// Nobody uses the robot's broadcasts while its alarm stands: a camera reaction that reads
    /// them ends, and none starts.
    #[default]
    Distrust,
    /// No reaction.
    Off,
}

/// The reactions to the detector's alarms (needs a detector).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReactionConfig {
    /// Camera alarms.
    pub camera: CameraReaction,
    /// Sensor alarms.
    pub sensor: SensorReaction,
    /// A reaction ends once the residuals that raised it have been quiet (no window fired) for
    /// this long (s).
    pub hold_s: f64,
}

impl Default for ReactionConfig {
    /// Camera alarms answered by the broadcast form, sensor alarms by distrust, a 3 s hold.
    fn default() -> Self {
        Self {
            camera: CameraReaction::Broadcast,
            sensor: SensorReaction::Distrust,
            hold_s: 3.0,
        }
    }
}

impl ReactionConfig {
    /// Checks the hold time.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("hold_s", self.hold_s)?;
        Ok(())
    }
}
