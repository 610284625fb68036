//! The real-time detector's matching by step index, its partial windows and its deadlines.

use super::super::RobotDetector;
use super::RealtimeCounts;
use crate::config::DetectorConfig;
use crate::detector::chi2_threshold;
use crate::graph::DiGraph;
use crate::robot::{DetectorPosition, DetectorSample, SensorDecision};
use nalgebra::Vector2;

const DT: f64 = 0.01;
/// 10-step windows.
const W: u64 = 10;
const WAIT: u64 = 3;

/// Robot 1 (0-based 0) of the edge 1 → 2, in real time: its head is robot 2 at (1, 0), it is at
/// the origin facing +x, still. Its camera reads the head with a constant error of 1 cm along
/// x, so every matched edge residual is (0.01, 0) m.
fn tail() -> RobotDetector {
    let g = DiGraph::new(2, &[(0, 1)]).unwrap();
    let cfg = DetectorConfig {
        window_s: W as f64 * DT,
        ..DetectorConfig::default()
    };
    let mut d = RobotDetector::new(cfg, g, DT, 0, Vector2::zeros(), false).unwrap();
    d.start_realtime(WAIT, 0);
    d
}

fn sample(k: u64) -> DetectorSample {
    DetectorSample {
        robot: 0,
        step: k,
        t_s: (k + 1) as f64 * DT,
        theta_rad: 0.0,
        position_m: Vector2::zeros(),
        displacement_m: Vector2::zeros(),
        camera_m: vec![Some(Vector2::new(1.01, 0.0))],
    }
}

fn head(k: u64) -> DetectorPosition {
    DetectorPosition {
        from: 1,
        step: k,
        position_m: Vector2::new(1.0, 0.0),
        velocity_mps: Vector2::zeros(),
    }
}

fn decision(w: u64) -> SensorDecision {
    SensorDecision {
        from: 1,
        to: 0,
        step: (w + 1) * W - 1,
        sensor_alarm: false,
        quiet_other: false,
    }
}

/// Hands the tail its samples 0..`steps` in order, with `extra(k, det)` before each advance,
/// and returns the edge tests it sent.
fn run(
    d: &mut RobotDetector,
    steps: std::ops::Range<u64>,
    mut extra: impl FnMut(u64, &mut RobotDetector),
) -> Vec<crate::robot::EdgeTest> {
    let mut tests = Vec::new();
    for k in steps {
        let b = d.realtime_sample(&sample(k)).unwrap().unwrap();
        assert_eq!((b.from, b.step), (0, k));
        extra(k, d);
        tests.extend(d.realtime_advance().unwrap().tests);
    }
    tests
}

#[test]
fn an_edge_test_counts_the_matched_steps_and_takes_their_threshold() {
    let mut d = tail();
    // The head's positions of the even steps come at once; that of step 3 two steps late
    // (before its deadline, step 3 + WAIT); that of step 1 after its deadline (and after the
    // sample was taken without it); the odd others never.
    let tests = run(&mut d, 0..W + WAIT + 1, |k, d| {
        if k % 2 == 0 {
            d.realtime_position(&head(k)).unwrap();
        }
        if k == 5 {
            d.realtime_position(&head(3)).unwrap();
        }
        if k == 7 {
            d.realtime_position(&head(1)).unwrap();
        }
    });
    assert_eq!(tests.len(), 1, "{tests:?}");
    let t = tests[0];
    // Steps 0, 2, 3, 4, 6, 8: six matched.
    assert_eq!((t.from, t.to, t.step, t.samples), (0, 1, W - 1, 6));
    let p = d.detector().test_probability();
    assert_eq!(t.threshold.to_bits(), chi2_threshold(6, p).to_bits());
    // S = 6 · 0.01² / (σ_c² + 2σ_p²) = 6 · 1e-4 / 3e-4.
    assert!((t.statistic - 2.0).abs() < 1e-9, "{}", t.statistic);
    assert!((t.residual_sum_m - Vector2::new(0.06, 0.0)).norm() < 1e-12);
    let c = d.realtime_counts().unwrap();
    assert_eq!((c.samples_matched, c.samples_unmatched), (6, 4));
    // The head's decision has not come: the window is not decided yet.
    assert_eq!(c.windows_decided, 0);
}

#[test]
fn a_window_waits_for_the_heads_decision_only_up_to_its_deadline() {
    let mut d = tail();
    // Every position at once: a full window, closed at its last step (no wait).
    let tests = run(&mut d, 0..W, |k, d| d.realtime_position(&head(k)).unwrap());
    assert_eq!(tests.len(), 1);
    assert_eq!(tests[0].samples, W as u32);
    assert_eq!(
        tests[0].threshold.to_bits(),
        d.detector().threshold().to_bits()
    );
    // No decision: WAIT more own samples, and the window is decided without it.
    run(&mut d, W..W + WAIT - 1, |k, d| {
        d.realtime_position(&head(k)).unwrap();
    });
    assert_eq!(d.realtime_counts().unwrap().windows_decided, 0);
    run(&mut d, W + WAIT - 1..W + WAIT, |k, d| {
        d.realtime_position(&head(k)).unwrap();
    });
    let c = d.realtime_counts().unwrap();
    assert_eq!(
        (c.windows_decided, c.windows_partial, c.messages_missing),
        (1, 1, 1)
    );
    assert_eq!(d.windows(), 1);
    // Its decision coming now is late, and dropped; the next window's is used.
    d.realtime_decision(&decision(0)).unwrap();
    d.realtime_decision(&decision(1)).unwrap();
    let tests = run(&mut d, W + WAIT..2 * W, |k, d| {
        d.realtime_position(&head(k)).unwrap();
    });
    assert_eq!(tests.len(), 1);
    assert_eq!(tests[0].samples, W as u32);
    let c = d.realtime_counts().unwrap();
    assert_eq!(
        c,
        RealtimeCounts {
            windows_decided: 2,
            windows_partial: 1,
            windows_skipped: 0,
            samples_matched: 2 * W,
            samples_unmatched: 0,
            messages_missing: 1,
            messages_late: 1,
        }
    );
}

