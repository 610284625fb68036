//! The swarm: state, configuration, the closed-loop vector field and the allocation-free step.
//!
//! Kinematics (paper §II): $\dot s_i = u_i$ with $s_i = (x_i, y_i, \theta_i)$. Followers run the paper's
//! law (`eq:u_i`)
//!
//! $$u_i = -\sum_{j \in N_i^+} k_{ij} K \nabla_{s_i} \bar V_{ij}(s_i, p_j), \qquad K = \operatorname{diag}(k_p, k_p, k_\theta),$$
//!
//! over the out-neighbours $N_i^+$ whose edge currently acts (head inside the tail's FOV,
//! [`SwarmConfig::edge_margin_m`]), with $\bar V_{ij}$ from [`crate::potentials`] and $k_{ij} = 1$ unless
//! the adaptive gains of [`crate::adaptive`] (paper §IV) are on. Leaders add an exogenous velocity input.
//! Options add faults ([`crate::faults`]), the resilient observer of paper §V ([`ObserverConfig`]) and
//! the quirks of the authors' MATLAB simulator ([`MatlabCompat`]).
//!
//! The state is one flat vector `[poses (3n) | gains (|E|, adaptive only) | p̄ (2n) | δ̂ (2n)
//! (observer only)]`, so Euler and RK4 share one code path.

use crate::adaptive::{AdaptiveConfig, AdaptiveError, AdaptiveWorkspace, EdgeModel};
use crate::error::{ConfigError, non_negative, positive};
use crate::faults::{self, Fault, FaultTarget};
use crate::geometry::heading;
use crate::graph::DiGraph;
use crate::potentials::{EdgeGradient, EdgeHessian, PotentialParams};
use nalgebra::{Matrix2, Vector2, Vector3};

/// Time integration scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Explicit Euler (default; the authors' MATLAB).
    Euler,
    /// Classic fourth-order Runge–Kutta. The FOV mask is frozen over the step.
    Rk4,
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
        match self {
            Self::Velocity {
                vx_mps,
                vy_mps,
                yaw_rate_rps,
            } => Vector3::new(*vx_mps, *vy_mps, *yaw_rate_rps),
            Self::Unicycle { speed_mps, turns } => {
                let h = heading(theta_rad) * *speed_mps;
                let w = turns
                    .iter()
                    .find(|tr| t_s >= tr.start_s && t_s < tr.end_s)
                    .map_or(0.0, |tr| tr.yaw_rate_rps);
                Vector3::new(h.x, h.y, w)
            }
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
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
    /// Resilient observer, if any.
    pub observer: Option<ObserverConfig>,
    /// Adaptive gains, if any.
    pub adaptive: Option<AdaptiveConfig>,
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
            observer: None,
            adaptive: None,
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

impl Monitor {
    /// Whether the adaptive law's cancellation Σ_e α_e w_e = Σ_e c_e held at this step, to
    /// 1e-9·(1 + Σ_e |c_e|). Always true without adaptation.
    pub fn cancellation_exact(&self) -> bool {
        self.cancellation_residual.abs() <= 1e-9 * (1.0 + self.cancellation_scale)
    }
}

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

/// Values of the Lyapunov monitor at the start of the last step (analytic, not differenced).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Monitor {
    /// Time (s).
    pub t_s: f64,
    /// V = Σ_e k_e V̄_e (+ F with adaptation), over the edges acting.
    pub v: f64,
    /// V̇ = ∇_s V·ṡ (+ ∇_k V·k̇).
    pub v_dot: f64,
    /// Power injected by the leaders' exogenous inputs, Σ_L ∇_{s_L} V̂·u_L with V̂ = Σ_e k_e V̄_e.
    ///
    /// With adaptation, the F part ∇_{s_L}F·ṡ_L is the leader's β_L, which the cancellation term
    /// w compensates; it is therefore not counted as injected.
    pub p_ext: f64,
    /// ξᵀ sym(L̄) ξ with ξ_e = k_e ∇_{s_tail} V̄_e.
    pub dissipation: f64,
    /// F (adaptive only).
    pub cost_f: f64,
    /// Reducible part of F.
    pub cost_f_reducible: f64,
    /// Σ_e (α_e w_e − c_e).
    pub cancellation_residual: f64,
    /// Edges whose w was clamped.
    pub w_clamped: usize,
    /// Σ_e |c_e|: the scale against which the cancellation residual is judged.
    pub cancellation_scale: f64,
    /// ‖∇_k F‖² over the edges acting (adaptive only).
    pub grad_k_f_sq: f64,
    /// Smallest side distance over desired edges (true positions).
    pub min_side_distance_m: f64,
    /// max_i ‖ẽ_i‖.
    pub max_e_tilde_m: f64,
    /// max_i ‖p_i − p̄_i‖.
    pub max_estimate_error_m: f64,
}

