//! The online noise estimate of one residual (`[detector] noise = "estimated"`, docs/model.md).
//!
//! A residual $r_k \in \mathbb R^2$ is modelled, without faults, as zero-mean Gaussian noise
//! whose two axes are independent AR(1) sequences of variance σ² and lag-one correlation
//! ρ ≥ 0 (white noise is ρ = 0; noise held for T samples and Gauss–Markov noise are matched
//! by their lag-one correlation). The estimate learns σ² and ρ from the windows of the test:
//!
//! * **Per window** (c samples, P of them following their predecessor without a gap), the
//!   mean-removed moments per axis sample
//!   $$v_w = \frac{1}{2c}\sum_k \lVert r_k - \bar r\rVert^2, \qquad
//!   \gamma_w = \frac{1}{2P}\sum_{k\ \mathrm{follows}\ k-1} (r_k - \bar r)\cdot(r_{k-1} - \bar r),$$
//!   so that a bias or a drift slow against the window does not enter the level. Their
//!   expectations for AR(1) are $\sigma^2(1 - V/c)$ and $\sigma^2(\rho - V/c)$, with
//!   $V(\rho, c) = 1 + 2\sum_{d=1}^{c-1}(1 - d/c)\rho^d
//!   = \frac{1+\rho}{1-\rho} - \frac{2\rho(1-\rho^c)}{c(1-\rho)^2}$ (c·Var r̄ / σ²).
//! * **Pooled** over the windows learnt from, with a forgetting factor λ = 1 − 1/[`MEMORY_WINDOWS`]:
//!   $\bar v = \sum\lambda^{\cdot} c_w v_w / \sum\lambda^{\cdot} c_w$, likewise $\bar\gamma$ over
//!   the pairs, and $\bar c$ the mean window. ρ̂ solves
//!   $\bar\gamma/\bar v = (\rho - V/\bar c)/(1 - V/\bar c)$ on $[0, \rho_{max}]$ (bisection), and
//!   $\hat\sigma^2 = \bar v/(1 - V(\hat\rho, \bar c)/\bar c)$, at least
//!   ([`FLOOR_SIGMA_FACTOR`] σ₀)².
//! * **Robustness.** A window is learnt from only if it did not fire, the residual was not
//!   frozen (an alarm on it standing), and neither happened in the [`HOLD_WINDOWS`] windows
//!   after it (the onset of an attack, before it fires, is not learnt); a window's $v_w$ is
//!   clipped to [`GROWTH_MAX`] times the pooled level, which bounds how fast σ̂ may grow.
//! * **Warm-up.** Until [`WARM_UP_WINDOWS`] windows have been learnt from, the test uses the
//!   prior σ = [`PRIOR_SIGMA_FACTOR`] σ₀ and ρ = ρ_max (σ₀ the configured level); the pooled
//!   moments start with [`PRIOR_WINDOWS`] windows of that prior, which the forgetting factor
//!   washes out.
//!
//! **Test.** With $S = \sum_k \lVert r_k\rVert^2/\hat\sigma^2$ over c samples, AR(1) gives
//! $\mathbb E S = 2c$ and $\operatorname{Var} S = 4\sum_{k,l} q^{|k-l|}
//! = 4\left[c\frac{1+q}{1-q} - \frac{2q(1-q^c)}{(1-q)^2}\right]$, $q = \hat\rho^2$, and S is
//! compared with the scaled χ² of that mean and variance (real degrees of freedom
//! $\nu = 2(\mathbb ES)^2/\operatorname{Var}S$, [`super::chi2::scaled_chi2_threshold`]), the
//! variance widened by the estimate's own uncertainty, $(\mathbb ES)^2 \cdot 2/N$ with
//! $N = 2\sum\lambda^{\cdot}c_w\,(1-q)/(1+q)$ the independent axis samples behind σ̂² (the
//! delta method for $S\sigma^2/\hat\sigma^2$; none while the prior holds). A
//! window with gaps is treated as c consecutive samples, which overstates the variance of S
//! (conservative).

