//! The application: persisted settings, the runtime's host end, and the frame.
//!
//! Each frame first takes what the control thread produced (ticks into the history, the status),
//! then draws. Panels (in [`super::panels`]) return [`Action`]s; [`HandoffApp::apply`] (in
//! [`actions`]) turns them into commands for the control thread or file operations; [`runs`]
//! starts, connects and hands back runs. The GUI computes nothing the control thread computed.

use eframe::egui;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use egui::Ui;
use handoff::common::signals::HandInput;
use handoff::control::ControllerKind;
use handoff::host::safety::SafetyLimits;
use handoff::link::udp::ForceBiasRequest;
use handoff::params::{ControllerParams, Preset};
use handoff::runtime::{Command, LoopStatus, PacingConfig, Rig, Runtime, Tick};
use handoff::sim::plant::PlantParams;

use super::frame_stats::FrameStats;
use super::panels::compare::Compared;
use super::panels::fit::{self, FitPanels, FitView};
use super::panels::hand_view::{self, HandView};
use super::panels::plots;
use super::panels::tuning::{self, TuningState};
use super::panels::{self, demo::DemoView, status_bar::StatusView, toolbar::ToolbarView};
use super::png_export::{PngJob, PngOutcome};
use super::presets;
use handoff::eval::history::{self, History};

mod actions;
mod attached;
mod keys;
mod run_views;
mod runs;

pub use super::panels::commands::{Action, RunKind, Step};
pub use super::panels::settings::Settings;
pub use run_views::RunViews;
use runs::{interactive_gantry, pace_of};

/// Where the interactive gantry starts: above the platform centre.
pub const START_POSITION_M: [f64; 3] = [0.4, 0.3, 0.12];

/// A message for the operator, shown as a note next to what caused it.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    pub text: String,
    pub is_error: bool,
    /// Where on screen it is shown: by the control that was clicked, or by the mode switch for a
    /// key.
    pub anchor: Option<egui::Pos2>,
    pub shown_at: Instant,
}

impl Message {
    pub fn new(text: impl Into<String>, is_error: bool) -> Self {
        Self {
            text: text.into(),
            is_error,
            anchor: None,
            shown_at: Instant::now(),
        }
    }

    /// How long the note stays: an error long enough to read twice.
    fn lifetime(&self) -> Duration {
        if self.is_error {
            Duration::from_secs(15)
        } else {
            Duration::from_secs(4)
        }
    }
}

pub struct HandoffApp {
    pub settings: Settings,
    pub runtime: Runtime,
    /// The loaded preset (the reference of "modified").
    pub preset: Preset,
    pub preset_source: String,
    /// The edited parameter set (what the GUI asked the control thread for).
    pub params: ControllerParams,
    /// The run's plant (defaults, or the scenario's), the reference of the plant knobs.
    pub plant_reference: PlantParams,
    pub plant: PlantParams,
    /// The current run's history, events and metrics (one reset: [`RunViews::begin`]).
    pub views: RunViews,
    pub status: LoopStatus,
    pub hand_view: HandView,
    last_hand: HandInput,
    pub message: Option<Message>,
    pub frames: FrameStats,
    pub run: RunKind,
    /// The runs compared in the current run, in the order of its rig's twins.
    pub compared: Vec<Compared>,
    /// Manual runtime (tests): samples stepped per frame.
    pub manual_steps_per_frame: usize,
    native_dialogs: bool,
    available_presets: Vec<PathBuf>,
    presets_listed: Option<Instant>,
    paused: bool,
    /// Why the last connect failed.
    pub link_error: Option<String>,
    force_bias: Option<ForceBiasRequest>,
    /// A PNG asked for, sent as a screenshot command by the next frame.
    png_request: Option<(PathBuf, bool)>,
    /// The screenshot on its way.
    pub png_job: Option<PngJob>,
    /// Where the plots were drawn in the latest frame.
    plot_rect: Option<egui::Rect>,
    /// The tuning panel's refused values and edit log.
    pub tuning: TuningState,
    /// Where this frame's messages are shown (see [`Message::anchor`]).
    message_anchor: Option<egui::Pos2>,
    /// Where the mode switch was drawn (messages caused by a key are shown there).
    switch_rect: Option<egui::Rect>,
    /// The shortcut help window (F1 or ?).
    pub show_help: bool,
    /// A text field had the keyboard at the end of the last frame (what Esc closes first).
    typing: bool,
    /// The export rows (CSV, PNG) under the plot controls.
    pub show_export: bool,
    /// The plots' time cursors (scrub, A, B).
    pub cursors: plots::Cursors,
    /// The Identify and Suggest gains windows and their jobs.
    pub fit: FitPanels,
    /// Attached to a machine that runs the controller itself (the link form's "Attach to
    /// controller on machine"): samples come from its telemetry, edits go to it.
    attached: Option<attached::AttachSession>,
}

