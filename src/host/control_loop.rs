//! One tick of the control loop, read → update → write, over any backend. The headless runner,
//! the GUI's control thread and the hardware link all step this same loop.
//!
//! Every step checks the [`SafetyLimits`] (on the measurement before the controller runs, on the
//! controller's output before it is written), so the simulated gantry meets the same limits as a
//! real one. A tripped limit, a backend fault or the emergency stop latches a fault stop: the
//! command becomes the safe state (drives disabled), the controller holds, and only
//! [`ControlLoop::reset_fault`] clears it. Faults, resets and mode switches go into a bounded
//! [`EventLog`] that is allocated once.

use crate::common::axes::Axes;
use crate::common::signals::PlantTruth;
use crate::common::signals::{ActuatorCommand, Measurement};
use crate::control::{Controller, ControllerKind, Diagnostics, Mode};
use crate::host::backend::{Backend, BackendFault};
use crate::host::safety::{Fault, FaultReason, SafetyLimits};
use crate::params::ControllerParams;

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
/// request, and the fault latch. `B` is the backend's type: `dyn Backend` (the default) where
/// the host chooses it at run time, a concrete one where the loop is to be copied with it
/// (a simulated run that forks, [`crate::eval::shared_approach`]).
#[derive(Clone)]
pub struct ControlLoop<B: Backend + ?Sized = dyn Backend> {
    backend: Box<B>,
    pub controller: Controller,
    pub params: ControllerParams,
    /// The limits checked every step.
    pub limits: SafetyLimits,
    requested_mode: Mode,
    switch_level: bool,
    tare_level: bool,
    steps: u64,
    fault: Option<Fault>,
    last_backend_fault: Option<BackendFault>,
    events: EventLog,
}

/// What happened, for the event log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LoopEventKind {
    /// The controller switched its target mode (the operator's switch or the tool's button).
    Switched { to: Mode },
    /// A fault stop latched.
    FaultLatched(FaultReason),
    /// The operator cleared the fault stop.
    FaultReset,
    /// The operator asked for a payload tare.
    PayloadTare,
}

impl std::fmt::Display for LoopEventKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LoopEventKind::Switched { to } => write!(f, "switch to {}", to.short_name()),
            LoopEventKind::FaultLatched(reason) => write!(f, "fault stop: {reason}"),
            LoopEventKind::FaultReset => f.write_str("fault reset"),
            LoopEventKind::PayloadTare => f.write_str("payload tare"),
        }
    }
}

/// One entry of the event log: plain data, so it can be copied out of the loop's thread.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopEvent {
    /// Loop time of the sample in which it happened.
    pub time_s: f64,
    pub kind: LoopEventKind,
}

/// A bounded event log, allocated once: when full, the oldest entries are overwritten. Entries
/// are numbered from 0 in the order they were logged, so a reader that remembers how many it has
/// seen can fetch only the new ones with [`EventLog::since`].
#[derive(Debug)]
pub struct EventLog {
    entries: Vec<LoopEvent>,
    capacity: usize,
    total: u64,
}

/// A copy holds the whole capacity too (a derived `Clone` would hold the entries' length), so a
/// copied loop does not allocate either when its log fills.
impl Clone for EventLog {
    fn clone(&self) -> Self {
        let mut entries = Vec::with_capacity(self.capacity);
        entries.extend_from_slice(&self.entries);
        Self {
            entries,
            capacity: self.capacity,
            total: self.total,
        }
    }
}

impl EventLog {
    /// Entries kept by a control loop's log.
    pub const DEFAULT_CAPACITY: usize = 1024;

