//! The swarm: state, configuration, the closed-loop vector field and the allocation-free step.
//!
//! Kinematics (paper §II): $\dot s_i = u_i$ with $s_i = (x_i, y_i, \theta_i)$. Followers run the paper's
//! law (`eq:u_i`)
//!
//! $$u_i = -\sum_{j \in N_i^+} k_{ij} K \nabla_{s_i} \bar V_{ij}(s_i, p_j), \qquad K = \operatorname{diag}(k_p, k_p, k_\theta),$$
//!
//! over the out-neighbours $N_i^+$ whose edge currently acts (head inside the tail's FOV,
//! [`SwarmConfig::edge_margin_m`]), with $\bar V_{ij}$ from [`crate::potentials`] and $k_{ij} = 1$ unless
//! the adaptive gains of [`crate::adaptive`] (paper §IV) are on. Leaders add an exogenous velocity input.
//! Options add faults ([`crate::faults`]), the resilient observer of paper §V ([`ObserverConfig`]) and
//! the quirks of the authors' MATLAB simulator ([`MatlabCompat`]).
//!
//! The state is one flat vector `[poses (3n) | gains (|E|, adaptive only) | p̄ (2n) | δ̂ (2n)
//! (observer only)]`, so Euler and RK4 share one code path. The vector field itself, its phases
//! and its integrators are in [`crate::step`]; [`Swarm`] owns the state, the discrete parts
//! (FOV mask, edge-loss bookkeeping, gain projection) and the monitor.
//!
//! This file holds [`Swarm`]; `monitor.rs` the functions that evaluate the [`Monitor`] after
//! the first stage of a step; `closed_loop.rs` what the [`Detector`] reads of the closed loop
//! ([`ClosedLoop`](crate::detector::ClosedLoop) for [`Dynamics`]); `pool.rs` the worker pool of the parallel step. The
//! configuration ([`SwarmConfig`] and its parts), the step's error and outcome and the
//! [`Monitor`] are plain data defined below the law, in the crate's `config` module, and
//! re-exported here.

use crate::adaptive::AdaptiveWorkspace;
use crate::detector::Detector;
use crate::error::ConfigError;
use crate::faults::{CameraFault, Fault};
use crate::geometry::heading;
use crate::graph::DiGraph;
use crate::step::{Dynamics, FoldedMonitor, FusedStepIn, FusedStepOut, Mask, Stages, Workspace};
use nalgebra::{Vector2, Vector3};
use std::sync::Arc;

mod closed_loop;
mod monitor;
mod pool;
mod reaction;

pub use crate::config::{
    CameraReaction, Integrator, Kernel, Leader, LeaderFeedforward, LeaderMotion, MatlabCompat,
    Monitor, NetworkConfig, ObserverConfig, ReactionConfig, STATE_LIMIT, Sensing, SensorReaction,
    StepError, StepOutcome, SwarmConfig, Turn,
};

use monitor::both_monitors;
#[cfg(test)]
pub(crate) use monitor::state_monitor;
pub use pool::StepPool;
pub use reaction::{MAX_REACTIONS, Reaction, ReactionKind, Reactions};

