//! One party of a deployment (the world, or a robot process) as a Zenoh peer: what it sends,
//! sealed in an envelope; what it receives, through its [`Gate`]; its liveliness token and
//! the others'; and the start-up barrier.

use super::envelope::{Body, Control, Envelope, Gate, Ignored, Refusal, seal};
use super::{Net, Peer, open, put};
use anyhow::{Result, anyhow, bail};
use fov_core::robot::Message;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use zenoh::Wait;
use zenoh::sample::SampleKind;

/// Nanoseconds since the Unix epoch.
pub(crate) fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// What comes in.
pub(crate) enum Event {
    /// A sample on a key only party `allowed` may send on (`None`: any party).
    Sample {
        allowed: Option<u32>,
        bytes: Vec<u8>,
    },
    /// A party's liveliness token appeared (`true`) or was lost.
    Alive { party: u32, alive: bool },
}

/// An admitted message.
pub(crate) enum Incoming {
    Split(Message),
    Control(Envelope, Control),
    Alive { party: u32, alive: bool },
}

/// The process-wide part of a party, shared by the robots a process hosts.
pub(crate) struct Shared {
    pub peer: Peer,
    pub net: Net,
    pub party: u32,
    pub scenario: u64,
    epoch: u64,
    seq: AtomicU64,
    /// The liveliness token, kept for the party's life.
    _token: zenoh::liveliness::LivelinessToken,
    /// Everything that failed to send is an error of the party.
    sent: AtomicU64,
    /// Ignored samples of this process's gates, added when each robot ends.
    pub ignored: Mutex<Ignored>,
}

impl Shared {
    /// Opens party `party`'s peer and declares its liveliness token `alive/<party>`.
    pub fn open(net: &Net, party: u32, scenario: u64) -> Result<Arc<Self>> {
        let peer = open(net, party as usize)?;
        let token = peer
            .liveliness()
            .declare_token(net.key(&format!("alive/{party}")))
            .wait()
            .map_err(|e| anyhow!("declaring party {party}'s liveliness token: {e}"))?;
        Ok(Arc::new(Self {
            peer,
            net: net.clone(),
            party,
            scenario,
            epoch: now_ns().max(1),
            seq: AtomicU64::new(0),
            _token: token,
            sent: AtomicU64::new(0),
            ignored: Mutex::new(Ignored::default()),
        }))
    }

    /// Sends `body` on `fov/<run>/<rest>`.
    pub fn send(&self, rest: &str, body: &Body) -> Result<()> {
        let env = Envelope {
            scenario: self.scenario,
            sender: self.party,
            epoch: self.epoch,
            seq: self.seq.fetch_add(1, Ordering::SeqCst) + 1,
            sent_ns: now_ns(),
        };
        self.sent.fetch_add(1, Ordering::Relaxed);
        put(&self.peer, &self.net.key(rest), seal(&env, body))
    }

    /// Sends one of the split's messages.
    pub fn send_split(&self, rest: &str, m: Message) -> Result<()> {
        self.send(rest, &Body::Split(m))
    }

    /// Closes the peer.
    pub fn close(&self, who: &str) -> Result<()> {
        self.peer
            .close()
            .wait()
            .map_err(|e| anyhow!("closing {who}'s Zenoh peer: {e}"))
    }
}

/// The party whose samples speak for `robot` (0-based).
pub(crate) fn party_of(net: &Net, robot: usize) -> u32 {
    1 + (robot / net.robots_per_party.max(1)) as u32
}

/// The speaker of the world's and the processes' own samples.
const PROCESS: u32 = u32::MAX;

