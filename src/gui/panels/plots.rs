//! Stacked live plots sharing one time axis: forces, positions, the variable damping B̂_d and Φ.

use eframe::egui;
use egui::{Color32, Ui};
use egui_plot::{GridInput, Legend, Line, LineStyle, Plot, PlotPoints, VLine, uniform_grid_spacer};
use handoff::control::Mode;
use handoff::host::control_loop::{LoopEvent, LoopEventKind};
use serde::{Deserialize, Serialize};
use std::cell::Cell;
use std::collections::VecDeque;
use std::rc::Rc;

use handoff::eval::history::{Channel, History, Series};
use handoff::eval::record::AxisChannel;

use super::compare::Compared;

/// Plot choices, persisted.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlotSettings {
    /// Visible time span; `None` shows the whole run.
    pub window_s: Option<f64>,
    /// Axis shown (0 = X, 1 = Y, 2 = Z).
    pub axis: usize,
    /// Keep the newest sample in view.
    pub follow: bool,
    /// X, Y and Z side by side, each in its own column of plots.
    pub together: bool,
}

impl Default for PlotSettings {
    fn default() -> Self {
        Self {
            window_s: Some(10.0),
            axis: 2,
            follow: true,
            together: false,
        }
    }
}

/// The time cursors of a session (not persisted): the scrub cursor, which while paused puts the
/// hand, Φ and the metrics at its instant, and the two measuring cursors A and B.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Cursors {
    pub scrub_s: Option<f64>,
    pub a_s: Option<f64>,
    pub b_s: Option<f64>,
}

const SCRUB_COLOR: Color32 = Color32::from_rgb(255, 255, 255);
const A_COLOR: Color32 = Color32::from_rgb(80, 220, 220);
const B_COLOR: Color32 = Color32::from_rgb(240, 120, 240);

/// Points per drawn line at most: two per pixel of a 2000-pixel plot.
const MAX_POINTS: usize = 4000;

/// Points per drawn line for a plot `width_px` pixels wide: a min and a max per pixel column is
/// all the pixels can show (the decimation keeps each bucket's extremes at their times), and
/// every point more costs tessellation and software rasterisation, twice with a baseline.
/// `HANDOFF_PLOT_POINTS=N` fixes the budget instead (N points per line whatever the width), to
/// measure what the points cost.
fn points_for_width(width_px: f32) -> usize {
    static FIXED: std::sync::OnceLock<Option<usize>> = std::sync::OnceLock::new();
    let fixed = FIXED.get_or_init(|| std::env::var("HANDOFF_PLOT_POINTS").ok().and_then(|v| v.parse().ok()));
    fixed.unwrap_or_else(|| ((2.0 * width_px) as usize).clamp(200, MAX_POINTS))
}
const WINDOWS_S: [f64; 5] = [5.0, 10.0, 30.0, 60.0, 300.0];

/// One line per segment of the series (a gap between segments); the segments share the name,
/// so they share one legend entry.
fn line(plot_ui: &mut egui_plot::PlotUi, name: &str, series: Series, color: Color32) {
    for segment in series.segments {
        plot_ui.line(
            Line::new(name.to_string(), PlotPoints::new(segment))
                .color(color)
                .width(1.5),
        );
    }
}

/// A compared run's trace, in its run's colour, named after the run ([`twin_legend`]) so the
/// legend says which line is whose. A true signal (the contact force, the position) is
/// solid; an estimate or a controller's internal signal is dashed, the dashes cut in time,
/// [`DASH_PX`] on and [`GAP_PX`] off along the time axis: egui's own dashes follow the line's
/// length, so a noisy force trace became thousands of separately drawn dashes (12–17 ms of a
/// software-rendered frame at 1400×900).
/// Zoomed in to fewer points than a dash holds, egui's dashes are cheap and look right.
fn twin_line(
    plot_ui: &mut egui_plot::PlotUi,
    name: &str,
    series: Series,
    color: Color32,
    dashed: bool,
    (lo, hi): (f64, f64),
) {
    if !dashed {
        line(plot_ui, name, series, color);
        return;
    }
    let width_px = f64::from(plot_ui.response().rect.width()).max(1.0);
    let period_s = (hi - lo) / width_px * (DASH_PX + GAP_PX);
    for segment in series.segments {
        let span_s = segment.last().zip(segment.first()).map_or(0.0, |(b, a)| b[0] - a[0]);
        let dense = period_s > 0.0 && segment.len() as f64 >= 4.0 * span_s / period_s;
        if !dense {
            plot_ui.line(
                Line::new(name.to_string(), PlotPoints::new(segment))
                    .color(color)
                    .style(LineStyle::dashed_loose())
                    .width(1.5),
            );
            continue;
        }
        for dash in time_dashes(&segment, period_s, DASH_PX / (DASH_PX + GAP_PX)) {
            plot_ui.line(
                Line::new(name.to_string(), PlotPoints::new(dash.to_vec()))
                    .color(color)
                    .width(1.5),
            );
        }
    }
}

/// A compared run's one legend entry per plot, for all its lines there (solid: true, dashed:
/// estimated): with three runs, a name per trace and run would cover a 120 px plot.
pub(crate) fn twin_legend(compared: Compared) -> String {
    format!("{} run", compared.name())
}

/// Whether a compared run draws `channel` solid: the plant's truth, not an estimate.
fn is_true_signal(channel: Channel) -> bool {
    matches!(
        channel,
        Channel::Axis(AxisChannel::TrueContactForce) | Channel::Axis(AxisChannel::Position)
    )
}

/// Length of a baseline dash and of the gap after it, in pixels of the time axis.
const DASH_PX: f64 = 10.0;
const GAP_PX: f64 = 6.0;

/// The runs of `points` (in time order) that fall in the "on" part of a dash pattern of period
/// `period_s` that is on for the first `duty` of each period, anchored at t = 0 so the dashes move
/// with the data when the view follows. A run ends at the last point before its gap.
fn time_dashes(points: &[[f64; 2]], period_s: f64, duty: f64) -> impl Iterator<Item = &[[f64; 2]]> {
    let on = move |p: &[f64; 2]| (p[0] / period_s).rem_euclid(1.0) < duty;
    let dash = move |p: &[f64; 2]| (p[0] / period_s).floor();
    points
        .chunk_by(move |a, b| on(a) == on(b) && dash(a) == dash(b))
        .filter(move |run| on(&run[0]) && run.len() >= 2)
}

