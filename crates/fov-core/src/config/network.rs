//! The network the robots' distributed algorithms exchange their messages over
//! ([`NetworkConfig`]).

/// A lossy, delaying network between the robots (absent: every message arrives at once and is
/// never lost).
///
/// Every message of a robot is sampled at `rate_hz`, delivered `delay_s` plus a seeded jitter
/// in $[0, \text{jitter\_s})$ after it was sent, and dropped with probability `loss`,
/// independently per link and message; a receiver keeps the newest message by sequence number.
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
