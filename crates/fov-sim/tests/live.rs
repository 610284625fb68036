//! `fov run --live`: a WebSocket client speaking the Foxglove protocol watches a run, and bad
//! live flags are refused naming the flag.

mod common;

use common::{fov_in, json};
use std::io::{BufRead, BufReader, Read};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// The subprotocol the Foxglove SDK's server speaks (the protocol once named
/// `foxglove.websocket.v1`).
const SUBPROTOCOL: &str = "foxglove.sdk.v1";
/// How long any single wait may take before the test gives up (a hang guard, not a timing check).
const PATIENCE: Duration = Duration::from_secs(120);

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fov-live-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `paper-nominal` cut to a 5 s horizon.
fn short_scenario(dir: &Path) -> PathBuf {
    let (code, text, err) = fov_in(dir, &["show", "paper-nominal"]);
    assert_eq!(code, 0, "{err}");
    assert!(text.contains("t_final_s = 250.0"), "{text}");
    let path = dir.join("short.toml");
    std::fs::write(&path, text.replace("t_final_s = 250.0", "t_final_s = 5.0")).unwrap();
    path
}

/// A running `fov`, killed if the test fails before it exits.
struct Fov {
    child: Child,
    stderr: Option<JoinHandle<String>>,
    port: u16,
    /// stderr up to the address line.
    head: String,
}

impl Fov {
    /// Starts `fov run SCENARIO ARGS...` in `dir` and reads the live address from its stderr.
    fn start(dir: &Path, scenario: &Path, args: &[&str]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_fov"))
            .current_dir(dir)
            .arg("run")
            .arg(scenario)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("fov starts");
        let mut reader = BufReader::new(child.stderr.take().unwrap());
        let mut head = String::new();
        let port = loop {
            let mut line = String::new();
            let read = reader.read_line(&mut line).unwrap();
            head.push_str(&line);
            if read == 0 {
                let _ = child.kill();
                panic!("fov ended without printing the live address; stderr:\n{head}");
            }
            if let Some(rest) = line.trim().strip_prefix("live: ws://127.0.0.1:") {
                break rest
                    .parse::<u16>()
                    .unwrap_or_else(|e| panic!("{line}: {e}"));
            }
        };
        assert_ne!(port, 0, "the bound port is printed, not the 0 asked for");
        let stderr = std::thread::spawn(move || drain(reader));
        Self {
            child,
            stderr: Some(stderr),
            port,
            head,
        }
    }

    /// Waits for the exit: (status, stdout, the whole stderr).
    fn wait(mut self) -> (i32, String, String) {
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            if t0.elapsed() > PATIENCE {
                let _ = self.child.kill();
                panic!("fov did not exit; stderr so far:\n{}", self.head);
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut out = String::new();
        self.child
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut out)
            .unwrap();
        let rest = self.stderr.take().unwrap().join().unwrap();
        (
            status.code().unwrap_or(-1),
            out,
            format!("{}{rest}", self.head),
        )
    }

    fn signal(&self, sig: &str) {
        let ok = Command::new("kill")
            .args([sig, &self.child.id().to_string()])
            .status()
            .unwrap()
            .success();
        assert!(ok, "kill {sig}");
    }
}

impl Drop for Fov {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

fn drain(mut r: BufReader<ChildStderr>) -> String {
    let mut s = String::new();
    let _ = r.read_to_string(&mut s);
    s
}

/// A Foxglove WebSocket client connected to `127.0.0.1:port`.
fn connect(port: u16) -> WebSocket<TcpStream> {
    let stream = TcpStream::connect(("127.0.0.1", port)).expect("the live view listens");
    stream.set_read_timeout(Some(PATIENCE)).unwrap();
    let mut request = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", SUBPROTOCOL.parse().unwrap());
    let (ws, response) = tungstenite::client(request, stream).expect("the handshake succeeds");
    assert_eq!(
        response
            .headers()
            .get("Sec-WebSocket-Protocol")
            .map(|v| v.to_str().unwrap()),
        Some(SUBPROTOCOL)
    );
    ws
}

/// Reads text messages until an `advertise` that lists `/scene`: the advertised channels.
fn advertised(ws: &mut WebSocket<TcpStream>) -> Vec<serde_json::Value> {
    loop {
        match ws.read().expect("the server speaks") {
            Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                if v["op"] == "advertise" {
                    let channels = v["channels"].as_array().unwrap().clone();
                    if channels.iter().any(|c| c["topic"] == "/scene") {
                        return channels;
                    }
                }
            }
            Message::Close(f) => panic!("closed before advertising: {f:?}"),
            _ => {}
        }
    }
}

