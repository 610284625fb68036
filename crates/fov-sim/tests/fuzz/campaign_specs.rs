//! Campaign specs (parse, validate and plan only: no campaign runs)

use crate::config;
use crate::fields::{leading_field, names_a_line};
use crate::mutated::{apply, mutation};
use crate::scenario_gen::name;
use crate::values::{Chaos, boolean, float, garbage_value, integer, opt};
use crate::watchdog::{Watch, no_panic};
use fov_sim::campaign::{CampaignError, CampaignOptions, CampaignSpec};
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use toml::{Table, Value};

pub(crate) fn campaigns_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns")
}

/// The contract for one spec text: it loads (and its derived quantities are sane), or the
/// error is a spec error naming the spec field at fault, which exists in the text.
pub(crate) fn check_spec(text: &str, origin: &str) -> Result<bool, String> {
    let _watch = Watch::start(text);
    let doc = toml::from_str::<Table>(text).ok();
    let r = no_panic("CampaignSpec::from_toml_str", || {
        CampaignSpec::from_toml_str(text, origin, &campaigns_dir())
    })?;
    match r {
        Ok(spec) => {
            let doc = doc.ok_or("loaded a spec that is not a TOML table")?;
            no_panic("the spec's derived values", || -> Result<(), String> {
                let cells = spec.cells();
                let total = spec.total_runs();
                if cells == 0 || total < spec.runs || total > i64::MAX as u64 {
                    return Err(format!("cells {cells}, total runs {total}"));
                }
                let grid_len = doc
                    .get("grid")
                    .and_then(Value::as_array)
                    .map_or(0, Vec::len);
                if spec.grid.len() != grid_len {
                    return Err("grid factors lost".into());
                }
                if let Err(e) = spec.to_toml().and_then(|_| spec.hash_hex()) {
                    return Err(format!("the loaded spec cannot be saved: {e}"));
                }
                spec.echo();
                let zero = CampaignOptions {
                    runs: Some(0),
                    ..CampaignOptions::default()
                };
                match spec.resolved(&zero) {
                    Err(CampaignError::Option { flag, .. }) if flag == "--runs" => {}
                    other => return Err(format!("--runs 0 gave {other:?}")),
                }
                let seed = CampaignOptions {
                    seed: Some(u64::MAX),
                    ..CampaignOptions::default()
                };
                match spec.resolved(&seed) {
                    Err(CampaignError::Option { flag, .. }) if flag == "--seed" => {}
                    other => return Err(format!("--seed 2^64-1 gave {other:?}")),
                }
                Ok(())
            })??;
            Ok(true)
        }
        Err(CampaignError::Spec { origin: o, message }) => {
            if o != origin {
                return Err(format!("the error names origin `{o}`: {message}"));
            }
            spec_error_names_a_field(&message, doc.as_ref())?;
            Ok(false)
        }
        Err(e) => Err(format!("unexpected error kind: {e}")),
    }
}

/// A spec error names `field `top``, `grid[k]...`, `random[k]...`, `[[grid]]`, or a line.
pub(crate) fn spec_error_names_a_field(message: &str, doc: Option<&Table>) -> Result<(), String> {
    let count = |key: &str| {
        doc.and_then(|d| d.get(key))
            .and_then(Value::as_array)
            .map_or(0, Vec::len)
    };
    let index_of = |rest: &str| -> Option<usize> { rest.split(']').next()?.parse().ok() };
    if let Some(field) = leading_field(message) {
        let present = doc.is_some_and(|d| d.contains_key(field));
        if !present {
            return Err(format!(
                "names spec field `{field}`, which the spec does not have: {message}"
            ));
        }
        return Ok(());
    }
    for list in ["grid", "random"] {
        if let Some(rest) = message.strip_prefix(&format!("{list}[")) {
            let k = index_of(rest).ok_or_else(|| format!("bad index in: {message}"))?;
            if k >= count(list) {
                return Err(format!(
                    "names {list}[{k}], but the spec has {} {list} factors: {message}",
                    count(list)
                ));
            }
            if let Some(l) = rest.split_once("].levels[").and_then(|(_, r)| index_of(r)) {
                let levels = doc
                    .and_then(|d| d.get(list))
                    .and_then(Value::as_array)
                    .and_then(|a| a.get(k))
                    .and_then(|g| g.get("levels"))
                    .and_then(Value::as_array)
                    .map_or(0, Vec::len);
                if l >= levels {
                    return Err(format!("names level {l} of {levels}: {message}"));
                }
            }
            return Ok(());
        }
    }
    if message.starts_with("[[grid]]") || names_a_line(message) {
        return Ok(());
    }
    Err(format!("the spec error names no field: {message}"))
}

