//! The machine's own clock, as measured: the period error of every tick (|actual − nominal|
//! interval between two tick starts) and the control steps that ran more than one period after
//! their deadline. Both stand-in modes report it, so the desktop loop and the tuner mode can be
//! set side by side. Recording does not allocate: the errors go to a buffer sized for the run.

use std::time::{Duration, Instant};

use serde::Serialize;

/// The period statistics of a run of ticks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct TickSummary {
    /// Periods measured.
    pub periods: u64,
    /// Ticks that started more than one period after their deadline (their step was late by a
    /// whole sample: on a real target, a missed control step).
    pub late_ticks: u64,
    pub period_error_p50_s: f64,
    pub period_error_p99_s: f64,
    pub period_error_max_s: f64,
}

/// Records tick starts against their deadlines.
#[derive(Debug)]
pub struct TickTimer {
    period: Duration,
    last_start: Option<Instant>,
    /// Period errors, s, up to the capacity given at creation (later ones only count in `max`).
    errors: Vec<f32>,
    late_ticks: u64,
    periods: u64,
    max_error_s: f64,
}

impl TickTimer {
    /// A timer for ticks of `period`, keeping up to `capacity` errors for the quantiles.
    pub fn new(period: Duration, capacity: usize) -> Self {
        Self {
            period,
            last_start: None,
            errors: Vec::with_capacity(capacity),
            late_ticks: 0,
            periods: 0,
            max_error_s: 0.0,
        }
    }

    /// A tick due at `deadline` started now.
    pub fn record(&mut self, deadline: Instant) {
        let now = Instant::now();
        if now.saturating_duration_since(deadline) > self.period {
            self.late_ticks += 1;
        }
        if let Some(last) = self.last_start.replace(now) {
            let error_s = ((now - last).as_secs_f64() - self.period.as_secs_f64()).abs();
            self.periods += 1;
            self.max_error_s = self.max_error_s.max(error_s);
            if self.errors.len() < self.errors.capacity() {
                self.errors.push(error_s as f32);
            }
        }
    }

    /// Ticks late by more than a period so far.
    pub fn late_ticks(&self) -> u64 {
        self.late_ticks
    }

    /// The largest period error so far, s.
    pub fn max_error_s(&self) -> f64 {
        self.max_error_s
    }

    /// The statistics (sorts a copy of the errors: call it after the run).
    pub fn summary(&self) -> TickSummary {
        let mut sorted = self.errors.clone();
        sorted.sort_by(f32::total_cmp);
        let quantile = |fraction: f64| {
            if sorted.is_empty() {
                return 0.0;
            }
            let rank = ((fraction * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
            f64::from(sorted[rank - 1])
        };
        TickSummary {
            periods: self.periods,
            late_ticks: self.late_ticks,
            period_error_p50_s: quantile(0.50),
            period_error_p99_s: quantile(0.99),
            period_error_max_s: self.max_error_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tick_more_than_a_period_after_its_deadline_is_late_and_its_error_counts() {
        let period = Duration::from_millis(2);
        let mut timer = TickTimer::new(period, 16);
        let start = Instant::now();
        timer.record(start);
        std::thread::sleep(Duration::from_millis(7));
        timer.record(start + period);
        let summary = timer.summary();
        assert_eq!(summary.late_ticks, 1);
        assert_eq!(summary.periods, 1);
        assert!(summary.period_error_max_s >= 0.005, "{summary:?}");
        assert_eq!(summary.period_error_p99_s as f32, summary.period_error_max_s as f32);
    }
}
