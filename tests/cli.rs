//! The command line, run as a user runs it.

mod support;

use support::handoff;

#[test]
fn run_prints_one_json_object_with_metrics_and_timing() {
    let (code, stdout, stderr) = handoff(&["run", "--scenario", "exp2", "--controller", "vac", "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["controller"], "vac");
    assert!((json["sim_time_s"].as_f64().unwrap() - 14.0).abs() < 1e-6);
    assert!(json["wall_time_s"].as_f64().unwrap() > 0.0);
    assert!(json["transitions"][0]["force_drop_n"].is_number());
    assert_eq!(json["stable"], true);
}

#[test]
fn run_writes_the_whole_trace_as_csv_with_units() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("trace.csv");
    let (code, _, stderr) = handoff(&[
        "run",
        "--scenario",
        "exp1",
        "--csv",
        csv.to_str().unwrap(),
        "--set",
        "duration_s=1",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    for column in [
        "time [s]",
        "mode",
        "phi [-]",
        "x_x [m]",
        "F_h_z [N]",
        "F_en_hat_z [N]",
        "F_en_true_z [N]",
        "B_d_z [N*s/m]",
        "tau_z [N*m]",
        "a_hat_1_z [joint]",
    ] {
        assert!(header.contains(column), "missing {column}");
    }
    let rows = lines.filter(|l| !l.starts_with('#')).count();
    assert_eq!(rows, 500);
}

#[test]
fn set_overrides_a_field_and_the_result_shows_it() {
    let (code, stdout, stderr) = handoff(&[
        "run",
        "--scenario",
        "exp2",
        "--json",
        "--set",
        "duration_s=8",
        "--set",
        "controller.outer.alpha_transition_per_n.z=0",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!((json["sim_time_s"].as_f64().unwrap() - 8.0).abs() < 1e-6);
}

#[test]
fn bad_input_exits_non_zero_with_one_line_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let broken = dir.path().join("broken.json");
    std::fs::write(&broken, "{\"format_version\": 1, \"name\": 3}").unwrap();
    let cases: [(&[&str], &[&str]); 6] = [
        (&["run", "--scenario", "missing.json"], &["missing.json", "cannot read"]),
        (
            &["run", "--scenario", "exp2", "--preset", broken.to_str().unwrap()],
            &["broken.json", "name"],
        ),
        (
            &["run", "--scenario", "exp2", "--set", "controller.outer.mass=1"],
            &["unknown key", "controller.outer.mass"],
        ),
        (
            &["run", "--scenario", "exp2", "--set", "controller.outer.inertia_kg.z=-1"],
            &["controller.outer.inertia_kg.z", "range"],
        ),
        (
            &["run", "--scenario", "exp2", "--set", "operator.release_time_s=abc"],
            &["operator.release_time_s", "number"],
        ),
        (&["run", "--scenario", "exp2", "--controller", "pid"], &["pid"]),
    ];
    for (args, needles) in cases {
        let (code, _, stderr) = handoff(args);
        assert_ne!(code, 0, "{args:?}");
        let message = stderr.trim();
        for needle in needles {
            assert!(message.contains(needle), "{args:?}: `{message}` lacks `{needle}`");
        }
        if !args.contains(&"--controller") {
            assert_eq!(message.lines().count(), 1, "{args:?}: `{message}`");
        }
    }
}

#[test]
fn table1_prints_the_three_experiments_beside_the_papers_numbers() {
    let (code, stdout, stderr) = handoff(&["table1", "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let rows: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[0]["baseline"]["controller"], "force-position");
    assert_eq!(rows[1]["baseline"]["controller"], "vac");
    assert_eq!(rows[1]["paper_baseline"], "17.21 N drop");
    // Exp2 on both measures, for both controllers: the paper's (the estimate) and the truth.
    for side in ["proposed", "baseline"] {
        let run = &rows[1][side];
        assert!(run["transitions_estimated"][0]["force_drop_n"].is_number(), "{side}");
        assert!(run["transitions"][0]["force_drop_n"].is_number(), "{side}");
        assert_eq!(run["transitions_estimated"][0]["source"], "estimate");
    }
    let (code, text, _) = handoff(&["table1"]);
    assert_eq!(code, 0);
    let exp2_vac = text
        .lines()
        .find(|l| l.starts_with("| exp2 | vac |"))
        .expect("a vac row for exp2");
    assert_eq!(
        exp2_vac.matches("\\|").count(),
        5,
        "five metrics, each est. | true: {exp2_vac}"
    );
}

#[test]
fn sweep_runs_every_point_of_the_grid_for_every_controller() {
    let (code, stdout, stderr) = handoff(&[
        "sweep",
        "--scenario",
        "exp2",
        "--set",
        "duration_s=9",
        "--grid",
        "operator.release_time_s=0.1,0.5",
        "--grid",
        "plant.platform.stiffness_n_per_m=1e4,2e5",
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let rows: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 8);
    assert!(rows.as_array().unwrap().iter().all(|r| r["stable"] == true));
}

/// The verdict decides the exit status: 0 stable, 3 a finished run that is not, and the JSON is
/// printed either way.
#[test]
fn run_exits_3_with_the_reasons_when_the_verdict_is_not_stable() {
    let (code, stdout, stderr) = handoff(&[
        "run",
        "--scenario",
        "exp2",
        "--set",
        "initial_position_m.z=0.295",
        "--json",
    ]);
    assert_eq!(code, 3, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["stable"], false);
    assert_eq!(json["reasons"][0]["kind"], "fault_stop");
    assert!(json["reasons"][0]["detail"].as_str().unwrap().contains("workspace"));
    assert!(json["reasons"][0]["time_s"].is_number());
    assert_eq!(
        json["transitions"].as_array().unwrap().len(),
        0,
        "no metrics after the fault"
    );
}

/// Stable but off target is its own exit status: an untared 10 kg payload presses the part with
/// its weight on top of F_d while the controller believes it gives F_d.
#[test]
fn run_exits_4_when_stable_but_the_part_does_not_get_what_the_controller_believes() {
    let (code, stdout, stderr) = handoff(&["run", "--scenario", "exp2", "--set", "plant.payload_kg=10", "--json"]);
    assert_eq!(code, 4, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["stable"], true);
    assert_eq!(json["on_target"], "off_target");
    let missed = json["targets"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["met"] == false)
        .expect("a missed target");
    assert_eq!(missed["quantity"], "contact force");
    assert!(missed["truth"].as_f64().unwrap() > 100.0, "{missed}");
    assert!(missed["estimate"].as_f64().unwrap() < 60.0, "{missed}");
    // 10 kg is more than the Z drive lifts: the text says so even without a tare.
    assert!(
        json["payload_beyond_lift"]["liftable_kg"].as_f64().unwrap() < 10.0,
        "{json}"
    );
    let (code, text, _) = handoff(&["run", "--scenario", "exp2", "--set", "plant.payload_kg=10"]);
    assert_eq!(code, 4);
    assert!(text.contains("exceeds what Z can lift"), "{text}");
}

/// Over the link the same: no machine answering is a watchdog fault stop, a finished run with an
/// unstable verdict, judged on the estimates (the host has no truth).
#[test]
fn run_over_a_link_with_no_machine_exits_3_and_says_it_has_no_truth() {
    let free = || {
        std::net::UdpSocket::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .to_string()
    };
    let (machine, local) = (free(), free());
    let url = format!("udp://{machine}");
    let (code, stdout, stderr) = handoff(&[
        "run",
        "--scenario",
        "exp2",
        "--backend",
        &url,
        "--local",
        &local,
        "--json",
    ]);
    assert_eq!(code, 3, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let summary = &json["summary"];
    assert_eq!(summary["stable"], false);
    assert_eq!(summary["judged_on"], "estimate");
    assert_eq!(summary["truth_available"], false);
    assert_eq!(summary["reasons"][0]["kind"], "fault_stop");
    assert_eq!(summary["on_target"], "unknown", "no truth: on target is never claimed");
}

/// A switch carries the motion command's speed and whether Theorem 1's condition held.
#[test]
fn a_switch_reports_the_command_speed_and_whether_the_robot_was_at_rest() {
    let (code, stdout, stderr) = handoff(&["run", "--scenario", "exp1", "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let at_rest = &json["transitions_estimated"][0];
    assert_eq!(at_rest["ready_at_switch"], true);
    assert!(at_rest["command_speed_at_switch_m_per_s"].as_f64().unwrap() < 0.002);
    let (_, stdout, _) = handoff(&[
        "run",
        "--scenario",
        "exp1",
        "--set",
        "operator.actions.1.at_s=1.5",
        "--json",
    ]);
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let moving = &json["transitions_estimated"][0];
    assert_eq!(moving["ready_at_switch"], false);
    assert!(
        moving["command_speed_at_switch_m_per_s"].as_f64().unwrap() > 0.01,
        "{moving}"
    );
}

/// Sweep rows carry the verdict, the fault and both measures.
#[test]
fn sweep_rows_carry_the_verdict_the_fault_and_both_measures() {
    let (code, stdout, stderr) = handoff(&[
        "sweep",
        "--scenario",
        "exp2",
        "--grid",
        "initial_position_m.z=0.08,0.295",
        "--controller",
        "proposed",
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let rows: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let (inside, outside) = (&rows[0], &rows[1]);
    assert_eq!(inside["stable"], true, "{inside}");
    assert!(inside["metrics"]["force_drop_n"].is_number() && inside["metrics_estimated"]["force_drop_n"].is_number());
    assert_eq!(outside["stable"], false);
    assert!(outside["fault"].as_str().unwrap().contains("workspace"), "{outside}");
}

/// `--set` judges the final set: a pair that is valid together passes in the order that passes
/// through an invalid intermediate (F_c above F_s, B_0 below B_min), and a final set that breaks
/// a rule is refused with the rule named.
#[test]
fn set_is_validated_once_after_every_override_in_any_order() {
    let run = |sets: &[&str]| {
        let mut args = vec!["run", "--scenario", "exp1", "--json", "--set", "duration_s=0.05"];
        for set in sets {
            args.extend(["--set", set]);
        }
        handoff(&args)
    };
    for valid in [
        ["plant.coulomb_friction_n.x=10.5", "plant.static_friction_n.x=12"],
        [
            "controller.outer.damping_base_ns_per_m.z=5",
            "controller.outer.damping_min_ns_per_m.z=1",
        ],
    ] {
        let (code, _, stderr) = run(&valid);
        assert_eq!(code, 0, "{valid:?}: {stderr}");
    }
    let refused: [(&[&str], &[&str]); 2] = [
        (
            &["plant.coulomb_friction_n.x=10.5", "plant.static_friction_n.x=10"],
            &["static_friction_n.x", "must not lie below coulomb_friction_n"],
        ),
        (
            &[
                "controller.outer.damping_min_ns_per_m.z=1",
                "controller.outer.damping_base_ns_per_m.z=0.5",
            ],
            &["controller.outer.damping_base_ns_per_m.z", "range"],
        ),
    ];
    for (sets, needles) in refused {
        let (code, _, stderr) = run(sets);
        assert_eq!(code, 2, "{sets:?}: {stderr}");
        for needle in needles {
            assert!(stderr.contains(needle), "{sets:?}: `{stderr}` lacks `{needle}`");
        }
    }
    let (code, _, stderr) = run(&[
        "controller.outer.damping_min_ns_per_m.z=6",
        "controller.outer.damping_base_ns_per_m.z=5",
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("must not exceed B_0"), "{stderr}");
}
