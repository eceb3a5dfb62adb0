//! The window attached to a machine that runs the controller itself (the link form's "Attach to
//! controller on machine"): a thread owns the [`TunerClient`], turns the machine's telemetry into
//! samples for the same history, plots and metrics as a local run, and sends the window's gain
//! edits, mode switch, tare and emergency stop as tuner requests. The window never waits on the
//! machine, nor the machine on the window.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;

use handoff::control::Mode;
use handoff::host::control_loop::Sample;
use handoff::link::tuner_client::{
    Incoming, RequestOutcome, SampleBuilder, TunerClient, TunerClientConfig, TunerLinkCounters,
};
use handoff::link::tuner_protocol::TunerStatus;
use handoff::params::Preset;

/// What the window asks of the machine.
#[derive(Clone, Debug)]
pub enum AttachRequest {
    /// A whole preset (the window's parameter set under the loaded preset's name), over a ramp.
    Params {
        preset: Box<Preset>,
        ramp_s: f64,
    },
    Mode(Mode),
    Tare,
    EmergencyStop,
    ResetFault,
}

/// What the thread reports besides samples.
enum Report {
    Status(Box<TunerStatus<'static>>, TunerLinkCounters),
    Outcome(RequestOutcome),
    /// A change the desktop's own check refused before sending.
    NotSent(String),
}

/// The window's end of an attach.
pub struct AttachSession {
    /// `udp://HOST:PORT (controller on the machine)`.
    pub description: String,
    requests: mpsc::Sender<AttachRequest>,
    samples: mpsc::Receiver<Sample>,
    reports: mpsc::Receiver<Report>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// The machine's latest status and the desktop's counters.
    pub status: Option<TunerStatus<'static>>,
    pub counters: TunerLinkCounters,
    /// The newest sample (its mode is what a toggle switches away from).
    pub latest: Option<Sample>,
}

impl AttachSession {
    /// Connects (waits for the machine's first status, at most the startup timeout), attaches
    /// with telemetry of every sample and starts the thread.
    pub fn start(config: TunerClientConfig) -> Result<Self, String> {
        let description = format!("udp://{} (controller on the machine)", config.machine);
        let mut client = TunerClient::connect(config).map_err(|e| e.to_string())?;
        client.attach(1);
        let (requests, requests_in) = mpsc::channel();
        let (samples_out, samples) = mpsc::channel();
        let (reports_out, reports) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = stop.clone();
        let thread = std::thread::Builder::new()
            .name("handoff-attach".into())
            .spawn(move || serve(client, &requests_in, &samples_out, &reports_out, &stopped))
            .map_err(|e| format!("cannot start the attach thread: {e}"))?;
        Ok(Self {
            description,
            requests,
            samples,
            reports,
            stop,
            thread: Some(thread),
            status: None,
            counters: TunerLinkCounters::default(),
            latest: None,
        })
    }

    pub fn send(&self, request: AttachRequest) {
        // The thread ends only when the session is dropped: a send cannot fail before.
        let _ = self.requests.send(request);
    }

    /// Asks for the mode the newest sample is not in.
    pub fn toggle_mode(&self) {
        let current = self.latest.map_or(Mode::Augmentation, |s| s.controller.target_mode);
        self.send(AttachRequest::Mode(current.toggled()));
    }

    /// Hands every sample that arrived to `each`; returns what the machine said of requests (a
    /// refusal in its words) since the last call.
    pub fn drain(&mut self, mut each: impl FnMut(&Sample)) -> Vec<String> {
        for sample in self.samples.try_iter() {
            each(&sample);
            self.latest = Some(sample);
        }
        let mut said = Vec::new();
        for report in self.reports.try_iter() {
            match report {
                Report::Status(status, counters) => {
                    self.status = Some(*status);
                    self.counters = counters;
                }
                Report::Outcome(o) if o.accepted == Some(false) => {
                    said.push(format!("the machine refused {}: {}", o.kind, o.message));
                }
                Report::Outcome(o) if o.accepted.is_none() => {
                    said.push(format!("the machine did not acknowledge {}", o.kind));
                }
                Report::Outcome(_) => {}
                Report::NotSent(why) => said.push(why),
            }
        }
        said
    }

