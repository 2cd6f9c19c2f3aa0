//! Input extrapolation from an FMU's own output derivatives: where the source of an input
//! declares `maxOutputDerivativeOrder` > 0, the derivatives passed to an FMU that
//! interpolates its inputs are the source's (`fmi2GetRealOutputDerivatives`), from the
//! first step on, instead of the polynomial through past exchanges; orders the source does
//! not compute still come from the polynomial. Mock slaves: a source `y = t^3` that knows
//! its derivatives exactly, and a gain that records the derivatives it is given.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::cell::RefCell;
use std::rc::Rc;

use common::{gain_model, source_model, spec};
use master::algorithm::{run_with, Algorithm, Experiment, Observer, Plan, RunOptions, Values};
use master::slave::{Slave, SlaveError, StepOutcome};
use master::ssp::Connection;
use master::system::System;

/// `y = t^3` at the current time, with its first and second derivatives up to `order`.
struct Cubic {
    time: f64,
    order: u32,
    asked: Rc<RefCell<u32>>,
}

/// A gain `y = u` that interpolates its input and records `(t, order, value)` of every
/// derivative it is given.
struct Taker {
    time: f64,
    u: f64,
    given: Rc<RefCell<Vec<(f64, i32, f64)>>>,
}

fn not_needed() -> Result<(), SlaveError> {
    Ok(())
}

impl Slave for Cubic {
    fn name(&self) -> &str {
        "src"
    }
    fn setup_experiment(
        &mut self,
        _: Option<f64>,
        t: f64,
        _: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.time = t;
        not_needed()
    }
    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        not_needed()
    }
    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        not_needed()
    }
    fn set_real(&mut self, _: &[u32], _: &[f64]) -> Result<(), SlaveError> {
        not_needed()
    }
    fn get_real(&mut self, _: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        values.fill(self.time.powi(3));
        Ok(())
    }
    fn set_integer(&mut self, _: &[u32], _: &[i32]) -> Result<(), SlaveError> {
        not_needed()
    }
    fn get_integer(&mut self, _: &[u32], _: &mut [i32]) -> Result<(), SlaveError> {
        not_needed()
    }
    fn set_boolean(&mut self, _: &[u32], _: &[bool]) -> Result<(), SlaveError> {
        not_needed()
    }
    fn get_boolean(&mut self, _: &[u32], _: &mut [bool]) -> Result<(), SlaveError> {
        not_needed()
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepOutcome, SlaveError> {
        self.time = t + h;
        Ok(StepOutcome::Complete)
    }
    fn terminate(&mut self) -> Result<(), SlaveError> {
        not_needed()
    }
    fn max_output_derivative_order(&self) -> u32 {
        self.order
    }
    fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<(), SlaveError> {
        *self.asked.borrow_mut() += 1;
        assert_eq!(vrs.len(), orders.len());
        for (v, &order) in values.iter_mut().zip(orders) {
            assert!(
                order >= 1 && order as u32 <= self.order,
                "order {order} asked"
            );
            *v = match order {
                1 => 3.0 * self.time * self.time,
                _ => 6.0 * self.time,
            };
        }
        Ok(())
    }
}

