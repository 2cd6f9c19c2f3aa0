//! The coupling algorithms over mock slaves: delays, communication points, initialization,
//! failures.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::*;
use master::algorithm::loops::{LoopSettings, LoopSolver};
use master::algorithm::{run, run_with, Algorithm, Experiment, Plan, RunError, RunOptions};
use master::results::{Columns, MemoryRecorder};
use master::slave::Slave;
use master::ssp::Connection;
use master::system::{
    AssignedValue, Causality, ComponentModel, Exchange, ModelVariable, ParameterAssignment, System,
    SystemError, VarType,
};

fn connect(a: &str, b: &str) -> Connection {
    let (ea, ca) = a.split_once('.').unwrap();
    let (eb, cb) = b.split_once('.').unwrap();
    Connection {
        start_element: Some(ea.into()),
        start_connector: ca.into(),
        end_element: Some(eb.into()),
        end_connector: cb.into(),
    }
}

fn param(name: &str, value: &str) -> ParameterAssignment {
    ParameterAssignment {
        scope: None,
        name: name.into(),
        value: AssignedValue::Text(value.into()),
        origin: "test".into(),
    }
}

/// source -> g1 (k = 2) -> g2 (k = 3).
fn chain() -> System {
    System::resolve(
        "chain.ssd",
        vec![
            spec("src", source_model()),
            spec("g1", gain_model()),
            spec("g2", gain_model()),
        ],
        &[connect("src.y", "g1.u"), connect("g1.y", "g2.u")],
        &[param("g1.k", "2"), param("g2.k", "3")],
    )
    .unwrap()
}

fn chain_slaves(log: &Log) -> Vec<Box<dyn Slave>> {
    vec![
        Mock::new("src", Kind::Source, log).boxed(),
        Mock::new("g1", Kind::Gain, log).boxed(),
        Mock::new("g2", Kind::Gain, log).boxed(),
    ]
}

fn record(
    system: &System,
    slaves: &mut [Box<dyn Slave>],
    e: Experiment,
    a: Algorithm,
) -> MemoryRecorder {
    let plan = Plan::new(system);
    let columns = Columns::all_outputs(system, &plan);
    assert_eq!(columns.names, ["src.y", "g1.y", "g2.y"]);
    let mut recorder = MemoryRecorder::new(&columns);
    run(system, slaves, &e, a, &mut recorder).unwrap();
    recorder
}

const E: Experiment = Experiment {
    start: 0.0,
    stop: 1.0,
    step: 0.125,
};

#[test]
fn gauss_seidel_passes_feedthrough_without_delay() {
    let system = chain();
    let log = Log::default();
    let r = record(&system, &mut chain_slaves(&log), E, Algorithm::GaussSeidel);
    assert_eq!(r.times.len(), 9);
    for (t, row) in r.times.iter().zip(&r.rows) {
        assert_eq!(row[0], *t);
        assert_eq!(row[1], 2.0 * t, "g1.y at t = {t}");
        assert_eq!(row[2], 6.0 * t, "g2.y at t = {t}");
    }
}

#[test]
fn jacobi_delays_each_feedthrough_by_one_step() {
    let system = chain();
    let log = Log::default();
    let r = record(&system, &mut chain_slaves(&log), E, Algorithm::Jacobi);
    let h = E.step;
    for (k, (t, row)) in r.times.iter().zip(&r.rows).enumerate() {
        assert_eq!(row[0], *t);
        // Initialization propagated t0 everywhere, so the first rows hold it.
        let t1 = if k >= 1 { t - h } else { 0.0 };
        let t2 = if k >= 2 { t - 2.0 * h } else { 0.0 };
        assert_eq!(row[1], 2.0 * t1, "g1.y at t = {t}");
        assert_eq!(row[2], 6.0 * t2, "g2.y at t = {t}");
    }
}

