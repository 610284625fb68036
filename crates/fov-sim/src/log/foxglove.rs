//! The messages of a run log: Foxglove's `SceneUpdate` entities and the plain JSON series,
//! encoded row by row from a [`Trajectory`].

use super::encode::{MapOf, SeqOf, encode_map};
use crate::run::Trajectory;
use fov_core::{Edge, Fov};
use nalgebra::Vector2;
use serde::Serialize;
use serde::ser::{SerializeMap, SerializeSeq, Serializer};

/// The per-run part of the encoders: FOV, edges, leaders and every key string, computed once.
pub(super) struct Keys {
    robots: usize,
    fov: Fov,
    edges: Vec<Edge>,
    leader: Vec<bool>,
    /// `robot1`, ...
    entity_ids: Vec<String>,
    /// `1`, ...
    numbers: Vec<String>,
    /// `r1`, ...
    r_keys: Vec<String>,
    /// `px1, py1, mx1, my1, ex1, ey1, err1` for robot 1, ...
    estimate_keys: Vec<[String; 7]>,
    /// `1-2`, ...
    edge_labels: Vec<String>,
    /// `k_1_2`, ...
    gain_keys: Vec<String>,
    /// Whether the run has a detector (the `/detector` channel and the scene's `alarms` entity).
    pub(super) detector: bool,
    /// `a1`, ... (the detector's flags by robot).
    alarm_keys: Vec<String>,
}

impl Keys {
    pub(super) fn new(
        robots: usize,
        fov: Fov,
        edges: &[Edge],
        leader: Vec<bool>,
        detector: bool,
    ) -> Self {
        let n = robots;
        Self {
            robots,
            fov,
            edges: edges.to_vec(),
            leader,
            entity_ids: (1..=n).map(|i| format!("robot{i}")).collect(),
            numbers: (1..=n).map(|i| i.to_string()).collect(),
            r_keys: (1..=n).map(|i| format!("r{i}")).collect(),
            estimate_keys: (1..=n)
                .map(|i| ["px", "py", "mx", "my", "ex", "ey", "err"].map(|k| format!("{k}{i}")))
                .collect(),
            edge_labels: edges
                .iter()
                .map(|e| format!("{}-{}", e.tail + 1, e.head + 1))
                .collect(),
            gain_keys: edges
                .iter()
                .map(|e| format!("k_{}_{}", e.tail + 1, e.head + 1))
                .collect(),
            detector,
            alarm_keys: (1..=n).map(|i| format!("a{i}")).collect(),
        }
    }

    /// Row channels of this run: the six of [`super::ROW_TOPICS`], and `/detector` with a
    /// detector.
    pub(super) fn row_topics(&self) -> usize {
        if self.detector { 7 } else { 6 }
    }

    /// The encoders over the rows of `traj` (same robots and edges).
    pub(super) fn over<'a>(&'a self, traj: &'a Trajectory) -> Layout<'a> {
        debug_assert_eq!(traj.robots, self.robots);
        Layout { traj, keys: self }
    }
}

/// Encodes one row of one channel into the buffer.
pub(super) type RowEncoder<'a> =
    fn(&Layout<'a>, usize, u64, &mut Vec<u8>) -> serde_json::Result<()>;

/// The row encoders: the run's keys over the rows of a trajectory.
pub(super) struct Layout<'a> {
    traj: &'a Trajectory,
    keys: &'a Keys,
}

impl std::ops::Deref for Layout<'_> {
    type Target = Keys;
    fn deref(&self) -> &Keys {
        self.keys
    }
}

// Foxglove's SceneUpdate building blocks (field names as in foxglove.SceneUpdate).

#[derive(Serialize, Clone, Copy)]
struct Time {
    sec: u32,
    nsec: u32,
}

impl Time {
    fn from_ns(ns: u64) -> Self {
        Self {
            sec: u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Serialize, Clone, Copy)]
struct Vec3 {
    x: f64,
    y: f64,
    z: f64,
}

impl Vec3 {
    fn xy(p: Vector2<f64>, z: f64) -> Self {
        Self { x: p.x, y: p.y, z }
    }
}

#[derive(Serialize, Clone, Copy)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

impl Quat {
    const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// Rotation by `yaw` about z.
    fn yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }
}

#[derive(Serialize, Clone, Copy)]
struct Pose {
    position: Vec3,
    orientation: Quat,
}

impl Pose {
    const ORIGIN: Self = Self {
        position: Vec3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
        orientation: Quat::IDENTITY,
    };
}

#[derive(Serialize, Clone, Copy)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

