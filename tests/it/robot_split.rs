//! The closed loop split by robot ([`fov_core::robot`]): a world and one controller per robot,
//! exchanging their messages through in-memory queues, give the swarm's state bit for bit.

use fov_core::robot::LocalSplit;
use fov_core::swarm::{Integrator, Swarm, SwarmConfig};
use fov_sim::scenario::Scenario;

/// The first step (0-based) after which the split's state differs from the swarm's in any
/// bit, with the index of the first entry that differs; `None` when all `steps` agree.
fn first_difference(
    name: &str, // a built-in's name or a scenario's TOML
    steps: u64,
    edit: impl Fn(&mut SwarmConfig),
) -> Option<(u64, usize)> {
    let sc = match Scenario::builtin(name) {
        Ok(sc) => sc,
        Err(_) => Scenario::from_toml_str(name, "test").unwrap(),
    };
    let mut b = sc.build().unwrap();
    edit(&mut b.config);
    let mut swarm = Swarm::new(b.config.clone(), b.graph.clone(), &b.poses).unwrap();
    let mut split = LocalSplit::new(b.config, b.graph, &b.poses).unwrap();
    assert_eq!(split.state(), swarm.state(), "initial states");
    let start = swarm.state().to_vec();
    for k in 0..steps {
        swarm.step().unwrap();
        split.step().unwrap();
        let (a, b) = (split.state(), swarm.state());
        assert_eq!(a.len(), b.len());
        if let Some(q) = (0..a.len()).find(|&q| a[q].to_bits() != b[q].to_bits()) {
            return Some((k, q));
        }
    }
    assert_eq!(split.world().steps(), steps);
    let moved = (0..start.len())
        .filter(|&q| start[q] != swarm.state()[q])
        .count();
    assert!(
        moved > start.len() / 2,
        "the swarm moved ({moved} entries changed)"
    );
    None
}

/// Steps compared per scenario: the paper's whole run of 250 s (both of the leader's turns).
const STEPS: u64 = 25_000;

#[test]
fn the_split_of_paper_nominal_is_the_swarm_bit_for_bit() {
    assert_eq!(first_difference("paper-nominal", STEPS, |_| {}), None);
}

#[test]
fn the_split_of_paper_nominal_with_rk4_is_the_swarm_bit_for_bit() {
    let rk4 = |c: &mut SwarmConfig| c.integrator = Integrator::Rk4;
    assert_eq!(first_difference("paper-nominal", STEPS, rk4), None);
}

#[test]
fn the_split_of_paper_is_the_swarm_bit_for_bit() {
    // Adaptive gains, the observer, a sensor attack and actuator faults.
    assert_eq!(first_difference("paper", STEPS, |_| {}), None);
}

#[test]
fn the_split_of_paper_relative_is_the_swarm_bit_for_bit() {
    // The law reads the cameras' z_ij; adaptive gains and the observer run.
    assert_eq!(first_difference("paper-relative", STEPS, |_| {}), None);
}

#[test]
fn the_split_of_paper_detector_and_of_paper_with_rk4_is_the_swarm_bit_for_bit() {
    // The detector observes and never acts: the split runs it and keeps the trajectory
    // (its alarms: robot_split_detector.rs).
    assert_eq!(first_difference("paper-detector", 2_000, |_| {}), None);
    let rk4 = |c: &mut SwarmConfig| c.integrator = Integrator::Rk4;
    assert_eq!(first_difference("paper", 2_000, rk4), None);
    assert_eq!(first_difference("paper-relative", 2_000, rk4), None);
}

/// A lattice of 3 rows of 3 linked toward one leader: robots with two out-neighbours, and
/// robots seen by robots both below and above them, so that the adaptive law's sums at a robot
/// mix its own terms with its tails' on both sides; faults of both kinds, the observer.
fn lattice(sensing: &str, mode: &str) -> String {
    format!(
        r#"
name = "lattice"
dt_s = 0.01
t_final_s = 20.0

[formation]
kind = "lattice"
robots = 9
spacing_m = 3.85
rows = 3
cross_links = true

[[faults]]
target = "sensor"
robots = [2, 7]
signal = "ramp"
slope_per_s = 0.05

[[faults]]
target = "actuator"
robots = [1, 5, 8]
signal = "sine"
amplitude = 0.5
frequency_hz = 0.5

[adaptive]
mode = "{mode}"

[observer]
gains = "fixed"
f = 2.0

[sensing]
model = "{sensing}"
"#
    )
}

