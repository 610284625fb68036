//! The attack task (`fov/Attack-v0`): `AttackTask`, one environment on a `fov.Sim`'s run, and
//! `AttackBatch`, many environments stepped together.

use super::{
    Common, actions_of, common, config_err, err, initial_run, not_started, reset_all, slice_mut,
    start_env, step_all, step_env,
};
use crate::errors::{self, guard};
use crate::sim::Runner;
use fov_core::faults::FaultTarget;
use fov_sim::env::Task as _;
use fov_sim::env::{AttackBatch as Batch, AttackEpisode, AttackRecord, AttackTask as Task};
use numpy::PyUntypedArrayMethods;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2};
use pyo3::prelude::*;
use pyo3::types::PyString;

/// The info values of a record: `(t_s, robot, min_side_distance_m, edges_inside, edges_lost)`,
/// the robot numbered from 1.
type Info = (f64, usize, f64, u32, u32);

fn info(r: &AttackRecord) -> Info {
    (
        r.t_s,
        r.robot + 1,
        r.min_side_distance_m,
        r.edges_inside,
        r.edges_lost,
    )
}

/// The attack task of one environment and its episode (`fov.gym.FovAttackEnv`), stepped on the
/// run of a `fov.Sim`.
#[pyclass(module = "fov._fov", name = "AttackTask")]
pub struct AttackTask {
    task: Task,
    episode: AttackEpisode,
    robots: usize,
    obs_len: usize,
}

fn target_of(target: &Bound<'_, PyAny>) -> PyResult<FaultTarget> {
    let t = crate::args::choice(target, &["actuator", "sensor"])
        .map_err(|r| r.named(errors::Kind::Fov, "target"))?;
    Ok(if t == "actuator" {
        FaultTarget::Actuator
    } else {
        FaultTarget::Sensor
    })
}

/// The robot number `robot` (from 1) as an index, for `n` robots.
fn robot_index(name: &str, robot: i64, n: usize) -> PyResult<usize> {
    match usize::try_from(robot) {
        Ok(r) if (1..=n).contains(&r) => Ok(r - 1),
        _ => Err(err(format!(
            "{name}: expected a robot number between 1 and {n}, found {robot}"
        ))),
    }
}

#[pymethods]
impl AttackTask {
    /// The task on the run of `sim` (a `fov._fov.Runner`), its arguments as
    /// `fov.gym.FovAttackEnv` takes them (`target` "actuator" or "sensor").
    #[new]
    fn new(
        sim: &Bound<'_, Runner>,
        target: &Bound<'_, PyAny>,
        max_offset: f64,
        substeps: u64,
        max_episode_steps: u64,
        loss_bonus: f64,
    ) -> PyResult<Self> {
        guard("AttackTask", || {
            let task = Task {
                target: target_of(target)?,
                max_offset,
                substeps,
                max_episode_steps,
                loss_bonus,
            };
            let sim = sim.borrow();
            let runner = sim.runner()?;
            task.check(runner).map_err(|e| config_err(&e))?;
            let g = &runner.built().graph;
            Ok(Self {
                episode: task.episode(runner),
                robots: g.robots(),
                obs_len: Task::obs_len(g.robots(), g.edge_count()),
                task,
            })
        })
    }

    /// Starts the episode on robot `robot` (from 1) on `sim`'s run (at t = 0); returns the
    /// observation and the info values `(t_s, robot, min_side_distance_m, edges_inside,
    /// edges_lost)`.
    fn start<'py>(
        &mut self,
        py: Python<'py>,
        sim: &Bound<'py, Runner>,
        robot: i64,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Info)> {
        guard("AttackTask.start", || {
            let robot = robot_index("robot", robot, self.robots)?;
            let (task, episode) = (&self.task, &mut self.episode);
            let (obs, r) = start_env(py, sim, self.obs_len, |runner, obs| {
                task.start(episode, runner, robot, obs)
            })?;
            Ok((obs, info(&r)))
        })
    }

    /// One environment step on `sim`'s run with `action` (2 finite numbers, clipped to
    /// [-1, 1]); returns `(obs, reward, terminated, truncated, info values)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        sim: &Bound<'py, Runner>,
        action: [f64; 2],
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, Info)> {
        guard("AttackTask.step", || {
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

/// The attack task's infos, one column per environment.
struct Infos<'a> {
    /// Rows `t_s`, `min_side_distance_m`.
    reals: &'a mut [f64],
    /// Rows `robot` (from 1), `edges_inside`, `edges_lost`.
    counts: &'a mut [i64],
}

fn write(c: &mut Common<'_>, x: &mut Infos<'_>, i: usize, n: usize, r: &AttackRecord) {
    c.reward[i] = r.reward;
    c.terminated[i] = r.terminated;
    c.truncated[i] = r.truncated;
    x.reals[i] = r.t_s;
    x.reals[n + i] = r.min_side_distance_m;
    x.counts[i] = i64::try_from(r.robot + 1).unwrap_or(i64::MAX);
    x.counts[n + i] = i64::from(r.edges_inside);
    x.counts[2 * n + i] = i64::from(r.edges_lost);
}

fn infos<'a>(
    n: usize,
    reals: &'a mut PyReadwriteArray2<'_, f64>,
    counts: &'a mut PyReadwriteArray2<'_, i64>,
) -> PyResult<Infos<'a>> {
    Ok(Infos {
        reals: slice_mut(reals, "reals", &[2, n])?,
        counts: slice_mut(counts, "counts", &[3, n])?,
    })
}

