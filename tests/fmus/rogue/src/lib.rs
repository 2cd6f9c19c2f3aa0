//! Test-only FMU binary `Rogue` (variables: `test_models::ROGUE_TABLE`): the FMI 2.0
//! Co-Simulation functions written by hand over `fmi2::abi`, with no export layer, so that
//! `fmi2DoStep` can do what a badly written FMU does and ours never would: return
//! `fmi2Pending` or a status outside the standard, never return, or crash the process; and
//! what some FMUs do and ours never need to: end the simulation before the stop time.
//!
//! Deliberately minimal: no state machine, no GUID check, an FMU state that is a copy of
//! its fields (no serialization), so that an adaptive master can run it and see its save
//! fail (`rogue_mode::SAVE_FAILS`). Only what a master
//! needs to run `y' = u` up to the failure, and a log message saying what is about to go
//! wrong (a master that survives can quote it).

use std::ffi::{c_char, c_void, CStr, CString};
use std::time::Duration;

use fmi2::abi::*;
use test_models::rogue::{OUT_OF_RANGE_STATUS, ROGUE_LOG_CATEGORY};
use test_models::{rogue_mode, rogue_vr};

#[derive(Clone)]
struct Rogue {
    name: CString,
    logger: Fmi2CallbackLogger,
    environment: Fmi2ComponentEnvironment,
    logging_on: bool,
    mode: i32,
    fault_time: f64,
    u: f64,
    y: f64,
    clock: f64,
    tolerance: f64,
    terminated: bool,
    /// The first step size `fmi2DoStep` was given ([`rogue_mode::STRICT_STEP`]).
    first_step: Option<f64>,
}

impl Rogue {
    fn log(&self, status: Fmi2Status, message: &str) {
        // Errors are logged even with logging off, as most FMUs do: a host must be able
        // to say why a call failed.
        let wanted = self.logging_on || status >= FMI2_ERROR;
        let (Some(logger), true) = (self.logger, wanted) else {
            return;
        };
        // The logger formats its message printf-style: a literal `%` must be doubled.
        let Ok(message) = CString::new(message.replace('%', "%%")) else {
            return;
        };
        let Ok(category) = CString::new(ROGUE_LOG_CATEGORY) else {
            return;
        };
        // SAFETY: the host's logger, called with its own environment and valid strings.
        unsafe {
            logger(
                self.environment,
                self.name.as_ptr(),
                status,
                category.as_ptr(),
                message.as_ptr(),
            )
        };
    }

