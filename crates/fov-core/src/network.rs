//! The delivery model of the network between the robots: when each message is sent, whether
//! it is lost, when it arrives, and what a receiver holds ([`Network`], [`Link`],
//! [`History`]).
//!
//! Deterministic and allocation-free after construction: every draw is a counter-based hash of
//! (seed, sender, receiver, sequence number), so a message's fate does not depend on which
//! other messages were looked at, in which order, or on how many threads.
//!
//! # The model
//!
//! Time is the step index $k$ (time $k \cdot dt$). With $p = 1/(\text{rate\_hz} \cdot dt)$
//! steps per message ([`NetworkConfig::period_steps`]; a whole number when within $10^{-9}$ of
//! one), message $s = 0, 1, 2, \ldots$ of a sender is **sent** at the first step whose time is
//! at or after $s / \text{rate\_hz}$:
//!
//! $$k_s = \lceil s \cdot p - \varepsilon \rceil,$$
//!
//! with $\varepsilon = 10^{-6}$ of a step for the rounding of $s \cdot p$ (for a whole $p$,
//! $k_s = s \cdot p$ exactly: `rate_hz = 1/dt_s` sends at every step, 10 Hz at `dt_s = 0.01`
//! at every 10th). It goes to every receiver at once; on the link from sender $i$ to receiver
//! $j$ it is
//!
//! - **lost** when $U_\ell(i, j, s) < \text{loss}$,
//! - else **delivered** after the latency $a_s = \text{delay\_s} + \text{jitter\_s} \cdot
//!   U_a(i, j, s)$, at the first step whose time is at or after the send time plus the
//!   latency: $d_s = k_s + \lceil a_s / dt - \varepsilon \rceil$, so
//!   $a_s \le (d_s - k_s)\,dt < a_s + dt$ (up to $\varepsilon$),
//!
//! where $U_\ell$ and $U_a$ are uniform in $(0, 1)$ and independent of each other and of every
//! other (link, message): 53 bits of the SplitMix64 finaliser of the key (seed, domain, $i$,
//! $j$, $s$), one domain per draw, as the noise faults of [`crate::faults`] draw theirs. The
//! probability of a loss is `loss` (to $2^{-53}$), the latency is uniform on
//! $[\text{delay\_s}, \text{delay\_s} + \text{jitter\_s})$.
//!
//! A receiver keeps, per link, the newest message by sequence number ([`Link`]): polled at
//! step $k$, the link takes the message of largest $s$ with $d_s \le k$, when it is newer than
//! the one it holds. Messages that arrive out of order never move it back: a message older
//! than the one held is ignored, and its age is $k - k_s$ steps. The ideal network
//! ([`NetworkConfig::ideal`]: rate $1/dt$, no delay, no jitter, no loss) delivers message $k$
//! at step $k$ with age 0.
//!
//! The payloads live with the sender: one value per step in a [`History`] of
//! [`Network::max_age_steps`] steps, read at the held message's send step.

use crate::config::{NetworkConfig, first_step_at};
use crate::error::ConfigError;
use crate::faults::{mix, unit};

pub use crate::config::{MAX_HISTORY_STEPS, RATE_TOLERANCE, STEP_TOLERANCE};

/// Hash domain of the loss draw $U_\ell$.
const LOSS_DOMAIN: u64 = 0x6A09_E667_F3BC_C908;
/// Hash domain of the latency draw $U_a$.
const LATENCY_DOMAIN: u64 = 0xBB67_AE85_84CA_A73B;

/// A uniform draw in (0, 1) that depends only on (seed, domain, sender, receiver, sequence).
#[inline]
fn draw(seed: u64, domain: u64, sender: usize, receiver: usize, seq: u64) -> f64 {
    let key = mix(mix(mix(mix(seed ^ domain) ^ sender as u64) ^ receiver as u64) ^ seq);
    unit(mix(key))
}

/// The sampling period in steps: exactly whole, or not.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Period {
    /// $p$ a whole number of steps: $k_s = s \cdot p$ in integers.
    Whole(u64),
    /// $p$ not a whole number: $k_s = \lceil s p - \varepsilon \rceil$.
    Fraction(f64),
}

/// The delivery model of a validated [`NetworkConfig`] at a step of `dt_s` (see the
/// [module](self) for the formulas). It holds no per-message state: every answer is a function
/// of its arguments.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    config: NetworkConfig,
    dt_s: f64,
    period: Period,
    max_latency_steps: u64,
    max_age_steps: usize,
}

