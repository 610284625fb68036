//! Progress of a long command on stderr: an indicatif bar when stderr is a terminal, otherwise a
//! plain line every `FOV_PROGRESS_EVERY_S` seconds (default 5), so that CI logs and `2>log` see it
//! too. Nothing is shown before `show_after` has passed (a short run prints no progress), nor
//! with `quiet`. stdout is never touched.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Progress of `done` out of `total` units (runs, steps).
pub struct Progress {
    /// `fov run`, `fov campaign`: the plain line's prefix.
    who: &'static str,
    /// `runs`, `steps`.
    unit: &'static str,
    quiet: bool,
    show_after: Duration,
    terminal: bool,
    bar: Option<ProgressBar>,
    start: Instant,
    /// Units present before this invocation did anything (from the first report).
    base: Option<u64>,
    every: Duration,
    last_line: Instant,
}

impl Progress {
    /// Progress for `who`, counted in `unit`, shown once `show_after` has passed.
    pub fn new(who: &'static str, unit: &'static str, show_after: Duration, quiet: bool) -> Self {
        let every = env_seconds("FOV_PROGRESS_EVERY_S").unwrap_or(Duration::from_secs(5));
        let now = Instant::now();
        Self {
            who,
            unit,
            quiet,
            show_after,
            terminal: std::io::stderr().is_terminal(),
            bar: None,
            start: now,
            base: None,
            every,
            last_line: now,
        }
    }

    /// Reports `done` of `total`.
    pub fn update(&mut self, done: u64, total: u64) {
        let base = *self.base.get_or_insert(done);
        let elapsed = self.start.elapsed();
        if self.quiet || elapsed < self.show_after {
            return;
        }
        let secs = elapsed.as_secs_f64();
        let new = done.saturating_sub(base);
        let rate = if secs > 0.0 { new as f64 / secs } else { 0.0 };
        let left = total.saturating_sub(done);
        let eta = if left == 0 {
            "done".to_string()
        } else if rate > 0.0 {
            format!("ETA {}", duration_text(left as f64 / rate))
        } else {
            "ETA unknown".to_string()
        };
        let msg = format!("{} {}/s, {eta}", rate_text(rate), self.unit);
        if self.terminal {
            let unit = self.unit;
            let bar = self.bar.get_or_insert_with(|| {
                let bar = ProgressBar::new(total);
                bar.set_style(
                    ProgressStyle::with_template(&format!(
                        "{{bar:32}} {{pos}}/{{len}} {unit}  {{msg}}"
                    ))
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
                );
                bar
            });
            bar.set_length(total);
            bar.set_position(done);
            bar.set_message(msg);
        } else if new > 0 && self.last_line.elapsed() >= self.every {
            let pct = if total > 0 {
                100.0 * done as f64 / total as f64
            } else {
                100.0
            };
            eprintln!(
                "{}: {done}/{total} {} ({pct:.1}%), {msg}",
                self.who, self.unit
            );
            self.last_line = Instant::now();
        }
    }

    /// Clears the bar, if one was drawn.
    pub fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

/// A duration in seconds from the environment variable `var`, when it holds a finite number
/// ≥ 0 (anything else leaves the default).
pub fn env_seconds(var: &str) -> Option<Duration> {
    std::env::var(var)
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s >= 0.0 && *s <= 1e9)
        .map(Duration::from_secs_f64)
}

/// `3.4`, `340`, `3.4e4`: a rate in at most about four characters of digits.
fn rate_text(r: f64) -> String {
    if r < 10.0 {
        format!("{r:.1}")
    } else if r < 1e4 {
        format!("{r:.0}")
    } else {
        format!("{r:.1e}")
    }
}

/// `42 s`, `3 min 20 s`, `2 h 05 min`.
pub fn duration_text(s: f64) -> String {
    let s = s.round().max(0.0) as u64;
    if s < 60 {
        format!("{s} s")
    } else if s < 3600 {
        format!("{} min {:02} s", s / 60, s % 60)
    } else {
        format!("{} h {:02} min", s / 3600, (s % 3600) / 60)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_and_rates_read_well() {
        assert_eq!(duration_text(42.4), "42 s");
        assert_eq!(duration_text(200.0), "3 min 20 s");
        assert_eq!(duration_text(7500.0), "2 h 05 min");
        assert_eq!(rate_text(3.42), "3.4");
        assert_eq!(rate_text(340.2), "340");
        assert_eq!(rate_text(34000.0), "3.4e4");
    }
}
