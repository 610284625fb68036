//! Finite-difference, PSD and cancellation checks of the adaptive law.

use super::*;
use crate::geometry::Fov;
use crate::graph::DiGraph;
use crate::potentials::PotentialParams;
use nalgebra::{DMatrix, Matrix2, Rotation2, Vector2, Vector3};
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
