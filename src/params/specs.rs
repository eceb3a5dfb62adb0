//! The controller's spec table: every numeric field of [`ControllerParams`] with its symbol,
//! unit, equation, domain and meaning (see [`crate::spec`]). `handoff params` prints it.

use super::{ControllerParams, MAX_ACTUATION_DELAY_SAMPLES};
use crate::spec::{ParamSpec, param_spec};

const LOOP: &str = "Control loop";
const OUTER: &str = "Outer loop";
const TRANSITION: &str = "Transition";
const INNER: &str = "Inner loop";
const OBSERVER: &str = "Observer";
const HUMAN: &str = "Human force input";
const MODEL: &str = "Nominal model";
const BASELINE: &str = "Force-position baseline";

/// Domains of every numeric controller parameter, grouped as the paper groups them.
pub const CONTROLLER_SPECS: &[ParamSpec<ControllerParams>] = &[
    param_spec!(ControllerParams, scalar sample_time_s {
        group: LOOP, symbol: "T", unit: "s", equation: "§IV-A", min: 1e-4, max: 0.05,
        help: "Control sample time.",
    }),
    param_spec!(ControllerParams, per_axis outer.inertia_kg {
        group: OUTER, symbol: "M_d", unit: "kg", equation: "eq. 7", min: 0.1, max: 1000.0,
        help: "Desired inertia of the admittance/impedance: larger feels heavier and reacts slower.",
    }),
    param_spec!(ControllerParams, per_axis outer.damping_base_ns_per_m {
        group: OUTER, symbol: "B_0", unit: "N·s/m", equation: "eq. 10", min: 1.0, max: 20000.0,
        help: "Damping before the force-dependent update: the speed per newton of push is about 1/B_0.",
    }),
    param_spec!(ControllerParams, per_axis outer.damping_min_ns_per_m {
        group: OUTER, symbol: "B_min", unit: "N·s/m", equation: "eq. 10", min: 1.0, max: 20000.0,
        help: "Floor of the variable damping, keeps B̂_d positive so the admittance stays passive (eq. 18).",
    }),
    param_spec!(ControllerParams, per_axis outer.stiffness_n_per_m {
        group: OUTER, symbol: "K_d", unit: "N/m", equation: "eq. 7", min: 0.0, max: 100000.0,
        help: "Stiffness toward the latched position x_d, active as Φ rises; holds position in AutM.",
    }),
    param_spec!(ControllerParams, per_axis outer.alpha_human_per_n {
        group: OUTER, symbol: "α_h", unit: "1/N", equation: "eq. 10", min: 0.0, max: 0.2,
        help: "Lowers the damping as the operator pushes harder: a firmer push moves the robot more easily.",
    }),
    param_spec!(ControllerParams, per_axis outer.alpha_environment_per_n {
        group: OUTER, symbol: "α_en", unit: "1/N", equation: "eq. 10", min: 0.0, max: 0.5,
        help: "Raises the damping with the contact force, so contact with the environment stays stable.",
    }),
    param_spec!(ControllerParams, per_axis outer.alpha_transition_per_n {
        group: OUTER, symbol: "α_t", unit: "1/N", equation: "eq. 10", min: 0.0, max: 0.5,
        help: "The paper's transition term: lowers the damping with the force error |F_d + F̂_en| once Φ rises, so a lost contact force is recovered faster.",
    }),
    param_spec!(ControllerParams, per_axis outer.human_force_gain {
        group: OUTER, symbol: "K_h", unit: "-", equation: "eq. 9", min: 0.0, max: 20.0,
        help: "Amplification of the operator's force; in contact the robot presses K_h times the hand force.",
    }),
    param_spec!(ControllerParams, scalar transition.duration_s {
        group: TRANSITION, symbol: "t_t", unit: "s", equation: "eq. 8", min: 0.002, max: 10.0,
        help: "Time for the transition factor Φ to ramp between AgM (0) and AutM (1).",
    }),
    param_spec!(ControllerParams, scalar transition.stationary_speed_m_per_s {
        group: TRANSITION, symbol: "|ẋ_m| ≈ 0", unit: "m/s", equation: "Thm. 1", min: 0.0, max: 1.0,
        help: "Below this command speed the robot counts as stationary, the condition of Theorem 1 for a clean switch.",
    }),
    param_spec!(ControllerParams, scalar transition.release_feedforward {
        group: TRANSITION, symbol: "k_ff", unit: "-", equation: "ext. (eq. 24)", min: 0.0, max: 1.0,
        help: "Beyond the paper (0 = off): the fraction of the hand force released since the switch that the robot adds on the contacting axis, taking over the operator's share as the operator lets go.",
    }),
    param_spec!(ControllerParams, scalar transition.stopping_deceleration_m_per_s2 {
        group: TRANSITION, symbol: "a_stop", unit: "m/s²", equation: "ext. (Thm. 1)", min: 0.0, max: 50.0,
        help: "Beyond the paper (0 = off): a switch while moving first stops the motion command at this deceleration, then latches x_d and ramps Φ, so Theorem 1's ẋ_m ≈ 0 holds at the latch.",
    }),
    param_spec!(ControllerParams, per_axis inner.velocity_gain_per_s {
        group: INNER, symbol: "Λ_sv", unit: "1/s", equation: "eq. 19", min: 0.0, max: 200.0,
        help: "Velocity mode (AgM): gain on the integrated velocity error.",
    }),
    param_spec!(ControllerParams, per_axis inner.position_gain_per_s {
        group: INNER, symbol: "Λ_sp", unit: "1/s", equation: "eq. 19", min: 0.0, max: 200.0,
        help: "Position mode (AutM): gain on the position error.",
    }),
    param_spec!(ControllerParams, per_axis inner.sliding_gain_nm_s_per_rad {
        group: INNER, symbol: "K_s", unit: "N·m·s/rad", equation: "eq. 24", min: 0.0, max: 50.0,
        help: "Sliding gain: torque per unit of sliding vector s. With one sample of delay keep K_s·T/J well below 1.",
    }),
    param_spec!(ControllerParams, per_axis inner.adaptation_gain_inertia {
        group: INNER, symbol: "Γ₁", unit: "joint units", equation: "eq. 25", min: 0.0, max: 1.0,
        help: "Adaptation rate of the inertia estimate â₁.",
    }),
    param_spec!(ControllerParams, per_axis inner.adaptation_gain_second {
        group: INNER, symbol: "Γ₂", unit: "joint units", equation: "eq. 25", min: 0.0, max: 1.0,
        help: "Adaptation rate of â₂: viscous friction (X, Y) or gravity torque (Z).",
    }),
    param_spec!(ControllerParams, scalar inner.bumpless_transfer {
        group: INNER, symbol: "bumpless", unit: "0/1", equation: "ext. (eq. 19)", min: 0.0, max: 1.0,
        help: "Beyond the paper (0 = off, 1 = on): at a switch the inner loop's new mode term starts equal to the one it replaces, so the step from Λ_sv to Λ_sp does not push the contact.",
    }),
    param_spec!(ControllerParams, per_axis observer.bandwidth_per_s {
        group: OBSERVER, symbol: "K_r", unit: "1/s", equation: "eq. 3", min: 0.1, max: 250.0,
        help: "Observer bandwidth: the estimate follows the true external force with time constant 1/K_r.",
    }),
    param_spec!(ControllerParams, scalar observer.tare_duration_s {
        group: OBSERVER, symbol: "t_tare", unit: "s", equation: "eq. 4", min: 0.01, max: 5.0,
        help: "A payload tare averages the vertical F̂_en over this time (tool at rest, touching nothing) and removes it from F̂_en.",
    }),
    param_spec!(ControllerParams, scalar observer.actuation_delay_samples {
        group: OBSERVER, symbol: "d_τ", unit: "samples", equation: "eq. 3", min: 0.0, max: MAX_ACTUATION_DELAY_SAMPLES as f64,
        help: "Delay between a torque command and the torque, as the controller believes; the observer integrates the command sent this many samples earlier.",
    }),
    param_spec!(ControllerParams, scalar human_force.filter_cutoff_hz {
        group: HUMAN, symbol: "f_c", unit: "Hz", equation: "§IV-A", min: 0.1, max: 240.0,
        help: "Cut-off of the low-pass on the measured human force.",
    }),
    param_spec!(ControllerParams, per_axis human_force.saturation_n {
        group: HUMAN, symbol: "|F_h|max", unit: "N", equation: "§IV-A", min: 0.1, max: 1000.0,
        help: "The filtered human force is clamped to this magnitude per axis.",
    }),
    param_spec!(ControllerParams, per_axis model.transmission_m_per_rad {
        group: MODEL, symbol: "J", unit: "m/rad", equation: "eq. 1", min: 1e-4, max: 1.0,
        help: "Transmission ratio of each axis (belt pulley radius): x = J q.",
    }),
    param_spec!(ControllerParams, per_axis model.inertia_kg_m2 {
        group: MODEL, symbol: "M̂", unit: "kg·m²", equation: "eqs. 3, 23", min: 1e-7, max: 10.0,
        help: "Inertia seen by the motor; the observer's momentum and the initial â₁.",
    }),
    param_spec!(ControllerParams, per_axis model.viscous_friction_nm_s_per_rad {
        group: MODEL, symbol: "b̂", unit: "N·m·s/rad", equation: "eq. 3", min: 0.0, max: 10.0,
        help: "Known viscous friction (observer model τ_f; initial â₂ on X and Y).",
    }),
    param_spec!(ControllerParams, per_axis model.coulomb_friction_nm {
        group: MODEL, symbol: "f̂_c", unit: "N·m", equation: "eq. 3", min: 0.0, max: 10.0,
        help: "Known Coulomb friction (observer model τ_f).",
    }),
    param_spec!(ControllerParams, per_axis model.gravity_torque_nm {
        group: MODEL, symbol: "ĝ", unit: "N·m", equation: "eqs. 3, 23", min: -100.0, max: 100.0,
        help: "Holding torque against gravity (vertical axis); initial â₂ on Z.",
    }),
    param_spec!(ControllerParams, scalar force_position.position_bandwidth_hz {
        group: BASELINE, symbol: "f_pos", unit: "Hz", equation: "Exp1", min: 0.1, max: 100.0,
        help: "Bandwidth of the baseline's AutM position controller (20 Hz in the paper).",
    }),
    param_spec!(ControllerParams, scalar force_position.position_damping_ratio {
        group: BASELINE, symbol: "ζ_pos", unit: "-", equation: "Exp1", min: 0.05, max: 5.0,
        help: "Damping ratio of the baseline's AutM position controller.",
    }),
    param_spec!(ControllerParams, per_axis force_position.force_damping_ns_per_m {
        group: BASELINE, symbol: "B_f", unit: "N·s/m", equation: "Exp1", min: 0.0, max: 20000.0,
        help: "Velocity damping of the baseline's AgM force controller.",
    }),
];
