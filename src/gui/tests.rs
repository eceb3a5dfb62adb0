//! The real UI driven through egui_kittest, with the runtime stepped synchronously (10 samples
//! per frame) so every test is deterministic. Assertions read state: what reached the control
//! loop (its status and samples), never pixels.

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use handoff::control::Mode;
use handoff::params::Preset;

use super::app::{HandoffApp, Settings};

fn app() -> HandoffApp {
    let settings = Settings {
        export_path: String::new(),
        ..Settings::default()
    };
    HandoffApp::new(settings, Preset::paper(), "paper".into(), false).expect("a manual runtime")
}

/// The app's frame in a harness of `width` × `height` whose frames last `step_s`.
pub(super) fn harness_of(width: f32, height: f32, step_s: f32) -> Harness<'static, HandoffApp> {
    Harness::builder()
        .with_size(egui::vec2(width, height))
        .with_step_dt(step_s)
        // The spec tables' symbols (Γ₁, subscripts) need the system fonts the app loads at run
        // time; the test fonts lack a few of them.
        .allow_missing_glyphs()
        .with_accessibility_check(false)
        .build_ui_state(
            |ui, app: &mut HandoffApp| {
                app.poll_runtime();
                app.draw(ui);
            },
            app(),
        )
}

/// The harness's own frame length (egui_kittest's default step).
const DEFAULT_STEP_S: f32 = 1.0 / 4.0;

fn harness() -> Harness<'static, HandoffApp> {
    harness_of(1400.0, 900.0, DEFAULT_STEP_S)
}

/// Lets the gantry settle for `frames` frames (10 samples each).
pub(super) fn settle(harness: &mut Harness<'static, HandoffApp>, frames: usize) {
    for _ in 0..frames {
        harness.step();
    }
}

fn phi(harness: &Harness<'static, HandoffApp>) -> f64 {
    harness
        .state()
        .views
        .latest
        .expect("samples arrived")
        .main
        .controller
        .phi
}

#[test]
fn the_switch_button_changes_the_mode_and_phi_ramps_over_t_t() {
    let mut harness = harness();
    settle(&mut harness, 30);
    assert_eq!(harness.state().status.requested_mode, Mode::Augmentation);
    harness.get_by_label("Switch to AutM  (Space)").click();
    settle(&mut harness, 3);
    assert_eq!(harness.state().status.requested_mode, Mode::Autonomous);
    let early = phi(&harness);
    assert!(early > 0.0 && early < 1.0, "Φ is ramping: {early}");
    // t_t = 0.2 s = 100 samples = 10 frames.
    settle(&mut harness, 12);
    assert_eq!(phi(&harness), 1.0);
    assert!(
        harness
            .state()
            .views
            .history
            .switches
            .iter()
            .any(|&(_, m)| m == Mode::Autonomous)
    );
}

#[test]
fn the_space_key_switches_both_ways() {
    let mut harness = harness();
    settle(&mut harness, 30);
    harness.key_press(egui::Key::Space);
    settle(&mut harness, 15);
    assert_eq!(harness.state().status.requested_mode, Mode::Autonomous);
    assert_eq!(phi(&harness), 1.0);
    harness.key_press(egui::Key::Space);
    settle(&mut harness, 15);
    assert_eq!(harness.state().status.requested_mode, Mode::Augmentation);
    assert_eq!(phi(&harness), 0.0);
}

#[test]
fn a_slider_edit_reaches_the_control_thread() {
    let mut harness = harness();
    settle(&mut harness, 2);
    harness.state_mut().settings.gain_ramp_s = 0.0;
    harness
        .get_by_role_and_label(egui::accesskit::Role::Slider, "B_0 X")
        .set_value_accesskit(250.0);
    settle(&mut harness, 3);
    let state = harness.state();
    assert_eq!(state.params.outer.damping_base_ns_per_m.x, 250.0);
    let running = state.status.params.expect("status arrived");
    assert_eq!(running.outer.damping_base_ns_per_m.x, 250.0, "the running set changed");
    assert_eq!(
        running.outer.damping_base_ns_per_m.y, 300.0,
        "the rest of the set is untouched"
    );
}

#[test]
fn a_drag_on_the_holder_pushes_with_a_capped_spring_force_of_the_right_sign() {
    let mut harness = harness();
    harness.state_mut().settings.hand.max_force_n = 30.0;
    settle(&mut harness, 20);
    // Find the holder on screen: the top view's rect from the painted response is not exposed,
    // so locate it through the view transform the panel uses: drag from where the tool is drawn.
    let holder = harness
        .state()
        .hand_view_holder_screen(super::panels::hand_view::Projection::Top);
    let holder = holder.expect("the top view was drawn");
    harness.drag_at(holder);
    harness.step();
    // Pull 150 px to the right (+X) and hold there.
    harness.hover_at(holder + egui::vec2(150.0, 0.0));
    settle(&mut harness, 5);
    let truth = harness.state().views.latest.unwrap().main.truth.unwrap();
    assert!(
        truth.human_force_n.x > 5.0,
        "the hand pulls toward +X: {:?}",
        truth.human_force_n
    );
    assert!(
        truth.human_force_n.norm() <= 30.0 + 1e-9,
        "capped at the maximum: {}",
        truth.human_force_n.norm()
    );
    let sensed = harness.state().views.latest.unwrap().main.controller.human_force_n.x;
    assert!(sensed > 1.0, "the controller sees it through the F/T sensor: {sensed}");
    harness.drop_at(holder + egui::vec2(150.0, 0.0));
    settle(&mut harness, 5);
    let released = harness.state().views.latest.unwrap().main.truth.unwrap().human_force_n;
    assert_eq!(released.norm(), 0.0, "releasing the mouse releases the hand");
}

#[test]
fn a_bad_preset_shows_its_field_and_leaves_the_parameters_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.json");
    let mut json: serde_json::Value = serde_json::from_str(&Preset::paper().to_json()).unwrap();
    json["controller"]["outer"]["inertia_kg"][2] = serde_json::json!(-5.0);
    std::fs::write(&path, json.to_string()).unwrap();

    let mut harness = harness();
    settle(&mut harness, 2);
    let before = harness.state().status.params.unwrap();
    harness.state_mut().settings.preset_path_field = path.display().to_string();
    harness.get_by_label("Load").click();
    settle(&mut harness, 3);
    let state = harness.state();
    let message = state.message.clone().expect("an error is shown");
    assert!(message.is_error);
    assert!(
        message.text.contains("controller.outer.inertia_kg.z"),
        "{}",
        message.text
    );
    assert_eq!(state.params, Preset::paper().controller);
    assert_eq!(
        state.status.params.unwrap(),
        before,
        "the running parameters stay as they were"
    );
    harness.get_by_label_contains("controller.outer.inertia_kg.z");
}

#[test]
fn export_writes_a_csv_with_the_header_and_every_recorded_row() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.csv");
    let mut harness = harness();
    settle(&mut harness, 20);
    harness.state_mut().settings.export_path = path.display().to_string();
    harness.get_by_label("Export…").click();
    settle(&mut harness, 2);
    harness.get_by_label("Export CSV (whole run)").click();
    harness.step();
    let recorded = harness.state().views.history.len();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), handoff::eval::record::Record::csv_header());
    let rows = lines.filter(|l| !l.starts_with('#')).count();
    // The export ran inside the frame after `recorded` was counted at most one frame earlier.
    assert!(rows > 0 && rows <= recorded, "{rows} rows for {recorded} samples");
    assert!(text.contains("time [s]") && text.contains("F_h_z [N]"));
}

