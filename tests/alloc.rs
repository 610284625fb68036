//! The step allocates nothing: a counting global allocator around `Swarm::step`.

use fov_core::Fov;
use fov_core::formation;
use fov_core::swarm::{
    Integrator, Kernel, Leader, LeaderMotion, ObserverConfig, Swarm, SwarmConfig,
};
use fov_sim::scenario::Scenario;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Allocations made by this thread (tests run on parallel threads; each counts its own).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

fn bump() {
    // `try_with`: the allocator may run while thread-locals are being torn down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_in_steps(name: &str, integrator: &str, steps: usize) -> usize {
    allocations_with(name, integrator, steps, true)
}

fn allocations_with(name: &str, integrator: &str, steps: usize, monitor: bool) -> usize {
    let mut sc = Scenario::builtin(name).unwrap();
    sc.integrator = serde_json::from_value(serde_json::json!(integrator)).unwrap();
    let b = sc.build().unwrap();
    let config = SwarmConfig {
        monitor,
        ..b.config
    };
    let s = Swarm::new(config, b.graph, &b.poses).unwrap();
    allocations_of(s, steps)
}

fn allocations_of(mut s: Swarm, steps: usize) -> usize {
    s.step().unwrap();
    let before = count();
    for _ in 0..steps {
        s.step().unwrap();
    }
    count() - before
}

#[test]
fn the_step_after_set_faults_allocates_nothing() {
    let b = Scenario::builtin("paper").unwrap().build().unwrap();
    let mut s = Swarm::new(b.config, b.graph, &b.poses).unwrap();
    s.step().unwrap();
    // Twice the faults: the per-fault buffer of the step grows in `set_faults`, not in a step.
    let mut faults = s.config().faults.clone();
    faults.extend(faults.clone());
    s.set_faults(faults).unwrap();
    let before = count();
    for _ in 0..100 {
        s.step().unwrap();
    }
    assert_eq!(
        count() - before,
        0,
        "allocations in the steps after set_faults"
    );
}

#[test]
fn step_allocates_nothing() {
    for (name, integrator) in [
        ("paper-nominal", "euler"),
        ("paper-nominal", "rk4"),
        ("paper-adaptive", "euler"),
        ("paper", "euler"),
        ("paper", "rk4"),
        ("paper-relative", "euler"),
        ("paper-relative", "rk4"),
        ("paper-detector", "euler"),
        ("paper-detector", "rk4"),
        ("matlab-n5", "euler"),
    ] {
        let n = allocations_in_steps(name, integrator, 500);
        assert_eq!(n, 0, "{name} ({integrator}): {n} allocations in 500 steps");
        let n = allocations_with(name, integrator, 500, false);
        assert_eq!(n, 0, "{name} ({integrator}, monitor off): {n} allocations");
    }
    // Every remaining mode on a generated swarm: adaptive + observer + faults with RK4, the
    // in-edge feed-forward, the MATLAB feed-forward, spring and lag.
    for name in [
        "matlab-n4",
        "matlab-n3",
        "paper-seed-observer",
        "adaptive-diamond",
    ] {
        for integ in ["euler", "rk4"] {
            if name.starts_with("matlab") && integ == "rk4" {
                continue; // the MATLAB lag is Euler only
            }
            let n = allocations_in_steps(name, integ, 200);
            assert_eq!(n, 0, "{name} ({integ}): {n} allocations");
        }
    }
}

/// Every built-in scenario, with each integrator it accepts, the monitor on and off, and the
/// fast arithmetic where its configuration takes it: no step after the first allocates. (The
/// list above names the modes; this one keeps a new built-in from escaping the test.)
#[test]
fn every_builtin_in_every_mode_allocates_nothing() {
    use fov_sim::scenario::{IntegratorKind, KernelKind};
    let mut checked = 0;
    for (name, _) in fov_sim::scenario::BUILTINS {
        for integrator in [IntegratorKind::Euler, IntegratorKind::Rk4] {
            for kernel in [KernelKind::Exact, KernelKind::Fast] {
                for monitor in [true, false] {
                    let mut sc = Scenario::builtin(name).unwrap();
                    sc.integrator = integrator;
                    sc.kernel = kernel;
                    // A configuration the scenario refuses (the MATLAB lag with RK4, the fast
                    // arithmetic with the full law) is not a mode of the step.
                    let Ok(b) = sc.build() else { continue };
                    let config = SwarmConfig {
                        monitor,
                        ..b.config
                    };
                    let Ok(s) = Swarm::new(config, b.graph, &b.poses) else {
                        continue;
                    };
                    let n = allocations_of(s, 300);
                    assert_eq!(
                        n, 0,
                        "{name} ({integrator:?}, {kernel:?}, monitor {monitor}): {n} allocations in 300 steps"
                    );
                    checked += 1;
                }
            }
        }
    }
    // Every built-in runs with Euler, the exact arithmetic and both monitor settings at least.
    assert!(
        checked >= 2 * fov_sim::scenario::BUILTINS.len(),
        "only {checked} modes checked"
    );
}

