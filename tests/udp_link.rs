//! The UDP link on loopback, with `gantry-sim` standing in for the machine. Every socket is
//! bound to 127.0.0.1; every test ends by itself within a few seconds.
//!
//! Print the measured figures with `cargo test --test udp_link -- --nocapture --test-threads 1`.

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use handoff::common::axes::Axes;
use handoff::control::ControllerKind;
use handoff::eval::experiments;
use handoff::eval::link_run::{self, LinkRun};
use handoff::eval::metrics::TransitionMetrics;
use handoff::host::backend::{Backend, BackendFault};
use handoff::host::safety::{FaultReason, SafetyLimits};
use handoff::link::auth::{LinkKey, TAG_LEN};
use handoff::link::protocol::{self, StatePacket, status};
use handoff::link::stand_in::{self, GantrySimOptions, GantrySimReport};
use handoff::link::udp::{UdpBackend, UdpLinkConfig};
use handoff::params::Preset;
use handoff::sim::scenario::RunSetup;

#[path = "support/real_time.rs"]
mod real_time;

use real_time::{exp2, free_address, one_at_a_time};

/// A link whose timing allowances are generous: these tests are about counts and states, and the
/// machine running them is shared.
fn relaxed_link(machine: SocketAddr, local: SocketAddr) -> UdpLinkConfig {
    let mut link = UdpLinkConfig::new(machine, local, 0.002);
    link.watchdog_samples = 100;
    link.max_sequence_gap = 100;
    link.force_max_age_s = 0.2;
    link.startup_timeout_s = 5.0;
    link
}

fn start_stand_in(options: GantrySimOptions) -> thread::JoinHandle<GantrySimReport> {
    thread::spawn(move || stand_in::serve(options).expect("the stand-in runs"))
}

fn stand_in_options(listen: SocketAddr, peer: SocketAddr, setup: &RunSetup, speed: f64) -> GantrySimOptions {
    let mut options = GantrySimOptions::new(listen, peer, setup.scenario.clone(), 0.002);
    options.speed = speed;
    options.wait_for_host_s = Some(10.0);
    options.record_truth = true;
    // Long enough for a host that lost packets to see the scenario's full duration.
    options.linger_s = 1.5;
    options
}

/// |a − b| within `fraction` of |b|, or within `floor` for values near zero.
fn close(a: f64, b: f64, fraction: f64, floor: f64) -> bool {
    (a - b).abs() <= (fraction * b.abs()).max(floor)
}

fn compare(label: &str, over_udp: &TransitionMetrics, in_process: &TransitionMetrics) {
    let pairs = [
        (
            "contact force at switch [N]",
            over_udp.contact_force_at_switch_n,
            in_process.contact_force_at_switch_n,
            0.5,
        ),
        ("force drop [N]", over_udp.force_drop_n, in_process.force_drop_n, 0.5),
        (
            "settled force [N]",
            over_udp.settled_force_n,
            in_process.settled_force_n,
            0.5,
        ),
        (
            "steady-state error [N]",
            over_udp.steady_state_error_n,
            in_process.steady_state_error_n,
            0.5,
        ),
        (
            "force overshoot [N]",
            over_udp.force_overshoot_n,
            in_process.force_overshoot_n,
            0.5,
        ),
    ];
    for (name, udp, local, floor) in pairs {
        let (udp, local) = (udp.unwrap(), local.unwrap());
        println!("{label} {name:<28} over UDP {udp:>8.3}   in process {local:>8.3}");
        assert!(
            close(udp, local, 0.10, floor),
            "{label} {name}: {udp} over UDP vs {local} in process"
        );
    }
    println!(
        "{label} {:<28} over UDP {:>8.3}   in process {:>8.3}",
        "position overshoot [mm]", over_udp.position_overshoot_mm, in_process.position_overshoot_mm
    );
    assert!(close(
        over_udp.position_overshoot_mm,
        in_process.position_overshoot_mm,
        0.10,
        0.1
    ));
}

fn run_exp2_over_udp(drop_probability: f64, speed: f64, lockstep: bool) -> (LinkRun, GantrySimReport, RunSetup) {
    let setup = exp2();
    let (machine, host) = (free_address(), free_address());
    let mut options = stand_in_options(machine, host, &setup, speed);
    options.drop_probability = drop_probability;
    options.lockstep = lockstep;
    options.drop_seed = 42;
    let stand_in = start_stand_in(options);
    let mut run = link_run::run_scenario(
        &setup,
        ControllerKind::Proposed,
        relaxed_link(machine, host),
        SafetyLimits::default(),
    )
    .expect("the link connects");
    let report = stand_in.join().unwrap();
    run.join_truth(&setup, &report.truth);
    (run, report, setup)
}

/// Exp2 over UDP against the stand-in gives the in-process metrics within 10 %: from the
/// controller's estimates (what a real machine gives), and from the truth the stand-in recorded,
/// joined with the host's record by sequence number.
#[test]
fn exp2_over_udp_matches_the_in_process_run() {
    let _serial = one_at_a_time();
    let local = experiments::run(&exp2(), ControllerKind::Proposed).unwrap();
    // The stand-in runs in lock-step: on a loaded machine a real-time stand-in sees late
    // commands (held for a sample, as a real target would) and the run is physically another
    // one. Real-time behaviour is what the loss and kill tests check.
    let (run, report, _) = run_exp2_over_udp(0.0, 2.0, true);
    assert!(run.fault.is_none(), "{:?} {:?}", run.fault, run.backend_fault);
    let s = &run.outcome.summary;
    assert!(s.verdict.stable, "{:?}", s.verdict.reasons);
    println!(
        "exp2 over UDP, lock-step: {} samples, host {:?}, stand-in late {} missed {}",
        run.outcome.record.samples.len(),
        run.health,
        report.commands_late,
        report.commands_missed
    );
    compare(
        "estimate",
        &s.transitions_estimated[0],
        &local.summary.transitions_estimated[0],
    );
    compare("truth   ", &s.transitions[0], &local.summary.transitions[0]);
    assert_eq!(
        run.health.packets_malformed + run.health.packets_late + run.health.packets_foreign,
        0
    );
}

