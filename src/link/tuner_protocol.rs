//! The tuner protocol: the packets between Handoff and a machine that runs the controller itself
//! (`handoff gantry-sim --controller`, or a real target linking the C library). The desktop sends
//! [`TunerRequest`]s (attach, parameter changes, the mode switch, the tare, emergency stop and
//! reset); the machine sends a decimated [`Telemetry`] stream and a [`TunerStatus`] that
//! acknowledges the requests. `docs/protocol.md` ("Tuner mode") is the same layout for firmware
//! authors; keep the two in step.
//!
//! Little-endian, a magic number and the version in every packet, sizes fixed (a request's
//! payload length is in its header and must match). The decoders are pure, never panic, and name
//! the field that is wrong. Authentication is the link's ([`crate::link::auth`]): the tag is
//! appended after these bytes.

use std::borrow::Cow;

use crate::common::axes::Axes;
use crate::control::{ControllerKind, TareFailure};
use crate::link::protocol::{
    self, PROTOCOL_VERSION, get_axes, get_u16, get_u32, get_u64, put_axes, put_u16, put_u32, put_u64,
};

/// Why bytes were not a tuner packet: a check the state and command packets make too (size,
/// magic, version), or a field outside its domain, named.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error(transparent)]
    Packet(#[from] protocol::DecodeError),
    #[error("field `{field}`: {reason}")]
    BadField { field: &'static str, reason: &'static str },
}

/// ASCII `HDTQ`: a tuner request (desktop → machine).
pub const REQUEST_MAGIC: [u8; 4] = *b"HDTQ";
/// ASCII `HDTL`: a telemetry sample (machine → desktop).
pub const TELEMETRY_MAGIC: [u8; 4] = *b"HDTL";
/// ASCII `HDTS`: the machine's tuner status (machine → desktop).
pub const STATUS_MAGIC: [u8; 4] = *b"HDTS";

/// Bytes of a request before its payload.
pub const REQUEST_HEADER_LEN: usize = 32;
/// The largest request payload (a preset's JSON is about 4 KiB).
pub const MAX_REQUEST_PAYLOAD: usize = 16 * 1024;
/// Size of a telemetry packet.
pub const TELEMETRY_PACKET_LEN: usize = 480;
/// Size of a status packet.
pub const STATUS_PACKET_LEN: usize = 512;

/// The fewest and most samples per telemetry packet an attach may ask for.
pub const MIN_TELEMETRY_EVERY: u32 = 1;
pub const MAX_TELEMETRY_EVERY: u32 = 1000;

/// What the desktop asks of the machine.
#[derive(Clone, Debug, PartialEq)]
pub enum TunerCommand {
    /// Start (or keep) sending telemetry to the sender, one packet every `telemetry_every`
    /// control samples. The first attach also starts a stand-in's scenario.
    Attach {
        telemetry_every: u32,
    },
    /// A preset's JSON, reached over `ramp_s` through the gain ramp.
    SetParams {
        preset_json: String,
        ramp_s: f64,
    },
    /// The mode switch: 0 augmentation, 1 autonomous.
    RequestMode {
        autonomous: bool,
    },
    Tare,
    EmergencyStop,
    ResetFault,
}

/// A request with its sequence number (+1 per new request; a resend keeps its number).
#[derive(Clone, Debug, PartialEq)]
pub struct TunerRequest {
    pub sequence: u32,
    pub command: TunerCommand,
}

mod request_kind {
    pub const ATTACH: u16 = 1;
    pub const SET_PARAMS: u16 = 2;
    pub const REQUEST_MODE: u16 = 3;
    pub const TARE: u16 = 4;
    pub const EMERGENCY_STOP: u16 = 5;
    pub const RESET_FAULT: u16 = 6;
}

