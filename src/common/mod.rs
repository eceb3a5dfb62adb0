//! The ground floor: what every other room shares and that knows nothing of control or physics.
//!
//! - [`axes`]: the X, Y, Z per-axis vector and its helpers.
//! - [`signals`]: the plain data that crosses the loop (measurement, command, hand input, truth).
//! - [`spec`]: the parameter spec table (path, symbol, unit, domain) behind every validation.
//! - [`files`]: guarded reading of inputs, versioned JSON and atomic writing of outputs.
//! - [`fixed_text`]: a fixed-size text that keeps `Copy` data free of allocation.
//! - [`cpu_time`]: the thread's and the process's CPU time, for speed figures.
//! - [`per_cpu`]: the hot path built for the baseline CPU and for AVX2, chosen at run time.

pub mod axes;
pub mod cpu_time;
pub mod files;
pub mod fixed_text;
pub mod low_pass;
pub mod per_cpu;
pub mod signals;
pub mod spec;
