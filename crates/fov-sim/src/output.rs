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

/// Opens the output at `target`: a temporary file beside [`replaced_file`]`(target)`, named
/// `.<file name>.<random>.part`, which [`commit`] renames over it (dropping the [`Pending`]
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
    let prefix = format!(".{name}.");
    let tmp = tempfile::Builder::new()
        .prefix(&prefix)
        .suffix(".part")
        .tempfile_in(dir)
        // The temporary name would only confuse: report the kind of failure.
        .map_err(|e| std::io::Error::new(e.kind(), e.kind().to_string()))?;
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

/// A trajectory CSV written row by row while the run goes, into a temporary file renamed over
/// the target when the run ends. Numbers are printed exactly (shortest round-trip form).
pub struct CsvSink {
    kind: CsvKind,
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
        self.write_rows(row).map_err(|e| self.context(e))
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