/// Flag bits of a telemetry packet.
pub mod telemetry_flags {
    /// The controller's target mode is AutM.
    pub const AUTONOMOUS: u16 = 1 << 0;
    /// A gain ramp is under way.
    pub const RAMPING: u16 = 1 << 1;
    /// A payload tare is under way.
    pub const TARE_UNDER_WAY: u16 = 1 << 2;
    /// The truth fields hold the simulated plant's truth (a simulator only).
    pub const TRUTH_VALID: u16 = 1 << 3;
    /// Truth: the tool touches the platform.
    pub const IN_CONTACT: u16 = 1 << 4;
    /// Truth: an end stop was hit.
    pub const END_STOP_HIT: u16 = 1 << 5;
    /// The drives follow the controller's torque.
    pub const DRIVES_ENABLED: u16 = 1 << 6;
}

/// One control sample as the machine's controller saw it. A decimated stream keeps every Nth
/// sample; `switch_count` counts the switches, so one in a skipped or lost sample is not lost.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Telemetry {
    pub flags: u16,
    /// The control sample's number since the start (wraps at 2³²).
    pub sample: u32,
    pub session_id: u32,
    pub time_s: f64,
    /// Φ (eq. 13).
    pub phi: f64,
    /// 0, or the latched fault's code (as `host_fault_code`).
    pub fault_code: u16,
    /// Switches of the target mode since the start (wraps).
    pub switch_count: u16,
    /// 0 none, 1 the tool did not move up, 2 down, 3 at all (the latest tare's failure).
    pub tare_failure: u8,
    pub position_m: Axes,
    pub velocity_m_per_s: Axes,
    /// F_h as measured.
    pub human_force_n: Axes,
    /// F̂_en (eq. 4).
    pub environment_force_n: Axes,
    /// x_d (eq. 13).
    pub desired_position_m: Axes,
    /// F_d (eq. 13).
    pub desired_force_n: Axes,
    /// x_m (eq. 12).
    pub command_position_m: Axes,
    /// ẋ_m (eq. 11).
    pub command_velocity_m_per_s: Axes,
    /// F_ta (eq. 9).
    pub target_force_n: Axes,
    /// B̂_d (eq. 10).
    pub damping_ns_per_m: Axes,
    /// τ (eq. 24).
    pub torque_nm: Axes,
    pub payload_estimate_kg: f64,
    pub payload_tare_progress: f64,
    pub command_speed_cap_m_per_s: f64,
    pub port_energy_j: f64,
    pub environment_port_energy_j: f64,
    pub actuator_port_energy_j: f64,
    pub truth_position_m: Axes,
    pub truth_velocity_m_per_s: Axes,
    pub truth_human_force_n: Axes,
    pub truth_contact_force_n: Axes,
    pub truth_applied_torque_nm: Axes,
}

impl Telemetry {
    pub fn has(&self, bit: u16) -> bool {
        self.flags & bit != 0
    }
}

/// The result of the latest request the machine handled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RequestResult {
    #[default]
    Accepted,
    /// Refused: `refused_field` and `refusal` say why; the running parameters stay.
    Refused,
}

/// Fixed text fields of the status packet, bytes.
pub const PRESET_NAME_BYTES: usize = 64;
pub const CHECKSUM_BYTES: usize = 64;
pub const FIELD_BYTES: usize = 64;
pub const MESSAGE_BYTES: usize = 160;
pub const FAULT_TEXT_BYTES: usize = 64;

