//! CPU time, for speed figures on a shared machine: the wall time of a loaded machine also counts
//! the time a thread waited for a core, its CPU time does not.

/// The wall time and the calling thread's CPU time since [`ThreadStopwatch::start`].
#[derive(Clone, Copy, Debug)]
pub struct ThreadStopwatch {
    started: std::time::Instant,
    cpu_started_s: Option<f64>,
}

impl ThreadStopwatch {
    pub fn start() -> Self {
        Self {
            started: std::time::Instant::now(),
            cpu_started_s: thread_s(),
        }
    }

    /// (wall time, this thread's CPU time) since the start, in seconds; the CPU time is `None`
    /// where [`thread_s`] is. Read it on the thread that started it: another thread's CPU
    /// clock has nothing to do with this one's.
    pub fn elapsed_s(&self) -> (f64, Option<f64>) {
        let cpu_s = thread_s().zip(self.cpu_started_s).map(|(end, start)| end - start);
        (self.started.elapsed().as_secs_f64(), cpu_s)
    }
}

/// CPU time of the calling thread, in seconds (Linux; `None` elsewhere).
pub fn thread_s() -> Option<f64> {
    clock_s(ClockKind::Thread)
}

/// CPU time of the whole process (every thread), in seconds (Linux; `None` elsewhere).
pub fn process_s() -> Option<f64> {
    clock_s(ClockKind::Process)
}

enum ClockKind {
    Thread,
    Process,
}

fn clock_s(kind: ClockKind) -> Option<f64> {
    #[cfg(target_os = "linux")]
    {
        let clock = match kind {
            ClockKind::Thread => libc::CLOCK_THREAD_CPUTIME_ID,
            ClockKind::Process => libc::CLOCK_PROCESS_CPUTIME_ID,
        };
        let mut now = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: `now` is a valid, writable timespec; the call only writes it.
        let status = unsafe { libc::clock_gettime(clock, &mut now) };
        (status == 0).then_some(now.tv_sec as f64 + now.tv_nsec as f64 * 1e-9)
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = kind;
        None
    }
}

#[cfg(test)]
mod tests {
    #[test]
    #[cfg(target_os = "linux")]
    fn busy_work_shows_as_cpu_time_of_the_thread_and_the_process() {
        let (thread, process) = (super::thread_s().unwrap(), super::process_s().unwrap());
        let mut x = 0u64;
        let started = std::time::Instant::now();
        while started.elapsed().as_millis() < 30 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        assert!(super::thread_s().unwrap() - thread > 0.005);
        assert!(super::process_s().unwrap() - process >= super::thread_s().unwrap() - thread - 1e-3);
    }
}
