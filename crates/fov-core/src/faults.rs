//! Additive faults and attacks (paper §V, docs/model.md).
//!
//! * Sensor faults corrupt the measured position: p̂_i = p_i + δ^p_i(t).
//! * Actuator faults corrupt the applied velocity: ṗ_i = u_i + δ^u_i(t).
//!
//! Each fault is a signal on one robot and one or both planar axes, active on the window
//! `start_s ≤ t < end_s`. Signals are pure functions of time (noise included: it is a
//! counter-based hash of the seed, the robot, the axis and the sample index; Gauss–Markov
//! noise is a function of such hashes along a path of conditional midpoints, [`gauss_markov`]),
//! so a run is reproducible bit for bit and evaluating a fault never allocates.

use crate::error::{ConfigError, finite, non_negative, positive};
use nalgebra::Vector2;

mod noise;

pub use noise::{GAUSS_MARKOV_MAX_LEVEL, gauss_markov, gaussian};
use noise::{gaussian_from, noise_streams, sample_index};
pub(crate) use noise::{mix, unit};

/// Where a fault enters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultTarget {
    /// Additive on the measured position p̂ = p + δ^p.
    Sensor,
    /// Additive on the applied planar velocity ṗ = u + δ^u.
    Actuator,
}

/// Which planar axes a fault acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axes {
    /// x only.
    X,
    /// y only.
    Y,
    /// Both x and y (the same signal on each; noise is drawn independently per axis).
    Both,
}

/// A scalar fault signal; τ = t − start_s is the time since the window opened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Signal {
    /// δ = slope · τ (the paper's sensor attack 0.2·t with start 0).
    Ramp {
        /// Rate, units per second.
        slope_per_s: f64,
    },
    /// δ = amplitude · sin(2π f τ + φ) (the paper's actuator fault 1.5·sin(2πt)).
    Sine {
        /// Amplitude.
        amplitude: f64,
        /// Frequency f in Hz.
        frequency_hz: f64,
        /// Phase φ.
        phase_rad: f64,
    },
    /// δ = value from the window start on (a jump).
    Step {
        /// Height of the step.
        value: f64,
    },
    /// δ = value over the whole window (a constant bias).
    Constant {
        /// The bias.
        value: f64,
    },
    /// Zero-mean Gaussian noise, held constant over each sample period (zero-order hold).
    Noise {
        /// Standard deviation.
        std_dev: f64,
        /// Seed of the noise stream.
        seed: u64,
        /// Sample period of the hold.
        period_s: f64,
    },
    /// Zero-mean first-order Gauss–Markov noise (exponentially correlated), sampled every
    /// `period_s` and held in between: the stationary AR(1) sequence
    /// $x_{k+1} = a x_k + \sqrt{1 - a^2}\, w_k$, $a = e^{-T/\tau}$, scaled by `std_dev`, so
    /// that $\operatorname{Var} x_k = \sigma^2$ and $\operatorname{corr}(x_k, x_{k+d}) = a^d$
    /// (see [`gauss_markov`] for how a sample is a pure function of its index).
    GaussMarkov {
        /// Standard deviation σ of the stationary process.
        std_dev: f64,
        /// Correlation time τ (s), positive.
        tau_s: f64,
        /// Seed of the noise stream.
        seed: u64,
        /// Sample period T of the hold (s).
        period_s: f64,
    },
}

/// One fault: a signal on one robot, some axes, a target and a time window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// Sensor or actuator.
    pub target: FaultTarget,
    /// Robot (0-based).
    pub robot: usize,
    /// Axes.
    pub axes: Axes,
    /// The signal.
    pub signal: Signal,
    /// Window start (s).
    pub start_s: f64,
    /// Window end (s), exclusive; `f64::INFINITY` for an open window.
    pub end_s: f64,
}

