//! The force-position baseline of the paper's Exp1, per axis, in Cartesian units.
//!
//! AgM: force control, `F = K_h F_h − B_f ẋ` (the operator's amplified force with damping
//! injection, so hand and robot are stable together). AutM: a PD position controller around the
//! latched x(t_s) with a chosen closed-loop bandwidth (20 Hz in the paper). During the transition
//! the force command fades out while the position command fades in: `F = (1 − Φ) F_force + Φ F_pos`.
//! Gravity is fed forward from the nominal model in both modes.
//!
//! The VAC baseline of Exp2 is not here: it is the unified law with its transition and stiffness
//! terms removed over the velocity-mode inner loop (see `ControllerKind::Vac`).

/// AgM force command, N.
pub fn force_control(human_force_gain: f64, human_force_n: f64, damping_ns_per_m: f64, velocity_m_per_s: f64) -> f64 {
    human_force_gain * human_force_n - damping_ns_per_m * velocity_m_per_s
}

/// PD gains (N/m, N·s/m) that give a moving mass `mass_kg` a closed-loop natural frequency of
/// `bandwidth_hz` and damping ratio `damping_ratio`.
pub fn position_gains(mass_kg: f64, bandwidth_hz: f64, damping_ratio: f64) -> (f64, f64) {
    let omega = 2.0 * std::f64::consts::PI * bandwidth_hz;
    (mass_kg * omega * omega, 2.0 * damping_ratio * mass_kg * omega)
}

/// AutM position command, N.
pub fn position_control(gains: (f64, f64), target_m: f64, position_m: f64, velocity_m_per_s: f64) -> f64 {
    gains.0 * (target_m - position_m) - gains.1 * velocity_m_per_s
}

/// The blend over the transition: the force command ramps out while the position command ramps in.
pub fn blended_command(phi: f64, force_command_n: f64, position_command_n: f64) -> f64 {
    (1.0 - phi) * force_command_n + phi * position_command_n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twenty_hertz_gains_for_a_25_kg_carriage() {
        let (kp, kd) = position_gains(25.0, 20.0, 0.7);
        let omega = 2.0 * std::f64::consts::PI * 20.0;
        assert!((kp / 25.0 - omega * omega).abs() < 1e-6);
        assert!((kd - 2.0 * 0.7 * 25.0 * omega).abs() < 1e-9);
    }

    #[test]
    fn the_blend_hands_over_from_force_to_position() {
        assert_eq!(blended_command(0.0, 3.0, 7.0), 3.0);
        assert_eq!(blended_command(1.0, 3.0, 7.0), 7.0);
        assert_eq!(blended_command(0.5, 3.0, 7.0), 5.0);
        assert_eq!(force_control(2.0, 5.0, 100.0, 0.01), 9.0);
        assert!((position_control((1000.0, 10.0), 0.1, 0.099, 0.01) - (1.0 - 0.1)).abs() < 1e-9);
    }
}
