//! The step loop allocates nothing and talks to each FMU once per direction per step.
//!
//! A counting global allocator counts the allocations made on the current thread. A run's
//! setup (the plan, initialization) allocates; what matters is whether the steps do, so each
//! check runs the same system for N and 2N steps and compares the counts: equal counts mean
//! zero allocations per step, whatever the setup costs.
//!
//! Three views of the loop:
//! - the real FMUs of `ArmControl.ssp` loaded through the importer: counts the master's side
//!   (an FMU's cdylib has its own allocator, which this one does not see);
//! - the same two models run in this process through the export layer's generic entry points
//!   (`fmi2::export::get_real::<M>` and friends, exactly what the cdylibs' `fmi2*` symbols
//!   call): counts the FMU side too, export layer and model code;
//! - a counting wrapper around the slaves: one get and one set per FMU per step.
//!
//! `ArmControl.ssp` is built by `cargo xtask fmus`; without it these tests fail and say so.

// Helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System as SystemAllocator};
use std::cell::{Cell, RefCell};
use std::ffi::CString;
use std::rc::Rc;

use fmi2::abi::{Fmi2CallbackFunctions, Fmi2Component, FMI2_CO_SIMULATION, FMI2_FALSE, FMI2_OK};
use fmi2::export::Model;
use master::algorithm::{self, Algorithm, Experiment, Observer, Values};
use master::importer::InstanceOptions;
use master::session::LoadedSystem;
use master::slave::{Slave, SlaveError, StepOutcome};
use master::system::{parse_param_argument, System};

struct Counting;

thread_local! {
    // Per thread, so that tests running in parallel do not see each other's allocations.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn bump() {
    // try_with: the allocator is also called while thread-locals are being torn down.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        SystemAllocator.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        SystemAllocator.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        SystemAllocator.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        SystemAllocator.dealloc(ptr, layout)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

fn open(parameter_set: &str) -> LoadedSystem {
    let path = common::arm_control_ssp();
    assert!(
        path.is_file(),
        "{} is missing: run `cargo xtask fmus` first to build and package the FMUs",
        path.display()
    );
    LoadedSystem::open(&path, Some(parameter_set), &[]).unwrap()
}

/// Records every real output into a buffer sized before the run: what a recorder off the
/// hot path looks like.
struct Preallocated {
    rows: Vec<f64>,
}

impl Preallocated {
    fn for_run(system_outputs: usize, steps: u64) -> Preallocated {
        Preallocated {
            rows: Vec::with_capacity((steps as usize + 1) * (system_outputs + 1)),
        }
    }
}

impl Observer for Preallocated {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        // Never past the capacity: a push that reallocated would be counted against the loop.
        if self.rows.len() + 1 + values.real.len() <= self.rows.capacity() {
            self.rows.push(time);
            self.rows.extend_from_slice(&values.real);
        }
        Ok(())
    }
}

const H: f64 = 1e-3;

/// Allocations made by a whole `algorithm::run` of `steps` steps (slaves made beforehand).
fn allocations_of_run(
    system: &System,
    mut slaves: Vec<Box<dyn Slave>>,
    steps: u64,
    algorithm: Algorithm,
) -> u64 {
    let experiment = Experiment {
        start: 0.0,
        stop: steps as f64 * H,
        step: H,
    };
    let outputs = algorithm::Plan::new(system).outputs().len();
    let mut recorder = Preallocated::for_run(outputs, steps);
    let before = allocations();
    let done = algorithm::run(system, &mut slaves, &experiment, algorithm, &mut recorder).unwrap();
    let after = allocations();
    assert_eq!(done.rows, steps + 1);
    // Not all zero: the counter is live, and the setup (plan, parameters) does allocate.
    assert!(after > before, "the counting allocator saw nothing");
    assert_eq!(recorder.rows.len(), (steps as usize + 1) * (outputs + 1));
    drop(slaves);
    after - before
}

