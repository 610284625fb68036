//! Fuzz tests of the scenario and campaign-spec front end: random and mutated inputs must
//! either load, build and run (with a short, capped step count) or be refused with an error
//! that names a field present in the input (or, for a syntax error, a line) — never panic,
//! never hang, never start a run longer than the file's step limit.
//!
//! Each property runs a fixed number of cases ([`ProptestConfig::cases`]); failing inputs are
//! saved by proptest under `proptest-regressions/` and replayed first on the next run.
//!
//! The exact regressions at the end pin individual inputs the fuzzing is built around.

use fov_sim::campaign::{CampaignError, CampaignOptions, CampaignSpec};
use fov_sim::run::{RunOptions, Summary, run_built};
use fov_sim::scenario::{BUILTINS, Built, Scenario, ScenarioError};
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, FileFailurePersistence};
use std::collections::HashMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, Once};
use std::thread::ThreadId;
use std::time::{Duration, Instant};
use toml::{Table, Value};

/// Steps actually simulated for a scenario that loads: enough to meet a non-finite state
/// (huge gains, positions or faults blow up within a few steps), short enough for CI.
const RUN_CAP: u64 = 12;

/// A case taking longer than this is a hang: the watchdog prints the input and aborts.
const HANG_LIMIT: Duration = Duration::from_secs(120);

/// The proptest configuration of a property: `cases` cases, failing seeds saved to
/// `proptest-regressions/fuzz-<name>.txt` (relative to this crate, where cargo runs its tests)
/// and replayed first on the next run.
fn config(cases: u32, name: &'static str) -> ProptestConfig {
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

// ------------------------------------------------------------------------------------------
// Watchdog: a case that does not finish is reported with its input instead of hanging CI.

type Watched = HashMap<ThreadId, (Instant, String)>;

fn watched() -> &'static Mutex<Watched> {
    static W: std::sync::OnceLock<Mutex<Watched>> = std::sync::OnceLock::new();
    W.get_or_init(|| Mutex::new(HashMap::new()))
}

/// Marks the current thread as working on `input` until the guard is dropped.
struct Watch;

impl Watch {
    fn start(input: &str) -> Self {
        static SPAWN: Once = Once::new();
        SPAWN.call_once(|| {
            std::thread::spawn(|| {
                loop {
                    std::thread::sleep(Duration::from_millis(500));
                    let w = watched().lock().unwrap_or_else(|e| e.into_inner());
                    for (start, input) in w.values() {
                        if start.elapsed() > HANG_LIMIT {
                            eprintln!(
                                "fuzz: a case has run for more than {HANG_LIMIT:?} (a hang); its input:\n{input}"
                            );
                            std::process::abort();
                        }
                    }
                }
            });
        });
        watched().lock().unwrap_or_else(|e| e.into_inner()).insert(
            std::thread::current().id(),
            (Instant::now(), input.to_string()),
        );
        Watch
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        watched()
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(&std::thread::current().id());
    }
}

fn panic_text(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(non-string panic payload)".into())
}

/// Runs `f`, turning a panic into an error that carries `what` and the panic message.
fn no_panic<T>(what: &str, f: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| format!("{what} panicked: {}", panic_text(p)))
}

// ------------------------------------------------------------------------------------------
// Field paths in a parsed document

#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

/// `faults[1].amplitude` → [Key(faults), Index(1), Key(amplitude)]; `.` is the root.
fn parse_field_path(p: &str) -> Option<Vec<Seg>> {
    if p == "." {
        return Some(Vec::new());
    }
    let mut segs = Vec::new();
    for part in p.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() {
            return None;
        }
        segs.push(Seg::Key(key.to_string()));
        while let Some(r) = rest.strip_prefix('[') {
            let end = r.find(']')?;
            segs.push(Seg::Index(r[..end].parse().ok()?));
            rest = &r[end + 1..];
        }
        if !rest.is_empty() {
            return None;
        }
    }
    Some(segs)
}

