//! The tuning panel: every field of the preset, grouped as the paper groups them, from the
//! library's spec tables (ranges, units, help, equations are written there once).
//!
//! The panel shows what runs. An edit is a candidate: the app checks the whole set with the
//! library's own validation (the rules a preset load applies, cross-field ones included) and
//! sends it only if it passes. A refused value stays in its field, in red, with the library's
//! reason and the running value beside it; nothing is clamped. Every edit is logged per field for
//! undo and redo ([`TuningState`]).

use std::collections::HashMap;

use eframe::egui;
use egui::{Color32, RichText, Ui};
use handoff::common::axes::AxisRole;
use handoff::common::spec::{ParamSpec, ValueKind};
use handoff::params::{CONTROLLER_SPECS, ControllerParams, InnerLoopMode};
use handoff::sim::plant::PlantParams;
use handoff::sim::plant::params::PLANT_SPECS;

const AXIS_LABELS: [&str; 3] = ["X", "Y", "Z"];
pub const MODIFIED_COLOR: Color32 = Color32::from_rgb(255, 170, 40);
pub const REFUSED_COLOR: Color32 = Color32::from_rgb(240, 80, 70);

/// Which parameter set a field belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ParamSet {
    Controller,
    Plant,
}

/// One numeric element of a spec table: `index` is the axis of a per-axis field, 0 otherwise.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FieldKey {
    pub set: ParamSet,
    pub path: &'static str,
    pub index: usize,
}

impl FieldKey {
    /// The field's name as the panel shows it, e.g. `B_0 Z`.
    pub fn display(&self) -> String {
        let symbol = match self.set {
            ParamSet::Controller => spec_of(CONTROLLER_SPECS, self.path).map(|s| s.symbol),
            ParamSet::Plant => spec_of(PLANT_SPECS, self.path).map(|s| s.symbol),
        }
        .unwrap_or(self.path);
        let symbol = crate::gui::hats(symbol);
        let per_axis = match self.set {
            ParamSet::Controller => {
                spec_of(CONTROLLER_SPECS, self.path).is_some_and(|s| s.is_per_axis(&ControllerParams::paper()))
            }
            ParamSet::Plant => spec_of(PLANT_SPECS, self.path).is_some_and(|s| s.is_per_axis(&PlantParams::default())),
        };
        if per_axis {
            format!("{symbol} {}", AXIS_LABELS[self.index])
        } else {
            symbol.to_string()
        }
    }
}

fn spec_of<'a, T>(specs: &'a [ParamSpec<T>], path: &str) -> Option<&'a ParamSpec<T>> {
    specs.iter().find(|s| s.path == path)
}

/// The element `key` names in `value`.
pub fn element<T>(specs: &[ParamSpec<T>], value: &T, key: &FieldKey) -> f64 {
    spec_of(specs, key.path).map_or(f64::NAN, |s| s.element(value, key.index))
}

/// Sets the element `key` names in `value`; a number a flag or count cannot hold is refused
/// with the library's reason.
pub fn set_element<T>(specs: &[ParamSpec<T>], value: &mut T, key: &FieldKey, x: f64) -> Result<(), String> {
    match spec_of(specs, key.path) {
        Some(spec) => spec.set_element(value, key.index, x).map_err(|e| e.to_string()),
        None => Err(format!("{}: not a field of this set", key.path)),
    }
}

/// A library reason with every field it names written as the panel labels it: "B_min X", not
/// `outer.damping_min_ns_per_m.x` (the paths stay in each field's hover text).
pub fn readable_reason(reason: &str) -> String {
    let mut out = String::with_capacity(reason.len());
    let mut rest = reason;
    let is_path_char = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '.';
    while let Some(start) = rest.find(is_path_char) {
        out.push_str(&rest[..start]);
        let token_len = rest[start..]
            .find(|c: char| !is_path_char(c))
            .unwrap_or(rest.len() - start);
        let token = &rest[start..start + token_len];
        // A sentence's full stop is not part of the path.
        let path = token.trim_end_matches('.');
        match field_label(path) {
            Some(label) => {
                out.push_str(&label);
                out.push_str(&token[path.len()..]);
            }
            None => out.push_str(token),
        }
        rest = &rest[start + token_len..];
    }
    out.push_str(rest);
    out
}

