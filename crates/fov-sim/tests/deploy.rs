//! The split by robot over Zenoh (`--features deploy`): a world and one robot per thread, each
//! its own Zenoh peer on loopback TCP, in lockstep, give `Swarm::step`'s trajectory bit for bit.
#![cfg(feature = "deploy")]

use fov_core::swarm::Swarm;
use fov_sim::deploy::{Net, run_robot, run_world};
use fov_sim::scenario::Scenario;
use std::time::Duration;

/// `count` loopback ports free at the time of asking.
fn free_ports(count: usize) -> Vec<u16> {
    let listeners: Vec<_> = (0..count)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0").unwrap())
        .collect();
    listeners
        .iter()
        .map(|l| l.local_addr().unwrap().port())
        .collect()
}

/// Runs `name` for `steps` steps over Zenoh and returns the state assembled from the world's
/// poses and the robots' controllers (gains, observers), next to the swarm's state.
fn deployed(name: &str, steps: u64) -> (Vec<f64>, Vec<f64>) {
    let built = Scenario::builtin(name).unwrap().build().unwrap();
    let n = built.graph.robots();
    let net = Net {
        run: format!("test-{}-{name}", std::process::id()),
        ports: free_ports(n + 1),
        timeout: Duration::from_secs(20),
        endpoints: None,
        auth: None,
    };
    let robots: Vec<_> = (0..n)
        .map(|i| {
            let (b, net) = (built.clone(), net.clone());
            std::thread::spawn(move || run_robot(&b, &net, i, steps))
        })
        .collect();
    let world = run_world(&built, &net, steps).unwrap();
    let mut x = world.poses().to_vec();
    let mut observers = Vec::new();
    for r in robots {
        let c = r.join().unwrap().unwrap();
        assert_eq!(c.steps(), steps);
        x.extend_from_slice(c.gains());
        observers.extend(c.observer());
    }
    x.extend(observers.iter().flat_map(|(p, _)| [p.x, p.y]));
    x.extend(observers.iter().flat_map(|(_, d)| [d.x, d.y]));
    let mut swarm = Swarm::new(built.config, built.graph, &built.poses).unwrap();
    for _ in 0..steps {
        swarm.step().unwrap();
    }
    (x, swarm.state().to_vec())
}

#[test]
fn paper_nominal_over_zenoh_in_lockstep_is_the_swarm_bit_for_bit() {
    let (got, want) = deployed("paper-nominal", 300);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&got), bits(&want));
    // The robots moved: the comparison is not of the initial poses.
    let b = Scenario::builtin("paper-nominal").unwrap().build().unwrap();
    assert_ne!(got[0], b.poses[0].x);
}

#[test]
fn paper_over_zenoh_in_lockstep_is_the_swarm_bit_for_bit() {
    // Adaptive gains (five rounds a stage: the gradient terms and the shares cross too), the
    // observer, a sensor attack and actuator faults.
    let (got, want) = deployed("paper", 200);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&got), bits(&want));
}

#[test]
fn paper_relative_over_zenoh_in_lockstep_is_the_swarm_bit_for_bit() {
    // The law reads the cameras' z_ij, which the world's measurements carry.
    let (got, want) = deployed("paper-relative", 200);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&got), bits(&want));
}
