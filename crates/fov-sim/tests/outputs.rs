//! Outputs and the files they replace: a stream (`/dev/stdout`, a FIFO) is written in place, a
//! new file follows the umask, a replaced file keeps its mode, and a hard-linked file is refused
//! instead of being split from its other names.

#![cfg(unix)]

mod common;

use common::{refused, scratch_in, sh};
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
