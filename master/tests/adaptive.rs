//! The error-controlled step ([`run_adaptive`]) with the real FMUs of `ArmControl.ssp`: a
//! rejected pair of steps leaves no trace. Every variable of both FMUs (states, outputs,
//! locals, the controller's estimate) is recorded at every row; a run whose controller
//! rejects some pairs equals, bit for bit, a run that is never offered them.
//!
//! `ArmControl.ssp` is built by `cargo xtask fmus`; without it these tests fail and say so.

// Helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use master::algorithm::adaptive::{run_adaptive, Judgement, Stats, StepControl, Tolerances};
use master::algorithm::{Algorithm, Experiment, Observer, Plan, RunOptions, Values};
use master::importer::InstanceOptions;
use master::session::LoadedSystem;
use master::system::VarRef;

/// One row whole: the time's bits, then the Reals' bits, the Integers and the Booleans.
type Row = (u64, Vec<u64>, Vec<i32>, Vec<bool>);

/// Every row whole, as bits.
#[derive(Default)]
struct Rows(Vec<Row>);

impl Observer for Rows {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        self.0.push((
            time.to_bits(),
            values.real.iter().map(|v| v.to_bits()).collect(),
            values.integer.clone(),
            values.boolean.clone(),
        ));
        Ok(())
    }
}

/// Offers the steps of `script` in turn, accepting or rejecting each as it says, whatever
/// the error.
struct Scripted {
    script: Vec<(f64, bool)>,
    next: usize,
}

impl StepControl for Scripted {
    fn initial(&mut self) -> f64 {
        self.script[0].0
    }
    fn judge(&mut self, _h: f64, _error: f64) -> Judgement {
        let accept = self.script[self.next % self.script.len()].1;
        self.next += 1;
        Judgement {
            accept,
            next: self.script[self.next % self.script.len()].0,
            forced: false,
        }
    }
}

/// fig6 over `stop` s, rows every 10 ms, every variable of both FMUs recorded.
fn run(script: Vec<(f64, bool)>, extrapolation: u8, algorithm: Algorithm) -> (Rows, Stats) {
    let loaded = LoadedSystem::open(&common::arm_control_ssp(), Some("fig6"), &[]).unwrap();
    let system = &loaded.system;
    let mut plan = Plan::new(system);
    plan.set_extrapolation(extrapolation);
    let every: Vec<VarRef> = system
        .components
        .iter()
        .enumerate()
        .flat_map(|(c, component)| {
            (0..component.model.variables.len()).map(move |v| VarRef {
                component: c,
                variable: v,
            })
        })
        .filter(|r| system.variable(*r).var_type.carrier().is_some())
        .collect();
    plan.add_reads(system, &every);
    let mut slaves = loaded.instantiate(&InstanceOptions::default()).unwrap();
    let options = RunOptions {
        algorithm,
        ..RunOptions::default()
    };
    let grid = Experiment {
        start: 0.0,
        stop: 0.3,
        step: 0.01,
    };
    let mut rows = Rows::default();
    let mut control = Scripted { script, next: 0 };
    let (_, stats) = run_adaptive(
        system,
        &mut slaves,
        &mut plan,
        &grid,
        &options,
        Tolerances {
            rtol: 1e-6,
            atol: 1e-6,
        },
        &mut control,
        &mut rows,
    )
    .unwrap();
    (rows, stats)
}

/// Steps that do not divide the rows' interval, so that pairs land on it shortened, and
/// rejected offers of other sizes between them.
const WITH_REJECTIONS: [(f64, bool); 7] = [
    (7e-4, true),
    (3e-3, false),
    (1.3e-3, true),
    (2.2e-3, true),
    (5e-4, false),
    (9e-5, false),
    (4e-4, true),
];

fn accepted_only() -> Vec<(f64, bool)> {
    WITH_REJECTIONS.iter().copied().filter(|s| s.1).collect()
}