/// With 5 % of the packets dropped at random in each direction, the run stays stable and the
/// host counts exactly the state packets the stand-in threw away after the start.
#[test]
fn five_percent_loss_is_counted_and_the_run_stays_stable() {
    let _serial = one_at_a_time();
    let (run, report, _) = run_exp2_over_udp(0.05, 4.0, false);
    assert!(run.fault.is_none(), "{:?} {:?}", run.fault, run.backend_fault);
    assert!(
        run.outcome.summary.verdict.stable,
        "{:?}",
        run.outcome.summary.verdict.reasons
    );
    let received = run.health.packets_received;
    let lost = run.health.packets_lost;
    println!(
        "5 % drop: host received {received}, counted lost {lost} ({:.2} %); stand-in dropped {} states and {} \
         commands, missed {} commands; machine reports {} missed",
        100.0 * lost as f64 / (received + lost) as f64,
        report.states_dropped,
        report.commands_dropped,
        report.commands_missed,
        run.health.machine_commands_missed
    );
    assert!(lost > 0 && lost <= report.states_dropped);
    let rate = lost as f64 / (received + lost) as f64;
    assert!((0.03..0.07).contains(&rate), "loss rate {rate}");
    assert!(report.commands_dropped > 0 && run.health.machine_commands_missed > 0);
    let t = &run.outcome.summary.transitions_estimated[0];
    println!(
        "5 % drop: force drop {:?} N, settled {:?} N; switch presses {} latched, {} acknowledged, {} mode switches",
        t.force_drop_n,
        t.settled_force_n,
        report.switch_presses,
        report.switch_presses_acknowledged,
        run.mode_switches()
    );
    // The machine latched the operator's press until the host acknowledged it: none was lost.
    assert!(report.switch_presses >= 1);
    assert_eq!(report.switch_presses_acknowledged, report.switch_presses);
    assert_eq!(run.mode_switches() as u64, report.switch_presses);
}

/// Killing the stand-in in the middle of a run fault-stops the host within the watchdog time
/// (plus scheduling slack), and the fault names the watchdog.
#[test]
fn killing_the_stand_in_trips_the_watchdog_and_says_why() {
    let _serial = one_at_a_time();
    let setup = exp2();
    let (machine, host) = (free_address(), free_address());
    let stop = Arc::new(AtomicBool::new(false));
    let mut options = stand_in_options(machine, host, &setup, 1.0);
    options.stop = Some(stop.clone());
    let stand_in = start_stand_in(options);
    let mut link = relaxed_link(machine, host);
    link.watchdog_samples = 25; // 50 ms: long enough not to trip on a busy test machine.
    let watchdog_s = link.watchdog_s();
    let killed_at = Arc::new(std::sync::Mutex::new(None::<Instant>));
    let killer = {
        let (stop, killed_at) = (stop.clone(), killed_at.clone());
        thread::spawn(move || {
            thread::sleep(Duration::from_millis(1500));
            *killed_at.lock().unwrap() = Some(Instant::now());
            stop.store(true, Ordering::Release);
        })
    };
    let run = link_run::run_scenario(&setup, ControllerKind::Proposed, link, SafetyLimits::default()).unwrap();
    killer.join().unwrap();
    stand_in.join().unwrap();
    let killed_at = killed_at.lock().unwrap().expect("the killer ran");
    let detected_at = run.fault_detected_at.expect("a fault stop");
    let latency_s = detected_at.duration_since(killed_at).as_secs_f64();
    let fault = run.fault.expect("a latched fault");
    println!(
        "killed after {} samples: fault `{}` detected {:.1} ms after the kill (watchdog {:.0} ms); backend says `{}`",
        run.outcome.record.samples.len(),
        fault.reason,
        latency_s * 1e3,
        watchdog_s * 1e3,
        run.backend_fault.as_ref().map(|f| f.to_string()).unwrap_or_default()
    );
    let FaultReason::LinkTimeout { waited_s } = fault.reason else {
        panic!("expected the watchdog, got {}", fault.reason);
    };
    assert!(waited_s >= watchdog_s);
    assert!(latency_s <= watchdog_s + 0.1, "latency {latency_s} s");
    assert!(
        run.outcome.record.samples.len() > 500,
        "the run was going before the kill"
    );
    assert!(fault.reason.to_string().starts_with("watchdog: no state packet for"));
    let verdict = &run.outcome.summary.verdict;
    assert!(!verdict.stable, "a run the watchdog ended is not stable");
    assert_eq!(
        verdict.judged_on,
        handoff::eval::metrics::SignalSource::Estimate,
        "the host has no truth"
    );
    assert!(
        verdict
            .reasons
            .iter()
            .any(|r| r.kind == handoff::eval::verdict::FindingKind::FaultStop),
        "{:?}",
        verdict.reasons
    );
    assert!(!run.outcome.summary.truth_available && run.outcome.summary.transitions.is_empty());
    assert!(
        run.outcome
            .record
            .events
            .iter()
            .any(|e| e.text.starts_with("fault stop: watchdog"))
    );
}

/// A relay on loopback between host and stand-in that also floods the host with malformed,
/// replayed and foreign packets from the machine's own address.
struct FloodingRelay {
    host_side: SocketAddr,
    sent_malformed: Arc<AtomicU64>,
    sent_replays: Arc<AtomicU64>,
    sent_foreign: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    threads: Vec<thread::JoinHandle<()>>,
}

