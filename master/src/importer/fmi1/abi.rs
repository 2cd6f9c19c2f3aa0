//! The FMI 1.0 C types and function signatures (fmiPlatformTypes.h and fmiFunctions.h of
//! FMI 1.0 for Co-Simulation, fmiModelTypes.h and fmiModelFunctions.h of FMI 1.0 for Model
//! Exchange), declared by hand.
//!
//! Where FMI 1.0 differs from 2.0 in a way that changes the ABI: `fmiBoolean` is a `char`,
//! not an `int`; the callbacks are passed to `fmiInstantiateSlave` by value and have no
//! environment pointer, so the logger gets the `fmiComponent` instead; every exported name
//! is prefixed with the model identifier and an underscore. Model Exchange's callback
//! struct has no `stepFinished`, and its platform function is `fmiGetModelTypesPlatform`.

use std::ffi::{c_char, c_int, c_uint, c_void};

pub type FmiComponent = *mut c_void;
pub type FmiValueReference = c_uint;
pub type FmiReal = f64;
pub type FmiInteger = c_int;
pub type FmiBoolean = c_char;
pub type FmiString = *const c_char;
pub type FmiStatus = c_int;
pub type FmiStatusKind = c_int;

pub const FMI_TRUE: FmiBoolean = 1;
pub const FMI_FALSE: FmiBoolean = 0;

pub const FMI_OK: FmiStatus = 0;
pub const FMI_WARNING: FmiStatus = 1;
pub const FMI_DISCARD: FmiStatus = 2;
pub const FMI_ERROR: FmiStatus = 3;
pub const FMI_FATAL: FmiStatus = 4;
pub const FMI_PENDING: FmiStatus = 5;

pub const FMI_DO_STEP_STATUS: FmiStatusKind = 0;
pub const FMI_PENDING_STATUS: FmiStatusKind = 1;
pub const FMI_LAST_SUCCESSFUL_TIME: FmiStatusKind = 2;

/// What `fmiGetVersion` returns.
pub const FMI_VERSION: &str = "1.0";
/// What `fmiGetTypesPlatform` returns for the standard types above.
pub const FMI_TYPES_PLATFORM: &str = "standard32";

/// The standard's name of a status, `None` for a code outside it.
pub fn status_name(status: FmiStatus) -> Option<&'static str> {
    Some(match status {
        FMI_OK => "fmiOK",
        FMI_WARNING => "fmiWarning",
        FMI_DISCARD => "fmiDiscard",
        FMI_ERROR => "fmiError",
        FMI_FATAL => "fmiFatal",
        FMI_PENDING => "fmiPending",
        _ => return None,
    })
}

/// `fmiCallbackLogger`: C-variadic, so it is defined in C (`logger.c`).
pub type FmiCallbackLogger = unsafe extern "C" fn(
    c: FmiComponent,
    instance_name: FmiString,
    status: FmiStatus,
    category: FmiString,
    message: FmiString,
    ...
);
pub type FmiCallbackAllocateMemory = unsafe extern "C" fn(nobj: usize, size: usize) -> *mut c_void;
pub type FmiCallbackFreeMemory = unsafe extern "C" fn(obj: *mut c_void);
pub type FmiStepFinished = unsafe extern "C" fn(c: FmiComponent, status: FmiStatus);

/// `fmiCallbackFunctions`, passed by value.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct FmiCallbackFunctions {
    pub logger: Option<FmiCallbackLogger>,
    pub allocate_memory: Option<FmiCallbackAllocateMemory>,
    pub free_memory: Option<FmiCallbackFreeMemory>,
    pub step_finished: Option<FmiStepFinished>,
}

pub type FmiGetTextFn = unsafe extern "C" fn() -> *const c_char;
pub type FmiInstantiateSlaveFn = unsafe extern "C" fn(
    instance_name: FmiString,
    guid: FmiString,
    fmu_location: FmiString,
    mime_type: FmiString,
    timeout: FmiReal,
    visible: FmiBoolean,
    interactive: FmiBoolean,
    functions: FmiCallbackFunctions,
    logging_on: FmiBoolean,
) -> FmiComponent;
pub type FmiInitializeSlaveFn = unsafe extern "C" fn(
    c: FmiComponent,
    t_start: FmiReal,
    stop_time_defined: FmiBoolean,
    t_stop: FmiReal,
) -> FmiStatus;
pub type FmiComponentFn = unsafe extern "C" fn(c: FmiComponent) -> FmiStatus;
pub type FmiFreeSlaveInstanceFn = unsafe extern "C" fn(c: FmiComponent);
pub type FmiSetDebugLoggingFn =
    unsafe extern "C" fn(c: FmiComponent, logging_on: FmiBoolean) -> FmiStatus;
