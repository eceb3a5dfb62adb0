//! The Identify and Suggest gains windows driven through the real UI (kittest): fields set,
//! buttons clicked, the worker threads waited for with tiny budgets and a short log; the
//! assertions read what reached the app and the control loop.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use handoff::control::ControllerKind;
use handoff::eval::experiments;
use handoff::params::{CONTROLLER_SPECS, Preset};
use handoff::sim::plant::{Integrator, PlantParams};
use handoff::sim::scenario::{RunSetup, Scenario};

use super::app::{Action, HandoffApp};
use super::panels::tuning;
use super::tests::{harness_of, settle};

fn harness() -> Harness<'static, HandoffApp> {
    harness_of(1400.0, 900.0, 0.25)
}

/// Steps frames until `done` holds (the jobs run on their own threads meanwhile).
fn wait_for(
    harness: &mut Harness<'static, HandoffApp>,
    what: &str,
    timeout: Duration,
    done: impl Fn(&HandoffApp) -> bool,
) {
    let started = Instant::now();
    while !done(harness.state()) {
        assert!(started.elapsed() < timeout, "{what}: not within {timeout:?}");
        std::thread::sleep(Duration::from_millis(20));
        harness.step();
    }
}

/// The excitation scenario's plant: the base the fit starts from.
fn base_plant() -> PlantParams {
    Scenario::shipped("excitation.json").unwrap().plant
}

/// A `run --csv` log of the first `duration_s` of the excitation scenario on `truth`.
fn excitation_log(dir: &Path, truth: PlantParams, duration_s: f64) -> PathBuf {
    let mut scenario = Scenario::shipped("excitation.json").unwrap();
    scenario.plant = truth;
    scenario.duration_s = duration_s;
    let setup = RunSetup {
        preset: Preset::paper(),
        scenario,
    };
    let outcome = experiments::run(&setup, ControllerKind::Proposed).expect("the excitation runs");
    let path = dir.join("log.csv");
    outcome.record.write_csv(&path, None).unwrap();
    path
}

/// The app on the excitation plant with the Identify window open on a 4 s log of a machine
/// whose masses are 25 % above it.
fn identify_on_heavier_machine(dir: &Path) -> (Harness<'static, HandoffApp>, PlantParams) {
    let base = base_plant();
    let mut truth = base;
    truth.moving_mass_kg *= 1.25;
    let log = excitation_log(dir, truth, 4.0);
    let mut harness = harness();
    harness.state_mut().apply(Action::ApplyPlant(Box::new(base)));
    settle(&mut harness, 2);
    harness.get_by_label("Identify…").click();
    // A window lays itself out in its first frame and shows from the next.
    settle(&mut harness, 2);
    harness.state_mut().fit.identify.log_path = log.display().to_string();
    (harness, truth)
}

/// "Record excitation" runs the excitation on the simulated gantry and writes its log where the
/// Log field points; the window names the file and the sample count, and Fit then reads it.
#[test]
fn record_excitation_writes_the_log_the_window_then_fits() {
    let dir = tempfile::tempdir().unwrap();
    let mut harness = harness();
    harness.get_by_label("Identify…").click();
    settle(&mut harness, 2);
    let path = dir.path().join("recorded.csv");
    harness.state_mut().fit.identify.log_path = path.display().to_string();
    harness.get_by_label("Record excitation").click();
    harness.step();
    wait_for(&mut harness, "the recording", Duration::from_secs(240), |app| {
        !app.fit.identify.running()
    });
    let panel = &harness.state().fit.identify;
    let recorded = panel
        .recorded
        .as_ref()
        .unwrap_or_else(|| panic!("nothing recorded: {:?}", panel.note));
    let duration_s = Scenario::shipped("excitation.json").unwrap().duration_s;
    let sample_time_s = Preset::paper().controller.sample_time_s;
    assert_eq!(recorded.samples, (duration_s / sample_time_s).round() as usize);
    let trace = handoff::fit::identify::Trace::load(&path, &Default::default())
        .unwrap()
        .1;
    assert_eq!(trace.len(), recorded.samples);
    let note = panel.note.as_ref().unwrap();
    assert!(
        !note.is_error && note.text.contains(&recorded.samples.to_string()),
        "{note:?}"
    );
    assert!(note.text.contains("recorded.csv"), "{note:?}");
    harness.get_by_label_contains(&format!("last: {} samples", recorded.samples));
}