/// The plot controls (axis, window, follow) and the toggle of the export rows under them
/// (`show_export`): one row at 1280×720, so the plots keep the height.
pub fn controls(ui: &mut Ui, settings: &mut PlotSettings, show_export: &mut bool) {
    ui.horizontal_wrapped(|ui| {
        ui.label("Axis");
        for (i, name) in ["X", "Y", "Z"].iter().enumerate() {
            if ui
                .selectable_label(!settings.together && settings.axis == i, *name)
                .clicked()
            {
                settings.axis = i;
                settings.together = false;
            }
        }
        ui.selectable_value(&mut settings.together, true, "X Y Z")
            .on_hover_text("X, Y and Z side by side, one column of plots each, on one time axis");
        ui.separator();
        ui.label("Window");
        let name = |w: Option<f64>| w.map_or("whole run".to_string(), |w| format!("{w:.0} s"));
        egui::ComboBox::from_id_salt("plot window")
            .selected_text(name(settings.window_s))
            .width(80.0)
            .show_ui(ui, |ui| {
                for w in WINDOWS_S.map(Some).into_iter().chain([None]) {
                    ui.selectable_value(&mut settings.window_s, w, name(w));
                }
            });
        ui.checkbox(&mut settings.follow, "follow")
            .on_hover_text("Keep the newest sample in view; untick to zoom and pan freely");
        ui.separator();
        ui.toggle_value(show_export, "Export…")
            .on_hover_text("The run as CSV, the plots or the window as PNG");
    });
}

/// The channels the compared runs are drawn for: what the comparison is about (the contact force and
/// its estimate, the position, B_d, Φ). Its F_h, x_m, x_d and F_d would double the legend and
/// bury the proposed traces in the 100 px a plot has at 1280×720.
fn ghosted(channel: Channel) -> bool {
    matches!(
        channel,
        Channel::Axis(AxisChannel::TrueContactForce)
            | Channel::Axis(AxisChannel::EnvironmentForceEstimate)
            | Channel::Axis(AxisChannel::Position)
            | Channel::Axis(AxisChannel::Damping)
            | Channel::Phi
    )
}

/// Which lines a plot shows: (legend name, channel, color, scale).
type Trace = (&'static str, Channel, Color32, f64);

/// A per-axis channel's line.
const fn trace(name: &'static str, channel: AxisChannel, color: Color32, scale: f64) -> Trace {
    (name, Channel::Axis(channel), color, scale)
}

const BLUE: Color32 = Color32::from_rgb(90, 170, 255);
const ORANGE: Color32 = Color32::from_rgb(255, 170, 40);
const RED: Color32 = Color32::from_rgb(240, 90, 80);
const GREEN: Color32 = Color32::from_rgb(150, 220, 120);
const GREY: Color32 = Color32::from_rgb(220, 220, 220);
const VIOLET: Color32 = Color32::from_rgb(200, 140, 255);
const TARGET_COLOR: Color32 = GREEN;
const PHI_COLOR: Color32 = Color32::from_rgb(255, 220, 90);
/// Plots positions in mm.
const MM: f64 = 1000.0;

/// F̂_en: the window's fonts (egui's Ubuntu-Light and Hack) have no combining circumflex (U+0302)
/// and Unicode has no precomposed F̂, so the estimate says so in its name.
const ESTIMATE_SYMBOL: &str = "F_en (est.)";

const FORCES: [Trace; 4] = [
    trace("F_h (filtered)", AxisChannel::HumanForce, BLUE, 1.0),
    trace(ESTIMATE_SYMBOL, AxisChannel::EnvironmentForceEstimate, ORANGE, 1.0),
    trace("contact force (true)", AxisChannel::TrueContactForce, RED, 1.0),
    trace("F_d", AxisChannel::DesiredForce, GREEN, 1.0),
];

/// The force view of a contacting axis, in one sign convention: the force on the robot along
/// the axis, in which on Z (the platform below the tool) the pressing force is positive. The
/// law's target in that sign is [`Channel::PressingTarget`]: −K_h F_h in AgM, −F_d in AutM.
const PRESSING: [Trace; 3] = [
    (
        "target −F_d (AgM: −K_h F_h)",
        Channel::PressingTarget,
        TARGET_COLOR,
        1.0,
    ),
    trace("contact force", AxisChannel::TrueContactForce, RED, 1.0),
    trace(ESTIMATE_SYMBOL, AxisChannel::EnvironmentForceEstimate, ORANGE, 1.0),
];

/// The hand's force on a contacting axis, in the same sign as [`PRESSING`] (pressing down on Z
/// is positive): its own plot, so the contact view's fit is not stretched down to 0 N.
const HAND: [Trace; 1] = [trace("−F_h (hand, filtered)", AxisChannel::HumanForce, BLUE, -1.0)];

const POSITIONS: [Trace; 3] = [
    trace("x", AxisChannel::Position, GREY, MM),
    trace("x_m (command)", AxisChannel::CommandPosition, BLUE, MM),
    trace("x_d (latched)", AxisChannel::DesiredPosition, GREEN, MM),
];

/// B̂_d, the variable damping: the window's fonts drop the combining circumflex (U+0302) of the
/// hat, so the symbol says "(variable)" instead.
const DAMPING_SYMBOL: &str = "B_d (variable)";
const DAMPING: [Trace; 1] = [trace(DAMPING_SYMBOL, AxisChannel::Damping, VIOLET, 1.0)];

/// Φ is no per-axis channel; its readout reads it through [`Channel::Phi`].
const PHI: [Trace; 1] = [("Φ", Channel::Phi, PHI_COLOR, 1.0)];

/// Grid steps from the 1-2-5 sequence that nest (each divides the next), the finest of them at
/// least `label_px` apart (`base_step_size` is the data per 8 px), so every grid line is labelled
/// and the labels run in one step ("240 260 280 300", never "240 250 260"). egui_plot labels
/// every mark whose step is more than 20 px (y) or 60 px (x) apart; mixed steps (20 and 50)
/// would both be labelled.
fn nested_steps(input: GridInput, label_px: f64) -> [f64; 3] {
    let base = input.base_step_size.abs() * label_px / 8.0;
    if !base.is_normal() {
        return [1.0, 5.0, 10.0];
    }
    let decade = 10f64.powf(base.log10().floor());
    let label = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * decade)
        .find(|&step| step >= base * (1.0 - 1e-9))
        .unwrap_or(10.0 * decade);
    // The mantissa of the labelled step picks the coarser ones that it divides.
    let mantissa = (label / 10f64.powf(label.log10().floor())).round();
    if mantissa == 5.0 {
        [label, 2.0 * label, 20.0 * label]
    } else {
        [label, 5.0 * label, 10.0 * label]
    }
}

