//! Long computations that Ctrl-C can stop.
//!
//! Python runs its signal handlers only on the main thread, between bytecodes: a Rust loop that
//! holds the thread for minutes never lets `KeyboardInterrupt` happen. [`run_interruptible`]
//! moves the work to a scoped worker thread (the GIL released) and keeps the calling thread
//! waking every [`POLL`] to call `check_signals`. When a handler raises, the work's
//! [`Interrupt`] flag is raised, the worker is joined (the run loop stops within a few hundred
//! steps, the campaign workers between runs) and the handler's exception is returned.

use crate::errors;
use fov_sim::interrupt::{Interrupt, SIGINT};
use pyo3::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Duration;

/// How often the calling thread looks for pending signals.
pub const POLL: Duration = Duration::from_millis(50);

/// Runs `work` on a worker thread without the GIL while the calling thread services Python
/// signals. `work` gets the [`Interrupt`] to pass to the run loop or the campaign; it is raised
/// when a signal handler raises (usually `KeyboardInterrupt`), and that exception is returned
/// once `work` has returned. A panic in `work` becomes `FovError` ("internal error in
/// fov.`function`").
pub fn run_interruptible<T, F>(py: Python<'_>, function: &str, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce(Interrupt) -> T + Send,
{
    let interrupt = Interrupt::new();
    let outcome = py.detach(|| {
        std::thread::scope(|scope| {
            let (tx, rx) = mpsc::channel();
            let flag = interrupt.clone();
            let worker = std::thread::Builder::new()
                .name(format!("fov.{function}"))
                .spawn_scoped(scope, move || {
                    let result = catch_unwind(AssertUnwindSafe(|| work(flag)));
                    // The receiver lives until the scope ends: this cannot fail.
                    let _ = tx.send(result);
                });
            if let Err(e) = worker {
                return Outcome::Failed(format!("cannot start a worker thread: {e}"));
            }
            let mut raised: Option<PyErr> = None;
            loop {
                match rx.recv_timeout(POLL) {
                    Ok(result) => {
                        return match (raised, result) {
                            (Some(e), _) => Outcome::Signal(e),
                            (None, Ok(value)) => Outcome::Done(value),
                            (None, Err(payload)) => Outcome::Panic(payload),
                        };
                    }
                    Err(RecvTimeoutError::Timeout) => {
                        if raised.is_none()
                            && let Err(e) = Python::attach(|py| py.check_signals())
                        {
                            // Stop the work, then wait for it to return.
                            interrupt.request(SIGINT);
                            raised = Some(e);
                        }
                    }
                    Err(RecvTimeoutError::Disconnected) => {
                        return Outcome::Failed("the worker thread ended without a result".into());
                    }
                }
            }
        })
    });
    match outcome {
        Outcome::Done(value) => Ok(value),
        Outcome::Signal(e) => Err(e),
        Outcome::Panic(payload) => Err(errors::internal(function, payload.as_ref())),
        Outcome::Failed(message) => Err(errors::fov(format!(
            "internal error in fov.{function}: {message}"
        ))),
    }
}

enum Outcome<T> {
    Done(T),
    Signal(PyErr),
    Panic(Box<dyn std::any::Any + Send>),
    Failed(String),
}