/// The machine's account of itself, sent every 0.1 s of its clock and after each request.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TunerStatus<'a> {
    /// +1 per status packet.
    pub sequence: u32,
    pub session_id: u32,
    pub time_s: f64,
    pub control_steps: u64,
    /// Control steps the machine ran later than one period after their deadline.
    pub missed_control_steps: u64,
    pub telemetry_sent: u64,
    /// Telemetry packets the socket would not take (the desktop's loss, never the loop's wait).
    pub telemetry_unsent: u64,
    pub requests_accepted: u64,
    pub requests_refused: u64,
    /// Datagrams dropped: malformed, from another sender or failing authentication.
    pub requests_dropped: u64,
    /// The sequence of the latest request handled, and its result.
    pub last_request: u32,
    pub last_result: RequestResult,
    pub fault_code: u16,
    /// The largest period error so far, µs.
    pub max_period_error_us: u32,
    pub ramping: bool,
    /// The control law the machine runs.
    pub kind: ControllerKind,
    // Texts borrowed on the machine (a status every 0.1 s copies nothing), owned when decoded.
    pub preset_name: Cow<'a, str>,
    pub preset_checksum: Cow<'a, str>,
    /// With `Refused`: the field, and the machine's words.
    pub refused_field: Cow<'a, str>,
    pub refusal: Cow<'a, str>,
    /// The latched fault in words (empty: none).
    pub fault: Cow<'a, str>,
}

mod telemetry_offset {
    pub const FLAGS: usize = 6;
    pub const SAMPLE: usize = 8;
    pub const SESSION: usize = 12;
    pub const TIME: usize = 16;
    pub const PHI: usize = 24;
    pub const FAULT: usize = 32;
    pub const SWITCHES: usize = 34;
    pub const TARE_FAILURE: usize = 36;
    // 37..40 reserved.
    /// The eleven controller vectors, 24 bytes each, in the order of the struct.
    pub const VECTORS: usize = 40;
    /// Six scalars after them.
    pub const SCALARS: usize = 304;
    /// Five truth vectors.
    pub const TRUTH: usize = 352;
    // 472..480 reserved.
}

mod status_offset {
    pub const KIND: usize = 6;
    pub const SEQUENCE: usize = 8;
    pub const SESSION: usize = 12;
    pub const TIME: usize = 16;
    pub const STEPS: usize = 24;
    pub const MISSED: usize = 32;
    pub const TELEMETRY_SENT: usize = 40;
    pub const TELEMETRY_UNSENT: usize = 48;
    pub const ACCEPTED: usize = 56;
    pub const REFUSED: usize = 64;
    pub const DROPPED: usize = 72;
    pub const LAST_REQUEST: usize = 80;
    pub const LAST_RESULT: usize = 84;
    pub const FAULT: usize = 86;
    pub const MAX_PERIOD_ERROR: usize = 88;
    pub const FLAGS: usize = 92;
    // 94..96 reserved.
    pub const NAME: usize = 96;
    pub const CHECKSUM: usize = 160;
    pub const FIELD: usize = 224;
    pub const MESSAGE: usize = 288;
    /// To the end of the packet.
    pub const FAULT_TEXT: usize = 448;
}

fn put_header(out: &mut [u8], magic: [u8; 4]) {
    out[0..4].copy_from_slice(&magic);
    put_u16(out, 4, PROTOCOL_VERSION);
}

fn check_header(bytes: &[u8], magic: [u8; 4]) -> Result<(), DecodeError> {
    if bytes.len() < 8 {
        return Err(protocol::DecodeError::WrongSize {
            found: bytes.len(),
            expected: 8,
        }
        .into());
    }
    if bytes[0..4] != magic {
        return Err(protocol::DecodeError::WrongMagic.into());
    }
    let version = get_u16(bytes, 4);
    if version != PROTOCOL_VERSION {
        return Err(protocol::DecodeError::WrongVersion { found: version }.into());
    }
    Ok(())
}

fn check_len(bytes: &[u8], expected: usize) -> Result<(), DecodeError> {
    if bytes.len() == expected {
        Ok(())
    } else {
        Err(protocol::DecodeError::WrongSize {
            found: bytes.len(),
            expected,
        }
        .into())
    }
}

fn put_f64(out: &mut [u8], at: usize, v: f64) {
    put_u64(out, at, v.to_bits());
}

fn get_f64(b: &[u8], at: usize) -> f64 {
    f64::from_bits(get_u64(b, at))
}

