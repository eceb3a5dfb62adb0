//! Frame timing: the status bar's fps and UI time (the last 120 frames), and every frame for
//! the measurement runs.

use std::time::Instant;

/// Frame timing, for the fps readout (and the measurement run).
#[derive(Default)]
pub struct FrameStats {
    last_frame: Option<Instant>,
    intervals_s: Vec<f64>,
    ui_times_s: Vec<f64>,
    pub all_intervals_s: Vec<f64>,
    pub all_ui_times_s: Vec<f64>,
}

impl FrameStats {
    pub fn record(&mut self, ui_time_s: f64) {
        let now = Instant::now();
        if let Some(last) = self.last_frame {
            let dt = (now - last).as_secs_f64();
            self.intervals_s.push(dt);
            self.all_intervals_s.push(dt);
        }
        self.last_frame = Some(now);
        self.ui_times_s.push(ui_time_s);
        self.all_ui_times_s.push(ui_time_s);
        if self.intervals_s.len() > 120 {
            self.intervals_s.remove(0);
        }
        if self.ui_times_s.len() > 120 {
            self.ui_times_s.remove(0);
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
