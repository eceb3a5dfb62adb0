//! Operator populations (issue 20): the shipped file, its validation, the sampling, the
//! statistics of a population's runs, and sharded sweeps over it.

use handoff::control::ControllerKind;
use handoff::eval::metrics::{SignalSource, TransitionMetrics};
use handoff::eval::population::{self, METRICS, OperatorRow, PopulationReport};
use handoff::eval::verdict::{OnTarget, Verdict};
use handoff::params::Preset;
use handoff::sim::operator::{OperatorAction, ReleaseShape};
use handoff::sim::population::{DEFAULT_POPULATION_JSON, OperatorPopulation, OperatorSample};
use handoff::sim::scenario::{RunSetup, Scenario};

mod support;

use support::handoff;

/// The shipped population with one field of its JSON replaced.
fn population_with(path: &[&str], value: serde_json::Value) -> String {
    let mut json: serde_json::Value = serde_json::from_str(DEFAULT_POPULATION_JSON).unwrap();
    let mut node = &mut json;
    for key in path {
        node = &mut node[*key];
    }
    *node = value;
    json.to_string()
}

#[test]
fn the_shipped_population_loads_and_holds_the_shipped_operator() {
    let population = OperatorPopulation::default_population();
    assert_eq!(population.name, "default");
    assert!(!population.sources.is_empty(), "the ranges name their sources");
    let again = OperatorPopulation::from_json(&population.to_json(), "written").unwrap();
    assert_eq!(again, population, "what it writes it reads back");
    // The scripted operator of the shipped scenarios is one of the population's operators.
    let script = Scenario::shipped("exp2.json").unwrap().operator;
    let inside = |d: &handoff::sim::population::Distribution, v: f64| match *d {
        handoff::sim::population::Distribution::Fixed { value } => v == value,
        handoff::sim::population::Distribution::Uniform { min, max }
        | handoff::sim::population::Distribution::LogUniform { min, max } => (min..=max).contains(&v),
    };
    assert!(inside(&population.reaction_delay_s, script.reaction_delay_s));
    assert!(inside(&population.release_time_s, script.release_time_s));
    assert!(inside(
        &population.hand_stiffness_n_per_m,
        script.hand_stiffness_n_per_m
    ));
    assert!(population.release_shapes.contains(&script.release_shape));
}

#[test]
fn a_bad_population_is_refused_naming_the_field() {
    use serde_json::json;
    let cases = [
        (
            population_with(&["reaction_delay_s", "max"], json!(2.0)),
            "reaction_delay_s.max",
        ),
        (
            population_with(&["release_time_s", "min"], json!(0.6)),
            "release_time_s.min",
        ),
        (
            population_with(
                &["hand_stiffness_n_per_m"],
                json!({"distribution": "log_uniform", "min": -1.0, "max": 10.0}),
            ),
            "hand_stiffness_n_per_m.min",
        ),
        (population_with(&["release_shapes"], json!([])), "release_shapes"),
        (
            population_with(&["release_shapes"], json!(["sudden"])),
            "release_shapes",
        ),
        (population_with(&["hand_mass_kg"], json!(0.0)), "hand_mass_kg"),
        (
            population_with(&["release_drift_m", "z", "max"], json!(0.5)),
            "release_drift_m.z.max",
        ),
        (
            population_with(&["press_force_n"], json!({"distribution": "uniform", "min": 10.0})),
            "press_force_n",
        ),
        (
            population_with(&["hand_stifness_n_per_m"], json!(1.0)),
            "hand_stifness_n_per_m",
        ),
        (population_with(&["format_version"], json!(2)), "format_version 2"),
    ];
    for (text, field) in cases {
        let message = OperatorPopulation::from_json(&text, "people.json")
            .expect_err(field)
            .to_string();
        assert!(
            message.contains("people.json") && message.contains(field),
            "{field}: {message}"
        );
    }
}

#[test]
fn a_sampled_operator_puts_its_habits_into_the_script() {
    let population = OperatorPopulation::default_population();
    let operator = population.operator(3, 5);
    let mut scenario = Scenario::shipped("exp2.json").unwrap();
    operator.apply(&mut scenario).unwrap();
    let script = &scenario.operator;
    assert_eq!(script.reaction_delay_s, operator.reaction_delay_s);
    assert_eq!(script.release_time_s, operator.release_time_s);
    assert_eq!(script.release_shape, operator.release_shape);
    assert_eq!(script.release_drift_m, operator.release_drift_m);
    assert_eq!(script.hand_damping_ns_per_m, operator.hand_damping_ns_per_m);
    let presses: Vec<f64> = script
        .actions
        .iter()
        .filter_map(|a| match a {
            OperatorAction::Press { force_n, .. } => Some(*force_n),
            _ => None,
        })
        .collect();
    assert_eq!(presses.len(), 1);
    assert!(
        (presses[0] - operator.press_force_n).abs() < 1e-12,
        "exp2's one press is the operator's: {presses:?}"
    );
    // ζ = b / (2 √(k m)) is inside the population's range.
    let zeta =
        operator.hand_damping_ns_per_m / (2.0 * (operator.hand_stiffness_n_per_m * population.hand_mass_kg).sqrt());
    assert!((0.2 - 1e-12..=0.7 + 1e-12).contains(&zeta), "ζ = {zeta}");
}

