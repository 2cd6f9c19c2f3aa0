//! SUNDIALS' CVODE through `sundials-sys`, as a [`Solver`].

use std::any::Any;
use std::ffi::{c_char, c_int, c_long, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

use sundials_sys as sun;

use crate::{Reached, Settings, Solver, SolverError, Statistics, System};

const SOLVER: &str = "CVODE";

/// FMPy's `maxNumSteps` default, which is CVODE's own.
const DEFAULT_MAX_STEPS: c_long = 500;

/// SUNDIALS' CVODE: BDF, Newton iteration, a dense direct linear solver with a
/// difference-quotient Jacobian, and root finding over the event indicators. Set up as FMPy
/// 0.3.32's `CVodeSolver` where FMPy sets anything: 500 steps at most per call (FMPy's
/// `maxNumSteps`, [`Cvode::set_max_steps`]), no inactive-root warning, the maximum step left
/// to the caller ([`Cvode::set_max_step`]; FMPy's `simulate_fmu` gives `(stop - start) / 50`),
/// CVODE's own maximum order (5) and initial step. Unlike FMPy it sets CVODE's stop time to
/// each `step_to`'s stop, so the system is never called past it.
///
/// With no states it integrates one placeholder state whose derivative is 0, as FMPy does,
/// so that the root finder still watches the indicators.
pub struct Cvode {
    context: sun::SUNContext,
    memory: *mut c_void,
    /// The state CVODE integrates, read back after each call.
    y: sun::N_Vector,
    matrix: sun::SUNMatrix,
    linear_solver: sun::SUNLinearSolver,
    /// SUNDIALS' error messages since the last call, from the error handler; owned here (made by
    /// `Box::into_raw`, freed in `Drop`) so that its address, given to SUNDIALS, never moves.
    errors: *mut String,
    states: usize,
    indicators: usize,
    time: f64,
    /// Between a reinit and the first successful step: CVODE refuses a first `tout` within
    /// rounding of the start.
    fresh: bool,
    started: bool,
    /// Steps of the CVODE runs before the last reinit, which resets CVODE's counters.
    steps_before: u64,
    statistics: Statistics,
}

// SAFETY: every SUNDIALS object behind these pointers (its context included, whose logger
// and error handlers are its only mutable state) belongs to this one `Cvode` and is reached only
// through `&mut self` or, for counters, `&self`; SUNDIALS' serial build keeps no thread-local
// or global state. The system's pointer that the callbacks use lives on the stack of one
// `step_to` and is cleared before it returns. So moving a `Cvode` to another thread between
// calls is sound; it is not `Sync`, and nothing needs it to be.
unsafe impl Send for Cvode {}

/// What the callbacks get as CVODE's user data during one `step_to`.
struct Call<'a> {
    system: &'a mut dyn System,
    states: usize,
    indicators: usize,
    /// The system's error (or panic), which makes the callback return a failure so that
    /// CVODE stops; `step_to` returns it instead of CVODE's flag.
    failure: Option<String>,
    derivative_calls: u64,
    indicator_calls: u64,
}

fn settings_error(message: String) -> SolverError {
    SolverError::Settings(message)
}

fn check_settings(settings: &Settings) -> Result<(), SolverError> {
    let rtol = settings.relative_tolerance;
    if !(rtol.is_finite() && rtol >= 0.0) {
        return Err(settings_error(format!(
            "the relative tolerance must be finite and not negative, not {rtol}"
        )));
    }
    if settings.absolute_tolerances.len() != settings.states {
        return Err(settings_error(format!(
            "{} absolute tolerances for {} states",
            settings.absolute_tolerances.len(),
            settings.states
        )));
    }
    for (i, &atol) in settings.absolute_tolerances.iter().enumerate() {
        // With no relative tolerance, a zero absolute one leaves that state's error weight
        // infinite, which CVODE refuses only when it first steps.
        if !(atol.is_finite() && atol >= 0.0) || (atol == 0.0 && rtol == 0.0) {
            return Err(settings_error(format!(
                "absolute tolerance {i} must be finite and not negative (positive when the \
                 relative tolerance is 0), not {atol}"
            )));
        }
    }
    if c_int::try_from(settings.indicators).is_err()
        || sun::sunindextype::try_from(settings.states.max(1)).is_err()
    {
        return Err(settings_error(format!(
            "{} states and {} indicators are more than CVODE can index",
            settings.states, settings.indicators
        )));
    }
    Ok(())
}

