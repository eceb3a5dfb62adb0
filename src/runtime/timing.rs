//! The control period's statistics: a fixed histogram of the period error (p50/p99 without
//! allocating on the control thread) and the [`TimingStats`] the status reports.

/// The |actual − nominal| period error histogram's resolution and range.
const JITTER_BIN_S: f64 = 1.0e-6;
const JITTER_BINS: usize = 50_000;

/// Statistics of the wall-clock period.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TimingStats {
    /// Periods measured.
    pub periods: u64,
    pub period_error_p50_s: f64,
    pub period_error_p99_s: f64,
    pub period_error_max_s: f64,
    /// Steps that ended after the next deadline.
    pub overruns: u64,
    /// Periods that passed with no step at all.
    pub missed_steps: u64,
    /// Longest time one cycle (commands + step + publishing) took.
    pub max_cycle_s: f64,
    /// Wall time the statistics cover.
    pub wall_s: f64,
}

/// Fixed-size histogram of the period error.
pub(super) struct JitterHistogram {
    bins: Vec<u32>,
    pub(super) count: u64,
    pub(super) max_s: f64,
}

impl JitterHistogram {
    pub(super) fn new() -> Self {
        Self {
            bins: vec![0; JITTER_BINS + 1],
            count: 0,
            max_s: 0.0,
        }
    }

    pub(super) fn clear(&mut self) {
        self.bins.iter_mut().for_each(|b| *b = 0);
        self.count = 0;
        self.max_s = 0.0;
    }

    pub(super) fn add(&mut self, error_s: f64) {
        let bin = ((error_s / JITTER_BIN_S) as usize).min(JITTER_BINS);
        self.bins[bin] = self.bins[bin].saturating_add(1);
        self.count += 1;
        self.max_s = self.max_s.max(error_s);
    }

    /// Upper edge of the bin holding the `fraction` quantile.
    pub(super) fn quantile_s(&self, fraction: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = (fraction * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (index, &n) in self.bins.iter().enumerate() {
            seen += n as u64;
            if seen >= rank {
                return ((index + 1) as f64 * JITTER_BIN_S).min(self.max_s);
            }
        }
        self.max_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_histogram_quantiles_bound_the_errors() {
        let mut h = JitterHistogram::new();
        for i in 0..100 {
            h.add(i as f64 * 1e-6);
        }
        assert!((h.quantile_s(0.5) - 50e-6).abs() <= 1.01e-6, "{}", h.quantile_s(0.5));
        assert!((h.quantile_s(0.99) - 99e-6).abs() <= 1.01e-6);
        assert_eq!(h.max_s, 99e-6);
    }
}
