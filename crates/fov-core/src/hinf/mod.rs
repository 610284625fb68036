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
//! The code is split by these parts: `linalg.rs` (svec/smat and small helpers), `analysis.rs`
//! (plant, closed loop, bound, H∞ norm, Riccati, certificate, pole placement), `sdp.rs`
//! (Clarabel synthesis), `design.rs` (the planar design) and `tests.rs`.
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

mod analysis;
mod design;
mod linalg;
#[cfg(feature = "sdp")]
mod sdp;
#[cfg(test)]
mod tests;

pub use analysis::*;
pub use design::*;
pub use linalg::*;
#[cfg(feature = "sdp")]
pub use sdp::*;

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
