//! `identify` on logs Handoff did not make: an independent simulator written here
//! (`identify_foreign/gantry.rs`: tanh-regularised Coulomb friction instead of LuGre, its own
//! admittance controller and excitation, its own encoder, noise and sensor filter), with masses
//! and friction ±50 % from the base scenario's. Each value comes out within 5 %, or the fit
//! flags itself; a model that lacks a friction term is flagged.
//!
//! Print the figures with `cargo test --test identify_foreign -- --nocapture`.

#[path = "identify_foreign/gantry.rs"]
mod gantry;
mod support;

use gantry::{AxisTruth, Machine};
use handoff::fit::identify::{self, FitOptions, Identification, Trace};
use handoff::sim::scenario::Scenario;

fn base() -> Scenario {
    Scenario::shipped("excitation.json").unwrap()
}

/// Every value ±50 % from the base (25/10/5 kg, 30 N·s/m, 8/5/4 N).
fn far_machine(filter_cutoff_hz: f64, duration_s: f64) -> Machine {
    Machine {
        axes: [
            AxisTruth {
                mass_kg: 37.5,
                viscous_ns_per_m: 15.0,
                coulomb_n: 12.0,
            },
            AxisTruth {
                mass_kg: 5.0,
                viscous_ns_per_m: 45.0,
                coulomb_n: 2.5,
            },
            AxisTruth {
                mass_kg: 7.5,
                viscous_ns_per_m: 45.0,
                coulomb_n: 6.0,
            },
        ],
        filter_cutoff_hz,
        noise_std_n: 0.05,
        actuation_delay_samples: 1,
        coulomb_regularisation_m_per_s: 2e-3,
        duration_s,
        seed: 7,
    }
}

fn trace_of(machine: &Machine) -> Trace {
    let rows = gantry::record(machine, &base().plant);
    Trace::from_csv(&gantry::handoff_csv(&rows), "independent.csv").unwrap()
}

/// The CI's fits: a few global starts per axis (the CLI's default is 48).
fn quick_options() -> FitOptions {
    FitOptions {
        global_starts: 4,
        ..FitOptions::default()
    }
}

fn fit_with(base: &Scenario, trace: &Trace, keys: &[&str], options: &FitOptions) -> Identification {
    let mut options = *options;
    let mut params = Vec::new();
    for key in keys {
        match identify::delay::parse_delay_fit(key) {
            Some(delays) => options.delay_scan = Some(delays.unwrap()),
            None => params.extend(identify::parse_fit(key, &base.plant).unwrap()),
        }
    }
    identify::identify(base, trace, &params, &options).unwrap()
}

const MASS_AND_FRICTION: [&str; 3] = [
    "moving_mass_kg",
    "viscous_friction_ns_per_m=0..200",
    "coulomb_friction_n=0..40",
];

/// The truth of a fitted key, `None` for a key the machine has no value for.
fn truth_of(machine: &Machine, key: &str) -> Option<f64> {
    let key = key.strip_prefix("plant.")?;
    match key {
        "sensor.filter_cutoff_hz" => return Some(machine.filter_cutoff_hz),
        "actuation_delay_samples" => return Some(machine.actuation_delay_samples as f64),
        _ => {}
    }
    let (field, axis) = key.rsplit_once('.')?;
    let truth = machine.axes[handoff::common::axes::axis_index(axis)?];
    match field {
        "moving_mass_kg" => Some(truth.mass_kg),
        "viscous_friction_ns_per_m" => Some(truth.viscous_ns_per_m),
        "coulomb_friction_n" => Some(truth.coulomb_n),
        _ => None,
    }
}

/// Prints every value beside its truth, the residuals beside their floors, the correlations and
/// the verdict; returns the keys more than 5 % off.
fn report(label: &str, machine: &Machine, result: &Identification) -> Vec<String> {
    let mut off = Vec::new();
    for v in &result.values {
        let truth = truth_of(machine, &v.key);
        let error = truth.map(|t| (v.fitted - t) / t);
        println!(
            "{label}: {:<38} fitted {:>9.4} ± {:<9} truth {:>7}  error {}",
            v.key,
            v.fitted,
            v.uncertainty.map_or("–".into(), |u| format!("{u:.2e}")),
            truth.map_or("–".into(), |t| t.to_string()),
            error.map_or("–".into(), |e| format!("{:+.2} %", 100.0 * e)),
        );
        if error.is_some_and(|e| e.abs() > 0.05) {
            off.push(v.key.clone());
        }
    }
    for r in result.residuals.iter().filter(|r| r.fitted) {
        println!(
            "{label}: residual {}: {:.3e} m before, {:.3e} m after, floor {:.3e} m ({:.2}×)",
            r.axis,
            r.rms_before_m,
            r.rms_after_m,
            r.floor_m,
            r.rms_after_m / r.floor_m
        );
    }
    for c in &result.correlations {
        println!("{label}: correlation {:+.4} {} ~ {}", c.coefficient, c.first, c.second);
    }
    for w in &result.verdict.warnings {
        println!("{label}: WARNING {w}");
    }
    off
}

