//! Running a scenario: the step loop, the recorded rows and the summary computed on the fly.
//!
//! [`run_built`] steps a [`Built`] scenario to its horizon. Every `record_every`-th state (and
//! the final one) becomes a *row*; each row is handed to the [`RowSink`]s as it is produced
//! (MCAP and CSV writers stream it to disk) and kept in memory only when
//! [`RunOptions::keep_rows`] asks for it, so a long run needs memory independent of its length.
//! The summary statistics are folded in at every step. An [`Interrupt`] stops the loop within
//! [`INTERRUPT_POLL_STEPS`] steps or at the next recorded step, whichever comes first; the
//! result then says so in [`Summary::stopped`].
//!
//! This file holds the loop ([`Runner`]), its options and outputs and the summary;
//! `trajectory.rs` the recorded rows ([`Trajectory`]).

pub use crate::detect::{AlarmRecord, DetectorReport, ReactionRecord};
use crate::interrupt::Interrupt;
use crate::scenario::{Built, Scenario, ScenarioError};
use fov_core::swarm::{Monitor, Sensing, StepPool, Swarm};
use serde::Serialize;
use std::time::Instant;

mod trajectory;

pub use trajectory::{ALARM_ACTUATOR, ALARM_CAMERA, ALARM_SENSOR, Trajectory};

/// The run loop looks at its [`Interrupt`] every this many steps, and at every recorded step.
pub const INTERRUPT_POLL_STEPS: u64 = 256;

/// Options of a run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Record every N-th step (1 = every step) and the final state; 0 records nothing.
    pub record_every: u64,
    /// Keep the recorded rows in [`RunResult::trajectory`] (memory grows with the run);
    /// otherwise only the sinks see them.
    pub keep_rows: bool,
    /// Stop early when this is raised.
    pub interrupt: Option<Interrupt>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self::every(1)
    }
}

impl RunOptions {
    /// Records every `n`-th step in memory (0: nothing), not interruptible.
    pub fn every(record_every: u64) -> Self {
        Self {
            record_every,
            keep_rows: true,
            interrupt: None,
        }
    }

    /// Records nothing in memory: the summary, and whatever the sinks write.
    pub fn streaming(record_every: u64) -> Self {
        Self {
            record_every,
            keep_rows: false,
            interrupt: None,
        }
    }

    /// The same options, stopped by `interrupt`.
    pub fn with_interrupt(mut self, interrupt: Interrupt) -> Self {
        self.interrupt = Some(interrupt);
        self
    }
}

/// An error of a [`RowSink`] (an output that cannot be written); it stops the run.
pub type SinkError = Box<dyn std::error::Error + Send + Sync>;

/// A consumer of recorded rows, fed while the run goes.
pub trait RowSink {
    /// One recorded row: `row` holds exactly one row (index 0).
    fn row(&mut self, row: &Trajectory) -> Result<(), SinkError>;
    /// The run ended (normally, stopped or interrupted): `summary` is final.
    fn finish(&mut self, summary: &Summary) -> Result<(), SinkError>;
}

/// First loss of a desired edge.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EdgeLoss {
    /// `[i, j]`, robot numbers.
    pub edge: [usize; 2],
    /// Time (s).
    pub t_s: f64,
}

/// Why a run ended before its horizon.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Stopped {
    /// Time at the start of the failed step.
    pub t_s: f64,
    /// What happened.
    pub reason: String,
}