/// Pixels between labelled y marks and x marks: more than egui_plot's minimum (20 and 60 px,
/// below which it leaves a label out), so every grid line is labelled.
const Y_LABEL_PX: f64 = 24.0;
const X_LABEL_PX: f64 = 64.0;

/// A tick label with the digits of the finest labelled step (0.5 → one decimal, 0.05 → two), the
/// same for every label of an axis ("0.5 1.0 1.5"); egui_plot's default rounds to the mark's own
/// step, which suits only powers of ten.
fn tick_label(value: f64, finest_step: f64) -> String {
    // The small offset keeps an exact power of ten (0.1 = 10^-1.0000000000000002) at its digits.
    let decimals = (-finest_step.log10() - 1e-9).ceil().max(0.0) as usize;
    let text = format!("{value:.decimals$}");
    // "-0" for a value that rounds to zero from below.
    if text.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        text.trim_start_matches('-').to_string()
    } else {
        text
    }
}

/// Both axes' 1-2-5 grids and labels: each spacer tells its formatter (called after it in the
/// same frame) the finest step, so every label of an axis has the same digits.
fn one_two_five_axes(plot: Plot<'_>) -> Plot<'_> {
    let x_finest = Rc::new(Cell::new(1.0));
    let y_finest = Rc::new(Cell::new(1.0));
    let (x_seen, y_seen) = (x_finest.clone(), y_finest.clone());
    plot.x_grid_spacer(uniform_grid_spacer(move |input| {
        let steps = nested_steps(input, X_LABEL_PX);
        x_seen.set(steps[0]);
        steps
    }))
    .x_axis_formatter(move |mark, _range| tick_label(mark.value, x_finest.get().min(mark.step_size)))
    .y_grid_spacer(uniform_grid_spacer(move |input| {
        let steps = nested_steps(input, Y_LABEL_PX);
        y_seen.set(steps[0]);
        steps
    }))
    .y_axis_formatter(move |mark, _range| tick_label(mark.value, y_finest.get().min(mark.step_size)))
}

/// What every stacked plot starts from: the time axis and cursor shared through `link`,
/// scrolling in time only, and free time bounds unless following (the legend is
/// [`configured_plot`]'s).
fn stacked_plot<'a>(id: &str, height: f32, shared: &Shared, y_label: String, follow: bool) -> Plot<'a> {
    let link = shared.link;
    one_two_five_axes(Plot::new(id))
        .height(height)
        // The readout below names every trace; egui_plot's own shows only the nearest point.
        .show_x(false)
        .show_y(false)
        .link_axis(link, [true, false])
        .link_cursor(link, [true, false])
        .y_axis_label(y_label)
        // Every plot's y axis as wide as the widest: the plot areas, and so the time axis, the
        // switch lines and the grid, start at the same x (B_d's longer labels shifted its
        // area 6-8 px, 0.12 s at a 10 s window).
        .y_axis_min_width(shared.axis_width)
        .allow_scroll([true, false])
        // Ctrl+wheel zooms this plot's y only (the time axis is shared: the window buttons and a
        // drag on the time axis set it); so does a drag on its y axis. Double-click fits.
        .allow_zoom([false, true])
        .auto_bounds([!follow, true])
}

/// The time span to draw: the followed window `from..=to` (set on the plot), or wherever the
/// user zoomed and panned to.
fn visible_time(plot_ui: &mut egui_plot::PlotUi, follow: bool, from: f64, to: f64) -> (f64, f64) {
    if follow {
        plot_ui.set_plot_bounds_x(from..=to);
        (from, to)
    } else {
        let b = plot_ui.plot_bounds();
        (b.min()[0], b.max()[0])
    }
}

/// One stacked plot: its id, y label, traces, the decimals of its readout, and a y range it
/// always shows.
struct Stack<'t> {
    id: &'static str,
    y_label: String,
    traces: &'t [Trace],
    decimals: usize,
    include_y: Option<[f64; 2]>,
    /// Share of the height.
    weight: f32,
}

/// Where a readout reads: one instant, or cursors A and B with their differences.
#[derive(Clone, Copy)]
enum At {
    One(f64),
    Two(f64, f64),
}

/// The readout's lines: the time, then one per trace (the baseline's after the proposed
/// one's), each with its trace's colour. At two cursors each line reads "A → B (Δ …)".
fn readout_lines(
    at: At,
    traces: &[Trace],
    decimals: usize,
    history: &History,
    twins: &[(&History, Compared)],
    axis: usize,
) -> Vec<(String, Option<Color32>)> {
    let mut lines = vec![(
        match at {
            At::One(t) => format!("t = {t:.3} s"),
            At::Two(a, b) => format!("A {a:.3} s → B {b:.3} s, Δt = {:.3} s", b - a),
        },
        None,
    )];
    let number = |v: Option<f64>| {
        v.filter(|v| v.is_finite())
            .map_or("–".to_string(), |v| format!("{v:.decimals$}"))
    };
    // One line per trace, the baseline's value after the proposed one's: the box stays small
    // enough for a plot 100 px high.
    for &(name, channel, color, scale) in traces {
        let value_of = |h: &History, t: f64| {
            if channel == Channel::Axis(AxisChannel::TrueContactForce) && !h.has_truth {
                return None;
            }
            h.nearest_index(t).map(|i| h.value(channel, axis, i) * scale)
        };
        let text_of = |h: &History| match at {
            At::One(t) => number(value_of(h, t)),
            At::Two(a, b) => {
                let (va, vb) = (value_of(h, a), value_of(h, b));
                let delta = va.zip(vb).map(|(a, b)| b - a);
                format!("{} → {} (Δ {})", number(va), number(vb), number(delta))
            }
        };
        let mut text = format!("{name}: {}", text_of(history));
        for (twin, compared) in twins.iter().filter(|_| ghosted(channel)) {
            // At two cursors a compared run gives its Δ only: the line must fit a narrow plot.
            let twin_text = match at {
                At::One(t) => number(value_of(twin, t)),
                At::Two(a, b) => {
                    let delta = value_of(twin, a).zip(value_of(twin, b)).map(|(a, b)| b - a);
                    format!("Δ {}", number(delta))
                }
            };
            text += &format!(" | {}: {twin_text}", compared.name());
        }
        lines.push((text, Some(color)));
    }
    lines
}

