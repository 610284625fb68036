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
        let result =
            fov_sim::run(&sc, fov_sim::RunOptions::every(log_every)).map_err(|e| e.to_string())?;
        if let Some(path) = &log {
            fov_sim::log::write_mcap(path, &sc.build().map_err(|e| e.to_string())?, &result)
                .map_err(|e| e.to_string())?;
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

fn f64_vec(name: &str, data: &[u8], len: usize) -> PyResult<Vec<f64>> {
    if data.len() != len * 8 {
        return Err(err(format!(
            "{name}: expected {len} float64 values, found {} bytes",
            data.len()
        )));
    }
    Ok(data
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect())
}

/// Φ, Ψ and their derivatives for N configurations given as little-endian float64 bytes:
/// `p_i` (N×2), `theta_i` (N), `p_j` (N×2). Returns name -> (bytes, shape).
#[pyfunction]
#[pyo3(signature = (p_i, theta_i, p_j, n, range_m, half_aperture_deg, lookahead_m, sigma_sq_m2, matlab_far_side_half))]
fn potentials<'py>(
    py: Python<'py>,
    p_i: &[u8],
    theta_i: &[u8],
    p_j: &[u8],
    n: usize,
    range_m: f64,
    half_aperture_deg: f64,
    lookahead_m: f64,
    sigma_sq_m2: f64,
    matlab_far_side_half: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let fov = fov_core::Fov::new(range_m, half_aperture_deg.to_radians()).map_err(|e| {
        if e.field == "half_aperture_rad" {
            err(format!(
                "half_aperture_deg: expected a half-aperture in (0, 90) degrees, found {half_aperture_deg}"
            ))
        } else {
            err(e)
        }
    })?;
    let pp = fov_core::PotentialParams {
        fov,
        lookahead_m,
        sigma_sq_m2,
        matlab_far_side_half,
    };
    pp.validate().map_err(err)?;
    let (pi, th, pj) = (
        f64_vec("p_i", p_i, 2 * n)?,
        f64_vec("theta_i", theta_i, n)?,
        f64_vec("p_j", p_j, 2 * n)?,
    );
    let mut cols: Vec<(&str, Vec<f64>, Vec<usize>)> = vec![
        ("delta", Vec::with_capacity(3 * n), vec![n, 3]),
        ("phi", Vec::with_capacity(n), vec![n]),
        ("psi", Vec::with_capacity(n), vec![n]),
        ("grad_p_phi", Vec::with_capacity(2 * n), vec![n, 2]),
        ("dtheta_phi", Vec::with_capacity(n), vec![n]),
        ("grad_p_psi", Vec::with_capacity(2 * n), vec![n, 2]),
        ("dtheta_psi", Vec::with_capacity(n), vec![n]),
        ("hess_pp", Vec::with_capacity(4 * n), vec![n, 2, 2]),
        ("hess_ptheta", Vec::with_capacity(2 * n), vec![n, 2]),
        ("hess_thetatheta", Vec::with_capacity(n), vec![n]),
    ];
    for k in 0..n {
        let a = nalgebra::Vector2::new(pi[2 * k], pi[2 * k + 1]);
        let b = nalgebra::Vector2::new(pj[2 * k], pj[2 * k + 1]);
        let (g, h) = pp.evaluate(&a, th[k], &b);
        cols[0].1.extend_from_slice(&g.delta_m);
        cols[1].1.push(g.phi);
        cols[2].1.push(g.psi);
        cols[3].1.extend_from_slice(g.grad_p_phi.as_slice());
        cols[4].1.push(g.dtheta_phi);
        cols[5].1.extend_from_slice(g.grad_p_psi.as_slice());
        cols[6].1.push(g.dtheta_psi);
        // Row-major 2×2.
        let m = h.hess_pp;
        cols[7]
            .1
            .extend_from_slice(&[m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]]);
        cols[8].1.extend_from_slice(h.hess_ptheta.as_slice());
        cols[9].1.push(h.hess_thetatheta);
    }
    let d = PyDict::new(py);
    for (name, data, shape) in cols {
        d.set_item(name, (f64_bytes(py, &data), shape))?;
    }
    Ok(d)
}

