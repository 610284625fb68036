//! The leader task of `fov.gym` over [`fov_sim::env`]: `LeaderTask`, one environment's episode
//! stepped on a `fov.Sim`'s run (`fov.gym.FovLeaderEnv`), and `LeaderBatch`, many environments
//! that one call steps together, in parallel and without the GIL, writing into numpy arrays the
//! caller passes (`fov.gym.FovLeaderVectorEnv`). Both call the same per-environment functions
//! of [`fov_sim::env::LeaderTask`], so that they give the same episodes bit for bit.

use crate::args::float_text;
use crate::errors::{self, guard};
use crate::interruptible::run_interruptible;
use crate::sim::{Runner, pool};
use fov_core::error::ConfigError;
use fov_sim::env::{LeaderBatch as Batch, LeaderEpisode, LeaderRecord, LeaderTask as Task};
use fov_sim::interrupt::Interrupt;
use fov_sim::run::{RunOptions, Runner as SimRunner};
use numpy::{
    PyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyString;
use rayon::prelude::*;

/// A step of more integration steps than this (summed over its environments) runs on a worker
/// thread while the calling thread looks for Ctrl-C; a shorter one (1024 environments of 10
/// steps: about 5 ms) runs on the calling thread without the GIL, and Ctrl-C is seen when it
/// returns.
pub(crate) const INTERRUPTIBLE_STEPS: u64 = 1 << 16;

fn err(e: impl std::fmt::Display) -> PyErr {
    errors::fov(e)
}

pub(crate) fn config_err(e: &ConfigError) -> PyErr {
    err(format!(
        "{}: expected {}, found {}",
        e.field, e.expected, e.found
    ))
}

pub(crate) fn not_started() -> PyErr {
    err("step: expected reset() first (the episode has not started)")
}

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
            let sim = sim.borrow();
            let mut obs = vec![0.0f32; self.obs_len];
            let r = self
                .task
                .start(&mut self.episode, sim.runner()?, goal, &mut obs);
            Ok((PyArray1::from_vec(py, obs), info(&r)))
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
            if !self.episode.started() {
                return Err(not_started());
            }
            if let Some(k) = action.iter().position(|a| !a.is_finite()) {
                return Err(err(format!(
                    "action[{k}]: expected a finite number, found {}",
                    float_text(py, action[k])
                )));
            }
            let mut sim = sim.borrow_mut();
            let runner = sim.runner_mut()?;
            let mut obs = vec![0.0f32; self.obs_len];
            let (task, episode) = (&self.task, &mut self.episode);
            let r = if task.substeps > INTERRUPTIBLE_STEPS {
                run_interruptible(py, "gym.step", |interrupt: Interrupt| {
                    let stop = || interrupt.requested().is_some();
                    task.step_until(episode, runner, action, &mut obs, &stop)
                })?
            } else {
                py.detach(|| task.step(episode, runner, action, &mut obs).map(Some))
            }
            .map_err(|e| config_err(&e))?;
            // Cut short only by Ctrl-C, which run_interruptible has raised.
            let r = r.ok_or_else(not_started)?;
            Ok((
                PyArray1::from_vec(py, obs),
                r.reward,
                r.terminated,
                r.truncated,
                info(&r),
            ))
        })
    }

    /// The observation's length.
    #[getter]
    fn obs_len(&self) -> usize {
        self.obs_len
    }
}

/// The arrays one vector step (or reset) writes, one row per environment.
struct Outputs<'a> {
    obs: &'a mut [f32],
    reward: &'a mut [f64],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    /// Rows `t_s`, `distance_m`, `min_side_distance_m`.
    reals: &'a mut [f64],
    /// Rows `edges_inside`, `edges_lost`.
    counts: &'a mut [i64],
    success: &'a mut [bool],
}

impl Outputs<'_> {
    fn write(&mut self, i: usize, n: usize, r: &LeaderRecord) {
        self.reward[i] = r.reward;
        self.terminated[i] = r.terminated;
        self.truncated[i] = r.truncated;
        self.reals[i] = r.t_s;
        self.reals[n + i] = r.distance_m;
        self.reals[2 * n + i] = r.min_side_distance_m;
        self.counts[i] = i64::from(r.edges_inside);
        self.counts[n + i] = i64::from(r.edges_lost);
        self.success[i] = r.success;
    }
}

/// A writable C-contiguous array of `shape`, as a slice.
pub(crate) fn slice_mut<'a, T: numpy::Element, D: numpy::ndarray::Dimension>(
    a: &'a mut numpy::PyReadwriteArray<'_, T, D>,
    name: &str,
    shape: &[usize],
) -> PyResult<&'a mut [T]> {
    if a.shape() != shape {
        return Err(err(format!(
            "{name}: expected an array of shape {shape:?}, found {:?}",
            a.shape()
        )));
    }
    a.as_slice_mut()
        .map_err(|_| err(format!("{name}: expected a C-contiguous array")))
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