/// A swarm large enough to split into parallel chunks, on `threads` threads.
fn large(threads: usize, integrator: Integrator, observer: bool) -> Swarm {
    let fov = Fov::default();
    let f = formation::chain(5_000, 4.0, &fov, 0.5).unwrap();
    let config = SwarmConfig {
        threads,
        integrator,
        observer: observer.then(ObserverConfig::default),
        leaders: vec![Leader {
            robot: f.leaders[0],
            motion: LeaderMotion::Velocity {
                vx_mps: 0.1,
                vy_mps: 0.0,
                yaw_rate_rps: 0.0,
            },
        }],
        ..SwarmConfig::default()
    };
    Swarm::new(config, f.graph(), &f.poses).unwrap()
}

#[test]
fn large_sequential_step_allocates_nothing() {
    for integ in [Integrator::Euler, Integrator::Rk4] {
        let n = allocations_of(large(1, integ, true), 50);
        assert_eq!(n, 0, "{integ:?}: {n} allocations in 50 steps");
        // The fast arithmetic, with and without the monitor.
        for monitor in [true, false] {
            let s = large(1, integ, false);
            let cfg = SwarmConfig {
                kernel: Kernel::Fast,
                monitor,
                ..s.config().clone()
            };
            let f = formation::chain(5_000, 4.0, &Fov::default(), 0.5).unwrap();
            let s = Swarm::new(cfg, f.graph(), &f.poses).unwrap();
            let n = allocations_of(s, 50);
            assert_eq!(n, 0, "fast {integ:?} (monitor {monitor}): {n} allocations");
        }
    }
}

#[test]
fn parallel_step_allocates_at_most_rayons_queue_blocks() {
    // The calling thread hands each step to the pool through rayon's injector queue, which
    // takes a fresh block of memory about every 60 jobs; the step itself allocates nothing.
    for integ in [Integrator::Euler, Integrator::Rk4] {
        let n = allocations_of(large(2, integ, false), 200);
        assert!(n <= 200 / 30, "{integ:?}: {n} allocations in 200 steps");
    }
}

#[test]
fn the_counter_counts() {
    // Guard against a counter that never moves: a Vec allocation is seen.
    let before = count();
    let v: Vec<u64> = std::hint::black_box(vec![1, 2, 3]);
    assert!(count() > before);
    drop(v);
}

#[test]
fn the_network_allocates_nothing_after_construction() {
    use fov_core::network::{History, Link, Network};
    use fov_core::swarm::NetworkConfig;
    let config = NetworkConfig {
        rate_hz: 30.0,
        delay_s: 0.04,
        jitter_s: 0.1,
        loss: 0.3,
        seed: 4,
    };
    let net = Network::new(config, 0.01).unwrap();
    let mut links: Vec<Link> = (0..6)
        .flat_map(|i| {
            (0..6)
                .filter(move |&j| j != i)
                .map(move |j| Link::new(i, j))
        })
        .collect();
    let mut history: Vec<History<[f64; 2]>> = (0..6)
        .map(|_| History::new(net.max_age_steps(), [0.0; 2]))
        .collect();
    let before = count();
    let mut read = 0.0;
    for k in 0..5000u64 {
        for (i, h) in history.iter_mut().enumerate() {
            h.push([k as f64, i as f64]);
        }
        for link in &mut links {
            link.poll(&net, k);
            // With losses the held message may be older than the history (then `None`).
            if let Some(v) = link
                .held(k)
                .and_then(|d| history[link.sender()].get(d.send_step))
            {
                read += v[0];
            }
        }
    }
    assert_eq!(count() - before, 0, "allocations in 5000 polled steps");
    assert!(read > 0.0);
}

