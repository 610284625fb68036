//! What a step reports: its outcome ([`StepOutcome`]), why it could not be taken
//! ([`StepError`], with the divergence bound [`STATE_LIMIT`]), and the values of the Lyapunov
//! monitor at its start ([`Monitor`]).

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
    /// Formation error: the largest distance of a desired head from the centre of its tail's
    /// quality map, $\max_{(i,j)} \lVert p_i + L_d h(\theta_i) - p_j \rVert$ (true positions).
    pub max_formation_error_m: f64,
}

impl Monitor {
    /// Whether the adaptive law's cancellation Σ_e α_e w_e = Σ_e c_e held at this step, to
    /// 1e-9·(1 + Σ_e |c_e|). Always true without adaptation.
    pub fn cancellation_exact(&self) -> bool {
        self.cancellation_residual.abs() <= 1e-9 * (1.0 + self.cancellation_scale)
    }
}
