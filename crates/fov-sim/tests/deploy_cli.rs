//! `fov deploy --lockstep`, `fov world` and `fov robot` end to end (`--features deploy`): one
//! process per party writes `fov run`'s CSV and summary, and bad input gets a one-line error.
#![cfg(feature = "deploy")]

mod common;

use common::{fov_in, json};
use std::path::Path;
use std::time::{Duration, Instant};

/// The built-in `name` with `t_final_s = t_final_s` (and `extra` appended) as a file in `dir`.
fn short(dir: &Path, name: &str, t_final_s: f64, extra: &str) -> String {
    let (code, toml, err) = fov_in(dir, &["show", name]);
    assert_eq!(code, 0, "{err}");
    assert!(toml.contains("t_final_s = 250.0\n"), "{toml}");
    let toml = toml.replace(
        "t_final_s = 250.0\n",
        &format!("t_final_s = {t_final_s:?}\n{extra}"),
    );
    let path = dir.join(format!("{name}-short.toml"));
    std::fs::write(&path, toml).unwrap();
    path.display().to_string()
}

/// The summary without what differs between two runs of the same trajectory.
fn comparable(mut v: serde_json::Value) -> serde_json::Value {
    let o = v.as_object_mut().unwrap();
    o.remove("wall_s").unwrap();
    o.remove("outputs").unwrap();
    // What only a deployment reports (checked in the tests of the deployment's own figures).
    o.remove("command_age_s");
    o.remove("deploy");
    v
}

/// `fov deploy SCENARIO --lockstep --csv A --json` and `fov run SCENARIO --csv B --json`
/// write the same CSV, byte for byte, and the same summary.
fn deploy_is_run(name: &str, t_final_s: f64) {
    let dir = tempfile::tempdir().unwrap();
    let sc = short(dir.path(), name, t_final_s, "");
    let (code, deployed, err) = fov_in(
        dir.path(),
        &["deploy", &sc, "--lockstep", "--csv", "A.csv", "--json"],
    );
    assert_eq!(code, 0, "{err}");
    let (code, ran, err) = fov_in(
        dir.path(),
        &["run", &sc, "--no-log", "--csv", "B.csv", "--json"],
    );
    assert_eq!(code, 0, "{err}");
    let a = std::fs::read(dir.path().join("A.csv")).unwrap();
    let b = std::fs::read(dir.path().join("B.csv")).unwrap();
    let rows = (t_final_s / 0.01).round() as usize + 2; // header, t = 0, every step
    assert_eq!(a.iter().filter(|&&c| c == b'\n').count(), rows);
    assert!(a == b, "the CSVs of fov deploy and fov run differ");
    let (d, r) = (json(&deployed), json(&ran));
    assert_eq!(d["outputs"]["csv"], "A.csv");
    assert_eq!(comparable(d), comparable(r));
}

#[test]
fn deploy_paper_nominal_writes_fov_runs_csv_and_summary() {
    deploy_is_run("paper-nominal", 2.0);
}

#[test]
fn deploy_paper_writes_fov_runs_csv_and_summary() {
    // Adaptive gains, the observer, a sensor attack, actuator faults: five rounds a stage.
    deploy_is_run("paper", 1.0);
}

/// A one-line error on stderr with exit status 1, holding every one of `needles`.
fn one_line_error(code: i32, err: &str, needles: &[&str]) {
    assert_eq!(code, 1, "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("warning:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    for n in needles {
        assert!(lines[0].contains(n), "no `{n}` in {err}");
    }
}

#[test]
fn robot_refuses_an_id_outside_one_to_n() {
    let dir = tempfile::tempdir().unwrap();
    for id in ["0", "7"] {
        let (code, _, err) = fov_in(
            dir.path(),
            &[
                "robot",
                "paper-nominal",
                "--id",
                id,
                "--ports",
                "1,2,3,4,5,6,7",
            ],
        );
        one_line_error(
            code,
            &err,
            &["--id", "between 1 and 6", &format!("found {id}")],
        );
    }
}

#[test]
fn deploy_refuses_what_the_split_does_not_carry_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = fov_in(dir.path(), &["deploy", "matlab-n5", "--lockstep"]);
    one_line_error(code, &err, &["compat.lagged_mask_and_spring"]);
    let fast = short(dir.path(), "paper-nominal", 1.0, "kernel = \"fast\"\n");
    let (code, _, err) = fov_in(dir.path(), &["deploy", &fast, "--lockstep"]);
    one_line_error(code, &err, &["kernel", "fast"]);
    let (code, _, err) = fov_in(dir.path(), &["deploy", "paper-nominal"]);
    assert_eq!(code, 2, "a usage error: {err}");
    assert!(
        err.contains("--lockstep") && err.contains("--realtime"),
        "{err}"
    );
}

