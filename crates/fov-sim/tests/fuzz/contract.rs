//! The scenario contract

use crate::RUN_CAP;
use crate::fields::{Seg, leading_field, names_a_line, path_in_doc, resolve};
use crate::watchdog::{Watch, no_panic};
use fov_sim::run::{RunOptions, Summary, run_built};
use fov_sim::scenario::{Built, Scenario, ScenarioError};
use std::collections::HashMap;
use toml::{Table, Value};

/// What happened to one input, for the statistics a property may want to check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Outcome {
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
pub(crate) const DEFAULTED_CROSS_CHECKS: &[&str] =
    &["adaptive.k_min", "adaptive.k_max", "adaptive.k_initial"];

/// Checks a scenario error against `doc` (the input as parsed TOML, `None` when the input is
/// not even a TOML table): it names the origin, and a field of the input or a line.
pub(crate) fn check_error(
    e: &ScenarioError,
    origin: &str,
    doc: Option<&Value>,
) -> Result<Outcome, String> {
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
pub(crate) fn check_summary(s: &Summary, built: &Built) -> Result<Outcome, String> {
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
pub(crate) fn build_and_run(
    s: &Scenario,
    origin: &str,
    doc: Option<&Value>,
) -> Result<Outcome, String> {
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
pub(crate) fn check_toml(text: &str, origin: &str) -> Result<Outcome, String> {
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
pub(crate) fn check_json(doc: &Table, origin: &str) -> Result<Option<Scenario>, String> {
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
pub(crate) fn json_as_toml(v: &serde_json::Value) -> Table {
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

pub(crate) fn all_finite(v: &Value) -> bool {
    match v {
        Value::Float(f) => f.is_finite(),
        Value::Array(a) => a.iter().all(all_finite),
        Value::Table(t) => t.values().all(all_finite),
        _ => true,
    }
}

/// Counts of each [`Outcome`] over a property's cases.
#[derive(Debug, Default)]
pub(crate) struct Tally(pub(crate) HashMap<&'static str, u32>);

impl Tally {
    pub(crate) fn add(&mut self, o: Outcome) {
        *self.0.entry(outcome_name(o)).or_default() += 1;
    }
}

pub(crate) fn outcome_name(o: Outcome) -> &'static str {
    match o {
        Outcome::Parse => "parse",
        Outcome::Invalid => "invalid",
        Outcome::Design => "design",
        Outcome::Ran => "ran",
        Outcome::Stopped => "stopped",
    }
}
