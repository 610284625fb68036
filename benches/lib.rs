//! Shared set-ups of the benchmarks and of `step-rate`: the swarms they time; and the
//! generator of `docs/reproduction.md` ([`reproduction`], the `reproduction` bin).

use fov_core::Fov;
use fov_core::adaptive::AdaptiveConfig;
use fov_core::faults::{Axes, Fault, FaultTarget, Signal};
use fov_core::formation;
use fov_core::swarm::{Kernel, Leader, LeaderMotion, ObserverConfig, Swarm, SwarmConfig};

pub mod reproduction;

/// The nominal benchmark: a chain of `n` robots 4 m apart along +x, robot k seeing k + 1, the
/// last one leading at 0.1 m/s; K = I, explicit Euler, dt = 0.01 s.
pub fn chain_swarm(n: usize, monitor: bool, threads: usize) -> Swarm {
    chain_swarm_with(n, monitor, threads, Kernel::Exact)
}

/// [`chain_swarm`] with the step's arithmetic `kernel`.
pub fn chain_swarm_with(n: usize, monitor: bool, threads: usize, kernel: Kernel) -> Swarm {
    let f = formation::chain(n, 4.0, &Fov::default(), 0.5).expect("valid chain");
    let config = SwarmConfig {
        leaders: vec![Leader {
            robot: n - 1,
            motion: LeaderMotion::Velocity {
                vx_mps: 0.1,
                vy_mps: 0.0,
                yaw_rate_rps: 0.0,
            },
        }],
        monitor,
        threads,
        kernel,
        ..SwarmConfig::default()
    };
    Swarm::new(config, f.graph(), &f.poses).expect("valid swarm")
}

/// The nominal benchmark with every robot turned by a small heading offset
/// $0.05 \sin k$ rad, so that every heading changes in every step (in the straight chain of
/// [`chain_swarm`] the heads stay on their tails' axes and no heading ever changes).
pub fn turning_chain_swarm(n: usize, monitor: bool, threads: usize) -> Swarm {
    turning_chain_swarm_with(n, monitor, threads, Kernel::Exact)
}

/// [`turning_chain_swarm`] with the step's arithmetic `kernel`.
pub fn turning_chain_swarm_with(n: usize, monitor: bool, threads: usize, kernel: Kernel) -> Swarm {
    let mut f = formation::chain(n, 4.0, &Fov::default(), 0.5).expect("valid chain");
    for (k, p) in f.poses.iter_mut().enumerate() {
        p.z = 0.05 * (k as f64).sin();
    }
    let s = chain_swarm_with(n, monitor, threads, kernel);
    Swarm::new(s.config().clone(), f.graph(), &f.poses).expect("valid swarm")
}

/// The full benchmark: the same chain with adaptive gains, the resilient observer, a sensor ramp
/// on every 10th robot and a 1 Hz actuator sine on every follower (the paper's faults).
pub fn full_swarm(n: usize) -> Swarm {
    full_swarm_with(n, true)
}

/// [`full_swarm`] with the Lyapunov monitor on or off.
pub fn full_swarm_with(n: usize, monitor: bool) -> Swarm {
    full_swarm_on(n, monitor, 1)
}

/// [`full_swarm_with`] stepped on `threads` threads (`0`: all cores); the same states bit for bit
/// on any number.
pub fn full_swarm_on(n: usize, monitor: bool, threads: usize) -> Swarm {
    let mut s = chain_swarm(n, monitor, threads);
    let mut config = s.config().clone();
    let mut faults = Vec::new();
    for robot in 0..n - 1 {
        faults.push(Fault {
            target: FaultTarget::Actuator,
            robot,
            axes: Axes::Both,
            signal: Signal::Sine {
                amplitude: 1.5,
                frequency_hz: 1.0,
                phase_rad: 0.0,
            },
            start_s: 0.0,
            end_s: f64::INFINITY,
        });
        if robot % 10 == 0 {
            faults.push(Fault {
                target: FaultTarget::Sensor,
                robot,
                axes: Axes::Both,
                signal: Signal::Ramp { slope_per_s: 0.2 },
                start_s: 0.0,
                end_s: f64::INFINITY,
            });
        }
    }
    config.faults = faults;
    config.observer = Some(ObserverConfig::default());
    config.adaptive = Some(AdaptiveConfig::default());
    let f = formation::chain(n, 4.0, &Fov::default(), 0.5).expect("valid chain");
    s = Swarm::new(config, f.graph(), &f.poses).expect("valid swarm");
    s
}
