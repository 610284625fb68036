//! The formation task of `fov.pettingzoo` over [`fov_sim::agents`]: `FormationTask`, one
//! swarm's episode stepped on a `fov.Sim`'s run (`fov.pettingzoo.parallel_env`), and
//! `FormationBatch`, many swarms that one call steps together, in parallel and without the GIL,
//! writing into numpy arrays the caller passes (`fov.pettingzoo.batched_env`). Both call the
//! same per-swarm functions of [`fov_sim::agents::FormationTask`] (through the batch and the
//! steps of `fov.gym`'s tasks, `crate::gym`), so that they give the same episodes bit for bit.

use crate::args::float_text;
use crate::errors::guard;
use crate::gym::{
    actions_of, config_err, initial_run, not_started, reset_all, slice_mut, step_all, step_one,
};
use crate::sim::Runner;
use fov_sim::agents::{
    FormationBatch as Batch, FormationEpisode, FormationRecord, FormationTask as Task,
};
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3, PyReadwriteArray1,
    PyReadwriteArray2, PyReadwriteArray3, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyString;

fn err(e: impl std::fmt::Display) -> PyErr {
    crate::errors::fov(e)
}

/// The swarm's info values of a record: `(t_s, edges_inside, edges_lost, formation_error_m)`.
type Info = (f64, u32, u32, f64);

fn info(r: &FormationRecord) -> Info {
    (r.t_s, r.edges_inside, r.edges_lost, r.formation_error_m)
}

/// `actions` of a batch, swarms × `robots` × 3 numbers, finite; the message names the first
/// that is not (`actions[k][i][c]`).
fn finite_actions(py: Python<'_>, actions: &[f64], robots: usize) -> PyResult<()> {
    let Some(k) = actions.iter().position(|a| !a.is_finite()) else {
        return Ok(());
    };
    let (env, rest) = (k / (3 * robots), k % (3 * robots));
    Err(err(format!(
        "actions[{env}][{}][{}]: expected a finite number, found {}",
        rest / 3,
        rest % 3,
        float_text(py, actions[k])
    )))
}

/// `actions` of the expected `shape`, C-contiguous, as a slice (a batch's three axes; one
/// swarm's two are `crate::gym::actions_of`'s).
fn action_slice<'a, D: numpy::ndarray::Dimension>(
    actions: &'a numpy::PyReadonlyArray<'_, f64, D>,
    shape: &[usize],
) -> PyResult<&'a [f64]> {
    if actions.shape() != shape {
        let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
        return Err(err(format!(
            "actions: expected an array of shape ({}), found {:?}",
            dims.join(", "),
            actions.shape()
        )));
    }
    actions
        .as_slice()
        .map_err(|_| err("actions: expected a C-contiguous array"))
}

/// `(obs (n, D) float32, reward (n,), formation_error_m (n,), edges_lost (n,) int64)`.
type AgentArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<i64>>,
);

/// The agents' arrays of one swarm: `obs` (n × `obs_len`) and the episode's per-agent values.
fn arrays<'py>(
    py: Python<'py>,
    obs: Vec<f32>,
    obs_len: usize,
    episode: &FormationEpisode,
) -> PyResult<AgentArrays<'py>> {
    let n = episode.rewards().len();
    let lost: Vec<i64> = episode.edges_lost().iter().map(|&l| i64::from(l)).collect();
    Ok((
        PyArray1::from_vec(py, obs).reshape([n, obs_len])?,
        PyArray1::from_slice(py, episode.rewards()),
        PyArray1::from_slice(py, episode.formation_errors_m()),
        PyArray1::from_vec(py, lost),
    ))
}

/// The formation task of one swarm and its episode (`fov.pettingzoo.parallel_env`), stepped on
/// the run of a `fov.Sim`.
#[pyclass(module = "fov._fov", name = "FormationTask")]
pub struct FormationTask {
    task: Task,
    episode: FormationEpisode,
    robots: usize,
    obs_len: usize,
    slots: usize,
}

#[pymethods]
impl FormationTask {
    /// The task on the run of `sim` (a `fov._fov.Runner` whose scenario gives every robot a
    /// leader motion), with the parameters `fov.pettingzoo.parallel_env` takes.
    #[new]
    fn new(
        sim: &Bound<'_, Runner>,
        substeps: u64,
        max_cycles: u64,
        max_speed: f64,
        max_yaw_rate: f64,
        edge_penalty: f64,
        formation_weight: f64,
    ) -> PyResult<Self> {
        guard("FormationTask", || {
            let task = Task {
                substeps,
                max_cycles,
                max_speed_mps: max_speed,
                max_yaw_rate_rps: max_yaw_rate,
                edge_penalty,
                formation_weight,
            };
            let sim = sim.borrow();
            let runner = sim.runner()?;
            task.check(runner).map_err(|e| config_err(&e))?;
            let g = &runner.built().graph;
            Ok(Self {
                episode: FormationEpisode::new(g.robots(), g.edge_count()),
                robots: g.robots(),
                obs_len: Task::obs_len(runner),
                slots: Task::slots(runner),
                task,
            })
        })
    }

