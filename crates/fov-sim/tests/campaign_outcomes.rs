//! What a campaign keeps and says, through `fov campaign`: runs whose scenario is invalid are
//! rows (`invalid`, `error`) counted in no rate; each cell lists the warnings its runs give and
//! each distinct warning is printed once; the horizon is set in one place; the machine's memory
//! bounds the worker threads; the spec is never among the files the campaign replaces.

mod common;

use common::{builtin_with, fov_in, json, refused, scratch_in, sh};
use fov_sim::campaign::CampaignSpec;
use serde_json::Value;
use std::os::unix::fs::PermissionsExt;
use std::path::Path;

/// The spec of the invalid-draw campaign: `control.k_p` must be > 0, and a normal of mean 1 and
/// std 1 draws a non-positive value with probability Φ(−1) ≈ 0.16.
const DRAWS: &str = "base = \"paper\"\nt_final_s = 0.5\nruns = 6\nseed = 1\n[[random]]\npath = \"control.k_p\"\nnormal = [1.0, 1.0]\n";

/// The records of a `runs.csv` (header first).
fn records(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(text.as_bytes())
        .records()
        .map(|r| r.unwrap().iter().map(str::to_string).collect())
        .collect()
}

/// The records of a runs.csv without its `wall_s` column (the one that differs between runs).
fn records_without_wall(path: &Path) -> Vec<Vec<String>> {
    let recs = records(path);
    let w = col(&recs[0], "wall_s");
    recs.into_iter()
        .map(|mut r| {
            r.remove(w);
            r
        })
        .collect()
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap()
}