/// The name of a CVODE return flag, as in `cvode.h`.
fn flag_name(flag: c_int) -> String {
    let name = match flag {
        sun::CV_TOO_MUCH_WORK => "CV_TOO_MUCH_WORK",
        sun::CV_TOO_MUCH_ACC => "CV_TOO_MUCH_ACC",
        sun::CV_ERR_FAILURE => "CV_ERR_FAILURE",
        sun::CV_CONV_FAILURE => "CV_CONV_FAILURE",
        sun::CV_LINIT_FAIL => "CV_LINIT_FAIL",
        sun::CV_LSETUP_FAIL => "CV_LSETUP_FAIL",
        sun::CV_LSOLVE_FAIL => "CV_LSOLVE_FAIL",
        sun::CV_RHSFUNC_FAIL => "CV_RHSFUNC_FAIL",
        sun::CV_FIRST_RHSFUNC_ERR => "CV_FIRST_RHSFUNC_ERR",
        sun::CV_REPTD_RHSFUNC_ERR => "CV_REPTD_RHSFUNC_ERR",
        sun::CV_UNREC_RHSFUNC_ERR => "CV_UNREC_RHSFUNC_ERR",
        sun::CV_RTFUNC_FAIL => "CV_RTFUNC_FAIL",
        sun::CV_NLS_INIT_FAIL => "CV_NLS_INIT_FAIL",
        sun::CV_NLS_SETUP_FAIL => "CV_NLS_SETUP_FAIL",
        sun::CV_CONSTR_FAIL => "CV_CONSTR_FAIL",
        sun::CV_NLS_FAIL => "CV_NLS_FAIL",
        sun::CV_MEM_FAIL => "CV_MEM_FAIL",
        sun::CV_MEM_NULL => "CV_MEM_NULL",
        sun::CV_ILL_INPUT => "CV_ILL_INPUT",
        sun::CV_NO_MALLOC => "CV_NO_MALLOC",
        sun::CV_BAD_K => "CV_BAD_K",
        sun::CV_BAD_T => "CV_BAD_T",
        sun::CV_BAD_DKY => "CV_BAD_DKY",
        sun::CV_TOO_CLOSE => "CV_TOO_CLOSE",
        sun::CV_VECTOROP_ERR => "CV_VECTOROP_ERR",
        sun::CV_PROJ_MEM_NULL => "CV_PROJ_MEM_NULL",
        sun::CV_PROJFUNC_FAIL => "CV_PROJFUNC_FAIL",
        sun::CV_REPTD_PROJFUNC_ERR => "CV_REPTD_PROJFUNC_ERR",
        sun::CV_CONTEXT_ERR => "CV_CONTEXT_ERR",
        sun::CV_UNRECOGNIZED_ERR => "CV_UNRECOGNIZED_ERR",
        other => return format!("CVODE flag {other}"),
    };
    name.to_owned()
}

fn panic_message(payload: &(dyn Any + Send)) -> String {
    let text = payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "no message".to_owned());
    format!("the system panicked: {text}")
}