impl Fault {
    /// Checks the fault against a swarm of `robots` robots.
    pub fn validate(&self, robots: usize) -> Result<(), ConfigError> {
        if self.robot >= robots {
            return Err(ConfigError::new(
                "robot",
                format!("a robot number between 1 and {robots}"),
                self.robot + 1,
            ));
        }
        non_negative("start_s", self.start_s)?;
        if self.end_s.is_nan() || self.end_s <= self.start_s {
            return Err(ConfigError::new(
                "end_s",
                format!("a window end after start_s = {}", self.start_s),
                self.end_s,
            ));
        }
        match self.signal {
            Signal::Ramp { slope_per_s } => {
                finite("slope_per_s", slope_per_s)?;
            }
            Signal::Sine {
                amplitude,
                frequency_hz,
                phase_rad,
            } => {
                finite("amplitude", amplitude)?;
                non_negative("frequency_hz", frequency_hz)?;
                finite("phase_rad", phase_rad)?;
            }
            Signal::Step { value } | Signal::Constant { value } => {
                finite("value", value)?;
            }
            Signal::Noise {
                std_dev, period_s, ..
            } => {
                non_negative("std_dev", std_dev)?;
                positive("period_s", period_s)?;
            }
            Signal::GaussMarkov {
                std_dev,
                tau_s,
                period_s,
                ..
            } => {
                non_negative("std_dev", std_dev)?;
                positive("tau_s", tau_s)?;
                positive("period_s", period_s)?;
            }
        }
        Ok(())
    }

    /// Value of the fault at time `t_s` on axis `axis` (0 = x, 1 = y); 0 outside the window.
    #[inline]
    pub fn value_on_axis(&self, t_s: f64, axis: usize) -> f64 {
        signal_on_axis(
            &self.signal,
            self.axes,
            (self.start_s, self.end_s),
            self.robot as u64,
            t_s,
            axis,
        )
    }

    /// Planar value at `t_s`: `(value_on_axis(t_s, 0), value_on_axis(t_s, 1))`, with the signal
    /// evaluated once when it is the same on both axes (every signal but noise).
    #[inline]
    pub fn value(&self, t_s: f64) -> Vector2<f64> {
        signal_planar(
            &self.signal,
            self.axes,
            (self.start_s, self.end_s),
            self.robot as u64,
            t_s,
        )
    }

    /// [`Fault::value`] with the fault's noise streams given (its entry of a
    /// [`NoiseStreams`] of the list it is in): the same numbers.
    #[inline]
    pub(crate) fn value_in(&self, t_s: f64, streams: [u64; 2]) -> Vector2<f64> {
        let window = (self.start_s, self.end_s);
        planar(
            &self.signal,
            self.axes,
            window,
            self.robot as u64,
            t_s,
            || streams,
        )
    }

    /// A key that two faults share exactly when they have the same value at every time: the
    /// same signal, axes and window, bit for bit. `None` for noise (white or Gauss–Markov), whose
    /// stream depends on the robot. The kernel evaluates the signal of faults with one key once per stage.
    pub(crate) fn value_key(&self) -> Option<[u64; 6]> {
        let (kind, a, b, c) = match self.signal {
            Signal::Ramp { slope_per_s } => (0, slope_per_s.to_bits(), 0, 0),
            Signal::Sine {
                amplitude,
                frequency_hz,
                phase_rad,
            } => (
                1,
                amplitude.to_bits(),
                frequency_hz.to_bits(),
                phase_rad.to_bits(),
            ),
            Signal::Step { value } => (2, value.to_bits(), 0, 0),
            Signal::Constant { value } => (3, value.to_bits(), 0, 0),
            Signal::Noise { .. } | Signal::GaussMarkov { .. } => return None,
        };
        let axes = match self.axes {
            Axes::X => 0,
            Axes::Y => 1,
            Axes::Both => 2,
        };
        Some([
            kind | axes << 8,
            a,
            b,
            c,
            self.start_s.to_bits(),
            self.end_s.to_bits(),
        ])
    }
}

/// `(signal_on_axis(.., 0), signal_on_axis(.., 1))`, evaluating a signal other than noise once.
#[inline]
fn signal_planar(
    signal: &Signal,
    axes: Axes,
    window: (f64, f64),
    key: u64,
    t_s: f64,
) -> Vector2<f64> {
    planar(signal, axes, window, key, t_s, || streams_of(signal, key))
}

