//! The controller's parameter set (the paper's section IV-A) and the preset file format.
//!
//! Every field carries its unit in its name. Domains live in [`CONTROLLER_SPECS`]; a preset is
//! validated once when it is loaded and the step functions trust what they are given.

use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::axes::{Axes, AxisRole};
use crate::spec::{self, ParamSpec, RangeError};

/// Version of the preset format written by this build.
pub const PRESET_FORMAT_VERSION: u32 = 1;

/// The paper's preset, shipped in `presets/paper.json` and compiled into the binary.
pub const PAPER_PRESET_JSON: &str = include_str!("../presets/paper.json");
/// The paper's preset with this project's extensions on.
pub const EXTENDED_PRESET_JSON: &str = include_str!("../presets/extended.json");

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
    /// Extension beyond the paper, 0 = off, 1 = on: at a switch the mode term that Φ brings in
    /// starts equal to the one it replaces (bumpless transfer), so the change from Λ_sv to Λ_sp
    /// does not step the robot's own force.
    #[serde(default)]
    pub bumpless_transfer: f64,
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
    /// torque the motors applied.
    #[serde(default = "default_actuation_delay_samples")]
    pub actuation_delay_samples: f64,
    /// On contacting axes, subtract the F/T reading (saturated, not through the 10 Hz
    /// conditioning filter, which the observer does not see) passed through the observer's own
    /// first-order lag (bandwidth K_r) in eq. (4), so both terms of F̂_en = F̂_ext − F_h lag alike as the operator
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