/// The panel's label of a field's dotted path (`outer.damping_min_ns_per_m.x` → `B_min X`).
fn field_label(path: &str) -> Option<String> {
    let (base, index) = match path.rsplit_once('.') {
        Some((base, axis)) => match handoff::common::axes::AXIS_NAMES.iter().position(|&a| a == axis) {
            Some(index) => (base, index),
            None => (path, 0),
        },
        None => (path, 0),
    };
    let (set, path) = spec_of(CONTROLLER_SPECS, base)
        .map(|s| (ParamSet::Controller, s.path))
        .or_else(|| spec_of(PLANT_SPECS, base).map(|s| (ParamSet::Plant, s.path)))?;
    Some(FieldKey { set, path, index }.display())
}

/// A value the library refused: it stays in its field with the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct Refused {
    pub value: f64,
    pub reason: String,
}

/// One edit of one field: what it showed before and after.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Edit {
    pub key: FieldKey,
    pub before: f64,
    pub after: f64,
}

/// The panel's state over the session: refused values and the edit log.
#[derive(Default)]
pub struct TuningState {
    pub refused: HashMap<FieldKey, Refused>,
    undo: Vec<Edit>,
    redo: Vec<Edit>,
    /// The field under the pointer or with the keyboard in the last frame: Ctrl+Z undoes its
    /// latest edit; without one, the latest edit of any field.
    pub active: Option<FieldKey>,
    /// The field whose typing Esc dropped, and the frame (egui's pass number): egui 0.37's
    /// `DragValue` keeps the dropped text and applies it a frame later (it still sees "focus
    /// lost", now without the Esc), which this ignores.
    escaped: Option<(FieldKey, u64)>,
}

impl TuningState {
    /// Logs an edit. `continuing`: the same drag as the previous edit of this field, which it
    /// extends (one drag is one undo step).
    pub fn record(&mut self, edit: Edit, continuing: bool) {
        self.redo.clear();
        if continuing && let Some(last) = self.undo.last_mut().filter(|e| e.key == edit.key) {
            last.after = edit.after;
            return;
        }
        if edit.before != edit.after || edit.before.is_nan() != edit.after.is_nan() {
            self.undo.push(edit);
        }
    }

    /// Takes the edit Ctrl+Z undoes: the active field's latest, else the latest.
    pub fn take_undo(&mut self) -> Option<Edit> {
        let at = match self.active {
            Some(key) => self.undo.iter().rposition(|e| e.key == key),
            None => None,
        }
        .or(self.undo.len().checked_sub(1))?;
        let edit = self.undo.remove(at);
        self.redo.push(edit);
        Some(edit)
    }

    /// Takes the edit Ctrl+Shift+Z redoes: the active field's latest undone, else the latest.
    pub fn take_redo(&mut self) -> Option<Edit> {
        let at = match self.active {
            Some(key) => self.redo.iter().rposition(|e| e.key == key),
            None => None,
        }
        .or(self.redo.len().checked_sub(1))?;
        let edit = self.redo.remove(at);
        self.undo.push(edit);
        Some(edit)
    }

    /// What undo would act on, for the button's label.
    fn next_undo(&self) -> Option<&Edit> {
        self.active
            .and_then(|key| self.undo.iter().rev().find(|e| e.key == key))
            .or(self.undo.last())
    }

    fn next_redo(&self) -> Option<&Edit> {
        self.active
            .and_then(|key| self.redo.iter().rev().find(|e| e.key == key))
            .or(self.redo.last())
    }

    /// Forgets the refused values of a set (a preset loaded, a revert).
    pub fn clear_refused(&mut self, set: ParamSet) {
        self.refused.retain(|k, _| k.set != set);
    }
}

/// What the user did in the panel.
#[derive(Default)]
pub struct TuningOutcome {
    /// Numeric edits, in order: (field, new value, same drag as the previous edit of the field).
    pub edits: Vec<(FieldKey, f64, bool)>,
    /// A non-numeric controller field (roles, inner-loop mode) changed: the candidate set.
    pub params_candidate: Option<ControllerParams>,
    pub revert_params: bool,
    pub revert_plant: bool,
    pub undo: bool,
    pub redo: bool,
}

