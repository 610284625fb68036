//! The output folder: `campaign.toml` (the sidecar), `runs.csv`, `summary.json`, atomic
//! replacement, progressive writes and resume.

use super::exec::{Ran, check, execute, fit};
use super::plan::Plan;
use super::spec::{CampaignOptions, CampaignSpec, check_shard};
use super::stats::{Timing, summarize};
use super::table::{RunRow, csv_text, parse_rows, write_rows};
use super::{
    CampaignError, CampaignResult, RUNS_CSV, SIDECAR_TOML, SUMMARY_JSON, data_err, in_shard,
    io_err, shard_len, shard_text, spec_err,
};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::io::Write as _;
use std::path::{Path, PathBuf};

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Sidecar {
    fov_version: String,
    pub(super) spec_hash: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) shard: Option<[u64; 2]>,
    pub(super) spec: CampaignSpec,
}

/// Replaces `path` by `bytes` atomically: written to a temporary file beside it, synced, and
/// renamed over it (the folder is synced too where the platform allows). The file gets the mode
/// of the one it replaces, or 0666 less the umask when new ([`crate::output::open_output`]).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CampaignError> {
    let (mut file, pending) = crate::output::open_output(path, crate::output::Where::Beside)
        .map_err(io_err(path, "create a temporary file beside"))?;
    file.write_all(bytes).map_err(io_err(path, "write"))?;
    crate::output::commit(file, pending).map_err(io_err(path, "replace"))?;
    // Make the rename itself durable (a folder cannot be opened for syncing everywhere).
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

fn write_sidecar(
    dir: &Path,
    spec: &CampaignSpec,
    shard: Option<(u64, u64)>,
) -> Result<(), CampaignError> {
    let side = Sidecar {
        fov_version: env!("CARGO_PKG_VERSION").into(),
        spec_hash: spec.hash_hex()?,
        shard: shard.map(|(i, n)| [i, n]),
        spec: spec.clone(),
    };
    let text = toml::to_string(&side)
        .map_err(|e| spec_err(&spec.origin, format!("cannot serialise the spec: {e}")))?;
    let text = format!(
        "# Written by `fov campaign`: the resolved campaign (base scenario included), checked by\n# `fov campaign --resume` and `fov campaign-merge`. spec_hash covers everything but `runs`.\n{text}"
    );
    write_atomic(&dir.join(SIDECAR_TOML), text.as_bytes())
}

pub(super) fn read_sidecar(dir: &Path) -> Result<(Sidecar, PathBuf), CampaignError> {
    let path = dir.join(SIDECAR_TOML);
    if !path.is_file() {
        return Err(data_err(
            dir,
            format!("not a campaign output folder (no {SIDECAR_TOML})"),
        ));
    }
    let text = std::fs::read_to_string(&path).map_err(io_err(&path, "read"))?;
    let mut side: Sidecar = toml::from_str(&text)
        .map_err(|e| data_err(&path, e.to_string().trim_end().replace('\n', "\n  ")))?;
    side.spec.origin = path.display().to_string();
    let hash = side.spec.hash_hex()?;
    if hash != side.spec_hash {
        return Err(data_err(
            &path,
            format!(
                "spec_hash {} does not match the spec it holds ({hash}): the file was edited, or written by a version of fov that hashed specs differently (rerun with --force)",
                side.spec_hash
            ),
        ));
    }
    Ok((side, path))
}

/// The timing fields (and the interruption mark) of a folder's `summary.json`, if readable.
pub(super) fn read_timing(dir: &Path) -> Option<(Timing, bool)> {
    let text = std::fs::read_to_string(dir.join(SUMMARY_JSON)).ok()?;
    let v: Value = serde_json::from_str(&text).ok()?;
    Some((
        Timing {
            threads: v.get("threads").and_then(Value::as_u64).map(|t| t as usize),
            runs_simulated: v.get("runs_simulated").and_then(Value::as_u64).unwrap_or(0),
            wall_s: v.get("wall_s").and_then(Value::as_f64).unwrap_or(0.0),
        },
        v.get("interrupted")
            .and_then(Value::as_bool)
            .unwrap_or(false),
    ))
}

