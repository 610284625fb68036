//! The authors' public MATLAB runs, reproduced: every quirk switched on, trajectories compared
//! with GNU Octave's run of their code (tests/data/, every 10th step and the last).

use fov_sim::run::{RunOptions, run};
use fov_sim::scenario::Scenario;

fn reference(n: usize) -> Vec<Vec<f64>> {
    let path = format!(
        "{}/data/matlab_n{n}_reference.csv",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

fn max_deviation(n: usize) -> f64 {
    let sc = Scenario::builtin(&format!("matlab-n{n}")).unwrap();
    let r = run(&sc, RunOptions::every(1)).unwrap();
    assert_eq!(r.summary.steps, 2999, "the authors' loop runs 2999 steps");
    assert!(r.summary.edges_kept);
    let tr = &r.trajectory;
    assert_eq!(tr.len(), 3000);
    let mut worst = 0.0f64;
    let rows = reference(n);
    assert_eq!(rows.len(), 301);
    for row in rows {
        let k = row[0] as usize;
        let mine = &tr.pose[k * 3 * n..(k + 1) * 3 * n];
        for (a, b) in mine.iter().zip(&row[1..]) {
            worst = worst.max((a - b).abs());
        }
    }
    worst
}

#[test]
fn matlab_n5_matches_the_authors_run() {
    let d = max_deviation(5);
    assert!(d < 1e-9, "max |pose − reference| = {d:e}");
}

#[test]
fn matlab_n4_matches_the_authors_run() {
    let d = max_deviation(4);
    assert!(d < 1e-9, "max |pose − reference| = {d:e}");
}

#[test]
fn matlab_n3_matches_the_authors_run() {
    let d = max_deviation(3);
    assert!(d < 1e-9, "max |pose − reference| = {d:e}");
}

#[test]
fn each_matlab_quirk_matters() {
    // Switching any one quirk off moves the n = 5 run far beyond the reproduction tolerance.
    let base = Scenario::builtin("matlab-n5").unwrap();
    let rows = reference(5);
    let last = rows.last().unwrap();
    let dev = |sc: &Scenario| {
        let r = run(sc, RunOptions::every(0)).unwrap();
        let p = &r.trajectory;
        assert!(p.is_empty());
        // Only the final state is compared: record_every = 0 keeps nothing, so run again.
        let r = run(sc, RunOptions::every(2999)).unwrap();
        let fin = &r.trajectory.pose[r.trajectory.pose.len() - 15..];
        fin.iter()
            .zip(&last[1..])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let mut s = base.clone();
    s.compat.matlab_far_side_half = false;
    assert!(dev(&s) > 0.1, "far-side ½");
    let mut s = base.clone();
    s.compat.lagged_mask_and_spring = false;
    assert!(dev(&s) > 1e-4, "one-step lag");
    let mut s = base.clone();
    s.compat.leader_feedforward = fov_sim::scenario::FeedforwardKind::InEdgeDescent;
    assert!(dev(&s) > 0.1, "cumulative feed-forward");
    let mut s = base;
    s.compat.spring_rest_length_m = None;
    assert!(dev(&s) > 0.1, "all-pairs spring");
}
