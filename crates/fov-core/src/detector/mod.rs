//! A distributed fault and attack detector with isolation (docs/model.md §8).
//!
//! Every robot uses only what it has: its FOV measurements $z_{ij}$ of its out-neighbours, its
//! own absolute measurement $\hat p_i = p_i + \delta^p_i$, its own commanded motion, and the
//! absolute measurements $\hat p_j$ its out-neighbours broadcast. Two residuals, sampled every
//! step:
//!
//! * **edge residual** (computed by the tail i of each desired edge while it sees its head j)
//!   $$r_{ij} = z_{ij} - R(\theta_i)^\top (\hat p_j - \hat p_i),$$
//!   zero without faults; a sensor fault on i or j adds $-R(\theta_i)^\top(\delta^p_j - \delta^p_i)$,
//!   a camera fault on the edge adds itself, an actuator fault adds nothing;
//! * **motion residual** (per robot): the innovation of a dead-reckoning filter driven by the
//!   robot's commanded displacement $d_k$ over the step,
//!   $$\hat x^-_k = \hat x_{k-1} + d_k, \qquad \nu_k = \hat p_k - \hat x^-_k, \qquad \hat x_k = \hat x^-_k + L \nu_k, \quad L = \Delta t / \tau,$$
//!   which settles at $\tau(\delta^u + \dot\delta^p)$: actuator faults and drifting sensor
//!   faults show here, camera faults do not. The first samples use the gain $\max(L, 1/k)$
//!   (the running mean, the exact estimate of a constant offset), so the filter does not start
//!   with the full error of its first measurement.
//!
//! **Test.** Over non-overlapping windows of W samples, each residual's energy is compared
//! with the χ² law it has without faults: with white measurement noise of standard deviation
//! $\sigma_p$ (absolute) and $\sigma_c$ (camera) per axis, $r_{ij}$ has variance
//! $\sigma_e^2 = \sigma_c^2 + 2\sigma_p^2$ per axis and ν has $\sigma_\nu^2 = 2\sigma_p^2/(2 - L)$, so
//! $S = \sum_{k \in W} \lVert r_k \rVert^2 / \sigma^2 \sim \chi^2_{2c}$ for c samples. A residual fires when
//! $S > \chi^2_{2c}(1 - p)$, with the per-test false-alarm probability
//! $p = \lambda T_w / (3600\,(|E| + n))$ for a stated swarm-wide rate λ per hour (Bonferroni
//! over the tests of a window). The survival function of χ² with an even number of degrees of
//! freedom is exact: $Q(x; 2c) = e^{-x/2} \sum_{k<c} (x/2)^k / k!$.
//!
//! **Estimated noise** (`noise = "estimated"`): each residual instead estimates its own noise
//! level σ̂² and lag-one correlation ρ̂ online from the windows that did not fire (mean-removed,
//! frozen while an alarm on it stands, growth-bounded, a conservative prior until warmed up)
//! and tests $S = \sum \lVert r\rVert^2/\hat\sigma^2$ against the scaled χ² of the matching
//! mean and variance, with real degrees of freedom ([`NoiseEstimate`], `estimate.rs`).
//!
//! **Isolation** (one fault at a time, one-hop information: each robot combines its own tests
//! with those its in-neighbours broadcast about it):
//!
//! * *sensor* on robot k: every measured edge incident on k fires, and there are at least two
//!   (or exactly one and k's motion residual fires too): no single camera fault, and no other
//!   robot's sensor, explains that pattern;
//! * *camera* on edge (i, j): the edge fires and neither endpoint's sensor explains it;
//!   isolated only if both i and j have another measured edge that did not fire (otherwise a
//!   sensor fault on a robot with one measured edge looks the same);
//! * *actuator* on robot k: k's motion residual fires and k has no sensor alarm; isolated if k
//!   has a measured edge (a sensor drift on a robot nobody sees looks the same). With a sensor
//!   alarm on k, k's motion residual is explained by it and an actuator fault there is not
//!   reported.
//!
//! An alarm is raised when its condition starts to hold at the end of a window.

