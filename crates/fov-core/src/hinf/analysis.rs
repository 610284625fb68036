//! The augmented plant, the closed loop, the lower bound on γ, the H∞ norm (Hamiltonian
//! bisection), the Riccati equation (matrix sign function), the Lemma 1 certificate and the
//! isotropic pole placement: pure nalgebra, always compiled.

use super::*;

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
    // An A whose inverse overflows (a = 1e-300) passes the relative test above.
    let a_inv = spec.a.clone().try_inverse().ok_or_else(|| {
        let sigma_min_a = singular_values(&spec.a, "A").map_or(0.0, |s| s.min());
        HinfError::Undetectable { sigma_min_a }
    })?;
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
pub(super) fn sigma_max_at(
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
pub(super) fn imaginary_axis_frequencies(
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
pub(super) fn stabilizing_riccati(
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
pub(super) fn solve_lyapunov(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> Result<DMatrix<f64>, HinfError> {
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
    // K̄C̄ − R̄⁻¹(P + M) vanishes identically; what is left is the rounding of P + M = R̄K̄C̄,
    // which a badly scaled R̄ turns into a certificate with no correct digit.
    if residual_gain_eq.is_nan() || residual_gain_eq > 1e-6 * (1.0 + kc.norm()) {
        return Err(HinfError::Riccati(format!(
            "Lemma 1 gain-equation residual {residual_gain_eq:e} is too large for ‖K̄C̄‖ = {:e}",
            kc.norm()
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
