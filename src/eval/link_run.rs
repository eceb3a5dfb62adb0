//! A scenario's controller side over the UDP link: the host half of `handoff run --backend
//! udp://…`, one control step per state packet, with the machine (or `handoff gantry-sim`) as the
//! clock. It drives a [`UdpBackend`]; the backend knows nothing of it.

use std::time::Instant;

use crate::common::signals::PlantTruth;
use crate::control::ControllerKind;
use crate::eval::experiments::{self, RunOutcome, RunSummarizer, RunSummary, StreamError};
use crate::eval::record::{Event, Record};
use crate::host::backend::{Backend, BackendFault, LinkHealth};
use crate::host::control_loop::{ControlLoop, Sample};
use crate::host::safety::{Fault, SafetyLimits};
use crate::link::auth::LinkKey;
use crate::link::stand_in::TruthSample;
use crate::link::udp::{UdpBackend, UdpLinkConfig};
use crate::sim::scenario::RunSetup;

/// A link run whose samples went to a sink as they arrived: its memory does not grow with the
/// run's length.
#[derive(Debug)]
pub struct StreamedLinkRun {
    /// Metrics and verdict, computed as the run went. Samples carry no truth (a real machine has
    /// none): the figures are the controller's estimates.
    pub summary: RunSummary,
    /// The loop's event log (bounded).
    pub events: Vec<Event>,
    /// Samples produced.
    pub samples: usize,
    /// The link counters at the end.
    pub health: LinkHealth,
    /// The fault stop that ended the run early, if any, with the backend's words and the
    /// moment it was detected.
    pub fault: Option<Fault>,
    pub backend_fault: Option<BackendFault>,
    pub fault_detected_at: Option<Instant>,
}

impl StreamedLinkRun {
    /// How many times the controller switched its target mode (the operator's presses that
    /// reached it).
    pub fn mode_switches(&self) -> usize {
        self.events.iter().filter(|e| e.text.starts_with("switch")).count()
    }
}