use crate::config::{Integrator, NetworkConfig};
use crate::error::ConfigError;
use crate::graph::DiGraph;
use exchange::{Exchange, Own, Payload};
use nalgebra::Vector2;

mod chi2;
mod estimate;
mod exchange;
mod sample;
mod window;
pub use chi2::{
    SHARED_THRESHOLD_SLOTS, chi2_log_sf, chi2_log_sf_real, chi2_threshold, chi2_threshold_real,
    chi2_threshold_shared, gamma_log_q, ln_gamma, scaled_chi2_threshold,
};
pub use exchange::{MAX_REPEATS, round_steps};
pub(crate) use sample::{commanded_displacement, edge_residual};

pub use crate::config::{DetectorConfig, DetectorNoise, ESTIMATE_MIN_WINDOW_STEPS};
pub use estimate::NoiseEstimate;

/// What the detector reads of the closed loop it watches: the desired graph, the step, the
/// faults' offsets at a time and the FOV measurements. The swarm's
/// [`Dynamics`](crate::step::Dynamics) is one; the detector knows nothing else of the law.
pub trait ClosedLoop {
    /// The desired graph: one edge residual per edge, the incidence for isolation.
    fn graph(&self) -> &DiGraph;

    /// The step Δt (s).
    fn dt_s(&self) -> f64;

    /// The integration scheme, by which the detector integrates the actuator faults' offsets
    /// over a step.
    fn integrator(&self) -> Integrator;

    /// The sum $\delta^p_i(t)$ of the sensor faults of robot i at `t_s` (world frame, m).
    fn sensor_offset_m(&self, i: usize, t_s: f64) -> Vector2<f64>;

    /// The sum $\delta^u_i(t)$ of the actuator faults of robot i at `t_s` (world frame, m/s).
    fn actuator_offset_mps(&self, i: usize, t_s: f64) -> Vector2<f64>;

    /// The FOV measurement $z_{ij}$ of edge `e` (tail i, head j) at `t_s` in the state `x`
    /// (poses first, 3 entries per robot), for the tail heading `h` (world unit vector); `None`
    /// when the tail has no measurement of its head.
    fn measurement(&self, e: usize, t_s: f64, x: &[f64], h: Vector2<f64>) -> Option<Vector2<f64>>;

    /// The unit heading $h_i = (\cos\theta_i, \sin\theta_i)$ of robot i in the state `x`
    /// (by default [`crate::geometry::heading`] of $\theta_i$; a closed loop that already holds
    /// it returns the same numbers).
    fn heading(&self, i: usize, x: &[f64]) -> Vector2<f64> {
        crate::geometry::heading(x[3 * i + 2])
    }

    /// The network the detector's messages cross; `None` (the default) is the ideal exchange.
    fn network(&self) -> Option<NetworkConfig> {
        None
    }
}

/// What an alarm names as faulty.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlarmKind {
    /// The robot's absolute position measurement.
    Sensor,
    /// The robot's actuators.
    Actuator,
    /// The robot's FOV measurement of one neighbour.
    Camera,
}

impl AlarmKind {
    /// `sensor`, `actuator` or `camera`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sensor => "sensor",
            Self::Actuator => "actuator",
            Self::Camera => "camera",
        }
    }
}

/// One alarm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alarm {
    /// End of the window that raised it (s).
    pub t_s: f64,
    /// The robot (0-based).
    pub robot: usize,
    /// What is faulty.
    pub kind: AlarmKind,
    /// The edge, for a camera alarm.
    pub edge: Option<usize>,
    /// Whether the pattern has no other single-fault explanation (module docs).
    pub isolated: bool,
    /// χ² statistic of the strongest residual that fired.
    pub statistic: f64,
    /// Its threshold.
    pub threshold: f64,
    /// Sensor: the estimated offset $\hat\delta^p_k$ (world, m) from the edge residuals; camera:
    /// the window mean of $r_{ij}$ (body frame, m); actuator: the mean innovation ν (world, m).
    pub residual_m: Vector2<f64>,
    /// Edge residuals that fired for this alarm.
    pub edges_fired: usize,
    /// Sensor alarms: which incident edges fired, bit q for the q-th edge of the robot's
    /// out-edges followed by its in-edges (graph order; the first 64).
    pub incident_fired: u64,
    /// Whether the robot's motion residual fired.
    pub motion_fired: bool,
}

