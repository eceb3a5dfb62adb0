//! The export rows above the plots: the run as CSV (whole, or the visible window) and the plots
//! or the whole window as PNG.

use eframe::egui;
use egui::Ui;
use std::path::{Path, PathBuf};

use crate::gui::panels::commands::Action;
use handoff::eval::history::History;

/// `window_s`: the plots' time window (`None`: the whole run); `png_busy`: a PNG is on its way.
pub fn show(
    ui: &mut Ui,
    export_path: &mut String,
    png_path: &mut String,
    window_s: Option<f64>,
    history: &History,
    png_busy: bool,
    actions: &mut Vec<Action>,
) {
    ui.horizontal_wrapped(|ui| {
        ui.label("Export");
        ui.add(egui::TextEdit::singleline(export_path).desired_width(160.0));
        if ui.button("Export CSV (whole run)").clicked() {
            actions.push(Action::ExportCsv {
                path: PathBuf::from(export_path.trim()),
                range_s: None,
            });
        }
        let end = history.last_time_s().unwrap_or(0.0);
        if let Some(window) = window_s
            && ui.button(format!("Export last {window:.0} s")).clicked()
        {
            actions.push(Action::ExportCsv {
                path: PathBuf::from(export_path.trim()),
                range_s: Some((end - window, end + 1.0)),
            });
        }
        let (dropped, dropped_s) = history.dropped();
        let kept = format!("{} samples, {:.1} s recorded", history.len(), history.duration_s());
        let minutes = handoff::eval::history::MAX_HISTORY_S / 60.0;
        if dropped == 0 {
            ui.weak(kept)
                .on_hover_text(format!("The history keeps the latest {minutes:.0} min, then drops the oldest"));
        } else {
            ui.weak(format!(
                "{kept}: the latest {minutes:.0} min are kept, the first {dropped_s:.0} s ({dropped} samples) were dropped"
            ));
        }
    });
    ui.horizontal_wrapped(|ui| {
        ui.label("PNG");
        ui.add(egui::TextEdit::singleline(png_path).desired_width(160.0));
        let plots = PathBuf::from(png_path.trim());
        let window = window_png_path(&plots);
        for (label, path, whole_window) in [
            ("Save plots as PNG", plots, false),
            ("Save window as PNG", window, true),
        ] {
            let button = ui
                .add_enabled(!png_busy, egui::Button::new(label))
                .on_hover_text(format!("Writes {}", path.display()));
            if button.clicked() {
                actions.push(Action::SavePng { path, whole_window });
            }
        }
    });
}

/// Where "Save window as PNG" writes, beside the plots' path so one does not overwrite the
/// other: `handoff-plots.png` → `handoff-window.png`, `run.png` → `run-window.png`.
pub fn window_png_path(plots: &Path) -> PathBuf {
    let stem = plots
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let extension = plots
        .extension()
        .map_or("png".into(), |e| e.to_string_lossy().into_owned());
    let window_stem = match stem.strip_suffix("plots") {
        Some(prefix) => format!("{prefix}window"),
        None => format!("{stem}-window"),
    };
    plots.with_file_name(format!("{window_stem}.{extension}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_png_goes_beside_the_plots_png_never_onto_it() {
        let cases = [
            ("handoff-plots.png", "handoff-window.png"),
            ("out/run.png", "out/run-window.png"),
            ("shot", "shot-window.png"),
        ];
        for (plots, window) in cases {
            assert_eq!(window_png_path(Path::new(plots)), PathBuf::from(window), "{plots}");
        }
    }
}