#[test]
fn gauss_seidel_order_follows_dependencies_not_declaration_order() {
    // Declared downstream first: the schedule must still read src before setting g1.
    let system = System::resolve(
        "x.ssd",
        vec![
            spec("g2", gain_model()),
            spec("g1", gain_model()),
            spec("src", source_model()),
        ],
        &[connect("g1.y", "g2.u"), connect("src.y", "g1.u")],
        &[],
    )
    .unwrap();
    let names: Vec<String> = system
        .schedule
        .iter()
        .map(|e| match e {
            Exchange::Get { component, .. } => {
                format!("get {}", system.components[*component].name)
            }
            Exchange::Set { component, .. } => {
                format!("set {}", system.components[*component].name)
            }
        })
        .collect();
    assert_eq!(names, ["get src", "set g1", "get g1", "set g2", "get g2"]);
}

#[test]
fn plant_and_feedthrough_controller_form_no_loop_and_use_one_call_each() {
    // The paper system's shape: a plant without feedthrough, a controller with it, in a loop.
    let system = System::resolve(
        "arm.ssd",
        vec![
            spec("plant", dahlquist_model()),
            spec("controller", gain_model()),
        ],
        &[
            connect("plant.x", "controller.u"),
            connect("controller.y", "plant.u"),
        ],
        &[param("controller.k", "-0.5")],
    )
    .unwrap();
    assert_eq!(
        system.schedule,
        [
            Exchange::Get {
                component: 0,
                outputs: vec![1]
            },
            Exchange::Set {
                component: 1,
                inputs: vec![0]
            },
            Exchange::Get {
                component: 1,
                outputs: vec![1]
            },
            Exchange::Set {
                component: 0,
                inputs: vec![0]
            },
        ]
    );
    let log = Log::default();
    let mut slaves = vec![
        Mock::new("plant", Kind::Dahlquist, &log).boxed(),
        Mock::new("controller", Kind::Gain, &log).boxed(),
    ];
    let plan = Plan::new(&system);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    let e = Experiment {
        start: 0.0,
        stop: 0.5,
        step: 0.25,
    };
    run(&system, &mut slaves, &e, Algorithm::GaussSeidel, &mut r).unwrap();
    // Each row's torque is the gain times that row's state: no delay in the loop.
    for row in &r.rows {
        assert_eq!(row[1], -0.5 * row[0]);
    }
    let calls = log.borrow();
    let start = calls.iter().position(|c| c == "plant:step(0.0)").unwrap();
    assert_eq!(
        &calls[start - 4..start],
        [
            "plant:get[1]",
            "controller:set[0]=[1.0]",
            "controller:get[1]",
            "plant:set[0]=[-0.5]"
        ]
    );
}

#[test]
fn dahlquist_follows_its_exact_solution() {
    let system = System::resolve(
        "d.ssd",
        vec![spec("d", dahlquist_model())],
        &[],
        &[param("d.lambda", "-2"), param("d.x0", "3")],
    )
    .unwrap();
    let log = Log::default();
    let mut slaves = vec![Mock::new("d", Kind::Dahlquist, &log).boxed()];
    let plan = Plan::new(&system);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    let e = Experiment {
        start: 0.0,
        stop: 1.0,
        step: 0.1,
    };
    run(&system, &mut slaves, &e, Algorithm::GaussSeidel, &mut r).unwrap();
    assert_eq!(r.rows[0][0], 3.0, "x0 was set before initialization");
    for (t, row) in r.times.iter().zip(&r.rows) {
        let exact = 3.0 * (-2.0 * t).exp();
        assert!(
            (row[0] - exact).abs() < 1e-12 * 3.0,
            "x({t}) = {} vs {exact}",
            row[0]
        );
    }
}

