//! Monte-Carlo fault campaigns: many runs of one scenario, some fields set from a grid and
//! others drawn at random, simulated in parallel and summarised.
//!
//! # The spec file
//!
//! ```toml
//! name = "paper-faults"          # optional; default: the file's stem
//! description = "..."            # optional
//! base = "paper"                 # a built-in scenario, or a path to a scenario .toml
//!                                # (a relative path is resolved against the spec file's folder),
//!                                # or the scenario itself as a [base] table (below)
//! t_final_s = 60.0               # optional horizon override (it also clears the base's `steps`)
//! runs = 16                      # runs PER GRID CELL (default 1); `--runs N` overrides it
//! seed = 2024                    # master seed, 0 ..= 2^63-1 (default 0); `--seed S` overrides it
//! reseed_noise = true            # give every noise fault and the network a fresh seed in each run (default true)
//!
//! [[grid]]                       # grid factors: the cartesian product of their levels is the
//! path = "faults[0].slope_per_s" # set of cells
//! levels = [0.0, 0.2, 0.5]
//!
//! [[grid]]                       # a case factor: each level is a named case that removes
//! name = "variant"               # and sets several fields at once
//! cases = [
//!   { label = "no observer", remove = ["observer"] },
//!   { label = "observer f = 2", set = { "observer" = { gains = "fixed", f = 2.0 } } },
//!   { label = "weak k_p", set = { "control.k_p" = 0.2, "control.k_theta" = 0.5 } },
//! ]
//!
//! [[random]]                     # random factors: drawn in every run, in declaration order
//! path = "faults[1].amplitude"
//! uniform = { low = 1.0, high = 2.0 }      # or: normal = { mean = 1.5, std = 0.2 }
//! ```
//!
//! A *field path* names any field of the scenario file: table keys joined by `.`, list elements
//! by `[k]` (0-based): `control.k_p`, `observer.f`, `adaptive.mode`, `leaders[0].speed_mps`,
//! `robots[2].position_m[1]`, `faults[0].slope_per_s`. Paths are applied generically: the base
//! scenario is serialised to a JSON value, the path is set (a missing last key is added; a
//! missing table on the way is created, so `observer.f` on a scenario without observer turns
//! one on with defaults; a list index must exist), the value is read back as a
//! [`Scenario`](crate::scenario::Scenario) and validated with
//! [`Scenario::build`](crate::scenario::Scenario::build). Every level and a sample of every distribution are
//! validated before anything runs; an error names the spec field (`grid[0].levels[2]`) and the
//! path.
//!
//! # A base scenario inside the spec
//!
//! Instead of a name or a path, `base` may be the scenario itself: a `[base]` table holding a
//! scenario file's fields (`[base.control]`, `[[base.robots]]`, ...), anywhere in the spec (a
//! table may follow the `[[grid]]` entries). Errors name `base`, then the scenario's field
//! (`` field `base`: in the [base] table: field `control.k_p`: ... ``), as for a base file. The spec
//! then records `base` as [`INLINE_BASE`] (`"[base]"`); the spec hash covers the scenario in
//! either form. `fov show-campaign NAME` prints a shipped campaign whose base is a file this way,
//! so that the printed spec runs from any folder ([`shipped`]).
//!
//! # Case factors
//!
//! A grid factor is either a *path factor* (`path` and `levels`: each level is one value set at
//! the path) or a *case factor* (`name` and `cases`: each level is a [`Case`]); the two kinds mix
//! freely in one grid. A case has a `label` (required, non-empty, unique within its factor), a
//! `set` table of field path → value and a `remove` list of field paths, both optional (a case
//! with neither is the base scenario as it is). A run of the case first removes the `remove`
//! fields (a field the scenario does not have is left as it is; a misspelt field is an error;
//! a list entry cannot be removed: set the list), then sets the `set` paths, shorter paths first
//! (a table before the fields inside it), each as a path factor would. Paths in `set` are
//! quoted TOML keys (`{ "control.k_p" = 0.2 }`): an unquoted dotted key is a nested table, so
//! `{ control.k_p = 0.2 }` sets the whole `control` table to `{ k_p = 0.2 }`.
//!
//! The factor's `name` is its `runs.csv` column, holding the case's label, and its key in
//! `by_factor` and in each `by_cell` entry's `levels`, where the levels are the labels; it must
//! differ from every other column name. Grid factors apply in declaration order. The cases of
//! one factor never apply together, so they may touch the same fields; a field that one factor
//! touches (sets, removes, or a table around it) may not be touched by another grid or random
//! factor. A case setting `faults[k].seed` keeps that seed (as a path factor does); noise faults
//! of a list a case sets are reseeded like the base's. Every case is applied to the base
//! scenario and validated before the campaign starts; an error names the factor, the case and
//! the field (`grid[1].cases[0].set."sensing.model" (factor `variant`, case "relative")`):
//! the first step that cannot be applied, else the first step that alone makes the base
//! invalid, else the case as a whole. The cases, labels and names are part of the spec hash.
//!
//! # Runs, cells and random streams
//!
//! With C cells and `runs` = R there are N = R·C runs, numbered 0..N (0-based). Run i belongs
//! to cell `i mod C` (cells interleave, so any prefix of the runs, e.g. of an interrupted
//! campaign, is balanced over the cells; the cell number is mixed-radix over the grid factors in
//! declaration order, the last factor varying fastest) and is replicate `i div C` of it.
//! Raising `runs` therefore keeps every existing run unchanged: a campaign can be extended with
//! `--resume --runs R'`.
//!
//! Run i draws from its own ChaCha8 stream, `ChaCha8Rng::seed_from_u64(seed)` with
//! `set_stream(i)`, whatever the thread count and whichever other runs exist. From that stream
//! it takes, in this order: one `u64`, whose top 63 bits are the run's *derived seed* (the
//! `seed` column of `runs.csv`); then one uniform per `uniform` factor (`low + (high − low)·u`,
//! u in [0, 1)) and two per `normal` factor (Box–Muller: `mean + std·√(−2 ln(1−u₁))·cos(2πu₂)`),
//! in declaration order. With `reseed_noise`, the k-th noise fault of the scenario (k = 0, 1, ...
//! over `[[faults]]` with `signal = "noise"`, in file order) gets `seed = derived seed + k`,
//! unless a factor sets that fault's `seed` itself; a scenario with a `[network]` gets
//! `network.seed = derived seed` (its draws hash with domains of their own, apart from the noise
//! faults'), unless a factor sets `network.seed`, or a case sets a `network` table with a
//! `seed`. Grid levels are applied first, then the
//! random draws, then the noise seeds. `fov run` on the scenario so obtained reproduces the run
//! exactly (`--log-runs` writes it into each MCAP log).
//!
//! The plan is lazy: a run's inputs and scenario are produced from its index when a worker
//! takes it, so memory does not grow with the number of runs planned, only with the rows
//! finished. One invocation (one result: a shard, or a merge) holds at most [`MAX_RUNS`] rows;
//! a larger campaign is refused before anything runs (split it with `--shard`). Runs execute on
//! an explicit pool of `threads` workers (at most [`max_threads`]) that take the next run index
//! from a shared counter; each row is stored under its run's index and all statistics are
//! computed sequentially afterwards, so the rows are bit-identical for any thread count, shard
//! split or resume history (only the timing columns differ).
//!
//! # Outcomes of a run
//!
//! A run either keeps every desired edge inside its field of view up to its horizon
//! (*preserved*), loses one (`first_loss_t_s` says when), or *stops early* on a numerical
//! failure (a non-finite state, a singular solve). A stopped run is its own outcome: its row
//! has `stopped = 1` and `edges_kept = 0` (it did not reach the horizon, so nothing was
//! preserved), and every statistic counts it under `stopped`, never under `preserved`; the
//! preserved rate stays preserved / valid runs, so stopped runs count against it.
//!
//! A run whose scenario fails validation (a random draw outside its field's range, grid levels
//! the scenario refuses together) is *invalid*: it is not simulated, and its row has
//! `invalid = 1`, the validation message in `error` and empty metric cells. It counts in
//! `invalid` only: every rate is over the valid runs (preserved / (runs − invalid)), and so are
//! the cell extremes and detection figures. The campaign goes on.
//!
//! Each cell lists the distinct warnings building its runs gave ([`crate::scenario::Warning`],
//! the ones `fov run` prints), at most [`CELL_WARNINGS_PER_CODE`] texts per code. Before the
//! runs start, the workers are bounded by memory ([`memory_plan`]): as many as hold one run
//! each in what [`crate::memory`] finds available, and a run that alone does not fit is
//! refused. A spec whose top-level `t_final_s` and a factor both set the horizon (`t_final_s`
//! or `steps`) is refused.
//!
//! # Output folder
//!
//! - `runs.csv`: one row per run, sorted by run: `run`, `seed` (the derived seed above), each
//!   grid factor's level (column named by its path; a case factor's label, column named by its
//!   name), each random factor's drawn value, then
//!   `edges_kept` (0/1; 0 for a stopped run), `first_loss_t_s` (empty if no edge was lost
//!   before the end or the stop), `min_side_distance_m`, `max_e_tilde_m`,
//!   `max_estimate_error_m`, `lyapunov_increase_steps`, `cost_F_final`, `stopped` (0/1: the run
//!   ended early on a numerical failure) and `wall_s` (seconds spent on the run: the only
//!   timing column), the detector's columns ([`RESILIENCE_COLUMNS`]) when the base has a
//!   `[detector]`, and last `invalid` (0/1) and `error` ([`OUTCOME_COLUMNS`]; empty for a
//!   simulated run). A table without the last two (written by an earlier version) reads as
//!   one of valid runs. Numbers are printed in shortest round-trip form (Rust's `{:?}` of `f64`);
//!   a cell holding `,` or `"` is quoted as CSV (RFC 4180) requires.
//! - `summary.json`: the [`CampaignSummary`] object (`fov campaign --json`): `runs`,
//!   `preserved` (runs with every edge kept to the horizon), `preserved_rate` (null when there
//!   is no valid run), `preserved_wilson95` (Wilson score interval, z = 1.959963984540054),
//!   `stopped`, `invalid`, `table` (the CSV's path), `by_factor` (`{path: [{level, runs,
//!   preserved, stopped, preserved_rate, preserved_wilson95, invalid}, ...]}`, levels in the spec's order; the rate
//!   of a level without runs is null), `by_cell` (per grid cell, in cell order: `levels`
//!   (`{column: level or label}`), the same rate fields, `cell` (its number), and the cell's
//!   [`Extremes`]: `lost` (runs that lost an edge), `first_loss_t_s_median`, `_min`, `_max`
//!   over those runs, `min_side_distance_m_min`, `max_e_tilde_m_max`,
//!   `max_estimate_error_m_max`, `lyapunov_increase_steps_max`; non-finite values are skipped
//!   and a figure no run has is null; and `warnings`, `[{code, text}]`), `complete`,
//!   `interrupted` (the invocation was stopped by a signal before its last run), `total_runs`,
//!   `runs_per_cell`, `shard` (`[I, N]` or null), `seed`, `spec_hash`, `spec` (the spec's fields
//!   without the base scenario), and the timing fields `threads` (the workers used: fewer than
//!   asked when memory is short), `runs_simulated`, `wall_s`
//!   (wall-clock seconds of this invocation's simulations; summed over shards by a merge),
//!   `cpu_s` (sum of the rows' `wall_s`) and `runs_per_s` (= runs_simulated / wall_s).
//! - `campaign.toml`: the resolved spec (base scenario included), its hash and the shard, which
//!   `--resume` and `fov campaign-merge` check. The hash ([`CampaignSpec::hash_hex`]) is
//!   FNV-1a over the canonical JSON of the spec without `runs` (keys sorted, numbers in
//!   shortest round-trip form), so it does not depend on how TOML is formatted.
//! - `run-<i>.mcap`: replays of the runs given to `--log-runs`.
//!
//! `summary.json`, `campaign.toml` and the final `runs.csv` are replaced atomically (written
//! beside, synced, renamed). While a campaign runs, finished rows are appended to `runs.csv`
//! (the first at once, then about twice a second), so an interrupted campaign leaves usable
//! rows; the file is rewritten sorted at the end. A folder that already holds a campaign is
//! refused unless it is resumed ([`DirMode::Resume`]: same spec hash and shard; every kept row
//! is checked against the spec; a last line cut short by the interruption is dropped) or
//! replaced ([`DirMode::Overwrite`]).
//!
//! # Interruption
//!
//! [`CampaignOptions::interrupt`] stops a campaign cleanly: no new run starts, the run loop of
//! the runs in flight stops within a few hundred steps and their partial results are dropped
//! (they are unfinished, so `--resume` runs them again); every finished row is kept (and, in a
//! folder, written with a summary marked `complete = false, interrupted = true`), and the call
//! returns [`CampaignError::Interrupted`], which carries the partial result and the signal
//! ([`CampaignError::exit_status`]: 130 after SIGINT, 143 after SIGTERM).
//!
//! `--shard I/N` (I 0-based, 0 ≤ I < N) runs the runs with index ≡ I (mod N); [`merge`] joins
//! folders of the same campaign (hash and `runs`) whose shards are complete, disjoint and
//! together cover every run, and recomputes the statistics from the joined rows: the result
//! equals an unsharded run except for the timing columns and fields.
//!
//! # API
//!
//! [`CampaignSpec::from_toml_str`] / [`CampaignSpec::load`] read a spec; [`run_campaign`] runs it
//! in memory (no file system) and returns a [`CampaignResult`] (rows and summary);
//! [`write_outputs`] saves a result, [`run_in_dir`] runs with progressive writes and resume,
//! [`resume`] is its shorthand, [`read_outputs`] loads a folder, [`merge`] joins shard folders,
//! [`replay`] and [`write_run_logs`] re-run single runs with full recording.
//!
//! The module's parts, each using only those listed before it: this file (the error type,
//! [`CampaignResult`], the shared constants and shard arithmetic), `path` (field paths), `spec`
//! (the spec file, the options, loading the base scenario), `case` (case factors parsed), `plan` (runs from their index, and
//! [`CampaignSpec::from_toml_str`], which checks a spec by building its plan), `table`
//! (`runs.csv` and the typed columns), `stats` (Wilson intervals, rates, summaries), `exec` (the
//! workers, and every call into the run and log API), `store` (the output folder,
//! `campaign.toml`, resume), `merge`, and [`shipped`] (the campaigns shipped with fov, by name).

