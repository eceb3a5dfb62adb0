//! The two fitting windows of issue 12: "Identify" (the plant from a log) and "Suggest gains"
//! (a robust gain search). Each runs its computation as a [`job::Job`] on its own thread: the
//! frame only polls it, and the control thread never sees it. What they change goes through the
//! app's [`Action`]s like every other panel's edits.

use eframe::egui;
use egui::{Color32, Ui};
use handoff::params::{ControllerParams, Preset};
use handoff::sim::plant::PlantParams;

use crate::gui::panels::commands::Action;

mod identify_panel;
pub mod job;
mod record;
mod suggest_panel;

pub use identify_panel::IdentifyPanel;
pub use suggest_panel::SuggestPanel;

/// Both windows' state over the session.
#[derive(Default)]
pub struct FitPanels {
    pub identify: IdentifyPanel,
    pub suggest: SuggestPanel,
}

/// What the windows read of the app.
pub struct FitView<'a> {
    /// The running plant: where a fit starts.
    pub plant: &'a PlantParams,
    /// The loaded preset, and the edited set the tuning panel shows: where a search starts.
    pub preset: &'a Preset,
    pub params: &'a ControllerParams,
    /// The set the control thread runs: what a suggestion is compared with.
    pub running: &'a ControllerParams,
    pub gain_ramp_s: f64,
    pub on_link: bool,
    pub native_dialogs: bool,
}

/// A line of news in a window: what the last action did, or why it could not.
#[derive(Clone, Debug, PartialEq)]
pub struct Note {
    pub text: String,
    pub is_error: bool,
}

impl Note {
    pub fn info(text: impl Into<String>) -> Self {
        Self {
            text: text.into(),
            is_error: false,
        }
    }

    pub fn error(text: impl Into<String>) -> Self {
        Self {
            text: text.into(),
            is_error: true,
        }
    }

    fn show(&self, ui: &mut Ui) {
        let color = if self.is_error {
            crate::gui::panels::link::ERROR_COLOR
        } else {
            Color32::from_rgb(140, 210, 140)
        };
        ui.add(egui::Label::new(egui::RichText::new(&self.text).color(color)).wrap());
    }
}

/// The buttons that open the windows (a spinner beside one whose job runs).
pub fn open_buttons(ui: &mut Ui, panels: &mut FitPanels) {
    ui.horizontal(|ui| {
        ui.toggle_value(&mut panels.identify.open, "Identify…")
            .on_hover_text("Fit the simulated plant to a log of your gantry.");
        if panels.identify.running() {
            ui.spinner();
        }
        ui.toggle_value(&mut panels.suggest.open, "Suggest gains…")
            .on_hover_text("Search gains that make the transition best in the worst case over a grid.");
        if panels.suggest.running() {
            ui.spinner();
        }
    });
}

/// Polls both jobs (open or not) and draws the open windows.
pub fn show(ctx: &egui::Context, panels: &mut FitPanels, view: &FitView, actions: &mut Vec<Action>) {
    panels.identify.poll();
    panels.suggest.poll();
    // Side by side over the plots, clear of the tuning column (its buttons open them) and of the
    // operator column; as tall as the window allows, the results scroll.
    let screen = ctx.content_rect();
    let height = (screen.height() - 140.0).max(400.0);
    let identify = &mut panels.identify;
    let mut open = identify.open;
    egui::Window::new("Identify")
        .open(&mut open)
        .default_pos(screen.left_top() + egui::vec2(350.0, 90.0))
        .default_size([560.0, height])
        .vscroll(true)
        .show(ctx, |ui| identify.show(ui, view, actions));
    identify.open = open;
    let suggest = &mut panels.suggest;
    let mut open = suggest.open;
    egui::Window::new("Suggest gains")
        .open(&mut open)
        .default_pos(screen.left_top() + egui::vec2(930.0, 90.0))
        .default_size([520.0, height])
        .vscroll(true)
        .show(ctx, |ui| suggest.show(ui, view, actions));
    suggest.open = open;
}
