//! [`Scenario::build`]: the validated scenario turned, once, into what a run needs.

use super::{
    AdaptiveMode, AxesKind, CameraReactionKind, DetectorNoiseKind, FeedforwardKind, GainsKind,
    IntegratorKind, MotionKind, ObserverSection, Scenario, ScenarioError, SensingModel,
    SensorReactionKind, SignalKind, TargetKind,
};
use fov_core::adaptive::{AdaptiveConfig, WMode};
use fov_core::detector::{DetectorConfig, DetectorNoise};
use fov_core::faults::{Axes, CameraEffect, CameraFault, Fault, FaultTarget, Signal};
use fov_core::hinf::{self, ObserverDesign};
use fov_core::swarm::{CameraReaction, ReactionConfig, Sensing, SensorReaction};
use fov_core::swarm::{
    Integrator, Leader, LeaderFeedforward, LeaderMotion, MatlabCompat, ObserverConfig, Swarm,
    SwarmConfig, Turn,
};
use fov_core::{ConfigError, DiGraph, Fov, PotentialParams};
use nalgebra::{Matrix2, Vector3};

/// The observer gains of a built scenario, with the H∞ design they came from.
#[derive(Debug, Clone)]
pub struct ObserverGains {
    /// F1.
    pub f1: Matrix2<f64>,
    /// F2.
    pub f2: Matrix2<f64>,
    /// The H∞ design and its certificate (`gains = "hinf"`); `None` for fixed gains.
    pub design: Option<ObserverDesign>,
}

/// A scenario built once: the validated file, the core's configuration, the graph, the initial
/// poses, the step count and the resolved observer gains. The run, the MCAP writer and the
/// campaign plan all take it by reference.
#[derive(Debug, Clone)]
pub struct Built {
    /// The scenario's name.
    pub name: String,
    /// The validated scenario it was built from.
    pub scenario: Scenario,
    /// Closed-loop configuration.
    pub config: SwarmConfig,
    /// Desired graph.
    pub graph: DiGraph,
    /// Initial poses.
    pub poses: Vec<Vector3<f64>>,
    /// Number of steps to take.
    pub steps: u64,
    /// The observer gains (observer on).
    pub observer: Option<ObserverGains>,
    /// Things the user should know before the run starts (e.g. an edge that starts outside
    /// its FOV and is lost at t = 0).
    pub warnings: Vec<Warning>,
}

