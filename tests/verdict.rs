//! The verdict of a run: `stable` only when nothing went wrong, with each reason and its time.
//! Whole runs on the simulated gantry for the reasons a run can really produce, hand-made sample
//! sequences for the rest (a NaN, a chattering contact, a limit cycle, a lost switch).

use handoff::common::axes::{Axes, AxisName};
use handoff::common::signals::PlantTruth;
use handoff::control::{ControllerKind, Mode};
use handoff::eval::experiments::{self, RunOutcome};
use handoff::eval::metrics::SignalSource;
use handoff::eval::record::Record;
use handoff::eval::verdict::{self, Expectations, FindingKind, OnTarget, Verdict};
use handoff::host::control_loop::{ControlLoop, Sample};
use handoff::host::safety::SafetyLimits;
use handoff::params::{ControllerParams, Preset};
use handoff::sim::gantry::SimulatedGantry;
use handoff::sim::operator::OperatorAction;
use handoff::sim::scenario::{RunSetup, Scenario};

fn setup(file: &str, sets: &[&str]) -> RunSetup {
    let mut setup = RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped(file).unwrap(),
    };
    for assignment in sets {
        setup.set(assignment).unwrap();
    }
    setup
}

fn kinds(verdict: &Verdict) -> Vec<FindingKind> {
    verdict.reasons.iter().map(|r| r.kind).collect()
}

#[test]
fn the_shipped_runs_are_stable_with_no_reasons() {
    for file in ["exp1.json", "exp2.json", "exp3.json"] {
        let outcome = experiments::run(&setup(file, &[]), ControllerKind::Proposed).unwrap();
        let v = &outcome.summary.verdict;
        assert!(v.stable && v.reasons.is_empty(), "{file}: {:?}", v.reasons);
        assert_eq!(v.judged_on, SignalSource::Truth);
        assert_eq!(v.on_target, OnTarget::OnTarget, "{file}: {:#?}", v.targets);
        assert!(v.oscillations.is_empty(), "{file}: {:?}", v.oscillations);
        for m in &outcome.summary.transitions_estimated {
            assert!(m.actuator_energy_generated_j < 1e-3, "{file}: {m:?}");
        }
    }
}

#[test]
fn a_run_that_starts_outside_the_workspace_fault_stops_and_is_not_stable() {
    // The example: Exp2 started 5 mm above the workspace box's top.
    let outcome = experiments::run(
        &setup("exp2.json", &["initial_position_m.z=0.295"]),
        ControllerKind::Proposed,
    )
    .unwrap();
    let v = &outcome.summary.verdict;
    assert!(!v.stable);
    let fault = v
        .reasons
        .iter()
        .find(|r| r.kind == FindingKind::FaultStop)
        .expect("a fault stop reason");
    assert!(fault.detail.contains("workspace"), "{}", fault.detail);
    assert!(fault.time_s < 0.01, "at the first sample: {}", fault.time_s);
    assert!(
        kinds(v).contains(&FindingKind::SwitchNotTaken),
        "the script's switch never happened: {:?}",
        v.reasons
    );
    assert!(outcome.summary.transitions.is_empty(), "no metrics after a fault stop");
}

#[test]
fn a_stiff_delayed_contact_that_trips_the_torque_limit_is_not_stable() {
    // The example: it ends with the brake holding and no transition at all.
    let sets = [
        "plant.platform.stiffness_n_per_m=1e6",
        "plant.coulomb_friction_n.z=0",
        "plant.static_friction_n.z=0",
        "plant.actuation_delay_samples=2",
    ];
    let outcome = experiments::run(&setup("exp2.json", &sets), ControllerKind::Proposed).unwrap();
    let v = &outcome.summary.verdict;
    assert!(!v.stable, "{:?}", v.reasons);
    // The reason is the one the name claims: a fault stop on the commanded-torque limit.
    let fault = outcome.summary.fault.as_deref().unwrap_or_default();
    assert!(fault.contains("commanded torque"), "the fault stop: `{fault}`");
    assert!(
        v.reasons
            .iter()
            .any(|r| r.kind == FindingKind::FaultStop && r.detail.contains("commanded torque")),
        "{:?}",
        v.reasons
    );
}

