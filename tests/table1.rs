//! The paper's Table I claims, on the simulated gantry with the paper's preset and the shipped
//! scenarios. Where the physics of the model does not reproduce a claim of the issue, the test
//! states what the model does give (see docs/results.md).

use handoff::common::axes::AxisName;
use handoff::control::ControllerKind;
use handoff::eval::experiments::{self, RunSummary};
use handoff::eval::metrics::{self, TransitionMetrics};
use handoff::params::Preset;
use handoff::sim::operator::OperatorAction;
use handoff::sim::scenario::{RunSetup, Scenario};

/// Force differences below this are not told apart (a few times the F/T noise of 0.05 N).
const FORCE_RESOLUTION_N: f64 = 0.1;

/// Position swings below this are sensor-level wobble, not an oscillation.
const SWING_RESOLUTION_M: f64 = 1e-4;

/// Stable is not enough: a loop that rings on is not at rest. Counts the swings of the true
/// position over the last quarter of the run, well after the last action, with the library's
/// `metrics::count_swings`: a swing is a pass from more than half the resolution above the
/// tail's mean to more than half below it (or back), so each counts a travel over 0.1 mm.
fn assert_settles_without_ringing(samples: &[handoff::host::control_loop::Sample], what: &str) {
    let tail = &samples[samples.len() * 3 / 4..];
    for axis in 0..3 {
        let positions: Vec<f64> = tail.iter().map(|s| s.truth.unwrap().position_m[axis]).collect();
        let mean = positions.iter().sum::<f64>() / positions.len() as f64;
        let swings = metrics::count_swings(positions.iter().copied(), mean, SWING_RESOLUTION_M / 2.0);
        assert!(
            swings <= 2,
            "{what}: {swings} position swings over 0.1 mm on axis {axis} at the end"
        );
    }
}

fn setup(file: &str) -> RunSetup {
    RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped(file).unwrap(),
    }
}

fn run(setup: &RunSetup, kind: ControllerKind) -> RunSummary {
    experiments::run(setup, kind).unwrap().summary
}

fn first(summary: &RunSummary) -> &TransitionMetrics {
    summary.first().expect("the scenario switches to AutM")
}

#[test]
fn exp1_the_transition_at_rest_leaves_no_position_overshoot() {
    let s = setup("exp1.json");
    let proposed = run(&s, ControllerKind::Proposed);
    assert!(proposed.verdict.stable);
    let m = first(&proposed);
    assert!(m.position_overshoot_mm <= 0.5, "{} mm", m.position_overshoot_mm);
    let baseline = run(&s, ControllerKind::ForcePosition);
    assert!(baseline.verdict.stable, "the force-position baseline is stable in Exp1");
}

#[test]
fn exp1_switching_while_moving_overshoots_as_theorem_1_warns() {
    // The hand is still moving the robot at 1.5 s; Theorem 1 requires ẋ_m ≈ 0 at the switch.
    let mut s = setup("exp1.json");
    s.set("operator.actions.1.at_s=1.5").unwrap();
    let moving = run(&s, ControllerKind::Proposed);
    assert!(moving.verdict.stable);
    assert!(
        first(&moving).position_overshoot_mm > 5.0,
        "{}",
        first(&moving).position_overshoot_mm
    );
}

#[test]
fn exp2_the_proposed_scheme_loses_less_contact_force_and_keeps_its_error_within_5_percent() {
    let s = setup("exp2.json");
    let proposed = run(&s, ControllerKind::Proposed);
    let vac = run(&s, ControllerKind::Vac);
    assert!(proposed.verdict.stable && vac.verdict.stable);
    let (p, v) = (first(&proposed), first(&vac));
    assert!(
        p.force_drop_n.unwrap() <= 0.6 * v.force_drop_n.unwrap() + FORCE_RESOLUTION_N,
        "{:?} vs {:?}",
        p.force_drop_n,
        v.force_drop_n
    );
    assert!(
        p.steady_state_error_pct.unwrap() <= 5.0,
        "{:?}",
        p.steady_state_error_pct
    );
    assert!(p.steady_state_error_pct.unwrap() < v.steady_state_error_pct.unwrap());
}

