//! Monte-Carlo fault campaigns: many runs of one scenario, some fields set from a grid and
//! others drawn at random, simulated in parallel and summarised.
//!
//! # The spec file
//!
//! ```toml
//! name = "paper-faults"          # optional; default: the file's stem
//! description = "..."            # optional
//! base = "paper"                 # a built-in scenario, or a path to a scenario .toml
//!                                # (a relative path is resolved against the spec file's folder)
//! t_final_s = 60.0               # optional horizon override (it also clears the base's `steps`)
//! runs = 16                      # runs PER GRID CELL (default 1); `--runs N` overrides it
//! seed = 2024                    # master seed, 0 ..= 2^63-1 (default 0); `--seed S` overrides it
//! reseed_noise = true            # give every noise fault a fresh seed in each run (default true)
//!
//! [[grid]]                       # grid factors: the cartesian product of their levels is the
//! path = "faults[0].slope_per_s" # set of cells
//! levels = [0.0, 0.2, 0.5]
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
//! one on with defaults; a list index must exist), the value is read back as a [`Scenario`] and
//! validated with [`Scenario::build`]. Every level and a sample of every distribution are
//! validated before anything runs; an error names the spec field (`grid[0].levels[2]`) and the
//! path.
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
//! unless a factor sets that fault's `seed` itself. Grid levels are applied first, then the
//! random draws, then the noise seeds. `fov run` on the scenario so obtained reproduces the run
//! exactly (`--log-runs` writes it into each MCAP log).
//!
//! Runs execute with rayon on an explicit pool of `threads` threads; each result is stored at
//! its run's index and all statistics are computed sequentially afterwards, so the rows are
//! bit-identical for any thread count, shard split or resume history (only the timing columns
//! differ).
//!
//! # Output folder
//!
//! - `runs.csv`: one row per run, sorted by run: `run`, `seed` (the derived seed above), each
//!   grid factor's level (column named by its path), each random factor's drawn value, then
//!   `edges_kept` (0/1), `first_loss_t_s` (empty if no edge was lost), `min_side_distance_m`,
//!   `max_e_tilde_m`, `max_estimate_error_m`, `lyapunov_increase_steps`, `cost_F_final`,
//!   `stopped` (0/1: the run ended early on a numerical failure) and `wall_s` (seconds spent on
//!   the run: the only timing column). Numbers are printed in shortest round-trip form.
//! - `summary.json`: the [`CampaignSummary`] object (`fov campaign --json`): `runs`,
//!   `preserved` (runs with every edge kept), `preserved_rate`, `preserved_wilson95` (Wilson
//!   score interval, z = 1.959963984540054), `stopped`, `table` (the CSV's path), `by_factor`
//!   (`{path: [{level, runs, preserved, preserved_rate, preserved_wilson95}, ...]}`, levels in
//!   the spec's order), `by_cell` (the same per grid cell), `complete`, `total_runs`,
//!   `runs_per_cell`, `shard` (`[I, N]` or null), `seed`, `spec_hash`, `spec` (the spec's fields
//!   without the base scenario), and the timing fields `threads`, `runs_simulated`, `wall_s`
//!   (wall-clock seconds of this invocation's simulations; summed over shards by a merge),
//!   `cpu_s` (sum of the rows' `wall_s`) and `runs_per_s` (= runs_simulated / wall_s).
//! - `campaign.toml`: the resolved spec (base scenario included), its hash and the shard, which
//!   `--resume` and `fov campaign-merge` check; the hash covers everything except `runs`.
//! - `run-<i>.mcap`: replays of the runs given to `--log-runs`.
//!
//! While a campaign runs, finished rows are appended to `runs.csv` about twice a second, so an
//! interrupted campaign leaves usable rows; the file is rewritten sorted at the end. A folder
//! that already holds a campaign is refused unless it is resumed ([`DirMode::Resume`]: same
//! spec hash and shard; every kept row is checked against the spec; a last line cut short by
//! the interruption is dropped) or replaced ([`DirMode::Overwrite`]).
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

use crate::log::{McapStats, write_mcap};
use crate::run::{RunOptions, RunResult, Summary, run_built};
use crate::scenario::{BUILTINS, Scenario, ScenarioError, builtin_text};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize, Serializer};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// z for a two-sided 95 % interval.
pub const Z95: f64 = 1.959963984540054;
/// Largest master seed (seeds must survive TOML, whose integers are i64).
pub const MAX_SEED: u64 = i64::MAX as u64;
/// The per-run table.
pub const RUNS_CSV: &str = "runs.csv";
/// The summary object.
pub const SUMMARY_JSON: &str = "summary.json";
/// The resolved spec, its hash and the shard.
pub const SIDECAR_TOML: &str = "campaign.toml";
/// The metric columns of `runs.csv`, after the inputs.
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

// ------------------------------------------------------------------------------------------
// Errors

/// Why a campaign could not be read, run, resumed or merged. Every message names the file, the
/// spec field or the flag at fault.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The spec file cannot be read.
    #[error("{path}: cannot read the campaign file: {source}")]
    Read {
        /// Path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The spec is malformed or a field is invalid.
    #[error("{origin}: {message}")]
    Spec {
        /// Spec file (or `<text>`).
        origin: String,
        /// Which field, what was expected, what was found.
        message: String,
    },
    /// One run's scenario is invalid (e.g. a random draw outside a field's range).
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
    #[error("{}: cannot {action}: {source}", path.display())]
    Io {
        /// Path.
        path: PathBuf,
        /// What was attempted.
        action: &'static str,
        /// Cause.
        source: std::io::Error,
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
}

fn spec_err(origin: &str, message: impl Into<String>) -> CampaignError {
    CampaignError::Spec {
        origin: origin.to_string(),
        message: message.into(),
    }
}

fn io_err(path: &Path, action: &'static str) -> impl FnOnce(std::io::Error) -> CampaignError {
    let path = path.to_path_buf();
    move |source| CampaignError::Io {
        path,
        action,
        source,
    }
}

fn data_err(path: &Path, message: impl Into<String>) -> CampaignError {
    CampaignError::Data {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// A scenario error without its `origin:` prefix (the campaign error adds its own context).
fn scenario_text(e: &ScenarioError) -> String {
    match e {
        ScenarioError::Invalid { error, .. } => error.to_string(),
        ScenarioError::Design { message, .. } => format!("observer gain design failed: {message}"),
        other => other.to_string(),
    }
}

// ------------------------------------------------------------------------------------------
// The spec

/// `[[grid]]`: a field path and its levels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridFactor {
    /// Field path in the scenario, e.g. `faults[0].slope_per_s`.
    pub path: String,
    /// Values the field takes (numbers, strings, booleans, lists or tables).
    pub levels: Vec<Value>,
}

/// `uniform = { low, high }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Uniform {
    /// Lower end.
    pub low: f64,
    /// Upper end.
    pub high: f64,
}

/// `normal = { mean, std }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normal {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
}

/// `[[random]]`: a field path and its distribution (give exactly one of `uniform`, `normal`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomFactor {
    /// Field path in the scenario.
    pub path: String,
    /// Uniform on [low, high).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uniform: Option<Uniform>,
    /// Normal (Box–Muller).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<Normal>,
}

impl RandomFactor {
    /// Draws one value from `rng` (one uniform for `uniform`, two for `normal`).
    fn draw(&self, rng: &mut ChaCha8Rng) -> f64 {
        if let Some(u) = self.uniform {
            let x: f64 = rng.random();
            u.low + (u.high - u.low) * x
        } else if let Some(n) = self.normal {
            let u1 = 1.0 - rng.random::<f64>();
            let u2: f64 = rng.random();
            n.mean + n.std * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        } else {
            f64::NAN
        }
    }

    /// A representative value (for validation before the campaign).
    fn sample(&self) -> f64 {
        match (self.uniform, self.normal) {
            (Some(u), _) => u.low,
            (_, Some(n)) => n.mean,
            _ => f64::NAN,
        }
    }
}

fn one() -> u64 {
    1
}
fn yes() -> bool {
    true
}

/// The spec file as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    name: Option<String>,
    #[serde(default)]
    description: String,
    base: String,
    t_final_s: Option<f64>,
    #[serde(default = "one")]
    runs: u64,
    #[serde(default)]
    seed: u64,
    #[serde(default = "yes")]
    reseed_noise: bool,
    #[serde(default)]
    grid: Vec<GridFactor>,
    #[serde(default)]
    random: Vec<RandomFactor>,
}

