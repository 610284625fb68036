//! The detector's alarms as the run summary reports them, and its figures against the faults
//! the scenario injected (detection delay, isolation, false alarms).

use crate::scenario::Built;
use fov_core::detector::{Alarm, AlarmKind, Detector};
use fov_core::faults::{CameraEffect, FaultTarget, signal_is_zero};
use fov_core::swarm::Reactions;
use serde::Serialize;

/// One alarm in the run summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlarmRecord {
    /// End of the window that raised it (s).
    pub t_s: f64,
    /// Robot (1-based).
    pub robot: usize,
    /// `sensor`, `actuator` or `camera`.
    pub kind: &'static str,
    /// Camera alarms: the edge `[i, j]` (robot i's view of robot j).
    pub edge: Option<[usize; 2]>,
    /// No other single fault explains the residuals that fired.
    pub isolated: bool,
    /// The residuals that fired: `z[i-j]` (the edge residual of i's view of j), `motion[i]`.
    pub residuals: Vec<String>,
    /// χ² statistic of the strongest of them.
    pub statistic: f64,
    /// Its threshold.
    pub threshold: f64,
    /// Sensor: estimated offset of the robot's measurement (world, m); camera: mean edge
    /// residual (tail's body frame, m); actuator: mean motion innovation (world, m).
    pub residual_m: [f64; 2],
    /// `silent` alarms of a deployment: the robot that raised it (1-based).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub by: Option<usize>,
    /// `silent` alarms of a deployment: when the robot was heard again (s), if it was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_end_s: Option<f64>,
}

/// One reaction in the run summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReactionRecord {
    /// The robot that reacts (the tail, for `broadcast`) or whose broadcasts are distrusted
    /// (1-based).
    pub robot: usize,
    /// `broadcast` reactions: the edge `[i, j]` whose camera robot i stopped reading.
    pub edge: Option<[usize; 2]>,
    /// `broadcast` (the tail reads R(θ_i)ᵀ(p̂_j − p̂_i) instead of its camera) or `distrust`
    /// (nobody uses the robot's broadcasts).
    pub kind: &'static str,
    /// When it started (s).
    pub t_start_s: f64,
    /// When it ended (s); `null` if it stood at the end of the run.
    pub t_end_s: Option<f64>,
}

/// The reactions of a run with robot numbers from 1.
pub fn reaction_records(r: &Reactions, built: &Built) -> Vec<ReactionRecord> {
    reaction_records_of(r.records(), built)
}

/// The records of `reactions` (of `built`'s graph) with robot numbers from 1.
pub fn reaction_records_of(
    reactions: &[fov_core::swarm::Reaction],
    built: &Built,
) -> Vec<ReactionRecord> {
    let g = &built.graph;
    reactions
        .iter()
        .map(|x| ReactionRecord {
            robot: x.robot + 1,
            edge: x.edge.map(|e| {
                let ed = g.edges()[e];
                [ed.tail + 1, ed.head + 1]
            }),
            kind: x.kind.name(),
            t_start_s: x.t_start_s,
            t_end_s: x.t_end_s,
        })
        .collect()
}

/// A fault the scenario injected, and when the detector named it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultDetection {
    /// `sensor`, `actuator` or `camera`.
    pub kind: &'static str,
    /// Robot (1-based; the tail for camera faults).
    pub robot: usize,
    /// Camera faults: the edge.
    pub edge: Option<[usize; 2]>,
    /// Onset (s).
    pub start_s: f64,
    /// First alarm naming it (kind and robot, and edge for camera faults), if any.
    pub detected_s: Option<f64>,
    /// `detected_s − start_s`.
    pub delay_s: Option<f64>,
}

/// The detector's figures in the run summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectorReport {
    /// Window (s) and samples per window.
    pub window_s: f64,
    /// Samples per window.
    pub window_steps: u64,
    /// χ² threshold of a full window.
    pub threshold: f64,
    /// Per-test false-alarm probability.
    pub test_probability: f64,
    /// Completed windows.
    pub windows: u64,
    /// Alarms raised (including any beyond the stored list).
    pub alarms: u64,
    /// Alarms that name no injected fault active at their time (among the stored ones).
    pub false_alarms: u64,
    /// The faults injected (noise and identically-zero signals are not counted as faults).
    pub faults: Vec<FaultDetection>,
    /// How many of them some alarm named.
    pub faults_detected: usize,
    /// Largest delay over the detected faults (s).
    pub detection_delay_s: Option<f64>,
    /// Time of the first alarm (s).
    pub first_alarm_s: Option<f64>,
}

fn kind_of(target: FaultTarget) -> AlarmKind {
    match target {
        FaultTarget::Sensor => AlarmKind::Sensor,
        FaultTarget::Actuator => AlarmKind::Actuator,
    }
}

/// The alarms of `det` with robot numbers from 1 and the residuals named.
pub fn alarm_records(det: &Detector, built: &Built) -> Vec<AlarmRecord> {
    alarm_records_from(det, built, 0)
}