/// The swarm: configuration, graph, state and workspace.
///
/// A follower that keeps a neighbour in view: robot 1 (0-based 0) at the origin, heading along x, sees
/// robot 2 at (3, 1) m, inside its default triangle (R = 10 m, α = 45°). Robot 2 has no out-neighbour
/// and no input, so only robot 1 moves, descending the edge potential $\bar V_{12}$.
///
/// ```
/// use fov_core::DiGraph;
/// use fov_core::swarm::{Swarm, SwarmConfig};
/// use nalgebra::Vector3;
///
/// let graph = DiGraph::parse(2, "1-2").unwrap();
/// let poses = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(3.0, 1.0, 0.0)];
/// let config = SwarmConfig { dt_s: 0.01, ..SwarmConfig::default() };
/// let mut swarm = Swarm::new(config, graph, &poses).unwrap();
/// let v_start = swarm.evaluate_monitor().unwrap().v;
///
/// for _ in 0..100 {
///     let outcome = swarm.step().unwrap();
///     assert_eq!(outcome.edges_lost, 0);
/// }
/// assert_eq!(swarm.steps(), 100);
/// assert!((swarm.t_s() - 1.0).abs() < 1e-12); // t = k·dt
/// assert!(swarm.acting()[0] && swarm.inside()[0]); // the edge is kept
/// assert!(swarm.evaluate_monitor().unwrap().v < v_start); // V̄₁₂ went down
/// assert_eq!(swarm.pose(1), poses[1]); // the seen robot did not move
/// assert_ne!(swarm.pose(0), poses[0]); // the one that sees it did
/// ```
#[derive(Debug, Clone)]
pub struct Swarm {
    dynamics: Dynamics,
    x: Vec<f64>,
    /// The next state before it is committed.
    tmp: Vec<f64>,
    /// Poses at the start of the previous step (kept only under the MATLAB lag switch).
    prev_pose: Vec<f64>,
    mask: Vec<bool>,
    inside_true: Vec<bool>,
    /// The FOV test of the next state, written by the fused step and swapped in on commit.
    inside_next: Vec<bool>,
    step_index: u64,
    monitor: Monitor,
    /// F_i at the state the monitor describes.
    cost_at_monitor: Vec<f64>,
    ws: Workspace,
    stages: Stages,
    /// Whether the workspace's headings are those of `x`.
    headings_fresh: bool,
    /// Whether the workspace's cache of the fused step's first-stage edges is that of `x`
    /// (the last change of the swarm was a fused step).
    edges_fresh: bool,
    /// Worker threads of the parallel step, if any.
    pool: Option<Arc<StepPool>>,
    threads: usize,
    detector: Option<Detector>,
    /// The faults' values at the start and the end of the step the detector samples
    /// ([`closed_loop::SampledStep`]), sized with the faults.
    sample_faults: Vec<Vector2<f64>>,
    reactions: Option<Reactions>,
}

/// Below this many robots [`SwarmConfig::threads`] = 0 (automatic) steps on one thread: the
/// parallel phases cost a few microseconds of synchronisation per step, which a step of fewer
/// robots does not repay (measured with `benches/hot_loop.rs`).
pub const PARALLEL_MIN_ROBOTS: usize = 4096;

impl Swarm {
    /// Builds the swarm from `config`, the desired graph and the initial poses (x, y, θ).
    ///
    /// Validates every parameter; errors name the field.
    pub fn new(
        config: SwarmConfig,
        graph: DiGraph,
        initial_poses: &[Vector3<f64>],
    ) -> Result<Self, ConfigError> {
        let n = graph.robots();
        let m = graph.edge_count();
        check_initial_poses(n, initial_poses)?;
        let dynamics = Dynamics::new(config, graph)?;
        let x = dynamics.initial_state(initial_poses);
        let threads = match dynamics.cfg.threads {
            0 if n >= PARALLEL_MIN_ROBOTS => {
                std::thread::available_parallelism().map_or(1, |t| t.get())
            }
            0 => 1,
            t => t,
        };
        let pool = if threads > 1 {
            StepPool::shared(threads)
        } else {
            None
        };
        let threads = if pool.is_some() { threads } else { 1 };
        let mut ws = dynamics.workspace();
        ws.set_parallel(pool.is_some());
        let faults = dynamics.cfg.faults.len();
        let stages = dynamics.stages();
        let prev_pose = x[..3 * n].to_vec();
        if let Some(nc) = &dynamics.cfg.network {
            nc.validate(dynamics.cfg.dt_s)
                .map_err(|e| e.within("network"))?;
        }
        let mut detector = match dynamics.cfg.detector {
            Some(dc) => Some(Detector::new(dc, &dynamics, 0.0, &x)?),
            None => None,
        };
        let reactions = match (dynamics.cfg.reaction, &mut detector) {
            (Some(rc), Some(det)) => {
                rc.validate().map_err(|e| e.within("reaction"))?;
                det.keep_broadcasts();
                let window_s = det.window_steps() as f64 * dynamics.cfg.dt_s;
                Some(Reactions::new(rc, dynamics.cfg.sensing, n, m, window_s))
            }
            (Some(_), None) => {
                return Err(ConfigError::new(
                    "reaction",
                    "a detector (the reactions answer its alarms)",
                    "reactions without a detector",
                ));
            }
            (None, _) => None,
        };
        let mut swarm = Self {
            tmp: vec![0.0; x.len()],
            x,
            prev_pose,
            mask: vec![false; m],
            inside_true: vec![false; m],
            inside_next: vec![false; m],
            step_index: 0,
            monitor: Monitor::default(),
            cost_at_monitor: vec![0.0; n],
            ws,
            stages,
            headings_fresh: false,
            edges_fresh: false,
            pool,
            threads,
            detector,
            sample_faults: vec![Vector2::zeros(); faults],
            reactions,
            dynamics,
        };
        swarm.initial_masks();
        Ok(swarm)
    }