/// [`signal_planar`] with white noise drawn from the streams `streams()` gives (its
/// [`noise_streams`], called for white noise only): a signal other than noise once, white noise
/// with one window test and one sample index for both axes ([`noise_planar`]), Gauss–Markov
/// noise axis by axis.
#[inline]
fn planar(
    signal: &Signal,
    axes: Axes,
    window: (f64, f64),
    key: u64,
    t_s: f64,
    streams: impl FnOnce() -> [u64; 2],
) -> Vector2<f64> {
    match *signal {
        Signal::Noise {
            std_dev, period_s, ..
        } => noise_planar((std_dev, period_s), axes, window, streams(), t_s),
        Signal::GaussMarkov { .. } => Vector2::new(
            signal_on_axis(signal, axes, window, key, t_s, 0),
            signal_on_axis(signal, axes, window, key, t_s, 1),
        ),
        _ => on_axes(
            axes,
            signal_on_axis(signal, Axes::Both, window, key, t_s, 0),
        ),
    }
}

/// The planar value of a signal other than noise whose value is `v`: `v` on the fault's axes.
#[inline(always)]
fn on_axes(axes: Axes, v: f64) -> Vector2<f64> {
    match axes {
        Axes::X => Vector2::new(v, 0.0),
        Axes::Y => Vector2::new(0.0, v),
        Axes::Both => Vector2::new(v, v),
    }
}

/// Value of `signal` on `axis` at `t_s` over the window `[start, end)`; `key` selects the noise
/// stream (the robot for robot faults, the edge for camera faults).
#[inline]
fn signal_on_axis(
    signal: &Signal,
    axes: Axes,
    (start_s, end_s): (f64, f64),
    key: u64,
    t_s: f64,
    axis: usize,
) -> f64 {
    let on_axis = match axes {
        Axes::X => axis == 0,
        Axes::Y => axis == 1,
        Axes::Both => true,
    };
    if !on_axis || t_s < start_s || t_s >= end_s {
        return 0.0;
    }
    let tau = t_s - start_s;
    match *signal {
        Signal::Ramp { slope_per_s } => slope_per_s * tau,
        Signal::Sine {
            amplitude,
            frequency_hz,
            phase_rad,
        } => amplitude * (2.0 * std::f64::consts::PI * frequency_hz * tau + phase_rad).sin(),
        Signal::Step { value } | Signal::Constant { value } => value,
        Signal::Noise {
            std_dev,
            seed,
            period_s,
        } => std_dev * gaussian(seed, key, axis as u64, sample_index(tau, period_s)),
        Signal::GaussMarkov {
            std_dev,
            tau_s,
            seed,
            period_s,
        } => {
            let sample = sample_index(tau, period_s);
            std_dev * gauss_markov(seed, key, axis as u64, period_s / tau_s, sample)
        }
    }
}

/// [`signal_planar`] of white noise (`(std_dev, period_s)`) whose two axes draw from the
/// streams `streams` ([`noise_streams`] of its seed and key): the window test and the sample
/// index once for both axes, then each axis's draw, the same numbers as [`signal_on_axis`] on
/// each axis.
#[inline]
fn noise_planar(
    (std_dev, period_s): (f64, f64),
    axes: Axes,
    (start_s, end_s): (f64, f64),
    streams: [u64; 2],
    t_s: f64,
) -> Vector2<f64> {
    if t_s < start_s || t_s >= end_s {
        return Vector2::zeros();
    }
    let sample = sample_index(t_s - start_s, period_s);
    let draw = |axis: usize| std_dev * gaussian_from(streams[axis], sample);
    match axes {
        Axes::X => Vector2::new(draw(0), 0.0),
        Axes::Y => Vector2::new(0.0, draw(1)),
        Axes::Both => Vector2::new(draw(0), draw(1)),
    }
}

/// The noise streams ([`noise_streams`]) of every fault of a list, computed once when the list
/// is installed, so that each draw of a run hashes only its sample index; zero for a fault whose
/// signal is not white noise (not read).
#[derive(Debug, Clone, Default)]
pub(crate) struct NoiseStreams(Vec<[u64; 2]>);

impl NoiseStreams {
    /// The streams of the robot faults `faults`.
    pub(crate) fn of_faults(faults: &[Fault]) -> Self {
        Self(
            faults
                .iter()
                .map(|f| streams_of(&f.signal, f.robot as u64))
                .collect(),
        )
    }

    /// The streams of the camera faults `faults` (an offset's signal, keyed by its edge).
    pub(crate) fn of_cameras(faults: &[CameraFault]) -> Self {
        Self(
            faults
                .iter()
                .map(|f| match &f.effect {
                    CameraEffect::Offset(signal) => streams_of(signal, f.key()),
                    _ => [0; 2],
                })
                .collect(),
        )
    }