/// Runs N and 2N steps and returns the two counts, which are equal when steps allocate nothing.
fn per_step_check(
    mut make: impl FnMut() -> (Rc<System>, Vec<Box<dyn Slave>>),
    algorithm: Algorithm,
) {
    let (system, slaves) = make();
    let short = allocations_of_run(&system, slaves, 1000, algorithm);
    let (system, slaves) = make();
    let long = allocations_of_run(&system, slaves, 2000, algorithm);
    assert_eq!(
        short,
        long,
        "{algorithm:?}: 1000 steps allocated {short} times, 2000 steps {long} times: the step \
         loop allocates about {} times per step",
        (long as f64 - short as f64) / 1000.0
    );
}

#[test]
fn the_master_allocates_nothing_per_step_with_the_real_fmus() {
    for set in ["fig4", "fig6"] {
        let loaded = Rc::new(open(set));
        for algorithm in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
            per_step_check(
                || {
                    let slaves = loaded.instantiate(&InstanceOptions::default()).unwrap();
                    (Rc::new(loaded.system.clone()), slaves)
                },
                algorithm,
            );
        }
    }
}

/// One instance of model `M` in this process, driven through the export layer's entry points
/// with the C ABI's pointers and lengths, as the cdylib's `fmi2*` symbols drive it.
struct InProcess<M: Model> {
    component: Fmi2Component,
    name: String,
    _model: std::marker::PhantomData<M>,
}

impl<M: Model> InProcess<M> {
    fn new(name: &str) -> InProcess<M> {
        let callbacks = Fmi2CallbackFunctions {
            // No logger: a failing call shows up as its status, which the tests check.
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        };
        let instance = CString::new(name).unwrap();
        let guid = CString::new(M::table().guid()).unwrap();
        // SAFETY: every pointer is valid for the call; the export layer copies what it keeps.
        let component = unsafe {
            fmi2::export::instantiate::<M>(
                instance.as_ptr(),
                FMI2_CO_SIMULATION,
                guid.as_ptr(),
                c"file:///nonexistent".as_ptr(),
                &callbacks,
                FMI2_FALSE,
                FMI2_FALSE,
            )
        };
        assert!(!component.is_null(), "{name}: instantiate failed");
        InProcess {
            component,
            name: name.to_string(),
            _model: std::marker::PhantomData,
        }
    }

    fn check(&self, call: &'static str, status: i32) -> Result<(), SlaveError> {
        if status == FMI2_OK {
            Ok(())
        } else {
            Err(SlaveError {
                slave: self.name.clone(),
                call,
                status: format!("status {status}"),
                message: String::new(),
            })
        }
    }
}

impl<M: Model> Drop for InProcess<M> {
    fn drop(&mut self) {
        // SAFETY: the component came from instantiate and is freed once.
        unsafe { fmi2::export::free_instance::<M>(self.component) }
    }
}

