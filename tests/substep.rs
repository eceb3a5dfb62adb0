//! The plant's integration against a converged one. A recorded run's torques and hand forces are
//! replayed open loop, without sensor noise, in 1 s segments ([`identify::replay`]). That isolates
//! the integrator's own error from the closed loop, where the encoder's quantisation and stick-slip
//! turn any sub-µm difference into a different run.
//!
//! Print the figures with `cargo test --test substep -- --nocapture`; the table over five runs of
//! docs/performance.md, is `cargo test --release --test substep -- --ignored --nocapture`.

use handoff::common::axes::Axes;
use handoff::control::ControllerKind;
use handoff::eval::experiments;
use handoff::fit::identify::{self, Trace};
use handoff::params::Preset;
use handoff::sim::plant::{Integrator, PlantParams};
use handoff::sim::scenario::{RunSetup, Scenario};

/// RMS over the samples of the difference of two replays, per axis.
fn rms_difference(a: &[Axes], b: &[Axes]) -> Axes {
    let sum = a
        .iter()
        .zip(b)
        .fold(Axes::zeros(), |sum, (x, y)| sum + (x - y).map(|d| d * d));
    (sum / a.len() as f64).map(f64::sqrt)
}

fn setup(file: &str) -> RunSetup {
    RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped(file).unwrap(),
    }
}

/// The replay error of `plant` against the same plant at `converged_step_s`, semi-implicit Euler.
fn replay_error(trace: &Trace, plant: &PlantParams, converged_step_s: f64) -> Axes {
    let mut converged = *plant;
    converged.substep_s = converged_step_s;
    converged.integrator = Integrator::SemiImplicitEuler;
    rms_difference(
        &identify::replay(plant, trace, 1.0),
        &identify::replay(&converged, trace, 1.0),
    )
}

fn encoder_count_m(plant: &PlantParams) -> f64 {
    std::f64::consts::TAU * plant.pulley_radius_m.z / plant.encoder_counts_per_rev
}

fn exp2_vac_trace() -> (Trace, PlantParams) {
    let setup = setup("exp2.json");
    let record = experiments::run(&setup, ControllerKind::Vac).unwrap().record;
    (Trace::from_record(&record), setup.scenario.plant)
}

#[test]
fn at_the_shipped_step_the_plant_replays_an_exp2_run_within_an_encoder_count_of_a_converged_step() {
    let (trace, shipped) = exp2_vac_trace();
    let error = replay_error(&trace, &shipped, 2.5e-5);
    let count_m = encoder_count_m(&shipped);
    println!(
        "{:?} at {} s against semi-implicit Euler at 2.5e-5 s: RMS {:.4} / {:.4} / {:.4} µm (an encoder count is {:.3} µm)",
        shipped.integrator,
        shipped.substep_s,
        error.x * 1e6,
        error.y * 1e6,
        error.z * 1e6,
        count_m * 1e6
    );
    assert!(error.max() < count_m, "{error:?} m");
}

/// The shipped plant, velocity Verlet at 6 sub-steps a sample, replays closer to the converged run
/// than the former default, semi-implicit Euler at 20, on every axis (docs/performance.md: 0.14
/// against 0.51 µm in Z on an Exp2 run).
#[test]
fn the_shipped_velocity_verlet_at_six_sub_steps_replays_closer_than_semi_implicit_euler_at_twenty() {
    let (trace, shipped) = exp2_vac_trace();
    assert_eq!(shipped.integrator, Integrator::VelocityVerlet);
    assert_eq!((0.002 / shipped.substep_s).ceil(), 6.0, "6 sub-steps a 2 ms sample");
    let euler = PlantParams {
        integrator: Integrator::SemiImplicitEuler,
        substep_s: 1e-4,
        ..shipped
    };
    let verlet_error = replay_error(&trace, &shipped, 2.5e-5);
    let euler_error = replay_error(&trace, &euler, 2.5e-5);
    let show = |e: &Axes| format!("{:.4} / {:.4} / {:.4} µm", e.x * 1e6, e.y * 1e6, e.z * 1e6);
    println!(
        "against semi-implicit Euler at 2.5e-5 s: velocity Verlet at {} s RMS {}, semi-implicit Euler at 1e-4 s RMS {}",
        shipped.substep_s,
        show(&verlet_error),
        show(&euler_error)
    );
    for axis in 0..3 {
        assert!(
            verlet_error[axis] <= euler_error[axis],
            "{verlet_error:?} against {euler_error:?} m"
        );
    }
    assert!(
        verlet_error.max() < 0.5 * encoder_count_m(&shipped),
        "{verlet_error:?} m"
    );
}

/// Five runs recorded at a fine step (25 µs), each replayed with both integrators at several
/// steps against semi-implicit Euler at 12.5 µs.
#[test]
#[ignore = "a minute in release; run with --release -- --ignored --nocapture"]
fn the_replay_error_of_five_runs_with_both_integrators() {
    println!("| run | integrator | plant.substep_s (sub-steps) | RMS X / Y / Z [µm] |");
    println!("|---|---|---|---|");
    for (file, kind) in [
        ("exp1.json", ControllerKind::Proposed),
        ("exp2.json", ControllerKind::Proposed),
        ("exp2.json", ControllerKind::Vac),
        ("exp3.json", ControllerKind::Proposed),
        ("exp3.json", ControllerKind::Vac),
    ] {
        let mut setup = setup(file);
        setup.scenario.plant.substep_s = 2.5e-5;
        let trace = Trace::from_record(&experiments::run(&setup, kind).unwrap().record);
        for (integrator, step_s) in [
            (Integrator::SemiImplicitEuler, 1e-4),
            (Integrator::SemiImplicitEuler, 3.4e-4),
            (Integrator::VelocityVerlet, 2.5e-4),
            (Integrator::VelocityVerlet, 3.4e-4),
            (Integrator::VelocityVerlet, 4.1e-4),
            (Integrator::VelocityVerlet, 5e-4),
            (Integrator::VelocityVerlet, 6.67e-4),
        ] {
            let plant = PlantParams {
                integrator,
                substep_s: step_s,
                ..setup.scenario.plant
            };
            let e = replay_error(&trace, &plant, 1.25e-5);
            let substeps = (setup.preset.controller.sample_time_s / step_s).ceil();
            println!(
                "| {} {kind} | {integrator:?} | {step_s} ({substeps}) | {:.4} / {:.4} / {:.4} |",
                file.trim_end_matches(".json"),
                e.x * 1e6,
                e.y * 1e6,
                e.z * 1e6
            );
        }
    }
}
