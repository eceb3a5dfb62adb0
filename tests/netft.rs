//! The Net F/T RDT client against a fake sensor that speaks the protocol on loopback.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use handoff::axes::Axes;
use handoff::backend::Backend;
use handoff::backend::netft::{
    self, NetFtClient, NetFtConfig, RDT_RECORD_LEN, RdtCommand, RdtRecord, decode_request, encode_record,
};
use handoff::backend::protocol::{self, StatePacket};
use handoff::backend::udp::{HumanForceSource, UdpBackend, UdpLinkConfig};
use handoff::safety::FaultReason;

/// What the fake sensor does besides streaming.
#[derive(Default)]
struct Script {
    /// Every this many records, also send a stale record (RDT sequence 5 behind) and a duplicate.
    reorder_every: u32,
    /// Status word to report from now on.
    status: AtomicU32,
}

/// A fake Net F/T: answers start/stop/bias requests; streams (a record per receive timeout, a few ms) a load of (1, −2, −18.5) N
/// and (0.1, 0.2, 0.3) N·m in counts (1,000,000 per unit) minus its bias.
struct FakeNetFt {
    address: SocketAddr,
    stop: Arc<AtomicBool>,
    bias_requests: Arc<AtomicU32>,
    thread: Option<thread::JoinHandle<()>>,
}

const LOAD: [f64; 6] = [1.0, -2.0, -18.5, 0.1, 0.2, 0.3];

impl FakeNetFt {
    fn start(script: Arc<Script>) -> Self {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket.set_read_timeout(Some(Duration::from_millis(1))).unwrap();
        let address = socket.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let bias_requests = Arc::new(AtomicU32::new(0));
        let thread = {
            let (stop, bias_requests) = (stop.clone(), bias_requests.clone());
            thread::spawn(move || {
                let mut client: Option<SocketAddr> = None;
                let mut bias = [0i32; 6];
                let (mut rdt, mut ft) = (1000u32, 0u32);
                let mut buf = [0u8; 64];
                let started = Instant::now();
                while !stop.load(Ordering::Acquire) && started.elapsed() < Duration::from_secs(10) {
                    if let Ok((len, from)) = socket.recv_from(&mut buf)
                        && let Some((command, _count)) = decode_request(&buf[..len])
                    {
                        match command {
                            c if c == RdtCommand::StartStreaming as u16 => client = Some(from),
                            c if c == RdtCommand::StopStreaming as u16 => client = None,
                            c if c == RdtCommand::Bias as u16 => {
                                bias = LOAD.map(|v| (v * 1e6) as i32);
                                bias_requests.fetch_add(1, Ordering::Release);
                            }
                            _ => {}
                        }
                    }
                    let Some(to) = client else { continue };
                    let counts: [i32; 6] = std::array::from_fn(|i| (LOAD[i] * 1e6) as i32 - bias[i]);
                    let record = RdtRecord {
                        rdt_sequence: rdt,
                        ft_sequence: ft,
                        status: script.status.load(Ordering::Acquire),
                        counts,
                    };
                    let _ = socket.send_to(&encode_record(&record), to);
                    if script.reorder_every > 0 && rdt % script.reorder_every == 0 {
                        let stale = RdtRecord {
                            rdt_sequence: rdt - 5,
                            counts: [999_000_000; 6],
                            ..record
                        };
                        let _ = socket.send_to(&encode_record(&stale), to);
                        let _ = socket.send_to(&encode_record(&record), to); // duplicate
                        let _ = socket.send_to(&[0u8; RDT_RECORD_LEN - 1], to); // truncated
                    }
                    rdt = rdt.wrapping_add(1);
                    ft = ft.wrapping_add(1);
                }
            })
        };
        Self {
            address,
            stop,
            bias_requests,
            thread: Some(thread),
        }
    }
}

impl Drop for FakeNetFt {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn local() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap()
}

fn config(sensor: SocketAddr) -> NetFtConfig {
    let mut config = NetFtConfig::new(sensor, local());
    config.max_age_s = 0.2; // Generous: the test machine is shared.
    config
}

/// Polls until `f` holds or two seconds pass.
fn poll_until(client: &mut NetFtClient, f: impl Fn(&NetFtClient) -> bool) -> bool {
    let started = Instant::now();
    while started.elapsed() < Duration::from_secs(2) {
        let _ = client.poll();
        if f(client) {
            return true;
        }
        thread::sleep(Duration::from_millis(2));
    }
    false
}

#[test]
fn the_fake_sensor_streams_and_the_client_scales_counts_to_si_units() {
    let sensor = FakeNetFt::start(Arc::new(Script::default()));
    let mut client = NetFtClient::connect(config(sensor.address)).unwrap();
    assert!(poll_until(&mut client, |c| c.stats().records_received > 100));
    let reading = client.poll().unwrap();
    assert!((reading.force_n - Axes::new(1.0, -2.0, -18.5)).norm() < 1e-6);
    assert!((reading.torque_nm - Axes::new(0.1, 0.2, 0.3)).norm() < 1e-6);
    println!("streaming: {:?}", client.stats());
}

