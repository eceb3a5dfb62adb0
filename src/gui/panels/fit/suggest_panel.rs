//! The "Suggest gains" window: gains from the tuning panel's tree with their bounds, the
//! objective's weights, a grid of scenario variations, a budget and the measure; the search on a
//! worker thread ([`handoff::fit::tune`]) with its progress and best cost; the suggestion as a diff
//! against the running gains, applied through the tuning panel's own edit path (checked, logged
//! for undo, ramped) or saved as a preset.

use std::path::{Path, PathBuf};
use std::time::Instant;

use eframe::egui;
use egui::{Color32, RichText, Ui};
use handoff::eval::metrics::SignalSource;
use handoff::fit::tune::{self, Grid, Objective, Progress, SearchOptions, TuneError, TuneParam, TuneResult, TuneSpec};
use handoff::params::{CONTROLLER_SPECS, ControllerParams};
use handoff::sim::scenario::{RunSetup, Scenario};

use super::job::Job;
use super::{FitView, Note};
use crate::gui::file_dialog;
use crate::gui::panels::commands::Action;
use crate::gui::panels::tuning::{self, FieldKey, ParamSet};

/// The scenarios a search can run: the paper's experiments (each switches to AutM in contact).
const SCENARIOS: [(&str, &str); 3] = [
    ("exp1.json", "Exp. 1"),
    ("exp2.json", "Exp. 2"),
    ("exp3.json", "Exp. 3"),
];

/// The groups of the tree opened at first: the gains of the transition.
const OPEN_GROUPS: [&str; 2] = ["Outer loop", "Transition"];

/// Height of the gain list: the buttons and the result stay in view below it.
const PICKER_HEIGHT: f32 = 200.0;

/// One gain to search: its field and its bounds text (`LO..HI`, empty for the spec table's range).
#[derive(Clone, Debug, PartialEq)]
pub struct Pick {
    pub key: FieldKey,
    pub range: String,
}

/// A finished search.
pub struct Suggestion {
    pub result: TuneResult,
    /// The field of each of `result.params`, in order.
    pub keys: Vec<FieldKey>,
    pub scenario: String,
    pub grid_points: usize,
    pub wall_time_s: f64,
}

pub struct SuggestPanel {
    pub open: bool,
    pub scenario: &'static str,
    pub picks: Vec<Pick>,
    pub objective: Objective,
    /// One grid axis a line: `KEY = V1, V2, …` (scenario or controller paths, as `--grid`).
    pub grid_text: String,
    pub budget: u64,
    pub measure: SignalSource,
    /// Search on a coarser plant ([`SearchOptions::quick`]); the best candidates are checked at
    /// the scenario's step.
    pub quick_search: bool,
    /// Where "Save as preset…" writes when there is no file dialog.
    pub preset_path: String,
    job: Option<Job<Progress, Result<Suggestion, TuneError>>>,
    pub result: Option<Suggestion>,
    pub note: Option<Note>,
}

impl Default for SuggestPanel {
    /// The example of docs/identify-tune.md: α_t,z and t_t on Exp. 2 over two platform stiffnesses.
    fn default() -> Self {
        let controller = |path: &'static str, index: usize, range: &str| Pick {
            key: FieldKey {
                set: ParamSet::Controller,
                path,
                index,
            },
            range: range.into(),
        };
        Self {
            open: false,
            scenario: "exp2.json",
            picks: vec![
                controller("outer.alpha_transition_per_n", 2, "0..0.2"),
                controller("transition.duration_s", 0, "0.05..1"),
            ],
            objective: Objective::default(),
            grid_text: "plant.platform.stiffness_n_per_m = 3e4, 8e4".into(),
            budget: 30,
            measure: SignalSource::Estimate,
            quick_search: false,
            preset_path: "presets/tuned.json".into(),
            job: None,
            result: None,
            note: None,
        }
    }
}

/// The spec table's dotted path of an element, as `--param` takes it.
fn element_path(key: &FieldKey, params: &ControllerParams) -> String {
    CONTROLLER_SPECS
        .iter()
        .find(|s| s.path == key.path)
        .map_or_else(|| key.path.to_string(), |s| s.element_path(params, key.index))
}

impl SuggestPanel {
    pub fn running(&self) -> bool {
        self.job.is_some()
    }

    /// The running search's latest progress.
    pub fn progress(&self) -> Option<Progress> {
        self.job.as_ref().and_then(|j| j.latest().copied())
    }

