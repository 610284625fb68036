//! The configuration of the closed loop ([`SwarmConfig`]) and its switches: the integrator,
//! the arithmetic of the step, what the law reads, the resilient observer and the MATLAB
//! compatibility switches.

use super::detector::DetectorConfig;
use super::leader::Leader;
use super::network::NetworkConfig;
use super::reaction::ReactionConfig;
use crate::adaptive::AdaptiveConfig;
use crate::faults::{CameraFault, Fault};
use crate::potentials::PotentialParams;
use nalgebra::Matrix2;

/// Time integration scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Explicit Euler (default; the authors' MATLAB).
    Euler,
    /// Classic fourth-order Runge–Kutta. The FOV mask is frozen over the step.
    Rk4,
}

/// The arithmetic of the step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Kernel {
    /// The C library's `exp`, `sin` and `cos` (default): every published number of this
    /// project comes from it.
    #[default]
    Exact,
    /// Branch-free polynomials for $\exp$ and $(\cos\theta, \sin\theta)$ (within 2 units in the
    /// last place of the library's), so that the fused step's edge kernel runs in vector
    /// registers; and every subnormal state entry the step writes is set to zero, so that a
    /// converged formation's decaying offsets do not slow the step down. Deterministic (the
    /// same bits on any thread count), but not the same bits as [`Kernel::Exact`]; it applies
    /// to the plain law (the fused step), and other configurations are refused.
    Fast,
}

/// How a leader reacts to the robots that see it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeaderFeedforward {
    /// The leader moves by its exogenous input only (the paper; default).
    Off,
    /// The leader also descends its in-edge potentials: u_L += −Σ_{i∈N_L⁻} ∇_{p_L} V̄_iL.
    InEdgeDescent,
    /// The authors' MATLAB: u_L += −Σ_i c_{i,L}, where c_{i,L} is tail i's running sum of
    /// −∇_{p_i}V̄ over its out-edges up to and including (i, L), kept from the last step the edge
    /// was active (docs/model.md §4).
    MatlabCumulative,
}

/// Compatibility switches reproducing the authors' MATLAB simulator; all off by default.
///
/// The far-side ½ of the barrier gradient lives in [`PotentialParams::matlab_far_side_half`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatlabCompat {
    /// The FOV mask and the spring term read the pose of the step before (P_{k−2} in step k).
    /// Euler only.
    pub lagged_mask_and_spring: bool,
    /// The all-pairs saturating spring u_c,i = −Σ_{j≠i} s_ij (1/‖s_ij‖ − r/‖s_ij‖²),
    /// s_ij = p_i − p_j, with rest length r; `None` = off.
    pub spring_rest_length_m: Option<f64>,
    /// Leader feed-forward.
    pub leader_feedforward: LeaderFeedforward,
}

impl Default for MatlabCompat {
    fn default() -> Self {
        Self {
            lagged_mask_and_spring: false,
            spring_rest_length_m: None,
            leader_feedforward: LeaderFeedforward::Off,
        }
    }
}

/// The resilient observer (paper `eq:new_dyn`, docs/model.md §6), per robot i with the measurement
/// $\hat p_i = p_i + \delta^p_i$:
///
/// $$\tilde e_i = \hat p_i - \bar p_i - \hat\delta_i, \qquad \dot{\bar p}_i = \bar u_i + (F_1 + F_2) \tilde e_i, \qquad \dot{\hat\delta}_i = -F_1 \tilde e_i.$$
///
/// The control law is evaluated on the estimates $\bar p$ (own and neighbours'). With the robot driven
/// by $\bar u_i$ (reading (b), the default) the errors obey
/// $\dot{\tilde e}_i = -F_2 \tilde e_i + \delta^u_i + \dot\delta^p_i$. H∞ gains for a model A come from
/// [`crate::hinf::design_observer`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverConfig {
    /// F1 (2×2).
    pub f1: Matrix2<f64>,
    /// F2 (2×2).
    pub f2: Matrix2<f64>,
    /// Reading (a) of the paper: the robot is driven by ū + W, W = (F1 + F2) ẽ, instead of by
    /// ū (reading (b), default). Unstable for F1 ≻ 0.
    pub drive_with_w: bool,
}

