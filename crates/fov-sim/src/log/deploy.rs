//! The MCAP log of a real-time deployment (`fov deploy --realtime --out`, `fov world
//! --realtime --out`; docs/deploy.md, "The real-time log"): what the world process holds,
//! written as the run goes, in the container, metadata, encoding and time base of `fov run`'s
//! log ([`super`]).
//!
//! In real time the world holds the true poses, the measurements it sends and the commands it
//! integrates, not the robots' estimates, gains, costs or V: the log has `fov run`'s `/scene`
//! (same schema) and `/summary` topics, and topics of its own under `/deploy/`. With S steps
//! taken, `/deploy/poses` has S + 1 messages (t = 0, Δt, ..., SΔt: the CSV's rows), and
//! `/scene`, `/deploy/measurements`, `/deploy/edges` and `/deploy/commands` one per step k at
//! $t_k = k\,\Delta t$ (the state at the step's start, what the world sent, what it integrated
//! over the step); `/deploy/events` one per event; `/summary` one at the last pose's time.

use super::foxglove::Keys;
use super::{
    LogError, LogOptions, McapStats, McapWriter, SCENE_UPDATE_SCHEMA, TOPIC_SCENE, TOPIC_SUMMARY,
    keys_of, log_time_ns, open_writer,
};
use crate::deploy::{Integrated, Tick, WorldRun};
use crate::run::Trajectory;
use crate::scenario::Built;
use fov_core::Edge;
use fov_core::geometry::{Fov, heading};
use mcap::McapError;
use mcap::records::{MessageHeader, Metadata};
use nalgebra::Vector2;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Topic of the true poses after every step (schemaless JSON).
pub const TOPIC_DEPLOY_POSES: &str = "/deploy/poses";
/// Topic of the measurements the world sent at every step (schemaless JSON).
pub const TOPIC_DEPLOY_MEASUREMENTS: &str = "/deploy/measurements";
/// Topic of the desired edges' FOV test at the true poses at every step (schemaless JSON).
pub const TOPIC_DEPLOY_EDGES: &str = "/deploy/edges";
/// Topic of the commands the world integrated, and the robots it held, at every step
/// (schemaless JSON).
pub const TOPIC_DEPLOY_COMMANDS: &str = "/deploy/commands";
/// Topic of the `silent` alarms, the robots' processes lost and the detectors' alarms
/// (schemaless JSON).
pub const TOPIC_DEPLOY_EVENTS: &str = "/deploy/events";
/// Every topic of the real-time log, in the order the channels are declared.
pub const DEPLOY_TOPICS: [&str; 7] = [
    TOPIC_SCENE,
    TOPIC_DEPLOY_POSES,
    TOPIC_DEPLOY_MEASUREMENTS,
    TOPIC_DEPLOY_EDGES,
    TOPIC_DEPLOY_COMMANDS,
    TOPIC_DEPLOY_EVENTS,
    TOPIC_SUMMARY,
];

/// The real-time log, written step by step into a temporary file beside the target that
/// [`DeployLog::close`] finishes and renames over it (as [`super::McapSink`]).
pub struct DeployLog {
    path: PathBuf,
    writer: Option<McapWriter>,
    pending: Option<crate::output::Pending>,
    /// Channel ids in [`DEPLOY_TOPICS`] order.
    channels: [u16; 7],
    /// Messages written per channel (their sequence numbers).
    sequence: [u32; 7],
    keys: Keys,
    fov: Fov,
    edges: Vec<Edge>,
    /// `1-2`, ...
    edge_labels: Vec<String>,
    /// `d_1_2`, ...
    side_keys: Vec<String>,
    /// `x1`, `y1`, `th1`, ...
    pose_keys: Vec<[String; 3]>,
    /// `age1`, ...
    age_keys: Vec<String>,
    /// The one row `/scene` is encoded from.
    row: Trajectory,
    /// The poses at the start of the next step (the last written to `/deploy/poses`).
    poses: Vec<f64>,
    t_s: f64,
    dt_s: f64,
    /// Silences, lost robots and the detectors' alarms of the run already written to
    /// `/deploy/events`.
    silences_written: usize,
    lost_written: usize,
    alarms_written: usize,
    /// The scenario's graph (the alarms' records name its edges).
    graph: fov_core::DiGraph,
    buf: Vec<u8>,
    flush_interval: Option<std::time::Duration>,
    last_flush: std::time::Instant,
}