/// Slider range of a field: two decades around the loaded preset's value (or the current value
/// once it leaves that range) for fields whose domain spans more than three decades, so a pixel moves the value by about 1.5 %, not by a factor; the whole domain
/// otherwise. The numeric field beside it accepts anything; the library judges it.
fn slider_range(min: f64, max: f64, reference: f64, value: f64) -> (f64, f64, bool) {
    // A domain from 0 counts its decades from the preset's value.
    let logarithmic = if min > 0.0 {
        max / min > 1e3
    } else {
        min == 0.0 && reference > 0.0 && max / reference > 1e3
    };
    if !logarithmic {
        return (min, max, false);
    }
    let around = |c: f64| ((c / 10.0).max(min).max(max * 1e-9), (c * 10.0).min(max));
    let center = if reference > 0.0 {
        reference
    } else {
        (max * 1e-3).max(min)
    };
    let (lo, hi) = around(center);
    if value.is_finite() && value > 0.0 && (value < lo || value > hi) {
        let (lo, hi) = around(value);
        return (lo, hi, true);
    }
    (lo, hi, true)
}

fn number_format(value: f64) -> usize {
    let a = value.abs();
    if a == 0.0 || a >= 100.0 {
        1
    } else if a >= 1.0 {
        3
    } else {
        (-(a.log10().floor()) as usize + 3).min(12)
    }
}

/// Rounds `value` to the decade of `resolution` (a slider's value per pixel), so a drag gives
/// 6120, not 6118.4371.
fn round_to_resolution(value: f64, resolution: f64) -> f64 {
    if !(resolution.is_normal() && value.is_finite()) {
        return value;
    }
    let unit = 10f64.powf(resolution.abs().log10().floor());
    (value / unit).round() * unit
}

/// A horizontal slider over `lo..=hi` (logarithmic if asked) that moves by the drag, not to the
/// pointer, so Shift makes it 10× finer mid-drag; a click jumps to the pointer. It returns the
/// new value (`None` when untouched) and never changes a value it is not dragged to: a value
/// outside the range shows the handle at the end, the value itself stays. Screen readers and
/// tests set it through AccessKit (`SetValue`).
pub fn fine_slider(
    ui: &mut Ui,
    value: f64,
    lo: f64,
    hi: f64,
    logarithmic: bool,
    name: &str,
) -> (egui::Response, Option<f64>) {
    let size = egui::vec2(ui.spacing().slider_width, ui.spacing().interact_size.y);
    let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
    let rail = rect.shrink2(egui::vec2(6.0, 0.0));
    let to_norm = |v: f64| {
        let n = if logarithmic {
            (v.max(lo).ln() - lo.ln()) / (hi.ln() - lo.ln())
        } else {
            (v - lo) / (hi - lo)
        };
        if n.is_finite() { n.clamp(0.0, 1.0) } else { 0.0 }
    };
    let from_norm = |n: f64| {
        let n = n.clamp(0.0, 1.0);
        if logarithmic {
            (lo.ln() + n * (hi.ln() - lo.ln())).exp()
        } else {
            lo + n * (hi - lo)
        }
    };
    let fine = ui.input(|i| i.modifiers.shift_only());
    let per_px = 1.0 / rail.width().max(1.0) as f64 * if fine { 0.1 } else { 1.0 };
    let mut new = None;
    let pointer_norm = response
        .interact_pointer_pos()
        .map(|p| ((p.x - rail.left()) / rail.width().max(1.0)) as f64);
    if (response.clicked() || response.drag_started()) && !fine {
        new = pointer_norm.map(from_norm);
    } else if response.dragged() {
        let dx = response.drag_delta().x as f64;
        if dx != 0.0 {
            new = Some(from_norm(to_norm(value) + dx * per_px));
        }
    }
    // The value per pixel at the new value, for rounding.
    new = new.map(|v| {
        let step = (from_norm(to_norm(v) + per_px) - v).abs();
        round_to_resolution(v, step)
    });
    let requested = ui.input(|i| {
        i.accesskit_action_requests(response.id, egui::accesskit::Action::SetValue)
            .filter_map(|r| match r.data {
                Some(egui::accesskit::ActionData::NumericValue(v)) => Some(v),
                _ => None,
            })
            .last()
    });
    if requested.is_some() {
        new = requested;
    }
    let shown = new.unwrap_or(value);
    if ui.is_rect_visible(rect) {
        paint_slider(ui, &response, rect, rail, to_norm(shown) as f32);
    }
    let enabled = ui.is_enabled();
    response.widget_info(|| egui::WidgetInfo::slider(enabled, shown, name));
    ui.ctx().accesskit_node_builder(response.id, |builder| {
        builder.set_min_numeric_value(lo);
        builder.set_max_numeric_value(hi);
        builder.add_action(egui::accesskit::Action::SetValue);
    });
    (response, new)
}

