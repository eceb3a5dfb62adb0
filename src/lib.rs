//! # Handoff
//!
//! The unified admittance/impedance controller of *A Control Scheme for Smooth Transition in
//! Physical Human-Robot-Environment between two Modes: Augmentation and Autonomous*, a simulated
//! 3-axis gantry to run it on, and the pieces its hosts (GUI, CLI, hardware link) share.
//!
//! ## Map
//! - [`control`]: the paper's equations, one file per idea, and the baselines.
//! - [`params`], [`spec`]: typed parameter sets with units in their names, their domains, presets.
//! - [`plant`], [`operator`]: the simulated gantry and the scripted human.
//! - [`backend`]: the machine behind the loop (simulation, or a real gantry over a link).
//! - [`control_loop`]: one read → update → write tick over any backend; [`link_run`] runs a
//!   scenario's controller side over the UDP link.
//! - [`scenario`], [`experiments`], [`metrics`], [`verdict`], [`record`]: repeatable runs, what they
//!   measure and whether they stayed stable.
//! - [`files`]: guarded reading of inputs and atomic writing of outputs.
//! - [`identify`], [`tune`]: fit the simulated plant to a recorded trace; search gains robust
//!   over a grid.
//!
//! ## Conventions
//! SI units throughout; every per-axis vector is X, Y, Z in the base frame, Z up, the platform
//! below the tool. Every force is the force acting ON the robot's end effector: while the
//! operator presses down, F_h,z < 0 and the contact force F_en,z > 0. Joint quantities are at the
//! motor shaft (rad, N·m); x = J q with J the pulley radius.

pub mod axes;
pub mod backend;
pub mod control;
pub mod control_loop;
pub mod experiments;
pub mod files;
pub mod fixed_text;
pub mod identify;
pub mod link_run;
pub mod metrics;
pub mod operator;
pub mod params;
pub mod plant;
pub mod record;
pub mod runtime;
pub mod safety;
pub mod scenario;
pub mod signals;
pub mod spec;
pub mod tune;
pub mod verdict;
