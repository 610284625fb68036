//! Observer gain design (paper §V, Lemma 1) for scenarios, the `fov design-observer` command and
//! the Python layer, plus the graph report shared by the command and Python.

use fov_core::hinf::{self, Certificate, HinfSpec, SdpOptions};
use nalgebra::{DMatrix, Matrix2};

/// A design request: A (2×2), target γ and the input penalty R̄ = r·I.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignRequest {
    /// The observer model A.
    pub a: Matrix2<f64>,
    /// Target L2 gain.
    pub gamma: f64,
    /// R̄ = r·I (4×4).
    pub r: f64,
}

/// A certified design.
#[derive(Debug, Clone)]
pub struct Design {
    /// F1.
    pub f1: Matrix2<f64>,
    /// F2.
    pub f2: Matrix2<f64>,
    /// The certificate (the only judge of success).
    pub certificate: Certificate,
    /// σmax(Q̄₂₂^{1/2}A⁻¹).
    pub gamma_lower_bound: f64,
}

/// Parses `--a`: one number a (A = a·I) or four numbers "a11,a12,a21,a22".
pub fn parse_a(text: &str) -> Result<Matrix2<f64>, String> {
    let parts: Result<Vec<f64>, _> = text.split(',').map(|p| p.trim().parse::<f64>()).collect();
    match parts {
        Ok(v) if v.iter().all(|x| x.is_finite()) && v.len() == 1 => Ok(Matrix2::identity() * v[0]),
        Ok(v) if v.iter().all(|x| x.is_finite()) && v.len() == 4 => {
            Ok(Matrix2::new(v[0], v[1], v[2], v[3]))
        }
        _ => Err(format!(
            "--a: expected one finite number a (A = a·I) or four \"a11,a12,a21,a22\", found `{text}`"
        )),
    }
}

/// Runs the synthesis and the certificate.
pub fn design(req: &DesignRequest) -> Result<Design, String> {
    if !(req.gamma.is_finite() && req.gamma > 0.0) {
        return Err(format!(
            "--gamma: expected a finite number > 0, found {}",
            req.gamma
        ));
    }
    if !(req.r.is_finite() && req.r > 0.0) {
        return Err(format!(
            "--r: expected a finite number > 0 (Lemma 1 needs R̄ ≻ 0), found {}",
            req.r
        ));
    }
    let spec = HinfSpec::planar(req.a, req.gamma)
        .with_weights(DMatrix::identity(4, 4), DMatrix::identity(4, 4) * req.r);
    let bound = hinf::gamma_lower_bound(&spec).map_err(|e| e.to_string())?;
    let (gains, certificate) =
        hinf::synthesize(&spec, &SdpOptions::default()).map_err(|e| e.to_string())?;
    let (f1, f2) = gains
        .to_matrix2()
        .ok_or_else(|| "internal: the design did not return 2×2 gains".to_string())?;
    Ok(Design {
        f1,
        f2,
        certificate,
        gamma_lower_bound: bound,
    })
}

fn rows2(m: &Matrix2<f64>) -> [[f64; 2]; 2] {
    [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]]
}

/// The `fov design-observer --json` object.
pub fn design_report(d: &Design) -> serde_json::Value {
    let c = &d.certificate;
    let eigs: Vec<[f64; 2]> = c.closed_loop_eigs.iter().map(|z| [z.re, z.im]).collect();
    serde_json::json!({
        "f1": rows2(&d.f1),
        "f2": rows2(&d.f2),
        "gamma": c.gamma_full,
        "gamma_target": c.gamma_target,
        "gamma_without_r": c.gamma_no_r,
        "gamma_lmi": c.gamma_lmi,
        "gamma_lower_bound": d.gamma_lower_bound,
        "closed_loop_eigs": eigs,
        "residual_gain_eq": c.residual_gain_eq,
        "residual_riccati": c.residual_riccati,
        "p_min_eig": c.p_min_eig,
        "solver_status": c.solver_status,
        "outer_iterations": c.outer_iterations,
    })
}

/// `fov design-observer`.
pub fn command(a: &str, gamma: f64, r: f64, json: bool) -> anyhow::Result<()> {
    let a = parse_a(a).map_err(anyhow::Error::msg)?;
    let d = design(&DesignRequest { a, gamma, r }).map_err(anyhow::Error::msg)?;
    if json {
        println!("{}", design_report(&d));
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