/// Buffers of the vector field, sized once.
#[derive(Debug, Clone)]
struct Workspace {
    grad: Vec<EdgeGradient>,
    hess: Vec<EdgeHessian>,
    acting: Vec<bool>,
    models: Vec<EdgeModel>,
    /// (B ξ)_v in xy, (B₊ ξ)_v in θ.
    node_b: Vec<Vector3<f64>>,
    /// (B₊ ξ)_v.
    node_bp: Vec<Vector3<f64>>,
    /// Rate of the positions the law reads (and θ̇).
    s_dot: Vec<Vector3<f64>>,
    /// Exogenous leader input per robot (zero for followers).
    u_ext: Vec<Vector3<f64>>,
    /// MATLAB feed-forward values c_e, kept across steps.
    ff_c: Vec<Vector2<f64>>,
    adaptive: AdaptiveWorkspace,
    stages: [Vec<f64>; 4],
}

/// Index layout of the flat state vector.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
    gains: Option<usize>,
    observer: Option<usize>,
    len: usize,
}

impl Layout {
    fn new(n: usize, m: usize, adaptive: bool, observer: bool) -> Self {
        let mut len = 3 * n;
        let gains = adaptive.then(|| {
            let o = len;
            len += m;
            o
        });
        let observer = observer.then(|| {
            let o = len;
            len += 4 * n;
            o
        });
        Self {
            n,
            gains,
            observer,
            len,
        }
    }
    #[inline]
    fn pos(&self, x: &[f64], i: usize) -> Vector2<f64> {
        Vector2::new(x[3 * i], x[3 * i + 1])
    }
    #[inline]
    fn theta(&self, x: &[f64], i: usize) -> f64 {
        x[3 * i + 2]
    }
    #[inline]
    fn p_bar(&self, x: &[f64], i: usize) -> Option<Vector2<f64>> {
        self.observer
            .map(|o| Vector2::new(x[o + 2 * i], x[o + 2 * i + 1]))
    }
    #[inline]
    fn delta_hat(&self, x: &[f64], i: usize) -> Option<Vector2<f64>> {
        self.observer.map(|o| {
            let d = o + 2 * self.n;
            Vector2::new(x[d + 2 * i], x[d + 2 * i + 1])
        })
    }
}

/// The swarm: configuration, graph, state and workspace.
///
/// A follower that keeps a neighbour in view: robot 1 (0-based 0) at the origin, heading along x, sees
/// robot 2 at (3, 1) m, inside its default triangle (R = 10 m, α = 45°). Robot 2 has no out-neighbour
/// and no input, so only robot 1 moves, descending the edge potential $\bar V_{12}$.
///
/// ```
/// use fov_core::DiGraph;
/// use fov_core::swarm::{Swarm, SwarmConfig};
/// use nalgebra::Vector3;
///
/// let graph = DiGraph::parse(2, "1-2").unwrap();
/// let poses = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(3.0, 1.0, 0.0)];
/// let config = SwarmConfig { dt_s: 0.01, ..SwarmConfig::default() };
/// let mut swarm = Swarm::new(config, graph, &poses).unwrap();
/// let v_start = swarm.evaluate_monitor().unwrap().v;
///
/// for _ in 0..100 {
///     let outcome = swarm.step().unwrap();
///     assert_eq!(outcome.edges_lost, 0);
/// }
/// assert_eq!(swarm.steps(), 100);
/// assert!((swarm.t_s() - 1.0).abs() < 1e-12); // t = k·dt
/// assert!(swarm.acting()[0] && swarm.inside()[0]); // the edge is kept
/// assert!(swarm.evaluate_monitor().unwrap().v < v_start); // V̄₁₂ went down
/// assert_eq!(swarm.pose(1), poses[1]); // the seen robot did not move
/// assert_ne!(swarm.pose(0), poses[0]); // the one that sees it did
/// ```
#[derive(Debug, Clone)]
pub struct Swarm {
    cfg: SwarmConfig,
    graph: DiGraph,
    layout: Layout,
    leader_of: Vec<Option<usize>>,
    has_sensor_faults: bool,
    x: Vec<f64>,
    /// Stage input of RK4, and the next state before it is committed.
    tmp: Vec<f64>,
    prev_pose: Vec<f64>,
    mask: Vec<bool>,
    inside_true: Vec<bool>,
    step_index: u64,
    monitor: Monitor,
    /// F_i at the state the monitor describes.
    cost_at_monitor: Vec<f64>,
    ws: Workspace,
}