fn channel<'a>(channels: &'a [serde_json::Value], topic: &str) -> &'a serde_json::Value {
    channels
        .iter()
        .find(|c| c["topic"] == topic)
        .unwrap_or_else(|| panic!("{topic} not advertised: {channels:?}"))
}

/// A binary message-data frame: (subscription id, log time ns, payload).
fn message_data(data: &[u8]) -> Option<(u32, u64, &[u8])> {
    if data.len() < 13 || data[0] != 1 {
        return None;
    }
    let sub = u32::from_le_bytes(data[1..5].try_into().unwrap());
    let t = u64::from_le_bytes(data[5..13].try_into().unwrap());
    Some((sub, t, &data[13..]))
}

#[test]
fn a_viewer_that_subscribes_sees_the_scene_from_t0_and_the_summary() {
    let d = scratch("view");
    let sc = short_scenario(&d);
    let fov = Fov::start(
        &d,
        &sc,
        &["--live", "--port", "0", "--no-log", "--live-wait", "--json"],
    );
    let mut ws = connect(fov.port);
    let channels = advertised(&mut ws);
    // The topics and schemas of the MCAP log.
    for topic in [
        "/scene",
        "/estimates",
        "/gains",
        "/costs",
        "/residuals",
        "/lyapunov",
        "/summary",
    ] {
        assert_eq!(channel(&channels, topic)["encoding"], "json", "{topic}");
    }
    let scene = channel(&channels, "/scene");
    assert_eq!(scene["schemaName"], "foxglove.SceneUpdate");
    assert_eq!(scene["schemaEncoding"], "jsonschema");
    let schema: serde_json::Value =
        serde_json::from_str(scene["schema"].as_str().unwrap()).unwrap();
    assert_eq!(schema["title"], "foxglove.SceneUpdate");
    assert_eq!(channel(&channels, "/gains")["schemaName"], "");
    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [
            {"id": 7, "channelId": scene["id"]},
            {"id": 8, "channelId": channel(&channels, "/summary")["id"]},
        ],
    });
    ws.send(Message::text(subscribe.to_string())).unwrap();

    // Scene updates, then the summary at the end of the run.
    let mut scenes: Vec<(u64, serde_json::Value)> = Vec::new();
    let summary = loop {
        match ws.read().expect("messages until the summary") {
            Message::Binary(b) => {
                let Some((sub, t_ns, payload)) = message_data(&b) else {
                    continue;
                };
                let v: serde_json::Value = serde_json::from_slice(payload).unwrap();
                match sub {
                    7 => scenes.push((t_ns, v)),
                    8 => break v,
                    other => panic!("a message for subscription {other}"),
                }
            }
            Message::Close(f) => panic!("closed before the summary: {f:?}"),
            _ => {}
        }
    };
    assert!(!scenes.is_empty(), "no /scene message");
    // --live-wait: the first update is the state at t = 0 (log time 1 s + t, as in the log).
    assert_eq!(scenes[0].0, 1_000_000_000);
    assert_eq!(scenes.last().unwrap().0, 6_000_000_000, "the final state");
    assert!(scenes.windows(2).all(|w| w[0].0 < w[1].0));
    for (_, v) in &scenes {
        let entities = v["entities"].as_array().expect("entities");
        // Six robots and the edges entity.
        assert_eq!(entities.len(), 7, "{v}");
        assert_eq!(entities[0]["id"], "robot1");
        assert_eq!(entities[6]["id"], "edges");
    }
    assert_eq!(summary["scenario"], "paper-nominal");
    assert_eq!(summary["t_final_s"], 5.0);
    drop(ws);

    let (code, out, err) = fov.wait();
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // stdout stays exactly one JSON object; the live lines are on stderr.
    let v = json(&out);
    assert_eq!(v["t_final_s"], 5.0);
    assert_eq!(v["steps"], 500);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn ctrl_c_while_waiting_for_a_viewer_finishes_every_output() {
    let d = scratch("sigint");
    let sc = short_scenario(&d);
    let fov = Fov::start(
        &d,
        &sc,
        &[
            "--live",
            "--live-wait",
            "--port",
            "0",
            "--out",
            "x.mcap",
            "--csv",
            "poses.csv",
        ],
    );
    // A viewer that connects but never subscribes does not start the run.
    let ws = connect(fov.port);
    fov.signal("-INT");
    let (code, out, err) = fov.wait();
    drop(ws);
    assert_eq!(code, 130, "{err}");
    assert!(err.contains("interrupted"), "{err}");
    assert!(out.contains("steps"), "{out}");
    // Both files are complete: the MCAP log with its summary section, the CSV with the t = 0 row.
    let bytes = std::fs::read(d.join("x.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .expect("summary section readable")
        .expect("the file has a summary section");
    assert!(summary.stats.unwrap().message_count >= 7);
    let csv = std::fs::read_to_string(d.join("poses.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
    assert!(csv.lines().nth(1).unwrap().starts_with("0.0,"), "{csv}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn ctrl_c_stops_a_paced_run_while_it_is_watched_and_the_log_is_complete() {
    let d = scratch("realtime");
    // The full 250 s horizon: paced to the wall clock, it is still running when interrupted.
    let sc = d.join("nominal.toml");
    let (code, text, err) = fov_in(&d, &["show", "paper-nominal"]);
    assert_eq!(code, 0, "{err}");
    std::fs::write(&sc, text).unwrap();
    let fov = Fov::start(
        &d,
        &sc,
        &[
            "--live",
            "--port",
            "0",
            "--realtime",
            "--live-wait",
            "--out",
            "x.mcap",
            "--json",
        ],
    );
    let mut ws = connect(fov.port);
    let channels = advertised(&mut ws);
    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [{"id": 1, "channelId": channel(&channels, "/lyapunov")["id"]}],
    });
    ws.send(Message::text(subscribe.to_string())).unwrap();
    let mut seen = 0;
    while seen < 3 {
        if let Message::Binary(b) = ws.read().expect("messages while the run goes")
            && let Some((1, _, payload)) = message_data(&b)
        {
            let v: serde_json::Value = serde_json::from_slice(payload).unwrap();
            assert!(v["V"].is_number(), "{v}");
            seen += 1;
        }
    }
    fov.signal("-INT");
    let (code, out, err) = fov.wait();
    drop(ws);
    assert_eq!(code, 130, "{err}");
    let v = json(&out);
    assert_eq!(v["stopped"]["reason"], "interrupted (SIGINT)");
    let t = v["t_final_s"].as_f64().unwrap();
    assert!(t > 0.0 && t < 250.0, "{t}");
    let bytes = std::fs::read(d.join("x.mcap")).unwrap();
    let mut last = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.expect("every message reads");
        if m.channel.topic == "/summary" {
            last = Some(serde_json::from_slice::<serde_json::Value>(&m.data).unwrap());
        }
    }
    assert_eq!(last.expect("a /summary message")["t_final_s"], t);
    let _ = std::fs::remove_dir_all(&d);
}

/// Exit 1, one line on stderr naming `flag`, nothing on stdout, no panic.
fn refused(dir: &Path, args: &[&str], needles: &[&str]) {
    let (code, out, err) = fov_in(dir, args);
    assert_eq!(code, 1, "{args:?}: expected exit 1, got {code}: {err}");
    assert!(out.is_empty(), "{args:?}: {out}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: expected `{n}` in: {err}");
    }
}

#[test]
fn bad_live_flags_are_refused_naming_the_flag() {
    let d = scratch("flags");
    fn run<'a>(extra: &[&'a str]) -> Vec<&'a str> {
        let mut a = vec!["run", "paper-nominal", "--no-log"];
        a.extend_from_slice(extra);
        a
    }
    refused(
        &d,
        &run(&["--live", "--port", "70000"]),
        &["--port", "65535", "70000"],
    );
    refused(&d, &run(&["--live", "--port", "abc"]), &["--port", "abc"]);
    refused(&d, &run(&["--live", "--port", "-1"]), &["--port", "-1"]);
    refused(&d, &run(&["--port", "0"]), &["--port", "--live"]);
    refused(&d, &run(&["--realtime"]), &["--realtime", "--live"]);
    refused(
        &d,
        &run(&["--live", "--live-rate-hz", "nan"]),
        &["--live-rate-hz", "nan"],
    );
    refused(
        &d,
        &run(&["--live", "--live-grace-s", "-1"]),
        &["--live-grace-s", "-1"],
    );
    // A port already taken.
    let taken = std::net::TcpListener::bind(("127.0.0.1", 0)).unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    refused(
        &d,
        &run(&["--live", "--port", &port]),
        &["--port", "cannot listen", &port],
    );
    let _ = std::fs::remove_dir_all(&d);
}
