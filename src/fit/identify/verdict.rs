//! The fit's verdict: whether the fitted plant explains the log as well as the log allows.
//!
//! Three things make a fit untrustworthy, each a warning:
//! - its residual lies far above the **floor**, the residual that the log's own errors leave
//!   with a perfect model: the encoder's quantisation (in the logged positions and in each
//!   segment's start speed) and the F/T sensor's noise, which the replay integrates twice over
//!   each segment. The noise is measured in the log itself (the second differences of the F/T
//!   readings), the rest comes from the fitted plant. A residual several times the floor means
//!   the model misses something (a friction term, the sensor's lag, contact) and the values
//!   absorb it;
//! - a value at its bound (the optimum lies outside the box);
//! - two values the log cannot tell apart: their correlation, from the curvature of the cost at
//!   the optimum, is so close to ±1 that only a combination of them is pinned.

use nalgebra::{Matrix2, Vector2};
use serde::Serialize;

use super::replay::segment_samples;
use super::uncertainty::normal_inverse;
use super::{AxisResidual, FittedValue, Trace};
use crate::sim::plant::params::PlantParams;

/// A residual more than this many times its floor says the model misses something: a fit whose
/// model holds leaves 1 to 2 times the floor (the replay's own approximations, such as the hand
/// force held over a sample, add a little; docs/identify-tune.md has the measured ratios).
pub const RESIDUAL_FLOOR_FACTOR: f64 = 3.0;

/// Two values whose correlation exceeds this in magnitude are reported as not told apart.
pub const CORRELATION_LIMIT: f64 = 0.99;

/// The correlation of two fitted values (of one fit group).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Correlation {
    pub first: String,
    pub second: String,
    pub coefficient: f64,
}

/// What the fit says of itself.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FitVerdict {
    /// No warning: the residual is near its floor, no value sits on a bound, every value is
    /// told apart from the others.
    pub trustworthy: bool,
    pub warnings: Vec<String>,
}

/// The white noise of the F/T readings of `axis`: the median absolute second difference (robust
/// to the hand's own changes, which are smooth at the sample rate), over √6 (the second
/// difference of white noise has variance 6σ²) and over 0.6745 (a normal's MAD per σ).
pub fn force_noise_std_n(trace: &Trace, axis: usize) -> f64 {
    let f = &trace.human_force_n;
    let mut second: Vec<f64> = f
        .windows(3)
        .map(|w| (w[2][axis] - 2.0 * w[1][axis] + w[0][axis]).abs())
        .collect();
    if second.is_empty() {
        return 0.0;
    }
    let middle = second.len() / 2;
    let (_, median, _) = second.select_nth_unstable_by(middle, f64::total_cmp);
    *median / 0.6745 / 6f64.sqrt()
}

/// Half-width of the start-speed slope (`replay::SPEED_HALF_WINDOW`) and its normaliser Σ 2j².
const SPEED_SLOPE_NORM: f64 = 2.0 * (1.0 + 4.0 + 9.0 + 16.0);

/// The RMS residual of `axis` that a perfect model would leave on this log (see the module
/// documentation): the replay error's covariance propagated through the fitted axis, a mass
/// with viscous damping, over one segment, started from the quantised position and speed, plus
/// the quantisation of the logged positions it is compared with.
pub fn residual_floor_m(trace: &Trace, plant: &PlantParams, axis: usize, segment_s: f64) -> f64 {
    let dt = trace.sample_time_s();
    let samples = segment_samples(trace, segment_s).min(trace.len());
    let quantum_m = std::f64::consts::TAU * plant.pulley_radius_m[axis] / plant.encoder_counts_per_rev;
    let quantisation_var = quantum_m * quantum_m / 12.0;
    // The replay undoes the sensor's filter, F[k] + (F[k+1] − F[k]) / a, which multiplies the
    // noise of one sample by about √2 / a; but the coefficients of each reading sum to one over
    // successive samples, so in the integrated impulse (all a position sees) they cancel to the
    // reading noise itself, plus an end term that over a segment of hundreds of samples is
    // negligible.
    let noise = force_noise_std_n(trace, axis);
    let force_var = noise * noise;
    let mass = plant.effective_mass_kg(axis);
    let decay = 1.0 - plant.viscous_friction_ns_per_m[axis] / mass * dt;
    // Covariance of the (position, speed) error, semi-implicit Euler over whole samples:
    // v' = d v + w dt / m, x' = x + dt v'.
    let step = Matrix2::new(1.0, dt * decay, 0.0, decay);
    let impulse = Vector2::new(dt * dt / mass, dt / mass);
    let kick = impulse * impulse.transpose() * force_var;
    let mut covariance = Matrix2::new(
        quantisation_var,
        0.0,
        0.0,
        quantisation_var / (SPEED_SLOPE_NORM * dt * dt),
    );
    let mut sum = 0.0;
    for _ in 1..samples {
        covariance = step * covariance * step.transpose() + kick;
        sum += covariance[(0, 0)] + quantisation_var;
    }
    (sum / (samples.max(2) - 1) as f64).sqrt()
}

