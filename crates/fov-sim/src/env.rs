//! The per-environment logic of the learning environments over a [`Runner`]: the leader task of
//! `fov.gym` (`fov/Leader-v0`, [`LeaderTask`]) and its attack task (`fov/Attack-v0`,
//! [`AttackTask`]), each written once and called by the single environment and by every
//! environment of the batched vector environment ([`Batch`]), so that both give the same
//! episodes bit for bit.
//!
//! An environment step holds the action for [`LeaderTask::substeps`] integration steps of the
//! scenario's `dt_s`, then reads the observation, the reward and the episode's end from the
//! state. Nothing here allocates once the [`LeaderEpisode`] is made; a reset clones the run at
//! t = 0 (the caller's, see [`LeaderTask::start`]).

use crate::run::{INTERRUPT_POLL_STEPS, Runner};
use fov_core::error::ConfigError;
use fov_core::swarm::{LeaderMotion, Swarm};

mod attack;

pub use attack::{AttackEpisode, AttackRecord, AttackTask};

/// The environments of the attack task.
pub type AttackBatch = Batch<AttackTask>;

/// Every robot's true $x, y$ (m) and $\operatorname{atan2}(\sin\theta, \cos\theta)$ (rad, in
/// (−π, π]) as f32, robot 1 first, into `out` (3n long).
fn observe_poses(swarm: &Swarm, out: &mut [f32]) {
    for (i, o) in out.chunks_exact_mut(3).enumerate() {
        let p = swarm.pose(i);
        o[0] = p.x as f32;
        o[1] = p.y as f32;
        o[2] = p.z.sin().atan2(p.z.cos()) as f32;
    }
}

/// Takes `substeps` steps of `runner` (fewer at its horizon or after a stop), looking at `stop`
/// before every [`INTERRUPT_POLL_STEPS`]; false when `stop` cut them short.
pub(crate) fn advance_until(
    runner: &mut Runner,
    substeps: u64,
    stop: &(dyn Fn() -> bool + Sync),
) -> bool {
    let mut left = substeps;
    while left > 0 {
        if stop() {
            return false;
        }
        let want = left.min(INTERRUPT_POLL_STEPS);
        // No sink: nothing can fail.
        let taken = runner.advance(want, &mut []).unwrap_or(0);
        left -= want;
        if taken < want {
            break;
        }
    }
    true
}

/// The FOV test of the desired edges after a step against the one before it: `inside` (the
/// test before, overwritten with `now`), `on_lost(e)` for each edge e that left its FOV;
/// returns how many left and whether every edge is inside now.
pub(crate) fn fold_inside(
    inside: &mut [bool],
    now: &[bool],
    mut on_lost: impl FnMut(usize),
) -> (u32, bool) {
    let mut lost = 0u32;
    let mut all_inside = true;
    for (e, (before, &now)) in inside.iter_mut().zip(now).enumerate() {
        if *before && !now {
            lost += 1;
            on_lost(e);
        }
        all_inside &= now;
        *before = now;
    }
    (lost, all_inside)
}

