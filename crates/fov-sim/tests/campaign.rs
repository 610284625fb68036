//! Monte-Carlo campaigns: determinism over threads, seeds, shards and resumes; statistics;
//! spec errors; the `fov campaign` and `fov campaign-merge` commands end to end.

mod common;

use common::json;

use fov_sim::campaign::{
    self, CampaignError, CampaignOptions, CampaignResult, CampaignSpec, DirMode, TIMING_FIELDS,
};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> common::Scratch {
    common::scratch_in("campaign", name)
}

/// paper-nominal with two noise faults (so reseeding matters) and an actuator sine.
const NOISY_BASE: &str = r#"
name = "noisy"
dt_s = 0.01
t_final_s = 250.0
edges = [[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]]
[[robots]]
position_m = [-1.55, 0.0]
[[robots]]
position_m = [2.30, 0.0]
[[robots]]
position_m = [6.15, 0.0]
[[robots]]
position_m = [10.0, 0.0]
[[robots]]
position_m = [-5.40, 0.0]
[[robots]]
position_m = [-9.25, 0.0]
[[leaders]]
robot = 4
motion = "unicycle"
speed_mps = 0.1
[[faults]]
target = "sensor"
robots = [3]
signal = "noise"
std_dev = 0.3
period_s = 0.1
seed = 5
[[faults]]
target = "actuator"
robots = [1, 2, 3, 5, 6]
signal = "sine"
amplitude = 1.5
frequency_hz = 1.0
[[faults]]
target = "actuator"
robots = [2, 5]
signal = "noise"
std_dev = 0.5
seed = 6
"#;

/// A campaign over NOISY_BASE: 2 × 2 grid, two random factors, 10 s horizon.
const NOISY_SPEC: &str = r#"
name = "noisy-test"
base = "noisy.toml"
t_final_s = 10.0
runs = 3
seed = 11
[[grid]]
path = "faults[1].frequency_hz"
levels = [1.0, 0.1]
[[grid]]
path = "control.k_p"
levels = [1, 2.0]
[[random]]
path = "faults[1].amplitude"
uniform = { low = 0.5, high = 3.0 }
[[random]]
path = "leaders[0].speed_mps"
normal = { mean = 0.1, std = 0.05 }
"#;

/// Writes NOISY_BASE and `spec` into `dir`; returns the spec's path.
fn write_noisy(dir: &Path, spec: &str) -> PathBuf {
    std::fs::write(dir.join("noisy.toml"), NOISY_BASE).unwrap();
    let p = dir.join("spec.toml");
    std::fs::write(&p, spec).unwrap();
    p
}

fn noisy_spec(dir: &Path) -> CampaignSpec {
    CampaignSpec::load(&write_noisy(dir, NOISY_SPEC)).unwrap()
}

fn opts(threads: usize) -> CampaignOptions {
    CampaignOptions {
        threads: Some(threads),
        ..CampaignOptions::default()
    }
}

/// The CSV without its timing column (`wall_s`; no cell of these tables holds a comma).
fn without_wall(csv: &str) -> String {
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let w = header.iter().position(|h| *h == "wall_s").unwrap();
    let mut out = String::new();
    for line in csv.lines() {
        let mut cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), header.len(), "{line}");
        cells.remove(w);
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// The summary as JSON without its timing fields and table path.
fn without_timing(summary: &Value) -> Value {
    let mut v = summary.clone();
    let m = v.as_object_mut().unwrap();
    for f in TIMING_FIELDS {
        assert!(m.remove(f).is_some(), "summary lacks `{f}`");
    }
    m.remove("table");
    v
}

fn summary_json(r: &CampaignResult) -> Value {
    serde_json::to_value(&r.summary).unwrap()
}

