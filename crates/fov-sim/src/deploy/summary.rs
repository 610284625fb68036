//! What a deployment reports: the `deploy` section every summary of `fov deploy` / `fov world`
//! adds, the `silent` alarms as summary alarms, and, in real time (where the simulator's
//! trajectory is not the deployment's), the figures the world computes from the true poses
//! alone.

use super::ages::AgeSummary;
use super::envelope::Ignored;
use super::{Mode, Silence, WorldRun};
use crate::detect::AlarmRecord;
use crate::run::EdgeLoss;
use crate::scenario::Built;
use fov_core::geometry::heading;
use nalgebra::Vector2;
use serde::Serialize;

/// The `deploy` section of the summary.
#[derive(Debug, Clone, Serialize)]
pub struct DeploySection {
    /// `lockstep` or `realtime`.
    pub mode: &'static str,
    /// Robot processes.
    pub processes: usize,
    /// Robots a process hosts.
    pub robots_per_process: usize,
    /// Real time: how long a robot's messages may stop before it counts as silent (s).
    pub silent_after_s: Option<f64>,
    /// Robots whose process was lost during the run (1-based).
    pub lost_robots: Vec<usize>,
    /// Per robot (index 0 = robot 1): steps the world held it still.
    pub held_steps: Vec<u64>,
    /// Real time: steps whose tick the world reached more than a step late.
    pub late_steps: u64,
    /// Samples admitted by the world and every robot that reported.
    pub messages_received: u64,
    /// Samples ignored, by reason, by the world and every robot that reported.
    pub messages_ignored: Ignored,
    /// Robots that sent no report at the end (1-based): their counts are missing above.
    pub unreported_robots: Vec<usize>,
    /// Real time with a `[network]` section: the neighbour messages the robots received, those
    /// the injected loss dropped, and the robots' broadcasts at `rate_hz` (`null` otherwise).
    pub injected: Option<InjectedCounts>,
    /// Why the run ended before its last step, if it did.
    pub stopped: Option<String>,
    /// Real time with a `[detector]` section: the robots' detectors' counts, summed over the
    /// robots that reported (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detector: Option<DetectorCounts>,
}

/// The real-time detectors' counts (docs/deploy.md, "The detector in real time"), summed over
/// the robots: each robot decides the windows of its own residuals, so a run of n robots and
/// T/T_w windows decides up to n·T/T_w.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct DetectorCounts {
    /// Windows decided.
    pub windows_decided: u64,
    /// Of them, decided on less than a full window (an own step not taken, an edge sample
    /// without the head's position of its step, a neighbour's test or decision missing at the
    /// deadline).
    pub windows_partial: u64,
    /// Windows of which a robot took no sample (not decided).
    pub windows_skipped: u64,
    /// Edge samples matched with the head's position of the same step.
    pub samples_matched: u64,
    /// Edge samples left out: the head's position of their step did not come by the deadline.
    pub samples_unmatched: u64,
    /// Tests and decisions missing at their deadline.
    pub messages_missing: u64,
    /// Tests and decisions that came after their window was decided.
    pub messages_late: u64,
    /// How many of its own steps a robot waits for a neighbour's detector message:
    /// ⌈silent_after_s / dt_s⌉.
    pub wait_steps: u64,
}

impl DetectorCounts {
    /// The sum of the robots' counts in `run`, with the wait of `wait_steps`.
    pub fn of(run: &WorldRun, wait_steps: u64) -> Self {
        let mut c = Self {
            wait_steps,
            ..Self::default()
        };
        for r in run.reports.iter().flatten() {
            let d = &r.detector;
            c.windows_decided += d.windows_decided;
            c.windows_partial += d.windows_partial;
            c.windows_skipped += d.windows_skipped;
            c.samples_matched += d.samples_matched;
            c.samples_unmatched += d.samples_unmatched;
            c.messages_missing += d.messages_missing;
            c.messages_late += d.messages_late;
        }
        c
    }
}