fn read_rows(plan: &Plan, dir: &Path) -> Result<Vec<RunRow>, CampaignError> {
    let path = dir.join(RUNS_CSV);
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(&path).map_err(io_err(&path, "read"))?;
    parse_rows(plan, &path, &text)
}

/// Writes `result` into `dir` (created if needed): `campaign.toml`, `runs.csv` and
/// `summary.json`, whose `table` is set to the CSV's path. Each file is replaced atomically.
pub fn write_outputs(dir: &Path, result: &mut CampaignResult) -> Result<(), CampaignError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir, "create the output folder"))?;
    write_sidecar(dir, &result.spec, result.shard)?;
    let csv = dir.join(RUNS_CSV);
    write_atomic(&csv, csv_text(&result.spec, &result.rows).as_bytes())?;
    result.summary.table = Some(csv.display().to_string());
    let json = serde_json::to_string_pretty(&result.summary)
        .map_err(|e| data_err(dir, format!("cannot serialise the summary: {e}")))?;
    write_atomic(&dir.join(SUMMARY_JSON), (json + "\n").as_bytes())
}

/// Loads a campaign folder (spec from `campaign.toml`, rows from `runs.csv`, timing from
/// `summary.json` when present) and recomputes its summary.
pub fn read_outputs(dir: &Path) -> Result<CampaignResult, CampaignError> {
    let (side, _) = read_sidecar(dir)?;
    let spec = side.spec;
    let shard = check_shard(side.shard.map(|[i, n]| (i, n)))?;
    let plan = Plan::new(&spec)?;
    let rows = read_rows(&plan, dir)?;
    if let Some(r) = rows.iter().find(|r| !in_shard(r.run, shard)) {
        return Err(data_err(
            &dir.join(RUNS_CSV),
            format!("run {} is not part of shard {}", r.run, shard_text(shard)),
        ));
    }
    let (timing, interrupted) = read_timing(dir).unwrap_or_default();
    let mut summary = summarize(&spec, shard, &rows, timing)?;
    summary.interrupted = interrupted && !summary.complete;
    summary.table = Some(dir.join(RUNS_CSV).display().to_string());
    Ok(CampaignResult {
        spec,
        shard,
        rows,
        summary,
    })
}

/// Refuses when the spec file is one of `files` in `dir` (through any name: the paths are
/// compared after resolving links): with `--force` it would be replaced, without it the folder
/// would look like an earlier campaign's. The message never suggests `--force`.
pub fn check_spec_not_among(
    spec: &CampaignSpec,
    dir: &Path,
    files: &[&str],
) -> Result<(), CampaignError> {
    let Ok(spec_file) = Path::new(&spec.origin).canonicalize() else {
        return Ok(());
    };
    for f in files {
        if dir.join(f).canonicalize().is_ok_and(|p| p == spec_file) {
            return Err(data_err(
                &dir.join(f),
                format!(
                    "this is the campaign's spec, and the campaign writes {f} in its output folder: choose another --out (or move the spec out of {})",
                    dir.display()
                ),
            ));
        }
    }
    Ok(())
}

/// What to do with an output folder that already holds a campaign.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DirMode {
    /// Refuse (the default of `fov campaign`).
    New,
    /// Replace it (`--force`).
    Overwrite,
    /// Keep its rows and run the rest (`--resume`); it must hold the same campaign (spec hash,
    /// shard) with at most as many runs.
    Resume,
}

