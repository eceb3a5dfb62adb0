//! Compare mode's runs: each a controller and the parameter set it runs, on a twin plant driven
//! by the same hand or script, drawn in its own colour beside the proposed controller's run.

use eframe::egui;
use egui::{Color32, Ui};
use handoff::control::ControllerKind;
use handoff::params::{ControllerParams, Preset};
use handoff::runtime::MAX_TWINS;
use serde::{Deserialize, Serialize};

/// A run compared with the main one (the proposed controller on the running parameter set).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Compared {
    /// The variable admittance baseline on the running set (and its edits).
    Vac,
    /// The force-position baseline on the running set (and its edits).
    ForcePosition,
    /// The proposed controller on the shipped paper preset, whatever the edits.
    ProposedPaper,
    /// The proposed controller on the shipped extended preset, whatever the edits.
    ProposedExtended,
}

impl Compared {
    /// The choices, in the order of the checkboxes, the legend and a tick's twins.
    pub const ALL: [Compared; 4] = [
        Compared::ProposedPaper,
        Compared::ProposedExtended,
        Compared::Vac,
        Compared::ForcePosition,
    ];

    pub fn kind(self) -> ControllerKind {
        match self {
            Compared::Vac => ControllerKind::Vac,
            Compared::ForcePosition => ControllerKind::ForcePosition,
            Compared::ProposedPaper | Compared::ProposedExtended => ControllerKind::Proposed,
        }
    }

    /// The legend's and the CSV's name: the controller, and the preset when it runs its own.
    pub fn name(self) -> &'static str {
        match self {
            Compared::Vac => "vac",
            Compared::ForcePosition => "force-position",
            Compared::ProposedPaper => "proposed/paper",
            Compared::ProposedExtended => "proposed/extended",
        }
    }

    /// The set this run keeps whatever the tuning panel's edits; `None` follows them.
    pub fn own_params(self) -> Option<ControllerParams> {
        match self {
            Compared::Vac | Compared::ForcePosition => None,
            Compared::ProposedPaper => Some(Preset::paper().controller),
            Compared::ProposedExtended => Some(Preset::extended().controller),
        }
    }

    /// Its lines' colour in every plot (none of the proposed run's trace colours).
    pub fn color(self) -> Color32 {
        match self {
            Compared::Vac => Color32::from_rgb(235, 110, 210),
            Compared::ForcePosition => Color32::from_rgb(170, 170, 170),
            Compared::ProposedPaper => Color32::from_rgb(245, 245, 245),
            Compared::ProposedExtended => Color32::from_rgb(70, 215, 200),
        }
    }

    /// The name `HANDOFF_DEMO` uses after a `+` (`vac`, `force-position`, `paper`, `extended`).
    pub fn parse(text: &str) -> Option<Compared> {
        match text {
            "vac" => Some(Compared::Vac),
            "force-position" => Some(Compared::ForcePosition),
            "paper" | "proposed/paper" => Some(Compared::ProposedPaper),
            "extended" | "proposed/extended" => Some(Compared::ProposedExtended),
            _ => None,
        }
    }

    fn hover(self) -> &'static str {
        match self {
            Compared::Vac => "The variable admittance baseline on the running parameter set (and its edits)",
            Compared::ForcePosition => "The force-position baseline on the running parameter set (and its edits)",
            Compared::ProposedPaper => {
                "The proposed controller on the shipped paper preset (presets/paper.json), whatever the edits"
            }
            Compared::ProposedExtended => {
                "The proposed controller on the shipped extended preset (presets/extended.json): bumpless transfer, release feed-forward, x_d latched at x_m"
            }
        }
    }
}

/// `selection` in the order of [`Compared::ALL`], without repeats, at most [`MAX_TWINS`].
pub fn normalized(selection: &[Compared]) -> Vec<Compared> {
    Compared::ALL
        .into_iter()
        .filter(|c| selection.contains(c))
        .take(MAX_TWINS)
        .collect()
}

/// The compare checkboxes; returns the new selection when one was toggled. With
/// [`MAX_TWINS`] ticked the others are disabled (the control thread runs that many twins).
pub fn checkboxes(ui: &mut Ui, selection: &[Compared]) -> Option<Vec<Compared>> {
    let mut changed = None;
    ui.horizontal_wrapped(|ui| {
        ui.label("Compare with");
        let full = selection.len() >= MAX_TWINS;
        for choice in Compared::ALL {
            let mut ticked = selection.contains(&choice);
            let text = egui::RichText::new(choice.name()).color(choice.color());
            let response = ui
                .add_enabled(ticked || !full, egui::Checkbox::new(&mut ticked, text))
                .on_hover_text(choice.hover())
                .on_disabled_hover_text(format!("At most {MAX_TWINS} compared runs: untick one first"));
            if response.changed() {
                let mut next: Vec<Compared> = selection.iter().copied().filter(|c| *c != choice).collect();
                if ticked {
                    next.push(choice);
                }
                changed = Some(normalized(&next));
            }
        }
    });
    changed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_selection_keeps_the_checkbox_order_drops_repeats_and_holds_at_most_the_twins_the_thread_runs() {
        let all = [
            Compared::ForcePosition,
            Compared::Vac,
            Compared::Vac,
            Compared::ProposedExtended,
            Compared::ProposedPaper,
        ];
        let kept = normalized(&all);
        assert_eq!(kept.len(), MAX_TWINS);
        assert_eq!(&kept[..], &Compared::ALL[..MAX_TWINS]);
        assert_eq!(
            normalized(&[Compared::Vac, Compared::ProposedExtended]),
            [Compared::ProposedExtended, Compared::Vac]
        );
    }

    #[test]
    fn the_proposed_runs_keep_their_preset_and_the_baselines_follow_the_edits() {
        assert_eq!(
            Compared::ProposedExtended.own_params(),
            Some(Preset::extended().controller)
        );
        assert_eq!(Compared::ProposedPaper.own_params(), Some(Preset::paper().controller));
        assert_eq!(Compared::Vac.own_params(), None);
        for c in Compared::ALL {
            assert_eq!(Compared::parse(c.name()), Some(c));
        }
    }
}
