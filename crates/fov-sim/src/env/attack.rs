//! The attack task of `fov.gym` (`fov/Attack-v0`): a bounded constant fault on one robot,
//! rewarded for the damage it does to the sensing topology.

use super::{Task, advance_until, fold_inside, observe_poses};
use crate::run::Runner;
use fov_core::error::ConfigError;
use fov_core::faults::{Axes, Fault, FaultTarget, Signal};

/// The attack task.
///
/// **Action** `a` (2) in [−1, 1] (clipped there): the fault $(a_0 s, a_1 s)$ with $s$ =
/// [`Self::max_offset`], m/s added to the attacked robot's planar velocity
/// ([`FaultTarget::Actuator`]) or m added to its measured position ([`FaultTarget::Sensor`]),
/// from the step's start on: the scenario's own faults and one [`Signal::Constant`] fault per
/// nonzero axis starting at the step's time, as `fov.Sim.set_fault` sets them.
///
/// **Observation** ($4n + |E| + 1$, f32): every robot's true $x, y$ (m) and
/// $\operatorname{atan2}(\sin\theta, \cos\theta)$ (rad); a one-hot of the attacked robot (n); 1
/// for each desired edge inside its FOV (true positions), 0 otherwise; the smallest side distance
/// $\delta_{\min}$ of any desired neighbour to its FOV's sides (m).
///
/// **Reward**: $\delta_{\min,k-1} - \delta_{\min,k} + b \cdot \text{lost}_k$ with $b$ =
/// [`Self::loss_bonus`].
///
/// **Terminated**: an edge was lost, or some desired edge is outside its FOV, or the run
/// stopped. **Truncated**: not terminated and $k \ge$ [`Self::max_episode_steps`].
#[derive(Debug, Clone, PartialEq)]
pub struct AttackTask {
    /// What the fault acts on.
    pub target: FaultTarget,
    /// The fault of a unit action (m/s or m, > 0).
    pub max_offset: f64,
    /// Integration steps per environment step (≥ 1).
    pub substeps: u64,
    /// Environment steps after which an episode is truncated (≥ 1).
    pub max_episode_steps: u64,
    /// Reward added per desired edge that leaves its FOV (finite).
    pub loss_bonus: f64,
}

/// What an environment step (or a start) reports besides the observation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttackRecord {
    /// The step's reward (0 at a start).
    pub reward: f64,
    /// The episode ended (an edge lost, a stop).
    pub terminated: bool,
    /// The episode reached [`AttackTask::max_episode_steps`] without ending.
    pub truncated: bool,
    /// Simulated time (s).
    pub t_s: f64,
    /// The attacked robot, 0-based.
    pub robot: usize,
    /// The smallest side distance of any desired neighbour to its FOV's sides (m).
    pub min_side_distance_m: f64,
    /// Desired edges inside their FOV (true positions).
    pub edges_inside: u32,
    /// Desired edges that left their FOV during the step.
    pub edges_lost: u32,
}

/// The state of one attack episode that is not the run's.
#[derive(Debug, Clone, PartialEq)]
pub struct AttackEpisode {
    robot: usize,
    side_m: f64,
    k: u64,
    inside: Vec<bool>,
    started: bool,
}

impl AttackEpisode {
    /// Whether the episode was started since it was made or abandoned.
    pub fn started(&self) -> bool {
        self.started
    }

    /// The attacked robot, 0-based.
    pub fn robot(&self) -> usize {
        self.robot
    }
}

impl AttackTask {
    /// The observation's length for `robots` robots and `edges` desired edges: 4n + |E| + 1.
    pub fn obs_len(robots: usize, edges: usize) -> usize {
        4 * robots + edges + 1
    }

    /// Sets the attack's fault from `action` on the episode's robot (the first part of a step).
    pub fn apply(
        &self,
        episode: &AttackEpisode,
        runner: &mut Runner,
        action: [f64; 2],
    ) -> Result<(), ConfigError> {
        let [dx, dy] = action.map(|a| a.clamp(-1.0, 1.0) * self.max_offset);
        let start_s = runner.swarm().t_s();
        let mut faults = runner.built().config.faults.clone();
        for (axes, value) in [(Axes::X, dx), (Axes::Y, dy)] {
            if value != 0.0 {
                faults.push(Fault {
                    target: self.target,
                    robot: episode.robot,
                    axes,
                    signal: Signal::Constant { value },
                    start_s,
                    end_s: f64::INFINITY,
                });
            }
        }
        runner.swarm_mut().set_faults(faults)
    }