    /// Takes the worker's progress and, once it has ended, its result.
    pub fn poll(&mut self) {
        let Some(job) = &mut self.job else { return };
        let Some(outcome) = job.poll() else { return };
        self.job = None;
        match outcome {
            Ok(Ok(suggestion)) => {
                let r = &suggestion.result;
                self.note = Some(Note::info(format!(
                    "{} candidates ({} infeasible) in {:.1} s{}",
                    r.evaluations,
                    r.infeasible_evaluations,
                    suggestion.wall_time_s,
                    if r.cancelled {
                        ", cancelled: the best so far is kept"
                    } else {
                        ""
                    }
                )));
                self.result = Some(suggestion);
            }
            Ok(Err(e)) => self.note = Some(Note::error(e.to_string())),
            Err(e) => self.note = Some(Note::error(e)),
        }
    }

    /// The search the fields ask for, from the edited set of the loaded preset.
    fn spec(&self, view: &FitView) -> Result<(TuneSpec, Vec<FieldKey>), String> {
        let mut preset = view.preset.clone();
        preset.controller = *view.params;
        let scenario = Scenario::shipped(self.scenario).map_err(|e| e.to_string())?;
        let base = RunSetup { preset, scenario };
        base.validate().map_err(|e| e.to_string())?;
        let mut params: Vec<TuneParam> = Vec::new();
        let mut keys = Vec::new();
        for pick in &self.picks {
            let path = element_path(&pick.key, view.params);
            let text = if pick.range.trim().is_empty() {
                path
            } else {
                format!("{path}={}", pick.range.trim())
            };
            params.extend(tune::parse_param(&text, view.params).map_err(|e| e.to_string())?);
            keys.push(pick.key);
        }
        if params.is_empty() {
            return Err("tick at least one gain to search".into());
        }
        let axes: Vec<String> = self
            .grid_text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .map(String::from)
            .collect();
        let grid = Grid::parse(&axes, &base).map_err(|e| e.to_string())?;
        let o = &self.objective;
        // Through the parser: the same checks (finite, ≥ 0, not all 0) as `--objective`.
        let objective = Objective::parse(&format!(
            "drop={},overshoot={},settling={},error={},position={}",
            o.drop, o.overshoot, o.settling, o.error, o.position
        ))
        .map_err(|e| e.to_string())?;
        let search = if self.quick_search {
            SearchOptions::quick(base.preset.controller.sample_time_s)
        } else {
            SearchOptions::default()
        };
        let spec = TuneSpec {
            base,
            params,
            grid,
            objective,
            measure: self.measure,
            budget: self.budget.max(1),
            search,
            // As `handoff tune` by default: robust over the shipped population, checked on
            // operators it never saw.
            operators: tune::TuneOperators::from_population(
                &handoff::sim::population::OperatorPopulation::default_population(),
                1,
                tune::DEFAULT_TRAINING_OPERATORS,
                tune::DEFAULT_HELD_OUT_OPERATORS,
            ),
        };
        Ok((spec, keys))
    }

    fn start(&mut self, view: &FitView) {
        let (spec, keys) = match self.spec(view) {
            Ok(s) => s,
            Err(e) => {
                self.note = Some(Note::error(e));
                return;
            }
        };
        let job = Job::spawn("suggest gains", move |cancel, report| {
            let started = Instant::now();
            let result = tune::tune(&spec, cancel, report)?;
            Ok(Suggestion {
                result,
                keys,
                scenario: spec.base.scenario.name.clone(),
                grid_points: spec.grid.len(),
                wall_time_s: started.elapsed().as_secs_f64(),
            })
        });
        match job {
            Ok(job) => {
                self.job = Some(job);
                self.note = None;
            }
            Err(e) => self.note = Some(Note::error(e)),
        }
    }

