//! The controller's parameter set (the paper's section IV-A) and the preset file format.
//!
//! Every field carries its unit in its name. Domains live in [`CONTROLLER_SPECS`]; a preset is
//! validated once when it is loaded and the step functions trust what they are given.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::common::axes::{Axes, AxisRole};
use crate::common::files::{FileError, parse_versioned};
use crate::common::spec::{self, RangeError};

mod ramp;
mod specs;
pub use ramp::GainRamp;
pub use specs::CONTROLLER_SPECS;

/// Version of the preset format written by this build.
pub const PRESET_FORMAT_VERSION: u32 = 1;

/// The longest actuation delay the controller can model (`observer.actuation_delay_samples`):
/// the length of its ring of sent torques.
pub const MAX_ACTUATION_DELAY_SAMPLES: usize = 8;

/// The paper's preset, shipped in `presets/paper.json` and compiled into the binary.
pub const PAPER_PRESET_JSON: &str = include_str!("../../presets/paper.json");
/// The paper's preset with this project's extensions on.
pub const EXTENDED_PRESET_JSON: &str = include_str!("../../presets/extended.json");

/// Outer loop: unified variable admittance/impedance, eqs. (7)-(12).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OuterLoopParams {
    /// M_d, desired inertia (eq. 7), > 0.
    pub inertia_kg: Axes,
    /// B_0, nominal damping before the force-dependent update (eq. 10), > 0.
    pub damping_base_ns_per_m: Axes,
    /// B_min, the positive floor that keeps B̂_d > 0 (the paper sets it empirically).
    pub damping_min_ns_per_m: Axes,
    /// K_d, desired stiffness toward the latched x_d in AutM (eq. 7), >= 0.
    pub stiffness_n_per_m: Axes,
    /// α_h, damping reduction per newton of human force (eq. 10).
    pub alpha_human_per_n: Axes,
    /// α_en, damping increase per newton of environment force (eq. 10).
    pub alpha_environment_per_n: Axes,
    /// α_t, damping reduction per newton of force error during and after the transition (eq. 10).
    pub alpha_transition_per_n: Axes,
    /// K_h, human force amplification (eq. 9), dimensionless.
    pub human_force_gain: Axes,
}

/// Transition factor and axis roles, eqs. (8) and (13).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransitionParams {
    /// t_t, time for Φ to ramp between 0 and 1 (eq. 8).
    pub duration_s: f64,
    /// Role of each axis in AutM.
    pub axis_roles: [AxisRole; 3],
    /// Speed of the motion command below which the robot counts as stationary, the condition of
    /// Theorem 1 (ẋ_m ≈ 0) for a clean switch.
    pub stationary_speed_m_per_s: f64,
    /// Extension beyond the paper, 0 = off (the paper: x_d latched at the press whatever the
    /// speed). A switch to AutM that comes while the motion command moves first brings it to rest
    /// at no more than this deceleration, holding Φ's ramp until it is stationary, and latches
    /// x_d where it stopped; the command's speed stays capped at the stationary speed until Φ = 1.
    #[serde(default)]
    pub stopping_deceleration_m_per_s2: f64,
    /// Extension beyond the paper, 0 ..= 1, 0 = off: on contacting axes in AutM the robot adds
    /// this fraction of the hand force released since the switch, F_h(t_s) − F_h(t), as a
    /// feed-forward force, so it takes over the operator's share as the operator lets go.
    #[serde(default)]
    pub release_feedforward: f64,
    /// Extension beyond the paper, off = the paper's eq. (13) (x_d = x(t_s)): on contacting axes
    /// latch x_d at the motion command x_m(t_s) instead of the measured position. In contact x_m
    /// sits inside the surface (by what the contact force needs); latched at x, Φ's ramp switches
    /// the spring K_d in stretched by that much, storing ½ K_d e² from nowhere and leaving a
    /// steady pull of K_d e on the contact force. On contacting axes the latched position is no
    /// goal of its own (the force is), so nothing is lost.
    #[serde(default)]
    pub latch_command_position: bool,
}

/// How the inner loop's sliding vector is formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InnerLoopMode {
    /// The paper's eq. (19): velocity mode in AgM, position mode in AutM, blended by Φ.
    #[default]
    Unified,
    /// Held in velocity mode whatever Φ is (an ablation, and the VAC baseline's loop).
    VelocityOnly,
}

