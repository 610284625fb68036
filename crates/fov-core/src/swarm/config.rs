//! The swarm's configuration ([`SwarmConfig`] and its parts), and what a step reports: its
//! error ([`StepError`]) and its outcome ([`StepOutcome`]).

use crate::adaptive::AdaptiveConfig;
use crate::detector::DetectorConfig;
use crate::error::{ConfigError, non_negative};
use crate::faults::{CameraFault, Fault};
use crate::geometry::heading;
use crate::potentials::PotentialParams;
use nalgebra::{Matrix2, Vector2, Vector3};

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
    /// Adaptive gains, if any.
    pub adaptive: Option<AdaptiveConfig>,
    /// Whether [`Swarm::step`](super::Swarm::step) evaluates the Lyapunov monitor
    /// ([`Monitor`](super::Monitor): V, V̇, the dissipation, the smallest side distance, ...)
    /// at the start of every step (default true). Off, the step skips that work and
    /// [`Swarm::monitor`](super::Swarm::monitor) is not updated; the trajectory is the same bit
    /// for bit.
    pub monitor: bool,
    /// Threads of the step: 0 (default) chooses automatically (one thread below
    /// [`PARALLEL_MIN_ROBOTS`](super::PARALLEL_MIN_ROBOTS) robots, else one per available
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
            adaptive: None,
            monitor: true,
            threads: 0,
            kernel: Kernel::Exact,
        }
    }
}

/// Largest magnitude a state entry may reach before a step is refused as diverged. Far beyond any
/// physical value, and far enough below `f64::MAX` that norms and squares stay finite.
pub const STATE_LIMIT: f64 = 1e15;

/// Why a step could not be taken. The state is left as it was before the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepError {
    /// The state became NaN or infinite, or exceeded [`STATE_LIMIT`].
    NonFinite {
        /// Time at the start of the failed step.
        t_s: f64,
    },
    /// The paper's w = c/α met α ≈ 0.
    AdaptiveSingular {
        /// Time.
        t_s: f64,
        /// Edge index.
        edge: usize,
        /// α at that edge.
        alpha: f64,
    },
}

impl std::fmt::Display for StepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NonFinite { t_s } => write!(
                f,
                "the state diverged (non-finite, or beyond {STATE_LIMIT:e} in magnitude) in the step starting at t = {t_s} s"
            ),
            Self::AdaptiveSingular { t_s, edge, alpha } => write!(
                f,
                "adaptive law (mode `paper`): α = {alpha:e} on edge index {edge} at t = {t_s} s; w = c/α is singular (use mode `regularized`)"
            ),
        }
    }
}

impl std::error::Error for StepError {}

/// What a step reports besides the new state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepOutcome {
    /// Time at the end of the step (s), when the losses below were observed.
    pub t_s: f64,
    /// Desired edges whose head left the tail's FOV (true positions) during this step.
    pub edges_lost: usize,
    /// The first of them (edge index), if any.
    pub first_lost_edge: Option<usize>,
    /// Gains clipped by the projection onto [k_min, k_max] in this step.
    pub gains_projected: usize,
}
