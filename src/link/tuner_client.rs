//! The desktop's end of the tuner mode: Handoff attached to a machine that runs the controller
//! (`handoff gantry-sim --controller`, or a target linking the C library). It sends requests and
//! reads the machine's telemetry and status; the machine never waits for it.
//!
//! Requests go one at a time: the one in flight is resent every [`TunerClientConfig::resend`]
//! until a status acknowledges its sequence number (`last_request`), then the next queued one
//! goes. A parameter change is validated here before it is sent, and again on the machine.
//! [`SampleBuilder`] turns telemetry into the [`Sample`]s the metrics, the verdict and the plots
//! read, so a switch in a sample that was decimated away or lost is still seen.

use std::collections::VecDeque;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::common::signals::{Measurement, PlantTruth};
use crate::control::{Diagnostics, Mode};
use crate::host::control_loop::Sample;
use crate::host::safety::{Fault, FaultReason};
use crate::link::auth::{LinkKey, TAG_LEN};
use crate::link::protocol::sequence_is_newer;
use crate::link::tuner_protocol::{
    self, MAX_REQUEST_PAYLOAD, RequestResult, STATUS_PACKET_LEN, TELEMETRY_PACKET_LEN, Telemetry, TunerCommand,
    TunerRequest, TunerStatus, telemetry_flags,
};
use crate::params::Preset;

/// Where the desktop and the machine are, and how patient the desktop is.
#[derive(Clone, Debug)]
pub struct TunerClientConfig {
    /// The machine's address: requests go there, packets are accepted only from there.
    pub machine: SocketAddr,
    /// The local address to bind (the machine's `--peer`).
    pub local: SocketAddr,
    /// How long to wait for the machine's first status.
    pub startup_timeout: Duration,
    /// How often an unacknowledged request is resent.
    pub resend: Duration,
    /// When an unacknowledged request is given up.
    pub give_up: Duration,
    pub key: Option<LinkKey>,
}

impl TunerClientConfig {
    pub fn new(machine: SocketAddr, local: SocketAddr) -> Self {
        Self {
            machine,
            local,
            startup_timeout: Duration::from_secs(2),
            resend: Duration::from_millis(100),
            give_up: Duration::from_secs(2),
            key: None,
        }
    }
}

/// Why the desktop could not attach, or refused a change before sending it.
#[derive(Debug, thiserror::Error)]
pub enum TunerClientError {
    #[error("{what}: {error}")]
    Io { what: String, error: std::io::Error },
    #[error(
        "no status from the machine at {machine} within {waited_s} s (is `handoff gantry-sim --controller` running, with --peer this address?)"
    )]
    NoMachine { machine: SocketAddr, waited_s: f64 },
    /// The change was not sent: it fails the desktop's own check (the field is named).
    #[error("not sent: {0}")]
    Invalid(String),
}

/// What a request came to.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RequestOutcome {
    pub sequence: u32,
    /// The request's kind in words (`set_params`, `request_mode`, ...).
    pub kind: &'static str,
    /// `None`: no status acknowledged it within the give-up time.
    pub accepted: Option<bool>,
    /// With a refusal: the field and the machine's words.
    pub field: String,
    pub message: String,
    /// The machine time of the status that acknowledged it.
    pub acknowledged_at_s: Option<f64>,
}

/// What arrived from the machine.
// Telemetry is nearly every packet: boxing it to shrink the enum would allocate per sample.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Incoming {
    Telemetry(Telemetry),
    Status(TunerStatus<'static>),
}

/// The desktop's counters of the tuner link.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct TunerLinkCounters {
    pub telemetry_received: u64,
    /// Telemetry samples missing between two received ones (lost, or not taken by a full socket).
    pub telemetry_missing: u64,
    /// Telemetry not newer than the last (reordered or repeated): dropped.
    pub telemetry_stale: u64,
    pub status_received: u64,
    pub malformed: u64,
    pub foreign: u64,
    pub unauthenticated: u64,
    pub resends: u64,
}

fn kind_name(command: &TunerCommand) -> &'static str {
    match command {
        TunerCommand::Attach { .. } => "attach",
        TunerCommand::SetParams { .. } => "set_params",
        TunerCommand::RequestMode { .. } => "request_mode",
        TunerCommand::Tare => "tare",
        TunerCommand::EmergencyStop => "emergency_stop",
        TunerCommand::ResetFault => "reset_fault",
    }
}

