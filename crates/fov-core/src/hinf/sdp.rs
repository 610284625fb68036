//! SDP synthesis with Clarabel's PSD cones (feature `sdp`): the LMI at a fixed γ₀ and the outer
//! loop on γ₀.

use super::*;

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
pub(super) struct LmiLayout {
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
pub(super) fn lmi_blocks(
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
pub(super) fn lmi_constants(
    layout: &LmiLayout,
    q: &DMatrix<f64>,
    gamma0: f64,
    eps: f64,
) -> [DMatrix<f64>; 3] {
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
pub(super) fn status_error(status: SolverStatus, gamma0: f64) -> HinfError {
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
pub(super) struct OuterTrial {
    gamma0: f64,
    /// Certified γ_full, or +∞ when the SDP or the certificate failed.
    gamma_full: f64,
    design: Option<(ObserverGains, Certificate)>,
}

#[cfg(feature = "sdp")]
pub(super) struct OuterLoop<'a> {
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