#[test]
fn saving_a_preset_is_atomic_and_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mine.json");
    let mut harness = harness();
    settle(&mut harness, 2);
    harness.state_mut().params.outer.human_force_gain.z = 4.0;
    harness.state_mut().settings.preset_path_field = path.display().to_string();
    harness.get_by_label("Save").click();
    harness.step();
    let saved = Preset::load(&path).expect("a valid preset was written");
    assert_eq!(saved.controller.outer.human_force_gain.z, 4.0);
    assert!(!harness.state().message.as_ref().unwrap().is_error);
}

#[test]
fn escape_is_the_emergency_stop_and_reset_fault_clears_it() {
    use handoff::host::control_loop::LoopEventKind;
    use handoff::host::safety::FaultReason;
    let mut harness = harness();
    settle(&mut harness, 10);
    harness.key_press(egui::Key::Escape);
    settle(&mut harness, 3);
    let fault = harness.state().status.fault.expect("Esc latched a fault stop");
    assert_eq!(fault.reason, FaultReason::EmergencyStop);
    harness.get_by_label_contains("FAULT STOP at");
    assert_eq!(harness.state().mode_label().0, "FAULT STOP — drives off");
    // The plots show a gap, not x_m falling to 0: the fault samples carry no command position.
    let latest = harness.state().views.latest.unwrap().main;
    assert!(latest.controller.command_position_m.x.is_nan());
    assert!(
        (latest.controller.position_m.z - 0.12).abs() < 0.01,
        "{:?}",
        latest.controller.position_m
    );
    // The big reset button in the fault box (the top bar has one too).
    harness.get_all_by_label("Reset fault").next().unwrap().click();
    settle(&mut harness, 3);
    assert!(harness.state().status.fault.is_none());
    let kinds: Vec<_> = harness.state().views.events.iter().map(|e| e.kind).collect();
    assert_eq!(
        kinds,
        [
            LoopEventKind::FaultLatched(FaultReason::EmergencyStop),
            LoopEventKind::FaultReset
        ]
    );
    harness.get_by_label_contains("fault stop: emergency stop");

    // The export carries the event log.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.csv");
    harness.state_mut().settings.export_path = path.display().to_string();
    harness.get_by_label("Export…").click();
    settle(&mut harness, 2);
    harness.get_by_label("Export CSV (whole run)").click();
    harness.step();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.contains(" s: fault stop: emergency stop\n"),
        "{}",
        &text[text.len().saturating_sub(300)..]
    );
    assert!(text.contains(" s: fault reset\n"));
    assert!(text.lines().filter(|l| l.starts_with("# event ")).count() >= 2);
}

/// A stand-in machine on loopback (authenticating with `key` if given; stopped by the returned
/// flag) and a window showing the link form, pointed at it. The watchdog is 0.5 s: a thread of
/// a loaded 2-core machine (five sessions building) can stall for 100 ms, and the watchdog must
/// only fire once the stand-in is gone.
/// Steps the window until the link has received `packets` state packets, for at most 60 s of
/// wall time (not frames: under load a frame takes longer and a read waits for the stand-in's next
/// packet); the link's health then.
fn step_until_packets_received(
    harness: &mut Harness<'static, HandoffApp>,
    packets: u64,
) -> handoff::host::backend::LinkHealth {
    let patience = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while harness.state().status.health.unwrap_or_default().packets_received < packets
        && std::time::Instant::now() < patience
    {
        harness.step();
    }
    harness.state().status.health.expect("the link reports its health")
}

fn window_with_a_stand_in(
    key: Option<handoff::link::auth::LinkKey>,
) -> (
    Harness<'static, HandoffApp>,
    std::sync::Arc<std::sync::atomic::AtomicBool>,
    std::thread::JoinHandle<Result<handoff::link::stand_in::GantrySimReport, handoff::link::stand_in::StandInError>>,
) {
    use handoff::link::stand_in::{self, GantrySimOptions};
    use handoff::sim::scenario::Scenario;
    let port = || std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let (machine, local) = (port(), port());
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let mut options = GantrySimOptions::new(machine, local, Scenario::shipped("exp2.json").unwrap(), 0.002);
    options.stop = Some(stop.clone());
    options.wait_for_host_s = Some(20.0);
    options.key = key;
    let stand_in = std::thread::spawn(move || stand_in::serve(options));
    (window_with_the_link_form(machine, local), stop, stand_in)
}

/// A window showing the link form, pointed at `machine` from `local`, its watchdog 0.5 s.
fn window_with_the_link_form(
    machine: std::net::SocketAddr,
    local: std::net::SocketAddr,
) -> Harness<'static, HandoffApp> {
    let mut harness = harness();
    settle(&mut harness, 2);
    harness.get_by_label("UDP link…").click();
    harness.step();
    let link = &mut harness.state_mut().settings.link;
    link.machine = machine.to_string();
    link.local = local.to_string();
    link.watchdog_samples = 250;
    harness
}

/// The link form's key file authenticates the link: with the machine's key the packets pass
/// (none fails authentication); a key file that is not a key is refused before connecting, and
/// the form says why.
#[test]
fn the_link_forms_key_file_authenticates_the_link_or_says_why_not() {
    use handoff::link::auth::LinkKey;
    use std::sync::atomic::Ordering;

    let dir = tempfile::tempdir().unwrap();
    let key_file = dir.path().join("link.key");
    std::fs::write(
        &key_file,
        "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f\n",
    )
    .unwrap();
    let bad_key_file = dir.path().join("bad.key");
    std::fs::write(&bad_key_file, "zz").unwrap();
    let (mut harness, stop, stand_in) = window_with_a_stand_in(Some(LinkKey::load(&key_file).unwrap()));
    harness.state_mut().settings.link.key_file = bad_key_file.display().to_string();
    harness.get_by_label("Connect").click();
    harness.step();
    assert!(!harness.state().is_link());
    let error = harness.state().link_error.clone().unwrap_or_default();
    assert!(error.contains("bad.key"), "{error}");
    harness.step();
    harness.get_by_label_contains("not connected: ");

    harness.state_mut().settings.link.key_file = key_file.display().to_string();
    harness.get_by_label("Connect").click();
    harness.step();
    assert!(harness.state().is_link(), "{:?}", harness.state().link_error);
    let health = step_until_packets_received(&mut harness, 100);
    assert!(health.packets_received >= 100, "{health:?}");
    assert_eq!(health.packets_unauthenticated, 0, "{health:?}");
    stop.store(true, Ordering::Release);
    stand_in.join().unwrap().unwrap();
}

