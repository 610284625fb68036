//! The closed loop split by robot: a [`World`] that integrates the true poses, applies the
//! faults and renders each robot's measurements, and one [`RobotController`] per robot that
//! computes that robot's command and the rates of its own controller state (adaptive gains
//! of its out-edges, observer) from its measurements and its neighbours' broadcasts alone.
//! Exchanging the messages below in the order of one stage, the split reproduces
//! [`Swarm::step`](crate::swarm::Swarm::step) bit for bit ([`LocalSplit`] runs it in
//! process over in-memory queues; docs/deploy.md describes the exchange).
//!
//! # One stage
//!
//! A step has one stage (Euler) or four (RK4); stage s of step k is at
//! $t = k\,\Delta t$ (+ $c_s \Delta t$). In each stage:
//!
//! 1. the world sends robot i its [`Measurement`] at the stage's state;
//! 2. with absolute sensing robot i sends its [`PositionBroadcast`] (the position its
//!    neighbours' laws read: $\bar p_i$ with the observer, else $\hat p_i$) to the robots that
//!    see it (its in-neighbours);
//! 3. robot i evaluates its out-edges (the FOV mask at the first stage, frozen for the others)
//!    and sends the world its [`Command`];
//! 4. with adaptive gains, robot i sends each out-neighbour h its [`GradientTerms`], the terms of
//!    $\nabla_{p_h} F$ that i's pairs contribute, and then, having its own
//!    $\nabla_{s_i} F$ and $\deg_i$, sends its in-neighbours its [`BetaShare`]
//!    $\beta_i / \deg_i$; with the shares of its out-neighbours it has $\dot k_e$ of its
//!    out-edges;
//! 5. robot i advances its own state (gains, $\bar p_i$, $\hat\delta_i$) to the next stage's
//!    input, or at the last stage to the step's end (the gains projected onto
//!    $[k_{min}, k_{max}]$); the world does the same with the poses once it has every command.
//!
//! # What the split does not carry
//!
//! Configurations whose law reads more than a robot and its neighbours' broadcasts are
//! refused ([`World::new`], [`RobotController::new`]): the MATLAB switches (the lagged mask,
//! the all-pairs spring, the leader feed-forward) and [`Kernel::Fast`] (whose step also zeroes
//! subnormal state entries).
//!
//! # The detector
//!
//! With a detector, each controller runs robot i's part of it ([`RobotDetector`]) at every
//! step's end: the world's [`DetectorSample`], the heads' [`DetectorPosition`]s, and at a
//! window's end the tails' [`EdgeTest`]s and the heads' [`SensorDecision`]s. The robots'
//! alarms together are the swarm's [`Detector::alarms`](crate::detector::Detector::alarms)
//! bit for bit ([`LocalSplit::alarms`]). Its messages cross the ideal network only: a
//! `[network]` model with a detector is refused. With reactions, each robot keeps its view of
//! them over its detector, and a reacting out-edge's law reads the broadcast form of the head's
//! last [`DetectorPosition`] instead of the camera ([`LocalSplit::reactions`]).

mod controller;
mod detector;
mod local;
pub mod wire;
mod world;

pub use controller::RobotController;
pub use detector::{RealtimeCounts, RealtimeOut, RobotDetector};
pub use local::{LocalSplit, Message};
pub use world::World;

use crate::config::{Kernel, LeaderFeedforward, MatlabCompat, StepError, SwarmConfig};
use crate::error::ConfigError;
use nalgebra::Vector2;

/// The stages of a step of `integrator`: 1 for Euler, 4 for RK4.
pub fn stage_count(integrator: crate::config::Integrator) -> usize {
    crate::step::robot::stage_count(integrator)
}

/// What the world sends robot i at each stage: the stage's time and what its sensors give.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// The robot (0-based).
    pub robot: usize,
    /// The step k this stage belongs to.
    pub step: u64,
    /// The stage (0 for Euler; 0–3 for RK4).
    pub stage: usize,
    /// The stage's time (s).
    pub t_s: f64,
    /// The heading $\theta_i$ (rad).
    pub theta_rad: f64,
    /// The position measurement $\hat p_i = p_i + \delta^p_i(t)$ (world frame, m). The
    /// observer reads it, or the law when there is no observer; when no robot has a sensor
    /// fault and there is no observer it is $p_i$ itself.
    pub position_m: Vector2<f64>,
    /// The disturbance $\delta^u_i(t)$ the actuators add to the commanded velocity (world
    /// frame, m/s): what odometry measures as the applied velocity minus the command. The
    /// adaptive law's $\beta_i$ reads the applied velocity without the observer, and with it
    /// under relative sensing.
    pub actuator_offset_mps: Vector2<f64>,
    /// Relative sensing with adaptive gains: the true position $p_i$ (world frame, m), the
    /// point where the Hessian blocks of the edge model are evaluated. The law's numbers depend
    /// on it only through rounding, but the same bits need the same point. Zero otherwise.
    pub origin_m: Vector2<f64>,
    /// Relative sensing: the camera's $z_{ij}$ of every out-edge (i, j) in edge order (the
    /// tail's body frame, m), `None` where the camera sees nothing (the head outside the FOV, a
    /// dropout). Empty with absolute sensing.
    pub camera_m: Vec<Option<Vector2<f64>>>,
}

