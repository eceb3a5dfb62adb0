//! The command line, run as a user runs it.

use std::process::Command;

fn handoff(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_handoff"))
        .args(args)
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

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
