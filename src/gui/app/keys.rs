//! The keyboard: one table of shortcuts, read by the frame and listed by the help window (F1 or
//! ?), so the help names every key there is.

use eframe::egui;
use egui::{Key, Modifiers};

use super::{Action, Step};

/// What a key does, for the frame and the help.
struct Shortcut {
    keys: &'static str,
    what: &'static str,
    /// The key and modifiers that trigger it; `None` for mouse gestures listed for completeness.
    trigger: Option<(Modifiers, Key)>,
    /// Also while a text field has the keyboard.
    always: bool,
    action: fn() -> Option<Action>,
}

/// In matching order: a shortcut with more modifiers before the same key with fewer (egui
/// matches extra Shift and Alt as well).
const SHORTCUTS: [Shortcut; 17] = [
    Shortcut {
        keys: "F12",
        what: "Emergency stop, always: no popup, window or field takes this key",
        trigger: Some((Modifiers::NONE, Key::F12)),
        always: true,
        action: || Some(Action::EmergencyStop),
    },
    Shortcut {
        keys: "Esc",
        what: "Closes what is open (a list, the help, a field being typed in); with nothing open: emergency stop",
        // Read by [`escape`]: what it does depends on what is open.
        trigger: None,
        always: true,
        action: || None,
    },
    Shortcut {
        keys: "Space",
        what: "Switch the mode (AgM ⇄ AutM), as the big button",
        trigger: Some((Modifiers::NONE, Key::Space)),
        always: false,
        action: || Some(Action::ToggleMode),
    },
    Shortcut {
        keys: "F1  or  ?",
        what: "This help",
        trigger: Some((Modifiers::NONE, Key::F1)),
        always: true,
        action: || Some(Action::ToggleHelp),
    },
    Shortcut {
        keys: "?",
        what: "",
        trigger: Some((Modifiers::NONE, Key::Questionmark)),
        always: false,
        action: || Some(Action::ToggleHelp),
    },
    Shortcut {
        keys: "P",
        what: "Pause / run the simulation",
        trigger: Some((Modifiers::NONE, Key::P)),
        always: false,
        action: || Some(Action::TogglePause),
    },
    Shortcut {
        keys: "Shift+→",
        what: "Paused: step 100 ms",
        trigger: Some((Modifiers::SHIFT, Key::ArrowRight)),
        always: false,
        action: || Some(Action::Step(Step::HundredMs)),
    },
    Shortcut {
        keys: "Ctrl+→",
        what: "Paused: step 10 ms",
        trigger: Some((Modifiers::COMMAND, Key::ArrowRight)),
        always: false,
        action: || Some(Action::Step(Step::TenMs)),
    },
    Shortcut {
        keys: "→",
        what: "Paused: step one sample (pauses first when running)",
        trigger: Some((Modifiers::NONE, Key::ArrowRight)),
        always: false,
        action: || Some(Action::Step(Step::Sample)),
    },
    Shortcut {
        keys: "Ctrl+Shift+Z",
        what: "Redo a tuning edit (of the field under the pointer, else the latest)",
        trigger: Some((Modifiers::COMMAND.plus(Modifiers::SHIFT), Key::Z)),
        always: false,
        action: || Some(Action::Redo),
    },
    Shortcut {
        keys: "Ctrl+Z",
        what: "Undo a tuning edit (of the field under the pointer, else the latest)",
        trigger: Some((Modifiers::COMMAND, Key::Z)),
        always: false,
        action: || Some(Action::Undo),
    },
    Shortcut {
        keys: "Shift-drag",
        what: "Tuning sliders and numeric fields: 10× finer",
        trigger: None,
        always: false,
        action: || None,
    },
    Shortcut {
        keys: "Drag the holder",
        what: "Hand views: push the robot; in the top view the wheel presses down in Z while held",
        trigger: None,
        always: false,
        action: || None,
    },
    Shortcut {
        keys: "Wheel / drag in a plot",
        what: "Pan time (untick follow first); Ctrl+wheel or a drag on the y axis zooms that plot's y; double-click fits it again",
        trigger: None,
        always: false,
        action: || None,
    },
    Shortcut {
        keys: "Paused: click / drag a plot",
        what: "Time cursor: the hand, Φ and the metrics show that instant",
        trigger: None,
        always: false,
        action: || None,
    },
    Shortcut {
        keys: "Ctrl+click / Shift+click",
        what: "Measuring cursors A / B: every trace at both, Δt and Δvalue",
        trigger: None,
        always: false,
        action: || None,
    },
    Shortcut {
        keys: "Hover a plot",
        what: "Every trace's value at the cursor, in each plot's corner",
        trigger: None,
        always: false,
        action: || None,
    },
];

