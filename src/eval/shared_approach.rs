//! Runs that differ only in the platform's contact law share their approach.
//!
//! The platform's stiffness k, Hunt–Crossley damping c and friction coefficient μ act only
//! while the tool is in the platform (δ > 0 over its surface, `sim::plant::contact`). Two runs
//! whose setups are equal but for those three values are therefore the same run, to the bit,
//! up to the first sub-step with the tool in the platform. A grid of contact stiffnesses (the
//! part's uncertainty a tune is made robust against) simulates that approach once, keeps a copy
//! of the whole run every [`CHECKPOINT_SAMPLES`], and forks the variants from the last copy
//! before the first touch: each variant's summary is the one its own run from the start gives
//! (`tests/shared_approach.rs` compares them field by field).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::common::cpu_time::ThreadStopwatch;
use crate::control::ControllerKind;
use crate::eval::experiments::{self, RunSummary, SimulatedRun, StreamError};
use crate::host::backend::BackendFault;
use crate::sim::plant::PlatformParams;
use crate::sim::scenario::RunSetup;

/// Samples between two copies of the shared run (0.2 s at T = 2 ms): a variant runs again at
/// most this many samples of the approach; a copy costs about as much as a handful of samples.
pub const CHECKPOINT_SAMPLES: usize = 100;

/// What [`summarize_runs`] gives for one setup: its summary, or the fault that stopped it.
pub type RunResult = Result<RunSummary, Box<BackendFault>>;

/// The summary of every setup's run with `kind`, in the order given, each the one
/// [`crate::eval::experiments::summarize_run`] gives for it (the times aside); the runs go on
/// all cores, and setups equal but for the platform's contact law share their approach.
///
/// The cores take the runs in turn from one list (an atomic counter, no lock) that holds the
/// first member of every group first: that member simulates the group's approach, and the other
/// members, reached later, fork from it. Nested `par_iter`s would start a group's members only
/// after its approach, and run a later group's approach last, on one core.
pub fn summarize_runs(setups: &[RunSetup], kind: ControllerKind) -> Vec<RunResult> {
    let groups = groups_by_all_but_contact_law(setups);
    let approaches: Vec<OnceLock<Approach>> = groups.iter().map(|_| OnceLock::new()).collect();
    let longest = groups.iter().map(Vec::len).max().unwrap_or(0);
    let order: Vec<(usize, usize)> = (0..longest)
        .flat_map(|rank| {
            groups
                .iter()
                .enumerate()
                .filter_map(move |(group, members)| members.get(rank).map(|&index| (group, index)))
        })
        .collect();
    let results: Vec<OnceLock<RunResult>> = setups.iter().map(|_| OnceLock::new()).collect();
    let next = AtomicUsize::new(0);
    let run_in_turn = || {
        while let Some(&(group, index)) = order.get(next.fetch_add(1, Ordering::Relaxed)) {
            let result = if groups[group].len() == 1 {
                experiments::summarize_run(&setups[index], kind)
            } else {
                let approach = approaches[group].get_or_init(|| Approach::run(&setups[groups[group][0]], kind));
                approach.member(&setups[index])
            };
            results[index].set(result).expect("each run is taken once");
        }
    };
    rayon::scope(|scope| {
        for _ in 0..rayon::current_num_threads() {
            scope.spawn(|_| run_in_turn());
        }
    });
    results
        .into_iter()
        .map(|result| result.into_inner().expect("every run was taken"))
        .collect()
}

/// The indices of `setups` in groups whose members are equal but for the contact law, each in
/// the order given (one comparison per setup and group).
fn groups_by_all_but_contact_law(setups: &[RunSetup]) -> Vec<Vec<usize>> {
    let mut representatives: Vec<RunSetup> = Vec::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (index, setup) in setups.iter().enumerate() {
        let canonical = without_contact_law(setup);
        match representatives.iter().position(|r| *r == canonical) {
            Some(group) => groups[group].push(index),
            None => {
                representatives.push(canonical);
                groups.push(vec![index]);
            }
        }
    }
    groups
}