#[test]
fn a_press_beyond_what_the_arm_can_apply_is_refused_naming_the_operator() {
    let mut operator = OperatorPopulation::default_population().operator(1, 0);
    operator.press_force_n = 500.0;
    let mut scenario = Scenario::shipped("exp2.json").unwrap();
    let message = operator.apply(&mut scenario).unwrap_err().to_string();
    assert!(
        message.contains("operator #0") && message.contains("force_n"),
        "{message}"
    );
}

/// A first switch whose force drop and settling time are given, every other figure zero.
fn metrics(source: SignalSource, drop_n: f64, settling_s: Option<f64>) -> TransitionMetrics {
    TransitionMetrics {
        source,
        switch_time_s: 7.0,
        window_s: 5.0,
        position_overshoot_mm: 0.0,
        position_oscillation_count: 0,
        position_reversal_mm: 0.0,
        energy_generated_j: Some(0.0),
        environment_energy_generated_j: 0.0,
        actuator_energy_generated_j: 0.0,
        command_speed_at_switch_m_per_s: 0.0,
        ready_at_switch: true,
        contact_force_at_switch_n: Some(55.0),
        desired_force_n: Some(55.0),
        force_drop_n: Some(drop_n),
        force_overshoot_n: Some(0.0),
        settled_force_n: Some(55.0),
        settling_time_s: settling_s,
        steady_state_error_n: Some(0.0),
        steady_state_error_pct: Some(0.0),
        oscillation_count: Some(0),
        min_contact_force_n: Some(55.0 - drop_n),
    }
}

fn row(index: usize, drop_estimate_n: f64, drop_truth_n: f64, settling_s: Option<f64>) -> OperatorRow {
    let mut operator: OperatorSample = OperatorPopulation::default_population().operator(1, index);
    operator.release_shape = ReleaseShape::Linear;
    OperatorRow {
        operator,
        controller: ControllerKind::Proposed,
        verdict: Verdict {
            stable: true,
            judged_on: SignalSource::Truth,
            reasons: Vec::new(),
            on_target: OnTarget::OnTarget,
            targets: Vec::new(),
            oscillations: Vec::new(),
            tares: Vec::new(),
            payload_beyond_lift: None,
        },
        fault: None,
        metrics: Some(metrics(SignalSource::Truth, drop_truth_n, settling_s)),
        metrics_estimated: Some(metrics(SignalSource::Estimate, drop_estimate_n, settling_s)),
        unavoidable_release_drop_n: None,
    }
}

#[test]
fn percentiles_are_nearest_rank_over_a_hand_computed_population() {
    // Seven operators, drops on the estimate 3, 9, 1, 7, 5, 11, 2 N: sorted 1 2 3 5 7 9 11.
    // Nearest rank: p50 is rank ⌈3.5⌉ = 4 → 5 N; p95 is rank ⌈6.65⌉ = 7 → 11 N, operator #5.
    // On the truth 0.5 N less each, but operator #1 at 20 N: p95 = 20 N (rank 7), operator #1.
    let estimate = [3.0, 9.0, 1.0, 7.0, 5.0, 11.0, 2.0];
    let truth = [2.5, 20.0, 0.5, 6.5, 4.5, 10.5, 1.5];
    // Operators #2 and #6 never settle inside the window.
    let settling = [Some(1.0), Some(2.0), None, Some(0.5), Some(3.0), Some(0.25), None];
    let rows: Vec<OperatorRow> = (0..7).map(|i| row(i, estimate[i], truth[i], settling[i])).collect();
    let report = PopulationReport::of(ControllerKind::Proposed, &rows);
    let drop_estimate = report.get("force_drop", SignalSource::Estimate).unwrap();
    assert_eq!((drop_estimate.p50, drop_estimate.p95), (Some(5.0), Some(11.0)));
    assert_eq!(
        drop_estimate.worst.as_ref().map(|w| (w.operator, w.value)),
        Some((5, 11.0))
    );
    assert_eq!((drop_estimate.operators, drop_estimate.missing), (7, 0));
    let drop_truth = report.get("force_drop", SignalSource::Truth).unwrap();
    assert_eq!((drop_truth.p50, drop_truth.p95), (Some(4.5), Some(20.0)));
    assert_eq!(drop_truth.worst.as_ref().map(|w| w.operator), Some(1));
    // Settling over the five that settled, 0.25 0.5 1 2 3: p50 rank ⌈2.5⌉ = 3 → 1 s, p95 rank 5 → 3 s.
    let settling = report.get("settling_time", SignalSource::Estimate).unwrap();
    assert_eq!((settling.operators, settling.missing), (5, 2));
    assert_eq!((settling.p50, settling.p95), (Some(1.0), Some(3.0)));
    assert_eq!(settling.worst.as_ref().map(|w| w.operator), Some(4));
    assert_eq!(report.spreads.len(), METRICS.len() * 2, "every metric on both measures");
    assert_eq!(report.unstable, 0);
}

