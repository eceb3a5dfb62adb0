//! Plant identification from a recorded trace (`handoff identify`): the simulated gantry's
//! parameters that make it move as the logged machine moved.
//!
//! The fit is an output-error fit. The logged commanded torques (`tau`) and the logged F/T
//! readings (`F_h_raw`) are replayed, open loop, into the simulated plant ([`crate::sim::plant`]); the
//! cost is the squared difference between the replayed and the logged positions (`x`). The trace
//! is cut into segments of [`FitOptions::segment_s`]; each starts from the logged position, the
//! logged speed (a least-squares slope of the positions around it) and the torques already in
//! the actuation delay line, so a small force error cannot accumulate over the whole log. The
//! segments are independent and replayed in parallel.
//!
//! The optimiser is the `levenberg-marquardt` crate (a port of MINPACK's trust-region
//! Levenberg–Marquardt) with a forward-difference Jacobian (one replay per parameter, in
//! parallel); the bounds given per parameter are kept by fitting in coordinates z with
//! value = mid + half·sin z (MINUIT's transform; see [`BoundedReplayFit`]). The positions depend on the
//! masses and friction levels smoothly and nearly linearly over the few per cent a fit moves
//! them, so it converges in a handful of iterations: a few tens of replays, where a simplex
//! search took hundreds.
//!
//! Parameters of one axis only move that axis (the axes are decoupled in free space), so the
//! parameters of each axis are fitted on that axis' residual alone, the three fits in parallel.
//! A scalar parameter (e.g. `payload_kg`) couples the axes; with one among them everything is
//! fitted jointly on the residuals of all axes, each axis weighted by the inverse of its logged
//! position variance.
//!
//! Uncertainty: the segment-robust (cluster "sandwich") covariance over the replay segments,
//! never below the Gauss–Newton σ̂² (JᵀJ)⁻¹; see `segment_robust_uncertainty`. It says how
//! sharply the log pins each value, not a confidence interval: a bias every segment shares
//! (docs/identify.md) is not in it.
//!
//! When `coulomb_friction_n.<axis>` is fitted and `static_friction_n.<axis>` is not, the static
//! level follows it at the base scenario's ratio F_s / F_c (it must never lie below F_c).

pub mod columns;
pub mod delay;
mod global;
mod optimiser;
mod replay;
mod trace;
mod uncertainty;
pub mod verdict;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use serde::Serialize;

use crate::common::axes::{AXIS_NAMES, Axes};
use crate::common::spec::SearchKey;
use crate::sim::plant::params::{PLANT_SPECS, PlantParams};
use crate::sim::scenario::Scenario;

use optimiser::{Group, Stage, at_bounds, fit_coarse_to_fine, parameter_scale};
pub use replay::{replay, replay_csv};
use replay::{segment_samples, sse};
pub use trace::{REQUIRED_COLUMNS, Trace};
use uncertainty::segment_robust_uncertainty;
use verdict::{Correlation, FitVerdict};

/// Why an identification could not be done.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    #[error("{source_name}: {message}")]
    Trace { source_name: String, message: String },
    #[error("--fit {key}: {message}")]
    Fit { key: String, message: String },
    #[error("--columns `{entry}`: {message}")]
    Columns { entry: String, message: String },
    #[error("optimiser: {0}")]
    Optimiser(String),
    #[error("cancelled")]
    Cancelled,
}

/// One parameter to fit: an element of the plant's spec table and its bounds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitParam {
    /// Element path in the scenario, e.g. `plant.moving_mass_kg.x`.
    pub key: String,
    pub lower: f64,
    pub upper: f64,
    /// Axis index of a per-axis field, `None` for a scalar.
    pub axis: Option<usize>,
    #[serde(skip)]
    pub(crate) spec_index: usize,
}

impl FitParam {
    pub(crate) fn get(&self, plant: &PlantParams) -> f64 {
        PLANT_SPECS[self.spec_index].element(plant, self.axis.unwrap_or(0))
    }

