//! Python bindings of fov (module `fov._fov`, wrapped by the pure-Python package `fov`).
//!
//! The bindings stay thin: they convert at the boundary, release the GIL for the simulation and
//! hand the recorded series back as numpy arrays that own the Rust buffers (no copy); `sim`
//! holds the runs stepped on demand (`fov.Sim`, `fov.gym`).

mod agents;
mod args;
mod batch;
mod cli;
mod convert;
mod errors;
mod gym;
mod interruptible;
mod sim;
mod source;

use args::{Int, Number, PositiveCount, arg, is_text, optional, repr};
use errors::{Kind, error, guard};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

fn err(e: impl std::fmt::Display) -> PyErr {
    errors::fov(e)
}

fn scenario_err(e: impl std::fmt::Display) -> PyErr {
    error(Kind::Scenario, e)
}

/// Names of the built-in scenarios.
#[pyfunction]
fn builtin_scenarios() -> PyResult<Vec<String>> {
    guard("builtin_scenarios", || {
        Ok(fov_sim::scenario::BUILTINS
            .iter()
            .map(|b| b.0.to_string())
            .collect())
    })
}

/// TOML text of a built-in scenario.
#[pyfunction]
fn builtin_toml(name: &str) -> PyResult<String> {
    guard("builtin_toml", || {
        fov_sim::scenario::builtin_text(name)
            .map(str::to_string)
            .ok_or_else(|| scenario_err(fov_sim::ScenarioError::Unknown(name.to_string())))
    })
}

/// TOML text given as a Python string, refused when it is not valid UTF-8.
fn toml_text(text: &Bound<'_, PyString>, origin: &str) -> PyResult<String> {
    convert::utf8(text, origin).map_err(scenario_err)
}

/// Validates scenario TOML text and returns its fields as a dict (defaults filled in).
#[pyfunction]
fn scenario_to_dict<'py>(
    py: Python<'py>,
    toml_text: &Bound<'py, PyString>,
    origin: &str,
) -> PyResult<Bound<'py, PyAny>> {
    guard("Scenario.from_toml", || {
        let text = self::toml_text(toml_text, origin)?;
        let sc = parse_scenario(&text, origin)?;
        let value = toml::Value::try_from(&sc)
            .map_err(|e| err(format!("internal error: {origin}: {e}")))?;
        convert::to_python(py, &value)
    })
}

/// `Scenario::from_toml_str`: validation errors name the scenario field (`control.k_p`,
/// `robots[2].position_m[0]`, `observer.design_gamma`).
fn parse_scenario(text: &str, origin: &str) -> PyResult<fov_sim::Scenario> {
    fov_sim::Scenario::from_toml_str(text, origin).map_err(scenario_err)
}

/// The scenario of a dict of fields (as edited in Python), validated; errors name the field.
fn scenario_of_dict(data: &Bound<'_, PyAny>, origin: &str) -> PyResult<fov_sim::Scenario> {
    let value = convert::to_toml(data, "").map_err(|e| scenario_err(format!("{origin}: {e}")))?;
    let Some(value @ toml::Value::Table(_)) = value else {
        return Err(scenario_err(format!(
            "{origin}: expected a dict of scenario fields, found {}",
            data.get_type().name()?
        )));
    };
    // Types first, with the path of the offending field (a TOML parser position would point
    // into text the user never wrote).
    let sc: fov_sim::Scenario = serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        // In the words of a scenario file, as the command line's (no Rust type names).
        let inner = fov_sim::words::plain(inner.message().trim_end());
        if path == "." {
            scenario_err(format!("{origin}: {inner}"))
        } else {
            scenario_err(format!("{origin}: field `{path}`: {inner}"))
        }
    })?;
    // Then exactly the validation of a TOML file.
    parse_scenario(&sc.to_toml(), origin)
}

/// Validates a scenario given as a dict of fields and returns its TOML text.
#[pyfunction]
fn scenario_from_dict(data: &Bound<'_, PyAny>, origin: &str) -> PyResult<String> {
    guard("Scenario.to_toml", || {
        Ok(scenario_of_dict(data, origin)?.to_toml())
    })
}

/// What the simulation worker hands back.
enum Simulated {
    Done(Box<fov_sim::RunResult>),
    /// The MCAP log could not be written.
    Log(String),
}

