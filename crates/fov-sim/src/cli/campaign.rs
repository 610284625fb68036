//! `fov campaign` and `fov campaign-merge`: running a spec into a folder with progress on
//! stderr, clean interruption by SIGINT/SIGTERM, merging shard folders, and the human summary.
//!
//! Progress goes to stderr: a bar (runs done, rate, ETA) when stderr is a terminal, otherwise a
//! plain line every `FOV_PROGRESS_EVERY_S` seconds (default 5), so that CI logs and `2>log`
//! see it too. stdout holds only the result (with `--json`, exactly one JSON object).

use super::progress::Progress;
use super::{CampaignArgs, CampaignMergeArgs};
use super::{Status, plural};
use crate::campaign::{self, CampaignError, CampaignOptions, CampaignResult, DirMode};
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// `fov campaign`.
pub fn run(args: &CampaignArgs) -> Result<Status> {
    let opts = CampaignOptions {
        runs: args.runs,
        threads: args.threads,
        seed: args.seed,
        shard: args
            .shard
            .as_deref()
            .map(campaign::parse_shard)
            .transpose()?,
        interrupt: None,
    };
    let mode = if args.resume {
        DirMode::Resume
    } else if args.force {
        DirMode::Overwrite
    } else {
        DirMode::New
    };
    let out = Path::new(&args.out);
    let spec = load_spec(&args.spec)?;
    // The first step of the base, as `fov run` checks it (the runs themselves do not pay for
    // it); what building the runs warns about comes with the cells, after the campaign.
    if let Some(w) = spec
        .scenario
        .build()
        .ok()
        .and_then(|b| b.first_step_warning())
    {
        eprintln!("warning: {}: base `{}`: {w}", args.spec, spec.base);
    }
    // Until here a signal ends the process at once (nothing is written yet); from here the
    // first one stops the campaign after the runs in flight and keeps every finished row.
    let mut opts = opts;
    opts.interrupt = Some(crate::interrupt::cooperative()?);
    let total = spec.resolved(&opts)?.total_runs();
    if let Some((k, &twice)) = args
        .log_runs
        .iter()
        .enumerate()
        .find(|(k, r)| args.log_runs[..*k].contains(r))
    {
        bail!(
            "--log-runs: expected each run once, found run {twice} again (entry {})",
            k + 1
        );
    }
    if let Some(&bad) = args.log_runs.iter().find(|&&r| r >= total) {
        bail!(
            "--log-runs: expected run indices below {total} (runs are numbered from 0), found {bad}"
        );
    }
    // The logs of --log-runs that a killed replay left unfinished.
    for &r in &args.log_runs {
        let path = out.join(format!("run-{r}.mcap"));
        let named = crate::output::Named {
            flag: "--log-runs",
            path: &path,
        };
        if let Some(note) = crate::output::leftover_note(&named) {
            eprintln!("note: {note}");
        }
    }
    // Memory, known before the work starts: the runs that fit at once set the threads, and a
    // replay must fit with every step recorded.
    let mem = campaign::memory_plan(&spec, &opts)?;
    if let Some(short) = mem.limited_by {
        eprintln!(
            "note: {}: {} at once: {short}: running on {} instead of {} (each run: {} robots, about {})",
            args.spec,
            plural(mem.threads as u64 + 1, "run", "runs"),
            plural(mem.threads as u64, "thread", "threads"),
            mem.requested,
            mem.robots,
            crate::memory::gb(mem.run_bytes),
        );
        opts.threads = Some(mem.threads);
    }
    if !args.log_runs.is_empty()
        && let Err(short) = crate::memory::check(mem.replay_bytes)
    {
        bail!(
            "--log-runs: a replay records each of its run's {} steps of {} robots: {short}: log fewer runs of a shorter or smaller campaign, or none",
            mem.steps,
            mem.robots
        );
    }
    // The replay logs are written into the folder too: none of them may be the spec.
    let logs: Vec<String> = args
        .log_runs
        .iter()
        .map(|r| format!("run-{r}.mcap"))
        .collect();
    campaign::check_spec_not_among(
        &spec,
        out,
        &logs.iter().map(String::as_str).collect::<Vec<_>>(),
    )?;
    let mut progress = Progress::new("fov campaign", "runs", Duration::ZERO, false);
    let outcome = campaign::run_in_dir(&spec, &opts, out, mode, &mut |done, of| {
        progress.update(done, of)
    });
    progress.finish();
    let (result, stop) = match outcome {
        Ok(r) => (r, None),
        Err(e @ CampaignError::Interrupted { .. }) => {
            let status = e.exit_status().unwrap_or(130);
            let message = e.to_string();
            let CampaignError::Interrupted { result, .. } = e else {
                unreachable!("matched above")
            };
            (*result, Some((status, message)))
        }
        Err(e) => return Err(e.into()),
    };
    report_warnings(&args.spec, &result);
    report_invalid(&args.spec, &result);
    // An invalid run was not simulated: there is nothing to replay.
    let (valid, invalid): (Vec<u64>, Vec<u64>) = args.log_runs.iter().partition(|&&r| {
        result
            .rows
            .iter()
            .find(|x| x.run == r)
            .is_none_or(|x| x.is_valid())
    });
    for r in invalid {
        eprintln!("warning: --log-runs: run {r} is invalid (not simulated), so it has no log");
    }
    let logs = if stop.is_none() {
        campaign::write_run_logs(out, &result, &valid)?
    } else {
        Vec::new()
    };
    if args.json {
        println!("{}", serde_json::to_string(&result.summary)?);
    } else {
        print_campaign(&result);
        for l in logs {
            println!("  log: {} ({} messages)", l.path.display(), l.messages);
        }
    }
    if let Some((status, message)) = stop {
        let mut again = format!("fov campaign {} --out {} --resume", args.spec, args.out);
        for (flag, value) in [
            ("--runs", args.runs.map(|r| r.to_string())),
            ("--seed", args.seed.map(|s| s.to_string())),
            ("--shard", args.shard.clone()),
        ] {
            if let Some(v) = value {
                again.push_str(&format!(" {flag} {v}"));
            }
        }
        eprintln!("error: {message}\n  to continue: {again}");
        return Ok(status);
    }
    Ok(0)
}

