//! Timed measurement runs of the real window, for the figures in docs/gui.md.
//!
//! `HANDOFF_MEASURE=jitter:60` runs the interactive gantry in real time for 60 s with all plots
//! drawn, then prints the control period error (p50/p99/max), missed steps and the frame rate to
//! stderr and closes the window. `HANDOFF_MEASURE=history:1800` first fills the history with
//! 1800 s of samples (the loop as fast as possible), then shows the whole run in the plots and
//! measures the frame rate for 20 s. `HANDOFF_DEMO=interactive+vac` adds the baseline on its
//! twin plant (compare mode) to either. `HANDOFF_MEASURE=suggest:30` is `jitter:30` with the
//! Suggest gains window's default search running throughout, as the window runs it (its threads
//! at the background priority); `suggest-normal:30` runs the same search at the normal priority,
//! for the comparison (`background_search.rs`). `HANDOFF_MEASURE_SIZE=1280x720` sets the window's inner
//! size before the warm-up ends (without it the window keeps the size it was given); the report
//! names the size the frames were drawn at.

use eframe::egui;
use std::time::{Duration, Instant};

use egui::Ui;
use handoff::runtime::Command;

use super::app::{Action, HandoffApp};
use super::background_search::{BackgroundSearch, Priority};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Measurement {
    /// The control period and the frames for `seconds`, with a gain search running beside the
    /// window if `search` says at which priority.
    Jitter {
        seconds: f64,
        search: Option<Priority>,
    },
    LongHistory {
        history_s: f64,
    },
}

impl Measurement {
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        let (kind, value) = text.split_once(':').ok_or_else(|| {
            anyhow::anyhow!("HANDOFF_MEASURE: expected jitter:, suggest:, suggest-normal: or history:SECONDS")
        })?;
        let value: f64 = value.parse()?;
        match kind {
            "jitter" => Ok(Self::Jitter {
                seconds: value,
                search: None,
            }),
            "suggest" => Ok(Self::Jitter {
                seconds: value,
                search: Some(Priority::Lowered),
            }),
            "suggest-normal" => Ok(Self::Jitter {
                seconds: value,
                search: Some(Priority::Normal),
            }),
            // The history never holds more (it drops the oldest), so a longer fill would never end.
            "history" if value > handoff::eval::history::MAX_HISTORY_S => anyhow::bail!(
                "HANDOFF_MEASURE: history:{value} is longer than the {} s the history keeps",
                handoff::eval::history::MAX_HISTORY_S
            ),
            "history" => Ok(Self::LongHistory { history_s: value }),
            _ => anyhow::bail!("HANDOFF_MEASURE: unknown measurement `{kind}`"),
        }
    }
}

const FRAME_WINDOW: Duration = Duration::from_secs(20);

#[derive(Debug, PartialEq)]
enum Stage {
    Warmup,
    Filling,
    Measuring,
    Done,
}

/// The app, watched by an optional measurement.
pub struct Measured {
    app: HandoffApp,
    measurement: Option<Measurement>,
    stage: Stage,
    stage_started: Instant,
    frames_at_start: usize,
    /// The process's CPU time (every thread: UI, the renderer's, the control loop) at the start
    /// of the stage.
    cpu_at_start_s: Option<f64>,
    /// The inner size to set (`HANDOFF_MEASURE_SIZE`), sent once at the first frame.
    window_size: Option<egui::Vec2>,
    /// The window's size in points at the last frame, for the report.
    drawn_size: egui::Vec2,
    /// The gain search of a `suggest:` measurement, while it runs.
    search: Option<BackgroundSearch>,
}

/// `WxH` in points, as in `HANDOFF_MEASURE_SIZE=1280x720`.
pub fn parse_size(text: &str) -> anyhow::Result<egui::Vec2> {
    let (w, h) = text
        .split_once('x')
        .ok_or_else(|| anyhow::anyhow!("HANDOFF_MEASURE_SIZE: expected WIDTHxHEIGHT, got `{text}`"))?;
    let (w, h): (f32, f32) = (w.trim().parse()?, h.trim().parse()?);
    anyhow::ensure!(
        w >= 100.0 && h >= 100.0 && w.is_finite() && h.is_finite(),
        "HANDOFF_MEASURE_SIZE: `{text}` is not a window size"
    );
    Ok(egui::vec2(w, h))
}

impl Measured {
    pub fn new(mut app: HandoffApp, measurement: Option<Measurement>, window_size: Option<egui::Vec2>) -> Self {
        app.frames.keep_all = measurement.is_some();
        Self {
            app,
            measurement,
            stage: Stage::Warmup,
            stage_started: Instant::now(),
            frames_at_start: 0,
            cpu_at_start_s: handoff::common::cpu_time::process_s(),
            window_size,
            drawn_size: egui::Vec2::ZERO,
            search: None,
        }
    }

    fn next_stage(&mut self, stage: Stage) {
        self.stage = stage;
        self.stage_started = Instant::now();
        self.frames_at_start = self.app.frames.all_intervals_s.len();
        self.cpu_at_start_s = handoff::common::cpu_time::process_s();
    }

