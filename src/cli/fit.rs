//! `handoff identify` and `handoff tune`: thin shells around [`handoff::identify`] and
//! [`handoff::tune`] (argument checks, progress, output files, printing).

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;

use handoff::files::{check_output_path, write_atomically};
use handoff::identify::{self, FitOptions, Trace};
use handoff::metrics::SignalSource;
use handoff::tune::{self, Grid, GridResult, Objective, SearchOptions, TuneSpec};

use super::{IdentifyArgs, TuneArgs, fmt_opt, input_files, load_scenario, load_setup};
use crate::output::outln;

pub fn identify(args: IdentifyArgs) -> anyhow::Result<()> {
    let base = load_scenario(&args.scenario)?;
    let scenario_path = Path::new(&args.scenario);
    let mut inputs = vec![args.csv.as_path()];
    if scenario_path.exists() {
        inputs.push(scenario_path);
    }
    for (option, path) in [("--out", &args.out), ("--replay-csv", &args.replay_csv)] {
        if let Some(path) = path {
            check_output_path(option, path, &inputs)?;
        }
    }
    if !(args.segment_s.is_finite() && args.segment_s >= 0.0) {
        anyhow::bail!("--segment-s {}: must be a number of seconds ≥ 0", args.segment_s);
    }
    let (source_name, trace) = Trace::load(&args.csv)?;
    let mut params = Vec::new();
    for fit in &args.fit {
        params.extend(identify::parse_fit(fit, &base.plant)?);
    }
    let options = FitOptions {
        segment_s: args.segment_s,
        max_iterations: args.max_iterations,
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
        let replayed = identify::replay(&result.fitted_plant, &trace, options.segment_s);
        write_atomically(path, identify::replay_csv(&trace, &replayed).as_bytes())
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    if args.json {
        outln!("{}", timed_json(&result, wall_time_s, None)?);
        return Ok(());
    }
    outln!(
        "identify: {} samples of {source_name} replayed into the plant of `{}` in {:.1} s segments; \
         {} replays in {} Levenberg–Marquardt iterations, {wall_time_s:.1} s",
        result.samples,
        base.name,
        result.segment_s,
        result.cost_evaluations,
        result.iterations
    );
    outln!("| parameter | base | fitted | ± 1σ (segment-robust) | bounds |");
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
    outln!("position residual, RMS of replayed − logged:");
    for r in &result.residuals {
        outln!(
            "  {}: {:.3e} m with the base plant, {:.3e} m fitted (logged motion: std {:.3e} m)",
            r.axis,
            r.rms_before_m,
            r.rms_after_m,
            r.logged_std_m
        );
    }
    if let Some(path) = &args.out {
        outln!("fitted scenario: {}", path.display());
    }
    if let Some(path) = &args.replay_csv {
        outln!("logged vs replayed: {}", path.display());
    }
    Ok(())
}

pub fn tune(args: TuneArgs) -> anyhow::Result<()> {
    let base = load_setup(&args.setup)?;
    if let Some(path) = &args.out {
        check_output_path("--out", path, &input_files(&args.setup))?;
    }
    let mut params = Vec::new();
    for param in &args.param {
        params.extend(tune::parse_param(param, &base.preset.controller)?);
    }
    let spec = TuneSpec {
        grid: Grid::parse(&args.grid, &base)?,
        base,
        params,
        objective: Objective::parse(&args.objective)?,
        measure: if args.measure == "truth" {
            SignalSource::Truth
        } else {
            SignalSource::Estimate
        },
        budget: args.budget.max(1),
        search: SearchOptions {
            plant_substep_s: args.search_substep,
            plant_integrator: args.search_integrator,
            stop_spread: args.stop_spread,
        },
    };
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let cancel = cancel.clone();
        ctrlc::set_handler(move || cancel.store(true, std::sync::atomic::Ordering::Relaxed))
            .context("cannot install the Ctrl+C handler")?;
    }
    let bar = indicatif::ProgressBar::with_draw_target(Some(spec.budget), indicatif::ProgressDrawTarget::stderr());
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "tune [{bar:30}] {pos}/{len} candidates, best {msg}, {elapsed} elapsed, ETA {eta}",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar.set_message("–");
    let started = Instant::now();
    let result = tune::tune(&spec, &cancel, &|progress| {
        bar.set_position(progress.evaluations);
        bar.set_message(fmt_opt(progress.best_cost, 4));
    })?;
    bar.finish_and_clear();
    let wall_time_s = started.elapsed().as_secs_f64();
    if let Some(path) = &args.out {
        result
            .preset
            .save(path)
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    if args.json {
        outln!("{}", timed_json(&result, wall_time_s, Some(&result.preset))?);
        return Ok(());
    }
    let measure = match result.measure {
        SignalSource::Estimate => "the controller's estimates (the paper's measure)",
        SignalSource::Truth => "the true plant signals",
    };
    outln!(
        "tune: {} candidates ({} infeasible) over {} grid point(s) of `{}` in {wall_time_s:.1} s{}; metrics from {measure}",
        result.evaluations,
        result.infeasible_evaluations,
        spec.grid.len(),
        spec.base.scenario.name,
        if result.cancelled {
            ", stopped by Ctrl+C (best so far kept)"
        } else {
            ""
        }
    );
    if result.search.on_another_plant() {
        let plant = spec.base.scenario.plant;
        outln!(
            "searched on a plant step of {} s with {:?} (the scenario's: {} s with {:?}); its {} best candidates run again on the scenario's plant, worst-case cost there (search cost): {}",
            result.search.plant_substep_s.unwrap_or(plant.substep_s),
            result.search.plant_integrator.unwrap_or(plant.integrator),
            plant.substep_s,
            plant.integrator,
            result.verified.len(),
            result
                .verified
                .iter()
                .map(|v| format!("{} ({})", fmt_opt(v.cost, 4), fmt_opt(Some(v.search_cost), 4)))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    outln!(
        "worst-case cost: {} before, {} after",
        fmt_opt(result.before.worst_cost, 4),
        fmt_opt(result.after.worst_cost, 4)
    );
    outln!("| parameter | before | after | bounds |");
    outln!("|---|---|---|---|");
    for v in &result.params {
        outln!(
            "| `{}` | {} | {:.6} | {} ..= {} |",
            v.key,
            v.before,
            v.after,
            v.lower,
            v.upper
        );
    }
    print_grid("before", &result.before);
    print_grid("after", &result.after);
    if let Some(path) = &args.out {
        outln!("tuned preset: {} (load it with `run --preset`)", path.display());
    }
    Ok(())
}

fn print_grid(label: &str, grid: &GridResult) {
    outln!("{label}: | point | cost | drop [N] | overshoot [N] | settling [s] | error [N] | verdict |");
    for p in &grid.points {
        let m = p.metrics.as_ref();
        outln!(
            "  | {} | {} | {} | {} | {} | {} | {} |",
            if p.point.is_empty() {
                "base".to_string()
            } else {
                p.point.join(" ")
            },
            fmt_opt(p.cost, 4),
            fmt_opt(m.and_then(|m| m.force_drop_n), 2),
            fmt_opt(m.and_then(|m| m.force_overshoot_n), 2),
            fmt_opt(m.and_then(|m| m.settling_time_s), 3),
            fmt_opt(m.and_then(|m| m.steady_state_error_n), 2),
            p.infeasible.as_deref().unwrap_or("stable")
        );
    }
}

/// A result's JSON with the wall time it took (and the preset it produced, for `tune`).
fn timed_json<T: Serialize>(
    result: &T,
    wall_time_s: f64,
    preset: Option<&handoff::params::Preset>,
) -> serde_json::Result<String> {
    #[derive(Serialize)]
    struct Timed<'a, T> {
        #[serde(flatten)]
        result: &'a T,
        wall_time_s: f64,
        #[serde(skip_serializing_if = "Option::is_none")]
        preset: Option<&'a handoff::params::Preset>,
    }
    serde_json::to_string_pretty(&Timed {
        result,
        wall_time_s,
        preset,
    })
}
