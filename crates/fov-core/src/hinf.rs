//! H∞ design and certification of the resilient-observer gains F1, F2 (paper §V, Lemma 1;
//! docs/model.md §7).
//!
//! # Problem
//!
//! Per agent, with observer model matrix A (n×n, n = 2 for planar robots) and N = 2n, the design plant of
//! the estimation errors $x = (\tilde e, \tilde\delta)$ (output-estimation error, sensor-fault estimation
//! error) is
//!
//! $$\dot x = \bar A x + \bar B u + \bar D d, \quad y = \bar C x, \qquad \bar A = \begin{bmatrix} A & -A \cr 0 & 0 \end{bmatrix}, \quad \bar B = \bar D = I_N, \quad \bar C = \begin{bmatrix} I_n & 0 \end{bmatrix},$$
//!
//! closed by the static output feedback $u = -\bar K y$ with $\bar K = \begin{bmatrix} F_2 \cr -F_1 \end{bmatrix}$
//! (N×n; the paper's row form is dimensionally wrong):
//!
//! $$A_{cl} = \bar A - \bar B \bar K \bar C = \begin{bmatrix} A - F_2 & -A \cr F_1 & 0 \end{bmatrix}.$$
//!
//! The performance output of the paper's Definition 1 is
//! $o = \begin{bmatrix} \bar Q^{1/2} x \cr -\bar R^{1/2} \bar K \bar C x \end{bmatrix}$, so the achieved
//! L2 gain from d to o is
//!
//! $$\gamma_{\text{full}} = \lVert C_z (sI - A_{cl})^{-1} \rVert_\infty, \qquad C_z = \begin{bmatrix} \bar Q^{1/2} \cr -\bar R^{1/2} \bar K \bar C \end{bmatrix}.$$
//!
//! # The LMI
//!
//! At a fixed level $\gamma_0$, with $W = P \bar K$ and a strictness margin ε, [`solve_lmi`] solves
//!
//! $$\min_{P = P^\top, W, \tau} \tau \quad \text{s.t.} \quad \begin{bmatrix} \bar A^\top P + P \bar A - \bar C^\top W^\top - W \bar C + \bar Q & P \cr P & -\gamma_0^2 I \end{bmatrix} \preceq -\varepsilon I, \quad P \succeq \varepsilon I, \quad \begin{bmatrix} \tau I_n & W^\top \cr W & P \end{bmatrix} \succeq 0,$$
//!
//! then $\bar K = P^{-1} W$. Since $\bar B = I$ the first block is the exact bounded real lemma for the
//! output $\bar Q^{1/2} x$ (the R̄ = 0 norm $\gamma_{\text{no-}R}$), and the last one bounds the gains,
//! $\bar K^\top P \bar K \preceq \tau I$ (minimising γ itself drives the gains to infinity). The R̄ term
//! is handled by [`synthesize`]'s outer loop on $\gamma_0$, and success is decided by [`certify`]:
//! Lemma 1's matrices, P the stabilising solution of
//!
//! $$A_{cl}^\top P + P A_{cl} + C_z^\top C_z + \gamma_c^{-2} P P = 0, \qquad M = \bar R \bar K \bar C - P,$$
//!
//! at $\gamma_c$ slightly above $\gamma_{\text{full}}$ (with $\lambda_{\min}(P)$ reported), and the residuals of $\bar K \bar C = \bar R^{-1}(P + M)$
//! and $P \bar A + \bar A^\top P + \bar Q + \gamma_c^{-2} P P + M^\top \bar R^{-1} M - P \bar R^{-1} P = 0$.
//!
//! # Contents
//!
//! - Pure nalgebra (no BLAS, always compiled): [`augmented_plant`], [`closed_loop`],
//!   [`gamma_lower_bound`], [`hinf_norm`] (Hamiltonian bisection), [`certify`] (Lemma 1 certificate with the
//!   matrix-sign Riccati solver), [`pole_placement_isotropic`], [`svec`] / [`smat`].
//! - With the `sdp` feature (Clarabel's PSD cones, system OpenBLAS): [`solve_lmi`] (the LMI above at a
//!   fixed γ₀), [`synthesize`] (LMI plus the outer loop on γ₀; the certificate, never the solver status
//!   alone, decides success; [`classify_status`] says how a status is read) and [`design_observer`], the
//!   planar (A, γ, r) → (F1, F2, certificate) design with the typed [`DesignError`] that front ends
//!   (command line, scenarios, Python) map to their own parameter names.
//!
//! # The singular case A = 0
//!
//! $(\bar A, \bar C)$ is detectable if and only if A is nonsingular (PBH test): the mode
//! $(0, v)$ with $Av = 0$ is unobservable. For the paper's single integrators (A = 0) the closed loop keeps
//! n eigenvalues at 0 whatever F1, F2 are, so no H∞ gains exist; [`synthesize`] refuses this case with
//! [`HinfError::Undetectable`] and [`design_observer`] with [`DesignError::Undetectable`].
//!
//! # Lower bound
//!
//! At s = 0 the path $d_1 \to \tilde\delta$ of the closed loop equals $A^{-1}$ for every stabilising
//! F1, F2, so $\gamma \ge \sigma_{\max}(\bar Q_{22}^{1/2} A^{-1})$ ([`gamma_lower_bound`]).

use nalgebra::{Complex, DMatrix, DVector, Matrix2, SVD, Schur, SymmetricEigen};
use thiserror::Error;

/// Clarabel's termination status, as reported by `solve_lmi`.
#[cfg(feature = "sdp")]
pub use clarabel::solver::SolverStatus;

/// Default weight of the u-penalty: R̄ = 0.1·I.
pub const DEFAULT_R_SCALE: f64 = 0.1;

/// Relative margin of the certification level: the Lemma 1 matrices are computed at
/// γ_c = γ_full·(1 + CERT_MARGIN), where the Hamiltonian has no near-imaginary eigenvalues.
pub const CERT_MARGIN: f64 = 1e-3;

/// Relative accuracy of the H∞ norms computed by [`certify`].
const NORM_RTOL: f64 = 1e-10;

/// A is treated as singular (so (Ā, C̄) undetectable) when σmin(A) ≤ SINGULAR_RTOL·σmax(A).
const SINGULAR_RTOL: f64 = 1e-9;

/// Relative tolerance of the symmetry and definiteness checks on Q̄ and R̄.
const MATRIX_RTOL: f64 = 1e-10;

/// Relative stability margin of the Hurwitz tests (see `is_hurwitz_eigs`).
const HURWITZ_RTOL: f64 = 1e-10;

/// Largest Riccati dimension refined by Newton steps (the Kronecker Lyapunov solve is N²×N²).
const MAX_KRONECKER_DIM: usize = 16;

/// Iteration cap handed to nalgebra's SVD and symmetric eigen decompositions.
const MAX_DECOMP_ITERS: usize = 10_000;

// ---------------------------------------------------------------------------------------------------------
// Types
// ---------------------------------------------------------------------------------------------------------

/// Per-agent H∞ design specification.
#[derive(Clone, Debug, PartialEq)]
pub struct HinfSpec {
    /// Observer model matrix A (n×n); must be nonsingular for a design to exist.
    pub a: DMatrix<f64>,
    /// State weight Q̄ ⪰ 0 (2n×2n, default I).
    pub q: DMatrix<f64>,
    /// Input weight R̄ ≻ 0 of Definition 1 (2n×2n, default 0.1·I).
    pub r: DMatrix<f64>,
    /// Target L2 gain γ from d to o, R̄ term included.
    pub gamma: f64,
}

impl HinfSpec {
    /// Specification for a general A (n = `a.nrows()`) with the default weights Q̄ = I, R̄ = 0.1·I.
    /// Dimensions are checked by the functions that use the specification.
    pub fn new(a: DMatrix<f64>, gamma: f64) -> Self {
        let big_n = 2 * a.nrows();
        Self {
            a,
            q: DMatrix::identity(big_n, big_n),
            r: DMatrix::identity(big_n, big_n) * DEFAULT_R_SCALE,
            gamma,
        }
    }

    /// Planar isotropic model A = a·I₂ (n = 2) with the default weights.
    pub fn isotropic(a: f64, gamma: f64) -> Self {
        Self::new(DMatrix::identity(2, 2) * a, gamma)
    }

    /// Planar model with a full 2×2 matrix A and the default weights.
    pub fn planar(a: Matrix2<f64>, gamma: f64) -> Self {
        Self::new(DMatrix::from_iterator(2, 2, a.iter().copied()), gamma)
    }

    /// Replaces the weights Q̄ (2n×2n, ⪰ 0) and R̄ (2n×2n, ≻ 0).
    pub fn with_weights(mut self, q: DMatrix<f64>, r: DMatrix<f64>) -> Self {
        self.q = q;
        self.r = r;
        self
    }

    /// Model dimension n (the number of rows of A).
    pub fn n(&self) -> usize {
        self.a.nrows()
    }
}

/// Options of the SDP synthesis.
#[derive(Clone, Debug, PartialEq)]
pub struct SdpOptions {
    /// Strictness margin ε of the LMIs: (L1) ⪯ −εI and (L2) P ⪰ εI. Must sit above the solver tolerance and
    /// far below the data scale.
    pub eps: f64,
    /// Maximum number of SDP solves in the outer loop on γ₀ of [`synthesize`].
    pub max_outer: usize,
    /// Clarabel's gap and feasibility tolerances (tol_gap_abs, tol_gap_rel, tol_feas).
    pub tol: f64,
    /// The outer loop stops early once the certified γ_full lies in [γ(1 − outer_rtol), γ].
    pub outer_rtol: f64,
    /// Interior-point iteration cap of each SDP solve (Clarabel's `max_iter`). Running out is a
    /// solver failure ([`HinfError::Solver`]), never an infeasibility.
    pub max_iter: u32,
}

impl Default for SdpOptions {
    fn default() -> Self {
        Self {
            eps: 1e-7,
            max_outer: 20,
            tol: 1e-8,
            outer_rtol: 1e-4,
            max_iter: 200,
        }
    }
}

/// Observer gains F1, F2 (n×n each). The static output feedback of the design plant is K̄ = [F2; −F1].
#[derive(Clone, Debug, PartialEq)]
pub struct ObserverGains {
    /// Fault-estimate gain F1 (δ̂̇ᵖ = −F1 ẽ).
    pub f1: DMatrix<f64>,
    /// Output-error gain F2 (F1 + F2 multiplies ẽ in the observer).
    pub f2: DMatrix<f64>,
}

impl ObserverGains {
    /// Gain dimension n, or an error when F1, F2 are not both n×n.
    pub fn dim(&self) -> Result<usize, HinfError> {
        let n = self.f1.nrows();
        if self.f1.shape() != (n, n) || self.f2.shape() != (n, n) {
            return Err(HinfError::Dimension(format!(
                "gains must be square and equal-sized, got F1 {:?} and F2 {:?}",
                self.f1.shape(),
                self.f2.shape()
            )));
        }
        Ok(n)
    }

    /// K̄ = [F2; −F1] (2n×n).
    pub fn k_bar(&self) -> Result<DMatrix<f64>, HinfError> {
        let n = self.dim()?;
        let mut k = DMatrix::zeros(2 * n, n);
        k.view_mut((0, 0), (n, n)).copy_from(&self.f2);
        k.view_mut((n, 0), (n, n)).copy_from(&(-&self.f1));
        Ok(k)
    }

    /// Inverse of [`ObserverGains::k_bar`]: F2 = K̄[0..n, :], F1 = −K̄[n..2n, :].
    pub fn from_k_bar(k_bar: &DMatrix<f64>) -> Result<Self, HinfError> {
        let n = k_bar.ncols();
        if k_bar.nrows() != 2 * n || n == 0 {
            return Err(HinfError::Dimension(format!(
                "K̄ must be 2n×n with n ≥ 1, got {:?}",
                k_bar.shape()
            )));
        }
        Ok(Self {
            f2: k_bar.view((0, 0), (n, n)).into_owned(),
            f1: -k_bar.view((n, 0), (n, n)).into_owned(),
        })
    }

    /// Fixed-size copies (F1, F2) for the allocation-free hot loop; `None` unless n = 2.
    pub fn to_matrix2(&self) -> Option<(Matrix2<f64>, Matrix2<f64>)> {
        if self.f1.shape() != (2, 2) || self.f2.shape() != (2, 2) {
            return None;
        }
        Some((
            Matrix2::from_iterator(self.f1.iter().copied()),
            Matrix2::from_iterator(self.f2.iter().copied()),
        ))
    }
}

