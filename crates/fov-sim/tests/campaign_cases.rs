//! Case factors in campaigns: named cases that remove and set several fields at once, mixed with
//! path factors; their columns, summaries, hashes, errors, and shards, merges and resumes.

mod common;

use common::{Scratch, fov_in, json, scratch_in};
use fov_sim::campaign::{self, CampaignOptions, CampaignSpec, DirMode, TIMING_FIELDS};
use serde_json::Value;
use std::path::Path;

fn scratch(name: &str) -> Scratch {
    scratch_in("cases", name)
}

fn spec(text: &str) -> CampaignSpec {
    CampaignSpec::from_toml_str(text, "cases.toml", Path::new("."))
        .unwrap_or_else(|e| panic!("{e}"))
}

fn spec_error(text: &str) -> String {
    match CampaignSpec::from_toml_str(text, "bad.toml", Path::new(".")) {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

fn opts(threads: usize) -> CampaignOptions {
    CampaignOptions {
        threads: Some(threads),
        ..CampaignOptions::default()
    }
}

/// runs.csv without its timing column `wall_s` (found by the header; in a piece without the
/// header, the cell before `invalid` and `error`). No cell of these tables holds a comma.
fn without_wall(csv: &str) -> String {
    let first: Vec<&str> = csv.lines().next().unwrap_or("").split(',').collect();
    let w = first.iter().position(|h| *h == "wall_s");
    csv.lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(w.unwrap_or(cells.len() - 3));
            cells.join(",") + "\n"
        })
        .collect()
}

/// The summary as JSON without its timing fields and table path.
fn without_timing(summary: &Value) -> Value {
    let mut v = summary.clone();
    let m = v.as_object_mut().unwrap();
    for f in TIMING_FIELDS {
        m.remove(f);
    }
    m.remove("table");
    v
}

/// The metric cells of a runs.csv line (everything after the input columns).
fn metric_cells(line: &str, inputs: usize) -> Vec<String> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(line.as_bytes());
    let rec = r.records().next().unwrap().unwrap();
    rec.iter().skip(inputs).map(str::to_string).collect()
}

/// 2 cases (k_p low vs 2) x 2 leader speeds on paper-nominal, 2 s.
const TWO_BY_TWO: &str = r#"
base = "paper-nominal"
t_final_s = 2.0
runs = 2
seed = 11
[[grid]]
name = "variant"
cases = [
  { label = "k_p low", set = { "control.k_p" = 0.05 } },
  { label = "k_p two", set = { "control.k_p" = 2.0, "control.k_theta" = 1.5 } },
]
[[grid]]
path = "leaders[0].speed_mps"
levels = [0.1, 0.3]
"#;

