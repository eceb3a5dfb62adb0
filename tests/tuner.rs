//! Tuner mode end to end on loopback: the stand-in machine runs the controller itself (in a
//! thread, as `handoff gantry-sim --controller` does), the desktop attaches as tuner and scope.
//! Every socket is bound to 127.0.0.1; the machine runs faster than real time (`speed`), which
//! changes its clock, not its control steps.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use handoff::control::{ControllerKind, Mode};
use handoff::eval::attach_run::{self, AttachRun};
use handoff::eval::experiments;
use handoff::host::target::preset_checksum;
use handoff::link::tuner_client::{Incoming, RequestOutcome, TunerClient, TunerClientConfig};
use handoff::link::tuner_machine::{self, TunerMachineOptions, TunerMachineReport};
use handoff::link::tuner_protocol::{Telemetry, telemetry_flags};
use handoff::params::Preset;
use handoff::sim::scenario::RunSetup;

#[path = "support/real_time.rs"]
mod real_time;

use real_time::{exp2, free_address, one_at_a_time};

/// A machine in a thread, running `setup` at `speed`; the desktop binds `desktop`.
struct Machine {
    address: SocketAddr,
    desktop: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: thread::JoinHandle<TunerMachineReport>,
}

impl Machine {
    fn start(setup: &RunSetup, speed: f64) -> Self {
        let (address, desktop) = (free_address(), free_address());
        let stop = Arc::new(AtomicBool::new(false));
        let mut options = TunerMachineOptions::new(address, desktop, setup.scenario.clone(), setup.preset.clone());
        options.speed = speed;
        options.wait_for_desktop_s = Some(10.0);
        options.stop = Some(stop.clone());
        let thread = thread::spawn(move || tuner_machine::serve(options).expect("the machine runs"));
        Self {
            address,
            desktop,
            stop,
            thread,
        }
    }

    fn attach(&self) -> TunerClient {
        let mut config = TunerClientConfig::new(self.address, self.desktop);
        config.startup_timeout = Duration::from_secs(5);
        TunerClient::connect(config).expect("the machine answers")
    }

    fn finish(self) -> TunerMachineReport {
        self.thread.join().expect("the machine thread ends")
    }

    fn stop(self) -> TunerMachineReport {
        self.stop.store(true, Ordering::Release);
        self.finish()
    }
}

fn steps(setup: &RunSetup) -> u64 {
    (setup.scenario.duration_s / setup.preset.controller.sample_time_s).round() as u64
}

#[test]
fn exp2_on_the_machine_is_judged_from_its_telemetry_exactly_as_in_process() {
    let _guard = one_at_a_time();
    let setup = exp2();
    let machine = Machine::start(&setup, 4.0);
    let mut client = machine.attach();
    let run: AttachRun = attach_run::run_attached(
        &setup,
        ControllerKind::Proposed,
        &mut client,
        |_, _| {},
        |_| Ok::<(), std::convert::Infallible>(()),
    )
    .expect("the attached run ends");
    let report = machine.finish();
    assert!(
        run.checksum_matches(),
        "{} vs {}",
        run.first_status.preset_checksum,
        run.local_checksum
    );
    assert_eq!(run.first_status.preset_checksum, preset_checksum(&Preset::paper()));
    assert_eq!(report.control_steps, steps(&setup));
    assert_eq!(
        run.counters.telemetry_missing, 0,
        "every sample's telemetry is needed for the comparison below"
    );
    assert_eq!(run.samples as u64, steps(&setup));
    let in_process = experiments::run(&setup, ControllerKind::Proposed).unwrap().summary;
    assert!(run.summary.truth_available, "the simulator sends its truth");
    assert_eq!(run.summary.verdict, in_process.verdict);
    assert_eq!(run.summary.transitions, in_process.transitions);
    assert_eq!(run.summary.transitions_estimated, in_process.transitions_estimated);
    assert_eq!(run.summary.transitions_estimated.len(), 1, "Exp2 switches to AutM once");
}

/// Receives for at most 5 s, handing each packet's telemetry (if it was telemetry) to `step`
/// until it returns something.
fn wait_for<T>(
    client: &mut TunerClient,
    what: &str,
    mut step: impl FnMut(Option<Telemetry>, &mut TunerClient) -> Option<T>,
) -> T {
    let started = Instant::now();
    while started.elapsed() < Duration::from_secs(5) {
        let telemetry = match client.receive().unwrap() {
            Some(Incoming::Telemetry(t)) => Some(t),
            _ => None,
        };
        if let Some(found) = step(telemetry, client) {
            return found;
        }
    }
    panic!("{what} did not come within 5 s");
}

