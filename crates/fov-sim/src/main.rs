//! The `fov` command.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use fov_core::DiGraph;
use fov_sim::run::RunOptions;
use fov_sim::scenario::{Scenario, builtin_list, builtin_text};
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
    Run {
        /// Built-in name or path to a .toml scenario.
        #[arg(default_value = "paper")]
        scenario: String,
        /// Write the MCAP log (Foxglove-readable) to this file [default: <scenario name>.mcap].
        #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_log")]
        out: Option<String>,
        /// Do not write an MCAP log.
        #[arg(long)]
        no_log: bool,
        /// Record every N-th step in the log and the CSV outputs (the final state is always recorded).
        #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        log_every: u64,
        /// Write the true poses, one row per recorded step: t,x1,y1,th1,...
        #[arg(long, value_name = "FILE")]
        csv: Option<String>,
        /// Write truth, measurement, estimate and observer residual per robot.
        #[arg(long, value_name = "FILE")]
        csv_observer: Option<String>,
        /// Print exactly one JSON object (the summary) on stdout.
        #[arg(long)]
        json: bool,
    },
    /// List the built-in scenarios.
    Scenarios,
    /// Print a built-in scenario as TOML.
    Show {
        /// Built-in name.
        name: String,
    },
    /// Graph algebra report: sorted edges, B, B+, the edge Laplacian, Theorem 1, Assumption 1.
    CheckGraph {
        /// Number of robots.
        #[arg(long)]
        robots: usize,
        /// Desired edges, e.g. 1-2,2-3,3-4 (robot i sees robot j).
        #[arg(long, allow_hyphen_values = true)]
        edges: String,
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
        #[arg(long, default_value_t = 2.0)]
        gamma: f64,
        /// Input penalty R̄ = r·I.
        #[arg(long, default_value_t = 0.1)]
        r: f64,
        /// Print exactly one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Monte-Carlo fault campaign: runs.csv (one row per run) and summary.json in DIR.
    Campaign(CampaignArgs),
    /// Join the output folders of `fov campaign --shard` into the unsharded result.
    CampaignMerge(CampaignMergeArgs),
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn create_file(path: &str) -> Result<std::fs::File> {
    std::fs::File::create(path).with_context(|| format!("cannot create `{path}`"))
}

fn write_file(path: &str, mut file: std::fs::File, text: &str) -> Result<()> {
    use std::io::Write;
    file.write_all(text.as_bytes())
        .and_then(|()| file.flush())
        .with_context(|| format!("cannot write `{path}`"))
}

fn dispatch(cmd: Command) -> Result<ExitCode> {
    match cmd {
        Command::Run {
            scenario,
            out,
            no_log,
            log_every,
            csv,
            csv_observer,
            json,
        } => {
            let sc = Scenario::load(&scenario)?;
            let log_path = (!no_log).then(|| out.unwrap_or_else(|| format!("{}.mcap", sc.name)));
            // Open the outputs before simulating, so that a bad path fails fast and a long run is
            // never lost to it.
            let csv_file = csv.as_deref().map(create_file).transpose()?;
            let obs_file = csv_observer.as_deref().map(create_file).transpose()?;
            if let Some(p) = &log_path {
                create_file(p)?;
            }
            let result = fov_sim::run(&sc, RunOptions::every(log_every))?;
            if let (Some(p), Some(f)) = (&csv, csv_file) {
                write_file(p, f, &result.trajectory.poses_csv())?;
            }
            if let (Some(p), Some(f)) = (&csv_observer, obs_file) {
                write_file(p, f, &result.trajectory.observer_csv())?;
            }
            let mut log_note = None;
            if let Some(p) = &log_path {
                let stats = fov_sim::log::write_mcap(std::path::Path::new(p), &sc, &result)?;
                log_note = Some(format!("  log: {p} ({} messages)", stats.messages));
            }
            let s = &result.summary;
            if json {
                println!("{}", serde_json::to_string(s)?);
            } else {
                print_summary(s);
                if let Some(note) = log_note {
                    println!("{note}");
                }
            }
            if let Some(stop) = &s.stopped {
                eprintln!(
                    "error: the run stopped at t = {} s: {} (results up to then were written)",
                    stop.t_s, stop.reason
                );
                return Ok(ExitCode::from(3));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Scenarios => {
            for (name, desc) in builtin_list() {
                println!("{name:<22} {desc}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Show { name } => {
            let text = builtin_text(&name).ok_or_else(|| {
                anyhow::anyhow!(
                    "unknown scenario `{name}`: expected one of {}",
                    builtin_list()
                        .iter()
                        .map(|b| b.0)
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })?;
            print!("{text}");
            Ok(ExitCode::SUCCESS)
        }
        Command::CheckGraph {
            robots,
            edges,
            json,
        } => {
            let g = DiGraph::parse(robots, &edges).map_err(|e| {
                anyhow::anyhow!(
                    "{}",
                    e.to_string()
                        .replace("field `robots`", "--robots")
                        .replace("field `edges", "--edges `edges")
                )
            })?;
            check_graph(&g, json)
        }
        Command::DesignObserver { a, gamma, r, json } => {
            fov_sim::design::command(&a, gamma, r, json)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Campaign(args) => cmd::campaign::run(&args),
        Command::CampaignMerge(args) => cmd::campaign::merge(&args),
    }
}

fn check_graph(g: &DiGraph, json: bool) -> Result<ExitCode> {
    let edges: Vec<[usize; 2]> = g.edges().iter().map(|e| [e.tail + 1, e.head + 1]).collect();
    let lambda = g.lambda_min();
    let root = g.spanning_tree_root().map(|r| r + 1);
    if json {
        let obj = fov_sim::design::graph_report(g);
        println!("{obj}");
        return Ok(ExitCode::SUCCESS);
    }
    println!("robots: {}", g.robots());
    println!(
        "edges (sorted by tail, head): {}",
        edges
            .iter()
            .map(|[a, b]| format!("{a}-{b}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!("incidence B:{}", g.incidence());
    println!("B+:{}", g.incidence_plus());
    println!("directed edge Laplacian B^T B+:{}", g.edge_laplacian());
    println!(
        "lambda_min(sym L̄) = {lambda:.6e}: Theorem 1 {}",
        if g.theorem1() {
            "holds"
        } else {
            "does NOT hold"
        }
    );
    match root {
        Some(r) => println!("spanning tree: yes, root robot {r} (Assumption 1 holds)"),
        None => println!("spanning tree: no (Assumption 1 fails)"),
    }
    Ok(ExitCode::SUCCESS)
}

fn print_summary(s: &fov_sim::Summary) {
    println!(
        "scenario {}: {} robots, {} desired edges",
        s.scenario, s.robots, s.edges
    );
    println!(
        "  {} steps of {} s, t = {} s, {:.3} s wall",
        s.steps, s.dt_s, s.t_final_s, s.wall_s
    );
    match &s.first_edge_loss {
        None => println!(
            "  every edge kept; min side distance {:.4} m",
            s.min_side_distance_m
        ),
        Some(l) => println!(
            "  edge {}-{} lost at t = {} s; min side distance {:.4} m",
            l.edge[0], l.edge[1], l.t_s, s.min_side_distance_m
        ),
    }
    println!(
        "  V: {:.6} -> {:.6}; steps with V' above the leaders' power: {}; min dissipation {:.3e}",
        s.lyapunov_initial, s.lyapunov_final, s.lyapunov_increase_steps, s.dissipation_min
    );
    if s.gains_final.iter().any(|g| g.2 != 1.0) || s.cost_F_final != 0.0 {
        println!(
            "  F final {:.6} (reducible {:.6}); gain projections {}; w clamped on {} steps; max cancellation residual {:.3e}",
            s.cost_F_final,
            s.cost_F_reducible_final,
            s.gain_projections,
            s.w_clamp_steps,
            s.cancellation_residual_max
        );
        let g: Vec<String> = s
            .gains_final
            .iter()
            .map(|(i, j, k)| format!("k{i}{j}={k:.4}"))
            .collect();
        println!("  gains: {}", g.join(" "));
    }
    if s.max_e_tilde_m > 0.0 {
        println!(
            "  observer: max |e~| {:.4} m, max |p - p_bar| {:.4} m",
            s.max_e_tilde_m, s.max_estimate_error_m
        );
    }
}