// SAFETY for every call below: the component is live, and each array holds the length passed.
impl<M: Model> Slave for InProcess<M> {
    fn name(&self) -> &str {
        &self.name
    }
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), SlaveError> {
        let status = unsafe {
            fmi2::export::setup_experiment::<M>(
                self.component,
                i32::from(tolerance.is_some()),
                tolerance.unwrap_or(0.0),
                start,
                i32::from(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        };
        self.check("fmi2SetupExperiment", status)
    }
    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        let status = unsafe { fmi2::export::enter_initialization_mode::<M>(self.component) };
        self.check("fmi2EnterInitializationMode", status)
    }
    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        let status = unsafe { fmi2::export::exit_initialization_mode::<M>(self.component) };
        self.check("fmi2ExitInitializationMode", status)
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        let status = unsafe {
            fmi2::export::set_real::<M>(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetReal", status)
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        let status = unsafe {
            fmi2::export::get_real::<M>(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                values.as_mut_ptr(),
            )
        };
        self.check("fmi2GetReal", status)
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), SlaveError> {
        let status = unsafe {
            fmi2::export::set_integer::<M>(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetInteger", status)
    }
    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), SlaveError> {
        let status = unsafe {
            fmi2::export::get_integer::<M>(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                values.as_mut_ptr(),
            )
        };
        self.check("fmi2GetInteger", status)
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), SlaveError> {
        let values: Vec<i32> = values.iter().map(|&b| i32::from(b)).collect();
        let status = unsafe {
            fmi2::export::set_boolean::<M>(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetBoolean", status)
    }
    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), SlaveError> {
        let mut raw = vec![0; vrs.len()];
        let status = unsafe {
            fmi2::export::get_boolean::<M>(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                raw.as_mut_ptr(),
            )
        };
        for (v, r) in values.iter_mut().zip(raw) {
            *v = r != FMI2_FALSE;
        }
        self.check("fmi2GetBoolean", status)
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepOutcome, SlaveError> {
        let status = unsafe { fmi2::export::do_step::<M>(self.component, t, h, 1) };
        self.check("fmi2DoStep", status)
            .map(|()| StepOutcome::Complete)
    }
    fn terminate(&mut self) -> Result<(), SlaveError> {
        let status = unsafe { fmi2::export::terminate::<M>(self.component) };
        self.check("fmi2Terminate", status)
    }
}

/// The system's components as in-process instances of the two models.
fn in_process_slaves(system: &System) -> Vec<Box<dyn Slave>> {
    system
        .components
        .iter()
        .map(|c| -> Box<dyn Slave> {
            match c.model.model_name.as_str() {
                "TwoLinkArm" => Box::new(InProcess::<plant_fmu::fmu::TwoLinkArm>::new(&c.name)),
                "BacksteppingSMC" => {
                    Box::new(InProcess::<controller::fmu::BacksteppingSmc>::new(&c.name))
                }
                other => panic!("no in-process model for {other}"),
            }
        })
        .collect()
}

#[test]
fn the_fmu_code_allocates_nothing_per_step() {
    // Every controller variant: their laws differ (powers, the torque limit).
    for set in ["fig4", "fig5", "fig6", "fig7"] {
        let system = Rc::new(open(set).system);
        for algorithm in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
            per_step_check(|| (system.clone(), in_process_slaves(&system)), algorithm);
        }
    }
}

#[test]
fn the_in_process_models_run_the_same_loop_as_the_fmus() {
    // The check above is worth something only if those slaves are the FMUs' code: the same
    // run through the real FMUs gives the same rows, bit for bit.
    let loaded = open("fig6");
    let steps = 200;
    let experiment = Experiment {
        start: 0.0,
        stop: steps as f64 * H,
        step: H,
    };
    let rows = |mut slaves: Vec<Box<dyn Slave>>| {
        let outputs = algorithm::Plan::new(&loaded.system).outputs().len();
        let mut recorder = Preallocated::for_run(outputs, steps);
        algorithm::run(
            &loaded.system,
            &mut slaves,
            &experiment,
            Algorithm::GaussSeidel,
            &mut recorder,
        )
        .unwrap();
        recorder.rows
    };
    let real = rows(loaded.instantiate(&InstanceOptions::default()).unwrap());
    let in_process = rows(in_process_slaves(&loaded.system));
    assert_eq!(
        real.len(),
        (steps as usize + 1) * 17,
        "16 outputs and the time"
    );
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&real), bits(&in_process));
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Calls {
    get_real: u64,
    set_real: u64,
    other_get_set: u64,
    do_step: u64,
}

/// Counts the calls a slave receives during the steps, and forwards them.
struct CountingSlave {
    inner: Box<dyn Slave>,
    calls: Rc<RefCell<Calls>>,
}

impl Slave for CountingSlave {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.inner.setup_experiment(tolerance, start, stop)
    }
    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        self.inner.enter_initialization_mode()
    }
    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        // Only the steps count: initialization sets parameters in calls of their own.
        *self.calls.borrow_mut() = Calls::default();
        self.inner.exit_initialization_mode()
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        self.calls.borrow_mut().set_real += 1;
        self.inner.set_real(vrs, values)
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        self.calls.borrow_mut().get_real += 1;
        self.inner.get_real(vrs, values)
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), SlaveError> {
        self.calls.borrow_mut().other_get_set += 1;
        self.inner.set_integer(vrs, values)
    }
    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), SlaveError> {
        self.calls.borrow_mut().other_get_set += 1;
        self.inner.get_integer(vrs, values)
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), SlaveError> {
        self.calls.borrow_mut().other_get_set += 1;
        self.inner.set_boolean(vrs, values)
    }
    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), SlaveError> {
        self.calls.borrow_mut().other_get_set += 1;
        self.inner.get_boolean(vrs, values)
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepOutcome, SlaveError> {
        self.calls.borrow_mut().do_step += 1;
        self.inner.do_step(t, h)
    }
    fn terminate(&mut self) -> Result<(), SlaveError> {
        self.inner.terminate()
    }
}

