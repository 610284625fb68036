//! Runs stepped on demand (`fov.Sim`, the Gymnasium environments) over the same
//! [`fov_sim::run::Runner`] that `fov.simulate` drives to the horizon (batches of them are
//! advanced in parallel by [`crate::batch`]).
//!
//! Arrays cross the boundary as numpy arrays that own the Rust buffers they were built from:
//! the recorded series are handed over without a copy, the current state is gathered from the
//! swarm once (one copy) per read.

use crate::args::{self, Count, Flag, NonNegative, Vector, arg, arg_expecting};
use crate::errors::{self, guard};
use crate::interruptible::run_interruptible;
use fov_core::error::ConfigError;
use fov_core::faults::{Axes, CameraEffect, CameraFault, Fault, FaultTarget, Signal};
use fov_core::swarm::Sensing;
use fov_core::swarm::{LeaderMotion, Swarm};
use fov_sim::interrupt::Interrupt;
use fov_sim::log::{LiveOptions, LiveSink};
use fov_sim::run::{RowSink, RunOptions, Runner as SimRunner, Trajectory};
use fov_sim::scenario::Built;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::time::{Duration, Instant};

/// Steps advanced between two looks at the interrupt flag (the run loop itself only polls the
/// flag it was built with, which a step-by-step run does not have).
const CHUNK: u64 = 256;

pub(crate) fn err(e: impl std::fmt::Display) -> PyErr {
    errors::fov(e)
}

/// The recorded series as numpy arrays that take over the trajectory's buffers (no copy).
pub fn trajectory_arrays<'py>(py: Python<'py>, tr: Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let (t, n, m) = (tr.len(), tr.robots, tr.edges);
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_vec(py, tr.t_s))?;
    d.set_item("pose", PyArray1::from_vec(py, tr.pose).reshape([t, n, 3])?)?;
    d.set_item(
        "pose_estimate",
        PyArray1::from_vec(py, tr.estimate).reshape([t, n, 2])?,
    )?;
    d.set_item(
        "measured",
        PyArray1::from_vec(py, tr.measured).reshape([t, n, 2])?,
    )?;
    d.set_item(
        "e_tilde",
        PyArray1::from_vec(py, tr.e_tilde).reshape([t, n, 2])?,
    )?;
    d.set_item("gains", PyArray1::from_vec(py, tr.gains).reshape([t, m])?)?;
    d.set_item("cost", PyArray1::from_vec(py, tr.cost).reshape([t, n])?)?;
    d.set_item("active", PyArray1::from_vec(py, tr.active).reshape([t, m])?)?;
    d.set_item("lyapunov", PyArray1::from_vec(py, tr.lyapunov))?;
    Ok(d)
}

/// Advances `runner` by up to `n` steps in chunks, stopping early when `interrupt` is raised;
/// the recorded rows go to the live view, if there is one.
pub(crate) fn advance_chunked(
    runner: &mut SimRunner,
    n: u64,
    interrupt: &Interrupt,
    mut live: Option<&mut LiveSink>,
) -> Result<u64, String> {
    if let Some(l) = live.as_deref_mut() {
        // Its pacing ends early on Ctrl-C too.
        l.set_interrupt(Some(interrupt.clone()));
    }
    let mut taken = 0;
    let mut out = Ok(());
    while taken < n && interrupt.requested().is_none() {
        let want = CHUNK.min(n - taken);
        let got = match live.as_deref_mut() {
            Some(l) => runner.advance(want, &mut [l as &mut dyn RowSink]),
            // No sink: only keeping the rows can fail (memory).
            None => runner.advance(want, &mut []),
        };
        match got {
            Ok(got) => {
                taken += got;
                if got < want {
                    break;
                }
            }
            Err(e) => {
                out = Err(e.to_string());
                break;
            }
        }
    }
    if let Some(l) = live {
        l.set_interrupt(None);
    }
    out.map(|()| taken)
}

