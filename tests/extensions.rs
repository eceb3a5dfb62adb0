//! This project's extensions beyond the paper (`presets/extended.json`), against the paper's
//! scheme (`presets/paper.json`) and the baseline.

use std::path::Path;

use handoff::common::axes::Axes;
use handoff::control::ControllerKind;
use handoff::eval::experiments;
use handoff::eval::metrics::TransitionMetrics;
use handoff::params::Preset;
use handoff::sim::scenario::{RunSetup, Scenario};

fn preset(name: &str) -> Preset {
    Preset::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("presets").join(name)).unwrap()
}

fn exp1_switched_at(preset: Preset, at_s: f64, kind: ControllerKind) -> (bool, Option<TransitionMetrics>) {
    let mut setup = RunSetup {
        preset,
        scenario: Scenario::shipped("exp1.json").unwrap(),
    };
    setup.set(&format!("operator.actions.1.at_s={at_s}")).unwrap();
    let summary = experiments::run(&setup, kind).unwrap().summary;
    (summary.verdict.stable, summary.transitions.into_iter().next())
}

/// A switch at any moment: pressed during the Exp1 move, the extended scheme stops the motion
/// command at 5 m/s² before it latches x_d. At every switch time of the sweep it stays stable,
/// does not come back more than 0.5 mm, and stops within the force-position baseline's distance
/// plus 50 % (the baseline's up to its own fault stop where it has one); at rest nothing changes.
#[test]
fn the_extended_scheme_stops_a_switch_while_moving_within_the_baselines_distance() {
    for at_s in [1.0, 1.5, 2.0, 2.5] {
        let (stable, extended) = exp1_switched_at(preset("extended.json"), at_s, ControllerKind::Proposed);
        let extended = extended.expect("a switch to AutM");
        let (_, paper) = exp1_switched_at(preset("paper.json"), at_s, ControllerKind::Proposed);
        let (_, baseline) = exp1_switched_at(preset("paper.json"), at_s, ControllerKind::ForcePosition);
        let (paper, baseline) = (paper.unwrap(), baseline.unwrap());
        println!(
            "switch at {at_s} s: extended {:.2} mm (reversal {:.2} mm), paper {:.2} mm, force-position {:.2} mm",
            extended.position_overshoot_mm,
            extended.position_reversal_mm,
            paper.position_overshoot_mm,
            baseline.position_overshoot_mm
        );
        assert!(stable, "switch at {at_s} s: the extended run is not stable");
        assert!(extended.position_reversal_mm <= 0.5, "switch at {at_s} s");
        assert!(
            extended.position_overshoot_mm <= 1.5 * baseline.position_overshoot_mm,
            "switch at {at_s} s: {:.2} mm against the baseline's {:.2} mm",
            extended.position_overshoot_mm,
            baseline.position_overshoot_mm
        );
        assert!(extended.position_overshoot_mm <= paper.position_overshoot_mm);
    }
    let (stable, at_rest) = exp1_switched_at(preset("extended.json"), 4.5, ControllerKind::Proposed);
    assert!(
        stable && at_rest.unwrap().position_overshoot_mm <= 0.5,
        "at rest unchanged"
    );
}

/// Off in the paper's preset, the extension changes nothing there; the baselines never use it.
#[test]
fn the_extensions_are_off_in_the_papers_preset_and_never_reach_the_baselines() {
    let paper = preset("paper.json").controller;
    assert_eq!(paper.transition.stopping_deceleration_m_per_s2, 0.0);
    let extended = preset("extended.json").controller;
    assert!(extended.transition.stopping_deceleration_m_per_s2 > 0.0);
    for kind in [ControllerKind::Vac, ControllerKind::ForcePosition] {
        assert_eq!(
            kind.effective_params(&extended)
                .transition
                .stopping_deceleration_m_per_s2,
            0.0
        );
    }
    for kind in ControllerKind::ALL {
        let (_, a) = exp1_switched_at(preset("paper.json"), 4.5, kind);
        let mut same = preset("extended.json");
        let c = &mut same.controller;
        c.transition.stopping_deceleration_m_per_s2 = 0.0;
        c.transition.release_feedforward = 0.0;
        c.inner.bumpless_transfer = false;
        c.inner.speed_lead = Axes::zeros();
        c.observer.lag_human_force = false;
        c.transition.latch_command_position = false;
        let (_, b) = exp1_switched_at(same, 4.5, kind);
        assert_eq!(a, b, "{kind}");
    }
}

