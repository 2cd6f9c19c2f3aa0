//! `ode::Cvode` against closed forms and a fine fixed-step reference, its stop times, event
//! detection across a restart, its failures and its counters.

use ode::{Cvode, Reached, Settings, Solver, SolverError, System};

fn settings(states: usize, indicators: usize, rtol: f64, atol: f64) -> Settings {
    Settings {
        states,
        indicators,
        relative_tolerance: rtol,
        absolute_tolerances: vec![atol; states],
    }
}

/// An ODE given by two closures, counting its calls and the latest time it was asked at.
struct Ode<F, G> {
    f: F,
    g: G,
    derivative_calls: u64,
    indicator_calls: u64,
    latest: f64,
}

impl<F, G> Ode<F, G>
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), String>,
    G: FnMut(f64, &[f64], &mut [f64]) -> Result<(), String>,
{
    fn new(f: F, g: G) -> Self {
        Ode {
            f,
            g,
            derivative_calls: 0,
            indicator_calls: 0,
            latest: f64::NEG_INFINITY,
        }
    }
}

impl<F, G> System for Ode<F, G>
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), String>,
    G: FnMut(f64, &[f64], &mut [f64]) -> Result<(), String>,
{
    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        self.derivative_calls += 1;
        self.latest = self.latest.max(t);
        (self.f)(t, x, dx)
    }
    fn event_indicators(&mut self, t: f64, x: &[f64], z: &mut [f64]) -> Result<(), String> {
        self.indicator_calls += 1;
        self.latest = self.latest.max(t);
        (self.g)(t, x, z)
    }
}

fn no_indicators(_t: f64, _x: &[f64], _z: &mut [f64]) -> Result<(), String> {
    Ok(())
}

fn decay(k: f64) -> impl FnMut(f64, &[f64], &mut [f64]) -> Result<(), String> {
    move |_t, x, dx| {
        dx[0] = -k * x[0];
        Ok(())
    }
}

/// The largest relative error of `x' = -k x`, `x(0) = 1`, against `exp(-k t)` at t = 0.25,
/// 0.5, ..., 5 (down to exp(-10)), stepped there one output at a time as the ME slave does.
fn dahlquist_error(rtol: f64) -> Result<(f64, u64), SolverError> {
    let k = 2.0;
    // Tiny absolute tolerance: the relative one alone controls the error down to x = exp(-10).
    let mut cvode = Cvode::new(&settings(1, 0, rtol, rtol * 1e-6))?;
    let mut system = Ode::new(decay(k), no_indicators);
    let mut x = [1.0];
    cvode.reinit(0.0, &x)?;
    let mut worst: f64 = 0.0;
    for i in 1..=20 {
        let t = 0.25 * f64::from(i);
        let reached = cvode.step_to(&mut system, t, &mut x)?;
        assert_eq!(
            reached,
            Reached {
                time: t,
                crossing: false
            }
        );
        let exact = (-k * t).exp();
        worst = worst.max((x[0] - exact).abs() / exact);
    }
    Ok((worst, cvode.statistics().steps))
}

#[test]
fn dahlquist_is_as_accurate_as_the_tolerance_asked_for() -> Result<(), SolverError> {
    let (coarse, coarse_steps) = dahlquist_error(1e-6)?;
    let (fine, fine_steps) = dahlquist_error(1e-10)?;
    eprintln!(
        "Dahlquist: largest relative error {coarse:.3e} at rtol 1e-6 ({coarse_steps} steps), \
         {fine:.3e} at 1e-10 ({fine_steps} steps)"
    );
    // CVODE keeps each step's local error within rtol |x| (the absolute tolerance is
    // negligible here). The exact flow of x' = -k x carries a relative error unchanged, so
    // the relative error at the end is at most the sum of the steps' local ones: steps times
    // rtol.
    assert!(
        coarse < coarse_steps as f64 * 1e-6,
        "{coarse:e} at rtol 1e-6"
    );
    assert!(fine < fine_steps as f64 * 1e-10, "{fine:e} at rtol 1e-10");
    // Four decades tighter asked, at least two decades more accurate got.
    assert!(
        fine < coarse / 100.0,
        "{fine:e} at 1e-10 against {coarse:e} at 1e-6"
    );
    Ok(())
}

