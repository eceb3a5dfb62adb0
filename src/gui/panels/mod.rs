//! The panels of the window, one file each. Every panel draws from what it is given and returns
//! [`Action`](commands::Action)s; only [`HandoffApp::apply`](super::app::HandoffApp::apply)
//! changes the app.
//!
//! - [`commands`]: what the panels ask of the app ([`commands::Action`]), below the app.
//! - [`settings`]: what of the panels survives a restart.
//! - [`toolbar`]: the top bar (presets, backend, pace, reset, emergency stop, the link's form).
//! - [`status_bar`]: the control thread's timing, the frame rate, the latest message.
//! - [`mode_switch`]: the switch button, the mode and Φ, the readiness light.
//! - [`fault_banner`]: the red box of a fault stop.
//! - [`events`]: the run's event log.
//! - [`demo`]: the demo scenarios and the compare checkboxes.
//! - [`compare`]: compare mode's runs (a controller and its parameter set each).
//! - [`export`]: CSV and PNG export.
//! - [`plots`]: the stacked time plots, cursors and scrubbing.
//! - [`tuning`]: the gain editor (sliders, typed values, undo).
//! - [`hand_view`]: the top and side views of the tool, the hand and the platform.
//! - [`metrics_panel`]: the run's transition metrics and verdict.
//! - [`link`]: the form and health of the UDP link.
//! - [`fit`]: the Identify and Suggest gains windows, their computations on worker threads.

pub mod commands;
pub mod compare;
pub mod demo;
pub mod events;
pub mod export;
pub mod fault_banner;
pub mod fit;
pub mod hand_view;
pub mod link;
pub mod metrics_panel;
pub mod mode_switch;
pub mod plots;
pub mod settings;
pub mod status_bar;
pub mod toolbar;
pub mod tuning;