/// Writes `text` into a NUL-padded field, cut at a character boundary when it does not fit.
fn put_text(out: &mut [u8], at: usize, capacity: usize, text: &str) {
    let mut end = text.len().min(capacity);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    out[at..at + end].copy_from_slice(&text.as_bytes()[..end]);
}

fn get_text(b: &[u8], at: usize, capacity: usize, field: &'static str) -> Result<String, DecodeError> {
    let raw = &b[at..at + capacity];
    let len = raw.iter().position(|&byte| byte == 0).unwrap_or(capacity);
    std::str::from_utf8(&raw[..len])
        .map(str::to_owned)
        .map_err(|_| DecodeError::BadField {
            field,
            reason: "not UTF-8",
        })
}

/// Encodes a request (the desktop's side). A payload longer than [`MAX_REQUEST_PAYLOAD`] is
/// refused by the machine; the desktop checks before it sends.
pub fn encode_request(request: &TunerRequest) -> Vec<u8> {
    use request_kind::*;
    let (kind, arg, ramp_s, payload): (u16, u32, f64, &[u8]) = match &request.command {
        TunerCommand::Attach { telemetry_every } => (ATTACH, *telemetry_every, 0.0, &[]),
        TunerCommand::SetParams { preset_json, ramp_s } => (SET_PARAMS, 0, *ramp_s, preset_json.as_bytes()),
        TunerCommand::RequestMode { autonomous } => (REQUEST_MODE, u32::from(*autonomous), 0.0, &[]),
        TunerCommand::Tare => (TARE, 0, 0.0, &[]),
        TunerCommand::EmergencyStop => (EMERGENCY_STOP, 0, 0.0, &[]),
        TunerCommand::ResetFault => (RESET_FAULT, 0, 0.0, &[]),
    };
    let mut out = vec![0u8; REQUEST_HEADER_LEN + payload.len()];
    put_header(&mut out, REQUEST_MAGIC);
    put_u16(&mut out, 6, kind);
    put_u32(&mut out, 8, request.sequence);
    put_u32(&mut out, 12, arg);
    put_f64(&mut out, 16, ramp_s);
    put_u32(&mut out, 24, payload.len() as u32);
    out[REQUEST_HEADER_LEN..].copy_from_slice(payload);
    out
}

/// Decodes a request (the machine's side): the length must match the payload's, the kind and
/// the argument must be known, the payload UTF-8.
pub fn decode_request(bytes: &[u8]) -> Result<TunerRequest, DecodeError> {
    use request_kind::*;
    check_header(bytes, REQUEST_MAGIC)?;
    if bytes.len() < REQUEST_HEADER_LEN {
        return Err(protocol::DecodeError::WrongSize {
            found: bytes.len(),
            expected: REQUEST_HEADER_LEN,
        }
        .into());
    }
    let payload_len = get_u32(bytes, 24) as usize;
    if payload_len > MAX_REQUEST_PAYLOAD {
        return Err(DecodeError::BadField {
            field: "payload_len",
            reason: "over 16384 bytes",
        });
    }
    check_len(bytes, REQUEST_HEADER_LEN + payload_len)?;
    let (kind, arg, ramp_s) = (get_u16(bytes, 6), get_u32(bytes, 12), get_f64(bytes, 16));
    let no_payload = |command: TunerCommand| {
        if payload_len == 0 {
            Ok(command)
        } else {
            Err(DecodeError::BadField {
                field: "payload_len",
                reason: "this kind carries no payload",
            })
        }
    };
    let command = match kind {
        ATTACH if (MIN_TELEMETRY_EVERY..=MAX_TELEMETRY_EVERY).contains(&arg) => {
            no_payload(TunerCommand::Attach { telemetry_every: arg })?
        }
        ATTACH => {
            return Err(DecodeError::BadField {
                field: "arg",
                reason: "telemetry_every must lie in 1 ..= 1000",
            });
        }
        SET_PARAMS => TunerCommand::SetParams {
            preset_json: std::str::from_utf8(&bytes[REQUEST_HEADER_LEN..])
                .map_err(|_| DecodeError::BadField {
                    field: "payload",
                    reason: "not UTF-8",
                })?
                .to_owned(),
            ramp_s,
        },
        REQUEST_MODE if arg <= 1 => no_payload(TunerCommand::RequestMode { autonomous: arg == 1 })?,
        REQUEST_MODE => {
            return Err(DecodeError::BadField {
                field: "arg",
                reason: "a mode is 0 (augmentation) or 1 (autonomous)",
            });
        }
        TARE => no_payload(TunerCommand::Tare)?,
        EMERGENCY_STOP => no_payload(TunerCommand::EmergencyStop)?,
        RESET_FAULT => no_payload(TunerCommand::ResetFault)?,
        _ => {
            return Err(DecodeError::BadField {
                field: "kind",
                reason: "not a known request",
            });
        }
    };
    Ok(TunerRequest {
        sequence: get_u32(bytes, 8),
        command,
    })
}

