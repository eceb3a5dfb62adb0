//! Preset files: the drop-down of `presets/`, native dialogs, a path field where no dialog
//! exists, and drag-and-drop. The library validates (`Preset::load`) and saves atomically.

use eframe::egui;
use std::path::{Path, PathBuf};

use egui::Ui;

use super::file_dialog::Picked;

/// What the preset bar asks for.
pub enum PresetRequest {
    Load(PathBuf),
    Save(PathBuf),
    /// Open… or Save as… found no file dialog: the path field (now focused) is the way.
    NoDialog,
}

/// The presets the crate ships in `presets/`: Save never overwrites them (an edit saved over
/// `paper.json` would silently become "the paper's preset", and "Revert to preset" would revert
/// to the edit).
pub const SHIPPED_PRESETS: [&str; 2] = ["paper.json", "extended.json"];

/// The folder of the shipped presets, relative to the working directory (as the drop-down lists
/// it).
pub const PRESET_FOLDER: &str = "presets";

/// Whether `path` names one of the [`SHIPPED_PRESETS`] in [`PRESET_FOLDER`], however it is
/// spelled (`./presets/../presets/paper.json`, an absolute path).
pub fn is_shipped(path: &Path) -> bool {
    let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
        return false;
    };
    if !SHIPPED_PRESETS.contains(&name) {
        return false;
    }
    let folder = |p: &Path| std::fs::canonicalize(p).ok();
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    folder(parent).is_some_and(|parent| folder(Path::new(PRESET_FOLDER)) == Some(parent))
}

/// A name beside a shipped preset that no file has yet: `presets/paper-edited.json`, then
/// `…-edited-2.json`, …
pub fn new_name_for(shipped: &Path) -> PathBuf {
    let stem = shipped
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let folder = shipped.parent().unwrap_or(Path::new(PRESET_FOLDER));
    (1..)
        .map(|n| match n {
            1 => folder.join(format!("{stem}-edited.json")),
            n => folder.join(format!("{stem}-edited-{n}.json")),
        })
        .find(|p| !p.exists())
        .expect("a free name")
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
        let field_id = ui.make_persistent_id("preset path field");
        for (label, save) in [("Open…", false), ("Save as…", true)] {
            if !(native_dialogs && ui.button(label).clicked()) {
                continue;
            }
            let title = if save { "Save preset" } else { "Open preset" };
            match super::file_dialog::pick_or_say_why(save, title, "json", path_field) {
                Picked::Path(path) => {
                    *path_field = path.display().to_string();
                    request = Some(if save {
                        PresetRequest::Save(path)
                    } else {
                        PresetRequest::Load(path)
                    });
                }
                Picked::Cancelled => {}
                Picked::Unavailable => {
                    ui.memory_mut(|m| m.request_focus(field_id));
                    request = Some(PresetRequest::NoDialog);
                }
            }
        }
        ui.add(
            egui::TextEdit::singleline(path_field)
                .id(field_id)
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
