//! Robust gain tuning (`handoff tune`): controller parameters that make the transition best in
//! the worst case over a grid of scenario variations.
//!
//! A candidate is a preset with the tuned parameters set. Its cost is the worst case, over the
//! grid points times the training operators of a population ([`TuneOperators`]; none: the
//! scenario's scripted operator), of the weighted sum of the first switch's transition metrics ([`crate::eval::metrics`],
//! on the estimate or on the truth):
//!
//! ```text
//! cost(point) = w_drop · force drop [N] + w_overshoot · force overshoot [N]
//!             + w_settling · settling time [s] + w_error · steady-state error [N]
//!             + w_position · position overshoot [mm]
//! ```
//!
//! A settling time that never came counts as the whole AutM window. A candidate is infeasible
//! when any point's verdict is not stable ([`crate::eval::verdict`]), a run stops on a fault, or a
//! point has no switch to AutM or no contact to measure. The optimiser is argmin's Nelder–Mead
//! over the parameters normalised to their bounds (the spec table's range unless given),
//! starting from the base preset; it stops after the evaluation budget or when cancelled, and the
//! best feasible candidate so far is the result. Grid points are run in parallel (rayon).
//!
//! A search may run on a coarser plant step than the scenario's ([`SearchOptions`]), which is
//! faster and a little less accurate (see the sub-step study in docs/performance.md). The few best
//! candidates it found are then run again at the scenario's own step, and only those runs, with
//! the base preset's, decide the result and its report: what `tune` prints and writes is never
//! a coarse-step number.
//!
//! Operators held out of the search are run afterwards with the base preset and with the
//! result ([`HeldOutReport`]): a result worse than its start there has overfitted the operators
//! it was tuned on, and `handoff tune` says so (a warning and exit status 3).

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;
use serde::Serialize;

use crate::common::files::FileError;
use crate::common::spec::SearchKey;
use crate::control::ControllerKind;
use crate::eval::experiments::RunSummary;
use crate::eval::metrics::{SignalSource, TransitionMetrics};
use crate::eval::shared_approach;
use crate::params::{CONTROLLER_SPECS, ControllerParams, Preset};
use crate::sim::plant::Integrator;
use crate::sim::population::{OperatorPopulation, OperatorSample};
use crate::sim::scenario::RunSetup;

/// Why a tune could not start.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    #[error("--param {key}: {message}")]
    Param { key: String, message: String },
    #[error("--grid {axis}: {message}")]
    Grid { axis: String, message: String },
    #[error("--objective {0}")]
    Objective(String),
    #[error(transparent)]
    File(#[from] FileError),
    #[error("optimiser: {0}")]
    Optimiser(String),
    #[error("{option}: {message}")]
    Search { option: &'static str, message: String },
}

/// One tuned controller parameter: an element of the controller's spec table and its bounds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TuneParam {
    /// Element path, e.g. `controller.outer.alpha_transition_per_n.z`.
    pub key: String,
    pub lower: f64,
    pub upper: f64,
    #[serde(skip)]
    spec_index: usize,
    #[serde(skip)]
    element: usize,
}

impl TuneParam {
    fn get(&self, params: &ControllerParams) -> f64 {
        CONTROLLER_SPECS[self.spec_index].element(params, self.element)
    }

    fn set(&self, params: &mut ControllerParams, value: f64) {
        // A search runs over real fields only (`parse_search_key`), which take any number.
        let set = CONTROLLER_SPECS[self.spec_index].set_element(params, self.element, value);
        debug_assert!(set.is_ok(), "a tuned field is real");
    }
}

/// Parses `--param KEY[=LO..HI]` (`controller.` optional; a per-axis field without its axis
/// stands for all three); the bounds default to the spec table's range.
pub fn parse_param(text: &str, base: &ControllerParams) -> Result<Vec<TuneParam>, TuneError> {
    let search = crate::common::spec::parse_search_key(text, "controller.", CONTROLLER_SPECS, base)
        .map_err(|(key, message)| TuneError::Param { key, message })?;
    Ok(search
        .elements
        .iter()
        .map(|&(spec_index, axis)| TuneParam {
            key: SearchKey::element_key(CONTROLLER_SPECS, "controller.", (spec_index, axis)),
            lower: search.lower,
            upper: search.upper,
            spec_index,
            element: axis.unwrap_or(0),
        })
        .collect())
}

