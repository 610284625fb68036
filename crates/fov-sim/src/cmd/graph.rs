//! `fov check-graph`.

use anyhow::Result;
use fov_core::DiGraph;
use std::process::ExitCode;

/// The largest `--robots` the report accepts.
pub const MAX_ROBOTS: usize = 1_000_000;
/// The largest number of edges of the dense report (its matrices are (3E)×(3E)).
pub const MAX_DENSE_EDGES: usize = 1_000;
/// The largest n·E of the dense report (the incidence matrices are n×E).
pub const MAX_DENSE_ENTRIES: usize = 20_000_000;

/// Parses the graph, refusing sizes the dense report cannot hold, and prints the report.
pub fn command(robots: usize, edges: &str, json: bool) -> Result<ExitCode> {
    if robots == 0 || robots > MAX_ROBOTS {
        anyhow::bail!(
            "--robots: expected a number of robots between 1 and {MAX_ROBOTS}, found {robots}"
        );
    }
    let g = DiGraph::parse(robots, edges).map_err(|e| {
        let flag = if e.field == "robots" {
            "--robots".to_string()
        } else {
            format!("--edges ({})", e.field)
        };
        anyhow::anyhow!("{flag}: expected {}, found {}", e.expected, e.found)
    })?;
    if g.edge_count() > MAX_DENSE_EDGES {
        anyhow::bail!(
            "--edges: expected at most {MAX_DENSE_EDGES} edges (the report builds dense (3E)×(3E) matrices), found {}",
            g.edge_count()
        );
    }
    if g.robots() * g.edge_count() > MAX_DENSE_ENTRIES {
        anyhow::bail!(
            "--robots: expected robots × edges of at most {MAX_DENSE_ENTRIES} (the report builds dense n×E incidence matrices), found {} × {}",
            g.robots(),
            g.edge_count()
        );
    }
    if json {
        println!("{}", fov_sim::design::graph_report(&g));
        return Ok(ExitCode::SUCCESS);
    }
    let edges: Vec<String> = g
        .edges()
        .iter()
        .map(|e| format!("{}-{}", e.tail + 1, e.head + 1))
        .collect();
    println!("robots: {}", g.robots());
    println!("edges (sorted by tail, head): {}", edges.join(", "));
    println!("incidence B:{}", g.incidence());
    println!("B+:{}", g.incidence_plus());
    println!("directed edge Laplacian B^T B+:{}", g.edge_laplacian());
    println!(
        "lambda_min(sym L̄) = {:.6e}: Theorem 1 {}",
        g.lambda_min(),
        if g.theorem1() {
            "holds"
        } else {
            "does NOT hold"
        }
    );
    match g.spanning_tree_root() {
        Some(r) => println!(
            "spanning tree: yes, root robot {} (Assumption 1 holds)",
            r + 1
        ),
        None => println!("spanning tree: no (Assumption 1 fails)"),
    }
    Ok(ExitCode::SUCCESS)
}
