//! Prints the nominal step rate (robot-steps/s) of the chain benchmark, for `compare_numpy.py`.
//!
//! `step-rate ROBOTS STEPS [monitor|no-monitor] [THREADS] [turning] [fast] [full] [outside]
//! [dump=FILE]`
//!
//! `full`: the full step of [`fov_benches::full_swarm`] (adaptive gains, observer, faults) instead
//! (with `no-monitor`, without the monitor).
//! The steps run in [`fov_core::swarm::Swarm::in_pool`] (as `fov run` takes them); `outside`:
//! each step is called from the main thread instead.
//! `dump=FILE`: after the steps, the swarm's whole state vector
//! `[poses (3n) | gains (|E|) | p̄ (2n) | δ̂ (2n)]` (what the configuration has of it) is written
//! to FILE as little-endian IEEE 754 doubles, for `compare_full.py` to read.

use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let robots: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(10_000);
    let steps: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(200);
    let monitor = args.get(3).is_none_or(|a| a != "no-monitor");
    let threads: usize = args.get(4).and_then(|a| a.parse().ok()).unwrap_or(1);
    let turning = args.iter().skip(5).any(|a| a == "turning");
    let kernel = if args.iter().skip(5).any(|a| a == "fast") {
        fov_core::swarm::Kernel::Fast
    } else {
        fov_core::swarm::Kernel::Exact
    };
    let full = args.iter().skip(5).any(|a| a == "full");
    let mut s = if full {
        fov_benches::full_swarm_on(robots, monitor, threads)
    } else if turning {
        fov_benches::turning_chain_swarm_with(robots, monitor, threads, kernel)
    } else {
        fov_benches::chain_swarm_with(robots, monitor, threads, kernel)
    };
    for _ in 0..steps.div_ceil(10) {
        s.step().expect("step");
    }
    // `outside`: each step called from outside the worker pool, instead of the loop in it.
    let outside = args.iter().skip(5).any(|a| a == "outside");
    let start = Instant::now();
    if outside {
        for _ in 0..steps {
            s.step().expect("step");
        }
    } else {
        s.in_pool(|s| {
            for _ in 0..steps {
                s.step().expect("step");
            }
        });
    }
    let wall = start.elapsed().as_secs_f64();
    // A digest of the final poses, to compare runs (threads, monitor, versions) bit for bit.
    let mut digest = 0u64;
    for i in 0..robots {
        let p = s.pose(i);
        for v in [p.x, p.y, p.z] {
            digest = digest.wrapping_mul(31) ^ v.to_bits();
        }
    }
    if let Some(path) = args.iter().skip(5).find_map(|a| a.strip_prefix("dump=")) {
        let bytes: Vec<u8> = s.state().iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(path, bytes).expect("write the state dump");
    }
    println!(
        "robots={robots} steps={steps} monitor={monitor} kernel={kernel:?} threads={} robot_steps_per_s={:.4e} digest={digest:x}",
        s.threads(),
        (robots * steps) as f64 / wall
    );
}