/// The `fov run --json` object.
#[derive(Debug, Clone, Serialize)]
#[allow(non_snake_case)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// n.
    pub robots: usize,
    /// Number of desired edges.
    pub edges: usize,
    /// Steps taken.
    pub steps: u64,
    /// Step (s).
    pub dt_s: f64,
    /// Simulated time at the end (s).
    pub t_final_s: f64,
    /// Every desired edge stayed inside its FOV (true positions) for the whole run.
    pub edges_kept: bool,
    /// The first loss, if any.
    pub first_edge_loss: Option<EdgeLoss>,
    /// Smallest side distance of any desired neighbour over the run (m).
    pub min_side_distance_m: f64,
    /// V at the start.
    pub lyapunov_initial: f64,
    /// V at the end.
    pub lyapunov_final: f64,
    /// Steps with V̇ > P_ext + 1e-9·(1 + |P_ext|).
    pub lyapunov_increase_steps: u64,
    /// Largest V̇ − P_ext over the run.
    pub lyapunov_rate_excess_max: f64,
    /// Smallest ξᵀ sym(L̄) ξ over the run.
    pub dissipation_min: f64,
    /// F at the end (0 without adaptation).
    pub cost_F_final: f64,
    /// Reducible part of F at the end.
    pub cost_F_reducible_final: f64,
    /// `[i, j, k_ij]` at the end.
    pub gains_final: Vec<(usize, usize, f64)>,
    /// Gain projections onto [k_min, k_max] over the run.
    pub gain_projections: u64,
    /// Steps at which some |w| was clamped.
    pub w_clamp_steps: u64,
    /// Largest |Σ_e (α_e w_e − c_e)| over the run.
    pub cancellation_residual_max: f64,
    /// Steps where the cancellation failed: |Σ_e(α_e w_e − c_e)| > 1e-9·(1 + Σ_e|c_e|) (a clamp
    /// acted, or the paper's w was singular); the Lyapunov guarantee does not hold there.
    pub cancellation_failed_steps: u64,
    /// max ‖ẽ_i‖ (0 without observer).
    pub max_e_tilde_m: f64,
    /// max ‖p_i − p̄_i‖.
    pub max_estimate_error_m: f64,
    /// Largest formation error over the run: max over steps and desired edges of
    /// ‖p_i + L_d h(θ_i) − p_j‖, the head's distance from the centre of the tail's quality map (m).
    pub max_formation_error_m: f64,
    /// What the law read: `absolute` or `relative`.
    pub sensing: &'static str,
    /// The step's arithmetic: `exact` or `fast`.
    pub kernel: &'static str,
    /// The detector's alarms, in order (empty without a detector).
    pub alarms: Vec<AlarmRecord>,
    /// The detector's figures against the scenario's faults (`null` without a detector).
    pub detector: Option<DetectorReport>,
    /// The reactions to the detector's alarms, in the order they started (written only with a
    /// `[reaction]` section).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reactions: Option<Vec<ReactionRecord>>,
    /// What the user should know about the scenario (`code`, `text`), as `fov run` prints them
    /// on stderr; empty for every built-in.
    pub warnings: Vec<crate::scenario::Warning>,
    /// Why the run stopped early, if it did; results up to then are kept.
    pub stopped: Option<Stopped>,
    /// Whether the Lyapunov monitor ran (written only when it did not: then every field it
    /// feeds — V, its rate, the dissipation, side distances, observer errors — is `null`).
    #[serde(skip_serializing_if = "is_true")]
    pub monitor: bool,
    /// Wall-clock seconds spent simulating (the time spent writing outputs is not counted).
    pub wall_s: f64,
}

/// A finished (or stopped) run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Summary.
    pub summary: Summary,
    /// Recorded series.
    pub trajectory: Trajectory,
}

/// The recorded rows on their way: one row at a time to the sinks, and into memory if asked.
#[derive(Debug, Clone)]
struct Recorder {
    every: u64,
    row: Trajectory,
    kept: Option<Trajectory>,
    /// Detector alarms already attached to a row.
    alarms_logged: usize,
}

impl Recorder {
    fn records(&self, k: u64) -> bool {
        self.every > 0 && k.is_multiple_of(self.every)
    }

    /// The state part of a row, and the alarms raised since the previous row.
    fn push_state(&mut self, s: &Swarm, built: &Built) {
        self.row.push_state(s);
        if let Some(det) = s.detector()
            && det.alarms().len() > self.alarms_logged
        {
            let row = self.row.len() - 1;
            let records = crate::detect::alarm_records_from(det, built, self.alarms_logged);
            self.alarms_logged = det.alarms().len();
            self.row
                .alarm_events
                .extend(records.into_iter().map(|a| (row, a)));
        }
    }

    fn emit(&mut self, sinks: &mut [&mut dyn RowSink]) -> Result<(), SinkError> {
        let out = sinks.iter_mut().try_for_each(|s| s.row(&self.row));
        if let Some(kept) = &mut self.kept
            && kept.try_append(&self.row).is_err()
        {
            let rows = kept.len();
            self.row.clear();
            return Err(format!(
                "the {rows} rows kept in memory leave no room for another: keep fewer \
                     (record_every = N keeps every N-th step) or none (keep_rows = False, or \
                     record_every = 0), and stream them to a log instead"
            )
            .into());
        }
        self.row.clear();
        out
    }
}