impl Default for ObserverConfig {
    /// F1 = −F2 = −2·I, reading (b).
    fn default() -> Self {
        Self {
            f1: Matrix2::identity() * -2.0,
            f2: Matrix2::identity() * 2.0,
            drive_with_w: false,
        }
    }
}

/// What the law reads of its neighbours (docs/model.md §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sensing {
    /// The law reads absolute positions: the observer's estimates $\bar p$, or the
    /// measurements $\hat p = p + \delta^p$ without an observer (the paper's model; default).
    #[default]
    Absolute,
    /// The law reads each FOV measurement $z_{ij} = R(\theta_i)^\top (p_j - p_i)$ (plus camera
    /// faults) in the tail's body frame, and nothing absolute ([`crate::body`]).
    Relative,
}

/// Everything that defines the closed loop except the initial poses.
#[derive(Debug, Clone, PartialEq)]
pub struct SwarmConfig {
    /// V̄_ij parameters.
    pub potentials: PotentialParams,
    /// Translation gain k_p of K.
    pub k_p: f64,
    /// Rotation gain k_θ of K.
    pub k_theta: f64,
    /// Step (s).
    pub dt_s: f64,
    /// Scheme.
    pub integrator: Integrator,
    /// A desired edge acts while min_k δ_k > this margin (m).
    pub edge_margin_m: f64,
    /// Leaders.
    pub leaders: Vec<Leader>,
    /// MATLAB compatibility switches.
    pub compat: MatlabCompat,
    /// Faults.
    pub faults: Vec<Fault>,
    /// What the law reads.
    pub sensing: Sensing,
    /// Faults and attacks on the FOV measurements $z_{ij}$ (they act on the law with
    /// [`Sensing::Relative`], and on the detector's residuals in both models).
    pub camera_faults: Vec<CameraFault>,
    /// Resilient observer, if any.
    pub observer: Option<ObserverConfig>,
    /// Fault and attack detector, if any ([`crate::detector`]); it observes and never acts.
    pub detector: Option<DetectorConfig>,
    /// Reactions to the detector's alarms, if any (needs a detector).
    pub reaction: Option<ReactionConfig>,
    /// The network the detector's and the reactions' messages cross; `None` is the ideal
    /// exchange (every message at once, none lost).
    pub network: Option<NetworkConfig>,
    /// Adaptive gains, if any.
    pub adaptive: Option<AdaptiveConfig>,
    /// Whether [`Swarm::step`](crate::swarm::Swarm::step) evaluates the Lyapunov monitor
    /// ([`Monitor`](crate::swarm::Monitor): V, V̇, the dissipation, the smallest side
    /// distance, ...) at the start of every step (default true). Off, the step skips that work
    /// and [`Swarm::monitor`](crate::swarm::Swarm::monitor) is not updated; the trajectory is
    /// the same bit for bit.
    pub monitor: bool,
    /// Threads of the step: 0 (default) chooses automatically (one thread below
    /// [`PARALLEL_MIN_ROBOTS`](crate::swarm::PARALLEL_MIN_ROBOTS) robots, else one per available
    /// core); 1 steps sequentially; k ≥ 2 uses a pool of k workers. Every choice gives the
    /// same trajectory bit for bit.
    pub threads: usize,
    /// The arithmetic of the step ([`Kernel`]; default exact).
    pub kernel: Kernel,
}

impl Default for SwarmConfig {
    fn default() -> Self {
        Self {
            potentials: PotentialParams::default(),
            k_p: 1.0,
            k_theta: 1.0,
            dt_s: 0.01,
            integrator: Integrator::Euler,
            edge_margin_m: 1e-6,
            leaders: Vec::new(),
            compat: MatlabCompat::default(),
            faults: Vec::new(),
            sensing: Sensing::Absolute,
            camera_faults: Vec::new(),
            observer: None,
            detector: None,
            reaction: None,
            network: None,
            adaptive: None,
            monitor: true,
            threads: 0,
            kernel: Kernel::Exact,
        }
    }
}
