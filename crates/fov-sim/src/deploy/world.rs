//! The world as a party: each stage's measurements out, the robots' commands in, the poses
//! integrated, in lockstep or on the wall clock.

use super::ages::Ages;
use super::envelope::{Body, Control, Ignored};
use super::party::{Inbox, Incoming, Shared, barrier, party_of};
use super::{Mode, Net, Silence};
use crate::scenario::Built;
use anyhow::{Context, Result, bail};
use fov_core::robot::{Command, Message, World};
use nalgebra::Vector2;
use std::time::{Duration, Instant};

/// What the world did in one real-time step k, handed to the observer of
/// [`run_world_observed`] after the step (in lockstep only `step` is set).
#[derive(Debug, Clone, Default)]
pub struct Tick {
    /// The step k: its measurements went out at $t_k = k\,\Delta t$, its commands were
    /// integrated to $t_{k+1}$.
    pub step: u64,
    /// Per robot, the position measurement $\hat p_i$ it sent (m, world).
    pub measured_m: Vec<Vector2<f64>>,
    /// Per robot, the actuators' disturbance $\delta^u_i$ it sent (m/s, world).
    pub actuator_offset_mps: Vec<Vector2<f64>>,
    /// Per robot, the camera's $z_{ij}$ of each out-edge in edge order (body frame of i, m;
    /// `None`: the camera saw nothing); empty with absolute sensing.
    pub camera_m: Vec<Vec<Option<Vector2<f64>>>>,
    /// Per robot, what the world integrated it with.
    pub integrated: Vec<Integrated>,
}

/// What the world integrated a robot with over one real-time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integrated {
    /// Its newest command, which answered the measurement of step `command.step`, `age_s`
    /// after that measurement went out (the age counted in `command_age_s`).
    Command {
        /// The command (its `step` is the step it answered).
        command: Command,
        /// Seconds from the answered measurement's sending to the integration.
        age_s: f64,
    },
    /// Held still: no command yet.
    HeldNoCommand,
    /// Held still: its process's liveliness token is lost.
    HeldLost,
    /// Held still: its newest command came longer than `--silent-after-s` ago.
    HeldStale,
}

impl Integrated {
    /// Whether the robot was held still.
    pub fn held(&self) -> bool {
        !matches!(self, Self::Command { .. })
    }
}

/// Robot `robot`'s account at the end ([`Control::Report`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RobotReport {
    /// Steps it acted on.
    pub steps: u64,
    /// Its gains at the end (out-edges in edge order).
    pub gains: Vec<f64>,
    /// Samples it admitted.
    pub received: u64,
    /// Samples it ignored.
    pub ignored: Ignored,
    /// Alarms its detector raised.
    pub alarms: u64,
    /// Real time with `[network]`: its neighbours' messages seen, lost by the injected loss,
    /// its broadcasts at `rate_hz`, and its messages the rate kept back.
    pub injected: [u64; 4],
    /// Real time with a detector: its detector's counts.
    pub detector: fov_core::robot::RealtimeCounts,
    /// Real time with reactions: those its own view of the alarms started.
    pub reactions: Vec<fov_core::swarm::Reaction>,
}

/// What the world ends with.
#[derive(Debug)]
pub struct WorldRun {
    /// The world at the end.
    pub world: World,
    /// The ages of the commands the world integrated with.
    pub ages: Ages,
    /// Per robot, its report, if it sent one.
    pub reports: Vec<Option<RobotReport>>,
    /// The `silent` alarms the robots raised and cleared, in the order they came.
    pub silences: Vec<Silence>,
    /// Real time: the alarms the robots' detectors raised, in the order they came.
    pub detected: Vec<fov_core::detector::Alarm>,
    /// Per robot: steps the world held it still (no command it could use).
    pub held_steps: Vec<u64>,
    /// Robots whose process's liveliness token was lost during the run.
    pub lost: Vec<usize>,
    /// Why the run ended before its last step (lockstep: a robot's process was lost).
    pub stopped: Option<String>,
    /// Real time: steps whose tick the world itself reached late (more than a step behind).
    pub late_steps: u64,
    /// What the world's gate ignored.
    pub ignored: Ignored,
    /// Samples the world admitted.
    pub received: u64,
}

