//! Cross-crate integration tests: scenarios run through fov-sim, checked with fov-core's algebra.

mod adaptive;
mod import_cycles;
mod inputs;
mod integrators;
mod kernel;
mod matlab;
mod nominal;
mod observer;
mod resilience;
mod reuse;
mod robot_split;
mod robot_split_detector;
mod threads;

/// Every leader of `f` driven at 0.1 m/s along +x, turning at `yaw_rate_rps`.
pub(crate) fn velocity_leaders(
    f: &fov_core::formation::Formation,
    yaw_rate_rps: f64,
) -> Vec<fov_core::swarm::Leader> {
    f.leaders
        .iter()
        .map(|&robot| fov_core::swarm::Leader {
            robot,
            motion: fov_core::swarm::LeaderMotion::Velocity {
                vx_mps: 0.1,
                vy_mps: 0.0,
                yaw_rate_rps,
            },
        })
        .collect()
}
