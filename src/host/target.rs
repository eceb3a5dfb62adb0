//! The controller as the machine's real-time target runs it: one [`ControlLoop::update`] per
//! sample with the machine's own I/O around it, parameter changes through the window's
//! [`GainRamp`], and the preset's name and checksum so the machine can say what it runs.
//!
//! The C library (`crate::capi`, feature `capi`) is a thin `extern "C"` wrapper over this type,
//! and the stand-in machine's tuner mode (`handoff gantry-sim --controller`) runs it directly:
//! both run the same code. [`TargetController::step`] neither allocates, locks nor does I/O;
//! creation and parameter changes allocate and belong between samples.

use sha2::{Digest, Sha256};

use crate::common::files::FileError;
use crate::common::fixed_text::FaultText;
use crate::common::signals::{ActuatorCommand, Measurement};
use crate::control::{ControllerKind, Mode};
use crate::host::backend::{Backend, BackendFault};
use crate::host::control_loop::{ControlLoop, Sample};
use crate::host::safety::{Fault, FaultReason};
use crate::params::{ControllerParams, GainRamp, Preset};

/// The longest gain ramp a parameter change may ask for, s.
pub const MAX_RAMP_S: f64 = 60.0;

/// Why a preset or a parameter change was refused; the running parameters stay.
#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    /// The preset did not parse or a field is out of its domain (the field is named).
    #[error(transparent)]
    Preset(#[from] FileError),
    #[error("ramp_s = {0}: must lie in [0, {MAX_RAMP_S}] s")]
    RampTime(f64),
    #[error(
        "{source_name}: field `controller.sample_time_s`: {found} s differs from the running {running} s (create a new controller to change it)"
    )]
    SampleTime {
        source_name: String,
        found: f64,
        running: f64,
    },
}

impl TargetError {
    /// The field the refusal is about, when it is about one.
    pub fn field(&self) -> Option<String> {
        match self {
            TargetError::Preset(FileError::Parse { field, .. }) => Some(field.clone()),
            TargetError::Preset(FileError::Range { error, .. }) => Some(error.field.clone()),
            TargetError::Preset(_) => None,
            TargetError::RampTime(_) => Some("ramp_s".into()),
            TargetError::SampleTime { .. } => Some("controller.sample_time_s".into()),
        }
    }
}

/// The SHA-256 of a preset's canonical JSON (as [`Preset::to_json`] writes it), in hex: the same
/// figure `handoff export` prints, so a user can see that the target runs what they tuned.
pub fn preset_checksum(preset: &Preset) -> String {
    Sha256::digest(preset.to_json().as_bytes())
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect()
}

/// The machine's I/O is the caller's: this backend is never read or written, it only gives the
/// [`ControlLoop`] a machine to name.
struct CallerIo;

impl Backend for CallerIo {
    fn describe(&self) -> String {
        "the target's own I/O".into()
    }

    fn read(&mut self) -> Result<Measurement, BackendFault> {
        Err(BackendFault::Link(FaultText::new(
            "the target passes measurements to update",
        )))
    }

    fn write(&mut self, _command: &ActuatorCommand) -> Result<(), BackendFault> {
        Err(BackendFault::Link(FaultText::new(
            "the target returns commands from update",
        )))
    }
}

/// What one sample gave: the loop's record of it, the command for the drives, and whether a gain
/// ramp is still under way.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetStep {
    pub sample: Sample,
    pub command: ActuatorCommand,
    pub ramping: bool,
}

/// A controller on the target: the loop, a gain ramp in progress, and what it was created from.
pub struct TargetController {
    control: ControlLoop,
    ramp: Option<GainRamp>,
    preset_name: String,
    preset_checksum: String,
}

impl TargetController {
    /// A controller running a (validated) preset.
    pub fn new(preset: Preset, kind: ControllerKind) -> Self {
        Self {
            control: ControlLoop::new(Box::new(CallerIo), kind, preset.controller),
            ramp: None,
            preset_checksum: preset_checksum(&preset),
            preset_name: preset.name,
        }
    }

    /// A controller from a preset's JSON text, validated.
    pub fn from_json(json: &str, kind: ControllerKind) -> Result<Self, TargetError> {
        Ok(Self::new(Preset::from_json(json, "preset")?, kind))
    }

    /// One sample: the ramp, then the loop's update. Does not allocate.
    pub fn step(&mut self, measurement: &Measurement) -> TargetStep {
        let ramping = self.advance_ramp();
        let (sample, command) = self.control.update(measurement, None);
        TargetStep {
            sample,
            command,
            ramping,
        }
    }

    /// Moves the running parameters one sample along the ramp; true while it is under way.
    fn advance_ramp(&mut self) -> bool {
        let Some(ramp) = &mut self.ramp else { return false };
        let (params, arrived) = ramp.advance(self.control.params.sample_time_s);
        self.control.params = params;
        if arrived {
            self.ramp = None;
        }
        !arrived
    }