    /// The streams of fault `k` of the list.
    #[inline(always)]
    pub(crate) fn get(&self, k: usize) -> [u64; 2] {
        self.0[k]
    }
}

/// [`noise_streams`] of `signal` on `key` when it is white noise, else zero.
fn streams_of(signal: &Signal, key: u64) -> [u64; 2] {
    match *signal {
        Signal::Noise { seed, .. } => noise_streams(seed, key),
        _ => [0; 2],
    }
}

impl Signal {
    /// Whether the signal is random noise (white or Gauss–Markov): measurement noise rather than
    /// a fault a detector should name.
    pub fn is_noise(&self) -> bool {
        matches!(self, Self::Noise { .. } | Self::GaussMarkov { .. })
    }
}

/// Whether a signal is identically zero (a ramp of slope 0, a sine of amplitude 0, ...): such a
/// fault changes nothing and is not counted as a fault by the detector's figures.
pub fn signal_is_zero(signal: &Signal) -> bool {
    match *signal {
        Signal::Ramp { slope_per_s } => slope_per_s == 0.0,
        Signal::Sine {
            amplitude,
            frequency_hz,
            phase_rad,
        } => amplitude == 0.0 || (frequency_hz == 0.0 && phase_rad.sin() == 0.0),
        Signal::Step { value } | Signal::Constant { value } => value == 0.0,
        Signal::Noise { std_dev, .. } | Signal::GaussMarkov { std_dev, .. } => std_dev == 0.0,
    }
}

/// What a camera fault does to the measurement $z_{ij}$ of one edge (body frame of the tail:
/// x forward, y to the left).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraEffect {
    /// $z \leftarrow z + \delta(t)$ on the chosen body axes (bias, drift, oscillation, noise,
    /// Gauss–Markov noise).
    Offset(Signal),
    /// No measurement over the window: the edge does not act (module docs of
    /// [`crate::step`] say why it is not held at its last value).
    Dropout,
    /// Spoofing: the perceived neighbour is pushed toward the FOV side nearest to its true
    /// position, $z \leftarrow z - \min(\rho\tau, d_{max})\, n_k(z)$, with $n_k$ the inward unit
    /// normal of that side and τ the time since the window opened.
    Spoof {
        /// Rate ρ of the push (m/s).
        rate_mps: f64,
        /// Largest push $d_{max}$ (m); infinite by default.
        max_m: f64,
    },
}

/// A fault or attack on the FOV measurement of one desired edge (i sees j).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraFault {
    /// Tail i (0-based): the robot whose camera is attacked.
    pub tail: usize,
    /// Head j (0-based): the neighbour it measures.
    pub head: usize,
    /// Body axes of an [`CameraEffect::Offset`] (ignored by the other effects).
    pub axes: Axes,
    /// The effect.
    pub effect: CameraEffect,
    /// Window start (s).
    pub start_s: f64,
    /// Window end (s), exclusive; `f64::INFINITY` for an open window.
    pub end_s: f64,
}

impl CameraFault {
    /// Whether the window is open at `t_s`.
    #[inline]
    pub fn active(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.end_s
    }

    /// Noise key of the edge: distinct from every robot's key.
    #[inline]
    fn key(&self) -> u64 {
        (1u64 << 63) | ((self.tail as u64) << 31) | self.head as u64
    }

    /// Additive body-frame offset of an [`CameraEffect::Offset`] at `t_s` (zero otherwise).
    #[inline]
    pub fn offset(&self, t_s: f64) -> Vector2<f64> {
        match &self.effect {
            CameraEffect::Offset(signal) => signal_planar(
                signal,
                self.axes,
                (self.start_s, self.end_s),
                self.key(),
                t_s,
            ),
            _ => Vector2::zeros(),
        }
    }

    /// [`CameraFault::offset`] with the fault's noise streams given (its entry of a
    /// [`NoiseStreams`] of the list it is in): the same numbers.
    #[inline]
    pub(crate) fn offset_in(&self, t_s: f64, streams: [u64; 2]) -> Vector2<f64> {
        match &self.effect {
            CameraEffect::Offset(signal) => {
                let window = (self.start_s, self.end_s);
                planar(signal, self.axes, window, self.key(), t_s, || streams)
            }
            _ => Vector2::zeros(),
        }
    }