fn resolve<'a>(doc: &'a Value, segs: &[Seg]) -> Option<&'a Value> {
    let mut cur = doc;
    for s in segs {
        cur = match (s, cur) {
            (Seg::Key(k), Value::Table(t)) => t.get(k)?,
            (Seg::Index(i), Value::Array(a)) => a.get(*i)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// Whether `path` names a value of `doc`, or (with `allow_absent`) an absent key of a table
/// that exists (a field required by another one's value, reported as found "nothing").
fn path_in_doc(doc: &Value, path: &str, allow_absent: bool) -> bool {
    let Some(segs) = parse_field_path(path) else {
        return false;
    };
    if resolve(doc, &segs).is_some() {
        return true;
    }
    allow_absent
        && matches!(segs.last(), Some(Seg::Key(_)))
        && matches!(resolve(doc, &segs[..segs.len() - 1]), Some(Value::Table(_)))
}

/// The path of a parse error's leading ``field `path`: `` (serde's location of the error).
fn leading_field(message: &str) -> Option<&str> {
    let rest = message.strip_prefix("field `")?;
    let end = rest.find("`: ")?;
    Some(&rest[..end])
}

fn names_a_line(message: &str) -> bool {
    message.contains("line ")
}

// ------------------------------------------------------------------------------------------
// The scenario contract

/// What happened to one input, for the statistics a property may want to check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    /// Refused by the parser (syntax or type).
    Parse,
    /// Refused by validation, naming a field.
    Invalid,
    /// Validated, but the H∞ design failed.
    Design,
    /// Built and ran to the (capped) end.
    Ran,
    /// Built, ran and stopped on a numerical failure.
    Stopped,
}

/// Fields with defaults that a validation error may name when the file leaves them out,
/// because another field's value conflicts with the default.
const DEFAULTED_CROSS_CHECKS: &[&str] = &["adaptive.k_min", "adaptive.k_max", "adaptive.k_initial"];

/// Checks a scenario error against `doc` (the input as parsed TOML, `None` when the input is
/// not even a TOML table): it names the origin, and a field of the input or a line.
fn check_error(e: &ScenarioError, origin: &str, doc: Option<&Value>) -> Result<Outcome, String> {
    let text = e.to_string();
    if !text.starts_with(&format!("{origin}: ")) {
        return Err(format!("the error does not start with the origin: {text}"));
    }
    match e {
        ScenarioError::Parse { message, .. } => {
            match leading_field(message) {
                Some(path) => {
                    if let Some(doc) = doc
                        && !path_in_doc(doc, path, false)
                    {
                        return Err(format!(
                            "parse error names `{path}`, which is not in the input: {text}"
                        ));
                    }
                }
                None if !names_a_line(message) => {
                    return Err(format!(
                        "parse error names neither a field nor a line: {text}"
                    ));
                }
                None => {}
            }
            Ok(Outcome::Parse)
        }
        ScenarioError::Invalid { error, .. } => {
            let field = &error.field;
            if e.field() != Some(field.as_str()) {
                return Err(format!("ScenarioError::field() disagrees: {text}"));
            }
            if !text.contains(&format!("field `{field}`: expected ")) {
                return Err(format!("message does not name field `{field}`: {text}"));
            }
            let doc =
                doc.ok_or_else(|| format!("validation error on an unparsable input: {text}"))?;
            // A field left at its default may be named by a check against another field
            // (`k_min = 30` without `k_max`: "adaptive.k_max: expected k_max >= k_min").
            let defaulted = DEFAULTED_CROSS_CHECKS.contains(&field.as_str());
            if !path_in_doc(doc, field, error.found == "nothing" || defaulted) {
                return Err(format!(
                    "validation error names `{field}`, which is not in the input: {text}"
                ));
            }
            Ok(Outcome::Invalid)
        }
        ScenarioError::Design { .. } => {
            let has_observer = doc.and_then(|d| resolve(d, &[Seg::Key("observer".into())]));
            if !text.contains("field `observer`") || has_observer.is_none() {
                return Err(format!("design error without an observer: {text}"));
            }
            Ok(Outcome::Design)
        }
        other => Err(format!("unexpected error kind: {other}")),
    }
}

/// The non-finite numbers a completed run may report: none, except the smallest side distance
/// of a run without edges (a minimum over nothing).
fn check_summary(s: &Summary, built: &Built) -> Result<Outcome, String> {
    if s.steps > built.steps {
        return Err(format!("ran {} steps of {}", s.steps, built.steps));
    }
    if s.robots != built.graph.robots() || s.edges != built.graph.edge_count() {
        return Err("summary shape differs from the graph".into());
    }
    if let Some(stop) = &s.stopped {
        if stop.reason.is_empty() {
            return Err("stopped without a reason".into());
        }
        return Ok(Outcome::Stopped);
    }
    if s.steps != built.steps {
        return Err(format!(
            "finished after {} of {} steps without saying why",
            s.steps, built.steps
        ));
    }
    let mut numbers = vec![
        ("t_final_s", s.t_final_s),
        ("lyapunov_initial", s.lyapunov_initial),
        ("lyapunov_final", s.lyapunov_final),
        ("lyapunov_rate_excess_max", s.lyapunov_rate_excess_max),
        ("dissipation_min", s.dissipation_min),
        ("cost_F_final", s.cost_F_final),
        ("cost_F_reducible_final", s.cost_F_reducible_final),
        ("cancellation_residual_max", s.cancellation_residual_max),
        ("max_e_tilde_m", s.max_e_tilde_m),
        ("max_estimate_error_m", s.max_estimate_error_m),
    ];
    if s.edges > 0 {
        numbers.push(("min_side_distance_m", s.min_side_distance_m));
    }
    numbers.extend(s.gains_final.iter().map(|g| ("gains_final", g.2)));
    if let Some((name, v)) = numbers.iter().find(|(_, v)| !v.is_finite()) {
        return Err(format!(
            "a completed run reports {name} = {v} without `stopped`"
        ));
    }
    Ok(Outcome::Ran)
}

/// Builds and runs a scenario that validated: the build succeeds unless the H∞ design fails,
/// the step count is within [1, max_steps], and a capped run ends cleanly.
fn build_and_run(s: &Scenario, origin: &str, doc: Option<&Value>) -> Result<Outcome, String> {
    let steps = s.step_count();
    if steps == 0 || steps > s.max_steps {
        return Err(format!(
            "validated with a step count of {steps} (max_steps = {})",
            s.max_steps
        ));
    }
    let built = match no_panic("Scenario::build", || s.build())? {
        Ok(b) => b,
        Err(e @ ScenarioError::Design { .. }) => return check_error(&e, &s.name, doc),
        Err(e) => return Err(format!("validated, but build refused it: {e}")),
    };
    let _ = origin;
    if built.steps != steps {
        return Err(format!(
            "built {} steps, step_count says {steps}",
            built.steps
        ));
    }
    let mut capped = built;
    capped.steps = capped.steps.min(RUN_CAP);
    let result = no_panic("run_built", || {
        run_built(&capped, &RunOptions::streaming(3), &mut [])
    })?
    .map_err(|e| format!("a run without outputs failed: {e}"))?;
    check_summary(&result.summary, &capped)
}

/// The whole contract for one TOML text.
fn check_toml(text: &str, origin: &str) -> Result<Outcome, String> {
    let _watch = Watch::start(text);
    let doc = toml::from_str::<Table>(text).ok().map(Value::Table);
    match no_panic("Scenario::from_toml_str", || {
        Scenario::from_toml_str(text, origin)
    })? {
        Ok(s) => {
            if doc.is_none() {
                return Err("loaded a text that is not a TOML table".into());
            }
            build_and_run(&s, origin, doc.as_ref())
        }
        Err(e) => check_error(&e, origin, doc.as_ref()),
    }
}

/// The contract for the JSON form of `doc` (non-finite numbers become `null`): it loads, or
/// the error names a field of the input. (What loads is built and run through the TOML form.)
fn check_json(doc: &Table, origin: &str) -> Result<Option<Scenario>, String> {
    let json = serde_json::to_string(doc).map_err(|e| format!("cannot write JSON: {e}"))?;
    let _watch = Watch::start(&json);
    let jdoc: Value = Value::Table(json_as_toml(
        &serde_json::from_str::<serde_json::Value>(&json).map_err(|e| e.to_string())?,
    ));
    match no_panic("Scenario::from_json_str", || {
        Scenario::from_json_str(&json, origin)
    })? {
        Ok(s) => Ok(Some(s)),
        Err(e) => {
            // JSON errors name the serde path (`.` for the root) and a line and column.
            if let ScenarioError::Parse { message, .. } = &e {
                if !names_a_line(message) {
                    return Err(format!("JSON parse error without a line: {e}"));
                }
                if let Some(path) = leading_field(message)
                    && !path_in_doc(&jdoc, path, false)
                {
                    return Err(format!(
                        "JSON parse error names `{path}`, not in the input: {e}"
                    ));
                }
                return Ok(None);
            }
            check_error(&e, origin, Some(&jdoc))?;
            Ok(None)
        }
    }
}

/// A JSON object as a TOML table (null becomes the string "null": only paths matter here).
fn json_as_toml(v: &serde_json::Value) -> Table {
    fn conv(v: &serde_json::Value) -> Value {
        match v {
            serde_json::Value::Null => Value::String("null".into()),
            serde_json::Value::Bool(b) => Value::Boolean(*b),
            serde_json::Value::Number(n) => n
                .as_i64()
                .map(Value::Integer)
                .unwrap_or_else(|| Value::Float(n.as_f64().unwrap_or(0.0))),
            serde_json::Value::String(s) => Value::String(s.clone()),
            serde_json::Value::Array(a) => Value::Array(a.iter().map(conv).collect()),
            serde_json::Value::Object(o) => {
                Value::Table(o.iter().map(|(k, v)| (k.clone(), conv(v))).collect())
            }
        }
    }
    match conv(v) {
        Value::Table(t) => t,
        _ => Table::new(),
    }
}

fn all_finite(v: &Value) -> bool {
    match v {
        Value::Float(f) => f.is_finite(),
        Value::Array(a) => a.iter().all(all_finite),
        Value::Table(t) => t.values().all(all_finite),
        _ => true,
    }
}

// ------------------------------------------------------------------------------------------
// Generators: numbers and values

/// The numbers every numeric field is tried with: zeros, negatives, non-finite, extremes.
const WILD_F64: [f64; 15] = [
    0.0,
    -0.0,
    -1.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    1e-300,
    f64::MAX,
    f64::MIN_POSITIVE,
    5e-324,
    1e308,
    1e6,
    -1e-9,
];

/// A number from [`WILD_F64`], or any double. (An index into a table rather than a
/// `prop_oneof!`: a union's value tree clones the runner once per arm, which makes generation
/// of a scenario with hundreds of numbers slow.)
fn wild_f64() -> BoxedStrategy<f64> {
    (0..WILD_F64.len() + 3, any::<f64>())
        .prop_map(|(i, x)| WILD_F64.get(i).copied().unwrap_or(x))
        .boxed()
}

/// A value of the wrong type for most fields.
fn garbage_value() -> BoxedStrategy<Value> {
    (0..8usize)
        .prop_map(|i| match i {
            0 => Value::String("x".into()),
            1 => Value::String(String::new()),
            2 => Value::Boolean(true),
            3 => Value::Integer(-1),
            4 => Value::Integer(i64::MAX),
            5 => Value::Array(Vec::new()),
            6 => Value::Table(Table::new()),
            _ => Value::Array(vec![Value::Float(1.0)]),
        })
        .boxed()
}

/// How often a generated field is broken: 0 = never (a valid scenario by construction).
#[derive(Debug, Clone, Copy)]
struct Chaos(u32);

impl Chaos {
    /// Percent of fields that get a wild value (of the right type).
    fn wild(self) -> u32 {
        [0, 3, 15][self.0 as usize]
    }
    /// Percent of fields that get a value of the wrong type, or an unknown key.
    fn garbage(self) -> u32 {
        [0, 1, 4][self.0 as usize]
    }
}

/// `good` most of the time, a wild number (or garbage) at the chaos rates.
fn float(c: Chaos, good: impl Strategy<Value = f64> + 'static) -> BoxedStrategy<Value> {
    let good = good.prop_map(Value::Float);
    if c.0 == 0 {
        return good.boxed();
    }
    let wild = wild_f64().prop_map(Value::Float);
    (0..100u32, good, wild, garbage_value())
        .prop_map(move |(r, g, w, x)| {
            if r < c.garbage() {
                x
            } else if r < c.garbage() + c.wild() {
                w
            } else {
                g
            }
        })
        .boxed()
}

/// A value that is present with probability `present` percent.
fn opt(present: u32, s: BoxedStrategy<Value>) -> BoxedStrategy<Option<Value>> {
    (0..100u32, s)
        .prop_map(move |(r, v)| (r < present).then_some(v))
        .boxed()
}

/// One of `good` (strings), or with the chaos rates a bad spelling or garbage.
fn word(c: Chaos, good: &'static [&'static str]) -> BoxedStrategy<Value> {
    let pick = prop::sample::select(good).prop_map(|s| Value::String(s.into()));
    if c.0 == 0 {
        return pick.boxed();
    }
    let bad = prop::sample::select(&["", "EULER", "Sine", "nope", "in_edge_descent"][..])
        .prop_map(|s| Value::String(s.into()));
    (0..100u32, pick, bad, garbage_value())
        .prop_map(move |(r, g, b, x)| {
            if r < c.garbage() {
                x
            } else if r < c.garbage() + c.wild() {
                b
            } else {
                g
            }
        })
        .boxed()
}

