//! Scenario files (TOML) and the built-in scenarios.
//!
//! A scenario fixes everything a run needs: robots and their initial poses, the desired graph,
//! the FOV and potential parameters, the gains, the leaders' exogenous inputs, faults, the
//! observer, the adaptive law, the MATLAB compatibility switches, the step and the horizon.
//! `fov show NAME` prints any built-in as a file to start from.

use fov_core::adaptive::{AdaptiveConfig, WMode};
use fov_core::faults::{Axes, Fault, FaultTarget, Signal};
use fov_core::swarm::{
    Integrator, Leader, LeaderFeedforward, LeaderMotion, MatlabCompat, ObserverConfig, SwarmConfig,
    Turn,
};
use fov_core::{ConfigError, DiGraph, Fov, PotentialParams};
use nalgebra::{Matrix2, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A scenario as written in a TOML file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// One line for `fov scenarios`.
    #[serde(default)]
    pub description: String,
    /// Integration step (s).
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    /// Simulated horizon (s); the run takes round(t_final_s / dt_s) steps.
    pub t_final_s: f64,
    /// Exact number of steps, overriding t_final_s (the MATLAB runs take 2999).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u64>,
    /// `euler` or `rk4`.
    #[serde(default = "default_integrator")]
    pub integrator: String,
    /// FOV triangle.
    #[serde(default)]
    pub fov: FovSection,
    /// V̄ parameters.
    #[serde(default)]
    pub potentials: PotentialsSection,
    /// Control gains.
    #[serde(default)]
    pub control: ControlSection,
    /// Robots, numbered 1..n in file order.
    pub robots: Vec<RobotSection>,
    /// Desired edges `[i, j]` (robot i sees robot j), 1-based.
    pub edges: Vec<[usize; 2]>,
    /// Leaders.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub leaders: Vec<LeaderSection>,
    /// Faults and attacks.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultSection>,
    /// Resilient observer (present = on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observer: Option<ObserverSection>,
    /// Adaptive gains (present = on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<AdaptiveSection>,
    /// MATLAB compatibility switches.
    #[serde(default)]
    pub compat: CompatSection,
}

fn default_dt() -> f64 {
    0.01
}
fn default_integrator() -> String {
    "euler".into()
}

/// `[fov]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FovSection {
    /// Lateral side length R (m).
    pub range_m: f64,
    /// Half-aperture α (degrees).
    pub half_aperture_deg: f64,
}
impl Default for FovSection {
    fn default() -> Self {
        Self {
            range_m: 10.0,
            half_aperture_deg: 45.0,
        }
    }
}

/// `[potentials]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PotentialsSection {
    /// L_d (m).
    pub lookahead_m: f64,
    /// σ² (m²).
    pub sigma_sq_m2: f64,
}
impl Default for PotentialsSection {
    fn default() -> Self {
        Self {
            lookahead_m: 5.0,
            sigma_sq_m2: 5.0,
        }
    }
}

/// `[control]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSection {
    /// k_p.
    pub k_p: f64,
    /// k_θ.
    pub k_theta: f64,
    /// An edge acts while every side distance exceeds this (m).
    pub edge_margin_m: f64,
}
impl Default for ControlSection {
    fn default() -> Self {
        Self {
            k_p: 1.0,
            k_theta: 1.0,
            edge_margin_m: 1e-6,
        }
    }
}

/// `[[robots]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// (x, y) in metres.
    pub position_m: [f64; 2],
    /// Heading in radians (give this or `heading_deg`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading_rad: Option<f64>,
    /// Heading in degrees, converted as deg·π/180.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading_deg: Option<f64>,
}

/// `[[leaders]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderSection {
    /// Robot number.
    pub robot: usize,
    /// `velocity` or `unicycle`.
    pub motion: String,
    /// `velocity`: [ẋ, ẏ, θ̇].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f64; 3]>,
    /// `unicycle`: forward speed (m/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_mps: Option<f64>,
    /// `unicycle`: turns.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub turns: Vec<TurnSection>,
}

/// A leader's turn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurnSection {
    /// Start (s).
    pub start_s: f64,
    /// End (s).
    pub end_s: f64,
    /// Yaw rate (rad/s).
    pub yaw_rate_rps: f64,
}

