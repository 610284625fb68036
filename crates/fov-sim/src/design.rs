//! Observer gain design for scenarios and the `fov design-observer` command.

use crate::scenario::ObserverSection;
use fov_core::ConfigError;
use nalgebra::Matrix2;

/// Gains (F1, F2) of an `[observer]` section with `gains = "hinf"`.
pub fn scenario_gains(_o: &ObserverSection) -> Result<(Matrix2<f64>, Matrix2<f64>), ConfigError> {
    Err(ConfigError::new(
        "gains",
        "`fixed` (H-infinity design not built yet)",
        "`hinf`",
    ))
}

/// `fov design-observer`.
pub fn command(_a: &str, _gamma: f64, _r: f64, _json: bool) -> anyhow::Result<()> {
    anyhow::bail!("design-observer: not built yet")
}

fn matrix_rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect())
        .collect()
}

/// The `fov check-graph --json` object.
pub fn graph_report(g: &fov_core::DiGraph) -> serde_json::Value {
    let edges: Vec<[usize; 2]> = g.edges().iter().map(|e| [e.tail + 1, e.head + 1]).collect();
    let root = g.spanning_tree_root().map(|r| r + 1);
    serde_json::json!({
        "robots": g.robots(),
        "edges": edges,
        "lambda_min": g.lambda_min(),
        "theorem1": g.theorem1(),
        "spanning_tree": root.is_some(),
        "root": root,
        "incidence": matrix_rows(&g.incidence()),
        "incidence_plus": matrix_rows(&g.incidence_plus()),
        "edge_laplacian": matrix_rows(&g.edge_laplacian()),
    })
}
