//! The `fov` command end to end: JSON objects, CSV files, and clear errors for bad input.

mod common;

use common::{fov_in, json};

/// Runs `fov` in a scratch working directory (runs write `<scenario>.mcap` there by default).
fn fov(args: &[&str]) -> (i32, String, String) {
    let cwd = std::env::temp_dir().join(format!("fov-cli-cwd-{}", std::process::id()));
    std::fs::create_dir_all(&cwd).unwrap();
    fov_in(&cwd, args)
}

#[test]
fn check_graph_reports_the_paper_graph() {
    let (code, out, err) = fov(&[
        "check-graph",
        "--robots",
        "6",
        "--edges",
        "6-5,1-2,2-3,3-4,5-1",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    assert_eq!(v["robots"], 6);
    assert_eq!(
        v["edges"],
        serde_json::json!([[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]])
    );
    assert_eq!(v["theorem1"], true);
    assert_eq!(v["spanning_tree"], true);
    assert_eq!(v["root"], 4);
    // A directed path of 5 edges: λ_min = 1 − cos(π/6).
    let want = 1.0 - (std::f64::consts::PI / 6.0).cos();
    assert!((v["lambda_min"].as_f64().unwrap() - want).abs() < 1e-12);
}

#[test]
fn check_graph_flags_theorem1_violation_and_missing_tree() {
    let (code, out, _) = fov(&[
        "check-graph",
        "--robots",
        "7",
        "--edges",
        "1-6,2-6,3-6,4-6,5-6,6-7",
        "--json",
    ]);
    assert_eq!(code, 0);
    let v = json(&out);
    assert_eq!(v["theorem1"], false);
    assert!(v["lambda_min"].as_f64().unwrap() < -0.1);
    let (_, out, _) = fov(&[
        "check-graph",
        "--robots",
        "4",
        "--edges",
        "1-2,3-4",
        "--json",
    ]);
    let v = json(&out);
    assert_eq!(v["spanning_tree"], false);
    assert!(v["root"].is_null());
}

#[test]
fn check_graph_refuses_bad_edges_with_a_clear_message() {
    for (edges, needle) in [
        ("1-2,2-9", "robot 9 does not exist"),
        ("1-1", "self-loop"),
        ("1-2,1-2", "twice"),
        ("1-2;2-3", "`1-2;2-3`"),
    ] {
        let (code, out, err) = fov(&["check-graph", "--robots", "3", "--edges", edges]);
        assert_ne!(code, 0, "{edges}");
        assert!(out.is_empty());
        assert!(err.contains(needle), "{edges}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn run_json_and_csv() {
    let dir = std::env::temp_dir().join(format!("fov-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("n3.csv");
    let (code, out, err) = fov(&[
        "run",
        "matlab-n3",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
        "--log-every",
        "10",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    for field in [
        "scenario",
        "robots",
        "edges",
        "steps",
        "dt_s",
        "t_final_s",
        "edges_kept",
        "first_edge_loss",
        "min_side_distance_m",
        "lyapunov_initial",
        "lyapunov_final",
        "lyapunov_increase_steps",
        "dissipation_min",
        "cost_F_final",
        "gains_final",
        "max_e_tilde_m",
        "max_estimate_error_m",
        "wall_s",
    ] {
        assert!(v.get(field).is_some(), "missing {field}");
    }
    assert_eq!(v["steps"], 2999);
    assert_eq!(v["edges_kept"], true);
    // The files written: the default log, named after the built-in, and the CSV as given.
    assert_eq!(
        v["outputs"],
        serde_json::json!({"log": "matlab-n3.mcap", "csv": csv.to_str().unwrap()})
    );
    let cwd = std::env::temp_dir().join(format!("fov-cli-cwd-{}", std::process::id()));
    assert!(cwd.join("matlab-n3.mcap").is_file());
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "t,x1,y1,th1,x2,y2,th2,x3,y3,th3");
    let rows: Vec<&str> = lines.collect();
    assert_eq!(
        rows.len(),
        301,
        "every 10th step from t = 0, plus the final state"
    );
    assert!(rows[0].starts_with("0.0,0.0,0.0,0.0,5.0,2.5,"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn scenarios_and_show_roundtrip() {
    let (code, out, _) = fov(&["scenarios"]);
    assert_eq!(code, 0);
    for name in [
        "paper",
        "paper-nominal",
        "paper-adaptive",
        "paper-seed-observer",
        "matlab-n5",
        "matlab-n4",
        "matlab-n3",
    ] {
        assert!(out.lines().any(|l| l.starts_with(name)), "{name} missing");
    }
    let (code, out, _) = fov(&["show", "paper-nominal"]);
    assert_eq!(code, 0);
    let dir = std::env::temp_dir().join(format!("fov-show-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("copy.toml");
    std::fs::write(&path, out).unwrap();
    let (code, out, err) = fov(&["run", path.to_str().unwrap(), "--json", "--no-log"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json(&out)["edges_kept"], true);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_scenarios_name_the_field() {
    let dir = std::env::temp_dir().join(format!("fov-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (_, base, _) = fov(&["show", "paper-nominal"]);
    for (from, to, needle) in [
        (
            "[[leaders]]",
            "[fov]\nrange_m = -1.0\nhalf_aperture_deg = 45.0\n\n[[leaders]]",
            "fov.range_m",
        ),
        (
            "[[leaders]]",
            "[fov]\nrange_m = 10.0\nhalf_aperture_deg = 95.0\n\n[[leaders]]",
            "fov.half_aperture_deg",
        ),
        ("robot = 4\n", "robot = 7\n", "leaders[0].robot"),
        ("dt_s = 0.01", "dt_s = 0.0", "dt_s"),
        (
            "edges = [[1, 2],",
            "edges = [[1, 9],",
            "robot 9 does not exist",
        ),
        ("edges = [[1, 2],", "edges = [[1, 1],", "self-loop"),
        ("speed_mps = 0.1", "speed_mps = \"fast\"", "speed_mps"),
        (
            "heading_rad = 0.0\n",
            "heading_rad = 0.0\ncolour = 1\n",
            "unknown field `colour`",
        ),
        (
            "dt_s = 0.01\n",
            "dt_s = 0.01\nintegrator = \"midpoint\"\n",
            "integrator",
        ),
    ] {
        let text = base.replacen(from, to, 1);
        assert_ne!(text, base, "{from}");
        let path = dir.join("bad.toml");
        std::fs::write(&path, text).unwrap();
        let (code, _, err) = fov(&["run", path.to_str().unwrap(), "--json"]);
        assert_ne!(code, 0, "{needle}");
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(err.contains("bad.toml"), "names the file: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let (code, _, err) = fov(&["run", "no-such-scenario"]);
    assert_ne!(code, 0);
    assert!(err.contains("unknown scenario `no-such-scenario`"), "{err}");
    let (code, _, err) = fov(&["run", "/nonexistent/x.toml"]);
    assert_ne!(code, 0);
    assert!(err.contains("/nonexistent/x.toml: no such file"), "{err}");
    let (code, out, err) = fov(&[
        "run",
        "paper-nominal",
        "--csv",
        "/nonexistent/dir/x.csv",
        "--json",
    ]);
    assert_ne!(code, 0);
    assert!(out.is_empty(), "fails before simulating");
    assert!(
        err.contains("/nonexistent/dir/x.csv: cannot create the CSV file")
            && err.contains("does not exist"),
        "{err}"
    );
    let (code, _, err) = fov(&["run", "paper-nominal", "--log-every", "0"]);
    assert_ne!(code, 0);
    assert!(err.contains("--log-every"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn design_observer_reference_design_and_certificate() {
    let (code, out, err) = fov(&[
        "design-observer",
        "--a",
        "1",
        "--gamma",
        "2",
        "--r",
        "0.1",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    let f1 = v["f1"].as_array().unwrap();
    let f2 = v["f2"].as_array().unwrap();
    // Isotropic A = I₂: diagonal gains equal to the scalar design f1 = 1.56298, f2 = 3.22459.
    for r in 0..2 {
        for c in 0..2 {
            let (a, b) = (f1[r][c].as_f64().unwrap(), f2[r][c].as_f64().unwrap());
            if r == c {
                assert!(
                    (a - 1.56298).abs() < 1e-4 && (b - 3.22459).abs() < 1e-4,
                    "{a} {b}"
                );
            } else {
                assert!(a.abs() < 1e-5 && b.abs() < 1e-5);
            }
        }
    }
    assert!((v["gamma"].as_f64().unwrap() - 1.925787).abs() < 1e-4);
    assert!((v["gamma_lower_bound"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    assert!(v["residual_gain_eq"].as_f64().unwrap() < 1e-8);
    assert!(v["residual_riccati"].as_f64().unwrap() < 1e-8);
    let eigs = v["closed_loop_eigs"].as_array().unwrap();
    assert_eq!(eigs.len(), 4);
    assert!(eigs.iter().all(|z| z[0].as_f64().unwrap() < 0.0));
}

#[test]
fn design_observer_refuses_singular_a_and_low_gamma() {
    let (code, out, err) = fov(&["design-observer", "--a", "0"]);
    assert_ne!(code, 0);
    assert!(out.is_empty());
    assert!(
        err.contains("not detectable") && err.contains("single integrators"),
        "{err}"
    );
    let (code, _, err) = fov(&["design-observer", "--a", "1,2,2,4"]);
    assert_ne!(code, 0);
    assert!(err.contains("not detectable"), "{err}");
    let (code, _, err) = fov(&["design-observer", "--a", "1", "--gamma", "0.9"]);
    assert_ne!(code, 0);
    assert!(err.contains("lower bound"), "{err}");
    let (code, _, err) = fov(&["design-observer", "--a", "x,y"]);
    assert_ne!(code, 0);
    assert!(err.contains("--a"), "{err}");
    let (code, _, err) = fov(&["design-observer", "--a", "1", "--r", "0"]);
    assert_ne!(code, 0);
    assert!(err.contains("--r"), "{err}");
}

#[test]
fn paper_runs_report_observer_fields_and_stop_cleanly() {
    let (code, out, err) = fov(&[
        "run",
        "paper-seed-observer",
        "--json",
        "--log-every",
        "1000",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    assert!(v["max_estimate_error_m"].as_f64().unwrap() > 100.0);
    assert!(v["max_e_tilde_m"].as_f64().unwrap() < 0.6);
    assert_eq!(v["edges_kept"], false);
    // Reading (a) with the paper's recipe blows up: the run stops, says why, exits 3, and the
    // summary is still printed.
    let dir = std::env::temp_dir().join(format!("fov-readinga-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (_, text, _) = fov(&["show", "paper-seed-observer"]);
    let text = text.replace("design_r = 0.1", "design_r = 0.1\ndrive_with_w = true");
    let path = dir.join("a.toml");
    std::fs::write(&path, text).unwrap();
    let csv = dir.join("a.csv");
    let (code, out, err) = fov(&[
        "run",
        path.to_str().unwrap(),
        "--json",
        "--no-log",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    let v = json(&out);
    if v["stopped"].is_null() {
        assert!(v["max_e_tilde_m"].as_f64().unwrap() > 1e6);
    } else {
        assert_eq!(code, 3, "{err}");
        assert!(err.contains("diverged"), "{err}");
        assert!(v["max_e_tilde_m"].as_f64().unwrap() > 1e3);
        assert!(std::fs::read_to_string(&csv).unwrap().lines().count() > 2);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn run_writes_an_mcap_log_unless_told_not_to() {
    let dir = std::env::temp_dir().join(format!("fov-mcap-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (code, out, err) = fov_in(&dir, &["run", "matlab-n3", "--log-every", "100"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("log: matlab-n3.mcap"), "{out}");
    let bytes = std::fs::read(dir.join("matlab-n3.mcap")).unwrap();
    assert!(bytes.starts_with(b"\x89MCAP0\r\n"), "MCAP magic");
    let custom = dir.join("custom.mcap");
    let (code, out, _) = fov_in(
        &dir,
        &[
            "run",
            "matlab-n3",
            "--json",
            "--out",
            custom.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0);
    json(&out);
    assert!(std::fs::metadata(&custom).unwrap().len() > 1000);
    std::fs::remove_file(dir.join("matlab-n3.mcap")).unwrap();
    let (code, _, _) = fov_in(&dir, &["run", "matlab-n3", "--no-log", "--json"]);
    assert_eq!(code, 0);
    assert!(
        !dir.join("matlab-n3.mcap").exists(),
        "--no-log writes nothing"
    );
    let (code, _, err) = fov_in(
        &dir,
        &["run", "matlab-n3", "--out", "/nonexistent/d/x.mcap"],
    );
    assert_ne!(code, 0);
    assert!(err.contains("/nonexistent/d/x.mcap"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
