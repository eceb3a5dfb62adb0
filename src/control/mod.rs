//! The paper's controller, one file per idea, and the baselines it is compared against.
//!
//! [`Controller::step`] is the whole per-sample update: measurement and parameters in, torque
//! command out. It allocates nothing, does no I/O and reads no clock.

pub mod baselines;
pub mod inner;
pub mod observer;
pub mod outer;
pub mod passivity;
pub mod tare;
pub mod transition;

use serde::{Deserialize, Serialize};

use crate::common::axes::{Axes, AxisRole, VERTICAL_AXIS};
use crate::common::low_pass::SmoothingFactor;
use crate::common::signals::{ActuatorCommand, Measurement};
use crate::params::{ControllerParams, InnerLoopMode, MAX_ACTUATION_DELAY_SAMPLES};
use inner::{InnerGains, InnerLoopJoint, JointCommand, SecondParameter};
use observer::{JointModel, MomentumObserver};
use outer::{DampingLaw, DesiredMotion, MotionCommand, TargetImpedance};
pub use tare::{
    PayloadTare, TARE_BLEND_S, TARE_GIVE_UP_S, TARE_MAX_ACCELERATION_M_PER_S2, TARE_MIN_SPEED_M_PER_S, TareFailure,
    TareSample,
};
pub use transition::{Mode, Phase, TransitionState};

/// Which control law runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The paper's unified admittance/impedance over the unified adaptive inner loop.
    #[default]
    Proposed,
    /// Traditional variable admittance control for pHREI (the paper's ref. \[10\], Exp2): the
    /// unified law without the transition term (α_t = 0) and without the stiffness term, over
    /// the adaptive velocity loop in both modes. Desired force from the human in AgM, the latched
    /// constant force in AutM, switched over the same t_t.
    Vac,
    /// Force control in AgM, a position controller in AutM, commands blended over t_t (Exp1).
    ForcePosition,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 3] = [
        ControllerKind::Proposed,
        ControllerKind::Vac,
        ControllerKind::ForcePosition,
    ];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Proposed => "proposed",
            ControllerKind::Vac => "vac",
            ControllerKind::ForcePosition => "force-position",
        }
    }

    /// The parameters this law actually uses: VAC drops the α_t and K_d terms and holds its inner
    /// loop in velocity mode; the others use the set as given.
    pub fn effective_params(self, params: &ControllerParams) -> ControllerParams {
        let mut p = *params;
        if self != ControllerKind::Proposed {
            // The baselines are the paper's: no extension of this project's.
            p.transition.stopping_deceleration_m_per_s2 = 0.0;
            p.transition.release_feedforward = 0.0;
            p.transition.latch_command_position = false;
            p.inner.bumpless_transfer = false;
            p.inner.passivity_fade_per_j = Axes::zeros();
            p.inner.speed_lead = Axes::zeros();
        }
        if self == ControllerKind::Vac {
            p.outer.alpha_transition_per_n = Axes::zeros();
            p.outer.stiffness_n_per_m = Axes::zeros();
            p.inner.mode = InnerLoopMode::VelocityOnly;
        }
        p
    }
}

/// A controller name that is none of [`ControllerKind::ALL`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown controller `{0}` (expected proposed, vac or force-position)")]
pub struct UnknownController(pub String);