#[test]
fn gauss_markov_noise_and_the_estimated_detector_allocate_nothing() {
    // paper-detector with its faults replaced by Gauss–Markov noise on every sensor and camera
    // and the noise estimate on: past its warm-up (1500 steps, 15 windows) nothing allocates.
    let mut sc = Scenario::builtin("paper-detector").unwrap();
    let text = toml::to_string(&sc).unwrap();
    let i = text.find("[[faults]]").unwrap();
    let j = text[i..].find("[adaptive]").map(|j| i + j).unwrap();
    let text = format!(
        "{}{}{}",
        &text[..i],
        "[[faults]]\ntarget = \"sensor\"\nrobots = [1, 2, 3, 4, 5, 6]\nsignal = \"gauss_markov\"\nstd_dev = 0.01\ntau_s = 0.1\n\n[[faults]]\ntarget = \"camera\"\nedges = [[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]]\nsignal = \"gauss_markov\"\nstd_dev = 0.01\ntau_s = 0.05\nperiod_s = 0.02\n\n",
        &text[j..]
    )
    .replace("[detector]", "[sensing]\nmodel = \"relative\"\n\n[detector]\nnoise = \"estimated\"");
    sc = toml::from_str(&text).unwrap();
    sc.integrator = serde_json::from_value(serde_json::json!("rk4")).unwrap();
    let b = sc.build().unwrap();
    assert!(b.config.faults.iter().all(|f| f.signal.is_noise()));
    let mut s = Swarm::new(b.config, b.graph, &b.poses).unwrap();
    for _ in 0..1500 {
        s.step().unwrap();
    }
    assert_eq!(allocations_of(s, 500), 0);
}

/// `paper-detector` with relative sensing, 1 cm noise on every measurement, a camera bias of
/// 0.3 m on edge 5-1 from 10 s to 20 s instead of the paper's faults, `[reaction]` and a lossy
/// `[network]` (10 Hz, 0.1 s delay, 0.03 s jitter, 20 % loss).
fn reacting_over_a_lossy_network() -> Swarm {
    let t = fov_sim::scenario::builtin_text("paper-detector").unwrap();
    let i = t.find("# Section VI").unwrap();
    let j = t.find("[adaptive]").unwrap();
    let mut s = t[..i].replace("t_final_s = 250.0", "t_final_s = 40.0");
    s.push_str(
        "[[faults]]\ntarget = \"camera\"\nedges = [[5, 1]]\nsignal = \"constant\"\naxes = \"y\"\n\
         value = 0.3\nstart_s = 10.0\nend_s = 20.0\n\n\
         [[faults]]\ntarget = \"sensor\"\nrobots = [1, 2, 3, 4, 5, 6]\nsignal = \"noise\"\n\
         std_dev = 0.01\nseed = 11\n\n\
         [[faults]]\ntarget = \"camera\"\nedges = [[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]]\n\
         signal = \"noise\"\nstd_dev = 0.01\nseed = 12\n\n\
         [sensing]\nmodel = \"relative\"\n\n",
    );
    s.push_str(&t[j..]);
    s.push_str(
        "\n[reaction]\nhold_s = 3.0\n\n[network]\nrate_hz = 10.0\ndelay_s = 0.1\n\
         jitter_s = 0.03\nloss = 0.2\nseed = 5\n",
    );
    let b = Scenario::from_toml_str(&s, "reacting-lossy")
        .unwrap()
        .build()
        .unwrap();
    Swarm::new(b.config, b.graph, &b.poses).unwrap()
}