/// How many of its own steps a real-time robot's detector waits for a neighbour's message:
/// ⌈silent_after / dt_s⌉ (a neighbour that has sent nothing for that long is silent anyway).
pub fn detector_wait_steps(silent_after: std::time::Duration, dt_s: f64) -> u64 {
    (silent_after.as_secs_f64() / dt_s).ceil().max(1.0) as u64
}

/// The injected network's counts.
#[derive(Debug, Clone, Serialize)]
pub struct InjectedCounts {
    /// Neighbour messages the robots received.
    pub messages: u64,
    /// Of them, dropped by the injected loss.
    pub lost: u64,
    /// Steps at which a robot broadcast its law messages (positions, gradient terms, shares):
    /// about `rate_hz` × the run's duration per robot.
    pub broadcasts: u64,
    /// Law messages the robots did not send: their step was not a broadcast's.
    pub unsent: u64,
    /// Per robot (index 0 = robot 1): the neighbour messages it received (0 for a robot that
    /// sent no report).
    pub messages_by_robot: Vec<u64>,
}

/// The `deploy` section of `run` (`network`: whether the scenario has a `[network]` section).
pub fn section(
    run: &WorldRun,
    mode: Mode,
    robots_per_process: usize,
    network: bool,
) -> DeploySection {
    let n = run.reports.len();
    let mut ignored = run.ignored;
    let mut received = run.received;
    for r in run.reports.iter().flatten() {
        ignored.add(&r.ignored);
        received += r.received;
    }
    let mut lost: Vec<usize> = run.lost.iter().map(|i| i + 1).collect();
    lost.sort_unstable();
    lost.dedup();
    DeploySection {
        mode: match mode {
            Mode::Lockstep => "lockstep",
            Mode::Realtime { .. } => "realtime",
        },
        processes: n.div_ceil(robots_per_process.max(1)),
        robots_per_process,
        silent_after_s: match mode {
            Mode::Lockstep => None,
            Mode::Realtime { silent_after } => Some(silent_after.as_secs_f64()),
        },
        lost_robots: lost,
        held_steps: run.held_steps.clone(),
        late_steps: run.late_steps,
        messages_received: received,
        messages_ignored: ignored,
        unreported_robots: (0..n)
            .filter(|&i| run.reports[i].is_none())
            .map(|i| i + 1)
            .collect(),
        stopped: run.stopped.clone(),
        detector: None,
        injected: (network && matches!(mode, Mode::Realtime { .. })).then(|| {
            let r = run.reports.iter().flatten();
            let sum = |k: usize| r.clone().map(|r| r.injected[k]).sum();
            InjectedCounts {
                messages: sum(0),
                lost: sum(1),
                broadcasts: sum(2),
                unsent: sum(3),
                messages_by_robot: run
                    .reports
                    .iter()
                    .map(|r| r.as_ref().map_or(0, |r| r.injected[0]))
                    .collect(),
            }
        }),
    }
}

/// The `silent` alarms as summary alarms, each raise with the time its robot was heard again.
pub fn silent_alarms(silences: &[Silence], silent_after_s: f64) -> Vec<AlarmRecord> {
    let mut out: Vec<AlarmRecord> = Vec::new();
    for s in silences {
        if s.back {
            if let Some(a) = out
                .iter_mut()
                .rev()
                .find(|a| a.robot == s.robot + 1 && a.by == Some(s.by + 1) && a.t_end_s.is_none())
            {
                a.t_end_s = Some(s.t_s);
            }
            continue;
        }
        out.push(AlarmRecord {
            t_s: s.t_s,
            robot: s.robot + 1,
            kind: "silent",
            edge: None,
            isolated: true,
            residuals: vec![s.cause.to_string()],
            statistic: s.silent_for_s,
            threshold: if s.cause == "liveliness" {
                0.0
            } else {
                silent_after_s
            },
            residual_m: [0.0, 0.0],
            by: Some(s.by + 1),
            t_end_s: None,
        });
    }
    out
}

