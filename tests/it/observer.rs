//! Faults and the resilient observer (paper §V) along whole runs, against closed forms.

use fov_sim::run::{RunOptions, RunResult, run};
use fov_sim::scenario::Scenario;
use std::f64::consts::PI;

fn run_with(name: &str, edit: impl FnOnce(&mut Scenario)) -> RunResult {
    let mut sc = Scenario::builtin(name).unwrap();
    edit(&mut sc);
    run(&sc, RunOptions::every(1)).unwrap()
}

/// (truth − estimate) on `axis` of robot `i` (0-based) at row `r`.
fn est_err(res: &RunResult, r: usize, i: usize, axis: usize) -> f64 {
    let n = res.trajectory.robots;
    res.trajectory.pose[(r * n + i) * 3 + axis] - res.trajectory.pose_estimate_at(r, i)[axis]
}

trait At {
    fn pose_estimate_at(&self, r: usize, i: usize) -> [f64; 2];
}
impl At for fov_sim::run::Trajectory {
    fn pose_estimate_at(&self, r: usize, i: usize) -> [f64; 2] {
        let k = (r * self.robots + i) * 2;
        [self.estimate[k], self.estimate[k + 1]]
    }
}

#[test]
fn paper_residual_of_robot_3_settles_to_offset_plus_attenuated_oscillation() {
    // RK4, so that the discrete filter does not bias the amplitude (Euler at dt = 0.01 s gives
    // 0.2295 instead of 0.2275).
    let res = run_with("paper", |sc| {
        sc.integrator = fov_sim::scenario::IntegratorKind::Rk4
    });
    let tr = &res.trajectory;
    let n = tr.robots;
    // With F2 = 2·I: ẽ_3 → 0.2/f (the ramp's rate through F2) + the actuator sine filtered by
    // 1/(s + f): amplitude 1.5/√(f² + 4π²).
    let want_offset = 0.2 / 2.0;
    let want_amp = 1.5 / (4.0 + 4.0 * PI * PI).sqrt();
    for axis in 0..2 {
        let vals: Vec<f64> = (0..tr.len())
            .filter(|&r| tr.t_s[r] >= 200.0)
            .map(|r| tr.e_tilde[(r * n + 2) * 2 + axis])
            .collect();
        let (lo, hi) = vals
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let offset = 0.5 * (lo + hi);
        let amp = 0.5 * (hi - lo);
        assert!(
            (offset - want_offset).abs() < 5e-4,
            "axis {axis}: offset {offset}"
        );
        assert!(
            (amp - want_amp).abs() < 5e-4,
            "axis {axis}: amplitude {amp} vs {want_amp}"
        );
    }
    assert!((want_amp - 0.227).abs() < 1e-3);
    assert!(res.summary.max_e_tilde_m > 0.3 && res.summary.max_e_tilde_m < 0.6);
    assert!(res.summary.edges_kept);
}

#[test]
fn paper_estimates_are_dead_reckoning_within_the_sine_integral() {
    // F1 = −F2 makes W = (F1 + F2)ẽ ≡ 0: dp̄/dt = ū, so p − p̄ = ∫ δ^u = (1.5/2π)(1 − cos 2πt) on
    // each axis of every follower, and 0 for the leader. RK4 integrates the fault to ~1e-9.
    let res = run_with("paper", |sc| {
        sc.integrator = fov_sim::scenario::IntegratorKind::Rk4;
        sc.t_final_s = 30.0;
    });
    let tr = &res.trajectory;
    let mut worst: f64 = 0.0;
    for r in 0..tr.len() {
        let t = tr.t_s[r];
        let bound = 1.5 / (2.0 * PI) * (1.0 - (2.0 * PI * t).cos());
        for i in 0..6 {
            for axis in 0..2 {
                let e = est_err(&res, r, i, axis);
                let want = if i == 3 { 0.0 } else { bound };
                worst = worst.max((e - want).abs());
                assert!(e.abs() <= 1.5 / PI + 1e-6, "|p − p̄| ≤ 0.478 m");
            }
        }
    }
    assert!(worst < 1e-6, "deviation from the closed form {worst:e}");
    assert!((res.summary.max_estimate_error_m - 1.5 / PI * 2f64.sqrt()).abs() < 1e-3);
}

#[test]
fn measurement_truth_and_estimate_are_kept_apart() {
    let res = run_with("paper", |sc| sc.t_final_s = 5.0);
    let tr = &res.trajectory;
    let n = tr.robots;
    let r = tr.len() - 1;
    let t = tr.t_s[r];
    // Robot 3's measurement carries the 0.2·t ramp on both axes; the others are exact.
    for i in 0..n {
        for axis in 0..2 {
            let p = tr.pose[(r * n + i) * 3 + axis];
            let m = tr.measured[(r * n + i) * 2 + axis];
            let want = if i == 2 { 0.2 * t } else { 0.0 };
            assert!((m - p - want).abs() < 1e-12);
        }
    }
    let csv = tr.observer_csv();
    assert!(csv.starts_with("t,px1,py1,mx1,my1,ex1,ey1,etx1,ety1,"));
    assert_eq!(csv.lines().count(), tr.len() + 1);
}

