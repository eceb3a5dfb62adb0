//! The command line: `run`, `table1`, `sweep` (and, with no subcommand, the GUI).

mod fit;

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Parser, Subcommand};
use rayon::prelude::*;
use serde::Serialize;

use handoff::control::ControllerKind;
use handoff::experiments::{self, RunSummary, StreamError, TableRow};
use handoff::metrics::TransitionMetrics;
use handoff::params::Preset;
use handoff::record::CsvWriter;
use handoff::sim::scenario::{RunSetup, SHIPPED, Scenario};

use crate::output::outln;
use handoff::verdict::Verdict;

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
    Run(RunArgs),
    /// Run the paper's three experiments with the proposed scheme and its baselines (Table I).
    Table1(Table1Args),
    /// Run a grid of overrides on all cores and print one row of metrics per point.
    Sweep(SweepArgs),
    /// Run the extended preset with each of its extensions off in turn (and all on, all off) on
    /// the cases they are for, and print one row per variant.
    Ablation(AblationArgs),
    /// Run the simulated gantry behind the UDP protocol in real time (the stand-in for a machine).
    GantrySim(GantrySimArgs),
    /// Fit the simulated plant's parameters to a recorded trace (docs/identify.md).
    Identify(IdentifyArgs),
    /// Search controller gains for the best transition, robust over a grid of scenario variations.
    Tune(TuneArgs),
    /// List every numeric parameter a preset or scenario has, with its `--set` path, symbol, unit
    /// and range, as a Markdown table (the README's table comes from here).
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

#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub setup: SetupArgs,
    /// Control law: proposed, vac or force-position.
    #[arg(long, default_value = "proposed")]
    pub controller: ControllerKind,
    /// Write the whole trace as CSV (header row with units).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Drive a machine over the UDP link (`udp://HOST:PORT`, see docs/protocol.md) instead of
    /// the in-process simulation; the machine runs the plant and the operator.
    #[arg(long, visible_alias = "link", value_name = "udp://HOST:PORT")]
    pub backend: Option<String>,
    /// With --backend: the local address to bind (default 127.0.0.1:5006 for a loopback machine).
    #[arg(long, value_name = "ADDR", requires = "backend")]
    pub local: Option<std::net::SocketAddr>,
    /// With --backend: fault stop after this many sample times without a state packet
    /// (default 12: 24 ms at T = 2 ms), in 1 ..= 10000.
    #[arg(long, value_name = "SAMPLES", requires = "backend", value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub watchdog_samples: Option<u32>,
    /// With --backend: fault stop when more state packets than this are missing between two
    /// received ones (default: the watchdog's samples less one).
    #[arg(long, value_name = "PACKETS", requires = "backend", value_parser = clap::value_parser!(u32).range(0..=10_000))]
    pub max_sequence_gap: Option<u32>,
    /// With --backend: fault stop when the state packet's F/T reading is older than this, in
    /// seconds of the machine's clock (default: the watchdog time).
    #[arg(long, value_name = "SECONDS", requires = "backend", value_parser = seconds_up_to_60, allow_negative_numbers = true)]
    pub force_max_age_s: Option<f64>,
    /// With --backend: how long the first state packet may take, in seconds (default 2).
    #[arg(long, value_name = "SECONDS", requires = "backend", value_parser = seconds_up_to_3600, allow_negative_numbers = true)]
    pub startup_timeout_s: Option<f64>,
    /// With --backend: authenticate every packet with this pre-shared key (a file holding the
    /// key in hex, e.g. from `openssl rand -hex 32`); the machine needs the same key.
    #[arg(long, value_name = "FILE", requires = "backend")]
    pub key: Option<PathBuf>,
    /// With --backend: read F_h from an ATI Net F/T (`netft://HOST[:RDT_PORT]`, RDT port 49152
    /// by default) instead of the state packet. Its calibration is read from the sensor's
    /// `/netftapi2.xml` unless both --ft-counts-per-force and --ft-counts-per-torque are given.
    #[arg(long, value_name = "netft://HOST[:PORT]", requires = "backend")]
    pub ft: Option<String>,
    /// With --ft: the local address the sensor's records come to (default 127.0.0.1:0 for a
    /// loopback sensor; required for any other).
    #[arg(long, value_name = "ADDR", requires = "ft")]
    pub ft_local: Option<std::net::SocketAddr>,
    /// With --ft: the port of the sensor's web server that serves /netftapi2.xml.
    #[arg(long, value_name = "PORT", default_value_t = 80, requires = "ft")]
    pub ft_http_port: u16,
    /// With --ft: counts per newton, instead of the sensor's own calibration (with
    /// --ft-counts-per-torque).
    #[arg(long, value_name = "COUNTS", requires = "ft", requires = "ft_counts_per_torque", value_parser = positive_count, allow_negative_numbers = true)]
    pub ft_counts_per_force: Option<f64>,
    /// With --ft: counts per newton-metre (with --ft-counts-per-force).
    #[arg(long, value_name = "COUNTS", requires = "ft", requires = "ft_counts_per_force", value_parser = positive_count, allow_negative_numbers = true)]
    pub ft_counts_per_torque: Option<f64>,
    /// With --ft: a reading older than this, in seconds, is stale (default 0.02).
    #[arg(long, value_name = "SECONDS", requires = "ft", value_parser = seconds_up_to_60, allow_negative_numbers = true)]
    pub ft_max_age_s: Option<f64>,
    /// With --ft: the 3×3 matrix from the sensor frame to the base frame, row by row, nine
    /// comma-separated numbers (a rotation, with a sign flip if the sensor reports the force the
    /// robot applies; default the identity).
    #[arg(long, value_name = "R11,R12,...,R33", requires = "ft", allow_hyphen_values = true)]
    pub ft_force_to_base: Option<String>,
}

