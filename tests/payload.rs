//! An unknown payload does not fool the force: a tare in free space removes its weight from F̂_en,
//! so AutM regulates the true contact force and not the contact force plus the payload's weight.

use handoff::control::ControllerKind;
use handoff::experiments;
use handoff::params::Preset;
use handoff::sim::operator::OperatorAction;
use handoff::sim::scenario::{RunSetup, Scenario};

fn with_payload(file: &str, payload_kg: f64, tare: bool) -> RunSetup {
    let mut setup = RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped(file).unwrap(),
    };
    setup.set(&format!("plant.payload_kg={payload_kg}")).unwrap();
    if tare {
        // At rest in free space, before the first move at 0.5 s.
        setup
            .scenario
            .operator
            .actions
            .insert(0, OperatorAction::Tare { at_s: 0.2 });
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

/// A tare at rest can only be as good as the static friction lets it: a stuck carriage carries
/// part of the weight on its friction (up to F_s), which the tare cannot see. So the estimate is
/// within F_s/g of the payload, and the tared run is far closer to the target than the untared
/// one. (The 5 % / 10 % targets need a tare while moving; see the README.)
#[test]
fn a_tare_at_rest_finds_the_payload_within_the_static_friction_and_removes_most_of_its_error() {
    let setup = with_payload("exp2.json", 0.0, false);
    let static_friction_kg = setup.scenario.plant.static_friction_n.z / 9.80665;
    for file in ["exp2.json", "exp3.json"] {
        for payload_kg in [1.0, 2.0, 3.0] {
            let (tared, estimate) = outcome(&with_payload(file, payload_kg, true));
            let (untared, _) = outcome(&with_payload(file, payload_kg, false));
            println!(
                "{file} {payload_kg} kg: payload estimate {estimate:.3} kg; true error {tared:.2} % tared, {untared:.2} % untared"
            );
            assert!(
                (estimate - payload_kg).abs() <= static_friction_kg + 0.05,
                "{file}: estimated {estimate:.3} kg for {payload_kg} kg"
            );
            assert!(
                tared < 0.5 * untared,
                "{file} {payload_kg} kg: {tared:.2} % tared, {untared:.2} % untared"
            );
        }
    }
}

#[test]
fn without_a_tare_the_payloads_weight_is_read_as_contact_force() {
    let (untared, estimate) = outcome(&with_payload("exp2.json", 2.0, false));
    let (tared, _) = outcome(&with_payload("exp2.json", 2.0, true));
    println!("exp2 2 kg: true error {untared:.2} % untared, {tared:.2} % tared");
    assert_eq!(estimate, 0.0, "no tare, no estimate");
    assert!(
        untared > 2.0 * tared && untared > 10.0,
        "untared {untared:.2} %, tared {tared:.2} %"
    );
}
