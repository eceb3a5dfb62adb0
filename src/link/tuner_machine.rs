//! The stand-in machine in tuner mode (`handoff gantry-sim --controller`): the simulated gantry
//! with the controller running on the machine itself, through the same [`TargetController`] the C
//! library wraps, and Handoff attached as tuner and scope over the tuner protocol
//! ([`crate::link::tuner_protocol`], docs/protocol.md "Tuner mode").
//!
//! Every sample period (the control sample time divided by `speed`) the machine:
//! 1. reads the requests that have arrived (the socket is non-blocking; at most
//!    [`MAX_REQUESTS_PER_TICK`]) and applies them at this step boundary: a parameter change
//!    through the gain ramp, the mode switch, the tare, emergency stop and reset; each is answered
//!    with a status packet (a refused one names its field, and the running parameters stay);
//! 2. runs one control step on its own measurement and advances the plant with the command;
//! 3. sends every Nth sample as telemetry (with the plant's truth), and a status every 0.1 s.
//!
//! Nothing in the cycle waits on the desktop: a send the socket will not take is counted and
//! dropped, so a slow, stalled or vanished desktop costs telemetry samples, never a control step.
//! The scenario (and its scripted operator, who presses the machine's switch) starts at the
//! first attach, as the plain stand-in starts at the first command.

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::common::fixed_text::FaultText;
use crate::common::signals::PlantTruth;
use crate::control::{ControllerKind, Mode};
use crate::host::backend::Backend;
use crate::host::target::{TargetController, TargetStep};
use crate::link::auth::{LinkKey, TAG_LEN};
use crate::link::protocol::{self, SESSION_UNKNOWN};
use crate::link::stand_in::{MAX_SPEED, MIN_SPEED, StandInError};
use crate::link::tick_timer::{TickSummary, TickTimer};
use crate::link::tuner_protocol::{
    self, MAX_REQUEST_PAYLOAD, REQUEST_HEADER_LEN, RequestResult, STATUS_PACKET_LEN, TELEMETRY_PACKET_LEN, Telemetry,
    TunerCommand, TunerRequest, TunerStatus, telemetry_flags,
};
use crate::params::Preset;
use crate::sim::gantry::SimulatedGantry;
use crate::sim::scenario::Scenario;

/// At most this many datagrams are read per tick; the rest wait for the next one.
pub const MAX_REQUESTS_PER_TICK: u32 = 16;
/// Machine time between two status packets, s.
pub const STATUS_INTERVAL_S: f64 = 0.1;

/// How to run the machine in tuner mode.
#[derive(Clone, Debug)]
pub struct TunerMachineOptions {
    /// Where it receives requests (and sends from). Explicit: never all interfaces.
    pub listen: SocketAddr,
    /// The desktop: telemetry and status go there, requests are accepted only from there.
    pub peer: SocketAddr,
    pub scenario: Scenario,
    /// The preset the controller starts with.
    pub preset: Preset,
    pub kind: ControllerKind,
    /// Wall-clock speed factor: 1 is real time.
    pub speed: f64,
    /// Simulated time to run on after the scenario's duration.
    pub linger_s: f64,
    /// Give up when no desktop has attached within this time (`None`: wait forever).
    pub wait_for_desktop_s: Option<f64>,
    /// Set from outside to stop at the next tick.
    pub stop: Option<Arc<AtomicBool>>,
    /// This start's session (non-zero), in every telemetry and status packet.
    pub session_id: u32,
    /// The pre-shared key: outgoing packets carry its tag, requests without a valid one are
    /// dropped. `None`: the plain protocol.
    pub key: Option<LinkKey>,
}

impl TunerMachineOptions {
    pub fn new(listen: SocketAddr, peer: SocketAddr, scenario: Scenario, preset: Preset) -> Self {
        Self {
            listen,
            peer,
            scenario,
            preset,
            kind: ControllerKind::Proposed,
            speed: 1.0,
            linger_s: 0.0,
            wait_for_desktop_s: None,
            stop: None,
            session_id: rand::random_range(1..=u32::MAX),
            key: None,
        }
    }
}

/// What the machine counted.
#[derive(Clone, Debug, Default, Serialize)]
pub struct TunerMachineReport {
    pub control_steps: u64,
    /// The machine's clock: period errors and late (missed) control steps.
    pub ticks: TickSummary,
    pub telemetry_sent: u64,
    /// Telemetry the socket would not take (a desktop's loss, never a wait).
    pub telemetry_unsent: u64,
    pub status_sent: u64,
    pub requests_accepted: u64,
    pub requests_refused: u64,
    /// Requests not newer than the last handled (resends, replays): acknowledged, not applied.
    pub requests_repeated: u64,
    pub requests_malformed: u64,
    pub requests_foreign: u64,
    pub requests_unauthenticated: u64,
    pub sim_time_s: f64,
    /// Whether a desktop ever attached.
    pub attached: bool,
    pub preset_name: String,
    pub preset_checksum: String,
    /// The latched fault at the end, in words.
    pub fault: Option<String>,
    /// The plant's truth at the last control step (what a desktop cannot change).
    #[serde(skip)]
    pub final_truth: Option<PlantTruth>,
}

