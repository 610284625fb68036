//! The split in one process: a world and one controller per robot that exchange their
//! messages through in-memory queues, in lockstep.

use super::{
    BetaShare, Command, DetectorPosition, DetectorSample, EdgeTest, GradientTerms, Measurement,
    PositionBroadcast, RobotController, RobotDetector, SensorDecision, SplitError, World, protocol,
};
use crate::config::SwarmConfig;
use crate::detector::{Alarm, AlarmKind};
use crate::error::ConfigError;
use crate::graph::DiGraph;
use crate::swarm::{Reaction, ReactionKind};
use nalgebra::Vector3;
use std::collections::VecDeque;

/// A message of the split, as it crosses a queue.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// World → robot i.
    Measurement(Measurement),
    /// Robot j → the robots that see it.
    Position(PositionBroadcast),
    /// Robot i → world.
    Command(Command),
    /// Tail → head.
    Terms(GradientTerms),
    /// Robot j → the robots that see it.
    Share(BetaShare),
    /// World → robot i, at a step's end (detector).
    DetectorSample(DetectorSample),
    /// Robot j → the robots that see it, at a step's end (detector).
    DetectorPosition(DetectorPosition),
    /// Tail → head, at a window's end (detector).
    EdgeTest(EdgeTest),
    /// Head → tail, at a window's end (detector).
    SensorDecision(SensorDecision),
}

/// A [`World`] and a [`RobotController`] per robot in one process, every message through a
/// queue (one inbox per robot and one for the world), each stage in the order of
/// [`crate::robot`]; the world waits for every command of a stage before the next (lockstep).
/// [`LocalSplit::state`] is the state of [`Swarm::state`](crate::swarm::Swarm::state).
#[derive(Debug, Clone)]
pub struct LocalSplit {
    world: World,
    robots: Vec<RobotController>,
    inbox: Vec<VecDeque<Message>>,
    world_inbox: VecDeque<Message>,
    /// The messages of the round under way, (receiver, message).
    outbox: Vec<(usize, Message)>,
}

impl LocalSplit {
    /// The world and the controllers of `config` over `graph` from the initial poses.
    ///
    /// # Errors
    /// What [`World::new`] and [`RobotController::new`] refuse.
    pub fn new(
        config: SwarmConfig,
        graph: DiGraph,
        initial_poses: &[Vector3<f64>],
    ) -> Result<Self, ConfigError> {
        let mut world = World::new(config.clone(), graph.clone(), initial_poses)?;
        let n = world.robots();
        let robots = (0..n)
            .map(|i| {
                let first = world.measurement(i);
                RobotController::new(config.clone(), graph.clone(), i, &first)
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            world,
            robots,
            inbox: vec![VecDeque::new(); n],
            world_inbox: VecDeque::new(),
            outbox: Vec::new(),
        })
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }
    /// The controllers, by robot.
    pub fn robots(&self) -> &[RobotController] {
        &self.robots
    }

    /// The flat state `[poses (3n) | gains (|E|, adaptive only) | p̄ (2n) | δ̂ (2n) (observer
    /// only)]` of [`crate::step`], assembled from the world's poses and each controller's own
    /// state (the gains of robot i's out-edges come in edge order, so robot by robot).
    pub fn state(&self) -> Vec<f64> {
        let mut x = self.world.poses().to_vec();
        for r in &self.robots {
            x.extend_from_slice(r.gains());
        }
        let obs: Vec<_> = self.robots.iter().filter_map(|r| r.observer()).collect();
        x.extend(obs.iter().flat_map(|(p, _)| [p.x, p.y]));
        x.extend(obs.iter().flat_map(|(_, d)| [d.x, d.y]));
        x
    }

    /// Queues `msg` from robot `from` for the robots that see it, to be delivered at the
    /// round's end.
    fn send_to_in_neighbours(&mut self, from: usize, msg: Message) {
        let g = self.world.dynamics().graph();
        for t in g.in_neighbors(from) {
            self.outbox.push((t, msg.clone()));
        }
    }