impl Scenario {
    /// Validates and converts to the core's configuration; solves the H∞ design of the observer
    /// gains (`gains = "hinf"`) once.
    pub fn build(&self) -> Result<Built, ScenarioError> {
        let invalid = |error| ScenarioError::Invalid {
            origin: self.name.clone(),
            error,
        };
        self.validate().map_err(invalid)?;
        let n = self.robot_count();
        let generated = match &self.formation {
            Some(f) => Some(self.generate_formation(f).map_err(invalid)?),
            None => None,
        };
        if let Some(g) = &generated {
            // With a formation the desired edges exist only now: a camera fault must name one.
            for (k, f) in self.faults.iter().enumerate() {
                for (q, e) in f.edges.iter().enumerate() {
                    if !g.edges.contains(&(e[0] - 1, e[1] - 1)) {
                        return Err(invalid(ConfigError::new(
                            format!("faults[{k}].edges[{q}]"),
                            "a desired edge of the formation (robot i sees robot j)",
                            format!("[{}, {}]", e[0], e[1]),
                        )));
                    }
                }
            }
        }
        let (poses, pairs): (Vec<Vector3<f64>>, Vec<(usize, usize)>) = match &generated {
            Some(g) => (g.poses.clone(), g.edges.clone()),
            None => (
                self.robots
                    .iter()
                    .map(|r| {
                        let th = match (r.heading_rad, r.heading_deg) {
                            (Some(t), _) => t,
                            (None, Some(d)) => d * std::f64::consts::PI / 180.0,
                            (None, None) => 0.0,
                        };
                        Vector3::new(r.position_m[0], r.position_m[1], th)
                    })
                    .collect(),
                self.edges.iter().map(|[a, b]| (a - 1, b - 1)).collect(),
            ),
        };
        let graph = DiGraph::new(n, &pairs).map_err(invalid)?;
        let fov = Fov::new(self.fov.range_m, self.fov.half_aperture_deg.to_radians())
            .map_err(|e| invalid(e.within("fov")))?;
        let potentials = PotentialParams {
            fov,
            lookahead_m: self.potentials.lookahead_m,
            sigma_sq_m2: self.potentials.sigma_sq_m2,
            matlab_far_side_half: self.compat.matlab_far_side_half,
        };
        let mut leaders: Vec<Leader> = self
            .leaders
            .iter()
            .map(|l| Leader {
                robot: l.robot - 1,
                motion: match l.motion {
                    MotionKind::Velocity => {
                        let v = l.velocity.unwrap_or_default();
                        LeaderMotion::Velocity {
                            vx_mps: v[0],
                            vy_mps: v[1],
                            yaw_rate_rps: v[2],
                        }
                    }
                    MotionKind::Unicycle => LeaderMotion::Unicycle {
                        speed_mps: l.speed_mps.unwrap_or_default(),
                        turns: l
                            .turns
                            .iter()
                            .map(|t| Turn {
                                start_s: t.start_s,
                                end_s: t.end_s,
                                yaw_rate_rps: t.yaw_rate_rps,
                            })
                            .collect(),
                    },
                },
            })
            .collect();
        if let (Some(g), Some(f), true) = (&generated, &self.formation, self.leaders.is_empty()) {
            let speed_mps = f
                .leader_speed_mps
                .unwrap_or(super::validate::DEFAULT_LEADER_SPEED_MPS);
            leaders = g
                .leaders
                .iter()
                .map(|&robot| Leader {
                    robot,
                    motion: LeaderMotion::Unicycle {
                        speed_mps,
                        turns: Vec::new(),
                    },
                })
                .collect();
        }
        let mut faults = Vec::new();
        let mut camera_faults = Vec::new();
        for fs in &self.faults {
            let signal = fault_signal(fs, self.dt_s);
            let axes = match fs.axes {
                AxesKind::X => Axes::X,
                AxesKind::Y => Axes::Y,
                AxesKind::Both => Axes::Both,
            };
            let target = match fs.target {
                TargetKind::Sensor => FaultTarget::Sensor,
                TargetKind::Actuator => FaultTarget::Actuator,
                TargetKind::Camera => {
                    let effect = match fs.signal {
                        SignalKind::Dropout => CameraEffect::Dropout,
                        SignalKind::Spoof => CameraEffect::Spoof {
                            rate_mps: fs.rate_mps.unwrap_or_default(),
                            max_m: fs.max_m.unwrap_or(f64::INFINITY),
                        },
                        _ => CameraEffect::Offset(signal),
                    };
                    for e in &fs.edges {
                        camera_faults.push(CameraFault {
                            tail: e[0] - 1,
                            head: e[1] - 1,
                            axes,
                            effect,
                            start_s: fs.start_s,
                            end_s: fs.end_s.unwrap_or(f64::INFINITY),
                        });
                    }
                    continue;
                }
            };
            for &r in &fs.robots {
                faults.push(Fault {
                    target,
                    robot: r - 1,
                    axes,
                    signal,
                    start_s: fs.start_s,
                    end_s: fs.end_s.unwrap_or(f64::INFINITY),
                });
            }
        }
        let observer = match &self.observer {
            None => None,
            Some(o) => Some(observer_gains(o).map_err(|message| ScenarioError::Design {
                origin: self.name.clone(),
                message,
            })?),
        };
        let adaptive = self.adaptive.as_ref().map(|a| AdaptiveConfig {
            mode: match a.mode {
                AdaptiveMode::Regularized => WMode::Regularized,
                AdaptiveMode::Paper => WMode::Paper,
                AdaptiveMode::Off => WMode::Off,
            },
            k_min: a.k_min,
            k_max: a.k_max,
            k_initial: a.k_initial,
            eps_alpha: a.eps_alpha,
            w_max: a.w_max,
            ..AdaptiveConfig::default()
        });
        let config = SwarmConfig {
            potentials,
            k_p: self.control.k_p,
            k_theta: self.control.k_theta,
            dt_s: self.dt_s,
            integrator: match self.integrator {
                IntegratorKind::Euler => Integrator::Euler,
                IntegratorKind::Rk4 => Integrator::Rk4,
            },
            edge_margin_m: self.control.edge_margin_m,
            leaders,
            compat: MatlabCompat {
                lagged_mask_and_spring: self.compat.lagged_mask_and_spring,
                spring_rest_length_m: self.compat.spring_rest_length_m,
                leader_feedforward: match self.compat.leader_feedforward {
                    FeedforwardKind::Off => LeaderFeedforward::Off,
                    FeedforwardKind::InEdgeDescent => LeaderFeedforward::InEdgeDescent,
                    FeedforwardKind::MatlabCumulative => LeaderFeedforward::MatlabCumulative,
                },
            },
            faults,
            sensing: match self.sensing.map(|s| s.model) {
                Some(SensingModel::Relative) => Sensing::Relative,
                _ => Sensing::Absolute,
            },
            camera_faults,
            detector: self.detector.map(|d| {
                let base = DetectorConfig::default();
                DetectorConfig {
                    window_s: d.window_s.unwrap_or(base.window_s),
                    false_alarms_per_hour: d
                        .false_alarms_per_hour
                        .unwrap_or(base.false_alarms_per_hour),
                    sensor_sigma_m: d.sensor_sigma_m.unwrap_or(base.sensor_sigma_m),
                    camera_sigma_m: d.camera_sigma_m.unwrap_or(base.camera_sigma_m),
                    motion_time_constant_s: d
                        .motion_time_constant_s
                        .unwrap_or(base.motion_time_constant_s),
                    threshold: d.threshold,
                    noise: match d.noise.unwrap_or_default() {
                        DetectorNoiseKind::Given => DetectorNoise::Given,
                        DetectorNoiseKind::Estimated => DetectorNoise::Estimated,
                    },
                }
            }),
            reaction: self.reaction.map(|r| {
                let base = ReactionConfig::default();
                ReactionConfig {
                    camera: match r.camera.unwrap_or_default() {
                        CameraReactionKind::Broadcast => CameraReaction::Broadcast,
                        CameraReactionKind::Off => CameraReaction::Off,
                    },
                    sensor: match r.sensor.unwrap_or_default() {
                        SensorReactionKind::Distrust => SensorReaction::Distrust,
                        SensorReactionKind::Off => SensorReaction::Off,
                    },
                    hold_s: r.hold_s.unwrap_or(base.hold_s),
                }
            }),
            network: self.network.map(|n| n.config(self.dt_s)),
            observer: observer.as_ref().map(|g| ObserverConfig {
                f1: g.f1,
                f2: g.f2,
                drive_with_w: self.observer.as_ref().is_some_and(|o| o.drive_with_w),
            }),
            adaptive,
            monitor: self.monitor,
            threads: self.threads.min(super::max_threads()),
            kernel: self.kernel.core(),
        };
        // `kernel = "fast"` applies to the plain law only; the refusal names what the file set
        // that keeps it out, in the file's words.
        if config.kernel == fov_core::swarm::Kernel::Fast
            && let Some(obstacle) = fov_core::step::fused_obstacle(&config)
        {
            return Err(invalid(fov_core::step::fast_kernel_refused(
                scenario_words(obstacle),
            )));
        }
        // The core checks everything again; `validate` has named the fields already, so an
        // error here is one the file-level checks do not cover.
        let swarm = Swarm::new(config.clone(), graph.clone(), &poses).map_err(invalid)?;
        let mut warnings: Vec<Warning> = graph
            .edges()
            .iter()
            .zip(swarm.inside())
            .filter(|(_, inside)| !**inside)
            .map(|(e, _)| {
                Warning::new("edge-lost-at-start", format!(
                    "edge {}-{}: robot {} starts outside robot {}'s field of view, so the edge counts as lost at t = 0 s",
                    e.tail + 1,
                    e.head + 1,
                    e.head + 1,
                    e.tail + 1
                ))
            })
            .collect();
        // The horizon the run takes, when it is not the `t_final_s` the file gives.
        let steps = self.step_count();
        let end_s = steps as f64 * self.dt_s;
        if (end_s - self.t_final_s).abs() > 1e-9 * self.t_final_s.abs().max(self.dt_s) {
            let t_final_s = self.t_final_s;
            warnings.push(match self.steps {
                Some(s) => Warning::new(
                    "steps-override-t-final",
                    format!(
                        "steps = {s} overrides t_final_s = {t_final_s} s: the run ends at t = {end_s} s"
                    ),
                ),
                None => Warning::new(
                    "t-final-not-whole-steps",
                    format!(
                        "t_final_s = {t_final_s} s is not a whole number of steps of dt_s = {} s: the run takes {steps} steps and ends at t = {end_s} s",
                        self.dt_s
                    ),
                ),
            });
        }
        // Values the file gives may be long (1e300): short forms in messages.
        warnings.extend(
            self.inert_parts(end_s)
                .into_iter()
                .map(|(code, w)| Warning::new(code, fov_core::error::tidy_numbers(&w))),
        );
        Ok(Built {
            name: self.name.clone(),
            scenario: self.clone(),
            config,
            graph,
            poses,
            steps,
            observer,
            warnings,
        })
    }
}

