//! The parts of `docs/reproduction.md` that come from runs of the built-ins and from the
//! observer design: each built-in runs as `fov run NAME --json --no-log` runs it (no rows
//! recorded, the summary folded in step by step) and its summary is read as the JSON that
//! command prints.

use super::Section;
use super::format::{count, fixed, fixed_or_zero, num, sig4, small, table, text};
use fov_sim::Scenario;
use fov_sim::run::{RunOptions, run_built};
use fov_sim::scenario::BUILTINS;
use serde_json::Value;
use std::path::Path;

/// The `fov run --json` object of a scenario given as TOML text.
fn summary_of(scenario: &Scenario) -> Result<Value, String> {
    let built = scenario
        .build()
        .map_err(|e| format!("{}: {e}", scenario.name))?;
    let result = run_built(&built, &RunOptions::streaming(0), &mut [])
        .map_err(|e| format!("{}: {e}", scenario.name))?;
    serde_json::to_value(&result.summary).map_err(|e| format!("{}: {e}", scenario.name))
}

/// `adaptive-diamond` with the paper's exact cancellation, `adaptive.mode = "paper"`.
fn diamond_paper_mode() -> Result<Scenario, String> {
    let text = fov_sim::scenario::builtin_text("adaptive-diamond")
        .ok_or("the built-in adaptive-diamond is missing")?;
    let from = "mode = \"regularized\"";
    if text.matches(from).count() != 1 {
        return Err(format!(
            "adaptive-diamond: expected one line `{from}` to turn into the paper's mode"
        ));
    }
    let text = text.replace(from, "mode = \"paper\"");
    Scenario::from_toml_str(&text, "adaptive-diamond (mode = paper)").map_err(|e| e.to_string())
}

fn edges_kept(s: &Value) -> String {
    match s.get("first_edge_loss").filter(|l| !l.is_null()) {
        None => "yes".into(),
        Some(l) => {
            let e = &l["edge"];
            format!("no: {}-{} at {} s", e[0], e[1], fixed(num(l, "t_s"), 2))
        }
    }
}

/// The estimate error: 4 decimals below 100 m, 2 above.
fn estimate_error(v: f64) -> String {
    if v.abs() >= 100.0 {
        fixed(v, 2)
    } else {
        fixed_or_zero(v, 4)
    }
}

fn builtins_table(summaries: &[(&str, Value)]) -> Result<String, String> {
    let header = [
        "scenario",
        "steps",
        "edges kept",
        "min side distance (m)",
        "V start → end",
        "V̇ > P_ext steps",
        "F final",
        "max ‖ẽ‖ (m)",
        "max ‖p − p̄‖ (m)",
    ];
    let mut rows = Vec::new();
    for (name, s) in summaries {
        rows.push(vec![
            format!("`{name}`"),
            count(s, "steps")?.to_string(),
            edges_kept(s),
            fixed(num(s, "min_side_distance_m"), 4),
            format!(
                "{} → {}",
                fixed(num(s, "lyapunov_initial"), 6),
                fixed(num(s, "lyapunov_final"), 6)
            ),
            count(s, "lyapunov_increase_steps")?.to_string(),
            small(num(s, "cost_F_final")),
            fixed_or_zero(num(s, "max_e_tilde_m"), 4),
            estimate_error(num(s, "max_estimate_error_m")),
        ]);
    }
    Ok(table(&header, &rows))
}

