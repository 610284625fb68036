//! The fault and attack detector split by robot ([`fov_core::robot::RobotDetector`]): each
//! robot runs its part from its own sample and its neighbours' messages, and the robots'
//! alarms together are the swarm's detector's, every field bit for bit, while the trajectory
//! stays the swarm's.

use fov_core::detector::{Alarm, AlarmKind};
use fov_core::robot::{LocalSplit, SplitError, World};
use fov_core::swarm::{Integrator, Reaction, ReactionKind, Swarm, SwarmConfig};
use fov_sim::scenario::Scenario;

/// Every field of an alarm, the reals as their bits (hexadecimal).
fn bits(a: &Alarm) -> String {
    format!(
        "t {:x} robot {} {} edge {:?} isolated {} S {:x} thr {:x} r ({:x}, {:x}) fired {} mask {:b} motion {}",
        a.t_s.to_bits(),
        a.robot,
        a.kind.name(),
        a.edge,
        a.isolated,
        a.statistic.to_bits(),
        a.threshold.to_bits(),
        a.residual_m.x.to_bits(),
        a.residual_m.y.to_bits(),
        a.edges_fired,
        a.incident_fired,
        a.motion_fired,
    )
}

/// Steps the swarm and the split of `name` (a built-in's name or a scenario's TOML) side by
/// side, the states compared in every bit after every step, and returns the swarm's alarms
/// after checking that the robots' alarms together are the same, field by field.
fn same_alarms(name: &str, steps: u64, edit: impl Fn(&mut SwarmConfig)) -> Vec<Alarm> {
    let sc = match Scenario::builtin(name) {
        Ok(sc) => sc,
        Err(_) => Scenario::from_toml_str(name, "test").unwrap(),
    };
    let mut b = sc.build().unwrap();
    edit(&mut b.config);
    assert!(b.config.detector.is_some(), "the scenario has a detector");
    let mut swarm = Swarm::new(b.config.clone(), b.graph.clone(), &b.poses).unwrap();
    let mut split = LocalSplit::new(b.config, b.graph, &b.poses).unwrap();
    for k in 0..steps {
        swarm.step().unwrap();
        split.step().unwrap();
        let (a, s) = (split.state(), swarm.state());
        let differs = (0..a.len()).find(|&q| a[q].to_bits() != s[q].to_bits());
        assert_eq!(differs, None, "the state after step {k}");
    }
    let det = swarm.detector().unwrap();
    for r in split.robots() {
        assert_eq!(
            r.detector().unwrap().windows(),
            det.windows(),
            "robot {}",
            r.id()
        );
    }
    let (ours, theirs) = (split.alarms(), det.alarms());
    let ours: Vec<_> = ours.iter().map(bits).collect();
    let theirs_bits: Vec<_> = theirs.iter().map(bits).collect();
    assert_eq!(ours, theirs_bits);
    // Each robot raises the alarms that name it (camera alarms name the edge's tail).
    for r in split.robots() {
        assert!(r.alarms().iter().all(|a| a.robot == r.id()));
    }
    if let Some(reactions) = swarm.reactions() {
        let record = |r: &Reaction| {
            format!(
                "robot {} edge {:?} {} from {:x} to {:?}",
                r.robot,
                r.edge,
                r.kind.name(),
                r.t_start_s.to_bits(),
                r.t_end_s.map(f64::to_bits)
            )
        };
        let ours: Vec<_> = split.reactions().iter().map(record).collect();
        let theirs: Vec<_> = reactions.records().iter().map(record).collect();
        assert_eq!(ours, theirs, "the reactions");
    }
    theirs.to_vec()
}

/// The swarm's reactions after `steps` of `name` (after [`same_alarms`] checked the split's
/// trajectory, alarms and reactions against them).
fn same_reactions(name: &str, steps: u64) -> Vec<Reaction> {
    same_alarms(name, steps, |_| {});
    let b = Scenario::from_toml_str(name, "test")
        .unwrap()
        .build()
        .unwrap();
    let mut swarm = Swarm::new(b.config, b.graph, &b.poses).unwrap();
    for _ in 0..steps {
        swarm.step().unwrap();
    }
    swarm.reactions().unwrap().records().to_vec()
}

fn kinds(alarms: &[Alarm]) -> Vec<&'static str> {
    let mut k: Vec<_> = alarms.iter().map(|a| a.kind.name()).collect();
    k.sort_unstable();
    k.dedup();
    k
}

#[test]
fn the_split_detector_of_paper_detector_raises_the_swarms_alarms_bit_for_bit() {
    // The whole 250 s: the sensor attack on robot 3 and the actuator faults of the followers.
    let alarms = same_alarms("paper-detector", 25_000, |_| {});
    assert_eq!(kinds(&alarms), ["actuator", "sensor"]);
    assert!(
        alarms
            .iter()
            .any(|a| a.kind == AlarmKind::Sensor && a.robot == 2 && a.incident_fired != 0)
    );
    let rk4 = |c: &mut SwarmConfig| c.integrator = Integrator::Rk4;
    let alarms = same_alarms("paper-detector", 3_000, rk4);
    assert!(!alarms.is_empty());
}