/// Runs a campaign into `dir`: checks everything first, writes `campaign.toml`, appends
/// finished rows to `runs.csv` as they come (so an interruption leaves usable rows), and at
/// the end rewrites `runs.csv` sorted and writes `summary.json`. `progress(finished, total)`
/// is called on the calling thread: once before the first run (`finished` = the rows kept from
/// the folder), then as rows finish. `total` is the number of runs of the shard.
///
/// An interruption ([`CampaignOptions::interrupt`]) writes every finished row and a summary
/// marked incomplete, then returns [`CampaignError::Interrupted`].
pub fn run_in_dir(
    spec: &CampaignSpec,
    opts: &CampaignOptions,
    dir: &Path,
    mode: DirMode,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<CampaignResult, CampaignError> {
    let c = check(spec, opts)?;
    let (spec, shard) = (&c.spec, c.shard);
    let plan = Plan::new(spec)?;
    let threads = fit(&plan, c.threads, shard_len(plan.total, shard))?.threads;
    let runs_path = dir.join(RUNS_CSV);
    let side_path = dir.join(SIDECAR_TOML);
    check_spec_not_among(spec, dir, &[SIDECAR_TOML, RUNS_CSV, SUMMARY_JSON])?;
    let occupied = [SIDECAR_TOML, RUNS_CSV, SUMMARY_JSON]
        .iter()
        .find(|f| dir.join(f).exists());
    let mut done = Vec::new();
    match mode {
        DirMode::New => {
            if let Some(f) = occupied {
                return Err(data_err(
                    &dir.join(f),
                    "the output folder already holds a campaign: pass --resume to continue it, --force to replace it, or choose another --out",
                ));
            }
        }
        DirMode::Overwrite => {}
        DirMode::Resume => {
            if side_path.is_file() {
                let (old, side_path) = read_sidecar(dir)?;
                let (h_old, h_new) = (old.spec.hash_hex()?, spec.hash_hex()?);
                if h_old != h_new {
                    return Err(data_err(
                        &side_path,
                        format!(
                            "the folder holds a different campaign (spec hash {h_old}, this spec {h_new}): resume with the same spec and --seed, or choose another --out"
                        ),
                    ));
                }
                let old_shard = old.shard.map(|[i, n]| (i, n));
                if old_shard != shard {
                    return Err(data_err(
                        &side_path,
                        format!(
                            "the folder holds shard {}, but --shard is {}",
                            shard_text(old_shard),
                            shard_text(shard)
                        ),
                    ));
                }
                done = read_rows(&plan, dir)?;
                if let Some(r) = done.iter().find(|r| !in_shard(r.run, shard)) {
                    return Err(data_err(
                        &runs_path,
                        format!("run {} is not part of this shard", r.run),
                    ));
                }
            } else if runs_path.exists() {
                return Err(data_err(
                    &side_path,
                    format!("missing, so {} cannot be resumed", runs_path.display()),
                ));
            }
        }
    }
    std::fs::create_dir_all(dir).map_err(io_err(dir, "create the output folder"))?;
    write_sidecar(dir, spec, shard)?;
    write_atomic(&runs_path, csv_text(spec, &done).as_bytes())?;
    let summary_path = dir.join(SUMMARY_JSON);
    if summary_path.exists() {
        std::fs::remove_file(&summary_path)
            .map_err(io_err(&summary_path, "remove the stale summary"))?;
    }
    let file = std::fs::OpenOptions::new()
        .append(true)
        .open(&runs_path)
        .map_err(io_err(&runs_path, "open for appending"))?;
    let mut file = Some(file);
    let ran = execute(
        &plan,
        shard,
        threads,
        opts.interrupt.as_ref(),
        done,
        &mut |rows, finished, total| {
            if !rows.is_empty()
                && let Some(f) = file.take()
            {
                let f = write_rows(spec, f, false, rows).map_err(|e| CampaignError::Io {
                    path: runs_path.clone(),
                    action: "append to",
                    cause: std::io::Error::other(e),
                })?;
                file = Some(f);
            }
            progress(finished, total);
            Ok(())
        },
    )?;
    let Ran {
        mut result,
        interrupted,
    } = ran;
    write_outputs(dir, &mut result)?;
    Ran {
        result,
        interrupted,
    }
    .into_result()
}

/// [`run_in_dir`] with [`DirMode::Resume`] and no progress report.
pub fn resume(
    spec: &CampaignSpec,
    opts: &CampaignOptions,
    dir: &Path,
) -> Result<CampaignResult, CampaignError> {
    run_in_dir(spec, opts, dir, DirMode::Resume, &mut |_, _| {})
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_replace_the_file_and_leave_no_temporary_behind() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "two");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("a.json")]);
        let e = write_atomic(&dir.path().join("no/such/b.json"), b"x")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no/such/b.json") && e.contains("cannot create"),
            "{e}"
        );
    }
}
