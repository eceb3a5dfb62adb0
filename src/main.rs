//! The `handoff` binary: the GUI (no subcommand) and the command line.

mod cli;
mod gui;

use clap::Parser;

fn main() -> std::process::ExitCode {
    let args = cli::Cli::parse();
    let result = match args.command {
        Some(command) => cli::execute(command),
        None => gui::run(gui::LaunchOptions { preset: args.preset }),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("handoff: {error:#}");
            std::process::ExitCode::from(2)
        }
    }
}