/// `paper-detector` under relative sensing with measurement noise on every sensor and camera,
/// a camera spoofed from 10 s and a camera offset between 10 s and 20 s, with `noise` given or
/// estimated.
fn relative(noise: &str, spoofed: [usize; 2]) -> String {
    let text = fov_sim::scenario::builtin_text("paper-detector").unwrap();
    let (head, tail) = text.split_once("[adaptive]").unwrap();
    // The paper's faults stay out: noise and the camera faults only.
    let head = &head[..head.find("[[faults]]").unwrap()];
    format!(
        r#"{head}
[[faults]]
target = "sensor"
robots = [1, 2, 3, 4, 5, 6]
signal = "noise"
std_dev = 0.01
seed = 11

[[faults]]
target = "camera"
edges = [[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]]
signal = "noise"
std_dev = 0.01
seed = 12

[[faults]]
target = "camera"
edges = [[{a}, {b}]]
signal = "spoof"
rate_mps = 0.05
start_s = 10.0

[[faults]]
target = "camera"
edges = [[5, 1]]
signal = "constant"
axes = "y"
value = 0.3
start_s = 10.0
end_s = 20.0

[sensing]
model = "relative"

[adaptive]{tail}noise = "{noise}"
"#,
        a = spoofed[0],
        b = spoofed[1],
    )
}

#[test]
fn the_split_detector_under_relative_sensing_raises_the_swarms_camera_alarms_bit_for_bit() {
    for noise in ["given", "estimated"] {
        let alarms = same_alarms(&relative(noise, [2, 3]), 4_000, |_| {});
        let cameras: Vec<_> = alarms
            .iter()
            .filter(|a| a.kind == AlarmKind::Camera)
            .map(|a| a.edge)
            .collect();
        assert!(
            cameras.contains(&Some(1)),
            "{noise}: the spoofed 2-3 {alarms:?}"
        );
        assert!(
            cameras.contains(&Some(3)),
            "{noise}: the offset 5-1 {alarms:?}"
        );
    }
    // Absolute sensing: the detector reads the cameras the law does not.
    let absolute =
        relative("given", [3, 4]).replace("model = \"relative\"", "model = \"absolute\"");
    let alarms = same_alarms(&absolute, 3_000, |_| {});
    assert!(
        alarms
            .iter()
            .any(|a| a.kind == AlarmKind::Camera && a.edge == Some(2))
    );
}

/// A cross-linked lattice of 9 (robots with two out-neighbours and two in-neighbours), a
/// sensor ramp on robot 5 (two out-edges, two in-edges), a camera offset on the edge 4-7, an
/// actuator step on robot 8, the detector.
fn lattice(sensing: &str) -> String {
    format!(
        r#"
name = "lattice"
dt_s = 0.01
t_final_s = 30.0

[formation]
kind = "lattice"
robots = 9
spacing_m = 3.85
rows = 3
cross_links = true

[[faults]]
target = "sensor"
robots = [5]
signal = "ramp"
slope_per_s = 0.05
start_s = 5.0

[[faults]]
target = "actuator"
robots = [8]
signal = "step"
value = 0.2
start_s = 12.0

[[faults]]
target = "camera"
edges = [[4, 7]]
signal = "constant"
value = 0.2
start_s = 3.0

[adaptive]
mode = "regularized"

[observer]
gains = "fixed"
f = 2.0

[sensing]
model = "{sensing}"

[detector]
window_s = 0.5
false_alarms_per_hour = 0.01
sensor_sigma_m = 0.01
camera_sigma_m = 0.01
"#
    )
}

#[test]
fn the_split_detector_of_a_lattice_isolates_as_the_swarm_does() {
    for sensing in ["absolute", "relative"] {
        let alarms = same_alarms(&lattice(sensing), 2_500, |_| {});
        assert_eq!(
            kinds(&alarms),
            ["actuator", "camera", "sensor"],
            "{sensing}"
        );
        // Both ends of 4-7 have a quiet edge besides it: the head's answer makes it isolated.
        let camera = alarms.iter().find(|a| a.kind == AlarmKind::Camera).unwrap();
        assert_eq!((camera.robot, camera.isolated), (3, true), "{sensing}");
        // Robot 5's sensor: its two out-edges and the two in-edges from robots 1 and 2.
        let sensor = alarms.iter().find(|a| a.kind == AlarmKind::Sensor).unwrap();
        assert_eq!(
            (sensor.robot, sensor.incident_fired),
            (4, 0b1111),
            "{sensing}"
        );
    }
}

