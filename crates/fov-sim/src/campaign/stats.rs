//! Statistics: Wilson intervals, preserved/stopped rates per factor level and per cell, and the
//! summary object, computed sequentially from rows sorted by run.

use super::spec::CampaignSpec;
use super::table::RunRow;
use super::{CampaignError, Z95, shard_len};
use crate::scenario::Warning;
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};
use serde_json::Value;

/// Wilson score interval for k successes out of n at z = [`Z95`]; `[0, 1]` when n = 0.
pub fn wilson95(k: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (kf, nf) = (k as f64, n as f64);
    let p = kf / nf;
    let z2 = Z95 * Z95;
    let denom = 1.0 + z2 / nf;
    let center = (p + z2 / (2.0 * nf)) / denom;
    let half = Z95 / denom * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    let low = if k == 0 {
        0.0
    } else {
        (center - half).max(0.0)
    };
    let high = if k == n {
        1.0
    } else {
        (center + half).min(1.0)
    };
    [low, high]
}

/// The outcomes of a set of runs: preserved (every edge kept to the horizon), stopped early,
/// invalid (not simulated), and the rate of preserved runs among the valid ones.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    /// Runs (invalid ones included).
    pub runs: u64,
    /// Runs with every edge kept to the horizon (stopped runs never count).
    pub preserved: u64,
    /// Runs that ended early on a numerical failure.
    pub stopped: u64,
    /// preserved / (runs − invalid): the valid runs are the denominator; `None` (JSON null)
    /// when there is no valid run.
    pub preserved_rate: Option<f64>,
    /// Wilson 95 % interval of the rate over the valid runs (`[0, 1]` when there is none).
    pub preserved_wilson95: [f64; 2],
    /// Runs whose scenario failed validation (not simulated, counted in no rate).
    pub invalid: u64,
}

impl Rate {
    /// The rate of `rows`.
    pub fn of<'a>(rows: impl IntoIterator<Item = &'a RunRow>) -> Self {
        let (mut runs, mut preserved, mut stopped, mut invalid) = (0u64, 0u64, 0u64, 0u64);
        for r in rows {
            runs += 1;
            if !r.is_valid() {
                invalid += 1;
                continue;
            }
            preserved += u64::from(r.metrics.preserved());
            stopped += u64::from(r.metrics.stopped);
        }
        let valid = runs - invalid;
        Self {
            runs,
            preserved,
            stopped,
            preserved_rate: (valid > 0).then(|| preserved as f64 / valid as f64),
            preserved_wilson95: wilson95(preserved, valid),
            invalid,
        }
    }
}

/// The extremes of a set of runs' metrics: when edges were first lost, and the worst value of
/// each per-run worst-case metric. Non-finite values (a run stopped on a numerical failure may
/// leave some) are skipped; a field is `None` (JSON null) when no run has a value.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Extremes {
    /// Runs that lost an edge (`first_loss_t_s` set; stopped runs included).
    pub lost: u64,
    /// Median of `first_loss_t_s` over the runs that lost an edge (the mean of the middle two
    /// for an even count).
    pub first_loss_t_s_median: Option<f64>,
    /// Earliest first loss.
    pub first_loss_t_s_min: Option<f64>,
    /// Latest first loss.
    pub first_loss_t_s_max: Option<f64>,
    /// Smallest `min_side_distance_m`.
    pub min_side_distance_m_min: Option<f64>,
    /// Largest `max_e_tilde_m`.
    pub max_e_tilde_m_max: Option<f64>,
    /// Largest `max_estimate_error_m`.
    pub max_estimate_error_m_max: Option<f64>,
    /// Largest `lyapunov_increase_steps`.
    pub lyapunov_increase_steps_max: Option<u64>,
}

fn finite(xs: impl Iterator<Item = f64>) -> Vec<f64> {
    xs.filter(|x| x.is_finite()).collect()
}