/// Whether a warning of the verdict concerns `key`: names it, or the residual of its axis (of
/// any axis for a scalar, which is fitted on all of them).
fn flagged(result: &Identification, key: &str) -> bool {
    let axis = key
        .rsplit_once('.')
        .map(|(_, a)| a)
        .filter(|a| ["x", "y", "z"].contains(a));
    result
        .verdict
        .warnings
        .iter()
        .any(|w| w.contains(key) || axis.map_or(w.starts_with("axis "), |a| w.starts_with(&format!("axis {a}:"))))
}

/// Each value within 5 %, or flagged by the fit itself.
fn assert_recovered_or_flagged(label: &str, machine: &Machine, result: &Identification) {
    let off = report(label, machine, result);
    let unflagged: Vec<&String> = off.iter().filter(|k| !flagged(result, k)).collect();
    assert!(
        unflagged.is_empty(),
        "{label}: more than 5 % off and not flagged: {unflagged:?}"
    );
}

/// The base scenario with the sensor the user says the machine has.
fn base_with_sensor(cutoff_hz: f64) -> Scenario {
    let mut base = base();
    base.plant.sensor.filter_cutoff_hz = cutoff_hz;
    base
}

/// The CI version, on Y (the axis an unmodelled 20 Hz sensor biased most, from the lightest
/// mass): mass, viscous and Coulomb friction ±50 % from the base (10 → 5 kg, 30 → 45 N·s/m, 5 →
/// 2.5 N), a 20 Hz F/T sensor given in the base scenario (as a user who knows their sensor
/// would), 5 s of the independent simulator's excitation (five segments, the fewest the
/// jackknife takes), a few global starts.
#[test]
fn a_far_y_axis_through_a_20_hz_sensor_is_recovered_within_5_percent_or_flagged() {
    let machine = far_machine(20.0, 5.0);
    let keys = [
        "moving_mass_kg.y",
        "viscous_friction_ns_per_m.y=0..200",
        "coulomb_friction_n.y=0..40",
    ];
    let result = fit_with(&base_with_sensor(20.0), &trace_of(&machine), &keys, &quick_options());
    assert_eq!(result.values.len(), 3);
    assert_recovered_or_flagged("20 Hz given, 5 s, Y", &machine, &result);
    let mass = &result.values[0];
    assert!((mass.fitted - 5.0).abs() < 0.05 * 5.0, "{mass:?}");
    // The uncertainty covers the real error (the Gauss–Newton σ alone was 10 to 30 times
    // smaller here): each value within 3σ of its truth.
    for v in &result.values {
        let (truth, sigma) = (truth_of(&machine, &v.key).unwrap(), v.uncertainty.unwrap());
        assert!(
            (v.fitted - truth).abs() < 3.0 * sigma,
            "{}: {} ± {sigma} vs {truth}",
            v.key,
            v.fitted
        );
    }
}

/// A model without Coulomb friction (the base's set to 0 and not fitted) cannot explain a
/// machine that has it: the residual of X stays far above its floor and the fit says so (exit
/// status 3 in the CLI), though mass and viscous friction were free to absorb what they could.
#[test]
fn a_model_missing_its_coulomb_friction_is_flagged_not_reported_as_a_good_fit() {
    let machine = far_machine(500.0, 2.0);
    let mut base = base_with_sensor(500.0);
    base.plant.coulomb_friction_n = handoff::common::axes::Axes::zeros();
    base.plant.static_friction_n = base.plant.coulomb_friction_n;
    let keys = ["moving_mass_kg.x", "viscous_friction_ns_per_m.x=0..200"];
    let result = fit_with(&base, &trace_of(&machine), &keys, &quick_options());
    report("no Coulomb term", &machine, &result);
    assert!(!result.verdict.trustworthy);
    let residual = &result.residuals[0];
    assert!(
        residual.rms_after_m > identify::verdict::RESIDUAL_FLOOR_FACTOR * residual.floor_m,
        "{residual:?}"
    );
    assert!(flagged(&result, "plant.moving_mass_kg.x"), "{:?}", result.verdict);
}