/// Partial-window sample counts whose χ² thresholds a detector keeps once computed.
pub const THRESHOLD_CACHE: usize = 4096;

/// Alarms kept per run; later ones are counted in [`Detector::alarms_dropped`].
pub const MAX_ALARMS: usize = 10_000;

/// The detector's state (allocated once; sampling allocates only when an alarm is stored).
#[derive(Debug, Clone)]
pub struct Detector {
    cfg: DetectorConfig,
    window_steps: u64,
    gain: f64,
    var_edge: f64,
    var_motion: f64,
    p_test: f64,
    threshold_full: f64,
    // Per robot.
    x_hat: Vec<Vector2<f64>>,
    p_prev: Vec<Vector2<f64>>,
    m_sq: Vec<f64>,
    m_sum: Vec<Vector2<f64>>,
    m_count: Vec<u32>,
    m_fired: Vec<bool>,
    m_stat: Vec<f64>,
    m_thr: Vec<f64>,
    sensor_on: Vec<bool>,
    actuator_on: Vec<bool>,
    // Per edge.
    e_sq: Vec<f64>,
    e_sum: Vec<Vector2<f64>>,
    e_count: Vec<u32>,
    e_fired: Vec<bool>,
    e_stat: Vec<f64>,
    e_thr: Vec<f64>,
    camera_on: Vec<bool>,
    // The noise estimates (empty for the given noise): per edge (with the sample index of the
    // edge's last sample, for gaps) and per robot.
    e_est: Vec<NoiseEstimate>,
    e_last: Vec<u64>,
    m_est: Vec<NoiseEstimate>,
    in_window: u64,
    samples: u64,
    windows: u64,
    alarms: Vec<Alarm>,
    dropped: u64,
    /// Whether the robots' broadcasts are kept for the reactions ([`Detector::received`]).
    keep_broadcasts: bool,
    /// Per robot: its last broadcast (p̂, commanded velocity) and when it was sent.
    p_hat_sent: Vec<Vector2<f64>>,
    /// The absolute measurements $\hat p_i = p_i + \delta^p_i(t)$ of the sample being taken,
    /// computed once per robot and read by every edge residual.
    p_hat_now: Vec<Vector2<f64>>,
    u_sent: Vec<Vector2<f64>>,
    sent_s: f64,
    /// The χ² thresholds of partial windows by sample count, computed when first needed (NaN
    /// until then; at most [`THRESHOLD_CACHE`] counts).
    thr_by_count: Vec<f64>,
    /// The messages over a network, if the loop has one ([`exchange`]).
    exchange: Option<Box<Exchange>>,
}

/// A robot's broadcast as a neighbour holds it: its absolute measurement, its commanded planar
/// velocity over the step before, and when it sent them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Broadcast {
    /// $\hat p_j = p_j + \delta^p_j$ at `sent_s` (world frame, m).
    pub p_hat_m: Vector2<f64>,
    /// The commanded planar velocity of the step that ended at `sent_s` (world frame, m/s).
    pub u_mps: Vector2<f64>,
    /// When it was sent (s).
    pub sent_s: f64,
}

/// One edge's closed window as its tail holds it: what the head's sensor isolation reads of
/// the tests its in-neighbours ran.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EdgeRecord {
    /// Samples in the window (0: the tail did not see its head).
    pub samples: u32,
    /// Whether the test fired.
    pub fired: bool,
    /// The χ² statistic $S$.
    pub statistic: f64,
    /// Its threshold (0 without samples).
    pub threshold: f64,
    /// $\sum_k r_{ij,k}$ over the window (body frame of the tail, m).
    pub residual_sum_m: Vector2<f64>,
}

