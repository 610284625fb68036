//! Building [`Dynamics`]: the configuration validated against the graph (errors name the
//! field), the indices of the hot loop, and the setters that replace faults and leader motions.

use super::*;

impl Dynamics {
    /// Validates `config` against `graph` and builds the indices of the hot loop.
    ///
    /// Errors name the field.
    pub fn new(config: SwarmConfig, graph: DiGraph) -> Result<Self, ConfigError> {
        let n = graph.robots();
        let m = graph.edge_count();
        config
            .potentials
            .validate()
            .map_err(|e| e.within("potentials"))?;
        positive("k_p", config.k_p)?;
        positive("k_theta", config.k_theta)?;
        positive("dt_s", config.dt_s)?;
        non_negative("edge_margin_m", config.edge_margin_m)?;
        let mut leader_of = vec![None; n];
        for (k, l) in config.leaders.iter().enumerate() {
            if l.robot >= n {
                return Err(ConfigError::new(
                    format!("leaders[{k}].robot"),
                    format!("a robot number between 1 and {n}"),
                    l.robot + 1,
                ));
            }
            if leader_of[l.robot].is_some() {
                return Err(ConfigError::new(
                    format!("leaders[{k}].robot"),
                    "each robot listed as leader at most once",
                    l.robot + 1,
                ));
            }
            l.motion
                .validate()
                .map_err(|e| e.within(&format!("leaders[{k}]")))?;
            leader_of[l.robot] = Some(k);
        }
        for (k, f) in config.faults.iter().enumerate() {
            f.validate(n)
                .map_err(|e| e.within(&format!("faults[{k}]")))?;
        }
        if let Some(r) = config.compat.spring_rest_length_m {
            positive("compat.spring_rest_length_m", r)?;
        }
        if config.compat.lagged_mask_and_spring && config.integrator != Integrator::Euler {
            return Err(ConfigError::new(
                "integrator",
                "`euler` when compat.lagged_mask_and_spring is on (the MATLAB lag is defined per Euler step)",
                "rk4",
            ));
        }
        if let Some(obs) = &config.observer
            && !(obs.f1.iter().chain(obs.f2.iter()).all(|v| v.is_finite()))
        {
            return Err(ConfigError::new(
                "observer",
                "finite gains F1, F2",
                "a non-finite entry",
            ));
        }
        if let Some(a) = &config.adaptive {
            let f = |e: ConfigError| e.within("adaptive");
            positive("k_min", a.k_min).map_err(f)?;
            positive("k_max", a.k_max).map_err(f)?;
            if a.k_max < a.k_min {
                return Err(f(ConfigError::new(
                    "k_max",
                    format!("k_max >= k_min = {}", a.k_min),
                    a.k_max,
                )));
            }
            if !(a.k_initial >= a.k_min && a.k_initial <= a.k_max) {
                return Err(f(ConfigError::new(
                    "k_initial",
                    format!("a value in [k_min, k_max] = [{}, {}]", a.k_min, a.k_max),
                    a.k_initial,
                )));
            }
            positive("eps_alpha", a.eps_alpha).map_err(f)?;
            positive("w_max", a.w_max).map_err(f)?;
            non_negative("alpha_singular_tol", a.alpha_singular_tol).map_err(f)?;
        }
        let relative = config.sensing == Sensing::Relative;
        if relative {
            let c = &config.compat;
            let quirk = if config.potentials.matlab_far_side_half {
                Some("compat.matlab_far_side_half")
            } else if c.lagged_mask_and_spring {
                Some("compat.lagged_mask_and_spring")
            } else if c.spring_rest_length_m.is_some() {
                Some("compat.spring_rest_length_m")
            } else if c.leader_feedforward == LeaderFeedforward::MatlabCumulative {
                Some("compat.leader_feedforward")
            } else {
                None
            };
            if let Some(field) = quirk {
                return Err(ConfigError::new(
                    field,
                    "its default with relative sensing (the MATLAB behaviours are defined on absolute positions)",
                    "a MATLAB switch",
                ));
            }
        }
        let camera = CameraIndex::new(&config.camera_faults, &graph)?;
        let layout = Layout::new(n, m, config.adaptive.is_some(), config.observer.is_some());
        let has_sensor_faults = config
            .faults
            .iter()
            .any(|f| f.target == FaultTarget::Sensor);
        let sensor = FaultIndex::new(&config.faults, FaultTarget::Sensor, n);
        let actuator = FaultIndex::new(&config.faults, FaultTarget::Actuator, n);
        let fault_twin = fault_twins(&config.faults);
        let fault_streams = NoiseStreams::of_faults(&config.faults);
        let camera_streams = NoiseStreams::of_cameras(&config.camera_faults);
        let tail = graph.edges().iter().map(|e| e.tail).collect();
        let head = graph.edges().iter().map(|e| e.head).collect();
        let (ready_start, ready_edge) = ready_lists(&graph);
        let mut mon_ready = Vec::with_capacity(n);
        let mut upto = 0;
        for v in 0..n {
            upto = graph.in_neighbors(v).fold(upto.max(v), usize::max);
            mon_ready.push(upto);
        }
        let lag = mon_ready.iter().enumerate().map(|(v, &r)| r - v).max();
        let mon_slot_mask = match lag {
            Some(lag) if lag + fused::BLOCK_ROBOTS <= MON_RING => MON_RING - 1,
            _ => usize::MAX,
        };
        let gather_ranges = (0..n)
            .map(|v| {
                let out = graph.out_edges(v);
                let ins = graph.in_range(v);
                let before = graph.in_edges(v).partition_point(|&e| e < out.start);
                [out.start, out.end, ins.start, ins.start + before, ins.end]
            })
            .collect();
        let d = Self {
            cfg: config,
            graph,
            layout,
            leader_of,
            has_sensor_faults,
            sensor,
            actuator,
            fault_twin,
            fault_streams,
            camera_streams,
            faults_id: layout::next_faults_id(),
            camera_id: layout::next_faults_id(),
            camera,
            relative,
            tail,
            head,
            ready_start,
            ready_edge,
            mon_ready,
            mon_slot_mask,
            gather_ranges,
            substitute: vec![None; m],
            substitutes_on: 0,
        };
        d.check_kernel(has_sensor_faults)?;
        Ok(d)
    }