/// The full versions, over 10 s (`cargo test --release --test identify_foreign -- --ignored
/// --nocapture` prints the table of docs/identify-tune.md): the CLI's 48 global starts; each
/// value within 5 % or flagged.
fn full_case(label: &str, machine: &Machine, base: &Scenario, keys: &[&str]) -> Identification {
    let started = std::time::Instant::now();
    let result = fit_with(base, &trace_of(machine), keys, &FitOptions::default());
    println!(
        "{label}: {:.1} s, {} replays",
        started.elapsed().as_secs_f64(),
        result.cost_evaluations
    );
    assert_recovered_or_flagged(label, machine, &result);
    result
}

#[test]
#[ignore = "tens of seconds in a release build"]
fn full_a_fast_sensor() {
    let machine = far_machine(500.0, 10.0);
    full_case("fast sensor", &machine, &base_with_sensor(500.0), &MASS_AND_FRICTION);
}

/// The same with a Coulomb friction 20 times sharper (tanh over 0.1 mm/s, nearly LuGre's sliding
/// level): what is left of the fast-sensor errors is the friction law's.
#[test]
#[ignore = "tens of seconds in a release build"]
fn full_a_fast_sensor_sharp_coulomb() {
    let mut machine = far_machine(500.0, 10.0);
    machine.coulomb_regularisation_m_per_s = 1e-4;
    full_case(
        "fast, sharp Coulomb",
        &machine,
        &base_with_sensor(500.0),
        &MASS_AND_FRICTION,
    );
}

#[test]
#[ignore = "tens of seconds in a release build"]
fn full_a_20_hz_sensor_given() {
    let machine = far_machine(20.0, 10.0);
    full_case("20 Hz given", &machine, &base_with_sensor(20.0), &MASS_AND_FRICTION);
}

#[test]
#[ignore = "tens of seconds in a release build"]
fn full_a_20_hz_sensor_fitted() {
    let machine = far_machine(20.0, 10.0);
    let mut keys = MASS_AND_FRICTION.to_vec();
    keys.push("sensor.filter_cutoff_hz=5..500");
    full_case("20 Hz fitted", &machine, &base_with_sensor(200.0), &keys);
}

#[test]
#[ignore = "tens of seconds in a release build"]
fn full_a_20_hz_sensor_not_modelled_is_flagged() {
    let machine = far_machine(20.0, 10.0);
    let result = full_case(
        "20 Hz not modelled",
        &machine,
        &base_with_sensor(200.0),
        &MASS_AND_FRICTION,
    );
    assert!(
        result
            .residuals
            .iter()
            .all(|r| r.rms_after_m > identify::verdict::RESIDUAL_FLOOR_FACTOR * r.floor_m)
    );
}

#[test]
#[ignore = "tens of seconds in a release build"]
fn full_an_actuation_delay_of_two_samples_is_found_by_the_scan() {
    let mut machine = far_machine(500.0, 10.0);
    machine.actuation_delay_samples = 2;
    let mut keys = MASS_AND_FRICTION.to_vec();
    keys.push("actuation_delay_samples=0..3");
    let result = full_case("delay 2", &machine, &base_with_sensor(500.0), &keys);
    for t in &result.delay_scan {
        println!("delay 2: scan {} samples: {:.2}", t.delay_samples, t.residual_in_floors);
    }
    assert_eq!(result.fitted_plant.actuation_delay_samples, 2);
}

#[test]
#[ignore = "tens of seconds in a release build"]
fn full_no_coulomb_term() {
    let machine = far_machine(500.0, 10.0);
    let mut base = base_with_sensor(500.0);
    base.plant.coulomb_friction_n = handoff::common::axes::Axes::zeros();
    base.plant.static_friction_n = base.plant.coulomb_friction_n;
    let result = full_case(
        "no Coulomb term",
        &machine,
        &base,
        &["moving_mass_kg", "viscous_friction_ns_per_m=0..200"],
    );
    assert!(!result.verdict.trustworthy);
}

