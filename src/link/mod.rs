//! The link to a machine outside this process: the UDP protocol and its backend, the Net F/T
//! sensor, packet authentication, and the stand-in machine side (`handoff gantry-sim`) that puts
//! the simulated gantry behind the same protocol.
//!
//! - [`protocol`]: the state and command packets, byte by byte (docs/protocol.md).
//! - [`udp`]: the [`Backend`](crate::host::backend::Backend) over UDP, with its watchdog.
//! - [`auth`]: the pre-shared key and the packet tag.
//! - [`netft`]: the ATI Net F/T client (RDT over UDP, calibration over HTTP).
//! - [`readable`]: waiting for a socket by a precise deadline.
//! - [`stand_in`]: the machine side of the link with the simulated gantry behind it.
//! - [`tuner_protocol`]: the tuner mode's packets (requests, telemetry, status).
//! - [`tuner_machine`]: the stand-in machine running the controller itself (tuner mode).
//! - [`tuner_client`]: the desktop's end of the tuner mode.
//! - [`tick_timer`]: the machine's period errors and late control steps.

pub mod auth;
pub mod netft;
pub mod protocol;
pub mod readable;
pub mod stand_in;
pub mod tick_timer;
pub mod tuner_client;
pub mod tuner_machine;
pub mod tuner_protocol;
pub mod udp;
