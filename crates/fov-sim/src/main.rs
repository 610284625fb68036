//! The `fov` command.

mod cmd;

use anyhow::Result;
use clap::{Parser, Subcommand};
use fov_sim::campaign;
use std::path::PathBuf;
use std::process::ExitCode;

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
        /// Write the MCAP log (Foxglove-readable) to this file [default: the scenario name + .mcap].
        #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_log")]
        out: Option<PathBuf>,
        /// Do not write an MCAP log.
        #[arg(long)]
        no_log: bool,
        /// Record every N-th step in the log and the CSV outputs (the final state is always recorded).
        #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        log_every: u64,
        /// Write the true poses, one row per recorded step: t,x1,y1,th1,...
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// Write truth, measurement, estimate and observer residual per robot.
        #[arg(long, value_name = "FILE")]
        csv_observer: Option<PathBuf>,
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
    Campaign {
        /// Campaign spec (.toml): base scenario, runs per cell, seed, `[[grid]]` and `[[random]]` factors.
        spec: String,
        /// Runs per grid cell (overrides the spec's `runs`).
        #[arg(long, value_name = "N")]
        runs: Option<u64>,
        /// Worker threads [default: RAYON_NUM_THREADS or the number of CPUs].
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
    },
    /// Join the output folders of `fov campaign --shard` into the unsharded result.
    CampaignMerge {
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
    },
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
        } => cmd::run::command(cmd::run::RunArgs {
            scenario,
            out,
            no_log,
            log_every,
            csv,
            csv_observer,
            json,
        }),
        Command::Scenarios => cmd::scenarios::list(),
        Command::Show { name } => cmd::scenarios::show(&name),
        Command::CheckGraph {
            robots,
            edges,
            json,
        } => cmd::graph::command(robots, &edges, json),
        Command::DesignObserver { a, gamma, r, json } => cmd::design::command(&a, gamma, r, json),
        Command::Campaign {
            spec,
            runs,
            threads,
            seed,
            out,
            resume,
            force,
            shard,
            log_runs,
            json,
        } => campaign_command(
            &spec,
            campaign::CampaignOptions {
                runs,
                threads,
                seed,
                shard: shard.as_deref().map(campaign::parse_shard).transpose()?,
            },
            std::path::Path::new(&out),
            if resume {
                campaign::DirMode::Resume
            } else if force {
                campaign::DirMode::Overwrite
            } else {
                campaign::DirMode::New
            },
            &log_runs,
            json,
        ),
        Command::CampaignMerge {
            dirs,
            out,
            force,
            json,
        } => campaign_merge_command(&dirs, std::path::Path::new(&out), force, json),
    }
}

fn campaign_command(
    spec_path: &str,
    opts: campaign::CampaignOptions,
    out: &std::path::Path,
    mode: campaign::DirMode,
    log_runs: &[u64],
    json: bool,
) -> Result<ExitCode> {
    use std::io::IsTerminal;
    let spec = campaign::CampaignSpec::load(std::path::Path::new(spec_path))?;
    let total = spec.resolved(&opts)?.total_runs();
    if let Some(&bad) = log_runs.iter().find(|&&r| r >= total) {
        anyhow::bail!(
            "--log-runs: expected run indices below {total} (runs are numbered from 0), found {bad}"
        );
    }
    let tty = std::io::stderr().is_terminal();
    let mut shown = false;
    let mut progress = |finished: u64, of: u64| {
        if tty {
            eprint!("\r{finished}/{of} runs");
            shown = true;
        }
    };
    let result = campaign::run_in_dir(&spec, &opts, out, mode, &mut progress);
    if shown {
        eprint!("\r\x1b[K");
    }
    let result = result?;
    let logs = campaign::write_run_logs(out, &result, log_runs)?;
    if json {
        println!("{}", serde_json::to_string(&result.summary)?);
    } else {
        print_campaign(&result);
        for l in logs {
            println!("  log: {} ({} messages)", l.path.display(), l.messages);
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn campaign_merge_command(
    dirs: &[String],
    out: &std::path::Path,
    force: bool,
    json: bool,
) -> Result<ExitCode> {
    let dirs: Vec<std::path::PathBuf> = dirs.iter().map(std::path::PathBuf::from).collect();
    if let Some(d) = dirs.iter().find(|d| {
        d.as_path() == out
            || matches!((d.canonicalize(), out.canonicalize()), (Ok(a), Ok(b)) if a == b)
    }) {
        anyhow::bail!(
            "--out `{}`: the merged result cannot go into one of its shards ({})",
            out.display(),
            d.display()
        );
    }
    if !force
        && let Some(f) = [
            campaign::SIDECAR_TOML,
            campaign::RUNS_CSV,
            campaign::SUMMARY_JSON,
        ]
        .iter()
        .map(|f| out.join(f))
        .find(|p| p.exists())
    {
        anyhow::bail!(
            "{}: the output folder already holds a campaign: pass --force to replace it, or choose another --out",
            f.display()
        );
    }
    let mut result = campaign::merge(&dirs)?;
    campaign::write_outputs(out, &mut result)?;
    if json {
        println!("{}", serde_json::to_string(&result.summary)?);
    } else {
        print_campaign(&result);
    }
    Ok(ExitCode::SUCCESS)
}

fn print_campaign(r: &campaign::CampaignResult) {
    let s = &r.summary;
    let iv = |w: [f64; 2]| format!("[{:.3}, {:.3}]", w[0], w[1]);
    let cells = r.spec.cells();
    println!(
        "campaign {}: {} runs ({} per cell, {} cell{}{}), seed {}",
        s.campaign,
        s.runs,
        s.runs_per_cell,
        cells,
        if cells == 1 { "" } else { "s" },
        match s.shard {
            Some([i, n]) => format!(", shard {i}/{n} of {} runs", s.total_runs),
            None => String::new(),
        },
        s.seed
    );
    println!(
        "  every edge kept in {} of {} runs: {:.3} {} (Wilson 95%)",
        s.preserved,
        s.runs,
        s.preserved_rate,
        iv(s.preserved_wilson95)
    );
    for f in &s.by_factor {
        println!("  {}:", f.path);
        for l in &f.levels {
            println!(
                "    {:<14} {:>6} runs  kept {:.3} {}",
                campaign::level_text(&l.level),
                l.rate.runs,
                l.rate.preserved_rate,
                iv(l.rate.preserved_wilson95)
            );
        }
    }
    if s.stopped > 0 {
        println!("  {} runs stopped early (numerical failure)", s.stopped);
    }
    println!(
        "  {} runs simulated in {:.2} s ({:.1} runs/s{}); table: {}",
        s.runs_simulated,
        s.wall_s,
        s.runs_per_s,
        s.threads
            .map(|t| format!(", {t} thread{}", if t == 1 { "" } else { "s" }))
            .unwrap_or_default(),
        s.table.as_deref().unwrap_or("-")
    );
}
