//! Every variant of the command's error types, each from a real failure where one is cheap to
//! cause (else built with the values a failure gives), and each message held to the same rules:
//! one line, at most about 200 characters (240 here, for the longest paths), no Rust type
//! names, numbers in short form, and the file, field or flag at fault first.
//!
//! The `match`es over each enum have no wildcard: a new variant does not compile until it is
//! walked here too.

mod common;

use common::scratch_in;
use fov_sim::ScenarioError;
use fov_sim::campaign::{CampaignError, CampaignOptions, CampaignSpec};
use fov_sim::input::{InputError, InputLimits, read_text};
use fov_sim::log::{LogError, RecoverError};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The rules every message keeps; `what` names the variant in a failure.
fn check(what: &str, message: &str, starts: &str) {
    assert!(
        !message.contains('\n'),
        "{what}: more than one line: {message}"
    );
    assert!(
        message.chars().count() <= 240,
        "{what}: {} characters: {message}",
        message.chars().count()
    );
    for word in [
        "i64",
        "u64",
        "usize",
        "f64",
        "i128",
        "u32",
        "String",
        "Option<",
        "Vec<",
        "string or map",
        "invalid type:",
        "panicked",
        "Os {",
        "kind:",
    ] {
        assert!(!message.contains(word), "{what}: `{word}` in: {message}");
    }
    // No number of more than 20 digits (1e300 printed in full has 301).
    let longest = message
        .split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0);
    assert!(
        longest <= 20,
        "{what}: a number of {longest} digits: {message}"
    );
    assert!(
        message.starts_with(starts),
        "{what}: expected the message to start with `{starts}`: {message}"
    );
}

fn input_variant(e: &InputError) -> &'static str {
    match e {
        InputError::Missing { .. } => "Missing",
        InputError::Folder { .. } => "Folder",
        InputError::TooLarge { .. } => "TooLarge",
        InputError::Timeout { .. } => "Timeout",
        InputError::NotText { .. } => "NotText",
        InputError::Memory { .. } => "Memory",
        InputError::Io { .. } => "Io",
        InputError::Environment { .. } => "Environment",
    }
}

fn scenario_variant(e: &ScenarioError) -> &'static str {
    match e {
        ScenarioError::Input(_) => "Input",
        ScenarioError::Parse { .. } => "Parse",
        ScenarioError::Invalid { .. } => "Invalid",
        ScenarioError::Unknown(_) => "Unknown",
        ScenarioError::Design { .. } => "Design",
    }
}

fn campaign_variant(e: &CampaignError) -> &'static str {
    match e {
        CampaignError::Input(_) => "Input",
        CampaignError::Spec { .. } => "Spec",
        CampaignError::Run { .. } => "Run",
        CampaignError::Option { .. } => "Option",
        CampaignError::Io { .. } => "Io",
        CampaignError::Data { .. } => "Data",
        CampaignError::Merge(_) => "Merge",
        CampaignError::Log(_) => "Log",
        CampaignError::Interrupted { .. } => "Interrupted",
    }
}

fn recover_variant(e: &RecoverError) -> &'static str {
    match e {
        RecoverError::Refused { .. } => "Refused",
        RecoverError::Read { .. } => "Read",
        RecoverError::Write { .. } => "Write",
    }
}

fn log_variant(e: &LogError) -> &'static str {
    match e {
        LogError::Create { .. } => "Create",
        LogError::Io { .. } => "Io",
        LogError::Mcap { .. } => "Mcap",
        LogError::Encode { .. } => "Encode",
        LogError::Closed { .. } => "Closed",
        LogError::Mismatch { .. } => "Mismatch",
    }
}

/// Walks `errors`, checks each message, and that every variant was walked.
fn walk<E: std::fmt::Display>(
    kind: &str,
    errors: &[(E, &str)],
    variant: fn(&E) -> &'static str,
    all: &[&str],
) {
    let mut seen = BTreeSet::new();
    for (e, starts) in errors {
        let v = variant(e);
        check(&format!("{kind}::{v}"), &e.to_string(), starts);
        seen.insert(v);
    }
    let all: BTreeSet<&str> = all.iter().copied().collect();
    assert_eq!(seen, all, "{kind}: every variant walked");
}

fn denied() -> std::io::Error {
    std::io::Error::from(std::io::ErrorKind::PermissionDenied)
}

