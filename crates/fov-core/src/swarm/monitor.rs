//! The Lyapunov monitor of the swarm: [`Monitor`], the values it reports, and the functions
//! that fill the fields depending on the state only ([`state_monitor`]) and both parts after
//! the first stage of a step ([`both_monitors`]); the vector-field part is
//! [`Dynamics::monitor`].

use crate::config::Monitor;
use crate::step::{Dynamics, EdgeExtremes, ObserverExtremes, Workspace, formation_error_m};
use nalgebra::Vector2;

/// [`Dynamics::monitor`] and [`state_monitor`] after the first stage of a step. On a parallel
/// step the two run side by side on the pool; each is the same sequential code either way, so
/// every field is the same bit for bit on any number of threads.
pub(super) fn both_monitors(
    d: &Dynamics,
    t_s: f64,
    x: &[f64],
    k1: &[f64],
    ws: &Workspace,
    mon: &mut Monitor,
) {
    if ws.parallel() {
        let mut state = *mon;
        rayon::join(
            || d.monitor(t_s, x, k1, ws, mon),
            || state_monitor(d, x, ws, &mut state),
        );
        mon.min_side_distance_m = state.min_side_distance_m;
        mon.max_formation_error_m = state.max_formation_error_m;
        mon.max_e_tilde_m = state.max_e_tilde_m;
        mon.max_estimate_error_m = state.max_estimate_error_m;
    } else {
        d.monitor(t_s, x, k1, ws, mon);
        state_monitor(d, x, ws, mon);
    }
}

/// The monitor fields that depend on the state only: the smallest side distance over the
/// desired edges (true positions) and the observer's largest residual and estimate error.
///
/// `ws` holds the headings of `x` and the fault values at its time: the first stage of the step
/// has just been evaluated. The edges' extremes come from the workspace when the FOV test that
/// ended the last step found them ([`Workspace::state_extremes`]), the observer's from the
/// workspace when that first stage found them ([`Workspace::observer_extremes`]).
pub(crate) fn state_monitor(d: &Dynamics, x: &[f64], ws: &Workspace, mon: &mut Monitor) {
    let ext = ws
        .state_extremes
        .unwrap_or_else(|| edge_extremes(d, x, |i| ws.heading(i)));
    mon.min_side_distance_m = ext.min_side_distance_m;
    mon.max_formation_error_m = ext.max_formation_error_m;
    let obs = ws
        .observer_extremes
        .unwrap_or_else(|| observer_extremes(d, x, ws));
    mon.max_e_tilde_m = obs.max_e_tilde_m;
    mon.max_estimate_error_m = obs.max_estimate_error_m;
}

/// The observer's extremes of the state `x` ([`ObserverExtremes`]; zero without an observer),
/// with the sensor faults' values of `ws`: $\tilde e_i = \hat p_i - \bar p_i - \hat\delta_i$
/// with $\hat p_i = p_i + \delta^p_i$, as the per-robot phase computes them.
fn observer_extremes(d: &Dynamics, x: &[f64], ws: &Workspace) -> ObserverExtremes {
    let lay = d.layout;
    let mut ext = ObserverExtremes::default();
    if let Some((p_bar, d_hat)) = lay.observer_states(x) {
        // The poses, p̄ and δ̂ of the state cut once, walked robot by robot.
        let poses = x[..3 * lay.n].chunks_exact(3);
        let robots = poses.zip(p_bar.iter().zip(d_hat));
        for (i, (s, (pb, dh))) in robots.enumerate() {
            let p = Vector2::new(s[0], s[1]);
            let measured = p + d.sensor_total_of_stage(i, ws);
            let p_bar = Vector2::new(pb[0], pb[1]);
            let d_hat = Vector2::new(dh[0], dh[1]);
            ext.add(measured - p_bar - d_hat, p - p_bar);
        }
    }
    ext
}

