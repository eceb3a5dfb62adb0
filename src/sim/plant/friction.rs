//! LuGre friction of one carriage (Canudas de Wit, Olsson, Åström, Lischinsky, IEEE TAC 40(3),
//! 1995): the contact is a bristle of deflection z that a tangential force bends elastically
//! before it slips, so a carriage at rest moves a small, partly recoverable distance under a force
//! below break-away (pre-sliding), breaks away near F_s and then slides on the Stribeck curve.
//!
//! ```text
//! ż   = v − σ0 |v| z / g(v)
//! g(v) = F_c + (F_s − F_c) exp(−(v / v_s)²)          (+ extra Coulomb load, see below)
//! F_f = σ0 z + σ1(v) ż + σ2 v,   σ1(v) = σ1 exp(−(v / v_d)²)
//! ```
//!
//! σ1 is faded out at speed because a constant σ1 makes the model non-passive for some parameter
//! sets (Olsson et al. 1998); the bristle damping is only meant to damp the pre-sliding spring
//! mode. Its fade speed v_d must lie above the speeds of that mode (≈ ω F_s / σ0, centimetres per
//! second on a gantry axis), or a suddenly loaded carriage rings undamped: it is its own
//! parameter, not the Stribeck speed.
//!
//! Extra Coulomb loads that act on the same carriage (the tool's friction on the platform,
//! μ·F_n, and the brake's holding force) are added to both F_c and F_s, i.e. to g(v) without a
//! Stribeck bump of their own: the steady-state friction rises by exactly their value, and the
//! model stays defined for F_c = F_s = 0.
//!
//! Integration: at a fixed speed over one step h the z equation is linear,
//! ż = v − (σ0 |v| / g) z, so z relaxes exponentially toward its steady state z_ss = sgn(v) g / σ0
//! with rate a = σ0 |v| h / g per step. Explicit Euler is stable only for a < 2 (and monotone for
//! a < 1), which fails at speed on a carriage with little friction (σ0 = 1e6 N/m, h = 0.1 ms,
//! v = 0.25 m/s, g = 0.5 N gives a = 50); the exact update
//! z₁ = z_ss + (z₀ − z_ss) e^(−a) is stable for every a and reduces to z₀ + v h for small a.

/// LuGre parameters of one axis, at the carriage (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LugreParams {
    /// Coulomb (sliding) friction F_c ≥ 0.
    pub coulomb_n: f64,
    /// Static (break-away) friction F_s ≥ F_c.
    pub static_n: f64,
    /// Stribeck speed v_s > 0: below it friction rises from F_c toward F_s.
    pub stribeck_speed_m_per_s: f64,
    /// Bristle stiffness σ0 > 0: the pre-sliding spring.
    pub bristle_stiffness_n_per_m: f64,
    /// Bristle damping σ1 ≥ 0 at zero speed.
    pub bristle_damping_ns_per_m: f64,
    /// Speed v_d > 0 above which the bristle damping fades out.
    pub damping_fade_speed_m_per_s: f64,
    /// Viscous friction σ2 ≥ 0.
    pub viscous_ns_per_m: f64,
}

/// The outcome of one integration step of the friction of one axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrictionStep {
    /// Bristle deflection z at the end of the step.
    pub bristle_m: f64,
    /// Friction from the bristles, σ0 z + σ1(v) ż: the part of the friction that the Coulomb
    /// levels (the carriage's own, the platform's and the brake's) share.
    pub dry_n: f64,
    /// The whole friction force F_f = σ0 z + σ1(v) ż + σ2 v, resisting the motion (the carriage
    /// feels −F_f).
    pub total_n: f64,
}

impl LugreParams {
    /// Fraction of F_s − F_c still present at speed `v` (the Stribeck curve's shape, 1 at rest).
    fn stribeck_weight(&self, velocity_m_per_s: f64) -> f64 {
        let ratio = velocity_m_per_s / self.stribeck_speed_m_per_s;
        (-ratio * ratio).exp()
    }

