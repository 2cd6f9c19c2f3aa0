//! `Cvode::step_to` and `reinit` allocate nothing once made, so an ME slave's step loop stays
//! free of allocations (the master's tests/zero_alloc.rs holds the loop to that). A counting
//! global allocator sees this thread's Rust allocations only. SUNDIALS' C code allocates with
//! malloc, unseen here: when it sets up, reports an error, and each time its difference-quotient
//! Jacobian is formed (a vector header, made and freed: `cvLsDenseDQJac`).

use std::alloc::{GlobalAlloc, Layout, System as Malloc};
use std::cell::Cell;

use ode::{Cvode, Settings, Solver, SolverError, System};

struct CountingAllocator;

thread_local! {
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    // The allocator also runs while this thread's locals are destroyed.
    let _ = COUNT.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every call goes to the system allocator as it came; counting is all that is added.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's promises, passed on.
        unsafe { Malloc.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: as above.
        unsafe { Malloc.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: as above.
        unsafe { Malloc.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { Malloc.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn allocations() -> u64 {
    COUNT.with(Cell::get)
}

struct Ball;

impl System for Ball {
    fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        dx[0] = x[1];
        dx[1] = -9.81;
        Ok(())
    }
    fn event_indicators(&mut self, _t: f64, x: &[f64], z: &mut [f64]) -> Result<(), String> {
        z[0] = x[0];
        Ok(())
    }
}

#[test]
fn stepping_and_restarting_allocate_nothing() -> Result<(), SolverError> {
    let mut cvode = Cvode::new(&Settings {
        states: 2,
        indicators: 1,
        relative_tolerance: 1e-6,
        absolute_tolerances: vec![1e-8; 2],
    })?;
    let mut x = [1.0, 0.0];
    let mut time = 0.0;
    cvode.reinit(time, &x)?;
    let before = allocations();
    let mut bounces = 0;
    for i in 1..=300 {
        let stop = 0.01 * f64::from(i);
        while time < stop {
            let reached = cvode.step_to(&mut Ball, stop, &mut x)?;
            time = reached.time;
            if reached.crossing {
                bounces += 1;
                x = [0.0, -0.8 * x[1]];
                cvode.reinit(time, &x)?;
            }
        }
    }
    let statistics = cvode.statistics();
    assert_eq!(allocations() - before, 0, "{statistics:?}");
    assert!(bounces >= 3, "{bounces} bounces in 3 s");
    Ok(())
}