#[test]
fn communication_points_are_counted_not_summed() {
    let system = System::resolve("s.ssd", vec![spec("src", source_model())], &[], &[]).unwrap();
    let log = Log::default();
    let mut slaves = vec![Mock::new("src", Kind::Source, &log).boxed()];
    let e = Experiment {
        start: 0.1,
        stop: 100.1,
        step: 0.1,
    };
    let n = e.steps().unwrap();
    assert_eq!(n, 1000);
    let plan = Plan::new(&system);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    run(&system, &mut slaves, &e, Algorithm::GaussSeidel, &mut r).unwrap();
    assert_eq!(r.times.len(), 1001);
    let mut sum = e.start;
    let mut drifted = false;
    for (k, t) in r.times.iter().enumerate() {
        let expected = if k == 1000 {
            e.stop
        } else {
            e.start + k as f64 * e.step
        };
        assert_eq!(t.to_bits(), expected.to_bits(), "t_{k}");
        drifted |= sum.to_bits() != t.to_bits();
        sum += e.step;
    }
    assert!(
        drifted,
        "a running sum would have drifted, so this test tells them apart"
    );
    assert_eq!(
        *r.times.last().unwrap(),
        100.1,
        "the last point is the stop time exactly"
    );
    // The slaves were stepped from the same points.
    assert!(log
        .borrow()
        .iter()
        .any(|c| c == &format!("src:step({:?})", 0.1 + 500.0 * 0.1)));
}

/// Runs the source alone (its output is its own clock, `t + h` after each step) and returns
/// the rows and the mock's calls.
fn run_source(e: Experiment) -> (MemoryRecorder, Vec<String>) {
    let system = System::resolve("s.ssd", vec![spec("src", source_model())], &[], &[]).unwrap();
    let log = Log::default();
    let mut slaves = vec![Mock::new("src", Kind::Source, &log).boxed()];
    let plan = Plan::new(&system);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    run(&system, &mut slaves, &e, Algorithm::GaussSeidel, &mut r).unwrap();
    let calls = log.borrow().clone();
    (r, calls)
}

#[test]
fn every_slave_lands_on_the_next_grid_point_exactly() {
    // The step passed is t_{k+1} - t_k, so a slave that keeps its clock as t + h (as C
    // FMUs do) reads the master's t_{k+1} to the bit. Passing h itself would leave it an
    // ulp off at many points: 0.1 + 0.1 * 1 + 0.1 != 0.1 + 0.1 * 2 in binary, and so on.
    let e = Experiment {
        start: 0.1,
        stop: 100.1,
        step: 0.1,
    };
    let (r, _) = run_source(e);
    assert_eq!(r.times.len(), 1001);
    let mut off_with_h = 0;
    for (k, (t, row)) in r.times.iter().zip(&r.rows).enumerate() {
        assert_eq!(row[0].to_bits(), t.to_bits(), "the slave's clock at t_{k}");
        if k > 0 {
            let previous = r.times[k - 1];
            off_with_h += usize::from((previous + e.step).to_bits() != t.to_bits());
        }
    }
    assert!(
        off_with_h > 100,
        "passing h would have drifted at {off_with_h} points: the test tells the two apart"
    );
}

#[test]
fn a_step_that_does_not_divide_the_interval_shortens_the_last_step() {
    let e = Experiment {
        start: 0.0,
        stop: 1.0,
        step: 0.3,
    };
    assert_eq!(e.steps().unwrap(), 4);
    let (r, calls) = run_source(e);
    let expected = [0.0, 0.3, 0.6, 3.0 * 0.3, 1.0];
    assert_eq!(r.times, expected);
    // The clock reached each point, the last one the stop time exactly.
    assert_eq!(
        r.rows.iter().map(|row| row[0]).collect::<Vec<_>>(),
        expected
    );
    let steps: Vec<&String> = calls.iter().filter(|c| c.starts_with("src:step")).collect();
    assert_eq!(steps.len(), 4, "{calls:?}");
    for constant in [false, true] {
        assert_eq!(
            e.step_size(3, 4, constant).to_bits(),
            (1.0 - 3.0 * 0.3_f64).to_bits(),
            "the last step is the rest of the interval"
        );
        assert!(e.step_size(3, 4, constant) < 0.3 / 2.0);
    }
    // Exact: t_2 - t_1 = 0.6 - 0.3 = 0.3 in floating point; t_3 - t_2 = 0.8999999999999999
    // - 0.6 is not, and only --constant-step passes 0.3 there.
    assert_ne!(e.step_size(2, 4, false).to_bits(), 0.3_f64.to_bits());
    assert_eq!(e.step_size(2, 4, true).to_bits(), 0.3_f64.to_bits());
    // A step longer than the interval is one short step.
    let one = Experiment {
        start: 0.0,
        stop: 0.25,
        step: 1.0,
    };
    assert_eq!(one.steps().unwrap(), 1);
    assert_eq!(one.step_size(0, 1, false), 0.25);
    assert_eq!(one.step_size(0, 1, true), 0.25);
}