#[test]
fn paper_recipe_lets_the_true_position_drift_linearly() {
    // H∞ gains designed on A = I (F1 ≈ 1.563·I, F2 ≈ 3.225·I, F1 ≠ −F2) applied to the real
    // single integrators: δ̃ grows at 0.2(1 + f1/f2), and p − p̄ = ẽ − δ̃ follows it.
    let sc = Scenario::builtin("paper-seed-observer").unwrap();
    let b = sc.build().unwrap();
    let obs = b.config.observer.unwrap();
    let (f1, f2) = (obs.f1[(0, 0)], obs.f2[(0, 0)]);
    assert!(
        (f1 - 1.56298).abs() < 1e-3 && (f2 - 3.22459).abs() < 1e-3,
        "f1 {f1}, f2 {f2}"
    );
    let res = run(&sc, RunOptions::every(100)).unwrap();
    let tr = &res.trajectory;
    let row = |t: f64| tr.t_s.iter().position(|&x| (x - t).abs() < 1e-6).unwrap();
    let want = -0.2 * (1.0 + f1 / f2);
    for axis in 0..2 {
        let (r0, r1) = (row(100.0), row(250.0));
        let rate = (est_err(&res, r1, 2, axis) - est_err(&res, r0, 2, axis)) / 150.0;
        assert!(
            (rate - want).abs() < 1e-3,
            "axis {axis}: rate {rate} vs {want}"
        );
    }
    assert!(res.summary.max_estimate_error_m > 100.0);
    // The residual the paper plots stays small all along: the drift is invisible in it.
    assert!(res.summary.max_e_tilde_m < 0.6);
    assert!(!res.summary.edges_kept, "the real robot 3 loses the leader");
}

#[test]
fn reading_a_diverges_and_coincides_with_b_when_f1_is_minus_f2() {
    // Reading (a): the robot is driven by ū + W. With the paper's recipe (F1 ≻ 0) the residual
    // obeys ẽ̇ = +F1 ẽ + …: it grows without bound.
    let res = run_with("paper-seed-observer", |sc| {
        sc.observer.as_mut().unwrap().drive_with_w = true;
        sc.t_final_s = 40.0;
    });
    let grew = res.summary.max_e_tilde_m > 1e6 || res.summary.stopped.is_some();
    assert!(
        grew,
        "max ẽ {} stopped {:?}",
        res.summary.max_e_tilde_m, res.summary.stopped
    );
    // With F1 = −F2, W ≡ 0 and the two readings give the same run, bit for bit.
    let a = run_with("paper", |sc| {
        sc.observer.as_mut().unwrap().drive_with_w = true;
        sc.t_final_s = 20.0;
    });
    let b = run_with("paper", |sc| sc.t_final_s = 20.0);
    assert_eq!(a.trajectory.pose, b.trajectory.pose);
}

#[test]
fn a_constant_actuator_bias_drifts_the_estimate_without_bound() {
    // The unobservable direction: a constant δ^u integrates into p − p̄ at its own rate, while the
    // residual settles at δ^u/f, indistinguishable from a sensor ramp of rate δ^u.
    let res = run_with("paper-nominal", |sc| {
        sc.t_final_s = 50.0;
        sc.observer = Some(toml::from_str("gains = \"fixed\"\nf = 2.0").unwrap());
        sc.faults = vec![toml::from_str(
            "target = \"actuator\"\nrobots = [1]\naxes = \"x\"\nsignal = \"constant\"\nvalue = 0.05",
        )
        .unwrap()];
    });
    let r = res.trajectory.len() - 1;
    let drift = est_err(&res, r, 0, 0);
    assert!((drift - 0.05 * 50.0).abs() < 1e-6, "drift {drift}");
    let e_last = res.trajectory.e_tilde[(r * res.trajectory.robots) * 2];
    assert!((e_last - 0.05 / 2.0).abs() < 1e-9, "ẽ = {e_last}");
}

#[test]
fn seeded_noise_is_reproducible() {
    let noisy = |seed: u64| {
        run_with("paper-nominal", |sc| {
            sc.t_final_s = 5.0;
            sc.faults = vec![toml::from_str(&format!(
                "target = \"sensor\"\nrobots = [1, 2]\nsignal = \"noise\"\nstd_dev = 0.05\nseed = {seed}"
            ))
            .unwrap()];
        })
    };
    let (a, b, c) = (noisy(7), noisy(7), noisy(8));
    assert_eq!(a.trajectory.pose, b.trajectory.pose);
    assert_eq!(a.trajectory.measured, b.trajectory.measured);
    assert_ne!(a.trajectory.measured, c.trajectory.measured);
    let clean = run_with("paper-nominal", |sc| sc.t_final_s = 5.0);
    assert_ne!(
        a.trajectory.pose, clean.trajectory.pose,
        "the law reads the noisy measurement"
    );
}
