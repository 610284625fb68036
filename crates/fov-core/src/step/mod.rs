//! The step: the closed loop as an explicit ODE $\dot x = f(t, x)$, its two evaluation orders
//! (the phased [`Dynamics::rhs`] and the fused step, both over the one law of `law.rs`), its
//! integrators, and the data layout of the hot loop.
//!
//! # The vector field
//!
//! [`Dynamics::rhs`] evaluates $f(t, x)$ for the flat state
//! `x = [poses (3n) | gains (|E|, adaptive only) | p̄ (2n) | δ̂ (2n) (observer only)]` into a
//! caller-owned output slice, with a caller-owned [`Workspace`]. The FOV mask
//! $E = G_{fov} \odot G_{desired}$ (which desired edges act) is frozen over a step; it is either
//! computed by the first stage of the step ([`Mask::Update`]) or given ([`Mask::Frozen`]).
//! For each robot i the field is the paper's law (`eq:u_i`)
//!
//! $$\dot p_i = -k_p \sum_{j \in N_i^+} k_{ij} \nabla_{p_i} \bar V_{ij} + u^{ext}_i + \delta^u_i(t), \qquad \dot\theta_i = -k_\theta \sum_{j \in N_i^+} k_{ij} \frac{\partial \bar V_{ij}}{\partial \theta_i} + \omega^{ext}_i,$$
//!
//! evaluated on the positions the law reads (true, measured $p + \delta^p$, or the observer's
//! estimates $\bar p$), plus the observer and gain dynamics of [`crate::swarm`].
//!
//! # Phases of one evaluation
//!
//! 0. **Per fault** (`eval_faults`): the value $\delta_f(t)$ of every fault at the stage's time,
//!    each signal once: faults with the same signal, axes and window (the paper's one sine on
//!    five followers) share one evaluation, and a signal other than noise is evaluated once for
//!    both axes. Every later use of a fault in the stage reads these values.
//! 1. **Per robot** (`frame`): the heading $h_i = (\cos\theta_i, \sin\theta_i)$ once, and, when
//!    it is not the true position, the law position (sensor faults summed from an index built
//!    at construction), into struct-of-arrays buffers.
//! 2. **Per edge** (`edges`): the FOV mask (first stage only) and the gradient-only potential
//!    kernel [`crate::potentials::PotentialParams::gradient_at_heading`] into struct-of-arrays buffers
//!    $(\partial_x \bar V_e, \partial_y \bar V_e, \partial_\theta \bar V_e, \bar V_e)$; with
//!    adaptive gains [`crate::potentials::PotentialParams::evaluate_at_heading`] instead, which
//!    gives the same gradient and the Hessian blocks in one call, on 8 edges at a time in
//!    absolute sensing (`edges_hessian`).
//! 3. **Per robot** (`nodes`): the gather of $\xi_e = k_e \nabla_{s_{tail}} \bar V_e$ into the
//!    nodes, $(B_+\xi)_v$ and $(B\xi)_v$, through the CSR adjacency of [`DiGraph`], in a fixed
//!    order (below), then the robot's input, leader input (from the heading of phase 1), faults
//!    and observer.
//! 4. Adaptive gains (sequential).
//!
//! Phases 1–3 touch disjoint outputs per robot or per edge, so they run in parallel chunks
//! ([`Workspace::set_parallel`]) with results that do not depend on the chunking. The swarm's
//! step runs the plain law (true positions, no observer, no adaptive gains, no MATLAB switch)
//! as one fused pass per stage instead, with the same operations in the same orders (see the
//! impl block "The fused step" of [`Dynamics`]).
//!
//! # Files
//!
//! This file holds [`Dynamics`], [`Workspace`], [`Stages`] and phases 0 and 4; `frame.rs` phase 1;
//! `law.rs` the law once, as both evaluation orders call it (the per-edge terms and whether an
//! edge acts, the gather, the commanded input and applied velocity, the integrators' updates);
//! `build.rs` the validation of a configuration and the indices built from it (and the
//! setters that rebuild them, and what keeps a configuration from the fused step);
//! `edges.rs` phase 2; `nodes.rs` phase 3; `layout.rs` the layout of the state vector and the
//! fault and camera indices; `fused/` the fused step (the step and its passes, one pass in
//! blocks of robots, the monitor's folds), and `next.rs` its cache of the next step's
//! first-stage edges, evaluated with the FOV test of the next state (the fused step uses it,
//! not the reverse); `lanes.rs` the edge kernel on 8 lanes (of the fused step and of phase 2)
//! and the fast arithmetic ([`exp_fast`], [`heading_fast`]); `integrate.rs` the monitor, its
//! folds over the edges, the integrators and the FOV tests of a step's end; `chunks.rs` the
//! parallel chunking; `tests.rs` the tests.
//!
//! # Order of accumulation
//!
//! Floating-point sums are not associative, so every sum has one fixed order, independent of
//! threads: $(B_+\xi)_v$ adds the out-edges of v by ascending head; $(B\xi)_v$ visits every edge
//! touching v in the sorted (tail, head) order: the in-edges whose tail is below v, then v's
//! out-edges, then the remaining in-edges. Fault sums follow the order of
//! [`SwarmConfig::faults`]. The monitor's sums run sequentially over edges or robots.