use super::chi2::scaled_chi2_threshold;
use nalgebra::Vector2;

/// The prior's standard deviation over the configured one.
pub const PRIOR_SIGMA_FACTOR: f64 = 2.0;
/// The strongest correlation supported: ρ_max = exp(−dt / this) (s).
pub const CORRELATION_TIME_MAX_S: f64 = 0.15;
/// Windows learnt from before the estimate replaces the prior.
pub const WARM_UP_WINDOWS: u32 = 10;
/// Weight of the prior in the pooled moments, in windows.
pub const PRIOR_WINDOWS: f64 = 5.0;
/// Memory of the pooled moments, in windows (λ = 1 − 1/this).
pub const MEMORY_WINDOWS: f64 = 50.0;
/// Windows that must follow a window quietly before it is learnt from.
pub const HOLD_WINDOWS: usize = 2;
/// Largest window level over the pooled level that enters the pool.
pub const GROWTH_MAX: f64 = 3.0;
/// The smallest σ̂ over the configured σ₀.
pub const FLOOR_SIGMA_FACTOR: f64 = 0.25;
/// Samples a window needs to be learnt from.
pub const MIN_SAMPLES: u32 = 8;

/// A window's mean-removed moments (module docs), weighted by its counts.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    samples: f64,
    var: f64,
    pairs: f64,
    cov: f64,
}

/// c·Var(r̄)/σ² of c consecutive AR(1) samples of lag-one correlation ρ (module docs).
fn mean_variance_factor(rho: f64, c: f64) -> f64 {
    if rho <= 0.0 {
        return 1.0;
    }
    let one = 1.0 - rho;
    (1.0 + rho) / one - 2.0 * rho * (1.0 - rho.powf(c)) / (c * one * one)
}

/// The sums of a window (the open one, or one set aside while its decision waits).
#[derive(Debug, Clone, Copy)]
struct WindowSums {
    count: u32,
    sum: Vector2<f64>,
    sq: f64,
    pairs: u32,
    lag: f64,
    sum_cur: Vector2<f64>,
    sum_prev: Vector2<f64>,
}

impl WindowSums {
    const EMPTY: Self = Self {
        count: 0,
        sum: Vector2::new(0.0, 0.0),
        sq: 0.0,
        pairs: 0,
        lag: 0.0,
        sum_cur: Vector2::new(0.0, 0.0),
        sum_prev: Vector2::new(0.0, 0.0),
    };
}

/// The noise estimate of one residual.
#[derive(Debug, Clone)]
pub struct NoiseEstimate {
    prior_var: f64,
    floor_var: f64,
    rho_max: f64,
    window_steps: f64,
    /// The open window's sums.
    open: WindowSums,
    prev: Vector2<f64>,
    has_prev: bool,
    /// A window whose decision waits (over a network), set aside by [`NoiseEstimate::set_aside`].
    aside: Option<WindowSums>,
    // Closed quiet windows waiting for HOLD_WINDOWS quiet successors.
    pending: [Moments; HOLD_WINDOWS],
    pending_len: usize,
    // Pooled moments (forgetting factor) and the window count.
    pool: Moments,
    pool_windows: f64,
    learned: u32,
    var: f64,
    rho: f64,
    /// Independent axis samples behind σ̂² (∞ for the prior).
    n_eff: f64,
    /// The per-test false-alarm probability and the threshold of a full window at it.
    p_test: f64,
    threshold_full: f64,
}

impl NoiseEstimate {
    /// An estimate for a residual of configured per-axis standard deviation `sigma0`, sampled
    /// every `dt_s`, tested over windows of `window_steps` samples at the per-test false-alarm
    /// probability `p_test`.
    pub fn new(sigma0: f64, dt_s: f64, window_steps: u64, p_test: f64) -> Self {
        let mut e = Self {
            prior_var: (PRIOR_SIGMA_FACTOR * sigma0).powi(2),
            floor_var: (FLOOR_SIGMA_FACTOR * sigma0).powi(2),
            rho_max: (-dt_s / CORRELATION_TIME_MAX_S).exp(),
            window_steps: window_steps as f64,
            open: WindowSums::EMPTY,
            prev: Vector2::zeros(),
            has_prev: false,
            aside: None,
            pending: [Moments::default(); HOLD_WINDOWS],
            pending_len: 0,
            pool: Moments::default(),
            pool_windows: 0.0,
            learned: 0,
            var: 0.0,
            rho: 0.0,
            n_eff: f64::INFINITY,
            p_test,
            threshold_full: 0.0,
        };
        e.reset();
        e
    }

