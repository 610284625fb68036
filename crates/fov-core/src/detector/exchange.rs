//! The detector's messages over a [`Network`]: the broadcasts $(\hat p_j, \hat u_j)$ the tails
//! compare with their cameras, and the rounds of test results and alarms isolation needs.
//!
//! **Edge residuals from delayed broadcasts.** The tail i keeps its own samples (its camera's
//! $z_{ij}$, its $\hat p_i$ and heading) for as long as a message can be in flight. When the
//! head's message sent at step $k_s$ arrives, it forms the residual of that instant,
//!
//! $$r_{ij}(k_s) = z_{ij}(k_s) - R(\theta_i(k_s))^\top\big(\hat p_j(k_s) - \hat p_i(k_s)\big),$$
//!
//! so a stale broadcast is never compared with a fresh measurement: the residual has the same
//! law as without a network, only fewer samples (one per message received).
//!
//! **Isolation in rounds.** A window closed at step $k_c$ is decided in two rounds of
//! $w = \lceil q p \rceil - 1 + L$ steps each ($p$ steps per message, $L$ the largest latency
//! in steps, q the broadcasts a round repeats its message in: 1 on a network that loses nothing,
//! else as many as fit, up to three, with $2w$ shorter than a window, so that a round is lost
//! with probability $\text{loss}^q$): by $k_c + w$ every head has the tests its in-neighbours
//! sent about it and decides its sensor alarm; by $k_c + 2w$ every tail has its head's decision
//! and decides its camera alarms. A robot that misses a message of its round keeps its
//! decision of the window before (a test it does not have might explain what it sees). The
//! alarms are stamped $k_c + 2w$, when the robots acting on them know them. With the ideal
//! network ($w = 0$) this is the detector without a network, bit for bit.

use super::{Broadcast, ClosedLoop, Detector, NoiseEstimate};
use crate::error::ConfigError;
use crate::graph::DiGraph;
use crate::network::{History, Link, Network};
use nalgebra::Vector2;

pub use crate::config::NetworkConfig;

/// The most broadcasts a round of isolation repeats its message in.
pub const MAX_REPEATS: u64 = 3;

/// What a robot broadcasts at a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Payload {
    pub p_hat_m: Vector2<f64>,
    pub u_mps: Vector2<f64>,
}

/// What the tail of an edge keeps of a step for its later comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Own {
    /// The camera's measurement, if it saw its head.
    pub z: Option<Vector2<f64>>,
    /// The tail's $\hat p_i$.
    pub p_hat_m: Vector2<f64>,
    /// The tail's heading (world unit vector).
    pub heading: Vector2<f64>,
}

/// The per-window sums of the residuals (a copy held while a window's rounds run).
#[derive(Debug, Clone, Default)]
pub(super) struct Sums {
    pub e_sq: Vec<f64>,
    pub e_sum: Vec<Vector2<f64>>,
    pub e_count: Vec<u32>,
    pub m_sq: Vec<f64>,
    pub m_sum: Vec<Vector2<f64>>,
    pub m_count: Vec<u32>,
}

/// The steps w of one round of isolation over `net` for windows of `window_steps` steps
/// (module docs): a round carries its message in q consecutive broadcasts, one on a network
/// that loses nothing, else as many as fit (up to [`MAX_REPEATS`]) with two rounds shorter
/// than a window. Refused when not even one broadcast per round fits, naming `network.rate_hz`
/// when the message period alone does not, else the larger of `network.delay_s` and
/// `network.jitter_s`.
pub fn round_steps(net: &Network, window_steps: u64) -> Result<u64, ConfigError> {
    let round = |repeats: u64| {
        (repeats as f64 * net.period_steps()).ceil() as u64 - 1 + net.max_latency_steps()
    };
    let repeats = if net.config().loss == 0.0 {
        1
    } else {
        (1..=MAX_REPEATS)
            .rev()
            .find(|&r| 2 * round(r) < window_steps)
            .unwrap_or(1)
    };
    let w = round(repeats);
    if 2 * w >= window_steps {
        let c = net.config();
        let dt_s = net.dt_s();
        // Blame the rate when its period alone does not fit, else the larger latency term.
        let field = if 2 * round(1).saturating_sub(net.max_latency_steps()) >= window_steps {
            "network.rate_hz"
        } else if c.jitter_s > c.delay_s {
            "network.jitter_s"
        } else {
            "network.delay_s"
        };
        // Four significant digits: the message stays one short line.
        let g = |x: f64| {
            if x == 0.0 || !x.is_finite() {
                return x;
            }
            let p = 10f64.powi(3 - x.abs().log10().floor() as i32);
            (x * p).round() / p
        };
        return Err(ConfigError::new(
            field,
            format!(
                "the two rounds of isolation, 2 × (1/rate_hz − dt_s + delay_s + jitter_s) = {} s, within detector.window_s = {} s",
                g((2 * w) as f64 * dt_s),
                g(window_steps as f64 * dt_s)
            ),
            format!(
                "rate_hz = {}, delay_s = {}, jitter_s = {}",
                g(c.rate_hz),
                g(c.delay_s),
                g(c.jitter_s)
            ),
        ));
    }
    Ok(w)
}