/// The actions of this frame's shortcuts (each key consumed, so no focused widget also sees it).
/// Keys other than F12, Esc and F1 wait while a text field has the keyboard.
pub fn shortcuts(ctx: &egui::Context, open: Open, actions: &mut Vec<Action>) {
    actions.extend(escape(ctx, open));
    let typing = ctx.egui_wants_keyboard_input();
    for shortcut in &SHORTCUTS {
        let Some((modifiers, key)) = shortcut.trigger else {
            continue;
        };
        if typing && !shortcut.always {
            continue;
        }
        let pressed = ctx.input_mut(|i| {
            if key == Key::Questionmark {
                // Typed with Shift on most layouts.
                i.consume_key(modifiers, key)
            } else {
                consume_exact(&mut i.events, modifiers, key)
            }
        });
        if pressed && let Some(action) = (shortcut.action)() {
            actions.push(action);
        }
    }
}

/// What was open in the last frame, for Esc.
#[derive(Clone, Copy, Debug, Default)]
pub struct Open {
    /// A text field had the keyboard. egui itself takes the focus away when Esc arrives, before
    /// the frame runs, so this frame cannot tell.
    pub typing: bool,
    /// The shortcut help is shown.
    pub help: bool,
}

/// Esc closes what is open before it stops the robot: a text field being typed in drops its
/// text and an open list or menu closes (both read Esc themselves, so it is left to them); the
/// help closes. With nothing open it is the emergency stop. F12 stops whatever is open.
fn escape(ctx: &egui::Context, open: Open) -> Option<Action> {
    let pressed = ctx.input(|i| {
        i.events.iter().any(|e| {
            matches!(e, egui::Event::Key { key: Key::Escape, pressed: true, modifiers, .. }
                if modifiers.matches_exact(Modifiers::NONE))
        })
    });
    if !pressed || open.typing || ctx.egui_wants_keyboard_input() || egui::Popup::is_any_open(ctx) {
        return None;
    }
    ctx.input_mut(|i| consume_exact(&mut i.events, Modifiers::NONE, Key::Escape));
    Some(if open.help {
        Action::ToggleHelp
    } else {
        Action::EmergencyStop
    })
}

/// Takes the presses of `key` with exactly `modifiers` (as the event carried them): Ctrl+→ must
/// not also be →, and egui's own matching ignores extra Shift.
fn consume_exact(events: &mut Vec<egui::Event>, modifiers: Modifiers, key: Key) -> bool {
    let before = events.len();
    events.retain(|e| {
        !matches!(e, egui::Event::Key { key: k, pressed: true, modifiers: m, .. }
            if *k == key && m.matches_exact(modifiers))
    });
    events.len() < before
}

/// A first run on the simulated gantry, the paper's workflow in four steps.
pub const FIRST_RUN: [(&str, &str); 5] = [
    (
        "1. Guide",
        "Drag the blue ring in the virtual hand's top view: your hand pulls the holder through a spring, and the robot follows the force (augmentation mode, AgM).",
    ),
    (
        "2. Press",
        "Bring the tool down onto the platform (drag in the side view, or scroll while dragging in the top view) and press: the robot amplifies your push, K_h F_h, into the contact force.",
    ),
    (
        "3. Switch",
        "Press Space (or the switch button) when the readiness light is green: the command is at rest (Theorem 1), and Φ ramps from 0 to 1 (eq. 8).",
    ),
    (
        "4. Let go",
        "Release the mouse. In autonomous mode (AutM) the robot keeps the position and the contact force on its own; the force plot shows what the handover cost.",
    ),
    (
        "Then",
        "Space returns to AgM. Demos (top bar) plays the paper's experiments with a scripted operator; Compare adds runs (another preset, a baseline) on twin plants; Demos → Compare plays three at once.",
    ),
];

/// The help: a first run, then every key of [`SHORTCUTS`].
pub fn help_window(ctx: &egui::Context, open: &mut bool) {
    egui::Window::new("Help: a first run, and the keys")
        .open(open)
        .collapsible(false)
        .resizable(false)
        .default_pos(ctx.content_rect().center() - egui::vec2(240.0, 240.0))
        .show(ctx, |ui| {
            ui.set_max_width(560.0);
            ui.strong("A first run on the simulated gantry");
            egui::Grid::new("first_run").num_columns(2).show(ui, |ui| {
                for (step, what) in FIRST_RUN {
                    ui.strong(step);
                    ui.add(egui::Label::new(what).wrap());
                    ui.end_row();
                }
            });
            ui.separator();
            ui.strong("Keys");
            egui::Grid::new("shortcuts")
                .striped(true)
                .num_columns(2)
                .show(ui, |ui| {
                    for shortcut in SHORTCUTS.iter().filter(|s| !s.what.is_empty()) {
                        ui.monospace(shortcut.keys);
                        ui.label(shortcut.what);
                        ui.end_row();
                    }
                });
        });
}