/// A readout line wider than its plot, with compared runs (" | run: value"), breaks before a
/// compared run's value, as few times as it must, the continuation lines indented under it;
/// `fits` tells whether a line fits the plot.
fn fit_readout_lines(
    lines: Vec<(String, Option<Color32>)>,
    fits: impl Fn(&str) -> bool,
) -> Vec<(String, Option<Color32>)> {
    let mut fitted = Vec::with_capacity(lines.len());
    for (text, color) in lines {
        if fits(&text) {
            fitted.push((text, color));
            continue;
        }
        let mut parts = text.split(" | ");
        let mut line = parts.next().unwrap_or_default().to_string();
        for part in parts {
            let longer = format!("{line} | {part}");
            if fits(&longer) {
                line = longer;
            } else {
                fitted.push((std::mem::replace(&mut line, format!("  | {part}")), color));
            }
        }
        fitted.push((line, color));
    }
    fitted
}

/// Paints the readout in the plot's top right corner.
fn readout(ui: &Ui, rect: egui::Rect, lines: Vec<(String, Option<Color32>)>) {
    let font = egui::FontId::monospace(11.0);
    let max_width = (rect.width() - 12.0).max(40.0);
    let painter = ui.painter();
    let lines = fit_readout_lines(lines, |text| {
        painter
            .layout_no_wrap(text.to_owned(), font.clone(), Color32::WHITE)
            .size()
            .x
            <= max_width
    });
    let mut job = egui::text::LayoutJob::default();
    // A part still wider than the plot (a very narrow one) wraps at a space.
    job.wrap.max_width = max_width;
    for (i, (text, color)) in lines.into_iter().enumerate() {
        let text = if i == 0 { text } else { format!("\n{text}") };
        job.append(
            &text,
            0.0,
            egui::TextFormat {
                font_id: font.clone(),
                color: color.unwrap_or(ui.visuals().strong_text_color()),
                ..Default::default()
            },
        );
    }
    let galley = ui.painter().layout_job(job);
    let size = galley.size() + egui::vec2(8.0, 4.0);
    // In the top right corner; a box wider than the plot starts at its left edge instead.
    let left = (rect.right() - size.x - 4.0).max(rect.left());
    let corner = egui::Rect::from_min_size(egui::pos2(left, rect.top() + 4.0), size);
    let painter = ui.painter().with_clip_rect(rect);
    painter.rect_filled(corner, 3.0, ui.visuals().extreme_bg_color.gamma_multiply(0.85));
    painter.galley(corner.min + egui::vec2(4.0, 2.0), galley, Color32::WHITE);
}

/// The time cursor row while paused: a slider over the whole run (the plots' click or drag does
/// the same), and the measuring cursors' state.
fn cursor_row(ui: &mut Ui, paused: bool, history: &History, cursors: &mut Cursors) {
    ui.horizontal_wrapped(|ui| {
        if paused && let (Some(end), Some(start)) = (history.last_time_s(), history.first_time_s()) {
            let mut t = cursors.scrub_s.unwrap_or(end);
            let slider = egui::Slider::new(&mut t, start..=end)
                .text("time cursor")
                .suffix(" s")
                .fixed_decimals(3);
            if ui
                .add(slider)
                .on_hover_text("Paused: the hand, Φ and the metrics show this instant (or click/drag in a plot)")
                .changed()
            {
                cursors.scrub_s = Some(t);
            }
            if cursors.scrub_s.is_some() && ui.small_button("to the end").clicked() {
                cursors.scrub_s = None;
            }
        } else {
            ui.weak("Pause (P) to scrub with a time cursor.");
        }
        ui.separator();
        ui.weak("Ctrl+click: A, Shift+click: B")
            .on_hover_text("Ctrl+click in a plot sets measuring cursor A, Shift+click cursor B: the readouts give both values and their difference");
        if (cursors.a_s.is_some() || cursors.b_s.is_some()) && ui.small_button("clear A/B").clicked() {
            cursors.a_s = None;
            cursors.b_s = None;
        }
    });
}

/// What the plots draw from: the session, its compared runs, the loop's events, and which axes
/// make contact (their force plot is the pressing-force view).
pub struct PlotData<'a> {
    pub history: &'a History,
    /// The main run's name in the legend beside compared runs ("proposed/paper").
    pub main_name: &'a str,
    pub twins: &'a [(&'a History, Compared)],
    pub events: &'a VecDeque<LoopEvent>,
    pub paused: bool,
    pub contacting: [bool; 3],
}

/// A plot's y range: fitted (the default, and after a double-click) or where the user zoomed
/// or panned it (a drag on its y axis, Ctrl+wheel, a drag in the plot).
#[derive(Clone, Copy, Debug, PartialEq)]
struct YFit {
    fitted: bool,
    /// The range set in the previous frame while fitted: a different range now means the user
    /// moved it.
    set: Option<[f64; 2]>,
}

impl Default for YFit {
    fn default() -> Self {
        Self {
            fitted: true,
            set: None,
        }
    }
}

/// Seconds before the latest switch to AutM that the pressing-force view's fit includes: the
/// contact force as the switch finds it, not the approach from free space.
const FIT_BEFORE_SWITCH_S: f64 = 0.5;

/// The pressing-force view's fitted y range over `lo..=hi`: from just before the latest switch
/// to AutM in view (else the whole view), every pressing trace of both controllers, padded by a
/// tenth and at least 2 N tall. Also returns that switch's time.
pub(crate) fn pressing_fit(data: &PlotData, axis: usize, lo: f64, hi: f64) -> Option<([f64; 2], Option<f64>)> {
    let switch = data
        .history
        .switch_times()
        .filter(|&(t, mode)| mode == Mode::Autonomous && (lo..=hi).contains(&t))
        .last()
        .map(|(t, _)| t);
    let from = switch.map_or(lo, |t| (t - FIT_BEFORE_SWITCH_S).max(lo));
    let mut range: Option<(f64, f64)> = None;
    let mut add = |r: Option<(f64, f64)>| {
        if let Some((a, b)) = r {
            range = Some(range.map_or((a, b), |(lo, hi)| (lo.min(a), hi.max(b))));
        }
    };
    for &(_, channel, _, scale) in &PRESSING {
        if channel == Channel::Axis(AxisChannel::TrueContactForce) && !data.history.has_truth {
            continue;
        }
        add(data.history.value_range(channel, axis, from, hi, scale));
        for (twin, _) in data.twins.iter().filter(|_| ghosted(channel)) {
            add(twin.value_range(channel, axis, from, hi, scale));
        }
    }
    let (a, b) = range?;
    let pad = ((b - a) * 0.1).max((2.0 - (b - a)).max(0.0) / 2.0);
    Some(([a - pad, b + pad], switch))
}

