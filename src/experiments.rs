//! Headless runs of scenarios, and the paper's Table I.

use std::time::Instant;

use serde::Serialize;

use crate::backend::BackendFault;
use crate::backend::sim::SimulatedGantry;
use crate::control::ControllerKind;
use crate::control_loop::ControlLoop;
use crate::metrics::{self, SignalSource, TransitionMetrics};
use crate::operator::OperatorAction;
use crate::params::{FileError, Preset};
use crate::record::{Event, Record};
use crate::safety::Fault;
use crate::scenario::{RunSetup, Scenario};
use crate::verdict::{self, Expectations, Verdict};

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
    /// `stable`, what it was judged on, and the reasons when it is not.
    #[serde(flatten)]
    pub verdict: Verdict,
    /// The first fault stop of the run (a limit, the watchdog), if any.
    pub fault: Option<String>,
    /// Whether the backend reported the plant's true signals (a simulation does, a real machine
    /// cannot); without them `transitions` is empty and only the estimates are measured.
    pub truth_available: bool,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// CPU time of the run's thread over the same loop (Linux; `None` elsewhere and over the
    /// link): `sim_time_s / cpu_time_s` is the speed on one core, whatever else the machine runs.
    pub cpu_time_s: Option<f64>,
    /// Metrics of each switch to AutM from the true plant signals (empty without truth).
    pub transitions: Vec<TransitionMetrics>,
    /// The same, from the controller's estimates (measured position, F̂_en): what the paper's
    /// robot, with one F/T sensor at the wrist, could measure.
    pub transitions_estimated: Vec<TransitionMetrics>,
}

impl RunSummary {
    /// The first switch to AutM, from the truth.
    pub fn first(&self) -> Option<&TransitionMetrics> {
        self.transitions.first()
    }

    /// The first switch to AutM, from the controller's estimates.
    pub fn first_estimated(&self) -> Option<&TransitionMetrics> {
        self.transitions_estimated.first()
    }

    /// The first switch to AutM on the chosen measure.
    pub fn first_on(&self, source: SignalSource) -> Option<&TransitionMetrics> {
        match source {
            SignalSource::Truth => self.first(),
            SignalSource::Estimate => self.first_estimated(),
        }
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
    let cpu_started = thread_cpu_time_s();
    for _ in 0..steps {
        record.samples.push(control.step()?);
    }
    record.events = Event::all_of(control.events());
    let wall_time_s = started.elapsed().as_secs_f64();
    let cpu_time_s = thread_cpu_time_s().zip(cpu_started).map(|(end, start)| end - start);
    let mut outcome = summarize(setup, kind, record, wall_time_s, None);
    outcome.summary.cpu_time_s = cpu_time_s;
    Ok(outcome)
}

/// CPU time of the calling thread: on a shared, loaded machine the speed of a run on one core,
/// where the wall time also counts the time the thread waited for a core.
fn thread_cpu_time_s() -> Option<f64> {
    #[cfg(target_os = "linux")]
    {
        let mut now = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: `now` is a valid, writable timespec; the call only writes it.
        let status = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut now) };
        (status == 0).then(|| now.tv_sec as f64 + now.tv_nsec as f64 * 1e-9)
    }
    #[cfg(not(target_os = "linux"))]
    {
        None
    }
}

/// What a scenario's script expects of the loop, for the verdict.
pub fn expectations(scenario: &Scenario) -> Expectations {
    Expectations {
        switch_presses_s: scenario
            .operator
            .actions
            .iter()
            .filter(|a| matches!(a, OperatorAction::Switch { .. }))
            .map(OperatorAction::at_s)
            .collect(),
    }
}

/// Computes the summary of a finished record. `end_fault` is a fault stop that ended the run
/// without a sample of its own (the link's watchdog).
pub fn summarize(
    setup: &RunSetup,
    kind: ControllerKind,
    record: Record,
    wall_time_s: f64,
    end_fault: Option<Fault>,
) -> RunOutcome {
    let params = kind.effective_params(&setup.preset.controller);
    let verdict = verdict::judge(&record.samples, &params, &expectations(&setup.scenario), end_fault);
    let truth_available = verdict.judged_on == SignalSource::Truth;
    let summary = RunSummary {
        scenario: setup.scenario.name.clone(),
        controller: kind,
        verdict,
        fault: record
            .samples
            .iter()
            .find_map(|s| s.fault)
            .or(end_fault)
            .map(|f| format!("{} at {:.3} s", f.reason, f.time_s)),
        truth_available,
        sim_time_s: record.samples.len() as f64 * params.sample_time_s,
        wall_time_s,
        cpu_time_s: None,
        transitions: if truth_available {
            metrics::transitions(&record.samples, &params, SignalSource::Truth)
        } else {
            Vec::new()
        },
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

/// One of the paper's experiments: its scenario, its baseline and what the paper reports.
#[derive(Clone, Copy, Debug)]
pub struct Experiment {
    pub name: &'static str,
    pub what: &'static str,
    pub baseline: ControllerKind,
    pub scenario_file: &'static str,
    pub paper_proposed: &'static str,
    pub paper_baseline: &'static str,
}

/// The three experiments of the paper with their baselines.
pub const EXPERIMENTS: [Experiment; 3] = [
    Experiment {
        name: "exp1",
        what: "position-maintaining axis X",
        baseline: ControllerKind::ForcePosition,
        scenario_file: "exp1.json",
        paper_proposed: "0 mm",
        paper_baseline: "5.82 mm with oscillation",
    },
    Experiment {
        name: "exp2",
        what: "contacting axis Z",
        baseline: ControllerKind::Vac,
        scenario_file: "exp2.json",
        paper_proposed: "5.20 N drop, 2.05 s oscillation, 1.5 N error",
        paper_baseline: "17.21 N drop",
    },
    Experiment {
        name: "exp3",
        what: "phone assembly, 30 s hold",
        baseline: ControllerKind::Vac,
        scenario_file: "exp3.json",
        paper_proposed: "0.1 mm, 3.75 N overshoot, 2.28 s, 2.63 %",
        paper_baseline: "N/A",
    },
];

/// Why Table I could not be produced.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error(transparent)]
    Scenario(#[from] FileError),
    #[error("{experiment} with {controller}: {fault}")]
    Run {
        experiment: &'static str,
        controller: ControllerKind,
        fault: Box<BackendFault>,
    },
}

/// Runs Table I with `preset` (the six runs in parallel).
pub fn table1(preset: &Preset) -> Result<Vec<TableRow>, TableError> {
    use rayon::prelude::*;
    EXPERIMENTS
        .par_iter()
        .map(|e| {
            let setup = RunSetup {
                preset: preset.clone(),
                scenario: Scenario::shipped(e.scenario_file)?,
            };
            let run_with = |controller| {
                run(&setup, controller).map_err(|fault| TableError::Run {
                    experiment: e.name,
                    controller,
                    fault: Box::new(fault),
                })
            };
            let (proposed, baseline) = rayon::join(|| run_with(ControllerKind::Proposed), || run_with(e.baseline));
            Ok(TableRow {
                experiment: e.name,
                what: e.what,
                paper_proposed: e.paper_proposed,
                paper_baseline: e.paper_baseline,
                proposed: proposed?.summary,
                baseline: baseline?.summary,
            })
        })
        .collect()
}