    /// Back to the prior, with an empty window.
    pub fn reset(&mut self) {
        let c = self.window_steps;
        let v = mean_variance_factor(self.rho_max, c) / c;
        self.pool = Moments {
            samples: PRIOR_WINDOWS * c,
            var: PRIOR_WINDOWS * c * self.prior_var * (1.0 - v),
            pairs: PRIOR_WINDOWS * (c - 1.0),
            cov: PRIOR_WINDOWS * (c - 1.0) * self.prior_var * (self.rho_max - v),
        };
        self.pool_windows = PRIOR_WINDOWS;
        self.pending_len = 0;
        self.aside = None;
        self.learned = 0;
        self.var = self.prior_var;
        self.rho = self.rho_max;
        self.n_eff = f64::INFINITY;
        self.threshold_full = self.compute_threshold(self.window_steps, self.p_test);
        self.clear_window();
    }

    /// Ends the open window without deciding it (its test's outcome is known later, over a
    /// network) and opens an empty one; [`NoiseEstimate::close_aside`] decides it.
    pub fn set_aside(&mut self) {
        self.aside = Some(self.open);
        self.clear_window();
    }

    /// [`NoiseEstimate::close`] for the window set aside, leaving the open one as it is (the
    /// open one when none is set aside).
    pub fn close_aside(&mut self, fired: bool, frozen: bool) {
        let Some(aside) = self.aside.take() else {
            return self.close(fired, frozen);
        };
        let (open, prev, has_prev) = (self.open, self.prev, self.has_prev);
        self.open = aside;
        self.close(fired, frozen);
        self.open = open;
        self.prev = prev;
        self.has_prev = has_prev;
    }

    fn clear_window(&mut self) {
        self.open = WindowSums::EMPTY;
        self.has_prev = false;
    }

    /// Adds a sample to the open window; `follows` says whether it is the sample right after
    /// the previous one pushed (no gap), so that the pair counts for the correlation.
    #[inline]
    pub fn push(&mut self, r: Vector2<f64>, follows: bool) {
        if follows && self.has_prev {
            self.open.pairs += 1;
            self.open.lag += r.dot(&self.prev);
            self.open.sum_cur += r;
            self.open.sum_prev += self.prev;
        }
        self.open.count += 1;
        self.open.sum += r;
        self.open.sq += r.norm_squared();
        self.prev = r;
        self.has_prev = true;
    }

    /// Closes the window: `fired` if its test fired, `frozen` if an alarm on the residual
    /// stands. Quiet windows are learnt from once `HOLD_WINDOWS` (2) quiet windows followed them;
    /// a loud one discards the waiting ones.
    pub fn close(&mut self, fired: bool, frozen: bool) {
        if fired || frozen {
            self.pending_len = 0;
        } else if self.open.count >= MIN_SAMPLES && self.open.pairs >= MIN_SAMPLES / 2 {
            let n = f64::from(self.open.count);
            let p = f64::from(self.open.pairs);
            let m = self.open.sum / n;
            let var = (self.open.sq - self.open.sum.norm_squared() / n).max(0.0) / (2.0 * n);
            let cov = (self.open.lag - m.dot(&(self.open.sum_cur + self.open.sum_prev))
                + p * m.norm_squared())
                / (2.0 * p);
            if self.pending_len == HOLD_WINDOWS {
                let oldest = self.pending[0];
                self.pending.copy_within(1.., 0);
                self.pending_len -= 1;
                self.learn(oldest);
            }
            self.pending[self.pending_len] = Moments {
                samples: n,
                var,
                pairs: p,
                cov,
            };
            self.pending_len += 1;
        }
        self.clear_window();
    }

