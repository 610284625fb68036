//! The sections of a scenario file, as serde types: one struct per TOML table, one enum per
//! enumerated field (an unknown value is refused by the parser, which lists the choices).

use fov_core::adaptive::AdaptiveConfig;
use fov_core::swarm::NetworkConfig;
use serde::{Deserialize, Serialize};

/// `integrator`: the ODE scheme of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IntegratorKind {
    /// Explicit Euler (the paper's and the MATLAB code's scheme).
    #[default]
    Euler,
    /// Classical 4th-order Runge–Kutta.
    Rk4,
}

/// `kernel`: the arithmetic of the step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum KernelKind {
    /// The C library's `exp`, `sin`, `cos`: every published number comes from it.
    #[default]
    Exact,
    /// Branch-free polynomials for `exp` and (cos, sin), within 2 units in the last place, and
    /// subnormal state entries set to zero: faster, deterministic on any thread count, not the
    /// same bits as `exact`. Plain law only
    /// (absolute sensing, no observer, no sensor faults, no adaptive gains, no MATLAB switch).
    Fast,
}

impl KernelKind {
    /// The core's [`Kernel`](fov_core::swarm::Kernel).
    pub fn core(self) -> fov_core::swarm::Kernel {
        match self {
            Self::Exact => fov_core::swarm::Kernel::Exact,
            Self::Fast => fov_core::swarm::Kernel::Fast,
        }
    }

    /// Whether this is the default (exact).
    pub fn is_exact(&self) -> bool {
        *self == Self::Exact
    }
}

/// `leaders[k].motion`: how a leader's exogenous input is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MotionKind {
    /// A constant world-frame velocity `[ẋ, ẏ, θ̇]` (`velocity`).
    Velocity,
    /// A unicycle at `speed_mps` with yaw-rate windows (`turns`).
    Unicycle,
}

/// `faults[k].target`: where the fault enters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetKind {
    /// Absolute position sensor: p̂ = p + δ.
    Sensor,
    /// Actuator: ṗ = u + δ.
    Actuator,
    /// The FOV measurement z_ij of the listed `edges` (body frame of the tail).
    Camera,
}

/// `faults[k].axes`: which position axes the fault acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AxesKind {
    /// x only.
    X,
    /// y only.
    Y,
    /// x and y (the default).
    #[default]
    Both,
}

/// `faults[k].signal`: the fault's time signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SignalKind {
    /// slope_per_s · (t − start_s).
    Ramp,
    /// amplitude · sin(2π·frequency_hz·t + phase_rad).
    Sine,
    /// value from start_s on.
    Step,
    /// value over the whole window.
    Constant,
    /// Gaussian, std_dev, held for period_s, from seed.
    Noise,
    /// First-order Gauss–Markov (exponentially correlated) noise: std_dev, correlation time
    /// tau_s, sampled every period_s and held, from seed.
    #[serde(rename = "gauss_markov")]
    GaussMarkov,
    /// Camera only: no measurement over the window.
    Dropout,
    /// Camera only: the perceived neighbour pushed toward its nearest FOV side at `rate_mps`
    /// (at most `max_m`).
    Spoof,
}

impl SignalKind {
    /// Whether the signal is random noise (`noise` or `gauss_markov`), whose seed a campaign
    /// draws afresh per run.
    pub fn is_noise(self) -> bool {
        matches!(self, Self::Noise | Self::GaussMarkov)
    }

    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ramp => "ramp",
            Self::Sine => "sine",
            Self::Step => "step",
            Self::Constant => "constant",
            Self::Noise => "noise",
            Self::GaussMarkov => "gauss_markov",
            Self::Dropout => "dropout",
            Self::Spoof => "spoof",
        }
    }
}

/// `observer.gains`: where the observer gains come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GainsKind {
    /// Given: `f` (F2 = f·I, F1 = −F2) or `f1`/`f2`.
    #[default]
    Fixed,
    /// Synthesised by the H∞ design (paper §V, Lemma 1) from `design_a`, `design_gamma`,
    /// `design_r`, once when the scenario is built.
    Hinf,
}

/// `adaptive.mode`: the cancellation term w of the adaptive law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AdaptiveMode {
    /// Tikhonov-regularised w (this project's default).
    #[default]
    Regularized,
    /// The paper's exact w = c/α (singular where α = 0).
    Paper,
    /// No cancellation term.
    Off,
}

/// `compat.leader_feedforward`: the leaders' feed-forward into their followers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FeedforwardKind {
    /// None (the paper).
    #[default]
    Off,
    /// Along the in-edge descent direction.
    InEdgeDescent,
    /// The MATLAB code's cumulative feed-forward.
    MatlabCumulative,
}