/// The summary statistics, folded in step by step.
#[derive(Debug, Clone)]
struct Accumulator {
    first_loss: Option<EdgeLoss>,
    edges_kept: bool,
    increase_steps: u64,
    excess_max: f64,
    diss_min: f64,
    min_side: f64,
    max_form: f64,
    max_et: f64,
    max_ee: f64,
    projections: u64,
    clamp_steps: u64,
    resid_max: f64,
    resid_steps: u64,
    lyap_initial: f64,
}

/// A run in progress: the swarm, the summary folded in so far and the recorder. [`run_built`]
/// drives one to its horizon; the Python layer steps one on demand. Both give the same
/// trajectory, bit for bit.
#[derive(Debug, Clone)]
pub struct Runner {
    built: Built,
    swarm: Swarm,
    acc: Accumulator,
    rec: Recorder,
    interrupt: Option<Interrupt>,
    /// Steps taken by this runner.
    k: u64,
    stopped: Option<Stopped>,
    wall_s: f64,
    /// Seconds spent in the sinks (not counted in `wall_s`).
    output_s: f64,
}

impl Runner {
    /// A run of `built` at t = 0 (nothing recorded yet).
    pub fn new(built: Built, opts: &RunOptions) -> Self {
        let swarm = Swarm::new(built.config.clone(), built.graph.clone(), &built.poses)
            .expect("a built scenario is valid");
        let (n, m) = (built.graph.robots(), built.graph.edge_count());
        let mut first_loss = None;
        let edges_kept = swarm.inside().iter().all(|&b| b);
        if !edges_kept {
            let e = swarm.inside().iter().position(|b| !b).unwrap_or(0);
            let ed = built.graph.edges()[e];
            first_loss = Some(EdgeLoss {
                edge: [ed.tail + 1, ed.head + 1],
                t_s: 0.0,
            });
        }
        Self {
            swarm,
            acc: Accumulator {
                first_loss,
                edges_kept,
                increase_steps: 0,
                excess_max: f64::NEG_INFINITY,
                diss_min: f64::INFINITY,
                min_side: f64::INFINITY,
                max_form: 0.0,
                max_et: 0.0,
                max_ee: 0.0,
                projections: 0,
                clamp_steps: 0,
                resid_max: 0.0,
                resid_steps: 0,
                lyap_initial: f64::NAN,
            },
            rec: Recorder {
                every: opts.record_every,
                row: Trajectory::new(n, m),
                kept: opts.keep_rows.then(|| Trajectory::new(n, m)),
                alarms_logged: 0,
            },
            interrupt: opts.interrupt.clone(),
            k: 0,
            stopped: None,
            wall_s: 0.0,
            output_s: 0.0,
            built,
        }
    }

    /// The scenario being run.
    pub fn built(&self) -> &Built {
        &self.built
    }

    /// The swarm in its current state.
    pub fn swarm(&self) -> &Swarm {
        &self.swarm
    }

    /// The swarm, to change its exogenous inputs between two [`Runner::advance`] calls
    /// ([`Swarm::set_leader_motion`], [`Swarm::set_faults`]). Stepping it directly would
    /// bypass the summary and the recorder.
    pub fn swarm_mut(&mut self) -> &mut Swarm {
        &mut self.swarm
    }

    /// Steps taken.
    pub fn steps_taken(&self) -> u64 {
        self.k
    }

    /// Steps left to the horizon (0 after a stop).
    pub fn steps_left(&self) -> u64 {
        if self.stopped.is_some() {
            0
        } else {
            self.built.steps - self.k
        }
    }

    /// Why the run stopped, if it did.
    pub fn stopped(&self) -> Option<&Stopped> {
        self.stopped.as_ref()
    }

    /// The rows kept in memory so far (with [`RunOptions::keep_rows`]).
    pub fn kept_rows(&self) -> Option<&Trajectory> {
        self.rec.kept.as_ref()
    }

    /// Takes up to `n` steps (fewer at the horizon, after a stop or an interrupt), feeding
    /// recorded rows to `sinks`; returns the number taken. A sink's error stops the run.
    pub fn advance(&mut self, n: u64, sinks: &mut [&mut dyn RowSink]) -> Result<u64, SinkError> {
        let start = Instant::now();
        let output_before = self.output_s;
        let out = self.advance_inner(n, sinks);
        // `wall_s` is the time spent simulating: the outputs' own time is not in it.
        self.wall_s += start.elapsed().as_secs_f64() - (self.output_s - output_before);
        out
    }

