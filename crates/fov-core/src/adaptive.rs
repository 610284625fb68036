//! Adaptive interaction gains (paper §IV, math.md §6.1). Implementation pending.

use crate::graph::DiGraph;
use crate::potentials::PotentialParams;
use nalgebra::{Matrix2, Vector2, Vector3};

/// How the cancellation term w_ij of k̇_ij = −∂F/∂k_ij + w_ij is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WMode {
    /// w = c/α exactly as the paper writes it; |α| below the singularity tolerance is an error.
    Paper,
    /// w = c·α/(α² + ε), then |w| ≤ w_max (default).
    Regularized,
    /// w = 0: plain gradient descent on F.
    Off,
}

/// Parameters of the adaptive law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveConfig {
    /// Cancellation mode.
    pub mode: WMode,
    /// Lower projection bound of k_ij.
    pub k_min: f64,
    /// Upper projection bound of k_ij.
    pub k_max: f64,
    /// Initial gain k_ij(0).
    pub k_initial: f64,
    /// Tikhonov weight: ε = eps_alpha·(1 + V̄_ij²).
    pub eps_alpha: f64,
    /// Clamp on |w_ij|.
    pub w_max: f64,
    /// `paper` mode: |α_ij| at or below this is reported as a singularity.
    pub alpha_singular_tol: f64,
}

impl Default for AdaptiveConfig {
    fn default() -> Self {
        Self {
            mode: WMode::Regularized,
            k_min: 0.05,
            k_max: 20.0,
            k_initial: 1.0,
            eps_alpha: 1e-6,
            w_max: 100.0,
            alpha_singular_tol: 1e-9,
        }
    }
}

/// What the adaptive law needs of one edge (i, h).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EdgeModel {
    /// Whether the edge acts.
    pub active: bool,
    /// m_ih = −k_p ∇_{p_i} V̄_ih.
    pub m: Vector2<f64>,
    /// H_ih = ∂m_ih/∂p_i = −k_p ∇²_{p_i p_i} V̄_ih (and ∂m_ih/∂p_h = −H_ih).
    pub dm_dp: Matrix2<f64>,
    /// τ_ih = ∂m_ih/∂θ_i.
    pub dm_dtheta: Vector2<f64>,
    /// q_ih = p_i − p_h.
    pub q: Vector2<f64>,
    /// V̄_ih.
    pub vbar: f64,
}

/// Builds the edge model from the tail state and head position.
pub fn edge_model(
    pp: &PotentialParams,
    k_p: f64,
    p_i: &Vector2<f64>,
    theta_i: f64,
    p_h: &Vector2<f64>,
) -> EdgeModel {
    let (g, h) = pp.evaluate(p_i, theta_i, p_h);
    EdgeModel {
        active: true,
        m: -g.grad_p() * k_p,
        dm_dp: -h.hess_pp * k_p,
        dm_dtheta: -h.hess_ptheta * k_p,
        q: p_i - p_h,
        vbar: g.value(),
    }
}

/// Scalars the monitor reports for one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AdaptiveStats {
    /// F = Σ F_ih.
    pub cost_f: f64,
    /// Reducible part F' = Σ ½‖A_ih(ū_i − m_ih)‖².
    pub cost_f_reducible: f64,
    /// Σ_e (α_e w_e − c_e).
    pub cancellation_residual: f64,
    /// Edges whose w was clamped.
    pub clamped: usize,
}

/// An evaluation the law cannot carry out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AdaptiveError {
    /// `paper` mode met α_e ≈ 0.
    Singular {
        /// Edge index.
        edge: usize,
        /// The value of α_e.
        alpha: f64,
    },
}

/// Buffers and per-edge / per-robot results of the adaptive law, sized once.
#[derive(Debug, Clone)]
pub struct AdaptiveWorkspace {
    /// ∂F/∂k_e.
    pub df_dk: Vec<f64>,
    /// ∇_{s_v}F.
    pub grad_s_f: Vec<Vector3<f64>>,
    /// F_v = Σ_h F_vh.
    pub cost_by_robot: Vec<f64>,
    /// k̇_e.
    pub k_dot: Vec<f64>,
}

impl AdaptiveWorkspace {
    /// Sizes the buffers for `graph`.
    pub fn new(graph: &DiGraph) -> Self {
        Self {
            df_dk: vec![0.0; graph.edge_count()],
            grad_s_f: vec![Vector3::zeros(); graph.robots()],
            cost_by_robot: vec![0.0; graph.robots()],
            k_dot: vec![0.0; graph.edge_count()],
        }
    }

    /// Evaluates F, its gradients and k̇ (pending).
    pub fn evaluate(
        &mut self,
        _cfg: &AdaptiveConfig,
        _graph: &DiGraph,
        _edges: &[EdgeModel],
        _k: &[f64],
        _s_dot: &[Vector3<f64>],
    ) -> Result<AdaptiveStats, AdaptiveError> {
        self.k_dot.iter_mut().for_each(|x| *x = 0.0);
        Ok(AdaptiveStats::default())
    }
}