    /// g(v) with `extra_coulomb_n` added: the dry friction a carriage sliding steadily at `v` feels.
    pub fn sliding_level_n(&self, velocity_m_per_s: f64, extra_coulomb_n: f64) -> f64 {
        self.coulomb_n + extra_coulomb_n + (self.static_n - self.coulomb_n) * self.stribeck_weight(velocity_m_per_s)
    }

    /// The steady-state friction at constant speed `v`: g(v) sgn(v) + σ2 v.
    pub fn steady_state_n(&self, velocity_m_per_s: f64, extra_coulomb_n: f64) -> f64 {
        let sign = if velocity_m_per_s == 0.0 {
            0.0
        } else {
            velocity_m_per_s.signum()
        };
        self.sliding_level_n(velocity_m_per_s, extra_coulomb_n) * sign + self.viscous_ns_per_m * velocity_m_per_s
    }

    /// Advances the bristle deflection `bristle_m` over `step_s` at the carriage speed
    /// `velocity_m_per_s` (held constant over the step) and returns the friction over the step.
    /// `extra_coulomb_n` ≥ 0 is added to F_c and F_s (platform friction, brake).
    pub fn step(&self, bristle_m: f64, velocity_m_per_s: f64, extra_coulomb_n: f64, step_s: f64) -> FrictionStep {
        LugreStepper::new(self, step_s)
            .step(bristle_m, velocity_m_per_s, extra_coulomb_n)
            .0
    }
}

/// [`LugreParams::step`] for one fixed step length, with the constants it needs (reciprocals,
/// σ0 h, whether there is a Stribeck bump at all) worked out once: the plant builds one per axis
/// and control sample and runs its sub-steps through it. The same arithmetic as the exact bristle
/// update above, up to the rounding of a product by a reciprocal instead of a quotient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LugreStepper {
    coulomb_n: f64,
    /// F_s − F_c; at 0 the Stribeck curve is flat and its exponential is skipped.
    stribeck_rise_n: f64,
    inverse_stribeck_speed_s_per_m: f64,
    bristle_stiffness_n_per_m: f64,
    inverse_bristle_stiffness_m_per_n: f64,
    /// σ0 h.
    stiffness_step_n_s_per_m: f64,
    bristle_damping_ns_per_m: f64,
    inverse_fade_speed_s_per_m: f64,
    viscous_ns_per_m: f64,
    inverse_step_per_s: f64,
}

impl LugreStepper {
    pub fn new(p: &LugreParams, step_s: f64) -> Self {
        Self {
            coulomb_n: p.coulomb_n,
            stribeck_rise_n: p.static_n - p.coulomb_n,
            inverse_stribeck_speed_s_per_m: 1.0 / p.stribeck_speed_m_per_s,
            bristle_stiffness_n_per_m: p.bristle_stiffness_n_per_m,
            inverse_bristle_stiffness_m_per_n: 1.0 / p.bristle_stiffness_n_per_m,
            stiffness_step_n_s_per_m: p.bristle_stiffness_n_per_m * step_s,
            bristle_damping_ns_per_m: p.bristle_damping_ns_per_m,
            inverse_fade_speed_s_per_m: 1.0 / p.damping_fade_speed_m_per_s,
            viscous_ns_per_m: p.viscous_ns_per_m,
            inverse_step_per_s: 1.0 / step_s,
        }
    }

    /// g(v) with `extra_coulomb_n` added, as [`LugreParams::sliding_level_n`].
    #[inline]
    pub fn sliding_level_n(&self, velocity_m_per_s: f64, extra_coulomb_n: f64) -> f64 {
        let dry = self.coulomb_n + extra_coulomb_n;
        if self.stribeck_rise_n == 0.0 {
            return dry;
        }
        let ratio = velocity_m_per_s * self.inverse_stribeck_speed_s_per_m;
        let q = ratio * ratio;
        // Sliding well above the Stribeck speed, e^(−q) < 4.3e-18: with F_s − F_c below 8 g the
        // bump is under half a unit in the last place of g, so the sum is g to the bit and the
        // exponential need not be taken.
        if q > STRIBECK_NEGLIGIBLE_ABOVE && self.stribeck_rise_n < 8.0 * dry {
            return dry;
        }
        dry + self.stribeck_rise_n * exp_neg(q)
    }

