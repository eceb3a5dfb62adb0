//! The control thread's per-cycle work: apply the host's commands, step the loop (and its twins),
//! publish the tick, the event log's new entries and the status. The pacing around it is in
//! [`super::pacing`].

use std::time::Instant;

use crate::host::safety::FaultReason;
use crate::params::GainRamp;

use super::rig::{MAX_TWINS, Rig};
use super::timing::{JitterHistogram, TimingStats};
use super::{Command, LoopStatus, Pace, RigEvent, Tick};
use crate::common::fixed_text::FaultText;

/// Tuning of the pacing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PacingConfig {
    /// The thread sleeps until this long before the deadline, then spins (sleep wakes late by
    /// the timer slack, typically 50–100 µs on Linux).
    pub spin_s: f64,
    /// How often the status is published (wall time).
    pub status_interval_s: f64,
    /// SCHED_FIFO priority to ask for (as ros2_control's controller manager does); `None` keeps
    /// the default scheduler. Without the permission the thread runs on at normal priority.
    pub realtime_priority: Option<i32>,
}

impl Default for PacingConfig {
    fn default() -> Self {
        Self {
            spin_s: 150.0e-6,
            status_interval_s: 0.05,
            realtime_priority: Some(50),
        }
    }
}

/// The control thread's state: everything it owns.
pub(super) struct ControlCore {
    pub(super) rig: Box<Rig>,
    generation: u64,
    commands: rtrb::Consumer<Command>,
    pub(super) ticks: rtrb::Producer<Tick>,
    status: rtrb::Producer<LoopStatus>,
    retired: rtrb::Producer<Box<Rig>>,
    events: rtrb::Producer<RigEvent>,
    /// Entries of the main loop's event log already forwarded.
    events_seen: u64,
    dropped_events: u64,
    ramp: Option<GainRamp>,
    paused: bool,
    /// Samples still to run while paused ([`Command::Step`]).
    steps_requested: u32,
    finished: bool,
    pub(super) pace: Pace,
    pub(super) config: PacingConfig,
    pub(super) jitter: JitterHistogram,
    pub(super) timing: TimingStats,
    timing_since: Instant,
    dropped_ticks: u64,
    commands_applied: u64,
    pub(super) pace_changed: bool,
    pub(super) realtime_priority: bool,
}

/// The control thread's ends of the queues to and from the host.
pub(super) struct ThreadEnds {
    pub(super) commands: rtrb::Consumer<Command>,
    pub(super) ticks: rtrb::Producer<Tick>,
    pub(super) status: rtrb::Producer<LoopStatus>,
    pub(super) retired: rtrb::Producer<Box<Rig>>,
    pub(super) events: rtrb::Producer<RigEvent>,
}

impl ControlCore {
    pub(super) fn new(rig: Rig, ends: ThreadEnds, pace: Pace, config: PacingConfig) -> Self {
        Self {
            rig: Box::new(rig),
            generation: 0,
            commands: ends.commands,
            ticks: ends.ticks,
            status: ends.status,
            retired: ends.retired,
            events: ends.events,
            events_seen: 0,
            dropped_events: 0,
            ramp: None,
            paused: false,
            steps_requested: 0,
            finished: false,
            pace,
            config,
            jitter: JitterHistogram::new(),
            timing: TimingStats::default(),
            timing_since: Instant::now(),
            dropped_ticks: 0,
            commands_applied: 0,
            pace_changed: true,
            realtime_priority: false,
        }
    }

    fn apply(&mut self, command: Command) {
        self.commands_applied += 1;
        match command {
            Command::SetParams { params, ramp_s } => {
                let from = self.rig.main.params;
                if ramp_s > 0.0 {
                    self.ramp = Some(GainRamp::new(from, params, ramp_s));
                } else {
                    self.ramp = None;
                    self.rig.loops_following_params().for_each(|l| l.params = params);
                }
            }
            Command::SetPlant(plant) => {
                let rig = &mut *self.rig;
                for mailbox in rig
                    .main_plant
                    .iter_mut()
                    .chain(rig.twins.iter_mut().map(|t| &mut t.plant))
                {
                    let _ = mailbox.push(plant);
                }
            }
            Command::SetHand(hand) => self.rig.loops().for_each(|l| l.backend_mut().set_hand(&hand)),
            Command::ToggleMode => self.rig.loops().for_each(|l| l.toggle_mode()),
            Command::RequestMode(mode) => self.rig.loops().for_each(|l| l.request_mode(mode)),
            Command::SetPaused(paused) => {
                self.paused = paused;
                self.steps_requested = 0;
                if !paused {
                    self.finished = false;
                    self.rig.stop_at_s = self.rig.stop_at_s.filter(|&t| t > self.rig.main.time_s());
                }
                self.pace_changed = true;
            }
            Command::Step { samples } => self.steps_requested = self.steps_requested.saturating_add(samples),
            Command::SetPace(pace) => {
                self.pace = match pace {
                    Pace::RealTime { speed } => Pace::RealTime {
                        speed: speed.clamp(Pace::MIN_SPEED, Pace::MAX_SPEED),
                    },
                    Pace::AsFastAsPossible => Pace::AsFastAsPossible,
                };
                self.pace_changed = true;
                self.reset_timing();
            }
            Command::EmergencyStop => self.rig.loops().for_each(|l| l.trip(FaultReason::EmergencyStop)),
            Command::TarePayload => self.rig.loops().for_each(|l| l.tare_payload()),
            Command::ResetFault => self.rig.loops().for_each(|l| l.reset_fault()),
            Command::ResetTimingStats => self.reset_timing(),
            Command::Replace(rig) => {
                let old = std::mem::replace(&mut self.rig, rig);
                // Dropping a rig frees memory and closes sockets: the host does it. The host sends
                // no more replacements than the retired queue holds, so the push has a slot.
                let pushed = self.retired.push(old);
                debug_assert!(pushed.is_ok(), "the host keeps a slot for every retired rig");
                self.generation += 1;
                self.events_seen = 0;
                self.ramp = None;
                self.finished = false;
                self.pace_changed = true;
            }
        }
    }

