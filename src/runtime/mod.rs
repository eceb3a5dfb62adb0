//! The real-time control thread that hosts a [`ControlLoop`] for the GUI (and any other host that
//! must not slow the loop down).
//!
//! The thread owns the loop. A host talks to it through three lock-free SPSC queues (rtrb):
//! [`Command`]s in, drained once per cycle before the step; [`Tick`]s (every sample) and
//! [`LoopStatus`] (a few per second of wall time) out. Neither side ever waits on the other: a
//! full command queue refuses the command at the sender, a full tick queue drops the sample and
//! counts it. A whole parameter set travels as one value and is applied at one step boundary.
//!
//! Pacing follows ros2_control's controller manager: a fixed deadline advanced by the period,
//! a sleep until shortly before it and a short spin to it; a step that ends past the next deadline
//! is an overrun, and whole periods that passed without a step are missed steps (skipped, not
//! caught up in a burst). The period error |actual − nominal period| goes into a fixed histogram,
//! so p50/p99 cost no allocation. A self-clocked backend (the real machine) sets the pace itself
//! in `read`, and the thread then never sleeps.
//!
//! Nothing on the control thread allocates per step: commands, samples and parameter sets are
//! `Copy` values in preallocated rings. Replacing the whole rig (reset, a demo scenario, compare
//! mode) is the one exception: the new rig arrives boxed and the old one is sent back to the host
//! to be dropped there.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::backend::sim::SimulatedGantry;
use crate::backend::{Backend, BackendFault, LinkHealth};
use crate::control::{ControllerKind, Mode};
use crate::control_loop::{ControlLoop, LoopEvent, Sample};
use crate::params::{CONTROLLER_SPECS, ControllerParams};
use crate::plant::{HandInput, PlantParams, PlantTruth};
use crate::safety::{Fault, FaultReason};
use crate::signals::{ActuatorCommand, Measurement};

/// How fast the loop runs relative to the wall clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pace {
    /// Simulated time runs at `speed` × wall time (0.1 to 4); the wall period is T / speed.
    RealTime { speed: f64 },
    /// No sleeping at all (scripted runs); the loop waits only when the host falls behind reading.
    AsFastAsPossible,
}

impl Pace {
    pub const MIN_SPEED: f64 = 0.1;
    pub const MAX_SPEED: f64 = 4.0;
    pub const REAL_TIME: Pace = Pace::RealTime { speed: 1.0 };
}

/// What a host asks of the control thread. Plain values, so sending allocates nothing (hence the
/// large parameter-set variants, by design).
#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
pub enum Command {
    /// A new parameter set; the numeric fields ramp to it over `ramp_s` of simulated time
    /// (0 = at the next step), the others (roles, modes) apply at once.
    SetParams {
        params: ControllerParams,
        ramp_s: f64,
    },
    /// New plant and environment knobs for the simulated gantry (and its twin).
    SetPlant(PlantParams),
    /// The virtual hand, for the main plant and its twin.
    SetHand(HandInput),
    ToggleMode,
    RequestMode(Mode),
    SetPaused(bool),
    /// One sample while paused.
    StepOnce,
    SetPace(Pace),
    EmergencyStop,
    ResetFault,
    /// Clears the jitter histogram and the overrun counters.
    ResetTimingStats,
    /// A fresh rig (reset, a demo scenario, compare mode). The old one comes back through
    /// [`Runtime::drop_retired_rigs`].
    Replace(Box<Rig>),
}

/// One sample of the main loop, and of the baseline twin in compare mode.
#[derive(Clone, Copy, Debug, Default)]
pub struct Tick {
    /// Counts rig replacements, so a host can tell that a new run has begun.
    pub rig_generation: u64,
    pub main: Sample,
    /// True when the main loop's motion command is stationary (ẋ_m ≈ 0, Theorem 1's condition).
    pub main_stationary: bool,
    pub ghost: Option<Sample>,
}

/// An entry of the main loop's event log (switch, fault stop, reset), tagged with the rig it
/// came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigEvent {
    pub rig_generation: u64,
    pub event: LoopEvent,
}

/// The |actual − nominal| period error histogram's resolution and range.
const JITTER_BIN_S: f64 = 1.0e-6;
const JITTER_BINS: usize = 50_000;

