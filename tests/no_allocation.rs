//! The real-time path allocates nothing: a counting global allocator watches a controller step and
//! a whole simulated sample (controller, plant sub-steps, scripted operator).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use handoff::backend::Backend;
use handoff::backend::sim::SimulatedGantry;
use handoff::control::{Controller, ControllerKind, Mode};
use handoff::control_loop::ControlLoop;
use handoff::params::Preset;
use handoff::scenario::Scenario;

struct CountingAllocator;

thread_local! {
    // Per thread, so tests running in parallel do not count each other's allocations.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|count| count.set(count.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

#[test]
fn controller_steps_and_simulated_samples_do_not_allocate() {
    let params = Preset::paper().controller;
    let scenario = Scenario::shipped("exp3.json").unwrap();
    for kind in ControllerKind::ALL {
        let mut gantry = SimulatedGantry::from_scenario(&scenario, params.sample_time_s);
        let mut controller = Controller::new(kind);
        let mut mode = Mode::Augmentation;
        // Warm up (first step initialises), then count over a switch and both modes.
        let m = gantry.read().unwrap();
        let out = controller.step(&params, &m, mode);
        gantry.write(&out.command).unwrap();
        let count = allocations_during(|| {
            for k in 0..5000 {
                if k == 2500 {
                    mode = Mode::Autonomous;
                }
                let m = gantry.read().unwrap();
                let out = controller.step(&params, &m, mode);
                gantry.write(&out.command).unwrap();
            }
        });
        assert_eq!(count, 0, "{kind}: {count} allocations in 5000 samples");
    }
}

#[test]
fn the_control_loop_tick_does_not_allocate() {
    let params = Preset::paper().controller;
    let scenario = Scenario::shipped("exp2.json").unwrap();
    let gantry = SimulatedGantry::from_scenario(&scenario, params.sample_time_s);
    let mut control = ControlLoop::new(Box::new(gantry), ControllerKind::Proposed, params);
    control.step().unwrap();
    let count = allocations_during(|| {
        for _ in 0..5000 {
            control.step().unwrap();
        }
    });
    assert_eq!(count, 0);
}
