//! Python bindings of fov (module `fov._fov`, wrapped by the pure-Python package `fov`).
//!
//! The bindings stay thin: they convert at the boundary, release the GIL for the simulation and
//! hand arrays back as little-endian `f64` bytes that `fov` turns into numpy arrays.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

create_exception!(
    _fov,
    FovError,
    PyException,
    "Any error reported by fov (bad input, failed design)."
);

fn err(e: impl std::fmt::Display) -> PyErr {
    FovError::new_err(e.to_string())
}

/// Names of the built-in scenarios.
#[pyfunction]
fn builtin_scenarios() -> Vec<String> {
    fov_sim::scenario::BUILTINS
        .iter()
        .map(|b| b.0.to_string())
        .collect()
}

/// TOML text of a built-in scenario.
#[pyfunction]
fn builtin_toml(name: &str) -> PyResult<String> {
    fov_sim::scenario::builtin_text(name)
        .map(str::to_string)
        .ok_or_else(|| err(fov_sim::ScenarioError::Unknown(name.to_string())))
}

/// Validates scenario TOML text and returns it as JSON (for editing as a dict).
#[pyfunction]
fn scenario_to_json(toml_text: &str, origin: &str) -> PyResult<String> {
    let sc = fov_sim::Scenario::from_toml_str(toml_text, origin).map_err(err)?;
    serde_json::to_string(&sc).map_err(err)
}

/// Validates a scenario given as JSON and returns its TOML text.
#[pyfunction]
fn scenario_from_json(json_text: &str) -> PyResult<String> {
    let sc: fov_sim::Scenario =
        serde_json::from_str(json_text).map_err(|e| err(format!("scenario: {e}")))?;
    let text = sc.to_toml();
    fov_sim::Scenario::from_toml_str(&text, &sc.name).map_err(err)?;
    Ok(text)
}

fn f64_bytes<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyBytes> {
    let mut out = Vec::with_capacity(v.len() * 8);
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
    PyBytes::new(py, &out)
}

/// Runs scenario TOML text, writing an MCAP log to `log` if given. Returns (summary JSON, dict of
/// name -> (bytes, shape)).
#[pyfunction]
#[pyo3(signature = (toml_text, origin, log_every = 1, log = None))]
fn simulate<'py>(
    py: Python<'py>,
    toml_text: &str,
    origin: &str,
    log_every: u64,
    log: Option<std::path::PathBuf>,
) -> PyResult<(String, Bound<'py, PyDict>)> {
    if log_every == 0 {
        return Err(err("log_every: expected an integer >= 1, found 0"));
    }
    let sc = fov_sim::Scenario::from_toml_str(toml_text, origin).map_err(err)?;
    if let Some(path) = &log {
        std::fs::File::create(path).map_err(|e| {
            err(format!(
                "{}: cannot create the MCAP log: {e}",
                path.display()
            ))
        })?;
    }
    let result = py.detach(|| -> Result<fov_sim::RunResult, String> {
        let result = fov_sim::run(
            &sc,
            fov_sim::RunOptions {
                record_every: log_every,
            },
        )
        .map_err(|e| e.to_string())?;
        if let Some(path) = &log {
            fov_sim::log::write_mcap(path, &sc, &result).map_err(|e| e.to_string())?;
        }
        Ok(result)
    });
    let result = result.map_err(err)?;
    let tr = &result.trajectory;
    let (t, n, m) = (tr.len(), tr.robots, tr.edges);
    let d = PyDict::new(py);
    d.set_item("t", (f64_bytes(py, &tr.t_s), vec![t]))?;
    d.set_item("pose", (f64_bytes(py, &tr.pose), vec![t, n, 3]))?;
    d.set_item(
        "pose_estimate",
        (f64_bytes(py, &tr.estimate), vec![t, n, 2]),
    )?;
    d.set_item("measured", (f64_bytes(py, &tr.measured), vec![t, n, 2]))?;
    d.set_item("e_tilde", (f64_bytes(py, &tr.e_tilde), vec![t, n, 2]))?;
    d.set_item("gains", (f64_bytes(py, &tr.gains), vec![t, m]))?;
    d.set_item("cost", (f64_bytes(py, &tr.cost), vec![t, n]))?;
    d.set_item("lyapunov", (f64_bytes(py, &tr.lyapunov), vec![t]))?;
    let active: Vec<f64> = tr
        .active
        .iter()
        .map(|&a| if a { 1.0 } else { 0.0 })
        .collect();
    d.set_item("active", (f64_bytes(py, &active), vec![t, m]))?;
    let summary = serde_json::to_string(&result.summary).map_err(err)?;
    Ok((summary, d))
}

/// Graph algebra report as JSON (the `fov check-graph --json` object).
#[pyfunction]
fn check_graph(robots: usize, edges: Vec<(usize, usize)>) -> PyResult<String> {
    let text = edges
        .iter()
        .map(|(a, b)| format!("{a}-{b}"))
        .collect::<Vec<_>>()
        .join(",");
    let g = fov_core::DiGraph::parse(robots, &text).map_err(err)?;
    Ok(fov_sim::design::graph_report(&g).to_string())
}

/// H∞ observer gain design as JSON (the `fov design-observer --json` object).
#[pyfunction]
fn design_observer(py: Python<'_>, a: &str, gamma: f64, r: f64) -> PyResult<String> {
    let a = fov_sim::design::parse_a(a).map_err(err)?;
    let d = py
        .detach(|| fov_sim::design::design(&fov_sim::design::DesignRequest { a, gamma, r }))
        .map_err(err)?;
    Ok(fov_sim::design::design_report(&d).to_string())
}

/// The native module.
#[pymodule]
fn _fov(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("FovError", m.py().get_type::<FovError>())?;
    m.add_function(wrap_pyfunction!(builtin_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_toml, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_to_json, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(check_graph, m)?)?;
    m.add_function(wrap_pyfunction!(design_observer, m)?)?;
    Ok(())
}
