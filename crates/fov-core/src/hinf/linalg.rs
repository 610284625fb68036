//! svec / smat (Clarabel's PSD-triangle convention) and the small linear-algebra helpers
//! (pure nalgebra) of the H∞ design.

use super::*;

/// Index of entry (i, j), i ≤ j, of the upper triangle in column-major order: j(j+1)/2 + i.
pub(super) fn triangle_index(i: usize, j: usize) -> usize {
    j * (j + 1) / 2 + i
}

/// svec of a symmetric d×d matrix in Clarabel's `PSDTriangleConeT(d)` order: the upper triangle column by
/// column, (0,0), (0,1), (1,1), (0,2), …, entry (i ≤ j) at j(j+1)/2 + i, off-diagonals scaled by √2, so that
/// ⟨svec X, svec Y⟩ = tr(XY). The matrix is symmetrised first: svec(X) := svec((X + Xᵀ)/2).
pub fn svec(x: &DMatrix<f64>) -> Result<DVector<f64>, HinfError> {
    let d = x.nrows();
    if x.ncols() != d {
        return Err(HinfError::Dimension(format!(
            "svec needs a square matrix, got {:?}",
            x.shape()
        )));
    }
    let mut v = DVector::zeros(d * (d + 1) / 2);
    for j in 0..d {
        for i in 0..=j {
            v[triangle_index(i, j)] = if i == j {
                x[(i, i)]
            } else {
                std::f64::consts::SQRT_2 * 0.5 * (x[(i, j)] + x[(j, i)])
            };
        }
    }
    Ok(v)
}

/// Inverse of [`svec`]: the symmetric d×d matrix with d(d+1)/2 = `v.len()`.
pub fn smat(v: &[f64]) -> Result<DMatrix<f64>, HinfError> {
    let mut d = 0usize;
    while d * (d + 1) / 2 < v.len() {
        d += 1;
    }
    if d * (d + 1) / 2 != v.len() {
        return Err(HinfError::Dimension(format!(
            "smat needs a triangular number of entries, got {}",
            v.len()
        )));
    }
    let mut x = DMatrix::zeros(d, d);
    for j in 0..d {
        for i in 0..=j {
            let value = v[triangle_index(i, j)];
            if i == j {
                x[(i, i)] = value;
            } else {
                x[(i, j)] = value * std::f64::consts::FRAC_1_SQRT_2;
                x[(j, i)] = x[(i, j)];
            }
        }
    }
    Ok(x)
}

// ---------------------------------------------------------------------------------------------------------
// Small linear-algebra helpers (pure nalgebra)
// ---------------------------------------------------------------------------------------------------------

pub(super) fn all_finite(m: &DMatrix<f64>) -> bool {
    m.iter().all(|x| x.is_finite())
}

/// Block matrix [a11, a12; a21, a22]; callers guarantee consistent sizes.
pub(super) fn block2(
    a11: &DMatrix<f64>,
    a12: &DMatrix<f64>,
    a21: &DMatrix<f64>,
    a22: &DMatrix<f64>,
) -> DMatrix<f64> {
    let (r1, c1) = a11.shape();
    let (r2, c2) = a22.shape();
    let mut m = DMatrix::zeros(r1 + r2, c1 + c2);
    m.view_mut((0, 0), (r1, c1)).copy_from(a11);
    m.view_mut((0, c1), (r1, c2)).copy_from(a12);
    m.view_mut((r1, 0), (r2, c1)).copy_from(a21);
    m.view_mut((r1, c1), (r2, c2)).copy_from(a22);
    m
}

pub(super) fn symmetric_eigen(
    m: &DMatrix<f64>,
    what: &str,
) -> Result<SymmetricEigen<f64, nalgebra::Dyn>, HinfError> {
    SymmetricEigen::try_new(m.clone(), f64::EPSILON, MAX_DECOMP_ITERS).ok_or_else(|| {
        HinfError::Numerical(format!(
            "symmetric eigendecomposition of {what} did not converge"
        ))
    })
}

pub(super) fn min_eigenvalue_sym(m: &DMatrix<f64>, what: &str) -> Result<f64, HinfError> {
    Ok(symmetric_eigen(m, what)?.eigenvalues.min())
}

/// Symmetric PSD square root X^{1/2} = V·diag(√max(λ, 0))·Vᵀ.
pub(super) fn sqrt_psd(m: &DMatrix<f64>, what: &str) -> Result<DMatrix<f64>, HinfError> {
    let eig = symmetric_eigen(m, what)?;
    let roots = eig.eigenvalues.map(|l| l.max(0.0).sqrt());
    let v = &eig.eigenvectors;
    Ok(v * DMatrix::from_diagonal(&roots) * v.transpose())
}

