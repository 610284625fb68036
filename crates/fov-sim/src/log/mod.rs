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
//! | `/detector` | with a `[detector]` only: `t`, `standing` (`[{robot, kind}]`), `alarms` (raised since the previous row, as in the summary's `alarms`), `count`, per robot I the scalar `aI` (flags: 1 sensor, 2 actuator, 4 camera), and with a `[reaction]` `reactions` (`[{robot, edge, kind}]` standing at the row, as in the summary's `reactions`); the scene then has an entity `alarms` (a red halo and the kind over every robot with a standing alarm) |
//! | `/summary` | one message at the last row's time: the `fov run --json` object |
//!
//! Robots are numbered 1..n and edges written `i-j`, as everywhere in `fov`. Times are in
//! seconds, positions in metres; z = 0 in the scene. Non-finite numbers are written as `null`.
//!
//! Metadata records: `scenario` (`toml`: the scenario as TOML, `name`), `program` (`name` =
//! `fov`, `version`) and `seed` (`seed`: the JSON list of the noise faults' seeds in file
//! order, or `none`; scenarios have no global seed).
//!
//! [`LiveSink`] serves the same channels, schemas and messages (from the same encoders) to the
//! Foxglove app over the Foxglove WebSocket protocol while the run goes.

#[cfg(feature = "deploy")]
mod deploy;
mod encode;
mod foxglove;
mod live;
mod recover;

#[cfg(feature = "deploy")]
pub use deploy::{
    DEPLOY_TOPICS, DeployLog, TOPIC_DEPLOY_COMMANDS, TOPIC_DEPLOY_EDGES, TOPIC_DEPLOY_EVENTS,
    TOPIC_DEPLOY_MEASUREMENTS, TOPIC_DEPLOY_POSES,
};
pub use live::{LIVE_HOST, LiveError, LiveOptions, LiveSink};
pub(crate) use recover::describe_start;
pub use recover::{McapRecovery, RecoverError, recover_mcap};

use self::foxglove::{Keys, Layout, RowEncoder};
use crate::run::{RowSink, RunResult, SinkError, Summary, Trajectory};
use crate::scenario::Built;
use crate::scenario::Scenario;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, McapError, WriteOptions, Writer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The `jsonschema` of the `/scene` channel, titled `foxglove.SceneUpdate`.
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("../../schemas/SceneUpdate.json");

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
/// Topic of the detector's alarms, with a detector only (schemaless JSON).
pub const TOPIC_DETECTOR: &str = "/detector";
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
    /// callers inside a worker pool want.
    pub compression_threads: u32,
    /// Target uncompressed chunk size (bytes).
    pub chunk_size: u64,
    /// Finish the current chunk and hand it to the operating system at the first row after
    /// this much wall-clock time (default [`crate::output::FLUSH_INTERVAL`], 1 s; `None`: only
    /// at `chunk_size`). A run killed by SIGKILL loses at most the chunk being written: the
    /// last `chunk_size` bytes or this much time, whichever is less. Only where chunks end
    /// depends on it, not what the log holds. The default reads `FOV_LOG_FLUSH_S` (seconds;
    /// `0`: chunks end only at `chunk_size`, so that the log's bytes, not only its records, are
    /// the same on every machine).
    pub flush_interval: Option<std::time::Duration>,
}

/// The default [`LogOptions::flush_interval`]: `FOV_LOG_FLUSH_S` seconds when it is set to a
/// finite number ≥ 0 (0: none), else [`crate::output::FLUSH_INTERVAL`].
pub fn default_flush_interval() -> Option<std::time::Duration> {
    match std::env::var("FOV_LOG_FLUSH_S")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
    {
        Some(0.0) => None,
        Some(s) if s.is_finite() && s > 0.0 => std::time::Duration::try_from_secs_f64(s).ok(),
        _ => Some(crate::output::FLUSH_INTERVAL),
    }
}