/// `[[faults]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSection {
    /// `sensor` (p̂ = p + δ) or `actuator` (ṗ = u + δ).
    pub target: String,
    /// Robot numbers the fault applies to (each gets its own copy).
    pub robots: Vec<usize>,
    /// `x`, `y` or `both` (default).
    #[serde(default = "default_axes")]
    pub axes: String,
    /// `ramp`, `sine`, `step`, `constant` or `noise`.
    pub signal: String,
    /// Ramp slope (per s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slope_per_s: Option<f64>,
    /// Sine amplitude.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<f64>,
    /// Sine frequency (Hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency_hz: Option<f64>,
    /// Sine phase (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase_rad: Option<f64>,
    /// Step height / constant bias.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// Noise standard deviation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std_dev: Option<f64>,
    /// Noise seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Noise hold period (s; default dt).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub period_s: Option<f64>,
    /// Window start (s).
    #[serde(default)]
    pub start_s: f64,
    /// Window end (s); open when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_s: Option<f64>,
}

fn default_axes() -> String {
    "both".into()
}

/// `[observer]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverSection {
    /// `fixed` (F1, F2 given, or F2 = f·I, F1 = −F2 from `f`) or `hinf` (synthesised).
    #[serde(default = "default_gains")]
    pub gains: String,
    /// `fixed`: isotropic gain f (F2 = f·I, F1 = −f·I); default 2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f: Option<f64>,
    /// `fixed`: F1 as 2×2 rows (overrides f).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f1: Option<[[f64; 2]; 2]>,
    /// `fixed`: F2 as 2×2 rows (overrides f).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f2: Option<[[f64; 2]; 2]>,
    /// `hinf`: the design model A = a·I.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_a: Option<f64>,
    /// `hinf`: target γ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_gamma: Option<f64>,
    /// `hinf`: R̄ = r·I.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_r: Option<f64>,
    /// Reading (a): drive the robots with ū + W.
    #[serde(default)]
    pub drive_with_w: bool,
}

fn default_gains() -> String {
    "fixed".into()
}

/// `[adaptive]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveSection {
    /// `regularized` (default), `paper` or `off`.
    #[serde(default = "default_mode")]
    pub mode: String,
    /// Lower gain bound.
    #[serde(default = "k_min")]
    pub k_min: f64,
    /// Upper gain bound.
    #[serde(default = "k_max")]
    pub k_max: f64,
    /// k(0).
    #[serde(default = "k_initial")]
    pub k_initial: f64,
    /// Tikhonov weight of the regularised w.
    #[serde(default = "eps_alpha")]
    pub eps_alpha: f64,
    /// |w| clamp.
    #[serde(default = "w_max")]
    pub w_max: f64,
}
fn default_mode() -> String {
    "regularized".into()
}
fn k_min() -> f64 {
    AdaptiveConfig::default().k_min
}
fn k_max() -> f64 {
    AdaptiveConfig::default().k_max
}
fn k_initial() -> f64 {
    AdaptiveConfig::default().k_initial
}
fn eps_alpha() -> f64 {
    AdaptiveConfig::default().eps_alpha
}
fn w_max() -> f64 {
    AdaptiveConfig::default().w_max
}

/// `[compat]`: the authors' MATLAB quirks (all off by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompatSection {
    /// Far-side barrier translation gradient × ½.
    #[serde(default)]
    pub matlab_far_side_half: bool,
    /// FOV mask and spring from the pose one step older.
    #[serde(default)]
    pub lagged_mask_and_spring: bool,
    /// All-pairs spring with this rest length (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spring_rest_length_m: Option<f64>,
    /// `off`, `in-edge-descent` or `matlab-cumulative`.
    #[serde(default = "default_ff")]
    pub leader_feedforward: String,
}
fn default_ff() -> String {
    "off".into()
}
impl Default for CompatSection {
    fn default() -> Self {
        Self {
            matlab_far_side_half: false,
            lagged_mask_and_spring: false,
            spring_rest_length_m: None,
            leader_feedforward: default_ff(),
        }
    }
}

/// Scenario-level errors: a field that failed validation, or a file that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Cannot read the file.
    #[error("{path}: cannot read the scenario file: {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// TOML syntax or type error.
    #[error("{origin}: {message}")]
    Parse {
        /// File or scenario name.
        origin: String,
        /// The parser's message (line, column, field).
        message: String,
    },
    /// A field with an invalid value.
    #[error("{origin}: {error}")]
    Invalid {
        /// File or scenario name.
        origin: String,
        /// Which field and why.
        error: ConfigError,
    },
    /// Unknown built-in name.
    #[error("unknown scenario `{0}`: expected a built-in name ({names}) or a path to a .toml file", names = BUILTINS.iter().map(|b| b.0).collect::<Vec<_>>().join(", "))]
    Unknown(String),
    /// The H∞ design of the observer gains failed.
    #[error("{origin}: observer gain design failed: {message}")]
    Design {
        /// File or scenario name.
        origin: String,
        /// The reason.
        message: String,
    },
}

