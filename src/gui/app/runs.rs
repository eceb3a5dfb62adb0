//! What the app runs: the interactive gantry, a demo scenario (either with compared twins), or
//! a machine over the UDP link, and how a run is started, connected and handed back.

use std::time::{Duration, Instant};

use handoff::common::axes::Axes;
use handoff::common::signals::HandInput;
use handoff::control::ControllerKind;
use handoff::eval::delay_tolerance::{DelayTolerance, delay_tolerance};
use handoff::host::backend::Backend as _;
use handoff::host::control_loop::ControlLoop;
use handoff::link::udp::UdpBackend;
use handoff::runtime::{Command, Pace, Rig};
use handoff::sim::gantry::{Operator, SimulatedGantry};
use handoff::sim::plant::PlantParams;
use handoff::sim::scenario::{RunSetup, Scenario};

use super::{HandoffApp, START_POSITION_M};
use crate::gui::panels::commands::RunKind;
use crate::gui::panels::compare::normalized;
use crate::gui::panels::hand_view::HandView;
use crate::gui::panels::settings::Settings;

/// How long a disconnect waits for the control thread to hand back the link's rig (its socket
/// holds the local address). The thread sees the command after its current `read`, which waits
/// at most the watchdog, or the startup timeout before the first packet.
const RELEASE_TIMEOUT: Duration = Duration::from_secs(4);

/// The simulated gantry at rest above the platform, moved only by the virtual hand.
pub(super) fn interactive_gantry(plant: PlantParams, dt: f64) -> SimulatedGantry {
    SimulatedGantry::new(
        plant,
        Axes::from(START_POSITION_M),
        1,
        Operator::Interactive(HandInput::RELEASED),
        dt,
    )
}

/// The scenario of demo `id`: its shipped file with the demo's overrides (a demo's id is its
/// file for the paper's experiments).
pub(super) fn demo_scenario(id: &str) -> Result<Scenario, String> {
    let demo = crate::gui::panels::demo::demo(id);
    let scenario = Scenario::shipped(demo.map_or(id, |d| d.file)).map_err(|e| e.to_string())?;
    let mut setup = RunSetup {
        preset: handoff::params::Preset::paper(),
        scenario,
    };
    let overrides = demo.map_or(&[][..], |d| d.overrides);
    setup
        .set_all(overrides.iter().map(|a| ("demo", *a)))
        .map_err(|e| format!("demo {id}: {e}"))?;
    Ok(setup.scenario)
}

/// The pace the settings ask for (the speed clamped to what the runtime accepts).
pub(super) fn pace_of(settings: &Settings) -> Pace {
    if settings.as_fast_as_possible {
        Pace::AsFastAsPossible
    } else {
        Pace::RealTime {
            speed: settings.speed.clamp(Pace::MIN_SPEED, Pace::MAX_SPEED),
        }
    }
}

impl HandoffApp {
    pub(super) fn build_rig(&self) -> Result<(Rig, PlantParams), String> {
        let dt = self.params.sample_time_s;
        match &self.run {
            RunKind::Interactive => {
                let mut rig = Rig::simulated(
                    interactive_gantry(self.plant, dt),
                    ControllerKind::Proposed,
                    self.params,
                );
                for compared in normalized(&self.settings.compare) {
                    rig = rig.with_twin(
                        interactive_gantry(self.plant, dt),
                        compared.kind(),
                        compared.own_params(),
                    );
                }
                Ok((rig, self.plant_reference))
            }
            RunKind::Demo(name) => {
                let scenario = demo_scenario(name)?;
                let mut rig = Rig::simulated(
                    SimulatedGantry::from_scenario(&scenario, dt),
                    ControllerKind::Proposed,
                    self.params,
                )
                .with_stop_at(Some(scenario.duration_s));
                for compared in normalized(&self.settings.compare) {
                    let gantry = SimulatedGantry::from_scenario(&scenario, dt);
                    rig = rig.with_twin(gantry, compared.kind(), compared.own_params());
                }
                Ok((rig, scenario.plant))
            }
            RunKind::Link(_) => Err("a link is connected with Connect, not rebuilt".into()),
        }
    }