#[test]
fn invalid_draws_become_rows_counted_in_no_rate() {
    let d = scratch_in("outcomes", "draws");
    std::fs::write(d.join("c.toml"), DRAWS.replace("runs = 6", "runs = 40")).unwrap();
    let (code, out, err) = fov_in(&d, &["campaign", "c.toml", "--out", "out", "--json"]);
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    let recs = records(&d.join("out/runs.csv"));
    let (h, rows) = (&recs[0], &recs[1..]);
    assert_eq!(rows.len(), 40);
    // The two new columns close the header; every earlier column keeps its place.
    assert_eq!(&h[h.len() - 3..], ["wall_s", "invalid", "error"]);
    let (kp, inv, msg) = (col(h, "control.k_p"), col(h, "invalid"), col(h, "error"));
    let (kept, stopped) = (col(h, "edges_kept"), col(h, "stopped"));
    let mut invalid = Vec::new();
    for r in rows {
        let k_p: f64 = r[kp].parse().unwrap();
        // Invalid exactly when the draw is outside the field's range.
        assert_eq!(r[inv] == "1", k_p <= 0.0, "{r:?}");
        if r[inv] == "1" {
            assert!(
                r[msg].starts_with("field `control.k_p`: expected a finite number > 0, found -"),
                "{r:?}"
            );
            assert!(r[kept..=stopped].iter().all(String::is_empty), "{r:?}");
            invalid.push(r[0].clone());
        } else {
            assert_eq!((r[inv].as_str(), r[msg].as_str()), ("0", ""), "{r:?}");
            assert!(r[kept] == "0" || r[kept] == "1", "{r:?}");
        }
    }
    assert!(
        (2..=15).contains(&invalid.len()),
        "about 16 % of 40: {invalid:?}"
    );
    let n_inv = invalid.len() as u64;
    let kept_runs = rows.iter().filter(|r| r[kept] == "1").count() as u64;
    assert_eq!(s["runs"], 40);
    assert_eq!(s["invalid"], n_inv);
    assert_eq!(s["preserved"], kept_runs);
    // The denominators are the valid runs.
    let rate = kept_runs as f64 / (40 - n_inv) as f64;
    assert_eq!(s["preserved_rate"].as_f64(), Some(rate));
    assert_eq!(s["by_cell"][0]["invalid"], n_inv);
    assert_eq!(s["by_cell"][0]["preserved_rate"].as_f64(), Some(rate));
    assert!(s["complete"].as_bool().unwrap());
    // One line on stderr: the count and the first invalid run's message.
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("invalid")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains(&format!("{n_inv} of 40 runs invalid"))
            && lines[0].contains(&format!(
                "the first, run {}: field `control.k_p`",
                invalid[0]
            )),
        "{err}"
    );
    // Shards merge into the same rows; a resume keeps them.
    for i in 0..2 {
        let shard = format!("{i}/2");
        let out = format!("s{i}");
        let (code, _, err) = fov_in(
            &d,
            &["campaign", "c.toml", "--shard", &shard, "--out", &out],
        );
        assert_eq!(code, 0, "{err}");
    }
    let (code, out, err) = fov_in(&d, &["campaign-merge", "s0", "s1", "--out", "m", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json(&out)["invalid"], n_inv);
    let without_wall = |p: &str| records_without_wall(&d.join(p));
    assert_eq!(without_wall("m/runs.csv"), without_wall("out/runs.csv"));
    let (code, out, err) = fov_in(
        &d,
        &[
            "campaign", "c.toml", "--out", "out", "--resume", "--runs", "44", "--json",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let s2 = json(&out);
    assert_eq!(s2["runs_simulated"], 4);
    assert!(s2["invalid"].as_u64().unwrap() >= n_inv);
    assert_eq!(
        without_wall("out/runs.csv")[..41],
        without_wall("m/runs.csv")[..]
    );
}

#[test]
fn a_campaign_with_invalid_runs_exits_as_a_successful_one() {
    let d = scratch_in("outcomes", "exit");
    std::fs::write(d.join("c.toml"), DRAWS).unwrap();
    let (code, out, err) = fov_in(
        &d,
        &["campaign", "c.toml", "--out", "out", "--log-runs", "0"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("6 runs"), "{out}");
    let s = json(&std::fs::read_to_string(d.join("out/summary.json")).unwrap());
    let recs = records(&d.join("out/runs.csv"));
    let inv = col(&recs[0], "invalid");
    let n = recs[1..].iter().filter(|r| r[inv] == "1").count();
    assert_eq!(s["invalid"], n as u64);
    assert_eq!(recs.len(), 7);
}

#[test]
fn a_table_without_the_outcome_columns_resumes_as_all_valid() {
    let d = scratch_in("outcomes", "legacy");
    std::fs::write(
        d.join("c.toml"),
        "base = \"paper-nominal\"\nt_final_s = 0.5\nruns = 3\n[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0]\n",
    )
    .unwrap();
    let (code, _, err) = fov_in(&d, &["campaign", "c.toml", "--out", "out"]);
    assert_eq!(code, 0, "{err}");
    let full = std::fs::read_to_string(d.join("out/runs.csv")).unwrap();
    // The table as earlier versions wrote it: no `invalid`, `error`; four runs of six.
    let old: String = full
        .lines()
        .take(5)
        .map(|l| {
            let l = l
                .strip_suffix(",invalid,error")
                .or_else(|| l.strip_suffix(",0,"))
                .unwrap();
            format!("{l}\n")
        })
        .collect();
    std::fs::write(d.join("out/runs.csv"), old).unwrap();
    let (code, out, err) = fov_in(
        &d,
        &["campaign", "c.toml", "--out", "out", "--resume", "--json"],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(json(&out)["runs_simulated"], 2);
    let strip = |t: &str| -> Vec<String> {
        t.lines()
            .map(|l| l.split(',').collect::<Vec<_>>())
            .map(|c| {
                let w = c.len() - 3;
                [&c[..w], &c[w + 1..]].concat().join(",")
            })
            .collect()
    };
    let again = std::fs::read_to_string(d.join("out/runs.csv")).unwrap();
    assert_eq!(strip(&again), strip(&full));
}

#[test]
fn each_cell_lists_its_warnings_and_each_is_printed_once() {
    let d = scratch_in("outcomes", "warnings");
    // Robot 2 starts 50 m off to the side: outside robot 1's field of view.
    builtin_with(&d, "far.toml", "paper-nominal", |t| {
        t.replacen("position_m = [2.30, 0.0]", "position_m = [2.30, 50.0]", 1)
            .replacen("t_final_s = 250.0", "t_final_s = 0.2", 1)
    });
    std::fs::write(
        d.join("c.toml"),
        "base = \"far.toml\"\nruns = 3\n[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0]\n",
    )
    .unwrap();
    let (code, out, err) = fov_in(&d, &["campaign", "c.toml", "--out", "out", "--json"]);
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    let (code, _, run_err) = fov_in(&d, &["run", "far.toml", "--no-log"]);
    let lost: Vec<&str> = run_err
        .lines()
        .filter(|l| l.contains("starts outside"))
        .collect();
    assert!(code == 0 && !lost.is_empty(), "{run_err}");
    for c in 0..2 {
        let w = s["by_cell"][c]["warnings"].as_array().unwrap();
        let codes: Vec<&str> = w.iter().map(|x| x["code"].as_str().unwrap()).collect();
        assert!(codes.contains(&"edge-lost-at-start"), "{w:?}");
        // The text is what `fov run` prints.
        for x in w.iter().filter(|x| x["code"] == "edge-lost-at-start") {
            let text = x["text"].as_str().unwrap();
            assert!(lost.iter().any(|l| l.ends_with(text)), "{text} / {run_err}");
        }
    }
    // Six runs give the warning; stderr has it once, without a cell list (every cell has it).
    for l in &lost {
        let text = l.split_once("far.toml: ").unwrap().1;
        let n = err.lines().filter(|e| e.contains(text)).count();
        assert_eq!(n, 1, "{text}: {err}");
        assert!(err.contains(&format!("warning: c.toml: {text}\n")), "{err}");
    }
}

#[test]
fn a_grid_on_the_horizon_over_a_base_with_steps_warns_in_each_cell() {
    let d = scratch_in("outcomes", "steps");
    std::fs::write(
        d.join("c.toml"),
        "base = \"matlab-n3\"\n[[grid]]\npath = \"t_final_s\"\nlevels = [1.0, 2.0]\n[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0]\n",
    )
    .unwrap();
    let (code, out, err) = fov_in(&d, &["campaign", "c.toml", "--out", "out", "--json"]);
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    let cells = s["by_cell"].as_array().unwrap();
    assert_eq!(cells.len(), 4);
    for c in cells {
        let t = c["levels"]["t_final_s"].as_f64().unwrap();
        let w: Vec<&Value> = c["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|x| x["code"] == "steps-override-t-final")
            .collect();
        assert_eq!(w.len(), 1, "{c}");
        let text = w[0]["text"].as_str().unwrap();
        assert!(
            text.starts_with(&format!(
                "steps = 2999 overrides t_final_s = {t} s: the run ends at t = 29.99"
            )),
            "{text}"
        );
        // Printed once per distinct text, naming the two cells it concerns.
        let lines = err.lines().filter(|l| l.contains(text)).count();
        assert_eq!(lines, 1, "{err}");
    }
    assert!(
        err.contains("(cells 0, 1 of 4)") && err.contains("(cells 2, 3 of 4)"),
        "{err}"
    );
}

#[test]
fn the_horizon_is_set_in_one_place_only() {
    let d = scratch_in("outcomes", "horizon");
    for (factor, field) in [
        (
            "[[grid]]\npath = \"t_final_s\"\nlevels = [1.0, 2.0]\n",
            "grid[0].path (`t_final_s`)",
        ),
        (
            "[[random]]\npath = \"steps\"\nuniform = { low = 10.0, high = 20.0 }\n",
            "random[0].path (`steps`)",
        ),
        (
            "[[grid]]\nname = \"h\"\ncases = [{ label = \"short\", set = { \"t_final_s\" = 1.0 } }]\n",
            "grid[0].cases[0].set.\"t_final_s\" (`t_final_s`)",
        ),
    ] {
        std::fs::write(
            d.join("c.toml"),
            format!("base = \"paper-nominal\"\nt_final_s = 0.5\n{factor}"),
        )
        .unwrap();
        refused(
            &d,
            &["campaign", "c.toml", "--out", "out"],
            &[
                &format!(
                    "c.toml: {field}: the spec's field `t_final_s` = 0.5 already sets the horizon"
                ),
                "set the horizon in one place only",
            ],
        );
        assert!(!d.join("out").exists());
    }
}

#[test]
fn a_spec_named_like_an_output_is_never_replaced() {
    let d = scratch_in("outcomes", "inside");
    std::fs::create_dir_all(d.join("dir")).unwrap();
    let spec = "base = \"paper-nominal\"\nt_final_s = 0.1\nruns = 1\n";
    for name in ["runs.csv", "summary.json", "campaign.toml"] {
        let path = d.join("dir").join(name);
        std::fs::write(&path, spec).unwrap();
        for extra in [&[][..], &["--force"][..], &["--resume"][..]] {
            let file = format!("dir/{name}");
            let mut args = vec!["campaign", file.as_str(), "--out", "dir"];
            args.extend_from_slice(extra);
            let err = refused(
                &d,
                &args,
                &["this is the campaign's spec", "choose another --out"],
            );
            assert!(!err.contains("--force"), "{err}");
            assert_eq!(std::fs::read_to_string(&path).unwrap(), spec);
        }
        // Through another name (a symbolic link to the folder) too.
        let _ = std::fs::remove_file(d.join("link"));
        std::os::unix::fs::symlink(d.join("dir"), d.join("link")).unwrap();
        let file = format!("dir/{name}");
        refused(
            &d,
            &["campaign", &file, "--out", "link", "--force"],
            &["this is the campaign's spec"],
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), spec);
        std::fs::remove_file(&path).unwrap();
    }
    // A replay log the campaign would write over the spec.
    let path = d.join("dir/run-0.mcap");
    std::fs::write(&path, spec).unwrap();
    refused(
        &d,
        &[
            "campaign",
            "dir/run-0.mcap",
            "--out",
            "dir",
            "--log-runs",
            "0",
        ],
        &["dir/run-0.mcap: this is the campaign's spec, and the campaign writes run-0.mcap"],
    );
    assert_eq!(std::fs::read_to_string(&path).unwrap(), spec);
    assert_eq!(std::fs::read_dir(d.join("dir")).unwrap().count(), 1);
    // A spec elsewhere in the folder is not replaced, so the refusal of an occupied folder
    // offers --force; the files the campaign creates follow the umask.
    let (code, _, err) = sh(
        &d,
        "umask 077 && exec \"$FOV\" campaign dir/run-0.mcap --out dir --threads 1",
    );
    assert_eq!(code, 0, "{err}");
    for f in ["campaign.toml", "runs.csv", "summary.json"] {
        let mode = std::fs::metadata(d.join("dir").join(f))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600, "{f}");
    }
    refused(
        &d,
        &["campaign", "dir/run-0.mcap", "--out", "dir"],
        &["already holds a campaign: pass --resume to continue it, --force to replace it"],
    );
    assert_eq!(std::fs::read_to_string(&path).unwrap(), spec);
}

#[test]
fn a_grid_with_too_many_cells_is_refused() {
    let factor = "[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]\n";
    let mut text = "base = \"paper-nominal\"\n".to_string();
    for k in 0..8 {
        text.push_str(&factor.replace(
            "control.k_p",
            [
                "control.k_p",
                "control.k_theta",
                "control.edge_margin_m",
                "dt_s",
                "t_final_s",
                "leaders[0].speed_mps",
                "robots[0].heading_rad",
                "robots[1].heading_rad",
            ][k],
        ));
    }
    let e = match CampaignSpec::from_toml_str(&text, "t.toml", Path::new(".")) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("[[grid]]: expected at most 10000000 cells") && e.contains("10 × 10"),
        "{e}"
    );
}

#[test]
fn the_threads_are_lowered_to_the_runs_the_memory_holds() {
    let d = scratch_in("outcomes", "memory");
    // A run of 2·10^5 robots touches about 160 MB and takes about 390 MB of address space with
    // its worker; four at once do not fit in 1.2 GB of address space, one does.
    std::fs::write(
        d.join("big.toml"),
        "name = \"big\"\ndt_s = 0.01\nt_final_s = 0.02\n[formation]\nkind = \"chain\"\nrobots = 200000\nspacing_m = 3.0\n",
    )
    .unwrap();
    std::fs::write(d.join("c.toml"), "base = \"big.toml\"\nruns = 4\n").unwrap();
    let (code, out, err) = sh(
        &d,
        "ulimit -v 1200000 && exec \"$FOV\" campaign c.toml --threads 4 --out low --json",
    );
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    let threads = s["threads"].as_u64().unwrap();
    assert!((1..4).contains(&threads), "{threads}: {err}");
    let note: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("note: c.toml: "))
        .collect();
    assert_eq!(note.len(), 1, "{err}");
    assert!(
        note[0].contains(&format!("{} runs at once: about ", threads + 1))
            && note[0].contains("(the address space this process may still reserve, ulimit -v)")
            && note[0].contains(&format!("running on {threads} thread"))
            && note[0].contains("instead of 4 (each run: 200000 robots, about 160 MB)"),
        "{err}"
    );
    assert_eq!(
        (s["runs"].as_u64(), s["complete"].as_bool()),
        (Some(4), Some(true))
    );
    // Without the limit the four threads run, and the rows are the same.
    let (code, out, err) = fov_in(
        &d,
        &[
            "campaign",
            "c.toml",
            "--threads",
            "4",
            "--out",
            "all",
            "--json",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(json(&out)["threads"], 4);
    assert!(!err.contains("note:"), "{err}");
    let rows = |p: &str| records_without_wall(&d.join(p));
    assert_eq!(rows("low/runs.csv"), rows("all/runs.csv"));
    // One run is never simulated beside another: it needs no room for a second.
    let (code, out, err) = sh(
        &d,
        "ulimit -v 1200000 && exec \"$FOV\" campaign c.toml --runs 1 --threads 4 --out one --json",
    );
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("note:"), "{err}");
    assert_eq!(json(&out)["runs"], 1);
    // A replay records every step: one that cannot be held is refused before anything runs.
    std::fs::write(
        d.join("long.toml"),
        "base = \"big.toml\"\nt_final_s = 100.0\nruns = 1\n",
    )
    .unwrap();
    let err = refused(
        &d,
        &["campaign", "long.toml", "--out", "long", "--log-runs", "0"],
        &[
            "--log-runs: a replay records each of its run's 10000 steps of 200000 robots: about 200.2 GB needed, but",
        ],
    );
    assert!(!d.join("long").exists(), "{err}");
}

#[test]
fn levels_that_are_one_cell_once_numbers_are_compared_as_numbers_are_refused() {
    let d = scratch_in("outcomes", "levels");
    for (path, levels, at, found) in [
        (
            "control.k_p",
            "[1, 1.0]",
            1,
            "found 1.0 again, the value of levels[0]",
        ),
        (
            "robots[0].position_m",
            "[[-1.55, 0], [2.0, 1.0], [-1.55, 0.0]]",
            2,
            "found [-1.55,0.0] again, the value of levels[0]",
        ),
        (
            "observer",
            "[{ gains = \"fixed\", f = 2 }, { f = 2.0, gains = \"fixed\" }]",
            1,
            "the value of levels[0]",
        ),
    ] {
        std::fs::write(
            d.join("c.toml"),
            format!("base = \"paper-nominal\"\nt_final_s = 0.1\n[[grid]]\npath = \"{path}\"\nlevels = {levels}\n"),
        )
        .unwrap();
        refused(
            &d,
            &["campaign", "c.toml", "--out", "out"],
            &[
                &format!(
                    "c.toml: grid[0].levels[{at}]: expected levels that differ (they name the cells of `{path}`)"
                ),
                found,
            ],
        );
        assert!(!d.join("out").exists());
    }
    // Different values in a list are different cells.
    std::fs::write(
        d.join("c.toml"),
        "base = \"paper-nominal\"\nt_final_s = 0.1\n[[grid]]\npath = \"robots[0].position_m\"\nlevels = [[-1.55, 0], [-1.55, 0.5]]\n",
    )
    .unwrap();
    let (code, _, err) = fov_in(&d, &["campaign", "c.toml", "--out", "out"]);
    assert_eq!(code, 0, "{err}");
}
