//! `fov world`, `fov robot` and `fov deploy` (cargo feature `deploy`): the split by robot
//! (docs/deploy.md) with the world and every robot in its own process, Zenoh peers on loopback
//! TCP, in lockstep.
//!
//! The world's outputs (`--csv`, `--json`) are those of `fov run`: the world process feeds an
//! in-process [`Runner`] of the same scenario, step by step, as its recorder, and after every
//! step compares the Runner's poses with the deployed world's in every bit; a difference stops
//! the world with an error naming the step and the robot. The rows and the summary are then the
//! Runner's, whose poses are the deployment's.

use super::Status;
use crate::deploy::{Net, run_robot, run_world_with};
use crate::output::{CsvKind, CsvSink};
use crate::run::{RowSink, RunOptions, Runner};
use crate::scenario::{Built, Scenario};
use anyhow::{Context, Result, anyhow, bail};
use fov_core::robot::World;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// The network flags of `fov world` and `fov robot`.
#[derive(clap::Args)]
pub struct NetArgs {
    /// The loopback TCP ports of the parties: the world's, then robot 1's, ..., robot n's
    /// (n + 1 ports).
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
    /// Seconds a party waits for every other at the start, and for any one message, before it
    /// stops with an error.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    pub timeout_s: f64,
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

/// The flags of `fov world`.
#[derive(clap::Args)]
pub struct WorldArgs {
    /// Built-in name or path to a .toml scenario.
    pub scenario: String,
    #[command(flatten)]
    pub net: NetArgs,
    /// Write the true poses, one row per step: t,x1,y1,th1,... (as `fov run --csv`).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Print exactly one JSON object (the summary of `fov run --json`) on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The flags of `fov robot`.
#[derive(clap::Args)]
pub struct RobotArgs {
    /// Built-in name or path to a .toml scenario.
    pub scenario: String,
    /// The robot, 1 to n.
    #[arg(long, value_name = "I")]
    pub id: u64,
    #[command(flatten)]
    pub net: NetArgs,
}

/// The flags of `fov deploy`.
#[derive(clap::Args)]
pub struct DeployArgs {
    /// Built-in name or path to a .toml scenario.
    pub scenario: String,
    /// The world waits for every robot's command of a stage before the next (the only mode so
    /// far; it gives `fov run`'s trajectory bit for bit).
    #[arg(long)]
    pub lockstep: bool,
    /// Write the true poses, one row per step: t,x1,y1,th1,... (as `fov run --csv`).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Print exactly one JSON object (the summary of `fov run --json`) on stdout.
    #[arg(long)]
    pub json: bool,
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

fn check_timeout(timeout_s: f64) -> Result<()> {
    if !(timeout_s.is_finite() && timeout_s > 0.0 && timeout_s <= 86_400.0) {
        bail!("--timeout-s: expected seconds in (0, 86400], found {timeout_s}");
    }
    Ok(())
}

fn net(args: &NetArgs, robots: usize) -> Result<Net> {
    let explicit = !(args.listen.is_empty() && args.connect.is_empty());
    if explicit {
        for e in args.listen.iter().chain(&args.connect) {
            if !e.starts_with("tcp/") || e.contains('"') {
                bail!("--listen/--connect: expected a TCP endpoint tcp/HOST:PORT, found `{e}`");
            }
        }
    } else if args.ports.len() != robots + 1 {
        bail!(
            "--ports: expected {} ports (the world's and one per robot), found {}",
            robots + 1,
            args.ports.len()
        );
    }
    check_timeout(args.timeout_s)?;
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
            vec![0; robots + 1]
        } else {
            args.ports.clone()
        },
        timeout: Duration::from_secs_f64(args.timeout_s),
        endpoints: explicit.then(|| crate::deploy::Endpoints {
            listen: args.listen.clone(),
            connect: args.connect.clone(),
        }),
        auth,
    })
}

/// The auth file of `--auth`, read and checked.
fn auth_file(path: Option<&std::path::Path>) -> Result<Option<crate::deploy::Auth>> {
    path.map(|p| crate::deploy::Auth::from_file(p).map_err(|e| anyhow!("--auth {e:#}")))
        .transpose()
}

