//! The top bar: presets (load, save, what runs), then the backend (simulated gantry or the UDP
//! link, with the link's form under it), the pace, reset and the emergency stop.

use eframe::egui;
use egui::{Color32, RichText, Ui};
use handoff::runtime::{LoopStatus, Pace};
use std::path::PathBuf;

use crate::gui::panels::commands::{Action, Step};
use crate::gui::panels::link::{self, LinkRequest};
use crate::gui::panels::settings::Settings;
use crate::gui::panels::tuning;
use crate::gui::presets::{self, PresetRequest};

/// What the top bar shows besides the settings it edits.
pub struct ToolbarView<'a> {
    pub preset_name: &'a str,
    pub preset_source: &'a str,
    /// The parameters differ from the loaded preset.
    pub modified: bool,
    pub available_presets: &'a [PathBuf],
    pub native_dialogs: bool,
    pub status: &'a LoopStatus,
    /// The connected link's description; `None` on the simulated gantry.
    pub link: Option<&'a str>,
    /// While attached to a controller on the machine: what it runs, in one line.
    pub tuner: Option<&'a str>,
    /// Why the last connect failed.
    pub link_error: Option<&'a str>,
    pub sample_time_s: f64,
}

pub fn show(ui: &mut Ui, settings: &mut Settings, view: &ToolbarView, actions: &mut Vec<Action>) {
    preset_row(ui, settings, view, actions);
    backend_row(ui, settings, view, actions);
    if settings.show_link_form || view.link.is_some() {
        link_form(ui, settings, view, actions);
    }
}

fn preset_row(ui: &mut Ui, settings: &mut Settings, view: &ToolbarView, actions: &mut Vec<Action>) {
    ui.horizontal_wrapped(|ui| {
        ui.strong("Handoff");
        ui.separator();
        if let Some(request) = presets::bar(
            ui,
            &mut settings.preset_path_field,
            view.available_presets,
            view.native_dialogs,
        ) {
            actions.push(match request {
                PresetRequest::Load(p) => Action::LoadPreset(p),
                PresetRequest::Save(p) => Action::SavePreset(p),
                PresetRequest::NoDialog => Action::NoFileDialog,
            });
        }
        ui.separator();
        ui.label(format!("running: {}", view.preset_name))
            .on_hover_text(view.preset_source);
        if view.modified {
            ui.label(RichText::new("* modified").color(tuning::MODIFIED_COLOR));
        }
        // On the first row, which has room at 1280 px: the second keeps the run's controls
        // (and a fault's Reset) on one line.
        ui.separator();
        ui.checkbox(&mut settings.show_tuning, "tuning panel");
        if ui
            .button("Help (F1)")
            .on_hover_text("A first run (guide, press, switch, let go) and every keyboard shortcut")
            .clicked()
        {
            actions.push(Action::ToggleHelp);
        }
        // The demos one click away at any window size (the demo panel itself is further down
        // the right panel).
        ui.menu_button("Demos", |ui| {
            for demo in crate::gui::panels::demo::DEMOS {
                if ui.button(format!("{}: {}", demo.label, demo.story)).clicked() {
                    actions.push(Action::StartDemo(demo.id));
                    ui.close();
                }
            }
            if ui.button("Back to the interactive gantry").clicked() {
                actions.push(Action::StopDemo);
                ui.close();
            }
        });
    });
}

fn backend_row(ui: &mut Ui, settings: &mut Settings, view: &ToolbarView, actions: &mut Vec<Action>) {
    ui.horizontal_wrapped(|ui| {
        ui.label("Backend");
        let link = view.link.is_some();
        backend_choice(ui, settings, link, actions);
        ui.separator();
        pace_controls(ui, settings, view, actions);
        run_stops(ui, view, link, actions);
    });
}

