//! What a step reuses from the step before (the faults' values and the camera offsets at the
//! step's end, which the detector's sample evaluates and the next step's law reads; the
//! headings the detector reads from the workspace) changes no number: stepping with the reuse
//! equals stepping with every reuse defeated, by replacing the faults and the camera faults with
//! themselves before each step, which gives the lists new numbers, so nothing kept is read.

use fov_core::swarm::Swarm;
use fov_sim::scenario::Scenario;

/// The resilience campaign's noisiest cell: relative sensing, the default observer, the paper's
/// faults, noise on every absolute position and on every camera, and the detector.
const NOISY: &str = r#"
name = "noisy"
dt_s = 0.01
t_final_s = 5.0
edges = [[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]]
robots = [
  { position_m = [-1.55, 0.0], heading_rad = 0.0 },
  { position_m = [2.30, 0.0], heading_rad = 0.0 },
  { position_m = [6.15, 0.0], heading_rad = 0.0 },
  { position_m = [10.0, 0.0], heading_rad = 0.0 },
  { position_m = [-5.40, 0.0], heading_rad = 0.0 },
  { position_m = [-9.25, 0.0], heading_rad = 0.0 },
]
leaders = [{ robot = 4, motion = "unicycle", speed_mps = 0.1, turns = [{ start_s = 1.0, end_s = 3.0, yaw_rate_rps = 0.1 }] }]
faults = [
  { target = "sensor", robots = [3], signal = "ramp", slope_per_s = 0.2 },
  { target = "actuator", robots = [1, 2, 3, 5, 6], signal = "sine", amplitude = 1.5, frequency_hz = 1.0 },
  { target = "sensor", robots = [1, 2, 3, 4, 5, 6], signal = "noise", std_dev = 0.01, seed = 7 },
  { target = "camera", edges = [[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]], signal = "noise", std_dev = 0.01, seed = 9 },
  { target = "camera", edges = [[2, 3]], signal = "spoof", start_s = 2.0, rate_mps = 0.5, max_m = 1.0 },
]
adaptive = { mode = "regularized" }
observer = { gains = "fixed", f = 2.0 }
sensing = { model = "relative" }
detector = { window_s = 0.5, sensor_sigma_m = 0.01, camera_sigma_m = 0.01 }
"#;

fn swarm(integrator: &str) -> Swarm {
    let mut sc = Scenario::from_toml_str(NOISY, "noisy.toml").expect("the scenario parses");
    sc.integrator = serde_json::from_value(serde_json::json!(integrator)).unwrap();
    let b = sc.build().expect("the scenario builds");
    Swarm::new(b.config, b.graph, &b.poses).expect("the swarm builds")
}

#[test]
fn reusing_fault_values_camera_offsets_and_headings_changes_no_number() {
    for integrator in ["euler", "rk4"] {
        let mut reused = swarm(integrator);
        let mut fresh = swarm(integrator);
        let faults = fresh.config().faults.clone();
        let cameras = fresh.config().camera_faults.clone();
        assert!(
            !faults.is_empty() && !cameras.is_empty(),
            "the scenario has faults and camera faults"
        );
        for step in 0..500 {
            fresh.set_faults(faults.clone()).unwrap();
            fresh.set_camera_faults(cameras.clone()).unwrap();
            let a = reused.step().unwrap();
            let b = fresh.step().unwrap();
            assert_eq!(a, b, "{integrator}: the outcome of step {step}");
            let bits = |s: &Swarm| s.state().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&reused),
                bits(&fresh),
                "{integrator}: the state after step {step}"
            );
        }
        let (da, db) = (reused.detector().unwrap(), fresh.detector().unwrap());
        assert!(
            da.windows() >= 9,
            "{integrator}: the detector closed its windows"
        );
        assert_eq!(da.alarms(), db.alarms(), "{integrator}: the alarms");
        for e in 0..reused.graph().edge_count() {
            assert_eq!(
                da.edge_test(e),
                db.edge_test(e),
                "{integrator}: edge {e}'s test"
            );
        }
        for i in 0..reused.graph().robots() {
            assert_eq!(
                da.motion_test(i),
                db.motion_test(i),
                "{integrator}: robot {i}'s test"
            );
        }
    }
}