    /// The last part of a step, once `runner` has advanced.
    pub fn after_step(
        &self,
        episode: &mut AttackEpisode,
        runner: &Runner,
        obs: &mut [f32],
    ) -> AttackRecord {
        episode.k += 1;
        let (lost, all_inside) = fold_inside(&mut episode.inside, runner.swarm().inside(), |_| {});
        let side = runner.swarm().min_side_distance_m();
        let reward = (episode.side_m - side) + self.loss_bonus * f64::from(lost);
        episode.side_m = side;
        let terminated = lost > 0 || !all_inside || runner.stopped().is_some();
        let truncated = !terminated && episode.k >= self.max_episode_steps;
        self.observe(episode, runner, obs);
        AttackRecord {
            reward,
            terminated,
            truncated,
            ..Self::record(episode, runner, lost)
        }
    }

    fn observe(&self, episode: &AttackEpisode, runner: &Runner, obs: &mut [f32]) {
        let swarm = runner.swarm();
        let n = swarm.graph().robots();
        let (poses, rest) = obs.split_at_mut(3 * n);
        observe_poses(swarm, poses);
        let (one_hot, rest) = rest.split_at_mut(n);
        for (i, out) in one_hot.iter_mut().enumerate() {
            *out = if i == episode.robot { 1.0 } else { 0.0 };
        }
        let (inside, side) = rest.split_at_mut(swarm.inside().len());
        for (out, &b) in inside.iter_mut().zip(swarm.inside()) {
            *out = if b { 1.0 } else { 0.0 };
        }
        side[0] = episode.side_m as f32;
    }

    fn record(episode: &AttackEpisode, runner: &Runner, lost: u32) -> AttackRecord {
        let swarm = runner.swarm();
        let inside = swarm.inside().iter().filter(|&&b| b).count();
        AttackRecord {
            reward: 0.0,
            terminated: false,
            truncated: false,
            t_s: swarm.t_s(),
            robot: episode.robot,
            min_side_distance_m: episode.side_m,
            edges_inside: u32::try_from(inside).unwrap_or(u32::MAX),
            edges_lost: lost,
        }
    }
}

impl Task for AttackTask {
    type Episode = AttackEpisode;
    type Action = [f64; 2];
    /// The attacked robot, 0-based.
    type Start = usize;
    type Record = AttackRecord;

    fn episode(&self, runner: &Runner) -> AttackEpisode {
        AttackEpisode {
            robot: 0,
            side_m: 0.0,
            k: 0,
            inside: vec![false; runner.built().graph.edge_count()],
            started: false,
        }
    }

    fn check(&self, _runner: &Runner) -> Result<(), ConfigError> {
        if !(self.max_offset.is_finite() && self.max_offset > 0.0) {
            return Err(ConfigError::new(
                "max_offset",
                "a finite number > 0",
                self.max_offset,
            ));
        }
        if !self.loss_bonus.is_finite() {
            return Err(ConfigError::new(
                "loss_bonus",
                "a finite number",
                self.loss_bonus,
            ));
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

    /// Starts the episode on `robot` (0-based; checked against the scenario, as the caller's
    /// robot numbers are).
    fn start(
        &self,
        episode: &mut AttackEpisode,
        runner: &Runner,
        robot: usize,
        obs: &mut [f32],
    ) -> AttackRecord {
        let swarm = runner.swarm();
        episode.robot = robot.min(swarm.graph().robots().saturating_sub(1));
        episode.k = 0;
        episode.inside.copy_from_slice(swarm.inside());
        episode.side_m = swarm.min_side_distance_m();
        episode.started = true;
        self.observe(episode, runner, obs);
        Self::record(episode, runner, 0)
    }

    fn step_until(
        &self,
        episode: &mut AttackEpisode,
        runner: &mut Runner,
        action: &[f64; 2],
        obs: &mut [f32],
        stop: &(dyn Fn() -> bool + Sync),
    ) -> Result<Option<AttackRecord>, ConfigError> {
        self.apply(episode, runner, *action)?;
        if !advance_until(runner, self.substeps, stop) {
            episode.started = false;
            return Ok(None);
        }
        Ok(Some(self.after_step(episode, runner, obs)))
    }

    fn ends(r: &AttackRecord) -> bool {
        r.terminated || r.truncated
    }

    fn substeps(&self) -> u64 {
        self.substeps
    }
}