impl HandoffApp {
    /// The app over a runtime. `threaded` spawns the control thread; otherwise the runtime is
    /// stepped by the frame (tests).
    pub fn new(settings: Settings, preset: Preset, preset_source: String, threaded: bool) -> anyhow::Result<Self> {
        let plant = PlantParams::default();
        let params = preset.controller;
        let rig = Rig::simulated(
            interactive_gantry(plant, params.sample_time_s),
            ControllerKind::Proposed,
            params,
        );
        let runtime = if threaded {
            Runtime::spawn(rig, pace_of(&settings), PacingConfig::default())?
        } else {
            Runtime::manual(rig)
        };
        let mut app = Self {
            settings,
            runtime,
            params,
            preset,
            preset_source,
            plant_reference: plant,
            plant,
            views: RunViews::begin(0, 0),
            status: LoopStatus::default(),
            hand_view: HandView::default(),
            last_hand: HandInput::RELEASED,
            message: None,
            frames: FrameStats::default(),
            run: RunKind::Interactive,
            compared: Vec::new(),
            manual_steps_per_frame: 10,
            native_dialogs: threaded,
            available_presets: Vec::new(),
            presets_listed: None,
            paused: false,
            link_error: None,
            force_bias: None,
            png_request: None,
            png_job: None,
            plot_rect: None,
            tuning: TuningState::default(),
            message_anchor: None,
            switch_rect: None,
            show_help: false,
            typing: false,
            show_export: false,
            cursors: plots::Cursors::default(),
            fit: FitPanels::default(),
            attached: None,
        };
        if !app.settings.compare.is_empty() {
            app.apply(Action::Reset);
        }
        Ok(app)
    }

    fn send(&mut self, command: Command) {
        if let Some(session) = &self.attached {
            use attached::AttachRequest;
            let request = match command {
                Command::SetParams { params, ramp_s } => {
                    let mut preset = self.preset.clone();
                    preset.controller = params;
                    Some(AttachRequest::Params {
                        preset: Box::new(preset),
                        ramp_s,
                    })
                }
                Command::ToggleMode => {
                    session.toggle_mode();
                    return;
                }
                Command::RequestMode(mode) => Some(AttachRequest::Mode(mode)),
                Command::EmergencyStop => Some(AttachRequest::EmergencyStop),
                Command::TarePayload => Some(AttachRequest::Tare),
                Command::ResetFault => Some(AttachRequest::ResetFault),
                // Pause, pace, plant, hand and a new rig are the local simulation's, paused
                // underneath the attached run.
                _ => None,
            };
            if let Some(request) = request {
                session.send(request);
                return;
            }
        }
        if let Err(command) = self.runtime.send(command) {
            self.error(format!("control thread busy, command dropped: {command:?}"));
        }
    }

