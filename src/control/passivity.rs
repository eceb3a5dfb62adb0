//! A passivity observer (Hannaford and Ryu, 2002) over a sliding window, for the controller's
//! admittance port: the target force F_ta (eq. 9: the amplified human force, the latched desired
//! force and the estimated environment force, the inputs from the human and the environment) in,
//! the motion command ẋ_m out.
//!
//! Per sample, the energy the port dissipated is what flowed in, T F_ta ẋ_m, less what its storage
//! V_s (eq. 15) gained: eq. (17)'s W integrated over the sample. A passive element keeps the sum
//! of these over any window at or above zero once its storage is counted; below zero, the
//! controller put that much energy into the human and the environment beyond what they gave it.
//! The window is the last [`WINDOW_SAMPLES`] samples (1 s at the paper's 2 ms), so an old
//! dissipation cannot hide a new generation for ever, which a plain running sum would.

use super::observer::JointModel;
use super::tare::STANDARD_GRAVITY_M_PER_S2;

/// Samples in the sliding window.
pub const WINDOW_SAMPLES: usize = 500;

/// The observer's state: the per-sample dissipated energies of the window and their sum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassivityObserver {
    dissipated_j: [f64; WINDOW_SAMPLES],
    next: usize,
    /// Σ of `dissipated_j`, J.
    window_sum_j: f64,
    /// V_s at the end of the previous sample, J (0 before the first: the motion command starts
    /// at rest with x_d on it).
    previous_storage_j: f64,
}

impl Default for PassivityObserver {
    fn default() -> Self {
        Self {
            dissipated_j: [0.0; WINDOW_SAMPLES],
            next: 0,
            window_sum_j: 0.0,
            previous_storage_j: 0.0,
        }
    }
}

impl PassivityObserver {
    /// One sample: `power_in_w` is F_ta · ẋ_m over the sample (the power into the port, with ẋ_m
    /// the mean of its values at either end of the sample) and
    /// `storage_j` the port's V_s at its end. Returns the energy dissipated over the window, J
    /// (negative: generated).
    pub fn update(&mut self, power_in_w: f64, storage_j: f64, dt_s: f64) -> f64 {
        let stored_j = storage_j - self.previous_storage_j;
        self.previous_storage_j = storage_j;
        let dissipated = power_in_w * dt_s - stored_j;
        self.window_sum_j += dissipated - self.dissipated_j[self.next];
        self.dissipated_j[self.next] = dissipated;
        self.next += 1;
        if self.next == WINDOW_SAMPLES {
            self.next = 0;
            // Re-sum once per window so that rounding cannot accumulate.
            self.window_sum_j = self.dissipated_j.iter().sum();
        }
        self.window_sum_j
    }

    /// The energy dissipated over the window, J (negative: generated).
    pub fn dissipated_j(&self) -> f64 {
        self.window_sum_j
    }

    /// The energy generated over the window, J: the dissipated energy's negative when below
    /// zero, else 0.
    pub fn generated_j(&self) -> f64 {
        (-self.window_sum_j).max(0.0)
    }
}

/// One sample of one drive, as its passivity controller sees it. Forces act on the tool along
/// the axis; joint values are at the motor shaft, x = J q.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveSample {
    /// The torque that acted over the sample just ended: the command sent `actuation_delay`
    /// samples before it, the passivity controller's own torque included.
    pub acted_torque_nm: f64,
    /// q and q̇ at the end of the sample.
    pub position_rad: f64,
    pub velocity_rad_per_s: f64,
    /// The F/T reading: the operator's force on the tool.
    pub human_force_n: f64,
}