/// Inner loop: unified adaptive position/velocity control, eqs. (19)-(25). Joint units are those
/// of the drive: rad and N·m at the motor shaft.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InnerLoopParams {
    /// Λ_sv, gain on the integrated velocity error in velocity mode (eq. 19).
    pub velocity_gain_per_s: Axes,
    /// Λ_sp, gain on the position error in position mode (eq. 19).
    pub position_gain_per_s: Axes,
    /// K_s, sliding gain (eq. 24).
    pub sliding_gain_nm_s_per_rad: Axes,
    /// Γ row 1: adaptation gain of the inertia estimate (eq. 25).
    pub adaptation_gain_inertia: Axes,
    /// Γ row 2: adaptation gain of the second parameter, viscous friction on horizontal axes and
    /// the gravity torque on the vertical axis (eq. 25).
    pub adaptation_gain_second: Axes,
    /// Unified (the paper) or held in velocity mode (ablation).
    pub mode: InnerLoopMode,
    /// Extension beyond the paper, off by default: at a switch the mode term that Φ brings in
    /// starts equal to the one it replaces (bumpless transfer), so the change from Λ_sv to Λ_sp
    /// does not step the robot's own force. Files written before it was a flag hold 0 or 1.
    #[serde(default, deserialize_with = "legacy::flag")]
    pub bumpless_transfer: bool,
    /// Extension beyond the paper, 0 (off) by default: the fraction of each drive's sliding
    /// feedback K_s s its passivity controller withdraws per joule its loop generated, by the
    /// drive's passivity observer, 1/J (`control::passivity::DrivePassivity`). A gain, so that
    /// a gain ramp turning it on passes through gentle values.
    #[serde(default = "Axes::zeros")]
    pub passivity_fade_per_j: Axes,
    /// Extension beyond the paper, 0 (off) by default: c_L, the weight of the second difference
    /// of the measured joint speed added to the speed the sliding feedback damps, a phase lead
    /// that keeps K_s s a damper through the loop's 2-sample lag at a stiff contact's 70 Hz
    /// (eq. PL, `control::passivity::SpeedLead`), dimensionless, 0 ..= 1.5.
    #[serde(default = "Axes::zeros")]
    pub speed_lead: Axes,
}

/// Generalized-momentum observer, eqs. (3)-(4).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverParams {
    /// K_r, observer bandwidth (eq. 3); the residual is a first-order lag of τ_ext with time
    /// constant 1/K_r.
    pub bandwidth_per_s: Axes,
    /// Samples between a torque command and the torque it produces, as the controller believes
    /// of its drives (a whole number, 0 ..= 8). The observer integrates the command it sent this
    /// many samples before the interval, since a real controller knows its commands, not the
    /// torque the motors applied. Files written before it was a count hold it as `1.0`.
    #[serde(default = "default_actuation_delay_samples", deserialize_with = "legacy::count")]
    pub actuation_delay_samples: u32,
    /// On contacting axes, subtract the F/T reading (saturated, not through the 10 Hz
    /// conditioning filter, which the observer does not see) passed through the observer's own
    /// first-order lag (bandwidth K_r) in eq. (4), so both terms of F̂_en = F̂_ext − F_h lag alike
    /// as the operator
    /// lets go of the contact; off is the paper's eq. (4). (On position-maintaining axes the
    /// lagged F_h would leave the hand's release in F̂_en for 1/K_r and push the held position.)
    #[serde(default)]
    pub lag_human_force: bool,
    /// Time over which a payload tare averages F̂_en on the vertical axis (the tool at rest in
    /// free space), 0.01 ..= 5 s.
    #[serde(default = "default_tare_duration_s")]
    pub tare_duration_s: f64,
}

fn default_tare_duration_s() -> f64 {
    0.2
}

fn default_actuation_delay_samples() -> u32 {
    1
}

/// Readers for the flag and the count that earlier preset files wrote as numbers (`0.0`/`1.0`,
/// `1.0`): the old spelling still loads, anything else is refused with the field named.
mod legacy {
    use serde::Deserialize;
    use serde::de::{Deserializer, Error, Unexpected};

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum BoolOrNumber {
        Bool(bool),
        Number(f64),
    }

    pub fn flag<'de, D: Deserializer<'de>>(deserializer: D) -> Result<bool, D::Error> {
        match BoolOrNumber::deserialize(deserializer)? {
            BoolOrNumber::Bool(on) => Ok(on),
            BoolOrNumber::Number(x) if x == 0.0 || x == 1.0 => Ok(x == 1.0),
            BoolOrNumber::Number(x) => Err(D::Error::invalid_value(Unexpected::Float(x), &"true or false")),
        }
    }

