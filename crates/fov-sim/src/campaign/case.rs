//! Case factors parsed: each case's steps (removals, then sets, shorter paths first), the noise
//! and network seeds it sets itself, and the checks of its labels and paths.

use super::level_text;
use super::path::{Seg, parse_path, path_text, remove_path, set_path, within};
use super::spec::{GridFactor, quoted_key};
use serde_json::Value;
use std::collections::BTreeSet;

/// One step of a case: a removal, or a value set.
pub(super) struct Step {
    /// The spec field that holds it (`grid[1].cases[0].set."observer.f"`).
    pub(super) field: String,
    pub(super) segs: Vec<Seg>,
    /// `None` for a removal.
    pub(super) value: Option<Value>,
}

impl Step {
    /// What the step does, for messages: `` `observer.f` = 2.0 `` or `` removing `observer` ``.
    pub(super) fn what(&self) -> String {
        match &self.value {
            Some(v) => format!("`{}` = {}", path_text(&self.segs), level_text(v)),
            None => format!("removing `{}`", path_text(&self.segs)),
        }
    }

    pub(super) fn apply(&self, v: &mut Value) -> Result<(), String> {
        match &self.value {
            Some(x) => set_path(v, &self.segs, x.clone()),
            None => remove_path(v, &self.segs),
        }
    }
}

/// A case, parsed: its steps in application order (removals, then sets, shorter paths first).
pub(super) struct CasePlan {
    pub(super) steps: Vec<Step>,
    /// Fault indices whose `seed` the case sets explicitly.
    pub(super) explicit_seeds: BTreeSet<usize>,
    /// Whether the case sets `network.seed` (or a `network` table with a seed).
    pub(super) explicit_network_seed: bool,
}

/// Whether setting `value` at `segs` sets the network's seed: `network.seed`, or a `network`
/// table with a `seed` (`value` `None`: any value at that path, for a factor's levels).
pub(super) fn sets_network_seed(segs: &[Seg], value: Option<&Value>) -> bool {
    match segs {
        [Seg::Key(n), Seg::Key(k)] => n == "network" && k == "seed",
        [Seg::Key(n)] => n == "network" && value.is_some_and(|v| v.get("seed").is_some()),
        _ => false,
    }
}

/// `faults[i].seed` → i.
pub(super) fn fault_seed_index(segs: &[Seg]) -> Option<usize> {
    match segs {
        [Seg::Key(f), Seg::Index(i), Seg::Key(k)] if f == "faults" && k == "seed" => Some(*i),
        _ => None,
    }
}

/// A name or label: non-empty, without control characters.
pub(super) fn check_text(field: &str, what: &str, text: &str) -> Result<(), String> {
    if text.trim().is_empty() || text.chars().any(char::is_control) {
        return Err(format!(
            "{field}: expected a non-empty {what} without control characters, found {}",
            quoted_key(text)
        ));
    }
    Ok(())
}

/// Parses and checks case factor `k` (its name is checked by the caller).
pub(super) fn parse_cases(k: usize, g: &GridFactor) -> Result<Vec<CasePlan>, String> {
    let name = g.column();
    if g.cases.is_empty() {
        return Err(format!(
            "grid[{k}].cases: expected at least one case for factor `{name}`, found []"
        ));
    }
    let mut out = Vec::new();
    for (c, case) in g.cases.iter().enumerate() {
        let at = format!("grid[{k}].cases[{c}]");
        check_text(&format!("{at}.label"), "case label", &case.label)?;
        if let Some(d) = g.cases[..c].iter().position(|o| o.label == case.label) {
            return Err(format!(
                "{at}.label: the label {} of factor `{name}` is already the label of grid[{k}].cases[{d}] (labels name the levels, so they must differ)",
                quoted_key(&case.label)
            ));
        }
        let ctx = |field: &str, m: String| {
            format!(
                "{field} (factor `{name}`, case {}): {m}",
                quoted_key(&case.label)
            )
        };
        let mut steps = Vec::new();
        for (r, path) in case.remove.iter().enumerate() {
            let field = format!("{at}.remove[{r}]");
            let segs = parse_path(path).map_err(|m| ctx(&field, m))?;
            if matches!(segs.last(), Some(Seg::Index(_))) {
                return Err(ctx(
                    &field,
                    format!(
                        "`{path}` is a list entry: only table fields can be removed (set the list `{}` instead)",
                        path_text(&segs[..segs.len() - 1])
                    ),
                ));
            }
            steps.push(Step {
                field,
                segs,
                value: None,
            });
        }
        let mut sets: Vec<Step> = Vec::new();
        for (key, value) in &case.set {
            let field = format!("{at}.set.{}", quoted_key(key));
            let segs = parse_path(key).map_err(|m| ctx(&field, m))?;
            if let Some(o) = sets.iter().find(|o| o.segs == segs) {
                return Err(ctx(
                    &field,
                    format!(
                        "`{key}` is the same field as {}: each field is set once per case",
                        o.field
                    ),
                ));
            }
            sets.push(Step {
                field,
                segs,
                value: Some(value.clone()),
            });
        }
        for rm in &steps {
            if let Some(o) = sets.iter().find(|o| within(&rm.segs, &o.segs)) {
                return Err(ctx(
                    &rm.field,
                    format!(
                        "`{}` lies inside {}, which is set after the removals, so removing it has no effect",
                        path_text(&rm.segs),
                        o.field
                    ),
                ));
            }
        }
        // A table before the fields inside it; the map already orders equal depths by key.
        sets.sort_by_key(|s| s.segs.len());
        let explicit_seeds = sets
            .iter()
            .filter_map(|s| fault_seed_index(&s.segs))
            .collect();
        let explicit_network_seed = sets
            .iter()
            .any(|s| sets_network_seed(&s.segs, s.value.as_ref()));
        steps.extend(sets);
        out.push(CasePlan {
            steps,
            explicit_seeds,
            explicit_network_seed,
        });
    }
    Ok(out)
}