/// The leader task: drive the leader to a goal while every desired edge stays in view.
///
/// **Action** `a` (3) in [−1, 1] (clipped there): the leader's world-frame velocity
/// $(v_x, v_y, \omega) = (a_0 s_v, a_1 s_v, a_2 s_\omega)$ with $s_v$ = [`Self::max_speed_mps`],
/// $s_\omega$ = [`Self::max_yaw_rate_rps`].
///
/// **Observation** ($3n + 2 + |E|$, f32): every robot's true $x, y$ (m) and
/// $\operatorname{atan2}(\sin\theta, \cos\theta)$ (rad, in (−π, π]), robot 1 first; the goal
/// minus the leader's position (m); 1 for each desired edge inside its FOV (true positions), 0
/// otherwise.
///
/// **Reward**: $d_{k-1} - d_k - c_e \cdot \text{lost}_k + \mathbb{1}(d_k < r)\, b$, with $d_k$ the
/// leader's distance to the goal (m) after step k, lost the desired edges that left their FOV
/// during the step, $c_e$ = [`Self::edge_penalty`], $r$ = [`Self::goal_radius_m`], $b$ =
/// [`Self::goal_bonus`].
///
/// **Terminated**: $d_k < r$, or an edge was lost, or some desired edge is outside its FOV, or
/// the run stopped (a diverged state). **Truncated**: not terminated and
/// $k \ge$ [`Self::max_episode_steps`].
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderTask {
    /// The leader driven, 0-based.
    pub leader: usize,
    /// Integration steps per environment step (≥ 1).
    pub substeps: u64,
    /// Environment steps after which an episode is truncated (≥ 1).
    pub max_episode_steps: u64,
    /// Speed of a unit action, m/s (> 0).
    pub max_speed_mps: f64,
    /// Yaw rate of a unit action, rad/s (> 0).
    pub max_yaw_rate_rps: f64,
    /// Distance to the goal that ends the episode with success, m (> 0).
    pub goal_radius_m: f64,
    /// Reward lost per desired edge that leaves its FOV (finite).
    pub edge_penalty: f64,
    /// Reward added when the goal is reached (finite).
    pub goal_bonus: f64,
}

/// What an environment step (or a reset) reports besides the observation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LeaderRecord {
    /// The step's reward (0 at a reset).
    pub reward: f64,
    /// The episode ended (goal, an edge lost, a stop).
    pub terminated: bool,
    /// The episode reached [`LeaderTask::max_episode_steps`] without ending.
    pub truncated: bool,
    /// Simulated time (s).
    pub t_s: f64,
    /// The leader's distance to the goal (m).
    pub distance_m: f64,
    /// Desired edges inside their FOV (true positions).
    pub edges_inside: u32,
    /// Desired edges that left their FOV during the step.
    pub edges_lost: u32,
    /// The smallest side distance of any desired neighbour to its FOV's sides (m).
    pub min_side_distance_m: f64,
    /// The leader is within [`LeaderTask::goal_radius_m`] of the goal.
    pub success: bool,
}

/// The state of one episode that is not the run's: the goal, the distance to it, the steps
/// taken and the FOV test of the last observation.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderEpisode {
    goal: [f64; 2],
    distance_m: f64,
    k: u64,
    inside: Vec<bool>,
    started: bool,
}

impl LeaderEpisode {
    /// An episode not started yet, for a scenario of `edges` desired edges.
    pub fn new(edges: usize) -> Self {
        Self {
            goal: [0.0; 2],
            distance_m: 0.0,
            k: 0,
            inside: vec![false; edges],
            started: false,
        }
    }

    /// Whether [`LeaderTask::start`] was called since the episode was made or abandoned.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Marks the episode as not started (a step was cut short: the run is no longer at a step
    /// boundary of the episode).
    pub fn abandon(&mut self) {
        self.started = false;
    }

    /// The goal (m).
    pub fn goal(&self) -> [f64; 2] {
        self.goal
    }
}

impl LeaderTask {
    /// The observation's length for `robots` robots and `edges` desired edges: 3n + 2 + |E|.
    pub fn obs_len(robots: usize, edges: usize) -> usize {
        3 * robots + 2 + edges
    }