impl Default for LogOptions {
    fn default() -> Self {
        Self {
            compression_threads: 0,
            chunk_size: 1 << 20,
            flush_interval: default_flush_interval(),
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
    #[error("{}: cannot create the MCAP log: {cause}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// Cause (printed in the message, not chained).
        cause: std::io::Error,
    },
    /// Writing or closing the file failed.
    #[error("{}: cannot write the MCAP log: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause (printed in the message, not chained).
        cause: std::io::Error,
    },
    /// The MCAP writer failed (usually an I/O error underneath).
    #[error("{}: cannot write the MCAP log: {cause}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Cause (printed in the message, not chained).
        cause: McapError,
    },
    /// A message could not be encoded as JSON.
    #[error("{}: cannot encode a {topic} message as JSON: {cause}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// The channel.
        topic: &'static str,
        /// Cause (printed in the message, not chained).
        cause: serde_json::Error,
    },
    /// The log was already closed.
    #[error("{}: the MCAP log is already closed", path.display())]
    Closed {
        /// The file.
        path: PathBuf,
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

/// Writes the MCAP log of `result`, a finished run of `built` kept in memory, to `path` with
/// [`LogOptions::default`]. See the module documentation for the channels and metadata. The
/// file is written beside `path` and renamed over it only when complete.
pub fn write_mcap(path: &Path, built: &Built, result: &RunResult) -> Result<McapStats, LogError> {
    write_mcap_with(path, built, result, &LogOptions::default())
}

/// [`write_mcap`] with explicit options.
pub fn write_mcap_with(
    path: &Path,
    built: &Built,
    result: &RunResult,
    opts: &LogOptions,
) -> Result<McapStats, LogError> {
    let traj = &result.trajectory;
    check_shapes(traj, built.graph.robots(), built.graph.edge_count()).map_err(|what| {
        LogError::Mismatch {
            path: path.to_path_buf(),
            name: built.name.clone(),
            what,
        }
    })?;
    let mut sink = McapSink::create(path, built, opts)?;
    let mut row = Trajectory::new(traj.robots, traj.edges);
    for r in 0..traj.len() {
        row.clear();
        row.push_row_of(traj, r);
        sink.write_row(&row)?;
    }
    sink.close(&result.summary)
}

/// An MCAP log written while the run goes: a [`RowSink`] that encodes each row as it comes
/// (zstd chunks of `chunk_size` bytes, so memory stays bounded), into a temporary file beside
/// the target that [`McapSink::close`] finishes (summary message, summary section, footer),
/// syncs and renames over the target. Until then an existing file at the target is untouched;
/// after a SIGKILL the temporary file (`.<name>.<random>.part`) is readable up to its last
/// complete chunk (chunks end at `chunk_size` bytes or [`LogOptions::flush_interval`]), and
/// [`recover_mcap`] (`fov recover`) turns it into a complete, indexed log.
pub struct McapSink {
    path: PathBuf,
    writer: Option<McapWriter>,
    pending: Option<crate::output::Pending>,
    keys: Keys,
    channels: Channels,
    buf: Vec<u8>,
    rows: u64,
    last_ns: u64,
    stats: Option<McapStats>,
    flush_interval: Option<std::time::Duration>,
    last_flush: std::time::Instant,
}

impl McapSink {
    /// Creates the temporary file beside `path` and writes the header, metadata and channels.
    pub fn create(path: &Path, built: &Built, opts: &LogOptions) -> Result<Self, LogError> {
        let (mut writer, pending) = open_writer(path, built, opts)?;
        let mcap_err = |cause: McapError| LogError::Mcap {
            path: path.to_path_buf(),
            cause,
        };
        let channels =
            Channels::add(&mut writer, built.config.detector.is_some()).map_err(mcap_err)?;
        Ok(Self {
            path: path.to_path_buf(),
            writer: Some(writer),
            pending: Some(pending),
            keys: keys_of(built),
            channels,
            buf: Vec::with_capacity(16 * 1024),
            rows: 0,
            last_ns: LOG_TIME_OFFSET_NS,
            stats: None,
            flush_interval: opts.flush_interval,
            last_flush: std::time::Instant::now(),
        })
    }

    fn mcap_err(&self, cause: McapError) -> LogError {
        LogError::Mcap {
            path: self.path.clone(),
            cause,
        }
    }

    /// Encodes the rows of `rows` (usually one) on every row channel.
    pub fn write_row(&mut self, rows: &Trajectory) -> Result<(), LogError> {
        let Some(writer) = self.writer.as_mut() else {
            return Err(LogError::Closed {
                path: self.path.clone(),
            });
        };
        let layout = self.keys.over(rows);
        let ids = [
            self.channels.scene,
            self.channels.estimates,
            self.channels.gains,
            self.channels.costs,
            self.channels.residuals,
            self.channels.lyapunov,
            self.channels.detector.unwrap_or_default(),
        ];
        let encoders = row_encoders();
        let topics = self.keys.row_topics();
        for r in 0..rows.len() {
            let t_ns = log_time_ns(rows.t_s[r]);
            let seq = u32::try_from(self.rows).unwrap_or(u32::MAX);
            for (&channel_id, &(topic, encode)) in ids.iter().zip(&encoders).take(topics) {
                self.buf.clear();
                encode(&layout, r, t_ns, &mut self.buf).map_err(|cause| LogError::Encode {
                    path: self.path.clone(),
                    topic,
                    cause,
                })?;
                let header = MessageHeader {
                    channel_id,
                    sequence: seq,
                    log_time: t_ns,
                    publish_time: t_ns,
                };
                if let Err(e) = writer.write_to_known_channel(&header, &self.buf) {
                    return Err(LogError::Mcap {
                        path: self.path.clone(),
                        cause: e,
                    });
                }
            }
            self.rows += 1;
            self.last_ns = t_ns;
        }
        if self
            .flush_interval
            .is_some_and(|every| self.last_flush.elapsed() >= every)
        {
            self.last_flush = std::time::Instant::now();
            // Ends the chunk: the messages so far are on file as a complete chunk.
            if let Err(e) = writer.flush() {
                return Err(LogError::Mcap {
                    path: self.path.clone(),
                    cause: e,
                });
            }
        }
        Ok(())
    }

    /// Writes the `/summary` message, the summary section and the footer, syncs the file to
    /// disk and renames it over the target.
    pub fn close(&mut self, summary: &Summary) -> Result<McapStats, LogError> {
        let Some(mut writer) = self.writer.take() else {
            return Err(LogError::Closed {
                path: self.path.clone(),
            });
        };
        let summary_json = serde_json::to_vec(summary).map_err(|cause| LogError::Encode {
            path: self.path.clone(),
            topic: TOPIC_SUMMARY,
            cause,
        })?;
        writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: self.channels.summary,
                    sequence: 0,
                    log_time: self.last_ns,
                    publish_time: self.last_ns,
                },
                &summary_json,
            )
            .map_err(|e| self.mcap_err(e))?;
        // `finish` writes the summary section and footer; Drop would call it too but discard
        // its error.
        let stats = writer.finish().map_err(|e| self.mcap_err(e))?;
        let file = writer.into_inner().into_inner().map_err(|e| LogError::Io {
            path: self.path.clone(),
            cause: e.into_error(),
        })?;
        let pending = self
            .pending
            .take()
            .expect("the output is pending until close");
        crate::output::commit(file, pending).map_err(|cause| LogError::Io {
            path: self.path.clone(),
            cause,
        })?;
        let stats = McapStats {
            messages: stats.stats.map_or(0, |s| s.message_count),
            path: self.path.clone(),
        };
        self.stats = Some(stats.clone());
        Ok(stats)
    }

    /// What the closed log holds (`None` before [`McapSink::close`]).
    pub fn stats(&self) -> Option<&McapStats> {
        self.stats.as_ref()
    }
}

