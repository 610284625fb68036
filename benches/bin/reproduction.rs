//! Regenerates the tables of `docs/reproduction.md` (see `fov_benches::reproduction`).
//!
//! ```text
//! cargo run --release -p fov-benches --bin reproduction                  # rewrite the file
//! cargo run --release -p fov-benches --bin reproduction -- --check       # exit 1 and print a diff if stale
//! cargo run --release -p fov-benches --bin reproduction -- --campaign DIR
//! cargo run --release -p fov-benches --bin reproduction -- --reactions DIR --noise-model DIR
//! ```
//!
//! `--campaign DIR` first copies `DIR/summary.json` of a finished `resilience` campaign to
//! `docs/data/resilience-summary.json` (its `table` named `runs.csv`) and keeps the sample rows of `DIR/runs.csv` in
//! `docs/data/resilience-runs-sample.csv`, then regenerates. `--reactions DIR` and
//! `--noise-model DIR` copy the summaries of those campaigns to `docs/data/` the same way.

use fov_benches::reproduction::{
    self as repro, DOC, NOISE_SUMMARY, REACTIONS_SUMMARY, SAMPLE, SUMMARY,
};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

fn usage() -> ExitCode {
    eprintln!(
        "usage: reproduction [--check] [--campaign DIR] [--reactions DIR] [--noise-model DIR]"
    );
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let mut check = false;
    let mut campaign: Option<PathBuf> = None;
    let mut others: Vec<(PathBuf, &'static str)> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let target = match a.as_str() {
            "--check" => {
                check = true;
                continue;
            }
            "--campaign" => None,
            "--reactions" => Some(REACTIONS_SUMMARY),
            "--noise-model" => Some(NOISE_SUMMARY),
            _ => return usage(),
        };
        let Some(dir) = args.next() else {
            return usage();
        };
        match target {
            None => campaign = Some(PathBuf::from(dir)),
            Some(rel) => others.push((PathBuf::from(dir), rel)),
        }
    }
    if check && !others.is_empty() {
        eprintln!(
            "error: --reactions and --noise-model write docs/data/: they do not go with --check"
        );
        return ExitCode::from(1);
    }
    let root = repro::workspace_root();
    for (dir, rel) in &others {
        let copied = summary_of(dir).and_then(|text| write(&root, rel, text));
        if let Err(e) = copied {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    }
    match run(check, campaign) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

fn run(check: bool, campaign: Option<PathBuf>) -> Result<ExitCode, String> {
    let root = repro::workspace_root();
    if let Some(dir) = campaign {
        if check {
            return Err("--campaign writes docs/data/: it does not go with --check".into());
        }
        let summary = summary_of(&dir)?;
        let sample = repro::sample_rows(&read_in(&dir, "runs.csv")?)?;
        for (rel, text) in [(SUMMARY, summary), (SAMPLE, sample)] {
            write(&root, rel, text)?;
        }
    }
    let path = root.join(DOC);
    let old = std::fs::read_to_string(&path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let new = repro::generate(&root)?;
    if check {
        let mut stale = false;
        if old != new {
            eprintln!("{DOC} differs from what the program prints (- file, + program):");
            eprint!("{}", repro::diff(&old, &new));
            stale = true;
        }
        let differ = repro::replay_sample(&root)?;
        if !differ.is_empty() {
            eprintln!("the replayed runs differ from {SAMPLE}:");
            for d in &differ {
                eprintln!("  {d}");
            }
            stale = true;
        }
        if stale {
            eprintln!("regenerate with: {}", repro::COMMAND);
            return Ok(ExitCode::from(1));
        }
        eprintln!(
            "{DOC} is current; the {} kept runs replay",
            repro::SAMPLE_RUNS.len()
        );
        return Ok(ExitCode::SUCCESS);
    }
    if old == new {
        eprintln!("{DOC} is current");
    } else {
        std::fs::write(&path, &new)
            .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        eprintln!("rewrote {DOC}");
    }
    Ok(ExitCode::SUCCESS)
}

fn read_in(dir: &Path, name: &str) -> Result<String, String> {
    let p = dir.join(name);
    std::fs::read_to_string(&p).map_err(|e| format!("{}: cannot read: {e}", p.display()))
}

/// `DIR/summary.json` with its table named by its file name: the summary names it by the path
/// it was written to, and the kept copy carries no path of the machine that ran it.
fn summary_of(dir: &Path) -> Result<String, String> {
    let summary = read_in(dir, "summary.json")?;
    let written = serde_json::from_str::<serde_json::Value>(&summary)
        .map_err(|e| format!("{}/summary.json: not JSON: {e}", dir.display()))?;
    Ok(match written.get("table").and_then(|t| t.as_str()) {
        Some(path) => summary.replacen(
            &serde_json::Value::from(path).to_string(),
            "\"runs.csv\"",
            1,
        ),
        None => summary,
    })
}

fn write(root: &Path, rel: &str, text: String) -> Result<(), String> {
    let p = root.join(rel);
    std::fs::create_dir_all(p.parent().expect("a file in docs/data"))
        .and_then(|()| std::fs::write(&p, text))
        .map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
    eprintln!("wrote {rel}");
    Ok(())
}