#[test]
fn case_factors_make_labelled_cells_whose_settings_reach_the_runs() {
    let s = spec(TWO_BY_TWO);
    assert_eq!((s.cells(), s.total_runs()), (4, 8));
    let r = campaign::run_campaign(&s, &opts(2)).unwrap();
    let csv = r.csv();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with("run,seed,variant,leaders[0].speed_mps,edges_kept,"),
        "{header}"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 8);
    // Cells interleave, the last factor fastest: (zero, 0.1), (zero, 0.3), (two, 0.1), ...
    let want = ["k_p low,0.1", "k_p low,0.3", "k_p two,0.1", "k_p two,0.3"];
    for (k, row) in rows.iter().enumerate() {
        let inputs: Vec<&str> = row.split(',').skip(2).take(2).collect();
        assert_eq!(inputs.join(","), want[k % 4], "row {k}: {row}");
    }
    // Each case's settings reach the simulated scenario.
    let (zero, _, _) = campaign::replay(&s, 0).unwrap();
    let (two, _, _) = campaign::replay(&s, 3).unwrap();
    assert_eq!(zero.control.k_p, 0.05);
    assert_eq!((two.control.k_p, two.control.k_theta), (2.0, 1.5));
    assert_eq!(two.leaders[0].speed_mps, Some(0.3));
    assert!(
        zero.description.contains("variant = \"k_p low\"")
            && zero.description.contains("leaders[0].speed_mps = 0.1"),
        "{}",
        zero.description
    );
    // With a weak proportional gain the robots track worse, so the runs differ.
    assert_ne!(metric_cells(rows[0], 4), metric_cells(rows[2], 4));

    // A case that sets one field gives exactly the runs of a path factor with that level.
    let by_path = spec(
        r#"
base = "paper-nominal"
t_final_s = 2.0
runs = 2
seed = 11
[[grid]]
path = "control.k_p"
levels = [0.05]
[[grid]]
path = "leaders[0].speed_mps"
levels = [0.1, 0.3]
"#,
    );
    assert_eq!(by_path.cells(), 2);
    let p = campaign::run_campaign(&by_path, &opts(1)).unwrap();
    let prow: Vec<String> = p.csv().lines().skip(1).map(str::to_string).collect();
    // by_path's runs 0, 1 are cells (0.05, 0.1), (0.05, 0.3); in the case campaign those cells are
    // runs 0, 1 too, with the same derived seeds.
    for k in 0..2 {
        assert_eq!(
            without_wall(&metric_cells(&prow[k], 4).join(",")),
            without_wall(&metric_cells(rows[k], 4).join(","))
        );
        assert_eq!(prow[k].split(',').nth(1), rows[k].split(',').nth(1));
    }

    // The summary names the levels by label.
    let v = serde_json::to_value(&r.summary).unwrap();
    let f = &v["by_factor"]["variant"];
    assert_eq!(f[0]["level"], "k_p low");
    assert_eq!(f[1]["level"], "k_p two");
    assert_eq!(f[1]["runs"], 4);
    let cells = v["by_cell"].as_array().unwrap();
    assert_eq!(cells.len(), 4);
    assert_eq!(cells[2]["levels"]["variant"], "k_p two");
    assert_eq!(cells[2]["levels"]["leaders[0].speed_mps"], 0.1);
    assert_eq!(cells[2]["cell"], 2);
    assert_eq!(cells[2]["runs"], 2);
    // The typed columns hold the labels as text.
    let cols = r.columns();
    assert_eq!(cols[2].0, "variant");
    assert!(
        matches!(&cols[2].1, campaign::Column::Str(v) if v[0] == "k_p low" && v[2] == "k_p two")
    );
}

#[test]
fn cases_remove_fields_before_setting_them() {
    let s = spec(
        r#"
base = "paper"
t_final_s = 1.0
[[grid]]
name = "observer"
cases = [
  { label = "none", remove = ["observer"] },
  { label = "paper" },
  { label = "fresh f = 3", remove = ["observer"], set = { "observer.f" = 3.0 } },
  { label = "fixed 2, regularized off", set = { "observer" = { gains = "fixed", f = 2.0 } }, remove = ["adaptive"] },
]
"#,
    );
    assert_eq!(s.cells(), 4);
    let sc = |run| campaign::replay(&s, run).unwrap().0;
    let (none, paper, fresh, fixed) = (sc(0), sc(1), sc(2), sc(3));
    assert!(none.observer.is_none());
    assert!(paper.observer.is_some() && paper.adaptive.is_some());
    let o = fresh.observer.expect("an observer with defaults but f");
    assert_eq!(o.f, Some(3.0));
    assert_eq!(fixed.observer.as_ref().and_then(|o| o.f), Some(2.0));
    assert!(fixed.adaptive.is_none());
    // The observer case changes the run: without an observer the estimate is not the state.
    let r = campaign::run_campaign(&s, &opts(2)).unwrap();
    assert_ne!(
        r.rows[0].metrics.max_estimate_error_m,
        r.rows[1].metrics.max_estimate_error_m
    );
}

#[test]
fn a_case_that_replaces_the_faults_keeps_an_explicit_noise_seed() {
    let s = spec(
        r#"
base = "paper-nominal"
t_final_s = 1.0
seed = 3
[[grid]]
name = "fault"
cases = [
  { label = "noise, reseeded", set = { "faults" = [ { target = "sensor", robots = [3], signal = "noise", std_dev = 0.3, seed = 5 } ] } },
  { label = "noise, seed 5", set = { "faults" = [ { target = "sensor", robots = [3], signal = "noise", std_dev = 0.3 } ], "faults[0].seed" = 5 } },
  { label = "bias 0.1", set = { "faults" = [ { target = "actuator", robots = [2], signal = "constant", value = 0.1 } ] } },
  { label = "fault-free", remove = ["faults"] },
]
"#,
    );
    let sc = |run| campaign::replay(&s, run).unwrap().0;
    let derived = campaign::run_campaign(&s, &opts(1)).unwrap().rows[0].seed;
    assert_eq!(sc(0).faults[0].seed, Some(derived));
    assert_eq!(sc(1).faults[0].seed, Some(5));
    assert_eq!(sc(2).faults[0].value, Some(0.1));
    assert!(sc(3).faults.is_empty());
}