/// A resolved campaign spec: the file's fields plus the base scenario it names. Equality
/// ignores `origin`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignSpec {
    /// Campaign name (default: the spec file's stem).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The base scenario as written in the spec (built-in name or path).
    pub base: String,
    /// Horizon override (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_final_s: Option<f64>,
    /// Runs per grid cell.
    pub runs: u64,
    /// Master seed.
    pub seed: u64,
    /// Give every noise fault a fresh seed in each run.
    pub reseed_noise: bool,
    /// Grid factors.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub grid: Vec<GridFactor>,
    /// Random factors.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub random: Vec<RandomFactor>,
    /// The base scenario (before the `t_final_s` override).
    pub scenario: Scenario,
    /// Where the spec came from, for error messages (not part of the spec).
    #[serde(skip)]
    pub origin: String,
}

impl PartialEq for CampaignSpec {
    fn eq(&self, o: &Self) -> bool {
        self.name == o.name
            && self.description == o.description
            && self.base == o.base
            && self.t_final_s == o.t_final_s
            && self.runs == o.runs
            && self.seed == o.seed
            && self.reseed_noise == o.reseed_noise
            && self.grid == o.grid
            && self.random == o.random
            && self.scenario == o.scenario
    }
}

impl CampaignSpec {
    /// Parses a spec. `origin` names the file in errors (and gives the default name);
    /// `base_dir` resolves a relative `base` path.
    pub fn from_toml_str(text: &str, origin: &str, base_dir: &Path) -> Result<Self, CampaignError> {
        let file: SpecFile = toml::from_str(text)
            .map_err(|e| spec_err(origin, e.to_string().trim_end().replace('\n', "\n  ")))?;
        let scenario = load_base(&file.base, origin, base_dir)?;
        let name = file.name.unwrap_or_else(|| {
            Path::new(origin)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .filter(|s| !s.is_empty() && !s.starts_with('<'))
                .unwrap_or_else(|| "campaign".into())
        });
        let spec = Self {
            name,
            description: file.description,
            base: file.base,
            t_final_s: file.t_final_s,
            runs: file.runs,
            seed: file.seed,
            reseed_noise: file.reseed_noise,
            grid: file.grid,
            random: file.random,
            scenario,
            origin: origin.to_string(),
        };
        Plan::new(&spec)?;
        Ok(spec)
    }

    /// Reads a spec file (a relative `base` is resolved against its folder).
    pub fn load(path: &Path) -> Result<Self, CampaignError> {
        let text = std::fs::read_to_string(path).map_err(|source| CampaignError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
        Self::from_toml_str(
            &text,
            &path.display().to_string(),
            dir.unwrap_or(Path::new(".")),
        )
    }

    /// The spec with `--runs` / `--seed` applied.
    pub fn resolved(&self, opts: &CampaignOptions) -> Result<Self, CampaignError> {
        let mut s = self.clone();
        if let Some(r) = opts.runs {
            if r == 0 {
                return Err(CampaignError::Option {
                    flag: "--runs".into(),
                    message: "expected at least 1 run per cell, found 0".into(),
                });
            }
            s.runs = r;
        }
        if let Some(seed) = opts.seed {
            if seed > MAX_SEED {
                return Err(CampaignError::Option {
                    flag: "--seed".into(),
                    message: format!("expected a seed between 0 and {MAX_SEED}, found {seed}"),
                });
            }
            s.seed = seed;
        }
        Ok(s)
    }

    /// Number of grid cells (1 without grid factors).
    pub fn cells(&self) -> u64 {
        self.grid
            .iter()
            .map(|g| g.levels.len() as u64)
            .fold(1u64, |a, b| a.saturating_mul(b))
    }

    /// Total number of runs: `runs` × cells.
    pub fn total_runs(&self) -> u64 {
        self.runs.saturating_mul(self.cells())
    }

    /// The spec as TOML (what `campaign.toml` stores under `[spec]`).
    pub fn to_toml(&self) -> Result<String, CampaignError> {
        toml::to_string(self)
            .map_err(|e| spec_err(&self.origin, format!("cannot serialise the spec: {e}")))
    }

    /// FNV-1a hash (hex) of the spec without `runs`: equal hashes mean the same campaign, up to
    /// its length.
    pub fn hash_hex(&self) -> Result<String, CampaignError> {
        let mut s = self.clone();
        s.runs = 0;
        let text = s.to_toml()?;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in text.bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        Ok(format!("{h:016x}"))
    }

    /// The spec's fields without the base scenario (echoed in the summary).
    pub fn echo(&self) -> Value {
        let mut v = serde_json::to_value(self).unwrap_or(Value::Null);
        if let Value::Object(m) = &mut v {
            m.remove("scenario");
        }
        v
    }
}

fn load_base(base: &str, origin: &str, base_dir: &Path) -> Result<Scenario, CampaignError> {
    let wrap = |e: ScenarioError| spec_err(origin, format!("field `base` (`{base}`): {e}"));
    if builtin_text(base).is_some() {
        return Scenario::builtin(base).map_err(wrap);
    }
    let path = base_dir.join(base);
    if !path.is_file() {
        return Err(spec_err(
            origin,
            format!(
                "field `base`: expected a built-in scenario ({}) or a path to a scenario .toml, found `{base}` (no file {})",
                BUILTINS.iter().map(|b| b.0).collect::<Vec<_>>().join(", "),
                path.display()
            ),
        ));
    }
    let text = std::fs::read_to_string(&path).map_err(|source| CampaignError::Read {
        path: path.display().to_string(),
        source,
    })?;
    Scenario::from_toml_str(&text, &path.display().to_string()).map_err(wrap)
}

/// Overrides of a spec's fields, and how to run it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CampaignOptions {
    /// Runs per grid cell (overrides `runs`).
    pub runs: Option<u64>,
    /// Worker threads (default: rayon's, i.e. `RAYON_NUM_THREADS` or the number of CPUs).
    pub threads: Option<usize>,
    /// Master seed (overrides `seed`).
    pub seed: Option<u64>,
    /// `(I, N)`: run only the runs with index ≡ I (mod N), 0 ≤ I < N.
    pub shard: Option<(u64, u64)>,
}

/// Parses `--shard I/N` (I is 0-based: 0 ≤ I < N).
pub fn parse_shard(text: &str) -> Result<(u64, u64), CampaignError> {
    let bad = |why: &str| CampaignError::Option {
        flag: "--shard".into(),
        message: format!(
            "expected I/N with 0 <= I < N (I is 0-based, e.g. 0/4), found `{text}`{why}"
        ),
    };
    let (i, n) = text.split_once('/').ok_or_else(|| bad(""))?;
    let i: u64 = i.trim().parse().map_err(|_| bad(""))?;
    let n: u64 = n.trim().parse().map_err(|_| bad(""))?;
    check_shard(Some((i, n))).map_err(|_| {
        bad(if n == 0 {
            ": N must be at least 1"
        } else {
            ": I must be below N"
        })
    })?;
    Ok((i, n))
}

fn check_shard(shard: Option<(u64, u64)>) -> Result<Option<(u64, u64)>, CampaignError> {
    match shard {
        Some((i, n)) if n == 0 || i >= n => Err(CampaignError::Option {
            flag: "--shard".into(),
            message: format!("expected I/N with 0 <= I < N (I is 0-based), found `{i}/{n}`"),
        }),
        s => Ok(s),
    }
}

fn in_shard(run: u64, shard: Option<(u64, u64)>) -> bool {
    shard.is_none_or(|(i, n)| run % n == i)
}

// ------------------------------------------------------------------------------------------
// Field paths

#[derive(Debug, Clone, PartialEq, Eq)]
enum Seg {
    Key(String),
    Index(usize),
}

fn parse_path(path: &str) -> Result<Vec<Seg>, String> {
    let bad = |why: &str| {
        format!("expected a field path like `faults[0].slope_per_s`, found `{path}` ({why})")
    };
    let b = path.as_bytes();
    let mut segs = Vec::new();
    let mut k = 0;
    let ident = |k: &mut usize| -> Option<String> {
        let start = *k;
        while *k < b.len() && (b[*k].is_ascii_alphanumeric() || b[*k] == b'_') {
            *k += 1;
        }
        (*k > start && !b[start].is_ascii_digit()).then(|| path[start..*k].to_string())
    };
    segs.push(Seg::Key(
        ident(&mut k).ok_or_else(|| bad("it must start with a field name"))?,
    ));
    while k < b.len() {
        match b[k] {
            b'.' => {
                k += 1;
                segs.push(Seg::Key(
                    ident(&mut k).ok_or_else(|| bad("a field name must follow `.`"))?,
                ));
            }
            b'[' => {
                k += 1;
                let start = k;
                while k < b.len() && b[k].is_ascii_digit() {
                    k += 1;
                }
                if k == start || k >= b.len() || b[k] != b']' {
                    return Err(bad("`[` must be followed by an index and `]`"));
                }
                let idx = path[start..k].parse().map_err(|_| bad("index too large"))?;
                k += 1;
                segs.push(Seg::Index(idx));
            }
            _ => return Err(bad("unexpected character")),
        }
    }
    Ok(segs)
}

