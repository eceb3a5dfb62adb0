//! How sharply the log pins each fitted value, and how far a part of the log moves it.

use nalgebra::{DMatrix, DVector};

use super::optimiser::dot;

/// Fewest segments for the segment-robust covariance; with fewer, the Gauss–Newton one.
const MIN_CLUSTERS: usize = 5;

/// Blocks of the delete-a-block jackknife: each an eighth of the log, whole segments.
pub const JACKKNIFE_BLOCKS: usize = 8;

/// (JᵀJ)⁻¹ over the `free` columns; `None` when JᵀJ is singular (the log does not pin them).
pub(super) fn normal_inverse(columns: &[Vec<f64>], free: &[usize]) -> Option<DMatrix<f64>> {
    let normal = DMatrix::from_fn(free.len(), free.len(), |a, b| dot(&columns[free[a]], &columns[free[b]]));
    normal.cholesky().map(|c| c.inverse())
}

/// The residual rows of each replay segment: `first` rows before the first segment, then
/// segments of `cluster` rows.
fn segment_ranges(rows: usize, (first, cluster): (usize, usize)) -> Vec<std::ops::Range<usize>> {
    let cluster = cluster.max(1);
    let count = rows.saturating_sub(first).div_ceil(cluster);
    (0..count)
        .map(|c| first + c * cluster..(first + (c + 1) * cluster).min(rows))
        .collect()
}

/// The gradient Jᵀr of the free values over the residual rows `range`, and JᵀJ over them.
fn part(
    columns: &[Vec<f64>],
    residuals: &[f64],
    free: &[usize],
    range: std::ops::Range<usize>,
) -> (DVector<f64>, DMatrix<f64>) {
    let rows = |i: usize| &columns[free[i]][range.clone()];
    let gradient = DVector::from_fn(free.len(), |a, _| dot(rows(a), &residuals[range.clone()]));
    let normal = DMatrix::from_fn(free.len(), free.len(), |a, b| dot(rows(a), rows(b)));
    (gradient, normal)
}

/// One standard deviation per parameter off the bounds: the largest of three spreads.
///
/// - Gauss–Newton, σ̂² (JᵀJ)⁻¹ with σ̂² = SSE / (N − p): as if every sample were independent.
/// - Segment-robust: the residuals of one replay segment are correlated (they share its start
///   state and every force error before them), the segments nearly are not. With A = JᵀJ and
///   g_c = J_cᵀ r_c the gradient of segment c, cov θ̂ ≈ C/(C − 1) · A⁻¹ (Σ_c g_c g_cᵀ) A⁻¹ (the
///   cluster-robust "sandwich"), with at least [`MIN_CLUSTERS`] segments.
/// - Delete-a-block jackknife over [`JACKKNIFE_BLOCKS`] blocks of whole segments: the fit
///   without block b, one Gauss–Newton step from the optimum, θ_b = θ̂ − (A − A_b)⁻¹ (g − g_b);
///   var = (B − 1)/B Σ (θ_b − θ̄)². Parts of the log that want different values (a model that
///   fits one kind of motion better than another) widen it.
///
/// None covers a bias that every part of the log shares alike (docs/identify-tune.md).
pub(super) fn segment_robust_uncertainty(
    columns: &[Vec<f64>],
    residuals: &[f64],
    segments: (usize, usize),
    at_bound: &[bool],
    scale: &[f64],
) -> Vec<Option<f64>> {
    let free: Vec<usize> = (0..columns.len()).filter(|&i| !at_bound[i]).collect();
    let mut out = vec![None; columns.len()];
    let Some(inverse) = normal_inverse(columns, &free) else {
        return out;
    };
    let variance = dot(residuals, residuals) / residuals.len().saturating_sub(free.len()).max(1) as f64;
    let mut spread: Vec<f64> = (0..free.len()).map(|a| inverse[(a, a)] * variance).collect();
    let ranges = segment_ranges(residuals.len(), segments);
    if ranges.len() >= MIN_CLUSTERS {
        let clusters = ranges.len() as f64;
        let mut meat = DMatrix::<f64>::zeros(free.len(), free.len());
        for range in &ranges {
            let (g, _) = part(columns, residuals, &free, range.clone());
            meat += &g * g.transpose();
        }
        let robust = &inverse * meat * &inverse * (clusters / (clusters - 1.0));
        for (a, s) in spread.iter_mut().enumerate() {
            *s = s.max(robust[(a, a)]);
        }
        for (a, jackknife) in block_jackknife_variance(columns, residuals, &free, &ranges)
            .iter()
            .enumerate()
        {
            spread[a] = spread[a].max(*jackknife);
        }
    }
    for (a, &i) in free.iter().enumerate() {
        out[i] = Some(scale[i] * spread[a].max(0.0).sqrt());
    }
    out
}

/// The delete-a-block jackknife variance of each free value (see
/// [`segment_robust_uncertainty`]); zeros where a block's removal leaves JᵀJ singular.
fn block_jackknife_variance(
    columns: &[Vec<f64>],
    residuals: &[f64],
    free: &[usize],
    segments: &[std::ops::Range<usize>],
) -> Vec<f64> {
    let per_block = segments.len().div_ceil(JACKKNIFE_BLOCKS);
    let blocks: Vec<std::ops::Range<usize>> = segments
        .chunks(per_block)
        .map(|c| c[0].start..c[c.len() - 1].end)
        .collect();
    let (gradient, normal) = part(columns, residuals, free, segments[0].start..residuals.len());
    let mut shifts = Vec::with_capacity(blocks.len());
    for block in blocks {
        let (g_b, a_b) = part(columns, residuals, free, block);
        let Some(rest) = (&normal - a_b).cholesky() else {
            return vec![0.0; free.len()];
        };
        shifts.push(-rest.solve(&(&gradient - g_b)));
    }
    let count = shifts.len() as f64;
    let mean = shifts.iter().fold(DVector::zeros(free.len()), |sum, s| sum + s) / count;
    (0..free.len())
        .map(|a| (count - 1.0) / count * shifts.iter().map(|s| (s[a] - mean[a]).powi(2)).sum::<f64>())
        .collect()
}
