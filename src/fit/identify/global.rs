//! The global stage: a seeded multi-start over the bounds before the local fit, so that a start
//! far from the truth (a base plant ±50 % off on every axis) does not leave Levenberg–Marquardt
//! in a local minimum.
//!
//! The starts are a Latin hypercube over each parameter's bounds (log-spaced where the bounds
//! span more than a decade above 0, so that 0.1..500 kg is searched evenly in ratio), drawn with
//! a seeded ChaCha generator, plus the base plant itself. Each is scored by the cost over short
//! segments (where even a plant far off stays near the log, so the cost is smooth), all of them
//! in parallel (rayon); Levenberg–Marquardt then runs from the best few, in parallel, and the
//! lowest cost wins. Everything is deterministic for a given seed.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::optimiser::{COARSE_SEGMENT_S, Group, levenberg_marquardt};
use super::{FitOptions, IdentifyError};

/// A bound ratio above which a parameter's starts are spaced in log rather than linearly.
const LOG_SPACING_RATIO: f64 = 10.0;

/// How many of the best-scoring starts Levenberg–Marquardt refines.
pub const REFINED_STARTS: usize = 3;

/// Iterations of each refinement: enough to reach the basin's floor over short segments.
const REFINEMENT_ITERATIONS: u64 = 20;

/// What the global stage found.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct GlobalStart {
    /// The coordinates the local fit starts from.
    pub u: Vec<f64>,
    /// Starts scored, the base included.
    pub starts: usize,
}

/// The starting points: the base `u0` and `count` Latin-hypercube points over `bounds` (one
/// pair per coordinate).
fn latin_hypercube(bounds: &[(f64, f64)], u0: &[f64], count: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dimensions = u0.len();
    let mut points = vec![u0.to_vec()];
    let mut strata: Vec<Vec<usize>> = (0..dimensions).map(|_| (0..count).collect()).collect();
    // Each parameter visits each of its `count` strata once, in its own shuffled order.
    for column in &mut strata {
        column.shuffle(&mut rng);
    }
    for k in 0..count {
        let point = bounds
            .iter()
            .zip(&strata)
            .map(|(&(lower, upper), column)| {
                let fraction = (column[k] as f64 + rng.random::<f64>()) / count as f64;
                if lower > 0.0 && upper / lower > LOG_SPACING_RATIO {
                    lower * (upper / lower).powf(fraction)
                } else {
                    lower + (upper - lower) * fraction
                }
            })
            .collect();
        points.push(point);
    }
    points
}

/// Picks the start of the local fit: the base itself when `options.global_starts` is 0.
pub(super) fn global_start(
    group: &mut Group,
    u0: Vec<f64>,
    options: &FitOptions,
) -> Result<GlobalStart, IdentifyError> {
    use rayon::prelude::*;
    if options.global_starts == 0 {
        return Ok(GlobalStart { u: u0, starts: 1 });
    }
    let requested = group.segment_s;
    group.segment_s = COARSE_SEGMENT_S;
    let bounds: Vec<(f64, f64)> = (0..u0.len()).map(|i| group.bounds(i)).collect();
    let points = latin_hypercube(&bounds, &u0, options.global_starts, options.seed);
    let group_ref: &Group = group;
    let mut scored: Vec<(f64, usize)> = points
        .par_iter()
        .enumerate()
        .map(|(index, u)| (group_ref.cost(u).unwrap_or(f64::INFINITY), index))
        .collect();
    group_ref.watch.check()?;
    scored.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let refined: Vec<(f64, Vec<f64>)> = scored
        .iter()
        .filter(|(cost, _)| cost.is_finite())
        .take(REFINED_STARTS)
        .collect::<Vec<_>>()
        .par_iter()
        .map(|&&(_, index)| {
            let stage = levenberg_marquardt(group_ref, points[index].clone(), REFINEMENT_ITERATIONS)?;
            Ok((super::optimiser::dot(&stage.residuals, &stage.residuals), stage.u))
        })
        .collect::<Result<_, IdentifyError>>()?;
    group.segment_s = requested;
    let best = refined
        .into_iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map_or(u0, |(_, u)| u);
    Ok(GlobalStart {
        u: best,
        starts: points.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_latin_hypercube_puts_one_start_in_each_stratum_of_every_parameter_and_repeats_for_its_seed() {
        let bounds = [(0.0, 4.0), (1.0, 1000.0)];
        let points = latin_hypercube(&bounds, &[2.0, 10.0], 8, 11);
        assert_eq!(points.len(), 9, "the base and 8 starts");
        assert_eq!(points[0], vec![2.0, 10.0]);
        let linear: Vec<usize> = points[1..].iter().map(|p| (p[0] / 4.0 * 8.0) as usize).collect();
        let logarithmic: Vec<usize> = points[1..]
            .iter()
            .map(|p| (p[1].log10() / 3.0 * 8.0) as usize)
            .collect();
        for strata in [linear, logarithmic] {
            let mut sorted = strata.clone();
            sorted.sort();
            assert_eq!(sorted, (0..8).collect::<Vec<_>>(), "{strata:?}");
        }
        assert_eq!(latin_hypercube(&bounds, &[2.0, 10.0], 8, 11), points);
        assert_ne!(latin_hypercube(&bounds, &[2.0, 10.0], 8, 12), points);
    }
}