#[derive(Args, Debug)]
pub struct GantrySimArgs {
    /// Address to receive commands on (explicit; e.g. 127.0.0.1:5005).
    #[arg(long, value_name = "ADDR")]
    pub listen: std::net::SocketAddr,
    /// The host running `handoff run --backend`: state packets go there, and only its commands
    /// are accepted.
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:5006")]
    pub peer: std::net::SocketAddr,
    #[command(flatten)]
    pub setup: SetupArgs,
    /// Wall-clock speed factor (1 = real time), in (0, 100].
    #[arg(long, default_value_t = 1.0, value_parser = speed_factor)]
    pub speed: f64,
    /// Drop this fraction of state and command packets at random (loss testing), in [0, 1].
    #[arg(long, default_value_t = 0.0, value_parser = probability)]
    pub drop_probability: f64,
    /// Seed of the packet drops.
    #[arg(long, default_value_t = 1)]
    pub drop_seed: u64,
    /// Samples a missing command is held before the brakes go on.
    #[arg(long, default_value_t = 3)]
    pub hold_limit_samples: u32,
    /// Authenticate every packet with this pre-shared key file (hex), as `run --key`.
    #[arg(long, value_name = "FILE")]
    pub key: Option<PathBuf>,
    /// Print the final counters as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `gantry-sim --speed`: refused by the parser, before the stand-in announces that it waits for
/// the host (the stand-in checks the same range for library callers).
fn speed_factor(text: &str) -> Result<f64, String> {
    let speed: f64 = text.parse().map_err(|_| format!("`{text}` is not a number"))?;
    if speed.is_finite() && speed > 0.0 && speed <= 100.0 {
        Ok(speed)
    } else {
        Err(format!("{speed:?} must lie in (0, 100]"))
    }
}

/// A time limit in seconds, in (0, `max`], refused by the parser.
fn seconds_in(text: &str, max: f64) -> Result<f64, String> {
    let s: f64 = text.parse().map_err(|_| format!("`{text}` is not a number"))?;
    if s.is_finite() && s > 0.0 && s <= max {
        Ok(s)
    } else {
        Err(format!("{s:?} s must lie in (0, {max}] s"))
    }
}

fn seconds_up_to_60(text: &str) -> Result<f64, String> {
    seconds_in(text, 60.0)
}

fn seconds_up_to_3600(text: &str) -> Result<f64, String> {
    seconds_in(text, 3600.0)
}

/// Counts per newton or per newton-metre: finite and > 0.
fn positive_count(text: &str) -> Result<f64, String> {
    let c: f64 = text.parse().map_err(|_| format!("`{text}` is not a number"))?;
    if c.is_finite() && c > 0.0 {
        Ok(c)
    } else {
        Err(format!("{c:?} must be a finite number > 0"))
    }
}

/// `gantry-sim --drop-probability`: a probability, refused by the parser.
fn probability(text: &str) -> Result<f64, String> {
    let p: f64 = text.parse().map_err(|_| format!("`{text}` is not a number"))?;
    if (0.0..=1.0).contains(&p) {
        Ok(p)
    } else {
        Err(format!("{p:?} must lie in [0, 1]"))
    }
}

#[derive(Args, Debug)]
pub struct IdentifyArgs {
    /// The recorded trace, a CSV as `run --csv` writes it (columns: docs/identify.md).
    #[arg(long)]
    pub csv: PathBuf,
    /// The scenario whose plant is the starting point (file or shipped name).
    #[arg(long)]
    pub scenario: String,
    /// A plant field to fit, `KEY[=LO..HI]`, e.g. `moving_mass_kg.x=10..40`; a per-axis field
    /// without its axis fits all three; bounds default to the field's range (repeatable).
    #[arg(long = "fit", value_name = "KEY[=LO..HI]", required = true)]
    pub fit: Vec<String>,
    /// Write the base scenario with the fitted plant here (atomically).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the logged and replayed positions of every sample here as CSV.
    #[arg(long)]
    pub replay_csv: Option<PathBuf>,
    /// Length of a replay segment in seconds (each starts from the logged state); 0 replays the
    /// whole log in one piece.
    #[arg(long, default_value_t = 1.0)]
    pub segment_s: f64,
    /// Most Levenberg–Marquardt iterations per fit (one Jacobian, a replay per parameter, each).
    #[arg(long, default_value_t = 50)]
    pub max_iterations: u64,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// A plant integrator by its scenario-file name (`semi_implicit_euler`, `velocity_verlet`).
fn parse_integrator(name: &str) -> Result<handoff::sim::plant::Integrator, String> {
    serde_json::from_value(serde_json::Value::String(name.into())).map_err(|e| e.to_string())
}

#[derive(Args, Debug)]
pub struct TuneArgs {
    #[command(flatten)]
    pub setup: SetupArgs,
    /// A controller field to tune, `KEY[=LO..HI]`, e.g. `outer.alpha_transition_per_n.z=0..0.2`;
    /// bounds default to the spec table's range (repeatable).
    #[arg(long = "param", value_name = "KEY[=LO..HI]", required = true)]
    pub param: Vec<String>,
    /// A grid axis of scenario (or controller) variations, `KEY=V1,V2,...` (repeatable; the
    /// cost is the worst case over their product).
    #[arg(long = "grid", value_name = "KEY=V1,V2,...")]
    pub grid: Vec<String>,
    /// Weights of the cost terms.
    #[arg(long, default_value = "drop=1,overshoot=1,settling=1,error=1")]
    pub objective: String,
    /// Score the metrics on the controller's estimates (the paper's measure) or the true plant.
    #[arg(long, default_value = "estimate", value_parser = ["estimate", "truth"])]
    pub measure: String,
    /// Most candidate presets to evaluate (each runs every grid point).
    #[arg(long, default_value_t = 200)]
    pub budget: u64,
    /// Search on this plant step (`plant.substep_s`, s) instead of the scenario's: faster, a
    /// little less accurate. The best candidates are then run again at the scenario's step,
    /// and only those runs decide and report the result.
    #[arg(long, value_name = "SECONDS")]
    pub search_substep: Option<f64>,
    /// Search with this plant integrator (`plant.integrator`) instead of the scenario's, e.g.
    /// `velocity_verlet` with `--search-substep 3.4e-4`; checked again as `--search-substep` is.
    #[arg(long, value_name = "NAME", value_parser = parse_integrator)]
    pub search_integrator: Option<handoff::sim::plant::Integrator>,
    /// End the search when the spread (standard deviation) of Nelder–Mead's simplex costs falls
    /// below this; 0 spends the whole budget.
    #[arg(long, default_value_t = handoff::tune::DEFAULT_STOP_SPREAD)]
    pub stop_spread: f64,
    /// Write the tuned preset here (atomically).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct Table1Args {
    /// Preset file (default: the paper's).
    #[arg(long)]
    pub preset: Option<PathBuf>,
    /// Preset of the extended scheme's row (default: presets/extended.json, compiled in).
    #[arg(long)]
    pub extended_preset: Option<PathBuf>,
    /// Leave out the extended scheme's row.
    #[arg(long)]
    pub without_extended: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct AblationArgs {
    /// The extended preset to ablate (default: presets/extended.json, compiled in).
    #[arg(long)]
    pub preset: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    #[command(flatten)]
    pub setup: SetupArgs,
    /// A swept field and its values, `KEY=V1,V2,...` (repeatable; the grid is their product).
    #[arg(long = "grid", value_name = "KEY=V1,V2,...", required = true)]
    pub grid: Vec<String>,
    /// Controllers to run at every point (repeatable; default proposed and vac).
    #[arg(long = "controller")]
    pub controllers: Vec<ControllerKind>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs a parsed command (the GUI case is handled by `main`).
/// How a command that ran to its end went: `run` reports an unstable verdict with its own exit
/// status, apart from bad input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Finished {
    Done,
    /// The run finished, and its verdict is not stable (exit status 3).
    Unstable,
}

pub fn execute(command: Command) -> anyhow::Result<Finished> {
    match command {
        Command::Run(args) => run(args),
        Command::Table1(args) => table1(args).map(|()| Finished::Done),
        Command::Sweep(args) => sweep(args).map(|()| Finished::Done),
        Command::Ablation(args) => ablation(args).map(|()| Finished::Done),
        Command::GantrySim(args) => gantry_sim(args).map(|()| Finished::Done),
        Command::Identify(args) => fit::identify(args).map(|()| Finished::Done),
        Command::Tune(args) => fit::tune(args).map(|()| Finished::Done),
        Command::Params => {
            params_table();
            Ok(Finished::Done)
        }
    }
}

/// The `--set` paths of both spec tables, from the tables themselves.
fn params_table() {
    use handoff::params::{CONTROLLER_SPECS, ControllerParams};
    use handoff::sim::plant::params::{PLANT_SPECS, PlantParams};
    use handoff::spec::ParamSpec;
    fn rows<T>(prefix: &str, specs: &[ParamSpec<T>], value: &T, what: fn(&ParamSpec<T>) -> &'static str) {
        for spec in specs {
            let axes = if spec.is_per_axis(value) { ".{x,y,z}" } else { "" };
            outln!(
                "| `{prefix}{}{axes}` | {} | {} | {} ..= {} | {} |",
                spec.path,
                spec.symbol.replace('|', "\\|"),
                spec.unit,
                spec.min,
                spec.max,
                what(spec).replace('|', "\\|")
            );
        }
    }
    outln!("| path | symbol | unit | range | where |");
    outln!("|---|---|---|---|---|");
    rows("controller.", CONTROLLER_SPECS, &ControllerParams::paper(), |s| {
        s.equation
    });
    rows("plant.", PLANT_SPECS, &PlantParams::default(), |s| s.help);
}

fn finished(verdict: &Verdict) -> Finished {
    if verdict.stable {
        Finished::Done
    } else {
        Finished::Unstable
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
    for assignment in &args.set {
        setup.set(assignment)?;
    }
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

/// Refuses, before anything runs, an output path that cannot be written or is one of the inputs.
fn check_run_outputs(args: &RunArgs) -> anyhow::Result<()> {
    if let Some(csv) = &args.csv {
        handoff::files::check_output_path("--csv", csv, &input_files(&args.setup))?;
    }
    Ok(())
}

fn run(args: RunArgs) -> anyhow::Result<Finished> {
    let setup = load_setup(&args.setup)?;
    check_run_outputs(&args)?;
    if let Some(url) = &args.backend {
        return run_over_link(&args, &setup, url);
    }
    // The trace is streamed to a temporary file as the run goes and renamed into place at the end;
    // the metrics and the verdict are computed as it goes too, so memory does not grow with the run.
    let cannot_write = |path: &Path| format!("{}: cannot write", path.display());
    let mut csv = match &args.csv {
        Some(path) => Some(CsvWriter::create(path).with_context(|| cannot_write(path))?),
        None => None,
    };
    let run = experiments::run_streamed(&setup, args.controller, |sample| match &mut csv {
        Some(csv) => csv.write_sample(sample),
        None => Ok(()),
    })
    .map_err(|error| match (error, &args.csv) {
        (StreamError::Sink(error), Some(path)) => anyhow::Error::new(error).context(cannot_write(path)),
        (error, _) => anyhow::anyhow!("run stopped: {error}"),
    })?;
    if let (Some(csv), Some(path)) = (csv, &args.csv) {
        csv.finish(&run.events).with_context(|| cannot_write(path))?;
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&run.summary)?);
    } else {
        print_summary(&run.summary);
        if let Some(path) = &args.csv {
            outln!("trace: {} ({} samples)", path.display(), run.samples);
        }
    }
    Ok(finished(&run.summary.verdict))
}

pub(crate) fn fmt_opt(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(|| "–".to_string(), |v| format!("{v:.digits$}"))
}

fn print_summary(s: &RunSummary) {
    outln!(
        "{} with {}: {} ({:.1} s simulated in {:.3} s, {:.0}× real time)",
        s.scenario,
        s.controller,
        if s.verdict.stable { "stable" } else { "NOT STABLE" },
        s.sim_time_s,
        s.wall_time_s,
        s.sim_time_s / s.wall_time_s.max(1e-9)
    );
    for finding in &s.verdict.reasons {
        outln!("  at {:.3} s: {}", finding.time_s, finding.detail);
    }
    for warning in &s.warnings {
        outln!("  warning: {warning}");
    }
    if s.transitions_estimated.is_empty() {
        outln!("  no switch to AutM in this run");
    }
    let truth_column = |i: usize| s.transitions.get(i);
    for (i, estimate) in s.transitions_estimated.iter().enumerate() {
        let truth = truth_column(i);
        outln!(
            "  switch to AutM at {:.3} s, command speed {:.1} mm/s ({}); controller's estimates (the paper's measure) | true plant signals:",
            estimate.switch_time_s,
            estimate.command_speed_at_switch_m_per_s * 1e3,
            if estimate.ready_at_switch {
                "at rest: Theorem 1 holds"
            } else {
                "MOVING: Theorem 1 does not hold"
            },
        );
        let row = |name: &str, unit: &str, f: &dyn Fn(&TransitionMetrics) -> String| {
            let true_value = truth.map_or_else(|| "no truth".to_string(), f);
            outln!("    {name:<26} {:>10} | {:>10} {unit}", f(estimate), true_value);
        };
        row("position overshoot", "mm", &|m| {
            format!("{:.3}", m.position_overshoot_mm)
        });
        row("position oscillations", "", &|m| {
            m.position_oscillation_count.to_string()
        });
        row("contact force at switch", "N", &|m| {
            fmt_opt(m.contact_force_at_switch_n, 2)
        });
        row("force drop", "N", &|m| fmt_opt(m.force_drop_n, 2));
        row("force overshoot", "N", &|m| fmt_opt(m.force_overshoot_n, 2));
        row("settling time (±5 %)", "s", &|m| fmt_opt(m.settling_time_s, 3));
        row("settled force", "N", &|m| fmt_opt(m.settled_force_n, 2));
        row("steady-state error", "N", &|m| fmt_opt(m.steady_state_error_n, 2));
        row("steady-state error", "%", &|m| fmt_opt(m.steady_state_error_pct, 2));
        row("force oscillations", "", &|m| {
            m.oscillation_count.map_or("–".into(), |c| c.to_string())
        });
        row("min contact force", "N", &|m| fmt_opt(m.min_contact_force_n, 2));
    }
}

fn table1(args: Table1Args) -> anyhow::Result<()> {
    let preset = load_preset(args.preset.as_deref())?;
    let extended = match (&args.extended_preset, args.without_extended) {
        (_, true) => None,
        (Some(path), false) => Some(Preset::load(path)?),
        (None, false) => Some(Preset::extended()),
    };
    let rows = experiments::table1(&preset, extended.as_ref())?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    outln!("Table I, simulated gantry, preset `{}`\n", preset.name);
    outln!(
        "Each metric twice: **est.** from the controller's estimates (measured position, observer F̂_en: \
         the paper's measure, its robot had one F/T sensor, at the wrist) | **true** from the simulated plant.\n"
    );
    outln!(
        "| exp | controller | verdict | pos. overshoot [mm] est. \\| true | force drop [N] est. \\| true | \
         force overshoot [N] est. \\| true | settling [s] est. \\| true | ss error [%] est. \\| true | paper |"
    );
    outln!("|---|---|---|---|---|---|---|---|---|");
    for row in &rows {
        print_table_row(row, &row.proposed, "", row.paper_proposed);
        if let (Some(extended), Some(x)) = (&row.extended, &extended) {
            print_table_row(row, extended, &format!(" (`{}`)", x.name), "– (beyond the paper)");
        }
        print_table_row(row, &row.baseline, "", row.paper_baseline);
    }
    Ok(())
}

fn ablation(args: AblationArgs) -> anyhow::Result<()> {
    use handoff::ablation::{self, CASES, VARIANTS};
    let preset = match &args.preset {
        Some(path) => Preset::load(path)?,
        None => Preset::extended(),
    };
    let runs = ablation::run(&preset)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&runs)?);
        return Ok(());
    }
    outln!(
        "Ablation of preset `{}`, proposed scheme; each metric est. | true.\n",
        preset.name
    );
    let mut header = String::from("| variant |");
    let mut rule = String::from("|---|");
    for case in &CASES {
        if case.scenario_file == "exp1.json" {
            header += &format!(" {}: pos. overshoot [mm] \\| reversal [mm] (true) |", case.name);
            rule += "---|";
        } else {
            header += &format!(
                " {}: force drop [N] est. \\| true | force overshoot [N] est. \\| true | ss error [%] est. \\| true |",
                case.name
            );
            rule += "---|---|---|";
        }
    }
    header += " verdicts | warnings |";
    rule += "---|---|";
    outln!("{header}");
    outln!("{rule}");
    for variant in &VARIANTS {
        let mut line = format!("| {} |", variant.name);
        let mut verdicts = Vec::new();
        let mut warnings = 0;
        for case in &CASES {
            let Some(run) = runs.iter().find(|r| r.variant == variant.name && r.case == case.name) else {
                continue;
            };
            let s = &run.summary;
            verdicts.push(if s.verdict.stable { "stable" } else { "**unstable**" });
            warnings += s.warnings.len();
            if case.scenario_file == "exp1.json" {
                let m = s.first();
                line += &format!(
                    " {} \\| {} |",
                    fmt_opt(m.map(|m| m.position_overshoot_mm), 2),
                    fmt_opt(m.map(|m| m.position_reversal_mm), 2)
                );
            } else {
                line += &format!(
                    " {} | {} | {} |",
                    both(s, 2, |m| m.force_drop_n),
                    both(s, 2, |m| m.force_overshoot_n),
                    both(s, 2, |m| m.steady_state_error_pct)
                );
            }
        }
        line += &format!(" {} | {warnings} |", verdicts.join(", "));
        outln!("{line}");
    }
    Ok(())
}