/// Statistics of the wall-clock period.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TimingStats {
    /// Periods measured.
    pub periods: u64,
    pub period_error_p50_s: f64,
    pub period_error_p99_s: f64,
    pub period_error_max_s: f64,
    /// Steps that ended after the next deadline.
    pub overruns: u64,
    /// Periods that passed with no step at all.
    pub missed_steps: u64,
    /// Longest time one cycle (commands + step + publishing) took.
    pub max_cycle_s: f64,
    /// Wall time the statistics cover.
    pub wall_s: f64,
}

/// What the control thread reports a few times per second.
#[derive(Clone, Copy, Debug, Default)]
pub struct LoopStatus {
    pub rig_generation: u64,
    pub sim_time_s: f64,
    pub steps: u64,
    pub paused: bool,
    /// The run reached the rig's `stop_at_s` and paused there.
    pub finished: bool,
    pub pace: Option<Pace>,
    pub timing: TimingStats,
    /// Samples the host did not read in time (tick queue full).
    pub dropped_ticks: u64,
    /// Commands applied so far (a test can wait for a command to land).
    pub commands_applied: u64,
    pub fault: Option<Fault>,
    pub requested_mode: Mode,
    /// Whether a gain ramp is in progress.
    pub ramping: bool,
    /// The parameters in force after the latest step (mid-ramp, a blend).
    pub params: Option<ControllerParams>,
    pub self_clocked: bool,
    pub health: Option<LinkHealth>,
    /// Whether the control thread got its real-time (SCHED_FIFO) priority.
    pub realtime_priority: bool,
    /// Event-log entries the host did not read in time (event queue full).
    pub dropped_events: u64,
    /// The backend's own words for the latest backend fault (e.g. the link's socket error), when
    /// the fault reason is [`FaultReason::Backend`]; a fixed-size copy so the status stays `Copy`.
    pub backend_fault_text: Option<FaultText>,
}

/// A short text in a fixed buffer (the status crosses a lock-free queue as plain data).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct FaultText {
    bytes: [u8; 120],
    len: u8,
}

impl FaultText {
    /// The first 120 bytes of `text` (cut at a character boundary).
    pub fn new(text: &str) -> Self {
        let mut len = text.len().min(120);
        while !text.is_char_boundary(len) {
            len -= 1;
        }
        let mut bytes = [0u8; 120];
        bytes[..len].copy_from_slice(&text.as_bytes()[..len]);
        Self { bytes, len: len as u8 }
    }

    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
    }
}

impl std::fmt::Debug for FaultText {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.as_str().fmt(f)
    }
}

impl std::fmt::Display for FaultText {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The simulated gantry with a mailbox for live plant knobs, so they can reach it without a
/// downcast of the boxed backend.
struct LiveGantry {
    gantry: SimulatedGantry,
    plant_updates: rtrb::Consumer<PlantParams>,
}

impl Backend for LiveGantry {
    fn describe(&self) -> String {
        self.gantry.describe()
    }
    fn read(&mut self) -> Result<Measurement, BackendFault> {
        while let Ok(params) = self.plant_updates.pop() {
            self.gantry.set_plant_params(params);
        }
        self.gantry.read()
    }
    fn write(&mut self, command: &ActuatorCommand) -> Result<(), BackendFault> {
        self.gantry.write(command)
    }
    fn set_hand(&mut self, hand: &HandInput) {
        self.gantry.set_hand(hand);
    }
    fn truth(&self) -> Option<PlantTruth> {
        self.gantry.truth()
    }
}

/// One loop to run, with an optional baseline twin that gets the same hand and mode requests.
pub struct Rig {
    main: ControlLoop,
    main_plant: Option<rtrb::Producer<PlantParams>>,
    ghost: Option<ControlLoop>,
    ghost_plant: Option<rtrb::Producer<PlantParams>>,
    /// Pause when the main loop's simulated time reaches this (the end of a scenario).
    pub stop_at_s: Option<f64>,
}

impl std::fmt::Debug for Rig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Rig")
            .field("main", &self.main.controller.kind)
            .field("ghost", &self.ghost.as_ref().map(|g| g.controller.kind))
            .field("stop_at_s", &self.stop_at_s)
            .finish()
    }
}

fn live_gantry(gantry: SimulatedGantry) -> (Box<dyn Backend>, rtrb::Producer<PlantParams>) {
    let (producer, consumer) = rtrb::RingBuffer::new(8);
    let backend = LiveGantry {
        gantry,
        plant_updates: consumer,
    };
    (Box::new(backend), producer)
}

