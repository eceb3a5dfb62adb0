//! The simulated gantry behind the UDP protocol: the stand-in for a real machine in tests, and a
//! reference for firmware authors (this loop is what a real-time target does every sample).
//!
//! Every sample period (the control sample time divided by `speed`) the stand-in:
//! 1. takes the newest command packet that arrived since the last tick. A command answering the
//!    last state packet is fresh; an older one is late but still the newest decision, so it is
//!    applied. With no new command it holds the last one, for at most `hold_limit_samples`
//!    samples, then goes to its own safe state (brakes) until a command arrives again;
//! 2. advances the plant one sample with that command (the scripted operator acts too, and
//!    presses the mode switch, as the paper's operator pressed a switch on the machine);
//! 3. sends the state packet of the new sample to the host.
//!
//! Before the first command arrives it sends the initial state every period without advancing,
//! so the scenario starts when the host does. Packets are accepted only from the configured
//! peer. A drop probability (seeded) throws away outgoing state packets and incoming commands to
//! test loss. It records the plant's truth per state sequence number, which a real machine does
//! not know: the host can join it with its own record to compute true-force metrics.

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use thiserror::Error;

use crate::common::axes::Axes;
use crate::common::signals::ActuatorCommand;
use crate::common::signals::PlantTruth;
use crate::host::backend::Backend;
use crate::link::auth::{LinkKey, TAG_LEN};
use crate::link::protocol::{self, COMMAND_PACKET_LEN, CommandPacket, STATE_PACKET_LEN, StatePacket, flags, status};
use crate::link::tick_timer::TickTimer;
use crate::sim::gantry::SimulatedGantry;
use crate::sim::scenario::Scenario;

/// How to run the stand-in.
#[derive(Clone, Debug)]
pub struct GantrySimOptions {
    /// Where it receives commands (and sends from). Explicit: never all interfaces by default.
    pub listen: SocketAddr,
    /// The host: state packets go there, commands are accepted only from there.
    pub peer: SocketAddr,
    pub scenario: Scenario,
    /// The control sample time the plant advances per tick.
    pub sample_time_s: f64,
    /// Wall-clock speed factor: 1 is real time, 4 runs a sample every T/4.
    pub speed: f64,
    /// Probability with which each outgoing state packet and each incoming command is dropped.
    pub drop_probability: f64,
    /// Seed of the drop decisions.
    pub drop_seed: u64,
    /// Samples a missing command is held before the brakes go on (default 3).
    pub hold_limit_samples: u32,
    /// Put the simulated F/T reading in the state packets (`FORCE_VALID`); false when a Net F/T
    /// stands in for the sensor.
    pub send_force: bool,
    /// Simulated time to run on after the scenario's duration, so a host that lost packets can
    /// finish its steps.
    pub linger_s: f64,
    /// Give up when no host has answered within this time (`None`: wait forever).
    pub wait_for_host_s: Option<f64>,
    /// Set from outside to stop at the next tick (a test "killing" the machine, Ctrl-C).
    pub stop: Option<Arc<AtomicBool>>,
    /// Keep the truth of every sample sent after the start.
    pub record_truth: bool,
    /// Wait (at most [`LOCKSTEP_TIMEOUT`]) for the answer to each state before the next tick, so
    /// a run does not depend on how the machine schedules the two processes. For equivalence
    /// tests; a real target keeps its clock whatever the host does.
    pub lockstep: bool,
    /// This start's `session_id` in every state packet (non-zero; [`GantrySimOptions::new`]
    /// draws one at random, so a restarted stand-in is recognised by the host).
    pub session_id: u32,
    /// The pre-shared key: state packets carry its MAC, commands without a valid one are
    /// counted and dropped. `None`: the plain protocol.
    pub key: Option<LinkKey>,
}

/// The slowest wall-clock speed factor: a sample period of 100 control sample times. Slower
/// would be no use, and far slower gives a period no clock can hold (`--speed 1e-22`).
pub const MIN_SPEED: f64 = 0.01;
/// The fastest: a sample every T/100.
pub const MAX_SPEED: f64 = 100.0;

/// At most this many datagrams are taken per tick; the rest wait for the next one, so a flood
/// cannot hold the machine's clock.
pub const MAX_DATAGRAMS_PER_TICK: u32 = 256;