fn telemetry_vectors(t: &Telemetry) -> [&Axes; 11] {
    [
        &t.position_m,
        &t.velocity_m_per_s,
        &t.human_force_n,
        &t.environment_force_n,
        &t.desired_position_m,
        &t.desired_force_n,
        &t.command_position_m,
        &t.command_velocity_m_per_s,
        &t.target_force_n,
        &t.damping_ns_per_m,
        &t.torque_nm,
    ]
}

fn telemetry_vectors_mut(t: &mut Telemetry) -> [&mut Axes; 11] {
    [
        &mut t.position_m,
        &mut t.velocity_m_per_s,
        &mut t.human_force_n,
        &mut t.environment_force_n,
        &mut t.desired_position_m,
        &mut t.desired_force_n,
        &mut t.command_position_m,
        &mut t.command_velocity_m_per_s,
        &mut t.target_force_n,
        &mut t.damping_ns_per_m,
        &mut t.torque_nm,
    ]
}

fn telemetry_scalars_mut(t: &mut Telemetry) -> [&mut f64; 6] {
    [
        &mut t.payload_estimate_kg,
        &mut t.payload_tare_progress,
        &mut t.command_speed_cap_m_per_s,
        &mut t.port_energy_j,
        &mut t.environment_port_energy_j,
        &mut t.actuator_port_energy_j,
    ]
}

fn telemetry_truth_mut(t: &mut Telemetry) -> [&mut Axes; 5] {
    [
        &mut t.truth_position_m,
        &mut t.truth_velocity_m_per_s,
        &mut t.truth_human_force_n,
        &mut t.truth_contact_force_n,
        &mut t.truth_applied_torque_nm,
    ]
}

/// Encodes a telemetry packet (the machine's side). Does not allocate.
pub fn encode_telemetry(t: &Telemetry) -> [u8; TELEMETRY_PACKET_LEN] {
    use telemetry_offset::*;
    let mut out = [0u8; TELEMETRY_PACKET_LEN];
    put_header(&mut out, TELEMETRY_MAGIC);
    put_u16(&mut out, FLAGS, t.flags);
    put_u32(&mut out, SAMPLE, t.sample);
    put_u32(&mut out, SESSION, t.session_id);
    put_f64(&mut out, TIME, t.time_s);
    put_f64(&mut out, PHI, t.phi);
    put_u16(&mut out, FAULT, t.fault_code);
    put_u16(&mut out, SWITCHES, t.switch_count);
    out[TARE_FAILURE] = t.tare_failure;
    for (i, v) in telemetry_vectors(t).into_iter().enumerate() {
        put_axes(&mut out, VECTORS + 24 * i, v);
    }
    let mut copy = *t;
    for (i, v) in telemetry_scalars_mut(&mut copy).into_iter().enumerate() {
        put_f64(&mut out, SCALARS + 8 * i, *v);
    }
    for (i, v) in telemetry_truth_mut(&mut copy).into_iter().enumerate() {
        put_axes(&mut out, TRUTH + 24 * i, v);
    }
    out
}