#[test]
fn detector_reactions_and_a_lossy_network_allocate_nothing_per_step_even_when_recording() {
    let mut s = reacting_over_a_lossy_network();
    // Warm-up: the first windows, every link has delivered.
    for _ in 0..300 {
        s.step().unwrap();
    }
    let alarms_before = s.detector().unwrap().alarms().len();
    let mut allocating_steps = Vec::new();
    let mut recording_steps = 0;
    while s.t_s() < 40.0 - 1e-9 {
        let records = |s: &Swarm| {
            let r = s.reactions().unwrap().records();
            let ended = r.iter().filter(|x| x.t_end_s.is_some()).count();
            (s.detector().unwrap().alarms().len(), r.len(), ended)
        };
        let was = records(&s);
        let before = count();
        s.step().unwrap();
        let made = count() - before;
        // An alarm raised, a reaction started or one ended in this step.
        let recorded = records(&s) != was;
        recording_steps += usize::from(recorded);
        if made > 0 {
            allocating_steps.push((s.t_s(), made, recorded));
        }
    }
    // The bias raised an alarm over the lossy network, and the reaction started and ended.
    let r = s.reactions().unwrap().records();
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(r[0].t_end_s.is_some(), "{r:?}");
    assert!(s.detector().unwrap().alarms().len() > alarms_before);
    // At least the step that raised the alarm and started the reaction, and the one that ended
    // it.
    assert!(recording_steps >= 2, "{recording_steps} steps recorded");
    // Records go into preallocated vectors: not even the recording steps allocate.
    assert!(
        allocating_steps.is_empty(),
        "(t_s, allocations, recorded) of the steps that allocated: {allocating_steps:?}"
    );
}

/// Whether a record vector that starts with `first` slots and doubles grew between lengths
/// `before` and `after` (a push at length = capacity reallocates).
fn grew(first: usize, before: usize, after: usize) -> bool {
    let mut cap = first;
    while cap < after {
        if cap >= before {
            return true;
        }
        cap *= 2;
    }
    false
}

#[test]
fn many_alarms_and_reactions_allocate_only_when_their_record_vectors_grow() {
    // 1 cm noise on every measurement (the detector's sigmas) and tests that fire in about
    // half the windows (p = 0.5 per test and window): alarms and reactions start and end all
    // the time.
    let t = fov_sim::scenario::builtin_text("paper-detector").unwrap();
    let text = format!(
        "{}\n[reaction]\nhold_s = 1.0\n\n\
         [[faults]]\ntarget = \"sensor\"\nrobots = [1, 2, 3, 4, 5, 6]\nsignal = \"noise\"\n\
         std_dev = 0.01\nseed = 11\n\n\
         [[faults]]\ntarget = \"camera\"\nedges = [[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]]\n\
         signal = \"noise\"\nstd_dev = 0.01\nseed = 12\n",
        t.replace("t_final_s = 250.0", "t_final_s = 400.0").replace(
            "false_alarms_per_hour = 0.01",
            "false_alarms_per_hour = 1e12"
        )
    );
    let b = Scenario::from_toml_str(&text, "alarming")
        .unwrap()
        .build()
        .unwrap();
    let mut s = Swarm::new(b.config, b.graph, &b.poses).unwrap();
    for _ in 0..300 {
        s.step().unwrap();
    }
    let lens = |s: &Swarm| {
        (
            s.detector().unwrap().alarms().len(),
            s.reactions().unwrap().records().len(),
        )
    };
    let mut unexplained = Vec::new();
    let mut growth_allocations = 0;
    while s.t_s() < 400.0 - 1e-9 {
        let was = lens(&s);
        let before = count();
        s.step().unwrap();
        let made = count() - before;
        let now = lens(&s);
        // The detector's alarms start with 256 slots, the reactions' records with 64.
        if grew(256, was.0, now.0) || grew(64, was.1, now.1) {
            growth_allocations += made;
        } else if made > 0 {
            unexplained.push((s.t_s(), made, was, now));
        }
    }
    let (alarms, reactions) = lens(&s);
    assert!(
        alarms > 512 && reactions > 128,
        "{alarms} alarms, {reactions} reactions"
    );
    assert!(unexplained.is_empty(), "{unexplained:?}");
    // At most one reallocation per doubling of each vector. The vectors are not sized to their
    // caps (`MAX_ALARMS`, `MAX_REACTIONS`: 10 000 each), so past 256 alarms or 64 reactions
    // the step that records one more reallocates (here 849 alarms and 495 reactions: 5 times).
    assert!(growth_allocations <= 12, "{growth_allocations}");
}

