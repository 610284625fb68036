//! One robot's controller in the split: its law, adaptive gains and observer.

use super::world::stage_time;
use super::{
    BetaShare, Command, GradientTerms, Measurement, PositionBroadcast, RobotDetector, SplitError,
    check_splittable, protocol,
};
use crate::adaptive::{
    AdaptiveError, AdaptiveStats, RobotSums, SumSink, beta_share, cancel_terms, cancellation_w,
    tail_pass,
};
use crate::config::{StepError, SwarmConfig};
use crate::error::ConfigError;
use crate::graph::DiGraph;
use crate::step::robot::{RobotRates, advance_part, stage_count};
use crate::step::{Dynamics, Mask, Workspace};
use crate::swarm::Reactions;
use nalgebra::{Vector2, Vector3};
use std::ops::Range;

/// Where in a stage the controller is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Waiting for the stage's measurement.
    Measure,
    /// Measured; waiting for the heads' positions (absolute sensing), then the command.
    Command,
    /// Commanded; with adaptive gains, the gradient terms go out next.
    Terms,
    /// Terms sent; waiting for the tails' terms, then the share.
    Share,
    /// Share sent; waiting for the heads' shares, then the stage's end.
    Finish,
}

impl Phase {
    /// The phase in words, for errors.
    fn name(self) -> &'static str {
        match self {
            Self::Measure => "measurement",
            Self::Command => "command (its heads' positions)",
            Self::Terms => "gradient terms",
            Self::Share => "share (its tails' gradient terms)",
            Self::Finish => "stage's end (its heads' shares)",
        }
    }
}

/// Robot i's controller: the paper's law over its out-edges, its adaptive gains $k_e$ of
/// those edges and its observer $(\bar p_i, \hat\delta_i)$, from its [`Measurement`]s and its
/// neighbours' broadcasts alone, with the functions of [`crate::step`] the swarm's step runs.
///
/// Per stage: [`RobotController::measure`] (returns the [`PositionBroadcast`] for the robots
/// that see it, with absolute sensing); [`RobotController::receive_position`] for each
/// out-neighbour; [`RobotController::command`]; with adaptive gains
/// [`RobotController::gradient_terms`], [`RobotController::receive_terms`] from each
/// in-neighbour, [`RobotController::beta_share`], [`RobotController::receive_share`] from each
/// out-neighbour; then [`RobotController::finish_stage`].
///
/// The per-edge and per-robot buffers are indexed by the graph's edge and robot numbers (the
/// workspace of [`Dynamics`]); only robot i's out-edges' entries, its own and its
/// out-neighbours' positions are ever written or read.
#[derive(Debug, Clone)]
pub struct RobotController {
    id: usize,
    dynamics: Dynamics,
    ws: Workspace,
    out: Range<usize>,
    /// The FOV mask (every edge's entry; only the out-edges' are used).
    mask: Vec<bool>,
    /// The gains at the stage's input, indexed by edge (the out-edges' entries).
    gains: Vec<f64>,
    /// Own state `[k_e of the out-edges | p̄_i (2) | δ̂_i (2)]` at the step's start, at the
    /// stage's input, and the stages' rates.
    x: Vec<f64>,
    y: Vec<f64>,
    k: [Vec<f64>; 4],
    step: u64,
    stage: usize,
    phase: Phase,
    meas: Option<Measurement>,
    /// Out-neighbours whose position arrived this stage.
    heard: Vec<bool>,
    rates: Option<RobotRates>,
    /// The tail pass's record: own terms, own degree, terms per out-edge.
    record: Record,
    /// Per in-edge (the order of `graph.in_edges(i)`): the tail's terms this stage.
    in_terms: Vec<Option<GradientTerms>>,
    /// Own share and the out-neighbours' shares (per out-edge).
    own_share: f64,
    head_share: Vec<Option<f64>>,
    /// Real time ([`RobotController::join`]): the controller acts on the newest data it has, so
    /// its measurements may skip steps and its neighbours' messages may be of earlier steps.
    realtime: bool,
    /// Robot i's part of the detector, if the configuration has one.
    detector: Option<RobotDetector>,
    /// Robot i's view of the reactions to the alarms, if the configuration has them, and the
    /// steps whose end they have taken.
    reactions: Option<Reactions>,
    reacted: u64,
}

