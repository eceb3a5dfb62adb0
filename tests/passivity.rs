//! The sliding feedback's phase lead (`control::passivity::SpeedLead`, eq. PL, on Z in
//! `presets/extended.json`), the drives' passivity observers and the passivity controller
//! (`control::passivity::DrivePassivity`: a Hannaford–Ryu observer, and a controller that
//! withdraws the inner loop's sliding feedback in proportion to the energy it finds generated)
//! on the 64 Hz contact limit cycle of a stiff, friction-free Z with one sample of actuation
//! delay, and on the shipped transitions.
//!
//! What the physics gives: the observer sees the limit cycle's energy and next to none in the
//! shipped runs. The passivity controller takes the generated energy out but leaves an 11 N
//! cycle and a touch-down that bounces for 0.21 s (NOT STABLE), and faults with an untared
//! payload: it ships off. The phase lead removes the cause, K_s s turned into an energy source
//! by the loop's 2-sample lag at the contact's 70 Hz: with it the contact is stable and
//! generates nothing, and the shipped runs stay stable and on target (docs/model.md).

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

/// The controller's extensions a run differs in from `presets/extended.json` as it ships (the
/// phase lead on Z, the passivity controller off).
#[derive(Clone, Copy)]
struct Variant {
    passivity_controller: bool,
    speed_lead: bool,
}

const AS_SHIPPED: Variant = Variant {
    passivity_controller: false,
    speed_lead: true,
};
const WITHOUT_THE_LEAD: Variant = Variant {
    passivity_controller: false,
    speed_lead: false,
};

/// The limit-cycle contact: stiff, friction-free, one sample of actuation delay.
const LIMIT_CYCLE: [&str; 4] = [
    "plant.platform.stiffness_n_per_m=1e6",
    "plant.coulomb_friction_n.z=0",
    "plant.static_friction_n.z=0",
    "plant.actuation_delay_samples=1",
];

/// The lead plant integrator (the shipped default) and velocity Verlet.
const PLANTS: [&[&str]; 2] = [&[], &["plant.integrator=velocity_verlet", "plant.substep_s=3.334e-4"]];