    /// Takes what the control thread produced since the last frame.
    pub fn poll_runtime(&mut self) {
        if self.attached.is_some() {
            self.poll_attached();
            return;
        }
        if self.runtime.is_manual() {
            self.runtime.step_manually(self.manual_steps_per_frame);
        }
        let mut latest = None;
        let views = &mut self.views;
        let transmission = self.params.model.transmission_m_per_rad;
        let twins = self.compared.len();
        self.runtime.drain_ticks(|tick| {
            if tick.rig_generation != views.generation {
                *views = RunViews::begin(tick.rig_generation, twins);
            }
            if views.twin_histories.len() < twins && views.history.is_empty() {
                // The run began without a sample (see below); its twins' histories start here.
                views.twin_histories.resize_with(twins, History::new);
            }
            // A fault stop's samples show the measured robot and gaps, not the zeros of the
            // controller that holds.
            let tick = Tick {
                main: history::for_display(&tick.main, &transmission),
                twins: tick.twins.map(|g| g.map(|g| history::for_display(&g, &transmission))),
                ..*tick
            };
            views.history.push(&tick.main);
            for (sample, h) in tick.twins.iter().zip(views.twin_histories.iter_mut()) {
                if let Some(sample) = sample {
                    h.push(sample);
                }
            }
            latest = Some(tick);
        });
        if latest.is_some() {
            self.views.latest = latest;
        }
        self.status = *self.runtime.status();
        // A new rig that has delivered no sample yet (a link waiting for its machine): its run
        // has begun all the same.
        if self.status.rig_generation > self.views.generation {
            self.views = RunViews::begin(self.status.rig_generation, 0);
        }
        let mut new_events = Vec::new();
        self.runtime.drain_events(|e| new_events.push(*e));
        for e in new_events {
            // Every tick of an older rig was drained above, so a newer rig's event starts its run.
            if e.rig_generation > self.views.generation {
                self.views = RunViews::begin(e.rig_generation, 0);
            }
            if e.rig_generation == self.views.generation {
                self.views.push_event(e.event);
            }
        }
        self.runtime.drop_retired_rigs();
        if !self.status.paused {
            // Running again: the views follow the newest sample.
            self.cursors.scrub_s = None;
        }
        let views = &mut self.views;
        let twins: Vec<_> = views.twin_histories.iter().zip(self.compared.iter().copied()).collect();
        views
            .metrics
            .refresh(&views.history, &twins, &self.params, self.cursors.scrub_s, false);
    }

    /// The instant the views show: the time cursor's sample while paused and scrubbing, else
    /// the newest.
    pub fn shown_tick(&self) -> Option<Tick> {
        let Some(t) = self.cursors.scrub_s else {
            return self.views.latest;
        };
        let index = self.views.history.nearest_index(t)?;
        let mut twins = [None; handoff::runtime::MAX_TWINS];
        for (slot, g) in twins.iter_mut().zip(&self.views.twin_histories) {
            *slot = g.nearest_index(t).map(|i| g.sample(i));
        }
        Some(Tick {
            rig_generation: self.views.generation,
            main: self.views.history.sample(index),
            // The readiness light stays the live one: a switch acts now, not at the cursor.
            main_stationary: self.views.latest.is_some_and(|l| l.main_stationary),
            twins,
        })
    }

    /// The main run's name beside compared runs: the proposed controller and the preset it
    /// runs, marked when edited ("proposed/paper", "proposed/paper (edited)").
    pub fn main_run_name(&self) -> String {
        let edited = if self.params == self.preset.controller {
            ""
        } else {
            " (edited)"
        };
        format!("{}/{}{edited}", ControllerKind::Proposed.name(), self.preset.name)
    }

    /// The compared runs' histories with what they are (what the plots and metrics are given).
    #[cfg(test)]
    pub fn twin_views(&self) -> Vec<(&History, Compared)> {
        self.views
            .twin_histories
            .iter()
            .zip(self.compared.iter().copied())
            .collect()
    }

    /// The mode as the operator reads it, and Φ (tests read it here).
    #[cfg(test)]
    pub fn mode_label(&self) -> (String, f64) {
        panels::mode_switch::mode_label(&self.status, self.views.latest.as_ref())
    }

    fn info(&mut self, text: impl Into<String>) {
        self.message = Some(Message {
            anchor: self.message_anchor,
            ..Message::new(text, false)
        });
    }

    fn error(&mut self, text: impl Into<String>) {
        self.message = Some(Message {
            anchor: self.message_anchor,
            ..Message::new(text, true)
        });
    }

    /// Where the holder was last drawn in a projection (tests drag from there).
    #[cfg(test)]
    pub fn hand_view_holder_screen(&self, projection: hand_view::Projection) -> Option<egui::Pos2> {
        self.hand_view.holder_screen[projection as usize]
    }

    fn refresh_preset_list(&mut self) {
        if self.presets_listed.is_none_or(|t| t.elapsed() > Duration::from_secs(2)) {
            self.available_presets = presets::list_presets(std::path::Path::new(presets::PRESET_FOLDER));
            self.presets_listed = Some(Instant::now());
        }
    }

