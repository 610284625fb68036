//! The formation task of `fov.pettingzoo`: one agent per robot, each observing only what it
//! has in the paper's model and acting with its own velocity command, over a [`Runner`];
//! written once and called by the single environment and by every environment of the batched
//! one, so that both give the same episodes bit for bit.
//!
//! The scenario must give every robot a leader motion (`fov.pettingzoo` adds a zero
//! `velocity` motion for each follower): an agent's command is robot i's exogenous input
//! $u^{ext}_i$, added to the paper's law (`eq:u_i`) exactly as a leader's input is, so the
//! observer and the detector know it as a commanded input, not as a fault. The scenario's own
//! leader motions are replaced by their agents' commands.

use crate::env::{Batch, Task, advance_until, fold_inside};
use crate::run::Runner;
use fov_core::detector::{AlarmKind, ClosedLoop};
use fov_core::error::ConfigError;
use fov_core::swarm::LeaderMotion;

/// Numbers per neighbour slot of an observation: seen, $z_x$, $z_y$, $k_{ij}$.
pub const SLOT_LEN: usize = 4;
/// The detector flags that end an observation: sensor, actuator, camera.
pub const FLAGS: usize = 3;

/// The formation task: every robot keeps its desired neighbours in view and near the centre
/// of its quality map, the swarm keeps its formation.
///
/// **Agent** i (robot i + 1) **acts** with $a_i \in [-1, 1]^3$ (clipped there): a body-frame
/// velocity command (forward, left, yaw rate) of $(a_0 s_v, a_1 s_v, a_2 s_\omega)$, with
/// $s_v$ = [`Self::max_speed_mps`] and $s_\omega$ = [`Self::max_yaw_rate_rps`], turned into
/// the world frame by its heading at the start of the environment step and held there for
/// [`Self::substeps`] integration steps, added to the law as $u^{ext}_i$.
///
/// **Observes** ([`Self::obs_len`] f32): for each of its out-neighbours j in ascending order,
/// one slot of [`SLOT_LEN`] numbers: 1 when its camera measures j (inside the FOV, no dropout),
/// the body-frame measurement $z_{ij}$ (m, x forward, y left; camera faults included; 0 when
/// not measured), and its gain $k_{ij}$; slots past its out-degree up to the largest one are 0
/// (the mask is the first number). Then [`FLAGS`] numbers: 1 when the detector has raised an
/// alarm of kind sensor, actuator or camera on robot i during the episode.
///
/// **Reward** of agent i: $1 - (1 - w)\min(\bar e_i / L_d, 1) - w \min(\bar e / L_d, 1) -
/// c\,\ell_i$ with $\bar e_i$ the mean formation error $\lVert p_a + L_d h_a - p_b \rVert$ (m,
/// true positions) of the desired edges (a, b) that touch i (0 for a robot on none), $\bar e$
/// that mean over every desired edge, $L_d$ the quality map's look-ahead, $\ell_i$ the edges
/// touching i that left their FOV during the step, $w$ = [`Self::formation_weight`] in [0, 1],
/// $c$ = [`Self::edge_penalty`]. So a step that keeps every edge earns between 0 and 1 (1 with
/// every neighbour at the centre of its quality map): an episode's return grows with its length,
/// and ending it by losing an edge never pays.
///
/// **Terminated** (every agent at once): a desired edge left its FOV or is outside it, or the
/// run stopped (a diverged state). **Truncated**: not terminated and
/// $k \ge$ [`Self::max_cycles`].
#[derive(Debug, Clone, PartialEq)]
pub struct FormationTask {
    /// Integration steps per environment step (≥ 1).
    pub substeps: u64,
    /// Environment steps after which an episode is truncated (≥ 1).
    pub max_cycles: u64,
    /// Speed of a unit action, m/s (> 0).
    pub max_speed_mps: f64,
    /// Yaw rate of a unit action, rad/s (> 0).
    pub max_yaw_rate_rps: f64,
    /// Reward lost per own edge that leaves its FOV (finite).
    pub edge_penalty: f64,
    /// Weight of the swarm's mean formation error in each agent's reward, against its own
    /// edges' (in [0, 1]).
    pub formation_weight: f64,
}