#[test]
fn a_ratio_within_1e_9_of_a_whole_number_is_whole() {
    let steps = |start: f64, stop: f64, step: f64| Experiment { start, stop, step }.steps();
    // 0.1 does not divide 0.3 exactly in binary (0.3 / 0.1 = 2.9999999999999996).
    assert_eq!(steps(0.0, 0.3, 0.1).unwrap(), 3);
    // The paper's experiment and a DefaultExperiment that does not divide (4 pi at 1e-5).
    assert_eq!(steps(0.0, 10.0, 1e-3).unwrap(), 10_000);
    let torsion = steps(0.0, 12.566370614359172, 1e-5).unwrap();
    assert_eq!(torsion, 1_256_638);
    // Just outside the tolerance: rounded up, with a short last step.
    assert_eq!(steps(0.0, 1.0 + 2e-9, 0.5).unwrap(), 3);
    assert_eq!(steps(0.0, 1.0 + 1e-10, 0.5).unwrap(), 2);
}

#[test]
fn impossible_grids_are_refused() {
    let err = |start: f64, stop: f64, step: f64| {
        Experiment { start, stop, step }
            .steps()
            .unwrap_err()
            .to_string()
    };
    assert!(err(0.0, 1.0, 0.0).contains("step size"));
    assert!(err(0.0, 1.0, f64::NAN).contains("step size"));
    assert!(err(1.0, 1.0, 0.1).contains("after the start time"));
    assert!(
        err(0.0, 1.0, 1e-16).contains("2^53"),
        "{}",
        err(0.0, 1.0, 1e-16)
    );
    // 2^49 unit steps still count; at 2^50 the last points are too close for the step.
    let unit = |stop: f64| {
        Experiment {
            start: 0.0,
            stop,
            step: 1.0,
        }
        .steps()
    };
    assert_eq!(unit(562_949_953_421_312.0).unwrap(), 1 << 49);
    assert!(unit(1_125_899_906_842_624.0).is_err());
    // Near t = 1e9 consecutive doubles are 1.2e-7 apart: a step of 1e-7 cannot be kept.
    let small = err(1e9, 1e9 + 1e-6, 1e-7);
    assert!(small.contains("too small"), "{small}");
}

#[test]
fn initialization_sets_parameters_then_propagates_in_dependency_order() {
    let system = chain();
    let log = Log::default();
    let mut slaves = chain_slaves(&log);
    let plan = Plan::new(&system);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    let e = Experiment {
        start: 0.5,
        stop: 1.0,
        step: 0.5,
    };
    run(&system, &mut slaves, &e, Algorithm::Jacobi, &mut r).unwrap();
    let calls = log.borrow();
    let at = |c: &str| {
        calls
            .iter()
            .position(|x| x == c)
            .unwrap_or_else(|| panic!("no {c} in {calls:?}"))
    };
    assert!(at("g1:setup") < at("g1:set[2]=[2.0]"));
    assert!(at("g1:set[2]=[2.0]") < at("g1:enter"));
    // Propagation in init mode: g2's input holds g1's initial output 2 * 0.5.
    assert!(at("g2:enter") < at("g2:set[0]=[1.0]"));
    assert!(at("g2:set[0]=[1.0]") < at("g2:exit"));
    // So even Jacobi's first row is consistent.
    assert_eq!(r.rows[0], [0.5, 1.0, 3.0]);
    assert_eq!(calls.last().map(String::as_str), Some("g2:terminate"));
}