/// The backend selector against the UDP stand-in on loopback: Connect, samples and counters,
/// the stand-in killed, the watchdog's fault stop named in the window, Disconnect.
#[test]
fn the_udp_link_connects_streams_and_a_killed_machine_shows_its_fault() {
    use handoff::host::safety::FaultReason;
    use std::sync::atomic::Ordering;

    let (mut harness, stop, stand_in) = window_with_a_stand_in(None);
    harness.get_by_label("Connect").click();
    harness.step();
    assert!(harness.state().is_link(), "{:?}", harness.state().link_error);
    let health = step_until_packets_received(&mut harness, 300);
    assert!(health.packets_received >= 300, "{health:?}");
    assert!(health.packet_rate_hz > 0.0);
    // Every sample is recorded or counted as not recorded (a window that lags behind a loaded
    // machine drops ticks by design; it never loses them silently).
    let (recorded, dropped) = (
        harness.state().views.history.len(),
        harness.state().status.dropped_ticks,
    );
    assert!(
        recorded as u64 + dropped >= 250,
        "samples recorded: {recorded}, not recorded: {dropped}"
    );
    assert!(!harness.state().views.history.has_truth, "a machine reports no truth");
    assert!(
        harness.state().status.fault.is_none(),
        "{:?}",
        harness.state().status.fault
    );
    harness.get_by_label_contains("packets/s");
    assert!(
        harness
            .get_all_by_label_contains("connected to udp://")
            .next()
            .is_some()
    );

    // Kill the machine.
    stop.store(true, Ordering::Release);
    stand_in.join().unwrap().unwrap();
    // The host may lag the stand-in's clock (ten reads per frame need 50 frames/s): it first
    // reads the packets still queued in its socket, then the watchdog fires. Step until then,
    // bounded by wall time, one read per frame (in the fault stop each read waits one
    // watchdog time).
    harness.state_mut().manual_steps_per_frame = 1;
    let patience = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while harness.state().status.fault.is_none() && std::time::Instant::now() < patience {
        harness.step();
    }
    let fault = harness.state().status.fault.expect("a fault stop after the kill");
    assert!(
        matches!(fault.reason, FaultReason::LinkTimeout { .. }),
        "{}",
        fault.reason
    );
    harness.step();
    // In the fault box and in the event log.
    assert!(harness.get_all_by_label_contains("watchdog: no state packet").count() >= 2);
    assert!(
        harness
            .state()
            .views
            .events
            .iter()
            .any(|e| e.kind.to_string().contains("watchdog")),
        "{:?}",
        harness.state().views.events
    );

    // Back to the simulation: the socket is released, the run has truth again.
    harness.get_by_label("Disconnect").click();
    harness.step();
    harness.state_mut().manual_steps_per_frame = 10;
    settle(&mut harness, 3);
    assert!(!harness.state().is_link());
    assert!(harness.state().status.fault.is_none());
    assert!(harness.state().views.latest.unwrap().main.truth.is_some());
    let local = harness.state().settings.link.local.clone();
    std::net::UdpSocket::bind(local.as_str()).expect("the link's local address is free again");
}

#[test]
fn a_link_that_cannot_bind_says_why() {
    let mut harness = harness();
    settle(&mut harness, 2);
    let taken = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    harness.get_by_label("UDP link…").click();
    harness.step();
    harness.state_mut().settings.link.local = taken.local_addr().unwrap().to_string();
    harness.get_by_label("Connect").click();
    harness.step();
    assert!(!harness.state().is_link());
    let error = harness.state().link_error.clone().expect("an error line");
    assert!(error.contains("bind"), "{error}");
    harness.step();
    harness.get_by_label_contains("not connected: ");
}

/// Drags the holder in `projection` by `offset` px over 5 frames and holds it for `hold_frames`
/// frames (10 samples each); returns the largest |F_hand| seen.
fn drag_and_hold(
    harness: &mut Harness<'static, HandoffApp>,
    projection: super::panels::hand_view::Projection,
    offset: egui::Vec2,
    hold_frames: usize,
) -> f64 {
    let holder = harness.state().hand_view_holder_screen(projection).unwrap();
    harness.drag_at(holder);
    harness.step();
    let mut max_force: f64 = 0.0;
    for i in 1..=5 + hold_frames {
        harness.hover_at(holder + offset * (i as f32 / 5.0).min(1.0));
        harness.step();
        let truth = harness.state().views.latest.unwrap().main.truth;
        max_force = max_force.max(truth.map_or(0.0, |t| t.human_force_n.norm()));
        if harness.state().status.fault.is_some() {
            break;
        }
    }
    harness.drop_at(holder + offset);
    harness.step();
    max_force
}

#[test]
fn ordinary_drags_with_the_default_hand_stay_within_the_limits() {
    use super::panels::hand_view::Projection;
    // Quick drags (100 ms) held for 1.5 s: along X in the top view, up and along X in the side
    // view (Z has K_h = 3, the axis that reaches the 0.25 m/s limit first).
    for (projection, offset) in [
        (Projection::Top, egui::vec2(200.0, 0.0)),
        (Projection::Top, egui::vec2(0.0, -120.0)),
        (Projection::Side, egui::vec2(0.0, -60.0)),
        (Projection::Side, egui::vec2(0.0, 60.0)),
        (Projection::Side, egui::vec2(-150.0, 0.0)),
    ] {
        let mut harness = harness();
        settle(&mut harness, 20);
        let force = drag_and_hold(&mut harness, projection, offset, 75);
        assert!(force > 3.0, "{projection:?} {offset:?}: the hand pushed ({force:.1} N)");
        assert!(
            harness.state().status.fault.is_none(),
            "{projection:?} {offset:?}: {}",
            harness.state().status.fault.unwrap().reason
        );
    }
}

#[test]
fn a_hard_pull_trips_the_speed_limit_with_a_clear_message_and_reset_recovers() {
    use super::panels::hand_view::Projection;
    use handoff::host::safety::FaultReason;
    let mut harness = harness();
    harness.state_mut().settings.hand.max_force_n = 60.0;
    harness.state_mut().settings.hand.stiffness_n_per_m = 400.0;
    settle(&mut harness, 20);
    drag_and_hold(&mut harness, Projection::Side, egui::vec2(0.0, -250.0), 50);
    let fault = harness
        .state()
        .status
        .fault
        .expect("a 60 N pull up in Z exceeds 0.25 m/s");
    assert!(
        matches!(fault.reason, FaultReason::JointVelocityExceeded { axis: 2, .. }),
        "{}",
        fault.reason
    );
    harness.step();
    harness.get_by_label_contains("faster than the speed limit");
    harness.get_all_by_label("Reset fault").next().unwrap().click();
    settle(&mut harness, 5);
    assert!(harness.state().status.fault.is_none());
    assert_eq!(harness.state().status.requested_mode, Mode::Augmentation);
    let phi = phi(&harness);
    assert_eq!(phi, 0.0, "running again in AgM");
}

#[test]
fn save_plots_as_png_asks_for_a_screenshot_and_writes_the_plot_area() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plots.png");
    let mut harness = harness();
    settle(&mut harness, 5);
    harness.state_mut().settings.png_path = path.display().to_string();
    harness.get_by_label("Export…").click();
    settle(&mut harness, 2);
    harness.get_by_label("Save plots as PNG").click();
    harness.step();
    let job = harness.state().png_job.as_ref().expect("a screenshot was requested");
    let region = job.region.expect("the plot area, not the window");
    assert!(region.width() > 400.0 && region.height() > 400.0, "{region:?}");
    // The test harness has no renderer: hand the job a frame of the window's size.
    job.deliver(egui::ColorImage::filled([1400, 900], egui::Color32::DARK_GRAY));
    harness.step();
    assert!(harness.state().png_job.is_none());
    let message = harness.state().message.clone().unwrap();
    assert!(!message.is_error && message.text.contains("saved"), "{}", message.text);
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    // The whole window goes beside it, not over it.
    harness.get_by_label("Save window as PNG").click();
    harness.step();
    let job = harness.state().png_job.as_ref().expect("a screenshot was requested");
    assert_eq!(job.region, None, "the whole window");
    assert_eq!(job.path, dir.path().join("window.png"));
}