/// The slider's rail, filled up to the handle at `norm` (0 ..= 1) along it, and the handle.
fn paint_slider(ui: &Ui, response: &egui::Response, rect: egui::Rect, rail: egui::Rect, norm: f32) {
    let visuals = ui.style().interact(response);
    let painter = ui.painter();
    let rail_rect = egui::Rect::from_center_size(rail.center(), egui::vec2(rail.width(), 4.0));
    painter.rect_filled(rail_rect, 2.0, ui.visuals().widgets.inactive.bg_fill);
    let x = rail.left() + norm * rail.width();
    let filled = egui::Rect::from_min_max(rail_rect.min, egui::pos2(x, rail_rect.max.y));
    painter.rect_filled(filled, 2.0, ui.visuals().selection.bg_fill);
    painter.circle(
        egui::pos2(x, rail.center().y),
        rect.height() / 2.5,
        visuals.bg_fill,
        visuals.fg_stroke,
    );
}

/// A flag's row: a check box, whose toggle is an edit of 0 (off) or 1 (on).
fn flag_box(ui: &mut Ui, key: FieldKey, shown: f64, help: &str, state: &mut TuningState, out: &mut TuningOutcome) {
    let mut on = shown == 1.0;
    let label = if on { "on" } else { "off" };
    let toggle = ui.checkbox(&mut on, label).on_hover_text(help);
    if toggle.changed() {
        out.edits.push((key, f64::from(u8::from(on)), false));
    }
    if toggle.hovered() || toggle.has_focus() {
        state.active = Some(key);
    }
}

/// The running value of an element, as the control thread reports it (the GUI's own set when
/// the thread has not reported yet).
pub struct Running<'a, T> {
    pub value: &'a T,
}

/// One numeric field (scalar or X/Y/Z): slider, numeric entry, unit, modified and refused marks.
/// `values` are the accepted set, the loaded reference and the running set.
fn spec_rows<T>(
    ui: &mut Ui,
    set: ParamSet,
    spec: &ParamSpec<T>,
    (accepted, reference, running): (&T, &T, &Running<T>),
    state: &mut TuningState,
    out: &mut TuningOutcome,
) {
    let help = format!("{}\n{} — {}", crate::gui::hats(spec.help), spec.equation, spec.path);
    let references: Vec<f64> = spec.elements(reference).collect();
    let values: Vec<f64> = spec.elements(accepted).collect();
    let any_modified = values.iter().zip(&references).any(|(a, b)| a != b);
    spec_title(ui, spec, &help, any_modified);
    for index in 0..values.len() {
        let key = FieldKey {
            set,
            path: spec.path,
            index,
        };
        let refused = state.refused.get(&key).cloned();
        let shown = refused.as_ref().map_or(values[index], |r| r.value);
        let element = ElementRow {
            key,
            per_axis: references.len() > 1,
            shown,
            reference: references[index],
            refused: refused.is_some(),
            help: &help,
        };
        let row = ui.horizontal(|ui| element_row(ui, spec, &element, state, out));
        if let Some(r) = refused {
            let running_value = spec.element(running.value, index);
            row.response.on_hover_text(&r.reason);
            ui.horizontal_wrapped(|ui| {
                ui.label(
                    RichText::new(format!(
                        "refused, running {}{}: {}",
                        format_value(running_value),
                        unit_suffix(spec.unit),
                        r.reason
                    ))
                    .color(REFUSED_COLOR)
                    .small(),
                );
            });
        }
    }
}

/// A field's title line: symbol, unit, equation and the modified mark.
fn spec_title<T>(ui: &mut Ui, spec: &ParamSpec<T>, help: &str, any_modified: bool) {
    ui.horizontal(|ui| {
        let mut title = RichText::new(crate::gui::hats(spec.symbol)).strong();
        if any_modified {
            title = title.color(MODIFIED_COLOR);
        }
        ui.label(title).on_hover_text(help);
        let unit = match unit_suffix(spec.unit).trim() {
            "" => String::new(),
            unit => format!("[{unit}]  "),
        };
        ui.label(RichText::new(format!("{unit}{}", spec.equation)).weak())
            .on_hover_text(help);
        if any_modified {
            ui.label(RichText::new("* modified").color(MODIFIED_COLOR))
                .on_hover_text("Differs from the loaded preset");
        }
    });
}

