//! The split by robot over Zenoh (docs/deploy.md), behind the `deploy` feature: the world and
//! each robot's controller ([`fov_core::robot`]) as Zenoh peers on explicit loopback TCP
//! endpoints (multicast scouting off), exchanging the split's messages
//! ([`fov_core::robot::wire`]) in lockstep, so that the trajectory is `fov run`'s bit for bit.
//!
//! Keys, under `fov/<run>/`: `measure/<i>` (world → robot i), `position/<j>` and `share/<j>`
//! (robot j → the robots that see it), `command/<i>` (robot i → world), `terms/<i>/<h>` (tail i
//! → head h), and for the start `ready/<party>` (party 0 the world, party i + 1 robot i) and for
//! the end `done`. Robot numbers in keys are 0-based.
//!
//! Before the first step every party publishes `ready/<party>` every 20 ms, with phase 1 until it
//! has heard every other party and phase 2 after: hearing a party proves that its samples reach
//! this one. The world starts when every robot says 2 (so every party has heard every other);
//! a robot stops announcing itself when its first measurement arrives. Every sample is sent with
//! congestion control `Block`, so none is dropped; a party that waits longer than
//! [`Net::timeout`] for a message stops with an error naming it.

use crate::scenario::Built;
use anyhow::{Context, Result, anyhow, bail};
use fov_core::robot::{Message, RobotController, World, wire};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::time::{Duration, Instant};
use zenoh::qos::CongestionControl;
use zenoh::{Session as Peer, Wait};

mod auth;
pub use auth::Auth;

/// The network of one split run.
#[derive(Debug, Clone)]
pub struct Net {
    /// The run's name, the second part of every key (no `/`, `*`, `$`, `?`, `#`).
    pub run: String,
    /// The loopback TCP ports the parties listen on: the world's first, then robot i's at
    /// `1 + i`.
    pub ports: Vec<u16>,
    /// How long a party waits for one message (or, at the start, for every party) before it
    /// gives up.
    pub timeout: Duration,
    /// This party's own Zenoh endpoints (`tcp/HOST:PORT`, ...), replacing those derived from
    /// [`Net::ports`] when given; `ports` then only counts the parties (its values unused).
    pub endpoints: Option<Endpoints>,
    /// User/password authentication of every link of this party (docs/deploy.md, "Who may
    /// talk to a robot"); `None`: none, any process that reaches the endpoints may connect
    /// and publish.
    pub auth: Option<Auth>,
}

/// A party's Zenoh endpoints.
#[derive(Debug, Clone, Default)]
pub struct Endpoints {
    /// To listen on.
    pub listen: Vec<String>,
    /// To connect to.
    pub connect: Vec<String>,
}

impl Net {
    fn key(&self, rest: &str) -> String {
        format!("fov/{}/{rest}", self.run)
    }
}

/// Party `party`'s Zenoh peer: peer mode, multicast scouting off, listening on its port and
/// connecting to the ports of the parties before it (or on and to [`Net::endpoints`]), every
/// link authenticated with [`Net::auth`] when given.
fn open(net: &Net, party: usize) -> Result<Peer> {
    let endpoint = |p: u16| format!("\"tcp/127.0.0.1:{p}\"");
    let port = *net
        .ports
        .get(party)
        .with_context(|| format!("no port for party {party} ({} given)", net.ports.len()))?;
    let quote = |e: &String| format!("{e:?}");
    let (listen, connect): (Vec<String>, Vec<String>) = match &net.endpoints {
        Some(e) => (
            e.listen.iter().map(quote).collect(),
            e.connect.iter().map(quote).collect(),
        ),
        None => (
            vec![endpoint(port)],
            net.ports[..party].iter().map(|&p| endpoint(p)).collect(),
        ),
    };
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, key: &str, value: &str| {
        c.insert_json5(key, value)
            .map_err(|e| anyhow!("zenoh configuration {key} = {value}: {e}"))
    };
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(
        &mut c,
        "listen/endpoints",
        &format!("[{}]", listen.join(",")),
    )?;
    set(
        &mut c,
        "connect/endpoints",
        &format!("[{}]", connect.join(",")),
    )?;
    if let Some(auth) = &net.auth {
        auth.configure(&mut c)?;
        // Of two peers that gossip introduces, only the one of the greater Zenoh id opens the
        // link. With the default (both open), authenticated robots meeting through gossip
        // missed each other in about half of the starts (docs/deploy.md's two-machine commands
        // on loopback); with this, in none of 20.
        set(
            &mut c,
            "scouting/gossip/autoconnect_strategy",
            "\"greater-zid\"",
        )?;
    }
    zenoh::open(c)
        .wait()
        .map_err(|e| anyhow!("opening party {party}'s Zenoh peer: {e}"))
}