/// A configuration error of an input set in Python, naming the Python argument: the last
/// component of the field (`vx_mps` of `leaders[0].vx_mps`) renamed by `rename`.
fn input_err(e: &ConfigError, rename: &[(&str, &str)]) -> PyErr {
    let last = e.field.rsplit('.').next().unwrap_or(&e.field);
    let field = rename
        .iter()
        .find(|(from, _)| *from == last)
        .map_or(last, |(_, to)| to);
    err(format!(
        "{field}: expected {}, found {}",
        e.expected, e.found
    ))
}

/// The `offset` argument of a fault, `[dx, dy]`.
fn offset_arg(offset: &Bound<'_, PyAny>) -> PyResult<[f64; 2]> {
    arg_expecting::<Vector<2>>(offset, "offset", "[dx, dy] (2 finite numbers)").map(|v| v.0)
}

/// A run in progress, stepped on demand (wrapped by `fov.Sim`).
#[pyclass(module = "fov._fov", name = "Runner")]
pub struct Runner {
    built: Built,
    opts: RunOptions,
    /// `None` while a batch holds it (on a worker thread, the GIL released).
    pub(crate) inner: Option<SimRunner>,
    /// The swarm at the current state with its monitor evaluated there (cached per state).
    pub(crate) view: Option<Swarm>,
    /// The live view, fed the recorded rows as the run is stepped.
    pub(crate) live: Option<LiveSink>,
}

impl Runner {
    pub(crate) fn runner(&self) -> PyResult<&SimRunner> {
        self.inner.as_ref().ok_or_else(busy)
    }

    pub(crate) fn runner_mut(&mut self) -> PyResult<&mut SimRunner> {
        self.view = None;
        self.inner.as_mut().ok_or_else(busy)
    }

    /// The swarm with its monitor evaluated at the current state (a clone: evaluating the real
    /// swarm could change what the next step computes in MATLAB-compatible modes).
    fn view(&mut self) -> PyResult<&Swarm> {
        if self.view.is_none() {
            let mut s = self.runner()?.swarm().clone();
            // A diverged state keeps the monitor of its last step.
            let _ = s.evaluate_monitor();
            self.view = Some(s);
        }
        Ok(self.view.as_ref().expect("just set"))
    }

    fn swarm(&self) -> PyResult<&Swarm> {
        Ok(self.runner()?.swarm())
    }

    /// Refuses what `setter` would set when no step is left (the horizon, or a stop): it could
    /// never act, and [`Runner::reset`] drops it.
    fn require_steps_left(&self, setter: &str) -> PyResult<()> {
        let runner = self.runner()?;
        if runner.steps_left() > 0 {
            return Ok(());
        }
        let t_s = runner.swarm().t_s();
        let why = match runner.stopped() {
            Some(s) => format!("the run stopped at t = {} s", s.t_s),
            None => format!("the run is at its horizon, t = {t_s} s"),
        };
        Err(err(format!(
            "{setter}: {why}, so no step is left for it to act in; call reset() and set it then"
        )))
    }

    /// Why a sensor fault on robot `index` would reach nothing in the closed loop, if it would
    /// not: its measured position p̂ is read by the detector's residuals, by the law in
    /// absolute sensing (directly, or through the observer's p̄) at the ends of its desired
    /// edges, and by nothing else (relative sensing reads the body-frame measurements alone).
    fn sensor_fault_unread(&self, index: usize) -> Option<String> {
        let cfg = &self.built.config;
        if cfg.detector.is_some() {
            return None;
        }
        let robot = index + 1;
        if cfg.sensing == Sensing::Relative {
            return Some(format!(
                "Sim.set_fault: a sensor fault on robot {robot} changes only its measured position (Sim.measured) and the observer's estimate: with sensing.model = \"relative\" and no [detector], the law reads the body-frame measurements alone"
            ));
        }
        let graph = &self.built.graph;
        let touches = graph.out_edges(index).len() + graph.in_edges(index).len();
        (touches == 0).then(|| {
            format!(
                "Sim.set_fault: robot {robot} is at neither end of a desired edge and there is no [detector]: a sensor fault on it changes only Sim.measured"
            )
        })
    }