/// The network state of the detector (allocated once).
#[derive(Debug, Clone)]
pub(super) struct Exchange {
    pub net: Network,
    /// The step of the last sample.
    pub step: u64,
    /// Per robot: its broadcasts by step.
    pub payload: Vec<History<Payload>>,
    /// Per edge: the tail's own samples by step.
    pub own: Vec<History<Own>>,
    /// Per edge: the link from its head to its tail.
    pub links: Vec<Link>,
    /// Per edge: the newest broadcast of its head its tail holds.
    pub received: Vec<Option<Broadcast>>,
    /// Steps of one round, w.
    pub round_steps: u64,
    /// A closed window waiting for its rounds: its close step, and its sums.
    pub pending: Option<u64>,
    pub held: Sums,
    /// Per edge, for the window being decided: whether the head has the tail's test (round 1),
    /// and whether the tail has the head's decision (round 2).
    pub known_by_head: Vec<bool>,
    pub known_by_tail: Vec<bool>,
}

impl Exchange {
    /// The exchange of a swarm with graph `g` over `cfg` at the step `dt_s`, for windows of
    /// `window_steps` steps.
    pub fn new(
        cfg: NetworkConfig,
        dt_s: f64,
        g: &DiGraph,
        window_steps: u64,
    ) -> Result<Self, ConfigError> {
        let net = Network::new(cfg, dt_s).map_err(|e| e.within("network"))?;
        let (n, m) = (g.robots(), g.edge_count());
        let round_steps = round_steps(&net, window_steps)?;
        let depth = net.max_age_steps();
        let zero = Vector2::zeros();
        let payload = History::new(
            depth,
            Payload {
                p_hat_m: zero,
                u_mps: zero,
            },
        );
        let own = History::new(
            depth,
            Own {
                z: None,
                p_hat_m: zero,
                heading: zero,
            },
        );
        Ok(Self {
            net,
            step: 0,
            payload: vec![payload; n],
            own: vec![own; m],
            links: g
                .edges()
                .iter()
                .map(|e| Link::new(e.head, e.tail))
                .collect(),
            received: vec![None; m],
            round_steps,
            pending: None,
            held: Sums {
                e_sq: vec![0.0; m],
                e_sum: vec![zero; m],
                e_count: vec![0; m],
                m_sq: vec![0.0; n],
                m_sum: vec![zero; n],
                m_count: vec![0; n],
            },
            known_by_head: vec![true; m],
            known_by_tail: vec![true; m],
        })
    }

    /// Forgets every message (the histories keep their memory).
    pub fn clear(&mut self, g: &DiGraph) {
        self.step = 0;
        self.payload.iter_mut().for_each(History::clear);
        self.own.iter_mut().for_each(History::clear);
        for (l, e) in self.links.iter_mut().zip(g.edges()) {
            *l = Link::new(e.head, e.tail);
        }
        self.received.iter_mut().for_each(|v| *v = None);
        self.pending = None;
    }

    /// Whether a message of the round sent by `from` to `to` at a step in `[first, deadline]`
    /// arrives by `deadline`.
    fn delivered(&self, from: usize, to: usize, first: u64, deadline: u64) -> bool {
        let net = &self.net;
        let mut s = if first == 0 {
            0
        } else {
            net.newest_sent_by(first - 1) + 1
        };
        while net.send_step(s) <= deadline {
            if net
                .delivery_step(from, to, s)
                .is_some_and(|d| d <= deadline)
            {
                return true;
            }
            s += 1;
        }
        false
    }