impl std::str::FromStr for ControllerKind {
    type Err = UnknownController;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownController(s.to_string()))
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Everything a controller computed in one sample, for telemetry, plots and metrics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diagnostics {
    /// Φ.
    pub phi: f64,
    /// The mode the operator asked for.
    pub target_mode: Mode,
    /// True in the sample where a switch happened.
    pub switched: bool,
    /// x = J q.
    pub position_m: Axes,
    /// ẋ = J q̇.
    pub velocity_m_per_s: Axes,
    /// F_h after the low-pass and saturation.
    pub human_force_n: Axes,
    /// F̂_ext = J⁻ᵀ r.
    pub external_force_n: Axes,
    /// F̂_en = F̂_ext − F_h (eq. 4).
    pub environment_force_n: Axes,
    /// x_d (eq. 13).
    pub desired_position_m: Axes,
    /// F_d (eq. 13).
    pub desired_force_n: Axes,
    /// B̂_d (eq. 10).
    pub damping_ns_per_m: Axes,
    /// F_ta (eq. 9).
    pub target_force_n: Axes,
    /// x_m (eq. 12).
    pub command_position_m: Axes,
    /// ẋ_m (eq. 11).
    pub command_velocity_m_per_s: Axes,
    /// τ (eq. 24).
    pub torque_nm: Axes,
    /// â per axis (eq. 25).
    pub adaptive_parameters: [[f64; 2]; 3],
    /// The payload the latest tare found (its weight is removed from F̂_en), kg.
    pub payload_estimate_kg: f64,
    /// A tare is under way: it waits for the tool to move up and down in free space in AgM.
    pub payload_tare_under_way: bool,
    /// How much of the tare under way is done, 0 ..= 1 (1 when none is under way).
    pub payload_tare_progress: f64,
    /// Why the latest tare gave up, if it did.
    pub payload_tare_failure: Option<TareFailure>,
    /// The stopping extension's cap on |ẋ_m| this sample (infinite when it does not act).
    pub command_speed_cap_m_per_s: f64,
    /// Passivity observer (Hannaford and Ryu, 2002, see [`passivity`]) on the port Theorem 1 is
    /// about, F_ta → ẋ_m, summed over the axes: the energy the port dissipated over the last
    /// second, T Σ F_ta ẋ_m less the gain of its storage V_s (eq. 17's ∫W over the window). A
    /// passive admittance keeps it ≥ 0; below zero the controller has generated that much energy
    /// into the human and the environment. Zero for the force-position baseline, which has no such
    /// port.
    pub port_energy_j: f64,
    /// Passivity observer on the environment port, F̂_en against ẋ summed over the axes: the
    /// energy that flowed from the environment into the robot over the last second. Below zero
    /// the robot put that much into the environment (a contact limit cycle, which the passive
    /// admittance port above cannot see: it is made by the delay and the inner loop).
    pub environment_port_energy_j: f64,
    /// Passivity observer on the actuator port, the torque that acted (the command sent
    /// `actuation_delay_samples` earlier) against the measured joint speed: the energy that
    /// flowed from the mechanism into the controller over the last second, −T Σ τ q̇. Below zero
    /// the motors put that much into the mechanism.
    pub actuator_port_energy_j: f64,
    /// The passivity controller's λ this sample: the fraction of the sliding feedback K_s s
    /// kept (eq. PC; 1 when it does not act; see [`passivity::DrivePassivity`]).
    pub passivity_feedback_kept: Axes,
    /// Its observers' energy, J, per axis (eq. PO; negative: generated and not yet dissipated).
    pub drive_energy_j: Axes,
}

/// One sample's result.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlOutput {
    pub command: ActuatorCommand,
    pub diagnostics: Diagnostics,
}

/// The explicit state of a controller between samples.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControllerState {
    /// False until the first sample initialised x_m, p(0) and â from the measurement.
    pub started: bool,
    pub transition: TransitionState,
    /// State of the F_h low-pass.
    pub human_force_filtered_n: Axes,
    /// The saturated F/T reading through the observer's lag (the eq. 4 option).
    pub human_force_lagged_n: Axes,
    /// The two filters' factors 1 − e^(−ωT): the conditioning's and each axis's observer lag.
    pub human_force_smoothing: SmoothingFactor,
    pub observer_lag_smoothing: [SmoothingFactor; 3],
    /// The torque commands sent, newest first: `[0]` is the previous sample's.
    pub sent_torque_nm: [Axes; MAX_ACTUATION_DELAY_SAMPLES + 1],
    pub tare: PayloadTare,
    /// The passivity observer of the F_ta → ẋ_m port (see [`Diagnostics::port_energy_j`]).
    pub passivity: passivity::PassivityObserver,
    /// Its latest reading, J.
    pub port_energy_j: f64,
    /// The observers of the environment and actuator ports (see
    /// [`Diagnostics::environment_port_energy_j`] and [`Diagnostics::actuator_port_energy_j`]).
    pub environment_port: passivity::PassivityObserver,
    pub actuator_port: passivity::PassivityObserver,
    /// The drives' passivity observers and controllers (see [`passivity::DrivePassivity`]).
    pub drives: [passivity::DrivePassivity; 3],
    /// The measured joint speeds' recent past, for the sliding feedback's phase lead (eq. PL).
    pub speed_leads: [passivity::SpeedLead; 3],
    /// F_h at the latest switch to AutM (the release feed-forward's reference): the raw reading
    /// the feed-forward compares with, and the conditioned one the admittance keeps seeing.
    pub human_force_at_switch_n: Axes,
    pub conditioned_human_force_at_switch_n: Axes,
    pub observers: [MomentumObserver; 3],
    pub motion: [MotionCommand; 3],
    pub inner: [InnerLoopJoint; 3],
}

