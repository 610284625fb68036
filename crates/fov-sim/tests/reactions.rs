//! Reactions to the detector's alarms through the `fov` command: a spoofed leaf edge (6-5, whose
//! alarm cannot be told from a sensor fault on robot 6) and a spoofed first edge (2-3) lose
//! their edge without `[reaction]` and keep every edge with it; the summary lists the
//! reactions; a false alarm's reaction ends.

mod common;

use common::{builtin_with, fov_in, json, refused, scratch_in};

/// `paper-detector` with relative sensing, 1 cm noise on every measurement and, instead of the
/// paper's faults, a spoof of `edge` at `rate_mps` from 10 s; with `[reaction]` if `react`.
fn spoofed(dir: &std::path::Path, edge: [usize; 2], rate_mps: f64, react: bool) -> String {
    let name = format!("spoof-{}-{}-{}.toml", edge[0], edge[1], react);
    let f = builtin_with(dir, &name, "paper-detector", |t| {
        let i = t.find("# Section VI").unwrap();
        let j = t.find("[adaptive]").unwrap();
        let mut s = t[..i].replace("t_final_s = 250.0", "t_final_s = 120.0");
        s.push_str(&format!(
            "[[faults]]\ntarget = \"camera\"\nedges = [[{}, {}]]\nsignal = \"spoof\"\nrate_mps = {rate_mps}\nstart_s = 10.0\n\n",
            edge[0], edge[1]
        ));
        s.push_str(NOISE);
        s.push_str(&t[j..]);
        if react {
            s.push_str("\n[reaction]\n");
        }
        s
    });
    f.to_str().unwrap().to_string()
}

const NOISE: &str = "[[faults]]\ntarget = \"sensor\"\nrobots = [1, 2, 3, 4, 5, 6]\nsignal = \"noise\"\nstd_dev = 0.01\nseed = 11\n\n[[faults]]\ntarget = \"camera\"\nedges = [[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]]\nsignal = \"noise\"\nstd_dev = 0.01\nseed = 12\n\n[sensing]\nmodel = \"relative\"\n\n";

