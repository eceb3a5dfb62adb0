//! `identify` recovers a plant it was not told: a trace is recorded on a gantry whose masses,
//! viscous and Coulomb friction differ from the base scenario's (sensor noise on), written and
//! read back as `run --csv` CSV, and the fit from the base scenario finds each value within 5 %:
//! in process, and over the UDP link against the `gantry-sim` stand-in.
//!
//! Print the fitted values with `cargo test --test identify -- --nocapture` (the short tests)
//! and `cargo test --test identify -- --ignored --nocapture` (the full ones).

use std::net::{SocketAddr, UdpSocket};
use std::thread;

use handoff::common::axes::Axes;
use handoff::control::ControllerKind;
use handoff::eval::experiments;
use handoff::eval::record::Record;
use handoff::fit::identify::{self, FitOptions, Identification, Trace};
use handoff::host::safety::SafetyLimits;
use handoff::link::stand_in::{self, GantrySimOptions};
use handoff::link::udp::UdpLinkConfig;
use handoff::params::Preset;
use handoff::sim::scenario::{RunSetup, Scenario};

fn base() -> Scenario {
    Scenario::shipped("excitation.json").unwrap()
}

/// The machine the trace comes from: every fitted value moved 15-30 % away from the base.
fn true_machine() -> Scenario {
    let mut s = base();
    s.plant.moving_mass_kg = Axes::new(30.0, 8.5, 6.0);
    s.plant.viscous_friction_ns_per_m = Axes::new(40.0, 22.0, 36.0);
    s.plant.coulomb_friction_n = Axes::new(10.0, 4.0, 5.0);
    s.plant.static_friction_n = s.plant.coulomb_friction_n;
    assert!(s.plant.sensor.noise_std_n > 0.0, "the sensor noise is on");
    s.validate("true machine").unwrap();
    s
}

const FITTED: [&str; 3] = ["moving_mass_kg", "viscous_friction_ns_per_m", "coulomb_friction_n"];

/// Fits `keys` from the base; the CI's fits (one axis) take a few global starts, the full ones
/// the CLI's default.
fn fit_keys(trace: &Trace, keys: &[String], global_starts: usize) -> Identification {
    let base = base();
    let params: Vec<_> = keys
        .iter()
        .flat_map(|key| identify::parse_fit(key, &base.plant).unwrap())
        .collect();
    let options = FitOptions {
        global_starts,
        ..FitOptions::default()
    };
    identify::identify(&base, trace, &params, &options).unwrap()
}

const CI_GLOBAL_STARTS: usize = 6;

fn fit(trace: &Trace) -> Identification {
    fit_keys(trace, &FITTED.map(String::from), identify::DEFAULT_GLOBAL_STARTS)
}

/// The trace of the true machine's excitation, the first `duration_s` of it, in process and
/// through the CSV a user would record with `run --csv`.
fn record_in_process(machine: Scenario, duration_s: f64) -> (Record, Trace) {
    let mut scenario = machine;
    scenario.duration_s = duration_s;
    let setup = RunSetup {
        preset: Preset::paper(),
        scenario,
    };
    let outcome = experiments::run(&setup, ControllerKind::Proposed).unwrap();
    assert!(outcome.summary.verdict.stable, "{:?}", outcome.summary.verdict.reasons);
    let csv = outcome.record.to_csv(None);
    let trace = Trace::from_csv(&csv, "recorded.csv").unwrap();
    assert_eq!(trace.len(), outcome.record.samples.len());
    (outcome.record, trace)
}

fn check_recovered(label: &str, result: &Identification) {
    let truth = true_machine().plant;
    let expected = |key: &str| -> f64 {
        let (field, axis) = key.strip_prefix("plant.").unwrap().rsplit_once('.').unwrap();
        let a = handoff::common::axes::axis_index(axis).unwrap();
        match field {
            "moving_mass_kg" => truth.moving_mass_kg[a],
            "viscous_friction_ns_per_m" => truth.viscous_friction_ns_per_m[a],
            "coulomb_friction_n" => truth.coulomb_friction_n[a],
            other => panic!("{other}"),
        }
    };
    let mut failures = Vec::new();
    assert!(!result.values.is_empty());
    for v in &result.values {
        let want = expected(&v.key);
        let error = (v.fitted - want) / want;
        println!(
            "{label}: {:<40} base {:>7.3}  fitted {:>8.4} ± {:<10}  truth {:>7.3}  error {:+.2} %",
            v.key,
            v.initial,
            v.fitted,
            v.uncertainty.map_or("–".into(), |u| format!("{u:.2e}")),
            want,
            100.0 * error
        );
        if error.abs() > 0.05 {
            failures.push(format!("{} = {} vs {}", v.key, v.fitted, want));
        }
    }
    for r in &result.residuals {
        println!(
            "{label}: residual {}: {:.2e} m before, {:.2e} m after (logged std {:.2e} m)",
            r.axis, r.rms_before_m, r.rms_after_m, r.logged_std_m
        );
        let fitted_here = result.values.iter().any(|v| v.key.ends_with(&format!(".{}", r.axis)));
        if fitted_here {
            assert!(
                r.rms_after_m < r.rms_before_m,
                "the fit lowered the residual on {}",
                r.axis
            );
        }
    }
    assert!(failures.is_empty(), "{label}: not within 5 %: {failures:?}");
}