    fn advance_inner(&mut self, n: u64, sinks: &mut [&mut dyn RowSink]) -> Result<u64, SinkError> {
        let mut taken = 0;
        while taken < n && self.stopped.is_none() && self.k < self.built.steps {
            // The steps up to the next recorded one run on a worker of the swarm's pool, if it
            // has one, so that its other workers stay awake from step to step; the sinks run
            // here.
            let pool = self.swarm.pool();
            let (more, recorded) = StepPool::install_on(pool, || self.steps_to_record(n - taken));
            taken += more;
            if recorded {
                let t_out = Instant::now();
                let emitted = self.rec.emit(sinks);
                self.output_s += t_out.elapsed().as_secs_f64();
                if let Err(e) = emitted {
                    self.stopped = Some(Stopped {
                        t_s: self.swarm.t_s(),
                        reason: format!("an output failed: {e}"),
                    });
                    return Err(e);
                }
            }
        }
        Ok(taken)
    }

    /// Takes up to `n` steps, up to and including the next one that records a row (then
    /// `true`: the row is complete, for the sinks) or until the run stops.
    fn steps_to_record(&mut self, n: u64) -> (u64, bool) {
        let graph = &self.built.graph;
        let acc = &mut self.acc;
        let mut taken = 0;
        while taken < n && self.stopped.is_none() && self.k < self.built.steps {
            let k = self.k;
            let record = self.rec.records(k);
            // A recorded step may cost far more than a step (a large swarm's row to the log):
            // it looks at the interrupt too, so a signal is seen within one row's output.
            if (record || k.is_multiple_of(INTERRUPT_POLL_STEPS))
                && let Some(sig) = self.interrupt.as_ref().and_then(Interrupt::requested)
            {
                self.stopped = Some(Stopped {
                    t_s: self.swarm.t_s(),
                    reason: format!("interrupted ({})", signal_name(sig)),
                });
                break;
            }
            let t_start = self.swarm.t_s();
            if record {
                self.rec.push_state(&self.swarm, &self.built);
            }
            match self.swarm.step() {
                Ok(outcome) => {
                    acc.projections += outcome.gains_projected as u64;
                    if self.built.config.monitor {
                        let m = *self.swarm.monitor();
                        if k == 0 {
                            acc.lyap_initial = m.v;
                        }
                        let excess = m.v_dot - m.p_ext;
                        acc.excess_max = acc.excess_max.max(excess);
                        if excess > 1e-9 * (1.0 + m.p_ext.abs()) {
                            acc.increase_steps += 1;
                        }
                        acc.diss_min = acc.diss_min.min(m.dissipation);
                        acc.min_side = acc.min_side.min(m.min_side_distance_m);
                        acc.max_form = acc.max_form.max(m.max_formation_error_m);
                        acc.max_et = acc.max_et.max(m.max_e_tilde_m);
                        acc.max_ee = acc.max_ee.max(m.max_estimate_error_m);
                        if m.w_clamped > 0 {
                            acc.clamp_steps += 1;
                        }
                        acc.resid_max = acc.resid_max.max(m.cancellation_residual.abs());
                        if !m.cancellation_exact() {
                            acc.resid_steps += 1;
                        }
                    }
                    if let Some(e) = outcome.first_lost_edge {
                        acc.edges_kept = false;
                        if acc.first_loss.is_none() {
                            let ed = graph.edges()[e];
                            acc.first_loss = Some(EdgeLoss {
                                edge: [ed.tail + 1, ed.head + 1],
                                t_s: self.swarm.t_s(),
                            });
                        }
                    }
                }
                Err(err) => {
                    if record {
                        // The state did not move: drop the half row, the final row records it.
                        self.rec.row.pop_state();
                    }
                    self.stopped = Some(Stopped {
                        t_s: t_start,
                        reason: err.to_string(),
                    });
                    break;
                }
            }
            self.k += 1;
            taken += 1;
            if record {
                self.rec.row.push_monitor(&self.swarm);
                return (taken, true);
            }
        }
        (taken, false)
    }

    /// The summary of the run so far, as if it ended now (without the final row).
    pub fn summary(&self) -> Summary {
        let final_monitor = match self.swarm.clone().evaluate_monitor() {
            Ok(m) => (*m, None),
            Err(err) => (
                *self.swarm.monitor(),
                Some(Stopped {
                    t_s: self.swarm.t_s(),
                    reason: err.to_string(),
                }),
            ),
        };
        self.summary_with(&final_monitor.0, self.stopped.clone().or(final_monitor.1))
    }