impl Rig {
    /// A rig over any backend (the hardware link).
    pub fn new(main: ControlLoop) -> Self {
        Self {
            main,
            main_plant: None,
            ghost: None,
            ghost_plant: None,
            stop_at_s: None,
        }
    }

    /// A rig on the simulated gantry, whose plant knobs can change live.
    pub fn simulated(gantry: SimulatedGantry, kind: ControllerKind, params: ControllerParams) -> Self {
        let (backend, plant) = live_gantry(gantry);
        Self {
            main_plant: Some(plant),
            ..Self::new(ControlLoop::new(backend, kind, params))
        }
    }

    /// Adds a baseline controller on a twin plant (compare mode).
    pub fn with_ghost(mut self, gantry: SimulatedGantry, kind: ControllerKind) -> Self {
        let (backend, plant) = live_gantry(gantry);
        self.ghost = Some(ControlLoop::new(backend, kind, self.main.params));
        self.ghost_plant = Some(plant);
        self
    }

    pub fn with_stop_at(mut self, stop_at_s: Option<f64>) -> Self {
        self.stop_at_s = stop_at_s;
        self
    }

    pub fn main(&self) -> &ControlLoop {
        &self.main
    }

    pub fn ghost(&self) -> Option<&ControlLoop> {
        self.ghost.as_ref()
    }

    fn loops(&mut self) -> impl Iterator<Item = &mut ControlLoop> {
        std::iter::once(&mut self.main).chain(self.ghost.as_mut())
    }
}

/// A gain ramp in progress: blends every numeric field from `from` to `to`.
#[derive(Clone, Copy, Debug)]
struct Ramp {
    from: ControllerParams,
    to: ControllerParams,
    elapsed_s: f64,
    duration_s: f64,
}

/// Fixed-size histogram of the period error.
struct JitterHistogram {
    bins: Vec<u32>,
    count: u64,
    max_s: f64,
}

impl JitterHistogram {
    fn new() -> Self {
        Self {
            bins: vec![0; JITTER_BINS + 1],
            count: 0,
            max_s: 0.0,
        }
    }

    fn clear(&mut self) {
        self.bins.iter_mut().for_each(|b| *b = 0);
        self.count = 0;
        self.max_s = 0.0;
    }

    fn add(&mut self, error_s: f64) {
        let bin = ((error_s / JITTER_BIN_S) as usize).min(JITTER_BINS);
        self.bins[bin] = self.bins[bin].saturating_add(1);
        self.count += 1;
        self.max_s = self.max_s.max(error_s);
    }