pub type FmiDoStepFn = unsafe extern "C" fn(
    c: FmiComponent,
    current_communication_point: FmiReal,
    communication_step_size: FmiReal,
    new_step: FmiBoolean,
) -> FmiStatus;

macro_rules! accessors {
    ($($get:ident, $set:ident: $ty:ty;)*) => {$(
        pub type $get = unsafe extern "C" fn(
            c: FmiComponent,
            vr: *const FmiValueReference,
            nvr: usize,
            value: *mut $ty,
        ) -> FmiStatus;
        pub type $set = unsafe extern "C" fn(
            c: FmiComponent,
            vr: *const FmiValueReference,
            nvr: usize,
            value: *const $ty,
        ) -> FmiStatus;
    )*};
}

accessors! {
    FmiGetRealFn, FmiSetRealFn: FmiReal;
    FmiGetIntegerFn, FmiSetIntegerFn: FmiInteger;
    FmiGetBooleanFn, FmiSetBooleanFn: FmiBoolean;
    FmiGetStringFn, FmiSetStringFn: FmiString;
}

pub type FmiSetRealInputDerivativesFn = unsafe extern "C" fn(
    c: FmiComponent,
    vr: *const FmiValueReference,
    nvr: usize,
    order: *const FmiInteger,
    value: *const FmiReal,
) -> FmiStatus;
pub type FmiGetRealOutputDerivativesFn = unsafe extern "C" fn(
    c: FmiComponent,
    vr: *const FmiValueReference,
    nvr: usize,
    order: *const FmiInteger,
    value: *mut FmiReal,
) -> FmiStatus;
pub type FmiGetStatusFn =
    unsafe extern "C" fn(c: FmiComponent, kind: FmiStatusKind, value: *mut FmiStatus) -> FmiStatus;
pub type FmiGetRealStatusFn =
    unsafe extern "C" fn(c: FmiComponent, kind: FmiStatusKind, value: *mut FmiReal) -> FmiStatus;
pub type FmiGetIntegerStatusFn =
    unsafe extern "C" fn(c: FmiComponent, kind: FmiStatusKind, value: *mut FmiInteger) -> FmiStatus;
pub type FmiGetBooleanStatusFn =
    unsafe extern "C" fn(c: FmiComponent, kind: FmiStatusKind, value: *mut FmiBoolean) -> FmiStatus;
pub type FmiGetStringStatusFn =
    unsafe extern "C" fn(c: FmiComponent, kind: FmiStatusKind, value: *mut FmiString) -> FmiStatus;

// ---- Model Exchange (fmiModelFunctions.h) ----

/// `fmiCallbackFunctions` of Model Exchange, passed by value: three members, not four, so
/// the Co-Simulation struct would be passed with the wrong size.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct FmiMeCallbackFunctions {
    pub logger: Option<FmiCallbackLogger>,
    pub allocate_memory: Option<FmiCallbackAllocateMemory>,
    pub free_memory: Option<FmiCallbackFreeMemory>,
}

/// `fmiEventInfo`: five `fmiBoolean` (chars) and a real.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FmiEventInfo {
    pub iteration_converged: FmiBoolean,
    pub state_value_references_changed: FmiBoolean,
    pub state_values_changed: FmiBoolean,
    pub terminate_simulation: FmiBoolean,
    pub upcoming_time_event: FmiBoolean,
    pub next_event_time: FmiReal,
}

pub type FmiInstantiateModelFn = unsafe extern "C" fn(
    instance_name: FmiString,
    guid: FmiString,
    functions: FmiMeCallbackFunctions,
    logging_on: FmiBoolean,
) -> FmiComponent;
pub type FmiSetTimeFn = unsafe extern "C" fn(c: FmiComponent, time: FmiReal) -> FmiStatus;
pub type FmiSetVectorFn =
    unsafe extern "C" fn(c: FmiComponent, values: *const FmiReal, n: usize) -> FmiStatus;
pub type FmiGetVectorFn =
    unsafe extern "C" fn(c: FmiComponent, values: *mut FmiReal, n: usize) -> FmiStatus;
pub type FmiCompletedIntegratorStepFn =
    unsafe extern "C" fn(c: FmiComponent, call_event_update: *mut FmiBoolean) -> FmiStatus;
pub type FmiInitializeFn = unsafe extern "C" fn(
    c: FmiComponent,
    tolerance_controlled: FmiBoolean,
    relative_tolerance: FmiReal,
    event_info: *mut FmiEventInfo,
) -> FmiStatus;
pub type FmiEventUpdateFn = unsafe extern "C" fn(
    c: FmiComponent,
    intermediate_results: FmiBoolean,
    event_info: *mut FmiEventInfo,
) -> FmiStatus;
pub type FmiGetStateValueReferencesFn =
    unsafe extern "C" fn(c: FmiComponent, vrs: *mut FmiValueReference, n: usize) -> FmiStatus;
