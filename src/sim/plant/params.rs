//! Parameters of the simulated gantry: drives, friction, limits, sensor and platform.

use serde::{Deserialize, Serialize};

use super::friction::LugreParams;
use crate::common::axes::Axes;
use crate::common::spec::{ParamSpec, RangeError, param_spec};

/// The wrist F/T sensor (an ATI Nano-25 class sensor).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSensorParams {
    /// Standard deviation of white measurement noise per axis.
    pub noise_std_n: f64,
    /// Constant offset left after taring, per axis.
    pub bias_n: Axes,
    /// Cut-off of the sensor's own first-order filter.
    pub filter_cutoff_hz: f64,
}

/// The flat platform below the tool (wood under a 3D-printed part), a Hunt–Crossley contact.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlatformParams {
    /// Whether there is a platform at all (Exp1 runs in free space).
    pub present: bool,
    /// Height of the top surface in the Z axis' coordinate.
    pub height_m: f64,
    /// Centre of the top surface, X and Y.
    pub center_m: [f64; 2],
    /// Size of the top surface, X and Y.
    pub size_m: [f64; 2],
    /// Contact stiffness k of F_n = k δ (1 + 1.5 c δ̇).
    pub stiffness_n_per_m: f64,
    /// Hunt–Crossley damping c (s/m); 1.5 c is the fraction of k δ added per m/s of penetration rate.
    pub damping_s_per_m: f64,
    /// Coulomb coefficient of the tool sliding on the part.
    pub friction_coefficient: f64,
}

/// The simulated 3-axis belt-driven gantry. Per-axis values are X, Y, Z; the X carriage carries
/// Y and Z, the Y carriage carries Z, gravity acts on Z.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantParams {
    /// Mass each axis moves (X: its carriage plus the Y and Z axes; Z: slide, tool and holder).
    pub moving_mass_kg: Axes,
    /// Motor rotor plus pulley inertia at the shaft.
    pub rotor_inertia_kg_m2: Axes,
    /// Belt pulley radius, the transmission x = r q.
    pub pulley_radius_m: Axes,
    /// True viscous friction σ2 of each axis, at the carriage (LuGre, see `friction.rs`).
    pub viscous_friction_ns_per_m: Axes,
    /// True Coulomb (sliding) friction F_c of each axis, at the carriage.
    pub coulomb_friction_n: Axes,
    /// True static (break-away) friction F_s ≥ F_c of each axis, at the carriage.
    pub static_friction_n: Axes,
    /// Stribeck speed v_s: below it friction rises from F_c toward F_s.
    pub stribeck_speed_m_per_s: Axes,
    /// LuGre bristle stiffness σ0: the pre-sliding spring (F_s / σ0 is the break-away deflection).
    pub bristle_stiffness_n_per_m: Axes,
    /// LuGre bristle damping σ1 at rest: damps the pre-sliding spring mode.
    pub bristle_damping_ns_per_m: Axes,
    /// Speed v_d above which the bristle damping fades out, σ1(v) = σ1 exp(−(v/v_d)²).
    pub bristle_damping_fade_speed_m_per_s: Axes,
    /// Peak motor torque; commands beyond it are clipped.
    pub torque_limit_nm: Axes,
    /// Lower end of travel (end stop).
    pub travel_min_m: Axes,
    /// Upper end of travel (end stop).
    pub travel_max_m: Axes,
    /// Stiffness of the rubber end stops.
    pub end_stop_stiffness_n_per_m: f64,
    /// Damping of the end stops.
    pub end_stop_damping_ns_per_m: f64,
    /// Holding force of the brakes when the drives are disabled.
    pub brake_force_n: f64,
    /// Encoder resolution at the motor shaft.
    pub encoder_counts_per_rev: f64,
    /// Extra mass on the tool, unknown to the controller's model.
    pub payload_kg: f64,
    /// Gravitational acceleration (acts along −Z).
    pub gravity_m_per_s2: f64,
    /// Integration step of the plant; the control sample is split into ceil(T / substep) steps.
    pub substep_s: f64,
    /// Samples between a command and its effect at the motor.
    pub actuation_delay_samples: u32,
    /// How the sub-steps integrate. Absent in a file: semi-implicit Euler, which is what a file
    /// written before the field existed meant; the shipped scenarios say velocity Verlet.
    #[serde(default)]
    pub integrator: Integrator,
    pub sensor: ForceSensorParams,
    pub platform: PlatformParams,
}

