//! The plain data of the closed loop, below the law that reads it: the configuration of a
//! swarm ([`SwarmConfig`] and its parts), the leaders' motions, the detector's parameters, and
//! what a step reports ([`StepOutcome`], [`StepError`], [`Monitor`]), each with the checks that
//! need no graph.
//!
//! Every type here is public at the path where users meet it: [`crate::swarm`] re-exports the
//! swarm's configuration and the step's report, [`crate::detector`] re-exports
//! [`DetectorConfig`]. This module uses only the modules below it ([`crate::error`],
//! [`crate::geometry`], [`crate::faults`], [`crate::potentials`] and the adaptive gains'
//! [`AdaptiveConfig`](crate::adaptive::AdaptiveConfig)), so the law ([`crate::step`]), the
//! detector and the swarm all import their configuration from below.
//!
//! `swarm.rs` holds [`SwarmConfig`] and its switches; `leader.rs` the leaders and their
//! motions; `detector.rs` [`DetectorConfig`]; `reaction.rs` the reactions to its alarms
//! ([`ReactionConfig`]); `network.rs` the network between the robots ([`NetworkConfig`]); `report.rs` what a step reports.

mod detector;
mod leader;
mod network;
mod reaction;
mod report;
mod swarm;

pub use detector::{DetectorConfig, DetectorNoise, ESTIMATE_MIN_WINDOW_STEPS};
pub use leader::{Leader, LeaderMotion, Turn};
pub(crate) use network::first_step_at;
pub use network::{MAX_HISTORY_STEPS, NetworkConfig, RATE_TOLERANCE, STEP_TOLERANCE};
pub use reaction::{CameraReaction, ReactionConfig, SensorReaction};
pub use report::{Monitor, STATE_LIMIT, StepError, StepOutcome};
pub use swarm::{
    Integrator, Kernel, LeaderFeedforward, MatlabCompat, ObserverConfig, Sensing, SwarmConfig,
};