    pub(crate) fn set(&self, plant: &mut PlantParams, value: f64) {
        // A fit runs over real fields only (`parse_search_key`), which take any number.
        let set = PLANT_SPECS[self.spec_index].set_element(plant, self.axis.unwrap_or(0), value);
        debug_assert!(set.is_ok(), "a fitted field is real");
    }
}

/// Parses `--fit KEY[=LO..HI]`: KEY is a plant field (`plant.` optional), a per-axis one without
/// its axis standing for all three; the bounds default to the spec table's range.
pub fn parse_fit(text: &str, base: &PlantParams) -> Result<Vec<FitParam>, IdentifyError> {
    let search = crate::common::spec::parse_search_key(text, "plant.", PLANT_SPECS, base)
        .map_err(|(key, message)| IdentifyError::Fit { key, message })?;
    Ok(search
        .elements
        .iter()
        .map(|&(spec_index, axis)| FitParam {
            key: SearchKey::element_key(PLANT_SPECS, "plant.", (spec_index, axis)),
            lower: search.lower,
            upper: search.upper,
            axis,
            spec_index,
        })
        .collect())
}

/// Global starts per fit group by default: a few tens of short-segment replays, some 16 per
/// parameter of a three-parameter axis.
pub const DEFAULT_GLOBAL_STARTS: usize = 48;

/// How the fit runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions {
    /// Length of a replay segment; each starts from the logged state. 0 replays the whole log
    /// in one piece from its first sample (the machine at rest there).
    pub segment_s: f64,
    /// Most Levenberg–Marquardt iterations per fit (one Jacobian each).
    pub max_iterations: u64,
    /// Latin-hypercube starts of the global stage per fit group (0: none, the local fit starts
    /// from the base plant).
    pub global_starts: usize,
    /// Seed of the global stage's starts.
    pub seed: u64,
    /// The actuation delays (samples, inclusive) to scan, the whole fit once per delay; `None`
    /// keeps the base scenario's (`--fit actuation_delay_samples[=LO..HI]`, see [`delay`]).
    pub delay_scan: Option<(u32, u32)>,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            segment_s: 1.0,
            max_iterations: 50,
            global_starts: DEFAULT_GLOBAL_STARTS,
            seed: 1,
            delay_scan: None,
        }
    }
}

/// One fitted value.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FittedValue {
    pub key: String,
    pub initial: f64,
    pub fitted: f64,
    /// One standard deviation, segment-robust (`None` where the log does not pin the value, JᵀJ
    /// singular, or the value sits on a bound).
    pub uncertainty: Option<f64>,
    pub lower: f64,
    pub upper: f64,
    pub at_bound: bool,
}

/// The residual of one axis.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AxisResidual {
    pub axis: &'static str,
    /// RMS of replayed − logged position before the fit (base scenario) and after.
    pub rms_before_m: f64,
    pub rms_after_m: f64,
    /// Standard deviation of the logged position, for scale.
    pub logged_std_m: f64,
    /// The residual a perfect model would leave on this log (encoder quantisation, F/T noise;
    /// see [`verdict::residual_floor_m`]), with the fitted plant.
    pub floor_m: f64,
    /// Whether a fitted value moves this axis (only then does its residual judge the fit).
    pub fitted: bool,
}

/// What `identify` gives.
#[derive(Clone, Debug, Serialize)]
pub struct Identification {
    pub values: Vec<FittedValue>,
    pub residuals: Vec<AxisResidual>,
    pub samples: usize,
    /// Replays of the whole trace the fit took (all groups).
    pub cost_evaluations: u64,
    /// Levenberg–Marquardt iterations of the longest group.
    pub iterations: u64,
    pub segment_s: f64,
    /// Starts the global stage scored per group, the base included.
    pub global_starts: usize,
    /// The correlation of every pair of free values fitted together.
    pub correlations: Vec<Correlation>,
    pub verdict: FitVerdict,
    /// Each actuation delay scanned and its fit's residual (empty without a scan).
    pub delay_scan: Vec<delay::DelayTrial>,
    #[serde(skip)]
    pub fitted_plant: PlantParams,
}