/// The edges' extremes of the state `x` (true positions), the desired edges folded in index
/// order, with `heading(i)` the unit heading of robot i that the step uses
/// ([`Dynamics::unit_heading`]): $\min_e \min_k \delta_k(p_i, h_i, p_j)$ and
/// $\max_e \lVert p_i + L_d h_i - p_j \rVert$.
pub(super) fn edge_extremes(
    d: &Dynamics,
    x: &[f64],
    heading: impl Fn(usize) -> Vector2<f64>,
) -> EdgeExtremes {
    let fov = &d.cfg.potentials.fov;
    let lay = d.layout;
    let ld = d.cfg.potentials.lookahead_m;
    let mut ext = EdgeExtremes::default();
    for edge in d.graph.edges() {
        let (p_i, p_j) = (lay.pos(x, edge.tail), lay.pos(x, edge.head));
        let h = heading(edge.tail);
        let dist = fov.side_distances_at_heading(&p_i, h, &p_j);
        ext.add(&dist, formation_error_m(&p_i, h, &p_j, ld));
    }
    ext
}

#[cfg(test)]
mod tests {
    use crate::formation;
    use crate::geometry::Fov;
    use crate::swarm::{Leader, LeaderMotion, ObserverConfig, Swarm, SwarmConfig};

    /// The extremes the phased step's last FOV test keeps for the next monitor are the ones the
    /// monitor computes itself, bit for bit, on one and on three threads (a chain long enough
    /// to be split).
    #[test]
    fn the_kept_edge_extremes_are_the_computed_ones() {
        let n = 5000;
        let f = formation::chain(n, 3.9, &Fov::default(), 0.5).unwrap();
        let mut found = Vec::new();
        for threads in [1, 3] {
            let cfg = SwarmConfig {
                threads,
                observer: Some(ObserverConfig::default()),
                leaders: vec![Leader {
                    robot: n - 1,
                    motion: LeaderMotion::Velocity {
                        vx_mps: -3.0,
                        vy_mps: 1.0,
                        yaw_rate_rps: 0.05,
                    },
                }],
                ..SwarmConfig::default()
            };
            let mut swarm = Swarm::new(cfg, f.graph(), &f.poses).unwrap();
            assert_eq!(
                swarm.ws.state_extremes, None,
                "nothing is known before a step"
            );
            let mut per_step = Vec::new();
            for _ in 0..3 {
                swarm.step().unwrap();
                let kept = swarm
                    .ws
                    .state_extremes
                    .expect("kept by the step's FOV test");
                let mut fresh = swarm.clone();
                fresh.ws.state_extremes = None;
                let m = *fresh.evaluate_monitor().unwrap();
                assert_eq!(
                    kept.min_side_distance_m.to_bits(),
                    m.min_side_distance_m.to_bits()
                );
                assert_eq!(
                    kept.max_formation_error_m.to_bits(),
                    m.max_formation_error_m.to_bits()
                );
                let read = *swarm.evaluate_monitor().unwrap();
                assert_eq!(read, m);
                per_step.push(kept.max_formation_error_m);
            }
            found.push(per_step);
        }
        assert_eq!(found[0], found[1], "one thread and three");
        // The leader comes back toward its follower, whose formation error grows every step.
        assert!(found[0].windows(2).all(|w| w[0] < w[1]), "{:?}", found[0]);
    }

