//! `fov check-graph`: the graph of a scenario (built-in or file, `[formation]` included), or
//! one given by `--robots` and `--edges`.

use super::Status;
use crate::Scenario;
use crate::design::{GraphReport, dense_report};
use anyhow::Result;
use fov_core::DiGraph;

/// The largest `--robots`.
pub const MAX_ROBOTS: usize = 10_000_000;

/// The graph to report: from a scenario, or from the flags.
pub fn command(
    scenario: Option<&str>,
    robots: Option<usize>,
    edges: Option<&str>,
    json: bool,
) -> Result<Status> {
    let what = match scenario {
        Some(s) => format!("{s}: edges"),
        None => "--edges".to_string(),
    };
    let g = match (scenario, robots, edges) {
        (Some(s), None, None) => Scenario::load(s)?.build()?.graph,
        (Some(_), _, _) => {
            anyhow::bail!("check-graph: expected a SCENARIO or --robots with --edges, found both")
        }
        (None, Some(n), e) => from_flags(n, e.unwrap_or(""))?,
        (None, None, Some(_)) => anyhow::bail!(
            "--edges: expected --robots N beside it (the number of robots), found --edges alone"
        ),
        (None, None, None) => anyhow::bail!(
            "check-graph: expected a SCENARIO (built-in name or .toml file) or --robots N --edges 1-2,..., found neither"
        ),
    };
    report(&g, &what, json)
}

fn from_flags(robots: usize, edges: &str) -> Result<DiGraph> {
    if robots == 0 || robots > MAX_ROBOTS {
        anyhow::bail!(
            "--robots: expected a number of robots between 1 and {MAX_ROBOTS}, found {robots}"
        );
    }
    crate::scenario::check_memory("--robots", robots)
        .map_err(|e| anyhow::anyhow!("--robots: expected {}, found {}", e.expected, e.found))?;
    DiGraph::parse(robots, edges).map_err(|e| {
        let flag = if e.field == "robots" {
            "--robots".to_string()
        } else {
            format!("--edges ({})", e.field)
        };
        anyhow::anyhow!("{flag}: expected {}, found {}", e.expected, e.found)
    })
}

fn report(g: &DiGraph, what: &str, json: bool) -> Result<Status> {
    let r = GraphReport::new(g).map_err(|e| {
        anyhow::anyhow!(
            "{what}: expected a graph whose Theorem 1 test fits in memory and time, found {} edges: {e}",
            g.edge_count()
        )
    })?;
    if json {
        println!("{}", serde_json::to_string(&r)?);
        return Ok(0);
    }
    println!("robots: {}", r.robots);
    let shown = 50;
    let edges: Vec<String> = r
        .edges
        .iter()
        .take(shown)
        .map(|[a, b]| format!("{a}-{b}"))
        .collect();
    let more = r.edges.len().saturating_sub(shown);
    println!(
        "edges (sorted by tail, head): {}{}",
        edges.join(", "),
        if more > 0 {
            format!(", ... ({more} more)")
        } else {
            String::new()
        }
    );
    if dense_report(g) {
        println!("incidence B:{}", g.incidence());
        println!("B+:{}", g.incidence_plus());
        println!("directed edge Laplacian B^T B+:{}", g.edge_laplacian());
    }
    println!(
        "lambda_min(sym L̄) = {:.6e}: Theorem 1 {}",
        r.lambda_min,
        if r.theorem1 { "holds" } else { "does NOT hold" }
    );
    match r.root {
        Some(root) => println!("spanning tree: yes, root robot {root} (Assumption 1 holds)"),
        None => println!("spanning tree: no (Assumption 1 fails)"),
    }
    Ok(0)
}