struct InFlight {
    request: TunerRequest,
    first_sent: Instant,
    last_sent: Instant,
}

/// The desktop attached to a tuner machine.
pub struct TunerClient {
    socket: UdpSocket,
    config: TunerClientConfig,
    session_id: u32,
    next_sequence: u32,
    queue: VecDeque<TunerCommand>,
    in_flight: Option<InFlight>,
    latest_status: Option<TunerStatus<'static>>,
    outcomes: Vec<RequestOutcome>,
    last_telemetry: Option<u32>,
    telemetry_every: u32,
    counters: TunerLinkCounters,
}

impl TunerClient {
    /// Binds the local address and waits for the machine's first status, which gives its session
    /// and the number to continue the requests from.
    pub fn connect(config: TunerClientConfig) -> Result<Self, TunerClientError> {
        let io = |what: &str| {
            let what = what.to_string();
            move |error| TunerClientError::Io { what, error }
        };
        let socket = UdpSocket::bind(config.local).map_err(io(&format!("bind {}", config.local)))?;
        socket
            .set_read_timeout(Some(Duration::from_millis(10)))
            .map_err(io("set the read timeout"))?;
        let mut client = Self {
            socket,
            session_id: 0,
            next_sequence: 1,
            queue: VecDeque::new(),
            in_flight: None,
            latest_status: None,
            outcomes: Vec::new(),
            last_telemetry: None,
            telemetry_every: 1,
            counters: TunerLinkCounters::default(),
            config,
        };
        let started = Instant::now();
        while client.latest_status.is_none() {
            if started.elapsed() > client.config.startup_timeout {
                return Err(TunerClientError::NoMachine {
                    machine: client.config.machine,
                    waited_s: client.config.startup_timeout.as_secs_f64(),
                });
            }
            client.receive()?;
        }
        Ok(client)
    }

    /// Queues an attach: telemetry every `telemetry_every` samples (1 ..= 1000).
    pub fn attach(&mut self, telemetry_every: u32) {
        self.queue.push_back(TunerCommand::Attach { telemetry_every });
    }

    /// Queues a preset's parameters, reached over `ramp_s`, after checking them here: a preset
    /// that fails its validation (or is too large to send) is not sent, and the field is named.
    pub fn set_preset(&mut self, preset: &Preset, ramp_s: f64) -> Result<(), TunerClientError> {
        if !(ramp_s.is_finite() && (0.0..=crate::host::target::MAX_RAMP_S).contains(&ramp_s)) {
            return Err(TunerClientError::Invalid(format!(
                "ramp_s = {ramp_s}: must lie in [0, {}] s",
                crate::host::target::MAX_RAMP_S
            )));
        }
        let preset_json = preset.to_json();
        Preset::from_json(&preset_json, "parameters").map_err(|e| TunerClientError::Invalid(e.to_string()))?;
        self.set_params_json_unchecked(preset_json, ramp_s)
    }

    /// Queues a preset's JSON as it is, without the desktop's check (the machine still checks):
    /// for a preset another tool wrote, and for tests of the machine's refusal.
    pub fn set_params_json_unchecked(&mut self, preset_json: String, ramp_s: f64) -> Result<(), TunerClientError> {
        if preset_json.len() > MAX_REQUEST_PAYLOAD {
            return Err(TunerClientError::Invalid(format!(
                "the preset's JSON has {} bytes, more than the {MAX_REQUEST_PAYLOAD} a request carries",
                preset_json.len()
            )));
        }
        self.queue.push_back(TunerCommand::SetParams { preset_json, ramp_s });
        Ok(())
    }

    pub fn request_mode(&mut self, mode: Mode) {
        self.queue.push_back(TunerCommand::RequestMode {
            autonomous: mode == Mode::Autonomous,
        });
    }

    pub fn tare(&mut self) {
        self.queue.push_back(TunerCommand::Tare);
    }

    pub fn emergency_stop(&mut self) {
        self.queue.push_back(TunerCommand::EmergencyStop);
    }

    pub fn reset_fault(&mut self) {
        self.queue.push_back(TunerCommand::ResetFault);
    }

    /// True when every request has been answered (or given up).
    pub fn idle(&self) -> bool {
        self.queue.is_empty() && self.in_flight.is_none()
    }