/// The passivity controller of one drive: a Hannaford–Ryu passivity observer of the energy the
/// drive's loop (the inner loop with its delay, the observer's lag and the admittance together)
/// puts into the world beyond what the admittance's source gave it, and an energy-tank
/// controller that withdraws the loop's own damper when it has.
///
/// The observed energy, per sample, is the mechanism's balance solved for the external work,
/// −F_en Δx = τ Δq − τ̂_f Δq − ĝ Δq − Δ(½ M̂ q̇²) + F_h Δx, against the work the admittance's
/// source did, F_src Δx (with the tared weight a known potential, like ĝ):
///
/// ```text
/// E_n = min(E_{n−1} − [τ Δq − (τ̂_f + ĝ) Δq − Δ(½ M̂ q̇²) + (F_h + F_tare − F_src) J Δq], ½ M̂ q̇_n²)   (PO)
/// ```
///
/// E is what the source and the world gave the loop less what it gave the world, capped at the
/// kinetic energy the source may take back: dissipation is not banked as credit, so a second of
/// free motion (≈ 0.5 J of admittance damping) cannot hide a contact limit cycle (0.25 J a
/// second). Passive means E_n ≥ 0.
///
/// The controller (eq. PC). Below zero, the loop's sliding feedback is kept in the fraction
///
/// ```text
/// λ_n = clamp(1 + k_PC E_n, 0, 1),   τ = Y â − λ_n K_s s                        (PC)
/// ```
///
/// Hannaford and Ryu's own controller adds a damper α = −E / (T q̇²); through the loop's lag
/// (the actuation delay, the hold and the encoder difference: 4 ms, about 92° at the 64 Hz of a
/// stiff contact) that damper is no damper and fed the cycle it was meant to stop. What makes
/// the energy is the same kind of delayed damper, K_s s, so the controller takes it back
/// instead, as an energy tank does (Ferraguti, Preda, Secchi, Fantuzzi 2013).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DrivePassivity {
    /// E_n, J (negative: generated).
    pub energy_j: f64,
    previous_position_rad: f64,
    previous_velocity_rad_per_s: f64,
    /// F_src and F_tare of the sample under way, N (the unified law's of the previous step).
    source_force_n: f64,
    tared_force_n: f64,
    started: bool,
}

impl DrivePassivity {
    /// Eq. (PO) over the sample just ended. Returns E_n.
    pub fn observe(&mut self, model: &JointModel, transmission_m_per_rad: f64, s: &DriveSample) -> f64 {
        if !self.started {
            self.started = true;
            self.previous_position_rad = s.position_rad;
            self.previous_velocity_rad_per_s = s.velocity_rad_per_s;
            return self.energy_j;
        }
        let moved_rad = s.position_rad - self.previous_position_rad;
        let mean_velocity = 0.5 * (s.velocity_rad_per_s + self.previous_velocity_rad_per_s);
        // The tared payload moves with the tool: its mass, −F_tare / g, is the model's too.
        let payload_kg = (-self.tared_force_n / STANDARD_GRAVITY_M_PER_S2).max(0.0);
        let inertia = model.inertia_kg_m2 + payload_kg * transmission_m_per_rad * transmission_m_per_rad;
        let kinetic = |v: f64| 0.5 * inertia * v * v;
        let stored_j = kinetic(s.velocity_rad_per_s) - kinetic(self.previous_velocity_rad_per_s);
        let into_mechanism_j = s.acted_torque_nm * moved_rad
            - (model.friction_torque(mean_velocity) + model.gravity_torque_nm) * moved_rad
            - stored_j;
        let unasked_force_n = s.human_force_n + self.tared_force_n - self.source_force_n;
        let generated_j = into_mechanism_j + unasked_force_n * transmission_m_per_rad * moved_rad;
        self.energy_j = (self.energy_j - generated_j).min(kinetic(s.velocity_rad_per_s));
        self.previous_position_rad = s.position_rad;
        self.previous_velocity_rad_per_s = s.velocity_rad_per_s;
        self.energy_j
    }

    /// What the unified law asks for over the next sample: its source F_src = F_ta − F̂_en =
    /// (1 − Φ) K_h F_h + Φ F_d (eq. 9) and the weight the tare removes, N.
    pub fn record_source(&mut self, source_force_n: f64, tared_force_n: f64) {
        self.source_force_n = source_force_n;
        self.tared_force_n = tared_force_n;
    }

    /// Eq. (PC): λ, the fraction of the sliding feedback kept, 0 ..= 1, with `fade_per_j` = k_PC
    /// (0: off, λ = 1).
    pub fn feedback_kept(&self, fade_per_j: f64) -> f64 {
        (1.0 + fade_per_j * self.energy_j.min(0.0)).clamp(0.0, 1.0)
    }
}