mod case;
mod exec;
mod merge;
mod path;
mod plan;
pub mod shipped;
mod spec;
mod stats;
mod store;
mod table;

pub use exec::{
    MemoryPlan, RowSink, memory_plan, replay, run_campaign, run_campaign_with, write_run_logs,
};
pub use merge::{merge, merge_csv};
pub use plan::RunInputs;
#[cfg(feature = "deploy")]
pub(crate) use spec::fnv1a;
pub use spec::{
    CampaignOptions, CampaignSpec, Case, GridFactor, INLINE_BASE, Normal, RandomFactor, Uniform,
    max_threads, parse_shard,
};
pub use stats::{
    CELL_WARNINGS_PER_CODE, CampaignSummary, CellStats, Extremes, FactorStats, LevelStats, Rate,
    TIMING_FIELDS, Timing, summarize, wilson95,
};
pub use store::{DirMode, check_spec_not_among, read_outputs, resume, run_in_dir, write_outputs};
pub use table::{Column, Resilience, RunMetrics, RunRow};

use serde_json::Value;
use std::path::{Path, PathBuf};

/// z for a two-sided 95 % interval.
pub const Z95: f64 = 1.959963984540054;
/// Largest master seed (seeds must survive TOML, whose integers are i64).
pub const MAX_SEED: u64 = i64::MAX as u64;
/// Most runs one invocation may hold in memory (the runs of a shard, or of a merge).
pub const MAX_RUNS: u64 = 10_000_000;
/// The per-run table.
pub const RUNS_CSV: &str = "runs.csv";
/// The summary object.
pub const SUMMARY_JSON: &str = "summary.json";
/// The resolved spec, its hash and the shard.
pub const SIDECAR_TOML: &str = "campaign.toml";
/// The metric columns of `runs.csv`, after the inputs.
/// Columns after `wall_s` when the base scenario has a `[detector]`: the formation error and the
/// detector's figures per run (`_detected`: the fraction of the injected faults of that kind some
/// alarm named, empty when none was injected; `_delay_s`: the largest delay among them, empty
/// when none was named).
pub const RESILIENCE_COLUMNS: [&str; 9] = [
    "max_formation_error_m",
    "alarms",
    "false_alarms",
    "sensor_detected",
    "sensor_delay_s",
    "actuator_detected",
    "actuator_delay_s",
    "camera_detected",
    "camera_delay_s",
];