impl Color {
    const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Self {
        Self { r, g, b, a }
    }
    const fn with_alpha(self, a: f64) -> Self {
        Self { a, ..self }
    }
}

const LEADER_COLOR: Color = Color::rgba(0.90, 0.35, 0.15, 1.0);
const FOLLOWER_COLOR: Color = Color::rgba(0.15, 0.45, 0.85, 1.0);
const TEXT_COLOR: Color = Color::rgba(1.0, 1.0, 1.0, 1.0);
const ACTING_EDGE_COLOR: Color = Color::rgba(0.20, 0.75, 0.30, 0.9);
const IDLE_EDGE_COLOR: Color = Color::rgba(0.90, 0.10, 0.10, 0.9);
const ALARM_COLOR: Color = Color::rgba(1.0, 0.05, 0.05, 0.35);
/// A reaction standing at a row of `/detector`.
#[derive(Serialize)]
pub(super) struct StandingReaction {
    robot: usize,
    edge: Option<[usize; 2]>,
    kind: &'static str,
}

/// Diameter of the halo marking a robot with a standing alarm (m).
const ALARM_SIZE_M: f64 = 1.6;

/// The names of the detector's flag combinations (bit 1 sensor, 2 actuator, 4 camera).
const ALARM_NAMES: [&str; 8] = [
    "",
    "sensor",
    "actuator",
    "sensor+actuator",
    "camera",
    "sensor+camera",
    "actuator+camera",
    "sensor+actuator+camera",
];

/// Robot sphere diameter (m).
const ROBOT_SIZE_M: f64 = 0.5;
/// Heading arrow length (m).
const ARROW_LENGTH_M: f64 = 1.2;

#[derive(Serialize)]
struct Sphere {
    pose: Pose,
    size: Vec3,
    color: Color,
}

#[derive(Serialize)]
struct Arrow {
    pose: Pose,
    shaft_length: f64,
    shaft_diameter: f64,
    head_length: f64,
    head_diameter: f64,
    color: Color,
}

/// `LINE_LOOP`.
const LINE_LOOP: u8 = 1;
/// `LINE_LIST`.
const LINE_LIST: u8 = 2;

#[derive(Serialize)]
struct Line<P> {
    #[serde(rename = "type")]
    kind: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: P,
    color: Color,
    colors: [Color; 0],
    indices: [u32; 0],
}

#[derive(Serialize)]
struct Text<'a> {
    pose: Pose,
    billboard: bool,
    font_size: f64,
    scale_invariant: bool,
    color: Color,
    text: &'a str,
}

#[derive(Serialize)]
struct KeyValue<'a> {
    key: &'a str,
    value: &'a str,
}

/// A placeholder for the primitive lists fov leaves empty.
#[derive(Serialize)]
struct Unused;

#[derive(Serialize)]
struct Entity<'a, M, A, S, L, T> {
    timestamp: Time,
    frame_id: &'static str,
    id: &'a str,
    lifetime: Time,
    frame_locked: bool,
    metadata: M,
    arrows: A,
    cubes: [Unused; 0],
    spheres: S,
    cylinders: [Unused; 0],
    lines: L,
    triangles: [Unused; 0],
    texts: T,
    models: [Unused; 0],
}

/// The entity list of one `/scene` row.
struct SceneEntities<'l, 'a> {
    layout: &'l Layout<'a>,
    row: usize,
    stamp: Time,
}

