//! The plan: a validated spec, ready to produce any run's inputs and scenario from its index
//! alone (nothing is generated ahead of time); and the spec constructors that check a spec by
//! building its plan ([`CampaignSpec::from_toml_str`], [`CampaignSpec::load`]).

use super::case::{CasePlan, Step, check_text, fault_seed_index, parse_cases, sets_network_seed};
use super::path::{Seg, number, parse_path, path_text, set_path, within};
use super::spec::{CampaignSpec, quoted_key, scenario_text, validate};
use super::{CampaignError, MAX_RUNS, MAX_SEED, METRIC_COLUMNS, level_text, spec_err};
use crate::scenario::{Built, Scenario, Warning};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::Path;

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

/// A grid factor, parsed.
enum FactorPlan {
    /// A path factor's path.
    Path(Vec<Seg>),
    /// A case factor's cases.
    Cases(Vec<CasePlan>),
}

pub(super) struct Plan<'a> {
    pub(super) spec: &'a CampaignSpec,
    base: Value,
    grid: Vec<FactorPlan>,
    random: Vec<Vec<Seg>>,
    radix: Vec<u64>,
    pub(super) cells: u64,
    /// Runs of the whole campaign.
    pub(super) total: u64,
    /// Fault indices whose `seed` a factor sets explicitly.
    explicit_seeds: BTreeSet<usize>,
    /// Whether a path or random factor sets the network's seed.
    explicit_network_seed: bool,
}