    /// The configuration.
    pub fn config(&self) -> &SwarmConfig {
        &self.dynamics.cfg
    }
    /// The desired graph.
    pub fn graph(&self) -> &DiGraph {
        &self.dynamics.graph
    }
    /// The closed-loop vector field and its integrators.
    pub fn dynamics(&self) -> &Dynamics {
        &self.dynamics
    }
    /// The flat state `[poses (3n) | gains | p̄ (2n) | δ̂ (2n)]` ([`crate::step`]).
    pub fn state(&self) -> &[f64] {
        &self.x
    }
    /// Threads a step runs on (1: sequential), from [`SwarmConfig::threads`].
    pub fn threads(&self) -> usize {
        self.threads
    }
    /// Current time t = k·dt.
    pub fn t_s(&self) -> f64 {
        self.step_index as f64 * self.dynamics.cfg.dt_s
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step_index
    }
    /// True pose (x, y, θ) of robot i.
    pub fn pose(&self, i: usize) -> Vector3<f64> {
        Vector3::new(self.x[3 * i], self.x[3 * i + 1], self.x[3 * i + 2])
    }
    /// Measured position p̂_i = p_i + δ^p_i(t).
    pub fn measured(&self, i: usize) -> Vector2<f64> {
        self.dynamics.layout.pos(&self.x, i) + self.dynamics.sensor_total(i, self.t_s())
    }
    /// Estimated position p̄_i (the measurement when there is no observer).
    pub fn estimate(&self, i: usize) -> Vector2<f64> {
        self.dynamics
            .layout
            .p_bar(&self.x, i)
            .unwrap_or_else(|| self.measured(i))
    }
    /// Estimated sensor fault δ̂_i (zero without observer).
    pub fn fault_estimate(&self, i: usize) -> Vector2<f64> {
        self.dynamics
            .layout
            .delta_hat(&self.x, i)
            .unwrap_or_else(Vector2::zeros)
    }
    /// Observer residual ẽ_i = p̂_i − p̄_i − δ̂_i (zero without observer).
    pub fn e_tilde(&self, i: usize) -> Vector2<f64> {
        if self.dynamics.layout.observer.is_some() {
            self.measured(i) - self.estimate(i) - self.fault_estimate(i)
        } else {
            Vector2::zeros()
        }
    }
    /// Gains k_e (all 1 without adaptation).
    pub fn gain(&self, e: usize) -> f64 {
        self.dynamics.layout.gains.map_or(1.0, |o| self.x[o + e])
    }
    /// Whether desired edge e acts in the current step (the law's own view).
    pub fn acting(&self) -> &[bool] {
        &self.mask
    }
    /// Whether desired edge e is inside its FOV by true positions.
    pub fn inside(&self) -> &[bool] {
        &self.inside_true
    }
    /// Per-robot model-fit costs F_i of the last evaluation (zeros without adaptation).
    pub fn cost_by_robot(&self) -> &[f64] {
        &self.cost_at_monitor
    }
    /// The Lyapunov monitor at the start of the last step (or of the next step, after
    /// [`Swarm::evaluate_monitor`]).
    ///
    /// With [`SwarmConfig::monitor`] off, [`Swarm::step`] does not update it: it keeps the
    /// values of the last [`Swarm::evaluate_monitor`] (all zero if there was none).
    pub fn monitor(&self) -> &Monitor {
        &self.monitor
    }

    /// The smallest side distance $\min_e \min_k \delta_k$ of any desired neighbour to the
    /// sides of its tail's FOV at the current state (true positions, m; +∞ without edges): the
    /// `min_side_distance_m` that [`Swarm::evaluate_monitor`] would report here, from the
    /// geometry alone (no evaluation of the vector field, nothing allocated).
    pub fn min_side_distance_m(&self) -> f64 {
        let d = &self.dynamics;
        let x = &self.x[..];
        monitor::edge_extremes(d, x, |i| d.unit_heading(d.layout.theta(x, i))).min_side_distance_m
    }