impl Serialize for SceneEntities<'_, '_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let l = self.layout;
        let (r, stamp) = (self.row, self.stamp);
        let n = l.traj.robots;
        let zero = Time { sec: 0, nsec: 0 };
        let mut seq = s.serialize_seq(Some(n + 1 + usize::from(l.detector)))?;
        for i in 0..n {
            let [x, y, th] = l.pose(r, i);
            let p = Vector2::new(x, y);
            let est = l.xy(&l.traj.estimate, r, i);
            let color = if l.leader[i] {
                LEADER_COLOR
            } else {
                FOLLOWER_COLOR
            };
            let heading = Pose {
                position: Vec3::xy(p, 0.0),
                orientation: Quat::yaw(th),
            };
            let v = l.fov.vertices(&p, th);
            let role = if l.leader[i] { "leader" } else { "follower" };
            seq.serialize_element(&Entity {
                timestamp: stamp,
                frame_id: "world",
                id: &l.entity_ids[i],
                lifetime: zero,
                frame_locked: false,
                metadata: [
                    KeyValue {
                        key: "robot",
                        value: &l.numbers[i],
                    },
                    KeyValue {
                        key: "role",
                        value: role,
                    },
                ],
                arrows: [Arrow {
                    pose: heading,
                    shaft_length: 0.7 * ARROW_LENGTH_M,
                    shaft_diameter: 0.08,
                    head_length: 0.3 * ARROW_LENGTH_M,
                    head_diameter: 0.2,
                    color,
                }],
                spheres: [
                    Sphere {
                        pose: heading,
                        size: Vec3 {
                            x: ROBOT_SIZE_M,
                            y: ROBOT_SIZE_M,
                            z: ROBOT_SIZE_M,
                        },
                        color,
                    },
                    Sphere {
                        pose: Pose {
                            position: Vec3::xy(est, 0.0),
                            orientation: Quat::IDENTITY,
                        },
                        size: Vec3 {
                            x: 0.7 * ROBOT_SIZE_M,
                            y: 0.7 * ROBOT_SIZE_M,
                            z: 0.7 * ROBOT_SIZE_M,
                        },
                        color: color.with_alpha(0.35),
                    },
                ],
                lines: [Line {
                    kind: LINE_LOOP,
                    pose: Pose::ORIGIN,
                    thickness: 2.0,
                    scale_invariant: true,
                    points: [
                        Vec3::xy(v[0], 0.0),
                        Vec3::xy(v[1], 0.0),
                        Vec3::xy(v[2], 0.0),
                    ],
                    color: color.with_alpha(0.7),
                    colors: [],
                    indices: [],
                }],
                texts: [Text {
                    pose: Pose {
                        position: Vec3::xy(p, ROBOT_SIZE_M),
                        orientation: Quat::IDENTITY,
                    },
                    billboard: true,
                    font_size: 14.0,
                    scale_invariant: true,
                    color: TEXT_COLOR,
                    text: &l.numbers[i],
                }],
                cubes: [],
                cylinders: [],
                triangles: [],
                models: [],
            })?;
        }
        let edge_points = |acting: bool| {
            SeqOf(move || {
                l.edges
                    .iter()
                    .enumerate()
                    .filter(move |&(e, _)| l.active(r, e) == acting)
                    .flat_map(move |(_, ed)| {
                        let a = l.pose(r, ed.tail);
                        let b = l.pose(r, ed.head);
                        [
                            Vec3 {
                                x: a[0],
                                y: a[1],
                                z: 0.0,
                            },
                            Vec3 {
                                x: b[0],
                                y: b[1],
                                z: 0.0,
                            },
                        ]
                    })
            })
        };
        let edge_line = |acting: bool, color: Color| Line {
            kind: LINE_LIST,
            pose: Pose::ORIGIN,
            thickness: if acting { 2.0 } else { 1.5 },
            scale_invariant: true,
            points: edge_points(acting),
            color,
            colors: [],
            indices: [],
        };
        seq.serialize_element(&Entity {
            timestamp: stamp,
            frame_id: "world",
            id: "edges",
            lifetime: zero,
            frame_locked: false,
            metadata: [KeyValue {
                key: "lines",
                value: "0: acting desired edges, 1: desired edges not acting (tail, head pairs)",
            }],
            arrows: [Unused; 0],
            spheres: [Unused; 0],
            lines: (
                edge_line(true, ACTING_EDGE_COLOR),
                edge_line(false, IDLE_EDGE_COLOR),
            ),
            texts: [Unused; 0],
            cubes: [],
            cylinders: [],
            triangles: [],
            models: [],
        })?;
        if l.detector {
            // A red halo and the alarm's kind over every robot with a standing alarm.
            let flagged = move || (0..n).filter(move |&i| l.alarm_flag(r, i) != 0);
            seq.serialize_element(&Entity {
                timestamp: stamp,
                frame_id: "world",
                id: "alarms",
                lifetime: zero,
                frame_locked: false,
                metadata: [KeyValue {
                    key: "spheres",
                    value: "robots with a standing detector alarm (texts: its kind)",
                }],
                arrows: [Unused; 0],
                spheres: SeqOf(move || {
                    flagged().map(move |i| {
                        let [x, y, _] = l.pose(r, i);
                        Sphere {
                            pose: Pose {
                                position: Vec3::xy(Vector2::new(x, y), 0.0),
                                orientation: Quat::IDENTITY,
                            },
                            size: Vec3 {
                                x: ALARM_SIZE_M,
                                y: ALARM_SIZE_M,
                                z: 0.2 * ALARM_SIZE_M,
                            },
                            color: ALARM_COLOR,
                        }
                    })
                }),
                lines: [Unused; 0],
                texts: SeqOf(move || {
                    flagged().map(move |i| {
                        let [x, y, _] = l.pose(r, i);
                        Text {
                            pose: Pose {
                                position: Vec3::xy(Vector2::new(x, y - 0.6 * ALARM_SIZE_M), 0.0),
                                orientation: Quat::IDENTITY,
                            },
                            billboard: true,
                            font_size: 12.0,
                            scale_invariant: true,
                            color: ALARM_COLOR.with_alpha(1.0),
                            text: ALARM_NAMES[usize::from(l.alarm_flag(r, i) & 7)],
                        }
                    })
                }),
                cubes: [],
                cylinders: [],
                triangles: [],
                models: [],
            })?;
        }
        seq.end()
    }
}

