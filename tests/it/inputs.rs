//! Exogenous inputs changed during a run (what `fov.Sim` and `fov.gym` do): a leader's motion
//! and the fault list, through `Runner::swarm_mut`.

use fov_core::faults::{Axes, Fault, FaultTarget, Signal};
use fov_core::swarm::LeaderMotion;
use fov_sim::run::{RunOptions, Runner, run_built};
use fov_sim::scenario::Scenario;

fn runner(name: &str, t_final_s: f64) -> Runner {
    let mut sc = Scenario::builtin(name).unwrap();
    sc.t_final_s = t_final_s;
    Runner::new(sc.build().unwrap(), &RunOptions::every(1))
}

#[test]
fn a_runner_advanced_in_pieces_and_cloned_midway_equals_run_built() {
    let mut sc = Scenario::builtin("paper").unwrap();
    sc.t_final_s = 2.0;
    let built = sc.build().unwrap();
    let whole = run_built(&built, &RunOptions::every(3), &mut []).unwrap();
    let mut r = Runner::new(built, &RunOptions::every(3));
    for n in [1, 4, 17, 0, 1000] {
        r.advance(n, &mut []).unwrap();
    }
    let copy = r.clone();
    let pieces = r.finish(&mut []).unwrap();
    let cloned = copy.finish(&mut []).unwrap();
    for got in [&pieces, &cloned] {
        assert_eq!(got.trajectory.pose, whole.trajectory.pose);
        assert_eq!(got.trajectory.gains, whole.trajectory.gains);
        assert_eq!(got.trajectory.cost, whole.trajectory.cost);
        assert_eq!(got.trajectory.active, whole.trajectory.active);
        assert_eq!(got.summary.lyapunov_final, whole.summary.lyapunov_final);
    }
}

#[test]
fn set_leader_motion_drives_the_leader_and_refuses_followers() {
    let mut r = runner("paper-nominal", 10.0);
    let start = r.swarm().pose(3);
    let motion = LeaderMotion::Velocity {
        vx_mps: 0.5,
        vy_mps: -0.25,
        yaw_rate_rps: 0.1,
    };
    r.swarm_mut().set_leader_motion(3, motion).unwrap();
    r.advance(100, &mut []).unwrap();
    let moved = r.swarm().pose(3) - start;
    assert!((moved.x - 0.5).abs() < 1e-12 && (moved.y + 0.25).abs() < 1e-12);
    assert!((moved.z - 0.1).abs() < 1e-12);

    let e = r
        .swarm_mut()
        .set_leader_motion(
            1,
            LeaderMotion::Unicycle {
                speed_mps: 1.0,
                turns: vec![],
            },
        )
        .unwrap_err();
    assert_eq!(e.field, "robot");
    assert_eq!(e.found, "2");
    assert!(e.expected.contains("leaders: 4"), "{e}");
    assert!(r.swarm_mut().set_leader_motion(99, motion_nan()).is_err());
    let e = r
        .swarm_mut()
        .set_leader_motion(3, motion_nan())
        .unwrap_err();
    assert_eq!(e.field, "vy_mps");
    // Refused motions changed nothing.
    let before = r.swarm().pose(3);
    r.advance(10, &mut []).unwrap();
    assert!(((r.swarm().pose(3) - before).x - 0.05).abs() < 1e-12);
}

fn motion_nan() -> LeaderMotion {
    LeaderMotion::Velocity {
        vx_mps: 0.0,
        vy_mps: f64::NAN,
        yaw_rate_rps: 0.0,
    }
}

#[test]
fn set_faults_applies_from_the_next_step_and_validates() {
    let mut r = runner("paper-nominal", 10.0);
    let start = r.swarm().pose(3);
    let push = Fault {
        target: FaultTarget::Actuator,
        robot: 3,
        axes: Axes::Y,
        signal: Signal::Constant { value: 0.3 },
        start_s: 0.0,
        end_s: f64::INFINITY,
    };
    r.swarm_mut().set_faults(vec![push]).unwrap();
    r.advance(100, &mut []).unwrap();
    // The unicycle leader moves at 0.1 m/s along x; the fault adds 0.3 m/s along y.
    let moved = r.swarm().pose(3) - start;
    assert!((moved.x - 0.1).abs() < 1e-12 && (moved.y - 0.3).abs() < 1e-12);

    let sensor = Fault {
        target: FaultTarget::Sensor,
        axes: Axes::X,
        signal: Signal::Constant { value: 0.5 },
        ..push
    };
    r.swarm_mut().set_faults(vec![sensor]).unwrap();
    assert!((r.swarm().measured(3).x - r.swarm().pose(3).x - 0.5).abs() < 1e-12);

    let bad = Fault { robot: 6, ..push };
    let e = r.swarm_mut().set_faults(vec![sensor, bad]).unwrap_err();
    assert_eq!(e.field, "faults[1].robot");
    // Still the sensor fault only.
    assert!((r.swarm().measured(3).x - r.swarm().pose(3).x - 0.5).abs() < 1e-12);
}