/// The party a body names as its sender (if it names one), and the robot it speaks for.
fn claimed(net: &Net, body: &Body) -> (Option<u32>, u32) {
    let robot = |r: usize| (Some(party_of(net, r)), r as u32);
    match body {
        Body::Split(m) => match m {
            Message::Measurement(_) => (Some(0), PROCESS),
            Message::Position(b) => robot(b.from),
            Message::Command(c) => robot(c.robot),
            Message::Terms(t) => robot(t.from),
            Message::Share(s) => robot(s.from),
            Message::DetectorSample(_) => (Some(0), PROCESS),
            Message::DetectorPosition(b) => robot(b.from),
            Message::EdgeTest(t) => robot(t.from),
            Message::SensorDecision(d) => robot(d.from),
        },
        Body::Control(c) => match c {
            Control::Silent { by, .. } => robot(*by as usize),
            Control::Report { robot: r, .. } => robot(*r as usize),
            Control::Detected { by, .. } => robot(*by as usize),
            Control::Done { .. } => (Some(0), PROCESS),
            Control::Ready { .. } => (None, PROCESS),
        },
    }
}

/// One receiver's subscriptions (a robot's, or the world's), its gate and what it holds.
pub(crate) struct Inbox {
    pub shared: Arc<Shared>,
    tx: Sender<Event>,
    rx: Receiver<Event>,
    pub gate: Gate,
    /// Split messages that came before their turn.
    pub held: Vec<Message>,
    /// Control messages and liveliness events not yet looked at.
    pub events: Vec<Incoming>,
    /// The error for a party heard announcing another run (scenario, mode or K).
    pub foreign: Option<String>,
    /// Real time with a `[network]` section: the delay, jitter and loss injected on the
    /// neighbours' messages this inbox receives.
    pub model: Option<Injected>,
}

/// The scenario's `[network]` section on one robot in real time: the broadcast rate of its own
/// law messages ([`Rate`]), and the delay, jitter and loss injected on its incoming neighbour
/// messages (positions, terms, shares), per link.
pub(crate) struct Injected {
    /// The rate at which this robot broadcasts.
    pub rate: Rate,
    delay: Duration,
    jitter_s: f64,
    loss: f64,
    rng: rand_chacha::ChaCha8Rng,
    /// Messages on their way, with when they arrive.
    pending: Vec<(Instant, Message)>,
    /// Neighbour messages seen and lost.
    pub seen: u64,
    pub lost: u64,
}

impl Injected {
    /// The model of `cfg` at the step `dt_s` for the inbox of robot `robot` (its own stream of
    /// draws).
    ///
    /// # Errors
    /// A network `fov_core::network::Network::new` refuses (the scenario's checks refuse it
    /// first).
    pub fn new(cfg: &fov_core::swarm::NetworkConfig, dt_s: f64, robot: usize) -> Result<Self> {
        use rand::SeedableRng;
        let stream = (robot as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        Ok(Self {
            rate: Rate::new(fov_core::network::Network::new(*cfg, dt_s)?),
            delay: Duration::from_secs_f64(cfg.delay_s),
            jitter_s: cfg.jitter_s,
            loss: cfg.loss,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed ^ stream),
            pending: Vec::new(),
            seen: 0,
            lost: 0,
        })
    }

    /// The counts a robot reports: neighbour messages seen, lost by the injected loss, its
    /// broadcasts, and its messages the rate kept back.
    pub fn counts(&self) -> [u64; 4] {
        [self.seen, self.lost, self.rate.broadcasts, self.rate.unsent]
    }

    /// Takes a neighbour's message: lost with probability `loss`, else due after the delay and
    /// a uniform jitter.
    fn take(&mut self, m: Message) {
        use rand::RngExt;
        self.seen += 1;
        if self.loss > 0.0 && self.rng.random::<f64>() < self.loss {
            self.lost += 1;
            return;
        }
        let jitter = Duration::from_secs_f64(self.jitter_s * self.rng.random::<f64>());
        self.pending.push((Instant::now() + self.delay + jitter, m));
    }

    /// The messages due by now, in the order they are due.
    fn due(&mut self, held: &mut Vec<Message>) {
        let now = Instant::now();
        self.pending.sort_by_key(|(t, _)| *t);
        let k = self.pending.partition_point(|(t, _)| *t <= now);
        held.extend(self.pending.drain(..k).map(|(_, m)| m));
    }

    fn next_due(&self) -> Option<Instant> {
        self.pending.iter().map(|(t, _)| *t).min()
    }
}