impl RowSink for McapSink {
    fn row(&mut self, row: &Trajectory) -> Result<(), SinkError> {
        Ok(self.write_row(row)?)
    }

    fn finish(&mut self, summary: &Summary) -> Result<(), SinkError> {
        self.close(summary)?;
        Ok(())
    }
}

/// The encoder of each row channel, in [`ROW_TOPICS`] order: the one table the MCAP log and the
/// live view both encode from.
/// The last entry, `/detector`, is used only by runs with a detector ([`Keys::row_topics`]).
fn row_encoders<'a>() -> [(&'static str, RowEncoder<'a>); 7] {
    [
        (TOPIC_SCENE, Layout::encode_scene),
        (TOPIC_ESTIMATES, Layout::encode_estimates),
        (TOPIC_GAINS, Layout::encode_gains),
        (TOPIC_COSTS, Layout::encode_costs),
        (TOPIC_RESIDUALS, Layout::encode_residuals),
        (TOPIC_LYAPUNOV, Layout::encode_lyapunov),
        (TOPIC_DETECTOR, Layout::encode_detector),
    ]
}

/// The encoder keys of `built`: its FOV, edges and leaders.
fn keys_of(built: &Built) -> Keys {
    let n = built.graph.robots();
    let mut leader = vec![false; n];
    for l in &built.config.leaders {
        if let Some(b) = leader.get_mut(l.robot) {
            *b = true;
        }
    }
    Keys::new(
        n,
        built.config.potentials.fov,
        built.graph.edges(),
        leader,
        built.config.detector.is_some(),
    )
}

/// `log_time` (ns) of simulated time `t_s`: 1 s + t, rounded to the nanosecond.
pub fn log_time_ns(t_s: f64) -> u64 {
    // `as` saturates: a negative or NaN time maps to the offset itself.
    LOG_TIME_OFFSET_NS.saturating_add((t_s * 1e9).round() as u64)
}

/// The seeds of the scenario's noise faults (white and Gauss–Markov, file order), as MCAP metadata text: a JSON list
/// such as `[7,9]`, or `none` when the scenario has no random fault.
pub fn seed_text(scenario: &Scenario) -> String {
    let seeds: Vec<u64> = scenario
        .faults
        .iter()
        .filter(|f| f.signal.is_noise())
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

/// The temporary file beside `path` with the MCAP header and the metadata records of `built`
/// written (every log of `fov` starts so).
fn open_writer(
    path: &Path,
    built: &Built,
    opts: &LogOptions,
) -> Result<(McapWriter, crate::output::Pending), LogError> {
    let place = crate::output::Where::Beside;
    let (file, pending) =
        crate::output::open_output(path, place).map_err(|cause| LogError::Create {
            path: path.to_path_buf(),
            cause,
        })?;
    let mcap_err = |cause: McapError| LogError::Mcap {
        path: path.to_path_buf(),
        cause,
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
    write_metadata(&mut writer, &built.scenario).map_err(mcap_err)?;
    Ok((writer, pending))
}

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
    detector: Option<u16>,
}

impl Channels {
    fn add(w: &mut McapWriter, detector: bool) -> Result<Self, McapError> {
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
        let detector = if detector {
            Some(plain(TOPIC_DETECTOR)?)
        } else {
            None
        };
        let scene = w.add_channel(scene_schema, TOPIC_SCENE, "json", &none)?;
        Ok(Self {
            scene,
            estimates,
            gains,
            costs,
            residuals,
            lyapunov,
            summary,
            detector,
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