    /// Whether g(v) is the same at every speed (F_s = F_c, no Stribeck bump): then a caller with
    /// a fixed extra load can work out g and 1/g once for many steps.
    pub fn is_flat(&self) -> bool {
        self.stribeck_rise_n == 0.0
    }

    /// One step from `bristle_m` at `velocity_m_per_s`; also returns the sliding level g(v) it
    /// used, so a caller that shares the dry friction out need not work it out again.
    #[inline]
    pub fn step(&self, bristle_m: f64, velocity_m_per_s: f64, extra_coulomb_n: f64) -> (FrictionStep, f64) {
        let level = self.sliding_level_n(velocity_m_per_s, extra_coulomb_n);
        (
            self.step_at_level(bristle_m, velocity_m_per_s, level, 1.0 / level),
            level,
        )
    }

    /// One step with the sliding level g(v) = `level_n` (and its reciprocal) already known.
    #[inline]
    pub fn step_at_level(
        &self,
        bristle_m: f64,
        velocity_m_per_s: f64,
        level_n: f64,
        inverse_level_per_n: f64,
    ) -> FrictionStep {
        let (next, _) = self.bristle_after_step(bristle_m, velocity_m_per_s, level_n, inverse_level_per_n);
        let rate_m_per_s = (next - bristle_m) * self.inverse_step_per_s;
        let dry = self.bristle_stiffness_n_per_m * next + self.bristle_damping_at(velocity_m_per_s) * rate_m_per_s;
        FrictionStep {
            bristle_m: next,
            dry_n: dry,
            total_n: dry + self.viscous_ns_per_m * velocity_m_per_s,
        }
    }

    /// The bristle deflection after one step at the constant speed `velocity_m_per_s`, exactly,
    /// z₁ = z₀ + (z_ss − z₀)(1 − e^(−a)) (see the module documentation), and its rate at the
    /// step's end, ż₁ = (z_ss − z₁) a / h: the model's ż = v − σ0 |v| z₁ / g at that speed,
    /// which stays bounded (by |z_ss − z₀| / (e h)) however fast the bristles relax.
    #[inline]
    pub fn bristle_after_step(
        &self,
        bristle_m: f64,
        velocity_m_per_s: f64,
        level_n: f64,
        inverse_level_per_n: f64,
    ) -> (f64, f64) {
        // Without any dry friction the bristle carries no force and relaxes at once.
        if level_n <= 0.0 {
            return (0.0, 0.0);
        }
        let rate = self.stiffness_step_n_s_per_m * velocity_m_per_s.abs() * inverse_level_per_n;
        let steady = velocity_m_per_s.signum() * level_n * self.inverse_bristle_stiffness_m_per_n;
        let relaxed = one_minus_exp_neg(rate);
        let next = bristle_m + (steady - bristle_m) * relaxed;
        // Fully relaxed (a above ≈ 37, or infinite on a vanishing level), the rate a e^(−a) is
        // under rounding: 0, rather than the 0 · ∞ of the formula.
        let rate_m_per_s = if relaxed == 1.0 {
            0.0
        } else {
            (steady - next) * rate * self.inverse_step_per_s
        };
        (next, rate_m_per_s)
    }

    /// The friction at one instant, from the bristle deflection z, its rate ż and the speed v
    /// there: F_f = σ0 z + σ1(v) ż + σ2 v.
    #[inline]
    pub fn force_at(&self, bristle_m: f64, bristle_rate_m_per_s: f64, velocity_m_per_s: f64) -> FrictionForce {
        let dry = self.bristle_stiffness_n_per_m * bristle_m
            + self.bristle_damping_at(velocity_m_per_s) * bristle_rate_m_per_s;
        FrictionForce {
            dry_n: dry,
            total_n: dry + self.viscous_ns_per_m * velocity_m_per_s,
        }
    }