fn assert_no_trace(extrapolation: u8, algorithm: Algorithm) {
    // After each rejection the script offers the next accepted step of the plain script
    // at the same point, so the two runs keep the same pairs.
    let (with, with_stats) = run(WITH_REJECTIONS.to_vec(), extrapolation, algorithm);
    let (without, without_stats) = run(accepted_only(), extrapolation, algorithm);
    assert!(with_stats.rejected > 10, "{with_stats:?}");
    assert_eq!(without_stats.rejected, 0);
    assert_eq!(with_stats.steps, without_stats.steps);
    assert!(with_stats.do_step_calls > without_stats.do_step_calls);
    assert_eq!(with.0.len(), 31, "a row every 10 ms from 0 to 0.3 s");
    for (a, b) in with.0.iter().zip(&without.0) {
        assert_eq!(
            a,
            b,
            "the row at t = {} differs after rejected steps",
            f64::from_bits(a.0)
        );
    }
}

#[test]
fn rejected_steps_leave_no_trace_gauss_seidel() {
    assert_no_trace(0, Algorithm::GaussSeidel);
}

#[test]
fn rejected_steps_leave_no_trace_jacobi() {
    assert_no_trace(0, Algorithm::Jacobi);
}

#[test]
fn rejected_steps_leave_no_trace_with_linear_extrapolation() {
    // The extrapolation remembers the exchanged values of the points it steps from: a
    // rejected pair's middle point must be forgotten with it.
    assert_no_trace(1, Algorithm::GaussSeidel);
}

/// The order in which calls were made over all slaves (`made`), and the order in which their
/// outcomes were told to the algorithm (`told`), by the number each got when made.
#[derive(Default)]
struct Order {
    made: u64,
    told: Vec<u64>,
    /// By number, whether the call was a set.
    set: Vec<bool>,
}

/// A slave that tells outcomes as one in a child process does: its sets, saves and restores
/// are made on the FMU at once but their outcomes are told only at the next flush or other
/// call, as when they wait to go out with the step. The FMU sees the calls in the same
/// order, so only the telling moves.
struct Batching {
    inner: Box<dyn master::slave::Slave>,
    order: std::rc::Rc<std::cell::RefCell<Order>>,
    hold: bool,
    held: Vec<(u64, Result<(), master::slave::SlaveError>)>,
}

impl Batching {
    fn number(&self, set: bool) -> u64 {
        let mut order = self.order.borrow_mut();
        order.set.push(set);
        order.made += 1;
        order.made - 1
    }

    /// The held outcomes told, the first failure returned.
    fn tell(&mut self) -> Result<(), master::slave::SlaveError> {
        let mut first = Ok(());
        for (n, result) in self.held.drain(..) {
            self.order.borrow_mut().told.push(n);
            if first.is_ok() {
                first = result;
            }
        }
        first
    }

    fn held_or_told(
        &mut self,
        set: bool,
        call: impl FnOnce(&mut dyn master::slave::Slave) -> Result<(), master::slave::SlaveError>,
    ) -> Result<(), master::slave::SlaveError> {
        let n = self.number(set);
        let result = call(self.inner.as_mut());
        if self.hold {
            self.held.push((n, result));
            return Ok(());
        }
        self.tell()?;
        self.order.borrow_mut().told.push(n);
        result
    }

    fn told<T>(
        &mut self,
        call: impl FnOnce(&mut dyn master::slave::Slave) -> Result<T, master::slave::SlaveError>,
    ) -> Result<T, master::slave::SlaveError> {
        let n = self.number(false);
        self.tell()?;
        let result = call(self.inner.as_mut());
        self.order.borrow_mut().told.push(n);
        result
    }
}