/// The weights of the cost; see the module documentation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Objective {
    pub drop: f64,
    pub overshoot: f64,
    pub settling: f64,
    pub error: f64,
    pub position: f64,
}

impl Default for Objective {
    fn default() -> Self {
        Self {
            drop: 1.0,
            overshoot: 1.0,
            settling: 1.0,
            error: 1.0,
            position: 0.0,
        }
    }
}

impl Objective {
    /// Parses `drop=1,overshoot=1,settling=1,error=1[,position=0]`; unnamed weights are 0.
    pub fn parse(text: &str) -> Result<Self, TuneError> {
        let mut objective = Objective {
            drop: 0.0,
            overshoot: 0.0,
            settling: 0.0,
            error: 0.0,
            position: 0.0,
        };
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (name, value) = part
                .split_once('=')
                .ok_or_else(|| TuneError::Objective(format!("`{part}` is not NAME=WEIGHT")))?;
            let weight: f64 = value
                .trim()
                .parse()
                .ok()
                .filter(|w: &f64| w.is_finite() && *w >= 0.0)
                .ok_or_else(|| TuneError::Objective(format!("`{value}` is not a weight ≥ 0")))?;
            let slot = match name.trim() {
                "drop" => &mut objective.drop,
                "overshoot" => &mut objective.overshoot,
                "settling" => &mut objective.settling,
                "error" => &mut objective.error,
                "position" => &mut objective.position,
                other => {
                    return Err(TuneError::Objective(format!(
                        "unknown term `{other}` (drop, overshoot, settling, error, position)"
                    )));
                }
            };
            *slot = weight;
        }
        if objective.drop + objective.overshoot + objective.settling + objective.error + objective.position <= 0.0 {
            return Err(TuneError::Objective("every weight is 0: nothing to minimise".into()));
        }
        Ok(objective)
    }

    /// The weighted sum of one transition's metrics, or why it cannot be scored.
    pub fn score(&self, m: &TransitionMetrics) -> Result<f64, String> {
        let drop = m.force_drop_n.ok_or("no contact force to measure at the switch")?;
        let overshoot = m.force_overshoot_n.ok_or("no force overshoot measured")?;
        let error = m.steady_state_error_n.ok_or("no steady-state error measured")?;
        let settling = m.settling_time_s.unwrap_or(m.window_s);
        Ok(self.drop * drop
            + self.overshoot * overshoot
            + self.settling * settling
            + self.error * error
            + self.position * m.position_overshoot_mm)
    }
}

/// The product of the `--grid KEY=V1,V2,...` axes (scenario or controller paths, as `--set`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Grid {
    pub axes: Vec<(String, Vec<String>)>,
}

/// Most points a tuning grid may have: every candidate runs all of them.
pub const MAX_TUNE_GRID_POINTS: usize = 256;

impl Grid {
    pub fn parse(axes: &[String], base: &RunSetup) -> Result<Self, TuneError> {
        let mut grid = Grid::default();
        for axis in axes {
            let fail = |message: String| TuneError::Grid {
                axis: axis.clone(),
                message,
            };
            let (key, values) = crate::sim::scenario::parse_grid_axis(axis).map_err(|m| fail(m.into()))?;
            let key = key.as_str();
            if grid.axes.iter().any(|(k, _)| k == key.trim()) {
                return Err(fail("the key is given twice".into()));
            }
            grid.axes.push((key.trim().to_string(), values));
        }
        if grid.len() > MAX_TUNE_GRID_POINTS {
            return Err(TuneError::Grid {
                axis: axes.join(" "),
                message: format!("{} points, more than {MAX_TUNE_GRID_POINTS}", grid.len()),
            });
        }
        // Each point is judged whole, as the search will run it: a pair valid only together
        // (B_min with B_0) is accepted, a point invalid as a whole refused before any run.
        for index in 0..grid.len() {
            base.clone()
                .set_all(grid.point(index).iter().map(|a| ("--grid", a.as_str())))?;
        }
        Ok(grid)
    }

