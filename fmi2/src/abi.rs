//! The FMI 2.0 C types and function signatures, declared by hand from `fmi2TypesPlatform.h`
//! and `fmi2FunctionTypes.h` so that nothing in the build needs libclang.
//!
//! Status, type and status-kind codes are plain integers, not Rust enums: a host (or an FMU,
//! seen from the master) may pass any value, and a Rust enum holding an undeclared
//! discriminant is undefined behaviour.

use std::ffi::{c_char, c_int, c_uint, c_void};

pub type Fmi2Component = *mut c_void;
pub type Fmi2ComponentEnvironment = *mut c_void;
pub type Fmi2FmuState = *mut c_void;
pub type Fmi2ValueReference = c_uint;
pub type Fmi2Real = f64;
pub type Fmi2Integer = c_int;
pub type Fmi2Boolean = c_int;
pub type Fmi2Char = c_char;
pub type Fmi2String = *const Fmi2Char;
pub type Fmi2Byte = c_char;

pub const FMI2_TRUE: Fmi2Boolean = 1;
pub const FMI2_FALSE: Fmi2Boolean = 0;

pub type Fmi2Status = c_int;
pub const FMI2_OK: Fmi2Status = 0;
pub const FMI2_WARNING: Fmi2Status = 1;
pub const FMI2_DISCARD: Fmi2Status = 2;
pub const FMI2_ERROR: Fmi2Status = 3;
pub const FMI2_FATAL: Fmi2Status = 4;
pub const FMI2_PENDING: Fmi2Status = 5;

/// The name the standard gives a status code, or `None` for a value outside the standard.
pub fn status_name(status: Fmi2Status) -> Option<&'static str> {
    match status {
        FMI2_OK => Some("fmi2OK"),
        FMI2_WARNING => Some("fmi2Warning"),
        FMI2_DISCARD => Some("fmi2Discard"),
        FMI2_ERROR => Some("fmi2Error"),
        FMI2_FATAL => Some("fmi2Fatal"),
        FMI2_PENDING => Some("fmi2Pending"),
        _ => None,
    }
}

pub type Fmi2Type = c_int;
pub const FMI2_MODEL_EXCHANGE: Fmi2Type = 0;
pub const FMI2_CO_SIMULATION: Fmi2Type = 1;

pub type Fmi2StatusKind = c_int;
pub const FMI2_DO_STEP_STATUS: Fmi2StatusKind = 0;
pub const FMI2_PENDING_STATUS: Fmi2StatusKind = 1;
pub const FMI2_LAST_SUCCESSFUL_TIME: Fmi2StatusKind = 2;
pub const FMI2_TERMINATED: Fmi2StatusKind = 3;

pub const FMI2_VERSION: &str = "2.0";
pub const FMI2_TYPES_PLATFORM: &str = "default";

/// `fmi2CallbackLogger`: C-variadic. Rust can declare and call such a pointer, not define one.
pub type Fmi2CallbackLogger = Option<
    unsafe extern "C" fn(
        component_environment: Fmi2ComponentEnvironment,
        instance_name: Fmi2String,
        status: Fmi2Status,
        category: Fmi2String,
        message: Fmi2String,
        ...
    ),
>;
pub type Fmi2CallbackAllocateMemory = Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>;
pub type Fmi2CallbackFreeMemory = Option<unsafe extern "C" fn(*mut c_void)>;
pub type Fmi2StepFinished = Option<unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2Status)>;

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct Fmi2CallbackFunctions {
    pub logger: Fmi2CallbackLogger,
    pub allocate_memory: Fmi2CallbackAllocateMemory,
    pub free_memory: Fmi2CallbackFreeMemory,
    pub step_finished: Fmi2StepFinished,
    pub component_environment: Fmi2ComponentEnvironment,
}