/// `[fov]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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
#[serde(default, deny_unknown_fields)]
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
#[serde(default, deny_unknown_fields)]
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
    #[serde(deserialize_with = "exact_len::array")]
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
    pub motion: MotionKind,
    /// `velocity`: [ẋ, ẏ, θ̇].
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "exact_len::option_array"
    )]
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
    /// `sensor` (p̂ = p + δ), `actuator` (ṗ = u + δ) or `camera` (z_ij + δ, on `edges`).
    pub target: TargetKind,
    /// Robot numbers the fault applies to (each gets its own copy); sensor and actuator faults.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub robots: Vec<usize>,
    /// Desired edges `[i, j]` (robot i sees robot j) a camera fault applies to (each gets its
    /// own copy).
    #[serde(
        default,
        skip_serializing_if = "Vec::is_empty",
        deserialize_with = "exact_len::vec_of_arrays"
    )]
    pub edges: Vec<[usize; 2]>,
    /// `x`, `y` or `both` (default).
    #[serde(default)]
    pub axes: AxesKind,
    /// `ramp`, `sine`, `step`, `constant`, `noise` or `gauss_markov` (camera faults also
    /// `dropout`, `spoof`).
    pub signal: SignalKind,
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
    /// Correlation time of Gauss–Markov noise (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_s: Option<f64>,
    /// Spoofing rate (m/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_mps: Option<f64>,
    /// Largest spoofing push (m); unbounded when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_m: Option<f64>,
    /// Window start (s).
    #[serde(default)]
    pub start_s: f64,
    /// Window end (s); open when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_s: Option<f64>,
}

/// `[observer]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverSection {
    /// `fixed` (F1, F2 given, or F2 = f·I, F1 = −F2 from `f`) or `hinf` (synthesised).
    #[serde(default)]
    pub gains: GainsKind,
    /// `fixed`: isotropic gain f (F2 = f·I, F1 = −f·I); default 2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f: Option<f64>,
    /// `fixed`: F1 as 2×2 rows (overrides f).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "exact_len::option_matrix"
    )]
    pub f1: Option<[[f64; 2]; 2]>,
    /// `fixed`: F2 as 2×2 rows (overrides f).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "exact_len::option_matrix"
    )]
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

/// `[adaptive]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveSection {
    /// `regularized` (default), `paper` or `off`.
    #[serde(default)]
    pub mode: AdaptiveMode,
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

/// `sensing.model`: what the law reads of its neighbours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensingModel {
    /// Absolute positions (the observer's estimates, or the measurements): the paper's model.
    #[default]
    Absolute,
    /// The body-frame FOV measurements z_ij alone.
    Relative,
}

/// `[sensing]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensingSection {
    /// `absolute` (default) or `relative`.
    #[serde(default)]
    pub model: SensingModel,
}

/// `[detector]` (present = on); every field has a default.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorSection {
    /// χ² window (s; default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_s: Option<f64>,
    /// Design false-alarm rate of the swarm (per hour; default 0.01).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub false_alarms_per_hour: Option<f64>,
    /// σ of the absolute position measurement per axis (m; default 0.01).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_sigma_m: Option<f64>,
    /// σ of the FOV measurement per axis (m; default 0.01).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_sigma_m: Option<f64>,
    /// Time constant of the motion residual's dead-reckoning filter (s; default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion_time_constant_s: Option<f64>,
    /// A fixed χ² threshold per test (instead of the one derived from the rate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f64>,
    /// `given` (default) or `estimated`: the noise model of the tests.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<DetectorNoiseKind>,
}

/// `detector.noise`: the noise model of the detector's tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DetectorNoiseKind {
    /// White noise of the stated `sensor_sigma_m` and `camera_sigma_m` (default).
    #[default]
    Given,
    /// Each residual estimates its noise level and correlation online.
    Estimated,
}

/// `reaction.camera`: what the tail of an edge under a camera alarm reads instead of its camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraReactionKind {
    /// R(θ_i)ᵀ(p̂_j − p̂_i) from the broadcast absolute measurements (default).
    #[default]
    Broadcast,
    /// Keep the camera.
    Off,
}

/// `reaction.sensor`: what the others do with the broadcasts of a robot under a sensor alarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorReactionKind {
    /// Stop using them while the alarm stands (default).
    #[default]
    Distrust,
    /// Keep using them.
    Off,
}

/// `[reaction]` (present = on; needs `[detector]`); every field has a default.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReactionSection {
    /// `broadcast` (default) or `off`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraReactionKind>,
    /// `distrust` (default) or `off`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorReactionKind>,
    /// Quiet time before a reaction ends (s; default 3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold_s: Option<f64>,
}

