//! `fov recover`: the temporary file of an output that a killed run left behind made into the
//! complete file it stands for.

use super::Status;
use crate::log::{LOG_TIME_OFFSET_NS, recover_mcap};
use crate::recover::{Kind, default_target, kind_of, recover_csv};
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct RecoverArgs {
    /// The temporary file a killed run left beside its output, `.<name>.<random>.part` (an
    /// MCAP log or a trajectory CSV; the kind is read from the content).
    #[arg(value_name = "FILE.part")]
    pub part: PathBuf,
    /// Where to write the recovered file (default: the name the part stands for, `<name>` in
    /// its folder).
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,
    /// Replace an existing file at the target.
    #[arg(long)]
    pub force: bool,
    /// Keep the part file (by default it is removed once the recovered file is complete on disk).
    #[arg(long)]
    pub keep: bool,
}

/// Seconds of a log time (ns) as `fov` writes them: `log time 20.43 s (t = 19.43 s)`.
fn log_time_words(ns: u64) -> String {
    let log_s = ns as f64 * 1e-9;
    if ns >= LOG_TIME_OFFSET_NS {
        let t_s = (ns - LOG_TIME_OFFSET_NS) as f64 * 1e-9;
        format!("log time {} s (t = {} s)", short(log_s), short(t_s))
    } else {
        format!("log time {} s", short(log_s))
    }
}

/// A number in short form: at most 6 significant digits, no trailing zeros.
fn short(x: f64) -> String {
    let s = format!("{:.6}", x);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".into()
    } else {
        s.to_string()
    }
}

fn plural(n: u64, one: &str, many: &str) -> String {
    super::plural(n, one, many)
}

/// The same file, as far as it can be told without creating `b`.
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

pub fn command(args: &RecoverArgs) -> Result<Status> {
    let part = &args.part;
    let kind = kind_of(part)?;
    // Held while recovering: a second `fov recover` of the same part waits its turn.
    let lock = std::fs::File::open(part)?;
    if let Err(std::fs::TryLockError::WouldBlock) = lock.try_lock() {
        bail!(
            "{}: expected the file of a run that stopped, found one still being written by a \
             running process: let the run finish (or stop it), then recover what it leaves",
            part.display()
        );
    }
    let target = match &args.out {
        Some(p) => p.clone(),
        None => default_target(part).map_err(anyhow::Error::msg)?,
    };
    if same_file(part, &target) {
        bail!(
            "--out {}: expected a path other than the file recovered, found the file itself",
            target.display()
        );
    }
    if target.symlink_metadata().is_ok() && !args.force {
        bail!(
            "{}: expected a path with no file (the recovered file's), found an existing file: \
             add --force to replace it, or choose another path with --out",
            target.display()
        );
    }
    let shown = target.display();
    match kind {
        Kind::Mcap => {
            let got = recover_mcap(part, &target)?;
            let channels = got.channels.len() as u64;
            let mut line = format!(
                "recovered {shown}: {} on {}",
                plural(got.messages, "message", "messages"),
                plural(channels, "channel", "channels")
            );
            if let Some((_, last)) = got.log_time_ns {
                line.push_str(&format!(", the last at {}", log_time_words(last)));
            }
            line.push_str(&format!(
                ", {}",
                plural(got.metadata as u64, "metadata record", "metadata records")
            ));
            if got.attachments > 0 {
                line.push_str(&format!(
                    ", {}",
                    plural(got.attachments as u64, "attachment", "attachments")
                ));
            }
            println!("{line}");
            let per: Vec<String> = got
                .channels
                .iter()
                .map(|(_, topic, n)| format!("{topic} {n}"))
                .collect();
            if !per.is_empty() {
                println!("  messages by channel: {}", per.join(", "));
            }
            if got.orphans > 0 {
                println!(
                    "  left out: {} on channels not defined before them",
                    plural(got.orphans, "message", "messages")
                );
            }
            match &got.cut {
                Some(cut) => println!("  left out: the rest of the file: {cut}"),
                None => println!("  the file held a whole log"),
            }
        }
        Kind::Csv => {
            let got = recover_csv(part, &target)?;
            let mut line = format!(
                "recovered {shown}: the header and {} of {} columns",
                plural(got.rows, "whole row", "whole rows"),
                got.columns
            );
            if let Some(t) = got.last_t_s {
                line.push_str(&format!(", the last at t = {} s", short(t)));
            }
            println!("{line}");
            if got.cut_bytes > 0 {
                println!(
                    "  left out: the last {} (a row cut when the run stopped)",
                    plural(got.cut_bytes, "byte", "bytes")
                );
            }
        }
    }
    if args.keep {
        println!("kept {}", part.display());
    } else {
        match std::fs::remove_file(part) {
            Ok(()) => println!("removed {}", part.display()),
            Err(e) => println!("kept {}: cannot remove it ({})", part.display(), e.kind()),
        }
    }
    Ok(0)
}
