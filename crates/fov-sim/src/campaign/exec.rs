//! Running campaigns: the worker pool, and the calls the campaign module makes into the run and
//! log API (building and simulating a run's scenario, writing a replay log), gathered in the
//! first section of this file.

use super::plan::Plan;
use super::spec::{CampaignOptions, CampaignSpec, check_shard, check_threads, scenario_text};
use super::stats::{Timing, summarize};
use super::table::{KINDS, Resilience, RunMetrics, RunRow};
use super::{CampaignError, CampaignResult, MAX_RUNS, io_err, option_err, shard_len, spec_err};
use crate::interrupt::Interrupt;
use crate::log::McapStats;
use crate::run::{RunOptions, RunResult, Summary};
use crate::scenario::{BYTES_PER_ROBOT, Built, Scenario};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

// ------------------------------------------------------------------------------------------
// The run / log API: every call into it is here.

/// Simulates run `run`'s built scenario, recording every `record_every`-th step in memory
/// (0: nothing), stopped early by `interrupt`.
fn simulate(
    origin: &str,
    run: u64,
    built: &Built,
    record_every: u64,
    interrupt: Option<&Interrupt>,
) -> Result<RunResult, CampaignError> {
    let mut opts = RunOptions::every(record_every);
    if let Some(i) = interrupt {
        opts = opts.with_interrupt(i.clone());
    }
    crate::run::run_built(built, &opts, &mut []).map_err(|e| CampaignError::Run {
        origin: origin.to_string(),
        run,
        message: format!("internal: a run without outputs failed: {e}"),
    })
}

/// Whether a run's result is unfinished: it stopped because `interrupt` was raised (a run that
/// stops on its own while an interrupt is pending is dropped too; it reruns identically).
fn unfinished(summary: &Summary, interrupt: Option<&Interrupt>) -> bool {
    summary.stopped.is_some() && interrupt.is_some_and(|i| i.requested().is_some())
}

impl RunMetrics {
    /// From a run summary. A run that stopped early is never `edges_kept`.
    pub fn from_summary(s: &Summary) -> Self {
        Self {
            edges_kept: s.edges_kept && s.stopped.is_none(),
            first_loss_t_s: s.first_edge_loss.as_ref().map(|l| l.t_s),
            min_side_distance_m: s.min_side_distance_m,
            max_e_tilde_m: s.max_e_tilde_m,
            max_estimate_error_m: s.max_estimate_error_m,
            lyapunov_increase_steps: s.lyapunov_increase_steps,
            cost_F_final: s.cost_F_final,
            stopped: s.stopped.is_some(),
            resilience: Some(resilience_of(s)),
        }
    }
}

/// The resilience figures of a run summary.
fn resilience_of(s: &Summary) -> Resilience {
    let mut detected = [None; 3];
    let mut delay_s = [None; 3];
    if let Some(d) = &s.detector {
        for (k, kind) in KINDS.iter().enumerate() {
            let of_kind: Vec<_> = d.faults.iter().filter(|f| f.kind == *kind).collect();
            if !of_kind.is_empty() {
                let named = of_kind.iter().filter(|f| f.detected_s.is_some()).count();
                detected[k] = Some(named as f64 / of_kind.len() as f64);
                delay_s[k] = of_kind.iter().filter_map(|f| f.delay_s).reduce(f64::max);
            }
        }
    }
    Resilience {
        max_formation_error_m: s.max_formation_error_m,
        alarms: s.detector.as_ref().map(|d| d.alarms),
        false_alarms: s.detector.as_ref().map(|d| d.false_alarms),
        detected,
        delay_s,
    }
}

/// Writes the MCAP replay log of one run.
fn write_log(path: &Path, scenario: &Scenario, rr: &RunResult) -> Result<McapStats, CampaignError> {
    let built = scenario.build().map_err(|e| CampaignError::Run {
        origin: path.display().to_string(),
        run: 0,
        message: scenario_text(&e),
    })?;
    Ok(crate::log::write_mcap(path, &built, rr)?)
}

// ------------------------------------------------------------------------------------------
// One run

/// The scenario of a run as a campaign with `workers` workers steps it. With more than one
/// worker, a scenario that leaves its step's threads to the size (`threads = 0`) steps on one
/// thread: the campaign already keeps every core busy with whole runs, and a step pool per run
/// would only compete with them. A trajectory is the same bit for bit on any number of
/// threads, so the run's row is too. An explicit `threads` is kept.
fn campaign_scenario(mut scenario: Scenario, workers: usize) -> Scenario {
    if workers > 1 && scenario.threads == 0 {
        scenario.threads = 1;
    }
    scenario
}