/// The legend name of a main run's trace: with compared runs drawn, prefixed with the run
/// ("proposed/paper: contact force" beside "vac: contact force").
fn main_name(name: &str, channel: Channel, data: &PlotData) -> String {
    if !data.twins.is_empty() && ghosted(channel) {
        format!("{}: {name}", data.main_name)
    } else {
        name.to_string()
    }
}

/// What the plots share within a frame: the time axis, the hovered time, and the cursors.
struct Shared<'c> {
    link: egui::Id,
    hovered_t: Option<f64>,
    hovered_now: Option<f64>,
    cursors: &'c mut Cursors,
    from: f64,
    to: f64,
    end: f64,
    /// The y axes' width: the widest of the previous frame (at least [`MIN_Y_AXIS_WIDTH`]).
    axis_width: f32,
    /// The widest y axis drawn in this frame.
    widest_now: f32,
    /// X, Y and Z side by side (their plots share one legend).
    together: bool,
    /// Each plot's area, this frame (tests read it).
    #[cfg(test)]
    plot_areas: Vec<egui::Rect>,
}

/// The y axes' narrowest width: the labels of most plots fit it, so the width rarely changes.
const MIN_Y_AXIS_WIDTH: f32 = 56.0;

/// The key of the y axes' width in the ui's data (and of the plot areas' left edges in tests).
fn axis_width_id(link: egui::Id) -> egui::Id {
    link.with("y axis width")
}

/// Draws the stacked plots (one column, or X, Y and Z side by side); returns the plot area
/// (for a PNG export of it).
pub fn show(ui: &mut Ui, settings: &PlotSettings, data: &PlotData, cursors: &mut Cursors) -> egui::Rect {
    cursor_row(ui, data.paused, data.history, cursors);
    let end = data.history.last_time_s().unwrap_or(0.0);
    let start = settings.window_s.map_or(0.0, |w| (end - w).max(0.0));
    let span = (end - start).max(1.0);
    let (from, to) = if settings.follow {
        (start, start + span)
    } else {
        (0.0, end)
    };
    let link = ui.scope_id().with("time axis");
    // The time under the pointer in any of the plots, from the previous frame (the plots drawn
    // before the hovered one read it there): every plot shows its readout at that time.
    let hover_id = link.with("hover time");
    let hovered_t: Option<f64> = ui.data(|d| d.get_temp(hover_id));
    let axis_width: f32 = ui.data(|d| d.get_temp(axis_width_id(link))).unwrap_or(MIN_Y_AXIS_WIDTH);
    let top = ui.cursor().min;
    let mut shared = Shared {
        link,
        hovered_t,
        hovered_now: None,
        cursors,
        from,
        to,
        end,
        axis_width,
        widest_now: MIN_Y_AXIS_WIDTH,
        together: settings.together,
        #[cfg(test)]
        plot_areas: Vec::new(),
    };
    if settings.together {
        shared_legend(ui, data);
        ui.columns(3, |columns| {
            for (axis, column) in columns.iter_mut().enumerate() {
                show_axis(column, settings, data, axis, &mut shared);
            }
        });
    } else {
        show_axis(ui, settings, data, settings.axis, &mut shared);
    }
    let hovered_now = shared.hovered_now;
    // Only grows within a session: a plot drawn at the widest reports the widest again.
    let widest = shared.widest_now.max(axis_width);
    ui.data_mut(|d| d.insert_temp(axis_width_id(link), widest));
    #[cfg(test)]
    {
        let areas = std::mem::take(&mut shared.plot_areas);
        ui.data_mut(|d| d.insert_temp(egui::Id::unique("plot areas"), areas));
    }
    ui.data_mut(|d| match hovered_now {
        Some(t) => {
            d.insert_temp(hover_id, t);
        }
        None => d.remove::<f64>(hover_id),
    });
    // The y-axis labels reach to the panel's edge: a few points of its margin keep their first
    // letter in a PNG export.
    egui::Rect::from_min_max(top, ui.cursor().min.max(top) + egui::vec2(ui.available_width(), 0.0))
        .expand2(egui::vec2(4.0, 0.0))
}

/// The smallest plot area: a plot keeps at least this height when the Export row or the link
/// form takes room (Φ's plot shrank to 22 px before).
const MIN_PLOT_AREA_PX: f32 = 48.0;
/// The height of the time axis (its ticks and its label) under the last plot.
const TIME_AXIS_PX: f32 = 36.0;

/// The stacked plots of one axis.
fn show_axis(ui: &mut Ui, settings: &PlotSettings, data: &PlotData, axis: usize, shared: &mut Shared) {
    let pressing_view = data.contacting[axis];
    // The cursors as the frame began: every plot of the axis marks the same ones.
    let marks = *shared.cursors;
    let stacks = axis_stacks(["X", "Y", "Z"][axis], pressing_view);
    let weights: f32 = stacks.iter().map(|s| s.weight).sum();
    // The note under the first plot and the gaps between plots.
    let note_height = 18.0;
    let room = ui.available_height() - 8.0 * stacks.len() as f32 - note_height - TIME_AXIS_PX;
    let unit = (room / weights).max(MIN_PLOT_AREA_PX);
    for stack in stacks {
        // The last plot (Φ) carries the time axis under its area.
        let axis_px = if stack.traces.is_empty() { TIME_AXIS_PX } else { 0.0 };
        let height = (stack.weight * unit).max(MIN_PLOT_AREA_PX) + axis_px;
        show_stack(ui, (settings, data, &marks), axis, shared, &stack, height);
    }
}

/// The plots of one axis, top to bottom: the pressing-force view (with the hand below it) on a
/// contacting axis, the forces otherwise; then positions, damping and Φ.
fn axis_stacks(axis_name: &str, pressing_view: bool) -> Vec<Stack<'static>> {
    let stack = |id, y_label: String, traces: &'static [Trace], decimals, weight| Stack {
        id,
        y_label,
        traces,
        decimals,
        include_y: None,
        weight,
    };
    let mut stacks = Vec::with_capacity(5);
    if pressing_view {
        stacks.push(stack(
            "pressing",
            format!("pressing {axis_name} [N]"),
            &PRESSING,
            2,
            1.6,
        ));
        stacks.push(stack("hand", format!("−F_h {axis_name} [N]"), &HAND, 2, 0.8));
    } else {
        stacks.push(stack("forces", format!("force {axis_name} [N]"), &FORCES, 2, 1.0));
    }
    stacks.push(stack("positions", format!("pos. {axis_name} [mm]"), &POSITIONS, 2, 1.0));
    stacks.push(stack("damping", format!("B_d {axis_name} [N·s/m]"), &DAMPING, 1, 1.0));
    stacks.push(Stack {
        include_y: Some([0.0, 1.0]),
        ..stack("phi", "Φ [-]".into(), &[], 3, if pressing_view { 0.6 } else { 1.0 })
    });
    stacks
}