#[test]
fn metrics_end_at_the_fault_stop_and_do_not_read_the_zeroed_diagnostics() {
    // Exp1 switched at 4.5 s; an emergency stop at 5 s leaves the brake holding the robot.
    let s = setup("exp1.json", &[]);
    let params = s.preset.controller;
    let backend = SimulatedGantry::from_scenario(&s.scenario, params.sample_time_s);
    let mut control = ControlLoop::new(Box::new(backend), ControllerKind::Proposed, params);
    let mut record = Record::default();
    let steps = (s.scenario.duration_s / params.sample_time_s) as usize;
    for k in 0..steps {
        if k == (5.0 / params.sample_time_s) as usize {
            control.trip(handoff::host::safety::FaultReason::EmergencyStop);
        }
        record.samples.push(control.step().unwrap());
    }
    let after = record.samples.last().unwrap();
    assert!(
        after.controller.position_m.x > 0.1,
        "a fault-stop sample still says where the robot is"
    );
    let outcome: RunOutcome = experiments::summarize(&s, ControllerKind::Proposed, record, 0.0, None);
    let m = outcome
        .summary
        .first()
        .expect("the switch at 4.5 s came before the fault");
    assert!(m.window_s <= 0.51, "the window ends at the fault: {} s", m.window_s);
    assert!(m.position_overshoot_mm < 1.0, "{}", m.position_overshoot_mm);
    assert!(!outcome.summary.verdict.stable);
}

#[test]
fn touching_an_end_stop_is_not_stable() {
    // With the workspace box opened past the travel, the operator pushes X into its lower end stop.
    let mut s = setup("exp1.json", &[]);
    s.scenario.operator.actions = vec![OperatorAction::Press {
        at_s: 0.5,
        axis: AxisName::X,
        force_n: 30.0,
        ramp_s: 0.2,
    }];
    let params = s.preset.controller;
    let backend = SimulatedGantry::from_scenario(&s.scenario, params.sample_time_s);
    let mut control = ControlLoop::new(Box::new(backend), ControllerKind::Proposed, params);
    control.limits = SafetyLimits {
        workspace_min_m: Axes::repeat(-1.0),
        workspace_max_m: Axes::repeat(2.0),
        ..SafetyLimits::default()
    };
    let mut record = Record::default();
    for _ in 0..(s.scenario.duration_s / params.sample_time_s) as usize {
        record.samples.push(control.step().unwrap());
    }
    let outcome = experiments::summarize(&s, ControllerKind::Proposed, record, 0.0, None);
    assert!(
        kinds(&outcome.summary.verdict).contains(&FindingKind::EndStopTouched),
        "{:?}",
        outcome.summary.verdict.reasons
    );
}

// Hand-made records for the reasons a healthy simulation does not produce on demand.

const DT: f64 = 0.002;

/// A run of `n` samples in contact on Z, switched to AutM at `switch_at`, with the true contact
/// force given by `force(t)`.
fn contact_run(n: usize, switch_at: usize, force: impl Fn(f64) -> f64, contact: impl Fn(f64) -> bool) -> Vec<Sample> {
    (0..n)
        .map(|k| {
            let t = k as f64 * DT;
            let mut s = Sample {
                time_s: t,
                ..Sample::default()
            };
            s.controller.switched = k == switch_at;
            s.controller.target_mode = if k >= switch_at {
                Mode::Autonomous
            } else {
                Mode::Augmentation
            };
            s.controller.environment_force_n = Axes::new(0.0, 0.0, force(t));
            s.truth = Some(PlantTruth {
                contact_force_n: Axes::new(0.0, 0.0, force(t)),
                in_contact: contact(t),
                ..PlantTruth::default()
            });
            s
        })
        .collect()
}

fn judge(samples: &[Sample], presses: &[f64]) -> Verdict {
    verdict::judge(
        samples,
        &ControllerParams::paper(),
        &Expectations {
            switch_presses_s: presses.to_vec(),
            payload_lift: None,
        },
        None,
    )
}

#[test]
fn a_steady_contact_after_the_switch_is_stable() {
    let v = judge(&contact_run(2000, 500, |_| 55.0, |_| true), &[1.0]);
    assert!(v.stable, "{:?}", v.reasons);
}

#[test]
fn a_non_finite_signal_is_not_stable_and_is_named() {
    let mut samples = contact_run(2000, 500, |_| 55.0, |_| true);
    samples[1200].controller.torque_nm.z = f64::NAN;
    let v = judge(&samples, &[1.0]);
    let finding = &v.reasons[0];
    assert_eq!(finding.kind, FindingKind::NonFinite);
    assert!(
        finding.detail.contains('τ') && (finding.time_s - 2.4).abs() < 1e-9,
        "{finding:?}"
    );
}

#[test]
fn losing_the_contact_in_autm_is_not_stable() {
    let v = judge(
        &contact_run(2000, 500, |t| if t > 3.0 { 0.0 } else { 55.0 }, |t| t <= 3.0),
        &[1.0],
    );
    assert_eq!(kinds(&v), [FindingKind::ContactLost]);
    assert!((v.reasons[0].time_s - 3.002).abs() < 1e-9);
}

#[test]
fn a_contact_that_bounces_chatters() {
    // Made and lost every 20 ms during AgM pressing.
    let bouncing = |t: f64| t > 0.5 || ((t * 50.0) as usize).is_multiple_of(2);
    let v = judge(&contact_run(2000, 500, |_| 55.0, bouncing), &[1.0]);
    assert!(kinds(&v).contains(&FindingKind::ContactChatter), "{:?}", v.reasons);
}