/// Runs one callback's work with the `Call` behind `user_data`: an error or a panic is kept
/// for `step_to` and becomes CVODE's "unrecoverable" return, -1, so CVODE stops at once.
///
/// # Safety
/// `user_data` is null or the `Call` that `step_to` set as CVODE's user data.
unsafe fn in_call(
    user_data: *mut c_void,
    work: impl FnOnce(&mut Call<'_>) -> Result<(), String>,
) -> c_int {
    let call = user_data.cast::<Call<'_>>();
    if call.is_null() {
        return -1;
    }
    // SAFETY: `step_to` made this pointer from a `&mut Call` that outlives the CVode call
    // which runs this callback, and nothing else touches the `Call` meanwhile.
    let outcome = catch_unwind(AssertUnwindSafe(|| work(unsafe { &mut *call })));
    let failure = match outcome {
        Ok(Ok(())) => return 0,
        Ok(Err(message)) => message,
        Err(payload) => panic_message(payload.as_ref()),
    };
    // SAFETY: as above; the closure's borrow has ended.
    let call = unsafe { &mut *call };
    call.failure.get_or_insert(failure);
    -1
}

/// # Safety
/// `v` is a serial N_Vector of at least `len` components.
unsafe fn components<'v>(v: sun::N_Vector, len: usize) -> &'v [f64] {
    if len == 0 {
        return &[];
    }
    // SAFETY: the caller's promise; CVODE owns the vector for the callback's duration.
    unsafe { std::slice::from_raw_parts(sun::N_VGetArrayPointer(v), len) }
}

unsafe extern "C" fn derivatives(
    t: sun::sunrealtype,
    y: sun::N_Vector,
    ydot: sun::N_Vector,
    user_data: *mut c_void,
) -> c_int {
    // SAFETY: CVODE passes back the user data `step_to` set, and vectors of CVODE's length,
    // which is the number of states or, with none, the one placeholder state.
    unsafe {
        in_call(user_data, |call| {
            call.derivative_calls += 1;
            let length = call.states.max(1);
            let dx = std::slice::from_raw_parts_mut(sun::N_VGetArrayPointer(ydot), length);
            if call.states == 0 {
                // The placeholder that lets CVODE run a system with no states, as FMPy does.
                dx[0] = 0.0;
                return Ok(());
            }
            let x = components(y, call.states);
            call.system.derivatives(t, x, dx)?;
            match dx.iter().position(|d| !d.is_finite()) {
                Some(i) => Err(format!(
                    "derivative {i} is not finite ({}) at t = {t}",
                    dx[i]
                )),
                None => Ok(()),
            }
        })
    }
}

unsafe extern "C" fn indicators(
    t: sun::sunrealtype,
    y: sun::N_Vector,
    gout: *mut sun::sunrealtype,
    user_data: *mut c_void,
) -> c_int {
    // SAFETY: as in `derivatives`; `gout` has room for the indicators given to CVodeRootInit.
    unsafe {
        in_call(user_data, |call| {
            call.indicator_calls += 1;
            let x = components(y, call.states);
            let z = std::slice::from_raw_parts_mut(gout, call.indicators);
            call.system.event_indicators(t, x, z)?;
            match z.iter().position(|v| !v.is_finite()) {
                Some(i) => Err(format!(
                    "event indicator {i} is not finite ({}) at t = {t}",
                    z[i]
                )),
                None => Ok(()),
            }
        })
    }
}

/// SUNDIALS' error handler: keeps the message for the `SolverError` instead of printing it.
unsafe extern "C" fn record_error(
    _line: c_int,
    func: *const c_char,
    _file: *const c_char,
    msg: *const c_char,
    _code: sun::SUNErrCode,
    user_data: *mut c_void,
    _context: sun::SUNContext,
) {
    let errors = user_data.cast::<String>();
    if errors.is_null() || msg.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `user_data` is the `Cvode`'s `errors`, alive as long as its context, and
        // SUNDIALS calls this only from within a call that `Cvode` makes.
        let errors = unsafe { &mut *errors };
        // SAFETY: SUNDIALS passes NUL-terminated strings (or null, checked).
        let msg = unsafe { CStr::from_ptr(msg) }.to_string_lossy();
        if !errors.is_empty() {
            errors.push_str("; ");
        }
        if !func.is_null() {
            // SAFETY: as for `msg`.
            errors.push_str(&unsafe { CStr::from_ptr(func) }.to_string_lossy());
            errors.push_str(": ");
        }
        errors.push_str(&msg);
    }));
}

