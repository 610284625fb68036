//! The world of the split: the true poses, the faults, the robots' measurements and the
//! integration of the poses from the robots' commands.

use super::{Command, DetectorSample, Measurement, SplitError, check_splittable, protocol};
use crate::config::{StepError, SwarmConfig};
use crate::detector::{ClosedLoop, commanded_displacement};
use crate::error::ConfigError;
use crate::graph::DiGraph;
use crate::step::robot::{advance_part, rk4_node, stage_count};
use crate::step::{Dynamics, Workspace};
use nalgebra::{Vector2, Vector3};

/// The world: the true poses $s_i = (p_i, \theta_i)$ of every robot, integrated from the
/// robots' commands with the faults applied, and each robot's [`Measurement`] at every stage.
///
/// Per stage: [`World::measurement`] for every robot, then [`World::command`] with every
/// robot's [`Command`], then [`World::finish_stage`]. The poses' rate of robot i is
/// $(\bar u_i + \delta^u_i(t)\ [+ W_i],\ \omega_i)$ and the integrator's operations are those
/// of [`Dynamics::integrate`] entry by entry, so the poses are those of
/// [`Swarm::step`](crate::swarm::Swarm::step) bit for bit when the commands are.
#[derive(Debug, Clone)]
pub struct World {
    dynamics: Dynamics,
    ws: Workspace,
    /// The poses at the step's start (3n).
    x: Vec<f64>,
    /// The poses at the stage's input (3n).
    y: Vec<f64>,
    /// With a detector: the poses at the start of the step before (3n; empty without one).
    x_prev: Vec<f64>,
    /// The stages' pose rates.
    k: [Vec<f64>; 4],
    step: u64,
    stage: usize,
    /// Per robot: $\delta^u_i$ at the stage (rendered with the measurements).
    delta_u: Vec<Vector2<f64>>,
    /// Per robot: whether its command of the stage arrived.
    commanded: Vec<bool>,
    /// Whether the stage's fault values are in the workspace.
    rendered: bool,
}

impl World {
    /// The world of `config` over `graph` with the initial poses (x, y, θ), validated as
    /// [`Swarm::new`](crate::swarm::Swarm::new) validates them, and refusing what the split
    /// does not carry ([`crate::robot`]).
    pub fn new(
        config: SwarmConfig,
        graph: DiGraph,
        initial_poses: &[Vector3<f64>],
    ) -> Result<Self, ConfigError> {
        check_splittable(&config)?;
        let n = graph.robots();
        crate::swarm::check_initial_poses(n, initial_poses)?;
        let dynamics = Dynamics::new(config, graph)?;
        let x: Vec<f64> = initial_poses.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
        let ws = dynamics.workspace();
        let x_prev = if dynamics.config().detector.is_some() {
            x.clone()
        } else {
            Vec::new()
        };
        Ok(Self {
            y: x.clone(),
            x_prev,
            k: std::array::from_fn(|_| vec![0.0; 3 * n]),
            x,
            ws,
            step: 0,
            stage: 0,
            delta_u: vec![Vector2::zeros(); n],
            commanded: vec![false; n],
            rendered: false,
            dynamics,
        })
    }

    /// The closed loop's parameters.
    pub fn dynamics(&self) -> &Dynamics {
        &self.dynamics
    }
    /// The robots.
    pub fn robots(&self) -> usize {
        self.dynamics.graph().robots()
    }
    /// Stages per step (1 for Euler, 4 for RK4).
    pub fn stages(&self) -> usize {
        stage_count(self.dynamics.config().integrator)
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }
    /// The current stage of the step under way.
    pub fn stage(&self) -> usize {
        self.stage
    }
    /// The time at the step's start, $t = k\,\Delta t$ (s).
    pub fn t_s(&self) -> f64 {
        self.step as f64 * self.dynamics.config().dt_s
    }
    /// The time of the current stage (s).
    pub fn stage_t_s(&self) -> f64 {
        stage_time(self.t_s(), self.dynamics.config().dt_s, self.stage)
    }
    /// The true poses `[x_0, y_0, θ_0, x_1, ...]` at the step's start.
    pub fn poses(&self) -> &[f64] {
        &self.x
    }

    /// Robot i's [`Measurement`] at the current stage, from the stage's state: its heading,
    /// its position measurement, its actuators' disturbance and, with relative sensing, its
    /// camera (and its true position with adaptive gains).
    ///
    /// # Panics
    /// If `i` is not a robot of the graph.
    pub fn measurement(&mut self, i: usize) -> Measurement {
        let t = self.stage_t_s();
        let d = &self.dynamics;
        if !self.rendered {
            d.world_stage_faults(t, &mut self.ws);
            for (r, du) in self.delta_u.iter_mut().enumerate() {
                *du = d.world_actuator_offset(&self.ws, r);
            }
            self.rendered = true;
        }
        let y = &self.y;
        let relative = d.reads_cameras();
        let camera_m = if relative {
            let ws = &self.ws;
            d.graph()
                .out_edges(i)
                .map(|e| d.world_camera(e, t, y, ws))
                .collect()
        } else {
            Vec::new()
        };
        let origin_m = if relative && d.config().adaptive.is_some() {
            Vector2::new(y[3 * i], y[3 * i + 1])
        } else {
            Vector2::zeros()
        };
        Measurement {
            robot: i,
            step: self.step,
            stage: self.stage,
            t_s: t,
            theta_rad: y[3 * i + 2],
            position_m: d.world_measured_position(y, &self.ws, i),
            actuator_offset_mps: self.delta_u[i],
            origin_m,
            camera_m,
        }
    }