/// The `runs.csv` metric columns after the inputs (every campaign).
pub const METRIC_COLUMNS: [&str; 9] = [
    "edges_kept",
    "first_loss_t_s",
    "min_side_distance_m",
    "max_e_tilde_m",
    "max_estimate_error_m",
    "lyapunov_increase_steps",
    "cost_F_final",
    "stopped",
    "wall_s",
];

/// The last two columns of `runs.csv` (after the metric and resilience columns, so that every
/// earlier column keeps its place): `invalid` (0/1: the run's scenario failed validation, so it
/// was not simulated) and `error` (the validation message of an invalid run, empty otherwise).
pub const OUTCOME_COLUMNS: [&str; 2] = ["invalid", "error"];

/// A campaign's rows (sorted by run) and summary.
#[derive(Debug, Clone)]
pub struct CampaignResult {
    /// The resolved spec (overrides applied).
    pub spec: CampaignSpec,
    /// The shard, if the result is one.
    pub shard: Option<(u64, u64)>,
    /// One row per run, sorted by run.
    pub rows: Vec<RunRow>,
    /// The statistics.
    pub summary: CampaignSummary,
}

/// A number in shortest round-trip form (Rust's `{:?}` of `f64`), as `runs.csv` writes it.
pub(super) fn fmt_f64(x: f64) -> String {
    format!("{x:?}")
}

