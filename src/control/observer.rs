//! Generalized-momentum observer, eqs. (3)-(4), per joint of the gantry (M diagonal, C = 0).
//!
//! `r = K_r [p − p(0) − ∫ (τ + Cᵀq̇ − g − τ_f + r) dζ]`, `p = M q̇`, so that
//! `ṙ = K_r (τ_ext − r)`: the residual follows the true external torque through a first-order
//! lag of bandwidth K_r. Friction the model does not know appears in r as estimation error.

/// State of the observer of one joint.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MomentumObserver {
    /// p(0), the momentum when the observer started.
    pub initial_momentum: f64,
    /// ∫ (τ − g − τ_f + r) dζ.
    pub integral: f64,
    /// r, the estimated external torque.
    pub residual_nm: f64,
}

/// The model terms the observer integrates for one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointModel {
    pub inertia_kg_m2: f64,
    pub viscous_friction_nm_s_per_rad: f64,
    pub coulomb_friction_nm: f64,
    pub gravity_torque_nm: f64,
    /// Shaft speed over which the modelled Coulomb friction ramps linearly from 0 to its full
    /// level (see [`passive_coulomb_band_rad_per_s`]).
    pub coulomb_band_rad_per_s: f64,
}

/// Narrowest Coulomb band: below it encoder noise at standstill would chatter through the estimate.
pub const MIN_COULOMB_BAND_RAD_PER_S: f64 = 0.5;

/// The shaft speed over which the modelled Coulomb friction must ramp so that the observer's
/// friction compensation cannot inject energy, however small the true friction is.
///
/// Friction the model holds but the plant lacks shows up in r as a force along the motion, which
/// the admittance answers by moving faster: negative damping. Ramped linearly over a band q̇_b,
/// that negative damping is at most f̂_c / q̇_b at the shaft, i.e. f̂_c / (J² q̇_b) at the tool;
/// keeping it below the admittance's damping floor B_min keeps the loop passive (eq. 18 with the
/// estimation error included). The price: below q̇_b only part of the known friction is
/// compensated, and the operator feels the rest.
pub fn passive_coulomb_band_rad_per_s(
    coulomb_friction_nm: f64,
    transmission_m_per_rad: f64,
    damping_floor_ns_per_m: f64,
) -> f64 {
    let shaft_damping_floor = damping_floor_ns_per_m * transmission_m_per_rad * transmission_m_per_rad;
    (coulomb_friction_nm / shaft_damping_floor).max(MIN_COULOMB_BAND_RAD_PER_S)
}

impl JointModel {
    /// τ_f(q̇), the friction the model knows about: viscous, plus Coulomb ramped over the band.
    pub fn friction_torque(&self, velocity_rad_per_s: f64) -> f64 {
        let ramp = (velocity_rad_per_s / self.coulomb_band_rad_per_s).clamp(-1.0, 1.0);
        self.viscous_friction_nm_s_per_rad * velocity_rad_per_s + self.coulomb_friction_nm * ramp
    }
}

impl MomentumObserver {
    /// Starts the observer at the current momentum with a zero estimate.
    pub fn start(model: &JointModel, velocity_rad_per_s: f64) -> Self {
        Self {
            initial_momentum: model.inertia_kg_m2 * velocity_rad_per_s,
            integral: 0.0,
            residual_nm: 0.0,
        }
    }

    /// Eq. (3) over one sample; `commanded_torque_nm` is the τ the drive was told to apply over
    /// that sample. Returns r.
    pub fn update(
        &mut self,
        model: &JointModel,
        bandwidth_per_s: f64,
        velocity_rad_per_s: f64,
        commanded_torque_nm: f64,
        dt_s: f64,
    ) -> f64 {
        let momentum = model.inertia_kg_m2 * velocity_rad_per_s;
        self.integral += dt_s
            * (commanded_torque_nm - model.gravity_torque_nm - model.friction_torque(velocity_rad_per_s)
                + self.residual_nm);
        self.residual_nm = bandwidth_per_s * (momentum - self.initial_momentum - self.integral);
        self.residual_nm
    }
}

/// F̂_ext = J⁻ᵀ r for a joint with transmission `J` (x = J q).
pub fn external_force_estimate(residual_nm: f64, transmission_m_per_rad: f64) -> f64 {
    residual_nm / transmission_m_per_rad
}

