//! Joining the shards of one campaign into the result one unsharded run gives.

use super::plan::Plan;
use super::spec::CampaignSpec;
use super::stats::{Timing, summarize};
use super::store::{read_outputs, read_timing};
use super::table::{RunRow, parse_rows};
use super::{CampaignError, CampaignResult, MAX_RUNS, shard_len};
use std::collections::BTreeMap;
use std::path::PathBuf;

fn check_total(total: u64) -> Result<(), CampaignError> {
    if total > MAX_RUNS {
        return Err(CampaignError::Merge(format!(
            "campaign-merge: expected a campaign of at most {MAX_RUNS} runs (the merged rows are held in memory), found {total}"
        )));
    }
    Ok(())
}

/// Joins shard folders into the result one unsharded run gives: the same spec (hash and
/// `runs`), complete shards, no run twice, every run present. Statistics are recomputed from
/// the merged rows; `wall_s` and `runs_simulated` are summed over the shards.
pub fn merge(dirs: &[PathBuf]) -> Result<CampaignResult, CampaignError> {
    let Some(first) = dirs.first() else {
        return Err(CampaignError::Merge(
            "campaign-merge: expected at least one shard folder".into(),
        ));
    };
    let mut spec0: Option<(CampaignSpec, String)> = None;
    let mut owner: BTreeMap<u64, usize> = BTreeMap::new();
    let mut rows: Vec<RunRow> = Vec::new();
    let mut timing = Timing::default();
    let mut shards = Vec::new();
    for (d, dir) in dirs.iter().enumerate() {
        let part = read_outputs(dir)?;
        let hash = part.summary.spec_hash.clone();
        match &spec0 {
            None => {
                check_total(part.spec.total_runs())?;
                spec0 = Some((part.spec.clone(), hash));
            }
            Some((s0, h0)) => {
                if *h0 != hash {
                    return Err(CampaignError::Merge(format!(
                        "{}: a different campaign than {} (spec hash {hash} vs {h0})",
                        dir.display(),
                        first.display()
                    )));
                }
                if s0.runs != part.spec.runs {
                    return Err(CampaignError::Merge(format!(
                        "{}: {} runs per cell, but {} has {}",
                        dir.display(),
                        part.spec.runs,
                        first.display(),
                        s0.runs
                    )));
                }
            }
        }
        let sh = part
            .shard
            .map_or("unsharded".into(), |(i, n)| format!("shard {i}/{n}"));
        if !part.summary.complete {
            let expected = shard_len(part.spec.total_runs(), part.shard);
            return Err(CampaignError::Merge(format!(
                "{}: {sh} is incomplete ({} of {expected} runs): finish it with `fov campaign SPEC --out {} {}--resume` first",
                dir.display(),
                part.rows.len(),
                dir.display(),
                part.shard
                    .map_or(String::new(), |(i, n)| format!("--shard {i}/{n} "))
            )));
        }
        for r in part.rows {
            if let Some(&o) = owner.get(&r.run) {
                return Err(CampaignError::Merge(format!(
                    "run {} is in both {} ({}) and {} ({sh}): the shards overlap",
                    r.run,
                    dirs[o].display(),
                    shards[o],
                    dir.display()
                )));
            }
            owner.insert(r.run, d);
            rows.push(r);
        }
        shards.push(sh);
        let (t, _) = read_timing(dir).unwrap_or_default();
        timing.runs_simulated += t.runs_simulated;
        timing.wall_s += t.wall_s;
    }
    let (spec, _) = spec0.expect("one folder at least");
    let total = spec.total_runs();
    let missing: Vec<u64> = (0..total)
        .filter(|r| !owner.contains_key(r))
        .take(9)
        .collect();
    if !missing.is_empty() {
        let lacking = total - owner.len() as u64;
        let list: Vec<String> = missing.iter().take(8).map(u64::to_string).collect();
        return Err(CampaignError::Merge(format!(
            "the shards given ({}) lack {lacking} of the campaign's {total} runs (runs {}{}): pass every shard",
            shards.join(", "),
            list.join(", "),
            if missing.len() > 8 { ", ..." } else { "" }
        )));
    }
    rows.sort_by_key(|r| r.run);
    let summary = summarize(&spec, None, &rows, timing)?;
    Ok(CampaignResult {
        spec,
        shard: None,
        rows,
        summary,
    })
}

/// Joins the `runs.csv` texts of the shards of one campaign, computed elsewhere (for example on
/// the workers of a cluster), into exactly the result an unsharded run gives (timing aside).
///
/// `spec` is the resolved spec (overrides applied); every run must appear in exactly one part.
/// `wall_s` is the total simulation time the parts took.
pub fn merge_csv(
    spec: &CampaignSpec,
    parts: &[String],
    wall_s: f64,
) -> Result<CampaignResult, CampaignError> {
    let plan = Plan::new(spec)?;
    check_total(plan.total)?;
    let mut rows: Vec<RunRow> = Vec::new();
    let mut seen = BTreeMap::new();
    for (k, text) in parts.iter().enumerate() {
        let origin = PathBuf::from(format!("<part {k}>"));
        for r in parse_rows(&plan, &origin, text)? {
            if let Some(other) = seen.insert(r.run, k) {
                return Err(CampaignError::Merge(format!(
                    "run {} is in both part {other} and part {k}: the shards overlap",
                    r.run
                )));
            }
            rows.push(r);
        }
    }
    let total = spec.total_runs();
    if let Some(missing) = (0..total).find(|r| !seen.contains_key(r)) {
        return Err(CampaignError::Merge(format!(
            "the parts hold {} of the campaign's {total} runs (run {missing} is missing)",
            seen.len()
        )));
    }
    rows.sort_by_key(|r| r.run);
    let timing = Timing {
        threads: None,
        runs_simulated: rows.len() as u64,
        wall_s,
    };
    let summary = summarize(spec, None, &rows, timing)?;
    Ok(CampaignResult {
        spec: spec.clone(),
        shard: None,
        rows,
        summary,
    })
}
