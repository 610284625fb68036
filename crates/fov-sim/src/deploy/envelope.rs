//! What travels in a Zenoh sample of a deployment: an envelope (the scenario's hash, the
//! sending party, its incarnation, a sequence number and the send time) around a body (one of
//! the split's messages, [`fov_core::robot::wire`], or a control message of the deployment),
//! and the [`Gate`] a receiver passes every sample through.
//!
//! Bytes, little-endian: `0xF5`, the format version `1`, the scenario hash (`u64`), the sender
//! party (`u32`: 0 the world, p ≥ 1 the p-th robot process), the sender's epoch (`u64`: its
//! start in ns since the Unix epoch, so that a restarted process's numbers start afresh), the
//! sequence number (`u64`, from 1 and increasing with every sample the party sends), the send
//! time (`u64`, ns since the Unix epoch), then the body: a byte 0 and a split message, or a
//! byte 1 and a [`Control`] message.

use fov_core::detector::{Alarm, AlarmKind};
use fov_core::robot::{Message, wire};
use fov_core::swarm::{Reaction, ReactionKind};

/// The envelope's fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Envelope {
    /// FNV-1a hash of the run: the scenario's TOML, the mode and K ([`run_hash`]).
    pub scenario: u64,
    /// The sending party (0 the world, p ≥ 1 the p-th robot process).
    pub sender: u32,
    /// The sender's start (ns since the Unix epoch).
    pub epoch: u64,
    /// The sender's sequence number of this sample (from 1).
    pub seq: u64,
    /// When it was sent (ns since the Unix epoch, the sender's clock).
    pub sent_ns: u64,
}

/// A control message of the deployment (not part of the split's exchange).
#[derive(Debug, Clone, PartialEq)]
pub enum Control {
    /// "I am here": phase 1 until the party has heard every other, 2 after.
    Ready {
        /// 1 or 2.
        phase: u8,
    },
    /// Robot `by` raised (or, with `back`, cleared) an alarm of kind `silent` about robot
    /// `robot` (both 0-based) at the stage time `t_s`, having heard nothing of it for
    /// `silent_for_s`.
    Silent {
        /// The silent robot.
        robot: u32,
        /// The robot that raised it.
        by: u32,
        /// The stage time of the raising robot's newest measurement (s).
        t_s: f64,
        /// How long it had heard nothing (s); 0 when its liveliness token was lost.
        silent_for_s: f64,
        /// What said so: 0 its liveliness token was lost, 1 its messages stopped.
        cause: u8,
        /// The robot is heard again (the alarm ends).
        back: bool,
    },
    /// Robot `robot`'s account at the end: its gains (out-edges in edge order) and what its
    /// gate counted.
    Report {
        /// The robot (0-based).
        robot: u32,
        /// Steps it acted on.
        steps: u64,
        /// Its gains at the end (out-edges in edge order; empty without adaptive gains).
        gains: Vec<f64>,
        /// Samples it received and admitted.
        received: u64,
        /// Samples it ignored.
        ignored: Ignored,
        /// Alarms its detector raised.
        alarms: u64,
        /// Real time with `[network]`: its neighbours' messages seen, lost by the injected
        /// loss, its broadcasts at `rate_hz`, and its messages the rate kept back.
        injected: [u64; 4],
        /// Real time with a detector: its counts ([`fov_core::robot::RealtimeCounts`] in
        /// field order; zeros otherwise).
        detector: [u64; 7],
        /// With reactions: those its own view of the alarms started (its controller's).
        reactions: Vec<Reaction>,
    },
    /// Real time: an alarm robot `by`'s detector raised, as it is raised.
    Detected {
        /// The robot whose detector raised it (0-based).
        by: u32,
        /// The alarm.
        alarm: Alarm,
    },
    /// The world's end after `steps` steps: every command of them is in.
    Done {
        /// The steps the world took.
        steps: u64,
    },
}

/// A decoded body.
#[derive(Debug, Clone, PartialEq)]
pub enum Body {
    /// One of the split's messages.
    Split(Message),
    /// A control message.
    Control(Control),
}

