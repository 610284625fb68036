//! `runs.csv`: the rows, their cells (numbers in shortest round-trip form), reading them back
//! (every input cell checked against the plan), and the table as typed columns.

use super::plan::Plan;
use super::spec::CampaignSpec;
use super::{
    CampaignError, CampaignResult, METRIC_COLUMNS, OUTCOME_COLUMNS, RESILIENCE_COLUMNS, data_err,
    fmt_f64, level_text,
};
use crate::scenario::Warning;
use serde_json::Value;
use std::path::Path;

/// The metrics of one run (the `runs.csv` columns after the inputs, timing excluded).
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_snake_case)]
pub struct RunMetrics {
    /// Every desired edge stayed inside its FOV up to the horizon (false for a stopped run).
    pub edges_kept: bool,
    /// Time of the first edge loss.
    pub first_loss_t_s: Option<f64>,
    /// Smallest side distance over the run (m).
    pub min_side_distance_m: f64,
    /// max ‖ẽ_i‖ (m).
    pub max_e_tilde_m: f64,
    /// max ‖p_i − p̄_i‖ (m).
    pub max_estimate_error_m: f64,
    /// Steps where the Lyapunov argument fails.
    pub lyapunov_increase_steps: u64,
    /// F at the end.
    pub cost_F_final: f64,
    /// The run ended early on a numerical failure: a separate outcome, never preserved.
    pub stopped: bool,
    /// The resilience figures (written when the base scenario has a `[detector]`; `None` when
    /// read back from a table without them).
    pub resilience: Option<Resilience>,
}

/// The per-run resilience figures ([`RESILIENCE_COLUMNS`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resilience {
    /// Largest formation error ‖p_i + L_d h(θ_i) − p_j‖ over the run (m).
    pub max_formation_error_m: f64,
    /// Alarms raised (None: the run had no detector).
    pub alarms: Option<u64>,
    /// Alarms naming no injected fault.
    pub false_alarms: Option<u64>,
    /// Per kind (sensor, actuator, camera): the fraction of the injected faults some alarm
    /// named (None: none injected, or no detector).
    pub detected: [Option<f64>; 3],
    /// Per kind: the largest detection delay among the named faults (s).
    pub delay_s: [Option<f64>; 3],
}

/// The alarm kinds of [`Resilience::detected`], in column order.
pub const KINDS: [&str; 3] = ["sensor", "actuator", "camera"];

fn opt_f64(x: Option<f64>) -> String {
    x.map(fmt_f64).unwrap_or_default()
}

fn opt_u64(x: Option<u64>) -> String {
    x.map(|v| v.to_string()).unwrap_or_default()
}

impl Resilience {
    /// The cells as written in `runs.csv`.
    pub fn cells(&self) -> [String; 9] {
        [
            fmt_measured(self.max_formation_error_m),
            opt_u64(self.alarms),
            opt_u64(self.false_alarms),
            opt_f64(self.detected[0]),
            opt_f64(self.delay_s[0]),
            opt_f64(self.detected[1]),
            opt_f64(self.delay_s[1]),
            opt_f64(self.detected[2]),
            opt_f64(self.delay_s[2]),
        ]
    }
}

impl RunMetrics {
    /// The metrics of a run that was not simulated (an invalid run): nothing measured, never
    /// preserved; `runs.csv` leaves its cells empty.
    pub const NONE: Self = Self {
        edges_kept: false,
        first_loss_t_s: None,
        min_side_distance_m: f64::NAN,
        max_e_tilde_m: f64::NAN,
        max_estimate_error_m: f64::NAN,
        lyapunov_increase_steps: 0,
        cost_F_final: f64::NAN,
        stopped: false,
        resilience: None,
    };

    /// Whether the run counts as preserved: every edge kept, to the horizon.
    pub fn preserved(&self) -> bool {
        self.edges_kept && !self.stopped
    }