/// F_s follows a fitted F_c at the base ratio when it is not fitted itself.
pub(crate) fn tie_static_friction(plant: &mut PlantParams, base: &PlantParams, param: &FitParam, all: &[FitParam]) {
    let path = PLANT_SPECS[param.spec_index].path;
    let Some(axis) = param.axis else { return };
    if path != "coulomb_friction_n" {
        return;
    }
    let static_fitted = all
        .iter()
        .any(|p| PLANT_SPECS[p.spec_index].path == "static_friction_n" && p.axis == Some(axis));
    if static_fitted {
        plant.static_friction_n[axis] = plant.static_friction_n[axis].max(plant.coulomb_friction_n[axis]);
        return;
    }
    let ratio = if base.coulomb_friction_n[axis] > 0.0 {
        base.static_friction_n[axis] / base.coulomb_friction_n[axis]
    } else {
        1.0
    };
    plant.static_friction_n[axis] = plant.coulomb_friction_n[axis] * ratio.max(1.0);
}

/// A fit's link to whoever waits for it: the cancel flag, and the count of replays (cost
/// evaluations) so far over every group (the groups run in parallel), reported after each.
pub(crate) struct Watch<'a> {
    cancel: &'a AtomicBool,
    evaluations: AtomicU64,
    on_progress: &'a (dyn Fn(u64) + Sync),
}

impl Watch<'_> {
    pub(crate) fn check(&self) -> Result<(), IdentifyError> {
        if self.cancel.load(Ordering::Relaxed) {
            Err(IdentifyError::Cancelled)
        } else {
            Ok(())
        }
    }

    pub(crate) fn evaluated(&self) {
        let total = self.evaluations.fetch_add(1, Ordering::Relaxed) + 1;
        (self.on_progress)(total);
    }
}

/// Fits `params` of `base`'s plant to `trace`.
pub fn identify(
    base: &Scenario,
    trace: &Trace,
    params: &[FitParam],
    options: &FitOptions,
) -> Result<Identification, IdentifyError> {
    identify_cancellable(base, trace, params, options, &AtomicBool::new(false), &|_| {})
}

/// [`identify`] that stops with [`IdentifyError::Cancelled`] soon after `cancel` is set (at the
/// next Levenberg–Marquardt trial of each group) and calls `on_progress` with the number of
/// replays so far after each one (from the fitting threads).
pub fn identify_cancellable(
    base: &Scenario,
    trace: &Trace,
    params: &[FitParam],
    options: &FitOptions,
    cancel: &AtomicBool,
    on_progress: &(dyn Fn(u64) + Sync),
) -> Result<Identification, IdentifyError> {
    let watch = Watch {
        cancel,
        evaluations: AtomicU64::new(0),
        on_progress,
    };
    check_fit_params(params, options.delay_scan.is_some())?;
    match options.delay_scan {
        None => fit_all(base, trace, params, options, &watch),
        Some(delays) => delay::scan(base, trace, params, options, delays, &watch),
    }
}

/// The plant a fit replays: `plant` without its platform. The log is of free space
/// (docs/identify-tune.md), and each axis' fit replays the other axes with the base's values: a
/// vertical axis replayed with the wrong mass sank onto the platform within a segment, where the
/// tool's friction on the part (μ F_n) braked X and Y (a Y axis 20 % heavier than the base came
/// out with half its viscous friction, from any start).
pub fn free_space(plant: &PlantParams) -> PlantParams {
    let mut plant = *plant;
    plant.platform.present = false;
    plant
}

