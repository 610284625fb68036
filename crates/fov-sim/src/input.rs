//! Reading an input file (a scenario or a campaign spec) with bounds: at most
//! [`InputLimits::max_bytes`] bytes, and, for anything that is not a regular file (a named pipe,
//! a device, standard input given as `-`), at most [`InputLimits::timeout`] of waiting.
//!
//! A regular file larger than the limit is refused from its size before a byte is read; other
//! inputs are read in a worker thread up to one byte past the limit, so `/dev/zero` is refused
//! after the limit instead of filling the memory, and a pipe nobody writes is refused after the
//! timeout instead of blocking for ever. A folder, a missing file and a file that is not UTF-8
//! are named as such.
//!
//! The limits come from the environment: `FOV_MAX_INPUT_BYTES` (default 64 MiB) and
//! `FOV_INPUT_TIMEOUT_S` (default 10 s).

use std::io::Read;
use std::path::Path;
use std::time::Duration;

/// Default largest input, in bytes (64 MiB).
pub const DEFAULT_MAX_INPUT_BYTES: u64 = 64 << 20;
/// Default wait for an input that is not a regular file.
pub const DEFAULT_INPUT_TIMEOUT_S: f64 = 10.0;
/// The environment variable that sets [`InputLimits::max_bytes`].
pub const MAX_BYTES_VAR: &str = "FOV_MAX_INPUT_BYTES";
/// The environment variable that sets [`InputLimits::timeout`] (seconds).
pub const TIMEOUT_VAR: &str = "FOV_INPUT_TIMEOUT_S";

/// How much of an input is read, and how long a pipe or device may keep us waiting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputLimits {
    /// Largest accepted input, in bytes.
    pub max_bytes: u64,
    /// Longest wait for an input that is not a regular file.
    pub timeout: Duration,
}

impl Default for InputLimits {
    fn default() -> Self {
        Self {
            max_bytes: DEFAULT_MAX_INPUT_BYTES,
            timeout: Duration::from_secs_f64(DEFAULT_INPUT_TIMEOUT_S),
        }
    }
}

impl InputLimits {
    /// The defaults, overridden by `FOV_MAX_INPUT_BYTES` and `FOV_INPUT_TIMEOUT_S`.
    pub fn from_env() -> Result<Self, InputError> {
        let mut limits = Self::default();
        if let Ok(v) = std::env::var(MAX_BYTES_VAR) {
            limits.max_bytes =
                v.trim()
                    .parse::<u64>()
                    .ok()
                    .filter(|&b| b > 0)
                    .ok_or_else(|| InputError::Environment {
                        var: MAX_BYTES_VAR,
                        expected: "a whole number of bytes, at least 1",
                        found: v.clone(),
                    })?;
        }
        if let Ok(v) = std::env::var(TIMEOUT_VAR) {
            let secs = v
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|s| s.is_finite() && *s > 0.0 && *s <= 1e6);
            limits.timeout =
                secs.map(Duration::from_secs_f64)
                    .ok_or_else(|| InputError::Environment {
                        var: TIMEOUT_VAR,
                        expected: "seconds, more than 0 and at most 1e6",
                        found: v.clone(),
                    })?;
        }
        Ok(limits)
    }
}

/// Why an input could not be read.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// Nothing at the path.
    #[error("{path}: no such file")]
    Missing {
        /// Path.
        path: String,
    },
    /// The path is a folder.
    #[error("{path}: expected a file, found a folder")]
    Folder {
        /// Path.
        path: String,
    },
    /// More bytes than the limit.
    #[error(
        "{path}: expected at most {limit} bytes ({var} raises the limit), found {found}",
        var = MAX_BYTES_VAR
    )]
    TooLarge {
        /// Path.
        path: String,
        /// The limit.
        limit: u64,
        /// What was found: a size, or "more" for a stream cut at the limit.
        found: String,
    },
    /// A pipe or device that gave no end of input within the timeout.
    #[error(
        "{path}: expected the whole input within {secs} s ({var} raises it), found no end of input (a named pipe nobody writes?)",
        var = TIMEOUT_VAR
    )]
    Timeout {
        /// Path.
        path: String,
        /// The timeout in seconds.
        secs: f64,
    },
    /// Not UTF-8.
    #[error("{path}: expected a UTF-8 TOML text, found bytes that are not UTF-8 (at byte {at})")]
    NotText {
        /// Path.
        path: String,
        /// Offset of the first invalid byte.
        at: usize,
    },
    /// Parsing would take more memory than the process can allocate.
    #[error(
        "{path}: parsing {bytes} bytes of TOML needs about {need_mb} MB, which this process cannot allocate (a smaller file, or a `[formation]` instead of a long `[[robots]]` list)"
    )]
    Memory {
        /// Path.
        path: String,
        /// The file's size.
        bytes: usize,
        /// The estimate, in MiB.
        need_mb: usize,
    },
    /// Another failure of the operating system.
    #[error("{path}: cannot read: {cause}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        cause: std::io::Error,
    },
    /// A limit from the environment that does not parse.
    #[error("environment variable {var}: expected {expected}, found `{found}`")]
    Environment {
        /// The variable.
        var: &'static str,
        /// What it takes.
        expected: &'static str,
        /// Its value.
        found: String,
    },
}

/// Peak memory of parsing and validating a TOML scenario, in bytes per byte of text (measured:
/// a 7.5 MB `[[robots]]` file of 10⁵ robots peaks at 330 MB, 44 per byte, building included).
pub const PARSE_BYTES_PER_BYTE: usize = 48;

