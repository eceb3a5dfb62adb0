//! The desktop tool (eframe/egui). Lives in the binary: the library knows nothing of egui.

use std::path::PathBuf;

/// What the command line passes to the GUI.
#[derive(Clone, Debug, Default)]
pub struct LaunchOptions {
    /// A preset to open instead of the paper's.
    pub preset: Option<PathBuf>,
}

/// Opens the window and runs until it is closed.
pub fn run(_options: LaunchOptions) -> anyhow::Result<()> {
    anyhow::bail!("the GUI is not built yet")
}