impl Detector {
    /// A detector for the system `d` at the state `x` (its first sample).
    pub fn new<L: ClosedLoop + ?Sized>(
        cfg: DetectorConfig,
        d: &L,
        t_s: f64,
        x: &[f64],
    ) -> Result<Self, ConfigError> {
        let dt = d.dt_s();
        let mut det = Self::build(cfg, d.graph(), dt, d.network())?;
        if let Some(nc) = d.network() {
            det.exchange = Some(Box::new(Exchange::new(
                nc,
                dt,
                d.graph(),
                det.window_steps,
            )?));
            det.keep_broadcasts = true;
        }
        det.reset(d, t_s, x);
        Ok(det)
    }

    /// The detector's state for the graph `g` at the step `dt_s` (the edge residuals'
    /// estimates sampled once per message of `network`, if any), every residual at zero and no
    /// exchange yet: [`Detector::new`] resets it to a state, the split's robot starts its own
    /// entries ([`Detector::for_robot`]).
    fn build(
        cfg: DetectorConfig,
        g: &DiGraph,
        dt: f64,
        network: Option<NetworkConfig>,
    ) -> Result<Self, ConfigError> {
        cfg.validate(dt).map_err(|e| e.within("detector"))?;
        let (n, m) = (g.robots(), g.edge_count());
        let window_steps = ((cfg.window_s / dt).round() as u64).max(1);
        let gain = (dt / cfg.motion_time_constant_s).min(1.0);
        let sp2 = cfg.sensor_sigma_m * cfg.sensor_sigma_m;
        let p_test = (cfg.false_alarms_per_hour * cfg.window_s / 3600.0 / (n + m).max(1) as f64)
            .clamp(1e-300, 0.5);
        let full = u32::try_from(window_steps).unwrap_or(u32::MAX);
        let threshold_full = cfg
            .threshold
            .unwrap_or_else(|| chi2_threshold_shared(full, p_test));
        let var_edge = cfg.camera_sigma_m * cfg.camera_sigma_m + 2.0 * sp2;
        let var_motion = 2.0 * sp2 / (2.0 - gain);
        let estimated = cfg.noise == DetectorNoise::Estimated;
        // Over a network the edge residuals are sampled once per message.
        let edge_period = match network {
            Some(nc) => nc.period_steps(dt).max(1.0),
            None => 1.0,
        };
        let est = |var: f64, count: usize, period: f64| {
            let window = ((window_steps as f64 / period).round() as u64).max(1);
            let e = NoiseEstimate::new(var.sqrt(), dt * period, window, p_test);
            vec![e; if estimated { count } else { 0 }]
        };
        Ok(Self {
            cfg,
            window_steps,
            gain,
            var_edge,
            var_motion,
            p_test,
            threshold_full,
            x_hat: vec![Vector2::zeros(); n],
            p_prev: vec![Vector2::zeros(); n],
            m_sq: vec![0.0; n],
            m_sum: vec![Vector2::zeros(); n],
            m_count: vec![0; n],
            m_fired: vec![false; n],
            m_stat: vec![0.0; n],
            m_thr: vec![0.0; n],
            sensor_on: vec![false; n],
            actuator_on: vec![false; n],
            e_sq: vec![0.0; m],
            e_sum: vec![Vector2::zeros(); m],
            e_count: vec![0; m],
            e_fired: vec![false; m],
            e_stat: vec![0.0; m],
            e_thr: vec![0.0; m],
            camera_on: vec![false; m],
            e_est: est(var_edge, m, edge_period),
            e_last: vec![u64::MAX; if estimated { m } else { 0 }],
            m_est: est(var_motion, n, 1.0),
            in_window: 0,
            samples: 0,
            windows: 0,
            alarms: Vec::with_capacity(256),
            dropped: 0,
            keep_broadcasts: false,
            p_hat_sent: vec![Vector2::zeros(); n],
            p_hat_now: vec![Vector2::zeros(); n],
            u_sent: vec![Vector2::zeros(); n],
            sent_s: 0.0,
            thr_by_count: vec![f64::NAN; (window_steps as usize).min(THRESHOLD_CACHE)],
            exchange: None,
        })
    }

