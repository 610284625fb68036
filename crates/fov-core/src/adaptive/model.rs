//! The per-edge model of the adaptive law and the model-fit cost F (eq:adp_F, eq:Pij).
//!
//! $m_{ih}$, its derivatives, $q_{ih} = p_i - p_h$ and $\bar V_{ih}$ of one edge ([`EdgeModel`]);
//! $F = \sum_{(i,h)} \tfrac12 \lVert A_{ih} \bar u_i - m_{ih} \rVert^2$ with the rank-1 projector
//! $A_{ih} = q_{ih} q_{ih}^\top / \lVert q_{ih} \rVert^2$ ([`cost`]).

use crate::graph::DiGraph;
use crate::potentials::PotentialParams;
use nalgebra::{Matrix2, Vector2, Vector3};

/// Below this ‖q_ih‖ the projector A_ih is taken as 0 (docs/model.md).
pub const Q_NORM_MIN_M: f64 = 1e-9;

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

/// ū = Σ k_e m_e over the active edges of `range`.
#[inline]
pub(super) fn u_bar(edges: &[EdgeModel], k: &[f64], range: std::ops::Range<usize>) -> Vector2<f64> {
    let mut u = Vector2::zeros();
    for e in range {
        if edges[e].active {
            u += edges[e].m * k[e];
        }
    }
    u
}

/// The per-pair quantities of F_ih.
pub(super) struct Projected {
    /// r = A ū − m_h.
    pub(super) r: Vector2<f64>,
    /// ρ = A r = A(ū − m_h), the reducible part of r.
    pub(super) rho: Vector2<f64>,
    /// g_A = ∂(½‖r‖²)/∂q at fixed ū, m_h.
    pub(super) g_a: Vector2<f64>,
}

#[inline]
pub(super) fn projected(q: &Vector2<f64>, u: &Vector2<f64>, m_h: &Vector2<f64>) -> Projected {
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