/// One plot of a stack: its lines, the markers, the pointer's cursors, the readout and the note.
fn show_stack(
    ui: &mut Ui,
    (settings, data, marks): (&PlotSettings, &PlotData, &Cursors),
    axis: usize,
    shared: &mut Shared,
    stack: &Stack,
    height: f32,
) {
    let is_phi = stack.traces.is_empty();
    let is_pressing = stack.id == "pressing";
    let plot_id = format!("{}-{axis}", stack.id);
    let plot = configured_plot(&plot_id, stack, height, data, settings.follow, shared);
    let fit_id = shared.link.with(&plot_id).with("y fit");
    let mut fit: YFit = ui.data(|d| d.get_temp(fit_id)).unwrap_or_default();
    let (from, to) = (shared.from, shared.to);
    let max_points = points_for_width(ui.available_width() * ui.ctx().pixels_per_point());
    let left = ui.cursor().min.x;
    let response = plot.show(ui, |plot_ui| {
        let (lo, hi) = visible_time(plot_ui, settings.follow, from, to);
        if is_pressing {
            fit = pressing_y(plot_ui, fit, data, axis, lo, hi);
        }
        stack_lines(plot_ui, stack, data, axis, (lo, hi), max_points);
        markers(plot_ui, data, marks);
        plot_ui.pointer_coordinate().filter(|_| plot_ui.response().hovered())
    });
    ui.data_mut(|d| d.insert_temp(fit_id, fit));
    let area_left = response.transform.frame().left();
    shared.widest_now = shared.widest_now.max(area_left - left);
    #[cfg(test)]
    shared.plot_areas.push(*response.transform.frame());
    if let Some(p) = response.inner {
        shared.hovered_now = Some(p.x);
        place_cursor(ui, &response.response, p.x, data, shared);
    }
    // Side by side, a readout covers most of its narrow plot: only the hovered one shows it.
    if let Some(at) = readout_time(shared).filter(|_| !settings.together || response.inner.is_some()) {
        let traces: &[Trace] = if is_phi { &PHI } else { stack.traces };
        let lines = readout_lines(at, traces, stack.decimals, data.history, data.twins, axis);
        readout(ui, response.response.rect, lines);
    }
    if is_pressing || (stack.id == "forces" && axis == 2) {
        stack_note(
            ui,
            (is_pressing, fit.fitted),
            ["X", "Y", "Z"][axis],
            !data.twins.is_empty(),
        );
    }
}

/// A stack's plot with its legend corner, axes, fixed y range and drag behaviour.
fn configured_plot<'a>(
    plot_id: &str,
    stack: &Stack,
    height: f32,
    data: &PlotData,
    follow: bool,
    shared: &Shared,
) -> Plot<'a> {
    let mut plot = stacked_plot(plot_id, height, shared, stack.y_label.clone(), follow);
    if stack.traces.is_empty() {
        plot = plot.x_axis_label("time [s]");
    } else {
        plot = plot.show_axes([false, true]);
    }
    if let Some([lo, hi]) = stack.include_y {
        plot = plot.include_y(lo).include_y(hi);
    }
    if data.paused {
        // A drag moves the time cursor, not the view.
        plot = plot.allow_drag(false);
    }
    match legend_of(stack, height, data, shared) {
        Some(legend) => plot.legend(legend),
        None => plot,
    }
}

/// A plot's legend: none side by side (X Y Z's plots share the legend above them, which would
/// otherwise cover the short plots three times over); a smaller, paler one on a short plot.
fn legend_of(stack: &Stack, height: f32, data: &PlotData, shared: &Shared) -> Option<Legend> {
    if shared.together {
        return None;
    }
    let small_legend = |corner| {
        Legend::default()
            .position(corner)
            .text_style(egui::TextStyle::Small)
            .background_alpha(0.5)
    };
    if stack.id == "hand" {
        // The hand presses (top left) before it lets go (bottom right): the corner it leaves.
        return Some(small_legend(egui_plot::Corner::LeftBottom));
    }
    if stack.id == "pressing" {
        // Fitted around the switch, the bottom is where the settled forces leave room (the
        // top holds the switch's transient and the readout): the bottom corner away from
        // the latest switch.
        let latest_switch = data.history.switch_times().last().map(|(t, _)| t);
        let corner = match latest_switch {
            Some(t) if t > (shared.from + shared.to) / 2.0 => egui_plot::Corner::LeftBottom,
            _ => egui_plot::Corner::RightBottom,
        };
        let text_style = if height < 220.0 {
            egui::TextStyle::Small
        } else {
            egui::TextStyle::Body
        };
        return Some(
            Legend::default()
                .position(corner)
                .text_style(text_style)
                .background_alpha(0.5),
        );
    }
    if height < 150.0 {
        // A short plot: while its readout shows (hover, cursors, a scrub) the readout names
        // every trace in its colour and the legend would only cover the rest of the plot;
        // else a smaller, paler legend covers less of the data.
        return readout_time(shared)
            .is_none()
            .then(|| small_legend(egui_plot::Corner::LeftTop));
    }
    Some(Legend::default().position(egui_plot::Corner::LeftTop))
}

/// X Y Z's one legend, above the three columns: each trace's name in its colour (a compared
/// run's name in its own), every name once.
fn shared_legend(ui: &mut Ui, data: &PlotData) {
    let mut names: Vec<(&str, Color32)> = Vec::new();
    for axis in 0..3 {
        for stack in axis_stacks("", data.contacting[axis]) {
            let traces: &[Trace] = if stack.traces.is_empty() { &PHI } else { stack.traces };
            for &(name, _, color, _) in traces {
                if !names.iter().any(|(n, _)| *n == name) {
                    names.push((name, color));
                }
            }
        }
    }
    ui.horizontal_wrapped(|ui| {
        ui.spacing_mut().item_spacing.x = 10.0;
        for (name, color) in names {
            ui.label(egui::RichText::new(format!("━ {name}")).small().color(color));
        }
        if !data.twins.is_empty() {
            ui.label(
                egui::RichText::new(format!("solid: {}; compared:", data.main_name))
                    .small()
                    .weak(),
            );
            for (_, compared) in data.twins {
                ui.label(
                    egui::RichText::new(format!("╌ {}", compared.name()))
                        .small()
                        .color(compared.color()),
                );
            }
        }
    });
}