#[test]
fn a_slave_error_stops_the_run_and_keeps_the_rows() {
    let system = chain();
    let log = Log::default();
    let mut g1 = Mock::new("g1", Kind::Gain, &log);
    g1.fail_step_at = Some(0.375);
    let mut slaves = vec![
        Mock::new("src", Kind::Source, &log).boxed(),
        g1.boxed(),
        Mock::new("g2", Kind::Gain, &log).boxed(),
    ];
    let plan = Plan::new(&system);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    let err = run(&system, &mut slaves, &E, Algorithm::GaussSeidel, &mut r).unwrap_err();
    let message = err.to_string();
    assert!(message.contains("t = 0.375"), "{message}");
    assert!(message.contains("g1"), "{message}");
    assert!(message.contains("fmi2DoStep"), "{message}");
    assert!(matches!(err, RunError::Slave { rows: 4, .. }), "{err:?}");
    assert_eq!(r.times, [0.0, 0.125, 0.25, 0.375]);
    // The others were terminated; the failed one was left alone.
    let calls = log.borrow();
    assert!(calls.iter().any(|c| c == "g2:terminate"));
    assert!(!calls.iter().any(|c| c == "g1:terminate"));
}

#[test]
fn a_non_finite_output_stops_the_run_naming_the_variable() {
    let system = chain();
    let log = Log::default();
    let mut src = Mock::new("src", Kind::Source, &log);
    src.nan_from = Some(0.25);
    let mut slaves = vec![
        src.boxed(),
        Mock::new("g1", Kind::Gain, &log).boxed(),
        Mock::new("g2", Kind::Gain, &log).boxed(),
    ];
    let plan = Plan::new(&system);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    let err = run(&system, &mut slaves, &E, Algorithm::GaussSeidel, &mut r).unwrap_err();
    let message = err.to_string();
    assert!(message.contains("t = 0.25"), "{message}");
    assert!(
        message.contains("src") && message.contains("NaN") && message.contains("y = NaN"),
        "{message}"
    );
    assert_eq!(err.rows(), 2);
    assert_eq!(r.times, [0.0, 0.125]);
}

#[test]
fn a_loop_of_feedthroughs_is_torn_at_one_input_and_named_with_its_variables() {
    let system = System::resolve(
        "loop.ssd",
        vec![spec("a", gain_model()), spec("b", gain_model())],
        &[connect("a.y", "b.u"), connect("b.y", "a.u")],
        &[],
    )
    .unwrap();
    assert_eq!(system.loops.len(), 1, "{:?}", system.loops);
    let variables = &system.loops[0];
    assert_eq!(variables.first(), variables.last());
    let mut inner: Vec<&str> = variables[..variables.len() - 1]
        .iter()
        .map(String::as_str)
        .collect();
    inner.sort_unstable();
    assert_eq!(inner, ["a.u", "a.y", "b.u", "b.y"]);
    // In edge order: an output is followed by the input it drives.
    for pair in variables.windows(2) {
        let ok = matches!(
            (pair[0].as_str(), pair[1].as_str()),
            ("a.y", "b.u") | ("b.u", "b.y") | ("b.y", "a.u") | ("a.u", "a.y")
        );
        assert!(ok, "{variables:?}");
    }
    // One connection torn: its input is set first, before its source is read.
    assert_eq!(system.torn.len(), 1, "{:?}", system.torn);
    let torn = system.torn[0];
    assert!(matches!(
        system.schedule.first(),
        Some(Exchange::Set { component, inputs })
            if *component == torn.to.component && inputs == &[torn.to.variable]
    ));
}

/// c (y = 2 - u - u^3) and g (y = k u, k = 1) in a loop: x = 2 - x - x^3, whose one real
/// root solves x^3 + 2x - 2 = 0. Fixed point multiplies the error by |1 + 3x^2| > 1.
fn cubic_loop() -> System {
    System::resolve(
        "cubic.ssd",
        vec![spec("c", cubic_model()), spec("g", gain_model())],
        &[connect("c.y", "g.u"), connect("g.y", "c.u")],
        &[],
    )
    .unwrap()
}

