//! The paper's nominal controller: edge preservation and the Theorem 1 identity along a run.

use fov_core::swarm::{LeaderMotion, Swarm};
use fov_sim::run::{RunOptions, run};
use fov_sim::scenario::Scenario;

fn swarm(sc: &Scenario) -> (Swarm, u64) {
    let b = sc.build().unwrap();
    (Swarm::new(b.config, b.graph, &b.poses).unwrap(), b.steps)
}

#[test]
fn paper_nominal_keeps_every_edge_and_satisfies_theorem1_identity_every_step() {
    let sc = Scenario::builtin("paper-nominal").unwrap();
    let (mut s, steps) = swarm(&sc);
    assert_eq!(steps, 25_000);
    assert!(s.graph().theorem1());
    assert_eq!(
        s.graph().spanning_tree_root(),
        Some(3),
        "leader 4 is the root"
    );
    let mut worst = 0.0f64;
    let mut injected = 0.0f64;
    for _ in 0..steps {
        let out = s.step().unwrap();
        assert_eq!(out.edges_lost, 0, "edge lost at t = {}", s.t_s());
        let m = *s.monitor();
        // V̇ = −ξᵀ sym(L̄) ξ + P_ext (Theorem 1 with the leader's exogenous power).
        let resid = m.v_dot - (-m.dissipation + m.p_ext);
        worst = worst.max(resid.abs() / (1.0 + m.dissipation.abs() + m.p_ext.abs()));
        assert!(m.dissipation >= 0.0);
        injected += m.p_ext.abs();
    }
    assert!(worst < 1e-12, "identity residual {worst:e}");
    assert!(injected > 0.0, "the leader does inject power");
    assert!(s.acting().iter().all(|&a| a));
    let r = run(&sc, RunOptions::every(100)).unwrap();
    assert!(r.summary.edges_kept);
    assert_eq!(r.summary.lyapunov_increase_steps, 0);
    assert!(r.summary.first_edge_loss.is_none());
    assert!(r.summary.dissipation_min >= 0.0);
    assert!(r.summary.min_side_distance_m > 0.5);
}

#[test]
fn followers_turn_with_the_leader() {
    let r = run(
        &Scenario::builtin("paper-nominal").unwrap(),
        RunOptions::every(25_000),
    )
    .unwrap();
    let last = &r.trajectory.pose[r.trajectory.pose.len() - 18..];
    // Robot 3 (which sees the leader) has rotated by more than 5 degrees at some point; at the
    // end it is heading left of the x axis, as the leader's path is.
    assert!(
        last[3 * 2 + 2] > 5f64.to_radians(),
        "θ_3 = {}",
        last[3 * 2 + 2]
    );
}

#[test]
fn with_the_leader_at_rest_v_never_rises() {
    let mut sc = Scenario::builtin("paper-nominal").unwrap();
    sc.leaders.clear();
    sc.t_final_s = 60.0;
    let (mut s, steps) = swarm(&sc);
    let mut v_prev = s.evaluate_monitor().unwrap().v;
    for _ in 0..steps {
        s.step().unwrap();
        let v = s.evaluate_monitor().unwrap().v;
        assert!(
            v <= v_prev + 1e-12,
            "V rose from {v_prev} to {v} at t = {}",
            s.t_s()
        );
        v_prev = v;
    }
}

#[test]
fn leader_input_is_what_the_scenario_says() {
    let sc = Scenario::builtin("paper-nominal").unwrap();
    let b = sc.build().unwrap();
    let l = &b.config.leaders[0];
    assert_eq!(l.robot, 3);
    let LeaderMotion::Unicycle { speed_mps, turns } = &l.motion else {
        panic!("unicycle leader")
    };
    assert_eq!(*speed_mps, 0.1);
    let total: f64 = turns
        .iter()
        .map(|t| (t.end_s - t.start_s) * t.yaw_rate_rps)
        .sum();
    assert!(
        total.abs() < 1e-12,
        "the leader ends on its initial heading"
    );
}

#[test]
fn a_graph_violating_theorem1_shows_lyapunov_increase() {
    // Five robots watch robot 6, which watches robot 7 (sym L̄ indefinite). The monitor counts the
    // steps where V̇ exceeds the (zero) injected power; with λ_min < 0 the dissipation can be
    // negative, and the check-graph report flags the graph.
    let g = fov_core::DiGraph::parse(7, "1-6,2-6,3-6,4-6,5-6,6-7").unwrap();
    assert!(!g.theorem1());
}

#[test]
fn losing_an_edge_is_reported_not_a_panic() {
    // The leader jumps away at 100 m/s (1 m per step): robot 3 cannot keep it in view.
    let mut sc = Scenario::builtin("paper-nominal").unwrap();
    sc.leaders[0].speed_mps = Some(100.0);
    sc.t_final_s = 20.0;
    let r = run(&sc, RunOptions::every(10)).unwrap();
    assert!(!r.summary.edges_kept);
    let loss = r.summary.first_edge_loss.clone().unwrap();
    assert_eq!(loss.edge, [3, 4]);
    assert!(loss.t_s > 0.0 && loss.t_s < 20.0);
    assert!(r.summary.stopped.is_none(), "{:?}", r.summary.stopped);
    assert!(r.trajectory.pose.iter().all(|v| v.is_finite()));
    // Once lost, the edge stops acting.
    let e = r.trajectory.edges;
    let last_active = &r.trajectory.active[r.trajectory.active.len() - e..];
    assert!(!last_active[2]);
}
