//! Golden digests of every number `fov` ships: each built-in's JSON summary, each built-in's
//! trajectory CSV (the MATLAB reproductions among them) and `runs.csv` of every shipped campaign.
//!
//! Timing fields (`wall_s`) are removed before hashing; everything else must stay bit-identical
//! across refactors. A deliberate change of a number is re-pinned with
//! `FOV_BLESS=1 cargo test -p fov-sim --test golden` and explained in CHANGELOG.md (and in
//! docs/reproduction.md when a table there changes).

mod common;

use common::{fov_in, json};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const BUILTINS: [&str; 10] = [
    "paper",
    "paper-relative",
    "paper-detector",
    "paper-nominal",
    "paper-adaptive",
    "paper-seed-observer",
    "adaptive-diamond",
    "matlab-n5",
    "matlab-n4",
    "matlab-n3",
];

const CAMPAIGNS: [&str; 3] = ["leader-speed", "paper-faults", "sensor-noise"];

fn digests_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/digests.txt")
}

fn sha256(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fov-golden-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Summary keys added after the first pin (relative sensing and the detector). The digest
/// `run/NAME/summary` leaves them out, so that it still proves every earlier field unchanged;
/// `run/NAME/summary-full` covers them too.
const ADDED_KEYS: [&str; 7] = [
    "max_formation_error_m",
    "sensing",
    "alarms",
    "detector",
    "kernel",
    "warnings",
    "outputs",
];

/// Summary keys added after the pin of `summary-full` (the step's arithmetic); checked by value.
const LATER_KEYS: [&str; 3] = ["kernel", "warnings", "outputs"];

/// The summary without its timing field (and without `drop`), keys sorted.
fn summary_text(v: &serde_json::Value, drop: &[&str]) -> String {
    let mut v = v.clone();
    let o = v.as_object_mut().unwrap();
    o.remove("wall_s");
    for k in drop {
        o.remove(*k);
    }
    serde_json::to_string(&v).unwrap()
}

/// The columns `runs.csv` gained after the first pin (the invalid runs). The digest
/// `campaign/NAME/runs.csv` leaves them out, so that it still proves every earlier cell
/// unchanged; `campaign/NAME/runs-full.csv` covers them too.
const ADDED_COLUMNS: [&str; 2] = ["invalid", "error"];

/// runs.csv without its timing column and the columns `drop`. No cell of a shipped campaign
/// holds a comma (the golden campaigns have no invalid run, so every `error` cell is empty).
fn runs_without(text: &str, drop: &[&str]) -> String {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let dropped: Vec<usize> = (0..header.len())
        .filter(|&k| header[k] == "wall_s" || drop.contains(&header[k]))
        .collect();
    let mut out = String::new();
    for line in std::iter::once(header.join(",")).chain(lines.map(str::to_string)) {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), header.len(), "{line}");
        let kept: Vec<&str> = cells
            .iter()
            .enumerate()
            .filter(|(k, _)| !dropped.contains(k))
            .map(|(_, c)| *c)
            .collect();
        out.push_str(&kept.join(","));
        out.push('\n');
    }
    out
}

fn compute() -> BTreeMap<String, String> {
    let mut got = BTreeMap::new();
    for name in BUILTINS {
        let dir = scratch(name);
        let (code, out, err) = fov_in(
            &dir,
            &[
                "run",
                name,
                "--no-log",
                "--json",
                "--csv",
                "poses.csv",
                "--csv-observer",
                "observer.csv",
            ],
        );
        // `paper` with the paper's exact law is not shipped; every built-in ends normally.
        assert_eq!(code, 0, "fov run {name}: {err}");
        let summary = json(&out);
        got.insert(
            format!("run/{name}/summary"),
            sha256(summary_text(&summary, &ADDED_KEYS).as_bytes()),
        );
        got.insert(
            format!("run/{name}/summary-full"),
            sha256(summary_text(&summary, &LATER_KEYS).as_bytes()),
        );
        assert_eq!(
            summary["kernel"], "exact",
            "fov run {name}: the default arithmetic"
        );
        assert_eq!(
            summary["outputs"],
            serde_json::json!({"csv": "poses.csv", "csv_observer": "observer.csv"}),
            "fov run {name}: the files written (no log)"
        );
        assert_eq!(
            summary["warnings"],
            serde_json::json!([]),
            "fov run {name}: a built-in has nothing to warn about"
        );
        for csv in ["poses", "observer"] {
            let bytes = std::fs::read(dir.join(format!("{csv}.csv"))).unwrap();
            got.insert(format!("run/{name}/{csv}.csv"), sha256(&bytes));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
    let campaigns = Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns");
    for name in CAMPAIGNS {
        let dir = scratch(name);
        let spec = campaigns.join(format!("{name}.toml"));
        let (code, _, err) = fov_in(
            &dir,
            &[
                "campaign",
                spec.to_str().unwrap(),
                "--threads",
                "2",
                "--out",
                "out",
            ],
        );
        assert_eq!(code, 0, "fov campaign {name}: {err}");
        let text = std::fs::read_to_string(dir.join("out/runs.csv")).unwrap();
        assert!(
            text.lines().skip(1).all(|l| l.ends_with(",0,")),
            "fov campaign {name}: every shipped run is valid"
        );
        got.insert(
            format!("campaign/{name}/runs.csv"),
            sha256(runs_without(&text, &ADDED_COLUMNS).as_bytes()),
        );
        got.insert(
            format!("campaign/{name}/runs-full.csv"),
            sha256(runs_without(&text, &[]).as_bytes()),
        );
        let summary = json(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap());
        assert_eq!(summary["invalid"], 0, "fov campaign {name}");
        let _ = std::fs::remove_dir_all(&dir);
    }
    got
}

#[test]
fn every_shipped_number_matches_its_golden_digest() {
    let got = compute();
    let text: String = got.iter().map(|(k, v)| format!("{k} {v}\n")).collect();
    if std::env::var_os("FOV_BLESS").is_some() {
        std::fs::write(digests_file(), &text).unwrap();
        return;
    }
    let want = std::fs::read_to_string(digests_file()).expect("tests/golden/digests.txt exists");
    let want: BTreeMap<&str, &str> = want.lines().filter_map(|l| l.split_once(' ')).collect();
    let mut bad = Vec::new();
    for (k, v) in &got {
        match want.get(k.as_str()) {
            Some(w) if w == v => {}
            Some(w) => bad.push(format!("{k}: pinned {w}, now {v}")),
            None => bad.push(format!("{k}: not pinned")),
        }
    }
    for k in want.keys() {
        if !got.contains_key(*k) {
            bad.push(format!("{k}: pinned but no longer produced"));
        }
    }
    assert!(bad.is_empty(), "golden digests differ:\n{}", bad.join("\n"));
}
