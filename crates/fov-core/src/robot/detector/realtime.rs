//! Robot i's part of the detector in real time ([`RobotDetector::start_realtime`]): the same
//! residuals, tests and isolation as in lockstep, fed with the samples this robot actually
//! took and the neighbours' messages that actually came, matched by the world's step index k.
//!
//! * **Samples.** Every [`DetectorSample`] carries the step k whose end it samples. The robot
//!   hands in the samples of the ticks it processed, in increasing k (a robot that skipped
//!   ticks folds their displacements into the next sample it takes, so that the motion
//!   filter's prediction still covers every step).
//! * **Matching.** The residual $r_{ij}$ of an out-edge at step k needs the head's
//!   $\hat p_j(k)$ ([`DetectorPosition`] of the same k): a sample is held until every head's
//!   position of its k came, or until the robot's newest sample is `wait_steps` steps later
//!   (the deadline); then it is taken with the edges that matched, and the others leave it
//!   out. A window's test of an edge therefore has the matched count c of samples, its
//!   statistic $S = \sum_{k \in W,\ \text{matched}} \lVert r_k\rVert^2/\sigma^2$ and the
//!   threshold of c samples, $\chi^2_{2c}(1-p)$, as the detector computes for any partial
//!   window.
//! * **Windows** are by step index: window w holds the steps $wW \le k < (w+1)W$. It closes
//!   when the robot's samples of it are taken and a later one (or its last step) is; a window
//!   of which the robot took no sample is skipped (not decided).
//! * **Deadlines.** After closing window w the robot waits for its tails' [`EdgeTest`]s of w,
//!   and after its sensor decision for its heads' [`SensorDecision`]s of w, each up to
//!   `wait_steps` more of its own samples; then it decides on what came: a missing test counts
//!   as an edge without samples, a missing decision leaves the head's sensor alarm as it stood
//!   and the camera alarm not isolated. Messages of a window already decided are dropped.
//!
//! None of this waits: each call takes what is there and returns.

use super::RobotDetector;
use crate::detector::EdgeRecord;
use crate::robot::protocol;
use crate::robot::{DetectorPosition, DetectorSample, EdgeTest, SensorDecision, SplitError};
use nalgebra::Vector2;
use std::collections::VecDeque;

/// What a real-time detector did, for the deployment's summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RealtimeCounts {
    /// Windows decided (tests run, isolation done).
    pub windows_decided: u64,
    /// Of them, decided on less than a full window: fewer own samples than its steps, an edge
    /// sample without the head's position by the deadline, or a neighbour's test or decision
    /// missing at its deadline.
    pub windows_partial: u64,
    /// Windows of which the robot took no sample: not decided.
    pub windows_skipped: u64,
    /// Edge samples (a camera measurement of an out-edge) matched with the head's position of
    /// the same step.
    pub samples_matched: u64,
    /// Edge samples left out: no position of their step from the head by the deadline.
    pub samples_unmatched: u64,
    /// Tails' tests and heads' decisions missing at their deadline.
    pub messages_missing: u64,
    /// Tests and decisions that came after their window was decided (dropped).
    pub messages_late: u64,
}

/// What a real-time detector has to send after [`RobotDetector::realtime_advance`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RealtimeOut {
    /// The out-edges' tests of a window that closed, one for each head.
    pub tests: Vec<EdgeTest>,
    /// The sensor decisions of a window, one for each tail.
    pub decisions: Vec<SensorDecision>,
}

