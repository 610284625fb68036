//! Outputs and the files they replace: a stream (`/dev/stdout`, a FIFO) is written in place, a
//! new file follows the umask, a replaced file keeps its mode, and a hard-linked file is refused
//! instead of being split from its other names. The rows of a slow run reach its temporary
//! files within seconds, not only when a buffer or a chunk is full.

#![cfg(unix)]

mod common;

use common::{builtin_with, fov_in, refused, scratch_in, sh};
use std::os::unix::fs::PermissionsExt;
use std::path::Path;

fn mode(p: &Path) -> u32 {
    std::fs::metadata(p).unwrap().permissions().mode() & 0o7777
}

const SHORT: &str =
    "\"$FOV\" show paper-nominal | sed 's/t_final_s = 250.0/t_final_s = 0.05/' > s.toml";

#[test]
fn a_csv_to_dev_stdout_appends_where_the_shell_asked() {
    let d = scratch_in("outputs", "stdout");
    let (code, _, err) = sh(
        &d,
        &format!(
            "{SHORT} && echo earlier > f.txt && \"$FOV\" run s.toml --no-log --csv /dev/stdout >> f.txt"
        ),
    );
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(d.join("f.txt")).unwrap();
    assert!(text.starts_with("earlier\nt,x1,y1,th1,"), "{text}");
    // 5 steps recorded from t = 0, and the summary after them.
    assert_eq!(
        text.lines().filter(|l| l.starts_with("0.0")).count(),
        6,
        "{text}"
    );
    assert!(text.contains("scenario paper-nominal"), "{text}");
}

#[test]
fn a_csv_to_a_fifo_is_written_in_place() {
    let d = scratch_in("outputs", "fifo");
    let (code, _, err) = sh(
        &d,
        &format!(
            "{SHORT} && mkfifo p.csv && (cat p.csv > got.csv &) && \"$FOV\" run s.toml --no-log --csv p.csv && sleep 0.2"
        ),
    );
    assert_eq!(code, 0, "{err}");
    use std::os::unix::fs::FileTypeExt;
    assert!(
        std::fs::symlink_metadata(d.join("p.csv"))
            .unwrap()
            .file_type()
            .is_fifo()
    );
    let got = std::fs::read_to_string(d.join("got.csv")).unwrap();
    assert!(got.starts_with("t,x1,y1,th1,"), "{got}");
    assert_eq!(got.lines().count(), 7, "{got}");
}

