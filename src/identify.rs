//! Plant identification from a recorded trace (`handoff identify`): the simulated gantry's
//! parameters that make it move as the logged machine moved.
//!
//! The fit is an output-error fit. The logged commanded torques (`tau`) and the logged F/T
//! readings (`F_h_raw`) are replayed, open loop, into the simulated plant ([`crate::sim::plant`]); the
//! cost is the squared difference between the replayed and the logged positions (`x`). The trace
//! is cut into segments of [`FitOptions::segment_s`]; each segment starts from the logged
//! position, the logged speed (a central difference of the positions) and the torques already in
//! the actuation delay line, so a small force error cannot accumulate over the whole log. The
//! optimiser is argmin's Nelder–Mead, inside the bounds given per parameter.
//!
//! Parameters of one axis only move that axis (the axes are decoupled in free space), so the
//! parameters of each axis are fitted on that axis' residual alone, the three fits in parallel.
//! A scalar parameter (e.g. `payload_kg`) couples the axes; with one among them everything is
//! fitted jointly on the residuals of all axes, each axis weighted by the inverse of its logged
//! position variance.
//!
//! Uncertainty: with SSE(θ) the fitted cost, σ̂² = SSE(θ̂) / (n − p) the residual variance and H
//! the finite-difference Hessian of SSE at θ̂, cov θ̂ ≈ 2 σ̂² H⁻¹ (the Gauss–Newton covariance:
//! H ≈ 2 JᵀJ). The residuals of a replay are correlated from sample to sample, so this is a lower
//! bound of the real spread; it says how sharply the log pins each value, not a confidence interval.
//!
//! When `coulomb_friction_n.<axis>` is fitted and `static_friction_n.<axis>` is not, the static
//! level follows it at the base scenario's ratio F_s / F_c (it must never lie below F_c).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use serde::Serialize;

use crate::axes::{AXIS_NAMES, Axes};
use crate::record::Record;
use crate::signals::ActuatorCommand;
use crate::signals::HandInput;
use crate::sim::plant::Plant;
use crate::sim::plant::params::{PLANT_SPECS, PlantParams};
use crate::sim::scenario::Scenario;

/// Why an identification could not be done.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    #[error("{source_name}: {message}")]
    Trace { source_name: String, message: String },
    #[error("--fit {key}: {message}")]
    Fit { key: String, message: String },
    #[error("optimiser: {0}")]
    Optimiser(String),
    #[error("cancelled")]
    Cancelled,
}

/// The channels of a trace that identification uses, one entry per sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    pub time_s: Vec<f64>,
    /// Measured position x (encoder).
    pub position_m: Vec<Axes>,
    /// Commanded motor torque τ of the sample (the plant applies it after its actuation delay).
    pub torque_nm: Vec<Axes>,
    /// The F/T reading of the sample as the machine reported it (`F_h_raw`).
    pub human_force_n: Vec<Axes>,
}

/// The CSV columns a trace must have, per axis `x`, `y`, `z` (see docs/identify.md).
pub const REQUIRED_COLUMNS: [&str; 3] = ["x", "tau", "F_h_raw"];

impl Trace {
    /// The trace of a recorded run.
    pub fn from_record(record: &Record) -> Self {
        let samples = &record.samples;
        Self {
            time_s: samples.iter().map(|s| s.time_s).collect(),
            position_m: samples.iter().map(|s| s.controller.position_m).collect(),
            torque_nm: samples.iter().map(|s| s.controller.torque_nm).collect(),
            human_force_n: samples.iter().map(|s| s.measurement.human_force_n).collect(),
        }
    }