/// The replay is faithful: a noise-free log replayed with the machine's own values gives back
/// its positions to a fraction of a millimetre over 1 s segments, a hundred times closer than
/// the base plant. (Before, the first sample of every segment ran with the drives disabled: 1-2.5
/// mm, and the fit made up for the brake's kick with 5-11 % less viscous friction.) What is left
/// comes from the hand force within a sample, which a log sampled at 500 Hz does not hold (see
/// docs/identify-tune.md): about 5 mN, 0.1 % of the forces of the excitation.
#[test]
fn a_replay_with_the_true_values_reproduces_a_noise_free_log_to_a_fraction_of_a_millimetre() {
    let mut machine = true_machine();
    machine.plant.sensor.noise_std_n = 0.0;
    let (_, trace) = record_in_process(machine.clone(), 4.0);
    let rms = |plant: &handoff::sim::plant::PlantParams, axis: usize| {
        let replayed = identify::replay(plant, &trace, 1.0);
        (replayed
            .iter()
            .zip(&trace.position_m)
            .map(|(r, x)| (r[axis] - x[axis]).powi(2))
            .sum::<f64>()
            / trace.len() as f64)
            .sqrt()
    };
    for axis in 0..3 {
        let (truth, base) = (rms(&machine.plant, axis), rms(&base().plant, axis));
        println!("axis {axis}: replay − log {truth:.2e} m with the true values, {base:.2e} m with the base");
        assert!(truth < 5e-4, "axis {axis}: {truth} m");
        assert!(truth < base / 30.0, "axis {axis}: {truth} m vs {base} m");
    }
}

/// The CI version of the full test below: one axis (Z, whose 20 % light base mass leaves ~10 N
/// of gravity unbalanced in the replay), its mass, viscous and Coulomb friction, from the first
/// 6 s of the excitation, sensor noise on.
#[test]
fn identify_recovers_the_z_axis_from_six_seconds_of_excitation_within_5_percent() {
    let (_, trace) = record_in_process(true_machine(), 6.0);
    let keys = FITTED.map(|key| format!("{key}.z"));
    let result = fit_keys(&trace, &keys, CI_GLOBAL_STARTS);
    assert_eq!(result.values.len(), 3);
    check_recovered("6 s, Z", &result);
}

/// The optimiser keeps its bounds: with the truth (6 kg) above the box, the Z mass ends on the
/// upper bound, says so, and gets no σ (the curvature there does not describe the fit).
#[test]
fn a_value_whose_truth_lies_beyond_its_bounds_ends_on_the_bound_flagged_and_without_a_sigma() {
    let (_, trace) = record_in_process(true_machine(), 3.0);
    let result = fit_keys(&trace, &["moving_mass_kg.z=4..5.5".to_string()], CI_GLOBAL_STARTS);
    let mass = &result.values[0];
    println!("{mass:?}");
    assert!(mass.at_bound, "{mass:?}");
    assert!((mass.fitted - 5.5).abs() < 1e-6, "{}", mass.fitted);
    assert_eq!(mass.uncertainty, None);
    assert!(!result.verdict.trustworthy);
    assert!(
        result
            .verdict
            .warnings
            .iter()
            .any(|w| w.contains("plant.moving_mass_kg.z") && w.contains("bound")),
        "{:?}",
        result.verdict.warnings
    );
}

/// The full fit, every axis over the whole excitation (about 3 min in a debug build on a loaded
/// 2-core machine; `cargo test --test identify -- --ignored --nocapture`).
#[test]
#[ignore = "minutes in a debug build; the Z-axis test above is its short version"]
fn identify_recovers_masses_viscous_and_coulomb_friction_of_each_axis_within_5_percent() {
    let duration_s = true_machine().duration_s;
    let (_, trace) = record_in_process(true_machine(), duration_s);
    let result = fit(&trace);
    assert_eq!(result.values.len(), 9);
    check_recovered("in process", &result);
}

fn free_address() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap()
}