#[test]
fn exp2_with_little_stiction_vac_drops_the_force_and_the_proposed_scheme_does_not() {
    // With 0.5 N of Coulomb friction on Z the carriage is free to yield when the hand lets go.
    let mut s = setup("exp2.json");
    s.set("plant.coulomb_friction_n.z=0.5").unwrap();
    s.set("plant.static_friction_n.z=0.5").unwrap();
    let (p, v) = (run(&s, ControllerKind::Proposed), run(&s, ControllerKind::Vac));
    let (pd, vd) = (first(&p).force_drop_n.unwrap(), first(&v).force_drop_n.unwrap());
    assert!(vd > 3.0, "vac drops {vd} N");
    assert!(pd <= 0.6 * vd, "proposed drops {pd} N, vac {vd} N");
    assert!(first(&p).settling_time_s.unwrap() < first(&v).settling_time_s.unwrap());
}

#[test]
fn exp2_the_robustness_grid_is_stable_and_the_proposed_scheme_never_loses_more_force() {
    for release in ["0.1", "0.3", "0.5"] {
        for stiffness in ["1e4", "5e4", "2e5"] {
            let mut s = setup("exp2.json");
            s.set(&format!("operator.release_time_s={release}")).unwrap();
            s.set(&format!("plant.platform.stiffness_n_per_m={stiffness}")).unwrap();
            let p = run(&s, ControllerKind::Proposed);
            let v = run(&s, ControllerKind::Vac);
            assert!(
                p.verdict.stable && v.verdict.stable,
                "release {release} s, stiffness {stiffness} N/m"
            );
            assert!(
                first(&p).force_drop_n.unwrap() <= first(&v).force_drop_n.unwrap() + FORCE_RESOLUTION_N,
                "release {release} s, stiffness {stiffness} N/m"
            );
        }
    }
}

#[test]
fn exp3_holds_position_and_contact_for_30_s_after_a_smooth_transition() {
    let s = setup("exp3.json");
    let proposed = run(&s, ControllerKind::Proposed);
    assert!(proposed.verdict.stable);
    let m = first(&proposed);
    // Switched at 9 s and back at 39 s; each switch lands on the next 2 ms sample.
    assert!(m.window_s >= 30.0 - 0.004, "AutM lasted {} s", m.window_s);
    assert!(m.position_overshoot_mm <= 0.5, "{} mm", m.position_overshoot_mm);
    assert!(m.force_overshoot_n.unwrap() <= 6.0, "{:?}", m.force_overshoot_n);
    assert!(m.settling_time_s.unwrap() <= 3.0, "{:?}", m.settling_time_s);
    assert!(
        m.steady_state_error_pct.unwrap() <= 5.0,
        "{:?}",
        m.steady_state_error_pct
    );
    assert!(
        m.min_contact_force_n.unwrap() > 0.5 * m.desired_force_n.unwrap(),
        "contact held: {:?}",
        m.min_contact_force_n
    );
}

#[test]
fn halving_the_plant_sub_step_changes_the_exp2_metrics_by_under_one_percent() {
    let coarse = setup("exp2.json");
    let mut fine = coarse.clone();
    fine.scenario.plant.substep_s = coarse.scenario.plant.substep_s / 2.0;
    for kind in [ControllerKind::Proposed, ControllerKind::Vac] {
        let (a, b) = (run(&coarse, kind), run(&fine, kind));
        let (a, b) = (first(&a), first(&b));
        let close = |x: f64, y: f64, scale: f64| (x - y).abs() <= 0.01 * scale;
        let force = a.settled_force_n.unwrap();
        assert!(
            close(a.settled_force_n.unwrap(), b.settled_force_n.unwrap(), force),
            "{kind}: settled force"
        );
        assert!(
            close(a.force_drop_n.unwrap(), b.force_drop_n.unwrap(), force),
            "{kind}: drop"
        );
        assert!(
            close(
                a.force_overshoot_n.unwrap(),
                b.force_overshoot_n.unwrap(),
                a.force_overshoot_n.unwrap().max(1.0)
            ),
            "{kind}: overshoot"
        );
        assert!(
            close(
                a.settling_time_s.unwrap(),
                b.settling_time_s.unwrap(),
                a.settling_time_s.unwrap().max(0.1)
            ),
            "{kind}: settling"
        );
    }
}

