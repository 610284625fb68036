//! The formation task of `fov.pettingzoo` over [`fov_sim::agents`]: `FormationTask`, one
//! swarm's episode stepped on a `fov.Sim`'s run (`fov.pettingzoo.parallel_env`), and
//! `FormationBatch`, many swarms that one call steps together, in parallel and without the GIL,
//! writing into numpy arrays the caller passes (`fov.pettingzoo.batched_env`). Both call the
//! same per-swarm functions of [`fov_sim::agents::FormationTask`], so that they give the same
//! episodes bit for bit.

use crate::args::float_text;
use crate::errors::guard;
use crate::gym::{INTERRUPTIBLE_STEPS, config_err, not_started, slice_mut};
use crate::interruptible::run_interruptible;
use crate::sim::{Runner, pool};
use fov_sim::agents::{
    AgentOutputs, FormationBatch as Batch, FormationEpisode, FormationRecord, FormationTask as Task,
};
use fov_sim::interrupt::Interrupt;
use fov_sim::run::{RunOptions, Runner as SimRunner};
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3, PyReadwriteArray1,
    PyReadwriteArray2, PyReadwriteArray3, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyString;
use rayon::prelude::*;

fn err(e: impl std::fmt::Display) -> PyErr {
    crate::errors::fov(e)
}

/// The swarm's info values of a record: `(t_s, edges_inside, edges_lost, formation_error_m)`.
type Info = (f64, u32, u32, f64);

fn info(r: &FormationRecord) -> Info {
    (r.t_s, r.edges_inside, r.edges_lost, r.formation_error_m)
}

/// `actions` as a slice of `rows` × `robots` × 3 finite numbers; the message names the first
/// entry that is not (`actions[k][i][c]`, or `actions[i][c]` for one swarm).
fn finite_actions<'a>(
    py: Python<'_>,
    actions: &'a [f64],
    robots: usize,
    batched: bool,
) -> PyResult<&'a [f64]> {
    if let Some(k) = actions.iter().position(|a| !a.is_finite()) {
        let (env, rest) = (k / (3 * robots), k % (3 * robots));
        let at = if batched {
            format!("actions[{env}][{}][{}]", rest / 3, rest % 3)
        } else {
            format!("actions[{}][{}]", rest / 3, rest % 3)
        };
        return Err(err(format!(
            "{at}: expected a finite number, found {}",
            float_text(py, actions[k])
        )));
    }
    Ok(actions)
}

/// The per-agent outputs of one swarm, freshly allocated.
struct Owned {
    obs: Vec<f32>,
    reward: Vec<f64>,
    error_m: Vec<f64>,
    lost: Vec<u32>,
}

impl Owned {
    fn new(robots: usize, obs_len: usize) -> Self {
        Self {
            obs: vec![0.0; robots * obs_len],
            reward: vec![0.0; robots],
            error_m: vec![0.0; robots],
            lost: vec![0; robots],
        }
    }

    fn view(&mut self) -> AgentOutputs<'_> {
        AgentOutputs {
            obs: &mut self.obs,
            reward: &mut self.reward,
            formation_error_m: &mut self.error_m,
            edges_lost: &mut self.lost,
        }
    }
}

/// `(obs (n, D) float32, reward (n,), formation_error_m (n,), edges_lost (n,) int64)`.
type AgentArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<i64>>,
);