fn lowest(xs: &[f64]) -> Option<f64> {
    xs.iter().copied().reduce(f64::min)
}

fn highest(xs: &[f64]) -> Option<f64> {
    xs.iter().copied().reduce(f64::max)
}

/// The median of `xs` (sorted in place); `None` when empty.
fn median(xs: &mut [f64]) -> Option<f64> {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(xs[n / 2]),
        _ => Some(0.5 * (xs[n / 2 - 1] + xs[n / 2])),
    }
}

impl Extremes {
    /// The extremes of `rows`.
    pub fn of<'a>(rows: impl IntoIterator<Item = &'a RunRow> + Clone) -> Self {
        let m = || rows.clone().into_iter().map(|r| &r.metrics);
        let lost = m().filter(|x| x.first_loss_t_s.is_some()).count() as u64;
        let mut loss = finite(m().filter_map(|x| x.first_loss_t_s));
        let side = finite(m().map(|x| x.min_side_distance_m));
        let e_tilde = finite(m().map(|x| x.max_e_tilde_m));
        let estimate = finite(m().map(|x| x.max_estimate_error_m));
        Self {
            lost,
            first_loss_t_s_min: lowest(&loss),
            first_loss_t_s_max: highest(&loss),
            first_loss_t_s_median: median(&mut loss),
            min_side_distance_m_min: lowest(&side),
            max_e_tilde_m_max: highest(&e_tilde),
            max_estimate_error_m_max: highest(&estimate),
            lyapunov_increase_steps_max: m().map(|x| x.lyapunov_increase_steps).max(),
        }
    }
}

/// The detector's figures of one kind of fault over a set of runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct KindStats {
    /// Runs that injected a fault of this kind.
    pub runs: u64,
    /// Mean over them of the fraction of those faults some alarm named (null without runs).
    pub detected_rate: Option<f64>,
    /// Runs in which every fault of this kind was named.
    pub all_detected: u64,
    /// Median over those runs of the largest delay (s).
    pub delay_s_median: Option<f64>,
    /// Largest delay over the runs (s).
    pub delay_s_max: Option<f64>,
}

/// The resilience figures of a set of runs (campaigns whose base has a `[detector]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DetectionStats {
    /// Simulated hours over the runs with a detector.
    pub hours: f64,
    /// Alarms raised.
    pub alarms: u64,
    /// Alarms naming no injected fault.
    pub false_alarms: u64,
    /// false_alarms / hours (null without hours).
    pub false_alarms_per_hour: Option<f64>,
    /// Sensor faults.
    pub sensor: KindStats,
    /// Actuator faults.
    pub actuator: KindStats,
    /// Camera faults.
    pub camera: KindStats,
    /// Largest formation error over the runs (m).
    pub max_formation_error_m_max: Option<f64>,
}

impl DetectionStats {
    /// The figures of `rows`, each run `horizon_s` long.
    pub fn of<'a>(rows: impl IntoIterator<Item = &'a RunRow> + Clone, horizon_s: f64) -> Self {
        let res = || {
            rows.clone()
                .into_iter()
                .filter_map(|r| r.metrics.resilience)
        };
        let with_detector = || res().filter(|x| x.alarms.is_some());
        let hours = with_detector().count() as f64 * horizon_s / 3600.0;
        let false_alarms: u64 = with_detector().filter_map(|x| x.false_alarms).sum();
        let kind = |k: usize| {
            let runs: Vec<_> = res().filter(|x| x.detected[k].is_some()).collect();
            let rates: Vec<f64> = runs.iter().filter_map(|x| x.detected[k]).collect();
            let mut delays = finite(runs.iter().filter_map(|x| x.delay_s[k]));
            KindStats {
                runs: runs.len() as u64,
                detected_rate: (!rates.is_empty())
                    .then(|| rates.iter().sum::<f64>() / rates.len() as f64),
                all_detected: rates.iter().filter(|&&r| r == 1.0).count() as u64,
                delay_s_max: highest(&delays),
                delay_s_median: median(&mut delays),
            }
        };
        let form = finite(res().map(|x| x.max_formation_error_m));
        Self {
            hours,
            alarms: with_detector().filter_map(|x| x.alarms).sum(),
            false_alarms,
            false_alarms_per_hour: (hours > 0.0).then(|| false_alarms as f64 / hours),
            sensor: kind(0),
            actuator: kind(1),
            camera: kind(2),
            max_formation_error_m_max: highest(&form),
        }
    }
}

