//! `handoff run`: one scenario, headless, in process or over the link, and its printout.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;

use handoff::control::ControllerKind;
use handoff::eval::experiments::{self, RunSummary, StreamError};
use handoff::eval::metrics::TransitionMetrics;
use handoff::eval::record::CsvWriter;
use handoff::eval::verdict::OnTarget;

use attach::run_attached;
use link::run_over_link;
mod attach;
mod link;

use super::*;
use crate::output::outln;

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
    #[command(flatten)]
    pub operators: super::operators::OperatorArgs,
    /// Drive a machine over the UDP link (`udp://HOST:PORT`, see docs/protocol.md) instead of
    /// the in-process simulation; the machine runs the plant and the operator.
    #[arg(long, visible_alias = "link", value_name = "udp://HOST:PORT")]
    pub backend: Option<String>,
    /// Attach to a machine that runs the controller itself (`handoff gantry-sim --controller`,
    /// docs/hardware.md "Tuner mode"): the metrics and verdict from its telemetry, its preset's
    /// checksum beside the local one's.
    #[arg(long, value_name = "udp://HOST:PORT", conflicts_with_all = ["backend", "operators"])]
    pub attach: Option<String>,
    /// With --attach: send the local preset to the machine before the run (validated here and on
    /// the machine; reached over --ramp-s).
    #[arg(long, requires = "attach")]
    pub push_preset: bool,
    /// With --push-preset: reach the pushed preset over this gain ramp, in (0, 60] s (default:
    /// at the next sample).
    #[arg(long, value_name = "SECONDS", requires = "push_preset", value_parser = seconds_up_to_60, allow_negative_numbers = true)]
    pub ramp_s: Option<f64>,
    /// With --backend or --attach: the local address to bind (default 127.0.0.1:5006 for a
    /// loopback machine).
    #[arg(long, value_name = "ADDR")]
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
    /// With --backend: fault stop when the machine applies the commands more than this many
    /// samples late for 10 samples in a row, in 0 ..= 1000 (default: what the running gains
    /// tolerate on this scenario in simulation, found before the run and printed).
    #[arg(long, value_name = "SAMPLES", requires = "backend", value_parser = clap::value_parser!(u32).range(0..=1000))]
    pub max_delay_samples: Option<u32>,
    /// With --backend or --attach: how long the first state (or status) packet may take, in
    /// seconds (default 2).
    #[arg(long, value_name = "SECONDS", value_parser = seconds_up_to_3600, allow_negative_numbers = true)]
    pub startup_timeout_s: Option<f64>,
    /// With --backend or --attach: authenticate every packet with this pre-shared key (a file
    /// holding the key in hex, e.g. from `openssl rand -hex 32`); the machine needs the same key.
    #[arg(long, value_name = "FILE")]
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
    /// --ft-counts-per-torque), in [1e-3, 1e12].
    #[arg(long, value_name = "COUNTS", requires = "ft", requires = "ft_counts_per_torque", value_parser = positive_count, allow_negative_numbers = true)]
    pub ft_counts_per_force: Option<f64>,
    /// With --ft: counts per newton-metre (with --ft-counts-per-force), in [1e-3, 1e12].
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

/// The `--csv` trace of one run: written to a temporary file as the run goes (nothing is kept in
/// memory) and renamed into place at the end.
pub(super) struct CsvTrace<'a> {
    path: Option<&'a Path>,
    writer: Option<CsvWriter>,
}

impl<'a> CsvTrace<'a> {
    pub(super) fn open(path: Option<&'a Path>) -> anyhow::Result<Self> {
        let writer = match path {
            Some(path) => Some(CsvWriter::create(path).with_context(|| Self::cannot_write(path))?),
            None => None,
        };
        Ok(Self { path, writer })
    }

    fn cannot_write(path: &Path) -> String {
        format!("{}: cannot write", path.display())
    }

    /// The sink of the run's samples.
    pub(super) fn write(&mut self, sample: &handoff::host::control_loop::Sample) -> std::io::Result<()> {
        match &mut self.writer {
            Some(csv) => csv.write_sample(sample),
            None => Ok(()),
        }
    }

    /// A write error of the sink, with the file named.
    pub(super) fn failed(&self, error: std::io::Error) -> anyhow::Error {
        match self.path {
            Some(path) => anyhow::Error::new(error).context(Self::cannot_write(path)),
            None => error.into(),
        }
    }

    /// The event lines, and the file renamed into place.
    pub(super) fn finish(self, events: &[handoff::eval::record::Event]) -> anyhow::Result<()> {
        if let (Some(csv), Some(path)) = (self.writer, self.path) {
            csv.finish(events).with_context(|| Self::cannot_write(path))?;
        }
        Ok(())
    }
}

