//! Headless runs of scenarios, and the paper's Table I.

use serde::Serialize;

use crate::common::axes::AxisRole;
use crate::common::cpu_time::ThreadStopwatch;
use crate::common::files::FileError;
use crate::control::{ControllerKind, TARE_MIN_SPEED_M_PER_S};
use crate::eval::metrics::{self, SignalSource, TransitionMetrics};
use crate::eval::record::{Event, Record};
use crate::eval::release_bound::ReleaseBoundMeter;
use crate::eval::verdict::{self, Expectations, PayloadLift, Verdict};
use crate::host::backend::BackendFault;
use crate::host::control_loop::{ControlLoop, Sample};
use crate::host::safety::Fault;
use crate::params::Preset;
use crate::sim::gantry::SimulatedGantry;
use crate::sim::operator::OperatorAction;
use crate::sim::scenario::{RunSetup, Scenario};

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
    /// D_lat: the largest part of the hand's press let go within one sensing-to-acting latency
    /// after a switch to AutM, N (the simulated truth; `None` without truth or a switch): the
    /// drop no controller of this gantry avoids without predicting the hand
    /// ([`release_bound`](crate::eval::release_bound)).
    pub unavoidable_release_drop_n: Option<f64>,
    /// Warnings that do not make the run unstable: a transition in which the passivity observer
    /// saw the controller generate energy (more than [`GENERATED_ENERGY_WARNING_J`]). Not part
    /// of the verdict: a passive controller is sufficient for stability, not necessary, and the
    /// verdict judges what happened, not a sufficient condition.
    pub warnings: Vec<String>,
}

/// Generated energy on the admittance port above which a run warns (rounding stays far below).
pub const GENERATED_ENERGY_WARNING_J: f64 = 1e-6;

/// The passivity warnings of a run's transitions.
fn passivity_warnings(transitions: &[TransitionMetrics]) -> Vec<String> {
    transitions
        .iter()
        .filter_map(|m| {
            let generated = m.energy_generated_j?;
            (generated > GENERATED_ENERGY_WARNING_J).then(|| {
                format!(
                    "not passive: the controller generated {generated:.4} J on its F_ta → ẋ_m port after the switch at {:.3} s",
                    m.switch_time_s
                )
            })
        })
        .collect()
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

/// Runs a scenario in process on the simulated gantry, as fast as the machine allows, and keeps
/// every sample in the outcome's record (about 640 bytes per sample, 1.15 GB per simulated hour:
/// for tests and short runs; [`run_streamed`] keeps none).
pub fn run(setup: &RunSetup, kind: ControllerKind) -> Result<RunOutcome, BackendFault> {
    let steps = (setup.scenario.duration_s / setup.preset.controller.sample_time_s).round() as usize;
    let mut record = Record::with_capacity(steps);
    let run = run_streamed(setup, kind, |sample| {
        record.samples.push(*sample);
        Ok::<(), std::convert::Infallible>(())
    })
    .map_err(|error| *error.into_fault())?;
    record.events = run.events;
    Ok(RunOutcome {
        controller: kind,
        record,
        summary: run.summary,
    })
}

/// A run whose samples went to a sink as they were produced.
#[derive(Clone, Debug)]
pub struct StreamedRun {
    pub summary: RunSummary,
    /// The loop's event log (bounded, [`crate::host::control_loop::EventLog`]).
    pub events: Vec<Event>,
    /// Samples produced.
    pub samples: usize,
}

/// Why a streamed run ended early.
#[derive(Debug, thiserror::Error)]
pub enum StreamError<E: std::error::Error + 'static> {
    #[error(transparent)]
    Backend(Box<BackendFault>),
    /// The sink refused a sample (a CSV that could not be written).
    #[error(transparent)]
    Sink(E),
}

impl StreamError<std::convert::Infallible> {
    /// The backend's fault: a sink that cannot fail leaves no other reason.
    pub fn into_fault(self) -> Box<BackendFault> {
        match self {
            Self::Backend(fault) => fault,
            Self::Sink(never) => match never {},
        }
    }
}