pub(crate) const SPEC_PATHS: &[&str] = &[
    "control.k_p",
    "control.k_theta",
    "control.edge_margin_m",
    "fov.range_m",
    "fov.half_aperture_deg",
    "potentials.lookahead_m",
    "potentials.sigma_sq_m2",
    "observer.f",
    "observer.drive_with_w",
    "network.loss",
    "network.delay_s",
    "network.rate_hz",
    "network.seed",
    "reaction.hold_s",
    "adaptive.mode",
    "adaptive.k_max",
    "adaptive.k_initial",
    "leaders[0].speed_mps",
    "leaders[0].velocity",
    "leaders[0].turns[0].end_s",
    "robots[0].position_m[1]",
    "robots[2].heading_rad",
    "robots[1].heading_deg",
    "faults[0].slope_per_s",
    "faults[1].amplitude",
    "faults[1].frequency_hz",
    "faults[0].std_dev",
    "faults[0].seed",
    "faults[0].robots[0]",
    "dt_s",
    "t_final_s",
    "steps",
    "max_steps",
    "integrator",
    "name",
    "description",
    "compat.spring_rest_length_m",
    "compat.leader_feedforward",
    "edges[0]",
    "edges[0][1]",
    "edges",
    "robots[9].position_m",
    "faults[7].value",
    "robots",
    // Not field paths, or not fields.
    "",
    "control.",
    ".k_p",
    "control..k_p",
    "faults[",
    "faults[x]",
    "faults[0",
    "faults[]",
    "faults[99999999999999999999999].value",
    "control.bogus",
    "robots[0].position_m[7]",
    "0abc",
    "a b",
    "control[0]",
    "robots.x",
    "é",
    "control.k_p.x",
];

/// A level value: numbers (some wild), words, booleans, lists, tables.
pub(crate) fn level() -> BoxedStrategy<Value> {
    const WORDS: &[&str] = &[
        "euler",
        "rk4",
        "paper",
        "off",
        "regularized",
        "x",
        "",
        "fixed",
        "matlab-cumulative",
    ];
    (
        0..10u32,
        float(Chaos(2), -2.0..5.0),
        prop::sample::select(WORDS),
        any::<bool>(),
        -3i64..30,
        garbage_value(),
    )
        .prop_map(|(r, f, w, b, i, g)| match r {
            0..=3 => f,
            4 => Value::String(w.into()),
            5 => Value::Boolean(b),
            6 | 7 => Value::Integer(i),
            8 => Value::Array(vec![f, Value::Integer(i)]),
            _ => g,
        })
        .boxed()
}

