//! The live view: a run served to the Foxglove app over the Foxglove WebSocket protocol while it
//! simulates, on the channels, schemas and messages of the MCAP log (the same encoders).
//!
//! [`LiveSink`] is a [`RowSink`]: it listens on [`LIVE_HOST`] (`127.0.0.1`) at the port of its
//! [`LiveOptions`], advertises the row channels and `/summary` (`/scene` with the
//! `foxglove.SceneUpdate` jsonschema, the others schemaless JSON; message encoding `json`), and
//! sends each recorded row to the clients subscribed to its channels, at
//! `log_time = 1 s + t` as in the log. The server has the protocol's `time` capability: it
//! broadcasts the simulated time of every row it sends, so the app's clock follows the run.
//!
//! - Nothing is encoded for a channel nobody subscribed to, so an unwatched live view costs
//!   almost nothing.
//! - At most [`LiveOptions::rate_hz`] rows per wall-clock second are sent; a row held back by
//!   that limit is sent at the end if nothing newer was, so a viewer always sees the final state.
//! - With [`LiveOptions::realtime`] the sink paces the run: a row at simulated time t is not
//!   let through before t seconds of wall clock since the first one. A run that falls more than
//!   half a second behind the wall clock (a large swarm, a paused caller) does not race to catch
//!   up: the pacing starts again from where it is.
//! - Viewers see the run from the moment they subscribe (the protocol has no history);
//!   [`LiveSink::wait_for_subscriber`] lets a caller hold the run at t = 0 until one has.
//! - Each client has a queue of 1024 messages; a client too slow for the stream loses the
//!   oldest ones, never the run.

use super::foxglove::Keys;
use super::{SCENE_UPDATE_SCHEMA, TOPIC_SUMMARY, keys_of, log_time_ns, row_encoders};
use crate::interrupt::Interrupt;
use crate::run::{RowSink, SinkError, Summary, Trajectory};
use crate::scenario::Built;
use ::foxglove::websocket::Capability;
use ::foxglove::{
    Context, FoxgloveError, PartialMetadata, RawChannel, Schema, WebSocketServerHandle,
};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The address the live view listens on: the local machine only.
pub const LIVE_HOST: &str = "127.0.0.1";

/// How far (s) a paced run may fall behind the wall clock before the pacing restarts from there.
const MAX_LAG_S: f64 = 0.5;
/// The longest sleep while pacing or waiting: how soon an interrupt is seen.
const POLL: Duration = Duration::from_millis(20);
/// How long [`LiveSink::shutdown`] waits for the server's tasks to end.
const SHUTDOWN_WAIT: Duration = Duration::from_secs(2);

/// Options of a [`LiveSink`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveOptions {
    /// TCP port on [`LIVE_HOST`]; 0 picks a free one ([`LiveSink::port`] tells which).
    pub port: u16,
    /// Pace simulated time to the wall clock (one simulated second per second); otherwise the
    /// run goes as fast as it can.
    pub realtime: bool,
    /// At most this many rows per wall-clock second are sent (Hz); 0 sends every recorded row.
    pub rate_hz: f64,
}

impl Default for LiveOptions {
    /// Port 8765 (the Foxglove app's default), as fast as possible, at most 30 rows per second.
    fn default() -> Self {
        Self {
            port: 8765,
            realtime: false,
            rate_hz: 30.0,
        }
    }
}

/// Why a live view could not start or send.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The port could not be listened on (in use, or not allowed).
    #[error("cannot listen on {host}:{port}: {cause}")]
    Bind {
        /// [`LIVE_HOST`].
        host: &'static str,
        /// The port asked for.
        port: u16,
        /// Cause (printed in the message, not chained).
        cause: std::io::Error,
    },
    /// The rate limit is not a finite number >= 0.
    #[error("rate_hz: expected a finite number >= 0 (0: every recorded row), found {0}")]
    Rate(f64),
    /// The server or a channel could not be set up.
    #[error("cannot start the live view: {0}")]
    Start(String),
    /// A message could not be encoded as JSON.
    #[error("live view: cannot encode a {topic} message as JSON: {cause}")]
    Encode {
        /// The channel.
        topic: &'static str,
        /// Cause (printed in the message, not chained).
        cause: serde_json::Error,
    },
}

