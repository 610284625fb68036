//! A robot process as a party: the controllers of the robots it hosts (one by default), each
//! on its own thread with its own subscriptions, in lockstep or acting on the newest data.

use super::envelope::{Body, Control};
use super::party::{Inbox, Incoming, Shared, barrier, party_of};
use super::silence::{alarms_open, token_gone};
use super::{Mode, Net};
use crate::scenario::Built;
use anyhow::{Context, Result, bail};
use fov_core::robot::{
    BetaShare, DetectorSample, GradientTerms, Measurement, Message, PositionBroadcast,
    RobotController, RobotDetector,
};
use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

/// The robots robot process `party` (1-based) hosts: `K = net.robots_per_party` consecutive
/// robots from `(party − 1)·K` (0-based).
pub fn hosted(net: &Net, robots: usize, party: u32) -> std::ops::Range<usize> {
    let k = net.robots_per_party.max(1);
    let first = (party as usize - 1) * k;
    first.min(robots)..(first + k).min(robots)
}

/// Robot process `party`'s controllers of `built` for `steps` steps over `net`, in `mode`;
/// returns them at the end (robots that took no step are left out).
///
/// # Errors
/// A party missing at the start beyond the timeout, a party of another scenario, a message
/// missing beyond the timeout (lockstep), an error of the step.
pub fn run_robots(
    built: &Built,
    net: &Net,
    party: u32,
    steps: u64,
    mode: Mode,
) -> Result<Vec<RobotController>> {
    let n = built.graph.robots();
    let parties = net.parties(n);
    if party == 0 || party as usize >= parties || net.ports.len() != parties {
        bail!(
            "robot process {party} of {} with {} ports",
            parties - 1,
            net.ports.len()
        );
    }
    let shared = Shared::open(
        net,
        party,
        super::envelope::run_hash(built, mode, net.robots_per_party),
    )?;
    let ids = hosted(net, n, party);
    let mut inboxes = Vec::new();
    for id in ids.clone() {
        let mut inbox = Inbox::new(shared.clone(), parties);
        if let (Mode::Realtime { .. }, Some(cfg)) = (mode, &built.config.network) {
            inbox.model = Some(super::party::Injected::new(cfg, built.config.dt_s, id)?);
        }
        subscribe_robot(&inbox, built, id)?;
        inboxes.push(inbox);
    }
    let mut ready = Inbox::new(shared.clone(), parties);
    ready.listen("ready/*", None)?;
    // Announce until the first measurement comes (it is held for the first stage).
    barrier(
        &mut ready,
        parties,
        |_| {
            for b in &mut inboxes {
                b.drain()?;
            }
            Ok(inboxes
                .iter()
                .any(|b| b.held.iter().any(|m| matches!(m, Message::Measurement(_)))))
        },
        |_| false,
    )?;
    drop(ready);
    let results: Vec<Result<Option<RobotController>>> = std::thread::scope(|s| {
        let handles: Vec<_> = ids
            .clone()
            .zip(inboxes)
            .map(|(id, inbox)| s.spawn(move || robot_loop(built, inbox, id, steps, mode)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| bail!("a robot's thread panicked"))
            })
            .collect()
    });
    let mut out = Vec::new();
    for (id, r) in ids.zip(results) {
        if let Some(c) = r.with_context(|| format!("robot {}", id + 1))? {
            out.push(c);
        }
    }
    shared.close(&format!("robot process {party}"))?;
    Ok(out)
}

fn subscribe_robot(inbox: &Inbox, built: &Built, id: usize) -> Result<()> {
    let g = &built.graph;
    let net = &inbox.shared.net;
    inbox.listen(&format!("measure/{id}"), Some(0))?;
    let heads: BTreeSet<usize> = g.out_neighbors(id).collect();
    for &j in &heads {
        let p = Some(party_of(net, j));
        inbox.listen(&format!("position/{j}"), p)?;
        inbox.listen(&format!("share/{j}"), p)?;
    }
    inbox.listen(&format!("terms/*/{id}"), None)?;
    if built.config.detector.is_some() {
        inbox.listen(&format!("sample/{id}"), Some(0))?;
        for &j in &heads {
            let p = Some(party_of(net, j));
            inbox.listen(&format!("detpos/{j}"), p)?;
            inbox.listen(&format!("decision/{j}/{id}"), p)?;
        }
        inbox.listen(&format!("test/*/{id}"), None)?;
    }
    inbox.listen("done", Some(0))?;
    inbox.watch_liveliness()
}

