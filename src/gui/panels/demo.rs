//! Demo and compare: the paper's experiments with the scripted operator, and a baseline
//! controller on a twin plant.

use eframe::egui;
use egui::Ui;
use handoff::control::ControllerKind;

use crate::gui::panels::commands::{Action, RunKind};

/// What the demo panel shows.
pub struct DemoView<'a> {
    pub run: &'a RunKind,
    /// The scenario reached its end.
    pub finished: bool,
    /// The chosen baseline (the setting).
    pub compare_with: Option<ControllerKind>,
    /// The baseline of the current run.
    pub ghost_kind: Option<ControllerKind>,
}

/// One of the paper's experiments, played by the scripted operator.
pub struct Demo {
    /// The shipped scenario file.
    pub file: &'static str,
    pub label: &'static str,
    /// The axis the plots open on: the one the experiment is about.
    pub axis: usize,
    /// What it shows, in a few words (the top bar's Demos menu).
    pub story: &'static str,
}

pub const DEMOS: [Demo; 3] = [
    Demo {
        file: "exp1.json",
        label: "Exp1",
        axis: 0,
        story: "guide on X, switch at rest, let go",
    },
    Demo {
        file: "exp2.json",
        label: "Exp2",
        axis: 2,
        story: "press, switch and let go on Z",
    },
    Demo {
        file: "exp3.json",
        label: "Exp3",
        axis: 2,
        story: "the assembly: press, hold 30 s, lift away",
    },
];

/// The axis the plots open on for a demo.
pub fn demo_axis(name: &str) -> Option<usize> {
    DEMOS.iter().find(|d| d.file == name).map(|d| d.axis)
}

pub fn show(ui: &mut Ui, view: &DemoView, actions: &mut Vec<Action>) {
    let is_link = matches!(view.run, RunKind::Link(_));
    ui.heading("Demo and compare");
    ui.horizontal(|ui| {
        for Demo { file: name, label, .. } in DEMOS {
            let active = *view.run == RunKind::Demo(name);
            if ui
                .selectable_label(active, format!("Play {label}"))
                .on_hover_text("Play the paper's experiment with the scripted operator")
                .clicked()
            {
                actions.push(Action::StartDemo(name));
            }
        }
        if *view.run != RunKind::Interactive && ui.button("Interactive").clicked() {
            actions.push(Action::StopDemo);
        }
    });
    if view.finished {
        ui.label("Scenario finished.");
    }
    ui.add_enabled_ui(!is_link, |ui| {
        ui.horizontal(|ui| {
            ui.label("Compare with");
            let mut choice = view.compare_with;
            ui.selectable_value(&mut choice, None, "none");
            ui.selectable_value(&mut choice, Some(ControllerKind::Vac), "vac");
            ui.selectable_value(&mut choice, Some(ControllerKind::ForcePosition), "force-position");
            if choice != view.compare_with {
                actions.push(Action::SetCompare(choice));
            }
        })
    });
    if let Some(kind) = view.ghost_kind {
        ui.weak(format!(
            "Ghost: {kind} on a twin plant, same hand (its own spring to the same cursor) or same script; dashed in the plots, grey ring in the views."
        ));
    }
}
