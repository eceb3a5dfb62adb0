//! `run --attach udp://…`: the desktop attached to a machine that runs the controller itself
//! (`handoff gantry-sim --controller`): the metrics and verdict from its telemetry, and the
//! checksum it runs beside the local preset's.

use serde::Serialize;

use handoff::eval::attach_run::{AttachError, AttachRun};
use handoff::eval::experiments::RunSummary;
use handoff::link::tuner_client::{TunerClient, TunerClientConfig};
use handoff::link::udp::UdpLinkConfig;
use handoff::sim::scenario::RunSetup;

use super::super::*;
use super::{CsvTrace, RunArgs, print_summary};
use crate::output::outln;

/// `run --attach udp://...`: attach, optionally push the local preset, judge the telemetry.
pub(super) fn run_attached(args: &RunArgs, setup: &RunSetup, url: &str) -> anyhow::Result<Finished> {
    let sample_time_s = setup.preset.controller.sample_time_s;
    let addresses = UdpLinkConfig::from_url(url, args.local, sample_time_s)?;
    let mut config = TunerClientConfig::new(addresses.machine, addresses.local);
    if let Some(path) = &args.key {
        config.key = Some(handoff::link::auth::LinkKey::load(path)?);
    }
    if let Some(timeout_s) = args.startup_timeout_s {
        config.startup_timeout = std::time::Duration::from_secs_f64(timeout_s);
    }
    let mut client = TunerClient::connect(config)?;
    let machine_kind = client.status().map(|s| s.kind).unwrap_or_default();
    if machine_kind != args.controller {
        anyhow::bail!(
            "the machine runs the {machine_kind} controller: give --controller {machine_kind} to judge its run"
        );
    }
    if args.push_preset {
        client.set_preset(&setup.preset, args.ramp_s.unwrap_or(0.0))?;
    }
    let mut csv = CsvTrace::open(args.csv.as_deref())?;
    let run = handoff::eval::attach_run::run_attached(
        setup,
        args.controller,
        &mut client,
        |_, _| {},
        |sample| csv.write(sample),
    )
    .map_err(|error| match error {
        AttachError::Sink(error) => csv.failed(error),
        error => anyhow::anyhow!("{error}"),
    })?;
    csv.finish(&[])?;
    if args.json {
        print_attach_json(&run)?;
    } else {
        print_attach_text(&run, url, args.push_preset);
    }
    let refused = run.outcomes.iter().any(|o| o.accepted != Some(true));
    if refused {
        anyhow::bail!("the machine did not accept every request (see above): the run used its own parameters");
    }
    Ok(finished(&run.summary.verdict))
}

fn print_attach_json(run: &AttachRun) -> anyhow::Result<()> {
    #[derive(Serialize)]
    struct AttachJson<'a> {
        summary: &'a RunSummary,
        machine_preset: &'a str,
        machine_checksum: &'a str,
        local_checksum: &'a str,
        checksum_matches: bool,
        machine_control_steps: u64,
        machine_missed_control_steps: u64,
        machine_max_period_error_s: f64,
        machine_telemetry_unsent: u64,
        link: handoff::link::tuner_client::TunerLinkCounters,
        requests: &'a [handoff::link::tuner_client::RequestOutcome],
    }
    let s = &run.last_status;
    let json = AttachJson {
        summary: &run.summary,
        machine_preset: &s.preset_name,
        machine_checksum: &s.preset_checksum,
        local_checksum: &run.local_checksum,
        checksum_matches: run.checksum_matches(),
        machine_control_steps: s.control_steps,
        machine_missed_control_steps: s.missed_control_steps,
        machine_max_period_error_s: f64::from(s.max_period_error_us) * 1e-6,
        machine_telemetry_unsent: s.telemetry_unsent,
        link: run.counters,
        requests: &run.outcomes,
    };
    outln!("{}", serde_json::to_string_pretty(&json)?);
    Ok(())
}

fn print_attach_text(run: &AttachRun, url: &str, pushed: bool) {
    let (first, last) = (&run.first_status, &run.last_status);
    outln!(
        "attached to {url}: the machine runs the controller; the controller's columns are its own, the truth \
         columns the simulator's truth in the telemetry{}",
        if run.summary.truth_available {
            ""
        } else {
            " (none sent: on target unknown)"
        }
    );
    outln!(
        "  machine ran {} (sha256 {}) at the attach: {} the local preset's {}",
        first.preset_name,
        first.preset_checksum,
        if run.checksum_matches() {
            "the same as"
        } else {
            "DIFFERENT from"
        },
        run.local_checksum
    );
    if pushed || last.preset_checksum != first.preset_checksum {
        outln!(
            "  machine runs {} (sha256 {}) at the end",
            last.preset_name,
            last.preset_checksum
        );
    }
    print_summary(&run.summary);
    for outcome in &run.outcomes {
        match outcome.accepted {
            Some(true) => {}
            Some(false) => outln!("  request {} refused: {}", outcome.kind, outcome.message),
            None => outln!("  request {} not acknowledged", outcome.kind),
        }
    }
    let c = &run.counters;
    outln!(
        "  machine: {} control steps, {} missed (late by more than a period), longest period error {:.3} ms, \
         {} telemetry packets its socket would not take{}",
        last.control_steps,
        last.missed_control_steps,
        f64::from(last.max_period_error_us) * 1e-3,
        last.telemetry_unsent,
        if last.fault.is_empty() {
            String::new()
        } else {
            format!("; fault stop: {}", last.fault)
        }
    );
    outln!(
        "  telemetry: {} received, {} missing, {} stale, {} malformed, {} foreign, {} failed authentication; \
         {} requests resent",
        c.telemetry_received,
        c.telemetry_missing,
        c.telemetry_stale,
        c.malformed,
        c.foreign,
        c.unauthenticated,
        c.resends
    );
}