/// What one element's row shows.
struct ElementRow<'h> {
    key: FieldKey,
    per_axis: bool,
    /// The refused value while there is one, else the accepted one.
    shown: f64,
    reference: f64,
    refused: bool,
    help: &'h str,
}

/// One element: its axis label, then a check box (a flag) or a slider and a numeric entry.
fn element_row<T>(
    ui: &mut Ui,
    spec: &ParamSpec<T>,
    row: &ElementRow,
    state: &mut TuningState,
    out: &mut TuningOutcome,
) {
    let (key, shown, help) = (row.key, row.shown, row.help);
    let modified = shown != row.reference;
    let label_text = if row.per_axis { AXIS_LABELS[key.index] } else { "  " };
    let mut text = RichText::new(label_text).monospace();
    if row.refused {
        text = text.color(REFUSED_COLOR);
    } else if modified {
        text = text.color(MODIFIED_COLOR);
    }
    ui.label(text).on_hover_text(help);
    if spec.kind() == ValueKind::Flag {
        flag_box(ui, key, shown, help, state, out);
        return;
    }
    let name = if row.per_axis {
        format!("{} {}", crate::gui::hats(spec.symbol), AXIS_LABELS[key.index])
    } else {
        crate::gui::hats(spec.symbol).into_owned()
    };
    let (lo, hi, logarithmic) = slider_range(spec.min, spec.max, row.reference, shown);
    let (slider, new) = fine_slider(ui, shown, lo, hi, logarithmic, &name);
    let slider = slider.on_hover_text(format!("{help}\nShift-drag: 10× finer"));
    if let Some(v) = new {
        // A count moves in whole steps; a typed fraction is left for the library to refuse.
        let v = if spec.kind() == ValueKind::Count { v.round() } else { v };
        out.edits.push((key, v, slider.dragged() && !slider.drag_started()));
    }
    let mut typed = shown;
    // No range: a typed value is kept as typed and judged by the library, never clamped.
    let speed = if logarithmic {
        shown.abs().max(lo) * 0.005
    } else {
        (hi - lo) / 500.0
    };
    // A typed value applies on Enter or when the field loses focus, never per keystroke: "500"
    // typed into B_0 would otherwise run 5 and 50 on the robot first, and log them for undo.
    // Esc while typing drops the text.
    let drag = egui::DragValue::new(&mut typed)
        .update_while_editing(false)
        .speed(speed)
        .max_decimals(number_format(row.reference).max(3))
        .suffix(unit_suffix(spec.unit));
    // Read before the field: its text edit consumes the key.
    let escape_pressed = ui.input(|i| i.key_pressed(egui::Key::Escape));
    let drag = ui
        .scope(|ui| {
            if row.refused {
                let w = &mut ui.visuals_mut().widgets;
                for s in [&mut w.inactive, &mut w.hovered, &mut w.active] {
                    s.bg_stroke = egui::Stroke::new(1.5, REFUSED_COLOR);
                    s.fg_stroke.color = REFUSED_COLOR;
                }
            }
            ui.add(drag)
        })
        .inner
        .on_hover_text(help);
    // Its own name (the unit alone would name every field alike) for screen readers and tests.
    ui.ctx()
        .accesskit_node_builder(drag.id, |builder| builder.set_label(format!("{name} entry")));
    let pass = ui.ctx().cumulative_pass_nr();
    if drag.lost_focus() && escape_pressed {
        state.escaped = Some((key, pass));
    }
    let dropped = state.escaped.is_some_and(|(k, at)| k == key && pass <= at + 2);
    if drag.changed() && !dropped && (typed != shown || typed.is_nan() != shown.is_nan()) {
        out.edits.push((key, typed, drag.dragged() && !drag.drag_started()));
    }
    if slider.hovered() || slider.dragged() || drag.hovered() || drag.has_focus() {
        state.active = Some(key);
    }
}

/// What follows a value: " N·s/m", nothing for a number without a unit ("1.00", not "1.00 -").
fn unit_suffix(unit: &str) -> String {
    match unit.trim() {
        "" | "-" => String::new(),
        unit => format!(" {unit}"),
    }
}

