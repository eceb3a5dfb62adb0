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

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::axes::{Axes, VERTICAL_AXIS};
use crate::signals::{ActuatorCommand, HandInput, Measurement, PlantTruth};
use friction::LugreStepper;
use params::MAX_ACTUATION_DELAY_SAMPLES;
pub use params::{ForceSensorParams, PlantParams, PlatformParams};

/// A filtered force below this is exactly 0: far under anything the plant resolves (the sensor's
/// noise is 0.05 N) and far above the subnormal range (2.2e-308) that is slow to compute with.
const NEGLIGIBLE_FORCE_N: f64 = 1.0e-200;

/// The simulated gantry.
#[derive(Clone, Debug)]
pub struct Plant {
    pub params: PlantParams,
    position_m: Axes,
    velocity_m_per_s: Axes,
    /// LuGre bristle deflection z of each axis.
    bristle_m: Axes,
    previous_encoder_rad: Axes,
    sensor_filtered_n: Axes,
    pending_commands: [ActuatorCommand; MAX_ACTUATION_DELAY_SAMPLES as usize + 1],
    truth: PlantTruth,
    rng: ChaCha8Rng,
    /// The sensor filter's factor per sub-step for ((cut-off, sub-step), as `advance` works it out).
    sensor_smoothing: ((f64, f64), f64),
}

