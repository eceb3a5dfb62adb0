//! What the real-time link tests share (`tests/udp_link.rs`, `tests/tuner.rs`).

use std::net::{SocketAddr, UdpSocket};

use handoff::params::Preset;
use handoff::sim::scenario::{RunSetup, Scenario};

/// The real-time tests run one at a time: on a 2-core machine, several stand-ins and hosts at once
/// make commands miss their sample, which is a real effect of a loaded host but not what these
/// tests measure.
static REAL_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

pub fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A loopback address with a port that was free a moment ago.
pub fn free_address() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap()
}

/// Exp2 with the paper's preset.
pub fn exp2() -> RunSetup {
    RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped("exp2.json").unwrap(),
    }
}