fn path_text(segs: &[Seg]) -> String {
    let mut s = String::new();
    for (k, seg) in segs.iter().enumerate() {
        match seg {
            Seg::Key(name) if k == 0 => s.push_str(name),
            Seg::Key(name) => {
                s.push('.');
                s.push_str(name);
            }
            Seg::Index(i) => {
                let _ = write!(s, "[{i}]");
            }
        }
    }
    s
}

/// Sets `segs` in `root` to `new`. Missing tables are created and a missing last key added; list
/// indices must exist.
fn set_path(root: &mut Value, segs: &[Seg], new: Value) -> Result<(), String> {
    let mut cur = root;
    for (k, seg) in segs.iter().enumerate() {
        let last = k + 1 == segs.len();
        let here = path_text(&segs[..k]);
        match seg {
            Seg::Key(name) => {
                let Value::Object(obj) = cur else {
                    return Err(format!("`{here}` is not a table"));
                };
                if last {
                    obj.insert(name.clone(), new);
                    return Ok(());
                }
                let missing = obj.get(name).is_none_or(Value::is_null);
                if missing {
                    if matches!(segs[k + 1], Seg::Index(_)) {
                        return Err(format!(
                            "the base scenario has no `{}` list",
                            path_text(&segs[..=k])
                        ));
                    }
                    obj.insert(name.clone(), Value::Object(serde_json::Map::new()));
                }
                cur = obj.get_mut(name).expect("present");
            }
            Seg::Index(i) => {
                let Value::Array(arr) = cur else {
                    return Err(format!("`{here}` is not a list"));
                };
                let len = arr.len();
                let Some(slot) = arr.get_mut(*i) else {
                    return Err(format!(
                        "`{here}` has {len} entr{} in the base scenario, so index {i} does not exist",
                        if len == 1 { "y" } else { "ies" }
                    ));
                };
                if last {
                    *slot = new;
                    return Ok(());
                }
                cur = slot;
            }
        }
    }
    Ok(())
}

fn number(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

// ------------------------------------------------------------------------------------------
// The plan: a validated spec, ready to produce each run's scenario

struct Plan<'a> {
    spec: &'a CampaignSpec,
    base: Value,
    grid: Vec<Vec<Seg>>,
    random: Vec<Vec<Seg>>,
    radix: Vec<u64>,
    cells: u64,
    total: u64,
    /// Fault indices whose `seed` a factor sets explicitly.
    explicit_seeds: BTreeSet<usize>,
}

impl<'a> Plan<'a> {
    fn new(spec: &'a CampaignSpec) -> Result<Self, CampaignError> {
        let origin = spec.origin.as_str();
        if spec.runs == 0 {
            return Err(spec_err(
                origin,
                "field `runs`: expected at least 1 run per cell, found 0",
            ));
        }
        if spec.seed > MAX_SEED {
            return Err(spec_err(
                origin,
                format!(
                    "field `seed`: expected a seed between 0 and {MAX_SEED}, found {}",
                    spec.seed
                ),
            ));
        }
        let mut scenario = spec.scenario.clone();
        if let Some(t) = spec.t_final_s {
            if !(t.is_finite() && t > 0.0) {
                return Err(spec_err(
                    origin,
                    format!("field `t_final_s`: expected a positive number of seconds, found {t}"),
                ));
            }
            scenario.t_final_s = t;
            scenario.steps = None;
        }
        let base = serde_json::to_value(&scenario)
            .map_err(|e| spec_err(origin, format!("cannot convert the base scenario: {e}")))?;
        let mut all: Vec<(String, Vec<Seg>)> = Vec::new();
        let mut grid = Vec::new();
        for (k, g) in spec.grid.iter().enumerate() {
            let segs = parse_path(&g.path)
                .map_err(|m| spec_err(origin, format!("grid[{k}].path: {m}")))?;
            if g.levels.is_empty() {
                return Err(spec_err(
                    origin,
                    format!(
                        "grid[{k}].levels: expected at least one level for `{}`, found []",
                        g.path
                    ),
                ));
            }
            all.push((format!("grid[{k}].path"), segs.clone()));
            grid.push(segs);
        }
        let mut random = Vec::new();
        for (k, r) in spec.random.iter().enumerate() {
            let field = format!("random[{k}]");
            let segs =
                parse_path(&r.path).map_err(|m| spec_err(origin, format!("{field}.path: {m}")))?;
            match (r.uniform, r.normal) {
                (Some(u), None) => {
                    if !(u.low.is_finite() && u.high.is_finite() && u.low <= u.high) {
                        return Err(spec_err(
                            origin,
                            format!(
                                "{field}.uniform: expected finite low <= high, found low = {}, high = {}",
                                u.low, u.high
                            ),
                        ));
                    }
                }
                (None, Some(n)) => {
                    if !(n.mean.is_finite() && n.std.is_finite() && n.std >= 0.0) {
                        return Err(spec_err(
                            origin,
                            format!(
                                "{field}.normal: expected a finite mean and std >= 0, found mean = {}, std = {}",
                                n.mean, n.std
                            ),
                        ));
                    }
                }
                (u, _) => {
                    return Err(spec_err(
                        origin,
                        format!(
                            "{field}: expected exactly one distribution, `uniform = {{ low, high }}` or `normal = {{ mean, std }}`, found {}",
                            if u.is_some() { "both" } else { "none" }
                        ),
                    ));
                }
            }
            all.push((format!("{field}.path"), segs.clone()));
            random.push(segs);
        }
        for a in 0..all.len() {
            for b in 0..a {
                let (sa, sb) = (&all[a].1, &all[b].1);
                let n = sa.len().min(sb.len());
                if sa[..n] == sb[..n] {
                    return Err(spec_err(
                        origin,
                        format!(
                            "{} (`{}`) overlaps {} (`{}`): each field may be set by one factor only",
                            all[a].0,
                            path_text(sa),
                            all[b].0,
                            path_text(sb)
                        ),
                    ));
                }
            }
        }
        let explicit_seeds = all
            .iter()
            .filter_map(|(_, s)| match s.as_slice() {
                [Seg::Key(f), Seg::Index(i), Seg::Key(k)] if f == "faults" && k == "seed" => {
                    Some(*i)
                }
                _ => None,
            })
            .collect();
        let radix: Vec<u64> = spec.grid.iter().map(|g| g.levels.len() as u64).collect();
        let cells = radix
            .iter()
            .try_fold(1u64, |a, &b| a.checked_mul(b))
            .ok_or_else(|| spec_err(origin, "[[grid]]: too many cells"))?;
        let total = spec
            .runs
            .checked_mul(cells)
            .filter(|&t| t <= MAX_SEED)
            .ok_or_else(|| spec_err(origin, "field `runs`: runs × cells is too large"))?;
        let plan = Self {
            spec,
            base,
            grid,
            random,
            radix,
            cells,
            total,
            explicit_seeds,
        };
        // Validate every level and a sample of every distribution, one factor at a time.
        for (k, g) in spec.grid.iter().enumerate() {
            for (l, level) in g.levels.iter().enumerate() {
                plan.try_value(&plan.grid[k], level.clone()).map_err(|m| {
                    spec_err(
                        origin,
                        format!(
                            "grid[{k}].levels[{l}]: `{}` = {}: {m}",
                            g.path,
                            level_text(level)
                        ),
                    )
                })?;
            }
        }
        for (k, r) in spec.random.iter().enumerate() {
            let x = r.sample();
            plan.try_value(&plan.random[k], number(x))
                .map_err(|m| spec_err(origin, format!("random[{k}]: `{}` = {x:?}: {m}", r.path)))?;
        }
        Ok(plan)
    }

    fn try_value(&self, segs: &[Seg], v: Value) -> Result<(), String> {
        let mut value = self.base.clone();
        set_path(&mut value, segs, v)?;
        let s: Scenario = serde_json::from_value(value).map_err(|e| e.to_string())?;
        s.build().map(|_| ()).map_err(|e| scenario_text(&e))
    }

    fn levels_of(&self, run: u64) -> Vec<usize> {
        let mut c = run % self.cells;
        let mut idx = vec![0; self.radix.len()];
        for f in (0..self.radix.len()).rev() {
            idx[f] = (c % self.radix[f]) as usize;
            c /= self.radix[f];
        }
        idx
    }

    fn inputs(&self, run: u64) -> RunInputs {
        let mut rng = ChaCha8Rng::seed_from_u64(self.spec.seed);
        rng.set_stream(run);
        let seed = rng.next_u64() >> 1;
        let draws = self.spec.random.iter().map(|r| r.draw(&mut rng)).collect();
        RunInputs {
            run,
            seed,
            levels: self.levels_of(run),
            draws,
        }
    }

