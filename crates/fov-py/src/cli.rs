//! The `fov` command inside the extension (`fov._fov.cli_main`, the body of the wheel's `fov`
//! console script and of `python -m fov`), and the shipped campaigns by name.

use crate::errors::{self, guard};
use pyo3::prelude::*;
use std::ffi::OsString;

/// The signals whose handlers the command installs (`fov_sim::interrupt::HANDLED`), by their
/// names in Python's `signal` module.
const SIGNALS: [&str; 3] = ["SIGINT", "SIGTERM", "SIGHUP"];

/// Runs the `fov` command with `argv` (`argv[0]` is the program name shown in its usage
/// lines) and returns its exit status, exactly as the `fov` binary would: same output, same
/// status, same handling of SIGINT, SIGTERM and SIGHUP (a signal before a command has outputs
/// ends the process at once with status 128 + its number; during `fov run` or `fov campaign` the
/// first one finishes every output and the command returns 128 + its number, a second one
/// ends the process). The GIL is released while the command runs.
///
/// Python's own handler of each of those signals (SIGINT's `KeyboardInterrupt`) is replaced by
/// the default before the command installs its handlers, which therefore stay the only ones:
/// meant for a process that runs the command and then exits with its status.
#[pyfunction]
#[pyo3(signature = (argv, after_help = None))]
pub fn cli_main(py: Python<'_>, argv: Vec<OsString>, after_help: Option<String>) -> PyResult<i32> {
    guard("cli_main", || {
        let signal = py.import("signal")?;
        let default = signal.getattr("SIG_DFL")?;
        let ignored = signal.getattr("SIG_IGN")?;
        for name in SIGNALS {
            let Ok(number) = signal.getattr(name) else {
                continue;
            };
            let current = signal.call_method1("getsignal", (&number,))?;
            // A Python handler (not the default, not ignored, not one installed outside
            // Python): the command's handlers would call it after their own.
            let python_handler = !(current.is_none()
                || current.eq(&default).unwrap_or(false)
                || current.eq(&ignored).unwrap_or(false));
            if python_handler {
                signal
                    .call_method1("signal", (&number, &default))
                    .map_err(|e| {
                        errors::fov(format!(
                            "cli_main: cannot replace Python's {name} handler by the command's \
                             (call it from the main thread): {e}"
                        ))
                    })?;
            }
        }
        let host = fov_sim::cli::Host { after_help };
        Ok(py.detach(|| fov_sim::cli::run_with(argv, &host)))
    })
}

/// Names of the campaigns shipped with fov.
#[pyfunction]
pub fn builtin_campaigns() -> PyResult<Vec<(String, String)>> {
    guard("builtin_campaigns", || {
        Ok(fov_sim::campaign::shipped::list()
            .into_iter()
            .map(|(name, description)| (name.to_string(), description))
            .collect())
    })
}

/// The spec text of a shipped campaign that runs from any folder (`fov show-campaign NAME`);
/// an unknown name raises `FovError` naming the close ones.
#[pyfunction]
pub fn builtin_campaign_toml(name: &str) -> PyResult<String> {
    guard("builtin_campaign_toml", || {
        fov_sim::campaign::shipped::text(name)
            .map_err(errors::fov)?
            .ok_or_else(|| errors::fov(fov_sim::campaign::shipped::unknown_message(name)))
    })
}