/// Built-in scenarios: (name, TOML).
pub const BUILTINS: &[(&str, &str)] = &[
    ("paper", include_str!("../scenarios/paper.toml")),
    (
        "paper-nominal",
        include_str!("../scenarios/paper-nominal.toml"),
    ),
    (
        "paper-adaptive",
        include_str!("../scenarios/paper-adaptive.toml"),
    ),
    (
        "paper-seed-observer",
        include_str!("../scenarios/paper-seed-observer.toml"),
    ),
    (
        "adaptive-diamond",
        include_str!("../scenarios/adaptive-diamond.toml"),
    ),
    ("matlab-n5", include_str!("../scenarios/matlab-n5.toml")),
    ("matlab-n4", include_str!("../scenarios/matlab-n4.toml")),
    ("matlab-n3", include_str!("../scenarios/matlab-n3.toml")),
];

/// What a scenario turns into: the swarm configuration, its graph and the initial poses.
#[derive(Debug, Clone)]
pub struct Built {
    /// The scenario's name.
    pub name: String,
    /// Closed-loop configuration.
    pub config: SwarmConfig,
    /// Desired graph.
    pub graph: DiGraph,
    /// Initial poses.
    pub poses: Vec<Vector3<f64>>,
    /// Number of steps to take.
    pub steps: u64,
}

