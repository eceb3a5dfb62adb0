//! How sharply the log pins each fitted value.

use super::optimiser::dot;

/// Fewest segments for the segment-robust covariance; with fewer, the Gauss–Newton one.
const MIN_CLUSTERS: usize = 5;

/// One standard deviation per parameter off the bounds. The residuals of one replay segment are
/// correlated (they share its start state and every force error before them), so the samples
/// are not independent; the segments nearly are. With A = JᵀJ and g_c = J_cᵀ r_c the gradient of
/// segment c, cov θ̂ ≈ C/(C − 1) · A⁻¹ (Σ_c g_c g_cᵀ) A⁻¹ (the cluster-robust "sandwich"
/// covariance; C segments of `cluster.1` residuals each, after the first `cluster.0`). It is
/// never taken below the Gauss–Newton σ̂² A⁻¹ (σ̂² = SSE / (N − p)), which alone is used with
/// fewer than [`MIN_CLUSTERS`] segments. Neither covers a bias every segment shares
/// (docs/identify.md).
pub(super) fn segment_robust_uncertainty(
    columns: &[Vec<f64>],
    residuals: &[f64],
    (first, cluster): (usize, usize),
    at_bound: &[bool],
    scale: &[f64],
) -> Vec<Option<f64>> {
    let free: Vec<usize> = (0..columns.len()).filter(|&i| !at_bound[i]).collect();
    let mut out = vec![None; columns.len()];
    let normal = nalgebra::DMatrix::from_fn(free.len(), free.len(), |a, b| dot(&columns[free[a]], &columns[free[b]]));
    let Some(cholesky) = normal.cholesky() else {
        return out;
    };
    let inverse = cholesky.inverse();
    let cost = dot(residuals, residuals);
    let variance = cost / residuals.len().saturating_sub(free.len()).max(1) as f64;
    let mut covariance = &inverse * variance;
    let cluster = cluster.max(1);
    let clusters = residuals.len().saturating_sub(first).div_ceil(cluster);
    if clusters >= MIN_CLUSTERS {
        let mut meat = nalgebra::DMatrix::<f64>::zeros(free.len(), free.len());
        for c in 0..clusters {
            let range = first + c * cluster..(first + (c + 1) * cluster).min(residuals.len());
            let g = nalgebra::DVector::from_iterator(
                free.len(),
                free.iter()
                    .map(|&i| dot(&columns[i][range.clone()], &residuals[range.clone()])),
            );
            meat += &g * g.transpose();
        }
        let robust = &inverse * meat * &inverse * (clusters as f64 / (clusters - 1) as f64);
        for a in 0..free.len() {
            covariance[(a, a)] = covariance[(a, a)].max(robust[(a, a)]);
        }
    }
    for (a, &i) in free.iter().enumerate() {
        out[i] = Some(scale[i] * covariance[(a, a)].max(0.0).sqrt());
    }
    out
}