    /// New parameters from a preset's JSON (`source_name` names it in a refusal), reached over
    /// `ramp_s` (0: at the next sample). A refused set leaves the running one.
    pub fn set_params_json(&mut self, json: &str, source_name: &str, ramp_s: f64) -> Result<(), TargetError> {
        check_ramp(ramp_s)?;
        self.set_params(Preset::from_json(json, source_name)?, source_name, ramp_s)
    }

    /// New parameters from a validated preset, reached over `ramp_s` (0: at the next sample). The
    /// sample time cannot change on a running controller. A refused set leaves the running one.
    pub fn set_params(&mut self, preset: Preset, source_name: &str, ramp_s: f64) -> Result<(), TargetError> {
        check_ramp(ramp_s)?;
        let running = self.target_params().sample_time_s;
        if preset.controller.sample_time_s != running {
            return Err(TargetError::SampleTime {
                source_name: source_name.into(),
                found: preset.controller.sample_time_s,
                running,
            });
        }
        if ramp_s > 0.0 {
            self.ramp = Some(GainRamp::new(self.control.params, preset.controller, ramp_s));
        } else {
            self.ramp = None;
            self.control.params = preset.controller;
        }
        self.preset_checksum = preset_checksum(&preset);
        self.preset_name = preset.name;
        Ok(())
    }

    /// The parameters the controller runs in this sample (part-way along a ramp).
    pub fn params(&self) -> &ControllerParams {
        &self.control.params
    }

    /// The parameters it runs once the ramp under way (if any) has arrived.
    pub fn target_params(&self) -> ControllerParams {
        self.ramp.as_ref().map_or(self.control.params, |ramp| *ramp.target())
    }

    /// Asks for a mode, as the window's switch does; the transition follows.
    pub fn request_mode(&mut self, mode: Mode) {
        self.control.request_mode(mode);
    }

    /// Starts a payload tare (the operator then lifts the tool and lowers it in free space).
    pub fn tare(&mut self) {
        self.control.tare_payload();
    }

    /// Latches a fault stop (the machine's emergency stop): the command goes to the safe state.
    pub fn emergency_stop(&mut self) {
        self.control.trip(FaultReason::EmergencyStop);
    }

    /// Clears a fault stop; the controller restarts in AgM from the next measurement.
    pub fn reset_fault(&mut self) {
        self.control.reset_fault();
    }

    /// The latched fault, while the loop is in a fault stop.
    pub fn fault(&self) -> Option<Fault> {
        self.control.fault()
    }

    /// The name of the preset the controller runs (the latest accepted one).
    pub fn preset_name(&self) -> &str {
        &self.preset_name
    }

    /// The SHA-256 (64 hex digits) of the preset the controller runs.
    pub fn preset_checksum(&self) -> &str {
        &self.preset_checksum
    }

    /// The loop inside, for tests and for hosts written in Rust.
    pub fn control_loop(&self) -> &ControlLoop {
        &self.control
    }
}

fn check_ramp(ramp_s: f64) -> Result<(), TargetError> {
    if ramp_s.is_finite() && (0.0..=MAX_RAMP_S).contains(&ramp_s) {
        Ok(())
    } else {
        Err(TargetError::RampTime(ramp_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> TargetController {
        TargetController::new(Preset::paper(), ControllerKind::Proposed)
    }

    #[test]
    fn a_refused_parameter_set_names_the_field_and_leaves_the_running_one() {
        let mut controller = paper();
        let before = *controller.params();
        let mut preset = Preset::paper();
        preset.controller.outer.damping_base_ns_per_m.z = -1.0;
        let error = controller
            .set_params_json(&preset.to_json(), "parameters", 0.0)
            .unwrap_err();
        assert!(error.field().unwrap().contains("damping_base_ns_per_m"), "{error}");
        preset = Preset::paper();
        preset.controller.sample_time_s = 0.001;
        let error = controller.set_params(preset, "parameters", 0.0).unwrap_err();
        assert_eq!(error.field().as_deref(), Some("controller.sample_time_s"), "{error}");
        assert!(
            controller
                .set_params(Preset::extended(), "parameters", f64::NAN)
                .is_err()
        );
        assert_eq!(*controller.params(), before);
        assert_eq!(controller.preset_checksum(), preset_checksum(&Preset::paper()));
    }

    #[test]
    fn new_parameters_are_reached_through_the_ramp_in_ramp_s_of_samples() {
        let mut controller = paper();
        let target = Preset::extended();
        controller.set_params(target.clone(), "parameters", 0.1).unwrap();
        let samples = (0.1 / controller.params().sample_time_s).round() as usize;
        let (mut ramping, mut steps) = (true, 0);
        while ramping {
            ramping = controller.step(&Measurement::default()).ramping;
            steps += 1;
        }
        assert_eq!(steps, samples);
        assert_eq!(*controller.params(), target.controller);
        assert_eq!(controller.preset_name(), target.name);
        assert_eq!(controller.preset_checksum(), preset_checksum(&target));
    }
}
