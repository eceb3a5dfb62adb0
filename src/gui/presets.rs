//! Preset files: the drop-down of `presets/`, native dialogs, a path field where no dialog
//! exists, and drag-and-drop. The library validates (`Preset::load`) and saves atomically.

use eframe::egui;
use std::path::{Path, PathBuf};

use egui::Ui;

/// What the preset bar asks for.
pub enum PresetRequest {
    Load(PathBuf),
    Save(PathBuf),
}

/// The `*.json` files of a folder, sorted.
pub fn list_presets(folder: &Path) -> Vec<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(folder)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    found.sort();
    found
}

/// The preset bar. `path_field` is the editable path; `available` the drop-down's entries.
pub fn bar(ui: &mut Ui, path_field: &mut String, available: &[PathBuf], native_dialogs: bool) -> Option<PresetRequest> {
    let mut request = None;
    ui.horizontal(|ui| {
        ui.label("Preset");
        egui::ComboBox::from_id_salt("preset list")
            .selected_text("presets/")
            .show_ui(ui, |ui| {
                for path in available {
                    let name = path
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default();
                    if ui.button(name).clicked() {
                        *path_field = path.display().to_string();
                        request = Some(PresetRequest::Load(path.clone()));
                    }
                }
                if available.is_empty() {
                    ui.weak("no presets/ folder here");
                }
            });
        if native_dialogs
            && ui.button("Open…").clicked()
            && let Some(path) = super::file_dialog::pick(false, "Open preset", "json", path_field)
        {
            *path_field = path.display().to_string();
            request = Some(PresetRequest::Load(path));
        }
        if native_dialogs
            && ui.button("Save as…").clicked()
            && let Some(path) = super::file_dialog::pick(true, "Save preset", "json", path_field)
        {
            *path_field = path.display().to_string();
            request = Some(PresetRequest::Save(path));
        }
        ui.add(
            egui::TextEdit::singleline(path_field)
                .desired_width(220.0)
                .hint_text("path/to/preset.json"),
        )
        .on_hover_text("Path for Load / Save (works where no native dialog is available)");
        if ui.button("Load").clicked() {
            request = Some(PresetRequest::Load(PathBuf::from(path_field.trim())));
        }
        if ui.button("Save").clicked() {
            request = Some(PresetRequest::Save(PathBuf::from(path_field.trim())));
        }
    });
    request
}
