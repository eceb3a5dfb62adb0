//! Outer loop: the unified variable admittance/impedance of eqs. (7) and (9)-(12), per axis.
//!
//! With ẋ_d = ẍ_d = 0 (eq. 13) the target dynamics are, per axis,
//! `M_d ẍ_m + B̂_d ẋ_m + Φ K_d (x_m − x_d) = F_ta`: an admittance driven by the amplified human
//! force in AgM (Φ = 0) and an impedance around the latched x_d in AutM (Φ = 1).

/// Eq. (9): the modified target force `F_ta = (1 − Φ) K_h F_h + Φ F_d + F̂_en`.
pub fn modified_target_force(
    phi: f64,
    human_force_gain: f64,
    human_force_n: f64,
    desired_force_n: f64,
    environment_force_n: f64,
) -> f64 {
    (1.0 - phi) * human_force_gain * human_force_n + phi * desired_force_n + environment_force_n
}

/// The gains of eq. (10) for one axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DampingLaw {
    pub base_ns_per_m: f64,
    pub min_ns_per_m: f64,
    pub alpha_human_per_n: f64,
    pub alpha_environment_per_n: f64,
    pub alpha_transition_per_n: f64,
}

/// Eq. (10): `B̂_d = B_0 [1 − α_h |F_h| + α_en |F̂_en| − Φ α_t |F_d + F̂_en|]`, floored at B_min so
/// it stays positive (the paper's empirical minimum).
pub fn variable_damping(
    law: &DampingLaw,
    phi: f64,
    human_force_n: f64,
    environment_force_n: f64,
    desired_force_n: f64,
) -> f64 {
    let human = law.alpha_human_per_n * human_force_n.abs();
    let environment = law.alpha_environment_per_n * environment_force_n.abs();
    let transition = phi * law.alpha_transition_per_n * (desired_force_n + environment_force_n).abs();
    (law.base_ns_per_m * (1.0 - human + environment - transition)).max(law.min_ns_per_m)
}

/// The motion command x_m, ẋ_m, ẍ_m of one axis, integrated by eqs. (11)-(12).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotionCommand {
    pub position_m: f64,
    pub velocity_m_per_s: f64,
    pub acceleration_m_per_s2: f64,
}

/// The desired motion x_d, ẋ_d, ẍ_d of one axis (eq. 13 makes the derivatives zero).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DesiredMotion {
    pub position_m: f64,
    pub velocity_m_per_s: f64,
    pub acceleration_m_per_s2: f64,
}

/// The impedance of one axis during one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetImpedance {
    pub inertia_kg: f64,
    pub damping_ns_per_m: f64,
    pub stiffness_n_per_m: f64,
}

/// Eq. (7), the unified admittance/impedance as a residual that the motion command makes zero:
/// `M_d (Φ ẍ_d − ẍ_m) + B̂_d (Φ ẋ_d − ẋ_m) + Φ K_d (x_d − x_m) + F_ta`.
pub fn unified_impedance_residual(
    z: &TargetImpedance,
    phi: f64,
    desired: &DesiredMotion,
    command: &MotionCommand,
    target_force_n: f64,
) -> f64 {
    z.inertia_kg * (phi * desired.acceleration_m_per_s2 - command.acceleration_m_per_s2)
        + z.damping_ns_per_m * (phi * desired.velocity_m_per_s - command.velocity_m_per_s)
        + phi * z.stiffness_n_per_m * (desired.position_m - command.position_m)
        + target_force_n
}

/// Eq. (11), eq. (7) solved for the commanded acceleration for a given ẋ_m:
/// `ẍ_m = Φ ẍ_d + M_d⁻¹ [B̂_d (Φ ẋ_d − ẋ_m) + Φ K_d (x_d − x_m) + F_ta]`.
pub fn commanded_acceleration(
    z: &TargetImpedance,
    phi: f64,
    desired: &DesiredMotion,
    position_m: f64,
    velocity_m_per_s: f64,
    target_force_n: f64,
) -> f64 {
    phi * desired.acceleration_m_per_s2
        + (z.damping_ns_per_m * (phi * desired.velocity_m_per_s - velocity_m_per_s)
            + phi * z.stiffness_n_per_m * (desired.position_m - position_m)
            + target_force_n)
            / z.inertia_kg
}

/// Eqs. (11)-(12) over one sample. The damping term is taken at the end of the sample
/// (implicit in ẋ_m), which keeps the update stable for any B̂_d·dt/M_d; x_m then integrates
/// the new ẋ_m.
pub fn integrate_motion_command(
    command: &MotionCommand,
    z: &TargetImpedance,
    phi: f64,
    desired: &DesiredMotion,
    target_force_n: f64,
    dt_s: f64,
) -> MotionCommand {
    let explicit = commanded_acceleration(z, phi, desired, command.position_m, 0.0, target_force_n);
    let velocity = (command.velocity_m_per_s + dt_s * explicit) / (1.0 + dt_s * z.damping_ns_per_m / z.inertia_kg);
    MotionCommand {
        position_m: command.position_m + dt_s * velocity,
        velocity_m_per_s: velocity,
        acceleration_m_per_s2: (velocity - command.velocity_m_per_s) / dt_s,
    }
}

