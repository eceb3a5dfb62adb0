//! The safety limits and the fault latch of the control loop, on the in-process simulated gantry
//! (which meets the same limits as a real machine, since they live in the loop).

use handoff::axes::Axes;
use handoff::backend::sim::SimulatedGantry;
use handoff::control::{ControllerKind, Mode};
use handoff::control_loop::{ControlLoop, LoopEventKind};
use handoff::experiments;
use handoff::params::Preset;
use handoff::safety::{FaultReason, SafetyLimits};
use handoff::scenario::{RunSetup, Scenario};

fn setup(file: &str) -> RunSetup {
    RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped(file).unwrap(),
    }
}

/// The default limits leave the paper's runs alone, with margin: report the peaks next to them.
#[test]
fn shipped_scenarios_run_without_a_fault_under_the_default_limits() {
    let limits = SafetyLimits::default();
    for file in ["exp1.json", "exp2.json", "exp3.json"] {
        for kind in ControllerKind::ALL {
            let outcome = experiments::run(&setup(file), kind).unwrap();
            let faults: Vec<_> = outcome.record.samples.iter().filter_map(|s| s.fault).take(1).collect();
            assert!(faults.is_empty(), "{file} {kind}: {:?}", faults);
            let peak = |f: &dyn Fn(&handoff::control_loop::Sample) -> f64| {
                outcome.record.samples.iter().map(f).fold(0.0, f64::max)
            };
            let torque = peak(&|s| s.controller.torque_nm.abs().max());
            let contact = peak(&|s| s.controller.environment_force_n.norm());
            let hand = peak(&|s| s.measurement.human_force_n.norm());
            let speed = peak(&|s| s.measurement.joint_velocity_rad_per_s.abs().max());
            println!(
                "{file} {kind}: peak |tau| {torque:.3} N·m (limit {:.1}), |F_en| {contact:.1} N, |F_h| {hand:.1} N \
                 (limits {:.0} N), |qdot| {speed:.2} rad/s (limit {:.1})",
                limits.max_command_torque_nm.min(),
                limits.max_contact_force_n,
                limits.max_joint_velocity_rad_per_s.min()
            );
            if kind == ControllerKind::Proposed {
                assert!(outcome.summary.stable, "{file}");
            }
        }
    }
}