impl DeployLog {
    /// Creates the temporary file beside `path`, writes the header, `fov run`'s metadata
    /// records and a `deploy` record (`deploy` holds the pairs given, such as the mode), the
    /// channels, and the poses at t = 0.
    pub fn create(
        path: &Path,
        built: &Built,
        opts: &LogOptions,
        deploy: &[(&str, String)],
    ) -> Result<Self, LogError> {
        let (mut writer, pending) = open_writer(path, built, opts)?;
        let mcap_err = |cause: McapError| LogError::Mcap {
            path: path.to_path_buf(),
            cause,
        };
        writer
            .write_metadata(&Metadata {
                name: "deploy".into(),
                metadata: deploy
                    .iter()
                    .map(|(k, v)| (k.to_string(), v.clone()))
                    .collect(),
            })
            .map_err(mcap_err)?;
        let none = BTreeMap::new();
        let scene = writer
            .add_schema(
                "foxglove.SceneUpdate",
                "jsonschema",
                SCENE_UPDATE_SCHEMA.as_bytes(),
            )
            .map_err(mcap_err)?;
        let mut channels = [0u16; 7];
        for (c, topic) in channels.iter_mut().zip(DEPLOY_TOPICS) {
            let schema = if topic == TOPIC_SCENE { scene } else { 0 };
            *c = writer
                .add_channel(schema, topic, "json", &none)
                .map_err(mcap_err)?;
        }
        let g = &built.graph;
        let n = g.robots();
        let label = |e: &Edge, sep: &str| format!("{}{sep}{}", e.tail + 1, e.head + 1);
        let mut log = Self {
            path: path.to_path_buf(),
            writer: Some(writer),
            pending: Some(pending),
            channels,
            sequence: [0; 7],
            keys: keys_of(built),
            fov: built.config.potentials.fov,
            edges: g.edges().to_vec(),
            edge_labels: g.edges().iter().map(|e| label(e, "-")).collect(),
            side_keys: g
                .edges()
                .iter()
                .map(|e| format!("d_{}", label(e, "_")))
                .collect(),
            pose_keys: (1..=n)
                .map(|i| [format!("x{i}"), format!("y{i}"), format!("th{i}")])
                .collect(),
            age_keys: (1..=n).map(|i| format!("age{i}")).collect(),
            row: Trajectory::new(n, g.edge_count()),
            poses: built.poses.iter().flat_map(|p| [p.x, p.y, p.z]).collect(),
            t_s: 0.0,
            dt_s: built.config.dt_s,
            silences_written: 0,
            lost_written: 0,
            alarms_written: 0,
            graph: g.clone(),
            buf: Vec::with_capacity(16 * 1024),
            flush_interval: opts.flush_interval,
            last_flush: std::time::Instant::now(),
        };
        log.write_poses()?;
        Ok(log)
    }

    fn encode_err(&self, topic: &'static str, cause: serde_json::Error) -> LogError {
        LogError::Encode {
            path: self.path.clone(),
            topic,
            cause,
        }
    }

