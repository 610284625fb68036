//! Parts of a scenario that cannot act, and starts that blow up, are announced on stderr before
//! the run (the run still goes): a fault or a leader turn after the run's end, a sine at or above
//! the step's Nyquist frequency, a detector window longer than the run, a camera fault nothing
//! reads, a robot thrown faster than 100 m/s by its first step; a campaign says its base's.
//! (That the built-ins have none is a unit test of `scenario::builtins`.)

mod common;

use common::{builtin_with, fov_in, scratch_in};

fn warnings_of(err: &str) -> Vec<&str> {
    err.lines().filter(|l| l.starts_with("warning: ")).collect()
}

#[test]
fn parts_that_cannot_act_are_announced() {
    let d = scratch_in("warnings", "inert");
    let f = builtin_with(&d, "late.toml", "paper", |t| {
        let mut t = t
            .replace("slope_per_s = 0.2", "slope_per_s = 0.2\nstart_s = 300.0")
            .replace("frequency_hz = 1.0", "frequency_hz = 50.0")
            .replace(
                "{ start_s = 160.0, end_s = 200.0",
                "{ start_s = 260.0, end_s = 300.0",
            );
        t.push_str(
            "\n[[faults]]\ntarget = \"camera\"\nedges = [[2, 3]]\nsignal = \"constant\"\nvalue = 0.1\n",
        );
        t
    });
    let (code, _, err) = fov_in(&d, &["run", f.to_str().unwrap(), "--no-log", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let w = warnings_of(&err);
    let has = |needle: &str| assert!(w.iter().any(|l| l.contains(needle)), "`{needle}` in {w:#?}");
    has("faults[0] starts at t = 300 s, at or after the run's end at 250 s: it never acts");
    has(
        "faults[1]: a sine of 50 Hz is at or above the Nyquist frequency of the step, 1/(2 dt_s) = 50 Hz",
    );
    has(
        "faults[2] (target = \"camera\") changes the body-frame measurements, which nothing reads here",
    );
    has("leaders[0].turns[1] starts at t = 260 s");
    assert_eq!(w.len(), 4, "{w:#?}");
    // The JSON summary carries the same warnings, each with a stable code.
    let (code, out, err) = fov_in(
        &d,
        &["run", f.to_str().unwrap(), "--no-log", "--quiet", "--json"],
    );
    assert_eq!(code, 0, "{err}");
    let s: serde_json::Value = serde_json::from_str(&out).unwrap();
    let listed = s["warnings"].as_array().unwrap();
    let codes: Vec<&str> = listed.iter().map(|x| x["code"].as_str().unwrap()).collect();
    assert_eq!(
        codes,
        [
            "fault-after-end",
            "sine-above-nyquist",
            "camera-fault-unread",
            "turn-after-end"
        ]
    );
    for (x, line) in listed.iter().zip(&w) {
        assert!(line.ends_with(x["text"].as_str().unwrap()), "{line} / {x}");
    }
    // With a detector the camera fault is read; a window longer than the run is announced.
    let f = builtin_with(&d, "win.toml", "paper-detector", |t| {
        t.replace("window_s = 1.0", "window_s = 300.0")
    });
    let (code, _, err) = fov_in(&d, &["run", f.to_str().unwrap(), "--no-log", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        warnings_of(&err),
        [format!(
            "warning: {}: detector.window_s = 300 s is longer than the run (250 s): no window ends, so no alarm can be raised",
            f.display()
        )],
        "{err}"
    );
}

#[test]
fn a_robot_thrown_by_its_first_step_is_announced_and_a_campaign_says_its_bases_warnings() {
    let d = scratch_in("warnings", "close");
    // Robot 4 1 cm ahead of robot 3.
    let f = builtin_with(&d, "close.toml", "paper-nominal", |t| {
        t.replacen("position_m = [10.0, 0.0]", "position_m = [6.16, 0.0]", 1)
    });
    let (code, _, err) = fov_in(&d, &["run", f.to_str().unwrap(), "--no-log", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("robot 3 moves at 8.00e6 m/s in the first step (more than 100 m/s)"),
        "{err}"
    );
    let (_, out, _) = fov_in(
        &d,
        &["run", f.to_str().unwrap(), "--no-log", "--quiet", "--json"],
    );
    let s: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(s["warnings"][0]["code"], "first-step-too-fast", "{s}");
    std::fs::write(
        d.join("c.toml"),
        "base = \"close.toml\"\nt_final_s = 0.1\nruns = 1\n",
    )
    .unwrap();
    let (code, _, err) = fov_in(
        &d,
        &["campaign", "c.toml", "--out", "out", "--threads", "1"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: c.toml: base `close.toml`: robot 3 moves at"),
        "{err}"
    );
}

/// A file's `threads` beyond 4 per CPU runs on 4 per CPU, with a warning (a file travels
/// between machines; the flag refuses it), and the trajectory is that of any thread count.
#[test]
fn threads_beyond_the_machine_run_on_its_limit_with_a_warning() {
    let d = scratch_in("warnings", "threads");
    let many = builtin_with(&d, "many.toml", "paper-nominal", |t| {
        format!("threads = 1024\n{t}")
    });
    let one = builtin_with(&d, "one.toml", "paper-nominal", |t| {
        format!("threads = 1\n{t}")
    });
    let run = |f: &std::path::Path| {
        let (code, out, err) = fov_in(
            &d,
            &["run", f.to_str().unwrap(), "--no-log", "--quiet", "--json"],
        );
        assert_eq!(code, 0, "{err}");
        (
            serde_json::from_str::<serde_json::Value>(&out).unwrap(),
            err,
        )
    };
    let (s_many, err) = run(&many);
    let cpus = std::thread::available_parallelism().map_or(1, usize::from);
    let limit = (4 * cpus).min(1024);
    assert!(
        warnings_of(&err).iter().any(|l| l.contains(&format!(
            "threads = 1024 is more than 4 threads per CPU here: the step runs on {limit}"
        ))),
        "{err}"
    );
    assert_eq!(s_many["warnings"][0]["code"], "threads-above-cpus");
    let (s_one, err) = run(&one);
    assert!(warnings_of(&err).is_empty(), "{err}");
    for key in ["min_side_distance_m", "cost_F_final", "lyapunov_final"] {
        assert_eq!(s_many[key], s_one[key], "{key}");
    }
}