    /// Upper edge of the bin holding the `fraction` quantile.
    fn quantile_s(&self, fraction: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = (fraction * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (index, &n) in self.bins.iter().enumerate() {
            seen += n as u64;
            if seen >= rank {
                return ((index + 1) as f64 * JITTER_BIN_S).min(self.max_s);
            }
        }
        self.max_s
    }
}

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

/// Queue sizes. The tick queue holds 8 s of samples at 1× (16 384 at 2 ms), so a GUI frame that
/// stalls for seconds loses nothing.
const COMMAND_CAPACITY: usize = 256;
const TICK_CAPACITY: usize = 16_384;
const STATUS_CAPACITY: usize = 64;
const RETIRED_CAPACITY: usize = 16;
const EVENT_CAPACITY: usize = 1024;

/// The control thread's state: everything it owns.
struct ControlCore {
    rig: Box<Rig>,
    generation: u64,
    commands: rtrb::Consumer<Command>,
    ticks: rtrb::Producer<Tick>,
    status: rtrb::Producer<LoopStatus>,
    retired: rtrb::Producer<Box<Rig>>,
    events: rtrb::Producer<RigEvent>,
    /// Entries of the main loop's event log already forwarded.
    events_seen: u64,
    dropped_events: u64,
    ramp: Option<Ramp>,
    paused: bool,
    step_requested: bool,
    finished: bool,
    pace: Pace,
    config: PacingConfig,
    jitter: JitterHistogram,
    timing: TimingStats,
    timing_since: Instant,
    dropped_ticks: u64,
    commands_applied: u64,
    pace_changed: bool,
    realtime_priority: bool,
}

impl ControlCore {
    fn apply(&mut self, command: Command) {
        self.commands_applied += 1;
        match command {
            Command::SetParams { params, ramp_s } => {
                let from = self.rig.main.params;
                if ramp_s > 0.0 {
                    self.ramp = Some(Ramp {
                        from,
                        to: params,
                        elapsed_s: 0.0,
                        duration_s: ramp_s,
                    });
                } else {
                    self.ramp = None;
                    self.rig.loops().for_each(|l| l.params = params);
                }
            }
            Command::SetPlant(plant) => {
                let rig = &mut *self.rig;
                for mailbox in rig.main_plant.iter_mut().chain(rig.ghost_plant.iter_mut()) {
                    let _ = mailbox.push(plant);
                }
            }
            Command::SetHand(hand) => self.rig.loops().for_each(|l| l.backend_mut().set_hand(&hand)),
            Command::ToggleMode => self.rig.loops().for_each(|l| l.toggle_mode()),
            Command::RequestMode(mode) => self.rig.loops().for_each(|l| l.request_mode(mode)),
            Command::SetPaused(paused) => {
                self.paused = paused;
                if !paused {
                    self.finished = false;
                    self.rig.stop_at_s = self.rig.stop_at_s.filter(|&t| t > self.rig.main.time_s());
                }
                self.pace_changed = true;
            }
            Command::StepOnce => self.step_requested = true,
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
            Command::ResetFault => self.rig.loops().for_each(|l| l.reset_fault()),
            Command::ResetTimingStats => self.reset_timing(),
            Command::Replace(rig) => {
                let old = std::mem::replace(&mut self.rig, rig);
                // Dropping a rig frees memory; leave that to the host. If its queue is full the
                // rig is dropped here, which only costs time at a reset.
                let _ = self.retired.push(old);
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

    fn drain_commands(&mut self) {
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
    fn wants_step(&self) -> bool {
        !self.paused || self.step_requested
    }

    fn advance_ramp(&mut self) {
        let Some(ramp) = &mut self.ramp else { return };
        ramp.elapsed_s += self.rig.main.params.sample_time_s;
        let fraction = ramp.elapsed_s / ramp.duration_s;
        let params = crate::spec::blend(&ramp.from, &ramp.to, fraction, CONTROLLER_SPECS);
        if fraction >= 1.0 {
            self.ramp = None;
        }
        self.rig.loops().for_each(|l| l.params = params);
    }

    /// One control sample of the main loop and its twin, published as a tick.
    fn step(&mut self) {
        self.step_requested = false;
        self.advance_ramp();
        let result = self.rig.main.step();
        self.forward_events();
        let rig = &mut *self.rig;
        // A backend error has already latched a fault stop in the loop; the sample of a failed
        // step is not published (the fault shows in the status and the event log).
        let Ok(main) = result else { return };
        let main_stationary = rig.main.controller.is_stationary(&rig.main.params);
        let ghost = rig.ghost.as_mut().and_then(|g| g.step().ok());
        let tick = Tick {
            rig_generation: self.generation,
            main,
            main_stationary,
            ghost,
        };
        if self.ticks.push(tick).is_err() {
            self.dropped_ticks += 1;
        }
        if rig.stop_at_s.is_some_and(|t| rig.main.time_s() >= t - 1e-9) {
            self.paused = true;
            self.finished = true;
        }
    }

    fn publish_status(&mut self) {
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
            backend_fault_text: rig.main.last_backend_fault().map(|e| {
                // Formatting into a stack buffer: no allocation on the control thread.
                let mut buffer = StackText::default();
                let _ = std::fmt::Write::write_fmt(&mut buffer, format_args!("{e}"));
                FaultText::new(buffer.as_str())
            }),
        };
        let _ = self.status.push(status);
    }

    /// The thread's loop: pacing around [`Self::step`].
    fn run(mut self, shutdown: &AtomicBool) {
        if let Some(priority) = self.config.realtime_priority {
            self.realtime_priority = set_realtime_priority(priority);
        }
        let mut deadline = Instant::now();
        let mut last_start: Option<Instant> = None;
        let mut last_status = Instant::now();
        while !shutdown.load(Ordering::Relaxed) {
            self.drain_commands();
            if last_status.elapsed().as_secs_f64() >= self.config.status_interval_s {
                self.publish_status();
                last_status = Instant::now();
            }
            if !self.wants_step() {
                std::thread::sleep(Duration::from_millis(1));
                last_start = None;
                continue;
            }
            if std::mem::take(&mut self.pace_changed) {
                deadline = Instant::now();
                last_start = None;
            }
            let self_clocked = self.rig.main.backend().is_self_clocked();
            let sample_time_s = self.rig.main.params.sample_time_s;
            match self.pace {
                Pace::AsFastAsPossible if !self_clocked => {
                    // Not real time: wait for the host rather than drop its samples.
                    while self.ticks.slots() == 0 && !shutdown.load(Ordering::Relaxed) {
                        std::thread::sleep(Duration::from_millis(1));
                    }
                    self.step();
                    last_start = None;
                }
                Pace::RealTime { speed } if !self_clocked => {
                    let period = Duration::from_secs_f64(sample_time_s / speed);
                    sleep_until(deadline, self.config.spin_s);
                    let start = Instant::now();
                    self.record_period(last_start, start, period);
                    last_start = Some(start);
                    self.step();
                    let end = Instant::now();
                    self.timing.max_cycle_s = self.timing.max_cycle_s.max((end - start).as_secs_f64());
                    deadline += period;
                    if end > deadline {
                        self.timing.overruns += 1;
                        let behind = (end - deadline).as_secs_f64();
                        let missed = (behind / period.as_secs_f64()).floor() as u32;
                        if missed > 0 {
                            self.timing.missed_steps += missed as u64;
                            deadline += period * missed;
                        }
                    }
                }
                _ => {
                    // The machine sets the pace: `read` blocks until its next state packet.
                    let start = Instant::now();
                    self.record_period(last_start, start, Duration::from_secs_f64(sample_time_s));
                    last_start = Some(start);
                    self.step();
                }
            }
        }
    }

    fn record_period(&mut self, last_start: Option<Instant>, start: Instant, nominal: Duration) {
        if let Some(previous) = last_start {
            let actual = (start - previous).as_secs_f64();
            self.jitter.add((actual - nominal.as_secs_f64()).abs());
        }
    }
}

/// A fixed buffer that `write!` can format into (the text is cut when it is full).
struct StackText {
    bytes: [u8; 120],
    len: usize,
}

impl Default for StackText {
    fn default() -> Self {
        Self {
            bytes: [0; 120],
            len: 0,
        }
    }
}

impl StackText {
    fn as_str(&self) -> &str {
        std::str::from_utf8(&self.bytes[..self.len]).unwrap_or("")
    }
}

impl std::fmt::Write for StackText {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let mut take = s.len().min(self.bytes.len() - self.len);
        while !s.is_char_boundary(take) {
            take -= 1;
        }
        self.bytes[self.len..self.len + take].copy_from_slice(&s.as_bytes()[..take]);
        self.len += take;
        Ok(())
    }
}

/// Asks for SCHED_FIFO at `priority` for the calling thread; false when not permitted.
#[cfg(target_os = "linux")]
fn set_realtime_priority(priority: i32) -> bool {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: plain system call on the current thread with a valid parameter block.
    unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) == 0 }
}

#[cfg(not(target_os = "linux"))]
fn set_realtime_priority(_priority: i32) -> bool {
    false
}

/// Sleeps until `spin_s` before `deadline`, then spins to it.
fn sleep_until(deadline: Instant, spin_s: f64) {
    let now = Instant::now();
    if deadline <= now {
        return;
    }
    let remaining = deadline - now;
    let spin = Duration::from_secs_f64(spin_s);
    if remaining > spin {
        std::thread::sleep(remaining - spin);
    }
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

/// The host's end: the queues to and from the control thread.
pub struct Runtime {
    commands: rtrb::Producer<Command>,
    ticks: rtrb::Consumer<Tick>,
    status: rtrb::Consumer<LoopStatus>,
    retired: rtrb::Consumer<Box<Rig>>,
    events: rtrb::Consumer<RigEvent>,
    latest: LoopStatus,
    shutdown: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// In manual mode the core lives here and the host steps it ([`Runtime::step_manually`]).
    manual: Option<Box<ControlCore>>,
}

impl Runtime {
    /// Starts the control thread, paced by the clock at `pace`.
    pub fn spawn(rig: Rig, pace: Pace, config: PacingConfig) -> std::io::Result<Self> {
        let (mut runtime, core) = Self::parts(rig, pace, config);
        let shutdown = runtime.shutdown.clone();
        let thread = std::thread::Builder::new()
            .name("handoff-control".into())
            .spawn(move || core.run(&shutdown))?;
        runtime.thread = Some(thread);
        Ok(runtime)
    }

    /// A runtime without a thread: the host steps it synchronously (tests, headless tools).
    pub fn manual(rig: Rig) -> Self {
        let (mut runtime, core) = Self::parts(rig, Pace::AsFastAsPossible, PacingConfig::default());
        runtime.manual = Some(Box::new(core));
        runtime
    }

    fn parts(rig: Rig, pace: Pace, config: PacingConfig) -> (Self, ControlCore) {
        let (command_tx, command_rx) = rtrb::RingBuffer::new(COMMAND_CAPACITY);
        let (tick_tx, tick_rx) = rtrb::RingBuffer::new(TICK_CAPACITY);
        let (status_tx, status_rx) = rtrb::RingBuffer::new(STATUS_CAPACITY);
        let (retired_tx, retired_rx) = rtrb::RingBuffer::new(RETIRED_CAPACITY);
        let (event_tx, event_rx) = rtrb::RingBuffer::new(EVENT_CAPACITY);
        let core = ControlCore {
            rig: Box::new(rig),
            generation: 0,
            commands: command_rx,
            ticks: tick_tx,
            status: status_tx,
            retired: retired_tx,
            events: event_tx,
            events_seen: 0,
            dropped_events: 0,
            ramp: None,
            paused: false,
            step_requested: false,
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
        };
        let runtime = Self {
            commands: command_tx,
            ticks: tick_rx,
            status: status_rx,
            retired: retired_rx,
            events: event_rx,
            latest: LoopStatus::default(),
            shutdown: Arc::new(AtomicBool::new(false)),
            thread: None,
            manual: None,
        };
        (runtime, core)
    }

    /// Sends a command without waiting. A full queue gives the command back.
    #[allow(clippy::result_large_err)]
    pub fn send(&mut self, command: Command) -> Result<(), Command> {
        self.commands.push(command).map_err(|rtrb::PushError::Full(c)| c)
    }

    /// Hands every tick received since the last call to `each`.
    pub fn drain_ticks(&mut self, mut each: impl FnMut(&Tick)) -> usize {
        // Reading the status here too keeps its queue from filling with old reports.
        self.status();
        let mut n = 0;
        while let Ok(tick) = self.ticks.pop() {
            each(&tick);
            n += 1;
        }
        n
    }

    /// The latest status (reads whatever arrived since the last call).
    pub fn status(&mut self) -> &LoopStatus {
        while let Ok(status) = self.status.pop() {
            self.latest = status;
        }
        &self.latest
    }

    /// Hands every event-log entry of the main loop received since the last call to `each`.
    pub fn drain_events(&mut self, mut each: impl FnMut(&RigEvent)) -> usize {
        let mut n = 0;
        while let Ok(event) = self.events.pop() {
            each(&event);
            n += 1;
        }
        n
    }

    /// Drops, on the host's thread, the rigs that [`Command::Replace`] retired; returns how many.
    /// (Dropping a rig closes its backend, e.g. the link's socket.)
    pub fn drop_retired_rigs(&mut self) -> usize {
        let mut n = 0;
        while self.retired.pop().is_ok() {
            n += 1;
        }
        n
    }

    pub fn is_manual(&self) -> bool {
        self.manual.is_some()
    }

    /// Manual mode: applies pending commands, then runs up to `steps` samples (fewer if the run
    /// is paused; a requested single step still runs) and publishes the status.
    pub fn step_manually(&mut self, steps: usize) {
        let Some(core) = self.manual.as_mut() else { return };
        core.drain_commands();
        for _ in 0..steps {
            if !core.wants_step() || core.ticks.slots() == 0 {
                break;
            }
            core.step();
            core.drain_commands();
        }
        core.publish_status();
    }

    /// Manual mode: the rig, to inspect in tests.
    pub fn manual_rig(&self) -> Option<&Rig> {
        self.manual.as_ref().map(|c| &*c.rig)
    }
}

impl Drop for Runtime {
    fn drop(&mut self) {
        self.shutdown.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::axes::Axes;
    use crate::backend::sim::Operator;

    fn rig() -> Rig {
        let params = ControllerParams::paper();
        let gantry = SimulatedGantry::new(
            PlantParams::default(),
            Axes::new(0.4, 0.3, 0.15),
            1,
            Operator::Interactive(HandInput::RELEASED),
            params.sample_time_s,
        );
        Rig::simulated(gantry, ControllerKind::Proposed, params)
    }

    #[test]
    fn the_histogram_quantiles_bound_the_errors() {
        let mut h = JitterHistogram::new();
        for i in 0..100 {
            h.add(i as f64 * 1e-6);
        }
        assert!((h.quantile_s(0.5) - 50e-6).abs() <= 1.01e-6, "{}", h.quantile_s(0.5));
        assert!((h.quantile_s(0.99) - 99e-6).abs() <= 1.01e-6);
        assert_eq!(h.max_s, 99e-6);
    }

    #[test]
    fn manual_steps_publish_one_tick_per_sample() {
        let mut runtime = Runtime::manual(rig());
        runtime.step_manually(10);
        let mut times = Vec::new();
        runtime.drain_ticks(|t| times.push(t.main.time_s));
        assert_eq!(times.len(), 10);
        assert!((times[9] - 9.0 * 0.002).abs() < 1e-12);
        assert_eq!(runtime.status().steps, 10);
    }

    #[test]
    fn a_parameter_set_ramps_to_its_target() {
        let mut runtime = Runtime::manual(rig());
        let mut target = ControllerParams::paper();
        target.outer.damping_base_ns_per_m.x = 380.0;
        runtime
            .send(Command::SetParams {
                params: target,
                ramp_s: 0.1,
            })
            .unwrap();
        runtime.step_manually(25);
        let mid = runtime.status().params.unwrap().outer.damping_base_ns_per_m.x;
        assert!((mid - 280.0).abs() < 1e-9, "half way through the ramp: {mid}");
        runtime.step_manually(30);
        assert_eq!(runtime.status().params.unwrap(), target);
        assert!(!runtime.status().ramping);
    }

    #[test]
    fn pause_holds_the_loop_and_step_once_advances_one_sample() {
        let mut runtime = Runtime::manual(rig());
        runtime.send(Command::SetPaused(true)).unwrap();
        runtime.step_manually(10);
        assert_eq!(runtime.status().steps, 0);
        runtime.send(Command::StepOnce).unwrap();
        runtime.step_manually(10);
        assert_eq!(runtime.status().steps, 1);
    }

    #[test]
    fn fault_stops_and_resets_reach_the_host_as_events() {
        use crate::control_loop::LoopEventKind;
        let mut runtime = Runtime::manual(rig());
        runtime.step_manually(5);
        runtime.send(Command::EmergencyStop).unwrap();
        runtime.step_manually(5);
        assert_eq!(runtime.status().fault.unwrap().reason, FaultReason::EmergencyStop);
        runtime.send(Command::ResetFault).unwrap();
        runtime.step_manually(5);
        let mut kinds = Vec::new();
        runtime.drain_events(|e| kinds.push(e.event.kind));
        assert_eq!(
            kinds,
            [
                LoopEventKind::FaultLatched(FaultReason::EmergencyStop),
                LoopEventKind::FaultReset
            ]
        );
        assert!(runtime.status().fault.is_none());
    }

    #[test]
    fn a_fault_text_is_cut_at_a_character_boundary() {
        let text = "é".repeat(100);
        let cut = FaultText::new(&text);
        assert_eq!(cut.as_str().len(), 120);
        assert!(text.starts_with(cut.as_str()));
        let mut stack = StackText::default();
        let _ = std::fmt::Write::write_fmt(&mut stack, format_args!("{text}"));
        assert_eq!(stack.as_str(), cut.as_str());
    }

    #[test]
    fn the_thread_runs_at_the_requested_pace_and_shuts_down() {
        let mut runtime = Runtime::spawn(rig(), Pace::REAL_TIME, PacingConfig::default()).unwrap();
        let started = Instant::now();
        let mut ticks = 0;
        while ticks < 50 && started.elapsed() < Duration::from_secs(10) {
            ticks += runtime.drain_ticks(|_| {});
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(ticks >= 50, "the control thread produced {ticks} ticks");
        runtime.send(Command::ToggleMode).unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        while runtime.status().requested_mode != Mode::Autonomous && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(runtime.status().requested_mode, Mode::Autonomous);
    }
}
