//! Transition metrics of the latest switch to AutM, as they develop.
//!
//! `handoff::eval::metrics::transitions` runs on the window since that switch, rebuilt from the history,
//! a few times per second (not every frame) and on the GUI thread (not the control thread).
//! The window is capped so a long AutM hold does not grow the work without bound.

use eframe::egui;
use std::time::{Duration, Instant};

use egui::Ui;
use handoff::control::{ControllerKind, Mode};
use handoff::eval::metrics::{TransitionMetrics, transitions};
use handoff::eval::verdict::force_tolerance_n;
use handoff::params::ControllerParams;

use handoff::eval::history::History;

use super::compare::Compared;

/// A row of the metrics table: its label and how to format the value.
type MetricRow = (&'static str, fn(&TransitionMetrics) -> String);

const REFRESH: Duration = Duration::from_millis(250);
/// Longest window after a switch the metrics look at.
const MAX_WINDOW_S: f64 = 30.0;

/// The metrics of one run from both measures: the true plant signals (a simulation only) and the
/// paper's (the measured position and the observer's F̂_en).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BothMeasures {
    pub truth: Option<TransitionMetrics>,
    pub estimate: Option<TransitionMetrics>,
}

#[derive(Default)]
pub struct MetricsPanel {
    /// The primary measure: the truth where there is one, else the estimate.
    pub main: Option<TransitionMetrics>,
    /// Both measures, for the table.
    pub main_both: BothMeasures,
    /// Each compared run's, in the order of its twins.
    pub twins: Vec<(Compared, BothMeasures)>,
    last_refresh: Option<Instant>,
    /// The history length and time cursor seen at the last refresh, to skip work when nothing
    /// changed.
    last_len: usize,
    last_until: Option<f64>,
}

/// The metrics of the latest switch to AutM up to `until_s` (the time cursor; the newest sample
/// without one), over the samples up to there.
fn latest_window(
    history: &History,
    params: &ControllerParams,
    kind: ControllerKind,
    until_s: Option<f64>,
) -> BothMeasures {
    let until = until_s.unwrap_or(f64::INFINITY);
    let found = history
        .switches
        .iter()
        .rev()
        .filter(|&&(i, _)| history.sample(i).time_s <= until)
        .find(|(_, m)| *m == Mode::Autonomous);
    let Some(&(start, _)) = found else {
        return BothMeasures::default();
    };
    let start_time = history.sample(start).time_s;
    let range = history.index_range(start_time, (start_time + MAX_WINDOW_S).min(until));
    // The metrics window ends at the next switch; include it so a switch back closes the window.
    let mut samples = history.samples(range);
    // A fault stop leaves gaps (NaN) in the controller's channels (see `history::for_display`):
    // the metrics cover the window up to the fault.
    let until_fault = samples
        .iter()
        .position(|s| !s.controller.phi.is_finite())
        .unwrap_or(samples.len());
    samples.truncate(until_fault);
    let params = kind.effective_params(params);
    // One meter gives both measures: the window's samples are read once.
    let [truth, estimate] = transitions(&samples, &params);
    BothMeasures {
        truth: history.has_truth.then(|| truth.into_iter().next()).flatten(),
        estimate: estimate.into_iter().next(),
    }
}

impl BothMeasures {
    fn primary(&self) -> Option<TransitionMetrics> {
        self.truth.clone().or(self.estimate.clone())
    }
}

impl MetricsPanel {
    /// Recomputes at most every [`REFRESH`].
    pub fn refresh(
        &mut self,
        history: &History,
        twins: &[(&History, Compared)],
        params: &ControllerParams,
        until_s: Option<f64>,
        force: bool,
    ) {
        let unchanged = self.last_len == history.len() && self.last_until == until_s;
        // A moved time cursor is answered at once: the operator is looking at it.
        let cursor_moved = self.last_until != until_s;
        if !force && !cursor_moved && (self.last_refresh.is_some_and(|t| t.elapsed() < REFRESH) || unchanged) {
            return;
        }
        self.last_refresh = Some(Instant::now());
        self.last_len = history.len();
        self.last_until = until_s;
        self.main_both = latest_window(history, params, ControllerKind::Proposed, until_s);
        self.twins = twins
            .iter()
            .map(|&(h, compared)| {
                let own = compared.own_params().unwrap_or(*params);
                (compared, latest_window(h, &own, compared.kind(), until_s))
            })
            .collect();
        self.main = self.main_both.primary();
    }