    fn report(&self, what: &str) {
        let frames = &self.app.frames.all_intervals_s[self.frames_at_start..];
        let uis = &self.app.frames.all_ui_times_s[self.frames_at_start.min(self.app.frames.all_ui_times_s.len())..];
        let mut sorted = frames.to_vec();
        sorted.sort_by(f64::total_cmp);
        let pct = |p: f64| {
            sorted
                .get(((sorted.len() as f64 * p) as usize).min(sorted.len().saturating_sub(1)))
                .copied()
        };
        let fps = frames.len() as f64 / frames.iter().sum::<f64>().max(1e-9);
        let mut ui_sorted = uis.to_vec();
        ui_sorted.sort_by(f64::total_cmp);
        let ui_p99 = ui_sorted
            .get((ui_sorted.len() as f64 * 0.99) as usize)
            .copied()
            .unwrap_or(0.0);
        let t = self.app.status.timing;
        let compare = if self.app.compared.is_empty() {
            "none".to_string()
        } else {
            self.app
                .compared
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join(", ")
        };
        eprintln!(
            "HANDOFF_MEASURE {what}, compare with: {compare}, window {:.0}×{:.0} points",
            self.drawn_size.x, self.drawn_size.y
        );
        eprintln!(
            "  control period error: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms over {} periods ({:.1} s wall); missed steps {}, overruns {}, max cycle {:.3} ms",
            t.period_error_p50_s * 1e3,
            t.period_error_p99_s * 1e3,
            t.period_error_max_s * 1e3,
            t.periods,
            t.wall_s,
            t.missed_steps,
            t.overruns,
            t.max_cycle_s * 1e3
        );
        eprintln!(
            "  frames: {} in {:.1} s = {:.1} fps; frame interval p50 {:.1} ms, p99 {:.1} ms; UI build p99 {:.1} ms; history {} samples ({:.0} s); dropped samples {}",
            frames.len(),
            self.stage_started.elapsed().as_secs_f64(),
            fps,
            pct(0.5).unwrap_or(0.0) * 1e3,
            pct(0.99).unwrap_or(0.0) * 1e3,
            ui_p99 * 1e3,
            self.app.views.history.len(),
            self.app.views.history.duration_s(),
            self.app.status.dropped_ticks
        );
        if let (Some(end), Some(start)) = (handoff::common::cpu_time::process_s(), self.cpu_at_start_s) {
            let cpu_s = end - start;
            let wall_s = self.stage_started.elapsed().as_secs_f64();
            eprintln!(
                "  process CPU: {:.1} s over {:.1} s wall ({:.2} cores), {:.1} ms per frame; load average {}",
                cpu_s,
                wall_s,
                cpu_s / wall_s.max(1e-9),
                1e3 * cpu_s / frames.len().max(1) as f64,
                std::fs::read_to_string("/proc/loadavg").unwrap_or_default().trim()
            );
        }
    }

    fn advance(&mut self, ctx: &egui::Context) {
        let Some(measurement) = self.measurement else { return };
        if let Some(size) = self.window_size.take() {
            ctx.send_viewport_cmd(egui::ViewportCommand::InnerSize(size));
        }
        self.drawn_size = ctx.content_rect().size();
        let elapsed = self.stage_started.elapsed();
        match (measurement, &self.stage) {
            (_, Stage::Warmup) if elapsed > Duration::from_secs(2) => match measurement {
                Measurement::Jitter { search, .. } => {
                    if let Some(priority) = search {
                        match BackgroundSearch::start(priority) {
                            Ok(started) => self.search = Some(started),
                            Err(e) => eprintln!("HANDOFF_MEASURE: the search did not start: {e}"),
                        }
                    }
                    let _ = self.app.runtime.send(Command::ResetTimingStats);
                    self.next_stage(Stage::Measuring);
                }
                Measurement::LongHistory { .. } => {
                    self.app.settings.as_fast_as_possible = true;
                    self.app.apply(Action::ApplyPace);
                    self.next_stage(Stage::Filling);
                }
            },
            (Measurement::LongHistory { history_s }, Stage::Filling)
                if self.app.views.history.duration_s() >= history_s =>
            {
                self.app.apply(Action::SetPaused(true));
                self.app.settings.as_fast_as_possible = false;
                self.app.apply(Action::ApplyPace);
                self.app.settings.plots.window_s = None;
                self.app.apply(Action::SetPaused(false));
                self.next_stage(Stage::Measuring);
            }
            (Measurement::Jitter { seconds, search }, Stage::Measuring) if elapsed.as_secs_f64() >= seconds => {
                let beside = match search {
                    None => String::new(),
                    Some(priority) => format!(", the Suggest gains search running at {priority:?} priority"),
                };
                let feathering = ctx.tessellation_options(|o| o.feathering);
                self.report(&format!(
                    "jitter:{seconds} (real time 1x, plots drawn, 10 s window{beside}, feathering {})",
                    if feathering { "on" } else { "off" }
                ));
                if let Some(search) = self.search.take() {
                    match search.finish() {
                        Ok(n) => eprintln!("  the search evaluated {n} candidates meanwhile"),
                        Err(e) => eprintln!("  the search failed: {e}"),
                    }
                }
                self.next_stage(Stage::Done);
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            }
            (Measurement::LongHistory { history_s }, Stage::Measuring) if elapsed >= FRAME_WINDOW => {
                self.report(&format!("history:{history_s} (whole run shown in all plots)"));
                self.next_stage(Stage::Done);
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            }
            _ => {}
        }
    }
}

impl eframe::App for Measured {
    fn logic(&mut self, ctx: &egui::Context, frame: &mut eframe::Frame) {
        self.app.logic(ctx, frame);
        self.advance(ctx);
    }

    fn ui(&mut self, ui: &mut Ui, frame: &mut eframe::Frame) {
        self.app.ui(ui, frame);
    }

    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        self.app.clear_color(visuals)
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        if self.measurement.is_none() {
            self.app.save(storage);
        }
    }
}
