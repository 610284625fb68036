//! Criterion benchmark of the detector's step: [`Detector::sample`] on a chain of 6 robots (the
//! paper's graph size) and of 1000, without a network (the ideal exchange), over the ideal
//! network (rate 1/dt, no delay, no jitter, no loss: the same numbers through the network's
//! code path) and over a lossy one (10 Hz, 0.1 s delay, 0.03 s jitter, 20 % loss).
//!
//! One iteration is one detector window of samples (`window_s / dt` = 100 samples, the last
//! of which closes the window and runs the tests and the isolation), so that the figure is the
//! average over a window; the throughput is in robot-steps. The detector watches the settled
//! chain of [`chain_swarm`] at its initial state, the time advancing by dt per sample.
//! Short runs:
//! `cargo bench -p fov-benches --bench detector -- --warm-up-time 1 --measurement-time 3`.
//! Instruction counts: `valgrind --tool=callgrind --toggle-collect='*detector::one_window*'`
//! on the bench binary with `--test` and one benchmark's name as the filter (one window each).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fov_benches::chain_swarm;
use fov_core::Fov;
use fov_core::detector::{Detector, DetectorConfig};
use fov_core::formation;
use fov_core::step::Dynamics;
use fov_core::swarm::{NetworkConfig, Swarm};
use std::hint::black_box;
use std::time::Instant;

/// The networks: `None` is the ideal exchange (no `[network]`).
fn networks(dt_s: f64) -> [(&'static str, Option<NetworkConfig>); 3] {
    [
        ("no_network", None),
        ("ideal_network", Some(NetworkConfig::ideal(dt_s))),
        (
            "lossy_network",
            Some(NetworkConfig {
                rate_hz: 10.0,
                delay_s: 0.1,
                jitter_s: 0.03,
                loss: 0.2,
                seed: 7,
            }),
        ),
    ]
}

/// The chain of `n` robots with `network` in its configuration (read by the detector through
/// [`fov_core::detector::ClosedLoop::network`]), a detector with the default configuration on
/// it, warmed up over two windows so that every link has delivered.
fn watched_chain(n: usize, network: Option<NetworkConfig>) -> (Swarm, Detector, f64) {
    let mut config = chain_swarm(n, false, 1).config().clone();
    config.network = network;
    let f = formation::chain(n, 4.0, &Fov::default(), 0.5).expect("valid chain");
    let s = Swarm::new(config, f.graph(), &f.poses).expect("valid swarm");
    let mut det = Detector::new(DetectorConfig::default(), s.dynamics(), s.t_s(), s.state())
        .expect("valid detector");
    let mut t_s = s.t_s();
    for _ in 0..2 {
        t_s = window(&mut det, s.dynamics(), t_s, s.state());
    }
    (s, det, t_s)
}

/// One window of samples from `t_s`, each a step of dt later; returns the time reached.
fn window(det: &mut Detector, d: &Dynamics, mut t_s: f64, x: &[f64]) -> f64 {
    let dt = d.config().dt_s;
    for _ in 0..det.window_steps() {
        det.sample(d, t_s, t_s + dt, x);
        t_s += dt;
    }
    t_s
}

/// [`window`] out of line: the function callgrind's `--toggle-collect` counts.
#[inline(never)]
fn one_window(det: &mut Detector, d: &Dynamics, t_s: f64, x: &[f64]) -> f64 {
    window(det, d, t_s, x)
}

fn detector_sample(c: &mut Criterion) {
    let mut g = c.benchmark_group("detector_sample");
    for n in [6, 1_000] {
        for (label, network) in networks(0.01) {
            let (s, mut det, mut t_s) = watched_chain(n, network);
            g.throughput(Throughput::Elements(n as u64 * det.window_steps()));
            g.bench_with_input(BenchmarkId::new(label, n), &n, |b, _| {
                b.iter_custom(|windows| {
                    let start = Instant::now();
                    for _ in 0..windows {
                        t_s = one_window(&mut det, s.dynamics(), t_s, s.state());
                    }
                    black_box(det.windows());
                    start.elapsed()
                })
            });
            // A bench that raised alarms on the still chain would not time the quiet path.
            assert!(det.alarms().is_empty(), "{label} {n}: {:?}", det.alarms());
        }
    }
    g.finish();
}

criterion_group!(benches, detector_sample);
criterion_main!(benches);