/// The world of `built` for `steps` steps over `net`, in `mode`, calling `after_step(&world)`
/// after every step (the world's poses are then those at the step's end): `Ok(false)` ends
/// the run there (an interrupt: [`WorldRun::stopped`] says so), an error stops the world.
///
/// # Errors
/// A party missing at the start beyond the timeout, a party of another scenario, an error of
/// the step, or (lockstep) a command missing beyond the timeout.
pub fn run_world_with(
    built: &Built,
    net: &Net,
    steps: u64,
    mode: Mode,
    after_step: &mut dyn FnMut(&World) -> Result<bool>,
) -> Result<WorldRun> {
    run_world_observed(built, net, steps, mode, &mut |w, _, _| after_step(w))
}

/// [`run_world_with`] with an observer that is also handed, after every step, what the world
/// did in it ([`Tick`], real time) and the run so far (its `silences`, `lost`, `held_steps`).
///
/// # Errors
/// As [`run_world_with`].
pub fn run_world_observed(
    built: &Built,
    net: &Net,
    steps: u64,
    mode: Mode,
    after_step: &mut dyn FnMut(&World, &Tick, &WorldRun) -> Result<bool>,
) -> Result<WorldRun> {
    let mut world = World::new(built.config.clone(), built.graph.clone(), &built.poses)?;
    let n = world.robots();
    let parties = net.parties(n);
    if net.ports.len() != parties {
        bail!(
            "{} ports for a world and {} robot processes",
            net.ports.len(),
            parties - 1
        );
    }
    if matches!(mode, Mode::Realtime { .. }) && world.stages() != 1 {
        bail!(
            "--realtime: expected a scenario with integrator = \"euler\", found \"rk4\" (a stage of RK4 needs the world's state in mid-step)"
        );
    }
    let shared = Shared::open(
        net,
        0,
        super::envelope::run_hash(built, mode, net.robots_per_party),
    )?;
    let mut inbox = Inbox::new(shared.clone(), parties);
    inbox.listen("command/*", None)?;
    inbox.listen("alarm/*", None)?;
    inbox.listen("report/*", None)?;
    inbox.listen("ready/*", None)?;
    inbox.watch_liveliness()?;
    barrier(
        &mut inbox,
        parties,
        |_| Ok(false),
        |h| h.iter().all(|&p| p == 2),
    )?;
    let mut run = WorldRun {
        world: World::new(built.config.clone(), built.graph.clone(), &built.poses)?,
        ages: Ages::default(),
        reports: vec![None; n],
        silences: Vec::new(),
        detected: Vec::new(),
        held_steps: vec![0; n],
        lost: Vec::new(),
        stopped: None,
        late_steps: 0,
        ignored: Ignored::default(),
        received: 0,
    };
    let mut alive = vec![true; parties];
    match mode {
        Mode::Lockstep => lockstep(
            &mut world, &mut inbox, &mut run, &mut alive, steps, after_step,
        )?,
        Mode::Realtime { silent_after } => realtime(
            &mut world,
            &mut inbox,
            &mut run,
            &mut alive,
            steps,
            silent_after,
            after_step,
        )?,
    }
    // The end: `done` until every living robot process has reported (or the timeout).
    let deadline = Instant::now() + net.timeout.min(Duration::from_secs(10));
    loop {
        shared.send(
            "done",
            &Body::Control(Control::Done {
                steps: world.steps(),
            }),
        )?;
        let tick = Instant::now() + Duration::from_millis(20);
        while inbox.wait_until(tick)? {}
        file_events(&mut inbox, &mut run, &mut alive, net);
        let waiting = (0..n).any(|i| run.reports[i].is_none() && alive[party_of(net, i) as usize]);
        if !waiting || Instant::now() > deadline {
            break;
        }
    }
    run.ignored = inbox.gate.ignored;
    run.received = inbox.gate.received;
    shared.close("the world")?;
    run.world = world;
    Ok(run)
}

