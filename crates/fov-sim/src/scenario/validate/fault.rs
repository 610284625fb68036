//! A fault's fields ([`validate_fault`]): its target (robots or desired edges, each once), its
//! window, the fields its signal reads (each present and in range) and no field it does not.
//! Errors name the field within the fault (`robots[1]`, `amplitude`); the caller prefixes the
//! fault's path (`faults[2].`).

use super::super::{FaultSection, SignalKind, TargetKind};
use super::{MAX_SEED, finite, non_negative, positive, robot_number};
use fov_core::ConfigError;
use std::f64::consts::PI;

fn need(v: Option<f64>, field: &str, signal: SignalKind) -> Result<f64, ConfigError> {
    v.ok_or_else(|| {
        ConfigError::new(
            field,
            format!("a value for signal = \"{}\"", signal.name()),
            "nothing",
        )
    })
}

pub(super) fn validate_fault(
    f: &FaultSection,
    n: usize,
    desired: Option<&[[usize; 2]]>,
) -> Result<(), ConfigError> {
    let camera = f.target == TargetKind::Camera;
    if camera {
        if !f.robots.is_empty() {
            return Err(ConfigError::new(
                "robots",
                "no robots for target = \"camera\" (it acts on `edges`)",
                format!("{:?}", f.robots),
            ));
        }
        if f.edges.is_empty() {
            return Err(ConfigError::new(
                "edges",
                "at least one desired edge [i, j] for target = \"camera\"",
                "nothing",
            ));
        }
        for (q, e) in f.edges.iter().enumerate() {
            robot_number(format!("edges[{q}][0]"), e[0], n)?;
            robot_number(format!("edges[{q}][1]"), e[1], n)?;
            if let Some(desired) = desired
                && !desired.contains(e)
            {
                return Err(ConfigError::new(
                    format!("edges[{q}]"),
                    "a desired edge of the scenario's `edges` (robot i sees robot j)",
                    format!("[{}, {}]", e[0], e[1]),
                ));
            }
            if f.edges[..q].contains(e) {
                return Err(ConfigError::new(
                    format!("edges[{q}]"),
                    "each edge at most once (list a second fault for a second signal)",
                    format!("edge [{}, {}] a second time", e[0], e[1]),
                ));
            }
        }
    } else {
        if !f.edges.is_empty() {
            return Err(ConfigError::new(
                "edges",
                format!(
                    "no edges for target = \"{}\" (only camera faults act on edges)",
                    if f.target == TargetKind::Sensor {
                        "sensor"
                    } else {
                        "actuator"
                    }
                ),
                format!("{:?}", f.edges),
            ));
        }
        if f.robots.is_empty() {
            // Absent (the field has a default now that camera faults name edges) or [].
            return Err(ConfigError::new(
                "robots",
                "at least one robot number",
                "nothing",
            ));
        }
        for (q, &r) in f.robots.iter().enumerate() {
            robot_number(format!("robots[{q}]"), r, n)?;
            if f.robots[..q].contains(&r) {
                return Err(ConfigError::new(
                    format!("robots[{q}]"),
                    "each robot at most once (list a second fault for a second signal)",
                    format!("robot {r} a second time"),
                ));
            }
        }
        if matches!(f.signal, SignalKind::Dropout | SignalKind::Spoof) {
            return Err(ConfigError::new(
                "signal",
                "ramp, sine, step, constant, noise or gauss_markov (dropout and spoof act on camera faults only)",
                format!("\"{}\"", f.signal.name()),
            ));
        }
    }
    non_negative("start_s", f.start_s)?;
    if let Some(end) = f.end_s
        && (end.is_nan() || end <= f.start_s)
    {
        return Err(ConfigError::new(
            "end_s",
            format!("a window end after start_s = {}", f.start_s),
            end,
        ));
    }
    let s = f.signal;
    if f.tau_s.is_some() && s != SignalKind::GaussMarkov {
        return Err(ConfigError::new(
            "tau_s",
            "no tau_s unless signal = \"gauss_markov\"",
            format!("signal = \"{}\" with tau_s", s.name()),
        ));
    }
    signal_fields_apply(f)?;
    match s {
        SignalKind::Ramp => finite("slope_per_s", need(f.slope_per_s, "slope_per_s", s)?)?,
        SignalKind::Sine => {
            finite("amplitude", need(f.amplitude, "amplitude", s)?)?;
            let hz = need(f.frequency_hz, "frequency_hz", s)?;
            non_negative("frequency_hz", hz)?;
            // 2π·f must stay finite (1e308 Hz had overflowed and been blamed on the state).
            if !(2.0 * PI * hz).is_finite() {
                return Err(ConfigError::new(
                    "frequency_hz",
                    "a frequency whose angular rate 2π·f is finite (at most about 2.8e307 Hz)",
                    hz,
                ));
            }
            if let Some(p) = f.phase_rad {
                finite("phase_rad", p)?;
            }
        }
        SignalKind::Step | SignalKind::Constant => finite("value", need(f.value, "value", s)?)?,
        SignalKind::Noise | SignalKind::GaussMarkov => {
            non_negative("std_dev", need(f.std_dev, "std_dev", s)?)?;
            if s == SignalKind::GaussMarkov {
                positive("tau_s", need(f.tau_s, "tau_s", s)?)?;
            }
            if let Some(p) = f.period_s {
                positive("period_s", p)?;
            }
            if let Some(seed) = f.seed
                && seed > MAX_SEED
            {
                return Err(ConfigError::new(
                    "seed",
                    format!("a seed between 0 and {MAX_SEED}"),
                    seed,
                ));
            }
        }
        SignalKind::Dropout => {}
        SignalKind::Spoof => {
            non_negative("rate_mps", need(f.rate_mps, "rate_mps", s)?)?;
            if let Some(m) = f.max_m {
                positive("max_m", m)?;
            }
        }
    }
    Ok(())
}

