//! The χ² law of the detector's test statistics: its survival function and its quantile, for
//! an even number of degrees of freedom in closed form ([`chi2_log_sf`], [`chi2_threshold`])
//! and for any real number of degrees of freedom through the regularized upper incomplete
//! gamma function ([`gamma_log_q`], [`chi2_log_sf_real`], [`chi2_threshold_real`]), which the
//! scaled χ² of the estimated noise model needs ([`scaled_chi2_threshold`]).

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

/// Slots of the process-wide table of [`chi2_threshold_shared`]: 128 sets of two (16 bytes of
/// key and 8 of value each, 6 KiB in all).
pub const SHARED_THRESHOLD_SLOTS: usize = 256;

/// One slot of the shared table: the inputs `(c, p)` bit for bit and the threshold.
#[derive(Clone, Copy)]
struct Slot {
    c: u32,
    p_bits: u64,
    x: f64,
    used: bool,
}

impl Slot {
    fn holds(&self, c: u32, p_bits: u64) -> bool {
        self.used && self.c == c && self.p_bits == p_bits
    }
}

static SHARED_THRESHOLDS: std::sync::Mutex<[[Slot; 2]; SHARED_THRESHOLD_SLOTS / 2]> =
    std::sync::Mutex::new(
        [[Slot {
            c: 0,
            p_bits: 0,
            x: 0.0,
            used: false,
        }; 2]; SHARED_THRESHOLD_SLOTS / 2],
    );

/// The set of `(c, p_bits)`: the top 7 bits of a multiplicative hash of both.
fn shared_set(c: u32, p_bits: u64) -> usize {
    let h = (p_bits ^ u64::from(c).wrapping_mul(0x9e37_79b9_7f4a_7c15))
        .wrapping_mul(0xff51_afd7_ed55_8ccd);
    (h >> 57) as usize % (SHARED_THRESHOLD_SLOTS / 2)
}

/// [`chi2_threshold`]`(c, p)` through a process-wide table keyed by `c` and the bits of `p`.
///
/// Every detector of a campaign with one window length and one false-alarm probability asks
/// for the same full-window threshold when it is built (about 40 bisection steps over a
/// c-term sum: 0.8 M instructions for c = 100), and for the same few partial-window counts;
/// the table computes each once per process. [`chi2_threshold`] is a pure function of its
/// inputs (IEEE arithmetic and the process's one `ln`/`exp`), so a value from the table is the
/// one a fresh computation gives, bit for bit. The table is bounded
/// ([`SHARED_THRESHOLD_SLOTS`]; each set keeps the two of its keys used most recently, a new
/// key replacing the one used less recently), allocates nothing (a detector may ask mid-run) and is
/// shared by all threads behind a mutex held only to read or write a set; the computation
/// runs outside it.
pub fn chi2_threshold_shared(c: u32, p: f64) -> f64 {
    let p_bits = p.to_bits();
    let k = shared_set(c, p_bits);
    let lock = || SHARED_THRESHOLDS.lock().unwrap_or_else(|e| e.into_inner());
    {
        let mut table = lock();
        let set = &mut table[k];
        if set[0].holds(c, p_bits) {
            return set[0].x;
        }
        if set[1].holds(c, p_bits) {
            set.swap(0, 1);
            return set[0].x;
        }
    }
    let x = chi2_threshold(c, p);
    let mut table = lock();
    let set = &mut table[k];
    if !set[0].holds(c, p_bits) {
        set[1] = set[0];
        set[0] = Slot {
            c,
            p_bits,
            x,
            used: true,
        };
    }
    x
}

/// $\ln\Gamma(x)$ for $x > 0$: the recurrence $\ln\Gamma(x) = \ln\Gamma(x + n) - \ln\prod_{k<n}(x + k)$
/// up to $x + n \ge 15$, then Stirling's series
/// $\ln\Gamma(y) = (y - \tfrac12)\ln y - y + \tfrac12\ln 2\pi + \tfrac1{12y} - \tfrac1{360y^3}
/// + \tfrac1{1260y^5} - \tfrac1{1680y^7}$ (truncation below $10^{-13}$ relative at y = 15).
pub fn ln_gamma(x: f64) -> f64 {
    let mut y = x;
    let mut prod = 1.0f64;
    let mut shift = 0.0f64;
    while y < 15.0 {
        prod *= y;
        // Keep the product in range (x may be tiny).
        if prod > 1e280 {
            shift += prod.ln();
            prod = 1.0;
        }
        y += 1.0;
    }
    let inv = 1.0 / y;
    let inv2 = inv * inv;
    let series = inv * (1.0 / 12.0 - inv2 * (1.0 / 360.0 - inv2 * (1.0 / 1260.0 - inv2 / 1680.0)));
    (y - 0.5) * y.ln() - y + 0.5 * (2.0 * std::f64::consts::PI).ln() + series - prod.ln() - shift
}