/// Files the control messages and liveliness events that came: reports, silences, lost
/// processes.
fn file_events(inbox: &mut Inbox, run: &mut WorldRun, alive: &mut [bool], net: &Net) {
    let n = run.reports.len();
    for ev in std::mem::take(&mut inbox.events) {
        match ev {
            Incoming::Control(
                _,
                Control::Report {
                    robot,
                    steps,
                    gains,
                    received,
                    ignored,
                    alarms,
                    injected,
                    detector: d,
                    reactions,
                },
            ) => {
                if let Some(r) = run.reports.get_mut(robot as usize) {
                    *r = Some(RobotReport {
                        steps,
                        gains,
                        received,
                        ignored,
                        alarms,
                        injected,
                        detector: fov_core::robot::RealtimeCounts {
                            windows_decided: d[0],
                            windows_partial: d[1],
                            windows_skipped: d[2],
                            samples_matched: d[3],
                            samples_unmatched: d[4],
                            messages_missing: d[5],
                            messages_late: d[6],
                        },
                        reactions,
                    });
                }
            }
            Incoming::Control(
                _,
                Control::Silent {
                    robot,
                    by,
                    t_s,
                    silent_for_s,
                    cause,
                    back,
                },
            ) => run.silences.push(Silence {
                robot: robot as usize,
                by: by as usize,
                t_s,
                silent_for_s,
                cause: if cause == 0 { "liveliness" } else { "messages" },
                back,
            }),
            Incoming::Control(_, Control::Detected { alarm, .. }) => run.detected.push(alarm),
            Incoming::Alive { party, alive: a } => {
                if let Some(slot) = alive.get_mut(party as usize) {
                    // A process that reported is done: its token goes with it.
                    if *slot && !a {
                        run.lost
                            .extend((0..n).filter(|&i| {
                                party_of(net, i) == party && run.reports[i].is_none()
                            }));
                    }
                    *slot = a;
                }
            }
            _ => {}
        }
    }
}

/// Sends every robot its measurement of the stage; with `tick`, keeps what was sent.
fn publish_measurements(
    world: &mut World,
    inbox: &Inbox,
    mut tick: Option<&mut Tick>,
) -> Result<()> {
    for i in 0..world.robots() {
        let m = world.measurement(i);
        if let Some(t) = tick.as_deref_mut() {
            t.measured_m.push(m.position_m);
            t.actuator_offset_mps.push(m.actuator_offset_mps);
            if !m.camera_m.is_empty() {
                t.camera_m.push(m.camera_m.clone());
            }
        }
        inbox
            .shared
            .send_split(&format!("measure/{i}"), Message::Measurement(m))?;
    }
    Ok(())
}

/// The detector's sample of the step's end, for each robot's detector (none without one).
fn publish_detector_samples(world: &World, inbox: &Inbox) -> Result<()> {
    for i in 0..world.robots() {
        if let Some(s) = world.detector_sample(i) {
            inbox
                .shared
                .send_split(&format!("sample/{i}"), Message::DetectorSample(s))?;
        }
    }
    Ok(())
}

fn lockstep(
    world: &mut World,
    inbox: &mut Inbox,
    run: &mut WorldRun,
    alive: &mut [bool],
    steps: u64,
    after_step: &mut dyn FnMut(&World, &Tick, &WorldRun) -> Result<bool>,
) -> Result<()> {
    let n = world.robots();
    let net = inbox.shared.net.clone();
    let timeout = net.timeout;
    let mut tick = Tick::default();
    'steps: for _ in 0..steps {
        for _ in 0..world.stages() {
            let sent = Instant::now();
            publish_measurements(world, inbox, None)?;
            let (step, stage) = (world.steps(), world.stage());
            let mut commanded = vec![false; n];
            let deadline = Instant::now() + timeout;
            while commanded.iter().any(|c| !c) {
                let this = |m: &Message| matches!(m, Message::Command(c) if (c.step, c.stage) == (step, stage));
                if let Some(k) = inbox.held.iter().position(this) {
                    if let Message::Command(c) = inbox.held.remove(k) {
                        if commanded[c.robot] {
                            continue;
                        }
                        world.command(&c)?;
                        commanded[c.robot] = true;
                    }
                    continue;
                }
                file_events(inbox, run, alive, &net);
                if let Some(&i) = run.lost.iter().find(|&&i| !commanded[i]) {
                    run.stopped = Some(format!(
                        "robot {}'s process was lost at step {step} (t = {} s); lockstep cannot go on without its command",
                        i + 1,
                        world.stage_t_s()
                    ));
                    break 'steps;
                }
                if !inbox.wait_until(deadline)? && Instant::now() >= deadline {
                    let missing: Vec<String> = (0..n)
                        .filter(|&i| !commanded[i])
                        .map(|i| format!("robot {}", i + 1))
                        .collect();
                    bail!(
                        "the world: waiting for {}: no command of step {step} stage {stage} within {timeout:?}",
                        missing.join(", ")
                    );
                }
            }
            let age = sent.elapsed().as_secs_f64();
            for _ in 0..n {
                run.ages.add(age);
            }
            world.finish_stage()?;
        }
        publish_detector_samples(world, inbox)?;
        tick.step = world.steps() - 1;
        if !after_step(world, &tick, run)? {
            run.stopped = Some(format!("interrupted at t = {} s", world.t_s()));
            break;
        }
    }
    Ok(())
}

