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

use crate::graph::DiGraph;
use crate::potentials::PotentialParams;
use nalgebra::{Matrix2, Vector2, Vector3};

/// Below this ‖q_ih‖ the projector A_ih is taken as 0 (docs/model.md).
pub const Q_NORM_MIN_M: f64 = 1e-9;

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
    /// Tikhonov weight: ε = eps_alpha·(1 + V̄_ij²). The default 1e-10 keeps the relative bias
    /// ε/α² of the cancellation below 1e-8 wherever |α| > 1e-1·(1 + V̄), while |w| stays bounded
    /// (by the clamp) as α → 0. A weight of 1e-6 leaves a 1e-5 relative bias on typical runs.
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
            eps_alpha: 1e-10,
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

/// Active edge models of every edge of `graph` from the poses s_v = (x_v, y_v, θ_v).
///
/// Every edge is marked active, whether or not its head lies in the tail's FOV. Allocates.
///
/// # Panics
/// If `poses.len() != graph.robots()`.
pub fn edge_models_from_poses(
    pp: &PotentialParams,
    k_p: f64,
    graph: &DiGraph,
    poses: &[Vector3<f64>],
) -> Vec<EdgeModel> {
    assert_eq!(poses.len(), graph.robots(), "one pose per robot");
    graph
        .edges()
        .iter()
        .map(|e| {
            let s = &poses[e.tail];
            let p_i = Vector2::new(s.x, s.y);
            let p_h = Vector2::new(poses[e.head].x, poses[e.head].y);
            edge_model(pp, k_p, &p_i, s.z, &p_h)
        })
        .collect()
}

/// F = Σ_{(i,h)} ½‖A_ih ū_i − m_ih‖² (eq:adp_F, eq:Pij) from the edge models alone.
///
/// Inactive edges are ignored. Allocation-free.
///
/// # Panics
/// If `edges` or `k` do not have one entry per edge of `graph`.
pub fn cost(graph: &DiGraph, edges: &[EdgeModel], k: &[f64]) -> f64 {
    let m = graph.edge_count();
    assert_eq!(edges.len(), m, "one edge model per edge");
    assert_eq!(k.len(), m, "one gain per edge");
    let mut f = 0.0;
    for i in 0..graph.robots() {
        let range = graph.out_edges(i);
        let u = u_bar(edges, k, range.clone());
        for e in range {
            if edges[e].active {
                f += 0.5 * projected(&edges[e].q, &u, &edges[e].m).r.norm_squared();
            }
        }
    }
    f
}

