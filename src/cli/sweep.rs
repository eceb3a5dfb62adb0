//! `handoff sweep`: a grid of overrides on all cores, one row of metrics per point.

use anyhow::bail;
use clap::Args;
use rayon::prelude::*;
use serde::Serialize;

use handoff::control::ControllerKind;
use handoff::eval::metrics::TransitionMetrics;
use handoff::eval::population::{OperatorRow, PopulationReport};
use handoff::eval::shared_approach;
use handoff::eval::verdict::Verdict;
use handoff::sim::population::OperatorSample;
use handoff::sim::scenario::RunSetup;

use super::*;
use crate::output::outln;

#[derive(Args, Debug)]
pub struct SweepArgs {
    #[command(flatten)]
    pub setup: SetupArgs,
    /// A swept field and its values, `KEY=V1,V2,...` (repeatable; the grid is their product).
    /// With --operators, a grid value of an operator field overrides the operator's own.
    #[arg(long = "grid", value_name = "KEY=V1,V2,...", required_unless_present = "operators")]
    pub grid: Vec<String>,
    /// Controllers to run at every point (repeatable; default proposed and vac).
    #[arg(long = "controller")]
    pub controllers: Vec<ControllerKind>,
    /// Print JSON instead of text (one row per point, controller and operator).
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub operators: super::operators::OperatorArgs,
    /// Run only shard K of N (1 ..= N) of the study's rows, row j going to shard j mod N + 1,
    /// and print it as JSON with a header for `handoff merge-shards` (docs/operators.md).
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<Shard>,
}

/// `--shard K/N`: shard `index` (1-based) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    fn holds(&self, job: usize) -> bool {
        job % self.count + 1 == self.index
    }
}

fn parse_shard(text: &str) -> Result<Shard, String> {
    let (k, n) = text.split_once('/').ok_or_else(|| format!("`{text}` is not K/N"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|_| format!("`{v}` is not a whole number"))
    };
    let (index, count) = (parse(k)?, parse(n)?);
    if count == 0 || index == 0 || index > count {
        return Err(format!("{index}/{count}: K must lie in 1 ..= N and N be at least 1"));
    }
    Ok(Shard { index, count })
}

/// One point of a sweep and its results.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepRow {
    /// The row's place in the unsharded study (point slowest, then controller, then operator).
    job: usize,
    point: Vec<(String, String)>,
    /// The operator of the population, with --operators.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    operator: Option<OperatorSample>,
    controller: ControllerKind,
    #[serde(flatten)]
    verdict: Verdict,
    fault: Option<String>,
    /// The first switch to AutM from the true plant signals.
    metrics: Option<TransitionMetrics>,
    /// The same from the controller's estimates (the paper's measure).
    metrics_estimated: Option<TransitionMetrics>,
    /// D_lat: the drop the gantry's latency makes unavoidable (docs/operators.md), N.
    unavoidable_release_drop_n: Option<f64>,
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

    /// Applies every point to `base` as the sweep will, all its values together, so that a bad
    /// point is refused before the sweep runs (and a pair valid only together is accepted).
    fn check_values(&self, base: &RunSetup) -> anyhow::Result<()> {
        for index in 0..self.len() {
            apply_point(&mut base.clone(), &self.point(index))?;
        }
        Ok(())
    }
}

/// Sets every `KEY=VALUE` of a grid point, then validates the result once.
fn apply_point(setup: &mut RunSetup, point: &[(String, String)]) -> Result<(), handoff::common::files::FileError> {
    let assignments: Vec<String> = point.iter().map(|(key, value)| format!("{key}={value}")).collect();
    setup.set_all(assignments.iter().map(|assignment| ("--grid", assignment.as_str())))
}

