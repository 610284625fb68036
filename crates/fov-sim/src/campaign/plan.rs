//! The plan: a validated spec, ready to produce any run's inputs and scenario from its index
//! alone (nothing is generated ahead of time).

use super::path::{Seg, number, parse_path, path_text, set_path};
use super::spec::CampaignSpec;
use super::table::level_text;
use super::{CampaignError, MAX_RUNS, MAX_SEED, spec_err};
use crate::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use std::collections::BTreeSet;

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

pub(super) struct Plan<'a> {
    pub(super) spec: &'a CampaignSpec,
    base: Value,
    grid: Vec<Vec<Seg>>,
    random: Vec<Vec<Seg>>,
    radix: Vec<u64>,
    pub(super) cells: u64,
    /// Runs of the whole campaign.
    pub(super) total: u64,
    /// Fault indices whose `seed` a factor sets explicitly.
    explicit_seeds: BTreeSet<usize>,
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
        super::exec::validate(&s)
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
    /// provenance in the description.
    pub(super) fn scenario(&self, inp: &RunInputs) -> Result<Scenario, CampaignError> {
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

    #[test]
    fn a_grid_with_too_many_cells_is_refused() {
        let factor = "[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]\n";
        let mut text = "base = \"paper-nominal\"\n".to_string();
        for k in 0..8 {
            text.push_str(&factor.replace(
                "control.k_p",
                [
                    "control.k_p",
                    "control.k_theta",
                    "control.edge_margin_m",
                    "dt_s",
                    "t_final_s",
                    "leaders[0].speed_mps",
                    "robots[0].heading_rad",
                    "robots[1].heading_rad",
                ][k],
            ));
        }
        let e = match CampaignSpec::from_toml_str(&text, "t.toml", Path::new(".")) {
            Ok(_) => panic!("accepted"),
            Err(e) => e.to_string(),
        };
        assert!(
            e.contains("[[grid]]: expected at most 10000000 cells") && e.contains("10 × 10"),
            "{e}"
        );
    }
}