/// One of the robot's own samples, held until its edges are matched.
#[derive(Debug, Clone)]
struct Own {
    step: u64,
    t_s: f64,
    /// The time since the sample before (s).
    dt_s: f64,
    theta_rad: f64,
    position_m: Vector2<f64>,
    displacement_m: Vector2<f64>,
    camera_m: Vec<Option<Vector2<f64>>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pending {
    /// Filling the window.
    Filling,
    /// Window `w` closed: waiting for the tails' tests until the own sample `until`.
    Tests { w: u64, until: u64 },
    /// Sensor decision of `w` done: waiting for the heads' decisions until `until`.
    Decisions { w: u64, until: u64 },
}

/// The real-time state of a [`RobotDetector`].
#[derive(Debug, Clone)]
pub(super) struct Realtime {
    wait_steps: u64,
    window_steps: u64,
    /// Samples of steps before this one are ignored (the motion filter starts here).
    first_step: u64,
    /// The newest own sample's step.
    newest: Option<u64>,
    last_t_s: f64,
    own: VecDeque<Own>,
    /// Per out-edge: the head's positions not yet matched, by increasing step.
    heads: Vec<VecDeque<DetectorPosition>>,
    /// Per in-edge: the tail's tests not yet used.
    tests: Vec<Vec<EdgeTest>>,
    /// Per out-edge: the head's decisions not yet used.
    decisions: Vec<Vec<SensorDecision>>,
    /// The window being filled.
    window: u64,
    /// Own samples taken into it.
    own_in_window: u64,
    /// Whether the window under way is partial.
    partial: bool,
    pending: Pending,
    /// The last window whose sensor decision, and whose end, is done.
    sensor_decided: Option<u64>,
    finished: Option<u64>,
    counts: RealtimeCounts,
}

impl RobotDetector {
    /// Switches this detector to real time (module docs of `realtime`): samples of steps
    /// before `first_step` are ignored (the detector's filter starts at that step's
    /// measurement), and a neighbour's message is waited for up to `wait_steps` of this
    /// robot's own samples.
    pub fn start_realtime(&mut self, wait_steps: u64, first_step: u64) {
        let (deg, in_deg) = (self.out.len(), self.heard_in.len());
        self.rt = Some(Box::new(Realtime {
            wait_steps,
            window_steps: self.det.window_steps(),
            first_step,
            newest: None,
            last_t_s: first_step as f64 * self.dt_s,
            own: VecDeque::new(),
            heads: vec![VecDeque::new(); deg],
            tests: vec![Vec::new(); in_deg],
            decisions: vec![Vec::new(); deg],
            window: first_step / self.det.window_steps(),
            own_in_window: 0,
            partial: false,
            pending: Pending::Filling,
            sensor_decided: None,
            finished: None,
            counts: RealtimeCounts::default(),
        }));
    }

    /// The real-time counts (`None` in lockstep).
    pub fn realtime_counts(&self) -> Option<RealtimeCounts> {
        self.rt.as_ref().map(|r| r.counts)
    }

    fn rt_mut(&mut self) -> Result<&mut Realtime, SplitError> {
        let who = self.who();
        self.rt
            .as_deref_mut()
            .ok_or_else(|| protocol(who, "a lockstep message", "a real-time one"))
    }

    /// Takes this robot's sample of step k (`s.step`), which must be later than the last;
    /// returns $\hat p_i(k)$ for the robots that see this one, or `None` for a sample before
    /// the first step.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] in lockstep, for another robot's sample, one with a camera
    /// entry count other than the out-degree, or one not later than the last.
    pub fn realtime_sample(
        &mut self,
        s: &DetectorSample,
    ) -> Result<Option<DetectorPosition>, SplitError> {
        let (id, deg, who) = (self.id, self.out.len(), self.who());
        let rt = self.rt_mut()?;
        if s.robot != id || s.camera_m.len() != deg {
            return Err(protocol(
                who,
                format!("its own detector sample with {deg} camera entries"),
                format!("robot {}'s with {}", s.robot + 1, s.camera_m.len()),
            ));
        }
        if s.step < rt.first_step {
            return Ok(None);
        }
        if rt.newest.is_some_and(|k| s.step <= k) {
            return Err(protocol(
                who,
                format!(
                    "a detector sample of a step after {}",
                    rt.newest.unwrap_or(0)
                ),
                format!("one of step {}", s.step),
            ));
        }
        let dt_s = s.t_s - rt.last_t_s;
        rt.last_t_s = s.t_s;
        rt.newest = Some(s.step);
        rt.own.push_back(Own {
            step: s.step,
            t_s: s.t_s,
            dt_s,
            theta_rad: s.theta_rad,
            position_m: s.position_m,
            displacement_m: s.displacement_m,
            camera_m: s.camera_m.clone(),
        });
        Ok(Some(DetectorPosition {
            from: id,
            step: s.step,
            position_m: s.position_m,
            velocity_mps: s.displacement_m / dt_s,
        }))
    }

    /// Takes a neighbour's detector position (those of robots this one does not see are
    /// ignored, as are those of steps already taken).
    ///
    /// # Errors
    /// [`SplitError::Protocol`] in lockstep.
    pub fn realtime_position(&mut self, b: &DetectorPosition) -> Result<(), SplitError> {
        let slot = self.out_slot(b.from);
        let rt = self.rt_mut()?;
        let Some(slot) = slot else { return Ok(()) };
        let q = &mut rt.heads[slot];
        let at = q.partition_point(|x| x.step < b.step);
        if q.get(at).is_none_or(|x| x.step != b.step) {
            q.insert(at, *b);
        }
        Ok(())
    }