/// Samples a receiver ignored, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Ignored {
    /// Of another scenario (its hash differs).
    pub scenario: u64,
    /// From a party that may not send on the key, or whose message claims another sender.
    pub sender: u64,
    /// With a sequence number not above the last admitted of that sender's incarnation, or of
    /// an earlier incarnation.
    pub sequence: u64,
    /// Not an envelope, or a body that does not decode.
    pub malformed: u64,
}

impl Ignored {
    /// The sum of two counts.
    pub fn add(&mut self, o: &Self) {
        self.scenario += o.scenario;
        self.sender += o.sender;
        self.sequence += o.sequence;
        self.malformed += o.malformed;
    }
    /// Every ignored sample.
    pub fn total(&self) -> u64 {
        self.scenario + self.sender + self.sequence + self.malformed
    }
}

/// The hash every sample of a run carries: FNV-1a of the scenario as TOML (its values, not the
/// formatting of the file it came from), the mode and the robots a process hosts, so that
/// parties that would not understand each other refuse each other.
pub fn run_hash(built: &crate::scenario::Built, mode: super::Mode, robots_per_party: usize) -> u64 {
    let mode = match mode {
        super::Mode::Lockstep => "lockstep".to_string(),
        super::Mode::Realtime { silent_after } => format!("realtime {:?}", silent_after),
    };
    let text = format!(
        "{}\n# deploy: {mode}, {robots_per_party} robots a process\n",
        built.scenario.to_toml()
    );
    crate::campaign::fnv1a(text.as_bytes())
}

const MAGIC: u8 = 0xF5;
const VERSION: u8 = 1;
const HEADER: usize = 2 + 8 + 4 + 8 + 8 + 8;

/// The sample's bytes: `env` and `body` (module docs).
pub fn seal(env: &Envelope, body: &Body) -> Vec<u8> {
    let mut b = Vec::with_capacity(HEADER + 64);
    b.extend_from_slice(&[MAGIC, VERSION]);
    b.extend_from_slice(&env.scenario.to_le_bytes());
    b.extend_from_slice(&env.sender.to_le_bytes());
    b.extend_from_slice(&env.epoch.to_le_bytes());
    b.extend_from_slice(&env.seq.to_le_bytes());
    b.extend_from_slice(&env.sent_ns.to_le_bytes());
    match body {
        Body::Split(m) => {
            b.push(0);
            b.extend_from_slice(&wire::encode(m));
        }
        Body::Control(c) => {
            b.push(1);
            encode_control(c, &mut b);
        }
    }
    b
}

/// Why bytes are not a sample of a deployment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Malformed(pub String);

/// The envelope of `bytes`, and their body.
///
/// # Errors
/// [`Malformed`] for bytes without the magic byte and version, cut short, or whose body does
/// not decode.
pub fn unseal(bytes: &[u8]) -> Result<(Envelope, Body), Malformed> {
    if bytes.len() < HEADER + 1 || bytes[0] != MAGIC || bytes[1] != VERSION {
        return Err(Malformed(format!(
            "{} bytes without the envelope of format {VERSION}",
            bytes.len()
        )));
    }
    let u64_at = |at: usize| {
        let mut a = [0u8; 8];
        a.copy_from_slice(&bytes[at..at + 8]);
        u64::from_le_bytes(a)
    };
    let mut s4 = [0u8; 4];
    s4.copy_from_slice(&bytes[10..14]);
    let env = Envelope {
        scenario: u64_at(2),
        sender: u32::from_le_bytes(s4),
        epoch: u64_at(14),
        seq: u64_at(22),
        sent_ns: u64_at(30),
    };
    let rest = &bytes[HEADER + 1..];
    let body = match bytes[HEADER] {
        0 => Body::Split(wire::decode(rest).map_err(|e| Malformed(e.to_string()))?),
        1 => Body::Control(decode_control(rest)?),
        k => return Err(Malformed(format!("a body kind 0 or 1, found {k}"))),
    };
    Ok((env, body))
}