#[test]
fn new_outputs_follow_the_umask_and_replaced_ones_keep_their_mode() {
    let d = scratch_in("outputs", "mode");
    let (code, _, err) = sh(
        &d,
        &format!("{SHORT} && umask 027 && \"$FOV\" run s.toml --out a.mcap --csv a.csv"),
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(mode(&d.join("a.mcap")), 0o640);
    assert_eq!(mode(&d.join("a.csv")), 0o640);
    // A replaced file keeps its mode (group-writable here), whatever the umask.
    std::fs::set_permissions(d.join("a.csv"), std::fs::Permissions::from_mode(0o664)).unwrap();
    let (code, _, err) = sh(&d, "umask 077 && \"$FOV\" run s.toml --no-log --csv a.csv");
    assert_eq!(code, 0, "{err}");
    assert_eq!(mode(&d.join("a.csv")), 0o664);
}

#[test]
fn campaign_files_follow_the_umask() {
    let d = scratch_in("outputs", "campaign");
    let spec = concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/leader-speed.toml");
    let (code, _, err) = sh(
        &d,
        &format!(
            "umask 022 && \"$FOV\" campaign {spec} --runs 1 --threads 1 --out out > /dev/null"
        ),
    );
    assert_eq!(code, 0, "{err}");
    for f in ["campaign.toml", "runs.csv", "summary.json"] {
        assert_eq!(mode(&d.join("out").join(f)), 0o644, "{f}");
    }
}

#[test]
fn a_hard_linked_output_is_refused_and_both_names_keep_their_content() {
    let d = scratch_in("outputs", "hardlink");
    std::fs::write(d.join("a.csv"), "old").unwrap();
    std::fs::hard_link(d.join("a.csv"), d.join("b.csv")).unwrap();
    refused(
        &d,
        &["run", "paper-nominal", "--no-log", "--csv", "a.csv"],
        &["--csv", "a.csv", "2 hard links"],
    );
    assert_eq!(std::fs::read_to_string(d.join("a.csv")).unwrap(), "old");
    assert_eq!(std::fs::read_to_string(d.join("b.csv")).unwrap(), "old");
}

#[test]
fn a_newcomers_run_names_its_log_after_the_file_lists_its_outputs_and_shows_progress() {
    let d = scratch_in("outputs", "newcomer");
    let (code, _, err) = sh(
        &d,
        &format!(
            "{SHORT} && mkdir sub && mv s.toml sub/mine.toml && \
             FOV_PROGRESS_AFTER_S=0 FOV_PROGRESS_EVERY_S=0 \"$FOV\" run sub/mine.toml --csv p.csv 2> err.txt > out.txt"
        ),
    );
    assert_eq!(code, 0, "{err}");
    // The log is named after the file (not its `name` field), in the working folder.
    assert!(d.join("mine.mcap").is_file());
    assert!(!d.join("paper-nominal.mcap").exists());
    let out = std::fs::read_to_string(d.join("out.txt")).unwrap();
    assert!(
        out.contains("  log: mine.mcap (") && out.contains("  csv: p.csv"),
        "{out}"
    );
    let err = std::fs::read_to_string(d.join("err.txt")).unwrap();
    assert!(
        err.lines()
            .any(|l| l.starts_with("fov run: 5/5 steps (100.0%), ") && l.ends_with("done")),
        "{err}"
    );
    // --quiet: no progress; a built-in's log keeps the built-in's name.
    let (code, _, err) = sh(
        &d,
        "FOV_PROGRESS_AFTER_S=0 FOV_PROGRESS_EVERY_S=0 \"$FOV\" run matlab-n3 --quiet > /dev/null",
    );
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("fov run:"), "{err}");
    assert!(d.join("matlab-n3.mcap").is_file());
}

/// The temporary file `.<target>.<random>.part` in `dir`, if there is one.
fn part_of(dir: &Path, target: &str) -> Option<std::path::PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| {
            let n = p.file_name().unwrap().to_string_lossy().into_owned();
            n.starts_with(&format!(".{target}.")) && n.ends_with(".part")
        })
}

#[test]
fn a_slow_runs_rows_reach_its_temporary_files_within_seconds() {
    let d = scratch_in("outputs", "slow");
    let long = builtin_with(&d, "long.toml", "paper-nominal", |t| {
        t.replace("t_final_s = 250.0", "t_final_s = 100000.0")
    });
    // One row every 10^5 steps, about a second apart: the CSV's 64 KiB buffer would take
    // minutes to fill and the log's 1 MiB chunk (some 14 KiB a row) about half a minute.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(&*d)
        .arg("run")
        .arg(&long)
        .args(["--out", "x.mcap", "--csv", "x.csv", "--log-every", "100000"])
        .args(["--quiet"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    let (mut csv_rows, mut log_rows) = (0, 0);
    while (csv_rows < 2 || log_rows < 2) && t0.elapsed() < std::time::Duration::from_secs(25) {
        std::thread::sleep(std::time::Duration::from_millis(300));
        if let Some(p) = part_of(&d, "x.csv") {
            let text = std::fs::read_to_string(&p).unwrap_or_default();
            csv_rows = text.matches('\n').count().saturating_sub(1);
        }
        if let Some(p) = part_of(&d, "x.mcap") {
            // A snapshot of the part as a kill would leave it, recovered.
            if std::fs::copy(&p, d.join("snap.bin")).is_ok() {
                let (code, _, err) = fov_in(
                    &d,
                    &["recover", "snap.bin", "--out", "snap.mcap", "--force"],
                );
                assert_eq!(code, 0, "{err}");
                let bytes = std::fs::read(d.join("snap.mcap")).unwrap();
                log_rows = mcap::MessageStream::new(&bytes)
                    .unwrap()
                    .filter(|m| m.as_ref().unwrap().channel.topic == "/lyapunov")
                    .count();
            }
        }
    }
    child.kill().unwrap();
    let _ = child.wait();
    assert!(
        csv_rows >= 2 && log_rows >= 2,
        "after {:?}: {csv_rows} CSV rows and {log_rows} logged rows on file",
        t0.elapsed()
    );
}