    /// Takes an in-neighbour's test of the edge into this robot.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] in lockstep, from a robot that does not see this one, or
    /// addressed to another.
    pub fn realtime_test(&mut self, t: &EdgeTest) -> Result<(), SplitError> {
        let (slot, id, who) = (self.in_slot(t.from), self.id, self.who());
        let rt = self.rt_mut()?;
        let Some(slot) = slot.filter(|_| t.to == id) else {
            return Err(protocol(
                who,
                "an edge test from a robot that sees this one",
                format!("a test from robot {} to robot {}", t.from + 1, t.to + 1),
            ));
        };
        if rt
            .sensor_decided
            .is_some_and(|d| t.step / rt.window_steps <= d)
        {
            rt.counts.messages_late += 1;
        } else {
            rt.tests[slot].push(*t);
        }
        Ok(())
    }

    /// Takes an out-neighbour's sensor decision.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] in lockstep, from a robot this one does not see, or addressed
    /// to another.
    pub fn realtime_decision(&mut self, d: &SensorDecision) -> Result<(), SplitError> {
        let (slot, id, who) = (self.out_slot(d.from), self.id, self.who());
        let rt = self.rt_mut()?;
        let Some(slot) = slot.filter(|_| d.to == id) else {
            return Err(protocol(
                who,
                "a sensor decision from a robot this one sees",
                format!("a decision from robot {} to robot {}", d.from + 1, d.to + 1),
            ));
        };
        if rt.finished.is_some_and(|f| d.step / rt.window_steps <= f) {
            rt.counts.messages_late += 1;
        } else {
            rt.decisions[slot].push(*d);
        }
        Ok(())
    }

    /// Does what the samples and messages held allow (module docs of `realtime`): takes the
    /// samples whose edges are matched or whose deadline passed, closes windows, decides them
    /// when their neighbours' messages are in or their deadline passed; returns what to send.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] in lockstep.
    pub fn realtime_advance(&mut self) -> Result<RealtimeOut, SplitError> {
        let mut rt = self
            .rt
            .take()
            .ok_or_else(|| protocol(self.who(), "a real-time detector", "a lockstep one"))?;
        let mut out = RealtimeOut::default();
        while self.advance_once(&mut rt, &mut out) {}
        self.rt = Some(rt);
        Ok(out)
    }

    /// One move of [`RobotDetector::realtime_advance`]; `false` when none is possible.
    fn advance_once(&mut self, rt: &mut Realtime, out: &mut RealtimeOut) -> bool {
        let w_steps = rt.window_steps;
        let newest = rt.newest.unwrap_or(0);
        match rt.pending {
            Pending::Tests { w, until } => {
                let of_w = |t: &EdgeTest| t.step / w_steps == w;
                if newest < until && !rt.tests.iter().all(|v| v.iter().any(of_w)) {
                    return false;
                }
                out.decisions.extend(self.decide_sensor_rt(rt, w));
                rt.sensor_decided = Some(w);
                rt.pending = Pending::Decisions {
                    w,
                    until: newest + rt.wait_steps,
                };
                true
            }
            Pending::Decisions { w, until } => {
                let of_w = |d: &SensorDecision| d.step / w_steps == w;
                if newest < until && !rt.decisions.iter().all(|v| v.iter().any(of_w)) {
                    return false;
                }
                self.finish_window_rt(rt, w);
                true
            }
            Pending::Filling => {
                let Some(front) = rt.own.front() else {
                    // The window's last step taken: it closes.
                    if rt.own_in_window > 0 && newest + 1 >= (rt.window + 1) * w_steps {
                        out.tests.extend(self.close_window_rt(rt));
                        return true;
                    }
                    return false;
                };
                let wf = front.step / w_steps;
                if wf > rt.window {
                    if rt.own_in_window > 0 {
                        out.tests.extend(self.close_window_rt(rt));
                    } else {
                        rt.counts.windows_skipped += wf - rt.window;
                        rt.window = wf;
                    }
                    return true;
                }
                let step = front.step;
                let matched = rt.heads.iter().all(|q| q.iter().any(|b| b.step == step));
                if !matched && newest < step + rt.wait_steps {
                    return false;
                }
                self.take_sample_rt(rt);
                true
            }
        }
    }

    /// The front own sample into the window: its motion residual and the matched edges'.
    fn take_sample_rt(&mut self, rt: &mut Realtime) {
        let Some(o) = rt.own.pop_front() else { return };
        let gain = self.det.begin_sample();
        self.det
            .sample_motion(self.id, o.displacement_m, o.position_m, gain, o.dt_s);
        self.theta[self.id] = o.theta_rad;
        self.t_s = o.t_s;
        let h = crate::geometry::heading(o.theta_rad);
        for (slot, e) in self.out.clone().enumerate() {
            let q = &mut rt.heads[slot];
            while q.front().is_some_and(|b| b.step < o.step) {
                q.pop_front();
            }
            let b = q.front().filter(|b| b.step == o.step).copied();
            if b.is_some() {
                q.pop_front();
            }
            let head = self.graph.edges()[e].head;
            if let Some(b) = b {
                self.det.set_broadcast(head, b.position_m, b.velocity_mps);
            }
            match (o.camera_m[slot], b) {
                (Some(z), Some(_)) => {
                    self.det.sample_edge(self.id, head, e, z, h);
                    rt.counts.samples_matched += 1;
                }
                (Some(_), None) => {
                    rt.counts.samples_unmatched += 1;
                    rt.partial = true;
                }
                (None, _) => {}
            }
        }
        self.det.end_sample(o.t_s);
        rt.own_in_window += 1;
    }