/// A button press on the machine (the mode switch, the tare button) held in the state packets
/// from the sample it was pressed until the host acknowledges a state that carried it, so a lost
/// state packet cannot lose the press.
#[derive(Clone, Copy, Debug, Default)]
struct LatchedButton {
    /// The sequence of the first state that carried the latched press.
    since: Option<u32>,
}

impl LatchedButton {
    /// The level to send in the state `sequence`, given the button's level now.
    fn level(&mut self, pressed: bool, sequence: u32) -> bool {
        if pressed && self.since.is_none() {
            self.since = Some(sequence);
        }
        pressed || self.since.is_some()
    }

    /// A command answering state `answered` acknowledged the press.
    fn acknowledge(&mut self, answered: u32) {
        if let Some(since) = self.since
            && (answered == since || protocol::sequence_is_newer(answered, since))
        {
            self.since = None;
        }
    }
}

impl GantrySimOptions {
    pub fn new(listen: SocketAddr, peer: SocketAddr, scenario: Scenario, sample_time_s: f64) -> Self {
        Self {
            listen,
            peer,
            scenario,
            sample_time_s,
            speed: 1.0,
            drop_probability: 0.0,
            drop_seed: 1,
            hold_limit_samples: 3,
            send_force: true,
            linger_s: 1.0,
            wait_for_host_s: None,
            stop: None,
            record_truth: false,
            lockstep: false,
            session_id: rand::rng().random_range(1..=u32::MAX),
            key: None,
        }
    }
}

/// The plant's truth at the sample of one state packet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthSample {
    pub sequence: u32,
    pub truth: PlantTruth,
}

/// What the stand-in counted.
#[derive(Clone, Debug, Default, Serialize)]
pub struct GantrySimReport {
    pub states_sent: u64,
    pub states_dropped: u64,
    pub commands_received: u64,
    pub commands_dropped: u64,
    pub commands_malformed: u64,
    pub commands_foreign: u64,
    /// Commands whose MAC did not match the key (with a key only): dropped.
    pub commands_unauthenticated: u64,
    /// Commands not newer than the last accepted one (duplicated, reordered or replayed): dropped.
    pub commands_stale: u64,
    /// Ticks that took [`MAX_DATAGRAMS_PER_TICK`] datagrams and left the rest for later.
    pub receive_limit_hits: u64,
    /// Switch presses latched, and how many the host acknowledged.
    pub switch_presses: u64,
    pub switch_presses_acknowledged: u64,
    /// Applied commands that answered an older state than the last one sent.
    pub commands_late: u64,
    /// Ticks with no new command (held, or safe after the hold limit).
    pub commands_missed: u64,
    /// Ticks spent in the stand-in's own safe state after the start.
    pub safe_state_samples: u64,
    /// Simulated time advanced.
    pub sim_time_s: f64,
    /// Whether the host ever answered.
    pub started: bool,
    /// The stand-in's own clock after the start: period errors and ticks late by a period.
    pub ticks: crate::link::tick_timer::TickSummary,
    #[serde(skip)]
    pub truth: Vec<TruthSample>,
}

/// The command the plant gets from a command packet.
fn actuator_command(packet: &CommandPacket) -> ActuatorCommand {
    if packet.has(flags::ENABLE) && packet.joint_torque_nm.iter().all(|t| t.is_finite()) {
        ActuatorCommand {
            joint_torque_nm: packet.joint_torque_nm,
            enable: true,
        }
    } else if packet.has(flags::BRAKE) || packet.has(flags::ENABLE) {
        BRAKED
    } else {
        // Zero torque with the drives free (the plant brakes only when disabled).
        ActuatorCommand {
            joint_torque_nm: Axes::zeros(),
            enable: true,
        }
    }
}

/// How often the stand-in looks for commands while it waits for the next tick.
const POLL_INTERVAL: Duration = Duration::from_micros(100);

/// The longest a lock-step stand-in waits for the answer to a state packet.
pub const LOCKSTEP_TIMEOUT: Duration = Duration::from_millis(500);

