//! The local stage: Levenberg–Marquardt (the `levenberg-marquardt` crate) inside the bounds.

use std::sync::atomic::{AtomicU64, Ordering};

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::{DMatrix, DVector, Dyn, U1, VecStorage};

use super::replay::replay;
use super::{FitOptions, FitParam, IdentifyError, Trace, Watch, tie_static_friction};
use crate::common::axes::Axes;
use crate::sim::plant::params::PlantParams;

/// One fit group: its parameters, which axes' residuals count and with what weight. The
/// optimiser works in coordinates u = value / scale (about 1 for every parameter).
pub(super) struct Group<'a> {
    pub(super) base: PlantParams,
    pub(super) params: Vec<FitParam>,
    pub(super) scale: Vec<f64>,
    /// √weight of each axis' residual; 0 for an axis that does not count.
    pub(super) root_weights: Axes,
    pub(super) trace: &'a Trace,
    pub(super) segment_s: f64,
    pub(super) replays: AtomicU64,
    pub(super) watch: &'a Watch<'a>,
}

impl Group<'_> {
    pub(super) fn plant_at(&self, values: &[f64]) -> PlantParams {
        let mut plant = self.base;
        for (param, value) in self.params.iter().zip(values) {
            param.set(&mut plant, value.clamp(param.lower, param.upper));
            tie_static_friction(&mut plant, &self.base, param, &self.params);
        }
        plant
    }

    pub(super) fn to_values(&self, coordinates: &[f64]) -> Vec<f64> {
        coordinates.iter().zip(&self.scale).map(|(u, s)| u * s).collect()
    }

    pub(super) fn bounds(&self, i: usize) -> (f64, f64) {
        (
            self.params[i].lower / self.scale[i],
            self.params[i].upper / self.scale[i],
        )
    }

    /// The length of [`Self::residuals`]: every counted axis of every sample.
    pub(super) fn residual_count(&self) -> usize {
        self.trace.len() * (0..3).filter(|&a| self.root_weights[a] > 0.0).count()
    }

    /// The weighted residual vector (replayed − logged position, every counted axis of every
    /// sample) at the coordinates `u`; `None` where the plant is not a valid one.
    pub(super) fn residuals(&self, u: &[f64]) -> Option<Vec<f64>> {
        self.replays.fetch_add(1, Ordering::Relaxed);
        self.watch.evaluated();
        let plant = self.plant_at(&self.to_values(u));
        plant.validate().ok()?;
        let replayed = replay(&plant, self.trace, self.segment_s);
        let axes: Vec<usize> = (0..3).filter(|&a| self.root_weights[a] > 0.0).collect();
        let mut r = Vec::with_capacity(replayed.len() * axes.len());
        for (x, logged) in replayed.iter().zip(&self.trace.position_m) {
            r.extend(axes.iter().map(|&a| self.root_weights[a] * (x[a] - logged[a])));
        }
        Some(r)
    }

    /// The summed squared residual at `u`; `None` where the plant is not a valid one.
    pub(super) fn cost(&self, u: &[f64]) -> Option<f64> {
        self.watch.check().ok()?;
        self.residuals(u).map(|r| dot(&r, &r))
    }

    /// The forward-difference Jacobian of the residuals at `u`, one column per parameter, the
    /// columns replayed in parallel. A step that would leave the bounds is taken backwards.
    pub(super) fn jacobian(&self, u: &[f64], r: &[f64]) -> Result<Vec<Vec<f64>>, IdentifyError> {
        use rayon::prelude::*;
        (0..u.len())
            .into_par_iter()
            .map(|i| {
                let (_, upper) = self.bounds(i);
                let mut step = JACOBIAN_STEP * u[i].abs().max(1.0);
                if u[i] + step > upper {
                    step = -step;
                }
                let mut moved = u.to_vec();
                moved[i] += step;
                let shifted = self.residuals(&moved).ok_or_else(|| IdentifyError::Fit {
                    key: self.params[i].key.clone(),
                    message: "a step of the Jacobian gives an invalid plant".into(),
                })?;
                Ok(shifted.iter().zip(r).map(|(a, b)| (a - b) / step).collect())
            })
            .collect()
    }
}

/// Relative step of the Jacobian's differences: well above the replay's rounding (a position's
/// 1e-16 relative), well below the curvature of the cost over a parameter's 5 %.
const JACOBIAN_STEP: f64 = 1e-5;

