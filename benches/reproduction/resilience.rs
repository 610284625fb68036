//! The `resilience` campaign's tables, read from its `summary.json`, and the check of a few of
//! its runs against the rows kept from its `runs.csv`.

use super::Section;
use super::format::{count, fixed, num, table, text};
use fov_sim::campaign::{CampaignOptions, CampaignSpec, METRIC_COLUMNS, RESILIENCE_COLUMNS};
use serde_json::Value;
use std::path::Path;

/// The runs (0-based) whose rows are kept beside the summary and replayed by the check: every
/// variant, and faults of every family (run i is in cell i mod 84; the fault case varies
/// fastest), the last run among them.
pub const SAMPLE_RUNS: [u64; 8] = [0, 19, 33, 40, 52, 68, 71, 6719];

/// The case factors of the campaign: the table's columns and rows.
const VARIANT: &str = "variant";
const FAULT: &str = "fault";

/// A cell of the campaign: its two labels and its entry of `by_cell`.
struct Cell<'a> {
    variant: &'a str,
    fault: &'a str,
    stats: &'a Value,
}

/// The labels of one factor in the order the cells first show them (the spec's order).
fn labels<'a>(cells: &[Cell<'a>], pick: impl Fn(&Cell<'a>) -> &'a str) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for c in cells {
        let l = pick(c);
        if !out.contains(&l) {
            out.push(l);
        }
    }
    out
}

/// `1 [0.95]`: the rate and, when some run kept every edge, the Wilson 95 % lower bound; the
/// median time of first loss in brackets when some run lost an edge.
fn preservation(stats: &Value) -> Result<String, String> {
    let rate = num(stats, "preserved_rate");
    let low = stats["preserved_wilson95"][0].as_f64().unwrap_or(f64::NAN);
    let lost = count(stats, "lost")?;
    let mut out = if rate == 1.0 || rate == 0.0 {
        format!("{rate}")
    } else {
        fixed(rate, 2)
    };
    if rate > 0.0 {
        out.push_str(&format!(" [{}]", fixed(low, 2)));
    }
    if lost > 0 {
        out.push_str(&format!(
            " ({} s)",
            fixed(num(stats, "first_loss_t_s_median"), 0)
        ));
    }
    Ok(out)
}

/// A distance with 2 decimals, in exponent form from 10 km (a swarm that fell apart).
fn metres(v: f64) -> String {
    if v.abs() >= 1e4 {
        format!("{v:.1e}")
    } else {
        fixed(v, 2)
    }
}

/// A kind's detection figures: the mean fraction named, the median and largest delay.
fn named(kind: &Value) -> Result<String, String> {
    if count(kind, "runs")? == 0 {
        return Ok("—".into());
    }
    Ok(format!(
        "{}; {} s (≤ {} s)",
        fixed(num(kind, "detected_rate"), 2),
        fixed(num(kind, "delay_s_median"), 1),
        fixed(num(kind, "delay_s_max"), 1)
    ))
}

/// The sections `resilience`, `resilience-counts` and `resilience-detection` from the text of
/// the campaign's `summary.json` (`origin` names it in errors).
pub fn sections(summary: &str, origin: &str) -> Result<Vec<Section>, String> {
    let v: Value = serde_json::from_str(summary).map_err(|e| format!("{origin}: not JSON: {e}"))?;
    let bad = |what: &str| format!("{origin}: {what}");
    let by_cell = v["by_cell"]
        .as_array()
        .ok_or_else(|| bad("expected a list `by_cell`"))?;
    let mut cells = Vec::new();
    for c in by_cell {
        let levels = &c["levels"];
        cells.push(Cell {
            variant: text(levels, VARIANT).map_err(|e| bad(&e))?,
            fault: text(levels, FAULT).map_err(|e| bad(&e))?,
            stats: c,
        });
    }
    let variants = labels(&cells, |c| c.variant);
    let faults = labels(&cells, |c| c.fault);
    let find = |f: &str, var: &str| {
        cells
            .iter()
            .find(|c| c.fault == f && c.variant == var)
            .ok_or_else(|| bad(&format!("no cell for fault `{f}` and variant `{var}`")))
    };

    let mut header = vec!["fault \\ variant"];
    header.extend(variants.iter().copied());
    let mut rows = Vec::new();
    for f in &faults {
        let mut row = vec![f.to_string()];
        for var in &variants {
            row.push(preservation(find(f, var)?.stats)?);
        }
        rows.push(row);
    }
    let preserved_table = table(&header, &rows);

    let runs = count(&v, "runs").map_err(|e| bad(&e))?;
    let per_cell = count(&v, "runs_per_cell").map_err(|e| bad(&e))?;
    let (mut all, mut none, mut mixed) = (0, 0, 0);
    for c in &cells {
        let rate = num(c.stats, "preserved_rate");
        if rate == 1.0 {
            all += 1;
        } else if rate == 0.0 {
            none += 1;
        } else {
            mixed += 1;
        }
    }
    let low_all = fixed(
        by_cell
            .iter()
            .filter(|c| num(c, "preserved_rate") == 1.0)
            .map(|c| c["preserved_wilson95"][0].as_f64().unwrap_or(f64::NAN))
            .fold(f64::INFINITY, f64::min),
        3,
    );
    let fault_free: Vec<&Cell> = cells.iter().filter(|c| c.fault == "fault-free").collect();
    let hours: f64 = fault_free
        .iter()
        .map(|c| num(&c.stats["detection"], "hours"))
        .sum();
    let fault_free_false: u64 = fault_free
        .iter()
        .map(|c| count(&c.stats["detection"], "false_alarms"))
        .sum::<Result<u64, String>>()
        .map_err(|e| bad(&e))?;
    let with_false: Vec<String> = cells
        .iter()
        .filter(|c| count(&c.stats["detection"], "false_alarms").unwrap_or(0) > 0)
        .map(|c| {
            format!(
                "{} / {} ({})",
                c.variant,
                c.fault,
                count(&c.stats["detection"], "false_alarms").unwrap_or(0)
            )
        })
        .collect();
    let counts = format!(
        "- {runs} runs, {per_cell} per cell, in {} cells ({} variants × {} fault cases); the \
         Wilson 95 % lower bound of a cell with every run preserved is {low_all}.\n\
         - Cells with every run preserved: {all}; with none: {none}; mixed: {mixed}.\n\
         - Fault-free: {} simulated hours, {fault_free_false} false alarms.\n\
         - Cells with false alarms (variant / fault (alarms)): {}.\n",
        cells.len(),
        variants.len(),
        faults.len(),
        fixed(hours, 1),
        if with_false.is_empty() {
            "none".to_string()
        } else {
            with_false.join("; ")
        }
    );

    let mut rows = Vec::new();
    for f in &faults {
        for var in &variants {
            let d = &find(f, var)?.stats["detection"];
            rows.push(vec![
                f.to_string(),
                var.to_string(),
                named(&d["sensor"])?,
                named(&d["actuator"])?,
                named(&d["camera"])?,
                count(d, "false_alarms").map_err(|e| bad(&e))?.to_string(),
                metres(num(d, "max_formation_error_m_max")),
            ]);
        }
    }
    let detection = table(
        &[
            "fault",
            "variant",
            "sensor named; delay median (max)",
            "actuator named",
            "camera named",
            "false alarms",
            "max formation error (m)",
        ],
        &rows,
    );
    Ok(vec![
        Section {
            name: "resilience",
            text: preserved_table,
        },
        Section {
            name: "resilience-counts",
            text: counts,
        },
        Section {
            name: "resilience-detection",
            text: detection,
        },
    ])
}