/// The robot's neighbours (in and out) and what it knows of their being alive.
struct Neighbours {
    /// Each neighbour, with when it was last heard from and whether an alarm stands.
    list: Vec<(usize, Instant, bool)>,
    /// Parties whose liveliness token was lost, with the step under way when it was (lockstep
    /// counts a loss from the next step on: a neighbour that leaves during the last step has
    /// done its part).
    lost: BTreeMap<u32, u64>,
    silent_after: Option<Duration>,
    /// The neighbours that send this robot messages (so whose silence shows).
    talkers: BTreeSet<usize>,
}

struct Robot<'a> {
    built: &'a Built,
    inbox: Inbox,
    id: usize,
    heads: Vec<usize>,
    tails: Vec<usize>,
    nb: Neighbours,
    /// The stage time of the newest measurement.
    t_s: f64,
    /// The world's `done`: the steps it took.
    done: Option<u64>,
    /// Lockstep: the step under way (its round's messages are still owed when the world has
    /// taken it).
    step: u64,
    realtime: bool,
    /// The robot has taken its last step (real time: its loop has ended at `done`): neighbours
    /// leave from then on, and their liveliness tokens go with them.
    ended: bool,
}

impl Robot<'_> {
    /// Whether to stop waiting: the world is done, and (lockstep) did not take the step under
    /// way, whose messages would otherwise still come.
    fn over(&self) -> bool {
        self.done.is_some_and(|s| self.realtime || self.step >= s)
    }
}

/// Robot `id`'s loop; `None` when the world ended before its first step.
fn robot_loop(
    built: &Built,
    inbox: Inbox,
    id: usize,
    steps: u64,
    mode: Mode,
) -> Result<Option<RobotController>> {
    let g = &built.graph;
    let heads: Vec<usize> = g.out_neighbors(id).collect();
    let tails: Vec<usize> = g.in_neighbors(id).collect();
    let all: BTreeSet<usize> = heads.iter().chain(&tails).copied().collect();
    let now = Instant::now();
    let adaptive = built.config.adaptive.is_some();
    let relative = matches!(built.config.sensing, fov_core::swarm::Sensing::Relative);
    let mut talkers = BTreeSet::new();
    if !relative {
        talkers.extend(heads.iter().copied());
    }
    if adaptive {
        talkers.extend(heads.iter().chain(&tails).copied());
    }
    let mut r = Robot {
        built,
        inbox,
        id,
        heads,
        tails,
        nb: Neighbours {
            list: all.into_iter().map(|j| (j, now, false)).collect(),
            lost: BTreeMap::new(),
            silent_after: match mode {
                Mode::Realtime { silent_after } => Some(silent_after),
                Mode::Lockstep => None,
            },
            talkers,
        },
        t_s: 0.0,
        done: None,
        step: 0,
        realtime: matches!(mode, Mode::Realtime { .. }),
        ended: false,
    };
    let ctl = match mode {
        Mode::Lockstep => r.lockstep(steps)?,
        Mode::Realtime { .. } => r.realtime()?,
    };
    // Lockstep: ended when every step was taken (a world that stopped early, at a lost robot,
    // sends `done` before that, and its neighbours' silences are real).
    r.ended = r.realtime || ctl.as_ref().is_some_and(|c| c.steps() == steps);
    // The world says when every command is in; a robot that leaves earlier could take its
    // last samples with it. Then the report.
    let deadline = Instant::now() + r.inbox.shared.net.timeout;
    while r.done.is_none() && Instant::now() < deadline {
        r.inbox.wait_until(deadline)?;
        r.events()?;
    }
    let report = Control::Report {
        robot: id as u32,
        steps: ctl.as_ref().map_or(0, RobotController::steps),
        gains: ctl.as_ref().map_or_else(Vec::new, |c| c.gains().to_vec()),
        received: r.inbox.gate.received,
        ignored: r.inbox.gate.ignored,
        alarms: ctl.as_ref().map_or(0, |c| c.alarms().len() as u64),
        injected: r
            .inbox
            .model
            .as_ref()
            .map_or([0; 4], super::party::Injected::counts),
        detector: ctl
            .as_ref()
            .and_then(RobotController::detector)
            .and_then(RobotDetector::realtime_counts)
            .map_or([0; 7], |c| {
                [
                    c.windows_decided,
                    c.windows_partial,
                    c.windows_skipped,
                    c.samples_matched,
                    c.samples_unmatched,
                    c.messages_missing,
                    c.messages_late,
                ]
            }),
        reactions: if r.realtime {
            ctl.as_ref()
                .and_then(RobotController::reactions)
                .map_or_else(Vec::new, |x| x.records().to_vec())
        } else {
            Vec::new()
        },
    };
    r.inbox
        .shared
        .send(&format!("report/{id}"), &Body::Control(report))?;
    r.inbox.settle();
    Ok(ctl)
}

