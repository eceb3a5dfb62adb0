//! One tick of the control loop, read → update → write, over any backend. The headless runner,
//! the GUI's control thread and the hardware link all step this same loop.

use crate::backend::{Backend, BackendFault};
use crate::control::{Controller, ControllerKind, Diagnostics, Mode};
use crate::params::ControllerParams;
use crate::plant::PlantTruth;
use crate::signals::Measurement;

/// Everything recorded about one sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Time of the measurement, counted in samples from the start of the run.
    pub time_s: f64,
    /// The raw measurement.
    pub measurement: Measurement,
    /// What the controller computed.
    pub controller: Diagnostics,
    /// Ground truth of a simulated backend (`None` on a real machine).
    pub truth: Option<PlantTruth>,
}

/// The control loop's state: a backend, a controller and its parameters, and the operator's
/// mode request.
pub struct ControlLoop {
    backend: Box<dyn Backend>,
    pub controller: Controller,
    pub params: ControllerParams,
    requested_mode: Mode,
    switch_level: bool,
    steps: u64,
}

impl ControlLoop {
    pub fn new(backend: Box<dyn Backend>, kind: ControllerKind, params: ControllerParams) -> Self {
        Self {
            backend,
            controller: Controller::new(kind),
            params,
            requested_mode: Mode::Augmentation,
            switch_level: false,
            steps: 0,
        }
    }

    pub fn backend(&self) -> &dyn Backend {
        self.backend.as_ref()
    }

    pub fn backend_mut(&mut self) -> &mut dyn Backend {
        self.backend.as_mut()
    }

    /// Simulated time of the next sample.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.params.sample_time_s
    }

    pub fn requested_mode(&self) -> Mode {
        self.requested_mode
    }

    /// The operator's switch in the tool (button, Space key): toggles AgM ⇄ AutM.
    pub fn toggle_mode(&mut self) {
        self.requested_mode = self.requested_mode.toggled();
    }

    pub fn request_mode(&mut self, mode: Mode) {
        self.requested_mode = mode;
    }

    /// One sample: read the machine, step the controller, write the command.
    pub fn step(&mut self) -> Result<Sample, BackendFault> {
        let measurement = self.backend.read()?;
        if measurement.switch_pressed && !self.switch_level {
            self.toggle_mode();
        }
        self.switch_level = measurement.switch_pressed;
        let time_s = self.time_s();
        let truth = self.backend.truth();
        let output = self.controller.step(&self.params, &measurement, self.requested_mode);
        self.backend.write(&output.command)?;
        self.steps += 1;
        Ok(Sample {
            time_s,
            measurement,
            controller: output.diagnostics,
            truth,
        })
    }
}