/// `fov world`: the world over Zenoh, its outputs those of `fov run`.
pub fn world(args: WorldArgs) -> Result<Status> {
    let mut built = load(&args.scenario)?;
    let n = built.graph.robots();
    let net = net(&args.net, n)?;
    watch_parent(&args.net, "the world".into());
    if let Some(w) = built.first_step_warning() {
        built.warnings.push(w);
    }
    for w in &built.warnings {
        eprintln!("warning: {}: {w}", args.scenario);
    }
    let mut poses = args
        .csv
        .as_ref()
        .map(|p| {
            CsvSink::create(p, CsvKind::Poses, n)
                .with_context(|| format!("--csv {}: cannot create the CSV file", p.display()))
        })
        .transpose()?;
    let mut sinks: Vec<&mut dyn RowSink> = Vec::new();
    if let Some(s) = poses.as_mut() {
        sinks.push(s);
    }
    let every = u64::from(!sinks.is_empty());
    let mut runner = Runner::new(built.clone(), &RunOptions::streaming(every));
    run_world_with(&built, &net, built.steps, &mut |w| {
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
        Ok(())
    })?;
    let result = runner.finish(&mut sinks).map_err(|e| anyhow!("{e}"))?;
    let s = &result.summary;
    if args.json {
        let mut outputs = std::collections::BTreeMap::new();
        if let Some(p) = &args.csv {
            outputs.insert("csv", p.display().to_string());
        }
        #[derive(serde::Serialize)]
        struct WithOutputs<'a> {
            #[serde(flatten)]
            summary: &'a crate::Summary,
            outputs: std::collections::BTreeMap<&'static str, String>,
        }
        println!(
            "{}",
            serde_json::to_string(&WithOutputs {
                summary: s,
                outputs
            })?
        );
    } else {
        super::run::print_summary(s);
        if let Some(p) = &args.csv {
            println!("  csv: {}", p.display());
        }
    }
    Ok(0)
}

/// `fov robot`: robot I's controller over Zenoh.
pub fn robot(args: RobotArgs) -> Result<Status> {
    let built = load(&args.scenario)?;
    let n = built.graph.robots();
    if args.id < 1 || args.id > n as u64 {
        bail!(
            "--id: expected a robot of {} between 1 and {n}, found {}",
            args.scenario,
            args.id
        );
    }
    let net = net(&args.net, n)?;
    watch_parent(&args.net, format!("robot {}", args.id));
    run_robot(&built, &net, (args.id - 1) as usize, built.steps)?;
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

/// `fov deploy --lockstep`: one `fov world` and n `fov robot` child processes of this
/// executable, each in its own process group, waited for; killed all when one fails or on
/// SIGINT/SIGTERM/SIGHUP.
pub fn deploy(args: DeployArgs) -> Result<Status> {
    if !args.lockstep {
        bail!(
            "--lockstep: expected it (the only mode of `fov deploy` so far), found no --lockstep"
        );
    }
    check_timeout(args.timeout_s)?;
    auth_file(args.auth.as_deref())?;
    let built = load(&args.scenario)?;
    let n = built.graph.robots();
    let ports = free_ports(n + 1)?;
    let ports_arg = ports
        .iter()
        .map(u16::to_string)
        .collect::<Vec<_>>()
        .join(",");
    let run = format!("deploy-{}", std::process::id());
    let exe = std::env::current_exe().context("finding the fov executable")?;
    let interrupt = crate::interrupt::cooperative()
        .context("cannot install the SIGINT/SIGTERM/SIGHUP handlers")?;
    let timeout = args.timeout_s.to_string();
    let parent = std::process::id().to_string();
    let auth: Vec<std::ffi::OsString> = match &args.auth {
        Some(p) => vec!["--auth".into(), p.clone().into_os_string()],
        None => Vec::new(),
    };
    let spawn = |sub: &[String], stdout: Stdio| -> Result<Child> {
        use std::os::unix::process::CommandExt;
        Command::new(&exe)
            .args(sub)
            .args(&auth)
            .args([
                "--ports",
                &ports_arg,
                "--run",
                &run,
                "--timeout-s",
                &timeout,
                "--exit-with-parent",
                &parent,
            ])
            .stdout(stdout)
            .process_group(0)
            .spawn()
            .with_context(|| format!("starting `{} {}`", exe.display(), sub.join(" ")))
    };
    let mut children: Vec<(String, Child)> = Vec::new();
    let mut world_args = vec!["world".to_string(), args.scenario.clone()];
    if let Some(p) = &args.csv {
        world_args.push("--csv".into());
        world_args.push(p.display().to_string());
    }
    if args.json {
        world_args.push("--json".into());
    }
    let started = (|| -> Result<()> {
        children.push(("the world".into(), spawn(&world_args, Stdio::inherit())?));
        for i in 1..=n {
            let sub = [
                "robot".to_string(),
                args.scenario.clone(),
                "--id".into(),
                i.to_string(),
            ];
            children.push((format!("robot {i}"), spawn(&sub, Stdio::null())?));
        }
        Ok(())
    })();
    let kill_all = |children: &mut Vec<(String, Child)>| {
        for (_, c) in children.iter_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    };
    if let Err(e) = started {
        kill_all(&mut children);
        return Err(e);
    }
    let mut running: Vec<bool> = vec![true; children.len()];
    loop {
        if let Some(code) = interrupt.exit_status() {
            kill_all(&mut children);
            eprintln!("interrupted: the world and the robots were stopped");
            return Ok(code);
        }
        for (k, (name, c)) in children.iter_mut().enumerate() {
            if !running[k] {
                continue;
            }
            if let Some(status) = c.try_wait()? {
                running[k] = false;
                if !status.success() {
                    let name = name.clone();
                    kill_all(&mut children);
                    bail!("{name} exited with {status}; the other processes were stopped");
                }
            }
        }
        if running.iter().all(|r| !r) {
            return Ok(0);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