    /// The metric cells as written in `runs.csv` (bitwise: shortest round-trip form).
    pub fn cells(&self) -> [String; 8] {
        [
            bit(self.edges_kept),
            self.first_loss_t_s.map(fmt_f64).unwrap_or_default(),
            fmt_measured(self.min_side_distance_m),
            fmt_measured(self.max_e_tilde_m),
            fmt_measured(self.max_estimate_error_m),
            self.lyapunov_increase_steps.to_string(),
            fmt_measured(self.cost_F_final),
            bit(self.stopped),
        ]
    }
}

/// One row of `runs.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// Run index.
    pub run: u64,
    /// Derived seed.
    pub seed: u64,
    /// Level index of each grid factor.
    pub levels: Vec<usize>,
    /// Drawn value of each random factor.
    pub draws: Vec<f64>,
    /// Metrics.
    pub metrics: RunMetrics,
    /// Seconds spent on the run (timing column).
    pub wall_s: f64,
    /// For an invalid run (its scenario failed validation, so it was not simulated and its
    /// metrics mean nothing): the validation message. `None` for a simulated run.
    pub invalid: Option<String>,
    /// What building the run's scenario warned about (`fov run` prints the same), in the
    /// scenario's order; not a column (rows read back from a file are built again for it).
    pub warnings: Vec<Warning>,
}

impl RunRow {
    /// Whether the run was simulated (its scenario is valid): only those count in the rates.
    pub fn is_valid(&self) -> bool {
        self.invalid.is_none()
    }
}

/// A metric cell: empty where the run did not measure it (NaN: the Lyapunov monitor was
/// switched off), so that `runs.csv` never holds the text `NaN`; read back as NaN.
fn fmt_measured(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else {
        fmt_f64(x)
    }
}

fn bit(b: bool) -> String {
    if b { "1" } else { "0" }.into()
}

/// The column names.
pub(super) fn header(spec: &CampaignSpec) -> Vec<String> {
    let mut h = vec!["run".to_string(), "seed".to_string()];
    h.extend(spec.grid.iter().map(|g| g.column().to_string()));
    h.extend(spec.random.iter().map(|r| r.path.clone()));
    h.extend(METRIC_COLUMNS.iter().map(|s| s.to_string()));
    if spec.resilience_columns() {
        h.extend(RESILIENCE_COLUMNS.iter().map(|s| s.to_string()));
    }
    h.extend(OUTCOME_COLUMNS.iter().map(|s| s.to_string()));
    h
}

fn input_cells(
    spec: &CampaignSpec,
    run: u64,
    seed: u64,
    levels: &[usize],
    draws: &[f64],
) -> Vec<String> {
    let mut c = vec![run.to_string(), seed.to_string()];
    c.extend(
        spec.grid
            .iter()
            .zip(levels)
            .map(|(g, &l)| level_text(&g.level(l))),
    );
    c.extend(draws.iter().map(|&x| fmt_f64(x)));
    c
}

/// The cells of one row (unquoted).
pub(super) fn record(spec: &CampaignSpec, r: &RunRow) -> Vec<String> {
    let mut cells = input_cells(spec, r.run, r.seed, &r.levels, &r.draws);
    match r.invalid {
        None => cells.extend(r.metrics.cells()),
        Some(_) => cells.extend(std::iter::repeat_n(String::new(), METRIC_COLUMNS.len() - 1)),
    }
    cells.push(fmt_f64(r.wall_s));
    if spec.resilience_columns() {
        match (&r.metrics.resilience, &r.invalid) {
            (Some(x), None) => cells.extend(x.cells()),
            _ => cells.extend(std::iter::repeat_n(String::new(), RESILIENCE_COLUMNS.len())),
        }
    }
    cells.push(bit(r.invalid.is_some()));
    cells.push(r.invalid.clone().unwrap_or_default());
    cells
}

