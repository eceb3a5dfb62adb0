//! The real-time control thread that hosts a [`ControlLoop`](crate::host::control_loop::ControlLoop) for the GUI (and any other host that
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
//!
//! The parts: `core` is the per-cycle work, `pacing` the deadline pacing around it, `priority`
//! the threads' scheduling priorities (the control thread's and background work's), `rig` what
//! runs, `timing` the period statistics (the fixed-buffer texts that cross the queues are
//! [`crate::common::fixed_text`]). This file is the host's API and the values that cross the
//! queues.

mod core;
mod pacing;
pub mod priority;
mod rig;
mod timing;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use crate::common::signals::HandInput;
use crate::control::Mode;
use crate::host::backend::LinkHealth;
use crate::host::control_loop::{LoopEvent, Sample};
use crate::host::safety::Fault;
use crate::params::ControllerParams;
use crate::sim::plant::PlantParams;

use self::core::{ControlCore, ThreadEnds};
pub use crate::common::fixed_text::FaultText;
pub use core::PacingConfig;
pub use rig::{MAX_TWINS, Rig};
pub use timing::TimingStats;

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
    /// A new parameter set; the real-valued fields ramp to it over `ramp_s` of simulated time
    /// (0 = at the next step), the others (flags, counts, roles, modes) apply at once, at the
    /// ramp's first step.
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
    /// While paused: this many samples, then paused again (requests add up).
    Step {
        samples: u32,
    },
    SetPace(Pace),
    EmergencyStop,
    /// Tare the payload (both loops): the tool must be in free space.
    TarePayload,
    ResetFault,
    /// Clears the jitter histogram and the overrun counters.
    ResetTimingStats,
    /// A fresh rig (reset, a demo scenario, compare mode). The old one comes back through
    /// [`Runtime::drop_retired_rigs`].
    Replace(Box<Rig>),
}

/// One sample of the main loop, and of each twin in compare mode.
#[derive(Clone, Copy, Debug, Default)]
pub struct Tick {
    /// Counts rig replacements, so a host can tell that a new run has begun.
    pub rig_generation: u64,
    pub main: Sample,
    /// True when the main loop's motion command is stationary (ẋ_m ≈ 0, Theorem 1's condition).
    pub main_stationary: bool,
    /// The twins' samples in the order the rig added them (`None` past the rig's twins).
    pub twins: [Option<Sample>; MAX_TWINS],
}

/// An entry of the main loop's event log (switch, fault stop, reset), tagged with the rig it
/// came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigEvent {
    pub rig_generation: u64,
    pub event: LoopEvent,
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
    /// the fault reason is [`FaultReason::Backend`](crate::host::safety::FaultReason::Backend); a fixed-size copy so the status stays `Copy`.
    pub backend_fault_text: Option<FaultText>,
}