/// Runs the controller side of a scenario over the link: one control step per state packet,
/// for the scenario's duration, under `limits`, with every packet authenticated by `key` when one
/// is given. The plant and the scripted operator run on the machine side (`handoff gantry-sim`),
/// which presses the mode switch. Each sample goes to `sink` with its state packet's sequence
/// number as it is produced; a fault stop ends the run with the reason. A sample's time is the
/// machine's (its sequence number since the first), so lost packets do not shift what comes
/// after them (the scenario's switch presses are in machine time) nor lengthen the run.
pub fn run_streamed<E: std::error::Error + 'static>(
    setup: &RunSetup,
    kind: ControllerKind,
    link: UdpLinkConfig,
    limits: SafetyLimits,
    key: Option<LinkKey>,
    mut sink: impl FnMut(&Sample, u32) -> Result<(), E>,
) -> Result<StreamedLinkRun, StreamError<E>> {
    let params = setup.preset.controller;
    let mut link = link;
    link.sample_time_s = params.sample_time_s;
    let mut backend = UdpBackend::connect(link).map_err(|fault| StreamError::Backend(Box::new(fault)))?;
    if let Some(key) = key {
        backend = backend.with_key(key);
    }
    let mut control = ControlLoop::new(Box::new(backend), kind, params);
    control.limits = limits;
    let steps = (setup.scenario.duration_s / params.sample_time_s).round() as usize;
    let mut summarizer = RunSummarizer::new(setup, kind);
    let started = Instant::now();
    let mut fault_detected_at = None;
    let mut first_sequence = None;
    while let Ok(mut sample) = control.step() {
        let sequence = control.backend().health().unwrap_or_default().last_state_sequence;
        let first = *first_sequence.get_or_insert(sequence);
        sample.time_s = f64::from(sequence.wrapping_sub(first)) * params.sample_time_s;
        summarizer.push(&sample);
        sink(&sample, sequence).map_err(StreamError::Sink)?;
        if sample.fault.is_some() {
            fault_detected_at = Some(Instant::now());
            break;
        }
        if sequence.wrapping_sub(first) as usize + 1 >= steps {
            break;
        }
    }
    // A step that returned no sample is a fault the loop latched (the link's watchdog).
    if fault_detected_at.is_none() && control.fault().is_some() {
        fault_detected_at = Some(Instant::now());
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    let samples = summarizer.samples();
    Ok(StreamedLinkRun {
        summary: summarizer.finish(wall_time_s, control.fault()),
        events: Event::all_of(control.events()),
        samples,
        health: control.backend().health().unwrap_or_default(),
        fault: control.fault(),
        backend_fault: control.last_backend_fault().cloned(),
        fault_detected_at,
    })
}

/// A link run that kept every sample (for tests and short runs: about 640 bytes per sample;
/// `handoff run` streams with [`run_streamed`]).
#[derive(Debug)]
pub struct LinkRun {
    /// The host's record and metrics. Samples carry no truth, so the summary's truth metrics are
    /// computed from nothing; use `transitions_estimated`, or join the stand-in's truth with
    /// [`LinkRun::join_truth`].
    pub outcome: RunOutcome,
    /// The state packet's sequence number of every sample.
    pub sequences: Vec<u32>,
    pub health: LinkHealth,
    pub fault: Option<Fault>,
    pub backend_fault: Option<BackendFault>,
    pub fault_detected_at: Option<Instant>,
}

impl LinkRun {
    /// Puts the truth a stand-in recorded (keyed by state sequence) into the samples and
    /// recomputes the summary, so that the true-force metrics can be compared with an
    /// in-process run. Samples without a matching truth keep none.
    pub fn join_truth(&mut self, setup: &RunSetup, truth: &[TruthSample]) {
        let by_sequence: std::collections::HashMap<u32, PlantTruth> =
            truth.iter().map(|t| (t.sequence, t.truth)).collect();
        let mut record = std::mem::take(&mut self.outcome.record);
        for (sample, sequence) in record.samples.iter_mut().zip(&self.sequences) {
            sample.truth = by_sequence.get(sequence).copied();
        }
        let wall_time_s = self.outcome.summary.wall_time_s;
        self.outcome = experiments::summarize(setup, self.outcome.controller, record, wall_time_s, self.fault);
    }

    /// How many times the controller switched its target mode.
    pub fn mode_switches(&self) -> usize {
        self.outcome
            .record
            .events
            .iter()
            .filter(|e| e.text.starts_with("switch"))
            .count()
    }
}

/// [`run_scenario_with_key`] without authentication.
pub fn run_scenario(
    setup: &RunSetup,
    kind: ControllerKind,
    link: UdpLinkConfig,
    limits: SafetyLimits,
) -> Result<LinkRun, BackendFault> {
    run_scenario_with_key(setup, kind, link, limits, None)
}

/// [`run_streamed`], keeping every sample and its sequence number in memory.
pub fn run_scenario_with_key(
    setup: &RunSetup,
    kind: ControllerKind,
    link: UdpLinkConfig,
    limits: SafetyLimits,
    key: Option<LinkKey>,
) -> Result<LinkRun, BackendFault> {
    let mut record = Record::default();
    let mut sequences = Vec::new();
    let run = run_streamed(setup, kind, link, limits, key, |sample, sequence| {
        record.samples.push(*sample);
        sequences.push(sequence);
        Ok::<(), std::convert::Infallible>(())
    })
    .map_err(|error| *error.into_fault())?;
    record.events = run.events;
    Ok(LinkRun {
        outcome: RunOutcome {
            controller: kind,
            record,
            summary: run.summary,
        },
        sequences,
        health: run.health,
        fault: run.fault,
        backend_fault: run.backend_fault,
        fault_detected_at: run.fault_detected_at,
    })
}
