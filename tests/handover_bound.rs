//! The extended scheme's handover over the operator population: the force drop and overshoot
//! stay within 1 N on both measures, except where the gantry's sensing-to-acting latency forbids
//! it, and there within the drop that latency makes unavoidable (D_lat,
//! `handoff::eval::release_bound`; docs/operators.md derives it and shows the figure).

use rayon::prelude::*;

use handoff::control::ControllerKind;
use handoff::eval::population::{self, OperatorRow};
use handoff::params::Preset;
use handoff::sim::population::OperatorPopulation;
use handoff::sim::scenario::{RunSetup, Scenario};

/// The handover target of the extended scheme, N.
const TARGET_N: f64 = 1.0;

/// Platform stiffnesses the target is claimed for, N/m (the 1e4–5e5 range).
const PLATFORM_STIFFNESS_N_PER_M: [&str; 3] = ["1e4", "5e4", "5e5"];

fn exp2_extended(friction_free_z: bool, stiffness: &str) -> RunSetup {
    let mut setup = RunSetup {
        scenario: Scenario::shipped("exp2.json").unwrap(),
        preset: Preset::extended(),
    };
    let stiffness = format!("plant.platform.stiffness_n_per_m={stiffness}");
    let mut assignments = vec![stiffness.as_str()];
    if friction_free_z {
        assignments.extend(["plant.coulomb_friction_n.z=0.5", "plant.static_friction_n.z=0.5"]);
    }
    setup.set_all(assignments.into_iter().map(|a| ("--set", a))).unwrap();
    setup
}

/// The four figures of a row that the target is about, with their names.
fn figures(row: &OperatorRow) -> [(&'static str, f64); 4] {
    let truth = row.metrics.as_ref().expect("a switch to AutM on the truth");
    let estimate = row
        .metrics_estimated
        .as_ref()
        .expect("a switch to AutM on the estimate");
    [
        ("drop (truth)", truth.force_drop_n.unwrap()),
        ("drop (estimate)", estimate.force_drop_n.unwrap()),
        ("overshoot (truth)", truth.force_overshoot_n.unwrap()),
        ("overshoot (estimate)", estimate.force_overshoot_n.unwrap()),
    ]
}

/// Checks every operator of `seed` (first `samples`) on both gantries and every stiffness;
/// returns (operators × points, of which the latency allowed the 1 N target, of which over 1 N).
fn check_population(seed: u64, samples: usize) -> (usize, usize, usize) {
    let operators = OperatorPopulation::default_population().operators(seed, 0..samples);
    let points: Vec<(bool, &str)> = [false, true]
        .into_iter()
        .flat_map(|free| PLATFORM_STIFFNESS_N_PER_M.map(|k| (free, k)))
        .collect();
    let rows: Vec<(bool, &str, OperatorRow)> = points
        .par_iter()
        .flat_map_iter(|&(free, k)| {
            let setup = exp2_extended(free, k);
            population::run_population(&setup, ControllerKind::Proposed, &operators)
                .unwrap()
                .into_iter()
                .map(move |row| (free, k, row))
        })
        .collect();
    let (mut within_latency, mut over_target) = (0, 0);
    for (free, k, row) in &rows {
        let case = format!(
            "operator #{} of seed {seed} ({:?}), Z {}, platform {k} N/m",
            row.operator.index,
            row.operator,
            if *free { "friction-free" } else { "as shipped" }
        );
        assert!(row.verdict.stable, "{case}: not stable: {:?}", row.verdict.reasons);
        let unavoidable_n = row.unavoidable_release_drop_n.expect("the truth gives D_lat");
        let envelope_n = TARGET_N.max(unavoidable_n);
        for (name, value) in figures(row) {
            assert!(
                value <= envelope_n,
                "{case}: {name} {value:.2} N above max(1 N, D_lat = {unavoidable_n:.2} N)"
            );
        }
        if unavoidable_n <= TARGET_N {
            within_latency += 1;
        }
        if figures(row).iter().any(|(_, v)| *v > TARGET_N) {
            over_target += 1;
        }
    }
    (rows.len(), within_latency, over_target)
}

#[test]
fn the_extended_handover_stays_within_1_n_or_within_what_the_latency_makes_unavoidable() {
    // The first 16 operators of the shipped population's seed 1 (the population of Table I).
    let (runs, latency_allows_target, over_target) = check_population(1, 16);
    assert_eq!(runs, 16 * 6);
    // The claim is not empty on either side: the latency leaves the target reachable for some
    // operators (who then meet it) and forbids it for others.
    assert!(latency_allows_target > 0 && latency_allows_target < runs);
    assert!(over_target < runs, "{over_target} of {runs} over 1 N");
}

/// The same on operators the scheme was never looked at with (seed 2, 64 operators, 384 runs;
/// about a minute in release). `cargo test --release --test handover_bound -- --ignored`
#[test]
#[ignore]
fn the_bound_holds_for_operators_of_another_seed() {
    let (runs, _, _) = check_population(2, 64);
    assert_eq!(runs, 64 * 6);
}

/// A slow release that begins inside Φ's 0.2 s ramp (the operator lets go 20 ms after the switch,
/// over 0.3 s: D_lat 0.37 N): the feed-forward hands the released force to the motor, and the
/// admittance must not also see it as a falling F_h and pull x_m away. Counted twice it dropped
/// 2.7 N (true) on a friction-free Z at 5e5 N/m; counted once it stays within 1 N.
#[test]
fn a_release_during_the_ramp_is_not_counted_twice() {
    let mut setup = exp2_extended(true, "5e5");
    setup
        .set_all([
            ("--set", "operator.reaction_delay_s=0.02"),
            ("--set", "operator.release_time_s=0.3"),
        ])
        .unwrap();
    let summary = handoff::eval::experiments::summarize_run(&setup, ControllerKind::Proposed).unwrap();
    assert!(summary.verdict.stable, "{:?}", summary.verdict.reasons);
    let unavoidable_n = summary.unavoidable_release_drop_n.unwrap();
    assert!(unavoidable_n < 0.5, "a slow release: D_lat {unavoidable_n:.2} N");
    for metrics in [&summary.transitions[0], &summary.transitions_estimated[0]] {
        let (drop, overshoot) = (metrics.force_drop_n.unwrap(), metrics.force_overshoot_n.unwrap());
        assert!(
            drop <= TARGET_N && overshoot <= TARGET_N,
            "{:?}: drop {drop:.2} N, overshoot {overshoot:.2} N",
            metrics.source
        );
    }
}