    fn scenario(&self, inp: &RunInputs) -> Result<Scenario, CampaignError> {
        let err = |message: String| CampaignError::Run {
            origin: self.spec.origin.clone(),
            run: inp.run,
            message,
        };
        let mut v = self.base.clone();
        let mut what = Vec::new();
        for (k, g) in self.spec.grid.iter().enumerate() {
            let level = g.levels[inp.levels[k]].clone();
            what.push(format!("{} = {}", g.path, level_text(&level)));
            set_path(&mut v, &self.grid[k], level)
                .map_err(|m| err(format!("grid[{k}] `{}`: {m}", g.path)))?;
        }
        for (k, r) in self.spec.random.iter().enumerate() {
            let x = inp.draws[k];
            what.push(format!("{} = {x:?}", r.path));
            set_path(&mut v, &self.random[k], number(x))
                .map_err(|m| err(format!("random[{k}] `{}`: {m}", r.path)))?;
        }
        if self.spec.reseed_noise
            && let Some(Value::Array(faults)) = v.get_mut("faults")
        {
            let mut k = 0u64;
            for (fi, f) in faults.iter_mut().enumerate() {
                if f.get("signal").and_then(Value::as_str) == Some("noise") {
                    if !self.explicit_seeds.contains(&fi)
                        && let Value::Object(obj) = f
                    {
                        obj.insert(
                            "seed".into(),
                            Value::from(inp.seed.wrapping_add(k) & MAX_SEED),
                        );
                    }
                    k += 1;
                }
            }
        }
        let mut s: Scenario =
            serde_json::from_value(v).map_err(|e| err(format!("{} ({})", e, what.join(", "))))?;
        s.description = format!(
            "campaign `{}` run {} (master seed {}, stream {}, derived seed {}){}{}",
            self.spec.name,
            inp.run,
            self.spec.seed,
            inp.run,
            inp.seed,
            if what.is_empty() { "" } else { ": " },
            what.join(", ")
        );
        Ok(s)
    }

    fn simulate(
        &self,
        run: u64,
        record_every: u64,
    ) -> Result<(RunInputs, Scenario, RunResult, f64), CampaignError> {
        let t0 = Instant::now();
        let inputs = self.inputs(run);
        let scenario = self.scenario(&inputs)?;
        let built = scenario.build().map_err(|e| CampaignError::Run {
            origin: self.spec.origin.clone(),
            run,
            message: format!("{} ({})", scenario_text(&e), scenario.description),
        })?;
        let result = run_built(&built, &RunOptions::every(record_every), &mut [])
            .expect("a run without outputs cannot fail");
        Ok((inputs, scenario, result, t0.elapsed().as_secs_f64()))
    }

    fn row(&self, run: u64) -> Result<RunRow, CampaignError> {
        let (inputs, _, result, wall_s) = self.simulate(run, 0)?;
        Ok(RunRow {
            run,
            seed: inputs.seed,
            levels: inputs.levels,
            draws: inputs.draws,
            metrics: RunMetrics::from_summary(&result.summary),
            wall_s,
        })
    }
}

/// What a run takes from its stream and its cell.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInputs {
    /// Run index (= ChaCha stream).
    pub run: u64,
    /// Derived seed (top 63 bits of the stream's first `u64`).
    pub seed: u64,
    /// Level index of each grid factor.
    pub levels: Vec<usize>,
    /// Drawn value of each random factor.
    pub draws: Vec<f64>,
}

/// The metrics of one run (the `runs.csv` columns after the inputs, timing excluded).
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_snake_case)]
pub struct RunMetrics {
    /// Every desired edge stayed inside its FOV for the whole run.
    pub edges_kept: bool,
    /// Time of the first edge loss.
    pub first_loss_t_s: Option<f64>,
    /// Smallest side distance over the run (m).
    pub min_side_distance_m: f64,
    /// max ‖ẽ_i‖ (m).
    pub max_e_tilde_m: f64,
    /// max ‖p_i − p̄_i‖ (m).
    pub max_estimate_error_m: f64,
    /// Steps where the Lyapunov argument fails.
    pub lyapunov_increase_steps: u64,
    /// F at the end.
    pub cost_F_final: f64,
    /// The run ended early on a numerical failure.
    pub stopped: bool,
}

impl RunMetrics {
    /// From a run summary.
    pub fn from_summary(s: &Summary) -> Self {
        Self {
            edges_kept: s.edges_kept,
            first_loss_t_s: s.first_edge_loss.as_ref().map(|l| l.t_s),
            min_side_distance_m: s.min_side_distance_m,
            max_e_tilde_m: s.max_e_tilde_m,
            max_estimate_error_m: s.max_estimate_error_m,
            lyapunov_increase_steps: s.lyapunov_increase_steps,
            cost_F_final: s.cost_F_final,
            stopped: s.stopped.is_some(),
        }
    }

    /// The metric cells as written in `runs.csv` (bitwise: shortest round-trip form).
    pub fn cells(&self) -> [String; 8] {
        [
            bit(self.edges_kept),
            self.first_loss_t_s.map(fmt_f64).unwrap_or_default(),
            fmt_f64(self.min_side_distance_m),
            fmt_f64(self.max_e_tilde_m),
            fmt_f64(self.max_estimate_error_m),
            self.lyapunov_increase_steps.to_string(),
            fmt_f64(self.cost_F_final),
            bit(self.stopped),
        ]
    }
}

/// One row of `runs.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// Run index.
    pub run: u64,
    /// Derived seed.
    pub seed: u64,
    /// Level index of each grid factor.
    pub levels: Vec<usize>,
    /// Drawn value of each random factor.
    pub draws: Vec<f64>,
    /// Metrics.
    pub metrics: RunMetrics,
    /// Seconds spent on the run (timing column).
    pub wall_s: f64,
}

// ------------------------------------------------------------------------------------------
// CSV

fn fmt_f64(x: f64) -> String {
    format!("{x:?}")
}

fn bit(b: bool) -> String {
    if b { "1" } else { "0" }.into()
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

fn csv_cell(s: String) -> String {
    if s.contains([',', '"']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s
    }
}

fn split_csv(line: &str) -> Option<Vec<String>> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    let mut at_start = true;
    while let Some(c) = chars.next() {
        if quoted {
            if c == '"' {
                if chars.peek() == Some(&'"') {
                    cur.push('"');
                    chars.next();
                } else {
                    quoted = false;
                }
            } else {
                cur.push(c);
            }
        } else if c == '"' && at_start {
            quoted = true;
            at_start = false;
        } else if c == ',' {
            out.push(std::mem::take(&mut cur));
            at_start = true;
        } else {
            cur.push(c);
            at_start = false;
        }
    }
    if quoted {
        return None;
    }
    out.push(cur);
    Some(out)
}

fn csv_header(spec: &CampaignSpec) -> Vec<String> {
    let mut h = vec!["run".to_string(), "seed".to_string()];
    h.extend(spec.grid.iter().map(|g| g.path.clone()));
    h.extend(spec.random.iter().map(|r| r.path.clone()));
    h.extend(METRIC_COLUMNS.iter().map(|s| s.to_string()));
    h
}

fn input_cells(
    spec: &CampaignSpec,
    run: u64,
    seed: u64,
    levels: &[usize],
    draws: &[f64],
) -> Vec<String> {
    let mut c = vec![run.to_string(), seed.to_string()];
    c.extend(
        spec.grid
            .iter()
            .zip(levels)
            .map(|(g, &l)| csv_cell(level_text(&g.levels[l]))),
    );
    c.extend(draws.iter().map(|&x| fmt_f64(x)));
    c
}

fn row_line(spec: &CampaignSpec, r: &RunRow) -> String {
    let mut cells = input_cells(spec, r.run, r.seed, &r.levels, &r.draws);
    cells.extend(r.metrics.cells());
    cells.push(fmt_f64(r.wall_s));
    let mut line = cells.join(",");
    line.push('\n');
    line
}

fn header_line(spec: &CampaignSpec) -> String {
    let mut s = csv_header(spec).join(",");
    s.push('\n');
    s
}

