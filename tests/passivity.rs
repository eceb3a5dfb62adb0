//! The drives' passivity observers and the passivity controller (`control::passivity::
//! DrivePassivity`: a Hannaford–Ryu observer, and a controller that withdraws the inner loop's
//! sliding feedback in proportion to the energy it finds generated) on the 64 Hz contact limit
//! cycle of a stiff, friction-free Z with one sample of actuation delay, and on the shipped
//! transitions.
//!
//! What the physics gives: the observer sees the limit cycle's energy and next to none in the
//! shipped runs; the controller takes the generated energy out (the actuator port's 0.23 J to
//! 0.2 mJ) and shrinks the 189 N cycle to an 11 N one at 77 Hz, but that one persists, and the
//! touch-down still bounces for 0.21 s: the verdict stays NOT STABLE. With an untared payload it
//! does harm, so it ships off in both presets (docs/model.md).

use std::path::Path;

use handoff::common::axes::{Axes, AxisName};
use handoff::control::ControllerKind;
use handoff::eval::experiments::{self, RunOutcome};
use handoff::eval::verdict::{FindingKind, OnTarget};
use handoff::params::Preset;
use handoff::sim::operator::OperatorAction;
use handoff::sim::scenario::{RunSetup, Scenario};

fn extended() -> Preset {
    Preset::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/extended.json")).unwrap()
}

/// k_PC of the runs with the passivity controller on: all of the sliding feedback withdrawn at
/// a 1 mJ deficit (docs/model.md).
const FADE_PER_J: f64 = 1000.0;

/// A shipped run on the extended preset (the passivity controller off, as it ships) or with the
/// controller on; on the limit-cycle contact, or as shipped.
fn run(file: &str, passivity_controller: bool, limit_cycle: bool) -> RunOutcome {
    let mut preset = extended();
    assert_eq!(
        preset.controller.inner.passivity_fade_per_j,
        Axes::zeros(),
        "off in extended.json"
    );
    if passivity_controller {
        preset.controller.inner.passivity_fade_per_j = Axes::repeat(FADE_PER_J);
    }
    let mut setup = RunSetup {
        preset,
        scenario: Scenario::shipped(file).unwrap(),
    };
    if limit_cycle {
        for set in [
            "plant.platform.stiffness_n_per_m=1e6",
            "plant.coulomb_friction_n.z=0",
            "plant.static_friction_n.z=0",
            "plant.actuation_delay_samples=1",
        ] {
            setup.set(set).unwrap();
        }
    }
    experiments::run(&setup, ControllerKind::Proposed).unwrap()
}