    /// The observer's extremes the per-robot phase finds in the first stage of a step are the
    /// ones the state monitor computes from the state itself, bit for bit, on one and on three
    /// threads, Euler and RK4: a chain long enough to be split, sensor ramps of different
    /// slopes on every 7th robot (the residuals grow apart) and constant actuator faults on
    /// every 5th (the true positions leave the estimates). They are not kept past the step.
    #[test]
    fn the_kept_observer_extremes_are_the_computed_ones() {
        use crate::faults::{Axes, Fault, FaultTarget, Signal};
        use crate::swarm::Integrator;
        let n = 5000;
        let f = formation::chain(n, 3.9, &Fov::default(), 0.5).unwrap();
        let faults: Vec<Fault> = (0..n)
            .step_by(7)
            .map(|robot| Fault {
                target: FaultTarget::Sensor,
                robot,
                axes: Axes::Both,
                signal: Signal::Ramp {
                    slope_per_s: 0.01 * (1 + robot % 13) as f64,
                },
                start_s: 0.0,
                end_s: f64::INFINITY,
            })
            .chain((0..n).step_by(5).map(|robot| Fault {
                target: FaultTarget::Actuator,
                robot,
                axes: Axes::X,
                signal: Signal::Constant {
                    value: 0.02 * (1 + robot % 11) as f64,
                },
                start_s: 0.0,
                end_s: f64::INFINITY,
            }))
            .collect();
        let mut found = Vec::new();
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            for threads in [1, 3] {
                let cfg = SwarmConfig {
                    threads,
                    integrator,
                    observer: Some(ObserverConfig::default()),
                    faults: faults.clone(),
                    monitor: true,
                    ..SwarmConfig::default()
                };
                let mut swarm = Swarm::new(cfg, f.graph(), &f.poses).unwrap();
                let mut per_step = Vec::new();
                for _ in 0..4 {
                    // The state and fault values of the step's first stage.
                    let mut start = swarm.clone();
                    start.evaluate_monitor().unwrap();
                    let computed = super::observer_extremes(&start.dynamics, &start.x, &start.ws);
                    swarm.step().unwrap();
                    assert_eq!(swarm.ws.observer_extremes, None, "not kept past the step");
                    let m = swarm.monitor();
                    assert_eq!(m.max_e_tilde_m.to_bits(), computed.max_e_tilde_m.to_bits());
                    assert_eq!(
                        m.max_estimate_error_m.to_bits(),
                        computed.max_estimate_error_m.to_bits()
                    );
                    per_step.push((m.max_e_tilde_m, m.max_estimate_error_m));
                }
                // From the second step on the faults have moved the measurements off p̄ + δ̂ and
                // the true positions off p̄.
                let later = &per_step[1..];
                assert!(
                    later.iter().all(|&(e, d)| e > 0.0 && d > 0.0),
                    "{per_step:?}"
                );
                found.push(per_step);
            }
        }
        assert_eq!(found[0], found[1], "Euler: one thread and three");
        assert_eq!(found[2], found[3], "RK4: one thread and three");
    }

    /// `Swarm::min_side_distance_m` is the monitor's value at the current state, bit for bit:
    /// on the fused path (the plain law), the phased one (an observer) and the fast kernel, at
    /// the start and after steps that move every robot.
    #[test]
    fn the_min_side_distance_is_the_monitors() {
        let f = formation::chain(7, 3.9, &Fov::default(), 0.5).unwrap();
        let leader = Leader {
            robot: 6,
            motion: LeaderMotion::Velocity {
                vx_mps: -0.8,
                vy_mps: 0.6,
                yaw_rate_rps: 0.3,
            },
        };
        let configs = [
            SwarmConfig::default(),
            SwarmConfig {
                observer: Some(ObserverConfig::default()),
                ..SwarmConfig::default()
            },
            SwarmConfig {
                kernel: crate::swarm::Kernel::Fast,
                ..SwarmConfig::default()
            },
        ];
        for base in configs {
            let cfg = SwarmConfig {
                leaders: vec![leader.clone()],
                ..base
            };
            let mut swarm = Swarm::new(cfg, f.graph(), &f.poses).unwrap();
            let mut seen = Vec::new();
            for _ in 0..4 {
                let direct = swarm.min_side_distance_m();
                let m = *swarm.clone().evaluate_monitor().unwrap();
                assert_eq!(direct.to_bits(), m.min_side_distance_m.to_bits());
                seen.push(direct);
                for _ in 0..25 {
                    swarm.step().unwrap();
                }
            }
            assert!(seen.iter().all(|d| d.is_finite()), "{seen:?}");
            assert!(
                seen.windows(2).all(|w| w[0] != w[1]),
                "the state moved: {seen:?}"
            );
        }
    }
}