#[test]
fn the_split_reacts_to_the_alarms_as_the_swarm_does() {
    // A spoofed first edge (2-3) read in its broadcast form from about 11 s on, which changes
    // the trajectory; a camera offset on 5-1 whose reaction ends after its hold.
    let spoof = format!("{}\n[reaction]\nhold_s = 4.0\n", relative("given", [2, 3]));
    let r = same_reactions(&spoof, 6_000);
    let on = |e: usize| r.iter().find(|x| x.edge == Some(e)).copied();
    let (a, b) = (on(1).unwrap(), on(3).unwrap());
    assert_eq!(
        (a.robot, a.kind, a.t_end_s),
        (1, ReactionKind::Broadcast, None),
        "{r:?}"
    );
    assert_eq!((b.robot, b.kind), (4, ReactionKind::Broadcast), "{r:?}");
    assert!(
        b.t_end_s.is_some(),
        "the offset ends at 20 s, its reaction after: {r:?}"
    );
    // The spoofed leaf edge 6-5, with estimated noise.
    let leaf = format!("{}\n[reaction]\n", relative("estimated", [6, 5]));
    let r = same_reactions(&leaf, 4_000);
    assert!(r.iter().any(|x| x.edge == Some(4)), "{r:?}");
    // A sensor fault (robot 5 of the lattice): nobody uses its broadcasts; a camera fault
    // elsewhere read in its broadcast form.
    let lattice = format!("{}\n[reaction]\n", lattice("relative"));
    let r = same_reactions(&lattice, 2_500);
    assert!(
        r.iter()
            .any(|x| x.kind == ReactionKind::Distrust && x.robot == 4),
        "{r:?}"
    );
    assert!(
        r.iter()
            .any(|x| x.kind == ReactionKind::Broadcast && x.robot == 3),
        "{r:?}"
    );
}

#[test]
fn the_split_refuses_a_detector_over_a_network_and_reactions_without_one_naming_the_field() {
    let mut b = Scenario::builtin("paper-detector")
        .unwrap()
        .build()
        .unwrap();
    b.config.network = Some(fov_core::swarm::NetworkConfig::ideal(b.config.dt_s));
    let err = LocalSplit::new(b.config, b.graph, &b.poses).unwrap_err();
    assert_eq!(err.field, "network", "{err}");
    // Reactions without a detector, as the swarm refuses them.
    let mut b = Scenario::builtin("paper-relative")
        .unwrap()
        .build()
        .unwrap();
    b.config.reaction = Some(fov_core::swarm::ReactionConfig::default());
    let err = LocalSplit::new(b.config, b.graph, &b.poses).unwrap_err();
    assert_eq!(err.field, "reaction", "{err}");
}

#[test]
fn detector_messages_out_of_turn_are_refused_naming_what_was_expected() {
    use fov_core::robot::{Command, RobotController};
    let b = Scenario::builtin("paper-detector")
        .unwrap()
        .build()
        .unwrap();
    let n = b.graph.robots();
    let mut world = World::new(b.config.clone(), b.graph.clone(), &b.poses).unwrap();
    assert_eq!(
        world.detector_sample(0),
        None,
        "no sample before the first step"
    );
    let m0 = world.measurement(0);
    let mut c0 = RobotController::new(b.config.clone(), b.graph.clone(), 0, &m0).unwrap();
    // One step of the world with every command zero.
    for i in 0..n {
        let _ = world.measurement(i);
        let c = Command {
            robot: i,
            step: 0,
            stage: 0,
            velocity_mps: nalgebra::Vector2::zeros(),
            yaw_rate_rps: 0.0,
            observer_drive_mps: None,
        };
        world.command(&c).unwrap();
    }
    world.finish_stage().unwrap();
    let s = world.detector_sample(0).unwrap();
    assert_eq!((s.robot, s.step, s.camera_m.len()), (0, 0, 1));
    let det = c0.detector_mut().unwrap();
    // Edge residuals before the sample.
    let err = det.edge_tests().unwrap_err();
    assert!(matches!(err, SplitError::Protocol { .. }), "{err}");
    let mut wrong = s.clone();
    wrong.robot = 1;
    let err = det.sample(&wrong).unwrap_err();
    assert!(err.to_string().contains("its own detector sample"), "{err}");
    det.sample(&s).unwrap();
    // Robot 1 sees robot 2: no residuals before robot 2's position.
    let err = det.edge_tests().unwrap_err();
    assert!(
        err.to_string().contains("robot 2's detector position"),
        "{err}"
    );
    let err = det.sample(&s).unwrap_err().to_string();
    assert_eq!(
        err,
        "robot 1: expected what its edge residuals (its heads' detector positions) of step 0 takes, found a detector sample of step 0"
    );
}
