//! The reports of `fov design-observer` and `fov check-graph` (also returned by the Python
//! layer): serialisable views of [`fov_core::hinf::ObserverDesign`] and [`fov_core::DiGraph`].
//! The design itself, (A, γ, r) → (F1, F2, certificate), is
//! [`fov_core::hinf::design_observer`].

use fov_core::graph::WORK_MAX;
use fov_core::hinf::{self, DesignError, ObserverDesign};
use fov_core::{DiGraph, GraphTooLarge};
use nalgebra::{DMatrix, Matrix2};
use serde::Serialize;

/// Parses `--a`: one number a (A = a·I) or four numbers "a11,a12,a21,a22". `name` is how the
/// caller names the argument in errors (`--a`, `a`).
pub fn parse_a(text: &str, name: &str) -> Result<Matrix2<f64>, String> {
    let parts: Result<Vec<f64>, _> = text.split(',').map(|p| p.trim().parse::<f64>()).collect();
    match parts {
        Ok(v) if v.iter().all(|x| x.is_finite()) && v.len() == 1 => Ok(Matrix2::identity() * v[0]),
        Ok(v) if v.iter().all(|x| x.is_finite()) && v.len() == 4 => {
            Ok(Matrix2::new(v[0], v[1], v[2], v[3]))
        }
        _ => Err(format!(
            "{name}: expected one finite number a (A = a·I) or four \"a11,a12,a21,a22\", found `{text}`"
        )),
    }
}

fn rows2(m: &Matrix2<f64>) -> [[f64; 2]; 2] {
    [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]]
}

/// The `fov design-observer --json` object.
#[derive(Debug, Clone, Serialize)]
pub struct DesignReport {
    /// F1, rows.
    pub f1: [[f64; 2]; 2],
    /// F2, rows.
    pub f2: [[f64; 2]; 2],
    /// The certified L2 gain (exact H∞ norm of the closed loop, R̄ term included).
    pub gamma: f64,
    /// The requested γ.
    pub gamma_target: f64,
    /// The H∞ norm without the R̄ term.
    pub gamma_without_r: f64,
    /// The γ of the LMI solve that produced the gains.
    pub gamma_lmi: Option<f64>,
    /// The infimum no gains can beat.
    pub gamma_lower_bound: f64,
    /// `[re, im]` of the eigenvalues of [A − F2, −A; F1, 0].
    pub closed_loop_eigs: Vec<[f64; 2]>,
    /// Lemma 1 gain-equation residual.
    pub residual_gain_eq: f64,
    /// Lemma 1 Riccati residual.
    pub residual_riccati: f64,
    /// λmin(P) of the certificate.
    pub p_min_eig: f64,
    /// The SDP solver's status.
    pub solver_status: Option<String>,
    /// Outer iterations on γ₀.
    pub outer_iterations: usize,
}

impl From<&ObserverDesign> for DesignReport {
    fn from(d: &ObserverDesign) -> Self {
        let c = &d.certificate;
        Self {
            f1: rows2(&d.f1),
            f2: rows2(&d.f2),
            gamma: c.gamma_full,
            gamma_target: c.gamma_target,
            gamma_without_r: c.gamma_no_r,
            gamma_lmi: c.gamma_lmi,
            gamma_lower_bound: d.gamma_lower_bound,
            closed_loop_eigs: c.closed_loop_eigs.iter().map(|z| [z.re, z.im]).collect(),
            residual_gain_eq: c.residual_gain_eq,
            residual_riccati: c.residual_riccati,
            p_min_eig: c.p_min_eig,
            solver_status: c.solver_status.clone(),
            outer_iterations: c.outer_iterations,
        }
    }
}

/// The design error with its parameter named as a command-line flag.
pub fn flag_message(e: &DesignError) -> String {
    e.message_with(|p| format!("--{}", p.name()))
}