/// Runs the machine until the scenario (plus `linger_s`) is over, `stop` is set, or no desktop
/// attaches within `wait_for_desktop_s`.
pub fn serve(options: TunerMachineOptions) -> Result<TunerMachineReport, StandInError> {
    check_options(&options)?;
    let socket = UdpSocket::bind(options.listen).map_err(|error| StandInError::Io {
        what: format!("bind {}", options.listen),
        error,
    })?;
    socket.set_nonblocking(true).map_err(|error| StandInError::Io {
        what: "set the socket non-blocking".into(),
        error,
    })?;
    let mut machine = TunerMachine::new(&options, socket);
    let end_s = options.scenario.duration_s + options.linger_s.max(0.0);
    let started_at = Instant::now();
    let mut next_tick = Instant::now();
    loop {
        if options.stop.as_ref().is_some_and(|s| s.load(Ordering::Acquire)) {
            break;
        }
        machine.take_requests();
        if machine.report.attached {
            machine.timer.record(next_tick);
            machine.control_step();
            if machine.sim.time_s() >= end_s {
                machine.send_status();
                break;
            }
        } else if let Some(limit) = options.wait_for_desktop_s
            && started_at.elapsed().as_secs_f64() > limit
        {
            return Err(StandInError::NoHost {
                peer: options.peer,
                limit_s: limit,
            });
        }
        machine.send_status_when_due();
        next_tick += machine.period;
        let now = Instant::now();
        match next_tick.checked_duration_since(now) {
            Some(remaining) => thread::sleep(remaining),
            // Fell far behind (the machine was descheduled): the late ticks are counted; resync.
            None if now > next_tick + machine.period * 4 => next_tick = now,
            None => {}
        }
    }
    Ok(machine.finish())
}

fn check_options(options: &TunerMachineOptions) -> Result<(), StandInError> {
    let refuse = |text: String| Err(StandInError::Option(text));
    if !(options.speed.is_finite() && (MIN_SPEED..=MAX_SPEED).contains(&options.speed)) {
        return refuse(format!(
            "speed {} must lie in [{MIN_SPEED}, {MAX_SPEED}]",
            options.speed
        ));
    }
    if options.listen.ip().is_unspecified() {
        return refuse(format!(
            "--listen must be an explicit address, not {}",
            options.listen.ip()
        ));
    }
    if options.session_id == SESSION_UNKNOWN {
        return refuse("session id 0 means `unknown`; give a non-zero one".into());
    }
    Ok(())
}

/// The machine between two ticks.
struct TunerMachine<'a> {
    options: &'a TunerMachineOptions,
    socket: UdpSocket,
    sim: SimulatedGantry,
    target: TargetController,
    period: Duration,
    timer: TickTimer,
    /// Samples per telemetry packet (from the latest attach).
    telemetry_every: u32,
    switch_count: u16,
    status_sequence: u32,
    next_status_at: Instant,
    status_interval: Duration,
    last_request: Option<u32>,
    last_result: RequestResult,
    refused_field: String,
    refusal: String,
    report: TunerMachineReport,
}

impl<'a> TunerMachine<'a> {
    fn new(options: &'a TunerMachineOptions, socket: UdpSocket) -> Self {
        let sample_time_s = options.preset.controller.sample_time_s;
        let steps = ((options.scenario.duration_s + options.linger_s.max(0.0)) / sample_time_s).ceil() as usize + 1;
        // In range: the speed was checked to lie in [MIN_SPEED, MAX_SPEED].
        let period = Duration::from_secs_f64(sample_time_s / options.speed);
        Self {
            options,
            socket,
            sim: SimulatedGantry::from_scenario(&options.scenario, sample_time_s),
            target: TargetController::new(options.preset.clone(), options.kind),
            period,
            timer: TickTimer::new(period, steps),
            telemetry_every: 1,
            switch_count: 0,
            status_sequence: 0,
            next_status_at: Instant::now(),
            status_interval: Duration::from_secs_f64(STATUS_INTERVAL_S / options.speed),
            last_request: None,
            last_result: RequestResult::Accepted,
            refused_field: String::new(),
            refusal: String::new(),
            report: TunerMachineReport::default(),
        }
    }

