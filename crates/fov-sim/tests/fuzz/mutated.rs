//! Mutated built-in files, and random `[formation]` sections

use crate::config;
use crate::contract::{Tally, check_toml};
use crate::mutations::{SCENARIO_LINES, apply, builtin_index, mutation};
use fov_sim::scenario::BUILTINS;
use proptest::prelude::*;
use std::sync::Mutex;

pub(crate) const MUTATED_CASES: u32 = 3000;
/// Cases of the formation property.
pub(crate) const FORMATION_CASES: u32 = 500;

#[test]
fn mutated_builtins_load_or_name_a_field() {
    let strategy = (
        builtin_index(),
        prop::collection::vec(mutation(SCENARIO_LINES), 1..=4),
    );
    let tally = Mutex::new(Tally::default());
    let mut runner = proptest::test_runner::TestRunner::new(config(MUTATED_CASES, "mutated"));
    let result = runner.run(&strategy, |(k, muts)| {
        let (name, original) = BUILTINS[k];
        let mut text = original.to_string();
        for m in &muts {
            text = apply(&text, m);
        }
        let origin = format!("{name}.toml");
        let out = check_toml(&text, &origin).map_err(|m| {
            TestCaseError::fail(format!(
                "{m}\n--- mutations of {name}: {muts:?}\n--- input ---\n{text}"
            ))
        })?;
        tally.lock().unwrap().add(out);
        Ok(())
    });
    let tally = tally.into_inner().unwrap();
    eprintln!("mutated built-ins: {:?}", tally.0);
    if let Err(e) = result {
        panic!("{e}");
    }
    for kind in ["parse", "invalid", "ran"] {
        assert!(
            tally.0.get(kind).copied().unwrap_or(0) > MUTATED_CASES / 50,
            "too few `{kind}` outcomes: {:?}",
            tally.0
        );
    }
}

/// Random `[formation]` sections (kinds, sizes, spacings, margins, rows, branching, leaders'
/// speeds, also beside `[[robots]]`): each loads, builds and runs its capped steps, or names a
/// field.
#[test]
fn formations_load_or_name_a_field() {
    let number = prop_oneof![
        Just("0.0".to_string()),
        Just("-1.0".to_string()),
        Just("nan".to_string()),
        Just("1e300".to_string()),
        (0.5f64..12.0).prop_map(|x| format!("{x:?}")),
    ];
    let count = prop_oneof![Just(0usize), 1usize..40, Just(20_000_000usize)];
    let strategy = (
        prop::sample::select(vec!["chain", "tree", "lattice", "ring"]),
        count.clone(),
        number.clone(),
        prop::option::of(count.clone()),
        prop::option::of(count),
        prop::option::of(number.clone()),
        prop::option::of(number),
        any::<bool>(),
        any::<bool>(),
    );
    let mut runner = proptest::test_runner::TestRunner::new(config(FORMATION_CASES, "formation"));
    let result = runner.run(
        &strategy,
        |(kind, robots, spacing, branching, rows, margin, speed, cross, with_robots)| {
            let mut text = format!(
                "name = \"f\"\nt_final_s = 0.05\n{}[formation]\nkind = \"{kind}\"\nrobots = {robots}\nspacing_m = {spacing}\ncross_links = {cross}\n",
                if with_robots { "edges = []\n[[robots]]\nposition_m = [0.0, 0.0]\n" } else { "" }
            );
            for (key, v) in [("branching", branching.map(|b| b.to_string())), ("rows", rows.map(|r| r.to_string())), ("margin_m", margin), ("leader_speed_mps", speed)] {
                if let Some(v) = v {
                    text.push_str(&format!("{key} = {v}\n"));
                }
            }
            check_toml(&text, "f.toml")
                .map(|_| ())
                .map_err(|m| TestCaseError::fail(format!("{m}\n--- input ---\n{text}")))
        },
    );
    if let Err(e) = result {
        panic!("{e}");
    }
}