/// The phase lead that keeps a drive's sliding feedback a damper on a stiff contact: the
/// measured joint speed the inner loop feeds back (eqs. 19-21) is replaced by
///
/// ```text
/// q̇_L,n = q̇_n + c_L (q̇_n − 2 q̇_{n−1} + q̇_{n−2})                                (PL)
/// ```
///
/// A speed fed back through the loop's lag (the encoder difference, ½ sample, and the torque
/// acting a sample later and held over it, 1½: 2 samples in all) stops being a damper above
/// the frequency the lag turns by 90°, 62 Hz at T = 2 ms; a 5 kg tool on a 1e6 N/m contact rings
/// at 70 Hz, so K_s s feeds it (the 64 Hz limit cycle). The second difference leads there:
/// D(θ) = 1 − 4 c_L sin²(θ/2) e^{−jθ}, at 70 Hz (θ = 0.88) with c_L = 1 a lead of 46° at 0.78 of
/// the gain, which puts the fed-back speed back inside ±90° of the tool's. At low frequencies
/// D → 1 (a constant or a steadily changing speed has no second difference): the tracking the
/// loop was tuned for is untouched. Above the contact it amplifies, 1 + 4 c_L at the Nyquist
/// frequency, which bounds c_L (1.5 rings at 121 Hz on the 1e6 N/m contact).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpeedLead {
    /// q̇_{n−1} and q̇_{n−2}, rad/s.
    previous_rad_per_s: [f64; 2],
    started: bool,
}

