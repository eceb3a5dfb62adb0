//! The plant's sub-steps over one control sample, by either integrator (`Integrator`): the state
//! they integrate, the inputs a sample holds constant, and the forces at a state.

use super::NEGLIGIBLE_FORCE_N;
use super::contact;
use super::friction::LugreStepper;
use super::params::PlantParams;
use crate::common::axes::{Axes, VERTICAL_AXIS};
use crate::common::signals::HandInput;

/// What one control sample holds constant, to evaluate the forces at any state within it.
pub(super) struct SampleInputs<'a> {
    pub(super) params: &'a PlantParams,
    pub(super) friction: &'a [LugreStepper; 3],
    /// g and 1/g of each axis whose Stribeck curve is flat and that no platform friction loads.
    pub(super) fixed_level: &'a [Option<(f64, f64)>; 3],
    /// Motor force and weight.
    pub(super) constant_force_n: Axes,
    pub(super) brake_n: f64,
    pub(super) hand: &'a HandInput,
    pub(super) step_s: f64,
    /// The sensor filter's factor per sub-step, 1 − e^(−2π f_c h).
    pub(super) sensor_smoothing: f64,
}

/// The integrated state at a sample's start or end.
#[derive(Clone, Copy)]
pub(super) struct MotionState {
    pub(super) position_m: Axes,
    pub(super) velocity_m_per_s: Axes,
    pub(super) bristle_m: Axes,
    pub(super) bristle_rate_m_per_s: Axes,
    pub(super) sensor_filtered_n: Axes,
}

/// A sample's sub-steps: the state at their end and what the truth reports of them.
pub(super) struct SubSteps {
    pub(super) state: MotionState,
    /// The hand's force on the holder at the latest evaluation.
    pub(super) hand_force_n: Axes,
    /// The platform's force on the tool: normal along Z, its friction's share on X and Y.
    pub(super) contact_force_n: Axes,
    pub(super) in_contact: bool,
    /// Some sub-step's state had the tool in the platform ([`contact::PlatformContact::penetrating`]).
    pub(super) penetrated_platform: bool,
    pub(super) end_stop_hit: bool,
}

/// The forces at one state, and what a velocity Verlet sub-step needs of them.
#[derive(Clone, Copy)]
struct Forces {
    acceleration_m_per_s2: Axes,
    hand_n: Axes,
    normal_n: f64,
    penetrating: bool,
    /// μ F_n: the tool's friction on the part, loading the X and Y carriages.
    platform_friction_n: f64,
    /// On each carriage the platform's friction loads: its dry friction σ0 z + σ1 ż and level g.
    lateral_share: [Option<(f64, f64)>; 3],
}