/// The diamond of `adaptive-diamond` numbered so that robot 3 (1-based) is seen by robot 2
/// below it and robot 4 above it, and sees robot 5, the leader; robot 1 sees two robots:
/// robot 3's sums of the adaptive law take its tails' terms on both sides of its own.
fn diamond(sensing: &str, mode: &str) -> String {
    format!(
        r#"
name = "diamond"
dt_s = 0.01
t_final_s = 20.0
edges = [[1, 2], [1, 4], [2, 3], [4, 3], [3, 5]]

[[robots]]
position_m = [0.0, 0.0]
heading_rad = 0.0

[[robots]]
position_m = [3.0, 1.0]
heading_rad = 0.1

[[robots]]
position_m = [6.0, 0.0]
heading_rad = 0.0

[[robots]]
position_m = [3.5, -1.2]
heading_rad = -0.1

[[robots]]
position_m = [9.0, 0.2]
heading_rad = 0.0

[[leaders]]
robot = 5
motion = "velocity"
velocity = [0.1, 0.0, 0.05]

[[faults]]
target = "sensor"
robots = [2]
signal = "ramp"
slope_per_s = 0.02

[[faults]]
target = "actuator"
robots = [1, 4]
signal = "sine"
amplitude = 0.3
frequency_hz = 0.5

[adaptive]
mode = "{mode}"

[observer]
gains = "fixed"
f = 2.0

[sensing]
model = "{sensing}"
"#
    )
}

#[test]
fn the_split_of_swarms_with_several_neighbours_is_the_swarm_bit_for_bit() {
    let rk4 = |c: &mut SwarmConfig| c.integrator = Integrator::Rk4;
    for sensing in ["absolute", "relative"] {
        for mode in ["regularized", "paper", "off"] {
            for (name, sc) in [
                ("lattice", lattice(sensing, mode)),
                ("diamond", diamond(sensing, mode)),
            ] {
                assert_eq!(
                    first_difference(&sc, 2_000, |_| {}),
                    None,
                    "{name} {sensing} {mode}"
                );
                assert_eq!(
                    first_difference(&sc, 500, rk4),
                    None,
                    "{name} {sensing} {mode} rk4"
                );
            }
        }
    }
}

#[test]
fn what_the_split_does_not_carry_is_refused_naming_the_field() {
    for (name, field) in [("matlab-n3", "compat."), ("paper-nominal", "kernel")] {
        let mut b = Scenario::builtin(name).unwrap().build().unwrap();
        if name == "paper-nominal" {
            b.config.kernel = fov_core::swarm::Kernel::Fast;
        }
        let err = LocalSplit::new(b.config, b.graph, &b.poses).unwrap_err();
        assert!(err.to_string().contains(field), "{name}: {err}");
    }
}

#[test]
fn messages_out_of_turn_are_refused_naming_what_was_expected() {
    use fov_core::robot::{Command, RobotController, SplitError, World};
    let b = Scenario::builtin("paper").unwrap().build().unwrap();
    let mut world = World::new(b.config.clone(), b.graph.clone(), &b.poses).unwrap();
    let m0 = world.measurement(0);
    // A controller from another robot's first measurement.
    let err = RobotController::new(b.config.clone(), b.graph.clone(), 1, &m0).unwrap_err();
    assert!(
        err.to_string()
            .contains("robot 2's measurement of step 0 stage 0"),
        "{err}"
    );
    let mut c0 = RobotController::new(b.config.clone(), b.graph.clone(), 0, &m0).unwrap();
    // A command before the measurement.
    let err = c0.command().unwrap_err();
    assert!(matches!(err, SplitError::Protocol { .. }), "{err}");
    // Robot 1 sees robot 2: no command before robot 2's position.
    c0.measure(m0.clone()).unwrap();
    let err = c0.command().unwrap_err();
    assert!(err.to_string().contains("robot 2's position"), "{err}");
    // The same measurement twice.
    let err = c0.measure(m0).unwrap_err().to_string();
    let want = "robot 1: expected what its command (its heads' positions) of step 0 stage 0 takes, found a measurement of step 0 stage 0";
    assert_eq!(err, want);
    // The world: a command of another stage, twice the same robot, a stage's end too early.
    let cmd = |robot, step| Command {
        robot,
        step,
        stage: 0,
        velocity_mps: nalgebra::Vector2::zeros(),
        yaw_rate_rps: 0.0,
        observer_drive_mps: None,
    };
    let err = world.command(&cmd(0, 3)).unwrap_err();
    assert!(
        err.to_string().contains("commands of step 0 stage 0"),
        "{err}"
    );
    world.command(&cmd(0, 0)).unwrap();
    let err = world.command(&cmd(0, 0)).unwrap_err();
    assert!(err.to_string().contains("a command of robot 1"), "{err}");
    let err = world.command(&cmd(6, 0)).unwrap_err();
    assert!(err.to_string().contains("robots 1 to 6"), "{err}");
    let err = world.finish_stage().unwrap_err();
    assert!(err.to_string().contains("none from robot 2"), "{err}");
}