/// A-posteriori certificate of a gain pair (docs/model.md), independent of any solver status.
#[derive(Clone, Debug, PartialEq)]
pub struct Certificate {
    /// Exact γ_full = ‖[Q̄^{1/2}; −R̄^{1/2}K̄C̄](sI − A_cl)⁻¹‖∞ (R̄ term included), by Hamiltonian bisection.
    pub gamma_full: f64,
    /// Same norm without the u-penalty (R̄ = 0): ‖Q̄^{1/2}(sI − A_cl)⁻¹‖∞, the quantity the LMI of
    /// [`solve_lmi`] bounds.
    pub gamma_no_r: f64,
    /// Target γ of the specification.
    pub gamma_target: f64,
    /// Certification level γ_c = γ_full·(1 + [`CERT_MARGIN`]) at which P and M are computed.
    pub gamma_cert: f64,
    /// γ₀ used in the SDP (`None` when [`certify`] was called directly).
    pub gamma_lmi: Option<f64>,
    /// Eigenvalues of A_cl = [A − F2, −A; F1, 0] (all with negative real part).
    pub closed_loop_eigs: Vec<Complex<f64>>,
    /// Stabilising solution of A_clᵀP + PA_cl + C_zᵀC_z + γ_c⁻²PP = 0 (Lemma 1 matrix P).
    pub p: DMatrix<f64>,
    /// Lemma 1 matrix M = R̄K̄C̄ − P.
    pub m: DMatrix<f64>,
    /// ‖K̄C̄ − R̄⁻¹(P + M)‖_F (Lemma 1, gain equation).
    pub residual_gain_eq: f64,
    /// ‖PĀ + ĀᵀP + Q̄ + γ_c⁻²PP + MᵀR̄⁻¹M − PR̄⁻¹P‖_F (Lemma 1, Riccati equation).
    pub residual_riccati: f64,
    /// λmin(P).
    pub p_min_eig: f64,
    /// Clarabel status of the SDP that produced the gains (`None` when [`certify`] was called directly).
    pub solver_status: Option<String>,
    /// Optimal τ of the SDP (K̄ᵀPK̄ ⪯ τI), when the gains came from `synthesize`.
    pub tau: Option<f64>,
    /// Number of SDP solves used by `synthesize` (0 when [`certify`] was called directly).
    pub outer_iterations: usize,
}

impl Certificate {
    /// True when the certified gain γ_full does not exceed the target γ.
    pub fn meets_target(&self) -> bool {
        self.gamma_full <= self.gamma_target
    }
}

/// Errors of the H∞ design and certification.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum HinfError {
    /// Inconsistent matrix sizes.
    #[error("dimension error: {0}")]
    Dimension(String),
    /// A matrix that must be symmetric is not.
    #[error("{0} must be symmetric")]
    NotSymmetric(&'static str),
    /// Q̄ has a clearly negative eigenvalue.
    #[error("Q̄ must be positive semidefinite")]
    QNotPsd,
    /// R̄ is not positive definite (Lemma 1 needs R̄⁻¹).
    #[error("R̄ must be positive definite (Lemma 1 uses R̄⁻¹)")]
    RNotPd,
    /// A scalar parameter or a matrix entry is out of range (non-finite, non-positive, …).
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// A is singular, so (Ā, C̄) is not detectable.
    #[error(
        "(Ā, C̄) is not detectable: A is singular (σmin(A) = {sigma_min_a:e}). A mode [0; v] with Av = 0 is \
         unobservable, so the closed loop [A − F2, −A; F1, 0] keeps an eigenvalue at 0 for every F1, F2 and no \
         H∞ observer gains exist. This is the case of the paper's single integrators (A = 0); use a \
         nonsingular observer model A"
    )]
    Undetectable {
        /// Smallest singular value of A.
        sigma_min_a: f64,
    },
    /// The target γ is at or below the DC bound σmax(Q̄₂₂^{1/2}A⁻¹), which no gains can beat.
    #[error(
        "target γ = {gamma} is at or below the lower bound σmax(Q̄₂₂^{{1/2}}A⁻¹) = {bound}: the DC gain from d₁ \
         to δ̃ is A⁻¹ for all gains"
    )]
    GammaBelowBound {
        /// Requested γ.
        gamma: f64,
        /// The lower bound of [`gamma_lower_bound`].
        bound: f64,
    },
    /// The solver returned a certificate of primal infeasibility of the LMI at γ₀ (Clarabel status
    /// `PrimalInfeasible`, or `AlmostPrimalInfeasible` for a certificate at reduced accuracy): no P, W
    /// satisfy the LMI, so (up to the strictness margin ε) no gains reach γ_no_r < γ₀. See
    /// [`classify_status`].
    #[error("the H∞ LMI at γ₀ = {gamma_lmi} is infeasible (solver status {status})")]
    Infeasible {
        /// The level γ₀ of the infeasible LMI.
        gamma_lmi: f64,
        /// Clarabel's status name.
        status: String,
    },
    /// The solver stopped without a solution and without an infeasibility certificate
    /// (NumericalError, InsufficientProgress, MaxIterations, MaxTime, a spurious dual-infeasibility
    /// report, a setup error, …). This says nothing about the feasibility of the LMI.
    #[error("SDP solver failure: {0}")]
    Solver(String),
    /// The closed loop (or the system given to [`hinf_norm`]) is not Hurwitz.
    #[error("the closed-loop matrix is not Hurwitz")]
    NotHurwitz,
    /// The certified gain exceeds the target even after the outer loop on γ₀.
    #[error("certification failed: achieved γ_full = {achieved}, target γ = {target}")]
    CertificationFailed {
        /// Best certified γ_full obtained.
        achieved: f64,
        /// Target γ.
        target: f64,
    },
    /// The stabilising Riccati solution could not be computed or is inaccurate.
    #[error("Riccati solution failed: {0}")]
    Riccati(String),
    /// A matrix decomposition or iteration did not converge.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

// ---------------------------------------------------------------------------------------------------------
// svec / smat (Clarabel's PSDTriangleConeT convention)
// ---------------------------------------------------------------------------------------------------------