/// Parses the rows of a `runs.csv` written for `plan`, checking every input cell against the
/// plan. A last line without its newline (an interrupted write) is ignored.
fn parse_rows(plan: &Plan, path: &Path, text: &str) -> Result<Vec<RunRow>, CampaignError> {
    let spec = plan.spec;
    let header = csv_header(spec);
    let mut lines: Vec<&str> = text.split('\n').collect();
    // The piece after the last newline is empty, or a row cut short by an interruption.
    lines.pop();
    let Some(first) = lines.first() else {
        return Ok(Vec::new());
    };
    let found = split_csv(first.trim_end_matches('\r')).unwrap_or_default();
    if found != header {
        return Err(data_err(
            path,
            format!(
                "the header does not match this campaign: expected `{}`, found `{}`",
                header.join(","),
                first
            ),
        ));
    }
    let ni = 2 + spec.grid.len() + spec.random.len();
    let mut rows = Vec::new();
    for (k, line) in lines.iter().enumerate().skip(1) {
        let line = line.trim_end_matches('\r');
        if line.is_empty() {
            continue;
        }
        let at = |m: String| data_err(path, format!("line {}: {m}", k + 1));
        let cells = split_csv(line).ok_or_else(|| at("unterminated quote".into()))?;
        if cells.len() != header.len() {
            return Err(at(format!(
                "expected {} cells, found {}",
                header.len(),
                cells.len()
            )));
        }
        let run: u64 = cells[0].parse().map_err(|_| {
            at(format!(
                "column `run`: expected a run index, found `{}`",
                cells[0]
            ))
        })?;
        if run >= plan.total {
            return Err(at(format!(
                "run {run} is beyond this campaign's {} runs (a campaign can be extended with more runs, not shortened)",
                plan.total
            )));
        }
        let inp = plan.inputs(run);
        let want = input_cells(spec, run, inp.seed, &inp.levels, &inp.draws);
        for c in 1..ni {
            if cells[c] != want[c] {
                return Err(at(format!(
                    "run {run} has {} = `{}` but this campaign gives `{}`: the file belongs to another campaign",
                    header[c], cells[c], want[c]
                )));
            }
        }
        let m = &cells[ni..];
        let f = |j: usize| -> Result<f64, CampaignError> {
            m[j].parse::<f64>().map_err(|_| {
                at(format!(
                    "column `{}`: expected a number, found `{}`",
                    METRIC_COLUMNS[j], m[j]
                ))
            })
        };
        let b = |j: usize| -> Result<bool, CampaignError> {
            match m[j].as_str() {
                "0" => Ok(false),
                "1" => Ok(true),
                other => Err(at(format!(
                    "column `{}`: expected 0 or 1, found `{other}`",
                    METRIC_COLUMNS[j]
                ))),
            }
        };
        let metrics = RunMetrics {
            edges_kept: b(0)?,
            first_loss_t_s: if m[1].is_empty() { None } else { Some(f(1)?) },
            min_side_distance_m: f(2)?,
            max_e_tilde_m: f(3)?,
            max_estimate_error_m: f(4)?,
            lyapunov_increase_steps: m[5].parse().map_err(|_| {
                at(format!(
                    "column `lyapunov_increase_steps`: expected a count, found `{}`",
                    m[5]
                ))
            })?,
            cost_F_final: f(6)?,
            stopped: b(7)?,
        };
        rows.push(RunRow {
            run,
            seed: inp.seed,
            levels: inp.levels,
            draws: inp.draws,
            metrics,
            wall_s: f(8)?,
        });
    }
    rows.sort_by_key(|r| r.run);
    if let Some(w) = rows.windows(2).find(|w| w[0].run == w[1].run) {
        return Err(data_err(path, format!("run {} appears twice", w[0].run)));
    }
    Ok(rows)
}

// ------------------------------------------------------------------------------------------
// Statistics

/// Wilson score interval for k successes out of n at z = [`Z95`]; `[0, 1]` when n = 0.
pub fn wilson95(k: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (kf, nf) = (k as f64, n as f64);
    let p = kf / nf;
    let z2 = Z95 * Z95;
    let denom = 1.0 + z2 / nf;
    let center = (p + z2 / (2.0 * nf)) / denom;
    let half = Z95 / denom * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    let low = if k == 0 {
        0.0
    } else {
        (center - half).max(0.0)
    };
    let high = if k == n {
        1.0
    } else {
        (center + half).min(1.0)
    };
    [low, high]
}

/// Counts and rate of runs with every edge kept.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    /// Runs.
    pub runs: u64,
    /// Runs with every edge kept.
    pub preserved: u64,
    /// preserved / runs (null when runs = 0).
    pub preserved_rate: f64,
    /// Wilson 95 % interval of the rate.
    pub preserved_wilson95: [f64; 2],
}

impl Rate {
    fn of(runs: u64, preserved: u64) -> Self {
        Self {
            runs,
            preserved,
            preserved_rate: if runs == 0 {
                f64::NAN
            } else {
                preserved as f64 / runs as f64
            },
            preserved_wilson95: wilson95(preserved, runs),
        }
    }
}

/// The statistics of one level of one grid factor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LevelStats {
    /// The level.
    pub level: Value,
    /// Its rate.
    #[serde(flatten)]
    pub rate: Rate,
}

/// A grid factor and the statistics of each of its levels.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FactorStats {
    /// Field path.
    pub path: String,
    /// One entry per level, in the spec's order.
    pub levels: Vec<LevelStats>,
}

/// The statistics of one grid cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellStats {
    /// Level of each grid factor, by path, in the spec's order.
    #[serde(serialize_with = "ordered_map")]
    pub levels: Vec<(String, Value)>,
    /// Its rate.
    #[serde(flatten)]
    pub rate: Rate,
}

fn ordered_map<S: Serializer>(v: &[(String, Value)], s: S) -> Result<S::Ok, S::Error> {
    let mut m = s.serialize_map(Some(v.len()))?;
    for (k, x) in v {
        m.serialize_entry(k, x)?;
    }
    m.end()
}

fn factor_map<S: Serializer>(v: &[FactorStats], s: S) -> Result<S::Ok, S::Error> {
    let mut m = s.serialize_map(Some(v.len()))?;
    for f in v {
        m.serialize_entry(&f.path, &f.levels)?;
    }
    m.end()
}

/// How the rows of a result were obtained (everything here may differ between equal results).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timing {
    /// Worker threads (None after a merge).
    pub threads: Option<usize>,
    /// Runs simulated to obtain the result (fewer than `runs` after a resume).
    pub runs_simulated: u64,
    /// Wall-clock seconds spent simulating them (for a merge: the sum over the shards).
    pub wall_s: f64,
}

/// The `fov campaign --json` object. The fields `threads`, `runs_simulated`, `wall_s`, `cpu_s`
/// and `runs_per_s` are timing fields; every other field is identical for equal campaigns
/// (whatever the threads, shards and resumes).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignSummary {
    /// Campaign name.
    pub campaign: String,
    /// Runs in the result.
    pub runs: u64,
    /// Runs with every edge kept.
    pub preserved: u64,
    /// preserved / runs.
    pub preserved_rate: f64,
    /// Wilson 95 % interval of the rate.
    pub preserved_wilson95: [f64; 2],
    /// Runs that ended early on a numerical failure.
    pub stopped: u64,
    /// Path of the per-run CSV (null for a result not written to a folder).
    pub table: Option<String>,
    /// For each grid factor (by path), the statistics of each level.
    #[serde(serialize_with = "factor_map")]
    pub by_factor: Vec<FactorStats>,
    /// The statistics of each grid cell.
    pub by_cell: Vec<CellStats>,
    /// Every run of the campaign (or of the shard) is in the result.
    pub complete: bool,
    /// Runs of the whole campaign (`runs` per cell × cells).
    pub total_runs: u64,
    /// Runs per grid cell.
    pub runs_per_cell: u64,
    /// `[I, N]` for a shard; null otherwise (merged results included).
    pub shard: Option<[u64; 2]>,
    /// Master seed.
    pub seed: u64,
    /// Hash of the spec without `runs` (see `campaign.toml`).
    pub spec_hash: String,
    /// The spec's fields (base scenario left out).
    pub spec: Value,
    /// Worker threads (timing).
    pub threads: Option<usize>,
    /// Runs simulated for this result (timing).
    pub runs_simulated: u64,
    /// Wall-clock seconds spent simulating (timing).
    pub wall_s: f64,
    /// Sum of the per-run `wall_s` (timing).
    pub cpu_s: f64,
    /// runs_simulated / wall_s (timing).
    pub runs_per_s: f64,
}

/// The summary field names that hold timing (differ between equal campaigns).
pub const TIMING_FIELDS: [&str; 5] = ["threads", "runs_simulated", "wall_s", "cpu_s", "runs_per_s"];

