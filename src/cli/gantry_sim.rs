//! `handoff gantry-sim`: the simulated gantry behind the UDP protocol (the stand-in machine).

use std::path::PathBuf;

use clap::Args;

use super::*;
use crate::output::outln;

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
    /// Wall-clock speed factor (1 = real time), in [0.01, 100].
    #[arg(long, default_value_t = 1.0, value_parser = speed_factor)]
    pub speed: f64,
    /// Drop this fraction of state and command packets at random (loss testing), in [0, 1].
    #[arg(long, default_value_t = 0.0, value_parser = probability, conflicts_with = "controller")]
    pub drop_probability: f64,
    /// Seed of the packet drops.
    #[arg(long, default_value_t = 1)]
    pub drop_seed: u64,
    /// Samples a missing command is held before the brakes go on.
    #[arg(long, default_value_t = 3, conflicts_with = "controller")]
    pub hold_limit_samples: u32,
    /// Tuner mode: the machine runs the controller itself (the preset's, through the C library's
    /// Rust core) and `handoff run --attach` or the window attach as tuner and scope
    /// (docs/hardware.md, "Tuner mode").
    #[arg(long)]
    pub controller: bool,
    /// With --controller: the control law, proposed, vac or force-position.
    #[arg(long, default_value = "proposed", requires = "controller")]
    pub law: handoff::control::ControllerKind,
    /// Authenticate every packet with this pre-shared key file (hex), as `run --key`.
    #[arg(long, value_name = "FILE")]
    pub key: Option<PathBuf>,
    /// Print the final counters as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `gantry-sim`: the simulated gantry behind the UDP protocol until the scenario ends.
pub(super) fn gantry_sim(args: GantrySimArgs) -> anyhow::Result<()> {
    use handoff::link::stand_in::{self, GantrySimOptions};
    let setup = load_setup(&args.setup)?;
    if args.controller {
        return tuner_machine(&args, setup);
    }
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
        options.key = Some(handoff::link::auth::LinkKey::load(path)?);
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
    print_plain_report(&args, &report)
}

fn print_plain_report(args: &GantrySimArgs, report: &handoff::link::stand_in::GantrySimReport) -> anyhow::Result<()> {
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        outln!(
            "gantry-sim: {:.3} s simulated; states sent {} (dropped {}); commands received {}, dropped {}, \
             late {}, missed {}, malformed {}, foreign {}, stale {}, failed authentication {}; {} samples in the \
             safe state; switch presses {} ({} acknowledged); {}",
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
            report.switch_presses_acknowledged,
            describe_ticks(&report.ticks)
        );
    }
    Ok(())
}

/// The machine's clock in words: what the side-by-side measurement of docs/hardware.md reads.
fn describe_ticks(ticks: &handoff::link::tick_timer::TickSummary) -> String {
    format!(
        "machine clock: {} periods, {} ticks late by more than a period, period error p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        ticks.periods,
        ticks.late_ticks,
        ticks.period_error_p50_s * 1e3,
        ticks.period_error_p99_s * 1e3,
        ticks.period_error_max_s * 1e3
    )
}

/// `gantry-sim --controller`: the machine runs the controller; the desktop attaches.
fn tuner_machine(args: &GantrySimArgs, setup: handoff::sim::scenario::RunSetup) -> anyhow::Result<()> {
    use handoff::link::tuner_machine::{self, TunerMachineOptions};
    let mut options = TunerMachineOptions::new(args.listen, args.peer, setup.scenario.clone(), setup.preset.clone());
    options.kind = args.law;
    options.speed = args.speed;
    if let Some(path) = &args.key {
        options.key = Some(handoff::link::auth::LinkKey::load(path)?);
    }
    eprintln!(
        "gantry-sim --controller: {} with {} ({}, sha256 {}) on {}, telemetry to {}, session 0x{:08x}{}; waiting for `handoff run --attach`",
        setup.scenario.name,
        args.law,
        setup.preset.name,
        handoff::host::target::preset_checksum(&setup.preset),
        args.listen,
        args.peer,
        options.session_id,
        if options.key.is_some() { ", authenticated" } else { "" }
    );
    let report = tuner_machine::serve(options)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    outln!(
        "gantry-sim --controller: {:.3} s simulated, {} control steps; {} missed (late by more than a period); \
         telemetry sent {} (not taken by the socket {}), status sent {}; requests accepted {}, refused {}, repeated {}, \
         malformed {}, foreign {}, failed authentication {}; runs {} (sha256 {}){}",
        report.sim_time_s,
        report.control_steps,
        report.ticks.late_ticks,
        report.telemetry_sent,
        report.telemetry_unsent,
        report.status_sent,
        report.requests_accepted,
        report.requests_refused,
        report.requests_repeated,
        report.requests_malformed,
        report.requests_foreign,
        report.requests_unauthenticated,
        report.preset_name,
        report.preset_checksum,
        report
            .fault
            .as_ref()
            .map_or(String::new(), |fault| format!("; fault stop: {fault}"))
    );
    outln!("  {}", describe_ticks(&report.ticks));
    Ok(())
}
