//! The temporary file of an output that a killed run left behind (`.<name>.<random>.part`, see
//! [`crate::output::part_prefix`]) made into the complete file it stands for, as `fov recover`
//! does: an MCAP log by [`crate::log::recover_mcap`], a trajectory CSV by [`recover_csv`]. The
//! kind is read from the content, not the name.

use crate::log::RecoverError;
use crate::output::{PartName, Where, commit, open_output, part_name};
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

/// The kinds of file [`kind_of`] recognises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// An MCAP log (it starts with the MCAP magic).
    Mcap,
    /// A trajectory CSV of `fov run --csv` or `--csv-observer` (its header starts `t,x1,` or
    /// `t,px1,`).
    Csv,
}

/// The longest CSV line read (bytes); a longer one ends the recovery as damaged.
const CSV_LINE_MAX: u64 = 64 << 20;

/// What `path` holds, from its first bytes.
pub fn kind_of(path: &Path) -> Result<Kind, RecoverError> {
    let read_err = |cause| RecoverError::Read {
        path: path.to_path_buf(),
        cause,
    };
    let meta = std::fs::metadata(path).map_err(read_err)?;
    if !meta.is_file() {
        return Err(RecoverError::Refused {
            path: path.to_path_buf(),
            expected: "a regular file",
            found: if meta.is_dir() {
                "a folder".into()
            } else {
                "a device, FIFO or socket".into()
            },
        });
    }
    let mut start = Vec::with_capacity(16);
    File::open(path)
        .map_err(read_err)?
        .take(16)
        .read_to_end(&mut start)
        .map_err(read_err)?;
    if start.starts_with(mcap::MAGIC) {
        return Ok(Kind::Mcap);
    }
    if start.starts_with(b"t,x1,") || start.starts_with(b"t,px1,") {
        return Ok(Kind::Csv);
    }
    Err(RecoverError::Refused {
        path: path.to_path_buf(),
        expected: "the temporary file of an MCAP log (starting with the MCAP magic) or of a \
                   trajectory CSV (starting with `t,x1,` or `t,px1,`)",
        found: crate::log::describe_start(&start),
    })
}

/// The target that the temporary file `part` stands for: `<name>` in its folder for
/// `.<name>.<random>.part`. Refused, asking for `--out`, when the name is not a temporary
/// output's or was cut to fit ([`crate::output::part_prefix`]).
pub fn default_target(part: &Path) -> Result<PathBuf, String> {
    let file = part
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    match part_name(part) {
        PartName::Target(t) => Ok(t),
        PartName::Cut(start) => Err(format!(
            "{}: expected a temporary name that tells its target, found one cut to fit (the \
             target's name is longer and starts with `{start}`): give the target with --out",
            part.display()
        )),
        PartName::Other => Err(format!(
            "{}: expected a temporary output's name `.<name>.<random>.part`, found `{file}`: give \
             the target with --out",
            part.display()
        )),
    }
}

/// What [`recover_csv`] kept.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvRecovery {
    /// Data rows kept (the header is not counted).
    pub rows: u64,
    /// Columns of the header, which every row kept has.
    pub columns: usize,
    /// The time `t` of the last row kept (s).
    pub last_t_s: Option<f64>,
    /// Bytes left out at the end: the line being written when the run stopped (and anything
    /// after a damaged line).
    pub cut_bytes: u64,
    /// The recovered file.
    pub path: PathBuf,
}

/// Whether `line` (with its newline) is a whole row of `columns` numbers as the CSV sink writes
/// them (the shortest round-trip form, `NaN`, `inf`, `-inf`).
fn whole_row(line: &[u8], columns: usize) -> Option<f64> {
    let text = std::str::from_utf8(line.strip_suffix(b"\n")?).ok()?;
    let mut fields = text.split(',');
    let t: f64 = fields.next()?.parse().ok()?;
    let mut n = 1;
    for f in fields {
        f.parse::<f64>().ok()?;
        n += 1;
    }
    (n == columns).then_some(t)
}