    fn step(&mut self, t: f64, h: f64) -> Fmi2Status {
        if self.terminated {
            self.log(FMI2_ERROR, "fmi2DoStep after the simulation ended");
            return FMI2_ERROR;
        }
        let first_step = *self.first_step.get_or_insert(h);
        if self.mode == rogue_mode::STRICT_STEP && h.to_bits() != first_step.to_bits() {
            self.log(
                FMI2_ERROR,
                &format!("step size {h:?} at t = {t} is not the step size {first_step:?}"),
            );
            return FMI2_DISCARD;
        }
        let reaches = t + h >= self.fault_time;
        match self.mode {
            rogue_mode::END if reaches => {
                let stop = self.fault_time.max(t);
                self.y += (stop - t) * self.u;
                self.clock = stop;
                self.terminated = true;
                self.log(FMI2_OK, &format!("ends the simulation at t = {stop}"));
                return FMI2_DISCARD;
            }
            rogue_mode::END_UNREPORTED if reaches => {
                self.y += h * self.u;
                self.clock = t + h;
                self.terminated = true;
                return FMI2_DISCARD;
            }
            _ => {}
        }
        if t >= self.fault_time {
            match self.mode {
                rogue_mode::ERROR => {
                    self.log(FMI2_ERROR, &format!("deliberate fmi2Error at t = {t}"));
                    return FMI2_ERROR;
                }
                rogue_mode::NAN => {
                    self.y = f64::NAN;
                    return FMI2_OK;
                }
                rogue_mode::PENDING => {
                    self.log(FMI2_OK, &format!("deliberate fmi2Pending at t = {t}"));
                    return FMI2_PENDING;
                }
                rogue_mode::HANG => {
                    self.log(FMI2_OK, &format!("deliberate hang at t = {t}"));
                    // Sleeping, not spinning: a hung FMU should not also eat a core of the
                    // machine running the tests.
                    loop {
                        std::thread::sleep(Duration::from_millis(100));
                    }
                }
                rogue_mode::SEGFAULT => {
                    self.log(FMI2_OK, &format!("deliberate segfault at t = {t}"));
                    // A field read through a null struct pointer, the usual C crash. The
                    // address is hidden from the optimizer and the read is volatile, so it
                    // really happens; it lies in the unmapped first page: SIGSEGV.
                    let null = std::hint::black_box(std::ptr::null::<[i32; 4]>());
                    // SAFETY: none; faulting is this mode's purpose.
                    let value =
                        unsafe { std::ptr::read_volatile(null.cast::<i32>().wrapping_add(2)) };
                    self.y = f64::from(value);
                    return FMI2_OK;
                }
                rogue_mode::BAD_STATUS => {
                    self.log(
                        FMI2_OK,
                        &format!("deliberate status {OUT_OF_RANGE_STATUS} at t = {t}"),
                    );
                    return OUT_OF_RANGE_STATUS;
                }
                rogue_mode::GARBAGE_ENVIRONMENT => {
                    if let (Some(logger), Ok(message)) = (
                        self.logger,
                        CString::new(format!("a garbage environment at t = {t}")),
                    ) {
                        // SAFETY: valid strings; the environment is the fault under test.
                        unsafe {
                            logger(
                                std::ptr::without_provenance_mut(1),
                                self.name.as_ptr(),
                                FMI2_WARNING,
                                c"logStatusWarning".as_ptr(),
                                message.as_ptr(),
                            )
                        };
                    }
                }
                rogue_mode::DISCARD => {
                    self.log(FMI2_ERROR, &format!("deliberate fmi2Discard at t = {t}"));
                    return FMI2_DISCARD;
                }
                _ => {}
            }
        }
        self.y += h * self.u;
        self.clock = t + h;
        FMI2_OK
    }
}

/// The instance behind a component, or `None` for NULL.
///
/// # Safety
/// `c` is NULL or a pointer returned by `fmi2Instantiate` and not yet freed.
unsafe fn instance<'a>(c: Fmi2Component) -> Option<&'a mut Rogue> {
    c.cast::<Rogue>().as_mut()
}

/// `n` elements at `p` as a slice; empty for `n == 0` whatever `p` is.
///
/// # Safety
/// For `n > 0`, `p` points to `n` valid elements.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts(p, n))
    }
}

/// # Safety
/// As [`slice`], for writing.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts_mut(p, n))
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Fmi2Component,
    on: Fmi2Boolean,
    _n: usize,
    _categories: *const Fmi2String,
) -> Fmi2Status {
    match instance(c) {
        Some(r) => {
            r.logging_on = on != FMI2_FALSE;
            FMI2_OK
        }
        None => FMI2_ERROR,
    }
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    name: Fmi2String,
    fmu_type: Fmi2Type,
    _guid: Fmi2String,
    _resources: Fmi2String,
    callbacks: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    if name.is_null() || fmu_type != FMI2_CO_SIMULATION {
        return std::ptr::null_mut();
    }
    let (logger, environment) = match callbacks.as_ref() {
        Some(cb) => (cb.logger, cb.component_environment),
        None => (None, std::ptr::null_mut()),
    };
    let rogue = Box::new(Rogue {
        name: CStr::from_ptr(name).to_owned(),
        logger,
        environment,
        logging_on: logging_on != FMI2_FALSE,
        mode: rogue_mode::NONE,
        fault_time: 0.5,
        u: 0.0,
        y: 0.0,
        clock: 0.0,
        tolerance: 0.0,
        terminated: false,
        first_step: None,
    });
    Box::into_raw(rogue).cast::<c_void>()
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
    if !c.is_null() {
        drop(Box::from_raw(c.cast::<Rogue>()));
    }
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Fmi2Component,
    tolerance_defined: Fmi2Boolean,
    tolerance: Fmi2Real,
    start: Fmi2Real,
    _stop_defined: Fmi2Boolean,
    _stop: Fmi2Real,
) -> Fmi2Status {
    match instance(c) {
        Some(r) => {
            r.clock = start;
            r.tolerance = if tolerance_defined != FMI2_FALSE {
                tolerance
            } else {
                0.0
            };
            FMI2_OK
        }
        None => FMI2_ERROR,
    }
}