fn set_slider(harness: &mut Harness<'static, HandoffApp>, name: &str, value: f64) {
    harness
        .get_by_role_and_label(egui::accesskit::Role::Slider, name)
        .set_value_accesskit(value);
    settle(harness, 3);
}

/// The B_0 the control thread runs, all three axes.
fn running_damping_base(harness: &Harness<'static, HandoffApp>) -> handoff::common::axes::Axes {
    harness
        .state()
        .status
        .params
        .expect("status arrived")
        .outer
        .damping_base_ns_per_m
}

fn running_damping_base_x(harness: &Harness<'static, HandoffApp>) -> f64 {
    running_damping_base(harness).x
}

#[test]
fn an_edit_is_undone_with_ctrl_z_and_redone_with_ctrl_shift_z() {
    let mut harness = harness();
    settle(&mut harness, 2);
    harness.state_mut().settings.gain_ramp_s = 0.0;
    set_slider(&mut harness, "B_0 X", 250.0);
    set_slider(&mut harness, "B_0 Y", 400.0);
    assert_eq!(running_damping_base_x(&harness), 250.0);
    // The pointer is on no field: Ctrl+Z undoes the latest edit (B_0 Y), then the one before.
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    settle(&mut harness, 3);
    assert_eq!(harness.state().params.outer.damping_base_ns_per_m.y, 300.0);
    assert_eq!(running_damping_base_x(&harness), 250.0, "X is a separate edit");
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    settle(&mut harness, 3);
    assert_eq!(
        running_damping_base_x(&harness),
        180.0,
        "back to the preset's, on the control thread"
    );
    harness.key_press_modifiers(egui::Modifiers::COMMAND | egui::Modifiers::SHIFT, egui::Key::Z);
    settle(&mut harness, 3);
    assert_eq!(running_damping_base_x(&harness), 250.0, "redone");
    // The buttons do the same.
    harness.get_by_label("Undo (Ctrl+Z)").click();
    settle(&mut harness, 3);
    assert_eq!(running_damping_base_x(&harness), 180.0);
    harness.get_by_label("Redo (Ctrl+Shift+Z)").click();
    settle(&mut harness, 3);
    assert_eq!(running_damping_base_x(&harness), 250.0);
}

/// A cross-field rule (B_min ≤ B_0, checked by the library on the whole set): the value stays in
/// its field, marked, with the reason and the running value; the control thread keeps its set.
#[test]
fn a_refused_edit_stays_in_its_field_with_the_reason_and_the_loop_keeps_running_its_set() {
    use super::panels::tuning::{FieldKey, ParamSet};
    let mut harness = harness();
    settle(&mut harness, 2);
    harness.state_mut().settings.gain_ramp_s = 0.0;
    set_slider(&mut harness, "B_0 X", 10.0);
    let key = FieldKey {
        set: ParamSet::Controller,
        path: "outer.damping_base_ns_per_m",
        index: 0,
    };
    let refused = harness.state().tuning.refused.get(&key).cloned().expect("refused");
    assert_eq!(refused.value, 10.0, "the typed value is kept, not clamped");
    // The other field by its label, as the panel shows it, not by its path.
    assert!(
        refused.reason.starts_with("B_min X") && !refused.reason.contains("damping_min_ns_per_m"),
        "{}",
        refused.reason
    );
    assert_eq!(harness.state().params.outer.damping_base_ns_per_m.x, 180.0);
    assert_eq!(
        running_damping_base_x(&harness),
        180.0,
        "the control thread keeps its set"
    );
    harness.get_by_label_contains("refused, running 180 N·s/m: B_min X");
    // Lowering B_min makes the refused B_0 valid: it is sent, so the field shows what runs.
    set_slider(&mut harness, "B_min X", 5.0);
    assert!(harness.state().tuning.refused.is_empty());
    assert_eq!(running_damping_base_x(&harness), 10.0);
    assert!(harness.query_by_label_contains("refused, running").is_none());
}

#[test]
fn save_refuses_while_a_field_shows_a_refused_value_and_writes_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mine.json");
    let mut harness = harness();
    settle(&mut harness, 2);
    set_slider(&mut harness, "B_0 X", 10.0);
    harness.state_mut().settings.preset_path_field = path.display().to_string();
    harness.get_by_label("Save").click();
    settle(&mut harness, 2);
    assert!(!path.exists(), "no file written");
    let message = harness.state().message.clone().expect("a message");
    assert!(message.is_error);
    assert!(
        message.text.starts_with("not saved: B_0 X shows 10") && message.text.contains("(B_min X"),
        "{}",
        message.text
    );
    // Shown as a note next to the Save button that was clicked.
    harness.get_by_label_contains("not saved: B_0 X");
    let anchor = message.anchor.expect("anchored where the click was");
    let save = harness.get_by_label("Save").rect();
    assert!(anchor.distance(save.center()) < 60.0, "{anchor:?} vs {save:?}");

    // A set that a load would refuse is not saved either, even without a refused field.
    harness.state_mut().tuning.refused.clear();
    harness.state_mut().params.outer.damping_min_ns_per_m.x = 500.0;
    harness.get_by_label("Save").click();
    settle(&mut harness, 2);
    assert!(!path.exists());
    assert!(harness.state().message.as_ref().unwrap().text.starts_with("not saved:"));
}

fn small_harness() -> Harness<'static, HandoffApp> {
    harness_of(1280.0, 720.0, DEFAULT_STEP_S)
}

#[test]
fn the_switch_stays_in_view_at_1280_by_720_when_the_right_panel_scrolls() {
    let mut harness = small_harness();
    settle(&mut harness, 5);
    let switch = harness.get_by_label("Switch to AutM  (Space)").rect();
    let heading = harness.get_by_label("Demo and compare").rect();
    for _ in 0..5 {
        harness.get_by_label("Demo and compare").scroll_down();
        settle(&mut harness, 2);
    }
    let scrolled = harness.get_by_label("Demo and compare").rect();
    assert!(scrolled.top() < heading.top() - 50.0, "{heading:?} → {scrolled:?}");
    let after = harness.get_by_label("Switch to AutM  (Space)").rect();
    assert_eq!(after, switch, "the switch is pinned");
    assert!(after.bottom() < 720.0 && after.top() > 0.0);
    harness.get_by_label_contains("Φ = ");
    harness.get_by_label_contains("ready: robot stationary");
}

#[test]
fn the_wheel_presses_the_held_hand_and_does_not_scroll_the_panel() {
    use super::panels::hand_view::Projection;
    let mut harness = small_harness();
    settle(&mut harness, 10);
    let heading = harness.get_by_label("Demo and compare").rect();
    let holder = harness.state().hand_view_holder_screen(Projection::Top).unwrap();
    harness.drag_at(holder);
    harness.step();
    for _ in 0..10 {
        harness.event(egui::Event::MouseWheel {
            unit: egui::MouseWheelUnit::Point,
            delta: egui::vec2(0.0, -20.0),
            phase: egui::TouchPhase::Move,
            modifiers: egui::Modifiers::NONE,
            source: egui::MouseWheelSource::Wheel,
        });
        harness.step();
    }
    let depth = harness.state().hand_view.press_depth_m;
    harness.drop_at(holder);
    settle(&mut harness, 3);
    assert!(depth > 0.01, "the wheel pressed down: {depth} m");
    assert_eq!(
        harness.get_by_label("Demo and compare").rect(),
        heading,
        "the panel did not slide under the hand"
    );
}