#[test]
fn every_error_variant_gives_one_short_line_in_the_users_words() {
    let s = scratch_in("messages", "all");
    let d: &Path = &s;
    let path = |name: &str| d.join(name);
    let shown = |name: &str| path(name).display().to_string();
    let limits = InputLimits::default();

    // Input.
    std::fs::write(path("big.toml"), "name = \"x\"\n".repeat(100)).unwrap();
    std::fs::write(path("bytes.toml"), b"name = \"\xff\xfe\"\n").unwrap();
    let fifo = path("fifo.toml");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    let small = InputLimits {
        max_bytes: 64,
        ..limits
    };
    let quick = InputLimits {
        timeout: Duration::from_millis(200),
        ..limits
    };
    let inputs = vec![
        (
            read_text(&path("missing.toml"), limits).unwrap_err(),
            shown("missing.toml"),
        ),
        (read_text(d, limits).unwrap_err(), d.display().to_string()),
        (
            read_text(&path("big.toml"), small).unwrap_err(),
            shown("big.toml"),
        ),
        (read_text(&fifo, quick).unwrap_err(), shown("fifo.toml")),
        (
            read_text(&path("bytes.toml"), limits).unwrap_err(),
            shown("bytes.toml"),
        ),
        (
            InputError::Memory {
                path: shown("huge.toml"),
                bytes: 60_000_000,
                need_mb: 2_747,
            },
            shown("huge.toml"),
        ),
        (
            InputError::Io {
                path: shown("locked.toml"),
                cause: denied(),
            },
            shown("locked.toml"),
        ),
        (
            InputError::Environment {
                var: "FOV_MAX_INPUT_BYTES",
                expected: "a whole number of bytes > 0",
                found: "lots".into(),
            },
            "environment variable FOV_MAX_INPUT_BYTES".into(),
        ),
    ];
    let inputs: Vec<(InputError, &str)> = inputs.into_iter().map(|(e, s)| (e, leak(s))).collect();
    walk(
        "InputError",
        &inputs,
        input_variant,
        &[
            "Missing",
            "Folder",
            "TooLarge",
            "Timeout",
            "NotText",
            "Memory",
            "Io",
            "Environment",
        ],
    );

    // Scenario.
    let paper = fov_sim::scenario::builtin_text("paper").unwrap();
    let scenarios = vec![
        (
            fov_sim::Scenario::load(&shown("missing.toml")).unwrap_err(),
            shown("missing.toml"),
        ),
        (
            fov_sim::Scenario::from_toml_str("name = [", "broken.toml").unwrap_err(),
            "broken.toml".into(),
        ),
        (
            fov_sim::Scenario::from_toml_str(
                &paper.replace("t_final_s = 250.0", "t_final_s = 1e300"),
                "long.toml",
            )
            .unwrap_err(),
            "long.toml: field `t_final_s`".into(),
        ),
        (
            fov_sim::Scenario::from_toml_str(
                &format!("seed = 18446744073709551616\n{paper}"),
                "seed.toml",
            )
            .unwrap_err(),
            "seed.toml".into(),
        ),
        (
            fov_sim::Scenario::load("no-such-built-in").unwrap_err(),
            "unknown scenario `no-such-built-in`".into(),
        ),
        (
            ScenarioError::Design {
                origin: "design.toml".into(),
                message:
                    "observer.design_gamma: expected a γ the SDP can meet (above 0.7071), found 0.5"
                        .into(),
            },
            "design.toml: field `observer`".into(),
        ),
    ];
    let scenarios: Vec<(ScenarioError, &str)> =
        scenarios.into_iter().map(|(e, s)| (e, leak(s))).collect();
    walk(
        "ScenarioError",
        &scenarios,
        scenario_variant,
        &["Input", "Parse", "Invalid", "Unknown", "Design"],
    );

    // Campaign.
    let spec_text = "base = \"paper-nominal\"\nt_final_s = 0.05\nruns = 2\nseed = 1\n";
    let spec = CampaignSpec::from_toml_str(spec_text, "c.toml", d).unwrap();
    let interrupt = fov_sim::interrupt::Interrupt::new();
    interrupt.request(15);
    let interrupted = fov_sim::campaign::run_campaign(
        &spec,
        &CampaignOptions {
            interrupt: Some(interrupt),
            threads: Some(1),
            ..Default::default()
        },
    )
    .unwrap_err();
    let bad_threads = fov_sim::campaign::run_campaign(
        &spec,
        &CampaignOptions {
            threads: Some(1 << 20),
            ..Default::default()
        },
    )
    .unwrap_err();
    let campaigns = vec![
        (CampaignSpec::load(&path("missing.toml")).unwrap_err(), shown("missing.toml")),
        (
            CampaignSpec::from_toml_str("base = \"paper\"\nruns = \"many\"\n", "c.toml", d).unwrap_err(),
            "c.toml".into(),
        ),
        (
            CampaignError::Run {
                origin: "c.toml".into(),
                run: 17,
                message: "the simulation stopped: the state is no longer finite at t = 3.2 s".into(),
            },
            "c.toml: run 17".into(),
        ),
        (bad_threads, "--threads".into()),
        (
            CampaignError::Io {
                path: path("out"),
                action: "create the folder",
                cause: denied(),
            },
            shown("out"),
        ),
        (
            CampaignError::Data {
                path: path("out/runs.csv"),
                message: "expected the rows of campaign `c`, found those of another spec (its hash differs)".into(),
            },
            shown("out/runs.csv"),
        ),
        (
            CampaignError::Merge("s1: expected shard 2/2 of the same campaign as s0, found shard 1/2".into()),
            "s1".into(),
        ),
        (
            CampaignError::Log(LogError::Closed {
                path: path("out/run-1.mcap"),
            }),
            shown("out/run-1.mcap"),
        ),
        (interrupted, "interrupted by SIGTERM".into()),
    ];
    let campaigns: Vec<(CampaignError, &str)> =
        campaigns.into_iter().map(|(e, s)| (e, leak(s))).collect();
    walk(
        "CampaignError",
        &campaigns,
        campaign_variant,
        &[
            "Input",
            "Spec",
            "Run",
            "Option",
            "Io",
            "Data",
            "Merge",
            "Log",
            "Interrupted",
        ],
    );

    // Recover.
    std::fs::write(path("notes.part"), "just some words\n").unwrap();
    let recovers = vec![
        (
            fov_sim::log::recover_mcap(&path("notes.part"), &path("x.mcap")).unwrap_err(),
            shown("notes.part"),
        ),
        (
            fov_sim::log::recover_mcap(&path("gone.part"), &path("x.mcap")).unwrap_err(),
            shown("gone.part"),
        ),
        (
            RecoverError::Write {
                path: PathBuf::from("/proc/self/x.mcap"),
                cause: "expected a folder where files can be created, found `/proc/self`".into(),
            },
            "/proc/self/x.mcap".into(),
        ),
    ];
    let recovers: Vec<(RecoverError, &str)> =
        recovers.into_iter().map(|(e, s)| (e, leak(s))).collect();
    walk(
        "RecoverError",
        &recovers,
        recover_variant,
        &["Refused", "Read", "Write"],
    );

    // Log.
    let encode = serde_json::from_str::<serde_json::Value>("{").unwrap_err();
    let logs = vec![
        (
            LogError::Create {
                path: path("x.mcap"),
                cause: denied(),
            },
            shown("x.mcap"),
        ),
        (
            LogError::Io {
                path: path("x.mcap"),
                cause: std::io::Error::from(std::io::ErrorKind::StorageFull),
            },
            shown("x.mcap"),
        ),
        (
            LogError::Mcap {
                path: path("x.mcap"),
                cause: mcap::McapError::Io(denied()),
            },
            shown("x.mcap"),
        ),
        (
            LogError::Encode {
                path: path("x.mcap"),
                topic: "/summary",
                cause: encode,
            },
            shown("x.mcap"),
        ),
        (
            LogError::Closed {
                path: path("x.mcap"),
            },
            shown("x.mcap"),
        ),
        (
            LogError::Mismatch {
                path: path("x.mcap"),
                name: "paper".into(),
                what: "expected 6 robots per row, found 5".into(),
            },
            shown("x.mcap"),
        ),
    ];
    let logs: Vec<(LogError, &str)> = logs.into_iter().map(|(e, s)| (e, leak(s))).collect();
    walk(
        "LogError",
        &logs,
        log_variant,
        &["Create", "Io", "Mcap", "Encode", "Closed", "Mismatch"],
    );
}

fn leak(s: String) -> &'static str {
    Box::leak(s.into_boxed_str())
}