    /// Starts the episode on `sim`'s run (at t = 0); returns the agents' arrays and the swarm's
    /// info values `(t_s, edges_inside, edges_lost, formation_error_m)`.
    fn start<'py>(
        &mut self,
        py: Python<'py>,
        sim: &Bound<'py, Runner>,
    ) -> PyResult<(AgentArrays<'py>, Info)> {
        guard("FormationTask.start", || {
            let sim = sim.borrow();
            let mut obs = vec![0.0f32; self.robots * self.obs_len];
            let r = self.task.start(&mut self.episode, sim.runner()?, &mut obs);
            Ok((arrays(py, obs, self.obs_len, &self.episode)?, info(&r)))
        })
    }

    /// One environment step on `sim`'s run with `actions` (n, 3) (finite, clipped to [-1, 1]);
    /// returns `(arrays, terminated, truncated, info values)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        sim: &Bound<'py, Runner>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(AgentArrays<'py>, bool, bool, Info)> {
        guard("FormationTask.step", || {
            if !self.episode.started() {
                return Err(not_started());
            }
            let n = self.robots;
            let actions = actions_of(py, &actions, n, 3)?;
            let mut sim = sim.borrow_mut();
            let runner = sim.runner_mut()?;
            let mut obs = vec![0.0f32; n * self.obs_len];
            let r = step_one(py, &self.task, &mut self.episode, runner, actions, &mut obs)?;
            Ok((
                arrays(py, obs, self.obs_len, &self.episode)?,
                r.terminated,
                r.truncated,
                info(&r),
            ))
        })
    }

    /// One agent's observation length.
    #[getter]
    fn obs_len(&self) -> usize {
        self.obs_len
    }

    /// Neighbour slots per observation (the largest out-degree).
    #[getter]
    fn slots(&self) -> usize {
        self.slots
    }
}

/// Many swarms of the formation task stepped together (`fov.pettingzoo.batched_env`).
#[pyclass(module = "fov._fov", name = "FormationBatch")]
pub struct FormationBatch {
    batch: Batch,
    threads: Option<usize>,
    started: bool,
    records: Vec<FormationRecord>,
    robots: usize,
    obs_len: usize,
}

/// The arrays of a batched step besides the observations, checked and borrowed: `reward`,
/// `formation_error_m` (N, n), `edges_lost` (N, n) int64, `terminated`, `truncated` (N,),
/// `reals` (2, N) (`t_s`, the swarm's `formation_error_m`), `counts` (2, N) int64
/// (`edges_inside`, `edges_lost`).
struct Outputs<'a> {
    reward: &'a mut [f64],
    error_m: &'a mut [f64],
    lost: &'a mut [i64],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    reals: &'a mut [f64],
    counts: &'a mut [i64],
}

/// Python's output arrays of a batched reset or step.
struct PyOutputs<'py> {
    obs: PyReadwriteArray3<'py, f32>,
    reward: PyReadwriteArray2<'py, f64>,
    error: PyReadwriteArray2<'py, f64>,
    lost: PyReadwriteArray2<'py, i64>,
    terminated: PyReadwriteArray1<'py, bool>,
    truncated: PyReadwriteArray1<'py, bool>,
    reals: PyReadwriteArray2<'py, f64>,
    counts: PyReadwriteArray2<'py, i64>,
}

impl FormationBatch {
    /// Runs `work` (a reset or a step of every swarm, writing the observations) with the
    /// arrays' shapes checked first, then copies every swarm's record and its agents' values
    /// into them.
    fn with_outputs(
        &mut self,
        mut a: PyOutputs<'_>,
        work: impl FnOnce(&mut Self, &mut [f32], usize) -> PyResult<()>,
    ) -> PyResult<()> {
        let (n, r, d) = (self.batch.envs().len(), self.robots, self.obs_len);
        let obs = slice_mut(&mut a.obs, "obs", &[n, r, d])?;
        let out = Outputs {
            reward: slice_mut(&mut a.reward, "reward", &[n, r])?,
            error_m: slice_mut(&mut a.error, "formation_error_m", &[n, r])?,
            lost: slice_mut(&mut a.lost, "edges_lost", &[n, r])?,
            terminated: slice_mut(&mut a.terminated, "terminated", &[n])?,
            truncated: slice_mut(&mut a.truncated, "truncated", &[n])?,
            reals: slice_mut(&mut a.reals, "reals", &[2, n])?,
            counts: slice_mut(&mut a.counts, "counts", &[2, n])?,
        };
        work(self, obs, r * d)?;
        for (k, (env, rec)) in self.batch.envs().iter().zip(&self.records).enumerate() {
            let ep = env.episode();
            let rows = k * r..(k + 1) * r;
            out.reward[rows.clone()].copy_from_slice(ep.rewards());
            out.error_m[rows.clone()].copy_from_slice(ep.formation_errors_m());
            for (o, &l) in out.lost[rows].iter_mut().zip(ep.edges_lost()) {
                *o = i64::from(l);
            }
            out.terminated[k] = rec.terminated;
            out.truncated[k] = rec.truncated;
            out.reals[k] = rec.t_s;
            out.reals[n + k] = rec.formation_error_m;
            out.counts[k] = i64::from(rec.edges_inside);
            out.counts[n + k] = i64::from(rec.edges_lost);
        }
        Ok(())
    }
}