/// A running value with the digits it needs.
fn format_value(v: f64) -> String {
    let decimals = number_format(v);
    let text = format!("{v:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

fn role_picker(ui: &mut Ui, params: &mut ControllerParams, reference: &ControllerParams) -> bool {
    let mut changed = false;
    ui.horizontal(|ui| {
        let modified = params.transition.axis_roles != reference.transition.axis_roles;
        let mut title = RichText::new("Axis roles in AutM").strong();
        if modified {
            title = title.color(MODIFIED_COLOR);
        }
        ui.label(title).on_hover_text(
            "Position-maintaining axes hold x_d(t_s); the contacting axis keeps F_d = K_h F_h(t_s) (eq. 13, Fig. 1 C)",
        );
    });
    for (axis, role) in params.transition.axis_roles.iter_mut().enumerate() {
        ui.horizontal(|ui| {
            ui.label(RichText::new(AXIS_LABELS[axis]).monospace());
            changed |= ui
                .selectable_value(role, AxisRole::PositionMaintaining, "position")
                .changed();
            changed |= ui.selectable_value(role, AxisRole::Contacting, "contacting").changed();
        });
    }
    changed
}

fn inner_mode_picker(ui: &mut Ui, params: &mut ControllerParams, reference: &ControllerParams) -> bool {
    let mut changed = false;
    ui.horizontal(|ui| {
        let mut title = RichText::new("Inner loop mode").strong();
        if params.inner.mode != reference.inner.mode {
            title = title.color(MODIFIED_COLOR);
        }
        ui.label(title)
            .on_hover_text("Unified: velocity mode in AgM, position mode in AutM, blended by Φ (eq. 19)");
        changed |= ui
            .selectable_value(&mut params.inner.mode, InnerLoopMode::Unified, "unified")
            .changed();
        changed |= ui
            .selectable_value(&mut params.inner.mode, InnerLoopMode::VelocityOnly, "velocity only")
            .changed();
    });
    let mut lag = RichText::new("eq. (4) with F_h lagged like the observer (extension)");
    if params.observer.lag_human_force != reference.observer.lag_human_force {
        lag = lag.color(MODIFIED_COLOR);
    }
    changed |= ui
        .checkbox(&mut params.observer.lag_human_force, lag)
        .on_hover_text("On contacting axes F_en (est.) = F_ext (est.) − F_h subtracts F_h through the observer's own first-order lag (bandwidth K_r), so both terms lag alike as the operator lets go. Off: the paper's eq. (4).")
        .changed();
    let mut latch = RichText::new("x_d latched at x_m on contacting axes (extension)");
    if params.transition.latch_command_position != reference.transition.latch_command_position {
        latch = latch.color(MODIFIED_COLOR);
    }
    changed |= ui
        .checkbox(&mut params.transition.latch_command_position, latch)
        .on_hover_text("At a switch, x_d on the contacting axis is the motion command x_m, not the measured x: the spring K_d that Φ switches in starts unstretched (no energy from nowhere, no steady pull on the force). Off: the paper's eq. (13).")
        .changed();
    changed
}

/// Groups in display order: the paper's grouping first.
fn groups<T>(specs: &[ParamSpec<T>]) -> Vec<&'static str> {
    let mut out: Vec<&'static str> = Vec::new();
    for spec in specs {
        if !out.contains(&spec.group) {
            out.push(spec.group);
        }
    }
    out
}

/// What the panel draws from.
pub struct TuningView<'a> {
    /// The accepted sets (what the GUI sent; what runs once a gain ramp is through).
    pub params: &'a ControllerParams,
    pub plant: &'a PlantParams,
    /// The loaded preset's and the run's plant (the reference of "modified").
    pub reference_params: &'a ControllerParams,
    pub reference_plant: &'a PlantParams,
    /// What the control thread reports running.
    pub running_params: &'a ControllerParams,
}

/// The whole panel.
pub fn show(ui: &mut Ui, view: &TuningView, state: &mut TuningState, ramp_s: &mut f64) -> TuningOutcome {
    let mut out = TuningOutcome::default();
    state.active = None;
    controller_header(ui, view, state, ramp_s, &mut out);
    undo_redo_row(ui, state, &mut out);
    let running = Running {
        value: view.running_params,
    };
    let mut candidate = *view.params;
    for group in groups(CONTROLLER_SPECS) {
        controller_group(ui, group, view, &running, &mut candidate, state, &mut out);
    }
    ui.separator();
    plant_section(ui, view, state, &mut out);
    out
}