/// A table cell with the estimate-measure value first and the true value second.
fn both(s: &RunSummary, digits: usize, f: fn(&TransitionMetrics) -> Option<f64>) -> String {
    let estimated = fmt_opt(s.first_estimated().and_then(f), digits);
    let truth = fmt_opt(s.first().and_then(f), digits);
    format!("{estimated} \\| {truth}")
}

/// The verdict as a table cell.
fn verdict_cell(verdict: &Verdict) -> String {
    if verdict.stable {
        "stable".to_string()
    } else {
        format!("**unstable**: {}", verdict.summary().replace('|', "\\|"))
    }
}

fn print_table_row(row: &TableRow, s: &RunSummary, preset_note: &str, paper: &str) {
    outln!(
        "| {} | {}{} | {} | {} | {} | {} | {} | {} | {} |",
        row.experiment,
        s.controller,
        preset_note,
        verdict_cell(&s.verdict),
        both(s, 2, |m| Some(m.position_overshoot_mm)),
        both(s, 2, |m| m.force_drop_n),
        both(s, 2, |m| m.force_overshoot_n),
        both(s, 2, |m| m.settling_time_s),
        both(s, 2, |m| m.steady_state_error_pct),
        paper
    );
}

/// One point of a sweep and its results.
#[derive(Serialize)]
struct SweepRow {
    point: Vec<(String, String)>,
    controller: ControllerKind,
    #[serde(flatten)]
    verdict: Verdict,
    fault: Option<String>,
    /// The first switch to AutM from the true plant signals.
    metrics: Option<TransitionMetrics>,
    /// The same from the controller's estimates (the paper's measure).
    metrics_estimated: Option<TransitionMetrics>,
}

