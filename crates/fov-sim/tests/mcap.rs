//! MCAP logs: written by `fov_sim::log::write_mcap`, read back with the `mcap` crate's reader.

use fov_sim::log::{
    LOG_TIME_OFFSET_NS, LogOptions, ROW_TOPICS, TOPIC_SCENE, TOPIC_SUMMARY, write_mcap,
    write_mcap_with,
};
use fov_sim::run::{RunOptions, RunResult, run};
use fov_sim::scenario::FaultSection;
use fov_sim::{Scenario, ScenarioError};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A fresh directory under cargo's per-target temp dir.
fn temp_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("fov-mcap-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// The `paper` scenario over 2 s, every 10th step recorded.
fn short_paper() -> Result<(Scenario, RunResult), ScenarioError> {
    let mut s = Scenario::builtin("paper")?;
    s.t_final_s = 2.0;
    let result = run(&s, RunOptions::every(10))?;
    Ok((s, result))
}

#[test]
fn paper_log_reads_back_with_channels_counts_times_scene_and_metadata() {
    let (scenario, result) = short_paper().expect("paper runs");
    let traj = &result.trajectory;
    let rows = traj.len();
    assert_eq!(
        rows, 21,
        "2 s at dt 0.01, every 10th step, plus the final state"
    );
    let (n, m) = (traj.robots, traj.edges);

    let dir = temp_dir("paper");
    let path = dir.join("paper.mcap");
    let stats = write_mcap(&path, &scenario.build().unwrap(), &result).expect("log written");
    assert_eq!(stats.path, path);
    assert_eq!(stats.messages, (ROW_TOPICS.len() * rows + 1) as u64);

    let bytes = std::fs::read(&path).expect("log read");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary parses")
        .expect("summary present");

    // Channels, schemas and encodings.
    let by_topic: BTreeMap<&str, _> = summary
        .channels
        .values()
        .map(|c| (c.topic.as_str(), c.clone()))
        .collect();
    let mut expected_topics: Vec<&str> = ROW_TOPICS.to_vec();
    expected_topics.push(TOPIC_SUMMARY);
    expected_topics.sort_unstable();
    assert_eq!(
        by_topic.keys().copied().collect::<Vec<_>>(),
        expected_topics
    );
    for (topic, c) in &by_topic {
        assert_eq!(c.message_encoding, "json", "{topic}");
        if *topic == TOPIC_SCENE {
            let schema = c.schema.as_ref().expect("/scene has a schema");
            assert_eq!(schema.name, "foxglove.SceneUpdate");
            assert_eq!(schema.encoding, "jsonschema");
            let js: Value = serde_json::from_slice(&schema.data).expect("schema is JSON");
            assert_eq!(js["title"], "foxglove.SceneUpdate");
        } else {
            assert!(c.schema.is_none(), "{topic} is schemaless JSON");
        }
    }

    // Counts: the statistics record and the messages themselves.
    let stats_rec = summary.stats.as_ref().expect("statistics");
    assert_eq!(stats_rec.message_count, stats.messages);
    let mut count: BTreeMap<String, usize> = BTreeMap::new();
    let mut last_time: BTreeMap<String, u64> = BTreeMap::new();
    let mut prev_global = 0u64;
    let mut first_scene: Option<Value> = None;
    let mut summary_msg: Option<Value> = None;
    for msg in mcap::MessageStream::new(&bytes).expect("stream") {
        let msg = msg.expect("message");
        let topic = msg.channel.topic.clone();
        assert_eq!(msg.publish_time, msg.log_time);
        assert!(msg.log_time >= LOG_TIME_OFFSET_NS);
        assert!(msg.log_time >= prev_global, "file order is time order");
        prev_global = msg.log_time;
        if let Some(&prev) = last_time.get(&topic) {
            assert!(msg.log_time > prev, "{topic}: log times increase");
        }
        last_time.insert(topic.clone(), msg.log_time);
        let k = count.entry(topic.clone()).or_default();
        assert_eq!(
            msg.sequence as usize,
            if topic == TOPIC_SUMMARY { 0 } else { *k }
        );
        *k += 1;
        let v: Value = serde_json::from_slice(&msg.data).expect("every message is JSON");
        if topic == TOPIC_SCENE && first_scene.is_none() {
            first_scene = Some(v);
        } else if topic == TOPIC_SUMMARY {
            summary_msg = Some(v);
        } else if topic != TOPIC_SCENE {
            let row = count[&topic] - 1;
            let t = v["t"].as_f64().expect("t is a number");
            assert_eq!(t, traj.t_s[row], "{topic}");
            assert_eq!(
                msg.log_time,
                LOG_TIME_OFFSET_NS + (t * 1e9).round() as u64,
                "{topic}: log_time = 1 s + t"
            );
        }
    }
    for topic in ROW_TOPICS {
        assert_eq!(count.get(topic).copied(), Some(rows), "{topic}");
        assert_eq!(
            stats_rec
                .channel_message_counts
                .get(&by_topic[topic].id)
                .copied(),
            Some(rows as u64),
            "{topic}"
        );
    }
    assert_eq!(count.get(TOPIC_SUMMARY).copied(), Some(1));
    let last_row_ns = LOG_TIME_OFFSET_NS + (traj.t_s[rows - 1] * 1e9).round() as u64;
    assert_eq!(last_time[TOPIC_SUMMARY], last_row_ns);

    // The first scene: n robot entities, then the edges with 2 points per acting edge.
    let scene = first_scene.expect("a /scene message");
    let entities = scene["entities"].as_array().expect("entities");
    assert_eq!(entities.len(), n + 1);
    for (i, e) in entities[..n].iter().enumerate() {
        assert_eq!(e["id"], format!("robot{}", i + 1));
        assert_eq!(e["frame_id"], "world");
        assert_eq!(e["timestamp"]["sec"], 1);
        assert_eq!(e["timestamp"]["nsec"], 0);
        assert_eq!(e["texts"][0]["text"], (i + 1).to_string());
        let sphere = &e["spheres"][0]["pose"]["position"];
        assert_eq!(sphere["x"].as_f64(), Some(traj.pose[i * 3]));
        assert_eq!(sphere["y"].as_f64(), Some(traj.pose[i * 3 + 1]));
        assert_eq!(sphere["z"].as_f64(), Some(0.0));
        let fov = &e["lines"][0];
        assert_eq!(fov["type"], 1, "LINE_LOOP");
        let pts = fov["points"].as_array().expect("FOV points");
        assert_eq!(pts.len(), 3);
        assert_eq!(
            pts[0]["x"].as_f64(),
            Some(traj.pose[i * 3]),
            "apex at the robot"
        );
    }
    let edges = &entities[n];
    assert_eq!(edges["id"], "edges");
    let acting = traj.active[..m].iter().filter(|&&a| a).count();
    assert!(acting > 0, "the paper's edges start inside their FOVs");
    assert_eq!(edges["lines"][0]["type"], 2, "LINE_LIST");
    assert_eq!(
        edges["lines"][0]["points"].as_array().map(Vec::len),
        Some(2 * acting)
    );
    assert_eq!(
        edges["lines"][1]["points"].as_array().map(Vec::len),
        Some(2 * (m - acting))
    );

    // The summary message is the run summary.
    let sm = summary_msg.expect("a /summary message");
    assert_eq!(sm["scenario"], "paper");
    assert_eq!(sm["robots"], n);
    assert_eq!(sm["steps"], result.summary.steps);

    // Metadata: the scenario round-trips, the program and the seed are recorded.
    let mut meta: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for idx in &summary.metadata_indexes {
        let rec = mcap::read::metadata(&bytes, idx).expect("metadata record");
        meta.insert(rec.name, rec.metadata);
    }
    let toml = &meta["scenario"]["toml"];
    let back = Scenario::from_toml_str(toml, "mcap metadata").expect("scenario TOML parses");
    assert_eq!(back, scenario);
    assert_eq!(meta["program"]["name"], "fov");
    assert_eq!(meta["program"]["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(meta["seed"]["seed"], "none", "paper has no noise fault");

    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn noise_fault_seeds_are_recorded() {
    let (mut scenario, _) = short_paper().expect("paper runs");
    // A white and a Gauss–Markov noise fault: both seeds are recorded.
    for (seed, signal, tau_s) in [
        (7u64, fov_sim::scenario::SignalKind::Noise, None),
        (9, fov_sim::scenario::SignalKind::GaussMarkov, Some(0.05)),
    ] {
        scenario.faults.push(FaultSection {
            target: fov_sim::scenario::TargetKind::Sensor,
            robots: vec![1],
            edges: vec![],
            axes: fov_sim::scenario::AxesKind::Both,
            signal,
            slope_per_s: None,
            amplitude: None,
            frequency_hz: None,
            phase_rad: None,
            value: None,
            std_dev: Some(0.01),
            seed: Some(seed),
            period_s: None,
            tau_s,
            rate_mps: None,
            max_m: None,
            start_s: 0.0,
            end_s: None,
        });
    }
    let result = run(&scenario, RunOptions::every(50)).expect("runs");
    let dir = temp_dir("seed");
    let path = dir.join("seed.mcap");
    write_mcap(&path, &scenario.build().unwrap(), &result).expect("log written");
    let bytes = std::fs::read(&path).expect("log read");
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let seed = summary
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&bytes, i).unwrap())
        .find(|r| r.name == "seed")
        .expect("seed metadata");
    assert_eq!(seed.metadata["seed"], "[7,9]");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unwritable_path_is_an_error_naming_it() {
    let (scenario, result) = short_paper().expect("paper runs");
    let dir = temp_dir("missing");
    let path = dir.join("no-such-dir").join("run.mcap");
    let err =
        write_mcap(&path, &scenario.build().unwrap(), &result).expect_err("cannot create the file");
    let text = err.to_string();
    assert!(
        text.starts_with(&path.display().to_string()),
        "the message names the file: {text}"
    );
    assert!(text.contains("cannot create"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_trajectory_of_another_scenario_is_refused() {
    let (_, result) = short_paper().expect("paper runs");
    let other = Scenario::builtin("matlab-n3").expect("built-in");
    let dir = temp_dir("mismatch");
    let path = dir.join("x.mcap");
    let err = write_mcap_with(&path, &other.build().unwrap(), &result, &Default::default())
        .expect_err("robots differ");
    let text = err.to_string();
    assert!(text.starts_with(&path.display().to_string()), "{text}");
    assert!(text.contains("robots"), "{text}");
    assert!(!path.exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unrecorded_run_still_writes_metadata_and_summary() {
    let (scenario, _) = short_paper().expect("paper runs");
    let result = run(&scenario, RunOptions::every(0)).expect("runs");
    assert!(result.trajectory.is_empty());
    let dir = temp_dir("empty");
    let path = dir.join("empty.mcap");
    let stats = write_mcap(&path, &scenario.build().unwrap(), &result).expect("log written");
    assert_eq!(stats.messages, 1);
    let bytes = std::fs::read(&path).expect("log read");
    let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(msgs.len(), 1);
    assert_eq!(msgs[0].channel.topic, TOPIC_SUMMARY);
    assert_eq!(msgs[0].log_time, LOG_TIME_OFFSET_NS);
    let _ = std::fs::remove_dir_all(&dir);
}

/// With a detector the log has a `/detector` channel, and the scene marks the robots whose
/// alarms stand.
#[test]
fn detector_log_has_the_alarm_channel_and_scene_markers() {
    let mut s = Scenario::builtin("paper-detector").unwrap();
    s.t_final_s = 3.0;
    let result = run(&s, RunOptions::every(10)).unwrap();
    let dir = temp_dir("detector");
    let path = dir.join("d.mcap");
    write_mcap(&path, &s.build().unwrap(), &result).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let mut raised = Vec::new();
    let mut standing_at_end = 0;
    let mut halos = 0;
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        let v: Value = serde_json::from_slice(&msg.data).unwrap();
        match msg.channel.topic.as_str() {
            "/detector" => {
                for a in v["alarms"].as_array().unwrap() {
                    raised.push((
                        a["robot"].as_u64().unwrap(),
                        a["kind"].as_str().unwrap().to_string(),
                    ));
                }
                standing_at_end = v["count"].as_u64().unwrap();
                assert_eq!(
                    v["a3"].as_u64().unwrap() & 1,
                    u64::from(v["t"].as_f64().unwrap() >= 1.0)
                );
            }
            "/scene" => {
                let ents = v["entities"].as_array().unwrap();
                let alarms = ents
                    .iter()
                    .find(|e| e["id"] == "alarms")
                    .expect("alarms entity");
                halos = alarms["spheres"].as_array().unwrap().len();
            }
            _ => {}
        }
    }
    raised.sort();
    assert!(raised.contains(&(3, "sensor".to_string())), "{raised:?}");
    assert_eq!(raised.len(), 5, "{raised:?}");
    assert_eq!(standing_at_end, 5);
    assert_eq!(halos, 5);
    // Without a detector there is no /detector channel and no alarms entity.
    let (scenario, result) = short_paper().unwrap();
    let p = dir.join("p.mcap");
    write_mcap(&p, &scenario.build().unwrap(), &result).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary.channels.values().all(|c| c.topic != "/detector"));
}

/// Every message (topic, sequence, times, data) and metadata record of an MCAP file, and its
/// number of chunks.
type Content = (
    Vec<(String, u32, u64, u64, Vec<u8>)>,
    Vec<(String, BTreeMap<String, String>)>,
    usize,
);

fn content(path: &std::path::Path) -> Content {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let messages = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.sequence,
                m.log_time,
                m.publish_time,
                m.data.into_owned(),
            )
        })
        .collect();
    let metadata = summary
        .metadata_indexes
        .iter()
        .map(|i| {
            let m = mcap::read::metadata(&bytes, i).unwrap();
            (m.name, m.metadata)
        })
        .collect();
    (messages, metadata, summary.chunk_indexes.len())
}

#[test]
fn chunks_ended_by_the_flush_interval_change_only_where_chunks_end() {
    let (scenario, result) = short_paper().unwrap();
    let built = scenario.build().unwrap();
    let dir = temp_dir("flush");
    let (every_row, only_by_size) = (dir.join("every-row.mcap"), dir.join("by-size.mcap"));
    let at = |flush_interval| LogOptions {
        flush_interval,
        ..LogOptions::default()
    };
    // A zero interval ends the chunk after every row; none: only at 1 MiB (one chunk here).
    write_mcap_with(
        &every_row,
        &built,
        &result,
        &at(Some(std::time::Duration::ZERO)),
    )
    .unwrap();
    write_mcap_with(&only_by_size, &built, &result, &at(None)).unwrap();
    let (a, b) = (content(&every_row), content(&only_by_size));
    assert_eq!(a.0, b.0, "messages differ");
    assert_eq!(a.1, b.1, "metadata differs");
    assert_eq!(b.2, 1);
    assert_eq!(
        a.2,
        result.trajectory.len() + 1,
        "a chunk per row and the summary's"
    );
    assert_eq!(
        LogOptions::default().flush_interval,
        Some(fov_sim::output::FLUSH_INTERVAL)
    );
}