impl FloodingRelay {
    fn start(host: SocketAddr, stand_in: SocketAddr) -> (Self, SocketAddr) {
        let host_facing = UdpSocket::bind("127.0.0.1:0").unwrap();
        let machine_facing = UdpSocket::bind("127.0.0.1:0").unwrap();
        let machine_facing_addr = machine_facing.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        for s in [&host_facing, &machine_facing] {
            s.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
        }
        let last_state = Arc::new(std::sync::Mutex::new(None::<Vec<u8>>));
        // The flood starts once the host answers: before that its socket may not be bound yet.
        let host_answered = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        // Machine → host, remembering a state packet to replay later.
        {
            let (from, to, stop, last_state) = (
                machine_facing.try_clone().unwrap(),
                host_facing.try_clone().unwrap(),
                stop.clone(),
                last_state.clone(),
            );
            threads.push(thread::spawn(move || {
                let mut buf = [0u8; 256];
                let mut n = 0u64;
                while !stop.load(Ordering::Acquire) {
                    if let Ok((len, _)) = from.recv_from(&mut buf) {
                        let _ = to.send_to(&buf[..len], host);
                        n += 1;
                        if n.is_multiple_of(50) {
                            *last_state.lock().unwrap() = Some(buf[..len].to_vec());
                        }
                    }
                }
            }));
        }
        // Host → machine.
        {
            let (from, to, stop) = (
                host_facing.try_clone().unwrap(),
                machine_facing.try_clone().unwrap(),
                stop.clone(),
            );
            let host_answered = host_answered.clone();
            threads.push(thread::spawn(move || {
                let mut buf = [0u8; 256];
                while !stop.load(Ordering::Acquire) {
                    if let Ok((len, _)) = from.recv_from(&mut buf) {
                        host_answered.store(true, Ordering::Release);
                        let _ = to.send_to(&buf[..len], stand_in);
                    }
                }
            }));
        }
        let sent_malformed = Arc::new(AtomicU64::new(0));
        let sent_replays = Arc::new(AtomicU64::new(0));
        let sent_foreign = Arc::new(AtomicU64::new(0));
        // The flood: five bad packets per millisecond for the first two seconds.
        {
            let (to, stop) = (host_facing.try_clone().unwrap(), stop.clone());
            let (malformed, replays, foreign) = (sent_malformed.clone(), sent_replays.clone(), sent_foreign.clone());
            let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
            threads.push(thread::spawn(move || {
                let good = protocol::encode_state(&StatePacket::default());
                let mut wrong_version = good;
                wrong_version[4] = 2;
                let mut wrong_magic = good;
                wrong_magic[0] = b'X';
                let garbage: [&[u8]; 5] = [&good[..100], &[0u8; 137], &wrong_version, &wrong_magic, b"hello"];
                while !host_answered.load(Ordering::Acquire) && !stop.load(Ordering::Acquire) {
                    thread::sleep(Duration::from_millis(1));
                }
                let started = Instant::now();
                let mut i = 0usize;
                while !stop.load(Ordering::Acquire) && started.elapsed() < Duration::from_secs(2) {
                    for g in garbage {
                        if to.send_to(g, host).is_ok() {
                            malformed.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    if stranger.send_to(&good, host).is_ok() {
                        foreign.fetch_add(1, Ordering::Relaxed);
                    }
                    if i.is_multiple_of(10)
                        && let Some(old) = last_state.lock().unwrap().clone()
                        && to.send_to(&old, host).is_ok()
                    {
                        replays.fetch_add(1, Ordering::Relaxed);
                    }
                    i += 1;
                    thread::sleep(Duration::from_millis(1));
                }
            }));
        }
        let host_side = host_facing.local_addr().unwrap();
        (
            Self {
                host_side,
                sent_malformed,
                sent_replays,
                sent_foreign,
                stop,
                threads,
            },
            machine_facing_addr,
        )
    }

    fn stop(self) -> (u64, u64, u64) {
        self.stop.store(true, Ordering::Release);
        for t in self.threads {
            t.join().unwrap();
        }
        (
            self.sent_malformed.load(Ordering::Relaxed),
            self.sent_replays.load(Ordering::Relaxed),
            self.sent_foreign.load(Ordering::Relaxed),
        )
    }
}

/// A flood of malformed, replayed and foreign packets changes nothing but the counters: each
/// one is counted, the run is as stable and gives the same metrics as without it.
#[test]
fn a_flood_of_bad_packets_changes_nothing_but_the_counters() {
    let _serial = one_at_a_time();
    let setup = exp2();
    let local = experiments::run(&setup, ControllerKind::Proposed).unwrap();
    let (host, stand_in_addr) = (free_address(), free_address());
    let (relay, relay_machine_facing) = FloodingRelay::start(host, stand_in_addr);
    // Lock-step, for the reason given in `exp2_over_udp_matches_the_in_process_run`.
    let mut options = stand_in_options(stand_in_addr, relay_machine_facing, &setup, 2.0);
    options.lockstep = true;
    let stand_in = start_stand_in(options);
    let run = link_run::run_scenario(
        &setup,
        ControllerKind::Proposed,
        relaxed_link(relay.host_side, host),
        SafetyLimits::default(),
    )
    .unwrap();
    let _ = stand_in.join().unwrap();
    let (malformed, replays, foreign) = relay.stop();
    let h = run.health;
    println!(
        "flood: sent {malformed} malformed, {replays} replays, {foreign} foreign; host counted malformed {}, late {}, \
         foreign {}, lost {}, received {}",
        h.packets_malformed, h.packets_late, h.packets_foreign, h.packets_lost, h.packets_received
    );
    assert!(run.fault.is_none(), "{:?} {:?}", run.fault, run.backend_fault);
    assert!(
        run.outcome.summary.verdict.stable,
        "{:?}",
        run.outcome.summary.verdict.reasons
    );
    assert!(malformed > 1000);
    assert_eq!(h.packets_malformed, malformed);
    assert_eq!(h.packets_late, replays);
    assert_eq!(h.packets_foreign, foreign);
    let (udp, in_process) = (
        &run.outcome.summary.transitions_estimated[0],
        &local.summary.transitions_estimated[0],
    );
    compare("flooded ", udp, in_process);
}

/// A hand-driven machine on loopback: sends crafted state packets to a `UdpBackend`.
struct FakeMachine {
    socket: UdpSocket,
    host: SocketAddr,
    sequence: u32,
    session_id: u32,
    key: Option<LinkKey>,
    /// How many samples after its state a command is applied (`command_sequence_echo` lags the
    /// sequence by this plus one); `None` leaves the echo at 0 (no command yet).
    command_delay_samples: Option<u32>,
}

impl FakeMachine {
    /// The datagram of the next state packet (sealed with the key, if any); advances the sequence.
    fn next_datagram(&mut self, status_bits: u16, force_n: Axes) -> Vec<u8> {
        let packet = StatePacket {
            status: status_bits,
            sequence: self.sequence,
            session_id: self.session_id,
            force_n,
            command_sequence_echo: self
                .command_delay_samples
                .map_or(0, |delay| self.sequence.wrapping_sub(delay + 1)),
            ..StatePacket::default()
        };
        self.sequence = self.sequence.wrapping_add(1);
        let encoded = protocol::encode_state(&packet);
        match &self.key {
            Some(key) => {
                let mut out = [0u8; protocol::STATE_PACKET_LEN + TAG_LEN];
                key.seal(&encoded, None, &mut out).to_vec()
            }
            None => encoded.to_vec(),
        }
    }

    fn send(&mut self, status_bits: u16, force_n: Axes) {
        let datagram = self.next_datagram(status_bits, force_n);
        self.socket.send_to(&datagram, self.host).unwrap();
    }

    /// The next command the host sent, as raw bytes.
    fn receive(&self) -> Vec<u8> {
        let mut buf = [0u8; 256];
        self.socket.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let (len, _) = self.socket.recv_from(&mut buf).unwrap();
        buf[..len].to_vec()
    }
}

fn backend_with_fake_machine() -> (UdpBackend, FakeMachine) {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let host = free_address();
    let mut link = relaxed_link(socket.local_addr().unwrap(), host);
    link.max_sequence_gap = 3;
    link.force_max_age_s = 0.05;
    let backend = UdpBackend::connect(link).unwrap();
    (
        backend,
        FakeMachine {
            socket,
            host,
            sequence: 100,
            session_id: 0x1234_5678,
            key: None,
            command_delay_samples: None,
        },
    )
}

fn stop_reason(result: Result<handoff::common::signals::Measurement, BackendFault>) -> FaultReason {
    match result {
        Err(BackendFault::Stop(reason)) => reason,
        other => panic!("expected a coded fault, got {other:?}"),
    }
}

/// The backend's own checks name the reason: sequence gap, machine fault bit, NaN and stale
/// F/T readings; a duplicate is dropped as late; the switch bit comes through.
#[test]
fn the_backend_names_gaps_machine_faults_and_bad_force_readings() {
    let (mut backend, mut machine) = backend_with_fake_machine();
    let valid = status::FORCE_VALID;
    machine.send(valid | status::SWITCH_PRESSED, Axes::new(0.0, 0.0, -5.0));
    let m = backend.read().unwrap();
    assert!(m.switch_pressed && m.human_force_n.z == -5.0);
    backend.write(&Default::default()).unwrap();

    machine.sequence -= 1; // A duplicate of the last one, then the next.
    machine.send(valid, Axes::zeros());
    machine.send(valid, Axes::zeros());
    backend.read().unwrap();
    assert_eq!(backend.health().unwrap().packets_late, 1);

    machine.sequence += 4; // Four missing: beyond the limit of 3.
    machine.send(valid, Axes::zeros());
    assert_eq!(
        stop_reason(backend.read()),
        FaultReason::SequenceGap { missing: 4, limit: 3 }
    );
    assert_eq!(backend.health().unwrap().packets_lost, 4);

    machine.send(valid | status::MACHINE_FAULT, Axes::zeros());
    assert!(matches!(stop_reason(backend.read()), FaultReason::MachineFault { .. }));

    machine.send(valid, Axes::new(f64::NAN, 0.0, 0.0));
    assert_eq!(stop_reason(backend.read()), FaultReason::ForceSensorNonFinite);

    // The F/T age is counted in the machine's samples: a host that waited 100 ms (within the
    // 200 ms watchdog) for the next packet does not make its reading stale...
    machine.send(valid, Axes::zeros());
    backend.read().unwrap();
    thread::sleep(Duration::from_millis(100));
    machine.send(valid, Axes::zeros());
    backend.read().unwrap();
    // ...while 26 samples (52 ms) without a valid force are older than the allowed 50 ms.
    for _ in 0..25 {
        machine.send(0, Axes::zeros());
        backend.read().unwrap();
    }
    machine.send(0, Axes::zeros());
    let FaultReason::ForceSensorStale { age_s, limit_s } = stop_reason(backend.read()) else {
        panic!("expected a stale F/T reading");
    };
    assert!((age_s - 0.052).abs() < 1e-9 && limit_s == 0.05, "{age_s} {limit_s}");
}

/// The host tares a state-packet force on request, and sends nothing but answers.
#[test]
fn a_bias_request_tares_the_state_packet_force() {
    let (mut backend, mut machine) = backend_with_fake_machine();
    let bias = backend.force_bias_request();
    machine.send(status::FORCE_VALID, Axes::new(1.0, 2.0, 3.0));
    assert_eq!(backend.read().unwrap().human_force_n, Axes::new(1.0, 2.0, 3.0));
    bias.request();
    machine.send(status::FORCE_VALID, Axes::new(1.0, 2.0, 3.0));
    assert_eq!(backend.read().unwrap().human_force_n, Axes::zeros());
    machine.send(status::FORCE_VALID, Axes::new(1.0, 2.0, 13.0));
    assert_eq!(backend.read().unwrap().human_force_n, Axes::new(0.0, 0.0, 10.0));
    // The answer to the last state echoes its sequence and carries the enable bit.
    backend
        .write(&handoff::common::signals::ActuatorCommand {
            joint_torque_nm: Axes::new(0.1, 0.0, 0.0),
            enable: true,
        })
        .unwrap();
    let mut buf = [0u8; 64];
    machine.socket.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let (len, _) = machine.socket.recv_from(&mut buf).unwrap();
    let command = protocol::decode_command(&buf[..len]).unwrap();
    assert_eq!(command.sequence, machine.sequence - 1);
    assert!(command.has(protocol::flags::ENABLE));
}

/// With no machine at all, the first read gives up after the startup timeout with the watchdog.
#[test]
fn no_machine_is_a_watchdog_fault_after_the_startup_timeout() {
    let mut link = relaxed_link(free_address(), free_address());
    link.startup_timeout_s = 0.1;
    let mut backend = UdpBackend::connect(link).unwrap();
    let started = Instant::now();
    let reason = stop_reason(backend.read());
    assert!(matches!(reason, FaultReason::LinkTimeout { waited_s } if waited_s >= 0.1));
    assert!(started.elapsed() < Duration::from_secs(2));
}

/// The host acknowledges a press in the answer to the state that carried it, and only then: the
/// machine releases its latched press on that acknowledgement.
#[test]
fn the_answer_to_a_state_with_a_press_acknowledges_it() {
    let (mut backend, mut machine) = backend_with_fake_machine();
    let valid = status::FORCE_VALID;
    for (bits, switch_ack, tare_ack) in [
        (valid | status::SWITCH_PRESSED, true, false),
        (valid, false, false),
        (valid | status::TARE_PRESSED, false, true),
    ] {
        machine.send(bits, Axes::zeros());
        backend.read().unwrap();
        backend.write(&Default::default()).unwrap();
        let command = protocol::decode_command(&machine.receive()).unwrap();
        assert_eq!(command.sequence, machine.sequence - 1);
        assert_eq!(command.has(protocol::flags::SWITCH_ACK), switch_ack, "{bits:#x}");
        assert_eq!(command.has(protocol::flags::TARE_ACK), tare_ack, "{bits:#x}");
    }
    // A state the host refuses (a gap beyond the limit) is answered with the safe state and no
    // acknowledgement: the loop never saw its press.
    machine.sequence += 10;
    machine.send(valid | status::SWITCH_PRESSED, Axes::zeros());
    assert!(matches!(stop_reason(backend.read()), FaultReason::SequenceGap { .. }));
    let command = protocol::decode_command(&machine.receive()).unwrap();
    assert!(!command.has(protocol::flags::SWITCH_ACK) && !command.has(protocol::flags::ENABLE));
}

/// A machine that restarts (a new session id, its sequence numbers from 0 again) is recognised:
/// one fault stop that names the restart, then the host follows the new session and a reset
/// resumes control. Before, every packet of the new session counted as late.
#[test]
fn a_restarted_machine_is_recognised_and_a_reset_recovers() {
    let (backend, mut machine) = backend_with_fake_machine();
    let params = Preset::paper().controller;
    let mut control =
        handoff::host::control_loop::ControlLoop::new(Box::new(backend), ControllerKind::Proposed, params);
    // The fake machine reports every shaft at 0 rad: keep that inside the workspace box.
    control.limits.workspace_min_m = Axes::repeat(-1.0);
    let valid = status::FORCE_VALID;
    machine.sequence = 5000;
    for _ in 0..5 {
        machine.send(valid, Axes::zeros());
        control.step().unwrap();
    }
    assert!(control.fault().is_none());
    // The restart: a new session, counting from 0.
    machine.session_id = 0x0bad_cafe;
    machine.sequence = 0;
    machine.send(valid, Axes::zeros());
    assert!(control.step().is_err());
    let fault = control.fault().expect("the restart is a fault stop");
    assert_eq!(fault.reason, FaultReason::MachineRestarted { session: 0x0bad_cafe });
    println!("restart: `{}`", fault.reason);
    // In the fault stop the new session's packets are accepted (not late), and a reset resumes.
    machine.send(valid, Axes::zeros());
    let sample = control.step().unwrap();
    assert!(sample.fault.is_some());
    control.reset_fault();
    for _ in 0..5 {
        machine.send(valid, Axes::zeros());
        let sample = control.step().unwrap();
        assert!(sample.fault.is_none());
    }
    let h = control.backend().health().unwrap();
    assert_eq!(
        (h.machine_restarts, h.packets_late, h.machine_session),
        (1, 0, 0x0bad_cafe)
    );
    assert_eq!(h.last_state_sequence, 6);
}

/// The stand-in's real restart: a second `gantry-sim` on the same address draws a new session.
#[test]
fn a_restarted_stand_in_is_followed_after_a_reset() {
    let _serial = one_at_a_time();
    let setup = exp2();
    let (machine, host) = (free_address(), free_address());
    let run_stand_in = |stop: Arc<AtomicBool>| {
        let mut options = stand_in_options(machine, host, &setup, 1.0);
        options.stop = Some(stop);
        start_stand_in(options)
    };
    let mut link = relaxed_link(machine, host);
    link.watchdog_samples = 25;
    let backend = UdpBackend::connect(link).unwrap();
    let params = Preset::paper().controller;
    let mut control =
        handoff::host::control_loop::ControlLoop::new(Box::new(backend), ControllerKind::Proposed, params);
    let first_stop = Arc::new(AtomicBool::new(false));
    let first = run_stand_in(first_stop.clone());
    for _ in 0..200 {
        control.step().unwrap();
    }
    first_stop.store(true, Ordering::Release);
    first.join().unwrap();
    // The machine is gone: the watchdog names it.
    assert!(control.step().is_err());
    assert!(matches!(
        control.fault().unwrap().reason,
        FaultReason::LinkTimeout { .. }
    ));
    let second_stop = Arc::new(AtomicBool::new(false));
    let second = run_stand_in(second_stop.clone());
    // The first packet of the new session is the restart (the loop keeps its first fault
    // latched; the backend names the restart).
    let mut steps = 0;
    while !matches!(
        control.last_backend_fault(),
        Some(BackendFault::Stop(FaultReason::MachineRestarted { .. }))
    ) {
        let _ = control.step();
        steps += 1;
        assert!(steps < 200, "no restart seen: {:?}", control.last_backend_fault());
    }
    control.reset_fault();
    for _ in 0..200 {
        let sample = control.step().expect("the new session runs");
        assert!(sample.fault.is_none());
    }
    second_stop.store(true, Ordering::Release);
    second.join().unwrap();
    let h = control.backend().health().unwrap();
    println!("stand-in restarted: {h:?}");
    assert_eq!(h.machine_restarts, 1);
}

/// A continuous flood at the start cannot hold the host's first read: the start-up drain takes
/// at most `MAX_STARTUP_DRAIN` datagrams, then answers the newest state it saw.
#[test]
fn a_flood_at_the_start_cannot_hold_the_first_read() {
    let (mut backend, mut machine) = backend_with_fake_machine();
    machine.send(status::FORCE_VALID, Axes::zeros());
    let stop = Arc::new(AtomicBool::new(false));
    let sent = Arc::new(AtomicU64::new(0));
    let flooders: Vec<_> = (0..2)
        .map(|_| {
            let (socket, host, stop, sent) = (
                machine.socket.try_clone().unwrap(),
                machine.host,
                stop.clone(),
                sent.clone(),
            );
            thread::spawn(move || {
                let garbage = [0u8; 100];
                while !stop.load(Ordering::Acquire) {
                    if socket.send_to(&garbage, host).is_ok() {
                        sent.fetch_add(1, Ordering::Relaxed);
                    }
                }
            })
        })
        .collect();
    thread::sleep(Duration::from_millis(50)); // Let the flood fill the socket.
    let m = backend.read();
    let h = backend.health().unwrap();
    stop.store(true, Ordering::Release);
    for f in flooders {
        f.join().unwrap();
    }
    println!(
        "start-up flood: {} datagrams sent, the first read took {} ({} drain limits hit)",
        sent.load(Ordering::Relaxed),
        h.packets_malformed,
        h.receive_limit_hits
    );
    assert!(m.is_ok(), "{m:?}");
    // The state itself, then at most MAX_STARTUP_DRAIN more.
    assert!(h.packets_malformed <= u64::from(handoff::link::udp::MAX_STARTUP_DRAIN));
}

/// A flood of foreign datagrams does not hold the stand-in's clock: with no host it still gives
/// up at its deadline (before, the receive loop took datagrams for as long as they came).
#[test]
fn a_flood_does_not_hold_the_stand_ins_clock() {
    let _serial = one_at_a_time();
    let setup = exp2();
    let (machine, host) = (free_address(), free_address());
    let stop = Arc::new(AtomicBool::new(false));
    let flooders: Vec<_> = (0..2)
        .map(|_| {
            let stop = stop.clone();
            thread::spawn(move || {
                let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
                while !stop.load(Ordering::Acquire) {
                    let _ = socket.send_to(&[0u8; 40], machine);
                }
            })
        })
        .collect();
    let mut options = stand_in_options(machine, host, &setup, 1.0);
    options.wait_for_host_s = Some(0.3);
    let started = Instant::now();
    let result = stand_in::serve(options);
    let took = started.elapsed();
    stop.store(true, Ordering::Release);
    for f in flooders {
        f.join().unwrap();
    }
    println!(
        "stand-in under a flood gave up after {:.0} ms",
        took.as_secs_f64() * 1e3
    );
    let message = result.expect_err("no host answered").to_string();
    assert!(message.contains("no command from"), "{message}");
    assert!(took < Duration::from_secs(5), "{took:?}");
}

fn test_key(byte: u8) -> LinkKey {
    LinkKey::from_bytes(&[byte; 32]).unwrap()
}

/// With a key, the host takes only state packets whose MAC matches: a flipped bit anywhere and a
/// packet sealed with another key are counted and dropped, a replayed one is dropped as late,
/// and every command it sends carries its MAC (40 + 16 bytes). Without a key, the command is the
/// plain 40 bytes.
#[test]
fn with_a_key_flipped_foreign_keyed_and_replayed_packets_are_dropped() {
    let (backend, mut machine) = backend_with_fake_machine();
    let mut backend = backend.with_key(test_key(1));
    machine.key = Some(test_key(1));
    let valid = status::FORCE_VALID;
    let first = machine.next_datagram(valid, Axes::new(0.0, 0.0, -1.0));
    machine.socket.send_to(&first, machine.host).unwrap();
    assert_eq!(backend.read().unwrap().human_force_n.z, -1.0);
    backend.write(&Default::default()).unwrap();
    let command = machine.receive();
    assert_eq!(command.len(), protocol::COMMAND_PACKET_LEN + TAG_LEN);
    let opened = test_key(1)
        .open(&command, Some(machine.session_id))
        .expect("the host seals its commands");
    assert_eq!(protocol::decode_command(opened).unwrap().sequence, 100);
    assert!(
        test_key(1).open(&command, Some(machine.session_id + 1)).is_none(),
        "bound to the session"
    );

    // A bit flipped in the force, a packet sealed with another key, a replay, then a good one.
    let mut flipped = machine.next_datagram(valid, Axes::new(0.0, 0.0, -99.0));
    flipped[100] ^= 0x10;
    machine.socket.send_to(&flipped, machine.host).unwrap();
    machine.key = Some(test_key(2));
    let other = machine.next_datagram(valid, Axes::new(0.0, 0.0, -99.0));
    machine.socket.send_to(&other, machine.host).unwrap();
    machine.key = Some(test_key(1));
    machine.socket.send_to(&first, machine.host).unwrap();
    machine.send(valid, Axes::new(0.0, 0.0, -2.0));
    assert_eq!(backend.read().unwrap().human_force_n.z, -2.0);
    let h = backend.health().unwrap();
    assert_eq!((h.packets_unauthenticated, h.packets_late), (2, 1));
    // A plain packet is refused too: it has no MAC.
    machine.key = None;
    machine.send(valid, Axes::zeros());
    machine.key = Some(test_key(1));
    machine.send(valid, Axes::zeros());
    backend.read().unwrap();
    assert_eq!(backend.health().unwrap().packets_unauthenticated, 3);

    // Without a key the link is the plain protocol: a 40-byte command.
    let (mut plain, mut plain_machine) = backend_with_fake_machine();
    plain_machine.send(valid, Axes::zeros());
    plain.read().unwrap();
    plain.write(&Default::default()).unwrap();
    assert_eq!(plain_machine.receive().len(), protocol::COMMAND_PACKET_LEN);
}

/// Exp2 over an authenticated link gives the same run as the plain one (lock-step), and a host
/// with the wrong key never gets a state packet through: it stops at its start-up timeout,
/// having counted every packet as failing authentication.
#[test]
fn an_authenticated_run_matches_and_a_wrong_key_is_refused() {
    let _serial = one_at_a_time();
    let setup = exp2();
    let local = experiments::run(&setup, ControllerKind::Proposed).unwrap();
    let (machine, host) = (free_address(), free_address());
    let mut options = stand_in_options(machine, host, &setup, 4.0);
    options.lockstep = true;
    options.key = Some(test_key(7));
    let stand_in = start_stand_in(options);
    let run = link_run::run_scenario_with_key(
        &setup,
        ControllerKind::Proposed,
        relaxed_link(machine, host),
        SafetyLimits::default(),
        Some(test_key(7)),
    )
    .unwrap();
    let report = stand_in.join().unwrap();
    assert!(run.fault.is_none(), "{:?}", run.fault);
    assert_eq!(run.health.packets_unauthenticated, 0);
    assert_eq!(report.commands_unauthenticated, 0);
    compare(
        "keyed   ",
        &run.outcome.summary.transitions_estimated[0],
        &local.summary.transitions_estimated[0],
    );

    let (machine, host) = (free_address(), free_address());
    let mut options = stand_in_options(machine, host, &setup, 1.0);
    options.key = Some(test_key(8));
    options.wait_for_host_s = Some(1.5);
    let stand_in = thread::spawn(move || stand_in::serve(options));
    let mut link = relaxed_link(machine, host);
    link.startup_timeout_s = 0.5;
    let run = link_run::run_scenario_with_key(
        &setup,
        ControllerKind::Proposed,
        link,
        SafetyLimits::default(),
        Some(test_key(7)),
    )
    .unwrap();
    let refused = stand_in.join().unwrap();
    println!(
        "wrong key: host counted {} packets failing authentication, fault `{}`",
        run.health.packets_unauthenticated,
        run.fault.map(|f| f.reason.to_string()).unwrap_or_default()
    );
    let fault = run.fault.unwrap().reason;
    assert!(
        matches!(fault, FaultReason::KeyMismatch { host_has_key: true, failed } if failed > 50),
        "{fault:?}"
    );
    assert!(
        fault
            .to_string()
            .contains("the machine's packets fail authentication: check that both sides use the same key"),
        "{fault}"
    );
    assert!(run.health.packets_unauthenticated > 50);
    assert_eq!(run.health.packets_received, 0);
    assert!(refused.is_err(), "the stand-in never got a command it could accept");
}

/// A backend on loopback whose start-up timeout is short, with a fake machine that seals its
/// packets with `machine_key`.
fn backend_expecting_first_packet_within(
    timeout_s: f64,
    host_key: Option<LinkKey>,
    machine_key: Option<LinkKey>,
) -> (UdpBackend, FakeMachine) {
    let (backend, mut machine) = backend_with_fake_machine();
    let mut config = *backend.config();
    drop(backend);
    config.startup_timeout_s = timeout_s;
    let backend = UdpBackend::connect(config).unwrap();
    let backend = match host_key {
        Some(key) => backend.with_key(key),
        None => backend,
    };
    machine.key = machine_key;
    (backend, machine)
}

/// Issue 25, item 7: when everything the machine sends fails the key check, the host names a
/// key mismatch, with its own reason and code, instead of "no state packet": keys that differ,
/// a host keyed and a machine not, and a machine keyed and a host not.
#[test]
fn packets_that_all_fail_authentication_are_named_a_key_mismatch() {
    for (host_key, machine_key, host_has_key) in [
        (Some(test_key(1)), Some(test_key(2)), true),
        (Some(test_key(1)), None, true),
        (None, Some(test_key(2)), false),
    ] {
        let (mut backend, mut machine) = backend_expecting_first_packet_within(0.3, host_key, machine_key);
        for _ in 0..20 {
            machine.send(status::FORCE_VALID, Axes::zeros());
        }
        let reason = stop_reason(backend.read());
        assert_eq!(
            reason,
            FaultReason::KeyMismatch {
                failed: 20,
                host_has_key
            }
        );
        assert_eq!(reason.code(), 16);
        let text = reason.to_string();
        assert!(
            text.contains("the machine's packets fail authentication")
                && text.contains("check that both sides use the same key"),
            "{text}"
        );
    }
    // Silence is still a watchdog timeout: nothing was sent, so nothing failed.
    let (mut backend, _machine) = backend_expecting_first_packet_within(0.2, Some(test_key(1)), None);
    assert!(matches!(stop_reason(backend.read()), FaultReason::LinkTimeout { .. }));
}

/// Issue 25, item 8: the host measures each sample how late the machine applies its commands
/// (the state's echo against its sequence); a delay within the limit, or one sample more now and
/// then (a lost command), runs on; a delay over it for `DELAY_WATCH_SAMPLES` samples in a row
/// stops with its own reason.
#[test]
fn a_command_delay_beyond_the_tolerance_stops_the_loop_naming_it() {
    use handoff::link::udp::DELAY_WATCH_SAMPLES;
    let (backend, mut machine) = backend_with_fake_machine();
    let mut config = *backend.config();
    drop(backend);
    config.max_command_delay_samples = Some(3);
    let mut backend = UdpBackend::connect(config).unwrap();
    let step = |machine: &mut FakeMachine, backend: &mut UdpBackend| {
        machine.send(status::FORCE_VALID, Axes::zeros());
        let read = backend.read();
        backend.write(&Default::default()).unwrap();
        read.err().map(|fault| stop_reason(Err(fault)))
    };
    // Before the host's first command, the echo says nothing about the delay.
    assert_eq!(step(&mut machine, &mut backend), None);
    machine.command_delay_samples = Some(3);
    for _ in 0..50 {
        assert_eq!(step(&mut machine, &mut backend), None);
    }
    let h = backend.health().unwrap();
    assert_eq!((h.command_delay_samples, h.max_command_delay_samples), (3, 3));
    // A lost command: one state lags one sample more, and the loop runs on.
    machine.command_delay_samples = Some(4);
    assert_eq!(step(&mut machine, &mut backend), None);
    machine.command_delay_samples = Some(3);
    assert_eq!(step(&mut machine, &mut backend), None);
    // A delay of 5 samples for DELAY_WATCH_SAMPLES samples in a row stops the loop.
    machine.command_delay_samples = Some(5);
    for _ in 1..DELAY_WATCH_SAMPLES {
        assert_eq!(step(&mut machine, &mut backend), None);
    }
    let reason = step(&mut machine, &mut backend).expect("a fault stop");
    assert_eq!(
        reason,
        FaultReason::DelayExceeded {
            delay_samples: 5,
            limit_samples: 3,
            sample_time_s: 0.002
        }
    );
    assert_eq!(reason.code(), 17);
    assert!(reason.to_string().contains("5 samples late (10.0 ms)"), "{reason}");
    assert_eq!(backend.health().unwrap().max_command_delay_samples, 5);
}

/// The stand-in applies each command the sample after its state: over loopback the host
/// measures no delay beyond that.
#[test]
fn a_loopback_stand_in_shows_no_command_delay() {
    let _serial = one_at_a_time();
    let setup = exp2();
    let (machine, host) = (free_address(), free_address());
    let mut options = stand_in_options(machine, host, &setup, 4.0);
    options.lockstep = true;
    let stand_in = start_stand_in(options);
    let mut link = relaxed_link(machine, host);
    link.max_command_delay_samples = Some(0);
    let run =
        link_run::run_scenario_with_key(&setup, ControllerKind::Proposed, link, SafetyLimits::default(), None).unwrap();
    stand_in.join().unwrap();
    assert!(run.fault.is_none(), "{:?}", run.fault);
    println!(
        "loopback, lock-step: command delay {} samples at the end, {} at most",
        run.health.command_delay_samples, run.health.max_command_delay_samples
    );
    assert_eq!(run.health.command_delay_samples, 0);
}

/// The cost of the MAC per packet: median over batches of sealing and of opening a state
/// packet (printed; `cargo test --release --test udp_link -- --ignored --nocapture mac_cost`).
#[test]
#[ignore = "a measurement: prints the MAC's cost per packet"]
fn mac_cost_per_packet() {
    let key = test_key(3);
    let packet = protocol::encode_state(&StatePacket {
        sequence: 7,
        session_id: 9,
        ..StatePacket::default()
    });
    let mut out = [0u8; protocol::STATE_PACKET_LEN + TAG_LEN];
    let sealed = key.seal(&packet, None, &mut out).to_vec();
    let per_packet_ns = |f: &mut dyn FnMut()| {
        let mut batches: Vec<f64> = (0..51)
            .map(|_| {
                let started = Instant::now();
                for _ in 0..10_000 {
                    f();
                }
                started.elapsed().as_secs_f64() * 1e9 / 10_000.0
            })
            .collect();
        batches.sort_by(f64::total_cmp);
        batches[batches.len() / 2]
    };
    let seal = per_packet_ns(&mut || {
        std::hint::black_box(key.seal(std::hint::black_box(&packet), None, &mut out));
    });
    let open = per_packet_ns(&mut || {
        std::hint::black_box(key.open(std::hint::black_box(&sealed), None));
    });
    let encode = per_packet_ns(&mut || {
        std::hint::black_box(protocol::encode_state(std::hint::black_box(&StatePacket::default())));
    });
    println!(
        "MAC cost per 136-byte state packet (HMAC-SHA-256, median of 51 batches of 10^4): seal {seal:.0} ns, \
         open {open:.0} ns; encoding the packet alone {encode:.0} ns"
    );
}

/// `run --backend … --csv` streams the trace as `run` in process does: the file appears when the
/// run ends, with one row per sample the summary counted, each at its state packet's machine
/// time (lock-step, nothing lost: 2 ms apart).
#[test]
fn a_link_run_streams_its_csv_trace_with_machine_times() {
    let _serial = one_at_a_time();
    let mut setup = exp2();
    setup.scenario.duration_s = 1.0;
    let (machine, host) = (free_address(), free_address());
    let mut options = stand_in_options(machine, host, &setup, 4.0);
    options.lockstep = true;
    let stand_in = start_stand_in(options);
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("link.csv");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_handoff"))
        .args(["run", "--scenario", "exp2", "--set", "duration_s=1", "--json"])
        .args(["--backend", &format!("udp://{machine}"), "--local", &host.to_string()])
        .args(["--watchdog-samples", "100", "--csv", csv.to_str().unwrap()])
        .output()
        .unwrap();
    let _ = stand_in.join();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    assert!(json["fault"].is_null(), "{stdout}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).filter(|l| !l.starts_with('#')).collect();
    let sim_time_s = json["summary"]["sim_time_s"].as_f64().unwrap();
    assert_eq!(rows.len(), (sim_time_s / 0.002).round() as usize, "{stdout}");
    assert_eq!(rows.len(), 500);
    let times: Vec<f64> = rows
        .iter()
        .map(|row| row.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(
        times.windows(2).all(|w| ((w[1] - w[0]) - 0.002).abs() < 1e-9),
        "times {:?}",
        &times[..5]
    );
}

/// A relay between host and machine that holds every datagram for `one_way` in each direction,
/// as a slow network does, until `stop` is set. Returns the address the host sends to (the
/// machine's, as the host sees it) and the one the machine sends to (the host's).
fn delaying_relay(
    host: SocketAddr,
    machine: SocketAddr,
    one_way: Duration,
    stop: Arc<AtomicBool>,
) -> (SocketAddr, SocketAddr, thread::JoinHandle<()>) {
    let facing_host = UdpSocket::bind("127.0.0.1:0").unwrap();
    let facing_machine = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addresses = (facing_host.local_addr().unwrap(), facing_machine.local_addr().unwrap());
    facing_host.set_nonblocking(true).unwrap();
    facing_machine.set_nonblocking(true).unwrap();
    let relay = thread::spawn(move || {
        let mut in_flight: std::collections::VecDeque<(Instant, Vec<u8>, bool)> = Default::default();
        let mut buf = [0u8; 512];
        while !stop.load(Ordering::Acquire) {
            while let Ok((len, from)) = facing_host.recv_from(&mut buf) {
                if from == host {
                    in_flight.push_back((Instant::now() + one_way, buf[..len].to_vec(), true));
                }
            }
            while let Ok((len, from)) = facing_machine.recv_from(&mut buf) {
                if from == machine {
                    in_flight.push_back((Instant::now() + one_way, buf[..len].to_vec(), false));
                }
            }
            while in_flight.front().is_some_and(|(due, _, _)| *due <= Instant::now()) {
                let (_, datagram, to_machine) = in_flight.pop_front().unwrap();
                let _ = if to_machine {
                    facing_machine.send_to(&datagram, machine)
                } else {
                    facing_host.send_to(&datagram, host)
                };
            }
            thread::sleep(Duration::from_micros(100));
        }
    });
    (addresses.0, addresses.1, relay)
}

/// Issue 25, item 8, end to end: a constant one-way delay of 5 ms (a round trip of 5 samples),
/// beyond the 4 samples the paper's gains tolerate on Exp2 (docs/protocol.md, "Delay"), stops
/// the run as a delay, named, instead of running on until a torque limit trips.
#[test]
fn a_slow_network_is_stopped_as_a_delay_beyond_the_tolerance() {
    let _serial = one_at_a_time();
    let mut setup = exp2();
    setup.scenario.duration_s = 3.0;
    let (machine, host) = (free_address(), free_address());
    let stop = Arc::new(AtomicBool::new(false));
    let (relay_for_host, relay_for_machine, relay) =
        delaying_relay(host, machine, Duration::from_millis(5), stop.clone());
    let mut options = stand_in_options(machine, relay_for_machine, &setup, 1.0);
    options.linger_s = 0.2;
    let stand_in = start_stand_in(options);
    let mut link = relaxed_link(relay_for_host, host);
    link.max_command_delay_samples = Some(4);
    let run =
        link_run::run_scenario_with_key(&setup, ControllerKind::Proposed, link, SafetyLimits::default(), None).unwrap();
    stand_in.join().unwrap();
    stop.store(true, Ordering::Release);
    relay.join().unwrap();
    let fault = run.fault.expect("a fault stop");
    println!(
        "5 ms each way: fault at {:.3} s: {}; command delay most {} samples",
        fault.time_s, fault.reason, run.health.max_command_delay_samples
    );
    let FaultReason::DelayExceeded {
        delay_samples,
        limit_samples: 4,
        ..
    } = fault.reason
    else {
        panic!("expected a delay fault, got {}", fault.reason);
    };
    assert!(delay_samples >= 5, "{delay_samples}");
}