    /// Parses a CSV as `run --csv` writes it: a header of `name [unit]` fields, comma-separated
    /// numbers, `#` comment lines. Columns other than `time`, `x_*`, `tau_*` and `F_h_raw_*` are
    /// ignored; their order does not matter.
    pub fn from_csv(text: &str, source_name: &str) -> Result<Self, IdentifyError> {
        let error = |message: String| IdentifyError::Trace {
            source_name: source_name.into(),
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
        let (_, header) = lines.next().ok_or_else(|| error("empty file, no header".into()))?;
        let names: Vec<&str> = header
            .split(',')
            .map(|f| f.split(" [").next().unwrap_or(f).trim())
            .collect();
        let column = |name: &str| {
            names.iter().position(|n| *n == name).ok_or_else(|| {
                error(format!(
                    "no column `{name}` (see docs/identify.md for the columns a log needs)"
                ))
            })
        };
        let time = column("time")?;
        let mut axis_columns = BTreeMap::new();
        for channel in REQUIRED_COLUMNS {
            let mut indices = [0; 3];
            for (axis, slot) in AXIS_NAMES.iter().zip(&mut indices) {
                *slot = column(&format!("{channel}_{axis}"))?;
            }
            axis_columns.insert(channel, indices);
        }
        let mut trace = Trace::default();
        for (line_index, line) in lines {
            let fields: Vec<&str> = line.split(',').collect();
            let value = |i: usize| -> Result<f64, IdentifyError> {
                let field = fields.get(i).map(|f| f.trim()).unwrap_or("");
                field.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                    error(format!(
                        "line {}: column `{}` = `{field}` is not a finite number",
                        line_index + 1,
                        names[i]
                    ))
                })
            };
            let axes = |channel: &str| -> Result<Axes, IdentifyError> {
                let [a, b, c] = axis_columns[channel];
                Ok(Axes::new(value(a)?, value(b)?, value(c)?))
            };
            trace.time_s.push(value(time)?);
            trace.position_m.push(axes("x")?);
            trace.torque_nm.push(axes("tau")?);
            trace.human_force_n.push(axes("F_h_raw")?);
        }
        trace.check(source_name)?;
        Ok(trace)
    }

    /// Reads and parses a CSV file (a trace may be far larger than a preset: no size limit
    /// beyond memory).
    pub fn load(path: &std::path::Path) -> Result<(String, Self), IdentifyError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| IdentifyError::Trace {
            source_name: name.clone(),
            message: format!("cannot read: {e}"),
        })?;
        let trace = Self::from_csv(&text, &name)?;
        Ok((name, trace))
    }

    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    /// The sample time: the median spacing of the time column.
    pub fn sample_time_s(&self) -> f64 {
        let mut steps: Vec<f64> = self.time_s.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_by(f64::total_cmp);
        steps.get(steps.len() / 2).copied().unwrap_or(0.0)
    }

    fn check(&self, source_name: &str) -> Result<(), IdentifyError> {
        let error = |message: String| IdentifyError::Trace {
            source_name: source_name.into(),
            message,
        };
        if self.len() < 100 {
            return Err(error(format!(
                "{} samples; a fit needs at least 100 (a few seconds of excitation)",
                self.len()
            )));
        }
        let dt = self.sample_time_s();
        if dt.is_nan() || dt <= 0.0 {
            return Err(error("the time column does not increase".into()));
        }
        if let Some(k) = self
            .time_s
            .windows(2)
            .position(|w| ((w[1] - w[0]) - dt).abs() > 0.01 * dt)
        {
            return Err(error(format!(
                "samples {k} and {} are {:.6} s apart, not the sample time {dt:.6} s: the replay needs an evenly sampled log without gaps",
                k + 1,
                self.time_s[k + 1] - self.time_s[k]
            )));
        }
        Ok(())
    }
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
    spec_index: usize,
}

impl FitParam {
    fn get(&self, plant: &PlantParams) -> f64 {
        (PLANT_SPECS[self.spec_index].get)(plant)[self.axis.unwrap_or(0)]
    }

    fn set(&self, plant: &mut PlantParams, value: f64) {
        (PLANT_SPECS[self.spec_index].get_mut)(plant)[self.axis.unwrap_or(0)] = value;
    }
}

