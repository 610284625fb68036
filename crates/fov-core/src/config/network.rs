//! The network the robots' distributed algorithms exchange their messages over
//! ([`NetworkConfig`]), its checks, and the step arithmetic its delivery model
//! ([`crate::network`]) shares with them.

use crate::error::{ConfigError, non_negative, positive};

/// A lossy, delaying network between the robots (absent: every message arrives at once and is
/// never lost).
///
/// Every message of a robot is sampled at `rate_hz`, delivered `delay_s` plus a seeded jitter
/// in $[0, \text{jitter\_s})$ after it was sent, and dropped with probability `loss`,
/// independently per link and message; a receiver keeps the newest message by sequence number.
/// The delivery model itself, with its formulas, is [`crate::network`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkConfig {
    /// Messages per second per robot (at most 1/dt).
    pub rate_hz: f64,
    /// Smallest latency (s).
    pub delay_s: f64,
    /// Width of the uniform jitter added to the latency (s).
    pub jitter_s: f64,
    /// Probability that a message is lost on a link, in [0, 1).
    pub loss: f64,
    /// Seed of the jitter and loss draws.
    pub seed: u64,
}

/// The most steps of history a sender may have to keep
/// ([`NetworkConfig::max_age_steps`]); a network that needs more is refused.
pub const MAX_HISTORY_STEPS: usize = 1_000_000;

/// Relative tolerance of `rate_hz <= 1/dt_s` and of a whole sampling period: 1/dt rounded to
/// a decimal (`rate_hz = 333.3333333` for `dt_s = 0.003`) still counts as one message per step.
pub const RATE_TOLERANCE: f64 = 1e-9;

/// Fraction of a step by which a time may fall short of a step's time and still count as
/// reached: $k$ is the first step with $k \ge x - 10^{-6}$ for a time of $x$ steps, so that
/// $0.02 / 0.01$ computed as $1.9999999999999998$ is step 2.
pub const STEP_TOLERANCE: f64 = 1e-6;

/// The first step $k \ge x - \varepsilon$ ([`STEP_TOLERANCE`]) for a time of `x` steps
/// (`x >= 0`, finite); 0 for `x` within the tolerance of 0.
#[inline]
pub(crate) fn first_step_at(x_steps: f64) -> f64 {
    (x_steps - STEP_TOLERANCE).ceil().max(0.0)
}

impl NetworkConfig {
    /// The ideal network at the step `dt_s`: one message per step, no delay, no jitter, no
    /// loss. Every message of step $k$ is delivered at step $k$ with age 0.
    pub fn ideal(dt_s: f64) -> Self {
        Self {
            rate_hz: 1.0 / dt_s,
            delay_s: 0.0,
            jitter_s: 0.0,
            loss: 0.0,
            seed: 0,
        }
    }

    /// Steps per message, $p = 1 / (\text{rate\_hz} \cdot dt)$, set to the nearest whole
    /// number when within a relative $10^{-9}$ of it (so `rate_hz = 1/dt_s` gives exactly
    /// $p = 1$, and 10 Hz at `dt_s = 0.01` exactly $p = 10$); never below 1.
    pub fn period_steps(&self, dt_s: f64) -> f64 {
        let p = 1.0 / (self.rate_hz * dt_s);
        let whole = p.round();
        if (p - whole).abs() <= RATE_TOLERANCE * p {
            whole.max(1.0)
        } else {
            p.max(1.0)
        }
    }

    /// The most steps a message can take from its send step to its delivery step,
    /// $L = \lceil (\text{delay\_s} + \text{jitter\_s}) / dt - \varepsilon \rceil$ (its latency
    /// is below delay + jitter; $\varepsilon$ = [`STEP_TOLERANCE`]).
    pub fn max_latency_steps(&self, dt_s: f64) -> u64 {
        first_step_at((self.delay_s + self.jitter_s) / dt_s) as u64
    }