    /// Number of points (1 for an empty grid: the base scenario alone); `usize::MAX` for a
    /// product too large to count, which [`Grid::parse`] refuses.
    pub fn len(&self) -> usize {
        self.axes
            .iter()
            .try_fold(1usize, |n, (_, v)| n.checked_mul(v.len()))
            .unwrap_or(usize::MAX)
    }

    pub fn is_empty(&self) -> bool {
        false
    }

    /// Point `index`, first axis slowest: the `KEY=VALUE` assignments.
    pub fn point(&self, mut index: usize) -> Vec<String> {
        let mut point = vec![String::new(); self.axes.len()];
        for (slot, (key, values)) in point.iter_mut().zip(&self.axes).rev() {
            *slot = format!("{key}={}", values[index % values.len()]);
            index /= values.len();
        }
        point
    }
}

/// The outcome of one grid point for one preset.
#[derive(Clone, Debug, Serialize)]
pub struct PointResult {
    pub point: Vec<String>,
    /// The weighted cost, `None` when the point is infeasible.
    pub cost: Option<f64>,
    pub stable: bool,
    /// Why the point is infeasible, in words.
    pub infeasible: Option<String>,
    pub metrics: Option<TransitionMetrics>,
}

/// A candidate preset over the whole grid.
#[derive(Clone, Debug, Serialize)]
pub struct GridResult {
    /// Worst case over the points, `None` when any point is infeasible.
    pub worst_cost: Option<f64>,
    pub points: Vec<PointResult>,
}

/// What to tune, against what.
#[derive(Clone, Debug)]
pub struct TuneSpec {
    pub base: RunSetup,
    pub params: Vec<TuneParam>,
    pub grid: Grid,
    pub objective: Objective,
    pub measure: SignalSource,
    /// Most candidate evaluations (each runs every grid point).
    pub budget: u64,
    pub search: SearchOptions,
    /// The operators the cost is taken over (times the grid), and those held out.
    pub operators: TuneOperators,
}

/// The operators a tune is robust over, and those it never optimises on.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct TuneOperators {
    /// Every candidate runs each of these on every grid point; empty: the scenario's own
    /// scripted operator.
    pub training: Vec<OperatorSample>,
    /// Never run during the search: the base preset and the result are compared on them
    /// afterwards ([`HeldOutReport`]).
    pub held_out: Vec<OperatorSample>,
}

/// Operators a tune trains on by default (`handoff tune`, the window's Suggest gains).
pub const DEFAULT_TRAINING_OPERATORS: usize = 8;
/// Operators a tune holds out by default.
pub const DEFAULT_HELD_OUT_OPERATORS: usize = 8;

impl TuneOperators {
    /// Operators `0 ..< training` of `seed` to train on and the next `held_out` to hold out:
    /// disjoint streams of the same population.
    pub fn from_population(population: &OperatorPopulation, seed: u64, training: usize, held_out: usize) -> Self {
        Self {
            training: population.operators(seed, 0..training),
            held_out: population.operators(seed, training..training + held_out),
        }
    }
}

/// The base preset and the result on the held-out operators (times the grid).
#[derive(Clone, Debug, Serialize)]
pub struct HeldOutReport {
    pub operators: usize,
    pub before: GridResult,
    pub after: GridResult,
    /// The result's worst-case cost is above the base's on the held-out operators, or it is
    /// infeasible there where the base is not: the search overfitted its training operators.
    pub worse: bool,
}

/// The base and the tuned controller on `spec`'s held-out operators; `None` without any.
pub fn held_out_report(spec: &TuneSpec, base: &ControllerParams, tuned: &ControllerParams) -> Option<HeldOutReport> {
    let held_out = &spec.operators.held_out;
    if held_out.is_empty() {
        return None;
    }
    let before = evaluate_over(spec, base, &[], held_out);
    let after = evaluate_over(spec, tuned, &[], held_out);
    let worse = match (before.worst_cost, after.worst_cost) {
        (Some(before), Some(after)) => after > before,
        (Some(_), None) => true,
        (None, _) => false,
    };
    Some(HeldOutReport {
        operators: held_out.len(),
        before,
        after,
        worse,
    })
}