    /// Checks the task against the run's scenario (the leader is one of its leaders) and its own
    /// ranges; errors name the field.
    pub fn check(&self, runner: &Runner) -> Result<(), ConfigError> {
        let leaders = &runner.built().config.leaders;
        if !leaders.iter().any(|l| l.robot == self.leader) {
            return Err(ConfigError::new(
                "leader",
                "one of the scenario's leaders",
                self.leader + 1,
            ));
        }
        let positive = [
            ("max_speed", self.max_speed_mps),
            ("max_yaw_rate", self.max_yaw_rate_rps),
            ("goal_radius", self.goal_radius_m),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::new(field, "a finite number > 0", v));
            }
        }
        for (field, v) in [
            ("edge_penalty", self.edge_penalty),
            ("goal_bonus", self.goal_bonus),
        ] {
            if !v.is_finite() {
                return Err(ConfigError::new(field, "a finite number", v));
            }
        }
        for (field, v) in [
            ("substeps", self.substeps),
            ("max_episode_steps", self.max_episode_steps),
        ] {
            if v == 0 {
                return Err(ConfigError::new(field, "an integer >= 1", v));
            }
        }
        Ok(())
    }

    /// The leader's true pose (x, y, θ) in `runner`'s current state.
    pub fn leader_pose(&self, runner: &Runner) -> [f64; 3] {
        let p = runner.swarm().pose(self.leader);
        [p.x, p.y, p.z]
    }

    /// Starts `episode` toward `goal` (m) on `runner`, which the caller has put at t = 0;
    /// writes the first observation into `obs` ([`Self::obs_len`] long).
    pub fn start(
        &self,
        episode: &mut LeaderEpisode,
        runner: &Runner,
        goal: [f64; 2],
        obs: &mut [f32],
    ) -> LeaderRecord {
        let swarm = runner.swarm();
        episode.goal = goal;
        episode.k = 0;
        episode.inside.copy_from_slice(swarm.inside());
        episode.distance_m = self.distance_m(episode, runner);
        episode.started = true;
        self.observe(episode, runner, obs);
        self.record(episode, runner, 0)
    }

    /// One environment step of `episode` on `runner`: `action` (finite; clipped to [−1, 1])
    /// applied to the leader, [`Self::substeps`] integration steps (fewer at the run's horizon
    /// or after a stop), the observation written into `obs`. The caller has checked that the
    /// episode is started and the action finite (an infinite action is refused by the leader's
    /// motion and the run does not move then).
    pub fn step(
        &self,
        episode: &mut LeaderEpisode,
        runner: &mut Runner,
        action: [f64; 3],
        obs: &mut [f32],
    ) -> Result<LeaderRecord, ConfigError> {
        let never = || false;
        let r = self.step_until(episode, runner, action, obs, &never)?;
        Ok(r.expect("a step that is never stopped ends"))
    }

    /// [`Self::step`] that looks at `stop` before every [`INTERRUPT_POLL_STEPS`] integration
    /// steps: when it says so the step ends there, the episode is abandoned (a reset is
    /// needed) and the result is `None`. The same numbers as [`Self::step`] otherwise.
    pub fn step_until(
        &self,
        episode: &mut LeaderEpisode,
        runner: &mut Runner,
        action: [f64; 3],
        obs: &mut [f32],
        stop: &(dyn Fn() -> bool + Sync),
    ) -> Result<Option<LeaderRecord>, ConfigError> {
        self.apply(runner, action)?;
        if !advance_until(runner, self.substeps, stop) {
            episode.abandon();
            return Ok(None);
        }
        Ok(Some(self.after_step(episode, runner, obs)))
    }

    /// Sets the leader's motion from `action` (the first half of [`Self::step`]).
    pub fn apply(&self, runner: &mut Runner, action: [f64; 3]) -> Result<(), ConfigError> {
        let [a0, a1, a2] = action.map(|a| a.clamp(-1.0, 1.0));
        let motion = LeaderMotion::Velocity {
            vx_mps: a0 * self.max_speed_mps,
            vy_mps: a1 * self.max_speed_mps,
            yaw_rate_rps: a2 * self.max_yaw_rate_rps,
        };
        runner.swarm_mut().set_leader_motion(self.leader, motion)
    }

    /// The second half of [`Self::step`], once `runner` has advanced.
    pub fn after_step(
        &self,
        episode: &mut LeaderEpisode,
        runner: &Runner,
        obs: &mut [f32],
    ) -> LeaderRecord {
        episode.k += 1;
        let (lost, all_inside) = fold_inside(&mut episode.inside, runner.swarm().inside(), |_| {});
        let d = self.distance_m(episode, runner);
        let mut reward = (episode.distance_m - d) - self.edge_penalty * f64::from(lost);
        episode.distance_m = d;
        let success = d < self.goal_radius_m;
        if success {
            reward += self.goal_bonus;
        }
        let terminated = success || lost > 0 || !all_inside || runner.stopped().is_some();
        let truncated = !terminated && episode.k >= self.max_episode_steps;
        self.observe(episode, runner, obs);
        LeaderRecord {
            reward,
            terminated,
            truncated,
            ..self.record(episode, runner, lost)
        }
    }

    /// $\lVert g - p_\ell \rVert$ (m).
    fn distance_m(&self, episode: &LeaderEpisode, runner: &Runner) -> f64 {
        let [x, y, _] = self.leader_pose(runner);
        let (dx, dy) = (episode.goal[0] - x, episode.goal[1] - y);
        (dx * dx + dy * dy).sqrt()
    }

    fn observe(&self, episode: &LeaderEpisode, runner: &Runner, obs: &mut [f32]) {
        let swarm = runner.swarm();
        let n = swarm.graph().robots();
        let (poses, rest) = obs.split_at_mut(3 * n);
        observe_poses(swarm, poses);
        let [x, y, _] = self.leader_pose(runner);
        rest[0] = (episode.goal[0] - x) as f32;
        rest[1] = (episode.goal[1] - y) as f32;
        for (out, &inside) in rest[2..].iter_mut().zip(swarm.inside()) {
            *out = if inside { 1.0 } else { 0.0 };
        }
    }

    fn record(&self, episode: &LeaderEpisode, runner: &Runner, lost: u32) -> LeaderRecord {
        let swarm = runner.swarm();
        let inside = swarm.inside().iter().filter(|&&b| b).count();
        LeaderRecord {
            reward: 0.0,
            terminated: false,
            truncated: false,
            t_s: swarm.t_s(),
            distance_m: episode.distance_m,
            edges_inside: u32::try_from(inside).unwrap_or(u32::MAX),
            edges_lost: lost,
            min_side_distance_m: swarm.min_side_distance_m(),
            success: episode.distance_m < self.goal_radius_m,
        }
    }
}

