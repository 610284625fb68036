//! The update law of the adaptive gains: ∂F/∂k, ∇_s F, the cancellation term w and
//! k̇ = −∂F/∂k + w, with what the monitor reports of one evaluation (formulas in the module
//! docs of [`crate::adaptive`]).

use super::config::{AdaptiveConfig, WMode};
use super::model::{EdgeModel, Projected, projected, u_bar};
use crate::graph::DiGraph;
use nalgebra::{Vector2, Vector3};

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