/// A log another tool wrote (a BOM, semicolons, ms, mm, mN·m, two axes counted the other way,
/// its own names) reads, through `--columns`, as the same trace as Handoff's own CSV of it.
#[test]
fn a_foreign_log_read_through_a_column_map_is_the_same_trace_as_handoffs_own_csv() {
    use handoff::fit::identify::columns::ColumnMap;
    let rows = gantry::record(&far_machine(500.0, 0.5), &base().plant);
    let own = Trace::from_csv(&gantry::handoff_csv(&rows), "own.csv").unwrap();
    let map = ColumnMap::parse(gantry::FOREIGN_COLUMNS).unwrap();
    let foreign = Trace::from_csv_with(&gantry::foreign_csv(&rows), "foreign.csv", &map).unwrap();
    assert_eq!(foreign.len(), own.len());
    let close = |a: &[handoff::common::axes::Axes], b: &[handoff::common::axes::Axes]| {
        a.iter()
            .zip(b)
            .all(|(p, q)| (p - q).abs().max() <= 1e-12 * (1.0 + q.abs().max()))
    };
    assert!(
        foreign
            .time_s
            .iter()
            .zip(&own.time_s)
            .all(|(a, b)| (a - b).abs() < 1e-12)
    );
    assert!(close(&foreign.position_m, &own.position_m));
    assert!(close(&foreign.torque_nm, &own.torque_nm));
    assert!(close(&foreign.human_force_n, &own.human_force_n));
}

/// A log without what the fit needs is refused, the missing column named: without the map,
/// Handoff's own name; with a map, the mapped one.
#[test]
fn a_log_lacking_a_channel_is_refused_naming_the_column() {
    use handoff::fit::identify::columns::ColumnMap;
    let rows = gantry::record(&far_machine(500.0, 0.5), &base().plant);
    let own = gantry::handoff_csv(&rows).replace("F_h_raw_y [N]", "F_y [N]");
    let message = Trace::from_csv(&own, "own.csv").unwrap_err().to_string();
    assert!(
        message.contains("own.csv") && message.contains("`F_h_raw_y`") && message.contains("F/T"),
        "{message}"
    );
    let map = ColumnMap::parse(&gantry::FOREIGN_COLUMNS.replace("fy", "force_y")).unwrap();
    let message = Trace::from_csv_with(&gantry::foreign_csv(&rows), "foreign.csv", &map)
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("`force_y`") && message.contains("F_h_raw.y") && message.contains("--columns"),
        "{message}"
    );
}

/// The CLI on a foreign log (read through `--columns`) with a model that lacks Coulomb friction:
/// exit status 3, the warning in the text and in the JSON's verdict.
#[test]
fn the_cli_exits_3_with_the_warning_in_text_and_json_when_the_model_lacks_a_term() {
    let dir = tempfile::tempdir().unwrap();
    let rows = gantry::record(&far_machine(500.0, 2.0), &base().plant);
    let log = dir.path().join("theirs.csv");
    std::fs::write(&log, gantry::foreign_csv(&rows)).unwrap();
    let mut scenario = base_with_sensor(500.0);
    scenario.plant.coulomb_friction_n = handoff::common::axes::Axes::zeros();
    scenario.plant.static_friction_n = scenario.plant.coulomb_friction_n;
    let scenario_path = dir.path().join("no-coulomb.json");
    std::fs::write(&scenario_path, scenario.to_json()).unwrap();
    let args = |json: bool| {
        let mut args = vec![
            "identify".to_string(),
            "--csv".into(),
            log.display().to_string(),
            "--columns".into(),
            gantry::FOREIGN_COLUMNS.into(),
            "--scenario".into(),
            scenario_path.display().to_string(),
            "--fit".into(),
            "moving_mass_kg.x".into(),
            "--fit".into(),
            "viscous_friction_ns_per_m.x=0..200".into(),
            "--global-starts".into(),
            "2".into(),
        ];
        if json {
            args.push("--json".into());
        }
        args
    };
    let text_args = args(false);
    let (code, stdout, stderr) = support::handoff(&text_args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 3, "{stdout}{stderr}");
    assert!(stdout.contains("WARNING: axis x: the residual"), "{stdout}");
    let json_args = args(true);
    let (code, stdout, stderr) = support::handoff(&json_args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 3, "{stdout}{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let verdict = &report["verdict"];
    assert_eq!(verdict["trustworthy"], false, "{report}");
    assert!(
        verdict["warnings"][0]
            .as_str()
            .unwrap()
            .starts_with("axis x: the residual"),
        "{report}"
    );
    assert!(report["residuals"][0]["floor_m"].as_f64().unwrap() > 0.0, "{report}");
}