/// `[network]` (present = on): the network the detector's and the reactions' messages cross;
/// every field has a default (absent: the ideal network, every message at once).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkSection {
    /// Messages per second per robot, in (0, 1/dt_s] (Hz; default 1/dt_s, one per step).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    /// Smallest latency (s; default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_s: Option<f64>,
    /// Width of the uniform jitter added to the latency (s; default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jitter_s: Option<f64>,
    /// Probability that a message is lost on a link, in [0, 1) (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<f64>,
    /// Seed of the loss and jitter draws (default 0; a campaign gives each run its own).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

impl NetworkSection {
    /// The core's network at the step `dt_s`, the defaults filled in (`rate_hz` = 1/dt_s,
    /// no delay, no jitter, no loss, seed 0).
    pub fn config(&self, dt_s: f64) -> NetworkConfig {
        let ideal = NetworkConfig::ideal(dt_s);
        NetworkConfig {
            rate_hz: self.rate_hz.unwrap_or(ideal.rate_hz),
            delay_s: self.delay_s.unwrap_or(ideal.delay_s),
            jitter_s: self.jitter_s.unwrap_or(ideal.jitter_s),
            loss: self.loss.unwrap_or(ideal.loss),
            seed: self.seed.unwrap_or(ideal.seed),
        }
    }
}

/// `[compat]`: the authors' MATLAB quirks (all off by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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
    #[serde(default)]
    pub leader_feedforward: FeedforwardKind,
}
impl Default for CompatSection {
    fn default() -> Self {
        Self {
            matlab_far_side_half: false,
            lagged_mask_and_spring: false,
            spring_rest_length_m: None,
            leader_feedforward: FeedforwardKind::Off,
        }
    }
}

/// Fixed-size arrays that refuse extra elements: the TOML deserializer hands a `[T; N]` the
/// first N elements of a longer array and drops the rest, so `position_m = [1, 2, 3]` would
/// load as `[1, 2]`. These read the whole array and check its length.
pub(super) mod exact_len {
    use serde::de::{Deserialize, Deserializer, Error};

    struct Exact<T, const N: usize>([T; N]);

    impl<'de, T: Deserialize<'de>, const N: usize> Deserialize<'de> for Exact<T, N> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            let v = Vec::<T>::deserialize(d)?;
            let len = v.len();
            v.try_into().map(Exact).map_err(|_| {
                D::Error::invalid_length(len, &format!("an array of {N} elements").as_str())
            })
        }
    }

    /// `[T; N]`.
    pub fn array<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
        d: D,
    ) -> Result<[T; N], D::Error> {
        Exact::<T, N>::deserialize(d).map(|a| a.0)
    }

    /// `Option<[T; N]>`.
    pub fn option_array<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
        d: D,
    ) -> Result<Option<[T; N]>, D::Error> {
        Option::<Exact<T, N>>::deserialize(d).map(|a| a.map(|a| a.0))
    }

    /// `Option<[[f64; 2]; 2]>`.
    pub fn option_matrix<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<[[f64; 2]; 2]>, D::Error> {
        Option::<Exact<Exact<f64, 2>, 2>>::deserialize(d).map(|m| m.map(|m| m.0.map(|r| r.0)))
    }

    /// `Vec<[T; N]>`.
    pub fn vec_of_arrays<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
        d: D,
    ) -> Result<Vec<[T; N]>, D::Error> {
        Vec::<Exact<T, N>>::deserialize(d).map(|v| v.into_iter().map(|a| a.0).collect())
    }
}

/// `formation.kind`: which generated swarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FormationKind {
    /// Robot k sees robot k + 1 along +x; the last robot leads. Passes Theorem 1.
    Chain,
    /// An in-tree toward robot 1's root with `branching` children per robot; the root leads.
    /// Passes Theorem 1 only while shallow (see `fov_core::formation::tree`).
    Tree,
    /// A platoon of `rows` rows (chains side by side; with `cross_links`, rows linked toward
    /// one leader, which fails Theorem 1 from 2 × 2 on).
    Lattice,
}

/// `[formation]`: a generated swarm instead of `[[robots]]` and `edges`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationSection {
    /// `chain`, `tree` or `lattice`.
    pub kind: FormationKind,
    /// Number of robots.
    pub robots: usize,
    /// Distance between a robot and the one it sees (m).
    pub spacing_m: f64,
    /// `tree`: children per robot (default 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub branching: Option<usize>,
    /// `lattice`: rows, between 1 and `robots - 1` (default 2, or 1 for 1 or 2 robots).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rows: Option<usize>,
    /// `lattice`: link the rows toward one leader (default false).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub cross_links: bool,
    /// Smallest side distance every desired edge must start with (m; default 0.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin_m: Option<f64>,
    /// Forward speed of the generated leaders when `[[leaders]]` is absent (m/s; default 0.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub leader_speed_mps: Option<f64>,
}
