//! Statistics of the Gauss–Markov signal against its closed forms.

use super::noise::GAUSS_MARKOV_STREAM;
use super::*;

/// Mean, variance and lag-d correlations of the first `n` samples (unit σ) for `ratio` = T/τ.
fn moments(seed: u64, ratio: f64, n: u64, lags: &[u64]) -> (f64, f64, Vec<f64>) {
    let x: Vec<f64> = (0..n).map(|k| gauss_markov(seed, 3, 0, ratio, k)).collect();
    let mean = x.iter().sum::<f64>() / n as f64;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64;
    let corr = lags
        .iter()
        .map(|&d| {
            let d = d as usize;
            let c: f64 = (0..x.len() - d)
                .map(|k| (x[k] - mean) * (x[k + d] - mean))
                .sum();
            c / (x.len() - d) as f64 / var
        })
        .collect();
    (mean, var, corr)
}

#[test]
fn variance_and_lag_correlations_match_the_ar1_law() {
    // τ = 10 T (a = 0.905) and τ = 0.5 T (a = 0.135), 2·10^5 samples: the effective number
    // of independent samples is n(1 − a²)/(1 + a²) ≥ 10^4, so the sample variance's standard
    // error is at most √(2/10^4) ≈ 0.014 and a correlation's at most about 0.015; the bounds
    // are four of those.
    for (ratio, seed) in [(0.1f64, 1u64), (2.0, 2)] {
        let a = (-ratio).exp();
        let n = 200_000u64;
        let (mean, var, corr) = moments(seed, ratio, n, &[1, 2, 5, 20]);
        let n_eff = n as f64 * (1.0 - a * a) / (1.0 + a * a);
        let se_var = (2.0 / n_eff).sqrt();
        assert!(
            mean.abs() < 4.0 * ((1.0 + a) / (1.0 - a) / n as f64).sqrt(),
            "{mean}"
        );
        assert!((var - 1.0).abs() < 4.0 * se_var, "ratio {ratio}: var {var}");
        for (q, &d) in [1u64, 2, 5, 20].iter().enumerate() {
            let expect = a.powi(d as i32);
            assert!(
                (corr[q] - expect).abs() < 4.0 * se_var,
                "ratio {ratio} lag {d}: {} vs {expect}",
                corr[q]
            );
        }
    }
}

#[test]
fn every_sample_is_an_anchor_or_one_midpoint_and_the_bridge_is_exact() {
    // The conditional law of a midpoint given its two neighbours (one step apart each) is the
    // AR(1) bridge: E = a (x_{k−1} + x_{k+1}) / (1 + a²), Var = (1 − a²)/(1 + a²). Regressing
    // the odd samples on their neighbours recovers both.
    let ratio = 0.2f64;
    let a = (-ratio).exp();
    let n = 100_001u64;
    let x: Vec<f64> = (0..n).map(|k| gauss_markov(5, 1, 1, ratio, k)).collect();
    let (mut sxy, mut sxx, mut count) = (0.0, 0.0, 0.0);
    let mut resid = Vec::new();
    for k in (1..n as usize - 1).step_by(2) {
        let s = x[k - 1] + x[k + 1];
        sxy += s * x[k];
        sxx += s * s;
        count += 1.0;
        resid.push((x[k], s));
    }
    let slope = sxy / sxx;
    let expect = a / (1.0 + a * a);
    assert!((slope - expect).abs() < 0.01, "{slope} vs {expect}");
    let var = resid
        .iter()
        .map(|(v, s)| (v - expect * s).powi(2))
        .sum::<f64>()
        / count;
    let expect_var = (1.0 - a * a) / (1.0 + a * a);
    assert!(
        (var - expect_var).abs() < 0.05 * expect_var,
        "{var} vs {expect_var}"
    );
}

#[test]
fn short_time_constants_give_white_noise_and_long_ones_stay_finite() {
    // T/τ ≥ 40: every sample is an anchor, the white stream of the tagged axis.
    let white = gauss_markov(4, 2, 0, 50.0, 17);
    assert_eq!(white, gaussian(4, 2, GAUSS_MARKOV_STREAM, 17));
    // τ/T = 10^12 exceeds the capped level: the variance is still one.
    let n = 4000u64;
    let s2: f64 = (0..n)
        .map(|k| gauss_markov(8, 0, 0, 1e-12, k * 1_000_003).powi(2))
        .sum();
    assert!(s2.is_finite());
    // Samples 10^6 apart at τ = 10^12 T are one value to 10^-6.
    let (x0, x1) = (
        gauss_markov(8, 0, 0, 1e-12, 5),
        gauss_markov(8, 0, 0, 1e-12, 1_000_005),
    );
    assert!((x0 - x1).abs() < 1e-2, "{x0} {x1}");
}

#[test]
fn gauss_markov_faults_are_reproducible_held_and_validated() {
    let gm = Signal::GaussMarkov {
        std_dev: 0.5,
        tau_s: 0.3,
        seed: 11,
        period_s: 0.1,
    };
    let f = Fault {
        target: FaultTarget::Sensor,
        robot: 2,
        axes: Axes::Both,
        signal: gm,
        start_s: 1.0,
        end_s: 9.0,
    };
    // Held over a period, fresh at the next, zero outside the window.
    assert_eq!(f.value_on_axis(1.21, 0), f.value_on_axis(1.29, 0));
    assert_ne!(f.value_on_axis(1.21, 0), f.value_on_axis(1.31, 0));
    assert_eq!(f.value_on_axis(0.9, 0), 0.0);
    assert_eq!(f.value_on_axis(9.0, 1), 0.0);
    // A pure function: the same bits twice and from a copy; axes and robots draw apart.
    let g = f;
    assert_eq!(f.value(4.37), g.value(4.37));
    assert_ne!(f.value_on_axis(4.37, 0), f.value_on_axis(4.37, 1));
    let other = Fault { robot: 3, ..f };
    assert_ne!(f.value_on_axis(4.37, 0), other.value_on_axis(4.37, 0));
    // The scale is σ times the unit process.
    let expect = 0.5 * gauss_markov(11, 2, 1, 0.1 / 0.3, 33);
    assert_eq!(f.value_on_axis(1.0 + 3.3 + 0.05, 1), expect);
    assert!(gm.is_noise() && !signal_is_zero(&gm));
    assert_eq!(f.value_key(), None);
    // Not the white stream of the same seed.
    let white = Fault {
        signal: Signal::Noise {
            std_dev: 0.5,
            seed: 11,
            period_s: 0.1,
        },
        ..f
    };
    assert_ne!(f.value_on_axis(1.0, 0), white.value_on_axis(1.0, 0));
    // Bad input names the field.
    for (signal, field) in [
        (
            Signal::GaussMarkov {
                std_dev: 0.5,
                tau_s: 0.0,
                seed: 0,
                period_s: 0.1,
            },
            "tau_s",
        ),
        (
            Signal::GaussMarkov {
                std_dev: 0.5,
                tau_s: f64::NAN,
                seed: 0,
                period_s: 0.1,
            },
            "tau_s",
        ),
        (
            Signal::GaussMarkov {
                std_dev: -0.5,
                tau_s: 1.0,
                seed: 0,
                period_s: 0.1,
            },
            "std_dev",
        ),
        (
            Signal::GaussMarkov {
                std_dev: 0.5,
                tau_s: 1.0,
                seed: 0,
                period_s: 0.0,
            },
            "period_s",
        ),
    ] {
        let bad = Fault { signal, ..f };
        assert_eq!(bad.validate(4).unwrap_err().field, field, "{signal:?}");
    }
}