/// What a [`Batch`] needs of a task: its episode, how an episode starts, one step, and whether a
/// record ends the episode.
pub trait Task: Sync + Clone + std::fmt::Debug {
    /// The state of one episode that is not the run's.
    type Episode: Clone + Send + std::fmt::Debug;
    /// An environment step's action (a fixed-size array, or a slice of one row per agent).
    type Action: ?Sized + Sync;
    /// What an episode starts from besides the run at t = 0 (drawn by the caller).
    type Start: Copy + Send + Sync;
    /// What a step or a start reports besides the observation.
    type Record: Copy + Send + Default;

    /// An episode not started yet, for `runner`'s scenario.
    fn episode(&self, runner: &Runner) -> Self::Episode;
    /// Checks the task against `runner`'s scenario and its own ranges.
    fn check(&self, runner: &Runner) -> Result<(), ConfigError>;
    /// Starts `episode` on `runner` at t = 0; writes the first observation.
    fn start(
        &self,
        episode: &mut Self::Episode,
        runner: &Runner,
        start: Self::Start,
        obs: &mut [f32],
    ) -> Self::Record;
    /// One environment step, cut short when `stop` says so (`None`; the episode is abandoned).
    fn step_until(
        &self,
        episode: &mut Self::Episode,
        runner: &mut Runner,
        action: &Self::Action,
        obs: &mut [f32],
        stop: &(dyn Fn() -> bool + Sync),
    ) -> Result<Option<Self::Record>, ConfigError>;
    /// Whether `record` ends its episode (terminated or truncated).
    fn ends(record: &Self::Record) -> bool;
    /// Integration steps per environment step.
    fn substeps(&self) -> u64;
}

impl Task for LeaderTask {
    type Episode = LeaderEpisode;
    type Action = [f64; 3];
    type Start = [f64; 2];
    type Record = LeaderRecord;

    fn episode(&self, runner: &Runner) -> LeaderEpisode {
        LeaderEpisode::new(runner.built().graph.edge_count())
    }
    fn check(&self, runner: &Runner) -> Result<(), ConfigError> {
        LeaderTask::check(self, runner)
    }
    fn start(
        &self,
        episode: &mut LeaderEpisode,
        runner: &Runner,
        goal: [f64; 2],
        obs: &mut [f32],
    ) -> LeaderRecord {
        LeaderTask::start(self, episode, runner, goal, obs)
    }
    fn step_until(
        &self,
        episode: &mut LeaderEpisode,
        runner: &mut Runner,
        action: &[f64; 3],
        obs: &mut [f32],
        stop: &(dyn Fn() -> bool + Sync),
    ) -> Result<Option<LeaderRecord>, ConfigError> {
        LeaderTask::step_until(self, episode, runner, *action, obs, stop)
    }
    fn ends(r: &LeaderRecord) -> bool {
        r.terminated || r.truncated
    }
    fn substeps(&self) -> u64 {
        self.substeps
    }
}

