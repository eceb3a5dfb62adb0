//! The command line, one file per command (with no subcommand, `main` opens the GUI). This file
//! holds what they share: the clap root, the scenario and preset loading, the exit status.

mod ablation;
mod cells;
mod export;
mod gantry_sim;
mod identify;
mod operators;
mod params_table;
mod run;
mod sweep;
mod table1;
mod tune;
mod values;

use cells::*;
use values::*;

use std::path::{Path, PathBuf};

use anyhow::bail;
use clap::{Args, Parser, Subcommand};

use handoff::params::Preset;
use handoff::sim::scenario::{RunSetup, SHIPPED, Scenario};

use handoff::eval::verdict::Verdict;

#[derive(Parser, Debug)]
#[command(
    name = "handoff",
    version,
    about = "Smooth AgM ⇄ AutM transition control for a collaborative gantry"
)]
pub struct Cli {
    /// Preset to open in the GUI (default: the paper's).
    #[arg(long, global = false)]
    pub preset: Option<PathBuf>,
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run one scenario headless and print its transition metrics.
    Run(run::RunArgs),
    /// Run the paper's three experiments with the proposed scheme and its baselines (Table I).
    Table1(table1::Table1Args),
    /// Run a grid of overrides on all cores and print one row of metrics per point.
    Sweep(sweep::SweepArgs),
    /// Merge the outputs of `sweep --shard K/N` into the unsharded `sweep --json` output.
    MergeShards(sweep::MergeShardsArgs),
    /// Run the extended preset with each of its extensions off in turn (and all on, all off) on
    /// the cases they are for, and print one row per variant.
    Ablation(ablation::AblationArgs),
    /// Run the simulated gantry behind the UDP protocol in real time (the stand-in for a machine).
    GantrySim(gantry_sim::GantrySimArgs),
    /// Fit the simulated plant's parameters to a recorded trace (docs/identify-tune.md).
    Identify(identify::IdentifyArgs),
    /// Search controller gains for the best transition, robust over a grid of scenario variations.
    Tune(tune::TuneArgs),
    /// Write a preset as the controller library on the machine's target reads it (JSON, or a C
    /// header), with its name and checksum (docs/target.md).
    Export(export::ExportArgs),
    /// List every numeric parameter a preset or scenario has, with its `--set` path, symbol, unit
    /// and range, as a Markdown table (the table of docs/cli.md comes from here).
    Params,
}

#[derive(Args, Debug)]
pub struct SetupArgs {
    /// Scenario file, or the name of a shipped one (exp1, exp2, exp3, excitation).
    #[arg(long)]
    pub scenario: String,
    /// Preset file (default: presets/paper.json, compiled in).
    #[arg(long)]
    pub preset: Option<PathBuf>,
    /// Override a field by dotted path, e.g. `plant.platform.stiffness_n_per_m=2e5` or
    /// `controller.outer.alpha_transition_per_n.z=0` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// How a command that ran to its end went: `run` reports an unstable verdict with its own exit
/// status, apart from bad input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Finished {
    Done,
    /// The run finished, and its verdict is not stable (exit status 3); for `tune`, the tuned
    /// preset is worse than its start on the held-out operators; for `identify`, the fit warns
    /// of itself.
    Unstable,
    /// The run finished stable, but the part did not get what the controller believes it gives
    /// (exit status 4).
    OffTarget,
}

/// Runs a parsed command (the GUI case is handled by `main`).
pub fn execute(command: Command) -> anyhow::Result<Finished> {
    match command {
        Command::Run(args) => run::run(args),
        Command::Table1(args) => table1::table1(args).map(|()| Finished::Done),
        Command::Sweep(args) => sweep::sweep(args).map(|()| Finished::Done),
        Command::MergeShards(args) => sweep::merge_shards(args).map(|()| Finished::Done),
        Command::Ablation(args) => ablation::ablation(args).map(|()| Finished::Done),
        Command::GantrySim(args) => gantry_sim::gantry_sim(args).map(|()| Finished::Done),
        Command::Identify(args) => identify::identify(args),
        Command::Tune(args) => tune::tune(args),
        Command::Export(args) => export::export(args).map(|()| Finished::Done),
        Command::Params => {
            params_table::params_table();
            Ok(Finished::Done)
        }
    }
}

fn finished(verdict: &Verdict) -> Finished {
    match (verdict.stable, verdict.on_target) {
        (false, _) => Finished::Unstable,
        (true, handoff::eval::verdict::OnTarget::OffTarget) => Finished::OffTarget,
        (true, _) => Finished::Done,
    }
}

fn load_preset(path: Option<&Path>) -> anyhow::Result<Preset> {
    Ok(match path {
        Some(path) => Preset::load(path)?,
        None => Preset::paper(),
    })
}

/// A scenario from a file, or a shipped one by name when no such file exists.
pub(crate) fn load_scenario(name: &str) -> anyhow::Result<Scenario> {
    let path = Path::new(name);
    if path.exists() {
        return Ok(Scenario::load(path)?);
    }
    let file = if name.ends_with(".json") {
        name.to_string()
    } else {
        format!("{name}.json")
    };
    if SHIPPED.iter().any(|(n, _)| *n == file) {
        return Ok(Scenario::shipped(&file)?);
    }
    bail!("{name}: cannot read: no such file (shipped scenarios: exp1, exp2, exp3, excitation)")
}

pub(crate) fn load_setup(args: &SetupArgs) -> anyhow::Result<RunSetup> {
    let mut setup = RunSetup {
        preset: load_preset(args.preset.as_deref())?,
        scenario: load_scenario(&args.scenario)?,
    };
    // All overrides first, then one validation: a valid set passes in any order.
    setup.set_all(args.set.iter().map(|assignment| ("--set", assignment.as_str())))?;
    setup.validate()?;
    Ok(setup)
}

/// The input files of a setup (a shipped scenario given by name is none).
pub(crate) fn input_files(args: &SetupArgs) -> Vec<&Path> {
    let scenario = Path::new(&args.scenario);
    args.preset
        .as_deref()
        .into_iter()
        .chain(scenario.exists().then_some(scenario))
        .collect()
}

pub(crate) fn fmt_opt(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(|| "–".to_string(), |v| format!("{v:.digits$}"))
}
