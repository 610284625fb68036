//! Output files that survive: written beside their target and renamed over it only when
//! complete, refused when they would overwrite an input or each other, and streamed while the
//! run goes (the trajectory CSVs here, the MCAP log in [`crate::log`]).

use crate::run::{RowSink, SinkError, Summary, Trajectory};
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The file an output at `target` replaces: `target`, or the file a symbolic link there points
/// to (the link stays a link). Refuses a folder, and an existing target that is not a regular
/// file (a device such as `/dev/null`, a FIFO, a socket): the output is renamed over its path
/// when complete, which would put a regular file in the place of the device (see [`Where`] for
/// the outputs that are written in place instead). Refuses a regular file with more than one
/// hard link: the renamed output would leave its other names on the old content.
pub fn replaced_file(target: &Path) -> std::io::Result<PathBuf> {
    let Ok(meta) = target.symlink_metadata() else {
        return Ok(target.to_path_buf());
    };
    let (real, meta) = if meta.file_type().is_symlink() {
        let real = target.canonicalize().map_err(|_| {
            std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "expected a file path, found a symbolic link to nothing",
            )
        })?;
        let meta = real.metadata()?;
        (real, meta)
    } else {
        (target.to_path_buf(), meta)
    };
    if meta.is_dir() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "expected a file path, found a directory",
        ));
    }
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "expected a regular file path, found a device, FIFO or socket (the finished output \
             is renamed over its path, which would replace it; leave the output out instead)",
        ));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if meta.nlink() > 1 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "expected a file with one name, found a file with {} hard links (the \
                     finished output is renamed over this name, which would leave the other \
                     names on the old content; remove the other links or choose another path)",
                    meta.nlink()
                ),
            ));
        }
    }
    Ok(real)
}

/// Where an output goes: renamed over its target when complete, or written in place.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Where {
    /// Only beside the target, renamed over it when complete (a log that needs a seekable
    /// regular file).
    Beside,
    /// Beside a regular (or missing) target as [`Where::Beside`]; written in place when the
    /// target is a stream: a path such as `/dev/stdout` or `/proc/self/fd/1` (appended to, so
    /// that `--csv /dev/stdout >> f.txt` appends as the shell asked), a FIFO or a character
    /// device.
    BesideOrStream,
}

/// An output being written: renamed over its target by [`commit`], or written in place.
#[derive(Debug)]
pub struct Pending(Pend);

#[derive(Debug)]
enum Pend {
    Rename {
        temp: tempfile::TempPath,
        target: PathBuf,
        /// The owner of the file replaced, to give back to its replacement.
        owner: Option<(u32, u32)>,
    },
    InPlace,
}

/// Whether `target` names a stream to write in place: a standard stream's path, a FIFO or a
/// character device (after following links).
fn is_stream(target: &Path) -> bool {
    let text = target.to_string_lossy();
    let std_path = ["/dev/stdout", "/dev/stderr"].contains(&text.as_ref())
        || ["/dev/fd/", "/proc/self/fd/"]
            .iter()
            .any(|p| text.starts_with(p));
    if std_path {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if let Ok(m) = target.metadata() {
            let t = m.file_type();
            return t.is_fifo() || t.is_char_device();
        }
    }
    false
}

/// The process's umask, from `/proc/self/status` (022 where it cannot be read).
#[cfg(unix)]
fn umask() -> u32 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("Umask:"))
                .and_then(|v| u32::from_str_radix(v.trim(), 8).ok())
        })
        .unwrap_or(0o022)
}

/// The mode a finished output gets: that of the file it replaces, else what `open` would give
/// a new file (0666 less the umask).
#[cfg(unix)]
fn output_mode(replaced: &Path) -> (u32, Option<(u32, u32)>) {
    use std::os::unix::fs::MetadataExt;
    match replaced.metadata() {
        Ok(m) if m.is_file() => (m.mode() & 0o7777, Some((m.uid(), m.gid()))),
        _ => (0o666 & !umask(), None),
    }
}

/// The suffix of a temporary output's name.
pub const PART_SUFFIX: &str = ".part";
/// The number of random characters (ASCII letters and digits) in a temporary output's name.
pub const PART_RANDOM_LEN: usize = 6;
/// The longest file name (bytes) that the common file systems accept.
const NAME_MAX: usize = 255;
/// The longest visible part of a target's name in a temporary name: 255 bytes less the leading
/// `.`, the `.` before the random characters, those and `.part` (255 − 13 = 242).
const PART_VISIBLE_MAX: usize = NAME_MAX - 2 - PART_RANDOM_LEN - PART_SUFFIX.len();
/// What ends the visible part of a temporary name cut to fit: `…` (three bytes).
pub const PART_CUT_MARK: &str = "\u{2026}";