#[test]
fn a_world_without_robots_stops_at_its_start_up_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let ports: Vec<String> = (0..7)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0").unwrap())
        .collect::<Vec<_>>()
        .iter()
        .map(|l| l.local_addr().unwrap().port().to_string())
        .collect();
    let t0 = Instant::now();
    let (code, _, err) = fov_in(
        dir.path(),
        &[
            "world",
            "paper-nominal",
            "--ports",
            &ports.join(","),
            "--timeout-s",
            "1",
        ],
    );
    assert!(t0.elapsed() < Duration::from_secs(20));
    one_line_error(code, &err, &["start-up timeout", "robot 1", "robot 6"]);
}

/// The processes whose parent is `pid` (from /proc).
fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: the command name may hold spaces, so after the last `)`.
        let rest = &stat[stat.rfind(')').unwrap() + 2..];
        let ppid: u32 = rest.split(' ').nth(1).unwrap().parse().unwrap();
        if ppid == pid {
            out.push(child);
        }
    }
    out
}

/// Whether process `pid` still runs (a zombie does not).
fn running(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| !s[s.rfind(')').unwrap() + 2..].starts_with('Z'))
        .unwrap_or(false)
}

/// Starts `fov deploy paper-nominal --lockstep` (250 s: long enough) and returns it once its
/// world and six robots run, with their process ids. The caller waits for it.
#[allow(clippy::zombie_processes)]
fn deploy_running(dir: &Path) -> (std::process::Child, Vec<u32>) {
    let mut parent = std::process::Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(dir)
        .args(["deploy", "paper-nominal", "--lockstep"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        let kids = children_of(parent.id());
        if kids.len() == 7 {
            std::thread::sleep(Duration::from_millis(500));
            return (parent, kids);
        }
        if t0.elapsed() > Duration::from_secs(20) {
            let _ = parent.kill();
            let _ = parent.wait();
            panic!("fov deploy did not start its 7 children within 20 s: {kids:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn sigint_to_deploy_stops_every_child_with_status_130() {
    let dir = tempfile::tempdir().unwrap();
    let (mut parent, kids) = deploy_running(dir.path());
    let sent = std::process::Command::new("kill")
        .args(["-INT", &parent.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let status = parent.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    for k in kids {
        assert!(!running(k), "child {k} still runs");
    }
}

#[test]
fn the_children_of_a_killed_deploy_exit() {
    let dir = tempfile::tempdir().unwrap();
    let (mut parent, kids) = deploy_running(dir.path());
    parent.kill().unwrap();
    parent.wait().unwrap();
    let t0 = Instant::now();
    while kids.iter().any(|&k| running(k)) {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "children still running after their parent's SIGKILL"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn world_and_robots_on_explicit_endpoints_write_fov_runs_csv() {
    // The world listens on an endpoint; each robot listens on its own and connects to the
    // world's only (Zenoh's gossip introduces the robots to each other).
    let dir = tempfile::tempdir().unwrap();
    let sc = short(dir.path(), "paper-nominal", 1.0, "");
    let ports: Vec<u16> = (0..7)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0").unwrap())
        .collect::<Vec<_>>()
        .iter()
        .map(|l| l.local_addr().unwrap().port())
        .collect();
    let at = |p: u16| format!("tcp/127.0.0.1:{p}");
    let fov = env!("CARGO_BIN_EXE_fov");
    let robots: Vec<_> = (1..=6)
        .map(|i| {
            std::process::Command::new(fov)
                .current_dir(dir.path())
                .args(["robot", &sc, "--id", &i.to_string(), "--timeout-s", "20"])
                .args(["--listen", &at(ports[i]), "--connect", &at(ports[0])])
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    let (code, _, err) = fov_in(
        dir.path(),
        &[
            "world",
            &sc,
            "--listen",
            &at(ports[0]),
            "--csv",
            "E.csv",
            "--timeout-s",
            "20",
        ],
    );
    for mut r in robots {
        assert!(r.wait().unwrap().success());
    }
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = fov_in(dir.path(), &["run", &sc, "--no-log", "--csv", "B.csv"]);
    assert_eq!(code, 0, "{err}");
    let e = std::fs::read(dir.path().join("E.csv")).unwrap();
    assert_eq!(e.iter().filter(|&&c| c == b'\n').count(), 102);
    assert!(e == std::fs::read(dir.path().join("B.csv")).unwrap());
    // Not a TCP endpoint: refused, naming the flag.
    let (code, _, err) = fov_in(dir.path(), &["world", &sc, "--listen", "udp/x:1"]);
    one_line_error(code, &err, &["--listen/--connect", "udp/x:1"]);
}