    /// Refuses [`Kernel::Fast`] where the step would not be the fused step (with sensor faults
    /// present when `sensor_faults`): its arithmetic is defined for the plain law only.
    fn check_kernel(&self, sensor_faults: bool) -> Result<(), ConfigError> {
        if self.cfg.kernel != Kernel::Fast {
            return Ok(());
        }
        match self.not_fused_because(sensor_faults) {
            Some(why) => Err(fast_kernel_refused(why)),
            None => Ok(()),
        }
    }

    /// What keeps the configuration from the fused step, with sensor faults present when
    /// `sensor_faults` (so that a fault set can be judged before it is installed): `None` when
    /// the fused step applies, else the first obstacle.
    pub(super) fn not_fused_because(&self, sensor_faults: bool) -> Option<FusedObstacle> {
        fused_obstacle_with(&self.cfg, sensor_faults)
    }

    /// The configuration.
    pub fn config(&self) -> &SwarmConfig {
        &self.cfg
    }

    /// Replaces the exogenous motion of leader `leader_robot` (0-based). Refuses a robot that is
    /// not a leader and an invalid motion; nothing changes then.
    pub fn set_leader_motion(
        &mut self,
        leader_robot: usize,
        motion: LeaderMotion,
    ) -> Result<(), ConfigError> {
        let n = self.graph.robots();
        let Some(k) = self.leader_of.get(leader_robot).copied().flatten() else {
            let leaders: Vec<String> = self
                .cfg
                .leaders
                .iter()
                .map(|l| (l.robot + 1).to_string())
                .collect();
            return Err(ConfigError::new(
                "robot",
                format!(
                    "a leader's robot number (leaders: {}; robots 1 to {n})",
                    if leaders.is_empty() {
                        "none".to_string()
                    } else {
                        leaders.join(", ")
                    }
                ),
                leader_robot + 1,
            ));
        };
        motion.validate()?;
        self.cfg.leaders[k].motion = motion;
        Ok(())
    }

    /// Replaces every fault (validated as in [`Dynamics::new`]) and rebuilds the per-robot fault
    /// indices; on error nothing changes.
    pub fn set_faults(&mut self, faults: Vec<Fault>) -> Result<(), ConfigError> {
        let n = self.graph.robots();
        for (k, f) in faults.iter().enumerate() {
            f.validate(n)
                .map_err(|e| e.within(&format!("faults[{k}]")))?;
        }
        let sensor_faults = faults.iter().any(|f| f.target == FaultTarget::Sensor);
        self.check_kernel(sensor_faults)?;
        self.has_sensor_faults = sensor_faults;
        self.sensor = FaultIndex::new(&faults, FaultTarget::Sensor, n);
        self.actuator = FaultIndex::new(&faults, FaultTarget::Actuator, n);
        self.fault_twin = fault_twins(&faults);
        self.fault_streams = NoiseStreams::of_faults(&faults);
        self.faults_id = layout::next_faults_id();
        self.cfg.faults = faults;
        Ok(())
    }