/// The summary of a run streamed to no sink: the metrics and the verdict of [`run`] without
/// keeping any sample (the grid sweeps, `table1` and `tune` need nothing else).
pub fn summarize_run(setup: &RunSetup, kind: ControllerKind) -> Result<RunSummary, Box<BackendFault>> {
    run_streamed(setup, kind, |_| Ok::<(), std::convert::Infallible>(()))
        .map(|run| run.summary)
        .map_err(StreamError::into_fault)
}

/// Runs a scenario in process on the simulated gantry, as fast as the machine allows, handing
/// each sample to `sink` as it is produced (a [`crate::eval::record::CsvWriter`], or nothing) and
/// computing the metrics and the verdict as the run goes ([`RunSummarizer`]): memory does not grow
/// with the length of the run. The summary is the one [`summarize`] gives for the same samples.
pub fn run_streamed<E: std::error::Error + 'static>(
    setup: &RunSetup,
    kind: ControllerKind,
    sink: impl FnMut(&Sample) -> Result<(), E>,
) -> Result<StreamedRun, StreamError<E>> {
    SimulatedRun::new(setup, kind).run_to_end(sink)
}

/// A run on the simulated gantry in progress: the loop, the gantry and the summary so far, all
/// of their state in one value, so that a clone carries on from where the original stands (runs
/// that share their first part fork from it, [`crate::eval::shared_approach`]).
#[derive(Clone)]
pub struct SimulatedRun {
    control: ControlLoop<SimulatedGantry>,
    summarizer: RunSummarizer,
    sample: Sample,
    steps: usize,
}

impl SimulatedRun {
    /// The run of `setup` with `kind`, before its first sample.
    pub fn new(setup: &RunSetup, kind: ControllerKind) -> Self {
        let params = setup.preset.controller;
        let dt = params.sample_time_s;
        let backend = SimulatedGantry::from_scenario(&setup.scenario, dt);
        Self {
            control: ControlLoop::new(Box::new(backend), kind, params),
            summarizer: RunSummarizer::new(setup, kind),
            sample: Sample::default(),
            steps: (setup.scenario.duration_s / dt).round() as usize,
        }
    }

    /// Whether every sample of the scenario's duration has run.
    pub fn is_over(&self) -> bool {
        self.summarizer.samples() >= self.steps
    }

    /// Runs the next sample and adds it to the summary.
    pub fn step(&mut self) -> Result<(), BackendFault> {
        self.control.step_into(&mut self.sample)?;
        self.summarizer.push(&self.sample);
        Ok(())
    }

    /// The sample [`SimulatedRun::step`] ran last.
    pub fn latest_sample(&self) -> &Sample {
        &self.sample
    }

    pub fn gantry(&self) -> &SimulatedGantry {
        self.control.backend()
    }

    pub fn gantry_mut(&mut self) -> &mut SimulatedGantry {
        self.control.backend_mut()
    }

    /// Runs the samples left, handing each to `sink`; the summary's times are those of this
    /// stretch of the run.
    pub fn run_to_end<E: std::error::Error + 'static>(
        mut self,
        mut sink: impl FnMut(&Sample) -> Result<(), E>,
    ) -> Result<StreamedRun, StreamError<E>> {
        let stopwatch = ThreadStopwatch::start();
        while !self.is_over() {
            self.step().map_err(|fault| StreamError::Backend(Box::new(fault)))?;
            sink(&self.sample).map_err(StreamError::Sink)?;
        }
        let (wall_time_s, cpu_time_s) = stopwatch.elapsed_s();
        Ok(self.finish(wall_time_s, cpu_time_s))
    }

    /// The summary of the samples run, with the times the caller measured.
    pub fn finish(self, wall_time_s: f64, cpu_time_s: Option<f64>) -> StreamedRun {
        let samples = self.summarizer.samples;
        let mut summary = self.summarizer.finish(wall_time_s, None);
        summary.cpu_time_s = cpu_time_s;
        StreamedRun {
            samples,
            summary,
            events: Event::all_of(self.control.events()),
        }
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
        payload_lift: Some(PayloadLift {
            payload_kg: scenario.plant.payload_kg,
            liftable_kg: scenario.plant.liftable_payload_kg(TARE_MIN_SPEED_M_PER_S),
        }),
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
    let mut summarizer = RunSummarizer::new(setup, kind);
    for sample in &record.samples {
        summarizer.push(sample);
    }
    RunOutcome {
        controller: kind,
        record,
        summary: summarizer.finish(wall_time_s, end_fault),
    }
}