/// Parses `--fit KEY[=LO..HI]`: KEY is a plant field (`plant.` optional), a per-axis one without
/// its axis standing for all three; the bounds default to the spec table's range.
pub fn parse_fit(text: &str, base: &PlantParams) -> Result<Vec<FitParam>, IdentifyError> {
    let (key, range) = match text.split_once('=') {
        Some((k, r)) => (k.trim(), Some(r.trim())),
        None => (text.trim(), None),
    };
    let fail = |message: String| IdentifyError::Fit {
        key: key.into(),
        message,
    };
    let path = key.strip_prefix("plant.").unwrap_or(key);
    let mut found = Vec::new();
    if let Some(index) = PLANT_SPECS.iter().position(|s| s.path == path) {
        let spec = &PLANT_SPECS[index];
        let count = (spec.get)(base).len();
        for axis in 0..count {
            found.push((index, (count > 1).then_some(axis)));
        }
    } else if let Some((spec, axis)) = crate::spec::find(PLANT_SPECS, base, path) {
        let index = PLANT_SPECS
            .iter()
            .position(|s| std::ptr::eq(s, spec))
            .expect("from the table");
        found.push((index, Some(axis)));
    } else {
        return Err(fail(
            "not a numeric plant field (see `handoff params` for the `plant.` paths)".into(),
        ));
    }
    let spec = &PLANT_SPECS[found[0].0];
    let (lower, upper) = spec.search_bounds(range).map_err(fail)?;
    Ok(found
        .into_iter()
        .map(|(spec_index, axis)| FitParam {
            key: match axis {
                Some(a) => format!("plant.{}.{}", PLANT_SPECS[spec_index].path, AXIS_NAMES[a]),
                None => format!("plant.{}", PLANT_SPECS[spec_index].path),
            },
            lower,
            upper,
            axis,
            spec_index,
        })
        .collect())
}

/// How the fit runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions {
    /// Length of a replay segment; each starts from the logged state. 0 replays the whole log
    /// in one piece from its first sample (the machine at rest there).
    pub segment_s: f64,
    /// Most Nelder–Mead iterations per fit.
    pub max_iterations: u64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            segment_s: 1.0,
            max_iterations: 400,
        }
    }
}

/// One fitted value.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FittedValue {
    pub key: String,
    pub initial: f64,
    pub fitted: f64,
    /// One standard deviation from the cost's curvature (`None` where the cost is flat or not
    /// convex at the optimum, or the value sits on a bound).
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
}

/// What `identify` gives.
#[derive(Clone, Debug, Serialize)]
pub struct Identification {
    pub values: Vec<FittedValue>,
    pub residuals: Vec<AxisResidual>,
    pub samples: usize,
    pub cost_evaluations: u64,
    pub segment_s: f64,
    #[serde(skip)]
    pub fitted_plant: PlantParams,
}

/// The hand of a replay: it applies `force_n` to the holder at `holder_m`, whatever the holder
/// does within the sample (a spring of 1 µN/m stretched to the force: within a sample's travel the
/// force changes by less than a nanonewton).
fn replay_hand(force_n: &Axes, holder_m: &Axes) -> HandInput {
    const SOFT_N_PER_M: f64 = 1e-6;
    HandInput {
        reference_position_m: holder_m + force_n / SOFT_N_PER_M,
        reference_velocity_m_per_s: Axes::zeros(),
        engagement: 1.0,
        stiffness_n_per_m: SOFT_N_PER_M,
        damping_ns_per_m: 0.0,
        max_force_n: f64::INFINITY,
    }
}

/// The positions the simulated plant with `plant` takes when the trace's torques and forces are
/// replayed into it (segment by segment, see the module documentation). Entry k is the position
/// at sample k; each segment's first entry is the logged one.
pub fn replay(plant: &PlantParams, trace: &Trace, segment_s: f64) -> Vec<Axes> {
    let n = trace.len();
    let dt = trace.sample_time_s();
    let segment = if segment_s > 0.0 {
        ((segment_s / dt).round() as usize).max(2)
    } else {
        n
    };
    let mut params = *plant;
    params.sensor.noise_std_n = 0.0;
    let delay = params.actuation_delay_samples as usize;
    let command = |k: usize| ActuatorCommand {
        joint_torque_nm: trace.torque_nm[k],
        enable: true,
    };
    let mut out = trace.position_m.clone();
    let mut start = 0;
    while start + 1 < n {
        let mut sim = Plant::new(params, trace.position_m[start], 0);
        if start > 0 {
            let (a, b) = (start.saturating_sub(2), (start + 2).min(n - 1));
            let velocity = (trace.position_m[b] - trace.position_m[a]) / ((b - a) as f64 * dt);
            let recent: Vec<ActuatorCommand> = (1..=delay.min(start)).map(|d| command(start - d)).collect();
            sim.set_motion_state(&trace.position_m[start], &velocity, &recent);
        }
        let end = (start + segment).min(n - 1);
        for k in start..end {
            // The F/T reading at the end of the interval: the hand force over it, lagged only by
            // the sensor's own filter.
            let hand = replay_hand(&trace.human_force_n[k + 1], &sim.truth().position_m);
            sim.advance(&command(k), &hand, dt);
            out[k + 1] = sim.truth().position_m;
        }
        start = end;
    }
    out
}