/// Queue sizes. The tick queue holds 8 s of samples at 1× (16 384 at 2 ms), so a GUI frame that
/// stalls for seconds loses nothing.
const COMMAND_CAPACITY: usize = 256;
const TICK_CAPACITY: usize = 16_384;
const STATUS_CAPACITY: usize = 64;
const RETIRED_CAPACITY: usize = 16;
const EVENT_CAPACITY: usize = 1024;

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
    /// Rigs sent by [`Command::Replace`] whose predecessors have not yet been dropped here. Kept
    /// at most [`RETIRED_CAPACITY`], so the control thread always has a slot for the rig it
    /// retires and never frees one itself.
    replacements_in_flight: usize,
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
        let ends = ThreadEnds {
            commands: command_rx,
            ticks: tick_tx,
            status: status_tx,
            retired: retired_tx,
            events: event_tx,
        };
        let core = ControlCore::new(rig, ends, pace, config);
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
            replacements_in_flight: 0,
        };
        (runtime, core)
    }

    /// Sends a command without waiting. A full queue gives the command back, and so does a
    /// [`Command::Replace`] while [`RETIRED_CAPACITY`] retired rigs are still on their way back
    /// (the caller tries again after the control thread has caught up).
    #[allow(clippy::result_large_err)]
    pub fn send(&mut self, command: Command) -> Result<(), Command> {
        let replaces = matches!(command, Command::Replace(_));
        if replaces {
            self.drop_retired_rigs();
            if self.replacements_in_flight >= RETIRED_CAPACITY {
                return Err(command);
            }
        }
        self.commands.push(command).map_err(|rtrb::PushError::Full(c)| c)?;
        if replaces {
            self.replacements_in_flight += 1;
        }
        Ok(())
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
        self.replacements_in_flight -= n;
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

impl Runtime {
    /// Stops the control thread and waits for it; `Err` if it panicked. (Dropping the runtime
    /// does the same without the answer.)
    pub fn shutdown(mut self) -> std::thread::Result<()> {
        self.shutdown.store(true, Ordering::Relaxed);
        self.thread.take().map_or(Ok(()), JoinHandle::join)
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
    use crate::common::axes::Axes;
    use crate::control::ControllerKind;
    use crate::host::safety::FaultReason;
    use crate::sim::gantry::{Operator, SimulatedGantry};
    use std::time::{Duration, Instant};

    /// The simulated gantry at rest in free space, moved by no hand.
    fn gantry() -> SimulatedGantry {
        SimulatedGantry::new(
            PlantParams::default(),
            Axes::new(0.4, 0.3, 0.15),
            1,
            Operator::Interactive(HandInput::RELEASED),
            ControllerParams::paper().sample_time_s,
        )
    }

    fn rig() -> Rig {
        Rig::simulated(gantry(), ControllerKind::Proposed, ControllerParams::paper())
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
    fn twins_step_with_the_main_loop_and_only_those_without_their_own_set_follow_its_edits() {
        let params = ControllerParams::paper();
        let rig = Rig::simulated(gantry(), ControllerKind::Proposed, params)
            .with_ghost(gantry(), ControllerKind::Vac)
            .with_twin(gantry(), ControllerKind::Proposed, Some(params))
            .with_twin(gantry(), ControllerKind::Proposed, None)
            .with_twin(gantry(), ControllerKind::Proposed, None);
        assert_eq!(rig.twins().count(), MAX_TWINS, "a fourth twin is not added");
        let mut runtime = Runtime::manual(rig);
        let mut edited = params;
        edited.outer.damping_base_ns_per_m.z = 380.0;
        runtime
            .send(Command::SetParams {
                params: edited,
                ramp_s: 0.0,
            })
            .unwrap();
        runtime.step_manually(5);
        let mut last = None;
        runtime.drain_ticks(|t| last = Some(*t));
        let tick = last.expect("ticks");
        let b_z = |s: &Option<Sample>| s.expect("every twin steps").controller.damping_ns_per_m.z;
        // The same controller on the same plant: B_d equal to the main loop's when it runs the
        // edited set, different when it keeps its own.
        let main_b_z = tick.main.controller.damping_ns_per_m.z;
        assert!(tick.twins[0].is_some(), "the baseline steps too");
        assert_eq!(
            b_z(&tick.twins[2]),
            main_b_z,
            "a twin without its own set follows the edit"
        );
        assert!(
            (b_z(&tick.twins[1]) - main_b_z).abs() > 10.0,
            "a twin with its own set keeps it: {} vs {main_b_z}",
            b_z(&tick.twins[1])
        );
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
    fn a_ramp_switches_a_flag_and_a_count_at_its_first_step_and_blends_only_the_reals() {
        let mut runtime = Runtime::manual(rig());
        let start = ControllerParams::paper();
        let mut target = start;
        target.outer.damping_base_ns_per_m.x = 380.0;
        target.inner.bumpless_transfer = !start.inner.bumpless_transfer;
        target.observer.actuation_delay_samples = start.observer.actuation_delay_samples + 2;
        runtime
            .send(Command::SetParams {
                params: target,
                ramp_s: 0.1,
            })
            .unwrap();
        // 50 samples of 2 ms: after the first the flag and the count are the target's, never
        // a blend (a 0/1 flag half-way would read on; a count would be truncated).
        for step in 1..50 {
            runtime.step_manually(1);
            let status = runtime.status();
            let now = status.params.unwrap();
            assert!(status.ramping, "step {step}");
            assert_eq!(
                now.inner.bumpless_transfer, target.inner.bumpless_transfer,
                "step {step}"
            );
            assert_eq!(
                now.observer.actuation_delay_samples, target.observer.actuation_delay_samples,
                "step {step}"
            );
            let blended = start.outer.damping_base_ns_per_m.x
                + (target.outer.damping_base_ns_per_m.x - start.outer.damping_base_ns_per_m.x) * step as f64 / 50.0;
            assert!(
                (now.outer.damping_base_ns_per_m.x - blended).abs() < 1e-9,
                "step {step}"
            );
        }
        runtime.step_manually(5);
        assert_eq!(runtime.status().params.unwrap(), target);
        assert!(!runtime.status().ramping);
    }

    #[test]
    fn pause_holds_the_loop_and_a_step_advances_exactly_its_samples() {
        let mut runtime = Runtime::manual(rig());
        runtime.send(Command::SetPaused(true)).unwrap();
        runtime.step_manually(10);
        assert_eq!(runtime.status().steps, 0);
        runtime.send(Command::Step { samples: 1 }).unwrap();
        runtime.step_manually(10);
        assert_eq!(runtime.status().steps, 1);
        // A 100 ms step at T = 2 ms, and a second request while the first is under way.
        runtime.send(Command::Step { samples: 50 }).unwrap();
        runtime.step_manually(20);
        runtime.send(Command::Step { samples: 5 }).unwrap();
        runtime.step_manually(100);
        assert_eq!(runtime.status().steps, 56);
        assert!(runtime.status().paused);
    }

    #[test]
    fn fault_stops_and_resets_reach_the_host_as_events() {
        use crate::host::control_loop::LoopEventKind;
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

    /// The control thread never frees a rig: the host sends no more replacements than the
    /// retired queue holds, and takes them back before it sends more.
    #[test]
    fn replacements_wait_until_the_host_has_taken_back_the_retired_rigs() {
        let mut runtime = Runtime::manual(rig());
        // The control thread is behind (no steps): as many replacements as the retired queue
        // holds go through, the next is given back.
        for _ in 0..RETIRED_CAPACITY {
            assert!(runtime.send(Command::Replace(Box::new(rig()))).is_ok());
        }
        assert!(
            runtime.send(Command::Replace(Box::new(rig()))).is_err(),
            "a replacement beyond the retired queue's capacity is given back"
        );
        // The thread catches up and retires every old rig into the queue, which has room for all.
        runtime.step_manually(1);
        assert_eq!(
            runtime.retired.slots(),
            RETIRED_CAPACITY,
            "every retired rig found a slot"
        );
        // The host takes them back, and replacements go through again.
        assert!(runtime.send(Command::Replace(Box::new(rig()))).is_ok());
        assert_eq!(runtime.replacements_in_flight, 1);
    }

    /// Waits up to 10 s of wall time for the status to satisfy `done`.
    fn wait_for(runtime: &mut Runtime, done: impl Fn(&LoopStatus) -> bool) {
        let deadline = Instant::now() + Duration::from_secs(10);
        while !done(runtime.status()) && Instant::now() < deadline {
            runtime.drain_ticks(|_| {});
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(done(runtime.status()), "{:?}", runtime.status().timing);
    }

    #[test]
    fn paused_time_is_not_missed_time() {
        let mut runtime = Runtime::spawn(rig(), Pace::RealTime { speed: 1.0 }, PacingConfig::default()).unwrap();
        wait_for(&mut runtime, |s| s.steps > 20);
        runtime.send(Command::SetPaused(true)).unwrap();
        wait_for(&mut runtime, |s| s.paused);
        let before = runtime.status().timing.missed_steps;
        let steps = runtime.status().steps;
        // Paused 300 ms before each of three single steps: 150 periods of 2 ms each time with
        // no step, none of them missed.
        for n in 1..=3 {
            std::thread::sleep(Duration::from_millis(300));
            runtime.send(Command::Step { samples: 1 }).unwrap();
            wait_for(&mut runtime, |s| s.steps == steps + n);
        }
        let missed = runtime.status().timing.missed_steps - before;
        // A stall of a loaded machine may miss a few; counting the pauses would add about 300.
        assert!(missed < 50, "{missed} steps counted as missed over a pause");
        runtime.shutdown().expect("the control thread ended without a panic");
    }

    #[test]
    fn the_thread_runs_at_the_requested_pace_and_shuts_down() {
        let speed = 2.0;
        let mut runtime = Runtime::spawn(rig(), Pace::RealTime { speed }, PacingConfig::default()).unwrap();
        std::thread::sleep(Duration::from_millis(200));
        runtime.drain_ticks(|_| {});
        let (sim_start, wall_start) = (runtime.status().sim_time_s, Instant::now());
        std::thread::sleep(Duration::from_millis(1000));
        runtime.drain_ticks(|_| {});
        let pace = (runtime.status().sim_time_s - sim_start) / wall_start.elapsed().as_secs_f64();
        // Wide bounds: a shared 2-core machine stalls threads, but a loop that ignored the pace
        // would run hundreds of times faster, and one that stopped would not move.
        assert!(
            (0.5 * speed..=1.5 * speed).contains(&pace),
            "simulated {pace:.2} s per wall second at {speed}x"
        );
        runtime.send(Command::ToggleMode).unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        while runtime.status().requested_mode != Mode::Autonomous && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(runtime.status().requested_mode, Mode::Autonomous);
        let joined_within = Instant::now();
        runtime.shutdown().expect("the control thread ended without a panic");
        assert!(
            joined_within.elapsed() < Duration::from_secs(2),
            "the thread was joined promptly"
        );
    }
}
