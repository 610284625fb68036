//! The noise estimate against known AR(1) inputs.

use super::*;
use crate::faults::gaussian;

/// Unit-variance AR(1) samples of lag-one correlation `rho`, two independent axes, scaled by
/// `sigma`, from a fixed stream.
struct Ar1 {
    x: Vector2<f64>,
    rho: f64,
    sigma: f64,
    k: u64,
    seed: u64,
}

impl Ar1 {
    fn new(rho: f64, sigma: f64, seed: u64) -> Self {
        let x = Vector2::new(gaussian(seed, 0, 0, 0), gaussian(seed, 0, 1, 0));
        Self {
            x,
            rho,
            sigma,
            k: 0,
            seed,
        }
    }

    fn next(&mut self) -> Vector2<f64> {
        self.k += 1;
        let w = Vector2::new(
            gaussian(self.seed, 0, 0, self.k),
            gaussian(self.seed, 0, 1, self.k),
        );
        self.x = self.x * self.rho + w * (1.0 - self.rho * self.rho).sqrt();
        self.x * self.sigma
    }
}

const DT: f64 = 0.01;
const C: u64 = 100;

/// Runs `windows` quiet windows of AR(1) through a fresh estimate of configured σ₀ = 0.01.
fn learn(rho: f64, sigma: f64, windows: u32, seed: u64) -> NoiseEstimate {
    let mut e = NoiseEstimate::new(0.01, DT, C, 0.01);
    let mut src = Ar1::new(rho, sigma, seed);
    for _ in 0..windows {
        for _ in 0..C {
            e.push(src.next(), true);
        }
        e.close(false, false);
    }
    e
}

#[test]
fn level_and_correlation_of_ar1_inputs_are_recovered() {
    // 300 windows: the forgetting factor keeps about 30 windows (6000 axis samples, about
    // 6000 (1 − ρ²)/(1 + ρ²) independent ones), so σ̂² is within a few per cent (white) to
    // about 15 % (ρ = 0.9) and ρ̂ within a few hundredths.
    for (rho, sigma, tol_var, tol_rho) in [
        (0.0, 0.01, 0.08, 0.03),
        (0.5, 0.02, 0.10, 0.04),
        (0.9, 0.005, 0.20, 0.03),
    ] {
        let e = learn(rho, sigma, 300, 7);
        assert!(e.warmed_up());
        let ratio = e.variance() / (sigma * sigma);
        assert!((ratio - 1.0).abs() < tol_var, "ρ {rho}: σ̂²/σ² = {ratio}");
        assert!(
            (e.correlation() - rho).abs() < tol_rho,
            "ρ {rho}: ρ̂ = {}",
            e.correlation()
        );
    }
}

#[test]
fn the_prior_holds_until_enough_quiet_windows_and_loud_windows_teach_nothing() {
    let mut e = NoiseEstimate::new(0.01, DT, C, 0.01);
    assert_eq!(e.variance(), (PRIOR_SIGMA_FACTOR * 0.01f64).powi(2));
    assert_eq!(e.correlation(), (-DT / CORRELATION_TIME_MAX_S).exp());
    let mut src = Ar1::new(0.0, 0.01, 3);
    // Windows that fired or were frozen, however many, leave the prior in place.
    for w in 0..50 {
        for _ in 0..C {
            e.push(src.next() * 100.0, true);
        }
        e.close(w % 2 == 0, w % 2 == 1);
    }
    assert!(!e.warmed_up());
    assert_eq!(e.variance(), (PRIOR_SIGMA_FACTOR * 0.01f64).powi(2));
    // Quiet ones: learnt from once HOLD_WINDOWS quiet windows follow; the estimate takes over
    // after WARM_UP_WINDOWS of them.
    for w in 0..(WARM_UP_WINDOWS as usize + HOLD_WINDOWS) {
        assert!(!e.warmed_up(), "window {w}");
        for _ in 0..C {
            e.push(src.next(), true);
        }
        e.close(false, false);
    }
    assert!(e.warmed_up());
    assert!(e.variance() < (PRIOR_SIGMA_FACTOR * 0.01f64).powi(2));
}

