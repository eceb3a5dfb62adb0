//! Headless runs of scenarios, and the paper's Table I.

use std::time::Instant;

use serde::Serialize;

use crate::backend::BackendFault;
use crate::backend::sim::SimulatedGantry;
use crate::control::ControllerKind;
use crate::control_loop::ControlLoop;
use crate::metrics::{self, SignalSource, TransitionMetrics};
use crate::params::Preset;
use crate::record::Record;
use crate::scenario::{RunSetup, Scenario};

/// What a headless run gives.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    pub controller: ControllerKind,
    pub record: Record,
    pub summary: RunSummary,
}

/// The printable result of a run.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    pub scenario: String,
    pub controller: ControllerKind,
    pub stable: bool,
    /// The first fault stop of the run (a limit, the watchdog), if any.
    pub fault: Option<String>,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Metrics of each switch to AutM from the true plant signals.
    pub transitions: Vec<TransitionMetrics>,
    /// The same, from the controller's estimates (measured position, F̂_en).
    pub transitions_estimated: Vec<TransitionMetrics>,
}

impl RunSummary {
    /// The first switch to AutM, from the truth.
    pub fn first(&self) -> Option<&TransitionMetrics> {
        self.transitions.first()
    }
}

/// Runs a scenario in process on the simulated gantry, as fast as the machine allows.
pub fn run(setup: &RunSetup, kind: ControllerKind) -> Result<RunOutcome, BackendFault> {
    let params = setup.preset.controller;
    let dt = params.sample_time_s;
    let backend = SimulatedGantry::from_scenario(&setup.scenario, dt);
    let mut control = ControlLoop::new(Box::new(backend), kind, params);
    let steps = (setup.scenario.duration_s / dt).round() as usize;
    let mut record = Record::with_capacity(steps);
    let started = Instant::now();
    for _ in 0..steps {
        record.samples.push(control.step()?);
    }
    record.events = control.events().to_record_events();
    let wall_time_s = started.elapsed().as_secs_f64();
    Ok(summarize(setup, kind, record, wall_time_s))
}

/// Computes the summary of a finished record.
pub fn summarize(setup: &RunSetup, kind: ControllerKind, record: Record, wall_time_s: f64) -> RunOutcome {
    let params = kind.effective_params(&setup.preset.controller);
    let summary = RunSummary {
        scenario: setup.scenario.name.clone(),
        controller: kind,
        stable: metrics::is_stable(&record.samples),
        fault: record
            .samples
            .iter()
            .find_map(|s| s.fault)
            .map(|f| format!("{} at {:.3} s", f.reason, f.time_s)),
        sim_time_s: record.samples.len() as f64 * params.sample_time_s,
        wall_time_s,
        transitions: metrics::transitions(&record.samples, &params, SignalSource::Truth),
        transitions_estimated: metrics::transitions(&record.samples, &params, SignalSource::Estimate),
    };
    RunOutcome {
        controller: kind,
        record,
        summary,
    }
}

/// One row of Table I: an experiment, its controllers and the paper's numbers.
#[derive(Clone, Debug, Serialize)]
pub struct TableRow {
    pub experiment: &'static str,
    pub what: &'static str,
    pub paper_proposed: &'static str,
    pub paper_baseline: &'static str,
    pub proposed: RunSummary,
    pub baseline: RunSummary,
}

/// The three experiments of the paper with their baselines.
pub const EXPERIMENTS: [(&str, &str, ControllerKind, &str, &str, &str); 3] = [
    (
        "exp1",
        "position-maintaining axis X",
        ControllerKind::ForcePosition,
        "exp1.json",
        "0 mm",
        "5.82 mm with oscillation",
    ),
    (
        "exp2",
        "contacting axis Z",
        ControllerKind::Vac,
        "exp2.json",
        "5.20 N drop, 2.05 s oscillation, 1.5 N error",
        "17.21 N drop",
    ),
    (
        "exp3",
        "phone assembly, 30 s hold",
        ControllerKind::Vac,
        "exp3.json",
        "0.1 mm, 3.75 N overshoot, 2.28 s, 2.63 %",
        "N/A",
    ),
];

/// Runs Table I with `preset` (the six runs in parallel).
pub fn table1(preset: &Preset) -> anyhow::Result<Vec<TableRow>> {
    use rayon::prelude::*;
    EXPERIMENTS
        .par_iter()
        .map(
            |&(experiment, what, baseline_kind, file, paper_proposed, paper_baseline)| {
                let setup = RunSetup {
                    preset: preset.clone(),
                    scenario: Scenario::shipped(file)?,
                };
                let (proposed, baseline) =
                    rayon::join(|| run(&setup, ControllerKind::Proposed), || run(&setup, baseline_kind));
                Ok(TableRow {
                    experiment,
                    what,
                    paper_proposed,
                    paper_baseline,
                    proposed: proposed?.summary,
                    baseline: baseline?.summary,
                })
            },
        )
        .collect()
}
