//! `fov run`: one scenario, its outputs streamed while it runs, finished on SIGINT/SIGTERM.

use anyhow::{Context, Result};
use fov_sim::interrupt::{Interrupt, install_signal_handlers};
use fov_sim::log::{LogOptions, McapSink};
use fov_sim::output::{CsvKind, CsvSink, Named, check_distinct};
use fov_sim::run::{RowSink, RunOptions, run_built};
use fov_sim::{Scenario, Summary};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The flags of `fov run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Built-in name or path to a .toml scenario.
    #[arg(default_value = "paper")]
    pub scenario: String,
    /// Write the MCAP log (Foxglove-readable) to this file [default: the scenario name + .mcap].
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_log")]
    pub out: Option<PathBuf>,
    /// Do not write an MCAP log.
    #[arg(long)]
    pub no_log: bool,
    /// Record every N-th step in the log and the CSV outputs (the final state is always recorded).
    #[arg(long, visible_alias = "record-every", value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub log_every: u64,
    /// Threads of the step (0: by size; overrides the scenario's `threads`); the trajectory is the
    /// same for every value.
    #[arg(long, value_name = "T")]
    pub threads: Option<usize>,
    /// Write the true poses, one row per recorded step: t,x1,y1,th1,...
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Write truth, measurement, estimate and observer residual per robot.
    #[arg(long, value_name = "FILE")]
    pub csv_observer: Option<PathBuf>,
    /// Print exactly one JSON object (the summary) on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs the scenario. Exit status: 0, 3 when the run stopped on a numerical failure, 128 + the
/// signal's number after SIGINT/SIGTERM (every output finished first).
pub fn command(args: RunArgs) -> Result<ExitCode> {
    let mut sc = Scenario::load(&args.scenario)?;
    if let Some(t) = args.threads {
        // As for campaigns: more workers than 4 × the CPUs only cost stacks and wake-ups.
        let max = fov_sim::campaign::max_threads();
        if t > max {
            anyhow::bail!(
                "--threads: expected 0 (automatic) or at most {max} threads (4 × the CPUs), found {t}"
            );
        }
        sc.threads = t;
    }
    let built = sc.build()?;
    for w in &built.warnings {
        eprintln!("warning: {}: {w}", args.scenario);
    }
    let log_path = (!args.no_log).then(|| {
        args.out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("{}.mcap", sc.name)))
    });
    let input = Path::new(&args.scenario);
    let inputs: Vec<Named<'_>> = if input.exists() {
        vec![Named {
            flag: "scenario file",
            path: input,
        }]
    } else {
        Vec::new()
    };
    let mut outputs = Vec::new();
    if let Some(p) = &log_path {
        outputs.push(Named {
            flag: if args.out.is_some() {
                "--out"
            } else {
                "the default log"
            },
            path: p,
        });
    }
    if let Some(p) = &args.csv {
        outputs.push(Named {
            flag: "--csv",
            path: p,
        });
    }
    if let Some(p) = &args.csv_observer {
        outputs.push(Named {
            flag: "--csv-observer",
            path: p,
        });
    }
    check_distinct(&inputs, &outputs).map_err(anyhow::Error::msg)?;

    // Every output is created (beside its target) before the run, so that a bad path fails
    // fast and a long run is never lost to it.
    let n = built.graph.robots();
    let mut mcap = match &log_path {
        Some(p) => Some(McapSink::create(p, &built, &LogOptions::default())?),
        None => None,
    };
    let csv_sink = |p: &PathBuf, kind| {
        CsvSink::create(p, kind, n)
            .with_context(|| format!("{}: cannot create the CSV file", p.display()))
    };
    let mut poses = args
        .csv
        .as_ref()
        .map(|p| csv_sink(p, CsvKind::Poses))
        .transpose()?;
    let mut observer = args
        .csv_observer
        .as_ref()
        .map(|p| csv_sink(p, CsvKind::Observer))
        .transpose()?;

    let interrupt = Interrupt::new();
    install_signal_handlers(&interrupt).context("cannot install the SIGINT/SIGTERM handlers")?;
    let mut sinks: Vec<&mut dyn RowSink> = Vec::new();
    if let Some(s) = mcap.as_mut() {
        sinks.push(s);
    }
    if let Some(s) = poses.as_mut() {
        sinks.push(s);
    }
    if let Some(s) = observer.as_mut() {
        sinks.push(s);
    }
    // Rows nobody reads are not recorded.
    let every = if sinks.is_empty() { 0 } else { args.log_every };
    let opts = RunOptions::streaming(every).with_interrupt(interrupt.clone());
    let result = run_built(&built, &opts, &mut sinks).map_err(|e| anyhow::anyhow!("{e}"))?;
    let s = &result.summary;
    if args.json {
        println!("{}", serde_json::to_string(s)?);
    } else {
        print_summary(s);
        if let Some(stats) = mcap.as_ref().and_then(|m| m.stats()) {
            println!(
                "  log: {} ({} messages)",
                stats.path.display(),
                stats.messages
            );
        }
    }
    if let Some(code) = interrupt.exit_status() {
        eprintln!(
            "interrupted at t = {} s: the outputs hold everything up to then",
            s.t_final_s
        );
        return Ok(ExitCode::from(code));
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

fn print_summary(s: &Summary) {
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