    /// 2.–3. One control step on the machine's own measurement, the plant advanced with its
    /// command, and the sample sent when it is the Nth.
    fn control_step(&mut self) {
        // The simulated gantry's read and write cannot fail.
        let measurement = self.sim.read().unwrap_or_default();
        let truth = self.sim.truth();
        self.report.final_truth = truth;
        let step = self.target.step(&measurement);
        let _ = self.sim.write(&step.command);
        if step.sample.controller.switched {
            self.switch_count = self.switch_count.wrapping_add(1);
        }
        if self
            .report
            .control_steps
            .is_multiple_of(u64::from(self.telemetry_every))
        {
            let telemetry = telemetry_of(&step, truth, self.report.control_steps as u32, self.switch_count);
            self.send_telemetry(&Telemetry {
                session_id: self.options.session_id,
                ..telemetry
            });
        }
        self.report.control_steps += 1;
    }

    fn send_telemetry(&mut self, telemetry: &Telemetry) {
        let encoded = tuner_protocol::encode_telemetry(telemetry);
        let mut sealed = [0u8; TELEMETRY_PACKET_LEN + TAG_LEN];
        if self.send(&encoded, &mut sealed) {
            self.report.telemetry_sent += 1;
        } else {
            self.report.telemetry_unsent += 1;
        }
    }

    /// Sends a packet (sealed with the key, if any) without waiting; false when the socket did
    /// not take it (full, or the desktop's port is closed).
    fn send(&self, packet: &[u8], sealed: &mut [u8]) -> bool {
        let datagram = match &self.options.key {
            Some(key) => key.seal(packet, None, sealed),
            None => packet,
        };
        self.socket.send_to(datagram, self.options.peer).is_ok()
    }

    /// A status every [`STATUS_INTERVAL_S`] of machine time (of wall clock before the attach).
    fn send_status_when_due(&mut self) {
        let now = Instant::now();
        if now >= self.next_status_at {
            self.send_status();
            self.next_status_at = (self.next_status_at + self.status_interval).max(now);
        }
    }

    fn send_status(&mut self) {
        // The fault in words on the stack: a status copies no text to the heap.
        let fault = self
            .target
            .fault()
            .map(|f| FaultText::from_fmt(format_args!("{}", f.reason)));
        let status = self.status(fault.as_ref().map_or("", FaultText::as_str));
        let encoded = tuner_protocol::encode_status(&status);
        let mut sealed = [0u8; STATUS_PACKET_LEN + TAG_LEN];
        self.send(&encoded, &mut sealed);
        self.status_sequence = self.status_sequence.wrapping_add(1);
        self.report.status_sent += 1;
    }

    fn status<'s>(&'s self, fault: &'s str) -> TunerStatus<'s> {
        let r = &self.report;
        TunerStatus {
            sequence: self.status_sequence,
            session_id: self.options.session_id,
            time_s: self.sim.time_s(),
            control_steps: r.control_steps,
            missed_control_steps: self.timer.late_ticks(),
            telemetry_sent: r.telemetry_sent,
            telemetry_unsent: r.telemetry_unsent,
            requests_accepted: r.requests_accepted,
            requests_refused: r.requests_refused,
            requests_dropped: r.requests_malformed + r.requests_foreign + r.requests_unauthenticated,
            last_request: self.last_request.unwrap_or(0),
            last_result: self.last_result,
            fault_code: self.target.fault().map_or(0, |f| f.reason.code()),
            max_period_error_us: (self.timer.max_error_s() * 1e6).min(f64::from(u32::MAX)) as u32,
            ramping: self.target.target_params() != *self.target.params(),
            kind: self.options.kind,
            preset_name: self.target.preset_name().into(),
            preset_checksum: self.target.preset_checksum().into(),
            refused_field: self.refused_field.as_str().into(),
            refusal: self.refusal.as_str().into(),
            fault: fault.into(),
        }
    }

    /// 1. The requests that have arrived, read without waiting.
    fn take_requests(&mut self) {
        let mut buf = [0u8; REQUEST_HEADER_LEN + MAX_REQUEST_PAYLOAD + TAG_LEN + 1];
        for _ in 0..MAX_REQUESTS_PER_TICK {
            // Nothing there, or a transient error (an ICMP report of a desktop gone): next tick.
            let Ok((len, from)) = self.socket.recv_from(&mut buf) else {
                return;
            };
            if from != self.options.peer {
                self.report.requests_foreign += 1;
                continue;
            }
            let datagram = &buf[..len.min(buf.len())];
            let bytes = match &self.options.key {
                Some(key) => match key.open(datagram, Some(self.options.session_id)) {
                    Some(bytes) => bytes,
                    None => {
                        self.report.requests_unauthenticated += 1;
                        continue;
                    }
                },
                None => datagram,
            };
            match tuner_protocol::decode_request(bytes) {
                Ok(request) => self.handle(request),
                Err(_) => self.report.requests_malformed += 1,
            }
        }
    }

