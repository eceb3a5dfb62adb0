//! What the panels ask for, and how the app carries it out: commands to the control thread,
//! preset and export files, a new run.

use handoff::eval::record::Event;
use handoff::params::{CONTROLLER_SPECS, ControllerParams, Preset};
use handoff::runtime::Command;
use handoff::sim::plant::PlantParams;
use handoff::sim::plant::params::PLANT_SPECS;

use super::HandoffApp;
use super::runs::pace_of;
use crate::gui::panels::commands::{Action, RunKind, Step};
use crate::gui::panels::tuning::{self, Edit, FieldKey, ParamSet, Refused};

/// Checks a candidate controller set with every rule a preset load applies to it: the set's
/// own validation, called directly (a load adds only the file's format, which an edit in
/// memory cannot break; the typed fields cannot hold what JSON would refuse).
pub fn check_params(candidate: &ControllerParams) -> Result<(), String> {
    candidate.validate().map_err(|e| e.to_string())
}

impl HandoffApp {
    /// The value a field shows: its refused value, else the accepted one.
    pub fn shown_value(&self, key: &FieldKey) -> f64 {
        if let Some(r) = self.tuning.refused.get(key) {
            return r.value;
        }
        match key.set {
            ParamSet::Controller => tuning::element(CONTROLLER_SPECS, &self.params, key),
            ParamSet::Plant => tuning::element(PLANT_SPECS, &self.plant, key),
        }
    }

    /// Puts `value` into a field: sent if the whole set passes the library's checks, else kept
    /// in the field as refused, with the reason. Then retries the other refused values of the
    /// set (an edit of B_0 may make a refused B_min valid).
    fn set_field(&mut self, key: FieldKey, value: f64) {
        if self.try_field(key, value) {
            let others: Vec<(FieldKey, f64)> = self
                .tuning
                .refused
                .iter()
                .filter(|(k, _)| k.set == key.set)
                .map(|(k, r)| (*k, r.value))
                .collect();
            for (k, v) in others {
                self.try_field(k, v);
            }
        }
    }

    /// One field's value checked and applied or refused; true if applied.
    fn try_field(&mut self, key: FieldKey, value: f64) -> bool {
        let verdict = match key.set {
            ParamSet::Controller => {
                let mut candidate = self.params;
                tuning::set_element(CONTROLLER_SPECS, &mut candidate, &key, value)
                    .and_then(|()| check_params(&candidate))
                    .map(|()| {
                        self.params = candidate;
                        self.send_params();
                    })
            }
            ParamSet::Plant => {
                let mut candidate = self.plant;
                tuning::set_element(PLANT_SPECS, &mut candidate, &key, value)
                    .and_then(|()| candidate.validate().map_err(|e| e.to_string()))
                    .map(|()| {
                        self.plant = candidate;
                        self.send(Command::SetPlant(self.plant));
                    })
            }
        };
        match verdict {
            Ok(()) => {
                self.tuning.refused.remove(&key);
                true
            }
            Err(reason) => {
                let reason = tuning::readable_reason(&reason);
                self.tuning.refused.insert(key, Refused { value, reason });
                false
            }
        }
    }

    fn send_params(&mut self) {
        let params = self.params;
        self.send(Command::SetParams {
            params,
            ramp_s: self.settings.gain_ramp_s,
        });
    }

    fn adopt_preset(&mut self, preset: Preset, source: String) {
        self.tuning.clear_refused(ParamSet::Controller);
        self.params = preset.controller;
        self.preset = preset;
        self.preset_source = source;
        let params = self.params;
        self.send(Command::SetParams {
            params,
            ramp_s: self.settings.gain_ramp_s,
        });
    }