impl Swarm {
    /// Builds the swarm from `config`, the desired graph and the initial poses (x, y, θ).
    ///
    /// Validates every parameter; errors name the field.
    pub fn new(
        config: SwarmConfig,
        graph: DiGraph,
        initial_poses: &[Vector3<f64>],
    ) -> Result<Self, ConfigError> {
        let n = graph.robots();
        let m = graph.edge_count();
        if initial_poses.len() != n {
            return Err(ConfigError::new(
                "robots",
                format!("{n} initial poses (one per robot of the graph)"),
                initial_poses.len(),
            ));
        }
        for (i, p) in initial_poses.iter().enumerate() {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(ConfigError::new(
                    format!("robots[{i}].pose"),
                    "finite x, y, θ",
                    format!("{:?}", p.as_slice()),
                ));
            }
        }
        config
            .potentials
            .validate()
            .map_err(|e| e.within("potentials"))?;
        positive("k_p", config.k_p)?;
        positive("k_theta", config.k_theta)?;
        positive("dt_s", config.dt_s)?;
        non_negative("edge_margin_m", config.edge_margin_m)?;
        let mut leader_of = vec![None; n];
        for (k, l) in config.leaders.iter().enumerate() {
            if l.robot >= n {
                return Err(ConfigError::new(
                    format!("leaders[{k}].robot"),
                    format!("a robot number between 1 and {n}"),
                    l.robot + 1,
                ));
            }
            if leader_of[l.robot].is_some() {
                return Err(ConfigError::new(
                    format!("leaders[{k}].robot"),
                    "each robot listed as leader at most once",
                    l.robot + 1,
                ));
            }
            l.motion
                .validate()
                .map_err(|e| e.within(&format!("leaders[{k}]")))?;
            leader_of[l.robot] = Some(k);
        }
        for (k, f) in config.faults.iter().enumerate() {
            f.validate(n)
                .map_err(|e| e.within(&format!("faults[{k}]")))?;
        }
        if let Some(r) = config.compat.spring_rest_length_m {
            positive("compat.spring_rest_length_m", r)?;
        }
        if config.compat.lagged_mask_and_spring && config.integrator != Integrator::Euler {
            return Err(ConfigError::new(
                "integrator",
                "`euler` when compat.lagged_mask_and_spring is on (the MATLAB lag is defined per Euler step)",
                "rk4",
            ));
        }
        if let Some(obs) = &config.observer
            && !(obs.f1.iter().chain(obs.f2.iter()).all(|v| v.is_finite()))
        {
            return Err(ConfigError::new(
                "observer",
                "finite gains F1, F2",
                "a non-finite entry",
            ));
        }
        if let Some(a) = &config.adaptive {
            let f = |e: ConfigError| e.within("adaptive");
            positive("k_min", a.k_min).map_err(f)?;
            positive("k_max", a.k_max).map_err(f)?;
            if a.k_max < a.k_min {
                return Err(f(ConfigError::new(
                    "k_max",
                    format!("k_max >= k_min = {}", a.k_min),
                    a.k_max,
                )));
            }
            if !(a.k_initial >= a.k_min && a.k_initial <= a.k_max) {
                return Err(f(ConfigError::new(
                    "k_initial",
                    format!("a value in [k_min, k_max] = [{}, {}]", a.k_min, a.k_max),
                    a.k_initial,
                )));
            }
            positive("eps_alpha", a.eps_alpha).map_err(f)?;
            positive("w_max", a.w_max).map_err(f)?;
            non_negative("alpha_singular_tol", a.alpha_singular_tol).map_err(f)?;
        }