#[test]
fn a_fault_stop_gives_the_switch_its_own_label() {
    let mut harness = harness();
    settle(&mut harness, 5);
    harness.key_press(egui::Key::Escape);
    settle(&mut harness, 3);
    harness.get_by_label(super::panels::mode_switch::FAULT_BUTTON);
    assert!(harness.query_by_label("Switch to AutM  (Space)").is_none());
    harness.key_press(egui::Key::Space);
    settle(&mut harness, 2);
    let message = harness.state().message.clone().unwrap();
    assert!(
        message.is_error && message.text.contains("reset the fault first"),
        "{}",
        message.text
    );
}

#[test]
fn f1_opens_the_shortcut_help_listing_every_key() {
    let mut harness = harness();
    settle(&mut harness, 2);
    assert!(harness.query_by_label("Help: a first run, and the keys").is_none());
    harness.key_press(egui::Key::F1);
    settle(&mut harness, 2);
    assert!(harness.state().show_help);
    harness.get_by_label("Help: a first run, and the keys");
    // The workflow before the keys: guide, press, switch, let go.
    for step in ["1. Guide", "2. Press", "3. Switch", "4. Let go"] {
        harness.get_by_label(step);
    }
    for key in [
        "F12",
        "Space",
        "Esc",
        "F1  or  ?",
        "P",
        "→",
        "Ctrl+→",
        "Shift+→",
        "Ctrl+Z",
        "Ctrl+Shift+Z",
    ] {
        harness.get_by_label(key);
    }
    harness.key_press(egui::Key::F1);
    settle(&mut harness, 2);
    assert!(!harness.state().show_help);
}

#[test]
fn step_keys_advance_one_sample_10_ms_and_100_ms_while_paused() {
    let mut harness = harness();
    settle(&mut harness, 5);
    harness.key_press(egui::Key::P);
    settle(&mut harness, 3);
    assert!(harness.state().status.paused);
    let dt = harness.state().params.sample_time_s;
    let mut t = harness.state().status.sim_time_s;
    for (modifiers, seconds) in [
        (egui::Modifiers::NONE, dt),
        (egui::Modifiers::COMMAND, 0.01),
        (egui::Modifiers::SHIFT, 0.1),
    ] {
        harness.key_press_modifiers(modifiers, egui::Key::ArrowRight);
        settle(&mut harness, 80);
        let now = harness.state().status.sim_time_s;
        assert!(
            ((now - t) - seconds).abs() < 1e-9,
            "{modifiers:?}: advanced {} s, not {seconds} s",
            now - t
        );
        t = now;
    }
}

#[test]
fn paused_the_time_cursor_puts_phi_the_hand_and_the_metrics_at_its_instant() {
    let mut harness = harness();
    settle(&mut harness, 30);
    harness.key_press(egui::Key::Space);
    settle(&mut harness, 40);
    assert_eq!(phi(&harness), 1.0);
    let switch_s = harness.state().views.history.switch_times().next().expect("a switch").0;
    harness.key_press(egui::Key::P);
    settle(&mut harness, 3);
    assert!(harness.state().status.paused);
    // Half way through t_t = 0.2 s.
    harness
        .get_by_role_and_label(egui::accesskit::Role::Slider, "time cursor")
        .set_value_accesskit(switch_s + 0.1);
    settle(&mut harness, 2);
    let shown = harness.state().shown_tick().expect("a sample at the cursor");
    assert!(
        (shown.main.time_s - (switch_s + 0.1)).abs() < 0.002,
        "{}",
        shown.main.time_s
    );
    let phi_then = shown.main.controller.phi;
    assert!(phi_then > 0.3 && phi_then < 0.7, "Φ half way: {phi_then}");
    // The progress bar and the mode line.
    assert_eq!(
        harness.get_all_by_label_contains(&format!("Φ = {phi_then:.2}")).count(),
        2
    );
    harness.get_by_label_contains("paused: showing t = ");
    let metrics = harness
        .state()
        .views
        .metrics
        .main
        .clone()
        .expect("metrics of the switch");
    // The window counts its samples' periods: it ends one period after the last sample.
    let dt = harness.state().params.sample_time_s;
    assert!(
        metrics.switch_time_s + metrics.window_s <= switch_s + 0.1 + dt + 1e-9,
        "the metrics end at the cursor: {metrics:?}"
    );
    assert!(metrics.window_s > 0.09, "{metrics:?}");
    // Running again: the views follow the newest sample.
    harness.key_press(egui::Key::P);
    settle(&mut harness, 3);
    assert_eq!(harness.state().cursors.scrub_s, None);
    assert_eq!(
        harness.state().shown_tick().unwrap().main.time_s,
        harness.state().views.latest.unwrap().main.time_s
    );
}

#[test]
fn the_tare_button_beside_phi_reaches_the_controller_and_the_passivity_indicator_reads_passive() {
    use handoff::host::control_loop::LoopEventKind;
    let mut harness = harness();
    settle(&mut harness, 10);
    harness.get_by_label("Tare payload").click();
    settle(&mut harness, 20);
    let kinds: Vec<_> = harness.state().views.events.iter().map(|e| e.kind).collect();
    assert!(kinds.contains(&LoopEventKind::PayloadTare), "{kinds:?}");
    harness.get_by_label_contains("payload (tared): ");
    // At rest the tare waits for the tool to move up and down, and says so, with its progress.
    harness.get_by_label_contains("taring 0 %: lift the tool and lower it");
    harness.get_by_label_contains("passive: port energy");
}

/// Steps frames until the main run has reached `until_s` of its scenario.
pub(super) fn play_until(harness: &mut Harness<'static, HandoffApp>, until_s: f64) {
    for _ in 0..2000 {
        if harness
            .state()
            .views
            .history
            .last_time_s()
            .is_some_and(|t| t >= until_s)
        {
            break;
        }
        settle(harness, 1);
    }
    assert!(harness.state().views.history.last_time_s().unwrap() >= until_s);
}

/// The pressing-force view's fitted y range on Z over `lo..=hi` of the app's run and its
/// compared runs, and the switch it is fitted around.
pub(super) fn pressing_fit_over(app: &HandoffApp, lo: f64, hi: f64) -> ([f64; 2], Option<f64>) {
    let twins = app.twin_views();
    let main_name = app.main_run_name();
    let data = super::panels::plots::PlotData {
        history: &app.views.history,
        main_name: &main_name,
        twins: &twins,
        events: &app.views.events,
        paused: false,
        contacting: [false, false, true],
    };
    super::panels::plots::pressing_fit(&data, 2, lo, hi).expect("a fit")
}

/// Plays Exp2 with the vac baseline through the demo panel until `until_s` of it has run.
fn exp2_compared_with_vac(until_s: f64) -> Harness<'static, HandoffApp> {
    let mut harness = harness();
    settle(&mut harness, 3);
    // What the demo panel's "vac" and "Play Exp2" do (the panel is scrolled out of view at
    // this size; the panel itself is not what this test is about).
    harness.state_mut().apply(super::app::Action::SetCompare(vec![
        super::panels::compare::Compared::Vac,
    ]));
    harness.state_mut().apply(super::app::Action::StartDemo("exp2.json"));
    play_until(&mut harness, until_s);
    assert_eq!(harness.state().views.twin_histories.len(), 1, "the baseline runs");
    harness
}