    /// Robot `i`'s part of the detector of a closed loop over `g` at the step `dt_s`, over the
    /// ideal exchange, from its absolute measurement $\hat p_i$ at the start (`p_hat_m`, world,
    /// m): the state of every residual and decision is kept for the whole graph (as the
    /// swarm's detector keeps it), of which the robot writes only its own motion residual and
    /// its out-edges' residuals, and the tests and decisions its neighbours send
    /// ([`Detector::set_edge_record`], [`Detector::set_sensor_standing`]).
    pub(crate) fn for_robot(
        cfg: DetectorConfig,
        g: &DiGraph,
        dt_s: f64,
        i: usize,
        p_hat_m: Vector2<f64>,
    ) -> Result<Self, ConfigError> {
        let mut det = Self::build(cfg, g, dt_s, None)?;
        // As `reset` starts every robot.
        det.x_hat[i] = p_hat_m;
        det.p_hat_sent[i] = p_hat_m;
        Ok(det)
    }

    /// Robot j's broadcast of the sample being taken: its absolute measurement $\hat p_j$
    /// (world, m), for the edge residuals of the edges into j, and its commanded velocity over
    /// the step (world, m/s), kept with it for the reactions ([`Detector::keep_broadcasts`]).
    pub(crate) fn set_broadcast(&mut self, j: usize, p_hat_m: Vector2<f64>, u_mps: Vector2<f64>) {
        self.p_hat_now[j] = p_hat_m;
        if self.keep_broadcasts {
            self.p_hat_sent[j] = p_hat_m;
            self.u_sent[j] = u_mps;
        }
    }

    /// Edge `e`'s window as its tail closes it ([`Detector::test_edge`]): what the head needs
    /// of it for its own decisions.
    pub(crate) fn edge_record(&self, e: usize) -> EdgeRecord {
        EdgeRecord {
            samples: self.e_count[e],
            fired: self.e_fired[e],
            statistic: self.e_stat[e],
            threshold: self.e_thr[e],
            residual_sum_m: self.e_sum[e],
        }
    }

    /// Edge `e`'s window as its tail sent it ([`Detector::edge_record`]).
    pub(crate) fn set_edge_record(&mut self, e: usize, r: &EdgeRecord) {
        self.e_count[e] = r.samples;
        self.e_fired[e] = r.fired;
        self.e_stat[e] = r.statistic;
        self.e_thr[e] = r.threshold;
        self.e_sum[e] = r.residual_sum_m;
    }

    /// Robot k's sensor decision of the window as k sent it.
    pub(crate) fn set_sensor_standing(&mut self, k: usize, on: bool) {
        self.sensor_on[k] = on;
    }

    /// Restarts the detector at the state `x` (no alarms, empty windows).
    pub fn reset<L: ClosedLoop + ?Sized>(&mut self, d: &L, t_s: f64, x: &[f64]) {
        for i in 0..self.x_hat.len() {
            let p = Vector2::new(x[3 * i], x[3 * i + 1]);
            self.p_prev[i] = p;
            self.x_hat[i] = p + d.sensor_offset_m(i, t_s);
            self.p_hat_sent[i] = self.x_hat[i];
            self.u_sent[i] = Vector2::zeros();
        }
        self.sent_s = t_s;
        if let Some(ex) = &mut self.exchange {
            ex.clear(d.graph());
            ex.step = (t_s / d.dt_s()).round() as u64;
            for (i, h) in ex.payload.iter_mut().enumerate() {
                while h.steps() <= ex.step {
                    h.push(Payload {
                        p_hat_m: self.x_hat[i],
                        u_mps: Vector2::zeros(),
                    });
                }
            }
            for (e, edge) in d.graph().edges().iter().enumerate() {
                let heading = d.heading(edge.tail, x);
                let own = Own {
                    z: d.measurement(e, t_s, x, heading),
                    p_hat_m: self.x_hat[edge.tail],
                    heading,
                };
                while ex.own[e].steps() <= ex.step {
                    ex.own[e].push(own);
                }
            }
        }
        self.clear_window();
        self.sensor_on.iter_mut().for_each(|v| *v = false);
        self.actuator_on.iter_mut().for_each(|v| *v = false);
        self.camera_on.iter_mut().for_each(|v| *v = false);
        self.e_est.iter_mut().for_each(NoiseEstimate::reset);
        self.m_est.iter_mut().for_each(NoiseEstimate::reset);
        self.e_last.iter_mut().for_each(|v| *v = u64::MAX);
        self.windows = 0;
        self.samples = 0;
        self.alarms.clear();
        self.dropped = 0;
    }

