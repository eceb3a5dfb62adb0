//! A scenario run with the controller on the machine (tuner mode, `handoff run --attach`): the
//! machine runs the loop and the scripted operator, the desktop attaches, receives every
//! sample's telemetry and judges it with the same metrics and verdict as an in-process run.
//!
//! Which signals the figures come from: the controller's columns (the paper's measure) from the
//! machine's controller, as it computed them; the truth columns and the on-target check from the
//! simulated plant's truth, which only a simulator puts in the telemetry (a real machine has none,
//! and on-target is then `unknown`, as for a desktop link run).

use std::time::{Duration, Instant};

use crate::control::ControllerKind;
use crate::eval::experiments::{RunSummarizer, RunSummary};
use crate::host::control_loop::Sample;
use crate::host::target::preset_checksum;
use crate::link::tuner_client::{
    Incoming, RequestOutcome, SampleBuilder, TunerClient, TunerClientError, TunerLinkCounters,
};
use crate::link::tuner_protocol::TunerStatus;
use crate::sim::scenario::RunSetup;

/// How long the desktop waits without a packet from the machine before it ends the run.
pub const SILENCE_LIMIT: Duration = Duration::from_secs(2);

/// Why an attached run ended without a result.
#[derive(Debug, thiserror::Error)]
pub enum AttachError<E: std::error::Error + 'static> {
    #[error(transparent)]
    Client(#[from] TunerClientError),
    #[error("the machine sent nothing for {waited_s} s (after {samples} telemetry samples)")]
    Silent { waited_s: f64, samples: usize },
    /// The sink refused a sample (a CSV that could not be written).
    #[error(transparent)]
    Sink(E),
}

/// An attached run's result.
#[derive(Debug)]
pub struct AttachRun {
    /// Metrics and verdict from the telemetry.
    pub summary: RunSummary,
    /// Telemetry samples judged.
    pub samples: usize,
    /// The machine's status at the start (what it ran when the desktop attached) and at the end.
    pub first_status: TunerStatus<'static>,
    pub last_status: TunerStatus<'static>,
    /// The checksum of the local preset (the setup's), to set beside the machine's.
    pub local_checksum: String,
    pub counters: TunerLinkCounters,
    /// What every request came to.
    pub outcomes: Vec<RequestOutcome>,
}

impl AttachRun {
    /// Whether the machine ran the local preset when the desktop attached.
    pub fn checksum_matches(&self) -> bool {
        self.first_status.preset_checksum == self.local_checksum
    }
}

/// Attaches (telemetry of every sample: the metrics need each one) and judges the scenario's
/// duration of telemetry. `during` sees every sample and may queue requests (a test's gain change
/// and mode switch); `sink` gets every sample (a CSV). The run ends at the scenario's last
/// sample, when the machine reports its end and nothing more comes, or after [`SILENCE_LIMIT`].
pub fn run_attached<E: std::error::Error + 'static>(
    setup: &RunSetup,
    kind: ControllerKind,
    client: &mut TunerClient,
    mut during: impl FnMut(&Sample, &mut TunerClient),
    mut sink: impl FnMut(&Sample) -> Result<(), E>,
) -> Result<AttachRun, AttachError<E>> {
    let first_status = client.status().cloned().unwrap_or_default();
    let sample_time_s = setup.preset.controller.sample_time_s;
    let last_sample = (setup.scenario.duration_s / sample_time_s).round() as u32 - 1;
    client.attach(1);
    let mut summarizer = RunSummarizer::new(setup, kind);
    let mut builder = SampleBuilder::default();
    let mut outcomes = Vec::new();
    let started = Instant::now();
    let mut last_heard = Instant::now();
    loop {
        let incoming = client.receive()?;
        outcomes.extend(client.take_outcomes());
        match incoming {
            Some(Incoming::Telemetry(telemetry)) => {
                last_heard = Instant::now();
                let sample = builder.sample(&telemetry);
                summarizer.push(&sample);
                sink(&sample).map_err(AttachError::Sink)?;
                during(&sample, client);
                if telemetry.sample >= last_sample {
                    break;
                }
            }
            Some(Incoming::Status(status)) => {
                last_heard = Instant::now();
                // The machine's last status: its scenario is over, nothing more will come.
                if status.time_s >= setup.scenario.duration_s && summarizer.samples() > 0 {
                    break;
                }
            }
            None if last_heard.elapsed() > SILENCE_LIMIT => {
                return Err(AttachError::Silent {
                    waited_s: SILENCE_LIMIT.as_secs_f64(),
                    samples: summarizer.samples(),
                });
            }
            None => {}
        }
    }
    let samples = summarizer.samples();
    Ok(AttachRun {
        summary: summarizer.finish(started.elapsed().as_secs_f64(), None),
        samples,
        first_status,
        last_status: client.status().cloned().unwrap_or_default(),
        local_checksum: preset_checksum(&setup.preset),
        counters: client.counters(),
        outcomes,
    })
}
