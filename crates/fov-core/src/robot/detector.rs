//! Robot i's part of the fault and attack detector in the split: its motion residual, its
//! out-edges' residuals, the tests of both and its share of the isolation, driven by its
//! [`DetectorSample`] and its neighbours' messages with the detector's own functions
//! ([`crate::detector`]), so that the robots' alarms together are the swarm's detector's.

use super::{DetectorPosition, DetectorSample, EdgeTest, SensorDecision, SplitError, protocol};
use crate::config::DetectorConfig;
use crate::detector::{Alarm, Detector, EdgeRecord};
use crate::error::ConfigError;
use crate::graph::DiGraph;
use nalgebra::Vector2;
use std::ops::Range;

mod realtime;
pub use realtime::{RealtimeCounts, RealtimeOut};

/// Where in a step's end the detector of a robot is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Waiting for the step's [`DetectorSample`].
    Sample,
    /// Sampled; waiting for the heads' [`DetectorPosition`]s, then the edge residuals.
    Positions,
    /// A window closed: waiting for the tails' [`EdgeTest`]s, then the sensor decision.
    Tests,
    /// Waiting for the heads' [`SensorDecision`]s, then the camera and actuator decisions.
    Decisions,
}

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Self::Sample => "detector sample",
            Self::Positions => "edge residuals (its heads' detector positions)",
            Self::Tests => "sensor decision (its tails' edge tests)",
            Self::Decisions => "window's end (its heads' sensor decisions)",
        }
    }
}

/// Robot i's part of the detector ([`crate::detector`]). At every step's end, with the
/// ideal exchange:
///
/// 1. [`RobotDetector::sample`] takes the world's [`DetectorSample`]: the motion residual
///    $\nu_i$; it returns $\hat p_i$ for the robots that see i ([`DetectorPosition`]);
/// 2. [`RobotDetector::receive_position`] from every out-neighbour j, then
///    [`RobotDetector::edge_tests`]: the residuals $r_{ij}$ of the out-edges; when the sample
///    fills the window, each out-edge's test goes to its head ([`EdgeTest`]);
/// 3. (window's end) [`RobotDetector::receive_test`] from every in-neighbour, then
///    [`RobotDetector::sensor_decisions`]: i's sensor isolation, and for each in-neighbour
///    its answer ([`SensorDecision`]);
/// 4. [`RobotDetector::receive_decision`] from every out-neighbour, then
///    [`RobotDetector::finish_window`]: the camera isolation of the out-edges, the actuator
///    isolation of i, the noise estimates' windows.
///
/// The detector's state is that of the swarm's (indexed by the graph's robots and edges, in
/// $O(n + |E|)$), of which robot i writes its own entries and those its neighbours send.
#[derive(Debug, Clone)]
pub struct RobotDetector {
    id: usize,
    det: Detector,
    graph: DiGraph,
    out: Range<usize>,
    dt_s: f64,
    /// The step whose end is being sampled.
    step: u64,
    t_s: f64,
    phase: Phase,
    /// The sample's camera measurements, per out-edge.
    camera: Vec<Option<Vector2<f64>>>,
    /// The headings $\theta$ (rad) this robot knows at the window's end: its own and its
    /// in-neighbours' (every robot's entry; only those are written).
    theta: Vec<f64>,
    /// Per out-edge: whether the head's position (phase `Positions`) or decision (phase
    /// `Decisions`) arrived, and the head's answer to [`Detector::quiet_other`].
    heard_out: Vec<bool>,
    head_quiet: Vec<bool>,
    /// Per in-edge: whether the tail's test arrived.
    heard_in: Vec<bool>,
    /// In real time ([`RobotDetector::start_realtime`]): the samples and messages held until
    /// their window can be decided.
    rt: Option<Box<realtime::Realtime>>,
}

impl RobotDetector {
    /// Robot `id`'s detector of `cfg` over `graph` at the step `dt_s`, from its absolute
    /// measurement at the start $\hat p_i(0)$ (`p_hat_m`, world, m); `keep_broadcasts` for the
    /// reactions, which read the heads' last broadcasts.
    pub(crate) fn new(
        cfg: DetectorConfig,
        graph: DiGraph,
        dt_s: f64,
        id: usize,
        p_hat_m: Vector2<f64>,
        keep_broadcasts: bool,
    ) -> Result<Self, ConfigError> {
        let mut det = Detector::for_robot(cfg, &graph, dt_s, id, p_hat_m)?;
        if keep_broadcasts {
            det.keep_broadcasts();
        }
        let out = graph.out_edges(id);
        let (deg, in_deg) = (out.len(), graph.in_edges(id).len());
        Ok(Self {
            id,
            det,
            out,
            dt_s,
            step: 0,
            t_s: 0.0,
            phase: Phase::Sample,
            camera: vec![None; deg],
            theta: vec![0.0; graph.robots()],
            heard_out: vec![false; deg],
            head_quiet: vec![false; deg],
            heard_in: vec![false; in_deg],
            rt: None,
            graph,
        })
    }

    /// The alarms this robot raised (its sensor and actuator alarms, its out-edges' camera
    /// alarms), in the order the swarm's detector raises them.
    pub fn alarms(&self) -> &[Alarm] {
        self.det.alarms()
    }