#[test]
fn cell_extremes_summarise_first_losses_and_worst_metrics() {
    // At 100 m/s the leader leaves at once: every run loses an edge.
    let s = spec(
        r#"
base = "paper-nominal"
t_final_s = 3.0
runs = 3
[[grid]]
name = "leader"
cases = [
  { label = "slow" },
  { label = "runaway", set = { "leaders[0].speed_mps" = 100.0 } },
]
[[random]]
path = "robots[3].heading_rad"
uniform = { low = -0.5, high = 0.5 }
"#,
    );
    let r = campaign::run_campaign(&s, &opts(2)).unwrap();
    let v = serde_json::to_value(&r.summary).unwrap();
    for (c, cell) in v["by_cell"].as_array().unwrap().iter().enumerate() {
        let rows: Vec<_> = r.rows.iter().filter(|x| x.run % 2 == c as u64).collect();
        let mut loss: Vec<f64> = rows
            .iter()
            .filter_map(|x| x.metrics.first_loss_t_s)
            .collect();
        loss.sort_by(f64::total_cmp);
        assert_eq!(cell["lost"], loss.len() as u64);
        if loss.is_empty() {
            for k in [
                "first_loss_t_s_median",
                "first_loss_t_s_min",
                "first_loss_t_s_max",
            ] {
                assert_eq!(cell[k], Value::Null, "{k}");
            }
        } else {
            let n = loss.len();
            let median = if n % 2 == 1 {
                loss[n / 2]
            } else {
                0.5 * (loss[n / 2 - 1] + loss[n / 2])
            };
            assert_eq!(cell["first_loss_t_s_median"], median);
            assert_eq!(cell["first_loss_t_s_min"], loss[0]);
            assert_eq!(cell["first_loss_t_s_max"], loss[loss.len() - 1]);
        }
        let side = rows
            .iter()
            .map(|x| x.metrics.min_side_distance_m)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(cell["min_side_distance_m_min"], side);
        let e = rows
            .iter()
            .map(|x| x.metrics.max_e_tilde_m)
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(cell["max_e_tilde_m_max"], e);
        let est = rows
            .iter()
            .map(|x| x.metrics.max_estimate_error_m)
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(cell["max_estimate_error_m_max"], est);
        let lyap = rows
            .iter()
            .map(|x| x.metrics.lyapunov_increase_steps)
            .max()
            .unwrap();
        assert_eq!(cell["lyapunov_increase_steps_max"], lyap);
        // The existing keys stay.
        for k in [
            "levels",
            "runs",
            "preserved",
            "stopped",
            "preserved_rate",
            "preserved_wilson95",
        ] {
            assert!(cell.get(k).is_some(), "{k}");
        }
    }
    let slow = &v["by_cell"][0];
    let runaway = &v["by_cell"][1];
    assert_eq!(
        (slow["lost"].as_u64(), slow["preserved"].as_u64()),
        (Some(0), Some(3))
    );
    assert_eq!(slow["preserved_rate"], 1.0);
    assert_eq!(runaway["lost"], 3);
    assert_eq!(runaway["preserved_rate"], 0.0);
    assert!(runaway["first_loss_t_s_max"].as_f64().unwrap() < 3.0);
    let w = runaway["preserved_wilson95"].as_array().unwrap();
    assert_eq!(w[0], 0.0);
    assert!(w[1].as_f64().unwrap() > 0.0);
}