    /// Hands the current rig back to the simulated gantry and waits until the control thread
    /// has retired the old one and it is dropped here (closing a link's socket, so its local
    /// address can be bound again).
    pub(super) fn release_link(&mut self) {
        let rig = Rig::simulated(
            interactive_gantry(self.plant, self.params.sample_time_s),
            ControllerKind::Proposed,
            self.params,
        );
        self.send(Command::Replace(Box::new(rig)));
        self.force_bias = None;
        let started = Instant::now();
        while started.elapsed() < RELEASE_TIMEOUT {
            if self.runtime.is_manual() {
                self.runtime.step_manually(0);
            }
            if self.runtime.drop_retired_rigs() > 0 {
                return;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        self.error("the control thread did not hand back the link in time");
    }

    /// Connects the UDP link from the form and hands it to the control thread.
    pub(super) fn connect_link(&mut self) {
        if self.settings.link.attach {
            self.attach_to_machine();
            return;
        }
        let mut config = match self.settings.link.config(self.params.sample_time_s) {
            Ok(config) => config,
            Err(e) => {
                self.link_error = Some(e);
                return;
            }
        };
        let key = match self.settings.link.key() {
            Ok(key) => key,
            Err(e) => {
                self.link_error = Some(e);
                return;
            }
        };
        // The delay these gains tolerate, as `handoff run --backend` finds it: commands that
        // reach the machine later than that stop the loop, naming the delay.
        let tolerance = match link_delay_tolerance(&self.params) {
            Ok(tolerance) => tolerance,
            Err(e) => {
                self.link_error = Some(e);
                return;
            }
        };
        config.max_command_delay_samples = Some(tolerance.link_samples());
        let authenticated = key.is_some();
        if matches!(self.run, RunKind::Link(_)) {
            self.release_link();
        }
        match UdpBackend::connect(config) {
            Ok(backend) => {
                let backend = match key {
                    Some(key) => backend.with_key(key),
                    None => backend,
                };
                let description = backend.describe();
                self.force_bias = Some(backend.force_bias_request());
                let rig = Rig::new(ControlLoop::new(
                    Box::new(backend),
                    ControllerKind::Proposed,
                    self.params,
                ));
                self.run = RunKind::Link(description.clone());
                self.link_error = None;
                self.compared.clear();
                self.start_run(rig);
                self.info(format!(
                    "connected to {description}{}: waiting for state packets (fault stop after {:.1} s without one; \
                     commands more than {} samples late stop the loop, what these gains tolerate on Exp2)",
                    if authenticated {
                        ", authenticated"
                    } else {
                        ", not authenticated"
                    },
                    config.startup_timeout_s,
                    tolerance.link_samples()
                ));
            }
            Err(e) => {
                self.link_error = Some(e.to_string());
                if matches!(self.run, RunKind::Link(_)) {
                    self.run = RunKind::Interactive;
                }
            }
        }
    }

    /// Hands a fresh rig to the control thread: a new run, from a released hand, not paused.
    pub(super) fn start_run(&mut self, rig: Rig) {
        self.hand_view = HandView::default();
        self.last_hand = HandInput::RELEASED;
        self.send(Command::Replace(Box::new(rig)));
        if self.paused {
            self.paused = false;
            self.send(Command::SetPaused(false));
        }
    }

    pub fn is_link(&self) -> bool {
        matches!(self.run, RunKind::Link(_))
    }
}

/// The command delay `params` tolerate: Exp2 simulated with the plant's actuation delay raised
/// until it is not stable ([`handoff::eval::delay_tolerance`]): at most eight Exp2 runs, tens of
/// milliseconds each in a release build.
fn link_delay_tolerance(params: &handoff::params::ControllerParams) -> Result<DelayTolerance, String> {
    let mut preset = handoff::params::Preset::paper();
    preset.controller = *params;
    let scenario = Scenario::shipped("exp2.json").map_err(|e| e.to_string())?;
    delay_tolerance(&RunSetup { preset, scenario }, ControllerKind::Proposed).map_err(|e| e.to_string())
}
