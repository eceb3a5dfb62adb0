//! Speed of the real-time path: one controller step, one full simulated sample (controller plus
//! plant sub-steps and the scripted operator), the metrics and verdict of a recorded run, and a
//! whole Exp3 run against real time.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use handoff::control::{Controller, ControllerKind, Mode};
use handoff::eval::experiments::{self, RunSummarizer};
use handoff::host::backend::Backend;
use handoff::host::control_loop::ControlLoop;
use handoff::params::Preset;
use handoff::sim::gantry::SimulatedGantry;
use handoff::sim::plant::Integrator;
use handoff::sim::scenario::{RunSetup, Scenario};

fn controller_step(c: &mut Criterion) {
    let params = Preset::paper().controller;
    let scenario = Scenario::shipped("exp2.json").unwrap();
    for kind in ControllerKind::ALL {
        let mut gantry = SimulatedGantry::from_scenario(&scenario, params.sample_time_s);
        let mut controller = Controller::new(kind);
        let measurement = gantry.read().unwrap();
        controller.step(&params, &measurement, Mode::Augmentation);
        c.bench_function(&format!("controller step ({kind})"), |b| {
            b.iter(|| controller.step(black_box(&params), black_box(&measurement), Mode::Autonomous))
        });
    }
}

fn full_sample(c: &mut Criterion) {
    let params = Preset::paper().controller;
    let scenario = Scenario::shipped("exp2.json").unwrap();
    let gantry = SimulatedGantry::from_scenario(&scenario, params.sample_time_s);
    let mut control = ControlLoop::new(Box::new(gantry), ControllerKind::Proposed, params);
    c.bench_function("full sample (controller + the shipped plant's 6 sub-steps)", |b| {
        b.iter(|| control.step().unwrap())
    });
}

/// The metrics and the verdict of a whole Exp3 run (21 500 samples) from its recorded samples:
/// what every run pays besides the controller and the plant.
fn run_metrics(c: &mut Criterion) {
    let setup = RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped("exp3.json").unwrap(),
    };
    let recorded = experiments::run(&setup, ControllerKind::Proposed)
        .unwrap()
        .record
        .samples;
    c.bench_function("metrics and verdict of an exp3 run", |b| {
        b.iter(|| {
            let mut summarizer = RunSummarizer::new(&setup, ControllerKind::Proposed);
            for sample in black_box(&recorded) {
                summarizer.push(sample);
            }
            summarizer.finish(0.0, None)
        })
    });
}

fn exp3_run(c: &mut Criterion) {
    let setup = RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped("exp3.json").unwrap(),
    };
    let mut group = c.benchmark_group("whole run");
    group.sample_size(10).measurement_time(Duration::from_secs(8));
    group.bench_function("exp3 (43 s simulated)", |b| {
        b.iter(|| experiments::run(&setup, ControllerKind::Proposed).unwrap())
    });
    // The plant shipped before 2026-12-20, semi-implicit Euler at 20 sub-steps a sample, for the
    // ratio against the shipped velocity Verlet at 6 (tests/substep.rs).
    let mut euler = setup.clone();
    euler.scenario.plant.integrator = Integrator::SemiImplicitEuler;
    euler.scenario.plant.substep_s = 1e-4;
    group.bench_function(
        "exp3 (43 s simulated), the former plant: semi-implicit Euler at 20 sub-steps",
        |b| b.iter(|| experiments::run(&euler, ControllerKind::Proposed).unwrap()),
    );
    group.finish();
}

criterion_group!(benches, controller_step, full_sample, run_metrics, exp3_run);
criterion_main!(benches);