/// A grid level as written in `runs.csv` (before CSV quoting): numbers in shortest round-trip
/// form, strings unquoted, other values as JSON.
pub fn level_text(v: &Value) -> String {
    match v {
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.to_string()
            } else if let Some(u) = n.as_u64() {
                u.to_string()
            } else {
                fmt_f64(n.as_f64().unwrap_or(f64::NAN))
            }
        }
        Value::String(s) if !s.chars().any(char::is_control) => s.clone(),
        Value::Bool(b) => b.to_string(),
        other => other.to_string(),
    }
}

// ------------------------------------------------------------------------------------------
// Errors

/// Why a campaign could not be read, run, resumed or merged. Every message names the file, the
/// spec field or the flag at fault.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The spec file could not be read (missing, a folder, too large, not UTF-8, a pipe that
    /// never ends, ...).
    #[error(transparent)]
    Input(#[from] crate::input::InputError),
    /// The spec is malformed or a field is invalid.
    #[error("{origin}: {message}")]
    Spec {
        /// Spec file (or `<text>`).
        origin: String,
        /// Which field, what was expected, what was found.
        message: String,
    },
    /// One run failed for a reason of its own: the simulation of a valid scenario failed or
    /// panicked (a bug), or a run asked to be replayed is invalid. (A run whose scenario fails
    /// validation during a campaign is a row, not an error: [`RunRow::invalid`].)
    #[error("{origin}: run {run}: {message}")]
    Run {
        /// Spec file.
        origin: String,
        /// Run index.
        run: u64,
        /// The scenario's complaint.
        message: String,
    },
    /// A command-line option (or its API counterpart) is invalid.
    #[error("{flag}: {message}")]
    Option {
        /// `--shard`, `--threads`, ...
        flag: String,
        /// What was expected and found.
        message: String,
    },
    /// A file or folder cannot be created, read or written.
    #[error("{}: cannot {action}: {cause}", path.display())]
    Io {
        /// Path.
        path: PathBuf,
        /// What was attempted.
        action: &'static str,
        /// Cause.
        cause: std::io::Error,
    },
    /// An output folder's contents are malformed or belong to another campaign.
    #[error("{}: {message}", path.display())]
    Data {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Shards that cannot be merged.
    #[error("{0}")]
    Merge(String),
    /// An MCAP replay log could not be written.
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    /// The campaign was interrupted (see [`CampaignOptions::interrupt`]) before its last run.
    /// `result` holds every finished row, with a summary marked incomplete (and, for
    /// [`run_in_dir`], already written into the folder).
    #[error(
        "interrupted by {}: {} of {} runs finished{}",
        crate::run::signal_name(*signal),
        result.rows.len(),
        expected,
        result.summary.table.as_deref().map(|t| format!(" and written to {t}; the others run with --resume")).unwrap_or_default()
    )]
    Interrupted {
        /// The signal number the [`crate::interrupt::Interrupt`] held.
        signal: i32,
        /// Runs the invocation (the shard) holds when complete.
        expected: u64,
        /// The finished rows and their (incomplete) summary.
        result: Box<CampaignResult>,
    },
}

