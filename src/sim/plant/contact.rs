//! The platform below the tool: Hunt–Crossley normal force and Coulomb sliding friction.

use super::params::PlatformParams;

/// Normal force (N, pushing the tool up, ≥ 0) for a tool tip at height `z_m` moving at `vz_m_per_s`:
/// `F_n = k δ (1 + 1.5 c δ̇)` with penetration δ = z_p − z, clamped so the surface never pulls.
pub fn hunt_crossley_normal_force(platform: &PlatformParams, x_m: f64, y_m: f64, z_m: f64, vz_m_per_s: f64) -> f64 {
    if !platform.present || !is_over_platform(platform, x_m, y_m) {
        return 0.0;
    }
    let penetration = platform.height_m - z_m;
    if penetration <= 0.0 {
        return 0.0;
    }
    let penetration_rate = -vz_m_per_s;
    (platform.stiffness_n_per_m * penetration * (1.0 + 1.5 * platform.damping_s_per_m * penetration_rate)).max(0.0)
}

/// True when (x, y) lies above the platform's top surface.
pub fn is_over_platform(platform: &PlatformParams, x_m: f64, y_m: f64) -> bool {
    (x_m - platform.center_m[0]).abs() <= 0.5 * platform.size_m[0]
        && (y_m - platform.center_m[1]).abs() <= 0.5 * platform.size_m[1]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn platform() -> PlatformParams {
        crate::sim::plant::PlantParams::default().platform
    }

    #[test]
    fn the_platform_pushes_only_when_penetrated_and_never_pulls() {
        let p = platform();
        assert_eq!(hunt_crossley_normal_force(&p, 0.4, 0.3, p.height_m + 1e-3, 0.0), 0.0);
        let f = hunt_crossley_normal_force(&p, 0.4, 0.3, p.height_m - 1e-3, 0.0);
        assert!((f - p.stiffness_n_per_m * 1e-3).abs() < 1e-9);
        assert_eq!(hunt_crossley_normal_force(&p, 0.4, 0.3, p.height_m - 1e-3, 1000.0), 0.0);
        assert_eq!(
            hunt_crossley_normal_force(&p, 0.0, 0.3, p.height_m - 1e-3, 0.0),
            0.0,
            "off the platform"
        );
    }
}