use crate::adaptive::{AdaptiveError, AdaptiveStats, AdaptiveWorkspace, EdgeModel};
use crate::body;
use crate::config::{
    Integrator, Kernel, LeaderFeedforward, LeaderMotion, Monitor, STATE_LIMIT, Sensing, StepError,
    SwarmConfig,
};
use crate::error::{ConfigError, non_negative, positive};
use crate::faults::{CameraEffect, CameraFault, Fault, FaultTarget, NoiseStreams};
use crate::geometry::inside_by_margin;
use crate::graph::DiGraph;
use nalgebra::{Vector2, Vector3};

mod build;
mod chunks;
mod edges;
mod frame;
mod fused;
mod integrate;
mod lanes;
mod law;
mod layout;
mod next;
mod nodes;
pub(crate) mod robot;
#[cfg(test)]
mod tests;

use chunks::{Split, Strided, for_chunks, map_chunks};
use law::EdgeTerms;
use layout::{CameraIndex, FaultIndex, Layout, fault_twins};

pub use build::{FusedObstacle, fast_kernel_refused, fused_obstacle};
pub use lanes::{exp_fast, heading_fast};

use crate::isa::generic_only;
use fused::ready_lists;
pub(crate) use fused::{FoldedMonitor, FusedStepIn, FusedStepOut};
pub(crate) use integrate::{EdgeExtremes, LaneExtremes, ObserverExtremes, formation_error_m};

/// Robots (or edges) per parallel chunk.
const CHUNK: usize = 2048;

/// Slots of the ring that holds the folded monitor's per-robot intermediates on one thread
/// (a power of two; 128 robots' intermediates take 9 KiB).
const MON_RING: usize = 128;
const _: () = assert!(MON_RING.is_power_of_two());

/// The unit heading $h(\theta) = (\cos\theta, \sin\theta)$, as [`Dynamics::headings`] computes it.
#[inline(never)]
fn unit_heading(theta: f64) -> Vector2<f64> {
    let (s, c) = theta.sin_cos();
    Vector2::new(c, s)
}