/// The metric columns of a row of `runs.csv`: every column but the timing one.
fn metric_columns() -> Vec<&'static str> {
    METRIC_COLUMNS
        .iter()
        .chain(RESILIENCE_COLUMNS.iter())
        .copied()
        .filter(|c| *c != "wall_s")
        .collect()
}

/// The rows of [`SAMPLE_RUNS`] from the text of a campaign's `runs.csv`, without its timing
/// column, as the CSV kept beside the summary.
pub fn sample_rows(runs_csv: &str) -> Result<String, String> {
    let (header, lines) = super::csv_header(runs_csv, "runs.csv")?;
    let keep: Vec<usize> = (0..header.len())
        .filter(|&k| header[k] != "wall_s")
        .collect();
    let pick = |cells: &[&str]| keep.iter().map(|&k| cells[k]).collect::<Vec<_>>().join(",");
    let mut out = pick(&header) + "\n";
    for line in lines {
        // The labels hold no comma in this campaign, so a plain split reads the row.
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != header.len() {
            return Err(format!(
                "runs.csv: a row of {} cells: `{line}`",
                cells.len()
            ));
        }
        let run: u64 = cells[0]
            .parse()
            .map_err(|_| format!("runs.csv: a run index `{}`", cells[0]))?;
        if SAMPLE_RUNS.contains(&run) {
            out.push_str(&pick(&cells));
            out.push('\n');
        }
    }
    Ok(out)
}

/// Replays each run of the kept rows in `root` (the campaign spec as committed, the run's own
/// random stream) and returns the cells that differ, as `run i: column: kept → now`.
pub fn replay_sample(root: &Path) -> Result<Vec<String>, String> {
    let path = root.join(super::SAMPLE);
    let kept = std::fs::read_to_string(&path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let spec = CampaignSpec::load(&root.join(super::SPEC))
        .and_then(|s| s.resolved(&CampaignOptions::default()))
        .map_err(|e| e.to_string())?;
    let (header, lines) = super::csv_header(&kept, "the kept rows")?;
    let column = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| format!("{}: no column `{name}`", path.display()))
    };
    let names = metric_columns();
    let at: Vec<usize> = names.iter().map(|n| column(n)).collect::<Result<_, _>>()?;
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    if rows.len() != SAMPLE_RUNS.len() {
        return Err(format!(
            "{}: expected the {} rows of runs {:?}, found {}",
            path.display(),
            SAMPLE_RUNS.len(),
            SAMPLE_RUNS,
            rows.len()
        ));
    }
    let replayed = super::side_by_side(&rows, |cells| {
        let run: u64 = cells[0]
            .parse()
            .map_err(|_| format!("a run index `{}`", cells[0]))?;
        let (_, _, m) = fov_sim::campaign::replay(&spec, run).map_err(|e| e.to_string())?;
        let mut now: Vec<String> = m.cells().to_vec();
        match &m.resilience {
            Some(r) => now.extend(r.cells()),
            None => now.extend(std::iter::repeat_n(String::new(), RESILIENCE_COLUMNS.len())),
        }
        Ok((run, now))
    })?;
    let mut differ = Vec::new();
    for (cells, (run, now)) in rows.iter().zip(&replayed) {
        for (k, name) in names.iter().enumerate() {
            if cells[at[k]] != now[k] {
                differ.push(format!("run {run}: {name}: {} → {}", cells[at[k]], now[k]));
            }
        }
    }
    Ok(differ)
}
