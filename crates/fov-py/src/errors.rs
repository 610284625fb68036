//! The exception hierarchy of `fov` and the guard that keeps Rust panics out of Python.
//!
//! ```text
//! FovError(Exception)
//! ├── ScenarioError(FovError, ValueError)   a scenario that does not read or validate
//! ├── GraphError(FovError, ValueError)      bad arguments of check_graph
//! ├── DesignError(FovError, ValueError)     bad arguments or a failed observer design
//! └── RunStopped(FovError)                  a run that ended early; `.run` holds what was computed
//!
//! FovWarning(UserWarning)                   an input accepted that has no effect (or not yet)
//! ```
//!
//! `FovError` is a static exception type; the subclasses have two bases each, which
//! `create_exception!` cannot express, so they are built once with `type(...)` and kept.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use std::panic::{AssertUnwindSafe, catch_unwind};

create_exception!(
    fov,
    FovError,
    PyException,
    "Any error reported by fov (bad input, failed design, a run that stopped early)."
);

create_exception!(
    fov,
    FovWarning,
    PyUserWarning,
    "An input fov accepted that has no effect in this configuration, or whose effect is limited \
     (a fault nothing reads, a fault that starts after the run's end, rows not kept); the \
     message names the input and what is missing."
);

/// The classes below `FovError`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `fov.FovError` itself.
    Fov,
    /// `fov.ScenarioError`.
    Scenario,
    /// `fov.GraphError`.
    Graph,
    /// `fov.DesignError`.
    Design,
    /// `fov.RunStopped`.
    RunStopped,
}

/// (name, docstring, also a ValueError).
const SUBCLASSES: [(Kind, &str, &str, bool); 4] = [
    (
        Kind::Scenario,
        "ScenarioError",
        "A scenario that cannot be read or does not validate; the message names the file and the field.",
        true,
    ),
    (
        Kind::Graph,
        "GraphError",
        "Bad arguments of fov.check_graph; the message names the argument (`n`, `edges[k]`).",
        true,
    ),
    (
        Kind::Design,
        "DesignError",
        "Bad arguments of fov.design_observer (`a`, `gamma`, `r`), or a synthesis that failed.",
        true,
    ),
    (
        Kind::RunStopped,
        "RunStopped",
        "A run that stopped before its horizon (the state diverged); `.run` is the partial fov.Run, \
         with `.run.summary[\"stopped\"]` saying when and why.",
        false,
    ),
];

static CLASSES: PyOnceLock<Vec<(Kind, Py<PyType>)>> = PyOnceLock::new();

fn classes(py: Python<'_>) -> PyResult<&Vec<(Kind, Py<PyType>)>> {
    CLASSES.get_or_try_init(py, || {
        let base = py.get_type::<FovError>();
        let type_ = py.import("builtins")?.getattr("type")?;
        let mut out = Vec::with_capacity(SUBCLASSES.len());
        for (kind, name, doc, value_error) in SUBCLASSES {
            let bases = if value_error {
                PyTuple::new(py, [base.clone(), py.get_type::<PyValueError>()])?
            } else {
                PyTuple::new(py, [base.clone()])?
            };
            let attrs = PyDict::new(py);
            attrs.set_item("__module__", "fov")?;
            attrs.set_item("__qualname__", name)?;
            attrs.set_item("__doc__", doc)?;
            if kind == Kind::RunStopped {
                attrs.set_item("run", py.None())?;
            }
            let class = type_.call1((name, bases, attrs))?.cast_into::<PyType>()?;
            out.push((kind, class.unbind()));
        }
        Ok(out)
    })
}

/// The Python class of `kind`.
pub fn class(py: Python<'_>, kind: Kind) -> PyResult<Bound<'_, PyType>> {
    if kind == Kind::Fov {
        return Ok(py.get_type::<FovError>());
    }
    let found = classes(py)?.iter().find(|(k, _)| *k == kind);
    match found {
        Some((_, c)) => Ok(c.bind(py).clone()),
        None => Err(FovError::new_err(format!(
            "internal error: no exception class for {kind:?}"
        ))),
    }
}

/// Adds every class to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("FovError", py.get_type::<FovError>())?;
    m.add("FovWarning", py.get_type::<FovWarning>())?;
    for ((_, name, _, _), (_, c)) in SUBCLASSES.iter().zip(classes(py)?) {
        m.add(*name, c.bind(py))?;
    }
    Ok(())
}

/// An error of class `kind` with `message` (acquires the GIL if needed).
pub fn error(kind: Kind, message: impl std::fmt::Display) -> PyErr {
    let message = message.to_string();
    Python::attach(|py| match class(py, kind) {
        Ok(c) => PyErr::from_type(c, message),
        Err(e) => e,
    })
}

/// `fov.FovError(message)`.
pub fn fov(message: impl std::fmt::Display) -> PyErr {
    FovError::new_err(message.to_string())
}

/// The text of a panic payload.
pub fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".to_string()
    }
}

/// The `FovError` that replaces a panic in `function`.
pub fn internal(function: &str, payload: &(dyn std::any::Any + Send)) -> PyErr {
    fov(format!(
        "internal error in fov.{function}: {} (this is a bug in fov; please report it with the \
         call that caused it)",
        panic_text(payload)
    ))
}

/// Runs the body of the entry point `function`, turning a panic into `FovError` so that no
/// `PanicException` (which `except Exception` does not catch) ever reaches Python.
pub fn guard<T>(function: &str, body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(result) => result,
        Err(payload) => Err(internal(function, payload.as_ref())),
    }
}
