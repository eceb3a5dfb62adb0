//! Thread priorities: the control thread asks for SCHED_FIFO (when permitted); background work
//! (fits, gain searches) asks for the lowest time-sharing priority, so that on a machine with
//! fewer cores than busy threads the scheduler gives the control step and the frame the core
//! first. Lowering one's own priority needs no permission.

/// Asks for SCHED_FIFO at `priority` for the calling thread; false when not permitted.
#[cfg(target_os = "linux")]
pub(super) fn set_realtime_priority(priority: i32) -> bool {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: plain system call on the current thread with a valid parameter block.
    unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) == 0 }
}

#[cfg(not(target_os = "linux"))]
pub(super) fn set_realtime_priority(_priority: i32) -> bool {
    false
}

/// The nice value of background threads: the lowest time-sharing priority. Under contention the
/// kernel's fair scheduler gives a nice-19 thread about 1.5 % of a core against a nice-0 one
/// (weights 15 and 1024), and a woken nice-0 thread (the control thread after its sleep)
/// preempts it at once.
pub const BACKGROUND_NICE: i32 = 19;

/// Lowers the calling thread to [`BACKGROUND_NICE`]; false when the system refused (or has no
/// per-thread nice). On Linux `setpriority` on a thread id changes that thread alone.
#[cfg(target_os = "linux")]
pub fn lower_this_thread_for_background_work() -> bool {
    // SAFETY: plain system calls on the current thread's own id.
    unsafe {
        let tid = libc::gettid();
        libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, BACKGROUND_NICE) == 0
    }
}

#[cfg(not(target_os = "linux"))]
pub fn lower_this_thread_for_background_work() -> bool {
    false
}

/// The calling thread's nice value (Linux), for tests and reports.
#[cfg(target_os = "linux")]
pub fn this_thread_nice() -> Option<i32> {
    // SAFETY: as above; errno is cleared first because -1 is also a valid nice value.
    unsafe {
        *libc::__errno_location() = 0;
        let nice = libc::getpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t);
        (*libc::__errno_location() == 0).then_some(nice)
    }
}

#[cfg(not(target_os = "linux"))]
pub fn this_thread_nice() -> Option<i32> {
    None
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn a_background_thread_runs_at_the_lowest_priority_and_the_spawner_keeps_its_own() {
        let own = this_thread_nice().expect("the nice value");
        let background = std::thread::spawn(|| {
            let lowered = lower_this_thread_for_background_work();
            (lowered, this_thread_nice())
        })
        .join()
        .unwrap();
        assert_eq!(background, (true, Some(BACKGROUND_NICE)));
        assert_eq!(this_thread_nice(), Some(own), "only the worker thread was lowered");
    }
}