#[test]
fn one_and_two_threads_give_identical_rows() {
    let dir = scratch("threads");
    let spec = noisy_spec(&dir);
    let a = campaign::run_campaign(&spec, &opts(1)).unwrap();
    let b = campaign::run_campaign(&spec, &opts(2)).unwrap();
    assert_eq!(a.rows.len(), 12);
    assert_eq!(a.summary.threads, Some(1));
    assert_eq!(b.summary.threads, Some(2));
    // Every metric bitwise (shortest round-trip text is a bijection on f64 bits).
    assert_eq!(without_wall(&a.csv()), without_wall(&b.csv()));
    for (x, y) in a.rows.iter().zip(&b.rows) {
        assert_eq!(x.seed, y.seed);
        assert_eq!(
            x.draws.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
            y.draws.iter().map(|d| d.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(
            x.metrics.min_side_distance_m.to_bits(),
            y.metrics.min_side_distance_m.to_bits()
        );
        assert_eq!(
            x.metrics.max_estimate_error_m.to_bits(),
            y.metrics.max_estimate_error_m.to_bits()
        );
    }
    assert_eq!(
        without_timing(&summary_json(&a)),
        without_timing(&summary_json(&b))
    );
    // The runs do differ from each other: draws, derived seeds and hence the noise.
    let sides: std::collections::BTreeSet<u64> = a
        .rows
        .iter()
        .map(|r| r.metrics.min_side_distance_m.to_bits())
        .collect();
    assert_eq!(sides.len(), a.rows.len(), "every run should differ");
}

#[test]
fn noise_reseeding_changes_runs_that_share_every_other_input() {
    let dir = scratch("reseed");
    // No random factors and one cell: runs differ only through the noise seeds.
    let text = "base = \"noisy.toml\"\nt_final_s = 5.0\nruns = 3\nseed = 4\n";
    let spec = CampaignSpec::load(&write_noisy(&dir, text)).unwrap();
    let r = campaign::run_campaign(&spec, &opts(2)).unwrap();
    let m: Vec<String> = r.rows.iter().map(|x| x.metrics.cells().join(",")).collect();
    assert_ne!(m[0], m[1]);
    assert_ne!(m[1], m[2]);
    // The replayed scenario carries the derived seeds: seed, seed + 1 for the two noise faults.
    let (sc, _, metrics) = campaign::replay(&r.spec, 1).unwrap();
    assert_eq!(sc.faults[0].seed, Some(r.rows[1].seed));
    assert_eq!(sc.faults[2].seed, Some(r.rows[1].seed + 1));
    assert_eq!(metrics.cells(), r.rows[1].metrics.cells());
    assert!(sc.description.contains("run 1"), "{}", sc.description);
    // Without reseeding every run is the same.
    let text = format!("{text}reseed_noise = false\n");
    let spec = CampaignSpec::load(&write_noisy(&dir, &text)).unwrap();
    let r = campaign::run_campaign(&spec, &opts(2)).unwrap();
    assert_eq!(r.rows[0].metrics.cells(), r.rows[2].metrics.cells());
}

#[test]
fn gauss_markov_faults_are_reseeded_in_the_sequence_of_noise_faults() {
    let dir = scratch("reseed-gm");
    // The second noise fault made Gauss–Markov: it still takes derived seed + 1.
    let base = NOISY_BASE.replace(
        "signal = \"noise\"\nstd_dev = 0.5\n",
        "signal = \"gauss_markov\"\nstd_dev = 0.5\ntau_s = 0.05\n",
    );
    assert_ne!(base, NOISY_BASE);
    std::fs::write(dir.join("noisy.toml"), &base).unwrap();
    let p = dir.join("spec.toml");
    std::fs::write(
        &p,
        "base = \"noisy.toml\"\nt_final_s = 3.0\nruns = 2\nseed = 4\n",
    )
    .unwrap();
    let spec = CampaignSpec::load(&p).unwrap();
    let r = campaign::run_campaign(&spec, &opts(2)).unwrap();
    assert_ne!(r.rows[0].metrics.cells(), r.rows[1].metrics.cells());
    let (sc, _, metrics) = campaign::replay(&r.spec, 1).unwrap();
    assert_eq!(sc.faults[2].signal.name(), "gauss_markov");
    assert_eq!(sc.faults[0].seed, Some(r.rows[1].seed));
    assert_eq!(sc.faults[2].seed, Some(r.rows[1].seed + 1));
    assert_eq!(metrics.cells(), r.rows[1].metrics.cells());
}

#[test]
fn same_seed_same_rows_different_seed_different_draws() {
    let dir = scratch("seeds");
    let spec = noisy_spec(&dir);
    let a = campaign::run_campaign(&spec, &opts(2)).unwrap();
    let b = campaign::run_campaign(&spec, &opts(2)).unwrap();
    assert_eq!(without_wall(&a.csv()), without_wall(&b.csv()));
    let c = campaign::run_campaign(
        &spec,
        &CampaignOptions {
            seed: Some(12),
            threads: Some(2),
            ..CampaignOptions::default()
        },
    )
    .unwrap();
    assert_eq!(c.summary.seed, 12);
    assert_ne!(a.summary.spec_hash, c.summary.spec_hash);
    for (x, y) in a.rows.iter().zip(&c.rows) {
        assert_eq!(x.levels, y.levels, "the grid does not depend on the seed");
        assert_ne!(x.seed, y.seed);
        assert_ne!(x.draws[0], y.draws[0]);
        assert_ne!(x.draws[1], y.draws[1]);
    }
    // Draws stay inside their distributions' support and look like them.
    for r in &a.rows {
        assert!((0.5..=3.0).contains(&r.draws[0]));
        assert!(r.seed <= campaign::MAX_SEED);
    }
}

#[test]
fn cells_interleave_and_extending_runs_keeps_existing_rows() {
    let dir = scratch("cells");
    let spec = noisy_spec(&dir);
    let r = campaign::run_campaign(&spec, &opts(2)).unwrap();
    // Cell = run mod 4, the last grid factor fastest.
    let levels: Vec<Vec<usize>> = r.rows.iter().take(5).map(|x| x.levels.clone()).collect();
    assert_eq!(
        levels,
        vec![vec![0, 0], vec![0, 1], vec![1, 0], vec![1, 1], vec![0, 0]]
    );
    let longer = campaign::run_campaign(
        &spec,
        &CampaignOptions {
            runs: Some(4),
            threads: Some(2),
            ..CampaignOptions::default()
        },
    )
    .unwrap();
    assert_eq!(longer.rows.len(), 16);
    let n = without_wall(&r.csv()).len();
    assert_eq!(without_wall(&longer.csv())[..n], without_wall(&r.csv()));
    assert_eq!(r.summary.spec_hash, longer.summary.spec_hash);
}

#[test]
fn shards_merge_into_the_unsharded_result() {
    let dir = scratch("shards");
    let spec = noisy_spec(&dir);
    let full = campaign::run_campaign(&spec, &opts(2)).unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    for (k, d) in [(0, &a), (1, &b)] {
        let o = CampaignOptions {
            shard: Some((k, 2)),
            threads: Some(1 + k as usize),
            ..CampaignOptions::default()
        };
        let part = campaign::run_in_dir(&spec, &o, d, DirMode::New, &mut |_, _| {}).unwrap();
        assert_eq!(part.rows.len(), 6);
        assert!(part.rows.iter().all(|r| r.run % 2 == k));
        assert_eq!(part.summary.shard, Some([k, 2]));
        assert!(part.summary.complete);
    }
    let merged = campaign::merge(&[b.clone(), a.clone()]).unwrap();
    assert_eq!(without_wall(&merged.csv()), without_wall(&full.csv()));
    assert_eq!(
        without_timing(&summary_json(&merged)),
        without_timing(&summary_json(&full))
    );
    assert_eq!(merged.summary.runs_simulated, 12);
    // Written out, the merged CSV equals the unsharded one too.
    let mut m2 = merged.clone();
    campaign::write_outputs(&dir.join("m"), &mut m2).unwrap();
    let text = std::fs::read_to_string(dir.join("m/runs.csv")).unwrap();
    assert_eq!(without_wall(&text), without_wall(&full.csv()));

    // Overlapping, missing and foreign shards are refused with clear errors.
    let e = campaign::merge(&[a.clone(), a.clone()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("overlap") && e.contains("run 0"), "{e}");
    let e = campaign::merge(std::slice::from_ref(&a))
        .unwrap_err()
        .to_string();
    assert!(e.contains("lack 6") && e.contains("runs 1, 3, 5"), "{e}");
    let other = dir.join("other");
    let o = CampaignOptions {
        shard: Some((1, 2)),
        seed: Some(99),
        ..opts(2)
    };
    campaign::run_in_dir(&spec, &o, &other, DirMode::New, &mut |_, _| {}).unwrap();
    let e = campaign::merge(&[a.clone(), other])
        .unwrap_err()
        .to_string();
    assert!(e.contains("different campaign"), "{e}");
    // An incomplete shard.
    let csv = std::fs::read_to_string(b.join("runs.csv")).unwrap();
    let cut: Vec<&str> = csv.lines().collect();
    std::fs::write(b.join("runs.csv"), cut[..cut.len() - 2].join("\n") + "\n").unwrap();
    let e = campaign::merge(&[a, b]).unwrap_err().to_string();
    assert!(
        e.contains("incomplete (4 of 6 runs)") && e.contains("--resume"),
        "{e}"
    );
}

#[test]
fn resume_after_losing_rows_equals_an_uninterrupted_run() {
    let dir = scratch("resume");
    let spec = noisy_spec(&dir);
    let out = dir.join("out");
    let full = campaign::run_in_dir(&spec, &opts(2), &out, DirMode::New, &mut |_, _| {}).unwrap();
    let csv_full = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let summary_full: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        without_timing(&summary_full),
        without_timing(&summary_json(&full))
    );
    // Interrupt: drop the last 3 rows and one in the middle, leave half a row, lose the summary.
    let lines: Vec<&str> = csv_full.lines().collect();
    let mut kept: Vec<&str> = lines[..lines.len() - 3].to_vec();
    kept.remove(4);
    let mut text = kept.join("\n") + "\n";
    text.push_str(&lines[lines.len() - 1][..10]);
    std::fs::write(out.join("runs.csv"), text).unwrap();
    std::fs::remove_file(out.join("summary.json")).unwrap();
    // Without --resume the folder is refused.
    let e = campaign::run_in_dir(&spec, &opts(2), &out, DirMode::New, &mut |_, _| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("--resume"), "{e}");
    let mut calls = 0;
    let resumed = campaign::run_in_dir(&spec, &opts(1), &out, DirMode::Resume, &mut |_, _| {
        calls += 1
    })
    .unwrap();
    assert!(calls >= 1);
    assert_eq!(resumed.summary.runs_simulated, 4);
    let csv_resumed = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(without_wall(&csv_resumed), without_wall(&csv_full));
    let summary_resumed: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        without_timing(&summary_resumed),
        without_timing(&summary_full)
    );
    // Resuming a complete folder runs nothing; a different campaign is refused.
    let again = campaign::resume(&spec, &opts(2), &out).unwrap();
    assert_eq!(again.summary.runs_simulated, 0);
    let e = campaign::resume(
        &spec,
        &CampaignOptions {
            seed: Some(1),
            ..opts(2)
        },
        &out,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("different campaign") && e.contains("campaign.toml"),
        "{e}"
    );
    let e = campaign::resume(
        &spec,
        &CampaignOptions {
            shard: Some((0, 2)),
            ..opts(2)
        },
        &out,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("shard"), "{e}");
    // A folder can be extended with more runs.
    let more = CampaignOptions {
        runs: Some(4),
        ..opts(2)
    };
    let ext = campaign::resume(&spec, &more, &out).unwrap();
    assert_eq!((ext.rows.len(), ext.summary.runs_simulated), (16, 4));
    // read_outputs recomputes the same summary from the folder.
    let back = campaign::read_outputs(&out).unwrap();
    assert_eq!(back.spec, ext.spec);
    assert_eq!(
        without_timing(&summary_json(&back)),
        without_timing(&summary_json(&ext))
    );
}

#[test]
fn resume_refuses_rows_of_another_campaign() {
    let dir = scratch("foreign");
    let spec = noisy_spec(&dir);
    let out = dir.join("out");
    campaign::run_in_dir(&spec, &opts(2), &out, DirMode::New, &mut |_, _| {}).unwrap();
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    // Change run 2's draw of faults[1].amplitude.
    let mut cells: Vec<String> = lines[3].split(',').map(String::from).collect();
    cells[4] = "1.25".into();
    lines[3] = cells.join(",");
    std::fs::write(out.join("runs.csv"), lines.join("\n") + "\n").unwrap();
    let e = campaign::resume(&spec, &opts(2), &out)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("runs.csv") && e.contains("line 4") && e.contains("faults[1].amplitude"),
        "{e}"
    );
}