    fn summary_with(&self, final_monitor: &Monitor, stopped: Option<Stopped>) -> Summary {
        let mut summary = self.summary_from(final_monitor, stopped);
        if !self.built.config.monitor {
            // Not computed: null in the JSON, never a made-up number.
            summary.monitor = false;
            for v in [
                &mut summary.min_side_distance_m,
                &mut summary.lyapunov_initial,
                &mut summary.lyapunov_final,
                &mut summary.lyapunov_rate_excess_max,
                &mut summary.dissipation_min,
                &mut summary.cancellation_residual_max,
                &mut summary.max_e_tilde_m,
                &mut summary.max_estimate_error_m,
                &mut summary.max_formation_error_m,
            ] {
                *v = f64::NAN;
            }
        }
        summary
    }

    fn summary_from(&self, final_monitor: &Monitor, stopped: Option<Stopped>) -> Summary {
        let acc = &self.acc;
        let graph = &self.built.graph;
        let min_side = acc.min_side.min(final_monitor.min_side_distance_m);
        let max_et = acc.max_et.max(final_monitor.max_e_tilde_m);
        let max_ee = acc.max_ee.max(final_monitor.max_estimate_error_m);
        let lyap_initial = if acc.lyap_initial.is_nan() {
            final_monitor.v
        } else {
            acc.lyap_initial
        };
        Summary {
            scenario: self.built.name.clone(),
            robots: graph.robots(),
            edges: graph.edge_count(),
            steps: self.swarm.steps(),
            dt_s: self.built.config.dt_s,
            t_final_s: self.swarm.t_s(),
            edges_kept: acc.edges_kept,
            first_edge_loss: acc.first_loss.clone(),
            min_side_distance_m: min_side,
            lyapunov_initial: lyap_initial,
            lyapunov_final: final_monitor.v,
            lyapunov_increase_steps: acc.increase_steps,
            lyapunov_rate_excess_max: if acc.excess_max.is_finite() {
                acc.excess_max
            } else {
                0.0
            },
            dissipation_min: if acc.diss_min.is_finite() {
                acc.diss_min
            } else {
                0.0
            },
            cost_F_final: final_monitor.cost_f,
            cost_F_reducible_final: final_monitor.cost_f_reducible,
            gains_final: graph
                .edges()
                .iter()
                .enumerate()
                .map(|(e, ed)| (ed.tail + 1, ed.head + 1, self.swarm.gain(e)))
                .collect(),
            gain_projections: acc.projections,
            w_clamp_steps: acc.clamp_steps,
            cancellation_residual_max: acc.resid_max,
            cancellation_failed_steps: acc.resid_steps,
            max_e_tilde_m: max_et,
            max_estimate_error_m: max_ee,
            max_formation_error_m: acc.max_form.max(final_monitor.max_formation_error_m),
            sensing: match self.built.config.sensing {
                Sensing::Absolute => "absolute",
                Sensing::Relative => "relative",
            },
            kernel: match self.built.config.kernel {
                fov_core::swarm::Kernel::Exact => "exact",
                fov_core::swarm::Kernel::Fast => "fast",
            },
            alarms: self
                .swarm
                .detector()
                .map(|d| crate::detect::alarm_records(d, &self.built))
                .unwrap_or_default(),
            detector: self
                .swarm
                .detector()
                .map(|d| crate::detect::report(d, &self.built)),
            reactions: self
                .swarm
                .reactions()
                .map(|r| crate::detect::reaction_records(r, &self.built)),
            warnings: self.built.warnings.clone(),
            stopped,
            monitor: true,
            wall_s: self.wall_s,
        }
    }

