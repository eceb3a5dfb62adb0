//! `run --backend udp://…`: the controller side of a scenario over the UDP link, and the Net F/T
//! settings of `run --ft`.

use anyhow::bail;
use serde::Serialize;

use handoff::eval::experiments::{RunSummary, StreamError};
use handoff::eval::link_run::StreamedLinkRun;
use handoff::link::netft::NetFtCalibration;
use handoff::link::udp::UdpLinkConfig;
use handoff::sim::scenario::RunSetup;

use super::super::*;
use super::{CsvTrace, RunArgs, print_summary};
use crate::output::outln;

/// `run --backend udp://...`: the controller side of the scenario over the link.
pub(super) fn run_over_link(args: &RunArgs, setup: &RunSetup, url: &str) -> anyhow::Result<Finished> {
    let sample_time_s = setup.preset.controller.sample_time_s;
    let (mut link, calibration) = link_settings(args, sample_time_s, url)?;
    let key = match &args.key {
        Some(path) => Some(handoff::link::auth::LinkKey::load(path)?),
        None => None,
    };
    link.validate()?;
    let tolerance = match args.max_delay_samples {
        Some(samples) => {
            eprintln!("link delay tolerance: {samples} samples (given by --max-delay-samples)");
            samples
        }
        None => {
            let found = handoff::eval::delay_tolerance::delay_tolerance(setup, args.controller)?;
            eprintln!("{}", found.describe(&setup.scenario.name, sample_time_s));
            found.link_samples()
        }
    };
    link.max_command_delay_samples = Some(tolerance);
    let mut csv = CsvTrace::open(args.csv.as_deref())?;
    let run = handoff::eval::link_run::run_streamed(
        setup,
        args.controller,
        link,
        handoff::host::safety::SafetyLimits::default(),
        key,
        |sample, _sequence| csv.write(sample),
    )
    .map_err(|error| match error {
        StreamError::Sink(error) => csv.failed(error),
        StreamError::Backend(fault) => anyhow::Error::new(*fault),
    })?;
    csv.finish(&run.events)?;
    if args.json {
        print_link_json(args, &run, &link, tolerance, calibration.as_ref())?;
    } else {
        print_link_text(args, &run, &link, tolerance, url);
    }
    Ok(finished(&run.summary.verdict))
}

/// The link's settings from the URL and the options (the gap and the F/T age follow the
/// watchdog unless given), and the Net F/T calibration when `--ft` is given.
fn link_settings(
    args: &RunArgs,
    sample_time_s: f64,
    url: &str,
) -> anyhow::Result<(UdpLinkConfig, Option<NetFtCalibration>)> {
    let mut link = UdpLinkConfig::from_url(url, args.local, sample_time_s)?;
    if let Some(samples) = args.watchdog_samples {
        link.watchdog_samples = samples;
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
            link.human_force_source = handoff::link::udp::HumanForceSource::NetFt(netft);
            eprintln!("net f/t: calibration {calibration}");
            Some(calibration)
        }
        None => None,
    };
    Ok((link, calibration))
}

/// `run --json` over the link: the summary with the link's health and limits.
fn print_link_json(
    args: &RunArgs,
    run: &StreamedLinkRun,
    settings: &UdpLinkConfig,
    tolerance: u32,
    calibration: Option<&NetFtCalibration>,
) -> anyhow::Result<()> {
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
        command_delay_samples: u32,
        max_command_delay_samples: u32,
        delay_tolerance_samples: u32,
        max_packet_interval_s: f64,
        receive_limit_hits: u64,
        mode_switches: usize,
        authenticated: bool,
        watchdog_samples: u32,
        max_sequence_gap: u32,
        force_max_age_s: f64,
        ft_calibration: Option<&'a NetFtCalibration>,
        ft_counts: Option<handoff::host::backend::ForceSensorCounts>,
        fault: Option<String>,
    }
    let h = &run.health;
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
        command_delay_samples: h.command_delay_samples,
        max_command_delay_samples: h.max_command_delay_samples,
        delay_tolerance_samples: tolerance,
        max_packet_interval_s: h.max_packet_interval_s,
        receive_limit_hits: h.receive_limit_hits,
        mode_switches: run.mode_switches(),
        authenticated: args.key.is_some(),
        watchdog_samples: settings.watchdog_samples,
        max_sequence_gap: settings.max_sequence_gap,
        force_max_age_s: settings.force_max_age_s,
        ft_calibration: calibration,
        ft_counts: h.force_sensor,
        fault: run.fault.map(|f| f.reason.to_string()),
    };
    outln!("{}", serde_json::to_string_pretty(&json)?);
    Ok(())
}

/// The text summary over the link: the estimates only, the link's health and limits.
fn print_link_text(args: &RunArgs, run: &StreamedLinkRun, settings: &UdpLinkConfig, tolerance: u32, url: &str) {
    let h = &run.health;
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
    if let Some(ft) = h.force_sensor {
        outln!(
            "  net f/t: {} records received, {} lost, {} out of order, {} malformed, {} foreign; {} sequence \
             restarts; {} polls at their bound",
            ft.records_received,
            ft.records_lost,
            ft.records_out_of_order,
            ft.records_malformed,
            ft.records_foreign,
            ft.sequence_restarts,
            ft.poll_limit_hits
        );
    }
    outln!(
        "  command delay: {} samples at the end, {} at most (tolerated: {tolerance})",
        h.command_delay_samples,
        h.max_command_delay_samples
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

/// The Net F/T settings of `run --ft`, and the calibration they use: the sensor's own, read from
/// its `/netftapi2.xml`, or the one given by options. Without either, the run is refused.
pub(super) fn netft_settings(
    args: &RunArgs,
    url: &str,
) -> anyhow::Result<(
    handoff::link::netft::NetFtConfig,
    handoff::link::netft::NetFtCalibration,
)> {
    use handoff::link::netft::{self, NetFtConfig};
    use std::net::{SocketAddr, ToSocketAddrs};
    let rest = url
        .strip_prefix("netft://")
        .ok_or_else(|| anyhow::anyhow!("--ft `{url}`: expected netft://HOST[:PORT]"))?;
    let given_port = rest
        .rsplit_once(':')
        .map(|(_, port)| port)
        .filter(|port| !rest.ends_with(']') && !port.is_empty() && port.bytes().all(|b| b.is_ascii_digit()));
    let with_port = match given_port {
        Some(port) if port.parse::<u16>().is_ok_and(|p| p > 0) => rest.to_string(),
        Some(port) => bail!("--ft `{url}`: port {port} is not a UDP port (1 ..= 65535)"),
        None => format!("{rest}:{}", netft::RDT_PORT),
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