#[test]
fn wilson_interval_matches_hand_computation() {
    // 7/10: p = 0.7, z² = 3.8415, centre 0.64449, half-width 0.24771.
    let [lo, hi] = campaign::wilson95(7, 10);
    assert!((lo - 0.3968).abs() < 5e-5, "{lo}");
    assert!((hi - 0.8922).abs() < 5e-5, "{hi}");
    assert_eq!(campaign::wilson95(0, 0), [0.0, 1.0]);
    let [lo, hi] = campaign::wilson95(0, 10);
    assert_eq!(lo, 0.0);
    assert!((hi - 0.2775).abs() < 5e-5, "{hi}");
    let [lo, hi] = campaign::wilson95(10, 10);
    assert!((lo - 0.7225).abs() < 5e-5, "{lo}");
    assert_eq!(hi, 1.0);
}

#[test]
fn a_grid_over_leader_speed_gives_the_expected_rates() {
    let dir = scratch("speed");
    let text = r#"
base = "paper-nominal"
t_final_s = 10.0
runs = 4
seed = 3
[[grid]]
path = "leaders[0].speed_mps"
levels = [0.1, 100]
[[grid]]
path = "control.k_theta"
levels = [1.0, 2.0, 3.0]
"#;
    let spec = CampaignSpec::from_toml_str(text, "speed.toml", &dir).unwrap();
    assert_eq!(spec.name, "speed");
    let r = campaign::run_campaign(&spec, &opts(2)).unwrap();
    let s = &r.summary;
    assert_eq!((s.runs, s.total_runs, s.runs_per_cell), (24, 24, 4));
    assert_eq!(s.preserved, 12);
    assert_eq!(s.preserved_rate, Some(0.5));
    let speed = &s.by_factor[0];
    assert_eq!(speed.path, "leaders[0].speed_mps");
    let rates: Vec<Option<f64>> = speed.levels.iter().map(|l| l.rate.preserved_rate).collect();
    assert_eq!(rates, vec![Some(1.0), Some(0.0)]);
    assert_eq!(speed.levels[1].rate.preserved_wilson95[0], 0.0);
    for f in &s.by_factor {
        assert_eq!(f.levels.iter().map(|l| l.rate.runs).sum::<u64>(), s.runs);
        assert_eq!(
            f.levels.iter().map(|l| l.rate.preserved).sum::<u64>(),
            s.preserved
        );
    }
    assert_eq!(s.by_cell.len(), 6);
    assert_eq!(s.by_cell.iter().map(|c| c.rate.runs).sum::<u64>(), s.runs);
    for c in &s.by_cell {
        let fast = c.levels[0].1 == serde_json::json!(100);
        assert_eq!(c.rate.preserved_rate, Some(if fast { 0.0 } else { 1.0 }));
    }
    // The JSON layout of by_factor: path -> list of level entries.
    let v = summary_json(&r);
    assert_eq!(v["by_factor"]["leaders[0].speed_mps"][1]["level"], 100);
    assert_eq!(v["by_factor"]["leaders[0].speed_mps"][1]["runs"], 12);
    assert_eq!(v["by_factor"]["control.k_theta"][2]["preserved_rate"], 0.5);
    // Losing runs record when.
    assert!(
        r.rows
            .iter()
            .all(|x| x.metrics.edges_kept == x.metrics.first_loss_t_s.is_none())
    );
    // Typed columns for the Python side.
    let cols = r.columns();
    assert_eq!(cols.len(), r.header().len());
    assert!(matches!(&cols[2].1, campaign::Column::F64(v) if v[0] == 0.1 && v[3] == 100.0));
}

