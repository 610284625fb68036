//! Criterion benchmarks of the hot loop: one edge's potentials and one swarm step.
//!
//! `cargo bench -p fov-benches` measures; `cargo test -p fov-benches --benches` runs each once.

use criterion::{Criterion, criterion_group, criterion_main};
use fov_core::PotentialParams;
use fov_core::swarm::Swarm;
use fov_sim::scenario::Scenario;
use nalgebra::Vector2;
use std::hint::black_box;

fn potentials(c: &mut Criterion) {
    let pp = PotentialParams::default();
    let p_i = Vector2::new(0.3, -0.2);
    let p_j = Vector2::new(4.0, 1.0);
    c.bench_function("edge_gradient", |b| {
        b.iter(|| black_box(pp.gradient(black_box(&p_i), black_box(0.1), black_box(&p_j))))
    });
    c.bench_function("edge_gradient_and_hessian", |b| {
        b.iter(|| black_box(pp.evaluate(black_box(&p_i), black_box(0.1), black_box(&p_j))))
    });
}

fn steps(c: &mut Criterion) {
    for (name, integrator) in [
        ("paper-nominal", "euler"),
        ("paper-nominal", "rk4"),
        ("paper-adaptive", "euler"),
        ("paper", "euler"),
        ("matlab-n5", "euler"),
    ] {
        let mut sc = Scenario::builtin(name).expect("built-in");
        sc.integrator = match integrator {
            "rk4" => fov_sim::scenario::IntegratorKind::Rk4,
            _ => fov_sim::scenario::IntegratorKind::Euler,
        };
        let b = sc.build().expect("valid");
        let fresh = Swarm::new(b.config, b.graph, &b.poses).expect("valid");
        c.bench_function(&format!("100_steps/{name}/{integrator}"), |bench| {
            bench.iter_batched_ref(
                || fresh.clone(),
                |s| {
                    for _ in 0..100 {
                        black_box(s.step().expect("step"));
                    }
                },
                criterion::BatchSize::LargeInput,
            )
        });
    }
}

/// The `paper` built-in's 25 000 steps (adaptive gains, observer, faults; the steps of
/// `fov run paper --no-log` without its summary bookkeeping).
fn paper_run(c: &mut Criterion) {
    let b = Scenario::builtin("paper")
        .expect("built-in")
        .build()
        .expect("valid");
    let steps = b.steps;
    let fresh = Swarm::new(b.config, b.graph, &b.poses).expect("valid");
    let mut g = c.benchmark_group("paper_run");
    g.sample_size(10);
    g.bench_function(format!("{steps}_steps"), |bench| {
        bench.iter_batched_ref(
            || fresh.clone(),
            |s| {
                for _ in 0..steps {
                    black_box(s.step().expect("step"));
                }
            },
            criterion::BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(benches, potentials, steps, paper_run);
criterion_main!(benches);