#[test]
fn identify_fits_the_ticked_masses_and_apply_restarts_the_run_on_the_fitted_plant() {
    let dir = tempfile::tempdir().unwrap();
    let (mut harness, truth) = identify_on_heavier_machine(dir.path());
    let base = base_plant();
    // Through the window: untick the friction fields ticked by default, keep the masses.
    harness.get_by_label("viscous_friction_ns_per_m").click();
    settle(&mut harness, 2);
    // The Friction group is below Drives in the list's scroll area: fold Drives away first.
    harness.get_by_label("Drives (1 ticked)").click();
    settle(&mut harness, 2);
    harness.get_by_label("coulomb_friction_n").click();
    settle(&mut harness, 2);
    let chosen: Vec<&str> = harness.state().fit.identify.chosen.keys().copied().collect();
    assert_eq!(chosen, ["moving_mass_kg"]);
    harness.get_by_label("Friction (0 ticked)");
    harness.state_mut().fit.identify.max_iterations = 40;
    // A few global starts: the CI's budget (the window's default is the CLI's 48).
    harness.state_mut().fit.identify.global_starts = 4;
    harness.get_by_label("Fit").click();
    harness.step();
    wait_for(&mut harness, "the fit", Duration::from_secs(240), |app| {
        !app.fit.identify.running()
    });

    let panel = &harness.state().fit.identify;
    assert!(panel.note.as_ref().is_some_and(|n| !n.is_error), "{:?}", panel.note);
    let fitted = panel.result.as_ref().expect("a result is shown");
    let keys: Vec<&str> = fitted.identification.values.iter().map(|v| v.key.as_str()).collect();
    assert_eq!(
        keys,
        [
            "plant.moving_mass_kg.x",
            "plant.moving_mass_kg.y",
            "plant.moving_mass_kg.z"
        ]
    );
    let plant = fitted.identification.fitted_plant;
    for axis in 0..3 {
        let (b, f, t) = (
            base.moving_mass_kg[axis],
            plant.moving_mass_kg[axis],
            truth.moving_mass_kg[axis],
        );
        println!("mass {axis}: base {b} fitted {f:.3} truth {t}");
        assert!(
            (f - t).abs() < 0.5 * (b - t).abs(),
            "axis {axis}: fitted {f}, truth {t}, base {b}"
        );
        let r = &fitted.identification.residuals[axis];
        assert!(r.rms_after_m < r.rms_before_m, "{r:?}");
        assert!(!fitted.logged_mm[axis].is_empty());
        assert_eq!(fitted.replayed_mm[axis].len(), fitted.logged_mm[axis].len());
        assert_eq!(fitted.base_mm[axis].len(), fitted.logged_mm[axis].len());
    }
    harness.get_by_label_contains("plant.moving_mass_kg.z");
    // The replay plots are readable: a plot area of at least 120 px each (about 60 before).
    settle(&mut harness, 1);
    for axis in 0..3 {
        let area: egui::Rect = harness
            .ctx
            .data(|d| d.get_temp(egui::Id::unique(("identify replay area", axis))))
            .expect("the replay plot was drawn");
        assert!(area.height() >= 120.0, "axis {axis}: {area:?}");
    }

    let generation = harness.state().views.generation;
    harness.get_by_label("Apply fitted plant").click();
    settle(&mut harness, 3);
    let app = harness.state();
    assert_eq!(app.plant, plant, "the plant knobs hold the fitted plant");
    assert_eq!(app.plant_reference, plant, "and revert to it");
    assert!(app.views.generation > generation, "a new run started");
    assert!(
        app.views
            .latest
            .is_some_and(|t| t.rig_generation == app.views.generation)
    );
}