    /// The configuration.
    pub fn config(&self) -> &DetectorConfig {
        &self.cfg
    }

    /// Samples per window W.
    pub fn window_steps(&self) -> u64 {
        self.window_steps
    }

    /// The per-test false-alarm probability p.
    pub fn test_probability(&self) -> f64 {
        self.p_test
    }

    /// The χ² threshold of a full window under the given noise model (with the estimated one
    /// each residual has its own, reported with its alarms).
    pub fn threshold(&self) -> f64 {
        self.threshold_full
    }

    /// Alarms so far (at most [`MAX_ALARMS`]).
    pub fn alarms(&self) -> &[Alarm] {
        &self.alarms
    }

    /// Alarms raised beyond [`MAX_ALARMS`].
    pub fn alarms_dropped(&self) -> u64 {
        self.dropped
    }

    /// Completed windows.
    pub fn windows(&self) -> u64 {
        self.windows
    }

    /// Whether the last completed window fired the residual of edge `e`, with its statistic.
    pub fn edge_test(&self, e: usize) -> (bool, f64) {
        (self.e_fired[e], self.e_stat[e])
    }

    /// Whether the last completed window fired robot `i`'s motion residual, with its statistic.
    pub fn motion_test(&self, i: usize) -> (bool, f64) {
        (self.m_fired[i], self.m_stat[i])
    }

    /// Whether an alarm of `kind` is standing on robot `i` (for camera alarms: on any out-edge).
    pub fn standing<L: ClosedLoop + ?Sized>(&self, i: usize, kind: AlarmKind, d: &L) -> bool {
        match kind {
            AlarmKind::Sensor => self.sensor_on[i],
            AlarmKind::Actuator => self.actuator_on[i],
            AlarmKind::Camera => d.graph().out_edges(i).any(|e| self.camera_on[e]),
        }
    }

    /// Whether a sensor alarm stands on robot `k`.
    pub fn sensor_standing(&self, k: usize) -> bool {
        self.sensor_on[k]
    }

    /// Whether a camera alarm stands on edge `e`.
    pub fn camera_standing(&self, e: usize) -> bool {
        self.camera_on[e]
    }

    /// Whether the last completed window fired edge `e`'s residual, and whether it had a
    /// sample of it (the tail saw its head).
    pub fn edge_window(&self, e: usize) -> (bool, bool) {
        (self.e_fired[e], self.e_thr[e] > 0.0)
    }

    /// Keeps every robot's broadcast from the next sample on, for [`Detector::received`].
    pub fn keep_broadcasts(&mut self) {
        self.keep_broadcasts = true;
    }

    /// The newest broadcast of edge `e`'s head that its tail holds (with the ideal exchange,
    /// the one of the last sample); `None` when it holds none. Needs
    /// [`Detector::keep_broadcasts`].
    pub fn received(&self, e: usize, g: &DiGraph) -> Option<Broadcast> {
        if let Some(ex) = &self.exchange {
            return ex.received[e];
        }
        let head = g.edges()[e].head;
        self.keep_broadcasts.then(|| Broadcast {
            p_hat_m: self.p_hat_sent[head],
            u_mps: self.u_sent[head],
            sent_s: self.sent_s,
        })
    }

    /// The network's delivery model, if the detector's messages cross one.
    pub fn network(&self) -> Option<&crate::network::Network> {
        self.exchange.as_deref().map(|ex| &ex.net)
    }

    fn clear_window(&mut self) {
        self.in_window = 0;
        self.m_sq.iter_mut().for_each(|v| *v = 0.0);
        self.m_sum.iter_mut().for_each(|v| *v = Vector2::zeros());
        self.m_count.iter_mut().for_each(|v| *v = 0);
        self.e_sq.iter_mut().for_each(|v| *v = 0.0);
        self.e_sum.iter_mut().for_each(|v| *v = Vector2::zeros());
        self.e_count.iter_mut().for_each(|v| *v = 0);
    }
}