/// How the optimiser searches.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SearchOptions {
    /// `plant.substep_s` of every grid point during the search, `None` for the scenario's own.
    /// It must pass the plant's checks (the bristle mode resolved, see `sim::plant::params`).
    pub plant_substep_s: Option<f64>,
    /// `plant.integrator` of every grid point during the search, `None` for the scenario's own.
    pub plant_integrator: Option<Integrator>,
    /// Nelder–Mead ends when the standard deviation of its simplex' worst-case costs falls below
    /// this (≥ 0); 0 spends the whole budget.
    pub stop_spread: f64,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            plant_substep_s: None,
            plant_integrator: None,
            stop_spread: DEFAULT_STOP_SPREAD,
        }
    }
}

/// Nelder–Mead's default end: the simplex' costs agree to 1e-6 (standard deviation).
pub const DEFAULT_STOP_SPREAD: f64 = 1e-6;

/// Sub-steps a control sample of the window's quick search, velocity Verlet (the CLI's
/// `--search-substep` and `--search-integrator` take any): 4 instead of the shipped scenarios' 6,
/// whose closed-loop metrics stay within the fine steps' own scatter (3.9 % at worst, every
/// verdict the converged run's: docs/performance.md) at about two thirds of the plant's CPU.
pub const QUICK_SEARCH_SUBSTEPS: f64 = 4.0;

impl SearchOptions {
    /// A search on velocity Verlet at [`QUICK_SEARCH_SUBSTEPS`] sub-steps a sample of
    /// `sample_time_s`.
    pub fn quick(sample_time_s: f64) -> Self {
        Self {
            // A hair above T / n, so that the plant's ceil(T / h) is n and not n + 1 by rounding.
            plant_substep_s: Some(sample_time_s / QUICK_SEARCH_SUBSTEPS * (1.0 + 1e-9)),
            plant_integrator: Some(Integrator::VelocityVerlet),
            ..Self::default()
        }
    }

    /// Whether the search runs on another plant than the scenario's (its best candidates are then
    /// run again on the scenario's).
    pub fn on_another_plant(&self) -> bool {
        self.plant_substep_s.is_some() || self.plant_integrator.is_some()
    }

    /// The assignments that make a grid point's plant the search's, with the option each comes
    /// from; empty when the search runs on the scenario's own plant.
    fn plant_assignments(&self) -> Vec<(&'static str, String)> {
        let mut assignments = Vec::new();
        if let Some(step_s) = self.plant_substep_s {
            assignments.push(("--search-substep", format!("plant.substep_s={step_s}")));
        }
        if let Some(integrator) = self.plant_integrator {
            let name = serde_json::to_value(integrator).expect("an integrator serializes");
            let name = name.as_str().expect("an integrator is a name");
            assignments.push(("--search-integrator", format!("plant.integrator={name}")));
        }
        assignments
    }
}

/// How many of the best candidates of a coarse-step search are run again at the scenario's step.
pub const VERIFIED_CANDIDATES: usize = 5;

/// Runs `controller` on every grid point of `spec` (in parallel), at the scenario's plant step,
/// and scores it.
pub fn evaluate(spec: &TuneSpec, controller: &ControllerParams) -> GridResult {
    evaluate_at(spec, controller, &[])
}