#[test]
fn cancel_stops_a_fit_and_leaves_the_plant_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let (mut harness, _) = identify_on_heavier_machine(dir.path());
    let plant = harness.state().plant;
    // The three default fields and a budget that would take minutes.
    harness.state_mut().fit.identify.max_iterations = 10_000;
    harness.get_by_label("Fit").click();
    harness.step();
    wait_for(
        &mut harness,
        "the first cost evaluations",
        Duration::from_secs(60),
        |app| app.fit.identify.evaluations().is_some_and(|n| n >= 10),
    );
    harness.get_by_label("Cancel").click();
    let cancelled_at = Instant::now();
    harness.step();
    wait_for(&mut harness, "the cancel", Duration::from_secs(60), |app| {
        !app.fit.identify.running()
    });
    println!("the fit stopped {:?} after Cancel", cancelled_at.elapsed());
    let app = harness.state();
    let note = app.fit.identify.note.as_ref().expect("a note");
    assert!(note.text.starts_with("cancelled after"), "{note:?}");
    assert!(app.fit.identify.result.is_none());
    assert_eq!(app.plant, plant);
    assert!(harness.query_by_label("Apply fitted plant").is_none());
}

/// The Suggest gains window open on its defaults (α_t,z and t_t on Exp. 2) without a grid.
fn suggest_on_exp2(budget: u64) -> Harness<'static, HandoffApp> {
    let mut harness = harness();
    harness.state_mut().settings.gain_ramp_s = 0.1;
    settle(&mut harness, 2);
    harness.get_by_label("Suggest gains…").click();
    settle(&mut harness, 2);
    let panel = &mut harness.state_mut().fit.suggest;
    panel.grid_text.clear();
    panel.budget = budget;
    harness.step();
    harness
}

#[test]
fn suggest_gains_finds_a_better_set_applies_it_with_the_ramp_and_saves_it_as_a_preset() {
    let mut harness = suggest_on_exp2(3);
    harness.get_by_label("Run").click();
    harness.step();
    assert!(harness.state().fit.suggest.running());
    wait_for(&mut harness, "the search", Duration::from_secs(300), |app| {
        !app.fit.suggest.running()
    });

    let panel = &harness.state().fit.suggest;
    assert!(panel.note.as_ref().is_some_and(|n| !n.is_error), "{:?}", panel.note);
    let suggestion = panel.result.as_ref().expect("a result is shown");
    let r = &suggestion.result;
    assert!(!r.cancelled && r.evaluations == 3, "{} evaluations", r.evaluations);
    let (before, after) = (r.before.worst_cost.unwrap(), r.after.worst_cost.unwrap());
    println!("worst-case cost {before} → {after}");
    assert!(
        after < before,
        "exp2 has a better t_t within 3 candidates: {before} → {after}"
    );
    let suggested = r.preset.controller;
    let keys = suggestion.keys.clone();
    let values: Vec<f64> = keys
        .iter()
        .map(|k| tuning::element(CONTROLLER_SPECS, &suggested, k))
        .collect();
    let running = harness.state().status.params.unwrap();
    assert!(
        keys.iter()
            .zip(&values)
            .any(|(k, v)| tuning::element(CONTROLLER_SPECS, &running, k) != *v),
        "the suggestion differs from the running set"
    );
    harness.get_by_label_contains("Worst-case cost on exp2");

    harness.get_by_label("Apply with ramp").click();
    // Sent by this frame, taken by the control loop in the next.
    settle(&mut harness, 2);
    assert!(harness.state().status.ramping, "the gains ramp");
    settle(&mut harness, 10);
    let app = harness.state();
    let running = app.status.params.unwrap();
    for (key, value) in keys.iter().zip(&values) {
        assert_eq!(
            tuning::element(CONTROLLER_SPECS, &app.params, key),
            *value,
            "{key:?} edited"
        );
        assert_eq!(
            tuning::element(CONTROLLER_SPECS, &running, key),
            *value,
            "{key:?} running"
        );
    }
    assert!(!app.status.ramping);

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tuned.json");
    harness.state_mut().fit.suggest.preset_path = path.display().to_string();
    harness.get_by_label("Save as preset…").click();
    harness.step();
    let saved = Preset::load(&path).expect("a preset `run --preset` loads");
    assert_eq!(saved.controller, suggested);
    assert_eq!(saved.name, "tuned");
    let note = harness.state().fit.suggest.note.clone().unwrap();
    assert!(!note.is_error && note.text.contains("tuned.json"), "{note:?}");
}