/// A controller: its law and its state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Controller {
    pub kind: ControllerKind,
    pub state: ControllerState,
}

fn joint_model(params: &ControllerParams, axis: usize) -> JointModel {
    let coulomb_friction_nm = params.model.coulomb_friction_nm[axis];
    JointModel {
        inertia_kg_m2: params.model.inertia_kg_m2[axis],
        viscous_friction_nm_s_per_rad: params.model.viscous_friction_nm_s_per_rad[axis],
        coulomb_friction_nm,
        gravity_torque_nm: params.model.gravity_torque_nm[axis],
        coulomb_band_rad_per_s: observer::passive_coulomb_band_rad_per_s(
            coulomb_friction_nm,
            params.model.transmission_m_per_rad[axis],
            params.outer.damping_min_ns_per_m[axis],
        ),
    }
}

fn second_parameter(axis: usize) -> SecondParameter {
    if axis == VERTICAL_AXIS {
        SecondParameter::GravityTorque
    } else {
        SecondParameter::ViscousFriction
    }
}

/// The datasheet value of â for one axis.
pub fn initial_parameters(params: &ControllerParams, axis: usize) -> [f64; 2] {
    let second = match second_parameter(axis) {
        SecondParameter::ViscousFriction => params.model.viscous_friction_nm_s_per_rad[axis],
        SecondParameter::GravityTorque => params.model.gravity_torque_nm[axis],
    };
    [params.model.inertia_kg_m2[axis], second]
}

/// Smallest inertia estimate adaptation may reach, as a fraction of the datasheet value.
const MIN_INERTIA_FRACTION: f64 = 0.1;

/// One sample's measurement in task space, with F_h conditioned (the `sense` stage).
#[derive(Clone, Copy, Debug)]
struct Sensed {
    position_m: Axes,
    velocity_m_per_s: Axes,
    /// F_h after the low-pass and saturation.
    human_force_n: Axes,
}

impl Controller {
    /// Starts a payload tare over the next `observer.tare_duration_s` of free-space motion, half
    /// of it up and half down (see [`PayloadTare`]).
    pub fn request_tare(&mut self) {
        self.state.tare.remaining_samples = PayloadTare::REQUESTED;
    }

    pub fn new(kind: ControllerKind) -> Self {
        Self {
            kind,
            state: ControllerState::default(),
        }
    }

    /// True when the motion command is slow enough for the switch to satisfy Theorem 1.
    pub fn is_stationary(&self, params: &ControllerParams) -> bool {
        self.state
            .motion
            .iter()
            .all(|m| m.velocity_m_per_s.abs() <= params.transition.stationary_speed_m_per_s)
    }

    /// One control sample. `requested` is the mode the operator's switch asks for.
    ///
    /// The stages run in the paper's order, as ros2_controllers' `AdmittanceRule::update` calls
    /// its own: sense (x = J q, conditioned F_h), the transition (Φ, x_d, F_d: eqs. 13-14), the
    /// force estimate per axis (eqs. 3-4, the F_h lag option and the payload tare), the unified
    /// law per axis (eqs. 9-12 and 19-25) with the passivity controller's share of its sliding
    /// feedback (eqs. PO and PC, [`passivity::DrivePassivity`]) damping the phase-led joint speed
    /// (eq. PL, [`passivity::SpeedLead`]), the passivity observers
    /// (eqs. 15-17), and the record of the torque sent for the observer's actuation delay.
    pub fn step(&mut self, params: &ControllerParams, measurement: &Measurement, requested: Mode) -> ControlOutput {
        let mut output = ControlOutput::default();
        output.command = self.step_into(params, measurement, requested, &mut output.diagnostics);
        output
    }

    /// [`Controller::step`] with the diagnostics written into `d` (a sample's own, so that a
    /// loop copies them nowhere) and the command returned.
    pub fn step_into(
        &mut self,
        params: &ControllerParams,
        measurement: &Measurement,
        requested: Mode,
        d: &mut Diagnostics,
    ) -> ActuatorCommand {
        step_controller(self, params, measurement, requested, d)
    }