/// The figures of the true poses a real-time world reports (as the run summary defines them):
/// whether every desired edge stayed inside its FOV, the first loss, the smallest side
/// distance and the largest formation error over the steps.
#[derive(Debug, Clone)]
pub struct PoseMonitor {
    edges: Vec<(usize, usize)>,
    fov: fov_core::geometry::Fov,
    lookahead_m: f64,
    /// Every desired edge inside so far.
    pub edges_kept: bool,
    /// The first loss.
    pub first_edge_loss: Option<EdgeLoss>,
    /// Smallest side distance (m).
    pub min_side_distance_m: f64,
    /// Largest formation error (m).
    pub max_formation_error_m: f64,
}

impl PoseMonitor {
    /// The monitor of `built`'s desired edges.
    pub fn new(built: &Built) -> Self {
        let p = &built.config.potentials;
        Self {
            edges: built
                .graph
                .edges()
                .iter()
                .map(|e| (e.tail, e.head))
                .collect(),
            fov: p.fov,
            lookahead_m: p.lookahead_m,
            edges_kept: true,
            first_edge_loss: None,
            min_side_distance_m: f64::INFINITY,
            max_formation_error_m: 0.0,
        }
    }

    /// Takes the poses `[x_0, y_0, θ_0, ...]` at time `t_s`.
    pub fn observe(&mut self, t_s: f64, poses: &[f64]) {
        for &(i, j) in &self.edges {
            let p_i = Vector2::new(poses[3 * i], poses[3 * i + 1]);
            let p_j = Vector2::new(poses[3 * j], poses[3 * j + 1]);
            let h_i = heading(poses[3 * i + 2]);
            let d = self.fov.side_distances_at_heading(&p_i, h_i, &p_j);
            let side = d[0].min(d[1]).min(d[2]);
            self.min_side_distance_m = self.min_side_distance_m.min(side);
            // NaN (a pose gone bad) counts as lost.
            let inside = side > 0.0;
            if !inside && self.edges_kept {
                self.edges_kept = false;
                self.first_edge_loss = Some(EdgeLoss {
                    edge: [i + 1, j + 1],
                    t_s,
                });
            }
            let form = (p_i + h_i * self.lookahead_m - p_j).norm();
            self.max_formation_error_m = self.max_formation_error_m.max(form);
        }
    }
}

/// The summary of a real-time deployment.
#[derive(Debug, Clone, Serialize)]
pub struct RealtimeSummary {
    /// Scenario name.
    pub scenario: String,
    /// n.
    pub robots: usize,
    /// Desired edges.
    pub edges: usize,
    /// Steps the world took.
    pub steps: u64,
    /// Step (s).
    pub dt_s: f64,
    /// The world's time at the end (s).
    pub t_final_s: f64,
    /// Every desired edge stayed inside its FOV (true positions) at every step's end.
    pub edges_kept: bool,
    /// The first loss, if any.
    pub first_edge_loss: Option<EdgeLoss>,
    /// Smallest side distance of any desired neighbour over the steps' ends (m).
    pub min_side_distance_m: f64,
    /// Largest formation error over the steps' ends (m).
    pub max_formation_error_m: f64,
    /// `[i, j, k_ij]` at the end, as the robots reported them (adaptive runs; robots that sent
    /// no report are missing).
    pub gains_final: Vec<(usize, usize, f64)>,
    /// The alarms the robots' detectors raised (by time), then the `silent` alarms.
    pub alarms: Vec<AlarmRecord>,
    /// With a `[reaction]` section: the reactions the robots' own views of the alarms started,
    /// as the robots reported them at the end, by start (several robots' records of one
    /// reaction as one; its start is the earliest, the detector time at which a robot first
    /// acted on the alarm, which is later than the window's end by the detector's lag).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reactions: Option<Vec<crate::detect::ReactionRecord>>,
    /// The ages of the commands the world integrated with.
    pub command_age_s: AgeSummary,
    /// The deployment.
    pub deploy: DeploySection,
    /// Wall-clock seconds of the run.
    pub wall_s: f64,
}

