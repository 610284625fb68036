//! SIGINT, SIGTERM and SIGHUP at random moments of long commands

use crate::cases::Gen;
use crate::check::{csv_complete, mcap_complete, message_problems, outputs_complete};
use crate::exec::{kill, spawn, wait};
use std::path::Path;
use std::time::{Duration, Instant};

/// From the signal to the end of the process, at most: the 1 s of a prompt stop plus the
/// writing of the bounded buffers (the MCAP chunk and index, the CSV's buffer, a campaign's
/// runs in flight), with room for a debug binary on a loaded machine.
pub(crate) const STOP_LIMIT: Duration = Duration::from_secs(3);

/// The long commands: a run with a log and a CSV of every 10th step, a run of 300 robots
/// recording every step, a campaign of 200 runs of 250 s, and the graph report of a 200 000-robot chain.
pub(crate) const TARGETS: &[&str] = &["run", "run-swarm", "campaign", "check-graph"];
pub(crate) const SIGNALS: &[(&str, i32)] = &[("INT", 2), ("TERM", 15), ("HUP", 1)];

/// The files and arguments of a target, and the latest moment (ms after the start) a signal
/// is sent at.
fn target(name: &str) -> (Vec<(String, String)>, Vec<String>, u64) {
    let paper = fov_sim::scenario::BUILTINS
        .iter()
        .find(|b| b.0 == "paper-nominal")
        .expect("paper-nominal is a built-in")
        .1;
    let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    match name {
        "run" => (
            vec![(
                "long.toml".into(),
                paper.replace("t_final_s = 250.0", "t_final_s = 100000.0"),
            )],
            args(&[
                "run",
                "long.toml",
                "--out",
                "l.mcap",
                "--csv",
                "l.csv",
                "--json",
                "--log-every",
                "10",
            ]),
            1500,
        ),
        "run-swarm" => (
            vec![(
                "chain.toml".into(),
                "name = \"chain\"\nt_final_s = 1000.0\n[formation]\nkind = \"chain\"\nrobots = 300\nspacing_m = 3.85\n".into(),
            )],
            args(&[
                "run", "chain.toml", "--out", "l.mcap", "--csv", "l.csv", "--json",
            ]),
            1500,
        ),
        "campaign" => (
            vec![(
                "spec.toml".into(),
                "base = \"paper-nominal\"\nruns = 100\n\n[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0]\n".into(),
            )],
            args(&["campaign", "spec.toml", "--out", "out", "--threads", "2", "--json"]),
            1500,
        ),
        _ => (
            vec![(
                "big.toml".into(),
                "name = \"big\"\nt_final_s = 1.0\n[formation]\nkind = \"chain\"\nrobots = 200000\nspacing_m = 3.85\n".into(),
            )],
            args(&["check-graph", "big.toml", "--json"]),
            900,
        ),
    }
}

/// The result of one signal case: how long the process took to end after the signal.
pub(crate) struct SignalCase {
    pub(crate) label: String,
    pub(crate) stop: Duration,
    pub(crate) result: Result<&'static str, String>,
}

/// One signal case: `target` started in `dir`, `signal` sent after a delay drawn from `seed`.
pub(crate) fn signal_case(dir: &Path, name: &str, signal: (&str, i32), seed: u64) -> SignalCase {
    let (files, args, latest_ms) = target(name);
    let mut inputs = Vec::new();
    for (f, text) in &files {
        let p = dir.join(f);
        std::fs::write(&p, text).expect("the case folder is writable");
        inputs.push(p);
    }
    let mut g = Gen::new(seed);
    let delay = Duration::from_millis(g.below_u64(latest_ms + 1));
    let label = format!(
        "{name} SIG{} after {} ms (seed {seed:#018x})",
        signal.0,
        delay.as_millis()
    );
    let started = Instant::now();
    let child = spawn(dir, &args, &[]);
    let pid = child.id();
    std::thread::sleep(delay);
    let sent = Instant::now();
    kill(pid, signal.0);
    let ended = wait(child, started, delay + Duration::from_secs(30));
    let stop = ended.elapsed.saturating_sub(sent.duration_since(started));
    let result = judge(dir, name, signal.1, &ended, stop, &inputs);
    SignalCase {
        label,
        stop,
        result,
    }
}