pub(super) fn sweep(args: SweepArgs) -> anyhow::Result<()> {
    let base = load_setup(&args.setup)?;
    let controllers = if args.controllers.is_empty() {
        vec![ControllerKind::Proposed, ControllerKind::Vac]
    } else {
        args.controllers.clone()
    };
    let grid = Grid::parse(&args.grid)?;
    grid.check_values(&base)?;
    let operators = args.operators.sample()?;
    let population = operators.as_deref().unwrap_or(&[]);
    let per_point = controllers.len() * population.len().max(1);
    let jobs = grid.len() * per_point;
    // One job per (point, controller, operator), its setup built on all cores; then the runs
    // of each controller, those that differ only in the platform's contact law sharing their
    // approach (`eval::shared_approach`).
    let prepared = (0..jobs)
        .into_par_iter()
        .filter(|&job| args.shard.is_none_or(|shard| shard.holds(job)))
        .map(|job| prepare_job(&base, &grid, &controllers, population, job))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut rows = Vec::with_capacity(prepared.len());
    for (position, &kind) in controllers.iter().enumerate() {
        if controllers[..position].contains(&kind) {
            continue;
        }
        let of_kind: Vec<&PreparedJob> = prepared.iter().filter(|job| job.controller == kind).collect();
        let setups: Vec<RunSetup> = of_kind.iter().map(|job| job.setup.clone()).collect();
        for (job, summary) in of_kind.into_iter().zip(shared_approach::summarize_runs(&setups, kind)) {
            let summary = summary.map_err(|e| anyhow::anyhow!("run stopped: {e}"))?;
            rows.push(SweepRow {
                job: job.job,
                point: job.point.clone(),
                operator: job.operator.clone(),
                controller: kind,
                verdict: summary.verdict,
                fault: summary.fault,
                metrics: summary.transitions.into_iter().next(),
                metrics_estimated: summary.transitions_estimated.into_iter().next(),
                unavoidable_release_drop_n: summary.unavoidable_release_drop_n,
            });
        }
    }
    rows.sort_by_key(|row| row.job);
    if let Some(shard) = args.shard {
        let file = ShardFile {
            shard,
            jobs,
            study: study_of(&args),
            rows: &rows,
        };
        outln!("{}", serde_json::to_string_pretty(&file)?);
        return Ok(());
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    if operators.is_some() {
        print_population_rows(&args, &rows, per_point / controllers.len());
        return Ok(());
    }
    print_grid_table(&grid, &rows);
    Ok(())
}

/// Job `job` of the study, ready to run: its point, controller and operator follow from the
/// index (point slowest, then controller, then operator), so a shard can run any subset of them.
struct PreparedJob {
    job: usize,
    point: Vec<(String, String)>,
    controller: ControllerKind,
    operator: Option<OperatorSample>,
    setup: RunSetup,
}

fn prepare_job(
    base: &RunSetup,
    grid: &Grid,
    controllers: &[ControllerKind],
    population: &[OperatorSample],
    job: usize,
) -> anyhow::Result<PreparedJob> {
    let per_point = controllers.len() * population.len().max(1);
    let point = grid.point(job / per_point);
    let controller = controllers[job % per_point / population.len().max(1)];
    let operator = population.get(job % population.len().max(1)).cloned();
    let mut setup = base.clone();
    if let Some(operator) = &operator {
        operator.apply(&mut setup.scenario)?;
    }
    // The grid point after the operator: a grid value of an operator field overrides it.
    apply_point(&mut setup, &point)?;
    Ok(PreparedJob {
        job,
        point,
        controller,
        operator,
        setup,
    })
}

/// Prints the rows of a grid sweep as a Markdown table, each metric as estimated \| true.
fn print_grid_table(grid: &Grid, rows: &[SweepRow]) {
    let keys: Vec<&str> = grid.keys().collect();
    outln!(
        "| {} | controller | verdict | pos. overshoot [mm] est. \\| true | force drop [N] est. \\| true | \
         force overshoot [N] est. \\| true | settling [s] est. \\| true | ss error [%] est. \\| true | \
         reversal [mm] est. \\| true | energy generated [mJ] |",
        keys.join(" | ")
    );
    outln!("|{}", "---|".repeat(keys.len() + 9));
    for row in rows {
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
}

/// Prints, per point and controller, the population's report.
fn print_population_rows(args: &SweepArgs, rows: &[SweepRow], operators: usize) {
    outln!("{}, {}\n", args.setup.scenario, args.operators.title());
    for group in rows.chunks(operators) {
        let point: Vec<String> = group[0].point.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let rows: Vec<OperatorRow> = group
            .iter()
            .filter_map(|row| {
                Some(OperatorRow {
                    operator: row.operator.clone()?,
                    controller: row.controller,
                    verdict: row.verdict.clone(),
                    fault: row.fault.clone(),
                    metrics: row.metrics.clone(),
                    metrics_estimated: row.metrics_estimated.clone(),
                    unavoidable_release_drop_n: row.unavoidable_release_drop_n,
                })
            })
            .collect();
        outln!(
            "### {}",
            if point.is_empty() {
                "the scenario as given".into()
            } else {
                point.join(", ")
            }
        );
        super::operators::print_report(&PopulationReport::of(group[0].controller, &rows), &rows);
        outln!("");
    }
}

/// What makes two shards parts of one study: the command line's options but the shard.
fn study_of(args: &SweepArgs) -> Vec<String> {
    let mut study = vec![format!("scenario={}", args.setup.scenario)];
    study.extend(args.setup.preset.iter().map(|p| format!("preset={}", p.display())));
    study.extend(args.setup.set.iter().map(|s| format!("set {s}")));
    study.extend(args.grid.iter().map(|g| format!("grid {g}")));
    study.extend(args.controllers.iter().map(|c| format!("controller={c}")));
    if let Some(operators) = &args.operators.operators {
        study.push(format!(
            "operators={operators} samples={} seed={}",
            args.operators.samples, args.operators.seed
        ));
    }
    study
}

/// A shard's output: which shard of which study, and its rows (written as [`SweepRow`]s, read
/// back as JSON values: the merge only orders them).
#[derive(Debug, Serialize, serde::Deserialize)]
pub struct ShardFile<Rows> {
    pub shard: Shard,
    /// Rows of the whole study.
    pub jobs: usize,
    pub study: Vec<String>,
    pub rows: Rows,
}

#[derive(Args, Debug)]
pub struct MergeShardsArgs {
    /// The shards' outputs (`sweep --shard K/N > FILE`), all N of one study, in any order.
    #[arg(required = true, value_name = "FILES")]
    pub files: Vec<std::path::PathBuf>,
}

/// Largest shard file read (1 GiB): a study of 10⁵ rows of about 3 kB each.
const MAX_SHARD_BYTES: u64 = 1 << 30;

fn read_shard(path: &std::path::Path) -> anyhow::Result<ShardFile<Vec<serde_json::Value>>> {
    use std::io::Read;
    let name = path.display();
    let metadata = std::fs::metadata(path).map_err(|e| anyhow::anyhow!("{name}: cannot read: {e}"))?;
    if !metadata.is_file() || metadata.len() > MAX_SHARD_BYTES {
        bail!("{name}: cannot read: not a regular file of at most {MAX_SHARD_BYTES} bytes");
    }
    let mut text = String::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_SHARD_BYTES).read_to_string(&mut text))
        .map_err(|e| anyhow::anyhow!("{name}: cannot read: {e}"))?;
    serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{name}: not a `sweep --shard` output: {e}"))
}