/// The campaign `fov campaign SPEC` names: a shipped campaign by name (it wins over a file of
/// that name in the working folder, as a built-in scenario does, with a warning), else a spec
/// file. A bare word that is neither gets the shipped names close to it.
fn load_spec(spec: &str) -> Result<campaign::CampaignSpec> {
    if let Some(by_name) = campaign::shipped::spec(spec)? {
        if Path::new(spec).is_file() {
            eprintln!(
                "warning: `{spec}` is a shipped campaign: the file `{spec}` in this folder is not read (write `./{spec}` to run the file)"
            );
        }
        return Ok(by_name);
    }
    if campaign::shipped::looks_like_name(spec) && !Path::new(spec).exists() {
        bail!("{}", campaign::shipped::unknown_message(spec));
    }
    Ok(campaign::CampaignSpec::load(Path::new(spec))?)
}

/// `fov campaign-merge`.
pub fn merge(args: &CampaignMergeArgs) -> Result<Status> {
    let out = Path::new(&args.out);
    let dirs: Vec<PathBuf> = args.dirs.iter().map(PathBuf::from).collect();
    if let Some(d) = dirs.iter().find(|d| {
        d.as_path() == out
            || matches!((d.canonicalize(), out.canonicalize()), (Ok(a), Ok(b)) if a == b)
    }) {
        bail!(
            "--out `{}`: the merged result cannot go into one of its shards ({})",
            out.display(),
            d.display()
        );
    }
    if !args.force
        && let Some(f) = [
            campaign::SIDECAR_TOML,
            campaign::RUNS_CSV,
            campaign::SUMMARY_JSON,
        ]
        .iter()
        .map(|f| out.join(f))
        .find(|p| p.exists())
    {
        bail!(
            "{}: the output folder already holds a campaign: pass --force to replace it, or choose another --out",
            f.display()
        );
    }
    let mut result = campaign::merge(&dirs)?;
    campaign::write_outputs(out, &mut result)?;
    report_warnings(&args.out, &result);
    report_invalid(&args.out, &result);
    if args.json {
        println!("{}", serde_json::to_string(&result.summary)?);
    } else {
        print_campaign(&result);
    }
    Ok(0)
}

