//! `fov world`, `fov robot` and `fov deploy` (cargo feature `deploy`): the split by robot
//! (docs/deploy.md) with the world and the robots in processes of their own, Zenoh peers on
//! TCP, in lockstep or in real time.
//!
//! In lockstep the world's outputs (`--csv`, `--json`, `--out`) are those of `fov run`: the
//! world process feeds an in-process [`Runner`] of the same scenario, step by step, as its
//! recorder, and after every step compares the Runner's poses with the deployed world's in
//! every bit; a difference stops the world with an error naming the step and the robot. In
//! real time the trajectory is the deployment's own: the world writes its poses, its own log
//! ([`crate::log::DeployLog`]) and a summary of what it can know
//! ([`crate::deploy::summary::RealtimeSummary`]).

use super::Status;
use crate::deploy::summary::{PoseMonitor, realtime_summary, section, silent_alarms};
use crate::deploy::{Mode, Net, WorldRun, hosted, run_robots, run_world_observed, run_world_with};
use crate::log::{DeployLog, LogOptions, McapSink};
use crate::output::{CsvKind, CsvSink};
use crate::run::{RowSink, RunOptions, Runner};
use crate::scenario::{Built, Scenario};
use anyhow::{Context, Result, anyhow, bail};
use fov_core::robot::World;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The exit status of a deployment in which a robot's process died (its outputs are complete).
pub const ROBOT_DIED: Status = 4;

/// The network flags of `fov world` and `fov robot`.
#[derive(clap::Args)]
pub struct NetArgs {
    /// The loopback TCP ports of the parties: the world's, then each robot process's
    /// (1 + ⌈n / K⌉ ports).
    #[arg(long, value_name = "P0,P1,...", value_delimiter = ',', required_unless_present_any = ["listen", "connect"], conflicts_with_all = ["listen", "connect"])]
    pub ports: Vec<u16>,
    /// Instead of --ports: a Zenoh endpoint this party listens on (`tcp/HOST:PORT`; repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Instead of --ports: a Zenoh endpoint of another party to connect to (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// The run's name in every Zenoh key (`fov/<run>/...`).
    #[arg(long, value_name = "NAME", default_value = "fov")]
    pub run: String,
    /// Seconds a party waits for every other at the start, and for any one message it needs,
    /// before it stops with an error.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    pub timeout_s: f64,
    /// Robots a robot process hosts (K); every party of a run must be given the same K.
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub robots_per_process: usize,
    /// Real time instead of lockstep (every party of a run must be given the same mode).
    #[arg(long)]
    pub realtime: bool,
    /// Real time: seconds a neighbour's messages (a robot's commands, for the world) may stop
    /// before it counts as silent.
    #[arg(long, value_name = "S", default_value_t = 0.5)]
    pub silent_after_s: f64,
    /// Authenticate every Zenoh link with this TOML file: `user`, `password` (this party's)
    /// and `dictionary_file` (the users it accepts, one `user:password` a line). Without it any
    /// process that reaches the endpoints may connect and publish (docs/deploy.md, "Who may
    /// talk to a robot").
    #[arg(long, value_name = "FILE")]
    pub auth: Option<PathBuf>,
    /// Exit (status 1) as soon as this process's parent is no longer the process PID: `fov
    /// deploy` passes its own, so that its children end when it dies, even by SIGKILL.
    #[arg(long, value_name = "PID", hide = true)]
    pub exit_with_parent: Option<u32>,
}