    /// Alarms raised beyond [`crate::detector::MAX_ALARMS`].
    pub fn alarms_dropped(&self) -> u64 {
        self.det.alarms_dropped()
    }

    /// Completed windows.
    pub fn windows(&self) -> u64 {
        self.det.windows()
    }

    /// The detector's state (for the reactions).
    pub(crate) fn detector(&self) -> &Detector {
        &self.det
    }

    /// The steps whose end this robot's detector is done with (it waits for the sample of the
    /// next one), or `None` in the middle of a step's end.
    pub fn completed_steps(&self) -> Option<u64> {
        (self.phase == Phase::Sample).then_some(self.step)
    }

    /// The time of the last sample (s).
    pub(crate) fn t_s(&self) -> f64 {
        self.t_s
    }

    /// Whether a window closed at the step's end being processed (its tests and decisions
    /// are exchanged before the next sample).
    pub fn closing(&self) -> bool {
        matches!(self.phase, Phase::Tests | Phase::Decisions)
    }

    fn who(&self) -> String {
        format!("robot {}", self.id + 1)
    }

    fn expect(&self, phase: Phase, what: &str, step: u64) -> Result<(), SplitError> {
        if self.phase != phase || step != self.step {
            return Err(protocol(
                self.who(),
                format!("what its {} of step {} takes", self.phase.name(), self.step),
                format!("{what} of step {step}"),
            ));
        }
        Ok(())
    }

    /// The out-edge slot of head `j`.
    fn out_slot(&self, j: usize) -> Option<usize> {
        let edges = self.graph.edges();
        self.out.clone().position(|e| edges[e].head == j)
    }

    /// The in-edge slot of tail `i`.
    fn in_slot(&self, i: usize) -> Option<usize> {
        let edges = self.graph.edges();
        self.graph
            .in_edges(self.id)
            .iter()
            .position(|&e| edges[e].tail == i)
    }

    /// Step 1: the motion residual of the step's end, and $\hat p_i$ for the robots that see
    /// this one.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] for another robot's sample, one out of turn, or one with a
    /// camera entry count other than the out-degree.
    pub fn sample(&mut self, s: &DetectorSample) -> Result<DetectorPosition, SplitError> {
        self.expect(Phase::Sample, "a detector sample", s.step)?;
        if s.robot != self.id || s.camera_m.len() != self.out.len() {
            return Err(protocol(
                self.who(),
                format!(
                    "its own detector sample with {} camera entries",
                    self.out.len()
                ),
                format!("robot {}'s with {}", s.robot + 1, s.camera_m.len()),
            ));
        }
        let gain = self.det.begin_sample();
        // The step's length as the swarm's sample takes it, t − t_prev.
        let dt = s.t_s - self.step as f64 * self.dt_s;
        self.det
            .sample_motion(self.id, s.displacement_m, s.position_m, gain, dt);
        self.camera.copy_from_slice(&s.camera_m);
        self.theta[self.id] = s.theta_rad;
        self.t_s = s.t_s;
        self.heard_out.iter_mut().for_each(|h| *h = false);
        self.phase = Phase::Positions;
        Ok(DetectorPosition {
            from: self.id,
            step: self.step,
            position_m: s.position_m,
            velocity_mps: s.displacement_m / dt,
        })
    }

    /// Takes an out-neighbour's $\hat p_j$; those of robots this one does not see are ignored.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn.
    pub fn receive_position(&mut self, b: &DetectorPosition) -> Result<(), SplitError> {
        self.expect(Phase::Positions, "a neighbour's detector position", b.step)?;
        if let Some(slot) = self.out_slot(b.from) {
            self.det.set_broadcast(b.from, b.position_m, b.velocity_mps);
            self.heard_out[slot] = true;
        }
        Ok(())
    }

    /// Step 2: the out-edges' residuals; when the sample fills the window, the tests of the
    /// window (the out-edges' and the motion residual's) and each out-edge's [`EdgeTest`] for
    /// its head (none otherwise: the step's end is then done).
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn or while an out-neighbour's position is missing.
    pub fn edge_tests(&mut self) -> Result<Vec<EdgeTest>, SplitError> {
        self.expect(Phase::Positions, "the edge residuals", self.step)?;
        if let Some(slot) = self.heard_out.iter().position(|h| !h) {
            let head = self.graph.edges()[self.out.start + slot].head;
            return Err(protocol(
                self.who(),
                format!("robot {}'s detector position", head + 1),
                "none",
            ));
        }
        let h = crate::geometry::heading(self.theta[self.id]);
        for (slot, e) in self.out.clone().enumerate() {
            if let Some(z) = self.camera[slot] {
                let head = self.graph.edges()[e].head;
                self.det.sample_edge(self.id, head, e, z, h);
            }
        }
        if !self.det.end_sample(self.t_s) {
            self.step += 1;
            self.phase = Phase::Sample;
            return Ok(Vec::new());
        }
        for e in self.out.clone() {
            self.det.test_edge(e);
        }
        self.det.test_motion(self.id);
        self.heard_in.iter_mut().for_each(|h| *h = false);
        self.phase = Phase::Tests;
        let edges = self.graph.edges();
        Ok(self
            .out
            .clone()
            .map(|e| {
                let r = self.det.edge_record(e);
                EdgeTest {
                    from: self.id,
                    to: edges[e].head,
                    step: self.step,
                    theta_rad: self.theta[self.id],
                    samples: r.samples,
                    fired: r.fired,
                    statistic: r.statistic,
                    threshold: r.threshold,
                    residual_sum_m: r.residual_sum_m,
                }
            })
            .collect())
    }