#[test]
fn labels_that_need_quoting_round_trip_through_the_folder() {
    let dir = scratch("quoting");
    let s = spec(
        r#"
base = "paper-nominal"
t_final_s = 1.0
runs = 2
[[grid]]
name = "fault, family"
cases = [
  { label = "bias \"0.1\", robot 2", set = { "faults" = [ { target = "actuator", robots = [2], signal = "constant", value = 0.1 } ] } },
  { label = "fault-free" },
]
"#,
    );
    let out = dir.join("out");
    campaign::run_in_dir(&s, &opts(2), &out, DirMode::New, &mut |_, _| {}).unwrap();
    let text = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert!(
        text.starts_with("run,seed,\"fault, family\",edges_kept"),
        "{text}"
    );
    assert!(text.contains(",\"bias \"\"0.1\"\", robot 2\","), "{text}");
    let back = campaign::read_outputs(&out).unwrap();
    assert_eq!(back.rows.len(), 4);
    assert_eq!(without_wall(&back.csv()), without_wall(&text));
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        v["by_cell"][0]["levels"]["fault, family"],
        "bias \"0.1\", robot 2"
    );
}

#[test]
fn the_hash_covers_cases_but_not_their_formatting() {
    let a = spec(TWO_BY_TWO);
    // The same values in another layout: array of tables, other key order, a comment.
    let b = spec(
        r#"
# the same campaign
seed = 11
runs = 5
base = "paper-nominal"
t_final_s = 2.0
[[grid]]
name = "variant"
[[grid.cases]]
label = "k_p low"
set."control.k_p" = 0.05
[[grid.cases]]
set = { "control.k_theta" = 1.5, "control.k_p" = 2.0 }
label = "k_p two"
[[grid]]
levels = [0.1, 0.3]
path = "leaders[0].speed_mps"
"#,
    );
    assert_eq!(a.hash_hex().unwrap(), b.hash_hex().unwrap());
    let h = |text: String| spec(&text).hash_hex().unwrap();
    let base = a.hash_hex().unwrap();
    assert_ne!(h(TWO_BY_TWO.replace("1.5", "1.25")), base);
    assert_ne!(h(TWO_BY_TWO.replace("\"k_p two\"", "\"k_p 2\"")), base);
    assert_ne!(
        h(TWO_BY_TWO.replace("name = \"variant\"", "name = \"v\"")),
        base
    );
    assert_ne!(
        h(TWO_BY_TWO.replace(
            "{ label = \"k_p low\", set",
            "{ label = \"k_p low\", remove = [\"adaptive\"], set"
        )),
        base
    );
    // Case order is part of the campaign (it numbers the cells).
    let swapped = TWO_BY_TWO.replace(
        "  { label = \"k_p low\", set = { \"control.k_p\" = 0.05 } },\n  { label = \"k_p two\", set = { \"control.k_p\" = 2.0, \"control.k_theta\" = 1.5 } },",
        "  { label = \"k_p two\", set = { \"control.k_p\" = 2.0, \"control.k_theta\" = 1.5 } },\n  { label = \"k_p low\", set = { \"control.k_p\" = 0.05 } },",
    );
    assert_ne!(swapped, TWO_BY_TWO);
    assert_ne!(h(swapped), base);
    // The canonical JSON holds the cases.
    let j = a.canonical_json().unwrap();
    assert!(
        j.contains("{\"cases\":[{\"label\":\"k_p low\",\"set\":{\"control.k_p\":0.05}},{\"label\":\"k_p two\",\"set\":{\"control.k_p\":2.0,\"control.k_theta\":1.5}}],\"name\":\"variant\"}"),
        "{j}"
    );
    // The spec survives campaign.toml.
    let back: CampaignSpec = toml::from_str(&a.to_toml().unwrap()).unwrap();
    assert_eq!(back, a);
}