/// Decodes a telemetry packet (the desktop's side).
pub fn decode_telemetry(bytes: &[u8]) -> Result<Telemetry, DecodeError> {
    use telemetry_offset::*;
    check_header(bytes, TELEMETRY_MAGIC)?;
    check_len(bytes, TELEMETRY_PACKET_LEN)?;
    if bytes[TARE_FAILURE] > 3 {
        return Err(DecodeError::BadField {
            field: "tare_failure",
            reason: "not 0 ..= 3",
        });
    }
    let mut t = Telemetry {
        flags: get_u16(bytes, FLAGS),
        sample: get_u32(bytes, SAMPLE),
        session_id: get_u32(bytes, SESSION),
        time_s: get_f64(bytes, TIME),
        phi: get_f64(bytes, PHI),
        fault_code: get_u16(bytes, FAULT),
        switch_count: get_u16(bytes, SWITCHES),
        tare_failure: bytes[TARE_FAILURE],
        ..Telemetry::default()
    };
    for (i, v) in telemetry_vectors_mut(&mut t).into_iter().enumerate() {
        *v = get_axes(bytes, VECTORS + 24 * i);
    }
    for (i, v) in telemetry_scalars_mut(&mut t).into_iter().enumerate() {
        *v = get_f64(bytes, SCALARS + 8 * i);
    }
    for (i, v) in telemetry_truth_mut(&mut t).into_iter().enumerate() {
        *v = get_axes(bytes, TRUTH + 24 * i);
    }
    Ok(t)
}

/// The telemetry's `tare_failure` code of a tare's failure.
pub fn tare_failure_code(failure: TareFailure) -> u8 {
    match failure {
        TareFailure::ToolDidNotMoveUp => 1,
        TareFailure::ToolDidNotMoveDown => 2,
        TareFailure::ToolDidNotMove => 3,
    }
}

/// The failure a telemetry's `tare_failure` code stands for (0 and unknown codes: none).
pub fn tare_failure_of_code(code: u8) -> Option<TareFailure> {
    match code {
        1 => Some(TareFailure::ToolDidNotMoveUp),
        2 => Some(TareFailure::ToolDidNotMoveDown),
        3 => Some(TareFailure::ToolDidNotMove),
        _ => None,
    }
}

/// The status's `kind` code of a control law (the C API's `HANDOFF_KIND_*`).
fn kind_code(kind: ControllerKind) -> u16 {
    match kind {
        ControllerKind::Proposed => 0,
        ControllerKind::Vac => 1,
        ControllerKind::ForcePosition => 2,
    }
}

/// Status flag: a gain ramp is under way.
const STATUS_RAMPING: u16 = 1 << 0;

/// Encodes a status packet (the machine's side). Texts are cut to their fields.
pub fn encode_status(s: &TunerStatus<'_>) -> [u8; STATUS_PACKET_LEN] {
    use status_offset::*;
    let mut out = [0u8; STATUS_PACKET_LEN];
    put_header(&mut out, STATUS_MAGIC);
    put_u16(&mut out, KIND, kind_code(s.kind));
    put_u32(&mut out, SEQUENCE, s.sequence);
    put_u32(&mut out, SESSION, s.session_id);
    put_f64(&mut out, TIME, s.time_s);
    for (at, v) in [
        (STEPS, s.control_steps),
        (MISSED, s.missed_control_steps),
        (TELEMETRY_SENT, s.telemetry_sent),
        (TELEMETRY_UNSENT, s.telemetry_unsent),
        (ACCEPTED, s.requests_accepted),
        (REFUSED, s.requests_refused),
        (DROPPED, s.requests_dropped),
    ] {
        put_u64(&mut out, at, v);
    }
    put_u32(&mut out, LAST_REQUEST, s.last_request);
    put_u16(&mut out, LAST_RESULT, s.last_result as u16);
    put_u16(&mut out, FAULT, s.fault_code);
    put_u32(&mut out, MAX_PERIOD_ERROR, s.max_period_error_us);
    put_u16(&mut out, FLAGS, if s.ramping { STATUS_RAMPING } else { 0 });
    put_text(&mut out, NAME, PRESET_NAME_BYTES, &s.preset_name);
    put_text(&mut out, CHECKSUM, CHECKSUM_BYTES, &s.preset_checksum);
    put_text(&mut out, FIELD, FIELD_BYTES, &s.refused_field);
    put_text(&mut out, MESSAGE, MESSAGE_BYTES, &s.refusal);
    put_text(&mut out, FAULT_TEXT, FAULT_TEXT_BYTES, &s.fault);
    out
}

