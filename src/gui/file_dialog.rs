//! The native file dialog of every "Open…", "Save as…" and "Browse…" button.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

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

/// What a dialog gave.
#[derive(Debug, PartialEq)]
pub enum Picked {
    Path(PathBuf),
    /// The user closed the dialog.
    Cancelled,
    /// No dialog could open (no portal, no display server dialog): the path field is the way.
    Unavailable,
}

/// A "no" sooner than this came from no dialog at all: no one closes a dialog that fast.
const NO_DIALOG_WITHIN: Duration = Duration::from_millis(250);

/// [`pick`], telling a dialog the user cancelled from one that never opened.
pub fn pick_or_say_why(save: bool, title: &str, extension: &str, start: &str) -> Picked {
    let asked = Instant::now();
    let path = pick(save, title, extension, start);
    classify(path, asked.elapsed())
}

fn classify(path: Option<PathBuf>, took: Duration) -> Picked {
    match path {
        Some(path) => Picked::Path(path),
        None if took < NO_DIALOG_WITHIN => Picked::Unavailable,
        None => Picked::Cancelled,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_instant_no_is_a_missing_dialog_and_a_later_one_a_cancel() {
        assert_eq!(classify(None, Duration::from_millis(3)), Picked::Unavailable);
        assert_eq!(classify(None, Duration::from_secs(2)), Picked::Cancelled);
        let path = PathBuf::from("a.json");
        assert_eq!(classify(Some(path.clone()), Duration::ZERO), Picked::Path(path));
    }
}