/// Index of entry (i, j), i ≤ j, of the upper triangle in column-major order: j(j+1)/2 + i.
fn triangle_index(i: usize, j: usize) -> usize {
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

fn all_finite(m: &DMatrix<f64>) -> bool {
    m.iter().all(|x| x.is_finite())
}

/// Block matrix [a11, a12; a21, a22]; callers guarantee consistent sizes.
fn block2(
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

fn symmetric_eigen(
    m: &DMatrix<f64>,
    what: &str,
) -> Result<SymmetricEigen<f64, nalgebra::Dyn>, HinfError> {
    SymmetricEigen::try_new(m.clone(), f64::EPSILON, MAX_DECOMP_ITERS).ok_or_else(|| {
        HinfError::Numerical(format!(
            "symmetric eigendecomposition of {what} did not converge"
        ))
    })
}

fn min_eigenvalue_sym(m: &DMatrix<f64>, what: &str) -> Result<f64, HinfError> {
    Ok(symmetric_eigen(m, what)?.eigenvalues.min())
}

/// Symmetric PSD square root X^{1/2} = V·diag(√max(λ, 0))·Vᵀ.
fn sqrt_psd(m: &DMatrix<f64>, what: &str) -> Result<DMatrix<f64>, HinfError> {
    let eig = symmetric_eigen(m, what)?;
    let roots = eig.eigenvalues.map(|l| l.max(0.0).sqrt());
    let v = &eig.eigenvectors;
    Ok(v * DMatrix::from_diagonal(&roots) * v.transpose())
}

fn singular_values(m: &DMatrix<f64>, what: &str) -> Result<DVector<f64>, HinfError> {
    SVD::try_new(m.clone(), false, false, f64::EPSILON, MAX_DECOMP_ITERS)
        .map(|svd| svd.singular_values)
        .ok_or_else(|| HinfError::Numerical(format!("SVD of {what} did not converge")))
}

/// Eigenvalues of a real square matrix through nalgebra's real Schur form.
///
/// nalgebra's deflation test with eps = f64::EPSILON occasionally stalls (seen on a 12×12 Hamiltonian), so
/// a failed attempt is retried on the transpose (same eigenvalues) and with slightly looser deflation
/// tolerances before giving up.
fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, HinfError> {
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

fn max_real_part(eigs: &[Complex<f64>]) -> f64 {
    eigs.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
}

/// Hurwitz test with a rounding margin: max Re λ(M) < −HURWITZ_RTOL·‖M‖_F, so an eigenvalue that is 0 in
/// exact arithmetic (e.g. A = 0) is never accepted because rounding made it −1e-17.
fn is_hurwitz_eigs(eigs: &[Complex<f64>], m: &DMatrix<f64>) -> bool {
    max_real_part(eigs) < -HURWITZ_RTOL * m.norm()
}

fn is_hurwitz(m: &DMatrix<f64>) -> Result<bool, HinfError> {
    Ok(is_hurwitz_eigs(&eigenvalues(m)?, m))
}

fn check_symmetric(m: &DMatrix<f64>, what: &'static str) -> Result<(), HinfError> {
    let scale = 1.0 + m.amax();
    if (m - m.transpose()).amax() > MATRIX_RTOL * scale {
        return Err(HinfError::NotSymmetric(what));
    }
    Ok(())
}

/// Validates the specification and returns n. Checks sizes, finiteness, symmetry, Q̄ ⪰ 0, R̄ ≻ 0 and
/// γ > 0; it does not check detectability or the γ bound.
fn validate_spec(spec: &HinfSpec) -> Result<usize, HinfError> {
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
fn check_detectable(a: &DMatrix<f64>) -> Result<(), HinfError> {
    let sv = singular_values(a, "A")?;
    let (smin, smax) = (sv.min(), sv.max());
    if smin <= SINGULAR_RTOL * smax {
        return Err(HinfError::Undetectable { sigma_min_a: smin });
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------------------
// Plant, closed loop, bound
// ---------------------------------------------------------------------------------------------------------

/// Design plant (Ā, C̄) with Ā = [A, −A; 0, 0] (2n×2n) and C̄ = [I_n, 0] (n×2n); B̄ = D̄ = I_{2n}.
pub fn augmented_plant(a: &DMatrix<f64>) -> Result<(DMatrix<f64>, DMatrix<f64>), HinfError> {
    let n = a.nrows();
    if n == 0 || a.ncols() != n {
        return Err(HinfError::Dimension(format!(
            "A must be n×n with n ≥ 1, got {:?}",
            a.shape()
        )));
    }
    let zero = DMatrix::zeros(n, n);
    let a_bar = block2(a, &(-a), &zero, &zero);
    let mut c_bar = DMatrix::zeros(n, 2 * n);
    c_bar.view_mut((0, 0), (n, n)).fill_with_identity();
    Ok((a_bar, c_bar))
}

/// Closed loop A_cl = Ā − B̄K̄C̄ = [A − F2, −A; F1, 0] (2n×2n).
///
/// For the scalar case (and each axis of A = aI with isotropic gains) the characteristic polynomial is
/// λ² + (f2 − a)λ + a·f1, so A_cl is Hurwitz ⇔ f2 > a and a·f1 > 0.
pub fn closed_loop(a: &DMatrix<f64>, gains: &ObserverGains) -> Result<DMatrix<f64>, HinfError> {
    let n = gains.dim()?;
    if a.shape() != (n, n) {
        return Err(HinfError::Dimension(format!(
            "A is {:?} but the gains are {n}×{n}",
            a.shape()
        )));
    }
    Ok(block2(
        &(a - &gains.f2),
        &(-a),
        &gains.f1,
        &DMatrix::zeros(n, n),
    ))
}

/// The lower bound $\gamma \ge \sigma_{\max}(\bar Q_{22}^{1/2} A^{-1})$, with $\bar Q_{22}$ the lower-right
/// n×n block of Q̄.
///
/// At s = 0 the path d₁ → δ̃ of the closed loop equals A⁻¹ and the path d₁ → ẽ (hence u) is 0 for every
/// stabilising F1, F2, so no gains can beat this bound, with or without R̄. With R̄ = 0 it is exactly the
/// infimum of γ (approached only as the gains grow without bound; LMI 1.21677 vs 1.21676 for
/// A = `[[1,2],[0,3]]`). With R̄ ≻ 0 the infimum is strictly larger (about 1.0535 for a = 1, R̄ = 0.1I).
/// Returns `Undetectable` for singular A (the bound is then +∞).
pub fn gamma_lower_bound(spec: &HinfSpec) -> Result<f64, HinfError> {
    let n = validate_spec(spec)?;
    check_detectable(&spec.a)?;
    let a_inv = spec
        .a
        .clone()
        .try_inverse()
        .ok_or(HinfError::Undetectable { sigma_min_a: 0.0 })?;
    let q22 = spec.q.view((n, n), (n, n)).into_owned();
    // σmax(Q22^{1/2} A⁻¹)² = λmax(A⁻ᵀ Q22 A⁻¹).
    let gram = a_inv.transpose() * q22 * &a_inv;
    let gram = (&gram + gram.transpose()) * 0.5;
    let lmax = symmetric_eigen(&gram, "A⁻ᵀQ̄₂₂A⁻¹")?.eigenvalues.max();
    Ok(lmax.max(0.0).sqrt())
}

// ---------------------------------------------------------------------------------------------------------
// H∞ norm
// ---------------------------------------------------------------------------------------------------------

/// σmax(C (jωI − A)⁻¹ B).
fn sigma_max_at(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    omega: f64,
) -> Result<f64, HinfError> {
    let n = a.nrows();
    let resolvent = DMatrix::from_fn(n, n, |i, j| {
        let diag = if i == j { omega } else { 0.0 };
        Complex::new(-a[(i, j)], diag)
    });
    let b_c = b.map(|x| Complex::new(x, 0.0));
    let x = resolvent
        .lu()
        .solve(&b_c)
        .ok_or_else(|| HinfError::Numerical(format!("jωI − A is singular at ω = {omega}")))?;
    let g = c.map(|x| Complex::new(x, 0.0)) * x;
    let svd = SVD::try_new(g, false, false, f64::EPSILON, MAX_DECOMP_ITERS)
        .ok_or_else(|| HinfError::Numerical("SVD of G(jω) did not converge".into()))?;
    Ok(svd.singular_values.max())
}

/// Non-negative frequencies ω of the (near-)imaginary-axis eigenvalues jω of
/// H(g) = [A, BBᵀ/g²; −CᵀC, −Aᵀ], sorted increasingly.
fn imaginary_axis_frequencies(
    a: &DMatrix<f64>,
    bbt: &DMatrix<f64>,
    ctc: &DMatrix<f64>,
    g: f64,
) -> Result<Vec<f64>, HinfError> {
    let h = block2(a, &(bbt / (g * g)), &(-ctc), &(-a.transpose()));
    let tol = 1e-6 * (1.0 + h.norm());
    let mut freqs: Vec<f64> = eigenvalues(&h)?
        .into_iter()
        .filter(|z| z.re.abs() <= tol && z.im >= 0.0)
        .map(|z| z.im)
        .collect();
    freqs.sort_by(f64::total_cmp);
    Ok(freqs)
}

/// H∞ norm ‖C(sI − A)⁻¹B‖∞ of a stable strictly proper system (D = 0).
///
/// 1. Lower bound from a log-frequency sweep (ω = 0, the |Im λ(A)|, and 30 points per decade over
///    [0.01·min|λ(A)|, 100·max|λ(A)|]).
/// 2. Boyd–Balakrishnan–Bruinsma–Steinbuch iteration: ‖G‖∞ < g ⇔ H(g) = [A, BBᵀ/g²; −CᵀC, −Aᵀ] has no
///    imaginary-axis eigenvalue. With g = lb(1 + 2·rtol), each near-imaginary eigenvalue jω is verified by
///    evaluating σmax(G(jω)) (a genuine one has σmax(G(jω)) ≥ g), and the lower bound is raised to the
///    maximum of σmax over these frequencies and their midpoints; the iteration stops when no verified
///    crossing remains.
///
/// Returns g, with ‖G‖∞ ≤ g ≤ (1 + 2·rtol)‖G‖∞ (up to rounding). Errors: `NotHurwitz` if A is not
/// Hurwitz, `Dimension`/`InvalidInput` for bad data.
pub fn hinf_norm(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    rtol: f64,
) -> Result<f64, HinfError> {
    let n = a.nrows();
    if n == 0 || a.ncols() != n || b.nrows() != n || c.ncols() != n {
        return Err(HinfError::Dimension(format!(
            "need A n×n, B n×m, C p×n; got A {:?}, B {:?}, C {:?}",
            a.shape(),
            b.shape(),
            c.shape()
        )));
    }
    if !(all_finite(a) && all_finite(b) && all_finite(c)) {
        return Err(HinfError::InvalidInput(
            "non-finite entries in (A, B, C)".into(),
        ));
    }
    if !(rtol.is_finite() && rtol > 0.0 && rtol < 0.1) {
        return Err(HinfError::InvalidInput(format!(
            "rtol must be in (0, 0.1), got {rtol}"
        )));
    }
    let rtol = rtol.max(1e-14);
    let eigs = eigenvalues(a)?;
    if !is_hurwitz_eigs(&eigs, a) {
        return Err(HinfError::NotHurwitz);
    }
    if b.ncols() == 0 || c.nrows() == 0 || b.amax() == 0.0 || c.amax() == 0.0 {
        return Ok(0.0);
    }

    // 1. Log-frequency sweep.
    let mags: Vec<f64> = eigs.iter().map(|z| z.norm()).collect();
    let w_lo = 0.01 * mags.iter().copied().fold(f64::INFINITY, f64::min);
    let w_hi = 100.0 * mags.iter().copied().fold(0.0, f64::max);
    let decades = (w_hi / w_lo).log10().clamp(1.0, 60.0);
    let points = (30.0 * decades).ceil() as usize;
    let mut sweep: Vec<f64> = vec![0.0];
    sweep.extend(eigs.iter().map(|z| z.im.abs()));
    sweep.extend((0..=points).map(|k| w_lo * (w_hi / w_lo).powf(k as f64 / points as f64)));
    let mut lb = 0.0_f64;
    for &w in &sweep {
        lb = lb.max(sigma_max_at(a, b, c, w)?);
    }
    if lb == 0.0 {
        return Ok(0.0);
    }

    // 2. Hamiltonian iteration.
    let bbt = b * b.transpose();
    let ctc = c.transpose() * c;
    for _ in 0..200 {
        let g = lb * (1.0 + 2.0 * rtol);
        let crossings = imaginary_axis_frequencies(a, &bbt, &ctc, g)?;
        if crossings.is_empty() {
            return Ok(g);
        }
        let mut probes = vec![0.0];
        probes.extend(crossings.iter().copied());
        let mids: Vec<f64> = probes.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
        probes.extend(mids);
        let mut best = 0.0_f64;
        for &w in &probes {
            best = best.max(sigma_max_at(a, b, c, w)?);
        }
        if best < g {
            // The near-axis eigenvalues were not genuine crossings: ‖G‖∞ < g.
            return Ok(g);
        }
        lb = best;
    }
    Err(HinfError::Numerical(
        "H∞ norm iteration did not converge".into(),
    ))
}

// ---------------------------------------------------------------------------------------------------------
// Riccati equation (matrix sign function) and the certificate
// ---------------------------------------------------------------------------------------------------------

/// Stabilising solution X of AᵀX + XA + XRX + Q = 0 (R, Q symmetric), i.e. A + RX Hurwitz, from the
/// stable invariant subspace of the Hamiltonian H = [A, R; −Q, −Aᵀ], computed with the matrix-sign iteration
/// Z ← (cZ + (cZ)⁻¹)/2 (determinant scaling c = |det Z|^{−1/dim H} while far from convergence; Roberts 1971).
/// With S = sign(H) = [S11, S12; S21, S22], the stable subspace is ker(S + I), so X solves the
/// least-squares system [S12; S22 + I] X = −[S11 + I; S21].
fn stabilizing_riccati(
    a: &DMatrix<f64>,
    r: &DMatrix<f64>,
    q: &DMatrix<f64>,
) -> Result<DMatrix<f64>, HinfError> {
    let n = a.nrows();
    let dim = 2 * n;
    let h = block2(a, r, &(-q), &(-a.transpose()));
    let mut z = h;
    let mut converged = false;
    let mut previous_step = f64::INFINITY;
    for _ in 0..100 {
        let z_inv = z.clone().try_inverse().ok_or_else(|| {
            HinfError::Riccati(
                "Hamiltonian iterate is singular (eigenvalue on the imaginary axis)".into(),
            )
        })?;
        let det = z.determinant().abs();
        let far = (&z - &z_inv).norm() > 1e-2 * z.norm();
        let c = if far && det.is_finite() && det > 0.0 {
            det.powf(-1.0 / dim as f64)
        } else {
            1.0
        };
        let z_next = (&z * c + z_inv / c) * 0.5;
        let step = (&z_next - &z).norm();
        let scale = z_next.norm();
        z = z_next;
        if !scale.is_finite() {
            return Err(HinfError::Riccati("matrix-sign iteration diverged".into()));
        }
        // Converged, or stagnating at the rounding floor (the sign of a Hamiltonian with eigenvalues near
        // the imaginary axis is ill-conditioned; the Newton refinement below restores full accuracy).
        if step <= 1e-13 * scale
            || (c == 1.0 && step <= 1e-6 * scale && step >= 0.5 * previous_step)
        {
            converged = true;
            break;
        }
        previous_step = step;
    }
    if !converged {
        return Err(HinfError::Riccati(
            "matrix-sign iteration did not converge".into(),
        ));
    }
    let identity = DMatrix::<f64>::identity(n, n);
    let s11 = z.view((0, 0), (n, n)).into_owned();
    let s12 = z.view((0, n), (n, n)).into_owned();
    let s21 = z.view((n, 0), (n, n)).into_owned();
    let s22 = z.view((n, n), (n, n)).into_owned();
    let mut lhs = DMatrix::zeros(dim, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&s12);
    lhs.view_mut((n, 0), (n, n)).copy_from(&(s22 + &identity));
    let mut rhs = DMatrix::zeros(dim, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(s11 + &identity)));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-s21));
    let svd = SVD::try_new(lhs, true, true, f64::EPSILON, MAX_DECOMP_ITERS).ok_or_else(|| {
        HinfError::Riccati("SVD of the sign-function block did not converge".into())
    })?;
    if svd.singular_values.min() <= 1e-12 * svd.singular_values.max() {
        return Err(HinfError::Riccati(
            "stable invariant subspace is not a graph [I; X]".into(),
        ));
    }
    let x = svd
        .solve(&rhs, 0.0)
        .map_err(|e| HinfError::Riccati(e.to_string()))?;
    let mut x = (&x + x.transpose()) * 0.5;

    // Newton (Kleinman) refinement: (A + RX)ᵀΔ + Δ(A + RX) = −F(X), F(X) = AᵀX + XA + XRX + Q.
    let residual = |x: &DMatrix<f64>| a.transpose() * x + x * a + x * r * x + q;
    let mut res_norm = residual(&x).norm();
    let newton_steps = if n <= MAX_KRONECKER_DIM { 4 } else { 0 };
    for _ in 0..newton_steps {
        let a_k = a + r * &x;
        let Ok(delta) = solve_lyapunov(&a_k, &(-residual(&x))) else {
            break;
        };
        let candidate = &x + (&delta + delta.transpose()) * 0.5;
        let candidate_norm = residual(&candidate).norm();
        if candidate_norm.is_nan() || candidate_norm >= res_norm {
            break;
        }
        x = candidate;
        res_norm = candidate_norm;
    }
    if !is_hurwitz(&(a + r * &x))? {
        return Err(HinfError::Riccati(
            "Riccati solution is not stabilising".into(),
        ));
    }
    Ok(x)
}

/// Solves the Lyapunov equation AᵀX + XA = C through its Kronecker form (I ⊗ Aᵀ + Aᵀ ⊗ I)·vec X = vec C
/// (dimension N², fine for the small per-agent designs here).
fn solve_lyapunov(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, HinfError> {
    let n = a.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let at = a.transpose();
    let kron = eye.kronecker(&at) + at.kronecker(&eye);
    let rhs = DVector::from_column_slice(c.as_slice());
    let vec_x = kron
        .lu()
        .solve(&rhs)
        .ok_or_else(|| HinfError::Riccati("singular Lyapunov operator".into()))?;
    Ok(DMatrix::from_column_slice(n, n, vec_x.as_slice()))
}

/// Certifies observer gains against a specification, in pure nalgebra (docs/model.md):
///
/// 1. A_cl = [A − F2, −A; F1, 0] must be Hurwitz (else `NotHurwitz`; a singular A always fails here).
/// 2. γ_full = ‖C_z(sI − A_cl)⁻¹‖∞ with C_z = [Q̄^{1/2}; −R̄^{1/2}K̄C̄] (Hamiltonian bisection), and γ_no_r
///    with C_z = Q̄^{1/2}.
/// 3. At γ_c = γ_full(1 + 1e-3), P is the stabilising solution of
///    A_clᵀP + PA_cl + Q̄ + C̄ᵀK̄ᵀR̄K̄C̄ + γ_c⁻²PP = 0 (matrix-sign iteration on the Hamiltonian).
/// 4. M = R̄K̄C̄ − P; residuals of the Lemma 1 equations K̄C̄ = R̄⁻¹(P + M) and
///    PĀ + ĀᵀP + Q̄ + γ_c⁻²PP + MᵀR̄⁻¹M − PR̄⁻¹P = 0 (Frobenius norms), and λmin(P).
///
/// The certificate does not compare γ_full with the target; see [`Certificate::meets_target`]. A Riccati
/// residual above 1e-6 relative to the size of the equation's terms is reported as `Riccati`.
pub fn certify(spec: &HinfSpec, gains: &ObserverGains) -> Result<Certificate, HinfError> {
    let n = validate_spec(spec)?;
    if gains.dim()? != n {
        return Err(HinfError::Dimension(format!(
            "gains are {0}×{0} but A is {n}×{n}",
            gains.f1.nrows()
        )));
    }
    if !(all_finite(&gains.f1) && all_finite(&gains.f2)) {
        return Err(HinfError::InvalidInput(
            "gains have non-finite entries".into(),
        ));
    }
    let big_n = 2 * n;
    let (a_bar, c_bar) = augmented_plant(&spec.a)?;
    let a_cl = closed_loop(&spec.a, gains)?;
    let eigs = eigenvalues(&a_cl)?;
    if !is_hurwitz_eigs(&eigs, &a_cl) {
        return Err(HinfError::NotHurwitz);
    }

    let kc = gains.k_bar()? * &c_bar; // K̄C̄ (N×N)
    let q_half = sqrt_psd(&spec.q, "Q̄")?;
    let r_half = sqrt_psd(&spec.r, "R̄")?;
    let mut c_z = DMatrix::zeros(2 * big_n, big_n);
    c_z.view_mut((0, 0), (big_n, big_n)).copy_from(&q_half);
    c_z.view_mut((big_n, 0), (big_n, big_n))
        .copy_from(&(-(&r_half * &kc)));
    let b = DMatrix::identity(big_n, big_n);
    let gamma_full = hinf_norm(&a_cl, &b, &c_z, NORM_RTOL)?;
    let gamma_no_r = hinf_norm(&a_cl, &b, &q_half, NORM_RTOL)?;
    if gamma_full.is_nan() || gamma_full <= 0.0 {
        return Err(HinfError::InvalidInput(
            "the performance output is identically zero".into(),
        ));
    }

    let gamma_cert = gamma_full * (1.0 + CERT_MARGIN);
    let inv_g2 = 1.0 / (gamma_cert * gamma_cert);
    let ctc = kc.transpose() * &spec.r * &kc + &spec.q;
    let ctc = (&ctc + ctc.transpose()) * 0.5;
    let p = stabilizing_riccati(&a_cl, &(DMatrix::identity(big_n, big_n) * inv_g2), &ctc)?;

    let r_chol = spec.r.clone().cholesky().ok_or(HinfError::RNotPd)?;
    let r_inv = r_chol.inverse();
    let m = &spec.r * &kc - &p;
    let residual_gain_eq = (&kc - &r_inv * (&p + &m)).norm();
    let riccati = &p * &a_bar
        + a_bar.transpose() * &p
        + &spec.q
        + &p * &p * inv_g2
        + m.transpose() * &r_inv * &m
        - &p * &r_inv * &p;
    let residual_riccati = riccati.norm();
    let equation_scale =
        1.0 + ctc.norm() + 2.0 * a_cl.norm() * p.norm() + p.norm().powi(2) * inv_g2;
    if residual_riccati.is_nan() || residual_riccati > 1e-6 * equation_scale {
        return Err(HinfError::Riccati(format!(
            "Lemma 1 Riccati residual {residual_riccati:e} is too large"
        )));
    }
    let p_min_eig = min_eigenvalue_sym(&p, "P")?;

    Ok(Certificate {
        gamma_full,
        gamma_no_r,
        gamma_target: spec.gamma,
        gamma_cert,
        gamma_lmi: None,
        closed_loop_eigs: eigs,
        p,
        m,
        residual_gain_eq,
        residual_riccati,
        p_min_eig,
        solver_status: None,
        tau: None,
        outer_iterations: 0,
    })
}

/// Pole-placement fallback for A = a·I₂ (n = 2): F1 = (ω²/a)·I₂, F2 = (a + 2ζω)·I₂, so every axis of the
/// closed loop has the characteristic polynomial λ² + 2ζωλ + ω² (Hurwitz for ω, ζ > 0). The LMI design for
/// a = 1, γ₀ = 2 corresponds to ω ≈ 1.25, ζ ≈ 0.89. Errors: `Undetectable` for a = 0 (f1 would be infinite),
/// `InvalidInput` for non-finite a or ω, ζ not positive and finite.
pub fn pole_placement_isotropic(a: f64, omega: f64, zeta: f64) -> Result<ObserverGains, HinfError> {
    if !a.is_finite() {
        return Err(HinfError::InvalidInput(format!(
            "a must be finite, got {a}"
        )));
    }
    if a == 0.0 {
        return Err(HinfError::Undetectable { sigma_min_a: 0.0 });
    }
    if !(omega.is_finite() && omega > 0.0 && zeta.is_finite() && zeta > 0.0) {
        return Err(HinfError::InvalidInput(format!(
            "ω and ζ must be finite and positive, got ω = {omega}, ζ = {zeta}"
        )));
    }
    let f1 = omega * omega / a;
    let f2 = a + 2.0 * zeta * omega;
    if !(f1.is_finite() && f2.is_finite()) {
        return Err(HinfError::InvalidInput(
            "pole-placement gains overflow".into(),
        ));
    }
    Ok(ObserverGains {
        f1: DMatrix::identity(2, 2) * f1,
        f2: DMatrix::identity(2, 2) * f2,
    })
}

// ---------------------------------------------------------------------------------------------------------
// SDP synthesis (Clarabel)
// ---------------------------------------------------------------------------------------------------------

/// Raw result of one solve of the LMI of [`solve_lmi`] at a fixed γ₀.
#[cfg(feature = "sdp")]
#[derive(Clone, Debug)]
pub struct LmiSolution {
    /// Clarabel's termination status (not a certificate: Clarabel fills the variables even when infeasible).
    pub status: SolverStatus,
    /// Lyapunov matrix P (2n×2n) as returned by the solver.
    pub p: DMatrix<f64>,
    /// W = P·K̄ (2n×n) as returned by the solver.
    pub w: DMatrix<f64>,
    /// Gain-size proxy τ (K̄ᵀPK̄ ⪯ τI).
    pub tau: f64,
    /// Gains K̄ = P⁻¹W, present only for a Solved/AlmostSolved status with P invertible.
    pub gains: Option<ObserverGains>,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Variable layout x = [p (upper triangle of P, column-major, unscaled) ; vec(W) (column-major) ; τ].
#[cfg(feature = "sdp")]
struct LmiLayout {
    n: usize,
    big_n: usize,
}

#[cfg(feature = "sdp")]
impl LmiLayout {
    fn p_len(&self) -> usize {
        self.big_n * (self.big_n + 1) / 2
    }
    fn w_len(&self) -> usize {
        self.big_n * self.n
    }
    fn len(&self) -> usize {
        self.p_len() + self.w_len() + 1
    }
    fn unpack(&self, x: &[f64]) -> (DMatrix<f64>, DMatrix<f64>, f64) {
        let mut p = DMatrix::zeros(self.big_n, self.big_n);
        for j in 0..self.big_n {
            for i in 0..=j {
                p[(i, j)] = x[triangle_index(i, j)];
                p[(j, i)] = p[(i, j)];
            }
        }
        let w = DMatrix::from_column_slice(
            self.big_n,
            self.n,
            &x[self.p_len()..self.p_len() + self.w_len()],
        );
        (p, w, x[self.len() - 1])
    }
}

/// The three PSD blocks of the LMI as affine functions of x, split into the linear part L(x) and the
/// constant F₀ (each block must be ⪰ 0):
///
/// ```text
/// S1 = −[ĀᵀP + PĀ − C̄ᵀWᵀ − WC̄ + Q̄, P; P, −γ₀²I] − εI   (2N)
/// S2 = P − εI                                         (N)
/// S3 = [τI_n, Wᵀ; W, P]                                (n + N)
/// ```
#[cfg(feature = "sdp")]
fn lmi_blocks(
    layout: &LmiLayout,
    a_bar: &DMatrix<f64>,
    c_bar: &DMatrix<f64>,
    x: &[f64],
) -> [DMatrix<f64>; 3] {
    let (p, w, tau) = layout.unpack(x);
    let wc = &w * c_bar;
    let lyap = a_bar.transpose() * &p + &p * a_bar - wc.transpose() - &wc;
    let zero_nn = DMatrix::zeros(layout.big_n, layout.big_n);
    let s1 = -block2(&lyap, &p, &p, &zero_nn);
    let s3 = block2(
        &(DMatrix::identity(layout.n, layout.n) * tau),
        &w.transpose(),
        &w,
        &p,
    );
    [s1, p, s3]
}

/// Constant parts F₀ of the three blocks: [−Q̄, 0; 0, γ₀²I] − εI, −εI and 0.
#[cfg(feature = "sdp")]
fn lmi_constants(layout: &LmiLayout, q: &DMatrix<f64>, gamma0: f64, eps: f64) -> [DMatrix<f64>; 3] {
    let big_n = layout.big_n;
    let eye = DMatrix::<f64>::identity(big_n, big_n);
    let s1 = block2(
        &(-q),
        &DMatrix::zeros(big_n, big_n),
        &DMatrix::zeros(big_n, big_n),
        &(&eye * (gamma0 * gamma0)),
    ) - DMatrix::identity(2 * big_n, 2 * big_n) * eps;
    let s2 = -&eye * eps;
    let s3 = DMatrix::zeros(layout.n + big_n, layout.n + big_n);
    [s1, s2, s3]
}

/// Solves the LMI once, at a fixed γ₀, with Clarabel (PSDTriangleConeT of sizes 2N, N, n + N;
/// verbose off):
///
/// ```text
/// minimise τ over P = Pᵀ, W (N×n), τ subject to
/// (L1) [ĀᵀP + PĀ − C̄ᵀWᵀ − WC̄ + Q̄, P; P, −γ₀²I] ⪯ −εI,
/// (L2) P ⪰ εI,
/// (L3) [τI, Wᵀ; W, P] ⪰ 0   (⇔ K̄ᵀPK̄ ⪯ τI),
/// ```
///
/// then K̄ = P⁻¹W. Since B̄ = I this is the exact bounded real lemma for the output Q̄^{1/2}x (R̄ = 0).
/// Clarabel's form is s = b − Ax ∈ K, so each block F₀ + L(x) gives b = svec(F₀) and A = −svec∘L.
///
/// This is the raw solve: it validates the specification (sizes, symmetry, Q̄ ⪰ 0, R̄ ≻ 0) and γ₀ > 0 but not
/// detectability or the γ bound, and it returns whatever status Clarabel reports (A = 0 gives `PrimalInfeasible`). Use [`synthesize`] for a
/// certified design.
#[cfg(feature = "sdp")]
pub fn solve_lmi(
    spec: &HinfSpec,
    gamma0: f64,
    opts: &SdpOptions,
) -> Result<LmiSolution, HinfError> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};

    let n = validate_spec(spec)?;
    if !(gamma0.is_finite() && gamma0 > 0.0) {
        return Err(HinfError::InvalidInput(format!(
            "γ₀ must be finite and positive, got {gamma0}"
        )));
    }
    if !(opts.eps.is_finite() && opts.eps >= 0.0 && opts.tol.is_finite() && opts.tol > 0.0) {
        return Err(HinfError::InvalidInput(format!(
            "need eps ≥ 0 and tol > 0, got eps = {}, tol = {}",
            opts.eps, opts.tol
        )));
    }
    let layout = LmiLayout { n, big_n: 2 * n };
    let (a_bar, c_bar) = augmented_plant(&spec.a)?;
    let nv = layout.len();

    // b = svec(F₀) over the three cones.
    let constants = lmi_constants(&layout, &spec.q, gamma0, opts.eps);
    let mut b = Vec::new();
    for block in &constants {
        b.extend(svec(block)?.iter().copied());
    }
    let rows = b.len();

    // Columns of A: −svec(L(e_k)), stored directly in CSC form.
    let mut colptr = Vec::with_capacity(nv + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    let mut unit = vec![0.0; nv];
    for k in 0..nv {
        unit[k] = 1.0;
        let mut offset = 0;
        for block in lmi_blocks(&layout, &a_bar, &c_bar, &unit) {
            let column = svec(&block)?;
            for (i, &v) in column.iter().enumerate() {
                if v != 0.0 {
                    rowval.push(offset + i);
                    nzval.push(-v);
                }
            }
            offset += column.len();
        }
        unit[k] = 0.0;
        colptr.push(rowval.len());
    }
    let a_mat = CscMatrix::new(rows, nv, colptr, rowval, nzval);
    let p_mat = CscMatrix::<f64>::zeros((nv, nv));
    let mut q_vec = vec![0.0; nv];
    q_vec[nv - 1] = 1.0;
    let cones = [
        SupportedConeT::PSDTriangleConeT(2 * layout.big_n),
        SupportedConeT::PSDTriangleConeT(layout.big_n),
        SupportedConeT::PSDTriangleConeT(layout.n + layout.big_n),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(opts.tol)
        .tol_gap_rel(opts.tol)
        .tol_feas(opts.tol)
        .max_iter(opts.max_iter)
        .build()
        .map_err(|e| HinfError::Solver(format!("settings: {e:?}")))?;
    let mut solver = DefaultSolver::new(&p_mat, &q_vec, &a_mat, &b, &cones, settings)
        .map_err(|e| HinfError::Solver(format!("setup: {e:?}")))?;
    solver.solve();
    let solution = &solver.solution;
    let status = solution.status;
    if solution.x.len() != nv {
        return Err(HinfError::Solver(format!(
            "{status}: solution vector has the wrong length"
        )));
    }
    let (p, w, tau) = layout.unpack(&solution.x);
    let gains = if matches!(classify_status(status), StatusClass::Solved { .. }) {
        p.clone()
            .cholesky()
            .map(|chol| chol.solve(&w))
            .and_then(|k_bar| ObserverGains::from_k_bar(&k_bar).ok())
    } else {
        None
    };
    Ok(LmiSolution {
        status,
        p,
        w,
        tau,
        gains,
        iterations: solution.iterations,
    })
}

/// How a Clarabel termination status is read by the design (see [`classify_status`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StatusClass {
    /// A primal-dual solution was found (`Solved`, or `AlmostSolved` at reduced accuracy). The gains
    /// still have to pass [`certify`].
    Solved {
        /// True for `AlmostSolved`.
        reduced_accuracy: bool,
    },
    /// A certificate of primal infeasibility was found (`PrimalInfeasible`, or
    /// `AlmostPrimalInfeasible` at reduced accuracy): the LMI has no solution.
    PrimalInfeasible {
        /// True for `AlmostPrimalInfeasible`.
        reduced_accuracy: bool,
    },
    /// Neither a solution nor an infeasibility certificate: a numerical failure or an exhausted
    /// budget, which says nothing about feasibility.
    Failed,
}

/// Reads a Clarabel termination status.
///
/// | Status | Class |
/// |---|---|
/// | `Solved`, `AlmostSolved` | [`StatusClass::Solved`] |
/// | `PrimalInfeasible`, `AlmostPrimalInfeasible` | [`StatusClass::PrimalInfeasible`] |
/// | `NumericalError`, `InsufficientProgress`, `MaxIterations`, `MaxTime`, `CallbackTerminated`, `Unsolved` | [`StatusClass::Failed`] |
/// | `DualInfeasible`, `AlmostDualInfeasible` | [`StatusClass::Failed`] |
///
/// Dual infeasibility would mean that the objective τ is unbounded below on the feasible set; the
/// block $\begin{bmatrix}\tau I & W^\top \cr W & P\end{bmatrix} \succeq 0$ forces $\tau \ge 0$, so such a
/// report is a numerical artefact, never a statement about the LMI. `InsufficientProgress` is
/// Clarabel's stall detector, also not a certificate.
#[cfg(feature = "sdp")]
pub fn classify_status(status: SolverStatus) -> StatusClass {
    use SolverStatus as S;
    match status {
        S::Solved => StatusClass::Solved {
            reduced_accuracy: false,
        },
        S::AlmostSolved => StatusClass::Solved {
            reduced_accuracy: true,
        },
        S::PrimalInfeasible => StatusClass::PrimalInfeasible {
            reduced_accuracy: false,
        },
        S::AlmostPrimalInfeasible => StatusClass::PrimalInfeasible {
            reduced_accuracy: true,
        },
        S::DualInfeasible
        | S::AlmostDualInfeasible
        | S::NumericalError
        | S::InsufficientProgress
        | S::MaxIterations
        | S::MaxTime
        | S::CallbackTerminated
        | S::Unsolved => StatusClass::Failed,
    }
}

/// The error of an LMI solve at γ₀ that produced no gains: `Infeasible` only for a certificate of
/// primal infeasibility, `Solver` for everything else (including a `Solved` status whose P is not
/// positive definite).
#[cfg(feature = "sdp")]
fn status_error(status: SolverStatus, gamma0: f64) -> HinfError {
    match classify_status(status) {
        StatusClass::PrimalInfeasible { .. } => HinfError::Infeasible {
            gamma_lmi: gamma0,
            status: status.to_string(),
        },
        StatusClass::Solved { .. } => HinfError::Solver(format!(
            "status {status} at γ₀ = {gamma0}, but the returned P is not positive definite"
        )),
        StatusClass::Failed => HinfError::Solver(format!(
            "status {status} at γ₀ = {gamma0}: no solution and no infeasibility certificate"
        )),
    }
}

/// Outcome of one SDP solve plus certification inside the outer loop.
#[cfg(feature = "sdp")]
struct OuterTrial {
    gamma0: f64,
    /// Certified γ_full, or +∞ when the SDP or the certificate failed.
    gamma_full: f64,
    design: Option<(ObserverGains, Certificate)>,
}

#[cfg(feature = "sdp")]
struct OuterLoop<'a> {
    spec: &'a HinfSpec,
    opts: &'a SdpOptions,
    solves: usize,
    best_failed: f64,
    /// Why the first solve (at γ₀ = γ, the one that decides whether γ is reachable) gave no certified
    /// gains, when it gave none at all.
    first_error: Option<HinfError>,
}

#[cfg(feature = "sdp")]
impl OuterLoop<'_> {
    fn budget_left(&self) -> bool {
        self.solves < self.opts.max_outer
    }

    /// Solves the LMI at γ₀ and certifies the gains. Only setup errors (bad input) are returned as `Err`;
    /// infeasible or failed solves and failed certificates are recorded and give γ_full = +∞.
    fn trial(&mut self, gamma0: f64) -> Result<OuterTrial, HinfError> {
        self.solves += 1;
        let solution = solve_lmi(self.spec, gamma0, self.opts)?;
        let certified = match solution.gains {
            Some(gains) => certify(self.spec, &gains).map(|cert| (gains, cert)),
            None => Err(status_error(solution.status, gamma0)),
        };
        let mut trial = OuterTrial {
            gamma0,
            gamma_full: f64::INFINITY,
            design: None,
        };
        match certified {
            Ok((gains, mut cert)) => {
                trial.gamma_full = cert.gamma_full;
                if cert.meets_target() {
                    cert.gamma_lmi = Some(gamma0);
                    cert.solver_status = Some(solution.status.to_string());
                    cert.tau = Some(solution.tau);
                    trial.design = Some((gains, cert));
                } else {
                    self.best_failed = self.best_failed.min(cert.gamma_full);
                }
            }
            Err(error) => {
                if self.solves == 1 {
                    self.first_error = Some(error);
                }
            }
        }
        Ok(trial)
    }

    fn close_enough(&self, trial: &OuterTrial) -> bool {
        trial.gamma_full >= self.spec.gamma * (1.0 - self.opts.outer_rtol)
    }

    fn failure(self) -> HinfError {
        if self.best_failed.is_finite() {
            HinfError::CertificationFailed {
                achieved: self.best_failed,
                target: self.spec.gamma,
            }
        } else {
            self.first_error.unwrap_or_else(|| {
                HinfError::Solver("no SDP solve attempted (max_outer = 0)".into())
            })
        }
    }
}

/// Certified H∞ design of F1, F2 (docs/model.md):
///
/// 1. Validate the specification; `Undetectable` if σmin(A) ≤ 1e-9‖A‖ (A = 0 included), `GammaBelowBound` if
///    γ ≤ σmax(Q̄₂₂^{1/2}A⁻¹).
/// 2. Solve the LMI at γ₀ = γ ([`solve_lmi`]) and certify the gains ([`certify`]). The LMI bounds
///    only the R̄ = 0 norm, so γ_full may exceed γ.
/// 3. Outer loop on γ₀ ∈ (bound, γ]. γ_full(γ₀) is **not monotone**: lowering γ₀ first lowers γ_full, but
///    near the bound the gains blow up and the R̄ term makes γ_full grow again (a = 1, R̄ = 0.1I: minimum
///    ≈ 1.16 near γ₀ ≈ 1.1). So the loop first searches (golden section on γ_full(γ₀), failed solves
///    counting as +∞) for a certified γ₀, then bisects between it and the nearest failing γ₀ above it,
///    keeping the largest certified γ₀ (smallest gains). It stops once γ(1 − outer_rtol) ≤ γ_full ≤ γ or
///    after `max_outer` SDP solves in total.
/// 4. Success is decided by the certificate alone (Hurwitz, Riccati solved, γ_full ≤ γ), never by the solver
///    status. Failure returns `CertificationFailed` with the smallest γ_full seen when some gains were
///    certified but missed the target; otherwise the error of the solve at γ₀ = γ: `Infeasible` (returned at
///    once, since the LMI's feasible set only shrinks as γ₀ decreases) only for a certificate of primal
///    infeasibility, `Solver` for a numerical failure (see [`classify_status`]), or the certificate's own
///    error.
#[cfg(feature = "sdp")]
pub fn synthesize(
    spec: &HinfSpec,
    opts: &SdpOptions,
) -> Result<(ObserverGains, Certificate), HinfError> {
    validate_spec(spec)?;
    check_detectable(&spec.a)?;
    let bound = gamma_lower_bound(spec)?;
    let target = spec.gamma;
    if target <= bound {
        return Err(HinfError::GammaBelowBound {
            gamma: target,
            bound,
        });
    }
    if !(opts.outer_rtol.is_finite() && opts.outer_rtol >= 0.0) {
        return Err(HinfError::InvalidInput(format!(
            "outer_rtol must be ≥ 0, got {}",
            opts.outer_rtol
        )));
    }
    let mut outer = OuterLoop {
        spec,
        opts,
        solves: 0,
        best_failed: f64::INFINITY,
        first_error: None,
    };
    let finish = |outer: &OuterLoop, (gains, mut cert): (ObserverGains, Certificate)| {
        cert.outer_iterations = outer.solves;
        (gains, cert)
    };
    if !outer.budget_left() {
        return Err(outer.failure());
    }

    // Phase 1: γ₀ = γ.
    let first = outer.trial(target)?;
    if let Some(design) = first.design {
        return Ok(finish(&outer, design));
    }
    // The LMI's feasible set grows with γ₀, so a certified infeasibility at γ₀ = γ holds for every
    // γ₀ < γ too: searching lower is pointless.
    if matches!(outer.first_error, Some(HinfError::Infeasible { .. })) {
        return Err(outer.failure());
    }

    // Phase 2: golden-section search on γ_full(γ₀) over (bound, γ) until a certified γ₀ appears.
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (bound, target);
    let mut upper: Option<OuterTrial> = None; // trial at x2 (the larger interior point)
    let mut lower: Option<OuterTrial> = None; // trial at x1
    // `found` is the first certified trial, `fail_above` the nearest failing γ₀ above it.
    let (found, fail_above) = loop {
        if !outer.budget_left() {
            return Err(outer.failure());
        }
        let x2_trial = match upper.take() {
            Some(t) => t,
            None => outer.trial(lo + ratio * (hi - lo))?,
        };
        if x2_trial.design.is_some() {
            break (x2_trial, hi);
        }
        if !outer.budget_left() {
            return Err(outer.failure());
        }
        let x1_trial = match lower.take() {
            Some(t) => t,
            None => outer.trial(hi - ratio * (hi - lo))?,
        };
        if x1_trial.design.is_some() {
            break (x1_trial, x2_trial.gamma0);
        }
        if x1_trial.gamma_full < x2_trial.gamma_full {
            // Minimum in (lo, x2): the old x1 becomes the new x2.
            hi = x2_trial.gamma0;
            upper = Some(x1_trial);
        } else {
            // Minimum in (x1, hi) (also when both failed: near the bound the SDP is hardest).
            lo = x1_trial.gamma0;
            lower = Some(x2_trial);
        }
        if hi - lo <= 1e-12 * target {
            return Err(outer.failure());
        }
    };

    // Phase 3: bisection between the certified γ₀ and the nearest failing γ₀ above it.
    let mut best = found;
    let mut fail_above = fail_above;
    while !outer.close_enough(&best)
        && outer.budget_left()
        && fail_above - best.gamma0 > 1e-12 * target
    {
        let trial = outer.trial(0.5 * (best.gamma0 + fail_above))?;
        if trial.design.is_some() {
            best = trial;
        } else {
            fail_above = trial.gamma0;
        }
    }
    let design = best
        .design
        .take()
        .ok_or_else(|| HinfError::Solver("internal: certified trial without design".into()))?;
    Ok(finish(&outer, design))
}

// ---------------------------------------------------------------------------------------------------------
// Planar observer design: (A, γ, r) → (F1, F2, certificate)
// ---------------------------------------------------------------------------------------------------------

/// A caller-supplied parameter of [`design_observer`], so that a front end can name it its own way (a
/// command-line flag `--gamma`, a scenario field `observer.design_gamma`, a Python argument `gamma`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DesignParam {
    /// The observer model matrix A (2×2).
    A,
    /// The target L2 gain γ.
    Gamma,
    /// The input-penalty scale r of $\bar R = r I_4$.
    R,
}

impl DesignParam {
    /// The argument name of [`design_observer`]: `"a"`, `"gamma"` or `"r"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::A => "a",
            Self::Gamma => "gamma",
            Self::R => "r",
        }
    }
}