#[test]
fn the_exp2_compare_demo_shows_the_baselines_drop_tall_in_one_sign_with_named_contact_forces() {
    use handoff::eval::history::Channel;
    use handoff::eval::record::AxisChannel;
    let mut harness = exp2_compared_with_vac(9.0);
    // Legend entries name each controller's contact force; event markers add none.
    harness.get_by_label("proposed/paper: contact force");
    harness.get_by_label("proposed/paper: F_en (est.)");
    // vac's contact force and its estimate: one legend entry in each plot it is drawn in.
    assert!(harness.query_all_by_label("vac run").count() >= 4);
    harness.get_by_label_contains("y fitted around the switch");
    let app = harness.state();
    let (switch_s, _) = app.views.history.switch_times().next().expect("the switch to AutM");
    let (lo, hi) = (
        app.views.history.first_time_s().unwrap(),
        app.views.history.last_time_s().unwrap(),
    );
    let ([y_lo, y_hi], fitted_switch) = pressing_fit_over(app, lo, hi);
    assert_eq!(fitted_switch, Some(switch_s));
    // One sign: the latched target −F_d is the pressing force, positive like the contact force.
    let after = app.views.history.nearest_index(switch_s + 1.0).unwrap();
    let target = app.views.history.value(Channel::PressingTarget, 2, after);
    let f_d = app
        .views
        .history
        .value(Channel::Axis(AxisChannel::DesiredForce), 2, after);
    assert!(
        f_d < -40.0 && (target + f_d).abs() < 1e-3,
        "target {target} = −F_d = {}",
        -f_d
    );
    let contact = app
        .views
        .history
        .value(Channel::Axis(AxisChannel::TrueContactForce), 2, after);
    assert!(
        (target - contact).abs() < 10.0,
        "target {target} N beside contact {contact} N"
    );
    // Fitted around the switch, not stretched to the approach from 0 N nor to −55 N.
    assert!(y_lo > 30.0 && y_hi < 80.0, "{y_lo}..{y_hi}");
    // The baseline's drop of its estimate (the paper's measure) spans a quarter of the height.
    let ghost = &app.views.twin_histories[0];
    let before = ghost.value(
        Channel::Axis(AxisChannel::EnvironmentForceEstimate),
        2,
        ghost.nearest_index(switch_s).unwrap(),
    );
    let (vac_min, _) = ghost
        .value_range(
            Channel::Axis(AxisChannel::EnvironmentForceEstimate),
            2,
            switch_s,
            hi,
            1.0,
        )
        .unwrap();
    let drop = before - vac_min;
    assert!(drop > 3.0, "vac loses force: {drop} N");
    assert!(vac_min >= y_lo, "the drop is in view");
    assert!(drop / (y_hi - y_lo) > 0.25, "drop {drop} N of a {y_lo}..{y_hi} N plot");
    let checkboxes = |harness: &Harness<'static, HandoffApp>| {
        use egui_kittest::kittest::NodeT as _;
        let mut labels: Vec<String> = harness
            .get_all_by_role(egui::accesskit::Role::CheckBox)
            .map(|n| n.accesskit_node().label().unwrap_or_default())
            .collect();
        labels.sort();
        labels
    };
    let legend = checkboxes(&harness);
    // A fault stop and its reset draw two more marker lines, and no legend entries.
    harness.key_press(egui::Key::Escape);
    settle(&mut harness, 3);
    harness.get_all_by_label("Reset fault").next().unwrap().click();
    settle(&mut harness, 3);
    assert!(
        harness.state().views.events.len() >= 3,
        "{:?}",
        harness.state().views.events
    );
    assert_eq!(checkboxes(&harness), legend);
}

#[test]
fn ctrl_wheel_zooms_the_pressing_view_and_a_double_click_fits_it_again() {
    // Frames of 50 ms: two clicks a few frames apart are a double click (egui's 0.3 s).
    let mut harness = harness_of(1400.0, 900.0, 0.05);
    settle(&mut harness, 20);
    harness.key_press(egui::Key::Space);
    settle(&mut harness, 20);
    let note = harness.get_by_label_contains("y fitted around the switch").rect();
    // Inside the pressing plot, just above its note.
    let inside = egui::pos2(note.center().x, note.top() - 40.0);
    harness.hover_at(inside);
    settle(&mut harness, 1);
    for _ in 0..3 {
        harness.event_modifiers(
            egui::Event::MouseWheel {
                unit: egui::MouseWheelUnit::Point,
                delta: egui::vec2(0.0, 40.0),
                phase: egui::TouchPhase::Move,
                modifiers: egui::Modifiers::COMMAND,
                source: egui::MouseWheelSource::Wheel,
            },
            egui::Modifiers::COMMAND,
        );
        settle(&mut harness, 1);
    }
    settle(&mut harness, 2);
    harness.get_by_label_contains("y zoomed: double-click fits");
    for pressed in [true, false, true, false] {
        harness.event(egui::Event::PointerButton {
            pos: inside,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: egui::Modifiers::NONE,
        });
    }
    settle(&mut harness, 2);
    harness.get_by_label_contains("y fitted around the switch");
}

#[test]
fn x_y_and_z_together_draw_a_column_of_plots_for_each_axis() {
    let mut harness = harness();
    settle(&mut harness, 5);
    // Z alone: its pressing view, no plain force plot.
    assert_eq!(harness.query_all_by_label("F_h (filtered)").count(), 0);
    harness.get_by_label("−F_h (hand, filtered)");
    harness.get_by_label("X Y Z").click();
    settle(&mut harness, 3);
    assert!(harness.state().settings.plots.together);
    // X and Y with their force plots (4 plots each), Z with its pressing view and the hand's
    // (5), each with positions, B_d and Φ.
    assert_eq!(plot_areas(&harness).len(), 4 + 4 + 5);
    // One legend above the columns, each name once; none inside the short plots.
    assert_eq!(harness.query_all_by_label("x_m (command)").count(), 0);
    assert_eq!(harness.query_all_by_label("F_h (filtered)").count(), 0);
    harness.get_by_label("━ x_m (command)");
    harness.get_by_label("━ F_h (filtered)");
    harness.get_by_label("━ −F_h (hand, filtered)");
    // The "Z" of the axis row (the tuning panel has its own Z labels).
    let row = harness.get_by_label("X Y Z").rect().center().y;
    harness
        .get_all_by_label("Z")
        .find(|n| (n.rect().center().y - row).abs() < 2.0)
        .expect("the axis row's Z")
        .click();
    settle(&mut harness, 3);
    assert!(!harness.state().settings.plots.together);
    assert_eq!(harness.query_all_by_label("x_m (command)").count(), 1);
}

/// Plays the Exp2 demo (the scripted operator guides, presses and lets go) until `until_s`,
/// keeping the newest sample of every frame as the loop published it.
fn exp2_recorded(until_s: f64) -> (Harness<'static, HandoffApp>, Vec<handoff::host::control_loop::Sample>) {
    let mut harness = harness();
    settle(&mut harness, 3);
    harness.state_mut().apply(super::app::Action::StartDemo("exp2.json"));
    let mut recorded = Vec::new();
    for _ in 0..2000 {
        settle(&mut harness, 1);
        let latest = harness.state().views.latest.expect("samples arrived").main;
        recorded.push(latest);
        if latest.time_s >= until_s {
            break;
        }
    }
    assert!(recorded.last().unwrap().time_s >= until_s);
    (harness, recorded)
}