impl CampaignError {
    /// For [`CampaignError::Interrupted`], the conventional exit status: 128 + the signal
    /// number (130 after SIGINT, 143 after SIGTERM); `None` for every other error.
    pub fn exit_status(&self) -> Option<u8> {
        match self {
            Self::Interrupted { signal, .. } => {
                Some(u8::try_from(128 + (*signal).clamp(1, 127)).unwrap_or(u8::MAX))
            }
            _ => None,
        }
    }
}

fn spec_err(origin: &str, message: impl Into<String>) -> CampaignError {
    CampaignError::Spec {
        origin: origin.to_string(),
        message: message.into(),
    }
}

fn option_err(flag: &str, message: impl Into<String>) -> CampaignError {
    CampaignError::Option {
        flag: flag.to_string(),
        message: message.into(),
    }
}

fn io_err(path: &Path, action: &'static str) -> impl FnOnce(std::io::Error) -> CampaignError {
    let path = path.to_path_buf();
    move |cause| CampaignError::Io {
        path,
        action,
        cause,
    }
}

fn data_err(path: &Path, message: impl Into<String>) -> CampaignError {
    CampaignError::Data {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// How many runs of a campaign of `total` runs shard `(i, n)` holds.
fn shard_len(total: u64, shard: Option<(u64, u64)>) -> u64 {
    let (i, n) = shard.unwrap_or((0, 1));
    if i >= total {
        0
    } else {
        (total - i - 1) / n + 1
    }
}

fn in_shard(run: u64, shard: Option<(u64, u64)>) -> bool {
    shard.is_none_or(|(i, n)| run % n == i)
}

/// `I/N` for a shard, `none` without one.
fn shard_text(shard: Option<(u64, u64)>) -> String {
    shard.map_or("none".to_string(), |(i, n)| format!("{i}/{n}"))
}