impl std::fmt::Display for DesignParam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why [`design_observer`] produced no gains.
///
/// The variants separate what the caller did wrong ([`InvalidParameter`](Self::InvalidParameter),
/// [`Undetectable`](Self::Undetectable), [`GammaBelowBound`](Self::GammaBelowBound)), what is
/// mathematically impossible ([`Infeasible`](Self::Infeasible), a certificate of primal infeasibility
/// of the LMI), what was tried and missed ([`TargetNotReached`](Self::TargetNotReached)) and what went
/// wrong numerically ([`Numerical`](Self::Numerical): a solver stall, an iteration cap, a failed
/// certificate computation), which is never reported as an infeasibility.
///
/// The message of an error that blames a parameter ([`DesignError::param`]) starts with that
/// parameter's name and a colon: `gamma: …` in [`Display`](std::fmt::Display), or any other name
/// through [`DesignError::message_with`].
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DesignError {
    /// A parameter is out of its domain (non-finite, non-positive).
    InvalidParameter {
        /// Which parameter.
        param: DesignParam,
        /// What a valid value looks like.
        expected: &'static str,
        /// The value given.
        found: String,
    },
    /// A is singular, so the design pair $(\bar A, \bar C)$ is not detectable and no H∞ gains exist
    /// (the paper's single integrators, A = 0, are this case).
    Undetectable {
        /// Smallest singular value of A.
        sigma_min_a: f64,
    },
    /// γ is at or below the bound $\sigma_{\max}(A^{-1})$ that no gains can beat (the DC gain from
    /// $d_1$ to $\tilde\delta$ is $A^{-1}$ for every stabilising F1, F2).
    GammaBelowBound {
        /// Requested γ.
        gamma: f64,
        /// The bound $\sigma_{\max}(\bar Q_{22}^{1/2} A^{-1})$ with $\bar Q = I$.
        bound: f64,
    },
    /// The solver certified that the LMI at γ₀ = γ has no solution, so (up to the strictness margin ε)
    /// no gains reach γ even without the R̄ term.
    Infeasible {
        /// The level of the infeasible LMI (the target γ).
        gamma_lmi: f64,
        /// Clarabel's status (`PrimalInfeasible` or `AlmostPrimalInfeasible`).
        status: String,
    },
    /// Gains were found and certified, but the best certified γ (R̄ term included) exceeds the target.
    TargetNotReached {
        /// Smallest certified γ_full seen by the outer loop.
        achieved: f64,
        /// Target γ.
        target: f64,
    },
    /// A numerical failure: the SDP solver stopped without a solution and without an infeasibility
    /// certificate, or the certificate could not be computed. This says nothing about feasibility.
    Numerical(#[source] HinfError),
}

impl DesignError {
    /// The message, with the blamed parameter (if any) named by `name`, e.g.
    /// `|p| format!("--{}", p.name())` for a command line or `|p| format!("observer.design_{}", p.name())`
    /// for a scenario file. [`Display`](std::fmt::Display) uses [`DesignParam::name`].
    pub fn message_with(&self, name: impl Fn(DesignParam) -> String) -> String {
        let prefix = self
            .param()
            .map_or_else(String::new, |p| format!("{}: ", name(p)));
        let body = match self {
            Self::InvalidParameter {
                expected, found, ..
            } => format!("expected {expected}, found {found}"),
            Self::Undetectable { sigma_min_a } => format!(
                "A is singular (σmin(A) = {sigma_min_a:e}), so the design pair (Ā, C̄) is not detectable: \
                 the closed loop [A − F2, −A; F1, 0] keeps an eigenvalue at 0 for every F1, F2 and no H∞ \
                 observer gains exist (the paper's single integrators, A = 0, are this case); use a \
                 nonsingular observer model A"
            ),
            Self::GammaBelowBound { gamma, bound } => format!(
                "the target γ = {gamma} is at or below the lower bound σmax(A⁻¹) = {bound} that no gains \
                 can beat; choose γ > {bound}"
            ),
            Self::Infeasible { gamma_lmi, status } => format!(
                "the H∞ LMI at γ₀ = {gamma_lmi} is infeasible (solver status {status}): no gains reach γ"
            ),
            Self::TargetNotReached { achieved, target } => format!(
                "no certified design meets the target: best certified γ = {achieved}, target γ = \
                 {target} (the R̄ term keeps the achievable γ above the lower bound; raise γ or lower r)"
            ),
            Self::Numerical(error) => format!("numerical failure of the H∞ design: {error}"),
        };
        prefix + &body
    }

    /// The parameter to blame, when one is: the parameter of
    /// [`InvalidParameter`](Self::InvalidParameter), [`DesignParam::A`] for
    /// [`Undetectable`](Self::Undetectable), [`DesignParam::Gamma`] for
    /// [`GammaBelowBound`](Self::GammaBelowBound) and [`TargetNotReached`](Self::TargetNotReached).
    pub fn param(&self) -> Option<DesignParam> {
        match self {
            Self::InvalidParameter { param, .. } => Some(*param),
            Self::Undetectable { .. } => Some(DesignParam::A),
            Self::GammaBelowBound { .. } | Self::TargetNotReached { .. } => {
                Some(DesignParam::Gamma)
            }
            Self::Infeasible { .. } | Self::Numerical(_) => None,
        }
    }

    /// Maps an error of the general H∞ layer; `Undetectable`, `GammaBelowBound`, `Infeasible` and
    /// `CertificationFailed` keep their meaning, everything else is numerical (the planar parameters
    /// are validated before the general layer sees them).
    #[cfg(feature = "sdp")]
    fn from_hinf(error: HinfError) -> Self {
        match error {
            HinfError::Undetectable { sigma_min_a } => Self::Undetectable { sigma_min_a },
            HinfError::GammaBelowBound { gamma, bound } => Self::GammaBelowBound { gamma, bound },
            HinfError::Infeasible { gamma_lmi, status } => Self::Infeasible { gamma_lmi, status },
            HinfError::CertificationFailed { achieved, target } => {
                Self::TargetNotReached { achieved, target }
            }
            other => Self::Numerical(other),
        }
    }
}

impl std::fmt::Display for DesignError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message_with(|p| p.name().to_string()))
    }
}