    pub fn count<'de, D: Deserializer<'de>>(deserializer: D) -> Result<u32, D::Error> {
        let x = f64::deserialize(deserializer)?;
        if x.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&x) {
            Ok(x as u32)
        } else {
            Err(D::Error::invalid_value(Unexpected::Float(x), &"a whole number ≥ 0"))
        }
    }
}

/// Conditioning of the measured human force before use (the paper's practical note).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumanForceInputParams {
    /// Cut-off of the first-order low-pass applied to F_h.
    pub filter_cutoff_hz: f64,
    /// |F_h| is clamped to this per axis after filtering.
    pub saturation_n: Axes,
}

/// What the controller knows of the robot: datasheet values of the drive train, in joint units.
/// The observer uses them and the adaptive loop starts from them (the paper's initial â).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalModelParams {
    /// Transmission ratio J (dx = J dq): the belt pulley radius.
    pub transmission_m_per_rad: Axes,
    /// Inertia seen by the motor (rotor plus reflected carriage mass).
    pub inertia_kg_m2: Axes,
    /// Viscous friction at the motor shaft.
    pub viscous_friction_nm_s_per_rad: Axes,
    /// Coulomb friction at the motor shaft.
    pub coulomb_friction_nm: Axes,
    /// Torque that holds the axis against gravity, g(q) (non-zero on the vertical axis only).
    pub gravity_torque_nm: Axes,
}

/// The force-position baseline of the paper's Exp1.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForcePositionParams {
    /// Closed-loop bandwidth of the AutM position controller (20 Hz in the paper).
    pub position_bandwidth_hz: f64,
    /// Damping ratio of the AutM position controller.
    pub position_damping_ratio: f64,
    /// Velocity damping injected by the AgM force controller so that hand and robot are stable
    /// together.
    pub force_damping_ns_per_m: Axes,
}

/// Everything a controller step needs besides its state and measurement.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerParams {
    /// Sample time of the control loop.
    pub sample_time_s: f64,
    pub outer: OuterLoopParams,
    pub transition: TransitionParams,
    pub inner: InnerLoopParams,
    pub observer: ObserverParams,
    pub human_force: HumanForceInputParams,
    pub model: NominalModelParams,
    pub force_position: ForcePositionParams,
}

/// A preset file: a named, versioned controller parameter set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    pub format_version: u32,
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub controller: ControllerParams,
}

impl ControllerParams {
    /// Checks every declared domain and the relations between fields.
    pub fn validate(&self) -> Result<(), RangeError> {
        spec::validate(self, CONTROLLER_SPECS)?;
        for axis in 0..3 {
            if self.outer.damping_min_ns_per_m[axis] > self.outer.damping_base_ns_per_m[axis] {
                return Err(RangeError {
                    field: format!("outer.damping_min_ns_per_m.{}", crate::common::axes::AXIS_NAMES[axis]),
                    value: self.outer.damping_min_ns_per_m[axis],
                    min: spec::row(CONTROLLER_SPECS, "outer.damping_min_ns_per_m").min,
                    max: self.outer.damping_base_ns_per_m[axis],
                    unit: "N·s/m",
                    symbol: "B_min (must not exceed B_0)",
                });
            }
        }
        Ok(())
    }

    /// The paper's parameter set.
    pub fn paper() -> Self {
        Preset::paper().controller
    }
}

impl Preset {
    /// The paper's preset (compiled in from `presets/paper.json`).
    pub fn paper() -> Self {
        Self::from_json(PAPER_PRESET_JSON, "presets/paper.json").expect("the shipped paper preset is valid")
    }

    /// The extended preset (compiled in from `presets/extended.json`).
    pub fn extended() -> Self {
        Self::from_json(EXTENDED_PRESET_JSON, "presets/extended.json").expect("the shipped extended preset is valid")
    }

    /// Parses and validates a preset.
    pub fn from_json(text: &str, source_name: &str) -> Result<Self, FileError> {
        let preset: Preset = parse_versioned(text, source_name, PRESET_FORMAT_VERSION, |p: &Preset| p.format_version)?;
        preset.controller.validate().map_err(|error| FileError::Range {
            source_name: source_name.into(),
            error: error.within("controller."),
        })?;
        Ok(preset)
    }

    /// Reads, parses and validates a preset file.
    pub fn load(path: &Path) -> Result<Self, FileError> {
        let (name, text) = crate::common::files::read_input(path)?;
        Self::from_json(&text, &name)
    }

    /// Pretty JSON; parsing it back gives an identical preset.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a preset always serializes") + "\n"
    }

    /// Saves atomically (see [`crate::common::files::AtomicFile`]).
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        crate::common::files::write_atomically(path, self.to_json().as_bytes())
    }
}
