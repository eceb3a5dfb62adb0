//! `handoff table1`: the paper's three experiments with the proposed scheme and its baselines.

use std::path::PathBuf;

use clap::Args;

use handoff::eval::experiments::{self, RunSummary, TableRow};
use handoff::params::Preset;

use super::*;
use crate::output::outln;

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
    /// Run every experiment on this plant: `plant.KEY=VALUE` (repeatable), e.g.
    /// `--set plant.integrator=semi_implicit_euler --set plant.substep_s=1e-4` for the plant
    /// shipped before 2026-12-20.
    #[arg(long = "set", value_name = "plant.KEY=VALUE")]
    pub plant_sets: Vec<String>,
    /// With --operators, a population column: each controller's p50 / p95 / worst over the
    /// operators (a separate table in the text output, `population` in the JSON rows).
    #[command(flatten)]
    pub operators: super::operators::OperatorArgs,
}

pub(super) fn table1(args: Table1Args) -> anyhow::Result<()> {
    let preset = load_preset(args.preset.as_deref())?;
    let extended = match (&args.extended_preset, args.without_extended) {
        (_, true) => None,
        (Some(path), false) => Some(Preset::load(path)?),
        (None, false) => Some(Preset::extended()),
    };
    let operators = args.operators.sample()?;
    if operators.is_some() && !args.plant_sets.is_empty() {
        anyhow::bail!("--set and --operators together are not supported: the population column runs the shipped plant");
    }
    let rows = experiments::table1_on(&preset, extended.as_ref(), &args.plant_sets)?;
    let populations = match &operators {
        Some(operators) => Some(handoff::eval::population::table1_population(
            &preset,
            extended.as_ref(),
            operators,
        )?),
        None => None,
    };
    if args.json {
        /// A row with its population column (absent without --operators): the shipped-operator
        /// fields stay as they were.
        #[derive(serde::Serialize)]
        struct Row<'a> {
            #[serde(flatten)]
            row: &'a TableRow,
            #[serde(skip_serializing_if = "Option::is_none")]
            population: Option<&'a handoff::eval::population::TablePopulation>,
        }
        let rows: Vec<Row> = rows
            .iter()
            .enumerate()
            .map(|(i, row)| Row {
                row,
                population: populations.as_ref().map(|p| &p[i]),
            })
            .collect();
        outln!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    if args.plant_sets.is_empty() {
        outln!("Table I, simulated gantry, preset `{}`\n", preset.name);
    } else {
        outln!(
            "Table I, simulated gantry with {}, preset `{}`\n",
            args.plant_sets.join(", "),
            preset.name
        );
    }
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
        let timing = experiments::PAPER_TIMING;
        let note = format!(
            " (paper timing: delay {} s, release {} s)",
            timing.reaction_delay_s, timing.release_time_s
        );
        print_table_row(row, &row.proposed_paper_timing, &note, row.paper_proposed);
        print_table_row(row, &row.baseline_paper_timing, &note, row.paper_baseline);
    }
    if let Some(populations) = &populations {
        print_population_column(&rows, populations, &args.operators.title(), extended.as_ref());
    }
    Ok(())
}

/// The population column: per experiment and controller, p50 / p95 / worst (operator) of each
/// metric on both measures.
fn print_population_column(
    rows: &[TableRow],
    populations: &[handoff::eval::population::TablePopulation],
    title: &str,
    extended: Option<&Preset>,
) {
    use handoff::eval::metrics::SignalSource;
    use handoff::eval::population::PopulationReport;
    outln!("\nPopulation column, {title}: p50 / p95 / worst (#operator), est. \\| true\n");
    outln!(
        "| exp | controller | not stable | pos. overshoot [mm] | force drop [N] | force overshoot [N] | settling [s] | ss error [%] |"
    );
    outln!("|---|---|---|---|---|---|---|---|");
    let cell = |report: &PopulationReport, metric: &str| {
        let one = |source| {
            let s = report.get(metric, source).expect("every metric on both measures");
            let worst = s
                .worst
                .as_ref()
                .map_or("–".to_string(), |w| format!("{:.2} (#{})", w.value, w.operator));
            format!("{} / {} / {worst}", fmt_opt(s.p50, 2), fmt_opt(s.p95, 2))
        };
        format!("{} \\| {}", one(SignalSource::Estimate), one(SignalSource::Truth))
    };
    for (row, population) in rows.iter().zip(populations) {
        let extended_name = extended.map(|x| format!(" (`{}`)", x.name)).unwrap_or_default();
        let reports = [
            (Some(&population.proposed), String::new()),
            (population.extended.as_ref(), extended_name),
            (Some(&population.baseline), String::new()),
        ];
        for (report, note) in reports {
            let Some(report) = report else { continue };
            outln!(
                "| {} | {}{note} | {} of {} | {} | {} | {} | {} | {} |",
                row.experiment,
                report.controller,
                report.unstable,
                report.operators,
                cell(report, "position_overshoot"),
                cell(report, "force_drop"),
                cell(report, "force_overshoot"),
                cell(report, "settling_time"),
                cell(report, "steady_state_error"),
            );
        }
    }
}

pub(super) fn print_table_row(row: &TableRow, s: &RunSummary, preset_note: &str, paper: &str) {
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