unsafe fn ok_if_instance(c: Fmi2Component) -> Fmi2Status {
    match instance(c) {
        Some(_) => FMI2_OK,
        None => FMI2_ERROR,
    }
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
    ok_if_instance(c)
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
    let Some(r) = instance(c) else {
        return FMI2_ERROR;
    };
    if (rogue_mode::NONE..=rogue_mode::LAST).contains(&r.mode) && r.fault_time.is_finite() {
        FMI2_OK
    } else {
        r.log(
            FMI2_ERROR,
            &format!(
                "mode = {} or fault_time = {} is invalid",
                r.mode, r.fault_time
            ),
        );
        FMI2_ERROR
    }
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
    ok_if_instance(c)
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
    let Some(r) = instance(c) else {
        return FMI2_ERROR;
    };
    r.mode = rogue_mode::NONE;
    r.fault_time = 0.5;
    r.u = 0.0;
    r.y = 0.0;
    r.clock = 0.0;
    r.tolerance = 0.0;
    r.terminated = false;
    r.first_step = None;
    FMI2_OK
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    values: *mut Fmi2Real,
) -> Fmi2Status {
    let (Some(r), Some(vr), Some(values)) = (instance(c), slice(vr, n), slice_mut(values, n))
    else {
        return FMI2_ERROR;
    };
    for (&v, out) in vr.iter().zip(values.iter_mut()) {
        *out = match v {
            rogue_vr::Y => r.y,
            rogue_vr::U => r.u,
            rogue_vr::FAULT_TIME => r.fault_time,
            rogue_vr::CLOCK => r.clock,
            rogue_vr::TOLERANCE => r.tolerance,
            _ => return FMI2_ERROR,
        };
    }
    FMI2_OK
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    values: *const Fmi2Real,
) -> Fmi2Status {
    let (Some(r), Some(vr), Some(values)) = (instance(c), slice(vr, n), slice(values, n)) else {
        return FMI2_ERROR;
    };
    for (&v, &value) in vr.iter().zip(values) {
        match v {
            rogue_vr::U => r.u = value,
            rogue_vr::FAULT_TIME => r.fault_time = value,
            _ => return FMI2_ERROR,
        }
    }
    FMI2_OK
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    values: *mut Fmi2Integer,
) -> Fmi2Status {
    let (Some(r), Some(vr), Some(values)) = (instance(c), slice(vr, n), slice_mut(values, n))
    else {
        return FMI2_ERROR;
    };
    for (&v, out) in vr.iter().zip(values.iter_mut()) {
        if v != rogue_vr::MODE {
            return FMI2_ERROR;
        }
        *out = r.mode;
    }
    FMI2_OK
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    values: *const Fmi2Integer,
) -> Fmi2Status {
    let (Some(r), Some(vr), Some(values)) = (instance(c), slice(vr, n), slice(values, n)) else {
        return FMI2_ERROR;
    };
    for (&v, &value) in vr.iter().zip(values) {
        if v != rogue_vr::MODE {
            return FMI2_ERROR;
        }
        r.mode = value;
    }
    FMI2_OK
}

/// No Boolean variables: only the empty call succeeds.
///
/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    n: usize,
    _values: *mut Fmi2Boolean,
) -> Fmi2Status {
    empty_only(c, n)
}

