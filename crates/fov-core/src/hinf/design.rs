//! The planar observer design (A, γ, r) → (F1, F2, certificate).

use super::*;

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
                "A is singular (σmin(A) = {sigma_min_a:e}), so the design pair (Ā, C̄) is not detectable \
                 and no H∞ observer gains exist (the paper's single integrators, A = 0, are this case); \
                 use a nonsingular observer model A"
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
            Self::Numerical(error) => format!(
                "numerical failure of the H∞ design: {error} (the solver is reliable for A, γ and \
                 r within a few decades of 1: rescale the observer model, e.g. its time unit)"
            ),
        };
        prefix + &crate::error::tidy_numbers(&body)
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
    pub(super) fn from_hinf(error: HinfError) -> Self {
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

/// Largest magnitude of an entry of A that [`design_observer`] takes.
pub const DESIGN_A_MAX: f64 = 1e6;
/// Largest target γ that [`design_observer`] takes.
pub const DESIGN_GAMMA_MAX: f64 = 1e12;
/// Range of the input-penalty scale r that [`design_observer`] takes.
pub const DESIGN_R_RANGE: (f64, f64) = (1e-10, 1e12);

/// Checks the planar design parameters: the entries of A finite and at most [`DESIGN_A_MAX`] in
/// magnitude, γ in (0, [`DESIGN_GAMMA_MAX`]] and r in [`DESIGN_R_RANGE`].
#[cfg(feature = "sdp")]
pub(super) fn validate_design_params(
    a: &Matrix2<f64>,
    gamma: f64,
    r: f64,
) -> Result<(), DesignError> {
    if !a.iter().all(|x| x.is_finite() && x.abs() <= DESIGN_A_MAX) {
        return Err(DesignError::InvalidParameter {
            param: DesignParam::A,
            expected: "a 2×2 matrix with finite entries of magnitude at most 1e6",
            found: format!(
                "[[{}, {}], [{}, {}]]",
                a[(0, 0)],
                a[(0, 1)],
                a[(1, 0)],
                a[(1, 1)]
            ),
        });
    }
    if !(gamma.is_finite() && gamma > 0.0 && gamma <= DESIGN_GAMMA_MAX) {
        return Err(DesignError::InvalidParameter {
            param: DesignParam::Gamma,
            expected: "a number > 0 and at most 1e12",
            found: gamma.to_string(),
        });
    }
    if !(r.is_finite() && (DESIGN_R_RANGE.0..=DESIGN_R_RANGE.1).contains(&r)) {
        return Err(DesignError::InvalidParameter {
            param: DesignParam::R,
            expected: "a number between 1e-10 and 1e12 (Lemma 1 needs R̄ = r·I ≻ 0; below about 1e-10 \
                       its equations, which divide by R̄, lose their digits to cancellation)",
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