fn judge(
    dir: &Path,
    name: &str,
    signum: i32,
    e: &crate::exec::Ended,
    stop: Duration,
    inputs: &[std::path::PathBuf],
) -> Result<&'static str, String> {
    let stderr = String::from_utf8_lossy(&e.stderr);
    let stdout = String::from_utf8_lossy(&e.stdout);
    if e.timed_out {
        return Err(format!("did not end after the signal: {stderr}"));
    }
    if stop > STOP_LIMIT {
        return Err(format!(
            "ended {:.2} s after the signal (at most {:?})",
            stop.as_secs_f64(),
            STOP_LIMIT
        ));
    }
    outputs_complete(dir, inputs)?;
    if let Some(p) = message_problems(&stderr) {
        return Err(format!("{p}\n--- stderr ---\n{stderr}"));
    }
    match (e.code, e.signal) {
        // Before the command's handlers are installed (`sh` or the binary's first instructions)
        // the signal's default action ends the process: as clean as an exit with 128 + signal.
        (None, Some(s)) if s == signum => return Ok("ended by the signal"),
        (Some(0), _) if name == "check-graph" => {
            serde_json::from_str::<serde_json::Value>(stdout.trim())
                .map_err(|err| format!("stdout is not JSON ({err})"))?;
            return Ok("finished first");
        }
        // A report cut where the signal came: it ends at once, as it has nothing to finish.
        (Some(c), _) if c == 128 + signum && name == "check-graph" => return Ok("ended at once"),
        (Some(c), _) if c == 128 + signum => {}
        other => {
            return Err(format!(
                "ended with {other:?}, expected status {} (stderr: {})",
                128 + signum,
                stderr.trim()
            ));
        }
    }
    if stdout.trim().is_empty() {
        // Interrupted before any output was created (reading the input, building).
        for f in ["l.mcap", "l.csv", "out/runs.csv"] {
            if dir.join(f).exists() && name != "campaign" {
                return Err(format!("{f} written, but no summary printed"));
            }
        }
        return Ok("stopped before its outputs");
    }
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).map_err(|err| {
        format!(
            "stdout is not one JSON value ({err}): {}",
            crate::check::head(&stdout)
        )
    })?;
    match name {
        "run" | "run-swarm" => {
            let reason = v["stopped"]["reason"].as_str().unwrap_or("");
            if !reason.contains("interrupted") {
                return Err(format!("the summary does not say interrupted: {v}"));
            }
            let steps = v["steps"].as_u64().ok_or("no steps in the summary")?;
            let logged = mcap_complete(&dir.join("l.mcap"))?;
            if logged != steps {
                return Err(format!(
                    "the log's summary has {logged} steps, stdout {steps}"
                ));
            }
            let every = if name == "run" { 10 } else { 1 };
            let rows = csv_complete(&dir.join("l.csv"))? as u64;
            if rows != steps.div_ceil(every) + 1 {
                return Err(format!(
                    "{rows} CSV rows after {steps} steps (every {every})"
                ));
            }
        }
        "campaign" => {
            if v["interrupted"].as_bool() != Some(true) {
                return Err(format!("the summary does not say interrupted: {v}"));
            }
            let rows = csv_complete(&dir.join("out/runs.csv"))? as u64;
            if Some(rows) != v["runs"].as_u64() {
                return Err(format!(
                    "runs.csv has {rows} rows, the summary {}",
                    v["runs"]
                ));
            }
        }
        _ => unreachable!("check-graph returned above"),
    }
    Ok("interrupted, outputs complete")
}