/// `setup` with the platform's contact law set to zeros: two setups whose canonical forms are
/// equal differ at most in that law.
fn without_contact_law(setup: &RunSetup) -> RunSetup {
    let mut canonical = setup.clone();
    let platform = &mut canonical.scenario.plant.platform;
    *platform = with_contact_law(
        *platform,
        &PlatformParams {
            stiffness_n_per_m: 0.0,
            damping_s_per_m: 0.0,
            friction_coefficient: 0.0,
            ..*platform
        },
    );
    canonical
}

/// `platform` with the contact law (k, c, μ) of `law`; its presence and geometry stay.
fn with_contact_law(platform: PlatformParams, law: &PlatformParams) -> PlatformParams {
    PlatformParams {
        stiffness_n_per_m: law.stiffness_n_per_m,
        damping_s_per_m: law.damping_s_per_m,
        friction_coefficient: law.friction_coefficient,
        ..platform
    }
}

/// A group's approach, simulated once (setups equal but for the contact law).
enum Approach {
    /// The contact law came into use (or the run stopped): the copy of the run at most
    /// [`CHECKPOINT_SAMPLES`] before, and what the approach took.
    Forks {
        checkpoint: Box<SimulatedRun>,
        wall_time_s: f64,
        cpu_time_s: Option<f64>,
    },
    /// The tool never entered the platform: the law never mattered, every member's run is this.
    WholeRun(Box<RunSummary>),
}

impl Approach {
    /// Runs `setup` until its contact law first matters, copying the run every
    /// [`CHECKPOINT_SAMPLES`].
    fn run(setup: &RunSetup, kind: ControllerKind) -> Self {
        let stopwatch = ThreadStopwatch::start();
        let mut shared = SimulatedRun::new(setup, kind);
        let mut checkpoint = shared.clone();
        let mut since_checkpoint = 0;
        while !shared.is_over() {
            if since_checkpoint == CHECKPOINT_SAMPLES {
                checkpoint = shared.clone();
                since_checkpoint = 0;
            }
            // A fault, or the contact law in use: every member goes on alone from the copy.
            if shared.step().is_err() || shared.gantry().plant().contact_law_used() {
                let (wall_time_s, cpu_time_s) = stopwatch.elapsed_s();
                return Self::Forks {
                    checkpoint: Box::new(checkpoint),
                    wall_time_s,
                    cpu_time_s,
                };
            }
            since_checkpoint += 1;
        }
        let (wall_time_s, cpu_time_s) = stopwatch.elapsed_s();
        Self::WholeRun(Box::new(shared.finish(wall_time_s, cpu_time_s).summary))
    }

    /// The run of `setup`, a member of this approach's group, from the approach.
    fn member(&self, setup: &RunSetup) -> RunResult {
        match self {
            Self::WholeRun(summary) => Ok(summary.as_ref().clone()),
            Self::Forks {
                checkpoint,
                wall_time_s,
                cpu_time_s,
            } => {
                let mut run = checkpoint.as_ref().clone();
                let gantry = run.gantry_mut();
                let mut plant = gantry.plant().params;
                plant.platform = with_contact_law(plant.platform, &setup.scenario.plant.platform);
                gantry.set_plant_params(plant);
                finish_alone(run, *wall_time_s, *cpu_time_s)
            }
        }
    }
}

/// Runs `run` to its end on this thread; its times include the shared approach's.
fn finish_alone(run: SimulatedRun, approach_wall_s: f64, approach_cpu_s: Option<f64>) -> RunResult {
    let mut summary = run
        .run_to_end(|_| Ok::<(), std::convert::Infallible>(()))
        .map_err(StreamError::into_fault)?
        .summary;
    summary.wall_time_s += approach_wall_s;
    summary.cpu_time_s = summary
        .cpu_time_s
        .zip(approach_cpu_s)
        .map(|(alone, shared)| alone + shared);
    Ok(summary)
}