/// With `--exit-with-parent PID`, a thread that ends the process once its parent is no longer
/// PID (the parent died and the process was reparented), checked every 100 ms.
fn watch_parent(args: &NetArgs, who: String) {
    let Some(pid) = args.exit_with_parent else {
        return;
    };
    std::thread::spawn(move || {
        loop {
            if std::os::unix::process::parent_id() != pid {
                eprintln!("error: {who}: its parent `fov deploy` (process {pid}) is gone");
                std::process::exit(1);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    });
}

/// The output flags of `fov world` and `fov deploy`.
#[derive(clap::Args, Clone)]
pub struct OutArgs {
    /// Write the MCAP log to this file: in lockstep `fov run --out`'s, in real time the
    /// world's own (docs/deploy.md, "The real-time log"); without it no log is written.
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_log")]
    pub out: Option<PathBuf>,
    /// Write no MCAP log (the default of a deployment; accepted for `fov run`'s flags).
    #[arg(long)]
    pub no_log: bool,
    /// Write the true poses, one row per step: t,x1,y1,th1,... (as `fov run --csv`).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Print exactly one JSON object (the summary) on stdout.
    #[arg(long)]
    pub json: bool,
}

impl OutArgs {
    fn to_args(&self) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(p) = &self.out {
            v.extend(["--out".to_string(), p.display().to_string()]);
        }
        if let Some(p) = &self.csv {
            v.extend(["--csv".to_string(), p.display().to_string()]);
        }
        if self.json {
            v.push("--json".into());
        }
        v
    }
}

/// The flags of `fov world`.
#[derive(clap::Args)]
pub struct WorldArgs {
    /// Built-in name or path to a .toml scenario.
    pub scenario: String,
    #[command(flatten)]
    pub net: NetArgs,
    #[command(flatten)]
    pub outputs: OutArgs,
}

/// The flags of `fov robot`.
#[derive(clap::Args)]
pub struct RobotArgs {
    /// Built-in name or path to a .toml scenario.
    pub scenario: String,
    /// The robot, 1 to n (with --robots-per-process K, the first of the K robots the process
    /// hosts: 1, K + 1, 2K + 1, ...).
    #[arg(long, value_name = "I")]
    pub id: u64,
    #[command(flatten)]
    pub net: NetArgs,
}

/// The flags of `fov deploy`.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("mode").required(true).args(["lockstep", "realtime"])))]
pub struct DeployArgs {
    /// Built-in name or path to a .toml scenario.
    pub scenario: String,
    /// The world waits for every robot's command of a stage before the next: the trajectory
    /// is `fov run`'s bit for bit.
    #[arg(long)]
    pub lockstep: bool,
    /// The world steps on the wall clock at dt; each robot acts on the newest data it has.
    #[arg(long)]
    pub realtime: bool,
    /// Robots a robot process hosts (K): ⌈n / K⌉ robot processes.
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub robots_per_process: usize,
    /// Real time: seconds a neighbour's messages may stop before it counts as silent.
    #[arg(long, value_name = "S", default_value_t = 0.5)]
    pub silent_after_s: f64,
    #[command(flatten)]
    pub outputs: OutArgs,
    /// Seconds a party waits for every other at the start, and for any one message.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    pub timeout_s: f64,
    /// Pass `--auth FILE` on to the world and every robot, so that every link between them is
    /// authenticated. Without it the exchange on loopback is unauthenticated: any process of
    /// this machine that finds the ports may connect, read every message and publish commands
    /// and measurements.
    #[arg(long, value_name = "FILE")]
    pub auth: Option<PathBuf>,
}

/// The scenario, built, and refused with the field's name if the split does not carry it.
fn load(scenario: &str) -> Result<Built> {
    if scenario == "-" {
        bail!(
            "SCENARIO: expected a built-in name or a .toml file, found `-` (every process of a deployment reads the scenario itself)"
        );
    }
    let built = Scenario::load(scenario)?.build()?;
    World::new(built.config.clone(), built.graph.clone(), &built.poses)
        .map_err(|e| anyhow!("{scenario}: {e}"))?;
    Ok(built)
}

fn seconds(flag: &str, v: f64) -> Result<Duration> {
    if !(v.is_finite() && v > 0.0 && v <= 86_400.0) {
        bail!("{flag}: expected seconds in (0, 86400], found {v}");
    }
    Ok(Duration::from_secs_f64(v))
}

fn mode_of(realtime: bool, silent_after_s: f64, built: &Built) -> Result<Mode> {
    if !realtime {
        return Ok(Mode::Lockstep);
    }
    if fov_core::robot::stage_count(built.config.integrator) != 1 {
        bail!(
            "--realtime: expected a scenario with integrator = \"euler\", found \"rk4\" (a stage of RK4 needs the world's state in mid-step)"
        );
    }
    Ok(Mode::Realtime {
        silent_after: seconds("--silent-after-s", silent_after_s)?,
    })
}

fn check_k(k: usize, robots: usize) -> Result<()> {
    if k == 0 || k > robots {
        bail!("--robots-per-process: expected K between 1 and the {robots} robots, found {k}");
    }
    Ok(())
}

fn net(args: &NetArgs, robots: usize, party: usize) -> Result<Net> {
    check_k(args.robots_per_process, robots)?;
    let parties = 1 + robots.div_ceil(args.robots_per_process);
    let explicit = !(args.listen.is_empty() && args.connect.is_empty());
    if explicit {
        for e in args.listen.iter().chain(&args.connect) {
            if !e.starts_with("tcp/") || e.contains('"') {
                bail!("--listen/--connect: expected a TCP endpoint tcp/HOST:PORT, found `{e}`");
            }
        }
    } else {
        if args.ports.len() != parties {
            bail!(
                "--ports: expected {parties} ports (the world's and one per robot process), found {}",
                args.ports.len()
            );
        }
        let port = args.ports[party];
        if let Err(e) = std::net::TcpListener::bind(("127.0.0.1", port)) {
            let whose = if party == 0 {
                "the world's".to_string()
            } else {
                format!("robot process {party}'s")
            };
            bail!("--ports: {whose} port {port} cannot be listened on: {e}");
        }
    }
    let timeout = seconds("--timeout-s", args.timeout_s)?;
    let auth = auth_file(args.auth.as_deref())?;
    if args.run.is_empty() || args.run.contains(['/', '*', '$', '?', '#']) {
        bail!(
            "--run: expected a name without `/`, `*`, `$`, `?`, `#`, found `{}`",
            args.run
        );
    }
    Ok(Net {
        run: args.run.clone(),
        ports: if explicit {
            vec![0; parties]
        } else {
            args.ports.clone()
        },
        timeout,
        endpoints: explicit.then(|| crate::deploy::Endpoints {
            listen: args.listen.clone(),
            connect: args.connect.clone(),
        }),
        robots_per_party: args.robots_per_process,
        auth,
    })
}

/// The auth file of `--auth`, read and checked.
fn auth_file(path: Option<&std::path::Path>) -> Result<Option<crate::deploy::Auth>> {
    path.map(|p| crate::deploy::Auth::from_file(p).map_err(|e| anyhow!("--auth {e:#}")))
        .transpose()
}

/// `fov world`: the world over Zenoh.
pub fn world(args: WorldArgs) -> Result<Status> {
    let mut built = load(&args.scenario)?;
    let n = built.graph.robots();
    let net = net(&args.net, n, 0)?;
    let mode = mode_of(args.net.realtime, args.net.silent_after_s, &built)?;
    watch_parent(&args.net, "the world".into());
    if let Some(w) = built.first_step_warning() {
        built.warnings.push(w);
    }
    if matches!(mode, Mode::Realtime { .. }) {
        // In real time the deployment puts `[network]` on the robots' law messages.
        built
            .warnings
            .retain(|w| w.code != "network-without-detector");
    }
    for w in &built.warnings {
        eprintln!("warning: {}: {w}", args.scenario);
    }
    let interrupt = crate::interrupt::cooperative()
        .context("cannot install the SIGINT/SIGTERM/SIGHUP handlers")?;
    stop_on_stdin_close(&args.net, &interrupt);
    let o = &args.outputs;
    let (run, status) = match mode {
        Mode::Lockstep => world_lockstep(&built, &net, o, &interrupt)?,
        Mode::Realtime { .. } => world_realtime(&built, &net, mode, o, &interrupt)?,
    };
    if let Some(code) = interrupt.exit_status() {
        return Ok(code);
    }
    if !run.lost.is_empty() {
        let lost: Vec<String> = run
            .lost
            .iter()
            .map(|i| format!("robot {}", i + 1))
            .collect();
        eprintln!(
            "error: the process of {} died during the run; the outputs are complete{}",
            lost.join(", "),
            run.stopped
                .as_ref()
                .map_or(String::new(), |s| format!(" up to where it stopped: {s}"))
        );
        return Ok(ROBOT_DIED);
    }
    Ok(status)
}

#[derive(serde::Serialize)]
struct WithOutputs<'a, S: serde::Serialize> {
    #[serde(flatten)]
    summary: &'a S,
    outputs: std::collections::BTreeMap<&'static str, String>,
}