/// `handoff merge-shards`: the shards of one study merged into what the unsharded
/// `sweep --json` prints, row for row. Refuses shards of different studies, a missing or
/// repeated shard, and a row missing or given twice.
pub(super) fn merge_shards(args: MergeShardsArgs) -> anyhow::Result<()> {
    let shards = args
        .files
        .iter()
        .map(|p| read_shard(p))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let first = &shards[0];
    let (count, jobs) = (first.shard.count, first.jobs);
    let mut seen = vec![false; count];
    for (file, shard) in args.files.iter().zip(&shards) {
        if shard.study != first.study || shard.shard.count != count || shard.jobs != jobs {
            bail!(
                "{}: a shard of another study than {} ({} against {})",
                file.display(),
                args.files[0].display(),
                shard.study.join(" "),
                first.study.join(" ")
            );
        }
        if std::mem::replace(&mut seen[shard.shard.index - 1], true) {
            bail!("{}: shard {}/{count} is given twice", file.display(), shard.shard.index);
        }
    }
    if let Some(missing) = seen.iter().position(|s| !s) {
        bail!("shard {}/{count} is missing", missing + 1);
    }
    let job_of = |row: &serde_json::Value| row.get("job").and_then(serde_json::Value::as_u64);
    let mut rows: Vec<serde_json::Value> = shards.into_iter().flat_map(|s| s.rows).collect();
    rows.sort_by_key(|r| job_of(r));
    if rows.len() != jobs || rows.iter().enumerate().any(|(i, r)| job_of(r) != Some(i as u64)) {
        bail!(
            "the shards hold {} rows, not the study's {jobs} rows 0 ..< {jobs} once each",
            rows.len()
        );
    }
    outln!("{}", serde_json::to_string_pretty(&rows)?);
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
