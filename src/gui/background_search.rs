//! The gain search a measurement runs beside the window (`HANDOFF_MEASURE=suggest:30`): the
//! "Suggest gains" window's default search (α_t,z and t_t on Exp. 2 over two platform
//! stiffnesses, the shipped operator population), with a budget it does not reach in a
//! measurement, cancelled at the end. `Lowered` runs it as the window does ([`Job`], its
//! threads at the background priority); `Normal` runs the same work on as many threads at the
//! normal priority, the way it ran before, for the comparison.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;

use handoff::eval::metrics::SignalSource;
use handoff::fit::tune::{
    self, Grid, Objective, Progress, SearchOptions, TuneError, TuneOperators, TuneResult, TuneSpec,
};
use handoff::params::Preset;
use handoff::sim::population::OperatorPopulation;
use handoff::sim::scenario::{RunSetup, Scenario};

use crate::gui::panels::fit::job::Job;

/// How the measured search's threads are scheduled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Priority {
    /// As the window runs it: below the control thread and the frame.
    Lowered,
    /// At the priority of every other thread (before issue 24).
    Normal,
}

/// More candidates than a measurement's seconds allow: the search runs to the end of it.
const BUDGET: u64 = 100_000;

/// The search of the Suggest gains window's defaults.
fn spec() -> Result<TuneSpec, TuneError> {
    let preset = Preset::paper();
    let scenario = Scenario::shipped("exp2.json").map_err(|e| TuneError::Param {
        key: "scenario".into(),
        message: e.to_string(),
    })?;
    let base = RunSetup { preset, scenario };
    let mut params = tune::parse_param("outer.alpha_transition_per_n.z=0..0.2", &base.preset.controller)?;
    params.extend(tune::parse_param(
        "transition.duration_s=0.05..1",
        &base.preset.controller,
    )?);
    let grid = Grid::parse(&["plant.platform.stiffness_n_per_m = 3e4, 8e4".to_string()], &base)?;
    Ok(TuneSpec {
        base,
        params,
        grid,
        objective: Objective::default(),
        measure: SignalSource::Estimate,
        budget: BUDGET,
        search: SearchOptions::default(),
        operators: TuneOperators::from_population(
            &OperatorPopulation::default_population(),
            1,
            tune::DEFAULT_TRAINING_OPERATORS,
            tune::DEFAULT_HELD_OUT_OPERATORS,
        ),
    })
}

type Outcome = Result<TuneResult, TuneError>;

/// A running search; [`Self::finish`] cancels it and says how far it got.
pub enum BackgroundSearch {
    Lowered(Job<Progress, Outcome>),
    Normal {
        cancel: Arc<AtomicBool>,
        evaluations: Arc<AtomicU64>,
        worker: JoinHandle<Outcome>,
    },
}

impl BackgroundSearch {
    pub fn start(priority: Priority) -> Result<Self, String> {
        let spec = spec().map_err(|e| e.to_string())?;
        match priority {
            Priority::Lowered => {
                Job::spawn("suggest gains", move |cancel, report| tune::tune(&spec, cancel, report)).map(Self::Lowered)
            }
            Priority::Normal => {
                let cancel = Arc::new(AtomicBool::new(false));
                let evaluations = Arc::new(AtomicU64::new(0));
                let (flag, count) = (cancel.clone(), evaluations.clone());
                // As many threads as the window's job gets: every core but one.
                let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(cores.saturating_sub(1).max(1))
                    .build()
                    .map_err(|e| e.to_string())?;
                let worker = std::thread::Builder::new()
                    .name("suggest gains (normal priority)".into())
                    .spawn(move || {
                        let report = |p: Progress| count.store(p.evaluations, Ordering::Relaxed);
                        pool.install(|| tune::tune(&spec, &flag, &report))
                    })
                    .map_err(|e| e.to_string())?;
                Ok(Self::Normal {
                    cancel,
                    evaluations,
                    worker,
                })
            }
        }
    }

    /// Cancels the search, waits for it, and gives the candidates it evaluated.
    pub fn finish(self) -> Result<u64, String> {
        match self {
            Self::Lowered(mut job) => {
                job.cancel();
                loop {
                    if let Some(outcome) = job.poll() {
                        return Ok(outcome?.map_err(|e| e.to_string())?.evaluations);
                    }
                    std::thread::sleep(std::time::Duration::from_millis(10));
                }
            }
            Self::Normal {
                cancel,
                evaluations,
                worker,
            } => {
                cancel.store(true, Ordering::Relaxed);
                let outcome = worker.join().map_err(|_| "the search panicked".to_string())?;
                let done = outcome.map_or(evaluations.load(Ordering::Relaxed), |r| r.evaluations);
                Ok(done)
            }
        }
    }
}
