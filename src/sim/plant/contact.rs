//! The platform below the tool: Hunt–Crossley normal force and Coulomb sliding friction.

use super::params::PlatformParams;

/// The platform's push on the tool at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlatformContact {
    /// Normal force, N, pushing the tool up (≥ 0).
    pub normal_n: f64,
    /// The tool tip is in the platform (δ > 0 over its surface): the contact law's k, c and μ
    /// took part in this force, even where it came out 0. Before the first such state a run
    /// does not depend on them ([`crate::eval::shared_approach`]).
    pub penetrating: bool,
}

/// The Hunt–Crossley contact for a tool tip at height `z_m` moving at `vz_m_per_s`:
/// `F_n = k δ (1 + 1.5 c δ̇)` with penetration δ = z_p − z, clamped so the surface never pulls.
#[inline]
pub fn hunt_crossley_contact(
    platform: &PlatformParams,
    x_m: f64,
    y_m: f64,
    z_m: f64,
    vz_m_per_s: f64,
) -> PlatformContact {
    let penetration = platform.height_m - z_m;
    if !platform.present || penetration <= 0.0 || !is_over_platform(platform, x_m, y_m) {
        return PlatformContact {
            normal_n: 0.0,
            penetrating: false,
        };
    }
    let penetration_rate = -vz_m_per_s;
    PlatformContact {
        normal_n: (platform.stiffness_n_per_m
            * penetration
            * (1.0 + 1.5 * platform.damping_s_per_m * penetration_rate))
            .max(0.0),
        penetrating: true,
    }
}

/// The normal force of [`hunt_crossley_contact`], N.
pub fn hunt_crossley_normal_force(platform: &PlatformParams, x_m: f64, y_m: f64, z_m: f64, vz_m_per_s: f64) -> f64 {
    hunt_crossley_contact(platform, x_m, y_m, z_m, vz_m_per_s).normal_n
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
