//! The binary UDP protocol between Handoff (the host) and the machine's real-time target.
//!
//! The machine is the clock: every sample it sends one [`StatePacket`]; the host answers each with
//! one [`CommandPacket`] that echoes the state's sequence number. Both packets have fixed sizes,
//! a magic number and a version, and are little-endian. `docs/protocol.md` is the same layout
//! written for firmware authors; keep the two in step.
//!
//! The decoders are pure, allocation-free and never panic: anything that is not exactly a valid
//! packet of this version is a [`DecodeError`].

use crate::common::axes::Axes;

/// Version of the protocol this build speaks. A receiver drops packets of any other version.
pub const PROTOCOL_VERSION: u16 = 1;

/// The first four bytes of a state packet: ASCII `HDST` (Handoff state).
pub const STATE_MAGIC: [u8; 4] = *b"HDST";
/// The first four bytes of a command packet: ASCII `HDCM` (Handoff command).
pub const COMMAND_MAGIC: [u8; 4] = *b"HDCM";

/// Size of a state packet in bytes.
pub const STATE_PACKET_LEN: usize = 136;
/// Size of a command packet in bytes.
pub const COMMAND_PACKET_LEN: usize = 40;

/// `round_trip_us` value meaning "not measured yet".
pub const ROUND_TRIP_UNKNOWN: u32 = u32::MAX;

/// Status bits of a state packet (`status` field).
pub mod status {
    /// The operator's mode switch on the machine is pressed (level, not edge).
    pub const SWITCH_PRESSED: u16 = 1 << 0;
    /// The drives are powered and follow the torque commands.
    pub const DRIVES_ENABLED: u16 = 1 << 1;
    /// `force_n` holds a fresh wrist F/T reading of this sample.
    pub const FORCE_VALID: u16 = 1 << 2;
    /// The target is in its own fault stop (e-stop chain open, drive fault, command timeout).
    pub const MACHINE_FAULT: u16 = 1 << 3;
    /// The holding brakes are engaged.
    pub const BRAKE_ENGAGED: u16 = 1 << 4;
    /// The operator's payload-tare button is pressed (level, not edge).
    pub const TARE_PRESSED: u16 = 1 << 5;
}

/// `session_id` value of a machine that does not tell its sessions apart (the host then cannot
/// recognise a restart).
pub const SESSION_UNKNOWN: u32 = 0;

/// Flag bits of a command packet (`flags` field).
pub mod flags {
    /// Apply `joint_torque_nm`. Clear: go to the safe state.
    pub const ENABLE: u16 = 1 << 0;
    /// With `ENABLE` clear: engage the holding brakes (set) or command zero torque (clear).
    pub const BRAKE: u16 = 1 << 1;
    /// The host has seen `SWITCH_PRESSED` in the state this command answers: the machine may
    /// release the switch press it latched.
    pub const SWITCH_ACK: u16 = 1 << 2;
    /// The host has seen `TARE_PRESSED` in the state this command answers.
    pub const TARE_ACK: u16 = 1 << 3;
}

/// What the machine measured in one sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StatePacket {
    /// Bits of [`status`].
    pub status: u16,
    /// Incremented by one every sample, wrapping at 2³².
    pub sequence: u32,
    /// Chosen at random (non-zero) each time the target starts, constant until it stops: a
    /// change tells the host that the machine restarted and its sequence numbers began anew.
    /// [`SESSION_UNKNOWN`] (0) for a target that does not set it.
    pub session_id: u32,
    /// The target's monotonic clock when the sample was taken.
    pub timestamp_us: u64,
    /// Motor shaft angles.
    pub joint_position_rad: Axes,
    /// Motor shaft speeds.
    pub joint_velocity_rad_per_s: Axes,
    /// Torque the drives applied over the last sample (from the current: τ = K_t i).
    pub joint_torque_nm: Axes,
    /// Wrist F/T force, base frame, force ON the robot; meaningful only with `FORCE_VALID`.
    pub force_n: Axes,
    /// `sequence` of the last command the target applied.
    pub command_sequence_echo: u32,
    /// Time from sending the state `command_sequence_echo` to receiving its command, on the
    /// target's clock; [`ROUND_TRIP_UNKNOWN`] before the first.
    pub round_trip_us: u32,
    /// Samples since start in which no fresh command had arrived (the target held or went safe).
    pub commands_missed: u32,
}

impl StatePacket {
    pub fn has(&self, bit: u16) -> bool {
        self.status & bit != 0
    }
}

/// What the host asks of the machine for one sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CommandPacket {
    /// Bits of [`flags`].
    pub flags: u16,
    /// The `sequence` of the state packet this command answers.
    pub sequence: u32,
    /// The host's latched fault code (0 = none), for the target's display and log.
    pub host_fault_code: u16,
    /// Motor torque per axis.
    pub joint_torque_nm: Axes,
}