fn encode_control(c: &Control, b: &mut Vec<u8>) {
    match c {
        Control::Ready { phase } => b.extend_from_slice(&[1, *phase]),
        Control::Silent {
            robot,
            by,
            t_s,
            silent_for_s,
            cause,
            back,
        } => {
            b.push(2);
            b.extend_from_slice(&robot.to_le_bytes());
            b.extend_from_slice(&by.to_le_bytes());
            b.extend_from_slice(&t_s.to_bits().to_le_bytes());
            b.extend_from_slice(&silent_for_s.to_bits().to_le_bytes());
            b.extend_from_slice(&[*cause, u8::from(*back)]);
        }
        Control::Report {
            robot,
            steps,
            gains,
            received,
            ignored,
            alarms,
            injected,
            detector,
            reactions,
        } => {
            b.push(3);
            b.extend_from_slice(&robot.to_le_bytes());
            b.extend_from_slice(&steps.to_le_bytes());
            b.extend_from_slice(&(gains.len() as u32).to_le_bytes());
            for g in gains {
                b.extend_from_slice(&g.to_bits().to_le_bytes());
            }
            for v in [
                *received,
                ignored.scenario,
                ignored.sender,
                ignored.sequence,
                ignored.malformed,
                *alarms,
                injected[0],
                injected[1],
                injected[2],
                injected[3],
            ]
            .iter()
            .chain(detector)
            {
                b.extend_from_slice(&v.to_le_bytes());
            }
            b.extend_from_slice(&(reactions.len() as u32).to_le_bytes());
            for r in reactions {
                b.extend_from_slice(&(r.robot as u32).to_le_bytes());
                b.extend_from_slice(&r.edge.map_or(u32::MAX, |e| e as u32).to_le_bytes());
                b.push(match r.kind {
                    ReactionKind::Broadcast => 0,
                    ReactionKind::Distrust => 1,
                });
                b.extend_from_slice(&r.t_start_s.to_bits().to_le_bytes());
                b.push(u8::from(r.t_end_s.is_some()));
                b.extend_from_slice(&r.t_end_s.unwrap_or(0.0).to_bits().to_le_bytes());
            }
        }
        Control::Detected { by, alarm: a } => {
            b.push(5);
            b.extend_from_slice(&by.to_le_bytes());
            b.extend_from_slice(&(a.robot as u32).to_le_bytes());
            b.push(match a.kind {
                AlarmKind::Sensor => 0,
                AlarmKind::Actuator => 1,
                AlarmKind::Camera => 2,
            });
            b.extend_from_slice(&a.edge.map_or(u32::MAX, |e| e as u32).to_le_bytes());
            b.extend_from_slice(&[u8::from(a.isolated), u8::from(a.motion_fired)]);
            for v in [
                a.t_s,
                a.statistic,
                a.threshold,
                a.residual_m.x,
                a.residual_m.y,
            ] {
                b.extend_from_slice(&v.to_bits().to_le_bytes());
            }
            b.extend_from_slice(&(a.edges_fired as u32).to_le_bytes());
            b.extend_from_slice(&a.incident_fired.to_le_bytes());
        }
        Control::Done { steps } => {
            b.push(4);
            b.extend_from_slice(&steps.to_le_bytes());
        }
    }
}

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn take(&mut self, n: usize, what: &str) -> Result<&[u8], Malformed> {
        let s = self.b.get(self.at..self.at + n).ok_or_else(|| {
            Malformed(format!(
                "a control message cut short: expected {what} at byte {}",
                self.at
            ))
        })?;
        self.at += n;
        Ok(s)
    }
    fn u8(&mut self, what: &str) -> Result<u8, Malformed> {
        Ok(self.take(1, what)?[0])
    }
    fn u32(&mut self, what: &str) -> Result<u32, Malformed> {
        let mut a = [0u8; 4];
        a.copy_from_slice(self.take(4, what)?);
        Ok(u32::from_le_bytes(a))
    }
    fn u64(&mut self, what: &str) -> Result<u64, Malformed> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8, what)?);
        Ok(u64::from_le_bytes(a))
    }
    fn f64(&mut self, what: &str) -> Result<f64, Malformed> {
        Ok(f64::from_bits(self.u64(what)?))
    }
}

