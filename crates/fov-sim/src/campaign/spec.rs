//! The spec file, its resolution with the command-line overrides, its canonical hash, and the
//! options of a campaign; loading the base scenario and validating a scenario (the calls into
//! the scenario API that a spec needs).

use super::{CampaignError, MAX_SEED, option_err, spec_err};
use crate::interrupt::Interrupt;
use crate::scenario::{Scenario, ScenarioError, builtin_text};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// `[[grid]]`: a grid factor, of one of two kinds.
///
/// - A *path factor*: `path` and `levels`; each level is one value set at the path.
/// - A *case factor*: `name` and `cases`; each level is a named [`Case`] that removes and sets
///   any number of fields at once.
///
/// Exactly one kind is given (`path` + `levels`, or `name` + `cases`); a path factor's fields
/// serialise as before case factors existed, so the hash of a spec without case factors is
/// unchanged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridFactor {
    /// A case factor's name: its `runs.csv` column and its key in the summary.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// A path factor's field path in the scenario, e.g. `faults[0].slope_per_s` (empty for a
    /// case factor).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub path: String,
    /// A path factor's values (numbers, strings, booleans, lists or tables).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub levels: Vec<Value>,
    /// A case factor's cases, in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cases: Vec<Case>,
}

impl GridFactor {
    /// Whether this is a case factor (no `path`).
    pub fn is_cases(&self) -> bool {
        self.path.is_empty()
    }

    /// The factor's column name in `runs.csv` and its key in the summary: a path factor's
    /// path, a case factor's name.
    pub fn column(&self) -> &str {
        if self.is_cases() {
            self.name.as_deref().unwrap_or("")
        } else {
            &self.path
        }
    }

    /// Number of levels (a case factor's cases).
    pub fn len(&self) -> usize {
        if self.is_cases() {
            self.cases.len()
        } else {
            self.levels.len()
        }
    }

    /// Whether the factor has no level (refused when the spec is read).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Level `l` as the tables show it: a path factor's value, a case factor's label (a JSON
    /// string).
    pub fn level(&self, l: usize) -> Value {
        if self.is_cases() {
            self.cases
                .get(l)
                .map_or(Value::Null, |c| Value::String(c.label.clone()))
        } else {
            self.levels.get(l).cloned().unwrap_or(Value::Null)
        }
    }
}

