//! Compare mode driven through the real UI (kittest): the compare demo with its three runs and
//! caption, a compared run unticked, and the CSV of a compared run.

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use handoff::eval::history::{Channel, History};
use handoff::eval::record::AxisChannel;

use super::app::{Action, HandoffApp};
use super::panels::commands::RunKind;
use super::panels::compare::Compared;
use super::panels::demo::COMPARE_DEMO;
use super::tests::{harness_of, pressing_fit_over, settle};

const CONTACT: Channel = Channel::Axis(AxisChannel::TrueContactForce);

/// The compare demo started from the top bar's Demos menu, as a user starts it.
fn compare_demo(width: f32, height: f32) -> Harness<'static, HandoffApp> {
    let mut harness = harness_of(width, height, 0.25);
    settle(&mut harness, 2);
    harness.get_by_label("Demos").click();
    settle(&mut harness, 2);
    harness
        .get_by_label(&format!("{}: {}", COMPARE_DEMO.label, COMPARE_DEMO.story))
        .click();
    settle(&mut harness, 2);
    harness
}

/// Steps until the main run has reached `until_s`, 50 samples a frame.
fn play_until(harness: &mut Harness<'static, HandoffApp>, until_s: f64) {
    harness.state_mut().manual_steps_per_frame = 50;
    super::tests::play_until(harness, until_s);
}

/// The true contact force's drop and overshoot after the latest switch, as the metrics panel
/// (and `handoff run`) measure them: (main run's, then each compared run's).
fn true_drops_and_overshoots(harness: &mut Harness<'static, HandoffApp>) -> Vec<(f64, f64)> {
    let app = harness.state_mut();
    let views = &mut app.views;
    let twins: Vec<(&History, Compared)> = views.twin_histories.iter().zip(app.compared.iter().copied()).collect();
    let metrics = &mut views.metrics;
    metrics.refresh(&views.history, &twins, &app.params, None, true);
    std::iter::once(&metrics.main_both)
        .chain(metrics.twins.iter().map(|(_, m)| m))
        .map(|m| {
            let truth = m.truth.as_ref().expect("a simulated run has the truth");
            (truth.force_drop_n.unwrap(), truth.force_overshoot_n.unwrap())
        })
        .collect()
}

#[test]
fn the_compare_demo_starts_with_three_runs_and_shows_the_drop_the_overshoot_and_the_handover_in_the_true_force() {
    let mut harness = compare_demo(1280.0, 720.0);
    {
        let app = harness.state();
        assert_eq!(app.run, RunKind::Demo(COMPARE_DEMO.id));
        assert_eq!(app.compared, [Compared::ProposedExtended, Compared::Vac]);
        assert_eq!(app.settings.compare, app.compared);
        assert_eq!(app.views.twin_histories.len(), 2, "two twins beside the main run");
        assert_eq!(app.main_run_name(), "proposed/paper");
    }
    harness.get_by_label_contains("Watch the true contact force");
    play_until(&mut harness, 9.0);
    harness.get_by_label("proposed/paper: contact force");
    harness.get_by_label("proposed/paper: F_en (est.)");
    // A compared run: one legend entry a plot for its lines (solid true, dashed estimated).
    for run in ["proposed/extended run", "vac run"] {
        // The pressing view, the positions, B_d and Φ (the hand's plot is the main run's).
        assert_eq!(
            harness.query_all_by_label(run).count(),
            4,
            "{run} in every plot it is drawn in"
        );
    }
    harness.get_by_label_contains("compared runs: solid true, dashed est.");
    // What the caption says, on the true contact force (the plant's, not an estimate).
    let measured = true_drops_and_overshoots(&mut harness);
    let [(_, paper_overshoot), (ext_drop, ext_overshoot), (vac_drop, _)] = measured[..] else {
        panic!("three runs: {measured:?}")
    };
    assert!(vac_drop > 4.0, "vac's contact force drops {vac_drop} N");
    assert!(paper_overshoot > 5.0, "the paper scheme overshoots {paper_overshoot} N");
    assert!(
        ext_drop.max(ext_overshoot) < 0.3,
        "the extended scheme hands over: drop {ext_drop} N, overshoot {ext_overshoot} N"
    );
    let history = &harness.state().views.history;
    // Visible without zooming: in the fitted pressing view each effect spans a fifth of it.
    let (first, end) = (history.first_time_s().unwrap(), history.last_time_s().unwrap());
    let ([y_lo, y_hi], _) = pressing_fit_over(harness.state(), first, end);
    for (what, size) in [("vac's drop", vac_drop), ("the paper's overshoot", paper_overshoot)] {
        assert!(
            size / (y_hi - y_lo) > 0.2,
            "{what}: {size} N of a {y_lo}..{y_hi} N plot"
        );
    }
}

#[test]
fn unticking_a_compared_run_removes_its_run_and_its_curves() {
    let mut harness = compare_demo(1920.0, 1080.0);
    play_until(&mut harness, 1.0);
    harness.get_all_by_label("vac run").next().expect("vac's curves");
    harness.get_by_label("vac").click();
    settle(&mut harness, 3);
    let app = harness.state();
    assert_eq!(app.settings.compare, [Compared::ProposedExtended]);
    assert_eq!(app.compared, [Compared::ProposedExtended]);
    assert_eq!(app.views.twin_histories.len(), 1);
    assert_eq!(
        harness.query_all_by_label("vac run").count(),
        0,
        "vac's curves are gone"
    );
    harness
        .get_all_by_label("proposed/extended run")
        .next()
        .expect("the other run's curves stay");
    // Ticked again, it runs again.
    harness.get_by_label("vac").click();
    settle(&mut harness, 3);
    assert_eq!(harness.state().compared, [Compared::ProposedExtended, Compared::Vac]);
    harness.get_all_by_label("vac run").next().expect("vac's curves again");
}

#[test]
fn the_csv_of_a_compared_run_carries_each_compared_runs_columns_named_by_run() {
    let mut harness = compare_demo(1280.0, 720.0);
    play_until(&mut harness, 3.0);
    let path = std::env::temp_dir().join(format!("handoff-compare-{}.csv", std::process::id()));
    harness.state_mut().apply(Action::ExportCsv {
        path: path.clone(),
        range_s: None,
    });
    let text = std::fs::read_to_string(&path).expect("the CSV is written");
    std::fs::remove_file(&path).ok();
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let main = column("F_en_true_z [N]");
    let extended = column("proposed/extended:F_en_true_z [N]");
    let vac = column("vac:F_en_true_z [N]");
    column("vac:mode");
    column("proposed/extended:phi [-]");
    let app = harness.state();
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), app.views.history.len());
    // Every run's value in a row is that run's sample at the row's time.
    let row = &rows[rows.len() - 1];
    let t: f64 = row[0].parse().unwrap();
    for (index, history) in [
        (main, &app.views.history),
        (extended, &app.views.twin_histories[0]),
        (vac, &app.views.twin_histories[1]),
    ] {
        let recorded = history.value(CONTACT, 2, history.nearest_index(t).unwrap());
        let written: f64 = row[index].parse().unwrap();
        assert!(
            (written - recorded).abs() < 1e-4,
            "column {}: {written} vs {recorded}",
            header[index]
        );
    }
}