/// What an environment step (or a reset) reports for the whole swarm; the per-agent numbers go
/// into the caller's slices.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FormationRecord {
    /// The episode ended (an edge lost or out of view, a stop).
    pub terminated: bool,
    /// The episode reached [`FormationTask::max_cycles`] without ending.
    pub truncated: bool,
    /// Simulated time (s).
    pub t_s: f64,
    /// Desired edges inside their FOV (true positions).
    pub edges_inside: u32,
    /// Desired edges that left their FOV during the step.
    pub edges_lost: u32,
    /// The mean formation error over every desired edge (m).
    pub formation_error_m: f64,
}

/// The state of one episode that is not the run's.
#[derive(Debug, Clone, PartialEq)]
pub struct FormationEpisode {
    k: u64,
    inside: Vec<bool>,
    /// Alarms of the detector read so far.
    alarms_read: usize,
    /// Per robot: an alarm of kind sensor, actuator, camera raised during the episode.
    flags: Vec<[bool; FLAGS]>,
    /// Per robot: the edges touching it lost during the last step.
    lost: Vec<u32>,
    /// Per robot: the reward of the last step (0 at a start).
    reward: Vec<f64>,
    /// Per robot: the mean formation error of the edges touching it (m).
    robot_error_m: Vec<f64>,
    /// Per edge: its formation error (scratch).
    error_m: Vec<f64>,
    started: bool,
}

impl FormationEpisode {
    /// An episode not started yet, for `robots` robots and `edges` desired edges.
    pub fn new(robots: usize, edges: usize) -> Self {
        Self {
            k: 0,
            inside: vec![false; edges],
            alarms_read: 0,
            flags: vec![[false; FLAGS]; robots],
            lost: vec![0; robots],
            reward: vec![0.0; robots],
            robot_error_m: vec![0.0; robots],
            error_m: vec![0.0; edges],
            started: false,
        }
    }

    /// Each agent's reward of the last step (0 after a start), robot 1 first.
    pub fn rewards(&self) -> &[f64] {
        &self.reward
    }

    /// Each agent's mean formation error of the edges touching its robot (m), robot 1 first.
    pub fn formation_errors_m(&self) -> &[f64] {
        &self.robot_error_m
    }

    /// Each agent's edges that left their FOV during the last step, robot 1 first.
    pub fn edges_lost(&self) -> &[u32] {
        &self.lost
    }

    /// Whether [`FormationTask::start`] was called since the episode was made or abandoned.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Marks the episode as not started (a step was cut short).
    pub fn abandon(&mut self) {
        self.started = false;
    }
}

impl FormationTask {
    /// The neighbour slots of an observation: the largest out-degree (at least 1).
    pub fn slots(runner: &Runner) -> usize {
        let g = &runner.built().graph;
        (0..g.robots())
            .map(|v| g.out_edges(v).len())
            .max()
            .unwrap_or(0)
            .max(1)
    }

    /// The length of one agent's observation: [`SLOT_LEN`] per slot plus [`FLAGS`].
    pub fn obs_len(runner: &Runner) -> usize {
        SLOT_LEN * Self::slots(runner) + FLAGS
    }