    /// The bristle rate ż at an instant where the speed is `velocity_m_per_s`: the model's
    /// v − σ0 |v| z / g while the bristles relax slowly against the step (a = σ0 |v| h / g < 1);
    /// where they relax faster, the rate `settled_rate_m_per_s` of the exact step just taken,
    /// which stays bounded when g(v) is tiny (the model's rate then overflows).
    #[inline]
    pub fn bristle_rate_at(
        &self,
        bristle_m: f64,
        velocity_m_per_s: f64,
        level_n: f64,
        inverse_level_per_n: f64,
        settled_rate_m_per_s: f64,
    ) -> f64 {
        if level_n <= 0.0 {
            return 0.0;
        }
        let relaxation = self.stiffness_step_n_s_per_m * velocity_m_per_s.abs() * inverse_level_per_n;
        if relaxation < 1.0 {
            velocity_m_per_s - self.bristle_stiffness_n_per_m * velocity_m_per_s.abs() * bristle_m * inverse_level_per_n
        } else {
            settled_rate_m_per_s
        }
    }

    /// σ1(v) = σ1 exp(−(v / v_d)²).
    #[inline]
    fn bristle_damping_at(&self, velocity_m_per_s: f64) -> f64 {
        let fade = velocity_m_per_s * self.inverse_fade_speed_s_per_m;
        self.bristle_damping_ns_per_m * exp_neg(fade * fade)
    }
}

/// The friction of one axis at one instant ([`LugreStepper::force_at`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrictionForce {
    /// σ0 z + σ1(v) ż: the part the Coulomb levels share (see [`FrictionStep::dry_n`]).
    pub dry_n: f64,
    /// F_f = σ0 z + σ1(v) ż + σ2 v, resisting the motion.
    pub total_n: f64,
}

/// (v / v_s)² beyond which the Stribeck bump e^(−(v / v_s)²) is below 4.3·10⁻¹⁸ (see
/// [`LugreStepper::sliding_level_n`]).
const STRIBECK_NEGLIGIBLE_ABOVE: f64 = 40.0;

/// Below this argument the two exponentials of the step are summed as Taylor series: a carriage
/// at rest or creeping (most of a run) then costs a few multiplications instead of two libm calls.
const SERIES_BELOW: f64 = 1.0e-3;

/// 1 − e^(−a) for a ≥ 0. Below 10⁻³ the series to a⁵, whose relative error a⁵/720 < 2·10⁻¹⁸
/// lies under f64 rounding; above, `exp_m1` (which keeps v h exact for small a as well).
#[inline]
fn one_minus_exp_neg(a: f64) -> f64 {
    if a < SERIES_BELOW {
        a * (1.0 - a * (0.5 - a * (1.0 / 6.0 - a * (1.0 / 24.0 - a * (1.0 / 120.0)))))
    } else {
        -(-a).exp_m1()
    }
}