impl<'a> Layout<'a> {
    fn n(&self) -> usize {
        self.traj.robots
    }

    fn m(&self) -> usize {
        self.traj.edges
    }

    /// True pose (x, y, θ) of robot `i` in row `r`.
    fn pose(&self, r: usize, i: usize) -> [f64; 3] {
        let k = (r * self.n() + i) * 3;
        let p = &self.traj.pose[k..k + 3];
        [p[0], p[1], p[2]]
    }

    /// Robot `i`'s entry in row `r` of a T × n × 2 series.
    fn xy(&self, series: &[f64], r: usize, i: usize) -> Vector2<f64> {
        let k = (r * self.n() + i) * 2;
        Vector2::new(series[k], series[k + 1])
    }

    fn active(&self, r: usize, e: usize) -> bool {
        self.traj.active[r * self.m() + e]
    }

    fn gain(&self, r: usize, e: usize) -> f64 {
        self.traj.gains[r * self.m() + e]
    }

    fn t(&self, r: usize) -> f64 {
        self.traj.t_s[r]
    }

    /// The detector's flags of robot `i` in row `r` (0 without a detector).
    fn alarm_flag(&self, r: usize, i: usize) -> u8 {
        self.traj
            .alarm_flags
            .get(r * self.n() + i)
            .copied()
            .unwrap_or(0)
    }