fn spec_error(text: &str, dir: &Path) -> String {
    match CampaignSpec::from_toml_str(text, "bad.toml", dir) {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn spec_errors_name_the_file_and_the_field() {
    let dir = scratch("errors");
    let e = spec_error("base = \"paper\"\nrnus = 4\n", &dir);
    assert!(e.starts_with("bad.toml:") && e.contains("rnus"), "{e}");
    let e = spec_error("base = \"nope\"\n", &dir);
    assert!(
        e.contains("field `base`") && e.contains("`fov scenarios` lists them"),
        "{e}"
    );
    let g = |path: &str, levels: &str| {
        spec_error(
            &format!("base = \"paper\"\n[[grid]]\npath = \"{path}\"\nlevels = {levels}\n"),
            &dir,
        )
    };
    let e = g("faults[5].slope_per_s", "[1.0]");
    assert!(
        e.contains("grid[0].levels[0]") && e.contains("index 5"),
        "{e}"
    );
    let e = g("control.kp", "[1.0]");
    assert!(e.contains("unknown field `kp`"), "{e}");
    let e = g("control.k_p", "[1.0, \"fast\"]");
    assert!(
        e.contains("grid[0].levels[1]") && e.contains("expected a number, found \"fast\""),
        "{e}"
    );
    let e = g("adaptive.mode", "[\"paper\", \"bogus\"]");
    assert!(
        e.contains("grid[0].levels[1]") && e.contains("adaptive.mode"),
        "{e}"
    );
    let e = g("faults[0].", "[1.0]");
    assert!(e.contains("grid[0].path"), "{e}");
    let e = g("control.k_p", "[]");
    assert!(e.contains("grid[0].levels"), "{e}");
    let e = spec_error(
        "base = \"paper\"\n[[random]]\npath = \"control.k_p\"\nuniform = { low = 1, high = 2 }\nnormal = { mean = 1, std = 1 }\n",
        &dir,
    );
    assert!(e.contains("random[0]") && e.contains("exactly one"), "{e}");
    let e = spec_error(
        "base = \"paper\"\n[[random]]\npath = \"control.k_p\"\nuniform = { low = 2, high = 1 }\n",
        &dir,
    );
    assert!(e.contains("random[0].uniform"), "{e}");
    let e = spec_error(
        "base = \"paper\"\n[[grid]]\npath = \"observer\"\nlevels = [{ f = 1.0 }]\n[[random]]\npath = \"observer.f\"\nnormal = { mean = 2, std = 1 }\n",
        &dir,
    );
    assert!(e.contains("overlaps"), "{e}");
    let e = spec_error("base = \"paper\"\nruns = 0\n", &dir);
    assert!(e.contains("field `runs`"), "{e}");
    // A file that is not there.
    let e = CampaignSpec::load(&dir.join("missing.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("missing.toml") && e.contains("no such file"),
        "{e}"
    );
    // Shards are validated and named.
    for bad in ["2/2", "1", "a/b", "0/0"] {
        let e = campaign::parse_shard(bad).unwrap_err().to_string();
        assert!(e.starts_with("--shard:") && e.contains(bad), "{e}");
    }
    assert_eq!(campaign::parse_shard("3/4").unwrap(), (3, 4));
    // A random draw invalid for its field makes the run an invalid row, naming the field.
    let spec = CampaignSpec::from_toml_str(
        "base = \"paper-nominal\"\nt_final_s = 1.0\nruns = 8\n[[random]]\npath = \"dt_s\"\nnormal = { mean = 0.01, std = 1.0 }\n",
        "neg.toml",
        &dir,
    )
    .unwrap();
    let r = campaign::run_campaign(&spec, &opts(2)).unwrap();
    for row in &r.rows {
        let draw = row.draws[0];
        match &row.invalid {
            Some(m) => assert!(draw <= 0.0 && m.starts_with("field `dt_s`"), "{m}"),
            None => assert!(draw > 0.0, "{draw}"),
        }
    }
    let invalid = r.rows.iter().filter(|x| !x.is_valid()).count() as u64;
    assert!(invalid > 0 && r.summary.invalid == invalid);
    assert_eq!(
        r.summary.preserved_rate,
        Some(r.summary.preserved as f64 / (8 - invalid) as f64)
    );
}

#[test]
fn paths_reach_nested_fields_and_create_missing_tables() {
    let dir = scratch("paths");
    // observer.f on a scenario without observer turns one on; robots[2].position_m[1] indexes twice.
    let text = r#"
base = "paper-nominal"
t_final_s = 2.0
[[grid]]
path = "observer.f"
levels = [3.0]
[[grid]]
path = "robots[2].position_m[1]"
levels = [0.5]
"#;
    let spec = CampaignSpec::from_toml_str(text, "p.toml", &dir).unwrap();
    let (sc, _, _) = campaign::replay(&spec, 0).unwrap();
    assert_eq!(sc.observer.as_ref().and_then(|o| o.f), Some(3.0));
    assert_eq!(sc.robots[2].position_m, [6.15, 0.5]);
    assert_eq!(sc.t_final_s, 2.0);
    let e = campaign::replay(&spec, 1).unwrap_err().to_string();
    assert!(e.contains("--log-runs") && e.contains("below 1"), "{e}");
}

#[test]
fn the_example_campaigns_load_and_run() {
    let folder = Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns");
    let mut n = 0;
    for entry in std::fs::read_dir(&folder).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            let mut spec = CampaignSpec::load(&p).unwrap_or_else(|e| panic!("{e}"));
            spec.t_final_s = Some(0.5);
            let r = campaign::run_campaign(
                &spec,
                &CampaignOptions {
                    runs: Some(1),
                    ..opts(2)
                },
            )
            .unwrap();
            assert_eq!(r.rows.len() as u64, spec.cells());
            n += 1;
        }
    }
    assert!(n >= 1);
    let spec = CampaignSpec::load(&folder.join("paper-faults.toml")).unwrap();
    assert_eq!(spec.name, "paper-faults");
    assert_eq!(spec.base, "paper");
}

// ---------------------------------------------------------------------------------------------
// The command

fn fov(cwd: &Path, args: &[&str]) -> (i32, String, String) {
    common::fov_in(cwd, args)
}

#[test]
fn cli_campaign_shards_merge_and_logs() {
    let dir = scratch("cli");
    write_noisy(&dir, NOISY_SPEC);
    let (code, out, err) = fov(
        &dir,
        &[
            "campaign",
            "spec.toml",
            "--threads",
            "2",
            "--json",
            "--log-runs",
            "1,2",
            "--out",
            "full",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        err.lines().all(|l| l.starts_with("fov campaign: ")),
        "stderr is not a terminal: only plain progress lines expected, got {err}"
    );
    let v = json(&out);
    assert_eq!(v["runs"], 12);
    assert_eq!(v["table"], "full/runs.csv");
    let rate = v["preserved_rate"].as_f64().unwrap();
    let w = v["preserved_wilson95"].as_array().unwrap();
    assert!(w[0].as_f64().unwrap() <= rate && rate <= w[1].as_f64().unwrap());
    assert_eq!(v["by_factor"]["control.k_p"].as_array().unwrap().len(), 2);
    assert!(v["wall_s"].as_f64().unwrap() > 0.0 && v["runs_per_s"].as_f64().unwrap() > 0.0);
    assert!(dir.join("full/run-1.mcap").is_file() && dir.join("full/run-2.mcap").is_file());
    let full_csv = std::fs::read_to_string(dir.join("full/runs.csv")).unwrap();
    assert!(full_csv.starts_with(
        "run,seed,faults[1].frequency_hz,control.k_p,faults[1].amplitude,leaders[0].speed_mps,edges_kept,first_loss_t_s,min_side_distance_m,max_e_tilde_m,max_estimate_error_m,lyapunov_increase_steps,cost_F_final,stopped,wall_s,invalid,error\n"
    ));
    for k in 0..2 {
        let shard = format!("{k}/2");
        let o = format!("s{k}");
        let (code, out, err) = fov(
            &dir,
            &["campaign", "spec.toml", "--shard", &shard, "--out", &o],
        );
        assert_eq!(code, 0, "{err}");
        assert!(out.contains(&format!("shard {shard}")), "{out}");
    }
    let (code, out, err) = fov(
        &dir,
        &["campaign-merge", "s0", "s1", "--out", "merged", "--json"],
    );
    assert_eq!(code, 0, "{err}");
    let m = json(&out);
    assert_eq!(without_timing(&m), without_timing(&v));
    let merged_csv = std::fs::read_to_string(dir.join("merged/runs.csv")).unwrap();
    assert_eq!(without_wall(&merged_csv), without_wall(&full_csv));
    // Human output.
    let (code, out, err) = fov(
        &dir,
        &["campaign", "spec.toml", "--out", "human", "--runs", "1"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("campaign noisy-test: 4 runs (1 per cell, 4 cells)"),
        "{out}"
    );
    assert!(
        out.contains("control.k_p:") && out.contains("Wilson"),
        "{out}"
    );
    // Refusals: reusing a folder, overlapping shards, a merge into a shard.
    let (code, _, err) = fov(&dir, &["campaign", "spec.toml", "--out", "full"]);
    assert_ne!(code, 0);
    assert!(err.contains("full/") && err.contains("--resume"), "{err}");
    let (code, out, err) = fov(
        &dir,
        &[
            "campaign",
            "spec.toml",
            "--out",
            "full",
            "--resume",
            "--json",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(json(&out)["runs_simulated"], 0);
    let (code, _, err) = fov(&dir, &["campaign-merge", "s0", "s0", "--out", "m2"]);
    assert_ne!(code, 0);
    assert!(err.contains("overlap"), "{err}");
    let (code, _, err) = fov(&dir, &["campaign-merge", "s0", "s1", "--out", "s1"]);
    assert_ne!(code, 0);
    assert!(err.contains("--out"), "{err}");
    let (code, _, err) = fov(&dir, &["campaign-merge", "s0", "nothere", "--out", "m3"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("nothere") && err.contains("campaign.toml"),
        "{err}"
    );
}

#[test]
fn cli_reports_bad_input_without_panicking() {
    let dir = scratch("cli-errors");
    std::fs::write(dir.join("bad.toml"), "base = \"paper\"\nrnus = 4\n").unwrap();
    std::fs::write(
        dir.join("ok.toml"),
        "base = \"paper-nominal\"\nt_final_s = 1.0\nruns = 2\n",
    )
    .unwrap();
    let check = |args: &[&str], want: &[&str]| {
        let (code, out, err) = fov(&dir, args);
        assert_ne!(code, 0, "{args:?} succeeded: {out}");
        assert!(!err.contains("panicked"), "{err}");
        for w in want {
            assert!(err.contains(w), "{args:?}: `{w}` not in {err}");
        }
    };
    check(
        &["campaign", "bad.toml"],
        &["bad.toml", "unknown field `rnus`"],
    );
    check(
        &["campaign", "missing.toml"],
        &["missing.toml", "no such file"],
    );
    check(
        &["campaign", "ok.toml", "--shard", "2/2"],
        &["--shard", "2/2"],
    );
    check(&["campaign", "ok.toml", "--shard", "x"], &["--shard"]);
    check(&["campaign", "ok.toml", "--threads", "0"], &["--threads"]);
    check(&["campaign", "ok.toml", "--runs", "0"], &["--runs"]);
    check(
        &["campaign", "ok.toml", "--log-runs", "7"],
        &["--log-runs", "7"],
    );
    check(
        &["campaign", "ok.toml", "--seed", "9223372036854775808"],
        &["--seed"],
    );
    std::fs::write(dir.join("file"), "").unwrap();
    check(
        &["campaign", "ok.toml", "--out", "file/sub"],
        &["file/sub", "cannot create"],
    );
    // Nothing was left behind by the failures, and a good run still works.
    let (code, _, err) = fov(&dir, &["campaign", "ok.toml", "--out", "good"]);
    assert_eq!(code, 0, "{err}");
}

// ---------------------------------------------------------------------------------------------
// Outcomes, bounds, progress and interruption

/// Two cells: k_p = 1 keeps every edge, k_p = 1e300 blows the state up at once (the run stops
/// on a non-finite state).
const STOPPING_SPEC: &str = r#"
name = "stopping"
base = "paper-nominal"
t_final_s = 2.0
runs = 2
[[grid]]
path = "control.k_p"
levels = [1.0, 1e300]
"#;

#[test]
fn a_stopped_run_is_a_separate_outcome_never_preserved() {
    let dir = scratch("stopped");
    std::fs::write(dir.join("stop.toml"), STOPPING_SPEC).unwrap();
    let (code, out, err) = fov(&dir, &["campaign", "stop.toml", "--out", "o"]);
    assert_eq!(code, 0, "{err}");
    // runs.csv: the k_p = 1e300 runs (1 and 3) are stopped and not kept.
    let csv = std::fs::read_to_string(dir.join("o/runs.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (kept, stopped) = (col("edges_kept"), col("stopped"));
    for line in csv.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let blown = c[2] == "1e300";
        assert_eq!(c[stopped], if blown { "1" } else { "0" }, "{line}");
        assert_eq!(c[kept], if blown { "0" } else { "1" }, "{line}");
    }
    // summary.json counts them in `stopped`, never in `preserved`, overall and per level.
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("o/summary.json")).unwrap())
            .unwrap();
    assert_eq!(
        (
            v["runs"].as_u64(),
            v["preserved"].as_u64(),
            v["stopped"].as_u64()
        ),
        (Some(4), Some(2), Some(2))
    );
    assert_eq!(v["preserved_rate"], 0.5);
    let levels = &v["by_factor"]["control.k_p"];
    assert_eq!(levels[0]["stopped"], 0);
    assert_eq!(levels[0]["preserved"], 2);
    assert_eq!(levels[1]["stopped"], 2);
    assert_eq!(levels[1]["preserved"], 0);
    assert_eq!(v["by_cell"][1]["stopped"], 2);
    // The human summary agrees with itself.
    assert!(
        out.contains("every edge kept to the end in 2 of 4 runs"),
        "{out}"
    );
    assert!(out.contains("2 of 4 runs stopped early"), "{out}");
    assert!(!out.contains("4 of 4"), "{out}");
    assert!(out.contains("(2 stopped)"), "{out}");
}

#[test]
fn levels_without_runs_print_a_dash_and_have_a_null_rate() {
    let dir = scratch("empty-levels");
    // 2 x 2 cells; shard 0/2 holds runs 0 and 2 (cells 0 and 2), so the second factor's
    // level 0.2 has no run.
    std::fs::write(
        dir.join("e.toml"),
        "base = \"paper-nominal\"\nt_final_s = 0.5\n[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0]\n[[grid]]\npath = \"leaders[0].speed_mps\"\nlevels = [0.1, 0.2]\n",
    )
    .unwrap();
    let (code, out, err) = fov(
        &dir,
        &["campaign", "e.toml", "--shard", "0/2", "--out", "h"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(!out.contains("NaN"), "{out}");
    let line = out
        .lines()
        .find(|l| l.trim_start().starts_with("0.2 "))
        .unwrap_or_else(|| panic!("{out}"));
    assert!(line.contains(" 0 runs  kept —"), "{line}");
    let (code, out, err) = fov(
        &dir,
        &[
            "campaign", "e.toml", "--shard", "0/2", "--out", "j", "--json",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    let l = &v["by_factor"]["leaders[0].speed_mps"][1];
    assert_eq!(l["runs"], 0);
    assert_eq!(l["preserved_rate"], Value::Null);
    assert_eq!(
        v["by_factor"]["leaders[0].speed_mps"][0]["preserved_rate"],
        1.0
    );
}

#[test]
fn huge_campaigns_and_thread_counts_are_refused_before_anything_runs() {
    let dir = scratch("bounds");
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns/leader-speed.toml");
    let spec = spec.to_str().unwrap();
    let t0 = std::time::Instant::now();
    let (code, _, err) = fov(
        &dir,
        &["campaign", spec, "--runs", "1000000000", "--out", "x"],
    );
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("--runs")
            && err.contains("at most 10000000")
            && err.contains("found 4000000000"),
        "{err}"
    );
    assert!(!dir.join("x").exists(), "nothing may be written");
    // The spec field is named when the spec asks for too much.
    std::fs::write(
        dir.join("big.toml"),
        "base = \"paper-nominal\"\nruns = 20000000\n",
    )
    .unwrap();
    let (code, _, err) = fov(&dir, &["campaign", "big.toml", "--out", "y"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("big.toml") && err.contains("field `runs`"),
        "{err}"
    );
    // An API caller gets the same refusal.
    let e = campaign::run_campaign(
        &CampaignSpec::load(Path::new(spec)).unwrap(),
        &CampaignOptions {
            runs: Some(1_000_000_000),
            ..CampaignOptions::default()
        },
    )
    .unwrap_err();
    assert!(
        matches!(&e, CampaignError::Option { flag, .. } if flag == "--runs"),
        "{e}"
    );
    let (code, _, err) = fov(
        &dir,
        &["campaign", spec, "--threads", "100000", "--out", "z"],
    );
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("--threads") && err.contains("found 100000"),
        "{err}"
    );
    assert!(!dir.join("z").exists() && !dir.join("y").exists());
    assert!(
        t0.elapsed().as_secs() < 20,
        "the refusals took {:?}",
        t0.elapsed()
    );
}

#[test]
fn plain_progress_lines_go_to_stderr_and_json_stays_one_object() {
    let dir = scratch("progress");
    write_noisy(&dir, NOISY_SPEC);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(&*dir)
        .args([
            "campaign",
            "spec.toml",
            "--json",
            "--threads",
            "1",
            "--out",
            "p",
        ])
        .env("FOV_PROGRESS_EVERY_S", "0")
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    );
    assert!(out.status.success(), "{stderr}");
    assert_eq!(json(&stdout)["runs"], 12);
    let lines: Vec<&str> = stderr.lines().collect();
    assert!(!lines.is_empty(), "no progress line");
    for l in &lines {
        assert!(
            l.starts_with("fov campaign: ") && l.contains(" runs (") && l.contains("runs/s"),
            "{l}"
        );
    }
    assert!(lines[0].contains("ETA"), "{}", lines[0]);
    assert!(
        lines.last().unwrap().contains("12/12 runs (100.0%)"),
        "{stderr}"
    );
}

#[test]
fn an_interrupted_campaign_resumes_to_the_same_runs_csv() {
    use fov_sim::interrupt::{Interrupt, SIGINT};
    let dir = scratch("interrupt");
    let spec = noisy_spec(&dir);
    let full_dir = dir.join("full");
    campaign::run_in_dir(&spec, &opts(2), &full_dir, DirMode::New, &mut |_, _| {}).unwrap();
    let full = std::fs::read_to_string(full_dir.join("runs.csv")).unwrap();
    // One worker; the interrupt is raised as soon as the first row is reported, so the run in
    // flight is stopped mid-way and the others never start.
    let out = dir.join("out");
    let interrupt = Interrupt::new();
    let o = CampaignOptions {
        interrupt: Some(interrupt.clone()),
        ..opts(1)
    };
    let e = campaign::run_in_dir(&spec, &o, &out, DirMode::New, &mut |done, _| {
        if done >= 1 {
            interrupt.request(SIGINT);
        }
    })
    .unwrap_err();
    assert_eq!(e.exit_status(), Some(130), "{e}");
    let CampaignError::Interrupted {
        result, expected, ..
    } = &e
    else {
        panic!("{e}")
    };
    let n = result.rows.len();
    assert!((1..12).contains(&n) && *expected == 12, "{n} rows");
    let msg = e.to_string();
    assert!(
        msg.contains("SIGINT") && msg.contains("--resume") && msg.contains("runs.csv"),
        "{msg}"
    );
    // Every finished row is on disk, sorted, with a summary marked incomplete.
    let part = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(part.lines().count(), n + 1);
    let full_lines: Vec<String> = without_wall(&full).lines().map(String::from).collect();
    let part_lines: Vec<String> = without_wall(&part).lines().map(String::from).collect();
    assert_eq!(part_lines[0], full_lines[0]);
    // Sorted, and each row equal to the uninterrupted run's row of the same run.
    for w in part_lines[1..].windows(2) {
        let run = |l: &str| l.split(',').next().unwrap().parse::<u64>().unwrap();
        assert!(run(&w[0]) < run(&w[1]));
    }
    for l in &part_lines[1..] {
        assert!(full_lines.contains(l), "{l}");
    }
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        (v["complete"].as_bool(), v["interrupted"].as_bool()),
        (Some(false), Some(true))
    );
    assert_eq!(v["runs"], n as u64);
    // Resuming runs the rest and gives the uninterrupted table.
    let resumed = campaign::resume(&spec, &opts(2), &out).unwrap();
    assert_eq!(resumed.summary.runs_simulated, 12 - n as u64);
    assert!(resumed.summary.complete && !resumed.summary.interrupted);
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(without_wall(&csv), without_wall(&full));
}

#[test]
fn sigint_stops_the_command_with_status_130_and_a_resumable_folder() {
    let dir = scratch("sigint");
    // Long runs (250 s horizon) on one thread: the signal comes while the second run goes.
    std::fs::write(
        dir.join("long.toml"),
        "base = \"paper-nominal\"\nruns = 40\n[[random]]\npath = \"leaders[0].speed_mps\"\nuniform = { low = 0.05, high = 0.1 }\n",
    )
    .unwrap();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(&*dir)
        .args(["campaign", "long.toml", "--threads", "1", "--out", "o"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let csv = dir.join("o/runs.csv");
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < 2 {
        assert!(t0.elapsed().as_secs() < 120, "no row after 2 minutes");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    );
    assert_eq!(out.status.code(), Some(130), "{stdout}{stderr}");
    assert!(
        stderr.contains("interrupted by SIGINT") && stderr.contains("--resume"),
        "{stderr}"
    );
    assert!(stdout.contains("interrupted"), "{stdout}");
    let back = campaign::read_outputs(&dir.join("o")).unwrap();
    assert!(!back.summary.complete && back.summary.interrupted);
    assert!(
        !back.rows.is_empty() && back.rows.len() < 40,
        "{}",
        back.rows.len()
    );
    // The rows kept are exactly runs 0..k (one worker takes them in order).
    assert!(back.rows.iter().enumerate().all(|(k, r)| r.run == k as u64));
}

// ---------------------------------------------------------------------------------------------
// What runs share

/// Two H∞ designs (γ = 2, the default, and γ = 3), fixed gains and relative sensing, all with
/// the detector of `paper-detector`.
const SHARED_BUILD_SPEC: &str = r#"
name = "shared-build"
base = "paper-detector"
t_final_s = 4.0
runs = 2
seed = 11

[[grid]]
name = "observer"
cases = [
  { label = "hinf", set = { observer = { gains = "hinf" } } },
  { label = "hinf gamma 3", set = { observer = { gains = "hinf", design_gamma = 3.0 } } },
  { label = "fixed", set = { observer = { gains = "fixed", f = 2.0 } } },
  { label = "relative hinf", set = { "sensing.model" = "relative", observer = { gains = "hinf" } } },
]
"#;

/// A campaign's runs share the observer designs and the detector's χ² thresholds through the
/// process's caches (two workers fill them at once). Each row is the row of its run replayed
/// alone, and the run's whole summary is that of a fresh `fov run` process of the run's
/// scenario, where nothing is cached (alarm thresholds included); the two designs keep their
/// own gains.
#[test]
fn runs_that_share_designs_and_thresholds_match_runs_built_one_by_one() {
    let dir = scratch("shared-build");
    let spec = CampaignSpec::from_toml_str(SHARED_BUILD_SPEC, "shared.toml", &dir).unwrap();
    let result = campaign::run_campaign(&spec, &opts(2)).unwrap();
    assert_eq!(result.rows.len(), 8);
    let without_wall = |t: &str| t[..t.rfind(",\"wall_s\":").expect("wall_s")].to_string();
    let mut alarms = 0;
    for row in &result.rows {
        let (scenario, rr, m) = campaign::replay(&spec, row.run).unwrap();
        assert_eq!(m.cells(), row.metrics.cells(), "run {}", row.run);
        alarms += rr.summary.alarms.len();
        let file = dir.join(format!("run-{}.toml", row.run));
        std::fs::write(&file, scenario.to_toml()).unwrap();
        let name = file.file_name().unwrap().to_str().unwrap();
        let (code, out, err) = fov(&dir, &["run", name, "--no-log", "--json", "--quiet"]);
        assert_eq!(code, 0, "{err}");
        let here = serde_json::to_string(&rr.summary).unwrap();
        assert_eq!(
            without_wall(out.trim()),
            without_wall(&here),
            "run {}",
            row.run
        );
    }
    assert!(alarms > 0, "the faults of paper-detector raise alarms");
    // Runs 0 and 1 are in the cells of γ = 2 and γ = 3: each build has its own design's gains.
    let gains = |run: u64| {
        let (scenario, _, _) = campaign::replay(&spec, run).unwrap();
        scenario.build().unwrap().observer.unwrap()
    };
    let (g2, g3) = (gains(0), gains(1));
    for (g, gamma) in [(&g2, 2.0), (&g3, 3.0)] {
        let direct =
            fov_core::hinf::design_observer(&nalgebra::Matrix2::identity(), gamma, 0.1).unwrap();
        let design = g.design.as_ref().unwrap();
        assert!((design.f1 - direct.f1).amax() < 1e-6, "γ = {gamma}");
        assert!((design.f2 - direct.f2).amax() < 1e-6, "γ = {gamma}");
    }
    assert!((g2.f1 - g3.f1).amax() > 1e-3 || (g2.f2 - g3.f2).amax() > 1e-3);
}
