//! Evaluation: repeatable runs and what they say.
//!
//! - [`experiments`]: a scenario run to its end, in process, with its summary; Table I.
//! - [`metrics`]: the transition's figures (force drop, overshoot, settling, swings).
//! - [`verdict`]: whether a run stayed stable, and why not.
//! - [`population`]: runs over an operator population, and the spread of their metrics.
//! - [`shared_approach`]: many runs on all cores, those that differ only in the platform's
//!   contact law simulating their approach once.
//! - [`release_bound`]: the part of a handover's drop the gantry's latency makes unavoidable.
//! - [`record`]: the per-sample record and its CSV.
//! - [`history`]: a session's samples, columnar, for plots and scrubbing.
//! - [`ablation`]: the extended preset with each extension off in turn.
//! - [`delay_tolerance`]: the link delay the running gains tolerate, found by simulation.
//! - [`link_run`]: a scenario's controller side run over the UDP link.
//! - [`attach_run`]: a scenario run with the controller on the machine, judged from its telemetry.

pub mod ablation;
pub mod attach_run;
pub mod delay_tolerance;
pub mod experiments;
pub mod history;
pub mod link_run;
pub mod metrics;
pub mod population;
pub mod record;
pub mod release_bound;
pub mod shared_approach;
pub mod verdict;