/// Recovers the trajectory CSV in `part` into `out` (written beside it and renamed over it when
/// complete): its header and every whole row up to the first line that is cut (or damaged: not
/// as many numbers as the header has columns). `part` is not changed.
pub fn recover_csv(part: &Path, out: &Path) -> Result<CsvRecovery, RecoverError> {
    let read_err = |cause| RecoverError::Read {
        path: part.to_path_buf(),
        cause,
    };
    let write_err = |cause: std::io::Error| RecoverError::Write {
        path: out.to_path_buf(),
        cause: cause.to_string(),
    };
    let file = File::open(part).map_err(read_err)?;
    let total = file.metadata().map_err(read_err)?.len();
    let mut reader = BufReader::with_capacity(1 << 16, file);
    let mut line = Vec::new();
    (&mut reader)
        .take(CSV_LINE_MAX)
        .read_until(b'\n', &mut line)
        .map_err(read_err)?;
    let header = line
        .strip_suffix(b"\n")
        .and_then(|h| std::str::from_utf8(h).ok())
        .filter(|h| h.starts_with("t,") && h.bytes().all(|b| b.is_ascii_graphic()));
    let Some(header) = header else {
        return Err(RecoverError::Refused {
            path: part.to_path_buf(),
            expected: "a CSV header line `t,...` ending in a newline",
            found: crate::log::describe_start(&line),
        });
    };
    let columns = header.split(',').count();
    let (target, pending) = open_output(out, Where::Beside).map_err(write_err)?;
    let mut w = BufWriter::with_capacity(1 << 16, target);
    w.write_all(&line).map_err(write_err)?;
    let mut kept = line.len() as u64;
    let mut rows = 0u64;
    let mut last_t_s = None;
    loop {
        line.clear();
        let n = (&mut reader)
            .take(CSV_LINE_MAX)
            .read_until(b'\n', &mut line)
            .map_err(read_err)?;
        if n == 0 {
            break;
        }
        let Some(t) = whole_row(&line, columns) else {
            break;
        };
        w.write_all(&line).map_err(write_err)?;
        kept += n as u64;
        rows += 1;
        last_t_s = Some(t);
    }
    let file = w.into_inner().map_err(|e| write_err(e.into_error()))?;
    commit(file, pending).map_err(write_err)?;
    Ok(CsvRecovery {
        rows,
        columns,
        last_t_s,
        cut_bytes: total.saturating_sub(kept),
        path: out.to_path_buf(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_is_whole_only_with_its_newline_and_every_column_a_number() {
        assert_eq!(whole_row(b"0.5,1.0,NaN,-inf\n", 4), Some(0.5));
        assert_eq!(whole_row(b"0.5,1.0,2.0,3.0", 4), None);
        assert_eq!(whole_row(b"0.5,1.0,2.0\n", 4), None);
        assert_eq!(whole_row(b"0.5,1.0,2.0,3.\0\0\n", 4), None);
        assert_eq!(whole_row(b"0.5,1.0,2.0,3.0,4\n", 4), None);
    }

    #[test]
    fn the_target_is_read_from_the_temporary_name() {
        assert_eq!(
            default_target(Path::new("d/.run.mcap.aB3xYz.part")),
            Ok(PathBuf::from("d/run.mcap"))
        );
        let e = default_target(Path::new("d/run.mcap")).unwrap_err();
        assert!(e.contains("--out") && e.contains("`run.mcap`"), "{e}");
        let long = "x".repeat(300);
        let prefix = crate::output::part_prefix(&long);
        let part = format!("{prefix}aB3xYz.part");
        assert!(part.len() <= 255, "{}", part.len());
        let e = default_target(Path::new(&part)).unwrap_err();
        assert!(e.contains("cut to fit") && e.contains("--out"), "{e}");
        // A name that fits is kept whole, even at the longest.
        let fits = "y".repeat(242);
        let part = format!("{}aB3xYz.part", crate::output::part_prefix(&fits));
        assert_eq!(part.len(), 255);
        assert_eq!(default_target(Path::new(&part)), Ok(PathBuf::from(&fits)));
    }
}