    /// Applies a request at this step boundary and answers it with a status packet.
    fn handle(&mut self, request: TunerRequest) {
        if self
            .last_request
            .is_some_and(|last| !protocol::sequence_is_newer(request.sequence, last))
        {
            self.report.requests_repeated += 1;
            self.send_status();
            return;
        }
        self.last_request = Some(request.sequence);
        let result = match request.command {
            TunerCommand::Attach { telemetry_every } => {
                self.telemetry_every = telemetry_every;
                self.report.attached = true;
                Ok(())
            }
            TunerCommand::SetParams { preset_json, ramp_s } => {
                self.target.set_params_json(&preset_json, "parameters", ramp_s)
            }
            TunerCommand::RequestMode { autonomous } => {
                self.target.request_mode(if autonomous {
                    Mode::Autonomous
                } else {
                    Mode::Augmentation
                });
                Ok(())
            }
            TunerCommand::Tare => {
                self.target.tare();
                Ok(())
            }
            TunerCommand::EmergencyStop => {
                self.target.emergency_stop();
                Ok(())
            }
            TunerCommand::ResetFault => {
                self.target.reset_fault();
                Ok(())
            }
        };
        match result {
            Ok(()) => {
                self.report.requests_accepted += 1;
                self.last_result = RequestResult::Accepted;
                self.refused_field.clear();
                self.refusal.clear();
            }
            Err(error) => {
                self.report.requests_refused += 1;
                self.last_result = RequestResult::Refused;
                self.refused_field = error.field().unwrap_or_default();
                self.refusal = error.to_string();
            }
        }
        self.send_status();
    }

    fn finish(mut self) -> TunerMachineReport {
        self.report.ticks = self.timer.summary();
        self.report.sim_time_s = self.sim.time_s();
        self.report.preset_name = self.target.preset_name().to_string();
        self.report.preset_checksum = self.target.preset_checksum().to_string();
        self.report.fault = self.target.fault().map(|f| f.reason.to_string());
        self.report
    }
}

/// The telemetry of one control step (without the session, which the machine adds).
pub fn telemetry_of(step: &TargetStep, truth: Option<PlantTruth>, sample: u32, switch_count: u16) -> Telemetry {
    use telemetry_flags::*;
    let d = &step.sample.controller;
    let mut flags = 0;
    for (on, bit) in [
        (d.target_mode == Mode::Autonomous, AUTONOMOUS),
        (step.ramping, RAMPING),
        (d.payload_tare_under_way, TARE_UNDER_WAY),
        (truth.is_some(), TRUTH_VALID),
        (truth.is_some_and(|t| t.in_contact), IN_CONTACT),
        (truth.is_some_and(|t| t.end_stop_hit), END_STOP_HIT),
        (step.command.enable, DRIVES_ENABLED),
    ] {
        if on {
            flags |= bit;
        }
    }
    let truth = truth.unwrap_or_default();
    Telemetry {
        flags,
        sample,
        session_id: 0,
        time_s: step.sample.time_s,
        phi: d.phi,
        fault_code: step.sample.fault.map_or(0, |f| f.reason.code()),
        switch_count,
        tare_failure: d.payload_tare_failure.map_or(0, tuner_protocol::tare_failure_code),
        position_m: d.position_m,
        velocity_m_per_s: d.velocity_m_per_s,
        human_force_n: step.sample.measurement.human_force_n,
        environment_force_n: d.environment_force_n,
        desired_position_m: d.desired_position_m,
        desired_force_n: d.desired_force_n,
        command_position_m: d.command_position_m,
        command_velocity_m_per_s: d.command_velocity_m_per_s,
        target_force_n: d.target_force_n,
        damping_ns_per_m: d.damping_ns_per_m,
        torque_nm: d.torque_nm,
        payload_estimate_kg: d.payload_estimate_kg,
        payload_tare_progress: d.payload_tare_progress,
        command_speed_cap_m_per_s: d.command_speed_cap_m_per_s,
        port_energy_j: d.port_energy_j,
        environment_port_energy_j: d.environment_port_energy_j,
        actuator_port_energy_j: d.actuator_port_energy_j,
        truth_position_m: truth.position_m,
        truth_velocity_m_per_s: truth.velocity_m_per_s,
        truth_human_force_n: truth.human_force_n,
        truth_contact_force_n: truth.contact_force_n,
        truth_applied_torque_nm: truth.applied_torque_nm,
    }
}
