//! A long computation (a fit, a gain search) on its own thread, so neither the frame nor the
//! control thread waits for it. The frame polls it: progress arrives over a channel, the result
//! once the thread has ended. Cancelling sets a flag the library checks between cost evaluations.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// One running job: `P` its progress reports, `T` its result.
pub struct Job<P, T> {
    cancel: Arc<AtomicBool>,
    progress: Receiver<P>,
    latest: Option<P>,
    worker: Option<JoinHandle<T>>,
    started: Instant,
}

impl<P: Send + 'static, T: Send + 'static> Job<P, T> {
    /// Starts `work` on a new thread. It gets the cancel flag and a function that reports
    /// progress (callable from any thread: the library's fits run groups in parallel).
    pub fn spawn(
        name: &str,
        work: impl FnOnce(&AtomicBool, &(dyn Fn(P) + Sync)) -> T + Send + 'static,
    ) -> Result<Self, String> {
        let cancel = Arc::new(AtomicBool::new(false));
        let (sender, progress) = mpsc::channel();
        let flag = cancel.clone();
        // The library's fits run in parallel (rayon); here they get every core but one, which
        // stays for the control thread and the frame (a 2-core machine: one worker thread).
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cores.saturating_sub(1).max(1))
            .thread_name(|i| format!("fit worker {i}"))
            // Below the control thread and the frame: a search never costs a control step.
            .start_handler(|_| {
                handoff::runtime::priority::lower_this_thread_for_background_work();
            })
            .build()
            .map_err(|e| format!("cannot start the {name} threads: {e}"))?;
        let worker = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                handoff::runtime::priority::lower_this_thread_for_background_work();
                // A closed channel (the panel dropped the job) only means nobody watches.
                let report = move |p: P| {
                    let _ = sender.send(p);
                };
                pool.install(|| work(&flag, &report))
            })
            .map_err(|e| format!("cannot start the {name} thread: {e}"))?;
        Ok(Self {
            cancel,
            progress,
            latest: None,
            worker: Some(worker),
            started: Instant::now(),
        })
    }

    /// Takes the progress reported since the last poll; the result once the thread has ended
    /// (an error if it panicked).
    pub fn poll(&mut self) -> Option<Result<T, String>> {
        while let Ok(p) = self.progress.try_recv() {
            self.latest = Some(p);
        }
        if !self.worker.as_ref().is_some_and(|w| w.is_finished()) {
            return None;
        }
        let worker = self.worker.take()?;
        Some(
            worker
                .join()
                .map_err(|_| "the worker thread panicked (a bug: please report it)".to_string()),
        )
    }

    /// The latest progress report.
    pub fn latest(&self) -> Option<&P> {
        self.latest.as_ref()
    }

    pub fn elapsed(&self) -> Duration {
        self.started.elapsed()
    }

    /// Asks the work to stop; it ends at its next check.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    pub fn cancelling(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
}

impl<P, T> Drop for Job<P, T> {
    /// A job nobody waits for any more (a new one replaced it, the window closed) stops instead
    /// of taking a core from the control thread.
    fn drop(&mut self) {
        self.cancel.store(true, Ordering::Relaxed);
    }
}