    /// The latest status from the machine.
    pub fn status(&self) -> Option<&TunerStatus<'static>> {
        self.latest_status.as_ref()
    }

    /// The outcomes of requests answered since the last call.
    pub fn take_outcomes(&mut self) -> Vec<RequestOutcome> {
        std::mem::take(&mut self.outcomes)
    }

    pub fn counters(&self) -> TunerLinkCounters {
        self.counters
    }

    /// Sends (or resends) the request in flight, then waits at most 10 ms for one packet from
    /// the machine. `Ok(None)`: nothing valid arrived.
    pub fn receive(&mut self) -> Result<Option<Incoming>, TunerClientError> {
        self.send_due()?;
        // The larger of the two packets the machine sends, its tag, and a byte to see an oversize one.
        let mut buf = [0u8; STATUS_PACKET_LEN + TAG_LEN + 1];
        const { assert!(STATUS_PACKET_LEN >= TELEMETRY_PACKET_LEN) };
        let (len, from) = match self.socket.recv_from(&mut buf) {
            Ok(received) => received,
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
                return Ok(None);
            }
            // An ICMP report of the machine not up (yet), or EINTR: nothing this time.
            Err(_) => return Ok(None),
        };
        if from != self.config.machine {
            self.counters.foreign += 1;
            return Ok(None);
        }
        let datagram = &buf[..len.min(buf.len())];
        let bytes = match &self.config.key {
            Some(key) => match key.open(datagram, None) {
                Some(bytes) => bytes,
                None => {
                    self.counters.unauthenticated += 1;
                    return Ok(None);
                }
            },
            None => datagram,
        };
        if let Ok(telemetry) = tuner_protocol::decode_telemetry(bytes) {
            return Ok(self.accept_telemetry(telemetry).map(Incoming::Telemetry));
        }
        match tuner_protocol::decode_status(bytes) {
            Ok(status) => {
                self.accept_status(&status);
                Ok(Some(Incoming::Status(status)))
            }
            Err(_) => {
                self.counters.malformed += 1;
                Ok(None)
            }
        }
    }

    fn accept_telemetry(&mut self, telemetry: Telemetry) -> Option<Telemetry> {
        if let Some(last) = self.last_telemetry {
            if !sequence_is_newer(telemetry.sample, last) {
                self.counters.telemetry_stale += 1;
                return None;
            }
            let step = telemetry.sample.wrapping_sub(last);
            self.counters.telemetry_missing += u64::from(step / self.telemetry_every.max(1)).saturating_sub(1);
        }
        self.last_telemetry = Some(telemetry.sample);
        self.counters.telemetry_received += 1;
        Some(telemetry)
    }

    fn accept_status(&mut self, status: &TunerStatus<'static>) {
        self.counters.status_received += 1;
        if self.latest_status.is_none() {
            self.next_sequence = status.last_request.wrapping_add(1);
        }
        self.session_id = status.session_id;
        if let Some(flight) = &self.in_flight
            && status.last_request == flight.request.sequence
        {
            let request = self.in_flight.take().map(|f| f.request);
            if let Some(TunerRequest {
                sequence,
                command: TunerCommand::Attach { telemetry_every },
            }) = request
            {
                self.telemetry_every = telemetry_every;
                self.last_telemetry = None;
                self.finish(sequence, "attach", Some(status));
            } else if let Some(request) = request {
                self.finish(request.sequence, kind_name(&request.command), Some(status));
            }
        }
        self.latest_status = Some(status.clone());
    }

    fn finish(&mut self, sequence: u32, kind: &'static str, status: Option<&TunerStatus<'static>>) {
        let refused = status.is_some_and(|s| s.last_result == RequestResult::Refused);
        self.outcomes.push(RequestOutcome {
            sequence,
            kind,
            accepted: status.map(|_| !refused),
            field: status
                .filter(|_| refused)
                .map(|s| s.refused_field.to_string())
                .unwrap_or_default(),
            message: status
                .filter(|_| refused)
                .map(|s| s.refusal.to_string())
                .unwrap_or_default(),
            acknowledged_at_s: status.map(|s| s.time_s),
        });
    }

    /// Puts the next queued request in flight, resends the one in flight when due, gives it up
    /// after the give-up time.
    fn send_due(&mut self) -> Result<(), TunerClientError> {
        let now = Instant::now();
        if let Some(flight) = &self.in_flight
            && now.duration_since(flight.first_sent) > self.config.give_up
        {
            let (sequence, kind) = (flight.request.sequence, kind_name(&flight.request.command));
            self.in_flight = None;
            self.finish(sequence, kind, None);
        }
        if self.in_flight.is_none()
            && self.latest_status.is_some()
            && let Some(command) = self.queue.pop_front()
        {
            let request = TunerRequest {
                sequence: self.next_sequence,
                command,
            };
            self.next_sequence = self.next_sequence.wrapping_add(1);
            self.in_flight = Some(InFlight {
                request,
                first_sent: now,
                last_sent: now - self.config.resend,
            });
        }
        let Some(flight) = &mut self.in_flight else {
            return Ok(());
        };
        if now.duration_since(flight.last_sent) < self.config.resend {
            return Ok(());
        }
        if flight.first_sent != now {
            self.counters.resends += 1;
        }
        flight.last_sent = now;
        let packet = tuner_protocol::encode_request(&flight.request);
        let mut sealed = vec![0u8; packet.len() + TAG_LEN];
        let datagram = match &self.config.key {
            Some(key) => key.seal(&packet, Some(self.session_id), &mut sealed),
            None => &packet[..],
        };
        // A machine not (yet) listening makes the kernel report "refused": the resend covers it.
        let _ = self.socket.send_to(datagram, self.config.machine);
        Ok(())
    }
}

