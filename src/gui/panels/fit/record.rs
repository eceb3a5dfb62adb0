//! "Record excitation" in the Identify window: the `excitation` scenario run on the simulated
//! gantry with the running plant and controller, on a worker thread, its log written (atomically)
//! where the window's Log field points, as `run --csv` writes it. The window then fits that log:
//! the whole identify loop without leaving the window. On the link the machine's own log comes
//! from `handoff run --scenario excitation --backend udp://… --csv log.csv`.

use std::path::PathBuf;

use handoff::common::files::write_atomically;
use handoff::control::ControllerKind;
use handoff::eval::experiments;
use handoff::params::{ControllerParams, Preset};
use handoff::sim::plant::PlantParams;
use handoff::sim::scenario::{RunSetup, Scenario};

use super::job::Job;

/// A log the window wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Recorded {
    pub path: PathBuf,
    pub samples: usize,
    pub duration_s: f64,
}

/// The recording in progress, if any.
#[derive(Default)]
pub struct Recorder {
    job: Option<Job<(), Result<Recorded, String>>>,
}

impl Recorder {
    pub fn running(&self) -> bool {
        self.job.is_some()
    }

    /// Starts the excitation on the simulated gantry with `plant` and `controller`, its log to
    /// `path`.
    pub fn start(&mut self, path: PathBuf, plant: PlantParams, controller: ControllerParams) -> Result<(), String> {
        let mut scenario = Scenario::shipped("excitation.json").map_err(|e| e.to_string())?;
        scenario.plant = plant;
        let mut preset = Preset::paper();
        preset.controller = controller;
        let setup = RunSetup { preset, scenario };
        let job = Job::spawn("record excitation", move |_, _| {
            let outcome = experiments::run(&setup, ControllerKind::Proposed)
                .map_err(|e| format!("the excitation run stopped: {e}"))?;
            let record = &outcome.record;
            write_atomically(&path, record.to_csv(None).as_bytes())
                .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
            Ok(Recorded {
                samples: record.samples.len(),
                duration_s: record.samples.last().map_or(0.0, |s| s.time_s),
                path,
            })
        })?;
        self.job = Some(job);
        Ok(())
    }

    /// The recording's outcome once it has ended.
    pub fn poll(&mut self) -> Option<Result<Recorded, String>> {
        let outcome = self.job.as_mut()?.poll()?;
        self.job = None;
        Some(outcome.and_then(|r| r))
    }
}
