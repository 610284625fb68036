//! The shipped campaigns by name through the `fov` binary: `fov campaigns`, `fov show-campaign
//! NAME` (printed, saved elsewhere and run), `fov campaign NAME`, and the messages for names
//! that are not shipped.

mod common;

use common::{fov_in, json, refused, scratch_in};
use std::path::Path;

/// The checkout's campaign folder.
fn folder() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns")
}

/// runs.csv without its timing column.
fn rows(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_s").unwrap();
    text.lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(wall);
            cells.join(",") + "\n"
        })
        .collect()
}

fn summary(dir: &Path) -> serde_json::Value {
    json(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
}

#[test]
fn campaigns_lists_every_shipped_file_with_its_description() {
    let dir = scratch_in("shipped", "list");
    let (code, out, err) = fov_in(&dir, &["campaigns"]);
    assert_eq!(code, 0, "{err}");
    let mut listed: Vec<&str> = Vec::new();
    for line in out.lines() {
        let (name, description) = line.split_once(' ').unwrap();
        assert!(!description.trim().is_empty(), "{line}");
        listed.push(name);
    }
    let mut files: Vec<String> = std::fs::read_dir(folder())
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "toml").then(|| p.file_stem().unwrap().to_string_lossy().into())
        })
        .collect();
    files.sort();
    listed.sort();
    assert_eq!(listed, files);
    // The descriptions are the specs'.
    assert!(
        out.lines().any(|l| l.starts_with("leader-speed ")
            && l.ends_with("paper-nominal, 10 s: leader forward speed grid")),
        "{out}"
    );
    let (code, help, _) = fov_in(&dir, &["--help"]);
    assert_eq!(code, 0);
    for sub in ["campaigns", "show-campaign"] {
        assert!(help.contains(sub), "{help}");
    }
}

