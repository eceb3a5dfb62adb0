//! The native file dialog of every "Open…", "Save as…" and "Browse…" button.

use std::path::{Path, PathBuf};

/// Asks for a file to open (`save` false) or to write, starting in the folder of `start`. rfd
/// blocks the GUI thread while the dialog is open (the control thread and the jobs run on);
/// without a portal or a display server dialog it returns `None` at once and the path field
/// beside the button stays the way in.
pub fn pick(save: bool, title: &str, extension: &str, start: &str) -> Option<PathBuf> {
    let dialog = rfd::FileDialog::new()
        .set_title(title)
        .add_filter(extension, &[extension]);
    let dialog = match Path::new(start).parent() {
        Some(dir) if dir.is_dir() => dialog.set_directory(dir),
        _ => dialog,
    };
    if save { dialog.save_file() } else { dialog.pick_file() }
}
