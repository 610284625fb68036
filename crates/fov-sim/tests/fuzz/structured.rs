//! Structured random scenarios, through TOML and JSON

use crate::config;
use crate::contract::{Outcome, Tally, all_finite, check_json, check_toml};
use crate::scenario_gen::{doc, scenario_docs};
use crate::values::Chaos;
use fov_sim::scenario::Scenario;
use proptest::prelude::*;
use std::sync::Mutex;
use toml::Value;

pub(crate) const STRUCTURED_CASES: u32 = 4000;
pub(crate) const VALID_CASES: u32 = 1000;

#[test]
fn structured_scenarios_load_or_name_a_field() {
    let tally = Mutex::new(Tally::default());
    let mut runner = proptest::test_runner::TestRunner::new(config(STRUCTURED_CASES, "structured"));
    let result = runner.run(&scenario_docs(&[(0, 2), (1, 5), (2, 3)]), |doc| {
        let text = toml::to_string(&doc).map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let toml_out = check_toml(&text, "fuzz.toml")
            .map_err(|m| TestCaseError::fail(format!("{m}\n--- input ---\n{text}")))?;
        tally.lock().unwrap().add(toml_out);
        let json_scenario = check_json(&doc, "<json>")
            .map_err(|m| TestCaseError::fail(format!("JSON: {m}\n--- input ---\n{text}")))?;
        // Without non-finite numbers (which JSON cannot carry) the two forms agree.
        if all_finite(&Value::Table(doc.clone())) {
            let toml_scenario = Scenario::from_toml_str(&text, "fuzz.toml");
            prop_assert_eq!(
                toml_scenario.is_ok(),
                json_scenario.is_some(),
                "TOML ({:?}) and JSON disagree on\n{}\nTOML says: {:?}\nJSON says: {:?}",
                toml_out,
                text,
                toml_scenario.as_ref().err().map(|e| e.to_string()),
                Scenario::from_json_str(&serde_json::to_string(&doc).unwrap_or_default(), "<json>")
                    .err()
                    .map(|e| e.to_string())
            );
            if let (Ok(a), Some(b)) = (toml_scenario, json_scenario) {
                prop_assert_eq!(a, b, "TOML and JSON give different scenarios:\n{}", text);
            }
        }
        Ok(())
    });
    let tally = tally.into_inner().unwrap();
    eprintln!("structured scenarios: {:?}", tally.0);
    if let Err(e) = result {
        panic!("{e}");
    }
    // The generator must exercise both sides of the contract.
    for kind in ["parse", "invalid", "ran"] {
        assert!(
            tally.0.get(kind).copied().unwrap_or(0) > STRUCTURED_CASES / 50,
            "too few `{kind}` outcomes: {:?}",
            tally.0
        );
    }
}

/// Valid-by-construction scenarios (chaos 0) always load and run.
#[test]
fn valid_scenarios_always_build_and_run() {
    let mut runner = proptest::test_runner::TestRunner::new(config(VALID_CASES, "valid"));
    let result = runner.run(&scenario_docs(&[(0, 1)]), |doc| {
        let text = toml::to_string(&doc).map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let out = check_toml(&text, "valid.toml")
            .map_err(|m| TestCaseError::fail(format!("{m}\n--- input ---\n{text}")))?;
        prop_assert!(
            matches!(out, Outcome::Ran | Outcome::Stopped | Outcome::Design),
            "a valid scenario was refused ({:?}): {}\n{}",
            out,
            Scenario::from_toml_str(&text, "valid.toml")
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default(),
            text
        );
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

pub(crate) const HINF_CASES: u32 = 8;

/// Valid scenarios whose observer gains come from the H∞ design, with random (sometimes
/// invalid) design parameters: the design succeeds and the scenario runs, or the error names
/// `observer` (and the `observer.design_*` field at fault). Few cases: each design solves up to
/// 20 SDPs.
#[test]
fn hinf_observer_designs_build_or_name_the_observer() {
    let arms: Vec<_> = [2usize, 4, 6]
        .iter()
        .map(|&n| (1, doc(Chaos(0), n, n, true)))
        .collect();
    let tally = Mutex::new(Tally::default());
    let mut runner = proptest::test_runner::TestRunner::new(config(HINF_CASES, "hinf"));
    let result = runner.run(&proptest::strategy::Union::new_weighted(arms), |doc| {
        let text = toml::to_string(&doc).map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let out = check_toml(&text, "hinf.toml")
            .map_err(|m| TestCaseError::fail(format!("{m}\n--- input ---\n{text}")))?;
        if out == Outcome::Design {
            // `build` knows the scenario by its name, not by its file.
            let s = Scenario::from_toml_str(&text, "hinf.toml").expect("it validated once");
            let e = s.build().expect_err("the design failed once");
            let start = format!("{}: field `observer`: ", s.name);
            prop_assert!(e.to_string().starts_with(&start), "{}", e);
        }
        tally.lock().unwrap().add(out);
        Ok(())
    });
    eprintln!("H∞ scenarios: {:?}", tally.lock().unwrap().0);
    if let Err(e) = result {
        panic!("{e}");
    }
}