const BRAKED: ActuatorCommand = ActuatorCommand {
    joint_torque_nm: Axes::new(0.0, 0.0, 0.0),
    enable: false,
};

/// Why the stand-in refused to start or stopped.
#[derive(Debug, Error)]
pub enum StandInError {
    /// An option outside its domain (named in the text).
    #[error("{0}")]
    Option(String),
    #[error("{what}: {error}")]
    Io { what: String, error: std::io::Error },
    #[error("no command from {peer} within {limit_s} s")]
    NoHost { peer: SocketAddr, limit_s: f64 },
    #[error("simulated gantry: {0}")]
    Gantry(Box<crate::host::backend::BackendFault>),
}

impl From<crate::host::backend::BackendFault> for StandInError {
    fn from(fault: crate::host::backend::BackendFault) -> Self {
        StandInError::Gantry(Box::new(fault))
    }
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> StandInError {
    let what = what.into();
    move |error| StandInError::Io { what, error }
}

/// Runs the stand-in until the scenario (plus `linger_s`) is over, `stop` is set, or no host
/// answers within `wait_for_host_s`.
pub fn serve(options: GantrySimOptions) -> Result<GantrySimReport, StandInError> {
    check_options(&options)?;
    let socket = UdpSocket::bind(options.listen).map_err(io(format!("bind {}", options.listen)))?;
    socket
        .set_nonblocking(true)
        .map_err(io("set the socket non-blocking"))?;
    let mut machine = StandIn::new(&options, socket);
    loop {
        if options.stop.as_ref().is_some_and(|s| s.load(Ordering::Acquire)) {
            break;
        }
        if machine.report.started {
            machine.timer.record(machine.next_tick);
            // 1.–2. Apply the newest command and advance one sample.
            if machine.apply_and_advance()? == Advanced::PastTheEnd {
                break;
            }
        } else if let Some(limit) = options.wait_for_host_s
            && machine.clock.elapsed().as_secs_f64() > limit
        {
            return Err(StandInError::NoHost {
                peer: options.peer,
                limit_s: limit,
            });
        }
        // 3. Send the state of this sample, then take commands until the next tick.
        machine.send_state()?;
        machine.take_commands_until_next_tick()?;
    }
    machine.report.sim_time_s = machine.sim.time_s();
    machine.report.ticks = machine.timer.summary();
    Ok(machine.report)
}

/// The options outside their domain, named.
fn check_options(options: &GantrySimOptions) -> Result<(), StandInError> {
    let refuse = |text: String| Err(StandInError::Option(text));
    if !(options.speed.is_finite() && (MIN_SPEED..=MAX_SPEED).contains(&options.speed)) {
        return refuse(format!(
            "speed {} must lie in [{MIN_SPEED}, {MAX_SPEED}]",
            options.speed
        ));
    }
    if !(0.0..=1.0).contains(&options.drop_probability) {
        return refuse(format!(
            "drop probability {} must lie in [0, 1]",
            options.drop_probability
        ));
    }
    if !(options.sample_time_s.is_finite() && options.sample_time_s > 0.0) {
        return refuse(format!("sample time {} must be > 0", options.sample_time_s));
    }
    if options.listen.ip().is_unspecified() {
        return refuse(format!(
            "--listen must be an explicit address, not {}",
            options.listen.ip()
        ));
    }
    if options.session_id == protocol::SESSION_UNKNOWN {
        return refuse("session id 0 means `unknown`; give a non-zero one".into());
    }
    Ok(())
}

/// Whether the plant is still within the scenario's time (and its linger) after a sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Advanced {
    Within,
    PastTheEnd,
}

/// What the stand-in knows of the host's commands: the newest one not yet applied, the last one
/// accepted, the state it last sent and the round trip measured from it.
#[derive(Debug)]
struct CommandLink {
    /// The sequence and send time of the last state packet.
    last_sent: Option<(u32, Instant)>,
    /// The newest command that arrived since the last tick.
    pending: Option<CommandPacket>,
    /// The sequence of the last accepted command (older ones are stale).
    last_command: Option<u32>,
    /// The sequence of the last applied command, echoed in the state packets.
    command_echo: u32,
    round_trip_us: u32,
    /// A lock-step stand-in whose host stopped answering keeps its own clock from then on.
    host_gone: bool,
}