/// A run served live to the Foxglove app (see the module documentation). Dropping it stops the
/// server at once; [`LiveSink::shutdown`] lets connected viewers receive what is queued first.
pub struct LiveSink {
    /// The SDK context of this view alone (its channels are nobody else's).
    _context: Arc<Context>,
    server: Option<WebSocketServerHandle>,
    port: u16,
    /// The row channels, in [`super::ROW_TOPICS`] order.
    rows: Vec<Arc<RawChannel>>,
    summary: Arc<RawChannel>,
    keys: Keys,
    opts: LiveOptions,
    buf: Vec<u8>,
    /// The last row held back by the rate limit (empty when the last row was sent).
    held: Trajectory,
    last_sent: Option<Instant>,
    last_ns: u64,
    /// Pacing origin: wall clock and simulated time (s) of the row it started from.
    anchor: Option<(Instant, f64)>,
    interrupt: Option<Interrupt>,
    sent: u64,
}

impl std::fmt::Debug for LiveSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSink")
            .field("url", &self.url())
            .field("opts", &self.opts)
            .field("rows_sent", &self.sent)
            .finish_non_exhaustive()
    }
}

impl LiveSink {
    /// Starts the server for a run of `built` and advertises its channels.
    pub fn start(built: &Built, opts: &LiveOptions) -> Result<Self, LiveError> {
        if !(opts.rate_hz.is_finite() && opts.rate_hz >= 0.0) {
            return Err(LiveError::Rate(opts.rate_hz));
        }
        let context = Context::new();
        let channel = |topic: &str, schema: Option<Schema>| {
            context
                .channel_builder(topic)
                .message_encoding("json")
                .schema(schema)
                .build_raw()
                .map_err(|e| LiveError::Start(format!("channel {topic}: {e}")))
        };
        let mut rows = Vec::with_capacity(7);
        let topics = keys_of(built).row_topics();
        for (k, (topic, _)) in row_encoders().into_iter().take(topics).enumerate() {
            // Only the scene has a schema, as in the log.
            let schema = (k == 0).then(|| {
                Schema::new(
                    "foxglove.SceneUpdate",
                    "jsonschema",
                    SCENE_UPDATE_SCHEMA.as_bytes(),
                )
            });
            rows.push(channel(topic, schema)?);
        }
        let summary = channel(TOPIC_SUMMARY, None)?;
        let server = context
            .websocket_server()
            .name(format!("fov {}", built.name))
            .bind(LIVE_HOST, opts.port)
            .capabilities([Capability::Time])
            .start_blocking()
            .map_err(|e| match e {
                FoxgloveError::Bind(cause) => LiveError::Bind {
                    host: LIVE_HOST,
                    port: opts.port,
                    cause,
                },
                other => LiveError::Start(other.to_string()),
            })?;
        let n = built.graph.robots();
        Ok(Self {
            _context: context,
            port: server.port(),
            server: Some(server),
            rows,
            summary,
            keys: keys_of(built),
            opts: *opts,
            buf: Vec::with_capacity(16 * 1024),
            held: Trajectory::new(n, built.graph.edge_count()),
            last_sent: None,
            last_ns: super::LOG_TIME_OFFSET_NS,
            anchor: None,
            interrupt: None,
            sent: 0,
        })
    }

    /// The port listened on (the one chosen when [`LiveOptions::port`] was 0).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// `ws://127.0.0.1:PORT`, the address to open in the Foxglove app.
    pub fn url(&self) -> String {
        format!("ws://{LIVE_HOST}:{}", self.port)
    }

    /// The options it was started with.
    pub fn options(&self) -> &LiveOptions {
        &self.opts
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.as_ref().map_or(0, |s| s.client_count())
    }

    /// Rows sent so far (to at least one subscriber).
    pub fn rows_sent(&self) -> u64 {
        self.sent
    }

    /// Whether some client is subscribed to some channel.
    pub fn subscribed(&self) -> bool {
        self.rows
            .iter()
            .chain([&self.summary])
            .any(|c| c.has_sinks())
    }

    /// Pacing and waiting end early when `interrupt` is raised (the run loop then stops too).
    pub fn set_interrupt(&mut self, interrupt: Option<Interrupt>) {
        self.interrupt = interrupt;
    }

    fn interrupted(&self) -> bool {
        self.interrupt
            .as_ref()
            .is_some_and(|i| i.requested().is_some())
    }

    /// Waits until a client subscribes to a channel, the interrupt of
    /// [`LiveSink::set_interrupt`] is raised or `timeout` (if any) passes; returns whether a
    /// client subscribed.
    pub fn wait_for_subscriber(&self, timeout: Option<Duration>) -> bool {
        let start = Instant::now();
        loop {
            if self.subscribed() {
                return true;
            }
            if self.interrupted() || timeout.is_some_and(|t| start.elapsed() >= t) {
                return false;
            }
            std::thread::sleep(POLL);
        }
    }

    /// Tells the clients that a new run starts (they drop what they have), e.g. after a reset to
    /// t = 0, and restarts the pacing and the rate limit.
    pub fn new_session(&mut self) {
        if let Some(s) = &self.server {
            s.clear_session(None);
        }
        self.anchor = None;
        self.last_sent = None;
        self.held.clear();
    }

