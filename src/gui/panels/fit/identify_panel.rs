//! The "Identify" window: a log, the plant fields to fit and their bounds, the fit on a worker
//! thread ([`handoff::fit::identify`]), the fitted values with their σ, residuals, floors and verdict, the
//! logged against the replayed positions, and "Apply fitted plant".

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use eframe::egui;
use egui::{RichText, Ui};
use egui_plot::{Legend, Line, LineStyle, Plot, PlotPoints};
use handoff::common::axes::AXIS_NAMES;
use handoff::fit::identify::{self, FitOptions, FitParam, Identification, IdentifyError, Trace};
use handoff::sim::plant::PlantParams;
use handoff::sim::plant::params::PLANT_SPECS;
use handoff::sim::scenario::Scenario;

use super::job::Job;
use super::record::{Recorded, Recorder};
use super::{FitView, Note};
use crate::gui::file_dialog;
use crate::gui::panels::commands::Action;

/// Most points drawn per line: a 20 s log at 2 ms has 10 000 samples per axis.
const MAX_PLOT_POINTS: usize = 2000;

/// The fields fitted by default: the drive dynamics the example of docs/identify-tune.md fits.
const DEFAULT_FIT: [&str; 3] = ["moving_mass_kg", "viscous_friction_ns_per_m", "coulomb_friction_n"];

/// The groups of the plant table opened at first: what a free-space log can tell.
const OPEN_GROUPS: [&str; 2] = ["Drives", "Friction"];

/// Height of the parameter list: the buttons and the result stay in view below it.
const PICKER_HEIGHT: f32 = 220.0;

/// A finished fit, ready to show.
pub struct Fitted {
    pub source: String,
    pub identification: Identification,
    /// Per axis, (t [s], x [mm]) of the log and of the replays into the base and the fitted
    /// plant, thinned for drawing.
    pub logged_mm: AxisLines,
    pub base_mm: AxisLines,
    pub replayed_mm: AxisLines,
    pub wall_time_s: f64,
}

pub struct IdentifyPanel {
    pub open: bool,
    /// The log's path (the field; "Browse…" fills it).
    pub log_path: String,
    /// The ticked plant fields (spec path) and their bounds text, `LO..HI` or empty for the spec
    /// table's range.
    pub chosen: BTreeMap<&'static str, String>,
    pub segment_s: f64,
    pub max_iterations: u64,
    /// Starts of the global stage per fit group (0: from the running plant alone).
    pub global_starts: usize,
    job: Option<Job<u64, Result<Fitted, IdentifyError>>>,
    pub result: Option<Fitted>,
    pub note: Option<Note>,
    recorder: Recorder,
    /// The log "Record excitation" wrote last.
    pub recorded: Option<Recorded>,
}

impl Default for IdentifyPanel {
    fn default() -> Self {
        let options = FitOptions::default();
        Self {
            open: false,
            log_path: "log.csv".into(),
            chosen: DEFAULT_FIT.iter().map(|p| (*p, String::new())).collect(),
            segment_s: options.segment_s,
            max_iterations: options.max_iterations,
            global_starts: options.global_starts,
            job: None,
            result: None,
            note: None,
            recorder: Recorder::default(),
            recorded: None,
        }
    }
}

impl IdentifyPanel {
    pub fn running(&self) -> bool {
        self.job.is_some() || self.recorder.running()
    }

    /// Cost evaluations of the running fit so far.
    pub fn evaluations(&self) -> Option<u64> {
        self.job.as_ref().map(|j| j.latest().copied().unwrap_or(0))
    }

    /// Takes the workers' progress and, once one has ended, its result.
    pub fn poll(&mut self) {
        match self.recorder.poll() {
            Some(Ok(recorded)) => {
                self.note = Some(Note::info(format!(
                    "recorded {} samples ({:.1} s of the excitation) to {}: press Fit",
                    recorded.samples,
                    recorded.duration_s,
                    recorded.path.display()
                )));
                self.log_path = recorded.path.display().to_string();
                self.recorded = Some(recorded);
            }
            Some(Err(e)) => self.note = Some(Note::error(e)),
            None => {}
        }
        let Some(job) = &mut self.job else { return };
        let Some(outcome) = job.poll() else { return };
        let evaluations = job.latest().copied().unwrap_or(0);
        self.job = None;
        match outcome {
            Ok(Ok(fitted)) => {
                self.note = Some(Note::info(format!(
                    "fitted {} value(s) to {} samples of {}: {} cost evaluations in {:.1} s",
                    fitted.identification.values.len(),
                    fitted.identification.samples,
                    fitted.source,
                    fitted.identification.cost_evaluations,
                    fitted.wall_time_s
                )));
                self.result = Some(fitted);
            }
            Ok(Err(IdentifyError::Cancelled)) => {
                self.note = Some(Note::info(format!(
                    "cancelled after {evaluations} cost evaluations: nothing fitted, the plant is unchanged"
                )));
            }
            Ok(Err(e)) => self.note = Some(Note::error(e.to_string())),
            Err(e) => self.note = Some(Note::error(e)),
        }
    }