/// A stack's traces over `lo..hi`, with the compared runs' beside those they show.
fn stack_lines(
    plot_ui: &mut egui_plot::PlotUi,
    stack: &Stack,
    data: &PlotData,
    axis: usize,
    (lo, hi): (f64, f64),
    max_points: usize,
) {
    let history = data.history;
    for &(name, channel, color, scale) in stack.traces {
        if channel == Channel::Axis(AxisChannel::TrueContactForce) && !history.has_truth {
            continue;
        }
        line(
            plot_ui,
            &main_name(name, channel, data),
            history.series(channel, axis, lo, hi, max_points, scale),
            color,
        );
        for (twin, compared) in data.twins.iter().filter(|_| ghosted(channel)) {
            twin_line(
                plot_ui,
                &twin_legend(*compared),
                twin.series(channel, axis, lo, hi, max_points, scale),
                compared.color(),
                !is_true_signal(channel),
                (lo, hi),
            );
        }
    }
    if stack.traces.is_empty() {
        line(plot_ui, "Φ", history.phi_series(lo, hi, max_points), PHI_COLOR);
        for (twin, compared) in data.twins {
            twin_line(
                plot_ui,
                &twin_legend(*compared),
                twin.phi_series(lo, hi, max_points),
                compared.color(),
                true,
                (lo, hi),
            );
        }
    }
}

/// The vertical lines every plot carries: switches, fault stops and resets, and the cursors.
fn markers(plot_ui: &mut egui_plot::PlotUi, data: &PlotData, marks: &Cursors) {
    // Unnamed: the lines explain themselves (the event log names them) and stay out of the
    // legend, which would otherwise grow with every fault over the data.
    for (t, mode) in data.history.switch_times() {
        let color = match mode {
            Mode::Autonomous => Color32::from_rgb(150, 220, 120),
            Mode::Augmentation => Color32::from_rgb(90, 170, 255),
        };
        plot_ui.vline(
            VLine::new("", t)
                .color(color.gamma_multiply(0.6))
                .style(LineStyle::dashed_dense()),
        );
    }
    for event in data.events {
        let color = match event.kind {
            LoopEventKind::FaultLatched(_) => Color32::from_rgb(240, 60, 50),
            LoopEventKind::FaultReset => Color32::from_gray(170),
            LoopEventKind::Switched { .. } | LoopEventKind::PayloadTare => continue,
        };
        plot_ui.vline(VLine::new("", event.time_s).color(color).width(1.5));
    }
    for (t, color) in [(marks.scrub_s, SCRUB_COLOR), (marks.a_s, A_COLOR), (marks.b_s, B_COLOR)] {
        if let Some(t) = t {
            plot_ui.vline(VLine::new("", t).color(color).width(1.0));
        }
    }
}

/// A click in a plot places cursor A (Ctrl) or B (Shift); paused, a click or drag scrubs.
fn place_cursor(ui: &Ui, response: &egui::Response, t: f64, data: &PlotData, shared: &mut Shared) {
    let modifiers = ui.input(|i| i.modifiers);
    let cursors = &mut *shared.cursors;
    if response.clicked() && modifiers.command {
        cursors.a_s = Some(t);
    } else if response.clicked() && modifiers.shift {
        cursors.b_s = Some(t);
    } else if data.paused && (response.clicked() || response.dragged()) && modifiers.is_none() {
        cursors.scrub_s = Some(t.clamp(data.history.first_time_s().unwrap_or(0.0), shared.end));
    }
}

/// Where the readout reads: the hovered time, else cursors A and B, else the scrub cursor.
fn readout_time(shared: &Shared) -> Option<At> {
    let cursors = &*shared.cursors;
    match (
        shared.hovered_now.or(shared.hovered_t),
        cursors.a_s.zip(cursors.b_s),
        cursors.scrub_s,
    ) {
        (Some(t), _, _) => Some(At::One(t)),
        (None, Some((a, b)), _) => Some(At::Two(a, b)),
        (None, None, Some(t)) => Some(At::One(t)),
        (None, None, None) => None,
    }
}

/// The sign note under the first force plot, with its explanation on hover.
fn stack_note(ui: &mut Ui, (is_pressing, fitted): (bool, bool), axis_name: &str, compared: bool) {
    let (note, hover) = if is_pressing {
        let fitted = if fitted {
            "y fitted around the switch"
        } else {
            "y zoomed: double-click fits"
        };
        let runs = if compared {
            "compared runs: solid true, dashed est. · "
        } else {
            ""
        };
        (
            format!("{runs}pressing force positive · target −[(1−Φ)K_h F_h + Φ F_d] · contact force: true · {fitted}"),
            format!(
                "One sign for every trace of this view: the force on the robot along {axis_name}; on Z the platform pushes the tool up, so the pressing force is positive. The target is the unified law's, eq. (9): F_en (est.) − F_ta = −[(1−Φ) K_h F_h + Φ F_d], −K_h F_h in AgM and −F_d (latched at the switch) in AutM. The contact force is the plant's true force, F_en (est.) the observer's estimate. The hand's force is below, in the same sign. The y range fits every trace of both controllers from {FIT_BEFORE_SWITCH_S} s before the latest switch to AutM in view; Ctrl+wheel or a drag on the y axis zooms it, a double-click fits again."
            ),
        )
    } else {
        (
            "Forces act on the robot: pressing down gives F_h,z < 0 and a contact force F_en,z > 0.".to_string(),
            "Every force is the force acting on the robot's end effector, in the base frame; Z points up. Make Z a contacting axis (Transition, axis roles) for the pressing-force view.".to_string(),
        )
    };
    ui.add(egui::Label::new(egui::RichText::new(note).weak().small()).truncate())
        .on_hover_text(hover);
}