/// $\ln Q(a, x)$, the log of the regularized upper incomplete gamma function
/// $Q(a, x) = \Gamma(a, x)/\Gamma(a)$, for $a > 0$.
///
/// For $x < a + 1$ the series of the lower function,
/// $P(a, x) = \frac{x^a e^{-x}}{\Gamma(a + 1)} \sum_{n \ge 0} \frac{x^n}{(a+1)\cdots(a+n)}$, and
/// $Q = 1 - P$; otherwise the continued fraction
/// $Q(a, x) = \frac{x^a e^{-x}}{\Gamma(a)} \cfrac{1}{x + 1 - a - \cfrac{1\,(1 - a)}{x + 3 - a -
/// \cfrac{2\,(2 - a)}{x + 5 - a - \cdots}}}$ evaluated by the modified Lentz method, in log space
/// so that tails far below the smallest double stay finite.
pub fn gamma_log_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let log_prefix = a * x.ln() - x;
    if x < a + 1.0 {
        let (mut term, mut sum, mut den) = (1.0f64, 1.0f64, a);
        for _ in 0..10_000 {
            den += 1.0;
            term *= x / den;
            sum += term;
            if term < sum * 1e-17 {
                break;
            }
        }
        let p = (log_prefix - ln_gamma(a + 1.0) + sum.ln()).exp();
        return (-p).ln_1p();
    }
    const TINY: f64 = 1e-300;
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / TINY;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..10_000 {
        let fi = f64::from(i);
        let an = -fi * (fi - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < TINY {
            d = TINY;
        }
        c = b + an / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    log_prefix - ln_gamma(a) + h.ln()
}

/// $\ln Q_\nu(x)$, the log survival function of χ² with ν > 0 (real) degrees of freedom:
/// $Q(\nu/2, x/2)$.
pub fn chi2_log_sf_real(x: f64, dof: f64) -> f64 {
    gamma_log_q(0.5 * dof, 0.5 * x)
}

/// The threshold x with $Q_\nu(x) = p$ for real ν > 0: Newton's method on
/// $g(x) = \ln Q_\nu(x) - \ln p$, whose derivative is $-f_\nu(x)/Q_\nu(x)$ with the density
/// $f_\nu(x) = x^{\nu/2-1}e^{-x/2}/(2^{\nu/2}\Gamma(\nu/2))$, safeguarded by a bracket (a step
/// that leaves it bisects instead).
pub fn chi2_threshold_real(dof: f64, p: f64) -> f64 {
    let target = p.ln();
    let a = 0.5 * dof;
    let log_norm = a * std::f64::consts::LN_2 + ln_gamma(a);
    let mut lo = 0.0;
    let mut hi = 2.0 * dof + 10.0;
    while chi2_log_sf_real(hi, dof) > target {
        lo = hi;
        hi *= 2.0;
    }
    let mut x = 0.5 * (lo + hi);
    for _ in 0..200 {
        let lq = chi2_log_sf_real(x, dof);
        let g = lq - target;
        if g > 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let log_f = (a - 1.0) * x.ln() - 0.5 * x - log_norm;
        let slope = -(log_f - lq).exp();
        let newton = x - g / slope;
        let next = if newton.is_finite() && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if (next - x).abs() <= 1e-13 * x || hi - lo <= 1e-12 * hi {
            return next;
        }
        x = next;
    }
    x
}

/// The threshold of a statistic S approximated by a scaled χ², $S \approx g\,\chi^2_\nu$, with
/// the mean m and variance v of S matched: $g\nu = m$, $2g^2\nu = v$, so
/// $\nu = 2m^2/v$ and $g = v/(2m)$; the threshold is $g\,x$ with $Q_\nu(x) = p$.
pub fn scaled_chi2_threshold(mean: f64, var: f64, p: f64) -> f64 {
    let dof = 2.0 * mean * mean / var;
    let scale = var / (2.0 * mean);
    scale * chi2_threshold_real(dof, p)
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

    #[test]
    fn shared_thresholds_are_the_computed_ones_for_every_key_even_when_sets_overflow() {
        // More keys than some sets hold, each asked twice in two orders (first computed, then
        // read back or recomputed after an eviction), from four threads at once: always the value a
        // fresh computation gives, bit for bit; near-equal probabilities are distinct keys.
        let keys: Vec<(u32, f64)> = (1..=40u32)
            .flat_map(|c| {
                [1e-3, f64::from_bits(1e-3f64.to_bits() + 1), 2.5e-7, 0.05]
                    .into_iter()
                    .map(move |p| (c * 7, p))
            })
            .chain([(1, 0.5), (100_000, 1e-9)])
            .collect();
        let mut per_set = [0usize; SHARED_THRESHOLD_SLOTS / 2];
        for &(c, p) in &keys {
            per_set[shared_set(c, p.to_bits())] += 1;
        }
        assert!(
            per_set.iter().any(|&k| k > 2),
            "some set has more keys than it holds"
        );
        std::thread::scope(|s| {
            for t in 0..4 {
                let keys = &keys;
                s.spawn(move || {
                    for round in 0..2 {
                        for k in 0..keys.len() {
                            let (c, p) = keys[(k * (2 * t + 1) + round) % keys.len()];
                            let want = chi2_threshold(c, p);
                            assert_eq!(chi2_threshold_shared(c, p).to_bits(), want.to_bits());
                        }
                    }
                });
            }
        });
        let (a, b) = (
            chi2_threshold_shared(50, 1e-3),
            chi2_threshold_shared(51, 1e-3),
        );
        assert!(b > a, "{a} {b}");
    }

    #[test]
    fn log_gamma_matches_closed_forms() {
        let pi = std::f64::consts::PI;
        for (x, expect) in [
            (0.5, 0.5 * pi.ln()),
            (1.0, 0.0),
            (1.5, (0.5 * pi.sqrt()).ln()),
            (5.0, 24.0f64.ln()),
            (10.0, 362_880.0f64.ln()),
            (3.5, (15.0 / 8.0 * pi.sqrt()).ln()),
            (171.0, (1..171).map(|k| f64::from(k).ln()).sum::<f64>()),
        ] {
            assert!(
                (ln_gamma(x) - expect).abs() < 1e-13 * (1.0 + expect.abs()),
                "x = {x}: {} vs {expect}",
                ln_gamma(x)
            );
        }
        // Γ(x) ~ 1/x near 0.
        assert!((ln_gamma(1e-8) - (1e8f64).ln()).abs() < 1e-7);
    }

    #[test]
    fn incomplete_gamma_matches_closed_forms_and_the_even_dof_law() {
        // Q(1/2, x) = erfc(√x), Q(3/2, x) = erfc(√x) + 2√(x/π) e^{−x}; erfc(1), erfc(2),
        // erfc(3) and erfc(√0.1) to 16 digits.
        let erfc = [
            (1.0, 0.157_299_207_050_285_13),
            (4.0, 0.004_677_734_981_047_266),
            (9.0, 2.209_049_699_858_544e-5),
            (0.1, 0.654_720_846_018_577),
        ];
        for (x, e) in erfc {
            let q_half = gamma_log_q(0.5, x).exp();
            assert!(
                (q_half - e).abs() < 1e-11 * e,
                "Q(1/2, {x}) = {q_half} vs {e}"
            );
            let q3 = e + 2.0 * (x / std::f64::consts::PI).sqrt() * (-x).exp();
            let got = gamma_log_q(1.5, x).exp();
            assert!((got - q3).abs() < 1e-11 * q3, "Q(3/2, {x}) = {got} vs {q3}");
        }
        // Even dof: the closed form of chi2_log_sf, on both sides of x = a + 1 and far out.
        for c in [1u32, 2, 5, 50, 500] {
            for x in [0.3, 2.0 * f64::from(c), 4.0 * f64::from(c) + 40.0, 3000.0] {
                let (a, b) = (chi2_log_sf_real(x, 2.0 * f64::from(c)), chi2_log_sf(x, c));
                assert!(
                    (a - b).abs() < 1e-11 * (1.0 + b.abs()),
                    "c {c} x {x}: {a} vs {b}"
                );
            }
        }
        // Recurrence at a non-integer order: Q(a + 1, x) = Q(a, x) + x^a e^{−x} / Γ(a + 1).
        for (a, x) in [(2.3, 1.7), (7.25, 12.0), (0.8, 0.2)] {
            let lhs = gamma_log_q(a + 1.0, x).exp();
            let rhs = gamma_log_q(a, x).exp() + (a * f64::ln(x) - x - ln_gamma(a + 1.0)).exp();
            assert!((lhs - rhs).abs() < 1e-12, "a {a} x {x}: {lhs} vs {rhs}");
        }
        // Deep tails stay finite in log space.
        let deep = chi2_log_sf_real(5000.0, 10.5);
        assert!(deep.is_finite() && deep < -2400.0, "{deep}");
    }

    #[test]
    fn real_dof_thresholds_invert_the_survival_function() {
        for dof in [1.0, 2.0, 10.5, 37.3, 200.0] {
            for p in [0.05, 1e-3, 1e-9] {
                let t = chi2_threshold_real(dof, p);
                assert!(
                    (chi2_log_sf_real(t, dof) - p.ln()).abs() < 1e-9,
                    "{dof} {p}"
                );
            }
        }
        // χ²(0.999) with 10 dof = 29.588; 1 dof at p = 0.05: 3.8415 (1.95996²).
        assert!((chi2_threshold_real(10.0, 1e-3) - 29.588).abs() < 0.005);
        assert!((chi2_threshold_real(1.0, 0.05) - 1.959_964f64.powi(2)).abs() < 1e-4);
        // Scaled: mean and variance of 2c dof give the plain χ² threshold.
        let plain = chi2_threshold(50, 1e-6);
        assert!((scaled_chi2_threshold(100.0, 200.0, 1e-6) - plain).abs() < 1e-8 * plain);
        // S = 10 χ²_20 (mean 200, variance 4000): ten times the 20-dof threshold.
        let t = scaled_chi2_threshold(200.0, 4000.0, 1e-6);
        assert!((t - 10.0 * chi2_threshold(10, 1e-6)).abs() < 1e-8 * t);
    }
}