/// A certified planar observer design (the result of [`design_observer`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ObserverDesign {
    /// The observer model A the design is for.
    pub a: Matrix2<f64>,
    /// The input-penalty scale r, $\bar R = r I_4$.
    pub r: f64,
    /// Fault-estimate gain F1 ($\dot{\hat\delta}_i = -F_1 \tilde e_i$).
    pub f1: Matrix2<f64>,
    /// Output-error gain F2 ($\dot{\bar p}_i = \bar u_i + (F_1 + F_2)\tilde e_i$).
    pub f2: Matrix2<f64>,
    /// The certificate that decided success; `certificate.gamma_full` ≤ `certificate.gamma_target`.
    pub certificate: Certificate,
    /// The bound $\sigma_{\max}(A^{-1})$ below which no gains exist.
    pub gamma_lower_bound: f64,
}

/// Checks the planar design parameters: A finite, γ and r finite and positive.
#[cfg(feature = "sdp")]
fn validate_design_params(a: &Matrix2<f64>, gamma: f64, r: f64) -> Result<(), DesignError> {
    if !a.iter().all(|x| x.is_finite()) {
        return Err(DesignError::InvalidParameter {
            param: DesignParam::A,
            expected: "a 2×2 matrix with finite entries",
            found: format!(
                "[[{}, {}], [{}, {}]]",
                a[(0, 0)],
                a[(0, 1)],
                a[(1, 0)],
                a[(1, 1)]
            ),
        });
    }
    if !(gamma.is_finite() && gamma > 0.0) {
        return Err(DesignError::InvalidParameter {
            param: DesignParam::Gamma,
            expected: "a finite number > 0",
            found: gamma.to_string(),
        });
    }
    if !(r.is_finite() && r > 0.0) {
        return Err(DesignError::InvalidParameter {
            param: DesignParam::R,
            expected: "a finite number > 0 (Lemma 1 needs R̄ = r·I ≻ 0)",
            found: r.to_string(),
        });
    }
    Ok(())
}