/// What robot i's tail pass hands over ([`SumSink`]): its own terms of $\nabla_{s_i} F$ in
/// order, its active out-degree, and per out-edge the terms for the head.
#[derive(Debug, Clone, Default)]
struct Record {
    own: Vec<Vector3<f64>>,
    degree: usize,
    heads: Vec<Vec<Vector2<f64>>>,
}

impl SumSink for Record {
    fn begin(&mut self, _i: usize) -> RobotSums {
        RobotSums::default()
    }
    fn own(&mut self, _acc: &mut RobotSums, term: Vector3<f64>) {
        self.own.push(term);
    }
    fn end(&mut self, _i: usize, acc: RobotSums) {
        self.degree = acc.degree;
    }
    fn head_sub(&mut self, slot: usize, _head: usize, t: Vector2<f64>) {
        // x − t is x + (−t) in IEEE arithmetic: the head adds every term.
        self.heads[slot].push(-t);
    }
    fn head_close(&mut self, slot: usize, _head: usize, g_h: Vector2<f64>) {
        self.heads[slot].push(g_h);
    }
}

impl RobotController {
    /// Robot `id`'s controller of `config` over `graph`, from its first [`Measurement`]
    /// (step 0, stage 0): gains at `k_initial`, $\bar p_i(0) = \hat p_i(0)$,
    /// $\hat\delta_i(0) = 0$ (as [`Dynamics::initial_state`]).
    ///
    /// # Errors
    /// What [`Dynamics::new`] refuses, what the split does not carry ([`crate::robot`]), a
    /// robot that is not in the graph, a first measurement of another robot or step.
    pub fn new(
        config: SwarmConfig,
        graph: DiGraph,
        id: usize,
        first: &Measurement,
    ) -> Result<Self, ConfigError> {
        check_splittable(&config)?;
        let n = graph.robots();
        if id >= n {
            return Err(ConfigError::new(
                "id",
                format!("a robot number between 1 and {n}"),
                id + 1,
            ));
        }
        if (first.robot, first.step, first.stage) != (id, 0, 0) {
            return Err(ConfigError::new(
                "measurement",
                format!("robot {}'s measurement of step 0 stage 0", id + 1),
                format!(
                    "robot {}'s of step {} stage {}",
                    first.robot + 1,
                    first.step,
                    first.stage
                ),
            ));
        }
        let dynamics = Dynamics::new(config, graph)?;
        let cfg = dynamics.config();
        let g = dynamics.graph();
        let out = g.out_edges(id);
        let m = g.edge_count();
        let mut x = Vec::new();
        if let Some(a) = &cfg.adaptive {
            x.extend(out.clone().map(|_| a.k_initial));
        }
        if cfg.observer.is_some() {
            x.extend([first.position_m.x, first.position_m.y, 0.0, 0.0]);
        }
        let len = x.len();
        let deg = out.len();
        let in_deg = g.in_edges(id).len();
        let ws = dynamics.workspace();
        let detector = match cfg.detector {
            Some(dc) => {
                let p_hat = dynamics.detector_position(first.position_m);
                let keep = cfg.reaction.is_some();
                Some(RobotDetector::new(
                    dc,
                    g.clone(),
                    cfg.dt_s,
                    id,
                    p_hat,
                    keep,
                )?)
            }
            None => None,
        };
        let reactions = match (cfg.reaction, &detector) {
            (Some(rc), Some(det)) => {
                rc.validate().map_err(|e| e.within("reaction"))?;
                let window_s = det.detector().window_steps() as f64 * cfg.dt_s;
                Some(Reactions::new(rc, cfg.sensing, n, m, window_s))
            }
            _ => None,
        };
        Ok(Self {
            id,
            detector,
            reactions,
            reacted: 0,
            ws,
            mask: vec![false; m],
            gains: vec![0.0; m],
            y: x.clone(),
            x,
            k: std::array::from_fn(|_| vec![0.0; len]),
            step: 0,
            stage: 0,
            phase: Phase::Measure,
            meas: None,
            heard: vec![false; deg],
            rates: None,
            record: Record {
                heads: vec![Vec::new(); deg],
                ..Record::default()
            },
            in_terms: vec![None; in_deg],
            own_share: 0.0,
            head_share: vec![None; deg],
            realtime: false,
            out,
            dynamics,
        })
    }

