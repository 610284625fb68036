//! MCAP logs of a run, readable by Foxglove and by the Python `mcap` package with no custom
//! code.
//!
//! Every message is a UTF-8 JSON object (message encoding `json`). The 3D scene uses the
//! well-known schema name `foxglove.SceneUpdate` with a minimal `jsonschema` of our own
//! (`schemas/SceneUpdate.json`, listing only the fields written here); the time series are
//! schemaless JSON channels (schema id 0) that Foxglove's Plot panel reads by message path,
//! e.g. `/gains.k_1_2` or `/costs.r3`.
//!
//! One message per recorded row of the [`Trajectory`] on each row channel, at
//! `log_time = publish_time = 1 s + t` in nanoseconds (the 1 s offset keeps viewers from
//! labelling the timeline "1970"):
//!
//! | topic | payload |
//! |---|---|
//! | `/scene` | `foxglove.SceneUpdate`: one entity `robotI` per robot (sphere at the true position and a translucent one at the estimate p̄, heading arrow, FOV triangle as a `LINE_LOOP`, label `I`), then the entity `edges` whose `lines[0]` is a `LINE_LIST` of the acting desired edges (tail, head, tail, head, ...) and `lines[1]` one of the desired edges not acting |
//! | `/estimates` | `t`, `truth`, `measured`, `estimate` (`[[x, y], ...]` by robot), `error` (‖p − p̄‖ by robot), and per robot I the scalars `pxI`, `pyI`, `mxI`, `myI`, `exI`, `eyI`, `errI` |
//! | `/gains` | `t`, `k` (`{"1-2": k_12, ...}`), per edge the scalar `k_1_2`, `active` (`{"1-2": true, ...}`), `acting` (number of acting edges) |
//! | `/costs` | `t`, `F_i` (by robot), `F` (their sum), per robot I the scalar `rI` = F_I |
//! | `/residuals` | `t`, `e_tilde` (`[[x, y], ...]`), `norm` (‖ẽ_i‖ by robot), `max`, per robot I the scalar `rI` = ‖ẽ_I‖ |
//! | `/lyapunov` | `t`, `V` |
//! | `/summary` | one message at the last row's time: the `fov run --json` object |
//!
//! Robots are numbered 1..n and edges written `i-j`, as everywhere in `fov`. Times are in
//! seconds, positions in metres; z = 0 in the scene. Non-finite numbers are written as `null`.
//!
//! Metadata records: `scenario` (`toml`: the scenario as TOML, `name`), `program` (`name` =
//! `fov`, `version`) and `seed` (`seed`: the JSON list of the noise faults' seeds in file
//! order, or `none`; scenarios have no global seed).

use crate::run::{RunResult, Trajectory};
use crate::scenario::{Scenario, ScenarioError};
use fov_core::{Edge, Fov};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, McapError, WriteOptions, Writer};
use nalgebra::Vector2;
use serde::Serialize;
use serde::ser::{SerializeMap, SerializeSeq, Serializer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The `jsonschema` of the `/scene` channel, titled `foxglove.SceneUpdate`.
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("../schemas/SceneUpdate.json");

/// Topic of the 3D scene (`foxglove.SceneUpdate`).
pub const TOPIC_SCENE: &str = "/scene";
/// Topic of true, measured and estimated positions (schemaless JSON).
pub const TOPIC_ESTIMATES: &str = "/estimates";
/// Topic of the adaptive gains and the acting edges (schemaless JSON).
pub const TOPIC_GAINS: &str = "/gains";
/// Topic of the per-robot model-fit costs F_i (schemaless JSON).
pub const TOPIC_COSTS: &str = "/costs";
/// Topic of the observer residuals ẽ_i (schemaless JSON).
pub const TOPIC_RESIDUALS: &str = "/residuals";
/// Topic of the Lyapunov function V (schemaless JSON).
pub const TOPIC_LYAPUNOV: &str = "/lyapunov";
/// Topic of the run summary, one message (schemaless JSON).
pub const TOPIC_SUMMARY: &str = "/summary";
/// The topics with one message per recorded row, in the order they are written.
pub const ROW_TOPICS: [&str; 6] = [
    TOPIC_SCENE,
    TOPIC_ESTIMATES,
    TOPIC_GAINS,
    TOPIC_COSTS,
    TOPIC_RESIDUALS,
    TOPIC_LYAPUNOV,
];

/// `log_time` of the row at t = 0 (ns): 1 s, so that the timeline does not read 1970.
pub const LOG_TIME_OFFSET_NS: u64 = 1_000_000_000;

/// Options of [`write_mcap_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogOptions {
    /// Zstd worker threads; 0 (the default) compresses on the calling thread, which is what
    /// callers inside a rayon pool want.
    pub compression_threads: u32,
    /// Target uncompressed chunk size (bytes).
    pub chunk_size: u64,
}