/// Reads `path` (`-`: standard input) as UTF-8 TOML text within `limits`, and checks that the
/// process can allocate what parsing it takes ([`PARSE_BYTES_PER_BYTE`]; the check reserves
/// address space and touches no page), so that a large file under a memory limit is refused
/// with that estimate instead of aborting the parser.
pub fn read_text(path: &Path, limits: InputLimits) -> Result<String, InputError> {
    let shown = path.display().to_string();
    let bytes = read_bytes(path, &shown, limits)?;
    if bytes.len() as u64 > limits.max_bytes {
        return Err(too_large(&shown, limits, "more".to_string()));
    }
    let need = bytes.len().saturating_mul(PARSE_BYTES_PER_BYTE);
    if !crate::memory::reservable(need as u64) {
        return Err(InputError::Memory {
            path: shown,
            bytes: bytes.len(),
            need_mb: need.div_ceil(1 << 20),
        });
    }
    String::from_utf8(bytes).map_err(|e| InputError::NotText {
        path: shown,
        at: e.utf8_error().valid_up_to(),
    })
}

fn too_large(shown: &str, limits: InputLimits, found: String) -> InputError {
    InputError::TooLarge {
        path: shown.to_string(),
        limit: limits.max_bytes,
        found,
    }
}

/// The bytes of `path`, at most one past the limit (which [`read_text`] refuses).
fn read_bytes(path: &Path, shown: &str, limits: InputLimits) -> Result<Vec<u8>, InputError> {
    let io = |cause: std::io::Error| InputError::Io {
        path: shown.to_string(),
        cause,
    };
    let stdin = path.as_os_str() == "-";
    if !stdin {
        let meta = match std::fs::metadata(path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(InputError::Missing {
                    path: shown.to_string(),
                });
            }
            Err(e) => return Err(io(e)),
        };
        if meta.is_dir() {
            return Err(InputError::Folder {
                path: shown.to_string(),
            });
        }
        if meta.is_file() {
            if meta.len() > limits.max_bytes {
                return Err(too_large(shown, limits, format!("{} bytes", meta.len())));
            }
            // The file may grow between the size check and the read: read one byte past the
            // limit at most.
            let file = std::fs::File::open(path).map_err(io)?;
            return take_at_most(file, limits.max_bytes).map_err(io);
        }
    }
    // A pipe, a device, a socket or standard input: read in a worker, so that a source that
    // never ends (or never opens: a FIFO without a writer blocks in `open`) is given up after
    // the timeout. The worker is left blocked; the command exits with the error.
    let (tx, rx) = std::sync::mpsc::channel();
    let owned = path.to_path_buf();
    let max = limits.max_bytes;
    std::thread::Builder::new()
        .name("fov-input".to_string())
        .spawn(move || {
            let result = if stdin {
                take_at_most(std::io::stdin().lock(), max)
            } else {
                std::fs::File::open(&owned).and_then(|f| take_at_most(f, max))
            };
            let _ = tx.send(result);
        })
        .map_err(io)?;
    match rx.recv_timeout(limits.timeout) {
        Ok(Ok(bytes)) => Ok(bytes),
        Ok(Err(e)) => Err(io(e)),
        Err(_) => Err(InputError::Timeout {
            path: shown.to_string(),
            secs: limits.timeout.as_secs_f64(),
        }),
    }
}

/// At most `max + 1` bytes of `r` (one past the limit tells an input that is too large).
fn take_at_most(r: impl Read, max: u64) -> std::io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    r.take(max.saturating_add(1)).read_to_end(&mut bytes)?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(max_bytes: u64, timeout_s: f64) -> InputLimits {
        InputLimits {
            max_bytes,
            timeout: Duration::from_secs_f64(timeout_s),
        }
    }

    #[test]
    fn a_regular_file_within_the_limit_is_read_and_one_byte_over_is_refused_by_its_size() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.toml");
        std::fs::write(&p, "name = \"x\"\n").unwrap();
        assert_eq!(read_text(&p, limits(11, 1.0)).unwrap(), "name = \"x\"\n");
        let err = read_text(&p, limits(10, 1.0)).unwrap_err().to_string();
        assert!(err.contains("expected at most 10 bytes"), "{err}");
        assert!(err.contains("found 11 bytes"), "{err}");
        assert!(err.contains(MAX_BYTES_VAR), "{err}");
    }

    #[test]
    fn a_device_that_never_ends_is_cut_at_the_limit() {
        let err = read_text(Path::new("/dev/zero"), limits(1 << 16, 5.0))
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("/dev/zero: expected at most 65536 bytes"),
            "{err}"
        );
        assert!(err.ends_with("found more"), "{err}");
    }

    #[test]
    fn missing_files_folders_and_bytes_that_are_not_text_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.toml");
        let e = read_text(&missing, InputLimits::default()).unwrap_err();
        assert!(matches!(e, InputError::Missing { .. }), "{e}");
        assert!(e.to_string().ends_with("nope.toml: no such file"), "{e}");
        let e = read_text(dir.path(), InputLimits::default()).unwrap_err();
        assert!(
            e.to_string().ends_with("expected a file, found a folder"),
            "{e}"
        );
        let bin = dir.path().join("b.toml");
        std::fs::write(&bin, [b'a', 0xff, b'b']).unwrap();
        let e = read_text(&bin, InputLimits::default()).unwrap_err();
        assert!(matches!(e, InputError::NotText { at: 1, .. }), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn a_named_pipe_nobody_writes_is_given_up_after_the_timeout() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("fifo.toml");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if !made.is_ok_and(|s| s.success()) {
            eprintln!("mkfifo unavailable: skipped");
            return;
        }
        let start = std::time::Instant::now();
        let e = read_text(&fifo, limits(1024, 0.3)).unwrap_err();
        assert!(matches!(e, InputError::Timeout { .. }), "{e}");
        assert!(e.to_string().contains("within 0.3 s"), "{e}");
        assert!(start.elapsed() < Duration::from_secs(5));
    }
}