    /// Robot `id`'s controller joining a run in real time at the step of `first` (its first
    /// measurement, of any step, stage 0): its state starts as [`RobotController::new`]'s,
    /// from `first`. In real time the controller acts on the newest data it has: a
    /// measurement may be of any later step than the last (the controller's own state then
    /// advances by one step of `dt_s` for each measurement it acts on, not for the steps it
    /// missed), and its neighbours' positions, terms and shares may be of earlier steps (the
    /// newest each has sent). Only Euler is accepted (a stage of RK4 needs the world's state
    /// in mid-step).
    ///
    /// # Errors
    /// As [`RobotController::new`]; an integrator other than Euler.
    pub fn join(
        config: SwarmConfig,
        graph: DiGraph,
        id: usize,
        first: &Measurement,
    ) -> Result<Self, ConfigError> {
        if stage_count(config.integrator) != 1 {
            return Err(ConfigError::new(
                "integrator",
                "\"euler\" for a robot in real time (an RK4 stage needs the world's state in mid-step)",
                "rk4",
            ));
        }
        let at_zero = Measurement {
            step: 0,
            ..first.clone()
        };
        let mut c = Self::new(config, graph, id, &at_zero)?;
        c.step = first.step;
        c.realtime = true;
        Ok(c)
    }

    /// The robot (0-based).
    pub fn id(&self) -> usize {
        self.id
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }
    /// Whether the law has adaptive gains (the stage then has the exchange of
    /// [`GradientTerms`] and [`BetaShare`]).
    pub fn adaptive(&self) -> bool {
        self.dynamics.config().adaptive.is_some()
    }
    /// Whether the law reads the neighbours' broadcast positions (absolute sensing).
    pub fn reads_positions(&self) -> bool {
        !self.dynamics.reads_cameras()
    }
    /// The gains $k_e$ of the out-edges (edge order) at the step's start (empty without
    /// adaptive gains).
    pub fn gains(&self) -> &[f64] {
        &self.x[..self.gain_count()]
    }
    /// The observer's $(\bar p_i, \hat\delta_i)$ at the step's start, if it runs.
    pub fn observer(&self) -> Option<(Vector2<f64>, Vector2<f64>)> {
        self.dynamics.config().observer.map(|_| {
            let o = self.gain_count();
            (
                Vector2::new(self.x[o], self.x[o + 1]),
                Vector2::new(self.x[o + 2], self.x[o + 3]),
            )
        })
    }
    /// Robot i's part of the detector, if the configuration has one.
    pub fn detector(&self) -> Option<&RobotDetector> {
        self.detector.as_ref()
    }
    /// [`RobotController::detector`], to hand it the step's end's messages.
    pub fn detector_mut(&mut self) -> Option<&mut RobotDetector> {
        self.detector.as_mut()
    }
    /// Robot i's view of the reactions, if the configuration has them: the distrust of its
    /// own broadcasts and of its heads', the broadcast form of its out-edges.
    pub fn reactions(&self) -> Option<&Reactions> {
        self.reactions.as_ref()
    }
    /// The alarms robot i's detector raised (none without a detector).
    pub fn alarms(&self) -> &[crate::detector::Alarm] {
        self.detector.as_ref().map_or(&[], RobotDetector::alarms)
    }
    /// Whether each out-edge acted in the last stage evaluated (edge order).
    pub fn acting(&self) -> &[bool] {
        self.ws.acting_of(self.out.clone())
    }

