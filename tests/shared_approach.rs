//! Runs that differ only in the platform's contact law simulate their approach once and fork
//! (`eval::shared_approach`): every run's summary is still the one its own run from the start
//! gives, to the bit.

use handoff::control::ControllerKind;
use handoff::eval::experiments::{self, RunSummary};
use handoff::eval::shared_approach::summarize_runs;
use handoff::params::Preset;
use handoff::sim::scenario::{RunSetup, Scenario};

fn setup(scenario: &str, assignments: &[&str]) -> RunSetup {
    let mut setup = RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped(scenario).unwrap(),
    };
    for assignment in assignments {
        setup.set(assignment).unwrap();
    }
    setup
}

/// A summary as JSON without the times it took, which differ from run to run.
fn results_of(summary: &RunSummary) -> serde_json::Value {
    let mut value = serde_json::to_value(summary).unwrap();
    let object = value.as_object_mut().unwrap();
    object.remove("wall_time_s");
    object.remove("cpu_time_s");
    value
}

fn assert_each_summary_is_its_own_runs(setups: &[RunSetup], kind: ControllerKind) {
    let shared = summarize_runs(setups, kind);
    assert_eq!(shared.len(), setups.len());
    for (setup, shared) in setups.iter().zip(&shared) {
        let alone = experiments::summarize_run(setup, kind).unwrap();
        let shared = shared.as_ref().unwrap();
        assert_eq!(
            results_of(shared),
            results_of(&alone),
            "{:?}",
            setup.scenario.plant.platform
        );
    }
}

#[test]
fn runs_that_differ_in_the_contact_stiffness_damping_and_friction_give_their_own_runs_summaries() {
    let setups = [
        setup("exp2.json", &["plant.platform.stiffness_n_per_m=3e4"]),
        setup("exp2.json", &[]),
        setup(
            "exp2.json",
            &[
                "plant.platform.stiffness_n_per_m=8e4",
                "plant.platform.damping_s_per_m=0.5",
            ],
        ),
        setup("exp2.json", &["plant.platform.friction_coefficient=0.6"]),
    ];
    // The summaries differ: the law does matter once the tool is on the part.
    let forces: Vec<Option<f64>> = summarize_runs(&setups, ControllerKind::Proposed)
        .iter()
        .map(|s| s.as_ref().unwrap().first().unwrap().force_overshoot_n)
        .collect();
    assert!(forces[0] != forces[1] && forces[1] != forces[2], "{forces:?}");
    assert_each_summary_is_its_own_runs(&setups, ControllerKind::Proposed);
}

#[test]
fn runs_that_differ_in_more_than_the_contact_law_run_apart_and_keep_their_order() {
    let setups = [
        setup("exp2.json", &["plant.platform.stiffness_n_per_m=3e4"]),
        setup("exp2.json", &["operator.actions.1.force_n=14"]),
        setup("exp2.json", &[]),
        setup(
            "exp2.json",
            &["operator.actions.1.force_n=14", "plant.platform.stiffness_n_per_m=8e4"],
        ),
        setup("exp2.json", &["plant.platform.height_m=0.049"]),
    ];
    assert_each_summary_is_its_own_runs(&setups, ControllerKind::Vac);
}

#[test]
fn runs_that_never_reach_the_platform_share_the_whole_run() {
    // Exp2 cut short before the tool reaches the part (at about 2.6 s), and Exp1 without one.
    let setups = [
        setup("exp2.json", &["duration_s=2.2", "plant.platform.stiffness_n_per_m=3e4"]),
        setup("exp2.json", &["duration_s=2.2", "plant.platform.stiffness_n_per_m=8e4"]),
        setup("exp1.json", &["plant.platform.stiffness_n_per_m=3e4"]),
        setup("exp1.json", &["plant.platform.stiffness_n_per_m=8e4"]),
    ];
    assert_each_summary_is_its_own_runs(&setups, ControllerKind::Proposed);
}
