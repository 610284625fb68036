//! Campaign specs (parse, validate and plan only: no campaign runs)

use crate::config;
use crate::fields::{leading_field, names_a_line};
use crate::mutations::{apply, mutation};
use crate::spec_gen::{SPEC_LINES, campaigns_dir, spec_doc};
use crate::watchdog::{Watch, no_panic};
use fov_sim::campaign::{CampaignError, CampaignOptions, CampaignSpec};
use proptest::prelude::*;
use std::sync::Mutex;
use toml::{Table, Value};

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