    /// Replaces every camera fault (validated as in [`Dynamics::new`]); on error nothing
    /// changes.
    pub fn set_camera_faults(&mut self, faults: Vec<CameraFault>) -> Result<(), ConfigError> {
        self.camera = CameraIndex::new(&faults, &self.graph)?;
        self.camera_streams = NoiseStreams::of_cameras(&faults);
        self.camera_id = layout::next_faults_id();
        self.cfg.camera_faults = faults;
        Ok(())
    }

    /// Replaces what the law of edge `e` reads, from the next evaluation on: the broadcast form
    /// of [`Substitute`] with `Some`, the camera with `None`.
    /// Only relative sensing reads it. `e` must be an edge of the graph.
    pub fn set_substitute(&mut self, e: usize, substitute: Option<Substitute>) {
        let slot = &mut self.substitute[e];
        match (slot.is_some(), substitute.is_some()) {
            (false, true) => self.substitutes_on += 1,
            (true, false) => self.substitutes_on -= 1,
            _ => {}
        }
        *slot = substitute;
    }

    /// What edge `e`'s law reads instead of its camera, if anything.
    pub fn substitute(&self, e: usize) -> Option<&Substitute> {
        self.substitute[e].as_ref()
    }
}

/// What keeps a configuration from the fused step of the plain law (the law reads the true
/// positions in absolute sensing, without adaptive gains or MATLAB switches), and so from
/// [`Kernel::Fast`], whose arithmetic is defined for that step only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FusedObstacle {
    /// [`Sensing::Relative`]: the law reads body-frame measurements.
    RelativeSensing,
    /// [`SwarmConfig::observer`]: the law reads the observer's estimates.
    Observer,
    /// A [`FaultTarget::Sensor`] fault: the law reads measured positions.
    SensorFault,
    /// [`SwarmConfig::adaptive`] gains.
    AdaptiveGains,
    /// A MATLAB switch ([`SwarmConfig::compat`] or the far side's half weight).
    MatlabSwitch,
}

impl std::fmt::Display for FusedObstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::RelativeSensing => "relative sensing",
            Self::Observer => "an observer",
            Self::SensorFault => "a sensor fault",
            Self::AdaptiveGains => "adaptive gains",
            Self::MatlabSwitch => "a MATLAB switch",
        })
    }
}

/// The first [`FusedObstacle`] of `cfg` (sensor faults from `cfg.faults`), `None` when its step
/// is the fused step; in the order relative sensing, observer, sensor fault, adaptive gains,
/// MATLAB switch.
pub fn fused_obstacle(cfg: &SwarmConfig) -> Option<FusedObstacle> {
    let sensor_faults = cfg.faults.iter().any(|f| f.target == FaultTarget::Sensor);
    fused_obstacle_with(cfg, sensor_faults)
}

/// [`fused_obstacle`] with sensor faults present when `sensor_faults`.
fn fused_obstacle_with(cfg: &SwarmConfig, sensor_faults: bool) -> Option<FusedObstacle> {
    if cfg.sensing == Sensing::Relative {
        Some(FusedObstacle::RelativeSensing)
    } else if cfg.observer.is_some() {
        Some(FusedObstacle::Observer)
    } else if sensor_faults {
        Some(FusedObstacle::SensorFault)
    } else if cfg.adaptive.is_some() {
        Some(FusedObstacle::AdaptiveGains)
    } else if cfg.compat != crate::config::MatlabCompat::default()
        || cfg.potentials.matlab_far_side_half
    {
        Some(FusedObstacle::MatlabSwitch)
    } else {
        None
    }
}

/// The refusal of [`Kernel::Fast`] where `obstacle` (its description, e.g. a
/// [`FusedObstacle`]) keeps the step from the fused step.
pub fn fast_kernel_refused(obstacle: impl std::fmt::Display) -> ConfigError {
    ConfigError::new(
        "kernel",
        "\"exact\" here (\"fast\" covers the plain law: absolute sensing, no observer, no sensor faults, no adaptive gains, no MATLAB switch)",
        format!("\"fast\" with {obstacle}"),
    )
}