/// What robot j sends the robots that see it (absolute sensing), each stage: the position
/// their laws read for j.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionBroadcast {
    /// The sender j.
    pub from: usize,
    /// Step.
    pub step: u64,
    /// Stage.
    pub stage: usize,
    /// $\bar p_j$ with the observer, else $\hat p_j$ (world frame, m).
    pub position_m: Vector2<f64>,
}

/// What robot i sends the world each stage: its commanded input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// The robot.
    pub robot: usize,
    /// Step.
    pub step: u64,
    /// Stage.
    pub stage: usize,
    /// The commanded planar velocity $\bar u_i$ (world frame, m/s); the world adds
    /// $\delta^u_i$.
    pub velocity_mps: Vector2<f64>,
    /// The commanded yaw rate $\omega_i$ (rad/s).
    pub yaw_rate_rps: f64,
    /// The observer's correction $W_i$ (m/s) when the robot is driven by it (reading (a),
    /// [`ObserverConfig::drive_with_w`](crate::swarm::ObserverConfig::drive_with_w)); the world
    /// adds it after $\delta^u_i$.
    pub observer_drive_mps: Option<Vector2<f64>>,
}

/// What tail i sends its out-neighbour h each stage with adaptive gains: the terms of
/// $\nabla_{p_h} F$ from i's pairs, in the order the law adds them (for each active pair
/// (i, l) in edge order, $-k_{ih} H_{ih}^\top \rho_{il}$, and after pair (i, h) itself
/// $H_{ih}^\top r_{ih} - g_A$; [`crate::adaptive`]). h adds them in that order, tail by tail
/// in ascending order with its own terms at its own place, and so gets $\nabla_{s_h} F$ bit for
/// bit.
#[derive(Debug, Clone, PartialEq)]
pub struct GradientTerms {
    /// The tail i.
    pub from: usize,
    /// The head h.
    pub to: usize,
    /// Step.
    pub step: u64,
    /// Stage.
    pub stage: usize,
    /// Whether the edge (i, h) acts (it then counts in $\deg_h$).
    pub active: bool,
    /// The terms ($\partial F / \partial p_h$ in the world frame, in the units of $F$ per m);
    /// empty when the edge does not act.
    pub terms: Vec<Vector2<f64>>,
}

/// What robot j sends the robots that see it each stage with adaptive gains: its share of the
/// cancellation term, $\beta_j / \deg_j$, which every edge at j adds to its $c_e$.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BetaShare {
    /// The sender j.
    pub from: usize,
    /// Step.
    pub step: u64,
    /// Stage.
    pub stage: usize,
    /// $\beta_j / \deg_j$ (0 when no active edge touches j; in the units of $F$ per s).
    pub share: f64,
}

/// What the world sends robot i at the end of every step when a detector runs: what the
/// detector's sample of that instant reads of robot i (docs/deploy.md, "The detector").
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorSample {
    /// The robot (0-based).
    pub robot: usize,
    /// The step k that ended (the sample is at its end).
    pub step: u64,
    /// The step's end $(k + 1)\,\Delta t$ (s).
    pub t_s: f64,
    /// The heading $\theta_i$ at the step's end (rad).
    pub theta_rad: f64,
    /// The absolute measurement $\hat p_i = p_i + \delta^p_i(t)$ at the step's end (world
    /// frame, m), as the detector reads it (with the sensor faults' sum added even when it is
    /// zero).
    pub position_m: Vector2<f64>,
    /// The commanded displacement of the step: the true displacement
    /// $p_i(t) - p_i(t - \Delta t)$ less what the actuator faults added,
    /// $\int\delta^u_i\,dt$ by the integrator's rule (world frame, m). A robot would have it
    /// from its commands; the world computes it as the detector does, for the same bits.
    pub displacement_m: Vector2<f64>,
    /// The camera's $z_{ij}$ of every out-edge (i, j) in edge order at the step's end (the
    /// tail's body frame, m), camera faults applied, `None` where the camera sees nothing; in
    /// both sensing models.
    pub camera_m: Vec<Option<Vector2<f64>>>,
}