/// Environments of one [`Task`] stepped together: each a run and its episode, with
/// Gymnasium's next-step autoreset (an environment whose episode ended at one step is reset at
/// the next, that step reporting the reset's observation, reward 0 and neither end).
///
/// The environments are independent: [`Batch::step_env`] touches one only, so a caller may run
/// them on any number of threads and get the same numbers.
#[derive(Debug, Clone)]
pub struct Batch<T: Task> {
    task: T,
    /// The run at t = 0, cloned at every reset.
    initial: Runner,
    envs: Vec<Env<T>>,
}

/// The environments of the leader task.
pub type LeaderBatch = Batch<LeaderTask>;

/// One environment of a [`Batch`].
#[derive(Debug, Clone)]
pub struct Env<T: Task> {
    runner: Runner,
    episode: T::Episode,
    /// The episode ended at the last step: the next one resets it.
    needs_reset: bool,
}

impl<T: Task> Env<T> {
    /// The run.
    pub fn runner(&self) -> &Runner {
        &self.runner
    }

    /// The episode.
    pub fn episode(&self) -> &T::Episode {
        &self.episode
    }

    /// Whether the next step resets this environment.
    pub fn needs_reset(&self) -> bool {
        self.needs_reset
    }
}

impl<T: Task> Batch<T> {
    /// `count` environments of `task` on runs like `initial` (at t = 0), not started.
    pub fn new(task: T, initial: Runner, count: usize) -> Result<Self, ConfigError> {
        task.check(&initial)?;
        let env = Env {
            runner: initial.clone(),
            episode: task.episode(&initial),
            needs_reset: false,
        };
        Ok(Self {
            envs: vec![env; count],
            task,
            initial,
        })
    }

    /// The task.
    pub fn task(&self) -> &T {
        &self.task
    }

    /// The run at t = 0 every reset starts from.
    pub fn initial(&self) -> &Runner {
        &self.initial
    }

    /// The environments.
    pub fn envs(&self) -> &[Env<T>] {
        &self.envs
    }

    /// The environments, to step them in parallel with [`Batch::step_env`] and
    /// [`Batch::reset_env`].
    pub fn split(&mut self) -> (&T, &Runner, &mut [Env<T>]) {
        (&self.task, &self.initial, &mut self.envs)
    }

    /// Resets `env` to t = 0 and starts its episode from `start`; writes its observation.
    pub fn reset_env(
        task: &T,
        initial: &Runner,
        env: &mut Env<T>,
        start: T::Start,
        obs: &mut [f32],
    ) -> T::Record {
        env.runner.clone_from(initial);
        env.needs_reset = false;
        task.start(&mut env.episode, &env.runner, start, obs)
    }

    /// One vector step of `env`: a reset from `start` if its episode ended at the last step,
    /// else the task's step with `action` (checked by the caller for every environment before
    /// any is stepped).
    ///
    /// `stop` as in [`LeaderTask::step_until`]: `None` when it cut the step short (then the
    /// environment's episode is abandoned).
    pub fn step_env(
        task: &T,
        initial: &Runner,
        env: &mut Env<T>,
        action: &T::Action,
        start: T::Start,
        obs: &mut [f32],
        stop: &(dyn Fn() -> bool + Sync),
    ) -> Result<Option<T::Record>, ConfigError> {
        if env.needs_reset {
            return Ok(Some(Self::reset_env(task, initial, env, start, obs)));
        }
        let r = task.step_until(&mut env.episode, &mut env.runner, action, obs, stop)?;
        if let Some(r) = &r {
            env.needs_reset = T::ends(r);
        }
        Ok(r)
    }
}
