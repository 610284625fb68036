//! `fov deploy --lockstep`, `fov world` and `fov robot` end to end (`--features deploy`): one
//! process per party writes `fov run`'s CSV and summary, and bad input gets a one-line error.
#![cfg(feature = "deploy")]

mod common;

use common::{fov_in, json};
use std::path::Path;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// One deployment at a time: each is seven processes, and the real-time ones measure how late
/// the robots answer on this machine.
fn serial() -> MutexGuard<'static, ()> {
    static ONE: Mutex<()> = Mutex::new(());
    ONE.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// `count` loopback ports free at the time of asking.
fn free_ports(count: usize) -> Vec<String> {
    let listeners: Vec<_> = (0..count)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0").unwrap())
        .collect();
    listeners
        .iter()
        .map(|l| l.local_addr().unwrap().port().to_string())
        .collect()
}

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
fn deploy_is_run(name: &str, t_final_s: f64) -> usize {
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
    assert_eq!(d["deploy"]["unreported_robots"], serde_json::json!([]));
    let alarms = d["alarms"].as_array().unwrap().len();
    assert_eq!(comparable(d), comparable(r));
    alarms
}

#[test]
fn deploy_paper_nominal_writes_fov_runs_csv_and_summary() {
    let _one = serial();
    assert_eq!(deploy_is_run("paper-nominal", 2.0), 0);
}

#[test]
fn deploy_paper_detector_raises_fov_runs_alarms_in_the_robots() {
    let _one = serial();
    // Each robot runs its part of the detector (its samples, its neighbours' detector
    // positions, the edge tests and sensor decisions at a window's end); the world checks
    // that the robots raised as many alarms as the simulator, and the summary's are these.
    assert_eq!(deploy_is_run("paper-detector", 1.5), 5);
}

#[test]
fn deploy_with_reactions_acts_on_the_alarms_as_fov_run_does() {
    let _one = serial();
    // paper-detector with the default reactions: the sensor alarm on robot 3 at 1 s makes
    // every robot distrust its broadcasts from then on, in each robot's own process.
    let dir = tempfile::tempdir().unwrap();
    let sc = short(dir.path(), "paper-detector", 3.0, "");
    std::fs::write(
        &sc,
        std::fs::read_to_string(&sc).unwrap() + "\n[reaction]\n",
    )
    .unwrap();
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
    assert!(
        std::fs::read(dir.path().join("A.csv")).unwrap()
            == std::fs::read(dir.path().join("B.csv")).unwrap()
    );
    let (d, r) = (json(&deployed), json(&ran));
    assert_eq!(d["reactions"].as_array().unwrap().len(), 1, "{d}");
    assert_eq!(d["reactions"][0]["kind"], "distrust");
    assert_eq!(comparable(d), comparable(r));
}

#[test]
fn deploy_paper_writes_fov_runs_csv_and_summary() {
    let _one = serial();
    // Adaptive gains, the observer, a sensor attack, actuator faults: five rounds a stage.
    assert_eq!(deploy_is_run("paper", 1.0), 0);
}