/// A shipped scenario on the extended preset with `variant`'s extensions and `sets` applied.
fn run(file: &str, variant: Variant, sets: &[&str]) -> RunOutcome {
    let mut preset = extended();
    let inner = &mut preset.controller.inner;
    assert_eq!(inner.passivity_fade_per_j, Axes::zeros(), "off in extended.json");
    assert_eq!(inner.speed_lead, Axes::new(0.0, 0.0, 1.0), "on Z in extended.json");
    if variant.passivity_controller {
        inner.passivity_fade_per_j = Axes::repeat(FADE_PER_J);
    }
    if !variant.speed_lead {
        inner.speed_lead = Axes::zeros();
    }
    let mut setup = RunSetup {
        preset,
        scenario: Scenario::shipped(file).unwrap(),
    };
    for set in sets {
        setup.set(set).unwrap();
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
    let cycle = run("exp2.json", WITHOUT_THE_LEAD, &LIMIT_CYCLE);
    let actuator_j = cycle.summary.first().unwrap().actuator_energy_generated_j;
    let cycle_low_j = lowest_drive_energy_after_the_switch_j(&cycle);
    println!("limit cycle: actuator port {actuator_j:.3} J generated; Z drive observer down to {cycle_low_j:.3} J");
    assert!(!cycle.summary.verdict.stable);
    assert!(actuator_j > 0.1, "{actuator_j}");
    assert!(cycle_low_j < -0.1, "{cycle_low_j}");
    for file in ["exp2.json", "exp3.json"] {
        let shipped_low_j = lowest_drive_energy_after_the_switch_j(&run(file, WITHOUT_THE_LEAD, &[]));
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

/// The energy the actuator port generated over the first transition's window, J.
fn actuator_energy_generated_j(outcome: &RunOutcome) -> f64 {
    outcome.summary.first().unwrap().actuator_energy_generated_j
}

/// With the phase lead the delayed K_s s damps the contact's 70 Hz instead of feeding it: the
/// limit cycle is gone on both plant integrators, the touch-down settles (no chatter), the drive
/// generates nothing. What remains is the sensor's noise ringing the stiff contact, about 1 N
/// peak to peak (measured 1.1 N at 70 Hz): with the F/T noise off there is no oscillation at all.
#[test]
fn with_the_speed_lead_as_shipped_the_limit_cycle_contact_is_stable_and_generates_nothing_on_both_plants() {
    for plant in PLANTS {
        let sets: Vec<&str> = LIMIT_CYCLE.iter().chain(plant).copied().collect();
        let (without, with) = (
            run("exp2.json", WITHOUT_THE_LEAD, &sets),
            run("exp2.json", AS_SHIPPED, &sets),
        );
        let v = &with.summary.verdict;
        println!(
            "{plant:?}: without the lead {:.1} N cycle, {:.4} J; with it {:.2} N, {:.5} J, reasons {:?}",
            largest_contact_oscillation_n(&without),
            actuator_energy_generated_j(&without),
            largest_contact_oscillation_n(&with),
            actuator_energy_generated_j(&with),
            v.reasons.iter().map(|r| &r.detail).collect::<Vec<_>>()
        );
        assert!(!without.summary.verdict.stable && largest_contact_oscillation_n(&without) > 100.0);
        assert!(v.stable && v.reasons.is_empty(), "{plant:?}: {:?}", v.reasons);
        assert_eq!(v.on_target, OnTarget::OnTarget, "{plant:?}: {:?}", v.targets);
        assert!(
            actuator_energy_generated_j(&with) < 1e-3,
            "{}",
            actuator_energy_generated_j(&with)
        );
        assert!(largest_contact_oscillation_n(&with) < 2.0, "{plant:?}");
        let quiet: Vec<&str> = sets.iter().copied().chain(["plant.sensor.noise_std_n=0"]).collect();
        let noiseless = run("exp2.json", AS_SHIPPED, &quiet);
        assert!(noiseless.summary.verdict.stable, "{plant:?}");
        assert!(
            noiseless.summary.verdict.oscillations.is_empty(),
            "{plant:?}: {:?}",
            noiseless.summary.verdict.oscillations
        );
    }
}

/// `after` is stable and on target, and its estimated force drop and overshoot are within
/// `tolerance_n` of `before`'s.
fn assert_stable_on_target_with_the_estimates_within(
    file: &str,
    before: &RunOutcome,
    after: &RunOutcome,
    tolerance_n: f64,
) {
    let v = &after.summary.verdict;
    assert!(v.stable, "{file}: {:?}", v.reasons);
    assert_eq!(v.on_target, OnTarget::OnTarget, "{file}: {:?}", v.targets);
    let (a, b) = (
        before.summary.first_estimated().unwrap(),
        after.summary.first_estimated().unwrap(),
    );
    for (name, x, y) in [
        ("estimated force drop", a.force_drop_n, b.force_drop_n),
        ("estimated force overshoot", a.force_overshoot_n, b.force_overshoot_n),
    ] {
        let (x, y) = (x.unwrap(), y.unwrap());
        println!("{file} {name}: {x:.3} → {y:.3} N");
        assert!((x - y).abs() < tolerance_n, "{file} {name}: {x} → {y}");
    }
}

/// The lead leaves the shipped runs stable, on target and nearly as they were without it (its
/// second difference is zero for a steady or steadily changing speed); the true steady-state
/// error only falls (measured: exp2 1.48 → 0.60 %, exp3 0.05 → 0.02 %, the contact's small ring
/// damped).
#[test]
fn with_the_speed_lead_the_shipped_exp2_and_exp3_stay_stable_on_target_and_nearly_unchanged() {
    for file in ["exp2.json", "exp3.json"] {
        let (without, with) = (run(file, WITHOUT_THE_LEAD, &[]), run(file, AS_SHIPPED, &[]));
        assert_stable_on_target_with_the_estimates_within(file, &without, &with, 0.05);
        assert!(
            with.summary.verdict.oscillations.is_empty(),
            "{file}: {:?}",
            with.summary.verdict.oscillations
        );
        let error_pct = |o: &RunOutcome| o.summary.first().unwrap().steady_state_error_pct.unwrap();
        println!(
            "{file} true ss error: {:.3} → {:.3} %",
            error_pct(&without),
            error_pct(&with)
        );
        assert!(error_pct(&with) <= error_pct(&without) + 0.05, "{file}");
    }
}

/// The issue asked for a controller that makes the limit cycle stable; this one takes out the
/// energy and most of the cycle but not all of it, and the claim here is what it does, so that a
/// better one shows up as a failure to update.
#[test]
fn without_the_lead_the_passivity_controller_takes_the_limit_cycles_energy_out_but_an_11_n_cycle_remains() {
    let with_the_controller = Variant {
        passivity_controller: true,
        speed_lead: false,
    };
    let (off, on) = (
        run("exp2.json", WITHOUT_THE_LEAD, &LIMIT_CYCLE),
        run("exp2.json", with_the_controller, &LIMIT_CYCLE),
    );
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
        "it is stable now without the lead: update this claim and docs/model.md"
    );
}

#[test]
fn with_the_passivity_controller_on_the_shipped_exp2_and_exp3_stay_stable_on_target_and_nearly_unchanged() {
    for file in ["exp2.json", "exp3.json"] {
        let with_the_controller = Variant {
            passivity_controller: true,
            ..AS_SHIPPED
        };
        let (off, on) = (run(file, AS_SHIPPED, &[]), run(file, with_the_controller, &[]));
        // Measured: the estimated overshoot of exp3 moves most, 0.10 → 0.28 N; a third of a
        // newton is 0.6 % of the 55 N contact.
        assert_stable_on_target_with_the_estimates_within(file, &off, &on, 0.33);
        let settled = |o: &RunOutcome| o.summary.first().unwrap().settled_force_n.unwrap();
        println!(
            "{file} settled true force: {:.3} → {:.3} N",
            settled(&off),
            settled(&on)
        );
        assert!((settled(&off) - settled(&on)).abs() < 0.33, "{file}");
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
