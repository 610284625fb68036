//! The split by robot over Zenoh (docs/deploy.md), behind the `deploy` feature: the world and
//! the robots' controllers ([`fov_core::robot`]) as Zenoh peers on explicit TCP endpoints
//! (multicast scouting off), exchanging the split's messages ([`fov_core::robot::wire`]) in
//! lockstep (the trajectory is `fov run`'s bit for bit) or in real time (the world steps on
//! the wall clock and every robot acts on the newest data it has).
//!
//! Parties: 0 the world, p ≥ 1 the p-th robot process, which hosts
//! [`Net::robots_per_party`] consecutive robots (one by default). Keys, under `fov/<run>/`:
//! `measure/<i>` (world → robot i), `position/<j>` and `share/<j>` (robot j → the robots that
//! see it), `command/<i>` (robot i → world), `terms/<i>/<h>` (tail i → head h), `alarm/<i>`
//! and `report/<i>` (robot i → world), `ready/<party>` for the start, `done` for the end, and
//! the liveliness tokens `alive/<party>`. Robot numbers in keys are 0-based. Every sample is
//! an [`envelope`] (the scenario's hash, the sender, its epoch and sequence number, the send
//! time) that every receiver's [`envelope::Gate`] checks.
//!
//! Before the first step every party publishes `ready/<party>` every 20 ms, with phase 1 until
//! it has heard every other party and phase 2 after: hearing a party proves that its samples
//! reach this one. The world starts when every party says 2 (so every party has heard every
//! other); a robot process stops announcing itself when a first measurement arrives. Every
//! sample is sent with congestion control `Block`, so none is dropped; a party that waits
//! longer than [`Net::timeout`] for a message it needs stops with an error naming it.

use anyhow::{Context, Result, anyhow};
use std::time::Duration;
use zenoh::qos::CongestionControl;
use zenoh::{Session as Peer, Wait};

pub mod ages;
pub mod envelope;
mod party;
mod robot;
mod silence;
pub mod summary;
mod world;

pub use robot::{hosted, run_robots};
pub use world::{Integrated, RobotReport, Tick, WorldRun, run_world_observed, run_world_with};

use crate::scenario::Built;
use fov_core::robot::{RobotController, World};

/// How the world and the robots keep time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The world waits for every robot's command of a stage before the next, and every robot
    /// for every message of a round before the next: the trajectory is `fov run`'s bit for bit.
    Lockstep,
    /// The world steps on the wall clock at `dt_s` (Euler only), integrating each robot's
    /// newest command (holding still a robot with none it can use); each robot acts on its
    /// newest measurement with the newest messages it holds from its neighbours. A neighbour
    /// whose liveliness token is lost, or (one that sends this robot messages) that has sent
    /// nothing for `silent_after`, is `silent`.
    Realtime {
        /// How long a neighbour's messages (or a robot's commands, for the world) may stop
        /// before it counts as silent.
        silent_after: Duration,
    },
}

/// A `silent` alarm a robot raised (or cleared) about a neighbour.
#[derive(Debug, Clone, PartialEq)]
pub struct Silence {
    /// The silent robot (0-based).
    pub robot: usize,
    /// The robot that raised it (0-based).
    pub by: usize,
    /// The stage time of the raising robot's newest measurement (s).
    pub t_s: f64,
    /// How long it had heard nothing (s); 0 when the liveliness token was lost.
    pub silent_for_s: f64,
    /// `liveliness` (its process's token was lost) or `messages` (its messages stopped).
    pub cause: &'static str,
    /// The robot is heard again: the alarm ends.
    pub back: bool,
}
mod auth;
pub use auth::Auth;

/// The network of one split run.
#[derive(Debug, Clone)]
pub struct Net {
    /// The run's name, the second part of every key (no `/`, `*`, `$`, `?`, `#`).
    pub run: String,
    /// The loopback TCP ports the parties listen on: the world's first, then robot process
    /// p's at `p`.
    pub ports: Vec<u16>,
    /// How long a party waits for one message (or, at the start, for every party) before it
    /// gives up.
    pub timeout: Duration,
    /// This party's own Zenoh endpoints (`tcp/HOST:PORT`, ...), replacing those derived from
    /// [`Net::ports`] when given; `ports` then only counts the parties (its values unused).
    pub endpoints: Option<Endpoints>,
    /// Robots a robot process hosts (K ≥ 1): process p hosts robots (p − 1)·K to p·K − 1
    /// (0-based).
    pub robots_per_party: usize,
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
    /// The parties of a run of `robots` robots: the world and ⌈robots / K⌉ robot processes.
    pub fn parties(&self, robots: usize) -> usize {
        1 + robots.div_ceil(self.robots_per_party.max(1))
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
        .express(true)
        .wait()
        .map_err(|e| anyhow!("publishing on {key}: {e}"))
}

/// The world of `built` for `steps` steps over `net` in lockstep; returns it at the end.
///
/// # Errors
/// As [`run_world_with`].
pub fn run_world(built: &Built, net: &Net, steps: u64) -> Result<World> {
    Ok(run_world_with(built, net, steps, Mode::Lockstep, &mut |_| Ok(true))?.world)
}

/// Robot `id`'s controller of `built` for `steps` steps over `net` in lockstep, `id` the only
/// robot of its process (`net.robots_per_party` = 1); returns it at the end.
///
/// # Errors
/// As [`run_robots`], and a world that ended before the robot's first step.
pub fn run_robot(built: &Built, net: &Net, id: usize, steps: u64) -> Result<RobotController> {
    let party = robot::party_of_checked(net, built.graph.robots(), id)?;
    run_robots(built, net, party, steps, Mode::Lockstep)?
        .pop()
        .ok_or_else(|| anyhow!("robot {}: the world ended before its first step", id + 1))
}