    fn gain_count(&self) -> usize {
        if self.adaptive() { self.out.len() } else { 0 }
    }

    fn expect(&self, phase: Phase, what: &str, step: u64, stage: usize) -> Result<(), SplitError> {
        // In real time a neighbour's message may be of any step; the measurement of a later one.
        let in_turn = if self.realtime {
            phase != Phase::Measure || (step >= self.step && stage == 0)
        } else {
            (step, stage) == (self.step, self.stage)
        };
        if self.phase != phase || !in_turn {
            return Err(protocol(
                format!("robot {}", self.id + 1),
                format!(
                    "what its {} of step {} stage {} takes",
                    self.phase.name(),
                    self.step,
                    self.stage
                ),
                format!("{what} of step {step} stage {stage}"),
            ));
        }
        Ok(())
    }

    /// Takes the stage's measurement; with absolute sensing returns the position the robots
    /// that see this one read ($\bar p_i$ with the observer, else $\hat p_i$).
    ///
    /// # Errors
    /// [`SplitError::Protocol`] for another robot's measurement or one out of turn.
    pub fn measure(&mut self, m: Measurement) -> Result<Option<PositionBroadcast>, SplitError> {
        self.expect(Phase::Measure, "a measurement", m.step, m.stage)?;
        self.step = m.step;
        if m.robot != self.id
            || (self.dynamics.reads_cameras() && m.camera_m.len() != self.out.len())
        {
            return Err(protocol(
                format!("robot {}", self.id + 1),
                format!("its own measurement with {} camera entries", self.out.len()),
                format!("robot {}'s with {}", m.robot + 1, m.camera_m.len()),
            ));
        }
        if m.stage == 0 && m.step > self.reacted {
            self.react(m.step)?;
        }
        let mut m = m;
        if self.dynamics.reads_cameras() {
            // A reacting edge's law reads the broadcast form instead of the camera.
            let d = &self.dynamics;
            d.robot_camera(self.id, m.t_s, m.theta_rad, m.position_m, &mut m.camera_m);
        }
        let law_pos = match self.observer_at_stage() {
            Some((p_bar, _)) => p_bar,
            None => m.position_m,
        };
        self.dynamics
            .robot_frame(self.id, m.theta_rad, law_pos, &mut self.ws);
        let g = self.gain_count();
        for (e, &k) in self.out.clone().zip(&self.y[..g]) {
            self.gains[e] = k;
        }
        self.heard.iter_mut().for_each(|h| *h = false);
        let reply = self.reads_positions().then_some(PositionBroadcast {
            from: self.id,
            step: m.step,
            stage: m.stage,
            position_m: law_pos,
        });
        self.meas = Some(m);
        self.phase = Phase::Command;
        Ok(reply)
    }

    /// With reactions, before the first stage of step `step`: the reactions' update after the
    /// detector's end of the step before (as the swarm's after its step), which the detector
    /// must have done in lockstep; in real time, on what the detector has decided so far.
    fn react(&mut self, step: u64) -> Result<(), SplitError> {
        let (Some(r), Some(det)) = (&mut self.reactions, &self.detector) else {
            return Ok(());
        };
        // In real time the detector runs behind the law and never holds it up: the reactions
        // act on what it has decided so far.
        if !self.realtime && det.completed_steps() != Some(step) {
            return Err(protocol(
                format!("robot {}", self.id + 1),
                format!(
                    "its detector's end of step {} before the measurement of step {step} (the reactions act on the law)",
                    step - 1
                ),
                "the measurement",
            ));
        }
        r.update(det.detector(), &mut self.dynamics, det.t_s());
        self.reacted = step;
        Ok(())
    }