    pub fn with_capacity(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            entries: Vec::with_capacity(capacity),
            capacity,
            total: 0,
        }
    }

    /// Appends an entry; never allocates after construction.
    pub fn push(&mut self, event: LoopEvent) {
        if self.entries.len() < self.capacity {
            self.entries.push(event);
        } else {
            self.entries[(self.total % self.capacity as u64) as usize] = event;
        }
        self.total += 1;
    }

    /// Number of entries ever logged (including those overwritten).
    pub fn total(&self) -> u64 {
        self.total
    }

    /// The entries numbered `seen` and later that are still kept, oldest first.
    pub fn since(&self, seen: u64) -> impl Iterator<Item = &LoopEvent> + '_ {
        let oldest_kept = self.total.saturating_sub(self.entries.len() as u64);
        (seen.max(oldest_kept)..self.total).map(move |n| &self.entries[(n % self.capacity as u64) as usize])
    }

    /// Every kept entry, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &LoopEvent> + '_ {
        self.since(0)
    }
}

impl<B: Backend + ?Sized> ControlLoop<B> {
    pub fn new(backend: Box<B>, kind: ControllerKind, params: ControllerParams) -> Self {
        Self {
            backend,
            controller: Controller::new(kind),
            params,
            requested_mode: Mode::Augmentation,
            switch_level: false,
            tare_level: false,
            steps: 0,
            fault: None,
            last_backend_fault: None,
            limits: SafetyLimits::default(),
            events: EventLog::with_capacity(EventLog::DEFAULT_CAPACITY),
        }
    }

    /// The event log: fault stops, resets and mode switches with their times.
    pub fn events(&self) -> &EventLog {
        &self.events
    }

    pub fn backend(&self) -> &B {
        self.backend.as_ref()
    }

    pub fn backend_mut(&mut self) -> &mut B {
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

    /// The operator's payload tare (the machine's button, the tool's action): the controller
    /// averages F̂_en on the vertical axis over the tare time's worth of samples in which the tool
    /// moves in AgM, and removes it from then on (see `control::PayloadTare`). The tool must be in
    /// free space.
    pub fn tare_payload(&mut self) {
        self.controller.request_tare();
        self.events.push(LoopEvent {
            time_s: self.time_s(),
            kind: LoopEventKind::PayloadTare,
        });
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
            let time_s = self.time_s();
            self.fault = Some(Fault { time_s, reason });
            self.events.push(LoopEvent {
                time_s,
                kind: LoopEventKind::FaultLatched(reason),
            });
        }
    }

    /// Clears a fault stop. The controller restarts from the current measurement in AgM, so the
    /// robot does not jump toward where it was before the fault.
    pub fn reset_fault(&mut self) {
        if self.fault.is_some() {
            self.events.push(LoopEvent {
                time_s: self.time_s(),
                kind: LoopEventKind::FaultReset,
            });
        }
        self.fault = None;
        self.last_backend_fault = None;
        self.requested_mode = Mode::Augmentation;
        // The payload is still on the tool: its tare survives the restart.
        let tare = self.controller.state.tare.finished();
        self.controller = Controller::new(self.controller.kind);
        self.controller.state.tare = tare;
    }

    /// One sample: read the machine, [`update`](Self::update), write the command. A backend
    /// error latches a fault stop and is also returned, so a headless run can end there.
    pub fn step(&mut self) -> Result<Sample, BackendFault> {
        let mut sample = Sample::default();
        self.step_into(&mut sample)?;
        Ok(sample)
    }

    /// [`ControlLoop::step`] into a sample the caller keeps (a long run reuses one rather than
    /// moving 640 bytes through every return).
    pub fn step_into(&mut self, sample: &mut Sample) -> Result<(), BackendFault> {
        let measurement = match self.backend.read() {
            Ok(m) => m,
            Err(error) => return Err(self.backend_failed(error)),
        };
        let truth = self.backend.truth();
        let command = self.update_into(&measurement, truth, sample);
        if let Err(error) = self.backend.write(&command) {
            // The command never reached the machine: the sample does not count, and the fault
            // is dated at it.
            self.steps -= 1;
            return Err(self.backend_failed(error));
        }
        Ok(())
    }