    /// The window's contents.
    pub fn show(&mut self, ui: &mut Ui, view: &FitView, actions: &mut Vec<Action>) {
        ui.horizontal(|ui| {
            ui.label("Scenario");
            for (file, label) in SCENARIOS {
                ui.radio_value(&mut self.scenario, file, label);
            }
        });
        ui.weak("The search starts from the tuning panel's set; every candidate runs every grid point.");
        ui.separator();
        self.ticked_list(ui);
        egui::CollapsingHeader::new("Pick gains (every parameter, by group)")
            .id_salt("suggest picker")
            .show(ui, |ui| {
                egui::ScrollArea::vertical()
                    .id_salt("suggest gains")
                    .max_height(PICKER_HEIGHT)
                    .show(ui, |ui| self.gain_picker(ui, view.params));
            });
        ui.separator();
        ui.label("Objective weights");
        ui.horizontal_wrapped(|ui| self.objective_weights(ui));
        ui.label(egui::RichText::new(cost_explained(&self.objective)).small());
        ui.label("Grid (one axis a line: KEY = V1, V2, …)");
        ui.add(
            egui::TextEdit::multiline(&mut self.grid_text)
                .id_salt("suggest grid")
                .desired_rows(2)
                .desired_width(f32::INFINITY)
                .hint_text("plant.platform.stiffness_n_per_m = 3e4, 8e4"),
        );
        ui.horizontal(|ui| self.search_options(ui));
        ui.horizontal(|ui| self.run_controls(ui, view));
        if let Some(note) = &self.note {
            note.show(ui);
        }
        if self.result.is_some() {
            ui.separator();
            self.result_view(ui, view, actions);
        }
    }

    /// One weight a term of the objective.
    fn objective_weights(&mut self, ui: &mut Ui) {
        let o = &mut self.objective;
        for (name, unit, weight) in [
            ("drop", "1/N", &mut o.drop),
            ("overshoot", "1/N", &mut o.overshoot),
            ("settling", "1/s", &mut o.settling),
            ("error", "1/N", &mut o.error),
            ("position", "1/mm", &mut o.position),
        ] {
            ui.label(name);
            ui.add(egui::DragValue::new(weight).range(0.0..=1e6).speed(0.05))
                .on_hover_text(format!("weight of the {name} term [{unit}]"));
        }
    }

    /// The budget, the measure and the quick search.
    fn search_options(&mut self, ui: &mut Ui) {
        ui.label("Budget");
        ui.add(egui::DragValue::new(&mut self.budget).range(1..=100_000))
            .on_hover_text("Most candidates evaluated (each runs every grid point).");
        ui.label("Measure");
        ui.radio_value(&mut self.measure, SignalSource::Estimate, "estimate")
            .on_hover_text("The controller's estimates (the paper's measure).");
        ui.radio_value(&mut self.measure, SignalSource::Truth, "truth")
            .on_hover_text("The simulated plant's true signals.");
        ui.checkbox(&mut self.quick_search, "Quick search")
            .on_hover_text(format!(
            "Searches on velocity Verlet at {} plant sub-steps a sample instead of the scenario's plant (the shipped one has 6: about two thirds of the plant's time, its metrics within the fine steps' own scatter), then runs the {} best candidates again on the scenario's plant: only those runs decide and show the result.",
            tune::QUICK_SEARCH_SUBSTEPS,
            tune::VERIFIED_CANDIDATES
        ));
    }

    /// Run, and while a search runs: Cancel, its progress and its best cost.
    fn run_controls(&mut self, ui: &mut Ui, view: &FitView) {
        if ui.add_enabled(self.job.is_none(), egui::Button::new("Run")).clicked() {
            self.start(view);
        }
        if let Some(job) = &self.job {
            if ui
                .add_enabled(!job.cancelling(), egui::Button::new("Cancel"))
                .on_hover_text("Stops the search; the best candidate so far is kept.")
                .clicked()
            {
                job.cancel();
            }
            let progress = self.progress();
            let done = progress.map_or(0, |p| p.evaluations);
            let budget = progress.map_or(self.budget, |p| p.budget).max(1);
            let best = progress
                .and_then(|p| p.best_cost)
                .map_or("–".to_string(), |c| format!("{c:.4}"));
            ui.add(
                egui::ProgressBar::new(done as f32 / budget as f32)
                    .desired_width(160.0)
                    .text(format!("{done}/{budget}")),
            );
            ui.label(format!(
                "best cost {best}, {:.1} s{}",
                job.elapsed().as_secs_f64(),
                if job.cancelling() { ", cancelling…" } else { "" }
            ));
        }
    }