impl CommandPacket {
    pub fn has(&self, bit: u16) -> bool {
        self.flags & bit != 0
    }
}

/// Why bytes were not a packet.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("wrong size: {found} bytes, expected {expected}")]
    WrongSize { found: usize, expected: usize },
    #[error("wrong magic number")]
    WrongMagic,
    #[error("protocol version {found}, this build speaks {PROTOCOL_VERSION}")]
    WrongVersion { found: u16 },
}

// Byte offsets, as in docs/protocol.md.
mod state_offset {
    pub const MAGIC: usize = 0;
    pub const VERSION: usize = 4;
    pub const STATUS: usize = 6;
    pub const SEQUENCE: usize = 8;
    pub const SESSION: usize = 12;
    pub const TIMESTAMP: usize = 16;
    pub const POSITION: usize = 24;
    pub const VELOCITY: usize = 48;
    pub const TORQUE: usize = 72;
    pub const FORCE: usize = 96;
    pub const COMMAND_ECHO: usize = 120;
    pub const ROUND_TRIP: usize = 124;
    pub const COMMANDS_MISSED: usize = 128;
    // 132..136 reserved (zero).
}

mod command_offset {
    pub const MAGIC: usize = 0;
    pub const VERSION: usize = 4;
    pub const FLAGS: usize = 6;
    pub const SEQUENCE: usize = 8;
    pub const HOST_FAULT: usize = 12;
    // 14..16 reserved (zero).
    pub const TORQUE: usize = 16;
}

pub(super) fn put_u16(out: &mut [u8], at: usize, v: u16) {
    out[at..at + 2].copy_from_slice(&v.to_le_bytes());
}
pub(super) fn put_u32(out: &mut [u8], at: usize, v: u32) {
    out[at..at + 4].copy_from_slice(&v.to_le_bytes());
}
pub(super) fn put_u64(out: &mut [u8], at: usize, v: u64) {
    out[at..at + 8].copy_from_slice(&v.to_le_bytes());
}
pub(super) fn put_axes(out: &mut [u8], at: usize, v: &Axes) {
    for axis in 0..3 {
        out[at + 8 * axis..at + 8 * axis + 8].copy_from_slice(&v[axis].to_le_bytes());
    }
}

// The getters take a slice already checked to be the packet's full length, so the fixed-size
// conversions below cannot fail; `unwrap_or` keeps the code panic-free regardless.
pub(super) fn get_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes(b[at..at + 2].try_into().unwrap_or_default())
}
pub(super) fn get_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap_or_default())
}
pub(super) fn get_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap_or_default())
}
pub(super) fn get_axes(b: &[u8], at: usize) -> Axes {
    Axes::from_fn(|axis, _| f64::from_le_bytes(b[at + 8 * axis..at + 8 * axis + 8].try_into().unwrap_or_default()))
}

fn check_header(bytes: &[u8], expected_len: usize, magic: [u8; 4]) -> Result<(), DecodeError> {
    if bytes.len() != expected_len {
        return Err(DecodeError::WrongSize {
            found: bytes.len(),
            expected: expected_len,
        });
    }
    if bytes[0..4] != magic {
        return Err(DecodeError::WrongMagic);
    }
    let version = get_u16(bytes, 4);
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::WrongVersion { found: version });
    }
    Ok(())
}

/// Encodes a state packet (the machine's side).
pub fn encode_state(p: &StatePacket) -> [u8; STATE_PACKET_LEN] {
    use state_offset::*;
    let mut out = [0u8; STATE_PACKET_LEN];
    out[MAGIC..MAGIC + 4].copy_from_slice(&STATE_MAGIC);
    put_u16(&mut out, VERSION, PROTOCOL_VERSION);
    put_u16(&mut out, STATUS, p.status);
    put_u32(&mut out, SEQUENCE, p.sequence);
    put_u32(&mut out, SESSION, p.session_id);
    put_u64(&mut out, TIMESTAMP, p.timestamp_us);
    put_axes(&mut out, POSITION, &p.joint_position_rad);
    put_axes(&mut out, VELOCITY, &p.joint_velocity_rad_per_s);
    put_axes(&mut out, TORQUE, &p.joint_torque_nm);
    put_axes(&mut out, FORCE, &p.force_n);
    put_u32(&mut out, COMMAND_ECHO, p.command_sequence_echo);
    put_u32(&mut out, ROUND_TRIP, p.round_trip_us);
    put_u32(&mut out, COMMANDS_MISSED, p.commands_missed);
    out
}