/// Prints each distinct warning of the cells once on stderr, with the cells it concerns when
/// not all of them.
fn report_warnings(spec: &str, r: &CampaignResult) {
    let cells = &r.summary.by_cell;
    /// The most lines printed; the others are in summary.json.
    const LINES: usize = 20;
    let mut seen: std::collections::HashSet<(&str, &str)> = std::collections::HashSet::new();
    let mut unprinted = 0u64;
    for w in cells.iter().flat_map(|c| &c.warnings) {
        if !seen.insert((w.code, w.text.as_str())) {
            continue;
        }
        if seen.len() > LINES {
            unprinted += 1;
            continue;
        }
        let with: Vec<u64> = cells
            .iter()
            .filter(|c| c.warnings.contains(w))
            .map(|c| c.cell)
            .collect();
        let which = if with.len() == cells.len() {
            String::new()
        } else {
            let mut list: Vec<String> = with.iter().take(8).map(u64::to_string).collect();
            if with.len() > 8 {
                list.push("...".into());
            }
            format!(
                " ({} {} of {})",
                if with.len() == 1 { "cell" } else { "cells" },
                list.join(", "),
                cells.len()
            )
        };
        eprintln!("warning: {spec}: {w}{which}");
    }
    if unprinted > 0 {
        eprintln!(
            "warning: {spec}: and {unprinted} more distinct warnings: see `warnings` in each cell of {}",
            r.summary
                .table
                .as_deref()
                .map_or("the summary".to_string(), |t| {
                    Path::new(t)
                        .with_file_name(campaign::SUMMARY_JSON)
                        .display()
                        .to_string()
                })
        );
    }
}

/// One line on stderr for the invalid runs: how many, and the first one's message.
fn report_invalid(spec: &str, r: &CampaignResult) {
    let s = &r.summary;
    if let Some(first) = r.rows.iter().find(|x| !x.is_valid()) {
        eprintln!(
            "warning: {spec}: {} of {} invalid, not simulated and counted in no rate (rows with invalid = 1); the first, run {}: {}",
            s.invalid,
            plural(s.runs, "run", "runs"),
            first.run,
            first.invalid.as_deref().unwrap_or("")
        );
    }
}

/// A rate with its Wilson interval, or `—` without runs.
fn rate_text(rate: Option<f64>, w: [f64; 2]) -> String {
    match rate {
        Some(r) => format!("{r:.3} [{:.3}, {:.3}]", w[0], w[1]),
        None => "—".to_string(),
    }
}

/// The human summary of a result.
pub fn print_campaign(r: &CampaignResult) {
    let s = &r.summary;
    let cells = r.spec.cells();
    println!(
        "campaign {}: {} ({} per cell, {}{}), seed {}",
        s.campaign,
        plural(s.runs, "run", "runs"),
        s.runs_per_cell,
        plural(cells, "cell", "cells"),
        match s.shard {
            Some([i, n]) => format!(", shard {i}/{n} of {} runs", s.total_runs),
            None => String::new(),
        },
        s.seed
    );
    println!(
        "  every edge kept to the end in {} of {}: {}{}",
        s.preserved,
        if s.invalid > 0 {
            plural(s.runs - s.invalid, "valid run", "valid runs")
        } else {
            plural(s.runs, "run", "runs")
        },
        rate_text(s.preserved_rate, s.preserved_wilson95),
        if s.preserved_rate.is_some() {
            " (Wilson 95%)"
        } else {
            ""
        }
    );
    if s.invalid > 0 {
        println!(
            "  {} of {} invalid (not simulated; see the `error` column of the table)",
            s.invalid,
            plural(s.runs, "run", "runs")
        );
    }
    if s.stopped > 0 {
        println!(
            "  {} of {} stopped early (numerical failure), counted as not kept",
            s.stopped,
            plural(s.runs, "run", "runs")
        );
    }
    for f in &r.summary.by_factor {
        println!("  {}:", f.path);
        for l in &f.levels {
            let stopped = if l.rate.stopped > 0 {
                format!("  ({} stopped)", l.rate.stopped)
            } else {
                String::new()
            };
            println!(
                "    {:<14} {:>6} runs  kept {}{stopped}",
                campaign::level_text(&l.level),
                l.rate.runs,
                rate_text(l.rate.preserved_rate, l.rate.preserved_wilson95),
            );
        }
    }
    if s.interrupted {
        println!("  interrupted: the campaign is incomplete (resume it to run the remaining runs)");
    }
    println!(
        "  {} simulated in {:.2} s ({:.1} runs/s{}); table: {}",
        plural(s.runs_simulated, "run", "runs"),
        s.wall_s,
        s.runs_per_s,
        s.threads
            .map(|t| format!(", {}", plural(t as u64, "thread", "threads")))
            .unwrap_or_default(),
        s.table.as_deref().unwrap_or("-")
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_rates_read_well() {
        assert_eq!(rate_text(None, [0.0, 1.0]), "—");
        assert_eq!(rate_text(Some(0.5), [0.25, 0.75]), "0.500 [0.250, 0.750]");
    }
}