/// Most points a sweep grid may have (the product of its value counts). A larger grid is refused
/// before anything runs; split it into several sweeps.
pub const MAX_GRID_POINTS: usize = 10_000;

/// The product of the `--grid` axes, generated point by point: no list of all points is built.
/// Points are ordered with the first axis slowest, the last fastest.
#[derive(Debug)]
struct Grid {
    axes: Vec<(String, Vec<String>)>,
    len: usize,
}

impl Grid {
    /// Parses `KEY=V1,V2,...` axes; refuses a repeated key and a product over [`MAX_GRID_POINTS`].
    fn parse(grid: &[String]) -> anyhow::Result<Self> {
        let mut axes: Vec<(String, Vec<String>)> = Vec::new();
        for axis in grid {
            let (key, values) = handoff::sim::scenario::parse_grid_axis(axis)
                .map_err(|reason| anyhow::anyhow!("--grid `{axis}`: {reason}"))?;
            if axes.iter().any(|(k, _)| *k == key) {
                bail!("--grid {key}: the key is given twice (give all its values in one --grid {key}=V1,V2,...)");
            }
            axes.push((key, values));
        }
        let len = axes
            .iter()
            .try_fold(1usize, |n, (_, values)| n.checked_mul(values.len()))
            .filter(|&n| n <= MAX_GRID_POINTS);
        let Some(len) = len else {
            let sizes: Vec<String> = axes.iter().map(|(_, v)| v.len().to_string()).collect();
            bail!(
                "--grid: {} points is more than the {MAX_GRID_POINTS} a sweep may run; split the sweep",
                sizes.join(" × ")
            );
        };
        Ok(Self { axes, len })
    }