/// Runs scenario TOML text, writing an MCAP log to `log` if given. Returns (summary JSON, dict of
/// name -> numpy array). Ctrl-C stops the run within a fraction of a second and raises
/// `KeyboardInterrupt` (an interrupted run writes no log).
#[pyfunction]
#[pyo3(signature = (toml_text, origin, log_every, log = None))]
fn simulate<'py>(
    py: Python<'py>,
    toml_text: &Bound<'py, PyString>,
    origin: &str,
    log_every: &Bound<'py, PyAny>,
    log: Option<std::path::PathBuf>,
) -> PyResult<(String, Bound<'py, PyDict>)> {
    guard("simulate", || {
        let log_every = arg::<PositiveCount>(log_every, "log_every")?.0;
        simulate_body(py, toml_text, origin, log_every, log)
    })
}

fn simulate_body<'py>(
    py: Python<'py>,
    toml_text: &Bound<'py, PyString>,
    origin: &str,
    log_every: u64,
    log: Option<std::path::PathBuf>,
) -> PyResult<(String, Bound<'py, PyDict>)> {
    let text = self::toml_text(toml_text, origin)?;
    let sc = parse_scenario(&text, origin)?;
    let built = sc.build().map_err(scenario_err)?;
    // The log streams while the run goes, into a file beside `log` renamed over it when the
    // run ends (also when Ctrl-C stops it): created first, so a bad path fails before the run.
    let mut sink = match &log {
        Some(path) => Some(
            fov_sim::log::McapSink::create(path, &built, &fov_sim::log::LogOptions::default())
                .map_err(err)?,
        ),
        None => None,
    };
    let outcome = interruptible::run_interruptible(py, "simulate", |interrupt| {
        let opts = fov_sim::RunOptions::every(log_every).with_interrupt(interrupt.clone());
        let mut sinks: Vec<&mut dyn fov_sim::run::RowSink> = Vec::new();
        if let Some(s) = sink.as_mut() {
            sinks.push(s);
        }
        match fov_sim::run::run_built(&built, &opts, &mut sinks) {
            Ok(r) => Simulated::Done(Box::new(r)),
            Err(e) => Simulated::Log(e.to_string()),
        }
    });
    let result = match outcome {
        Ok(Simulated::Done(r)) => r,
        Ok(Simulated::Log(e)) => return Err(err(e)),
        Err(e) => return Err(e),
    };
    let summary = serde_json::to_string(&result.summary).map_err(err)?;
    Ok((summary, sim::trajectory_arrays(py, result.trajectory)?))
}

/// Largest `n` of [`check_graph`]: the report's incidence matrices are dense n × |E|, and
/// Assumption 1 is searched from every robot in turn (an n-sized buffer each).
pub const MAX_GRAPH_ROBOTS: u64 = 10_000;
/// Largest |E| of [`check_graph`]: Theorem 1 is decided on a dense 3|E| × 3|E| matrix.
pub const MAX_GRAPH_EDGES: usize = 300;

fn graph_err(message: String) -> PyErr {
    error(Kind::Graph, message)
}

/// `n` of [`check_graph`]: an integer 1 ..= [`MAX_GRAPH_ROBOTS`] (1.5 is refused, not
/// truncated).
fn graph_robots(n: &Bound<'_, PyAny>) -> PyResult<usize> {
    let low = |found: String| {
        graph_err(format!(
            "n: expected an integer number of robots >= 1, found {found}"
        ))
    };
    let Some((value, text)) = args::integer(n) else {
        return Err(low(repr(n)));
    };
    if value < 1 {
        return Err(low(text));
    }
    if value > i128::from(MAX_GRAPH_ROBOTS) {
        return Err(graph_err(format!(
            "n: expected at most {MAX_GRAPH_ROBOTS} robots, found {text}"
        )));
    }
    usize::try_from(value).map_err(|_| graph_err(format!("n: too large: {text}")))
}

