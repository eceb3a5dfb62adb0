//! Runs over an operator population and the spread of their metrics: per metric and per
//! measure (the controller's estimate and the simulated truth), the median, the 95th percentile
//! and the worst operator.
//!
//! Percentiles are nearest-rank: of `n` values sorted ascending, the p-th percentile is the
//! value of rank ⌈p/100 · n⌉ (1-based), so it is always a value some operator gave. A metric an
//! operator's run does not have (no settling inside the window, no contact) is counted as
//! missing and left out of the percentiles; the count is reported beside them.

use rayon::prelude::*;
use serde::Serialize;

use crate::control::ControllerKind;
use crate::eval::experiments;
use crate::eval::metrics::{SignalSource, TransitionMetrics};
use crate::eval::verdict::Verdict;
use crate::sim::population::OperatorSample;
use crate::sim::scenario::RunSetup;

/// One operator's run: who it was and what its first switch to AutM gave.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OperatorRow {
    pub operator: OperatorSample,
    pub controller: ControllerKind,
    #[serde(flatten)]
    pub verdict: Verdict,
    pub fault: Option<String>,
    /// The first switch to AutM from the true plant signals.
    pub metrics: Option<TransitionMetrics>,
    /// The same from the controller's estimates.
    pub metrics_estimated: Option<TransitionMetrics>,
    /// D_lat of the run (see [`crate::eval::release_bound`]), N.
    pub unavoidable_release_drop_n: Option<f64>,
}

impl OperatorRow {
    /// The first switch's metrics on `source`.
    pub fn on(&self, source: SignalSource) -> Option<&TransitionMetrics> {
        match source {
            SignalSource::Truth => self.metrics.as_ref(),
            SignalSource::Estimate => self.metrics_estimated.as_ref(),
        }
    }
}

/// Why a population run stopped.
#[derive(Debug, thiserror::Error)]
pub enum PopulationError {
    #[error(transparent)]
    Setup(#[from] crate::common::files::FileError),
    #[error("operator #{index} with {controller}: run stopped: {fault}")]
    Run {
        index: usize,
        controller: ControllerKind,
        fault: Box<crate::host::backend::BackendFault>,
    },
}

/// `setup` with `operator`'s habits in its script.
pub fn setup_for(setup: &RunSetup, operator: &OperatorSample) -> Result<RunSetup, crate::common::files::FileError> {
    let mut with_operator = setup.clone();
    operator.apply(&mut with_operator.scenario)?;
    with_operator.validate()?;
    Ok(with_operator)
}

/// One operator's run of `setup` with `kind` (streamed: no record kept).
pub fn run_operator(
    setup: &RunSetup,
    kind: ControllerKind,
    operator: &OperatorSample,
) -> Result<OperatorRow, PopulationError> {
    let summary =
        experiments::summarize_run(&setup_for(setup, operator)?, kind).map_err(|fault| PopulationError::Run {
            index: operator.index,
            controller: kind,
            fault,
        })?;
    Ok(OperatorRow {
        operator: operator.clone(),
        controller: kind,
        verdict: summary.verdict,
        fault: summary.fault,
        metrics: summary.transitions.into_iter().next(),
        metrics_estimated: summary.transitions_estimated.into_iter().next(),
        unavoidable_release_drop_n: summary.unavoidable_release_drop_n,
    })
}

/// Every operator's run of `setup` with `kind`, on all cores, in the operators' order. The runs
/// share nothing but the read-only setup.
pub fn run_population(
    setup: &RunSetup,
    kind: ControllerKind,
    operators: &[OperatorSample],
) -> Result<Vec<OperatorRow>, PopulationError> {
    operators.par_iter().map(|op| run_operator(setup, kind, op)).collect()
}

/// A metric the spread is taken of: its name, unit and how to read it from the metrics.
#[derive(Clone, Copy, Debug)]
pub struct Metric {
    pub name: &'static str,
    pub unit: &'static str,
    pub read: fn(&TransitionMetrics) -> Option<f64>,
}

/// The metrics of a population report, larger worse for each.
pub const METRICS: [Metric; 5] = [
    Metric {
        name: "force_drop",
        unit: "N",
        read: |m| m.force_drop_n,
    },
    Metric {
        name: "force_overshoot",
        unit: "N",
        read: |m| m.force_overshoot_n,
    },
    Metric {
        name: "position_overshoot",
        unit: "mm",
        read: |m| Some(m.position_overshoot_mm),
    },
    Metric {
        name: "settling_time",
        unit: "s",
        read: |m| m.settling_time_s,
    },
    Metric {
        name: "steady_state_error",
        unit: "%",
        read: |m| m.steady_state_error_pct,
    },
];

/// The nearest-rank `percent`-th percentile of `sorted` (ascending, not empty): the value of
/// rank ⌈percent/100 · n⌉, at least rank 1.
pub fn nearest_rank(sorted: &[f64], percent: f64) -> f64 {
    assert!(!sorted.is_empty(), "a percentile of no values");
    let rank = ((percent / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// The worst operator of a metric: its index and value.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Worst {
    pub operator: usize,
    pub value: f64,
}

/// The spread of one metric on one measure over a population.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Spread {
    pub metric: &'static str,
    pub unit: &'static str,
    pub source: SignalSource,
    /// Operators whose run has the metric.
    pub operators: usize,
    /// Operators whose run does not (no settling, no contact, no switch).
    pub missing: usize,
    pub p50: Option<f64>,
    pub p95: Option<f64>,
    /// The largest value, the first operator to give it on a tie.
    pub worst: Option<Worst>,
}

/// The spread of `metric` on `source` over `rows`.
pub fn spread(rows: &[OperatorRow], metric: &Metric, source: SignalSource) -> Spread {
    let values: Vec<(usize, f64)> = rows
        .iter()
        .filter_map(|row| row.on(source).and_then(metric.read).map(|v| (row.operator.index, v)))
        .collect();
    let mut sorted: Vec<f64> = values.iter().map(|&(_, v)| v).collect();
    sorted.sort_by(f64::total_cmp);
    let worst = values
        .iter()
        .fold(None::<(usize, f64)>, |worst, &(i, v)| match worst {
            Some((_, w)) if w >= v => worst,
            _ => Some((i, v)),
        })
        .map(|(operator, value)| Worst { operator, value });
    Spread {
        metric: metric.name,
        unit: metric.unit,
        source,
        operators: values.len(),
        missing: rows.len() - values.len(),
        p50: (!sorted.is_empty()).then(|| nearest_rank(&sorted, 50.0)),
        p95: (!sorted.is_empty()).then(|| nearest_rank(&sorted, 95.0)),
        worst,
    }
}

/// The spread of every [`METRICS`] entry on both measures, estimate first.
pub fn spreads(rows: &[OperatorRow]) -> Vec<Spread> {
    METRICS
        .iter()
        .flat_map(|m| [SignalSource::Estimate, SignalSource::Truth].map(|source| spread(rows, m, source)))
        .collect()
}

/// A population's report for one controller: how many runs were not stable, and the spreads.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PopulationReport {
    pub controller: ControllerKind,
    pub operators: usize,
    pub unstable: usize,
    pub spreads: Vec<Spread>,
}

impl PopulationReport {
    pub fn of(controller: ControllerKind, rows: &[OperatorRow]) -> Self {
        Self {
            controller,
            operators: rows.len(),
            unstable: rows.iter().filter(|r| !r.verdict.stable).count(),
            spreads: spreads(rows),
        }
    }