/// `k12 = 1.0005, ...` of a summary's final gains, or `None` when every gain is 1.
fn gains(s: &Value) -> Option<String> {
    let g = s.get("gains_final")?.as_array()?;
    let all_one = g.iter().all(|e| e[2].as_f64() == Some(1.0));
    (!all_one).then(|| {
        g.iter()
            .map(|e| {
                format!(
                    "k{}-{} = {}",
                    e[0],
                    e[1],
                    fixed(e[2].as_f64().unwrap_or(f64::NAN), 4)
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    })
}

fn details_table(summaries: &[(&str, Value)], diamond_paper: &Value) -> Result<String, String> {
    let mut rows: Vec<Vec<String>> = Vec::new();
    let mut row = |who: &str, what: &str, value: String| {
        rows.push(vec![who.to_string(), what.to_string(), value]);
    };
    for (name, s) in summaries {
        let who = format!("`{name}`");
        if let Some(g) = gains(s) {
            row(&who, "final gains", g);
            let counts = [
                count(s, "gain_projections")?,
                count(s, "w_clamp_steps")?,
                count(s, "cancellation_failed_steps")?,
            ];
            if counts.iter().any(|&c| c > 0) {
                row(
                    &who,
                    "gain projections; steps with w clamped; steps where the cancellation failed",
                    format!("{}; {}; {}", counts[0], counts[1], counts[2]),
                );
            }
        }
        if s.get("detector").is_some_and(|d| !d.is_null()) {
            let d = &s["detector"];
            let faults = d["faults"].as_array().map_or(0, Vec::len);
            row(
                &who,
                "faults named; alarms; false alarms",
                format!(
                    "{} of {faults}; {}; {}",
                    count(d, "faults_detected")?,
                    count(d, "alarms")?,
                    count(d, "false_alarms")?
                ),
            );
            row(
                &who,
                "largest formation error ‖p_i + L_d h_i − p_j‖ (m)",
                fixed(num(s, "max_formation_error_m"), 2),
            );
        }
    }
    let built = Scenario::builtin("adaptive-diamond")
        .and_then(|s| s.build())
        .map_err(|e| e.to_string())?;
    let graph = fov_sim::design::graph_report(&built.graph).map_err(|e| e.to_string())?;
    row(
        "`adaptive-diamond`",
        "λ_min of sym(L̄) (`fov check-graph`)",
        fixed(num(&graph, "lambda_min"), 3),
    );
    let who = "`adaptive-diamond`, `adaptive.mode = \"paper\"`";
    row(who, "edges kept", edges_kept(diamond_paper));
    row(
        who,
        "max cancellation residual",
        format!("{:.0e}", num(diamond_paper, "cancellation_residual_max")),
    );
    row(
        who,
        "gain projections",
        count(diamond_paper, "gain_projections")?.to_string(),
    );
    if let Some(g) = gains(diamond_paper) {
        row(who, "final gains", g);
    }
    Ok(table(&["scenario", "figure", "value"], &rows))
}

fn alarms_table(summaries: &[(&str, Value)]) -> Result<String, String> {
    let mut rows = Vec::new();
    for (name, s) in summaries {
        for a in s["alarms"].as_array().into_iter().flatten() {
            let offset = &a["residual_m"];
            rows.push(vec![
                format!("`{name}`"),
                fixed(num(a, "t_s"), 2),
                a["robot"].to_string(),
                text(a, "kind")?.to_string(),
                if a["isolated"].as_bool() == Some(true) {
                    "yes".into()
                } else {
                    "no".into()
                },
                a["residuals"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(Value::as_str)
                    .collect::<Vec<_>>()
                    .join(", "),
                format!(
                    "({}, {})",
                    fixed(offset[0].as_f64().unwrap_or(f64::NAN), 3),
                    fixed(offset[1].as_f64().unwrap_or(f64::NAN), 3)
                ),
            ]);
        }
    }
    Ok(table(
        &[
            "scenario",
            "t (s)",
            "robot",
            "kind",
            "isolated",
            "residuals that fired",
            "mean residual (m)",
        ],
        &rows,
    ))
}

/// `a·I` when `m` is a multiple of the identity to 4 significant digits, else its rows.
fn gain_matrix(m: &Value) -> String {
    let at = |r: usize, c: usize| m[r][c].as_f64().unwrap_or(f64::NAN);
    let off = at(0, 1).abs().max(at(1, 0).abs());
    if sig4(at(0, 0)) == sig4(at(1, 1)) && off < 1e-12 * at(0, 0).abs().max(1.0) {
        format!("{}·I", sig4(at(0, 0)))
    } else {
        format!(
            "[[{}, {}], [{}, {}]]",
            sig4(at(0, 0)),
            sig4(at(0, 1)),
            sig4(at(1, 0)),
            sig4(at(1, 1))
        )
    }
}

fn design_table() -> Result<String, String> {
    let (a, gamma, r) = (1.0, 2.0, 0.1);
    let d = fov_core::hinf::design_observer(&(nalgebra::Matrix2::identity() * a), gamma, r)
        .map_err(|e| format!("design-observer: {}", fov_sim::design::flag_message(&e)))?;
    let v =
        serde_json::to_value(fov_sim::design::DesignReport::from(&d)).map_err(|e| e.to_string())?;
    Ok(table(
        &[
            "F1",
            "F2",
            "certified γ",
            "γ without the R̄ term",
            "lower bound",
        ],
        &[vec![
            gain_matrix(&v["f1"]),
            gain_matrix(&v["f2"]),
            sig4(num(&v, "gamma")),
            sig4(num(&v, "gamma_without_r")),
            sig4(num(&v, "gamma_lower_bound")),
        ]],
    ))
}

/// The largest |pose − reference| of the built-in `matlab-n{n}` over the rows of GNU Octave's
/// run of the authors' code kept in `tests/data/` (every 10th step and the last; x, y and θ
/// alike, in m and rad).
fn matlab_deviation(root: &Path, n: usize) -> Result<f64, String> {
    let path = root.join(format!("tests/data/matlab_n{n}_reference.csv"));
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let sc = Scenario::builtin(&format!("matlab-n{n}")).map_err(|e| e.to_string())?;
    let r = fov_sim::run::run(&sc, RunOptions::every(1)).map_err(|e| e.to_string())?;
    let pose = &r.trajectory.pose;
    let mut worst = 0.0f64;
    for line in text.lines().skip(1) {
        let row: Vec<f64> = line
            .split(',')
            .map(|v| v.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{}: {e} in `{line}`", path.display()))?;
        let k = row[0] as usize;
        let mine = pose
            .get(k * 3 * n..(k + 1) * 3 * n)
            .ok_or_else(|| format!("{}: step {k} beyond the run", path.display()))?;
        for (a, b) in mine.iter().zip(&row[1..]) {
            worst = worst.max((a - b).abs());
        }
    }
    Ok(worst)
}

fn matlab_table(root: &Path) -> Result<String, String> {
    let mut rows = Vec::new();
    for n in [5, 4, 3] {
        rows.push(vec![
            format!("`matlab-n{n}`"),
            format!("{:.1e}", matlab_deviation(root, n)?),
        ]);
    }
    Ok(table(
        &["scenario", "largest deviation ‖pose − reference‖∞ (m, rad)"],
        &rows,
    ))
}

/// The sections `builtins`, `details`, `alarms`, `matlab` and `observer-design`.
pub fn sections(root: &Path) -> Result<Vec<Section>, String> {
    let mut scenarios = Vec::new();
    for (name, _) in BUILTINS {
        scenarios.push((*name, Scenario::builtin(name).map_err(|e| e.to_string())?));
    }
    scenarios.push(("", diamond_paper_mode()?));
    let mut summaries =
        super::side_by_side(&scenarios, |(name, sc)| summary_of(sc).map(|s| (*name, s)))?;
    let (_, diamond_paper) = summaries.pop().ok_or("no runs")?;
    Ok(vec![
        Section {
            name: "builtins",
            text: builtins_table(&summaries)?,
        },
        Section {
            name: "details",
            text: details_table(&summaries, &diamond_paper)?,
        },
        Section {
            name: "alarms",
            text: alarms_table(&summaries)?,
        },
        Section {
            name: "matlab",
            text: matlab_table(root)?,
        },
        Section {
            name: "observer-design",
            text: design_table()?,
        },
    ])
}