/// `edges` of [`check_graph`]: at most [`MAX_GRAPH_EDGES`] pairs of integer robot numbers
/// 1 ..= n, as 0-based indices; errors name `edges[k]`.
fn graph_edges(edges: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<(usize, usize)>> {
    let not_a_list = || {
        graph_err(format!(
            "edges: expected a list of pairs (i, j) of robot numbers, found {}",
            repr(edges)
        ))
    };
    if is_text(edges) {
        return Err(not_a_list());
    }
    let items: Vec<Bound<'_, PyAny>> = edges
        .try_iter()
        .map_err(|_| not_a_list())?
        .collect::<PyResult<_>>()?;
    if items.len() > MAX_GRAPH_EDGES {
        return Err(graph_err(format!(
            "edges: expected at most {MAX_GRAPH_EDGES} edges (Theorem 1 is checked on a dense \
             3|E| × 3|E| matrix), found {}",
            items.len()
        )));
    }
    let mut pairs = Vec::with_capacity(items.len());
    for (k, item) in items.iter().enumerate() {
        // A row of a numpy array is shown (and read) as the plain list it holds.
        let is_array = item
            .get_type()
            .fully_qualified_name()
            .is_ok_and(|t| t == "numpy.ndarray");
        let item = if is_array {
            item.call_method0("tolist")?
        } else {
            item.clone()
        };
        let pair = args::entries(&item, 2, "").map_err(|_| {
            graph_err(format!(
                "edges[{k}]: expected a pair (i, j) of robot numbers, found {}",
                repr(&item)
            ))
        })?;
        let (Some((a, a_text)), Some((b, b_text))) =
            (args::integer(&pair[0]), args::integer(&pair[1]))
        else {
            return Err(graph_err(format!(
                "edges[{k}]: expected a pair (i, j) of integer robot numbers, found {}",
                args::pair_text(&pair[0], &pair[1])
            )));
        };
        let within = |v: i128| usize::try_from(v).is_ok_and(|v| (1..=n).contains(&v));
        if !(within(a) && within(b)) {
            let missing = if within(a) { &b_text } else { &a_text };
            return Err(graph_err(format!(
                "edges[{k}]: expected robot numbers between 1 and {n}, found ({a_text}, {b_text}) \
                 (robot {missing} does not exist)"
            )));
        }
        // Both are within 1 ..= n.
        pairs.push((a as usize - 1, b as usize - 1));
    }
    Ok(pairs)
}

/// Graph algebra report as JSON (the `fov check-graph --json` object). Robots are numbered from
/// 1; errors name the Python arguments `n` and `edges[k]`.
#[pyfunction]
fn check_graph(n: &Bound<'_, PyAny>, edges: &Bound<'_, PyAny>) -> PyResult<String> {
    guard("check_graph", || {
        let robots = graph_robots(n)?;
        let pairs = graph_edges(edges, robots)?;
        let g = fov_core::DiGraph::new(robots, &pairs).map_err(|e| {
            let field = if e.field == "robots" { "n" } else { &e.field };
            graph_err(format!(
                "{field}: expected {}, found {}",
                e.expected, e.found
            ))
        })?;
        let report = fov_sim::design::graph_report(&g).map_err(|e| {
            graph_err(format!(
                "edges: expected a graph whose Theorem 1 test fits in memory and time, found {} edges: {e}",
                g.edge_count()
            ))
        })?;
        Ok(report.to_string())
    })
}

fn f64_vec(name: &str, data: &[u8], len: usize) -> PyResult<Vec<f64>> {
    if len.checked_mul(8) != Some(data.len()) {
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

/// `x` as float64 values of shape (N, *tail), N >= 1 added in front of an array with one axis
/// too few: the values row by row and N. Errors name `name`: no text, no complex numbers (numpy
/// would drop their imaginary parts with only a warning), no NaN or infinity.
fn f64_array(name: &str, x: &Bound<'_, PyAny>, tail: &[usize]) -> PyResult<(Vec<f64>, usize)> {
    let py = x.py();
    let np = py.import("numpy")?;
    if x.is_none() || is_text(x) {
        return Err(err(format!(
            "{name}: expected an array of real numbers, found {}",
            repr(x)
        )));
    }
    let at_least = if tail.is_empty() {
        "atleast_1d"
    } else {
        "atleast_2d"
    };
    // Left as it is when numpy cannot read it, for the conversion below to refuse by name.
    let x = np
        .call_method1(at_least, (x,))
        .unwrap_or_else(|_| x.clone());
    let unreadable = |e: PyErr| {
        let why = e
            .value(py)
            .str()
            .map_or_else(|_| "?".to_string(), |s| s.to_string());
        err(format!(
            "{name}: expected an array of real numbers, found {} ({why})",
            args::type_name(&x)
        ))
    };
    let raw = np.call_method1("asarray", (&x,)).map_err(unreadable)?;
    if np.call_method1("iscomplexobj", (&raw,))?.is_truthy()? {
        return Err(err(format!(
            "{name}: expected real numbers, found a complex array"
        )));
    }
    let a = np
        .call_method1(
            "ascontiguousarray",
            (raw.call_method1("astype", ("<f8",)).map_err(unreadable)?,),
        )
        .map_err(unreadable)?;
    let shape: Vec<usize> = a.getattr("shape")?.extract()?;
    if shape.len() != 1 + tail.len() || shape[1..] != *tail {
        let want: String = tail.iter().map(|t| format!(", {t}")).collect();
        return Err(err(format!(
            "{name}: expected an array of shape (N{want}), found shape {}",
            repr(&a.getattr("shape")?)
        )));
    }
    if !np
        .call_method1("isfinite", (&a,))?
        .call_method0("all")?
        .is_truthy()?
    {
        return Err(err(format!(
            "{name}: expected finite values, found NaN or infinity"
        )));
    }
    let bytes: Vec<u8> = a.call_method0("tobytes")?.extract()?;
    let n = shape[0];
    let values = f64_vec(name, &bytes, n * tail.iter().product::<usize>())?;
    Ok((values, n))
}

/// Φ, Ψ and their derivatives for N configurations: `p_i` (N, 2), `theta_i` (N,), `p_j`
/// (N, 2), array-likes (one configuration may be given without its leading axis). Returns
/// name -> numpy array. Errors name the argument.
#[pyfunction]
#[pyo3(signature = (p_i, theta_i, p_j, range_m, half_aperture_deg, lookahead_m, sigma_sq_m2, matlab_far_side_half))]
fn potentials<'py>(
    py: Python<'py>,
    p_i: &Bound<'py, PyAny>,
    theta_i: &Bound<'py, PyAny>,
    p_j: &Bound<'py, PyAny>,
    range_m: &Bound<'py, PyAny>,
    half_aperture_deg: &Bound<'py, PyAny>,
    lookahead_m: &Bound<'py, PyAny>,
    sigma_sq_m2: &Bound<'py, PyAny>,
    matlab_far_side_half: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    guard("potentials", || {
        let (pi, n) = f64_array("p_i", p_i, &[2])?;
        let (th, n_theta) = f64_array("theta_i", theta_i, &[])?;
        let (pj, n_head) = f64_array("p_j", p_j, &[2])?;
        let range_m = arg::<Number>(range_m, "range_m")?.0;
        let half_aperture_deg = arg::<Number>(half_aperture_deg, "half_aperture_deg")?.0;
        let lookahead_m = arg::<Number>(lookahead_m, "lookahead_m")?.0;
        let sigma_sq_m2 = arg::<Number>(sigma_sq_m2, "sigma_sq_m2")?.0;
        let far_side_half = arg::<args::Flag>(matlab_far_side_half, "matlab_far_side_half")?.0;
        if n_theta != n || n_head != n {
            return Err(err(format!(
                "p_i, theta_i, p_j: expected the same N, found {n}, {n_theta}, {n_head}"
            )));
        }
        potentials_body(
            py,
            [&pi, &th, &pj],
            n,
            range_m,
            half_aperture_deg,
            lookahead_m,
            sigma_sq_m2,
            far_side_half,
        )
    })
}

fn potentials_body<'py>(
    py: Python<'py>,
    [pi, th, pj]: [&[f64]; 3],
    n: usize,
    range_m: f64,
    half_aperture_deg: f64,
    lookahead_m: f64,
    sigma_sq_m2: f64,
    matlab_far_side_half: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let two_n = n
        .checked_mul(2)
        .ok_or_else(|| err(format!("n: expected a number of configurations, found {n}")))?;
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
    debug_assert!(pi.len() == two_n && th.len() == n && pj.len() == two_n);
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
        d.set_item(name, PyArray1::from_vec(py, data).reshape(shape)?)?;
    }
    Ok(d)
}