    /// Pools one window's moments (growth-bounded) and solves for σ̂² and ρ̂.
    fn learn(&mut self, w: Moments) {
        let level = self.pool.var / self.pool.samples;
        let clip = if w.var > GROWTH_MAX * level {
            GROWTH_MAX * level / w.var
        } else {
            1.0
        };
        let (var, cov) = (
            w.var * clip,
            (w.cov * clip).clamp(-w.var * clip, w.var * clip),
        );
        let keep = 1.0 - 1.0 / MEMORY_WINDOWS;
        self.pool.samples = keep * self.pool.samples + w.samples;
        self.pool.var = keep * self.pool.var + w.samples * var;
        self.pool.pairs = keep * self.pool.pairs + w.pairs;
        self.pool.cov = keep * self.pool.cov + w.pairs * cov;
        self.pool_windows = keep * self.pool_windows + 1.0;
        self.learned = self.learned.saturating_add(1);
        if self.learned >= WARM_UP_WINDOWS {
            let (var, rho) = self.solve();
            self.var = var;
            self.rho = rho;
            let q = rho * rho;
            self.n_eff = 2.0 * self.pool.samples * (1.0 - q) / (1.0 + q);
            self.threshold_full = self.compute_threshold(self.window_steps, self.p_test);
        }
    }

    /// σ̂² and ρ̂ of the pooled moments (module docs).
    fn solve(&self) -> (f64, f64) {
        let v = self.pool.var / self.pool.samples;
        let ratio = if self.pool.pairs > 0.0 && v > 0.0 {
            self.pool.cov / self.pool.pairs / v
        } else {
            0.0
        };
        let c = (self.pool.samples / self.pool_windows).max(f64::from(MIN_SAMPLES));
        let shape = |rho: f64| {
            let f = mean_variance_factor(rho, c) / c;
            (rho - f) / (1.0 - f).max(0.05)
        };
        let rho = if ratio >= shape(self.rho_max) {
            self.rho_max
        } else if ratio <= shape(0.0) {
            0.0
        } else {
            let (mut lo, mut hi) = (0.0, self.rho_max);
            for _ in 0..48 {
                let mid = 0.5 * (lo + hi);
                if shape(mid) < ratio {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        let denom = (1.0 - mean_variance_factor(rho, c) / c).max(0.05);
        ((v / denom).max(self.floor_var), rho)
    }

    /// Whether the estimate has replaced the prior.
    pub fn warmed_up(&self) -> bool {
        self.learned >= WARM_UP_WINDOWS
    }

    /// The variance scale σ̂² per axis that divides the window energy.
    #[inline]
    pub fn variance(&self) -> f64 {
        self.var
    }

    /// The lag-one correlation ρ̂ the threshold assumes.
    pub fn correlation(&self) -> f64 {
        self.rho
    }

    /// The threshold on $S = \sum\lVert r\rVert^2/\hat\sigma^2$ of a window of `c` samples at the
    /// per-test false-alarm probability `p` (module docs); a full window at the configured
    /// probability reads the value computed when the estimate last changed.
    pub fn threshold(&self, c: u32, p: f64) -> f64 {
        let c = f64::from(c.max(1));
        if c == self.window_steps && p == self.p_test {
            return self.threshold_full;
        }
        self.compute_threshold(c, p)
    }

    fn compute_threshold(&self, c: f64, p: f64) -> f64 {
        let q = self.rho * self.rho;
        let sum = if q > 0.0 {
            c * (1.0 + q) / (1.0 - q) - 2.0 * q * (1.0 - q.powf(c)) / ((1.0 - q) * (1.0 - q))
        } else {
            c
        };
        let mean = 2.0 * c;
        scaled_chi2_threshold(mean, 4.0 * sum + mean * mean * 2.0 / self.n_eff, p)
    }
}

#[cfg(test)]
#[path = "estimate_tests.rs"]
mod tests;