pub(super) fn singular_values(m: &DMatrix<f64>, what: &str) -> Result<DVector<f64>, HinfError> {
    SVD::try_new(m.clone(), false, false, f64::EPSILON, MAX_DECOMP_ITERS)
        .map(|svd| svd.singular_values)
        .ok_or_else(|| HinfError::Numerical(format!("SVD of {what} did not converge")))
}

/// Eigenvalues of a real square matrix through nalgebra's real Schur form.
///
/// nalgebra's deflation test with eps = f64::EPSILON occasionally stalls (seen on a 12×12 Hamiltonian), so
/// a failed attempt is retried on the transpose (same eigenvalues) and with slightly looser deflation
/// tolerances before giving up.
pub(super) fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, HinfError> {
    if !all_finite(m) {
        return Err(HinfError::InvalidInput(
            "matrix has non-finite entries".into(),
        ));
    }
    let iters = 100usize.saturating_mul(m.nrows().max(1));
    let attempts = [
        (false, f64::EPSILON),
        (true, f64::EPSILON),
        (false, 1e-14),
        (true, 1e-14),
        (false, 1e-13),
        (true, 1e-13),
    ];
    for (transpose, eps) in attempts {
        let input = if transpose { m.transpose() } else { m.clone() };
        if let Some(schur) = Schur::try_new(input, eps, iters) {
            return Ok(schur.complex_eigenvalues().iter().copied().collect());
        }
    }
    Err(HinfError::Numerical(
        "Schur decomposition did not converge".into(),
    ))
}

pub(super) fn max_real_part(eigs: &[Complex<f64>]) -> f64 {
    eigs.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
}

/// Hurwitz test with a rounding margin: max Re λ(M) < −HURWITZ_RTOL·‖M‖_F, so an eigenvalue that is 0 in
/// exact arithmetic (e.g. A = 0) is never accepted because rounding made it −1e-17.
pub(super) fn is_hurwitz_eigs(eigs: &[Complex<f64>], m: &DMatrix<f64>) -> bool {
    max_real_part(eigs) < -HURWITZ_RTOL * m.norm()
}

pub(super) fn is_hurwitz(m: &DMatrix<f64>) -> Result<bool, HinfError> {
    Ok(is_hurwitz_eigs(&eigenvalues(m)?, m))
}

pub(super) fn check_symmetric(m: &DMatrix<f64>, what: &'static str) -> Result<(), HinfError> {
    let scale = 1.0 + m.amax();
    if (m - m.transpose()).amax() > MATRIX_RTOL * scale {
        return Err(HinfError::NotSymmetric(what));
    }
    Ok(())
}

/// Validates the specification and returns n. Checks sizes, finiteness, symmetry, Q̄ ⪰ 0, R̄ ≻ 0 and
/// γ > 0; it does not check detectability or the γ bound.
pub(super) fn validate_spec(spec: &HinfSpec) -> Result<usize, HinfError> {
    let n = spec.a.nrows();
    if n == 0 || spec.a.ncols() != n {
        return Err(HinfError::Dimension(format!(
            "A must be n×n with n ≥ 1, got {:?}",
            spec.a.shape()
        )));
    }
    let big_n = 2 * n;
    for (m, name) in [(&spec.q, "Q̄"), (&spec.r, "R̄")] {
        if m.shape() != (big_n, big_n) {
            return Err(HinfError::Dimension(format!(
                "{name} must be {big_n}×{big_n} (2n×2n), got {:?}",
                m.shape()
            )));
        }
    }
    for (m, name) in [(&spec.a, "A"), (&spec.q, "Q̄"), (&spec.r, "R̄")] {
        if !all_finite(m) {
            return Err(HinfError::InvalidInput(format!(
                "{name} has non-finite entries"
            )));
        }
    }
    if !(spec.gamma.is_finite() && spec.gamma > 0.0) {
        return Err(HinfError::InvalidInput(format!(
            "γ must be finite and positive, got {}",
            spec.gamma
        )));
    }
    check_symmetric(&spec.q, "Q̄")?;
    check_symmetric(&spec.r, "R̄")?;
    if min_eigenvalue_sym(&spec.q, "Q̄")? < -MATRIX_RTOL * (1.0 + spec.q.amax()) {
        return Err(HinfError::QNotPsd);
    }
    if min_eigenvalue_sym(&spec.r, "R̄")? <= MATRIX_RTOL * spec.r.amax()
        || spec.r.clone().cholesky().is_none()
    {
        return Err(HinfError::RNotPd);
    }
    Ok(n)
}

/// Returns `Undetectable` when σmin(A) ≤ 1e-9·σmax(A) (this includes A = 0).
pub(super) fn check_detectable(a: &DMatrix<f64>) -> Result<(), HinfError> {
    let sv = singular_values(a, "A")?;
    let (smin, smax) = (sv.min(), sv.max());
    if smin <= SINGULAR_RTOL * smax {
        return Err(HinfError::Undetectable { sigma_min_a: smin });
    }
    Ok(())
}