/// Decodes a state packet (the host's side). Reserved bytes and unknown status bits are ignored.
pub fn decode_state(bytes: &[u8]) -> Result<StatePacket, DecodeError> {
    use state_offset::*;
    check_header(bytes, STATE_PACKET_LEN, STATE_MAGIC)?;
    Ok(StatePacket {
        status: get_u16(bytes, STATUS),
        sequence: get_u32(bytes, SEQUENCE),
        session_id: get_u32(bytes, SESSION),
        timestamp_us: get_u64(bytes, TIMESTAMP),
        joint_position_rad: get_axes(bytes, POSITION),
        joint_velocity_rad_per_s: get_axes(bytes, VELOCITY),
        joint_torque_nm: get_axes(bytes, TORQUE),
        force_n: get_axes(bytes, FORCE),
        command_sequence_echo: get_u32(bytes, COMMAND_ECHO),
        round_trip_us: get_u32(bytes, ROUND_TRIP),
        commands_missed: get_u32(bytes, COMMANDS_MISSED),
    })
}

/// Encodes a command packet (the host's side).
pub fn encode_command(p: &CommandPacket) -> [u8; COMMAND_PACKET_LEN] {
    use command_offset::*;
    let mut out = [0u8; COMMAND_PACKET_LEN];
    out[MAGIC..MAGIC + 4].copy_from_slice(&COMMAND_MAGIC);
    put_u16(&mut out, VERSION, PROTOCOL_VERSION);
    put_u16(&mut out, FLAGS, p.flags);
    put_u32(&mut out, SEQUENCE, p.sequence);
    put_u16(&mut out, HOST_FAULT, p.host_fault_code);
    put_axes(&mut out, TORQUE, &p.joint_torque_nm);
    out
}

/// Decodes a command packet (the machine's side).
pub fn decode_command(bytes: &[u8]) -> Result<CommandPacket, DecodeError> {
    use command_offset::*;
    check_header(bytes, COMMAND_PACKET_LEN, COMMAND_MAGIC)?;
    Ok(CommandPacket {
        flags: get_u16(bytes, FLAGS),
        sequence: get_u32(bytes, SEQUENCE),
        host_fault_code: get_u16(bytes, HOST_FAULT),
        joint_torque_nm: get_axes(bytes, TORQUE),
    })
}