    /// The mask and the true-position FOV test at construction.
    fn initial_masks(&mut self) {
        let d = &self.dynamics;
        let fov = d.cfg.potentials.fov;
        let t = self.t_s();
        for (e, edge) in d.graph.edges().iter().enumerate() {
            self.mask[e] = if d.relative {
                let h = heading(d.layout.theta(&self.x, edge.tail));
                d.measurement(e, t, &self.x, h)
                    .is_some_and(|z| crate::body::contains(&fov, &z, d.cfg.edge_margin_m))
            } else if d.cfg.compat.lagged_mask_and_spring {
                let p = &self.prev_pose;
                fov.contains(
                    &Vector2::new(p[3 * edge.tail], p[3 * edge.tail + 1]),
                    p[3 * edge.tail + 2],
                    &Vector2::new(p[3 * edge.head], p[3 * edge.head + 1]),
                    d.cfg.edge_margin_m,
                )
            } else {
                fov.contains(
                    &d.law_pos(&self.x, t, edge.tail),
                    d.layout.theta(&self.x, edge.tail),
                    &d.law_pos(&self.x, t, edge.head),
                    d.cfg.edge_margin_m,
                )
            };
            self.inside_true[e] = fov.contains(
                &d.layout.pos(&self.x, edge.tail),
                d.layout.theta(&self.x, edge.tail),
                &d.layout.pos(&self.x, edge.head),
                d.cfg.edge_margin_m,
            );
        }
    }

    /// Evaluates the monitor at the current state without stepping (whatever
    /// [`SwarmConfig::monitor`] says).
    pub fn evaluate_monitor(&mut self) -> Result<&Monitor, StepError> {
        self.in_pool(Self::evaluate_monitor_here)?;
        Ok(&self.monitor)
    }

    fn evaluate_monitor_here(&mut self) -> Result<(), StepError> {
        let t = self.t_s();
        let d = &self.dynamics;
        let lagged = d.cfg.compat.lagged_mask_and_spring;
        if lagged {
            d.lagged_mask(&self.prev_pose, &mut self.mask);
        }
        let mask = if lagged {
            Mask::Frozen(&self.mask)
        } else {
            Mask::Update(&mut self.mask)
        };
        d.rhs_inner(
            t,
            &self.x,
            &self.prev_pose,
            mask,
            self.headings_fresh,
            true,
            self.stages.k1_mut(),
            &mut self.ws,
        )?;
        both_monitors(d, t, &self.x, self.stages.k1(), &self.ws, &mut self.monitor);
        self.cost_at_monitor
            .copy_from_slice(&self.ws.adaptive.cost_by_robot);
        self.headings_fresh = true;
        Ok(())
    }

    /// Runs `f` on this swarm on a worker of its pool (directly when it has none). A loop of
    /// steps belongs here: a step called from outside the pool hands itself to a worker and
    /// blocks until it is done, and the workers sleep between steps; inside, the other workers
    /// stay awake while steps come ([`StepPool`]). The result is the same bit for bit.
    pub fn in_pool<R: Send>(&mut self, f: impl FnOnce(&mut Self) -> R + Send) -> R {
        StepPool::install_on(self.pool(), || f(self))
    }

    /// The worker pool of the parallel step, if any (shared by every swarm with the same
    /// thread count), to run a loop of steps on it as [`Swarm::in_pool`] does.
    pub fn pool(&self) -> Option<Arc<StepPool>> {
        self.pool.clone()
    }

    /// Advances the state by one step dt. Allocates nothing on one thread (with a worker pool,
    /// rayon's job queue takes a block of memory about every 60 steps, and a step that starts
    /// the spinners of [`Swarm::in_pool`] one job each).
    ///
    /// On error the state is unchanged. Edge losses (true positions) are reported in the
    /// outcome; a lost edge stops acting as soon as the law's own FOV test fails. The result is
    /// the same bit for bit whatever the number of threads.
    #[inline(always)]
    pub fn step(&mut self) -> Result<StepOutcome, StepError> {
        let outcome = self.in_pool(Self::step_here)?;
        if self.reactions.is_some() {
            self.react(outcome.t_s);
        }
        Ok(outcome)
    }

    /// The reactions' update after the step that ended at `t_s` (out of line: the step without
    /// reactions stays as small as it was).
    #[inline(never)]
    fn react(&mut self, t_s: f64) {
        if let (Some(r), Some(det)) = (&mut self.reactions, &self.detector) {
            r.update(det, &mut self.dynamics, t_s);
        }
    }