#[test]
fn a_bias_does_not_enter_the_level_and_growth_is_bounded() {
    let base = learn(0.0, 0.01, 100, 11);
    // A constant bias 50 σ large on quiet-flagged windows: mean removal keeps it out.
    let mut e = base.clone();
    let mut src = Ar1::new(0.0, 0.01, 12);
    for _ in 0..40 {
        for _ in 0..C {
            e.push(src.next() + Vector2::new(0.5, -0.5), true);
        }
        e.close(false, false);
    }
    let ratio = e.variance() / base.variance();
    assert!((ratio - 1.0).abs() < 0.15, "{ratio}");
    // Noise ten times larger in windows that (wrongly) pass as quiet: each window raises the
    // pooled level by at most (GROWTH_MAX − 1)/MEMORY_WINDOWS of itself, about 7 %.
    let mut e = base.clone();
    let before = e.variance();
    let mut src = Ar1::new(0.0, 0.1, 13);
    let windows = 5 + HOLD_WINDOWS as i32;
    for _ in 0..windows {
        for _ in 0..C {
            e.push(src.next(), true);
        }
        e.close(false, false);
    }
    let bound = (1.0 + (GROWTH_MAX - 1.0) / (MEMORY_WINDOWS - 1.0)).powi(5) * 1.1;
    assert!(
        e.variance() / before < bound,
        "{} vs {bound}",
        e.variance() / before
    );
    assert!(e.variance() / before > 1.05);
}

#[test]
fn gaps_count_no_pair_and_leave_the_correlation_estimate_consistent() {
    // Every third sample missing (a gap before the next): only consecutive pairs count.
    let mut e = NoiseEstimate::new(0.01, DT, C, 0.01);
    let mut src = Ar1::new(0.8, 0.01, 21);
    for _ in 0..300 {
        let mut follows = false;
        for k in 0..C {
            let r = src.next();
            if k % 3 == 2 {
                follows = false;
                continue;
            }
            e.push(r, follows);
            follows = true;
        }
        e.close(false, false);
    }
    assert!((e.correlation() - 0.8).abs() < 0.05, "{}", e.correlation());
    let ratio = e.variance() / 1e-4;
    assert!((ratio - 1.0).abs() < 0.2, "{ratio}");
}

#[test]
fn the_threshold_holds_its_false_alarm_probability_for_correlated_noise() {
    // Learnt AR(1) at ρ = 0.9, then 40 000 windows tested at p = 0.01 (without learning, so the
    // estimate is fixed). The matched scaled χ² has the right variance (checked below) but a
    // lighter far tail than the sum of correlated squares: measured 1.35 % above its threshold at
    // p = 1 %, 0.24 % at 0.1 %, 0.03 % at 0.01 % with the true σ and ρ; with the estimate,
    // within a factor 2 of p at 1 %. The white threshold of 2c dof fires far more often.
    let e = learn(0.9, 0.01, 300, 31);
    let p = 0.01;
    let thr = e.threshold(C as u32, p);
    let white = crate::detector::chi2_threshold(C as u32, p);
    let mut src = Ar1::new(0.9, 0.01, 32);
    let windows = 40_000;
    let (mut fired, mut fired_white) = (0usize, 0usize);
    let (mut s1, mut s2) = (0.0, 0.0);
    for _ in 0..windows {
        let mut s = 0.0;
        for _ in 0..C {
            s += src.next().norm_squared();
        }
        let s_true = s / 1e-4;
        s1 += s_true;
        s2 += s_true * s_true;
        let s = s / e.variance();
        fired += usize::from(s > thr);
        fired_white += usize::from(s > white);
    }
    let n = f64::from(windows);
    let rate = fired as f64 / n;
    assert!(rate < 2.0 * p, "{rate}");
    assert!(fired_white as f64 / n > 0.15, "{fired_white}");
    // E S = 2c and Var S = 4 Σ q^|k−l| (q = 0.81): 3631, within its sampling error (~1 %).
    let mean = s1 / n;
    let var = s2 / n - mean * mean;
    let q: f64 = 0.81;
    let c = C as f64;
    let sum = c * (1.0 + q) / (1.0 - q) - 2.0 * q * (1.0 - q.powf(c)) / ((1.0 - q) * (1.0 - q));
    assert!((mean - 200.0).abs() < 2.0, "{mean}");
    assert!(
        (var / (4.0 * sum) - 1.0).abs() < 0.05,
        "{var} vs {}",
        4.0 * sum
    );
    // White noise: the threshold is (nearly) the χ²_{2c} one.
    let e = learn(0.0, 0.01, 300, 33);
    let t = e.threshold(C as u32, p);
    assert!(t >= white * 0.99 && t < white * 1.1, "{t} vs {white}");
}