    /// The tuner line of the link form: what the machine runs beside the local preset.
    pub fn summary(&self, local: &Preset) -> String {
        let Some(s) = &self.status else {
            return "waiting for the machine's status".into();
        };
        let same = s.preset_checksum == handoff::host::target::preset_checksum(local);
        format!(
            "machine runs {} (sha256 {}…, {} the window's preset); {} control steps, {} missed; telemetry {} received, {} missing",
            s.preset_name,
            s.preset_checksum.get(..12).unwrap_or_default(),
            if same { "the same as" } else { "not" },
            s.control_steps,
            s.missed_control_steps,
            self.counters.telemetry_received,
            self.counters.telemetry_missing
        )
    }
}

impl Drop for AttachSession {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The thread: requests out, telemetry in, until the session is dropped.
fn serve(
    mut client: TunerClient,
    requests: &mpsc::Receiver<AttachRequest>,
    samples: &mpsc::Sender<Sample>,
    reports: &mpsc::Sender<Report>,
    stop: &AtomicBool,
) {
    let mut builder = SampleBuilder::default();
    while !stop.load(Ordering::Acquire) {
        for request in requests.try_iter() {
            let refused = match request {
                AttachRequest::Params { preset, ramp_s } => client.set_preset(&preset, ramp_s).err(),
                AttachRequest::Mode(mode) => {
                    client.request_mode(mode);
                    None
                }
                AttachRequest::Tare => {
                    client.tare();
                    None
                }
                AttachRequest::EmergencyStop => {
                    client.emergency_stop();
                    None
                }
                AttachRequest::ResetFault => {
                    client.reset_fault();
                    None
                }
            };
            if let Some(error) = refused {
                let _ = reports.send(Report::NotSent(error.to_string()));
            }
        }
        // Waits at most 10 ms for a packet.
        let incoming = match client.receive() {
            Ok(incoming) => incoming,
            Err(_) => continue,
        };
        for outcome in client.take_outcomes() {
            let _ = reports.send(Report::Outcome(outcome));
        }
        match incoming {
            Some(Incoming::Telemetry(t)) => {
                let _ = samples.send(builder.sample(&t));
            }
            Some(Incoming::Status(status)) => {
                let _ = reports.send(Report::Status(Box::new(status), client.counters()));
            }
            None => {}
        }
    }
}

impl crate::gui::app::HandoffApp {
    /// Connects to the machine the link form names and attaches: the local simulation pauses
    /// underneath, the views start a new run fed by the telemetry.
    pub(super) fn attach_to_machine(&mut self) {
        let config = match self.settings.link.tuner_config() {
            Ok(config) => config,
            Err(e) => {
                self.link_error = Some(e);
                return;
            }
        };
        if self.is_link() {
            self.attached = None;
            self.release_link();
        }
        match AttachSession::start(config) {
            Ok(session) => {
                self.send(handoff::runtime::Command::SetPaused(true));
                self.paused = true;
                self.run = super::RunKind::Link(session.description.clone());
                self.views = super::RunViews::begin(self.views.generation + 1, 0);
                self.compared.clear();
                self.link_error = None;
                self.info(format!(
                    "attached to {}: the machine runs the controller; gain edits, the mode switch, tare and \
                     e-stop go to it",
                    session.description
                ));
                self.attached = Some(session);
            }
            Err(e) => self.link_error = Some(e),
        }
    }

    /// Detaches (the thread ends, the socket closes).
    pub(super) fn detach(&mut self) {
        self.attached = None;
    }

