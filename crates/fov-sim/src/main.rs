//! The `fov` command.

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cmd;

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
    Run(cmd::run::RunArgs),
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
    /// Make the temporary file a killed run left (`.<name>.<random>.part`) into the complete
    /// MCAP log or CSV it stands for.
    Recover(cmd::recover::RecoverArgs),
}

// The arguments of `fov campaign` (implemented in `cmd::campaign`).
#[derive(clap::Args)]
struct CampaignArgs {
    /// Campaign spec (.toml): base scenario, runs per cell, seed, `[[grid]]` and `[[random]]` factors.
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

// The arguments of `fov campaign-merge` (implemented in `cmd::campaign`).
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

/// A closed pipe on stdout (`fov ... | head`) ends the command quietly, as for any Unix tool,
/// instead of a panic trace from `println!`; any other failure to write stdout (a full disk, a
/// file size limit) is an error with exit status 1, since what the command printed is lost.
fn stdout_failures_are_errors() {
    let default = std::panic::take_hook();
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
}

fn main() -> ExitCode {
    stdout_failures_are_errors();
    // A signal ends the process at once until a command has outputs to finish.
    if let Err(e) = fov_sim::interrupt::install_early() {
        eprintln!("error: cannot install the SIGINT/SIGTERM/SIGHUP handlers: {e}");
        return ExitCode::FAILURE;
    }
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(err) => {
            // Numbers in short form (`1e300`, not 301 digits), whichever layer wrote them.
            eprintln!(
                "error: {}",
                fov_core::error::tidy_numbers(&format!("{err:#}"))
            );
            ExitCode::FAILURE
        }
    }
}

fn dispatch(cmd: Command) -> Result<ExitCode> {
    match cmd {
        Command::Run(args) => cmd::run::command(args),
        Command::Scenarios => cmd::scenarios::list(),
        Command::Show { name } => cmd::scenarios::show(&name),
        Command::CheckGraph {
            scenario,
            robots,
            edges,
            json,
        } => cmd::graph::command(scenario.as_deref(), robots, edges.as_deref(), json),
        Command::DesignObserver { a, gamma, r, json } => cmd::design::command(&a, gamma, r, json),
        Command::Campaign(args) => cmd::campaign::run(&args),
        Command::CampaignMerge(args) => cmd::campaign::merge(&args),
        Command::Recover(args) => cmd::recover::command(&args),
    }
}