impl CommandLink {
    /// Whether the pending command answers the last state sent.
    fn answered(&self) -> bool {
        self.pending
            .is_some_and(|p| self.last_sent.is_some_and(|(seq, _)| p.sequence == seq))
    }

    /// Whether the last state was sent at least `limit` ago.
    fn sent_before(&self, limit: Duration) -> bool {
        self.last_sent.is_some_and(|(_, at)| at.elapsed() >= limit)
    }

    /// Whether the last state was sent less than `limit` ago.
    fn sent_within(&self, limit: Duration) -> bool {
        self.last_sent.is_some_and(|(_, at)| at.elapsed() < limit)
    }
}

/// The simulated machine between two ticks: its plant, its clock, what it knows of the host's
/// commands, its buttons and its counters.
struct StandIn<'a> {
    options: &'a GantrySimOptions,
    socket: UdpSocket,
    sim: SimulatedGantry,
    rng: ChaCha8Rng,
    period: Duration,
    end_s: f64,
    clock: Instant,
    next_tick: Instant,
    /// The sequence of the next state packet.
    sequence: u32,
    commands: CommandLink,
    /// The command the drives apply, and the ticks in a row without a new one.
    applied: ActuatorCommand,
    missed_in_row: u32,
    switch: LatchedButton,
    tare: LatchedButton,
    timer: TickTimer,
    report: GantrySimReport,
}

impl<'a> StandIn<'a> {
    fn new(options: &'a GantrySimOptions, socket: UdpSocket) -> Self {
        let end_s = options.scenario.duration_s + options.linger_s.max(0.0);
        let mut report = GantrySimReport::default();
        if options.record_truth {
            report
                .truth
                .reserve((end_s / options.sample_time_s).ceil() as usize + 1);
        }
        let clock = Instant::now();
        // In range: the speed was checked to lie in [MIN_SPEED, MAX_SPEED].
        let period = Duration::from_secs_f64(options.sample_time_s / options.speed);
        Self {
            options,
            socket,
            sim: SimulatedGantry::from_scenario(&options.scenario, options.sample_time_s),
            rng: ChaCha8Rng::seed_from_u64(options.drop_seed),
            period,
            end_s,
            clock,
            next_tick: clock,
            sequence: 0,
            commands: CommandLink {
                last_sent: None,
                pending: None,
                last_command: None,
                command_echo: 0,
                round_trip_us: protocol::ROUND_TRIP_UNKNOWN,
                host_gone: false,
            },
            applied: BRAKED,
            missed_in_row: 0,
            switch: LatchedButton::default(),
            tare: LatchedButton::default(),
            timer: TickTimer::new(period, (end_s / options.sample_time_s).ceil() as usize + 1),
            report,
        }
    }

    /// Applies the newest command (or holds the last one, up to the hold limit, then brakes)
    /// and advances the plant one sample.
    fn apply_and_advance(&mut self) -> Result<Advanced, StandInError> {
        match self.commands.pending.take() {
            Some(packet) => {
                if self.commands.last_sent.is_some_and(|(seq, _)| seq != packet.sequence) {
                    self.report.commands_late += 1;
                }
                self.applied = actuator_command(&packet);
                self.commands.command_echo = packet.sequence;
                self.missed_in_row = 0;
            }
            None => {
                self.report.commands_missed += 1;
                self.missed_in_row = self.missed_in_row.saturating_add(1);
                if self.missed_in_row > self.options.hold_limit_samples {
                    self.applied = BRAKED;
                }
            }
        }
        if !self.applied.enable {
            self.report.safe_state_samples += 1;
        }
        self.sim.write(&self.applied)?;
        Ok(if self.sim.time_s() >= self.end_s {
            Advanced::PastTheEnd
        } else {
            Advanced::Within
        })
    }

