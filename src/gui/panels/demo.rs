//! Demo and compare: the paper's experiments with the scripted operator, and compared runs on
//! twin plants.

use eframe::egui;
use egui::Ui;

use crate::gui::panels::commands::{Action, RunKind};
use crate::gui::panels::compare::{self, Compared};

/// What the demo panel shows.
pub struct DemoView<'a> {
    pub run: &'a RunKind,
    /// The scenario reached its end.
    pub finished: bool,
    /// The chosen compared runs (the setting).
    pub compare: &'a [Compared],
    /// The compared runs of the current run.
    pub compared: &'a [Compared],
}

/// One of the paper's experiments, played by the scripted operator.
pub struct Demo {
    /// What names it in [`RunKind::Demo`] and [`Action::StartDemo`].
    pub id: &'static str,
    /// The shipped scenario file.
    pub file: &'static str,
    /// `--set` assignments on the scenario: another operator or gantry than the file's.
    pub overrides: &'static [&'static str],
    /// The runs it compares; `None` keeps the compare setting.
    pub compare: Option<&'static [Compared]>,
    pub label: &'static str,
    /// The axis the plots open on: the one the experiment is about.
    pub axis: usize,
    /// What it shows, in a few words (the top bar's Demos menu).
    pub story: &'static str,
    /// What to look at, shown above the plots while it runs.
    pub caption: &'static str,
}

pub const DEMOS: [Demo; 4] = [
    Demo {
        id: "exp1.json",
        file: "exp1.json",
        overrides: &[],
        compare: None,
        label: "Exp1",
        axis: 0,
        story: "guide on X, switch at rest, let go",
        caption: "",
    },
    Demo {
        id: "exp2.json",
        file: "exp2.json",
        overrides: &[],
        compare: None,
        label: "Exp2",
        axis: 2,
        story: "press, switch and let go on Z",
        caption: "",
    },
    Demo {
        id: "exp3.json",
        file: "exp3.json",
        overrides: &[],
        compare: None,
        label: "Exp3",
        axis: 2,
        story: "the assembly: press, hold 30 s, lift away",
        caption: "",
    },
    COMPARE_DEMO,
];

/// The compare demo: Exp2's press, switch and release, on an operator and gantry where the
/// difference between the schemes is in the true contact force (see docs/gui.md).
pub const COMPARE_DEMO: Demo = Demo {
    id: "compare",
    file: "exp2.json",
    overrides: COMPARE_OVERRIDES,
    compare: Some(&[Compared::ProposedExtended, Compared::Vac]),
    label: "Compare",
    axis: 2,
    story: "Exp2: paper scheme, extended scheme and vac at once",
    caption: COMPARE_CAPTION,
};

/// A Z axis with less friction (1 N of Coulomb and static friction instead of the shipped 4 N:
/// that stiction holds the tool where the hand leaves it, so the contact force hardly moves
/// at the release whatever the controller), and a stiffer platform (2·10⁵ N/m instead of
/// 5·10⁴), on which a small motion is a large change of force. Measured with `handoff run`
/// (docs/gui.md "The compare demo"): vac's true contact force drops 6.1 N, the paper
/// scheme's overshoots 9.3 N, the extended scheme's moves under 0.05 N; on the
/// velocity-Verlet plant 6.0, 9.3 and 0.04 N.
const COMPARE_OVERRIDES: &[&str] = &[
    "plant.coulomb_friction_n.z=1",
    "plant.static_friction_n.z=1",
    "plant.platform.stiffness_n_per_m=2e5",
];
const COMPARE_CAPTION: &str = "Exp2 on a Z axis with 1 N of friction (shipped: 4 N, whose stiction holds the force \
whatever the controller) and a stiffer platform (2·10⁵ N/m). Watch the true contact force as the hand lets go \
after the switch at 7 s: vac drops about 6 N and recovers in about 1.3 s; the paper's scheme overshoots about 9 N \
(no bumpless transfer: its inner loop changes term at the switch); the extended scheme hands the force over \
within 0.1 N (release feed-forward, bumpless transfer).";

/// The running demo's caption (what to look at in the plots), if it has one.
pub fn caption(ui: &mut Ui, run: &RunKind) {
    if let RunKind::Demo(id) = run
        && let Some(demo) = demo(id).filter(|d| !d.caption.is_empty())
    {
        ui.label(egui::RichText::new(demo.caption).small().strong());
    }
}

/// A demo by its id.
pub fn demo(id: &str) -> Option<&'static Demo> {
    DEMOS.iter().find(|d| d.id == id)
}

pub fn show(ui: &mut Ui, view: &DemoView, actions: &mut Vec<Action>) {
    let is_link = matches!(view.run, RunKind::Link(_));
    ui.heading("Demo and compare");
    ui.horizontal(|ui| {
        for Demo { id: name, label, .. } in DEMOS {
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
        if let Some(selection) = compare::checkboxes(ui, view.compare) {
            actions.push(Action::SetCompare(selection));
        }
    });
    if !view.compared.is_empty() {
        ui.weak(
            "Compared runs: twin plants, same hand (each its own spring to the same cursor) or same script; \
             each in its colour in the plots (solid: true, dashed: estimated), a ring of its colour in the views.",
        );
    }
}