    /// Keeps serving for up to `grace` while a client is connected (so that it receives what is
    /// queued, and keeps the final state on screen a little longer), unless the interrupt is
    /// raised; then stops the server, waiting at most 2 s for it. Without a connected client it
    /// stops at once.
    pub fn shutdown(&mut self, grace: Duration) {
        let start = Instant::now();
        while self.clients() > 0 && start.elapsed() < grace && !self.interrupted() {
            std::thread::sleep(POLL.min(grace.saturating_sub(start.elapsed())));
        }
        self.stop();
    }

    fn stop(&mut self) {
        let Some(server) = self.server.take() else {
            return;
        };
        let handle = server.stop();
        let (tx, rx) = std::sync::mpsc::channel();
        let waiter = std::thread::Builder::new()
            .name("fov-live-stop".into())
            .spawn(move || {
                handle.wait_blocking();
                let _ = tx.send(());
            });
        if waiter.is_ok() {
            // Bounded: a stuck client must not hold the process.
            let _ = rx.recv_timeout(SHUTDOWN_WAIT);
        }
    }

    /// Sleeps until simulated time `t_s` is due on the wall clock.
    fn pace(&mut self, t_s: f64) {
        let now = Instant::now();
        let target = match self.anchor {
            Some((wall0, t0)) if t_s >= t0 => Duration::try_from_secs_f64(t_s - t0)
                .ok()
                .and_then(|d| wall0.checked_add(d)),
            _ => None,
        };
        let Some(target) = target else {
            self.anchor = Some((now, t_s));
            return;
        };
        if target <= now {
            if (now - target).as_secs_f64() > MAX_LAG_S {
                self.anchor = Some((now, t_s));
            }
            return;
        }
        while !self.interrupted() {
            let now = Instant::now();
            if now >= target {
                break;
            }
            std::thread::sleep(POLL.min(target - now));
        }
    }

    /// Sends row `r` of `rows` on every subscribed row channel.
    fn send(&mut self, rows: &Trajectory, r: usize) -> Result<(), LiveError> {
        let layout = self.keys.over(rows);
        let t_ns = log_time_ns(rows.t_s[r]);
        for (channel, (topic, encode)) in self.rows.iter().zip(row_encoders()) {
            if !channel.has_sinks() {
                continue;
            }
            self.buf.clear();
            encode(&layout, r, t_ns, &mut self.buf)
                .map_err(|cause| LiveError::Encode { topic, cause })?;
            channel.log_with_meta(&self.buf, PartialMetadata::with_log_time(t_ns));
        }
        if let Some(s) = &self.server {
            s.broadcast_time(t_ns);
        }
        self.last_ns = t_ns;
        self.sent += 1;
        Ok(())
    }

    fn write_rows(&mut self, rows: &Trajectory) -> Result<(), LiveError> {
        for r in 0..rows.len() {
            if self.opts.realtime {
                self.pace(rows.t_s[r]);
            }
            if !self.subscribed() {
                self.held.clear();
                continue;
            }
            let now = Instant::now();
            let due = match self.last_sent {
                None => true,
                Some(last) => {
                    self.opts.rate_hz <= 0.0
                        || (now - last).as_secs_f64() * self.opts.rate_hz >= 1.0
                }
            };
            self.held.clear();
            if due {
                self.send(rows, r)?;
                self.last_sent = Some(now);
            } else {
                self.held.push_row_of(rows, r);
            }
        }
        Ok(())
    }

    /// Sends the row held back by the rate limit, if any, then the summary on `/summary`.
    fn close(&mut self, summary: &Summary) -> Result<(), LiveError> {
        if !self.held.is_empty() {
            let held = std::mem::take(&mut self.held);
            let sent = self.send(&held, 0);
            self.held = held;
            self.held.clear();
            sent?;
        }
        if self.summary.has_sinks() {
            let json = serde_json::to_vec(summary).map_err(|cause| LiveError::Encode {
                topic: TOPIC_SUMMARY,
                cause,
            })?;
            self.summary
                .log_with_meta(&json, PartialMetadata::with_log_time(self.last_ns));
        }
        Ok(())
    }
}

impl RowSink for LiveSink {
    fn row(&mut self, row: &Trajectory) -> Result<(), SinkError> {
        Ok(self.write_rows(row)?)
    }

    /// Sends the last row and the summary; the server keeps serving until
    /// [`LiveSink::shutdown`] or the drop.
    fn finish(&mut self, summary: &Summary) -> Result<(), SinkError> {
        Ok(self.close(summary)?)
    }
}

impl Drop for LiveSink {
    fn drop(&mut self) {
        self.stop();
    }
}