    /// The update of a tick, apart from the backend's read and write: check the limits on the
    /// measurement, follow the switch and tare buttons, step the controller, check its output.
    /// In a fault stop the command is the safe state (drives disabled). This is what a host that
    /// does its own I/O calls once per sample (the C API of a real-time target, `crate::capi`).
    pub fn update(&mut self, measurement: &Measurement, truth: Option<PlantTruth>) -> (Sample, ActuatorCommand) {
        let mut sample = Sample::default();
        let command = self.update_into(measurement, truth, &mut sample);
        (sample, command)
    }

    /// [`ControlLoop::update`] into a sample the caller keeps; returns the command to write.
    pub fn update_into(
        &mut self,
        measurement: &Measurement,
        truth: Option<PlantTruth>,
        sample: &mut Sample,
    ) -> ActuatorCommand {
        if !is_finite(measurement) {
            self.trip(FaultReason::NonFiniteMeasurement);
        }
        if self.fault.is_none() {
            let position_m = measurement
                .joint_position_rad
                .component_mul(&self.params.model.transmission_m_per_rad);
            if let Some(reason) = self.limits.check_measurement(
                &position_m,
                &measurement.joint_velocity_rad_per_s,
                &measurement.human_force_n,
            ) {
                self.trip(reason);
            }
        }
        if measurement.switch_pressed && !self.switch_level {
            self.toggle_mode();
        }
        self.switch_level = measurement.switch_pressed;
        if measurement.tare_pressed && !self.tare_level {
            self.tare_payload();
        }
        self.tare_level = measurement.tare_pressed;
        let time_s = self.time_s();
        let d = &mut sample.controller;
        let mut command = if self.fault.is_some() {
            *d = self.safe_diagnostics(measurement);
            SAFE_COMMAND
        } else {
            self.controller
                .step_into(&self.params, measurement, self.requested_mode, d)
        };
        if self.fault.is_none() {
            if let Some(reason) = self.limits.check_controller(&d.environment_force_n, &d.torque_nm) {
                self.trip(reason);
                // Keep the diagnostics of the step that tripped (they show why); send the safe state.
                command = SAFE_COMMAND;
            } else if d.switched {
                self.events.push(LoopEvent {
                    time_s,
                    kind: LoopEventKind::Switched { to: d.target_mode },
                });
            }
        }
        self.steps += 1;
        sample.time_s = time_s;
        sample.measurement = *measurement;
        sample.truth = truth;
        sample.fault = self.fault;
        command
    }

    /// The diagnostics of a sample in a fault stop, whose command is the safe one: they still say
    /// where the robot is (the controller does not run, so its own terms are zero).
    fn safe_diagnostics(&self, measurement: &Measurement) -> Diagnostics {
        let transmission = &self.params.model.transmission_m_per_rad;
        let position_m = measurement.joint_position_rad.component_mul(transmission);
        Diagnostics {
            target_mode: self.requested_mode,
            position_m,
            velocity_m_per_s: measurement.joint_velocity_rad_per_s.component_mul(transmission),
            human_force_n: measurement.human_force_n,
            desired_position_m: position_m,
            command_position_m: position_m,
            ..Diagnostics::default()
        }
    }

    fn backend_failed(&mut self, error: BackendFault) -> BackendFault {
        let reason = match error {
            BackendFault::Stop(reason) => reason,
            BackendFault::Timeout { waited_s } => FaultReason::LinkTimeout { waited_s },
            _ => FaultReason::Backend,
        };
        self.trip(reason);
        self.last_backend_fault = Some(error);
        error
    }
}

/// The command of a fault stop: drives disabled (the backend maps this to brake or zero torque).
const SAFE_COMMAND: ActuatorCommand = ActuatorCommand {
    joint_torque_nm: Axes::new(0.0, 0.0, 0.0),
    enable: false,
};

fn is_finite(m: &Measurement) -> bool {
    crate::common::axes::all_finite([
        &m.joint_position_rad,
        &m.joint_velocity_rad_per_s,
        &m.joint_torque_nm,
        &m.human_force_n,
    ])
}
