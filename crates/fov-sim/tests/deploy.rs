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
        robots_per_party: 1,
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

#[test]
fn forged_replayed_and_foreign_samples_are_ignored_counted_and_change_nothing() {
    use fov_sim::deploy::{Mode, run_world_with};
    use zenoh::Wait;
    let name = "paper-nominal";
    let steps = 300;
    let built = Scenario::builtin(name).unwrap().build().unwrap();
    let n = built.graph.robots();
    let net = Net {
        run: format!("test-{}-intruder", std::process::id()),
        ports: free_ports(n + 1),
        timeout: Duration::from_secs(20),
        endpoints: None,
        robots_per_party: 1,
        auth: None,
    };
    // An intruder connected to every party: it replays every command of robot 1 as it came, a
    // copy claiming another sender, a copy of another scenario, and bytes that are no sample.
    // It opens before the parties listen, so it retries its links every 50 ms (Zenoh's default
    // backs off to 4 s, and a loaded machine once ran the whole run before the first link).
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    c.insert_json5("listen/endpoints", "[]").unwrap();
    let parties: Vec<String> = net
        .ports
        .iter()
        .map(|p| format!("\"tcp/127.0.0.1:{p}\""))
        .collect();
    c.insert_json5("connect/endpoints", &format!("[{}]", parties.join(",")))
        .unwrap();
    c.insert_json5(
        "connect/retry",
        "{ period_init_ms: 50, period_max_ms: 50, period_increase_factor: 1.0 }",
    )
    .unwrap();
    let intruder = zenoh::open(c).wait().unwrap();
    let key = format!("fov/{}/command/0", net.run);
    let (tx, rx) = std::sync::mpsc::channel::<Vec<u8>>();
    let _sub = intruder
        .declare_subscriber(&key)
        .callback(move |s| {
            let _ = tx.send(s.payload().to_bytes().into_owned());
        })
        .wait()
        .unwrap();
    let hash = fov_sim::deploy::envelope::run_hash(&built, Mode::Lockstep, 1);
    let forged_so_far = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let forger = {
        let (intruder, key) = (intruder.clone(), key.clone());
        let forged_so_far = forged_so_far.clone();
        std::thread::spawn(move || {
            let mut forged = 0;
            let mut seen = std::collections::BTreeSet::new();
            while let Ok(bytes) = rx.recv_timeout(Duration::from_secs(5)) {
                // Robot 1's own samples only (not the intruder's, which it hears too).
                let genuine = bytes.len() > 40
                    && bytes[2..10] == hash.to_le_bytes()
                    && bytes[10..14] == 1u32.to_le_bytes();
                // Each once: the intruder hears its own replay too.
                if !genuine || !seen.insert(bytes[22..30].to_vec()) {
                    continue;
                }
                let mut other_sender = bytes.clone();
                other_sender[10..14].copy_from_slice(&3u32.to_le_bytes());
                let mut other_scenario = bytes.clone();
                other_scenario[2] ^= 0xff;
                for b in [bytes, other_sender, other_scenario, b"hello".to_vec()] {
                    intruder.put(&key, b).wait().unwrap();
                }
                forged += 1;
                forged_so_far.store(forged, std::sync::atomic::Ordering::SeqCst);
            }
            forged
        })
    };
    let robots: Vec<_> = (0..n)
        .map(|i| {
            let (b, net) = (built.clone(), net.clone());
            std::thread::spawn(move || run_robot(&b, &net, i, steps))
        })
        .collect();
    // The world holds each step 20 ms until the intruder has replayed a dozen commands (for
    // at most 20 s in all), so that its links, not the machine's load, decide what it hears.
    let started = std::time::Instant::now();
    let mut pace = |_: &_| {
        if forged_so_far.load(std::sync::atomic::Ordering::SeqCst) < 12
            && started.elapsed() < Duration::from_secs(20)
        {
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(true)
    };
    let run = run_world_with(&built, &net, steps, Mode::Lockstep, &mut pace).unwrap();
    for r in robots {
        r.join().unwrap().unwrap();
    }
    let forged = forger.join().unwrap();
    assert!(forged > 10, "the intruder saw {forged} commands");
    let i = run.ignored;
    assert!(
        i.sequence > 0 && i.sender > 0 && i.scenario > 0 && i.malformed > 0,
        "{i:?}"
    );
    let mut swarm = Swarm::new(built.config, built.graph, &built.poses).unwrap();
    for _ in 0..steps {
        swarm.step().unwrap();
    }
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(run.world.poses()), bits(&swarm.state()[..3 * n]));
}
