//! The simulated gantry: three belt-driven axes, friction, end stops, a wrist F/T sensor, an
//! encoder, a platform to press on, and the operator's hand coupled to the holder.
//!
//! Each axis is the paper's eq. (1), M q̈ + C q̇ + g(q) = τ + Jᵀ F_ext, at the motor shaft of a
//! gantry (C = 0: the axes are decoupled), plus the friction τ_f the paper leaves to its
//! observer model: M the rotor plus the reflected carriage (and payload) mass, g the weight on
//! the vertical axis, τ_f LuGre's. F_ext = F_h + F_en (eq. 2): the hand on the holder and the
//! platform on the tool (and the end stops). Units are SI; motor quantities are at the shaft
//! (rad, N·m), carriage quantities in m and N.
//! The plant runs `ceil(T / substep)` semi-implicit Euler steps per control sample; friction is
//! LuGre's (`friction.rs`), whose bristle state is advanced exactly over each sub-step. Nothing
//! here allocates after construction, reads a clock or does I/O.

pub mod contact;
pub mod friction;
pub mod params;
mod substeps;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::common::axes::{Axes, VERTICAL_AXIS};
use crate::common::low_pass::SmoothingFactor;
use crate::common::signals::{ActuatorCommand, HandInput, Measurement, PlantTruth};
use friction::LugreStepper;
use params::MAX_ACTUATION_DELAY_SAMPLES;
pub use params::{ForceSensorParams, Integrator, PlantParams, PlatformParams};
use substeps::{MotionState, SampleInputs};

/// A filtered force below this is exactly 0: far under anything the plant resolves (the sensor's
/// noise is 0.05 N) and far above the subnormal range (2.2e-308) that is slow to compute with.
const NEGLIGIBLE_FORCE_N: f64 = 1.0e-200;

/// How many times finer a velocity Verlet sample's sub-steps are when its bristles slip back or
/// its brake engages or lets go.
const SLIP_REFINEMENT: f64 = 8.0;

/// The simulated gantry.
#[derive(Clone, Debug)]
pub struct Plant {
    pub params: PlantParams,
    position_m: Axes,
    velocity_m_per_s: Axes,
    /// LuGre bristle deflection z of each axis.
    bristle_m: Axes,
    /// Its rate ż at the end of the latest sub-step (velocity Verlet only).
    bristle_rate_m_per_s: Axes,
    previous_encoder_rad: Axes,
    sensor_filtered_n: Axes,
    pending_commands: [ActuatorCommand; MAX_ACTUATION_DELAY_SAMPLES as usize + 1],
    truth: PlantTruth,
    rng: ChaCha8Rng,
    /// The sensor filter's factor per sub-step for ((cut-off, sub-step), as `advance` works it out).
    sensor_smoothing: SmoothingFactor,
    /// The brake's holding force in the latest sample (NaN before the first and after the
    /// state was set from outside).
    previous_brake_n: f64,
    /// Whether the tool has been in the platform in any sub-step so far: until then nothing of
    /// the run depended on the platform's contact law (its k, c and μ).
    contact_law_used: bool,
}