fn boolean(c: Chaos) -> BoxedStrategy<Value> {
    let b = any::<bool>().prop_map(Value::Boolean);
    if c.0 == 0 {
        return b.boxed();
    }
    (0..100u32, b, garbage_value())
        .prop_map(move |(r, b, x)| if r < c.garbage() { x } else { b })
        .boxed()
}

/// An integer field: `good` most of the time, else zero, negative or extreme.
fn integer(c: Chaos, good: impl Strategy<Value = i64> + 'static) -> BoxedStrategy<Value> {
    let good = good.prop_map(Value::Integer);
    if c.0 == 0 {
        return good.boxed();
    }
    const WILD: [i64; 6] = [
        0,
        -1,
        i64::MIN,
        i64::MAX,
        1_000_000_000_000,
        1_000_000_000_001,
    ];
    let wild = (0..WILD.len() + 1, any::<i64>())
        .prop_map(|(i, x)| WILD.get(i).copied().unwrap_or(x))
        .prop_map(Value::Integer);
    (0..100u32, good, wild, garbage_value())
        .prop_map(move |(r, g, w, x)| {
            if r < c.garbage() {
                x
            } else if r < c.garbage() + c.wild() {
                w
            } else {
                g
            }
        })
        .boxed()
}

/// A table from optional entries; with chaos, sometimes an unknown key too.
fn table(
    c: Chaos,
    entries: Vec<(&'static str, BoxedStrategy<Option<Value>>)>,
) -> BoxedStrategy<Value> {
    let unknown = opt(
        if c.0 == 0 { 0 } else { c.garbage() },
        Just(Value::Integer(1)).boxed(),
    );
    (entries, unknown)
        .prop_map(|(entries, unknown)| {
            let mut t = Table::new();
            for (k, v) in entries {
                if let Some(v) = v {
                    t.insert(k.to_string(), v);
                }
            }
            if let Some(v) = unknown {
                t.insert("bogus_key".into(), v);
            }
            Value::Table(t)
        })
        .boxed()
}

fn always(s: BoxedStrategy<Value>) -> BoxedStrategy<Option<Value>> {
    s.prop_map(Some).boxed()
}

// ------------------------------------------------------------------------------------------
// Generators: scenario sections

fn robot_numbers(c: Chaos, n: usize) -> BoxedStrategy<Value> {
    integer(c, 1..=(n.max(1) as i64))
}

fn robot(c: Chaos) -> BoxedStrategy<Value> {
    // heading_rad, heading_deg, neither or (a conflict, with chaos) both.
    let both = if c.0 == 0 { 0 } else { 1 };
    let heading = (0..9 + both).prop_map(|i| match i {
        0..=2 => (true, false),
        3..=5 => (false, true),
        6..=8 => (false, false),
        _ => (true, true),
    });
    (
        prop::collection::vec(float(c, -20.0..20.0), 2..=2),
        heading,
        float(c, -4.0..4.0),
        float(c, -400.0..400.0),
        opt(if c.0 == 0 { 0 } else { c.garbage() }, garbage_value()),
    )
        .prop_map(|(pos, (rad, deg), r, d, wrong_pos)| {
            let mut t = Table::new();
            t.insert("position_m".into(), wrong_pos.unwrap_or(Value::Array(pos)));
            if rad {
                t.insert("heading_rad".into(), r);
            }
            if deg {
                t.insert("heading_deg".into(), d);
            }
            Value::Table(t)
        })
        .boxed()
}

fn edges(c: Chaos, n: usize) -> BoxedStrategy<Value> {
    let n = n as i64;
    let good = (1..=n.max(1), 1..n.max(2)).prop_map(move |(i, d)| {
        // A distinct head: i + d wrapped into 1..=n.
        let j = (i - 1 + d) % n.max(1) + 1;
        (i, j)
    });
    let bad = (-1..=n + 2, -1..=n + 2);
    let pair = if c.0 == 0 {
        good.boxed()
    } else {
        prop_oneof![100 - c.wild() => good, c.wild() => bad].boxed()
    };
    let dup = if c.0 == 0 { 0 } else { c.wild() };
    (
        prop::collection::vec(pair, 0..=10),
        0..100u32,
        any::<prop::sample::Index>(),
    )
        .prop_map(move |(mut pairs, r, k)| {
            if c.0 == 0 {
                let mut seen = std::collections::BTreeSet::new();
                pairs.retain(|p| seen.insert(*p));
                // Without two robots there is no edge.
                if n < 2 {
                    pairs.clear();
                }
            } else if r < dup && !pairs.is_empty() {
                let p = pairs[k.index(pairs.len())];
                pairs.push(p);
            }
            Value::Array(
                pairs
                    .into_iter()
                    .map(|(i, j)| Value::Array(vec![Value::Integer(i), Value::Integer(j)]))
                    .collect(),
            )
        })
        .boxed()
}

fn turn(c: Chaos) -> BoxedStrategy<Value> {
    (
        0.0..5.0f64,
        0.01..5.0f64,
        float(c, -1.0..1.0),
        0..100u32,
        wild_f64(),
    )
        .prop_map(move |(start, len, yaw, r, w)| {
            let mut t = Table::new();
            let (start, end) = if r < c.wild() {
                // A wild end (before the start, NaN, ...).
                (start, w)
            } else if r < 2 * c.wild() {
                (w, start + len)
            } else {
                (start, start + len)
            };
            t.insert("start_s".into(), Value::Float(start));
            t.insert("end_s".into(), Value::Float(end));
            t.insert("yaw_rate_rps".into(), yaw);
            Value::Table(t)
        })
        .boxed()
}

fn leader(c: Chaos, n: usize) -> BoxedStrategy<Value> {
    let need = if c.0 == 0 { 100 } else { 100 - c.wild() };
    (
        robot_numbers(c, n),
        word(c, &["velocity", "unicycle"]),
        opt(need, always_vec(float(c, -1.0..1.0), 3, c)),
        opt(need, float(c, -1.0..1.0)),
        prop::collection::vec(turn(c), 0..=2),
    )
        .prop_map(|(robot, motion, velocity, speed, turns)| {
            let mut t = Table::new();
            t.insert("robot".into(), robot);
            let unicycle = motion.as_str() == Some("unicycle");
            t.insert("motion".into(), motion);
            if unicycle {
                if let Some(s) = speed {
                    t.insert("speed_mps".into(), s);
                }
                if !turns.is_empty() {
                    t.insert("turns".into(), Value::Array(turns));
                }
            } else if let Some(v) = velocity {
                t.insert("velocity".into(), v);
            }
            Value::Table(t)
        })
        .boxed()
}

/// An array of `len` items (with chaos, sometimes one too few or too many).
fn always_vec(item: BoxedStrategy<Value>, len: usize, c: Chaos) -> BoxedStrategy<Value> {
    let lens = if c.0 == 0 {
        Just(len).boxed()
    } else {
        prop_oneof![100 - c.garbage() => Just(len), c.garbage() => Just(len - 1), c.garbage() => Just(len + 1)].boxed()
    };
    lens.prop_flat_map(move |l| prop::collection::vec(item.clone(), l..=l))
        .prop_map(Value::Array)
        .boxed()
}

const SIGNALS: &[&str] = &["ramp", "sine", "step", "constant", "noise"];

fn fault(c: Chaos, n: usize) -> BoxedStrategy<Value> {
    // The signal's own fields are present unless chaos drops one.
    let need = if c.0 == 0 { 100 } else { 100 - c.wild() };
    // Fields of other signals are allowed and ignored.
    let other = if c.0 == 0 { 10 } else { 20 };
    (
        word(c, &["sensor", "actuator"]),
        prop::collection::vec(robot_numbers(c, n), if c.0 == 0 { 1..=3 } else { 0..=3 }),
        opt(70, word(c, &["x", "y", "both"])),
        word(c, SIGNALS),
        (
            float(c, -1.0..1.0),
            float(c, -2.0..2.0),
            float(c, 0.0..3.0),
            opt(50, float(c, -3.0..3.0)),
            float(c, -2.0..2.0),
            float(c, 0.0..1.0),
            opt(50, integer(c, 0..i64::MAX)),
            opt(30, float(c, 0.005..1.0)),
        ),
        (opt(40, float(c, 0.0..1.0)), opt(30, float(c, 1.0..5.0))),
        (0..100u32, 0..100u32),
    )
        .prop_map(
            move |(
                target,
                robots,
                axes,
                signal,
                (slope, amp, freq, phase, value, std_dev, seed, period),
                (start, end),
                (keep, extra),
            )| {
                let mut t = Table::new();
                t.insert("target".into(), target);
                let mut robots = robots;
                if c.0 == 0 {
                    // Each robot at most once per fault.
                    let mut seen = std::collections::BTreeSet::new();
                    robots.retain(|r| seen.insert(r.as_integer()));
                }
                t.insert("robots".into(), Value::Array(robots));
                if let Some(a) = axes {
                    t.insert("axes".into(), a);
                }
                let kind = signal.as_str().unwrap_or("").to_string();
                t.insert("signal".into(), signal);
                let mut own = |name: &str, v: Value, of: &[&str]| {
                    let mine = of.contains(&kind.as_str());
                    if (mine && keep < need) || (!mine && extra < other) {
                        t.insert(name.into(), v);
                    }
                };
                own("slope_per_s", slope, &["ramp"]);
                own("amplitude", amp, &["sine"]);
                own("frequency_hz", freq, &["sine"]);
                own("value", value, &["step", "constant"]);
                own("std_dev", std_dev, &["noise"]);
                if let Some(p) = phase {
                    t.insert("phase_rad".into(), p);
                }
                if let Some(s) = seed {
                    t.insert("seed".into(), s);
                }
                if let Some(p) = period {
                    t.insert("period_s".into(), p);
                }
                if let Some(s) = start {
                    t.insert("start_s".into(), s);
                }
                if let Some(e) = end {
                    t.insert("end_s".into(), e);
                }
                Value::Table(t)
            },
        )
        .boxed()
}

fn matrix2(c: Chaos, range: std::ops::Range<f64>) -> BoxedStrategy<Value> {
    let row = prop::collection::vec(float(c, range), 2..=2).prop_map(Value::Array);
    prop::collection::vec(row, 2..=2)
        .prop_map(Value::Array)
        .boxed()
}

/// `[observer]`: absent or fixed gains; with `hinf_only` the H∞ design (kept apart: each
/// design solves SDPs, up to seconds in a debug build).
fn observer(c: Chaos, hinf_only: bool) -> BoxedStrategy<Option<Value>> {
    let fixed = table(
        c,
        vec![
            (
                "gains",
                opt(50, Just(Value::String("fixed".into())).boxed()),
            ),
            ("f", opt(60, float(c, -0.5..8.0))),
            ("f1", opt(15, matrix2(c, -4.0..0.0))),
            ("f2", opt(15, matrix2(c, 0.0..4.0))),
            ("drive_with_w", opt(30, boolean(c))),
        ],
    );
    // The design parameters are wild now and then even in a valid scenario.
    let d = Chaos(c.0.max(1));
    let hinf = table(
        c,
        vec![
            ("gains", always(Just(Value::String("hinf".into())).boxed())),
            ("design_a", opt(70, float(d, -2.0..3.0))),
            ("design_gamma", opt(70, float(d, 0.05..5.0))),
            ("design_r", opt(70, float(d, 0.01..2.0))),
            ("f", opt(10, float(d, 0.0..3.0))),
            ("drive_with_w", opt(30, boolean(c))),
        ],
    );
    if hinf_only {
        return hinf.prop_map(Some).boxed();
    }
    prop_oneof![1 => Just(None), 1 => fixed.prop_map(Some)].boxed()
}

fn adaptive(c: Chaos) -> BoxedStrategy<Option<Value>> {
    let section = (
        opt(70, word(c, &["regularized", "paper", "off"])),
        0.01..1.0f64,
        1.0..30.0f64,
        0.0..=1.0f64,
        (0..100u32, 0..100u32, 0..100u32),
        opt(30, float(c, 1e-12..1e-3)),
        opt(30, float(c, 1.0..200.0)),
        (
            float(c, 0.01..1.0),
            float(c, 1.0..30.0),
            float(c, 0.0..30.0),
        ),
    )
        .prop_map(
            move |(mode, k_min, k_max, u, (pmin, pmax, pinit), eps, w_max, (wmin, wmax, winit))| {
                let mut t = Table::new();
                if let Some(m) = mode {
                    t.insert("mode".into(), m);
                }
                // Bounds consistent with each other (and with the defaults 0.05, 20, 1) unless
                // chaos picks a wild one.
                let wild = |v: &Value| !matches!(v, Value::Float(x) if x.is_finite() && *x > 0.0);
                let lo = if pmin < 30 { k_min.min(0.05) } else { 0.05 };
                let hi = if pmax < 30 { k_max.max(20.0) } else { 20.0 };
                if pmin < 30 {
                    t.insert(
                        "k_min".into(),
                        if wild(&wmin) { wmin } else { Value::Float(lo) },
                    );
                }
                if pmax < 30 {
                    t.insert(
                        "k_max".into(),
                        if wild(&wmax) { wmax } else { Value::Float(hi) },
                    );
                }
                if pinit < 30 {
                    let init = lo + u * (hi - lo);
                    t.insert(
                        "k_initial".into(),
                        if wild(&winit) && winit != Value::Float(0.0) {
                            winit
                        } else {
                            Value::Float(init)
                        },
                    );
                }
                if let Some(e) = eps {
                    t.insert("eps_alpha".into(), e);
                }
                if let Some(w) = w_max {
                    t.insert("w_max".into(), w);
                }
                Value::Table(t)
            },
        )
        .boxed();
    prop_oneof![3 => Just(None), 2 => section.prop_map(Some)].boxed()
}

fn name(c: Chaos) -> BoxedStrategy<Value> {
    const FIRST: &[char] = &['a', 'q', 'Z', 'é', '7', '-', ' '];
    const REST: &[char] = &['a', 'z', '0', '9', '-', '_', ' ', 'ü', '.', '🤖'];
    let good = (
        prop::sample::select(FIRST),
        prop::collection::vec(prop::sample::select(REST), 0..=15),
    )
        .prop_map(|(f, rest)| Value::String(std::iter::once(f).chain(rest).collect()));
    if c.0 == 0 {
        return good.boxed();
    }
    let bad = prop_oneof![
        Just(String::new()),
        Just(".hidden".to_string()),
        Just("a/b".to_string()),
        Just("a\\b".to_string()),
        Just("bell\u{7}".to_string()),
        Just("x".repeat(201)),
        Just("x".repeat(200)),
        Just("tab\there".to_string()),
    ]
    .prop_map(Value::String);
    prop_oneof![100 - c.wild() => good, c.wild() => bad].boxed()
}

/// `dt_s`, `t_final_s`, `steps` and `max_steps`, as one group (their checks interact).
fn timing(c: Chaos) -> BoxedStrategy<Vec<(&'static str, Value)>> {
    let dt = prop_oneof![Just(0.01), 0.001..0.05f64,];
    let dt_wild = prop_oneof![
        Just(1e-300),
        Just(1e300),
        Just(1e6),
        Just(1e-9),
        Just(5e-324),
        wild_f64(),
    ];
    let dt = if c.0 == 0 {
        dt.boxed()
    } else {
        prop_oneof![100 - c.wild() => dt, c.wild() => dt_wild].boxed()
    };
    (
        opt(80, dt.prop_map(Value::Float).boxed()),
        float(c, 0.05..2.0),
        opt(30, integer(c, 1..200i64)),
        // At chaos 0 a limit above any step count generated (2 s / 1 ms).
        opt(
            if c.0 == 0 { 10 } else { 20 },
            integer(
                c,
                if c.0 == 0 {
                    2_000..20_000i64
                } else {
                    1..20_000i64
                },
            ),
        ),
        0..100u32,
        garbage_value(),
    )
        .prop_map(move |(dt, t_final, steps, max_steps, r, x)| {
            let mut v = Vec::new();
            if let Some(dt) = dt {
                v.push(("dt_s", if r < c.garbage() { x } else { dt }));
            }
            v.push(("t_final_s", t_final));
            if let Some(s) = steps {
                v.push(("steps", s));
            }
            if let Some(m) = max_steps {
                v.push(("max_steps", m));
            }
            v
        })
        .boxed()
}

fn sections(c: Chaos, hinf: bool) -> BoxedStrategy<Vec<(&'static str, Option<Value>)>> {
    let fov = table(
        c,
        vec![
            ("range_m", opt(70, float(c, 2.0..20.0))),
            (
                "half_aperture_deg",
                opt(
                    70,
                    if c.0 == 0 {
                        float(c, 10.0..80.0)
                    } else {
                        prop_oneof![
                            9 => float(c, 10.0..80.0),
                            1 => prop_oneof![Just(89.99999999999999), Just(90.0), Just(1e-320), Just(1e-300)].prop_map(Value::Float),
                        ]
                        .boxed()
                    },
                ),
            ),
        ],
    );
    let potentials = table(
        c,
        vec![
            ("lookahead_m", opt(70, float(c, 0.5..10.0))),
            ("sigma_sq_m2", opt(70, float(c, 0.5..10.0))),
        ],
    );
    let control = table(
        c,
        vec![
            ("k_p", opt(70, float(c, 0.1..5.0))),
            ("k_theta", opt(70, float(c, 0.1..5.0))),
            ("edge_margin_m", opt(50, float(c, 0.0..1e-3))),
        ],
    );
    let compat = table(
        c,
        vec![
            ("matlab_far_side_half", opt(30, boolean(c))),
            ("lagged_mask_and_spring", opt(20, boolean(c))),
            ("spring_rest_length_m", opt(20, float(c, 0.5..5.0))),
            (
                "leader_feedforward",
                opt(
                    30,
                    word(c, &["off", "in-edge-descent", "matlab-cumulative"]),
                ),
            ),
        ],
    );
    (
        opt(60, fov),
        opt(60, potentials),
        opt(60, control),
        opt(30, compat),
        observer(c, hinf),
        adaptive(c),
        opt(40, word(c, &["euler", "rk4"])),
    )
        .prop_map(
            |(fov, potentials, control, compat, observer, adaptive, integrator)| {
                vec![
                    ("fov", fov),
                    ("potentials", potentials),
                    ("control", control),
                    ("compat", compat),
                    ("observer", observer),
                    ("adaptive", adaptive),
                    ("integrator", integrator),
                ]
            },
        )
        .boxed()
}

/// A whole scenario document with `n` robots in the graph's numbering and `n_robots`
/// `[[robots]]` entries: at chaos 0 a valid one, above it one with broken fields.
fn doc(c: Chaos, n: usize, n_robots: usize, hinf: bool) -> BoxedStrategy<Table> {
    (
        name(c),
        opt(30, text(c, 20)),
        timing(c),
        prop::collection::vec(robot(c), n_robots..=n_robots),
        edges(c, n),
        prop::collection::vec(leader(c, n), 0..=n.min(3)),
        prop::collection::vec(fault(c, n), 0..=3),
        sections(c, hinf),
    )
        .prop_map(
            move |(name, description, timing, robots, edges, mut leaders, faults, sections)| {
                let mut t = Table::new();
                t.insert("name".into(), name);
                if let Some(d) = description {
                    t.insert("description".into(), d);
                }
                for (k, v) in timing {
                    t.insert(k.into(), v);
                }
                if c.0 == 0 {
                    // One leader per robot.
                    let mut seen = std::collections::BTreeSet::new();
                    leaders.retain(|l| seen.insert(l.get("robot").and_then(Value::as_integer)));
                }
                t.insert("robots".into(), Value::Array(robots));
                t.insert("edges".into(), edges);
                if !leaders.is_empty() {
                    t.insert("leaders".into(), Value::Array(leaders));
                }
                if !faults.is_empty() {
                    t.insert("faults".into(), Value::Array(faults));
                }
                for (k, v) in sections {
                    if let Some(v) = v {
                        t.insert(k.into(), v);
                    }
                }
                if c.0 == 0
                    && t.get("integrator").and_then(Value::as_str) == Some("rk4")
                    && let Some(Value::Table(compat)) = t.get_mut("compat")
                {
                    compat.insert("lagged_mask_and_spring".into(), Value::Boolean(false));
                }
                t
            },
        )
        .boxed()
}

/// Scenario documents of every size and chaos level. The strategies are built once per
/// (chaos, size) and picked from, so that generating a case does not rebuild them.
fn scenario_docs(chaos: &[(u32, u32)]) -> BoxedStrategy<Table> {
    let mut arms = Vec::new();
    for &(level, weight) in chaos {
        let c = Chaos(level);
        for n in 1..=8 {
            arms.push((weight, doc(c, n, n, false)));
        }
        if level > 0 {
            // No robot at all (the edges and leaders then name robots that do not exist).
            arms.push((weight / 4 + 1, doc(c, 3, 0, false)));
        }
    }
    proptest::strategy::Union::new_weighted(arms).boxed()
}

/// Free text: printable ASCII, accents, an emoji; with chaos also control characters.
fn text(c: Chaos, max: usize) -> BoxedStrategy<Value> {
    const PRINTABLE: &[char] = &[
        'a', 'Z', '0', ' ', '-', '_', '.', 'é', 'ü', 'π', '🤖', '"', '\\', '#', '=',
    ];
    const CONTROL: &[char] = &['\t', '\n', '\u{7}', '\u{0}', '\r', '/'];
    let chars: &'static [char] = if c.0 == 0 {
        PRINTABLE
    } else {
        static ALL: std::sync::OnceLock<Vec<char>> = std::sync::OnceLock::new();
        ALL.get_or_init(|| PRINTABLE.iter().chain(CONTROL).copied().collect())
    };
    prop::collection::vec(prop::sample::select(chars), 0..=max)
        .prop_map(|v| Value::String(v.into_iter().collect()))
        .boxed()
}

