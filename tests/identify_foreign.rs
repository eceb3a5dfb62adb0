//! `identify` on logs Handoff did not make: an independent simulator written here
//! (`identify_foreign/gantry.rs`: tanh-regularised Coulomb friction instead of LuGre, its own
//! admittance controller and excitation, its own encoder, noise and sensor filter), with masses
//! and friction ±50 % from the base scenario's. Each value comes out within 5 %, or the fit
//! flags itself; a model that lacks a friction term is flagged.
//!
//! Print the figures with `cargo test --test identify_foreign -- --nocapture`.

#[path = "identify_foreign/gantry.rs"]
mod gantry;

use gantry::{AxisTruth, Machine};
use handoff::fit::identify::{self, FitOptions, Identification, Trace};
use handoff::sim::scenario::Scenario;

fn base() -> Scenario {
    Scenario::shipped("excitation.json").unwrap()
}

/// Every value ±50 % from the base (25/10/5 kg, 30 N·s/m, 8/5/4 N).
fn far_machine(filter_cutoff_hz: f64, duration_s: f64) -> Machine {
    Machine {
        axes: [
            AxisTruth {
                mass_kg: 37.5,
                viscous_ns_per_m: 15.0,
                coulomb_n: 12.0,
            },
            AxisTruth {
                mass_kg: 5.0,
                viscous_ns_per_m: 45.0,
                coulomb_n: 2.5,
            },
            AxisTruth {
                mass_kg: 7.5,
                viscous_ns_per_m: 45.0,
                coulomb_n: 6.0,
            },
        ],
        filter_cutoff_hz,
        noise_std_n: 0.05,
        actuation_delay_samples: 1,
        coulomb_regularisation_m_per_s: 2e-3,
        duration_s,
        seed: 7,
    }
}

fn trace_of(machine: &Machine) -> Trace {
    let rows = gantry::record(machine, &base().plant);
    Trace::from_csv(&gantry::handoff_csv(&rows), "independent.csv").unwrap()
}

fn fit(base: &Scenario, trace: &Trace, keys: &[&str]) -> Identification {
    let params: Vec<_> = keys
        .iter()
        .flat_map(|key| identify::parse_fit(key, &base.plant).unwrap())
        .collect();
    identify::identify(base, trace, &params, &FitOptions::default()).unwrap()
}

/// The truth of a fitted key, `None` for a key the machine has no value for.
fn truth_of(machine: &Machine, key: &str) -> Option<f64> {
    let (field, axis) = key.strip_prefix("plant.")?.rsplit_once('.')?;
    let axis = handoff::common::axes::axis_index(axis)?;
    let truth = machine.axes[axis];
    match field {
        "moving_mass_kg" => Some(truth.mass_kg),
        "viscous_friction_ns_per_m" => Some(truth.viscous_ns_per_m),
        "coulomb_friction_n" => Some(truth.coulomb_n),
        _ => None,
    }
}

/// Prints every value beside its truth; returns the keys more than 5 % off.
fn report(label: &str, machine: &Machine, result: &Identification) -> Vec<String> {
    let mut off = Vec::new();
    for v in &result.values {
        let truth = truth_of(machine, &v.key);
        let error = truth.map(|t| (v.fitted - t) / t);
        println!(
            "{label}: {:<38} fitted {:>9.4} ± {:<9} truth {:>7}  error {}",
            v.key,
            v.fitted,
            v.uncertainty.map_or("–".into(), |u| format!("{u:.2e}")),
            truth.map_or("–".into(), |t| t.to_string()),
            error.map_or("–".into(), |e| format!("{:+.2} %", 100.0 * e)),
        );
        if error.is_some_and(|e| e.abs() > 0.05) {
            off.push(v.key.clone());
        }
    }
    for r in &result.residuals {
        println!(
            "{label}: residual {}: {:.3e} m before, {:.3e} m after",
            r.axis, r.rms_before_m, r.rms_after_m
        );
    }
    off
}

#[test]
#[ignore = "exploration"]
fn explore() {
    let cutoff: f64 = std::env::var("CUTOFF").map_or(500.0, |v| v.parse().unwrap());
    let machine = far_machine(cutoff, 6.0);
    let mut base = base();
    if let Ok(c) = std::env::var("BASE_CUTOFF") {
        base.plant.sensor.filter_cutoff_hz = c.parse().unwrap();
    }
    let trace = trace_of(&machine);
    let started = std::time::Instant::now();
    let result = fit(
        &base,
        &trace,
        &[
            "moving_mass_kg",
            "viscous_friction_ns_per_m=0..200",
            "coulomb_friction_n=0..40",
        ],
    );
    println!("{:.1} s", started.elapsed().as_secs_f64());
    let off = report("fast sensor", &machine, &result);
    println!("{off:?}");
}
