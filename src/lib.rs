//! # Handoff
//!
//! The unified admittance/impedance controller of *A Control Scheme for Smooth Transition in
//! Physical Human-Robot-Environment between two Modes: Augmentation and Autonomous*, a simulated
//! 3-axis gantry to run it on, and the pieces its hosts (GUI, CLI, hardware link) share.
//!
//! ## Map
//! - [`control`]: the paper's equations, one file per idea, and the baselines.
//! - [`params`], [`spec`]: typed parameter sets with units in their names, their domains, presets.
//! - [`backend`]: the trait of the machine behind the loop, the UDP link to a real gantry and the
//!   Net F/T sensor; it knows nothing of what drives it.
//! - [`sim`]: the simulated gantry, the scripted human, scenarios, the in-process backend and the
//!   link's stand-in machine side.
//! - [`control_loop`]: one read → update → write tick over any backend; [`link_run`] runs a
//!   scenario's controller side over the UDP link; [`runtime`]: the control thread.
//! - [`experiments`], [`metrics`], [`verdict`], [`record`]: repeatable runs, what they measure and
//!   whether they stayed stable.
//! - [`files`]: guarded reading of inputs, versioned JSON and atomic writing of outputs;
//!   [`cpu_time`]: the thread's and the process's CPU time, for speed figures.
//! - [`identify`], [`tune`]: fit the simulated plant to a recorded trace; search gains robust
//!   over a grid.
//!
//! Every module depends only on modules below it in this list's sense; `tests/architecture.rs`
//! checks that no two sibling modules depend on each other at any level.
//!
//! ## Conventions
//! SI units throughout; every per-axis vector is X, Y, Z in the base frame, Z up, the platform
//! below the tool. Every force is the force acting ON the robot's end effector: while the
//! operator presses down, F_h,z < 0 and the contact force F_en,z > 0. Joint quantities are at the
//! motor shaft (rad, N·m); x = J q with J the pulley radius.

pub mod ablation;
pub mod axes;
pub mod backend;
pub mod control;
pub mod control_loop;
pub mod cpu_time;
pub mod experiments;
pub mod files;
pub mod fixed_text;
pub mod history;
pub mod identify;
pub mod link_run;
pub mod metrics;
pub mod params;
pub mod record;
pub mod runtime;
pub mod safety;
pub mod signals;
pub mod sim;
pub mod spec;
pub mod tune;
pub mod verdict;