/// Fits `params` of `base`'s plant (its actuation delay as it is), in free space; the fitted
/// plant keeps the base's platform.
fn fit_all(
    base: &Scenario,
    trace: &Trace,
    params: &[FitParam],
    options: &FitOptions,
    watch: &Watch,
) -> Result<Identification, IdentifyError> {
    use rayon::prelude::*;
    let mut base = base.clone();
    let platform = base.plant.platform;
    base.plant = free_space(&base.plant);
    let base = &base;
    let logged_var = logged_variance(trace);
    let fits = fit_groups(params, &logged_var)
        .into_par_iter()
        .map(|(group, weights)| fit_group(base.plant, trace, group, weights, options, watch))
        .collect::<Result<Vec<_>, _>>()?;
    let mut fitted_plant = base.plant;
    let (mut values, mut correlations) = (Vec::new(), Vec::new());
    let (mut evaluations, mut iterations, mut starts) = (0, 0, 0);
    for fit in fits {
        for param in &fit.params {
            let value = fit.values.iter().find(|v| v.key == param.key).expect("fitted").fitted;
            param.set(&mut fitted_plant, value);
            tie_static_friction(&mut fitted_plant, &base.plant, param, params);
        }
        values.extend(fit.values);
        correlations.extend(fit.correlations);
        evaluations += fit.replays;
        iterations = iterations.max(fit.iterations);
        starts = starts.max(fit.starts);
    }
    values.sort_by_key(|v| params.iter().position(|p| p.key == v.key));
    let residuals = axis_residuals((&base.plant, &fitted_plant), trace, params, options, &logged_var);
    fitted_plant.platform = platform;
    Ok(Identification {
        verdict: verdict::verdict(&values, &residuals, &correlations),
        values,
        residuals,
        samples: trace.len(),
        cost_evaluations: evaluations,
        iterations,
        segment_s: options.segment_s,
        global_starts: starts,
        correlations,
        delay_scan: Vec::new(),
        fitted_plant,
    })
}

/// Refuses an empty fit (unless the actuation delay is scanned) and a key given twice (the
/// second would silently overwrite the first).
fn check_fit_params(params: &[FitParam], delay_scanned: bool) -> Result<(), IdentifyError> {
    if params.is_empty() && !delay_scanned {
        return Err(IdentifyError::Fit {
            key: String::new(),
            message: "nothing to fit: give at least one --fit KEY".into(),
        });
    }
    for (i, p) in params.iter().enumerate() {
        if params[..i].iter().any(|q| q.key == p.key) {
            return Err(IdentifyError::Fit {
                key: p.key.clone(),
                message: "given twice".into(),
            });
        }
    }
    Ok(())
}

/// Per-axis variance of the logged position about its mean.
fn logged_variance(trace: &Trace) -> Axes {
    let n = trace.len() as f64;
    let mean = trace.position_m.iter().sum::<Axes>() / n;
    trace
        .position_m
        .iter()
        .map(|x| (x - mean).component_mul(&(x - mean)))
        .sum::<Axes>()
        / n
}

/// The groups fitted independently, each with its per-axis residual weights: one per axis, or
/// one joint group when a scalar couples the axes (its axes then weighted by the inverse of the
/// logged variance, so that no axis dominates by its range of motion alone).
fn fit_groups(params: &[FitParam], logged_var: &Axes) -> Vec<(Vec<FitParam>, Axes)> {
    if params.iter().any(|p| p.axis.is_none()) {
        let weights = logged_var.map(|v| 1.0 / v.max(1e-12));
        vec![(params.to_vec(), weights)]
    } else {
        (0..3)
            .filter_map(|axis| {
                let own: Vec<FitParam> = params.iter().filter(|p| p.axis == Some(axis)).cloned().collect();
                let mut weights = Axes::zeros();
                weights[axis] = 1.0;
                (!own.is_empty()).then_some((own, weights))
            })
            .collect()
    }
}