/// Publishes `bytes` on `key`, blocking rather than dropping under congestion.
fn put(peer: &Peer, key: &str, bytes: Vec<u8>) -> Result<()> {
    peer.put(key, bytes)
        .congestion_control(CongestionControl::Block)
        .wait()
        .map_err(|e| anyhow!("publishing on {key}: {e}"))
}

/// Subscribes to `key`, every sample's payload into `tx`.
fn subscribe(peer: &Peer, key: &str, tx: &Sender<Vec<u8>>) -> Result<()> {
    let tx = tx.clone();
    peer.declare_subscriber(key)
        .callback(move |sample| {
            // A receiver gone means the party is stopping: nothing more to deliver.
            let _ = tx.send(sample.payload().to_bytes().into_owned());
        })
        .background()
        .wait()
        .map_err(|e| anyhow!("subscribing to {key}: {e}"))
}

/// A party's incoming messages, decoded, with those that came before their turn held.
struct Inbox {
    rx: Receiver<Vec<u8>>,
    held: Vec<Message>,
    timeout: Duration,
}

impl Inbox {
    /// The first message that `want` accepts, held or coming; `what` names it in the error
    /// after the timeout.
    fn wait(&mut self, what: &str, want: impl Fn(&Message) -> bool) -> Result<Message> {
        if let Some(k) = self.held.iter().position(&want) {
            return Ok(self.held.remove(k));
        }
        let deadline = Instant::now() + self.timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(bytes) => {
                    let msg = wire::decode(&bytes)?;
                    if want(&msg) {
                        return Ok(msg);
                    }
                    self.held.push(msg);
                }
                Err(RecvTimeoutError::Timeout) => {
                    bail!("no {what} within {:?}", self.timeout)
                }
                Err(RecvTimeoutError::Disconnected) => bail!("the Zenoh peer closed before {what}"),
            }
        }
    }
}

/// The start (module docs): announces `party` until `started` says so, and returns once it
/// holds what `done` asks of the parties' phases (`heard[p]`: the highest phase heard of p).
fn barrier(
    peer: &Peer,
    net: &Net,
    party: usize,
    ready: &Receiver<Vec<u8>>,
    mut started: impl FnMut() -> Result<bool>,
    done: impl Fn(&[u8]) -> bool,
) -> Result<()> {
    let parties = net.ports.len();
    let mut heard = vec![0u8; parties];
    heard[party] = 2;
    let deadline = Instant::now() + net.timeout;
    loop {
        let all = heard.iter().all(|&h| h > 0);
        let phase = if all { 2 } else { 1 };
        put(peer, &net.key(&format!("ready/{party}")), vec![phase])?;
        let tick = Instant::now() + Duration::from_millis(20);
        while let Ok(bytes) = ready.recv_timeout(tick.saturating_duration_since(Instant::now())) {
            if let [p0, p1, p2, p3, ph] = bytes[..] {
                let p = u32::from_le_bytes([p0, p1, p2, p3]) as usize;
                if p < parties {
                    heard[p] = heard[p].max(ph);
                }
            }
        }
        if done(&heard) || started()? {
            return Ok(());
        }
        if Instant::now() > deadline {
            let name = |p: usize| {
                if p == 0 {
                    "the world".to_string()
                } else {
                    format!("robot {p}")
                }
            };
            let missing: Vec<String> = (0..parties).filter(|&p| heard[p] < 2).map(name).collect();
            bail!(
                "{}: start-up timeout: {} not ready within {:?}",
                name(party),
                missing.join(", "),
                net.timeout
            );
        }
    }
}