/// Which desired edges act during an evaluation.
#[derive(Debug)]
pub enum Mask<'a> {
    /// Use the given mask (later stages of a step, or the lagged MATLAB mask).
    Frozen(&'a [bool]),
    /// Compute the mask at this state from the law's positions, $\min_k \delta_k \ge$ the
    /// margin, and write it (the first stage of a step).
    Update(&'a mut [bool]),
}

/// The parameters of the closed loop: configuration, graph and the indices built from them.
///
/// Immutable during a run; [`Dynamics::rhs`] is a pure function of `(self, t, x, mask)` apart
/// from the MATLAB feed-forward memory kept in the [`Workspace`].
#[derive(Debug, Clone)]
pub struct Dynamics {
    pub(crate) cfg: SwarmConfig,
    pub(crate) graph: DiGraph,
    pub(crate) layout: Layout,
    leader_of: Vec<Option<usize>>,
    pub(crate) has_sensor_faults: bool,
    sensor: FaultIndex,
    actuator: FaultIndex,
    /// [`fault_twins`] of `cfg.faults`.
    fault_twin: Vec<Option<usize>>,
    /// The noise streams of `cfg.faults` and of `cfg.camera_faults`.
    fault_streams: NoiseStreams,
    camera_streams: NoiseStreams,
    /// This list of faults' number ([`layout::next_faults_id`]).
    faults_id: u64,
    /// This list of camera faults' number, as `faults_id`.
    camera_id: u64,
    camera: CameraIndex,
    /// Relative sensing: the law reads the body-frame measurements $z_{ij}$.
    pub(crate) relative: bool,
    /// Tail of every edge (SoA copy of the sorted edge list).
    tail: Vec<usize>,
    /// Head of every edge.
    head: Vec<usize>,
    /// Edges grouped by the larger of their two robots (CSR: `ready_edge[ready_start[v]..
    /// ready_start[v + 1]]`), so the fused step tests an edge's FOV as soon as both its robots
    /// have their next state.
    ready_start: Vec<usize>,
    ready_edge: Vec<usize>,
    /// For the folded monitor: `mon_ready[v]` is the largest robot index among robots 0..=v and
    /// the tails of their in-edges, so robot v's terms are due once that robot is done.
    mon_ready: Vec<usize>,
    /// For the folded monitor on one thread: robot v's intermediates (B₊ξ, ṡ, u_ext) go to slot
    /// `v & mon_slot_mask` of the workspace's buffers, a ring of [`MON_RING`] slots that stays in
    /// the cache when every robot's terms are due within `MON_RING - 8` robots of it, else
    /// `usize::MAX` (every robot its own slot).
    mon_slot_mask: usize,
    /// For the gather's fixed order, robot v's edges in one place: `[o0, o1, i0, i1, i2]`, its
    /// out-edges `o0..o1` and its in-edges `graph.in_edge_list()[i0..i2]`, of which those at
    /// `i0..i1` come before its out-edges in the sorted edge order (a tail below v).
    gather_ranges: Vec<[usize; 5]>,
    /// Per edge: the broadcast form the law reads instead of the camera under a reaction
    /// ([`Dynamics::set_substitute`]), and how many edges have one.
    substitute: Vec<Option<Substitute>>,
    substitutes_on: usize,
}

/// What the tail i of an edge reads instead of its camera under a camera reaction: the head's
/// broadcast absolute measurement $\hat p_j(t_s)$ sent at $t_s$ with its commanded velocity
/// $\hat u_j$, propagated to the time t of the evaluation and compared with the tail's own
/// measurement,
///
/// $$\hat z_{ij}(t) = R(\theta_i)^\top\big(\hat p_j(t_s) + (t - t_s)\,\hat u_j - \hat p_i(t)\big),
/// \qquad \hat p_i(t) = p_i + \delta^p_i(t).$$
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Substitute {
    /// The head's broadcast absolute measurement $\hat p_j$ (world frame, m).
    pub head_m: Vector2<f64>,
    /// The head's broadcast commanded planar velocity $\hat u_j$ (world frame, m/s).
    pub head_mps: Vector2<f64>,
    /// When the head sent them (s).
    pub sent_s: f64,
}

/// Caller-owned buffers of one evaluation of the vector field, sized once by
/// [`Dynamics::workspace`]. After [`Dynamics::rhs`] they hold the per-robot and per-edge
/// intermediates the monitor and the accessors read.
#[derive(Debug, Clone)]
pub struct Workspace {
    // Per robot (struct of arrays): law position and unit heading.
    px: Vec<f64>,
    py: Vec<f64>,
    hc: Vec<f64>,
    hs: Vec<f64>,
    /// The θ_i each (hc_i, hs_i) was computed from, when `heads_known` (so that
    /// [`Dynamics::headings`] evaluates only the headings that changed).
    heads_of: Vec<f64>,
    heads_known: bool,
    /// Headings of the next state, written by the fused step and swapped in when it commits.
    hc_next: Vec<f64>,
    hs_next: Vec<f64>,
    // Per edge (struct of arrays).
    /// Edges between two parallel parts of the fused step, tested after the parts.
    deferred: Vec<bool>,
    acting: Vec<bool>,
    /// The fused step's first-stage edges ([`next::EdgeCache`]): `[edges_now]` at the state,
    /// the other at the next state. Boxed, so that the step takes them out of the workspace by
    /// moving a pointer, and the two swap roles by `edges_now` alone.
    edge_caches: Option<Box<[next::EdgeCache; 2]>>,
    edges_now: usize,
    /// The state monitor's extremes over the edges at the swarm's state, found by the phased
    /// step's FOV test at its end ([`Dynamics::update_inside`]) and read by the next monitor
    /// (`swarm::state_monitor`) instead of being computed again; `None` when not known.
    pub(crate) state_extremes: Option<EdgeExtremes>,
    /// The state monitor's observer extremes at the state of the last evaluation that kept the
    /// monitor's intermediates, found by its per-robot phase (`nodes`) and read by the monitor
    /// after that first stage (`swarm::state_monitor`); `None` without an observer or after an
    /// evaluation that did not keep them.
    pub(crate) observer_extremes: Option<ObserverExtremes>,
    /// The gradients and $\bar V_e$ of the acting edges (a fused step that reads the edge cache
    /// leaves them there and does not write these).
    terms: EdgeTerms<Vec<f64>>,
    models: Vec<EdgeModel>,
    /// The buffers of the Hessian lane kernel ([`lanes::HessianLanes`]), kept between calls.
    hessian_lanes: lanes::HessianLanes,
    // Per robot results of the gather.
    /// (B ξ)_v in xy, (B₊ ξ)_v in θ.
    node_b: Vec<Vector3<f64>>,
    /// (B₊ ξ)_v.
    node_bp: Vec<Vector3<f64>>,
    /// Rate of the positions the law reads (and θ̇).
    s_dot: Vec<Vector3<f64>>,
    /// Exogenous leader input per robot (zero for followers).
    u_ext: Vec<Vector3<f64>>,
    /// MATLAB feed-forward values c_e, kept across evaluations.
    ff_c: Vec<Vector2<f64>>,
    /// Per fault of the configuration: its value δ_f(t) at the stage's time.
    fault_v: Vec<Vector2<f64>>,
    /// The time (its bits) and the list of faults (its number) of `fault_v`, `None` when not
    /// known: an evaluation at that time of that list reads them instead.
    fault_key: Option<(u64, u64)>,
    /// Per camera fault: its body-frame offset $c_f(t)$ ([`CameraFault::offset`]; zero for the
    /// other effects), at the time and for the list of camera faults of `camera_key`.
    camera_v: Vec<Vector2<f64>>,
    camera_key: Option<(u64, u64)>,
    pub(crate) adaptive: AdaptiveWorkspace,
    adaptive_stats: Option<AdaptiveStats>,
    parallel: bool,
}

impl Workspace {
    /// Sizes the per-fault buffer for `count` faults, so that the step after
    /// [`Dynamics::set_faults`] allocates nothing.
    pub(crate) fn fit_faults(&mut self, count: usize) {
        self.fault_v.resize(count, Vector2::zeros());
        self.fault_key = None;
    }

    /// Sizes the per-camera-fault buffer for `count` camera faults, so that the step after
    /// [`Dynamics::set_camera_faults`] allocates nothing.
    pub(crate) fn fit_cameras(&mut self, count: usize) {
        self.camera_v.resize(count, Vector2::zeros());
        self.camera_key = None;
    }

    /// Whether the per-robot and per-edge phases run in parallel chunks on the current rayon
    /// pool (the results are the same bit for bit).
    pub fn set_parallel(&mut self, parallel: bool) {
        self.parallel = parallel;
    }
    /// See [`Workspace::set_parallel`].
    pub fn parallel(&self) -> bool {
        self.parallel
    }
    /// Unit headings $(\cos\theta_i, \sin\theta_i)$ of the last evaluation's state.
    pub(crate) fn heading(&self, i: usize) -> Vector2<f64> {
        Vector2::new(self.hc[i], self.hs[i])
    }
    /// The faults' values the workspace holds ([`Dynamics::fault_values`]) and the time (its
    /// bits) they are for, if known.
    pub(crate) fn held_fault_values(&self) -> Option<(u64, &[Vector2<f64>])> {
        self.fault_key.map(|(t, _)| (t, &self.fault_v[..]))
    }
    /// The camera faults' offsets the workspace holds ([`Dynamics::camera_offsets`]) and the
    /// time (its bits) they are for, if known.
    pub(crate) fn held_camera_offsets(&self) -> Option<(u64, &[Vector2<f64>])> {
        self.camera_key.map(|(t, _)| (t, &self.camera_v[..]))
    }
    /// The unit headings $(\cos\theta_i)_i, (\sin\theta_i)_i$ the workspace holds.
    pub(crate) fn headings(&self) -> (&[f64], &[f64]) {
        (&self.hc, &self.hs)
    }
    /// Which edges acted in the last evaluation (mask, and head strictly inside).
    pub fn acting(&self) -> &[bool] {
        &self.acting
    }
    /// $(B_+ \xi)_v$ of the last evaluation (with intermediates kept: [`Dynamics::rhs`], the
    /// first stage of a phased monitored step, adaptive steps): the k-weighted sum of the
    /// out-edge gradients $\nabla_{s_v} \bar V_e$ of robot v. (A monitored fused step on one
    /// thread folds the monitor as it goes and keeps these only in a ring of slots.)
    pub fn node_bp(&self) -> &[Vector3<f64>] {
        &self.node_bp
    }
}

/// Caller-owned stage buffers of the integrators.
#[derive(Debug, Clone)]
pub struct Stages {
    k: [Vec<f64>; 4],
    y: Vec<f64>,
    /// The second stage input of the fused RK4 step (it alternates with `y`).
    y2: Vec<f64>,
}

impl Stages {
    /// The derivative of the first stage, $f(t, x)$, after [`Dynamics::integrate`].
    pub fn k1(&self) -> &[f64] {
        &self.k[0]
    }

    pub(crate) fn k1_mut(&mut self) -> &mut [f64] {
        &mut self.k[0]
    }
}

impl Dynamics {
    /// The desired graph.
    pub fn graph(&self) -> &DiGraph {
        &self.graph
    }

    /// Length of the flat state vector.
    pub fn state_len(&self) -> usize {
        self.layout.len
    }

    /// The state at t = 0 for the poses (x, y, θ): gains at `k_initial`, $\bar p(0) = \hat p(0)$,
    /// $\hat\delta(0) = 0$.
    ///
    /// # Panics
    /// If `poses` does not have one entry per robot.
    pub fn initial_state(&self, poses: &[Vector3<f64>]) -> Vec<f64> {
        let lay = self.layout;
        assert_eq!(poses.len(), lay.n, "one pose per robot");
        let mut x = vec![0.0; lay.len];
        for (i, p) in poses.iter().enumerate() {
            x[3 * i..3 * i + 3].copy_from_slice(p.as_slice());
        }
        if let (Some(o), Some(a)) = (lay.gains, &self.cfg.adaptive) {
            x[o..o + self.graph.edge_count()]
                .iter_mut()
                .for_each(|k| *k = a.k_initial);
        }
        if let Some(o) = lay.observer {
            for i in 0..lay.n {
                let ph = lay.pos(&x, i) + self.sensor_total(i, 0.0);
                x[o + 2 * i] = ph.x;
                x[o + 2 * i + 1] = ph.y;
            }
        }
        x
    }

    /// Buffers for [`Dynamics::rhs`], sequential.
    pub fn workspace(&self) -> Workspace {
        let (n, m) = (self.layout.n, self.graph.edge_count());
        Workspace {
            px: vec![0.0; n],
            py: vec![0.0; n],
            hc: vec![0.0; n],
            hs: vec![0.0; n],
            heads_of: vec![0.0; n],
            heads_known: false,
            hc_next: vec![0.0; n],
            hs_next: vec![0.0; n],
            deferred: vec![false; m],
            acting: vec![false; m],
            edge_caches: Some(Box::new(std::array::from_fn(|_| {
                next::EdgeCache::new(m, self.cfg.monitor)
            }))),
            edges_now: 0,
            state_extremes: None,
            observer_extremes: None,
            terms: EdgeTerms::zeros(m, true),
            models: vec![EdgeModel::default(); m],
            hessian_lanes: lanes::HessianLanes::new(),
            node_b: vec![Vector3::zeros(); n],
            node_bp: vec![Vector3::zeros(); n],
            s_dot: vec![Vector3::zeros(); n],
            u_ext: vec![Vector3::zeros(); n],
            ff_c: vec![Vector2::zeros(); m],
            fault_v: vec![Vector2::zeros(); self.cfg.faults.len()],
            fault_key: None,
            camera_v: vec![Vector2::zeros(); self.cfg.camera_faults.len()],
            camera_key: None,
            adaptive: AdaptiveWorkspace::new(&self.graph),
            adaptive_stats: None,
            parallel: false,
        }
    }

    /// Stage buffers for [`Dynamics::integrate`].
    pub fn stages(&self) -> Stages {
        let len = self.layout.len;
        Stages {
            k: std::array::from_fn(|_| vec![0.0; len]),
            y: vec![0.0; len],
            y2: vec![0.0; len],
        }
    }

    /// Sum of the actuator faults $\delta^u_i(t)$ of robot i.
    #[inline]
    pub(crate) fn actuator_total(&self, i: usize, t_s: f64) -> Vector2<f64> {
        self.actuator.total(&self.cfg.faults, i, t_s)
    }

    /// Sum of the sensor faults $\delta^p_i(t)$ of robot i.
    #[inline]
    pub(crate) fn sensor_total(&self, i: usize, t_s: f64) -> Vector2<f64> {
        self.sensor.total(&self.cfg.faults, i, t_s)
    }

    /// [`Dynamics::sensor_total`] at the time of the last stage evaluated into `ws`.
    #[inline]
    pub(crate) fn sensor_total_of_stage(&self, i: usize, ws: &Workspace) -> Vector2<f64> {
        self.sensor.total_from(&ws.fault_v, i)
    }

    /// The value $\delta_f(t)$ of every fault at `t_s` into the workspace
    /// ([`Dynamics::fault_values`]), unless it holds them for this time and these faults: the
    /// detector's sample after a step evaluates them at the next step's time
    /// ([`Dynamics::fault_values_around`]).
    fn eval_faults(&self, t_s: f64, ws: &mut Workspace) {
        let key = Some((t_s.to_bits(), self.faults_id));
        if ws.fault_key != key || ws.fault_v.len() != self.cfg.faults.len() {
            self.fault_values(t_s, &mut ws.fault_v);
            ws.fault_key = key;
        }
    }

    /// The camera faults' offsets at `t_s` into the workspace ([`Workspace::held_camera_offsets`]),
    /// each evaluated once, unless it holds them for this time and these camera faults (the
    /// detector's sample evaluates them at the next step's time).
    #[inline]
    pub(crate) fn camera_offsets(&self, t_s: f64, ws: &mut Workspace) {
        let faults = &self.cfg.camera_faults;
        if faults.is_empty() {
            return;
        }
        let key = Some((t_s.to_bits(), self.camera_id));
        if ws.camera_key != key || ws.camera_v.len() != faults.len() {
            ws.camera_v.resize(faults.len(), Vector2::zeros());
            for (k, (v, f)) in ws.camera_v.iter_mut().zip(faults).enumerate() {
                *v = f.offset_in(t_s, self.camera_streams.get(k));
            }
            ws.camera_key = key;
        }
    }

    /// The faults' values at the start `t_prev_s` of a step into `before` (moved out of the
    /// workspace when it holds them) and at its end `t_s` into the workspace, where the next
    /// step's first stage finds them ([`Workspace::held_fault_values`]).
    pub(crate) fn fault_values_around(
        &self,
        (t_prev_s, t_s): (f64, f64),
        ws: &mut Workspace,
        before: &mut Vec<Vector2<f64>>,
    ) {
        if ws.fault_key == Some((t_prev_s.to_bits(), self.faults_id))
            && before.len() == ws.fault_v.len()
        {
            std::mem::swap(before, &mut ws.fault_v);
            ws.fault_key = None;
        } else {
            self.fault_values(t_prev_s, before);
        }
        self.eval_faults(t_s, ws);
    }

    /// The value $\delta_f(t)$ of every fault at `t_s` into `values` (resized only when the
    /// number of faults changed), each signal once: twins copy ([`fault_twins`]).
    pub(crate) fn fault_values(&self, t_s: f64, values: &mut Vec<Vector2<f64>>) {
        let faults = &self.cfg.faults;
        if values.len() != faults.len() {
            values.resize(faults.len(), Vector2::zeros());
        }
        for (k, f) in faults.iter().enumerate() {
            values[k] = match self.fault_twin[k] {
                Some(k0) => values[k0],
                None => f.value_in(t_s, self.fault_streams.get(k)),
            };
        }
    }

    /// [`Dynamics::sensor_total`] from fault values of [`Dynamics::fault_values`] at that time.
    #[inline]
    pub(crate) fn sensor_total_from(&self, values: &[Vector2<f64>], i: usize) -> Vector2<f64> {
        self.sensor.total_from(values, i)
    }

    /// [`Dynamics::actuator_total`] from fault values of [`Dynamics::fault_values`] at that
    /// time.
    #[inline]
    pub(crate) fn actuator_total_from(&self, values: &[Vector2<f64>], i: usize) -> Vector2<f64> {
        self.actuator.total_from(values, i)
    }

    /// The position of robot i the law reads: $\bar p_i$ with the observer, else the
    /// measurement $p_i + \delta^p_i(t)$ (just $p_i$ without sensor faults).
    #[inline]
    pub(crate) fn law_pos(&self, x: &[f64], t_s: f64, i: usize) -> Vector2<f64> {
        if let Some(p) = self.layout.p_bar(x, i) {
            return p;
        }
        let p = self.layout.pos(x, i);
        if self.has_sensor_faults {
            p + self.sensor_total(i, t_s)
        } else {
            p
        }
    }

    /// Whether the resilient observer runs in the per-robot phase: configured, and its state
    /// (p̄, δ̂) laid out in the state vector.
    #[inline]
    fn observer_runs(&self) -> bool {
        self.cfg.observer.is_some() && self.layout.observer.is_some()
    }

    /// Whether the positions the law reads are the true ones of the state, so that phase 1
    /// computes none: no observer and no sensor faults, or relative sensing (whose
    /// measurements are computed from the true positions).
    #[inline]
    fn reads_true_positions(&self) -> bool {
        self.relative || (self.layout.observer.is_none() && !self.has_sensor_faults)
    }

    /// The FOV measurement of edge `e` at `t_s` for the tail heading `h` (world unit vector):
    /// the perceived body-frame position of the head,
    ///
    /// $$z_{ij} = R(\theta_i)^\top (p_j - p_i) + \sum_f c_f(t, z),$$
    ///
    /// with the camera faults of the edge in configuration order, or `None` when there is no
    /// measurement: the true head is not strictly inside $T_i$ (the camera cannot see it), or a
    /// dropout window is open. A spoofing push is taken along the inward normal of the side
    /// nearest to the true $z$.
    #[inline]
    pub fn measurement(
        &self,
        e: usize,
        t_s: f64,
        x: &[f64],
        h: Vector2<f64>,
    ) -> Option<Vector2<f64>> {
        self.measurement_with(e, t_s, x, h, None)
    }

    /// [`Dynamics::measurement`] with the camera faults' offsets at `t_s` given
    /// ([`Dynamics::camera_offsets`]; `None`: evaluated here): the same numbers.
    #[inline(always)]
    pub(crate) fn measurement_with(
        &self,
        e: usize,
        t_s: f64,
        x: &[f64],
        h: Vector2<f64>,
        offsets: Option<&[Vector2<f64>]>,
    ) -> Option<Vector2<f64>> {
        let (i, j) = (self.tail[e], self.head[e]);
        let r = Vector2::new(x[3 * j] - x[3 * i], x[3 * j + 1] - x[3 * i + 1]);
        let z_true = body::body_from_world(h, r);
        let fov = &self.cfg.potentials.fov;
        if !body::strictly_inside(fov, &z_true) {
            return None;
        }
        let mut z = z_true;
        for &k in &self.camera.fault[self.camera.start[e]..self.camera.start[e + 1]] {
            let f = &self.cfg.camera_faults[k];
            match f.effect {
                CameraEffect::Offset(_) => {
                    z += match offsets {
                        Some(v) => v[k],
                        None => f.offset(t_s),
                    }
                }
                CameraEffect::Dropout => {
                    if f.active(t_s) {
                        return None;
                    }
                }
                CameraEffect::Spoof { rate_mps, max_m } => {
                    if f.active(t_s) {
                        let push = (rate_mps * (t_s - f.start_s)).min(max_m);
                        let side = body::nearest_side(fov, &z_true);
                        z -= body::body_normals(fov)[side] * push;
                    }
                }
            }
        }
        Some(z)
    }

    /// What the law of edge `e` reads at `t_s`: the camera's [`Dynamics::measurement`], or under
    /// a reaction the broadcast form of its [`Substitute`], `None` when that lies outside the
    /// FOV (the law has no neighbour there).
    #[inline]
    pub(crate) fn law_measurement(
        &self,
        e: usize,
        t_s: f64,
        x: &[f64],
        h: Vector2<f64>,
        offsets: Option<&[Vector2<f64>]>,
    ) -> Option<Vector2<f64>> {
        if self.substitutes_on > 0
            && let Some(s) = &self.substitute[e]
        {
            let i = self.tail[e];
            let own = Vector2::new(x[3 * i], x[3 * i + 1]) + self.sensor_total(i, t_s);
            return self.substitute_form(s, t_s, own, h);
        }
        self.measurement_with(e, t_s, x, h, offsets)
    }

    /// The unit heading $h(\theta)$ in the arithmetic of [`SwarmConfig::kernel`]:
    /// [`unit_heading`] or [`heading_fast`].
    #[inline(always)]
    pub(crate) fn unit_heading(&self, theta: f64) -> Vector2<f64> {
        match self.cfg.kernel {
            Kernel::Exact => unit_heading(theta),
            Kernel::Fast => heading_fast(theta),
        }
    }

    /// Evaluates the vector field $\dot x = f(t, x)$ into `out` (module docs give the phases).
    ///
    /// `prev_pose` is the pose part of the state one step earlier, read only by the MATLAB
    /// lag switch (`compat.lagged_mask_and_spring`); other callers may pass `x`. With
    /// [`Mask::Update`] the mask is computed at `x` first. Allocates nothing.
    ///
    /// # Errors
    /// [`StepError::AdaptiveSingular`] from the adaptive law in `paper` mode.
    ///
    /// # Panics
    /// If the slices are not sized for this system.
    pub fn rhs(
        &self,
        t_s: f64,
        x: &[f64],
        prev_pose: &[f64],
        mask: Mask<'_>,
        out: &mut [f64],
        ws: &mut Workspace,
    ) -> Result<(), StepError> {
        self.rhs_inner(t_s, x, prev_pose, mask, false, true, out, ws)
    }

    /// [`Dynamics::rhs`]; `headings_fresh`: the workspace already holds the headings of `x`;
    /// `keep`: store the per-robot intermediates (B ξ, B₊ ξ, ṡ, u_ext) the monitor and the
    /// adaptive law read; without, the gather adds the out-edges only.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn rhs_inner(
        &self,
        t_s: f64,
        x: &[f64],
        prev_pose: &[f64],
        mask: Mask<'_>,
        headings_fresh: bool,
        keep: bool,
        out: &mut [f64],
        ws: &mut Workspace,
    ) -> Result<(), StepError> {
        let lay = self.layout;
        let (n, m) = (lay.n, self.graph.edge_count());
        assert_eq!(x.len(), lay.len, "state sized for this system");
        assert_eq!(out.len(), lay.len, "output sized for this system");
        self.eval_faults(t_s, ws);
        self.frame(x, headings_fresh, ws);
        self.edges(t_s, x, mask, keep, ws);
        let gains = lay.gains.map(|o| &x[o..o + m]);

        // MATLAB feed-forward: running sums c_e of −∇_{p_i}V̄ over each tail's out-edges.
        if self.cfg.compat.leader_feedforward == LeaderFeedforward::MatlabCumulative {
            for v in 0..n {
                let mut running = Vector2::zeros();
                for e in self.graph.out_edges(v) {
                    if ws.acting[e] {
                        running -= Vector2::new(ws.terms.gx[e], ws.terms.gy[e]);
                        ws.ff_c[e] = running;
                    }
                }
            }
        }

        // Phase 3: gather and per-robot outputs.
        let (pose_out, rest) = out.split_at_mut(3 * n);
        let (gain_out, obs_out) = rest.split_at_mut(lay.gains.map_or(0, |_| m));
        let (pbar_out, dhat_out) = obs_out.split_at_mut(obs_out.len() / 2);
        {
            let mut node_b = std::mem::take(&mut ws.node_b);
            let mut node_bp = std::mem::take(&mut ws.node_bp);
            let mut s_dot = std::mem::take(&mut ws.s_dot);
            let mut u_ext = std::mem::take(&mut ws.u_ext);
            let ro: &Workspace = &*ws;
            let data = (
                &mut node_b[..],
                &mut node_bp[..],
                &mut s_dot[..],
                &mut u_ext[..],
                Strided::<3>(pose_out),
                Strided::<2>(pbar_out),
                Strided::<2>(dhat_out),
            );
            let observer_extremes = map_chunks(
                ro.parallel,
                n,
                data,
                &|start, d| self.nodes(t_s, x, prev_pose, gains, ro, keep, start, d),
                &ObserverExtremes::join,
            );
            // Known only where the phase computed them (the state monitor reads them next).
            ws.observer_extremes = (keep && self.observer_runs()).then_some(observer_extremes);
            ws.node_b = node_b;
            ws.node_bp = node_bp;
            ws.s_dot = s_dot;
            ws.u_ext = u_ext;
        }

        // Adaptive gains.
        ws.adaptive_stats = None;
        if let (Some(acfg), Some(k)) = (&self.cfg.adaptive, gains) {
            let st = ws
                .adaptive
                .evaluate(acfg, &self.graph, &ws.models, k, &ws.s_dot)
                .map_err(|err| match err {
                    AdaptiveError::Singular { edge, alpha } => {
                        StepError::AdaptiveSingular { t_s, edge, alpha }
                    }
                })?;
            let k_dot = ws.acting[..m].iter().zip(&ws.adaptive.k_dot[..m]);
            for (out, (&acting, &kd)) in gain_out[..m].iter_mut().zip(k_dot) {
                *out = if acting { kd } else { 0.0 };
            }
            ws.adaptive_stats = Some(st);
        }
        Ok(())
    }
}
