//! The contract of one command: a correct run, or a clear message

use crate::exec::Ended;
use std::path::{Path, PathBuf};

/// The exit statuses `fov` uses (see `src/main.rs` and the subcommands): 0 success, 1 an error
/// (the message on stderr), 2 a command line clap refuses, 3 a run stopped on a numerical
/// failure (its outputs written up to then).
pub(crate) const STATUSES: [i32; 4] = [0, 1, 2, 3];

/// Longest line of a message: the 200 characters of the project's style, with room for the
/// file names and values a message quotes (and clap's usage line of `fov run`, 233).
pub(crate) const MAX_LINE_CHARS: usize = 240;

/// What a message must never show: panics, allocation failures, Rust's type names.
pub(crate) const FORBIDDEN: &[&str] = &[
    "panicked",
    "RUST_BACKTRACE",
    "memory allocation of",
    "i64",
    "u64",
    "usize",
    "f64",
    "i128",
    "u128",
    "string or map",
    "invalid type:",
];

/// The first 300 characters of `text`.
pub(crate) fn head(text: &str) -> String {
    let mut h: String = text.chars().take(300).collect();
    if h.len() < text.len() {
        h.push('…');
    }
    h
}

/// The problems of a message on stderr (empty: none).
pub(crate) fn message_problems(stderr: &str) -> Option<String> {
    if let Some(word) = FORBIDDEN.iter().find(|w| stderr.contains(**w)) {
        return Some(format!("stderr shows `{word}`"));
    }
    if let Some(line) = stderr.lines().find(|l| l.chars().count() > MAX_LINE_CHARS) {
        return Some(format!(
            "a stderr line of {} characters (at most {MAX_LINE_CHARS}): {}…",
            line.chars().count(),
            line.chars().take(120).collect::<String>()
        ));
    }
    None
}

/// Every file under `dir` (recursively), except those listed in `inputs`.
pub(crate) fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let Ok(t) = e.file_type() else { continue };
            if t.is_dir() {
                stack.push(e.path());
            } else if t.is_file() {
                out.push(e.path());
            }
        }
    }
    out.sort();
    out
}

/// The first bytes of an MCAP file.
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// A complete MCAP file: its summary section reads, every message reads, their number is the
/// summary's, and a `/summary` message holds the run summary. Returns that summary's `steps`.
pub(crate) fn mcap_complete(path: &Path) -> Result<u64, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let summary = mcap::Summary::read(&bytes)
        .map_err(|e| format!("{}: summary unreadable: {e}", path.display()))?
        .ok_or_else(|| format!("{}: no summary section", path.display()))?;
    let count = summary
        .stats
        .as_ref()
        .ok_or_else(|| format!("{}: no statistics record", path.display()))?
        .message_count;
    let mut seen = 0u64;
    let mut steps = None;
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(|e| format!("{}: messages unreadable: {e}", path.display()))?;
    for m in stream {
        let m = m.map_err(|e| format!("{}: message {seen} unreadable: {e}", path.display()))?;
        seen += 1;
        if m.channel.topic == "/summary" {
            let v: serde_json::Value = serde_json::from_slice(&m.data)
                .map_err(|e| format!("{}: /summary is not JSON: {e}", path.display()))?;
            steps = v["steps"].as_u64();
        }
    }
    if seen != count {
        return Err(format!(
            "{}: {seen} messages, the summary says {count}",
            path.display()
        ));
    }
    steps.ok_or_else(|| format!("{}: no /summary message with steps", path.display()))
}

/// A CSV file of whole rows: every record as wide as the header, the last one ended by a new
/// line. Returns the number of records after the header.
pub(crate) fn csv_complete(path: &Path) -> Result<usize, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if bytes.is_empty() {
        return Err(format!("{}: empty", path.display()));
    }
    if !bytes.ends_with(b"\n") {
        return Err(format!("{}: the last row is cut", path.display()));
    }
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(bytes.as_slice());
    let mut rows = 0;
    for rec in r.records() {
        rec.map_err(|e| format!("{}: row {}: {e}", path.display(), rows + 1))?;
        rows += 1;
    }
    Ok(rows)
}

/// Every output under `dir` is complete (MCAP logs, CSV files, campaign summaries), and no
/// temporary `.part` file is left. `inputs` are the files the case wrote itself.
pub(crate) fn outputs_complete(dir: &Path, inputs: &[PathBuf]) -> Result<(), String> {
    for f in files(dir) {
        if inputs.contains(&f) {
            continue;
        }
        let name = f.file_name().map(|n| n.to_string_lossy().into_owned());
        let name = name.unwrap_or_default();
        if name.ends_with(".part") {
            return Err(format!("a temporary file is left: {}", f.display()));
        }
        if name.ends_with(".mcap") || name.ends_with(".csv") {
            // By content: a flag may have put a CSV in `o.mcap`.
            let head = std::fs::read(&f).map(|b| b.starts_with(MCAP_MAGIC));
            if head.unwrap_or(false) {
                mcap_complete(&f)?;
            } else {
                csv_complete(&f)?;
            }
        } else if name.ends_with(".json") {
            let text = std::fs::read_to_string(&f).map_err(|e| format!("{}: {e}", f.display()))?;
            serde_json::from_str::<serde_json::Value>(&text)
                .map_err(|e| format!("{}: not one JSON value: {e}", f.display()))?;
        }
    }
    Ok(())
}