/// The signal fields of a fault that its `signal` reads: any other one is refused, so that a
/// value given to a field the signal ignores (a ramp's `amplitude`) cannot pass unnoticed.
fn signal_fields_apply(f: &FaultSection) -> Result<(), ConfigError> {
    let reads: &[&str] = match f.signal {
        SignalKind::Ramp => &["slope_per_s"],
        SignalKind::Sine => &["amplitude", "frequency_hz", "phase_rad"],
        SignalKind::Step | SignalKind::Constant => &["value"],
        SignalKind::Noise => &["std_dev", "seed", "period_s"],
        SignalKind::GaussMarkov => &["std_dev", "seed", "period_s", "tau_s"],
        SignalKind::Dropout => &[],
        SignalKind::Spoof => &["rate_mps", "max_m"],
    };
    let num = |v: Option<f64>| v.map(|x| x.to_string());
    let given = [
        ("slope_per_s", num(f.slope_per_s)),
        ("amplitude", num(f.amplitude)),
        ("frequency_hz", num(f.frequency_hz)),
        ("phase_rad", num(f.phase_rad)),
        ("value", num(f.value)),
        ("std_dev", num(f.std_dev)),
        ("seed", f.seed.map(|x| x.to_string())),
        ("period_s", num(f.period_s)),
        ("tau_s", num(f.tau_s)),
        ("rate_mps", num(f.rate_mps)),
        ("max_m", num(f.max_m)),
    ];
    match given
        .iter()
        .find(|(name, set)| set.is_some() && !reads.contains(name))
    {
        None => Ok(()),
        Some((name, value)) => {
            let expected = if reads.is_empty() {
                format!(
                    "no {name} for signal = \"{}\" (it reads no signal field)",
                    f.signal.name()
                )
            } else {
                format!(
                    "no {name} for signal = \"{}\" (it reads {})",
                    f.signal.name(),
                    reads.join(", ")
                )
            };
            let value = value.as_deref().unwrap_or_default();
            Err(ConfigError::new(
                *name,
                expected,
                format!("{name} = {value}"),
            ))
        }
    }
}