/// The statistics of one level of one grid factor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LevelStats {
    /// The level.
    pub level: Value,
    /// Its rate.
    #[serde(flatten)]
    pub rate: Rate,
}

/// A grid factor and the statistics of each of its levels.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FactorStats {
    /// The factor's column name: a path factor's path, a case factor's name.
    pub path: String,
    /// One entry per level, in the spec's order.
    pub levels: Vec<LevelStats>,
}

/// The statistics of one grid cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellStats {
    /// Level of each grid factor (a case factor's: the case label), by column name (path or
    /// case factor name), in the spec's order.
    #[serde(serialize_with = "ordered_map")]
    pub levels: Vec<(String, Value)>,
    /// Its rate.
    #[serde(flatten)]
    pub rate: Rate,
    /// The cell's number (0-based; run i is in cell i mod cells).
    pub cell: u64,
    /// First losses and worst metrics over the cell's runs.
    #[serde(flatten)]
    pub extremes: Extremes,
    /// The detector's figures and the worst formation error (campaigns whose base has a
    /// `[detector]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detection: Option<DetectionStats>,
    /// Every distinct warning (`{code, text}`, as `fov run` gives them) that building the
    /// cell's runs gave, in the order of the first run that gave it.
    pub warnings: Vec<Warning>,
}

/// The most distinct texts of one warning code a cell lists (random factors can make every
/// run's text differ, e.g. a drawn horizon in each `t-final-not-whole-steps`).
pub const CELL_WARNINGS_PER_CODE: usize = 8;

/// The distinct warnings of `rows`, in the order they first appear: at most
/// [`CELL_WARNINGS_PER_CODE`] texts per code, then one entry of that code saying how many more
/// distinct texts it had.
fn distinct_warnings<'a>(rows: impl IntoIterator<Item = &'a RunRow>) -> Vec<Warning> {
    let mut out: Vec<Warning> = Vec::new();
    let mut more: Vec<(&'static str, u64)> = Vec::new();
    let mut seen: std::collections::HashSet<(&str, &str)> = std::collections::HashSet::new();
    for w in rows.into_iter().flat_map(|r| &r.warnings) {
        if !seen.insert((w.code, w.text.as_str())) {
            continue;
        }
        if out.iter().filter(|o| o.code == w.code).count() < CELL_WARNINGS_PER_CODE {
            out.push(w.clone());
            continue;
        }
        match more.iter_mut().find(|(c, _)| *c == w.code) {
            Some((_, n)) => *n += 1,
            None => more.push((w.code, 1)),
        }
    }
    for (code, n) in more {
        let at = out
            .iter()
            .rposition(|o| o.code == code)
            .map_or(out.len(), |k| k + 1);
        out.insert(
            at,
            Warning::new(
                code,
                format!("and {n} more distinct `{code}` warnings in this cell's runs"),
            ),
        );
    }
    out
}

fn ordered_map<S: Serializer>(v: &[(String, Value)], s: S) -> Result<S::Ok, S::Error> {
    let mut m = s.serialize_map(Some(v.len()))?;
    for (k, x) in v {
        m.serialize_entry(k, x)?;
    }
    m.end()
}

fn factor_map<S: Serializer>(v: &[FactorStats], s: S) -> Result<S::Ok, S::Error> {
    let mut m = s.serialize_map(Some(v.len()))?;
    for f in v {
        m.serialize_entry(&f.path, &f.levels)?;
    }
    m.end()
}

/// How the rows of a result were obtained (everything here may differ between equal results).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timing {
    /// Worker threads (None after a merge).
    pub threads: Option<usize>,
    /// Runs simulated to obtain the result (fewer than `runs` after a resume).
    pub runs_simulated: u64,
    /// Wall-clock seconds spent simulating them (for a merge: the sum over the shards).
    pub wall_s: f64,
}