fn run_cubic(settings: LoopSettings) -> Result<MemoryRecorder, RunError> {
    let system = cubic_loop();
    let log = Log::default();
    let mut slaves = vec![
        Mock::new("c", Kind::Cubic, &log).boxed(),
        Mock::new("g", Kind::Gain, &log).boxed(),
    ];
    let mut plan = Plan::new(&system);
    assert!(plan.has_loops());
    plan.set_loops(settings);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    let options = RunOptions::default();
    run_with(&system, &mut slaves, &mut plan, &E, &options, &mut r).map(|_| r)
}

#[test]
fn newton_solves_a_nonlinear_loop_that_fixed_point_cannot() {
    let newton = LoopSettings {
        solver: LoopSolver::Newton,
        ..LoopSettings::default()
    };
    let r = run_cubic(newton).unwrap();
    assert_eq!(r.times.len(), 9);
    for row in &r.rows {
        let (c, g) = (row[0], row[1]);
        // The residual is below 1e-10 (x is below 1, so absolutely); the cubic's slope
        // at the root is about -2.8, so x^3 + 2x - 2 = -(f(x) - x) is within 1e-9.
        assert!((c.powi(3) + 2.0 * c - 2.0).abs() < 1e-9, "{row:?}");
        assert!((g - c).abs() < 1e-9, "{row:?}");
    }
    let fixed_point = LoopSettings {
        solver: LoopSolver::FixedPoint,
        max_iterations: 5,
        ..LoopSettings::default()
    };
    let err = run_cubic(fixed_point).unwrap_err();
    let message = err.to_string();
    assert!(
        message.starts_with("at t = 0: algebraic loop ") && message.contains("fixed-point"),
        "{message}"
    );
    assert_eq!(err.rows(), 0);
}

#[test]
fn a_loop_through_integers_only_is_refused_naming_its_variables() {
    let integer = |name: &str, vr: u32, causality| ModelVariable {
        var_type: VarType::Integer,
        ..real(name, vr, causality, Some(0.0))
    };
    let counter = ComponentModel {
        model_name: "Counter".into(),
        variables: vec![
            integer("u", 0, Causality::Input),
            integer("y", 1, Causality::Output),
        ],
        output_dependencies: vec![(1, Some(vec![0]))],
    };
    let err = System::resolve(
        "ints.ssd",
        vec![spec("a", counter.clone()), spec("b", counter)],
        &[connect("a.y", "b.u"), connect("b.y", "a.u")],
        &[],
    )
    .unwrap_err();
    let SystemError::DiscreteLoop { file, variables } = &err else {
        panic!("{err:?}")
    };
    assert_eq!(file, "ints.ssd");
    assert_eq!(variables.len(), 5, "{variables:?}");
    assert!(
        err.to_string().contains("only Real loops can be iterated"),
        "{err}"
    );
}

#[test]
fn a_system_without_loops_has_none_torn() {
    let system = chain();
    assert!(system.loops.is_empty() && system.torn.is_empty());
    assert!(!Plan::new(&system).has_loops());
}

#[test]
fn the_slave_count_must_match() {
    let system = chain();
    let log = Log::default();
    let mut slaves = vec![Mock::new("src", Kind::Source, &log).boxed()];
    let plan = Plan::new(&system);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    let err = run(&system, &mut slaves, &E, Algorithm::GaussSeidel, &mut r).unwrap_err();
    assert!(matches!(
        err,
        RunError::SlaveCount {
            expected: 3,
            given: 1,
            ..
        }
    ));
    assert!(log.borrow().is_empty(), "nothing was called");
}

/// Runs `chain()` with `g1` ending the simulation when it reaches `end`.
fn chain_ending(
    end: f64,
    report: bool,
    algorithm: Algorithm,
) -> (master::algorithm::Completed, MemoryRecorder, Vec<String>) {
    let system = chain();
    let log = Log::default();
    let mut g1 = Mock::new("g1", Kind::Gain, &log);
    g1.end_at = Some(end);
    g1.report_end = report;
    let mut slaves = vec![
        Mock::new("src", Kind::Source, &log).boxed(),
        g1.boxed(),
        Mock::new("g2", Kind::Gain, &log).boxed(),
    ];
    let mut plan = Plan::new(&system);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    let options = RunOptions {
        algorithm,
        ..RunOptions::default()
    };
    let done = run_with(&system, &mut slaves, &mut plan, &E, &options, &mut r).unwrap();
    let calls = log.borrow().clone();
    (done, r, calls)
}