impl Default for LogOptions {
    fn default() -> Self {
        Self {
            compression_threads: 0,
            chunk_size: 1 << 20,
        }
    }
}

/// What [`write_mcap`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct McapStats {
    /// Messages written, over all channels.
    pub messages: u64,
    /// The file.
    pub path: PathBuf,
}

/// Why a log could not be written. Every message starts with the file's path.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be created.
    #[error("{}: cannot create the MCAP log: {source}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// Writing or closing the file failed.
    #[error("{}: cannot write the MCAP log: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The MCAP writer failed (usually an I/O error underneath).
    #[error("{}: cannot write the MCAP log: {source}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: McapError,
    },
    /// A message could not be encoded as JSON.
    #[error("{}: cannot encode a {topic} message as JSON: {source}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// The channel.
        topic: &'static str,
        /// Cause.
        source: serde_json::Error,
    },
    /// The scenario does not build (it names the field).
    #[error("{}: cannot log scenario `{name}`: {source}", path.display())]
    Scenario {
        /// The file.
        path: PathBuf,
        /// Scenario name.
        name: String,
        /// Cause (boxed: it is large and rare).
        source: Box<ScenarioError>,
    },
    /// The run's trajectory does not belong to the scenario (or is inconsistent).
    #[error("{}: the run does not match scenario `{name}`: {what}", path.display())]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// Scenario name.
        name: String,
        /// What differs: expected and found.
        what: String,
    },
}

/// Writes the MCAP log of `result`, a run of `scenario`, to `path` (created or truncated), with
/// [`LogOptions::default`]. See the module documentation for the channels and metadata.
pub fn write_mcap(
    path: &Path,
    scenario: &Scenario,
    result: &RunResult,
) -> Result<McapStats, LogError> {
    write_mcap_with(path, scenario, result, &LogOptions::default())
}

/// [`write_mcap`] with explicit options.
pub fn write_mcap_with(
    path: &Path,
    scenario: &Scenario,
    result: &RunResult,
    opts: &LogOptions,
) -> Result<McapStats, LogError> {
    let built = scenario.build().map_err(|source| LogError::Scenario {
        path: path.to_path_buf(),
        name: scenario.name.clone(),
        source: Box::new(source),
    })?;
    let traj = &result.trajectory;
    check_shapes(traj, built.graph.robots(), built.graph.edge_count()).map_err(|what| {
        LogError::Mismatch {
            path: path.to_path_buf(),
            name: scenario.name.clone(),
            what,
        }
    })?;
    let mut leader = vec![false; traj.robots];
    for l in &built.config.leaders {
        if let Some(b) = leader.get_mut(l.robot) {
            *b = true;
        }
    }
    let layout = Layout::new(
        traj,
        built.config.potentials.fov,
        built.graph.edges(),
        leader,
    );
    let summary_json = serde_json::to_vec(&result.summary).map_err(|source| LogError::Encode {
        path: path.to_path_buf(),
        topic: TOPIC_SUMMARY,
        source,
    })?;

    let file = File::create(path).map_err(|source| LogError::Create {
        path: path.to_path_buf(),
        source,
    })?;
    let mcap_err = |source: McapError| LogError::Mcap {
        path: path.to_path_buf(),
        source,
    };
    let mut writer = WriteOptions::new()
        .profile("")
        .library(format!(
            "fov/{}; {}",
            env!("CARGO_PKG_VERSION"),
            mcap::LIBRARY_IDENTIFIER
        ))
        .compression(Some(Compression::Zstd))
        .chunk_size(Some(opts.chunk_size.max(1)))
        .use_chunks(true)
        .compression_threads(opts.compression_threads)
        .create(BufWriter::new(file))
        .map_err(mcap_err)?;

    write_metadata(&mut writer, scenario).map_err(mcap_err)?;
    let channels = Channels::add(&mut writer).map_err(mcap_err)?;
    let rows: [(u16, &'static str, RowEncoder<'_>); 6] = [
        (channels.scene, TOPIC_SCENE, Layout::encode_scene),
        (
            channels.estimates,
            TOPIC_ESTIMATES,
            Layout::encode_estimates,
        ),
        (channels.gains, TOPIC_GAINS, Layout::encode_gains),
        (channels.costs, TOPIC_COSTS, Layout::encode_costs),
        (
            channels.residuals,
            TOPIC_RESIDUALS,
            Layout::encode_residuals,
        ),
        (channels.lyapunov, TOPIC_LYAPUNOV, Layout::encode_lyapunov),
    ];
    // One buffer for every message.
    let mut buf = Vec::with_capacity(16 * 1024);
    for r in 0..traj.len() {
        let t_ns = log_time_ns(traj.t_s[r]);
        let seq = u32::try_from(r).unwrap_or(u32::MAX);
        for &(channel_id, topic, encode) in &rows {
            buf.clear();
            encode(&layout, r, t_ns, &mut buf).map_err(|source| LogError::Encode {
                path: path.to_path_buf(),
                topic,
                source,
            })?;
            let header = MessageHeader {
                channel_id,
                sequence: seq,
                log_time: t_ns,
                publish_time: t_ns,
            };
            writer
                .write_to_known_channel(&header, &buf)
                .map_err(mcap_err)?;
        }
    }
    let end_ns = traj
        .t_s
        .last()
        .map_or(LOG_TIME_OFFSET_NS, |&t| log_time_ns(t));
    writer
        .write_to_known_channel(
            &MessageHeader {
                channel_id: channels.summary,
                sequence: 0,
                log_time: end_ns,
                publish_time: end_ns,
            },
            &summary_json,
        )
        .map_err(mcap_err)?;

    // `finish` writes the summary section and footer; Drop would call it too but discard its
    // error. The BufWriter is then flushed by `into_inner`, whose error is reported as well.
    let summary = writer.finish().map_err(mcap_err)?;
    writer.into_inner().into_inner().map_err(|e| LogError::Io {
        path: path.to_path_buf(),
        source: e.into_error(),
    })?;
    let messages = summary.stats.map_or(0, |s| s.message_count);
    Ok(McapStats {
        messages,
        path: path.to_path_buf(),
    })
}