/// A CSV writer with the table's dialect (`,`, `"` quoting only where needed, `\n`).
pub(super) fn writer<W: std::io::Write>(w: W) -> csv::Writer<W> {
    csv::WriterBuilder::new()
        .has_headers(false)
        .terminator(csv::Terminator::Any(b'\n'))
        .quote_style(csv::QuoteStyle::Necessary)
        .from_writer(w)
}

/// Writes the header (when `with_header`) and `rows` as CSV into `out`.
pub(super) fn write_rows<W: std::io::Write>(
    spec: &CampaignSpec,
    out: W,
    with_header: bool,
    rows: &[RunRow],
) -> Result<W, csv::Error> {
    let mut w = writer(out);
    if with_header {
        w.write_record(header(spec))?;
    }
    for r in rows {
        w.write_record(record(spec, r))?;
    }
    w.flush()?;
    w.into_inner().map_err(|e| csv::Error::from(e.into_error()))
}

/// The whole `runs.csv` text.
pub(super) fn csv_text(spec: &CampaignSpec, rows: &[RunRow]) -> String {
    let bytes = write_rows(spec, Vec::new(), true, rows).expect("writing into memory cannot fail");
    String::from_utf8(bytes).expect("the cells are UTF-8")
}

/// Parses the rows of a `runs.csv` written for `plan`, checking every input cell against the
/// plan. A last line without its newline (an interrupted write) is ignored. `path` names the
/// file in errors. A table written before the `invalid` and `error` columns existed (its header
/// ends at the metric columns) is read as one whose runs are all valid. Each run's scenario is
/// built again for its warnings, and must be invalid exactly when the row says so.
pub(super) fn parse_rows(
    plan: &Plan,
    path: &Path,
    text: &str,
) -> Result<Vec<RunRow>, CampaignError> {
    let spec = plan.spec;
    let header = header(spec);
    // The piece after the last newline is empty, or a row cut short by an interruption.
    let text = &text[..text.rfind('\n').map_or(0, |k| k + 1)];
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut records = reader.records();
    let Some(first) = records.next() else {
        return Ok(Vec::new());
    };
    let found: Vec<String> = match first {
        Ok(r) => r.iter().map(str::to_string).collect(),
        Err(e) => vec![format!("<unreadable: {e}>")],
    };
    let legacy = found.len() + OUTCOME_COLUMNS.len() == header.len() && header.starts_with(&found);
    let width = found.len();
    if found != header && !legacy {
        return Err(data_err(
            path,
            format!(
                "the header does not match this campaign: expected `{}`, found `{}`",
                header.join(","),
                text.lines().next().unwrap_or("")
            ),
        ));
    }
    let ni = 2 + spec.grid.len() + spec.random.len();
    let mut rows = Vec::new();
    for rec in records {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            data_err(path, format!("line {line}: {e}"))
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        let at = |m: String| data_err(path, format!("line {line}: {m}"));
        if rec.len() == 1 && rec[0].is_empty() {
            continue;
        }
        if rec.len() != width {
            return Err(at(format!("expected {width} cells, found {}", rec.len())));
        }
        let run: u64 = rec[0].parse().map_err(|_| {
            at(format!(
                "column `run`: expected a run index, found `{}`",
                &rec[0]
            ))
        })?;
        if run >= plan.total {
            return Err(at(format!(
                "run {run} is beyond this campaign's {} runs (a campaign can be extended with more runs, not shortened)",
                plan.total
            )));
        }
        let inp = plan.inputs(run);
        let want = input_cells(spec, run, inp.seed, &inp.levels, &inp.draws);
        for c in 1..ni {
            if rec[c] != want[c] {
                return Err(at(format!(
                    "run {run} has {} = `{}` but this campaign gives `{}`: the file belongs to another campaign",
                    header[c], &rec[c], want[c]
                )));
            }
        }
        let invalid = if legacy {
            None
        } else {
            match &rec[width - 2] {
                "0" if rec[width - 1].is_empty() => None,
                "1" if !rec[width - 1].is_empty() => Some(rec[width - 1].to_string()),
                flag => {
                    return Err(at(format!(
                        "columns `invalid`, `error`: expected 0 and no message, or 1 and the validation message, found {flag} and `{}`",
                        &rec[width - 1]
                    )));
                }
            }
        };
        let m: Vec<&str> = rec.iter().skip(ni).collect();
        let f = |j: usize| -> Result<f64, CampaignError> {
            if m[j].is_empty() {
                return Ok(f64::NAN);
            }
            m[j].parse::<f64>().map_err(|_| {
                at(format!(
                    "column `{}`: expected a number, found `{}`",
                    METRIC_COLUMNS[j], m[j]
                ))
            })
        };
        let b = |j: usize| -> Result<bool, CampaignError> {
            match m[j] {
                "0" => Ok(false),
                "1" => Ok(true),
                other => Err(at(format!(
                    "column `{}`: expected 0 or 1, found `{other}`",
                    METRIC_COLUMNS[j]
                ))),
            }
        };
        let wall_s = f(8)?;
        if invalid.is_some() {
            if let Some(c) = (0..8).find(|&j| !m[j].is_empty()) {
                return Err(at(format!(
                    "column `{}`: expected an empty cell for an invalid run, found `{}`",
                    METRIC_COLUMNS[c], m[c]
                )));
            }
            rows.push(RunRow {
                run,
                seed: inp.seed,
                levels: inp.levels,
                draws: inp.draws,
                metrics: RunMetrics::NONE,
                wall_s,
                invalid,
                warnings: Vec::new(),
            });
            continue;
        }
        let stopped = b(7)?;
        let metrics = RunMetrics {
            // Older tables could mark a stopped run as kept; a stopped run is never kept.
            edges_kept: b(0)? && !stopped,
            first_loss_t_s: if m[1].is_empty() { None } else { Some(f(1)?) },
            min_side_distance_m: f(2)?,
            max_e_tilde_m: f(3)?,
            max_estimate_error_m: f(4)?,
            lyapunov_increase_steps: m[5].parse().map_err(|_| {
                at(format!(
                    "column `lyapunov_increase_steps`: expected a count, found `{}`",
                    m[5]
                ))
            })?,
            cost_F_final: f(6)?,
            stopped,
            resilience: None,
        };
        let mut metrics = metrics;
        if spec.resilience_columns() {
            let x: Vec<&str> = m.iter().skip(METRIC_COLUMNS.len()).copied().collect();
            let col = |j: usize| RESILIENCE_COLUMNS[j];
            let of = |j: usize| -> Result<Option<f64>, CampaignError> {
                if x[j].is_empty() {
                    return Ok(None);
                }
                x[j].parse::<f64>().map(Some).map_err(|_| {
                    at(format!(
                        "column `{}`: expected a number, found `{}`",
                        col(j),
                        x[j]
                    ))
                })
            };
            let ou = |j: usize| -> Result<Option<u64>, CampaignError> {
                if x[j].is_empty() {
                    return Ok(None);
                }
                x[j].parse::<u64>().map(Some).map_err(|_| {
                    at(format!(
                        "column `{}`: expected a count, found `{}`",
                        col(j),
                        x[j]
                    ))
                })
            };
            metrics.resilience = Some(Resilience {
                max_formation_error_m: of(0)?.unwrap_or(f64::NAN),
                alarms: ou(1)?,
                false_alarms: ou(2)?,
                detected: [of(3)?, of(5)?, of(7)?],
                delay_s: [of(4)?, of(6)?, of(8)?],
            });
        }
        rows.push(RunRow {
            run,
            seed: inp.seed,
            levels: inp.levels,
            draws: inp.draws,
            metrics,
            wall_s,
            invalid: None,
            warnings: Vec::new(),
        });
    }
    rows.sort_by_key(|r| r.run);
    if let Some(w) = rows.windows(2).find(|w| w[0].run == w[1].run) {
        return Err(data_err(path, format!("run {} appears twice", w[0].run)));
    }
    let runs: Vec<u64> = rows.iter().map(|r| r.run).collect();
    for (r, outcome) in rows.iter_mut().zip(plan.outcomes(&runs)) {
        match (outcome, &r.invalid) {
            (Ok(w), None) => r.warnings = w,
            (Err(_), Some(_)) => {}
            (Ok(_), Some(_)) => {
                return Err(data_err(
                    path,
                    format!(
                        "run {} is marked invalid, but its scenario is valid: the file belongs to another campaign or version of fov (rerun with --force)",
                        r.run
                    ),
                ));
            }
            (Err(m), None) => {
                return Err(data_err(
                    path,
                    format!(
                        "run {} has results, but its scenario is invalid ({m}): the file belongs to another campaign or version of fov (rerun with --force)",
                        r.run
                    ),
                ));
            }
        }
    }
    Ok(rows)
}