/// The broadcast rate of a robot's law messages in real time, as the network model of
/// `fov_core::network` samples a sender's messages: with $p = 1/(\text{rate\_hz}\,\Delta t)$
/// steps per message, broadcast s is due at step $k_s = \lceil s p - \varepsilon \rceil$
/// (`Network::send_step`). A real-time robot acts on the newest measurement and may skip
/// steps, so its broadcast goes out at the first step it acts on at or after $k_s$, and the
/// next one due is then the first whose $k_s$ is after that step. A robot that acts on every
/// step broadcasts at the steps of `Network::sent_at`, once every p steps. A broadcast is
/// every position, gradient terms and share the robot sends at that step; at other steps it
/// sends none of them (its neighbours act on the newest they hold).
pub(crate) struct Rate {
    network: fov_core::network::Network,
    /// The number s of the next broadcast.
    next: u64,
    /// The last step decided, and whether it broadcasts.
    decided: Option<(u64, bool)>,
    /// Steps at which the robot broadcast.
    pub broadcasts: u64,
    /// Messages (positions, terms, shares) not sent: their step was no broadcast's.
    pub unsent: u64,
}

impl Rate {
    fn new(network: fov_core::network::Network) -> Self {
        Self {
            network,
            next: 0,
            decided: None,
            broadcasts: 0,
            unsent: 0,
        }
    }

    /// Whether the robot broadcasts at `step` (the same answer for every message of a step).
    fn due(&mut self, step: u64) -> bool {
        if let Some((k, due)) = self.decided
            && k == step
        {
            return due;
        }
        let due = self.network.send_step(self.next) <= step;
        if due {
            self.next = self.network.newest_sent_by(step) + 1;
            self.broadcasts += 1;
        }
        self.decided = Some((step, due));
        due
    }
}

impl Inbox {
    /// Sends one of the split's messages for this inbox's robot; with a network model, a
    /// position, gradient terms or share only at a broadcast step ([`Rate`]).
    pub fn send_split(&mut self, rest: &str, m: Message) -> Result<()> {
        if let Some(model) = &mut self.model {
            let step = match &m {
                Message::Position(b) => Some(b.step),
                Message::Terms(t) => Some(t.step),
                Message::Share(s) => Some(s.step),
                _ => None,
            };
            if let Some(k) = step
                && !model.rate.due(k)
            {
                model.rate.unsent += 1;
                return Ok(());
            }
        }
        self.shared.send_split(rest, m)
    }

    pub fn new(shared: Arc<Shared>, parties: usize) -> Self {
        let (tx, rx) = channel();
        let gate = Gate::new(shared.scenario, parties);
        Self {
            shared,
            tx,
            rx,
            gate,
            held: Vec::new(),
            events: Vec::new(),
            foreign: None,
            model: None,
        }
    }

    /// Subscribes to `fov/<run>/<rest>`, a key only party `allowed` may send on (`None`: any).
    pub fn listen(&self, rest: &str, allowed: Option<u32>) -> Result<()> {
        let tx = self.tx.clone();
        let key = self.shared.net.key(rest);
        self.shared
            .peer
            .declare_subscriber(&key)
            .callback(move |sample| {
                // A receiver gone means the party is stopping: nothing more to deliver.
                let _ = tx.send(Event::Sample {
                    allowed,
                    bytes: sample.payload().to_bytes().into_owned(),
                });
            })
            .background()
            .wait()
            .map_err(|e| anyhow!("subscribing to {key}: {e}"))
    }

    /// Follows the parties' liveliness tokens (with those already declared).
    pub fn watch_liveliness(&self) -> Result<()> {
        let tx = self.tx.clone();
        let prefix = self.shared.net.key("alive/");
        self.shared
            .peer
            .liveliness()
            .declare_subscriber(self.shared.net.key("alive/*"))
            .history(true)
            .callback(move |sample| {
                let party = sample
                    .key_expr()
                    .as_str()
                    .strip_prefix(&prefix)
                    .and_then(|p| p.parse::<u32>().ok());
                if let Some(party) = party {
                    let alive = sample.kind() == SampleKind::Put;
                    let _ = tx.send(Event::Alive { party, alive });
                }
            })
            .background()
            .wait()
            .map_err(|e| anyhow!("following the parties' liveliness: {e}"))
    }