/// [`alarm_records`] from the `first`-th alarm on.
pub fn alarm_records_from(det: &Detector, built: &Built, first: usize) -> Vec<AlarmRecord> {
    records_of(&det.alarms()[first.min(det.alarms().len())..], built)
}

/// The records of `alarms` (of `built`'s graph) with robot numbers from 1 and the residuals
/// named.
pub fn records_of(alarms: &[Alarm], built: &Built) -> Vec<AlarmRecord> {
    records_in(alarms, &built.graph)
}

/// [`records_of`] with the scenario's graph `g` alone.
pub fn records_in(alarms: &[Alarm], g: &fov_core::DiGraph) -> Vec<AlarmRecord> {
    let edge_name = |e: usize| {
        let ed = g.edges()[e];
        format!("z[{}-{}]", ed.tail + 1, ed.head + 1)
    };
    alarms
        .iter()
        .map(|a: &Alarm| {
            let mut residuals = Vec::new();
            match a.kind {
                AlarmKind::Sensor => {
                    let incident = g
                        .out_edges(a.robot)
                        .chain(g.in_edges(a.robot).iter().copied());
                    for (q, e) in incident.enumerate() {
                        if q < 64 && a.incident_fired & (1 << q) != 0 {
                            residuals.push(edge_name(e));
                        }
                    }
                }
                AlarmKind::Camera => residuals.extend(a.edge.map(edge_name)),
                AlarmKind::Actuator => {}
            }
            if a.motion_fired {
                residuals.push(format!("motion[{}]", a.robot + 1));
            }
            AlarmRecord {
                t_s: a.t_s,
                robot: a.robot + 1,
                kind: a.kind.name(),
                edge: a.edge.map(|e| {
                    let ed = g.edges()[e];
                    [ed.tail + 1, ed.head + 1]
                }),
                isolated: a.isolated,
                residuals,
                statistic: a.statistic,
                threshold: a.threshold,
                residual_m: [a.residual_m.x, a.residual_m.y],
                by: None,
                t_end_s: None,
            }
        })
        .collect()
}

/// The faults `built` injects that a detector should name: every robot and camera fault that
/// is not noise and not identically zero, as (kind, robot, edge index, onset).
fn injected(built: &Built) -> Vec<(AlarmKind, usize, Option<usize>, f64)> {
    let cfg = &built.config;
    let mut out = Vec::new();
    for f in &cfg.faults {
        if f.signal.is_noise() || signal_is_zero(&f.signal) {
            continue;
        }
        out.push((kind_of(f.target), f.robot, None, f.start_s));
    }
    for f in &cfg.camera_faults {
        let counts = match f.effect {
            CameraEffect::Offset(s) => !s.is_noise() && !signal_is_zero(&s),
            CameraEffect::Dropout => false,
            CameraEffect::Spoof { rate_mps, .. } => rate_mps > 0.0,
        };
        if counts {
            let e = built.graph.edge_index(f.tail, f.head);
            out.push((AlarmKind::Camera, f.tail, e, f.start_s));
        }
    }
    out
}

/// The detector's figures so far.
pub fn report(det: &Detector, built: &Built) -> DetectorReport {
    let faults = injected(built);
    let matches =
        |a: &Alarm, (kind, robot, edge, start): &(AlarmKind, usize, Option<usize>, f64)| {
            a.kind == *kind
                && a.robot == *robot
                && a.t_s >= *start
                && (a.edge == *edge || edge.is_none())
        };
    let alarms = det.alarms();
    let false_alarms = alarms
        .iter()
        .filter(|a| !faults.iter().any(|f| matches(a, f)))
        .count() as u64;
    let g = &built.graph;
    let detections: Vec<FaultDetection> = faults
        .iter()
        .map(|f| {
            let first = alarms.iter().find(|a| matches(a, f)).map(|a| a.t_s);
            FaultDetection {
                kind: f.0.name(),
                robot: f.1 + 1,
                edge: f.2.map(|e| {
                    let ed = g.edges()[e];
                    [ed.tail + 1, ed.head + 1]
                }),
                start_s: f.3,
                detected_s: first,
                delay_s: first.map(|t| t - f.3),
            }
        })
        .collect();
    let faults_detected = detections.iter().filter(|d| d.detected_s.is_some()).count();
    let detection_delay_s = detections
        .iter()
        .filter_map(|d| d.delay_s)
        .fold(None, |acc: Option<f64>, v| {
            Some(acc.map_or(v, |a| a.max(v)))
        });
    DetectorReport {
        window_s: det.config().window_s,
        window_steps: det.window_steps(),
        threshold: det.threshold(),
        test_probability: det.test_probability(),
        windows: det.windows(),
        alarms: alarms.len() as u64 + det.alarms_dropped(),
        false_alarms,
        faults: detections,
        faults_detected,
        detection_delay_s,
        first_alarm_s: alarms.first().map(|a| a.t_s),
    }
}