fn outputs_of(o: &OutArgs) -> std::collections::BTreeMap<&'static str, String> {
    let mut outputs = std::collections::BTreeMap::new();
    if let Some(p) = &o.csv {
        outputs.insert("csv", p.display().to_string());
    }
    if let Some(p) = &o.out {
        outputs.insert("log", p.display().to_string());
    }
    outputs
}

fn print_json<S: serde::Serialize>(s: &S, o: &OutArgs) -> Result<()> {
    let text = serde_json::to_string(&WithOutputs {
        summary: s,
        outputs: outputs_of(o),
    })?;
    println!("{text}");
    Ok(())
}

/// The lockstep world with the Runner as its recorder (module docs).
fn world_lockstep(
    built: &Built,
    net: &Net,
    o: &OutArgs,
    interrupt: &crate::interrupt::Interrupt,
) -> Result<(WorldRun, Status)> {
    let n = built.graph.robots();
    let mut poses = o
        .csv
        .as_ref()
        .map(|p| {
            CsvSink::create(p, CsvKind::Poses, n)
                .with_context(|| format!("--csv {}: cannot create the CSV file", p.display()))
        })
        .transpose()?;
    let mut mcap = o
        .out
        .as_ref()
        .map(|p| {
            McapSink::create(p, built, &LogOptions::default())
                .with_context(|| format!("--out {}", p.display()))
        })
        .transpose()?;
    let mut sinks: Vec<&mut dyn RowSink> = Vec::new();
    if let Some(s) = poses.as_mut() {
        sinks.push(s);
    }
    if let Some(s) = mcap.as_mut() {
        sinks.push(s);
    }
    let every = u64::from(!sinks.is_empty());
    let mut runner = Runner::new(built.clone(), &RunOptions::streaming(every));
    let run = run_world_with(built, net, built.steps, Mode::Lockstep, &mut |w| {
        runner.advance(1, &mut sinks).map_err(|e| anyhow!("{e}"))?;
        if let Some(stop) = runner.stopped() {
            bail!(
                "the recorder stopped at t = {} s: {}",
                stop.t_s,
                stop.reason
            );
        }
        let want = &runner.swarm().state()[..3 * n];
        if let Some(k) = (0..3 * n).find(|&k| want[k].to_bits() != w.poses()[k].to_bits()) {
            bail!(
                "step {}: robot {}'s pose differs from the simulator's ({} != {})",
                w.steps(),
                k / 3 + 1,
                w.poses()[k],
                want[k]
            );
        }
        Ok(interrupt.requested().is_none())
    })?;
    let result = runner.finish(&mut sinks).map_err(|e| anyhow!("{e}"))?;
    let mut s = result.summary;
    // The robots' detectors raise the simulator's alarms, each robot its own.
    if run.stopped.is_none() && run.reports.iter().all(Option::is_some) {
        let raised: u64 = run.reports.iter().flatten().map(|r| r.alarms).sum();
        if raised != s.alarms.len() as u64 {
            bail!(
                "the robots' detectors raised {raised} alarms, the simulator's {}",
                s.alarms.len()
            );
        }
    }
    s.alarms.extend(silent_alarms(&run.silences, 0.0));
    let status = u8::from(s.stopped.is_some()) * 3;
    #[derive(serde::Serialize)]
    struct Lockstep<'a> {
        #[serde(flatten)]
        summary: &'a crate::Summary,
        command_age_s: crate::deploy::ages::AgeSummary,
        deploy: crate::deploy::summary::DeploySection,
    }
    let full = Lockstep {
        summary: &s,
        command_age_s: run.ages.summary(),
        deploy: section(&run, Mode::Lockstep, net.robots_per_party, false),
    };
    if o.json {
        print_json(&full, o)?;
    } else {
        super::run::print_summary(&s);
        print_deploy(&full.command_age_s, &full.deploy);
        print_outputs(o);
    }
    Ok((run, status))
}

