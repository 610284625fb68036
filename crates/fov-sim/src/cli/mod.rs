//! The `fov` command: its arguments (clap), one module per subcommand, and [`run`], the entry
//! point that both the `fov` binary and the Python extension (`fov._fov.cli_main`, the `fov`
//! console script of the wheel) call.
//!
//! [`run`] behaves as a process: it parses the arguments, installs the SIGINT/SIGTERM/SIGHUP
//! handlers of [`crate::interrupt`], prints what the subcommand prints (stdout flushed before it
//! returns) and returns the exit status: 0, 1 for an error (`error: ...` on stderr), 2 for a
//! usage error (clap's message), 3 for a run stopped by a numerical failure, 128 + the signal's
//! number after a signal, 141 when stdout is a closed pipe.

use anyhow::Result;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::ffi::OsString;
use std::io::Write;

mod campaign;
#[cfg(feature = "deploy")]
mod deploy;
mod design;
mod graph;
mod progress;
mod recover;
mod run;
mod scenarios;

/// A subcommand's exit status (0: success).
type Status = u8;

/// `1 run`, `6 runs`: a count with its noun in the right number.
fn plural(n: u64, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// Distributed adaptive and resilient control of multi-robot systems with limited,
/// triangular fields of view.
#[derive(Parser)]
#[command(name = "fov", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate one scenario (a built-in name or a .toml path; default `paper`).
    Run(run::RunArgs),
    /// List the built-in scenarios.
    Scenarios,
    /// Print a built-in scenario as TOML.
    Show {
        /// Built-in name.
        name: String,
    },
    /// Graph algebra report: sorted edges, B, B+, the edge Laplacian, Theorem 1, Assumption 1.
    CheckGraph {
        /// A scenario whose graph to report (built-in name or .toml path), instead of the flags.
        scenario: Option<String>,
        /// Number of robots.
        #[arg(long)]
        robots: Option<usize>,
        /// Desired edges, e.g. 1-2,2-3,3-4 (robot i sees robot j).
        #[arg(long, allow_hyphen_values = true)]
        edges: Option<String>,
        /// Print exactly one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// H-infinity synthesis of the observer gains F1, F2 with its certificate.
    DesignObserver {
        /// A = a·I, or a full 2×2 A as "a11,a12,a21,a22".
        #[arg(long, allow_hyphen_values = true)]
        a: String,
        /// Target L2 gain γ.
        #[arg(long, default_value_t = 2.0, allow_negative_numbers = true)]
        gamma: f64,
        /// Input penalty R̄ = r·I.
        #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
        r: f64,
        /// Print exactly one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Monte-Carlo fault campaign: runs.csv (one row per run) and summary.json in DIR.
    Campaign(CampaignArgs),
    /// Join the output folders of `fov campaign --shard` into the unsharded result.
    CampaignMerge(CampaignMergeArgs),
    /// List the campaigns shipped with fov (run one with `fov campaign NAME`).
    Campaigns,
    /// Print a shipped campaign as a spec file that runs from any folder.
    ShowCampaign {
        /// Shipped campaign name (`fov campaigns` lists them).
        name: String,
    },
    /// Make the temporary file a killed run left (`.<name>.<random>.part`) into the complete
    /// MCAP log or CSV it stands for.
    Recover(recover::RecoverArgs),
    /// The world of the split by robot as a Zenoh peer, in lockstep with `fov robot` processes;
    /// writes `fov run`'s outputs (cargo feature `deploy`).
    #[cfg(feature = "deploy")]
    World(deploy::WorldArgs),
    /// Robot I's controller as a Zenoh peer, in lockstep with `fov world` (feature `deploy`).
    #[cfg(feature = "deploy")]
    Robot(deploy::RobotArgs),
    /// Start one `fov world` and n `fov robot` processes and wait for them (feature `deploy`).
    #[cfg(feature = "deploy")]
    Deploy(deploy::DeployArgs),
}

/// The arguments of `fov campaign` (implemented in [`campaign`]).
#[derive(clap::Args)]
struct CampaignArgs {
    /// Campaign: a shipped name (`fov campaigns` lists them) or a spec file (.toml): base
    /// scenario, runs per cell, seed, `[[grid]]` and `[[random]]` factors.
    spec: String,
    /// Runs per grid cell (overrides the spec's `runs`).
    #[arg(long, value_name = "N")]
    runs: Option<u64>,
    /// Worker threads, at most 4 per CPU [default: RAYON_NUM_THREADS or the number of CPUs].
    #[arg(long, value_name = "T")]
    threads: Option<usize>,
    /// Master seed (overrides the spec's `seed`).
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "campaign-out")]
    out: String,
    /// Keep the runs already in DIR/runs.csv (same campaign) and run the rest.
    #[arg(long, conflicts_with = "force")]
    resume: bool,
    /// Replace a campaign already in DIR.
    #[arg(long)]
    force: bool,
    /// Run only the runs with index = I (mod N); I is 0-based (0 <= I < N).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Afterwards, replay these runs (0-based) with every step recorded into `DIR/run-<i>.mcap`.
    #[arg(long, value_name = "3,17", value_delimiter = ',')]
    log_runs: Vec<u64>,
    /// Print exactly one JSON object (the summary) on stdout.
    #[arg(long)]
    json: bool,
}