/// The lowest reading of the Z drive's observer after the first switch to AutM, J.
fn lowest_drive_energy_after_the_switch_j(outcome: &RunOutcome) -> f64 {
    let switch_s = outcome.summary.first().expect("a switch").switch_time_s;
    outcome
        .record
        .samples
        .iter()
        .filter(|s| s.time_s >= switch_s)
        .map(|s| s.controller.drive_energy_j.z)
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_drive_observer_sees_the_limit_cycles_energy_and_next_to_none_in_the_shipped_transitions() {
    let cycle = run("exp2.json", false, true);
    let actuator_j = cycle.summary.first().unwrap().actuator_energy_generated_j;
    let cycle_low_j = lowest_drive_energy_after_the_switch_j(&cycle);
    println!("limit cycle: actuator port {actuator_j:.3} J generated; Z drive observer down to {cycle_low_j:.3} J");
    assert!(!cycle.summary.verdict.stable);
    assert!(actuator_j > 0.1, "{actuator_j}");
    assert!(cycle_low_j < -0.1, "{cycle_low_j}");
    for file in ["exp2.json", "exp3.json"] {
        let shipped_low_j = lowest_drive_energy_after_the_switch_j(&run(file, false, false));
        println!("{file}: Z drive observer down to {shipped_low_j:.5} J");
        // Under a hundredth of the limit cycle's deficit (measured: −0.04 mJ on exp2, −2.1 mJ on
        // exp3, a touch-down's worth, against −0.77 J).
        assert!(shipped_low_j > 1e-2 * cycle_low_j, "{file}: {shipped_low_j}");
    }
}

/// The largest sustained oscillation of the true contact force, peak to peak, N (0 if none).
fn largest_contact_oscillation_n(outcome: &RunOutcome) -> f64 {
    outcome
        .summary
        .verdict
        .oscillations
        .iter()
        .filter(|o| o.axis == "z")
        .map(|o| o.peak_to_peak)
        .fold(0.0, f64::max)
}

/// The issue asked for a controller that makes the limit cycle stable; this one takes out the
/// energy and most of the cycle but not all of it, and the claim here is what it does, so that a
/// better one shows up as a failure to update.
#[test]
fn the_passivity_controller_takes_the_limit_cycles_energy_out_but_an_11_n_cycle_remains() {
    let (off, on) = (run("exp2.json", false, true), run("exp2.json", true, true));
    let generated = |o: &RunOutcome| o.summary.first().unwrap().actuator_energy_generated_j;
    let (cycle_off, cycle_on) = (largest_contact_oscillation_n(&off), largest_contact_oscillation_n(&on));
    println!(
        "limit cycle: actuator port {:.4} J → {:.4} J generated, contact force cycle {cycle_off:.1} → {cycle_on:.1} N \
         peak to peak; reasons with the controller: {:?}",
        generated(&off),
        generated(&on),
        on.summary.verdict.reasons.iter().map(|r| &r.detail).collect::<Vec<_>>()
    );
    assert!(generated(&on) < 0.01 * generated(&off));
    assert!(cycle_off > 150.0 && cycle_on < 0.1 * cycle_off);
    let faded = on
        .record
        .samples
        .iter()
        .filter(|s| s.controller.passivity_feedback_kept.z < 1.0)
        .count();
    assert!(faded > 0, "it acted");
    assert!(
        !on.summary.verdict.stable,
        "it is stable now: update this claim and docs/model.md"
    );
}

#[test]
fn with_the_passivity_controller_on_the_shipped_exp2_and_exp3_stay_stable_on_target_and_nearly_unchanged() {
    for file in ["exp2.json", "exp3.json"] {
        let (off, on) = (run(file, false, false), run(file, true, false));
        let v = &on.summary.verdict;
        assert!(v.stable, "{file}: {:?}", v.reasons);
        assert_eq!(v.on_target, OnTarget::OnTarget, "{file}: {:?}", v.targets);
        let (a, b) = (off.summary.first().unwrap(), on.summary.first().unwrap());
        let (ea, eb) = (
            off.summary.first_estimated().unwrap(),
            on.summary.first_estimated().unwrap(),
        );
        // Measured: the estimated overshoot of exp3 moves most, 0.09 → 0.22 N; a third of a
        // newton is 0.6 % of the 55 N contact.
        for (name, x, y) in [
            ("settled true force", a.settled_force_n, b.settled_force_n),
            ("estimated force drop", ea.force_drop_n, eb.force_drop_n),
            ("estimated force overshoot", ea.force_overshoot_n, eb.force_overshoot_n),
        ] {
            let (x, y) = (x.unwrap(), y.unwrap());
            println!("{file} {name}: {x:.3} → {y:.3} N");
            assert!((x - y).abs() < 0.33, "{file} {name}: {x} → {y}");
        }
    }
}

/// Why it ships off: with an unknown payload the observer's credit is wrong. A 4 kg untared
/// payload falls at the start against the operator's pull, which the admittance amplifies by
/// K_h = 3 (its source), while the momentum observer has not yet seen the weight; the drive's
/// observer reads that as the loop working against its source, the controller withdraws K_s s,
/// the tool falls further and the next correction passes the drive's 3 N·m.
#[test]
fn with_the_passivity_controller_on_an_untared_4_kg_payload_with_a_tare_ends_in_a_fault_stop() {
    let mut setup = RunSetup {
        preset: extended(),
        scenario: Scenario::shipped("exp2.json").unwrap(),
    };
    setup.set("plant.payload_kg=4").unwrap();
    setup.set("plant.coulomb_friction_n.z=0").unwrap();
    setup.set("plant.static_friction_n.z=0").unwrap();
    let actions = &mut setup.scenario.operator.actions;
    actions.push(OperatorAction::Tare { at_s: 0.05 });
    actions.push(OperatorAction::Lift {
        at_s: 0.05,
        axis: AxisName::Z,
        by_m: 0.01,
        duration_s: 0.45,
    });
    actions.sort_by(|a, b| a.at_s().total_cmp(&b.at_s()));
    let off = experiments::run(&setup, ControllerKind::Proposed).unwrap();
    setup.preset.controller.inner.passivity_fade_per_j = Axes::repeat(FADE_PER_J);
    let on = experiments::run(&setup, ControllerKind::Proposed).unwrap();
    let fault = |o: &RunOutcome| {
        o.summary
            .verdict
            .reasons
            .iter()
            .any(|r| r.kind == FindingKind::FaultStop)
    };
    println!(
        "4 kg with a tare, on: {:?}",
        on.summary.verdict.reasons.first().map(|r| &r.detail)
    );
    assert!(fault(&on) && !fault(&off), "off: {:?}", off.summary.verdict.reasons);
}
