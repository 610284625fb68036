//! [`Scenario::validate`]: every value against its range, every error naming the full field
//! path as written in the file (`control.k_p`, `faults[1].amplitude`, `robots[2].position_m`).
//! A fault's own fields are checked in `fault`.

mod fault;

use super::{
    DetectorNoiseKind, FeedforwardKind, FormationKind, FormationSection, GainsKind, IntegratorKind,
    MotionKind, Scenario, SensingModel,
};
use fault::validate_fault;
use fov_core::ConfigError;
use fov_core::detector::{DetectorConfig, ESTIMATE_MIN_WINDOW_STEPS, round_steps};
use fov_core::network::Network;
use std::collections::BTreeSet;
use std::f64::consts::{FRAC_PI_2, PI};

/// The default of the top-level `max_steps`: a run of more steps is refused before it starts.
pub const DEFAULT_MAX_STEPS: u64 = 100_000_000;
/// The largest `max_steps` a file may set.
pub const MAX_STEPS_CEILING: u64 = 1_000_000_000_000;
/// The default `formation.margin_m` (m).
pub const DEFAULT_FORMATION_MARGIN_M: f64 = 0.1;
/// The default `formation.leader_speed_mps`.
pub const DEFAULT_LEADER_SPEED_MPS: f64 = 0.1;
/// The largest `threads`.
pub const MAX_THREADS: usize = 1024;

/// The most threads a run or a campaign starts here: 4 per CPU, at most [`MAX_THREADS`]. A
/// file's larger `threads` runs on this many, with a warning (`threads-above-cpus`): the
/// trajectory is the same for every thread count, and a file travels between machines.
pub fn max_threads() -> usize {
    let cpus = std::thread::available_parallelism().map_or(1, usize::from);
    cpus.saturating_mul(4).min(MAX_THREADS)
}
/// The largest `formation.robots`.
pub const MAX_FORMATION_ROBOTS: usize = 10_000_000;
/// Memory a run takes per robot, as [`check_memory`] reckons it (bytes; measured: about 700 for
/// a chain of 10^7 robots, 650 for 10^5 with the process's fixed part).
pub const BYTES_PER_ROBOT: usize = 800;
/// The largest seed (TOML integers are i64).
pub const MAX_SEED: u64 = i64::MAX as u64;

/// Refuses `robots` robots when this process cannot allocate their memory (about
/// [`BYTES_PER_ROBOT`] each) before anything is built: an allocation that fails later ends the
/// process with an abort and no message. The probe reserves address space only (no page is
/// touched), so it fails where the address-space limit (`ulimit -v`) or the system's
/// overcommit rule would refuse the run's allocations. Part of [`Scenario::validate`], so it
/// asks only for the swarm's own bytes: a campaign's runs are validated beside other runs,
/// whose memory its plan has counted already. A command about to run one scenario alone asks
/// [`check_room`] as well.
pub fn check_memory(field: &str, robots: usize) -> Result<(), ConfigError> {
    let bytes = robots.saturating_mul(BYTES_PER_ROBOT);
    if crate::memory::reservable(bytes as u64) {
        return Ok(());
    }
    Err(ConfigError::new(
        field,
        format!(
            "a swarm this process can allocate (about {BYTES_PER_ROBOT} bytes per robot: \
             {:.1} GB here, which could not be reserved)",
            bytes as f64 / 1e9
        ),
        robots,
    ))
}

/// The whole room a run of `robots` robots takes in this process, checked before it is built:
/// the swarm's memory against what the system states available
/// ([`crate::memory::available_bytes`]) and about twice as much address space plus 66 MiB
/// (capacity reserved ahead of use, the step threads' stacks and allocator arenas) by
/// reserving it ([`crate::memory::check_with`]; no page is touched). A chain of 2·10⁵ robots
/// under `ulimit -v 500000` passed [`check_memory`] and then aborted.
pub fn check_room(field: &str, robots: usize) -> Result<(), ConfigError> {
    let bytes = (robots as u64).saturating_mul(BYTES_PER_ROBOT as u64);
    let address = bytes.saturating_mul(2).saturating_add(66 << 20);
    crate::memory::check_with(bytes, address).map_err(|short| {
        ConfigError::new(
            field,
            format!(
                "a swarm this process can hold (about {BYTES_PER_ROBOT} bytes per robot: {short})"
            ),
            robots,
        )
    })
}