#[test]
fn a_bias_request_tares_the_sensor() {
    let sensor = FakeNetFt::start(Arc::new(Script::default()));
    let mut client = NetFtClient::connect(config(sensor.address)).unwrap();
    assert!(poll_until(&mut client, |c| c.latest().is_some()));
    client.bias().unwrap();
    assert!(poll_until(&mut client, |c| c
        .latest()
        .is_some_and(|r| r.force_n.norm() < 1e-9)));
    assert_eq!(sensor.bias_requests.load(Ordering::Acquire), 1);
}

#[test]
fn out_of_order_duplicate_and_truncated_records_are_dropped_and_counted() {
    let sensor = FakeNetFt::start(Arc::new(Script {
        reorder_every: 10,
        ..Script::default()
    }));
    let mut client = NetFtClient::connect(config(sensor.address)).unwrap();
    assert!(poll_until(&mut client, |c| c.stats().records_out_of_order >= 40));
    let stats = client.stats();
    println!("reordering sensor: {stats:?}");
    // The stale records carry absurd counts: had one been taken, the force would show it.
    assert!(client.poll().unwrap().force_n.norm() < 100.0);
    assert!(stats.records_malformed >= stats.records_out_of_order / 2 - 1);
    assert!(stats.records_received > stats.records_out_of_order);
}

#[test]
fn a_non_zero_status_latches_a_fault_until_cleared() {
    let script = Arc::new(Script::default());
    let sensor = FakeNetFt::start(script.clone());
    let mut client = NetFtClient::connect(config(sensor.address)).unwrap();
    assert!(poll_until(&mut client, |c| c.latest().is_some()));
    client.poll().unwrap();
    script.status.store(0x8000_0001, Ordering::Release);
    thread::sleep(Duration::from_millis(20));
    let status_fault = FaultReason::ForceSensorStatus { status: 0x8000_0001 };
    assert_eq!(client.poll(), Err(status_fault));
    script.status.store(0, Ordering::Release);
    thread::sleep(Duration::from_millis(20));
    assert_eq!(client.poll(), Err(status_fault), "latched");
    client.clear_fault();
    assert!(client.poll().is_ok());
}

#[test]
fn a_silent_sensor_is_stale() {
    let silent = UdpSocket::bind("127.0.0.1:0").unwrap(); // Never answers.
    let mut cfg = config(silent.local_addr().unwrap());
    cfg.max_age_s = 0.05;
    let mut client = NetFtClient::connect(cfg).unwrap();
    thread::sleep(Duration::from_millis(80));
    assert!(matches!(client.poll(), Err(FaultReason::ForceSensorStale { .. })));
    // It did ask the sensor to stream: the request is the documented 8 bytes.
    let mut buf = [0u8; 16];
    silent.set_read_timeout(Some(Duration::from_secs(1))).unwrap();
    let (len, _) = silent.recv_from(&mut buf).unwrap();
    assert_eq!(&buf[..len], &netft::encode_request(RdtCommand::StartStreaming, 0));
}

/// The human force can come from a Net F/T instead of the state packet: the UDP backend reads
/// the sensor each sample, the GUI's bias handle tares it.
#[test]
fn the_udp_backend_takes_the_human_force_from_a_net_ft_when_configured() {
    let sensor = FakeNetFt::start(Arc::new(Script::default()));
    let machine = UdpSocket::bind("127.0.0.1:0").unwrap();
    let host = local();
    let mut link = UdpLinkConfig::new(machine.local_addr().unwrap(), host, 0.002);
    link.watchdog_samples = 500;
    link.human_force_source = HumanForceSource::NetFt(config(sensor.address));
    let mut backend = UdpBackend::connect(link).unwrap();
    let sequence = Mutex::new(0u32);
    let send_state = || {
        let mut seq = sequence.lock().unwrap();
        let packet = StatePacket {
            status: 0, // FORCE_VALID clear: the packet carries no force.
            sequence: *seq,
            force_n: Axes::new(99.0, 99.0, 99.0),
            ..StatePacket::default()
        };
        machine.send_to(&protocol::encode_state(&packet), host).unwrap();
        *seq += 1;
    };
    thread::sleep(Duration::from_millis(50)); // Let the records start.
    send_state();
    let m = backend.read().unwrap();
    assert!((m.human_force_n - Axes::new(1.0, -2.0, -18.5)).norm() < 1e-6);
    backend.force_bias_request().request();
    send_state();
    let _ = backend.read();
    thread::sleep(Duration::from_millis(50));
    send_state();
    let m = backend.read().unwrap();
    assert!(m.human_force_n.norm() < 1e-9, "{:?}", m.human_force_n);
}
