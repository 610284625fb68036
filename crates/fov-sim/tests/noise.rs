//! The detector's noise models through the `fov` command: with measurement noise held for
//! 0.1 s (ten steps) on every absolute position and every FOV measurement, the estimated noise
//! model stays inside a false-alarm bound over a long fault-free run where the given (white)
//! model does not; and it still isolates the paper's sensor attack.

mod common;

use common::{fov_in, json, scratch_in};

/// paper-detector with relative sensing, its faults replaced by noise of `std_dev` held for
/// `period_s` on every sensor and every camera, the detector's noise model `mode`, `t_final_s`.
fn noisy(dir: &std::path::Path, file: &str, mode: &str, std_dev: f64, t_final_s: f64) -> String {
    let (code, text, err) = fov_in(dir, &["show", "paper-detector"]);
    assert_eq!(code, 0, "{err}");
    let i = text.find("[[faults]]").unwrap();
    let j = i + text[i..].find("[adaptive]").unwrap();
    let faults = format!(
        "[[faults]]\ntarget = \"sensor\"\nrobots = [1, 2, 3, 4, 5, 6]\nsignal = \"noise\"\nstd_dev = {std_dev}\nperiod_s = 0.1\nseed = 3\n\n\
         [[faults]]\ntarget = \"camera\"\nedges = [[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]]\nsignal = \"noise\"\nstd_dev = {std_dev}\nperiod_s = 0.1\nseed = 4\n\n"
    );
    let text = format!("{}{faults}{}", &text[..i], &text[j..])
        .replace("t_final_s = 250.0", &format!("t_final_s = {t_final_s}"))
        .replace(
            "[detector]",
            &format!("[sensing]\nmodel = \"relative\"\n\n[detector]\nnoise = \"{mode}\""),
        );
    std::fs::write(dir.join(file), text).unwrap();
    file.to_string()
}

fn false_alarms(dir: &std::path::Path, file: &str) -> (u64, serde_json::Value) {
    let (code, out, err) = fov_in(dir, &["run", file, "--json", "--no-log"]);
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    let d = &s["detector"];
    assert_eq!(
        d["faults"].as_array().unwrap().len(),
        0,
        "noise is no fault"
    );
    (d["false_alarms"].as_u64().unwrap(), s)
}

#[test]
fn estimated_noise_holds_the_false_alarm_bound_under_held_noise_where_given_does_not() {
    // 1800 s of the six-robot swarm (half a swarm-hour) at the configured σ and at 2 σ, held
    // for 0.1 s: the bound is 2 false alarms per run (the target, at most 1 per swarm-hour,
    // with the margin of a Poisson count: measured 0 in 6 h of such runs at σ, 2 σ and σ/2).
    // The white χ² test of the given model sees ten times fewer independent values than it
    // assumes and fires hundreds of times (measured 1392 per hour).
    let dir = scratch_in("noise", "held");
    const BOUND: u64 = 2;
    for (k, sigma) in [0.01, 0.02].into_iter().enumerate() {
        let f = noisy(&dir, &format!("est{k}.toml"), "estimated", sigma, 1800.0);
        let (fa, s) = false_alarms(&dir, &f);
        assert!(
            fa <= BOUND,
            "σ = {sigma}: {fa} false alarms: {}",
            s["alarms"]
        );
        assert_eq!(s["detector"]["windows"], 1800);
    }
    let f = noisy(&dir, "given.toml", "given", 0.01, 1800.0);
    let (fa, _) = false_alarms(&dir, &f);
    assert!(fa > 10 * BOUND, "given: {fa} false alarms");
}

#[test]
fn estimated_noise_still_isolates_the_paper_sensor_attack_within_5_s() {
    let dir = scratch_in("noise", "attack");
    let (_, text, _) = fov_in(&dir, &["show", "paper-detector"]);
    let text = text
        .replace("t_final_s = 250.0", "t_final_s = 20.0")
        .replace("[detector]", "[detector]\nnoise = \"estimated\"");
    std::fs::write(dir.join("attack.toml"), text).unwrap();
    let (code, out, err) = fov_in(&dir, &["run", "attack.toml", "--json", "--no-log"]);
    assert_eq!(code, 0, "{err}");
    let s = json(&out);
    let sensor: Vec<_> = s["alarms"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["kind"] == "sensor")
        .cloned()
        .collect();
    assert_eq!(sensor.len(), 1, "{sensor:?}");
    assert_eq!(sensor[0]["robot"], 3);
    assert_eq!(sensor[0]["isolated"], true);
    assert!(sensor[0]["t_s"].as_f64().unwrap() <= 5.0, "{}", sensor[0]);
    assert_eq!(s["detector"]["false_alarms"], 0);
}

#[test]
fn bad_noise_models_are_refused_by_name() {
    let dir = scratch_in("noise", "bad");
    let (_, text, _) = fov_in(&dir, &["show", "paper-detector"]);
    for (file, (from, to), needles) in [
        (
            "guessed.toml",
            ("[detector]", "[detector]\nnoise = \"guessed\""),
            &["detector.noise", "given", "estimated", "guessed"][..],
        ),
        (
            "fixed.toml",
            (
                "[detector]",
                "[detector]\nnoise = \"estimated\"\nthreshold = 300.0",
            ),
            &["field `detector.threshold`", "noise = \\\"estimated\\\""][..],
        ),
        (
            "short.toml",
            ("window_s = 1.0", "window_s = 0.05\nnoise = \"estimated\""),
            &[
                "field `detector.window_s`",
                "at least 10 steps",
                "found 0.05",
            ][..],
        ),
    ] {
        assert!(text.contains(from), "{from}");
        std::fs::write(dir.join(file), text.replace(from, to)).unwrap();
        let (code, out, err) = fov_in(&dir, &["run", file, "--json", "--no-log"]);
        assert_ne!(code, 0, "{file}: {out}");
        for n in needles {
            assert!(
                err.contains(n.replace("\\\"", "\"").as_str()),
                "{file}: `{n}` not in {err}"
            );
        }
    }
}