    fn step_here(&mut self) -> Result<StepOutcome, StepError> {
        if self.dynamics.fused() {
            return self.step_fused();
        }
        self.edges_fresh = false;
        let t = self.t_s();
        let Self {
            dynamics,
            x,
            tmp,
            prev_pose,
            mask,
            inside_true,
            step_index,
            monitor,
            cost_at_monitor,
            ws,
            stages,
            headings_fresh,
            detector,
            sample_faults,
            ..
        } = self;
        let d = &*dynamics;
        let lagged = d.cfg.compat.lagged_mask_and_spring;
        if lagged {
            d.lagged_mask(prev_pose, mask);
        }
        let mask = if lagged {
            Mask::Frozen(&mask[..])
        } else {
            Mask::Update(&mut mask[..])
        };
        let monitor_on = d.cfg.monitor;
        let x_now: &[f64] = x;
        let mut after_first = |d: &Dynamics, k1: &[f64], w: &Workspace| {
            if monitor_on {
                both_monitors(d, t, x_now, k1, w, monitor);
                cost_at_monitor.copy_from_slice(&w.adaptive.cost_by_robot);
            }
        };
        let fresh = *headings_fresh;
        *headings_fresh = false;
        d.integrate_inner(
            t,
            x_now,
            prev_pose,
            mask,
            fresh,
            monitor_on,
            tmp,
            stages,
            ws,
            &mut after_first,
        )?;
        let mut outcome = StepOutcome::default();
        if let (Some(a), Some(o)) = (&d.cfg.adaptive, d.layout.gains) {
            for k in &mut tmp[o..o + d.graph.edge_count()] {
                let c = k.clamp(a.k_min, a.k_max);
                if c != *k {
                    outcome.gains_projected += 1;
                    *k = c;
                }
            }
        }
        // Commit: the lagged pose is the pose at the start of this step.
        if lagged {
            prev_pose.copy_from_slice(&x[..3 * d.layout.n]);
        }
        std::mem::swap(x, tmp);
        *step_index += 1;
        outcome.t_s = *step_index as f64 * d.cfg.dt_s;
        d.headings(x, ws);
        *headings_fresh = true;
        let (lost, first) = d.update_inside(x, ws, inside_true);
        outcome.edges_lost = lost;
        outcome.first_lost_edge = first;
        if let Some(det) = detector {
            sample_detector(det, d, ws, sample_faults, (t, outcome.t_s), x);
        }
        Ok(outcome)
    }

    /// [`Swarm::step_here`] by the fused step of [`Dynamics::fused`] configurations
    /// ([`crate::step`], "The fused step"): the same trajectory, masks, monitor and losses.
    fn step_fused(&mut self) -> Result<StepOutcome, StepError> {
        let t = self.t_s();
        // What a phased step's FOV test kept describes the state only until this step moves it.
        self.ws.state_extremes = None;
        self.ws.observer_extremes = None;
        let Self {
            dynamics,
            x,
            tmp,
            mask,
            inside_true,
            inside_next,
            step_index,
            monitor,
            ws,
            stages,
            headings_fresh,
            edges_fresh,
            detector,
            sample_faults,
            ..
        } = self;
        let d = &*dynamics;
        let monitor_on = d.cfg.monitor;
        let x_now: &[f64] = x;
        // The monitor's sums, folded into the pass (on any number of threads); without adaptive
        // gains the per-robot costs F_i stay 0, as `cost_at_monitor` is.
        let mut after_first = |f: &FoldedMonitor| {
            monitor.t_s = t;
            monitor.v = f.v;
            monitor.v_dot = f.v_dot;
            monitor.p_ext = f.p_ext;
            monitor.dissipation = f.dissipation;
            monitor.min_side_distance_m = f.extremes.min_side_distance_m;
            monitor.max_formation_error_m = f.extremes.max_formation_error_m;
            monitor.max_e_tilde_m = 0.0;
            monitor.max_estimate_error_m = 0.0;
        };
        let fresh = *headings_fresh;
        let cached = *edges_fresh;
        *headings_fresh = false;
        *edges_fresh = false;
        let inp = FusedStepIn {
            t_s: t,
            x: x_now,
            headings_fresh: fresh,
            edges_fresh: cached,
            inside_now: inside_true,
            monitor: monitor_on,
        };
        let out = FusedStepOut {
            mask,
            inside_next,
            x_next: tmp,
        };
        let (lost, first) = d.fused_step(inp, out, stages, ws, &mut after_first)?;
        std::mem::swap(x, tmp);
        *step_index += 1;
        let mut outcome = StepOutcome {
            t_s: *step_index as f64 * d.cfg.dt_s,
            ..StepOutcome::default()
        };
        *headings_fresh = true;
        *edges_fresh = true;
        std::mem::swap(inside_true, inside_next);
        outcome.edges_lost = lost;
        outcome.first_lost_edge = first;
        if let Some(det) = detector {
            sample_detector(det, d, ws, sample_faults, (t, outcome.t_s), x);
        }
        Ok(outcome)
    }