/// Squared replay error per axis, summed over the samples.
fn sse(replayed: &[Axes], trace: &Trace) -> Axes {
    let mut sum = Axes::zeros();
    for (r, x) in replayed.iter().zip(&trace.position_m) {
        let e = r - x;
        sum += e.component_mul(&e);
    }
    sum
}

/// The cost of one fit group: its parameters, which axes' residuals count and with what weight.
#[derive(Clone)]
struct GroupCost<'a> {
    base: PlantParams,
    params: Vec<FitParam>,
    /// Base value of each parameter, the unit of the optimiser's coordinates.
    scale: Vec<f64>,
    weights: Axes,
    trace: &'a Trace,
    segment_s: f64,
    evaluations: &'a std::sync::atomic::AtomicU64,
    watch: &'a Watch<'a>,
    /// Calls of the optimiser's cost function, evaluated or not.
    calls: &'a AtomicU64,
}

impl GroupCost<'_> {
    fn plant_at(&self, values: &[f64]) -> PlantParams {
        let mut plant = self.base;
        for (param, value) in self.params.iter().zip(values) {
            param.set(&mut plant, value.clamp(param.lower, param.upper));
            tie_static_friction(&mut plant, &self.base, param, &self.params);
        }
        plant
    }

    /// Weighted SSE at the physical values `values` (clamped to the bounds, with a penalty that
    /// grows with the distance outside, so the simplex is pushed back in).
    fn cost_at(&self, values: &[f64]) -> f64 {
        self.evaluations.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.watch.evaluated();
        let plant = self.plant_at(values);
        if plant.validate().is_err() {
            return f64::MAX;
        }
        let e = sse(&replay(&plant, self.trace, self.segment_s), self.trace);
        let base = e.dot(&self.weights);
        let outside: f64 = self
            .params
            .iter()
            .zip(values)
            .map(|(p, v)| ((p.lower - v).max(0.0) + (v - p.upper).max(0.0)) / (p.upper - p.lower))
            .sum();
        base * (1.0 + 1e3 * outside)
    }

    fn to_values(&self, coordinates: &[f64]) -> Vec<f64> {
        coordinates.iter().zip(&self.scale).map(|(u, s)| u * s).collect()
    }
}

impl CostFunction for GroupCost<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, coordinates: &Self::Param) -> Result<f64, argmin::core::Error> {
        // The cancel flag ends the optimiser through the cost function's error, except in the
        // first simplex: Nelder–Mead's init unwraps those costs (an error would panic), so an
        // unevaluated vertex gets the worst cost and the first step's error ends the run.
        let call = self.calls.fetch_add(1, Ordering::Relaxed) + 1;
        if self.watch.cancelled() {
            if call <= self.params.len() as u64 + 1 {
                return Ok(f64::MAX);
            }
            return Err(argmin::core::Error::msg("cancelled"));
        }
        Ok(self.cost_at(&self.to_values(coordinates)))
    }
}

/// F_s follows a fitted F_c at the base ratio when it is not fitted itself.
fn tie_static_friction(plant: &mut PlantParams, base: &PlantParams, param: &FitParam, all: &[FitParam]) {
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

/// A fit's link to whoever waits for it: the cancel flag, and the count of cost evaluations so
/// far over every group (the fits run in parallel) reported after each one.
struct Watch<'a> {
    cancel: &'a AtomicBool,
    evaluations: AtomicU64,
    on_progress: &'a (dyn Fn(u64) + Sync),
}