fn arrays<'py>(py: Python<'py>, o: Owned, obs_len: usize) -> PyResult<AgentArrays<'py>> {
    let n = o.reward.len();
    let lost: Vec<i64> = o.lost.iter().map(|&l| i64::from(l)).collect();
    Ok((
        PyArray1::from_vec(py, o.obs).reshape([n, obs_len])?,
        PyArray1::from_vec(py, o.reward),
        PyArray1::from_vec(py, o.error_m),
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
            let mut o = Owned::new(self.robots, self.obs_len);
            let r = self
                .task
                .start(&mut self.episode, sim.runner()?, &mut o.view());
            Ok((arrays(py, o, self.obs_len)?, info(&r)))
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
            if actions.shape() != [n, 3] {
                return Err(err(format!(
                    "actions: expected an array of shape ({n}, 3), found {:?}",
                    actions.shape()
                )));
            }
            let actions = actions
                .as_slice()
                .map_err(|_| err("actions: expected a C-contiguous array"))?;
            let actions = finite_actions(py, actions, n, false)?;
            let mut sim = sim.borrow_mut();
            let runner = sim.runner_mut()?;
            let mut o = Owned::new(n, self.obs_len);
            let (task, episode) = (&self.task, &mut self.episode);
            let r = {
                let mut out = o.view();
                if task.substeps > INTERRUPTIBLE_STEPS {
                    run_interruptible(py, "pettingzoo.step", |interrupt: Interrupt| {
                        let stop = || interrupt.requested().is_some();
                        task.step_until(episode, runner, actions, &mut out, &stop)
                    })?
                } else {
                    let never = || false;
                    py.detach(|| task.step_until(episode, runner, actions, &mut out, &never))
                }
            }
            .map_err(|e| config_err(&e))?;
            let r = r.ok_or_else(not_started)?;
            Ok((
                arrays(py, o, self.obs_len)?,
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

/// The arrays of a batched step from Python, checked and borrowed.
struct Outputs<'a> {
    obs: &'a mut [f32],
    reward: &'a mut [f64],
    error_m: &'a mut [f64],
    lost: &'a mut [i64],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    /// Rows `t_s`, `formation_error_m`.
    reals: &'a mut [f64],
    /// Rows `edges_inside`, `edges_lost`.
    counts: &'a mut [i64],
}

/// The per-swarm scratch of a batched step: its agents' outputs before they are copied.
#[derive(Clone)]
struct Scratch {
    reward: Vec<f64>,
    error_m: Vec<f64>,
    lost: Vec<u32>,
    record: FormationRecord,
}

/// Many swarms of the formation task stepped together (`fov.pettingzoo.batched_env`).
#[pyclass(module = "fov._fov", name = "FormationBatch")]
pub struct FormationBatch {
    batch: Batch,
    threads: Option<usize>,
    started: bool,
    scratch: Vec<Scratch>,
    robots: usize,
    obs_len: usize,
}

/// Borrows the output arrays with their shapes checked: `obs` (N, n, D), `reward`, `error`
/// (N, n), `lost` (N, n) int64, `terminated`, `truncated` (N,), `reals` (2, N), `counts`
/// (2, N) int64.
#[allow(clippy::too_many_arguments)]
fn outputs<'a>(
    envs: usize,
    robots: usize,
    d: usize,
    obs: &'a mut PyReadwriteArray3<'_, f32>,
    reward: &'a mut PyReadwriteArray2<'_, f64>,
    error: &'a mut PyReadwriteArray2<'_, f64>,
    lost: &'a mut PyReadwriteArray2<'_, i64>,
    terminated: &'a mut PyReadwriteArray1<'_, bool>,
    truncated: &'a mut PyReadwriteArray1<'_, bool>,
    reals: &'a mut PyReadwriteArray2<'_, f64>,
    counts: &'a mut PyReadwriteArray2<'_, i64>,
) -> PyResult<Outputs<'a>> {
    Ok(Outputs {
        obs: slice_mut(obs, "obs", &[envs, robots, d])?,
        reward: slice_mut(reward, "reward", &[envs, robots])?,
        error_m: slice_mut(error, "formation_error_m", &[envs, robots])?,
        lost: slice_mut(lost, "edges_lost", &[envs, robots])?,
        terminated: slice_mut(terminated, "terminated", &[envs])?,
        truncated: slice_mut(truncated, "truncated", &[envs])?,
        reals: slice_mut(reals, "reals", &[2, envs])?,
        counts: slice_mut(counts, "counts", &[2, envs])?,
    })
}

impl FormationBatch {
    fn count(&self) -> usize {
        self.batch.envs().len()
    }

    /// Copies every swarm's scratch (its agents' rewards, errors, lost edges and its record)
    /// into the caller's arrays.
    fn copy_out(&self, out: &mut Outputs<'_>) {
        let (n, r) = (self.count(), self.robots);
        for (k, s) in self.scratch.iter().enumerate() {
            out.reward[k * r..(k + 1) * r].copy_from_slice(&s.reward);
            out.error_m[k * r..(k + 1) * r].copy_from_slice(&s.error_m);
            for (o, &l) in out.lost[k * r..(k + 1) * r].iter_mut().zip(&s.lost) {
                *o = i64::from(l);
            }
            out.terminated[k] = s.record.terminated;
            out.truncated[k] = s.record.truncated;
            out.reals[k] = s.record.t_s;
            out.reals[n + k] = s.record.formation_error_m;
            out.counts[k] = i64::from(s.record.edges_inside);
            out.counts[n + k] = i64::from(s.record.edges_lost);
        }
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
            let text = crate::convert::utf8(toml_text, origin).map_err(crate::scenario_err)?;
            let built = crate::parse_scenario(&text, origin)?
                .build()
                .map_err(crate::scenario_err)?;
            let opts = RunOptions::streaming(0);
            let initial = SimRunner::new(built, &opts);
            let robots = initial.built().graph.robots();
            let obs_len = Task::obs_len(&initial);
            let batch = Batch::new(task, initial, num_envs).map_err(|e| config_err(&e))?;
            let scratch = Scratch {
                reward: vec![0.0; robots],
                error_m: vec![0.0; robots],
                lost: vec![0; robots],
                record: FormationRecord::default(),
            };
            Ok(Self {
                batch,
                threads,
                started: false,
                scratch: vec![scratch; num_envs],
                robots,
                obs_len,
            })
        })
    }

    /// The number of swarms.
    #[getter]
    fn num_envs(&self) -> usize {
        self.count()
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
    fn reset(
        &mut self,
        py: Python<'_>,
        mut obs: PyReadwriteArray3<'_, f32>,
        mut reward: PyReadwriteArray2<'_, f64>,
        mut error: PyReadwriteArray2<'_, f64>,
        mut lost: PyReadwriteArray2<'_, i64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut reals: PyReadwriteArray2<'_, f64>,
        mut counts: PyReadwriteArray2<'_, i64>,
    ) -> PyResult<()> {
        guard("FormationBatch.reset", || {
            let (n, r, d) = (self.count(), self.robots, self.obs_len);
            let mut out = outputs(
                n,
                r,
                d,
                &mut obs,
                &mut reward,
                &mut error,
                &mut lost,
                &mut terminated,
                &mut truncated,
                &mut reals,
                &mut counts,
            )?;
            let threads = self.threads;
            let (task, initial, envs) = self.batch.split();
            let scratch = &mut self.scratch;
            let obs_rows = &mut *out.obs;
            let mut work = || {
                envs.par_iter_mut()
                    .zip(obs_rows.par_chunks_mut(r * d))
                    .zip(scratch.par_iter_mut())
                    .for_each(|((env, o), s)| {
                        let mut view = AgentOutputs {
                            obs: o,
                            reward: &mut s.reward,
                            formation_error_m: &mut s.error_m,
                            edges_lost: &mut s.lost,
                        };
                        s.record = Batch::reset_env(task, initial, env, &mut view);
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
            self.copy_out(&mut out);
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
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray3<'_, f64>,
        mut obs: PyReadwriteArray3<'_, f32>,
        mut reward: PyReadwriteArray2<'_, f64>,
        mut error: PyReadwriteArray2<'_, f64>,
        mut lost: PyReadwriteArray2<'_, i64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut reals: PyReadwriteArray2<'_, f64>,
        mut counts: PyReadwriteArray2<'_, i64>,
    ) -> PyResult<()> {
        guard("FormationBatch.step", || {
            if !self.started {
                return Err(not_started());
            }
            let (n, r, d) = (self.count(), self.robots, self.obs_len);
            if actions.shape() != [n, r, 3] {
                return Err(err(format!(
                    "actions: expected an array of shape ({n}, {r}, 3), found {:?}",
                    actions.shape()
                )));
            }
            let actions = actions
                .as_slice()
                .map_err(|_| err("actions: expected a C-contiguous array"))?;
            let actions = finite_actions(py, actions, r, true)?;
            let mut out = outputs(
                n,
                r,
                d,
                &mut obs,
                &mut reward,
                &mut error,
                &mut lost,
                &mut terminated,
                &mut truncated,
                &mut reals,
                &mut counts,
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
            let scratch = &mut self.scratch;
            let obs_rows = &mut *out.obs;
            let mut work = |stop: &(dyn Fn() -> bool + Sync)| {
                let mut run = || {
                    envs.par_iter_mut()
                        .zip(obs_rows.par_chunks_mut(r * d))
                        .zip(scratch.par_iter_mut())
                        .zip(actions.par_chunks(3 * r))
                        .map(|(((env, o), s), a)| {
                            let mut view = AgentOutputs {
                                obs: o,
                                reward: &mut s.reward,
                                formation_error_m: &mut s.error_m,
                                edges_lost: &mut s.lost,
                            };
                            let rec = Batch::step_env(task, initial, env, a, &mut view, stop)?;
                            Ok(rec.map(|rec| s.record = rec).is_some())
                        })
                        .try_reduce(|| true, |a, b| Ok(a && b))
                };
                match threads {
                    Some(t) => pool(t).map(|p| p.install(run)),
                    None => Ok(run()),
                }
            };
            let outcome = if work_steps > INTERRUPTIBLE_STEPS {
                run_interruptible(py, "pettingzoo.step", |interrupt: Interrupt| {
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
                    self.started = false;
                    return Err(e);
                }
            };
            if !complete {
                self.started = false;
                return Err(not_started());
            }
            self.copy_out(&mut out);
            Ok(())
        })
    }
}