    /// With a detector, robot i's [`DetectorSample`] of the step that just ended (between the
    /// last stage of a step and the first of the next): its heading, its absolute measurement,
    /// its commanded displacement and its camera at the step's end, each as the swarm's
    /// detector computes it ([`crate::detector::ClosedLoop`] of [`Dynamics`]). `None` without
    /// a detector, before the first step or within a step.
    ///
    /// # Panics
    /// If `i` is not a robot of the graph.
    pub fn detector_sample(&self, i: usize) -> Option<DetectorSample> {
        if self.x_prev.is_empty() || self.step == 0 || self.stage != 0 {
            return None;
        }
        let d = &self.dynamics;
        let dt = d.config().dt_s;
        let (t_prev_s, t_s) = ((self.step - 1) as f64 * dt, self.step as f64 * dt);
        let x = &self.x;
        let p = Vector2::new(x[3 * i], x[3 * i + 1]);
        let p_prev = Vector2::new(self.x_prev[3 * i], self.x_prev[3 * i + 1]);
        let camera_m = d
            .graph()
            .out_edges(i)
            .map(|e| d.measurement(e, t_s, x, ClosedLoop::heading(d, i, x)))
            .collect();
        Some(DetectorSample {
            robot: i,
            step: self.step - 1,
            t_s,
            theta_rad: x[3 * i + 2],
            position_m: p + ClosedLoop::sensor_offset_m(d, i, t_s),
            displacement_m: commanded_displacement(d, i, p, p_prev, t_prev_s, t_s),
            camera_m,
        })
    }

    /// Takes robot `c.robot`'s command of the current stage: its poses' rate.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] for a command of another step or stage, of no robot, a second
    /// one of the same robot, or one before the stage's measurements.
    pub fn command(&mut self, c: &Command) -> Result<(), SplitError> {
        let n = self.robots();
        if c.robot >= n || self.commanded[c.robot] {
            return Err(protocol(
                "world",
                format!("one command of each of robots 1 to {n}"),
                format!("a command of robot {}", c.robot + 1),
            ));
        }
        if (c.step, c.stage) != (self.step, self.stage) || !self.rendered {
            return Err(protocol(
                "world",
                format!("commands of step {} stage {}", self.step, self.stage),
                format!("step {} stage {}", c.step, c.stage),
            ));
        }
        let u = Vector3::new(c.velocity_mps.x, c.velocity_mps.y, c.yaw_rate_rps);
        let rate = self
            .dynamics
            .world_pose_rate(&u, self.delta_u[c.robot], c.observer_drive_mps);
        let k = &mut self.k[self.stage];
        k[3 * c.robot..3 * c.robot + 3].copy_from_slice(rate.as_slice());
        self.commanded[c.robot] = true;
        Ok(())
    }

    /// Holds robot `i` still for the current stage, in place of its command: its poses' rate
    /// is zero, whatever its actuators' disturbance (a deployment does this for a robot whose
    /// process has died or gone silent).
    ///
    /// # Errors
    /// [`SplitError::Protocol`] as [`World::command`].
    pub fn hold(&mut self, i: usize) -> Result<(), SplitError> {
        let n = self.robots();
        if i >= n || self.commanded[i] || !self.rendered {
            return Err(protocol(
                "world",
                format!(
                    "one command or hold of each of robots 1 to {n} after the stage's measurements"
                ),
                format!("a hold of robot {}", i + 1),
            ));
        }
        self.k[self.stage][3 * i..3 * i + 3].fill(0.0);
        self.commanded[i] = true;
        Ok(())
    }

    /// Ends the current stage once every robot's command is in: the poses at the next stage's
    /// input, or at the last stage the step's end (the next step then begins).
    ///
    /// # Errors
    /// [`SplitError::Protocol`] while a command is missing; [`StepError::NonFinite`] if a pose
    /// leaves [`crate::swarm::STATE_LIMIT`] (the poses are then those of the step's start).
    pub fn finish_stage(&mut self) -> Result<(), SplitError> {
        if let Some(i) = self.commanded.iter().position(|c| !c) {
            return Err(protocol(
                "world",
                format!(
                    "every robot's command of step {} stage {}",
                    self.step, self.stage
                ),
                format!("none from robot {}", i + 1),
            ));
        }
        let cfg = self.dynamics.config();
        let end = advance_part(
            cfg.integrator,
            cfg.dt_s,
            self.stage,
            &self.x,
            &self.k,
            &mut self.y,
        );
        self.commanded.iter_mut().for_each(|c| *c = false);
        self.rendered = false;
        match end {
            None => self.stage += 1,
            Some(finite) => {
                if !finite {
                    let t_s = self.t_s();
                    self.y.copy_from_slice(&self.x);
                    self.stage = 0;
                    return Err(StepError::NonFinite { t_s }.into());
                }
                std::mem::swap(&mut self.x, &mut self.y);
                if !self.x_prev.is_empty() {
                    self.x_prev.copy_from_slice(&self.y);
                }
                self.y.copy_from_slice(&self.x);
                self.step += 1;
                self.stage = 0;
            }
        }
        Ok(())
    }
}

/// The time of stage `stage` of the step that starts at `t_s`: $t$, then $t + c_s \Delta t$.
pub(super) fn stage_time(t_s: f64, dt_s: f64, stage: usize) -> f64 {
    if stage == 0 {
        t_s
    } else {
        t_s + rk4_node(stage) * dt_s
    }
}