#[test]
fn windows_without_own_samples_are_skipped_and_a_partial_one_is_tested_on_its_count() {
    let mut d = tail();
    // Steps 0..4 of window 0, then nothing until step 35 (window 3): window 0 closes with 5
    // samples, windows 1 and 2 are skipped.
    run(&mut d, 0..5, |k, d| d.realtime_position(&head(k)).unwrap());
    d.realtime_decision(&decision(0)).unwrap();
    let tests = run(&mut d, 35..36, |k, d| {
        d.realtime_position(&head(k)).unwrap()
    });
    assert_eq!(tests.len(), 1);
    let p = d.detector().test_probability();
    assert_eq!(tests[0].samples, 5);
    assert_eq!(tests[0].threshold.to_bits(), chi2_threshold(5, p).to_bits());
    let c = d.realtime_counts().unwrap();
    assert_eq!(
        (c.windows_decided, c.windows_partial, c.windows_skipped),
        (1, 1, 2)
    );
    // A sample not after the newest is refused.
    assert!(d.realtime_sample(&sample(35)).is_err());
    assert!(d.realtime_sample(&sample(20)).is_err());
}

/// Robot 2 (0-based 1), the head of the edges 1 → 2 and 3 → 2, still at the origin.
fn head_of_two() -> RobotDetector {
    let g = DiGraph::new(3, &[(0, 1), (2, 1)]).unwrap();
    let cfg = DetectorConfig {
        window_s: W as f64 * DT,
        ..DetectorConfig::default()
    };
    let mut d = RobotDetector::new(cfg, g, DT, 1, Vector2::zeros(), false).unwrap();
    d.start_realtime(WAIT, 0);
    d
}

/// Tail `from`'s fired test of its edge into robot 2 over window 0.
fn fired(from: usize) -> crate::robot::EdgeTest {
    crate::robot::EdgeTest {
        from,
        to: 1,
        step: W - 1,
        theta_rad: 0.0,
        samples: W as u32,
        fired: true,
        statistic: 100.0,
        threshold: 30.0,
        residual_sum_m: Vector2::new(0.1 * W as f64, 0.0),
    }
}

fn own_sample(k: u64) -> DetectorSample {
    DetectorSample {
        robot: 1,
        camera_m: Vec::new(),
        ..sample(k)
    }
}

#[test]
fn the_sensor_decision_waits_for_the_tails_tests_up_to_its_deadline_then_uses_what_came() {
    // Both tails' tests fired: a sensor alarm on robot 2 from two edges.
    let mut d = head_of_two();
    for k in 0..W {
        d.realtime_sample(&own_sample(k)).unwrap();
        assert!(d.realtime_advance().unwrap().decisions.is_empty());
    }
    d.realtime_test(&fired(0)).unwrap();
    // One test in: still waiting (no decision before the deadline).
    assert!(d.realtime_advance().unwrap().decisions.is_empty());
    d.realtime_test(&fired(2)).unwrap();
    let out = d.realtime_advance().unwrap();
    assert_eq!(out.decisions.len(), 2);
    assert!(
        out.decisions
            .iter()
            .all(|x| x.sensor_alarm && x.step == W - 1)
    );
    assert_eq!(d.alarms().len(), 1);
    assert_eq!((d.alarms()[0].robot, d.alarms()[0].edges_fired), (1, 2));
    assert_eq!(d.realtime_counts().unwrap().messages_missing, 0);

    // Only one tail's test by the deadline: decided on it alone, one measured edge that fired
    // and a quiet motion residual is no sensor fault; the other test, later, is dropped.
    let mut d = head_of_two();
    for k in 0..W {
        d.realtime_sample(&own_sample(k)).unwrap();
        d.realtime_advance().unwrap();
    }
    d.realtime_test(&fired(0)).unwrap();
    for k in W..W + WAIT - 1 {
        d.realtime_sample(&own_sample(k)).unwrap();
        assert!(
            d.realtime_advance().unwrap().decisions.is_empty(),
            "step {k}"
        );
    }
    d.realtime_sample(&own_sample(W + WAIT - 1)).unwrap();
    let out = d.realtime_advance().unwrap();
    assert_eq!(out.decisions.len(), 2);
    assert!(out.decisions.iter().all(|x| !x.sensor_alarm));
    assert!(d.alarms().is_empty());
    d.realtime_test(&fired(2)).unwrap();
    let c = d.realtime_counts().unwrap();
    assert_eq!((c.messages_missing, c.messages_late), (1, 1));
    // No heads: the window ends with the sensor decision.
    assert_eq!((c.windows_decided, c.windows_partial), (1, 1));
}
