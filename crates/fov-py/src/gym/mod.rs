//! The tasks of `fov.gym` over [`fov_sim::env`]: for each task, a class holding one
//! environment's episode stepped on a `fov.Sim`'s run (`fov.gym.FovLeaderEnv`,
//! `fov.gym.FovAttackEnv`), and a batch of environments that one call steps together, in
//! parallel and without the GIL, writing into numpy arrays the caller passes
//! (`fov.gym.FovLeaderVectorEnv`, `fov.gym.FovAttackVectorEnv`). Both call the same
//! per-environment functions of the task, so that they give the same episodes bit for bit.
//!
//! `leader.rs` and `attack.rs` hold the classes of each task; this file what they share: the
//! arrays' checks, one environment's step and the parallel reset and step of a batch.

mod attack;
mod leader;

pub use attack::{AttackBatch, AttackTask};
pub use leader::{LeaderBatch, LeaderTask};

use crate::args::float_text;
use crate::batch::pool;
use crate::errors;
use crate::interruptible::run_interruptible;
use crate::sim::Runner;
use fov_core::error::ConfigError;
use fov_sim::env::{Batch, Task};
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

/// The run at t = 0 of the scenario TOML text, as `fov.Sim(..., record_every=0,
/// keep_rows=False)` makes it and resets it.
pub(crate) fn initial_run(toml_text: &Bound<'_, PyString>, origin: &str) -> PyResult<SimRunner> {
    let text = crate::convert::utf8(toml_text, origin).map_err(crate::scenario_err)?;
    let built = crate::parse_scenario(&text, origin)?
        .build()
        .map_err(crate::scenario_err)?;
    Ok(SimRunner::new(built, &RunOptions::streaming(0)))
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

/// The arrays every step of a batch writes, one row per environment: the observations and the
/// rewards and ends; each task adds its infos.
struct Common<'a> {
    obs: &'a mut [f32],
    reward: &'a mut [f64],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
}

/// The common arrays of `n` environments with observations of length `d`, checked and borrowed.
fn common<'a>(
    n: usize,
    d: usize,
    obs: &'a mut PyReadwriteArray2<'_, f32>,
    reward: &'a mut PyReadwriteArray1<'_, f64>,
    terminated: &'a mut PyReadwriteArray1<'_, bool>,
    truncated: &'a mut PyReadwriteArray1<'_, bool>,
) -> PyResult<Common<'a>> {
    Ok(Common {
        obs: slice_mut(obs, "obs", &[n, d])?,
        reward: slice_mut(reward, "reward", &[n])?,
        terminated: slice_mut(terminated, "terminated", &[n])?,
        truncated: slice_mut(truncated, "truncated", &[n])?,
    })
}

/// The rows of `actions`, (n, width) finite numbers (clipped by the task).
pub(crate) fn actions_of<'a>(
    py: Python<'_>,
    actions: &'a PyReadonlyArray2<'_, f64>,
    n: usize,
    width: usize,
) -> PyResult<&'a [f64]> {
    if actions.shape() != [n, width] {
        return Err(err(format!(
            "actions: expected an array of shape ({n}, {width}), found {:?}",
            actions.shape()
        )));
    }
    let a = actions
        .as_slice()
        .map_err(|_| err("actions: expected a C-contiguous array"))?;
    if let Some(k) = a.iter().position(|v| !v.is_finite()) {
        return Err(err(format!(
            "actions[{}][{}]: expected a finite number, found {}",
            k / width,
            k % width,
            float_text(py, a[k])
        )));
    }
    Ok(a)
}

/// `action` of one environment, finite.
pub(crate) fn check_action(py: Python<'_>, action: &[f64]) -> PyResult<()> {
    match action.iter().position(|a| !a.is_finite()) {
        Some(k) => Err(err(format!(
            "action[{k}]: expected a finite number, found {}",
            float_text(py, action[k])
        ))),
        None => Ok(()),
    }
}

/// One environment step of `task` on `runner` (a `fov.Sim`'s), without the GIL; on a worker
/// thread that Ctrl-C stops when the step is long.
pub(crate) fn step_one<T: Task>(
    py: Python<'_>,
    task: &T,
    episode: &mut T::Episode,
    runner: &mut SimRunner,
    action: &T::Action,
    obs: &mut [f32],
) -> PyResult<T::Record> {
    let r = if task.substeps() > INTERRUPTIBLE_STEPS {
        run_interruptible(py, "gym.step", |interrupt: Interrupt| {
            let stop = || interrupt.requested().is_some();
            task.step_until(episode, runner, action, obs, &stop)
        })?
    } else {
        let never = || false;
        py.detach(|| task.step_until(episode, runner, action, obs, &never))
    }
    .map_err(|e| config_err(&e))?;
    // Cut short only by Ctrl-C, which run_interruptible has raised.
    r.ok_or_else(not_started)
}