/// The summary of a run computed as its samples arrive: the verdict ([`verdict::Judge`]), the
/// metrics on both measures ([`metrics::TransitionMeter`]) and the first fault. Its memory is
/// bounded by one metrics window ([`metrics::MAX_WINDOW_S`]) and by the number of switches.
#[derive(Clone, Debug)]
pub struct RunSummarizer {
    scenario: String,
    kind: ControllerKind,
    sample_time_s: f64,
    axis_roles: [AxisRole; 3],
    judge: verdict::Judge,
    meter: metrics::TransitionMeter,
    release_bound: ReleaseBoundMeter,
    first_fault: Option<Fault>,
    samples: usize,
}

impl RunSummarizer {
    pub fn new(setup: &RunSetup, kind: ControllerKind) -> Self {
        let params = kind.effective_params(&setup.preset.controller);
        Self {
            scenario: setup.scenario.name.clone(),
            kind,
            sample_time_s: params.sample_time_s,
            axis_roles: params.transition.axis_roles,
            judge: verdict::Judge::new(&params, expectations(&setup.scenario)),
            meter: metrics::TransitionMeter::new(&params),
            release_bound: ReleaseBoundMeter::new(&params, &setup.scenario.plant),
            first_fault: None,
            samples: 0,
        }
    }

    /// Adds the next sample of the run.
    pub fn push(&mut self, sample: &Sample) {
        summarize_sample(self, sample);
    }

    /// [`RunSummarizer::push`]'s body, compiled once for the baseline CPU and once for AVX2
    /// (see [`summarize_sample`]); the judge's, the meter's and the release bound's pushes are
    /// `#[inline(always)]` for the same reason as the controller's stages.
    #[inline(always)]
    fn push_body(&mut self, sample: &Sample) {
        let values = metrics::role_values(sample, &self.axis_roles);
        self.judge.push_with_values(sample, &values);
        self.meter.push_with_values(sample, &values);
        self.release_bound.push(sample);
        if self.first_fault.is_none() {
            self.first_fault = sample.fault;
        }
        self.samples += 1;
    }

    /// Samples pushed so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Samples held (the open metrics window and the oscillation test's last second): bounded by
    /// [`metrics::MAX_WINDOW_S`] and [`verdict::LIMIT_CYCLE_WINDOW_S`], not by the run's length.
    pub fn kept_samples(&self) -> usize {
        self.meter.kept_samples() + self.judge.kept_samples()
    }

    /// The summary. `end_fault` is a fault stop that ended the run without a sample of its own.
    pub fn finish(self, wall_time_s: f64, end_fault: Option<Fault>) -> RunSummary {
        let verdict = self.judge.finish(end_fault);
        let truth_available = verdict.judged_on == SignalSource::Truth;
        let [truth, estimate] = self.meter.finish();
        RunSummary {
            scenario: self.scenario,
            controller: self.kind,
            verdict,
            fault: self
                .first_fault
                .or(end_fault)
                .map(|f| format!("{} at {:.3} s", f.reason, f.time_s)),
            truth_available,
            sim_time_s: self.samples as f64 * self.sample_time_s,
            wall_time_s,
            cpu_time_s: None,
            transitions: if truth_available { truth } else { Vec::new() },
            warnings: passivity_warnings(&estimate),
            transitions_estimated: estimate,
            unavoidable_release_drop_n: self.release_bound.finish(),
        }
    }
}

crate::common::per_cpu::built_per_cpu! {
    /// One sample of a run's metrics and verdict in the build for the CPU it runs on
    /// ([`crate::common::per_cpu`]).
    fn summarize_sample(summarizer: &mut RunSummarizer, sample: &Sample) {
        summarizer.push_body(sample);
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
    /// The proposed scheme with the extended preset (this project's extensions), when asked for.
    pub extended: Option<RunSummary>,
    pub baseline: RunSummary,
    /// The proposed scheme with the operator of the paper's protocol ([`PAPER_TIMING`]).
    pub proposed_paper_timing: RunSummary,
    /// The baseline with the operator of the paper's protocol.
    pub baseline_paper_timing: RunSummary,
}

/// An operator's timing at the release: the two habits that decide Table I's force drops.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OperatorTiming {
    pub reaction_delay_s: f64,
    pub release_time_s: f64,
}