/// A printed campaign whose base is a file (`scenarios/paper-sensor-noise.toml`) saved in an
/// empty folder elsewhere runs there, gives the rows of the file in the checkout, and is the
/// same campaign (spec hash) as the shipped one run by name.
#[test]
fn a_printed_campaign_saved_elsewhere_runs_and_is_the_shipped_one() {
    let dir = scratch_in("shipped", "round-trip");
    let (code, text, err) = fov_in(&dir, &["show-campaign", "sensor-noise"]);
    assert_eq!(code, 0, "{err}");
    assert!(text.contains("\n[base]\n"), "{text}");
    assert!(!text.contains("\nbase = "), "{text}");
    let copy = dir.join("copy");
    std::fs::create_dir(&copy).unwrap();
    std::fs::write(copy.join("mine.toml"), &text).unwrap();
    let small = ["--runs", "1", "--threads", "2", "--json"];
    let run = |cwd: &Path, spec: &str, out: &str| {
        let mut args = vec!["campaign", spec, "--out", out];
        args.extend(small);
        let (code, stdout, err) = fov_in(cwd, &args);
        assert_eq!(code, 0, "fov campaign {spec}: {err}");
        json(&stdout)
    };
    let saved = run(&copy, "mine.toml", "out");
    let by_name = run(&dir, "sensor-noise", "by-name");
    let file = folder().join("sensor-noise.toml");
    let from_file = run(&dir, file.to_str().unwrap(), "from-file");
    assert_eq!(saved["campaign"], "sensor-noise");
    assert_eq!(saved["runs"], 12, "4 x 3 cells, one run each");
    assert_eq!(saved["spec_hash"], by_name["spec_hash"]);
    assert_ne!(
        saved["spec_hash"], from_file["spec_hash"],
        "the checkout's file records its base as a path"
    );
    let want = rows(&dir.join("from-file"));
    assert_eq!(rows(&copy.join("out")), want);
    assert_eq!(rows(&dir.join("by-name")), want);
    assert_eq!(summary(&copy.join("out"))["spec"]["base"], "[base]");
    // The same campaign: a run by name resumes the saved copy's folder.
    let (code, _, err) = fov_in(
        &dir,
        &[
            "campaign",
            "sensor-noise",
            "--out",
            copy.join("out").to_str().unwrap(),
            "--runs",
            "2",
            "--resume",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(summary(&copy.join("out"))["runs"], 24);
}

/// A campaign whose base is a built-in prints as the file itself, and runs by name.
#[test]
fn campaign_by_name_runs_the_shipped_spec() {
    let dir = scratch_in("shipped", "by-name");
    let (code, text, _) = fov_in(&dir, &["show-campaign", "leader-speed"]);
    assert_eq!(code, 0);
    assert_eq!(
        text,
        std::fs::read_to_string(folder().join("leader-speed.toml")).unwrap()
    );
    let (code, out, err) = fov_in(&dir, &["campaign", "leader-speed", "--runs", "1"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("campaign leader-speed: 4 runs"), "{out}");
    assert!(out.contains("table: campaign-out/runs.csv"), "{out}");
    let s = summary(&dir.join("campaign-out"));
    assert_eq!(s["spec"]["base"], "paper-nominal");
    // leader-speed's known answer: kept at 0.1 m/s, lost at 100 m/s.
    let levels = &s["by_factor"]["leaders[0].speed_mps"];
    assert_eq!(levels[0]["level"], 0.1);
    assert_eq!(levels[0]["preserved"], 1, "{levels}");
    assert_eq!(levels[3]["level"], 100.0);
    assert_eq!(levels[3]["preserved"], 0, "{levels}");
    // A shipped name wins over a file of that name, with a warning.
    std::fs::write(dir.join("leader-speed"), "not a spec").unwrap();
    let (code, _, err) = fov_in(
        &dir,
        &[
            "campaign",
            "leader-speed",
            "--runs",
            "1",
            "--out",
            "again",
            "--json",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("`leader-speed` is a shipped campaign: the file `leader-speed` in this folder is not read"),
        "{err}"
    );
}

#[test]
fn a_name_that_is_neither_shipped_nor_a_file_gets_the_close_names() {
    let dir = scratch_in("shipped", "unknown");
    refused(
        &dir,
        &["campaign", "leader-sped"],
        &[
            "unknown campaign `leader-sped`",
            "`fov campaigns` lists them",
            "did you mean `leader-speed`?",
        ],
    );
    refused(
        &dir,
        &["campaign", "qqqq"],
        &[
            "unknown campaign `qqqq`",
            "one of leader-speed, paper-faults",
        ],
    );
    refused(
        &dir,
        &["show-campaign", "sensor-nois"],
        &[
            "unknown campaign `sensor-nois`",
            "did you mean `sensor-noise`?",
        ],
    );
    // A path keeps the file's own message.
    refused(&dir, &["campaign", "missing.toml"], &["missing.toml"]);
    assert!(!dir.join("campaign-out").exists());
}

/// A `[base]` table's errors name `base` and then the scenario's field, as for a base file; a
/// `base` of another type says what it may be.
#[test]
fn an_inline_base_is_checked_field_by_field() {
    let dir = scratch_in("shipped", "inline");
    let (_, text, _) = fov_in(&dir, &["show-campaign", "sensor-noise"]);
    let bad = text.replacen(
        "\n[base.control]\nk_p = 1.0\n",
        "\n[base.control]\nk_p = -1.0\n",
        1,
    );
    assert_ne!(bad, text);
    std::fs::write(dir.join("bad.toml"), bad).unwrap();
    refused(
        &dir,
        &["campaign", "bad.toml"],
        &[
            "bad.toml: field `base`: in the [base] table: field `control.k_p`: expected",
            "found -1",
        ],
    );
    let typo = text.replacen(
        "\n[base.control]\nk_p = 1.0\n",
        "\n[base.control]\nk_pp = 1.0\n",
        1,
    );
    std::fs::write(dir.join("typo.toml"), typo).unwrap();
    refused(
        &dir,
        &["campaign", "typo.toml"],
        &[
            "field `base`: in the [base] table: field `control.k_pp`",
            "unknown field `k_pp`",
        ],
    );
    std::fs::write(dir.join("number.toml"), "base = 3\n").unwrap();
    refused(
        &dir,
        &["campaign", "number.toml"],
        &[
            "field `base`: expected a built-in scenario name, a path to a scenario .toml or a [base] table, found 3",
        ],
    );
}