/// "simulated gantry" or "UDP link…".
fn backend_choice(ui: &mut Ui, settings: &mut Settings, link: bool, actions: &mut Vec<Action>) {
    if ui
        .selectable_label(!link && !settings.show_link_form, "simulated gantry")
        .clicked()
    {
        settings.show_link_form = false;
        if link {
            actions.push(Action::DisconnectLink);
        }
    }
    if ui
        .selectable_label(link || settings.show_link_form, "UDP link…")
        .on_hover_text("A real gantry's target, or `handoff gantry-sim`, over the UDP protocol")
        .clicked()
    {
        settings.show_link_form = true;
    }
}

/// Speed, pause and single steps: disabled on the link.
fn pace_controls(ui: &mut Ui, settings: &mut Settings, view: &ToolbarView, actions: &mut Vec<Action>) {
    let link = view.link.is_some();
    // On the link the machine is the clock: no speed, no pause, no single steps.
    ui.add_enabled_ui(!link, |ui| {
        ui.label("Speed");
        let slider = egui::Slider::new(&mut settings.speed, Pace::MIN_SPEED..=Pace::MAX_SPEED)
            .logarithmic(true)
            .suffix("×");
        if ui.add_enabled(!settings.as_fast_as_possible, slider).changed() {
            actions.push(Action::ApplyPace);
        }
        if ui
            .checkbox(&mut settings.as_fast_as_possible, "as fast as possible")
            .on_hover_text("No pacing: for scripted demo runs")
            .changed()
        {
            actions.push(Action::ApplyPace);
        }
        ui.separator();
        let paused = view.status.paused;
        if ui
            .button(if paused { "Run" } else { "Pause" })
            .on_hover_text("P")
            .clicked()
        {
            actions.push(Action::SetPaused(!paused));
        }
        ui.label("Step");
        for (label, step, hover) in [
            ("1 sample", Step::Sample, "→"),
            ("10 ms", Step::TenMs, "Ctrl+→"),
            ("100 ms", Step::HundredMs, "Shift+→"),
        ] {
            if ui
                .add_enabled(paused, egui::Button::new(label).small())
                .on_hover_text(format!("Paused: advance {label} ({hover})"))
                .on_disabled_hover_text("Pause first (P)")
                .clicked()
            {
                actions.push(Action::Step(step));
            }
        }
    })
    .response
    .on_disabled_hover_text("The machine sets the pace on the link");
}

/// Reset, the emergency stop and, after a fault, "Reset fault".
fn run_stops(ui: &mut Ui, view: &ToolbarView, link: bool, actions: &mut Vec<Action>) {
    let reset_hover = if link {
        "Reconnect the link (a fresh run)"
    } else {
        "Restart the run from rest"
    };
    if ui.button("Reset").on_hover_text(reset_hover).clicked() {
        actions.push(Action::Reset);
    }
    ui.separator();
    let stop = egui::Button::new(
        RichText::new("EMERGENCY STOP (F12 / Esc)")
            .strong()
            .color(Color32::WHITE),
    )
    .fill(Color32::from_rgb(190, 30, 30));
    if ui.add(stop).clicked() {
        actions.push(Action::EmergencyStop);
    }
    if view.status.fault.is_some() && ui.button("Reset fault").clicked() {
        actions.push(Action::ResetFault);
    }
}

fn link_form(ui: &mut Ui, settings: &mut Settings, view: &ToolbarView, actions: &mut Vec<Action>) {
    let link_view = link::LinkView {
        connected: view.link,
        tuner: view.tuner,
        health: view.status.health,
        error: view.link_error,
        sample_time_s: view.sample_time_s,
    };
    match link::form(ui, &mut settings.link, &link_view) {
        Some(LinkRequest::Connect) => actions.push(Action::ConnectLink),
        Some(LinkRequest::Disconnect) => {
            settings.show_link_form = false;
            actions.push(Action::DisconnectLink);
        }
        Some(LinkRequest::Tare) => actions.push(Action::TareForce),
        None => {}
    }
}
