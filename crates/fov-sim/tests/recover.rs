//! `fov recover` end to end: a run killed with SIGKILL part-way leaves the temporary files of
//! its MCAP log and CSV; recovered, they are a complete, indexed log and a CSV whose rows are
//! the first rows of a complete run's.

mod common;

use common::{builtin_with, fov_in, refused, scratch_in};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The temporary files `.<target>.<random>.part` in `dir`.
fn parts_of(dir: &Path, target: &str) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with(&format!(".{target}.")) && n.ends_with(".part")
        })
        .map(|e| e.path())
        .collect()
}

/// Waits until the one temporary file of `target` holds at least `bytes` bytes.
fn wait_for_part(dir: &Path, target: &str, bytes: u64) -> PathBuf {
    let t0 = Instant::now();
    loop {
        if let [p] = parts_of(dir, target).as_slice()
            && p.metadata().unwrap().len() >= bytes
        {
            return p.clone();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no progress on {target}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Messages by topic (data in file order) and every message's log time in file order, from an
/// MCAP file that must be complete and indexed: a summary section whose statistics count every
/// message, with chunk indexes.
fn read_indexed(path: &Path) -> (BTreeMap<String, Vec<Vec<u8>>>, Vec<u64>, mcap::Summary) {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .expect("summary section readable")
        .expect("the file has a summary section");
    assert!(!summary.chunk_indexes.is_empty(), "no chunk index");
    let mut by_topic: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
    let mut times = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.expect("every message reads");
        times.push(m.log_time);
        by_topic
            .entry(m.channel.topic.clone())
            .or_default()
            .push(m.data.into_owned());
    }
    let count = summary.stats.as_ref().expect("statistics").message_count;
    assert_eq!(times.len() as u64, count);
    // Through the index: every chunk's messages read back by the summary's chunk indexes.
    let mut indexed = 0u64;
    for idx in &summary.chunk_indexes {
        let chunk = summary
            .stream_chunk(&bytes, idx)
            .expect("chunk by its index");
        indexed += chunk.count() as u64;
    }
    assert_eq!(indexed, count);
    (by_topic, times, summary)
}

fn metadata(bytes: &[u8], summary: &mcap::Summary) -> BTreeMap<String, BTreeMap<String, String>> {
    summary
        .metadata_indexes
        .iter()
        .map(|i| {
            let m = mcap::read::metadata(bytes, i).unwrap();
            (m.name, m.metadata)
        })
        .collect()
}

#[test]
fn a_killed_runs_log_and_csv_are_recovered_whole_indexed_and_equal_to_a_complete_runs_start() {
    let s = scratch_in("recover", "kill");
    let d: &Path = &s;
    let long = builtin_with(d, "long.toml", "paper-nominal", |t| {
        t.replace("t_final_s = 250.0", "t_final_s = 100000.0")
    });
    let mut child = Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(d)
        .arg("run")
        .arg(&long)
        .args(["--out", "x.mcap", "--csv", "x.csv", "--quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("fov starts");
    // Several chunks of the log, and rows of the CSV on file.
    let log_part = wait_for_part(d, "x.mcap", 200 * 1024);
    let csv_part = wait_for_part(d, "x.csv", 4 * 1024);
    // Still being written: refused, and not named by another run.
    refused(
        d,
        &["recover", log_part.to_str().unwrap(), "--out", "early.mcap"],
        &["still being written"],
    );
    let (code, _, err) = fov_in(
        d,
        &["run", "paper", "--no-log", "--csv", "x.csv", "--quiet"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("note:"), "{err}");
    std::fs::remove_file(d.join("x.csv")).unwrap();
    child.kill().unwrap(); // SIGKILL
    let _ = child.wait();
    assert!(!d.join("x.mcap").exists() && !d.join("x.csv").exists());

    let log_arg = log_part.to_str().unwrap();
    let csv_arg = csv_part.to_str().unwrap();
    let (code, out, err) = fov_in(d, &["recover", log_arg, "--out", "r.mcap", "--keep"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("recovered r.mcap: "), "{out}");
    assert!(out.contains("channels") && out.contains("kept"), "{out}");
    let (code, out, err) = fov_in(d, &["recover", csv_arg, "--out", "r.csv", "--keep"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("whole rows") && out.contains("kept"), "{out}");
    assert!(log_part.exists() && csv_part.exists());

    // The log: complete, indexed, messages on every row channel, times increasing.
    let (recovered, times, summary) = read_indexed(&d.join("r.mcap"));
    assert!(times.len() > 6, "{} messages", times.len());
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "log times go back");
    let lyapunov = &recovered["/lyapunov"];
    assert!(lyapunov.len() > 10, "{}", lyapunov.len());
    let meta = metadata(&std::fs::read(d.join("r.mcap")).unwrap(), &summary);
    assert_eq!(meta["scenario"]["name"], "paper-nominal");
    assert_eq!(meta["recovered"]["complete"], "no");
    assert!(meta["recovered"]["cut"].contains("stopped"), "{meta:?}");
    assert!(!recovered.contains_key("/summary"));

    // The CSV: header and whole rows, each with every column.
    let text = std::fs::read_to_string(d.join("r.csv")).unwrap();
    assert!(text.ends_with('\n'));
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() > 10, "{} lines", lines.len());
    let columns = lines[0].split(',').count();
    assert_eq!(columns, 1 + 6 * 3);
    assert!(lines.iter().all(|l| l.split(',').count() == columns));
    let last_t: f64 = lines
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();

    // A complete run of the same scenario, long enough to cover what was recovered, to the
    // same outputs: it is told about the temporary files left there.
    let horizon = (last_t.max(times_s(&times)) + 1.0).ceil();
    let short = builtin_with(d, "short.toml", "paper-nominal", |t| {
        t.replace("t_final_s = 250.0", &format!("t_final_s = {horizon:.1}"))
    });
    let (code, _, err) = fov_in(
        d,
        &[
            "run",
            short.to_str().unwrap(),
            "--out",
            "x.mcap",
            "--csv",
            "x.csv",
            "--quiet",
        ],
    );
    assert_eq!(code, 0, "{err}");
    for part in [&log_part, &csv_part] {
        let name = part.file_name().unwrap().to_str().unwrap();
        let note = err
            .lines()
            .find(|l| l.starts_with("note: ") && l.contains(name))
            .unwrap_or_else(|| panic!("no note naming {name}: {err}"));
        assert!(
            note.contains("fov recover") && note.contains("--out"),
            "{note}"
        );
    }
    let complete = std::fs::read_to_string(d.join("x.csv")).unwrap();
    let complete: Vec<&str> = complete.lines().collect();
    assert!(complete.len() > lines.len());
    assert_eq!(lines[..], complete[..lines.len()]);
    let (full, _, _) = read_indexed(&d.join("x.mcap"));
    for (topic, msgs) in &recovered {
        assert_eq!(msgs[..], full[topic][..msgs.len()], "{topic}");
    }

    // The default target is the name the part stands for: now taken, so refused without
    // --force; with another path the part is removed once the file is complete.
    refused(
        d,
        &["recover", log_arg],
        &["x.mcap", "existing file", "--force"],
    );
    refused(
        d,
        &["recover", csv_arg, "--out", "r.csv"],
        &["r.csv", "--force"],
    );
    let (code, out, err) = fov_in(d, &["recover", log_arg, "--out", "r2.mcap"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("removed"), "{out}");
    assert!(!log_part.exists());
    assert_eq!(
        std::fs::read(d.join("r2.mcap")).unwrap(),
        std::fs::read(d.join("r.mcap")).unwrap()
    );
    let (code, _, err) = fov_in(d, &["recover", csv_arg, "--force"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read(d.join("x.csv")).unwrap(),
        std::fs::read(d.join("r.csv")).unwrap()
    );
    assert!(parts_of(d, "x.csv").is_empty() && parts_of(d, "x.mcap").is_empty());
}

/// The run time (s) of the last log time (ns): log time = 1 s + t.
fn times_s(times: &[u64]) -> f64 {
    times.last().map_or(0.0, |&ns| (ns as f64 - 1e9) * 1e-9)
}

#[test]
fn a_complete_log_recovers_to_the_same_messages_and_says_it_was_whole() {
    let s = scratch_in("recover", "whole");
    let d: &Path = &s;
    let short = builtin_with(d, "short.toml", "paper", |t| {
        t.replace("t_final_s = 250.0", "t_final_s = 2.0")
    });
    let (code, _, err) = fov_in(d, &["run", short.to_str().unwrap(), "--out", "a.mcap"]);
    assert_eq!(code, 0, "{err}");
    // Named like anything: the content tells the kind.
    std::fs::rename(d.join("a.mcap"), d.join("copy.bin")).unwrap();
    let (code, out, err) = fov_in(d, &["recover", "copy.bin", "--out", "b.mcap", "--keep"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("the file held a whole log"), "{out}");
    let (a, _, _) = read_indexed(&d.join("copy.bin"));
    let (b, _, summary) = read_indexed(&d.join("b.mcap"));
    assert_eq!(a, b);
    let meta = metadata(&std::fs::read(d.join("b.mcap")).unwrap(), &summary);
    assert_eq!(meta["recovered"]["complete"], "yes");
}

#[test]
fn what_cannot_be_recovered_is_refused_naming_the_file_what_was_expected_and_found() {
    let s = scratch_in("recover", "refuse");
    let d: &Path = &s;
    std::fs::write(d.join("notes.txt"), "hello\n").unwrap();
    refused(
        d,
        &["recover", "notes.txt", "--out", "o.mcap"],
        &["notes.txt", "expected", "MCAP", "CSV", "found", "`hello."],
    );
    std::fs::write(d.join(".e.mcap.aB3xYz.part"), "").unwrap();
    refused(d, &["recover", ".e.mcap.aB3xYz.part"], &["an empty file"]);
    refused(
        d,
        &["recover", "missing.part"],
        &["missing.part", "cannot read"],
    );
    refused(
        d,
        &["recover", "."],
        &["expected a regular file", "a folder"],
    );
    // The MCAP magic and nothing else: no header record.
    std::fs::write(d.join(".m.mcap.aB3xYz.part"), b"\x89MCAP0\r\n").unwrap();
    refused(d, &["recover", ".m.mcap.aB3xYz.part"], &["header record"]);
    assert!(!d.join("m.mcap").exists() && parts_of(d, "m.mcap").len() == 1);
    // A CSV part without a whole header line.
    std::fs::write(d.join(".c.csv.aB3xYz.part"), "t,x1,y1").unwrap();
    refused(d, &["recover", ".c.csv.aB3xYz.part"], &["header line"]);
    // A name that does not tell the target.
    std::fs::copy(d.join(".c.csv.aB3xYz.part"), d.join("c.csv")).unwrap();
    refused(
        d,
        &["recover", "c.csv"],
        &["--out", "`.<name>.<random>.part`"],
    );
    // The part itself as the target.
    std::fs::write(
        d.join(".g.csv.aB3xYz.part"),
        "t,x1,y1,th1\n0.0,1.0,2.0,3.0\n",
    )
    .unwrap();
    refused(
        d,
        &[
            "recover",
            ".g.csv.aB3xYz.part",
            "--out",
            ".g.csv.aB3xYz.part",
        ],
        &["the file itself"],
    );
    let (code, out, err) = fov_in(d, &["recover", ".g.csv.aB3xYz.part"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("1 whole row of 4 columns"), "{out}");
    assert_eq!(
        std::fs::read_to_string(d.join("g.csv")).unwrap(),
        "t,x1,y1,th1\n0.0,1.0,2.0,3.0\n"
    );
}

#[test]
fn a_name_too_long_for_its_temporary_file_is_written_and_its_part_recovered_with_out() {
    let s = scratch_in("recover", "long");
    let d: &Path = &s;
    let short = builtin_with(d, "short.toml", "paper", |t| {
        t.replace("t_final_s = 250.0", "t_final_s = 1.0")
    });
    // 243..=255 bytes failed before: `.<name>.<random>.part` is 13 bytes longer.
    for len in [243usize, 250, 255] {
        let name = format!(
            "{}.csv",
            "é".repeat((len - 4) / 2) + &"a".repeat((len - 4) % 2)
        );
        assert_eq!(name.len(), len);
        let (code, _, err) = fov_in(
            d,
            &["run", short.to_str().unwrap(), "--no-log", "--csv", &name],
        );
        assert_eq!(code, 0, "{len}: {err}");
        assert!(d.join(&name).is_file(), "{len}");
    }
    // A temporary file of such a name (as a killed run leaves it) is recognised and named,
    // and recovered with --out (its name no longer holds the whole target's).
    let name = format!("{}.csv", "b".repeat(251));
    let prefix = fov_sim::output::part_prefix(&name);
    let part = format!("{prefix}aB3xYz.part");
    assert!(part.len() <= 255);
    std::fs::write(d.join(&part), "t,x1,y1,th1\n0.0,1.0,2.0,3.0\n0.01,1.").unwrap();
    let (code, _, err) = fov_in(
        d,
        &["run", short.to_str().unwrap(), "--no-log", "--csv", &name],
    );
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("note: --csv") && err.contains(&part), "{err}");
    refused(d, &["recover", &part], &["cut to fit", "--out"]);
    let (code, out, err) = fov_in(d, &["recover", &part, "--out", "b.csv"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("1 whole row"), "{out}");
    assert_eq!(
        std::fs::read_to_string(d.join("b.csv")).unwrap(),
        "t,x1,y1,th1\n0.0,1.0,2.0,3.0\n"
    );
}

#[test]
fn an_output_in_a_folder_that_refuses_new_files_names_the_flag_the_path_and_the_folder() {
    let s = scratch_in("recover", "proc");
    let d: &Path = &s;
    for (flag, what) in [("--out", "MCAP log"), ("--csv", "CSV file")] {
        let err = refused(
            d,
            &["run", "paper", flag, "/proc/self/status"],
            &[
                flag,
                "/proc/self/status",
                what,
                "expected a folder where files can be created",
                "found `/proc/self`",
            ],
        );
        assert!(!err.contains("entity not found"), "{err}");
        assert!(err.lines().count() == 1 && err.len() < 240, "{err}");
    }
}

#[test]
fn a_campaign_names_the_unfinished_logs_of_its_logged_runs() {
    let s = scratch_in("recover", "campaign");
    let d: &Path = &s;
    std::fs::write(
        d.join("ok.toml"),
        "base = \"paper-nominal\"\nt_final_s = 1.0\nruns = 2\n",
    )
    .unwrap();
    std::fs::create_dir_all(d.join("out")).unwrap();
    let part = ".run-1.mcap.aB3xYz.part";
    std::fs::write(d.join("out").join(part), b"\x89MCAP0\r\n").unwrap();
    let (code, _, err) = fov_in(
        d,
        &["campaign", "ok.toml", "--out", "out", "--log-runs", "1"],
    );
    assert_eq!(code, 0, "{err}");
    let note = err
        .lines()
        .find(|l| l.starts_with("note: --log-runs") && l.contains(part))
        .unwrap_or_else(|| panic!("no note: {err}"));
    assert!(note.contains("fov recover"), "{note}");
    assert!(d.join("out/run-1.mcap").is_file());
}

#[test]
fn a_log_cut_anywhere_or_damaged_recovers_to_a_prefix_of_its_messages_without_a_panic() {
    let s = scratch_in("recover", "cuts");
    let d: &Path = &s;
    let mut scenario = fov_sim::Scenario::builtin("paper").unwrap();
    scenario.t_final_s = 3.0;
    let result = fov_sim::run(&scenario, fov_sim::RunOptions::every(1)).unwrap();
    let built = scenario.build().unwrap();
    // Small chunks: many chunk boundaries to cut at.
    let opts = fov_sim::log::LogOptions {
        chunk_size: 16 * 1024,
        ..Default::default()
    };
    let whole = d.join("whole.mcap");
    fov_sim::log::write_mcap_with(&whole, &built, &result, &opts).unwrap();
    let bytes = std::fs::read(&whole).unwrap();
    let (all, _, _) = read_indexed(&whole);
    let prefix_of_all = |got: &BTreeMap<String, Vec<Vec<u8>>>| {
        got.iter()
            .all(|(topic, msgs)| msgs[..] == all[topic][..msgs.len()])
    };
    let mut last = 0usize;
    let cut_at: Vec<usize> = (1..40).map(|k| k * bytes.len() / 40).collect();
    for &len in &cut_at {
        let part = d.join("cut.part");
        std::fs::write(&part, &bytes[..len]).unwrap();
        let out = d.join("cut.mcap");
        let _ = std::fs::remove_file(&out);
        match fov_sim::log::recover_mcap(&part, &out) {
            Ok(got) => {
                let (msgs, times, _) = read_indexed(&out);
                assert_eq!(got.messages as usize, times.len());
                assert!(prefix_of_all(&msgs), "cut at {len}: not a prefix");
                assert!(
                    times.len() >= last,
                    "cut at {len}: fewer than a shorter cut"
                );
                last = times.len();
                // A cut in the summary section leaves the data section whole.
                let total: usize = all.values().map(Vec::len).sum();
                assert!(got.cut.is_some() || times.len() == total, "cut at {len}");
            }
            // Only a cut inside the first records (before the header is whole) is refused.
            Err(e) => assert!(len < 64, "cut at {len}: {e}"),
        }
    }
    assert!(last > all.values().map(Vec::len).sum::<usize>() / 2);
    // Zeros over the middle of the file, as a power loss can leave: a chunk's CRC stops the
    // reading there, and what comes before is kept.
    // The zeros go into the body of the chunk that holds the middle of the file (records are
    // an opcode byte, a u64 length and the body; a chunk's opcode is 0x06): zeros over a
    // message index between chunks would take nothing from the linear reading.
    let mut damaged = bytes.clone();
    let mid = bytes.len() / 2;
    let mut pos = 8;
    let (start, len) = loop {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if op == 0x06 && pos + 9 + len > mid {
            break (pos + 9, len);
        }
        pos += 9 + len;
    };
    let zeros = (len / 4).min(512);
    damaged[start + len / 2..start + len / 2 + zeros].fill(0);
    let part = d.join("zeros.part");
    std::fs::write(&part, &damaged).unwrap();
    let out = d.join("zeros.mcap");
    let got = fov_sim::log::recover_mcap(&part, &out).unwrap();
    let (msgs, times, _) = read_indexed(&out);
    assert!(prefix_of_all(&msgs));
    assert!(!times.is_empty() && times.len() < all.values().map(Vec::len).sum::<usize>());
    assert!(got.cut.is_some());
}