    /// [`Controller::step_into`]'s body, compiled once for the baseline CPU and once for AVX2
    /// (see [`step_controller`]). Its stages are `#[inline(always)]` too: a stage left out of
    /// line would run its baseline build in both.
    #[inline(always)]
    fn step_body(
        &mut self,
        params: &ControllerParams,
        measurement: &Measurement,
        requested: Mode,
        d: &mut Diagnostics,
    ) -> ActuatorCommand {
        // The proposed scheme runs on `params` as they are: no copy of them every sample.
        let adjusted;
        let p = if self.kind == ControllerKind::Proposed {
            params
        } else {
            adjusted = self.kind.effective_params(params);
            &adjusted
        };
        let sensed = self.sense(p, measurement);
        *d = self.advance_transition(p, &sensed, measurement, requested);
        let commanded = self.torque_that_acted(p);
        let command_velocity_before = Axes::from_fn(|axis, _| self.state.motion[axis].velocity_m_per_s);
        for axis in 0..3 {
            self.estimate_environment_force(p, axis, measurement, commanded[axis], d);
        }
        self.observe_drives(p, measurement, &commanded, d);
        let damped_speed = self.lead_joint_speeds(p, measurement);
        for axis in 0..3 {
            d.torque_nm[axis] = self.axis_torque(p, axis, measurement, damped_speed[axis], d);
        }
        self.record_drive_sources(d);
        d.payload_estimate_kg = self.state.tare.payload_kg();
        d.payload_tare_under_way = self.state.tare.under_way();
        d.payload_tare_progress = self.state.tare.progress();
        d.payload_tare_failure = self.state.tare.failure;
        self.observe_passivity(p, &command_velocity_before, d);
        self.observe_energy_ports(p, measurement, &commanded, d);
        let s = &mut self.state;
        s.sent_torque_nm.copy_within(0..MAX_ACTUATION_DELAY_SAMPLES, 1);
        s.sent_torque_nm[0] = d.torque_nm;
        ActuatorCommand {
            joint_torque_nm: d.torque_nm,
            enable: true,
        }
    }

    /// The measurement in task space (x = J q, ẋ = J q̇) and the conditioned F_h; the first
    /// sample also starts the state from it.
    #[inline(always)]
    fn sense(&mut self, p: &ControllerParams, measurement: &Measurement) -> Sensed {
        let transmission = p.model.transmission_m_per_rad;
        let position = measurement.joint_position_rad.component_mul(&transmission);
        let velocity = measurement.joint_velocity_rad_per_s.component_mul(&transmission);
        if !self.state.started {
            self.start(p, measurement, &position);
        }
        let human_force = self.condition_human_force(p, &measurement.human_force_n);
        Sensed {
            position_m: position,
            velocity_m_per_s: velocity,
            human_force_n: human_force,
        }
    }

    /// Φ, x_d and F_d for this sample (eqs. 13-14, with the stopping extension's speed cap), as
    /// the sample's diagnostics to be filled in by the later stages.
    #[inline(always)]
    fn advance_transition(
        &mut self,
        p: &ControllerParams,
        sensed: &Sensed,
        measurement: &Measurement,
        requested: Mode,
    ) -> Diagnostics {
        let dt = p.sample_time_s;
        let position = sensed.position_m;
        let s = &mut self.state;
        let amplified_human_force = sensed.human_force_n.component_mul(&p.outer.human_force_gain);
        // Where a switch latches x_d (eq. 13): x(t_s), or x_m(t_s) on contacting axes with the
        // latch extension.
        let latch_position = Axes::from_fn(|axis, _| {
            if p.transition.latch_command_position && p.transition.axis_roles[axis] == AxisRole::Contacting {
                s.motion[axis].position_m
            } else {
                position[axis]
            }
        });
        s.transition.advance(
            requested,
            &latch_position,
            &amplified_human_force,
            &p.transition.axis_roles,
            p.transition.duration_s,
            dt,
        );
        let command_speed = s.motion.iter().fold(0.0_f64, |m, c| m.max(c.velocity_m_per_s.abs()));
        s.transition.stop_before_latch(
            command_speed,
            &latch_position,
            p.transition.stationary_speed_m_per_s,
            p.transition.stopping_deceleration_m_per_s2,
            dt,
        );
        if s.transition.switched_this_step && s.transition.target == Mode::Autonomous {
            s.human_force_at_switch_n = measurement.human_force_n;
            s.conditioned_human_force_at_switch_n = sensed.human_force_n;
        }
        Diagnostics {
            phi: s.transition.phi,
            target_mode: s.transition.target,
            switched: s.transition.switched_this_step,
            position_m: position,
            velocity_m_per_s: sensed.velocity_m_per_s,
            human_force_n: sensed.human_force_n,
            desired_position_m: s.transition.desired_position(&position),
            desired_force_n: s.transition.desired_force_n,
            command_speed_cap_m_per_s: if p.transition.stopping_deceleration_m_per_s2 > 0.0 {
                s.transition.speed_cap_m_per_s
            } else {
                f64::INFINITY
            },
            ..Diagnostics::default()
        }
    }