/// The optimiser's `ftol` and `xtol`: it has converged when a step may lower the cost by less
/// than this fraction of it, or moves the (scaled) coordinates by less than this fraction of
/// their norm: 1e-6 of a value is far inside the noise of any fit here.
const RELATIVE_COST_TOLERANCE: f64 = 1e-8;
const STEP_TOLERANCE: f64 = 1e-6;

/// Segment length of the first, coarse fit (see [`fit_group`]).
pub(super) const COARSE_SEGMENT_S: f64 = 0.1;

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Each parameter's unit in the optimiser's coordinates: its starting value, or a tenth of its
/// range when it starts at 0 (so every coordinate moves by steps of order one).
pub(super) fn parameter_scale(params: &[FitParam], initial: &[f64]) -> Vec<f64> {
    params
        .iter()
        .zip(initial)
        .map(|(p, v)| if *v != 0.0 { v.abs() } else { 0.1 * (p.upper - p.lower) })
        .collect()
}

/// Runs Levenberg–Marquardt from `u` over the stages' segment lengths; returns the last stage
/// and the iterations of all of them.
pub(super) fn fit_coarse_to_fine(
    group: &mut Group<'_>,
    mut u: Vec<f64>,
    options: &FitOptions,
) -> Result<(Stage, u64), IdentifyError> {
    let mut iterations = 0;
    // Coarse to fine: a base plant far off (a vertical mass 20 % light leaves ~10 N of the
    // logged gravity compensation unbalanced) drives a 1 s replay into the end stops, where the
    // positions no longer tell which way the parameters should move. Over short segments the
    // replay stays near the log and the fit gets close; the requested length then refines it.
    let requested = options.segment_s;
    let coarse = requested == 0.0 || requested > COARSE_SEGMENT_S;
    let stages = if coarse {
        vec![COARSE_SEGMENT_S, requested]
    } else {
        vec![requested]
    };
    let mut last = None;
    for segment_s in stages {
        group.segment_s = segment_s;
        let stage = levenberg_marquardt(group, u, options.max_iterations)?;
        iterations += stage.iterations;
        u = stage.u.clone();
        last = Some(stage);
    }
    Ok((last.expect("at least one stage"), iterations))
}

/// Whether each value sits on its bound (within a part in 10⁹ of the range): the uncertainty
/// covers only the free parameters, since a clamped one is not at an optimum of the cost.
pub(super) fn at_bounds(values: &[f64], params: &[FitParam]) -> Vec<bool> {
    values
        .iter()
        .zip(params)
        .map(|(v, p)| {
            (*v - p.lower).abs() <= 1e-9 * (p.upper - p.lower) || (*v - p.upper).abs() <= 1e-9 * (p.upper - p.lower)
        })
        .collect()
}

/// Where a Levenberg–Marquardt run ended.
pub(super) struct Stage {
    pub(super) u: Vec<f64>,
    /// The weighted residuals at `u`.
    pub(super) residuals: Vec<f64>,
    /// The Jacobian's columns at `u` (in the coordinates u, not the optimiser's z).
    pub(super) columns: Vec<Vec<f64>>,
    /// Jacobians the optimiser asked for: one per accepted step.
    pub(super) iterations: u64,
}

/// The group's fit as the `levenberg-marquardt` crate (MINPACK's trust-region LM) sees it. The
/// crate has no bounds, so it works in unbounded coordinates z with u = mid + half·sin z
/// (MINUIT's transform; mid and half of the box [lo, hi] in u): every z is a plant inside the
/// bounds, and a parameter that wants to leave the box settles on its bound, where ∂u/∂z = 0.
struct BoundedReplayFit<'a, 'g> {
    group: &'a Group<'g>,
    z: DVector<f64>,
    /// The residuals at `z`, worked out when `z` is set (the crate reads them through `&self`).
    residuals: Option<DVector<f64>>,
    /// Jacobians formed so far (one per accepted step) and the most allowed: the crate's own
    /// limit counts residual evaluations, so `--max-iterations` is kept here.
    jacobians: std::cell::Cell<u64>,
    max_jacobians: u64,
    /// Why the last Jacobian could not be formed (a step gave an invalid plant).
    failure: std::cell::RefCell<Option<IdentifyError>>,
}

impl<'a, 'g> BoundedReplayFit<'a, 'g> {
    fn new(group: &'a Group<'g>, u: &[f64], max_jacobians: u64) -> Self {
        let z = DVector::from_iterator(
            u.len(),
            u.iter().enumerate().map(|(i, &u)| {
                let (mid, half) = Self::mid_half(group, i);
                if half > 0.0 {
                    ((u - mid) / half).clamp(-1.0, 1.0).asin()
                } else {
                    0.0
                }
            }),
        );
        let mut fit = Self {
            group,
            z: z.clone(),
            residuals: None,
            jacobians: std::cell::Cell::new(0),
            max_jacobians,
            failure: std::cell::RefCell::new(None),
        };
        fit.set_params(&z);
        fit
    }

