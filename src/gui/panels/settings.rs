//! What survives a restart of the window: the persisted settings, apart from every runtime field.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::compare::Compared;
use super::hand_view::HandSettings;
use super::link::LinkSettings;
use super::plots::PlotSettings;

/// What survives a restart (eframe persistence). Runtime state is not in here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    pub last_preset_path: Option<PathBuf>,
    pub preset_path_field: String,
    pub export_path: String,
    pub png_path: String,
    pub gain_ramp_s: f64,
    pub hand: HandSettings,
    pub plots: PlotSettings,
    pub speed: f64,
    pub as_fast_as_possible: bool,
    pub block_switch_while_moving: bool,
    /// The runs compare mode adds (empty: none).
    pub compare: Vec<Compared>,
    pub show_tuning: bool,
    /// The UDP link's form.
    pub link: LinkSettings,
    /// Whether the link's form is open ("UDP link…" selected).
    pub show_link_form: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            last_preset_path: None,
            preset_path_field: "presets/paper.json".into(),
            export_path: "handoff-run.csv".into(),
            png_path: "handoff-plots.png".into(),
            gain_ramp_s: 0.3,
            hand: HandSettings::default(),
            plots: PlotSettings::default(),
            speed: 1.0,
            as_fast_as_possible: false,
            block_switch_while_moving: false,
            compare: Vec::new(),
            show_tuning: true,
            link: LinkSettings::default(),
            show_link_form: false,
        }
    }
}