/// What robot j sends the robots that see it at every step's end when a detector runs: the
/// absolute measurement their edge residuals compare with their cameras.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorPosition {
    /// The sender j.
    pub from: usize,
    /// The step whose end it is.
    pub step: u64,
    /// $\hat p_j = p_j + \delta^p_j(t)$ (world frame, m).
    pub position_m: Vector2<f64>,
    /// The commanded planar velocity of the step, its commanded displacement over the step's
    /// length (world frame, m/s): with the position, the broadcast form a reacting tail's law
    /// reads in place of its camera.
    pub velocity_mps: Vector2<f64>,
}

/// What tail i sends its out-neighbour h when a detector window closes: the test of the edge
/// (i, h) over the window, for h's sensor isolation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeTest {
    /// The tail i.
    pub from: usize,
    /// The head h.
    pub to: usize,
    /// The step at whose end the window closed.
    pub step: u64,
    /// The tail's heading $\theta_i$ at the window's end (rad): h turns the mean residual
    /// into its offset estimate's world frame with it.
    pub theta_rad: f64,
    /// Samples of the residual in the window (0 when i did not see h).
    pub samples: u32,
    /// Whether the test fired.
    pub fired: bool,
    /// The χ² statistic $S = \sum \lVert r\rVert^2/\sigma^2$ (dimensionless).
    pub statistic: f64,
    /// Its threshold (0 without samples).
    pub threshold: f64,
    /// $\sum r_{ih}$ over the window (the tail's body frame, m).
    pub residual_sum_m: Vector2<f64>,
}

/// What head h sends each robot i that sees it when a detector window closes, after its
/// sensor isolation: what i's camera isolation of the edge (i, h) reads of h.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorDecision {
    /// The head h.
    pub from: usize,
    /// The tail i.
    pub to: usize,
    /// The step at whose end the window closed.
    pub step: u64,
    /// Whether a sensor alarm stands on h after this window.
    pub sensor_alarm: bool,
    /// Whether h has a measured edge other than (i, h) whose test did not fire.
    pub quiet_other: bool,
}

/// What can go wrong in the split: a step of the law, or a message the receiver did not
/// expect.
#[derive(Debug, Clone, PartialEq)]
pub enum SplitError {
    /// The step failed ([`StepError`]).
    Step(StepError),
    /// A message out of turn, for another step or stage, or from a robot that is not a
    /// neighbour.
    Protocol {
        /// Who received it.
        receiver: String,
        /// What it expected.
        expected: String,
        /// What came.
        found: String,
    },
}

impl std::fmt::Display for SplitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Step(e) => e.fmt(f),
            Self::Protocol {
                receiver,
                expected,
                found,
            } => write!(f, "{receiver}: expected {expected}, found {found}"),
        }
    }
}

impl std::error::Error for SplitError {}

impl From<StepError> for SplitError {
    fn from(e: StepError) -> Self {
        Self::Step(e)
    }
}

/// A [`SplitError::Protocol`].
fn protocol(
    receiver: impl std::fmt::Display,
    expected: impl std::fmt::Display,
    found: impl std::fmt::Display,
) -> SplitError {
    SplitError::Protocol {
        receiver: receiver.to_string(),
        expected: expected.to_string(),
        found: found.to_string(),
    }
}

/// Refuses what the split does not carry (module docs), naming the field.
fn check_splittable(cfg: &SwarmConfig) -> Result<(), ConfigError> {
    let refuse = |field: &str, found: &str| {
        Err(ConfigError::new(
            field,
            "its default in a split run (the law of one robot reads only its measurements and its neighbours' broadcasts)",
            found,
        ))
    };
    let c = &cfg.compat;
    if c.lagged_mask_and_spring {
        return refuse("compat.lagged_mask_and_spring", "on");
    }
    if c.spring_rest_length_m.is_some() {
        return refuse("compat.spring_rest_length_m", "a rest length");
    }
    if c.leader_feedforward != LeaderFeedforward::Off {
        return refuse("compat.leader_feedforward", "a leader feed-forward");
    }
    debug_assert!(
        MatlabCompat {
            leader_feedforward: LeaderFeedforward::Off,
            ..*c
        } == MatlabCompat::default()
    );
    if cfg.reaction.is_some() && cfg.detector.is_none() {
        // As `Swarm::new` refuses it.
        return Err(ConfigError::new(
            "reaction",
            "a detector (the reactions answer its alarms)",
            "reactions without a detector",
        ));
    }
    if cfg.kernel == Kernel::Fast {
        return refuse("kernel", "\"fast\"");
    }
    if cfg.detector.is_some() && cfg.network.is_some() {
        // The split's detector runs over the ideal exchange only.
        return Err(ConfigError::new(
            "network",
            "no [network] section in a split run with a detector (its messages cross the ideal exchange)",
            "a network model",
        ));
    }
    Ok(())
}
