//! Fuzz tests of the scenario and campaign-spec front end: random and mutated inputs must
//! either load, build and run (with a short, capped step count) or be refused with an error
//! that names a field present in the input (or, for a syntax error, a line) — never panic,
//! never hang, never start a run longer than the file's step limit.
//!
//! Each property runs a fixed number of cases ([`ProptestConfig::cases`]); failing inputs are
//! saved by proptest under `proptest-regressions/` and replayed first on the next run.
//!
//! The exact regressions (`regressions`) pin individual inputs the fuzzing is built around. The
//! other modules: `watchdog` (hang and panic guards), `fields` (field paths in a parsed
//! document), `contract` (what every input must satisfy), `values`, `scenario_gen`,
//! `mutations` and `spec_gen` (generators, shared with the command-line fuzz of
//! `tests/cli_fuzz/`), and the properties `structured`, `mutated` and `campaign_specs`.

mod campaign_specs;
mod contract;
mod fields;
mod mutated;
mod mutations;
mod regressions;
mod scenario_gen;
mod spec_gen;
mod structured;
mod values;
mod watchdog;

use proptest::test_runner::{Config as ProptestConfig, FileFailurePersistence};
use std::time::Duration;

/// Steps actually simulated for a scenario that loads: enough to meet a non-finite state
/// (huge gains, positions or faults blow up within a few steps), short enough for CI.
pub(crate) const RUN_CAP: u64 = 12;

/// A case taking longer than this is a hang: the watchdog prints the input and aborts.
pub(crate) const HANG_LIMIT: Duration = Duration::from_secs(120);

/// The proptest configuration of a property: `cases` cases, failing seeds saved to
/// `proptest-regressions/fuzz-<name>.txt` (relative to this crate, where cargo runs its tests)
/// and replayed first on the next run.
pub(crate) fn config(cases: u32, name: &'static str) -> ProptestConfig {
    let file: &'static str =
        Box::leak(format!("proptest-regressions/fuzz-{name}.txt").into_boxed_str());
    ProptestConfig {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(file))),
        // Shrinking re-runs cases; bound it so a failure is reported in reasonable time.
        max_shrink_iters: 1024,
        max_shrink_time: 60_000,
        source_file: Some(file!()),
        ..ProptestConfig::default()
    }
}
