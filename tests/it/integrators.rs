//! Euler and RK4 agree and converge at their orders.

use fov_sim::run::{RunOptions, run};
use fov_sim::scenario::Scenario;

fn final_pose(integrator: &str, dt: f64) -> Vec<f64> {
    let mut sc = Scenario::builtin("paper-nominal").unwrap();
    sc.integrator = serde_json::from_value(serde_json::json!(integrator)).unwrap();
    sc.dt_s = dt;
    sc.t_final_s = 5.0;
    let r = run(&sc, RunOptions::every(1_000_000)).unwrap();
    let p = &r.trajectory.pose;
    p[p.len() - 18..].to_vec()
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn rk4_is_fourth_order_and_euler_first_order() {
    let reference = final_pose("rk4", 0.0025);
    let e_rk4_coarse = dist(&final_pose("rk4", 0.04), &reference);
    let e_rk4_fine = dist(&final_pose("rk4", 0.02), &reference);
    let ratio = e_rk4_coarse / e_rk4_fine;
    assert!(
        ratio > 10.0 && ratio < 24.0,
        "RK4 error ratio {ratio} (expected ~16)"
    );
    let e_eu_coarse = dist(&final_pose("euler", 0.02), &reference);
    let e_eu_fine = dist(&final_pose("euler", 0.01), &reference);
    let ratio = e_eu_coarse / e_eu_fine;
    assert!(
        ratio > 1.7 && ratio < 2.3,
        "Euler error ratio {ratio} (expected ~2)"
    );
}