/// H∞ observer gain design as JSON (the `fov design-observer --json` object).
#[pyfunction]
fn design_observer(py: Python<'_>, a: &str, gamma: f64, r: f64) -> PyResult<String> {
    let a = fov_sim::design::parse_a(a, "a").map_err(err)?;
    let d = py
        .detach(|| fov_core::hinf::design_observer(&a, gamma, r))
        .map_err(|e| err(e.message_with(|p| p.name().to_string())))?;
    serde_json::to_string(&fov_sim::design::DesignReport::from(&d)).map_err(err)
}

fn campaign_spec(
    text: &str,
    origin: &str,
    base_dir: &str,
    runs: Option<u64>,
    seed: Option<u64>,
) -> PyResult<fov_sim::campaign::CampaignSpec> {
    use fov_sim::campaign::{CampaignOptions, CampaignSpec};
    let spec =
        CampaignSpec::from_toml_str(text, origin, std::path::Path::new(base_dir)).map_err(err)?;
    spec.resolved(&CampaignOptions {
        runs,
        seed,
        ..CampaignOptions::default()
    })
    .map_err(err)
}

type Columns<'py> = Bound<'py, PyDict>;

fn campaign_output<'py>(
    py: Python<'py>,
    result: &fov_sim::campaign::CampaignResult,
) -> PyResult<(String, Columns<'py>, String)> {
    use fov_sim::campaign::Column;
    let d = PyDict::new(py);
    for (name, col) in result.columns() {
        match col {
            Column::F64(v) => d.set_item(name, ("f8", f64_bytes(py, &v)))?,
            Column::U64(v) => {
                let mut out = Vec::with_capacity(v.len() * 8);
                for x in v {
                    out.extend_from_slice(&x.to_le_bytes());
                }
                d.set_item(name, ("u8", PyBytes::new(py, &out)))?
            }
            Column::Bool(v) => d.set_item(name, ("bool", v))?,
            Column::Str(v) => d.set_item(name, ("str", v))?,
        }
    }
    let summary = serde_json::to_string(&result.summary).map_err(err)?;
    Ok((summary, d, result.csv()))
}

/// Runs a campaign (or one shard of it) in memory. Returns (summary JSON, columns, runs.csv).
#[pyfunction]
#[pyo3(signature = (text, origin, base_dir, runs = None, threads = None, seed = None, shard = None))]
fn campaign<'py>(
    py: Python<'py>,
    text: &str,
    origin: &str,
    base_dir: &str,
    runs: Option<u64>,
    threads: Option<usize>,
    seed: Option<u64>,
    shard: Option<(u64, u64)>,
) -> PyResult<(String, Columns<'py>, String)> {
    use fov_sim::campaign::{CampaignOptions, run_campaign};
    if threads == Some(0) {
        return Err(err("threads: expected an integer >= 1, found 0"));
    }
    if let Some((i, n)) = shard
        && (n == 0 || i >= n)
    {
        return Err(err(format!(
            "shard: expected (i, n) with 0 <= i < n, found ({i}, {n})"
        )));
    }
    let spec = campaign_spec(text, origin, base_dir, runs, seed)?;
    let opts = CampaignOptions {
        threads,
        shard,
        ..CampaignOptions::default()
    };
    let result = py.detach(|| run_campaign(&spec, &opts)).map_err(err)?;
    campaign_output(py, &result)
}

/// Validates a campaign spec (with overrides); returns the number of runs.
#[pyfunction]
#[pyo3(signature = (text, origin, base_dir, runs = None, seed = None))]
fn campaign_check(
    text: &str,
    origin: &str,
    base_dir: &str,
    runs: Option<u64>,
    seed: Option<u64>,
) -> PyResult<u64> {
    Ok(campaign_spec(text, origin, base_dir, runs, seed)?.total_runs())
}

/// Joins the runs.csv texts of every shard into the unsharded result.
#[pyfunction]
#[pyo3(signature = (text, origin, base_dir, parts, wall_s, runs = None, seed = None))]
fn campaign_merge<'py>(
    py: Python<'py>,
    text: &str,
    origin: &str,
    base_dir: &str,
    parts: Vec<String>,
    wall_s: f64,
    runs: Option<u64>,
    seed: Option<u64>,
) -> PyResult<(String, Columns<'py>, String)> {
    let spec = campaign_spec(text, origin, base_dir, runs, seed)?;
    let result = fov_sim::campaign::merge_csv(&spec, &parts, wall_s).map_err(err)?;
    campaign_output(py, &result)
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
    m.add_function(wrap_pyfunction!(potentials, m)?)?;
    m.add_function(wrap_pyfunction!(campaign, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_merge, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_check, m)?)?;
    Ok(())
}