#[test]
fn a_force_oscillation_that_does_not_decay_is_a_limit_cycle_and_one_that_decays_is_not() {
    let sustained = |t: f64| 55.0 + 3.0 * (std::f64::consts::TAU * 4.0 * t).sin();
    let v = judge(&contact_run(3000, 500, sustained, |_| true), &[1.0]);
    assert_eq!(kinds(&v), [FindingKind::LimitCycle], "{:?}", v.reasons);
    let decaying = |t: f64| 55.0 + 10.0 * (-(t - 1.0).max(0.0) * 3.0).exp() * (std::f64::consts::TAU * 4.0 * t).sin();
    let v = judge(&contact_run(3000, 500, decaying, |_| true), &[1.0]);
    assert!(v.stable, "{:?}", v.reasons);
}

#[test]
fn a_switch_the_script_pressed_that_never_took_effect_is_not_stable() {
    let v = judge(&contact_run(2000, 500, |_| 55.0, |_| true), &[1.0, 2.5]);
    assert_eq!(kinds(&v), [FindingKind::SwitchNotTaken]);
    assert_eq!(v.reasons[0].time_s, 2.5);
}

#[test]
fn without_truth_the_verdict_is_judged_on_the_estimates() {
    let mut samples = contact_run(2000, 500, |t| if t > 3.0 { 0.0 } else { 55.0 }, |_| true);
    for s in &mut samples {
        s.truth = None;
    }
    let v = judge(&samples, &[1.0]);
    assert_eq!(v.judged_on, SignalSource::Estimate);
    assert_eq!(kinds(&v), [FindingKind::ContactLost], "F̂_en fell to zero");
}

#[test]
fn an_untared_10_kg_payload_is_stable_but_off_target_and_both_figures_are_given() {
    // The case: the estimate reads the latched force, the part gets the payload's weight too.
    let outcome = experiments::run(&setup("exp2.json", &["plant.payload_kg=10"]), ControllerKind::Proposed).unwrap();
    let v = &outcome.summary.verdict;
    assert!(v.stable, "{:?}", v.reasons);
    assert_eq!(v.on_target, OnTarget::OffTarget);
    let missed = v
        .targets
        .iter()
        .find(|t| t.met == Some(false))
        .expect("a missed target");
    assert_eq!((missed.axis, missed.quantity), ("z", "contact force"));
    let truth = missed.truth.unwrap();
    assert!(
        (missed.estimate - missed.target).abs() <= verdict::force_tolerance_n(missed.target),
        "{missed:?}"
    );
    assert!(
        truth > missed.target + 10.0 * 9.80665 * 0.8,
        "about 98 N of weight on top: {missed:?}"
    );
    assert!(
        missed.detail.contains("the controller believes") && missed.detail.contains("the part gets"),
        "{}",
        missed.detail
    );
}

/// [`contact_run`] whose controller believes `believed` N while the part gets `gets(t)`, with
/// F_d = 55 N latched from the switch on.
fn disagreeing_run(believed: f64, gets: impl Fn(f64) -> f64) -> Vec<Sample> {
    let mut samples = contact_run(2000, 500, gets, |_| true);
    for s in &mut samples[500..] {
        s.controller.environment_force_n.z = believed;
        s.controller.desired_force_n.z = -55.0;
    }
    samples
}

#[test]
fn a_part_that_gets_what_the_controller_believes_is_on_target() {
    let v = judge(&disagreeing_run(55.1, |_| 56.0), &[1.0]);
    assert!(v.stable, "{:?}", v.reasons);
    assert_eq!(v.on_target, OnTarget::OnTarget, "{:#?}", v.targets);
}

#[test]
fn a_part_that_gets_150_n_while_the_controller_believes_55_is_off_target_but_stable() {
    let v = judge(&disagreeing_run(55.1, |_| 150.0), &[1.0]);
    assert!(v.stable, "{:?}", v.reasons);
    assert_eq!(v.on_target, OnTarget::OffTarget);
    let detail = v.off_target_summary().unwrap();
    assert!(
        detail.contains("believes 55.100 N") && detail.contains("gets 150.000 N") && detail.contains("F_d 55.000 N"),
        "{detail}"
    );
}

#[test]
fn without_truth_on_target_is_unknown_never_true() {
    let mut samples = disagreeing_run(55.0, |_| 55.0);
    for s in &mut samples {
        s.truth = None;
    }
    let v = judge(&samples, &[1.0]);
    assert_eq!(v.on_target, OnTarget::Unknown);
    assert!(
        v.targets.iter().all(|t| t.truth.is_none() && t.met.is_none()),
        "{:?}",
        v.targets
    );
}

