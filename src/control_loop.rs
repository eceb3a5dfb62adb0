//! One tick of the control loop, read → update → write, over any backend. The headless runner,
//! the GUI's control thread and the hardware link all step this same loop.

use crate::axes::Axes;
use crate::backend::{Backend, BackendFault};
use crate::control::{ControlOutput, Controller, ControllerKind, Diagnostics, Mode};
use crate::params::ControllerParams;
use crate::plant::PlantTruth;
use crate::safety::{Fault, FaultReason};
use crate::signals::{ActuatorCommand, Measurement};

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
    /// The latched fault, while the loop is in a fault stop.
    pub fault: Option<Fault>,
}

/// The control loop's state: a backend, a controller and its parameters, the operator's mode
/// request, and the fault latch.
pub struct ControlLoop {
    backend: Box<dyn Backend>,
    pub controller: Controller,
    pub params: ControllerParams,
    requested_mode: Mode,
    switch_level: bool,
    steps: u64,
    fault: Option<Fault>,
    last_backend_fault: Option<BackendFault>,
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
            fault: None,
            last_backend_fault: None,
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

    /// The latched fault, if the loop is in a fault stop.
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    /// The backend's own words for the latest backend fault.
    pub fn last_backend_fault(&self) -> Option<&BackendFault> {
        self.last_backend_fault.as_ref()
    }

    /// Latches a fault stop (the GUI's emergency stop, or a check that tripped).
    pub fn trip(&mut self, reason: FaultReason) {
        if self.fault.is_none() {
            self.fault = Some(Fault {
                time_s: self.time_s(),
                reason,
            });
        }
    }

    /// Clears a fault stop. The controller restarts from the current measurement in AgM, so the
    /// robot does not jump toward where it was before the fault.
    pub fn reset_fault(&mut self) {
        self.fault = None;
        self.last_backend_fault = None;
        self.requested_mode = Mode::Augmentation;
        self.controller = Controller::new(self.controller.kind);
    }

    /// One sample: read the machine, step the controller, write the command. In a fault stop the
    /// command is the safe state (drives disabled). A backend error latches a fault stop and is
    /// also returned, so a headless run can end there.
    pub fn step(&mut self) -> Result<Sample, BackendFault> {
        let measurement = match self.backend.read() {
            Ok(m) => m,
            Err(error) => return Err(self.backend_failed(error)),
        };
        if !is_finite(&measurement) {
            self.trip(FaultReason::NonFiniteMeasurement);
        }
        if measurement.switch_pressed && !self.switch_level {
            self.toggle_mode();
        }
        self.switch_level = measurement.switch_pressed;
        let time_s = self.time_s();
        let truth = self.backend.truth();
        let output = if self.fault.is_some() {
            ControlOutput {
                command: ActuatorCommand {
                    joint_torque_nm: Axes::zeros(),
                    enable: false,
                },
                diagnostics: Diagnostics {
                    target_mode: self.requested_mode,
                    ..Diagnostics::default()
                },
            }
        } else {
            self.controller.step(&self.params, &measurement, self.requested_mode)
        };
        if let Err(error) = self.backend.write(&output.command) {
            return Err(self.backend_failed(error));
        }
        self.steps += 1;
        Ok(Sample {
            time_s,
            measurement,
            controller: output.diagnostics,
            truth,
            fault: self.fault,
        })
    }

    fn backend_failed(&mut self, error: BackendFault) -> BackendFault {
        self.trip(FaultReason::Backend);
        self.last_backend_fault = Some(error.clone());
        error
    }
}

fn is_finite(m: &Measurement) -> bool {
    m.joint_position_rad
        .iter()
        .chain(m.joint_velocity_rad_per_s.iter())
        .chain(m.joint_torque_nm.iter())
        .chain(m.human_force_n.iter())
        .all(|v| v.is_finite())
}