/// One case of a case factor: a label, fields removed from the scenario and fields set in it.
/// In a run of the case, the `remove` paths are removed first, then the `set` paths are set,
/// shorter paths first (a table before the fields inside it; paths of equal depth in key
/// order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// The case's name in `runs.csv` and the summary (unique within its factor).
    pub label: String,
    /// Field path → value (a quoted key in TOML: `{ "control.k_p" = 0.0 }`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub set: BTreeMap<String, Value>,
    /// Field paths to remove (optional sections such as `observer`, or fields that then take
    /// their defaults). A field the scenario does not have is left as it is.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub remove: Vec<String>,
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
    pub(super) fn draw(&self, rng: &mut ChaCha8Rng) -> f64 {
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
    pub(super) fn sample(&self) -> f64 {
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
    /// A scenario name or path (text), or the scenario itself (a `[base]` table).
    base: toml::Value,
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
    /// The base scenario as written in the spec (built-in name or path), or [`INLINE_BASE`]
    /// for a base given as a `[base]` table.
    pub base: String,
    /// Horizon override (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_final_s: Option<f64>,
    /// Runs per grid cell.
    pub runs: u64,
    /// Master seed.
    pub seed: u64,
    /// Give every noise fault and the network a fresh seed in each run.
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
    /// Parses a spec: its fields, finite numbers in its levels and `set` tables, and the base
    /// scenario (`load_base`). `origin` names the file in errors (and gives the default name);
    /// `base_dir` resolves a relative `base` path. The levels and cases are checked against the
    /// base by [`CampaignSpec::from_toml_str`], which builds the spec's plan.
    pub(super) fn parse(text: &str, origin: &str, base_dir: &Path) -> Result<Self, CampaignError> {
        let file: SpecFile = toml::from_str(text)
            .map_err(|e| spec_err(origin, crate::scenario::toml_error_line(text, &e)))?;
        // JSON levels cannot hold NaN or infinities (they would silently become null, i.e. the
        // field's default): find them in the TOML itself and refuse them by name.
        if let Ok(toml::Value::Table(doc)) = toml::from_str::<toml::Value>(text)
            && let Some(toml::Value::Array(grid)) = doc.get("grid")
        {
            for (k, g) in grid.iter().enumerate() {
                if let Some(toml::Value::Array(levels)) = g.get("levels") {
                    for (l, v) in levels.iter().enumerate() {
                        if let Some(bad) = non_finite(v) {
                            return Err(spec_err(
                                origin,
                                format!(
                                    "grid[{k}].levels[{l}]: expected finite numbers, found {bad}"
                                ),
                            ));
                        }
                    }
                }
                let Some(toml::Value::Array(cases)) = g.get("cases") else {
                    continue;
                };
                for (c, case) in cases.iter().enumerate() {
                    let Some(toml::Value::Table(set)) = case.get("set") else {
                        continue;
                    };
                    for (key, v) in set {
                        if let Some(bad) = non_finite(v) {
                            return Err(spec_err(
                                origin,
                                format!(
                                    "grid[{k}].cases[{c}].set.{}: expected finite numbers, found {bad}",
                                    quoted_key(key)
                                ),
                            ));
                        }
                    }
                }
            }
        }
        let (base, scenario) = match &file.base {
            toml::Value::String(name) => (name.clone(), load_base(name, origin, base_dir)?),
            toml::Value::Table(_) => (INLINE_BASE.to_string(), inline_base(text, origin)?),
            other => {
                return Err(spec_err(
                    origin,
                    format!(
                        "field `base`: expected a built-in scenario name, a path to a scenario .toml or a [base] table, found {other}"
                    ),
                ));
            }
        };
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
            base,
            t_final_s: file.t_final_s,
            runs: file.runs,
            seed: file.seed,
            reseed_noise: file.reseed_noise,
            grid: file.grid,
            random: file.random,
            scenario,
            origin: origin.to_string(),
        };
        Ok(spec)
    }

    /// The spec with `--runs` / `--seed` applied.
    pub fn resolved(&self, opts: &CampaignOptions) -> Result<Self, CampaignError> {
        let mut s = self.clone();
        if let Some(r) = opts.runs {
            if r == 0 {
                return Err(option_err(
                    "--runs",
                    "expected at least 1 run per cell, found 0",
                ));
            }
            s.runs = r;
        }
        if let Some(seed) = opts.seed {
            if seed > MAX_SEED {
                return Err(option_err(
                    "--seed",
                    format!("expected a seed between 0 and {MAX_SEED}, found {seed}"),
                ));
            }
            s.seed = seed;
        }
        Ok(s)
    }

    /// Whether `runs.csv` has the resilience columns ([`super::RESILIENCE_COLUMNS`]): the base
    /// scenario has a `[detector]`.
    pub fn resilience_columns(&self) -> bool {
        self.scenario.detector.is_some()
    }

    /// Number of grid cells (1 without grid factors).
    pub fn cells(&self) -> u64 {
        self.grid
            .iter()
            .map(|g| g.len() as u64)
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

    /// The spec without `runs` as canonical JSON: object keys sorted, no whitespace, integers
    /// as integers and other numbers in shortest round-trip form. It depends only on the
    /// spec's values, not on how any file was formatted.
    pub fn canonical_json(&self) -> Result<String, CampaignError> {
        let mut s = self.clone();
        s.runs = 0;
        let v = serde_json::to_value(&s)
            .map_err(|e| spec_err(&self.origin, format!("cannot serialise the spec: {e}")))?;
        let mut out = String::new();
        canonical(&v, &mut out);
        Ok(out)
    }

    /// FNV-1a hash (16 hex digits) of [`CampaignSpec::canonical_json`]: equal hashes mean the
    /// same campaign, up to its length (`runs`).
    pub fn hash_hex(&self) -> Result<String, CampaignError> {
        Ok(format!("{:016x}", fnv1a(self.canonical_json()?.as_bytes())))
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

/// A scenario error without its `origin:` prefix (the campaign error adds its own context).
pub(super) fn scenario_text(e: &ScenarioError) -> String {
    match e {
        ScenarioError::Invalid { error, .. } => error.to_string(),
        ScenarioError::Design { message, .. } => format!("observer gain design failed: {message}"),
        other => other.to_string(),
    }
}

/// The base scenario a spec names: a built-in, or a scenario file relative to `base_dir`.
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
                "field `base`: expected a built-in scenario (`fov scenarios` lists them) or a path to a scenario .toml, found `{base}` (no file {})",
                path.display()
            ),
        ));
    }
    Scenario::from_path(&path).map_err(wrap)
}