fn run(dir: &std::path::Path, file: &str) -> serde_json::Value {
    let (code, out, err) = fov_in(dir, &["run", file, "--no-log", "--json", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    json(&out)
}

#[test]
fn a_spoofed_leaf_and_a_spoofed_first_edge_are_kept_with_reactions_and_lost_without() {
    let d = scratch_in("reactions", "spoof");
    for (edge, rate) in [([6, 5], 0.02), ([2, 3], 0.05)] {
        let without = run(&d, &spoofed(&d, edge, rate, false));
        assert_eq!(without["edges_kept"], false, "{edge:?} without reactions");
        assert!(
            without.get("reactions").is_none(),
            "no [reaction], no field"
        );
        let with = run(&d, &spoofed(&d, edge, rate, true));
        assert_eq!(with["edges_kept"], true, "{edge:?} with reactions");
        assert!(with["min_side_distance_m"].as_f64().unwrap() > 1.0);
        let r = with["reactions"].as_array().unwrap();
        let on_edge: Vec<_> = r
            .iter()
            .filter(|x| x["kind"] == "broadcast" && x["edge"] == serde_json::json!(edge))
            .collect();
        assert_eq!(on_edge.len(), 1, "{r:?}");
        let x = on_edge[0];
        assert_eq!(x["robot"], edge[0]);
        let start = x["t_start_s"].as_f64().unwrap();
        assert!((10.0..=14.0).contains(&start), "started {start} s");
        // The spoof never ends, so neither does the reaction.
        assert!(x["t_end_s"].is_null(), "{x}");
        // No other edge reacted.
        assert_eq!(r.len(), 1, "{r:?}");
    }
}

#[test]
fn a_reaction_ends_after_its_hold_once_the_attack_stops() {
    let d = scratch_in("reactions", "ends");
    let f = builtin_with(&d, "short.toml", "paper-detector", |t| {
        let i = t.find("# Section VI").unwrap();
        let j = t.find("[adaptive]").unwrap();
        let mut s = t[..i].replace("t_final_s = 250.0", "t_final_s = 60.0");
        s.push_str("[[faults]]\ntarget = \"camera\"\nedges = [[5, 1]]\nsignal = \"constant\"\naxes = \"y\"\nvalue = 0.3\nstart_s = 10.0\nend_s = 20.0\n\n");
        s.push_str(NOISE);
        s.push_str(&t[j..]);
        s.push_str("\n[reaction]\nhold_s = 4.0\n");
        s
    });
    let s = run(&d, f.to_str().unwrap());
    assert_eq!(s["edges_kept"], true);
    let r = s["reactions"].as_array().unwrap();
    assert_eq!(r.len(), 1, "{r:?}");
    let (start, end) = (
        r[0]["t_start_s"].as_f64().unwrap(),
        r[0]["t_end_s"].as_f64().unwrap(),
    );
    assert!((10.0..=12.0).contains(&start), "{start}");
    // The bias stops at 20 s; the first quiet window ends at 21 s, the hold at 21 + 4 − 1 s.
    assert!((23.0..=26.0).contains(&end), "{end}");
    // The human summary says it too.
    let (code, out, err) = fov_in(&d, &["run", f.to_str().unwrap(), "--no-log", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("1 reaction: broadcast 5-1 "), "{out}");
}

#[test]
fn reactions_need_a_detector_and_a_positive_hold() {
    let d = scratch_in("reactions", "bad");
    let no_det = builtin_with(&d, "nodet.toml", "paper-relative", |t| {
        format!("{t}\n[reaction]\n")
    });
    refused(
        &d,
        &["run", no_det.to_str().unwrap(), "--no-log"],
        &["reaction", "[detector]"],
    );
    let hold = builtin_with(&d, "hold.toml", "paper-detector", |t| {
        format!("{t}\n[reaction]\nhold_s = -1.0\n")
    });
    refused(
        &d,
        &["run", hold.to_str().unwrap(), "--no-log"],
        &["reaction.hold_s", "-1"],
    );
    let kind = builtin_with(&d, "kind.toml", "paper-detector", |t| {
        format!("{t}\n[reaction]\ncamera = \"sometimes\"\n")
    });
    refused(
        &d,
        &["run", kind.to_str().unwrap(), "--no-log"],
        &["camera", "broadcast"],
    );
}

/// `text` with a `[network]` section.
fn with_network(text: &str, section: &str) -> String {
    format!("{text}\n[network]\n{section}\n")
}

#[test]
fn an_ideal_network_is_the_ideal_exchange_bit_for_bit() {
    let d = scratch_in("reactions", "ideal");
    let plain = builtin_with(&d, "plain.toml", "paper-detector", |t| t);
    let ideal = builtin_with(&d, "ideal.toml", "paper-detector", |t| {
        with_network(&t, "rate_hz = 100.0\ndelay_s = 0.0\nloss = 0.0")
    });
    let strip = |mut s: serde_json::Value| {
        s.as_object_mut().unwrap().remove("wall_s");
        s
    };
    let a = strip(run(&d, plain.to_str().unwrap()));
    let b = strip(run(&d, ideal.to_str().unwrap()));
    assert_eq!(a, b);
    // And with reactions and relative sensing, where the law reads the broadcasts.
    let f = spoofed(&d, [2, 3], 0.05, true);
    let text = std::fs::read_to_string(&f).unwrap();
    let g = d.join("spoof-ideal.toml");
    std::fs::write(&g, with_network(&text, "rate_hz = 100.0")).unwrap();
    let a = strip(run(&d, &f));
    let b = strip(run(&d, g.to_str().unwrap()));
    assert_eq!(a, b);
}

#[test]
fn over_a_lossy_network_spoofs_are_kept_and_the_paper_attack_isolated() {
    let d = scratch_in("reactions", "lossy");
    let lossy = "rate_hz = 10.0\ndelay_s = 0.1\njitter_s = 0.03\nloss = 0.2\nseed = 3";
    for (edge, rate) in [([6, 5], 0.02), ([2, 3], 0.05)] {
        let f = spoofed(&d, edge, rate, true);
        let text = std::fs::read_to_string(&f).unwrap();
        let g = d.join(format!("lossy-{}-{}.toml", edge[0], edge[1]));
        std::fs::write(&g, with_network(&text, lossy)).unwrap();
        let s = run(&d, g.to_str().unwrap());
        assert_eq!(s["edges_kept"], true, "{edge:?}");
        let r = s["reactions"].as_array().unwrap();
        assert_eq!(r.len(), 1, "{r:?}");
        // Two rounds of 42 steps after the window's end (three broadcasts of 10 steps, 13 of latency).
        let start = r[0]["t_start_s"].as_f64().unwrap();
        assert!(((start - 0.84) % 1.0).abs() < 1e-6, "{start}");
    }
    let f = builtin_with(&d, "paper-lossy.toml", "paper-detector", |t| {
        with_network(&t, lossy)
    });
    let s = run(&d, f.to_str().unwrap());
    let alarms = s["alarms"].as_array().unwrap();
    let sensor: Vec<_> = alarms.iter().filter(|a| a["kind"] == "sensor").collect();
    assert_eq!(sensor.len(), 1, "{alarms:?}");
    assert_eq!(sensor[0]["robot"], 3);
    assert_eq!(sensor[0]["isolated"], true);
    assert!(sensor[0]["t_s"].as_f64().unwrap() <= 5.0);
    assert_eq!(s["detector"]["false_alarms"], 0, "{alarms:?}");
}