/// Run `run`'s row on one of `workers` campaign workers ([`campaign_scenario`]), or `None`
/// when `interrupt` stopped it before its end. A run whose scenario is invalid (a random draw
/// outside a field's range, a combination of levels the scenario refuses) is a row too, marked
/// invalid with the validation message and not simulated.
fn run_row(
    plan: &Plan,
    run: u64,
    workers: usize,
    interrupt: Option<&Interrupt>,
) -> Result<Option<RunRow>, CampaignError> {
    let t0 = Instant::now();
    let inputs = plan.inputs(run);
    let built = plan.build(&inputs, |s| campaign_scenario(s, workers));
    let (metrics, invalid, warnings) = match built {
        Ok(built) => {
            let result = simulate(&plan.spec.origin, run, &built, 0, interrupt)?;
            if unfinished(&result.summary, interrupt) {
                return Ok(None);
            }
            (
                RunMetrics::from_summary(&result.summary),
                None,
                built.warnings,
            )
        }
        Err(message) => (RunMetrics::NONE, Some(message), Vec::new()),
    };
    Ok(Some(RunRow {
        run,
        seed: inputs.seed,
        levels: inputs.levels,
        draws: inputs.draws,
        metrics,
        wall_s: t0.elapsed().as_secs_f64(),
        invalid,
        warnings,
    }))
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
        return Err(option_err(
            "--log-runs",
            format!(
                "expected run indices below {} (runs are numbered from 0), found {run}",
                plan.total
            ),
        ));
    }
    let invalid = |message: String| CampaignError::Run {
        origin: spec.origin.clone(),
        run,
        message,
    };
    let scenario = plan.scenario(&plan.inputs(run)).map_err(invalid)?;
    let built = scenario.build().map_err(|e| invalid(scenario_text(&e)))?;
    let result = simulate(&spec.origin, run, &built, 1, None)?;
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
        out.push(write_log(
            &dir.join(format!("run-{run}.mcap")),
            &scenario,
            &rr,
        )?);
    }
    Ok(out)
}

// ------------------------------------------------------------------------------------------
// Campaigns

/// A spec resolved with its options and checked, ready to run: every refusal happens here,
/// before anything runs or any file is touched.
#[derive(Debug)]
pub(super) struct Checked {
    pub(super) spec: CampaignSpec,
    pub(super) shard: Option<(u64, u64)>,
    pub(super) threads: usize,
}

/// Resolves and checks a spec with its options (memory aside: [`fit`]).
pub(super) fn check(spec: &CampaignSpec, opts: &CampaignOptions) -> Result<Checked, CampaignError> {
    let spec = spec.resolved(opts)?;
    let shard = check_shard(opts.shard)?;
    let threads = check_threads(opts.threads)?;
    let cells = spec.cells();
    let total = spec.runs.saturating_mul(cells);
    let held = shard_len(total, shard);
    if held > MAX_RUNS {
        let what = format!(
            "expected at most {MAX_RUNS} runs in one invocation, found {held} ({} per cell × {cells} cell{}{}): lower it, or split the campaign with --shard I/N into parts of at most {MAX_RUNS} runs each",
            spec.runs,
            if cells == 1 { "" } else { "s" },
            shard.map_or(String::new(), |(i, n)| format!(
                ", shard {i}/{n} of {total}"
            )),
        );
        return Err(if opts.runs.is_some() {
            option_err("--runs", what)
        } else {
            spec_err(&spec.origin, format!("field `runs`: {what}"))
        });
    }
    Ok(Checked {
        spec,
        shard,
        threads,
    })
}

/// Address space a worker takes beside its run's memory: its stack (the standard library's
/// default, 2 MiB) and the allocator's arena for its thread (64 MiB reserved).
const WORKER_ADDRESS_BYTES: u64 = 66 << 20;

/// Address space a run takes per robot: about twice the memory it touches (capacity reserved
/// ahead of use; measured: 264 MB of address space for a chain of 2·10^5 robots that touches
/// 170 MB).
const ADDRESS_BYTES_PER_ROBOT: u64 = 2 * BYTES_PER_ROBOT as u64;