impl Scenario {
    /// Parses TOML text; `origin` names the file or built-in in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let s: Self = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().replace('\n', "\n  "),
        })?;
        // Validate eagerly so that a bad file fails before anything runs.
        s.build().map_err(|e| match e {
            ScenarioError::Invalid { error, .. } => ScenarioError::Invalid {
                origin: origin.to_string(),
                error,
            },
            other => other,
        })?;
        Ok(s)
    }

    /// A built-in scenario by name.
    pub fn builtin(name: &str) -> Result<Self, ScenarioError> {
        let text = builtin_text(name).ok_or_else(|| ScenarioError::Unknown(name.to_string()))?;
        Self::from_toml_str(text, name)
    }

    /// A built-in name, or else a path to a TOML file.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        if let Some(text) = builtin_text(name_or_path) {
            return Self::from_toml_str(text, name_or_path);
        }
        let path = Path::new(name_or_path);
        if path.extension().is_some_and(|e| e == "toml") || path.exists() {
            let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
                path: name_or_path.to_string(),
                source,
            })?;
            return Self::from_toml_str(&text, name_or_path);
        }
        Err(ScenarioError::Unknown(name_or_path.to_string()))
    }

    /// The scenario as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// Validates and converts to the core's configuration.
    pub fn build(&self) -> Result<Built, ScenarioError> {
        self.build_inner().map_err(|error| ScenarioError::Invalid {
            origin: self.name.clone(),
            error,
        })
    }

    fn build_inner(&self) -> Result<Built, ConfigError> {
        let n = self.robots.len();
        if n == 0 {
            return Err(ConfigError::new(
                "robots",
                "at least one [[robots]] entry",
                "none",
            ));
        }
        let mut poses = Vec::with_capacity(n);
        for (k, r) in self.robots.iter().enumerate() {
            let th = match (r.heading_rad, r.heading_deg) {
                (Some(t), None) => t,
                (None, Some(d)) => d * std::f64::consts::PI / 180.0,
                (None, None) => 0.0,
                (Some(_), Some(_)) => {
                    return Err(ConfigError::new(
                        format!("robots[{k}]"),
                        "either heading_rad or heading_deg",
                        "both",
                    ));
                }
            };
            poses.push(Vector3::new(r.position_m[0], r.position_m[1], th));
        }
        let pairs: Vec<(usize, usize)> = self
            .edges
            .iter()
            .map(|[a, b]| (a.wrapping_sub(1), b.wrapping_sub(1)))
            .collect();
        if let Some(k) = self.edges.iter().position(|[a, b]| *a == 0 || *b == 0) {
            return Err(ConfigError::new(
                format!("edges[{k}]"),
                format!("robot numbers between 1 and {n}"),
                format!("{:?}", self.edges[k]),
            ));
        }
        let graph = DiGraph::new(n, &pairs)?;
        let fov =
            Fov::new(self.fov.range_m, self.fov.half_aperture_deg.to_radians()).map_err(|e| {
                if e.field == "half_aperture_rad" {
                    ConfigError::new(
                        "fov.half_aperture_deg",
                        "a half-aperture in (0, 90) degrees",
                        self.fov.half_aperture_deg,
                    )
                } else {
                    e.within("fov")
                }
            })?;
        let potentials = PotentialParams {
            fov,
            lookahead_m: self.potentials.lookahead_m,
            sigma_sq_m2: self.potentials.sigma_sq_m2,
            matlab_far_side_half: self.compat.matlab_far_side_half,
        };
        potentials.validate().map_err(|e| e.within("potentials"))?;
        fov_core::error::positive("dt_s", self.dt_s)?;
        let steps = match self.steps {
            Some(s) => s,
            None => {
                fov_core::error::positive("t_final_s", self.t_final_s)?;
                (self.t_final_s / self.dt_s).round() as u64
            }
        };
        let integrator = match self.integrator.as_str() {
            "euler" => Integrator::Euler,
            "rk4" => Integrator::Rk4,
            other => {
                return Err(ConfigError::new(
                    "integrator",
                    "`euler` or `rk4`",
                    format!("`{other}`"),
                ));
            }
        };
        let mut leaders = Vec::new();
        for (k, l) in self.leaders.iter().enumerate() {
            let f = |e: ConfigError| e.within(&format!("leaders[{k}]"));
            let robot = robot_index(l.robot, n).map_err(f)?;
            let motion = match l.motion.as_str() {
                "velocity" => {
                    let v = l.velocity.ok_or_else(|| {
                        f(ConfigError::new(
                            "velocity",
                            "[vx_mps, vy_mps, yaw_rate_rps] for motion = \"velocity\"",
                            "nothing",
                        ))
                    })?;
                    LeaderMotion::Velocity {
                        vx_mps: v[0],
                        vy_mps: v[1],
                        yaw_rate_rps: v[2],
                    }
                }
                "unicycle" => LeaderMotion::Unicycle {
                    speed_mps: l.speed_mps.ok_or_else(|| {
                        f(ConfigError::new(
                            "speed_mps",
                            "a forward speed for motion = \"unicycle\"",
                            "nothing",
                        ))
                    })?,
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
                other => {
                    return Err(f(ConfigError::new(
                        "motion",
                        "`velocity` or `unicycle`",
                        format!("`{other}`"),
                    )));
                }
            };
            leaders.push(Leader { robot, motion });
        }
        let mut faults = Vec::new();
        for (k, fs) in self.faults.iter().enumerate() {
            let wrap = |e: ConfigError| e.within(&format!("faults[{k}]"));
            let signal = fault_signal(fs, self.dt_s).map_err(wrap)?;
            let target = match fs.target.as_str() {
                "sensor" => FaultTarget::Sensor,
                "actuator" => FaultTarget::Actuator,
                other => {
                    return Err(wrap(ConfigError::new(
                        "target",
                        "`sensor` or `actuator`",
                        format!("`{other}`"),
                    )));
                }
            };
            let axes = match fs.axes.as_str() {
                "x" => Axes::X,
                "y" => Axes::Y,
                "both" => Axes::Both,
                other => {
                    return Err(wrap(ConfigError::new(
                        "axes",
                        "`x`, `y` or `both`",
                        format!("`{other}`"),
                    )));
                }
            };
            if fs.robots.is_empty() {
                return Err(wrap(ConfigError::new(
                    "robots",
                    "at least one robot number",
                    "[]",
                )));
            }
            for &r in &fs.robots {
                let robot = robot_index(r, n).map_err(|e| wrap(e.within("robots")))?;
                let fault = Fault {
                    target,
                    robot,
                    axes,
                    signal,
                    start_s: fs.start_s,
                    end_s: fs.end_s.unwrap_or(f64::INFINITY),
                };
                fault.validate(n).map_err(wrap)?;
                faults.push(fault);
            }
        }
        let observer = match &self.observer {
            None => None,
            Some(o) => Some(observer_config(o).map_err(|e| e.within("observer"))?),
        };
        let adaptive = match &self.adaptive {
            None => None,
            Some(a) => {
                let mode = match a.mode.as_str() {
                    "regularized" => WMode::Regularized,
                    "paper" => WMode::Paper,
                    "off" => WMode::Off,
                    other => {
                        return Err(ConfigError::new(
                            "adaptive.mode",
                            "`regularized`, `paper` or `off`",
                            format!("`{other}`"),
                        ));
                    }
                };
                Some(AdaptiveConfig {
                    mode,
                    k_min: a.k_min,
                    k_max: a.k_max,
                    k_initial: a.k_initial,
                    eps_alpha: a.eps_alpha,
                    w_max: a.w_max,
                    ..AdaptiveConfig::default()
                })
            }
        };
        let leader_feedforward = match self.compat.leader_feedforward.as_str() {
            "off" => LeaderFeedforward::Off,
            "in-edge-descent" => LeaderFeedforward::InEdgeDescent,
            "matlab-cumulative" => LeaderFeedforward::MatlabCumulative,
            other => {
                return Err(ConfigError::new(
                    "compat.leader_feedforward",
                    "`off`, `in-edge-descent` or `matlab-cumulative`",
                    format!("`{other}`"),
                ));
            }
        };
        let config = SwarmConfig {
            potentials,
            k_p: self.control.k_p,
            k_theta: self.control.k_theta,
            dt_s: self.dt_s,
            integrator,
            edge_margin_m: self.control.edge_margin_m,
            leaders,
            compat: MatlabCompat {
                lagged_mask_and_spring: self.compat.lagged_mask_and_spring,
                spring_rest_length_m: self.compat.spring_rest_length_m,
                leader_feedforward,
            },
            faults,
            observer,
            adaptive,
        };
        // The core validates the rest (gains, bounds, windows) with field names.
        fov_core::swarm::Swarm::new(config.clone(), graph.clone(), &poses)?;
        Ok(Built {
            name: self.name.clone(),
            config,
            graph,
            poses,
            steps,
        })
    }
}