    /// Writes `self.buf` on channel `k` at simulated time `t_s`.
    fn put(&mut self, k: usize, t_s: f64) -> Result<(), LogError> {
        let Some(writer) = self.writer.as_mut() else {
            return Err(LogError::Closed {
                path: self.path.clone(),
            });
        };
        let t_ns = log_time_ns(t_s);
        let header = MessageHeader {
            channel_id: self.channels[k],
            sequence: self.sequence[k],
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.sequence[k] = self.sequence[k].saturating_add(1);
        writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(|cause| LogError::Mcap {
                path: self.path.clone(),
                cause,
            })
    }

    /// Encodes `value` into the buffer and writes it on channel `k` at `t_s`.
    fn put_json(&mut self, k: usize, t_s: f64, value: &impl Serialize) -> Result<(), LogError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value)
            .map_err(|e| self.encode_err(DEPLOY_TOPICS[k], e))?;
        self.put(k, t_s)
    }

    /// `/deploy/poses` of the poses held (at `self.t_s`).
    fn write_poses(&mut self) -> Result<(), LogError> {
        let n = self.pose_keys.len();
        let mut m = serde_json::Map::new();
        m.insert("t".into(), self.t_s.into());
        let rows: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                [
                    self.poses[3 * i],
                    self.poses[3 * i + 1],
                    self.poses[3 * i + 2],
                ]
            })
            .collect();
        m.insert(
            "pose".into(),
            serde_json::to_value(&rows).unwrap_or_default(),
        );
        for (i, keys) in self.pose_keys.iter().enumerate() {
            for (c, key) in keys.iter().enumerate() {
                m.insert(key.clone(), self.poses[3 * i + c].into());
            }
        }
        self.put_json(1, self.t_s, &m)
    }

    /// The side distances (m) of the head of every desired edge to its tail's FOV at the poses
    /// held: all positive when the head is strictly inside.
    fn side_distances(&self) -> Vec<f64> {
        let x = &self.poses;
        self.edges
            .iter()
            .map(|e| {
                let (i, j) = (e.tail, e.head);
                let p_i = Vector2::new(x[3 * i], x[3 * i + 1]);
                let p_j = Vector2::new(x[3 * j], x[3 * j + 1]);
                let d = self
                    .fov
                    .side_distances_at_heading(&p_i, heading(x[3 * i + 2]), &p_j);
                d[0].min(d[1]).min(d[2])
            })
            .collect()
    }

    /// The messages of step `tick.step` (the world's poses now at its end): `/scene`,
    /// `/deploy/measurements`, `/deploy/edges` and `/deploy/commands` at $t_k$, the events
    /// filed since the last step, and `/deploy/poses` at $t_{k+1}$.
    pub fn step(&mut self, poses: &[f64], tick: &Tick, run: &WorldRun) -> Result<(), LogError> {
        let t = self.t_s;
        let side = self.side_distances();
        let inside: Vec<bool> = side.iter().map(|&d| d > 0.0).collect();
        // The scene: the true poses at t_k, the translucent sphere at the measurement p̂ the
        // world sent, the edges whose head is strictly inside the tail's FOV as acting.
        let (n, m) = (self.pose_keys.len(), self.edges.len());
        let r = &mut self.row;
        r.clear();
        r.t_s.push(t);
        r.pose.extend_from_slice(&self.poses);
        for i in 0..n {
            let p = tick
                .measured_m
                .get(i)
                .copied()
                .unwrap_or_else(Vector2::zeros);
            r.estimate.extend_from_slice(&[p.x, p.y]);
            r.measured.extend_from_slice(&[p.x, p.y]);
        }
        r.e_tilde.resize(2 * n, 0.0);
        r.gains.resize(m, 0.0);
        r.cost.resize(n, 0.0);
        r.active.extend_from_slice(&inside);
        r.lyapunov.push(0.0);
        self.buf.clear();
        let layout = self.keys.over(&self.row);
        let scene = layout.encode_scene(0, log_time_ns(t), &mut self.buf);
        scene.map_err(|e| self.encode_err(TOPIC_SCENE, e))?;
        self.put(0, t)?;
        self.write_measurements(tick)?;
        let mut e = serde_json::Map::new();
        e.insert("t".into(), t.into());
        e.insert("step".into(), tick.step.into());
        let by_edge = |v: &dyn Fn(usize) -> serde_json::Value| -> serde_json::Value {
            (0..m)
                .map(|k| (self.edge_labels[k].clone(), v(k)))
                .collect::<serde_json::Map<_, _>>()
                .into()
        };
        e.insert("inside".into(), by_edge(&|k| inside[k].into()));
        e.insert("side_m".into(), by_edge(&|k| side[k].into()));
        e.insert(
            "inside_count".into(),
            inside.iter().filter(|&&b| b).count().into(),
        );
        for (key, d) in self.side_keys.iter().zip(&side) {
            e.insert(key.clone(), (*d).into());
        }
        self.put_json(3, t, &e)?;
        self.write_commands(tick)?;
        self.write_events(run, t + self.dt_s)?;
        self.poses.clear();
        self.poses.extend_from_slice(poses);
        self.t_s = (tick.step + 1) as f64 * self.dt_s;
        self.write_poses()?;
        self.flush_if_due()
    }

    /// `/deploy/measurements` of the step.
    fn write_measurements(&mut self, tick: &Tick) -> Result<(), LogError> {
        let pair = |v: &Vector2<f64>| [v.x, v.y];
        let mut m = serde_json::Map::new();
        m.insert("t".into(), self.t_s.into());
        m.insert("step".into(), tick.step.into());
        let to = |v: Vec<[f64; 2]>| serde_json::to_value(v).unwrap_or_default();
        m.insert(
            "position_m".into(),
            to(tick.measured_m.iter().map(pair).collect()),
        );
        m.insert(
            "actuator_offset_mps".into(),
            to(tick.actuator_offset_mps.iter().map(pair).collect()),
        );
        if !tick.camera_m.is_empty() {
            // Each robot's readings are its out-edges' in edge order: by edge, in edge order.
            let mut next = vec![0usize; tick.camera_m.len()];
            let mut cam = serde_json::Map::new();
            for (k, e) in self.edges.iter().enumerate() {
                let z = tick
                    .camera_m
                    .get(e.tail)
                    .and_then(|zs| zs.get(next[e.tail]));
                next[e.tail] += 1;
                let z = z.copied().flatten().map(|z| pair(&z));
                cam.insert(
                    self.edge_labels[k].clone(),
                    serde_json::to_value(z).unwrap_or_default(),
                );
            }
            m.insert("camera_m".into(), cam.into());
        }
        self.put_json(2, self.t_s, &m)
    }

    /// `/deploy/commands` of the step.
    fn write_commands(&mut self, tick: &Tick) -> Result<(), LogError> {
        #[derive(Serialize)]
        struct Robot {
            robot: usize,
            held: Option<&'static str>,
            answered_step: Option<u64>,
            age_s: Option<f64>,
            velocity_mps: Option<[f64; 2]>,
            yaw_rate_rps: Option<f64>,
            observer_drive_mps: Option<[f64; 2]>,
        }
        let robots: Vec<Robot> = tick
            .integrated
            .iter()
            .enumerate()
            .map(|(i, g)| {
                let held = |why| Robot {
                    robot: i + 1,
                    held: Some(why),
                    answered_step: None,
                    age_s: None,
                    velocity_mps: None,
                    yaw_rate_rps: None,
                    observer_drive_mps: None,
                };
                match g {
                    Integrated::Command { command: c, age_s } => Robot {
                        robot: i + 1,
                        held: None,
                        answered_step: Some(c.step),
                        age_s: Some(*age_s),
                        velocity_mps: Some([c.velocity_mps.x, c.velocity_mps.y]),
                        yaw_rate_rps: Some(c.yaw_rate_rps),
                        observer_drive_mps: c.observer_drive_mps.map(|w| [w.x, w.y]),
                    },
                    Integrated::HeldNoCommand => held("no command"),
                    Integrated::HeldLost => held("lost"),
                    Integrated::HeldStale => held("stale"),
                }
            })
            .collect();
        let mut m = serde_json::Map::new();
        m.insert("t".into(), self.t_s.into());
        m.insert("step".into(), tick.step.into());
        let held: Vec<usize> = robots
            .iter()
            .filter(|r| r.held.is_some())
            .map(|r| r.robot)
            .collect();
        m.insert("held".into(), held.into());
        let ages = robots.iter().filter_map(|r| r.age_s);
        m.insert("age_max_s".into(), ages.fold(None, max_of).into());
        for (key, r) in self.age_keys.iter().zip(&robots) {
            m.insert(key.clone(), r.age_s.into());
        }
        m.insert(
            "robots".into(),
            serde_json::to_value(&robots).unwrap_or_default(),
        );
        self.put_json(4, self.t_s, &m)
    }

    /// `/deploy/events` of the silences and lost robots of `run` not yet written; a lost
    /// robot at `t_lost_s` (the world learns of it between steps).
    fn write_events(&mut self, run: &WorldRun, t_lost_s: f64) -> Result<(), LogError> {
        #[derive(Serialize)]
        struct Event<'a> {
            t: f64,
            kind: &'static str,
            robot: usize,
            by: Option<usize>,
            cause: Option<&'a str>,
            silent_for_s: Option<f64>,
        }
        for s in run
            .silences
            .get(self.silences_written..)
            .unwrap_or_default()
        {
            let ev = Event {
                t: s.t_s,
                kind: if s.back { "silent_end" } else { "silent" },
                robot: s.robot + 1,
                by: Some(s.by + 1),
                cause: Some(s.cause),
                silent_for_s: Some(s.silent_for_s),
            };
            self.put_json(5, s.t_s, &ev)?;
        }
        self.silences_written = run.silences.len();
        for &i in run.lost.get(self.lost_written..).unwrap_or_default() {
            let ev = Event {
                t: t_lost_s,
                kind: "lost",
                robot: i + 1,
                by: None,
                cause: None,
                silent_for_s: None,
            };
            self.put_json(5, t_lost_s, &ev)?;
        }
        self.lost_written = run.lost.len();
        // The detectors' alarms, as the robots raised them (the summary's records).
        #[derive(Serialize)]
        struct AlarmEvent<'a> {
            t: f64,
            kind: &'static str,
            robot: usize,
            alarm: &'a crate::detect::AlarmRecord,
        }
        let new_alarms = run.detected.get(self.alarms_written..).unwrap_or_default();
        for rec in crate::detect::records_in(new_alarms, &self.graph) {
            let ev = AlarmEvent {
                t: rec.t_s,
                kind: "alarm",
                robot: rec.robot,
                alarm: &rec,
            };
            self.put_json(5, rec.t_s, &ev)?;
        }
        self.alarms_written = run.detected.len();
        Ok(())
    }

    fn flush_if_due(&mut self) -> Result<(), LogError> {
        if self
            .flush_interval
            .is_some_and(|every| self.last_flush.elapsed() >= every)
        {
            self.last_flush = std::time::Instant::now();
            if let Some(Err(cause)) = self.writer.as_mut().map(McapWriter::flush) {
                return Err(LogError::Mcap {
                    path: self.path.clone(),
                    cause,
                });
            }
        }
        Ok(())
    }

    /// Writes the events of `run` not yet written (those the world filed after its last
    /// step), the `/summary` message (`summary`, the `--json` object), the summary section
    /// and the footer; syncs the file and renames it over the target.
    pub fn close(
        &mut self,
        run: &WorldRun,
        summary: &impl Serialize,
    ) -> Result<McapStats, LogError> {
        self.write_events(run, self.t_s)?;
        self.put_json(6, self.t_s, summary)?;
        let Some(mut writer) = self.writer.take() else {
            return Err(LogError::Closed {
                path: self.path.clone(),
            });
        };
        let mcap_err = |cause| LogError::Mcap {
            path: self.path.clone(),
            cause,
        };
        let stats = writer.finish().map_err(mcap_err)?;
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
        Ok(McapStats {
            messages: stats.stats.map_or(0, |s| s.message_count),
            path: self.path.clone(),
        })
    }
}

fn max_of(acc: Option<f64>, v: f64) -> Option<f64> {
    Some(acc.map_or(v, |a| a.max(v)))
}