/// H∞ observer gain design as JSON (the `fov design-observer --json` object). `a` holds one
/// number (A = a·I) or the four entries of A row by row; errors name `a`, `gamma` and `r`.
#[pyfunction]
fn design_observer(
    py: Python<'_>,
    a: &Bound<'_, PyAny>,
    gamma: &Bound<'_, PyAny>,
    r: &Bound<'_, PyAny>,
) -> PyResult<String> {
    guard("design_observer", || {
        let design_err = |e: String| error(Kind::Design, e);
        let a = observer_a(a)?;
        // A number of any value here: the range is checked below, as `fov design-observer` does.
        let number = |v: &Bound<'_, PyAny>, name: &str| {
            v.extract::<Number>()
                .map(|x| x.0)
                .map_err(|r| r.expecting("a finite number > 0").named(Kind::Design, name))
        };
        let (gamma, r) = (number(gamma, "gamma")?, number(r, "r")?);
        let a = match a.as_slice() {
            [x] if x.is_finite() => nalgebra::Matrix2::identity() * *x,
            [a11, a12, a21, a22] if a.iter().all(|x| x.is_finite()) => {
                nalgebra::Matrix2::new(*a11, *a12, *a21, *a22)
            }
            other => {
                return Err(design_err(format!(
                    "a: expected one finite number a (A = a·I) or a 2×2 array of finite \
                     numbers, found {other:?}"
                )));
            }
        };
        // The same checks and messages as `fov design-observer`, naming the arguments.
        if !(gamma.is_finite() && gamma > 0.0) {
            return Err(design_err(format!(
                "gamma: expected a finite number > 0, found {gamma}"
            )));
        }
        if !(r.is_finite() && r > 0.0) {
            return Err(design_err(format!(
                "r: expected a finite number > 0 (Lemma 1 needs R̄ ≻ 0), found {r}"
            )));
        }
        let d = py
            .detach(|| fov_core::hinf::design_observer(&a, gamma, r))
            .map_err(|e| design_err(e.message_with(|p| p.name().to_string())))?;
        serde_json::to_string(&fov_sim::design::DesignReport::from(&d)).map_err(err)
    })
}