#[test]
fn a_held_position_off_x_d_is_off_target() {
    // X holds x_d = 0 while the truth sits 2 mm away (the measured x still reads 0).
    let mut samples = disagreeing_run(55.0, |_| 55.0);
    for s in &mut samples {
        s.truth.as_mut().unwrap().position_m.x = 0.002;
    }
    let v = judge(&samples, &[1.0]);
    assert_eq!(v.on_target, OnTarget::OffTarget);
    let missed = v.targets.iter().find(|t| t.met == Some(false)).unwrap();
    assert_eq!((missed.axis, missed.quantity), ("x", "position"));
}

#[test]
fn a_sustained_65_hz_oscillation_inside_the_band_is_reported_with_its_frequency_and_size() {
    // 2 N peak to peak on 55 N: inside the limit cycle's 2 % band (±1.1 N), so still stable.
    let ringing = |t: f64| 55.0 + (std::f64::consts::TAU * 65.0 * t).sin();
    let v = judge(&contact_run(2000, 500, ringing, |_| true), &[1.0]);
    assert!(v.stable, "{:?}", v.reasons);
    let [o] = v.oscillations.as_slice() else {
        panic!("{:?}", v.oscillations)
    };
    assert_eq!(
        (o.axis, o.quantity, o.source),
        ("z", "contact force", SignalSource::Truth)
    );
    assert!((o.frequency_hz - 65.0).abs() < 1.5, "{o:?}");
    assert!((o.peak_to_peak - 2.0).abs() < 0.1, "{o:?}");
}

#[test]
fn an_oscillation_smaller_than_1_n_or_one_that_decays_is_not_reported() {
    let small = |t: f64| 55.0 + 0.4 * (std::f64::consts::TAU * 65.0 * t).sin();
    assert!(
        judge(&contact_run(2000, 500, small, |_| true), &[1.0])
            .oscillations
            .is_empty()
    );
    let decaying = |t: f64| 55.0 + 10.0 * (-(t - 1.0).max(0.0) * 3.0).exp() * (std::f64::consts::TAU * 30.0 * t).sin();
    let v = judge(&contact_run(2000, 500, decaying, |_| true), &[1.0]);
    assert!(v.oscillations.is_empty(), "{:?}", v.oscillations);
}

#[test]
fn three_impact_bounces_within_50_ms_that_settle_are_not_chatter() {
    // Touch-down at 0.2 s: lost and made again three times, 8 ms each, then held.
    let bounces =
        |t: f64| t > 0.2 && !(0.21..0.218).contains(&t) && !(0.226..0.234).contains(&t) && !(0.242..0.25).contains(&t);
    let v = judge(&contact_run(2000, 500, |_| 55.0, bounces), &[1.0]);
    assert!(!kinds(&v).contains(&FindingKind::ContactChatter), "{:?}", v.reasons);
}

#[test]
fn a_stiff_contact_through_a_3_sample_delay_bounces_then_settles_and_is_not_chatter() {
    // The case: 1e6 N/m, 3 samples of delay; a few impact bounces, then a steady contact.
    let outcome = experiments::run(
        &setup(
            "exp2.json",
            &[
                "plant.platform.stiffness_n_per_m=1e6",
                "plant.actuation_delay_samples=3",
            ],
        ),
        ControllerKind::Proposed,
    )
    .unwrap();
    let v = &outcome.summary.verdict;
    assert!(v.stable, "{:?}", v.reasons);
    assert_eq!(v.on_target, OnTarget::OnTarget, "{:#?}", v.targets);
}

#[test]
fn the_64_hz_contact_limit_cycle_is_reported_with_its_frequency_and_size() {
    let outcome = experiments::run(
        &setup(
            "exp2.json",
            &[
                "plant.platform.stiffness_n_per_m=1e6",
                "plant.coulomb_friction_n.z=0",
                "plant.static_friction_n.z=0",
                "plant.actuation_delay_samples=1",
            ],
        ),
        ControllerKind::Proposed,
    )
    .unwrap();
    let v = &outcome.summary.verdict;
    assert!(!v.stable);
    assert!(kinds(v).contains(&FindingKind::LimitCycle), "{:?}", v.reasons);
    let o = v
        .oscillations
        .iter()
        .find(|o| o.axis == "z")
        .expect("an oscillation on z");
    assert_eq!(o.source, SignalSource::Truth);
    assert!((60.0..70.0).contains(&o.frequency_hz), "{o:?}");
    assert!(o.peak_to_peak > 100.0, "bounces between 0 and about 187 N: {o:?}");
    // The energy comes from the actuator port (the delay and the inner loop), which the
    // admittance port does not see.
    let m = &outcome.summary.transitions_estimated[0];
    assert!(m.actuator_energy_generated_j > 0.1, "{m:?}");
    assert_eq!(m.energy_generated_j, Some(0.0), "{m:?}");
}