fn print_deploy(age: &crate::deploy::ages::AgeSummary, d: &crate::deploy::summary::DeploySection) {
    println!(
        "  deploy ({}, {} robot processes): command age p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms; {} samples received, {} ignored",
        d.mode,
        d.processes,
        age.p50 * 1e3,
        age.p99 * 1e3,
        age.max * 1e3,
        d.messages_received,
        d.messages_ignored.total()
    );
    if !d.lost_robots.is_empty() {
        println!("  robots whose process died: {:?}", d.lost_robots);
    }
}

fn print_outputs(o: &OutArgs) {
    for (k, v) in outputs_of(o) {
        println!("  {k}: {v}");
    }
}

/// The real-time world: its own poses to the CSV (through `fov run`'s [`CsvSink`]), its log
/// ([`DeployLog`]), and the summary of what it can know.
fn world_realtime(
    built: &Built,
    net: &Net,
    mode: Mode,
    o: &OutArgs,
    interrupt: &crate::interrupt::Interrupt,
) -> Result<(WorldRun, Status)> {
    let n = built.graph.robots();
    let mut csv = o
        .csv
        .as_ref()
        .map(|p| {
            CsvSink::create(p, CsvKind::Poses, n)
                .with_context(|| format!("--csv {}: cannot create the CSV file", p.display()))
        })
        .transpose()?;
    let silent_after_s = match mode {
        Mode::Realtime { silent_after } => silent_after.as_secs_f64(),
        Mode::Lockstep => 0.0,
    };
    let mut log = o
        .out
        .as_ref()
        .map(|p| {
            let about = [
                ("mode", "realtime".to_string()),
                ("robots_per_process", net.robots_per_party.to_string()),
                ("silent_after_s", format!("{silent_after_s:?}")),
            ];
            DeployLog::create(p, built, &LogOptions::default(), &about)
                .with_context(|| format!("--out {}", p.display()))
        })
        .transpose()?;
    let mut row = crate::run::Trajectory::new(n, built.graph.edge_count());
    let mut write_row = |csv: &mut CsvSink, t_s: f64, poses: &[f64]| {
        row.clear();
        row.t_s.push(t_s);
        row.pose.extend_from_slice(poses);
        csv.row(&row).map_err(|e| anyhow!("{e}"))
    };
    let mut monitor = PoseMonitor::new(built);
    let x0: Vec<f64> = built.poses.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    monitor.observe(0.0, &x0);
    if let Some(c) = csv.as_mut() {
        write_row(c, 0.0, &x0)?;
    }
    let started = Instant::now();
    let run = run_world_observed(built, net, built.steps, mode, &mut |w, tick, run| {
        monitor.observe(w.t_s(), w.poses());
        if let Some(c) = csv.as_mut() {
            write_row(c, w.t_s(), w.poses())?;
        }
        if let Some(l) = log.as_mut() {
            l.step(w.poses(), tick, run)?;
        }
        Ok(interrupt.requested().is_none())
    })?;
    if let Some(c) = csv.as_mut() {
        c.close().with_context(|| {
            format!(
                "--csv {}: writing the poses",
                o.csv
                    .as_ref()
                    .map_or(String::new(), |p| p.display().to_string())
            )
        })?;
    }
    let s = realtime_summary(
        built,
        &run,
        &monitor,
        mode,
        net.robots_per_party,
        started.elapsed().as_secs_f64(),
    );
    if let Some(l) = log.as_mut() {
        l.close(
            &run,
            &WithOutputs {
                summary: &s,
                outputs: outputs_of(o),
            },
        )?;
    }
    if o.json {
        print_json(&s, o)?;
    } else {
        println!(
            "scenario {}: {} robots in real time, {} steps of {} s",
            s.scenario, s.robots, s.steps, s.dt_s
        );
        println!(
            "  edges kept: {}; min side distance {:.4} m; max formation error {:.4} m",
            s.edges_kept, s.min_side_distance_m, s.max_formation_error_m
        );
        s.print_alarms();
        print_deploy(&s.command_age_s, &s.deploy);
        print_outputs(o);
    }
    Ok((run, 0))
}

