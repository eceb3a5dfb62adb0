//! The control thread as a host sees it, and the headless jitter measurement.
//!
//! `cargo test --release --test runtime -- --ignored --nocapture` runs the real-time loop for
//! 60 s (set `HANDOFF_JITTER_S` for another length) and prints the period error and missed steps.

use std::time::{Duration, Instant};

use handoff::axes::Axes;
use handoff::backend::sim::{Operator, SimulatedGantry};
use handoff::control::ControllerKind;
use handoff::params::ControllerParams;
use handoff::plant::{HandInput, PlantParams};
use handoff::runtime::{Command, Pace, PacingConfig, Rig, Runtime};

fn rig() -> Rig {
    let params = ControllerParams::paper();
    let gantry = SimulatedGantry::new(
        PlantParams::default(),
        Axes::new(0.4, 0.3, 0.12),
        1,
        Operator::Interactive(HandInput::RELEASED),
        params.sample_time_s,
    );
    Rig::simulated(gantry, ControllerKind::Proposed, params)
}

#[test]
fn a_reader_that_stalls_never_stalls_the_loop() {
    let mut runtime = Runtime::spawn(rig(), Pace::RealTime { speed: 4.0 }, PacingConfig::default()).unwrap();
    // The host reads nothing for 300 ms (a stalled frame); the loop keeps its pace regardless.
    std::thread::sleep(Duration::from_millis(300));
    let mut ticks = 0;
    runtime.drain_ticks(|_| ticks += 1);
    // 4x real time: 2000 samples per second of wall time; allow a wide margin for a loaded machine.
    assert!(ticks > 100, "only {ticks} samples were produced while the host stalled");
}

#[test]
#[ignore = "a 60 s wall-clock measurement; run with --ignored --nocapture"]
fn measure_control_period_jitter() {
    let seconds: f64 = std::env::var("HANDOFF_JITTER_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60.0);
    let mut runtime = Runtime::spawn(rig(), Pace::REAL_TIME, PacingConfig::default()).unwrap();
    std::thread::sleep(Duration::from_secs(1));
    runtime.send(Command::ResetTimingStats).unwrap();
    let started = Instant::now();
    let mut samples = 0usize;
    while started.elapsed().as_secs_f64() < seconds {
        // A host that reads like a 60 fps GUI.
        std::thread::sleep(Duration::from_millis(16));
        samples += runtime.drain_ticks(|_| {});
    }
    std::thread::sleep(Duration::from_millis(100));
    let status = *runtime.status();
    let t = status.timing;
    println!(
        "control period error over {:.1} s ({} periods): p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms; missed steps {}, overruns {}, max cycle {:.3} ms; SCHED_FIFO {}; samples read {samples}, dropped {}",
        t.wall_s,
        t.periods,
        t.period_error_p50_s * 1e3,
        t.period_error_p99_s * 1e3,
        t.period_error_max_s * 1e3,
        t.missed_steps,
        t.overruns,
        t.max_cycle_s * 1e3,
        status.realtime_priority,
        status.dropped_ticks
    );
}