impl SampleInputs<'_> {
    /// Semi-implicit Euler: per sub-step the friction at the sub-step's start speed (the bristles
    /// exactly over the sub-step at that speed), the new speed from the forces, then the
    /// position with the new speed.
    ///
    /// Longer than 80 lines on purpose: the sub-step loop is the plant's hot path, and its
    /// state is kept in locals of one body so that it stays in registers (docs/performance.md
    /// measures it); the per-axis arithmetic is already in `sub_step_axis`.
    #[inline(always)]
    pub(super) fn semi_implicit_euler(&self, start: MotionState, steps: usize) -> SubSteps {
        let p = self.params;
        let h = self.step_s;
        let step_over_mass: [f64; 3] = std::array::from_fn(|axis| h / p.effective_mass_kg(axis));
        // Locals, not fields behind `self`, so the loop keeps them in registers.
        let (friction, fixed_level, constant_force, brake, hand) = (
            *self.friction,
            *self.fixed_level,
            self.constant_force_n,
            self.brake_n,
            self.hand,
        );
        let mut in_contact = false;
        let mut penetrated_platform = false;
        let mut end_stop_hit = false;
        let mut hand_force = Axes::zeros();
        let mut contact_force = Axes::zeros();
        // The platform's friction and, on each carriage it loads, (σ0 z + σ1 ż, g) of the latest
        // sub-step: its share of the bristle force is only reported, so it is worked out once
        // after the sub-steps (the X and Y carriages' driving force never includes it).
        let mut platform_friction = 0.0;
        let mut lateral_share: [Option<(f64, f64)>; 3] = [None; 3];
        // The state in locals over the sub-steps, so it stays in registers.
        let (mut x, mut v, mut bristle) = (start.position_m, start.velocity_m_per_s, start.bristle_m);
        let mut sensor = start.sensor_filtered_n;
        for _ in 0..steps {
            hand_force = hand.force_on_holder(&x, &v);
            let contact = contact::hunt_crossley_contact(&p.platform, x[0], x[1], x[2], v[2]);
            let normal = contact.normal_n;
            in_contact |= normal > 0.0;
            penetrated_platform |= contact.penetrating;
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
                        [constant_force[$axis], hand_force[$axis], contact_force[$axis]],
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
            sensor = self.filtered(sensor, &hand_force);
            end_stop_hit |= beyond_travel(p, &x);
        }
        for (axis, share) in lateral_share.iter().enumerate() {
            if let Some((dry, level)) = *share {
                // The bristle force is shared in proportion to the dry levels.
                contact_force[axis] = -dry * (platform_friction / level);
            }
        }
        SubSteps {
            state: MotionState {
                position_m: x,
                velocity_m_per_s: v,
                bristle_m: bristle,
                bristle_rate_m_per_s: start.bristle_rate_m_per_s,
                sensor_filtered_n: sensor,
            },
            hand_force_n: hand_force,
            contact_force_n: contact_force,
            in_contact,
            penetrated_platform,
            end_stop_hit,
        }
    }

    /// Velocity Verlet (kick–drift–kick): a half kick, the drift, the forces at the new state,
    /// the other half kick. The forces are evaluated once a sub-step, at its end, and reused at
    /// the next one's start (and once more at the sample's start, where the command and the hand
    /// change). Those that depend on speed (friction, contact and end-stop damping, the hand's
    /// damper) are taken at the Heun predictor v + a h, which keeps the step second-order; the
    /// bristles move exactly for the half-step speed.
    #[inline(always)]
    pub(super) fn velocity_verlet(&self, start: MotionState, steps: usize) -> SubSteps {
        let p = self.params;
        let h = self.step_s;
        let inverse_mass = Axes::from_fn(|axis, _| 1.0 / p.effective_mass_kg(axis));
        let (mut x, mut v, mut bristle) = (start.position_m, start.velocity_m_per_s, start.bristle_m);
        let mut bristle_rate = start.bristle_rate_m_per_s;
        let mut sensor = start.sensor_filtered_n;
        let mut forces = self.forces_at(&x, &v, &bristle, &bristle_rate, &inverse_mass);
        let mut in_contact = forces.normal_n > 0.0;
        let mut penetrated_platform = forces.penetrating;
        let mut end_stop_hit = false;
        for _ in 0..steps {
            let half_step_velocity = v + forces.acceleration_m_per_s2 * (0.5 * h);
            for axis in 0..3 {
                let (level, inverse) = self.sliding_level(axis, half_step_velocity[axis], forces.platform_friction_n);
                (bristle[axis], bristle_rate[axis]) =
                    self.friction[axis].bristle_after_step(bristle[axis], half_step_velocity[axis], level, inverse);
            }
            x += half_step_velocity * h;
            let predicted_velocity = v + forces.acceleration_m_per_s2 * h;
            let next = self.forces_at(&x, &predicted_velocity, &bristle, &bristle_rate, &inverse_mass);
            v += (forces.acceleration_m_per_s2 + next.acceleration_m_per_s2) * (0.5 * h);
            forces = next;
            in_contact |= forces.normal_n > 0.0;
            penetrated_platform |= forces.penetrating;
            sensor = self.filtered(sensor, &forces.hand_n);
            end_stop_hit |= beyond_travel(p, &x);
        }
        let mut contact_force = Axes::new(0.0, 0.0, forces.normal_n);
        for (axis, share) in forces.lateral_share.iter().enumerate() {
            if let Some((dry, level)) = *share {
                // The bristle force is shared in proportion to the dry levels.
                contact_force[axis] = -dry * (forces.platform_friction_n / level);
            }
        }
        SubSteps {
            state: MotionState {
                position_m: x,
                velocity_m_per_s: v,
                bristle_m: bristle,
                bristle_rate_m_per_s: bristle_rate,
                sensor_filtered_n: sensor,
            },
            hand_force_n: forces.hand_n,
            contact_force_n: contact_force,
            in_contact,
            penetrated_platform,
            end_stop_hit,
        }
    }

    /// The sensor's first-order filter over one sub-step toward `hand_n`.
    #[inline(always)]
    fn filtered(&self, mut sensor_n: Axes, hand_n: &Axes) -> Axes {
        sensor_n += (hand_n - sensor_n) * self.sensor_smoothing;
        // A released hand leaves the filter decaying toward 0, and a geometric decay ends
        // stuck on a subnormal (the smallest one times the smoothing rounds to nothing):
        // every later sub-step then pays the CPU's slow path for subnormals (it was half
        // the plant's time in Exp3). Below 1e-200 N the reading is 0.
        sensor_n.apply(|f| {
            if f.abs() < NEGLIGIBLE_FORCE_N {
                *f = 0.0;
            }
        });
        sensor_n
    }

    /// g(v) and 1/g of `axis` at `velocity_m_per_s`, with the brake's and, on X and Y, the
    /// platform's friction added to its Coulomb level (see friction.rs).
    #[inline(always)]
    fn sliding_level(&self, axis: usize, velocity_m_per_s: f64, platform_friction_n: f64) -> (f64, f64) {
        let lateral = axis != VERTICAL_AXIS && platform_friction_n > 0.0;
        match self.fixed_level[axis] {
            Some(fixed) if !lateral => fixed,
            _ => {
                let extra = if lateral {
                    platform_friction_n + self.brake_n
                } else {
                    self.brake_n
                };
                let level = self.friction[axis].sliding_level_n(velocity_m_per_s, extra);
                (level, 1.0 / level)
            }
        }
    }

    /// Eq. (1) solved for the acceleration at one state ([`net_force_n`] / m), with what a
    /// Verlet sub-step needs besides.
    #[inline(always)]
    fn forces_at(
        &self,
        x: &Axes,
        v: &Axes,
        bristle_m: &Axes,
        bristle_rate_m_per_s: &Axes,
        inverse_mass: &Axes,
    ) -> Forces {
        let p = self.params;
        let hand_n = self.hand.force_on_holder(x, v);
        let contact = contact::hunt_crossley_contact(&p.platform, x[0], x[1], x[2], v[2]);
        let normal_n = contact.normal_n;
        let platform_friction_n = p.platform.friction_coefficient * normal_n;
        let mut acceleration = Axes::zeros();
        let mut lateral_share = [None; 3];
        for axis in 0..3 {
            let (level, inverse) = self.sliding_level(axis, v[axis], platform_friction_n);
            let rate = self.friction[axis].bristle_rate_at(
                bristle_m[axis],
                v[axis],
                level,
                inverse,
                bristle_rate_m_per_s[axis],
            );
            let friction = self.friction[axis].force_at(bristle_m[axis], rate, v[axis]);
            let contact_n = if axis == VERTICAL_AXIS { normal_n } else { 0.0 };
            let applied_n = [self.constant_force_n[axis], hand_n[axis], contact_n];
            let end_stop_n = end_stop_force(p, axis, x[axis], v[axis]);
            acceleration[axis] = net_force_n(applied_n, end_stop_n, friction.total_n) * inverse_mass[axis];
            if axis != VERTICAL_AXIS && platform_friction_n > 0.0 {
                lateral_share[axis] = Some((friction.dry_n, level));
            }
        }
        Forces {
            acceleration_m_per_s2: acceleration,
            hand_n,
            normal_n,
            penetrating: contact.penetrating,
            platform_friction_n,
            lateral_share,
        }
    }
}