    /// The detector, if the configuration has one.
    pub fn detector(&self) -> Option<&Detector> {
        self.detector.as_ref()
    }

    /// The reactions to the detector's alarms, if the configuration has them.
    pub fn reactions(&self) -> Option<&Reactions> {
        self.reactions.as_ref()
    }

    /// Replaces the camera faults from the next step on (validated as in [`Swarm::new`]); on
    /// error the swarm is unchanged.
    pub fn set_camera_faults(&mut self, faults: Vec<CameraFault>) -> Result<(), ConfigError> {
        self.edges_fresh = false;
        self.dynamics.set_camera_faults(faults)?;
        self.ws
            .fit_cameras(self.dynamics.config().camera_faults.len());
        Ok(())
    }

    /// The adaptive law's per-edge and per-robot values at the last evaluation (α, c, w, β, ...).
    pub fn adaptive_state(&self) -> &AdaptiveWorkspace {
        &self.ws.adaptive
    }

    /// Replaces the exogenous motion of leader `leader_robot` (0-based) from the next step on,
    /// e.g. to drive it interactively. Refuses a robot that is not a leader and an invalid
    /// motion; the swarm is unchanged then.
    pub fn set_leader_motion(
        &mut self,
        leader_robot: usize,
        motion: LeaderMotion,
    ) -> Result<(), ConfigError> {
        self.edges_fresh = false;
        self.dynamics.set_leader_motion(leader_robot, motion)
    }

    /// Replaces every fault from the next step on (e.g. an attack chosen online). Each fault is
    /// validated as in [`Swarm::new`]; on error the swarm is unchanged.
    pub fn set_faults(&mut self, faults: Vec<Fault>) -> Result<(), ConfigError> {
        self.edges_fresh = false;
        self.dynamics.set_faults(faults)?;
        let count = self.dynamics.config().faults.len();
        self.ws.fit_faults(count);
        self.sample_faults.resize(count, Vector2::zeros());
        Ok(())
    }
}

/// The detector's sample after the step from `times.0` to `times.1` into the state `x`, with
/// the faults' values at both times and the camera offsets at the end evaluated once
/// ([`closed_loop::SampledStep`]; those at the end stay in the workspace for the next step) and
/// the workspace's headings of `x`: the same numbers as sampling [`Dynamics`] itself.
fn sample_detector(
    det: &mut Detector,
    d: &Dynamics,
    ws: &mut Workspace,
    before: &mut Vec<Vector2<f64>>,
    times: (f64, f64),
    x: &[f64],
) {
    d.fault_values_around(times, ws, before);
    // The camera offsets at the step's end, which the next step's law reads too.
    d.camera_offsets(times.1, ws);
    let view = closed_loop::SampledStep::new(d, (times.0.to_bits(), before), ws);
    det.sample(&view, times.0, times.1, x);
}

/// Checks `initial_poses` against a graph of `n` robots: one pose per robot, every entry
/// finite (errors name `robots` or `robots[i].pose`).
pub(crate) fn check_initial_poses(
    n: usize,
    initial_poses: &[Vector3<f64>],
) -> Result<(), ConfigError> {
    if initial_poses.len() != n {
        return Err(ConfigError::new(
            "robots",
            format!("{n} initial poses (one per robot of the graph)"),
            initial_poses.len(),
        ));
    }
    for (i, p) in initial_poses.iter().enumerate() {
        if !p.iter().all(|v| v.is_finite()) {
            return Err(ConfigError::new(
                format!("robots[{i}].pose"),
                "finite x, y, θ",
                format!("{:?}", p.as_slice()),
            ));
        }
    }
    Ok(())
}