/// Eq. (15): the storage function of the unified admittance/impedance, V_s = ½ M_d ẋ_m² +
/// ½ Φ K_d e² with e = x_d − x_m. The spring term is weighted by Φ, as far as eq. (7) has switched
/// the spring in, so V_s is the energy the admittance actually holds: eq. (15) as printed counts
/// the full K_d and moves the difference into eq. (17)'s W as (1 − Φ) K_d e ẋ_m; here it shows
/// instead as the ½ Φ̇ K_d e² that a spring switched in while stretched stores from nowhere.
pub fn storage_function(z: &TargetImpedance, phi: f64, command: &MotionCommand, desired_position_m: f64) -> f64 {
    let e = desired_position_m - command.position_m;
    0.5 * z.inertia_kg * command.velocity_m_per_s.powi(2) + 0.5 * phi * z.stiffness_n_per_m * e * e
}

/// The stopping extension: the command integrated by eqs. (11)-(12) with |ẋ_m| held within
/// `speed_cap_m_per_s` (x_m integrates the capped speed). A cap only takes kinetic energy out, so
/// it keeps the mapping passive.
pub fn cap_command_speed(
    before: &MotionCommand,
    integrated: MotionCommand,
    speed_cap_m_per_s: f64,
    dt_s: f64,
) -> MotionCommand {
    if integrated.velocity_m_per_s.abs() <= speed_cap_m_per_s {
        return integrated;
    }
    let velocity = integrated.velocity_m_per_s.clamp(-speed_cap_m_per_s, speed_cap_m_per_s);
    MotionCommand {
        position_m: before.position_m + dt_s * velocity,
        velocity_m_per_s: velocity,
        acceleration_m_per_s2: (velocity - before.velocity_m_per_s) / dt_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn impedance(inertia_kg: f64, damping_ns_per_m: f64, stiffness_n_per_m: f64) -> TargetImpedance {
        TargetImpedance {
            inertia_kg,
            damping_ns_per_m,
            stiffness_n_per_m,
        }
    }

    #[test]
    fn the_integrated_motion_command_satisfies_eq_7_at_the_end_of_each_sample() {
        let z = impedance(5.0, 200.0, 10.0);
        let desired = DesiredMotion {
            position_m: 0.1,
            ..DesiredMotion::default()
        };
        let mut c = MotionCommand::default();
        for (phi, force) in [(0.0, -20.0), (0.4, 5.0), (1.0, 12.0)] {
            let next = integrate_motion_command(&c, &z, phi, &desired, force, 0.002);
            // The damping acts on the new ẋ_m, the stiffness on the old x_m (the scheme's split).
            let at = MotionCommand {
                position_m: c.position_m,
                ..next
            };
            let residual = unified_impedance_residual(&z, phi, &desired, &at, force);
            assert!(residual.abs() < 1e-9, "Φ = {phi}: residual {residual} N");
            c = next;
        }
    }

    const PAPER_Z: DampingLaw = DampingLaw {
        base_ns_per_m: 200.0,
        min_ns_per_m: 20.0,
        alpha_human_per_n: 0.01,
        alpha_environment_per_n: 0.09,
        alpha_transition_per_n: 0.02,
    };

    #[test]
    fn target_force_is_the_amplified_human_force_in_agm_and_the_desired_force_in_autm() {
        assert_eq!(modified_target_force(0.0, 3.0, -18.5, -55.5, 55.5), 0.0);
        assert_eq!(modified_target_force(1.0, 3.0, 0.0, -55.5, 50.0), -5.5);
        assert!((modified_target_force(0.5, 2.0, 10.0, 4.0, 1.0) - (10.0 + 2.0 + 1.0)).abs() < 1e-12);
    }

    #[test]
    fn damping_follows_eq_10_by_hand() {
        // 200 [1 - 0.01·18.5 + 0.09·55 - 0.5·0.02·|−55.5 + 55|] = 200 · (1 − 0.185 + 4.95 − 0.005)
        let b = variable_damping(&PAPER_Z, 0.5, -18.5, 55.0, -55.5);
        assert!((b - 200.0 * (1.0 - 0.185 + 4.95 - 0.005)).abs() < 1e-9, "{b}");
    }

    #[test]
    fn damping_never_falls_below_its_floor() {
        let b = variable_damping(&PAPER_Z, 0.0, -500.0, 0.0, 0.0);
        assert_eq!(b, 20.0);
    }

    #[test]
    fn the_transition_term_only_acts_once_phi_rises() {
        let agm = variable_damping(&PAPER_Z, 0.0, 0.0, 40.0, -55.5);
        let autm = variable_damping(&PAPER_Z, 1.0, 0.0, 40.0, -55.5);
        assert!((agm - autm - 200.0 * 0.02 * 15.5).abs() < 1e-9);
    }

    #[test]
    fn agm_admittance_reaches_the_speed_force_over_damping() {
        let z = impedance(5.0, 200.0, 10.0);
        let mut command = MotionCommand::default();
        for _ in 0..2000 {
            command = integrate_motion_command(&command, &z, 0.0, &DesiredMotion::default(), 10.0, 0.002);
        }
        assert!((command.velocity_m_per_s - 10.0 / 200.0).abs() < 1e-9);
    }

    #[test]
    fn autm_impedance_settles_at_the_force_over_stiffness() {
        let z = impedance(45.0, 180.0, 50.0);
        let desired = DesiredMotion {
            position_m: 0.1,
            ..DesiredMotion::default()
        };
        let mut command = MotionCommand {
            position_m: 0.1,
            ..Default::default()
        };
        for _ in 0..100_000 {
            command = integrate_motion_command(&command, &z, 1.0, &desired, 5.0, 0.002);
        }
        assert!(
            (command.position_m - (0.1 + 5.0 / 50.0)).abs() < 1e-6,
            "{}",
            command.position_m
        );
    }
}