    /// The torque that acted over the sample just ended, as far as the controller knows: the
    /// command it sent `actuation_delay_samples` before that sample.
    #[inline(always)]
    fn torque_that_acted(&self, p: &ControllerParams) -> Axes {
        self.state.sent_torque_nm[(p.observer.actuation_delay_samples as usize).min(MAX_ACTUATION_DELAY_SAMPLES)]
    }

    /// F̂_ext from the momentum observer (eq. 3) and F̂_en = F̂_ext − F_h (eq. 4) on one axis,
    /// with the payload tare's weight removed on the vertical axis.
    #[inline(always)]
    fn estimate_environment_force(
        &mut self,
        p: &ControllerParams,
        axis: usize,
        measurement: &Measurement,
        commanded_torque_nm: f64,
        d: &mut Diagnostics,
    ) {
        let s = &mut self.state;
        let dt = p.sample_time_s;
        let bandwidth = p.observer.bandwidth_per_s[axis];
        let residual = s.observers[axis].update(
            &joint_model(p, axis),
            bandwidth,
            measurement.joint_velocity_rad_per_s[axis],
            commanded_torque_nm,
            dt,
        );
        // The observer sees the hand's force as it acts, not through the 10 Hz conditioning
        // filter: the lag option lags the raw reading (saturated alike), so that F̂_ext and
        // the subtracted F_h carry the same lag and nothing else.
        let limit = p.human_force.saturation_n[axis];
        s.human_force_lagged_n[axis] = observer::lag_like_the_observer(
            s.human_force_lagged_n[axis],
            measurement.human_force_n[axis].clamp(-limit, limit),
            s.observer_lag_smoothing[axis].of(bandwidth * dt),
        );
        let contacting = p.transition.axis_roles[axis] == AxisRole::Contacting;
        let subtracted_human_force = if p.observer.lag_human_force && contacting {
            s.human_force_lagged_n[axis]
        } else {
            d.human_force_n[axis]
        };
        d.external_force_n[axis] = observer::external_force_estimate(residual, p.model.transmission_m_per_rad[axis]);
        d.environment_force_n[axis] =
            observer::environment_force_estimate(d.external_force_n[axis], subtracted_human_force);
        if axis == VERTICAL_AXIS {
            if s.tare.remaining_samples == PayloadTare::REQUESTED {
                s.tare.start(p.observer.tare_duration_s, dt);
            }
            // The command of the previous sample: this sample's is integrated in `axis_torque`.
            s.tare.observe(&TareSample {
                untared_environment_force_n: d.environment_force_n[axis],
                velocity_m_per_s: d.velocity_m_per_s[axis],
                command_acceleration_m_per_s2: s.motion[axis].acceleration_m_per_s2,
                augmentation: d.target_mode == Mode::Augmentation && d.phi == 0.0,
            });
            d.environment_force_n[axis] -= s.tare.removed_force_n();
        }
    }

    /// The joint speeds the inner loops' sliding feedback damps: the measured ones with the phase
    /// lead of eq. (PL) (as measured with `inner.speed_lead` at 0).
    #[inline(always)]
    fn lead_joint_speeds(&mut self, p: &ControllerParams, measurement: &Measurement) -> Axes {
        Axes::from_fn(|axis, _| {
            self.state.speed_leads[axis].led_speed(p.inner.speed_lead[axis], measurement.joint_velocity_rad_per_s[axis])
        })
    }

    /// The torque of one axis from its law: the unified one (eqs. 9-12, 19-25, with the release
    /// feed-forward extension, damping `damped_speed_rad_per_s`, eq. PL) or the force-position
    /// baseline. Records the motion command.
    #[inline(always)]
    fn axis_torque(
        &mut self,
        p: &ControllerParams,
        axis: usize,
        measurement: &Measurement,
        damped_speed_rad_per_s: f64,
        d: &mut Diagnostics,
    ) -> f64 {
        let s = &mut self.state;
        let torque = match self.kind {
            ControllerKind::ForcePosition => force_position_axis(p, axis, &mut s.motion[axis], d),
            ControllerKind::Proposed | ControllerKind::Vac => {
                let held_human_force_n = s.conditioned_human_force_at_switch_n[axis];
                let joint = UnifiedJoint {
                    motion: &mut s.motion[axis],
                    inner: &mut s.inner[axis],
                    damped_speed_rad_per_s,
                };
                unified_axis(p, axis, joint, measurement, held_human_force_n, d)
                    + release_feedforward_torque(p, axis, d, measurement, s)
            }
        };
        d.command_position_m[axis] = s.motion[axis].position_m;
        d.command_velocity_m_per_s[axis] = s.motion[axis].velocity_m_per_s;
        d.adaptive_parameters[axis] = s.inner[axis].parameters;
        torque
    }

