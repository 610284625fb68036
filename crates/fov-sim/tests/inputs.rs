//! Bounded inputs and prompt signals: a scenario or campaign file is read within a size limit
//! and, when it is a pipe or a device, within a timeout; a signal is honoured while the input
//! is read and within one recorded row of a large swarm's run; a missing file is named as such.

mod common;

use common::{fov_in, refused, scratch_in};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn scratch(name: &str) -> common::Scratch {
    scratch_in("inputs", name)
}

/// Sends SIGTERM to `child` and waits for it: its output and how long it took to end.
fn terminate(child: std::process::Child) -> (std::process::Output, Duration) {
    let t0 = Instant::now();
    let sent = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let out = child.wait_with_output().unwrap();
    (out, t0.elapsed())
}

fn mkfifo(path: &Path) -> bool {
    Command::new("mkfifo")
        .arg(path)
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn a_device_that_never_ends_is_refused_at_the_size_limit() {
    let d = scratch("zero");
    for cmd in ["run", "campaign", "check-graph"] {
        let err = refused(
            &d,
            &[cmd, "/dev/zero"],
            &[
                "/dev/zero: expected at most",
                "FOV_MAX_INPUT_BYTES",
                "found more",
            ],
        );
        assert_eq!(err.lines().count(), 1, "{err}");
    }
}

#[test]
fn the_size_limit_is_set_by_the_environment_and_a_bad_value_is_named() {
    let d = scratch("limit");
    let (code, text, err) = fov_in(&d, &["show", "paper"]);
    assert_eq!(code, 0, "{err}");
    std::fs::write(d.join("p.toml"), &text).unwrap();
    let run = |limit: &str| {
        Command::new(env!("CARGO_BIN_EXE_fov"))
            .current_dir(&*d)
            .env("FOV_MAX_INPUT_BYTES", limit)
            .args(["check-graph", "p.toml"])
            .output()
            .unwrap()
    };
    let small = run("100");
    assert_eq!(small.status.code(), Some(1));
    let err = String::from_utf8(small.stderr).unwrap();
    assert!(
        err.contains(&format!(
            "expected at most 100 bytes (FOV_MAX_INPUT_BYTES raises the limit), found {} bytes",
            text.len()
        )),
        "{err}"
    );
    assert!(run(&text.len().to_string()).status.success());
    let bad = run("lots");
    assert_eq!(bad.status.code(), Some(1));
    let err = String::from_utf8(bad.stderr).unwrap();
    assert!(
        err.contains("environment variable FOV_MAX_INPUT_BYTES: expected a whole number of bytes, at least 1, found `lots`"),
        "{err}"
    );
}

#[test]
fn a_named_pipe_nobody_writes_is_refused_after_the_timeout_and_a_signal_ends_the_wait() {
    let d = scratch("fifo");
    let fifo = d.join("spec.toml");
    if !mkfifo(&fifo) {
        eprintln!("mkfifo is not available: skipped");
        return;
    }
    for cmd in ["run", "campaign"] {
        let t0 = Instant::now();
        let out = Command::new(env!("CARGO_BIN_EXE_fov"))
            .current_dir(&*d)
            .env("FOV_INPUT_TIMEOUT_S", "0.5")
            .args([cmd, "spec.toml"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1));
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(
            err.contains(
                "spec.toml: expected the whole input within 0.5 s (FOV_INPUT_TIMEOUT_S raises it)"
            ),
            "{err}"
        );
        assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", t0.elapsed());
    }
    // With the default timeout (10 s), SIGTERM ends the wait at once.
    let child = Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(&*d)
        .args(["campaign", "spec.toml"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let (out, waited) = terminate(child);
    assert!(waited < Duration::from_secs(3), "{waited:?}");
    // Killed by the signal's own exit (143), not by the timeout's refusal (1).
    assert_eq!(
        out.status.code(),
        Some(143),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_missing_file_a_folder_and_an_unknown_name_are_told_apart() {
    let d = scratch("missing");
    std::fs::create_dir_all(d.join("sub")).unwrap();
    for (arg, needle) in [
        ("some/dir/x.yaml", "some/dir/x.yaml: no such file"),
        ("./mine2", "./mine2: no such file"),
        ("Missing.TOML", "Missing.TOML: no such file"),
        ("sub", "sub: expected a file, found a folder"),
        ("mine2", "unknown scenario `mine2`"),
    ] {
        refused(&d, &["run", arg, "--no-log"], &[needle]);
    }
    refused(&d, &["campaign", "nope.toml"], &["nope.toml: no such file"]);
}

#[test]
fn a_file_named_like_a_built_in_is_announced_and_dot_slash_runs_it() {
    let d = scratch("shadow");
    let (code, text, _) = fov_in(&d, &["show", "paper-nominal"]);
    assert_eq!(code, 0);
    std::fs::write(
        d.join("paper"),
        text.replace("t_final_s = 250.0", "t_final_s = 0.5"),
    )
    .unwrap();
    let (code, out, err) = fov_in(&d, &["run", "./paper", "--no-log", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("\"steps\":50"), "{out}");
    assert!(!err.contains("built-in"), "{err}");
    let (code, out, err) = fov_in(&d, &["run", "paper", "--no-log", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("\"steps\":25000"), "{out}");
    assert!(
        err.contains("warning: `paper` is a built-in scenario: the file `paper` in this folder is not read (write `./paper` to run the file)"),
        "{err}"
    );
}

#[test]
fn a_file_too_large_to_parse_under_a_memory_limit_is_refused_with_the_estimate() {
    let d = scratch("memory");
    // 40 MB of comments: within the size limit, but parsing it needs more than 1 GB.
    let mut text = String::from("name = \"huge\"\n");
    let line = format!("# {}\n", "x".repeat(98));
    while text.len() < 40_000_000 {
        text.push_str(&line);
    }
    std::fs::write(d.join("huge.toml"), &text).unwrap();
    let out = Command::new("sh")
        .current_dir(&*d)
        .arg("-c")
        .arg(format!(
            "ulimit -v 1000000 && exec {} run huge.toml --no-log",
            env!("CARGO_BIN_EXE_fov")
        ))
        .output()
        .unwrap();
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("huge.toml: parsing 40000")
            && err.contains("which this process cannot allocate"),
        "{err}"
    );
}

#[test]
fn sigterm_ends_a_large_swarm_run_that_logs_every_step_within_a_few_seconds() {
    let d = scratch("swarm");
    std::fs::write(
        d.join("chain.toml"),
        "name = \"chain\"\nt_final_s = 100.0\n[formation]\nkind = \"chain\"\nrobots = 3000\nspacing_m = 3.85\n",
    )
    .unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(&*d)
        .args([
            "run",
            "chain.toml",
            "--out",
            "c.mcap",
            "--csv",
            "c.csv",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until rows are being written.
    let t0 = Instant::now();
    while !std::fs::read_dir(&*d)
        .unwrap()
        .filter_map(Result::ok)
        .any(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with(".c.csv.") && e.metadata().is_ok_and(|m| m.len() > 1 << 20)
        })
    {
        assert!(t0.elapsed() < Duration::from_secs(120), "no rows written");
        std::thread::sleep(Duration::from_millis(20));
    }
    let (out, waited) = terminate(child);
    assert_eq!(
        out.status.code(),
        Some(143),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // One row of 3000 robots takes a few milliseconds; before, the loop looked at the signal
    // only every 256 steps, i.e. 256 rows later.
    assert!(
        waited < Duration::from_secs(5),
        "stopped only after {waited:?}"
    );
    let summary = common::json(&String::from_utf8(out.stdout).unwrap());
    assert!(
        summary["stopped"]["reason"]
            .as_str()
            .unwrap()
            .contains("SIGTERM"),
        "{summary}"
    );
    assert!(summary["steps"].as_u64().unwrap() < 10_000, "{summary}");
    assert!(d.join("c.mcap").is_file() && d.join("c.csv").is_file());
}