#[test]
fn each_baseline_is_stable_in_each_mode_on_its_own() {
    // The fair-comparison rule: guide in AgM only (no switch), and hold in AutM only (switch at once).
    for (file, kind) in [
        ("exp1.json", ControllerKind::ForcePosition),
        ("exp2.json", ControllerKind::Vac),
    ] {
        let mut agm_only = setup(file);
        agm_only
            .scenario
            .operator
            .actions
            .retain(|a| !matches!(a, OperatorAction::Switch { .. }));
        let agm = experiments::run(&agm_only, kind).unwrap();
        assert!(agm.summary.verdict.stable, "{kind} in AgM only");
        assert_settles_without_ringing(&agm.record.samples, &format!("{kind} in AgM only"));
        // AutM only: switch at once, then the operator pulls the holder's reference 50 mm along X and lets
        // go, so a hold that rings has something to ring from.
        let mut autm_only = setup(file);
        let start_x = autm_only.scenario.initial_position_m[0];
        autm_only.scenario.operator.actions = vec![
            OperatorAction::Switch {
                at_s: 0.01,
                release: false,
            },
            OperatorAction::Move {
                at_s: 1.0,
                axis: AxisName::X,
                to_m: start_x + 0.05,
                duration_s: 0.3,
            },
            OperatorAction::Release { at_s: 1.5 },
        ];
        let autm = experiments::run(&autm_only, kind).unwrap();
        assert!(autm.summary.verdict.stable, "{kind} in AutM only");
        assert_settles_without_ringing(&autm.record.samples, &format!("{kind} in AutM only"));
        let last = autm.record.samples.last().unwrap();
        let start = autm.record.samples[0].truth.unwrap().position_m;
        assert!(
            (last.truth.unwrap().position_m - start).norm() < 0.01,
            "{kind} holds its position in AutM"
        );
    }
}

/// The operator timing of the paper's protocol (`PAPER_TIMING`: no reaction delay, the release
/// time at which VAC drops the paper's 17.21 N) gives the paper's VAC drop on the estimate; the
/// proposed scheme still drops less, but about twice the paper's 5.20 N (11.0 N): no release
/// time reproduces both of the paper's figures at once (docs/operators.md).
#[test]
fn exp2_with_the_paper_timing_vac_drops_the_papers_17_n_and_the_proposed_scheme_less() {
    let timed = RunSetup {
        preset: Preset::paper(),
        scenario: experiments::PAPER_TIMING.apply(&Scenario::shipped("exp2.json").unwrap()),
    };
    assert_eq!(timed.scenario.operator.reaction_delay_s, 0.0);
    let vac = experiments::summarize_run(&timed, ControllerKind::Vac).unwrap();
    let vac_drop = vac.first_estimated().unwrap().force_drop_n.unwrap();
    assert!((vac_drop - 17.21).abs() < 0.1, "VAC drops {vac_drop} N on the estimate");
    let proposed = experiments::summarize_run(&timed, ControllerKind::Proposed).unwrap();
    let proposed_drop = proposed.first_estimated().unwrap().force_drop_n.unwrap();
    assert!(
        proposed_drop < vac_drop - 5.0 && proposed_drop > 5.20,
        "the proposed scheme drops {proposed_drop} N on the estimate"
    );
}