fn decode_control(b: &[u8]) -> Result<Control, Malformed> {
    let mut c = Cursor { b, at: 0 };
    let msg = match c.u8("a control tag")? {
        1 => Control::Ready {
            phase: c.u8("a phase")?,
        },
        2 => Control::Silent {
            robot: c.u32("a robot")?,
            by: c.u32("a robot")?,
            t_s: c.f64("a time")?,
            silent_for_s: c.f64("a duration")?,
            cause: c.u8("a cause")?,
            back: c.u8("a flag")? == 1,
        },
        3 => {
            let robot = c.u32("a robot")?;
            let steps = c.u64("a step count")?;
            let len = c.u32("a gain count")? as usize;
            if len > b.len() / 8 {
                return Err(Malformed(format!(
                    "a report of {len} gains in {} bytes",
                    b.len()
                )));
            }
            let gains = (0..len)
                .map(|_| c.f64("a gain"))
                .collect::<Result<_, _>>()?;
            let received = c.u64("a count")?;
            let ignored = Ignored {
                scenario: c.u64("a count")?,
                sender: c.u64("a count")?,
                sequence: c.u64("a count")?,
                malformed: c.u64("a count")?,
            };
            Control::Report {
                robot,
                steps,
                gains,
                received,
                ignored,
                alarms: c.u64("a count")?,
                injected: [
                    c.u64("a count")?,
                    c.u64("a count")?,
                    c.u64("a count")?,
                    c.u64("a count")?,
                ],
                detector: {
                    let mut d = [0u64; 7];
                    for v in &mut d {
                        *v = c.u64("a count")?;
                    }
                    d
                },
                reactions: {
                    let len = c.u32("a reaction count")? as usize;
                    if len > b.len() / 22 {
                        return Err(Malformed(format!(
                            "a report of {len} reactions in {} bytes",
                            b.len()
                        )));
                    }
                    let mut v = Vec::with_capacity(len);
                    for _ in 0..len {
                        let robot = c.u32("a robot")? as usize;
                        let edge = Some(c.u32("an edge")?).filter(|&e| e != u32::MAX);
                        let kind = match c.u8("a reaction kind")? {
                            0 => ReactionKind::Broadcast,
                            1 => ReactionKind::Distrust,
                            k => {
                                return Err(Malformed(format!(
                                    "a reaction kind 0 or 1, found {k}"
                                )));
                            }
                        };
                        let t_start_s = c.f64("a time")?;
                        let ended = c.u8("a flag")? == 1;
                        let t_end = c.f64("a time")?;
                        v.push(Reaction {
                            robot,
                            edge: edge.map(|e| e as usize),
                            kind,
                            t_start_s,
                            t_end_s: ended.then_some(t_end),
                        });
                    }
                    v
                },
            }
        }
        5 => {
            let by = c.u32("a robot")?;
            let robot = c.u32("a robot")? as usize;
            let kind = match c.u8("an alarm kind")? {
                0 => AlarmKind::Sensor,
                1 => AlarmKind::Actuator,
                2 => AlarmKind::Camera,
                k => return Err(Malformed(format!("an alarm kind 0 to 2, found {k}"))),
            };
            let edge = Some(c.u32("an edge")?).filter(|&e| e != u32::MAX);
            let isolated = c.u8("a flag")? == 1;
            let motion_fired = c.u8("a flag")? == 1;
            let t_s = c.f64("a time")?;
            let statistic = c.f64("a statistic")?;
            let threshold = c.f64("a threshold")?;
            let residual_m = nalgebra::Vector2::new(c.f64("a residual")?, c.f64("a residual")?);
            Control::Detected {
                by,
                alarm: Alarm {
                    t_s,
                    robot,
                    kind,
                    edge: edge.map(|e| e as usize),
                    isolated,
                    statistic,
                    threshold,
                    residual_m,
                    edges_fired: c.u32("a count")? as usize,
                    incident_fired: c.u64("a mask")?,
                    motion_fired,
                },
            }
        }
        4 => Control::Done {
            steps: c.u64("a step count")?,
        },
        t => return Err(Malformed(format!("a control tag 1 to 5, found {t}"))),
    };
    if c.at != b.len() {
        return Err(Malformed(format!(
            "a control message of {} bytes, {} left over",
            b.len(),
            b.len() - c.at
        )));
    }
    Ok(msg)
}