fn van_der_pol(_t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
    let mu = 1.0;
    dx[0] = x[1];
    dx[1] = mu * (1.0 - x[0] * x[0]) * x[1] - x[0];
    Ok(())
}

/// Classical Runge-Kutta with a fixed step, from (0, x0) to `end`.
fn rk4(x0: [f64; 2], end: f64, steps: u32) -> Result<[f64; 2], String> {
    let h = end / f64::from(steps);
    let mut x = x0;
    let f = |t: f64, x: [f64; 2]| -> Result<[f64; 2], String> {
        let mut dx = [0.0; 2];
        van_der_pol(t, &x, &mut dx)?;
        Ok(dx)
    };
    let axpy = |x: [f64; 2], a: f64, d: [f64; 2]| [x[0] + a * d[0], x[1] + a * d[1]];
    for i in 0..steps {
        let t = h * f64::from(i);
        let k1 = f(t, x)?;
        let k2 = f(t + h / 2.0, axpy(x, h / 2.0, k1))?;
        let k3 = f(t + h / 2.0, axpy(x, h / 2.0, k2))?;
        let k4 = f(t + h, axpy(x, h, k3))?;
        for j in 0..2 {
            x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
    Ok(x)
}

#[test]
fn van_der_pol_at_t_20_agrees_with_a_fine_rk4_reference() -> Result<(), Box<dyn std::error::Error>>
{
    let x0 = [2.0, 0.0];
    let reference = rk4(x0, 20.0, 200_000)?;
    // The reference's own error: halving h = 1e-4 changes it by 16/15 of its error (order 4).
    let half = rk4(x0, 20.0, 400_000)?;
    let reference_error = (reference[0] - half[0])
        .abs()
        .max((reference[1] - half[1]).abs());
    assert!(
        reference_error < 1e-12,
        "RK4 reference error {reference_error:e}"
    );

    let rtol = 1e-10;
    let mut cvode = Cvode::new(&settings(2, 0, rtol, rtol))?;
    let mut system = Ode::new(van_der_pol, no_indicators);
    let mut x = x0;
    cvode.reinit(0.0, &x)?;
    // In outputs of 0.1, as the ME slave's communication steps: CVODE's 500 steps per call
    // are not enough for all of it at this tolerance.
    for i in 1..=200 {
        let stop = 0.1 * f64::from(i);
        assert_eq!(cvode.step_to(&mut system, stop, &mut x)?.time, stop);
    }
    let error = (x[0] - reference[0]).abs().max((x[1] - reference[1]).abs());
    eprintln!(
        "Van der Pol at t = 20: CVODE {x:?}, RK4 {reference:?}, error {error:.3e} \
         (reference's own {reference_error:.1e}); {:?}",
        cvode.statistics()
    );
    // |x| stays below ~2.7 on the limit cycle: the tolerance allows ~3e-10 per step. On a
    // limit cycle the phase error is not damped but adds up over the ~3 periods to t = 20,
    // so allow 100 times the per-step tolerance.
    assert!(
        error < 100.0 * rtol * 3.0,
        "error {error:e} at rtol {rtol:e}"
    );
    Ok(())
}

const G: f64 = 9.81;

type Function = fn(f64, &[f64], &mut [f64]) -> Result<(), String>;

/// h' = v, v' = -g with the indicator h.
fn ball() -> Ode<Function, Function> {
    Ode::new(
        |_t, x, dx| {
            dx[0] = x[1];
            dx[1] = -G;
            Ok(())
        },
        |_t, x, z| {
            z[0] = x[0];
            Ok(())
        },
    )
}

#[test]
fn a_falling_ball_is_caught_at_its_bounces() -> Result<(), SolverError> {
    let e = 0.7;
    let atol = 1e-8;
    let mut cvode = Cvode::new(&settings(2, 1, 1e-8, atol))?;
    let mut system = ball();
    let mut x = [1.0, 0.0];
    cvode.reinit(0.0, &x)?;
    let first = cvode.step_to(&mut system, 10.0, &mut x)?;
    let t1 = (2.0 / G).sqrt();
    eprintln!("first bounce at {first:?}, closed form {t1}, state {x:?}");
    assert!(first.crossing);
    // Near h = 0 the absolute tolerance bounds h's error, a few atol; the crossing time
    // is off by that over the speed there, g t1 = 4.4: within 1e-7.
    assert!((first.time - t1).abs() < 1e-7, "{first:?}");
    assert!(x[0].abs() < 1e-7, "{x:?}");
    assert!((x[1] + G * t1).abs() < 1e-6, "{x:?}");

    // The bounce, as the Reference FMUs' BouncingBall: on the ground, the speed reversed
    // times e.
    let t = first.time;
    let v = -e * x[1];
    x = [0.0, v];
    cvode.reinit(t, &x)?;
    let second = cvode.step_to(&mut system, 10.0, &mut x)?;
    let t2 = t + 2.0 * v / G;
    let closed_form = t1 * (1.0 + 2.0 * e);
    eprintln!("second bounce at {second:?}, {t2} from the first, closed form {closed_form}");
    assert!(second.crossing);
    assert!((second.time - t2).abs() < 1e-7, "{second:?} against {t2}");
    assert!((second.time - closed_form).abs() < 1e-6);
    // The solution is quadratic, which BDF of order 2 and up integrates exactly.
    assert!((x[1] + v).abs() < 1e-6, "{x:?}");
    let statistics = cvode.statistics();
    assert_eq!(statistics.restarts, 2);
    assert!(statistics.indicator_calls > 0);
    Ok(())
}

#[test]
fn after_a_crossing_it_steps_on_without_a_reinit() -> Result<(), SolverError> {
    // CVODE finds a root inside its last step, whose end is past the root: a stop between
    // the two must still be reached (by interpolation), not refused as behind CVODE's time.
    let mut cvode = Cvode::new(&settings(2, 1, 1e-8, 1e-8))?;
    let mut system = ball();
    let mut x = [1.0, 0.0];
    cvode.reinit(0.0, &x)?;
    let root = cvode.step_to(&mut system, 10.0, &mut x)?;
    assert!(root.crossing);
    let stop = root.time + 1e-9;
    let reached = cvode.step_to(&mut system, stop, &mut x)?;
    assert_eq!(
        reached,
        Reached {
            time: stop,
            crossing: false
        }
    );
    let exact = 1.0 - G * stop * stop / 2.0;
    assert!((x[0] - exact).abs() < 1e-7, "{x:?} against {exact}");
    Ok(())
}

#[test]
fn stop_is_never_passed() -> Result<(), SolverError> {
    // A loose tolerance on a slow decay: CVODE would take steps far longer than the spacing
    // of the stops, and stepping past one would show as a call after it.
    let mut cvode = Cvode::new(&settings(1, 1, 1e-4, 1e-8))?;
    let mut system = Ode::new(decay(0.1), |t, _x: &[f64], z: &mut [f64]| {
        z[0] = t - 100.0;
        Ok(())
    });
    let mut x = [1.0];
    cvode.reinit(0.0, &x)?;
    let mut stop = 0.0;
    for i in 0..40 {
        stop += 0.013 * f64::from(i % 7 + 1);
        let reached = cvode.step_to(&mut system, stop, &mut x)?;
        assert_eq!(
            reached,
            Reached {
                time: stop,
                crossing: false
            }
        );
        assert!(
            system.latest <= stop,
            "called at t = {} when asked to stop at {stop}",
            system.latest
        );
        // The ME slave asks again for the same stop after a step it did not finish.
        assert_eq!(cvode.step_to(&mut system, stop, &mut x)?, reached);
    }
    assert!(((-0.1 * stop).exp() - x[0]).abs() < 1e-3);
    Ok(())
}

#[test]
fn a_stop_within_rounding_of_a_restart_is_reached_without_cvode() -> Result<(), SolverError> {
    let mut cvode = Cvode::new(&settings(1, 0, 1e-6, 1e-8))?;
    let mut system = Ode::new(decay(1.0), no_indicators);
    let mut x = [1.0];
    cvode.reinit(1.0, &x)?;
    let next = f64::from_bits(1.0f64.to_bits() + 1);
    let reached = cvode.step_to(&mut system, next, &mut x)?;
    assert_eq!(
        reached,
        Reached {
            time: next,
            crossing: false
        }
    );
    assert_eq!(x[0], 1.0);
    cvode.step_to(&mut system, 2.0, &mut x)?;
    assert!((x[0] - (-1.0f64).exp()).abs() < 1e-5);
    Ok(())
}

#[test]
fn a_system_without_states_still_has_its_events_found() -> Result<(), SolverError> {
    let mut cvode = Cvode::new(&settings(0, 1, 1e-6, 0.0))?;
    let mut system = Ode::new(
        |_t, _x: &[f64], _dx: &mut [f64]| Err("no derivatives to ask for".to_owned()),
        |t, x: &[f64], z: &mut [f64]| {
            assert!(x.is_empty());
            z[0] = t - 0.3;
            Ok(())
        },
    );
    let mut x = [];
    cvode.reinit(0.0, &x)?;
    let reached = cvode.step_to(&mut system, 1.0, &mut x)?;
    assert!(reached.crossing);
    assert!((reached.time - 0.3).abs() < 1e-12, "{reached:?}");
    assert_eq!(system.derivative_calls, 0);
    Ok(())
}

#[test]
fn the_counters_count_every_call_and_survive_restarts() -> Result<(), SolverError> {
    let mut cvode = Cvode::new(&settings(2, 1, 1e-8, 1e-8))?;
    let mut system = ball();
    let mut x = [1.0, 0.0];
    cvode.reinit(0.0, &x)?;
    cvode.step_to(&mut system, 0.3, &mut x)?;
    let before = cvode.statistics();
    assert!(before.steps > 0);
    cvode.reinit(0.3, &x)?;
    cvode.step_to(&mut system, 0.4, &mut x)?;
    let after = cvode.statistics();
    // The Jacobian's difference quotients call the system too: all of them are counted.
    assert_eq!(after.derivative_calls, system.derivative_calls);
    assert_eq!(after.indicator_calls, system.indicator_calls);
    assert!(after.steps > before.steps, "{before:?} then {after:?}");
    assert_eq!(after.restarts, 2);
    Ok(())
}

fn system_error(result: Result<Reached, SolverError>) -> String {
    match result {
        Err(SolverError::System(message)) => message,
        other => format!("not a system error: {other:?}"),
    }
}

#[test]
fn a_failing_system_stops_cvode_with_its_message() -> Result<(), SolverError> {
    let mut cvode = Cvode::new(&settings(1, 0, 1e-6, 1e-8))?;
    let mut system = Ode::new(
        |t: f64, x: &[f64], dx: &mut [f64]| {
            if t > 0.5 {
                return Err("the FMU said no".to_owned());
            }
            dx[0] = -x[0];
            Ok(())
        },
        no_indicators,
    );
    let mut x = [1.0];
    cvode.reinit(0.0, &x)?;
    assert_eq!(
        system_error(cvode.step_to(&mut system, 1.0, &mut x)),
        "the FMU said no"
    );

    let mut cvode = Cvode::new(&settings(1, 1, 1e-6, 1e-8))?;
    let mut system = Ode::new(decay(1.0), |t, _x: &[f64], _z: &mut [f64]| {
        Err(format!("no indicators at {t}"))
    });
    cvode.reinit(0.0, &x)?;
    assert_eq!(
        system_error(cvode.step_to(&mut system, 1.0, &mut x)),
        "no indicators at 0"
    );
    Ok(())
}

#[test]
#[allow(clippy::panic)] // the panic under test
fn a_panicking_system_is_an_error_not_an_abort() -> Result<(), SolverError> {
    let mut cvode = Cvode::new(&settings(1, 0, 1e-6, 1e-8))?;
    let mut system = Ode::new(
        |_t, _x: &[f64], _dx: &mut [f64]| -> Result<(), String> { panic!("model bug") },
        no_indicators,
    );
    let mut x = [1.0];
    cvode.reinit(0.0, &x)?;
    let message = system_error(cvode.step_to(&mut system, 1.0, &mut x));
    assert_eq!(message, "the system panicked: model bug");
    Ok(())
}

#[test]
fn a_derivative_or_indicator_that_is_not_finite_is_named() -> Result<(), SolverError> {
    let mut cvode = Cvode::new(&settings(2, 0, 1e-6, 1e-8))?;
    let mut system = Ode::new(
        |t: f64, x: &[f64], dx: &mut [f64]| {
            dx[0] = -x[0];
            dx[1] = if t > 0.25 { f64::NAN } else { 1.0 };
            Ok(())
        },
        no_indicators,
    );
    let mut x = [1.0, 0.0];
    cvode.reinit(0.0, &x)?;
    let message = system_error(cvode.step_to(&mut system, 1.0, &mut x));
    let at = message
        .strip_prefix("derivative 1 is not finite (NaN) at t = ")
        .and_then(|t| t.parse::<f64>().ok());
    assert!(at.is_some_and(|t| t > 0.25 && t < 1.0), "{message}");

    let mut cvode = Cvode::new(&settings(1, 2, 1e-6, 1e-8))?;
    let mut system = Ode::new(decay(1.0), |t, _x: &[f64], z: &mut [f64]| {
        z[0] = 1.0;
        z[1] = if t > 0.5 { f64::INFINITY } else { 1.0 };
        Ok(())
    });
    let mut x = [1.0];
    cvode.reinit(0.0, &x)?;
    let message = system_error(cvode.step_to(&mut system, 1.0, &mut x));
    let at = message
        .strip_prefix("event indicator 1 is not finite (inf) at t = ")
        .and_then(|t| t.parse::<f64>().ok());
    assert!(at.is_some_and(|t| t > 0.5 && t < 1.0), "{message}");
    Ok(())
}

fn cvode_flag(result: Result<Reached, SolverError>) -> (String, String, f64) {
    match result {
        Err(SolverError::Failed {
            solver: "CVODE",
            flag,
            message,
            time,
        }) => (flag, message, time),
        other => (
            format!("not a CVODE failure: {other:?}"),
            String::new(),
            0.0,
        ),
    }
}

#[test]
fn a_solution_that_blows_up_ends_with_a_named_flag() -> Result<(), SolverError> {
    // x' = x^2, x(0) = 1: x = 1/(1 - t), infinite at t = 1.
    let mut cvode = Cvode::new(&settings(1, 0, 1e-6, 1e-8))?;
    let mut system = Ode::new(
        |_t, x: &[f64], dx: &mut [f64]| {
            dx[0] = x[0] * x[0];
            Ok(())
        },
        no_indicators,
    );
    let mut x = [1.0];
    cvode.reinit(0.0, &x)?;
    let started = std::time::Instant::now();
    let result = cvode.step_to(&mut system, 2.0, &mut x);
    eprintln!("blow-up: {result:?} after {:?}", started.elapsed());
    let (flag, message, time) = cvode_flag(result);
    assert!(flag.starts_with("CV_"), "{flag}");
    assert!(!message.is_empty());
    assert!(time > 0.99 && time < 1.0, "{time}");

    // x' = 1/(1 - t): the derivative itself is singular at t = 1 and changes sign past it.
    for max_steps in [500, 100_000] {
        let mut cvode = Cvode::new(&settings(1, 0, 1e-6, 1e-8))?;
        cvode.set_max_steps(max_steps)?;
        let mut system = Ode::new(
            |t: f64, _x: &[f64], dx: &mut [f64]| {
                dx[0] = 1.0 / (1.0 - t);
                Ok(())
            },
            no_indicators,
        );
        let mut x = [0.0];
        cvode.reinit(0.0, &x)?;
        let result = cvode.step_to(&mut system, 2.0, &mut x);
        eprintln!(
            "1/(1 - t), {max_steps} steps: {result:?} {:?}",
            cvode.statistics()
        );
        // A named flag before the singularity, or the derivative's overflow named.
        let named = match &result {
            Err(SolverError::Failed { flag, time, .. }) => flag.starts_with("CV_") && *time < 1.0,
            Err(SolverError::System(message)) => message.contains("is not finite"),
            _ => false,
        };
        assert!(named, "{result:?}");
    }
    Ok(())
}

#[test]
fn too_few_steps_allowed_is_too_much_work() -> Result<(), SolverError> {
    let mut cvode = Cvode::new(&settings(1, 0, 1e-10, 1e-12))?;
    cvode.set_max_steps(5)?;
    let mut system = Ode::new(decay(1.0), no_indicators);
    let mut x = [1.0];
    cvode.reinit(0.0, &x)?;
    let (flag, message, time) = cvode_flag(cvode.step_to(&mut system, 10.0, &mut x));
    assert_eq!(flag, "CV_TOO_MUCH_WORK", "{message}");
    assert!(message.contains("mxstep"), "{message}");
    assert!(time > 0.0 && time < 10.0);
    let error = SolverError::Failed {
        solver: "CVODE",
        time,
        flag,
        message,
    };
    assert!(error.to_string().starts_with("CVODE failed at t = "));
    Ok(())
}

#[test]
fn a_maximum_step_bounds_the_steps() -> Result<(), SolverError> {
    let mut free = Cvode::new(&settings(1, 0, 1e-4, 1e-8))?;
    let mut bounded = Cvode::new(&settings(1, 0, 1e-4, 1e-8))?;
    bounded.set_max_step(0.1)?;
    let mut x = [1.0];
    for cvode in [&mut free, &mut bounded] {
        x = [1.0];
        cvode.reinit(0.0, &x)?;
        cvode.step_to(&mut Ode::new(decay(0.1), no_indicators), 10.0, &mut x)?;
    }
    assert!(free.statistics().steps < 100, "{:?}", free.statistics());
    assert!(
        bounded.statistics().steps >= 100,
        "{:?}",
        bounded.statistics()
    );
    assert!(bounded.set_max_step(0.0).is_err());
    assert!(bounded.set_max_step(f64::INFINITY).is_ok());
    assert!(bounded.set_max_steps(0).is_err());
    assert!(((-1.0f64).exp() - x[0]).abs() < 1e-3);
    Ok(())
}

#[test]
fn bad_settings_and_calls_are_refused() -> Result<(), SolverError> {
    let wrong_length = Settings {
        absolute_tolerances: vec![1e-6],
        ..settings(2, 0, 1e-6, 1e-6)
    };
    assert!(matches!(
        Cvode::new(&wrong_length),
        Err(SolverError::Settings(_))
    ));
    assert!(Cvode::new(&settings(1, 0, -1e-6, 1e-6)).is_err());
    assert!(Cvode::new(&settings(1, 0, 1e-6, f64::NAN)).is_err());
    assert!(Cvode::new(&settings(1, 0, 0.0, 0.0)).is_err());

    let mut cvode = Cvode::new(&settings(1, 0, 1e-6, 1e-6))?;
    let mut system = Ode::new(decay(1.0), no_indicators);
    let mut x = [1.0];
    assert!(matches!(
        cvode.step_to(&mut system, 1.0, &mut x),
        Err(SolverError::Settings(_))
    ));
    cvode.reinit(1.0, &x)?;
    assert!(cvode.step_to(&mut system, 0.5, &mut x).is_err());
    assert!(cvode.step_to(&mut system, f64::NAN, &mut x).is_err());
    assert!(cvode.step_to(&mut system, 2.0, &mut [1.0, 2.0]).is_err());
    assert!(cvode.reinit(1.0, &[f64::NAN]).is_err());
    assert_eq!(system.derivative_calls, 0);
    Ok(())
}

#[test]
fn cvode_can_move_to_another_thread() -> Result<(), Box<dyn std::error::Error>> {
    let mut cvode = Cvode::new(&settings(1, 0, 1e-8, 1e-10))?;
    let mut x = [1.0];
    cvode.reinit(0.0, &x)?;
    let boxed: Box<dyn Solver> = Box::new(cvode);
    let x = std::thread::spawn(move || -> Result<f64, SolverError> {
        let mut solver = boxed;
        solver.step_to(&mut Ode::new(decay(1.0), no_indicators), 1.0, &mut x)?;
        Ok(x[0])
    })
    .join()
    .map_err(|_| "the thread panicked")??;
    assert!((x - (-1.0f64).exp()).abs() < 1e-7);
    Ok(())
}

/// The run of `sundials_prints_nothing` that it checks, in a process of its own.
const QUIET_CHILD: &str = "ODE_CVODE_QUIET_CHILD";

/// CVODE's warnings ("t + h = t on the next step", many times over) and its error messages,
/// which SUNDIALS prints to stdout and stderr unless told otherwise.
fn noisy_failures() -> Result<(), SolverError> {
    let mut cvode = Cvode::new(&settings(1, 0, 1e-6, 1e-8))?;
    cvode.set_max_steps(100_000)?;
    let mut system = Ode::new(
        |_t, x: &[f64], dx: &mut [f64]| {
            dx[0] = x[0] * x[0];
            Ok(())
        },
        no_indicators,
    );
    let mut x = [1.0];
    cvode.reinit(0.0, &x)?;
    let blow_up = cvode.step_to(&mut system, 2.0, &mut x);
    // With steps enough, the state overflows before CVODE gives up: a named error all the same.
    assert!(
        system_error(blow_up).starts_with("derivative 0 is not finite (inf) at t = 0.99"),
        "{:?}",
        cvode.statistics()
    );
    let mut cvode = Cvode::new(&settings(1, 0, 1e-6, 1e-8))?;
    cvode.set_max_steps(5)?;
    cvode.reinit(0.0, &[1.0])?;
    let (flag, _, _) =
        cvode_flag(cvode.step_to(&mut Ode::new(decay(1.0), no_indicators), 10.0, &mut x));
    assert_eq!(flag, "CV_TOO_MUCH_WORK");
    Ok(())
}

#[test]
fn sundials_prints_nothing() -> Result<(), Box<dyn std::error::Error>> {
    if std::env::var_os(QUIET_CHILD).is_some() {
        return Ok(noisy_failures()?);
    }
    // SUNDIALS writes with C's stdio, which the test harness does not capture: run the
    // failures in a child process and read what it wrote.
    let child = std::process::Command::new(std::env::current_exe()?)
        .args(["--exact", "sundials_prints_nothing", "--nocapture"])
        .env(QUIET_CHILD, "1")
        .output()?;
    let stdout = String::from_utf8_lossy(&child.stdout);
    let stderr = String::from_utf8_lossy(&child.stderr);
    assert!(child.status.success(), "{stdout}{stderr}");
    assert!(stdout.contains("1 passed"), "{stdout}");
    for text in [&stdout, &stderr] {
        assert!(
            !text.contains("[WARNING]") && !text.contains("[ERROR]") && !text.contains("CVode"),
            "SUNDIALS printed: {text}"
        );
    }
    Ok(())
}
