//! `handoff identify`: a thin shell around [`handoff::fit::identify`] (argument checks, output
//! files, printing).

use std::path::Path;
use std::time::Instant;

use anyhow::Context;

use handoff::common::files::{check_output_paths, write_atomically};
use handoff::fit::identify::columns::ColumnMap;
use handoff::fit::identify::{self, FitOptions, Identification, Trace};

use super::*;
use crate::output::outln;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct IdentifyArgs {
    /// The recorded trace, a CSV as `run --csv` writes it (columns: docs/identify-tune.md), or
    /// another tool's with `--columns`.
    #[arg(long)]
    pub csv: PathBuf,
    /// Where a log that Handoff did not write keeps each channel, with units and signs:
    /// `time=t[ms],x.x=pos_x[mm],tau.y=-torque_y,F_h_raw.z=fz[mN],...` (channels time, x.AXIS,
    /// tau.AXIS, F_h_raw.AXIS; the rest keep Handoff's names; docs/identify-tune.md).
    #[arg(long, value_name = "CHANNEL=COLUMN,...")]
    pub columns: Option<String>,
    /// The scenario whose plant is the starting point (file or shipped name).
    #[arg(long)]
    pub scenario: String,
    /// A plant field to fit, `KEY[=LO..HI]`, e.g. `moving_mass_kg.x=10..40`; a per-axis field
    /// without its axis fits all three; bounds default to the field's range (repeatable).
    /// `sensor.filter_cutoff_hz` fits the F/T sensor's lag; `actuation_delay_samples[=LO..HI]`
    /// scans the delay (0..3 by default), the whole fit once per delay.
    #[arg(long = "fit", value_name = "KEY[=LO..HI]", required = true)]
    pub fit: Vec<String>,
    /// Write the base scenario with the fitted plant here (atomically).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the logged and replayed positions of every sample here as CSV.
    #[arg(long)]
    pub replay_csv: Option<PathBuf>,
    /// Length of a replay segment in seconds (each starts from the logged state), in
    /// [0, 86400]; 0 replays the whole log in one piece.
    #[arg(long, default_value_t = 1.0, value_parser = segment_seconds, allow_negative_numbers = true)]
    pub segment_s: f64,
    /// Most Levenberg–Marquardt iterations per fit (one Jacobian, a replay per parameter, each),
    /// in 1 ..= 100000.
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub max_iterations: u64,
    /// Latin-hypercube starts of the global stage per fit group, scored over short segments
    /// before Levenberg–Marquardt; 0 starts from the base plant alone (0 ..= 10000).
    #[arg(long, default_value_t = identify::DEFAULT_GLOBAL_STARTS, value_parser = global_starts)]
    pub global_starts: usize,
    /// Seed of the global stage's starts (the fit is deterministic for a seed).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Fits, writes the outputs and prints; [`Finished::Unstable`] (exit status 3) when the fit
/// warns of itself.
pub fn identify(args: IdentifyArgs) -> anyhow::Result<Finished> {
    let base = load_scenario(&args.scenario)?;
    let scenario_path = Path::new(&args.scenario);
    let mut inputs = vec![args.csv.as_path()];
    if scenario_path.exists() {
        inputs.push(scenario_path);
    }
    let outputs: Vec<(&str, &Path)> = [("--out", &args.out), ("--replay-csv", &args.replay_csv)]
        .into_iter()
        .filter_map(|(option, path)| path.as_deref().map(|path| (option, path)))
        .collect();
    check_output_paths(&outputs, &inputs)?;
    let columns = match &args.columns {
        Some(text) => ColumnMap::parse(text)?,
        None => ColumnMap::default(),
    };
    let (source_name, trace) = Trace::load(&args.csv, &columns)?;
    let mut params = Vec::new();
    let mut delay_scan = None;
    for fit in &args.fit {
        match identify::delay::parse_delay_fit(fit) {
            Some(delays) => delay_scan = Some(delays?),
            None => params.extend(identify::parse_fit(fit, &base.plant)?),
        }
    }
    let options = FitOptions {
        segment_s: args.segment_s,
        max_iterations: args.max_iterations,
        global_starts: args.global_starts,
        seed: args.seed,
        delay_scan,
    };
    let started = Instant::now();
    let result = identify::identify(&base, &trace, &params, &options)?;
    let wall_time_s = started.elapsed().as_secs_f64();
    if let Some(path) = &args.out {
        let fitted = identify::fitted_scenario(&base, &result, &source_name);
        write_atomically(path, fitted.to_json().as_bytes())
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    if let Some(path) = &args.replay_csv {
        let replayed = identify::replay(&identify::free_space(&result.fitted_plant), &trace, options.segment_s);
        write_atomically(path, identify::replay_csv(&trace, &replayed).as_bytes())
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    if args.json {
        outln!("{}", timed_json(&result, wall_time_s, None)?);
    } else {
        print_identification(&args, &base.name, &source_name, &result, wall_time_s);
    }
    Ok(if result.verdict.trustworthy {
        Finished::Done
    } else {
        Finished::Unstable
    })
}

/// The text report: the replays, the fitted values with their spread, the residuals.
fn print_identification(
    args: &IdentifyArgs,
    base_name: &str,
    source_name: &str,
    result: &Identification,
    wall_time_s: f64,
) {
    outln!(
        "identify: {} samples of {source_name} replayed into the plant of `{}` in {:.1} s segments; \
         {} start(s) scored per group (the base and the global stage's), {} replays, {} Levenberg–Marquardt iterations, {wall_time_s:.1} s",
        result.samples,
        base_name,
        result.segment_s,
        result.global_starts,
        result.cost_evaluations,
        result.iterations
    );
    outln!(
        "| parameter | base | fitted | ± 1σ (largest of Gauss–Newton, segment sandwich, block jackknife) | bounds |"
    );
    outln!("|---|---|---|---|---|");
    for v in &result.values {
        outln!(
            "| `{}` | {} | {:.6} | {} | {} ..= {}{} |",
            v.key,
            v.initial,
            v.fitted,
            v.uncertainty.map_or("–".to_string(), |u| format!("{u:.3e}")),
            v.lower,
            v.upper,
            if v.at_bound { " (AT BOUND)" } else { "" }
        );
    }
    outln!("position residual, RMS of replayed − logged, and the floor the log allows:");
    for r in &result.residuals {
        outln!(
            "  {}: {:.3e} m with the base plant, {:.3e} m fitted, floor {:.3e} m ({:.1}×{}; logged motion: std {:.3e} m)",
            r.axis,
            r.rms_before_m,
            r.rms_after_m,
            r.floor_m,
            r.rms_after_m / r.floor_m,
            if r.fitted { "" } else { ", not fitted" },
            r.logged_std_m
        );
    }
    print_correlations(result);
    for trial in &result.delay_scan {
        outln!(
            "  actuation delay {} samples: residual² {:.2} floors² summed over the fitted axes",
            trial.delay_samples,
            trial.residual_in_floors
        );
    }
    if result.verdict.trustworthy {
        outln!("verdict: the fit explains the log to within its floor; no value on a bound, none confounded");
    }
    for warning in &result.verdict.warnings {
        outln!("WARNING: {warning}");
    }
    if let Some(path) = &args.out {
        outln!("fitted scenario: {}", path.display());
    }
    if let Some(path) = &args.replay_csv {
        outln!("logged vs replayed: {}", path.display());
    }
}

/// The correlations of the values fitted together, strongest first.
fn print_correlations(result: &Identification) {
    let mut pairs: Vec<_> = result.correlations.iter().collect();
    pairs.sort_by(|a, b| b.coefficient.abs().total_cmp(&a.coefficient.abs()));
    if pairs.is_empty() {
        return;
    }
    outln!(
        "correlations of the fitted values (|ρ| over {} means the log cannot tell them apart):",
        identify::verdict::CORRELATION_LIMIT
    );
    for c in pairs {
        outln!("  {:+.4}  {} ~ {}", c.coefficient, c.first, c.second);
    }
}

/// `--global-starts`: a count in 0 ..= 10000.
fn global_starts(text: &str) -> Result<usize, String> {
    let count: usize = text.parse().map_err(|e| format!("{e}"))?;
    if count > 10_000 {
        return Err(format!("{count} starts: at most 10000"));
    }
    Ok(count)
}