    fn len(&self) -> usize {
        self.len
    }

    fn keys(&self) -> impl Iterator<Item = &str> {
        self.axes.iter().map(|(k, _)| k.as_str())
    }

    /// Point `index` (< `len`): its digits in the mixed radix of the value counts.
    fn point(&self, mut index: usize) -> Vec<(String, String)> {
        let mut point = vec![(String::new(), String::new()); self.axes.len()];
        for (slot, (key, values)) in point.iter_mut().zip(&self.axes).rev() {
            *slot = (key.clone(), values[index % values.len()].clone());
            index /= values.len();
        }
        point
    }

    /// Applies every single value to `base`, so that a bad value is refused before the sweep runs.
    fn check_values(&self, base: &RunSetup) -> anyhow::Result<()> {
        for (key, values) in &self.axes {
            for value in values {
                base.clone().set_by("--grid", &format!("{key}={value}"))?;
            }
        }
        Ok(())
    }
}

fn sweep(args: SweepArgs) -> anyhow::Result<()> {
    let base = load_setup(&args.setup)?;
    let controllers = if args.controllers.is_empty() {
        vec![ControllerKind::Proposed, ControllerKind::Vac]
    } else {
        args.controllers.clone()
    };
    let grid = Grid::parse(&args.grid)?;
    grid.check_values(&base)?;
    // One job per (point, controller); each builds its setup when it runs.
    let rows = (0..grid.len() * controllers.len())
        .into_par_iter()
        .map(|job| {
            let point = grid.point(job / controllers.len());
            let kind = controllers[job % controllers.len()];
            let mut setup = base.clone();
            for (key, value) in &point {
                setup.set_by("--grid", &format!("{key}={value}"))?;
            }
            let summary = experiments::summarize_run(&setup, kind).map_err(|e| anyhow::anyhow!("run stopped: {e}"))?;
            Ok(SweepRow {
                point,
                controller: kind,
                verdict: summary.verdict,
                fault: summary.fault,
                metrics: summary.transitions.into_iter().next(),
                metrics_estimated: summary.transitions_estimated.into_iter().next(),
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    let keys: Vec<&str> = grid.keys().collect();
    outln!(
        "| {} | controller | verdict | pos. overshoot [mm] est. \\| true | force drop [N] est. \\| true | \
         force overshoot [N] est. \\| true | settling [s] est. \\| true | ss error [%] est. \\| true | \
         reversal [mm] est. \\| true | energy generated [mJ] |",
        keys.join(" | ")
    );
    outln!("|{}", "---|".repeat(keys.len() + 9));
    for row in &rows {
        let pair = |digits: usize, f: fn(&TransitionMetrics) -> Option<f64>| {
            let estimated = fmt_opt(row.metrics_estimated.as_ref().and_then(f), digits);
            let truth = fmt_opt(row.metrics.as_ref().and_then(f), digits);
            format!("{estimated} \\| {truth}")
        };
        outln!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            row.point
                .iter()
                .map(|(_, v)| v.as_str())
                .collect::<Vec<_>>()
                .join(" | "),
            row.controller,
            verdict_cell(&row.verdict),
            pair(3, |m| Some(m.position_overshoot_mm)),
            pair(2, |m| m.force_drop_n),
            pair(2, |m| m.force_overshoot_n),
            pair(3, |m| m.settling_time_s),
            pair(2, |m| m.steady_state_error_pct),
            pair(2, |m| Some(m.position_reversal_mm)),
            fmt_opt(
                row.metrics_estimated
                    .as_ref()
                    .and_then(|m| m.energy_generated_j)
                    .map(|j| j * 1e3),
                3
            ),
        );
    }
    Ok(())
}

/// `run --backend udp://...`: the controller side of the scenario over the link.
fn run_over_link(args: &RunArgs, setup: &RunSetup, url: &str) -> anyhow::Result<Finished> {
    use handoff::backend::udp::UdpLinkConfig;
    let sample_time_s = setup.preset.controller.sample_time_s;
    let mut link = UdpLinkConfig::from_url(url, args.local, sample_time_s)?;
    if let Some(samples) = args.watchdog_samples {
        link.watchdog_samples = samples;
        // The gap and the F/T age follow the watchdog unless given.
        link.max_sequence_gap = samples.saturating_sub(1);
        link.force_max_age_s = f64::from(samples) * sample_time_s;
    }
    if let Some(gap) = args.max_sequence_gap {
        link.max_sequence_gap = gap;
    }
    if let Some(age_s) = args.force_max_age_s {
        link.force_max_age_s = age_s;
    }
    if let Some(timeout_s) = args.startup_timeout_s {
        link.startup_timeout_s = timeout_s;
    }
    let calibration = match &args.ft {
        Some(ft) => {
            let (netft, calibration) = netft_settings(args, ft)?;
            link.human_force_source = handoff::backend::udp::HumanForceSource::NetFt(netft);
            eprintln!("net f/t: calibration {calibration}");
            Some(calibration)
        }
        None => None,
    };
    let key = match &args.key {
        Some(path) => Some(handoff::backend::auth::LinkKey::load(path)?),
        None => None,
    };
    let settings = link;
    // As in process: the trace goes to a temporary file as the run goes, nothing is kept.
    let cannot_write = |path: &Path| format!("{}: cannot write", path.display());
    let mut csv = match &args.csv {
        Some(path) => Some(CsvWriter::create(path).with_context(|| cannot_write(path))?),
        None => None,
    };
    let run = handoff::link_run::run_streamed(
        setup,
        args.controller,
        link,
        handoff::safety::SafetyLimits::default(),
        key,
        |sample, _sequence| match &mut csv {
            Some(csv) => csv.write_sample(sample),
            None => Ok(()),
        },
    )
    .map_err(|error| match (error, &args.csv) {
        (StreamError::Sink(error), Some(path)) => anyhow::Error::new(error).context(cannot_write(path)),
        (StreamError::Backend(fault), _) => anyhow::Error::new(*fault),
        (error, _) => anyhow::anyhow!("{error}"),
    })?;
    if let (Some(csv), Some(path)) = (csv, &args.csv) {
        csv.finish(&run.events).with_context(|| cannot_write(path))?;
    }
    let h = run.health;
    if args.json {
        #[derive(Serialize)]
        struct LinkRunJson<'a> {
            summary: &'a RunSummary,
            packets_received: u64,
            packets_lost: u64,
            packets_late: u64,
            packets_malformed: u64,
            packets_foreign: u64,
            packets_unauthenticated: u64,
            machine_commands_missed: u64,
            machine_restarts: u64,
            round_trip_s: f64,
            max_packet_interval_s: f64,
            receive_limit_hits: u64,
            mode_switches: usize,
            authenticated: bool,
            watchdog_samples: u32,
            max_sequence_gap: u32,
            force_max_age_s: f64,
            ft_calibration: Option<&'a handoff::backend::netft::NetFtCalibration>,
            fault: Option<String>,
        }
        let json = LinkRunJson {
            summary: &run.summary,
            packets_received: h.packets_received,
            packets_lost: h.packets_lost,
            packets_late: h.packets_late,
            packets_malformed: h.packets_malformed,
            packets_foreign: h.packets_foreign,
            packets_unauthenticated: h.packets_unauthenticated,
            machine_commands_missed: h.machine_commands_missed,
            machine_restarts: h.machine_restarts,
            round_trip_s: h.round_trip_s,
            max_packet_interval_s: h.max_packet_interval_s,
            receive_limit_hits: h.receive_limit_hits,
            mode_switches: run.mode_switches(),
            authenticated: args.key.is_some(),
            watchdog_samples: settings.watchdog_samples,
            max_sequence_gap: settings.max_sequence_gap,
            force_max_age_s: settings.force_max_age_s,
            ft_calibration: calibration.as_ref(),
            fault: run.fault.map(|f| f.reason.to_string()),
        };
        outln!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        outln!("over {url}: the machine reports no ground truth; every figure is the controller's estimate");
        print_summary(&run.summary);
        outln!(
            "  link: {} received, {} lost, {} late, {} malformed, {} foreign, {} failed authentication; machine \
             missed {} commands, restarted {} times; round trip {:.3} ms, longest wait {:.1} ms; {} mode switches",
            h.packets_received,
            h.packets_lost,
            h.packets_late,
            h.packets_malformed,
            h.packets_foreign,
            h.packets_unauthenticated,
            h.machine_commands_missed,
            h.machine_restarts,
            h.round_trip_s * 1e3,
            h.max_packet_interval_s * 1e3,
            run.mode_switches()
        );
        outln!(
            "  limits: watchdog {} samples ({:.0} ms), sequence gap {}, F/T age {:.0} ms{}",
            settings.watchdog_samples,
            settings.watchdog_s() * 1e3,
            settings.max_sequence_gap,
            settings.force_max_age_s * 1e3,
            if args.key.is_some() {
                "; authenticated"
            } else {
                "; not authenticated"
            }
        );
    }
    Ok(finished(&run.summary.verdict))
}

/// The Net F/T settings of `run --ft`, and the calibration they use: the sensor's own, read from
/// its `/netftapi2.xml`, or the one given by options. Without either, the run is refused.
fn netft_settings(
    args: &RunArgs,
    url: &str,
) -> anyhow::Result<(
    handoff::backend::netft::NetFtConfig,
    handoff::backend::netft::NetFtCalibration,
)> {
    use handoff::backend::netft::{self, NetFtConfig};
    use std::net::{SocketAddr, ToSocketAddrs};
    let rest = url
        .strip_prefix("netft://")
        .ok_or_else(|| anyhow::anyhow!("--ft `{url}`: expected netft://HOST[:PORT]"))?;
    let with_port = if rest.rsplit_once(':').is_some_and(|(_, p)| p.parse::<u16>().is_ok()) && !rest.ends_with(']') {
        rest.to_string()
    } else {
        format!("{rest}:{}", netft::RDT_PORT)
    };
    let sensor: SocketAddr = with_port
        .to_socket_addrs()
        .map_err(|e| anyhow::anyhow!("--ft `{url}`: {e}"))?
        .next()
        .ok_or_else(|| anyhow::anyhow!("--ft `{url}` resolves to no address"))?;
    let local = match args.ft_local {
        Some(local) => local,
        None if sensor.ip().is_loopback() => SocketAddr::from(([127, 0, 0, 1], 0)),
        None => bail!("--ft `{url}`: give --ft-local, the host's address on the sensor's network"),
    };
    let mut config = NetFtConfig::new(sensor, local);
    if let Some(age_s) = args.ft_max_age_s {
        config.max_age_s = age_s;
    }
    if let Some(text) = &args.ft_force_to_base {
        let values: Vec<f64> = text
            .split(',')
            .map(|v| v.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| anyhow::anyhow!("--ft-force-to-base `{text}`: nine comma-separated numbers"))?;
        if values.len() != 9 {
            bail!(
                "--ft-force-to-base `{text}`: {} numbers, expected nine (row by row)",
                values.len()
            );
        }
        config.force_to_base = nalgebra::Matrix3::from_row_slice(&values);
    }
    let calibration = match (args.ft_counts_per_force, args.ft_counts_per_torque) {
        (Some(force), Some(torque)) => netft::calibration_from_options(force, torque),
        _ => {
            let http = SocketAddr::new(sensor.ip(), args.ft_http_port);
            netft::fetch_calibration(http, std::time::Duration::from_secs(2)).map_err(|e| {
                anyhow::anyhow!(
                    "--ft: no calibration: {e}; give --ft-counts-per-force and --ft-counts-per-torque \
                     from the sensor's configuration page"
                )
            })?
        }
    };
    config.counts_per_force = calibration.counts_per_newton;
    config.counts_per_torque = calibration.counts_per_newton_metre;
    config.validate().map_err(|what| anyhow::anyhow!("--ft: {what}"))?;
    Ok((config, calibration))
}

/// `gantry-sim`: the simulated gantry behind the UDP protocol until the scenario ends.
fn gantry_sim(args: GantrySimArgs) -> anyhow::Result<()> {
    use handoff::sim::stand_in::{self, GantrySimOptions};
    let setup = load_setup(&args.setup)?;
    let mut options = GantrySimOptions::new(
        args.listen,
        args.peer,
        setup.scenario.clone(),
        setup.preset.controller.sample_time_s,
    );
    options.speed = args.speed;
    options.drop_probability = args.drop_probability;
    options.drop_seed = args.drop_seed;
    options.hold_limit_samples = args.hold_limit_samples;
    if let Some(path) = &args.key {
        options.key = Some(handoff::backend::auth::LinkKey::load(path)?);
    }
    eprintln!(
        "gantry-sim: {} on {}, state packets to {}, session 0x{:08x}{}; waiting for the host's first command",
        setup.scenario.name,
        args.listen,
        args.peer,
        options.session_id,
        if options.key.is_some() { ", authenticated" } else { "" }
    );
    let report = stand_in::serve(options)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        outln!(
            "gantry-sim: {:.3} s simulated; states sent {} (dropped {}); commands received {}, dropped {}, \
             late {}, missed {}, malformed {}, foreign {}, stale {}, failed authentication {}; {} samples in the \
             safe state; switch presses {} ({} acknowledged)",
            report.sim_time_s,
            report.states_sent,
            report.states_dropped,
            report.commands_received,
            report.commands_dropped,
            report.commands_late,
            report.commands_missed,
            report.commands_malformed,
            report.commands_foreign,
            report.commands_stale,
            report.commands_unauthenticated,
            report.safe_state_samples,
            report.switch_presses,
            report.switch_presses_acknowledged
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes(spec: &[&str]) -> Vec<String> {
        spec.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn grid_points_run_through_the_product_with_the_last_axis_fastest() {
        let grid = Grid::parse(&axes(&["a=1,2", "b=x,y,z"])).unwrap();
        assert_eq!(grid.len(), 6);
        let points: Vec<String> = (0..grid.len())
            .map(|i| grid.point(i).iter().map(|(k, v)| format!("{k}{v}")).collect())
            .collect();
        assert_eq!(points, ["a1bx", "a1by", "a1bz", "a2bx", "a2by", "a2bz"]);
    }

    #[test]
    fn a_grid_over_the_limit_is_refused_without_building_it() {
        let values = |n: usize| (0..n).map(|i| i.to_string()).collect::<Vec<_>>().join(",");
        let at_limit = Grid::parse(&axes(&[&format!("a={}", values(100)), &format!("b={}", values(100))]));
        assert_eq!(at_limit.unwrap().len(), MAX_GRID_POINTS);
        // 10¹⁸ points: refused at once, which only a lazy grid can do.
        let huge: Vec<String> = (0..6).map(|k| format!("k{k}={}", values(1000))).collect();
        let message = Grid::parse(&huge).unwrap_err().to_string();
        assert!(message.contains("10000"), "{message}");
    }
}