/// Certified H∞ design of the planar observer gains for the model A, the target γ and the input
/// penalty $\bar R = r I_4$ (state weight $\bar Q = I_4$), with the default [`SdpOptions`].
///
/// The gains make the closed loop $A_{cl} = \begin{bmatrix} A - F_2 & -A \cr F_1 & 0 \end{bmatrix}$ of
/// the estimation errors $x = (\tilde e, \tilde\delta)$ Hurwitz with the L2 gain of Definition 1 of the
/// paper, R̄ term included,
///
/// $$\gamma_{\text{full}} = \big\lVert \begin{bmatrix} \bar Q^{1/2} \cr -\bar R^{1/2} \bar K \bar C \end{bmatrix} (sI - A_{cl})^{-1} \big\rVert_\infty \le \gamma, \qquad \bar K = \begin{bmatrix} F_2 \cr -F_1 \end{bmatrix},$$
///
/// certified by [`certify`] (Lemma 1), never by the solver status alone. This is [`synthesize`] on
/// [`HinfSpec::planar`] with typed errors; see [`DesignError`] for the refusals.
///
/// ```
/// use fov_core::hinf::{DesignError, DesignParam, design_observer};
/// use nalgebra::Matrix2;
///
/// // The reference design: A = I, γ = 2, R̄ = 0.1·I gives isotropic gains.
/// let d = design_observer(&Matrix2::identity(), 2.0, 0.1).unwrap();
/// assert!((d.f1[(0, 0)] - 1.56298).abs() < 1e-4 && (d.f1[(1, 1)] - 1.56298).abs() < 1e-4);
/// assert!((d.f2[(0, 0)] - 3.22459).abs() < 1e-4 && d.f2[(0, 1)].abs() < 1e-5);
/// assert!((d.certificate.gamma_full - 1.925787).abs() < 1e-4);
/// assert!((d.gamma_lower_bound - 1.0).abs() < 1e-12);
///
/// // The paper's single integrators (A = 0) have no H∞ observer gains.
/// let err = design_observer(&Matrix2::zeros(), 2.0, 0.1).unwrap_err();
/// assert!(matches!(err, DesignError::Undetectable { .. }));
///
/// // A refused parameter is named, so a front end can print it as `--gamma` or `observer.design_gamma`.
/// let err = design_observer(&Matrix2::identity(), -1.0, 0.1).unwrap_err();
/// assert_eq!(err.param(), Some(DesignParam::Gamma));
/// ```
#[cfg(feature = "sdp")]
pub fn design_observer(
    a: &Matrix2<f64>,
    gamma: f64,
    r: f64,
) -> Result<ObserverDesign, DesignError> {
    design_observer_with(a, gamma, r, &SdpOptions::default())
}

/// [`design_observer`] with explicit solver options.
#[cfg(feature = "sdp")]
pub fn design_observer_with(
    a: &Matrix2<f64>,
    gamma: f64,
    r: f64,
    opts: &SdpOptions,
) -> Result<ObserverDesign, DesignError> {
    validate_design_params(a, gamma, r)?;
    let spec = HinfSpec::planar(*a, gamma)
        .with_weights(DMatrix::identity(4, 4), DMatrix::identity(4, 4) * r);
    let gamma_lower_bound = gamma_lower_bound(&spec).map_err(DesignError::from_hinf)?;
    let (gains, certificate) = synthesize(&spec, opts).map_err(DesignError::from_hinf)?;
    let (f1, f2) = gains.to_matrix2().ok_or_else(|| {
        DesignError::Numerical(HinfError::Dimension(
            "internal: the planar design did not return 2×2 gains".into(),
        ))
    })?;
    Ok(ObserverDesign {
        a: *a,
        r,
        f1,
        f2,
        certificate,
        gamma_lower_bound,
    })
}

