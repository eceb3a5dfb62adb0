//! The drives' passivity observers and the passivity controller (a Hannaford–Ryu variable
//! damper, `control::passivity::DrivePassivity`) on the 64 Hz contact limit cycle of a stiff,
//! friction-free Z with one sample of actuation delay, and on the shipped transitions.
//!
//! What the physics gives: the observer sees the limit cycle's energy and next to none in the
//! shipped runs; the damper does not make the limit cycle stable. Its torque acts through the
//! loop's lag (the actuation delay, the zero-order hold and the encoder difference: two samples,
//! 4 ms, about 92° at 64 Hz), so at that frequency it is no damper: it adds to the generated
//! energy, and bounds large enough to matter make the delayed loop itself unstable (docs/model.md).

use std::path::Path;

use handoff::common::axes::Axes;
use handoff::control::ControllerKind;
use handoff::eval::experiments::{self, RunOutcome};
use handoff::eval::verdict::OnTarget;
use handoff::params::Preset;
use handoff::sim::scenario::{RunSetup, Scenario};

fn extended() -> Preset {
    Preset::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/extended.json")).unwrap()
}

/// The extended preset with the passivity controller on: the largest damping each drive's
/// delayed loop keeps well inside its stability bound, (K_s + α_max J²) T / M̂ ≤ 1/2
/// (docs/model.md): 4800, 1500 and 300 N·s/m on X, Y and Z.
const DAMPING_MAX_NS_PER_M: [f64; 3] = [4800.0, 1500.0, 300.0];

fn run(file: &str, passivity_controller: bool, limit_cycle: bool) -> RunOutcome {
    let mut preset = extended();
    if passivity_controller {
        preset.controller.inner.passivity_damping_max_ns_per_m = Axes::from_row_slice(&DAMPING_MAX_NS_PER_M);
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
        // Under a hundredth of the limit cycle's deficit (measured: +1.0 mJ on exp2, -1.2 mJ on exp3, a
        // touch-down's worth, against -0.86 J).
        assert!(shipped_low_j > 1e-2 * cycle_low_j, "{file}: {shipped_low_j}");
    }
}

/// The issue asked for a damper that makes the limit cycle stable; this one does not, and the
/// claim here is what it does instead, so that a better one shows up as a failure to update.
#[test]
fn the_passivity_controller_does_not_stabilize_the_limit_cycle_through_the_loops_delay() {
    let off = run("exp2.json", false, true);
    let on = run("exp2.json", true, true);
    let generated = |o: &RunOutcome| o.summary.first().unwrap().actuator_energy_generated_j;
    println!(
        "limit cycle: actuator port {:.3} J generated without the passivity controller, {:.3} J with it; reasons with it: {:?}",
        generated(&off),
        generated(&on),
        on.summary.verdict.reasons.iter().map(|r| &r.detail).collect::<Vec<_>>()
    );
    assert!(!on.summary.verdict.stable);
    assert!(generated(&on) >= generated(&off), "it took energy out");
    let damped = on
        .record
        .samples
        .iter()
        .filter(|s| s.controller.passivity_damping_ns_per_m.z > 0.0)
        .count();
    assert!(damped > on.record.samples.len() / 4, "it acted: {damped} samples");
}

#[test]
fn with_the_passivity_controller_on_the_shipped_exp2_and_exp3_stay_stable_on_target_and_nearly_unchanged() {
    for file in ["exp2.json", "exp3.json"] {
        let (off, on) = (run(file, false, false), run(file, true, false));
        let v = &on.summary.verdict;
        assert!(v.stable, "{file}: {:?}", v.reasons);
        assert_eq!(v.on_target, OnTarget::OnTarget, "{file}: {:?}", v.targets);
        let (a, b) = (off.summary.first().unwrap(), on.summary.first().unwrap());
        println!(
            "{file}: settled true force {:?} → {:?} N, true ss error {:?} → {:?} %",
            a.settled_force_n, b.settled_force_n, a.steady_state_error_pct, b.steady_state_error_pct
        );
        let (ea, eb) = (
            off.summary.first_estimated().unwrap(),
            on.summary.first_estimated().unwrap(),
        );
        for (name, x, y) in [
            ("settled true force", a.settled_force_n, b.settled_force_n),
            ("estimated force drop", ea.force_drop_n, eb.force_drop_n),
            ("estimated force overshoot", ea.force_overshoot_n, eb.force_overshoot_n),
        ] {
            let (x, y) = (x.unwrap(), y.unwrap());
            // A tenth of a newton: a fifth of a percent of the 55 N contact.
            assert!((x - y).abs() < 0.1, "{file} {name}: {x} → {y}");
        }
    }
}
