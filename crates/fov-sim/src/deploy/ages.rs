//! The command ages of a deployment in constant memory: a histogram of logarithmic bins, 1 %
//! wide, so that a quantile is known to within 1 % whatever the run's length.

use serde::Serialize;

/// Bins per factor e of age: the bin of age a (ns) is ⌊ln(a) · BINS_PER_E⌋, 1/100.5 of e wide,
/// i.e. a relative width of e^(1/100.5) − 1 ≈ 1.0 %.
const BINS_PER_E: f64 = 100.5;
/// Bins: ages from 1 ns to e^(2400/100.5) ns ≈ 2.3e10 ns (23 s); longer ages go in the last.
const BINS: usize = 2400;

/// A command's age statistics.
#[derive(Debug, Clone)]
pub struct Ages {
    bins: Vec<u64>,
    count: u64,
    max_s: f64,
}

/// `command_age_s` of the summary: quantiles of the age of the command the world integrates
/// with, from the moment the world sent the measurement the command answers (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AgeSummary {
    /// Median (the upper edge of its 1 % bin).
    pub p50: f64,
    /// 99th percentile (the upper edge of its 1 % bin).
    pub p99: f64,
    /// Largest, exactly.
    pub max: f64,
    /// Ages counted (robots × steps with a command).
    pub count: u64,
}

impl Default for Ages {
    fn default() -> Self {
        Self {
            bins: vec![0; BINS],
            count: 0,
            max_s: 0.0,
        }
    }
}

impl Ages {
    /// Counts an age of `age_s` seconds.
    pub fn add(&mut self, age_s: f64) {
        let ns = (age_s * 1e9).max(1.0);
        let bin = ((ns.ln() * BINS_PER_E) as usize).min(BINS - 1);
        self.bins[bin] += 1;
        self.count += 1;
        self.max_s = self.max_s.max(age_s);
    }

    /// The upper edge (s) of the bin holding the q-quantile (`q` in (0, 1]), capped at the
    /// largest age; 0 when nothing was counted.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((q * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (b, &c) in self.bins.iter().enumerate() {
            seen += c;
            if seen >= rank {
                let upper_s = ((b + 1) as f64 / BINS_PER_E).exp() * 1e-9;
                return upper_s.min(self.max_s);
            }
        }
        self.max_s
    }

    /// p50, p99 and the largest.
    pub fn summary(&self) -> AgeSummary {
        AgeSummary {
            p50: self.quantile(0.5),
            p99: self.quantile(0.99),
            max: self.max_s,
            count: self.count,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_within_one_percent_of_the_exact_ones() {
        let mut a = Ages::default();
        // 1..=1000 ms: the exact p50 is 500 ms, p99 990 ms.
        for k in 1..=1000 {
            a.add(f64::from(k) * 1e-3);
        }
        let s = a.summary();
        assert!((s.p50 / 0.5 - 1.0).abs() <= 0.011, "{s:?}");
        assert!(s.p50 >= 0.5, "an upper edge: {s:?}");
        assert!((s.p99 / 0.99 - 1.0).abs() <= 0.011, "{s:?}");
        assert_eq!(s.max, 1.0);
        assert_eq!(s.count, 1000);
        assert_eq!(Ages::default().summary().p99, 0.0);
        // One age: every quantile is it.
        let mut one = Ages::default();
        one.add(0.0123);
        assert_eq!(one.quantile(0.5), 0.0123);
    }
}
