//! The recorded rows of a run ([`Trajectory`]): row-major time series, their CSV forms, and the
//! recorder's pushes of a swarm's state.

use crate::detect::AlarmRecord;
use fov_core::detector::AlarmKind;
use fov_core::swarm::Swarm;

/// Recorded time series, row-major, one row per recorded step from t = 0.
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    /// Robots n.
    pub robots: usize,
    /// Edges E.
    pub edges: usize,
    /// Time (s), T entries.
    pub t_s: Vec<f64>,
    /// True poses, T × n × 3.
    pub pose: Vec<f64>,
    /// Estimates p̄ (measurement without observer), T × n × 2.
    pub estimate: Vec<f64>,
    /// Measurements p̂, T × n × 2.
    pub measured: Vec<f64>,
    /// Observer residual ẽ, T × n × 2.
    pub e_tilde: Vec<f64>,
    /// Gains k_e, T × E.
    pub gains: Vec<f64>,
    /// Per-robot model-fit cost F_i, T × n.
    pub cost: Vec<f64>,
    /// Edge acting (law's view), T × E.
    pub active: Vec<bool>,
    /// Lyapunov function V, T.
    pub lyapunov: Vec<f64>,
    /// Detector alarms standing at each row, T × n bit flags (1 sensor, 2 actuator, 4 camera on
    /// one of the robot's views); empty without a detector.
    pub alarm_flags: Vec<u8>,
    /// Alarms raised since the previous row, with the index of the row that first shows them.
    pub alarm_events: Vec<(usize, AlarmRecord)>,
    /// Reactions standing at each row, T × (E + n): per edge whether its tail reads the
    /// broadcast form instead of its camera, then per robot whether its broadcasts are
    /// distrusted; empty without reactions.
    pub reacting: Vec<bool>,
}

/// [`Trajectory::alarm_flags`] bit of a sensor alarm.
pub const ALARM_SENSOR: u8 = 1;
/// [`Trajectory::alarm_flags`] bit of an actuator alarm.
pub const ALARM_ACTUATOR: u8 = 2;
/// [`Trajectory::alarm_flags`] bit of a camera alarm.
pub const ALARM_CAMERA: u8 = 4;

impl Trajectory {
    /// Appends row `r` of `other` (same shape).
    pub fn push_row_of(&mut self, other: &Self, r: usize) {
        let (n, m) = (other.robots, other.edges);
        self.t_s.push(other.t_s[r]);
        self.pose
            .extend_from_slice(&other.pose[r * n * 3..(r + 1) * n * 3]);
        self.estimate
            .extend_from_slice(&other.estimate[r * n * 2..(r + 1) * n * 2]);
        self.measured
            .extend_from_slice(&other.measured[r * n * 2..(r + 1) * n * 2]);
        self.e_tilde
            .extend_from_slice(&other.e_tilde[r * n * 2..(r + 1) * n * 2]);
        self.gains
            .extend_from_slice(&other.gains[r * m..(r + 1) * m]);
        self.cost.extend_from_slice(&other.cost[r * n..(r + 1) * n]);
        self.active
            .extend_from_slice(&other.active[r * m..(r + 1) * m]);
        self.lyapunov.push(other.lyapunov[r]);
        if !other.alarm_flags.is_empty() {
            self.alarm_flags
                .extend_from_slice(&other.alarm_flags[r * n..(r + 1) * n]);
        }
        if !other.reacting.is_empty() {
            let w = m + n;
            self.reacting
                .extend_from_slice(&other.reacting[r * w..(r + 1) * w]);
        }
        let row = self.t_s.len() - 1;
        self.alarm_events.extend(
            other
                .alarm_events
                .iter()
                .filter(|(q, _)| *q == r)
                .map(|(_, a)| (row, a.clone())),
        );
    }

    /// Records the state part of a row (before the step that starts from it).
    pub(super) fn push_state(&mut self, s: &Swarm) {
        let n = s.graph().robots();
        self.t_s.push(s.t_s());
        for i in 0..n {
            self.pose.extend_from_slice(s.pose(i).as_slice());
            self.estimate.extend_from_slice(s.estimate(i).as_slice());
            self.measured.extend_from_slice(s.measured(i).as_slice());
            self.e_tilde.extend_from_slice(s.e_tilde(i).as_slice());
        }
        for e in 0..s.graph().edge_count() {
            self.gains.push(s.gain(e));
        }
        if let Some(det) = s.detector() {
            let d = s.dynamics();
            for i in 0..n {
                let mut f = 0;
                for (kind, bit) in [
                    (AlarmKind::Sensor, ALARM_SENSOR),
                    (AlarmKind::Actuator, ALARM_ACTUATOR),
                    (AlarmKind::Camera, ALARM_CAMERA),
                ] {
                    if det.standing(i, kind, d) {
                        f |= bit;
                    }
                }
                self.alarm_flags.push(f);
            }
        }
        if let Some(r) = s.reactions() {
            let m = s.graph().edge_count();
            self.reacting.extend((0..m).map(|e| r.substituted(e)));
            self.reacting.extend((0..n).map(|k| r.distrusted(k)));
        }
    }