/// `log_time` (ns) of simulated time `t_s`: 1 s + t, rounded to the nanosecond.
pub fn log_time_ns(t_s: f64) -> u64 {
    // `as` saturates: a negative or NaN time maps to the offset itself.
    LOG_TIME_OFFSET_NS.saturating_add((t_s * 1e9).round() as u64)
}

/// The seeds of the scenario's noise faults (file order), as MCAP metadata text: a JSON list
/// such as `[7,9]`, or `none` when the scenario has no random fault.
pub fn seed_text(scenario: &Scenario) -> String {
    let seeds: Vec<u64> = scenario
        .faults
        .iter()
        .filter(|f| f.signal == crate::scenario::SignalKind::Noise)
        // The default seed of a noise fault is 0 (Scenario::build).
        .map(|f| f.seed.unwrap_or(0))
        .collect();
    if seeds.is_empty() {
        "none".to_string()
    } else {
        // A list of integers always encodes.
        serde_json::to_string(&seeds).unwrap_or_else(|_| format!("{seeds:?}"))
    }
}

type McapWriter = Writer<BufWriter<File>>;

fn write_metadata(w: &mut McapWriter, scenario: &Scenario) -> Result<(), McapError> {
    let record = |name: &str, pairs: &[(&str, String)]| Metadata {
        name: name.to_string(),
        metadata: pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect::<BTreeMap<_, _>>(),
    };
    w.write_metadata(&record(
        "scenario",
        &[
            ("toml", scenario.to_toml()),
            ("name", scenario.name.clone()),
        ],
    ))?;
    w.write_metadata(&record(
        "program",
        &[
            ("name", "fov".to_string()),
            ("version", env!("CARGO_PKG_VERSION").to_string()),
        ],
    ))?;
    w.write_metadata(&record(
        "seed",
        &[
            ("seed", seed_text(scenario)),
            (
                "note",
                "scenarios have no global seed: this lists the seeds of the noise faults, in file order"
                    .to_string(),
            ),
        ],
    ))
}

/// Channel ids.
struct Channels {
    scene: u16,
    estimates: u16,
    gains: u16,
    costs: u16,
    residuals: u16,
    lyapunov: u16,
    summary: u16,
}

impl Channels {
    fn add(w: &mut McapWriter) -> Result<Self, McapError> {
        let none = BTreeMap::new();
        let scene_schema = w.add_schema(
            "foxglove.SceneUpdate",
            "jsonschema",
            SCENE_UPDATE_SCHEMA.as_bytes(),
        )?;
        let mut plain = |topic: &str| w.add_channel(0, topic, "json", &none);
        let estimates = plain(TOPIC_ESTIMATES)?;
        let gains = plain(TOPIC_GAINS)?;
        let costs = plain(TOPIC_COSTS)?;
        let residuals = plain(TOPIC_RESIDUALS)?;
        let lyapunov = plain(TOPIC_LYAPUNOV)?;
        let summary = plain(TOPIC_SUMMARY)?;
        let scene = w.add_channel(scene_schema, TOPIC_SCENE, "json", &none)?;
        Ok(Self {
            scene,
            estimates,
            gains,
            costs,
            residuals,
            lyapunov,
            summary,
        })
    }
}