/// The steps of history a sender keeps, $L + \lceil p \rceil + 1$
/// ([`NetworkConfig::max_age_steps`]), after checking the configuration.
pub fn max_age_steps(config: &NetworkConfig, dt_s: f64) -> Result<usize, ConfigError> {
    config.validate(dt_s)?;
    Ok(config.max_age_steps(dt_s))
}

impl Network {
    /// The model of `config` at the step `dt_s`, after [`NetworkConfig::validate`].
    pub fn new(config: NetworkConfig, dt_s: f64) -> Result<Self, ConfigError> {
        config.validate(dt_s)?;
        let p = config.period_steps(dt_s);
        let period = if p.fract() == 0.0 {
            Period::Whole(p as u64)
        } else {
            Period::Fraction(p)
        };
        Ok(Self {
            config,
            dt_s,
            period,
            max_latency_steps: config.max_latency_steps(dt_s),
            max_age_steps: config.max_age_steps(dt_s),
        })
    }

    /// The ideal network at `dt_s` ([`NetworkConfig::ideal`]); `dt_s` must be finite and > 0.
    pub fn ideal(dt_s: f64) -> Result<Self, ConfigError> {
        Self::new(NetworkConfig::ideal(dt_s), dt_s)
    }

    /// The configuration.
    pub fn config(&self) -> &NetworkConfig {
        &self.config
    }

    /// The step (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Steps per message, $p$.
    pub fn period_steps(&self) -> f64 {
        match self.period {
            Period::Whole(p) => p as f64,
            Period::Fraction(p) => p,
        }
    }

    /// The most steps from a message's send step to its delivery step, $L$.
    pub fn max_latency_steps(&self) -> u64 {
        self.max_latency_steps
    }

    /// The steps of history a sender keeps, $L + \lceil p \rceil + 1$ (the depth of its
    /// [`History`]; see [`NetworkConfig::max_age_steps`]).
    pub fn max_age_steps(&self) -> usize {
        self.max_age_steps
    }

    /// The send step of message `seq`, $k_s$.
    #[inline]
    pub fn send_step(&self, seq: u64) -> u64 {
        match self.period {
            Period::Whole(p) => seq.saturating_mul(p),
            Period::Fraction(p) => first_step_at(seq as f64 * p) as u64,
        }
    }

    /// The newest message sent at or before `step`: the largest $s$ with $k_s \le$ `step`
    /// (message 0 is sent at step 0).
    #[inline]
    pub fn newest_sent_by(&self, step: u64) -> u64 {
        match self.period {
            Period::Whole(p) => step / p,
            Period::Fraction(p) => {
                // A guess within one of the answer, then made consistent with `send_step`.
                let mut s = ((step as f64 + 2.0 * STEP_TOLERANCE) / p) as u64;
                while s > 0 && self.send_step(s) > step {
                    s -= 1;
                }
                while self.send_step(s + 1) <= step {
                    s += 1;
                }
                s
            }
        }
    }

    /// The message sent at `step`, if one is.
    #[inline]
    pub fn sent_at(&self, step: u64) -> Option<u64> {
        let s = self.newest_sent_by(step);
        (self.send_step(s) == step).then_some(s)
    }

    /// Whether message `seq` is lost on the link `sender` → `receiver`:
    /// $U_\ell(i, j, s) < \text{loss}$.
    #[inline]
    pub fn lost(&self, sender: usize, receiver: usize, seq: u64) -> bool {
        self.config.loss > 0.0
            && draw(self.config.seed, LOSS_DOMAIN, sender, receiver, seq) < self.config.loss
    }

    /// The latency of message `seq` on the link `sender` → `receiver` (s):
    /// $a_s = \text{delay\_s} + \text{jitter\_s} \cdot U_a(i, j, s)$.
    #[inline]
    pub fn latency_s(&self, sender: usize, receiver: usize, seq: u64) -> f64 {
        let c = &self.config;
        if c.jitter_s == 0.0 {
            return c.delay_s;
        }
        c.delay_s + c.jitter_s * draw(c.seed, LATENCY_DOMAIN, sender, receiver, seq)
    }

    /// The step at which message `seq` arrives on the link `sender` → `receiver`,
    /// $d_s = k_s + \lceil a_s / dt - \varepsilon \rceil$; `None` when it is lost.
    #[inline]
    pub fn delivery_step(&self, sender: usize, receiver: usize, seq: u64) -> Option<u64> {
        if self.lost(sender, receiver, seq) {
            return None;
        }
        let latency = first_step_at(self.latency_s(sender, receiver, seq) / self.dt_s) as u64;
        Some(self.send_step(seq) + latency)
    }
}

