//! Relative sensing, camera faults and the detector, end to end through the scenario layer.

use fov_core::Fov;
use fov_core::body;
use fov_core::detector::{AlarmKind, Detector};
use fov_core::faults::{Axes, CameraEffect, CameraFault, Fault, FaultTarget, Signal};
use fov_core::formation;
use fov_core::geometry::heading;
use fov_core::swarm::{Leader, LeaderMotion, Sensing, Swarm, SwarmConfig};
use fov_sim::Scenario;
use fov_sim::run::{RunOptions, run_built};

fn paper_nominal(
    sensing: Sensing,
) -> (SwarmConfig, fov_core::DiGraph, Vec<nalgebra::Vector3<f64>>) {
    let b = Scenario::builtin("paper-nominal").unwrap().build().unwrap();
    (
        SwarmConfig {
            sensing,
            ..b.config
        },
        b.graph,
        b.poses,
    )
}

/// Without camera faults, relative sensing is the absolute law fed with true positions: the
/// trajectories agree to rounding over the whole run, and the monitor's identity
/// V̇ = −ξᵀ sym(L̄) ξ + P_ext holds at every step.
#[test]
fn relative_sensing_without_camera_faults_is_the_true_position_law() {
    let (abs_cfg, g, poses) = paper_nominal(Sensing::Absolute);
    let (rel_cfg, _, _) = paper_nominal(Sensing::Relative);
    let mut a = Swarm::new(abs_cfg, g.clone(), &poses).unwrap();
    let mut r = Swarm::new(rel_cfg, g, &poses).unwrap();
    assert_eq!(r.config().sensing, Sensing::Relative);
    let mut worst = 0.0f64;
    // Past the leader's first turn at 60 s: before it every robot stays on the x axis with
    // θ = 0, where R(θ) = I and both forms agree bit for bit.
    for _ in 0..9_000 {
        a.step().unwrap();
        r.step().unwrap();
        for (x, y) in a.state().iter().zip(r.state()) {
            worst = worst.max((x - y).abs());
        }
        let m = r.monitor();
        let resid = m.v_dot - (-m.dissipation + m.p_ext);
        assert!(
            resid.abs() <= 1e-9 * (1.0 + m.v_dot.abs() + m.dissipation.abs()),
            "V̇ identity off by {resid} at t = {}",
            r.t_s()
        );
    }
    assert!(worst < 1e-9, "relative and absolute differ by {worst} m");
    assert!(
        worst > 0.0,
        "the two forms are computed differently, not copied"
    );
}

/// With relative sensing the law never reads p̂: a sensor attack leaves the trajectory
/// unchanged bit for bit (the observer still runs on p̂, but nothing reads it back).
#[test]
fn relative_sensing_is_blind_to_sensor_attacks() {
    let b = Scenario::builtin("paper-relative")
        .unwrap()
        .build()
        .unwrap();
    let clean: Vec<Fault> = b
        .config
        .faults
        .iter()
        .copied()
        .filter(|f| f.target != FaultTarget::Sensor)
        .collect();
    assert!(clean.len() < b.config.faults.len());
    let mut attacked = Swarm::new(b.config.clone(), b.graph.clone(), &b.poses).unwrap();
    let mut honest = Swarm::new(
        SwarmConfig {
            faults: clean,
            ..b.config.clone()
        },
        b.graph.clone(),
        &b.poses,
    )
    .unwrap();
    for _ in 0..3_000 {
        attacked.step().unwrap();
        honest.step().unwrap();
        for i in 0..b.graph.robots() {
            assert_eq!(attacked.pose(i), honest.pose(i));
        }
    }
    // ... while the same attack with absolute sensing moves the robots.
    let mut abs = Swarm::new(
        SwarmConfig {
            sensing: Sensing::Absolute,
            ..b.config.clone()
        },
        b.graph.clone(),
        &b.poses,
    )
    .unwrap();
    for _ in 0..3_000 {
        abs.step().unwrap();
    }
    assert!((abs.pose(2) - attacked.pose(2)).norm() > 1e-3);
}

/// The paper's faults and a constant actuator bias of 0.5 m/s on robot 2: absolute sensing loses
/// an edge, relative sensing keeps every edge (docs/model.md §7).
#[test]
fn relative_sensing_keeps_the_topology_under_an_actuator_bias() {
    for (model, keeps) in [("absolute", false), ("relative", true)] {
        let mut sc = Scenario::builtin("paper").unwrap();
        sc.t_final_s = 60.0;
        sc.faults.push(
            toml::from_str(
                "target = \"actuator\"\nrobots = [2]\nsignal = \"constant\"\nvalue = 0.5\n",
            )
            .unwrap(),
        );
        sc.sensing = Some(toml::from_str(&format!("model = \"{model}\"")).unwrap());
        let r = run_built(&sc.build().unwrap(), &RunOptions::every(0), &mut []).unwrap();
        assert_eq!(
            r.summary.edges_kept, keeps,
            "{model}: {:?}",
            r.summary.first_edge_loss
        );
    }
}