    /// Checks the fault's window and parameters (the edge is checked against the graph by the
    /// kernel).
    pub fn validate(&self) -> Result<(), ConfigError> {
        // The window and an offset's signal are checked as those of a robot fault.
        let signal = match self.effect {
            CameraEffect::Offset(signal) => signal,
            _ => Signal::Constant { value: 0.0 },
        };
        Fault {
            target: FaultTarget::Sensor,
            robot: 0,
            axes: self.axes,
            signal,
            start_s: self.start_s,
            end_s: self.end_s,
        }
        .validate(1)?;
        if let CameraEffect::Spoof { rate_mps, max_m } = self.effect {
            non_negative("rate_mps", rate_mps)?;
            if max_m.is_nan() || max_m <= 0.0 {
                return Err(ConfigError::new("max_m", "a positive distance (m)", max_m));
            }
        }
        Ok(())
    }
}

/// Sum of the faults of `target` on `robot` at `t_s`.
#[inline]
pub fn total(faults: &[Fault], target: FaultTarget, robot: usize, t_s: f64) -> Vector2<f64> {
    let mut v = Vector2::zeros();
    for f in faults {
        if f.target == target && f.robot == robot {
            v += f.value(t_s);
        }
    }
    v
}

#[cfg(test)]
mod gauss_markov_tests;

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(signal: Signal) -> Fault {
        Fault {
            target: FaultTarget::Sensor,
            robot: 0,
            axes: Axes::Both,
            signal,
            start_s: 1.0,
            end_s: 3.0,
        }
    }

    fn every_signal() -> [Signal; 5] {
        [
            Signal::Ramp { slope_per_s: 0.2 },
            Signal::Sine {
                amplitude: 1.5,
                frequency_hz: 1.0,
                phase_rad: 0.3,
            },
            Signal::Step { value: -0.7 },
            Signal::Constant { value: 0.4 },
            Signal::Noise {
                std_dev: 0.1,
                seed: 9,
                period_s: 0.05,
            },
        ]
    }

    #[test]
    fn planar_value_is_the_two_axis_values_bit_for_bit() {
        for signal in every_signal() {
            for axes in [Axes::X, Axes::Y, Axes::Both] {
                let f = Fault {
                    axes,
                    ..fault(signal)
                };
                for k in 0..400 {
                    let t = k as f64 * 0.0123;
                    let v = f.value(t);
                    assert_eq!(
                        v.x.to_bits(),
                        f.value_on_axis(t, 0).to_bits(),
                        "{signal:?} {axes:?} t={t}"
                    );
                    assert_eq!(
                        v.y.to_bits(),
                        f.value_on_axis(t, 1).to_bits(),
                        "{signal:?} {axes:?} t={t}"
                    );
                }
            }
        }
    }

    #[test]
    fn value_keys_are_shared_exactly_by_faults_with_the_same_values() {
        let sine = fault(every_signal()[1]);
        // Another robot with the same signal and window: the same key.
        let other = Fault {
            robot: 4,
            target: FaultTarget::Actuator,
            ..sine
        };
        assert_eq!(sine.value_key(), other.value_key());
        assert!(sine.value_key().is_some());
        // Any difference in signal, axes or window gives another key.
        let changed = [
            Fault {
                axes: Axes::X,
                ..sine
            },
            Fault {
                start_s: 1.5,
                ..sine
            },
            Fault {
                end_s: f64::INFINITY,
                ..sine
            },
            fault(Signal::Sine {
                amplitude: 1.5,
                frequency_hz: 1.0,
                phase_rad: 0.0,
            }),
            // A ramp whose bits would collide with a sine of amplitude +0 without the kind.
            fault(Signal::Ramp { slope_per_s: 1.0 }),
            fault(Signal::Sine {
                amplitude: 0.0,
                frequency_hz: 0.0,
                phase_rad: 0.0,
            }),
            fault(Signal::Ramp { slope_per_s: -0.0 }),
            fault(Signal::Step { value: 0.4 }),
        ];
        for (a, fa) in changed.iter().enumerate() {
            assert_ne!(fa.value_key(), sine.value_key(), "{fa:?}");
            for fb in &changed[a + 1..] {
                assert_ne!(fa.value_key(), fb.value_key(), "{fa:?} vs {fb:?}");
            }
        }
        // Noise depends on the robot: never shared.
        assert_eq!(fault(every_signal()[4]).value_key(), None);
    }

    #[test]
    fn signals_follow_their_formulas_inside_the_window_only() {
        let r = fault(Signal::Ramp { slope_per_s: 0.2 });
        assert_eq!(r.value_on_axis(0.5, 0), 0.0);
        assert!((r.value_on_axis(2.0, 1) - 0.2).abs() < 1e-15);
        assert_eq!(r.value_on_axis(3.0, 0), 0.0);
        let s = fault(Signal::Sine {
            amplitude: 1.5,
            frequency_hz: 1.0,
            phase_rad: 0.0,
        });
        assert!((s.value_on_axis(1.25, 0) - 1.5).abs() < 1e-12);
        let x_only = Fault {
            axes: Axes::X,
            ..fault(Signal::Step { value: 2.0 })
        };
        assert_eq!(x_only.value(2.0), Vector2::new(2.0, 0.0));
    }

    #[test]
    fn noise_is_reproducible_zero_mean_unit_variance_and_held() {
        let n = 20_000u64;
        let (mut s, mut s2) = (0.0, 0.0);
        for k in 0..n {
            let g = gaussian(7, 2, 0, k);
            s += g;
            s2 += g * g;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
        assert_eq!(gaussian(7, 2, 0, 5), gaussian(7, 2, 0, 5));
        assert_ne!(gaussian(7, 2, 0, 5), gaussian(8, 2, 0, 5));
        assert_ne!(gaussian(7, 2, 0, 5), gaussian(7, 2, 1, 5));
        let f = fault(Signal::Noise {
            std_dev: 1.0,
            seed: 3,
            period_s: 0.1,
        });
        assert_eq!(f.value_on_axis(1.21, 0), f.value_on_axis(1.29, 0));
        assert_ne!(f.value_on_axis(1.21, 0), f.value_on_axis(1.31, 0));
    }

    /// The planar value of white noise (one window test, one sample index and one stream prefix
    /// for both axes) is each axis's value drawn alone, bit for bit, for robot and camera faults
    /// on every choice of axes, inside and outside the window and at its ends (the draws
    /// themselves against their definition: `noise.rs`).
    #[test]
    fn planar_noise_is_each_axis_drawn_alone() {
        let bits = |v: Vector2<f64>| [v.x.to_bits(), v.y.to_bits()];
        let times = [
            0.0,
            0.99,
            1.0,
            1.005,
            1.01,
            1.3,
            2.0,
            2.999,
            3.0,
            3.5,
            f64::NAN,
        ];
        for axes in [Axes::X, Axes::Y, Axes::Both] {
            for (seed, period_s) in [(3, 0.01), (11, 0.1), (0, 0.7)] {
                let signal = Signal::Noise {
                    std_dev: 0.4,
                    seed,
                    period_s,
                };
                let f = Fault {
                    axes,
                    robot: 4,
                    ..fault(signal)
                };
                let c = CameraFault {
                    tail: 2,
                    head: 5,
                    axes,
                    effect: CameraEffect::Offset(signal),
                    start_s: 1.0,
                    end_s: 3.0,
                };
                for t in times {
                    let alone = Vector2::new(f.value_on_axis(t, 0), f.value_on_axis(t, 1));
                    assert_eq!(bits(f.value(t)), bits(alone), "{axes:?}, t = {t}");
                    let on_axis =
                        |axis: usize| signal_on_axis(&signal, axes, (1.0, 3.0), c.key(), t, axis);
                    let alone = Vector2::new(on_axis(0), on_axis(1));
                    assert_eq!(bits(c.offset(t)), bits(alone), "camera, {axes:?}, t = {t}");
                }
            }
        }
    }

    #[test]
    fn validation_names_the_field() {
        let mut f = fault(Signal::Noise {
            std_dev: -1.0,
            seed: 0,
            period_s: 0.01,
        });
        assert_eq!(f.validate(3).unwrap_err().field, "std_dev");
        f.signal = Signal::Constant { value: 1.0 };
        f.end_s = 0.5;
        assert_eq!(f.validate(3).unwrap_err().field, "end_s");
        f.end_s = 4.0;
        f.robot = 5;
        assert_eq!(f.validate(3).unwrap_err().field, "robot");
    }
}