/// Bytes one recorded step of a replay takes per robot (the trajectory's poses, estimates,
/// measurements, residuals, costs, gains and flags: about 82 bytes per robot and 10 per edge).
const RECORDED_BYTES_PER_ROBOT: u64 = 100;

/// The memory a campaign's runs take, and the worker threads that fit in what the machine has
/// ([`crate::memory`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemoryPlan {
    /// Worker threads asked for (`--threads`, or the default).
    pub requested: usize,
    /// Worker threads whose runs fit together: `requested`, or fewer when memory is short.
    pub threads: usize,
    /// The most robots of a run (over the base and each grid level).
    pub robots: usize,
    /// The most steps of a run.
    pub steps: u64,
    /// Bytes a run takes on its worker: robots × [`BYTES_PER_ROBOT`] (the swarm, as the
    /// scenario's own memory check reckons it). A campaign's runs record nothing per step.
    pub run_bytes: u64,
    /// Address space a worker and its run take: robots × 2 · [`BYTES_PER_ROBOT`] plus 66 MiB
    /// (the worker's stack and allocator arena); bounded by `ulimit -v`.
    pub address_bytes: u64,
    /// Bytes the replay of one run (`--log-runs`) takes: `run_bytes` plus every step recorded,
    /// steps × (16 + 100 × robots).
    pub replay_bytes: u64,
    /// What keeps `threads` below `requested`: the need of one more run at once, and the
    /// limit it exceeds.
    pub limited_by: Option<crate::memory::Shortfall>,
    /// The memory the system states available ([`crate::memory::available_bytes`]), if known.
    pub available_bytes: Option<u64>,
}

/// The worker threads of `plan` that fit: at most `requested`, each holding one run of
/// [`MemoryPlan::run_bytes`]; refused when not even one run fits. Only as many runs as the
/// invocation holds (`runs`) are ever simulated at once, so only those must fit.
pub(super) fn fit(plan: &Plan, requested: usize, runs: u64) -> Result<MemoryPlan, CampaignError> {
    let (robots, steps) = plan.largest_run();
    let run_bytes = (robots as u64).saturating_mul(BYTES_PER_ROBOT as u64);
    let address_bytes = (robots as u64)
        .saturating_mul(ADDRESS_BYTES_PER_ROBOT)
        .saturating_add(WORKER_ADDRESS_BYTES);
    let replay_bytes = steps
        .saturating_mul(16 + RECORDED_BYTES_PER_ROBOT.saturating_mul(robots as u64))
        .saturating_add(run_bytes);
    crate::memory::check(run_bytes).map_err(|short| {
        spec_err(
            &plan.spec.origin,
            format!(
                "a run of this campaign ({robots} robots, about {BYTES_PER_ROBOT} bytes each) does not fit: {short}: use fewer robots, or free memory"
            ),
        )
    })?;
    let at_once = requested
        .min(usize::try_from(runs).unwrap_or(usize::MAX))
        .max(1);
    let (fitting, limited_by) = crate::memory::how_many(run_bytes, address_bytes, at_once);
    let threads = if limited_by.is_some() {
        fitting
    } else {
        requested
    };
    Ok(MemoryPlan {
        requested,
        threads,
        limited_by,
        robots,
        steps,
        run_bytes,
        address_bytes,
        replay_bytes,
        available_bytes: crate::memory::available_bytes(),
    })
}

/// The memory plan of a campaign ([`MemoryPlan`]): the threads that [`run_campaign`] and
/// [`super::run_in_dir`] will use, or the refusal they will give when not even one run fits.
pub fn memory_plan(
    spec: &CampaignSpec,
    opts: &CampaignOptions,
) -> Result<MemoryPlan, CampaignError> {
    let c = check(spec, opts)?;
    let plan = Plan::new(&c.spec)?;
    fit(&plan, c.threads, shard_len(plan.total, c.shard))
}