fn chain_with(camera: Vec<CameraFault>, faults: Vec<Fault>, steps: usize) -> Swarm {
    let fov = Fov::default();
    let f = formation::chain(6, 3.85, &fov, 0.5).unwrap();
    let cfg = SwarmConfig {
        sensing: Sensing::Relative,
        leaders: vec![Leader {
            robot: f.leaders[0],
            motion: LeaderMotion::Velocity {
                vx_mps: 0.1,
                vy_mps: 0.0,
                yaw_rate_rps: 0.0,
            },
        }],
        camera_faults: camera,
        faults,
        detector: Some(Default::default()),
        ..SwarmConfig::default()
    };
    let mut s = Swarm::new(cfg, f.graph(), &f.poses).unwrap();
    for _ in 0..steps {
        s.step().unwrap();
    }
    s
}

/// A dropout window silences the edge for exactly its window; spoofing moves the perceived head
/// along the inward normal of the side nearest to the true head.
#[test]
fn dropout_and_spoofing_act_on_the_measurement() {
    let drop = CameraFault {
        tail: 1,
        head: 2,
        axes: Axes::Both,
        effect: CameraEffect::Dropout,
        start_s: 1.0,
        end_s: 2.0,
    };
    let s = chain_with(vec![drop], vec![], 150);
    let e = s.graph().edge_index(1, 2).unwrap();
    assert!(
        !s.acting()[e],
        "inside the dropout window the edge does not act"
    );
    assert!(s.acting()[s.graph().edge_index(0, 1).unwrap()]);
    let s = chain_with(vec![drop], vec![], 250);
    assert!(s.acting()[e], "after the window it acts again");

    let spoof = CameraFault {
        effect: CameraEffect::Spoof {
            rate_mps: 0.5,
            max_m: 0.4,
        },
        start_s: 0.0,
        end_s: f64::INFINITY,
        ..drop
    };
    let s = chain_with(vec![spoof], vec![], 0);
    let d = s.dynamics();
    let x = s.state();
    let h = heading(x[5]); // θ of robot 2 (0-based 1)
    let z_true = body::body_from_world(h, nalgebra::Vector2::new(x[6] - x[3], x[7] - x[4]));
    let fov = Fov::default();
    let k = body::nearest_side(&fov, &z_true);
    for (t, push) in [(0.4, 0.2), (2.0, 0.4)] {
        let z = d.measurement(e, t, x, h).unwrap();
        let moved = z_true - z;
        assert!(
            (moved.norm() - push).abs() < 1e-12,
            "push {} at t = {t}",
            moved.norm()
        );
        assert!((moved.normalize() - body::body_normals(&fov)[k]).norm() < 1e-12);
        // The perceived head is closer to that side.
        assert!(body::side_distances(&fov, &z)[k] < body::side_distances(&fov, &z_true)[k]);
    }
}