#[test]
fn deploy_paper_relative_writes_fov_runs_csv_and_summary() {
    let _one = serial();
    // Relative sensing: each robot's law reads its camera's z_ij, which the world renders.
    assert_eq!(deploy_is_run("paper-relative", 1.0), 0);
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
    let _one = serial();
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
    let _one = serial();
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
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let ports = free_ports(7);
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
    let _one = serial();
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
    let _one = serial();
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
    let _one = serial();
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

/// Robot `id`'s process among `kids` (its command line holds `--id ID`).
fn robot_process(kids: &[u32], id: usize) -> u32 {
    let want = format!("\0--id\0{id}\0");
    *kids
        .iter()
        .find(|&&k| {
            std::fs::read(format!("/proc/{k}/cmdline"))
                .map(|c| String::from_utf8_lossy(&c).contains(&want))
                .unwrap_or(false)
        })
        .unwrap_or_else(|| panic!("no process of robot {id} among {kids:?}"))
}

/// The CSV's rows as numbers (the header skipped).
fn rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn realtime_paper_keeps_its_p99_command_age_within_two_steps() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let sc = short(dir.path(), "paper", 3.0, "");
    // The age is a property of the machine's scheduling as much as of the code: on a shared
    // machine a burst of other work can make more than 1 % of one run's commands a step later.
    // A second run is taken then; a deployment that is late systematically fails both.
    let mut s = serde_json::Value::Null;
    for attempt in 1..=2 {
        let (code, out, err) = fov_in(
            dir.path(),
            &["deploy", &sc, "--realtime", "--csv", "R.csv", "--json"],
        );
        assert_eq!(code, 0, "{err}");
        s = json(&out);
        let (p99, dt) = (
            s["command_age_s"]["p99"].as_f64().unwrap(),
            s["dt_s"].as_f64().unwrap(),
        );
        if p99 <= 2.0 * dt {
            break;
        }
        eprintln!("attempt {attempt}: p99 command age {p99} s > 2 dt");
    }
    let dt = s["dt_s"].as_f64().unwrap();
    assert_eq!(s["steps"], 300);
    assert_eq!(s["deploy"]["mode"], "realtime");
    let age = &s["command_age_s"];
    // A robot's first command needs its neighbours' first messages: the world holds it still
    // for the first few steps, and counts an age for every other robot-step.
    let held: u64 = s["deploy"]["held_steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h.as_u64().unwrap())
        .sum();
    assert!(held <= 6 * 10, "{s}");
    assert_eq!(age["count"].as_u64().unwrap() + held, 6 * 300, "{s}");
    // The world integrates at the end of each step's tick, so an age is at least dt; at most
    // one step late at the 99th percentile.
    let p99 = age["p99"].as_f64().unwrap();
    assert!(p99 <= 2.0 * dt, "p99 command age {p99} s > 2 dt: {s}");
    assert!(age["p50"].as_f64().unwrap() >= dt * 0.99, "{s}");
    assert_eq!(s["alarms"], serde_json::json!([]), "{s}");
    assert_eq!(s["deploy"]["lost_robots"], serde_json::json!([]));
    assert_eq!(s["edges_kept"], true, "{s}");
    // Five adaptive gains, reported by the robots; every robot's samples admitted.
    assert_eq!(s["gains_final"].as_array().unwrap().len(), 5, "{s}");
    assert_eq!(s["deploy"]["unreported_robots"], serde_json::json!([]));
    assert_eq!(s["deploy"]["messages_ignored"]["sequence"], 0);
    let r = rows(&dir.path().join("R.csv"));
    assert_eq!(r.len(), 301);
    // The leader (robot 4) moves forward at 0.1 m/s: about 0.3 m in 3 s.
    let dx = r[300][1 + 3 * 3] - r[0][1 + 3 * 3];
    assert!((dx - 0.3).abs() < 0.05, "leader moved {dx} m");
}

/// The messages of the MCAP log `path` by topic (JSON payloads, in the file's order), after
/// checking that the log is complete (summary section and footer) and no `.part` is left
/// beside it.
fn log_topics(path: &Path) -> std::collections::BTreeMap<String, Vec<serde_json::Value>> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished log has a summary section");
    let dir = path.parent().unwrap();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        assert!(!name.ends_with(".part"), "{name} left beside the log");
    }
    let mut out: std::collections::BTreeMap<String, Vec<serde_json::Value>> = Default::default();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        // Every message at 1 s + its `t`, as in `fov run`'s log.
        if let Some(t) = v["t"].as_f64() {
            assert_eq!(m.log_time, 1_000_000_000 + (t * 1e9).round() as u64);
        }
        out.entry(m.channel.topic.clone()).or_default().push(v);
    }
    let stats = summary.stats.unwrap();
    let total: usize = out.values().map(Vec::len).sum();
    assert_eq!(stats.message_count, total as u64);
    out
}

/// Every `/deploy/poses` message's poses equal the CSV's row of the same index, bit for bit
/// after parsing, and its time the row's.
fn poses_are_the_csvs(poses: &[serde_json::Value], csv: &[Vec<f64>]) {
    assert_eq!(poses.len(), csv.len());
    for (p, row) in poses.iter().zip(csv) {
        assert_eq!(p["t"].as_f64().unwrap().to_bits(), row[0].to_bits());
        let flat: Vec<f64> = p["pose"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|xyz| xyz.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()))
            .collect();
        assert_eq!(flat.len(), row.len() - 1);
        for (a, b) in flat.iter().zip(&row[1..]) {
            assert_eq!(a.to_bits(), b.to_bits(), "{p} vs {row:?}");
        }
    }
}