/// The passivity observer on the F_ta → ẋ_m port (a one-second sliding window of eq. 17's
/// dissipation, storage V_s with the spring weighted by Φ): over every Exp1 switch time, with the
/// paper's preset and the extended one, the admittance never gives back more energy than it
/// stored: what a switch while moving costs on this gantry is position (coasting against B̂_d),
/// not passivity.
#[test]
fn the_passivity_observer_finds_no_generated_energy_in_the_exp1_switch_sweep() {
    for name in ["paper.json", "extended.json"] {
        for at_s in [1.0, 1.5, 2.0, 2.5, 4.5] {
            let (_, m) = exp1_switched_at(preset(name), at_s, ControllerKind::Proposed);
            let generated = m.unwrap().energy_generated_j.expect("the admittance has the port");
            assert!(generated <= 1e-9, "{name}, switch at {at_s} s: {generated} J generated");
        }
        let (_, fp) = exp1_switched_at(preset(name), 1.5, ControllerKind::ForcePosition);
        assert_eq!(
            fp.unwrap().energy_generated_j,
            None,
            "the force-position baseline has no F_ta port"
        );
    }
}

/// Where the observer does see energy generated: in Exp2 the paper's switch latches x_d at the
/// measured position while the admittance's x_m sits inside the platform, and Φ's ramp switches
/// the spring K_d in stretched by e = x_d − x_m, storing ½ K_d e² that nothing put in. The
/// observer reads that energy in joules (no more than ½ K_d e²: the bump's motion dissipates part
/// of it in the same window) and the run warns without being unstable. The extended scheme
/// latches x_d at x_m on the contacting axis and generates nothing.
#[test]
fn the_passivity_observer_reads_the_energy_of_a_spring_switched_in_stretched() {
    for name in ["paper.json", "extended.json"] {
        let setup = RunSetup {
            preset: preset(name),
            scenario: Scenario::shipped("exp2.json").unwrap(),
        };
        let outcome = experiments::run(&setup, ControllerKind::Proposed).unwrap();
        let switch = outcome.record.samples.iter().find(|s| s.controller.switched).unwrap();
        let e = switch.controller.desired_position_m.z - switch.controller.command_position_m.z;
        let stored = 0.5 * setup.preset.controller.outer.stiffness_n_per_m.z * e * e;
        let generated = outcome.summary.transitions_estimated[0].energy_generated_j.unwrap();
        println!(
            "{name}: e = {:.2} mm, ½ K_d e² = {stored:.5} J, generated {generated:.5} J",
            e * 1e3
        );
        assert!(outcome.summary.verdict.stable);
        if name == "paper.json" {
            assert!(e.abs() > 0.01, "x_m 10 mm or more inside the platform: {e} m");
            assert!(generated > 0.0 && generated <= 1.05 * stored, "{name}");
            assert!(!outcome.summary.warnings.is_empty(), "{name}: the run warns");
        } else {
            assert!(e.abs() < 1e-5, "latched at x_m (one sample of ẋ_m from it): {e} m");
            assert_eq!(generated, 0.0);
            assert!(outcome.summary.warnings.is_empty(), "{:?}", outcome.summary.warnings);
        }
    }
}

fn exp2_grid_point(
    preset: Preset,
    release_s: f64,
    stiffness: f64,
    coulomb_z_n: f64,
) -> (bool, TransitionMetrics, TransitionMetrics) {
    let mut setup = RunSetup {
        preset,
        scenario: Scenario::shipped("exp2.json").unwrap(),
    };
    for assignment in [
        format!("operator.release_time_s={release_s}"),
        format!("plant.platform.stiffness_n_per_m={stiffness}"),
        format!("plant.coulomb_friction_n.z={coulomb_z_n}"),
        format!("plant.static_friction_n.z={coulomb_z_n}"),
    ] {
        setup.set(&assignment).unwrap();
    }
    let summary = experiments::run(&setup, ControllerKind::Proposed).unwrap().summary;
    let estimated = summary.transitions_estimated.into_iter().next().unwrap();
    (
        summary.verdict.stable,
        estimated,
        summary.transitions.into_iter().next().unwrap(),
    )
}

