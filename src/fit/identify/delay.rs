//! The actuation delay, a whole number of samples, fitted by a scan: the continuous fit runs
//! once per delay in the range (`--fit actuation_delay_samples=LO..HI`, 0 ..= 3 by default) and
//! the delay whose fit leaves the smallest residual, measured in floors and summed over the
//! fitted axes, wins. A delay a sample off shifts every torque by 2 ms against the forces, which
//! the masses would otherwise absorb.

use serde::Serialize;

use super::{FitOptions, FitParam, FittedValue, Identification, IdentifyError, Trace, Watch, fit_all};
use crate::sim::plant::params::MAX_ACTUATION_DELAY_SAMPLES;
use crate::sim::scenario::Scenario;

/// The key of the delay in `--fit`.
pub const DELAY_KEY: &str = "actuation_delay_samples";

/// The delays scanned when `--fit actuation_delay_samples` gives no range.
pub const DEFAULT_DELAYS: (u32, u32) = (0, 3);

/// One delay of the scan and how well its fit explains the log.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DelayTrial {
    pub delay_samples: u32,
    /// Σ over the fitted axes of (residual / floor)².
    pub residual_in_floors: f64,
}

/// `--fit actuation_delay_samples[=LO..HI]` (with or without `plant.`): the delays to scan;
/// `None` for any other key.
pub fn parse_delay_fit(text: &str) -> Option<Result<(u32, u32), IdentifyError>> {
    let (key, range) = match text.split_once('=') {
        Some((key, range)) => (key.trim(), Some(range.trim())),
        None => (text.trim(), None),
    };
    if key.strip_prefix("plant.").unwrap_or(key) != DELAY_KEY {
        return None;
    }
    let error = |message: String| IdentifyError::Fit {
        key: key.into(),
        message,
    };
    let Some(range) = range else {
        return Some(Ok(DEFAULT_DELAYS));
    };
    let bounds = range
        .split_once("..")
        .and_then(|(lo, hi)| Some((lo.trim().parse::<u32>().ok()?, hi.trim().parse::<u32>().ok()?)));
    Some(match bounds {
        Some((lo, hi)) if lo <= hi && hi <= MAX_ACTUATION_DELAY_SAMPLES => Ok((lo, hi)),
        _ => Err(error(format!(
            "`{range}`: expected LO..HI, whole samples with LO ≤ HI ≤ {MAX_ACTUATION_DELAY_SAMPLES}"
        ))),
    })
}

/// Fits `params` once per delay of `delays` and keeps the best.
pub(super) fn scan(
    base: &Scenario,
    trace: &Trace,
    params: &[FitParam],
    options: &FitOptions,
    (lowest, highest): (u32, u32),
    watch: &Watch,
) -> Result<Identification, IdentifyError> {
    let mut trials = Vec::new();
    let mut best: Option<(f64, Identification)> = None;
    let mut evaluations = 0;
    for delay in lowest..=highest {
        let mut scenario = base.clone();
        scenario.plant.actuation_delay_samples = delay;
        let fit = fit_all(&scenario, trace, params, options, watch)?;
        evaluations += fit.cost_evaluations;
        let score: f64 = fit
            .residuals
            .iter()
            .filter(|r| r.fitted || params.is_empty())
            .map(|r| (r.rms_after_m / r.floor_m).powi(2))
            .sum();
        trials.push(DelayTrial {
            delay_samples: delay,
            residual_in_floors: score,
        });
        if best.as_ref().is_none_or(|(s, _)| score < *s) {
            best = Some((score, fit));
        }
    }
    let (_, mut result) = best.expect("at least one delay");
    let fitted = result.fitted_plant.actuation_delay_samples;
    // On the scan's edge, and not at a delay's own limit: the best delay may lie beyond.
    let at_bound = lowest < highest
        && ((fitted == lowest && lowest > 0) || (fitted == highest && highest < MAX_ACTUATION_DELAY_SAMPLES));
    result.values.push(FittedValue {
        key: format!("plant.{DELAY_KEY}"),
        initial: base.plant.actuation_delay_samples as f64,
        fitted: fitted as f64,
        uncertainty: None,
        lower: lowest as f64,
        upper: highest as f64,
        at_bound,
    });
    result.verdict = super::verdict::verdict(&result.values, &result.residuals, &result.correlations);
    result.cost_evaluations = evaluations;
    result.delay_scan = trials;
    Ok(result)
}
