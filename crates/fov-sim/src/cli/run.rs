//! `fov run`: one scenario, its outputs streamed while it runs, finished on SIGINT/SIGTERM.

use super::progress::{Progress, env_seconds};
use super::{Status, plural};
use crate::interrupt::cooperative;
use crate::log::{LiveError, LiveOptions, LiveSink, LogOptions, McapSink};
use crate::output::{CsvKind, CsvSink, Named, check_distinct};
use crate::run::{RowSink, RunOptions, run_built_with};
use crate::{Scenario, Summary};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::time::Duration;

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
    /// The step's arithmetic (overrides the scenario's `kernel`): `exact`, or `fast`
    /// (polynomial exp and (cos, sin): deterministic, not the same bits; plain law only).
    #[arg(long, value_enum, value_name = "KERNEL")]
    pub kernel: Option<crate::scenario::KernelKind>,
    /// Write the true poses, one row per recorded step: t,x1,y1,th1,...
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Write truth, measurement, estimate and observer residual per robot.
    #[arg(long, value_name = "FILE")]
    pub csv_observer: Option<PathBuf>,
    /// Print exactly one JSON object (the summary) on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress on stderr (shown otherwise for runs longer than about 2 s).
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Serve the run to the Foxglove app while it simulates (Foxglove WebSocket protocol on
    /// 127.0.0.1, the topics of the MCAP log); composes with --out, --csv and --no-log.
    #[arg(long)]
    pub live: bool,
    /// Port of the live view; 0 picks a free one (the address is printed on stderr either way)
    /// [default: 8765].
    #[arg(long, value_name = "PORT", allow_hyphen_values = true)]
    pub port: Option<String>,
    /// Pace simulated time to the wall clock in the live view [default: as fast as possible].
    #[arg(long)]
    pub realtime: bool,
    /// Before simulating, wait for a viewer to subscribe to a live topic, so that it sees the
    /// run from t = 0 (Ctrl-C ends the wait, and the run at t = 0).
    #[arg(long)]
    pub live_wait: bool,
    /// At most this many rows per second to the live view (the final one always goes); 0 sends
    /// every recorded row [default: 30].
    #[arg(long, value_name = "HZ", allow_hyphen_values = true)]
    pub live_rate_hz: Option<String>,
    /// After the run, keep serving the live view this long while a viewer is connected, then
    /// exit [default: 2].
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub live_grace_s: Option<String>,
}

/// The live view's settings from the flags (checked before anything is created).
struct LiveFlags {
    opts: LiveOptions,
    wait: bool,
    grace: Duration,
}

/// Default of `--live-grace-s`.
const LIVE_GRACE_S: f64 = 2.0;

fn live_flags(args: &RunArgs) -> Result<Option<LiveFlags>> {
    if !args.live {
        let given = [
            ("--port", args.port.is_some()),
            ("--realtime", args.realtime),
            ("--live-wait", args.live_wait),
            ("--live-rate-hz", args.live_rate_hz.is_some()),
            ("--live-grace-s", args.live_grace_s.is_some()),
        ];
        if let Some((flag, _)) = given.iter().find(|(_, on)| *on) {
            anyhow::bail!(
                "{flag}: expected --live with it (it sets the live view), found no --live"
            );
        }
        return Ok(None);
    }
    let mut opts = LiveOptions::default();
    if let Some(p) = &args.port {
        opts.port = p.trim().parse::<u16>().map_err(|_| {
            anyhow::anyhow!(
                "--port: expected a TCP port between 0 and 65535 (0: any free port), found `{p}`"
            )
        })?;
    }
    opts.realtime = args.realtime;
    let number = |flag: &str, text: &Option<String>, default: f64, what: &str| match text {
        None => Ok(default),
        Some(t) => t
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| anyhow::anyhow!("{flag}: expected {what}, found `{t}`")),
    };
    opts.rate_hz = number(
        "--live-rate-hz",
        &args.live_rate_hz,
        opts.rate_hz,
        "a rate in Hz >= 0 (0: every recorded row)",
    )?;
    let grace_s = number(
        "--live-grace-s",
        &args.live_grace_s,
        LIVE_GRACE_S,
        "a duration in seconds >= 0",
    )?;
    Ok(Some(LiveFlags {
        opts,
        wait: args.live_wait,
        // Bounded: a typo must not keep the command alive for years.
        grace: Duration::from_secs_f64(grace_s.min(86_400.0)),
    }))
}