impl SpeedLead {
    /// Eq. (PL) for this sample's measured speed; `lead` = c_L (0: off, the speed as measured).
    pub fn led_speed(&mut self, lead: f64, speed_rad_per_s: f64) -> f64 {
        if !self.started {
            self.started = true;
            self.previous_rad_per_s = [speed_rad_per_s; 2];
        }
        let [one_back, two_back] = self.previous_rad_per_s;
        self.previous_rad_per_s = [speed_rad_per_s, one_back];
        speed_rad_per_s + lead * (speed_rad_per_s - 2.0 * one_back + two_back)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.002;

    /// A mass m driven by a force f(t, v); the port is f → v, the storage ½ m v².
    fn drive(mass_kg: f64, force: impl Fn(f64, f64) -> f64, samples: usize) -> PassivityObserver {
        let mut observer = PassivityObserver::default();
        let mut v = 0.0_f64;
        for k in 0..samples {
            let f = force(k as f64 * DT, v);
            // Over the sample the port moves at the mean of its speeds at either end.
            let v_new = v + DT * f / mass_kg;
            observer.update(f * 0.5 * (v + v_new), 0.5 * mass_kg * v_new * v_new, DT);
            v = v_new;
        }
        observer
    }

    #[test]
    fn a_damper_dissipates_and_generates_nothing() {
        // The port is the damper's: f = b v, pushed along at 0.1 m/s, storage 0.
        let mut observer = PassivityObserver::default();
        let (b, v) = (200.0, 0.1);
        for _ in 0..WINDOW_SAMPLES * 2 {
            observer.update(b * v * v, 0.0, DT);
        }
        // A full window of b v² T: 200 · 0.01 · 1 s = 2 J, in joules.
        assert!(
            (observer.dissipated_j() - 2.0).abs() < 1e-9,
            "{}",
            observer.dissipated_j()
        );
        assert_eq!(observer.generated_j(), 0.0);
    }

    #[test]
    fn a_negative_damper_generates_b_v_squared_per_second() {
        let mut observer = PassivityObserver::default();
        let (b, v) = (-50.0, 0.2);
        for _ in 0..WINDOW_SAMPLES {
            observer.update(b * v * v, 0.0, DT);
        }
        let expected = 50.0 * 0.04 * WINDOW_SAMPLES as f64 * DT;
        assert!(
            (observer.generated_j() - expected).abs() < 1e-9,
            "{}",
            observer.generated_j()
        );
    }

    #[test]
    fn a_mass_that_stores_and_gives_back_generates_nothing_once_its_storage_is_counted() {
        // Pushed forward, then braked to rest: all energy in comes back out through the port.
        let observer = drive(
            5.0,
            |t, _| {
                if t < 0.3 {
                    10.0
                } else if t < 0.6 {
                    -10.0
                } else {
                    0.0
                }
            },
            400,
        );
        assert!(observer.dissipated_j().abs() < 1e-9, "{}", observer.dissipated_j());
        assert_eq!(observer.generated_j(), 0.0);
    }

    #[test]
    fn an_energy_source_inside_the_port_shows_as_generated_energy() {
        // The storage gains energy that never came through the port: 1 J appears from inside.
        let mut observer = PassivityObserver::default();
        observer.update(0.0, 0.0, DT);
        observer.update(0.0, 1.0, DT);
        assert!((observer.generated_j() - 1.0).abs() < 1e-12);
        // …and slides out of the window a window later.
        for _ in 0..WINDOW_SAMPLES {
            observer.update(0.0, 1.0, DT);
        }
        assert_eq!(observer.generated_j(), 0.0);
    }

    /// A Z drive (the simulated gantry's nominal model, viscous friction only) moved by a
    /// torque `torque(k, v)` and the external force `external_n(k)` on the tool, integrated
    /// exactly as the observer counts (trapezoidal position, mean-speed friction); `source_n(k)`
    /// is what the admittance's source asks. Returns the observer and the last speed.
    fn drive_z(
        samples: usize,
        torque: impl Fn(usize, f64) -> f64,
        external_n: impl Fn(usize) -> f64,
        human_n: impl Fn(usize) -> f64,
        source_n: impl Fn(usize) -> f64,
    ) -> (DrivePassivity, JointModel, f64) {
        let model = JointModel {
            inertia_kg_m2: 0.0021,
            viscous_friction_nm_s_per_rad: 0.008,
            coulomb_friction_nm: 0.0,
            gravity_torque_nm: 0.981,
            coulomb_band_rad_per_s: 1.0,
        };
        let j = 0.02;
        let mut pc = DrivePassivity::default();
        let (mut q, mut v) = (0.0_f64, 0.0_f64);
        let sample = |k: usize, tau: f64, q: f64, v: f64| DriveSample {
            acted_torque_nm: tau,
            position_rad: q,
            velocity_rad_per_s: v,
            human_force_n: human_n(k),
        };
        pc.observe(&model, j, &sample(0, 0.0, q, v));
        for k in 0..samples {
            let tau = torque(k, v);
            let external_nm = j * (external_n(k) + human_n(k));
            // m (v' − v) / T = τ − ĝ − b (v + v') / 2 + τ_ext, solved for v'.
            let (m, b) = (model.inertia_kg_m2, model.viscous_friction_nm_s_per_rad);
            let v_new = (m * v / DT + tau - model.gravity_torque_nm - 0.5 * b * v + external_nm) / (m / DT + 0.5 * b);
            q += 0.5 * (v + v_new) * DT;
            v = v_new;
            pc.record_source(source_n(k), 0.0);
            pc.observe(&model, j, &sample(k, tau, q, v));
        }
        (pc, model, v)
    }

    #[test]
    fn a_drive_that_amplifies_the_operator_as_the_source_asks_generates_nothing() {
        // K_h = 3: the motor holds gravity and adds twice the hand force (the friction is left to
        // dissipate); the operator pushes the tool up and down (±2 N over a second), nothing
        // else touches it. The energy the source gave is in the tool's motion and the friction.
        let hand = |k: usize| 2.0 * (k as f64 * DT * std::f64::consts::TAU).sin();
        let mut lowest = f64::INFINITY;
        for samples in [100, 250, 400, 500] {
            let (pc, _, _) = drive_z(
                samples,
                |k, _| 0.981 + 0.02 * 2.0 * hand(k),
                |_| 0.0,
                hand,
                |k| 3.0 * hand(k),
            );
            lowest = lowest.min(pc.energy_j);
        }
        assert!(lowest >= -1e-12, "{lowest}");
        let passive = DrivePassivity {
            energy_j: lowest.min(0.0),
            ..DrivePassivity::default()
        };
        assert_eq!(passive.feedback_kept(1000.0), 1.0, "the whole feedback is kept");
    }

    #[test]
    fn a_drive_that_pushes_into_the_world_unasked_generates_and_its_feedback_fades_with_the_deficit() {
        // The world pushes back with 10 N; the motor drives the tool into it anyway, with no
        // source asking: it gives the world 10 N · Δx, which is what the observer finds.
        let push = |_: usize, v: f64| 0.981 + 0.008 * v + 0.02 * 10.0 + 0.002;
        let (pc, _, v) = drive_z(50, push, |_| -10.0, |_| 0.0, |_| 0.0);
        let travelled_m = 0.02 * v * 50.0 * DT * 0.5;
        assert!(pc.energy_j < -1e-5, "{}", pc.energy_j);
        assert!(
            (pc.energy_j + 10.0 * travelled_m).abs() < 0.1 * 10.0 * travelled_m,
            "{} J against 10 N over {travelled_m} m",
            pc.energy_j
        );
        // Eq. (PC): the fraction kept falls linearly with the deficit, to none at 1 / k_PC.
        let deficit = -pc.energy_j;
        assert!((pc.feedback_kept(0.5 / deficit) - 0.5).abs() < 1e-12);
        assert_eq!(pc.feedback_kept(2.0 / deficit), 0.0);
        assert_eq!(pc.feedback_kept(0.0), 1.0, "off");
    }

    #[test]
    fn the_speed_lead_passes_a_constant_or_steadily_changing_speed_unchanged() {
        let mut lead = SpeedLead::default();
        assert_eq!(lead.led_speed(1.0, 2.0), 2.0, "starts at rest on its first sample");
        assert_eq!(lead.led_speed(1.0, 2.0), 2.0);
        // A ramp, once two samples of it are in the history (before, the start reads as a step).
        let mut ramp = SpeedLead::default();
        for k in 0..6 {
            let v = 0.5 + 0.1 * k as f64;
            let led = ramp.led_speed(1.0, v);
            if k >= 2 {
                assert!((led - v).abs() < 1e-12, "sample {k}: {led} against {v}");
            }
        }
        let mut off = SpeedLead::default();
        for v in [0.0, 3.0, -1.0] {
            assert_eq!(off.led_speed(0.0, v), v);
        }
    }

    /// The in-phase part of a speed fed back through `lag_samples` of delay, against the speed:
    /// positive while the feedback −b q̇ is a damper. Over whole periods of a sinusoid.
    fn damping_share(lead: f64, frequency_hz: f64, lag_samples: usize) -> f64 {
        let omega_t = std::f64::consts::TAU * frequency_hz * DT;
        let mut speed_lead = SpeedLead::default();
        let led: Vec<f64> = (0..4000)
            .map(|n| speed_lead.led_speed(lead, (omega_t * n as f64).sin()))
            .collect();
        let (mut in_phase, mut power) = (0.0, 0.0);
        for n in 1000..4000 {
            let v = (omega_t * n as f64).sin();
            in_phase += led[n - lag_samples] * v;
            power += v * v;
        }
        in_phase / power
    }

    #[test]
    fn through_two_samples_of_lag_the_led_speed_is_a_damper_at_a_stiff_contacts_70_hz_and_the_measured_one_is_not() {
        // The loop's lag is 2 samples (the encoder difference and the held, delayed torque).
        let (measured, led) = (damping_share(0.0, 70.0, 2), damping_share(1.0, 70.0, 2));
        assert!(measured < 0.0, "the measured speed feeds the contact: {measured}");
        assert!(led > 0.3, "the led speed damps it: {led}");
        // Below the lag's 90° (62 Hz at 2 ms) both damp, the lead leaving slow motion alone.
        assert!(
            damping_share(0.0, 5.0, 2) > 0.9 && (damping_share(1.0, 5.0, 2) - damping_share(0.0, 5.0, 2)).abs() < 0.05
        );
    }
}