#[test]
fn each_fmu_is_read_once_and_written_once_per_step() {
    // A parameter set on top, so that initialization has parameters to set in the same
    // calls; they must not leak into the step counts.
    let param = parse_param_argument("controller.k2=30").unwrap();
    let path = common::arm_control_ssp();
    assert!(
        path.is_file(),
        "{} is missing: run `cargo xtask fmus`",
        path.display()
    );
    let loaded = LoadedSystem::open(&path, Some("fig5"), &[param]).unwrap();
    let steps = 500u64;
    for algorithm in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
        let counts: Vec<Rc<RefCell<Calls>>> = loaded
            .system
            .components
            .iter()
            .map(|_| Rc::default())
            .collect();
        let mut slaves: Vec<Box<dyn Slave>> = in_process_slaves(&loaded.system)
            .into_iter()
            .zip(&counts)
            .map(|(inner, calls)| -> Box<dyn Slave> {
                Box::new(CountingSlave {
                    inner,
                    calls: calls.clone(),
                })
            })
            .collect();
        let experiment = Experiment {
            start: 0.0,
            stop: steps as f64 * H,
            step: H,
        };
        let mut recorder = Preallocated::for_run(16, steps);
        algorithm::run(
            &loaded.system,
            &mut slaves,
            &experiment,
            algorithm,
            &mut recorder,
        )
        .unwrap();
        // Points t_0 ..= t_N each have one exchange; steps happen between them.
        let points = steps + 1;
        for (component, calls) in loaded.system.components.iter().zip(&counts) {
            let expected = Calls {
                get_real: points,
                // Under Jacobi the inputs are set before each step only, not at the last
                // point (there is no step after it).
                set_real: match algorithm {
                    Algorithm::GaussSeidel => points,
                    Algorithm::Jacobi => steps,
                },
                other_get_set: 0,
                do_step: steps,
            };
            assert_eq!(
                *calls.borrow(),
                expected,
                "{algorithm:?}: calls on {} over {steps} steps",
                component.name
            );
        }
    }
}

/// Allocations made by a whole run of `steps` steps with the controller stepping every 4
/// (`--step-of`), the plant every step.
fn allocations_of_multirate_run(
    system: &System,
    mut slaves: Vec<Box<dyn Slave>>,
    steps: u64,
    algorithm: Algorithm,
) -> u64 {
    let experiment = Experiment {
        start: 0.0,
        stop: steps as f64 * H,
        step: H,
    };
    let factors: Vec<u64> = system
        .components
        .iter()
        .map(|c| if c.name == "controller" { 4 } else { 1 })
        .collect();
    assert!(factors.contains(&4), "no controller in {}", system.file);
    let options = algorithm::RunOptions {
        algorithm,
        step_factors: factors,
        ..algorithm::RunOptions::default()
    };
    let mut plan = algorithm::Plan::new(system);
    let outputs = plan.outputs().len();
    let mut recorder = Preallocated::for_run(outputs, steps);
    let before = allocations();
    let done = algorithm::run_with(
        system,
        &mut slaves,
        &mut plan,
        &experiment,
        &options,
        &mut recorder,
    )
    .unwrap();
    let after = allocations();
    assert_eq!(done.rows, steps + 1);
    assert!(after > before, "the counting allocator saw nothing");
    drop(slaves);
    after - before
}

#[test]
fn several_rates_allocate_nothing_per_step() {
    let loaded = open("fig4");
    for algorithm in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
        let count = |steps| {
            let slaves = loaded.instantiate(&InstanceOptions::default()).unwrap();
            allocations_of_multirate_run(&loaded.system, slaves, steps, algorithm)
        };
        let (short, long) = (count(1000), count(2000));
        assert_eq!(
            short, long,
            "{algorithm:?} with the controller every 4 steps: 1000 steps allocated {short} \
             times, 2000 steps {long}"
        );
    }
}