/// A message as a receiver holds it at a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Delivery {
    /// Sequence number $s$.
    pub seq: u64,
    /// Send step $k_s$ (read the payload there in the sender's [`History`]).
    pub send_step: u64,
    /// Age at the step asked about, $k - k_s$ (steps).
    pub age_steps: u64,
}

/// What the receiver of one link (sender → receiver) holds: the newest message by sequence
/// number delivered so far.
///
/// [`Link::poll`] at steps that never decrease; it looks at the messages sent since the
/// oldest one that could still have been in flight at the previous poll (the messages in
/// flight, about $(L + 1)/p + 1$ of them, when it is polled at every step) and allocates
/// nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Link {
    sender: usize,
    receiver: usize,
    /// (sequence number, send step) of the message held.
    held: Option<(u64, u64)>,
    /// Every message below this one has arrived or was lost by the last poll.
    settled: u64,
    /// The last step polled.
    last_step: Option<u64>,
}

impl Link {
    /// A link that holds nothing yet.
    pub fn new(sender: usize, receiver: usize) -> Self {
        Self {
            sender,
            receiver,
            held: None,
            settled: 0,
            last_step: None,
        }
    }

    /// The sending robot.
    pub fn sender(&self) -> usize {
        self.sender
    }

    /// The receiving robot.
    pub fn receiver(&self) -> usize {
        self.receiver
    }

    /// The message held at `step` (with its age at `step`), if any has arrived.
    pub fn held(&self, step: u64) -> Option<Delivery> {
        self.held.map(|(seq, send_step)| Delivery {
            seq,
            send_step,
            age_steps: step.saturating_sub(send_step),
        })
    }

    /// Polls the link at `step`: the newest message delivered by `step` ($d_s \le k$), when
    /// it is newer than the one held (which it then replaces); `None` when nothing newer has
    /// arrived. A step before the last one polled changes nothing and returns `None`.
    pub fn poll(&mut self, net: &Network, step: u64) -> Option<Delivery> {
        if self.last_step.is_some_and(|last| step < last) {
            return None;
        }
        self.last_step = Some(step);
        let newest = net.newest_sent_by(step);
        let lowest = self
            .held
            .map_or(self.settled, |(seq, _)| self.settled.max(seq + 1));
        let mut found = None;
        let mut s = newest;
        while s >= lowest {
            if net
                .delivery_step(self.sender, self.receiver, s)
                .is_some_and(|d| d <= step)
            {
                found = Some(s);
                break;
            }
            if s == 0 {
                break;
            }
            s -= 1;
        }
        // Every message sent at or before step - L has arrived (or was lost) by `step`.
        if let Some(old) = step.checked_sub(net.max_latency_steps()) {
            self.settled = self.settled.max(net.newest_sent_by(old) + 1);
        }
        let seq = found?;
        let send_step = net.send_step(seq);
        self.held = Some((seq, send_step));
        Some(Delivery {
            seq,
            send_step,
            age_steps: step - send_step,
        })
    }
}

/// The last `depth` values of a per-step series (a sender's payloads), in a ring: push one
/// value per step, read the value of step $k$ while $k$ is among the last `depth` steps
/// pushed. Allocates once, at construction.
#[derive(Debug, Clone, PartialEq)]
pub struct History<T: Copy> {
    values: Box<[T]>,
    /// Steps pushed so far (the next step's index).
    len: u64,
}

impl<T: Copy> History<T> {
    /// An empty history of `depth` steps (at least 1), its slots filled with `fill`.
    pub fn new(depth: usize, fill: T) -> Self {
        Self {
            values: vec![fill; depth.max(1)].into_boxed_slice(),
            len: 0,
        }
    }

    /// Steps held at most.
    pub fn depth(&self) -> usize {
        self.values.len()
    }

    /// Steps pushed so far: the next push is the value of this step.
    pub fn steps(&self) -> u64 {
        self.len
    }

    /// Appends the value of the next step and returns that step's index.
    pub fn push(&mut self, value: T) -> u64 {
        let step = self.len;
        let depth = self.values.len() as u64;
        self.values[(step % depth) as usize] = value;
        self.len += 1;
        step
    }

    /// The value of `step`, if it was pushed and is among the last `depth` steps.
    pub fn get(&self, step: u64) -> Option<T> {
        let depth = self.values.len() as u64;
        (step < self.len && self.len - step <= depth).then(|| self.values[(step % depth) as usize])
    }

    /// Forgets every value (the slots keep their memory).
    pub fn clear(&mut self) {
        self.len = 0;
    }
}

#[cfg(test)]
mod tests;
