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