    pub fn apply(&mut self, action: Action) {
        match action {
            Action::ToggleMode if self.status.fault.is_some() => {
                self.error("Fault stop: reset the fault first (Reset fault), then switch.");
            }
            Action::ToggleMode => self.toggle_mode(),
            Action::SetPaused(paused) => {
                self.paused = paused;
                self.send(Command::SetPaused(paused));
            }
            Action::TogglePause if !self.is_link() => self.apply(Action::SetPaused(!self.status.paused)),
            Action::TogglePause => {}
            Action::Step(_) if self.is_link() => self.info("the machine sets the pace on the link: no single steps"),
            Action::Step(step) => self.step(step),
            Action::ToggleHelp => self.show_help = !self.show_help,
            Action::Reset if self.is_link() => self.connect_link(),
            Action::Reset => self.reset(),
            Action::ApplyPace => {
                let pace = pace_of(&self.settings);
                self.send(Command::SetPace(pace));
            }
            Action::EmergencyStop => self.send(Command::EmergencyStop),
            Action::ResetFault => self.send(Command::ResetFault),
            Action::TarePayload => self.send(Command::TarePayload),
            Action::ResetTiming => self.send(Command::ResetTimingStats),
            Action::EditField { key, value, continuing } => self.edit_field(key, value, continuing),
            Action::EditParams(candidate) => self.edit_params(*candidate),
            Action::Undo => self.undo(),
            Action::Redo => self.redo(),
            Action::RevertParams => self.revert_params(),
            Action::RevertPlant => self.revert_plant(),
            Action::LoadPreset(path) => {
                if self.load_preset(Preset::load(&path), path.display().to_string()) {
                    self.settings.last_preset_path = Some(path);
                }
            }
            Action::LoadPresetText { text, source } => {
                self.load_preset(Preset::from_json(&text, &source), source);
            }
            Action::SavePreset(path) => self.save_preset(path),
            Action::NoFileDialog => self.error(
                "no file dialog on this system (no desktop portal): type the path in the field beside \
                 the buttons, then Load or Save",
            ),
            Action::ExportCsv { path, range_s } => self.export_csv(&path, range_s),
            Action::StartDemo(name) => self.start_demo(name),
            Action::StopDemo => self.back_to_interactive(),
            Action::SetCompare(selection) => {
                self.settings.compare = crate::gui::panels::compare::normalized(&selection);
                self.apply(Action::Reset);
            }
            Action::SavePng { path, whole_window } => self.png_request = Some((path, whole_window)),
            Action::ConnectLink => self.connect_link(),
            Action::DisconnectLink => self.disconnect_link(),
            Action::TareForce => self.tare_force_sensor(),
            Action::ApplyPlant(_) if self.is_link() => {
                self.error("on the link the plant is the real machine: disconnect first");
            }
            Action::ApplyPlant(plant) => self.apply_plant(*plant),
            Action::Hand(hand) => {
                if hand != self.last_hand {
                    self.last_hand = hand;
                    self.send(Command::SetHand(hand));
                }
            }
        }
    }

    /// A demo: its axis shown alone, its compared runs (if it names them), a fresh run.
    fn start_demo(&mut self, name: &'static str) {
        self.run = RunKind::Demo(name);
        if let Some(demo) = crate::gui::panels::demo::demo(name) {
            self.settings.plots.axis = demo.axis;
            self.settings.plots.together = false;
            if let Some(compare) = demo.compare {
                self.settings.compare = compare.to_vec();
            }
        }
        self.apply(Action::Reset);
    }

    fn tare_force_sensor(&mut self) {
        if let Some(bias) = &self.force_bias {
            bias.request();
            self.info("F/T sensor tared");
        }
    }

    fn edit_params(&mut self, candidate: ControllerParams) {
        match check_params(&candidate) {
            Ok(()) => {
                self.params = candidate;
                self.send_params();
            }
            Err(e) => self.error(format!("not applied: {e}")),
        }
    }

    fn undo(&mut self) {
        match self.tuning.take_undo() {
            Some(edit) => self.set_field(edit.key, edit.before),
            None => self.info("nothing to undo"),
        }
    }

    fn redo(&mut self) {
        match self.tuning.take_redo() {
            Some(edit) => self.set_field(edit.key, edit.after),
            None => self.info("nothing to redo"),
        }
    }

    /// Back to the preset as its file holds it now (re-read: the file is the reference, not what
    /// the window remembers of it); a built-in preset or a file that no longer loads reverts to
    /// the set that was loaded, and says so.
    fn revert_params(&mut self) {
        self.tuning.clear_refused(ParamSet::Controller);
        let file = std::path::Path::new(&self.preset_source);
        if file.is_file() {
            match Preset::load(file) {
                Ok(preset) => self.preset = preset,
                Err(e) => self.error(format!(
                    "reverted to the set loaded earlier: the file is refused now: {e}"
                )),
            }
        }
        self.params = self.preset.controller;
        self.send_params();
    }

    fn revert_plant(&mut self) {
        self.tuning.clear_refused(ParamSet::Plant);
        self.plant = self.plant_reference;
        self.send(Command::SetPlant(self.plant));
    }

    /// An interactive run on the default plant (a demo stopped, the link left).
    fn back_to_interactive(&mut self) {
        self.run = RunKind::Interactive;
        self.plant = PlantParams::default();
        self.tuning.clear_refused(ParamSet::Plant);
        self.apply(Action::Reset);
    }

    fn toggle_mode(&mut self) {
        let moving = self.views.latest.is_some_and(|t| !t.main_stationary);
        if moving && self.settings.block_switch_while_moving {
            self.error("Switch blocked: the robot is moving (ẋ_m is not ≈ 0). Hold still, then switch.");
            return;
        }
        if moving {
            self.error("Switched while moving: Theorem 1 assumes ẋ_m ≈ 0, the transition may not be smooth.");
        } else {
            // A switch that went through makes an earlier "Switch blocked" stale.
            self.message = None;
        }
        self.send(Command::ToggleMode);
    }