#[test]
fn shards_merge_and_resume_with_case_factors() {
    let dir = scratch("shards");
    let s = spec(TWO_BY_TWO);
    let full = campaign::run_campaign(&s, &opts(2)).unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    for (k, d) in [(0, &a), (1, &b)] {
        let o = CampaignOptions {
            shard: Some((k, 2)),
            threads: Some(1),
            ..CampaignOptions::default()
        };
        campaign::run_in_dir(&s, &o, d, DirMode::New, &mut |_, _| {}).unwrap();
    }
    let merged = campaign::merge(&[b.clone(), a.clone()]).unwrap();
    assert_eq!(without_wall(&merged.csv()), without_wall(&full.csv()));
    assert_eq!(
        without_timing(&serde_json::to_value(&merged.summary).unwrap()),
        without_timing(&serde_json::to_value(&full.summary).unwrap())
    );
    // merge_csv (the shards' texts computed elsewhere) agrees.
    let parts: Vec<String> = [&a, &b]
        .iter()
        .map(|d| std::fs::read_to_string(d.join("runs.csv")).unwrap())
        .collect();
    let m2 = campaign::merge_csv(&s, &parts, 0.0).unwrap();
    assert_eq!(without_wall(&m2.csv()), without_wall(&full.csv()));

    // Resume: lose rows, resume, get the uninterrupted table back.
    let c = dir.join("c");
    campaign::run_in_dir(&s, &opts(2), &c, DirMode::New, &mut |_, _| {}).unwrap();
    let text = std::fs::read_to_string(c.join("runs.csv")).unwrap();
    let kept: Vec<&str> = text.lines().take(4).collect();
    std::fs::write(c.join("runs.csv"), kept.join("\n") + "\n").unwrap();
    let r = campaign::resume(&s, &opts(2), &c).unwrap();
    assert_eq!(r.summary.runs_simulated, 5);
    assert_eq!(without_wall(&r.csv()), without_wall(&full.csv()));
    // More runs per cell keeps the existing rows.
    let more = CampaignOptions {
        runs: Some(3),
        ..opts(2)
    };
    let r3 = campaign::resume(&s, &more, &c).unwrap();
    assert_eq!((r3.rows.len(), r3.summary.runs_simulated), (12, 4));
    assert_eq!(
        without_wall(&r3.csv()).lines().take(9).collect::<Vec<_>>(),
        without_wall(&full.csv()).lines().collect::<Vec<_>>()
    );
    // Another case value is another campaign.
    let other = spec(&TWO_BY_TWO.replace("1.5", "1.25"));
    let e = campaign::resume(&other, &opts(2), &c)
        .unwrap_err()
        .to_string();
    assert!(e.contains("different campaign"), "{e}");
    // A row whose label was edited belongs to another campaign.
    let edited = std::fs::read_to_string(c.join("runs.csv"))
        .unwrap()
        .replacen(",k_p two,", ",k_p 2,", 1);
    std::fs::write(c.join("runs.csv"), edited).unwrap();
    let e = campaign::read_outputs(&c).unwrap_err().to_string();
    assert!(
        e.contains("variant = `k_p 2`") && e.contains("gives `k_p two`"),
        "{e}"
    );
}

#[test]
fn cli_shards_and_merge_with_case_factors() {
    let dir = scratch("cli");
    std::fs::write(dir.join("spec.toml"), TWO_BY_TWO).unwrap();
    let run = |args: &[&str]| {
        let (code, out, err) = fov_in(&dir, args);
        assert_eq!(code, 0, "fov {args:?}: {err}");
        out
    };
    let full = json(&run(&[
        "campaign",
        "spec.toml",
        "--out",
        "full",
        "--threads",
        "2",
        "--json",
    ]));
    run(&["campaign", "spec.toml", "--out", "s0", "--shard", "0/2"]);
    run(&["campaign", "spec.toml", "--out", "s1", "--shard", "1/2"]);
    let merged = json(&run(&[
        "campaign-merge",
        "s0",
        "s1",
        "--out",
        "merged",
        "--json",
    ]));
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    assert_eq!(
        without_wall(&read("merged/runs.csv")),
        without_wall(&read("full/runs.csv"))
    );
    assert_eq!(without_timing(&merged), without_timing(&full));
    assert_eq!(full["by_factor"]["variant"][1]["level"], "k_p two");
    // The human summary lists the case factor by name and its levels by label.
    let text = run(&["campaign", "spec.toml", "--out", "h", "--threads", "2"]);
    assert!(
        text.contains("  variant:") && text.contains("k_p low"),
        "{text}"
    );
}

