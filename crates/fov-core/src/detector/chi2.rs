//! The χ² law of the detector's test statistics: its survival function and its quantile.

/// $\ln Q(x; 2c)$, the log survival function of χ² with 2c degrees of freedom:
/// $Q = e^{-x/2} \sum_{k<c} (x/2)^k / k!$, summed in log space.
pub fn chi2_log_sf(x: f64, c: u32) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let half = 0.5 * x;
    let ln_half = half.ln();
    let (mut term, mut acc) = (0.0f64, 0.0f64);
    for k in 1..c {
        term += ln_half - f64::from(k).ln();
        let (hi, lo) = if term > acc { (term, acc) } else { (acc, term) };
        acc = hi + (lo - hi).exp().ln_1p();
    }
    acc - half
}

/// The threshold x with $Q(x; 2c) = p$ (bisection on the exact survival function).
pub fn chi2_threshold(c: u32, p: f64) -> f64 {
    let c = c.max(1);
    let target = p.ln();
    let mut lo = 0.0;
    let mut hi = 2.0 * f64::from(c) + 10.0;
    while chi2_log_sf(hi, c) > target {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_log_sf(mid, c) > target {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_survival_matches_closed_forms() {
        // 2 dof: Q = e^{−x/2}; 4 dof: Q = e^{−x/2}(1 + x/2).
        for &x in &[0.1, 1.0, 5.0, 30.0] {
            assert!((chi2_log_sf(x, 1) - (-0.5 * x)).abs() < 1e-14);
            let q4 = (-0.5 * x).exp() * (1.0 + 0.5 * x);
            assert!((chi2_log_sf(x, 2).exp() - q4).abs() < 1e-14 * (1.0 + q4));
        }
        // 2 dof at p = 0.05: x = −2 ln 0.05 = 5.9915.
        assert!((chi2_threshold(1, 0.05) - (-2.0 * 0.05f64.ln())).abs() < 1e-9);
        // Tabulated χ²(0.999) with 200 dof = 267.54; with 10 dof = 29.588.
        assert!((chi2_threshold(100, 1e-3) - 267.54).abs() < 0.05);
        assert!((chi2_threshold(5, 1e-3) - 29.588).abs() < 0.005);
        // Large windows stay finite.
        let t = chi2_threshold(100_000, 1e-9);
        assert!(t.is_finite() && t > 200_000.0 && t < 210_000.0);
    }
}