    /// $(\bar p_i, \hat\delta_i)$ at the stage's input.
    fn observer_at_stage(&self) -> Option<(Vector2<f64>, Vector2<f64>)> {
        self.dynamics.config().observer.map(|_| {
            let o = self.gain_count();
            (
                Vector2::new(self.y[o], self.y[o + 1]),
                Vector2::new(self.y[o + 2], self.y[o + 3]),
            )
        })
    }

    /// The out-edge slot of head `j`, if j is an out-neighbour.
    fn out_slot(&self, j: usize) -> Option<usize> {
        let g = self.dynamics.graph();
        self.out.clone().position(|e| g.edges()[e].head == j)
    }

    /// Takes an out-neighbour's broadcast position (absolute sensing); broadcasts of robots
    /// this one does not see are ignored.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] for one out of turn.
    pub fn receive_position(&mut self, b: &PositionBroadcast) -> Result<(), SplitError> {
        self.expect(Phase::Command, "a neighbour's position", b.step, b.stage)?;
        if let Some(slot) = self.out_slot(b.from) {
            self.dynamics
                .robot_neighbour(b.from, b.position_m, &mut self.ws);
            self.heard[slot] = true;
        }
        Ok(())
    }

    /// Evaluates the out-edges (the FOV mask at the stage 0) and returns the command.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn or while an out-neighbour's position is missing.
    pub fn command(&mut self) -> Result<Command, SplitError> {
        let Some(m) = self.meas.as_ref().filter(|_| self.phase == Phase::Command) else {
            return Err(protocol(
                format!("robot {}", self.id + 1),
                format!("what its {} takes", self.phase.name()),
                "a request for the command",
            ));
        };
        if self.reads_positions()
            && let Some(slot) = self.heard.iter().position(|h| !h)
        {
            let head = self.dynamics.graph().edges()[self.out.start + slot].head;
            return Err(protocol(
                format!("robot {}", self.id + 1),
                format!("robot {}'s position", head + 1),
                "none",
            ));
        }
        let d = &self.dynamics;
        let mask = if self.stage == 0 {
            Mask::Update(&mut self.mask[self.out.clone()])
        } else {
            Mask::Frozen(&self.mask[..])
        };
        d.robot_edges(self.id, &m.camera_m, m.origin_m, mask, &mut self.ws);
        let gains = d.config().adaptive.map(|_| &self.gains[..]);
        let u = d.robot_input(self.id, m.t_s, gains, &self.ws);
        let obs_in = self
            .observer_at_stage()
            .map(|(p_bar, d_hat)| (m.position_m, p_bar, d_hat));
        let rates = d.robot_rates(&u, m.actuator_offset_mps, obs_in);
        let cmd = Command {
            robot: self.id,
            step: self.step,
            stage: self.stage,
            velocity_mps: Vector2::new(u.x, u.y),
            yaw_rate_rps: u.z,
            observer_drive_mps: rates.drive_w,
        };
        // The observer's rates now; the gains' after the exchange.
        if let Some((p_bar_dot, d_hat_dot)) = rates.observer {
            let o = self.gain_count();
            let k = &mut self.k[self.stage];
            k[o..o + 4].copy_from_slice(&[p_bar_dot.x, p_bar_dot.y, d_hat_dot.x, d_hat_dot.y]);
        }
        self.rates = Some(rates);
        self.phase = if self.adaptive() {
            Phase::Terms
        } else {
            Phase::Finish
        };
        Ok(cmd)
    }