/// Receives until the telemetry shows what `seen` waits for.
fn receive_until(client: &mut TunerClient, mut seen: impl FnMut(&Telemetry, &mut TunerClient) -> bool) {
    wait_for(client, "the telemetry the test waited for", |t, c| match t {
        Some(t) if seen(&t, c) => Some(()),
        _ => None,
    });
}

/// Waits for the outcome of the next parameter request, keeping the telemetry that arrives
/// meanwhile. Earlier outcomes still unread (the attach's, whose acknowledgement can come after
/// the first telemetry) are passed over, not taken for this one.
fn params_outcome(client: &mut TunerClient, telemetry: &mut Vec<Telemetry>) -> RequestOutcome {
    wait_for(client, "a status acknowledging the request", |t, c| {
        telemetry.extend(t);
        c.take_outcomes().into_iter().rfind(|o| o.kind == "set_params")
    })
}

#[test]
fn a_gain_change_lands_whole_in_one_control_step_and_a_refused_one_names_its_field() {
    let _guard = one_at_a_time();
    let setup = exp2();
    let machine = Machine::start(&setup, 2.0);
    let mut client = machine.attach();
    client.attach(1);
    // Every sample from the attach on, for the step-boundary check below.
    let mut telemetry = Vec::new();
    receive_until(&mut client, |t, _| {
        telemetry.push(*t);
        t.time_s > 1.0
    });

    // Refused on the machine: the desktop's check is skipped to reach it.
    let mut bad = Preset::paper();
    bad.controller.outer.damping_base_ns_per_m.x = -5.0;
    client.set_params_json_unchecked(bad.to_json(), 0.0).unwrap();
    let refused = params_outcome(&mut client, &mut telemetry);
    assert_eq!(refused.accepted, Some(false));
    assert!(refused.field.ends_with("outer.damping_base_ns_per_m.x"), "{refused:?}");
    assert!(refused.message.contains("damping_base_ns_per_m"), "{}", refused.message);
    let status = client.status().unwrap().clone();
    assert_eq!(
        status.preset_checksum,
        preset_checksum(&Preset::paper()),
        "the running set stays"
    );

    // Refused on the desktop before sending: a NaN is no number a preset can hold.
    let mut nan = Preset::paper();
    nan.controller.outer.damping_base_ns_per_m.y = f64::NAN;
    let error = client.set_preset(&nan, 0.0).unwrap_err().to_string();
    assert!(error.contains("damping_base_ns_per_m"), "{error}");

    // Accepted: B_0 and B_min on x doubled, at once (no ramp).
    let mut doubled = Preset::paper();
    doubled.name = "paper, B_0 and B_min on x doubled".into();
    doubled.controller.outer.damping_base_ns_per_m.x *= 2.0;
    doubled.controller.outer.damping_min_ns_per_m.x *= 2.0;
    client.set_preset(&doubled, 0.0).unwrap();
    let accepted = params_outcome(&mut client, &mut telemetry);
    assert_eq!(accepted.accepted, Some(true), "{accepted:?}");
    receive_until(&mut client, |t, _| {
        telemetry.push(*t);
        t.time_s > accepted.acknowledged_at_s.unwrap_or(f64::INFINITY) + 0.2
    });
    // B̂_d = max(B_0 [1 − α_h |F_h| + …], B_min) (eq. 10): doubling both doubles it between two
    // samples, and in no other pair of consecutive samples does it jump like that.
    let jumps: Vec<(f64, f64)> = telemetry
        .windows(2)
        .filter(|w| w[1].sample == w[0].sample + 1)
        .map(|w| (w[1].time_s, w[1].damping_ns_per_m.x / w[0].damping_ns_per_m.x))
        .filter(|(_, ratio)| (ratio - 1.0).abs() > 0.1)
        .collect();
    assert_eq!(jumps.len(), 1, "one step boundary: {jumps:?}");
    assert!((jumps[0].1 - 2.0).abs() < 0.1, "B̂_d doubled: {jumps:?}");
    // The machine acknowledges a request at the step boundary where it applies it: the jump is in
    // the first control step after the acknowledgment.
    let (applied_at, acknowledged_at) = (jumps[0].0, accepted.acknowledged_at_s.unwrap());
    assert!(
        (applied_at - acknowledged_at).abs() < 0.5 * setup.preset.controller.sample_time_s,
        "{applied_at} vs {acknowledged_at}"
    );
    assert_eq!(client.status().unwrap().preset_checksum, preset_checksum(&doubled));

    // The mode switch from the desktop.
    client.request_mode(Mode::Autonomous);
    receive_until(&mut client, |t, _| {
        t.has(telemetry_flags::AUTONOMOUS) && t.switch_count == 1
    });
    let report = machine.stop();
    assert_eq!((report.requests_accepted, report.requests_refused), (3, 1));
    assert_eq!(report.preset_name, doubled.name);
}