/// `a` of [`design_observer`]: one number or a 2×2 array (row by row), not text, bools or
/// complex numbers (numpy would read `True` as 1 and drop imaginary parts with a warning).
fn observer_a(a: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let refused = || {
        error(
            Kind::Design,
            format!("a: expected a number or a 2×2 array, found {}", repr(a)),
        )
    };
    if is_text(a) || args::is_bool(a) {
        return Err(refused());
    }
    let np = a.py().import("numpy")?;
    let raw = np.call_method1("asarray", (a,)).map_err(|_| refused())?;
    let kind: String = raw.getattr("dtype")?.getattr("kind")?.extract()?;
    if kind == "c" || kind == "b" {
        return Err(refused());
    }
    let arr = raw
        .call_method1("astype", ("float64",))
        .map_err(|_| refused())?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    if !(shape.is_empty() || shape == [2, 2]) {
        return Err(error(
            Kind::Design,
            format!(
                "a: expected a number or a 2×2 array, found shape {}",
                repr(&arr.getattr("shape")?)
            ),
        ));
    }
    arr.call_method0("ravel")?.call_method0("tolist")?.extract()
}

/// Most worker threads `campaign` and `advance_batch` accept (more only costs stacks, and a
/// huge number never finishes starting).
pub const MAX_CAMPAIGN_THREADS: u64 = 1024;

/// A number of worker threads, 1 ..= [`MAX_CAMPAIGN_THREADS`].
pub type Threads = Int<1, MAX_CAMPAIGN_THREADS>;
/// A number of runs per grid cell.
type Runs = Int<1, { u64::MAX }>;
/// A campaign seed (the spec names its own narrower range).
type Seed = Int<0, { u64::MAX }>;

/// A campaign error, with the CLI flag it names (`--seed: ...`) turned into the Python argument
/// (`seed: ...`).
fn campaign_err(e: impl std::fmt::Display) -> PyErr {
    let text = e.to_string();
    if let Some(rest) = text.strip_prefix("--")
        && let Some((flag, message)) = rest.split_once(':')
        && !flag.is_empty()
        && flag.chars().all(|c| c.is_ascii_lowercase() || c == '-')
    {
        return err(format!("{}:{message}", flag.replace('-', "_")));
    }
    err(text)
}

fn campaign_spec(
    text: &str,
    origin: &str,
    base_dir: &str,
    runs: Option<u64>,
    seed: Option<u64>,
) -> PyResult<fov_sim::campaign::CampaignSpec> {
    use fov_sim::campaign::{CampaignOptions, CampaignSpec};
    let spec = CampaignSpec::from_toml_str(text, origin, std::path::Path::new(base_dir))
        .map_err(campaign_err)?;
    spec.resolved(&CampaignOptions {
        runs,
        seed,
        ..CampaignOptions::default()
    })
    .map_err(campaign_err)
}

/// Column name -> numpy array of the runs.csv table.
type Columns<'py> = Bound<'py, PyDict>;