// ------------------------------------------------------------------------------------------
// 1. Structured random scenarios, through TOML and JSON

#[derive(Debug, Default)]
struct Tally(HashMap<&'static str, u32>);

impl Tally {
    fn add(&mut self, o: Outcome) {
        *self.0.entry(outcome_name(o)).or_default() += 1;
    }
}

fn outcome_name(o: Outcome) -> &'static str {
    match o {
        Outcome::Parse => "parse",
        Outcome::Invalid => "invalid",
        Outcome::Design => "design",
        Outcome::Ran => "ran",
        Outcome::Stopped => "stopped",
    }
}

const STRUCTURED_CASES: u32 = 4000;
const VALID_CASES: u32 = 1000;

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

const HINF_CASES: u32 = 8;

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

// ------------------------------------------------------------------------------------------
// 2. Mutated built-in files

/// Tokens a number or a value is replaced with.
const TOKENS: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "+inf",
    "-1",
    "0",
    "0.0",
    "-0.0",
    "1e400",
    "-1e400",
    "1e-400",
    "1e300",
    "1e-300",
    "5e-324",
    "1e6",
    "89.99999999999999",
    "\"x\"",
    "\"\"",
    "[]",
    "{}",
    "true",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551616",
    "100000000000",
    "0x10",
    "1_000",
    "\"",
    "[",
    "1979-05-27",
    "'nan'",
    "[1, 2, 3]",
    "[[1, 2]]",
    "{ a = 1 }",
    "[0.0, 0.0, 0.0, 0.0]",
    "\"hinf\"",
    "\"rk4\"",
    "\"paper\"",
    "\"noise\"",
    "\"unicycle\"",
];