#[test]
fn realtime_out_writes_the_worlds_log_of_what_it_holds() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let sc = short(dir.path(), "paper", 2.0, "");
    let (code, out, err) = fov_in(
        dir.path(),
        &[
            "deploy",
            &sc,
            "--realtime",
            "--csv",
            "R.csv",
            "--out",
            "R.mcap",
            "--json",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    assert_eq!(s["outputs"]["log"], "R.mcap");
    let steps = s["steps"].as_u64().unwrap() as usize;
    assert_eq!(steps, 200);
    let log = log_topics(&dir.path().join("R.mcap"));
    let topics: Vec<&str> = log.keys().map(String::as_str).collect();
    assert_eq!(
        topics,
        [
            "/deploy/commands",
            "/deploy/edges",
            "/deploy/measurements",
            "/deploy/poses",
            "/scene",
            "/summary"
        ],
        "no event in a run without faults"
    );
    for t in [
        "/scene",
        "/deploy/measurements",
        "/deploy/edges",
        "/deploy/commands",
    ] {
        assert_eq!(log[t].len(), steps, "{t}");
    }
    poses_are_the_csvs(&log["/deploy/poses"], &rows(&dir.path().join("R.csv")));
    // The summary message is the --json object.
    assert_eq!(log["/summary"].len(), 1);
    let mut logged = log["/summary"][0].clone();
    let mut printed = s.clone();
    assert_eq!(logged["outputs"], printed["outputs"]);
    // The wall time is measured before the log closes and printed after; the rest is equal.
    logged.as_object_mut().unwrap().remove("wall_s");
    printed.as_object_mut().unwrap().remove("wall_s");
    assert_eq!(logged, printed);
    // The commands: held robots as the summary counts them; one age a robot-step not held,
    // the largest the summary's (exact) maximum.
    let mut held = [0u64; 6];
    let mut ages = 0u64;
    let mut age_max = 0.0f64;
    for (k, c) in log["/deploy/commands"].iter().enumerate() {
        assert_eq!(c["step"], k);
        for r in c["robots"].as_array().unwrap() {
            let i = r["robot"].as_u64().unwrap() as usize - 1;
            if r["held"].is_null() {
                ages += 1;
                let age = r["age_s"].as_f64().unwrap();
                assert!(age > 0.0, "{c}");
                age_max = age_max.max(age);
                assert!(r["answered_step"].as_u64().unwrap() <= k as u64, "{c}");
            } else {
                assert_eq!(r["held"], "no command", "{c}");
                held[i] += 1;
            }
        }
    }
    assert_eq!(serde_json::json!(held), s["deploy"]["held_steps"]);
    assert_eq!(ages, s["command_age_s"]["count"].as_u64().unwrap());
    assert_eq!(age_max, s["command_age_s"]["max"].as_f64().unwrap());
    // The edges: the FOV test at the true poses; all inside (edges_kept), as the scene shows.
    for (e, sc) in log["/deploy/edges"].iter().zip(&log["/scene"]) {
        assert_eq!(e["inside_count"], 5, "{e}");
        let entities = sc["entities"].as_array().unwrap();
        assert_eq!(entities.len(), 7);
        assert_eq!(entities[6]["id"], "edges");
        assert_eq!(
            entities[6]["lines"][0]["points"].as_array().unwrap().len(),
            10
        );
    }
    // The measurements: absolute sensing, six positions, no camera.
    let m0 = &log["/deploy/measurements"][0];
    assert_eq!(m0["position_m"].as_array().unwrap().len(), 6);
    assert!(m0.get("camera_m").is_none());
    // The log's per-step topics are at t_k, the poses at t_0..t_S.
    assert_eq!(
        log["/deploy/commands"][steps - 1]["t"],
        log["/deploy/poses"][steps - 1]["t"]
    );
}

#[test]
fn sigterm_to_a_realtime_deploy_finishes_its_log_and_csv() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let sc = short(dir.path(), "paper-nominal", 60.0, "");
    let mut parent = std::process::Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(dir.path())
        .args([
            "deploy",
            &sc,
            "--realtime",
            "--csv",
            "I.csv",
            "--out",
            "I.mcap",
            "--json",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while children_of(parent.id()).len() < 7 {
        assert!(t0.elapsed() < Duration::from_secs(20));
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(2500));
    let sent = std::process::Command::new("kill")
        .args(["-TERM", &parent.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let mut stdout = String::new();
    std::io::Read::read_to_string(parent.stdout.as_mut().unwrap(), &mut stdout).unwrap();
    assert_eq!(parent.wait().unwrap().code(), Some(143));
    let s = json(&stdout);
    let steps = s["steps"].as_u64().unwrap() as usize;
    assert!(steps > 50 && steps < 6000, "{s}");
    assert!(
        s["deploy"]["stopped"]
            .as_str()
            .unwrap()
            .starts_with("interrupted"),
        "{s}"
    );
    let log = log_topics(&dir.path().join("I.mcap"));
    assert_eq!(log["/deploy/commands"].len(), steps);
    assert_eq!(log["/summary"][0]["steps"], steps);
    poses_are_the_csvs(&log["/deploy/poses"], &rows(&dir.path().join("I.csv")));
}

#[test]
fn a_robot_killed_in_real_time_is_silent_held_still_and_reported() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let sc = short(dir.path(), "paper-nominal", 5.0, "");
    let parent = std::process::Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(dir.path())
        .args([
            "deploy",
            &sc,
            "--realtime",
            "--csv",
            "K.csv",
            "--out",
            "K.mcap",
            "--json",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let kids = loop {
        let kids = children_of(parent.id());
        if kids.len() == 7 {
            break kids;
        }
        assert!(t0.elapsed() < Duration::from_secs(20), "{kids:?}");
        std::thread::sleep(Duration::from_millis(50));
    };
    // Into the run (the world's start waits for every robot), then SIGKILL robot 3.
    std::thread::sleep(Duration::from_millis(2500));
    let victim = robot_process(&kids, 3);
    let sent = std::process::Command::new("kill")
        .args(["-KILL", &victim.to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let out = parent.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "a robot died: {err}");
    assert!(err.contains("robot 3"), "{err}");
    for k in kids {
        assert!(!running(k), "child {k} still runs");
    }
    let s = json(&String::from_utf8_lossy(&out.stdout));
    assert_eq!(s["steps"], 500, "the run went on to its end: {s}");
    assert_eq!(s["deploy"]["lost_robots"], serde_json::json!([3]), "{s}");
    assert_eq!(
        s["deploy"]["unreported_robots"],
        serde_json::json!([3]),
        "{s}"
    );
    // Robot 3's neighbours (2 sees it, it sees 4) raised `silent` alarms about it.
    let alarms = s["alarms"].as_array().unwrap();
    let by: Vec<u64> = alarms
        .iter()
        .filter(|a| a["kind"] == "silent" && a["robot"] == 3)
        .map(|a| a["by"].as_u64().unwrap())
        .collect();
    assert!(by.contains(&2) && by.contains(&4), "{alarms:?}");
    assert!(alarms.iter().all(|a| a["robot"] == 3), "{alarms:?}");
    // The world held robot 3 still from its death to the end; the CSV is complete.
    let r = rows(&dir.path().join("K.csv"));
    assert_eq!(r.len(), 501);
    let held = s["deploy"]["held_steps"][2].as_u64().unwrap();
    assert!(held > 50 && held < 450, "{s}");
    let x3 = |row: &Vec<f64>| (row[7], row[8], row[9]);
    let still_from = (1..=500)
        .rev()
        .find(|&k| x3(&r[k]) != x3(&r[k - 1]))
        .unwrap();
    let still = (500 - still_from) as u64;
    // Held from its death to the end, and for its first few steps (before its first command).
    assert!(still <= held && held - still <= 10, "{still} {held}");
    // Every alarm came within half a second of simulated time of the robot's last move.
    let last_move_t = r[still_from][0];
    for a in alarms {
        let t = a["t_s"].as_f64().unwrap();
        assert!(
            (t - last_move_t).abs() < 0.6,
            "alarm at {t} s, last move {last_move_t} s"
        );
    }
    // The log is complete and holds what the summary says: the poses of the CSV, robot 3's
    // loss and its neighbours' `silent` alarms as events, robot 3 held `lost` to the end.
    let log = log_topics(&dir.path().join("K.mcap"));
    poses_are_the_csvs(&log["/deploy/poses"], &r);
    let events = &log["/deploy/events"];
    let lost: Vec<&serde_json::Value> = events.iter().filter(|e| e["kind"] == "lost").collect();
    assert_eq!(lost.len(), 1, "{events:?}");
    assert_eq!(lost[0]["robot"], 3);
    let silent = events.iter().filter(|e| e["kind"] == "silent").count();
    assert_eq!(silent, alarms.len(), "{events:?}");
    let commands = &log["/deploy/commands"];
    assert_eq!(commands.len(), 500);
    assert_eq!(commands[499]["robots"][2]["held"], "lost");
    assert_eq!(commands[499]["held"], serde_json::json!([3]));
    let held_in_log = commands
        .iter()
        .filter(|c| !c["robots"][2]["held"].is_null())
        .count() as u64;
    assert_eq!(held_in_log, held);
}

#[test]
fn a_robot_given_another_scenario_than_the_worlds_stops_naming_it() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let a = short(dir.path(), "paper-nominal", 2.0, "");
    let b = dir.path().join("other.toml");
    std::fs::write(
        &b,
        std::fs::read_to_string(dir.path().join(&a))
            .unwrap()
            .replace("t_final_s = 2.0", "t_final_s = 3.0"),
    )
    .unwrap();
    let ports = free_ports(7).join(",");
    let mut world = std::process::Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(dir.path())
        .args(["world", &a, "--ports", &ports, "--timeout-s", "30"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let (code, _, err) = fov_in(
        dir.path(),
        &[
            "robot",
            "other.toml",
            "--id",
            "1",
            "--ports",
            &ports,
            "--timeout-s",
            "30",
        ],
    );
    let _ = world.kill();
    let _ = world.wait();
    assert!(t0.elapsed() < Duration::from_secs(15), "not at the timeout");
    one_line_error(code, &err, &["the world", "another scenario"]);
    // A port in use is named.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let p = taken.local_addr().unwrap().port();
    let (code, _, err) = fov_in(
        dir.path(),
        &["world", &a, "--ports", &format!("{p},1,2,3,4,5,6")],
    );
    one_line_error(
        code,
        &err,
        &["--ports", &format!("port {p}"), "the world's"],
    );
}

#[test]
fn a_killed_robot_started_again_rejoins_in_real_time() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let sc = short(dir.path(), "paper-nominal", 7.0, "");
    let ports = free_ports(7).join(",");
    let fov = env!("CARGO_BIN_EXE_fov");
    let start = |args: &[&str]| {
        std::process::Command::new(fov)
            .current_dir(dir.path())
            .args(args)
            .args(["--realtime", "--ports", &ports, "--timeout-s", "20"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    let world = start(&["world", &sc, "--json"]);
    let mut robots: Vec<_> = (1..=6)
        .map(|i| start(&["robot", &sc, "--id", &i.to_string()]))
        .collect();
    std::thread::sleep(Duration::from_millis(2500));
    robots[2].kill().unwrap();
    robots[2].wait().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    robots[2] = start(&["robot", &sc, "--id", "3"]);
    let out = world.wait_with_output().unwrap();
    for mut r in robots {
        assert!(r.wait().unwrap().success());
    }
    assert_eq!(out.status.code(), Some(4), "a robot died");
    let s = json(&String::from_utf8_lossy(&out.stdout));
    assert_eq!(s["steps"], 700);
    // Held still from its death until the new process's first command: about 1.5 s, not the
    // 4.5 s to the end; its report came from the new process.
    let held = s["deploy"]["held_steps"][2].as_u64().unwrap();
    assert!((100..=350).contains(&held), "{s}");
    assert_eq!(
        s["deploy"]["unreported_robots"],
        serde_json::json!([]),
        "{s}"
    );
    // Its neighbours raised `silent` and cleared it when they heard it again.
    let alarms = s["alarms"].as_array().unwrap();
    let cleared: Vec<u64> = alarms
        .iter()
        .filter(|a| a["robot"] == 3 && a["t_end_s"].as_f64().is_some())
        .map(|a| a["by"].as_u64().unwrap())
        .collect();
    assert!(cleared.contains(&2) && cleared.contains(&4), "{alarms:?}");
}

#[test]
fn robots_grouped_in_processes_give_fov_runs_csv() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let sc = short(dir.path(), "paper", 1.0, "");
    // Robots 1–4 in one process, 5–6 in another: three processes in all.
    let (code, out, err) = fov_in(
        dir.path(),
        &[
            "deploy",
            &sc,
            "--lockstep",
            "--robots-per-process",
            "4",
            "--csv",
            "G.csv",
            "--json",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    assert_eq!(s["deploy"]["processes"], 2);
    assert_eq!(s["deploy"]["robots_per_process"], 4);
    let (code, _, err) = fov_in(dir.path(), &["run", &sc, "--no-log", "--csv", "B.csv"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        std::fs::read(dir.path().join("G.csv")).unwrap()
            == std::fs::read(dir.path().join("B.csv")).unwrap()
    );
    // A process starts at the first of its robots.
    let (code, _, err) = fov_in(
        dir.path(),
        &[
            "robot",
            &sc,
            "--id",
            "2",
            "--robots-per-process",
            "4",
            "--ports",
            "1,2,3",
        ],
    );
    one_line_error(
        code,
        &err,
        &["--id", "the first robot of a process of 4", "found 2"],
    );
    let (code, _, err) = fov_in(
        dir.path(),
        &["deploy", &sc, "--lockstep", "--robots-per-process", "7"],
    );
    one_line_error(
        code,
        &err,
        &[
            "--robots-per-process",
            "between 1 and the 6 robots",
            "found 7",
        ],
    );
}

#[test]
fn realtime_injects_the_scenarios_network_on_the_robots_messages() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    // The law's messages between the robots, delayed 50 ms (+ up to 20 ms) and lost at 30 %.
    let net = "\n[network]\ndelay_s = 0.05\njitter_s = 0.02\nloss = 0.3\nseed = 7\n";
    let sc = short(dir.path(), "paper-nominal", 3.0, "");
    std::fs::write(&sc, std::fs::read_to_string(&sc).unwrap() + net).unwrap();
    let (code, out, err) = fov_in(dir.path(), &["deploy", &sc, "--realtime", "--json"]);
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    let inj = &s["deploy"]["injected"];
    let (seen, lost) = (
        inj["messages"].as_f64().unwrap(),
        inj["lost"].as_f64().unwrap(),
    );
    // Five robots read a head's position every step: about 5 × 300 messages.
    assert!(seen > 1000.0, "{s}");
    let p = lost / seen;
    assert!((p - 0.3).abs() < 0.05, "lost {lost} of {seen}: {s}");
    assert_eq!(s["edges_kept"], true, "{s}");
    // Without the section nothing is injected.
    let plain = short(dir.path(), "paper-nominal", 1.0, "");
    let (code, out, err) = fov_in(dir.path(), &["deploy", &plain, "--realtime", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json(&out)["deploy"]["injected"], serde_json::Value::Null);
}

#[test]
fn realtime_robots_broadcast_at_the_networks_rate() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    // 10 Hz at dt = 0.01 s: a broadcast every 10th step (fov_core::network's k_s = 10 s).
    let net = "\n[network]\nrate_hz = 10.0\n";
    let sc = short(dir.path(), "paper-nominal", 3.0, "");
    std::fs::write(&sc, std::fs::read_to_string(&sc).unwrap() + net).unwrap();
    let (code, out, err) = fov_in(dir.path(), &["deploy", &sc, "--realtime", "--json"]);
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    let inj = &s["deploy"]["injected"];
    let count = |k: &str| inj[k].as_u64().unwrap();
    // Each robot acts on about 300 steps and broadcasts its position at about 30 of them:
    // steps 0, 10, ..., 290 (or the first it acts on after each), so 30 ± 2 per robot.
    let broadcasts = count("broadcasts");
    assert!((6 * 28..=6 * 31).contains(&broadcasts), "{s}");
    // The position of every other step a robot acts on is not sent: one message a step, so
    // broadcasts + unsent are the robot-steps acted on, at most 6 × 300 (a loaded machine
    // makes a robot skip steps: it acts on the newest measurement).
    let unsent = count("unsent");
    assert!(unsent + broadcasts <= 6 * 300 && unsent >= 6 * 150, "{s}");
    // Robot i receives the broadcasts of its one head (robot 4, the leader, sees none): about
    // rate_hz × 3 s = 30 each, a couple fewer for those still on their way at the end.
    let by_robot: Vec<u64> = inj["messages_by_robot"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    for (i, &m) in by_robot.iter().enumerate() {
        if i == 3 {
            assert_eq!(m, 0, "{s}");
        } else {
            assert!(
                (27..=31).contains(&m),
                "robot {}: {m} broadcasts received: {s}",
                i + 1
            );
        }
    }
    assert_eq!(count("messages"), by_robot.iter().sum::<u64>());
    assert_eq!(count("lost"), 0);
    // The robots act on the newest position they hold: the chain stays inside its FOVs.
    assert_eq!(s["edges_kept"], true, "{s}");
    // The section acts here: no warning that it has no effect without a detector.
    assert!(!err.contains("[network]"), "{err}");
}

#[test]
fn robots_stop_when_the_world_dies() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let sc = short(dir.path(), "paper-nominal", 30.0, "");
    let ports = free_ports(7).join(",");
    let start = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_fov"))
            .current_dir(dir.path())
            .args(args)
            .args(["--realtime", "--ports", &ports, "--timeout-s", "20"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut world = start(&["world", &sc]);
    let robots: Vec<_> = (1..=6)
        .map(|i| start(&["robot", &sc, "--id", &i.to_string()]))
        .collect();
    std::thread::sleep(Duration::from_millis(2000));
    world.kill().unwrap();
    world.wait().unwrap();
    let t0 = Instant::now();
    for r in robots {
        let out = r.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains("the world's process was lost"), "{err}");
    }
    assert!(t0.elapsed() < Duration::from_secs(10), "not at a timeout");
}

/// The detector's alarms of a summary (`silent` ones left out), as (kind, robot, edge) with
/// the time of the first of each.
fn named(s: &serde_json::Value) -> std::collections::BTreeMap<(String, u64, String), f64> {
    let mut out = std::collections::BTreeMap::new();
    for a in s["alarms"].as_array().unwrap() {
        if a["kind"] == "silent" {
            continue;
        }
        let key = (
            a["kind"].as_str().unwrap().to_string(),
            a["robot"].as_u64().unwrap(),
            a["edge"].to_string(),
        );
        out.entry(key).or_insert(a["t_s"].as_f64().unwrap());
    }
    out
}

#[test]
fn realtime_detector_names_the_faults_fov_run_names() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    // paper-detector for 4 s (four 1 s windows): `fov run` names the sensor attack on robot 3
    // and the actuator faults on robots 1, 2, 5 and 6 at the end of the first window.
    let sc = short(dir.path(), "paper-detector", 4.0, "");
    let (code, ran, err) = fov_in(dir.path(), &["run", &sc, "--no-log", "--json"]);
    assert_eq!(code, 0, "{err}");
    let want = named(&json(&ran));
    assert_eq!(want.len(), 5, "{ran}");
    let log = dir.path().join("rt.mcap");
    let log_arg = log.to_str().unwrap();
    let (code, out, err) = fov_in(
        dir.path(),
        &["deploy", &sc, "--realtime", "--json", "--out", log_arg],
    );
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    let got = named(&s);
    // The log's `/deploy/events` hold the detectors' alarms: the summary's records.
    let events = log_topics(&log)
        .remove("/deploy/events")
        .unwrap_or_default();
    let logged: Vec<&serde_json::Value> = events
        .iter()
        .filter(|e| e["kind"] == "alarm")
        .map(|e| &e["alarm"])
        .collect();
    let summarized: Vec<&serde_json::Value> = s["alarms"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["kind"] != "silent")
        .collect();
    let key = |a: &&serde_json::Value| format!("{} {}", a["kind"], a["robot"]);
    assert_eq!(logged.len(), summarized.len(), "{events:?}");
    assert_eq!(
        logged
            .iter()
            .map(key)
            .collect::<std::collections::BTreeSet<_>>(),
        summarized.iter().map(key).collect(),
        "{events:?}"
    );
    // The same kinds on the same robots; each first raised within one window of fov run's.
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>(),
        "{s}"
    );
    for (k, t) in &got {
        assert!((t - want[k]).abs() <= 1.0 + 1e-9, "{k:?} at {t} s: {s}");
    }
    let d = &s["deploy"]["detector"];
    let count = |k: &str| d[k].as_u64().unwrap();
    assert_eq!(count("wait_steps"), 50, "{s}");
    // Six robots, four windows each; the last may be open when the world stops.
    assert!(count("windows_decided") >= 6 * 3, "{s}");
    assert!(count("windows_partial") <= count("windows_decided"), "{s}");
    // Five edges, up to 400 camera samples each, nearly all matched on loopback.
    let (matched, unmatched) = (count("samples_matched"), count("samples_unmatched"));
    assert!(matched + unmatched <= 5 * 400, "{s}");
    assert!(matched >= 5 * 300 && unmatched * 20 <= matched, "{s}");
    // With reactions: the sensor alarm on robot 3 makes its neighbours distrust it.
    std::fs::write(
        &sc,
        std::fs::read_to_string(&sc).unwrap() + "\n[reaction]\n",
    )
    .unwrap();
    let (code, out, err) = fov_in(dir.path(), &["deploy", &sc, "--realtime", "--json"]);
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    let r = s["reactions"].as_array().unwrap();
    assert_eq!(r.len(), 1, "{s}");
    assert_eq!(
        (&r[0]["kind"], &r[0]["robot"]),
        (&"distrust".into(), &3.into())
    );
    assert!(r[0]["t_start_s"].as_f64().unwrap() <= 2.0 + 1e-9, "{s}");
}

#[test]
fn realtime_detector_raises_no_false_alarm_without_faults() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    // paper-detector without its faults, relative sensing, 1 cm white noise on every position
    // and camera (the noise the thresholds assume), 10 s: at 0.01 false alarms an hour by
    // design, none is expected in 60 robot-windows.
    let base =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns/scenarios/relative-noise.toml");
    let toml = std::fs::read_to_string(base).unwrap();
    assert!(toml.contains("t_final_s = 120.0\n"));
    let sc = dir.path().join("quiet.toml");
    std::fs::write(
        &sc,
        toml.replace("t_final_s = 120.0\n", "t_final_s = 10.0\n"),
    )
    .unwrap();
    let sc = sc.display().to_string();
    let (code, out, err) = fov_in(dir.path(), &["deploy", &sc, "--realtime", "--json"]);
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    assert_eq!(named(&s).len(), 0, "{s}");
    let d = &s["deploy"]["detector"];
    assert!(d["windows_decided"].as_u64().unwrap() >= 6 * 8, "{s}");
    assert!(d["samples_matched"].as_u64().unwrap() >= 5 * 800, "{s}");
}

#[test]
fn a_robot_killed_while_the_detector_runs_leaves_partial_windows_and_no_false_alarm() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let sc = short(dir.path(), "paper-detector", 6.0, "");
    let parent = std::process::Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(dir.path())
        .args(["deploy", &sc, "--realtime", "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let kids = loop {
        let kids = children_of(parent.id());
        if kids.len() == 7 {
            break kids;
        }
        assert!(t0.elapsed() < Duration::from_secs(20), "{kids:?}");
        std::thread::sleep(Duration::from_millis(50));
    };
    // Past the first window's alarms, then SIGKILL robot 2 (it sees 3, 1 sees it).
    std::thread::sleep(Duration::from_millis(3000));
    let sent = std::process::Command::new("kill")
        .args(["-KILL", &robot_process(&kids, 2).to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let out = parent.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "a robot died: {err}");
    let s = json(&String::from_utf8_lossy(&out.stdout));
    assert_eq!(s["deploy"]["lost_robots"], serde_json::json!([2]), "{s}");
    // Its neighbours decide their windows without its messages once the deadline passes: the
    // detector's alarms are still fov run's five of the first window, and no other.
    let got = named(&s);
    assert_eq!(got.len(), 5, "{s}");
    assert!(got.values().all(|&t| t <= 2.0 + 1e-9), "{s}");
    let d = &s["deploy"]["detector"];
    let count = |k: &str| d[k].as_u64().unwrap();
    // Robot 1's camera samples of robot 2 went unmatched from its death on (about 3 s).
    assert!(count("samples_unmatched") >= 100, "{s}");
    assert!(count("messages_missing") >= 1, "{s}");
    assert!(count("windows_partial") >= 2, "{s}");
    // The five others went on deciding their windows.
    assert!(count("windows_decided") >= 5 * 4, "{s}");
}