/// The TOML text of a built-in.
pub fn builtin_text(name: &str) -> Option<&'static str> {
    BUILTINS.iter().find(|b| b.0 == name).map(|b| b.1)
}

/// Names and one-line descriptions of the built-ins.
pub fn builtin_list() -> Vec<(&'static str, String)> {
    BUILTINS
        .iter()
        .map(|(name, text)| {
            let s: Scenario = toml::from_str(text).expect("built-in scenarios parse");
            (*name, s.description)
        })
        .collect()
}

fn robot_index(r: usize, n: usize) -> Result<usize, ConfigError> {
    if r >= 1 && r <= n {
        Ok(r - 1)
    } else {
        Err(ConfigError::new(
            "robot",
            format!("a robot number between 1 and {n}"),
            r,
        ))
    }
}

fn need(v: Option<f64>, field: &str, signal: &str) -> Result<f64, ConfigError> {
    v.ok_or_else(|| {
        ConfigError::new(
            field,
            format!("a value for signal = \"{signal}\""),
            "nothing",
        )
    })
}

fn fault_signal(fs: &FaultSection, dt_s: f64) -> Result<Signal, ConfigError> {
    let s = fs.signal.as_str();
    Ok(match s {
        "ramp" => Signal::Ramp {
            slope_per_s: need(fs.slope_per_s, "slope_per_s", s)?,
        },
        "sine" => Signal::Sine {
            amplitude: need(fs.amplitude, "amplitude", s)?,
            frequency_hz: need(fs.frequency_hz, "frequency_hz", s)?,
            phase_rad: fs.phase_rad.unwrap_or(0.0),
        },
        "step" => Signal::Step {
            value: need(fs.value, "value", s)?,
        },
        "constant" => Signal::Constant {
            value: need(fs.value, "value", s)?,
        },
        "noise" => Signal::Noise {
            std_dev: need(fs.std_dev, "std_dev", s)?,
            seed: fs.seed.unwrap_or(0),
            period_s: fs.period_s.unwrap_or(dt_s),
        },
        other => {
            return Err(ConfigError::new(
                "signal",
                "`ramp`, `sine`, `step`, `constant` or `noise`",
                format!("`{other}`"),
            ));
        }
    })
}

fn matrix(rows: [[f64; 2]; 2]) -> Matrix2<f64> {
    Matrix2::new(rows[0][0], rows[0][1], rows[1][0], rows[1][1])
}

fn observer_config(o: &ObserverSection) -> Result<ObserverConfig, ConfigError> {
    let (f1, f2) = match o.gains.as_str() {
        "fixed" => {
            let f = fov_core::error::finite("f", o.f.unwrap_or(2.0))?;
            let iso = Matrix2::identity() * f;
            (
                o.f1.map(matrix).unwrap_or(-iso),
                o.f2.map(matrix).unwrap_or(iso),
            )
        }
        "hinf" => crate::design::scenario_gains(o)?,
        other => {
            return Err(ConfigError::new(
                "gains",
                "`fixed` or `hinf`",
                format!("`{other}`"),
            ));
        }
    };
    Ok(ObserverConfig {
        f1,
        f2,
        drive_with_w: o.drive_with_w,
    })
}