/// `fov design-observer`.
pub fn command(a: &str, gamma: f64, r: f64, json: bool) -> anyhow::Result<()> {
    let a = parse_a(a, "--a").map_err(anyhow::Error::msg)?;
    let d = hinf::design_observer(&a, gamma, r).map_err(|e| anyhow::anyhow!(flag_message(&e)))?;
    if json {
        println!("{}", serde_json::to_string(&DesignReport::from(&d))?);
        return Ok(());
    }
    let c = &d.certificate;
    let fmt = |m: &Matrix2<f64>| {
        format!(
            "[[{:.6}, {:.6}], [{:.6}, {:.6}]]",
            m[(0, 0)],
            m[(0, 1)],
            m[(1, 0)],
            m[(1, 1)]
        )
    };
    println!(
        "H∞ observer gains for A = {} (target γ = {gamma}, R̄ = {r}·I)",
        fmt(&a)
    );
    println!("F1 = {}", fmt(&d.f1));
    println!("F2 = {}", fmt(&d.f2));
    println!(
        "certified γ = {:.7} (without the R̄ term {:.7}); lower bound {:.7}",
        c.gamma_full, c.gamma_no_r, d.gamma_lower_bound
    );
    let eigs: Vec<String> = c
        .closed_loop_eigs
        .iter()
        .map(|z| format!("{:.4}{:+.4}i", z.re, z.im))
        .collect();
    println!("closed-loop eigenvalues: {}", eigs.join(", "));
    println!(
        "Lemma 1 residuals: gain equation {:.1e}, Riccati {:.1e}; λmin(P) = {:.4}",
        c.residual_gain_eq, c.residual_riccati, c.p_min_eig
    );
    Ok(())
}

fn matrix_rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect())
        .collect()
}

/// The `fov check-graph --json` object.
#[derive(Debug, Clone, Serialize)]
pub struct GraphReport {
    /// n.
    pub robots: usize,
    /// Sorted edges `[i, j]`, robot numbers.
    pub edges: Vec<[usize; 2]>,
    /// Smallest eigenvalue of sym(L̄).
    pub lambda_min: f64,
    /// Theorem 1: λ_min ≥ −1e-9.
    pub theorem1: bool,
    /// Assumption 1: one robot reached from every other.
    pub spanning_tree: bool,
    /// That robot's number.
    pub root: Option<usize>,
    /// B (n × E); only for graphs of at most [`DENSE_REPORT_EDGES`] edges and
    /// [`DENSE_REPORT_ROBOTS`] robots.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub incidence: Option<Vec<Vec<f64>>>,
    /// B₊ (n × E); as `incidence`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub incidence_plus: Option<Vec<Vec<f64>>>,
    /// BᵀB₊ (E × E); as `incidence`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub edge_laplacian: Option<Vec<Vec<f64>>>,
}

/// Graphs of at most this many edges get their dense matrices in the report.
pub const DENSE_REPORT_EDGES: usize = 1_000;
/// ... and at most this many robots (B has a row per robot: a graph of 10^7 robots and one edge
/// printed 250 MB of it).
pub const DENSE_REPORT_ROBOTS: usize = 1_000;

/// Whether the report of `g` includes its dense matrices.
pub fn dense_report(g: &DiGraph) -> bool {
    g.edge_count() <= DENSE_REPORT_EDGES && g.robots() <= DENSE_REPORT_ROBOTS
}

impl GraphReport {
    /// The report of `g`, its Theorem 1 test within `budget_bytes` of memory and
    /// `budget_operations` of work (refused with the estimate before an allocation or the
    /// work would pass them: a dense graph's factor fills in).
    pub fn within(
        g: &DiGraph,
        budget_bytes: u64,
        budget_operations: u64,
    ) -> Result<Self, GraphTooLarge> {
        let (lambda_min, theorem1) =
            g.lambda_min_and_theorem1_within(budget_bytes, budget_operations)?;
        let root = g.spanning_tree_root().map(|r| r + 1);
        let dense = dense_report(g);
        Ok(Self {
            robots: g.robots(),
            edges: g.edges().iter().map(|e| [e.tail + 1, e.head + 1]).collect(),
            lambda_min,
            theorem1,
            spanning_tree: root.is_some(),
            root,
            incidence: dense.then(|| matrix_rows(&g.incidence())),
            incidence_plus: dense.then(|| matrix_rows(&g.incidence_plus())),
            edge_laplacian: dense.then(|| matrix_rows(&g.edge_laplacian())),
        })
    }

    /// The report of `g` within the memory this process may still take
    /// ([`crate::memory::usable_bytes`]) and [`WORK_MAX`] operations.
    pub fn new(g: &DiGraph) -> Result<Self, GraphTooLarge> {
        Self::within(g, crate::memory::usable_bytes(), WORK_MAX)
    }
}

/// The `fov check-graph --json` object as JSON, as [`GraphReport::new`].
pub fn graph_report(g: &DiGraph) -> Result<serde_json::Value, GraphTooLarge> {
    Ok(serde_json::to_value(GraphReport::new(g)?).expect("a graph report serialises"))
}