/// A column of the per-run table.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// Counts and indices.
    U64(Vec<u64>),
    /// Numbers (`first_loss_t_s` is NaN where no edge was lost).
    F64(Vec<f64>),
    /// Flags.
    Bool(Vec<bool>),
    /// Text (case labels, and grid levels that are not all numbers or all booleans).
    Str(Vec<String>),
}

impl CampaignResult {
    /// The `runs.csv` column names.
    pub fn header(&self) -> Vec<String> {
        header(&self.spec)
    }

    /// The `runs.csv` text.
    pub fn csv(&self) -> String {
        csv_text(&self.spec, &self.rows)
    }

    /// The table as typed columns, named as in `runs.csv`.
    pub fn columns(&self) -> Vec<(String, Column)> {
        let rows = &self.rows;
        let f = |g: &dyn Fn(&RunRow) -> f64| Column::F64(rows.iter().map(g).collect());
        let mut out = vec![
            (
                "run".to_string(),
                Column::U64(rows.iter().map(|r| r.run).collect()),
            ),
            (
                "seed".to_string(),
                Column::U64(rows.iter().map(|r| r.seed).collect()),
            ),
        ];
        for (k, g) in self.spec.grid.iter().enumerate() {
            if g.is_cases() {
                let labels = rows
                    .iter()
                    .map(|r| g.cases[r.levels[k]].label.clone())
                    .collect();
                out.push((g.column().to_string(), Column::Str(labels)));
                continue;
            }
            let vals: Vec<&Value> = rows.iter().map(|r| &g.levels[r.levels[k]]).collect();
            let col = if g.levels.iter().all(Value::is_number) {
                Column::F64(
                    vals.iter()
                        .map(|v| v.as_f64().unwrap_or(f64::NAN))
                        .collect(),
                )
            } else if g.levels.iter().all(Value::is_boolean) {
                Column::Bool(vals.iter().map(|v| v.as_bool().unwrap_or(false)).collect())
            } else {
                Column::Str(vals.iter().map(|v| level_text(v)).collect())
            };
            out.push((g.path.clone(), col));
        }
        for (k, r) in self.spec.random.iter().enumerate() {
            out.push((r.path.clone(), f(&|row| row.draws[k])));
        }
        let m =
            |g: fn(&RunMetrics) -> f64| Column::F64(rows.iter().map(|r| g(&r.metrics)).collect());
        out.extend([
            (
                "edges_kept".into(),
                Column::Bool(rows.iter().map(|r| r.metrics.edges_kept).collect()),
            ),
            (
                "first_loss_t_s".into(),
                m(|x| x.first_loss_t_s.unwrap_or(f64::NAN)),
            ),
            ("min_side_distance_m".into(), m(|x| x.min_side_distance_m)),
            ("max_e_tilde_m".into(), m(|x| x.max_e_tilde_m)),
            ("max_estimate_error_m".into(), m(|x| x.max_estimate_error_m)),
            (
                "lyapunov_increase_steps".into(),
                Column::U64(
                    rows.iter()
                        .map(|r| r.metrics.lyapunov_increase_steps)
                        .collect(),
                ),
            ),
            ("cost_F_final".into(), m(|x| x.cost_F_final)),
            (
                "stopped".into(),
                Column::Bool(rows.iter().map(|r| r.metrics.stopped).collect()),
            ),
            ("wall_s".into(), f(&|row| row.wall_s)),
        ]);
        if self.spec.resilience_columns() {
            let x = |g: &dyn Fn(&Resilience) -> Option<f64>| {
                Column::F64(
                    rows.iter()
                        .map(|r| {
                            r.metrics
                                .resilience
                                .as_ref()
                                .and_then(g)
                                .unwrap_or(f64::NAN)
                        })
                        .collect(),
                )
            };
            out.push((
                RESILIENCE_COLUMNS[0].into(),
                x(&|r| Some(r.max_formation_error_m)),
            ));
            out.push((
                RESILIENCE_COLUMNS[1].into(),
                x(&|r| r.alarms.map(|v| v as f64)),
            ));
            out.push((
                RESILIENCE_COLUMNS[2].into(),
                x(&|r| r.false_alarms.map(|v| v as f64)),
            ));
            for k in 0..3 {
                out.push((RESILIENCE_COLUMNS[3 + 2 * k].into(), x(&|r| r.detected[k])));
                out.push((RESILIENCE_COLUMNS[4 + 2 * k].into(), x(&|r| r.delay_s[k])));
            }
        }
        out.push((
            OUTCOME_COLUMNS[0].into(),
            Column::Bool(rows.iter().map(|r| !r.is_valid()).collect()),
        ));
        out.push((
            OUTCOME_COLUMNS[1].into(),
            Column::Str(
                rows.iter()
                    .map(|r| r.invalid.clone().unwrap_or_default())
                    .collect(),
            ),
        ));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> CampaignSpec {
        CampaignSpec::from_toml_str(
            "base = \"paper-nominal\"\nruns = 2\n[[grid]]\npath = \"adaptive.mode\"\nlevels = [\"paper\", \"off\"]\n[[grid]]\npath = \"robots[0].position_m\"\nlevels = [[-1.55, 0.0]]\n[[random]]\npath = \"control.k_p\"\nuniform = { low = 1.0, high = 2.0 }\n",
            "t.toml",
            Path::new("."),
        )
        .unwrap()
    }

    fn row(plan: &Plan, run: u64, stopped: bool) -> RunRow {
        let inp = plan.inputs(run);
        RunRow {
            run,
            seed: inp.seed,
            levels: inp.levels,
            draws: inp.draws,
            metrics: RunMetrics {
                edges_kept: !stopped,
                first_loss_t_s: stopped.then_some(0.25),
                min_side_distance_m: 0.1 + run as f64 * 1e-17,
                max_e_tilde_m: 1e-300,
                max_estimate_error_m: 1e16,
                lyapunov_increase_steps: 7,
                cost_F_final: -0.0,
                stopped,
                resilience: None,
            },
            wall_s: 0.5,
            invalid: None,
            warnings: Vec::new(),
        }
    }

    #[test]
    fn metrics_a_run_did_not_measure_are_empty_cells_never_nan() {
        let spec = spec();
        let plan = Plan::new(&spec).unwrap();
        let mut r = row(&plan, 0, false);
        // What a run with `monitor = false` reports.
        r.metrics.min_side_distance_m = f64::NAN;
        r.metrics.max_e_tilde_m = f64::NAN;
        r.metrics.max_estimate_error_m = f64::NAN;
        r.metrics.cost_F_final = f64::NAN;
        let text = csv_text(&spec, std::slice::from_ref(&r));
        assert!(!text.contains("NaN"), "{text}");
        let line = text.lines().nth(1).unwrap();
        assert!(line.ends_with(",1,,,,,7,,0,0.5,0,"), "{line}");
        let back = parse_rows(&plan, Path::new("runs.csv"), &text).unwrap();
        let m = &back[0].metrics;
        assert!(m.min_side_distance_m.is_nan() && m.max_e_tilde_m.is_nan());
        assert!(m.max_estimate_error_m.is_nan() && m.cost_F_final.is_nan());
        assert_eq!(csv_text(&spec, &back), text);
    }

    #[test]
    fn rows_round_trip_bitwise_with_quoting_where_needed() {
        let spec = spec();
        let plan = Plan::new(&spec).unwrap();
        let rows: Vec<RunRow> = (0..4).map(|r| row(&plan, r, r == 3)).collect();
        let text = csv_text(&spec, &rows);
        let mut lines = text.lines();
        assert_eq!(
            lines.next().unwrap(),
            "run,seed,adaptive.mode,robots[0].position_m,control.k_p,edges_kept,first_loss_t_s,min_side_distance_m,max_e_tilde_m,max_estimate_error_m,lyapunov_increase_steps,cost_F_final,stopped,wall_s,invalid,error"
        );
        let first = lines.next().unwrap();
        // The list level holds a comma, so it is quoted; numbers are in `{:?}` form.
        assert!(
            first.contains(",paper,\"[-1.55,0.0]\",")
                && first.ends_with(",1,,0.1,1e-300,1e16,7,-0.0,0,0.5,0,"),
            "{first}"
        );
        assert!(
            text.ends_with(",0,0.25,0.10000000000000003,1e-300,1e16,7,-0.0,1,0.5,0,\n"),
            "{text}"
        );
        let back = parse_rows(&plan, Path::new("runs.csv"), &text).unwrap();
        assert_eq!(back, rows);
        assert_eq!(csv_text(&spec, &back), text);
        // A last row cut short is dropped; a changed input is refused with its line.
        let cut = &text[..text.len() - 5];
        assert_eq!(parse_rows(&plan, Path::new("r"), cut).unwrap().len(), 3);
        let bad = text.replace(",paper,", ",off,");
        let e = parse_rows(&plan, Path::new("r.csv"), &bad)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("r.csv: line 2") && e.contains("adaptive.mode"),
            "{e}"
        );
    }