    /// The drives' passivity observers (eq. PO) over the sample just ended, for the unified law,
    /// and the fraction λ of each sliding feedback the passivity controller keeps (eq. PC; 1 with
    /// the extension off).
    #[inline(always)]
    fn observe_drives(&mut self, p: &ControllerParams, measurement: &Measurement, acted: &Axes, d: &mut Diagnostics) {
        d.passivity_feedback_kept = Axes::repeat(1.0);
        if self.kind == ControllerKind::ForcePosition {
            return;
        }
        for axis in 0..3 {
            let sample = passivity::DriveSample {
                acted_torque_nm: acted[axis],
                position_rad: measurement.joint_position_rad[axis],
                velocity_rad_per_s: measurement.joint_velocity_rad_per_s[axis],
                human_force_n: measurement.human_force_n[axis],
            };
            let drive = &mut self.state.drives[axis];
            d.drive_energy_j[axis] =
                drive.observe(&joint_model(p, axis), p.model.transmission_m_per_rad[axis], &sample);
            d.passivity_feedback_kept[axis] = drive.feedback_kept(p.inner.passivity_fade_per_j[axis]);
        }
    }

    /// What the unified law asked of each drive this sample, for its observer's next sample.
    #[inline(always)]
    fn record_drive_sources(&mut self, d: &Diagnostics) {
        let s = &mut self.state;
        for axis in 0..3 {
            let tared_n = if axis == VERTICAL_AXIS {
                s.tare.removed_force_n()
            } else {
                0.0
            };
            s.drives[axis].record_source(d.target_force_n[axis] - d.environment_force_n[axis], tared_n);
        }
    }

    /// The passivity observers of the ports where energy can be made (Hannaford and Ryu, 2002):
    /// the environment's, F̂_en against ẋ, and the actuators', the torque that acted over the
    /// sample just ended (`commanded`, delayed like the observer's) against the measured joint
    /// speed at its end. Neither has storage of its own to count: both are the energy through
    /// the port over the window.
    #[inline(always)]
    fn observe_energy_ports(
        &mut self,
        p: &ControllerParams,
        measurement: &Measurement,
        commanded: &Axes,
        d: &mut Diagnostics,
    ) {
        let dt = p.sample_time_s;
        let from_environment_w = d.environment_force_n.dot(&d.velocity_m_per_s);
        let from_mechanism_w = -commanded.dot(&measurement.joint_velocity_rad_per_s);
        d.environment_port_energy_j = self.state.environment_port.update(from_environment_w, 0.0, dt);
        d.actuator_port_energy_j = self.state.actuator_port.update(from_mechanism_w, 0.0, dt);
    }

    /// The passivity observer on the admittance port F_ta → ẋ_m (Theorem 1) with its storage
    /// V_s (eq. 15): eq. (17)'s ∫W over the last window.
    #[inline(always)]
    fn observe_passivity(&mut self, p: &ControllerParams, command_velocity_before: &Axes, d: &mut Diagnostics) {
        let s = &mut self.state;
        if self.kind != ControllerKind::ForcePosition {
            let mut power_w = 0.0;
            let mut storage_j = 0.0;
            for axis in 0..3 {
                let z = TargetImpedance {
                    inertia_kg: p.outer.inertia_kg[axis],
                    damping_ns_per_m: d.damping_ns_per_m[axis],
                    stiffness_n_per_m: p.outer.stiffness_n_per_m[axis],
                };
                storage_j += outer::storage_function(&z, d.phi, &s.motion[axis], d.desired_position_m[axis]);
                let mean_speed = 0.5 * (command_velocity_before[axis] + s.motion[axis].velocity_m_per_s);
                power_w += d.target_force_n[axis] * mean_speed;
            }
            s.port_energy_j = s.passivity.update(power_w, storage_j, p.sample_time_s);
        }
        d.port_energy_j = s.port_energy_j;
    }