/// The start of the temporary name of an output named `name`: `.<name>.`, with `name` cut (at
/// a character boundary, to at most 239 bytes, then marked with [`PART_CUT_MARK`]) when the
/// whole temporary name `.<name>.<random>.part` would exceed 255 bytes, which the file system
/// would refuse. A cut name no longer tells the target: `fov recover` then needs `--out`.
pub fn part_prefix(name: &str) -> String {
    if name.len() <= PART_VISIBLE_MAX {
        return format!(".{name}.");
    }
    let mut end = PART_VISIBLE_MAX - PART_CUT_MARK.len();
    while !name.is_char_boundary(end) {
        end -= 1;
    }
    format!(".{}{PART_CUT_MARK}.", &name[..end])
}

/// What the name of a temporary output tells about its target.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PartName {
    /// `.<name>.<random>.part`: the target `<name>` in the same folder.
    Target(PathBuf),
    /// A temporary name whose visible part was cut to fit ([`part_prefix`]): the target is a
    /// longer name starting with this one (without the mark).
    Cut(String),
    /// Not a temporary output's name.
    Other,
}

/// Reads the name of a temporary output `part` (see [`part_prefix`]): the target it stands
/// for, in the same folder.
pub fn part_name(part: &Path) -> PartName {
    let Some(file) = part.file_name().and_then(|f| f.to_str()) else {
        return PartName::Other;
    };
    let Some(inner) = file
        .strip_prefix('.')
        .and_then(|f| f.strip_suffix(PART_SUFFIX))
    else {
        return PartName::Other;
    };
    let Some((visible, random)) = inner.rsplit_once('.') else {
        return PartName::Other;
    };
    if visible.is_empty()
        || random.len() != PART_RANDOM_LEN
        || !random.bytes().all(|b| b.is_ascii_alphanumeric())
    {
        return PartName::Other;
    }
    // A cut keeps at least 239 − 3 bytes (a character boundary) and adds the mark.
    if let Some(cut) = visible.strip_suffix(PART_CUT_MARK)
        && visible.len() >= PART_VISIBLE_MAX - 3
    {
        return PartName::Cut(cut.to_string());
    }
    let dir = part.parent().unwrap_or(Path::new(""));
    PartName::Target(dir.join(visible))
}

/// The temporary outputs of `target` left in its folder, oldest first: files named
/// `.<name>.<random>.part` ([`part_prefix`]) beside the file [`replaced_file`]`(target)`, as
/// an earlier run that was killed leaves them (not those still being written,
/// [`is_being_written`]).
pub fn leftover_parts(target: &Path) -> Vec<PathBuf> {
    let target = replaced_file(target).unwrap_or_else(|_| target.to_path_buf());
    let Some(name) = target.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return Vec::new();
    };
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let prefix = part_prefix(&name);
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut found: Vec<(std::time::SystemTime, PathBuf)> = entries
        .filter_map(Result::ok)
        .filter(|e| {
            let n = e.file_name();
            let Some(n) = n.to_str() else { return false };
            n.strip_prefix(prefix.as_str())
                .and_then(|rest| rest.strip_suffix(PART_SUFFIX))
                .is_some_and(|r| {
                    r.len() == PART_RANDOM_LEN && r.bytes().all(|b| b.is_ascii_alphanumeric())
                })
        })
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .filter(|e| !is_being_written(&e.path()))
        .map(|e| {
            let when = e
                .metadata()
                .and_then(|m| m.modified())
                .unwrap_or(std::time::UNIX_EPOCH);
            (when, target.with_file_name(e.file_name()))
        })
        .collect();
    found.sort();
    found.into_iter().map(|(_, p)| p).collect()
}

/// Whether the temporary output `part` is still being written: a running process holds the
/// lock that [`open_output`] takes on it.
pub fn is_being_written(part: &Path) -> bool {
    File::open(part)
        .is_ok_and(|f| matches!(f.try_lock_shared(), Err(std::fs::TryLockError::WouldBlock)))
}

