//! The leader task (`fov/Leader-v0`): `LeaderTask`, one environment on a `fov.Sim`'s run,
//! and `LeaderBatch`, many environments stepped together.

use super::{
    Common, actions_of, common, config_err, err, initial_run, not_started, reset_all, slice_mut,
    start_env, step_all, step_env,
};
use crate::args::float_text;
use crate::errors::guard;
use crate::sim::Runner;
use fov_sim::env::{LeaderBatch as Batch, LeaderEpisode, LeaderRecord, LeaderTask as Task};
use numpy::{
    PyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyString;

/// The info values of a record: `(t_s, distance_m, edges_inside, edges_lost,
/// min_side_distance_m, success)`.
type Info = (f64, f64, u32, u32, f64, bool);

fn info(r: &LeaderRecord) -> Info {
    (
        r.t_s,
        r.distance_m,
        r.edges_inside,
        r.edges_lost,
        r.min_side_distance_m,
        r.success,
    )
}

/// The leader task of one environment and its episode (`fov.gym.FovLeaderEnv`), stepped on the
/// run of a `fov.Sim`.
#[pyclass(module = "fov._fov", name = "LeaderTask")]
pub struct LeaderTask {
    task: Task,
    episode: LeaderEpisode,
    obs_len: usize,
}

#[pymethods]
impl LeaderTask {
    /// The task on the run of `sim` (a `fov._fov.Runner`): `leader` a robot number (one of the
    /// scenario's leaders), the rest as `fov.gym.FovLeaderEnv` takes them.
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        sim: &Bound<'_, Runner>,
        leader: usize,
        substeps: u64,
        max_episode_steps: u64,
        max_speed: f64,
        max_yaw_rate: f64,
        goal_radius: f64,
        edge_penalty: f64,
        goal_bonus: f64,
    ) -> PyResult<Self> {
        guard("LeaderTask", || {
            let task = Task {
                leader: leader.wrapping_sub(1),
                substeps,
                max_episode_steps,
                max_speed_mps: max_speed,
                max_yaw_rate_rps: max_yaw_rate,
                goal_radius_m: goal_radius,
                edge_penalty,
                goal_bonus,
            };
            let sim = sim.borrow();
            let runner = sim.runner()?;
            task.check(runner).map_err(|e| config_err(&e))?;
            let g = &runner.built().graph;
            Ok(Self {
                episode: LeaderEpisode::new(g.edge_count()),
                obs_len: Task::obs_len(g.robots(), g.edge_count()),
                task,
            })
        })
    }

    /// Starts the episode toward `goal` (m) on `sim`'s run (at t = 0); returns the observation
    /// and the info values `(t_s, distance_m, edges_inside, edges_lost, min_side_distance_m,
    /// success)`.
    fn start<'py>(
        &mut self,
        py: Python<'py>,
        sim: &Bound<'py, Runner>,
        goal: [f64; 2],
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Info)> {
        guard("LeaderTask.start", || {
            let (task, episode) = (&self.task, &mut self.episode);
            let (obs, r) = start_env(py, sim, self.obs_len, |runner, obs| {
                task.start(episode, runner, goal, obs)
            })?;
            Ok((obs, info(&r)))
        })
    }

    /// One environment step on `sim`'s run with `action` (3 finite numbers, clipped to
    /// [-1, 1]); returns `(obs, reward, terminated, truncated, info values)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        sim: &Bound<'py, Runner>,
        action: [f64; 3],
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, Info)> {
        guard("LeaderTask.step", || {
            let started = self.episode.started();
            let (task, episode, len) = (&self.task, &mut self.episode, self.obs_len);
            let (obs, r) = step_env(py, task, episode, started, sim, &action, len)?;
            Ok((obs, r.reward, r.terminated, r.truncated, info(&r)))
        })
    }

    /// The observation's length.
    #[getter]
    fn obs_len(&self) -> usize {
        self.obs_len
    }
}

/// The leader task's infos, one column per environment.
struct Infos<'a> {
    /// Rows `t_s`, `distance_m`, `min_side_distance_m`.
    reals: &'a mut [f64],
    /// Rows `edges_inside`, `edges_lost`.
    counts: &'a mut [i64],
    success: &'a mut [bool],
}

fn write(c: &mut Common<'_>, x: &mut Infos<'_>, i: usize, n: usize, r: &LeaderRecord) {
    c.reward[i] = r.reward;
    c.terminated[i] = r.terminated;
    c.truncated[i] = r.truncated;
    x.reals[i] = r.t_s;
    x.reals[n + i] = r.distance_m;
    x.reals[2 * n + i] = r.min_side_distance_m;
    x.counts[i] = i64::from(r.edges_inside);
    x.counts[n + i] = i64::from(r.edges_lost);
    x.success[i] = r.success;
}

fn infos<'a>(
    n: usize,
    reals: &'a mut PyReadwriteArray2<'_, f64>,
    counts: &'a mut PyReadwriteArray2<'_, i64>,
    success: &'a mut PyReadwriteArray1<'_, bool>,
) -> PyResult<Infos<'a>> {
    Ok(Infos {
        reals: slice_mut(reals, "reals", &[3, n])?,
        counts: slice_mut(counts, "counts", &[2, n])?,
        success: slice_mut(success, "success", &[n])?,
    })
}

/// Many environments of the leader task stepped together (`fov.gym.FovLeaderVectorEnv`).
#[pyclass(module = "fov._fov", name = "LeaderBatch")]
pub struct LeaderBatch {
    batch: Batch,
    threads: Option<usize>,
    started: bool,
    records: Vec<LeaderRecord>,
    obs_len: usize,
}

impl LeaderBatch {
    fn count(&self) -> usize {
        self.batch.envs().len()
    }
}