#[test]
fn case_factor_errors_name_the_factor_the_case_and_the_field() {
    let grid = |body: &str| format!("base = \"paper\"\nt_final_s = 1.0\n[[grid]]\n{body}\n");
    let has = |e: &str, parts: &[&str]| {
        assert!(e.starts_with("bad.toml: grid["), "{e}");
        for p in parts {
            assert!(e.contains(p), "`{p}` not in: {e}");
        }
    };
    let e = spec_error(&grid("cases = [ { label = \"a\" } ]"));
    has(&e, &["grid[0].name", "expected a name"]);
    let e = spec_error(&grid("name = \"v\"\ncases = []"));
    has(&e, &["grid[0].cases", "at least one case", "`v`"]);
    let e = spec_error(&grid("name = \"v\""));
    has(&e, &["grid[0].cases", "at least one case"]);
    let e = spec_error(&grid(""));
    has(
        &e,
        &["grid[0]:", "`path` and `levels`", "`name` and `cases`"],
    );
    let e = spec_error(&grid("levels = [1.0]"));
    has(&e, &["grid[0]", "levels without a path"]);
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"a\" }, { label = \"b\" }, { label = \"a\" } ]",
    ));
    has(&e, &["grid[0].cases[2].label", "\"a\"", "grid[0].cases[0]"]);
    let e = spec_error(&grid("name = \"v\"\ncases = [ { label = \"\" } ]"));
    has(&e, &["grid[0].cases[0].label", "non-empty"]);
    let e = spec_error(&grid("name = \"\"\ncases = [ { label = \"a\" } ]"));
    has(&e, &["grid[0].name", "non-empty"]);
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"a\", sett = { \"control.k_p\" = 1.0 } } ]",
    ));
    assert!(e.contains("sett"), "{e}");
    // Paths that do not parse, or name no scenario field.
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"ok\" }, { label = \"b\", set = { \"control..k_p\" = 1.0 } } ]",
    ));
    has(
        &e,
        &[
            "grid[0].cases[1].set.\"control..k_p\"",
            "factor `v`",
            "case \"b\"",
        ],
    );
    let e = spec_error(&grid(
        "name = \"variant\"\ncases = [ { label = \"relative/default\", set = { \"sensing.mode\" = \"relative\" } } ]",
    ));
    has(
        &e,
        &[
            "grid[0].cases[0].set.\"sensing.mode\"",
            "factor `variant`",
            "case \"relative/default\"",
            "unknown field `mode`",
        ],
    );
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"typo\", remove = [\"obsever\"] } ]",
    ));
    has(
        &e,
        &[
            "grid[0].cases[0].remove[0]",
            "case \"typo\"",
            "unknown field `obsever`",
        ],
    );
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"entry\", remove = [\"faults[0]\"] } ]",
    ));
    has(
        &e,
        &[
            "grid[0].cases[0].remove[0]",
            "list entry",
            "set the list `faults`",
        ],
    );
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"far\", set = { \"faults[7].amplitude\" = 1.0 } } ]",
    ));
    has(
        &e,
        &["grid[0].cases[0].set.\"faults[7].amplitude\"", "index 7"],
    );
    // A value the scenario refuses, named with the case.
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"fast\", set = { \"control.k_p\" = \"fast\" } } ]",
    ));
    has(
        &e,
        &[
            "grid[0].cases[0].set.\"control.k_p\"",
            "case \"fast\"",
            "expected a number, found \"fast\"",
        ],
    );
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"neg dt\", set = { \"dt_s\" = -1.0 } } ]",
    ));
    has(
        &e,
        &["grid[0].cases[0].set.\"dt_s\"", "case \"neg dt\"", "dt_s"],
    );
    // Removing a required section: no single step is at fault but the removal itself.
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"no robots\", remove = [\"robots\"] } ]",
    ));
    has(&e, &["grid[0].cases[0].remove[0]", "case \"no robots\""]);
    // A removal that the case's own sets undo.
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"x\", set = { \"observer\" = { f = 1.0 } }, remove = [\"observer.f\"] } ]",
    ));
    has(
        &e,
        &[
            "grid[0].cases[0].remove[0]",
            "no effect",
            "set.\"observer\"",
        ],
    );
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"x\", set = { \"faults[1].amplitude\" = 1.0, \"faults[01].amplitude\" = 2.0 } } ]",
    ));
    has(&e, &["grid[0].cases[0].set.", "same field"]);
    // Non-finite values are refused by name.
    let e = spec_error(&grid(
        "name = \"v\"\ncases = [ { label = \"x\", set = { \"observer.f\" = nan } } ]",
    ));
    has(&e, &["grid[0].cases[0].set.\"observer.f\"", "finite"]);
    // Kinds may not be mixed within one factor.
    let e = spec_error(&grid(
        "path = \"control.k_p\"\nlevels = [1.0]\ncases = [ { label = \"a\" } ]",
    ));
    has(&e, &["grid[0]:", "either"]);
    let e = spec_error(&grid(
        "name = \"v\"\nlevels = [1.0]\ncases = [ { label = \"a\" } ]",
    ));
    has(&e, &["grid[0].levels", "takes no levels"]);
    // Names are columns: they must not collide.
    let two = |a: &str, b: &str| {
        format!("base = \"paper\"\nt_final_s = 1.0\n[[grid]]\n{a}\n[[grid]]\n{b}\n")
    };
    let e = spec_error(&two(
        "path = \"control.k_p\"\nlevels = [1.0]",
        "name = \"control.k_p\"\ncases = [ { label = \"a\" } ]",
    ));
    has(&e, &["grid[1].name", "already a column"]);
    let e = spec_error(&two(
        "name = \"v\"\ncases = [ { label = \"a\" } ]",
        "name = \"v\"\ncases = [ { label = \"b\" } ]",
    ));
    has(&e, &["grid[1].name", "already a column"]);
    let e = spec_error(&grid("name = \"seed\"\ncases = [ { label = \"a\" } ]"));
    has(&e, &["grid[0].name", "already a column"]);
    // A case's paths may not overlap another factor's.
    let e = spec_error(&two(
        "name = \"fault\"\ncases = [ { label = \"free\", remove = [\"faults\"] } ]",
        "path = \"faults[1].amplitude\"\nlevels = [1.0, 2.0]",
    ));
    has(&e, &["grid[1].path", "overlaps grid[0].cases[0].remove[0]"]);
    let e = spec_error(
        "base = \"paper\"\n[[grid]]\nname = \"v\"\ncases = [ { label = \"a\", set = { \"observer\" = { f = 1.0 } } } ]\n[[random]]\npath = \"observer.f\"\nnormal = { mean = 2, std = 1 }\n",
    );
    assert!(
        e.contains("random[0].path") && e.contains("overlaps grid[0].cases[0].set.\"observer\""),
        "{e}"
    );
    // ... but the cases of one factor may touch the same fields.
    spec(&grid(
        "name = \"v\"\ncases = [ { label = \"a\", set = { \"observer.f\" = 1.0 } }, { label = \"b\", remove = [\"observer\"] } ]",
    ));
}