/// A vector step of the leader task's environments (`fov_sim::env`, the batched
/// `fov/Leader-v0`) allocates nothing once the batch is made: the action, the integration steps,
/// the observation and the record; only a reset does (it clones the run at t = 0).
#[test]
fn the_leader_tasks_environment_step_allocates_nothing() {
    use fov_sim::env::{LeaderBatch, LeaderTask};
    use fov_sim::run::{RunOptions, Runner};
    let mut sc = Scenario::builtin("paper-nominal").unwrap();
    sc.monitor = false;
    sc.t_final_s = 100.0;
    let initial = Runner::new(sc.build().unwrap(), &RunOptions::streaming(0));
    let task = LeaderTask {
        leader: 3,
        substeps: 10,
        max_episode_steps: 1_000,
        max_speed_mps: 0.5,
        max_yaw_rate_rps: 0.5,
        goal_radius_m: 0.3,
        edge_penalty: 1.0,
        goal_bonus: 10.0,
    };
    let mut batch = LeaderBatch::new(task, initial, 4).unwrap();
    let d = LeaderTask::obs_len(6, 5);
    let mut obs = vec![0.0f32; 4 * d];
    let never = || false;
    let (task, initial, envs) = batch.split();
    for (env, o) in envs.iter_mut().zip(obs.chunks_mut(d)) {
        LeaderBatch::reset_env(task, initial, env, [30.0, 0.0], o);
    }
    let before = count();
    for k in 0..50 {
        let a = [0.3, 0.1 * f64::from(k % 3), -0.2];
        for (env, o) in envs.iter_mut().zip(obs.chunks_mut(d)) {
            let r = LeaderBatch::step_env(task, initial, env, a, [0.0; 2], o, &never).unwrap();
            assert!(!r.unwrap().terminated, "the episode goes on");
        }
    }
    assert_eq!(count() - before, 0);
    assert!(envs.iter().all(|e| e.runner().steps_taken() == 500));
    // The counter sees this code's allocations: a reset clones the run.
    let before = count();
    LeaderBatch::reset_env(task, initial, &mut envs[0], [30.0, 0.0], &mut obs[..d]);
    assert!(count() > before);
    assert_eq!(envs[0].runner().steps_taken(), 0);
}

/// The formation task's step (every robot's command, the integration steps, the observations,
/// the rewards and the record of every agent) allocates nothing; only a reset does.
#[test]
fn the_formation_tasks_environment_step_allocates_nothing() {
    use fov_sim::agents::{AgentOutputs, FormationBatch, FormationTask};
    use fov_sim::run::{RunOptions, Runner};
    use fov_sim::scenario::{LeaderSection, MotionKind};
    let mut sc = Scenario::builtin("paper-nominal").unwrap();
    sc.monitor = false;
    sc.t_final_s = 100.0;
    sc.leaders = (1..=6)
        .map(|robot| LeaderSection {
            robot,
            motion: MotionKind::Velocity,
            velocity: Some([0.0; 3]),
            speed_mps: None,
            turns: Vec::new(),
        })
        .collect();
    let initial = Runner::new(sc.build().unwrap(), &RunOptions::streaming(0));
    let task = FormationTask {
        substeps: 10,
        max_cycles: 1_000,
        max_speed_mps: 0.5,
        max_yaw_rate_rps: 0.5,
        edge_penalty: 1.0,
        formation_weight: 0.5,
    };
    let d = FormationTask::obs_len(&initial);
    let mut batch = FormationBatch::new(task, initial, 3).unwrap();
    let (mut obs, mut reward, mut error, mut lost) = (
        vec![0.0f32; 6 * d],
        vec![0.0; 6],
        vec![0.0; 6],
        vec![0u32; 6],
    );
    let mut out = AgentOutputs {
        obs: &mut obs,
        reward: &mut reward,
        formation_error_m: &mut error,
        edges_lost: &mut lost,
    };
    let never = || false;
    let (task, initial, envs) = batch.split();
    for env in envs.iter_mut() {
        FormationBatch::reset_env(task, initial, env, &mut out);
    }
    let before = count();
    for k in 0..40 {
        let a: Vec<f64> = (0..18)
            .map(|c| 0.1 * f64::from((c + k) % 5) - 0.2)
            .collect();
        let base = count();
        for env in envs.iter_mut() {
            let r = FormationBatch::step_env(task, initial, env, &a, &mut out, &never).unwrap();
            assert!(!r.unwrap().terminated, "the episode goes on");
        }
        // The actions vector above is the test's own allocation.
        assert_eq!(count(), base);
    }
    assert!(count() - before <= 40, "only the test's action vectors");
    assert!(envs.iter().all(|e| e.runner().steps_taken() == 400));
    let before = count();
    FormationBatch::reset_env(task, initial, &mut envs[0], &mut out);
    assert!(count() > before);
}