    /// A frame's take while attached: the telemetry's samples into the history, the machine's
    /// words into messages, the status from the newest sample.
    pub(super) fn poll_attached(&mut self) {
        // The local simulation is paused; what it still hands over is not this run's.
        self.runtime.drain_ticks(|_| {});
        self.runtime.drain_events(|_| {});
        self.runtime.drop_retired_rigs();
        let Some(session) = &mut self.attached else { return };
        let views = &mut self.views;
        let params = self.params;
        let transmission = params.model.transmission_m_per_rad;
        let said = session.drain(|sample| {
            if sample.controller.switched {
                views.push_event(handoff::host::control_loop::LoopEvent {
                    time_s: sample.time_s,
                    kind: handoff::host::control_loop::LoopEventKind::Switched {
                        to: sample.controller.target_mode,
                    },
                });
            }
            let shown = handoff::eval::history::for_display(sample, &transmission);
            views.history.push(&shown);
            let stationary = sample
                .controller
                .command_velocity_m_per_s
                .iter()
                .all(|v| v.abs() <= params.transition.stationary_speed_m_per_s);
            views.latest = Some(handoff::runtime::Tick {
                rig_generation: views.generation,
                main: shown,
                main_stationary: stationary,
                twins: Default::default(),
            });
        });
        let machine_ramping = session.status.as_ref().is_some_and(|s| s.ramping);
        let latest = session.latest;
        self.status = handoff::runtime::LoopStatus {
            rig_generation: self.views.generation,
            sim_time_s: latest.map_or(0.0, |s| s.time_s),
            steps: session.status.as_ref().map_or(0, |s| s.control_steps),
            fault: latest.and_then(|s| s.fault),
            requested_mode: latest.map_or(Mode::Augmentation, |s| s.controller.target_mode),
            ramping: machine_ramping,
            self_clocked: true,
            ..handoff::runtime::LoopStatus::default()
        };
        for text in said {
            self.error(text);
        }
        self.cursors.scrub_s = None;
        self.views
            .metrics
            .refresh(&self.views.history, &[], &self.params, None, false);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use handoff::link::tuner_machine::{self, TunerMachineOptions};
    use handoff::sim::scenario::Scenario;

    type MachineThread = std::thread::JoinHandle<tuner_machine::TunerMachineReport>;

    /// A stand-in machine running Exp2 at 4× on loopback, its address, the desktop's, its thread.
    fn exp2_machine(stop: Option<Arc<AtomicBool>>) -> (std::net::SocketAddr, std::net::SocketAddr, MachineThread) {
        let free = || std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
        let (machine, desktop) = (free(), free());
        let mut options = TunerMachineOptions::new(
            machine,
            desktop,
            Scenario::shipped("exp2.json").unwrap(),
            Preset::paper(),
        );
        options.speed = 4.0;
        options.wait_for_desktop_s = Some(20.0);
        options.stop = stop;
        (
            machine,
            desktop,
            std::thread::spawn(move || tuner_machine::serve(options).unwrap()),
        )
    }

    #[test]
    fn the_window_attached_gets_the_machines_samples_and_its_refusals() {
        let stop = Arc::new(AtomicBool::new(false));
        let (machine, desktop, machine_thread) = exp2_machine(Some(stop.clone()));
        let mut session = AttachSession::start(TunerClientConfig::new(machine, desktop)).unwrap();
        let mut bad = Preset::paper();
        bad.controller.outer.damping_base_ns_per_m.z = -1.0;
        session.send(AttachRequest::Params {
            preset: Box::new(bad),
            ramp_s: 0.0,
        });
        session.toggle_mode();
        let (mut samples, mut said) = (0, Vec::new());
        let started = std::time::Instant::now();
        while started.elapsed() < std::time::Duration::from_secs(5)
            && !(samples > 500
                && session
                    .latest
                    .is_some_and(|s| s.controller.target_mode == Mode::Autonomous))
        {
            said.extend(session.drain(|_| samples += 1));
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        stop.store(true, Ordering::Release);
        machine_thread.join().unwrap();
        assert!(samples > 500, "{samples} samples");
        assert_eq!(session.latest.unwrap().controller.target_mode, Mode::Autonomous);
        assert!(
            said.iter()
                .any(|s| s.contains("not sent") && s.contains("damping_base_ns_per_m")),
            "the desktop's own check: {said:?}"
        );
        assert!(
            session.summary(&Preset::paper()).contains("the same as"),
            "{}",
            session.summary(&Preset::paper())
        );
    }

    type Window = egui_kittest::Harness<'static, crate::gui::app::HandoffApp>;

    /// The window, its link form set to attach to a stand-in machine running Exp2 at 4×.
    fn window_attached_to_exp2() -> (Window, MachineThread) {
        use crate::gui::tests::{harness_of, settle};
        use egui_kittest::kittest::Queryable;
        let (machine, desktop, machine_thread) = exp2_machine(None);
        let mut harness = harness_of(1400.0, 900.0, 0.25);
        settle(&mut harness, 2);
        harness.get_by_label("UDP link…").click();
        harness.step();
        let link = &mut harness.state_mut().settings.link;
        link.machine = machine.to_string();
        link.local = desktop.to_string();
        harness.get_by_label("Attach to controller on machine").click();
        harness.step();
        harness.get_by_label("Connect").click();
        harness.step();
        assert!(harness.state().attached.is_some(), "{:?}", harness.state().link_error);
        (harness, machine_thread)
    }

    /// The window attached to the controller on a (stand-in) machine running Exp2: the tuner line
    /// shows the machine's preset, a slider edit reaches the machine (its checksum becomes the
    /// edited set's), the switch button switches the machine's controller, and the whole of Exp2
    /// arrives in the history.
    #[test]
    fn the_window_attached_runs_exp2_end_to_end_and_its_edits_reach_the_machine() {
        use egui_kittest::kittest::Queryable;
        use handoff::host::target::preset_checksum;
        let (mut harness, machine_thread) = window_attached_to_exp2();
        let patience = std::time::Instant::now() + std::time::Duration::from_secs(30);
        let step_until = |harness: &mut Window, done: &dyn Fn(&crate::gui::app::HandoffApp) -> bool| {
            while !done(harness.state()) && std::time::Instant::now() < patience {
                harness.step();
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
        };
        step_until(&mut harness, &|app| app.views.history.len() > 500);
        assert!(harness.get_all_by_label_contains("machine runs paper").next().is_some());

        harness
            .get_by_role_and_label(eframe::egui::accesskit::Role::Slider, "B_0 X")
            .set_value_accesskit(250.0);
        let mut edited = Preset::paper();
        edited.controller.outer.damping_base_ns_per_m.x = 250.0;
        let edited_checksum = preset_checksum(&edited);
        step_until(&mut harness, &|app| {
            app.attached
                .as_ref()
                .and_then(|s| s.status.as_ref())
                .is_some_and(|s| s.preset_checksum == edited_checksum)
        });
        let machine_checksum = harness
            .state()
            .attached
            .as_ref()
            .and_then(|s| s.status.clone())
            .unwrap()
            .preset_checksum;
        assert_eq!(machine_checksum, edited_checksum);

        harness.get_by_label("Switch to AutM  (Space)").click();
        step_until(&mut harness, &|app| app.status.requested_mode == Mode::Autonomous);
        let switched = harness.state().views.latest.unwrap().main;
        assert_eq!(switched.controller.target_mode, Mode::Autonomous);
        assert!(
            switched.time_s < 7.0,
            "before the operator's own press at 7 s: {}",
            switched.time_s
        );

        step_until(&mut harness, &|app| {
            app.views.latest.is_some_and(|t| t.main.time_s >= 13.99)
        });
        let report = machine_thread.join().unwrap();
        harness.step();
        assert_eq!(report.control_steps, 7000);
        assert_eq!(
            harness.state().views.history.len(),
            7000,
            "every sample of Exp2 in the history"
        );
        assert_eq!(report.preset_checksum, edited_checksum);
        harness.get_by_label("Disconnect").click();
        harness.step();
        assert!(harness.state().attached.is_none());
        assert!(!harness.state().is_link());
    }
}