/// The `fov campaign --json` object. The fields `threads`, `runs_simulated`, `wall_s`, `cpu_s`
/// and `runs_per_s` are timing fields; every other field is identical for equal campaigns
/// (whatever the threads, shards and resumes).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignSummary {
    /// Campaign name.
    pub campaign: String,
    /// Runs in the result.
    pub runs: u64,
    /// Runs with every edge kept to the horizon (stopped runs never count).
    pub preserved: u64,
    /// preserved / (runs − invalid) (null without valid runs).
    pub preserved_rate: Option<f64>,
    /// Wilson 95 % interval of the rate.
    pub preserved_wilson95: [f64; 2],
    /// Runs that ended early on a numerical failure.
    pub stopped: u64,
    /// Runs whose scenario failed validation: rows with `invalid = 1`, simulated and counted
    /// in no rate (the rates' denominators are the valid runs).
    pub invalid: u64,
    /// Path of the per-run CSV (null for a result not written to a folder).
    pub table: Option<String>,
    /// For each grid factor (by path), the statistics of each level.
    #[serde(serialize_with = "factor_map")]
    pub by_factor: Vec<FactorStats>,
    /// The statistics of each grid cell.
    pub by_cell: Vec<CellStats>,
    /// Every run of the campaign (or of the shard) is in the result.
    pub complete: bool,
    /// The invocation was interrupted (by a signal) before its last run.
    pub interrupted: bool,
    /// Runs of the whole campaign (`runs` per cell × cells).
    pub total_runs: u64,
    /// Runs per grid cell.
    pub runs_per_cell: u64,
    /// `[I, N]` for a shard; null otherwise (merged results included).
    pub shard: Option<[u64; 2]>,
    /// Master seed.
    pub seed: u64,
    /// Hash of the spec without `runs` (see `campaign.toml`).
    pub spec_hash: String,
    /// The spec's fields (base scenario left out).
    pub spec: Value,
    /// Worker threads (timing).
    pub threads: Option<usize>,
    /// Runs simulated for this result (timing).
    pub runs_simulated: u64,
    /// Wall-clock seconds spent simulating (timing).
    pub wall_s: f64,
    /// Sum of the per-run `wall_s` (timing).
    pub cpu_s: f64,
    /// runs_simulated / wall_s (timing).
    pub runs_per_s: f64,
}

/// The summary field names that hold timing (differ between equal campaigns).
pub const TIMING_FIELDS: [&str; 5] = ["threads", "runs_simulated", "wall_s", "cpu_s", "runs_per_s"];

