//! The host side of one control tick, whatever the machine: the [`backend::Backend`] trait that
//! the simulated gantry and the link implement, the safety limits, and the read → update → write
//! [`control_loop`] over any backend.
//!
//! - [`backend`]: the machine behind the loop (trait, faults, link health).
//! - [`safety`]: the limits every command is checked against, and the fault reasons.
//! - [`control_loop`]: one tick: read the backend, step the controller, check, write.
//! - [`target`]: the loop as a machine's target runs it, with its own I/O (the C API's core).

pub mod backend;
pub mod control_loop;
pub mod safety;
pub mod target;