    /// The reactions standing at row `r` (`{robot, edge, kind}` as in the run summary).
    fn reactions_at(&self, r: usize) -> impl Iterator<Item = StandingReaction> + '_ {
        let (n, m) = (self.n(), self.edge_labels.len());
        let row = &self.traj.reacting[r * (m + n)..(r + 1) * (m + n)];
        let edges = (0..m).filter(move |&e| row[e]).map(move |e| {
            let ed = self.edges[e];
            StandingReaction {
                robot: ed.tail + 1,
                edge: Some([ed.tail + 1, ed.head + 1]),
                kind: "broadcast",
            }
        });
        let robots = (0..n)
            .filter(move |&k| row[m + k])
            .map(|k| StandingReaction {
                robot: k + 1,
                edge: None,
                kind: "distrust",
            });
        edges.chain(robots)
    }

    /// `/detector`: `t`, `standing` (`[{robot, kind}]` for every robot with a standing alarm),
    /// `alarms` (the alarms raised since the previous row, as in the run summary), `count` (how
    /// many robots have one) and per robot I the scalar `aI` (its flags: 1 sensor, 2 actuator,
    /// 4 camera) for plotting.
    pub(super) fn encode_detector(
        &self,
        r: usize,
        _: u64,
        buf: &mut Vec<u8>,
    ) -> serde_json::Result<()> {
        #[derive(Serialize)]
        struct Standing {
            robot: usize,
            kind: &'static str,
        }
        let n = self.n();
        let flagged = || (0..n).filter(move |&i| self.alarm_flag(r, i) != 0);
        encode_map(buf, |m| {
            m.serialize_entry("t", &self.t(r))?;
            m.serialize_entry(
                "standing",
                &SeqOf(|| {
                    flagged().map(|i| Standing {
                        robot: i + 1,
                        kind: ALARM_NAMES[usize::from(self.alarm_flag(r, i) & 7)],
                    })
                }),
            )?;
            m.serialize_entry(
                "alarms",
                &SeqOf(|| {
                    self.traj
                        .alarm_events
                        .iter()
                        .filter(move |(q, _)| *q == r)
                        .map(|(_, a)| a)
                }),
            )?;
            m.serialize_entry("count", &flagged().count())?;
            for i in 0..n {
                m.serialize_entry(&self.alarm_keys[i], &self.alarm_flag(r, i))?;
            }
            if !self.traj.reacting.is_empty() {
                m.serialize_entry("reactions", &SeqOf(|| self.reactions_at(r)))?;
            }
            Ok(())
        })
    }

    pub(super) fn encode_scene(
        &self,
        r: usize,
        t_ns: u64,
        buf: &mut Vec<u8>,
    ) -> serde_json::Result<()> {
        encode_map(buf, |m| {
            m.serialize_entry("deletions", &[Unused; 0])?;
            m.serialize_entry(
                "entities",
                &SceneEntities {
                    layout: self,
                    row: r,
                    stamp: Time::from_ns(t_ns),
                },
            )
        })
    }

    pub(super) fn encode_estimates(
        &self,
        r: usize,
        _: u64,
        buf: &mut Vec<u8>,
    ) -> serde_json::Result<()> {
        let tr = self.traj;
        let n = self.n();
        let pairs = |series: &'a [f64]| {
            SeqOf(move || (0..n).map(move |i| <[f64; 2]>::from(self.xy(series, r, i))))
        };
        let truth = |i: usize| {
            let [x, y, _] = self.pose(r, i);
            Vector2::new(x, y)
        };
        let error = |i: usize| (truth(i) - self.xy(&tr.estimate, r, i)).norm();
        encode_map(buf, |m| {
            m.serialize_entry("t", &self.t(r))?;
            m.serialize_entry(
                "truth",
                &SeqOf(|| (0..n).map(|i| <[f64; 2]>::from(truth(i)))),
            )?;
            m.serialize_entry("measured", &pairs(&tr.measured))?;
            m.serialize_entry("estimate", &pairs(&tr.estimate))?;
            m.serialize_entry("error", &SeqOf(|| (0..n).map(error)))?;
            for i in 0..n {
                let p = truth(i);
                let mv = self.xy(&tr.measured, r, i);
                let ev = self.xy(&tr.estimate, r, i);
                let k = &self.estimate_keys[i];
                for (key, v) in k.iter().zip([p.x, p.y, mv.x, mv.y, ev.x, ev.y, error(i)]) {
                    m.serialize_entry(key, &v)?;
                }
            }
            Ok(())
        })
    }

    pub(super) fn encode_gains(
        &self,
        r: usize,
        _: u64,
        buf: &mut Vec<u8>,
    ) -> serde_json::Result<()> {
        let m_edges = self.m();
        encode_map(buf, |m| {
            m.serialize_entry("t", &self.t(r))?;
            m.serialize_entry(
                "k",
                &MapOf(|| (0..m_edges).map(|e| (&self.edge_labels[e], self.gain(r, e)))),
            )?;
            for e in 0..m_edges {
                m.serialize_entry(&self.gain_keys[e], &self.gain(r, e))?;
            }
            m.serialize_entry(
                "active",
                &MapOf(|| (0..m_edges).map(|e| (&self.edge_labels[e], self.active(r, e)))),
            )?;
            let acting = (0..m_edges).filter(|&e| self.active(r, e)).count();
            m.serialize_entry("acting", &acting)
        })
    }

    pub(super) fn encode_costs(
        &self,
        r: usize,
        _: u64,
        buf: &mut Vec<u8>,
    ) -> serde_json::Result<()> {
        let n = self.n();
        let row = &self.traj.cost[r * n..(r + 1) * n];
        encode_map(buf, |m| {
            m.serialize_entry("t", &self.t(r))?;
            m.serialize_entry("F_i", row)?;
            m.serialize_entry("F", &row.iter().sum::<f64>())?;
            for (key, v) in self.r_keys.iter().zip(row) {
                m.serialize_entry(key, v)?;
            }
            Ok(())
        })
    }

    pub(super) fn encode_residuals(
        &self,
        r: usize,
        _: u64,
        buf: &mut Vec<u8>,
    ) -> serde_json::Result<()> {
        let n = self.n();
        let et = &self.traj.e_tilde;
        let norm = |i: usize| self.xy(et, r, i).norm();
        encode_map(buf, |m| {
            m.serialize_entry("t", &self.t(r))?;
            m.serialize_entry(
                "e_tilde",
                &SeqOf(|| (0..n).map(|i| <[f64; 2]>::from(self.xy(et, r, i)))),
            )?;
            m.serialize_entry("norm", &SeqOf(|| (0..n).map(norm)))?;
            m.serialize_entry("max", &(0..n).map(norm).fold(0.0, f64::max))?;
            for (i, key) in self.r_keys.iter().enumerate() {
                m.serialize_entry(key, &norm(i))?;
            }
            Ok(())
        })
    }

    pub(super) fn encode_lyapunov(
        &self,
        r: usize,
        _: u64,
        buf: &mut Vec<u8>,
    ) -> serde_json::Result<()> {
        encode_map(buf, |m| {
            m.serialize_entry("t", &self.t(r))?;
            m.serialize_entry("V", &self.traj.lyapunov[r])
        })
    }
}