    /// Steps of history a sender keeps so that the payload of the message a receiver holds is
    /// still there at every step while no message is lost:
    /// $D = L + \lceil p \rceil + 1$, with $L$ of [`Self::max_latency_steps`] and $p$ of
    /// [`Self::period_steps`]. The message a receiver holds at step $k$ was sent at most
    /// $L + \lceil p \rceil - 1$ steps before (the message sent at the last sampling step at or
    /// before $k - L$ has arrived by $k$), so the $D$ steps $k - D + 1, \ldots, k$ hold it with
    /// one step to spare. Call on a validated configuration ([`Self::validate`] bounds $D$ by
    /// [`MAX_HISTORY_STEPS`]).
    pub fn max_age_steps(&self, dt_s: f64) -> usize {
        self.max_latency_steps(dt_s) as usize + self.period_steps(dt_s).ceil() as usize + 1
    }

    /// Checks the network for a step of `dt_s`: `rate_hz` in $(0, 1/dt]$ (up to a relative
    /// $10^{-9}$), `delay_s` and `jitter_s` finite and $\ge 0$, `loss` in $[0, 1)$, and a
    /// history of at most [`MAX_HISTORY_STEPS`] steps ([`Self::max_age_steps`]). The fields
    /// are named without a prefix (`rate_hz`); a caller that nests the network names it with
    /// [`ConfigError::within`].
    pub fn validate(&self, dt_s: f64) -> Result<(), ConfigError> {
        positive("dt_s", dt_s)?;
        positive("rate_hz", self.rate_hz)?;
        let per_step_hz = 1.0 / dt_s;
        if self.rate_hz > per_step_hz * (1.0 + RATE_TOLERANCE) {
            return Err(ConfigError::new(
                "rate_hz",
                format!("at most one message per step, 1/dt_s = {per_step_hz} Hz"),
                self.rate_hz,
            ));
        }
        non_negative("delay_s", self.delay_s)?;
        non_negative("jitter_s", self.jitter_s)?;
        if !(self.loss.is_finite() && (0.0..1.0).contains(&self.loss)) {
            return Err(ConfigError::new(
                "loss",
                "a probability in [0, 1) (1 would lose every message)",
                self.loss,
            ));
        }
        // In floating point first: the step counts of huge delays do not fit an integer.
        let latency = (self.delay_s + self.jitter_s) / dt_s;
        let depth = first_step_at(latency) + self.period_steps(dt_s).ceil() + 1.0;
        if depth > MAX_HISTORY_STEPS as f64 {
            let (field, value) = if latency >= 1.0 / (self.rate_hz * dt_s) {
                if self.jitter_s > self.delay_s {
                    ("jitter_s", self.jitter_s)
                } else {
                    ("delay_s", self.delay_s)
                }
            } else {
                ("rate_hz", self.rate_hz)
            };
            return Err(ConfigError::new(
                field,
                format!(
                    "a history of at most {MAX_HISTORY_STEPS} steps per robot (delay_s + jitter_s + \
                     one message period, 1/rate_hz, in steps of dt_s = {dt_s} s, plus one: here \
                     {depth:.0} steps)"
                ),
                value,
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn net(rate_hz: f64, delay_s: f64, jitter_s: f64, loss: f64) -> NetworkConfig {
        NetworkConfig {
            rate_hz,
            delay_s,
            jitter_s,
            loss,
            seed: 0,
        }
    }

    #[test]
    fn network_validation_names_the_field_the_expectation_and_the_value() {
        let dt = 0.01;
        assert_eq!(net(100.0, 0.05, 0.02, 0.2).validate(dt), Ok(()));
        assert_eq!(NetworkConfig::ideal(dt).validate(dt), Ok(()));
        let cases = [
            (net(0.0, 0.0, 0.0, 0.0), "rate_hz", "> 0", "0"),
            (net(-1.0, 0.0, 0.0, 0.0), "rate_hz", "> 0", "-1"),
            (net(f64::NAN, 0.0, 0.0, 0.0), "rate_hz", "finite", "NaN"),
            (
                net(101.0, 0.0, 0.0, 0.0),
                "rate_hz",
                "1/dt_s = 100 Hz",
                "101",
            ),
            (net(10.0, -0.1, 0.0, 0.0), "delay_s", ">= 0", "-0.1"),
            (
                net(10.0, f64::INFINITY, 0.0, 0.0),
                "delay_s",
                "finite",
                "inf",
            ),
            (net(10.0, 0.0, -1e-3, 0.0), "jitter_s", ">= 0", "-0.001"),
            (net(10.0, 0.0, 0.0, 1.0), "loss", "[0, 1)", "1"),
            (net(10.0, 0.0, 0.0, -0.1), "loss", "[0, 1)", "-0.1"),
            (net(10.0, 0.0, 0.0, f64::NAN), "loss", "[0, 1)", "NaN"),
            (
                net(10.0, 1e4, 0.0, 0.0),
                "delay_s",
                "at most 1000000 steps",
                "10000",
            ),
            (
                net(10.0, 1.0, 1e300, 0.0),
                "jitter_s",
                "at most 1000000",
                "1e300",
            ),
            (
                net(1e-6, 0.0, 0.0, 0.0),
                "rate_hz",
                "at most 1000000",
                "0.000001",
            ),
        ];
        for (n, field, expected, found) in cases {
            let e = n.validate(dt).unwrap_err();
            assert_eq!(e.field, field, "{e}");
            assert!(e.expected.contains(expected), "{e}");
            assert_eq!(e.found, found, "{e}");
        }
        let e = net(10.0, 0.0, 0.0, 2.0)
            .validate(dt)
            .unwrap_err()
            .within("network");
        assert_eq!(
            e.to_string(),
            "field `network.loss`: expected a probability in [0, 1) (1 would lose every message), found 2"
        );
        assert_eq!(
            net(10.0, 0.0, 0.0, 0.0).validate(0.0).unwrap_err().field,
            "dt_s"
        );
    }

    #[test]
    fn a_rate_of_one_over_dt_is_one_message_per_step_whatever_its_rounding() {
        for dt in [0.01, 0.001, 0.003, 0.1, 0.02, 1.0 / 3.0, 0.0125, 7e-4] {
            let ideal = NetworkConfig::ideal(dt);
            assert_eq!(ideal.validate(dt), Ok(()), "dt = {dt}");
            assert_eq!(ideal.period_steps(dt), 1.0, "dt = {dt}");
            assert_eq!(ideal.max_age_steps(dt), 2, "dt = {dt}");
            // 1/dt written with ten significant digits.
            let written: f64 = format!("{:.10e}", 1.0 / dt).parse().unwrap();
            assert_eq!(
                net(written, 0.0, 0.0, 0.0).validate(dt),
                Ok(()),
                "dt = {dt}"
            );
            assert_eq!(
                net(written, 0.0, 0.0, 0.0).period_steps(dt),
                1.0,
                "dt = {dt}"
            );
        }
        assert_eq!(net(10.0, 0.0, 0.0, 0.0).period_steps(0.01), 10.0);
        let third = net(3.0, 0.0, 0.0, 0.0).period_steps(0.01);
        assert!((third - 100.0 / 3.0).abs() < 1e-12, "{third}");
    }

    #[test]
    fn the_network_history_depth_is_latency_plus_one_period_plus_one_step() {
        // 0.05 + 0.03 = 0.08 s = 8 steps (computed as 7.999... or 8.000...1), a period of 10.
        assert_eq!(net(10.0, 0.05, 0.03, 0.0).max_latency_steps(0.01), 8);
        assert_eq!(net(10.0, 0.05, 0.03, 0.0).max_age_steps(0.01), 8 + 10 + 1);
        assert_eq!(net(100.0, 0.0, 0.0, 0.0).max_age_steps(0.01), 2);
        assert_eq!(net(100.0, 0.0, 0.015, 0.0).max_latency_steps(0.01), 2);
        assert_eq!(net(3.0, 0.0, 0.0, 0.0).max_age_steps(0.01), 34 + 1);
    }
}