/// The correlations of a group's free values, from the inverse of JᵀJ at the optimum.
pub fn correlations(columns: &[Vec<f64>], keys: &[String], at_bound: &[bool]) -> Vec<Correlation> {
    let free: Vec<usize> = (0..columns.len()).filter(|&i| !at_bound[i]).collect();
    let Some(inverse) = normal_inverse(columns, &free) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for a in 0..free.len() {
        for b in a + 1..free.len() {
            let coefficient = inverse[(a, b)] / (inverse[(a, a)] * inverse[(b, b)]).sqrt();
            out.push(Correlation {
                first: keys[free[a]].clone(),
                second: keys[free[b]].clone(),
                coefficient,
            });
        }
    }
    out
}

/// The verdict over the values, the residuals of the fitted axes and the correlations.
pub fn verdict(values: &[FittedValue], residuals: &[AxisResidual], correlations: &[Correlation]) -> FitVerdict {
    let mut warnings = Vec::new();
    for r in residuals.iter().filter(|r| r.fitted) {
        if r.rms_after_m > RESIDUAL_FLOOR_FACTOR * r.floor_m {
            warnings.push(format!(
                "axis {}: the residual {:.3e} m is {:.1} times the floor {:.3e} m the log allows (over {RESIDUAL_FLOOR_FACTOR}): the model misses something, and the fitted values absorb it",
                r.axis,
                r.rms_after_m,
                r.rms_after_m / r.floor_m,
                r.floor_m
            ));
        }
    }
    for v in values.iter().filter(|v| v.at_bound) {
        warnings.push(format!(
            "{} = {} sits on its bound ({} ..= {}): the optimum lies outside",
            v.key, v.fitted, v.lower, v.upper
        ));
    }
    for c in correlations.iter().filter(|c| c.coefficient.abs() > CORRELATION_LIMIT) {
        warnings.push(format!(
            "{} and {} are correlated {:+.4} (over ±{CORRELATION_LIMIT}): the log pins only a combination of them",
            c.first, c.second, c.coefficient
        ));
    }
    FitVerdict {
        trustworthy: warnings.is_empty(),
        warnings,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::common::axes::Axes;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn the_force_noise_is_read_from_the_log_through_a_smooth_hand_force() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.05).unwrap();
        let trace = Trace {
            human_force_n: (0..5000)
                .map(|k| {
                    let t = k as f64 * 0.002;
                    Axes::new(20.0 * (3.0 * t).sin() + noise.sample(&mut rng), 0.0, 0.0)
                })
                .collect(),
            ..Trace::default()
        };
        let estimate = force_noise_std_n(&trace, 0);
        assert!((estimate - 0.05).abs() < 0.004, "{estimate}");
        assert_eq!(force_noise_std_n(&trace, 1), 0.0);
    }

    #[test]
    fn two_values_the_log_moves_alike_are_reported_as_not_told_apart() {
        let a: Vec<f64> = (0..200).map(|k| (k as f64 * 0.1).sin()).collect();
        let nearly_a: Vec<f64> = a
            .iter()
            .enumerate()
            .map(|(k, v)| v + 1e-3 * (k as f64 * 7.3).cos())
            .collect();
        let other: Vec<f64> = (0..200).map(|k| (k as f64 * 0.37).cos()).collect();
        let keys = ["m".to_string(), "b".to_string(), "c".to_string()];
        let pairs = correlations(&[a, nearly_a, other], &keys, &[false; 3]);
        assert_eq!(pairs.len(), 3);
        assert!(pairs[0].coefficient.abs() > CORRELATION_LIMIT, "{pairs:?}");
        assert!(
            pairs[1].coefficient.abs() < 0.5 && pairs[2].coefficient.abs() < 0.5,
            "{pairs:?}"
        );
        let verdict = verdict(&[], &[], &pairs);
        assert!(!verdict.trustworthy);
        assert_eq!(verdict.warnings.len(), 1);
        assert!(verdict.warnings[0].contains("m and b"), "{:?}", verdict.warnings);
    }
}