#[test]
fn scrubbed_the_hand_views_show_the_recorded_hand_force_and_contact_not_zeros() {
    let (mut harness, recorded) = exp2_recorded(4.0);
    // An instant where the operator pushes the tool onto the platform.
    let then = recorded
        .iter()
        .rev()
        .find(|s| s.truth.is_some_and(|t| t.in_contact && t.human_force_n.norm() > 5.0))
        .copied()
        .expect("the demo's operator presses on the platform");
    let truth_then = then.truth.unwrap();
    harness.key_press(egui::Key::P);
    settle(&mut harness, 3);
    harness
        .get_by_role_and_label(egui::accesskit::Role::Slider, "time cursor")
        .set_value_accesskit(then.time_s);
    settle(&mut harness, 2);
    let shown = harness.state().shown_tick().expect("a sample at the cursor");
    assert_eq!(shown.main.time_s, then.time_s);
    let truth = shown.main.truth.expect("the truth is shown");
    assert!(
        (truth.human_force_n - truth_then.human_force_n).norm() < 1e-4,
        "{:?} vs the recorded {:?}",
        truth.human_force_n,
        truth_then.human_force_n
    );
    assert!(truth.in_contact);
    let f = truth_then.human_force_n.map(|v| super::without_negative_zero(v, 1));
    harness.get_by_label_contains(&format!("F_hand = ({:+.1}, {:+.1}, {:+.1}) N", f.x, f.y, f.z));
    harness.get_by_label(&format!(
        "Pressing force on the platform: {:.1} N",
        truth_then.contact_force_n.z.max(0.0)
    ));
    assert_eq!(
        shown.main.measurement.joint_velocity_rad_per_s,
        then.measurement.joint_velocity_rad_per_s.map(|v| v as f32 as f64),
        "the speed gauge reads the recorded speed"
    );
}

fn running_damping_base_z(harness: &Harness<'static, HandoffApp>) -> f64 {
    running_damping_base(harness).z
}

/// Types `text` into a field's numeric entry a key at a time, a few frames per key (a person
/// types about as fast), without committing it.
fn type_into(harness: &mut Harness<'static, HandoffApp>, entry: &str, text: &str) {
    harness.get_by_label(entry).click();
    settle(harness, 2);
    for c in text.chars() {
        harness.get_by_label(entry).type_text(&c.to_string());
        settle(harness, 5);
    }
}

#[test]
fn a_typed_gain_applies_only_on_enter_and_is_one_undo_step() {
    let mut harness = harness();
    settle(&mut harness, 2);
    harness.state_mut().settings.gain_ramp_s = 0.0;
    let preset = running_damping_base_z(&harness);
    type_into(&mut harness, "B_0 Z entry", "500");
    assert_eq!(
        running_damping_base_z(&harness),
        preset,
        "nothing half-typed reaches the loop"
    );
    assert_eq!(harness.state().params.outer.damping_base_ns_per_m.z, preset);
    harness.key_press(egui::Key::Enter);
    settle(&mut harness, 3);
    assert_eq!(running_damping_base_z(&harness), 500.0, "Enter commits");
    type_into(&mut harness, "B_0 Z entry", "250");
    assert_eq!(running_damping_base_z(&harness), 500.0);
    // Esc while typing drops the text and stops nothing.
    harness.key_press(egui::Key::Escape);
    settle(&mut harness, 3);
    assert_eq!(running_damping_base_z(&harness), 500.0, "Esc drops the typed text");
    assert!(harness.state().status.fault.is_none(), "Esc in a field is not the stop");
    // Focus leaving the field commits too.
    type_into(&mut harness, "B_0 Z entry", "250");
    harness.get_by_label("B_0 X entry").click();
    settle(&mut harness, 3);
    assert_eq!(running_damping_base_z(&harness), 250.0, "losing focus commits");
    // One undo step per committed value: 250 → 500 → the preset's, no 2 or 25 or 50 between.
    harness.key_press(egui::Key::Escape);
    settle(&mut harness, 2);
    harness.state_mut().tuning.active = None;
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    settle(&mut harness, 3);
    assert_eq!(running_damping_base_z(&harness), 500.0);
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    settle(&mut harness, 3);
    assert_eq!(running_damping_base_z(&harness), preset);
}

/// The preset bar's drop-down (it has no label; it shows "presets/").
fn preset_list<'a>(harness: &'a Harness<'static, HandoffApp>) -> egui_kittest::Node<'a> {
    harness
        .get_all_by_role(egui::accesskit::Role::ComboBox)
        .find(|n| n.value().as_deref() == Some("presets/"))
        .expect("the preset list")
}

#[test]
fn esc_closes_the_open_list_and_the_help_before_it_stops_and_f12_stops_whatever_is_open() {
    use handoff::host::safety::FaultReason;
    let mut harness = harness();
    settle(&mut harness, 3);
    // The preset list: Esc closes it, the robot runs on.
    preset_list(&harness).click();
    settle(&mut harness, 2);
    assert!(egui::Popup::is_any_open(&harness.ctx), "the list is open");
    harness.key_press(egui::Key::Escape);
    settle(&mut harness, 3);
    assert!(!egui::Popup::is_any_open(&harness.ctx), "Esc closed the list");
    assert!(harness.state().status.fault.is_none(), "and stopped nothing");
    // The help: Esc closes it.
    harness.key_press(egui::Key::F1);
    settle(&mut harness, 2);
    assert!(harness.state().show_help);
    harness.key_press(egui::Key::Escape);
    settle(&mut harness, 3);
    assert!(!harness.state().show_help, "Esc closed the help");
    assert!(harness.state().status.fault.is_none());
    // F12 stops with the list open, and the list is left as it was.
    preset_list(&harness).click();
    settle(&mut harness, 2);
    harness.key_press(egui::Key::F12);
    settle(&mut harness, 3);
    let fault = harness.state().status.fault.expect("F12 latched a fault stop");
    assert_eq!(fault.reason, FaultReason::EmergencyStop);
    harness.get_all_by_label("Reset fault").next().unwrap().click();
    settle(&mut harness, 3);
    assert!(harness.state().status.fault.is_none());
    // With nothing open, Esc is the stop.
    harness.key_press(egui::Key::Escape);
    settle(&mut harness, 3);
    assert!(harness.state().status.fault.is_some(), "Esc with nothing open stops");
}