fn realtime(
    world: &mut World,
    inbox: &mut Inbox,
    run: &mut WorldRun,
    alive: &mut [bool],
    steps: u64,
    silent_after: Duration,
    after_step: &mut dyn FnMut(&World, &Tick, &WorldRun) -> Result<bool>,
) -> Result<()> {
    let n = world.robots();
    let net = inbox.shared.net.clone();
    let dt = Duration::from_secs_f64(world.dynamics().config().dt_s);
    // When the measurement of each step went out, and the newest command of each robot with
    // when it came.
    let mut sent_at: Vec<Instant> = Vec::with_capacity(steps as usize);
    let mut newest: Vec<Option<(Command, Instant)>> = vec![None; n];
    let start = Instant::now();
    let mut record = Tick::default();
    for k in 0..steps {
        let tick = start + dt * (k as u32);
        let now = Instant::now();
        if now < tick {
            std::thread::sleep(tick - now);
        } else if now > tick + dt {
            run.late_steps += 1;
        }
        sent_at.push(Instant::now());
        record.step = k;
        record.measured_m.clear();
        record.actuator_offset_mps.clear();
        record.camera_m.clear();
        record.integrated.clear();
        publish_measurements(world, inbox, Some(&mut record))?;
        let end = tick + dt;
        loop {
            for m in std::mem::take(&mut inbox.held) {
                if let Message::Command(c) = m
                    && c.robot < n
                    && c.step <= k
                    && newest[c.robot]
                        .as_ref()
                        .is_none_or(|(h, _)| c.step > h.step)
                {
                    newest[c.robot] = Some((c, Instant::now()));
                }
            }
            if !inbox.wait_until(end)? && Instant::now() >= end {
                break;
            }
        }
        file_events(inbox, run, alive, &net);
        let now = Instant::now();
        for i in 0..n {
            let living = alive[party_of(&net, i) as usize];
            let fresh = newest[i]
                .as_ref()
                .is_some_and(|(_, came)| now.duration_since(*came) <= silent_after);
            match &newest[i] {
                Some((c, _)) if living && fresh => {
                    let answered = *c;
                    let c = Command {
                        step: k,
                        stage: 0,
                        ..answered
                    };
                    let age_s = now
                        .duration_since(sent_at[answered.step as usize])
                        .as_secs_f64();
                    run.ages.add(age_s);
                    world.command(&c).context("the world")?;
                    record.integrated.push(Integrated::Command {
                        command: answered,
                        age_s,
                    });
                }
                held => {
                    world.hold(i)?;
                    run.held_steps[i] += 1;
                    record.integrated.push(if !living {
                        Integrated::HeldLost
                    } else if held.is_none() {
                        Integrated::HeldNoCommand
                    } else {
                        Integrated::HeldStale
                    });
                }
            }
        }
        world.finish_stage()?;
        publish_detector_samples(world, inbox)?;
        if !after_step(world, &record, run)? {
            run.stopped = Some(format!("interrupted at t = {} s", world.t_s()));
            break;
        }
    }
    Ok(())
}