/// The arguments of `fov campaign-merge` (implemented in [`campaign`]).
#[derive(clap::Args)]
struct CampaignMergeArgs {
    /// Shard output folders.
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<String>,
    /// Output folder of the merged result.
    #[arg(long, value_name = "DIR")]
    out: String,
    /// Replace a campaign already in the output folder.
    #[arg(long)]
    force: bool,
    /// Print exactly one JSON object (the summary) on stdout.
    #[arg(long)]
    json: bool,
}

/// What a program that embeds the command adds to it.
#[derive(Debug, Clone, Default)]
pub struct Host {
    /// Text after the subcommands in `fov --help` (the Python package lists its own
    /// subcommands there).
    pub after_help: Option<String>,
}

/// Runs the `fov` command with `args` (the first is the program name, as in
/// [`std::env::args_os`]) and returns its exit status (see the module's documentation).
pub fn run<I, T>(args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    run_with(args, &Host::default())
}

/// [`run`] with what a host program adds.
pub fn run_with<I, T>(args: I, host: &Host) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let previous = stdout_failures_are_errors();
    // A panic (a bug) has printed its message through the hook; the status is the one Rust
    // gives a panicking `main`.
    let status = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_inner(args, host)))
        .unwrap_or(101);
    // Whatever the subcommand printed is out before the caller goes on (a host process has no
    // runtime that flushes Rust's stdout at its exit).
    let _ = std::io::stdout().flush();
    let _ = std::io::stderr().flush();
    restore_panic_hook(previous);
    status
}

fn run_inner<I, T>(args: I, host: &Host) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    // A signal ends the process at once until a command has outputs to finish.
    if let Err(e) = crate::interrupt::install_early() {
        eprintln!("error: cannot install the SIGINT/SIGTERM/SIGHUP handlers: {e}");
        return 1;
    }
    let mut command = Cli::command();
    if let Some(text) = &host.after_help {
        command = command.after_help(text.clone());
    }
    let parsed = command
        .try_get_matches_from_mut(args)
        .and_then(|m| Cli::from_arg_matches(&m).map_err(|e| e.format(&mut command)));
    let cli = match parsed {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version on stdout with status 0, usage errors on stderr with 2, as
            // clap's own `exit` does.
            let _ = e.print();
            return e.exit_code();
        }
    };
    match dispatch(cli.command) {
        Ok(code) => i32::from(code),
        Err(err) => {
            // Numbers in short form (`1e300`, not 301 digits), whichever layer wrote them.
            eprintln!(
                "error: {}",
                fov_core::error::tidy_numbers(&format!("{err:#}"))
            );
            1
        }
    }
}

/// The panic hook in place before [`stdout_failures_are_errors`] replaced it.
type Hook = Box<dyn Fn(&std::panic::PanicHookInfo<'_>) + Sync + Send + 'static>;

/// A closed pipe on stdout (`fov ... | head`) ends the command quietly, as for any Unix tool,
/// instead of a panic trace from `println!`; any other failure to write stdout (a full disk, a
/// file size limit) is an error with exit status 1, since what the command printed is lost.
/// Returns the hook it replaced, which every other panic still goes to.
fn stdout_failures_are_errors() -> std::sync::Arc<Hook> {
    let previous: std::sync::Arc<Hook> = std::sync::Arc::new(std::panic::take_hook());
    let default = std::sync::Arc::clone(&previous);
    std::panic::set_hook(Box::new(move |info| {
        let text = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if let Some(reason) = text.strip_prefix("failed printing to stdout: ") {
            if reason.contains("Broken pipe") {
                std::process::exit(141);
            }
            eprintln!("error: cannot write to standard output: {reason}");
            std::process::exit(1);
        }
        default(info);
    }));
    previous
}

/// Puts back the hook [`stdout_failures_are_errors`] replaced.
fn restore_panic_hook(previous: std::sync::Arc<Hook>) {
    // Dropping the command's hook releases its reference to the previous one.
    drop(std::panic::take_hook());
    match std::sync::Arc::try_unwrap(previous) {
        Ok(hook) => std::panic::set_hook(hook),
        Err(shared) => std::panic::set_hook(Box::new(move |info| shared(info))),
    }
}

fn dispatch(cmd: Command) -> Result<Status> {
    match cmd {
        Command::Run(args) => run::command(args),
        Command::Scenarios => scenarios::list(),
        Command::Show { name } => scenarios::show(&name),
        Command::CheckGraph {
            scenario,
            robots,
            edges,
            json,
        } => graph::command(scenario.as_deref(), robots, edges.as_deref(), json),
        Command::DesignObserver { a, gamma, r, json } => design::command(&a, gamma, r, json),
        Command::Campaign(args) => campaign::run(&args),
        Command::CampaignMerge(args) => campaign::merge(&args),
        Command::Campaigns => scenarios::list_campaigns(),
        Command::ShowCampaign { name } => scenarios::show_campaign(&name),
        Command::Recover(args) => recover::command(&args),
        #[cfg(feature = "deploy")]
        Command::World(args) => deploy::world(args),
        #[cfg(feature = "deploy")]
        Command::Robot(args) => deploy::robot(args),
        #[cfg(feature = "deploy")]
        Command::Deploy(args) => deploy::deploy(args),
    }
}