#[test]
fn a_tie_for_the_worst_names_the_first_operator() {
    let rows: Vec<OperatorRow> = [4.0, 6.0, 6.0, 1.0]
        .iter()
        .enumerate()
        .map(|(i, &d)| row(i, d, d, Some(1.0)))
        .collect();
    let spread = population::spread(&rows, &METRICS[0], SignalSource::Estimate);
    assert_eq!(spread.worst.map(|w| (w.operator, w.value)), Some((1, 6.0)));
}

#[test]
fn a_population_run_gives_each_operator_its_own_run_in_order() {
    let setup = RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped("exp2.json").unwrap(),
    };
    let operators = OperatorPopulation::default_population().operators(11, 0..4);
    let rows = population::run_population(&setup, ControllerKind::Proposed, &operators).unwrap();
    let indices: Vec<usize> = rows.iter().map(|r| r.operator.index).collect();
    assert_eq!(indices, [0, 1, 2, 3]);
    // Run alone, operator #2 gives the same row: the parallel runs share nothing.
    let alone = population::run_operator(&setup, ControllerKind::Proposed, &operators[2]).unwrap();
    assert_eq!(alone, rows[2]);
    assert!(
        rows.iter()
            .all(|r| r.metrics_estimated.is_some() && r.metrics.is_some())
    );
}

#[test]
fn merged_shards_equal_the_unsharded_sweep_row_for_row() {
    let study = [
        "sweep",
        "--scenario",
        "exp2",
        "--set",
        "duration_s=9",
        "--controller",
        "proposed",
        "--controller",
        "vac",
        "--operators",
        "default",
        "--samples",
        "2",
        "--seed",
        "5",
        "--grid",
        "plant.platform.stiffness_n_per_m=5e4,2e5",
    ];
    let (code, whole, stderr) = handoff(&[&study[..], &["--json"]].concat());
    assert_eq!(code, 0, "{stderr}");
    let whole: serde_json::Value = serde_json::from_str(&whole).unwrap();
    assert_eq!(
        whole.as_array().unwrap().len(),
        2 * 2 * 2,
        "points × controllers × operators"
    );
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for k in [3, 1, 2] {
        let (code, shard, stderr) = handoff(&[&study[..], &["--shard", &format!("{k}/3")]].concat());
        assert_eq!(code, 0, "{stderr}");
        let path = dir.path().join(format!("shard-{k}.json"));
        std::fs::write(&path, shard).unwrap();
        files.push(path.to_str().unwrap().to_string());
    }
    let merge: Vec<&str> = std::iter::once("merge-shards")
        .chain(files.iter().map(String::as_str))
        .collect();
    let (code, merged, stderr) = handoff(&merge);
    assert_eq!(code, 0, "{stderr}");
    let merged: serde_json::Value = serde_json::from_str(&merged).unwrap();
    assert_eq!(merged, whole);
    // A shard left out is named.
    let (code, _, stderr) = handoff(&merge[..3]);
    assert_ne!(code, 0);
    assert!(stderr.contains("shard") && stderr.contains("missing"), "{stderr}");
}

#[test]
fn table_one_keeps_its_shipped_operator_fields_and_its_population_column_covers_every_experiment() {
    let rows = handoff::eval::experiments::table1(&Preset::paper(), None).unwrap();
    let json = serde_json::to_value(&rows).unwrap();
    for row in json.as_array().unwrap() {
        for field in [
            "experiment",
            "what",
            "paper_proposed",
            "paper_baseline",
            "proposed",
            "extended",
            "baseline",
            "proposed_paper_timing",
            "baseline_paper_timing",
        ] {
            assert!(row.get(field).is_some(), "{field} in {}", row["experiment"]);
        }
    }
    let operators = OperatorPopulation::default_population().operators(2, 0..2);
    let columns = population::table1_population(&Preset::paper(), None, &operators).unwrap();
    assert_eq!(columns.len(), rows.len(), "one column per experiment");
    for (row, column) in rows.iter().zip(&columns) {
        assert_eq!(column.proposed.operators, 2);
        assert_eq!(column.baseline.controller, row.baseline.controller);
        assert!(column.extended.is_none());
    }
}

#[test]
fn a_bad_shard_a_missing_population_and_a_trace_of_many_operators_are_refused_before_any_run() {
    let (code, _, stderr) = handoff(&[
        "sweep",
        "--scenario",
        "exp2",
        "--operators",
        "default",
        "--shard",
        "4/3",
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("4/3"), "{stderr}");
    let (code, _, stderr) = handoff(&["run", "--scenario", "exp2", "--operators", "no/such/people.json"]);
    assert_ne!(code, 0);
    assert!(stderr.contains("no/such/people.json"), "{stderr}");
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("trace.csv");
    let (code, _, stderr) = handoff(&[
        "run",
        "--scenario",
        "exp2",
        "--operators",
        "default",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(stderr.contains("--csv"), "{stderr}");
    assert!(!csv.exists(), "no trace written");
}