fn campaign_output<'py>(
    py: Python<'py>,
    result: &fov_sim::campaign::CampaignResult,
) -> PyResult<(String, Columns<'py>, String)> {
    use fov_sim::campaign::Column;
    let d = PyDict::new(py);
    let np = py.import("numpy")?;
    for (name, col) in result.columns() {
        match col {
            Column::F64(v) => d.set_item(name, PyArray1::from_vec(py, v))?,
            Column::U64(v) => d.set_item(name, PyArray1::from_vec(py, v))?,
            Column::Bool(v) => d.set_item(name, PyArray1::from_vec(py, v))?,
            Column::Str(v) => {
                let kw = PyDict::new(py);
                kw.set_item("dtype", "object")?;
                d.set_item(name, np.getattr("array")?.call((v,), Some(&kw))?)?
            }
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
    runs: Option<&Bound<'py, PyAny>>,
    threads: Option<&Bound<'py, PyAny>>,
    seed: Option<&Bound<'py, PyAny>>,
    shard: Option<(u64, u64)>,
) -> PyResult<(String, Columns<'py>, String)> {
    guard("campaign", || {
        use fov_sim::campaign::{CampaignOptions, run_campaign};
        let runs = optional::<Runs>(runs, "runs")?.map(|r| r.0);
        let threads = optional::<Threads>(threads, "threads")?
            .map(|t| usize::try_from(t.0).unwrap_or(usize::MAX));
        let seed = optional::<Seed>(seed, "seed")?.map(|s| s.0);
        if let Some((i, n)) = shard
            && (n == 0 || i >= n)
        {
            return Err(err(format!(
                "shard: expected (i, n) with 0 <= i < n, found ({i}, {n})"
            )));
        }
        let spec = campaign_spec(text, origin, base_dir, runs, seed)?;
        let result = interruptible::run_interruptible(py, "campaign", |interrupt| {
            let opts = CampaignOptions {
                threads,
                shard,
                interrupt: Some(interrupt),
                ..CampaignOptions::default()
            };
            run_campaign(&spec, &opts)
        })?
        .map_err(campaign_err)?;
        campaign_output(py, &result)
    })
}

/// Validates a campaign spec (with overrides); returns the number of runs.
#[pyfunction]
#[pyo3(signature = (text, origin, base_dir, runs = None, seed = None))]
fn campaign_check(
    text: &str,
    origin: &str,
    base_dir: &str,
    runs: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
) -> PyResult<u64> {
    guard("campaign_check", || {
        let runs = optional::<Runs>(runs, "runs")?.map(|r| r.0);
        let seed = optional::<Seed>(seed, "seed")?.map(|s| s.0);
        Ok(campaign_spec(text, origin, base_dir, runs, seed)?.total_runs())
    })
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
    runs: Option<&Bound<'py, PyAny>>,
    seed: Option<&Bound<'py, PyAny>>,
) -> PyResult<(String, Columns<'py>, String)> {
    guard("campaign_merge", || {
        let runs = optional::<Runs>(runs, "runs")?.map(|r| r.0);
        let seed = optional::<Seed>(seed, "seed")?.map(|s| s.0);
        let spec = campaign_spec(text, origin, base_dir, runs, seed)?;
        let result = fov_sim::campaign::merge_csv(&spec, &parts, wall_s).map_err(campaign_err)?;
        campaign_output(py, &result)
    })
}

/// The native module.
#[pymodule]
fn _fov(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add("MAX_GRAPH_ROBOTS", MAX_GRAPH_ROBOTS)?;
    m.add("MAX_GRAPH_EDGES", MAX_GRAPH_EDGES)?;
    m.add("MAX_THREADS", MAX_CAMPAIGN_THREADS)?;
    args::register(m)?;
    m.add_function(wrap_pyfunction!(source::read_source, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_toml, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_to_dict, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_from_dict, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(check_graph, m)?)?;
    m.add_function(wrap_pyfunction!(design_observer, m)?)?;
    m.add_function(wrap_pyfunction!(potentials, m)?)?;
    m.add_function(wrap_pyfunction!(campaign, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_merge, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_check, m)?)?;
    m.add_class::<sim::Runner>()?;
    m.add_function(wrap_pyfunction!(batch::advance_batch, m)?)?;
    m.add_class::<gym::LeaderTask>()?;
    m.add_class::<gym::LeaderBatch>()?;
    m.add_class::<gym::AttackTask>()?;
    m.add_class::<gym::AttackBatch>()?;
    m.add_class::<agents::FormationTask>()?;
    m.add_class::<agents::FormationBatch>()?;
    m.add_function(wrap_pyfunction!(cli::cli_main, m)?)?;
    m.add_function(wrap_pyfunction!(cli::builtin_campaigns, m)?)?;
    m.add_function(wrap_pyfunction!(cli::builtin_campaign_toml, m)?)?;
    Ok(())
}