    /// The whole window. Returns nothing: every change goes through [`Self::apply`].
    pub fn draw(&mut self, ui: &mut Ui) {
        let started = Instant::now();
        let mut actions = Vec::new();
        let ctx = ui.ctx().clone();

        let open = keys::Open {
            typing: self.typing,
            help: self.show_help,
        };
        keys::shortcuts(&ctx, open, &mut actions);
        // A message caused by a click is shown where the pointer clicked; one caused by a key
        // by the mode switch.
        self.message_anchor = if ctx.input(|i| i.pointer.any_click() || i.pointer.any_released()) {
            ctx.input(|i| i.pointer.interact_pos())
        } else {
            self.switch_rect.map(|r| r.left_bottom())
        };
        self.dropped_files(&ctx, &mut actions);
        self.refresh_preset_list();

        // The panels leave their background to the frame's clear (`clear_color`, the panels'
        // colour): a software renderer fills and blends every pixel of a filled panel, the
        // whole window once more each frame.
        let side = egui::Frame::side_top_panel(ui.style()).fill(egui::Color32::TRANSPARENT);
        let central = egui::Frame::central_panel(ui.style()).fill(egui::Color32::TRANSPARENT);
        egui::Panel::top("toolbar")
            .frame(side)
            .show(ui, |ui| self.toolbar(ui, &mut actions));
        egui::Panel::bottom("status")
            .frame(side)
            .show(ui, |ui| self.status_bar(ui, &mut actions));
        if self.settings.show_tuning {
            egui::Panel::left("tuning")
                .frame(side)
                .resizable(true)
                .default_size(340.0)
                .show(ui, |ui| self.tuning_panel(ui, &mut actions));
        }
        egui::Panel::right("operator")
            .frame(side)
            .resizable(true)
            .default_size(370.0)
            // Wide content (a long line, the metrics table) must not squeeze the plots.
            .max_size(440.0)
            .show(ui, |ui| self.operator_side(ui, &mut actions));
        egui::CentralPanel::default()
            .frame(central)
            .show(ui, |ui| self.plots_panel(ui, &mut actions));

        let fit_view = FitView {
            plant: &self.plant,
            preset: &self.preset,
            params: &self.params,
            running: self.status.params.as_ref().unwrap_or(&self.params),
            gain_ramp_s: self.settings.gain_ramp_s,
            on_link: self.is_link(),
            native_dialogs: self.native_dialogs,
        };
        fit::show(&ctx, &mut self.fit, &fit_view, &mut actions);

        for action in actions {
            self.apply(action);
        }
        keys::help_window(&ctx, &mut self.show_help);
        self.show_message(&ctx);
        self.advance_png(&ctx);
        self.typing = ctx.egui_wants_keyboard_input();
        self.frames.record(started.elapsed().as_secs_f64());
    }

    /// A preset dropped on the window: loaded from its path, or from its bytes (a browser drop).
    fn dropped_files(&mut self, ctx: &egui::Context, actions: &mut Vec<Action>) {
        for file in ctx.input(|i| i.raw.dropped_files.clone()) {
            let path = file.path();
            if path.is_file() {
                actions.push(Action::LoadPreset(path.to_path_buf()));
            } else {
                match file.bytes() {
                    Ok(bytes) => actions.push(Action::LoadPresetText {
                        text: String::from_utf8_lossy(&bytes).into_owned(),
                        source: path.display().to_string(),
                    }),
                    Err(e) => self.error(format!("dropped file not read: {e}")),
                }
            }
        }
    }

    /// The left panel: the fit windows' buttons and the tuning panel, whose outcome becomes actions.
    fn tuning_panel(&mut self, ui: &mut Ui, actions: &mut Vec<Action>) {
        fit::open_buttons(ui, &mut self.fit);
        egui::ScrollArea::vertical().show(ui, |ui| {
            let view = tuning::TuningView {
                params: &self.params,
                plant: &self.plant,
                reference_params: &self.preset.controller,
                reference_plant: &self.plant_reference,
                running_params: self.status.params.as_ref().unwrap_or(&self.params),
            };
            let outcome = tuning::show(ui, &view, &mut self.tuning, &mut self.settings.gain_ramp_s);
            for (key, value, continuing) in outcome.edits {
                actions.push(Action::EditField { key, value, continuing });
            }
            if let Some(candidate) = outcome.params_candidate {
                actions.push(Action::EditParams(Box::new(candidate)));
            }
            for (asked, action) in [
                (outcome.undo, Action::Undo),
                (outcome.redo, Action::Redo),
                (outcome.revert_params, Action::RevertParams),
                (outcome.revert_plant, Action::RevertPlant),
            ] {
                if asked {
                    actions.push(action);
                }
            }
        });
    }