    /// Passes an event through the gate: `Ok(None)` when it was ignored (and counted). A
    /// ready announcement of another run also sets [`Inbox::foreign`].
    fn admit(&mut self, ev: Event) -> Result<Option<Incoming>> {
        match ev {
            Event::Alive { party, alive } => Ok(Some(Incoming::Alive { party, alive })),
            Event::Sample { allowed, bytes } => {
                let net = &self.shared.net;
                match self.gate.admit(&bytes, allowed, |b| claimed(net, b)) {
                    Ok((_, Body::Split(m))) => Ok(Some(Incoming::Split(m))),
                    Ok((env, Body::Control(c))) => Ok(Some(Incoming::Control(env, c))),
                    Err(Refusal::Scenario(found)) if is_ready(&bytes) => {
                        let party = super::envelope::unseal(&bytes).map_or(0, |(e, _)| e.sender);
                        self.foreign.get_or_insert_with(|| {
                            format!(
                                "{} runs another scenario than this one (its hash {found:016x}, this one's {:016x}): give every process of a deployment the same scenario, mode and --robots-per-process",
                                party_name(net, party),
                                self.shared.scenario
                            )
                        });
                        Ok(None)
                    }
                    Err(_) => Ok(None),
                }
            }
        }
    }

    /// Everything that has come, admitted, without waiting: split messages into `held`,
    /// the rest into `events`.
    pub fn drain(&mut self) -> Result<()> {
        while let Ok(ev) = self.rx.try_recv() {
            self.file(ev)?;
        }
        if let Some(model) = &mut self.model {
            model.due(&mut self.held);
        }
        Ok(())
    }

    fn file(&mut self, ev: Event) -> Result<()> {
        match self.admit(ev)? {
            Some(Incoming::Split(
                m @ (Message::Position(_) | Message::Terms(_) | Message::Share(_)),
            )) if self.model.is_some() => {
                if let Some(model) = &mut self.model {
                    model.take(m);
                }
            }
            Some(Incoming::Split(m)) => self.held.push(m),
            Some(other) => self.events.push(other),
            None => {}
        }
        Ok(())
    }

    /// Waits until `until` for one more event, filing it; `false` when none came.
    pub fn wait_until(&mut self, until: Instant) -> Result<bool> {
        // With an injected delay, a held-back message coming due is an event too.
        let due = self.model.as_ref().and_then(Injected::next_due);
        let wake = due.map_or(until, |d| d.min(until));
        let left = wake.saturating_duration_since(Instant::now());
        match self.rx.recv_timeout(left) {
            Ok(ev) => {
                self.file(ev)?;
                Ok(true)
            }
            Err(RecvTimeoutError::Timeout) if due.is_some_and(|d| d <= Instant::now()) => {
                self.drain()?;
                Ok(true)
            }
            Err(RecvTimeoutError::Timeout) => Ok(false),
            Err(RecvTimeoutError::Disconnected) => bail!("the Zenoh peer closed"),
        }
    }

    /// Takes the first control message or liveliness event `want` accepts, if one has come.
    pub fn take_event(&mut self, want: impl Fn(&Incoming) -> bool) -> Option<Incoming> {
        let k = self.events.iter().position(want)?;
        Some(self.events.remove(k))
    }

    /// Adds this inbox's ignored counts to the process's.
    pub fn settle(&self) {
        if let Ok(mut i) = self.shared.ignored.lock() {
            i.add(&self.gate.ignored);
        }
    }
}

fn is_ready(bytes: &[u8]) -> bool {
    matches!(
        super::envelope::unseal(bytes),
        Ok((_, Body::Control(Control::Ready { .. })))
    )
}

/// A party in words: "the world", "robot 3" (one robot a process) or "robot process 3".
pub(crate) fn party_name(net: &Net, party: u32) -> String {
    if party == 0 {
        "the world".into()
    } else if net.robots_per_party <= 1 {
        format!("robot {party}")
    } else {
        format!("robot process {party}")
    }
}