/// The detector on a chain 1 → 2 → ... → 6 (leader 6): no alarm without faults; a sensor drift on
/// robot 3 (two measured edges) is isolated as a sensor fault on robot 3; a camera bias on 3 → 4
/// as that camera; an actuator bias on robot 2 as that actuator.
#[test]
fn the_detector_isolates_single_faults() {
    let quiet = chain_with(vec![], vec![], 1_000);
    let det = quiet.detector().unwrap();
    assert_eq!(det.windows(), 10);
    assert!(det.alarms().is_empty(), "{:?}", det.alarms());

    let ramp = Fault {
        target: FaultTarget::Sensor,
        robot: 2,
        axes: Axes::Both,
        signal: Signal::Ramp { slope_per_s: 0.2 },
        start_s: 2.0,
        end_s: f64::INFINITY,
    };
    let s = chain_with(vec![], vec![ramp], 1_000);
    let a = s.detector().unwrap().alarms();
    assert_eq!(a.len(), 1, "{a:?}");
    assert_eq!(
        (a[0].kind, a[0].robot, a[0].isolated),
        (AlarmKind::Sensor, 2, true)
    );
    assert!(a[0].t_s > 2.0 && a[0].t_s <= 4.0, "raised at {}", a[0].t_s);
    assert_eq!(a[0].edges_fired, 2);

    let bias = CameraFault {
        tail: 2,
        head: 3,
        axes: Axes::Y,
        effect: CameraEffect::Offset(Signal::Constant { value: 0.3 }),
        start_s: 2.0,
        end_s: f64::INFINITY,
    };
    let s = chain_with(vec![bias], vec![], 1_000);
    let a = s.detector().unwrap().alarms();
    assert_eq!(a.len(), 1, "{a:?}");
    assert_eq!(
        (a[0].kind, a[0].robot, a[0].isolated),
        (AlarmKind::Camera, 2, true)
    );
    assert_eq!(a[0].edge, s.graph().edge_index(2, 3));
    assert!(
        (a[0].residual_m.y - 0.3).abs() < 0.1,
        "mean residual {:?}",
        a[0].residual_m
    );

    let push = Fault {
        target: FaultTarget::Actuator,
        robot: 1,
        signal: Signal::Constant { value: 0.2 },
        ..ramp
    };
    let s = chain_with(vec![], vec![push], 1_000);
    let a = s.detector().unwrap().alarms();
    assert_eq!(a.len(), 1, "{a:?}");
    assert_eq!(
        (a[0].kind, a[0].robot, a[0].isolated),
        (AlarmKind::Actuator, 1, true)
    );

    // A camera fault on the chain's first edge 1 → 2: robot 1 has no other measured edge, so a
    // sensor fault on robot 1 would look the same: the alarm says it is not isolated.
    let end = CameraFault {
        tail: 0,
        head: 1,
        ..bias
    };
    let s = chain_with(vec![end], vec![], 1_000);
    let a = s.detector().unwrap().alarms();
    assert_eq!(a.len(), 1, "{a:?}");
    assert_eq!(
        (a[0].kind, a[0].robot, a[0].isolated),
        (AlarmKind::Camera, 0, false)
    );
}

/// With relative sensing the observer (reading (b)) only estimates: the trajectory is the same
/// bit for bit with the default observer, with the paper's recipe and without an observer, with
/// adaptive gains on (their cancellation uses the rate of what the law reads: the true motion).
#[test]
fn relative_sensing_trajectory_does_not_depend_on_the_observer() {
    let run = |observer: Option<&str>| {
        let mut sc = Scenario::builtin("paper-relative").unwrap();
        sc.t_final_s = 30.0;
        sc.observer = observer.map(|o| toml::from_str(o).unwrap());
        let mut s = {
            let b = sc.build().unwrap();
            Swarm::new(b.config, b.graph, &b.poses).unwrap()
        };
        let mut poses = Vec::new();
        for k in 0..3_000 {
            s.step().unwrap();
            if k % 100 == 0 {
                poses.extend((0..6).map(|i| s.pose(i)));
            }
        }
        poses
    };
    let none = run(None);
    assert_eq!(run(Some("gains = \"fixed\"\nf = 2.0")), none);
    assert_eq!(run(Some("gains = \"hinf\"")), none);
}

/// The detector's sample of the stated test alone (the swarm's own detector: no broadcasts
/// kept, sampled from the step's held fault values) and its full sample (broadcasts kept,
/// sampled from the dynamics directly) update the same windows: over the paper's faulted run
/// both raise the same alarms and close the same tests, bit for bit.
#[test]
fn the_plain_and_the_full_sample_agree() {
    let b = Scenario::builtin("paper-detector")
        .unwrap()
        .build()
        .unwrap();
    let dc = b.config.detector.expect("paper-detector has a detector");
    let mut swarm = Swarm::new(b.config, b.graph, &b.poses).unwrap();
    let mut full = Detector::new(dc, swarm.dynamics(), 0.0, swarm.state()).unwrap();
    full.keep_broadcasts();
    let (n, m) = (swarm.graph().robots(), swarm.graph().edge_count());
    let bits = |t: (bool, f64)| (t.0, t.1.to_bits());
    for _ in 0..1_050 {
        let t_prev = swarm.t_s();
        swarm.step().unwrap();
        full.sample(swarm.dynamics(), t_prev, swarm.t_s(), swarm.state());
        let plain = swarm.detector().unwrap();
        assert_eq!(plain.windows(), full.windows());
        for e in 0..m {
            assert_eq!(
                bits(plain.edge_test(e)),
                bits(full.edge_test(e)),
                "edge {e}"
            );
        }
        for i in 0..n {
            assert_eq!(
                bits(plain.motion_test(i)),
                bits(full.motion_test(i)),
                "robot {i}"
            );
        }
        assert_eq!(plain.alarms(), full.alarms());
    }
    let plain = swarm.detector().unwrap();
    assert_eq!(plain.windows(), 10, "ten one-second windows closed");
    assert!(
        !plain.alarms().is_empty(),
        "the paper's faults raise alarms"
    );
    assert!(
        full.received(0, swarm.graph()).is_some(),
        "the full sample kept broadcasts"
    );
}
