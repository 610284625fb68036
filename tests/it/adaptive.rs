//! The adaptive law along whole runs (paper §IV): the Lyapunov function V(s, k) = Σ k V̄ + F.

use fov_core::swarm::{StepError, Swarm};
use fov_sim::run::{RunOptions, run};
use fov_sim::scenario::Scenario;

fn swarm(sc: &Scenario) -> (Swarm, u64) {
    let b = sc.build().unwrap();
    (Swarm::new(b.config, b.graph, &b.poses).unwrap(), b.steps)
}

/// Robot 1 sees two robots, so its gains do change the fit: F' > 0 at the start. (In the paper's
/// chain every robot has a single out-neighbour, whose optimum is k = 1 with F' = 0.)
fn perturbed(mode: &str) -> Scenario {
    let mut sc = Scenario::builtin("adaptive-diamond").unwrap();
    sc.adaptive.as_mut().unwrap().mode = serde_json::from_value(serde_json::json!(mode)).unwrap();
    sc
}

/// Per step: V̇ = −ξᵀ sym(L̄) ξ − ‖∇_k F‖² + P_ext + Σ_e(α_e w_e − c_e), and where the cancellation
/// is exact and the dissipation ξᵀ sym(L̄) ξ is non-negative (always, when the graph meets
/// Theorem 1), V̇ ≤ P_ext. Returns (steps checked, steps where the cancellation was not exact).
fn check_run(sc: &Scenario) -> (u64, u64) {
    let (mut s, steps) = swarm(sc);
    let a = sc.build().unwrap().config.adaptive.unwrap();
    let mut inexact = 0;
    for _ in 0..steps {
        let out = s.step().unwrap();
        assert_eq!(out.edges_lost, 0, "edge lost at t = {}", s.t_s());
        let m = *s.monitor();
        let predicted = -m.dissipation - m.grad_k_f_sq + m.p_ext + m.cancellation_residual;
        let scale =
            1.0 + m.dissipation + m.grad_k_f_sq + m.p_ext.abs() + m.cancellation_residual.abs();
        assert!(
            (m.v_dot - predicted).abs() < 1e-9 * scale,
            "t = {}: V̇ = {} but the identity gives {}",
            m.t_s,
            m.v_dot,
            predicted
        );
        if !m.cancellation_exact() {
            inexact += 1;
        } else if m.dissipation >= 0.0 {
            assert!(
                m.v_dot <= m.p_ext + 1e-9 * scale,
                "t = {}: V̇ {} > P_ext {}",
                m.t_s,
                m.v_dot,
                m.p_ext
            );
        }
        for e in 0..s.graph().edge_count() {
            let k = s.gain(e);
            assert!(k >= a.k_min && k <= a.k_max, "k_{e} = {k}");
        }
    }
    (steps, inexact)
}

#[test]
fn paper_adaptive_keeps_edges_and_never_exceeds_the_injected_power() {
    let sc = Scenario::builtin("paper-adaptive").unwrap();
    let (steps, inexact) = check_run(&sc);
    assert_eq!(steps, 25_000);
    // On the paper's collinear start the cancellation is exact at every step.
    assert_eq!(inexact, 0, "{inexact} steps with an inexact cancellation");
    let r = run(&sc, RunOptions::every(1000)).unwrap();
    assert!(r.summary.edges_kept);
    assert_eq!(r.summary.lyapunov_increase_steps, 0);
    assert!(r.summary.cost_F_final >= 0.0);
    assert_eq!(r.summary.gains_final.len(), 5);
}

#[test]
fn the_diamond_graph_violates_theorem1() {
    // A robot with two out-neighbours, one of which has an out-edge: sym(L̄) is indefinite, so the
    // paper's V̇ ≤ 0 argument does not apply even with exact cancellation.
    let b = perturbed("regularized").build().unwrap();
    assert!(b.graph.lambda_min() < -0.2);
    assert_eq!(b.graph.spanning_tree_root(), Some(3));
}

#[test]
fn perturbed_start_regularized_reports_where_cancellation_fails() {
    let (steps, inexact) = check_run(&perturbed("regularized"));
    assert_eq!(steps, 6000);
    eprintln!("adaptive-diamond: {inexact} of {steps} steps with an inexact cancellation");
    // The count is reported, not hidden: the run summary carries the same number.
    let r = run(&perturbed("regularized"), RunOptions::every(0)).unwrap();
    assert_eq!(r.summary.cancellation_failed_steps, inexact);
    assert!(r.summary.edges_kept);
}

#[test]
fn plain_gradient_descent_reduces_the_reducible_cost() {
    // Mode `off`: k̇ = −∂F/∂k. Starting with every k = 1 on a perturbed start, F' ends lower.
    let sc = perturbed("off");
    let (mut s, _) = swarm(&sc);
    let f0 = s.evaluate_monitor().unwrap().cost_f_reducible;
    for _ in 0..200 {
        s.step().unwrap();
    }
    let f1 = s.evaluate_monitor().unwrap().cost_f_reducible;
    assert!(f0 > 1e-3, "the perturbed start has a reducible cost: {f0}");
    assert!(f1 < f0, "F' {f0} -> {f1}");
    assert!(
        (0..5).any(|e| (s.gain(e) - 1.0).abs() > 1e-3),
        "the gains moved"
    );
}

#[test]
fn paper_mode_either_cancels_exactly_or_reports_its_singularity() {
    let sc = perturbed("paper");
    let (mut s, steps) = swarm(&sc);
    for _ in 0..steps {
        match s.step() {
            Ok(_) => {
                let m = *s.monitor();
                let scale = 1.0 + m.dissipation + m.grad_k_f_sq + m.p_ext.abs();
                assert!(
                    m.cancellation_residual.abs() < 1e-6 * scale,
                    "paper mode cancels: {}",
                    m.cancellation_residual
                );
            }
            Err(StepError::AdaptiveSingular { alpha, .. }) => {
                assert!(alpha.abs() <= 1e-9);
                return;
            }
            Err(e) => panic!("{e}"),
        }
    }
}

#[test]
fn paper_mode_on_the_diamond_saturates_the_gains_and_loses_an_edge() {
    // The paper's exact w = c/α with α small gives huge gain rates: the projection holds the gains
    // at k_max and the aggressive law loses edge 1-2 at once, while the regularised default keeps
    // every edge of the same start.
    let paper = run(&perturbed("paper"), RunOptions::every(0)).unwrap();
    assert!(paper.summary.gain_projections > 100);
    assert!(!paper.summary.edges_kept);
    assert_eq!(paper.summary.first_edge_loss.as_ref().unwrap().edge, [1, 2]);
    assert!(
        paper
            .summary
            .gains_final
            .iter()
            .filter(|g| g.2 == 20.0)
            .count()
            >= 3
    );
    let reg = run(&perturbed("regularized"), RunOptions::every(0)).unwrap();
    assert!(reg.summary.edges_kept);
}