#[test]
fn a_slave_that_ends_the_simulation_ends_the_run_normally_at_its_time() {
    // g1 stops at 0.3, inside the step from 0.25 to 0.375.
    let (done, r, calls) = chain_ending(0.3, true, Algorithm::GaussSeidel);
    let ended = done.ended.as_ref().unwrap();
    assert_eq!((ended.slave.as_str(), ended.time), ("g1", 0.3));
    assert_eq!(ended.reported, Some(0.3));
    assert_eq!(done.steps, 3);
    assert_eq!(r.times, [0.0, 0.125, 0.25, 0.3]);
    // The last row holds the outputs read after the step: src at its clock 0.375, g1 and
    // g2 from it, since g2 (not ended) gets its input set while g1 (ended) does not.
    let last = r.rows.last().unwrap();
    assert_eq!(last[0], 0.375);
    assert_eq!(last[1], 2.0 * 0.25, "g1's input was not set after it ended");
    assert_eq!(last[2], 3.0 * last[1]);
    let after_end = calls.iter().position(|c| c == "g2:step(0.25)").unwrap();
    assert!(
        !calls[after_end..].iter().any(|c| c.starts_with("g1:set")),
        "{calls:?}"
    );
    // Every slave is terminated, none steps again.
    for name in ["src", "g1", "g2"] {
        assert!(calls.contains(&format!("{name}:terminate")), "{name}");
    }
    assert!(!calls.iter().any(|c| c.ends_with("step(0.375)")));
}

#[test]
fn without_a_reported_time_the_last_row_is_the_end_of_the_step() {
    let (done, r, _) = chain_ending(0.3, false, Algorithm::Jacobi);
    let ended = done.ended.unwrap();
    assert_eq!((ended.time, ended.reported), (0.375, None));
    assert_eq!(r.times, [0.0, 0.125, 0.25, 0.375]);
}

#[test]
fn rows_every_n_points_and_at_the_stop_time() {
    let system = chain();
    let log = Log::default();
    let mut slaves = chain_slaves(&log);
    let mut plan = Plan::new(&system);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    // 0..1 at 0.3: points 0, 0.3, 0.6, 0.9, 1.0; a row every second point and the stop.
    let e = Experiment {
        start: 0.0,
        stop: 1.0,
        step: 0.3,
    };
    let options = RunOptions {
        output_every: e.output_every(0.6).unwrap(),
        ..RunOptions::default()
    };
    assert_eq!(options.output_every, 2);
    let done = run_with(&system, &mut slaves, &mut plan, &e, &options, &mut r).unwrap();
    assert_eq!(r.times, [0.0, 0.6, 1.0]);
    assert_eq!((done.rows, done.steps), (3, 4));
    // Every point was still a step.
    assert_eq!(
        log.borrow()
            .iter()
            .filter(|c| c.starts_with("src:step"))
            .count(),
        4
    );
}

#[test]
fn an_output_interval_that_is_not_a_multiple_names_the_nearest_valid_ones() {
    let e = Experiment {
        start: 0.0,
        stop: 1.0,
        step: 0.1,
    };
    assert_eq!(
        e.output_every(0.3).unwrap(),
        3,
        "3 x 0.1 within the tolerance"
    );
    let message = e.output_every(0.25).unwrap_err().to_string();
    assert!(message.contains("0.25"), "{message}");
    assert!(message.contains("0.2 and 0.3"), "{message}");
    let message = e.output_every(0.05).unwrap_err().to_string();
    assert!(message.contains("0.1 and 0.2"), "{message}");
    assert!(e.output_every(f64::NAN).is_err());
    assert!(e.output_every(-0.2).is_err());
}