impl Cvode {
    /// Creates and sets up CVODE for `settings` (tolerances, root functions, linear solver);
    /// [`Solver::reinit`] gives it its start.
    pub fn new(settings: &Settings) -> Result<Cvode, SolverError> {
        check_settings(settings)?;
        let mut cvode = Cvode {
            context: ptr::null_mut(),
            memory: ptr::null_mut(),
            y: ptr::null_mut(),
            matrix: ptr::null_mut(),
            linear_solver: ptr::null_mut(),
            errors: Box::into_raw(Box::new(String::new())),
            states: settings.states,
            indicators: settings.indicators,
            time: 0.0,
            fresh: true,
            started: false,
            steps_before: 0,
            statistics: Statistics::default(),
        };
        // From here on, `Drop` frees whatever has been made when a step fails.
        cvode.set_up(settings)?;
        Ok(cvode)
    }

    fn set_up(&mut self, settings: &Settings) -> Result<(), SolverError> {
        // Both fit: check_settings.
        let length = self.states.max(1) as sun::sunindextype;
        let roots = self.indicators as c_int;
        // SAFETY: each call gets the objects made before it, checked for null; each object is
        // kept in `self` as soon as it exists, so `Drop` frees it whatever fails later.
        unsafe {
            if sun::SUNContext_Create(sun::SUN_COMM_NULL, &mut self.context) != 0
                || self.context.is_null()
            {
                return Err(self.setup_failure("SUNContext_Create"));
            }
            // Errors go to `errors` instead of stderr; warnings (to stdout, by default) go
            // nowhere: a result written to stdout must not get CVODE's lines in it.
            if sun::SUNContext_ClearErrHandlers(self.context) != 0
                || sun::SUNContext_PushErrHandler(
                    self.context,
                    Some(record_error),
                    self.errors.cast(),
                ) != 0
                || sun::SUNContext_SetLogger(self.context, ptr::null_mut()) != 0
            {
                return Err(self.setup_failure("the SUNContext's error handler and logger"));
            }
            self.y = sun::N_VNew_Serial(length, self.context);
            if self.y.is_null() {
                return Err(self.setup_failure("N_VNew_Serial"));
            }
            std::slice::from_raw_parts_mut(sun::N_VGetArrayPointer(self.y), self.states.max(1))
                .fill(0.0);
            self.memory = sun::CVodeCreate(sun::CV_BDF, self.context);
            if self.memory.is_null() {
                return Err(self.setup_failure("CVodeCreate"));
            }
            self.check(
                sun::CVodeInit(self.memory, Some(derivatives), 0.0, self.y),
                "CVodeInit",
            )?;
            let abstol = sun::N_VNew_Serial(length, self.context);
            if abstol.is_null() {
                return Err(self.setup_failure("N_VNew_Serial"));
            }
            let values =
                std::slice::from_raw_parts_mut(sun::N_VGetArrayPointer(abstol), self.states.max(1));
            if self.states == 0 {
                // Any positive tolerance: the placeholder never moves.
                values[0] = 1.0;
            } else {
                values.copy_from_slice(&settings.absolute_tolerances);
            }
            // CVODE keeps a copy of the tolerances.
            let flag = sun::CVodeSVtolerances(self.memory, settings.relative_tolerance, abstol);
            sun::N_VDestroy(abstol);
            self.check(flag, "CVodeSVtolerances")?;
            if roots > 0 {
                self.check(
                    sun::CVodeRootInit(self.memory, roots, Some(indicators)),
                    "CVodeRootInit",
                )?;
                self.check(
                    sun::CVodeSetNoInactiveRootWarn(self.memory),
                    "CVodeSetNoInactiveRootWarn",
                )?;
            }
            self.matrix = sun::SUNDenseMatrix(length, length, self.context);
            if self.matrix.is_null() {
                return Err(self.setup_failure("SUNDenseMatrix"));
            }
            self.linear_solver = sun::SUNLinSol_Dense(self.y, self.matrix, self.context);
            if self.linear_solver.is_null() {
                return Err(self.setup_failure("SUNLinSol_Dense"));
            }
            self.check(
                sun::CVodeSetLinearSolver(self.memory, self.linear_solver, self.matrix),
                "CVodeSetLinearSolver",
            )?;
            self.check(
                sun::CVodeSetMaxNumSteps(self.memory, DEFAULT_MAX_STEPS),
                "CVodeSetMaxNumSteps",
            )?;
        }
        Ok(())
    }