impl master::slave::Slave for Batching {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn fmi_version(&self) -> master::slave::FmiVersion {
        self.inner.fmi_version()
    }
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), master::slave::SlaveError> {
        self.told(|s| s.setup_experiment(tolerance, start, stop))
    }
    fn enter_initialization_mode(&mut self) -> Result<(), master::slave::SlaveError> {
        self.told(|s| s.enter_initialization_mode())
    }
    fn exit_initialization_mode(&mut self) -> Result<(), master::slave::SlaveError> {
        self.told(|s| s.exit_initialization_mode())
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), master::slave::SlaveError> {
        self.held_or_told(true, |s| s.set_real(vrs, values))
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), master::slave::SlaveError> {
        self.told(|s| s.get_real(vrs, out))
    }
    fn set_integer(
        &mut self,
        vrs: &[u32],
        values: &[i32],
    ) -> Result<(), master::slave::SlaveError> {
        self.held_or_told(true, |s| s.set_integer(vrs, values))
    }
    fn get_integer(
        &mut self,
        vrs: &[u32],
        out: &mut [i32],
    ) -> Result<(), master::slave::SlaveError> {
        self.told(|s| s.get_integer(vrs, out))
    }
    fn set_boolean(
        &mut self,
        vrs: &[u32],
        values: &[bool],
    ) -> Result<(), master::slave::SlaveError> {
        self.held_or_told(true, |s| s.set_boolean(vrs, values))
    }
    fn get_boolean(
        &mut self,
        vrs: &[u32],
        out: &mut [bool],
    ) -> Result<(), master::slave::SlaveError> {
        self.told(|s| s.get_boolean(vrs, out))
    }
    fn do_step(
        &mut self,
        t: f64,
        h: f64,
    ) -> Result<master::slave::StepOutcome, master::slave::SlaveError> {
        self.told(|s| s.do_step(t, h))
    }
    fn terminate(&mut self) -> Result<(), master::slave::SlaveError> {
        self.told(|s| s.terminate())
    }
    fn can_save_state(&self) -> bool {
        self.inner.can_save_state()
    }
    fn save_state(&mut self) -> Result<(), master::slave::SlaveError> {
        self.held_or_told(false, |s| s.save_state())
    }
    fn restore_state(&mut self) -> Result<(), master::slave::SlaveError> {
        self.held_or_told(false, |s| s.restore_state())
    }
    fn hold_sets(&mut self, hold: bool) -> bool {
        self.hold = hold;
        hold
    }
    fn flush(&mut self) -> Result<(), master::slave::SlaveError> {
        self.tell()
    }
    fn holding(&self) -> bool {
        !self.held.is_empty()
    }
}

/// Outcomes held back are told in the order the calls were made over all slaves (so that
/// the failure reported is the one in-process), saves and restores included: the arm with
/// rejected pairs, both algorithms, each slave telling as an isolated one does.
#[test]
fn held_outcomes_are_told_in_the_order_of_the_calls() {
    for algorithm in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
        let loaded = LoadedSystem::open(&common::arm_control_ssp(), Some("fig6"), &[]).unwrap();
        let system = &loaded.system;
        let mut plan = Plan::new(system);
        let order = std::rc::Rc::new(std::cell::RefCell::new(Order::default()));
        let mut slaves: Vec<Box<dyn master::slave::Slave>> = loaded
            .instantiate(&InstanceOptions::default())
            .unwrap()
            .into_iter()
            .map(|inner| {
                Box::new(Batching {
                    inner,
                    order: order.clone(),
                    hold: false,
                    held: Vec::new(),
                }) as Box<dyn master::slave::Slave>
            })
            .collect();
        let options = RunOptions {
            algorithm,
            ..RunOptions::default()
        };
        let grid = Experiment {
            start: 0.0,
            stop: 0.1,
            step: 0.01,
        };
        let mut rows = Rows::default();
        let mut control = Scripted {
            script: WITH_REJECTIONS.to_vec(),
            next: 0,
        };
        let (_, stats) = run_adaptive(
            system,
            &mut slaves,
            &mut plan,
            &grid,
            &options,
            Tolerances {
                rtol: 1e-6,
                atol: 1e-6,
            },
            &mut control,
            &mut rows,
        )
        .unwrap();
        assert!(stats.rejected > 3, "{stats:?}");
        let order = order.borrow();
        assert!(order.made > 100, "{algorithm:?}: {} calls", order.made);
        assert_eq!(order.told.len() as u64, order.made, "{algorithm:?}");
        // Every call but a set is told after all made before it and before all made after
        // it. Sets on different slaves are told slave by slave at a flush (the Jacobi
        // exchange sets the controller before the plant): among themselves only.
        let told = &order.told;
        let mut before = vec![0u64; told.len()];
        let mut highest = 0;
        for (i, &n) in told.iter().enumerate() {
            before[i] = highest;
            highest = highest.max(n + 1);
        }
        let mut lowest = u64::MAX;
        for (i, &n) in told.iter().enumerate().rev() {
            let call_set = order.set[n as usize];
            assert!(
                call_set || (before[i] <= n && n < lowest),
                "{algorithm:?}: call {n} (outcome {i}) is told out of order: {:?}",
                &told[i.saturating_sub(4)..(i + 4).min(told.len())]
            );
            lowest = lowest.min(n);
        }
    }
}