/// Lines inserted into a scenario file.
const SCENARIO_LINES: &[&str] = &[
    "max_steps = 3",
    "max_steps = 0",
    "max_steps = 1000000000001",
    "steps = 0",
    "steps = 1",
    "steps = 5",
    "dt_s = 1e-300",
    "dt_s = 1e6",
    "dt_s = 1e300",
    "t_final_s = 1e300",
    "t_final_s = 0.0",
    "name = \"\"",
    "name = \"a/b\"",
    "integrator = \"rk4\"",
    "bogus = 1",
    "edges = [[1, 1]]",
    "edges = [[1, 99]]",
    "[compat]\nlagged_mask_and_spring = true",
    "[compat]\nspring_rest_length_m = 1e300",
    "[compat]\nleader_feedforward = \"matlab-cumulative\"",
    "[[robots]]\nposition_m = [1e300, 0.0]",
    "[[robots]]\nposition_m = [0.0, 0.0]\nheading_deg = 1e308",
    "[[robots]]",
    "[[faults]]\ntarget = \"sensor\"\nrobots = [1]\nsignal = \"noise\"\nstd_dev = 1e300",
    "[[faults]]\ntarget = \"actuator\"\nrobots = [1, 2]\nsignal = \"sine\"\namplitude = 1e300\nfrequency_hz = 1e300",
    "[[faults]]\ntarget = \"sensor\"\nrobots = [2]\nsignal = \"noise\"\nstd_dev = 1.0\nperiod_s = 5e-324",
    "[[faults]]\ntarget = \"sensor\"\nrobots = [1]\nsignal = \"ramp\"",
    "[[faults]]\ntarget = \"sensor\"\nrobots = []\nsignal = \"step\"\nvalue = 1.0",
    "[[leaders]]\nrobot = 1\nmotion = \"velocity\"",
    "[[leaders]]\nrobot = 2\nmotion = \"unicycle\"\nspeed_mps = 1e300",
    "[adaptive]\nmode = \"paper\"",
    "[adaptive]\nk_min = 30.0",
    "[adaptive]\nmode = \"off\"\nw_max = 5e-324\neps_alpha = 1e300",
    "[observer]\nf = 1e300",
    "[observer]\nf = -1e300\ndrive_with_w = true",
    "[observer]\nf1 = [[1e300, 0.0], [0.0, 1e300]]",
    "[fov]\nhalf_aperture_deg = 5e-324",
    "[fov]\nrange_m = 1e-300",
    "[control]\nk_p = 1e300\nk_theta = 1e300",
    "[control]\nedge_margin_m = 1e300",
    "[potentials]\nsigma_sq_m2 = 5e-324\nlookahead_m = 1e300",
];