/// The plant's integration scheme over its sub-steps (see `plant/mod.rs`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// First order; the shipped scenarios' scheme until 2026-12-20, at 20 sub-steps a sample.
    #[default]
    SemiImplicitEuler,
    /// Second order, with finer samples on bristle slip-backs and brake changes: the shipped
    /// scenarios' scheme, at 6 sub-steps a sample ([`DEFAULT_SUBSTEP_S`]), where its open-loop
    /// error is below semi-implicit Euler's at 20 (docs/performance.md).
    VelocityVerlet,
}

/// The shipped plant step: 6 velocity-Verlet sub-steps a 2 ms sample (ceil(2 ms / h) = 6). Its
/// open-loop error is below semi-implicit Euler's at 20 sub-steps (the former default) on every
/// replayed run and at most 0.25 µm, about a quarter of an encoder count (`tests/substep.rs`;
/// docs/performance.md, where 5 sub-steps would also do).
pub const DEFAULT_SUBSTEP_S: f64 = 3.334e-4;

/// The longest actuation delay the plant models.
pub const MAX_ACTUATION_DELAY_SAMPLES: u32 = 8;

/// Largest ω h = sqrt(σ0 / m) h (and σ1 h / m) of the bristle mode the sub-step may have:
/// a quarter of the semi-implicit Euler bound (2), at least 12 sub-steps per period.
pub const MAX_BRISTLE_STEP_RATIO: f64 = 0.5;

impl PlantParams {
    /// Mass felt at the carriage of `axis`, rotor included: m + payload + J_rotor / r².
    pub fn effective_mass_kg(&self, axis: usize) -> f64 {
        let r = self.pulley_radius_m[axis];
        self.moving_mass_kg[axis] + self.payload_kg + self.rotor_inertia_kg_m2[axis] / (r * r)
    }

    /// The heaviest payload the vertical drive can lift on its own, kg: the peak torque at the
    /// pulley, τ_max / r, less the weight of the moving mass and the friction on the way up,
    /// which is the break-away level F_s at the start and F_c + σ2 v once sliding at `speed_m_per_s`
    /// (docs/verdicts.md derives it for the shipped gantry). Acceleration is left out: this is
    /// the quasi-static bound, what a slow lift needs.
    pub fn liftable_payload_kg(&self, speed_m_per_s: f64) -> f64 {
        let z = crate::common::axes::VERTICAL_AXIS;
        let drive_n = self.torque_limit_nm[z] / self.pulley_radius_m[z];
        let friction_n = self.static_friction_n[z].max(self.friction(z).steady_state_n(speed_m_per_s.abs(), 0.0));
        (drive_n - friction_n) / self.gravity_m_per_s2 - self.moving_mass_kg[z]
    }

    /// The LuGre friction of `axis`.
    pub fn friction(&self, axis: usize) -> LugreParams {
        LugreParams {
            coulomb_n: self.coulomb_friction_n[axis],
            static_n: self.static_friction_n[axis],
            stribeck_speed_m_per_s: self.stribeck_speed_m_per_s[axis],
            bristle_stiffness_n_per_m: self.bristle_stiffness_n_per_m[axis],
            bristle_damping_ns_per_m: self.bristle_damping_ns_per_m[axis],
            damping_fade_speed_m_per_s: self.bristle_damping_fade_speed_m_per_s[axis],
            viscous_ns_per_m: self.viscous_friction_ns_per_m[axis],
        }
    }

    /// Checks every declared domain and the relations between fields.
    pub fn validate(&self) -> Result<(), RangeError> {
        crate::common::spec::validate(self, PLANT_SPECS)?;
        for axis in 0..3 {
            let name = crate::common::axes::AXIS_NAMES[axis];
            if self.static_friction_n[axis] < self.coulomb_friction_n[axis] {
                return Err(RangeError {
                    field: format!("static_friction_n.{name}"),
                    value: self.static_friction_n[axis],
                    min: self.coulomb_friction_n[axis],
                    max: f64::INFINITY,
                    unit: "N",
                    symbol: "F_s must not lie below coulomb_friction_n (F_c)",
                });
            }
            // The pre-sliding spring σ0 on the axis' mass and the bristle damping σ1 are
            // integrated explicitly at the sub-step: keep ω h and σ1 h / m well inside the
            // semi-implicit Euler bound of 2, so the sub-step resolves the mode (≥ 12 steps a period).
            let mass = self.effective_mass_kg(axis);
            let omega_h = (self.bristle_stiffness_n_per_m[axis] / mass).sqrt() * self.substep_s;
            let damping_h = self.bristle_damping_ns_per_m[axis] / mass * self.substep_s;
            if omega_h.max(damping_h) > MAX_BRISTLE_STEP_RATIO {
                return Err(RangeError {
                    field: "substep_s".into(),
                    value: self.substep_s,
                    min: 0.0,
                    max: self.substep_s * MAX_BRISTLE_STEP_RATIO / omega_h.max(damping_h),
                    unit: "s",
                    symbol: "too coarse for the bristle mode sqrt(σ0/m) or σ1/m of axis",
                });
            }
            if self.travel_min_m[axis] >= self.travel_max_m[axis] {
                return Err(RangeError {
                    field: format!("travel_min_m.{}", crate::common::axes::AXIS_NAMES[axis]),
                    value: self.travel_min_m[axis],
                    min: f64::NEG_INFINITY,
                    max: self.travel_max_m[axis],
                    unit: "m",
                    symbol: "must lie below travel_max_m",
                });
            }
        }
        if self.actuation_delay_samples > MAX_ACTUATION_DELAY_SAMPLES {
            return Err(RangeError {
                field: "actuation_delay_samples".into(),
                value: self.actuation_delay_samples as f64,
                min: 0.0,
                max: MAX_ACTUATION_DELAY_SAMPLES as f64,
                unit: "samples",
                symbol: "delay",
            });
        }
        Ok(())
    }
}

