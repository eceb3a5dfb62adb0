//! Deadline pacing of the control thread (after ros2_control's controller manager): a fixed
//! deadline advanced by the period, a sleep until shortly before it and a spin to it, overruns
//! and missed steps counted, SCHED_FIFO when permitted.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::Pace;
use super::core::ControlCore;
use super::priority::set_realtime_priority;

impl ControlCore {
    /// The thread's loop: pacing around [`Self::step`].
    pub(super) fn run(mut self, shutdown: &AtomicBool) {
        if let Some(priority) = self.config.realtime_priority {
            self.realtime_priority = set_realtime_priority(priority);
        }
        let mut deadline = Instant::now();
        let mut last_start: Option<Instant> = None;
        let mut last_status = Instant::now();
        let mut idle = false;
        while !shutdown.load(Ordering::Relaxed) {
            self.drain_commands();
            if last_status.elapsed().as_secs_f64() >= self.config.status_interval_s {
                self.publish_status();
                last_status = Instant::now();
            }
            if !self.wants_step() {
                std::thread::sleep(Duration::from_millis(1));
                last_start = None;
                idle = true;
                continue;
            }
            // Paused time is no missed time: the pace starts again from now, not from the
            // deadline before the pause (a single step after 4 s paused counted 1906 misses).
            if std::mem::take(&mut self.pace_changed) | std::mem::take(&mut idle) {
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