impl Plant {
    /// A plant at rest at `position_m`; `seed` makes the sensor noise repeatable.
    pub fn new(params: PlantParams, position_m: Axes, seed: u64) -> Self {
        let mut plant = Self {
            params,
            position_m,
            velocity_m_per_s: Axes::zeros(),
            bristle_m: Axes::zeros(),
            previous_encoder_rad: Axes::zeros(),
            sensor_filtered_n: Axes::zeros(),
            pending_commands: [ActuatorCommand::default(); MAX_ACTUATION_DELAY_SAMPLES as usize + 1],
            truth: PlantTruth::default(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            sensor_smoothing: ((f64::NAN, f64::NAN), 0.0),
        };
        plant.previous_encoder_rad = plant.encoder_reading();
        plant.truth.position_m = position_m;
        plant
    }

    pub fn truth(&self) -> &PlantTruth {
        &self.truth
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
        let delay = self.params.actuation_delay_samples as usize;
        for (slot, command) in self.pending_commands[..delay].iter_mut().zip(recent_commands) {
            *slot = *command;
        }
        self.previous_encoder_rad = self.encoder_reading();
        self.truth.position_m = *position_m;
        self.truth.velocity_m_per_s = *velocity_m_per_s;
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
        let steps = (sample_time_s / p.substep_s).ceil().max(1.0);
        let h = sample_time_s / steps;
        // 1 − e^(−2π f_c h), worked out again only when f_c or h changed (an exp per sample).
        let smoothing_key = (p.sensor.filter_cutoff_hz, h);
        if self.sensor_smoothing.0 != smoothing_key {
            self.sensor_smoothing = (
                smoothing_key,
                1.0 - (-std::f64::consts::TAU * p.sensor.filter_cutoff_hz * h).exp(),
            );
        }
        let sensor_smoothing = self.sensor_smoothing.1;
        // Everything that is constant over the sample, worked out once rather than per sub-step.
        let weight = (p.moving_mass_kg[VERTICAL_AXIS] + p.payload_kg) * p.gravity_m_per_s2;
        let step_over_mass: [f64; 3] = std::array::from_fn(|axis| h / p.effective_mass_kg(axis));
        let friction: [LugreStepper; 3] = std::array::from_fn(|axis| LugreStepper::new(&p.friction(axis), h));
        let mut constant_force = motor_force;
        constant_force[VERTICAL_AXIS] -= weight;
        let brake = if applied.enable { 0.0 } else { p.brake_force_n };
        // Off the platform (and always on Z) a flat Stribeck curve makes g(v) the same at every
        // sub-step: g and 1/g once per sample instead of a division per sub-step.
        let fixed_level: [Option<(f64, f64)>; 3] = std::array::from_fn(|axis| {
            let stepper = &friction[axis];
            stepper.is_flat().then(|| {
                let level = stepper.sliding_level_n(0.0, brake);
                (level, 1.0 / level)
            })
        });
        let mut in_contact = false;
        let mut end_stop_hit = false;
        let mut hand_force = Axes::zeros();
        let mut contact_force = Axes::zeros();
        // The platform's friction and, on each carriage it loads, (σ0 z + σ1 ż, g) of the latest
        // sub-step: its share of the bristle force is only reported, so it is worked out once
        // after the sub-steps (the X and Y carriages' driving force never includes it).
        let mut platform_friction = 0.0;
        let mut lateral_share: [Option<(f64, f64)>; 3] = [None; 3];
        // The state in locals over the sub-steps, so it stays in registers.
        let (mut x, mut v, mut bristle) = (self.position_m, self.velocity_m_per_s, self.bristle_m);
        let mut sensor = self.sensor_filtered_n;
        for _ in 0..steps as usize {
            hand_force = hand.force_on_holder(&x, &v);
            let normal = contact::hunt_crossley_normal_force(&p.platform, x[0], x[1], x[2], v[2]);
            in_contact |= normal > 0.0;
            contact_force = Axes::new(0.0, 0.0, normal);
            // The tool's friction on the part loads the X and Y carriages.
            platform_friction = p.platform.friction_coefficient * normal;
            // The three axes written out with constant indices rather than looped over: the
            // state then stays in registers instead of going through stack arrays (the same
            // arithmetic in the same order).
            macro_rules! axis_sub_step {
                ($axis:literal) => {{
                    let (velocity, bristle_m, lateral) = sub_step_axis(
                        p,
                        $axis,
                        &friction[$axis],
                        fixed_level[$axis],
                        constant_force[$axis] + hand_force[$axis] + contact_force[$axis],
                        platform_friction,
                        brake,
                        x[$axis],
                        v[$axis],
                        bristle[$axis],
                        step_over_mass[$axis],
                    );
                    v[$axis] = velocity;
                    bristle[$axis] = bristle_m;
                    lateral_share[$axis] = lateral;
                }};
            }
            axis_sub_step!(0);
            axis_sub_step!(1);
            axis_sub_step!(2);
            x += v * h;
            sensor += (hand_force - sensor) * sensor_smoothing;
            // A released hand leaves the filter decaying toward 0, and a geometric decay ends
            // stuck on a subnormal (the smallest one times the smoothing rounds to nothing):
            // every later sub-step then pays the CPU's slow path for subnormals (it was half
            // the plant's time in Exp3). Below 1e-200 N the reading is 0.
            sensor.apply(|f| {
                if f.abs() < NEGLIGIBLE_FORCE_N {
                    *f = 0.0;
                }
            });
            end_stop_hit |= (0..3).any(|a| x[a] < p.travel_min_m[a] || x[a] > p.travel_max_m[a]);
        }
        for (axis, share) in lateral_share.iter().enumerate() {
            if let Some((dry, level)) = *share {
                // The bristle force is shared in proportion to the dry levels.
                contact_force[axis] = -dry * (platform_friction / level);
            }
        }
        (self.position_m, self.velocity_m_per_s, self.bristle_m) = (x, v, bristle);
        self.sensor_filtered_n = sensor;
        self.truth.end_stop_hit |= end_stop_hit;
        self.truth.position_m = self.position_m;
        self.truth.velocity_m_per_s = self.velocity_m_per_s;
        self.truth.human_force_n = hand_force;
        self.truth.contact_force_n = contact_force;
        self.truth.applied_torque_nm = torque;
        self.truth.in_contact = in_contact;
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

/// One sub-step of one axis: the new speed and bristle deflection, and, when the tool's friction
/// on the part loads this carriage, its dry friction σ0 z + σ1 ż and level g. `applied_n` is the
/// motor, weight, hand and contact force on the carriage (the end stop's is added here).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sub_step_axis(
    p: &PlantParams,
    axis: usize,
    friction: &LugreStepper,
    fixed_level: Option<(f64, f64)>,
    applied_n: f64,
    platform_friction_n: f64,
    brake_n: f64,
    x: f64,
    v: f64,
    bristle_m: f64,
    step_over_mass: f64,
) -> (f64, f64, Option<(f64, f64)>) {
    let driving = applied_n + end_stop_force(p, axis, x, v);
    // The tool's friction on the part and the brake load the same carriage: they add to its
    // Coulomb and static levels (see friction.rs).
    let lateral = axis != VERTICAL_AXIS && platform_friction_n > 0.0;
    let extra = if lateral {
        platform_friction_n + brake_n
    } else {
        brake_n
    };
    let (step, level) = match fixed_level {
        Some((level, inverse)) if !lateral => (friction.step_at_level(bristle_m, v, level, inverse), level),
        _ => friction.step(bristle_m, v, extra),
    };
    let lateral_share = lateral.then_some((step.dry_n, level));
    (
        v + (driving - step.total_n) * step_over_mass,
        step.bristle_m,
        lateral_share,
    )
}

/// Spring-damper of the rubber end stops beyond the travel limits.
fn end_stop_force(p: &PlantParams, axis: usize, x: f64, v: f64) -> f64 {
    let below = p.travel_min_m[axis] - x;
    let above = x - p.travel_max_m[axis];
    if below > 0.0 {
        (p.end_stop_stiffness_n_per_m * below - p.end_stop_damping_ns_per_m * v).max(0.0)
    } else if above > 0.0 {
        (-p.end_stop_stiffness_n_per_m * above - p.end_stop_damping_ns_per_m * v).min(0.0)
    } else {
        0.0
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
}