/// Turns telemetry into the samples the metrics, the verdict and the plots read.
#[derive(Clone, Copy, Debug, Default)]
pub struct SampleBuilder {
    switch_count: Option<u16>,
}

impl SampleBuilder {
    /// The sample of a telemetry packet. `switched` is set when the machine's switch count moved
    /// since the previous packet (a switch in a decimated or lost sample is not lost). Fields the
    /// telemetry does not carry (F̂_ext, â, the filtered F_h, the joint quantities) stay zero; a
    /// machine fault becomes [`FaultReason::MachineFault`] with the fault's code.
    pub fn sample(&mut self, t: &Telemetry) -> Sample {
        let previous = self.switch_count.replace(t.switch_count).unwrap_or(0);
        let controller = Diagnostics {
            phi: t.phi,
            target_mode: if t.has(telemetry_flags::AUTONOMOUS) {
                Mode::Autonomous
            } else {
                Mode::Augmentation
            },
            switched: t.switch_count != previous,
            position_m: t.position_m,
            velocity_m_per_s: t.velocity_m_per_s,
            environment_force_n: t.environment_force_n,
            desired_position_m: t.desired_position_m,
            desired_force_n: t.desired_force_n,
            damping_ns_per_m: t.damping_ns_per_m,
            target_force_n: t.target_force_n,
            command_position_m: t.command_position_m,
            command_velocity_m_per_s: t.command_velocity_m_per_s,
            torque_nm: t.torque_nm,
            payload_estimate_kg: t.payload_estimate_kg,
            payload_tare_under_way: t.has(telemetry_flags::TARE_UNDER_WAY),
            payload_tare_progress: t.payload_tare_progress,
            payload_tare_failure: tuner_protocol::tare_failure_of_code(t.tare_failure),
            command_speed_cap_m_per_s: t.command_speed_cap_m_per_s,
            port_energy_j: t.port_energy_j,
            environment_port_energy_j: t.environment_port_energy_j,
            actuator_port_energy_j: t.actuator_port_energy_j,
            ..Diagnostics::default()
        };
        Sample {
            time_s: t.time_s,
            measurement: Measurement {
                human_force_n: t.human_force_n,
                ..Measurement::default()
            },
            controller,
            truth: t.has(telemetry_flags::TRUTH_VALID).then_some(PlantTruth {
                position_m: t.truth_position_m,
                velocity_m_per_s: t.truth_velocity_m_per_s,
                human_force_n: t.truth_human_force_n,
                contact_force_n: t.truth_contact_force_n,
                applied_torque_nm: t.truth_applied_torque_nm,
                in_contact: t.has(telemetry_flags::IN_CONTACT),
                end_stop_hit: t.has(telemetry_flags::END_STOP_HIT),
            }),
            fault: (t.fault_code != 0).then_some(Fault {
                time_s: t.time_s,
                reason: FaultReason::MachineFault { status: t.fault_code },
            }),
        }
    }
}
