//! Prints one FNV-1a digest per configuration of the bits of every state entry, monitor field
//! and step outcome over a run, to compare two builds (or thread counts) bit for bit:
//! `digest > a.txt` on one build, `digest > b.txt` on the other, then `diff a.txt b.txt`.
//!
//! The configurations cover both integrators, the monitor on and off, one and two threads,
//! chains, trees and lattices, turning leaders, actuator and sensor faults, the observer, the
//! adaptive gains, relative sensing (with the observer, the adaptive gains and camera offsets,
//! dropouts and spoofing) and edges that are lost.

use fov_core::Fov;
use fov_core::adaptive::AdaptiveConfig;
use fov_core::faults::{Axes, CameraEffect, CameraFault, Fault, FaultTarget, Signal};
use fov_core::formation::{self, Formation};
use fov_core::swarm::{
    Integrator, Leader, LeaderMotion, ObserverConfig, Sensing, Swarm, SwarmConfig, Turn,
};

fn digest(f: &Formation, cfg: &SwarmConfig, steps: usize) -> u64 {
    let mut s = Swarm::new(cfg.clone(), f.graph(), &f.poses).expect("valid swarm");
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |v: u64| {
        h ^= v;
        h = h.wrapping_mul(0x0100_0000_01b3);
    };
    for _ in 0..steps {
        match s.step() {
            Ok(out) => {
                eat(out.edges_lost as u64);
                eat(out.first_lost_edge.map_or(u64::MAX, |e| e as u64));
                eat(out.t_s.to_bits());
            }
            Err(e) => {
                eat(0xdead);
                eat(format!("{e}").len() as u64);
                break;
            }
        }
        for v in s.state() {
            eat(v.to_bits());
        }
        for (&a, &b) in s.acting().iter().zip(s.inside()) {
            eat(a as u64 | (b as u64) << 1);
        }
        let m = s.monitor();
        for v in [
            m.t_s,
            m.v,
            m.v_dot,
            m.p_ext,
            m.dissipation,
            m.min_side_distance_m,
            m.max_formation_error_m,
            m.max_e_tilde_m,
            m.max_estimate_error_m,
            m.cost_f,
            m.cancellation_residual,
        ] {
            eat(v.to_bits());
        }
    }
    h
}

fn leaders(f: &Formation, motion: &LeaderMotion) -> Vec<Leader> {
    f.leaders
        .iter()
        .map(|&robot| Leader {
            robot,
            motion: motion.clone(),
        })
        .collect()
}

fn main() {
    let fov = Fov::default();
    let shapes = [
        ("chain6", formation::chain(6, 3.85, &fov, 0.5).unwrap()),
        (
            "chain3000",
            formation::chain(3_000, 4.0, &fov, 0.5).unwrap(),
        ),
        (
            "chain9000",
            formation::chain(9_000, 3.9, &fov, 0.5).unwrap(),
        ),
        (
            "tree5000",
            formation::tree(5_000, 3, 3.0, &fov, 0.5).unwrap(),
        ),
        (
            "lattice4000",
            formation::lattice(4_000, 4, 4.0, true, &fov, 0.5).unwrap(),
        ),
    ];
    let motions = [
        (
            "velocity",
            LeaderMotion::Velocity {
                vx_mps: 0.1,
                vy_mps: 0.02,
                yaw_rate_rps: 0.01,
            },
        ),
        (
            "unicycle",
            LeaderMotion::Unicycle {
                speed_mps: 0.3,
                turns: vec![Turn {
                    start_s: 0.05,
                    end_s: 0.4,
                    yaw_rate_rps: 0.5,
                }],
            },
        ),
        (
            "fast",
            LeaderMotion::Velocity {
                vx_mps: 30.0,
                vy_mps: 5.0,
                yaw_rate_rps: 0.0,
            },
        ),
    ];
    for (shape, f) in &shapes {
        let n = f.poses.len();
        let steps = if n > 1000 { 40 } else { 400 };
        for (mname, motion) in &motions {
            for integrator in [Integrator::Euler, Integrator::Rk4] {
                for monitor in [true, false] {
                    for threads in [1, 2] {
                        for variant in [
                            "nominal",
                            "actuator",
                            "sensor",
                            "full",
                            "relative",
                            "relative-full",
                            "camera",
                        ] {
                            if n > 1000 && variant != "nominal" && variant != "actuator" {
                                continue;
                            }
                            let mut cfg = SwarmConfig {
                                integrator,
                                monitor,
                                threads,
                                k_p: 2.0,
                                k_theta: 0.7,
                                leaders: leaders(f, motion),
                                ..SwarmConfig::default()
                            };
                            let fault = |target, robot| Fault {
                                target,
                                robot,
                                axes: Axes::Both,
                                signal: Signal::Sine {
                                    amplitude: 0.5,
                                    frequency_hz: 1.0,
                                    phase_rad: 0.1,
                                },
                                start_s: 0.02,
                                end_s: 2.0,
                            };
                            match variant {
                                "actuator" => {
                                    cfg.faults = (0..n)
                                        .step_by(3)
                                        .map(|r| fault(FaultTarget::Actuator, r))
                                        .collect()
                                }
                                "sensor" => {
                                    cfg.faults = vec![fault(FaultTarget::Sensor, 1)];
                                }
                                "full" => {
                                    cfg.faults = vec![
                                        fault(FaultTarget::Sensor, 2),
                                        fault(FaultTarget::Actuator, 1),
                                    ];
                                    cfg.observer = Some(ObserverConfig::default());
                                    cfg.adaptive = Some(AdaptiveConfig::default());
                                }
                                "relative" => cfg.sensing = Sensing::Relative,
                                "relative-full" => {
                                    cfg.sensing = Sensing::Relative;
                                    cfg.faults = vec![
                                        fault(FaultTarget::Sensor, 2),
                                        fault(FaultTarget::Actuator, 1),
                                    ];
                                    cfg.observer = Some(ObserverConfig::default());
                                    cfg.adaptive = Some(AdaptiveConfig::default());
                                }
                                "camera" => {
                                    cfg.sensing = Sensing::Relative;
                                    let g = f.graph();
                                    let edges = g.edges();
                                    let on = |k: usize, effect| CameraFault {
                                        tail: edges[k % edges.len()].tail,
                                        head: edges[k % edges.len()].head,
                                        axes: Axes::Both,
                                        effect,
                                        start_s: 0.05,
                                        end_s: 1.5,
                                    };
                                    cfg.camera_faults = vec![
                                        on(
                                            0,
                                            CameraEffect::Offset(Signal::Ramp { slope_per_s: 0.3 }),
                                        ),
                                        on(1, CameraEffect::Dropout),
                                        on(
                                            2,
                                            CameraEffect::Spoof {
                                                rate_mps: 0.5,
                                                max_m: 1.0,
                                            },
                                        ),
                                    ];
                                }
                                _ => {}
                            }
                            let dg = digest(f, &cfg, steps);
                            println!(
                                "{shape} {mname} {integrator:?} monitor={monitor} threads={threads} {variant} {dg:016x}"
                            );
                        }
                    }
                }
            }
        }
    }
}