/// Refuses, before anything runs, an output path that cannot be written or is one of the inputs
/// (the preset, the scenario and the link's key file).
pub(super) fn check_run_outputs(args: &RunArgs) -> anyhow::Result<()> {
    if let Some(csv) = &args.csv {
        let mut inputs = input_files(&args.setup);
        inputs.extend(args.key.as_deref());
        handoff::common::files::check_output_path("--csv", csv, &inputs)?;
    }
    Ok(())
}

pub(super) fn run(args: RunArgs) -> anyhow::Result<Finished> {
    let setup = load_setup(&args.setup)?;
    check_run_outputs(&args)?;
    if args.backend.is_none() && args.attach.is_none() {
        for (given, name) in [
            (args.local.is_some(), "--local"),
            (args.startup_timeout_s.is_some(), "--startup-timeout-s"),
            (args.key.is_some(), "--key"),
        ] {
            if given {
                anyhow::bail!("{name} is for a machine: give --backend or --attach with it");
            }
        }
    }
    if let Some(url) = &args.attach {
        return run_attached(&args, &setup, url);
    }
    if let Some(url) = &args.backend {
        if args.operators.operators.is_some() {
            anyhow::bail!(
                "--operators runs the simulated operators, not a machine: leave out --backend or --operators"
            );
        }
        return run_over_link(&args, &setup, url);
    }
    if let Some(operators) = args.operators.sample()? {
        if args.csv.is_some() {
            anyhow::bail!(
                "--csv writes one run's trace: leave it out with --operators (or run one operator's habits with --set)"
            );
        }
        return run_population(&args, &setup, &operators);
    }
    // The metrics and the verdict are computed as the run goes, as the trace is written, so
    // memory does not grow with the run.
    let mut csv = CsvTrace::open(args.csv.as_deref())?;
    let run =
        experiments::run_streamed(&setup, args.controller, |sample| csv.write(sample)).map_err(
            |error| match error {
                StreamError::Sink(error) => csv.failed(error),
                error => anyhow::anyhow!("run stopped: {error}"),
            },
        )?;
    csv.finish(&run.events)?;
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

/// `run --operators`: every operator's run, and the population's report (or, with `--json`,
/// the report and one row per operator).
fn run_population(
    args: &RunArgs,
    setup: &handoff::sim::scenario::RunSetup,
    operators: &[handoff::sim::population::OperatorSample],
) -> anyhow::Result<Finished> {
    use handoff::eval::population::{PopulationReport, run_population};
    let rows = run_population(setup, args.controller, operators)?;
    let report = PopulationReport::of(args.controller, &rows);
    if args.json {
        #[derive(serde::Serialize)]
        struct PopulationRun<'a> {
            scenario: &'a str,
            population: &'a str,
            seed: u64,
            report: &'a PopulationReport,
            operators: &'a [handoff::eval::population::OperatorRow],
        }
        outln!(
            "{}",
            serde_json::to_string_pretty(&PopulationRun {
                scenario: &setup.scenario.name,
                population: args.operators.operators.as_deref().unwrap_or_default(),
                seed: args.operators.seed,
                report: &report,
                operators: &rows,
            })?
        );
    } else {
        outln!("{}, {}\n", setup.scenario.name, args.operators.title());
        super::operators::print_report(&report, &rows);
    }
    Ok(if report.unstable == 0 {
        Finished::Done
    } else {
        Finished::Unstable
    })
}

pub(super) fn print_summary(s: &RunSummary) {
    outln!(
        "{} with {}: {} ({:.1} s simulated in {:.3} s, {:.0}× real time)",
        s.scenario,
        s.controller,
        match (s.verdict.stable, s.verdict.on_target) {
            (false, _) => "NOT STABLE",
            (true, OnTarget::OffTarget) => "stable but OFF TARGET",
            (true, OnTarget::OnTarget) => "stable, on target",
            (true, OnTarget::Unknown) => "stable, on target unknown",
        },
        s.sim_time_s,
        s.wall_time_s,
        s.sim_time_s / s.wall_time_s.max(1e-9)
    );
    for finding in &s.verdict.reasons {
        outln!("  at {:.3} s: {}", finding.time_s, finding.detail);
    }
    for check in &s.verdict.targets {
        outln!("  after the switch at {:.3} s: {}", check.switch_time_s, check.detail);
    }
    for tare in &s.verdict.tares {
        outln!("  at {:.3} s: {}", tare.time_s, tare.detail);
    }
    // Without a tare no outcome carries it: say it on its own line.
    if let Some(lift) = s.verdict.payload_beyond_lift.filter(|_| s.verdict.tares.is_empty()) {
        outln!("  {}", lift.detail());
    }
    for oscillation in &s.verdict.oscillations {
        outln!("  at {:.3} s: {}", oscillation.time_s, oscillation.detail);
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