/// The ready announcements: `ready/*` as (party as u32 LE, phase).
fn subscribe_ready(peer: &Peer, net: &Net) -> Result<Receiver<Vec<u8>>> {
    let (tx, rx) = channel();
    let prefix = net.key("ready/");
    peer.declare_subscriber(net.key("ready/*"))
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            let party = key
                .strip_prefix(&prefix)
                .and_then(|p| p.parse::<u32>().ok());
            let phase = sample.payload().to_bytes().first().copied();
            if let (Some(p), Some(ph)) = (party, phase) {
                let mut b = p.to_le_bytes().to_vec();
                b.push(ph);
                let _ = tx.send(b);
            }
        })
        .background()
        .wait()
        .map_err(|e| anyhow!("subscribing to the ready announcements: {e}"))?;
    Ok(rx)
}

/// The world of `built` for `steps` steps over `net`: publishes each stage's measurements,
/// waits for every robot's command of the stage (lockstep), and returns the world at the end.
///
/// # Errors
/// A party missing beyond the timeout, a message that is not the split's, an error of the step.
pub fn run_world(built: &Built, net: &Net, steps: u64) -> Result<World> {
    run_world_with(built, net, steps, &mut |_| Ok(()))
}

/// [`run_world`], calling `after_step(&world)` after every step (the world's poses are then
/// those at the step's end); an error of `after_step` stops the world.
///
/// # Errors
/// As [`run_world`], and `after_step`'s.
pub fn run_world_with(
    built: &Built,
    net: &Net,
    steps: u64,
    after_step: &mut dyn FnMut(&World) -> Result<()>,
) -> Result<World> {
    let mut world = World::new(built.config.clone(), built.graph.clone(), &built.poses)?;
    let n = world.robots();
    if net.ports.len() != n + 1 {
        bail!("{} ports for a world and {n} robots", net.ports.len());
    }
    let peer = open(net, 0)?;
    let (tx, rx) = channel();
    subscribe(&peer, &net.key("command/*"), &tx)?;
    let ready = subscribe_ready(&peer, net)?;
    barrier(
        &peer,
        net,
        0,
        &ready,
        || Ok(false),
        |h| h.iter().all(|&p| p == 2),
    )?;
    let mut inbox = Inbox {
        rx,
        held: Vec::new(),
        timeout: net.timeout,
    };
    for _ in 0..steps {
        for _ in 0..world.stages() {
            for i in 0..n {
                let m = world.measurement(i);
                put(
                    &peer,
                    &net.key(&format!("measure/{i}")),
                    wire::encode(&Message::Measurement(m)),
                )?;
            }
            let (step, stage) = (world.steps(), world.stage());
            let mut commanded = vec![false; n];
            for _ in 0..n {
                let what = format!("command of step {step} stage {stage}");
                let msg = inbox
                    .wait(
                        &what,
                        |m| matches!(m, Message::Command(c) if (c.step, c.stage) == (step, stage)),
                    )
                    .with_context(|| {
                        let missing: Vec<String> = (0..n)
                            .filter(|&i| !commanded[i])
                            .map(|i| format!("robot {}", i + 1))
                            .collect();
                        format!("the world: waiting for {}", missing.join(", "))
                    })?;
                if let Message::Command(c) = msg {
                    world.command(&c)?;
                    commanded[c.robot] = true;
                }
            }
            world.finish_stage()?;
        }
        after_step(&world)?;
    }
    for _ in 0..5 {
        put(&peer, &net.key("done"), vec![1])?;
        std::thread::sleep(Duration::from_millis(10));
    }
    peer.close()
        .wait()
        .map_err(|e| anyhow!("closing the world's Zenoh peer: {e}"))?;
    Ok(world)
}