#[pymethods]
impl LeaderBatch {
    /// `num_envs` environments of `task` (its parameters; not its episode) on runs of the
    /// scenario TOML text (the environment's episode scenario), stepped on `threads` threads
    /// (None: one per core).
    #[new]
    #[pyo3(signature = (task, toml_text, origin, num_envs, threads = None))]
    fn new(
        task: &Bound<'_, LeaderTask>,
        toml_text: &Bound<'_, PyString>,
        origin: &str,
        num_envs: usize,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        guard("LeaderBatch", || {
            let task = task.borrow().task.clone();
            let initial = initial_run(toml_text, origin)?;
            let g = &initial.built().graph;
            let obs_len = Task::obs_len(g.robots(), g.edge_count());
            let batch = Batch::new(task, initial, num_envs).map_err(|e| config_err(&e))?;
            Ok(Self {
                records: vec![LeaderRecord::default(); num_envs],
                batch,
                threads,
                started: false,
                obs_len,
            })
        })
    }

    /// The number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.count()
    }

    /// The observation's length.
    #[getter]
    fn obs_len(&self) -> usize {
        self.obs_len
    }

    /// The leader's pose (x, y, θ) at t = 0, where every episode starts.
    #[getter]
    fn initial_leader_pose(&self) -> [f64; 3] {
        self.batch.task().leader_pose(self.batch.initial())
    }

    /// Whether each environment's next step resets it (its episode ended at the last step).
    #[getter]
    fn needs_reset<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v: Vec<bool> = self.batch.envs().iter().map(|e| e.needs_reset()).collect();
        PyArray1::from_vec(py, v)
    }

    /// Resets every environment toward its row of `goals` (N, 2) (m), writing the first
    /// observations and infos into the arrays (as `step`; rewards 0, neither end).
    #[allow(clippy::too_many_arguments)]
    fn reset(
        &mut self,
        py: Python<'_>,
        goals: PyReadonlyArray2<'_, f64>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut reals: PyReadwriteArray2<'_, f64>,
        mut counts: PyReadwriteArray2<'_, i64>,
        mut success: PyReadwriteArray1<'_, bool>,
    ) -> PyResult<()> {
        guard("LeaderBatch.reset", || {
            let (n, d) = (self.count(), self.obs_len);
            let goals = goals_of(&goals, n, |_| true)?;
            let mut c = common(n, d, &mut obs, &mut reward, &mut terminated, &mut truncated)?;
            let mut x = infos(n, &mut reals, &mut counts, &mut success)?;
            let start_of = |i: usize| [goals[2 * i], goals[2 * i + 1]];
            let (batch, records) = (&mut self.batch, &mut self.records);
            reset_all(py, batch, self.threads, records, c.obs, d, &start_of)?;
            for (i, r) in self.records.iter().enumerate() {
                write(&mut c, &mut x, i, n, r);
            }
            self.started = true;
            Ok(())
        })
    }

    /// One vector step: every environment whose episode ended at the last step is reset toward
    /// its row of `goals` (N, 2) (the other rows are not read), every other one steps with its
    /// row of `actions` (N, 3) (finite; clipped to [-1, 1]); the results go into the arrays:
    /// `obs` (N, D) float32, `reward`, `terminated`, `truncated` (N,), `reals` (3, N) the infos
    /// `t_s`, `distance_m`, `min_side_distance_m`, `counts` (2, N) int64 `edges_inside`,
    /// `edges_lost`, `success` (N,).
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        goals: PyReadonlyArray2<'_, f64>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut reals: PyReadwriteArray2<'_, f64>,
        mut counts: PyReadwriteArray2<'_, i64>,
        mut success: PyReadwriteArray1<'_, bool>,
    ) -> PyResult<()> {
        guard("LeaderBatch.step", || {
            if !self.started {
                return Err(not_started());
            }
            let (n, d) = (self.count(), self.obs_len);
            let actions = actions_of(py, &actions, n, 3)?;
            let envs = self.batch.envs();
            let goals = goals_of(&goals, n, |i| envs[i].needs_reset())?;
            let mut c = common(n, d, &mut obs, &mut reward, &mut terminated, &mut truncated)?;
            let mut x = infos(n, &mut reals, &mut counts, &mut success)?;
            let rows = actions.as_chunks::<3>().0;
            let action_of = |i: usize| &rows[i];
            let start_of = |i: usize| [goals[2 * i], goals[2 * i + 1]];
            let (batch, records) = (&mut self.batch, &mut self.records);
            step_all(
                py,
                batch,
                self.threads,
                &mut self.started,
                records,
                c.obs,
                d,
                &action_of,
                &start_of,
            )?;
            for (i, r) in self.records.iter().enumerate() {
                write(&mut c, &mut x, i, n, r);
            }
            Ok(())
        })
    }
}

/// The rows of `goals`, (n, 2), finite in the rows `read` says are read.
fn goals_of<'a>(
    goals: &'a PyReadonlyArray2<'_, f64>,
    n: usize,
    read: impl Fn(usize) -> bool,
) -> PyResult<&'a [f64]> {
    if goals.shape() != [n, 2] {
        return Err(err(format!(
            "goals: expected an array of shape ({n}, 2), found {:?}",
            goals.shape()
        )));
    }
    let v = goals
        .as_slice()
        .map_err(|_| err("goals: expected a C-contiguous array"))?;
    if let Some(k) = (0..2 * n).find(|&k| read(k / 2) && !v[k].is_finite()) {
        return Err(err(format!(
            "goals[{}][{}]: expected a finite number, found {}",
            k / 2,
            k % 2,
            float_text(goals.py(), v[k])
        )));
    }
    Ok(v)
}