/// Why the gate refused a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// Another scenario's hash (the one found).
    Scenario(u64),
    /// A sender that may not send it.
    Sender,
    /// A sequence number going backwards, or an earlier incarnation.
    Sequence,
    /// Not a sample of a deployment.
    Malformed,
}

/// A receiver's check of every sample: the run's scenario hash, a sender allowed on the key
/// (and the one the message names), and increasing (epoch, sequence number) per sender and
/// speaker (the robot a message speaks for: a process hosting several robots numbers their
/// samples from one counter, and each robot's samples arrive in the order it sent them).
#[derive(Debug, Clone)]
pub struct Gate {
    scenario: u64,
    parties: usize,
    /// Per (party, speaker): the newest (epoch, seq) admitted.
    last: std::collections::HashMap<(u32, u32), (u64, u64)>,
    /// What it ignored.
    pub ignored: Ignored,
    /// What it admitted.
    pub received: u64,
}

impl Gate {
    /// The gate of a run of scenario hash `scenario` with `parties` parties.
    pub fn new(scenario: u64, parties: usize) -> Self {
        Self {
            scenario,
            parties,
            last: std::collections::HashMap::new(),
            ignored: Ignored::default(),
            received: 0,
        }
    }

    /// Admits `bytes` sent on a key only party `allowed` may send on (`None`: any party of the
    /// run), whose message names `claims(body).0` as its sender's party (`None`: it names
    /// none) and speaks for `claims(body).1`, or counts why not.
    ///
    /// # Errors
    /// The [`Refusal`], also counted in [`Gate::ignored`].
    pub fn admit(
        &mut self,
        bytes: &[u8],
        allowed: Option<u32>,
        claims: impl Fn(&Body) -> (Option<u32>, u32),
    ) -> Result<(Envelope, Body), Refusal> {
        let (env, body) = match unseal(bytes) {
            Ok(x) => x,
            Err(_) => {
                self.ignored.malformed += 1;
                return Err(Refusal::Malformed);
            }
        };
        if env.scenario != self.scenario {
            self.ignored.scenario += 1;
            return Err(Refusal::Scenario(env.scenario));
        }
        let (claimed, speaker) = claims(&body);
        if env.sender as usize >= self.parties
            || allowed.is_some_and(|a| a != env.sender)
            || claimed.is_some_and(|c| c != env.sender)
        {
            self.ignored.sender += 1;
            return Err(Refusal::Sender);
        }
        let last = self.last.entry((env.sender, speaker)).or_insert((0, 0));
        let newer = env.epoch > last.0 || (env.epoch == last.0 && env.seq > last.1);
        if !newer {
            self.ignored.sequence += 1;
            return Err(Refusal::Sequence);
        }
        *last = (env.epoch, env.seq);
        self.received += 1;
        Ok((env, body))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fov_core::robot::BetaShare;

    fn env(seq: u64) -> Envelope {
        Envelope {
            scenario: 77,
            sender: 2,
            epoch: 1000,
            seq,
            sent_ns: 5,
        }
    }

    fn bodies() -> Vec<Body> {
        vec![
            Body::Split(Message::Share(BetaShare {
                from: 1,
                step: 3,
                stage: 0,
                share: -0.25,
            })),
            Body::Control(Control::Ready { phase: 2 }),
            Body::Control(Control::Silent {
                robot: 3,
                by: 1,
                t_s: 0.1 + 0.2,
                silent_for_s: 0.5,
                cause: 1,
                back: true,
            }),
            Body::Control(Control::Report {
                robot: 4,
                steps: 250,
                gains: vec![1.0, f64::MIN_POSITIVE],
                received: 9,
                ignored: Ignored {
                    scenario: 1,
                    sender: 2,
                    sequence: 3,
                    malformed: 4,
                },
                alarms: 2,
                injected: [7, 1, 30, 270],
                detector: [1, 2, 3, 4, 5, 6, 7],
                reactions: vec![
                    Reaction {
                        robot: 2,
                        edge: None,
                        kind: ReactionKind::Distrust,
                        t_start_s: 1.0,
                        t_end_s: None,
                    },
                    Reaction {
                        robot: 0,
                        edge: Some(4),
                        kind: ReactionKind::Broadcast,
                        t_start_s: 2.0,
                        t_end_s: Some(3.5),
                    },
                ],
            }),
            Body::Control(Control::Detected {
                by: 2,
                alarm: Alarm {
                    t_s: 1.0 + 0.01,
                    robot: 2,
                    kind: AlarmKind::Camera,
                    edge: Some(1),
                    isolated: true,
                    statistic: 31.5,
                    threshold: 30.0 + 1e-9,
                    residual_m: nalgebra::Vector2::new(0.25, -f64::MIN_POSITIVE),
                    edges_fired: 1,
                    incident_fired: 1 << 40,
                    motion_fired: false,
                },
            }),
            Body::Control(Control::Done { steps: 12 }),
        ]
    }

    #[test]
    fn every_body_round_trips_and_cut_bytes_are_refused() {
        for body in bodies() {
            let bytes = seal(&env(1), &body);
            assert_eq!(unseal(&bytes).unwrap(), (env(1), body.clone()));
            for cut in 0..bytes.len() {
                assert!(unseal(&bytes[..cut]).is_err(), "{body:?} cut at {cut}");
            }
            let mut longer = bytes.clone();
            longer.push(0);
            assert!(unseal(&longer).is_err());
        }
    }

    #[test]
    fn the_gate_counts_another_scenario_a_wrong_sender_and_a_replay() {
        let body = &bodies()[0];
        let mut gate = Gate::new(77, 4);
        let claims = |_: &Body| (Some(2), 1);
        assert!(gate.admit(&seal(&env(1), body), Some(2), claims).is_ok());
        // Replayed, and older.
        assert_eq!(
            gate.admit(&seal(&env(1), body), Some(2), claims),
            Err(Refusal::Sequence)
        );
        assert!(gate.admit(&seal(&env(5), body), Some(2), claims).is_ok());
        assert_eq!(
            gate.admit(&seal(&env(4), body), Some(2), claims),
            Err(Refusal::Sequence)
        );
        // A restarted sender (a later epoch) starts its numbers afresh.
        let restarted = Envelope {
            epoch: 2000,
            ..env(1)
        };
        assert!(gate.admit(&seal(&restarted, body), Some(2), claims).is_ok());
        // Another scenario.
        let other = Envelope {
            scenario: 78,
            ..env(9)
        };
        assert_eq!(
            gate.admit(&seal(&other, body), Some(2), claims),
            Err(Refusal::Scenario(78))
        );
        // A party that may not send on the key, one that claims to be another, no party.
        assert_eq!(
            gate.admit(&seal(&env(10), body), Some(0), claims),
            Err(Refusal::Sender)
        );
        assert_eq!(
            gate.admit(&seal(&env(11), body), Some(2), |_| (Some(3), 1)),
            Err(Refusal::Sender)
        );
        let stranger = Envelope {
            sender: 9,
            ..env(12)
        };
        assert_eq!(
            gate.admit(&seal(&stranger, body), None, |_| (None, 1)),
            Err(Refusal::Sender)
        );
        assert_eq!(
            gate.admit(b"not a sample", None, |_| (None, 1)),
            Err(Refusal::Malformed)
        );
        assert_eq!(
            gate.ignored,
            Ignored {
                scenario: 1,
                sender: 3,
                sequence: 2,
                malformed: 1
            }
        );
        assert_eq!(gate.received, 3);
    }
}
