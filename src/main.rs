//! The `handoff` binary: the GUI (no subcommand) and the command line.

mod gui;

fn main() -> anyhow::Result<()> {
    gui::run(gui::LaunchOptions::default())
}
