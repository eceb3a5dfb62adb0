//! Fault stops: why the loop stopped driving the machine.
//!
//! A fault latches: the command goes to the safe state, the controller holds, and only an explicit
//! reset clears it.

/// Why a fault stop happened. `Copy` so that a [`crate::control_loop::Sample`] stays plain data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultReason {
    /// The operator pressed the emergency stop.
    EmergencyStop,
    /// The backend could not deliver a sample (link loss, watchdog, sensor).
    Backend,
    /// A measurement was not finite.
    NonFiniteMeasurement,
}

impl std::fmt::Display for FaultReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FaultReason::EmergencyStop => f.write_str("emergency stop"),
            FaultReason::Backend => f.write_str("backend fault"),
            FaultReason::NonFiniteMeasurement => f.write_str("a measurement is NaN or infinite"),
        }
    }
}

/// A latched fault.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fault {
    pub time_s: f64,
    pub reason: FaultReason,
}