/// Decodes a status packet (the desktop's side).
pub fn decode_status(bytes: &[u8]) -> Result<TunerStatus<'static>, DecodeError> {
    use status_offset::*;
    check_header(bytes, STATUS_MAGIC)?;
    check_len(bytes, STATUS_PACKET_LEN)?;
    let last_result = match get_u16(bytes, LAST_RESULT) {
        0 => RequestResult::Accepted,
        1 => RequestResult::Refused,
        _ => {
            return Err(DecodeError::BadField {
                field: "last_result",
                reason: "not 0 (accepted) or 1 (refused)",
            });
        }
    };
    let kind = match get_u16(bytes, KIND) {
        0 => ControllerKind::Proposed,
        1 => ControllerKind::Vac,
        2 => ControllerKind::ForcePosition,
        _ => {
            return Err(DecodeError::BadField {
                field: "kind",
                reason: "not 0 (proposed), 1 (vac) or 2 (force-position)",
            });
        }
    };
    Ok(TunerStatus {
        kind,
        sequence: get_u32(bytes, SEQUENCE),
        session_id: get_u32(bytes, SESSION),
        time_s: get_f64(bytes, TIME),
        control_steps: get_u64(bytes, STEPS),
        missed_control_steps: get_u64(bytes, MISSED),
        telemetry_sent: get_u64(bytes, TELEMETRY_SENT),
        telemetry_unsent: get_u64(bytes, TELEMETRY_UNSENT),
        requests_accepted: get_u64(bytes, ACCEPTED),
        requests_refused: get_u64(bytes, REFUSED),
        requests_dropped: get_u64(bytes, DROPPED),
        last_request: get_u32(bytes, LAST_REQUEST),
        last_result,
        fault_code: get_u16(bytes, FAULT),
        max_period_error_us: get_u32(bytes, MAX_PERIOD_ERROR),
        ramping: get_u16(bytes, FLAGS) & STATUS_RAMPING != 0,
        preset_name: get_text(bytes, NAME, PRESET_NAME_BYTES, "preset_name")?.into(),
        preset_checksum: get_text(bytes, CHECKSUM, CHECKSUM_BYTES, "preset_checksum")?.into(),
        refused_field: get_text(bytes, FIELD, FIELD_BYTES, "refused_field")?.into(),
        refusal: get_text(bytes, MESSAGE, MESSAGE_BYTES, "refusal")?.into(),
        fault: get_text(bytes, FAULT_TEXT, FAULT_TEXT_BYTES, "fault")?.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn requests_round_trip_and_a_bad_field_is_named() {
        let requests = [
            TunerCommand::Attach { telemetry_every: 5 },
            TunerCommand::SetParams {
                preset_json: "{\"Φ\": 1}".into(),
                ramp_s: 0.25,
            },
            TunerCommand::RequestMode { autonomous: true },
            TunerCommand::Tare,
            TunerCommand::EmergencyStop,
            TunerCommand::ResetFault,
        ];
        for (sequence, command) in requests.into_iter().enumerate() {
            let request = TunerRequest {
                sequence: sequence as u32,
                command,
            };
            assert_eq!(decode_request(&encode_request(&request)).unwrap(), request);
        }
        let mut mode = encode_request(&TunerRequest {
            sequence: 1,
            command: TunerCommand::RequestMode { autonomous: false },
        });
        put_u32(&mut mode, 12, 2);
        assert!(matches!(
            decode_request(&mode),
            Err(DecodeError::BadField { field: "arg", .. })
        ));
        put_u16(&mut mode, 6, 99);
        assert!(matches!(
            decode_request(&mode),
            Err(DecodeError::BadField { field: "kind", .. })
        ));
        let mut params = encode_request(&TunerRequest {
            sequence: 1,
            command: TunerCommand::SetParams {
                preset_json: "{}".into(),
                ramp_s: 0.0,
            },
        });
        params.push(b' ');
        assert!(matches!(
            decode_request(&params),
            Err(DecodeError::Packet(protocol::DecodeError::WrongSize { .. }))
        ));
    }

    #[test]
    fn a_status_keeps_its_texts_and_cuts_a_long_one_at_a_character() {
        let status = TunerStatus {
            sequence: 3,
            preset_name: "paper".into(),
            preset_checksum: "ab".repeat(32).into(),
            refused_field: "controller.outer.damping_base_ns_per_m.z".into(),
            refusal: "Φ".repeat(200).into(),
            last_result: RequestResult::Refused,
            missed_control_steps: 7,
            kind: ControllerKind::ForcePosition,
            fault: "emergency stop".into(),
            ..TunerStatus::default()
        };
        let decoded = decode_status(&encode_status(&status)).unwrap();
        assert_eq!(decoded.preset_checksum.len(), 64);
        assert_eq!(decoded.refusal, "Φ".repeat(80));
        assert_eq!(
            TunerStatus {
                refusal: decoded.refusal.clone(),
                ..status
            },
            decoded
        );
    }

    proptest! {
        #[test]
        fn telemetry_round_trips_bit_exactly(values in proptest::collection::vec(-1e6f64..1e6, 55), flags in any::<u16>(), sample in any::<u32>()) {
            let axes = |i: usize| Axes::new(values[i], values[i + 1], values[i + 2]);
            let t = Telemetry {
                flags, sample, session_id: 9, time_s: values[0], phi: values[1], fault_code: 12, switch_count: 3, tare_failure: 2,
                position_m: axes(2), velocity_m_per_s: axes(5), human_force_n: axes(8), environment_force_n: axes(11),
                desired_position_m: axes(14), desired_force_n: axes(17), command_position_m: axes(20),
                command_velocity_m_per_s: axes(23), target_force_n: axes(26), damping_ns_per_m: axes(29), torque_nm: axes(32),
                payload_estimate_kg: values[35], payload_tare_progress: values[36], command_speed_cap_m_per_s: values[37],
                port_energy_j: values[38], environment_port_energy_j: values[39], actuator_port_energy_j: values[40],
                truth_position_m: axes(41), truth_velocity_m_per_s: axes(44), truth_human_force_n: axes(47),
                truth_contact_force_n: axes(50), truth_applied_torque_nm: axes(52),
            };
            prop_assert_eq!(decode_telemetry(&encode_telemetry(&t)).unwrap(), t);
        }

        #[test]
        fn decoders_never_panic_on_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..600), magic in 0usize..3) {
            let mut bytes = bytes;
            if bytes.len() >= 6 {
                bytes[0..4].copy_from_slice(&[REQUEST_MAGIC, TELEMETRY_MAGIC, STATUS_MAGIC][magic]);
                bytes[4..6].copy_from_slice(&PROTOCOL_VERSION.to_le_bytes());
            }
            let _ = decode_request(&bytes);
            let _ = decode_telemetry(&bytes);
            let _ = decode_status(&bytes);
        }
    }
}