    /// Delivers the round's messages into the inboxes.
    fn deliver(&mut self) {
        for (to, msg) in self.outbox.drain(..) {
            self.inbox[to].push_back(msg);
        }
    }

    /// One step: every stage's rounds; a round's messages reach their inboxes at its end.
    ///
    /// # Errors
    /// The first error of a party (the world's, else the lowest robot's).
    pub fn step(&mut self) -> Result<(), SplitError> {
        let n = self.robots.len();
        let adaptive = self.robots.first().is_some_and(RobotController::adaptive);
        for _ in 0..self.world.stages() {
            // 1. World → robots: the measurements.
            for i in 0..n {
                let m = self.world.measurement(i);
                self.outbox.push((i, Message::Measurement(m)));
            }
            self.deliver();
            // 2. Each robot takes its measurement and broadcasts its position.
            for i in 0..n {
                while let Some(msg) = self.inbox[i].pop_front() {
                    let Message::Measurement(m) = msg else {
                        return Err(unexpected(i, "its measurement", &msg));
                    };
                    if let Some(b) = self.robots[i].measure(m)? {
                        self.send_to_in_neighbours(i, Message::Position(b));
                    }
                }
            }
            self.deliver();
            // 3. Each robot takes its heads' positions and commands (and sends its terms).
            for i in 0..n {
                while let Some(msg) = self.inbox[i].pop_front() {
                    let Message::Position(b) = msg else {
                        return Err(unexpected(i, "a position", &msg));
                    };
                    self.robots[i].receive_position(&b)?;
                }
                let c = self.robots[i].command()?;
                self.world_inbox.push_back(Message::Command(c));
                if adaptive {
                    for t in self.robots[i].gradient_terms()? {
                        self.outbox.push((t.to, Message::Terms(t)));
                    }
                }
            }
            self.deliver();
            if adaptive {
                // 4. Each robot takes its tails' terms and broadcasts its share.
                for i in 0..n {
                    while let Some(msg) = self.inbox[i].pop_front() {
                        let Message::Terms(t) = msg else {
                            return Err(unexpected(i, "gradient terms", &msg));
                        };
                        self.robots[i].receive_terms(&t)?;
                    }
                    let s = self.robots[i].beta_share()?;
                    self.send_to_in_neighbours(i, Message::Share(s));
                }
                self.deliver();
                // 5. Each robot takes its heads' shares.
                for i in 0..n {
                    while let Some(msg) = self.inbox[i].pop_front() {
                        let Message::Share(s) = msg else {
                            return Err(unexpected(i, "a share", &msg));
                        };
                        self.robots[i].receive_share(&s)?;
                    }
                }
            }
            for r in &mut self.robots {
                r.finish_stage()?;
            }
            // 6. The world takes every command and ends the stage.
            while let Some(msg) = self.world_inbox.pop_front() {
                let Message::Command(c) = msg else {
                    return Err(protocol("world", "a command", format!("{msg:?}")));
                };
                self.world.command(&c)?;
            }
            self.world.finish_stage()?;
        }
        if self.robots.iter().any(|r| r.detector().is_some()) {
            self.detector_step()?;
        }
        Ok(())
    }