impl Slave for Taker {
    fn name(&self) -> &str {
        "gain"
    }
    fn setup_experiment(
        &mut self,
        _: Option<f64>,
        t: f64,
        _: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.time = t;
        not_needed()
    }
    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        not_needed()
    }
    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        not_needed()
    }
    fn set_real(&mut self, _: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        self.u = values[0];
        Ok(())
    }
    fn get_real(&mut self, _: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        values.fill(self.u);
        Ok(())
    }
    fn set_integer(&mut self, _: &[u32], _: &[i32]) -> Result<(), SlaveError> {
        not_needed()
    }
    fn get_integer(&mut self, _: &[u32], _: &mut [i32]) -> Result<(), SlaveError> {
        not_needed()
    }
    fn set_boolean(&mut self, _: &[u32], _: &[bool]) -> Result<(), SlaveError> {
        not_needed()
    }
    fn get_boolean(&mut self, _: &[u32], _: &mut [bool]) -> Result<(), SlaveError> {
        not_needed()
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepOutcome, SlaveError> {
        self.time = t + h;
        Ok(StepOutcome::Complete)
    }
    fn terminate(&mut self) -> Result<(), SlaveError> {
        not_needed()
    }
    fn can_interpolate_inputs(&self) -> bool {
        true
    }
    fn set_real_input_derivatives(
        &mut self,
        _: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<(), SlaveError> {
        for (&order, &value) in orders.iter().zip(values) {
            self.given.borrow_mut().push((self.time, order, value));
        }
        Ok(())
    }
}

struct Nothing;

impl Observer for Nothing {
    fn record(&mut self, _: f64, _: &Values) -> std::io::Result<()> {
        Ok(())
    }
}

/// src.y -> gain.u over 0..1 s in steps of 1/8 (exact in binary), extrapolation `order`,
/// the source computing derivatives up to `provided`: what the gain was given, and how
/// often the source was asked.
fn derivatives_given(
    order: u8,
    provided: u32,
    algorithm: Algorithm,
) -> (Vec<(f64, i32, f64)>, u32) {
    let system = System::resolve(
        "pair.ssd",
        vec![spec("src", source_model()), spec("gain", gain_model())],
        &[Connection {
            start_element: Some("src".into()),
            start_connector: "y".into(),
            end_element: Some("gain".into()),
            end_connector: "u".into(),
        }],
        &[],
    )
    .unwrap();
    let given = Rc::new(RefCell::new(Vec::new()));
    let asked = Rc::new(RefCell::new(0));
    let mut slaves: Vec<Box<dyn Slave>> = vec![
        Box::new(Cubic {
            time: 0.0,
            order: provided,
            asked: Rc::clone(&asked),
        }),
        Box::new(Taker {
            time: 0.0,
            u: 0.0,
            given: Rc::clone(&given),
        }),
    ];
    let mut plan = Plan::new(&system);
    plan.set_extrapolation(order);
    let experiment = Experiment {
        start: 0.0,
        stop: 1.0,
        step: 0.125,
    };
    let options = RunOptions {
        algorithm,
        ..RunOptions::default()
    };
    run_with(
        &system,
        &mut slaves,
        &mut plan,
        &experiment,
        &options,
        &mut Nothing,
    )
    .unwrap();
    let given = given.borrow().clone();
    let asked = *asked.borrow();
    (given, asked)
}

#[test]
fn the_source_s_own_first_derivative_is_passed_from_the_first_step() {
    for algorithm in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
        let (given, asked) = derivatives_given(1, 1, algorithm);
        // Every point's inputs: t = 0, 1/8, ..., 7/8, and for Gauss-Seidel, whose exchange
        // sets them, the stop time's too (Jacobi sets inputs only before a step).
        let points = if algorithm == Algorithm::GaussSeidel {
            9
        } else {
            8
        };
        let expected: Vec<(f64, i32, f64)> = (0..points)
            .map(|k| {
                let t = k as f64 * 0.125;
                (t, 1, 3.0 * t * t)
            })
            .collect();
        assert_eq!(given, expected, "{algorithm:?}");
        assert_eq!(asked, 9, "once per point, the stop time's included");
    }
}

#[test]
fn orders_the_source_does_not_compute_come_from_the_polynomial() {
    let (given, _) = derivatives_given(2, 1, Algorithm::GaussSeidel);
    for &(t, order, value) in &given {
        match order {
            1 => assert_eq!(value, 3.0 * t * t, "t = {t}"),
            // Newton's second divided difference of t^3 through t, t - h, t - 2h is
            // 3t - 3h, so the polynomial's second derivative is 6(t - h).
            _ => assert!(
                (value - 6.0 * (t - 0.125)).abs() < 1e-12,
                "t = {t}: {value}"
            ),
        }
    }
    let seconds = given.iter().filter(|g| g.1 == 2).count();
    assert_eq!(seconds, 7, "from the third point on: {given:?}");
}

#[test]
fn a_source_that_computes_both_orders_gives_both() {
    let (given, _) = derivatives_given(2, 2, Algorithm::GaussSeidel);
    assert_eq!(given.len(), 18, "{given:?}");
    for &(t, order, value) in &given {
        let expected = if order == 1 { 3.0 * t * t } else { 6.0 * t };
        assert_eq!(value, expected, "t = {t}, order {order}");
    }
}

#[test]
fn without_extrapolation_no_derivative_is_asked_or_given() {
    let (given, asked) = derivatives_given(0, 2, Algorithm::GaussSeidel);
    assert!(given.is_empty(), "{given:?}");
    assert_eq!(asked, 0);
    // A source that computes none: the polynomial alone, from the second point on.
    let (given, asked) = derivatives_given(1, 0, Algorithm::GaussSeidel);
    assert_eq!(asked, 0);
    assert_eq!(given.len(), 8);
}