/// True when sequence `newer` comes after `older` in wrapping (serial number) order: at most
/// 2³¹ − 1 steps ahead.
pub fn sequence_is_newer(newer: u32, older: u32) -> bool {
    let delta = newer.wrapping_sub(older);
    delta != 0 && delta < 1 << 31
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn axes() -> impl Strategy<Value = Axes> {
        (any::<f64>(), any::<f64>(), any::<f64>()).prop_map(|(x, y, z)| Axes::new(x, y, z))
    }

    fn same_bits(a: &Axes, b: &Axes) -> bool {
        a.iter().zip(b.iter()).all(|(x, y)| x.to_bits() == y.to_bits())
    }

    #[test]
    fn layout_matches_the_documented_offsets() {
        let p = StatePacket {
            status: status::SWITCH_PRESSED | status::FORCE_VALID,
            sequence: 0x0102_0304,
            session_id: 0x0a0b_0c0d,
            timestamp_us: 0x1122_3344_5566_7788,
            joint_position_rad: Axes::new(1.0, 2.0, 3.0),
            command_sequence_echo: 7,
            round_trip_us: ROUND_TRIP_UNKNOWN,
            commands_missed: 9,
            ..StatePacket::default()
        };
        let b = encode_state(&p);
        assert_eq!(&b[0..4], b"HDST");
        assert_eq!(&b[4..6], &[1, 0]);
        assert_eq!(&b[6..8], &[0b101, 0]);
        assert_eq!(&b[8..12], &[4, 3, 2, 1]);
        assert_eq!(&b[12..16], &[0x0d, 0x0c, 0x0b, 0x0a]);
        assert_eq!(&b[16..24], &0x1122_3344_5566_7788u64.to_le_bytes());
        assert_eq!(&b[24..32], &1.0f64.to_le_bytes());
        assert_eq!(&b[40..48], &3.0f64.to_le_bytes());
        assert_eq!(&b[120..124], &7u32.to_le_bytes());
        assert_eq!(&b[124..128], &[0xff; 4]);
        assert_eq!(&b[128..132], &9u32.to_le_bytes());
        let c = encode_command(&CommandPacket {
            flags: flags::ENABLE,
            sequence: 5,
            host_fault_code: 0,
            joint_torque_nm: Axes::new(0.5, -0.5, 1.25),
        });
        assert_eq!(&c[0..4], b"HDCM");
        assert_eq!(&c[6..8], &[1, 0]);
        assert_eq!(&c[8..12], &5u32.to_le_bytes());
        assert_eq!(&c[32..40], &1.25f64.to_le_bytes());
    }

    #[test]
    fn sequence_order_wraps() {
        assert!(sequence_is_newer(1, 0));
        assert!(sequence_is_newer(0, u32::MAX));
        assert!(!sequence_is_newer(5, 5));
        assert!(!sequence_is_newer(4, 5));
    }

    /// Bytes that get past the length and header checks in two cases of three (a packet's exact
    /// length, its magic and version, random fields), so the field decoding is what is fuzzed;
    /// the third case is random bytes of any length.
    fn packet_like_bytes() -> impl Strategy<Value = Vec<u8>> {
        let with_header = |magic: [u8; 4]| {
            move |mut bytes: Vec<u8>| {
                bytes[0..4].copy_from_slice(&magic);
                bytes[4..6].copy_from_slice(&PROTOCOL_VERSION.to_le_bytes());
                bytes
            }
        };
        prop_oneof![
            proptest::collection::vec(any::<u8>(), 0..200),
            proptest::collection::vec(any::<u8>(), STATE_PACKET_LEN).prop_map(with_header(STATE_MAGIC)),
            proptest::collection::vec(any::<u8>(), COMMAND_PACKET_LEN).prop_map(with_header(COMMAND_MAGIC)),
        ]
    }

    proptest! {
        #[test]
        fn decoders_never_panic_on_arbitrary_bytes(bytes in packet_like_bytes()) {
            let _ = decode_state(&bytes);
            let _ = decode_command(&bytes);
        }

        #[test]
        fn a_valid_header_with_random_body_decodes(mut body in proptest::collection::vec(any::<u8>(), STATE_PACKET_LEN)) {
            body[0..4].copy_from_slice(&STATE_MAGIC);
            body[4..6].copy_from_slice(&PROTOCOL_VERSION.to_le_bytes());
            prop_assert!(decode_state(&body).is_ok());
        }

        #[test]
        fn corrupting_magic_or_version_is_refused(seq in any::<u32>(), byte in 0usize..6, flip in 1u8..=255) {
            let mut b = encode_state(&StatePacket { sequence: seq, ..StatePacket::default() });
            b[byte] ^= flip;
            let refused = matches!(decode_state(&b), Err(DecodeError::WrongMagic | DecodeError::WrongVersion { .. }));
            prop_assert!(refused);
            let mut c = encode_command(&CommandPacket { sequence: seq, ..CommandPacket::default() });
            c[byte] ^= flip;
            prop_assert!(decode_command(&c).is_err());
        }

        #[test]
        fn state_round_trips_bit_exactly(status in any::<u16>(), sequence in any::<u32>(), session_id in any::<u32>(), timestamp_us in any::<u64>(),
            q in axes(), qd in axes(), tau in axes(), f in axes(), echo in any::<u32>(), rtt in any::<u32>(), missed in any::<u32>()) {
            let p = StatePacket { status, sequence, session_id, timestamp_us, joint_position_rad: q, joint_velocity_rad_per_s: qd,
                joint_torque_nm: tau, force_n: f, command_sequence_echo: echo, round_trip_us: rtt, commands_missed: missed };
            let d = decode_state(&encode_state(&p)).unwrap();
            prop_assert_eq!((d.status, d.sequence, d.session_id, d.timestamp_us, d.command_sequence_echo, d.round_trip_us, d.commands_missed),
                (status, sequence, session_id, timestamp_us, echo, rtt, missed));
            prop_assert!(same_bits(&d.joint_position_rad, &q) && same_bits(&d.joint_velocity_rad_per_s, &qd)
                && same_bits(&d.joint_torque_nm, &tau) && same_bits(&d.force_n, &f));
        }

        #[test]
        fn command_round_trips_bit_exactly(flags in any::<u16>(), sequence in any::<u32>(), code in any::<u16>(), tau in axes()) {
            let p = CommandPacket { flags, sequence, host_fault_code: code, joint_torque_nm: tau };
            let d = decode_command(&encode_command(&p)).unwrap();
            prop_assert_eq!((d.flags, d.sequence, d.host_fault_code), (flags, sequence, code));
            prop_assert!(same_bits(&d.joint_torque_nm, &tau));
        }

        #[test]
        fn wrong_lengths_are_refused(len in 0usize..300) {
            prop_assume!(len != STATE_PACKET_LEN);
            let bytes = vec![0u8; len];
            prop_assert!(
                matches!(decode_state(&bytes), Err(DecodeError::WrongSize { .. })),
                "expected WrongSize for length {}", len
            );
        }
    }
}