    fn reset_timing(&mut self) {
        self.jitter.clear();
        self.timing = TimingStats::default();
        self.timing_since = Instant::now();
    }

    pub(super) fn drain_commands(&mut self) {
        let mut any = false;
        while let Ok(command) = self.commands.pop() {
            self.apply(command);
            any = true;
        }
        if any {
            self.forward_events();
        }
    }

    /// Sends the main loop's new event-log entries to the host (no allocation: `Copy` values
    /// into a preallocated ring).
    fn forward_events(&mut self) {
        let log = self.rig.main.events();
        if log.total() == self.events_seen {
            return;
        }
        for event in log.since(self.events_seen) {
            let tagged = RigEvent {
                rig_generation: self.generation,
                event: *event,
            };
            if self.events.push(tagged).is_err() {
                self.dropped_events += 1;
            }
        }
        self.events_seen = log.total();
    }

    /// True when the loop should step now (running, or a single step was asked for).
    pub(super) fn wants_step(&self) -> bool {
        !self.paused || self.steps_requested > 0
    }

    fn advance_ramp(&mut self) {
        let Some(ramp) = &mut self.ramp else { return };
        let (params, arrived) = ramp.advance(self.rig.main.params.sample_time_s);
        if arrived {
            self.ramp = None;
        }
        self.rig.loops_following_params().for_each(|l| l.params = params);
    }

    /// One control sample of the main loop and its twins, published as a tick.
    pub(super) fn step(&mut self) {
        self.steps_requested = self.steps_requested.saturating_sub(1);
        self.advance_ramp();
        let result = self.rig.main.step();
        self.forward_events();
        let rig = &mut *self.rig;
        // A backend error has already latched a fault stop in the loop; the sample of a failed
        // step is not published (the fault shows in the status and the event log).
        let Ok(main) = result else { return };
        let main_stationary = rig.main.controller.is_stationary(&rig.main.params);
        let mut twins = [None; MAX_TWINS];
        for (slot, twin) in twins.iter_mut().zip(rig.twins.iter_mut()) {
            *slot = twin.control.step().ok();
        }
        let tick = Tick {
            rig_generation: self.generation,
            main,
            main_stationary,
            twins,
        };
        if self.ticks.push(tick).is_err() {
            self.dropped_ticks += 1;
        }
        if rig.stop_at_s.is_some_and(|t| rig.main.time_s() >= t - 1e-9) {
            self.paused = true;
            self.finished = true;
        }
    }

    pub(super) fn publish_status(&mut self) {
        let rig = &self.rig;
        self.timing.period_error_p50_s = self.jitter.quantile_s(0.50);
        self.timing.period_error_p99_s = self.jitter.quantile_s(0.99);
        self.timing.period_error_max_s = self.jitter.max_s;
        self.timing.periods = self.jitter.count;
        self.timing.wall_s = self.timing_since.elapsed().as_secs_f64();
        let status = LoopStatus {
            rig_generation: self.generation,
            sim_time_s: rig.main.time_s(),
            steps: (rig.main.time_s() / rig.main.params.sample_time_s).round() as u64,
            paused: self.paused,
            finished: self.finished,
            pace: Some(self.pace),
            timing: self.timing,
            dropped_ticks: self.dropped_ticks,
            commands_applied: self.commands_applied,
            fault: rig.main.fault(),
            requested_mode: rig.main.requested_mode(),
            ramping: self.ramp.is_some(),
            params: Some(rig.main.params),
            self_clocked: rig.main.backend().is_self_clocked(),
            health: rig.main.backend().health(),
            realtime_priority: self.realtime_priority,
            dropped_events: self.dropped_events,
            // Formatted into the fixed buffer: no allocation on the control thread.
            backend_fault_text: rig
                .main
                .last_backend_fault()
                .map(|e| FaultText::from_fmt(format_args!("{e}"))),
        };
        let _ = self.status.push(status);
    }
}