    /// With adaptive gains, after [`RobotController::command`]: the tail pass of the adaptive
    /// law over the out-edges, and the [`GradientTerms`] for each out-neighbour.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn.
    pub fn gradient_terms(&mut self) -> Result<Vec<GradientTerms>, SplitError> {
        self.expect(Phase::Terms, "the gradient terms", self.step, self.stage)?;
        let d = &self.dynamics;
        let g = d.graph();
        let rec = &mut self.record;
        rec.own.clear();
        rec.heads.iter_mut().for_each(Vec::clear);
        let mut stats = AdaptiveStats::default();
        let (models, df, cost) = self.ws.tail_buffers(self.out.clone());
        tail_pass(g, models, &self.gains, self.id, df, cost, rec, &mut stats);
        let acting = self.ws.acting_of(self.out.clone());
        let msgs = self
            .out
            .clone()
            .enumerate()
            .map(|(slot, e)| GradientTerms {
                from: self.id,
                to: g.edges()[e].head,
                step: self.step,
                stage: self.stage,
                active: acting[slot],
                terms: rec.heads[slot].clone(),
            })
            .collect();
        self.in_terms.iter_mut().for_each(|t| *t = None);
        self.head_share.iter_mut().for_each(|s| *s = None);
        self.phase = Phase::Share;
        Ok(msgs)
    }

    /// Takes an in-neighbour's [`GradientTerms`] (adaptive gains).
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn, from a robot that does not see this one, or
    /// addressed to another.
    pub fn receive_terms(&mut self, t: &GradientTerms) -> Result<(), SplitError> {
        self.expect(Phase::Share, "gradient terms", t.step, t.stage)?;
        let g = self.dynamics.graph();
        let slot = g
            .in_edges(self.id)
            .iter()
            .position(|&e| g.edges()[e].tail == t.from);
        match slot {
            Some(s) if t.to == self.id => {
                self.in_terms[s] = Some(t.clone());
                Ok(())
            }
            _ => Err(protocol(
                format!("robot {}", self.id + 1),
                "gradient terms from a robot that sees this one",
                format!("terms from robot {} to robot {}", t.from + 1, t.to + 1),
            )),
        }
    }

    /// With every in-neighbour's terms: $\nabla_{s_i} F$ summed in the law's order (the tails in
    /// ascending order, this robot's own terms at its place), $\deg_i$, and the share
    /// $\beta_i / \deg_i$ for the robots that see this one.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn or while an in-neighbour's terms are missing.
    pub fn beta_share(&mut self) -> Result<BetaShare, SplitError> {
        self.expect(Phase::Share, "the share", self.step, self.stage)?;
        if let Some(s) = self.in_terms.iter().position(Option::is_none) {
            let g = self.dynamics.graph();
            let tail = g.edges()[g.in_edges(self.id)[s]].tail;
            return Err(protocol(
                format!("robot {}", self.id + 1),
                format!("robot {}'s gradient terms", tail + 1),
                "none",
            ));
        }
        let mut acc = RobotSums::default();
        let add_tail = |acc: &mut RobotSums, t: &GradientTerms| {
            if t.active {
                acc.degree += 1;
            }
            for v in &t.terms {
                acc.grad_s_f.x += v.x;
                acc.grad_s_f.y += v.y;
            }
        };
        let mut own_done = false;
        for t in self.in_terms.iter().flatten() {
            if !own_done && t.from > self.id {
                add_own(&mut acc, &self.record);
                own_done = true;
            }
            add_tail(&mut acc, t);
        }
        if !own_done {
            add_own(&mut acc, &self.record);
        }
        let s_dot = self.rates.map_or_else(Vector3::zeros, |r| r.s_dot);
        let (_, share) = beta_share(acc.grad_s_f, acc.degree, &s_dot);
        self.own_share = share;
        self.phase = Phase::Finish;
        Ok(BetaShare {
            from: self.id,
            step: self.step,
            stage: self.stage,
            share,
        })
    }

    /// Takes an out-neighbour's [`BetaShare`] (adaptive gains); shares of robots this one
    /// does not see are ignored.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn.
    pub fn receive_share(&mut self, s: &BetaShare) -> Result<(), SplitError> {
        self.expect(Phase::Finish, "a neighbour's share", s.step, s.stage)?;
        if let Some(slot) = self.out_slot(s.from) {
            self.head_share[slot] = Some(s.share);
        }
        Ok(())
    }

