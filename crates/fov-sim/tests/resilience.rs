//! Relative sensing, camera faults and the detector through the `fov` command: the built-ins,
//! the summary's `alarms` and `detector`, and bad input naming its field.

mod common;

use common::{fov_in, json};

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("fov-res-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn paper_detector_isolates_robot_3_and_names_the_residuals() {
    let dir = scratch("det");
    let (code, out, err) = fov_in(&dir, &["run", "paper-detector", "--no-log", "--json"]);
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    assert_eq!(s["sensing"], "absolute");
    let alarms = s["alarms"].as_array().unwrap();
    let sensor: Vec<_> = alarms.iter().filter(|a| a["kind"] == "sensor").collect();
    assert_eq!(sensor.len(), 1, "{alarms:?}");
    let a = sensor[0];
    assert_eq!(a["robot"], 3);
    assert_eq!(a["isolated"], true);
    assert!(
        a["t_s"].as_f64().unwrap() <= 5.0,
        "within 5 s of the onset at 0 s: {a}"
    );
    let res: Vec<&str> = a["residuals"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert!(
        res.contains(&"z[2-3]") && res.contains(&"z[3-4]"),
        "{res:?}"
    );
    // The sensor offset estimated from the two edges: 0.2·t on both axes, t ≈ the window's middle.
    let est = a["residual_m"].as_array().unwrap();
    assert!((est[0].as_f64().unwrap() - 0.1).abs() < 0.02, "{est:?}");
    // The actuator sine on every follower is named on robots 1, 2, 5, 6; robot 3's motion
    // residual is explained by its sensor alarm.
    let mut act: Vec<u64> = alarms
        .iter()
        .filter(|a| a["kind"] == "actuator")
        .map(|a| a["robot"].as_u64().unwrap())
        .collect();
    act.sort_unstable();
    assert_eq!(act, [1, 2, 5, 6]);
    let d = &s["detector"];
    assert_eq!(d["false_alarms"], 0);
    assert_eq!(d["faults"].as_array().unwrap().len(), 6);
    assert_eq!(d["faults_detected"], 5);
    assert!(d["threshold"].as_f64().unwrap() > 200.0);
    // Absolute sensing, the default: the same trajectory as `paper` (the detector only watches).
    let (_, paper, _) = fov_in(&dir, &["run", "paper", "--no-log", "--json"]);
    let p = json(&paper);
    assert_eq!(p["lyapunov_final"], s["lyapunov_final"]);
    assert_eq!(p["alarms"].as_array().unwrap().len(), 0);
    assert!(p["detector"].is_null());
}

#[test]
fn paper_relative_keeps_every_edge() {
    let dir = scratch("rel");
    let (code, out, err) = fov_in(&dir, &["run", "paper-relative", "--no-log", "--json"]);
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    assert_eq!(s["sensing"], "relative");
    assert_eq!(s["edges_kept"], true);
    assert!(s["min_side_distance_m"].as_f64().unwrap() > 1.0);
    assert!(s["max_formation_error_m"].as_f64().unwrap() < 2.0);
}

#[test]
fn bad_resilience_input_names_the_field() {
    let dir = scratch("bad");
    let (_, base, _) = fov_in(&dir, &["show", "paper"]);
    let camera = |edges: &str, rest: &str| {
        format!("{base}\n[[faults]]\ntarget = \"camera\"\nedges = {edges}\n{rest}\n")
    };
    for (text, needle) in [
        (
            camera("[[1, 3]]", "signal = \"constant\"\nvalue = 0.1"),
            "faults[2].edges[0]",
        ),
        (
            camera("[[1, 2]]", "signal = \"spoof\""),
            "faults[2].rate_mps",
        ),
        (
            camera(
                "[[1, 2]]",
                "signal = \"spoof\"\nrate_mps = 0.1\nmax_m = 0.0",
            ),
            "faults[2].max_m",
        ),
        (
            format!(
                "{base}\n[[faults]]\ntarget = \"camera\"\nrobots = [1]\nsignal = \"dropout\"\n"
            ),
            "faults[2].robots",
        ),
        (
            format!(
                "{base}\n[[faults]]\ntarget = \"sensor\"\nrobots = [1]\nsignal = \"spoof\"\nrate_mps = 1.0\n"
            ),
            "faults[2].signal",
        ),
        (
            format!("{base}\n[detector]\nthreshold = 0.0\n"),
            "detector.threshold",
        ),
        (
            format!("{base}\n[detector]\nfalse_alarms_per_hour = -1.0\n"),
            "detector.false_alarms_per_hour",
        ),
        (
            format!("{base}\n[detector]\nwindow_s = 0.001\n"),
            "detector.window_s",
        ),
        (
            format!("{base}\n[sensing]\nmodel = \"telepathy\"\n"),
            "sensing.model",
        ),
        (
            "name = \"f\"\nt_final_s = 1.0\n[formation]\nkind = \"chain\"\nrobots = 4\nspacing_m = 3.85\n\n[[faults]]\ntarget = \"camera\"\nedges = [[1, 3]]\nsignal = \"constant\"\nvalue = 0.1\n".to_string(),
            "faults[0].edges[0]",
        ),
    ] {
        let path = dir.join("bad.toml");
        std::fs::write(&path, &text).unwrap();
        let (code, _, err) = fov_in(&dir, &["run", path.to_str().unwrap(), "--no-log"]);
        assert_eq!(code, 1, "{needle}: {err}");
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    // Relative sensing cannot apply the MATLAB switches, which are defined on absolute positions.
    let (_, matlab, _) = fov_in(&dir, &["show", "matlab-n5"]);
    let path = dir.join("bad.toml");
    std::fs::write(
        &path,
        format!("{matlab}\n[sensing]\nmodel = \"relative\"\n"),
    )
    .unwrap();
    let (code, _, err) = fov_in(&dir, &["run", path.to_str().unwrap(), "--no-log"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("sensing.model") && err.contains("compat."),
        "{err}"
    );
}