    /// The most internal steps one [`Solver::step_to`] may take before it fails with
    /// `CV_TOO_MUCH_WORK` (500 unless set, as FMPy's).
    pub fn set_max_steps(&mut self, steps: u32) -> Result<(), SolverError> {
        if steps == 0 {
            return Err(settings_error(
                "the maximum number of steps must be positive".to_owned(),
            ));
        }
        // SAFETY: `memory` is CVODE's, made in `new`.
        let flag = unsafe { sun::CVodeSetMaxNumSteps(self.memory, c_long::from(steps)) };
        self.check(flag, "CVodeSetMaxNumSteps")
    }

    /// The longest internal step (FMPy's `simulate_fmu` uses a 50th of the simulated time);
    /// infinite unless set.
    pub fn set_max_step(&mut self, step: f64) -> Result<(), SolverError> {
        if step.is_nan() || step <= 0.0 {
            return Err(settings_error(format!(
                "the maximum step must be positive, not {step}"
            )));
        }
        // CVODE's "no limit" is 0.
        let step = if step.is_infinite() { 0.0 } else { step };
        // SAFETY: `memory` is CVODE's, made in `new`.
        let flag = unsafe { sun::CVodeSetMaxStep(self.memory, step) };
        self.check(flag, "CVodeSetMaxStep")
    }

    fn take_errors(&mut self) -> String {
        // SAFETY: `errors` is ours (Box::into_raw in `new`), and no SUNDIALS call, the only
        // other user of it, is running.
        std::mem::take(unsafe { &mut *self.errors })
    }

    fn failure(&mut self, flag: String, fallback: &str) -> SolverError {
        let mut message = self.take_errors();
        if message.is_empty() {
            message = fallback.to_owned();
        }
        SolverError::Failed {
            solver: SOLVER,
            time: self.time,
            flag,
            message,
        }
    }

    fn setup_failure(&mut self, what: &str) -> SolverError {
        self.failure("setup".to_owned(), &format!("{what} failed"))
    }

    fn check(&mut self, flag: c_int, what: &str) -> Result<(), SolverError> {
        if flag < 0 {
            Err(self.failure(flag_name(flag), &format!("{what} failed")))
        } else {
            Ok(())
        }
    }

    /// CVODE's step count since its last (re)init.
    fn current_steps(&self) -> u64 {
        let mut steps: c_long = 0;
        // SAFETY: `memory` is CVODE's, made in `new`; the call only reads a counter.
        let flag = unsafe { sun::CVodeGetNumSteps(self.memory, &mut steps) };
        if flag < 0 {
            return 0;
        }
        u64::try_from(steps).unwrap_or(0)
    }

    fn check_states(&self, states: &[f64]) -> Result<(), SolverError> {
        if states.len() == self.states {
            Ok(())
        } else {
            Err(settings_error(format!(
                "{} states given to a solver of {}",
                states.len(),
                self.states
            )))
        }
    }

    /// Copies `states` into CVODE's vector.
    fn load(&mut self, states: &[f64]) {
        if self.states > 0 {
            // SAFETY: `y` is a serial vector of `self.states` components (checked by callers).
            unsafe {
                std::slice::from_raw_parts_mut(sun::N_VGetArrayPointer(self.y), self.states)
                    .copy_from_slice(states);
            }
        }
    }

    fn restart_at(&mut self, time: f64, states: &[f64]) -> Result<(), SolverError> {
        self.load(states);
        self.steps_before += self.current_steps();
        // SAFETY: `memory` and `y` are CVODE's, made in `new`.
        let flag = unsafe { sun::CVodeReInit(self.memory, time, self.y) };
        self.time = time;
        self.check(flag, "CVodeReInit")?;
        self.fresh = true;
        self.started = true;
        Ok(())
    }
}

impl Solver for Cvode {
    fn reinit(&mut self, time: f64, states: &[f64]) -> Result<(), SolverError> {
        self.check_states(states)?;
        if !time.is_finite() {
            return Err(settings_error(format!(
                "the start time must be finite, not {time}"
            )));
        }
        if let Some(i) = states.iter().position(|x| !x.is_finite()) {
            return Err(SolverError::System(format!(
                "state {i} is not finite ({}) at t = {time}",
                states[i]
            )));
        }
        self.statistics.restarts += 1;
        self.restart_at(time, states)
    }

