//! Adaptive interaction gains $k_{ij}$ (the paper's §IV; docs/model.md §5).
//!
//! # Notation
//!
//! For a robot i with out-neighbours $h \in N_i^+$ (the *active* out-edges only), the paper's model of
//! the edge inputs (`eq:mij`, with the gain $k_p$ of docs/model.md), the robot's input and the
//! model-fit cost (`eq:adp_F`, `eq:Pij`) are
//!
//! $$m_{ij} = -k_p \nabla_{p_i} \bar V_{ij}, \qquad \bar u_i = \sum_{j \in N_i^+} k_{ij} m_{ij},$$
//!
//! $$q_{ih} = p_i - p_h, \qquad A_{ih} = \frac{q_{ih} q_{ih}^\top}{\lVert q_{ih} \rVert^2}, \qquad r_{ih} = A_{ih} \bar u_i - m_{ih}, \qquad \rho_{ih} = A_{ih} r_{ih},$$
//!
//! $$F_{ih} = \tfrac12 \lVert r_{ih} \rVert^2, \qquad F = \sum_{(i,h) \in E} F_{ih}, \qquad F_i = \sum_{h} F_{ih},$$
//!
//! with the rank-1 projector $A_{ih}$ set to 0 when $\lVert q_{ih} \rVert < 10^{-9}$.
//!
//! (flag, docs/model.md) m_ih is in general not parallel to q_ih, so
//! F_ih = ½‖A_ih(ū_i − m_ih)‖² + ½‖(I − A_ih) m_ih‖² has a k-independent floor and "F → 0"
//! holds only approximately. [`AdaptiveStats::cost_f_reducible`] reports the first part, F'.
//!
//! # Gradients
//!
//! * ∂F/∂k_ij = Σ_{h∈N_i⁺} r_ihᵀ A_ih m_ij = Σ_h (q_ih·m_ij)(q_ih·(ū_i − m_ih))/‖q_ih‖²
//!   (eq:del_F; docs/model.md). Per robot this is linear in k_i with the Hessian
//!   M_iᵀ(Σ_h A_ih)M_i ⪰ 0 (Thm 2; rank ≤ min(2, d_i), so for out-degree ≥ 3 the minimisers form
//!   an affine set, docs/model.md).
//! * ∇_s F in full (docs/model.md §5: F depends on θ, and ∇_p F has sibling terms
//!   the paper's `eq:gradF-derivation:2` omits). With H_ij = ∂m_ij/∂p_i ([`EdgeModel::dm_dp`]),
//!   ∂m_ij/∂p_j = −H_ij, τ_ij = ∂m_ij/∂θ_i ([`EdgeModel::dm_dtheta`]) and, for q = q_ih, r = r_ih,
//!
//!   ```text
//!   g_A = [r (q·ū_i) + ū_i (r·q)]/‖q‖² − 2 q (q·ū_i)(r·q)/‖q‖⁴
//!   ∇_{p_i} F_ih = g_A + Σ_{j∈N_i⁺} k_ij H_ijᵀ ρ_ih − H_ihᵀ r_ih
//!   ∇_{p_l} F_ih = −k_il H_ilᵀ ρ_ih + [l = h](−g_A + H_ihᵀ r_ih)      for every l ∈ N_i⁺
//!   ∂F_ih/∂θ_i  = Σ_{j∈N_i⁺} k_ij τ_ij·ρ_ih − τ_ih·r_ih
//!   ```
//!
//!   and ∇_{s_v}F sums these over every pair (i, h) that involves v. (H is symmetric for the
//!   exact potentials; the transposes keep the chain rule right in general.)
//!
//! # The cancellation term (eq:psd_cond_edg, eq:wij2; docs/model.md)
//!
//! For an edge $e = (i, j)$, with $\deg_v$ the number of active edges that touch v (in + out) and
//! $\beta_v$ taken over all of $s_v = (p_v, \theta_v)$ with the applied $\dot s_v$ (docs/model.md §5, item 1):
//!
//! $$\alpha_e = \bar V_e + \frac{\partial F}{\partial k_e}, \qquad \gamma_e = \bar V_e \frac{\partial F}{\partial k_e}, \qquad \beta_v = -\nabla_{s_v} F \cdot \dot s_v,$$
//!
//! $$c_e = \gamma_e + \frac{\beta_i}{\deg_i} + \frac{\beta_j}{\deg_j}, \qquad \dot k_e = -\frac{\partial F}{\partial k_e} + w_e.$$
//!
//! The β split is exact, Σ_e c_e = Σ_e γ_e + Σ_v β_v, so α_e w_e = c_e on every edge gives
//! V̇ = −ξᵀ L̄^{sym} ξ − ‖∇_k F‖² ≤ 0. w_e is chosen by [`WMode`]:
//!
//! * [`WMode::Paper`]: w = c/α (eq:wij2). (flag, docs/model.md) α = 0 does happen, since
//!   ∂F/∂k has either sign; |α| ≤ `alpha_singular_tol` is reported as
//!   [`AdaptiveError::Singular`].
//! * [`WMode::Regularized`] (default, docs/model.md): w = c α/(α² + ε),
//!   ε = eps_alpha·(1 + V̄_e²), then |w| ≤ w_max. Where α → 0 and c ≠ 0 no bounded w cancels
//!   exactly; [`AdaptiveStats::cancellation_residual`] = Σ_e (α_e w_e − c_e) shows how far the
//!   Thm 3 guarantee is from holding.
//! * [`WMode::Off`]: w = 0, plain gradient descent on F.
//!
//! Nothing here keeps k > 0 (docs/model.md §5, item 4); the integrator projects k onto [k_min, k_max].
//!
//! Inactive edges ([`EdgeModel::active`] = false) are ignored completely: they are not
//! out-neighbours, contribute nothing to ū, F, ∇F or the degrees, and their k̇ is 0.
//!
//! # Files
//!
//! * `config`: [`WMode`] and [`AdaptiveConfig`], the law's parameters.
//! * `model`: the per-edge model [`EdgeModel`] and the cost F ([`cost`]).
//! * `law`: [`AdaptiveWorkspace::evaluate`], the gradients of F, the cancellation term and k̇.
//! * `reference` (tests only): the same law written one buffer and one pass at a time, which
//!   `evaluate` must reproduce bit for bit.

mod config;
mod law;
mod model;
#[cfg(test)]
mod reference;

pub use config::{AdaptiveConfig, WMode};
pub use law::{AdaptiveError, AdaptiveStats, AdaptiveWorkspace};
pub(crate) use law::{RobotSums, SumSink, beta_share, cancel_terms, cancellation_w, tail_pass};
pub use model::{
    EdgeModel, Q_NORM_MIN_M, cost, cost_from_poses, edge_model, edge_models_from_poses,
};

#[cfg(test)]
mod tests;