impl Robot<'_> {
    fn send(&mut self, rest: String, m: Message) -> Result<()> {
        self.inbox.send_split(&rest, m)
    }

    /// Files liveliness events and `done`; raises and clears `silent` alarms until the run's
    /// end (this robot's last step in lockstep, the world's `done` in real time): a neighbour
    /// that leaves then has done its part, and its token's withdrawal is no silence.
    fn events(&mut self) -> Result<()> {
        let net = self.inbox.shared.net.clone();
        for ev in std::mem::take(&mut self.inbox.events) {
            match ev {
                Incoming::Control(_, Control::Done { steps }) => self.done = Some(steps),
                Incoming::Alive {
                    party: 0,
                    alive: false,
                } if self.done.is_none() => {
                    bail!("the world's process was lost before the end of the run")
                }
                Incoming::Alive { party, alive } => {
                    if alive {
                        self.nb.lost.remove(&party);
                    } else {
                        self.nb.lost.entry(party).or_insert(self.step);
                    }
                    let now = Instant::now();
                    for (j, heard, _) in &mut self.nb.list {
                        if alive && party_of(&net, *j) == party {
                            *heard = now;
                        }
                    }
                }
                _ => {}
            }
        }
        if !alarms_open(self.ended, self.realtime, self.done.is_some()) {
            return Ok(());
        }
        let now = Instant::now();
        let mut alarms = Vec::new();
        for (j, heard, standing) in &mut self.nb.list {
            let lost_at = self.nb.lost.get(&party_of(&net, *j)).copied();
            let gone = token_gone(lost_at, self.step, self.realtime);
            let quiet = now.duration_since(*heard);
            let mute =
                self.nb.talkers.contains(j) && self.nb.silent_after.is_some_and(|s| quiet > s);
            let silent = gone || mute;
            if silent != *standing {
                *standing = silent;
                alarms.push(Control::Silent {
                    robot: *j as u32,
                    by: self.id as u32,
                    t_s: self.t_s,
                    silent_for_s: if gone { 0.0 } else { quiet.as_secs_f64() },
                    cause: u8::from(!gone),
                    back: !silent,
                });
            }
        }
        for a in alarms {
            self.inbox
                .shared
                .send(&format!("alarm/{}", self.id), &Body::Control(a))?;
        }
        Ok(())
    }

    /// Notes when each neighbour was last heard from, for the messages held.
    fn heard_from(&mut self) {
        let now = Instant::now();
        for m in &self.inbox.held {
            let from = match m {
                Message::Position(b) => b.from,
                Message::Terms(t) => t.from,
                Message::Share(s) => s.from,
                _ => continue,
            };
            if let Some(e) = self.nb.list.iter_mut().find(|e| e.0 == from) {
                e.1 = now;
            }
        }
    }

    /// The first held or coming message `want` accepts, or `None` once the world is done;
    /// `what` names it in the error after the timeout.
    fn wait(&mut self, what: &str, want: impl Fn(&Message) -> bool) -> Result<Option<Message>> {
        let timeout = self.inbox.shared.net.timeout;
        let deadline = Instant::now() + timeout;
        loop {
            self.heard_from();
            if let Some(k) = self.inbox.held.iter().position(&want) {
                return Ok(Some(self.inbox.held.remove(k)));
            }
            self.events()?;
            if self.over() {
                return Ok(None);
            }
            let tick = (Instant::now() + Duration::from_millis(50)).min(deadline);
            if !self.inbox.wait_until(tick)? && Instant::now() >= deadline {
                bail!("no {what} within {timeout:?}")
            }
        }
    }

    /// One message from each robot of `from`, in that order: the first of the kind `pick`
    /// takes (it gives the sender and the value) from each, handed to `take` as it comes;
    /// `false` once the world is done. `kind` names the message in the error after the timeout.
    fn one_from_each<T>(
        &mut self,
        from: &[usize],
        kind: &str,
        pick: impl Fn(&Message) -> Option<(usize, T)>,
        mut take: impl FnMut(T) -> Result<()>,
    ) -> Result<bool> {
        for &j in from {
            let what = format!("robot {}'s {kind}", j + 1);
            let Some(m) = self.wait(&what, |m| pick(m).is_some_and(|(s, _)| s == j))? else {
                return Ok(false);
            };
            take(pick(&m).expect("accepted by the wait").1)?;
        }
        Ok(true)
    }

    fn lockstep(&mut self, steps: u64) -> Result<Option<RobotController>> {
        let g = &self.built.graph;
        let id = self.id;
        let mut ctl: Option<RobotController> = None;
        let stages = fov_core::robot::stage_count(self.built.config.integrator);
        for step in 0..steps {
            self.step = step;
            for stage in 0..stages {
                let at = move |s: u64, t: usize| (s, t) == (step, stage);
                let Some(Message::Measurement(m)) = self.wait(
                    "measurement",
                    |m| matches!(m, Message::Measurement(x) if at(x.step, x.stage)),
                )?
                else {
                    return Ok(ctl);
                };
                self.t_s = m.t_s;
                let c = match &mut ctl {
                    Some(c) => c,
                    None => ctl.insert(RobotController::new(
                        self.built.config.clone(),
                        g.clone(),
                        id,
                        &m,
                    )?),
                };
                if let Some(b) = c.measure(m)? {
                    self.send(format!("position/{id}"), Message::Position(b))?;
                }
                let (heads, tails) = (self.heads.clone(), self.tails.clone());
                if c.reads_positions()
                    && !self.one_from_each(
                        &heads,
                        "position",
                        |m| match m {
                            Message::Position(b) if at(b.step, b.stage) => Some((b.from, *b)),
                            _ => None,
                        },
                        |b| Ok(c.receive_position(&b)?),
                    )?
                {
                    return Ok(ctl);
                }
                let cmd = c.command()?;
                self.send(format!("command/{id}"), Message::Command(cmd))?;
                if c.adaptive() {
                    for t in c.gradient_terms()? {
                        self.send(format!("terms/{id}/{}", t.to), Message::Terms(t))?;
                    }
                    let terms = |m: &Message| match m {
                        Message::Terms(t) if at(t.step, t.stage) => Some((t.from, t.clone())),
                        _ => None,
                    };
                    if !self.one_from_each(&tails, "gradient terms", terms, |t| {
                        Ok(c.receive_terms(&t)?)
                    })? {
                        return Ok(ctl);
                    }
                    let share = c.beta_share()?;
                    self.send(format!("share/{id}"), Message::Share(share))?;
                    let shares = |m: &Message| match m {
                        Message::Share(s) if at(s.step, s.stage) => Some((s.from, *s)),
                        _ => None,
                    };
                    if !self.one_from_each(&heads, "share", shares, |s| Ok(c.receive_share(&s)?))? {
                        return Ok(ctl);
                    }
                }
                c.finish_stage()?;
                self.events()?;
            }
            if ctl.as_ref().is_some_and(|c| c.detector().is_some()) {
                let c = ctl.as_mut().expect("checked above");
                if !self.detector_round(c)? {
                    return Ok(ctl);
                }
            }
        }
        Ok(ctl)
    }

    /// The detector's rounds at the end of a step (docs/deploy.md, "The detector"): the
    /// world's sample, the heads' detector positions, and at a window's end the tails' edge
    /// tests and the heads' sensor decisions. `false` once the world is done.
    fn detector_round(&mut self, c: &mut RobotController) -> Result<bool> {
        let id = self.id;
        let Some(Message::DetectorSample(s)) = self.wait("detector sample", |m| {
            matches!(m, Message::DetectorSample(_))
        })?
        else {
            return Ok(false);
        };
        let det = c.detector_mut().context("no detector")?;
        let b = det.sample(&s)?;
        self.send(format!("detpos/{id}"), Message::DetectorPosition(b))?;
        let (heads, tails) = (self.heads.clone(), self.tails.clone());
        let positions = |m: &Message| match m {
            Message::DetectorPosition(b) => Some((b.from, *b)),
            _ => None,
        };
        if !self.one_from_each(&heads, "detector position", positions, |b| {
            Ok(c.detector_mut()
                .context("no detector")?
                .receive_position(&b)?)
        })? {
            return Ok(false);
        }
        let det = c.detector_mut().context("no detector")?;
        for t in det.edge_tests()? {
            self.send(format!("test/{id}/{}", t.to), Message::EdgeTest(t))?;
        }
        if !c
            .detector()
            .is_some_and(fov_core::robot::RobotDetector::closing)
        {
            return Ok(true);
        }
        let tests = |m: &Message| match m {
            Message::EdgeTest(t) => Some((t.from, *t)),
            _ => None,
        };
        if !self.one_from_each(&tails, "edge test", tests, |t| {
            Ok(c.detector_mut().context("no detector")?.receive_test(&t)?)
        })? {
            return Ok(false);
        }
        let det = c.detector_mut().context("no detector")?;
        for d in det.sensor_decisions()? {
            self.send(
                format!("decision/{id}/{}", d.to),
                Message::SensorDecision(d),
            )?;
        }
        let decisions = |m: &Message| match m {
            Message::SensorDecision(d) => Some((d.from, *d)),
            _ => None,
        };
        if !self.one_from_each(&heads, "sensor decision", decisions, |d| {
            Ok(c.detector_mut()
                .context("no detector")?
                .receive_decision(&d)?)
        })? {
            return Ok(false);
        }
        c.detector_mut().context("no detector")?.finish_window()?;
        Ok(true)
    }

    /// Real time: acts on each newest measurement with the newest positions, terms and shares
    /// it holds from each neighbour (waiting only for a neighbour's first).
    fn realtime(&mut self) -> Result<Option<RobotController>> {
        let id = self.id;
        let mut ctl: Option<RobotController> = None;
        let mut positions: Vec<Option<PositionBroadcast>> = vec![None; self.heads.len()];
        let mut shares: Vec<Option<BetaShare>> = vec![None; self.heads.len()];
        let mut terms: Vec<Option<GradientTerms>> = vec![None; self.tails.len()];
        let mut next_step = 0u64;
        // The detector's first step and the alarms sent so far.
        let mut first_step = 0u64;
        let mut alarms_sent = 0usize;
        loop {
            // The newest measurement of a step not yet acted on.
            let Some(m) = self.newest_measurement(next_step)? else {
                return Ok(ctl);
            };
            next_step = m.step + 1;
            self.t_s = m.t_s;
            let c = match &mut ctl {
                Some(c) => c,
                None => {
                    let mut c = RobotController::join(
                        self.built.config.clone(),
                        self.built.graph.clone(),
                        id,
                        &m,
                    )?;
                    first_step = m.step;
                    if let (Some(d), Some(silent_after)) = (c.detector_mut(), self.nb.silent_after)
                    {
                        let wait = super::summary::detector_wait_steps(
                            silent_after,
                            self.built.config.dt_s,
                        );
                        d.start_realtime(wait, first_step);
                    }
                    ctl.insert(c)
                }
            };
            if let Some(b) = c.measure(m)? {
                self.send(format!("position/{id}"), Message::Position(b))?;
            }
            if c.reads_positions() {
                for (slot, j) in self.heads.clone().into_iter().enumerate() {
                    let Some(b) =
                        self.newest(&mut positions, slot, j, "position", |m| match m {
                            Message::Position(b) => Some((b.from, b.step, *b)),
                            _ => None,
                        })?
                    else {
                        return Ok(ctl);
                    };
                    c.receive_position(&b)?;
                }
            }
            let cmd = c.command()?;
            self.send(format!("command/{id}"), Message::Command(cmd))?;
            if c.adaptive() {
                for t in c.gradient_terms()? {
                    self.send(format!("terms/{id}/{}", t.to), Message::Terms(t))?;
                }
                for (slot, i) in self.tails.clone().into_iter().enumerate() {
                    let Some(t) =
                        self.newest(&mut terms, slot, i, "gradient terms", |m| match m {
                            Message::Terms(t) => Some((t.from, t.step, t.clone())),
                            _ => None,
                        })?
                    else {
                        return Ok(ctl);
                    };
                    c.receive_terms(&t)?;
                }
                let share = c.beta_share()?;
                self.send(format!("share/{id}"), Message::Share(share))?;
                for (slot, j) in self.heads.clone().into_iter().enumerate() {
                    let Some(s) = self.newest(&mut shares, slot, j, "share", |m| match m {
                        Message::Share(s) => Some((s.from, s.step, *s)),
                        _ => None,
                    })?
                    else {
                        return Ok(ctl);
                    };
                    c.receive_share(&s)?;
                }
            }
            c.finish_stage()?;
            self.events()?;
            // The command is out: the detector takes what has come, never waiting.
            if let Some(det) = c.detector_mut() {
                self.detector_realtime(det, first_step, &mut alarms_sent)?;
            }
        }
    }

    /// Real time: hands the detector the samples and neighbours' messages held (the world's
    /// samples of the ticks since the last call folded into one: the ticks this robot
    /// processed), sends what it has to send and the alarms it raised
    /// (docs/deploy.md, "The detector in real time").
    fn detector_realtime(
        &mut self,
        det: &mut RobotDetector,
        first_step: u64,
        alarms_sent: &mut usize,
    ) -> Result<()> {
        let id = self.id;
        self.inbox.drain()?;
        let mut own: Option<DetectorSample> = None;
        let mut others = Vec::new();
        self.inbox.held.retain(|m| match m {
            Message::DetectorSample(s) => {
                if s.step >= first_step {
                    own = Some(match own.take() {
                        Some(o) if o.step < s.step => fold(o, s),
                        Some(o) => fold(s.clone(), &o),
                        None => s.clone(),
                    });
                }
                false
            }
            Message::DetectorPosition(_) | Message::EdgeTest(_) | Message::SensorDecision(_) => {
                others.push(m.clone());
                false
            }
            _ => true,
        });
        if let Some(s) = own
            && let Some(b) = det.realtime_sample(&s)?
        {
            self.send(format!("detpos/{id}"), Message::DetectorPosition(b))?;
        }
        for m in others {
            match m {
                Message::DetectorPosition(b) => det.realtime_position(&b)?,
                Message::EdgeTest(t) => det.realtime_test(&t)?,
                Message::SensorDecision(d) => det.realtime_decision(&d)?,
                _ => {}
            }
        }
        let out = det.realtime_advance()?;
        for t in out.tests {
            self.send(format!("test/{id}/{}", t.to), Message::EdgeTest(t))?;
        }
        for d in out.decisions {
            self.send(
                format!("decision/{id}/{}", d.to),
                Message::SensorDecision(d),
            )?;
        }
        for a in &det.alarms()[(*alarms_sent).min(det.alarms().len())..] {
            self.inbox.shared.send(
                &format!("alarm/{id}"),
                &Body::Control(Control::Detected {
                    by: id as u32,
                    alarm: *a,
                }),
            )?;
        }
        *alarms_sent = det.alarms().len();
        Ok(())
    }

    /// The newest held measurement of step `from` or later (older ones dropped), waiting for
    /// one; `None` once the world is done.
    fn newest_measurement(&mut self, from: u64) -> Result<Option<Measurement>> {
        let timeout = self.inbox.shared.net.timeout;
        let deadline = Instant::now() + timeout;
        loop {
            self.inbox.drain()?;
            self.heard_from();
            let mut best: Option<Measurement> = None;
            self.inbox.held.retain(|m| match m {
                Message::Measurement(x) => {
                    if x.step >= from && best.as_ref().is_none_or(|b| x.step > b.step) {
                        best = Some(x.clone());
                    }
                    false
                }
                _ => true,
            });
            if best.is_some() {
                return Ok(best);
            }
            self.events()?;
            if self.over() {
                return Ok(None);
            }
            let tick = (Instant::now() + Duration::from_millis(50)).min(deadline);
            if !self.inbox.wait_until(tick)? && Instant::now() >= deadline {
                bail!("no measurement within {timeout:?}")
            }
        }
    }

    /// Neighbour `j`'s newest message of a kind (`pick` gives its sender, step and value),
    /// kept in `cache[slot]`: the held ones are folded in, and only a neighbour never heard
    /// from is waited for; `None` once the world is done.
    fn newest<T: Clone>(
        &mut self,
        cache: &mut [Option<T>],
        slot: usize,
        j: usize,
        what: &str,
        pick: impl Fn(&Message) -> Option<(usize, u64, T)>,
    ) -> Result<Option<T>> {
        let timeout = self.inbox.shared.net.timeout;
        let deadline = Instant::now() + timeout;
        loop {
            self.inbox.drain()?;
            self.heard_from();
            let mut newest: Option<(u64, T)> = None;
            self.inbox.held.retain(|m| match pick(m) {
                Some((from, step, v)) if from == j => {
                    if newest.as_ref().is_none_or(|(s, _)| step >= *s) {
                        newest = Some((step, v));
                    }
                    false
                }
                _ => true,
            });
            if let Some((_, v)) = newest {
                cache[slot] = Some(v);
            }
            if let Some(v) = &cache[slot] {
                return Ok(Some(v.clone()));
            }
            self.events()?;
            if self.over() {
                return Ok(None);
            }
            let tick = (Instant::now() + Duration::from_millis(50)).min(deadline);
            if !self.inbox.wait_until(tick)? && Instant::now() >= deadline {
                bail!("no {what} of robot {} within {timeout:?}", j + 1)
            }
        }
    }
}

/// The sample `later` with the displacement of `earlier` added: the two steps as one, from
/// the start of `earlier`'s to the end of `later`'s.
fn fold(earlier: DetectorSample, later: &DetectorSample) -> DetectorSample {
    DetectorSample {
        displacement_m: earlier.displacement_m + later.displacement_m,
        ..later.clone()
    }
}

/// The party of robot `id`, which must be the only robot of its process.
pub(super) fn party_of_checked(net: &Net, robots: usize, id: usize) -> Result<u32> {
    if id >= robots || net.robots_per_party != 1 {
        bail!(
            "robot {} of {robots} alone in its process, with {} robots a process",
            id + 1,
            net.robots_per_party
        );
    }
    Ok(party_of(net, id))
}