    /// Records the monitor part of a row: V, costs and the FOV mask evaluated at the row's state.
    pub(super) fn push_monitor(&mut self, s: &Swarm) {
        self.cost.extend_from_slice(s.cost_by_robot());
        self.active.extend_from_slice(s.acting());
        self.lyapunov.push(s.monitor().v);
    }

    pub(super) fn pop_state(&mut self) {
        let (n, m) = (self.robots, self.edges);
        self.t_s.pop();
        let r = self.t_s.len();
        self.pose.truncate(r * n * 3);
        self.estimate.truncate(r * n * 2);
        self.measured.truncate(r * n * 2);
        self.e_tilde.truncate(r * n * 2);
        self.gains.truncate(r * m);
        if !self.alarm_flags.is_empty() {
            self.alarm_flags.truncate(r * n);
        }
        if !self.reacting.is_empty() {
            self.reacting.truncate(r * (m + n));
        }
    }

    /// An empty buffer for the rows of a swarm of `robots` and `edges`.
    pub fn new(robots: usize, edges: usize) -> Self {
        Self {
            robots,
            edges,
            ..Self::default()
        }
    }

    /// Appends the rows of `other` (same shape), or fails where an allocation would, before
    /// anything is appended (so that a caller keeping rows can report it instead of the process
    /// aborting). The room is reserved amortized, as a push does.
    pub fn try_append(&mut self, other: &Self) -> Result<(), std::collections::TryReserveError> {
        self.t_s.try_reserve(other.t_s.len())?;
        self.pose.try_reserve(other.pose.len())?;
        self.estimate.try_reserve(other.estimate.len())?;
        self.measured.try_reserve(other.measured.len())?;
        self.e_tilde.try_reserve(other.e_tilde.len())?;
        self.gains.try_reserve(other.gains.len())?;
        self.cost.try_reserve(other.cost.len())?;
        self.active.try_reserve(other.active.len())?;
        self.lyapunov.try_reserve(other.lyapunov.len())?;
        self.alarm_flags.try_reserve(other.alarm_flags.len())?;
        self.alarm_events.try_reserve(other.alarm_events.len())?;
        self.reacting.try_reserve(other.reacting.len())?;
        self.t_s.extend_from_slice(&other.t_s);
        self.pose.extend_from_slice(&other.pose);
        self.estimate.extend_from_slice(&other.estimate);
        self.measured.extend_from_slice(&other.measured);
        self.e_tilde.extend_from_slice(&other.e_tilde);
        self.gains.extend_from_slice(&other.gains);
        self.cost.extend_from_slice(&other.cost);
        self.active.extend_from_slice(&other.active);
        self.lyapunov.extend_from_slice(&other.lyapunov);
        self.alarm_flags.extend_from_slice(&other.alarm_flags);
        self.reacting.extend_from_slice(&other.reacting);
        let base = self.t_s.len() - other.t_s.len();
        self.alarm_events.extend(
            other
                .alarm_events
                .iter()
                .map(|(r, a)| (base + r, a.clone())),
        );
        Ok(())
    }

    /// Removes every row, keeping the capacity.
    pub fn clear(&mut self) {
        self.t_s.clear();
        self.pose.clear();
        self.estimate.clear();
        self.measured.clear();
        self.e_tilde.clear();
        self.gains.clear();
        self.cost.clear();
        self.active.clear();
        self.lyapunov.clear();
        self.alarm_flags.clear();
        self.alarm_events.clear();
        self.reacting.clear();
    }

    /// Number of recorded rows.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// The CSV of true poses: header `t,x1,y1,th1,...`, values in shortest round-trip form.
    pub fn poses_csv(&self) -> String {
        let mut out = String::from("t");
        for i in 1..=self.robots {
            out.push_str(&format!(",x{i},y{i},th{i}"));
        }
        out.push('\n');
        for (r, t) in self.t_s.iter().enumerate() {
            out.push_str(&format!("{t:?}"));
            for v in &self.pose[r * 3 * self.robots..(r + 1) * 3 * self.robots] {
                out.push_str(&format!(",{v:?}"));
            }
            out.push('\n');
        }
        out
    }

    /// The CSV of truth, measurement, estimate and residual positions:
    /// `t, then per robot px,py,mx,my,ex,ey,rx,ry` (true, measured, estimated, ẽ).
    pub fn observer_csv(&self) -> String {
        let mut out = String::from("t");
        for i in 1..=self.robots {
            out.push_str(&format!(
                ",px{i},py{i},mx{i},my{i},ex{i},ey{i},etx{i},ety{i}"
            ));
        }
        out.push('\n');
        let n = self.robots;
        for (r, t) in self.t_s.iter().enumerate() {
            out.push_str(&format!("{t:?}"));
            for i in 0..n {
                let p = &self.pose[(r * n + i) * 3..(r * n + i) * 3 + 2];
                let m = &self.measured[(r * n + i) * 2..(r * n + i) * 2 + 2];
                let e = &self.estimate[(r * n + i) * 2..(r * n + i) * 2 + 2];
                let et = &self.e_tilde[(r * n + i) * 2..(r * n + i) * 2 + 2];
                for v in p.iter().chain(m).chain(e).chain(et) {
                    out.push_str(&format!(",{v:?}"));
                }
            }
            out.push('\n');
        }
        out
    }
}