#[test]
fn recorded_variables_beyond_the_outputs_are_read_after_the_exchange() {
    let system = chain();
    let log = Log::default();
    let mut slaves = chain_slaves(&log);
    let mut plan = Plan::new(&system);
    let refs: Vec<_> = ["g1.k", "g2.u", "src.y", "g2.k"]
        .iter()
        .map(|n| system.find(n).unwrap())
        .collect();
    let slots = plan.add_reads(&system, &refs);
    let columns = Columns {
        names: vec!["g1.k".into(), "g2.u".into(), "src.y".into(), "g2.k".into()],
        slots,
    };
    let mut r = MemoryRecorder::new(&columns);
    run_with(
        &system,
        &mut slaves,
        &mut plan,
        &E,
        &RunOptions::default(),
        &mut r,
    )
    .unwrap();
    for (t, row) in r.times.iter().zip(&r.rows) {
        // Parameters as set; the connected input as passed (g1.y = 2 src.y).
        assert_eq!(row, &vec![2.0, 2.0 * t, *t, 3.0], "t = {t}");
    }
    // One extra get per component per row: g1's and g2's parameters; g2.u and src.y come
    // from the exchange.
    let calls = log.borrow();
    let rows = r.times.len();
    assert_eq!(calls.iter().filter(|c| *c == "g1:get[2]").count(), rows);
    assert_eq!(calls.iter().filter(|c| *c == "g2:get[2]").count(), rows);
}

#[test]
fn the_tolerance_reaches_setup_experiment_per_component() {
    let system = chain();
    let log = Log::default();
    let mut slaves = chain_slaves(&log);
    let mut plan = Plan::new(&system);
    let mut r = MemoryRecorder::new(&Columns::all_outputs(&system, &plan));
    let options = RunOptions {
        tolerances: vec![Some(1e-6), None],
        ..RunOptions::default()
    };
    run_with(&system, &mut slaves, &mut plan, &E, &options, &mut r).unwrap();
    let calls = log.borrow();
    assert!(calls.contains(&"src:setup(tolerance 1e-6)".to_string()));
    assert!(calls.contains(&"g1:setup".to_string()));
    assert!(
        calls.contains(&"g2:setup".to_string()),
        "past the list: none"
    );
}

#[test]
fn globs_select_any_causality_strings_included() {
    use master::results::{glob_match, select_variables, ResultsError};
    use master::system::{Causality, VarType};
    let mut model = gain_model();
    let mut label = real("label", 3, Causality::Parameter, None);
    label.var_type = VarType::String;
    model.variables.push(label);
    let system = System::resolve("s.ssd", vec![spec("g", model)], &[], &[]).unwrap();
    let names = |patterns: &[&str]| -> Result<Vec<String>, ResultsError> {
        let patterns: Vec<String> = patterns.iter().map(|p| p.to_string()).collect();
        select_variables(&system, &patterns)
            .map(|refs| refs.iter().map(|&r| system.qualified_name(r)).collect())
    };
    assert_eq!(names(&["*"]).unwrap(), ["g.u", "g.y", "g.k", "g.label"]);
    assert_eq!(
        names(&["g.?", "k", "*"]).unwrap(),
        ["g.u", "g.y", "g.k", "g.label"]
    );
    assert_eq!(names(&["g.label"]).unwrap(), ["g.label"]);
    assert_eq!(names(&["*bel"]).unwrap(), ["g.label"]);
    let err = names(&["x*"]).unwrap_err().to_string();
    assert!(err.contains("`x*` matches no variable"), "{err}");
    for (pattern, text, expected) in [
        ("*", "", true),
        ("a*b*c", "aXbYbc", true),
        ("a*b*c", "aXbYb", false),
        ("*.q?", "plant.q1", true),
        ("*.q?", "plant.q12", false),
        ("p?ant.*", "plant.sub.x", true),
        ("", "x", false),
    ] {
        assert_eq!(glob_match(pattern, text), expected, "{pattern} ~ {text}");
    }
}