/// The heading, the gain ramp and the revert button of the controller's set.
fn controller_header(ui: &mut Ui, view: &TuningView, state: &TuningState, ramp_s: &mut f64, out: &mut TuningOutcome) {
    let params_modified = view.params != view.reference_params;
    ui.horizontal(|ui| {
        ui.heading("Tuning");
        if params_modified {
            ui.label(RichText::new("* modified since preset").color(MODIFIED_COLOR));
        }
    });
    ui.horizontal(|ui| {
        ui.label("Gain ramp")
            .on_hover_text("Edits are blended into the running set over this time instead of stepped");
        ui.add(egui::DragValue::new(ramp_s).range(0.0..=5.0).speed(0.01).suffix(" s"));
        if ui
            .add_enabled(
                params_modified || state.refused.keys().any(|k| k.set == ParamSet::Controller),
                egui::Button::new("Revert to preset"),
            )
            .clicked()
        {
            out.revert_params = true;
        }
    });
}

/// Undo and redo, each naming the edit it would take back or do again.
fn undo_redo_row(ui: &mut Ui, state: &TuningState, out: &mut TuningOutcome) {
    ui.horizontal(|ui| {
        let undo_hover = state.next_undo().map_or("Nothing to undo".to_string(), |e| {
            format!("{}: back to {}", e.key.display(), format_value(e.before))
        });
        let redo_hover = state.next_redo().map_or("Nothing to redo".to_string(), |e| {
            format!("{}: again {}", e.key.display(), format_value(e.after))
        });
        let can_undo = state.next_undo().is_some();
        let can_redo = state.next_redo().is_some();
        out.undo |= ui
            .add_enabled(can_undo, egui::Button::new("Undo (Ctrl+Z)"))
            .on_hover_text(&undo_hover)
            .on_disabled_hover_text(&undo_hover)
            .clicked();
        out.redo |= ui
            .add_enabled(can_redo, egui::Button::new("Redo (Ctrl+Shift+Z)"))
            .on_hover_text(&redo_hover)
            .on_disabled_hover_text(&redo_hover)
            .clicked();
    })
    .response
    .on_hover_text("With the pointer on a field, Ctrl+Z undoes that field's latest edit");
}

/// One group of the controller's fields under its header (marked when modified, opened when a
/// value is refused), with the role and mode pickers where they belong.
fn controller_group(
    ui: &mut Ui,
    group: &'static str,
    view: &TuningView,
    running: &Running<ControllerParams>,
    candidate: &mut ControllerParams,
    state: &mut TuningState,
    out: &mut TuningOutcome,
) {
    let in_group = |s: &&ParamSpec<ControllerParams>| s.group == group;
    let modified = CONTROLLER_SPECS
        .iter()
        .filter(in_group)
        .any(|s| s.elements(view.params).ne(s.elements(view.reference_params)));
    let refused = CONTROLLER_SPECS.iter().filter(in_group).any(|s| {
        state
            .refused
            .keys()
            .any(|k| k.set == ParamSet::Controller && k.path == s.path)
    });
    let title = match (refused, modified) {
        (true, _) => RichText::new(format!("{group} — refused value")).color(REFUSED_COLOR),
        (false, true) => RichText::new(format!("{group} *")),
        _ => RichText::new(group),
    };
    let open_by_default = group != "Nominal model" && group != "Force-position baseline";
    let mut header = egui::CollapsingHeader::new(title)
        .id_salt(group)
        .default_open(open_by_default);
    if refused {
        header = header.open(Some(true));
    }
    header.show(ui, |ui| {
        for spec in CONTROLLER_SPECS.iter().filter(in_group) {
            let values = (view.params, view.reference_params, running);
            spec_rows(ui, ParamSet::Controller, spec, values, state, out);
        }
        if group == "Transition" && role_picker(ui, candidate, view.reference_params) {
            out.params_candidate = Some(*candidate);
        }
        if group == "Inner loop" && inner_mode_picker(ui, candidate, view.reference_params) {
            out.params_candidate = Some(*candidate);
        }
    });
}