    #[test]
    fn invalid_rows_round_trip_with_their_message_quoted() {
        let spec = spec();
        let plan = Plan::new(&spec).unwrap();
        let mut r = row(&plan, 1, false);
        // A message holding a comma and quotes is quoted as RFC 4180 asks.
        r.invalid = Some("field `x`: expected a, b or \"c\", found d".into());
        r.metrics = RunMetrics::NONE;
        let text = csv_text(&spec, std::slice::from_ref(&r));
        let line = text.lines().nth(1).unwrap();
        assert!(
            line.ends_with(",,,,,,,,,0.5,1,\"field `x`: expected a, b or \"\"c\"\", found d\""),
            "{line}"
        );
        // The scenario of run 1 is valid, so a row calling it invalid belongs elsewhere.
        let e = parse_rows(&plan, Path::new("r.csv"), &text)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("run 1 is marked invalid, but its scenario is valid"),
            "{e}"
        );
        // A flag without its message (or the reverse) is refused, naming both columns.
        let ok = csv_text(&spec, &[row(&plan, 1, false)]);
        let bad = ok.replace(",0.5,0,\n", ",0.5,1,\n");
        let e = parse_rows(&plan, Path::new("r.csv"), &bad)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("r.csv: line 2: columns `invalid`, `error`"),
            "{e}"
        );
    }

    #[test]
    fn a_stopped_row_is_never_kept_even_if_an_old_file_says_so() {
        let spec = spec();
        let plan = Plan::new(&spec).unwrap();
        let mut r = row(&plan, 0, true);
        r.metrics.edges_kept = true;
        let text = csv_text(&spec, &[r]);
        let back = parse_rows(&plan, Path::new("r"), &text).unwrap();
        assert!(back[0].metrics.stopped && !back[0].metrics.edges_kept);
        assert!(!back[0].metrics.preserved());
    }
}