    /// Ends the stage: with adaptive gains $\dot k_e = -\partial F/\partial k_e + w_e$ of the
    /// out-edges (0 where an edge does not act), then the own state at the next stage's input,
    /// or at the last stage the step's end with the gains projected onto $[k_{min}, k_{max}]$.
    ///
    /// # Errors
    /// [`SplitError::Protocol`] out of turn or while an out-neighbour's share is missing;
    /// [`StepError::AdaptiveSingular`] ([`crate::adaptive::WMode::Paper`]) for the first
    /// out-edge with $|\alpha_e|$ at or below the tolerance; [`StepError::NonFinite`] if the
    /// own state leaves [`crate::swarm::STATE_LIMIT`]. After an error the controller starts
    /// the step again at its first stage.
    pub fn finish_stage(&mut self) -> Result<(), SplitError> {
        self.expect(Phase::Finish, "the stage's end", self.step, self.stage)?;
        let cfg = self.dynamics.config();
        let dt = cfg.dt_s;
        let t_stage = stage_time(self.step as f64 * dt, dt, self.stage);
        if let Some(a) = &cfg.adaptive {
            if let Some(slot) = self.head_share.iter().position(Option::is_none) {
                let head = self.dynamics.graph().edges()[self.out.start + slot].head;
                return Err(protocol(
                    format!("robot {}", self.id + 1),
                    format!("robot {}'s share", head + 1),
                    "none",
                ));
            }
            let models = self.ws.models();
            let df = &self.ws.adaptive.df_dk;
            let acting = self.ws.acting_of(self.out.clone());
            let (mut clamped, mut singular) = (0, None);
            let k = &mut self.k[self.stage];
            for (slot, e) in self.out.clone().enumerate() {
                k[slot] = if acting[slot] {
                    let me = &models[e];
                    let share_head = self.head_share[slot].unwrap_or(0.0);
                    let (alpha, _, c) = cancel_terms(me.vbar, df[e], self.own_share, share_head);
                    let w = cancellation_w(a, e, alpha, c, me.vbar, &mut clamped, &mut singular);
                    -df[e] + w
                } else {
                    0.0
                };
            }
            if let Some(AdaptiveError::Singular { edge, alpha }) = singular {
                self.restart();
                return Err(StepError::AdaptiveSingular {
                    t_s: t_stage,
                    edge,
                    alpha,
                }
                .into());
            }
        }
        let stages = stage_count(cfg.integrator);
        let end = advance_part(
            cfg.integrator,
            dt,
            self.stage,
            &self.x,
            &self.k,
            &mut self.y,
        );
        self.meas = None;
        self.phase = Phase::Measure;
        match end {
            None => self.stage += 1,
            Some(finite) => {
                debug_assert_eq!(self.stage + 1, stages);
                if !finite {
                    let t_s = self.step as f64 * dt;
                    self.restart();
                    return Err(StepError::NonFinite { t_s }.into());
                }
                if let Some(a) = &cfg.adaptive {
                    for k in &mut self.y[..self.out.len()] {
                        *k = k.clamp(a.k_min, a.k_max);
                    }
                }
                std::mem::swap(&mut self.x, &mut self.y);
                self.y.copy_from_slice(&self.x);
                self.step += 1;
                self.stage = 0;
            }
        }
        Ok(())
    }

    /// Back to the step's start.
    fn restart(&mut self) {
        self.y.copy_from_slice(&self.x);
        self.stage = 0;
        self.meas = None;
        self.phase = Phase::Measure;
    }
}

/// Robot i's own terms of $\nabla_{s_i} F$ and its active out-degree, added at its place.
fn add_own(acc: &mut RobotSums, rec: &Record) {
    acc.degree += rec.degree;
    for &t in &rec.own {
        acc.grad_s_f += t;
    }
}