    /// The paper's practical note: F_h through a first-order low-pass, then saturated per axis.
    #[inline(always)]
    fn condition_human_force(&mut self, p: &ControllerParams, measured_n: &Axes) -> Axes {
        let smoothing = self
            .state
            .human_force_smoothing
            .of(std::f64::consts::TAU * p.human_force.filter_cutoff_hz * p.sample_time_s);
        let filtered = &mut self.state.human_force_filtered_n;
        *filtered += (measured_n - *filtered) * smoothing;
        filtered.zip_map(&p.human_force.saturation_n, |f, limit| f.clamp(-limit, limit))
    }

    fn start(&mut self, p: &ControllerParams, measurement: &Measurement, position: &Axes) {
        let s = &mut self.state;
        s.started = true;
        s.human_force_filtered_n = measurement.human_force_n;
        s.human_force_lagged_n = measurement.human_force_n;
        s.transition.latched_position_m = *position;
        for axis in 0..3 {
            s.observers[axis] =
                MomentumObserver::start(&joint_model(p, axis), measurement.joint_velocity_rad_per_s[axis]);
            s.motion[axis] = MotionCommand {
                position_m: position[axis],
                ..MotionCommand::default()
            };
            s.inner[axis] = InnerLoopJoint::start(initial_parameters(p, axis));
        }
    }
}

crate::common::per_cpu::built_per_cpu! {
    /// One controller sample in the build for the CPU it runs on ([`crate::common::per_cpu`]);
    /// neither build allocates or waits.
    fn step_controller(
        controller: &mut Controller,
        params: &ControllerParams,
        measurement: &Measurement,
        requested: Mode,
        d: &mut Diagnostics,
    ) -> ActuatorCommand {
        controller.step_body(params, measurement, requested, d)
    }
}

/// The motion command in joint space, q_m = J⁻¹ x_m and its derivatives.
fn joint_command(motion: &MotionCommand, transmission_m_per_rad: f64) -> JointCommand {
    JointCommand {
        position_rad: motion.position_m / transmission_m_per_rad,
        velocity_rad_per_s: motion.velocity_m_per_s / transmission_m_per_rad,
        acceleration_rad_per_s2: motion.acceleration_m_per_s2 / transmission_m_per_rad,
    }
}

/// One axis's state for the unified law, and the joint speed its sliding feedback damps.
struct UnifiedJoint<'a> {
    motion: &'a mut MotionCommand,
    inner: &'a mut InnerLoopJoint,
    /// The measured joint speed with the phase lead of eq. (PL), rad/s.
    damped_speed_rad_per_s: f64,
}

/// The unified law of one axis: eqs. (9)-(12) for the motion command, then eqs. (19)-(25) for
/// the torque that tracks it. Returns τ.
#[inline(always)]
fn unified_axis(
    p: &ControllerParams,
    axis: usize,
    joint: UnifiedJoint,
    measurement: &Measurement,
    held_human_force_n: f64,
    d: &mut Diagnostics,
) -> f64 {
    let (phi, environment, desired_force) = (d.phi, d.environment_force_n[axis], d.desired_force_n[axis]);
    let human_force = admittance_human_force(p, axis, d, held_human_force_n);
    let law = DampingLaw {
        base_ns_per_m: p.outer.damping_base_ns_per_m[axis],
        min_ns_per_m: p.outer.damping_min_ns_per_m[axis],
        alpha_human_per_n: p.outer.alpha_human_per_n[axis],
        alpha_environment_per_n: p.outer.alpha_environment_per_n[axis],
        alpha_transition_per_n: p.outer.alpha_transition_per_n[axis],
    };
    let damping = outer::variable_damping(&law, phi, human_force, environment, desired_force);
    let target_force = outer::modified_target_force(
        phi,
        p.outer.human_force_gain[axis],
        human_force,
        desired_force,
        environment,
    );
    let impedance = TargetImpedance {
        inertia_kg: p.outer.inertia_kg[axis],
        damping_ns_per_m: damping,
        stiffness_n_per_m: p.outer.stiffness_n_per_m[axis],
    };
    let desired = DesiredMotion {
        position_m: d.desired_position_m[axis],
        ..DesiredMotion::default()
    };
    let integrated =
        outer::integrate_motion_command(joint.motion, &impedance, phi, &desired, target_force, p.sample_time_s);
    *joint.motion = outer::cap_command_speed(joint.motion, integrated, d.command_speed_cap_m_per_s, p.sample_time_s);
    d.damping_ns_per_m[axis] = damping;
    d.target_force_n[axis] = target_force;

    let command = joint_command(joint.motion, p.model.transmission_m_per_rad[axis]);
    let gains = InnerGains {
        velocity_gain_per_s: p.inner.velocity_gain_per_s[axis],
        position_gain_per_s: p.inner.position_gain_per_s[axis],
        // The passivity controller's share of it (eq. PC).
        sliding_gain_nm_s_per_rad: d.passivity_feedback_kept[axis] * p.inner.sliding_gain_nm_s_per_rad[axis],
        adaptation_gain: [
            p.inner.adaptation_gain_inertia[axis],
            p.inner.adaptation_gain_second[axis],
        ],
    };
    if d.switched && p.inner.bumpless_transfer {
        let position_error = measurement.joint_position_rad[axis] - command.position_rad;
        joint
            .inner
            .transfer_bumplessly(&gains, d.target_mode == Mode::Autonomous, position_error);
    }
    let inner_phi = match p.inner.mode {
        InnerLoopMode::Unified => phi,
        InnerLoopMode::VelocityOnly => 0.0,
    };
    joint
        .inner
        .update(
            &gains,
            second_parameter(axis),
            inner_phi,
            &command,
            measurement.joint_position_rad[axis],
            joint.damped_speed_rad_per_s,
            MIN_INERTIA_FRACTION * p.model.inertia_kg_m2[axis],
            p.sample_time_s,
        )
        .torque_nm
}