    /// Ends the run where it is: records the final state, computes the summary and finishes
    /// every sink (all of them, even after one failed, so that their files stay readable).
    pub fn finish(mut self, sinks: &mut [&mut dyn RowSink]) -> Result<RunResult, SinkError> {
        let start = Instant::now();
        // Final state: always recorded, and the final V from a fresh evaluation.
        let final_monitor = match self.swarm.evaluate_monitor() {
            Ok(m) => *m,
            Err(err) => {
                if self.stopped.is_none() {
                    self.stopped = Some(Stopped {
                        t_s: self.swarm.t_s(),
                        reason: err.to_string(),
                    });
                }
                *self.swarm.monitor()
            }
        };
        let mut sink_error = None;
        if self.rec.every > 0 {
            self.rec.push_state(&self.swarm, &self.built);
            self.rec.row.push_monitor(&self.swarm);
            if let Err(e) = self.rec.emit(sinks) {
                sink_error = Some(e);
            }
        }
        self.wall_s += start.elapsed().as_secs_f64();
        let summary = self.summary_with(&final_monitor, self.stopped.clone());
        for sink in sinks.iter_mut() {
            if let Err(e) = sink.finish(&summary)
                && sink_error.is_none()
            {
                sink_error = Some(e);
            }
        }
        if let Some(e) = sink_error {
            return Err(e);
        }
        let (n, m) = (self.built.graph.robots(), self.built.graph.edge_count());
        Ok(RunResult {
            summary,
            trajectory: self
                .rec
                .kept
                .take()
                .unwrap_or_else(|| Trajectory::new(n, m)),
        })
    }
}

/// Runs a scenario to its horizon, keeping the recorded rows in memory.
pub fn run(scenario: &Scenario, opts: RunOptions) -> Result<RunResult, ScenarioError> {
    let built = scenario.build()?;
    // No sink: nothing can fail.
    run_built(&built, &opts, &mut []).map_err(|e| ScenarioError::Parse {
        origin: scenario.name.clone(),
        message: format!("internal: a run without outputs failed: {e}"),
    })
}

/// Runs an already validated scenario to its horizon, feeding each recorded row to `sinks` as
/// it is produced and calling their `finish` with the final summary. A sink's error stops the
/// run and is returned (the other sinks are still finished, so that their files stay readable).
pub fn run_built(
    built: &Built,
    opts: &RunOptions,
    sinks: &mut [&mut dyn RowSink],
) -> Result<RunResult, SinkError> {
    run_built_with(built, opts, sinks, None)
}

/// [`run_built`], calling `progress(steps taken, steps of the run)` as it goes: the steps are
/// then taken in slices of about [`PROGRESS_SLICE_S`] each (the trajectory does not depend on
/// the slicing). Without `progress`, one call takes every step.
pub fn run_built_with(
    built: &Built,
    opts: &RunOptions,
    sinks: &mut [&mut dyn RowSink],
    progress: Option<&mut dyn FnMut(u64, u64)>,
) -> Result<RunResult, SinkError> {
    let mut runner = Runner::new(built.clone(), opts);
    let advanced = match progress {
        None => runner.advance(built.steps, sinks).map(|_| ()),
        Some(report) => advance_in_slices(&mut runner, sinks, report),
    };
    match advanced {
        Ok(()) => runner.finish(sinks),
        Err(e) => {
            // Finish the other outputs; the first error is the one reported.
            let _ = runner.finish(sinks);
            Err(e)
        }
    }
}

/// The wall-clock length [`run_built_with`] aims its slices of steps at.
pub const PROGRESS_SLICE_S: f64 = 0.2;

/// Takes every step of `runner` in slices of about [`PROGRESS_SLICE_S`], reporting after each.
fn advance_in_slices(
    runner: &mut Runner,
    sinks: &mut [&mut dyn RowSink],
    report: &mut dyn FnMut(u64, u64),
) -> Result<(), SinkError> {
    let total = runner.built().steps;
    let mut slice = 1u64;
    loop {
        let t0 = Instant::now();
        if runner.advance(slice, sinks)? == 0 {
            return Ok(());
        }
        report(runner.steps_taken(), total);
        if runner.steps_left() == 0 || runner.stopped().is_some() {
            return Ok(());
        }
        let took = t0.elapsed().as_secs_f64().max(1e-6);
        let aim = (slice as f64 * PROGRESS_SLICE_S / took).clamp(1.0, 1e6) as u64;
        slice = aim.clamp(slice / 2, slice.saturating_mul(4)).max(1);
    }
}

fn is_true(b: &bool) -> bool {
    *b
}

/// `SIGINT`, `SIGTERM`, `SIGHUP` or `signal N`.
pub fn signal_name(sig: i32) -> String {
    match sig {
        crate::interrupt::SIGINT => "SIGINT".into(),
        crate::interrupt::SIGTERM => "SIGTERM".into(),
        crate::interrupt::SIGHUP => "SIGHUP".into(),
        s => format!("signal {s}"),
    }
}