/// `fov robot`: the controllers of the robot process that starts at robot I.
pub fn robot(args: RobotArgs) -> Result<Status> {
    let built = load(&args.scenario)?;
    let n = built.graph.robots();
    let k = args.net.robots_per_process;
    check_k(k, n)?;
    if args.id < 1 || args.id > n as u64 || !(args.id - 1).is_multiple_of(k as u64) {
        let expected = if k == 1 {
            format!("a robot of {} between 1 and {n}", args.scenario)
        } else {
            format!("the first robot of a process of {k} (1, {}, ...)", k + 1)
        };
        bail!("--id: expected {expected}, found {}", args.id);
    }
    let party = 1 + ((args.id - 1) as usize / k) as u32;
    let net = net(&args.net, n, party as usize)?;
    let mode = mode_of(args.net.realtime, args.net.silent_after_s, &built)?;
    let range = hosted(&net, n, party);
    watch_parent(
        &args.net,
        format!("robots {}..={}", range.start + 1, range.end),
    );
    run_robots(&built, &net, party, built.steps, mode)?;
    Ok(0)
}

/// `count` loopback ports free at the time of asking.
fn free_ports(count: usize) -> Result<Vec<u16>> {
    let listeners = (0..count)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0"))
        .collect::<std::io::Result<Vec<_>>>()
        .context("finding free loopback ports")?;
    listeners
        .iter()
        .map(|l| Ok(l.local_addr()?.port()))
        .collect()
}

