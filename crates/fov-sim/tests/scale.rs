//! Large swarms from the command line: `[formation]` generators, the monitor switch, the step's
//! thread count (bit-identical results) and `fov check-graph SCENARIO` on graphs too large for
//! dense matrices.

mod common;

use common::{fov_in, json};
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fov-scale-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, file: &str, text: &str) -> String {
    let p = dir.join(file);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn formations_start_with_every_edge_inside_and_report_theorem1() {
    let d = scratch("formations");
    for (kind, extra, theorem1) in [
        ("chain", "", true),
        ("tree", "branching = 2\n", true),
        ("lattice", "rows = 3\n", true),
        ("lattice", "rows = 2\ncross_links = true\n", false),
    ] {
        let f = write(
            &d,
            "f.toml",
            &format!(
                "name = \"f\"\nt_final_s = 2.0\n[formation]\nkind = \"{kind}\"\nrobots = 12\nspacing_m = 3.0\n{extra}"
            ),
        );
        let (code, out, err) = fov_in(&d, &["run", &f, "--no-log", "--json"]);
        assert_eq!(code, 0, "{kind}: {err}");
        assert!(
            !err.contains("warning"),
            "{kind}: every edge starts inside: {err}"
        );
        let s = json(&out);
        assert_eq!(s["robots"], 12);
        assert!(
            s["min_side_distance_m"].as_f64().unwrap() > 0.0,
            "{kind}: {s}"
        );
        let (code, out, err) = fov_in(&d, &["check-graph", &f, "--json"]);
        assert_eq!(code, 0, "{err}");
        let g = json(&out);
        assert_eq!(g["theorem1"], theorem1, "{kind} {extra}: {g}");
        assert_eq!(
            g["edges"].as_array().unwrap().len() as u64,
            s["edges"].as_u64().unwrap()
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn formation_errors_name_the_formation_fields() {
    let d = scratch("formation-errors");
    let cases = [
        (
            "[formation]\nkind = \"chain\"\nrobots = 5\nspacing_m = 50.0\n",
            "formation.spacing_m",
        ),
        (
            "[formation]\nkind = \"chain\"\nrobots = 0\nspacing_m = 3.0\n",
            "formation.robots",
        ),
        (
            "[formation]\nkind = \"ring\"\nrobots = 5\nspacing_m = 3.0\n",
            "ring",
        ),
        (
            "edges = [[1, 2]]\n[[robots]]\nposition_m = [0.0, 0.0]\n[[robots]]\nposition_m = [3.0, 0.0]\n[formation]\nkind = \"chain\"\nrobots = 5\nspacing_m = 3.0\n",
            "field `formation`",
        ),
    ];
    for (body, needle) in cases {
        let f = write(
            &d,
            "bad.toml",
            &format!("name = \"bad\"\nt_final_s = 1.0\n{body}"),
        );
        let (code, _, err) = fov_in(&d, &["run", &f, "--no-log"]);
        assert_eq!(code, 1, "{body}: {err}");
        assert!(err.contains(needle), "expected `{needle}` in: {err}");
    }
    let (code, _, err) = fov_in(
        &d,
        &["run", "paper-nominal", "--no-log", "--threads", "5000"],
    );
    assert_eq!(code, 1);
    assert!(err.contains("--threads"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_trajectory_is_the_same_for_every_thread_count_and_without_the_monitor() {
    let d = scratch("threads");
    // Above the automatic parallel threshold, so that the pool really splits the work.
    let f = write(
        &d,
        "big.toml",
        "name = \"big\"\nt_final_s = 0.05\n[formation]\nkind = \"tree\"\nrobots = 6000\nbranching = 1\nspacing_m = 3.0\n",
    );
    let mut csvs = Vec::new();
    for (threads, monitor) in [("1", true), ("2", true), ("3", true), ("2", false)] {
        let file = if monitor {
            f.clone()
        } else {
            let text = std::fs::read_to_string(&f).unwrap();
            write(&d, "nomon.toml", &format!("monitor = false\n{text}"))
        };
        let csv = format!("poses-{threads}-{monitor}.csv");
        let (code, out, err) = fov_in(
            &d,
            &[
                "run",
                &file,
                "--no-log",
                "--threads",
                threads,
                "--csv",
                &csv,
                "--json",
            ],
        );
        assert_eq!(code, 0, "{err}");
        let s = json(&out);
        if monitor {
            assert!(s["lyapunov_final"].is_number(), "{s}");
            assert!(s.get("monitor").is_none());
        } else {
            assert_eq!(s["monitor"], false);
            assert!(
                s["lyapunov_final"].is_null() && s["min_side_distance_m"].is_null(),
                "{s}"
            );
            assert_eq!(s["edges_kept"], true);
        }
        csvs.push(std::fs::read(d.join(&csv)).unwrap());
    }
    for c in &csvs[1..] {
        assert!(
            c == &csvs[0],
            "trajectories differ between thread counts or monitor settings"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_fast_kernel_from_a_file_and_the_flag_is_close_to_exact_and_thread_independent() {
    let d = scratch("kernel");
    let text = "name = \"k\"\nt_final_s = 0.3\n[formation]\nkind = \"tree\"\nrobots = 5000\nbranching = 2\nspacing_m = 3.0\n";
    let f = write(&d, "k.toml", text);
    let ff = write(&d, "kf.toml", &format!("kernel = \"fast\"\n{text}"));
    let run = |file: &str, extra: &[&str], csv: &str| {
        let mut args = vec!["run", file, "--no-log", "--json", "--csv", csv];
        args.extend_from_slice(extra);
        let (code, out, err) = fov_in(&d, &args);
        assert_eq!(code, 0, "{err}");
        let s = json(&out);
        (s, std::fs::read_to_string(d.join(csv)).unwrap())
    };
    let (exact, exact_csv) = run(&f, &[], "exact.csv");
    assert_eq!(exact["kernel"], "exact");
    let (fast1, fast1_csv) = run(&ff, &["--threads", "1"], "fast1.csv");
    let (fast2, fast2_csv) = run(&f, &["--kernel", "fast", "--threads", "2"], "fast2.csv");
    assert_eq!(fast1["kernel"], "fast");
    assert_eq!(fast2["kernel"], "fast");
    assert!(
        fast1_csv == fast2_csv,
        "the fast kernel differs between 1 and 2 threads"
    );
    assert_eq!(fast1["lyapunov_final"], fast2["lyapunov_final"]);
    // Close to the exact arithmetic: every pose entry of every row within 1e-9.
    let cells = |t: &str| -> Vec<f64> {
        t.lines()
            .skip(1)
            .flat_map(|l| {
                l.split(',')
                    .map(|c| c.parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let (a, b) = (cells(&exact_csv), cells(&fast1_csv));
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-9, "fast vs exact: {worst:e}");
    let (va, vb) = (
        exact["lyapunov_final"].as_f64().unwrap(),
        fast1["lyapunov_final"].as_f64().unwrap(),
    );
    assert!((va - vb).abs() <= 1e-9 * va.abs(), "{va} vs {vb}");
    // Refused where it does not apply, and an unknown value lists the choices.
    let (code, _, err) = fov_in(&d, &["run", "paper", "--no-log", "--kernel", "fast"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("`kernel`") && err.contains("an [observer]"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    // A campaign compares the two kernels with a grid factor.
    let spec = write(
        &d,
        "kc.toml",
        "name = \"kernels\"\nbase = \"paper-nominal\"\nt_final_s = 5.0\n[[grid]]\npath = \"kernel\"\nlevels = [\"exact\", \"fast\"]\n",
    );
    let (code, _, err) = fov_in(&d, &["campaign", &spec, "--out", "kc", "--threads", "1"]);
    assert_eq!(code, 0, "{err}");
    let runs = std::fs::read_to_string(d.join("kc/runs.csv")).unwrap();
    let header: Vec<&str> = runs.lines().next().unwrap().split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "kernel")
        .expect("a kernel column");
    let kernels: Vec<&str> = runs
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap())
        .collect();
    assert_eq!(kernels, ["exact", "fast"], "{runs}");
    let bad = write(&d, "bad.toml", &format!("kernel = \"quick\"\n{text}"));
    let (code, _, err) = fov_in(&d, &["run", &bad, "--no-log"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("kernel") && err.contains("exact") && err.contains("fast"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_text_summary_of_a_run_without_the_monitor_says_so_and_prints_no_nan() {
    let d = scratch("nomon-text");
    let f = write(
        &d,
        "nomon.toml",
        "name = \"nomon\"\nt_final_s = 0.5\nmonitor = false\n[formation]\nkind = \"chain\"\nrobots = 5\nspacing_m = 3.85\n",
    );
    let (code, out, err) = fov_in(&d, &["run", &f, "--no-log"]);
    assert_eq!(code, 0, "{err}");
    assert!(!out.contains("NaN"), "{out}");
    assert!(out.contains("every edge kept\n"), "{out}");
    assert!(out.contains("Lyapunov monitor off"), "{out}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn check_graph_of_a_large_scenario_is_sparse_and_omits_dense_matrices() {
    let d = scratch("check");
    let f = write(
        &d,
        "chain.toml",
        "name = \"c\"\nt_final_s = 1.0\n[formation]\nkind = \"chain\"\nrobots = 20000\nspacing_m = 3.85\n",
    );
    let (code, out, err) = fov_in(&d, &["check-graph", &f, "--json"]);
    assert_eq!(code, 0, "{err}");
    let g = json(&out);
    assert_eq!(g["robots"], 20000);
    assert_eq!(g["theorem1"], true);
    assert_eq!(g["root"], 20000);
    assert!(g.get("incidence").is_none());
    // A directed path of m edges: λ_min = 1 − cos(π/(m+1)).
    let want = 1.0 - (std::f64::consts::PI / 20000.0).cos();
    let got = g["lambda_min"].as_f64().unwrap();
    assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    let (code, _, err) = fov_in(&d, &["check-graph", &f, "--robots", "3"]);
    assert_eq!(code, 1);
    assert!(err.contains("found both"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A dense graph whose Theorem 1 test cannot fit the process's memory is refused with the
/// estimate before the allocation (which would abort the process with no message).
#[test]
fn check_graph_of_a_dense_graph_too_large_for_memory_is_refused_with_the_estimate() {
    let d = scratch("dense");
    // Every ordered pair of 400 robots: 159 600 edges, about 1 197 entries in each row of
    // sym(BᵀB₊), so 3.1 GB for that matrix alone (and a factor that fills in completely).
    let n = 400;
    let mut text = String::from("name = \"all-pairs\"\ndt_s = 0.01\nt_final_s = 1.0\nedges = [");
    for i in 1..=n {
        for j in 1..=n {
            if i != j {
                text.push_str(&format!("[{i},{j}],"));
            }
        }
    }
    text.push_str("]\n");
    for i in 0..n {
        text.push_str(&format!(
            "[[robots]]\nposition_m = [{}.0, 0.0]\nheading_rad = 0.0\n",
            3 * i
        ));
    }
    let f = write(&d, "all-pairs.toml", &text);
    let fov = env!("CARGO_BIN_EXE_fov");
    // Under a 2 GB address-space limit the matrix alone does not fit.
    let out = std::process::Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 2000000; exec \"$0\" check-graph \"$1\" --json")
        .arg(fov)
        .arg(&f)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(out.stdout.is_empty());
    assert!(
        err.contains("all-pairs.toml: edges: expected a graph whose Theorem 1 test fits in memory and time, found 159600 edges")
            && err.contains("GB for the symmetric edge matrix"),
        "{err}"
    );
    assert!(!err.contains("memory allocation"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    let _ = std::fs::remove_dir_all(&d);
}