impl Watch<'_> {
    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    fn evaluated(&self) {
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

/// [`identify`] that stops with [`IdentifyError::Cancelled`] soon after `cancel` is set (within
/// one cost evaluation per group) and calls `on_progress` with the number of cost evaluations so
/// far after each (from the fitting threads).
pub fn identify_cancellable(
    base: &Scenario,
    trace: &Trace,
    params: &[FitParam],
    options: &FitOptions,
    cancel: &AtomicBool,
    on_progress: &(dyn Fn(u64) + Sync),
) -> Result<Identification, IdentifyError> {
    use rayon::prelude::*;
    let watch = Watch {
        cancel,
        evaluations: AtomicU64::new(0),
        on_progress,
    };
    if params.is_empty() {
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
    let logged_var = {
        let n = trace.len() as f64;
        let mean = trace.position_m.iter().sum::<Axes>() / n;
        trace
            .position_m
            .iter()
            .map(|x| (x - mean).component_mul(&(x - mean)))
            .sum::<Axes>()
            / n
    };
    // Groups: one per axis, or one joint group when a scalar couples the axes.
    let groups: Vec<(Vec<FitParam>, Axes)> = if params.iter().any(|p| p.axis.is_none()) {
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
    };
    let fits = groups
        .into_par_iter()
        .map(|(group, weights)| fit_group(base.plant, trace, group, weights, options, &watch))
        .collect::<Result<Vec<_>, _>>()?;
    if watch.cancelled() {
        return Err(IdentifyError::Cancelled);
    }
    let mut fitted_plant = base.plant;
    let mut values = Vec::new();
    let mut evaluations = 0;
    for (fit_params, fit_values, evals) in fits {
        for param in &fit_params {
            let value = fit_values.iter().find(|v| v.key == param.key).expect("fitted").fitted;
            param.set(&mut fitted_plant, value);
            tie_static_friction(&mut fitted_plant, &base.plant, param, params);
        }
        values.extend(fit_values);
        evaluations += evals;
    }
    values.sort_by_key(|v| params.iter().position(|p| p.key == v.key));
    let before = sse(&replay(&base.plant, trace, options.segment_s), trace);
    let after = sse(&replay(&fitted_plant, trace, options.segment_s), trace);
    let n = trace.len() as f64;
    let residuals = (0..3)
        .map(|axis| AxisResidual {
            axis: AXIS_NAMES[axis],
            rms_before_m: (before[axis] / n).sqrt(),
            rms_after_m: (after[axis] / n).sqrt(),
            logged_std_m: logged_var[axis].sqrt(),
        })
        .collect();
    Ok(Identification {
        values,
        residuals,
        samples: trace.len(),
        cost_evaluations: evaluations,
        segment_s: options.segment_s,
        fitted_plant,
    })
}

type GroupFit = (Vec<FitParam>, Vec<FittedValue>, u64);

fn fit_group(
    base: PlantParams,
    trace: &Trace,
    params: Vec<FitParam>,
    weights: Axes,
    options: &FitOptions,
    watch: &Watch,
) -> Result<GroupFit, IdentifyError> {
    let initial: Vec<f64> = params.iter().map(|p| p.get(&base).clamp(p.lower, p.upper)).collect();
    let scale: Vec<f64> = params
        .iter()
        .zip(&initial)
        .map(|(p, v)| if *v != 0.0 { v.abs() } else { 0.1 * (p.upper - p.lower) })
        .collect();
    let evaluations = std::sync::atomic::AtomicU64::new(0);
    let calls = AtomicU64::new(0);
    let problem = GroupCost {
        base,
        params: params.clone(),
        scale: scale.clone(),
        weights,
        trace,
        segment_s: options.segment_s,
        evaluations: &evaluations,
        watch,
        calls: &calls,
    };
    let start: Vec<f64> = initial.iter().zip(&scale).map(|(v, s)| v / s).collect();
    // The first simplex: the base values and each one moved by 10 %.
    let mut simplex = vec![start.clone()];
    for i in 0..start.len() {
        let mut vertex = start.clone();
        vertex[i] *= 1.1;
        if vertex[i] == 0.0 {
            vertex[i] = 0.1;
        }
        simplex.push(vertex);
    }
    let initial_cost = problem.cost_at(&initial).max(f64::MIN_POSITIVE);
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-12 * initial_cost)
        .map_err(|e| IdentifyError::Optimiser(e.to_string()))?;
    let result = Executor::new(problem.clone(), solver)
        .configure(|state| state.max_iters(options.max_iterations))
        .run()
        .map_err(|e| {
            if watch.cancelled() {
                IdentifyError::Cancelled
            } else {
                IdentifyError::Optimiser(e.to_string())
            }
        })?;
    let best = result
        .state()
        .get_best_param()
        .cloned()
        .ok_or_else(|| IdentifyError::Optimiser("no best point".into()))?;
    let best_values: Vec<f64> = problem
        .to_values(&best)
        .iter()
        .zip(&params)
        .map(|(v, p)| v.clamp(p.lower, p.upper))
        .collect();
    let uncertainty = curvature_uncertainty(&problem, &best_values, trace.len());
    let values = params
        .iter()
        .zip(&best_values)
        .enumerate()
        .map(|(i, (p, v))| {
            let at_bound = (*v - p.lower).abs() <= 1e-9 * (p.upper - p.lower)
                || (*v - p.upper).abs() <= 1e-9 * (p.upper - p.lower);
            FittedValue {
                key: p.key.clone(),
                initial: initial[i],
                fitted: *v,
                uncertainty: if at_bound {
                    None
                } else {
                    uncertainty.as_ref().map(|u| u[i])
                },
                lower: p.lower,
                upper: p.upper,
                at_bound,
            }
        })
        .collect();
    let evaluations = evaluations.load(std::sync::atomic::Ordering::Relaxed);
    Ok((params, values, evaluations))
}

/// One standard deviation per parameter, sqrt(diag(2 σ̂² H⁻¹)) with H the central-difference
/// Hessian of the cost at `at`; `None` when H is not positive definite.
fn curvature_uncertainty(problem: &GroupCost, at: &[f64], samples: usize) -> Option<Vec<f64>> {
    let p = at.len();
    let steps: Vec<f64> = at
        .iter()
        .zip(&problem.params)
        .map(|(v, param)| (1e-3 * v.abs()).max(1e-6 * (param.upper - param.lower)))
        .collect();
    let cost = |delta: &[(usize, f64)]| {
        let mut point = at.to_vec();
        for &(i, d) in delta {
            point[i] += d;
        }
        problem.cost_at(&point)
    };
    let center = cost(&[]);
    let mut hessian = nalgebra::DMatrix::zeros(p, p);
    for i in 0..p {
        let hi = steps[i];
        hessian[(i, i)] = (cost(&[(i, hi)]) - 2.0 * center + cost(&[(i, -hi)])) / (hi * hi);
        for j in 0..i {
            let hj = steps[j];
            let value = (cost(&[(i, hi), (j, hj)]) - cost(&[(i, hi), (j, -hj)]) - cost(&[(i, -hi), (j, hj)])
                + cost(&[(i, -hi), (j, -hj)]))
                / (4.0 * hi * hj);
            hessian[(i, j)] = value;
            hessian[(j, i)] = value;
        }
    }
    let dof = samples.saturating_sub(p).max(1) as f64;
    let variance = center / dof;
    let inverse = hessian.cholesky()?.inverse();
    Some(
        (0..p)
            .map(|i| (2.0 * variance * inverse[(i, i)]).max(0.0).sqrt())
            .collect(),
    )
}

/// The logged and replayed positions of every sample as CSV text, `time [s],x_log_x [m],
/// x_replay_x [m],...`.
pub fn replay_csv(trace: &Trace, replayed: &[Axes]) -> String {
    use std::fmt::Write as _;
    let mut text = String::from("time [s]");
    for axis in AXIS_NAMES {
        let _ = write!(text, ",x_log_{axis} [m],x_replay_{axis} [m]");
    }
    text.push('\n');
    for (k, (x, r)) in trace.position_m.iter().zip(replayed).enumerate() {
        let _ = write!(text, "{}", trace.time_s[k]);
        for axis in 0..3 {
            let _ = write!(text, ",{},{}", x[axis], r[axis]);
        }
        text.push('\n');
    }
    text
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