        let layout = Layout::new(n, m, config.adaptive.is_some(), config.observer.is_some());
        let mut x = vec![0.0; layout.len];
        for (i, p) in initial_poses.iter().enumerate() {
            x[3 * i..3 * i + 3].copy_from_slice(p.as_slice());
        }
        if let (Some(o), Some(a)) = (layout.gains, &config.adaptive) {
            x[o..o + m].iter_mut().for_each(|k| *k = a.k_initial);
        }
        let has_sensor_faults = config
            .faults
            .iter()
            .any(|f| f.target == FaultTarget::Sensor);
        if let Some(o) = layout.observer {
            // p̄(0) = p̂(0), δ̂(0) = 0.
            for i in 0..n {
                let ph =
                    layout.pos(&x, i) + faults::total(&config.faults, FaultTarget::Sensor, i, 0.0);
                x[o + 2 * i] = ph.x;
                x[o + 2 * i + 1] = ph.y;
            }
        }
        let ws = Workspace {
            grad: vec![EdgeGradient::default(); m],
            hess: vec![EdgeHessian::default(); m],
            acting: vec![false; m],
            models: vec![EdgeModel::default(); m],
            node_b: vec![Vector3::zeros(); n],
            node_bp: vec![Vector3::zeros(); n],
            s_dot: vec![Vector3::zeros(); n],
            u_ext: vec![Vector3::zeros(); n],
            ff_c: vec![Vector2::zeros(); m],
            adaptive: AdaptiveWorkspace::new(&graph),
            stages: [
                vec![0.0; layout.len],
                vec![0.0; layout.len],
                vec![0.0; layout.len],
                vec![0.0; layout.len],
            ],
        };
        let prev_pose = x[..3 * n].to_vec();
        let mut swarm = Self {
            cfg: config,
            graph,
            layout,
            leader_of,
            has_sensor_faults,
            tmp: vec![0.0; layout.len],
            x,
            prev_pose,
            mask: vec![false; m],
            inside_true: vec![false; m],
            step_index: 0,
            monitor: Monitor::default(),
            cost_at_monitor: vec![0.0; n],
            ws,
        };
        swarm.update_masks();
        for e in 0..m {
            swarm.inside_true[e] = swarm.inside_by_truth(e);
        }
        Ok(swarm)
    }

    /// The configuration.
    pub fn config(&self) -> &SwarmConfig {
        &self.cfg
    }
    /// The desired graph.
    pub fn graph(&self) -> &DiGraph {
        &self.graph
    }
    /// Current time t = k·dt.
    pub fn t_s(&self) -> f64 {
        self.step_index as f64 * self.cfg.dt_s
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step_index
    }
    /// True pose (x, y, θ) of robot i.
    pub fn pose(&self, i: usize) -> Vector3<f64> {
        Vector3::new(self.x[3 * i], self.x[3 * i + 1], self.x[3 * i + 2])
    }
    /// Measured position p̂_i = p_i + δ^p_i(t).
    pub fn measured(&self, i: usize) -> Vector2<f64> {
        self.layout.pos(&self.x, i)
            + faults::total(&self.cfg.faults, FaultTarget::Sensor, i, self.t_s())
    }
    /// Estimated position p̄_i (the measurement when there is no observer).
    pub fn estimate(&self, i: usize) -> Vector2<f64> {
        self.layout
            .p_bar(&self.x, i)
            .unwrap_or_else(|| self.measured(i))
    }
    /// Estimated sensor fault δ̂_i (zero without observer).
    pub fn fault_estimate(&self, i: usize) -> Vector2<f64> {
        self.layout
            .delta_hat(&self.x, i)
            .unwrap_or_else(Vector2::zeros)
    }
    /// Observer residual ẽ_i = p̂_i − p̄_i − δ̂_i (zero without observer).
    pub fn e_tilde(&self, i: usize) -> Vector2<f64> {
        if self.layout.observer.is_some() {
            self.measured(i) - self.estimate(i) - self.fault_estimate(i)
        } else {
            Vector2::zeros()
        }
    }
    /// Gains k_e (all 1 without adaptation).
    pub fn gain(&self, e: usize) -> f64 {
        self.layout.gains.map_or(1.0, |o| self.x[o + e])
    }
    /// Whether desired edge e acts in the current step (the law's own view).
    pub fn acting(&self) -> &[bool] {
        &self.mask
    }
    /// Whether desired edge e is inside its FOV by true positions.
    pub fn inside(&self) -> &[bool] {
        &self.inside_true
    }
    /// Per-robot model-fit costs F_i of the last evaluation (zeros without adaptation).
    pub fn cost_by_robot(&self) -> &[f64] {
        &self.cost_at_monitor
    }
    /// The Lyapunov monitor at the start of the last step (or of the next step, after
    /// [`Swarm::evaluate_monitor`]).
    pub fn monitor(&self) -> &Monitor {
        &self.monitor
    }

    /// Whether desired edge `e` is inside its FOV by true positions.
    fn inside_by_truth(&self, e: usize) -> bool {
        let edge = self.graph.edges()[e];
        self.cfg.potentials.fov.contains(
            &self.layout.pos(&self.x, edge.tail),
            self.layout.theta(&self.x, edge.tail),
            &self.layout.pos(&self.x, edge.head),
            self.cfg.edge_margin_m,
        )
    }

    /// Recomputes the law's FOV mask E = G_fov ⊙ G_desired for the current step.
    fn update_masks(&mut self) {
        let fov = self.cfg.potentials.fov;
        let t = self.t_s();
        for (e, edge) in self.graph.edges().iter().enumerate() {
            self.mask[e] = if self.cfg.compat.lagged_mask_and_spring {
                let p = &self.prev_pose;
                fov.contains(
                    &Vector2::new(p[3 * edge.tail], p[3 * edge.tail + 1]),
                    p[3 * edge.tail + 2],
                    &Vector2::new(p[3 * edge.head], p[3 * edge.head + 1]),
                    self.cfg.edge_margin_m,
                )
            } else {
                let lp = |i| {
                    law_pos(
                        &self.layout,
                        &self.cfg,
                        self.has_sensor_faults,
                        &self.x,
                        t,
                        i,
                    )
                };
                fov.contains(
                    &lp(edge.tail),
                    self.layout.theta(&self.x, edge.tail),
                    &lp(edge.head),
                    self.cfg.edge_margin_m,
                )
            };
        }
    }

    /// Evaluates the vector field f(t, x) into `out`; with `monitor`, also the monitor values.
    fn rhs(&mut self, t_s: f64, stage: usize, monitor: bool) -> Result<(), StepError> {
        // The stage input lives in ws.tmp (stage > 0) or self.x (stage 0).
        let x: &[f64] = if stage == 0 { &self.x } else { &self.tmp };
        let lay = self.layout;
        let n = lay.n;
        let cfg = &self.cfg;
        let pp = &cfg.potentials;
        let ws = &mut self.ws;
        let adaptive = cfg.adaptive.is_some();

        ws.node_b.iter_mut().for_each(|v| *v = Vector3::zeros());
        ws.node_bp.iter_mut().for_each(|v| *v = Vector3::zeros());

        // Edge terms and ξ_e = k_e ∇_{s_tail} V̄_e.
        let mut v_hat = 0.0;
        for (e, edge) in self.graph.edges().iter().enumerate() {
            let (i, j) = (edge.tail, edge.head);
            let p_i = law_pos(&lay, cfg, self.has_sensor_faults, x, t_s, i);
            let p_j = law_pos(&lay, cfg, self.has_sensor_faults, x, t_s, j);
            let th = lay.theta(x, i);
            ws.acting[e] = false;
            ws.models[e].active = false;
            if !self.mask[e] {
                continue;
            }
            let (g, h) = if adaptive {
                pp.evaluate(&p_i, th, &p_j)
            } else {
                (pp.gradient(&p_i, th, &p_j), ws.hess[e])
            };
            // Inside a stage the head may cross a side: that edge then stops acting.
            if g.min_delta_m() <= 0.0 {
                continue;
            }
            ws.acting[e] = true;
            ws.grad[e] = g;
            ws.hess[e] = h;
            let k = lay.gains.map_or(1.0, |o| x[o + e]);
            let gp = g.grad_p();
            let xi = Vector3::new(gp.x, gp.y, g.dtheta()) * k;
            v_hat += k * g.value();
            ws.node_bp[i] += xi;
            ws.node_b[i] += xi;
            ws.node_b[j] -= Vector3::new(xi.x, xi.y, 0.0);
            if adaptive {
                ws.models[e] = EdgeModel {
                    active: true,
                    m: -gp * cfg.k_p,
                    dm_dp: -h.hess_pp * cfg.k_p,
                    dm_dtheta: -h.hess_ptheta * cfg.k_p,
                    q: p_i - p_j,
                    vbar: g.value(),
                };
            }
        }

        // MATLAB feed-forward: running sums c_e of −∇_{p_i}V̄ over each tail's out-edges.
        if cfg.compat.leader_feedforward == LeaderFeedforward::MatlabCumulative {
            let mut tail = usize::MAX;
            let mut running = Vector2::zeros();
            for (e, edge) in self.graph.edges().iter().enumerate() {
                if edge.tail != tail {
                    tail = edge.tail;
                    running = Vector2::zeros();
                }
                if ws.acting[e] {
                    running -= ws.grad[e].grad_p();
                    ws.ff_c[e] = running;
                }
            }
        }

        // Commanded input of every robot: ū_i (translation), ω_i.
        let out = &mut ws.stages[stage];
        for i in 0..n {
            let bp = ws.node_bp[i];
            let mut u = Vector3::new(-cfg.k_p * bp.x, -cfg.k_p * bp.y, -cfg.k_theta * bp.z);
            let mut u_ext = Vector3::zeros();
            if let Some(l) = self.leader_of[i] {
                u_ext = cfg.leaders[l].motion.input(t_s, lay.theta(x, i));
                u += u_ext;
                match cfg.compat.leader_feedforward {
                    LeaderFeedforward::Off => {}
                    LeaderFeedforward::InEdgeDescent => {
                        for (e, edge) in self.graph.edges().iter().enumerate() {
                            if edge.head == i && ws.acting[e] {
                                let gp = ws.grad[e].grad_p();
                                u.x += gp.x;
                                u.y += gp.y;
                            }
                        }
                    }
                    LeaderFeedforward::MatlabCumulative => {
                        for (e, edge) in self.graph.edges().iter().enumerate() {
                            if edge.head == i {
                                u.x -= ws.ff_c[e].x;
                                u.y -= ws.ff_c[e].y;
                            }
                        }
                    }
                }
            }
            ws.u_ext[i] = u_ext;
            if let Some(r) = cfg.compat.spring_rest_length_m {
                let pi = spring_pos(&lay, cfg, &self.prev_pose, x, i);
                for j in 0..n {
                    if j != i {
                        let s = pi - spring_pos(&lay, cfg, &self.prev_pose, x, j);
                        let d = s.norm();
                        let f = s * (1.0 / d - r / (d * d));
                        u.x -= f.x;
                        u.y -= f.y;
                    }
                }
            }
            // Applied velocity: commanded + actuator fault (+ W under reading (a)).
            let mut p_dot =
                Vector2::new(u.x, u.y) + faults::total(&cfg.faults, FaultTarget::Actuator, i, t_s);
            let mut law_rate = p_dot;
            if let (Some(obs), Some(o)) = (&cfg.observer, lay.observer) {
                let p = lay.pos(x, i);
                let p_hat = p + faults::total(&cfg.faults, FaultTarget::Sensor, i, t_s);
                let p_bar = Vector2::new(x[o + 2 * i], x[o + 2 * i + 1]);
                let d = o + 2 * n;
                let d_hat = Vector2::new(x[d + 2 * i], x[d + 2 * i + 1]);
                let e_tilde = p_hat - p_bar - d_hat;
                let w = (obs.f1 + obs.f2) * e_tilde;
                if obs.drive_with_w {
                    p_dot += w;
                }
                let p_bar_dot = Vector2::new(u.x, u.y) + w;
                let d_hat_dot = -(obs.f1 * e_tilde);
                out[o + 2 * i] = p_bar_dot.x;
                out[o + 2 * i + 1] = p_bar_dot.y;
                out[d + 2 * i] = d_hat_dot.x;
                out[d + 2 * i + 1] = d_hat_dot.y;
                law_rate = p_bar_dot;
            }
            out[3 * i] = p_dot.x;
            out[3 * i + 1] = p_dot.y;
            out[3 * i + 2] = u.z;
            ws.s_dot[i] = Vector3::new(law_rate.x, law_rate.y, u.z);
        }

        // Adaptive gains.
        let mut stats = None;
        if let (Some(acfg), Some(o)) = (&cfg.adaptive, lay.gains) {
            let m = self.graph.edge_count();
            let st = ws
                .adaptive
                .evaluate(acfg, &self.graph, &ws.models, &x[o..o + m], &ws.s_dot)
                .map_err(|err| match err {
                    AdaptiveError::Singular { edge, alpha } => {
                        StepError::AdaptiveSingular { t_s, edge, alpha }
                    }
                })?;
            for e in 0..m {
                out[o + e] = if ws.acting[e] {
                    ws.adaptive.k_dot[e]
                } else {
                    0.0
                };
            }
            stats = Some(st);
        }

        if monitor {
            // V̇ = Σ_v ṡ_v·∇_{s_v}V̂ + Σ_e V̄_e k̇_e (+ F terms); ∇_{s_v}V̂ = ((Bξ)_v^{xy}, (B₊ξ)_v^θ).
            let mut v_dot = 0.0;
            let mut p_ext = 0.0;
            let mut diss = 0.0;
            for v in 0..n {
                let mut grad = ws.node_b[v];
                if adaptive {
                    grad += ws.adaptive.grad_s_f[v];
                }
                v_dot += grad.dot(&ws.s_dot[v]);
                // Only the potential part: the F part of a leader's motion enters β_L, which the
                // adaptive law's w cancels.
                p_ext += ws.node_b[v].dot(&ws.u_ext[v]);
                let b = ws.node_b[v];
                let bp = ws.node_bp[v];
                diss += b.x * bp.x + b.y * bp.y + bp.z * bp.z;
            }
            let mut v_total = v_hat;
            if let (Some(st), Some(o)) = (stats, lay.gains) {
                let mut gk2 = 0.0;
                for (e, &acting) in ws.acting.iter().enumerate() {
                    if acting {
                        let kd = out[o + e];
                        v_dot += (ws.grad[e].value() + ws.adaptive.df_dk[e]) * kd;
                        gk2 += ws.adaptive.df_dk[e] * ws.adaptive.df_dk[e];
                    }
                }
                self.monitor.grad_k_f_sq = gk2;
                self.monitor.cancellation_scale = ws
                    .acting
                    .iter()
                    .zip(&ws.adaptive.c)
                    .filter(|(a, _)| **a)
                    .map(|(_, c)| c.abs())
                    .sum();
                v_total += st.cost_f;
                self.monitor.cost_f = st.cost_f;
                self.monitor.cost_f_reducible = st.cost_f_reducible;
                self.monitor.cancellation_residual = st.cancellation_residual;
                self.monitor.w_clamped = st.clamped;
            }
            self.cost_at_monitor
                .copy_from_slice(&ws.adaptive.cost_by_robot);
            self.monitor.t_s = t_s;
            self.monitor.v = v_total;
            self.monitor.v_dot = v_dot;
            self.monitor.p_ext = p_ext;
            self.monitor.dissipation = diss;
        }
        Ok(())
    }

    /// Evaluates the monitor at the current state without stepping.
    pub fn evaluate_monitor(&mut self) -> Result<&Monitor, StepError> {
        self.update_masks();
        let t = self.t_s();
        self.rhs(t, 0, true)?;
        self.fill_state_monitor();
        Ok(&self.monitor)
    }

    fn fill_state_monitor(&mut self) {
        let fov = &self.cfg.potentials.fov;
        let mut min_d = f64::INFINITY;
        for edge in self.graph.edges() {
            let d = fov.side_distances(
                &self.layout.pos(&self.x, edge.tail),
                self.layout.theta(&self.x, edge.tail),
                &self.layout.pos(&self.x, edge.head),
            );
            min_d = min_d.min(d[0]).min(d[1]).min(d[2]);
        }
        self.monitor.min_side_distance_m = min_d;
        let (mut et, mut ee) = (0.0f64, 0.0f64);
        if self.layout.observer.is_some() {
            for i in 0..self.layout.n {
                et = et.max(self.e_tilde(i).norm());
                ee = ee.max((self.layout.pos(&self.x, i) - self.estimate(i)).norm());
            }
        }
        self.monitor.max_e_tilde_m = et;
        self.monitor.max_estimate_error_m = ee;
    }

    /// Advances the state by one step dt. Allocates nothing.
    ///
    /// On error the state is unchanged. Edge losses (true positions) are reported in the
    /// outcome; a lost edge stops acting as soon as the law's own FOV test fails.
    pub fn step(&mut self) -> Result<StepOutcome, StepError> {
        let t = self.t_s();
        let dt = self.cfg.dt_s;
        self.update_masks();
        self.rhs(t, 0, true)?;
        self.fill_state_monitor();
        let len = self.layout.len;
        match self.cfg.integrator {
            Integrator::Euler => {
                let k1 = &self.ws.stages[0];
                for (y, (x, d)) in self.tmp.iter_mut().zip(self.x.iter().zip(k1)) {
                    *y = x + dt * d;
                }
            }
            Integrator::Rk4 => {
                for (stage, c) in [(1usize, 0.5), (2, 0.5), (3, 1.0)] {
                    for q in 0..len {
                        self.tmp[q] = self.x[q] + c * dt * self.ws.stages[stage - 1][q];
                    }
                    self.rhs(t + c * dt, stage, false)?;
                }
                let s = &self.ws.stages;
                for q in 0..len {
                    self.tmp[q] =
                        self.x[q] + dt / 6.0 * (s[0][q] + 2.0 * s[1][q] + 2.0 * s[2][q] + s[3][q]);
                }
            }
        }
        if !self.tmp.iter().all(|v| v.abs() < STATE_LIMIT) {
            return Err(StepError::NonFinite { t_s: t });
        }
        let mut outcome = StepOutcome::default();
        if let (Some(a), Some(o)) = (&self.cfg.adaptive, self.layout.gains) {
            for k in &mut self.tmp[o..o + self.graph.edge_count()] {
                let c = k.clamp(a.k_min, a.k_max);
                if c != *k {
                    outcome.gains_projected += 1;
                    *k = c;
                }
            }
        }
        // Commit: the lagged pose is the pose at the start of this step.
        self.prev_pose.copy_from_slice(&self.x[..3 * self.layout.n]);
        std::mem::swap(&mut self.x, &mut self.tmp);
        self.step_index += 1;
        outcome.t_s = self.t_s();
        for e in 0..self.graph.edge_count() {
            let now = self.inside_by_truth(e);
            if self.inside_true[e] && !now {
                outcome.edges_lost += 1;
                outcome.first_lost_edge.get_or_insert(e);
            }
            self.inside_true[e] = now;
        }
        Ok(outcome)
    }

    /// The adaptive law's per-edge and per-robot values at the last evaluation (α, c, w, β, ...).
    pub fn adaptive_state(&self) -> &AdaptiveWorkspace {
        &self.ws.adaptive
    }

    /// Replaces the exogenous motion of leader `leader_robot` (0-based) from the next step on,
    /// e.g. to drive it interactively. Refuses a robot that is not a leader and an invalid
    /// motion; the swarm is unchanged then.
    pub fn set_leader_motion(
        &mut self,
        leader_robot: usize,
        motion: LeaderMotion,
    ) -> Result<(), ConfigError> {
        let n = self.graph.robots();
        let Some(k) = self.leader_of.get(leader_robot).copied().flatten() else {
            let leaders: Vec<String> = self
                .cfg
                .leaders
                .iter()
                .map(|l| (l.robot + 1).to_string())
                .collect();
            return Err(ConfigError::new(
                "robot",
                format!(
                    "a leader's robot number (leaders: {}; robots 1 to {n})",
                    if leaders.is_empty() {
                        "none".to_string()
                    } else {
                        leaders.join(", ")
                    }
                ),
                leader_robot + 1,
            ));
        };
        motion.validate()?;
        self.cfg.leaders[k].motion = motion;
        Ok(())
    }

    /// Replaces every fault from the next step on (e.g. an attack chosen online). Each fault is
    /// validated as in [`Swarm::new`]; on error the swarm is unchanged.
    pub fn set_faults(&mut self, faults: Vec<Fault>) -> Result<(), ConfigError> {
        let n = self.graph.robots();
        for (k, f) in faults.iter().enumerate() {
            f.validate(n)
                .map_err(|e| e.within(&format!("faults[{k}]")))?;
        }
        self.has_sensor_faults = faults.iter().any(|f| f.target == FaultTarget::Sensor);
        self.cfg.faults = faults;
        Ok(())
    }
}

#[inline]
fn law_pos(
    lay: &Layout,
    cfg: &SwarmConfig,
    has_sensor_faults: bool,
    x: &[f64],
    t_s: f64,
    i: usize,
) -> Vector2<f64> {
    if let Some(p) = lay.p_bar(x, i) {
        return p;
    }
    let p = lay.pos(x, i);
    if has_sensor_faults {
        p + faults::total(&cfg.faults, FaultTarget::Sensor, i, t_s)
    } else {
        p
    }
}

#[inline]
fn spring_pos(lay: &Layout, cfg: &SwarmConfig, prev: &[f64], x: &[f64], i: usize) -> Vector2<f64> {
    if cfg.compat.lagged_mask_and_spring {
        Vector2::new(prev[3 * i], prev[3 * i + 1])
    } else {
        lay.pos(x, i)
    }
}