    fn mid_half(group: &Group, i: usize) -> (f64, f64) {
        let (lower, upper) = group.bounds(i);
        ((lower + upper) / 2.0, (upper - lower) / 2.0)
    }

    fn u(&self) -> Vec<f64> {
        (0..self.z.len())
            .map(|i| {
                let (mid, half) = Self::mid_half(self.group, i);
                mid + half * self.z[i].sin()
            })
            .collect()
    }
}

/// The residual of every sample of a plant that is not a valid one (a cost far above any
/// replay's): the optimiser rejects the step and shortens its trust region.
const INVALID_PLANT_RESIDUAL: f64 = 1e10;

impl LeastSquaresProblem<f64, Dyn, Dyn> for BoundedReplayFit<'_, '_> {
    type ResidualStorage = VecStorage<f64, Dyn, U1>;
    type JacobianStorage = VecStorage<f64, Dyn, Dyn>;
    type ParameterStorage = VecStorage<f64, Dyn, U1>;

    fn set_params(&mut self, z: &DVector<f64>) {
        self.z.copy_from(z);
        // Cancelled: no residuals, and the crate stops with `TerminationReason::User`.
        self.residuals = self.group.watch.check().ok().map(|()| {
            let r = self
                .group
                .residuals(&self.u())
                .unwrap_or_else(|| vec![INVALID_PLANT_RESIDUAL; self.group.residual_count()]);
            DVector::from_vec(r)
        });
    }

    fn params(&self) -> DVector<f64> {
        self.z.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.residuals.clone()
    }

    /// ∂r/∂z = ∂r/∂u · ∂u/∂z, ∂u/∂z = half · cos z.
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        self.group.watch.check().ok()?;
        let r = self.residuals.as_ref()?;
        if self.jacobians.get() >= self.max_jacobians {
            // Out of iterations: the crate stops at the last accepted point.
            return None;
        }
        self.jacobians.set(self.jacobians.get() + 1);
        let columns = match self.group.jacobian(&self.u(), r.as_slice()) {
            Ok(columns) => columns,
            Err(e) => {
                *self.failure.borrow_mut() = Some(e);
                return None;
            }
        };
        Some(DMatrix::from_fn(r.len(), columns.len(), |row, i| {
            let (_, half) = Self::mid_half(self.group, i);
            columns[i][row] * half * self.z[i].cos()
        }))
    }
}

/// Levenberg–Marquardt (the `levenberg-marquardt` crate) from `u`, inside the group's bounds.
pub(super) fn levenberg_marquardt(group: &Group, u: Vec<f64>, max_iterations: u64) -> Result<Stage, IdentifyError> {
    if group.residuals(&u).is_none() {
        return Err(IdentifyError::Fit {
            key: group.params[0].key.clone(),
            message: "the base plant with these parameters is not valid".into(),
        });
    }
    let (fit, report) = LevenbergMarquardt::new()
        .with_ftol(RELATIVE_COST_TOLERANCE)
        .with_xtol(STEP_TOLERANCE)
        .with_gtol(0.0)
        // The crate's limit, patience · (n + 1) residual evaluations, only as a backstop: the
        // iterations are counted in the Jacobians.
        .with_patience(10 * max_iterations.max(1) as usize)
        .minimize(BoundedReplayFit::new(group, &u, max_iterations.max(1)));
    group.watch.check()?;
    if let Some(e) = fit.failure.take() {
        return Err(e);
    }
    match report.termination {
        TerminationReason::Numerical(what) => {
            return Err(IdentifyError::Fit {
                key: group.params[0].key.clone(),
                message: format!("the fit met a non-finite {what}"),
            });
        }
        reason if reason.was_usage_issue() => {
            return Err(IdentifyError::Fit {
                key: group.params[0].key.clone(),
                message: format!("the optimiser stopped: {reason:?}"),
            });
        }
        // Converged, out of patience, or no better step: the best point so far stands.
        _ => {}
    }
    let u = fit.u();
    let residuals = group.residuals(&u).ok_or_else(|| IdentifyError::Fit {
        key: group.params[0].key.clone(),
        message: "the fitted plant is not valid".into(),
    })?;
    let columns = group.jacobian(&u, &residuals)?;
    Ok(Stage {
        u,
        residuals,
        columns,
        iterations: fit.jacobians.get(),
    })
}