    fn step(&mut self, step: Step) {
        if !self.status.paused {
            self.apply(Action::SetPaused(true));
            self.info("paused: → steps one sample, Ctrl+→ 10 ms, Shift+→ 100 ms");
            return;
        }
        let samples = step.samples(self.params.sample_time_s);
        self.send(Command::Step {
            samples: u32::try_from(samples).unwrap_or(u32::MAX),
        });
    }

    fn reset(&mut self) {
        // What was said about the run before is stale in the new one.
        self.message = None;
        match self.build_rig() {
            Ok((rig, plant_reference)) => {
                self.compared = crate::gui::panels::compare::normalized(&self.settings.compare);
                if self.run != RunKind::Interactive {
                    self.plant = plant_reference;
                    self.tuning.clear_refused(ParamSet::Plant);
                }
                self.plant_reference = plant_reference;
                self.start_run(rig);
            }
            Err(e) => self.error(e),
        }
    }

    fn edit_field(&mut self, key: FieldKey, value: f64, continuing: bool) {
        let before = self.shown_value(&key);
        self.tuning.record(
            Edit {
                key,
                before,
                after: value,
            },
            continuing,
        );
        self.set_field(key, value);
    }

    /// Adopts a loaded preset or says why it was refused; true when adopted.
    fn load_preset(&mut self, loaded: Result<Preset, handoff::common::files::FileError>, source: String) -> bool {
        match loaded {
            Ok(preset) => {
                let message = format!("loaded preset `{}` from {source}", preset.name);
                self.adopt_preset(preset, source);
                self.info(message);
                true
            }
            Err(e) => {
                self.error(format!("preset refused, parameters unchanged: {e}"));
                false
            }
        }
    }

    fn save_preset(&mut self, path: std::path::PathBuf) {
        if crate::gui::presets::is_shipped(&path) {
            // Asks for a new name: the field gets a free one, a second Save writes it.
            let suggested = crate::gui::presets::new_name_for(&path);
            self.settings.preset_path_field = suggested.display().to_string();
            self.error(format!(
                "not saved: {} is a shipped preset and is never overwritten; Save again to write {}, \
                 or type another name (or use Save as…)",
                path.display(),
                suggested.display()
            ));
            return;
        }
        let mut preset = self.preset.clone();
        preset.controller = self.params;
        if let Some(stem) = path.file_stem() {
            preset.name = stem.to_string_lossy().into_owned();
        }
        // The panel must show what is saved: no refused value in a field, and the set
        // passes what a load of the file will check.
        let refused = self.tuning.refused.iter().find(|(k, _)| k.set == ParamSet::Controller);
        if let Some((key, r)) = refused {
            self.error(format!(
                "not saved: {} shows {} which was refused ({}); change or undo it first",
                key.display(),
                r.value,
                r.reason
            ));
            return;
        }
        if let Err(reason) = check_params(&preset.controller) {
            self.error(format!("not saved: {}", tuning::readable_reason(&reason)));
            return;
        }
        match preset.save(&path) {
            Ok(()) => {
                self.settings.last_preset_path = Some(path.clone());
                self.preset_source = path.display().to_string();
                self.preset = preset;
                self.info(format!("saved preset to {}", path.display()));
            }
            Err(e) => self.error(format!("could not save {}: {e}", path.display())),
        }
    }

    fn export_csv(&mut self, path: &std::path::Path, range_s: Option<(f64, f64)>) {
        let events: Vec<Event> = self.views.events.iter().map(Event::from).collect();
        // The compared runs' columns after the main run's, named as in the legend.
        let compared: Vec<(&str, &handoff::eval::history::History)> = self
            .compared
            .iter()
            .zip(&self.views.twin_histories)
            .map(|(c, h)| (c.name(), h))
            .collect();
        let written = self.views.history.write_csv_compared(path, range_s, &events, &compared);
        let runs = if compared.is_empty() {
            String::new()
        } else {
            let names: Vec<&str> = compared.iter().map(|(name, _)| *name).collect();
            format!(" with the columns of {}", names.join(", "))
        };
        match written {
            Ok(rows) => self.info(format!("exported {rows} samples to {}{runs}", path.display())),
            Err(e) => self.error(format!("could not export to {}: {e}", path.display())),
        }
    }

    fn disconnect_link(&mut self) {
        self.detach();
        if self.is_link() {
            self.release_link();
        }
        self.back_to_interactive();
        self.info("disconnected: back on the simulated gantry");
    }

    fn apply_plant(&mut self, plant: PlantParams) {
        match plant.validate() {
            Ok(()) => {
                // As a scenario change does: a new interactive run whose plant knobs start
                // from (and revert to) the fitted plant.
                self.run = RunKind::Interactive;
                self.plant = plant;
                self.plant_reference = plant;
                self.tuning.clear_refused(ParamSet::Plant);
                self.apply(Action::Reset);
                self.info("a new run on the fitted plant (Revert plant returns to it)");
            }
            Err(e) => self.error(format!("fitted plant refused: {e}")),
        }
    }
}