impl<'a> Plan<'a> {
    /// Validates the spec: fields, paths, every grid level and a sample of every distribution.
    pub(super) fn new(spec: &'a CampaignSpec) -> Result<Self, CampaignError> {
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
        // (factor number, spec field, path) of every path a factor sets or removes.
        let mut all: Vec<(usize, String, Vec<Seg>)> = Vec::new();
        let mut grid = Vec::new();
        let mut columns: Vec<String> = vec!["run".into(), "seed".into()];
        columns.extend(
            spec.grid
                .iter()
                .filter(|g| !g.is_cases())
                .map(|g| g.path.clone()),
        );
        columns.extend(spec.random.iter().map(|r| r.path.clone()));
        columns.extend(METRIC_COLUMNS.iter().map(|c| c.to_string()));
        for (k, g) in spec.grid.iter().enumerate() {
            if g.is_cases() {
                let Some(name) = g.name.as_deref() else {
                    return Err(spec_err(
                        origin,
                        if g.cases.is_empty() {
                            format!(
                                "grid[{k}]: expected `path` and `levels` (a path factor) or `name` and `cases` (a case factor){}",
                                if g.levels.is_empty() {
                                    ""
                                } else {
                                    ", found levels without a path"
                                }
                            )
                        } else {
                            format!(
                                "grid[{k}].name: expected a name for this case factor (its runs.csv column and summary key), found none"
                            )
                        },
                    ));
                };
                check_text(&format!("grid[{k}].name"), "factor name", name)
                    .map_err(|m| spec_err(origin, m))?;
                if !g.levels.is_empty() {
                    return Err(spec_err(
                        origin,
                        format!(
                            "grid[{k}].levels: factor `{name}` has cases, so it takes no levels (a path factor has `path` and `levels`)"
                        ),
                    ));
                }
                if columns.iter().any(|c| c == name) {
                    return Err(spec_err(
                        origin,
                        format!(
                            "grid[{k}].name: `{name}` is already a column of runs.csv (another factor's name or path, or a fixed column): factor names must differ"
                        ),
                    ));
                }
                columns.push(name.to_string());
                let cases = parse_cases(k, g).map_err(|m| spec_err(origin, m))?;
                for case in &cases {
                    for st in &case.steps {
                        all.push((k, st.field.clone(), st.segs.clone()));
                    }
                }
                grid.push(FactorPlan::Cases(cases));
                continue;
            }
            if g.name.is_some() || !g.cases.is_empty() {
                return Err(spec_err(
                    origin,
                    format!(
                        "grid[{k}]: expected either `path` and `levels` (a path factor) or `name` and `cases` (a case factor), found `path` with `{}`",
                        if g.cases.is_empty() { "name" } else { "cases" }
                    ),
                ));
            }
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
            for (l, level) in g.levels.iter().enumerate() {
                // 1 and 1.0 are the same number, so the same cell (inside lists and tables too).
                let same = |o: &Value| same_value(o, level);
                if let Some(d) = g.levels[..l].iter().position(same) {
                    return Err(spec_err(
                        origin,
                        format!(
                            "grid[{k}].levels[{l}]: expected levels that differ (they name the cells of `{}`), found {} again, the value of levels[{d}]",
                            g.path,
                            level_text(level)
                        ),
                    ));
                }
            }
            all.push((k, format!("grid[{k}].path"), segs.clone()));
            grid.push(FactorPlan::Path(segs));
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
            all.push((spec.grid.len() + k, format!("{field}.path"), segs.clone()));
            random.push(segs);
        }
        for a in 0..all.len() {
            for b in 0..a {
                let (sa, sb) = (&all[a].2, &all[b].2);
                // The cases of one factor never apply together; one case orders its own steps.
                if all[a].0 == all[b].0 {
                    continue;
                }
                if within(sa, sb) || within(sb, sa) {
                    return Err(spec_err(
                        origin,
                        format!(
                            "{} (`{}`) overlaps {} (`{}`): each field may be set by one factor only",
                            all[a].1,
                            path_text(sa),
                            all[b].1,
                            path_text(sb)
                        ),
                    ));
                }
            }
        }
        // The top-level `t_final_s` sets the horizon and clears the base's `steps`: a factor on
        // either would win over it, while the summary echoes the top-level value.
        if let Some(t) = spec.t_final_s
            && let Some((_, field, segs)) = all.iter().find(|(_, _, s)| {
                matches!(s.first(), Some(Seg::Key(k)) if k == "t_final_s" || k == "steps")
            })
        {
            return Err(spec_err(
                origin,
                format!(
                    "{field} (`{}`): the spec's field `t_final_s` = {t:?} already sets the horizon (and clears `steps`), and the factor would override it: set the horizon in one place only",
                    path_text(segs)
                ),
            ));
        }
        let explicit_seeds = all
            .iter()
            .filter(|(f, _, _)| spec.grid.get(*f).is_none_or(|g| !g.is_cases()))
            .filter_map(|(_, _, s)| fault_seed_index(s))
            .collect();
        let explicit_network_seed = spec.grid.iter().zip(&grid).any(|(g, f)| match f {
            FactorPlan::Path(segs) => g.levels.iter().any(|l| sets_network_seed(segs, Some(l))),
            FactorPlan::Cases(_) => false,
        }) || random.iter().any(|segs| sets_network_seed(segs, None));
        let radix: Vec<u64> = spec.grid.iter().map(|g| g.len() as u64).collect();
        let cells = radix
            .iter()
            .try_fold(1u64, |a, &b| a.checked_mul(b))
            .filter(|&c| c <= MAX_RUNS)
            .ok_or_else(|| {
                spec_err(
                    origin,
                    format!(
                        "[[grid]]: expected at most {MAX_RUNS} cells (the product of the factors' level counts), found {}",
                        radix
                            .iter()
                            .map(u64::to_string)
                            .collect::<Vec<_>>()
                            .join(" × ")
                    ),
                )
            })?;
        let total = spec
            .runs
            .checked_mul(cells)
            .filter(|&t| t <= MAX_SEED)
            .ok_or_else(|| {
                spec_err(
                    origin,
                    format!(
                        "field `runs`: expected runs × cells of at most {MAX_SEED}, found {} × {cells}",
                        spec.runs
                    ),
                )
            })?;
        let plan = Self {
            spec,
            base,
            grid,
            random,
            radix,
            cells,
            total,
            explicit_seeds,
            explicit_network_seed,
        };
        // Validate every level, every case and a sample of every distribution, one factor at a
        // time.
        for (k, g) in spec.grid.iter().enumerate() {
            match &plan.grid[k] {
                FactorPlan::Path(segs) => {
                    for (l, level) in g.levels.iter().enumerate() {
                        plan.try_value(segs, level.clone()).map_err(|m| {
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
                FactorPlan::Cases(cases) => {
                    for (c, case) in cases.iter().enumerate() {
                        plan.try_case(k, c, case).map_err(|m| spec_err(origin, m))?;
                    }
                }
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
        check_scenario(value)
    }

    /// Applies case `c` of grid factor `k` to the base scenario and validates the result. The
    /// error names the step at fault: the first one that fails to apply, or else the first one
    /// that alone makes the base invalid, or else the whole case.
    fn try_case(&self, k: usize, c: usize, case: &CasePlan) -> Result<(), String> {
        let g = &self.spec.grid[k];
        let label = quoted_key(&g.cases[c].label);
        let name = g.column();
        let ctx = |st: &Step, m: String| {
            format!(
                "{} (factor `{name}`, case {label}): {}: {m}",
                st.field,
                st.what()
            )
        };
        let mut v = self.base.clone();
        for st in &case.steps {
            st.apply(&mut v).map_err(|m| ctx(st, m))?;
        }
        // A removed field that is no scenario field (a misspelling) would go unnoticed:
        // setting it to null instead is refused by the scenario's field names.
        for st in case.steps.iter().filter(|s| s.value.is_none()) {
            let mut probe = self.base.clone();
            if set_path(&mut probe, &st.segs, Value::Null).is_ok()
                && let Err(e) = serde_json::from_value::<Scenario>(probe)
                && e.to_string().contains("unknown field")
            {
                return Err(ctx(st, crate::words::plain(&e.to_string())));
            }
        }
        let Err(m) = check_scenario(v) else {
            return Ok(());
        };
        for st in &case.steps {
            let mut alone = self.base.clone();
            if st.apply(&mut alone).is_ok()
                && let Err(m1) = check_scenario(alone)
            {
                return Err(ctx(st, m1));
            }
        }
        Err(format!(
            "grid[{k}].cases[{c}] (factor `{name}`, case {label}: {}): {m}",
            if case.steps.is_empty() {
                "the base scenario as it is".to_string()
            } else {
                case.steps
                    .iter()
                    .map(Step::what)
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        ))
    }

    /// The most robots and the most steps of a run, over the base and each grid level (each
    /// case) applied alone: a field that one factor sets is set by no other. Random factors
    /// are not looked at.
    pub(super) fn largest_run(&self) -> (usize, u64) {
        let mut trees = vec![self.base.clone()];
        for (k, g) in self.grid.iter().enumerate() {
            match g {
                FactorPlan::Path(segs) => {
                    for level in &self.spec.grid[k].levels {
                        let mut v = self.base.clone();
                        if set_path(&mut v, segs, level.clone()).is_ok() {
                            trees.push(v);
                        }
                    }
                }
                FactorPlan::Cases(cases) => {
                    for case in cases {
                        let mut v = self.base.clone();
                        if case.steps.iter().all(|st| st.apply(&mut v).is_ok()) {
                            trees.push(v);
                        }
                    }
                }
            }
        }
        trees
            .into_iter()
            .filter_map(|v| serde_json::from_value::<Scenario>(v).ok())
            .fold((0, 0), |(r, n), s| {
                (r.max(s.robot_count()), n.max(s.step_count()))
            })
    }

    /// The level index of each grid factor in run `run`'s cell.
    pub(super) fn levels_of(&self, run: u64) -> Vec<usize> {
        let mut c = run % self.cells;
        let mut idx = vec![0; self.radix.len()];
        for f in (0..self.radix.len()).rev() {
            idx[f] = (c % self.radix[f]) as usize;
            c /= self.radix[f];
        }
        idx
    }

    /// Run `run`'s inputs, from its own stream.
    pub(super) fn inputs(&self, run: u64) -> RunInputs {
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

    /// The scenario run `inp.run` simulates: levels, draws and noise seeds applied, its
    /// provenance in the description; or why the inputs make no scenario (the run is invalid).
    pub(super) fn scenario(&self, inp: &RunInputs) -> Result<Scenario, String> {
        let err = |message: String| message;
        let mut v = self.base.clone();
        let mut what = Vec::new();
        let mut explicit = self.explicit_seeds.clone();
        let mut explicit_network = self.explicit_network_seed;
        for (k, g) in self.spec.grid.iter().enumerate() {
            let l = inp.levels[k];
            match &self.grid[k] {
                FactorPlan::Path(segs) => {
                    let level = g.levels[l].clone();
                    what.push(format!("{} = {}", g.path, level_text(&level)));
                    set_path(&mut v, segs, level)
                        .map_err(|m| err(format!("grid[{k}] `{}`: {m}", g.path)))?;
                }
                FactorPlan::Cases(cases) => {
                    let label = &g.cases[l].label;
                    what.push(format!("{} = {}", g.column(), quoted_key(label)));
                    for st in &cases[l].steps {
                        st.apply(&mut v).map_err(|m| {
                            err(format!(
                                "{} (factor `{}`, case {}): {}: {m}",
                                st.field,
                                g.column(),
                                quoted_key(label),
                                st.what()
                            ))
                        })?;
                    }
                    explicit.extend(cases[l].explicit_seeds.iter().copied());
                    explicit_network |= cases[l].explicit_network_seed;
                }
            }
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
                if matches!(
                    f.get("signal").and_then(Value::as_str),
                    Some("noise" | "gauss_markov")
                ) {
                    if !explicit.contains(&fi)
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
        // The network's draws use hash domains of their own, so the derived seed itself does
        // not tie them to the noise faults'.
        if self.spec.reseed_noise
            && !explicit_network
            && let Some(Value::Object(net)) = v.get_mut("network")
        {
            net.insert("seed".into(), Value::from(inp.seed & MAX_SEED));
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

    /// Run `run`'s outcome before it is simulated: its scenario built, or the validation
    /// message that makes it an invalid run.
    /// `adapt` changes the scenario in ways that change no number (the step's threads). The
    /// message is one line.
    pub(super) fn build(
        &self,
        inp: &RunInputs,
        adapt: impl FnOnce(Scenario) -> Scenario,
    ) -> Result<Built, String> {
        self.scenario(inp)
            .and_then(|s| adapt(s).build().map_err(|e| scenario_text(&e)))
            .map_err(|m| m.replace(['\n', '\r'], " "))
    }

    /// The warnings of each of `runs` (sorted), or its validation message, as [`Plan::build`]
    /// gives them (for rows read back from a file). Without random factors a run's scenario is
    /// its cell's but for the noise seeds, which change neither, so each cell is built once.
    pub(super) fn outcomes(&self, runs: &[u64]) -> Vec<Result<Vec<Warning>, String>> {
        let mut by_cell = std::collections::BTreeMap::new();
        let one = |run: u64| self.build(&self.inputs(run), |s| s).map(|b| b.warnings);
        runs.iter()
            .map(|&run| {
                if self.random.is_empty() {
                    by_cell
                        .entry(run % self.cells)
                        .or_insert_with(|| one(run))
                        .clone()
                } else {
                    one(run)
                }
            })
            .collect()
    }
}

impl CampaignSpec {
    /// Parses a spec and checks it against its base scenario by building its plan: every
    /// grid level and case is applied to the base and validated, and so is a sample of every
    /// distribution, before anything runs. `origin` names the file in errors (and gives the
    /// default name); `base_dir` resolves a relative `base` path.
    pub fn from_toml_str(text: &str, origin: &str, base_dir: &Path) -> Result<Self, CampaignError> {
        let spec = Self::parse(text, origin, base_dir)?;
        Plan::new(&spec)?;
        Ok(spec)
    }

    /// Reads a spec file (a relative `base` is resolved against its folder).
    pub fn load(path: &Path) -> Result<Self, CampaignError> {
        let limits = crate::input::InputLimits::from_env()?;
        let text = crate::input::read_text(path, limits)?;
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
        Self::from_toml_str(
            &text,
            &path.display().to_string(),
            dir.unwrap_or(Path::new(".")),
        )
    }
}

/// Whether two levels are the same value once numbers are compared as numbers (1 = 1.0), in
/// lists element by element and in tables key by key.
fn same_value(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => x == y || x.as_f64() == y.as_f64(),
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_value(p, q))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, p)| y.get(k).is_some_and(|q| same_value(p, q)))
        }
        _ => a == b,
    }
}

/// Reads a JSON tree as a scenario and validates it.
fn check_scenario(v: Value) -> Result<(), String> {
    let s: Scenario = serde_json::from_value(v).map_err(|e| crate::words::plain(&e.to_string()))?;
    validate(&s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn inputs_depend_on_the_run_index_only_and_cells_interleave() {
        let spec = CampaignSpec::from_toml_str(
            "base = \"paper-nominal\"\nruns = 3\nseed = 9\n[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0]\n[[grid]]\npath = \"control.k_theta\"\nlevels = [1.0, 2.0, 3.0]\n[[random]]\npath = \"leaders[0].speed_mps\"\nuniform = { low = 0.1, high = 0.2 }\n",
            "t.toml",
            Path::new("."),
        )
        .unwrap();
        let plan = Plan::new(&spec).unwrap();
        assert_eq!((plan.cells, plan.total), (6, 18));
        assert_eq!(plan.levels_of(0), vec![0, 0]);
        assert_eq!(plan.levels_of(1), vec![0, 1]);
        assert_eq!(plan.levels_of(3), vec![1, 0]);
        assert_eq!(plan.levels_of(6 + 5), vec![1, 2]);
        // A later run's inputs do not depend on having generated the earlier ones.
        let late = plan.inputs(17);
        for r in 0..17 {
            plan.inputs(r);
        }
        assert_eq!(plan.inputs(17), late);
        assert_ne!(plan.inputs(16).seed, late.seed);
        assert!((0.1..0.2).contains(&late.draws[0]));
        let sc = plan.scenario(&late).unwrap();
        assert_eq!(sc.control.k_theta, 3.0);
        assert!(sc.description.contains("run 17"), "{}", sc.description);
    }
}