/// What [`CampaignSpec::base`] holds for a base scenario given in the spec as a `[base]` table.
pub const INLINE_BASE: &str = "[base]";

/// The base scenario given as the `[base]` table of the spec `text`, parsed and validated.
/// Errors name `base` and then the scenario's field, as for a base file
/// (`` field `base`: in the [base] table: field `control.k_p`: ... ``), with the line and column in
/// `text` for what the parser finds.
fn inline_base(text: &str, origin: &str) -> Result<Scenario, CampaignError> {
    #[derive(Deserialize)]
    struct WithBase {
        base: Scenario,
    }
    let wrap = |m: String| spec_err(origin, format!("field `base`: in the [base] table: {m}"));
    let parsed = toml::Deserializer::parse(text)
        .map_err(|e| spec_err(origin, crate::scenario::toml_error_line(text, &e)))?;
    let with: WithBase = serde_path_to_error::deserialize(parsed).map_err(|e| {
        let path = e.path().to_string();
        let at = crate::scenario::toml_error_line(text, e.inner());
        match path.strip_prefix("base.") {
            Some(field) => wrap(format!("field `{field}`: {at}")),
            None => wrap(at),
        }
    })?;
    let scenario = with.base;
    scenario
        .validate()
        .map_err(|error| wrap(error.to_string()))?;
    Ok(scenario)
}

/// Checks that a scenario builds; the error is the scenario's complaint.
pub(super) fn validate(s: &Scenario) -> Result<(), String> {
    s.build().map(|_| ()).map_err(|e| scenario_text(&e))
}

/// FNV-1a (64 bits) of `bytes`: the campaign's spec hash and a deployment's run hash.
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Appends the canonical JSON text of `v` to `out`.
fn canonical(v: &Value, out: &mut String) {
    match v {
        Value::Null => out.push_str("null"),
        Value::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                let _ = write!(out, "{i}");
            } else if let Some(u) = n.as_u64() {
                let _ = write!(out, "{u}");
            } else {
                let _ = write!(out, "{:?}", n.as_f64().unwrap_or(f64::NAN));
            }
        }
        Value::String(s) => out.push_str(&Value::String(s.clone()).to_string()),
        Value::Array(a) => {
            out.push('[');
            for (k, x) in a.iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                canonical(x, out);
            }
            out.push(']');
        }
        Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            out.push('{');
            for (k, key) in keys.into_iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                out.push_str(&Value::String(key.clone()).to_string());
                out.push(':');
                canonical(&m[key], out);
            }
            out.push('}');
        }
    }
}

/// Overrides of a spec's fields, and how to run it.
#[derive(Debug, Clone, Default)]
pub struct CampaignOptions {
    /// Runs per grid cell (overrides `runs`).
    pub runs: Option<u64>,
    /// Worker threads, 1 ..= [`max_threads`] (default: `RAYON_NUM_THREADS` or the number of
    /// CPUs).
    pub threads: Option<usize>,
    /// Master seed (overrides `seed`).
    pub seed: Option<u64>,
    /// `(I, N)`: run only the runs with index ≡ I (mod N), 0 ≤ I < N.
    pub shard: Option<(u64, u64)>,
    /// Stops the campaign when raised: no run starts after it, runs in flight stop and are
    /// dropped, and the call returns [`CampaignError::Interrupted`].
    pub interrupt: Option<Interrupt>,
}

/// The largest `--threads` accepted: 4 per CPU, at most 1024 (the scenario's bound, shared).
pub use crate::scenario::max_threads;