/// The arrays of a step from Python, checked and borrowed.
#[allow(clippy::too_many_arguments)]
fn outputs<'a>(
    n: usize,
    d: usize,
    obs: &'a mut PyReadwriteArray2<'_, f32>,
    reward: &'a mut PyReadwriteArray1<'_, f64>,
    terminated: &'a mut PyReadwriteArray1<'_, bool>,
    truncated: &'a mut PyReadwriteArray1<'_, bool>,
    reals: &'a mut PyReadwriteArray2<'_, f64>,
    counts: &'a mut PyReadwriteArray2<'_, i64>,
    success: &'a mut PyReadwriteArray1<'_, bool>,
) -> PyResult<Outputs<'a>> {
    Ok(Outputs {
        obs: slice_mut(obs, "obs", &[n, d])?,
        reward: slice_mut(reward, "reward", &[n])?,
        terminated: slice_mut(terminated, "terminated", &[n])?,
        truncated: slice_mut(truncated, "truncated", &[n])?,
        reals: slice_mut(reals, "reals", &[3, n])?,
        counts: slice_mut(counts, "counts", &[2, n])?,
        success: slice_mut(success, "success", &[n])?,
    })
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
            let text = crate::convert::utf8(toml_text, origin).map_err(crate::scenario_err)?;
            let built = crate::parse_scenario(&text, origin)?
                .build()
                .map_err(crate::scenario_err)?;
            // As `fov.Sim(..., record_every=0, keep_rows=False)` makes it and resets it.
            let opts = RunOptions::streaming(0);
            let g = &built.graph;
            let obs_len = Task::obs_len(g.robots(), g.edge_count());
            let initial = SimRunner::new(built, &opts);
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
            let mut out = outputs(
                n,
                d,
                &mut obs,
                &mut reward,
                &mut terminated,
                &mut truncated,
                &mut reals,
                &mut counts,
                &mut success,
            )?;
            let threads = self.threads;
            let (task, initial, envs) = self.batch.split();
            let records = &mut self.records;
            let obs_rows = &mut *out.obs;
            let mut work = || {
                envs.par_iter_mut()
                    .zip(obs_rows.par_chunks_mut(d))
                    .zip(records.par_iter_mut())
                    .enumerate()
                    .for_each(|(i, ((env, o), rec))| {
                        let goal = [goals[2 * i], goals[2 * i + 1]];
                        *rec = Batch::reset_env(task, initial, env, goal, o);
                    });
            };
            py.detach(|| match threads {
                Some(t) => pool(t).map(|p| p.install(work)),
                None => {
                    work();
                    Ok(())
                }
            })
            .map_err(err)?;
            for (i, r) in self.records.iter().enumerate() {
                out.write(i, n, r);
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
            if actions.shape() != [n, 3] {
                return Err(err(format!(
                    "actions: expected an array of shape ({n}, 3), found {:?}",
                    actions.shape()
                )));
            }
            let actions = actions
                .as_slice()
                .map_err(|_| err("actions: expected a C-contiguous array"))?;
            if let Some(k) = actions.iter().position(|a| !a.is_finite()) {
                return Err(err(format!(
                    "actions[{}][{}]: expected a finite number, found {}",
                    k / 3,
                    k % 3,
                    float_text(py, actions[k])
                )));
            }
            let envs = self.batch.envs();
            let goals = goals_of(&goals, n, |i| envs[i].needs_reset())?;
            let mut out = outputs(
                n,
                d,
                &mut obs,
                &mut reward,
                &mut terminated,
                &mut truncated,
                &mut reals,
                &mut counts,
                &mut success,
            )?;
            let stepping = self
                .batch
                .envs()
                .iter()
                .filter(|e| !e.needs_reset())
                .count();
            let work_steps = self.batch.task().substeps.saturating_mul(stepping as u64);
            let threads = self.threads;
            let (task, initial, envs) = self.batch.split();
            let records = &mut self.records;
            let obs_rows = &mut *out.obs;
            let mut work = |stop: &(dyn Fn() -> bool + Sync)| {
                let mut run = || {
                    envs.par_iter_mut()
                        .zip(obs_rows.par_chunks_mut(d))
                        .zip(records.par_iter_mut())
                        .enumerate()
                        .map(|(i, ((env, o), rec))| {
                            let a = [actions[3 * i], actions[3 * i + 1], actions[3 * i + 2]];
                            let goal = [goals[2 * i], goals[2 * i + 1]];
                            let r = Batch::step_env(task, initial, env, a, goal, o, stop)?;
                            // Cut short: the whole batch needs a reset.
                            Ok(r.map(|r| *rec = r).is_some())
                        })
                        .try_reduce(|| true, |a, b| Ok(a && b))
                };
                match threads {
                    Some(t) => pool(t).map(|p| p.install(run)),
                    None => Ok(run()),
                }
            };
            let outcome = if work_steps > INTERRUPTIBLE_STEPS {
                run_interruptible(py, "gym.step", |interrupt: Interrupt| {
                    let stop = || interrupt.requested().is_some();
                    work(&stop)
                })
            } else {
                let never = || false;
                Ok(py.detach(|| work(&never)))
            };
            let complete = match outcome {
                Ok(Ok(Ok(complete))) => complete,
                Ok(Ok(Err(e))) => {
                    self.started = false;
                    return Err(config_err(&e));
                }
                Ok(Err(e)) => return Err(err(e)),
                Err(e) => {
                    // Ctrl-C: some environments stepped, others not.
                    self.started = false;
                    return Err(e);
                }
            };
            if !complete {
                self.started = false;
                return Err(not_started());
            }
            for (i, r) in self.records.iter().enumerate() {
                out.write(i, n, r);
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