/// Many environments of the attack task stepped together (`fov.gym.FovAttackVectorEnv`).
#[pyclass(module = "fov._fov", name = "AttackBatch")]
pub struct AttackBatch {
    batch: Batch,
    threads: Option<usize>,
    started: bool,
    records: Vec<AttackRecord>,
    robots: usize,
    obs_len: usize,
}

/// The rows of `robots` (numbers from 1), checked in the rows `read` says are read.
fn robots_of<'a>(
    robots: &'a PyReadonlyArray1<'_, i64>,
    n: usize,
    count: usize,
    read: impl Fn(usize) -> bool,
) -> PyResult<&'a [i64]> {
    if robots.shape() != [n] {
        return Err(err(format!(
            "robots: expected an array of shape ({n},), found {:?}",
            robots.shape()
        )));
    }
    let v = robots
        .as_slice()
        .map_err(|_| err("robots: expected a C-contiguous array"))?;
    for (i, &r) in v.iter().enumerate() {
        if read(i) {
            robot_index(&format!("robots[{i}]"), r, count)?;
        }
    }
    Ok(v)
}

/// The index of robot number `r` of a checked row (a row that is not read may hold anything).
fn index_of(r: i64) -> usize {
    usize::try_from(r.saturating_sub(1)).unwrap_or(0)
}

#[pymethods]
impl AttackBatch {
    /// `num_envs` environments of `task` (its parameters; not its episode) on runs of the
    /// scenario TOML text (the environment's episode scenario), stepped on `threads` threads
    /// (None: one per core).
    #[new]
    #[pyo3(signature = (task, toml_text, origin, num_envs, threads = None))]
    fn new(
        task: &Bound<'_, AttackTask>,
        toml_text: &Bound<'_, PyString>,
        origin: &str,
        num_envs: usize,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        guard("AttackBatch", || {
            let task = task.borrow().task.clone();
            let initial = initial_run(toml_text, origin)?;
            let g = &initial.built().graph;
            let (robots, obs_len) = (g.robots(), Task::obs_len(g.robots(), g.edge_count()));
            let batch = Batch::new(task, initial, num_envs).map_err(|e| config_err(&e))?;
            Ok(Self {
                records: vec![AttackRecord::default(); num_envs],
                batch,
                threads,
                started: false,
                robots,
                obs_len,
            })
        })
    }

    /// The number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.envs().len()
    }

    /// The observation's length.
    #[getter]
    fn obs_len(&self) -> usize {
        self.obs_len
    }

    /// Whether each environment's next step resets it (its episode ended at the last step).
    #[getter]
    fn needs_reset<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v: Vec<bool> = self.batch.envs().iter().map(|e| e.needs_reset()).collect();
        PyArray1::from_vec(py, v)
    }

    /// Resets every environment with its row of `robots` (N,) (robot numbers from 1) attacked,
    /// writing the first observations and infos into the arrays (as `step`; rewards 0, neither
    /// end).
    #[allow(clippy::too_many_arguments)]
    fn reset(
        &mut self,
        py: Python<'_>,
        robots: PyReadonlyArray1<'_, i64>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut reals: PyReadwriteArray2<'_, f64>,
        mut counts: PyReadwriteArray2<'_, i64>,
    ) -> PyResult<()> {
        guard("AttackBatch.reset", || {
            let (n, d) = (self.batch.envs().len(), self.obs_len);
            let robots = robots_of(&robots, n, self.robots, |_| true)?;
            let mut c = common(n, d, &mut obs, &mut reward, &mut terminated, &mut truncated)?;
            let mut x = infos(n, &mut reals, &mut counts)?;
            let start_of = |i: usize| index_of(robots[i]);
            let (batch, records) = (&mut self.batch, &mut self.records);
            reset_all(py, batch, self.threads, records, c.obs, d, &start_of)?;
            for (i, r) in self.records.iter().enumerate() {
                write(&mut c, &mut x, i, n, r);
            }
            self.started = true;
            Ok(())
        })
    }

    /// One vector step: every environment whose episode ended at the last step is reset with
    /// its row of `robots` (N,) attacked (the other rows are not read), every other one steps
    /// with its row of `actions` (N, 2) (finite; clipped to [-1, 1]); the results go into the
    /// arrays: `obs` (N, D) float32, `reward`, `terminated`, `truncated` (N,), `reals` (2, N)
    /// the infos `t_s`, `min_side_distance_m`, `counts` (3, N) int64 `robot`, `edges_inside`,
    /// `edges_lost`.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        robots: PyReadonlyArray1<'_, i64>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut reals: PyReadwriteArray2<'_, f64>,
        mut counts: PyReadwriteArray2<'_, i64>,
    ) -> PyResult<()> {
        guard("AttackBatch.step", || {
            if !self.started {
                return Err(not_started());
            }
            let (n, d) = (self.batch.envs().len(), self.obs_len);
            let actions = actions_of(py, &actions, n, 2)?;
            let envs = self.batch.envs();
            let robots = robots_of(&robots, n, self.robots, |i| envs[i].needs_reset())?;
            let mut c = common(n, d, &mut obs, &mut reward, &mut terminated, &mut truncated)?;
            let mut x = infos(n, &mut reals, &mut counts)?;
            let rows = actions.as_chunks::<2>().0;
            let action_of = |i: usize| &rows[i];
            let start_of = |i: usize| index_of(robots[i]);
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