/// The full fit over the UDP link (minutes in a debug build:
/// `cargo test --test identify -- --ignored --nocapture`).
#[test]
#[ignore = "minutes in a debug build"]
fn identify_recovers_the_same_from_a_trace_recorded_over_the_udp_link() {
    let setup = RunSetup {
        preset: Preset::paper(),
        scenario: true_machine(),
    };
    let (machine, host) = (free_address(), free_address());
    let mut options = GantrySimOptions::new(machine, host, setup.scenario.clone(), 0.002);
    // Lock-step: the stand-in advances one sample per command, so a loaded test machine gives
    // the same physical run as an idle one.
    options.lockstep = true;
    options.speed = 20.0;
    options.wait_for_host_s = Some(10.0);
    options.linger_s = 1.5;
    let stand_in = thread::spawn(move || stand_in::serve(options).expect("the stand-in runs"));
    let mut link = UdpLinkConfig::new(machine, host, 0.002);
    link.watchdog_samples = 100;
    link.max_sequence_gap = 100;
    link.force_max_age_s = 0.2;
    link.startup_timeout_s = 5.0;
    let run = handoff::eval::link_run::run_scenario(&setup, ControllerKind::Proposed, link, SafetyLimits::default())
        .expect("the link connects");
    stand_in.join().unwrap();
    assert!(run.fault.is_none(), "{:?}", run.fault);
    let record: &Record = &run.outcome.record;
    assert!(
        record.samples.iter().all(|s| s.truth.is_none()),
        "the host sees no truth"
    );
    let trace = Trace::from_csv(&record.to_csv(None), "over-udp.csv").unwrap();
    let result = fit(&trace);
    assert_eq!(result.values.len(), 9);
    check_recovered("over UDP", &result);
}

/// The far machine on Handoff's own path (20/12/4 kg, 50/15/25 N·s/m, 12/3/6 N; the base
/// is 25/10/5, 30, 8/5/4) is recovered within 5 %, with the global stage and without, its residual
/// at its floor. (It used to end at X mass −13 %, Y viscous −52 %, residual 2.3 / 5.0 mm, from any
/// start: not a local minimum of the optimiser but the replay's, whose vertical axis, replayed
/// with the base's mass while X and Y were fitted, sank onto the platform, whose friction braked
/// X and Y. The fit now replays without it.) `cargo test --release --test identify -- --ignored
/// --nocapture`.
#[test]
#[ignore = "a minute in a release build"]
fn a_machine_far_from_the_base_is_recovered_within_5_percent_at_its_residual_floor() {
    let mut machine = base();
    machine.plant.moving_mass_kg = Axes::new(20.0, 12.0, 4.0);
    machine.plant.viscous_friction_ns_per_m = Axes::new(50.0, 15.0, 25.0);
    machine.plant.coulomb_friction_n = Axes::new(12.0, 3.0, 6.0);
    machine.plant.static_friction_n = machine.plant.coulomb_friction_n;
    let (_, trace) = record_in_process(machine.clone(), machine.duration_s);
    let base = base();
    let params: Vec<_> = [
        "moving_mass_kg",
        "viscous_friction_ns_per_m=0..200",
        "coulomb_friction_n=0..40",
    ]
    .iter()
    .flat_map(|key| identify::parse_fit(key, &base.plant).unwrap())
    .collect();
    let truth = [
        machine.plant.moving_mass_kg,
        machine.plant.viscous_friction_ns_per_m,
        machine.plant.coulomb_friction_n,
    ];
    let errors = |result: &Identification| -> Vec<f64> {
        result
            .values
            .iter()
            .enumerate()
            .map(|(i, v)| (v.fitted - truth[i / 3][i % 3]) / truth[i / 3][i % 3])
            .collect()
    };
    for starts in [0, identify::DEFAULT_GLOBAL_STARTS] {
        let options = FitOptions {
            global_starts: starts,
            ..FitOptions::default()
        };
        let started = std::time::Instant::now();
        let result = identify::identify(&base, &trace, &params, &options).unwrap();
        println!(
            "{starts} global starts: {:.1} s, {} replays",
            started.elapsed().as_secs_f64(),
            result.cost_evaluations
        );
        for (v, e) in result.values.iter().zip(errors(&result)) {
            println!(
                "  {:<38} {:>9.4} ± {:<9}  error {:+.2} %",
                v.key,
                v.fitted,
                v.uncertainty.map_or("–".into(), |u| format!("{u:.2e}")),
                100.0 * e
            );
        }
        for r in &result.residuals {
            println!(
                "  residual {}: {:.3e} m, floor {:.3e} m ({:.2}×)",
                r.axis,
                r.rms_after_m,
                r.floor_m,
                r.rms_after_m / r.floor_m
            );
        }
        for w in &result.verdict.warnings {
            println!("  WARNING {w}");
        }
        let worst = errors(&result).iter().fold(0.0_f64, |m, e| m.max(e.abs()));
        assert!(worst < 0.05, "{starts} starts: worst error {:.2} %", 100.0 * worst);
        assert!(result.verdict.trustworthy, "{:?}", result.verdict);
    }
}