/// F evaluated from poses s_v = (x_v, y_v, θ_v) and gains k, with every edge of `graph`
/// active: the reference for finite-difference checks and the Python layer. Allocates.
///
/// # Panics
/// If `poses` or `k` are not sized for `graph`.
pub fn cost_from_poses(
    pp: &PotentialParams,
    k_p: f64,
    graph: &DiGraph,
    poses: &[Vector3<f64>],
    k: &[f64],
) -> f64 {
    cost(graph, &edge_models_from_poses(pp, k_p, graph, poses), k)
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
///
/// Every per-edge entry of an inactive edge is 0 after [`AdaptiveWorkspace::evaluate`].
#[derive(Debug, Clone)]
pub struct AdaptiveWorkspace {
    /// ∂F/∂k_e (eq:del_F).
    pub df_dk: Vec<f64>,
    /// ∇_{s_v}F = (∂F/∂x_v, ∂F/∂y_v, ∂F/∂θ_v).
    pub grad_s_f: Vec<Vector3<f64>>,
    /// F_v = Σ_h F_vh.
    pub cost_by_robot: Vec<f64>,
    /// k̇_e = −∂F/∂k_e + w_e.
    pub k_dot: Vec<f64>,
    /// F_e = ½‖r_e‖² of edge e = (i, h).
    pub cost_by_edge: Vec<f64>,
    /// ū_v = Σ_j k_vj m_vj (translation model input of robot v).
    pub u_bar: Vec<Vector2<f64>>,
    /// α_e = V̄_e + ∂F/∂k_e (eq:psd_cond_edg).
    pub alpha: Vec<f64>,
    /// γ_e = V̄_e · ∂F/∂k_e.
    pub gamma: Vec<f64>,
    /// c_e = γ_e + β_i/deg_i + β_j/deg_j.
    pub c: Vec<f64>,
    /// w_e, the cancellation term (eq:wij2, by [`WMode`]).
    pub w: Vec<f64>,
    /// β_v = −∇_{s_v}F · ṡ_v (0 for a robot without active edges).
    pub beta: Vec<f64>,
    /// deg_v: number of active edges touching v (in + out).
    pub degree: Vec<usize>,
}

impl AdaptiveWorkspace {
    /// Sizes the buffers for `graph`.
    pub fn new(graph: &DiGraph) -> Self {
        let (n, m) = (graph.robots(), graph.edge_count());
        Self {
            df_dk: vec![0.0; m],
            grad_s_f: vec![Vector3::zeros(); n],
            cost_by_robot: vec![0.0; n],
            k_dot: vec![0.0; m],
            cost_by_edge: vec![0.0; m],
            u_bar: vec![Vector2::zeros(); n],
            alpha: vec![0.0; m],
            gamma: vec![0.0; m],
            c: vec![0.0; m],
            w: vec![0.0; m],
            beta: vec![0.0; n],
            degree: vec![0; n],
        }
    }

    /// Evaluates F, ∂F/∂k, ∇_s F, α, γ, β, c, w and k̇ (module docs give the formulas).
    ///
    /// `edges` and `k` hold one entry per edge of `graph` (sorted order), `s_dot` the applied
    /// rate ṡ_v = (ṗ_x, ṗ_y, θ̇) of every robot. Allocation-free.
    ///
    /// # Errors
    /// [`AdaptiveError::Singular`] in [`WMode::Paper`] for the first edge with
    /// |α_e| ≤ `alpha_singular_tol`. All buffers are still filled; such edges get w_e = 0.
    ///
    /// # Panics
    /// If the slices or the workspace are not sized for `graph`.
    pub fn evaluate(
        &mut self,
        cfg: &AdaptiveConfig,
        graph: &DiGraph,
        edges: &[EdgeModel],
        k: &[f64],
        s_dot: &[Vector3<f64>],
    ) -> Result<AdaptiveStats, AdaptiveError> {
        let (n, m) = (graph.robots(), graph.edge_count());
        assert_eq!(edges.len(), m, "one edge model per edge");
        assert_eq!(k.len(), m, "one gain per edge");
        assert_eq!(s_dot.len(), n, "one rate per robot");
        assert!(
            self.df_dk.len() == m && self.grad_s_f.len() == n,
            "workspace sized for another graph"
        );
        let topo = graph.edges();
        let mut stats = AdaptiveStats::default();

        self.degree.fill(0);
        for (ed, me) in topo.iter().zip(edges) {
            if me.active {
                self.degree[ed.tail] += 1;
                self.degree[ed.head] += 1;
            }
        }

        // F, ∂F/∂k and ∇_s F, one tail robot (one contiguous edge range, CSR) at a time; every
        // sum in the order of the edges.
        self.df_dk.fill(0.0);
        self.grad_s_f.fill(Vector3::zeros());
        for i in 0..n {
            let range = graph.out_edges(i);
            let u = u_bar(edges, k, range.clone());
            self.u_bar[i] = u;
            let mut cost_i = 0.0;
            for eh in range.clone() {
                let mh = &edges[eh];
                if !mh.active {
                    self.cost_by_edge[eh] = 0.0;
                    continue;
                }
                let h = topo[eh].head;
                let Projected { r, rho, g_a } = projected(&mh.q, &u, &mh.m);
                let f = 0.5 * r.norm_squared();
                self.cost_by_edge[eh] = f;
                cost_i += f;
                stats.cost_f += f;
                // ρ = A(A ū − m_h) = A(ū − m_h): the reducible part of r.
                stats.cost_f_reducible += 0.5 * rho.norm_squared();

                let hr = mh.dm_dp.tr_mul(&r);
                let mut g_pi = g_a - hr;
                let mut g_th = -mh.dm_dtheta.dot(&r);
                for ej in range.clone() {
                    let mj = &edges[ej];
                    if !mj.active {
                        continue;
                    }
                    // ∂F_ih/∂k_ij = ρ_ih·m_ij (A symmetric and idempotent).
                    self.df_dk[ej] += rho.dot(&mj.m);
                    let t = mj.dm_dp.tr_mul(&rho) * k[ej];
                    g_pi += t;
                    let l = topo[ej].head;
                    self.grad_s_f[l].x -= t.x;
                    self.grad_s_f[l].y -= t.y;
                    g_th += k[ej] * mj.dm_dtheta.dot(&rho);
                }
                let g_h = hr - g_a;
                self.grad_s_f[h].x += g_h.x;
                self.grad_s_f[h].y += g_h.y;
                self.grad_s_f[i] += Vector3::new(g_pi.x, g_pi.y, g_th);
            }
            self.cost_by_robot[i] = cost_i;
        }

        for v in 0..n {
            self.beta[v] = if self.degree[v] > 0 {
                -self.grad_s_f[v].dot(&s_dot[v])
            } else {
                0.0
            };
        }

        let mut singular = None;
        for (e, ed) in topo.iter().enumerate() {
            let me = &edges[e];
            if !me.active {
                self.alpha[e] = 0.0;
                self.gamma[e] = 0.0;
                self.c[e] = 0.0;
                self.w[e] = 0.0;
                self.k_dot[e] = 0.0;
                continue;
            }
            let df = self.df_dk[e];
            let alpha = me.vbar + df;
            let gamma = me.vbar * df;
            let c = gamma
                + self.beta[ed.tail] / self.degree[ed.tail] as f64
                + self.beta[ed.head] / self.degree[ed.head] as f64;
            let w = match cfg.mode {
                WMode::Paper => {
                    if alpha.abs() <= cfg.alpha_singular_tol {
                        singular.get_or_insert(AdaptiveError::Singular { edge: e, alpha });
                        0.0
                    } else {
                        c / alpha
                    }
                }
                WMode::Regularized => {
                    let den = alpha * alpha + cfg.eps_alpha * (1.0 + me.vbar * me.vbar);
                    let w = if den > 0.0 { c * alpha / den } else { 0.0 };
                    if w.abs() > cfg.w_max {
                        stats.clamped += 1;
                        cfg.w_max.copysign(w)
                    } else {
                        w
                    }
                }
                WMode::Off => 0.0,
            };
            self.alpha[e] = alpha;
            self.gamma[e] = gamma;
            self.c[e] = c;
            self.w[e] = w;
            self.k_dot[e] = -df + w;
            stats.cancellation_residual += alpha * w - c;
        }
        match singular {
            Some(err) => Err(err),
            None => Ok(stats),
        }
    }
}

/// ū = Σ k_e m_e over the active edges of `range`.
#[inline]
fn u_bar(edges: &[EdgeModel], k: &[f64], range: std::ops::Range<usize>) -> Vector2<f64> {
    let mut u = Vector2::zeros();
    for e in range {
        if edges[e].active {
            u += edges[e].m * k[e];
        }
    }
    u
}

/// The per-pair quantities of F_ih.
struct Projected {
    /// r = A ū − m_h.
    r: Vector2<f64>,
    /// ρ = A r = A(ū − m_h), the reducible part of r.
    rho: Vector2<f64>,
    /// g_A = ∂(½‖r‖²)/∂q at fixed ū, m_h.
    g_a: Vector2<f64>,
}

#[inline]
fn projected(q: &Vector2<f64>, u: &Vector2<f64>, m_h: &Vector2<f64>) -> Projected {
    let qq = q.norm_squared();
    if qq.sqrt() < Q_NORM_MIN_M {
        return Projected {
            r: -m_h,
            rho: Vector2::zeros(),
            g_a: Vector2::zeros(),
        };
    }
    // A x = q (q·x)/‖q‖².
    let qu = q.dot(u);
    let r = q * (qu / qq) - m_h;
    let rq = r.dot(q);
    let rho = q * (rq / qq);
    let g_a = (r * qu + u * rq) / qq - q * (2.0 * qu * rq / (qq * qq));
    Projected { r, rho, g_a }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Fov;
    use nalgebra::{DMatrix, Rotation2};
    use proptest::prelude::*;

    const K_P: f64 = 3.0;

    /// Every generated head lies in its tail's FOV with this margin (m).
    const MARGIN_M: f64 = 0.3;

    /// Graph with a robot (0) of out-degree 2, relays (1, 2) with in- and out-edges and a
    /// robot (3) with two in-edges.
    const G4: [(usize, usize); 4] = [(0, 1), (0, 2), (1, 3), (2, 3)];

    #[derive(Debug, Clone)]
    struct Case {
        graph: DiGraph,
        poses: Vec<Vector3<f64>>,
        k: Vec<f64>,
        s_dot: Vec<Vector3<f64>>,
    }

    impl Case {
        fn models(&self) -> Vec<EdgeModel> {
            edge_models_from_poses(&PotentialParams::default(), K_P, &self.graph, &self.poses)
        }

        fn cost_at(&self, poses: &[Vector3<f64>], k: &[f64]) -> f64 {
            cost_from_poses(&PotentialParams::default(), K_P, &self.graph, poses, k)
        }

        fn run(
            &self,
            cfg: &AdaptiveConfig,
        ) -> (AdaptiveWorkspace, Result<AdaptiveStats, AdaptiveError>) {
            let mut ws = AdaptiveWorkspace::new(&self.graph);
            let r = ws.evaluate(cfg, &self.graph, &self.models(), &self.k, &self.s_dot);
            (ws, r)
        }
    }

    fn angle(u: f64) -> f64 {
        (2.0 * u - 1.0) * std::f64::consts::PI
    }

    /// A head at fractions (fa, fb) ∈ [0, 1]² of the depth and width of the tail's FOV.
    fn place(s: &Vector3<f64>, fa: f64, fb: f64) -> Vector2<f64> {
        let fov = Fov::default();
        let a = (0.15 + 0.7 * fa) * fov.depth_m();
        let b = (2.0 * fb - 1.0) * 0.8 * a * fov.half_aperture_rad().tan();
        Vector2::new(s.x, s.y) + Rotation2::new(s.z) * Vector2::new(a, b)
    }

    fn pose(p: Vector2<f64>, theta: f64) -> Vector3<f64> {
        Vector3::new(p.x, p.y, theta)
    }

    fn all_inside(graph: &DiGraph, poses: &[Vector3<f64>]) -> bool {
        let fov = Fov::default();
        graph.edges().iter().all(|e| {
            let (t, h) = (poses[e.tail], poses[e.head]);
            fov.contains(&t.xy(), t.z, &h.xy(), MARGIN_M)
        })
    }

    /// Gains in [0.2, 3] and rates in [−2, 2]³ from uniforms.
    fn finish(graph: DiGraph, poses: Vec<Vector3<f64>>, u: &[f64]) -> Option<Case> {
        let m = graph.edge_count();
        let n = graph.robots();
        let k = (0..m).map(|e| 0.2 + 2.8 * u[e]).collect();
        let s_dot = (0..n)
            .map(|v| Vector3::from_fn(|c, _| 4.0 * u[m + 3 * v + c] - 2.0))
            .collect();
        all_inside(&graph, &poses).then_some(Case {
            graph,
            poses,
            k,
            s_dot,
        })
    }

    fn g4_case(u: &[f64]) -> Option<Case> {
        let s0 = Vector3::new(20.0 * u[0] - 10.0, 20.0 * u[1] - 10.0, angle(u[2]));
        let s1 = pose(place(&s0, u[3], u[4]), angle(u[5]));
        let p2 = place(&s0, u[6], u[7]);
        let s3 = pose(place(&s1, u[8], u[9]), angle(u[10]));
        // Robot 2 looks roughly at robot 3.
        let d = s3.xy() - p2;
        let th2 = d.y.atan2(d.x) + (u[11] - 0.5) * Fov::default().half_aperture_rad();
        let poses = vec![s0, s1, pose(p2, th2), s3];
        finish(DiGraph::new(4, &G4).unwrap(), poses, &u[12..])
    }

    /// Robot 0 sees `heads` robots; the heads have no out-edges.
    fn star_case(heads: usize, u: &[f64]) -> Option<Case> {
        let s0 = Vector3::new(20.0 * u[0] - 10.0, 20.0 * u[1] - 10.0, angle(u[2]));
        let mut poses = vec![s0];
        for h in 0..heads {
            poses.push(pose(
                place(&s0, u[3 + 3 * h], u[4 + 3 * h]),
                angle(u[5 + 3 * h]),
            ));
        }
        let edges: Vec<_> = (1..=heads).map(|h| (0, h)).collect();
        finish(
            DiGraph::new(heads + 1, &edges).unwrap(),
            poses,
            &u[3 + 3 * heads..],
        )
    }

    fn uniforms() -> impl Strategy<Value = Vec<f64>> {
        prop::collection::vec(0.0..1.0f64, 40)
    }

    fn g4() -> impl Strategy<Value = Case> {
        uniforms().prop_filter_map("head outside its tail's FOV", |u| g4_case(&u))
    }

    fn star(heads: usize) -> impl Strategy<Value = Case> {
        uniforms().prop_filter_map("head outside the FOV", move |u| star_case(heads, &u))
    }

    fn cfg(mode: WMode) -> AdaptiveConfig {
        AdaptiveConfig {
            mode,
            ..AdaptiveConfig::default()
        }
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
    }

    /// A_h applied to x.
    fn proj(q: &Vector2<f64>, x: &Vector2<f64>) -> Vector2<f64> {
        q * (q.dot(x) / q.norm_squared())
    }

    /// Closed-form Hessian of F in the gains of a robot's out-edges `range`: M_iᵀ(Σ_h A_ih)M_i.
    fn k_hessian(models: &[EdgeModel], range: std::ops::Range<usize>) -> DMatrix<f64> {
        let d = range.len();
        DMatrix::from_fn(d, d, |a, b| {
            range
                .clone()
                .map(|h| {
                    let q = models[h].q;
                    models[range.start + a]
                        .m
                        .dot(&proj(&q, &models[range.start + b].m))
                })
                .sum()
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        /// ∂F/∂k (eq:del_F) against central differences of F; F, F_i, F' consistent.
        #[test]
        fn df_dk_matches_central_differences(case in g4()) {
            let (ws, st) = case.run(&cfg(WMode::Off));
            let st = st.unwrap();
            let f = case.cost_at(&case.poses, &case.k);
            prop_assert!(close(st.cost_f, f, 1e-12), "F {} vs {}", st.cost_f, f);
            prop_assert!(close(ws.cost_by_robot.iter().sum::<f64>(), f, 1e-12));
            prop_assert_eq!(ws.cost_by_robot[3], 0.0);
            let h = 1e-4;
            for e in 0..case.k.len() {
                let (mut kp, mut km) = (case.k.clone(), case.k.clone());
                kp[e] += h;
                km[e] -= h;
                let fd = (case.cost_at(&case.poses, &kp) - case.cost_at(&case.poses, &km)) / (2.0 * h);
                prop_assert!(
                    (fd - ws.df_dk[e]).abs() <= 1e-7 * (1.0 + ws.df_dk[e].abs() + f),
                    "edge {}: fd {} vs {}", e, fd, ws.df_dk[e]
                );
            }
            // Flag (c): F − F' is the k-independent floor Σ ½‖(I − A)m‖².
            let floor: f64 = case.models().iter().map(|md| 0.5 * (md.m - proj(&md.q, &md.m)).norm_squared()).sum();
            prop_assert!(close(st.cost_f - st.cost_f_reducible, floor, 1e-9));
        }

        /// ∇_{s_v}F (x, y, θ of every robot) against central differences of F.
        #[test]
        fn grad_s_matches_central_differences(case in g4()) {
            let (ws, _) = case.run(&cfg(WMode::Off));
            let f = case.cost_at(&case.poses, &case.k);
            let h = 1e-6;
            for v in 0..case.poses.len() {
                for c in 0..3 {
                    let (mut sp, mut sm) = (case.poses.clone(), case.poses.clone());
                    sp[v][c] += h;
                    sm[v][c] -= h;
                    let fd = (case.cost_at(&sp, &case.k) - case.cost_at(&sm, &case.k)) / (2.0 * h);
                    let an = ws.grad_s_f[v][c];
                    prop_assert!(
                        (fd - an).abs() <= 1e-5 * (1.0 + an.abs()) + 1e-8 * f,
                        "robot {} component {}: fd {} vs analytic {} (F = {})", v, c, fd, an, f
                    );
                }
            }
        }

        /// A single out-neighbour: ∂F/∂k = (k − 1)‖Am‖², so k* = 1 and F* = ½‖(I − A)m‖².
        #[test]
        fn single_neighbour_optimum_is_one(mut case in star(1)) {
            let md = case.models()[0];
            let am = proj(&md.q, &md.m);
            case.k[0] = 1.0;
            let (ws, st) = case.run(&cfg(WMode::Off));
            let st = st.unwrap();
            prop_assert!(ws.df_dk[0].abs() <= 1e-12 * (1.0 + am.norm_squared()), "{}", ws.df_dk[0]);
            let f_star = 0.5 * (md.m - am).norm_squared();
            prop_assert!(close(st.cost_f, f_star, 1e-12), "F {} vs {}", st.cost_f, f_star);
            prop_assert!(st.cost_f_reducible <= 1e-12 * (1.0 + f_star));
            case.k[0] = 2.0;
            let (ws, _) = case.run(&cfg(WMode::Off));
            prop_assert!(close(ws.df_dk[0], am.norm_squared(), 1e-12));
        }

        /// The k-Hessian (differences of the analytic ∂F/∂k) equals M_iᵀ(Σ_h A_ih)M_i, is
        /// symmetric PSD and, for out-degree 3, singular (rank ≤ 2; Thm 2, docs/model.md).
        #[test]
        fn k_hessian_is_psd(case in star(3)) {
            let models = case.models();
            let closed = k_hessian(&models, 0..3);
            let df = |k: &[f64]| {
                let mut ws = AdaptiveWorkspace::new(&case.graph);
                ws.evaluate(&cfg(WMode::Off), &case.graph, &models, k, &case.s_dot).unwrap();
                ws.df_dk
            };
            let h = 1e-3;
            let mut fd = DMatrix::zeros(3, 3);
            for b in 0..3 {
                let (mut kp, mut km) = (case.k.clone(), case.k.clone());
                kp[b] += h;
                km[b] -= h;
                let (gp, gm) = (df(&kp), df(&km));
                for a in 0..3 {
                    fd[(a, b)] = (gp[a] - gm[a]) / (2.0 * h);
                }
            }
            let scale = 1.0 + closed.norm();
            prop_assert!((&fd - &closed).norm() <= 1e-8 * scale, "fd {} vs closed {}", fd, closed);
            prop_assert!((&fd - fd.transpose()).norm() <= 1e-8 * scale);
            let eig = ((&fd + fd.transpose()) * 0.5).symmetric_eigenvalues();
            prop_assert!(eig.min() >= -1e-8 * scale, "eigenvalues {}", eig);
            prop_assert!(eig.min() <= 1e-8 * scale, "rank 3? eigenvalues {}", eig);
        }

        /// Σ_e c_e = Σ_e γ_e + Σ_v β_v; a robot touched only by an inactive edge has no β.
        #[test]
        fn beta_split_is_exact(base in g4(), x in -10.0..10.0f64, y in -10.0..10.0f64) {
            let mut pairs = G4.to_vec();
            pairs.push((3, 4));
            let mut poses = base.poses.clone();
            poses.push(Vector3::new(x, y, 0.3));
            let mut s_dot = base.s_dot.clone();
            s_dot.push(Vector3::new(1.0, -2.0, 0.5));
            let mut k = base.k.clone();
            k.push(1.5);
            let graph = DiGraph::new(5, &pairs).unwrap();
            let mut models = edge_models_from_poses(&PotentialParams::default(), K_P, &graph, &poses);
            let e34 = graph.edge_index(3, 4).unwrap();
            models[e34].active = false;
            let mut ws = AdaptiveWorkspace::new(&graph);
            ws.evaluate(&cfg(WMode::Regularized), &graph, &models, &k, &s_dot).unwrap();
            prop_assert_eq!(ws.degree[4], 0);
            prop_assert_eq!(ws.degree[3], 2);
            prop_assert_eq!(ws.beta[4], 0.0);
            let sc: f64 = ws.c.iter().sum();
            let sg: f64 = ws.gamma.iter().sum();
            let sb: f64 = ws.beta.iter().sum();
            let scale = 1.0 + ws.c.iter().chain(&ws.gamma).chain(&ws.beta).map(|v| v.abs()).sum::<f64>();
            prop_assert!((sc - sg - sb).abs() <= 1e-12 * scale, "{} vs {} + {}", sc, sg, sb);
            for v in 0..4 {
                let want = -ws.grad_s_f[v].dot(&s_dot[v]);
                prop_assert!(close(ws.beta[v], want, 1e-14));
            }
        }

        /// `off`: k̇ = −∂F/∂k and w = 0.
        #[test]
        fn off_mode_is_gradient_descent(case in g4()) {
            let (ws, st) = case.run(&cfg(WMode::Off));
            let st = st.unwrap();
            for e in 0..case.k.len() {
                prop_assert_eq!(ws.w[e], 0.0);
                prop_assert_eq!(ws.k_dot[e], -ws.df_dk[e]);
            }
            prop_assert_eq!(st.clamped, 0);
            prop_assert!(close(st.cancellation_residual, -ws.c.iter().sum::<f64>(), 1e-12));
        }

        /// `regularized`: α w − c = −c ε/(α² + ε) unless clamped, |w| ≤ w_max, and the α, γ, c,
        /// k̇ bookkeeping is as documented.
        #[test]
        fn regularized_mode_cancels_where_alpha_is_large(case in g4()) {
            let c = cfg(WMode::Regularized);
            let (ws, st) = case.run(&c);
            let st = st.unwrap();
            let models = case.models();
            let mut clamped = 0;
            let mut residual = 0.0;
            for (e, ed) in case.graph.edges().iter().enumerate() {
                let (a, w, ce, vb) = (ws.alpha[e], ws.w[e], ws.c[e], models[e].vbar);
                prop_assert!(close(a, vb + ws.df_dk[e], 1e-15));
                prop_assert!(close(ws.gamma[e], vb * ws.df_dk[e], 1e-15));
                let want_c = ws.gamma[e]
                    + ws.beta[ed.tail] / ws.degree[ed.tail] as f64
                    + ws.beta[ed.head] / ws.degree[ed.head] as f64;
                prop_assert!(close(ce, want_c, 1e-14));
                prop_assert!(w.abs() <= c.w_max);
                prop_assert_eq!(ws.k_dot[e], -ws.df_dk[e] + w);
                residual += a * w - ce;
                let eps = c.eps_alpha * (1.0 + vb * vb);
                let raw = ce * a / (a * a + eps);
                if raw.abs() > c.w_max {
                    clamped += 1;
                    prop_assert_eq!(w, c.w_max.copysign(raw));
                } else {
                    prop_assert!(close(w, raw, 1e-14), "w {} vs {}", w, raw);
                    let bound = ce.abs() * eps / (a * a + eps);
                    prop_assert!((a * w - ce).abs() <= bound + 1e-12 * (1.0 + ce.abs()));
                    if a.abs() >= 1.0 {
                        prop_assert!((a * w - ce).abs() <= 1e-6 * (1.0 + vb * vb) * (1e-9 + ce.abs()));
                    }
                }
            }
            prop_assert_eq!(st.clamped, clamped);
            prop_assert!(close(st.cancellation_residual, residual, 1e-12));
        }

        /// `paper`: w = c/α, so α w = c on every edge and the residual vanishes.
        #[test]
        fn paper_mode_cancels_exactly(case in g4()) {
            let (ws, st) = case.run(&cfg(WMode::Paper));
            prop_assume!(ws.alpha.iter().all(|a| a.abs() > 1e-9));
            let st = st.unwrap();
            let mut scale = 1.0;
            for e in 0..case.k.len() {
                let (a, w, c) = (ws.alpha[e], ws.w[e], ws.c[e]);
                prop_assert!((a * w - c).abs() <= 1e-14 * (1.0 + c.abs()), "edge {}: α w = {} vs c = {}", e, a * w, c);
                scale += c.abs();
            }
            prop_assert!(st.cancellation_residual.abs() <= 1e-13 * scale);
        }

        /// An inactive edge (with garbage in its model) is the same as no edge; a reused
        /// workspace gives the results of a fresh one.
        #[test]
        fn inactive_edges_are_ignored(case in g4(), other in g4()) {
            let c = cfg(WMode::Regularized);
            let mut models = case.models();
            let dropped = case.graph.edge_index(1, 3).unwrap();
            models[dropped] = EdgeModel {
                active: false,
                m: Vector2::repeat(f64::NAN),
                dm_dp: Matrix2::repeat(f64::NAN),
                dm_dtheta: Vector2::repeat(f64::NAN),
                q: Vector2::zeros(),
                vbar: f64::NAN,
            };
            let mut ws = AdaptiveWorkspace::new(&case.graph);
            ws.evaluate(&c, &other.graph, &other.models(), &other.k, &other.s_dot).unwrap();
            let st = ws.evaluate(&c, &case.graph, &models, &case.k, &case.s_dot).unwrap();

            let kept: Vec<usize> = (0..4).filter(|&e| e != dropped).collect();
            let pairs: Vec<_> = kept.iter().map(|&e| G4[e]).collect();
            let small = DiGraph::new(4, &pairs).unwrap();
            let small_models: Vec<_> = kept.iter().map(|&e| models[e]).collect();
            let small_k: Vec<_> = kept.iter().map(|&e| case.k[e]).collect();
            let mut ws2 = AdaptiveWorkspace::new(&small);
            let st2 = ws2.evaluate(&c, &small, &small_models, &small_k, &case.s_dot).unwrap();

            prop_assert_eq!(st, st2);
            prop_assert_eq!(ws.k_dot[dropped], 0.0);
            prop_assert_eq!(ws.df_dk[dropped], 0.0);
            prop_assert_eq!(ws.w[dropped], 0.0);
            prop_assert_eq!(ws.cost_by_edge[dropped], 0.0);
            for (s, &e) in kept.iter().enumerate() {
                prop_assert_eq!(ws.df_dk[e], ws2.df_dk[s]);
                prop_assert_eq!(ws.k_dot[e], ws2.k_dot[s]);
                prop_assert_eq!(ws.alpha[e], ws2.alpha[s]);
                prop_assert_eq!(ws.c[e], ws2.c[s]);
                prop_assert_eq!(ws.w[e], ws2.w[s]);
            }
            prop_assert_eq!(&ws.grad_s_f, &ws2.grad_s_f);
            prop_assert_eq!(&ws.beta, &ws2.beta);
            prop_assert_eq!(&ws.degree, &ws2.degree);
            prop_assert_eq!(&ws.cost_by_robot, &ws2.cost_by_robot);
            prop_assert_eq!(&ws.u_bar, &ws2.u_bar);
            prop_assert!(cost(&case.graph, &models, &case.k) == st.cost_f);
        }
    }

    /// Robot 0 sees robots 1 and 2, with k_02 = 1 and k_01 solved from the linear equation
    /// ∂F/∂k_01 = −V̄_01, so α_01 = 0 (docs/model.md). ṡ = 0, so c_01 = γ_01 = −V̄_01².
    fn singular_case() -> (Case, f64) {
        let graph = DiGraph::new(3, &[(0, 1), (0, 2)]).unwrap();
        let poses = vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(4.0, 1.0, 0.5),
            Vector3::new(5.0, -1.5, -0.2),
        ];
        assert!(all_inside(&graph, &poses));
        let models = edge_models_from_poses(&PotentialParams::default(), K_P, &graph, &poses);
        let hess = k_hessian(&models, 0..2);
        let b1: f64 = (0..2)
            .map(|h| models[0].m.dot(&proj(&models[h].q, &models[h].m)))
            .sum();
        let k02 = 1.0;
        let k01 = (b1 - models[0].vbar - hess[(0, 1)] * k02) / hess[(0, 0)];
        let case = Case {
            graph,
            poses,
            k: vec![k01, k02],
            s_dot: vec![Vector3::zeros(); 3],
        };
        (case, hess[(0, 0)])
    }

    #[test]
    fn paper_mode_reports_the_singularity() {
        let (case, _) = singular_case();
        let (ws, r) = case.run(&cfg(WMode::Paper));
        match r {
            Err(AdaptiveError::Singular { edge: 0, alpha }) => {
                assert!(alpha.abs() <= 1e-9, "{alpha}");
                assert_eq!(alpha, ws.alpha[0]);
            }
            other => panic!("expected a singularity on edge 0, got {other:?}"),
        }
        assert_eq!(ws.w[0], 0.0);
        assert_eq!(ws.k_dot[0], -ws.df_dk[0]);
        assert!(
            ws.alpha[1].abs() > 1e-3,
            "edge 1 is regular: {}",
            ws.alpha[1]
        );
        let vb = case.models()[0].vbar;
        assert!(
            close(ws.c[0], -vb * vb, 1e-9),
            "{} vs {}",
            ws.c[0],
            -vb * vb
        );
        // Off the singular point the same configuration is fine.
        let mut moved = case.clone();
        moved.k[0] += 0.1;
        assert!(moved.run(&cfg(WMode::Paper)).1.is_ok());
    }

    #[test]
    fn regularized_mode_stays_bounded_through_the_singularity() {
        let (case, h11) = singular_case();
        let c = cfg(WMode::Regularized);
        let (ws, st) = case.run(&c);
        let st = st.unwrap();
        assert!(ws.w[0].is_finite() && ws.w[0].abs() < 1e-3, "{}", ws.w[0]);
        assert_eq!(st.clamped, 0);
        // Sweep α_01 = h11 (k_01 − k*) through ±0.01: the peak |c|/(2√ε) exceeds w_max.
        let mut clamped = 0;
        let mut peak: f64 = 0.0;
        for s in -200..=200 {
            let mut moved = case.clone();
            moved.k[0] += s as f64 * 5e-5 / h11;
            let (ws, st) = moved.run(&c);
            let st = st.unwrap();
            assert!(ws.w.iter().all(|w| w.abs() <= c.w_max));
            clamped += st.clamped;
            peak = peak.max(ws.w[0].abs());
        }
        assert!(clamped > 0, "the sweep should reach the clamp");
        assert_eq!(peak, c.w_max);
    }

    #[test]
    fn coincident_robots_drop_the_projector() {
        let graph = DiGraph::new(2, &[(0, 1)]).unwrap();
        let md = EdgeModel {
            active: true,
            m: Vector2::new(1.0, 2.0),
            dm_dp: Matrix2::identity(),
            dm_dtheta: Vector2::new(0.5, 0.0),
            q: Vector2::new(1e-12, 0.0),
            vbar: 1.0,
        };
        let mut ws = AdaptiveWorkspace::new(&graph);
        let st = ws
            .evaluate(
                &cfg(WMode::Regularized),
                &graph,
                &[md],
                &[1.0],
                &[Vector3::zeros(); 2],
            )
            .unwrap();
        assert_eq!(st.cost_f, 2.5);
        assert_eq!(st.cost_f_reducible, 0.0);
        assert_eq!(ws.df_dk[0], 0.0);
        assert!(ws.grad_s_f.iter().all(|g| g.iter().all(|v| v.is_finite())));
    }
}