/// Whether some carriage is beyond its travel (on an end stop).
#[inline(always)]
fn beyond_travel(p: &PlantParams, x: &Axes) -> bool {
    (0..3).any(|a| x[a] < p.travel_min_m[a] || x[a] > p.travel_max_m[a])
}

/// Eq. (1) at one carriage, the force balance both integrators step (C = 0: the axes are
/// decoupled; J and the motor inertia are folded into the effective mass): the net force
/// motor + weight + hand + contact + end stop − friction. `applied_n` is
/// [motor and weight, hand, contact]. Summed in this order, the same in either integrator.
#[inline(always)]
fn net_force_n(applied_n: [f64; 3], end_stop_n: f64, friction_n: f64) -> f64 {
    let [motor_and_weight_n, hand_n, contact_n] = applied_n;
    motor_and_weight_n + hand_n + contact_n + end_stop_n - friction_n
}

/// One sub-step of one axis: the new speed and bristle deflection, and, when the tool's friction
/// on the part loads this carriage, its dry friction σ0 z + σ1 ż and level g. `applied_n` is the
/// motor and weight, hand and contact force on the carriage (see [`net_force_n`]).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sub_step_axis(
    p: &PlantParams,
    axis: usize,
    friction: &LugreStepper,
    fixed_level: Option<(f64, f64)>,
    applied_n: [f64; 3],
    platform_friction_n: f64,
    brake_n: f64,
    x: f64,
    v: f64,
    bristle_m: f64,
    step_over_mass: f64,
) -> (f64, f64, Option<(f64, f64)>) {
    let end_stop_n = end_stop_force(p, axis, x, v);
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
        v + net_force_n(applied_n, end_stop_n, step.total_n) * step_over_mass,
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