// ---------------------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar_spec(a: f64, gamma: f64) -> HinfSpec {
        HinfSpec::new(DMatrix::from_element(1, 1, a), gamma)
    }

    fn scalar_gains(f1: f64, f2: f64) -> ObserverGains {
        ObserverGains {
            f1: DMatrix::from_element(1, 1, f1),
            f2: DMatrix::from_element(1, 1, f2),
        }
    }

    /// Deterministic pseudo-random symmetric matrix (no rand dependency).
    fn pseudo_random_symmetric(d: usize, seed: u64) -> DMatrix<f64> {
        let mut state = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let m = DMatrix::from_fn(d, d, |_, _| next());
        (&m + m.transpose()) * 0.5
    }

    #[test]
    fn svec_round_trip_and_inner_product() {
        for d in 2..=7 {
            let x = pseudo_random_symmetric(d, d as u64);
            let y = pseudo_random_symmetric(d, 100 + d as u64);
            let sx = svec(&x).unwrap();
            let sy = svec(&y).unwrap();
            assert_eq!(sx.len(), d * (d + 1) / 2);
            assert!(
                (smat(sx.as_slice()).unwrap() - &x).amax() < 1e-15,
                "round trip d = {d}"
            );
            let trace = (&x * &y).trace();
            assert!((sx.dot(&sy) - trace).abs() < 1e-12, "inner product d = {d}");
        }
    }

    #[test]
    fn svec_order_is_clarabel_upper_triangle() {
        // (0,0), (0,1), (1,1), (0,2), (1,2), (2,2); diagonal j at j(j+3)/2.
        let x = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 4.0, 2.0, 3.0, 5.0, 4.0, 5.0, 6.0]);
        let s = svec(&x).unwrap();
        let r2 = std::f64::consts::SQRT_2;
        let expected = [1.0, 2.0 * r2, 3.0, 4.0 * r2, 5.0 * r2, 6.0];
        for (k, e) in expected.iter().enumerate() {
            assert!((s[k] - e).abs() < 1e-15, "entry {k}");
        }
        for j in 0..3 {
            assert_eq!(s[j * (j + 3) / 2], x[(j, j)]);
        }
        assert!(matches!(smat(&[1.0, 2.0]), Err(HinfError::Dimension(_))));
        assert!(matches!(
            svec(&DMatrix::zeros(2, 3)),
            Err(HinfError::Dimension(_))
        ));
    }

    #[test]
    fn scalar_hurwitz_rule_matches_eigenvalues() {
        let values = [-2.0, -1.0, -0.3, 0.0, 0.4, 1.0, 2.5];
        for &a in &values {
            for &f1 in &values {
                for &f2 in &values {
                    let acl = closed_loop(&DMatrix::from_element(1, 1, a), &scalar_gains(f1, f2))
                        .unwrap();
                    let hurwitz = is_hurwitz(&acl).unwrap();
                    let rule = f2 > a && a * f1 > 0.0;
                    assert_eq!(hurwitz, rule, "a = {a}, f1 = {f1}, f2 = {f2}");
                }
            }
        }
    }

    #[test]
    fn singular_a_keeps_a_zero_eigenvalue() {
        let gains = ObserverGains {
            f1: DMatrix::from_row_slice(2, 2, &[3.0, 1.0, -1.0, 2.0]),
            f2: DMatrix::from_row_slice(2, 2, &[5.0, 0.0, 1.0, 4.0]),
        };
        let acl = closed_loop(&DMatrix::zeros(2, 2), &gains).unwrap();
        let zeros = eigenvalues(&acl)
            .unwrap()
            .iter()
            .filter(|z| z.norm() < 1e-12)
            .count();
        assert_eq!(zeros, 2);
        let spec = HinfSpec::isotropic(0.0, 2.0);
        assert_eq!(certify(&spec, &gains), Err(HinfError::NotHurwitz));
        assert!(matches!(
            gamma_lower_bound(&spec),
            Err(HinfError::Undetectable { .. })
        ));
    }

    #[test]
    fn hinf_norm_closed_forms() {
        // 1/(s + 1): norm 1 (at ω = 0).
        let one = |x: f64| DMatrix::from_element(1, 1, x);
        let g = hinf_norm(&one(-1.0), &one(1.0), &one(1.0), 1e-10).unwrap();
        assert!((g - 1.0).abs() < 1e-8, "{g}");
        // ω0²/(s² + 2ζω0 s + ω0²) with ζ = 0.1: peak 1/(2ζ√(1−ζ²)) at ω0√(1−2ζ²).
        let (w0, z) = (3.0_f64, 0.1_f64);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w0 * w0, -2.0 * z * w0]);
        let b = DMatrix::from_column_slice(2, 1, &[0.0, w0 * w0]);
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let g = hinf_norm(&a, &b, &c, 1e-10).unwrap();
        let exact = 1.0 / (2.0 * z * (1.0 - z * z).sqrt());
        assert!((g - exact).abs() < 1e-7 * exact, "{g} vs {exact}");
        // Unstable system refused.
        assert_eq!(
            hinf_norm(&one(1.0), &one(1.0), &one(1.0), 1e-10),
            Err(HinfError::NotHurwitz)
        );
    }

    #[test]
    fn riccati_sign_method_solves_scalar_are() {
        // 2a·x + r·x² + q = 0 with a = −1, r = 0.25, q = 1; the stabilising root has a + r·x < 0.
        let (a, r, q) = (-1.0_f64, 0.25_f64, 1.0_f64);
        let x = stabilizing_riccati(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, r),
            &DMatrix::from_element(1, 1, q),
        )
        .unwrap()[(0, 0)];
        let exact = (-2.0 * a - (4.0 * a * a - 4.0 * r * q).sqrt()) / (2.0 * r);
        assert!((x - exact).abs() < 1e-12, "{x} vs {exact}");
        assert!(a + r * x < 0.0);
    }

    #[test]
    fn lower_bound_values() {
        let b =
            gamma_lower_bound(&HinfSpec::planar(Matrix2::new(1.0, 2.0, 0.0, 3.0), 2.0)).unwrap();
        // σmax(A⁻¹) for A = [[1,2],[0,3]].
        let exact = singular_values(
            &DMatrix::from_row_slice(2, 2, &[1.0, -2.0 / 3.0, 0.0, 1.0 / 3.0]),
            "A⁻¹",
        )
        .unwrap()
        .max();
        assert!((b - exact).abs() < 1e-12);
        assert!((b - 1.21676).abs() < 1e-5, "{b}");
        let b = gamma_lower_bound(&scalar_spec(1e-3, 2000.0)).unwrap();
        assert!((b - 1000.0).abs() < 1e-9);
    }

    #[test]
    fn pole_placement_gains() {
        let g = pole_placement_isotropic(1.0, 1.25, 0.89).unwrap();
        assert!((g.f1[(0, 0)] - 1.5625).abs() < 1e-15);
        assert!((g.f2[(0, 0)] - 3.225).abs() < 1e-12);
        assert_eq!(g.f1[(0, 1)], 0.0);
        let acl = closed_loop(&DMatrix::identity(2, 2), &g).unwrap();
        assert!(max_real_part(&eigenvalues(&acl).unwrap()) < 0.0);
        // Negative a: f1 < 0 as the Hurwitz rule requires.
        let g = pole_placement_isotropic(-1.0, 1.0, 0.7).unwrap();
        assert!(g.f1[(0, 0)] < 0.0);
        let cert = certify(&HinfSpec::isotropic(-1.0, 2.0), &g).unwrap();
        assert!(cert.closed_loop_eigs.iter().all(|z| z.re < 0.0));
        assert!(matches!(
            pole_placement_isotropic(0.0, 1.0, 1.0),
            Err(HinfError::Undetectable { .. })
        ));
        assert!(matches!(
            pole_placement_isotropic(1.0, -1.0, 1.0),
            Err(HinfError::InvalidInput(_))
        ));
    }

    #[test]
    fn certificate_reference_values_a1() {
        // Gains of the LMI design a = 1, γ₀ = 2 (reference values to 8 digits).
        let cert = certify(
            &scalar_spec(1.0, 2.0),
            &scalar_gains(1.56298093, 3.22458842),
        )
        .unwrap();
        assert!(
            (cert.gamma_full - 1.9257871).abs() < 1e-6,
            "{}",
            cert.gamma_full
        );
        assert!(
            (cert.gamma_no_r - 1.819756).abs() < 1e-5,
            "{}",
            cert.gamma_no_r
        );
        let p_ref = [[2.0458, 1.6003], [1.6003, 2.3699]];
        let m_ref = [[-1.7233, -1.6003], [-1.7566, -2.3699]];
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    (cert.p[(i, j)] - p_ref[i][j]).abs() < 1e-3,
                    "P{i}{j} = {}",
                    cert.p[(i, j)]
                );
                assert!(
                    (cert.m[(i, j)] - m_ref[i][j]).abs() < 1e-3,
                    "M{i}{j} = {}",
                    cert.m[(i, j)]
                );
            }
        }
        assert!((cert.p_min_eig - 0.599).abs() < 1e-3, "{}", cert.p_min_eig);
        assert!(cert.residual_gain_eq < 1e-8 && cert.residual_riccati < 1e-8);
        assert!(cert.meets_target());
    }

    #[test]
    fn invalid_specs_are_refused() {
        let mut spec = HinfSpec::isotropic(1.0, 2.0);
        spec.q[(0, 0)] = -1.0;
        assert_eq!(gamma_lower_bound(&spec), Err(HinfError::QNotPsd));
        let mut spec = HinfSpec::isotropic(1.0, 2.0);
        spec.r[(1, 1)] = 0.0;
        assert_eq!(gamma_lower_bound(&spec), Err(HinfError::RNotPd));
        let mut spec = HinfSpec::isotropic(1.0, 2.0);
        spec.q[(0, 1)] = 0.5;
        assert_eq!(gamma_lower_bound(&spec), Err(HinfError::NotSymmetric("Q̄")));
        let spec = HinfSpec::new(DMatrix::zeros(2, 3), 2.0);
        assert!(matches!(
            gamma_lower_bound(&spec),
            Err(HinfError::Dimension(_))
        ));
        let spec = HinfSpec::isotropic(f64::NAN, 2.0);
        assert!(matches!(
            gamma_lower_bound(&spec),
            Err(HinfError::InvalidInput(_))
        ));
        let gains = scalar_gains(1.0, 2.0);
        assert!(matches!(
            certify(&HinfSpec::isotropic(1.0, 2.0), &gains),
            Err(HinfError::Dimension(_))
        ));
    }

    #[test]
    fn undetectable_message_explains_the_a_zero_case() {
        let msg = HinfError::Undetectable { sigma_min_a: 0.0 }.to_string();
        assert!(
            msg.contains("not detectable")
                && msg.contains("A = 0")
                && msg.contains("single integrators")
        );
    }

    #[cfg(feature = "sdp")]
    mod sdp {
        use super::*;

        fn assert_close(x: f64, y: f64, tol: f64, what: &str) {
            assert!((x - y).abs() <= tol, "{what}: {x} vs {y}");
        }

        #[test]
        fn scalar_a1_gamma2_golden() {
            let (gains, cert) = synthesize(&scalar_spec(1.0, 2.0), &SdpOptions::default()).unwrap();
            assert_close(gains.f1[(0, 0)], 1.56298, 1e-4, "f1");
            assert_close(gains.f2[(0, 0)], 3.22459, 1e-4, "f2");
            assert_close(cert.gamma_full, 1.925787, 1e-4, "γ_full");
            assert_close(cert.gamma_no_r, 1.819756, 1e-4, "γ (R̄ = 0)");
            assert_close(cert.tau.unwrap(), 4.5485, 1e-3, "τ");
            assert_eq!(cert.gamma_lmi, Some(2.0));
            assert_eq!(cert.outer_iterations, 1);
            assert!(cert.residual_gain_eq < 1e-8 && cert.residual_riccati < 1e-8);
            assert!(cert.p_min_eig > 0.0);
        }

        #[test]
        fn isotropic_a_identity_gives_diagonal_gains() {
            let (gains, cert) =
                synthesize(&HinfSpec::isotropic(1.0, 2.0), &SdpOptions::default()).unwrap();
            let (f1, f2) = gains.to_matrix2().unwrap();
            for i in 0..2 {
                assert_close(f1[(i, i)], 1.56298, 1e-4, "F1 diagonal");
                assert_close(f2[(i, i)], 3.22459, 1e-4, "F2 diagonal");
            }
            assert!(
                f1[(0, 1)].abs() < 1e-5
                    && f1[(1, 0)].abs() < 1e-5
                    && f2[(0, 1)].abs() < 1e-5
                    && f2[(1, 0)].abs() < 1e-5
            );
            assert_close(cert.gamma_full, 1.925787, 1e-4, "γ_full");
            assert!(cert.residual_gain_eq < 1e-8 && cert.residual_riccati < 1e-8);
        }

        #[test]
        fn a_zero_is_undetectable_and_raw_lmi_infeasible() {
            let spec = HinfSpec::isotropic(0.0, 2.0);
            assert!(matches!(
                synthesize(&spec, &SdpOptions::default()),
                Err(HinfError::Undetectable { .. })
            ));
            let raw = solve_lmi(&scalar_spec(0.0, 2.0), 2.0, &SdpOptions::default()).unwrap();
            assert_eq!(raw.status, SolverStatus::PrimalInfeasible);
            assert!(raw.gains.is_none());
            assert!(matches!(
                status_error(raw.status, 2.0),
                HinfError::Infeasible { gamma_lmi, .. } if gamma_lmi == 2.0
            ));
            let raw = solve_lmi(&spec, 2.0, &SdpOptions::default()).unwrap();
            assert_eq!(
                classify_status(raw.status),
                StatusClass::PrimalInfeasible {
                    reduced_accuracy: false
                }
            );
            assert!(raw.gains.is_none());
        }

        #[test]
        fn status_classes() {
            use SolverStatus as S;
            let solved = |reduced_accuracy| StatusClass::Solved { reduced_accuracy };
            let infeasible = |reduced_accuracy| StatusClass::PrimalInfeasible { reduced_accuracy };
            let table = [
                (S::Solved, solved(false)),
                (S::AlmostSolved, solved(true)),
                (S::PrimalInfeasible, infeasible(false)),
                (S::AlmostPrimalInfeasible, infeasible(true)),
                (S::DualInfeasible, StatusClass::Failed),
                (S::AlmostDualInfeasible, StatusClass::Failed),
                (S::NumericalError, StatusClass::Failed),
                (S::InsufficientProgress, StatusClass::Failed),
                (S::MaxIterations, StatusClass::Failed),
                (S::MaxTime, StatusClass::Failed),
                (S::CallbackTerminated, StatusClass::Failed),
                (S::Unsolved, StatusClass::Failed),
            ];
            for (status, class) in table {
                assert_eq!(classify_status(status), class, "{status}");
            }
            // Only an infeasibility certificate is reported as infeasible; a numerical failure is not.
            for status in [S::PrimalInfeasible, S::AlmostPrimalInfeasible] {
                assert!(matches!(
                    status_error(status, 1.5),
                    HinfError::Infeasible { gamma_lmi, status: ref name }
                        if gamma_lmi == 1.5 && *name == status.to_string()
                ));
            }
            for status in [
                S::NumericalError,
                S::InsufficientProgress,
                S::MaxIterations,
                S::DualInfeasible,
                S::AlmostDualInfeasible,
            ] {
                match status_error(status, 1.5) {
                    HinfError::Solver(msg) => {
                        assert!(
                            msg.contains(&status.to_string())
                                && msg.contains("no infeasibility certificate"),
                            "{msg}"
                        )
                    }
                    other => panic!("{status} mapped to {other:?}"),
                }
                let design = DesignError::from_hinf(status_error(status, 1.5));
                assert!(matches!(
                    design,
                    DesignError::Numerical(HinfError::Solver(_))
                ));
                assert!(
                    design.to_string().starts_with("numerical failure"),
                    "{design}"
                );
            }
        }

        #[test]
        fn iteration_cap_is_a_numerical_failure_not_an_infeasibility() {
            let opts = SdpOptions {
                max_iter: 2,
                ..SdpOptions::default()
            };
            let raw = solve_lmi(&scalar_spec(1.0, 2.0), 2.0, &opts).unwrap();
            assert_eq!(raw.status, SolverStatus::MaxIterations);
            assert!(raw.gains.is_none());
            match synthesize(&scalar_spec(1.0, 2.0), &opts) {
                Err(HinfError::Solver(msg)) => assert!(msg.contains("MaxIterations"), "{msg}"),
                other => panic!("expected a solver failure, got {other:?}"),
            }
            match design_observer_with(&Matrix2::identity(), 2.0, 0.1, &opts) {
                Err(e @ DesignError::Numerical(_)) => {
                    assert_eq!(e.param(), None);
                    assert!(e.to_string().contains("MaxIterations"), "{e}");
                }
                other => panic!("expected DesignError::Numerical, got {other:?}"),
            }
        }

        #[test]
        fn design_observer_reference_design() {
            let d = design_observer(&Matrix2::identity(), 2.0, 0.1).unwrap();
            let (f1, f2) = (1.56298, 3.22459);
            assert!((d.f1 - Matrix2::identity() * f1).amax() < 1e-4, "{}", d.f1);
            assert!((d.f2 - Matrix2::identity() * f2).amax() < 1e-4, "{}", d.f2);
            let c = &d.certificate;
            assert_close(c.gamma_full, 1.925787, 1e-4, "γ_full");
            assert!(c.meets_target() && c.gamma_target == 2.0);
            assert_eq!(c.gamma_lmi, Some(2.0));
            assert_eq!(c.solver_status.as_deref(), Some("Solved"));
            assert_close(d.gamma_lower_bound, 1.0, 1e-12, "bound");
            assert_eq!((d.a, d.r), (Matrix2::identity(), 0.1));
            // The gains are those of the general layer.
            let spec = HinfSpec::planar(Matrix2::identity(), 2.0);
            let (gains, _) = synthesize(&spec, &SdpOptions::default()).unwrap();
            assert_eq!(gains.to_matrix2(), Some((d.f1, d.f2)));
        }

        #[test]
        fn design_observer_refusals_name_the_parameter() {
            let id = Matrix2::identity();
            for a in [Matrix2::zeros(), Matrix2::new(1.0, 2.0, 2.0, 4.0)] {
                let e = design_observer(&a, 2.0, 0.1).unwrap_err();
                assert!(
                    matches!(e, DesignError::Undetectable { sigma_min_a } if sigma_min_a < 1e-9),
                    "{e:?}"
                );
                assert_eq!(e.param(), Some(DesignParam::A));
                assert!(e.to_string().contains("not detectable"), "{e}");
            }
            let e = design_observer(&Matrix2::new(1.0, f64::NAN, 0.0, 1.0), 2.0, 0.1).unwrap_err();
            assert!(
                matches!(
                    e,
                    DesignError::InvalidParameter {
                        param: DesignParam::A,
                        ..
                    }
                ),
                "{e:?}"
            );
            for gamma in [0.0, -1.0, f64::NAN, f64::INFINITY] {
                match design_observer(&id, gamma, 0.1) {
                    Err(DesignError::InvalidParameter {
                        param: DesignParam::Gamma,
                        expected,
                        found,
                    }) => {
                        assert_eq!(expected, "a finite number > 0");
                        assert_eq!(found, gamma.to_string());
                    }
                    other => panic!("γ = {gamma}: {other:?}"),
                }
            }
            for r in [0.0, -0.1, f64::NAN] {
                let e = design_observer(&id, 2.0, r).unwrap_err();
                assert_eq!(e.param(), Some(DesignParam::R), "{e:?}");
                assert!(
                    e.to_string().starts_with("r: expected a finite number > 0"),
                    "{e}"
                );
            }
            // γ at the bound σmax(A⁻¹) = 1/3 for A = 3I.
            match design_observer(&(id * 3.0), 1.0 / 3.0, 0.1) {
                Err(e @ DesignError::GammaBelowBound { .. }) => {
                    assert_eq!(e.param(), Some(DesignParam::Gamma));
                    let DesignError::GammaBelowBound { bound, .. } = e else {
                        unreachable!()
                    };
                    assert_close(bound, 1.0 / 3.0, 1e-12, "bound");
                }
                other => panic!("expected GammaBelowBound, got {other:?}"),
            }
            // Above the bound but below what the R̄ term allows (see outer_loop_handles_non_monotone_gamma_full).
            match design_observer(&id, 1.1, 0.1) {
                Err(e @ DesignError::TargetNotReached { achieved, target }) => {
                    assert!(achieved > 1.1 && target == 1.1, "{e}");
                    assert_eq!(e.param(), Some(DesignParam::Gamma));
                }
                other => panic!("expected TargetNotReached, got {other:?}"),
            }
            // Front ends name the parameter their own way; the prefix appears exactly when param() is Some.
            let e = design_observer(&id, 0.5, 0.1).unwrap_err();
            let cli = e.message_with(|p| format!("--{}", p.name()));
            assert!(
                cli.starts_with("--gamma: the target γ = 0.5 is at or below the lower bound"),
                "{cli}"
            );
            assert_eq!(cli.strip_prefix("--"), Some(e.to_string().as_str()));
            let e = design_observer(&Matrix2::zeros(), 2.0, 0.1).unwrap_err();
            let field = e.message_with(|p| format!("observer.design_{}", p.name()));
            assert!(
                field.starts_with("observer.design_a: A is singular"),
                "{field}"
            );
            let e = DesignError::Infeasible {
                gamma_lmi: 2.0,
                status: "PrimalInfeasible".into(),
            };
            assert_eq!(e.param(), None);
            assert!(
                e.message_with(|_| unreachable!())
                    .starts_with("the H∞ LMI at γ₀ = 2 is infeasible")
            );
            assert_eq!(DesignParam::Gamma.to_string(), "gamma");
            assert_eq!([DesignParam::A.name(), DesignParam::R.name()], ["a", "r"]);
        }

        #[test]
        fn gamma_at_or_below_bound_is_refused() {
            // Bound is σmax(A⁻¹) = 1 for a = 1.
            for gamma in [0.5, 1.0] {
                match synthesize(&scalar_spec(1.0, gamma), &SdpOptions::default()) {
                    Err(HinfError::GammaBelowBound { bound, .. }) => {
                        assert_close(bound, 1.0, 1e-12, "bound")
                    }
                    other => panic!("expected GammaBelowBound, got {other:?}"),
                }
            }
        }

        #[test]
        fn matrix_case_golden() {
            let spec = HinfSpec::planar(Matrix2::new(1.0, 2.0, 0.0, 3.0), 2.0);
            let raw = solve_lmi(&spec, 2.0, &SdpOptions::default()).unwrap();
            let gains = raw.gains.unwrap();
            let f1_ref = [[2.27652, -1.34475], [0.27308, 0.79644]];
            let f2_ref = [[6.20132, 0.86313], [2.92871, 4.34479]];
            for i in 0..2 {
                for j in 0..2 {
                    assert_close(gains.f1[(i, j)], f1_ref[i][j], 1e-4, "F1");
                    assert_close(gains.f2[(i, j)], f2_ref[i][j], 1e-4, "F2");
                }
            }
            let cert = certify(&spec, &gains).unwrap();
            // The golden γ = 1.904432 is the R̄ = 0 norm; with R̄ = 0.1I it is higher.
            assert_close(cert.gamma_no_r, 1.904432, 1e-4, "γ (R̄ = 0)");
            assert!(cert.gamma_full > cert.gamma_no_r);
            assert!(cert.residual_gain_eq < 1e-8 && cert.residual_riccati < 1e-8);
        }

        #[test]
        fn scalar_table_golden() {
            // Reference designs: a = 1, γ₀ = 1.5 and a = −1, γ₀ = 2 (raw LMI, R̄ = 0.1I in the certificate).
            for (a, gamma0, f1, f2, gamma_full) in [
                (1.0, 1.5, 3.06896, 4.03264, 1.477044),
                (-1.0, 2.0, -1.12342, 0.72679, 2.016720),
            ] {
                let spec = scalar_spec(a, gamma0);
                let raw = solve_lmi(&spec, gamma0, &SdpOptions::default()).unwrap();
                assert_eq!(raw.status, SolverStatus::Solved);
                let gains = raw.gains.unwrap();
                assert_close(gains.f1[(0, 0)], f1, 1e-4, "f1");
                assert_close(gains.f2[(0, 0)], f2, 1e-4, "f2");
                assert_close(
                    certify(&spec, &gains).unwrap().gamma_full,
                    gamma_full,
                    1e-5,
                    "γ_full",
                );
            }
        }

        #[test]
        fn outer_loop_handles_non_monotone_gamma_full() {
            // a = 1, R̄ = 0.1I: γ_full(γ₀) has its minimum (≈ 1.156) near γ₀ ≈ 1.12 and grows again below.
            // For target 1.17, plain bisection would try γ₀ = (1 + 1.17)/2 = 1.085, fail there, and search
            // only below it.
            let spec = scalar_spec(1.0, 1.17);
            let raw = solve_lmi(&spec, 1.085, &SdpOptions::default()).unwrap();
            assert!(certify(&spec, &raw.gains.unwrap()).unwrap().gamma_full > 1.17);
            let (_, cert) = synthesize(&spec, &SdpOptions::default()).unwrap();
            assert!(
                cert.gamma_full <= 1.17 && cert.gamma_lmi.unwrap() > 1.085,
                "{cert:?}"
            );
            // Below that minimum this design path has no answer (the exact R̄-inclusive infimum is ≈ 1.0535,
            // reached only with unbounded gains); the error reports the best γ_full seen.
            match synthesize(&scalar_spec(1.0, 1.1), &SdpOptions::default()) {
                Err(HinfError::CertificationFailed { achieved, target }) => {
                    assert!(
                        achieved > 1.1 && achieved < 1.2 && target == 1.1,
                        "{achieved}"
                    )
                }
                other => panic!("expected CertificationFailed, got {other:?}"),
            }
        }

        #[test]
        fn outer_loop_negative_a() {
            // γ₀ = 2 misses the target with R̄ = 0.1I (γ_full = 2.0167); the outer loop lowers γ₀.
            let spec = scalar_spec(-1.0, 2.0);
            let raw = solve_lmi(&spec, 2.0, &SdpOptions::default()).unwrap();
            let first = certify(&spec, &raw.gains.unwrap()).unwrap();
            assert_close(first.gamma_full, 2.016720, 1e-4, "γ_full at γ₀ = 2");
            let raw = solve_lmi(&spec, 1.9807, &SdpOptions::default()).unwrap();
            let gains = raw.gains.unwrap();
            assert_close(gains.f1[(0, 0)], -1.13879, 1e-4, "f1 at γ₀ = 1.9807");
            assert_close(gains.f2[(0, 0)], 0.73287, 1e-4, "f2 at γ₀ = 1.9807");
            assert_close(
                certify(&spec, &gains).unwrap().gamma_full,
                1.99997,
                1e-4,
                "γ_full at 1.9807",
            );

            let (gains, cert) = synthesize(&spec, &SdpOptions::default()).unwrap();
            assert!(
                cert.gamma_full <= 2.0 && cert.gamma_full >= 2.0 * (1.0 - 1e-4),
                "{}",
                cert.gamma_full
            );
            assert!(cert.outer_iterations > 1);
            assert_close(cert.gamma_lmi.unwrap(), 1.9807, 1e-3, "γ₀");
            assert_close(gains.f1[(0, 0)], -1.13879, 1e-3, "f1");
            assert_close(gains.f2[(0, 0)], 0.73287, 1e-3, "f2");
        }
    }
}