impl RealtimeSummary {
    /// Prints the alarms, one a line, and the detector's counts (the text output of `fov
    /// deploy --realtime`).
    pub fn print_alarms(&self) {
        for a in &self.alarms {
            match a.by {
                Some(by) => println!(
                    "  alarm {}: robot {} (raised by robot {by}) at t = {} s",
                    a.kind, a.robot, a.t_s
                ),
                None => println!(
                    "  alarm {}: robot {}{} at t = {} s (isolated: {})",
                    a.kind,
                    a.robot,
                    a.edge
                        .map_or(String::new(), |e| format!(", edge {}->{}", e[0], e[1])),
                    a.t_s,
                    a.isolated
                ),
            }
        }
        if let Some(d) = &self.deploy.detector {
            println!(
                "  detector: {} windows decided ({} partial, {} skipped), {} edge samples matched, {} unmatched, {} messages missing at the deadline of {} steps, {} late",
                d.windows_decided,
                d.windows_partial,
                d.windows_skipped,
                d.samples_matched,
                d.samples_unmatched,
                d.messages_missing,
                d.wait_steps,
                d.messages_late
            );
        }
    }
}

/// The reactions the robots reported, by start: the records of the same robot, edge and kind
/// whose times overlap (several robots' views of one reaction) as one, from the earliest start
/// to the latest end (standing if one stands).
fn reactions_of(run: &WorldRun, built: &Built) -> Vec<crate::detect::ReactionRecord> {
    let mut all: Vec<fov_core::swarm::Reaction> = run
        .reports
        .iter()
        .flatten()
        .flat_map(|r| r.reactions.iter().copied())
        .collect();
    all.sort_by(|a, b| a.t_start_s.total_cmp(&b.t_start_s));
    let mut merged: Vec<fov_core::swarm::Reaction> = Vec::new();
    for x in all {
        let open = merged.iter_mut().rev().find(|y| {
            (y.robot, y.edge, y.kind) == (x.robot, x.edge, x.kind)
                && y.t_end_s.is_none_or(|e| x.t_start_s <= e)
        });
        match open {
            Some(y) => {
                y.t_end_s = match (y.t_end_s, x.t_end_s) {
                    (Some(a), Some(b)) => Some(a.max(b)),
                    _ => None,
                }
            }
            None => merged.push(x),
        }
    }
    crate::detect::reaction_records_of(&merged, built)
}

/// The real-time summary of `run`.
pub fn realtime_summary(
    built: &Built,
    run: &WorldRun,
    monitor: &PoseMonitor,
    mode: Mode,
    robots_per_process: usize,
    wall_s: f64,
) -> RealtimeSummary {
    let g = &built.graph;
    let mut gains_final = Vec::new();
    for (i, r) in run.reports.iter().enumerate() {
        let Some(r) = r else { continue };
        for (e, k) in g.out_edges(i).zip(&r.gains) {
            let ed = g.edges()[e];
            gains_final.push((ed.tail + 1, ed.head + 1, *k));
        }
    }
    let silent_after_s = match mode {
        Mode::Realtime { silent_after } => silent_after.as_secs_f64(),
        Mode::Lockstep => 0.0,
    };
    let steps = run.world.steps();
    let mut detected = run.detected.clone();
    detected.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    let mut alarms = crate::detect::records_of(&detected, built);
    alarms.extend(silent_alarms(&run.silences, silent_after_s));
    let mut deploy = section(
        run,
        mode,
        robots_per_process,
        built.config.network.is_some(),
    );
    if built.config.detector.is_some()
        && let Mode::Realtime { silent_after } = mode
    {
        deploy.detector = Some(DetectorCounts::of(
            run,
            detector_wait_steps(silent_after, built.config.dt_s),
        ));
    }
    RealtimeSummary {
        scenario: built.name.clone(),
        robots: g.robots(),
        edges: g.edge_count(),
        steps,
        dt_s: built.config.dt_s,
        t_final_s: run.world.t_s(),
        edges_kept: monitor.edges_kept,
        first_edge_loss: monitor.first_edge_loss.clone(),
        min_side_distance_m: monitor.min_side_distance_m,
        max_formation_error_m: monitor.max_formation_error_m,
        gains_final,
        alarms,
        reactions: built
            .config
            .reaction
            .is_some()
            .then(|| reactions_of(run, built)),
        command_age_s: run.ages.summary(),
        deploy,
        wall_s,
    }
}