/// A one-line note for an output about to be written whose folder holds temporary files of it
/// left by runs that did not finish ([`leftover_parts`]): names them and the `fov recover`
/// command that makes them complete files (with `--out`, since this run is about to replace
/// the target). `None` when there are none.
pub fn leftover_note(output: &Named<'_>) -> Option<String> {
    let parts = leftover_parts(output.path);
    let first = parts.first()?;
    let name = output
        .path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let suggestion = match name.rsplit_once('.') {
        Some((stem, ext)) if !stem.is_empty() => format!("{stem}.recovered.{ext}"),
        _ => format!("{name}.recovered"),
    };
    let suggestion = output.path.with_file_name(suggestion);
    let q = |p: &Path| p.display().to_string();
    Some(if parts.len() == 1 {
        format!(
            "{} {}: `{}` was left by a run that did not finish (killed?); `fov recover {} --out \
             {}` makes it a complete file",
            output.flag,
            q(output.path),
            q(first),
            q(first),
            q(&suggestion)
        )
    } else {
        let names: Vec<String> = parts.iter().map(|p| format!("`{}`", q(p))).collect();
        format!(
            "{} {}: {} were left by runs that did not finish (killed?); `fov recover FILE --out \
             PATH` makes each a complete file",
            output.flag,
            q(output.path),
            names.join(", ")
        )
    })
}

/// The error of a folder that refused the temporary file of an output, in the user's words.
fn folder_refused(dir: &Path, e: &std::io::Error) -> std::io::Error {
    use std::io::ErrorKind as K;
    let why = match e.kind() {
        K::PermissionDenied => "where this user may not create files".to_string(),
        K::ReadOnlyFilesystem => "on a read-only file system".to_string(),
        K::StorageFull => "on a full disk".to_string(),
        K::QuotaExceeded => "over this user's disk quota".to_string(),
        K::InvalidFilename => "which refuses the name".to_string(),
        // /proc, /sys and the like: no new files at all.
        K::NotFound | K::Unsupported | K::InvalidInput => {
            "which does not accept new files".to_string()
        }
        other => format!("which refused it ({other})"),
    };
    std::io::Error::new(
        e.kind(),
        format!(
            "expected a folder where files can be created (an output is written beside its \
             target, then renamed), found `{}`, {why}",
            dir.display()
        ),
    )
}

/// Opens the output at `target`: a temporary file beside [`replaced_file`]`(target)`, named
/// `.<file name>.<random>.part` ([`part_prefix`]), which [`commit`] renames over it (dropping the [`Pending`]
/// before deletes it), or the target itself when it is a stream and `place` allows it. The
/// finished file has the mode of the file it replaces, or 0666 less the umask for a new one.
pub fn open_output(target: &Path, place: Where) -> std::io::Result<(File, Pending)> {
    if place == Where::BesideOrStream && is_stream(target) {
        let file = std::fs::OpenOptions::new().append(true).open(target)?;
        return Ok((file, Pending(Pend::InPlace)));
    }
    let target = &replaced_file(target)?;
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    if !dir.is_dir() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!("the folder `{}` does not exist", dir.display()),
        ));
    }
    let prefix = part_prefix(&name);
    let tmp = tempfile::Builder::new()
        .prefix(&prefix)
        .rand_bytes(PART_RANDOM_LEN)
        .suffix(PART_SUFFIX)
        .tempfile_in(dir)
        // The temporary name would only confuse: say what the folder refused.
        .map_err(|e| folder_refused(dir, &e))?;
    #[cfg(unix)]
    let owner = {
        // fchmod is not masked by the umask (as the mode given to open would be).
        use std::os::unix::fs::PermissionsExt;
        let (mode, owner) = output_mode(target);
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(mode))?;
        owner
    };
    #[cfg(not(unix))]
    let owner = None;
    let (file, temp) = tmp.into_parts();
    // Held until the file is closed (or the process dies): tells `fov recover` and the note of
    // a later run that the file is still being written. Advisory; a file system without locks
    // goes without.
    let _ = file.try_lock();
    Ok((
        file,
        Pending(Pend::Rename {
            temp,
            target: target.clone(),
            owner,
        }),
    ))
}

