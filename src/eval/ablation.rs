//! The ablation of this project's extensions beyond the paper: the extended preset with each
//! extension turned off in turn, against all on and all off (the paper's scheme), on the cases
//! the extensions are for.

use serde::Serialize;

use crate::common::axes::Axes;
use crate::common::files::FileError;
use crate::control::ControllerKind;
use crate::eval::experiments::{self, RunSummary};
use crate::host::backend::BackendFault;
use crate::params::{ControllerParams, Preset};
use crate::sim::scenario::{RunSetup, Scenario};

/// One variant of the extended preset.
#[derive(Clone, Copy, Debug)]
pub struct Variant {
    pub name: &'static str,
    /// What the variant changes in the extended preset's controller parameters.
    pub apply: fn(&mut ControllerParams),
}

/// All on, each off in turn, all off.
pub const VARIANTS: [Variant; 8] = [
    Variant {
        name: "extended (all on)",
        apply: |_| {},
    },
    Variant {
        name: "without stopping before the latch",
        apply: |c| c.transition.stopping_deceleration_m_per_s2 = 0.0,
    },
    Variant {
        name: "without bumpless transfer",
        apply: |c| c.inner.bumpless_transfer = false,
    },
    Variant {
        name: "without release feed-forward",
        apply: |c| c.transition.release_feedforward = 0.0,
    },
    Variant {
        name: "without lagged F_h in eq. (4)",
        apply: |c| c.observer.lag_human_force = false,
    },
    Variant {
        name: "without x_d latched at x_m",
        apply: |c| c.transition.latch_command_position = false,
    },
    Variant {
        name: "without the speed lead (eq. PL)",
        apply: |c| c.inner.speed_lead = Axes::zeros(),
    },
    Variant {
        name: "paper (all off)",
        apply: |c| {
            c.inner.speed_lead = Axes::zeros();
            c.transition.stopping_deceleration_m_per_s2 = 0.0;
            c.inner.bumpless_transfer = false;
            c.transition.release_feedforward = 0.0;
            c.observer.lag_human_force = false;
            c.transition.latch_command_position = false;
        },
    },
];

/// A case of the ablation: a shipped scenario with overrides.
#[derive(Clone, Copy, Debug)]
pub struct Case {
    pub name: &'static str,
    pub scenario_file: &'static str,
    pub overrides: &'static [&'static str],
}

/// The cases: a switch while moving (Exp1 switched at 1.5 s), the shipped Exp2 handover, the
/// hardest handover of the Exp2 grid (0.1 s release, 2e5 N/m, the nearly friction-free gantry),
/// and the stiff friction-free contact that cycles through the loop's delay (issue 22).
pub const CASES: [Case; 4] = [
    Case {
        name: "exp1, switch at 1.5 s (moving)",
        scenario_file: "exp1.json",
        overrides: &["operator.actions.1.at_s=1.5"],
    },
    Case {
        name: "exp2 shipped",
        scenario_file: "exp2.json",
        overrides: &[],
    },
    Case {
        name: "exp2, 0.1 s release, 2e5 N/m, F_c,z 0.5 N",
        scenario_file: "exp2.json",
        overrides: &[
            "operator.release_time_s=0.1",
            "plant.platform.stiffness_n_per_m=2e5",
            "plant.coulomb_friction_n.z=0.5",
            "plant.static_friction_n.z=0.5",
        ],
    },
    Case {
        name: "exp2, 1e6 N/m, friction-free Z (the limit cycle)",
        scenario_file: "exp2.json",
        overrides: &[
            "plant.platform.stiffness_n_per_m=1e6",
            "plant.coulomb_friction_n.z=0",
            "plant.static_friction_n.z=0",
        ],
    },
];

/// Why the ablation could not run.
#[derive(Debug, thiserror::Error)]
pub enum AblationError {
    #[error(transparent)]
    Scenario(#[from] FileError),
    #[error("{case} with {variant}: {fault}")]
    Run {
        case: &'static str,
        variant: &'static str,
        fault: Box<BackendFault>,
    },
}

/// One cell of the ablation: a variant on a case.
#[derive(Clone, Debug, Serialize)]
pub struct AblationRun {
    pub variant: &'static str,
    pub case: &'static str,
    pub summary: RunSummary,
}

/// Runs every variant of `extended` on every case (in parallel), row by row.
pub fn run(extended: &Preset) -> Result<Vec<AblationRun>, AblationError> {
    use rayon::prelude::*;
    let cells: Vec<(Variant, Case)> = VARIANTS
        .iter()
        .flat_map(|v| CASES.iter().map(move |c| (*v, *c)))
        .collect();
    cells
        .par_iter()
        .map(|(variant, case)| {
            let mut preset = extended.clone();
            (variant.apply)(&mut preset.controller);
            let mut setup = RunSetup {
                preset,
                scenario: Scenario::shipped(case.scenario_file)?,
            };
            setup.set_all(case.overrides.iter().map(|assignment| ("--set", *assignment)))?;
            let summary = experiments::run(&setup, ControllerKind::Proposed)
                .map_err(|fault| AblationError::Run {
                    case: case.name,
                    variant: variant.name,
                    fault: Box::new(fault),
                })?
                .summary;
            Ok(AblationRun {
                variant: variant.name,
                case: case.name,
                summary,
            })
        })
        .collect()
}