    /// The tuning panel's tree: one tick per element, by group, and the bounds once ticked.
    /// The ticked gains, one a line with their bounds and a way to untick them: what the
    /// search will move, readable without scrolling.
    fn ticked_list(&mut self, ui: &mut Ui) {
        ui.strong(format!("Gains the search moves ({})", self.picks.len()));
        if self.picks.is_empty() {
            ui.weak("None ticked: pick them below.");
            return;
        }
        let mut untick = None;
        egui::Grid::new("suggest ticked")
            .num_columns(3)
            .striped(true)
            .show(ui, |ui| {
                for (i, pick) in self.picks.iter().enumerate() {
                    ui.label(pick.key.display()).on_hover_text(pick.key.path);
                    let spec = CONTROLLER_SPECS.iter().find(|s| s.path == pick.key.path);
                    let bounds = match (pick.range.trim(), spec) {
                        ("", Some(spec)) => format!("{} ..= {} {} (the spec's range)", spec.min, spec.max, spec.unit),
                        ("", None) => "the spec's range".to_string(),
                        (range, spec) => format!("{range} {}", spec.map_or("", |s| s.unit)),
                    };
                    ui.monospace(bounds);
                    if ui.small_button("untick").clicked() {
                        untick = Some(i);
                    }
                    ui.end_row();
                }
            });
        if let Some(i) = untick {
            self.picks.remove(i);
        }
    }

    fn gain_picker(&mut self, ui: &mut Ui, params: &ControllerParams) {
        let mut groups: Vec<&str> = Vec::new();
        for spec in CONTROLLER_SPECS {
            if !groups.contains(&spec.group) {
                groups.push(spec.group);
            }
        }
        for group in groups {
            let ticked = self
                .picks
                .iter()
                .filter(|p| {
                    CONTROLLER_SPECS
                        .iter()
                        .any(|s| s.path == p.key.path && s.group == group)
                })
                .count();
            egui::CollapsingHeader::new(format!("{group} ({ticked} ticked)"))
                .id_salt(("suggest group", group))
                .default_open(OPEN_GROUPS.contains(&group))
                .show(ui, |ui| {
                    for spec in CONTROLLER_SPECS.iter().filter(|s| s.group == group) {
                        let elements = spec.len(params);
                        for index in 0..elements {
                            let key = FieldKey {
                                set: ParamSet::Controller,
                                path: spec.path,
                                index,
                            };
                            self.pick_row(ui, key, spec.min, spec.max, spec.unit, spec.help);
                        }
                    }
                });
        }
    }

    fn pick_row(&mut self, ui: &mut Ui, key: FieldKey, min: f64, max: f64, unit: &str, help: &str) {
        ui.horizontal(|ui| {
            let at = self.picks.iter().position(|p| p.key == key);
            let mut ticked = at.is_some();
            if ui
                .checkbox(&mut ticked, key.display())
                .on_hover_text(format!("{} [{unit}]: {help}", key.path))
                .changed()
            {
                match at {
                    None => self.picks.push(Pick {
                        key,
                        range: String::new(),
                    }),
                    Some(i) => {
                        self.picks.remove(i);
                    }
                }
            }
            if let Some(pick) = self.picks.iter_mut().find(|p| p.key == key) {
                ui.add(
                    egui::TextEdit::singleline(&mut pick.range)
                        .id_salt(("suggest bounds", key.path, key.index))
                        .desired_width(110.0)
                        .hint_text(format!("{min}..{max}")),
                )
                .on_hover_text("Bounds LO..HI; empty: the spec table's range.");
            }
        });
    }

    /// The suggestion against the running gains, "Apply with ramp" and "Save as preset…".
    fn result_view(&mut self, ui: &mut Ui, view: &FitView, actions: &mut Vec<Action>) {
        let Some(suggestion) = &self.result else { return };
        let r = &suggestion.result;
        result_summary(ui, suggestion);
        let edits: Vec<(FieldKey, f64)> = suggestion
            .keys
            .iter()
            .zip(&r.params)
            .filter(|(key, value)| tuning::element(CONTROLLER_SPECS, view.params, key) != value.after)
            .map(|(key, value)| (*key, value.after))
            .collect();
        let save_to = ui
            .horizontal(|ui| apply_and_save_buttons(ui, &edits, &mut self.preset_path, view, actions))
            .inner;
        suggestion_diff(ui, suggestion, view);
        if let Some(path) = save_to {
            self.preset_path = path.display().to_string();
            self.note = Some(save_preset(&suggestion.result, &path));
        }
    }
}

/// What the search minimises, with the weights as set (see [`handoff::fit::tune`]).
fn cost_explained(o: &Objective) -> String {
    format!(
        "The search minimises the worst case, over every grid point and training operator, of the first \
         switch's cost = {} · force drop [N] + {} · force overshoot [N] + {} · settling time [s] + {} · \
         steady-state error [N] + {} · position overshoot [mm], on the measure chosen below (a settling that \
         never comes counts as the whole AutM window; an unstable or faulted run makes a candidate infeasible).",
        o.drop, o.overshoot, o.settling, o.error, o.position
    )
}