pub(crate) fn spec_doc() -> BoxedStrategy<Table> {
    const BASES: &[&str] = &[
        "paper",
        "paper-nominal",
        "paper-adaptive",
        "adaptive-diamond",
        "matlab-n5",
        "matlab-n4",
        "matlab-n3",
        "scenarios/paper-sensor-noise.toml",
        "../scenarios/paper.toml",
        "nope",
        "",
        "scenarios",
        "missing.toml",
        "../campaigns",
        "paper.toml",
    ];
    let c = Chaos(2);
    let grid = (
        prop::sample::select(SPEC_PATHS),
        prop::collection::vec(level(), 0..=4),
    )
        .prop_map(|(p, levels)| {
            let mut t = Table::new();
            t.insert("path".into(), Value::String(p.into()));
            t.insert("levels".into(), Value::Array(levels));
            Value::Table(t)
        });
    let dist = (0..10u32, float(c, -1.0..1.0), float(c, 0.0..2.0)).prop_map(|(r, a, b)| {
        let mut t = Table::new();
        let (ka, kb) = if r < 5 {
            ("low", "high")
        } else {
            ("mean", "std")
        };
        t.insert(ka.into(), a);
        if r != 4 {
            t.insert(kb.into(), b);
        }
        (
            if r < 5 { "uniform" } else { "normal" },
            Value::Table(t),
            r == 9,
        )
    });
    let random =
        (prop::sample::select(SPEC_PATHS), dist, 0..20u32).prop_map(|(p, (kind, d, both), r)| {
            let mut t = Table::new();
            t.insert("path".into(), Value::String(p.into()));
            if r > 0 {
                t.insert(kind.into(), d.clone());
            }
            if both {
                t.insert(
                    if kind == "uniform" {
                        "normal"
                    } else {
                        "uniform"
                    }
                    .into(),
                    d,
                );
            }
            Value::Table(t)
        });
    (
        prop::sample::select(BASES),
        opt(20, name(Chaos(1))),
        opt(50, float(c, 0.5..20.0)),
        opt(70, integer(c, 1..6i64)),
        opt(50, integer(c, 0..i64::MAX)),
        opt(20, boolean(c)),
        prop::collection::vec(grid, 0..=3),
        prop::collection::vec(random, 0..=3),
        opt(3, garbage_value()),
    )
        .prop_map(
            |(base, name, t_final, runs, seed, reseed, grid, random, bad_base)| {
                let mut t = Table::new();
                t.insert(
                    "base".into(),
                    bad_base.unwrap_or_else(|| Value::String(base.into())),
                );
                let fields = [
                    ("name", name),
                    ("t_final_s", t_final),
                    ("runs", runs),
                    ("seed", seed),
                    ("reseed_noise", reseed),
                ];
                for (k, v) in fields {
                    if let Some(v) = v {
                        t.insert(k.into(), v);
                    }
                }
                if !grid.is_empty() {
                    t.insert("grid".into(), Value::Array(grid));
                }
                if !random.is_empty() {
                    t.insert("random".into(), Value::Array(random));
                }
                t
            },
        )
        .boxed()
}

pub(crate) const SPEC_CASES: u32 = 1500;

#[test]
fn campaign_specs_load_or_name_a_spec_field() {
    let loaded = Mutex::new((0u32, 0u32));
    let mut runner = proptest::test_runner::TestRunner::new(config(SPEC_CASES, "campaign"));
    let result = runner.run(&spec_doc(), |doc| {
        let text = toml::to_string(&doc).map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let ok = check_spec(&text, "fuzz-spec.toml")
            .map_err(|m| TestCaseError::fail(format!("{m}\n--- input ---\n{text}")))?;
        let mut l = loaded.lock().unwrap();
        if ok {
            l.0 += 1
        } else {
            l.1 += 1
        }
        Ok(())
    });
    let (ok, refused) = loaded.into_inner().unwrap();
    eprintln!("campaign specs: {ok} loaded, {refused} refused");
    if let Err(e) = result {
        panic!("{e}");
    }
    assert!(
        ok > SPEC_CASES / 50 && refused > SPEC_CASES / 50,
        "{ok} loaded, {refused} refused"
    );
}

