//! What the control thread runs: the main loop, up to [`MAX_TWINS`] compared twins, and the
//! live-knob mailboxes of their simulated gantries.

use crate::common::signals::{ActuatorCommand, Measurement};
use crate::common::signals::{HandInput, PlantTruth};
use crate::control::ControllerKind;
use crate::host::backend::{Backend, BackendFault};
use crate::host::control_loop::ControlLoop;
use crate::params::ControllerParams;
use crate::sim::gantry::SimulatedGantry;
use crate::sim::plant::PlantParams;

/// The simulated gantry with a mailbox for live plant knobs, so they can reach it without a
/// downcast of the boxed backend.
struct LiveGantry {
    gantry: SimulatedGantry,
    plant_updates: rtrb::Consumer<PlantParams>,
}

impl Backend for LiveGantry {
    fn describe(&self) -> String {
        self.gantry.describe()
    }
    fn read(&mut self) -> Result<Measurement, BackendFault> {
        while let Ok(params) = self.plant_updates.pop() {
            self.gantry.set_plant_params(params);
        }
        self.gantry.read()
    }
    fn write(&mut self, command: &ActuatorCommand) -> Result<(), BackendFault> {
        self.gantry.write(command)
    }
    fn set_hand(&mut self, hand: &HandInput) {
        self.gantry.set_hand(hand);
    }
    fn truth(&self) -> Option<PlantTruth> {
        self.gantry.truth()
    }
}

/// Most twins a rig runs beside its main loop (compare mode): a tick carries one sample of
/// each in a fixed array, so publishing it allocates nothing.
pub const MAX_TWINS: usize = 3;

/// A compared loop on its own plant: it gets the main loop's hand and mode requests, and its
/// parameter set either follows the main loop's edits or stays its own (another preset).
pub(super) struct Twin {
    pub(super) control: ControlLoop,
    pub(super) plant: rtrb::Producer<PlantParams>,
    pub(super) follows_main_params: bool,
}

/// One loop to run, with up to [`MAX_TWINS`] twins that get the same hand and mode requests.
pub struct Rig {
    pub(super) main: ControlLoop,
    pub(super) main_plant: Option<rtrb::Producer<PlantParams>>,
    pub(super) twins: Vec<Twin>,
    /// Pause when the main loop's simulated time reaches this (the end of a scenario).
    pub stop_at_s: Option<f64>,
}

impl std::fmt::Debug for Rig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Rig")
            .field("main", &self.main.controller.kind)
            .field(
                "twins",
                &self.twins.iter().map(|t| t.control.controller.kind).collect::<Vec<_>>(),
            )
            .field("stop_at_s", &self.stop_at_s)
            .finish()
    }
}

fn live_gantry(gantry: SimulatedGantry) -> (Box<dyn Backend>, rtrb::Producer<PlantParams>) {
    let (producer, consumer) = rtrb::RingBuffer::new(8);
    let backend = LiveGantry {
        gantry,
        plant_updates: consumer,
    };
    (Box::new(backend), producer)
}

impl Rig {
    /// A rig over any backend (the hardware link).
    pub fn new(main: ControlLoop) -> Self {
        Self {
            main,
            main_plant: None,
            twins: Vec::new(),
            stop_at_s: None,
        }
    }

    /// A rig on the simulated gantry, whose plant knobs can change live.
    pub fn simulated(gantry: SimulatedGantry, kind: ControllerKind, params: ControllerParams) -> Self {
        let (backend, plant) = live_gantry(gantry);
        Self {
            main_plant: Some(plant),
            ..Self::new(ControlLoop::new(backend, kind, params))
        }
    }

    /// Adds a baseline controller on a twin plant (compare mode), running the main loop's
    /// parameter set and its edits.
    pub fn with_ghost(self, gantry: SimulatedGantry, kind: ControllerKind) -> Self {
        self.with_twin(gantry, kind, None)
    }

    /// Adds a controller on a twin plant (compare mode): with `own_params` it runs that set
    /// whatever the main loop's edits (another preset), else the main loop's. Beyond
    /// [`MAX_TWINS`] twins the rig is returned unchanged.
    pub fn with_twin(
        mut self,
        gantry: SimulatedGantry,
        kind: ControllerKind,
        own_params: Option<ControllerParams>,
    ) -> Self {
        if self.twins.len() >= MAX_TWINS {
            return self;
        }
        let (backend, plant) = live_gantry(gantry);
        self.twins.push(Twin {
            control: ControlLoop::new(backend, kind, own_params.unwrap_or(self.main.params)),
            plant,
            follows_main_params: own_params.is_none(),
        });
        self
    }

    pub fn with_stop_at(mut self, stop_at_s: Option<f64>) -> Self {
        self.stop_at_s = stop_at_s;
        self
    }

    pub fn main(&self) -> &ControlLoop {
        &self.main
    }

    /// The twins' loops, in the order they were added (the order of [`Tick::twins`]).
    ///
    /// [`Tick::twins`]: super::Tick::twins
    pub fn twins(&self) -> impl Iterator<Item = &ControlLoop> {
        self.twins.iter().map(|t| &t.control)
    }

    /// Every loop: what the hand, the mode requests and the faults go to.
    pub(super) fn loops(&mut self) -> impl Iterator<Item = &mut ControlLoop> {
        std::iter::once(&mut self.main).chain(self.twins.iter_mut().map(|t| &mut t.control))
    }

    /// The loops whose parameter set follows the main loop's edits and ramps.
    pub(super) fn loops_following_params(&mut self) -> impl Iterator<Item = &mut ControlLoop> {
        let twins = self.twins.iter_mut().filter(|t| t.follows_main_params);
        std::iter::once(&mut self.main).chain(twins.map(|t| &mut t.control))
    }
}
