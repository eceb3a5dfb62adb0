//! The gantry seen from the top (X–Y) and the side (X–Z), to scale, with the virtual hand.
//!
//! Dragging the holder sets the reference point of the hand spring (the plant's `HandInput`,
//! MuJoCo's perturbation spring): the cursor, fixed in space while the mouse is still. In the top
//! view the reference sits `press_depth` below the height the holder had when grabbed, so the
//! scroll wheel (or the press-depth field) presses down in Z. Releasing the mouse releases the
//! hand. The forces drawn come from the samples (what the plant applied), never recomputed here.

use eframe::egui;
use egui::{Color32, Pos2, Rect, Sense, Stroke, Ui, Vec2, pos2, vec2};
use handoff::common::axes::Axes;
use handoff::common::signals::{HandInput, PlantTruth};
use handoff::sim::plant::PlantParams;
use serde::{Deserialize, Serialize};

use handoff::runtime::Tick;

/// The hand's arm, persisted.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct HandSettings {
    pub stiffness_n_per_m: f64,
    pub damping_ns_per_m: f64,
    pub max_force_n: f64,
}

impl Default for HandSettings {
    fn default() -> Self {
        Self {
            // A hand, not a crane hook: soft (100 N/m: 10 N per 10 cm of cursor offset), well
            // damped (60 N·s/m: an arm resists fast motion) and capped at 30 N. With the paper's
            // K_h = 3 on Z an ordinary drag then stays below the 0.25 m/s speed limit; a long hard
            // pull up or down can still trip it, as it would on the machine.
            stiffness_n_per_m: 100.0,
            damping_ns_per_m: 60.0,
            max_force_n: 30.0,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Projection {
    /// X right, Y up.
    Top,
    /// X right, Z up.
    Side,
}

/// The hand's state between frames.
#[derive(Clone, Copy, Debug, Default)]
pub struct HandView {
    pub grabbed: Option<Projection>,
    /// Where the hand's reference point is (m).
    pub reference_m: Axes,
    /// Holder position when grabbed.
    grab_position_m: Axes,
    /// How far below the grab height the top view's reference sits (m).
    pub press_depth_m: f64,
    /// Where the holder was drawn in the top and side views (screen points).
    pub holder_screen: [Option<Pos2>; 2],
}

/// Pixels per newton of the force arrows.
const ARROW_PX_PER_N: f32 = 1.5;
/// How close to the holder a drag must start (px).
const GRAB_RADIUS_PX: f32 = 30.0;
/// Press depth per scrolled point.
const PRESS_M_PER_SCROLL_POINT: f64 = 0.0002;
pub const MAX_PRESS_DEPTH_M: f64 = 0.3;

/// Maps plant coordinates of one projection to the screen, with equal scale on both axes.
struct ViewTransform {
    rect: Rect,
    min: [f64; 2],
    scale: f64,
}

impl ViewTransform {
    fn new(available: Rect, min: [f64; 2], max: [f64; 2]) -> Self {
        let span = [max[0] - min[0], max[1] - min[1]];
        let scale = (available.width() as f64 / span[0]).min(available.height() as f64 / span[1]);
        let size = vec2((span[0] * scale) as f32, (span[1] * scale) as f32);
        let rect = Rect::from_center_size(available.center(), size);
        Self { rect, min, scale }
    }

    fn to_screen(&self, a: f64, b: f64) -> Pos2 {
        pos2(
            self.rect.left() + ((a - self.min[0]) * self.scale) as f32,
            self.rect.bottom() - ((b - self.min[1]) * self.scale) as f32,
        )
    }

    fn to_plant(&self, p: Pos2) -> [f64; 2] {
        [
            self.min[0] + (p.x - self.rect.left()) as f64 / self.scale,
            self.min[1] + (self.rect.bottom() - p.y) as f64 / self.scale,
        ]
    }
}

fn components(projection: Projection) -> (usize, usize) {
    match projection {
        Projection::Top => (0, 1),
        Projection::Side => (0, 2),
    }
}

fn arrow(painter: &egui::Painter, from: Pos2, force: Vec2, color: Color32) {
    if force.length() > 1.0 {
        painter.arrow(from, force, Stroke::new(2.5, color));
    }
}

pub const HAND_COLOR: Color32 = Color32::from_rgb(90, 170, 255);
pub const CONTACT_COLOR: Color32 = Color32::from_rgb(240, 90, 80);

/// Draws one projection and handles the drag in it. Returns the new hand input, if it changed.
#[allow(clippy::too_many_arguments)]
fn projection_view(
    ui: &mut Ui,
    projection: Projection,
    view: &mut HandView,
    (tick, twin_colors): (Option<&Tick>, &[Color32]),
    plant: &PlantParams,
    settings: &HandSettings,
    height: f32,
) -> Option<HandInput> {
    let (a, b) = components(projection);
    let margin = 0.02;
    let min = [plant.travel_min_m[a] - margin, plant.travel_min_m[b] - margin];
    let max = [plant.travel_max_m[a] + margin, plant.travel_max_m[b] + margin];
    let (response, painter) = ui.allocate_painter(vec2(ui.available_width(), height), Sense::drag());
    let t = ViewTransform::new(response.rect.shrink(4.0), min, max);
    let visuals = ui.visuals();
    let caption = draw_background(&painter, &t, projection, plant, margin, visuals);

    let tick = tick?;
    let position = tick
        .main
        .truth
        .map_or(tick.main.controller.position_m, |t| t.position_m);
    let holder = t.to_screen(position[a], position[b]);
    view.holder_screen[projection as usize] = Some(holder);
    draw_holder(&painter, &t, projection, (tick, twin_colors), holder, visuals);
    let grab = Grab {
        response: &response,
        painter: &painter,
        t: &t,
        projection,
        holder,
        position,
    };
    let hand = drag_hand(ui, &grab, view, settings);
    draw_force_readout(&painter, &t, tick, caption, visuals);
    hand
}

/// The view's ground, the tool's travel, the platform and the view's name; returns where the
/// name is.
fn draw_background(
    painter: &egui::Painter,
    t: &ViewTransform,
    projection: Projection,
    plant: &PlantParams,
    margin: f64,
    visuals: &egui::Visuals,
) -> Rect {
    let (a, b) = components(projection);
    painter.rect_filled(t.rect, 2.0, visuals.extreme_bg_color);
    // Travel of the tool.
    let travel = Rect::from_two_pos(
        t.to_screen(plant.travel_min_m[a], plant.travel_min_m[b]),
        t.to_screen(plant.travel_max_m[a], plant.travel_max_m[b]),
    );
    painter.rect_stroke(travel, 0.0, Stroke::new(1.0, Color32::GRAY), egui::StrokeKind::Inside);
    let platform = &plant.platform;
    if platform.present {
        let (lo_x, hi_x) = (
            platform.center_m[0] - platform.size_m[0] / 2.0,
            platform.center_m[0] + platform.size_m[0] / 2.0,
        );
        let rect = match projection {
            Projection::Top => Rect::from_two_pos(
                t.to_screen(lo_x, platform.center_m[1] - platform.size_m[1] / 2.0),
                t.to_screen(hi_x, platform.center_m[1] + platform.size_m[1] / 2.0),
            ),
            Projection::Side => Rect::from_two_pos(
                t.to_screen(lo_x, platform.height_m),
                t.to_screen(hi_x, plant.travel_min_m[2] - margin),
            ),
        };
        painter.rect_filled(rect, 2.0, Color32::from_rgba_unmultiplied(160, 110, 60, 140));
    }
    let name = match projection {
        Projection::Top => "top (X–Y)",
        Projection::Side => "side (X–Z)",
    };
    let galley = painter.layout_no_wrap(name.into(), egui::FontId::proportional(12.0), visuals.weak_text_color());
    caption_text(painter, t.rect.left_top() + vec2(4.0, 2.0), galley)
}

/// A caption on the view's own ground, so the travel box's line does not run through it ("top"
/// read "cop"); returns where it is.
fn caption_text(painter: &egui::Painter, left_top: egui::Pos2, galley: std::sync::Arc<egui::Galley>) -> Rect {
    let rect = Rect::from_min_size(left_top, galley.size());
    painter.rect_filled(
        rect.expand(1.0),
        2.0,
        painter.ctx().global_style().visuals.extreme_bg_color,
    );
    painter.galley(left_top, galley, egui::Color32::PLACEHOLDER);
    rect
}

/// The compared runs' tools (a ring in each run's colour), the tool and its holder, and the
/// forces on it.
fn draw_holder(
    painter: &egui::Painter,
    t: &ViewTransform,
    projection: Projection,
    (tick, twin_colors): (&Tick, &[Color32]),
    holder: Pos2,
    visuals: &egui::Visuals,
) {
    let (a, b) = components(projection);
    for (twin, color) in tick.twins.iter().zip(twin_colors) {
        if let Some(twin) = twin {
            let g = twin.truth.map_or(twin.controller.position_m, |t| t.position_m);
            painter.circle_stroke(t.to_screen(g[a], g[b]), 7.0, Stroke::new(2.0, *color));
        }
    }
    // Tool (filled) and the holder around it (ring).
    painter.circle_filled(holder, 5.0, visuals.strong_text_color());
    painter.circle_stroke(holder, 10.0, Stroke::new(2.0, HAND_COLOR));
    if let Some(truth) = &tick.main.truth {
        let screen = |f: &Axes| vec2(f[a] as f32, -(f[b] as f32)) * ARROW_PX_PER_N;
        arrow(painter, holder, screen(&truth.contact_force_n), CONTACT_COLOR);
        arrow(painter, holder, screen(&truth.human_force_n), HAND_COLOR);
    }
}

/// What a drag in one projection works with.
struct Grab<'a> {
    response: &'a egui::Response,
    painter: &'a egui::Painter,
    t: &'a ViewTransform,
    projection: Projection,
    /// Where the holder is drawn.
    holder: Pos2,
    /// The holder's position (m).
    position: Axes,
}

/// Grabs the holder, moves the hand's reference with the pointer (and the wheel, in the top view)
/// and releases it. Returns the new hand input, if it changed.
fn drag_hand(ui: &Ui, grab: &Grab, view: &mut HandView, settings: &HandSettings) -> Option<HandInput> {
    let Grab {
        response,
        painter,
        t,
        projection,
        holder,
        position,
    } = *grab;
    let (a, b) = components(projection);
    let mut hand = None;
    if response.drag_started()
        && let Some(pointer) = ui.input(|i| i.pointer.press_origin())
        && pointer.distance(holder) <= GRAB_RADIUS_PX
    {
        view.grabbed = Some(projection);
        view.grab_position_m = position;
    }
    if view.grabbed == Some(projection) {
        if projection == Projection::Top {
            // The wheel belongs to the hand while it is held: taken here, so the panel's scroll
            // area (which reads it after its contents) does not slide the view under the cursor.
            let scroll = ui.input_mut(|i| std::mem::take(&mut i.smooth_scroll_delta).y) as f64;
            view.press_depth_m = (view.press_depth_m - scroll * PRESS_M_PER_SCROLL_POINT).clamp(0.0, MAX_PRESS_DEPTH_M);
        }
        if let Some(pointer) = response.interact_pointer_pos().or(ui.input(|i| i.pointer.latest_pos())) {
            let [pa, pb] = t.to_plant(pointer);
            let mut reference = view.grab_position_m;
            reference[a] = pa;
            reference[b] = pb;
            if projection == Projection::Top {
                reference[2] = view.grab_position_m[2] - view.press_depth_m;
            }
            view.reference_m = reference;
            hand = Some(HandInput {
                reference_position_m: reference,
                reference_velocity_m_per_s: Axes::zeros(),
                engagement: 1.0,
                stiffness_n_per_m: settings.stiffness_n_per_m,
                damping_ns_per_m: settings.damping_ns_per_m,
                max_force_n: settings.max_force_n,
            });
            let cursor = t.to_screen(reference[a], reference[b]);
            painter.line_segment([holder, cursor], Stroke::new(1.5, HAND_COLOR.gamma_multiply(0.7)));
            painter.circle_stroke(cursor, 4.0, Stroke::new(1.5, HAND_COLOR));
        }
        if response.drag_stopped() || !ui.input(|i| i.pointer.primary_down()) {
            view.grabbed = None;
            hand = Some(HandInput::RELEASED);
        }
    }
    hand
}

/// The hand and contact force magnitudes, top right of the view; under the view's name
/// (`caption`) where the view is too narrow for both on one line.
fn draw_force_readout(painter: &egui::Painter, t: &ViewTransform, tick: &Tick, caption: Rect, visuals: &egui::Visuals) {
    if let Some(truth) = &tick.main.truth {
        let f = truth.human_force_n;
        let text = format!("hand {:.1} N   contact {:.1} N", f.norm(), truth.contact_force_n.norm());
        let galley = painter.layout_no_wrap(text, egui::FontId::proportional(12.0), visuals.text_color());
        let right_top = t.rect.right_top() + vec2(-4.0, 2.0);
        let beside = Rect::from_min_size(right_top - vec2(galley.size().x, 0.0), galley.size());
        let top = if beside.left() < caption.right() + 8.0 {
            caption.bottom() + 1.0
        } else {
            right_top.y
        };
        caption_text(painter, egui::pos2(right_top.x - galley.size().x, top), galley);
    }
}

/// What the speed gauge compares: the measured speed (x' = J q') against the joint-velocity
/// limit of the safety checks.
pub struct SpeedGauge {
    pub transmission_m_per_rad: Axes,
    pub limit_rad_per_s: Axes,
}

/// The fastest axis as a fraction of its speed limit: the operator sees the limit coming.
fn speed_gauge(ui: &mut Ui, tick: &Tick, gauge: &SpeedGauge) {
    let q_dot = tick.main.measurement.joint_velocity_rad_per_s;
    let (axis, fraction) = (0..3)
        .map(|a| (a, q_dot[a].abs() / gauge.limit_rad_per_s[a]))
        .fold((0, 0.0), |best, x| if x.1 > best.1 { x } else { best });
    let speed = q_dot[axis].abs() * gauge.transmission_m_per_rad[axis];
    let limit = gauge.limit_rad_per_s[axis] * gauge.transmission_m_per_rad[axis];
    let color = if fraction > 0.8 {
        Color32::from_rgb(230, 80, 60)
    } else if fraction > 0.5 {
        Color32::from_rgb(230, 160, 40)
    } else {
        Color32::from_rgb(80, 170, 90)
    };
    ui.add(
        egui::ProgressBar::new(fraction.min(1.0) as f32)
            .fill(color)
            .text(format!(
                "speed {} {:.3} m/s of {:.2} m/s limit",
                handoff::common::axes::AXIS_NAMES[axis],
                speed,
                limit
            )),
    )
    .on_hover_text("Beyond the joint-velocity limit the loop latches a fault stop (as on the machine)");
}

/// Both projections and the hand's readout. Returns a new hand input when it changed.
pub fn show(
    ui: &mut Ui,
    view: &mut HandView,
    (tick, twin_colors): (Option<&Tick>, &[Color32]),
    plant: &PlantParams,
    settings: &mut HandSettings,
    speed: &SpeedGauge,
) -> Option<HandInput> {
    let (top_height, side_height) = projection_heights(ui, plant);
    let shown = (tick, twin_colors);
    let mut hand = projection_view(ui, Projection::Top, view, shown, plant, settings, top_height);
    hand = projection_view(ui, Projection::Side, view, shown, plant, settings, side_height).or(hand);
    if let Some(tick) = tick {
        speed_gauge(ui, tick, speed);
    }
    ui.horizontal(|ui| {
        ui.colored_label(HAND_COLOR, "→ hand force");
        ui.colored_label(CONTACT_COLOR, "→ contact force (on the tool)");
    });
    if let Some(truth) = tick.and_then(|t| t.main.truth) {
        force_labels(ui, &truth, settings);
    }
    press_depth_row(ui, view);
    hand_spring_settings(ui, settings);
    hand
}

/// The heights of the top and side views: to scale, sharing the panel's width.
fn projection_heights(ui: &Ui, plant: &PlantParams) -> (f32, f32) {
    let width = ui.available_width();
    let span = |a: usize| plant.travel_max_m[a] - plant.travel_min_m[a] + 0.04;
    // To scale, but at most a third of the window's height for both: at 1280×720 the views
    // would otherwise fill the panel and push the demo and the metrics out of reach.
    let max_height = (ui.ctx().content_rect().height() / 3.0).max(120.0);
    let scale = (width as f64 / span(0)).min(max_height as f64 / (span(1) + span(2)));
    ((scale * span(1)) as f32, (scale * span(2)) as f32)
}

/// The hand force against its cap and the pressing force on the platform.
fn force_labels(ui: &mut Ui, truth: &PlantTruth, settings: &HandSettings) {
    let f = truth.human_force_n.map(|v| crate::gui::without_negative_zero(v, 1));
    ui.label(format!(
        "F_hand = ({:+.1}, {:+.1}, {:+.1}) N, |F| = {:.1} N (cap {:.0} N)",
        f.x,
        f.y,
        f.z,
        f.norm(),
        settings.max_force_n
    ));
    ui.label(format!(
        "Pressing force on the platform: {:.1} N{}",
        truth.contact_force_n.z.max(0.0),
        if truth.in_contact { "" } else { " (no contact)" }
    ));
}

/// The press-depth field of the top view.
fn press_depth_row(ui: &mut Ui, view: &mut HandView) {
    ui.horizontal(|ui| {
        ui.label("Press depth").on_hover_text(
            "Top view: the hand's reference sits this far below the height where you grabbed the holder. \
             Scroll while dragging to change it.",
        );
        let mut depth_mm = view.press_depth_m * 1000.0;
        if ui
            .add(
                egui::DragValue::new(&mut depth_mm)
                    .range(0.0..=MAX_PRESS_DEPTH_M * 1000.0)
                    .suffix(" mm"),
            )
            .changed()
        {
            view.press_depth_m = depth_mm / 1000.0;
        }
    });
}

/// The hand spring's stiffness, damping and force cap, with their defaults.
fn hand_spring_settings(ui: &mut Ui, settings: &mut HandSettings) {
    egui::CollapsingHeader::new("Hand spring").show(ui, |ui| {
        ui.horizontal(|ui| {
            ui.label("stiffness");
            ui.add(
                egui::DragValue::new(&mut settings.stiffness_n_per_m)
                    .range(0.0..=5000.0)
                    .suffix(" N/m"),
            );
            ui.label("damping");
            ui.add(
                egui::DragValue::new(&mut settings.damping_ns_per_m)
                    .range(0.0..=500.0)
                    .suffix(" N·s/m"),
            );
        });
        ui.horizontal(|ui| {
            ui.label("max force");
            ui.add(
                egui::DragValue::new(&mut settings.max_force_n)
                    .range(0.0..=300.0)
                    .suffix(" N"),
            );
            if ui
                .button("defaults")
                .on_hover_text("100 N/m, 60 N·s/m, 30 N: ordinary drags stay within the speed limit")
                .clicked()
            {
                *settings = HandSettings::default();
            }
        });
    });
}