/// e^(−q) for q ≥ 0. Below 10⁻³ the series to q⁴ (error q⁵/120 < 10⁻¹⁷, under f64 rounding).
#[inline]
fn exp_neg(q: f64) -> f64 {
    if q < SERIES_BELOW {
        1.0 - q * (1.0 - q * (0.5 - q * (1.0 / 6.0 - q * (1.0 / 24.0))))
    } else {
        (-q).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STEP_S: f64 = 1.0e-4;

    #[test]
    fn skipping_the_stribeck_bump_at_speed_leaves_the_sliding_level_the_same_to_the_bit() {
        for (coulomb_n, static_n) in [(4.0, 5.0), (0.5, 4.0), (1e-3, 8e-3), (42.0, 300.0)] {
            let stepper = LugreStepper::new(
                &LugreParams {
                    coulomb_n,
                    static_n,
                    ..params()
                },
                STEP_S,
            );
            for speed in [6.33e-3, 6.4e-3, 0.01, 0.1, 1.0, -0.02] {
                for extra in [0.0, 0.3, 12.0] {
                    let ratio: f64 = speed / 1.0e-3;
                    let full = coulomb_n + extra + (static_n - coulomb_n) * (-ratio * ratio).exp();
                    assert_eq!(
                        stepper.sliding_level_n(speed, extra),
                        full,
                        "{coulomb_n} {static_n} {speed} {extra}"
                    );
                }
            }
        }
    }

    /// A Z-axis-like carriage: 5.25 kg with a friction of 4 N sliding, 5 N break-away.
    const MASS_KG: f64 = 5.25;

    fn params() -> LugreParams {
        LugreParams {
            coulomb_n: 4.0,
            static_n: 5.0,
            stribeck_speed_m_per_s: 1.0e-3,
            bristle_stiffness_n_per_m: 1.0e6,
            bristle_damping_ns_per_m: 2300.0,
            damping_fade_speed_m_per_s: 0.05,
            viscous_ns_per_m: 30.0,
        }
    }

    /// One carriage on friction alone, integrated with semi-implicit Euler and the combined
    /// [`LugreParams::step`] (the model's own checks; the plant's scheme is in `mod.rs`).
    struct Carriage {
        p: LugreParams,
        position_m: f64,
        velocity_m_per_s: f64,
        bristle_m: f64,
    }

    impl Carriage {
        fn new(p: LugreParams) -> Self {
            Self {
                p,
                position_m: 0.0,
                velocity_m_per_s: 0.0,
                bristle_m: 0.0,
            }
        }

        fn advance(&mut self, force_n: f64) -> FrictionStep {
            let f = self.p.step(self.bristle_m, self.velocity_m_per_s, 0.0, STEP_S);
            self.bristle_m = f.bristle_m;
            self.velocity_m_per_s += STEP_S * (force_n - f.total_n) / MASS_KG;
            self.position_m += STEP_S * self.velocity_m_per_s;
            f
        }

        /// Ramps the applied force linearly from `from_n` to `to_n` over `duration_s`.
        fn ramp(&mut self, from_n: f64, to_n: f64, duration_s: f64) {
            let steps = (duration_s / STEP_S).round() as usize;
            for i in 1..=steps {
                self.advance(from_n + (to_n - from_n) * i as f64 / steps as f64);
            }
        }

        fn hold(&mut self, force_n: f64, duration_s: f64) {
            for _ in 0..(duration_s / STEP_S).round() as usize {
                self.advance(force_n);
            }
        }
    }

    /// The step as first written: libm's exponentials, quotients rather than reciprocals.
    fn reference_step(p: &LugreParams, z: f64, v: f64, extra: f64, h: f64) -> FrictionStep {
        let level = p.coulomb_n + extra + (p.static_n - p.coulomb_n) * (-(v / p.stribeck_speed_m_per_s).powi(2)).exp();
        let sigma0 = p.bristle_stiffness_n_per_m;
        let next = if level <= 0.0 {
            0.0
        } else {
            let rate = sigma0 * v.abs() * h / level;
            z + (v.signum() * level / sigma0 - z) * -(-rate).exp_m1()
        };
        let damping = p.bristle_damping_ns_per_m * (-(v / p.damping_fade_speed_m_per_s).powi(2)).exp();
        let dry = sigma0 * next + damping * (next - z) / h;
        FrictionStep {
            bristle_m: next,
            dry_n: dry,
            total_n: dry + p.viscous_ns_per_m * v,
        }
    }

    #[test]
    fn the_precomputed_step_with_its_short_series_agrees_with_the_libm_formulas_to_rounding() {
        // Both sides of the series' threshold (a = 1e-3 near 8e-5 m/s here), with and without a
        // Stribeck bump and an extra load, from rest and from a loaded bristle.
        for p in [
            params(),
            LugreParams {
                static_n: 4.0,
                ..params()
            },
        ] {
            for v in [
                0.0, 1e-9, -3e-7, 1e-6, 7.9e-5, -8.1e-5, 4e-4, 1e-3, -0.0015, 0.02, 0.05, -0.3, 2.0,
            ] {
                for (z, extra) in [(0.0, 0.0), (3e-6, 0.0), (-4e-6, 300.0), (1e-6, 2.5)] {
                    let fast = p.step(z, v, extra, STEP_S);
                    let slow = reference_step(&p, z, v, extra, STEP_S);
                    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()) + 1e-18;
                    assert!(
                        close(fast.bristle_m, slow.bristle_m) && close(fast.total_n, slow.total_n),
                        "v = {v}, z = {z}, extra = {extra}: {fast:?} vs {slow:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn pre_sliding_a_force_well_below_coulomb_bends_the_bristles_elastically_and_does_not_creep() {
        let p = params();
        let force = 0.2 * p.coulomb_n;
        let mut carriage = Carriage::new(p);
        carriage.ramp(0.0, force, 1.0);
        carriage.hold(force, 0.5);
        let held = carriage.position_m;
        // Quasi-static loading: dx = dz / (1 − σ0 z / F_s), so x = −(F_s / σ0) ln(1 − F / F_s) ≈ F / σ0.
        let elastic = -(p.static_n / p.bristle_stiffness_n_per_m) * (1.0 - force / p.static_n).ln();
        assert!((held - elastic).abs() < 0.03 * elastic, "{held} m vs {elastic} m");
        assert!(held < 1.2 * force / p.bristle_stiffness_n_per_m, "{held} m");
        carriage.hold(force, 5.0);
        assert!(
            (carriage.position_m - held).abs() < 1e-3 * held,
            "creep {} m",
            carriage.position_m - held
        );
        assert!(carriage.velocity_m_per_s.abs() < 1e-6);
    }

    #[test]
    fn pre_sliding_the_carriage_springs_back_partly_when_the_force_is_removed() {
        let p = params();
        let force = 0.5 * p.coulomb_n;
        let mut carriage = Carriage::new(p);
        carriage.ramp(0.0, force, 1.0);
        carriage.hold(force, 0.5);
        let loaded = carriage.position_m;
        carriage.ramp(force, 0.0, 1.0);
        carriage.hold(0.0, 0.5);
        let left = carriage.position_m;
        // Unloading is stiffer (dx = dz / (1 + σ0 z / F_s)): what stays is −(F_s/σ0) ln(1 − (F/F_s)²).
        let ratio = force / p.static_n;
        let expected = -(p.static_n / p.bristle_stiffness_n_per_m) * (1.0 - ratio * ratio).ln();
        assert!(left > 0.0 && left < 0.5 * loaded, "loaded {loaded} m, left {left} m");
        assert!((left - expected).abs() < 0.1 * expected, "{left} m vs {expected} m");
    }

    #[test]
    fn break_away_a_slowly_rising_force_slides_the_carriage_only_past_the_static_friction() {
        let p = params();
        let mut carriage = Carriage::new(p);
        let rate_n_per_s = 1.0;
        let mut force = 0.0;
        while carriage.velocity_m_per_s < p.stribeck_speed_m_per_s {
            force += rate_n_per_s * STEP_S;
            carriage.advance(force);
            assert!(force < 2.0 * p.static_n, "never broke away");
        }
        assert!(
            (force - p.static_n).abs() < 0.03 * p.static_n,
            "broke away at {force} N, F_s = {} N",
            p.static_n
        );
        assert!(force > p.coulomb_n * 1.1, "not at the Coulomb level: {force} N");
    }

    #[test]
    fn the_steady_state_friction_follows_the_stribeck_curve_from_static_to_coulomb() {
        let p = params();
        for v in [-0.3, -0.01, -1e-3, -1e-4, 1e-5, 1e-4, 5e-4, 1e-3, 3e-3, 0.01, 0.1, 0.3] {
            let mut z = 0.0;
            let mut last = None;
            for _ in 0..200_000 {
                let f = p.step(z, v, 0.0, STEP_S);
                z = f.bristle_m;
                last = Some(f);
            }
            let f = last.unwrap();
            let expected = p.steady_state_n(v, 0.0);
            assert!(
                (f.total_n - expected).abs() < 1e-6 * expected.abs().max(1.0),
                "v = {v}: {} N vs {expected} N",
                f.total_n
            );
        }
        // The dip: at rest-like speeds the level is F_s, well above v_s it is F_c.
        assert!((p.sliding_level_n(1e-6, 0.0) - p.static_n).abs() < 1e-6);
        assert!((p.sliding_level_n(0.01, 0.0) - p.coulomb_n).abs() < 1e-6);
        assert!(p.steady_state_n(3e-3, 0.0) < p.steady_state_n(1e-4, 0.0));
    }

    #[test]
    fn an_extra_coulomb_load_raises_the_steady_friction_by_its_value() {
        let p = params();
        let mut z = 0.0;
        let mut f = p.step(z, 0.05, 0.0, STEP_S);
        for _ in 0..10_000 {
            f = p.step(z, 0.05, 300.0, STEP_S);
            z = f.bristle_m;
        }
        assert!(
            (f.total_n - (p.steady_state_n(0.05, 0.0) + 300.0)).abs() < 1e-6,
            "{}",
            f.total_n
        );
    }

    #[test]
    fn at_a_quarter_metre_per_second_on_little_friction_the_bristles_stay_bounded_and_energy_only_decays() {
        let p = LugreParams {
            coulomb_n: 0.5,
            static_n: 0.6,
            ..params()
        };
        // The explicit-Euler bound on the z equation is violated by far at this speed.
        let rate = p.bristle_stiffness_n_per_m * 0.25 * STEP_S / p.coulomb_n;
        assert!(rate > 2.0, "{rate}");
        let mut carriage = Carriage::new(p);
        carriage.velocity_m_per_s = 0.25;
        let energy = |c: &Carriage| {
            0.5 * MASS_KG * c.velocity_m_per_s.powi(2) + 0.5 * c.p.bristle_stiffness_n_per_m * c.bristle_m.powi(2)
        };
        let start = energy(&carriage);
        let mut highest = start;
        for _ in 0..(10.0 / STEP_S) as usize {
            let f = carriage.advance(0.0);
            assert!(f.bristle_m.abs() <= p.static_n / p.bristle_stiffness_n_per_m * (1.0 + 1e-9));
            assert!(f.total_n.is_finite());
            highest = highest.max(energy(&carriage));
        }
        assert!(
            highest <= start * (1.0 + 1e-6),
            "energy rose from {start} J to {highest} J"
        );
        assert!(energy(&carriage) < 1e-6 * start, "{} J left", energy(&carriage));
        // A pulse of 0.25 m/s back and forth (a reversing carriage) keeps it bounded too.
        for i in 0..(2.0 / STEP_S) as usize {
            let push = if (i / 2000) % 2 == 0 { 10.0 } else { -10.0 };
            let f = carriage.advance(push);
            assert!(f.bristle_m.abs() <= p.static_n / p.bristle_stiffness_n_per_m * (1.0 + 1e-9));
        }
    }

    #[test]
    fn without_dry_friction_the_model_is_pure_viscous_friction() {
        let p = LugreParams {
            coulomb_n: 0.0,
            static_n: 0.0,
            ..params()
        };
        let f = p.step(0.0, 0.0, 0.0, STEP_S);
        assert_eq!((f.bristle_m, f.total_n), (0.0, 0.0));
        let f = p.step(0.0, 0.1, 0.0, STEP_S);
        assert_eq!(f.total_n, 3.0);
    }
}
