//! An unknown payload does not fool the force: a tare while the tool moves in free space in AgM
//! (up and down, so that the friction the observer does not know cancels) removes the payload's
//! weight from F̂_en, so AutM regulates the true contact force and not the contact force plus the
//! payload's weight.

use std::path::Path;

use handoff::common::axes::AxisName;
use handoff::control::ControllerKind;
use handoff::control::{TARE_MIN_SPEED_M_PER_S, TareFailure};
use handoff::eval::experiments;
use handoff::eval::verdict;
use handoff::params::Preset;
use handoff::sim::operator::OperatorAction;
use handoff::sim::scenario::{RunSetup, Scenario};

fn preset(name: &str) -> Preset {
    Preset::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("presets").join(name)).unwrap()
}

/// The tare procedure added to a shipped scenario before its approach in free space: the
/// operator presses Tare and lifts the tool by a centimetre, slowly (under the tare's 0.3 m/s²)
/// and as hard as it takes (a heavier tool is pulled harder until it comes up); the approach that
/// follows in the script is the downward half.
fn tare_procedure(file: &str) -> [OperatorAction; 2] {
    let (at_s, duration_s) = match file {
        // The approach starts at 0.5 s from z = 0.08 m.
        "exp2.json" => (0.05, 0.45),
        // The approach starts at 3.0 s from z = 0.1 m (after the X/Y move).
        "exp3.json" => (2.5, 0.45),
        _ => unreachable!("{file}"),
    };
    [
        OperatorAction::Tare { at_s },
        OperatorAction::Lift {
            at_s,
            axis: AxisName::Z,
            by_m: 0.01,
            duration_s,
        },
    ]
}

fn with_payload(preset: Preset, file: &str, payload_kg: f64, tare: bool) -> RunSetup {
    let mut setup = RunSetup {
        preset,
        scenario: Scenario::shipped(file).unwrap(),
    };
    setup.set(&format!("plant.payload_kg={payload_kg}")).unwrap();
    if tare {
        let actions = &mut setup.scenario.operator.actions;
        actions.extend(tare_procedure(file));
        actions.sort_by(|a, b| a.at_s().total_cmp(&b.at_s()));
    }
    setup
}

/// (true steady-state error %, estimated payload kg) of the first switch to AutM.
fn outcome(setup: &RunSetup) -> (f64, f64) {
    let outcome = experiments::run(setup, ControllerKind::Proposed).unwrap();
    let s = &outcome.summary;
    assert!(s.verdict.stable, "{:?}", s.verdict.reasons);
    let error = s
        .first()
        .and_then(|m| m.steady_state_error_pct)
        .expect("a contact metric");
    let last = outcome.record.samples.last().unwrap();
    (error, last.controller.payload_estimate_kg)
}

/// The targets: with 0-3 kg on the tool that the controller does not know, a tare while
/// moving finds the payload within 10 % (0.1 kg at 0 kg), and Exp2 and Exp3 end within 5 % of the
/// target on the true force, with the extended preset. The paper's preset is printed beside it
/// (its handover bump leaves the carriage stuck wherever static friction catches it).
#[test]
fn a_tare_while_moving_finds_the_payload_within_10_percent_and_the_true_force_ends_within_5_percent() {
    for file in ["exp2.json", "exp3.json"] {
        for payload_kg in [0.0, 1.0, 2.0, 3.0] {
            let (error, estimate) = outcome(&with_payload(preset("extended.json"), file, payload_kg, true));
            let (paper_error, paper_estimate) = outcome(&with_payload(preset("paper.json"), file, payload_kg, true));
            println!(
                "{file} {payload_kg} kg: payload estimate {estimate:.3} kg, true ss error {error:.2} % (extended); \
                 {paper_estimate:.3} kg, {paper_error:.2} % (paper)"
            );
            let tolerance_kg = (0.1 * payload_kg).max(0.1);
            for found in [estimate, paper_estimate] {
                assert!(
                    (found - payload_kg).abs() <= tolerance_kg,
                    "{file}: estimated {found:.3} kg for {payload_kg} kg"
                );
            }
            assert!(error <= 5.0, "{file} {payload_kg} kg: true ss error {error:.2} %");
        }
    }
}

#[test]
fn without_a_tare_the_payloads_weight_is_read_as_contact_force() {
    let (untared, estimate) = outcome(&with_payload(preset("extended.json"), "exp2.json", 2.0, false));
    let (tared, _) = outcome(&with_payload(preset("extended.json"), "exp2.json", 2.0, true));
    println!("exp2 2 kg: true error {untared:.2} % untared, {tared:.2} % tared");
    assert_eq!(estimate, 0.0, "no tare, no estimate");
    assert!(
        untared > 2.0 * tared && untared > 10.0,
        "untared {untared:.2} %, tared {tared:.2} %"
    );
}