    /// The detector's rounds at a step's end (docs/deploy.md, "The detector"): the world's
    /// samples, the robots' positions, and at a window's end their edge tests and sensor
    /// decisions.
    fn detector_step(&mut self) -> Result<(), SplitError> {
        let n = self.robots.len();
        for i in 0..n {
            if let Some(s) = self.world.detector_sample(i) {
                self.outbox.push((i, Message::DetectorSample(s)));
            }
        }
        self.deliver();
        for i in 0..n {
            while let Some(msg) = self.inbox[i].pop_front() {
                let Message::DetectorSample(s) = msg else {
                    return Err(unexpected(i, "its detector sample", &msg));
                };
                let b = detector(&mut self.robots[i])?.sample(&s)?;
                self.send_to_in_neighbours(i, Message::DetectorPosition(b));
            }
        }
        self.deliver();
        for i in 0..n {
            let det = detector(&mut self.robots[i])?;
            while let Some(msg) = self.inbox[i].pop_front() {
                let Message::DetectorPosition(b) = msg else {
                    return Err(unexpected(i, "a detector position", &msg));
                };
                det.receive_position(&b)?;
            }
            for t in det.edge_tests()? {
                self.outbox.push((t.to, Message::EdgeTest(t)));
            }
        }
        self.deliver();
        if !self
            .robots
            .iter()
            .any(|r| r.detector().is_some_and(RobotDetector::closing))
        {
            return Ok(());
        }
        for i in 0..n {
            let det = detector(&mut self.robots[i])?;
            while let Some(msg) = self.inbox[i].pop_front() {
                let Message::EdgeTest(t) = msg else {
                    return Err(unexpected(i, "an edge test", &msg));
                };
                det.receive_test(&t)?;
            }
            for d in det.sensor_decisions()? {
                self.outbox.push((d.to, Message::SensorDecision(d)));
            }
        }
        self.deliver();
        for i in 0..n {
            let det = detector(&mut self.robots[i])?;
            while let Some(msg) = self.inbox[i].pop_front() {
                let Message::SensorDecision(d) = msg else {
                    return Err(unexpected(i, "a sensor decision", &msg));
                };
                det.receive_decision(&d)?;
            }
            det.finish_window()?;
        }
        Ok(())
    }

    /// Every robot's alarms in the order the swarm's detector raises them: by window, then
    /// the sensor alarms by robot, the camera alarms by edge, the actuator alarms by robot.
    pub fn alarms(&self) -> Vec<Alarm> {
        let mut all: Vec<Alarm> = self
            .robots
            .iter()
            .flat_map(|r| r.alarms().iter().copied())
            .collect();
        let rank = |a: &Alarm| match a.kind {
            AlarmKind::Sensor => (0, a.robot),
            AlarmKind::Camera => (1, a.edge.unwrap_or(0)),
            AlarmKind::Actuator => (2, a.robot),
        };
        all.sort_by(|a, b| a.t_s.total_cmp(&b.t_s).then(rank(a).cmp(&rank(b))));
        all
    }
}

impl LocalSplit {
    /// Every reaction in the order the swarm's [`Reactions::records`](crate::swarm::Reactions::records)
    /// lists them: by start, then the distrust of a robot's broadcasts by robot, the broadcast
    /// form of an edge by edge. Each is taken from the robot it names (the robot whose
    /// broadcasts are distrusted, as its own sensor alarm decides; the tail of the edge).
    pub fn reactions(&self) -> Vec<Reaction> {
        let mut all: Vec<Reaction> = self
            .robots
            .iter()
            .filter_map(|r| r.reactions().map(|x| (r.id(), x)))
            .flat_map(|(id, x)| x.records().iter().filter(move |rec| rec.robot == id))
            .copied()
            .collect();
        let rank = |r: &Reaction| match r.kind {
            ReactionKind::Distrust => (0, r.robot),
            ReactionKind::Broadcast => (1, r.edge.unwrap_or(0)),
        };
        all.sort_by(|a, b| {
            a.t_start_s
                .total_cmp(&b.t_start_s)
                .then(rank(a).cmp(&rank(b)))
        });
        all
    }
}

/// Robot i's detector (every robot has one when any has).
fn detector(r: &mut RobotController) -> Result<&mut RobotDetector, SplitError> {
    let id = r.id();
    r.detector_mut().ok_or_else(|| {
        protocol(
            format!("robot {}", id + 1),
            "no detector messages",
            "a detector message",
        )
    })
}

/// A message robot i did not expect at this point of the stage.
fn unexpected(i: usize, expected: &str, msg: &Message) -> SplitError {
    protocol(format!("robot {}", i + 1), expected, format!("{msg:?}"))
}