/// The pressing-force view's y range for this frame: fitted while [`YFit::fitted`] (a
/// double-click fits again), else left where the user put it.
fn pressing_y(plot_ui: &mut egui_plot::PlotUi, mut fit: YFit, data: &PlotData, axis: usize, lo: f64, hi: f64) -> YFit {
    if plot_ui.response().double_clicked() {
        fit.fitted = true;
    } else if let (true, Some([a, b])) = (fit.fitted, fit.set) {
        let shown = plot_ui.plot_bounds();
        let (sa, sb) = (shown.min()[1], shown.max()[1]);
        let tolerance = 1e-6 * (b - a).abs().max(1.0);
        if (sa - a).abs() > tolerance || (sb - b).abs() > tolerance {
            fit.fitted = false;
        }
    }
    fit.set = None;
    if fit.fitted
        && let Some((range, _)) = pressing_fit(data, axis, lo, hi)
    {
        plot_ui.set_plot_bounds_y(range[0]..=range[1]);
        fit.set = Some(range);
    }
    fit
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_readout_line_too_wide_for_its_plot_breaks_before_a_compared_run_as_few_times_as_it_must() {
        let line = |text: &str| (text.to_string(), Some(Color32::RED));
        let lines = vec![
            (String::from("t = 13.998 s"), None),
            line("B_d (variable): 1196.4 | proposed/extended: 1161.2 | vac: 1198.8"),
            line("x: 49.72 | proposed/extended: 49.72 | vac: 49.72"),
            line("Φ: 0.030 → 1.000 (Δ 0.970) | proposed/extended: Δ 0.970 | vac: Δ 0.970"),
        ];
        let fits = |text: &str| text.chars().count() <= 48;
        let fitted = fit_readout_lines(lines, fits);
        let texts: Vec<&str> = fitted.iter().map(|(text, _)| text.as_str()).collect();
        assert_eq!(
            texts,
            [
                "t = 13.998 s",
                "B_d (variable): 1196.4",
                "  | proposed/extended: 1161.2 | vac: 1198.8",
                "x: 49.72 | proposed/extended: 49.72 | vac: 49.72",
                "Φ: 0.030 → 1.000 (Δ 0.970)",
                "  | proposed/extended: Δ 0.970 | vac: Δ 0.970",
            ]
        );
        assert!(texts.iter().all(|text| fits(text)), "every line fits");
        assert!(
            fitted[1..].iter().all(|(_, color)| *color == Some(Color32::RED)),
            "the broken lines keep their trace's colour"
        );
    }

    fn steps(base_step_size: f64, label_px: f64) -> [f64; 3] {
        nested_steps(
            GridInput {
                bounds: (0.0, 100.0),
                base_step_size,
            },
            label_px,
        )
    }

    #[test]
    fn grid_steps_are_one_two_five_nest_and_the_finest_is_far_enough_apart_to_be_labelled() {
        for base in [0.0007, 0.03, 0.1, 0.7, 1.0, 3.3, 6.0, 60.0, 123.0, 4e5] {
            for label_px in [Y_LABEL_PX, X_LABEL_PX] {
                let s = steps(base, label_px);
                let finest_px = s[0] / base * 8.0;
                assert!(
                    finest_px >= label_px * (1.0 - 1e-9) && finest_px < label_px * 2.5 + 1e-9,
                    "{base}: {s:?} gives {finest_px} px"
                );
                let mantissa = s[0] / 10f64.powf(s[0].log10().floor());
                assert!(
                    [1.0, 2.0, 5.0].iter().any(|m| (mantissa - m).abs() < 1e-9),
                    "{s:?} is not 1-2-5"
                );
                for pair in s.windows(2) {
                    let ratio = pair[1] / pair[0];
                    assert!(
                        (ratio - ratio.round()).abs() < 1e-9,
                        "{s:?}: each step divides the next"
                    );
                }
            }
        }
        assert_eq!(steps(1.0, 8.0), [1.0, 5.0, 10.0]);
        assert_eq!(steps(1.5, 8.0), [2.0, 10.0, 20.0]);
        assert_eq!(steps(3.0, 8.0), [5.0, 10.0, 100.0]);
        assert_eq!(steps(0.0, 8.0), [1.0, 5.0, 10.0]);
    }

    #[test]
    fn two_cursors_read_every_trace_at_both_and_their_difference() {
        use handoff::host::control_loop::Sample;
        let mut main = History::new();
        let mut ghost = History::new();
        for i in 0..500 {
            let mut s = Sample {
                time_s: i as f64 * 0.002,
                ..Sample::default()
            };
            s.controller.damping_ns_per_m.z = 100.0 + i as f64;
            main.push(&s);
            s.controller.damping_ns_per_m.z = 50.0;
            ghost.push(&s);
        }
        let lines = readout_lines(At::Two(0.2, 0.4), &DAMPING, 1, &main, &[(&ghost, Compared::Vac)], 2);
        let texts: Vec<&str> = lines.iter().map(|(t, _)| t.as_str()).collect();
        assert_eq!(texts[0], "A 0.200 s → B 0.400 s, Δt = 0.200 s");
        assert_eq!(
            texts[1],
            format!(
                "{DAMPING_SYMBOL}: 200.0 → 300.0 (Δ 100.0) | {}: Δ 0.0",
                Compared::Vac.name()
            )
        );
        let one = readout_lines(At::One(0.5), &DAMPING, 1, &main, &[], 2);
        assert_eq!(one[1].0, format!("{DAMPING_SYMBOL}: 350.0"));
        // Beyond the samples: no value, not a stale one.
        let beyond = readout_lines(At::One(5.0), &DAMPING, 1, &main, &[], 2);
        assert_eq!(beyond[1].0, format!("{DAMPING_SYMBOL}: –"));
    }

    #[test]
    fn tick_labels_of_an_axis_share_the_digits_of_its_finest_step() {
        assert_eq!(tick_label(20.0, 20.0), "20");
        assert_eq!(tick_label(-5.0, 5.0), "-5");
        assert_eq!(tick_label(1.0, 0.5), "1.0");
        assert_eq!(tick_label(0.5, 0.5), "0.5");
        assert_eq!(tick_label(0.1, 0.1), "0.1");
        assert_eq!(tick_label(0.05, 0.05), "0.05");
        assert_eq!(tick_label(-0.0001, 0.5), "0.0");
    }

    #[test]
    fn a_baseline_dash_holds_the_samples_of_the_on_part_of_its_period_in_time_order_and_no_others() {
        // 1 kHz samples over 1 s, a 0.1 s period on for its first 60 %.
        let points: Vec<[f64; 2]> = (0..1000).map(|i| [i as f64 * 1e-3, (i as f64).sin()]).collect();
        let (period_s, duty) = (0.1, 0.6);
        let dashes: Vec<&[[f64; 2]]> = time_dashes(&points, period_s, duty).collect();
        assert_eq!(dashes.len(), 10);
        let on = |t: f64| (t / period_s).rem_euclid(1.0) < duty;
        for dash in &dashes {
            assert!(dash.iter().all(|p| on(p[0])));
            assert!(dash.windows(2).all(|w| w[0][0] < w[1][0]));
            // One dash never spans two periods.
            assert_eq!(
                (dash[0][0] / period_s).floor(),
                (dash[dash.len() - 1][0] / period_s).floor()
            );
        }
        let drawn: usize = dashes.iter().map(|d| d.len()).sum();
        assert_eq!(drawn, points.iter().filter(|p| on(p[0])).count());
    }
}