#[test]
fn the_format_reference_example_loads() {
    // The case-factor example in the header of paper-faults.toml, on that campaign's base.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns/paper-faults.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let start = text
        .find("#   [[grid]]\n#   name = \"variant\"")
        .expect("the header shows a case factor");
    let example: String = text[start..]
        .lines()
        .take_while(|l| l.starts_with("#   "))
        .map(|l| l.strip_prefix("#   ").unwrap().to_string() + "\n")
        .collect();
    let s = spec(&format!("base = \"paper\"\nt_final_s = 1.0\n{example}"));
    assert_eq!(s.cells(), 9);
    let labels: Vec<&str> = s.grid[1].cases.iter().map(|c| c.label.as_str()).collect();
    assert_eq!(labels, ["sine 0.2 Hz", "bias 0.1", "fault-free"]);
    let (sc, _, _) = campaign::replay(&s, 0).unwrap();
    assert!(sc.observer.is_none());
    assert_eq!(sc.faults[1].frequency_hz, Some(0.2));
}

/// A base with a `[detector]` gives runs.csv the resilience columns and each cell its detection
/// figures; the table reads back (resume) to the same rows. Bases without one (the shipped
/// campaigns but `resilience`) keep the table they always had (the golden digests).
#[test]
fn detector_campaigns_report_detection_and_resume_identically() {
    let s = spec(
        r#"
base = "paper-detector"
t_final_s = 4.0
runs = 2
[[grid]]
name = "fault"
cases = [
  { label = "none", remove = ["faults"] },
  { label = "ramp", set = { faults = [ { target = "sensor", robots = [3], signal = "ramp", slope_per_s = 0.2 } ] } },
  { label = "camera", set = { faults = [ { target = "camera", edges = [[2, 3]], axes = "y", signal = "constant", value = 0.4, start_s = 1.5 } ] } },
]
[[grid]]
name = "sensing"
cases = [
  { label = "absolute" },
  { label = "relative", set = { "sensing.model" = "relative" } },
]
"#,
    );
    let d = scratch("detector");
    let out = d.join("out");
    let r = campaign::run_in_dir(&s, &opts(2), &out, DirMode::New, &mut |_, _| {}).unwrap();
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(
        &header[header.len() - 11..header.len() - 2],
        &campaign::RESILIENCE_COLUMNS[..]
    );
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for line in csv.lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        let fault = cells[col("fault")];
        let (sensor, camera) = (cells[col("sensor_detected")], cells[col("camera_detected")]);
        match fault {
            "none" => assert!(sensor.is_empty() && camera.is_empty(), "{line}"),
            "ramp" => {
                assert_eq!(sensor, "1.0", "{line}");
                assert_eq!(cells[col("sensor_delay_s")], "1.0", "{line}");
            }
            "camera" => {
                assert_eq!(camera, "1.0", "{line}");
                // Raised at the end of the window [1 s, 2 s) in which it started.
                assert_eq!(cells[col("camera_delay_s")], "0.5", "{line}");
            }
            other => panic!("{other}"),
        }
        assert_eq!(cells[col("false_alarms")], "0", "{line}");
    }
    let v = serde_json::to_value(&r.summary).unwrap();
    let cells = v["by_cell"].as_array().unwrap();
    assert_eq!(cells.len(), 6);
    for c in cells {
        let det = &c["detection"];
        assert!((det["hours"].as_f64().unwrap() - 2.0 * 4.0 / 3600.0).abs() < 1e-12);
        assert_eq!(det["false_alarms_per_hour"], 0.0);
        if c["levels"]["fault"] == "ramp" {
            assert_eq!(det["sensor"]["runs"], 2);
            assert_eq!(det["sensor"]["all_detected"], 2);
            assert_eq!(det["sensor"]["delay_s_max"], 1.0);
        }
    }
    // Resume of a complete folder reads the table back and rewrites it identically.
    let again = campaign::run_in_dir(&s, &opts(1), &out, DirMode::Resume, &mut |_, _| {}).unwrap();
    assert_eq!(again.rows, r.rows);
    let csv2 = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(without_wall(&csv2), without_wall(&csv));
    // Without a detector in the base, no resilience column.
    let plain = spec("base = \"paper-nominal\"\nt_final_s = 1.0\n");
    let r = campaign::run_campaign(&plain, &opts(1)).unwrap();
    assert!(!r.header().iter().any(|h| h == "false_alarms"));
}

