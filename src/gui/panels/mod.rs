//! The panels of the window, one file each. Every panel draws from what it is given and returns
//! [`Action`](super::commands::Action)s; only [`HandoffApp::apply`](super::app::HandoffApp::apply)
//! changes the app.
//!
//! - [`toolbar`]: the top bar (presets, backend, pace, reset, emergency stop, the link's form).
//! - [`status_bar`]: the control thread's timing, the frame rate, the latest message.
//! - [`mode_switch`]: the switch button, the mode and Φ, the readiness light.
//! - [`fault_banner`]: the red box of a fault stop.
//! - [`events`]: the run's event log.
//! - [`demo`]: the demo scenarios and compare mode.
//! - [`export`]: CSV and PNG export.

pub mod demo;
pub mod events;
pub mod export;
pub mod fault_banner;
pub mod mode_switch;
pub mod status_bar;
pub mod toolbar;