    /// Checks the task against the run's scenario (every robot has a leader motion, so that
    /// its agent's command is an input of the law) and its own ranges; errors name the field.
    pub fn check(&self, runner: &Runner) -> Result<(), ConfigError> {
        let built = runner.built();
        let n = built.graph.robots();
        let mut driven = vec![false; n];
        for l in &built.config.leaders {
            if let Some(d) = driven.get_mut(l.robot) {
                *d = true;
            }
        }
        if let Some(i) = driven.iter().position(|d| !d) {
            return Err(ConfigError::new(
                "leaders",
                "a leader motion for every robot (fov.pettingzoo adds them)",
                format!("none for robot {}", i + 1),
            ));
        }
        for (field, v) in [
            ("max_speed", self.max_speed_mps),
            ("max_yaw_rate", self.max_yaw_rate_rps),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::new(field, "a finite number > 0", v));
            }
        }
        if !self.edge_penalty.is_finite() {
            return Err(ConfigError::new(
                "edge_penalty",
                "a finite number",
                self.edge_penalty,
            ));
        }
        if !(0.0..=1.0).contains(&self.formation_weight) {
            return Err(ConfigError::new(
                "formation_weight",
                "a number in [0, 1]",
                self.formation_weight,
            ));
        }
        for (field, v) in [("substeps", self.substeps), ("max_cycles", self.max_cycles)] {
            if v == 0 {
                return Err(ConfigError::new(field, "an integer >= 1", v));
            }
        }
        Ok(())
    }

    /// Starts `episode` on `runner`, which the caller has put at t = 0; writes the first
    /// observations into `obs` (every agent's, robot 1 first; rewards 0).
    pub fn start(
        &self,
        episode: &mut FormationEpisode,
        runner: &Runner,
        obs: &mut [f32],
    ) -> FormationRecord {
        let swarm = runner.swarm();
        episode.k = 0;
        episode.inside.copy_from_slice(swarm.inside());
        episode.alarms_read = 0;
        episode.flags.iter_mut().for_each(|f| *f = [false; FLAGS]);
        episode.lost.iter_mut().for_each(|l| *l = 0);
        episode.started = true;
        let record = self.score(episode, runner);
        episode.reward.iter_mut().for_each(|r| *r = 0.0);
        self.observe(episode, runner, obs);
        record
    }

    /// One environment step: `actions` (3 per robot, finite; clipped to [−1, 1]) applied,
    /// [`Self::substeps`] integration steps (fewer at the run's horizon or after a stop), the
    /// observations written into `obs` and the agents' rewards, errors and lost edges into the
    /// episode. `stop` is looked at before every [`crate::run::INTERRUPT_POLL_STEPS`] integration
    /// steps: when it says so the step ends there, the episode is abandoned and the result is
    /// `None`.
    pub fn step_until(
        &self,
        episode: &mut FormationEpisode,
        runner: &mut Runner,
        actions: &[f64],
        obs: &mut [f32],
        stop: &(dyn Fn() -> bool + Sync),
    ) -> Result<Option<FormationRecord>, ConfigError> {
        self.apply(runner, actions)?;
        if !advance_until(runner, self.substeps, stop) {
            episode.abandon();
            return Ok(None);
        }
        Ok(Some(self.after_step(episode, runner, obs)))
    }

    /// Sets every robot's input from its row of `actions`, turned into the world frame by its
    /// heading now.
    pub fn apply(&self, runner: &mut Runner, actions: &[f64]) -> Result<(), ConfigError> {
        let n = runner.built().graph.robots();
        for i in 0..n {
            let a = &actions[3 * i..3 * i + 3];
            let [fwd, left, yaw] = [a[0], a[1], a[2]].map(|v| v.clamp(-1.0, 1.0));
            let theta = runner.swarm().pose(i).z;
            let (s, c) = theta.sin_cos();
            let (f, l) = (fwd * self.max_speed_mps, left * self.max_speed_mps);
            let motion = LeaderMotion::Velocity {
                vx_mps: c * f - s * l,
                vy_mps: s * f + c * l,
                yaw_rate_rps: yaw * self.max_yaw_rate_rps,
            };
            runner.swarm_mut().set_leader_motion(i, motion)?;
        }
        Ok(())
    }

    /// The second half of a step, once `runner` has advanced.
    pub fn after_step(
        &self,
        episode: &mut FormationEpisode,
        runner: &Runner,
        obs: &mut [f32],
    ) -> FormationRecord {
        episode.k += 1;
        let swarm = runner.swarm();
        let g = swarm.graph();
        episode.lost.iter_mut().for_each(|l| *l = 0);
        let per_robot = &mut episode.lost;
        let (lost, all_inside) = fold_inside(&mut episode.inside, swarm.inside(), |e| {
            let edge = g.edges()[e];
            per_robot[edge.tail] += 1;
            per_robot[edge.head] += 1;
        });
        if let Some(det) = swarm.detector() {
            let alarms = det.alarms();
            for a in &alarms[episode.alarms_read.min(alarms.len())..] {
                let k = match a.kind {
                    AlarmKind::Sensor => 0,
                    AlarmKind::Actuator => 1,
                    AlarmKind::Camera => 2,
                };
                if let Some(f) = episode.flags.get_mut(a.robot) {
                    f[k] = true;
                }
            }
            episode.alarms_read = alarms.len();
        }
        let mut record = self.score(episode, runner);
        record.terminated = lost > 0 || !all_inside || runner.stopped().is_some();
        record.truncated = !record.terminated && episode.k >= self.max_cycles;
        record.edges_lost = lost;
        self.observe(episode, runner, obs);
        record
    }

    /// The agents' rewards and errors (their lost edges from `episode.lost`) into the episode,
    /// and the swarm's record.
    fn score(&self, episode: &mut FormationEpisode, runner: &Runner) -> FormationRecord {
        let swarm = runner.swarm();
        let g = swarm.graph();
        let ld = swarm.config().potentials.lookahead_m;
        let mut total = 0.0;
        for (err, edge) in episode.error_m.iter_mut().zip(g.edges()) {
            let (pi, pj) = (swarm.pose(edge.tail), swarm.pose(edge.head));
            let (s, c) = pi.z.sin_cos();
            let (dx, dy) = (pi.x + ld * c - pj.x, pi.y + ld * s - pj.y);
            *err = (dx * dx + dy * dy).sqrt();
            total += *err;
        }
        let m = g.edge_count();
        let team = if m == 0 { 0.0 } else { total / m as f64 };
        for i in 0..g.robots() {
            let mut sum = 0.0;
            let mut count = 0usize;
            for e in g.out_edges(i) {
                sum += episode.error_m[e];
                count += 1;
            }
            for &e in g.in_edges(i) {
                sum += episode.error_m[e];
                count += 1;
            }
            let own = if count == 0 { 0.0 } else { sum / count as f64 };
            episode.robot_error_m[i] = own;
            let w = self.formation_weight;
            episode.reward[i] = 1.0
                - (1.0 - w) * (own / ld).min(1.0)
                - w * (team / ld).min(1.0)
                - self.edge_penalty * f64::from(episode.lost[i]);
        }
        let inside = swarm.inside().iter().filter(|&&b| b).count();
        FormationRecord {
            terminated: false,
            truncated: false,
            t_s: swarm.t_s(),
            edges_inside: u32::try_from(inside).unwrap_or(u32::MAX),
            edges_lost: 0,
            formation_error_m: team,
        }
    }

    /// Every agent's observation (module docs).
    fn observe(&self, episode: &FormationEpisode, runner: &Runner, obs: &mut [f32]) {
        let swarm = runner.swarm();
        let g = swarm.graph();
        let dynamics = swarm.dynamics();
        let (t_s, x) = (swarm.t_s(), swarm.state());
        let len = Self::obs_len(runner);
        for (i, row) in obs.chunks_exact_mut(len).enumerate() {
            row.iter_mut().for_each(|v| *v = 0.0);
            let h = dynamics.heading(i, x);
            for (slot, e) in g.out_edges(i).enumerate() {
                let cell = &mut row[SLOT_LEN * slot..SLOT_LEN * (slot + 1)];
                if let Some(z) = dynamics.measurement(e, t_s, x, h) {
                    cell[0] = 1.0;
                    cell[1] = z.x as f32;
                    cell[2] = z.y as f32;
                }
                cell[3] = swarm.gain(e) as f32;
            }
            let flags = &mut row[len - FLAGS..];
            for (v, &f) in flags.iter_mut().zip(&episode.flags[i]) {
                *v = if f { 1.0 } else { 0.0 };
            }
        }
    }
}