    /// The right panel: the pinned controls, and the operator panel scrolling under them.
    fn operator_side(&mut self, ui: &mut Ui, actions: &mut Vec<Action>) {
        // The switch, Φ, the readiness light and a fault stop's way out stay at the top;
        // the rest scrolls under them. While the hand is held the wheel presses in Z
        // (the hand view takes it), so the panel must not slide under the cursor.
        self.pinned_controls(ui, actions);
        ui.separator();
        let wheel = self.hand_view.grabbed.is_none();
        egui::ScrollArea::vertical()
            .id_salt("operator scroll")
            .scroll_source(egui::scroll_area::ScrollSource {
                mouse_wheel: wheel,
                ..Default::default()
            })
            .show(ui, |ui| {
                // Wrapping text wraps at the panel's width instead of widening it.
                ui.set_max_width(ui.available_width());
                self.operator_panel(ui, actions);
            });
    }

    /// The central panel: the plot controls, the export form and the plots.
    fn plots_panel(&mut self, ui: &mut Ui, actions: &mut Vec<Action>) {
        plots::controls(ui, &mut self.settings.plots, &mut self.show_export);
        // What to look at in the plots, above them: at 1280×720 the demo panel is below the
        // fold of the right panel.
        panels::demo::caption(ui, &self.run);
        if self.show_export {
            panels::export::show(
                ui,
                &mut self.settings.export_path,
                &mut self.settings.png_path,
                self.settings.plots.window_s,
                &self.views.history,
                self.png_job.is_some(),
                actions,
            );
        }
        let roles = &self.params.transition.axis_roles;
        let twins: Vec<_> = self
            .views
            .twin_histories
            .iter()
            .zip(self.compared.iter().copied())
            .collect();
        let main_name = self.main_run_name();
        let data = plots::PlotData {
            history: &self.views.history,
            main_name: &main_name,
            twins: &twins,
            events: &self.views.events,
            paused: self.status.paused,
            contacting: std::array::from_fn(|axis| roles[axis] == handoff::common::axes::AxisRole::Contacting),
        };
        self.plot_rect = Some(plots::show(ui, &self.settings.plots, &data, &mut self.cursors));
    }

    fn toolbar(&mut self, ui: &mut Ui, actions: &mut Vec<Action>) {
        let link = match &self.run {
            RunKind::Link(description) => Some(description.as_str()),
            _ => None,
        };
        let tuner = self.attached.as_ref().map(|session| session.summary(&self.preset));
        let view = ToolbarView {
            tuner: tuner.as_deref(),
            preset_name: &self.preset.name,
            preset_source: &self.preset_source,
            modified: self.params != self.preset.controller,
            available_presets: &self.available_presets,
            native_dialogs: self.native_dialogs,
            status: &self.status,
            link,
            link_error: self.link_error.as_deref(),
            sample_time_s: self.params.sample_time_s,
        };
        panels::toolbar::show(ui, &mut self.settings, &view, actions);
    }

    fn status_bar(&self, ui: &mut Ui, actions: &mut Vec<Action>) {
        let view = StatusView {
            status: &self.status,
            manual: self.runtime.is_manual(),
            frames: &self.frames,
        };
        panels::status_bar::show(ui, &view, actions);
    }

    /// The note of the latest message, next to what caused it, until it expires or another
    /// replaces it.
    fn show_message(&mut self, ctx: &egui::Context) {
        let Some(message) = &self.message else { return };
        if message.shown_at.elapsed() > message.lifetime() {
            self.message = None;
            return;
        }
        let screen = ctx.content_rect();
        let anchor = message.anchor.unwrap_or(screen.center_top() + egui::vec2(-180.0, 60.0));
        // Below the control that was clicked (a button's half height and a margin), kept on
        // screen. Clicks pass through the note, so it never blocks a control.
        let pos = egui::pos2(
            (anchor.x - 40.0).clamp(screen.left() + 8.0, (screen.right() - 420.0).max(screen.left())),
            (anchor.y + 24.0).clamp(screen.top() + 8.0, (screen.bottom() - 120.0).max(screen.top())),
        );
        let color = if message.is_error {
            link_error_color()
        } else {
            ctx.global_style().visuals.text_color()
        };
        let text = message.text.clone();
        egui::Area::new(egui::Id::unique("message note"))
            .order(egui::Order::Foreground)
            .interactable(false)
            .fixed_pos(pos)
            .show(ctx, |ui| {
                egui::Frame::popup(ui.style())
                    .stroke(egui::Stroke::new(1.5, color))
                    .show(ui, |ui| {
                        ui.set_max_width(400.0);
                        ui.add(egui::Label::new(egui::RichText::new(text).color(color)).wrap());
                    });
            });
    }

