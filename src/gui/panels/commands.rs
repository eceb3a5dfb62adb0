//! What the panels ask of the app ([`Action`]) and what a run is ([`RunKind`]): the types the
//! panels and the app share, below both, so the panels need nothing of the app.

use std::path::PathBuf;

use handoff::common::signals::HandInput;
use handoff::params::ControllerParams;
use handoff::sim::plant::PlantParams;

use super::compare::Compared;
use super::tuning::FieldKey;

/// How far a single step advances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step {
    Sample,
    TenMs,
    HundredMs,
}

impl Step {
    /// Samples of the step at sample time `dt_s`, at least one.
    pub fn samples(self, dt_s: f64) -> usize {
        let seconds = match self {
            Step::Sample => return 1,
            Step::TenMs => 0.01,
            Step::HundredMs => 0.1,
        };
        ((seconds / dt_s).round() as usize).max(1)
    }
}

/// What the panels ask for.
#[derive(Debug)]
pub enum Action {
    ToggleMode,
    SetPaused(bool),
    TogglePause,
    /// Paused: advance by one sample, 10 ms or 100 ms (pauses first when running).
    Step(Step),
    ToggleHelp,
    Reset,
    ApplyPace,
    EmergencyStop,
    ResetFault,
    /// Tare the payload (the tool in free space).
    TarePayload,
    ResetTiming,
    /// A numeric field of the tuning panel edited: checked, then sent or refused. `continuing`:
    /// the same drag as the field's previous edit (one undo step).
    EditField {
        key: FieldKey,
        value: f64,
        continuing: bool,
    },
    /// A non-numeric controller field changed (roles, inner-loop mode): the candidate set.
    EditParams(Box<ControllerParams>),
    Undo,
    Redo,
    RevertParams,
    RevertPlant,
    LoadPreset(PathBuf),
    LoadPresetText {
        text: String,
        source: String,
    },
    SavePreset(PathBuf),
    /// Open… or Save as… found no file dialog on this system.
    NoFileDialog,
    ExportCsv {
        path: PathBuf,
        range_s: Option<(f64, f64)>,
    },
    /// Save the plot area (or the whole window) as a PNG from the next rendered frame.
    SavePng {
        path: PathBuf,
        whole_window: bool,
    },
    StartDemo(&'static str),
    StopDemo,
    SetCompare(Vec<Compared>),
    Hand(HandInput),
    /// Connect the UDP link from the form (replacing the current backend).
    ConnectLink,
    /// Back to the simulated gantry.
    DisconnectLink,
    TareForce,
    /// A new simulated run on this plant (the Identify window's fitted one).
    ApplyPlant(Box<PlantParams>),
}

/// What the current run is.
#[derive(Clone, Debug, PartialEq)]
pub enum RunKind {
    Interactive,
    Demo(&'static str),
    /// A machine over the UDP link (`udp://…`).
    Link(String),
}
