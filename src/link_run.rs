//! A scenario's controller side over the UDP link: the host half of `handoff run --backend
//! udp://…`, one control step per state packet, with the machine (or `handoff gantry-sim`) as the
//! clock. It drives a [`UdpBackend`]; the backend knows nothing of it.

use std::time::Instant;

use crate::backend::auth::LinkKey;
use crate::backend::udp::{UdpBackend, UdpLinkConfig};
use crate::backend::{BackendFault, LinkHealth};
use crate::control::ControllerKind;
use crate::control_loop::ControlLoop;
use crate::experiments::{self, RunOutcome};
use crate::record::{Event, Record};
use crate::safety::{Fault, SafetyLimits};
use crate::signals::PlantTruth;
use crate::sim::scenario::RunSetup;
use crate::sim::stand_in::TruthSample;

/// The result of running a scenario's controller side over the link.
#[derive(Debug)]
pub struct LinkRun {
    /// The host's record and metrics. Samples carry no truth (a real machine has none), so the
    /// summary's truth metrics are computed from nothing; use `transitions_estimated`, or join
    /// the stand-in's truth with [`LinkRun::join_truth`].
    pub outcome: RunOutcome,
    /// The state packet's sequence number of every sample.
    pub sequences: Vec<u32>,
    /// The link counters at the end.
    pub health: LinkHealth,
    /// The fault stop that ended the run early, if any, with the backend's words and the
    /// moment it was detected.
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

    /// How many times the controller switched its target mode (the operator's presses that
    /// reached it).
    pub fn mode_switches(&self) -> usize {
        self.outcome
            .record
            .events
            .iter()
            .filter(|e| e.text.starts_with("switch"))
            .count()
    }
}

/// Runs the controller side of a scenario over the link: one control step per state packet,
/// for the scenario's duration, under `limits`. The plant and the scripted operator run on the
/// machine side (`handoff gantry-sim`), which presses the mode switch. A fault stop ends the
/// run; the record up to it is returned with the reason.
pub fn run_scenario(
    setup: &RunSetup,
    kind: ControllerKind,
    link: UdpLinkConfig,
    limits: SafetyLimits,
) -> Result<LinkRun, BackendFault> {
    run_scenario_with_key(setup, kind, link, limits, None)
}

/// [`run_scenario`], with every packet authenticated by `key` when one is given.
pub fn run_scenario_with_key(
    setup: &RunSetup,
    kind: ControllerKind,
    link: UdpLinkConfig,
    limits: SafetyLimits,
    key: Option<LinkKey>,
) -> Result<LinkRun, BackendFault> {
    let params = setup.preset.controller;
    let mut link = link;
    link.sample_time_s = params.sample_time_s;
    let mut backend = UdpBackend::connect(link)?;
    if let Some(key) = key {
        backend = backend.with_key(key);
    }
    let mut control = ControlLoop::new(Box::new(backend), kind, params);
    control.limits = limits;
    let steps = (setup.scenario.duration_s / params.sample_time_s).round() as usize;
    let mut record = Record::with_capacity(steps);
    let mut sequences = Vec::with_capacity(steps);
    let started = Instant::now();
    let mut fault_detected_at = None;
    let mut first_sequence = None;
    loop {
        let result = control.step();
        let health = control.backend().health().unwrap_or_default();
        match result {
            Ok(sample) => {
                record.samples.push(sample);
                sequences.push(health.last_state_sequence);
                if sample.fault.is_some() {
                    fault_detected_at = Some(Instant::now());
                    break;
                }
                // The duration is the machine's time: lost packets do not lengthen the run.
                let first = *first_sequence.get_or_insert(health.last_state_sequence);
                if health.last_state_sequence.wrapping_sub(first) as usize + 1 >= steps {
                    break;
                }
            }
            Err(_) => {
                fault_detected_at = Some(Instant::now());
                break;
            }
        }
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    // The machine is the clock: a sample's time is its state packet's, so lost packets do not
    // shift what comes after them (the scenario's switch presses are in machine time).
    if let Some(first) = first_sequence {
        for (sample, &sequence) in record.samples.iter_mut().zip(&sequences) {
            sample.time_s = f64::from(sequence.wrapping_sub(first)) * params.sample_time_s;
        }
    }
    record.events = Event::all_of(control.events());
    let health = control.backend().health().unwrap_or_default();
    Ok(LinkRun {
        outcome: experiments::summarize(setup, kind, record, wall_time_s, control.fault()),
        sequences,
        health,
        fault: control.fault(),
        backend_fault: control.last_backend_fault().cloned(),
        fault_detected_at,
    })
}
