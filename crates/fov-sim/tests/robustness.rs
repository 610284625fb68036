//! The `fov` command under bad input and interruption: each case is a regression test of a
//! failure seen by a user (refused sizes, lost or clobbered outputs, signals).

mod common;

use common::{builtin_with, fov_in, json, refused};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fov-robust-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn degenerate_horizons_are_refused_before_the_run() {
    let d = scratch("horizon");
    let tiny = builtin_with(&d, "tiny.toml", "paper", |t| {
        t.replace("dt_s = 0.01", "dt_s = 1e-300")
    });
    refused(
        &d,
        &["run", tiny.to_str().unwrap(), "--no-log"],
        &["t_final_s", "max_steps", "1e-300"],
    );
    let huge = builtin_with(&d, "huge.toml", "paper", |t| {
        t.replace("dt_s = 0.01", "dt_s = 1e6")
    });
    refused(
        &d,
        &["run", huge.to_str().unwrap(), "--no-log"],
        &["t_final_s", "at least one step"],
    );
    let zero = builtin_with(&d, "zero.toml", "matlab-n3", |t| {
        let mut out = String::new();
        for line in t.lines() {
            if line.starts_with("steps = ") {
                out.push_str("steps = 0\n");
            } else {
                out.push_str(line);
                out.push('\n');
            }
        }
        out
    });
    refused(
        &d,
        &["run", zero.to_str().unwrap(), "--no-log"],
        &["field `steps`", "at least 1 step"],
    );
    let capped = builtin_with(&d, "capped.toml", "paper", |t| {
        format!("max_steps = 1000\n{t}")
    });
    refused(
        &d,
        &["run", capped.to_str().unwrap(), "--no-log"],
        &["max_steps = 1000", "t_final_s"],
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn check_graph_refuses_sizes_it_cannot_hold() {
    let d = scratch("graph");
    refused(
        &d,
        &[
            "check-graph",
            "--robots",
            "18446744073709551615",
            "--edges",
            "1-2",
        ],
        &["--robots", "18446744073709551615"],
    );
    refused(
        &d,
        &["check-graph", "--robots", "1000000000", "--edges", "1-2"],
        &["--robots"],
    );
    refused(
        &d,
        &["check-graph", "--robots", "3", "--edges", "1-2,2-9"],
        &["--edges", "edges[1]"],
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn outputs_never_overwrite_an_input_or_each_other() {
    let d = scratch("clobber");
    let victim = builtin_with(&d, "victim.toml", "paper-nominal", |t| t);
    let before = std::fs::read(&victim).unwrap();
    let v = victim.to_str().unwrap();
    refused(&d, &["run", v, "--out", v], &["--out", "not an input"]);
    refused(
        &d,
        &["run", v, "--no-log", "--csv", v],
        &["--csv", "not an input"],
    );
    refused(
        &d,
        &["run", v, "--no-log", "--csv-observer", "./victim.toml"],
        &["--csv-observer"],
    );
    refused(
        &d,
        &[
            "run",
            v,
            "--no-log",
            "--csv",
            "a.csv",
            "--csv-observer",
            "a.csv",
        ],
        &["--csv-observer", "same file as --csv"],
    );
    assert_eq!(
        std::fs::read(&victim).unwrap(),
        before,
        "the input is untouched"
    );
    assert!(!d.join("a.csv").exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn minor_input_errors_name_the_field_once() {
    let d = scratch("minor");
    let unnamed = builtin_with(&d, "unnamed.toml", "paper-nominal", |t| {
        t.replacen("name = \"paper-nominal\"", "name = \"\"", 1)
    });
    refused(&d, &["run", unnamed.to_str().unwrap()], &["field `name`"]);
    assert!(!d.join(".mcap").exists());
    let nan = builtin_with(&d, "nan.toml", "paper-nominal", |t| {
        format!("{t}\n[control]\nk_p = nan\n")
    });
    refused(
        &d,
        &["run", nan.to_str().unwrap(), "--no-log"],
        &["field `control.k_p`", "NaN"],
    );
    let bad_enum = builtin_with(&d, "enum.toml", "paper-nominal", |t| {
        format!("integrator = \"rk5\"\n{t}")
    });
    refused(
        &d,
        &["run", bad_enum.to_str().unwrap(), "--no-log"],
        &["integrator", "rk5", "`euler`", "`rk4`"],
    );
    // A missing file is said once, in one line.
    let (code, _, err) = fov_in(&d, &["run", "/no/such/dir/x.toml"]);
    assert_eq!(code, 1);
    assert_eq!(err, "error: /no/such/dir/x.toml: no such file\n");
    let (code, _, err) = fov_in(&d, &["campaign", "/no/such/spec.toml", "--out", "x"]);
    assert_eq!(code, 1);
    assert_eq!(err, "error: /no/such/spec.toml: no such file\n");
    // Negative numbers are values, not flags.
    refused(
        &d,
        &["design-observer", "--a", "1", "--gamma", "-1"],
        &["--gamma", "-1"],
    );
    refused(
        &d,
        &["design-observer", "--a", "1", "--r", "-0.5"],
        &["--r"],
    );
    // A robot that starts outside its neighbour's FOV is announced before the run.
    let outside = builtin_with(&d, "outside.toml", "paper-nominal", |t| {
        t.replacen("position_m = [2.30, 0.0]", "position_m = [2.30, 30.0]", 1)
    });
    let (code, out, err) = fov_in(
        &d,
        &["run", outside.to_str().unwrap(), "--no-log", "--json"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning") && err.contains("edge 1-2") && err.contains("starts outside"),
        "{err}"
    );
    let v = json(&out);
    assert_eq!(v["first_edge_loss"]["t_s"], 0.0);
    let _ = std::fs::remove_dir_all(&d);
}

/// A run of about 10^7 steps: long enough to be interrupted.
fn long_run(dir: &Path, args: &[&str]) -> Child {
    let long = builtin_with(dir, "long.toml", "paper-nominal", |t| {
        t.replace("t_final_s = 250.0", "t_final_s = 100000.0")
    });
    Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(dir)
        .arg("run")
        .arg(long)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("fov starts")
}

/// Waits until a temporary output beside `target` holds at least `bytes` bytes.
fn wait_for_part(dir: &Path, target: &str, bytes: u64) -> PathBuf {
    let t0 = Instant::now();
    loop {
        let part = std::fs::read_dir(dir)
            .unwrap()
            .filter_map(Result::ok)
            .find(|e| {
                let n = e.file_name().to_string_lossy().into_owned();
                n.starts_with(&format!(".{target}.")) && n.ends_with(".part")
            });
        if let Some(p) = part
            && p.metadata().unwrap().len() >= bytes
        {
            return p.path();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no progress on {target}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig}");
}

/// Every message of a complete MCAP file, and the run summary in its `/summary` message.
fn read_complete_mcap(path: &Path) -> (u64, serde_json::Value) {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .expect("summary section readable")
        .expect("the file has a summary section");
    let count = summary.stats.as_ref().unwrap().message_count;
    let mut last = None;
    let mut seen = 0u64;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.expect("every message reads");
        seen += 1;
        if m.channel.topic == "/summary" {
            last = Some(serde_json::from_slice(&m.data).unwrap());
        }
    }
    assert_eq!(seen, count);
    (count, last.expect("a /summary message"))
}

fn csv_rows_complete(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let width = lines.next().unwrap().split(',').count();
    let mut rows = 0;
    for l in lines {
        assert_eq!(l.split(',').count(), width, "a cut row: {l}");
        rows += 1;
    }
    assert!(text.ends_with('\n'));
    rows
}

#[test]
fn sigint_sigterm_and_sighup_finish_every_output_and_exit_with_128_plus_the_signal() {
    for (sig, code) in [("-INT", 130), ("-TERM", 143), ("-HUP", 129)] {
        let d = scratch(&format!("sig{code}"));
        // An existing good file is replaced only by a complete one.
        std::fs::write(d.join("l.mcap"), b"an earlier good log").unwrap();
        let child = long_run(
            &d,
            &[
                "--out",
                "l.mcap",
                "--csv",
                "l.csv",
                "--json",
                "--log-every",
                "10",
            ],
        );
        wait_for_part(&d, "l.mcap", 64 * 1024);
        assert_eq!(
            std::fs::read(d.join("l.mcap")).unwrap(),
            b"an earlier good log"
        );
        let t0 = Instant::now();
        signal(&child, sig);
        let out = child.wait_with_output().unwrap();
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "slow to stop: {:?}",
            t0.elapsed()
        );
        assert_eq!(
            out.status.code(),
            Some(code),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8(out.stdout).unwrap();
        let s = json(&stdout);
        assert!(
            s["stopped"]["reason"]
                .as_str()
                .unwrap()
                .contains("interrupted"),
            "{s}"
        );
        let (messages, logged) = read_complete_mcap(&d.join("l.mcap"));
        assert!(messages > 6, "{messages}");
        assert_eq!(logged["steps"], s["steps"]);
        let rows = csv_rows_complete(&d.join("l.csv"));
        // One row every 10 steps plus the final state.
        assert_eq!(rows as u64, s["steps"].as_u64().unwrap().div_ceil(10) + 1);
        let leftovers: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .filter_map(Result::ok)
            .filter(|e| e.file_name().to_string_lossy().ends_with(".part"))
            .collect();
        assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn after_sigkill_the_log_is_readable_up_to_its_last_complete_chunk() {
    let d = scratch("kill");
    std::fs::write(d.join("k.mcap"), b"an earlier good log").unwrap();
    let mut child = long_run(&d, &["--out", "k.mcap"]);
    // Several 1 MiB chunks.
    let part = wait_for_part(&d, "k.mcap", 3 << 20);
    signal(&child, "-KILL");
    let _ = child.wait();
    assert_eq!(
        std::fs::read(d.join("k.mcap")).unwrap(),
        b"an earlier good log"
    );
    let bytes = std::fs::read(&part).unwrap();
    let mut messages = 0u64;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        match m {
            Ok(_) => messages += 1,
            // The cut chunk at the end.
            Err(_) => break,
        }
    }
    assert!(messages > 1000, "only {messages} messages before the cut");
    let _ = std::fs::remove_dir_all(&d);
}