#[test]
fn save_never_overwrites_a_shipped_preset_it_offers_a_new_name_and_revert_reads_the_file() {
    let shipped = std::path::Path::new("presets/paper.json");
    let before = std::fs::read(shipped).expect("the shipped preset");
    let mut harness = harness();
    settle(&mut harness, 2);
    harness.state_mut().settings.gain_ramp_s = 0.0;
    set_slider(&mut harness, "B_0 X", 250.0);
    harness.state_mut().settings.preset_path_field = "presets/paper.json".into();
    harness.get_by_label("Save").click();
    settle(&mut harness, 2);
    assert_eq!(std::fs::read(shipped).unwrap(), before, "the shipped file is untouched");
    let message = harness.state().message.clone().expect("a message");
    assert!(
        message.is_error && message.text.contains("shipped preset"),
        "{}",
        message.text
    );
    let offered = harness.state().settings.preset_path_field.clone();
    assert!(
        offered.starts_with("presets/paper-edited"),
        "a new name is offered: {offered}"
    );
    assert!(!std::path::Path::new(&offered).exists());
    // Spelled another way it is still the shipped file.
    harness.state_mut().settings.preset_path_field = "./presets/../presets/extended.json".into();
    harness.get_by_label("Save").click();
    settle(&mut harness, 2);
    assert!(
        harness
            .state()
            .message
            .as_ref()
            .unwrap()
            .text
            .contains("shipped preset")
    );

    // Revert reads the preset's file as it is on disk now.
    let dir = tempfile::tempdir().unwrap();
    let mine = dir.path().join("mine.json");
    std::fs::write(&mine, &before).unwrap();
    harness.state_mut().apply(super::app::Action::LoadPreset(mine.clone()));
    settle(&mut harness, 2);
    set_slider(&mut harness, "B_0 X", 250.0);
    let mut on_disk = Preset::load(&mine).unwrap();
    on_disk.controller.outer.damping_base_ns_per_m.x = 220.0;
    on_disk.save(&mine).unwrap();
    harness.get_by_label("Revert to preset").click();
    settle(&mut harness, 3);
    assert_eq!(harness.state().params.outer.damping_base_ns_per_m.x, 220.0);
    assert_eq!(running_damping_base_x(&harness), 220.0, "what the file holds now runs");
}

/// The plot areas of the last frame, top to bottom (and axis by axis side by side).
fn plot_areas(harness: &Harness<'static, HandoffApp>) -> Vec<egui::Rect> {
    harness
        .ctx
        .data(|d| d.get_temp(egui::Id::unique("plot areas")))
        .expect("the plots were drawn")
}

#[test]
fn at_1280_by_720_with_the_export_row_and_the_link_form_open_every_plot_keeps_its_height() {
    let mut harness = small_harness();
    settle(&mut harness, 3);
    harness.get_by_label("Export…").click();
    settle(&mut harness, 2);
    harness.get_by_label("UDP link…").click();
    settle(&mut harness, 3);
    let areas = plot_areas(&harness);
    assert_eq!(areas.len(), 5, "{areas:?}");
    for area in &areas {
        assert!(area.height() >= 48.0, "a plot squeezed to {area:?}");
    }
    // Φ's time axis (its ticks and label, about 36 px) stays above the status bar.
    let bottom = areas.last().unwrap().bottom() + 36.0;
    assert!(bottom <= 700.0, "the time axis ends at {bottom}");
}

#[test]
fn the_stacked_plots_share_a_time_origin_whatever_their_labels() {
    let mut harness = harness();
    harness.state_mut().settings.gain_ramp_s = 0.0;
    // Wide damping labels (four digits and more) beside Φ's "0.5".
    set_slider(&mut harness, "B_0 X", 1500.0);
    settle(&mut harness, 20);
    let lefts: Vec<f32> = plot_areas(&harness).iter().map(|r| r.left()).collect();
    assert!(lefts.len() >= 4, "{lefts:?}");
    let spread = lefts.iter().fold(f32::MIN, |a, &b| a.max(b)) - lefts.iter().fold(f32::MAX, |a, &b| a.min(b));
    assert!(spread < 0.5, "the plot areas start at {lefts:?}");
}

#[test]
fn exp1_opens_on_x_and_exp2_on_z_the_axes_the_experiments_are_about() {
    let mut harness = harness();
    settle(&mut harness, 2);
    harness.state_mut().apply(super::app::Action::StartDemo("exp1.json"));
    settle(&mut harness, 2);
    assert_eq!(harness.state().settings.plots.axis, 0, "Exp1 is an X-axis experiment");
    harness.state_mut().apply(super::app::Action::StartDemo("exp2.json"));
    settle(&mut harness, 2);
    assert_eq!(harness.state().settings.plots.axis, 2);
}

#[test]
fn a_blocked_switch_message_clears_at_the_next_switch_and_at_reset() {
    let mut harness = harness();
    harness.state_mut().settings.block_switch_while_moving = true;
    settle(&mut harness, 20);
    let holder = harness
        .state()
        .hand_view_holder_screen(super::panels::hand_view::Projection::Top)
        .expect("the top view was drawn");
    harness.drag_at(holder);
    harness.step();
    for i in 1..=6 {
        harness.hover_at(holder + egui::vec2(20.0 * i as f32, 0.0));
        harness.step();
    }
    harness.key_press(egui::Key::Space);
    harness.step();
    let blocked = |h: &Harness<'static, HandoffApp>| {
        h.state()
            .message
            .as_ref()
            .is_some_and(|m| m.text.starts_with("Switch blocked"))
    };
    assert!(blocked(&harness), "{:?}", harness.state().message);
    harness.drop_at(holder + egui::vec2(120.0, 0.0));
    // Let the robot come to rest, then switch.
    for _ in 0..200 {
        settle(&mut harness, 1);
        if harness.state().views.latest.is_some_and(|t| t.main_stationary) {
            break;
        }
    }
    harness.key_press(egui::Key::Space);
    settle(&mut harness, 3);
    assert_eq!(harness.state().status.requested_mode, Mode::Autonomous);
    assert!(!blocked(&harness), "stale after the switch went through");
    // And a Reset clears what was said about the run before.
    harness.state_mut().message = Some(super::app::Message::new("Switch blocked: earlier", true));
    harness.get_by_label("Reset").click();
    settle(&mut harness, 2);
    assert!(harness.state().message.is_none(), "{:?}", harness.state().message);
}

/// With no machine behind the address the watchdog stops the loop: the fault box says so once,
/// with the loop's figure, not a second time with the link's own (500 ms beside 2002 ms).
#[test]
fn a_link_without_a_machine_gives_one_fault_line() {
    let port = || std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let mut harness = window_with_the_link_form(port(), port());
    let link = &mut harness.state_mut().settings.link;
    link.watchdog_samples = 50;
    link.startup_timeout_s = 0.3;
    harness.get_by_label("Connect").click();
    let patience = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while harness.state().status.fault.is_none() && std::time::Instant::now() < patience {
        harness.step();
    }
    settle(&mut harness, 3);
    let fault = harness.state().status.fault.expect("the watchdog stopped the loop");
    let reason = fault.reason.to_string();
    let kind = reason.split(':').next().unwrap().to_string();
    let lines: Vec<String> = harness
        .get_all_by_role(egui::accesskit::Role::Label)
        .filter_map(|n| n.value())
        .filter(|text| text.starts_with(&format!("{kind}:")))
        .collect();
    assert_eq!(lines, [reason], "one line, the latched fault's");
}

#[test]
fn the_demos_are_one_click_away_in_the_top_bar_at_1280_by_720() {
    let mut harness = harness_of(1280.0, 720.0, DEFAULT_STEP_S);
    settle(&mut harness, 2);
    harness.get_by_label("Demos").click();
    settle(&mut harness, 2);
    harness.get_by_label("Exp2: press, switch and let go on Z").click();
    settle(&mut harness, 2);
    assert_eq!(
        harness.state().run,
        crate::gui::panels::commands::RunKind::Demo("exp2.json")
    );
    harness.get_by_label("Demos").click();
    settle(&mut harness, 2);
    harness.get_by_label("Back to the interactive gantry").click();
    settle(&mut harness, 2);
    assert_eq!(harness.state().run, crate::gui::panels::commands::RunKind::Interactive);
}