    /// The tables, the main run's titled `main_name` ("proposed/paper").
    pub fn show(&self, ui: &mut Ui, main_name: &str) {
        ui.heading("Transition metrics");
        if self.main.is_none() {
            ui.weak("Switch to AutM to see the metrics of the transition.");
            return;
        }
        let both = self.main_both.truth.is_some() && self.main_both.estimate.is_some();
        let rows: [MetricRow; 8] = [
            ("switch at", |m| number(m.switch_time_s, 3, "s")),
            ("window", |m| opt(Some(m.window_s), "s")),
            ("position overshoot", |m| opt(Some(m.position_overshoot_mm), "mm")),
            ("contact force at switch", |m| opt(m.contact_force_at_switch_n, "N")),
            ("force drop", |m| opt(m.force_drop_n, "N")),
            ("force overshoot", |m| opt(m.force_overshoot_n, "N")),
            ("settling time", |m| opt(m.settling_time_s, "s")),
            ("steady-state error", |m| {
                match (m.steady_state_error_n, m.steady_state_error_pct) {
                    (Some(n), Some(p)) if n.is_finite() && p.is_finite() => format!("{n:.2} N ({p:.1} %)"),
                    _ => "–".into(),
                }
            }),
        ];
        // One table per controller (narrow enough for the panel): a column per measure.
        let mut tables = vec![(main_name.to_string(), &self.main_both)];
        for (compared, measures) in &self.twins {
            tables.push((format!("{} (compared)", compared.name()), measures));
        }
        for (title, measures) in tables {
            ui.strong(&title);
            egui::Grid::new(("metrics", title.clone()))
                .striped(true)
                .num_columns(if both { 3 } else { 2 })
                .show(ui, |ui| {
                    if both {
                        ui.label("");
                        ui.weak("true");
                        ui.weak("estimate");
                        ui.end_row();
                    }
                    let text = |x: &Option<TransitionMetrics>, value: fn(&TransitionMetrics) -> String| {
                        x.as_ref().map_or("–".into(), value)
                    };
                    for (name, value) in rows {
                        ui.label(name);
                        if both {
                            ui.monospace(text(&measures.truth, value));
                            ui.monospace(text(&measures.estimate, value));
                        } else {
                            ui.monospace(text(&measures.truth.clone().or(measures.estimate.clone()), value));
                        }
                        ui.end_row();
                    }
                });
        }
        on_target_line(ui, &self.main_both);
        if both {
            ui.weak(format!(
                "true: the plant's signals; estimate: the paper's measure (measured x, the observer's F_en). The window grows until the next switch (at most {MAX_WINDOW_S:.0} s)."
            ));
        } else {
            ui.weak(format!(
                "From the measured position and the observer's estimate F_en; the window grows until the next switch (at most {MAX_WINDOW_S:.0} s)."
            ));
        }
    }
}

/// Whether the part got the force the controller believes it gives (the verdict's on-target
/// check on the contact force, see docs/verdicts.md): both figures side by side.
fn on_target_line(ui: &mut Ui, measures: &BothMeasures) {
    let believed = measures.estimate.as_ref().and_then(|m| m.settled_force_n);
    let desired = measures.estimate.as_ref().and_then(|m| m.desired_force_n);
    let (Some(believed), Some(desired)) = (believed, desired) else {
        return;
    };
    match measures.truth.as_ref().and_then(|m| m.settled_force_n) {
        None => {
            ui.label(format!(
                "On target: unknown (no truth). The controller believes {believed:.1} N (F_d {desired:.1} N)."
            ));
        }
        Some(gets) => {
            let on = (gets - desired.abs()).abs() <= force_tolerance_n(desired);
            let text =
                format!("the controller believes {believed:.1} N; the part gets {gets:.1} N (F_d {desired:.1} N)");
            if on {
                ui.label(format!("On target: {text}."));
            } else {
                ui.colored_label(ui.visuals().error_fg_color, format!("OFF TARGET: {text}."));
            }
        }
    }
}

/// A value with two decimals, "–" when there is none.
fn opt(value: Option<f64>, unit: &str) -> String {
    value.map_or("–".into(), |v| number(v, 2, unit))
}

/// "–" for a value that is not a number (no sample to compute it from), never "NaN".
fn number(value: f64, decimals: usize, unit: &str) -> String {
    if value.is_finite() {
        format!("{value:.decimals$} {unit}")
    } else {
        "–".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gui::app::{Action, HandoffApp, Settings};
    use handoff::params::Preset;

    fn finite(value: Option<f64>) -> bool {
        value.is_none_or(f64::is_finite)
    }

    #[test]
    fn a_fault_stop_inside_the_window_gives_no_nan() {
        let mut app = HandoffApp::new(Settings::default(), Preset::paper(), "paper".into(), false).unwrap();
        // Exp2: the scripted operator presses on the platform and switches to AutM.
        app.apply(Action::StartDemo("exp2.json"));
        app.manual_steps_per_frame = 50;
        let switched = |app: &HandoffApp| app.views.history.switches.iter().any(|&(_, m)| m == Mode::Autonomous);
        for _ in 0..2000 {
            if switched(&app) {
                break;
            }
            app.poll_runtime();
        }
        assert!(switched(&app), "Exp2 switches to AutM");
        for _ in 0..10 {
            app.poll_runtime();
        }
        app.apply(Action::EmergencyStop);
        for _ in 0..20 {
            app.poll_runtime();
        }
        assert!(app.status.fault.is_some());
        app.views
            .metrics
            .refresh(&app.views.history, &[], &app.params, None, true);
        let m = app.views.metrics.main.expect("the switch's window has metrics");
        assert!(m.switch_time_s.is_finite() && m.window_s.is_finite() && m.position_overshoot_mm.is_finite());
        for value in [
            m.contact_force_at_switch_n,
            m.force_drop_n,
            m.force_overshoot_n,
            m.settling_time_s,
            m.steady_state_error_n,
            m.steady_state_error_pct,
        ] {
            assert!(finite(value), "{m:?}");
        }
        assert_eq!(number(f64::NAN, 2, "N"), "–");
        assert_eq!(opt(Some(1.234), "N"), "1.23 N");
        // The window ends at the fault stop.
        let fault_s = app.status.fault.unwrap().time_s;
        assert!(
            m.switch_time_s + m.window_s <= fault_s + 1e-9,
            "{m:?}, fault at {fault_s}"
        );
    }
}