    /// The spread of the metric `name` on `source`.
    pub fn get(&self, name: &str, source: SignalSource) -> Option<&Spread> {
        self.spreads.iter().find(|s| s.metric == name && s.source == source)
    }
}

/// Table I's population column for one experiment: each controller's report over the same
/// operators.
#[derive(Clone, Debug, Serialize)]
pub struct TablePopulation {
    pub proposed: PopulationReport,
    pub extended: Option<PopulationReport>,
    pub baseline: PopulationReport,
}

/// Why Table I's population column could not be produced.
#[derive(Debug, thiserror::Error)]
pub enum TablePopulationError {
    #[error(transparent)]
    Scenario(#[from] crate::common::files::FileError),
    #[error("{experiment}: {error}")]
    Run {
        experiment: &'static str,
        error: PopulationError,
    },
}

/// Table I's population column, in the order of [`experiments::EXPERIMENTS`]: the proposed
/// scheme with `preset` (and with `extended`, when given) and each experiment's baseline over
/// `operators`.
pub fn table1_population(
    preset: &crate::params::Preset,
    extended: Option<&crate::params::Preset>,
    operators: &[OperatorSample],
) -> Result<Vec<TablePopulation>, TablePopulationError> {
    experiments::EXPERIMENTS
        .iter()
        .map(|e| {
            let scenario = crate::sim::scenario::Scenario::shipped(e.scenario_file)?;
            let report = |preset: &crate::params::Preset, kind: ControllerKind| {
                let setup = RunSetup {
                    preset: preset.clone(),
                    scenario: scenario.clone(),
                };
                run_population(&setup, kind, operators)
                    .map(|rows| PopulationReport::of(kind, &rows))
                    .map_err(|error| TablePopulationError::Run {
                        experiment: e.name,
                        error,
                    })
            };
            Ok(TablePopulation {
                proposed: report(preset, ControllerKind::Proposed)?,
                extended: extended.map(|x| report(x, ControllerKind::Proposed)).transpose()?,
                baseline: report(preset, e.baseline)?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles_are_values_of_the_population() {
        let sorted = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0];
        // ⌈0.5 · 10⌉ = 5, ⌈0.95 · 10⌉ = 10, ⌈0.01 · 10⌉ = 1.
        assert_eq!(nearest_rank(&sorted, 50.0), 5.0);
        assert_eq!(nearest_rank(&sorted, 95.0), 10.0);
        assert_eq!(nearest_rank(&sorted, 1.0), 1.0);
        assert_eq!(nearest_rank(&sorted, 0.0), 1.0, "rank at least 1");
        assert_eq!(nearest_rank(&[4.0], 95.0), 4.0);
    }
}