/// [`evaluate`] with the plant `assignments` ([`SearchOptions::plant_assignments`]) on every
/// point, over the training operators.
fn evaluate_at(spec: &TuneSpec, controller: &ControllerParams, assignments: &[(&'static str, String)]) -> GridResult {
    evaluate_over(spec, controller, assignments, &spec.operators.training)
}

/// [`evaluate_at`] over `operators` (each on every grid point; none: the scripted operator).
/// The runs go through [`shared_approach::summarize_runs`]: points that differ only in the
/// platform's contact law simulate their approach once.
fn evaluate_over(
    spec: &TuneSpec,
    controller: &ControllerParams,
    assignments: &[(&'static str, String)],
    operators: &[OperatorSample],
) -> GridResult {
    use rayon::prelude::*;
    let per_point = operators.len().max(1);
    let prepared: Vec<PreparedPoint> = (0..spec.grid.len() * per_point)
        .into_par_iter()
        .map(|index| {
            let operator = operators.get(index % per_point);
            prepare_point(
                spec,
                controller,
                spec.grid.point(index / per_point),
                operator,
                assignments,
            )
        })
        .collect();
    let setups: Vec<RunSetup> = prepared.iter().filter_map(|p| p.setup.as_ref().ok().cloned()).collect();
    let mut summaries = shared_approach::summarize_runs(&setups, ControllerKind::Proposed).into_iter();
    let points: Vec<PointResult> = prepared
        .into_iter()
        .map(|p| match p.setup {
            Ok(_) => score_point(spec, p.point, summaries.next().expect("a summary for every setup")),
            Err(why) => infeasible(&p.point, why, false, None),
        })
        .collect();
    let worst_cost = points
        .iter()
        .try_fold(f64::NEG_INFINITY, |worst, p| p.cost.map(|c| worst.max(c)));
    GridResult { worst_cost, points }
}

/// A grid point's label and its run's setup, or why it cannot run.
struct PreparedPoint {
    point: Vec<String>,
    setup: Result<RunSetup, String>,
}

fn infeasible(point: &[String], why: String, stable: bool, metrics: Option<TransitionMetrics>) -> PointResult {
    PointResult {
        point: point.to_vec(),
        cost: None,
        stable,
        infeasible: Some(why),
        metrics,
    }
}

fn prepare_point(
    spec: &TuneSpec,
    controller: &ControllerParams,
    mut point: Vec<String>,
    operator: Option<&OperatorSample>,
    plant_assignments: &[(&'static str, String)],
) -> PreparedPoint {
    if let Some(operator) = operator {
        point.push(format!("operator #{}", operator.index));
    }
    let grid_assignments = &point[..point.len() - usize::from(operator.is_some())];
    let mut setup = spec.base.clone();
    setup.preset.controller = *controller;
    let ready = match operator.map(|op| op.apply(&mut setup.scenario)) {
        Some(Err(error)) => Err(error.to_string()),
        _ => setup
            .set_all(point_assignments(grid_assignments, plant_assignments))
            .map_err(|error| error.to_string())
            .and_then(|()| setup.preset.controller.validate().map_err(|error| error.to_string())),
    };
    PreparedPoint {
        setup: ready.map(|()| setup),
        point,
    }
}

/// A point's cost from its run's summary (streamed with no sink: the summary is the same as
/// `experiments::run`'s, without keeping every sample, 4.5 MB per Exp2 run).
fn score_point(spec: &TuneSpec, point: Vec<String>, run: shared_approach::RunResult) -> PointResult {
    let summary: RunSummary = match run {
        Ok(summary) => summary,
        Err(fault) => return infeasible(&point, format!("run stopped: {fault}"), false, None),
    };
    let metrics = summary.first_on(spec.measure).cloned();
    if !summary.verdict.stable {
        return infeasible(
            &point,
            format!("not stable: {}", summary.verdict.summary()),
            false,
            metrics,
        );
    }
    let Some(m) = metrics else {
        return infeasible(&point, "no switch to AutM".into(), true, None);
    };
    match spec.objective.score(&m) {
        Ok(cost) => PointResult {
            point,
            cost: Some(cost),
            stable: true,
            infeasible: None,
            metrics: Some(m),
        },
        Err(why) => infeasible(&point, why, true, Some(m)),
    }
}

/// Progress of a running tune, for a progress bar.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    pub evaluations: u64,
    pub budget: u64,
    /// Best feasible worst-case cost so far.
    pub best_cost: Option<f64>,
}

/// What `tune` gives.
#[derive(Clone, Debug, Serialize)]
pub struct TuneResult {
    pub params: Vec<TunedValue>,
    pub before: GridResult,
    pub after: GridResult,
    pub evaluations: u64,
    pub infeasible_evaluations: u64,
    /// True when Ctrl+C (the cancel flag) ended the search before its budget.
    pub cancelled: bool,
    pub measure: SignalSource,
    pub objective: Objective,
    pub search: SearchOptions,
    /// After a search on a coarser plant step: its best candidates in the order of their search
    /// cost, each with its worst-case cost at the scenario's step. Empty otherwise.
    pub verified: Vec<VerifiedCandidate>,
    /// The base and the result on operators the search never ran, `None` without any.
    pub held_out: Option<HeldOutReport>,
    #[serde(skip)]
    pub preset: Preset,
}

/// A candidate of a coarse-step search, run again at the scenario's plant step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct VerifiedCandidate {
    /// Its worst-case cost on the search's plant step.
    pub search_cost: f64,
    /// Its worst-case cost at the scenario's step, `None` when a point is infeasible there.
    pub cost: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TunedValue {
    pub key: String,
    pub before: f64,
    pub after: f64,
    pub lower: f64,
    pub upper: f64,
}

struct Best {
    cost: f64,
    controller: ControllerParams,
    result: Option<GridResult>,
    /// The [`VERIFIED_CANDIDATES`] lowest-cost feasible candidates, cheapest first, no two
    /// within [`DISTINCT_LEADERS`] of each other.
    leaders: Vec<Leader>,
}

struct Leader {
    cost: f64,
    /// Where it is in the search's coordinates (each parameter's range mapped to 0..1).
    coordinates: Vec<f64>,
    controller: ControllerParams,
}

/// Leaders are at least this far apart in some parameter (a fraction of its range): a collapsing
/// simplex would otherwise fill every place with one candidate, a few ulps apart.
const DISTINCT_LEADERS: f64 = 1e-3;

impl Best {
    fn keep(&mut self, cost: f64, coordinates: &[f64], controller: ControllerParams, result: GridResult) {
        let near = self.leaders.iter().position(|leader| {
            leader
                .coordinates
                .iter()
                .zip(coordinates)
                .all(|(a, b)| (a - b).abs() < DISTINCT_LEADERS)
        });
        let replaces = match near {
            Some(index) if cost < self.leaders[index].cost => {
                self.leaders.remove(index);
                true
            }
            Some(_) => false,
            None => true,
        };
        let at = self.leaders.partition_point(|leader| leader.cost <= cost);
        if replaces && at < VERIFIED_CANDIDATES {
            self.leaders.insert(
                at,
                Leader {
                    cost,
                    coordinates: coordinates.to_vec(),
                    controller,
                },
            );
            self.leaders.truncate(VERIFIED_CANDIDATES);
        }
        if cost < self.cost {
            self.cost = cost;
            self.controller = controller;
            self.result = Some(result);
        }
    }
}

struct Search<'a> {
    spec: &'a TuneSpec,
    cancel: &'a AtomicBool,
    evaluations: &'a AtomicU64,
    infeasible: &'a AtomicU64,
    best: &'a Mutex<Best>,
    on_progress: &'a (dyn Fn(Progress) + Sync),
    /// Calls of the cost function, evaluated or not.
    calls: &'a AtomicU64,
    /// The search's plant on every grid point ([`SearchOptions::plant_assignments`]).
    plant_assignments: Vec<(&'static str, String)>,
}

/// Cost of an infeasible candidate for the simplex: worse than any feasible one.
const INFEASIBLE_COST: f64 = 1e12;

impl Search<'_> {
    fn controller_at(&self, coordinates: &[f64]) -> (ControllerParams, f64) {
        let mut controller = self.spec.base.preset.controller;
        let mut outside = 0.0;
        for (param, u) in self.spec.params.iter().zip(coordinates) {
            outside += (-u).max(0.0) + (u - 1.0).max(0.0);
            let value = param.lower + (param.upper - param.lower) * u.clamp(0.0, 1.0);
            param.set(&mut controller, value);
        }
        (controller, outside)
    }
}

impl CostFunction for Search<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, coordinates: &Self::Param) -> Result<f64, argmin::core::Error> {
        let call = self.calls.fetch_add(1, Ordering::Relaxed) + 1;
        let stop = if self.cancel.load(Ordering::Relaxed) {
            Some("cancelled")
        } else if self.evaluations.load(Ordering::Relaxed) >= self.spec.budget {
            Some("budget spent")
        } else {
            None
        };
        if let Some(why) = stop {
            // Nelder–Mead's init unwraps the cost of each first vertex, so an error there would
            // panic: a vertex left unevaluated gets the infeasible cost, and the error of the
            // first step's cost ends the run.
            if call <= self.spec.params.len() as u64 + 1 {
                return Ok(INFEASIBLE_COST);
            }
            return Err(argmin::core::Error::msg(why));
        }
        let (controller, outside) = self.controller_at(coordinates);
        let result = evaluate_at(self.spec, &controller, &self.plant_assignments);
        let evaluations = self.evaluations.fetch_add(1, Ordering::Relaxed) + 1;
        let cost = match result.worst_cost {
            Some(cost) => {
                if outside == 0.0 {
                    let mut best = self.best.lock().unwrap_or_else(|p| p.into_inner());
                    best.keep(cost, coordinates, controller, result);
                }
                cost * (1.0 + outside)
            }
            None => {
                self.infeasible.fetch_add(1, Ordering::Relaxed);
                INFEASIBLE_COST * (1.0 + outside)
            }
        };
        let best_cost = {
            let best = self.best.lock().unwrap_or_else(|p| p.into_inner());
            best.result.as_ref().map(|_| best.cost)
        };
        (self.on_progress)(Progress {
            evaluations,
            budget: self.spec.budget,
            best_cost,
        });
        Ok(cost)
    }
}

/// Searches the parameters of `spec`. The base preset is the first candidate (so the result is
/// never worse than it, when it is feasible); `cancel` stops the search and keeps the best so far.
pub fn tune(
    spec: &TuneSpec,
    cancel: &AtomicBool,
    on_progress: &(dyn Fn(Progress) + Sync),
) -> Result<TuneResult, TuneError> {
    if spec.params.is_empty() {
        return Err(TuneError::Param {
            key: String::new(),
            message: "nothing to tune: give at least one --param KEY".into(),
        });
    }
    check_search_options(spec)?;
    let base = spec.base.preset.controller;
    let simplex = first_simplex(&spec.params, &base);
    let evaluations = AtomicU64::new(0);
    let infeasible = AtomicU64::new(0);
    let calls = AtomicU64::new(0);
    let best = Mutex::new(Best {
        cost: f64::INFINITY,
        controller: base,
        result: None,
        leaders: Vec::new(),
    });
    let search = Search {
        spec,
        cancel,
        evaluations: &evaluations,
        infeasible: &infeasible,
        best: &best,
        on_progress,
        calls: &calls,
        plant_assignments: spec.search.plant_assignments(),
    };
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(spec.search.stop_spread)
        .map_err(|e| TuneError::Optimiser(e.to_string()))?;
    // The budget and the cancel flag end the run through the cost function's error; what
    // counts is the best candidate kept on the way, so that error is not one.
    let _ = Executor::new(search, solver)
        .configure(|state| state.max_iters(spec.budget.max(1)))
        .run();
    let before = evaluate(spec, &base);
    let best = best.into_inner().unwrap_or_else(|p| p.into_inner());
    let (controller, after, verified) = chosen_candidate(spec, &before, best);
    let preset = tuned_preset(spec, controller)?;
    Ok(TuneResult {
        params: spec
            .params
            .iter()
            .map(|p| TunedValue {
                key: p.key.clone(),
                before: p.get(&base),
                after: p.get(&controller),
                lower: p.lower,
                upper: p.upper,
            })
            .collect(),
        before,
        after,
        evaluations: evaluations.load(Ordering::Relaxed),
        infeasible_evaluations: infeasible.load(Ordering::Relaxed),
        cancelled: cancel.load(Ordering::Relaxed),
        measure: spec.measure,
        objective: spec.objective,
        search: spec.search,
        verified,
        held_out: held_out_report(spec, &base, &controller),
        preset,
    })
}

/// The first simplex, in the unit cube of the bounds: the base, and each parameter moved by
/// 25 % of its value (5 % of its range when it is 0), toward the inside of its bounds.
fn first_simplex(params: &[TuneParam], base: &ControllerParams) -> Vec<Vec<f64>> {
    let start: Vec<f64> = params
        .iter()
        .map(|p| ((p.get(base) - p.lower) / (p.upper - p.lower)).clamp(0.0, 1.0))
        .collect();
    let mut simplex = vec![start.clone()];
    for (i, p) in params.iter().enumerate() {
        let value = p.get(base);
        let step = if value != 0.0 {
            0.25 * value.abs() / (p.upper - p.lower)
        } else {
            0.05
        };
        let mut vertex = start.clone();
        vertex[i] = if start[i] + step <= 1.0 {
            start[i] + step
        } else {
            start[i] - step
        };
        simplex.push(vertex);
    }
    simplex
}

/// The search's outcome: the best candidate and its result (the base when none was feasible),
/// with the leaders run again when the search ran on another plant.
fn chosen_candidate(
    spec: &TuneSpec,
    before: &GridResult,
    best: Best,
) -> (ControllerParams, GridResult, Vec<VerifiedCandidate>) {
    let base = spec.base.preset.controller;
    let mut verified = Vec::new();
    if !spec.search.on_another_plant() {
        let (controller, after) = match best.result {
            Some(result) => (best.controller, result),
            None => (base, before.clone()),
        };
        return (controller, after, verified);
    }
    // The search's costs are a coarser plant's: its leaders run again at the scenario's step,
    // and the cheapest feasible of them and the base is the result.
    let mut chosen = (base, before.clone());
    for leader in &best.leaders {
        let result = evaluate(spec, &leader.controller);
        verified.push(VerifiedCandidate {
            search_cost: leader.cost,
            cost: result.worst_cost,
        });
        if let Some(cost) = result.worst_cost
            && chosen.1.worst_cost.is_none_or(|chosen_cost| cost < chosen_cost)
        {
            chosen = (leader.controller, result);
        }
    }
    (chosen.0, chosen.1, verified)
}

/// The tuned preset, named and described after the search, read back through the file format.
fn tuned_preset(spec: &TuneSpec, controller: ControllerParams) -> Result<Preset, TuneError> {
    let mut preset = spec.base.preset.clone();
    preset.controller = controller;
    preset.name = format!("{}-tuned", spec.base.preset.name);
    preset.description = format!(
        "{} Tuned by `handoff tune` on {} over {} grid point(s) × {} operator(s) ({}): {}.",
        spec.base.preset.description,
        spec.base.scenario.name,
        spec.grid.len(),
        spec.operators.training.len().max(1),
        match spec.measure {
            SignalSource::Estimate => "estimate measure",
            SignalSource::Truth => "true plant signals",
        },
        spec.params
            .iter()
            .map(|p| p.key.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    // Round-trip through the file format: the output is a preset `run --preset` loads.
    Ok(Preset::from_json(&preset.to_json(), "the tuned preset")?)
}

/// A grid point's `--grid` assignments followed by the search's plant steps, as `set_all` takes
/// them: all applied, then validated once.
fn point_assignments<'a>(
    point: &'a [String],
    plant_assignments: &'a [(&'static str, String)],
) -> impl Iterator<Item = (&'a str, &'a str)> {
    let grid = point.iter().map(|assignment| ("--grid", assignment.as_str()));
    grid.chain(
        plant_assignments
            .iter()
            .map(|(option, assignment)| (*option, assignment.as_str())),
    )
}

/// The search's options, checked before any run: a spread that is a number ≥ 0, and a plant
/// step every grid point accepts.
fn check_search_options(spec: &TuneSpec) -> Result<(), TuneError> {
    let spread = spec.search.stop_spread;
    if !(spread.is_finite() && spread >= 0.0) {
        return Err(TuneError::Search {
            option: "--stop-spread",
            message: format!("{spread} is not a finite number ≥ 0"),
        });
    }
    let plant = spec.search.plant_assignments();
    if !plant.is_empty() {
        for index in 0..spec.grid.len() {
            let point = spec.grid.point(index);
            spec.base.clone().set_all(point_assignments(&point, &plant))?;
        }
    }
    Ok(())
}