    /// Who knows what of the window closed at `close_step` (module docs).
    pub fn decide_rounds(&mut self, g: &DiGraph, close_step: u64) {
        let w = self.round_steps;
        for (e, edge) in g.edges().iter().enumerate() {
            self.known_by_head[e] =
                self.delivered(edge.tail, edge.head, close_step, close_step + w);
            self.known_by_tail[e] =
                self.delivered(edge.head, edge.tail, close_step + w, close_step + 2 * w);
        }
    }
}

impl Detector {
    /// The edge residuals of a step over the network (module docs): the tails keep their own
    /// samples and compare each broadcast that arrives with their samples of its send step; a
    /// closed window waits for its rounds.
    #[inline(never)]
    pub(super) fn sample_edges_over_network<L: ClosedLoop + ?Sized>(
        &mut self,
        d: &L,
        t_s: f64,
        x: &[f64],
    ) {
        // Out of the detector while its samples are added (a pointer's move, no allocation).
        let Some(mut ex) = self.exchange.take() else {
            return;
        };
        ex.step += 1;
        let k = ex.step;
        for (i, h) in ex.payload.iter_mut().enumerate() {
            h.push(Payload {
                p_hat_m: self.p_hat_sent[i],
                u_mps: self.u_sent[i],
            });
        }
        let g = d.graph();
        let dt = d.dt_s();
        for (e, edge) in g.edges().iter().enumerate() {
            let heading = d.heading(edge.tail, x);
            ex.own[e].push(Own {
                z: d.measurement(e, t_s, x, heading),
                p_hat_m: self.p_hat_sent[edge.tail],
                heading,
            });
            let Some(got) = ex.links[e].poll(&ex.net, k) else {
                continue;
            };
            let (Some(pay), Some(own)) = (
                ex.payload[edge.head].get(got.send_step),
                ex.own[e].get(got.send_step),
            ) else {
                continue;
            };
            ex.received[e] = Some(Broadcast {
                p_hat_m: pay.p_hat_m,
                u_mps: pay.u_mps,
                sent_s: got.send_step as f64 * dt,
            });
            if let Some(z) = own.z {
                let r = super::edge_residual(z, own.heading, own.p_hat_m, pay.p_hat_m);
                // Consecutive messages are consecutive samples of the residual.
                self.add_edge_sample(e, r, got.seq);
            }
        }
        self.sent_s = t_s;
        self.in_window += 1;
        let round = ex.round_steps;
        let closed = self.in_window >= self.window_steps;
        if closed {
            ex.pending = Some(k);
        }
        let due = match ex.pending {
            Some(close) if k >= close + 2 * round => {
                ex.pending = None;
                ex.decide_rounds(g, close);
                true
            }
            _ => false,
        };
        self.exchange = Some(ex);
        if closed && round > 0 {
            // Hold the closed window's sums; the next window starts empty.
            swap_sums(self);
            self.clear_window();
            self.e_est.iter_mut().for_each(NoiseEstimate::set_aside);
            self.m_est.iter_mut().for_each(NoiseEstimate::set_aside);
        }
        if due {
            if round > 0 {
                swap_sums(self);
            }
            let in_window = self.in_window;
            self.close_window(g, t_s, x);
            if round > 0 {
                // The sums of the window in progress come back.
                swap_sums(self);
                self.in_window = in_window;
            }
        }
    }
}

/// Swaps the detector's window sums with the exchange's held copy: the closed window goes aside
/// while its rounds run, and comes back (and leaves again) for its decision.
fn swap_sums(det: &mut Detector) {
    let Some(ex) = det.exchange.as_deref_mut() else {
        return;
    };
    let h = &mut ex.held;
    std::mem::swap(&mut det.e_sq, &mut h.e_sq);
    std::mem::swap(&mut det.e_sum, &mut h.e_sum);
    std::mem::swap(&mut det.e_count, &mut h.e_count);
    std::mem::swap(&mut det.m_sq, &mut h.m_sq);
    std::mem::swap(&mut det.m_sum, &mut h.m_sum);
    std::mem::swap(&mut det.m_count, &mut h.m_count);
}