/// Eq. (4): `F̂_en = F̂_ext − F_h`. With the lag option, `human_force_n` is F_h after
/// [`lag_like_the_observer`].
pub fn environment_force_estimate(external_force_n: f64, human_force_n: f64) -> f64 {
    external_force_n - human_force_n
}

/// One sample of F_h through the observer's own first-order lag (bandwidth K_r), so that the
/// subtraction of eq. (4) compares two signals that lag alike. `smoothing` is 1 − e^(−K_r T)
/// ([`crate::common::low_pass::SmoothingFactor`]).
pub fn lag_like_the_observer(lagged_n: f64, human_force_n: f64, smoothing: f64) -> f64 {
    lagged_n + (human_force_n - lagged_n) * smoothing
}

#[cfg(test)]
mod tests {
    use super::*;

    const MODEL: JointModel = JointModel {
        inertia_kg_m2: 0.0021,
        viscous_friction_nm_s_per_rad: 0.008,
        coulomb_friction_nm: 0.0,
        gravity_torque_nm: 0.981,
        coulomb_band_rad_per_s: MIN_COULOMB_BAND_RAD_PER_S,
    };

    #[test]
    fn the_observer_converges_to_a_constant_external_torque_with_time_constant_one_over_k_r() {
        let (k_r, dt) = (31.4, 0.0005);
        let tau_ext = 0.4;
        let (mut q_dot, tau) = (0.0_f64, 1.2);
        let mut observer = MomentumObserver::start(&MODEL, q_dot);
        let mut at_time_constant = None;
        let steps = (5.0 / k_r / dt) as usize;
        for k in 1..=steps {
            let accel = (tau + tau_ext - MODEL.gravity_torque_nm - MODEL.friction_torque(q_dot)) / MODEL.inertia_kg_m2;
            q_dot += accel * dt;
            let r = observer.update(&MODEL, k_r, q_dot, tau, dt);
            if at_time_constant.is_none() && (k as f64) * dt >= 1.0 / k_r {
                at_time_constant = Some(r);
            }
        }
        let r_tau = at_time_constant.unwrap();
        assert!(
            (r_tau / tau_ext - (1.0 - (-1.0_f64).exp())).abs() < 0.02,
            "r(1/K_r)/τ_ext = {}",
            r_tau / tau_ext
        );
        assert!((observer.residual_nm - tau_ext).abs() / tau_ext < 0.01);
    }

    #[test]
    fn the_coulomb_band_keeps_the_compensations_negative_damping_below_the_damping_floor() {
        let (coulomb, j, floor) = (0.12, 0.02, 18.0);
        let band = passive_coulomb_band_rad_per_s(coulomb, j, floor);
        let model = JointModel {
            coulomb_friction_nm: coulomb,
            viscous_friction_nm_s_per_rad: 0.0,
            coulomb_band_rad_per_s: band,
            ..MODEL
        };
        // The steepest slope of τ_f, reflected to the tool, is the floor and no more.
        let slope_at_tool = model.friction_torque(1e-6) / 1e-6 / (j * j);
        assert!((slope_at_tool - floor).abs() < 1e-6 * floor, "{slope_at_tool}");
        assert_eq!(
            model.friction_torque(10.0 * band),
            coulomb,
            "full level beyond the band"
        );
    }

    #[test]
    fn the_lagged_human_force_follows_a_step_with_time_constant_one_over_k_r() {
        let (k_r, dt) = (31.4_f64, 0.002);
        let mut lagged = 0.0;
        let mut smoothing = crate::common::low_pass::SmoothingFactor::default();
        for _ in 0..((1.0 / k_r / dt).round() as usize) {
            lagged = lag_like_the_observer(lagged, 10.0, smoothing.of(k_r * dt));
        }
        assert!((lagged / 10.0 - (1.0 - (-1.0_f64).exp())).abs() < 0.03, "{lagged}");
    }

    #[test]
    fn environment_force_is_external_minus_human() {
        assert_eq!(environment_force_estimate(37.0, -18.5), 55.5);
        assert_eq!(external_force_estimate(0.74, 0.02), 37.0);
    }
}