/// What the case expects of a success.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stdout {
    /// Exactly one JSON object.
    Json,
    /// A TOML text (`fov show`).
    Toml,
    /// Anything non-empty (a report, help).
    Text,
}

/// Outcomes of a case that met the contract.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub(crate) enum Outcome {
    /// Exit 0.
    Ran,
    /// Exit 1 or 2 with a clear message.
    Refused,
    /// Exit 3: a run stopped on a numerical failure, its outputs complete.
    Stopped,
}

/// The contract for one finished command.
pub(crate) fn check(
    e: &Ended,
    stdout_kind: Stdout,
    dir: &Path,
    inputs: &[PathBuf],
) -> Result<Outcome, String> {
    let stderr = String::from_utf8_lossy(&e.stderr);
    let stdout = String::from_utf8_lossy(&e.stdout);
    if e.timed_out {
        return Err(format!(
            "no end within {:.1} s: killed (stderr: {})",
            e.elapsed.as_secs_f64(),
            stderr.trim()
        ));
    }
    let Some(code) = e.code else {
        return Err(format!(
            "killed by signal {:?} (stderr: {})",
            e.signal,
            stderr.trim()
        ));
    };
    if !STATUSES.contains(&code) {
        return Err(format!("exit status {code} (stderr: {})", stderr.trim()));
    }
    if let Some(p) = message_problems(&stderr) {
        return Err(format!("{p}\n--- stderr ---\n{stderr}"));
    }
    outputs_complete(dir, inputs)?;
    match code {
        0 | 3 => {
            match stdout_kind {
                Stdout::Json => {
                    let v: serde_json::Value =
                        serde_json::from_str(stdout.trim()).map_err(|err| {
                            format!("stdout is not one JSON value ({err}): {}", head(&stdout))
                        })?;
                    if !v.is_object() {
                        return Err(format!("stdout is not a JSON object: {}", head(&stdout)));
                    }
                }
                Stdout::Toml => {
                    toml::from_str::<toml::Table>(&stdout)
                        .map_err(|err| format!("stdout is not TOML ({err})"))?;
                }
                Stdout::Text if stdout.trim().is_empty() && code == 0 => {
                    return Err("exit 0 with nothing on stdout".into());
                }
                Stdout::Text => {}
            }
            if code == 3 {
                if !stderr.contains("error: ") {
                    return Err(format!("exit 3 without an error message: {stderr}"));
                }
                return Ok(Outcome::Stopped);
            }
            Ok(Outcome::Ran)
        }
        _ => {
            if stderr.trim().is_empty() {
                return Err(format!("exit {code} with nothing on stderr"));
            }
            if !stdout.trim().is_empty() {
                return Err(format!(
                    "exit {code} with output on stdout: {}",
                    head(&stdout)
                ));
            }
            Ok(Outcome::Refused)
        }
    }
}

/// For a `fov run` that wrote its summary (exit 0 or 3): the CSV outputs hold one row per
/// `--log-every` steps plus the final state, and the MCAP log's `/summary` has the same steps.
pub(crate) fn run_outputs_agree(args: &[String], e: &Ended, dir: &Path) -> Result<(), String> {
    if !matches!(e.code, Some(0 | 3)) || args.first().is_none_or(|c| c != "run") {
        return Ok(());
    }
    let summary: serde_json::Value = serde_json::from_slice(&e.stdout)
        .map_err(|err| format!("stdout is not one JSON value ({err})"))?;
    let steps = summary["steps"]
        .as_u64()
        .ok_or("the summary has no steps")?;
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
    };
    let every: u64 = value("--log-every")
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    for flag in ["--csv", "--csv-observer"] {
        if let Some(f) = value(flag) {
            let rows = csv_complete(&dir.join(f))? as u64;
            if rows != steps.div_ceil(every) + 1 {
                return Err(format!(
                    "{flag} {f}: {rows} rows after {steps} steps recorded every {every}"
                ));
            }
        }
    }
    if let Some(f) = value("--out") {
        let logged = mcap_complete(&dir.join(f))?;
        if logged != steps {
            return Err(format!(
                "{f}: its summary has {logged} steps, stdout {steps}"
            ));
        }
    }
    Ok(())
}