/// Moving one way only, the friction the observer does not know reads like a weight; a tare that
/// has not seen both directions does not finish, and the old value stays.
#[test]
fn a_tare_that_never_sees_the_tool_move_up_does_not_finish() {
    let mut setup = with_payload(preset("extended.json"), "exp2.json", 2.0, false);
    setup
        .scenario
        .operator
        .actions
        .insert(0, OperatorAction::Tare { at_s: 0.1 });
    let outcome = experiments::run(&setup, ControllerKind::Proposed).unwrap();
    let last = outcome.record.samples.last().unwrap();
    assert_eq!(last.controller.payload_estimate_kg, 0.0);
    let tares = &outcome.summary.verdict.tares;
    assert_eq!(tares.len(), 1, "{tares:?}");
    assert_eq!(tares[0].failure, Some(TareFailure::ToolDidNotMoveUp));
    assert!(
        tares[0].detail.contains("the tool did not move up"),
        "{}",
        tares[0].detail
    );
}

/// The exp2 run with `payload_kg` on the tool, a tare procedure before the approach, and Z's
/// static and Coulomb friction set to `friction_n`.
fn tared_exp2_with_z_friction(payload_kg: f64, friction_n: f64) -> RunSetup {
    let mut setup = with_payload(preset("extended.json"), "exp2.json", payload_kg, true);
    // Coulomb first when lowering (it may not exceed the static level), static first when raising.
    let fields = if friction_n < setup.scenario.plant.coulomb_friction_n.z {
        ["coulomb_friction_n", "static_friction_n"]
    } else {
        ["static_friction_n", "coulomb_friction_n"]
    };
    for field in fields {
        setup.set(&format!("plant.{field}.z={friction_n}")).unwrap();
    }
    setup
}

/// The bar for the tare: for every payload Z can lift (0-8 kg is within the drive's
/// 9.46 kg at 8 N of friction, see docs/verdicts.md), with Z friction from none to 8 N, the
/// tare finishes and finds the payload's weight within 5 % (1 N at the least: the on-target
/// check's tolerance), and the run stays stable. The contact force it then gives is printed
/// beside it, and where it misses 5 % the verdict says so with both figures (off target).
#[test]
fn a_tare_finds_every_liftable_payload_within_5_percent_with_z_friction_up_to_8_n() {
    for friction_n in [0.0, 8.0] {
        for payload_kg in [0.0, 2.0, 4.0, 6.0, 8.0] {
            let setup = tared_exp2_with_z_friction(payload_kg, friction_n);
            let liftable_kg = setup.scenario.plant.liftable_payload_kg(TARE_MIN_SPEED_M_PER_S);
            assert!(
                payload_kg < liftable_kg,
                "{payload_kg} kg is beyond {liftable_kg:.2} kg"
            );
            let outcome = experiments::run(&setup, ControllerKind::Proposed).unwrap();
            let v = &outcome.summary.verdict;
            let error = outcome.summary.first().and_then(|m| m.steady_state_error_pct);
            let contact = v.targets.iter().find(|t| t.axis == "z").map(|t| t.detail.clone());
            println!(
                "{payload_kg} kg, Z friction {friction_n} N: {:?}; {:?}; true ss error {error:.2?} %; {contact:?}",
                v.tares.iter().map(|t| &t.detail).collect::<Vec<_>>(),
                v.on_target
            );
            assert!(v.stable, "{payload_kg} kg, {friction_n} N: {:?}", v.reasons);
            assert_eq!(v.tares.len(), 1, "{:?}", v.tares);
            let found_kg = v.tares[0].payload_kg.expect("the tare finished");
            let g = setup.scenario.plant.gravity_m_per_s2;
            let (found_n, true_n) = (found_kg * g, payload_kg * g);
            assert!(
                (found_n - true_n).abs() <= verdict::force_tolerance_n(true_n),
                "{payload_kg} kg, {friction_n} N: the tare found {found_kg:.3} kg"
            );
            assert!(v.payload_beyond_lift.is_none());
        }
    }
}

/// Above what Z can lift, the verdict says so, in the tare's outcome too; the tool cannot be
/// lifted far enough for long enough by the drive, and whatever the tare found, the reason is
/// named.
#[test]
fn a_payload_beyond_what_z_can_lift_is_reported_as_such() {
    let setup = tared_exp2_with_z_friction(10.0, 8.0);
    let outcome = experiments::run(&setup, ControllerKind::Proposed).unwrap();
    let v = &outcome.summary.verdict;
    println!("10 kg: {:?}; stable {}, {:?}", v.tares, v.stable, v.reasons);
    let lift = v.payload_beyond_lift.expect("reported");
    assert_eq!(lift.payload_kg, 10.0);
    assert!((lift.liftable_kg - 9.46).abs() < 0.01, "{}", lift.liftable_kg);
    assert!(!v.tares.is_empty());
    for tare in &v.tares {
        assert!(tare.detail.contains("exceeds what Z can lift"), "{}", tare.detail);
    }
}