/// The operator timing of the paper's protocol, as this project reads it: the operator lets go
/// as the switch is pressed (no reaction delay: the release is the operator's own plan, not a
/// reaction), over the release time at which the VAC baseline, whose drop the proposed scheme's
/// gains do not touch, drops the paper's 17.21 N on the estimate in Exp2. Measured with
/// `handoff sweep --scenario exp2 --set operator.reaction_delay_s=0 --grid
/// operator.release_time_s=0.1,0.11,...,0.2`: VAC drops 17.66 N at 0.13 s and 16.78 N at
/// 0.14 s; 0.135 s lies between (docs/operators.md).
pub const PAPER_TIMING: OperatorTiming = OperatorTiming {
    reaction_delay_s: 0.0,
    release_time_s: 0.135,
};

impl OperatorTiming {
    /// `scenario` with this timing in its script.
    pub fn apply(&self, scenario: &Scenario) -> Scenario {
        let mut timed = scenario.clone();
        timed.operator.reaction_delay_s = self.reaction_delay_s;
        timed.operator.release_time_s = self.release_time_s;
        timed
    }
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

/// Runs Table I with `preset` (the runs in parallel), and the proposed scheme once more with
/// `extended` when given; each row twice, with the shipped operator and with [`PAPER_TIMING`].
/// (The population column is [`crate::eval::population::table1_population`].)
pub fn table1(preset: &Preset, extended: Option<&Preset>) -> Result<Vec<TableRow>, TableError> {
    table1_on(preset, extended, &[])
}

/// [`table1`] with `plant_assignments` (`plant.KEY=VALUE`, as `--set` takes them) applied to
/// every experiment's scenario: Table I on another plant, e.g. another integrator.
pub fn table1_on(
    preset: &Preset,
    extended: Option<&Preset>,
    plant_assignments: &[String],
) -> Result<Vec<TableRow>, TableError> {
    use rayon::prelude::*;
    if let Some(other) = plant_assignments.iter().find(|a| !a.trim_start().starts_with("plant.")) {
        return Err(TableError::Scenario(FileError::Invalid {
            source_name: "--set".into(),
            message: format!(
                "`{other}`: Table I takes plant.KEY=VALUE only (the experiments' own scenarios otherwise)"
            ),
        }));
    }
    EXPERIMENTS
        .par_iter()
        .map(|e| {
            let mut on_plant = RunSetup {
                preset: preset.clone(),
                scenario: Scenario::shipped(e.scenario_file)?,
            };
            on_plant.set_all(plant_assignments.iter().map(|a| ("--set", a.as_str())))?;
            let scenario = on_plant.scenario;
            let paper_timed = PAPER_TIMING.apply(&scenario);
            // Streamed: Table I keeps no record, only each run's summary.
            let run_with = |preset: &Preset, scenario: &Scenario, controller| {
                let setup = RunSetup {
                    preset: preset.clone(),
                    scenario: scenario.clone(),
                };
                summarize_run(&setup, controller).map_err(|fault| TableError::Run {
                    experiment: e.name,
                    controller,
                    fault,
                })
            };
            let ((proposed, baseline), (extended_run, (proposed_paper_timing, baseline_paper_timing))) = rayon::join(
                || {
                    rayon::join(
                        || run_with(preset, &scenario, ControllerKind::Proposed),
                        || run_with(preset, &scenario, e.baseline),
                    )
                },
                || {
                    rayon::join(
                        || {
                            extended
                                .map(|x| run_with(x, &scenario, ControllerKind::Proposed))
                                .transpose()
                        },
                        || {
                            rayon::join(
                                || run_with(preset, &paper_timed, ControllerKind::Proposed),
                                || run_with(preset, &paper_timed, e.baseline),
                            )
                        },
                    )
                },
            );
            Ok(TableRow {
                experiment: e.name,
                what: e.what,
                paper_proposed: e.paper_proposed,
                paper_baseline: e.paper_baseline,
                proposed: proposed?,
                extended: extended_run?,
                baseline: baseline?,
                proposed_paper_timing: proposed_paper_timing?,
                baseline_paper_timing: baseline_paper_timing?,
            })
        })
        .collect()
}