    fn per_robot<'py, const D: usize>(
        &self,
        py: Python<'py>,
        f: impl Fn(&Swarm, usize) -> [f64; D],
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.swarm()?;
        let n = s.graph().robots();
        let mut v = Vec::with_capacity(n * D);
        for i in 0..n {
            v.extend_from_slice(&f(s, i));
        }
        Ok(PyArray1::from_vec(py, v).reshape([n, D])?.into_any())
    }
}

pub(crate) fn busy() -> PyErr {
    err("this Sim is being stepped by another thread (fov.gym's vector step holds it)")
}

#[pymethods]
impl Runner {
    /// A run of the scenario TOML text at t = 0; `record_every` as in `simulate` (0 records
    /// nothing), `keep_rows` keeps the recorded rows for `record`.
    #[new]
    fn new(
        toml_text: &Bound<'_, PyString>,
        origin: &str,
        record_every: &Bound<'_, PyAny>,
        keep_rows: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        guard("Sim", || {
            let record_every = arg::<Count>(record_every, "record_every")?.0;
            let keep_rows = arg::<Flag>(keep_rows, "keep_rows")?.0;
            let text = crate::convert::utf8(toml_text, origin).map_err(crate::scenario_err)?;
            let sc = crate::parse_scenario(&text, origin)?;
            let built = sc.build().map_err(crate::scenario_err)?;
            let opts = RunOptions {
                record_every,
                keep_rows,
                interrupt: None,
            };
            Ok(Self {
                inner: Some(SimRunner::new(built.clone(), &opts)),
                built,
                opts,
                view: None,
                live: None,
            })
        })
    }

    /// Takes up to `n` steps (fewer at the horizon or after a stop) without the GIL; returns the
    /// number taken. Ctrl-C stops within a few hundred steps and raises `KeyboardInterrupt`,
    /// the run staying usable where it stopped.
    fn advance(&mut self, py: Python<'_>, n: &Bound<'_, PyAny>) -> PyResult<u64> {
        guard("Sim.step", || {
            let n = arg::<Count>(n, "n")?.0;
            self.view = None;
            let runner = self.inner.as_mut().ok_or_else(busy)?;
            let live = self.live.as_mut();
            run_interruptible(py, "Sim.step", |interrupt| {
                advance_chunked(runner, n, &interrupt, live)
            })?
            .map_err(err)
        })
    }

    /// Back to t = 0 with the scenario's own leader motions and faults.
    fn reset(&mut self) -> PyResult<()> {
        guard("Sim.reset", || {
            if self.inner.is_none() {
                return Err(busy());
            }
            self.inner = Some(SimRunner::new(self.built.clone(), &self.opts));
            self.view = None;
            if let Some(l) = &mut self.live {
                // The viewers drop the old run's messages.
                l.new_session();
            }
            Ok(())
        })
    }

    /// Current time (s).
    #[getter]
    fn t(&self) -> PyResult<f64> {
        Ok(self.swarm()?.t_s())
    }

    /// Steps taken.
    #[getter]
    fn steps_taken(&self) -> PyResult<u64> {
        Ok(self.runner()?.steps_taken())
    }

    /// Steps left to the horizon (0 after a stop).
    #[getter]
    fn steps_left(&self) -> PyResult<u64> {
        Ok(self.runner()?.steps_left())
    }