/// Finishes an output of [`open_output`]: flushes `file` to disk and renames it over its
/// target (giving it the replaced file's owner where the process may), or, in place, flushes
/// what the stream accepts.
pub fn commit(file: File, pending: Pending) -> std::io::Result<()> {
    match pending.0 {
        Pend::InPlace => {
            // A pipe or a terminal cannot be synced; what was written is theirs.
            let _ = file.sync_all();
            Ok(())
        }
        Pend::Rename {
            temp,
            target,
            owner,
        } => {
            file.sync_all()?;
            drop(file);
            #[cfg(unix)]
            if let Some((uid, gid)) = owner {
                // Only a privileged process may give a file away; otherwise the replacement
                // is the process's own, as any rewritten file would be.
                let _ = std::os::unix::fs::chown(&temp, Some(uid), Some(gid));
            }
            #[cfg(not(unix))]
            let _ = owner;
            temp.persist(&target).map_err(|e| e.error)?;
            Ok(())
        }
    }
}

/// One output of a command: the flag that named it and its path.
#[derive(Debug, Clone)]
pub struct Named<'a> {
    /// `--out`, `--csv`, ...
    pub flag: &'a str,
    /// The path given.
    pub path: &'a Path,
}

/// The absolute form of `p` with its folder resolved (the file itself need not exist).
fn resolved(p: &Path) -> PathBuf {
    if let Ok(c) = p.canonicalize() {
        return c;
    }
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let dir = parent
        .canonicalize()
        .unwrap_or_else(|_| parent.to_path_buf());
    match p.file_name() {
        Some(f) => dir.join(f),
        None => dir,
    }
}

/// Refuses an output that is also an input, or two outputs that are the same file.
pub fn check_distinct(inputs: &[Named<'_>], outputs: &[Named<'_>]) -> Result<(), String> {
    for (k, o) in outputs.iter().enumerate() {
        let ro = resolved(o.path);
        if let Some(i) = inputs.iter().find(|i| resolved(i.path) == ro) {
            return Err(format!(
                "{} `{}`: expected an output path that is not an input, found the {} itself",
                o.flag,
                o.path.display(),
                i.flag
            ));
        }
        if let Some(other) = outputs[..k].iter().find(|x| resolved(x.path) == ro) {
            return Err(format!(
                "{} `{}`: expected a path of its own, found the same file as {}",
                o.flag,
                o.path.display(),
                other.flag
            ));
        }
    }
    Ok(())
}

/// What a CSV sink writes per robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CsvKind {
    /// `t,x1,y1,th1,...`: the true poses.
    Poses,
    /// `t,px1,py1,mx1,my1,ex1,ey1,etx1,ety1,...`: truth, measurement, estimate, residual ẽ.
    Observer,
}

impl CsvKind {
    fn header(self, robots: usize) -> Vec<String> {
        let per: &[&str] = match self {
            Self::Poses => &["x", "y", "th"],
            Self::Observer => &["px", "py", "mx", "my", "ex", "ey", "etx", "ety"],
        };
        std::iter::once("t".to_string())
            .chain((1..=robots).flat_map(|i| per.iter().map(move |p| format!("{p}{i}"))))
            .collect()
    }
}

/// How often a streamed output hands what it has written to the operating system (at the
/// first row after this much wall-clock time since the last time): a run killed by SIGKILL
/// loses at most about this much of its CSV rows and MCAP messages (besides the chunk or
/// buffer size, whichever comes first). A power loss can lose more: the file is synced to disk
/// only when complete.
pub const FLUSH_INTERVAL: std::time::Duration = std::time::Duration::from_secs(1);

/// A trajectory CSV written row by row while the run goes, into a temporary file renamed over
/// the target when the run ends. Numbers are printed exactly (shortest round-trip form). The
/// rows are flushed to the file at least every [`FLUSH_INTERVAL`], so that the temporary file
/// of a killed run holds its rows up to then (`fov recover` turns it into the CSV).
pub struct CsvSink {
    kind: CsvKind,
    last_flush: std::time::Instant,
    path: PathBuf,
    writer: Option<csv::Writer<BufWriter<File>>>,
    pending: Option<Pending>,
    cell: String,
}

impl CsvSink {
    /// Creates the temporary file beside `path` (or opens the stream `path` names, such as
    /// `/dev/stdout`) and writes the header.
    pub fn create(path: &Path, kind: CsvKind, robots: usize) -> std::io::Result<Self> {
        let (file, pending) = open_output(path, Where::BesideOrStream)?;
        let mut writer = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(BufWriter::with_capacity(1 << 16, file));
        writer.write_record(kind.header(robots))?;
        Ok(Self {
            kind,
            last_flush: std::time::Instant::now(),
            path: path.to_path_buf(),
            writer: Some(writer),
            pending: Some(pending),
            cell: String::with_capacity(32),
        })
    }