impl Task for FormationTask {
    type Episode = FormationEpisode;
    /// Three numbers per robot, robot 1 first.
    type Action = [f64];
    /// Nothing: every episode starts from the scenario's initial poses.
    type Start = ();
    type Record = FormationRecord;

    fn episode(&self, runner: &Runner) -> FormationEpisode {
        let g = &runner.built().graph;
        FormationEpisode::new(g.robots(), g.edge_count())
    }
    fn check(&self, runner: &Runner) -> Result<(), ConfigError> {
        FormationTask::check(self, runner)
    }
    fn start(
        &self,
        episode: &mut FormationEpisode,
        runner: &Runner,
        _start: (),
        obs: &mut [f32],
    ) -> FormationRecord {
        FormationTask::start(self, episode, runner, obs)
    }
    fn step_until(
        &self,
        episode: &mut FormationEpisode,
        runner: &mut Runner,
        actions: &[f64],
        obs: &mut [f32],
        stop: &(dyn Fn() -> bool + Sync),
    ) -> Result<Option<FormationRecord>, ConfigError> {
        FormationTask::step_until(self, episode, runner, actions, obs, stop)
    }
    fn ends(r: &FormationRecord) -> bool {
        r.terminated || r.truncated
    }
    fn substeps(&self) -> u64 {
        self.substeps
    }
}

/// Swarms of the formation task stepped together, with next-step autoreset; the agents'
/// rewards, errors and lost edges of environment k are in `batch.envs()[k].episode()`.
pub type FormationBatch = Batch<FormationTask>;