// Function pointer types of the whole FMI 2.0 Co-Simulation API, as a master resolves them.
pub type Fmi2GetTypesPlatformFn = unsafe extern "C" fn() -> *const c_char;
pub type Fmi2GetVersionFn = unsafe extern "C" fn() -> *const c_char;
pub type Fmi2SetDebugLoggingFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2Boolean, usize, *const Fmi2String) -> Fmi2Status;
pub type Fmi2InstantiateFn = unsafe extern "C" fn(
    Fmi2String,
    Fmi2Type,
    Fmi2String,
    Fmi2String,
    *const Fmi2CallbackFunctions,
    Fmi2Boolean,
    Fmi2Boolean,
) -> Fmi2Component;
pub type Fmi2FreeInstanceFn = unsafe extern "C" fn(Fmi2Component);
pub type Fmi2SetupExperimentFn = unsafe extern "C" fn(
    Fmi2Component,
    Fmi2Boolean,
    Fmi2Real,
    Fmi2Real,
    Fmi2Boolean,
    Fmi2Real,
) -> Fmi2Status;
pub type Fmi2ComponentFn = unsafe extern "C" fn(Fmi2Component) -> Fmi2Status;
pub type Fmi2GetRealFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2Real,
) -> Fmi2Status;
pub type Fmi2GetIntegerFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2Integer,
) -> Fmi2Status;
pub type Fmi2GetBooleanFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2Boolean,
) -> Fmi2Status;
pub type Fmi2GetStringFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2String,
) -> Fmi2Status;
pub type Fmi2SetRealFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Real,
) -> Fmi2Status;
pub type Fmi2SetIntegerFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Integer,
) -> Fmi2Status;
pub type Fmi2SetBooleanFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Boolean,
) -> Fmi2Status;
pub type Fmi2SetStringFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2String,
) -> Fmi2Status;
pub type Fmi2GetFmuStateFn = unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> Fmi2Status;
pub type Fmi2SetFmuStateFn = unsafe extern "C" fn(Fmi2Component, Fmi2FmuState) -> Fmi2Status;
pub type Fmi2FreeFmuStateFn = unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> Fmi2Status;
pub type Fmi2SerializedFmuStateSizeFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2FmuState, *mut usize) -> Fmi2Status;
pub type Fmi2SerializeFmuStateFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2FmuState, *mut Fmi2Byte, usize) -> Fmi2Status;
pub type Fmi2DeSerializeFmuStateFn =
    unsafe extern "C" fn(Fmi2Component, *const Fmi2Byte, usize, *mut Fmi2FmuState) -> Fmi2Status;
pub type Fmi2GetDirectionalDerivativeFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Real,
    *mut Fmi2Real,
) -> Fmi2Status;
pub type Fmi2SetRealInputDerivativesFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Integer,
    *const Fmi2Real,
) -> Fmi2Status;
pub type Fmi2GetRealOutputDerivativesFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Integer,
    *mut Fmi2Real,
) -> Fmi2Status;
pub type Fmi2DoStepFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2Real, Fmi2Real, Fmi2Boolean) -> Fmi2Status;
pub type Fmi2CancelStepFn = unsafe extern "C" fn(Fmi2Component) -> Fmi2Status;
pub type Fmi2GetStatusFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2StatusKind, *mut Fmi2Status) -> Fmi2Status;
pub type Fmi2GetRealStatusFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2StatusKind, *mut Fmi2Real) -> Fmi2Status;
pub type Fmi2GetIntegerStatusFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2StatusKind, *mut Fmi2Integer) -> Fmi2Status;
pub type Fmi2GetBooleanStatusFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2StatusKind, *mut Fmi2Boolean) -> Fmi2Status;
pub type Fmi2GetStringStatusFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2StatusKind, *mut Fmi2String) -> Fmi2Status;

/// `fmi2EventInfo`, what `fmi2NewDiscreteStates` writes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Fmi2EventInfo {
    pub new_discrete_states_needed: Fmi2Boolean,
    pub terminate_simulation: Fmi2Boolean,
    pub nominals_of_continuous_states_changed: Fmi2Boolean,
    pub values_of_continuous_states_changed: Fmi2Boolean,
    pub next_event_time_defined: Fmi2Boolean,
    pub next_event_time: Fmi2Real,
}

pub type Fmi2EnterEventModeFn = unsafe extern "C" fn(Fmi2Component) -> Fmi2Status;
pub type Fmi2NewDiscreteStatesFn =
    unsafe extern "C" fn(Fmi2Component, *mut Fmi2EventInfo) -> Fmi2Status;
pub type Fmi2EnterContinuousTimeModeFn = unsafe extern "C" fn(Fmi2Component) -> Fmi2Status;
pub type Fmi2CompletedIntegratorStepFn = unsafe extern "C" fn(
    Fmi2Component,
    Fmi2Boolean,
    *mut Fmi2Boolean,
    *mut Fmi2Boolean,
) -> Fmi2Status;
pub type Fmi2SetTimeFn = unsafe extern "C" fn(Fmi2Component, Fmi2Real) -> Fmi2Status;
pub type Fmi2SetContinuousStatesFn =
    unsafe extern "C" fn(Fmi2Component, *const Fmi2Real, usize) -> Fmi2Status;
/// `fmi2GetDerivatives`, `fmi2GetEventIndicators`, `fmi2GetContinuousStates` and
/// `fmi2GetNominalsOfContinuousStates` share this signature.
pub type Fmi2GetRealVectorFn =
    unsafe extern "C" fn(Fmi2Component, *mut Fmi2Real, usize) -> Fmi2Status;

/// The functions of Model Exchange only, by their C name: what an FMU exports besides
/// [`CO_SIMULATION_FUNCTIONS`] when it implements Model Exchange too (our binaries export
/// them always, refusing them for a model without Model Exchange).
pub const MODEL_EXCHANGE_FUNCTIONS: [&str; 10] = [
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetContinuousStates",
    "fmi2GetNominalsOfContinuousStates",
];

/// Every function an FMI 2.0 Co-Simulation FMU exports, by its C name.
pub const CO_SIMULATION_FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];
