//! The mode switch: the button (Space does the same), the mode with Φ as a progress bar, and the
//! readiness light for Theorem 1's condition (ẋ_m ≈ 0).

use eframe::egui;
use egui::{Color32, RichText, Ui};
use handoff::control::Mode;
use handoff::runtime::{LoopStatus, Tick};

use crate::gui::panels::commands::Action;
use crate::gui::panels::link;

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

/// The readiness light: its colour and text. A fault stop is not ready, however still the robot
/// is: the controller holds and a switch waits for the reset.
pub fn readiness(status: &LoopStatus, latest: Option<&Tick>) -> (Color32, &'static str) {
    if status.fault.is_some() {
        return (link::ERROR_COLOR, "not ready: fault stop (reset the fault first)");
    }
    if latest.is_some_and(|t| t.main_stationary) {
        (Color32::from_rgb(80, 200, 90), READY)
    } else {
        (
            Color32::from_rgb(230, 160, 40),
            "moving: a switch now breaks Theorem 1's condition",
        )
    }
}

const READY: &str = "ready: robot stationary (ẋ_m ≈ 0)";

/// The switch button's label: where it switches to, and its key; in a fault stop, what to do
/// first (the loop holds until the reset).
pub fn button_label(status: &LoopStatus) -> &'static str {
    if status.fault.is_some() {
        return FAULT_BUTTON;
    }
    match status.requested_mode {
        Mode::Augmentation => "Switch to AutM  (Space)",
        Mode::Autonomous => "Switch to AgM  (Space)",
    }
}

pub const FAULT_BUTTON: &str = "Fault stop — reset first";

/// `block_switch_while_moving` is the setting under the light. Returns where the switch was
/// drawn (messages of a key press are shown there).
pub fn show(
    ui: &mut Ui,
    status: &LoopStatus,
    latest: Option<&Tick>,
    block_switch_while_moving: &mut bool,
    actions: &mut Vec<Action>,
) -> egui::Rect {
    let (mode_text, phi) = mode_label(status, latest);
    let faulted = status.fault.is_some();
    let mut text = RichText::new(button_label(status)).size(20.0).strong();
    if faulted {
        text = text.color(link::ERROR_COLOR);
    }
    let button = egui::Button::new(text).min_size(egui::vec2(ui.available_width(), 44.0));
    let response = ui
        .add_enabled(!faulted, button)
        .on_disabled_hover_text("The controller holds in a fault stop: Reset fault first, then switch");
    if response.clicked() {
        actions.push(Action::ToggleMode);
    }
    let rect = response.rect;
    ui.label(RichText::new(mode_text).size(18.0).strong());
    ui.add(egui::ProgressBar::new(phi as f32).text(format!("Φ = {phi:.2}")));
    passivity_and_payload(ui, latest, actions);
    let (color, text) = readiness(status, latest);
    ui.horizontal(|ui| {
        let (rect, _) = ui.allocate_exact_size(egui::vec2(14.0, 14.0), egui::Sense::hover());
        ui.painter().circle_filled(rect.center(), 6.0, color);
        ui.label(text);
    });
    ui.checkbox(block_switch_while_moving, "block a switch while moving");
    rect
}

/// Dissipated energy on the F_ta → ẋ_m port below which the indicator warns: the run's warning
/// threshold (the observer counts the storage, so the discretisation leaves far less).
pub const GENERATED_ENERGY_WARNING_J: f64 = -handoff::eval::experiments::GENERATED_ENERGY_WARNING_J;

/// The passivity observer beside Φ, the payload the latest tare found and the tare button.
fn passivity_and_payload(ui: &mut Ui, latest: Option<&Tick>, actions: &mut Vec<Action>) {
    let c = latest.map(|t| t.main.controller);
    let energy = c.map_or(f64::NAN, |c| c.port_energy_j);
    ui.horizontal(|ui| {
        let (color, text) = if !energy.is_finite() {
            (ui.visuals().weak_text_color(), "passivity: –".to_string())
        } else if energy < GENERATED_ENERGY_WARNING_J {
            (link::ERROR_COLOR, format!("GENERATING ENERGY: {:.2} mJ", -energy * 1e3))
        } else {
            (ui.visuals().text_color(), format!("passive: port energy {energy:.3} J dissipated (1 s)"))
        };
        ui.label(RichText::new(text).color(color)).on_hover_text(
            "Passivity observer (Hannaford and Ryu) on the F_ta → ẋ_m port: the energy it dissipated over the last second, the energy put in less the gain of its storage V_s (eq. 15). Below zero the controller has generated that much energy.",
        );
    });
    // Wrapped: the tare's long progress text must not widen the panel under the plots.
    ui.horizontal_wrapped(|ui| {
        let payload = crate::gui::without_negative_zero(c.map_or(0.0, |c| c.payload_estimate_kg), 2);
        ui.label(format!("payload (tared): {payload:.2} kg"));
        if let Some(c) = c.filter(|c| c.payload_tare_under_way) {
            let done = (100.0 * c.payload_tare_progress).round();
            ui.label(
                RichText::new(format!("taring {done:.0} %: lift the tool and lower it, touching nothing"))
                    .color(ui.visuals().warn_fg_color),
            );
        } else if let Some(failure) = c.and_then(|c| c.payload_tare_failure) {
            ui.label(RichText::new(format!("tare gave up: {}", failure.reason())).color(ui.visuals().error_fg_color));
        }
        if ui
            .button("Tare payload")
            .on_hover_text("Then move the tool up and down in free space, touching nothing: the vertical F_en (est.) is averaged over the tare time (half each way, so the friction cancels) and its weight removed.")
            .clicked()
        {
            actions.push(Action::TarePayload);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;
    use handoff::host::safety::{Fault, FaultReason};

    fn stationary() -> Tick {
        Tick {
            main_stationary: true,
            ..Tick::default()
        }
    }

    fn light_text(status: LoopStatus) -> Vec<String> {
        let tick = stationary();
        let mut harness = Harness::builder()
            // The symbols (ẋ, Φ) need the fonts the app loads at run time.
            .allow_missing_glyphs()
            .with_accessibility_check(false)
            .build_ui(move |ui| {
                let mut block = false;
                show(ui, &status, Some(&tick), &mut block, &mut Vec::new());
            });
        harness.run();
        [READY, "not ready: fault stop (reset the fault first)"]
            .into_iter()
            .filter(|text| harness.query_by_label(text).is_some())
            .map(String::from)
            .collect()
    }

    #[test]
    fn a_stationary_robot_is_ready() {
        assert_eq!(light_text(LoopStatus::default()), [READY]);
    }

    #[test]
    fn a_fault_stop_is_not_ready_even_when_stationary() {
        let status = LoopStatus {
            fault: Some(Fault {
                time_s: 1.0,
                reason: FaultReason::EmergencyStop,
            }),
            ..LoopStatus::default()
        };
        assert_eq!(light_text(status), ["not ready: fault stop (reset the fault first)"]);
        assert_eq!(readiness(&status, Some(&stationary())).0, link::ERROR_COLOR);
    }
}