/// The worst-case costs before and after, on the grid and on held-out operators, and how the
/// search ran.
fn result_summary(ui: &mut Ui, suggestion: &Suggestion) {
    let r = &suggestion.result;
    let cost = |c: Option<f64>| c.map_or("infeasible".to_string(), |c| format!("{c:.4}"));
    ui.label(
        RichText::new(format!(
            "Worst-case cost on {} ({} grid point(s)): {} with the start set, {} suggested",
            suggestion.scenario,
            suggestion.grid_points,
            cost(r.before.worst_cost),
            cost(r.after.worst_cost)
        ))
        .strong(),
    );
    if let Some(h) = &r.held_out {
        let text = format!(
            "Over {} held-out operators the search never ran: {} with the start set, {} suggested{}",
            h.operators,
            cost(h.before.worst_cost),
            cost(h.after.worst_cost),
            if h.worse {
                ". WORSE than the start: the suggestion fits the operators it was tuned on, not the population."
            } else {
                ""
            }
        );
        if h.worse {
            ui.colored_label(Color32::from_rgb(220, 120, 40), text);
        } else {
            ui.weak(text);
        }
    }
    if let Some(step_s) = r.search.plant_substep_s {
        ui.weak(format!(
            "Searched on velocity Verlet at a plant step of {:.4} ms; its {} best candidates were run again on the scenario's plant, which the costs above are from.",
            step_s * 1e3,
            r.verified.len()
        ));
    }
}

/// "Apply with ramp" (the edits, through the tuning panel) and "Save as preset…". Returns where to
/// save, once chosen.
fn apply_and_save_buttons(
    ui: &mut Ui,
    edits: &[(FieldKey, f64)],
    preset_path: &mut String,
    view: &FitView,
    actions: &mut Vec<Action>,
) -> Option<PathBuf> {
    let mut save_to = None;
    let apply = ui
        .add_enabled(!edits.is_empty(), egui::Button::new("Apply with ramp"))
        .on_hover_text(format!(
            "Edits the tuning panel's fields (undo with Ctrl+Z); the gains ramp over {} s.",
            view.gain_ramp_s
        ))
        .on_disabled_hover_text("The tuning panel already holds these values.");
    if apply.clicked() {
        for (key, value) in edits {
            actions.push(Action::EditField {
                key: *key,
                value: *value,
                continuing: false,
            });
        }
    }
    ui.add(
        egui::TextEdit::singleline(preset_path)
            .id_salt("suggest preset path")
            .desired_width(200.0),
    );
    if ui.button("Save as preset…").clicked() {
        save_to = if view.native_dialogs {
            file_dialog::pick(true, "Save the suggested preset", "json", preset_path.as_str())
        } else {
            Some(preset_path.trim().into())
        };
    }
    save_to
}

/// The searched gains: running against suggested, changed ones highlighted.
fn suggestion_diff(ui: &mut Ui, suggestion: &Suggestion, view: &FitView) {
    let r = &suggestion.result;
    egui::Grid::new("suggest diff")
        .striped(true)
        .num_columns(3)
        .show(ui, |ui| {
            ui.strong("gain");
            ui.strong("running");
            ui.strong("suggested");
            ui.end_row();
            for (key, value) in suggestion.keys.iter().zip(&r.params) {
                let running = tuning::element(CONTROLLER_SPECS, view.running, key);
                ui.label(key.display()).on_hover_text(&value.key);
                ui.label(format!("{running:.6}"));
                let text = format!("{:.6}", value.after);
                if value.after != running {
                    ui.colored_label(Color32::from_rgb(120, 200, 255), text);
                } else {
                    ui.label(text);
                }
                ui.end_row();
            }
        });
}

/// Writes the suggested preset (atomically, named after the file).
fn save_preset(result: &TuneResult, path: &Path) -> Note {
    if path.as_os_str().is_empty() {
        return Note::error("Save as preset: give a file name");
    }
    let mut preset = result.preset.clone();
    if let Some(stem) = path.file_stem() {
        preset.name = stem.to_string_lossy().into_owned();
    }
    match preset.save(path) {
        Ok(()) => Note::info(format!("saved the suggested preset to {}", path.display())),
        Err(e) => Note::error(format!("could not save {}: {e}", path.display())),
    }
}