/// Something the user should know about a scenario before its run: a stable `code` for
/// scripts (`edge-lost-at-start`, `steps-override-t-final`, `t-final-not-whole-steps`,
/// `fault-after-end`, `sine-above-nyquist`, `camera-fault-unread`, `turn-after-end`,
/// `network-without-detector`, `detector-window-longer-than-run`, `first-step-too-fast`,
/// `threads-above-cpus`) and the
/// sentence the command prints.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Warning {
    /// What it is about, in a stable word.
    pub code: &'static str,
    /// What `fov` prints after `warning: `.
    pub text: String,
}

impl Warning {
    /// A warning of `code` saying `text` (its numbers in short form: `3e300`, not 301 digits).
    pub fn new(code: &'static str, text: String) -> Self {
        let text = fov_core::error::tidy_numbers(&text);
        Self { code, text }
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

/// Robots faster than this in the first step are announced ([`Built::first_step_warning`]).
const FIRST_STEP_SPEED_WARN_MPS: f64 = 100.0;

/// The swarms whose first step [`Built::first_step_warning`] takes (larger ones are not looked
/// at: one step of theirs is a run's worth of work for a quick check).
const FIRST_STEP_CHECK_MAX_ROBOTS: usize = 10_000;

impl Built {
    /// A warning when the first step moves some robot faster than 100 m/s
    /// (`FIRST_STEP_SPEED_WARN_MPS`): a neighbour placed almost on top of it, or on a side of
    /// its triangle, makes the barrier's gradient huge (robot 4 placed 1 cm ahead of robot 3
    /// moves robot 3 at 8e6 m/s). The step is taken on a swarm of its own, for up to
    /// 10⁴ robots; the command line asks before a run (a campaign's runs and the Python layer
    /// do not pay for it), and the run starts from the state given.
    pub fn first_step_warning(&self) -> Option<Warning> {
        let n = self.graph.robots();
        if n > FIRST_STEP_CHECK_MAX_ROBOTS {
            return None;
        }
        let mut probe = Swarm::new(self.config.clone(), self.graph.clone(), &self.poses).ok()?;
        probe.step().ok()?;
        let dt_s = self.config.dt_s;
        let (robot, speed) = (0..n)
            .map(|i| {
                let (a, b) = (self.poses[i], probe.pose(i));
                (i, ((b.x - a.x).hypot(b.y - a.y)) / dt_s)
            })
            .fold((0, 0.0f64), |best, c| if c.1 > best.1 { c } else { best });
        (speed > FIRST_STEP_SPEED_WARN_MPS).then(|| {
            Warning::new("first-step-too-fast", format!(
                "robot {} moves at {speed:.2e} m/s in the first step (more than {FIRST_STEP_SPEED_WARN_MPS} m/s): a neighbour that starts almost on top of it or on a side of a field of view makes the barrier's gradient huge; start the robots farther apart",
                robot + 1
            ))
        })
    }
}

impl Scenario {
    /// Warnings for the parts of the scenario that cannot act in this run: a fault or a leader
    /// turn that starts after the run's end (`end_s`), a sine at or above the sampling rate's
    /// Nyquist frequency 1/(2·dt_s) (sampled at its zeros or aliased), a detector window longer
    /// than the run, a camera fault that nothing reads (absolute sensing without a
    /// detector), and a `[network]` without a detector (no messages to carry).
    fn inert_parts(&self, end_s: f64) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        let nyquist_hz = 0.5 / self.dt_s;
        for (k, f) in self.faults.iter().enumerate() {
            if f.start_s >= end_s {
                out.push(("fault-after-end", format!(
                    "faults[{k}] starts at t = {} s, at or after the run's end at {end_s} s: it never acts",
                    f.start_s
                )));
            }
            if f.signal == SignalKind::Sine
                && let Some(hz) = f.frequency_hz
                && hz >= nyquist_hz
            {
                out.push(("sine-above-nyquist", format!(
                    "faults[{k}]: a sine of {hz} Hz is at or above the Nyquist frequency of the step, 1/(2 dt_s) = {nyquist_hz} Hz: the run sees only an alias of it"
                )));
            }
            if f.target == TargetKind::Camera
                && self
                    .sensing
                    .as_ref()
                    .is_none_or(|s| s.model != SensingModel::Relative)
                && self.detector.is_none()
            {
                out.push(("camera-fault-unread", format!(
                    "faults[{k}] (target = \"camera\") changes the body-frame measurements, which nothing reads here (absolute sensing and no [detector]): it has no effect"
                )));
            }
        }
        for (l, leader) in self.leaders.iter().enumerate() {
            for (t, turn) in leader.turns.iter().enumerate() {
                if turn.start_s >= end_s {
                    out.push(("turn-after-end", format!(
                        "leaders[{l}].turns[{t}] starts at t = {} s, at or after the run's end at {end_s} s: it never acts",
                        turn.start_s
                    )));
                }
            }
        }
        let max_threads = super::max_threads();
        if self.threads > max_threads {
            out.push(("threads-above-cpus", format!(
                "threads = {} is more than 4 threads per CPU here: the step runs on {max_threads} (the trajectory is the same for every thread count)",
                self.threads,
            )));
        }
        if self.network.is_some() && self.detector.is_none() {
            out.push(("network-without-detector", 
                "[network] carries the detector's messages, and there is no [detector]: it has no effect"
                    .to_string(),
            ));
        }
        if let Some(w) = self.detector.as_ref().and_then(|d| d.window_s)
            && w > end_s
        {
            out.push(("detector-window-longer-than-run", format!(
                "detector.window_s = {w} s is longer than the run ({end_s} s): no window ends, so no alarm can be raised"
            )));
        }
        out
    }
}

fn fault_signal(fs: &super::FaultSection, dt_s: f64) -> Signal {
    // `validate` checked that the signal's fields are present.
    let v = |x: Option<f64>| x.unwrap_or_default();
    match fs.signal {
        SignalKind::Ramp => Signal::Ramp {
            slope_per_s: v(fs.slope_per_s),
        },
        SignalKind::Sine => Signal::Sine {
            amplitude: v(fs.amplitude),
            frequency_hz: v(fs.frequency_hz),
            phase_rad: v(fs.phase_rad),
        },
        SignalKind::Step => Signal::Step { value: v(fs.value) },
        SignalKind::Constant => Signal::Constant { value: v(fs.value) },
        SignalKind::Noise => Signal::Noise {
            std_dev: v(fs.std_dev),
            seed: fs.seed.unwrap_or(0),
            period_s: fs.period_s.unwrap_or(dt_s),
        },
        SignalKind::GaussMarkov => Signal::GaussMarkov {
            std_dev: v(fs.std_dev),
            tau_s: v(fs.tau_s),
            seed: fs.seed.unwrap_or(0),
            period_s: fs.period_s.unwrap_or(dt_s),
        },
        // Camera effects without a signal (converted apart); a zero value keeps this total.
        SignalKind::Dropout | SignalKind::Spoof => Signal::Constant { value: 0.0 },
    }
}

fn matrix(rows: [[f64; 2]; 2]) -> Matrix2<f64> {
    Matrix2::new(rows[0][0], rows[0][1], rows[1][0], rows[1][1])
}

/// Significant digits kept of an H∞-designed gain, relative to the largest entry of its matrix.
pub const DESIGN_DIGITS: i32 = 4;

/// A designed gain matrix rounded to [`DESIGN_DIGITS`] significant digits of its largest entry.
///
/// The SDP fixes the gains only to the solver's accuracy: its answer moves in the 5th digit with
/// the BLAS build and its thread count (measured: F1₁₁ = 1.5629953 with one OpenBLAS thread,
/// 1.5629899 with two; off-diagonal entries of 1e-19), and the trajectories with it. Rounded
/// gains (F1 = 1.563·I, F2 = 3.225·I for the paper's recipe) make a run the same on every
/// machine; the design's certificate is reported for the gains as solved.
pub fn round_gains(m: Matrix2<f64>) -> Matrix2<f64> {
    let big = m.amax();
    if big == 0.0 || !big.is_finite() {
        return m;
    }
    let step = 10f64.powi(big.log10().floor() as i32 + 1 - DESIGN_DIGITS);
    m.map(|v| (v / step).round() * step)
}

/// The design model's defaults: A = 1·I, γ = 2, R̄ = 0.1·I.
pub const DEFAULT_DESIGN: (f64, f64, f64) = (1.0, 2.0, 0.1);

fn observer_gains(o: &ObserverSection) -> Result<ObserverGains, String> {
    match o.gains {
        GainsKind::Fixed => {
            let iso = Matrix2::identity() * o.f.unwrap_or(2.0);
            Ok(ObserverGains {
                f1: o.f1.map(matrix).unwrap_or(-iso),
                f2: o.f2.map(matrix).unwrap_or(iso),
                design: None,
            })
        }
        GainsKind::Hinf => {
            let a = o.design_a.unwrap_or(DEFAULT_DESIGN.0);
            let gamma = o.design_gamma.unwrap_or(DEFAULT_DESIGN.1);
            let r = o.design_r.unwrap_or(DEFAULT_DESIGN.2);
            let d = cached_design(a, gamma, r).map_err(|e| {
                format!(
                    "(design_a = {a}, design_gamma = {gamma}, design_r = {r}) {}",
                    e.message_with(|p| format!("observer.design_{}", p.name()))
                )
            })?;
            Ok(ObserverGains {
                f1: round_gains(d.f1),
                f2: round_gains(d.f2),
                design: Some(d),
            })
        }
    }
}

/// Distinct `(design_a, design_gamma, design_r)` whose designs [`cached_design`] keeps; a
/// design past them is solved for each build that asks for it.
const DESIGN_CACHE_ENTRIES: usize = 1024;

/// The H∞ design of (a·I, γ, r), solved once per process and distinct inputs: the runs of a
/// campaign and repeated builds of the same `[observer]` reuse it, on any worker thread.
///
/// The key is exactly what determines the design: the bits of a, γ and r (the design model
/// A = a·I, B = I, C = I is fixed; the graph and the rest of the scenario do not enter it), so
/// two configurations that differ in any of the three never share an entry. The solve is
/// deterministic given these inputs *and* the process's BLAS build and thread count (the SDP's
/// answer moves in its 5th digit with them, see [`round_gains`]); the first solve of a key is
/// kept and every later build in the process gets that one, so the runs of a process use one
/// design per key even when two threads solve it at once. A run uses the gains rounded to
/// [`DESIGN_DIGITS`] digits, which are the same on every machine. At most
/// [`DESIGN_CACHE_ENTRIES`] keys are kept (a design and its certificate are a few hundred
/// bytes).
fn cached_design(a: f64, gamma: f64, r: f64) -> Result<ObserverDesign, hinf::DesignError> {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    type Cache = Mutex<HashMap<[u64; 3], Result<ObserverDesign, hinf::DesignError>>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let key = [a.to_bits(), gamma.to_bits(), r.to_bits()];
    let cache = CACHE.get_or_init(Default::default);
    if let Some(hit) = cache.lock().unwrap_or_else(|p| p.into_inner()).get(&key) {
        return hit.clone();
    }
    // Solved outside the lock (a solve takes 23 M instructions): two threads may solve the
    // same design once each; the first one stored is the one both return.
    let d = hinf::design_observer(&(Matrix2::identity() * a), gamma, r);
    let mut map = cache.lock().unwrap_or_else(|p| p.into_inner());
    if map.len() < DESIGN_CACHE_ENTRIES || map.contains_key(&key) {
        return map.entry(key).or_insert(d).clone();
    }
    d
}

/// What a scenario file sets that keeps its step from the fused step (and `kernel = "fast"`).
fn scenario_words(obstacle: fov_core::step::FusedObstacle) -> &'static str {
    use fov_core::step::FusedObstacle;
    match obstacle {
        FusedObstacle::RelativeSensing => "sensing.model = \"relative\"",
        FusedObstacle::Observer => "an [observer]",
        FusedObstacle::SensorFault => "a sensor fault",
        FusedObstacle::AdaptiveGains => "[adaptive] gains",
        FusedObstacle::MatlabSwitch => "a MATLAB switch",
    }
}