fn positive(field: impl Into<String>, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(field, "a finite number > 0", v))
    }
}

fn non_negative(field: impl Into<String>, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(field, "a finite number >= 0", v))
    }
}

fn finite(field: impl Into<String>, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::new(field, "a finite number", v))
    }
}

/// Every entry finite; an error names the entry (`robots[2].position_m[1]`).
fn finite_all(field: impl Into<String>, v: &[f64]) -> Result<(), ConfigError> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(k) => Err(ConfigError::new(
            format!("{}[{k}]", field.into()),
            "a finite number",
            v[k],
        )),
    }
}

/// Refuses a field that was given but does not apply: `given` names it as written, `applies`
/// says where it does (`motion = "unicycle"`), `here` what the section is (`motion = "velocity"`).
fn not_here(field: String, given: bool, applies: &str, here: &str) -> Result<(), ConfigError> {
    if given {
        Err(ConfigError::new(
            field,
            format!("no such field with {here} (it applies to {applies} only)"),
            "a value",
        ))
    } else {
        Ok(())
    }
}

fn robot_number(field: impl Into<String>, r: usize, n: usize) -> Result<(), ConfigError> {
    if (1..=n).contains(&r) {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("a robot number between 1 and {n}"),
            r,
        ))
    }
}

impl Scenario {
    /// Checks every field; the first error names its full path, what was expected and what
    /// was found. A scenario that passes builds ([`Scenario::build`]) unless its H∞ design
    /// fails.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_name()?;
        self.validate_steps()?;
        let n = self.robot_count();
        if self.threads > MAX_THREADS {
            return Err(ConfigError::new(
                "threads",
                format!("0 (automatic) or a thread count of at most {MAX_THREADS}"),
                self.threads,
            ));
        }
        if let Some(f) = &self.formation {
            if !self.robots.is_empty() || !self.edges.is_empty() {
                return Err(ConfigError::new(
                    "formation",
                    "either a [formation] or [[robots]] with edges, not both",
                    "both",
                ));
            }
            if f.robots == 0 || f.robots > MAX_FORMATION_ROBOTS {
                return Err(ConfigError::new(
                    "formation.robots",
                    format!("a number of robots between 1 and {MAX_FORMATION_ROBOTS}"),
                    f.robots,
                ));
            }
            if let Some(v) = f.leader_speed_mps {
                finite("formation.leader_speed_mps", v)?;
                if !self.leaders.is_empty() {
                    return Err(ConfigError::new(
                        "formation.leader_speed_mps",
                        "no leader_speed_mps beside [[leaders]] (the [[leaders]] set the \
                         leaders' motion)",
                        format!(
                            "leader_speed_mps = {v} and {} [[leaders]]",
                            self.leaders.len()
                        ),
                    ));
                }
            }
            check_memory("formation.robots", f.robots)?;
            let at = |name: &str| format!("formation.{name}");
            let (chain, tree, lattice) =
                ("kind = \"chain\"", "kind = \"tree\"", "kind = \"lattice\"");
            let here = match f.kind {
                FormationKind::Chain => chain,
                FormationKind::Tree => tree,
                FormationKind::Lattice => lattice,
            };
            if f.kind != FormationKind::Tree {
                not_here(at("branching"), f.branching.is_some(), tree, here)?;
            }
            if f.kind != FormationKind::Lattice {
                not_here(at("rows"), f.rows.is_some(), lattice, here)?;
                not_here(at("cross_links"), f.cross_links, lattice, here)?;
            }
            // The generator checks the geometry (every edge inside its FOV, with the margin).
            self.generate_formation(f)?;
        }
        positive("fov.range_m", self.fov.range_m)?;
        let a = self.fov.half_aperture_deg;
        // The radian value is what the core checks: a tiny angle can round to 0 rad.
        let rad = a.to_radians();
        if !(a.is_finite() && a > 0.0 && a < 90.0 && rad > 0.0 && rad < FRAC_PI_2) {
            return Err(ConfigError::new(
                "fov.half_aperture_deg",
                "a half-aperture in (0, 90) degrees",
                a,
            ));
        }
        positive("potentials.lookahead_m", self.potentials.lookahead_m)?;
        positive("potentials.sigma_sq_m2", self.potentials.sigma_sq_m2)?;
        positive("control.k_p", self.control.k_p)?;
        positive("control.k_theta", self.control.k_theta)?;
        non_negative("control.edge_margin_m", self.control.edge_margin_m)?;
        if n == 0 {
            return Err(ConfigError::new(
                "robots",
                "at least one [[robots]] entry, or a [formation]",
                "nothing",
            ));
        }
        check_memory("robots", self.robots.len())?;
        for (k, r) in self.robots.iter().enumerate() {
            finite_all(format!("robots[{k}].position_m"), &r.position_m)?;
            match (r.heading_rad, r.heading_deg) {
                (Some(_), Some(_)) => {
                    return Err(ConfigError::new(
                        format!("robots[{k}]"),
                        "either heading_rad or heading_deg",
                        "both",
                    ));
                }
                (Some(t), None) => finite(format!("robots[{k}].heading_rad"), t)?,
                (None, Some(d)) => {
                    // As converted by `build`: d·π overflows for |d| above about 5.7e307.
                    if !(d * PI / 180.0).is_finite() {
                        return Err(ConfigError::new(
                            format!("robots[{k}].heading_deg"),
                            "a finite number of degrees whose value in radians, deg·π/180, is finite",
                            d,
                        ));
                    }
                }
                (None, None) => {}
            }
        }
        let mut seen = BTreeSet::new();
        for (k, &[i, j]) in self.edges.iter().enumerate() {
            for v in [i, j] {
                if !(1..=n).contains(&v) {
                    return Err(ConfigError::new(
                        format!("edges[{k}]"),
                        format!("robot numbers between 1 and {n}"),
                        format!("[{i}, {j}] (robot {v} does not exist)"),
                    ));
                }
            }
            if i == j {
                return Err(ConfigError::new(
                    format!("edges[{k}]"),
                    "an edge between two different robots",
                    format!("the self-loop [{i}, {j}]"),
                ));
            }
            if !seen.insert((i, j)) {
                return Err(ConfigError::new(
                    format!("edges[{k}]"),
                    "each edge at most once",
                    format!("[{i}, {j}] a second time"),
                ));
            }
        }
        let mut leaders = BTreeSet::new();
        for (k, l) in self.leaders.iter().enumerate() {
            let at = |f: &str| format!("leaders[{k}].{f}");
            robot_number(at("robot"), l.robot, n)?;
            if !leaders.insert(l.robot) {
                return Err(ConfigError::new(
                    at("robot"),
                    "each robot listed as leader at most once",
                    l.robot,
                ));
            }
            match l.motion {
                MotionKind::Velocity => {
                    let v = l.velocity.ok_or_else(|| {
                        ConfigError::new(
                            at("velocity"),
                            "[vx_mps, vy_mps, yaw_rate_rps] for motion = \"velocity\"",
                            "nothing",
                        )
                    })?;
                    finite_all(at("velocity"), &v)?;
                    let unicycle = "motion = \"unicycle\"";
                    let here = "motion = \"velocity\"";
                    not_here(at("speed_mps"), l.speed_mps.is_some(), unicycle, here)?;
                    not_here(at("turns"), !l.turns.is_empty(), unicycle, here)?;
                }
                MotionKind::Unicycle => {
                    let s = l.speed_mps.ok_or_else(|| {
                        ConfigError::new(
                            at("speed_mps"),
                            "a forward speed for motion = \"unicycle\"",
                            "nothing",
                        )
                    })?;
                    finite(at("speed_mps"), s)?;
                    not_here(
                        at("velocity"),
                        l.velocity.is_some(),
                        "motion = \"velocity\"",
                        "motion = \"unicycle\"",
                    )?;
                }
            }
            for (q, t) in l.turns.iter().enumerate() {
                let at = |f: &str| format!("leaders[{k}].turns[{q}].{f}");
                non_negative(at("start_s"), t.start_s)?;
                finite(at("yaw_rate_rps"), t.yaw_rate_rps)?;
                if t.end_s.is_nan() || t.end_s <= t.start_s {
                    return Err(ConfigError::new(
                        at("end_s"),
                        format!("an end after start_s = {}", t.start_s),
                        t.end_s,
                    ));
                }
            }
        }
        for (k, f) in self.faults.iter().enumerate() {
            validate_fault(f, n, self.formation.is_none().then_some(&self.edges[..]))
                .map_err(|e| e.within(&format!("faults[{k}]")))?;
        }
        if self
            .sensing
            .is_some_and(|s| s.model == SensingModel::Relative)
        {
            let c = &self.compat;
            let on = [
                ("compat.matlab_far_side_half", c.matlab_far_side_half),
                ("compat.lagged_mask_and_spring", c.lagged_mask_and_spring),
                (
                    "compat.spring_rest_length_m",
                    c.spring_rest_length_m.is_some(),
                ),
                (
                    "compat.leader_feedforward",
                    c.leader_feedforward == FeedforwardKind::MatlabCumulative,
                ),
            ];
            if let Some((field, _)) = on.iter().find(|(_, on)| *on) {
                return Err(ConfigError::new(
                    "sensing.model",
                    format!(
                        "\"absolute\" while {field} is set (the MATLAB behaviours are defined on absolute positions and cannot apply to body-frame measurements)"
                    ),
                    "\"relative\"",
                ));
            }
        }
        if let Some(r) = &self.reaction {
            if self.detector.is_none() {
                return Err(ConfigError::new(
                    "reaction",
                    "a [detector] section (the reactions answer its alarms)",
                    "[reaction] without [detector]",
                ));
            }
            if let Some(h) = r.hold_s {
                positive("reaction.hold_s", h)?;
            }
        }
        if let Some(net) = &self.network {
            if let Some(seed) = net.seed
                && seed > MAX_SEED
            {
                return Err(ConfigError::new(
                    "network.seed",
                    format!("a seed between 0 and {MAX_SEED}"),
                    seed,
                ));
            }
            if net.rate_hz.is_none() && !(1.0 / self.dt_s).is_finite() {
                return Err(ConfigError::new(
                    "dt_s",
                    "a step whose inverse (the default network.rate_hz) is finite",
                    self.dt_s,
                ));
            }
            net.config(self.dt_s)
                .validate(self.dt_s)
                .map_err(|e| e.within("network"))?;
        }
        if let Some(d) = &self.detector {
            let at = |f: &str| format!("detector.{f}");
            for (name, v) in [
                ("window_s", d.window_s),
                ("false_alarms_per_hour", d.false_alarms_per_hour),
                ("sensor_sigma_m", d.sensor_sigma_m),
                ("camera_sigma_m", d.camera_sigma_m),
                ("motion_time_constant_s", d.motion_time_constant_s),
                ("threshold", d.threshold),
            ] {
                if let Some(v) = v {
                    positive(at(name), v)?;
                }
            }
            for (name, v) in [
                ("window_s", d.window_s),
                ("motion_time_constant_s", d.motion_time_constant_s),
            ] {
                if let Some(v) = v
                    && v < self.dt_s
                {
                    return Err(ConfigError::new(
                        at(name),
                        format!("at least one step (dt_s = {} s)", self.dt_s),
                        v,
                    ));
                }
            }
            if d.noise == Some(DetectorNoiseKind::Estimated) {
                if let Some(t) = d.threshold {
                    return Err(ConfigError::new(
                        at("threshold"),
                        "no fixed threshold with noise = \"estimated\" (its thresholds follow the estimate)",
                        t,
                    ));
                }
                let w = d.window_s.unwrap_or(DetectorConfig::default().window_s);
                if w / self.dt_s < ESTIMATE_MIN_WINDOW_STEPS - 1e-9 {
                    return Err(ConfigError::new(
                        at("window_s"),
                        format!(
                            "at least {ESTIMATE_MIN_WINDOW_STEPS} steps of dt_s = {} s with noise = \"estimated\"",
                            self.dt_s
                        ),
                        w,
                    ));
                }
            }
            // The default window counts too (a tiny step makes even 1 s too many steps).
            let w = d.window_s.unwrap_or(DetectorConfig::default().window_s);
            if w / self.dt_s > 1e6 {
                return Err(match d.window_s {
                    Some(_) => ConfigError::new(
                        at("window_s"),
                        format!("at most 10^6 steps of dt_s = {} s", self.dt_s),
                        w,
                    ),
                    None => ConfigError::new(
                        "dt_s",
                        format!(
                            "a step of at least 10^-6 of the detector's window (detector.window_s, default {w} s)"
                        ),
                        self.dt_s,
                    ),
                });
            }
        }
        if let Some(o) = &self.observer {
            let at = |f: &str| format!("observer.{f}");
            let (fixed, hinf) = ("gains = \"fixed\"", "gains = \"hinf\"");
            match o.gains {
                GainsKind::Fixed => {
                    for (name, given) in [
                        ("design_a", o.design_a.is_some()),
                        ("design_gamma", o.design_gamma.is_some()),
                        ("design_r", o.design_r.is_some()),
                    ] {
                        not_here(at(name), given, hinf, fixed)?;
                    }
                    if let Some(f) = o.f {
                        finite(at("f"), f)?;
                    }
                    for (name, m) in [("f1", o.f1), ("f2", o.f2)] {
                        if let Some(m) = m {
                            for (r, row) in m.iter().enumerate() {
                                finite_all(format!("{}[{r}]", at(name)), row)?;
                            }
                        }
                    }
                }
                GainsKind::Hinf => {
                    for (name, given) in [
                        ("f", o.f.is_some()),
                        ("f1", o.f1.is_some()),
                        ("f2", o.f2.is_some()),
                    ] {
                        not_here(at(name), given, fixed, hinf)?;
                    }
                    // The ranges the H∞ design is reliable for (as `fov design-observer`'s),
                    // so that a value beyond them is refused here, naming its one field,
                    // instead of by the design at build time.
                    use fov_core::hinf::{DESIGN_A_MAX, DESIGN_GAMMA_MAX, DESIGN_R_RANGE};
                    if let Some(a) = o.design_a {
                        finite(at("design_a"), a)?;
                    }
                    if let Some(a) = o.design_a
                        && a.abs() > DESIGN_A_MAX
                    {
                        return Err(ConfigError::new(
                            at("design_a"),
                            format!("a number of magnitude at most {DESIGN_A_MAX:e}"),
                            a,
                        ));
                    }
                    if let Some(g) = o.design_gamma {
                        positive(at("design_gamma"), g)?;
                    }
                    if let Some(g) = o.design_gamma
                        && g > DESIGN_GAMMA_MAX
                    {
                        return Err(ConfigError::new(
                            at("design_gamma"),
                            format!("a number > 0 and at most {DESIGN_GAMMA_MAX:e}"),
                            g,
                        ));
                    }
                    if let Some(r) = o.design_r {
                        positive(at("design_r"), r)?;
                    }
                    if let Some(r) = o.design_r
                        && !(DESIGN_R_RANGE.0..=DESIGN_R_RANGE.1).contains(&r)
                    {
                        return Err(ConfigError::new(
                            at("design_r"),
                            format!(
                                "a number between {:e} and {:e}",
                                DESIGN_R_RANGE.0, DESIGN_R_RANGE.1
                            ),
                            r,
                        ));
                    }
                }
            }
        }
        if let Some(a) = &self.adaptive {
            positive("adaptive.k_min", a.k_min)?;
            positive("adaptive.k_max", a.k_max)?;
            if a.k_max < a.k_min {
                return Err(ConfigError::new(
                    "adaptive.k_max",
                    format!("k_max >= k_min = {}", a.k_min),
                    a.k_max,
                ));
            }
            if !(a.k_initial >= a.k_min && a.k_initial <= a.k_max) {
                return Err(ConfigError::new(
                    "adaptive.k_initial",
                    format!("a value in [k_min, k_max] = [{}, {}]", a.k_min, a.k_max),
                    a.k_initial,
                ));
            }
            positive("adaptive.eps_alpha", a.eps_alpha)?;
            positive("adaptive.w_max", a.w_max)?;
        }
        if let Some(r) = self.compat.spring_rest_length_m {
            positive("compat.spring_rest_length_m", r)?;
        }
        if self.compat.lagged_mask_and_spring && self.integrator != IntegratorKind::Euler {
            return Err(ConfigError::new(
                "integrator",
                "`euler` when compat.lagged_mask_and_spring is on (the MATLAB lag is defined per Euler step)",
                "`rk4`",
            ));
        }
        if let (Some(net), Some(d)) = (&self.network, &self.detector) {
            // The detector's rounds of isolation must fit in its window (as `Swarm::new` checks).
            let window_s = d.window_s.unwrap_or(DetectorConfig::default().window_s);
            let window_steps = ((window_s / self.dt_s).round() as u64).max(1);
            let net =
                Network::new(net.config(self.dt_s), self.dt_s).map_err(|e| e.within("network"))?;
            round_steps(&net, window_steps)?;
        }
        Ok(())
    }

    /// The number of robots: `formation.robots`, or the `[[robots]]` entries.
    pub fn robot_count(&self) -> usize {
        self.formation
            .as_ref()
            .map_or(self.robots.len(), |f| f.robots)
    }

    /// The generated swarm of a `[formation]` (errors name `formation.*`).
    pub fn generate_formation(
        &self,
        f: &FormationSection,
    ) -> Result<fov_core::formation::Formation, ConfigError> {
        use fov_core::formation;
        let fov = fov_core::Fov::new(self.fov.range_m, self.fov.half_aperture_deg.to_radians())
            .map_err(|e| e.within("fov"))?;
        let margin = f.margin_m.unwrap_or(DEFAULT_FORMATION_MARGIN_M);
        let generated = match f.kind {
            FormationKind::Chain => formation::chain(f.robots, f.spacing_m, &fov, margin),
            FormationKind::Tree => formation::tree(
                f.robots,
                f.branching.unwrap_or(2),
                f.spacing_m,
                &fov,
                margin,
            ),
            FormationKind::Lattice => formation::lattice(
                f.robots,
                // Two rows unless the swarm is too small for two columns of them.
                f.rows
                    .unwrap_or(2.min(formation::lattice_max_rows(f.robots))),
                f.spacing_m,
                f.cross_links,
                &fov,
                margin,
            ),
        };
        generated.map_err(|e| e.within("formation"))
    }

    fn validate_name(&self) -> Result<(), ConfigError> {
        let name = &self.name;
        let bad = name.is_empty()
            || name.starts_with('.')
            || name.len() > 200
            || name
                .chars()
                .any(|c| c == '/' || c == '\\' || c.is_control());
        if bad {
            return Err(ConfigError::new(
                "name",
                "a non-empty name of at most 200 characters, not starting with `.`, without `/`, `\\` or control characters (it names the default log)",
                // A long name is said by its length: the message stays one short line.
                if name.chars().count() > 40 {
                    format!("a name of {} characters", name.chars().count())
                } else {
                    format!("{name:?}")
                },
            ));
        }
        Ok(())
    }

    fn validate_steps(&self) -> Result<(), ConfigError> {
        positive("dt_s", self.dt_s)?;
        if self.max_steps == 0 || self.max_steps > MAX_STEPS_CEILING {
            return Err(ConfigError::new(
                "max_steps",
                format!("a step limit between 1 and {MAX_STEPS_CEILING}"),
                self.max_steps,
            ));
        }
        let limit = self.max_steps;
        match self.steps {
            Some(0) => Err(ConfigError::new("steps", "at least 1 step", 0)),
            Some(s) if s > limit => Err(ConfigError::new(
                "steps",
                format!("at most max_steps = {limit} steps (raise max_steps to run longer)"),
                s,
            )),
            Some(_) => non_negative("t_final_s", self.t_final_s),
            None => {
                positive("t_final_s", self.t_final_s)?;
                let ratio = (self.t_final_s / self.dt_s).round();
                if ratio < 1.0 {
                    Err(ConfigError::new(
                        "t_final_s",
                        format!(
                            "a horizon of at least one step of dt_s = {:?} s (t_final_s / dt_s rounds to {ratio})",
                            self.dt_s
                        ),
                        self.t_final_s,
                    ))
                } else if ratio > limit as f64 {
                    Err(ConfigError::new(
                        "t_final_s",
                        format!(
                            "at most max_steps = {limit} steps of dt_s = {:?} s (raise max_steps to run longer)",
                            self.dt_s
                        ),
                        format!("{} s, that is {ratio:e} steps", self.t_final_s),
                    ))
                } else {
                    Ok(())
                }
            }
        }
    }
}
