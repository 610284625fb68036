//! The tables of the `reactions` and `noise-model` campaigns, read from their `summary.json`.

use super::Section;
use super::format::{count, fixed, num, table, text};
use serde_json::Value;

/// The `reactions` campaign's summary, relative to the root.
pub const REACTIONS_SUMMARY: &str = "docs/data/reactions-summary.json";

/// The `noise-model` campaign's summary, relative to the root.
pub const NOISE_SUMMARY: &str = "docs/data/noise-model-summary.json";

/// One cell: its labels by factor and its `by_cell` entry.
struct Cell<'a> {
    labels: Vec<(&'a str, &'a str)>,
    stats: &'a Value,
}

impl<'a> Cell<'a> {
    fn level(&self, factor: &str) -> &'a str {
        self.labels
            .iter()
            .find(|(f, _)| *f == factor)
            .map_or("", |(_, l)| l)
    }
}

fn cells<'a>(v: &'a Value, factors: &[&'a str], origin: &str) -> Result<Vec<Cell<'a>>, String> {
    let by_cell = v["by_cell"]
        .as_array()
        .ok_or_else(|| format!("{origin}: expected a list `by_cell`"))?;
    by_cell
        .iter()
        .map(|c| {
            let labels = factors
                .iter()
                .map(|f| Ok((*f, text(&c["levels"], f)?)))
                .collect::<Result<Vec<_>, String>>()
                .map_err(|e| format!("{origin}: {e}"))?;
            Ok(Cell { labels, stats: c })
        })
        .collect()
}

/// The labels of `factor` in the order the cells first show them (the spec's order).
fn labels<'a>(cells: &[Cell<'a>], factor: &str) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for c in cells {
        let l = c.level(factor);
        if !out.contains(&l) {
            out.push(l);
        }
    }
    out
}

/// An attack's label without its onset (`… from 45 s`).
fn family(attack: &str) -> &str {
    attack.rsplit_once(" from ").map_or(attack, |(a, _)| a)
}