    /// The fit parameters the ticks and bounds ask for, checked against `base`.
    fn fit_params(&self, base: &PlantParams) -> Result<Vec<FitParam>, String> {
        let mut params = Vec::new();
        for (path, range) in &self.chosen {
            let text = if range.trim().is_empty() {
                (*path).to_string()
            } else {
                format!("{path}={}", range.trim())
            };
            params.extend(identify::parse_fit(&text, base).map_err(|e| e.to_string())?);
        }
        if params.is_empty() {
            return Err("tick at least one plant parameter to fit".into());
        }
        Ok(params)
    }

    /// Starts the fit of the ticked fields of `base` (the running plant) to the log.
    fn start(&mut self, base: &PlantParams) {
        let path = PathBuf::from(self.log_path.trim());
        if path.as_os_str().is_empty() {
            self.note = Some(Note::error("Log: give the path of a CSV as `run --csv` writes it"));
            return;
        }
        let params = match self.fit_params(base) {
            Ok(p) => p,
            Err(e) => {
                self.note = Some(Note::error(e));
                return;
            }
        };
        if !(self.segment_s.is_finite() && self.segment_s >= 0.0) {
            self.note = Some(Note::error("Segment: a number of seconds ≥ 0"));
            return;
        }
        let options = FitOptions {
            segment_s: self.segment_s,
            max_iterations: self.max_iterations.max(1),
            global_starts: self.global_starts,
            ..FitOptions::default()
        };
        // The fit only reads the scenario's plant; the excitation scenario names the result.
        let mut scenario = match Scenario::shipped("excitation.json") {
            Ok(s) => s,
            Err(e) => {
                self.note = Some(Note::error(e.to_string()));
                return;
            }
        };
        scenario.plant = *base;
        let job = Job::spawn("identify", move |cancel, report| {
            let started = Instant::now();
            let (source, trace) = Trace::load(&path, &identify::columns::ColumnMap::default())?;
            let identification = identify::identify_cancellable(&scenario, &trace, &params, &options, cancel, report)?;
            let line = |plant: &PlantParams| {
                let replayed = identify::replay(&identify::free_space(plant), &trace, options.segment_s);
                plot_lines(&trace, &replayed)
            };
            Ok(Fitted {
                source,
                logged_mm: plot_lines(&trace, &trace.position_m),
                base_mm: line(&scenario.plant),
                replayed_mm: line(&identification.fitted_plant),
                identification,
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
            ui.label("Log");
            ui.add(
                egui::TextEdit::singleline(&mut self.log_path)
                    .id_salt("identify log path")
                    .desired_width(320.0)
                    .hint_text("log.csv"),
            );
            if view.native_dialogs
                && ui.button("Browse…").clicked()
                && let Some(path) = file_dialog::pick(false, "Log to fit (run --csv)", "csv", &self.log_path)
            {
                self.log_path = path.display().to_string();
            }
        });
        self.record_row(ui, view);
        ui.weak(
            "A CSV as `run --csv` writes it (x, tau and F_h_raw per axis; docs/identify-tune.md), best of the \
             `excitation` scenario. The fit starts from the running plant (the tuning panel's plant).",
        );
        ui.separator();
        ui.label("Parameters to fit");
        egui::ScrollArea::vertical()
            .id_salt("identify parameters")
            .max_height(PICKER_HEIGHT)
            .show(ui, |ui| self.parameter_picker(ui, view.plant));
        ui.horizontal(|ui| {
            ui.label("Segment [s]");
            ui.add(egui::DragValue::new(&mut self.segment_s).range(0.0..=60.0).speed(0.05))
                .on_hover_text(
                    "Each segment of the replay starts from the logged state; 0 replays the whole log at once.",
                );
            ui.label("Iterations");
            ui.add(egui::DragValue::new(&mut self.max_iterations).range(1..=10_000))
                .on_hover_text("Most Levenberg–Marquardt iterations per fit.");
            ui.label("Global starts");
            ui.add(egui::DragValue::new(&mut self.global_starts).range(0..=10_000))
                .on_hover_text("Seeded starts over the bounds, scored before Levenberg–Marquardt; 0 starts from the running plant.");
        });
        ui.horizontal(|ui| {
            if ui.add_enabled(!self.running(), egui::Button::new("Fit")).clicked() {
                self.start(view.plant);
            }
            if let Some(job) = &self.job {
                if ui.add_enabled(!job.cancelling(), egui::Button::new("Cancel")).clicked() {
                    job.cancel();
                }
                ui.spinner();
                ui.label(format!(
                    "{} cost evaluations, {:.1} s{}",
                    self.evaluations().unwrap_or(0),
                    job.elapsed().as_secs_f64(),
                    if job.cancelling() { ", cancelling…" } else { "" }
                ));
            }
        });
        if let Some(note) = &self.note {
            note.show(ui);
        }
        if let Some(fitted) = &self.result {
            ui.horizontal(|ui| {
                let apply = ui.add_enabled(!view.on_link, egui::Button::new("Apply fitted plant"));
                let apply = if view.on_link {
                    apply.on_disabled_hover_text("On the link the plant is the real machine: disconnect first.")
                } else {
                    apply.on_hover_text("Restarts the simulated gantry with the fitted plant (a new run).")
                };
                if apply.clicked() {
                    actions.push(Action::ApplyPlant(Box::new(fitted.identification.fitted_plant)));
                }
            });
            ui.separator();
            result_view(ui, fitted);
        }
    }

    /// "Record excitation" and what it wrote last.
    fn record_row(&mut self, ui: &mut Ui, view: &FitView) {
        ui.horizontal(|ui| {
            let idle = !self.running();
            let button = ui.add_enabled(idle && !view.on_link, egui::Button::new("Record excitation"));
            let button = if view.on_link {
                button.on_disabled_hover_text(
                    "On the link, record the machine: handoff run --scenario excitation --backend udp://… --csv log.csv",
                )
            } else {
                button.on_hover_text(
                    "Runs the `excitation` scenario on the simulated gantry (the running plant and gains) and writes its log to the Log path.",
                )
            };
            if button.clicked() {
                let path = PathBuf::from(self.log_path.trim());
                if path.as_os_str().is_empty() {
                    self.note = Some(Note::error("Log: give the path to write the recording to"));
                } else if let Err(e) = self.recorder.start(path, *view.plant, *view.running) {
                    self.note = Some(Note::error(e));
                } else {
                    self.note = Some(Note::info("recording the excitation…"));
                }
            }
            if self.recorder.running() {
                ui.spinner();
            } else if let Some(r) = &self.recorded {
                ui.weak(format!("last: {} samples in {}", r.samples, r.path.display()));
            }
        });
    }

    /// One tick per plant field, by group, with its bounds once ticked.
    fn parameter_picker(&mut self, ui: &mut Ui, base: &PlantParams) {
        let mut groups: Vec<&str> = Vec::new();
        for spec in PLANT_SPECS {
            if !groups.contains(&spec.group) {
                groups.push(spec.group);
            }
        }
        for group in groups {
            let ticked = PLANT_SPECS
                .iter()
                .filter(|s| s.group == group && self.chosen.contains_key(s.path))
                .count();
            egui::CollapsingHeader::new(format!("{group} ({ticked} ticked)"))
                .id_salt(("identify group", group))
                .default_open(OPEN_GROUPS.contains(&group))
                .show(ui, |ui| {
                    for spec in PLANT_SPECS.iter().filter(|s| s.group == group) {
                        ui.horizontal(|ui| {
                            let mut ticked = self.chosen.contains_key(spec.path);
                            let base_value: Vec<f64> = spec.elements(base).collect();
                            let response = ui
                                .checkbox(&mut ticked, spec.path)
                                .on_hover_text(format!("{} [{}]: {}", spec.symbol, spec.unit, spec.help));
                            if response.changed() {
                                if ticked {
                                    self.chosen.insert(spec.path, String::new());
                                } else {
                                    self.chosen.remove(spec.path);
                                }
                            }
                            if let Some(range) = self.chosen.get_mut(spec.path) {
                                ui.add(
                                    egui::TextEdit::singleline(range)
                                        .id_salt(("identify bounds", spec.path))
                                        .desired_width(110.0)
                                        .hint_text(format!("{}..{}", spec.min, spec.max)),
                                )
                                .on_hover_text("Bounds LO..HI; empty: the spec table's range.");
                            }
                            ui.weak(format!("now {} {}", fmt_values(&base_value), spec.unit));
                        });
                    }
                });
        }
    }
}

fn fmt_values(values: &[f64]) -> String {
    values.iter().map(|v| format!("{v}")).collect::<Vec<_>>().join(" / ")
}

/// The fitted values, the residuals and the plots of one fit.
fn result_view(ui: &mut Ui, fitted: &Fitted) {
    let id = &fitted.identification;
    ui.label(RichText::new(format!("Fitted to {}", fitted.source)).strong());
    values_grid(ui, id);
    residuals_grid(ui, id);
    verdict_view(ui, id);
    replay_plots(ui, fitted);
}

/// Each fitted value with its base, ±1σ and bounds.
fn values_grid(ui: &mut Ui, id: &Identification) {
    egui::Grid::new("identify result")
        .striped(true)
        .num_columns(4)
        .show(ui, |ui| {
            ui.strong("parameter");
            ui.strong("base");
            ui.strong("fitted ± 1σ");
            ui.strong("bounds");
            ui.end_row();
            for v in &id.values {
                ui.label(&v.key);
                ui.label(format!("{:.6}", v.initial));
                let sigma = v.uncertainty.map_or("–".to_string(), |u| format!("{u:.2e}"));
                ui.label(format!("{:.6} ± {sigma}", v.fitted));
                let bounds = format!("{} ..= {}", v.lower, v.upper);
                if v.at_bound {
                    ui.colored_label(
                        crate::gui::panels::tuning::REFUSED_COLOR,
                        format!("{bounds} (AT BOUND)"),
                    );
                } else {
                    ui.label(bounds);
                }
                ui.end_row();
            }
        });
    ui.weak(
        "σ: the largest of the curvature's, the spread over the replay segments and a block jackknife; a bias every part of the log shares does not show in it.",
    );
}

/// Each axis's RMS residual before and after the fit, against the floor the log allows.
fn residuals_grid(ui: &mut Ui, id: &Identification) {
    egui::Grid::new("identify residuals")
        .striped(true)
        .num_columns(5)
        .show(ui, |ui| {
            ui.strong("axis");
            ui.strong("RMS residual, base [mm]");
            ui.strong("fitted [mm]");
            ui.strong("floor [mm]");
            ui.strong("logged std [mm]");
            ui.end_row();
            for r in &id.residuals {
                ui.label(r.axis);
                ui.label(format!("{:.3}", 1e3 * r.rms_before_m));
                ui.label(format!("{:.3}", 1e3 * r.rms_after_m));
                ui.label(format!("{:.4} ({:.1}×)", 1e3 * r.floor_m, r.rms_after_m / r.floor_m));
                ui.label(format!("{:.2}", 1e3 * r.logged_std_m));
                ui.end_row();
            }
        });
}

/// The logged position of each axis against its replays with the base and the fitted values.
fn replay_plots(ui: &mut Ui, fitted: &Fitted) {
    for (axis, name) in AXIS_NAMES.iter().enumerate() {
        let mut plot = Plot::new(("identify replay", axis))
            .height(REPLAY_PLOT_HEIGHT)
            .x_axis_label("t [s]")
            .y_axis_label(format!("x_{name} [mm]"))
            .allow_scroll(false);
        // One legend for the three plots (the same three lines each), small, on the first.
        if axis == 0 {
            plot = plot.legend(
                Legend::default()
                    .position(egui_plot::Corner::LeftTop)
                    .text_style(egui::TextStyle::Small)
                    .background_alpha(0.5),
            );
        }
        let response = plot.show(ui, |plot| {
            plot.line(Line::new("logged", PlotPoints::new(fitted.logged_mm[axis].clone())).width(2.0));
            plot.line(
                Line::new("replayed (base)", PlotPoints::new(fitted.base_mm[axis].clone()))
                    .style(LineStyle::dashed_dense()),
            );
            plot.line(Line::new(
                "replayed (fitted)",
                PlotPoints::new(fitted.replayed_mm[axis].clone()),
            ));
        });
        #[cfg(test)]
        ui.data_mut(|d| {
            d.insert_temp(
                egui::Id::unique(("identify replay area", axis)),
                *response.transform.frame(),
            )
        });
        #[cfg(not(test))]
        let _ = response;
    }
}

/// Each replay plot's height with its time axis: a plot area of about 130 px (60 px before).
const REPLAY_PLOT_HEIGHT: f32 = 170.0;

/// The fit's verdict: its warnings, or that it has none.
fn verdict_view(ui: &mut Ui, id: &Identification) {
    if id.verdict.trustworthy {
        ui.label("Verdict: the residual lies near the floor the log allows; no value on a bound, none confounded.");
    }
    for warning in &id.verdict.warnings {
        ui.colored_label(crate::gui::panels::tuning::REFUSED_COLOR, format!("Warning: {warning}"));
    }
}

pub type AxisLines = [Vec<[f64; 2]>; 3];

/// Positions per axis in mm against the trace's time, every n-th sample so a line has at most
/// [`MAX_PLOT_POINTS`].
fn plot_lines(trace: &Trace, positions: &[handoff::common::axes::Axes]) -> AxisLines {
    let stride = trace.len().div_ceil(MAX_PLOT_POINTS).max(1);
    std::array::from_fn(|axis| {
        trace
            .time_s
            .iter()
            .zip(positions)
            .step_by(stride)
            .map(|(t, x)| [*t, 1e3 * x[axis]])
            .collect()
    })
}
