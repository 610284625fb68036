//! The adaptive law written in its most direct form, one buffer and one pass at a time: the
//! reference [`super::AdaptiveWorkspace::evaluate`] must reproduce bit for bit.

use super::config::{AdaptiveConfig, WMode};
use super::law::{AdaptiveError, AdaptiveStats, AdaptiveWorkspace};
use super::model::{EdgeModel, Projected, projected, u_bar};
use crate::graph::DiGraph;
use nalgebra::Vector3;

/// The straightforward evaluation of the law (same contract as
/// [`AdaptiveWorkspace::evaluate`]).
pub(super) fn evaluate(
    ws: &mut AdaptiveWorkspace,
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
        ws.df_dk.len() == m && ws.grad_s_f.len() == n,
        "workspace sized for another graph"
    );
    let topo = graph.edges();
    let mut stats = AdaptiveStats::default();

    ws.degree.fill(0);
    for (ed, me) in topo.iter().zip(edges) {
        if me.active {
            ws.degree[ed.tail] += 1;
            ws.degree[ed.head] += 1;
        }
    }

    // F, ∂F/∂k and ∇_s F, one tail robot (one contiguous edge range, CSR) at a time; every
    // sum in the order of the edges.
    ws.df_dk.fill(0.0);
    ws.grad_s_f.fill(Vector3::zeros());
    for i in 0..n {
        let range = graph.out_edges(i);
        let u = u_bar(edges, k, range.clone());
        ws.u_bar[i] = u;
        let mut cost_i = 0.0;
        for eh in range.clone() {
            let mh = &edges[eh];
            if !mh.active {
                ws.cost_by_edge[eh] = 0.0;
                continue;
            }
            let h = topo[eh].head;
            let Projected { r, rho, g_a } = projected(&mh.q, &u, &mh.m);
            let f = 0.5 * r.norm_squared();
            ws.cost_by_edge[eh] = f;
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
                ws.df_dk[ej] += rho.dot(&mj.m);
                let t = mj.dm_dp.tr_mul(&rho) * k[ej];
                g_pi += t;
                let l = topo[ej].head;
                ws.grad_s_f[l].x -= t.x;
                ws.grad_s_f[l].y -= t.y;
                g_th += k[ej] * mj.dm_dtheta.dot(&rho);
            }
            let g_h = hr - g_a;
            ws.grad_s_f[h].x += g_h.x;
            ws.grad_s_f[h].y += g_h.y;
            ws.grad_s_f[i] += Vector3::new(g_pi.x, g_pi.y, g_th);
        }
        ws.cost_by_robot[i] = cost_i;
    }

    for v in 0..n {
        ws.beta[v] = if ws.degree[v] > 0 {
            -ws.grad_s_f[v].dot(&s_dot[v])
        } else {
            0.0
        };
    }

    let mut singular = None;
    for (e, ed) in topo.iter().enumerate() {
        let me = &edges[e];
        if !me.active {
            ws.alpha[e] = 0.0;
            ws.gamma[e] = 0.0;
            ws.c[e] = 0.0;
            ws.w[e] = 0.0;
            ws.k_dot[e] = 0.0;
            continue;
        }
        let df = ws.df_dk[e];
        let alpha = me.vbar + df;
        let gamma = me.vbar * df;
        let c = gamma
            + ws.beta[ed.tail] / ws.degree[ed.tail] as f64
            + ws.beta[ed.head] / ws.degree[ed.head] as f64;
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
        ws.alpha[e] = alpha;
        ws.gamma[e] = gamma;
        ws.c[e] = c;
        ws.w[e] = w;
        ws.k_dot[e] = -df + w;
        stats.cancellation_residual += alpha * w - c;
    }
    match singular {
        Some(err) => Err(err),
        None => Ok(stats),
    }
}

mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};
    use proptest::prelude::*;

    /// Every number the workspace holds, as bits (−0 ≠ +0, NaN payloads count).
    fn bits(ws: &AdaptiveWorkspace) -> Vec<u64> {
        let mut b: Vec<u64> = [
            &ws.df_dk,
            &ws.cost_by_robot,
            &ws.k_dot,
            &ws.cost_by_edge,
            &ws.alpha,
            &ws.gamma,
            &ws.c,
            &ws.w,
            &ws.beta,
        ]
        .iter()
        .flat_map(|v| v.iter().map(|x| x.to_bits()))
        .collect();
        b.extend(
            ws.grad_s_f
                .iter()
                .flat_map(|g| g.iter().map(|x| x.to_bits())),
        );
        b.extend(ws.u_bar.iter().flat_map(|u| u.iter().map(|x| x.to_bits())));
        b.extend(ws.degree.iter().map(|&d| d as u64));
        b
    }

    fn stats_bits(
        r: &Result<AdaptiveStats, AdaptiveError>,
    ) -> (Option<[u64; 4]>, Option<(usize, u64)>) {
        match r {
            Ok(s) => (
                Some([
                    s.cost_f.to_bits(),
                    s.cost_f_reducible.to_bits(),
                    s.cancellation_residual.to_bits(),
                    s.clamped as u64,
                ]),
                None,
            ),
            Err(AdaptiveError::Singular { edge, alpha }) => (None, Some((*edge, alpha.to_bits()))),
        }
    }

    /// Mostly ordinary numbers, with signed zeros and (rarely) exact cancellations.
    fn number() -> impl Strategy<Value = f64> {
        prop_oneof![8 => -3.0..3.0f64, 1 => Just(0.0), 1 => Just(-0.0), 1 => Just(1.0)]
    }

    #[derive(Debug, Clone)]
    struct Input {
        graph: DiGraph,
        models: Vec<EdgeModel>,
        k: Vec<f64>,
        s_dot: Vec<Vector3<f64>>,
    }

    /// A random digraph on 1..=6 robots, every edge with arbitrary model numbers (q = 0 on
    /// some), about one edge in five inactive.
    fn input() -> impl Strategy<Value = Input> {
        (1usize..=6)
            .prop_flat_map(|n| {
                (
                    Just(n),
                    prop::collection::vec(prop::bool::weighted(0.5), n * (n - 1)),
                    prop::collection::vec(number(), 36 * 13 + 6 * 3),
                    prop::collection::vec(prop::bool::weighted(0.8), 36),
                    prop::collection::vec(prop::bool::weighted(0.1), 36),
                )
            })
            .prop_map(|(n, pick, x, active, q_zero)| {
                let pairs: Vec<_> = (0..n)
                    .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
                    .zip(&pick)
                    .filter_map(|(p, &keep)| keep.then_some(p))
                    .collect();
                let graph = DiGraph::new(n, &pairs).unwrap();
                let m = graph.edge_count();
                let models = (0..m)
                    .map(|e| {
                        let y = &x[13 * e..13 * e + 13];
                        EdgeModel {
                            active: active[e],
                            m: Vector2::new(y[0], y[1]),
                            dm_dp: Matrix2::new(y[2], y[3], y[4], y[5]),
                            dm_dtheta: Vector2::new(y[6], y[7]),
                            q: if q_zero[e] {
                                Vector2::zeros()
                            } else {
                                Vector2::new(y[8], y[9])
                            },
                            vbar: y[10],
                        }
                    })
                    .collect();
                let k = (0..m).map(|e| x[13 * e + 11]).collect();
                let s_dot = (0..n)
                    .map(|v| Vector3::new(x[468 + 3 * v], x[469 + 3 * v], x[470 + 3 * v]))
                    .collect();
                Input {
                    graph,
                    models,
                    k,
                    s_dot,
                }
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

        /// The workspace's evaluation writes the same bits as the direct one, in every mode
        /// (with bounds tight enough to clamp and to meet singular α), into a reused workspace.
        #[test]
        fn evaluate_reproduces_the_reference_bit_for_bit(input in input(), other in input()) {
            for mode in [WMode::Paper, WMode::Regularized, WMode::Off] {
                let cfg = AdaptiveConfig {
                    mode,
                    w_max: 2.0,
                    alpha_singular_tol: 0.3,
                    ..AdaptiveConfig::default()
                };
                let g = &input.graph;
                let mut fast = AdaptiveWorkspace::new(g);
                let mut direct = AdaptiveWorkspace::new(g);
                // Stale numbers of an earlier evaluation (other gains and rates, or another
                // graph of the same size) must not leak into the next one.
                let k2: Vec<f64> = input.k.iter().map(|k| 2.0 * k - 0.5).collect();
                let s_dot2: Vec<_> = input.s_dot.iter().rev().copied().collect();
                let _ = fast.evaluate(&cfg, g, &input.models, &k2, &s_dot2);
                if other.graph.robots() == g.robots() && other.graph.edge_count() == g.edge_count() {
                    let _ = fast.evaluate(&cfg, &other.graph, &other.models, &other.k, &other.s_dot);
                }
                let r_fast = fast.evaluate(&cfg, g, &input.models, &input.k, &input.s_dot);
                let r_direct = evaluate(&mut direct, &cfg, g, &input.models, &input.k, &input.s_dot);
                prop_assert_eq!(stats_bits(&r_fast), stats_bits(&r_direct));
                prop_assert_eq!(bits(&fast), bits(&direct));
            }
        }
    }
}