/// The handover without a bump: over the Exp2 robustness grid (release 0.1-0.5 s × contact
/// stiffness 1e4-2e5 N/m) on the shipped and on a nearly friction-free gantry, the extended scheme
/// (bumpless transfer, release feed-forward, the raw F_h lagged like the observer in eq. 4) stays
/// stable, and the contact force neither drops nor overshoots by more than 1 N on either measure
/// at any point. Its steady-state error is no worse than the paper's scheme's on the estimate
/// (what the controller regulates) everywhere and on the truth on the friction-free gantry; on the
/// shipped gantry the true figure is printed (it varies with where static friction catches the
/// carriage).
#[test]
fn the_extended_handover_neither_drops_nor_overshoots_by_more_than_1_n_over_the_exp2_grid() {
    let (mut worst_drop, mut worst_overshoot) = (0.0_f64, 0.0_f64);
    for coulomb_z_n in [4.0, 0.5] {
        for release_s in [0.1, 0.3, 0.5] {
            for stiffness in [1e4, 5e4, 2e5] {
                let (stable, est, truth) = exp2_grid_point(preset("extended.json"), release_s, stiffness, coulomb_z_n);
                let (_, paper_est, paper_truth) =
                    exp2_grid_point(preset("paper.json"), release_s, stiffness, coulomb_z_n);
                let point = format!("F_c,z {coulomb_z_n} N, release {release_s} s, k {stiffness:e} N/m");
                println!(
                    "{point}: drop {:.2} | {:.2} N, overshoot {:.2} | {:.2} N, ss error {:.3} | {:.3} N (est. | true); \
                     paper: drop {:.2} | {:.2} N, overshoot {:.2} | {:.2} N, ss error {:.3} | {:.3} N",
                    est.force_drop_n.unwrap(),
                    truth.force_drop_n.unwrap(),
                    est.force_overshoot_n.unwrap(),
                    truth.force_overshoot_n.unwrap(),
                    est.steady_state_error_n.unwrap(),
                    truth.steady_state_error_n.unwrap(),
                    paper_est.force_drop_n.unwrap(),
                    paper_truth.force_drop_n.unwrap(),
                    paper_est.force_overshoot_n.unwrap(),
                    paper_truth.force_overshoot_n.unwrap(),
                    paper_est.steady_state_error_n.unwrap(),
                    paper_truth.steady_state_error_n.unwrap(),
                );
                assert!(stable, "{point}");
                for m in [&est, &truth] {
                    let (drop, overshoot) = (m.force_drop_n.unwrap(), m.force_overshoot_n.unwrap());
                    assert!(drop <= 1.0, "{point} ({:?}): drop {drop:.2} N", m.source);
                    assert!(overshoot <= 1.0, "{point} ({:?}): overshoot {overshoot:.2} N", m.source);
                    worst_drop = worst_drop.max(drop);
                    worst_overshoot = worst_overshoot.max(overshoot);
                }
                assert!(
                    est.steady_state_error_n.unwrap() <= paper_est.steady_state_error_n.unwrap(),
                    "{point}: estimated ss error {:?} against the paper's {:?}",
                    est.steady_state_error_n,
                    paper_est.steady_state_error_n
                );
                if coulomb_z_n < 1.0 {
                    assert!(
                        truth.steady_state_error_n.unwrap() <= paper_truth.steady_state_error_n.unwrap(),
                        "{point}: true ss error {:?} against the paper's {:?}",
                        truth.steady_state_error_n,
                        paper_truth.steady_state_error_n
                    );
                }
            }
        }
    }
    println!("worst over the grid, both measures: drop {worst_drop:.2} N, overshoot {worst_overshoot:.2} N");
}

/// The ablation: each extension is what fixes its own case. Turned off alone, the stopping
/// extension lets Exp1 coast again, the bumpless transfer brings back the handover's overshoot
/// and the release feed-forward its drop; and Table I's extended row is the extended preset's run.
#[test]
fn each_extension_turned_off_alone_brings_back_the_problem_it_fixes() {
    use handoff::eval::ablation::{self, CASES, VARIANTS};
    let runs = ablation::run(&preset("extended.json")).unwrap();
    let cell = |variant: usize, case: usize| {
        let run = runs
            .iter()
            .find(|r| r.variant == VARIANTS[variant].name && r.case == CASES[case].name)
            .unwrap();
        (
            run.summary.first().unwrap().clone(),
            run.summary.first_estimated().unwrap().clone(),
        )
    };
    let (all_on_exp1, _) = cell(0, 0);
    let (no_stop_exp1, _) = cell(1, 0);
    assert!(no_stop_exp1.position_overshoot_mm > 3.0 * all_on_exp1.position_overshoot_mm);
    let (no_bumpless, no_bumpless_est) = cell(2, 2);
    assert!(no_bumpless.force_overshoot_n.unwrap() > 1.0 && no_bumpless_est.force_overshoot_n.unwrap() > 1.0);
    let (no_feedforward, no_feedforward_est) = cell(3, 2);
    assert!(no_feedforward.force_drop_n.unwrap() > 1.0 && no_feedforward_est.force_drop_n.unwrap() > 1.0);
    for case in 0..CASES.len() {
        let (truth, est) = cell(0, case);
        for m in [truth, est] {
            assert!(m.force_drop_n.unwrap_or(0.0) <= 1.0 && m.force_overshoot_n.unwrap_or(0.0) <= 1.0);
        }
    }
    let rows = experiments::table1(&preset("paper.json"), Some(&preset("extended.json"))).unwrap();
    let exp2 = &rows[1];
    let extended = exp2.extended.as_ref().expect("the extended row");
    let (_, _, direct) = exp2_grid_point(preset("extended.json"), 0.3, 5e4, 4.0);
    assert_eq!(
        extended.first().unwrap(),
        &direct,
        "exp2's extended row is the extended preset's run"
    );
}