pub(crate) const SPEC_LINES: &[&str] = &[
    "runs = 0",
    "runs = -1",
    "runs = 9223372036854775807",
    "seed = -1",
    "seed = 9223372036854775807",
    "t_final_s = -1.0",
    "t_final_s = nan",
    "t_final_s = 1e300",
    "base = \"nope\"",
    "base = 1",
    "reseed_noise = 1",
    "bogus = true",
    "name = \"\"",
    "[[grid]]\npath = \"control.k_p\"\nlevels = [nan]",
    "[[grid]]\npath = \"control.k_p\"\nlevels = []",
    "[[grid]]\npath = \"faults[0].seed\"\nlevels = [-1, 1e300, \"x\"]",
    "[[grid]]\npath = \"robots\"\nlevels = [[]]",
    "[[grid]]\npath = \"steps\"\nlevels = [0, 1]",
    "[[grid]]\npath = \"dt_s\"\nlevels = [1e-300]",
    "[[grid]]\npath = \"x[\"\nlevels = [1]",
    "[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0]\nbogus = 1",
    "[[random]]\npath = \"control.k_p\"\nuniform = { low = 1.0, high = 0.0 }",
    "[[random]]\npath = \"control.k_p\"\nnormal = { mean = 1.0, std = -1.0 }",
    "[[random]]\npath = \"control.k_p\"\nnormal = { mean = 1.0, std = inf }",
    "[[random]]\npath = \"control.k_p\"",
    "[[random]]\npath = \"observer.f\"\nuniform = { low = 1.0, high = 2.0 }\nnormal = { mean = 1.0, std = 1.0 }",
    "[[random]]\npath = \"faults[0].amplitude\"\nuniform = { low = -1e308, high = 1e308 }",
];

pub(crate) const MUTATED_SPEC_CASES: u32 = 1000;

#[test]
fn mutated_campaign_specs_load_or_name_a_spec_field() {
    let specs: Vec<(String, String)> = ["leader-speed", "paper-faults", "sensor-noise"]
        .iter()
        .map(|n| {
            let path = campaigns_dir().join(format!("{n}.toml"));
            (
                format!("{n}.toml"),
                std::fs::read_to_string(path).expect("a shipped spec"),
            )
        })
        .collect();
    for (name, text) in &specs {
        assert_eq!(check_spec(text, name), Ok(true), "{name} loads as shipped");
    }
    let strategy = (
        0..specs.len(),
        prop::collection::vec(mutation(SPEC_LINES), 1..=3),
    );
    let loaded = Mutex::new((0u32, 0u32));
    let mut runner =
        proptest::test_runner::TestRunner::new(config(MUTATED_SPEC_CASES, "campaign-mutated"));
    let result = runner.run(&strategy, |(k, muts)| {
        let (name, original) = &specs[k];
        let mut text = original.clone();
        for m in &muts {
            text = apply(&text, m);
        }
        let ok = check_spec(&text, name).map_err(|m| {
            TestCaseError::fail(format!(
                "{m}\n--- mutations of {name}: {muts:?}\n--- input ---\n{text}"
            ))
        })?;
        let mut l = loaded.lock().unwrap();
        if ok {
            l.0 += 1
        } else {
            l.1 += 1
        }
        Ok(())
    });
    let (ok, refused) = loaded.into_inner().unwrap();
    eprintln!("mutated campaign specs: {ok} loaded, {refused} refused");
    if let Err(e) = result {
        panic!("{e}");
    }
    assert!(
        ok > MUTATED_SPEC_CASES / 50 && refused > MUTATED_SPEC_CASES / 50,
        "{ok} loaded, {refused} refused"
    );
}

/// Found by the fuzzing: a grid level `nan` had been read into a JSON value as `null`, which for
/// an optional field means "the default", so the spec loaded; then `to_toml` / `hash_hex`
/// (needed to write `campaign.toml`) failed with "cannot serialise the spec: unsupported unit
/// type". The level is refused, naming `grid[0].levels[0]`.
#[test]
fn campaign_nan_level_is_refused() {
    let text = "base = \"paper\"\n[[grid]]\npath = \"observer.f\"\nlevels = [nan, 2.0]\n";
    match CampaignSpec::from_toml_str(text, "nan.toml", &campaigns_dir()) {
        Err(e) => assert!(e.to_string().contains("grid[0].levels[0]"), "{e}"),
        Ok(spec) => panic!(
            "loaded, levels {:?}; saving it gives {:?}",
            spec.grid[0].levels,
            spec.hash_hex().err().map(|e| e.to_string())
        ),
    }
}
