//! The fault stop: what tripped, what it means, and the way out, in one red box.

use eframe::egui;
use egui::{Color32, RichText, Ui};
use handoff::host::safety::{Fault, FaultReason};
use handoff::runtime::FaultText;

use crate::gui::panels::commands::Action;
use crate::gui::panels::link;

/// `backend_text`: the backend's own words for a backend fault (e.g. the link's socket error).
pub fn show(ui: &mut Ui, fault: &Fault, backend_text: Option<&FaultText>, actions: &mut Vec<Action>) {
    egui::Frame::new()
        .fill(Color32::from_rgb(80, 20, 20))
        .stroke(egui::Stroke::new(1.5, link::ERROR_COLOR))
        .inner_margin(8.0)
        .corner_radius(4.0)
        .show(ui, |ui| {
            ui.label(
                RichText::new(format!("FAULT STOP at {:.2} s", fault.time_s))
                    .size(18.0)
                    .strong()
                    .color(link::ERROR_COLOR),
            );
            let reason = fault.reason.to_string();
            ui.label(RichText::new(&reason).color(Color32::WHITE).strong());
            // The backend's words only where they add to the reason: the link's own report of
            // the same fault ("watchdog: no state packet for 500.6 ms" beside the latched
            // "… for 2002.1 ms") read as two conflicting faults.
            if let Some(text) = backend_text.filter(|t| !same_kind(t.as_str(), &reason)) {
                ui.label(RichText::new(text.as_str()).color(Color32::WHITE));
            }
            ui.label(RichText::new(hint(&fault.reason)).color(Color32::from_gray(230)));
            let reset = egui::Button::new(RichText::new("Reset fault").strong().size(16.0))
                .min_size(egui::vec2(ui.available_width(), 30.0));
            if ui
                .add(reset)
                .on_hover_text("Clear the fault stop: the controller restarts in AgM from where the robot is")
                .clicked()
            {
                actions.push(Action::ResetFault);
            }
        });
}

/// Whether two fault texts name the same kind of fault (what precedes their first colon).
fn same_kind(a: &str, b: &str) -> bool {
    let kind = |t: &str| t.split(':').next().map(str::trim).unwrap_or_default().to_string();
    kind(a) == kind(b)
}

/// What the operator can do about a fault.
fn hint(reason: &FaultReason) -> &'static str {
    match reason {
        FaultReason::JointVelocityExceeded { .. } => {
            "The robot moved faster than the speed limit (0.25 m/s, ISO 10218-1 reduced speed). \
             Drag more gently, or lower the hand's max force under Hand spring."
        }
        FaultReason::OperatorForceExceeded { .. } => {
            "The hand pushed harder than the operator-force limit; lower the hand's max force."
        }
        FaultReason::ContactForceExceeded { .. } => {
            "The tool pressed harder on the platform than the contact-force limit."
        }
        FaultReason::WorkspaceExceeded { .. } => "The tool left the workspace box.",
        FaultReason::CommandTorqueExceeded { .. } => "The controller asked for more torque than the drives' limit.",
        FaultReason::EmergencyStop => "Emergency stop (the button, F12, or Esc with nothing open).",
        FaultReason::MachineRestarted { .. } => {
            "The machine restarted; its new packets are followed. Check that it is in its start state, then reset."
        }
        FaultReason::KeyMismatch { .. } => {
            "The machine's packets fail authentication: check that both sides use the same key file."
        }
        FaultReason::DelayExceeded { .. } => {
            "The link is slower than the gains tolerate: check the network between host and machine."
        }
        FaultReason::LinkTimeout { .. } | FaultReason::SequenceGap { .. } => {
            "The machine stopped answering: check that it runs and the addresses, then reset."
        }
        _ => "The drives are off and the controller holds.",
    }
}