/// One edit of a file's text.
#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
    /// The k-th number of the text becomes a token.
    ReplaceNumber(usize, &'static str),
    /// The value of the k-th `key = value` line becomes a token.
    ReplaceValue(usize, &'static str),
    InsertLine(usize, &'static str),
    Truncate(usize),
    InsertText(usize, String),
    DeleteBytes(usize, usize),
}

fn floor_char(s: &str, mut at: usize) -> usize {
    at = at.min(s.len());
    while !s.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// Byte ranges of the numbers in `s` (a digit run with sign, point, exponent).
fn numbers(s: &str) -> Vec<(usize, usize)> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'));
        if starts {
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b"._eE+-".contains(&b[j])) {
                j += 1;
            }
            let start = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            out.push((start, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n = lines.len().max(1);
    let join = |lines: Vec<String>| lines.join("\n") + "\n";
    match m {
        Mutation::DeleteLine(k) => {
            if !lines.is_empty() {
                lines.remove(k % n);
            }
            join(lines)
        }
        Mutation::DuplicateLine(k) => {
            if !lines.is_empty() {
                let l = lines[k % n].clone();
                lines.insert(k % n, l);
            }
            join(lines)
        }
        Mutation::SwapLines(a, b) => {
            if !lines.is_empty() {
                lines.swap(a % n, b % n);
            }
            join(lines)
        }
        Mutation::ReplaceNumber(k, tok) => {
            let nums = numbers(text);
            if nums.is_empty() {
                return text.to_string();
            }
            let (a, b) = nums[k % nums.len()];
            format!("{}{tok}{}", &text[..a], &text[b..])
        }
        Mutation::ReplaceValue(k, tok) => {
            let keyed: Vec<usize> = (0..lines.len())
                .filter(|&i| lines[i].contains(" = "))
                .collect();
            if keyed.is_empty() {
                return text.to_string();
            }
            let i = keyed[k % keyed.len()];
            let key = lines[i].split(" = ").next().unwrap_or("").to_string();
            lines[i] = format!("{key} = {tok}");
            join(lines)
        }
        Mutation::InsertLine(k, line) => {
            lines.insert(k % (lines.len() + 1), line.to_string());
            join(lines)
        }
        Mutation::Truncate(at) => text[..floor_char(text, *at % (text.len() + 1))].to_string(),
        Mutation::InsertText(at, t) => {
            let at = floor_char(text, *at % (text.len() + 1));
            format!("{}{t}{}", &text[..at], &text[at..])
        }
        Mutation::DeleteBytes(at, len) => {
            let a = floor_char(text, *at % (text.len() + 1));
            let b = floor_char(text, a + len % 40);
            format!("{}{}", &text[..a], &text[b..])
        }
    }
}

/// Text of the kind a broken file holds: syntax characters, quotes, control bytes, non-ASCII.
fn garbage_text() -> BoxedStrategy<String> {
    const CHARS: &[char] = &[
        '[', ']', '{', '}', '=', '"', '\'', '#', '.', ',', '\n', '\t', '\r', '\0', '\u{7f}',
        '\u{feff}', 'é', '🤖', 'a', '1', '-', '+', 'e', ' ', '\\',
    ];
    prop::collection::vec(prop::sample::select(CHARS), 1..12)
        .prop_map(|v| v.into_iter().collect())
        .boxed()
}

fn mutation(lines: &'static [&'static str]) -> BoxedStrategy<Mutation> {
    let tok = prop::sample::select(TOKENS);
    prop_oneof![
        2 => any::<usize>().prop_map(Mutation::DeleteLine),
        1 => any::<usize>().prop_map(Mutation::DuplicateLine),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        4 => (any::<usize>(), tok.clone()).prop_map(|(k, t)| Mutation::ReplaceNumber(k, t)),
        3 => (any::<usize>(), tok).prop_map(|(k, t)| Mutation::ReplaceValue(k, t)),
        3 => (any::<usize>(), prop::sample::select(lines)).prop_map(|(k, l)| Mutation::InsertLine(k, l)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
        1 => (any::<usize>(), garbage_text()).prop_map(|(k, t)| Mutation::InsertText(k, t)),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, l)| Mutation::DeleteBytes(a, l)),
    ]
    .boxed()
}

/// The built-ins, the H∞ one rarely (each of its loads solves the design).
fn builtin_index() -> BoxedStrategy<usize> {
    let weights: Vec<(u32, BoxedStrategy<usize>)> = BUILTINS
        .iter()
        .enumerate()
        .map(|(k, (name, _))| {
            (
                if *name == "paper-seed-observer" {
                    1
                } else {
                    12
                },
                Just(k).boxed(),
            )
        })
        .collect();
    proptest::strategy::Union::new_weighted(weights).boxed()
}

const MUTATED_CASES: u32 = 3000;
/// Cases of the formation property.
const FORMATION_CASES: u32 = 500;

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

// ------------------------------------------------------------------------------------------
// 3. Campaign specs (parse, validate and plan only: no campaign runs)

fn campaigns_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns")
}

/// The contract for one spec text: it loads (and its derived quantities are sane), or the
/// error is a spec error naming the spec field at fault, which exists in the text.
fn check_spec(text: &str, origin: &str) -> Result<bool, String> {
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
fn spec_error_names_a_field(message: &str, doc: Option<&Table>) -> Result<(), String> {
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

const SPEC_PATHS: &[&str] = &[
    "control.k_p",
    "control.k_theta",
    "control.edge_margin_m",
    "fov.range_m",
    "fov.half_aperture_deg",
    "potentials.lookahead_m",
    "potentials.sigma_sq_m2",
    "observer.f",
    "observer.drive_with_w",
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
fn level() -> BoxedStrategy<Value> {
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

fn spec_doc() -> BoxedStrategy<Table> {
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

const SPEC_CASES: u32 = 1500;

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

const SPEC_LINES: &[&str] = &[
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

const MUTATED_SPEC_CASES: u32 = 1000;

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

/// Found by the fuzzing, in campaign.rs (not fixed here: its owner is refactoring it): a grid
/// level `nan` is read into a JSON value as `null`, which for an optional field means "the
/// default", so the spec loads; then `to_toml` / `hash_hex` (needed to write `campaign.toml`)
/// fail with "cannot serialise the spec: unsupported unit type". Expected: the level is
/// refused, naming `grid[0].levels[0]`.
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

// ------------------------------------------------------------------------------------------
// 4. Exact regressions

/// A small valid scenario; `extra` lines are added at the top level, `tail` after the tables.
fn small(top: &str, tail: &str) -> String {
    format!(
        "name = \"small\"\n{top}\nedges = [[1, 2]]\n\n[[robots]]\nposition_m = [0.0, 0.0]\n\n[[robots]]\nposition_m = [3.0, 0.0]\n\n{tail}\n"
    )
}

fn refused(text: &str) -> ScenarioError {
    match Scenario::from_toml_str(text, "reg.toml") {
        Ok(s) => panic!("accepted (steps {}):\n{text}", s.step_count()),
        Err(e) => e,
    }
}

#[test]
fn small_scenario_is_valid() {
    let s = Scenario::from_toml_str(&small("t_final_s = 1.0", ""), "reg.toml").unwrap();
    assert_eq!(s.step_count(), 100);
    assert_eq!(
        check_toml(&small("t_final_s = 1.0", ""), "reg.toml"),
        Ok(Outcome::Ran)
    );
}

#[test]
fn tiny_dt_is_refused_naming_t_final_and_max_steps() {
    let e = refused(&small("dt_s = 1e-300\nt_final_s = 250.0", ""));
    assert_eq!(e.field(), Some("t_final_s"), "{e}");
    let text = e.to_string();
    assert!(
        text.starts_with("reg.toml: field `t_final_s`: expected "),
        "{text}"
    );
    assert!(text.contains("max_steps"), "{text}");
}

#[test]
fn huge_dt_or_zero_steps_is_refused() {
    // 250 s / 1e6 s rounds to 0 steps: refused, not a silent 0-step run.
    let e = refused(&small("dt_s = 1e6\nt_final_s = 250.0", ""));
    assert_eq!(e.field(), Some("t_final_s"), "{e}");
    assert!(e.to_string().contains("rounds to 0"), "{e}");
    let e = refused(&small("t_final_s = 1.0\nsteps = 0", ""));
    assert_eq!(e.field(), Some("steps"), "{e}");
    let e = refused(&small("dt_s = 0.0\nt_final_s = 1.0", ""));
    assert_eq!(e.field(), Some("dt_s"), "{e}");
    // More steps than the file's own limit.
    let e = refused(&small("t_final_s = 1.0\nmax_steps = 99", ""));
    assert_eq!(e.field(), Some("t_final_s"), "{e}");
    let e = refused(&small("t_final_s = 1.0\nsteps = 100\nmax_steps = 99", ""));
    assert_eq!(e.field(), Some("steps"), "{e}");
}

#[test]
fn empty_name_is_refused_naming_name() {
    let text = small("t_final_s = 1.0", "").replace("name = \"small\"", "name = \"\"");
    let e = refused(&text);
    assert_eq!(e.field(), Some("name"), "{e}");
    assert!(
        e.to_string()
            .starts_with("reg.toml: field `name`: expected "),
        "{e}"
    );
}

#[test]
fn nan_gain_is_refused_naming_control_k_p() {
    let e = refused(&small("t_final_s = 1.0", "[control]\nk_p = nan"));
    assert_eq!(e.field(), Some("control.k_p"), "{e}");
    assert!(
        e.to_string()
            .contains("field `control.k_p`: expected a finite number > 0, found NaN"),
        "{e}"
    );
    // The same through JSON, where NaN cannot be written: the parser names the field.
    let json = r#"{"name": "j", "t_final_s": 1.0, "edges": [], "robots": [{"position_m": [0, 0]}], "control": {"k_p": null}}"#;
    let e = Scenario::from_json_str(json, "<json>").unwrap_err();
    assert!(e.to_string().contains("field `control.k_p`"), "{e}");
}

/// Found by the fuzzing (TOML and JSON disagreed): the TOML parser filled a fixed-size array
/// from the first elements of a longer one and dropped the rest.
#[test]
fn arrays_of_the_wrong_length_are_refused() {
    for (top, tail, path) in [
        (
            "t_final_s = 1.0",
            "[[leaders]]\nrobot = 1\nmotion = \"velocity\"\nvelocity = [0.1, 0.0, 0.0, \"x\"]",
            "leaders[0].velocity",
        ),
        (
            "t_final_s = 1.0",
            "[[leaders]]\nrobot = 1\nmotion = \"velocity\"\nvelocity = [0.1, 0.0]",
            "leaders[0].velocity",
        ),
        (
            "t_final_s = 1.0",
            "[observer]\nf1 = [[-1.0, 0.0, 5.0], [0.0, -1.0]]",
            "observer.f1",
        ),
        (
            "t_final_s = 1.0",
            "[observer]\nf2 = [[1.0, 0.0], [0.0, 1.0], [2.0, 2.0]]",
            "observer.f2",
        ),
    ] {
        let e = refused(&small(top, tail));
        assert!(matches!(e, ScenarioError::Parse { .. }), "{e}");
        assert!(
            e.to_string().contains(&format!("field `{path}")),
            "{path}: {e}"
        );
        assert!(e.to_string().contains("line "), "{path}: {e}");
    }
    let text = small("t_final_s = 1.0", "")
        .replace("position_m = [3.0, 0.0]", "position_m = [3.0, 0.0, 1.57]");
    let e = refused(&text);
    assert!(
        e.to_string().contains("field `robots[1].position_m`"),
        "{e}"
    );
    let text = small("t_final_s = 1.0", "").replace("edges = [[1, 2]]", "edges = [[1, 2, 3]]");
    let e = refused(&text);
    assert!(e.to_string().contains("field `edges[0]`"), "{e}");
    // The JSON form says the same.
    let json = r#"{"name": "j", "t_final_s": 1.0, "edges": [[1, 2, 1]], "robots": [{"position_m": [0, 0]}, {"position_m": [3, 0]}]}"#;
    let e = Scenario::from_json_str(json, "<json>").unwrap_err();
    assert!(e.to_string().contains("field `edges[0]`"), "{e}");
}

/// Found by the fuzzing: a heading in degrees so large that its conversion to radians
/// overflows passed validation, and the build then refused `robots[0].pose`, a field no file has.
#[test]
fn heading_deg_that_overflows_in_radians_is_refused_naming_it() {
    let text = small("t_final_s = 1.0", "").replace(
        "position_m = [0.0, 0.0]",
        "position_m = [0.0, 0.0]\nheading_deg = 1e308",
    );
    let e = refused(&text);
    assert_eq!(e.field(), Some("robots[0].heading_deg"), "{e}");
}

/// Found by the fuzzing: a half-aperture in (0, 90) degrees whose radian value is 0 (below the
/// smallest positive double) or π/2 passed validation and failed the build naming
/// `fov.half_aperture_rad`, a field no file has.
#[test]
fn half_aperture_whose_radians_leave_the_range_is_refused_naming_it() {
    for a in ["5e-324", "1e-320", "89.99999999999999"] {
        let text = small(
            "t_final_s = 1.0",
            &format!("[fov]\nhalf_aperture_deg = {a}"),
        );
        match Scenario::from_toml_str(&text, "reg.toml") {
            Ok(s) => {
                // Accepted: then it must build.
                s.build()
                    .unwrap_or_else(|e| panic!("{a}: validated but not built: {e}"));
            }
            Err(e) => assert_eq!(e.field(), Some("fov.half_aperture_deg"), "{a}: {e}"),
        }
    }
}