/// `kept/runs` over some cells, with the earliest first loss when some run lost an edge.
fn kept(cells: &[&Cell<'_>]) -> Result<String, String> {
    let (mut runs, mut preserved) = (0, 0);
    let mut first = f64::INFINITY;
    for c in cells {
        runs += count(c.stats, "runs")?;
        preserved += count(c.stats, "preserved")?;
        if count(c.stats, "lost")? > 0 {
            first = first.min(num(c.stats, "first_loss_t_s_min"));
        }
    }
    Ok(if preserved < runs {
        format!("{preserved}/{runs} ({} s)", fixed(first, 0))
    } else {
        format!("{preserved}/{runs}")
    })
}

/// The sections `reactions-counts`, `reactions` and `reactions-detection` from the `reactions`
/// campaign's summary.
pub fn reaction_sections(summary: &str, origin: &str) -> Result<Vec<Section>, String> {
    let v: Value = serde_json::from_str(summary).map_err(|e| format!("{origin}: not JSON: {e}"))?;
    let factors = ["reaction", "noise model", "network", "attack"];
    let cells = cells(&v, &factors, origin)?;
    let attacks: Vec<&str> = {
        let mut out: Vec<&str> = Vec::new();
        for a in labels(&cells, "attack") {
            if !out.contains(&family(a)) {
                out.push(family(a));
            }
        }
        out
    };
    let models = labels(&cells, "noise model");
    let networks = labels(&cells, "network");
    let pick = |reaction: &str, model: Option<&str>, network: Option<&str>, attack: &str| {
        cells
            .iter()
            .filter(|c| {
                c.level("reaction") == reaction
                    && model.is_none_or(|m| c.level("noise model") == m)
                    && network.is_none_or(|n| c.level("network") == n)
                    && family(c.level("attack")) == attack
            })
            .collect::<Vec<_>>()
    };
    let mut header = vec!["attack".to_string(), "reaction off (all)".to_string()];
    for m in &models {
        for n in &networks {
            header.push(format!("on: {m}, {n}"));
        }
    }
    let mut rows = Vec::new();
    for a in &attacks {
        let mut row = vec![a.to_string(), kept(&pick("off", None, None, a))?];
        for m in &models {
            for n in &networks {
                row.push(kept(&pick("on", Some(m), Some(n), a))?);
            }
        }
        rows.push(row);
    }
    let header_refs: Vec<&str> = header.iter().map(String::as_str).collect();
    let kept_table = table(&header_refs, &rows);

    let on: Vec<&Cell> = cells
        .iter()
        .filter(|c| c.level("reaction") == "on")
        .collect();
    let on_lost: u64 = on
        .iter()
        .map(|c| count(c.stats, "lost"))
        .sum::<Result<u64, String>>()?;
    let on_runs: u64 = on
        .iter()
        .map(|c| count(c.stats, "runs"))
        .sum::<Result<u64, String>>()?;
    let counts = format!(
        "- {} runs, {} per cell, in {} cells; with reactions {on_runs} runs, of which {on_lost} lost an edge.\n",
        count(&v, "runs")?,
        count(&v, "runs_per_cell")?,
        cells.len()
    );

    // Detection delay of the spoofs with reactions on, per noise model and network: the largest
    // delay of any cell, and the cells' medians' range.
    let mut drows = Vec::new();
    for m in &models {
        for n in &networks {
            let mut medians = Vec::new();
            let mut worst = 0.0f64;
            let mut false_alarms = 0;
            for c in on
                .iter()
                .filter(|c| c.level("noise model") == *m && c.level("network") == *n)
            {
                let d = &c.stats["detection"];
                false_alarms += count(d, "false_alarms")?;
                let cam = &d["camera"];
                if count(cam, "runs")? > 0 {
                    medians.push(num(cam, "delay_s_median"));
                    worst = worst.max(num(cam, "delay_s_max"));
                }
            }
            medians.sort_by(f64::total_cmp);
            let (lo, hi) = (
                medians.first().copied().unwrap_or(f64::NAN),
                medians.last().copied().unwrap_or(f64::NAN),
            );
            drows.push(vec![
                m.to_string(),
                n.to_string(),
                format!("{}–{} s", fixed(lo, 1), fixed(hi, 1)),
                format!("{} s", fixed(worst, 1)),
                false_alarms.to_string(),
            ]);
        }
    }
    let detection = table(
        &[
            "noise model",
            "network",
            "camera alarm delay: cell medians",
            "largest",
            "false alarms",
        ],
        &drows,
    );
    Ok(vec![
        Section {
            name: "reactions-counts",
            text: counts,
        },
        Section {
            name: "reactions",
            text: kept_table,
        },
        Section {
            name: "reactions-detection",
            text: detection,
        },
    ])
}

/// The section `noise-model` from the `noise-model` campaign's summary: false alarms per
/// swarm-hour per noise case, noise model and network.
pub fn noise_sections(summary: &str, origin: &str) -> Result<Vec<Section>, String> {
    let v: Value = serde_json::from_str(summary).map_err(|e| format!("{origin}: not JSON: {e}"))?;
    let factors = ["noise model", "network", "noise"];
    let cells = cells(&v, &factors, origin)?;
    let models = labels(&cells, "noise model");
    let networks = labels(&cells, "network");
    let mut header = vec!["noise".to_string()];
    for m in &models {
        for n in &networks {
            header.push(format!("{m}, {n}"));
        }
    }
    let mut rows = Vec::new();
    for noise in labels(&cells, "noise") {
        let mut row = vec![noise.to_string()];
        for m in &models {
            for n in &networks {
                let c = cells
                    .iter()
                    .find(|c| {
                        c.level("noise") == noise
                            && c.level("noise model") == *m
                            && c.level("network") == *n
                    })
                    .ok_or_else(|| format!("{origin}: no cell for {noise} / {m} / {n}"))?;
                let d = &c.stats["detection"];
                let rate = num(d, "false_alarms_per_hour");
                let mut s = format!(
                    "{} ({})",
                    if rate >= 10.0 {
                        fixed(rate, 0)
                    } else {
                        fixed(rate, 2)
                    },
                    count(d, "false_alarms")?
                );
                if count(c.stats, "lost")? > 0 {
                    s.push_str(&format!(
                        "; kept {}/{}",
                        count(c.stats, "preserved")?,
                        count(c.stats, "runs")?
                    ));
                }
                row.push(s);
            }
        }
        rows.push(row);
    }
    let hours = cells
        .first()
        .map_or(f64::NAN, |c| num(&c.stats["detection"], "hours"));
    let header_refs: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut text = format!(
        "{} runs, {} per cell, {} swarm-hours per cell.\n\n",
        count(&v, "runs")?,
        count(&v, "runs_per_cell")?,
        fixed(hours, 2)
    );
    text.push_str(&table(&header_refs, &rows));
    Ok(vec![Section {
        name: "noise-model",
        text,
    }])
}