/// Runs a campaign in memory (no file system): the runs of the shard, in parallel on
/// `threads` threads (fewer when the machine's memory holds fewer runs at once:
/// [`memory_plan`]; the summary's `threads` says how many).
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
/// in completion order: once before the first run (no rows; `finished` = the rows of `done`),
/// then at the first finished row, then about twice a second and once at the end. `total` is
/// the number of runs of the shard. An error from `on_rows` stops the campaign.
///
/// An interruption ([`CampaignOptions::interrupt`]) returns [`CampaignError::Interrupted`]
/// holding the finished rows.
pub fn run_campaign_with(
    spec: &CampaignSpec,
    opts: &CampaignOptions,
    done: Vec<RunRow>,
    on_rows: &mut RowSink<'_>,
) -> Result<CampaignResult, CampaignError> {
    let c = check(spec, opts)?;
    let plan = Plan::new(&c.spec)?;
    let threads = fit(&plan, c.threads, shard_len(plan.total, c.shard))?.threads;
    let ran = execute(
        &plan,
        c.shard,
        threads,
        opts.interrupt.as_ref(),
        done,
        on_rows,
    )?;
    ran.into_result()
}

/// What [`execute`] produced: the result, and the signal that interrupted it (if it did,
/// before the shard's last run).
pub(super) struct Ran {
    pub(super) result: CampaignResult,
    pub(super) interrupted: Option<i32>,
}

impl Ran {
    pub(super) fn into_result(self) -> Result<CampaignResult, CampaignError> {
        match self.interrupted {
            None => Ok(self.result),
            Some(signal) => Err(CampaignError::Interrupted {
                signal,
                expected: shard_len(self.result.spec.total_runs(), self.result.shard),
                result: Box::new(self.result),
            }),
        }
    }
}

type Message = Result<RunRow, (u64, CampaignError)>;