    /// The status bits of the state packet `self.sequence`, latching the buttons' presses.
    fn status_bits(&mut self, switch_pressed: bool, tare_pressed: bool) -> u16 {
        let mut bits = 0;
        let switch_was_latched = self.switch.since.is_some();
        if self.switch.level(switch_pressed, self.sequence) {
            bits |= status::SWITCH_PRESSED;
            if !switch_was_latched {
                self.report.switch_presses += 1;
            }
        }
        if self.tare.level(tare_pressed, self.sequence) {
            bits |= status::TARE_PRESSED;
        }
        if self.options.send_force {
            bits |= status::FORCE_VALID;
        }
        if self.report.started && self.applied.enable {
            bits |= status::DRIVES_ENABLED;
        } else {
            bits |= status::BRAKE_ENGAGED;
        }
        bits
    }

    /// Sends the state packet of this sample (unless the drop draw throws it away).
    fn send_state(&mut self) -> Result<(), StandInError> {
        let measurement = self.sim.read()?;
        if self.report.started
            && self.options.record_truth
            && let Some(truth) = self.sim.truth()
        {
            self.report.truth.push(TruthSample {
                sequence: self.sequence,
                truth,
            });
        }
        let state = StatePacket {
            status: self.status_bits(measurement.switch_pressed, measurement.tare_pressed),
            sequence: self.sequence,
            session_id: self.options.session_id,
            timestamp_us: self.clock.elapsed().as_micros() as u64,
            joint_position_rad: measurement.joint_position_rad,
            joint_velocity_rad_per_s: measurement.joint_velocity_rad_per_s,
            joint_torque_nm: measurement.joint_torque_nm,
            force_n: if self.options.send_force {
                measurement.human_force_n
            } else {
                Axes::zeros()
            },
            command_sequence_echo: self.commands.command_echo,
            round_trip_us: self.commands.round_trip_us,
            commands_missed: self.report.commands_missed as u32,
        };
        // Stamped before sending: the answer may come back before this thread runs again.
        self.commands.last_sent = Some((self.sequence, Instant::now()));
        if self.rng.random_bool(self.options.drop_probability) {
            self.report.states_dropped += 1;
        } else {
            let encoded = protocol::encode_state(&state);
            let mut sealed = [0u8; STATE_PACKET_LEN + TAG_LEN];
            let datagram = match &self.options.key {
                Some(key) => key.seal(&encoded, None, &mut sealed),
                None => &encoded[..],
            };
            // A host that is not up yet makes the kernel report "refused"; keep going.
            let _ = self.socket.send_to(datagram, self.options.peer);
            self.report.states_sent += 1;
        }
        self.sequence = self.sequence.wrapping_add(1);
        Ok(())
    }

    /// Whether a lock-step stand-in still waits for the answer to its last state.
    fn waiting_for_answer(&self) -> bool {
        self.options.lockstep
            && self.report.started
            && !self.commands.answered()
            && !self.commands.host_gone
            && self.commands.sent_within(LOCKSTEP_TIMEOUT)
    }