/// Robot `id`'s controller of `built` for `steps` steps over `net`; returns it at the end.
///
/// # Errors
/// As [`run_world`].
pub fn run_robot(built: &Built, net: &Net, id: usize, steps: u64) -> Result<RobotController> {
    let g = &built.graph;
    let n = g.robots();
    if id >= n || net.ports.len() != n + 1 {
        bail!("robot {} of {n} with {} ports", id + 1, net.ports.len());
    }
    let peer = open(net, id + 1)?;
    let (tx, rx) = channel();
    subscribe(&peer, &net.key(&format!("measure/{id}")), &tx)?;
    let heads: Vec<usize> = g.out_neighbors(id).collect();
    for &j in &heads {
        subscribe(&peer, &net.key(&format!("position/{j}")), &tx)?;
        subscribe(&peer, &net.key(&format!("share/{j}")), &tx)?;
    }
    subscribe(&peer, &net.key(&format!("terms/*/{id}")), &tx)?;
    let (done_tx, done_rx) = channel();
    subscribe(&peer, &net.key("done"), &done_tx)?;
    let ready = subscribe_ready(&peer, net)?;
    let mut inbox = Inbox {
        rx,
        held: Vec::new(),
        timeout: net.timeout,
    };
    // Announce until the first measurement comes (it is held for the first stage).
    barrier(
        &peer,
        net,
        id + 1,
        &ready,
        || {
            while let Ok(bytes) = inbox.rx.try_recv() {
                inbox.held.push(wire::decode(&bytes)?);
            }
            Ok(inbox
                .held
                .iter()
                .any(|m| matches!(m, Message::Measurement(_))))
        },
        |_| false,
    )?;
    let tails: Vec<usize> = g.in_neighbors(id).collect();
    let mut ctl: Option<RobotController> = None;
    let stages = fov_core::robot::stage_count(built.config.integrator);
    for step in 0..steps {
        for stage in 0..stages {
            let at = move |s: u64, t: usize| (s, t) == (step, stage);
            let msg = inbox.wait(
                "measurement",
                |m| matches!(m, Message::Measurement(x) if at(x.step, x.stage)),
            )?;
            let Message::Measurement(m) = msg else {
                unreachable!("matched above")
            };
            let c = match &mut ctl {
                Some(c) => c,
                None => ctl.insert(RobotController::new(
                    built.config.clone(),
                    g.clone(),
                    id,
                    &m,
                )?),
            };
            if let Some(b) = c.measure(m)? {
                put(
                    &peer,
                    &net.key(&format!("position/{id}")),
                    wire::encode(&Message::Position(b)),
                )?;
            }
            if c.reads_positions() {
                for &j in &heads {
                    let what = format!("robot {}'s position", j + 1);
                    let msg = inbox.wait(
                        &what,
                        |m| matches!(m, Message::Position(b) if b.from == j && at(b.step, b.stage)),
                    )?;
                    if let Message::Position(b) = msg {
                        c.receive_position(&b)?;
                    }
                }
            }
            let cmd = c.command()?;
            put(
                &peer,
                &net.key(&format!("command/{id}")),
                wire::encode(&Message::Command(cmd)),
            )?;
            if c.adaptive() {
                for t in c.gradient_terms()? {
                    let key = net.key(&format!("terms/{id}/{}", t.to));
                    put(&peer, &key, wire::encode(&Message::Terms(t)))?;
                }
                for &i in &tails {
                    let what = format!("robot {}'s gradient terms", i + 1);
                    let msg = inbox.wait(
                        &what,
                        |m| matches!(m, Message::Terms(t) if t.from == i && at(t.step, t.stage)),
                    )?;
                    if let Message::Terms(t) = msg {
                        c.receive_terms(&t)?;
                    }
                }
                let share = c.beta_share()?;
                put(
                    &peer,
                    &net.key(&format!("share/{id}")),
                    wire::encode(&Message::Share(share)),
                )?;
                for &j in &heads {
                    let what = format!("robot {}'s share", j + 1);
                    let msg = inbox.wait(
                        &what,
                        |m| matches!(m, Message::Share(s) if s.from == j && at(s.step, s.stage)),
                    )?;
                    if let Message::Share(s) = msg {
                        c.receive_share(&s)?;
                    }
                }
            }
            c.finish_stage()?;
        }
    }
    // The world says when every command is in; a robot that leaves earlier could take its
    // last samples with it.
    let _ = done_rx.recv_timeout(net.timeout);
    peer.close()
        .wait()
        .map_err(|e| anyhow!("closing robot {}'s Zenoh peer: {e}", id + 1))?;
    ctl.context("no step was taken")
}
