//! The plant's integration at the shipped step against a converged one. A recorded Exp2 run's
//! torques and hand forces are replayed open loop, without sensor noise, in 1 s segments
//! ([`identify::replay`]). That isolates the integrator's own error from the closed loop, where
//! the encoder's quantisation and stick-slip turn any sub-µm difference into a different run.
//! The figure is the sub-step's accuracy that README, Speed, compares other schemes with.
//!
//! Print the figures with `cargo test --test substep -- --nocapture`.

use handoff::axes::Axes;
use handoff::control::ControllerKind;
use handoff::experiments;
use handoff::identify::{self, Trace};
use handoff::params::Preset;
use handoff::sim::scenario::{RunSetup, Scenario};

/// RMS over the samples of the difference of two replays, per axis.
fn rms_difference(a: &[Axes], b: &[Axes]) -> Axes {
    let sum = a
        .iter()
        .zip(b)
        .fold(Axes::zeros(), |sum, (x, y)| sum + (x - y).map(|d| d * d));
    (sum / a.len() as f64).map(f64::sqrt)
}

#[test]
fn at_the_shipped_step_the_plant_replays_an_exp2_run_within_an_encoder_count_of_a_converged_step() {
    let setup = RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped("exp2.json").unwrap(),
    };
    let shipped = setup.scenario.plant;
    let count_m = std::f64::consts::TAU * shipped.pulley_radius_m.z / shipped.encoder_counts_per_rev;
    let record = experiments::run(&setup, ControllerKind::Vac).unwrap().record;
    let trace = Trace::from_record(&record);
    let mut converged = shipped;
    converged.substep_s = 2.5e-5;
    let error = rms_difference(
        &identify::replay(&shipped, &trace, 1.0),
        &identify::replay(&converged, &trace, 1.0),
    );
    println!(
        "replay at {} s against {} s: RMS {:.4} / {:.4} / {:.4} µm (an encoder count is {:.3} µm)",
        shipped.substep_s,
        converged.substep_s,
        error.x * 1e6,
        error.y * 1e6,
        error.z * 1e6,
        count_m * 1e6
    );
    assert!(error.max() < count_m, "{error:?} m");
}
