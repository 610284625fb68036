//! What the robots do when the detector raises an alarm ([`ReactionConfig`]): the reactions'
//! state, started and ended at the detector's window ends, and the broadcast form the law of a
//! reacting edge reads ([`Substitute`]) refreshed from the exchange at every step.
//!
//! **Camera alarm on (i, j)** (the edge residual fired, and no sensor alarm on either end
//! explains it). The tail stops trusting $z_{ij}$ and its law reads instead
//!
//! $$\hat z_{ij} = R(\theta_i)^\top(\hat p_j - \hat p_i)$$
//!
//! from the head's broadcast (propagated over its age by the head's broadcast commanded
//! velocity) and its own measurement. This is safe for every single fault such an alarm is
//! consistent with: a camera fault on the edge (then $\hat z_{ij}$ is right up to noise), or, when
//! an end of the edge has no other measured edge (6-5 and 3-4 in the paper's chain), a sensor
//! fault on that end that does not drift (a drifting one fires the robot's motion residual,
//! the detector then names the sensor and no camera alarm stands): $\hat z_{ij}$ is then off by
//! the constant $R(\theta_i)^\top b$, which the law tolerates as it tolerates a constant camera
//! bias. The reaction ends once the edge has been measured with a quiet residual (a window
//! that did not fire) for `hold_s`, and the tail returns to its camera; a window without a
//! measurement neither advances nor resets that clock.
//!
//! **Sensor alarm on k.** Nobody uses k's broadcasts while its alarm stands and for `hold_s`
//! after: a camera reaction on an edge of k ends (the tail returns to its camera, which the
//! alarm does not implicate) and none starts there.
//!
//! **Actuator alarm on k.** No reaction: the law reads relative measurements only, and the
//! barrier rejects bounded actuator faults (docs/model.md).
//!
//! Reactions act on the law only with relative sensing (with absolute sensing the law never
//! reads $z_{ij}$; the records are kept all the same, so a run shows what a robot would do).

use crate::config::{CameraReaction, ReactionConfig, Sensing, SensorReaction};
use crate::detector::Detector;
use crate::step::{Dynamics, Substitute};

/// What a reaction does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReactionKind {
    /// The tail of the edge reads the broadcast form $\hat z_{ij}$ instead of its camera.
    Broadcast,
    /// Nobody uses the robot's broadcasts.
    Distrust,
}

impl ReactionKind {
    /// `broadcast` or `distrust`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Broadcast => "broadcast",
            Self::Distrust => "distrust",
        }
    }
}

/// One reaction of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reaction {
    /// The robot that reacts (the tail, for [`ReactionKind::Broadcast`]) or whose broadcasts are
    /// distrusted (0-based).
    pub robot: usize,
    /// The edge, for [`ReactionKind::Broadcast`].
    pub edge: Option<usize>,
    /// What it does.
    pub kind: ReactionKind,
    /// When it started (s): the end of the window whose alarm started it.
    pub t_start_s: f64,
    /// When it ended (s); `None` while it stands.
    pub t_end_s: Option<f64>,
}

/// Reactions kept per run; later ones are counted in [`Reactions::dropped`].
pub const MAX_REACTIONS: usize = 10_000;

/// The reactions' state (allocated once; a reaction allocates only when it is recorded).
#[derive(Debug, Clone)]
pub struct Reactions {
    cfg: ReactionConfig,
    /// Whether the law reads the substitutes (relative sensing).
    acts: bool,
    window_s: f64,
    /// The detector's window count at the last update.
    windows_seen: u64,
    /// Per edge: the open record of its camera reaction, and its quiet time (s).
    edge_open: Vec<Option<usize>>,
    edge_quiet_s: Vec<f64>,
    /// Per robot: the open record of the distrust of its broadcasts, and the time since its
    /// sensor alarm stood last (s).
    robot_open: Vec<Option<usize>>,
    robot_quiet_s: Vec<f64>,
    records: Vec<Reaction>,
    dropped: u64,
}

