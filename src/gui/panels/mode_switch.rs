//! The mode switch: the button (Space does the same), the mode with Φ as a progress bar, and the
//! readiness light for Theorem 1's condition (ẋ_m ≈ 0).

use eframe::egui;
use egui::{Color32, RichText, Ui};
use handoff::control::Mode;
use handoff::runtime::{LoopStatus, Tick};

use crate::gui::app::Action;

/// The mode as the operator reads it, and Φ.
pub fn mode_label(status: &LoopStatus, latest: Option<&Tick>) -> (String, f64) {
    if status.fault.is_some() {
        return ("FAULT STOP — drives off".into(), 0.0);
    }
    let Some(tick) = latest else {
        return ("–".into(), 0.0);
    };
    let c = &tick.main.controller;
    let text = if c.phi <= 0.0 {
        "AgM — augmentation".to_string()
    } else if c.phi >= 1.0 {
        "AutM — autonomous".to_string()
    } else {
        format!("transition → {} (Φ = {:.2})", c.target_mode.short_name(), c.phi)
    };
    (text, c.phi)
}

/// `block_switch_while_moving` is the setting under the light.
pub fn show(
    ui: &mut Ui,
    status: &LoopStatus,
    latest: Option<&Tick>,
    block_switch_while_moving: &mut bool,
    actions: &mut Vec<Action>,
) {
    let (mode_text, phi) = mode_label(status, latest);
    let button_text = match status.requested_mode {
        Mode::Augmentation => "Switch to AutM  (Space)",
        Mode::Autonomous => "Switch to AgM  (Space)",
    };
    let button = egui::Button::new(RichText::new(button_text).size(20.0).strong())
        .min_size(egui::vec2(ui.available_width(), 44.0));
    if ui.add(button).clicked() {
        actions.push(Action::ToggleMode);
    }
    ui.label(RichText::new(mode_text).size(18.0).strong());
    ui.add(egui::ProgressBar::new(phi as f32).text(format!("Φ = {phi:.2}")));
    let stationary = latest.is_some_and(|t| t.main_stationary);
    ui.horizontal(|ui| {
        let (color, text) = if stationary {
            (Color32::from_rgb(80, 200, 90), "ready: robot stationary (ẋ_m ≈ 0)")
        } else {
            (
                Color32::from_rgb(230, 160, 40),
                "moving: a switch now breaks Theorem 1's condition",
            )
        };
        let (rect, _) = ui.allocate_exact_size(egui::vec2(14.0, 14.0), egui::Sense::hover());
        ui.painter().circle_filled(rect.center(), 6.0, color);
        ui.label(text);
    });
    ui.checkbox(block_switch_while_moving, "block a switch while moving");
}