/// The shipped `resilience` campaign loads, has its 6 × 14 cells and the resilience columns, and a
/// short version (5 s, one run per cell) runs: the sensor attack is named in 1 s in every cell
/// that has it, and no fault-free run raises an alarm.
#[test]
fn the_shipped_resilience_campaign_runs_short() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns/resilience.toml");
    let mut s = CampaignSpec::load(&path).unwrap();
    assert_eq!(s.cells(), 84);
    assert_eq!(s.runs, 80);
    s.runs = 1;
    s.t_final_s = Some(5.0);
    let r = campaign::run_campaign(&s, &opts(2)).unwrap();
    assert_eq!(
        &r.header()[r.header().len() - 11..r.header().len() - 2],
        &campaign::RESILIENCE_COLUMNS[..]
    );
    let v = serde_json::to_value(&r.summary).unwrap();
    for c in v["by_cell"].as_array().unwrap() {
        let fault = c["levels"]["fault"].as_str().unwrap();
        let det = &c["detection"];
        if fault.starts_with("paper") || fault.starts_with("sensor ramp") {
            assert_eq!(det["sensor"]["all_detected"], 1, "{c}");
            assert_eq!(det["sensor"]["delay_s_max"], 1.0, "{c}");
        }
        if fault == "fault-free" {
            assert_eq!(det["alarms"], 0, "{c}");
        }
    }
}