    /// Closes the window being filled: the tests of the out-edges and of the motion residual.
    fn close_window_rt(&mut self, rt: &mut Realtime) -> Vec<EdgeTest> {
        if rt.own_in_window < rt.window_steps {
            rt.partial = true;
        }
        for e in self.out.clone() {
            self.det.test_edge(e);
        }
        self.det.test_motion(self.id);
        let w = rt.window;
        let step = (w + 1) * rt.window_steps - 1;
        rt.pending = Pending::Tests {
            w,
            until: rt.newest.unwrap_or(0) + rt.wait_steps,
        };
        let edges = self.graph.edges();
        self.out
            .clone()
            .map(|e| {
                let r = self.det.edge_record(e);
                EdgeTest {
                    from: self.id,
                    to: edges[e].head,
                    step,
                    theta_rad: self.theta[self.id],
                    samples: r.samples,
                    fired: r.fired,
                    statistic: r.statistic,
                    threshold: r.threshold,
                    residual_sum_m: r.residual_sum_m,
                }
            })
            .collect()
    }

    /// Window `w`'s sensor isolation on the tails' tests that came (a missing one counts as
    /// an edge without samples) and the decisions for the tails.
    fn decide_sensor_rt(&mut self, rt: &mut Realtime, w: u64) -> Vec<SensorDecision> {
        let w_steps = rt.window_steps;
        let ins = self.graph.in_edges(self.id).to_vec();
        for (slot, &e) in ins.iter().enumerate() {
            let v = &mut rt.tests[slot];
            let t = v.iter().find(|t| t.step / w_steps == w).copied();
            v.retain(|t| t.step / w_steps > w);
            let record = match t {
                Some(t) => {
                    self.theta[t.from] = t.theta_rad;
                    EdgeRecord {
                        samples: t.samples,
                        fired: t.fired,
                        statistic: t.statistic,
                        threshold: t.threshold,
                        residual_sum_m: t.residual_sum_m,
                    }
                }
                None => {
                    rt.counts.messages_missing += 1;
                    rt.partial = true;
                    EdgeRecord {
                        samples: 0,
                        fired: false,
                        statistic: 0.0,
                        threshold: 0.0,
                        residual_sum_m: Vector2::zeros(),
                    }
                }
            };
            self.det.set_edge_record(e, &record);
        }
        let g = &self.graph;
        let theta = &self.theta;
        self.det.decide_sensor(g, self.id, self.t_s, |r| theta[r]);
        let on = self.det.sensor_standing(self.id);
        let step = (w + 1) * w_steps - 1;
        ins.iter()
            .map(|&e| SensorDecision {
                from: self.id,
                to: g.edges()[e].tail,
                step,
                sensor_alarm: on,
                quiet_other: self.det.quiet_other(g, self.id, e),
            })
            .collect()
    }

    /// Window `w`'s end on the heads' decisions that came (a missing one leaves the head's
    /// sensor alarm as it stood, and a camera alarm it would isolate not isolated).
    fn finish_window_rt(&mut self, rt: &mut Realtime, w: u64) {
        let w_steps = rt.window_steps;
        for (slot, e) in self.out.clone().enumerate() {
            let v = &mut rt.decisions[slot];
            let d = v.iter().find(|d| d.step / w_steps == w).copied();
            v.retain(|d| d.step / w_steps > w);
            self.head_quiet[slot] = match d {
                Some(d) => {
                    let head = self.graph.edges()[e].head;
                    self.det.set_sensor_standing(head, d.sensor_alarm);
                    d.quiet_other
                }
                None => {
                    rt.counts.messages_missing += 1;
                    rt.partial = true;
                    false
                }
            };
        }
        self.decide_own_window();
        rt.counts.windows_decided += 1;
        rt.counts.windows_partial += u64::from(rt.partial);
        rt.finished = Some(w);
        rt.pending = Pending::Filling;
        rt.window = w + 1;
        rt.own_in_window = 0;
        rt.partial = false;
    }
}

#[cfg(test)]
#[path = "realtime_tests.rs"]
mod tests;
