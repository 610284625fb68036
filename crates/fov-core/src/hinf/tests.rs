//! Tests of the H∞ analysis and design.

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
                let acl =
                    closed_loop(&DMatrix::from_element(1, 1, a), &scalar_gains(f1, f2)).unwrap();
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
    let b = gamma_lower_bound(&HinfSpec::planar(Matrix2::new(1.0, 2.0, 0.0, 3.0), 2.0)).unwrap();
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

/// With R̄ = 1e-20 the Lemma 1 gain equation K̄C̄ = R̄⁻¹(P + M) is computed from P + M = R̄K̄C̄,
/// whose rounding R̄⁻¹ blows up to order 1: the certificate is refused rather than returned
/// with no correct digit (`fov design-observer --r 1e-20` had printed a residual of 5.1).
#[test]
fn a_certificate_whose_gain_equation_lost_its_digits_is_refused() {
    let spec = scalar_spec(1.0, 2.0)
        .with_weights(DMatrix::identity(2, 2), DMatrix::identity(2, 2) * 1e-20);
    let err = certify(&spec, &scalar_gains(1.56298093, 3.22458842)).unwrap_err();
    assert!(
        matches!(&err, HinfError::Riccati(m) if m.contains("gain-equation residual")),
        "{err}"
    );
    // The same gains certify at a sane scale.
    let ok =
        scalar_spec(1.0, 2.0).with_weights(DMatrix::identity(2, 2), DMatrix::identity(2, 2) * 0.1);
    assert!(certify(&ok, &scalar_gains(1.56298093, 3.22458842)).is_ok());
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
        for gamma in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e13] {
            match design_observer(&id, gamma, 0.1) {
                Err(DesignError::InvalidParameter {
                    param: DesignParam::Gamma,
                    expected,
                    found,
                }) => {
                    assert_eq!(expected, "a number > 0 and at most 1e12");
                    assert_eq!(found, gamma.to_string());
                }
                other => panic!("γ = {gamma}: {other:?}"),
            }
        }
        for r in [0.0, -0.1, f64::NAN, 1e-20, 1e13] {
            let e = design_observer(&id, 2.0, r).unwrap_err();
            assert_eq!(e.param(), Some(DesignParam::R), "{e:?}");
            assert!(
                e.to_string()
                    .starts_with("r: expected a number between 1e-10 and 1e12"),
                "{e}"
            );
        }
        // Entries of A beyond 1e6 are refused with the value in exponent form.
        let e = design_observer(&(id * 1e300), 2.0, 0.1).unwrap_err();
        assert_eq!(e.param(), Some(DesignParam::A), "{e:?}");
        assert!(
            e.to_string().contains("found [[1e300, 0], [0, 1e300]]"),
            "{e}"
        );
        // An A whose inverse overflows is singular in practice, with its σmin reported.
        match design_observer(&(id * 1e-300), 2.0, 0.1) {
            Err(DesignError::Undetectable { sigma_min_a }) => assert_eq!(sigma_min_a, 1e-300),
            other => panic!("{other:?}"),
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