/// The default log: named after the scenario file (`dir/mine.toml` → `mine.mcap` in the working
/// folder), or the built-in's (or standard input's scenario's) name.
fn default_log(scenario: &str, name: &str) -> PathBuf {
    let path = Path::new(scenario);
    let stem = (scenario != "-" && path.is_file())
        .then(|| path.file_stem())
        .flatten()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty() && !s.starts_with('.'));
    PathBuf::from(format!("{}.mcap", stem.as_deref().unwrap_or(name)))
}

/// Runs that last longer than this show their progress (`FOV_PROGRESS_AFTER_S` sets another
/// delay, `FOV_PROGRESS_EVERY_S` the interval of the plain lines).
const PROGRESS_AFTER: Duration = Duration::from_secs(2);

/// Runs the scenario. Exit status: 0, 3 when the run stopped on a numerical failure, 128 + the
/// signal's number after SIGINT/SIGTERM/SIGHUP (every output finished first).
pub fn command(args: RunArgs) -> Result<Status> {
    let live_flags = live_flags(&args)?;
    if args.log_every != 1
        && args.no_log
        && args.csv.is_none()
        && args.csv_observer.is_none()
        && !args.live
    {
        anyhow::bail!(
            "--log-every: expected an output whose rows it decimates (the log, --csv, --csv-observer or --live), found --no-log and no other output"
        );
    }
    if let Some(w) = Scenario::shadowed_file(&args.scenario) {
        eprintln!("warning: {w}");
    }
    let mut sc = Scenario::load(&args.scenario)?;
    if let Some(t) = args.threads {
        // As for campaigns: more workers than 4 × the CPUs only cost stacks and wake-ups.
        let max = crate::scenario::max_threads();
        if t > max {
            anyhow::bail!(
                "--threads: expected 0 (automatic) or at most {max} threads (4 × the CPUs), found {t}"
            );
        }
        sc.threads = t;
    }
    if let Some(k) = args.kernel {
        sc.kernel = k;
    }
    let field = if sc.formation.is_some() {
        "formation.robots"
    } else {
        "robots"
    };
    crate::scenario::check_room(field, sc.robot_count())
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.scenario))?;
    let mut built = sc.build()?;
    // The first-step check is the command's own (a run's cost for a campaign or Python); its
    // warning joins the others in the summary too.
    if let Some(w) = built.first_step_warning() {
        built.warnings.push(w);
    }
    for w in &built.warnings {
        eprintln!("warning: {}: {w}", args.scenario);
    }
    let log_path = (!args.no_log).then(|| {
        args.out
            .clone()
            .unwrap_or_else(|| default_log(&args.scenario, &sc.name))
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
    let log_flag = if args.out.is_some() {
        "--out"
    } else {
        "the default log"
    };
    let mut outputs = Vec::new();
    if let Some(p) = &log_path {
        outputs.push(Named {
            flag: log_flag,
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
    for o in &outputs {
        if let Some(note) = crate::output::leftover_note(o) {
            eprintln!("note: {note}");
        }
    }

    // From here on a first signal stops the run and finishes every output (before, it ends
    // the process at once: there is nothing to finish).
    let interrupt = cooperative().context("cannot install the SIGINT/SIGTERM/SIGHUP handlers")?;
    // Every output is created (beside its target) before the run, so that a bad path fails
    // fast and a long run is never lost to it.
    let n = built.graph.robots();
    let mut mcap = match &log_path {
        Some(p) => Some(
            McapSink::create(p, &built, &LogOptions::default())
                .with_context(|| log_flag.to_string())?,
        ),
        None => None,
    };
    let csv_sink = |flag: &str, p: &PathBuf, kind| {
        CsvSink::create(p, kind, n)
            .with_context(|| format!("{flag} {}: cannot create the CSV file", p.display()))
    };
    let mut poses = args
        .csv
        .as_ref()
        .map(|p| csv_sink("--csv", p, CsvKind::Poses))
        .transpose()?;
    let mut observer = args
        .csv_observer
        .as_ref()
        .map(|p| csv_sink("--csv-observer", p, CsvKind::Observer))
        .transpose()?;

    let mut live = match &live_flags {
        Some(f) => {
            let mut sink = LiveSink::start(&built, &f.opts).map_err(|e| match e {
                LiveError::Bind { .. } => {
                    anyhow::anyhow!("--port: {e} (--port 0 picks a free one)")
                }
                other => anyhow::anyhow!("{other}"),
            })?;
            sink.set_interrupt(Some(interrupt.clone()));
            eprintln!("live: {}", sink.url());
            if f.wait {
                eprintln!("live: waiting for a viewer to subscribe (Ctrl-C to stop)");
                if sink.wait_for_subscriber(None) {
                    eprintln!("live: a viewer subscribed, running");
                }
            }
            Some(sink)
        }
        None => None,
    };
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
    if let Some(s) = live.as_mut() {
        sinks.push(s);
    }
    // Rows nobody reads are not recorded.
    let every = if sinks.is_empty() { 0 } else { args.log_every };
    let opts = RunOptions::streaming(every).with_interrupt(interrupt.clone());
    let after = env_seconds("FOV_PROGRESS_AFTER_S").unwrap_or(PROGRESS_AFTER);
    let mut progress = Progress::new("fov run", "steps", after, args.quiet);
    let result = run_built_with(
        &built,
        &opts,
        &mut sinks,
        Some(&mut |done, total| progress.update(done, total)),
    )
    .map_err(|e| anyhow::anyhow!("{e}"));
    progress.finish();
    let result = result?;
    let s = &result.summary;
    if args.json {
        // The summary, then the files the run wrote (`outputs`: `log`, `csv`, `csv_observer`,
        // as given), appended last so that the summary's own fields keep their order.
        let mut outputs = std::collections::BTreeMap::new();
        if let Some(stats) = mcap.as_ref().and_then(|m| m.stats()) {
            outputs.insert("log", stats.path.display().to_string());
        }
        for (key, path) in [("csv", &args.csv), ("csv_observer", &args.csv_observer)] {
            if let Some(p) = path {
                outputs.insert(key, p.display().to_string());
            }
        }
        #[derive(serde::Serialize)]
        struct WithOutputs<'a> {
            #[serde(flatten)]
            summary: &'a Summary,
            outputs: std::collections::BTreeMap<&'static str, String>,
        }
        let text = serde_json::to_string(&WithOutputs {
            summary: s,
            outputs,
        })?;
        println!("{text}");
    } else {
        print_summary(s);
        if let Some(stats) = mcap.as_ref().and_then(|m| m.stats()) {
            println!(
                "  log: {} ({} messages)",
                stats.path.display(),
                stats.messages
            );
        }
        for (what, path) in [("csv", &args.csv), ("csv-observer", &args.csv_observer)] {
            if let Some(p) = path {
                println!("  {what}: {}", p.display());
            }
        }
    }
    if let (Some(sink), Some(f)) = (live.as_mut(), &live_flags) {
        // Connected viewers get what is queued; an interrupt skips the wait.
        sink.shutdown(f.grace);
    }
    if let Some(code) = interrupt.exit_status() {
        eprintln!(
            "interrupted at t = {} s: the outputs hold everything up to then",
            s.t_final_s
        );
        return Ok(code);
    }
    if let Some(stop) = &s.stopped {
        eprintln!(
            "error: the run stopped at t = {} s: {} (results up to then were written)",
            stop.t_s, stop.reason
        );
        return Ok(3);
    }
    Ok(0)
}

/// A time in seconds as `{}` prints it, or in scientific notation when that would run to
/// dozens of digits (`dt_s = 1e308` printed 309).
fn seconds(v: f64) -> String {
    if v != 0.0 && v.is_finite() && (v.abs() >= 1e9 || v.abs() < 1e-6) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `v` with `decimals` decimals, or in exponent form when that would be long (|v| ≥ 1e6) or
/// lose everything (0 < |v| < 1e-3): a summary line stays short for any value.
fn fixed(v: f64, decimals: usize) -> String {
    if v.is_finite() && v != 0.0 && (v.abs() >= 1e6 || v.abs() < 1e-3) {
        format!("{v:.3e}")
    } else {
        format!("{v:.decimals$}")
    }
}

pub(super) fn print_summary(s: &Summary) {
    println!(
        "scenario {}: {}, {}",
        s.scenario,
        plural(s.robots as u64, "robot", "robots"),
        plural(s.edges as u64, "desired edge", "desired edges")
    );
    println!(
        "  {} of {} s, t = {} s, {:.3} s wall",
        plural(s.steps, "step", "steps"),
        seconds(s.dt_s),
        seconds(s.t_final_s),
        s.wall_s
    );
    // With the monitor off the side distance and V are not measured: say so, never "NaN"; a
    // swarm without edges has no side distance at all.
    let side = if s.monitor && s.edges > 0 {
        format!("; min side distance {} m", fixed(s.min_side_distance_m, 4))
    } else {
        String::new()
    };
    match &s.first_edge_loss {
        None if s.edges == 0 => println!("  no desired edges"),
        None => println!("  every edge kept{side}"),
        Some(l) => println!(
            "  edge {}-{} lost at t = {} s{side}",
            l.edge[0],
            l.edge[1],
            seconds(l.t_s)
        ),
    }
    if s.monitor {
        println!(
            "  V: {} -> {}; steps with V' above the leaders' power: {}; min dissipation {:.3e}",
            fixed(s.lyapunov_initial, 6),
            fixed(s.lyapunov_final, 6),
            s.lyapunov_increase_steps,
            s.dissipation_min
        );
    } else {
        println!(
            "  Lyapunov monitor off (monitor = false): V, side distances and observer errors not measured"
        );
    }
    if s.gains_final.iter().any(|g| g.2 != 1.0) || s.cost_F_final != 0.0 {
        println!(
            "  F final {} (reducible {}); gain projections {}; w clamped on {} steps; max cancellation residual {:.3e}",
            fixed(s.cost_F_final, 6),
            fixed(s.cost_F_reducible_final, 6),
            s.gain_projections,
            s.w_clamp_steps,
            s.cancellation_residual_max
        );
        let g: Vec<String> = s
            .gains_final
            .iter()
            .map(|(i, j, k)| format!("k{i}{j}={}", fixed(*k, 4)))
            .collect();
        println!("  gains: {}", g.join(" "));
    }
    if let Some(reactions) = &s.reactions {
        let listed: Vec<String> = reactions
            .iter()
            .take(6)
            .map(|r| {
                let what = match r.edge {
                    Some([i, j]) => format!("{} {i}-{j}", r.kind),
                    None => format!("{} {}", r.kind, r.robot),
                };
                match r.t_end_s {
                    Some(end) => format!("{what} {}-{} s", seconds(r.t_start_s), seconds(end)),
                    None => format!("{what} from {} s", seconds(r.t_start_s)),
                }
            })
            .collect();
        let more = reactions.len().saturating_sub(listed.len());
        println!(
            "  {}{}{}",
            plural(reactions.len() as u64, "reaction", "reactions"),
            if listed.is_empty() {
                String::new()
            } else {
                format!(": {}", listed.join(", "))
            },
            if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            }
        );
    }
    if s.max_e_tilde_m > 0.0 {
        println!(
            "  observer: max |e~| {} m, max |p - p_bar| {} m",
            fixed(s.max_e_tilde_m, 4),
            fixed(s.max_estimate_error_m, 4)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::{fixed, plural, seconds};

    #[test]
    fn summary_numbers_stay_short_and_counts_agree() {
        assert_eq!(fixed(2.171_93, 4), "2.1719");
        assert_eq!(fixed(-1e300, 4), "-1.000e300");
        assert_eq!(fixed(7.0e-7, 6), "7.000e-7");
        assert_eq!(fixed(0.0, 6), "0.000000");
        assert_eq!(fixed(f64::INFINITY, 4), "inf");
        assert_eq!(plural(1, "robot", "robots"), "1 robot");
        assert_eq!(plural(200, "step", "steps"), "200 steps");
    }

    #[test]
    fn seconds_stay_short() {
        assert_eq!(seconds(0.01), "0.01");
        assert_eq!(seconds(250.0), "250");
        assert_eq!(seconds(0.0), "0");
        assert_eq!(seconds(1e308), "1e308");
        assert_eq!(seconds(2.5e-7), "2.5e-7");
        assert_eq!(seconds(f64::INFINITY), "inf");
    }
}