#[pymethods]
impl FormationBatch {
    /// `num_envs` swarms of `task` (its parameters; not its episode) on runs of the scenario
    /// TOML text (the environment's episode scenario), stepped on `threads` threads (None: one
    /// per core).
    #[new]
    #[pyo3(signature = (task, toml_text, origin, num_envs, threads = None))]
    fn new(
        task: &Bound<'_, FormationTask>,
        toml_text: &Bound<'_, PyString>,
        origin: &str,
        num_envs: usize,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        guard("FormationBatch", || {
            let task = task.borrow().task.clone();
            let initial = initial_run(toml_text, origin)?;
            let robots = initial.built().graph.robots();
            let obs_len = Task::obs_len(&initial);
            let batch = Batch::new(task, initial, num_envs).map_err(|e| config_err(&e))?;
            Ok(Self {
                batch,
                threads,
                started: false,
                records: vec![FormationRecord::default(); num_envs],
                robots,
                obs_len,
            })
        })
    }

    /// The number of swarms.
    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.envs().len()
    }

    /// One agent's observation length.
    #[getter]
    fn obs_len(&self) -> usize {
        self.obs_len
    }

    /// Whether each swarm's next step resets it (its episode ended at the last step).
    #[getter]
    fn needs_reset<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v: Vec<bool> = self.batch.envs().iter().map(|e| e.needs_reset()).collect();
        PyArray1::from_vec(py, v)
    }

    /// Resets every swarm, writing the first observations and infos into the arrays (as
    /// `step`; rewards 0, neither end).
    #[allow(clippy::too_many_arguments)]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadwriteArray3<'py, f32>,
        reward: PyReadwriteArray2<'py, f64>,
        error: PyReadwriteArray2<'py, f64>,
        lost: PyReadwriteArray2<'py, i64>,
        terminated: PyReadwriteArray1<'py, bool>,
        truncated: PyReadwriteArray1<'py, bool>,
        reals: PyReadwriteArray2<'py, f64>,
        counts: PyReadwriteArray2<'py, i64>,
    ) -> PyResult<()> {
        guard("FormationBatch.reset", || {
            let arrays = PyOutputs {
                obs,
                reward,
                error,
                lost,
                terminated,
                truncated,
                reals,
                counts,
            };
            self.with_outputs(arrays, |me, obs, d| {
                let (batch, records) = (&mut me.batch, &mut me.records);
                reset_all(py, batch, me.threads, records, obs, d, &|_| ())
            })?;
            self.started = true;
            Ok(())
        })
    }

    /// One vector step: every swarm whose episode ended at the last step is reset, every other
    /// one steps with its rows of `actions` (N, n, 3) (finite; clipped to [-1, 1]); the results
    /// go into the arrays: `obs` (N, n, D) float32, `reward`, `formation_error_m` (N, n),
    /// `edges_lost` (N, n) int64, `terminated`, `truncated` (N,), `reals` (2, N) the infos
    /// `t_s`, `formation_error_m` of the swarm, `counts` (2, N) int64 `edges_inside`,
    /// `edges_lost`.
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray3<'py, f64>,
        obs: PyReadwriteArray3<'py, f32>,
        reward: PyReadwriteArray2<'py, f64>,
        error: PyReadwriteArray2<'py, f64>,
        lost: PyReadwriteArray2<'py, i64>,
        terminated: PyReadwriteArray1<'py, bool>,
        truncated: PyReadwriteArray1<'py, bool>,
        reals: PyReadwriteArray2<'py, f64>,
        counts: PyReadwriteArray2<'py, i64>,
    ) -> PyResult<()> {
        guard("FormationBatch.step", || {
            if !self.started {
                return Err(not_started());
            }
            let (n, r) = (self.batch.envs().len(), self.robots);
            let actions = action_slice(&actions, &[n, r, 3])?;
            finite_actions(py, actions, r)?;
            let arrays = PyOutputs {
                obs,
                reward,
                error,
                lost,
                terminated,
                truncated,
                reals,
                counts,
            };
            self.with_outputs(arrays, |me, obs, d| {
                let action_of = |k: usize| &actions[3 * r * k..3 * r * (k + 1)];
                let (batch, records) = (&mut me.batch, &mut me.records);
                step_all(
                    py,
                    batch,
                    me.threads,
                    &mut me.started,
                    records,
                    obs,
                    d,
                    &action_of,
                    &|_| (),
                )
            })
        })
    }
}