/// The worker count: `threads` checked against 1 ..= [`max_threads`], or the default
/// (`RAYON_NUM_THREADS` if set to a positive number, else the number of CPUs).
pub(super) fn check_threads(threads: Option<usize>) -> Result<usize, CampaignError> {
    let max = max_threads();
    match threads {
        Some(0) => Err(option_err(
            "--threads",
            "expected at least 1 thread, found 0",
        )),
        Some(t) if t > max => Err(option_err(
            "--threads",
            format!(
                "expected at most {max} worker threads (4 per CPU, at most 1024; this machine has {} CPU{}), found {t}",
                max.div_ceil(4),
                if max.div_ceil(4) == 1 { "" } else { "s" }
            ),
        )),
        Some(t) => Ok(t),
        None => Ok(std::env::var("RAYON_NUM_THREADS")
            .ok()
            .and_then(|v| v.trim().parse::<usize>().ok())
            .filter(|&t| t > 0)
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
            .min(max)),
    }
}

/// Parses `--shard I/N` (I is 0-based: 0 ≤ I < N).
pub fn parse_shard(text: &str) -> Result<(u64, u64), CampaignError> {
    let bad = |why: &str| {
        option_err(
            "--shard",
            format!("expected I/N with 0 <= I < N (I is 0-based, e.g. 0/4), found `{text}`{why}"),
        )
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

pub(super) fn check_shard(shard: Option<(u64, u64)>) -> Result<Option<(u64, u64)>, CampaignError> {
    match shard {
        Some((i, n)) if n == 0 || i >= n => Err(option_err(
            "--shard",
            format!("expected I/N with 0 <= I < N (I is 0-based), found `{i}/{n}`"),
        )),
        s => Ok(s),
    }
}

/// A `set` key as errors name it: `"sensing.model"` (quoted as TOML would).
pub(super) fn quoted_key(key: &str) -> String {
    Value::String(key.to_string()).to_string()
}

/// The first non-finite float inside `v`, if any.
fn non_finite(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) if !x.is_finite() => Some(*x),
        toml::Value::Array(a) => a.iter().find_map(non_finite),
        toml::Value::Table(t) => t.values().find_map(non_finite),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> CampaignSpec {
        CampaignSpec::from_toml_str(text, "t.toml", Path::new(".")).unwrap()
    }

    const BASE: &str = "base = \"paper-nominal\"\nt_final_s = 1.0\nruns = 2\nseed = 5\n[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.5]\n";

    #[test]
    fn the_hash_ignores_formatting_and_runs_but_not_values() {
        let a = spec(BASE);
        // Same values, other TOML layout (inline table, comments, key order, spacing).
        let b = spec(
            "# a comment\nseed = 5\nruns = 7\nt_final_s = 1.0\nbase = \"paper-nominal\"\ngrid = [ { levels = [ 1.0 , 2.5 ], path = \"control.k_p\" } ]\n",
        );
        assert_eq!(a.hash_hex().unwrap(), b.hash_hex().unwrap());
        let c = spec(&BASE.replace("2.5", "2.0"));
        assert_ne!(a.hash_hex().unwrap(), c.hash_hex().unwrap());
        let d = spec(&BASE.replace("seed = 5", "seed = 6"));
        assert_ne!(a.hash_hex().unwrap(), d.hash_hex().unwrap());
        // Keys are sorted and floats keep their shortest round-trip form.
        let j = a.canonical_json().unwrap();
        assert!(j.starts_with("{\"base\":\"paper-nominal\",\"description\":\"\",\"grid\":[{\"levels\":[1.0,2.5],\"path\":\"control.k_p\"}]"), "{j}");
        assert!(j.contains("\"runs\":0"), "{j}");
    }

    #[test]
    fn canonical_json_sorts_nested_keys_and_prints_numbers_exactly() {
        let v: Value = serde_json::json!({"b": [1, 0.1, 1e300, -0.0], "a": {"z": true, "y": null}});
        let mut out = String::new();
        canonical(&v, &mut out);
        assert_eq!(
            out,
            "{\"a\":{\"y\":null,\"z\":true},\"b\":[1,0.1,1e300,-0.0]}"
        );
    }

    #[test]
    fn thread_counts_are_bounded() {
        assert_eq!(check_threads(Some(1)).unwrap(), 1);
        let max = max_threads();
        assert!((4..=1024).contains(&max));
        assert_eq!(check_threads(Some(max)).unwrap(), max);
        let e = check_threads(Some(100_000)).unwrap_err().to_string();
        assert!(
            e.starts_with("--threads:") && e.contains("100000") && e.contains(&max.to_string()),
            "{e}"
        );
        assert!(check_threads(Some(0)).is_err());
        let d = check_threads(None).unwrap();
        assert!((1..=max).contains(&d));
    }
}