    /// Waits for the next tick, taking commands as they arrive. The socket is non-blocking and
    /// the wait is short sleeps: a receive timeout would be rounded up to the kernel's tick (up
    /// to 4 ms), longer than a sample. At most [`MAX_DATAGRAMS_PER_TICK`] datagrams are taken,
    /// and none after the tick is due (unless a lock-step stand-in still waits for its answer),
    /// so a flood cannot stop the clock.
    fn take_commands_until_next_tick(&mut self) -> Result<(), StandInError> {
        self.next_tick += self.period;
        let now = Instant::now();
        if now > self.next_tick + self.period * 4 {
            self.next_tick = now; // Fell far behind (the machine was descheduled): resynchronise.
        }
        let mut buf = [0u8; COMMAND_PACKET_LEN + TAG_LEN + 1];
        let mut taken: u32 = 0;
        loop {
            if taken > 0 && !self.waiting_for_answer() && Instant::now() >= self.next_tick {
                return Ok(());
            }
            if taken >= MAX_DATAGRAMS_PER_TICK {
                // Leave the rest queued, and keep the clock: the tick is still not due.
                self.report.receive_limit_hits += 1;
                if let Some(remaining) = self.next_tick.checked_duration_since(Instant::now()) {
                    thread::sleep(remaining);
                }
                return Ok(());
            }
            match self.socket.recv_from(&mut buf) {
                Ok((len, from)) => {
                    taken += 1;
                    self.accept_command(&buf[..len.min(buf.len())], from);
                }
                // Nothing there (or a transient error: EINTR, an ICMP report of a host not up yet).
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::Interrupted
                            | std::io::ErrorKind::ConnectionRefused
                            | std::io::ErrorKind::ConnectionReset
                    ) =>
                {
                    if !self.idle_until_next_tick() {
                        return Ok(());
                    }
                }
                Err(e) => return Err(io("receive")(e)),
            }
        }
    }

    /// With nothing queued: sleeps a little and returns true to look again, or false when the
    /// tick is due. A lock-step stand-in waits for its answer until [`LOCKSTEP_TIMEOUT`], then
    /// takes its host as gone and keeps its own clock.
    fn idle_until_next_tick(&mut self) -> bool {
        let c = &mut self.commands;
        if self.options.lockstep && self.report.started && !c.answered() && !c.host_gone {
            if !c.sent_before(LOCKSTEP_TIMEOUT) {
                thread::sleep(POLL_INTERVAL);
                return true;
            }
            // The host has stopped answering (its run is over): keep the clock from here on.
            c.host_gone = true;
        }
        let Some(remaining) = self.next_tick.checked_duration_since(Instant::now()) else {
            return false;
        };
        thread::sleep(remaining.min(POLL_INTERVAL));
        true
    }

    /// One datagram from the network: a command from the peer that carries a valid tag (with a
    /// key), decodes, survives the drop draw and is newer than the last one becomes pending;
    /// anything else is counted and dropped.
    fn accept_command(&mut self, datagram: &[u8], from: SocketAddr) {
        if from != self.options.peer {
            self.report.commands_foreign += 1;
            return;
        }
        let bytes = match &self.options.key {
            Some(key) => match key.open(datagram, Some(self.options.session_id)) {
                Some(bytes) => bytes,
                None => {
                    self.report.commands_unauthenticated += 1;
                    return;
                }
            },
            None => datagram,
        };
        let Ok(packet) = protocol::decode_command(bytes) else {
            self.report.commands_malformed += 1;
            return;
        };
        if self.rng.random_bool(self.options.drop_probability) {
            self.report.commands_dropped += 1;
            return;
        }
        let c = &mut self.commands;
        if c.last_command
            .is_some_and(|last| !protocol::sequence_is_newer(packet.sequence, last))
        {
            self.report.commands_stale += 1;
            return;
        }
        c.last_command = Some(packet.sequence);
        self.report.commands_received += 1;
        if packet.has(flags::SWITCH_ACK) && self.switch.since.is_some() {
            self.switch.acknowledge(packet.sequence);
            if self.switch.since.is_none() {
                self.report.switch_presses_acknowledged += 1;
            }
        }
        if packet.has(flags::TARE_ACK) {
            self.tare.acknowledge(packet.sequence);
        }
        if let Some((seq, sent_at)) = c.last_sent
            && seq == packet.sequence
        {
            c.round_trip_us = sent_at.elapsed().as_micros().min(u32::MAX as u128 - 1) as u32;
        }
        if c.pending
            .is_none_or(|p| protocol::sequence_is_newer(packet.sequence, p.sequence))
        {
            c.pending = Some(packet);
        }
        self.report.started = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_flags_map_to_the_plant() {
        let torque = Axes::new(0.1, 0.2, 0.3);
        let enabled = CommandPacket {
            flags: flags::ENABLE,
            joint_torque_nm: torque,
            ..CommandPacket::default()
        };
        assert_eq!(actuator_command(&enabled).joint_torque_nm, torque);
        let brake = CommandPacket {
            flags: flags::BRAKE,
            joint_torque_nm: torque,
            ..CommandPacket::default()
        };
        assert_eq!(actuator_command(&brake), BRAKED);
        let free = CommandPacket {
            flags: 0,
            joint_torque_nm: torque,
            ..CommandPacket::default()
        };
        assert_eq!(
            actuator_command(&free),
            ActuatorCommand {
                joint_torque_nm: Axes::zeros(),
                enable: true
            }
        );
        let nan = CommandPacket {
            flags: flags::ENABLE,
            joint_torque_nm: Axes::new(f64::NAN, 0.0, 0.0),
            ..CommandPacket::default()
        };
        assert_eq!(actuator_command(&nan), BRAKED);
    }
}
