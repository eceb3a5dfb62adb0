//! What the window shows of the current run, replaced whole when a new run begins, so no view
//! can keep a sample or an event of the run before.

use std::collections::VecDeque;

use handoff::eval::history::History;
use handoff::host::control_loop::LoopEvent;
use handoff::runtime::Tick;

use crate::gui::panels::metrics_panel::MetricsPanel;

/// Most events kept for the panel and the export; the oldest go first.
pub const MAX_EVENTS: usize = 10_000;

pub struct RunViews {
    /// The rig generation (see [`Tick::rig_generation`]) these views belong to.
    pub generation: u64,
    pub history: History,
    /// The compared twins' histories in compare mode, in the order of the rig's twins.
    pub twin_histories: Vec<History>,
    /// The newest tick.
    pub latest: Option<Tick>,
    /// The main loop's event log of this run (switches, fault stops, resets), the newest
    /// [`MAX_EVENTS`].
    pub events: VecDeque<LoopEvent>,
    pub metrics: MetricsPanel,
}

impl RunViews {
    /// Empty views for the run of rig `generation`, with a history for each of its `twins`.
    pub fn begin(generation: u64, twins: usize) -> Self {
        Self {
            generation,
            history: History::new(),
            twin_histories: (0..twins).map(|_| History::new()).collect(),
            latest: None,
            events: VecDeque::new(),
            metrics: MetricsPanel::default(),
        }
    }

    pub fn push_event(&mut self, event: LoopEvent) {
        if self.events.len() >= MAX_EVENTS {
            self.events.pop_front();
        }
        self.events.push_back(event);
    }
}