/// The plant and environment knobs, by group, with their revert button.
fn plant_section(ui: &mut Ui, view: &TuningView, state: &mut TuningState, out: &mut TuningOutcome) {
    let plant_modified = view.plant != view.reference_plant;
    ui.horizontal(|ui| {
        ui.heading("Plant and environment");
        if ui
            .add_enabled(
                plant_modified || state.refused.keys().any(|k| k.set == ParamSet::Plant),
                egui::Button::new("Revert"),
            )
            .clicked()
        {
            out.revert_plant = true;
        }
    });
    let running_plant = Running { value: view.plant };
    for group in groups(PLANT_SPECS) {
        egui::CollapsingHeader::new(group)
            .id_salt(("plant", group))
            .default_open(group == "Platform" || group == "F/T sensor")
            .show(ui, |ui| {
                for spec in PLANT_SPECS.iter().filter(|s| s.group == group) {
                    let values = (view.plant, view.reference_plant, &running_plant);
                    spec_rows(ui, ParamSet::Plant, spec, values, state, out);
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(index: usize) -> FieldKey {
        FieldKey {
            set: ParamSet::Controller,
            path: "outer.damping_base_ns_per_m",
            index,
        }
    }

    #[test]
    fn undo_takes_the_active_fields_latest_edit_and_redo_gives_it_back() {
        let mut s = TuningState::default();
        s.record(
            Edit {
                key: key(0),
                before: 1.0,
                after: 2.0,
            },
            false,
        );
        s.record(
            Edit {
                key: key(1),
                before: 5.0,
                after: 6.0,
            },
            false,
        );
        // One drag is one step.
        s.record(
            Edit {
                key: key(1),
                before: 6.0,
                after: 7.0,
            },
            true,
        );
        s.active = Some(key(0));
        assert_eq!(s.take_undo().map(|e| (e.key, e.before)), Some((key(0), 1.0)));
        s.active = None;
        let e = s.take_undo().unwrap();
        assert_eq!((e.key, e.before, e.after), (key(1), 5.0, 7.0));
        assert_eq!(s.take_undo(), None);
        assert_eq!(s.take_redo().map(|e| e.after), Some(7.0));
        assert_eq!(s.take_redo().map(|e| e.after), Some(2.0));
        assert_eq!(s.take_redo(), None);
    }

    #[test]
    fn a_log_slider_spans_two_decades_around_the_preset_value() {
        // B_0: the domain is 1e-3..=1e6 or so; the slider covers 30..=3000 around 300.
        let (lo, hi, log) = slider_range(0.0, 1e6, 300.0, 300.0);
        assert!(log);
        assert_eq!((lo, hi), (30.0, 3000.0));
        // A value typed far outside re-centres the range on it.
        let (lo, hi, _) = slider_range(0.0, 1e6, 300.0, 60_000.0);
        assert_eq!((lo, hi), (6000.0, 600_000.0));
        // Narrow domains keep their whole range, linear.
        assert_eq!(slider_range(0.0, 1.0, 0.5, 0.5), (0.0, 1.0, false));
        assert_eq!(slider_range(-5.0, 5.0, 0.5, 0.5), (-5.0, 5.0, false));
        // A stiffness from 0 with the preset at 50 N/m: 5 .. 500 N/m.
        assert_eq!(slider_range(0.0, 1e5, 50.0, 50.0), (5.0, 500.0, true));
    }

    #[test]
    fn slider_values_are_rounded_to_their_resolution() {
        assert_eq!(round_to_resolution(6118.4371, 37.0), 6120.0);
        assert_eq!(round_to_resolution(0.123456, 0.002), 0.123);
        assert_eq!(round_to_resolution(5.0, 0.0), 5.0);
    }

    #[test]
    fn a_unitless_value_has_no_dash_after_it() {
        assert_eq!(unit_suffix("-"), "");
        assert_eq!(unit_suffix(""), "");
        assert_eq!(unit_suffix("N·s/m"), " N·s/m");
    }

    #[test]
    fn a_reason_names_fields_by_their_labels_and_leaves_other_words_alone() {
        assert_eq!(
            readable_reason("outer.damping_min_ns_per_m.x must not exceed outer.damping_base_ns_per_m.x."),
            "B_min X must not exceed B_0 X."
        );
        assert_eq!(
            readable_reason("transition.duration_s: 0 is below 0.01"),
            "t_t: 0 is below 0.01"
        );
        assert_eq!(readable_reason("no field here: 1.5 e.g."), "no field here: 1.5 e.g.");
    }
}