/// Checks that every series of `traj` has T rows of the scenario's sizes.
fn check_shapes(traj: &Trajectory, n: usize, m: usize) -> Result<(), String> {
    if traj.robots != n {
        return Err(format!(
            "expected {n} robots, the trajectory has {}",
            traj.robots
        ));
    }
    if traj.edges != m {
        return Err(format!(
            "expected {m} desired edges, the trajectory has {}",
            traj.edges
        ));
    }
    let t = traj.len();
    let series: [(&str, usize, usize); 8] = [
        ("pose", traj.pose.len(), n * 3),
        ("estimate", traj.estimate.len(), n * 2),
        ("measured", traj.measured.len(), n * 2),
        ("e_tilde", traj.e_tilde.len(), n * 2),
        ("gains", traj.gains.len(), m),
        ("cost", traj.cost.len(), n),
        ("active", traj.active.len(), m),
        ("lyapunov", traj.lyapunov.len(), 1),
    ];
    for (name, len, per_row) in series {
        if len != t * per_row {
            return Err(format!(
                "series `{name}`: expected {t} rows of {per_row} values ({}), found {len} values",
                t * per_row
            ));
        }
    }
    Ok(())
}

/// Encodes one row of one channel into the buffer.
type RowEncoder<'a> = fn(&Layout<'a>, usize, u64, &mut Vec<u8>) -> serde_json::Result<()>;

/// Everything the row encoders need, with the field names computed once.
struct Layout<'a> {
    traj: &'a Trajectory,
    fov: Fov,
    edges: &'a [Edge],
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
}

/// Serialises `(self.0)()` as a JSON array without collecting it.
struct SeqOf<F>(F);

impl<F, I> Serialize for SeqOf<F>
where
    F: Fn() -> I,
    I: Iterator,
    I::Item: Serialize,
{
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq((self.0)())
    }
}

/// Serialises `(self.0)()` (key, value pairs) as a JSON object without collecting it.
struct MapOf<F>(F);

impl<F, I, K, V> Serialize for MapOf<F>
where
    F: Fn() -> I,
    I: Iterator<Item = (K, V)>,
    K: Serialize,
    V: Serialize,
{
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map((self.0)())
    }
}

type JsonMap<'b, 'c> =
    serde_json::ser::Compound<'c, &'b mut Vec<u8>, serde_json::ser::CompactFormatter>;

/// Writes one JSON object into `buf`, its entries written by `body`.
fn encode_map(
    buf: &mut Vec<u8>,
    body: impl FnOnce(&mut JsonMap<'_, '_>) -> serde_json::Result<()>,
) -> serde_json::Result<()> {
    let mut ser = serde_json::Serializer::new(buf);
    let mut map = ser.serialize_map(None)?;
    body(&mut map)?;
    SerializeMap::end(map)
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
        let mut seq = s.serialize_seq(Some(n + 1))?;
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
        seq.end()
    }
}

impl<'a> Layout<'a> {
    fn new(traj: &'a Trajectory, fov: Fov, edges: &'a [Edge], leader: Vec<bool>) -> Self {
        let n = traj.robots;
        let numbers: Vec<String> = (1..=n).map(|i| i.to_string()).collect();
        Self {
            traj,
            fov,
            edges,
            leader,
            entity_ids: (1..=n).map(|i| format!("robot{i}")).collect(),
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
            numbers,
        }
    }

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

    fn encode_scene(&self, r: usize, t_ns: u64, buf: &mut Vec<u8>) -> serde_json::Result<()> {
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

    fn encode_estimates(&self, r: usize, _: u64, buf: &mut Vec<u8>) -> serde_json::Result<()> {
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

    fn encode_gains(&self, r: usize, _: u64, buf: &mut Vec<u8>) -> serde_json::Result<()> {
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

    fn encode_costs(&self, r: usize, _: u64, buf: &mut Vec<u8>) -> serde_json::Result<()> {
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

    fn encode_residuals(&self, r: usize, _: u64, buf: &mut Vec<u8>) -> serde_json::Result<()> {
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

    fn encode_lyapunov(&self, r: usize, _: u64, buf: &mut Vec<u8>) -> serde_json::Result<()> {
        encode_map(buf, |m| {
            m.serialize_entry("t", &self.t(r))?;
            m.serialize_entry("V", &self.traj.lyapunov[r])
        })
    }
}
