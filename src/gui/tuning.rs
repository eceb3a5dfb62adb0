//! The tuning panel: every field of the preset, grouped as the paper groups them, from the
//! library's spec tables (ranges, units, help, equations are written there once).

use eframe::egui;
use egui::{Color32, RichText, Ui};
use handoff::axes::AxisRole;
use handoff::params::{CONTROLLER_SPECS, ControllerParams, InnerLoopMode};
use handoff::plant::PlantParams;
use handoff::plant::params::PLANT_SPECS;
use handoff::spec::ParamSpec;

const AXIS_LABELS: [&str; 3] = ["X", "Y", "Z"];
pub const MODIFIED_COLOR: Color32 = Color32::from_rgb(255, 170, 40);

/// What the user did in the panel.
#[derive(Default)]
pub struct TuningOutcome {
    pub params_changed: bool,
    pub plant_changed: bool,
    pub revert_params: bool,
    pub revert_plant: bool,
}

/// Slider range of a spec: its validation range, narrowed where it is astronomically wide so the
/// slider stays usable (the numeric field still accepts the whole validated range).
fn slider_range(min: f64, max: f64, value: f64) -> (f64, f64, bool) {
    let logarithmic = min >= 0.0 && max / min.max(1e-12) > 1e3;
    let hi = if logarithmic {
        max.min((value.abs() * 100.0).max(min * 10.0).max(1e-6))
    } else {
        max
    };
    (min, hi.max(value).min(max), logarithmic)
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

/// One numeric field (scalar or X/Y/Z) with slider, numeric entry, unit, modified mark and help.
fn spec_rows<T>(ui: &mut Ui, spec: &ParamSpec<T>, value: &mut T, reference: &T) -> bool {
    let mut changed = false;
    let help = format!("{}\n{} — {}", spec.help, spec.equation, spec.path);
    let references = (spec.get)(reference).to_vec();
    let per_axis = references.len() > 1;
    let any_modified = (spec.get)(value).iter().zip(&references).any(|(a, b)| a != b);
    ui.horizontal(|ui| {
        let mut title = RichText::new(spec.symbol).strong();
        if any_modified {
            title = title.color(MODIFIED_COLOR);
        }
        ui.label(title).on_hover_text(&help);
        ui.label(RichText::new(format!("[{}]  {}", spec.unit, spec.equation)).weak())
            .on_hover_text(&help);
        if any_modified {
            ui.label(RichText::new("* modified").color(MODIFIED_COLOR))
                .on_hover_text("Differs from the loaded preset");
        }
    });
    let elements = (spec.get_mut)(value);
    for (index, element) in elements.iter_mut().enumerate() {
        ui.horizontal(|ui| {
            let name = if per_axis {
                format!("{} {}", spec.symbol, AXIS_LABELS[index])
            } else {
                spec.symbol.to_string()
            };
            let modified = *element != references[index];
            let label_text = if per_axis {
                AXIS_LABELS[index].to_string()
            } else {
                String::from("  ")
            };
            let mut text = RichText::new(label_text).monospace();
            if modified {
                text = text.color(MODIFIED_COLOR);
            }
            ui.label(text).on_hover_text(&help);
            let (lo, hi, logarithmic) = slider_range(spec.min, spec.max, *element);
            let slider = egui::Slider::new(element, lo..=hi)
                .logarithmic(logarithmic)
                .show_value(false)
                .clamping(egui::SliderClamping::Never);
            let response = ui.add(slider).on_hover_text(&help);
            changed |= response.changed();
            // The accessible name says which field this is (tests and screen readers).
            response.widget_info(|| egui::WidgetInfo::slider(ui.is_enabled(), *element, name.clone()));
            let drag = egui::DragValue::new(element)
                .range(spec.min..=spec.max)
                .speed((hi - lo) / 500.0)
                .max_decimals(number_format(references[index]).max(3))
                .suffix(format!(" {}", spec.unit));
            changed |= ui.add(drag).on_hover_text(&help).changed();
            *element = element.clamp(spec.min, spec.max);
        });
    }
    changed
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

/// The whole panel. `params`/`plant` are the edited sets, `reference_*` the loaded preset's.
pub fn show(
    ui: &mut Ui,
    params: &mut ControllerParams,
    reference_params: &ControllerParams,
    plant: &mut PlantParams,
    reference_plant: &PlantParams,
    ramp_s: &mut f64,
) -> TuningOutcome {
    let mut out = TuningOutcome::default();
    let params_modified = params != reference_params;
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
            .add_enabled(params_modified, egui::Button::new("Revert to preset"))
            .clicked()
        {
            out.revert_params = true;
        }
    });
    for group in groups(CONTROLLER_SPECS) {
        let modified = CONTROLLER_SPECS
            .iter()
            .filter(|s| s.group == group)
            .any(|s| (s.get)(params) != (s.get)(reference_params));
        let title = if modified {
            format!("{group} *")
        } else {
            group.to_string()
        };
        let open_by_default = group != "Nominal model" && group != "Force-position baseline";
        egui::CollapsingHeader::new(title)
            .id_salt(group)
            .default_open(open_by_default)
            .show(ui, |ui| {
                for spec in CONTROLLER_SPECS.iter().filter(|s| s.group == group) {
                    out.params_changed |= spec_rows(ui, spec, params, reference_params);
                }
                if group == "Transition" {
                    out.params_changed |= role_picker(ui, params, reference_params);
                }
                if group == "Inner loop" {
                    out.params_changed |= inner_mode_picker(ui, params, reference_params);
                }
            });
    }
    ui.separator();
    let plant_modified = plant != reference_plant;
    ui.horizontal(|ui| {
        ui.heading("Plant and environment");
        if ui.add_enabled(plant_modified, egui::Button::new("Revert")).clicked() {
            out.revert_plant = true;
        }
    });
    for group in groups(PLANT_SPECS) {
        egui::CollapsingHeader::new(group)
            .id_salt(("plant", group))
            .default_open(group == "Platform" || group == "F/T sensor")
            .show(ui, |ui| {
                for spec in PLANT_SPECS.iter().filter(|s| s.group == group) {
                    out.plant_changed |= spec_rows(ui, spec, plant, reference_plant);
                }
            });
    }
    out
}