unsafe fn empty_only(c: Fmi2Component, n: usize) -> Fmi2Status {
    if instance(c).is_some() && n == 0 {
        FMI2_OK
    } else {
        FMI2_ERROR
    }
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    n: usize,
    _values: *const Fmi2Boolean,
) -> Fmi2Status {
    empty_only(c, n)
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    n: usize,
    _values: *mut Fmi2String,
) -> Fmi2Status {
    empty_only(c, n)
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    n: usize,
    _values: *const Fmi2String,
) -> Fmi2Status {
    empty_only(c, n)
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: Fmi2Component,
    t: Fmi2Real,
    h: Fmi2Real,
    _no_prior_state: Fmi2Boolean,
) -> Fmi2Status {
    match instance(c) {
        Some(r) => r.step(t, h),
        None => FMI2_ERROR,
    }
}

/// No asynchronous steps were ever started that could be cancelled or asked about.
///
/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(_c: Fmi2Component) -> Fmi2Status {
    FMI2_ERROR
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    _c: Fmi2Component,
    _kind: Fmi2StatusKind,
    _value: *mut Fmi2Status,
) -> Fmi2Status {
    FMI2_DISCARD
}

/// `fmi2LastSuccessfulTime` is the clock, except in [`rogue_mode::END_UNREPORTED`].
///
/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: Fmi2Component,
    kind: Fmi2StatusKind,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    match (instance(c), value.as_mut()) {
        (Some(r), Some(value))
            if kind == FMI2_LAST_SUCCESSFUL_TIME && r.mode != rogue_mode::END_UNREPORTED =>
        {
            *value = r.clock;
            FMI2_OK
        }
        _ => FMI2_DISCARD,
    }
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    _c: Fmi2Component,
    _kind: Fmi2StatusKind,
    _value: *mut Fmi2Integer,
) -> Fmi2Status {
    FMI2_DISCARD
}

/// `fmi2Terminated`: whether a step ended the simulation.
///
/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: Fmi2Component,
    kind: Fmi2StatusKind,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    match (instance(c), value.as_mut()) {
        (Some(r), Some(value)) if kind == FMI2_TERMINATED => {
            *value = if r.terminated { FMI2_TRUE } else { FMI2_FALSE };
            FMI2_OK
        }
        _ => FMI2_DISCARD,
    }
}

/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    _c: Fmi2Component,
    _kind: Fmi2StatusKind,
    _value: *mut Fmi2String,
) -> Fmi2Status {
    FMI2_DISCARD
}

/// A copy of the instance, or (`SAVE_FAILS`, from `fault_time` on) `fmi2Error`.
///
/// # Safety
/// FMI 2.0 calling conventions.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    let (Some(r), Some(state)) = (instance(c), state.as_mut()) else {
        return FMI2_ERROR;
    };
    if r.mode == rogue_mode::SAVE_FAILS && r.clock >= r.fault_time {
        r.log(
            FMI2_ERROR,
            &format!("deliberate fmi2GetFMUstate failure at t = {}", r.clock),
        );
        return FMI2_ERROR;
    }
    let copy = Box::into_raw(Box::new(r.clone())).cast::<c_void>();
    if !state.is_null() {
        drop(Box::from_raw(state.cast::<Rogue>()));
    }
    *state = copy;
    FMI2_OK
}

/// # Safety
/// FMI 2.0 calling conventions; `state` from [`fmi2GetFMUstate`].
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Fmi2Component, state: Fmi2FmuState) -> Fmi2Status {
    match (instance(c), state.cast::<Rogue>().as_ref()) {
        (Some(r), Some(saved)) => {
            *r = saved.clone();
            FMI2_OK
        }
        _ => FMI2_ERROR,
    }
}

/// # Safety
/// FMI 2.0 calling conventions; `*state` from [`fmi2GetFMUstate`] or NULL.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    _c: Fmi2Component,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    let Some(state) = state.as_mut() else {
        return FMI2_ERROR;
    };
    if !state.is_null() {
        drop(Box::from_raw(state.cast::<Rogue>()));
        *state = std::ptr::null_mut();
    }
    FMI2_OK
}