/// The start: announces the party (`ready/<party>`, phase 1 until it has heard every other
/// party, 2 after) every 20 ms until `started()` or `done(heard)` says so (`heard[p]`: the
/// highest phase heard of party p); gives up after the net's timeout naming the parties
/// missing.
pub(crate) fn barrier(
    inbox: &mut Inbox,
    parties: usize,
    mut started: impl FnMut(&mut Inbox) -> Result<bool>,
    done: impl Fn(&[u8]) -> bool,
) -> Result<()> {
    let shared = Arc::clone(&inbox.shared);
    let me = shared.party as usize;
    let mut heard = vec![0u8; parties];
    heard[me] = 2;
    let timeout = shared.net.timeout;
    let deadline = Instant::now() + timeout;
    let mut foreign_since: Option<Instant> = None;
    loop {
        let phase = if heard.iter().all(|&h| h > 0) { 2 } else { 1 };
        shared.send(
            &format!("ready/{me}"),
            &Body::Control(Control::Ready { phase }),
        )?;
        let tick = Instant::now() + Duration::from_millis(20);
        while inbox.wait_until(tick)? {}
        while let Some(Incoming::Control(env, Control::Ready { phase })) =
            inbox.take_event(|e| matches!(e, Incoming::Control(_, Control::Ready { .. })))
        {
            if let Some(h) = heard.get_mut(env.sender as usize) {
                *h = (*h).max(phase);
            }
        }
        // Another run's announcement: go on announcing a moment, so that the other party
        // hears this one and says so too, then stop.
        if let Some(e) = &inbox.foreign {
            let since = *foreign_since.get_or_insert_with(Instant::now);
            if since.elapsed() > Duration::from_millis(1000) {
                bail!("{e}");
            }
            continue;
        }
        if done(&heard) || started(inbox)? {
            return Ok(());
        }
        if Instant::now() > deadline {
            let missing: Vec<String> = (0..parties)
                .filter(|&p| heard[p] < 2)
                .map(|p| party_name(&shared.net, p as u32))
                .collect();
            bail!(
                "{}: start-up timeout: {} not ready within {timeout:?} (not started, or not reachable at the endpoints given)",
                party_name(&shared.net, me as u32),
                missing.join(", "),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Rate;
    use fov_core::network::Network;
    use fov_core::swarm::NetworkConfig;

    fn rate(rate_hz: f64, dt_s: f64) -> (Rate, Network) {
        let cfg = NetworkConfig {
            rate_hz,
            ..NetworkConfig::ideal(dt_s)
        };
        let net = Network::new(cfg, dt_s).unwrap();
        (Rate::new(net.clone()), net)
    }

    #[test]
    fn a_robot_acting_on_every_step_broadcasts_at_the_network_models_send_steps() {
        // A whole period (10 steps) and a fractional one (1/(30 Hz · 0.01 s) = 3.33 steps).
        for hz in [10.0, 30.0, 100.0] {
            let (mut r, net) = rate(hz, 0.01);
            for k in 0..1000 {
                let due = r.due(k);
                assert_eq!(due, net.sent_at(k).is_some(), "{hz} Hz, step {k}");
                // Every message of a step gets the same answer.
                assert_eq!(r.due(k), due);
            }
            let expected = net.newest_sent_by(999) + 1;
            assert_eq!(r.broadcasts, expected, "{hz} Hz");
        }
    }

    #[test]
    fn a_robot_that_skips_steps_broadcasts_at_the_first_it_acts_on_once_a_period() {
        let (mut r, _) = rate(10.0, 0.01);
        // Acting on every third step: due at the first step at or after 0, 10, 20, ...
        let due: Vec<u64> = (0..40).step_by(3).filter(|&k| r.due(k)).collect();
        assert_eq!(due, [0, 12, 21, 30]);
        // A gap longer than a period: one broadcast for the messages missed, then on time.
        let (mut r, _) = rate(10.0, 0.01);
        let due: Vec<u64> = [0, 1, 35, 36, 40, 41]
            .into_iter()
            .filter(|&k| r.due(k))
            .collect();
        assert_eq!(due, [0, 35, 40]);
    }
}