/// Computes the summary of `rows` (sorted by run), sequentially.
pub fn summarize(
    spec: &CampaignSpec,
    shard: Option<(u64, u64)>,
    rows: &[RunRow],
    timing: Timing,
) -> Result<CampaignSummary, CampaignError> {
    let total = spec.total_runs();
    let expected = (0..total).filter(|&r| in_shard(r, shard)).count() as u64;
    let n = rows.len() as u64;
    let kept = |it: &mut dyn Iterator<Item = &RunRow>| {
        let mut k = (0u64, 0u64);
        for r in it {
            k.0 += 1;
            k.1 += u64::from(r.metrics.edges_kept);
        }
        Rate::of(k.0, k.1)
    };
    let all = kept(&mut rows.iter());
    let by_factor = spec
        .grid
        .iter()
        .enumerate()
        .map(|(f, g)| FactorStats {
            path: g.path.clone(),
            levels: g
                .levels
                .iter()
                .enumerate()
                .map(|(l, level)| LevelStats {
                    level: level.clone(),
                    rate: kept(&mut rows.iter().filter(|r| r.levels[f] == l)),
                })
                .collect(),
        })
        .collect();
    let cells = spec.cells();
    let by_cell = (0..cells)
        .map(|c| {
            // The levels of cell c are those of run c.
            let mut idx = vec![0usize; spec.grid.len()];
            let mut rest = c;
            for f in (0..spec.grid.len()).rev() {
                let r = spec.grid[f].levels.len() as u64;
                idx[f] = (rest % r) as usize;
                rest /= r;
            }
            CellStats {
                levels: spec
                    .grid
                    .iter()
                    .zip(&idx)
                    .map(|(g, &l)| (g.path.clone(), g.levels[l].clone()))
                    .collect(),
                rate: kept(&mut rows.iter().filter(|r| r.run % cells == c)),
            }
        })
        .collect();
    let cpu_s = rows.iter().map(|r| r.wall_s).sum();
    Ok(CampaignSummary {
        campaign: spec.name.clone(),
        runs: n,
        preserved: all.preserved,
        preserved_rate: all.preserved_rate,
        preserved_wilson95: all.preserved_wilson95,
        stopped: rows.iter().filter(|r| r.metrics.stopped).count() as u64,
        table: None,
        by_factor,
        by_cell,
        complete: n == expected,
        total_runs: total,
        runs_per_cell: spec.runs,
        shard: shard.map(|(i, n)| [i, n]),
        seed: spec.seed,
        spec_hash: spec.hash_hex()?,
        spec: spec.echo(),
        threads: timing.threads,
        runs_simulated: timing.runs_simulated,
        wall_s: timing.wall_s,
        cpu_s,
        runs_per_s: if timing.wall_s > 0.0 {
            timing.runs_simulated as f64 / timing.wall_s
        } else {
            0.0
        },
    })
}

// ------------------------------------------------------------------------------------------
// Running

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

/// A column of the per-run table.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// Counts and indices.
    U64(Vec<u64>),
    /// Numbers (`first_loss_t_s` is NaN where no edge was lost).
    F64(Vec<f64>),
    /// Flags.
    Bool(Vec<bool>),
    /// Text (grid levels that are not all numbers or all booleans).
    Str(Vec<String>),
}

impl CampaignResult {
    /// The `runs.csv` column names.
    pub fn header(&self) -> Vec<String> {
        csv_header(&self.spec)
    }

    /// The `runs.csv` text.
    pub fn csv(&self) -> String {
        let mut s = header_line(&self.spec);
        for r in &self.rows {
            s.push_str(&row_line(&self.spec, r));
        }
        s
    }

    /// The table as typed columns, named as in `runs.csv`.
    pub fn columns(&self) -> Vec<(String, Column)> {
        let rows = &self.rows;
        let f = |g: &dyn Fn(&RunRow) -> f64| Column::F64(rows.iter().map(g).collect());
        let mut out = vec![
            (
                "run".to_string(),
                Column::U64(rows.iter().map(|r| r.run).collect()),
            ),
            (
                "seed".to_string(),
                Column::U64(rows.iter().map(|r| r.seed).collect()),
            ),
        ];
        for (k, g) in self.spec.grid.iter().enumerate() {
            let vals: Vec<&Value> = rows.iter().map(|r| &g.levels[r.levels[k]]).collect();
            let col = if g.levels.iter().all(Value::is_number) {
                Column::F64(
                    vals.iter()
                        .map(|v| v.as_f64().unwrap_or(f64::NAN))
                        .collect(),
                )
            } else if g.levels.iter().all(Value::is_boolean) {
                Column::Bool(vals.iter().map(|v| v.as_bool().unwrap_or(false)).collect())
            } else {
                Column::Str(vals.iter().map(|v| level_text(v)).collect())
            };
            out.push((g.path.clone(), col));
        }
        for (k, r) in self.spec.random.iter().enumerate() {
            out.push((r.path.clone(), f(&|row| row.draws[k])));
        }
        let m =
            |g: fn(&RunMetrics) -> f64| Column::F64(rows.iter().map(|r| g(&r.metrics)).collect());
        out.extend([
            (
                "edges_kept".into(),
                Column::Bool(rows.iter().map(|r| r.metrics.edges_kept).collect()),
            ),
            (
                "first_loss_t_s".into(),
                m(|x| x.first_loss_t_s.unwrap_or(f64::NAN)),
            ),
            ("min_side_distance_m".into(), m(|x| x.min_side_distance_m)),
            ("max_e_tilde_m".into(), m(|x| x.max_e_tilde_m)),
            ("max_estimate_error_m".into(), m(|x| x.max_estimate_error_m)),
            (
                "lyapunov_increase_steps".into(),
                Column::U64(
                    rows.iter()
                        .map(|r| r.metrics.lyapunov_increase_steps)
                        .collect(),
                ),
            ),
            ("cost_F_final".into(), m(|x| x.cost_F_final)),
            (
                "stopped".into(),
                Column::Bool(rows.iter().map(|r| r.metrics.stopped).collect()),
            ),
            ("wall_s".into(), f(&|row| row.wall_s)),
        ]);
        out
    }
}

/// Runs a campaign in memory (no file system): the runs of the shard, in parallel on
/// `threads` threads.
pub fn run_campaign(
    spec: &CampaignSpec,
    opts: &CampaignOptions,
) -> Result<CampaignResult, CampaignError> {
    run_campaign_with(spec, opts, Vec::new(), &mut |_, _, _| Ok(()))
}

/// Receives finished rows: `(rows, finished, total)`, see [`run_campaign_with`].
pub type RowSink<'a> = dyn FnMut(&[RunRow], u64, u64) -> Result<(), CampaignError> + 'a;

/// [`run_campaign`] that skips the runs of `done` (rows of this campaign, e.g. read back from a
/// folder) and hands finished rows to `on_rows(rows, finished, total)` on the calling thread,
/// in completion order, about twice a second and once at the end. An error from `on_rows`
/// stops the campaign.
pub fn run_campaign_with(
    spec: &CampaignSpec,
    opts: &CampaignOptions,
    done: Vec<RunRow>,
    on_rows: &mut RowSink<'_>,
) -> Result<CampaignResult, CampaignError> {
    let spec = spec.resolved(opts)?;
    let plan = Plan::new(&spec)?;
    let shard = check_shard(opts.shard)?;
    let wanted: Vec<u64> = (0..plan.total).filter(|&r| in_shard(r, shard)).collect();
    let mut have: BTreeMap<u64, RunRow> = BTreeMap::new();
    for r in done {
        if r.run >= plan.total || !in_shard(r.run, shard) {
            return Err(spec_err(
                &spec.origin,
                format!(
                    "run {} is not part of this campaign{}",
                    r.run,
                    shard
                        .map(|(i, n)| format!(" shard {i}/{n}"))
                        .unwrap_or_default()
                ),
            ));
        }
        have.insert(r.run, r);
    }
    let todo: Vec<u64> = wanted
        .iter()
        .copied()
        .filter(|r| !have.contains_key(r))
        .collect();
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = opts.threads {
        if t == 0 {
            return Err(CampaignError::Option {
                flag: "--threads".into(),
                message: "expected at least 1 thread, found 0".into(),
            });
        }
        builder = builder.num_threads(t);
    }
    let pool = builder.build().map_err(|e| CampaignError::Option {
        flag: "--threads".into(),
        message: format!("cannot start the worker threads: {e}"),
    })?;
    let threads = pool.current_num_threads();
    let total = wanted.len() as u64;
    let t0 = Instant::now();
    let mut slots: Vec<Option<RunRow>> = vec![None; todo.len()];
    let mut run_err: Option<CampaignError> = None;
    let mut err_run = u64::MAX;
    let mut cb_err: Option<CampaignError> = None;
    let abort = AtomicBool::new(false);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, Result<RunRow, CampaignError>)>();
    std::thread::scope(|s| {
        let (todo, plan, abort, pool) = (&todo, &plan, &abort, &pool);
        s.spawn(move || {
            pool.install(|| {
                todo.par_iter()
                    .enumerate()
                    .for_each_with(tx, |tx, (k, &run)| {
                        if abort.load(Ordering::Relaxed) {
                            return;
                        }
                        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                            plan.row(run)
                        }))
                        .unwrap_or_else(|p| {
                            let msg = p
                                .downcast_ref::<&str>()
                                .map(|s| s.to_string())
                                .or_else(|| p.downcast_ref::<String>().cloned())
                                .unwrap_or_else(|| "unknown panic".into());
                            Err(CampaignError::Run {
                                origin: plan.spec.origin.clone(),
                                run,
                                message: format!("the simulation panicked (a bug): {msg}"),
                            })
                        });
                        if r.is_err() {
                            abort.store(true, Ordering::Relaxed);
                        }
                        let _ = tx.send((k, r));
                    });
            });
        });
        let mut batch = Vec::new();
        let mut finished = have.len() as u64;
        let mut last = Instant::now();
        for (k, r) in rx {
            match r {
                Ok(row) => {
                    finished += 1;
                    if cb_err.is_none() {
                        batch.push(row.clone());
                    }
                    slots[k] = Some(row);
                }
                Err(e) => {
                    if todo[k] < err_run {
                        err_run = todo[k];
                        run_err = Some(e);
                    }
                }
            }
            if cb_err.is_none() && !batch.is_empty() && last.elapsed() >= Duration::from_millis(500)
            {
                if let Err(e) = on_rows(&batch, finished, total) {
                    cb_err = Some(e);
                    abort.store(true, Ordering::Relaxed);
                }
                batch.clear();
                last = Instant::now();
            }
        }
        if cb_err.is_none()
            && run_err.is_none()
            && let Err(e) = on_rows(&batch, finished, total)
        {
            cb_err = Some(e);
        }
    });
    if let Some(e) = run_err.or(cb_err) {
        return Err(e);
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let simulated = todo.len() as u64;
    for row in slots.into_iter().flatten() {
        have.insert(row.run, row);
    }
    let rows: Vec<RunRow> = have.into_values().collect();
    let summary = summarize(
        &spec,
        shard,
        &rows,
        Timing {
            threads: Some(threads),
            runs_simulated: simulated,
            wall_s,
        },
    )?;
    Ok(CampaignResult {
        spec,
        shard,
        rows,
        summary,
    })
}