/// RMS replay error per axis with the base and with the fitted plant, beside the logged spread.
fn axis_residuals(
    (base, fitted): (&PlantParams, &PlantParams),
    trace: &Trace,
    params: &[FitParam],
    options: &FitOptions,
    logged_var: &Axes,
) -> Vec<AxisResidual> {
    let before = sse(&replay(base, trace, options.segment_s), trace);
    let after = sse(&replay(fitted, trace, options.segment_s), trace);
    let n = trace.len() as f64;
    (0..3)
        .map(|axis| AxisResidual {
            axis: AXIS_NAMES[axis],
            rms_before_m: (before[axis] / n).sqrt(),
            rms_after_m: (after[axis] / n).sqrt(),
            logged_std_m: logged_var[axis].sqrt(),
            floor_m: verdict::residual_floor_m(trace, fitted, axis, options.segment_s),
            fitted: params.iter().any(|p| p.axis.is_none_or(|a| a == axis)),
        })
        .collect()
}

struct GroupFit {
    params: Vec<FitParam>,
    values: Vec<FittedValue>,
    correlations: Vec<Correlation>,
    replays: u64,
    iterations: u64,
    starts: usize,
}

/// Fits one group's parameters: the global stage's multi-start, then Levenberg–Marquardt, coarse
/// segments first.
fn fit_group(
    base: PlantParams,
    trace: &Trace,
    params: Vec<FitParam>,
    weights: Axes,
    options: &FitOptions,
    watch: &Watch,
) -> Result<GroupFit, IdentifyError> {
    let initial: Vec<f64> = params.iter().map(|p| p.get(&base).clamp(p.lower, p.upper)).collect();
    let mut group = Group {
        base,
        params: params.clone(),
        scale: parameter_scale(&params, &initial),
        root_weights: weights.map(f64::sqrt),
        trace,
        segment_s: options.segment_s,
        replays: AtomicU64::new(0),
        watch,
    };
    let u: Vec<f64> = initial.iter().zip(&group.scale).map(|(v, s)| v / s).collect();
    let start = global::global_start(&mut group, u, options)?;
    let (
        Stage {
            u, residuals, columns, ..
        },
        iterations,
    ) = fit_coarse_to_fine(&mut group, start.u, options)?;
    let values_now = group.to_values(&u);
    let best_values: Vec<f64> = values_now
        .iter()
        .zip(&params)
        .map(|(v, p)| v.clamp(p.lower, p.upper))
        .collect();
    let at_bound = at_bounds(&best_values, &params);
    let counted_axes = (0..3).filter(|&a| weights[a] > 0.0).count().max(1);
    let cluster = segment_samples(trace, options.segment_s) * counted_axes;
    // The first sample's residual is the logged position itself (0): segments start after it.
    let uncertainty =
        segment_robust_uncertainty(&columns, &residuals, (counted_axes, cluster), &at_bound, &group.scale);
    let values = params
        .iter()
        .enumerate()
        .map(|(i, param)| FittedValue {
            key: param.key.clone(),
            initial: initial[i],
            fitted: best_values[i],
            uncertainty: uncertainty[i],
            lower: param.lower,
            upper: param.upper,
            at_bound: at_bound[i],
        })
        .collect();
    let keys: Vec<String> = params.iter().map(|p| p.key.clone()).collect();
    Ok(GroupFit {
        correlations: verdict::correlations(&columns, &keys, &at_bound),
        params,
        values,
        replays: group.replays.load(Ordering::Relaxed),
        iterations,
        starts: start.starts,
    })
}

/// The base scenario with the fitted plant, named and described as fitted.
pub fn fitted_scenario(base: &Scenario, identification: &Identification, source_name: &str) -> Scenario {
    let mut scenario = base.clone();
    scenario.plant = identification.fitted_plant;
    scenario.name = format!("{}-fitted", base.name);
    let keys: Vec<&str> = identification.values.iter().map(|v| v.key.as_str()).collect();
    scenario.description = format!(
        "{} Plant fitted by `handoff identify` to {source_name} ({} samples): {}.",
        base.description,
        identification.samples,
        keys.join(", ")
    );
    scenario
}