/// Computes the summary of `rows` (sorted by run), sequentially. `interrupted` is false; the
/// caller that was interrupted sets it.
pub fn summarize(
    spec: &CampaignSpec,
    shard: Option<(u64, u64)>,
    rows: &[RunRow],
    timing: Timing,
) -> Result<CampaignSummary, CampaignError> {
    let total = spec.total_runs();
    let expected = shard_len(total, shard);
    let n = rows.len() as u64;
    let all = Rate::of(rows);
    let by_factor = spec
        .grid
        .iter()
        .enumerate()
        .map(|(f, g)| FactorStats {
            path: g.column().to_string(),
            levels: (0..g.len())
                .map(|l| LevelStats {
                    level: g.level(l),
                    rate: Rate::of(rows.iter().filter(|r| r.levels[f] == l)),
                })
                .collect(),
        })
        .collect();
    let cells = spec.cells();
    let horizon_s = spec.t_final_s.unwrap_or(spec.scenario.t_final_s);
    // One pass over the rows for the cells.
    let mut per_cell: Vec<Vec<&RunRow>> = vec![Vec::new(); cells as usize];
    for r in rows {
        per_cell[(r.run % cells) as usize].push(r);
    }
    let by_cell = per_cell
        .into_iter()
        .enumerate()
        .map(|(c, rs)| {
            // The levels of cell c are those of run c.
            let mut idx = vec![0usize; spec.grid.len()];
            let mut rest = c as u64;
            for f in (0..spec.grid.len()).rev() {
                let r = spec.grid[f].len() as u64;
                idx[f] = (rest % r) as usize;
                rest /= r;
            }
            let valid = || rs.iter().copied().filter(|r| r.is_valid());
            CellStats {
                levels: spec
                    .grid
                    .iter()
                    .zip(&idx)
                    .map(|(g, &l)| (g.column().to_string(), g.level(l)))
                    .collect(),
                rate: Rate::of(rs.iter().copied()),
                cell: c as u64,
                extremes: Extremes::of(valid()),
                detection: spec
                    .resilience_columns()
                    .then(|| DetectionStats::of(valid(), horizon_s)),
                warnings: distinct_warnings(rs.iter().copied()),
            }
        })
        .collect();
    let cpu_s = rows.iter().map(|r| r.wall_s).sum();
    Ok(CampaignSummary {
        campaign: spec.name.clone(),
        runs: n,
        preserved: all.preserved,
        preserved_rate: all.preserved_rate,
        preserved_wilson95: all.preserved_wilson95,
        stopped: all.stopped,
        invalid: all.invalid,
        table: None,
        by_factor,
        by_cell,
        complete: n == expected,
        interrupted: false,
        total_runs: total,
        runs_per_cell: spec.runs,
        shard: shard.map(|(i, n)| [i, n]),
        seed: spec.seed,
        spec_hash: spec.hash_hex()?,
        spec: spec.echo(),
        threads: timing.threads,
        runs_simulated: timing.runs_simulated,
        wall_s: timing.wall_s,
        cpu_s,
        runs_per_s: if timing.wall_s > 0.0 {
            timing.runs_simulated as f64 / timing.wall_s
        } else {
            0.0
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::table::RunMetrics;
    use std::path::Path;

    fn row(run: u64, levels: Vec<usize>, kept: bool, stopped: bool) -> RunRow {
        RunRow {
            run,
            seed: 0,
            levels,
            draws: vec![],
            metrics: RunMetrics {
                edges_kept: kept,
                first_loss_t_s: None,
                min_side_distance_m: 1.0,
                max_e_tilde_m: 0.0,
                max_estimate_error_m: 0.0,
                lyapunov_increase_steps: 0,
                cost_F_final: 0.0,
                stopped,
                resilience: None,
            },
            wall_s: 0.0,
            invalid: None,
            warnings: Vec::new(),
        }
    }

    #[test]
    fn extremes_take_the_median_of_losses_and_skip_non_finite_values() {
        let mut rows: Vec<RunRow> = (0..4).map(|r| row(r, vec![], r > 1, false)).collect();
        rows[0].metrics.first_loss_t_s = Some(3.0);
        rows[1].metrics.first_loss_t_s = Some(1.0);
        rows[0].metrics.min_side_distance_m = f64::NAN;
        rows[1].metrics.min_side_distance_m = 0.25;
        rows[2].metrics.max_e_tilde_m = f64::INFINITY;
        rows[3].metrics.max_e_tilde_m = 2.0;
        rows[3].metrics.lyapunov_increase_steps = 9;
        let x = Extremes::of(&rows);
        assert_eq!(x.lost, 2);
        assert_eq!(x.first_loss_t_s_median, Some(2.0));
        assert_eq!(
            (x.first_loss_t_s_min, x.first_loss_t_s_max),
            (Some(1.0), Some(3.0))
        );
        assert_eq!(x.min_side_distance_m_min, Some(0.25));
        assert_eq!(x.max_e_tilde_m_max, Some(2.0));
        assert_eq!(x.lyapunov_increase_steps_max, Some(9));
        rows[2].metrics.first_loss_t_s = Some(7.0);
        assert_eq!(Extremes::of(&rows).first_loss_t_s_median, Some(3.0));
        let none = Extremes::of(&rows[2..2]);
        assert_eq!(none, Extremes::default());
        let v = serde_json::to_value(none).unwrap();
        assert_eq!(v["first_loss_t_s_median"], Value::Null);
        assert_eq!(v["lost"], 0);
    }

    #[test]
    fn a_cell_lists_each_warning_once_and_at_most_eight_texts_per_code() {
        let w = |code: &'static str, text: String| Warning::new(code, text);
        let rows: Vec<RunRow> = (0..20)
            .map(|r| {
                let mut x = row(r, vec![], true, false);
                x.warnings = vec![
                    w("edge-lost-at-start", "edge 1-2".into()),
                    w("t-final-not-whole-steps", format!("run {r}")),
                ];
                x
            })
            .collect();
        let got = distinct_warnings(&rows);
        let texts: Vec<&str> = got.iter().map(|x| x.text.as_str()).collect();
        let mut want = vec!["edge 1-2".to_string()];
        want.extend((0..8).map(|r| format!("run {r}")));
        want.push(
            "and 12 more distinct `t-final-not-whole-steps` warnings in this cell's runs".into(),
        );
        assert_eq!(texts, want);
        assert_eq!(got[9].code, "t-final-not-whole-steps");
    }

    #[test]
    fn wilson_interval_matches_hand_computation() {
        // 7/10: p = 0.7, z² = 3.8415, centre 0.64449, half-width 0.24771.
        let [lo, hi] = wilson95(7, 10);
        assert!((lo - 0.3968).abs() < 5e-5, "{lo}");
        assert!((hi - 0.8922).abs() < 5e-5, "{hi}");
        assert_eq!(wilson95(0, 0), [0.0, 1.0]);
        assert_eq!(wilson95(3, 3)[1], 1.0);
    }

    #[test]
    fn stopped_runs_are_counted_apart_and_empty_levels_have_no_rate() {
        let spec = CampaignSpec::from_toml_str(
            "base = \"paper-nominal\"\nruns = 2\n[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0, 3.0]\n",
            "t.toml",
            Path::new("."),
        )
        .unwrap();
        // Runs 0, 1, 3, 4 (levels 0, 1, 0, 1); level 2 has no run. Run 1 stopped (even if
        // a row claims its edges were kept, it is not preserved).
        let rows = vec![
            row(0, vec![0], true, false),
            row(1, vec![1], true, true),
            row(3, vec![0], false, false),
            row(4, vec![1], true, false),
        ];
        let s = summarize(&spec, None, &rows, Timing::default()).unwrap();
        assert_eq!((s.runs, s.preserved, s.stopped), (4, 2, 1));
        assert_eq!(s.preserved_rate, Some(0.5));
        assert!(!s.complete);
        let l = &s.by_factor[0].levels;
        assert_eq!(
            (l[1].rate.runs, l[1].rate.preserved, l[1].rate.stopped),
            (2, 1, 1)
        );
        assert_eq!(l[2].rate.runs, 0);
        assert_eq!(l[2].rate.preserved_rate, None);
        assert_eq!(s.by_cell[1].rate.stopped, 1);
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(
            v["by_factor"]["control.k_p"][2]["preserved_rate"],
            Value::Null
        );
        assert_eq!(v["by_factor"]["control.k_p"][1]["stopped"], 1);
        assert_eq!(v["by_cell"][1]["stopped"], 1);
        let empty = summarize(&spec, None, &[], Timing::default()).unwrap();
        let v = serde_json::to_value(&empty).unwrap();
        assert_eq!(v["preserved_rate"], Value::Null);
    }
}