    fn step_to(
        &mut self,
        system: &mut dyn System,
        stop: f64,
        states: &mut [f64],
    ) -> Result<Reached, SolverError> {
        self.check_states(states)?;
        if !self.started {
            return Err(settings_error(
                "CVODE has no start: call reinit before step_to".to_owned(),
            ));
        }
        if stop.is_nan() || stop < self.time {
            return Err(settings_error(format!(
                "asked to step to t = {stop}, before the solver's time {}",
                self.time
            )));
        }
        if stop == self.time {
            return Ok(Reached {
                time: stop,
                crossing: false,
            });
        }
        // CVODE's first step after a (re)init refuses a stop within two roundings of the start
        // (CV_TOO_CLOSE); over so short a time no state changes by more than its rounding,
        // so the solver moves there as it is.
        let rounding = f64::EPSILON * self.time.abs().max(stop.abs());
        if self.fresh && stop - self.time <= 4.0 * rounding {
            self.restart_at(stop, states)?;
            return Ok(Reached {
                time: stop,
                crossing: false,
            });
        }
        let mut call = Call {
            system,
            states: self.states,
            indicators: self.indicators,
            failure: None,
            derivative_calls: 0,
            indicator_calls: 0,
        };
        self.take_errors();
        let mut reached = self.time;
        // SAFETY: `memory` and `y` are CVODE's, made in `new`; the user data points at `call`,
        // which outlives the CVode call, and is cleared before `call` goes out of scope.
        let flag = unsafe {
            // After a root inside CVODE's last step, CVODE is already past the root, maybe past
            // `stop`: then it interpolates back, and a stop time there would be refused as
            // behind it.
            let mut internal = self.time;
            let set =
                if sun::CVodeGetCurrentTime(self.memory, &mut internal) == 0 && internal >= stop {
                    0
                } else {
                    sun::CVodeSetStopTime(self.memory, stop)
                };
            if set < 0 {
                set
            } else {
                sun::CVodeSetUserData(self.memory, (&mut call as *mut Call<'_>).cast());
                let flag = sun::CVode(self.memory, stop, self.y, &mut reached, sun::CV_NORMAL);
                sun::CVodeSetUserData(self.memory, ptr::null_mut());
                flag
            }
        };
        self.statistics.derivative_calls += call.derivative_calls;
        self.statistics.indicator_calls += call.indicator_calls;
        if let Some(message) = call.failure {
            self.take_errors();
            self.time = reached;
            return Err(SolverError::System(message));
        }
        if flag < 0 {
            self.time = reached;
            return Err(self.failure(flag_name(flag), "CVode failed"));
        }
        // At tstop CVODE lands on it exactly; reaching `stop` is what was asked, whatever
        // rounding its interpolation leaves.
        let crossing = flag == sun::CV_ROOT_RETURN;
        let time = if crossing { reached.min(stop) } else { stop };
        if self.states > 0 {
            // SAFETY: `y` is a serial vector of `self.states` components.
            states.copy_from_slice(unsafe { components(self.y, self.states) });
        }
        self.time = time;
        self.fresh = false;
        Ok(Reached { time, crossing })
    }

    fn statistics(&self) -> Statistics {
        Statistics {
            steps: self.steps_before + self.current_steps(),
            ..self.statistics
        }
    }
}

impl Drop for Cvode {
    fn drop(&mut self) {
        // SAFETY: each pointer is null or the object made in `new`, freed once, users first
        // (CVODE's memory holds the linear solver, the solver the matrix), the context last.
        unsafe {
            if !self.memory.is_null() {
                sun::CVodeFree(&mut self.memory);
            }
            if !self.linear_solver.is_null() {
                sun::SUNLinSolFree(self.linear_solver);
            }
            if !self.matrix.is_null() {
                sun::SUNMatDestroy(self.matrix);
            }
            if !self.y.is_null() {
                sun::N_VDestroy(self.y);
            }
            if !self.context.is_null() {
                sun::SUNContext_Free(&mut self.context);
            }
            drop(Box::from_raw(self.errors));
        }
    }
}