impl Plant {
    /// A plant at rest at `position_m`; `seed` makes the sensor noise repeatable.
    pub fn new(params: PlantParams, position_m: Axes, seed: u64) -> Self {
        let mut plant = Self {
            params,
            position_m,
            velocity_m_per_s: Axes::zeros(),
            bristle_m: Axes::zeros(),
            bristle_rate_m_per_s: Axes::zeros(),
            previous_encoder_rad: Axes::zeros(),
            sensor_filtered_n: Axes::zeros(),
            pending_commands: [ActuatorCommand::default(); MAX_ACTUATION_DELAY_SAMPLES as usize + 1],
            truth: PlantTruth::default(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            sensor_smoothing: SmoothingFactor::default(),
            previous_brake_n: f64::NAN,
            contact_law_used: false,
        };
        plant.previous_encoder_rad = plant.encoder_reading();
        plant.truth.position_m = position_m;
        plant
    }

    pub fn truth(&self) -> &PlantTruth {
        &self.truth
    }

    /// Whether the platform's contact law (its stiffness, damping and friction coefficient) has
    /// entered the plant's state yet: false until the first sub-step with the tool in the
    /// platform, so two plants that differ only in that law are the same to the bit until then.
    pub fn contact_law_used(&self) -> bool {
        self.contact_law_used
    }

    /// Puts the carriage at `position_m` moving at `velocity_m_per_s`, the bristles deflected as
    /// in steady sliding at that speed (none at rest), with `recent_commands` (newest first) as
    /// the commands already waiting in the actuation delay line: a log replayed from any of its
    /// samples (see `identify.rs`) starts where the machine was, not at rest.
    pub fn set_motion_state(
        &mut self,
        position_m: &Axes,
        velocity_m_per_s: &Axes,
        recent_commands: &[ActuatorCommand],
    ) {
        self.position_m = *position_m;
        self.velocity_m_per_s = *velocity_m_per_s;
        for axis in 0..3 {
            let friction = self.params.friction(axis);
            let v = velocity_m_per_s[axis];
            self.bristle_m[axis] = if v == 0.0 {
                0.0
            } else {
                v.signum() * friction.sliding_level_n(v, 0.0) / friction.bristle_stiffness_n_per_m
            };
        }
        self.bristle_rate_m_per_s = Axes::zeros();
        // A state set from outside is a jump the bristles settle from: with velocity Verlet the
        // next sample runs finer.
        self.previous_brake_n = f64::NAN;
        let delay = self.params.actuation_delay_samples as usize;
        for (slot, command) in self.pending_commands[..delay].iter_mut().zip(recent_commands) {
            *slot = *command;
        }
        self.previous_encoder_rad = self.encoder_reading();
        self.truth.position_m = *position_m;
        self.truth.velocity_m_per_s = *velocity_m_per_s;
    }

    /// Whether some axis' bristles carry more than its friction level can hold at its speed now
    /// (σ0 |z| > g(v), e.g. just after the brake let go of a loaded axis): the bristles then slip
    /// back within a fraction of a millisecond, a stiff, strongly nonlinear transient.
    fn bristles_beyond_their_hold(&self, brake_n: f64) -> bool {
        let p = &self.params;
        let x = &self.position_m;
        let normal = contact::hunt_crossley_normal_force(&p.platform, x[0], x[1], x[2], self.velocity_m_per_s[2]);
        (0..3).any(|axis| {
            let lateral = if axis != VERTICAL_AXIS {
                p.platform.friction_coefficient * normal
            } else {
                0.0
            };
            let bristle_force = p.bristle_stiffness_n_per_m[axis] * self.bristle_m[axis].abs();
            let coulomb = p.coulomb_friction_n[axis] + brake_n + lateral;
            // g(v) ≥ F_c + extra (F_s ≥ F_c), so bristles within the Coulomb level hold at any
            // speed: the exponential of the Stribeck curve is needed only above it.
            if p.static_friction_n[axis] >= p.coulomb_friction_n[axis] && bristle_force <= coulomb * (1.0 + 1e-9) {
                return false;
            }
            let level = p
                .friction(axis)
                .sliding_level_n(self.velocity_m_per_s[axis], brake_n + lateral);
            bristle_force > level * (1.0 + 1e-9)
        })
    }

    /// Shaft angles as the encoder reports them (quantised).
    fn encoder_reading(&self) -> Axes {
        let count_rad = std::f64::consts::TAU / self.params.encoder_counts_per_rev;
        (self.position_m.component_div(&self.params.pulley_radius_m) / count_rad).map(round_half_away) * count_rad
    }

    /// What the machine measures now. The shaft speed is the encoder difference over the sample.
    pub fn measure(&mut self, sample_time_s: f64) -> Measurement {
        let encoder = self.encoder_reading();
        let velocity = (encoder - self.previous_encoder_rad) / sample_time_s;
        self.previous_encoder_rad = encoder;
        let noise =
            Normal::new(0.0, self.params.sensor.noise_std_n.max(0.0)).expect("a finite, non-negative deviation");
        let mut force = self.sensor_filtered_n + self.params.sensor.bias_n;
        for axis in 0..3 {
            force[axis] += noise.sample(&mut self.rng);
        }
        Measurement {
            joint_position_rad: encoder,
            joint_velocity_rad_per_s: velocity,
            joint_torque_nm: self.truth.applied_torque_nm,
            human_force_n: force,
            switch_pressed: false,
            tare_pressed: false,
        }
    }

    /// Takes the command of this sample and advances the plant over one sample of length
    /// `sample_time_s`; the motors apply the command issued `actuation_delay_samples` earlier.
    pub fn advance(&mut self, command: &ActuatorCommand, hand: &HandInput, sample_time_s: f64) {
        advance_plant(self, command, hand, sample_time_s);
    }

    /// [`Plant::advance`]'s body, compiled once for the baseline CPU and once for AVX2 (see
    /// [`advance_plant`]).
    #[inline(always)]
    fn advance_body(&mut self, command: &ActuatorCommand, hand: &HandInput, sample_time_s: f64) {
        let delay = self.params.actuation_delay_samples as usize;
        self.pending_commands.copy_within(0..delay, 1);
        self.pending_commands[0] = *command;
        let applied = self.pending_commands[delay];
        let p = &self.params;
        let torque = if applied.enable {
            applied
                .joint_torque_nm
                .zip_map(&p.torque_limit_nm, |t, limit| t.clamp(-limit, limit))
        } else {
            Axes::zeros()
        };
        let motor_force = torque.component_div(&p.pulley_radius_m);
        let brake = if applied.enable { 0.0 } else { p.brake_force_n };
        let refine = p.integrator == Integrator::VelocityVerlet
            && (brake != self.previous_brake_n || self.bristles_beyond_their_hold(brake));
        self.previous_brake_n = brake;
        let steps = (sample_time_s / p.substep_s).ceil().max(1.0) * if refine { SLIP_REFINEMENT } else { 1.0 };
        let h = sample_time_s / steps;
        // The F/T filter's 1 − e^(−2π f_c h), worked out again only when f_c or h change.
        let sensor_smoothing = self
            .sensor_smoothing
            .of(std::f64::consts::TAU * p.sensor.filter_cutoff_hz * h);
        // Everything that is constant over the sample, worked out once rather than per sub-step.
        let weight = (p.moving_mass_kg[VERTICAL_AXIS] + p.payload_kg) * p.gravity_m_per_s2;
        let friction: [LugreStepper; 3] = std::array::from_fn(|axis| LugreStepper::new(&p.friction(axis), h));
        let mut constant_force = motor_force;
        constant_force[VERTICAL_AXIS] -= weight;
        // Off the platform (and always on Z) a flat Stribeck curve makes g(v) the same at every
        // sub-step: g and 1/g once per sample instead of a division per sub-step.
        let fixed_level: [Option<(f64, f64)>; 3] = std::array::from_fn(|axis| {
            let stepper = &friction[axis];
            stepper.is_flat().then(|| {
                let level = stepper.sliding_level_n(0.0, brake);
                (level, 1.0 / level)
            })
        });
        let inputs = SampleInputs {
            params: p,
            friction: &friction,
            fixed_level: &fixed_level,
            constant_force_n: constant_force,
            brake_n: brake,
            hand,
            step_s: h,
            sensor_smoothing,
        };
        let start = MotionState {
            position_m: self.position_m,
            velocity_m_per_s: self.velocity_m_per_s,
            bristle_m: self.bristle_m,
            bristle_rate_m_per_s: self.bristle_rate_m_per_s,
            sensor_filtered_n: self.sensor_filtered_n,
        };
        let end = match p.integrator {
            Integrator::SemiImplicitEuler => inputs.semi_implicit_euler(start, steps as usize),
            Integrator::VelocityVerlet => inputs.velocity_verlet(start, steps as usize),
        };
        let (hand_force, contact_force, in_contact, end_stop_hit) =
            (end.hand_force_n, end.contact_force_n, end.in_contact, end.end_stop_hit);
        let state = end.state;
        (self.position_m, self.velocity_m_per_s, self.bristle_m) =
            (state.position_m, state.velocity_m_per_s, state.bristle_m);
        self.bristle_rate_m_per_s = state.bristle_rate_m_per_s;
        let sensor = state.sensor_filtered_n;
        self.sensor_filtered_n = sensor;
        self.truth.end_stop_hit |= end_stop_hit;
        self.truth.position_m = self.position_m;
        self.truth.velocity_m_per_s = self.velocity_m_per_s;
        self.truth.human_force_n = hand_force;
        self.truth.contact_force_n = contact_force;
        self.truth.applied_torque_nm = torque;
        self.truth.in_contact = in_contact;
        self.contact_law_used |= end.penetrated_platform;
    }
}

crate::common::per_cpu::built_per_cpu! {
    /// One sample of the plant, in the build for the CPU it runs on ([`crate::common::per_cpu`]).
    fn advance_plant(plant: &mut Plant, command: &ActuatorCommand, hand: &HandInput, sample_time_s: f64) {
        plant.advance_body(command, hand, sample_time_s);
    }
}

/// `f64::round` (half away from zero) without its libm call (x86-64's baseline has no rounding
/// instruction): the same value for every input. Below 2⁵² in magnitude the truncation and the
/// remainder are exact; beyond it every f64 is an integer already, and NaN goes to `round`.
#[inline]
fn round_half_away(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        let whole = x as i64 as f64;
        let rest = x - whole;
        if rest >= 0.5 {
            whole + 1.0
        } else if rest <= -0.5 {
            whole - 1.0
        } else if whole == 0.0 {
            // −0.4 rounds to −0, as `round` gives it.
            0.0_f64.copysign(x)
        } else {
            whole
        }
    } else {
        x.round()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE_S: f64 = 0.002;

    fn run(plant: &mut Plant, command: &ActuatorCommand, hand: &HandInput, duration_s: f64) {
        for _ in 0..(duration_s / SAMPLE_S).round() as usize {
            plant.advance(command, hand, SAMPLE_S);
        }
    }

    const DISABLED: ActuatorCommand = ActuatorCommand {
        joint_torque_nm: Axes::new(0.0, 0.0, 0.0),
        enable: false,
    };

    #[test]
    fn the_brake_holds_a_disabled_axis_against_a_300_n_class_push_and_against_gravity() {
        let params = PlantParams {
            platform: PlatformParams {
                present: false,
                ..PlantParams::default().platform
            },
            ..PlantParams::default()
        };
        let start = Axes::new(0.4, 0.3, 0.2);
        let mut plant = Plant::new(params, start, 1);
        // A hand on a 250 N/m spring whose reference moves 1 m ahead within 0.5 s pushes X up
        // to about 250 N, then all but constantly.
        let push = |ahead_m: f64| HandInput {
            reference_position_m: start + Axes::new(ahead_m, 0.0, 0.0),
            engagement: 1.0,
            stiffness_n_per_m: 250.0,
            max_force_n: 1000.0,
            ..HandInput::RELEASED
        };
        let ramp_samples = (0.5 / SAMPLE_S) as usize;
        for i in 1..=ramp_samples {
            plant.advance(&DISABLED, &push(i as f64 / ramp_samples as f64), SAMPLE_S);
        }
        let push = push(1.0);
        run(&mut plant, &DISABLED, &push, 1.5);
        let t = *plant.truth();
        assert!(t.human_force_n.x > 245.0, "{} N", t.human_force_n.x);
        let moved = t.position_m - start;
        // Only the pre-sliding deflection, quasi-statically −(g/σ0) ln(1 − F/g) (≈ 0.5 mm for
        // F = 250 N on g = F_s + brake); a slip would go on for metres.
        let g = params.static_friction_n.x + params.brake_force_n;
        let elastic = -(g / params.bristle_stiffness_n_per_m.x) * (1.0 - 250.0 / g).ln();
        assert!(
            moved.x > 0.0 && moved.x < 1.2 * elastic,
            "X moved {} m vs {elastic} m",
            moved.x
        );
        assert!(moved.z.abs() < 1e-4, "Z sank {} m", moved.z);
        run(&mut plant, &DISABLED, &push, 2.0);
        assert!(
            (plant.truth().position_m - t.position_m).norm() < 1e-6,
            "creeps under the brake"
        );
        assert!(plant.truth().velocity_m_per_s.norm() < 1e-5);
    }

    #[test]
    fn a_tool_sliding_on_the_platform_records_its_lateral_friction_in_the_contact_force() {
        let params = PlantParams::default();
        let start = Axes::new(0.4, 0.3, params.platform.height_m + 0.005);
        let mut plant = Plant::new(params, start, 1);
        let free = ActuatorCommand {
            joint_torque_nm: Axes::zeros(),
            enable: true,
        };
        run(&mut plant, &free, &HandInput::RELEASED, 2.0);
        let resting = plant.truth().contact_force_n.z;
        assert!(resting > 10.0, "{resting} N");
        // Drive X hard enough to slide through the platform's and its own friction.
        let slide = ActuatorCommand {
            joint_torque_nm: Axes::new(2.0, 0.0, 0.0),
            enable: true,
        };
        run(&mut plant, &slide, &HandInput::RELEASED, 0.2);
        let t = plant.truth();
        assert!(t.in_contact && t.velocity_m_per_s.x > 0.01, "{:?}", t.velocity_m_per_s);
        let expected = -params.platform.friction_coefficient * t.contact_force_n.z;
        assert!(
            (t.contact_force_n.x - expected).abs() < 0.02 * expected.abs(),
            "{} N vs {} N",
            t.contact_force_n.x,
            expected
        );
        assert_eq!(t.contact_force_n.y, 0.0);
    }

    #[test]
    fn after_the_hand_lets_go_the_filtered_force_decays_to_exactly_zero_not_to_a_subnormal() {
        let params = PlantParams::default();
        let start = Axes::new(0.4, 0.3, 0.2);
        let mut plant = Plant::new(params, start, 1);
        let hold = ActuatorCommand {
            joint_torque_nm: Axes::zeros(),
            enable: false,
        };
        let hand = HandInput {
            reference_position_m: start + Axes::new(0.01, -0.01, 0.01),
            engagement: 1.0,
            stiffness_n_per_m: 1000.0,
            max_force_n: 100.0,
            ..HandInput::RELEASED
        };
        run(&mut plant, &hold, &hand, 0.1);
        assert!(plant.sensor_filtered_n.norm() > 1.0);
        run(&mut plant, &hold, &HandInput::RELEASED, 1.0);
        // A subnormal state would make every later sub-step take the CPU's slow path.
        assert_eq!(plant.sensor_filtered_n, Axes::zeros());
    }

    #[test]
    fn the_encoder_rounding_is_f64_round_bit_for_bit() {
        let mut values = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            9.1e18,
            -9.3e18,
            1e300,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let mut x = 0.123_456_789_f64;
        for _ in 0..100_000 {
            x = (x * 3.987_654_321).fract();
            values.push((x - 0.5) * 1.0e6);
            values.push((x - 0.5) * 7.0);
        }
        for v in values {
            assert_eq!(round_half_away(v).to_bits(), v.round().to_bits(), "{v}");
        }
        assert!(round_half_away(f64::NAN).is_nan());
    }

    #[test]
    fn the_hand_force_is_capped_in_magnitude() {
        let hand = HandInput {
            reference_position_m: Axes::new(1.0, 0.0, 0.0),
            engagement: 1.0,
            stiffness_n_per_m: 1000.0,
            max_force_n: 50.0,
            ..HandInput::RELEASED
        };
        let f = hand.force_on_holder(&Axes::zeros(), &Axes::zeros());
        assert!((f.norm() - 50.0).abs() < 1e-9 && f.x > 0.0);
    }

    #[test]
    fn the_z_axis_falls_without_torque_and_rests_on_the_platform() {
        let params = PlantParams::default();
        let start = Axes::new(0.4, 0.3, params.platform.height_m + 0.01);
        let mut plant = Plant::new(params, start, 1);
        for _ in 0..2000 {
            plant.advance(
                &ActuatorCommand {
                    joint_torque_nm: Axes::zeros(),
                    enable: true,
                },
                &HandInput::RELEASED,
                0.002,
            );
        }
        let t = plant.truth();
        let weight = params.moving_mass_kg.z * params.gravity_m_per_s2;
        assert!(t.in_contact);
        // At rest the friction can hold anything up to the break-away level.
        assert!(
            (t.contact_force_n.z - weight).abs() < params.static_friction_n.z + 0.5,
            "{}",
            t.contact_force_n.z
        );
    }

    #[test]
    fn the_contact_law_is_unused_until_the_tool_first_enters_the_platform() {
        let params = PlantParams::default();
        let start = Axes::new(0.4, 0.3, params.platform.height_m + 0.01);
        let mut plant = Plant::new(params, start, 1);
        let released = ActuatorCommand {
            joint_torque_nm: Axes::zeros(),
            enable: true,
        };
        let mut samples = 0;
        while plant.truth().position_m.z > params.platform.height_m {
            assert!(
                !plant.contact_law_used(),
                "above the part, at {} m",
                plant.truth().position_m.z
            );
            plant.advance(&released, &HandInput::RELEASED, SAMPLE_S);
            samples += 1;
            assert!(samples < 1000, "the tool never fell onto the part");
        }
        assert!(plant.contact_law_used());
    }
}