#[test]
fn a_quick_search_runs_on_four_verlet_sub_steps_and_shows_costs_rerun_on_the_scenarios_plant() {
    let mut harness = suggest_on_exp2(3);
    harness.get_by_label("Quick search").click();
    harness.step();
    assert!(harness.state().fit.suggest.quick_search);
    harness.get_by_label("Run").click();
    harness.step();
    wait_for(&mut harness, "the search", Duration::from_secs(300), |app| {
        !app.fit.suggest.running()
    });
    let panel = &harness.state().fit.suggest;
    let r = &panel.result.as_ref().expect("a result is shown").result;
    let step_s = r.search.plant_substep_s.expect("a coarse search");
    let sample_s = harness.state().params.sample_time_s;
    assert_eq!(
        (sample_s / step_s).ceil(),
        handoff::fit::tune::QUICK_SEARCH_SUBSTEPS,
        "4 plant sub-steps a sample"
    );
    let shipped_s = Scenario::shipped("exp2.json").unwrap().plant.substep_s;
    assert!(step_s > shipped_s, "coarser than the scenario's plant ({shipped_s} s)");
    assert_eq!(r.search.plant_integrator, Some(Integrator::VelocityVerlet));
    assert!(!r.verified.is_empty());
    let cheapest_rerun = r
        .verified
        .iter()
        .filter_map(|v| v.cost)
        .chain(r.before.worst_cost)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(r.after.worst_cost, Some(cheapest_rerun));
    harness.get_by_label_contains("were run again on the scenario's plant");
}

#[test]
fn cancel_stops_a_gain_search_and_keeps_the_best_so_far() {
    let mut harness = suggest_on_exp2(1000);
    harness.get_by_label("Run").click();
    harness.step();
    wait_for(&mut harness, "the first candidate", Duration::from_secs(120), |app| {
        app.fit.suggest.progress().is_some_and(|p| p.evaluations >= 1)
    });
    harness.get_by_label("Cancel").click();
    harness.step();
    wait_for(&mut harness, "the cancel", Duration::from_secs(120), |app| {
        !app.fit.suggest.running()
    });
    let suggestion = harness
        .state()
        .fit
        .suggest
        .result
        .as_ref()
        .expect("the best so far is shown");
    let r = &suggestion.result;
    assert!(r.cancelled);
    assert!(
        r.evaluations >= 1 && r.evaluations < 1000,
        "{} evaluations",
        r.evaluations
    );
    assert!(r.after.worst_cost.is_some(), "a feasible best is kept");
    assert!(
        harness
            .state()
            .fit
            .suggest
            .note
            .as_ref()
            .unwrap()
            .text
            .contains("cancelled")
    );
}

#[test]
fn suggest_gains_lists_its_ticked_gains_with_their_bounds_and_says_what_its_cost_minimises() {
    let mut harness = harness();
    settle(&mut harness, 2);
    harness.get_by_label("Suggest gains…").click();
    settle(&mut harness, 2);
    // The defaults (α_t,z and t_t) one a line with the bounds typed for them.
    harness.get_by_label("Gains the search moves (2)");
    harness.get_by_label_contains("0..0.2");
    harness.get_by_label_contains("0.05..1");
    harness.get_by_label_contains("The search minimises the worst case");
    harness.get_by_label_contains("1 · force drop [N] + 1 · force overshoot [N] + 1 · settling time [s]");
    // A weight changed shows in the formula.
    harness.state_mut().fit.suggest.objective.position = 2.5;
    settle(&mut harness, 1);
    harness.get_by_label_contains("2.5 · position overshoot [mm]");
    // "untick" takes a gain out of the search.
    harness.get_all_by_label("untick").next().unwrap().click();
    settle(&mut harness, 2);
    assert_eq!(harness.state().fit.suggest.picks.len(), 1);
    harness.get_by_label("Gains the search moves (1)");
}