    /// Step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.built.config.dt_s
    }

    /// `(t_s, reason)` when the run stopped early (a diverged state), else None.
    #[getter]
    fn stopped(&self) -> PyResult<Option<(f64, String)>> {
        Ok(self.runner()?.stopped().map(|s| (s.t_s, s.reason.clone())))
    }

    /// Desired edges `(i, j)`, robot numbers, in the order of every per-edge array.
    #[getter]
    fn edges(&self) -> Vec<(usize, usize)> {
        self.built
            .graph
            .edges()
            .iter()
            .map(|e| (e.tail + 1, e.head + 1))
            .collect()
    }

    /// Robot numbers of the leaders.
    #[getter]
    fn leaders(&self) -> Vec<usize> {
        self.built
            .config
            .leaders
            .iter()
            .map(|l| l.robot + 1)
            .collect()
    }

    /// The scenario's warnings (`code`, `text`): its parts that cannot act in this run, as
    /// `fov run` prints them and its summary lists them.
    #[getter]
    fn warnings(&self) -> Vec<(&'static str, String)> {
        self.built
            .warnings
            .iter()
            .map(|w| (w.code, w.text.clone()))
            .collect()
    }

    /// The leader robot number `value` (None: the first leader), one of the scenario's leaders.
    #[pyo3(signature = (value = None))]
    fn leader_number(&self, value: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
        let leaders = self.leaders();
        let Some(&first) = leaders.first() else {
            return Err(err(
                "scenario: expected a scenario with a leader, found none",
            ));
        };
        let Some(v) = value.filter(|v| !v.is_none()) else {
            return Ok(first);
        };
        match args::integer(v) {
            Some((k, _)) if leaders.iter().any(|&l| i128::try_from(l) == Ok(k)) => {
                Ok(usize::try_from(k).unwrap_or(first))
            }
            _ => {
                let listed: Vec<String> = leaders.iter().map(ToString::to_string).collect();
                Err(err(format!(
                    "leader: expected one of the scenario's leaders [{}], found {}",
                    listed.join(", "),
                    args::repr(v)
                )))
            }
        }
    }

    /// FOV range (m) and half-aperture (rad).
    #[getter]
    fn fov(&self) -> (f64, f64) {
        let f = &self.built.config.potentials.fov;
        (f.range_m(), f.half_aperture_rad())
    }

    /// FOV triangles (n, 3, 2) at the true poses: apex, then the two far corners (m).
    #[getter]
    fn triangles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let s = self.swarm()?;
        let fov = &self.built.config.potentials.fov;
        let n = s.graph().robots();
        let mut v = Vec::with_capacity(n * 6);
        for i in 0..n {
            let p = s.pose(i);
            for c in fov.vertices(&p.xy(), p.z) {
                v.extend_from_slice(&[c.x, c.y]);
            }
        }
        Ok(PyArray1::from_vec(py, v).reshape([n, 3, 2])?.into_any())
    }

    /// True poses (n, 3): x, y (m), θ (rad).
    #[getter]
    fn pose<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.per_robot(py, |s, i| {
            let p = s.pose(i);
            [p.x, p.y, p.z]
        })
    }

    /// Estimated positions p̄ (n, 2) (the measurements without observer).
    #[getter]
    fn pose_estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.per_robot(py, |s, i| {
            let p = s.estimate(i);
            [p.x, p.y]
        })
    }

    /// Measured positions p̂ (n, 2).
    #[getter]
    fn measured<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.per_robot(py, |s, i| {
            let p = s.measured(i);
            [p.x, p.y]
        })
    }

    /// Observer residuals ẽ (n, 2).
    #[getter]
    fn e_tilde<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.per_robot(py, |s, i| {
            let p = s.e_tilde(i);
            [p.x, p.y]
        })
    }

    /// Gains k_e (E,).
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let s = self.swarm()?;
        let v = (0..s.graph().edge_count()).map(|e| s.gain(e)).collect();
        Ok(PyArray1::from_vec(py, v))
    }

    /// Desired edges inside their FOV by true positions (E,).
    #[getter]
    fn inside<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        Ok(PyArray1::from_slice(py, self.swarm()?.inside()))
    }

    /// Edges acting in the law at the current state (E,).
    #[getter]
    fn acting<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        Ok(PyArray1::from_slice(py, self.view()?.acting()))
    }

    /// Per-robot model-fit costs F_i at the current state (n,).
    #[getter]
    fn cost<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(py, self.view()?.cost_by_robot()))
    }

    /// The Lyapunov monitor at the current state, as a dict of floats.
    #[getter]
    fn monitor<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = *self.view()?.monitor();
        let d = PyDict::new(py);
        d.set_item("t_s", m.t_s)?;
        d.set_item("v", m.v)?;
        d.set_item("v_dot", m.v_dot)?;
        d.set_item("p_ext", m.p_ext)?;
        d.set_item("dissipation", m.dissipation)?;
        d.set_item("cost_f", m.cost_f)?;
        d.set_item("cost_f_reducible", m.cost_f_reducible)?;
        d.set_item("cancellation_residual", m.cancellation_residual)?;
        d.set_item("w_clamped", m.w_clamped)?;
        d.set_item("min_side_distance_m", m.min_side_distance_m)?;
        d.set_item("max_e_tilde_m", m.max_e_tilde_m)?;
        d.set_item("max_estimate_error_m", m.max_estimate_error_m)?;
        Ok(d)
    }

    /// Sets the world-frame `velocity` `[vx, vy, yaw_rate]` (m/s, m/s, rad/s) of leader `robot`
    /// (numbered from 1) for the next steps.
    fn set_leader_input(
        &mut self,
        robot: &Bound<'_, PyAny>,
        velocity: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        guard("Sim.set_leader_input", || {
            let index = args::robot(robot, "robot", self.built.graph.robots())?;
            self.require_steps_left("Sim.set_leader_input")?;
            let Vector([vx_mps, vy_mps, yaw_rate_rps]) = arg_expecting::<Vector<3>>(
                velocity,
                "velocity",
                "[vx, vy, yaw_rate] (3 finite numbers)",
            )?;
            let motion = LeaderMotion::Velocity {
                vx_mps,
                vy_mps,
                yaw_rate_rps,
            };
            self.runner_mut()?
                .swarm_mut()
                .set_leader_motion(index, motion)
                .map_err(|e| {
                    input_err(
                        &e,
                        &[
                            ("vx_mps", "velocity[0]"),
                            ("vy_mps", "velocity[1]"),
                            ("yaw_rate_rps", "velocity[2]"),
                        ],
                    )
                })
        })
    }

    /// Sets a constant additive fault `offset` `[dx, dy]` on robot `robot` (numbered from 1)
    /// from now on, replacing the one set before this way: `target` is "actuator" (m/s on the
    /// planar velocity) or "sensor" (m on the measured position). (0, 0) removes it. The
    /// scenario's own faults stay.
    fn set_fault(
        &mut self,
        robot: &Bound<'_, PyAny>,
        offset: &Bound<'_, PyAny>,
        target: &Bound<'_, PyAny>,
    ) -> PyResult<Option<String>> {
        guard("Sim.set_fault", || {
            let index = args::robot(robot, "robot", self.built.graph.robots())?;
            let [dx, dy] = offset_arg(offset)?;
            let target = match args::choice(target, &["actuator", "sensor"])
                .map_err(|r| r.named(errors::Kind::Fov, "target"))?
                .as_str()
            {
                "actuator" => FaultTarget::Actuator,
                _ => FaultTarget::Sensor,
            };
            self.require_steps_left("Sim.set_fault")?;
            let start_s = self.swarm()?.t_s();
            let attack: Vec<Fault> = [(Axes::X, dx), (Axes::Y, dy)]
                .into_iter()
                .filter(|&(_, v)| v != 0.0)
                .map(|(axes, value)| Fault {
                    target,
                    robot: index,
                    axes,
                    signal: Signal::Constant { value },
                    start_s,
                    end_s: f64::INFINITY,
                })
                .collect();
            let mut faults = self.built.config.faults.clone();
            faults.extend_from_slice(&attack);
            self.runner_mut()?
                .swarm_mut()
                .set_faults(faults)
                .map_err(|e| input_err(&e, &[("value", "offset")]))?;
            let unread = (target == FaultTarget::Sensor && !attack.is_empty())
                .then(|| self.sensor_fault_unread(index))
                .flatten();
            Ok(unread)
        })
    }

    /// Sets a fault on robot i's FOV measurement of robot j, `edge = (i, j)` (numbers from 1; a
    /// desired edge) from now on, replacing the one set before this way: a constant body-frame
    /// `offset` `[dx, dy]` (dx forward, dy left, m) or, with `dropout`, no measurement at all.
    /// (0, 0) without dropout removes it. The scenario's own camera faults stay.
    fn set_camera_fault(
        &mut self,
        edge: &Bound<'_, PyAny>,
        offset: &Bound<'_, PyAny>,
        dropout: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        guard("Sim.set_camera_fault", || {
            let n = self.built.graph.robots();
            let (pair, (i, j)) = args::edge(edge, "edge", n)?;
            let [dx, dy] = offset_arg(offset)?;
            let dropout = arg::<Flag>(dropout, "dropout")?.0;
            if self.built.graph.edge_index(i, j).is_none() {
                return Err(err(format!(
                    "edge: expected a desired edge (robot i sees robot j), found ({}, {})",
                    pair.0.text(),
                    pair.1.text()
                )));
            }
            let cfg = &self.built.config;
            if cfg.sensing != Sensing::Relative && cfg.detector.is_none() {
                return Err(err(format!(
                    "Sim.set_camera_fault: nothing reads robot {}'s camera here (absolute sensing and no [detector]), so a fault on it has no effect; use sensing.model = \"relative\" or add a [detector]",
                    i + 1
                )));
            }
            self.require_steps_left("Sim.set_camera_fault")?;
            let start_s = self.swarm()?.t_s();
            let mut attack = Vec::new();
            let fault = |axes, effect| CameraFault {
                tail: i,
                head: j,
                axes,
                effect,
                start_s,
                end_s: f64::INFINITY,
            };
            if dropout {
                attack.push(fault(Axes::Both, CameraEffect::Dropout));
            }
            for (axes, value) in [(Axes::X, dx), (Axes::Y, dy)] {
                if value != 0.0 {
                    attack.push(fault(
                        axes,
                        CameraEffect::Offset(Signal::Constant { value }),
                    ));
                }
            }
            let mut faults = self.built.config.camera_faults.clone();
            faults.extend_from_slice(&attack);
            self.runner_mut()?
                .swarm_mut()
                .set_camera_faults(faults)
                .map_err(|e| input_err(&e, &[("value", "offset")]))?;
            Ok(())
        })
    }

    /// The run so far as `simulate` returns it: (summary JSON, dict of arrays), with the current
    /// state as the final row. The run goes on.
    fn record<'py>(&self, py: Python<'py>) -> PyResult<(String, Bound<'py, PyDict>)> {
        guard("Sim.record", || {
            let runner = self.runner()?.clone();
            let result = py
                .detach(|| runner.finish(&mut []))
                .map_err(|e| err(format!("internal: a run without outputs failed: {e}")))?;
            let summary = serde_json::to_string(&result.summary).map_err(err)?;
            Ok((summary, trajectory_arrays(py, result.trajectory)?))
        })
    }

    /// Starts serving the live view on 127.0.0.1:`port` (0: a free one), replacing a live view
    /// already served, then waits up to `wait_s` seconds for a viewer to subscribe (Ctrl-C ends
    /// the wait); returns its `ws://` URL.
    fn start_live(
        &mut self,
        py: Python<'_>,
        port: &Bound<'_, PyAny>,
        realtime: &Bound<'_, PyAny>,
        rate_hz: &Bound<'_, PyAny>,
        wait_s: &Bound<'_, PyAny>,
    ) -> PyResult<String> {
        guard("Sim.live", || {
            let port = args::bounded(port, 0, u64::from(u16::MAX))
                .map_err(|r| {
                    r.expecting("an integer between 0 and 65535 (0: any free port)")
                        .named(errors::Kind::Fov, "port")
                })
                .map(|p| u16::try_from(p).unwrap_or(u16::MAX))?;
            let rate_hz = arg_expecting::<NonNegative>(
                rate_hz,
                "rate_hz",
                "a finite number >= 0 (0: every recorded row)",
            )?
            .0;
            let wait_s = arg::<NonNegative>(wait_s, "wait_s")?.0;
            let realtime = arg::<Flag>(realtime, "realtime")?.0;
            if self.opts.record_every == 0 {
                return Err(err(
                    "record_every: expected at least 1 for a live view (it streams the recorded rows), found 0",
                ));
            }
            if self.inner.is_none() {
                return Err(busy());
            }
            if let Some(mut old) = self.live.take() {
                py.detach(|| old.shutdown(std::time::Duration::ZERO));
            }
            let opts = LiveOptions {
                port,
                realtime,
                rate_hz,
            };
            let built = &self.built;
            let sink = py
                .detach(|| LiveSink::start(built, &opts))
                .map_err(|e| match e {
                    fov_sim::log::LiveError::Bind { .. } => {
                        err(format!("port: {e} (port=0 picks a free one)"))
                    }
                    other => err(other),
                })?;
            let url = sink.url();
            let sink = self.live.insert(sink);
            wait_while(py, wait_s, || !sink.subscribed())?;
            Ok(url)
        })
    }

    /// Stops the live view (if any), after up to `grace_s` seconds while a viewer is still
    /// connected (so that it receives what is queued).
    fn stop_live(&mut self, py: Python<'_>, grace_s: &Bound<'_, PyAny>) -> PyResult<()> {
        guard("Sim.stop_live", || {
            let grace_s = arg::<NonNegative>(grace_s, "grace_s")?.0;
            if let Some(l) = &self.live {
                wait_while(py, grace_s, || l.clients() > 0)?;
            }
            if let Some(mut l) = self.live.take() {
                py.detach(|| l.shutdown(std::time::Duration::ZERO));
            }
            Ok(())
        })
    }

    /// The live view's `ws://` URL, or None.
    #[getter]
    fn live_url(&self) -> Option<String> {
        self.live.as_ref().map(LiveSink::url)
    }

    /// Whether a viewer is subscribed to a live topic.
    #[getter]
    fn live_subscribed(&self) -> bool {
        self.live.as_ref().is_some_and(LiveSink::subscribed)
    }

    /// Viewers connected to the live view.
    #[getter]
    fn live_clients(&self) -> usize {
        self.live.as_ref().map_or(0, LiveSink::clients)
    }

    /// The summary of the run so far (JSON), as if it ended now.
    fn summary(&self) -> PyResult<String> {
        guard("Sim.summary", || {
            serde_json::to_string(&self.runner()?.summary()).map_err(err)
        })
    }
}

/// Waits while `busy` holds, up to `seconds` (a wait too long for a `Duration` has no end),
/// looking every 20 ms; a Python signal handler that raises (Ctrl-C) ends the wait with its
/// exception.
fn wait_while(py: Python<'_>, seconds: f64, busy: impl Fn() -> bool) -> PyResult<()> {
    if seconds <= 0.0 {
        return Ok(());
    }
    let deadline = Duration::try_from_secs_f64(seconds)
        .ok()
        .and_then(|d| Instant::now().checked_add(d));
    while busy() && deadline.is_none_or(|d| Instant::now() < d) {
        py.check_signals()?;
        py.detach(|| std::thread::sleep(Duration::from_millis(20)));
    }
    Ok(())
}