/// Re-runs run `run` serially with every step recorded; returns the run's scenario (as
/// simulated: grid levels, draws and noise seeds applied, provenance in its description), the
/// result and the row metrics. Determinism makes it identical to the campaign's run.
pub fn replay(
    spec: &CampaignSpec,
    run: u64,
) -> Result<(Scenario, RunResult, RunMetrics), CampaignError> {
    let plan = Plan::new(spec)?;
    if run >= plan.total {
        return Err(CampaignError::Option {
            flag: "--log-runs".into(),
            message: format!(
                "expected run indices below {} (runs are numbered from 0), found {run}",
                plan.total
            ),
        });
    }
    let (_, scenario, result, _) = plan.simulate(run, 1)?;
    let m = RunMetrics::from_summary(&result.summary);
    Ok((scenario, result, m))
}

/// Replays `runs` of `result` and writes `dir/run-<i>.mcap` for each; a replay whose metrics
/// differ from the campaign's row (nondeterminism: a bug) is an error.
pub fn write_run_logs(
    dir: &Path,
    result: &CampaignResult,
    runs: &[u64],
) -> Result<Vec<McapStats>, CampaignError> {
    let mut out = Vec::new();
    for &run in runs {
        let (scenario, rr, m) = replay(&result.spec, run)?;
        if let Some(row) = result.rows.iter().find(|r| r.run == run)
            && row.metrics.cells() != m.cells()
        {
            return Err(CampaignError::Data {
                path: dir.to_path_buf(),
                message: format!(
                    "the replay of run {run} differs from the campaign's row: the simulation is not deterministic"
                ),
            });
        }
        std::fs::create_dir_all(dir).map_err(io_err(dir, "create the output folder"))?;
        let built = scenario.build().map_err(|e| CampaignError::Run {
            origin: result.spec.name.clone(),
            run,
            message: e.to_string(),
        })?;
        out.push(write_mcap(
            &dir.join(format!("run-{run}.mcap")),
            &built,
            &rr,
        )?);
    }
    Ok(out)
}

// ------------------------------------------------------------------------------------------
// Folders

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Sidecar {
    fov_version: String,
    spec_hash: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    shard: Option<[u64; 2]>,
    spec: CampaignSpec,
}

fn write_atomic(path: &Path, text: &str) -> Result<(), CampaignError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text).map_err(io_err(path, "write"))?;
    std::fs::rename(&tmp, path).map_err(io_err(path, "write"))
}

fn write_sidecar(
    dir: &Path,
    spec: &CampaignSpec,
    shard: Option<(u64, u64)>,
) -> Result<(), CampaignError> {
    let side = Sidecar {
        fov_version: env!("CARGO_PKG_VERSION").into(),
        spec_hash: spec.hash_hex()?,
        shard: shard.map(|(i, n)| [i, n]),
        spec: spec.clone(),
    };
    let text = toml::to_string(&side)
        .map_err(|e| spec_err(&spec.origin, format!("cannot serialise the spec: {e}")))?;
    let text = format!(
        "# Written by `fov campaign`: the resolved campaign (base scenario included), checked by\n# `fov campaign --resume` and `fov campaign-merge`. spec_hash covers everything but `runs`.\n{text}"
    );
    write_atomic(&dir.join(SIDECAR_TOML), &text)
}

fn read_sidecar(dir: &Path) -> Result<(Sidecar, PathBuf), CampaignError> {
    let path = dir.join(SIDECAR_TOML);
    if !path.is_file() {
        return Err(data_err(
            dir,
            format!("not a campaign output folder (no {SIDECAR_TOML})"),
        ));
    }
    let text = std::fs::read_to_string(&path).map_err(io_err(&path, "read"))?;
    let mut side: Sidecar = toml::from_str(&text)
        .map_err(|e| data_err(&path, e.to_string().trim_end().replace('\n', "\n  ")))?;
    side.spec.origin = path.display().to_string();
    let hash = side.spec.hash_hex()?;
    if hash != side.spec_hash {
        return Err(data_err(
            &path,
            format!(
                "spec_hash {} does not match the spec it holds ({hash}): the file was edited",
                side.spec_hash
            ),
        ));
    }
    Ok((side, path))
}

fn read_timing(dir: &Path) -> Option<Timing> {
    let text = std::fs::read_to_string(dir.join(SUMMARY_JSON)).ok()?;
    let v: Value = serde_json::from_str(&text).ok()?;
    Some(Timing {
        threads: v.get("threads").and_then(Value::as_u64).map(|t| t as usize),
        runs_simulated: v.get("runs_simulated").and_then(Value::as_u64).unwrap_or(0),
        wall_s: v.get("wall_s").and_then(Value::as_f64).unwrap_or(0.0),
    })
}

fn read_rows(plan: &Plan, dir: &Path) -> Result<Vec<RunRow>, CampaignError> {
    let path = dir.join(RUNS_CSV);
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(&path).map_err(io_err(&path, "read"))?;
    parse_rows(plan, &path, &text)
}

/// Writes `result` into `dir` (created if needed): `campaign.toml`, `runs.csv` and
/// `summary.json`, whose `table` is set to the CSV's path.
pub fn write_outputs(dir: &Path, result: &mut CampaignResult) -> Result<(), CampaignError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir, "create the output folder"))?;
    write_sidecar(dir, &result.spec, result.shard)?;
    let csv = dir.join(RUNS_CSV);
    write_atomic(&csv, &result.csv())?;
    result.summary.table = Some(csv.display().to_string());
    let json = serde_json::to_string_pretty(&result.summary)
        .map_err(|e| data_err(dir, format!("cannot serialise the summary: {e}")))?;
    write_atomic(&dir.join(SUMMARY_JSON), &(json + "\n"))
}

/// Loads a campaign folder (spec from `campaign.toml`, rows from `runs.csv`, timing from
/// `summary.json` when present) and recomputes its summary.
pub fn read_outputs(dir: &Path) -> Result<CampaignResult, CampaignError> {
    let (side, _) = read_sidecar(dir)?;
    let spec = side.spec;
    let shard = check_shard(side.shard.map(|[i, n]| (i, n)))?;
    let plan = Plan::new(&spec)?;
    let rows = read_rows(&plan, dir)?;
    if let Some(r) = rows.iter().find(|r| !in_shard(r.run, shard)) {
        return Err(data_err(
            &dir.join(RUNS_CSV),
            format!("run {} is not part of shard {:?}", r.run, shard),
        ));
    }
    let timing = read_timing(dir).unwrap_or_default();
    let mut summary = summarize(&spec, shard, &rows, timing)?;
    summary.table = Some(dir.join(RUNS_CSV).display().to_string());
    Ok(CampaignResult {
        spec,
        shard,
        rows,
        summary,
    })
}

/// What to do with an output folder that already holds a campaign.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DirMode {
    /// Refuse (the default of `fov campaign`).
    New,
    /// Replace it (`--force`).
    Overwrite,
    /// Keep its rows and run the rest (`--resume`); it must hold the same campaign (spec hash,
    /// shard) with at most as many runs.
    Resume,
}