/// The worker pool: `threads` workers take the shard's run indices in increasing order from a
/// shared counter (skipping the runs of `done`), simulate them and send the rows to the calling
/// thread, which hands them to `on_rows`. The rows are sorted and summarised at the end.
pub(super) fn execute(
    plan: &Plan,
    shard: Option<(u64, u64)>,
    threads: usize,
    interrupt: Option<&Interrupt>,
    done: Vec<RunRow>,
    on_rows: &mut RowSink<'_>,
) -> Result<Ran, CampaignError> {
    let spec = plan.spec;
    let total = shard_len(plan.total, shard);
    let (first, step) = shard.unwrap_or((0, 1));
    let mut have: BTreeMap<u64, RunRow> = BTreeMap::new();
    for r in done {
        if r.run >= plan.total || !super::in_shard(r.run, shard) {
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
    let before = have.len() as u64;
    on_rows(&[], before, total)?;
    let next = AtomicU64::new(0);
    let abort = AtomicBool::new(false);
    let stop_requested = || interrupt.is_some_and(|i| i.requested().is_some());
    let t0 = Instant::now();
    let mut fresh: Vec<RunRow> = Vec::new();
    let mut run_err: Option<(u64, CampaignError)> = None;
    let mut cb_err: Option<CampaignError> = None;
    let mut spawn_err: Option<std::io::Error> = None;
    let (tx, rx) = std::sync::mpsc::channel::<Message>();
    std::thread::scope(|s| {
        let (have, next, abort) = (&have, &next, &abort);
        for w in 0..threads {
            let tx = tx.clone();
            let worker = move || {
                loop {
                    if abort.load(Ordering::Relaxed) || stop_requested() {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= total {
                        break;
                    }
                    let run = first + k * step;
                    if have.contains_key(&run) {
                        continue;
                    }
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        run_row(plan, run, threads, interrupt)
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
                    match r {
                        Ok(Some(row)) => {
                            let _ = tx.send(Ok(row));
                        }
                        // Interrupted mid-way: unfinished, not a row.
                        Ok(None) => break,
                        Err(e) => {
                            abort.store(true, Ordering::Relaxed);
                            let _ = tx.send(Err((run, e)));
                            break;
                        }
                    }
                }
            };
            let spawned = std::thread::Builder::new()
                .name(format!("campaign-{w}"))
                .spawn_scoped(s, worker);
            if let Err(e) = spawned {
                abort.store(true, Ordering::Relaxed);
                spawn_err = Some(e);
                break;
            }
        }
        drop(tx);
        let mut batch: Vec<RunRow> = Vec::new();
        let mut last: Option<Instant> = None;
        for msg in rx {
            match msg {
                Ok(row) => {
                    if cb_err.is_none() {
                        batch.push(row.clone());
                    }
                    fresh.push(row);
                }
                Err((run, e)) => {
                    if run_err.as_ref().is_none_or(|(r, _)| run < *r) {
                        run_err = Some((run, e));
                    }
                }
            }
            let due = last.is_none_or(|t| t.elapsed() >= Duration::from_millis(500));
            if cb_err.is_none() && !batch.is_empty() && due {
                if let Err(e) = on_rows(&batch, before + fresh.len() as u64, total) {
                    cb_err = Some(e);
                    abort.store(true, Ordering::Relaxed);
                }
                batch.clear();
                last = Some(Instant::now());
            }
        }
        if cb_err.is_none()
            && run_err.is_none()
            && spawn_err.is_none()
            && let Err(e) = on_rows(&batch, before + fresh.len() as u64, total)
        {
            cb_err = Some(e);
        }
    });
    if let Some(e) = spawn_err {
        return Err(option_err(
            "--threads",
            format!("cannot start {threads} worker threads: {e}"),
        ));
    }
    if let Some((_, e)) = run_err {
        return Err(e);
    }
    if let Some(e) = cb_err {
        return Err(e);
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let simulated = fresh.len() as u64;
    for row in fresh {
        have.insert(row.run, row);
    }
    let rows: Vec<RunRow> = have.into_values().collect();
    let mut summary = summarize(
        spec,
        shard,
        &rows,
        Timing {
            threads: Some(threads),
            runs_simulated: simulated,
            wall_s,
        },
    )?;
    let interrupted = if (rows.len() as u64) < total {
        interrupt.and_then(Interrupt::requested)
    } else {
        None
    };
    summary.interrupted = interrupted.is_some();
    Ok(Ran {
        result: CampaignResult {
            spec: spec.clone(),
            shard,
            rows,
            summary,
        },
        interrupted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interrupt::SIGTERM;

    fn spec(text: &str) -> CampaignSpec {
        CampaignSpec::from_toml_str(text, "t.toml", Path::new(".")).unwrap()
    }

    #[test]
    fn parallel_campaigns_step_each_run_on_one_thread_unless_the_scenario_says_otherwise() {
        let base = Scenario::builtin("paper").unwrap();
        assert_eq!(base.threads, 0);
        assert_eq!(campaign_scenario(base.clone(), 2).threads, 1);
        assert_eq!(campaign_scenario(base.clone(), 1).threads, 0);
        let mut explicit = base;
        explicit.threads = 2;
        assert_eq!(campaign_scenario(explicit, 4).threads, 2);
    }

    #[test]
    fn a_run_interrupted_mid_way_is_not_a_row() {
        let s = spec("base = \"paper-nominal\"\nt_final_s = 20.0\nruns = 2\n");
        let plan = Plan::new(&s).unwrap();
        let i = Interrupt::new();
        assert!(run_row(&plan, 0, 1, Some(&i)).unwrap().is_some());
        i.request(SIGTERM);
        assert!(run_row(&plan, 0, 1, Some(&i)).unwrap().is_none());
    }

    #[test]
    fn an_interrupt_raised_before_the_start_runs_nothing_and_says_so() {
        let s = spec("base = \"paper-nominal\"\nt_final_s = 1.0\nruns = 3\n");
        let i = Interrupt::new();
        i.request(SIGTERM);
        let opts = CampaignOptions {
            threads: Some(2),
            interrupt: Some(i),
            ..CampaignOptions::default()
        };
        let e = run_campaign(&s, &opts).unwrap_err();
        assert_eq!(e.exit_status(), Some(143));
        let CampaignError::Interrupted {
            result, expected, ..
        } = &e
        else {
            panic!("{e}")
        };
        assert_eq!((result.rows.len(), *expected), (0, 3));
        assert!(result.summary.interrupted && !result.summary.complete);
        assert!(e.to_string().contains("SIGTERM: 0 of 3 runs"), "{e}");
    }

    #[test]
    fn too_many_runs_are_refused_naming_the_flag_or_the_field() {
        let s = spec("base = \"paper-nominal\"\nruns = 20000000\n");
        let e = check(&s, &CampaignOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t.toml: field `runs`") && e.contains("20000000"),
            "{e}"
        );
        let opts = CampaignOptions {
            runs: Some(1_000_000_000),
            ..CampaignOptions::default()
        };
        let e = check(&s, &opts).unwrap_err().to_string();
        assert!(
            e.starts_with("--runs:")
                && e.contains("at most 10000000")
                && e.contains("found 1000000000"),
            "{e}"
        );
        // A shard small enough is fine.
        let opts = CampaignOptions {
            shard: Some((0, 2)),
            ..CampaignOptions::default()
        };
        assert!(check(&s, &opts).is_ok());
    }
}