/// With `--exit-with-parent` (a child of `fov deploy`), a thread that asks the world to stop
/// and finish its outputs (as SIGTERM would) when its standard input closes: `fov deploy`
/// closes it on SIGINT/SIGTERM/SIGHUP, and it closes when `fov deploy` dies.
fn stop_on_stdin_close(args: &NetArgs, interrupt: &crate::interrupt::Interrupt) {
    if args.exit_with_parent.is_none() {
        return;
    }
    let interrupt = interrupt.clone();
    std::thread::spawn(move || {
        let mut sink = [0u8; 64];
        let mut stdin = std::io::stdin();
        while matches!(std::io::Read::read(&mut stdin, &mut sink), Ok(k) if k > 0) {}
        interrupt.request(15);
    });
}

/// `fov deploy`: one `fov world` and ⌈n / K⌉ `fov robot` child processes of this executable,
/// each in its own process group, waited for. A robot process that dies is reported (exit
/// status [`ROBOT_DIED`]) while the world finishes the run; a world that fails stops every
/// robot; SIGINT/SIGTERM/SIGHUP asks the world to finish its outputs and stops the robots.
pub fn deploy(args: DeployArgs) -> Result<Status> {
    let timeout = seconds("--timeout-s", args.timeout_s)?;
    auth_file(args.auth.as_deref())?;
    let built = load(&args.scenario)?;
    let n = built.graph.robots();
    let k = args.robots_per_process;
    check_k(k, n)?;
    mode_of(args.realtime, args.silent_after_s, &built)?;
    let processes = n.div_ceil(k);
    let ports = free_ports(processes + 1)?;
    let ports_arg = ports
        .iter()
        .map(u16::to_string)
        .collect::<Vec<_>>()
        .join(",");
    let run = format!("deploy-{}", std::process::id());
    let exe = std::env::current_exe().context("finding the fov executable")?;
    let interrupt = crate::interrupt::cooperative()
        .context("cannot install the SIGINT/SIGTERM/SIGHUP handlers")?;
    let parent = std::process::id().to_string();
    let mut common: Vec<std::ffi::OsString> = Vec::new();
    if let Some(p) = &args.auth {
        common.extend(["--auth".into(), p.clone().into_os_string()]);
    }
    let fixed = [
        "--ports".to_string(),
        ports_arg,
        "--run".into(),
        run,
        "--timeout-s".into(),
        timeout.as_secs_f64().to_string(),
        "--robots-per-process".into(),
        k.to_string(),
        "--exit-with-parent".into(),
        parent,
    ];
    common.extend(fixed.into_iter().map(Into::into));
    if args.realtime {
        common.extend([
            "--realtime".into(),
            "--silent-after-s".into(),
            args.silent_after_s.to_string().into(),
        ]);
    }
    let spawn = |sub: &[String], stdin: Stdio, stdout: Stdio| -> Result<Child> {
        use std::os::unix::process::CommandExt;
        Command::new(&exe)
            .args(sub)
            .args(&common)
            .stdin(stdin)
            .stdout(stdout)
            .process_group(0)
            .spawn()
            .with_context(|| format!("starting `{} {}`", exe.display(), sub.join(" ")))
    };
    let mut world_args = vec!["world".to_string(), args.scenario.clone()];
    world_args.extend(args.outputs.to_args());
    let mut world = spawn(&world_args, Stdio::piped(), Stdio::inherit())?;
    // Closing the world's standard input asks it to finish its outputs and stop.
    let mut world_stdin = world.stdin.take();
    let mut robots: Vec<(String, Child)> = Vec::new();
    let kill_all = |robots: &mut Vec<(String, Child)>| {
        for (_, c) in robots.iter_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    };
    for p in 0..processes {
        let first = p * k + 1;
        let sub = [
            "robot".to_string(),
            args.scenario.clone(),
            "--id".into(),
            first.to_string(),
        ];
        let name = if k == 1 {
            format!("robot {first}")
        } else {
            format!("robots {first}..={}", (first + k - 1).min(n))
        };
        match spawn(&sub, Stdio::null(), Stdio::null()) {
            Ok(c) => robots.push((name, c)),
            Err(e) => {
                kill_all(&mut robots);
                let _ = world.kill();
                let _ = world.wait();
                return Err(e);
            }
        }
    }
    let mut running = vec![true; robots.len()];
    let mut died: Vec<String> = Vec::new();
    let mut asked_world = false;
    loop {
        if interrupt.requested().is_some() && !asked_world {
            drop(world_stdin.take());
            asked_world = true;
        }
        if let Some(status) = world.try_wait()? {
            // The world is done: the robots end on its `done`, or are stopped.
            let deadline = Instant::now() + Duration::from_secs(5);
            for (k, (name, c)) in robots.iter_mut().enumerate() {
                while running[k] && Instant::now() < deadline {
                    if let Some(s) = c.try_wait()? {
                        running[k] = false;
                        if !s.success() && !died.contains(name) {
                            died.push(format!("{name} ({s})"));
                        }
                    } else {
                        std::thread::sleep(Duration::from_millis(20));
                    }
                }
            }
            kill_all(&mut robots);
            if let Some(code) = interrupt.exit_status() {
                eprintln!(
                    "interrupted: the world finished its outputs and the robots were stopped"
                );
                return Ok(code);
            }
            return match status.code() {
                Some(0) if died.is_empty() => Ok(0),
                Some(0) => {
                    eprintln!("error: {} exited with an error", died.join(", "));
                    Ok(1)
                }
                Some(c) if c == i32::from(ROBOT_DIED) => Ok(ROBOT_DIED),
                _ => {
                    let also = if died.is_empty() {
                        String::new()
                    } else {
                        format!(" ({} had exited with an error)", died.join(", "))
                    };
                    bail!("the world exited with {status}{also}; the robots were stopped")
                }
            };
        }
        for (k, (name, c)) in robots.iter_mut().enumerate() {
            if running[k]
                && let Some(status) = c.try_wait()?
            {
                running[k] = false;
                if !status.success() {
                    eprintln!("{name} exited with {status}; the world goes on without it");
                    died.push(format!("{name} ({status})"));
                }
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