/// Runs a campaign into `dir`: writes `campaign.toml` first, appends finished rows to
/// `runs.csv` as they come (so an interruption leaves usable rows), and at the end rewrites
/// `runs.csv` sorted and writes `summary.json`. `progress(finished, total)` is called on the
/// calling thread.
pub fn run_in_dir(
    spec: &CampaignSpec,
    opts: &CampaignOptions,
    dir: &Path,
    mode: DirMode,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<CampaignResult, CampaignError> {
    let spec = spec.resolved(opts)?;
    let plan = Plan::new(&spec)?;
    let shard = check_shard(opts.shard)?;
    let runs_path = dir.join(RUNS_CSV);
    let side_path = dir.join(SIDECAR_TOML);
    let occupied = [SIDECAR_TOML, RUNS_CSV, SUMMARY_JSON]
        .iter()
        .find(|f| dir.join(f).exists());
    let mut done = Vec::new();
    match mode {
        DirMode::New => {
            if let Some(f) = occupied {
                return Err(data_err(
                    &dir.join(f),
                    "the output folder already holds a campaign: pass --resume to continue it, --force to replace it, or choose another --out",
                ));
            }
        }
        DirMode::Overwrite => {}
        DirMode::Resume => {
            if side_path.is_file() {
                let (old, side_path) = read_sidecar(dir)?;
                let (h_old, h_new) = (old.spec.hash_hex()?, spec.hash_hex()?);
                if h_old != h_new {
                    return Err(data_err(
                        &side_path,
                        format!(
                            "the folder holds a different campaign (spec hash {h_old}, this spec {h_new}): resume with the same spec and --seed, or choose another --out"
                        ),
                    ));
                }
                let old_shard = old.shard.map(|[i, n]| (i, n));
                if old_shard != shard {
                    let f = |s: Option<(u64, u64)>| {
                        s.map_or("none".to_string(), |(i, n)| format!("{i}/{n}"))
                    };
                    return Err(data_err(
                        &side_path,
                        format!(
                            "the folder holds shard {}, but --shard is {}",
                            f(old_shard),
                            f(shard)
                        ),
                    ));
                }
                done = read_rows(&plan, dir)?;
                if let Some(r) = done.iter().find(|r| !in_shard(r.run, shard)) {
                    return Err(data_err(
                        &runs_path,
                        format!("run {} is not part of this shard", r.run),
                    ));
                }
            } else if runs_path.exists() {
                return Err(data_err(
                    &side_path,
                    format!("missing, so {} cannot be resumed", runs_path.display()),
                ));
            }
        }
    }
    std::fs::create_dir_all(dir).map_err(io_err(dir, "create the output folder"))?;
    write_sidecar(dir, &spec, shard)?;
    let mut text = header_line(&spec);
    for r in &done {
        text.push_str(&row_line(&spec, r));
    }
    write_atomic(&runs_path, &text)?;
    let summary_path = dir.join(SUMMARY_JSON);
    if summary_path.exists() {
        std::fs::remove_file(&summary_path)
            .map_err(io_err(&summary_path, "remove the stale summary"))?;
    }
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&runs_path)
        .map_err(io_err(&runs_path, "open for appending"))?;
    let opts_inner = CampaignOptions {
        runs: None,
        seed: None,
        ..*opts
    };
    let mut result = run_campaign_with(&spec, &opts_inner, done, &mut |rows, finished, total| {
        let mut text = String::new();
        for r in rows {
            text.push_str(&row_line(&spec, r));
        }
        file.write_all(text.as_bytes())
            .and_then(|()| file.flush())
            .map_err(io_err(&runs_path, "write"))?;
        progress(finished, total);
        Ok(())
    })?;
    drop(file);
    write_outputs(dir, &mut result)?;
    Ok(result)
}

/// [`run_in_dir`] with [`DirMode::Resume`] and no progress report.
pub fn resume(
    spec: &CampaignSpec,
    opts: &CampaignOptions,
    dir: &Path,
) -> Result<CampaignResult, CampaignError> {
    run_in_dir(spec, opts, dir, DirMode::Resume, &mut |_, _| {})
}

/// Joins shard folders into the result one unsharded run gives: the same spec (hash and
/// `runs`), complete shards, no run twice, every run present. Statistics are recomputed from
/// the merged rows; `wall_s` and `runs_simulated` are summed over the shards.
pub fn merge(dirs: &[PathBuf]) -> Result<CampaignResult, CampaignError> {
    let Some(first) = dirs.first() else {
        return Err(CampaignError::Merge(
            "campaign-merge: expected at least one shard folder".into(),
        ));
    };
    let mut spec0: Option<(CampaignSpec, String)> = None;
    let mut owner: BTreeMap<u64, usize> = BTreeMap::new();
    let mut rows: Vec<RunRow> = Vec::new();
    let mut timing = Timing::default();
    let mut shards = Vec::new();
    for (d, dir) in dirs.iter().enumerate() {
        let part = read_outputs(dir)?;
        let hash = part.summary.spec_hash.clone();
        match &spec0 {
            None => spec0 = Some((part.spec.clone(), hash)),
            Some((s0, h0)) => {
                if *h0 != hash {
                    return Err(CampaignError::Merge(format!(
                        "{}: a different campaign than {} (spec hash {hash} vs {h0})",
                        dir.display(),
                        first.display()
                    )));
                }
                if s0.runs != part.spec.runs {
                    return Err(CampaignError::Merge(format!(
                        "{}: {} runs per cell, but {} has {}",
                        dir.display(),
                        part.spec.runs,
                        first.display(),
                        s0.runs
                    )));
                }
            }
        }
        let sh = part
            .shard
            .map_or("unsharded".into(), |(i, n)| format!("shard {i}/{n}"));
        if !part.summary.complete {
            let expected = (0..part.spec.total_runs())
                .filter(|&r| in_shard(r, part.shard))
                .count();
            return Err(CampaignError::Merge(format!(
                "{}: {sh} is incomplete ({} of {expected} runs): finish it with `fov campaign SPEC --out {} {}--resume` first",
                dir.display(),
                part.rows.len(),
                dir.display(),
                part.shard
                    .map_or(String::new(), |(i, n)| format!("--shard {i}/{n} "))
            )));
        }
        for r in part.rows {
            if let Some(&o) = owner.get(&r.run) {
                return Err(CampaignError::Merge(format!(
                    "run {} is in both {} ({}) and {} ({sh}): the shards overlap",
                    r.run,
                    dirs[o].display(),
                    shards[o],
                    dir.display()
                )));
            }
            owner.insert(r.run, d);
            rows.push(r);
        }
        shards.push(sh);
        let t = read_timing(dir).unwrap_or_default();
        timing.runs_simulated += t.runs_simulated;
        timing.wall_s += t.wall_s;
    }
    let (spec, _) = spec0.expect("one folder at least");
    let total = spec.total_runs();
    let missing: Vec<u64> = (0..total).filter(|r| !owner.contains_key(r)).collect();
    if !missing.is_empty() {
        let list: Vec<String> = missing.iter().take(8).map(u64::to_string).collect();
        return Err(CampaignError::Merge(format!(
            "the shards given ({}) lack {} of the campaign's {total} runs (runs {}{}): pass every shard",
            shards.join(", "),
            missing.len(),
            list.join(", "),
            if missing.len() > 8 { ", ..." } else { "" }
        )));
    }
    rows.sort_by_key(|r| r.run);
    let summary = summarize(&spec, None, &rows, timing)?;
    Ok(CampaignResult {
        spec,
        shard: None,
        rows,
        summary,
    })
}

/// Joins the `runs.csv` texts of the shards of one campaign, computed elsewhere (for example on
/// the workers of a cluster), into exactly the result an unsharded run gives (timing aside).
///
/// `spec` is the resolved spec (overrides applied); every run must appear in exactly one part.
/// `wall_s` is the total simulation time the parts took.
pub fn merge_csv(
    spec: &CampaignSpec,
    parts: &[String],
    wall_s: f64,
) -> Result<CampaignResult, CampaignError> {
    let plan = Plan::new(spec)?;
    let mut rows: Vec<RunRow> = Vec::new();
    let mut seen = BTreeMap::new();
    for (k, text) in parts.iter().enumerate() {
        let origin = PathBuf::from(format!("<part {k}>"));
        for r in parse_rows(&plan, &origin, text)? {
            if let Some(other) = seen.insert(r.run, k) {
                return Err(CampaignError::Merge(format!(
                    "run {} is in both part {other} and part {k}: the shards overlap",
                    r.run
                )));
            }
            rows.push(r);
        }
    }
    let total = spec.total_runs();
    if let Some(missing) = (0..total).find(|r| !seen.contains_key(r)) {
        return Err(CampaignError::Merge(format!(
            "the parts hold {} of the campaign's {total} runs (run {missing} is missing)",
            seen.len()
        )));
    }
    rows.sort_by_key(|r| r.run);
    let timing = Timing {
        threads: None,
        runs_simulated: rows.len() as u64,
        wall_s,
    };
    let summary = summarize(spec, None, &rows, timing)?;
    Ok(CampaignResult {
        spec: spec.clone(),
        shard: None,
        rows,
        summary,
    })
}
