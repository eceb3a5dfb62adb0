//! Frame timing: the status bar's fps and UI time (the last 120 frames), and every frame of a
//! measurement run.

use std::collections::VecDeque;
use std::time::Instant;

/// Frames the status bar's readout averages over.
const RECENT_FRAMES: usize = 120;

/// Frame timing, for the fps readout (and the measurement run).
#[derive(Default)]
pub struct FrameStats {
    last_frame: Option<Instant>,
    intervals_s: VecDeque<f64>,
    ui_times_s: VecDeque<f64>,
    /// Every frame, kept only while [`FrameStats::keep_all`] is set (a measurement run); a
    /// window left open for a day keeps nothing that grows.
    pub keep_all: bool,
    pub all_intervals_s: Vec<f64>,
    pub all_ui_times_s: Vec<f64>,
}

impl FrameStats {
    pub fn record(&mut self, ui_time_s: f64) {
        let now = Instant::now();
        if let Some(last) = self.last_frame {
            let dt = (now - last).as_secs_f64();
            self.intervals_s.push_back(dt);
            if self.keep_all {
                self.all_intervals_s.push(dt);
            }
        }
        self.last_frame = Some(now);
        self.ui_times_s.push_back(ui_time_s);
        if self.keep_all {
            self.all_ui_times_s.push(ui_time_s);
        }
        if self.intervals_s.len() > RECENT_FRAMES {
            self.intervals_s.pop_front();
        }
        if self.ui_times_s.len() > RECENT_FRAMES {
            self.ui_times_s.pop_front();
        }
    }

    pub fn fps(&self) -> f64 {
        let n = self.intervals_s.len();
        if n == 0 {
            0.0
        } else {
            n as f64 / self.intervals_s.iter().sum::<f64>()
        }
    }

    pub fn mean_ui_ms(&self) -> f64 {
        let n = self.ui_times_s.len().max(1);
        1000.0 * self.ui_times_s.iter().sum::<f64>() / n as f64
    }
}