    /// The top of the right-hand column, outside its scroll area: the mode switch, Φ, the
    /// readiness light, and a fault stop with its reset.
    fn pinned_controls(&mut self, ui: &mut Ui, actions: &mut Vec<Action>) {
        let shown = self.shown_tick();
        self.switch_rect = Some(panels::mode_switch::show(
            ui,
            &self.status,
            shown.as_ref(),
            &mut self.settings.block_switch_while_moving,
            actions,
        ));
        if let (Some(t), Some(tick)) = (self.cursors.scrub_s, shown) {
            ui.colored_label(
                egui::Color32::from_rgb(255, 220, 90),
                format!(
                    "paused: showing t = {:.3} s (time cursor at {t:.3} s)",
                    tick.main.time_s
                ),
            );
        }
        if let Some(fault) = self.status.fault {
            panels::fault_banner::show(ui, &fault, self.status.backend_fault_text.as_ref(), actions);
        }
    }

    /// The scrolled part of the right-hand column: the events, the virtual hand, demo and
    /// compare, and the transition metrics.
    fn operator_panel(&mut self, ui: &mut Ui, actions: &mut Vec<Action>) {
        panels::events::show(ui, &self.views.events);
        ui.separator();

        // The virtual hand.
        ui.heading("Virtual hand");
        if self.is_link() {
            ui.weak("On the link the operator's hand is real: the views show the measured position only.");
        } else {
            ui.weak("Drag the holder (blue ring). Top view: scroll while dragging to press down in Z.");
        }
        let tick = self.shown_tick();
        let gauge = hand_view::SpeedGauge {
            transmission_m_per_rad: self.params.model.transmission_m_per_rad,
            limit_rad_per_s: SafetyLimits::default().max_joint_velocity_rad_per_s,
        };
        let twin_colors: Vec<egui::Color32> = self.compared.iter().map(|c| c.color()).collect();
        if let Some(hand) = hand_view::show(
            ui,
            &mut self.hand_view,
            (tick.as_ref(), &twin_colors),
            &self.plant,
            &mut self.settings.hand,
            &gauge,
        ) {
            actions.push(Action::Hand(hand));
        }
        ui.separator();

        let demo = DemoView {
            run: &self.run,
            finished: self.status.finished,
            compare: &self.settings.compare,
            compared: &self.compared,
        };
        panels::demo::show(ui, &demo, actions);
        ui.separator();
        let main_name = self.main_run_name();
        self.views.metrics.show(ui, &main_name);
    }

    /// Sends a requested screenshot command; writes the PNG when its frame has arrived.
    fn advance_png(&mut self, ctx: &egui::Context) {
        if let Some(job) = &self.png_job {
            match job.poll() {
                PngOutcome::Pending => {}
                PngOutcome::Written { path, size } => {
                    self.png_job = None;
                    self.info(format!("saved {}×{} px to {}", size[0], size[1], path.display()));
                }
                PngOutcome::Failed(e) => {
                    let path = job.path.display().to_string();
                    self.png_job = None;
                    self.error(format!("could not save {path}: {e}"));
                }
            }
        }
        if let Some((path, whole_window)) = self.png_request.take() {
            if path.as_os_str().is_empty() {
                self.error("give a file name for the PNG");
                return;
            }
            let region = if whole_window { None } else { self.plot_rect };
            self.png_job = Some(PngJob::request(ctx, path, region));
        }
    }
}

fn link_error_color() -> egui::Color32 {
    super::panels::link::ERROR_COLOR
}

impl eframe::App for HandoffApp {
    fn logic(&mut self, ctx: &egui::Context, _frame: &mut eframe::Frame) {
        self.poll_runtime();
        // About 60 frames per second: plots are live, and an unthrottled loop under a display
        // without vsync would take a core from the control thread.
        ctx.request_repaint_after(Duration::from_millis(15));
    }

    fn ui(&mut self, ui: &mut Ui, _frame: &mut eframe::Frame) {
        self.draw(ui);
    }

    /// The panels' colour: the panels draw no background of their own (see `draw`).
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, eframe::APP_KEY, &self.settings);
    }
}