impl Reactions {
    /// The reactions of a swarm of `n` robots and `m` edges, for a detector with windows of
    /// `window_s`.
    pub fn new(cfg: ReactionConfig, sensing: Sensing, n: usize, m: usize, window_s: f64) -> Self {
        Self {
            cfg,
            acts: sensing == Sensing::Relative,
            window_s,
            windows_seen: 0,
            edge_open: vec![None; m],
            edge_quiet_s: vec![0.0; m],
            robot_open: vec![None; n],
            robot_quiet_s: vec![0.0; n],
            records: Vec::with_capacity(64),
            dropped: 0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ReactionConfig {
        &self.cfg
    }

    /// Every reaction so far, in the order they started (at most [`MAX_REACTIONS`]).
    pub fn records(&self) -> &[Reaction] {
        &self.records
    }

    /// Reactions started beyond [`MAX_REACTIONS`] (not recorded, but acting).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Whether edge `e`'s tail reads the broadcast form now.
    pub fn substituted(&self, e: usize) -> bool {
        self.edge_open[e].is_some()
    }

    /// Whether robot `k`'s broadcasts are distrusted now.
    pub fn distrusted(&self, k: usize) -> bool {
        self.robot_open[k].is_some()
    }

    /// After the detector sampled the step that ended at `t_s`: starts and ends reactions if a
    /// window closed, and refreshes the broadcast form of every reacting edge from what its
    /// tail has received.
    pub(crate) fn update(&mut self, det: &Detector, d: &mut Dynamics, t_s: f64) {
        if det.windows() != self.windows_seen {
            self.windows_seen = det.windows();
            self.decide(det, d, t_s);
        }
        if self.acts {
            for (e, open) in self.edge_open.iter().enumerate() {
                if open.is_none() {
                    continue;
                }
                if let Some(b) = det.received(e, d.graph()) {
                    d.set_substitute(
                        e,
                        Some(Substitute {
                            head_m: b.p_hat_m,
                            head_mps: b.u_mps,
                            sent_s: b.sent_s,
                        }),
                    );
                }
            }
        }
    }

    fn decide(&mut self, det: &Detector, d: &mut Dynamics, t_s: f64) {
        let hold = self.cfg.hold_s;
        let (n, m) = (self.robot_open.len(), self.edge_open.len());
        // Sensor alarms: distrust.
        for k in 0..n {
            if det.sensor_standing(k) {
                self.robot_quiet_s[k] = 0.0;
                if self.robot_open[k].is_none() && self.cfg.sensor == SensorReaction::Distrust {
                    self.robot_open[k] = self.open(Reaction {
                        robot: k,
                        edge: None,
                        kind: ReactionKind::Distrust,
                        t_start_s: t_s,
                        t_end_s: None,
                    });
                }
            } else {
                self.robot_quiet_s[k] += self.window_s;
                if self.robot_open[k].is_some() && self.robot_quiet_s[k] >= hold - 1e-9 {
                    self.close(ReactionSlot::Robot(k), t_s);
                }
            }
        }
        // Camera alarms: the broadcast form.
        for e in 0..m {
            let edge = d.graph().edges()[e];
            let (fired, measured) = det.edge_window(e);
            if fired {
                self.edge_quiet_s[e] = 0.0;
            } else if measured {
                self.edge_quiet_s[e] += self.window_s;
            }
            let trusted = !self.distrusted(edge.tail) && !self.distrusted(edge.head);
            if self.edge_open[e].is_some() {
                if !trusted || self.edge_quiet_s[e] >= hold - 1e-9 {
                    self.close(ReactionSlot::Edge(e), t_s);
                    d.set_substitute(e, None);
                }
            } else if det.camera_standing(e)
                && trusted
                && self.cfg.camera == CameraReaction::Broadcast
            {
                self.edge_open[e] = self.open(Reaction {
                    robot: edge.tail,
                    edge: Some(e),
                    kind: ReactionKind::Broadcast,
                    t_start_s: t_s,
                    t_end_s: None,
                });
            }
        }
    }

    /// Records a new reaction; the slot is `Some` even when the record is dropped.
    fn open(&mut self, r: Reaction) -> Option<usize> {
        if self.records.len() < MAX_REACTIONS {
            self.records.push(r);
            Some(self.records.len() - 1)
        } else {
            self.dropped += 1;
            Some(usize::MAX)
        }
    }

    fn close(&mut self, slot: ReactionSlot, t_s: f64) {
        let open = match slot {
            ReactionSlot::Edge(e) => self.edge_open[e].take(),
            ReactionSlot::Robot(k) => self.robot_open[k].take(),
        };
        if let Some(r) = open.and_then(|i| self.records.get_mut(i)) {
            r.t_end_s = Some(t_s);
        }
    }
}

#[derive(Clone, Copy)]
enum ReactionSlot {
    Edge(usize),
    Robot(usize),
}