fn default_actuation_delay_samples() -> f64 {
    1.0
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

/// Why a preset or scenario file was refused.
#[derive(Debug, Error)]
pub enum FileError {
    #[error("{source_name}: cannot read: {error}")]
    Io { source_name: String, error: std::io::Error },
    #[error("{source_name}: field `{field}`: {message}")]
    Parse {
        source_name: String,
        field: String,
        message: String,
    },
    #[error("{source_name}: format_version {found} is not supported (this build reads {expected})")]
    Version {
        source_name: String,
        found: u32,
        expected: u32,
    },
    #[error("{source_name}: {error}")]
    Range { source_name: String, error: RangeError },
    #[error("{source_name}: {message}")]
    Invalid { source_name: String, message: String },
}

/// Parses JSON into `T`, naming the offending field path on failure. The text must be exactly
/// one JSON object (nothing after it) whose nested records are objects too: serde would accept a
/// positional array for a struct, which silently depends on the field order.
pub fn parse_json<T: serde::de::DeserializeOwned + Serialize>(text: &str, source_name: &str) -> Result<T, FileError> {
    let parse_error = |field: String, message: String| FileError::Parse {
        source_name: source_name.to_string(),
        field: if field.is_empty() || field == "." {
            "(top level)".into()
        } else {
            field
        },
        message,
    };
    let mut deserializer = serde_json::Deserializer::from_str(text);
    let value: T = serde_path_to_error::deserialize(&mut deserializer)
        .map_err(|err| parse_error(err.path().to_string(), err.into_inner().to_string()))?;
    deserializer
        .end()
        .map_err(|err| parse_error(String::new(), format!("unexpected text after the JSON object: {err}")))?;
    // `value` parsed, so the text is valid JSON and this parse cannot fail.
    let written: serde_json::Value =
        serde_json::from_str(text).map_err(|err| parse_error(String::new(), err.to_string()))?;
    let canonical = serde_json::to_value(&value).map_err(|err| parse_error(String::new(), err.to_string()))?;
    if let Some(field) = positional_record(&written, &canonical, String::new()) {
        return Err(parse_error(
            field,
            "expected an object with named fields, found a positional array".into(),
        ));
    }
    Ok(value)
}

/// The path of the first place where `written` has an array and the parsed value's own
/// serialization (`canonical`) an object: a record given positionally.
fn positional_record(written: &serde_json::Value, canonical: &serde_json::Value, path: String) -> Option<String> {
    use serde_json::Value;
    match (written, canonical) {
        (Value::Array(_), Value::Object(_)) => Some(path),
        (Value::Object(written), Value::Object(canonical)) => written.iter().find_map(|(key, w)| {
            let c = canonical.get(key)?;
            let inner = if path.is_empty() {
                key.clone()
            } else {
                format!("{path}.{key}")
            };
            positional_record(w, c, inner)
        }),
        (Value::Array(written), Value::Array(canonical)) => written
            .iter()
            .zip(canonical)
            .enumerate()
            .find_map(|(i, (w, c))| positional_record(w, c, format!("{path}[{i}]"))),
        _ => None,
    }
}

/// Parses a versioned file: its JSON (naming a bad field), then its `format_version`.
pub fn parse_versioned<T: serde::de::DeserializeOwned + Serialize>(
    text: &str,
    source_name: &str,
    expected_version: u32,
    version_of: impl Fn(&T) -> u32,
) -> Result<T, FileError> {
    let value: T = parse_json(text, source_name)?;
    let found = version_of(&value);
    if found != expected_version {
        return Err(FileError::Version {
            source_name: source_name.into(),
            found,
            expected: expected_version,
        });
    }
    Ok(value)
}

/// Reads a preset or scenario file through the guards of [`crate::files::read_input`] (regular
/// files only, at most 1 MiB); returns its display name and contents.
pub fn read_text(path: &Path) -> Result<(String, String), FileError> {
    crate::files::read_input(path)
}

/// Writes `text` to `path` atomically: a temporary file in the same folder, then a rename, so
/// the previous file stays intact until the new one is complete; a replaced file keeps its mode
/// (see [`crate::files::AtomicFile`]).
pub fn write_atomically(path: &Path, text: &str) -> std::io::Result<()> {
    crate::files::write_atomically(path, text.as_bytes())
}

impl ControllerParams {
    /// Checks every declared domain and the relations between fields.
    pub fn validate(&self) -> Result<(), RangeError> {
        spec::validate(self, CONTROLLER_SPECS)?;
        let bumpless = self.inner.bumpless_transfer;
        if bumpless != 0.0 && bumpless != 1.0 {
            return Err(RangeError {
                field: "inner.bumpless_transfer".into(),
                value: bumpless,
                min: 0.0,
                max: 1.0,
                unit: "0/1",
                symbol: "bumpless (0 = off or 1 = on)",
            });
        }
        let delay = self.observer.actuation_delay_samples;
        if delay.fract() != 0.0 {
            return Err(RangeError {
                field: "observer.actuation_delay_samples".into(),
                value: delay,
                min: 0.0,
                max: crate::control::MAX_ACTUATION_DELAY_SAMPLES as f64,
                unit: "samples",
                symbol: "d_τ (a whole number of samples)",
            });
        }
        for axis in 0..3 {
            if self.outer.damping_min_ns_per_m[axis] > self.outer.damping_base_ns_per_m[axis] {
                return Err(RangeError {
                    field: format!("outer.damping_min_ns_per_m.{}", crate::axes::AXIS_NAMES[axis]),
                    value: self.outer.damping_min_ns_per_m[axis],
                    min: CONTROLLER_SPECS[2].min,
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
            error: prefix_field(error, "controller."),
        })?;
        Ok(preset)
    }

    /// Reads, parses and validates a preset file.
    pub fn load(path: &Path) -> Result<Self, FileError> {
        let (name, text) = read_text(path)?;
        Self::from_json(&text, &name)
    }

    /// Pretty JSON; parsing it back gives an identical preset.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a preset always serializes") + "\n"
    }

    /// Saves atomically (see [`write_atomically`]).
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        write_atomically(path, &self.to_json())
    }
}

/// Prefixes the field name of a range error with the enclosing object's path.
pub fn prefix_field(mut error: RangeError, prefix: &str) -> RangeError {
    error.field = format!("{prefix}{}", error.field);
    error
}

const OUTER: &str = "Outer loop";
const TRANSITION: &str = "Transition";
const INNER: &str = "Inner loop";
const OBSERVER: &str = "Observer";
const HUMAN: &str = "Human force input";
const MODEL: &str = "Nominal model";
const BASELINE: &str = "Force-position baseline";

/// Domains of every numeric controller parameter, grouped as the paper groups them.
pub const CONTROLLER_SPECS: &[ParamSpec<ControllerParams>] = &[
    ParamSpec {
        path: "outer.inertia_kg",
        group: OUTER,
        symbol: "M_d",
        unit: "kg",
        equation: "eq. 7",
        min: 0.1,
        max: 1000.0,
        help: "Desired inertia of the admittance/impedance: larger feels heavier and reacts slower.",
        get: |p| p.outer.inertia_kg.as_slice(),
        get_mut: |p| p.outer.inertia_kg.as_mut_slice(),
    },
    ParamSpec {
        path: "outer.damping_base_ns_per_m",
        group: OUTER,
        symbol: "B_0",
        unit: "N·s/m",
        equation: "eq. 10",
        min: 1.0,
        max: 20000.0,
        help: "Damping before the force-dependent update: the speed per newton of push is about 1/B_0.",
        get: |p| p.outer.damping_base_ns_per_m.as_slice(),
        get_mut: |p| p.outer.damping_base_ns_per_m.as_mut_slice(),
    },
    ParamSpec {
        path: "outer.damping_min_ns_per_m",
        group: OUTER,
        symbol: "B_min",
        unit: "N·s/m",
        equation: "eq. 10",
        min: 1.0,
        max: 20000.0,
        help: "Floor of the variable damping, keeps B̂_d positive so the admittance stays passive (eq. 18).",
        get: |p| p.outer.damping_min_ns_per_m.as_slice(),
        get_mut: |p| p.outer.damping_min_ns_per_m.as_mut_slice(),
    },
    ParamSpec {
        path: "outer.stiffness_n_per_m",
        group: OUTER,
        symbol: "K_d",
        unit: "N/m",
        equation: "eq. 7",
        min: 0.0,
        max: 100000.0,
        help: "Stiffness toward the latched position x_d, active as Φ rises; holds position in AutM.",
        get: |p| p.outer.stiffness_n_per_m.as_slice(),
        get_mut: |p| p.outer.stiffness_n_per_m.as_mut_slice(),
    },
    ParamSpec {
        path: "outer.alpha_human_per_n",
        group: OUTER,
        symbol: "α_h",
        unit: "1/N",
        equation: "eq. 10",
        min: 0.0,
        max: 0.2,
        help: "Lowers the damping as the operator pushes harder: a firmer push moves the robot more easily.",
        get: |p| p.outer.alpha_human_per_n.as_slice(),
        get_mut: |p| p.outer.alpha_human_per_n.as_mut_slice(),
    },
    ParamSpec {
        path: "outer.alpha_environment_per_n",
        group: OUTER,
        symbol: "α_en",
        unit: "1/N",
        equation: "eq. 10",
        min: 0.0,
        max: 0.5,
        help: "Raises the damping with the contact force, so contact with the environment stays stable.",
        get: |p| p.outer.alpha_environment_per_n.as_slice(),
        get_mut: |p| p.outer.alpha_environment_per_n.as_mut_slice(),
    },
    ParamSpec {
        path: "outer.alpha_transition_per_n",
        group: OUTER,
        symbol: "α_t",
        unit: "1/N",
        equation: "eq. 10",
        min: 0.0,
        max: 0.5,
        help: "The paper's transition term: lowers the damping with the force error |F_d + F̂_en| once Φ rises, so a lost contact force is recovered faster.",
        get: |p| p.outer.alpha_transition_per_n.as_slice(),
        get_mut: |p| p.outer.alpha_transition_per_n.as_mut_slice(),
    },
    ParamSpec {
        path: "outer.human_force_gain",
        group: OUTER,
        symbol: "K_h",
        unit: "-",
        equation: "eq. 9",
        min: 0.0,
        max: 20.0,
        help: "Amplification of the operator's force; in contact the robot presses K_h times the hand force.",
        get: |p| p.outer.human_force_gain.as_slice(),
        get_mut: |p| p.outer.human_force_gain.as_mut_slice(),
    },
    ParamSpec {
        path: "transition.duration_s",
        group: TRANSITION,
        symbol: "t_t",
        unit: "s",
        equation: "eq. 8",
        min: 0.002,
        max: 10.0,
        help: "Time for the transition factor Φ to ramp between AgM (0) and AutM (1).",
        get: |p| std::slice::from_ref(&p.transition.duration_s),
        get_mut: |p| std::slice::from_mut(&mut p.transition.duration_s),
    },
    ParamSpec {
        path: "transition.stationary_speed_m_per_s",
        group: TRANSITION,
        symbol: "|ẋ_m| ≈ 0",
        unit: "m/s",
        equation: "Thm. 1",
        min: 0.0,
        max: 1.0,
        help: "Below this command speed the robot counts as stationary, the condition of Theorem 1 for a clean switch.",
        get: |p| std::slice::from_ref(&p.transition.stationary_speed_m_per_s),
        get_mut: |p| std::slice::from_mut(&mut p.transition.stationary_speed_m_per_s),
    },
    ParamSpec {
        path: "transition.release_feedforward",
        group: TRANSITION,
        symbol: "k_ff",
        unit: "-",
        equation: "ext. (eq. 24)",
        min: 0.0,
        max: 1.0,
        help: "Beyond the paper (0 = off): the fraction of the hand force released since the switch that the robot adds on the contacting axis, taking over the operator's share as the operator lets go.",
        get: |p| std::slice::from_ref(&p.transition.release_feedforward),
        get_mut: |p| std::slice::from_mut(&mut p.transition.release_feedforward),
    },
    ParamSpec {
        path: "transition.stopping_deceleration_m_per_s2",
        group: TRANSITION,
        symbol: "a_stop",
        unit: "m/s²",
        equation: "ext. (Thm. 1)",
        min: 0.0,
        max: 50.0,
        help: "Beyond the paper (0 = off): a switch while moving first stops the motion command at this deceleration, then latches x_d and ramps Φ, so Theorem 1's ẋ_m ≈ 0 holds at the latch.",
        get: |p| std::slice::from_ref(&p.transition.stopping_deceleration_m_per_s2),
        get_mut: |p| std::slice::from_mut(&mut p.transition.stopping_deceleration_m_per_s2),
    },
    ParamSpec {
        path: "inner.velocity_gain_per_s",
        group: INNER,
        symbol: "Λ_sv",
        unit: "1/s",
        equation: "eq. 19",
        min: 0.0,
        max: 200.0,
        help: "Velocity mode (AgM): gain on the integrated velocity error.",
        get: |p| p.inner.velocity_gain_per_s.as_slice(),
        get_mut: |p| p.inner.velocity_gain_per_s.as_mut_slice(),
    },
    ParamSpec {
        path: "inner.position_gain_per_s",
        group: INNER,
        symbol: "Λ_sp",
        unit: "1/s",
        equation: "eq. 19",
        min: 0.0,
        max: 200.0,
        help: "Position mode (AutM): gain on the position error.",
        get: |p| p.inner.position_gain_per_s.as_slice(),
        get_mut: |p| p.inner.position_gain_per_s.as_mut_slice(),
    },
    ParamSpec {
        path: "inner.sliding_gain_nm_s_per_rad",
        group: INNER,
        symbol: "K_s",
        unit: "N·m·s/rad",
        equation: "eq. 24",
        min: 0.0,
        max: 50.0,
        help: "Sliding gain: torque per unit of sliding vector s. With one sample of delay keep K_s·T/J well below 1.",
        get: |p| p.inner.sliding_gain_nm_s_per_rad.as_slice(),
        get_mut: |p| p.inner.sliding_gain_nm_s_per_rad.as_mut_slice(),
    },
    ParamSpec {
        path: "inner.adaptation_gain_inertia",
        group: INNER,
        symbol: "Γ₁",
        unit: "joint units",
        equation: "eq. 25",
        min: 0.0,
        max: 1.0,
        help: "Adaptation rate of the inertia estimate â₁.",
        get: |p| p.inner.adaptation_gain_inertia.as_slice(),
        get_mut: |p| p.inner.adaptation_gain_inertia.as_mut_slice(),
    },
    ParamSpec {
        path: "inner.adaptation_gain_second",
        group: INNER,
        symbol: "Γ₂",
        unit: "joint units",
        equation: "eq. 25",
        min: 0.0,
        max: 1.0,
        help: "Adaptation rate of â₂: viscous friction (X, Y) or gravity torque (Z).",
        get: |p| p.inner.adaptation_gain_second.as_slice(),
        get_mut: |p| p.inner.adaptation_gain_second.as_mut_slice(),
    },
    ParamSpec {
        path: "inner.bumpless_transfer",
        group: INNER,
        symbol: "bumpless",
        unit: "0/1",
        equation: "ext. (eq. 19)",
        min: 0.0,
        max: 1.0,
        help: "Beyond the paper (0 = off, 1 = on): at a switch the inner loop's new mode term starts equal to the one it replaces, so the step from Λ_sv to Λ_sp does not push the contact.",
        get: |p| std::slice::from_ref(&p.inner.bumpless_transfer),
        get_mut: |p| std::slice::from_mut(&mut p.inner.bumpless_transfer),
    },
    ParamSpec {
        path: "observer.bandwidth_per_s",
        group: OBSERVER,
        symbol: "K_r",
        unit: "1/s",
        equation: "eq. 3",
        min: 0.1,
        max: 250.0,
        help: "Observer bandwidth: the estimate follows the true external force with time constant 1/K_r.",
        get: |p| p.observer.bandwidth_per_s.as_slice(),
        get_mut: |p| p.observer.bandwidth_per_s.as_mut_slice(),
    },
    ParamSpec {
        path: "observer.tare_duration_s",
        group: OBSERVER,
        symbol: "t_tare",
        unit: "s",
        equation: "eq. 4",
        min: 0.01,
        max: 5.0,
        help: "A payload tare averages the vertical F̂_en over this time (tool at rest, touching nothing) and removes it from F̂_en.",
        get: |p| std::slice::from_ref(&p.observer.tare_duration_s),
        get_mut: |p| std::slice::from_mut(&mut p.observer.tare_duration_s),
    },
    ParamSpec {
        path: "observer.actuation_delay_samples",
        group: OBSERVER,
        symbol: "d_τ",
        unit: "samples",
        equation: "eq. 3",
        min: 0.0,
        max: crate::control::MAX_ACTUATION_DELAY_SAMPLES as f64,
        help: "Delay between a torque command and the torque, as the controller believes; the observer integrates the command sent this many samples earlier.",
        get: |p| std::slice::from_ref(&p.observer.actuation_delay_samples),
        get_mut: |p| std::slice::from_mut(&mut p.observer.actuation_delay_samples),
    },
    ParamSpec {
        path: "human_force.filter_cutoff_hz",
        group: HUMAN,
        symbol: "f_c",
        unit: "Hz",
        equation: "§IV-A",
        min: 0.1,
        max: 240.0,
        help: "Cut-off of the low-pass on the measured human force.",
        get: |p| std::slice::from_ref(&p.human_force.filter_cutoff_hz),
        get_mut: |p| std::slice::from_mut(&mut p.human_force.filter_cutoff_hz),
    },
    ParamSpec {
        path: "human_force.saturation_n",
        group: HUMAN,
        symbol: "|F_h|max",
        unit: "N",
        equation: "§IV-A",
        min: 0.1,
        max: 1000.0,
        help: "The filtered human force is clamped to this magnitude per axis.",
        get: |p| p.human_force.saturation_n.as_slice(),
        get_mut: |p| p.human_force.saturation_n.as_mut_slice(),
    },
    ParamSpec {
        path: "model.transmission_m_per_rad",
        group: MODEL,
        symbol: "J",
        unit: "m/rad",
        equation: "eq. 1",
        min: 1e-4,
        max: 1.0,
        help: "Transmission ratio of each axis (belt pulley radius): x = J q.",
        get: |p| p.model.transmission_m_per_rad.as_slice(),
        get_mut: |p| p.model.transmission_m_per_rad.as_mut_slice(),
    },
    ParamSpec {
        path: "model.inertia_kg_m2",
        group: MODEL,
        symbol: "M̂",
        unit: "kg·m²",
        equation: "eqs. 3, 23",
        min: 1e-7,
        max: 10.0,
        help: "Inertia seen by the motor; the observer's momentum and the initial â₁.",
        get: |p| p.model.inertia_kg_m2.as_slice(),
        get_mut: |p| p.model.inertia_kg_m2.as_mut_slice(),
    },
    ParamSpec {
        path: "model.viscous_friction_nm_s_per_rad",
        group: MODEL,
        symbol: "b̂",
        unit: "N·m·s/rad",
        equation: "eq. 3",
        min: 0.0,
        max: 10.0,
        help: "Known viscous friction (observer model τ_f; initial â₂ on X and Y).",
        get: |p| p.model.viscous_friction_nm_s_per_rad.as_slice(),
        get_mut: |p| p.model.viscous_friction_nm_s_per_rad.as_mut_slice(),
    },
    ParamSpec {
        path: "model.coulomb_friction_nm",
        group: MODEL,
        symbol: "f̂_c",
        unit: "N·m",
        equation: "eq. 3",
        min: 0.0,
        max: 10.0,
        help: "Known Coulomb friction (observer model τ_f).",
        get: |p| p.model.coulomb_friction_nm.as_slice(),
        get_mut: |p| p.model.coulomb_friction_nm.as_mut_slice(),
    },
    ParamSpec {
        path: "model.gravity_torque_nm",
        group: MODEL,
        symbol: "ĝ",
        unit: "N·m",
        equation: "eqs. 3, 23",
        min: -100.0,
        max: 100.0,
        help: "Holding torque against gravity (vertical axis); initial â₂ on Z.",
        get: |p| p.model.gravity_torque_nm.as_slice(),
        get_mut: |p| p.model.gravity_torque_nm.as_mut_slice(),
    },
    ParamSpec {
        path: "force_position.position_bandwidth_hz",
        group: BASELINE,
        symbol: "f_pos",
        unit: "Hz",
        equation: "Exp1",
        min: 0.1,
        max: 100.0,
        help: "Bandwidth of the baseline's AutM position controller (20 Hz in the paper).",
        get: |p| std::slice::from_ref(&p.force_position.position_bandwidth_hz),
        get_mut: |p| std::slice::from_mut(&mut p.force_position.position_bandwidth_hz),
    },
    ParamSpec {
        path: "force_position.position_damping_ratio",
        group: BASELINE,
        symbol: "ζ_pos",
        unit: "-",
        equation: "Exp1",
        min: 0.05,
        max: 5.0,
        help: "Damping ratio of the baseline's AutM position controller.",
        get: |p| std::slice::from_ref(&p.force_position.position_damping_ratio),
        get_mut: |p| std::slice::from_mut(&mut p.force_position.position_damping_ratio),
    },
    ParamSpec {
        path: "force_position.force_damping_ns_per_m",
        group: BASELINE,
        symbol: "B_f",
        unit: "N·s/m",
        equation: "Exp1",
        min: 0.0,
        max: 20000.0,
        help: "Velocity damping of the baseline's AgM force controller.",
        get: |p| p.force_position.force_damping_ns_per_m.as_slice(),
        get_mut: |p| p.force_position.force_damping_ns_per_m.as_mut_slice(),
    },
    ParamSpec {
        path: "sample_time_s",
        group: TRANSITION,
        symbol: "T",
        unit: "s",
        equation: "§IV-A",
        min: 1e-4,
        max: 0.05,
        help: "Control sample time.",
        get: |p| std::slice::from_ref(&p.sample_time_s),
        get_mut: |p| std::slice::from_mut(&mut p.sample_time_s),
    },
];