#[test]
fn a_desktop_that_stops_reading_or_vanishes_costs_no_control_step() {
    let _guard = one_at_a_time();
    let setup = exp2();
    let in_process = experiments::run(&setup, ControllerKind::Proposed).unwrap();
    let final_truth = in_process.record.samples.last().unwrap().truth;
    for vanish in [false, true] {
        let machine = Machine::start(&setup, 10.0);
        let mut client = machine.attach();
        client.attach(1);
        receive_until(&mut client, |t, _| t.time_s > 0.5);
        let kept = if vanish {
            drop(client);
            None
        } else {
            Some(client)
        };
        let report = machine.finish();
        drop(kept);
        assert_eq!(report.control_steps, steps(&setup), "vanished {vanish}");
        assert_eq!(
            report.final_truth, final_truth,
            "the same plant trajectory, vanished {vanish}"
        );
        assert_eq!(report.telemetry_sent + report.telemetry_unsent, steps(&setup));
    }
}

#[test]
fn the_cli_attaches_pushes_the_local_preset_and_sets_the_two_checksums_side_by_side() {
    let _guard = one_at_a_time();
    let (machine, desktop) = (free_address(), free_address());
    let (machine, desktop) = (machine.to_string(), desktop.to_string());
    let handoff = env!("CARGO_BIN_EXE_handoff");
    let gantry_sim = std::process::Command::new(handoff)
        .args(["gantry-sim", "--controller", "--scenario", "exp2", "--speed", "10"])
        .args(["--listen", &machine, "--peer", &desktop])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("gantry-sim starts");
    let extended = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/extended.json");
    let attach = std::process::Command::new(handoff)
        .args(["run", "--scenario", "exp2", "--preset", extended, "--push-preset"])
        .args([
            "--attach",
            &format!("udp://{machine}"),
            "--local",
            &desktop,
            "--startup-timeout-s",
            "5",
        ])
        .output()
        .expect("run --attach runs");
    let machine_out = gantry_sim.wait_with_output().expect("gantry-sim ends");
    let stdout = String::from_utf8_lossy(&attach.stdout);
    assert_eq!(
        attach.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&attach.stderr)
    );
    let (paper, extended) = (preset_checksum(&Preset::paper()), preset_checksum(&Preset::extended()));
    assert!(
        stdout.contains(&format!(
            "machine ran paper (sha256 {paper}) at the attach: DIFFERENT from the local preset's {extended}"
        )),
        "{stdout}"
    );
    assert!(
        stdout.contains(&format!("machine runs extended (sha256 {extended}) at the end")),
        "{stdout}"
    );
    assert!(stdout.contains("exp2 with proposed: stable, on target"), "{stdout}");
    let machine_report = String::from_utf8_lossy(&machine_out.stdout);
    assert!(machine_report.contains("7000 control steps"), "{machine_report}");
    assert!(
        machine_report.contains(&format!("runs extended (sha256 {extended})")),
        "{machine_report}"
    );
}

/// Runs `handoff ARGS`: its exit code and stderr.
fn handoff(args: &[&str]) -> (Option<i32>, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_handoff"))
        .args(args)
        .output()
        .expect("the binary runs");
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn options_of_the_tuner_mode_that_do_not_go_together_are_refused_by_name() {
    let nobody = free_address().to_string();
    let cases: [(&[&str], &str); 5] = [
        (
            &["run", "--scenario", "exp2", "--key", "link.key"],
            "--key is for a machine",
        ),
        (&["run", "--scenario", "exp2", "--push-preset"], "--attach"),
        (
            &[
                "gantry-sim",
                "--controller",
                "--listen",
                "127.0.0.1:0",
                "--scenario",
                "exp2",
                "--drop-probability",
                "0.1",
            ],
            "--drop-probability",
        ),
        (
            &[
                "gantry-sim",
                "--listen",
                "127.0.0.1:0",
                "--scenario",
                "exp2",
                "--law",
                "vac",
            ],
            "--controller",
        ),
        (
            &[
                "run",
                "--scenario",
                "exp2",
                "--attach",
                &format!("udp://{nobody}"),
                "--startup-timeout-s",
                "0.3",
            ],
            "no status from the machine",
        ),
    ];
    for (args, named) in cases {
        let (code, stderr) = handoff(args);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(named), "{args:?} names {named}: {stderr}");
    }
}