    fn field(&mut self, v: f64) -> std::io::Result<()> {
        self.cell.clear();
        // Debug of f64 is the shortest representation that round-trips.
        let _ = write!(self.cell, "{v:?}");
        let w = self.writer.as_mut().expect("open until finished");
        w.write_field(&self.cell)?;
        Ok(())
    }

    fn write_rows(&mut self, rows: &Trajectory) -> std::io::Result<()> {
        let n = rows.robots;
        for r in 0..rows.len() {
            self.field(rows.t_s[r])?;
            for i in 0..n {
                let k = r * n + i;
                match self.kind {
                    CsvKind::Poses => {
                        for c in 0..3 {
                            self.field(rows.pose[k * 3 + c])?;
                        }
                    }
                    CsvKind::Observer => {
                        for c in 0..2 {
                            self.field(rows.pose[k * 3 + c])?;
                        }
                        for series in [&rows.measured, &rows.estimate, &rows.e_tilde] {
                            for c in 0..2 {
                                self.field(series[k * 2 + c])?;
                            }
                        }
                    }
                }
            }
            let w = self.writer.as_mut().expect("open until finished");
            w.write_record(None::<&[u8]>)?;
        }
        Ok(())
    }

    /// Flushes, syncs and renames the file over its target.
    pub fn close(&mut self) -> std::io::Result<()> {
        let Some(w) = self.writer.take() else {
            return Ok(());
        };
        let file = w
            .into_inner()
            .map_err(|e| std::io::Error::other(e.to_string()))?
            .into_inner()
            .map_err(|e| e.into_error())?;
        let pending = self
            .pending
            .take()
            .expect("the output is pending until close");
        commit(file, pending)
    }

    fn context(&self, e: std::io::Error) -> SinkError {
        format!("{}: cannot write the CSV file: {e}", self.path.display()).into()
    }
}

impl RowSink for CsvSink {
    fn row(&mut self, row: &Trajectory) -> Result<(), SinkError> {
        self.write_rows(row).map_err(|e| self.context(e))?;
        if self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.last_flush = std::time::Instant::now();
            if let Some(Err(e)) = self.writer.as_mut().map(|w| w.flush()) {
                return Err(self.context(e));
            }
        }
        Ok(())
    }

    fn finish(&mut self, _: &Summary) -> Result<(), SinkError> {
        self.close().map_err(|e| self.context(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("fov-output-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn an_output_equal_to_an_input_or_to_another_output_is_refused() {
        let d = scratch("distinct");
        let input = d.join("victim.toml");
        std::fs::write(&input, "x").unwrap();
        let same = d.join(".").join("victim.toml");
        let e = check_distinct(
            &[Named {
                flag: "the scenario file",
                path: &input,
            }],
            &[Named {
                flag: "--out",
                path: &same,
            }],
        )
        .unwrap_err();
        assert!(e.contains("--out") && e.contains("not an input"), "{e}");
        let a = d.join("a.csv");
        let e = check_distinct(
            &[],
            &[
                Named {
                    flag: "--csv",
                    path: &a,
                },
                Named {
                    flag: "--csv-observer",
                    path: &a,
                },
            ],
        )
        .unwrap_err();
        assert!(e.contains("--csv-observer") && e.contains("--csv"), "{e}");
        check_distinct(
            &[Named {
                flag: "the scenario file",
                path: &input,
            }],
            &[
                Named {
                    flag: "--csv",
                    path: &a,
                },
                Named {
                    flag: "--out",
                    path: &d.join("b"),
                },
            ],
        )
        .unwrap();
    }

    #[test]
    fn an_existing_file_is_replaced_only_by_a_complete_one() {
        let d = scratch("atomic");
        let target = d.join("poses.csv");
        std::fs::write(&target, "good old file\n").unwrap();
        let mut rows = Trajectory::new(1, 0);
        rows.t_s.push(0.5);
        rows.pose.extend([1.0, 2.0, 0.1]);
        {
            let mut sink = CsvSink::create(&target, CsvKind::Poses, 1).unwrap();
            sink.write_rows(&rows).unwrap();
            // Dropped before close: the old file stays, the temporary file is gone.
        }
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "good old file\n");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        let mut sink = CsvSink::create(&target, CsvKind::Poses, 1).unwrap();
        sink.write_rows(&rows).unwrap();
        sink.close().unwrap();
        assert_eq!(
            std::fs::read_to_string(&target).unwrap(),
            "t,x1,y1,th1\n0.5,1.0,2.0,0.1\n"
        );
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
    }
}