    /// Takes an in-neighbour's [`EdgeTest`] of the edge into this robot.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn, from a robot that does not see this one, or
    /// addressed to another.
    pub fn receive_test(&mut self, t: &EdgeTest) -> Result<(), SplitError> {
        self.expect(Phase::Tests, "an edge test", t.step)?;
        match self.in_slot(t.from) {
            Some(slot) if t.to == self.id => {
                let e = self.graph.in_edges(self.id)[slot];
                self.det.set_edge_record(
                    e,
                    &EdgeRecord {
                        samples: t.samples,
                        fired: t.fired,
                        statistic: t.statistic,
                        threshold: t.threshold,
                        residual_sum_m: t.residual_sum_m,
                    },
                );
                self.theta[t.from] = t.theta_rad;
                self.heard_in[slot] = true;
                Ok(())
            }
            _ => Err(protocol(
                self.who(),
                "an edge test from a robot that sees this one",
                format!("a test from robot {} to robot {}", t.from + 1, t.to + 1),
            )),
        }
    }

    /// Step 3: with every in-neighbour's test, this robot's sensor isolation, and for each
    /// in-neighbour its [`SensorDecision`].
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn or while an in-neighbour's test is missing.
    pub fn sensor_decisions(&mut self) -> Result<Vec<SensorDecision>, SplitError> {
        self.expect(Phase::Tests, "the sensor decision", self.step)?;
        let g = &self.graph;
        if let Some(slot) = self.heard_in.iter().position(|h| !h) {
            let tail = g.edges()[g.in_edges(self.id)[slot]].tail;
            return Err(protocol(
                self.who(),
                format!("robot {}'s edge test", tail + 1),
                "none",
            ));
        }
        let theta = &self.theta;
        self.det.decide_sensor(g, self.id, self.t_s, |r| theta[r]);
        let on = self.det.sensor_standing(self.id);
        let msgs = g
            .in_edges(self.id)
            .iter()
            .map(|&e| SensorDecision {
                from: self.id,
                to: g.edges()[e].tail,
                step: self.step,
                sensor_alarm: on,
                quiet_other: self.det.quiet_other(g, self.id, e),
            })
            .collect();
        self.heard_out.iter_mut().for_each(|h| *h = false);
        self.phase = Phase::Decisions;
        Ok(msgs)
    }

    /// Takes an out-neighbour's [`SensorDecision`].
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn, from a robot this one does not see, or addressed
    /// to another.
    pub fn receive_decision(&mut self, d: &SensorDecision) -> Result<(), SplitError> {
        self.expect(Phase::Decisions, "a sensor decision", d.step)?;
        match self.out_slot(d.from) {
            Some(slot) if d.to == self.id => {
                self.det.set_sensor_standing(d.from, d.sensor_alarm);
                self.head_quiet[slot] = d.quiet_other;
                self.heard_out[slot] = true;
                Ok(())
            }
            _ => Err(protocol(
                self.who(),
                "a sensor decision from a robot this one sees",
                format!("a decision from robot {} to robot {}", d.from + 1, d.to + 1),
            )),
        }
    }

    /// The window's end once the out-neighbours' decisions are in `head_quiet` (lockstep and
    /// real time): the camera isolation of the out-edges, the actuator isolation of this robot,
    /// the noise estimates' windows and the detector's window end.
    fn decide_own_window(&mut self) {
        let g = &self.graph;
        for (slot, e) in self.out.clone().enumerate() {
            let quiet = self.head_quiet[slot];
            self.det.decide_camera(g, e, self.t_s, |_| quiet);
        }
        self.det.decide_actuator(g, self.id, self.t_s);
        for e in self.out.clone() {
            self.det.learn_noise_edge(g, e);
        }
        self.det.learn_noise_motion(self.id);
        self.det.end_window();
    }

    /// Step 4: with every out-neighbour's decision, the camera isolation of the out-edges,
    /// the actuator isolation of this robot and the noise estimates' windows; the step's end
    /// is done.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn or while an out-neighbour's decision is missing.
    pub fn finish_window(&mut self) -> Result<(), SplitError> {
        self.expect(Phase::Decisions, "the window's end", self.step)?;
        let g = &self.graph;
        if let Some(slot) = self.heard_out.iter().position(|h| !h) {
            let head = g.edges()[self.out.start + slot].head;
            return Err(protocol(
                self.who(),
                format!("robot {}'s sensor decision", head + 1),
                "none",
            ));
        }
        self.decide_own_window();
        self.step += 1;
        self.phase = Phase::Sample;
        Ok(())
    }
}