/// `start` of a one-environment task class (`LeaderTask`, `AttackTask`) on `sim`'s run:
/// `start(runner, obs)` starts the episode and writes its first observation of `obs_len`
/// numbers, returned as a numpy array with the record.
pub(crate) fn start_env<'py, R>(
    py: Python<'py>,
    sim: &Bound<'py, Runner>,
    obs_len: usize,
    start: impl FnOnce(&SimRunner, &mut [f32]) -> R,
) -> PyResult<(Bound<'py, PyArray1<f32>>, R)> {
    let sim = sim.borrow();
    let mut obs = vec![0.0f32; obs_len];
    let r = start(sim.runner()?, &mut obs);
    Ok((PyArray1::from_vec(py, obs), r))
}

/// `step` of a one-environment task class on `sim`'s run: refused before the episode has
/// `started`, the `action` checked finite, then [`step_one`]; the observation of `obs_len`
/// numbers as a numpy array and the record.
#[allow(clippy::too_many_arguments)]
pub(crate) fn step_env<'py, T: Task<Action = [f64; A]>, const A: usize>(
    py: Python<'py>,
    task: &T,
    episode: &mut T::Episode,
    started: bool,
    sim: &Bound<'py, Runner>,
    action: &[f64; A],
    obs_len: usize,
) -> PyResult<(Bound<'py, PyArray1<f32>>, T::Record)> {
    if !started {
        return Err(not_started());
    }
    check_action(py, action)?;
    let mut sim = sim.borrow_mut();
    let runner = sim.runner_mut()?;
    let mut obs = vec![0.0f32; obs_len];
    let r = step_one(py, task, episode, runner, action, &mut obs)?;
    Ok((PyArray1::from_vec(py, obs), r))
}

/// Runs `work` on `threads` threads (None: rayon's global pool, one per core).
pub(crate) fn on_threads<R: Send>(
    threads: Option<usize>,
    work: impl FnOnce() -> R + Send,
) -> PyResult<R> {
    match threads {
        Some(t) => pool(t).map(|p| p.install(work)).map_err(err),
        None => Ok(work()),
    }
}

/// Resets every environment of `batch` in parallel, environment i from `start_of(i)`; its
/// record into `records[i]`, its observation into row i of `obs` (rows of `d`).
pub(crate) fn reset_all<T: Task>(
    py: Python<'_>,
    batch: &mut Batch<T>,
    threads: Option<usize>,
    records: &mut [T::Record],
    obs: &mut [f32],
    d: usize,
    start_of: &(dyn Fn(usize) -> T::Start + Sync),
) -> PyResult<()> {
    let (task, initial, envs) = batch.split();
    py.detach(|| {
        on_threads(threads, || {
            envs.par_iter_mut()
                .zip(obs.par_chunks_mut(d))
                .zip(records.par_iter_mut())
                .enumerate()
                .for_each(|(i, ((env, o), rec))| {
                    *rec = Batch::reset_env(task, initial, env, start_of(i), o);
                });
        })
    })
}

/// One vector step of `batch` in parallel: environment i steps with `action_of(i)`, or is reset
/// from `start_of(i)` if its episode ended at the last step; records and observations as
/// [`reset_all`]. When the step is cut short (Ctrl-C) or fails, `started` is cleared: the
/// environments are no longer at one step of their episodes.
#[allow(clippy::too_many_arguments)]
pub(crate) fn step_all<'a, T: Task>(
    py: Python<'_>,
    batch: &mut Batch<T>,
    threads: Option<usize>,
    started: &mut bool,
    records: &mut [T::Record],
    obs: &mut [f32],
    d: usize,
    action_of: &(dyn Fn(usize) -> &'a T::Action + Sync),
    start_of: &(dyn Fn(usize) -> T::Start + Sync),
) -> PyResult<()> {
    if !*started {
        return Err(not_started());
    }
    let stepping = batch.envs().iter().filter(|e| !e.needs_reset()).count();
    let work_steps = batch.task().substeps().saturating_mul(stepping as u64);
    let (task, initial, envs) = batch.split();
    let mut work = |stop: &(dyn Fn() -> bool + Sync)| {
        on_threads(threads, || {
            envs.par_iter_mut()
                .zip(obs.par_chunks_mut(d))
                .zip(records.par_iter_mut())
                .enumerate()
                .map(|(i, ((env, o), rec))| {
                    let r =
                        Batch::step_env(task, initial, env, action_of(i), start_of(i), o, stop)?;
                    // Cut short: the whole batch needs a reset.
                    Ok(r.map(|r| *rec = r).is_some())
                })
                .try_reduce(|| true, |a, b| Ok(a && b))
        })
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
    match outcome {
        Ok(Ok(Ok(true))) => Ok(()),
        Ok(Ok(Ok(false))) => {
            *started = false;
            Err(not_started())
        }
        Ok(Ok(Err(e))) => {
            *started = false;
            Err(config_err(&e))
        }
        Ok(Err(e)) => Err(e),
        Err(e) => {
            // Ctrl-C: some environments stepped, others not.
            *started = false;
            Err(e)
        }
    }
}