/// The release feed-forward extension on a contacting axis: while AutM is the target (and
/// fading with Φ on the way back), the motor adds `k_ff (F_h(t_s) − F_h(t))`, the part of the
/// operator's force that has been let go since the switch (from the unfiltered reading, which
/// follows the release without the conditioning filter's lag). Returns the torque to add.
fn release_feedforward_torque(
    p: &ControllerParams,
    axis: usize,
    d: &Diagnostics,
    measurement: &Measurement,
    state: &ControllerState,
) -> f64 {
    // The raw F/T reading: the 10 Hz conditioning filter would hand over late. (Extrapolating
    // it over the actuation delay was tried: it trades a little of the drop for more overshoot.)
    let released_n = state.human_force_at_switch_n[axis] - measurement.human_force_n[axis];
    p.model.transmission_m_per_rad[axis] * handed_over_share(p, axis, d) * released_n
}

/// The share of a release the feed-forward hands to the motor: k_ff while AutM is the target,
/// k_ff Φ while Φ falls back on the way to AgM, 0 with the extension off or off the contacting
/// axis.
fn handed_over_share(p: &ControllerParams, axis: usize, d: &Diagnostics) -> f64 {
    if p.transition.axis_roles[axis] != AxisRole::Contacting {
        return 0.0;
    }
    let weight = if d.target_mode == Mode::Autonomous { 1.0 } else { d.phi };
    p.transition.release_feedforward * weight
}

/// The hand force the admittance (eqs. 9-10) sees. With the release feed-forward on a
/// contacting axis, the part of F_h let go since the switch is already handed to the motor, so
/// the admittance keeps seeing F_h(t_s) for that part: otherwise a release during Φ's ramp
/// would count twice, as the motor's push and as a (1 − Φ) K_h F_h that falls and retracts x_m.
fn admittance_human_force(p: &ControllerParams, axis: usize, d: &Diagnostics, held_human_force_n: f64) -> f64 {
    let live = d.human_force_n[axis];
    live + handed_over_share(p, axis, d) * (held_human_force_n - live)
}

/// The force-position baseline of one axis (see [`baselines`]); gravity fed forward. Returns τ.
fn force_position_axis(p: &ControllerParams, axis: usize, motion: &mut MotionCommand, d: &mut Diagnostics) -> f64 {
    let j = p.model.transmission_m_per_rad[axis];
    let mass = p.model.inertia_kg_m2[axis] / (j * j);
    let gains = baselines::position_gains(
        mass,
        p.force_position.position_bandwidth_hz,
        p.force_position.position_damping_ratio,
    );
    let damping = p.force_position.force_damping_ns_per_m[axis];
    let (position, velocity) = (d.position_m[axis], d.velocity_m_per_s[axis]);
    let force = baselines::force_control(p.outer.human_force_gain[axis], d.human_force_n[axis], damping, velocity);
    let hold = baselines::position_control(gains, d.desired_position_m[axis], position, velocity);
    *motion = MotionCommand {
        position_m: d.desired_position_m[axis],
        ..MotionCommand::default()
    };
    d.damping_ns_per_m[axis] = damping;
    j * baselines::blended_command(d.phi, force, hold) + p.model.gravity_torque_nm[axis]
}