impl Default for PlantParams {
    /// The documented simulated gantry (see docs/model.md).
    fn default() -> Self {
        Self {
            moving_mass_kg: Axes::new(25.0, 10.0, 5.0),
            rotor_inertia_kg_m2: Axes::new(1.0e-4, 1.0e-4, 1.0e-4),
            pulley_radius_m: Axes::new(0.02, 0.02, 0.02),
            viscous_friction_ns_per_m: Axes::new(30.0, 30.0, 30.0),
            coulomb_friction_n: Axes::new(8.0, 5.0, 4.0),
            static_friction_n: Axes::new(8.0, 5.0, 4.0),
            stribeck_speed_m_per_s: Axes::new(1.0e-3, 1.0e-3, 1.0e-3),
            bristle_stiffness_n_per_m: Axes::new(1.0e6, 1.0e6, 1.0e6),
            bristle_damping_ns_per_m: Axes::new(5000.0, 3200.0, 2300.0),
            bristle_damping_fade_speed_m_per_s: Axes::new(0.05, 0.05, 0.05),
            torque_limit_nm: Axes::new(4.0, 3.0, 3.0),
            travel_min_m: Axes::new(0.0, 0.0, 0.0),
            travel_max_m: Axes::new(0.8, 0.6, 0.3),
            end_stop_stiffness_n_per_m: 1.0e6,
            end_stop_damping_ns_per_m: 2000.0,
            brake_force_n: 300.0,
            encoder_counts_per_rev: 131072.0,
            payload_kg: 0.0,
            gravity_m_per_s2: 9.81,
            substep_s: DEFAULT_SUBSTEP_S,
            actuation_delay_samples: 1,
            integrator: Integrator::VelocityVerlet,
            sensor: ForceSensorParams {
                noise_std_n: 0.05,
                bias_n: Axes::zeros(),
                filter_cutoff_hz: 200.0,
            },
            platform: PlatformParams {
                present: true,
                height_m: 0.05,
                center_m: [0.4, 0.3],
                size_m: [0.4, 0.3],
                stiffness_n_per_m: 5.0e4,
                damping_s_per_m: 0.2,
                friction_coefficient: 0.3,
            },
        }
    }
}

/// Domains of the plant's numeric fields, generated by `build.rs` from `plant_specs.md` beside
/// this file.
pub const PLANT_SPECS: &[ParamSpec<PlantParams>] = include!(concat!(env!("OUT_DIR"), "/plant_specs.rs"));

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_z_drive_lifts_9_87_kg_and_9_46_kg_with_8_n_of_friction() {
        // docs/verdicts.md: (3 N·m / 0.02 m − 5 kg · 9.81 − (F_c + 30 N·s/m · 5 mm/s)) / 9.81.
        let mut plant = PlantParams::default();
        let slow_lift = 0.005;
        assert!((plant.liftable_payload_kg(slow_lift) - 96.80 / 9.81).abs() < 1e-9);
        plant.coulomb_friction_n.z = 8.0;
        plant.static_friction_n.z = 8.0;
        assert!((plant.liftable_payload_kg(slow_lift) - 92.80 / 9.81).abs() < 1e-9);
        // Below the sliding level at speed, the break-away level F_s is what the start needs.
        plant.coulomb_friction_n.z = 2.0;
        assert!((plant.liftable_payload_kg(slow_lift) - 92.95 / 9.81).abs() < 1e-9);
    }
}
