//! The C boundary: every exported `fmi2*` function lands here. Each one validates its
//! pointers, turns them into slices and runs the instance method through the shared call
//! driver (`fmu_model::boundary`): a panic barrier that maps the outcome to a status (an
//! `fmi2Error` moves the instance to the error state, a panic to the fatal state, as the
//! standard prescribes).

use std::ffi::c_char;

use fmu_model::boundary::{
    self as b, c_text, c_texts, check_array, guarded, input_slice, install_panic_hook, ok, out_arg,
    output_slice,
};

use super::instance::{CallResult, Failure, Instance, Logger, Snapshot, LOG_ERROR, STATE_FIELDS};
use super::machine;
use super::Model;
use crate::abi::*;
use fmu_model::shared::Interface;

const CS: Interface = Interface::CoSimulation;
const ME: Interface = Interface::ModelExchange;

/// Runs one FMI call on a live instance of model `M`; anything else gets `fmi2Error`.
fn call<M: Model>(
    c: Fmi2Component,
    function: &'static str,
    body: impl FnOnce(&mut Instance<M>) -> CallResult<Fmi2Status>,
) -> Fmi2Status {
    b::call::<Instance<M>>(c, function, body)
}

pub fn types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn version() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// Called by an FMI host with the arguments of `fmi2Instantiate`.
pub unsafe fn instantiate<M: Model>(
    name: Fmi2String,
    fmu_type: Fmi2Type,
    guid: Fmi2String,
    _resources: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    install_panic_hook();
    let created = guarded(|| {
        if functions.is_null()
            || functions.align_offset(std::mem::align_of::<Fmi2CallbackFunctions>()) != 0
        {
            return std::ptr::null_mut();
        }
        let functions = *functions;
        let table = M::table();
        let display_name = c_text(name).unwrap_or_default();
        let logger = Logger::new(
            table,
            functions.logger,
            functions.component_environment,
            display_name.clone(),
            logging_on != FMI2_FALSE,
        );
        let refuse = |message: String| {
            logger.log(table, FMI2_ERROR, LOG_ERROR, &message);
            std::ptr::null_mut()
        };
        if display_name.is_empty() {
            return refuse("fmi2Instantiate: instanceName is NULL or empty".into());
        }
        let offers_me = table.model_exchange().is_some();
        let interface = match fmu_type {
            FMI2_CO_SIMULATION => Interface::CoSimulation,
            FMI2_MODEL_EXCHANGE if offers_me => Interface::ModelExchange,
            FMI2_MODEL_EXCHANGE => {
                return refuse(format!(
                    "fmi2Instantiate: fmuType = fmi2ModelExchange is not supported: {} is a Co-Simulation FMU only (its modelDescription.xml has no <ModelExchange> element)",
                    table.model_identifier
                ))
            }
            _ => {
                return refuse(format!(
                    "fmi2Instantiate: fmuType = {fmu_type} is not supported: {} is a {} FMU (fmi2CoSimulation = {FMI2_CO_SIMULATION}{})",
                    table.model_identifier,
                    if offers_me {
                        "Model Exchange and Co-Simulation"
                    } else {
                        "Co-Simulation"
                    },
                    if offers_me {
                        format!(", fmi2ModelExchange = {FMI2_MODEL_EXCHANGE}")
                    } else {
                        String::new()
                    }
                ))
            }
        };
        let expected = table.guid();
        match c_text(guid) {
            Some(g) if g == expected => {}
            Some(g) => {
                return refuse(format!(
                    "fmi2Instantiate: GUID \"{g}\" does not match this FMU's GUID \"{expected}\" (the model description and the binary are from different builds)"
                ))
            }
            None => return refuse("fmi2Instantiate: fmuGUID is NULL".into()),
        }
        b::create(Instance::<M>::new(logger, interface))
    });
    created.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// Called by an FMI host; `c` is validated against the live instances before use.
pub unsafe fn free_instance<M: Model>(c: Fmi2Component) {
    b::destroy::<Instance<M>>(c)
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_debug_logging<M: Model>(
    c: Fmi2Component,
    on: Fmi2Boolean,
    n: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    call::<M>(c, "fmi2SetDebugLogging", |inst| {
        inst.require("fmi2SetDebugLogging", machine::SET_DEBUG_LOGGING)?;
        let list = c_texts("fmi2SetDebugLogging", "categories", categories, n)?;
        let table = inst.table();
        ok(inst.logger.set_categories(table, on != FMI2_FALSE, &list))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn setup_experiment<M: Model>(
    c: Fmi2Component,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: Fmi2Real,
    start_time: Fmi2Real,
    stop_time_defined: Fmi2Boolean,
    stop_time: Fmi2Real,
) -> Fmi2Status {
    call::<M>(c, "fmi2SetupExperiment", |inst| {
        // The tolerance has no use: the integrator's accuracy is fixed by design.
        let stop = (stop_time_defined != FMI2_FALSE).then_some(stop_time);
        ok(inst.setup_experiment(start_time, stop))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn enter_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    call::<M>(c, "fmi2EnterInitializationMode", |inst| {
        ok(inst.enter_initialization_mode())
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn exit_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    call::<M>(c, "fmi2ExitInitializationMode", |inst| {
        ok(inst.exit_initialization_mode())
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn terminate<M: Model>(c: Fmi2Component) -> Fmi2Status {
    call::<M>(c, "fmi2Terminate", |inst| ok(inst.terminate()))
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn reset<M: Model>(c: Fmi2Component) -> Fmi2Status {
    call::<M>(c, "fmi2Reset", |inst| ok(inst.reset()))
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_real<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    call::<M>(c, "fmi2GetReal", |inst| {
        inst.require("fmi2GetReal", machine::GET_VALUES)?;
        let vrs = input_slice("fmi2GetReal", "vr[]", vr, nvr)?;
        let out = output_slice("fmi2GetReal", "value[]", value, nvr)?;
        ok(inst.get_real(vrs, out))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_integer<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2Integer,
) -> Fmi2Status {
    call::<M>(c, "fmi2GetInteger", |inst| {
        inst.require("fmi2GetInteger", machine::GET_VALUES)?;
        let vrs = input_slice("fmi2GetInteger", "vr[]", vr, nvr)?;
        let out = output_slice("fmi2GetInteger", "value[]", value, nvr)?;
        ok(inst.get_integer(vrs, out))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_boolean<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    call::<M>(c, "fmi2GetBoolean", |inst| {
        inst.require("fmi2GetBoolean", machine::GET_VALUES)?;
        let vrs = input_slice("fmi2GetBoolean", "vr[]", vr, nvr)?;
        let out = output_slice("fmi2GetBoolean", "value[]", value, nvr)?;
        ok(inst.get_boolean(vrs, out))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_string<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2String,
) -> Fmi2Status {
    call::<M>(c, "fmi2GetString", |inst| {
        inst.require("fmi2GetString", machine::GET_VALUES)?;
        let vrs = input_slice("fmi2GetString", "vr[]", vr, nvr)?;
        output_slice("fmi2GetString", "value[]", value, nvr)?;
        ok(inst.get_string(vrs))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_real<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2Real,
) -> Fmi2Status {
    call::<M>(c, "fmi2SetReal", |inst| {
        inst.require("fmi2SetReal", machine::SET_REAL)?;
        let vrs = input_slice("fmi2SetReal", "vr[]", vr, nvr)?;
        let values = input_slice("fmi2SetReal", "value[]", value, nvr)?;
        ok(inst.set_real(vrs, values))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_integer<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2Integer,
) -> Fmi2Status {
    call::<M>(c, "fmi2SetInteger", |inst| {
        inst.require("fmi2SetInteger", machine::SET_OTHER)?;
        let vrs = input_slice("fmi2SetInteger", "vr[]", vr, nvr)?;
        let values = input_slice("fmi2SetInteger", "value[]", value, nvr)?;
        ok(inst.set_integer(vrs, values))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_boolean<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2Boolean,
) -> Fmi2Status {
    call::<M>(c, "fmi2SetBoolean", |inst| {
        inst.require("fmi2SetBoolean", machine::SET_OTHER)?;
        let vrs = input_slice("fmi2SetBoolean", "vr[]", vr, nvr)?;
        let values = input_slice("fmi2SetBoolean", "value[]", value, nvr)?;
        ok(inst.set_boolean(vrs, values))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_string<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2String,
) -> Fmi2Status {
    call::<M>(c, "fmi2SetString", |inst| {
        inst.require("fmi2SetString", machine::SET_OTHER)?;
        let vrs = input_slice("fmi2SetString", "vr[]", vr, nvr)?;
        input_slice("fmi2SetString", "value[]", value, nvr)?;
        ok(inst.set_string(vrs))
    })
}

/// The FMU state `state` names, if it is a live one of model `M`.
fn snapshot_ptr<M: Model>(function: &str, state: Fmi2FmuState) -> CallResult<*mut Snapshot<M>> {
    b::state_ptr(function, "FMUstate", M::table().model_identifier, state)
}

/// # Safety
/// `slot` must be non-NULL and point to a writable `fmi2FMUstate` (checked by the caller).
unsafe fn store_snapshot<M: Model>(
    function: &str,
    slot: *mut Fmi2FmuState,
    snapshot: Snapshot<M>,
) -> CallResult {
    b::store_state(
        function,
        "FMUstate",
        M::table().model_identifier,
        slot,
        snapshot,
    )
}

fn check_slot(function: &str, slot: *mut Fmi2FmuState) -> CallResult {
    check_array(function, "FMUstate", slot.cast_const(), 1)
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_fmu_state<M: Model>(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    call::<M>(c, "fmi2GetFMUstate", |inst| {
        inst.require("fmi2GetFMUstate", machine::FMU_STATE_CALLS)?;
        check_slot("fmi2GetFMUstate", state)?;
        ok(store_snapshot("fmi2GetFMUstate", state, inst.snapshot()))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_fmu_state<M: Model>(c: Fmi2Component, state: Fmi2FmuState) -> Fmi2Status {
    call::<M>(c, "fmi2SetFMUstate", |inst| {
        inst.require("fmi2SetFMUstate", machine::FMU_STATE_CALLS)?;
        let ptr = snapshot_ptr::<M>("fmi2SetFMUstate", state)?;
        ok(inst.restore("fmi2SetFMUstate", &*ptr))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn free_fmu_state<M: Model>(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    call::<M>(c, "fmi2FreeFMUstate", |inst| {
        inst.require("fmi2FreeFMUstate", machine::FMU_STATE_CALLS)?;
        check_slot("fmi2FreeFMUstate", state)?;
        ok(b::free_state::<Snapshot<M>>(
            "fmi2FreeFMUstate",
            "FMUstate",
            M::table().model_identifier,
            state,
        ))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: Fmi2Component,
    state: Fmi2FmuState,
    size: *mut usize,
) -> Fmi2Status {
    call::<M>(c, "fmi2SerializedFMUstateSize", |inst| {
        inst.require("fmi2SerializedFMUstateSize", machine::FMU_STATE_CALLS)?;
        let ptr = snapshot_ptr::<M>("fmi2SerializedFMUstateSize", state)?;
        let out = output_slice("fmi2SerializedFMUstateSize", "size", size, 1)?;
        out[0] = (*ptr).serialize(&STATE_FIELDS).len();
        Ok(FMI2_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: Fmi2Component,
    state: Fmi2FmuState,
    bytes: *mut Fmi2Byte,
    size: usize,
) -> Fmi2Status {
    call::<M>(c, "fmi2SerializeFMUstate", |inst| {
        inst.require("fmi2SerializeFMUstate", machine::FMU_STATE_CALLS)?;
        let ptr = snapshot_ptr::<M>("fmi2SerializeFMUstate", state)?;
        let data = (*ptr).serialize(&STATE_FIELDS);
        if size != data.len() {
            return Err(Failure::error(format!(
                "fmi2SerializeFMUstate: size = {size}, but the serialized state is {} bytes (ask fmi2SerializedFMUstateSize)",
                data.len()
            )));
        }
        let out = output_slice("fmi2SerializeFMUstate", "serializedState", bytes, size)?;
        for (o, &b) in out.iter_mut().zip(&data) {
            *o = b as Fmi2Byte;
        }
        Ok(FMI2_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: Fmi2Component,
    bytes: *const Fmi2Byte,
    size: usize,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    call::<M>(c, "fmi2DeSerializeFMUstate", |inst| {
        inst.require("fmi2DeSerializeFMUstate", machine::FMU_STATE_CALLS)?;
        check_slot("fmi2DeSerializeFMUstate", state)?;
        let raw = input_slice(
            "fmi2DeSerializeFMUstate",
            "serializedState",
            bytes.cast::<u8>(),
            size,
        )?;
        let snapshot = Snapshot::<M>::deserialize(raw, &STATE_FIELDS)
            .map_err(|e| Failure::error(format!("fmi2DeSerializeFMUstate: {e}")))?;
        ok(store_snapshot("fmi2DeSerializeFMUstate", state, snapshot))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_directional_derivative<M: Model>(
    c: Fmi2Component,
    _unknown: *const Fmi2ValueReference,
    _n_unknown: usize,
    _known: *const Fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const Fmi2Real,
    _dv_unknown: *mut Fmi2Real,
) -> Fmi2Status {
    call::<M>(c, "fmi2GetDirectionalDerivative", |inst| {
        inst.require(
            "fmi2GetDirectionalDerivative",
            machine::DIRECTIONAL_DERIVATIVE,
        )?;
        Err(Failure::error(format!(
            "fmi2GetDirectionalDerivative: {} provides no directional derivatives (providesDirectionalDerivative=\"false\")",
            M::table().model_identifier
        )))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_real_input_derivatives<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    order: *const Fmi2Integer,
    value: *const Fmi2Real,
) -> Fmi2Status {
    const F: &str = "fmi2SetRealInputDerivatives";
    call::<M>(c, F, |inst| {
        inst.require_in(F, CS, machine::SET_REAL_INPUT_DERIVATIVES)?;
        if !M::table().capabilities.can_interpolate_inputs {
            return Err(Failure::error(format!(
                "{F}: {} cannot interpolate inputs (canInterpolateInputs=\"false\")",
                M::table().model_identifier
            )));
        }
        let vrs = input_slice(F, "vr[]", vr, nvr)?;
        let orders = input_slice(F, "order[]", order, nvr)?;
        let values = input_slice(F, "value[]", value, nvr)?;
        ok(inst.set_real_input_derivatives(vrs, orders, values))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_real_output_derivatives<M: Model>(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const Fmi2Integer,
    _value: *mut Fmi2Real,
) -> Fmi2Status {
    call::<M>(c, "fmi2GetRealOutputDerivatives", |inst| {
        inst.require_in(
            "fmi2GetRealOutputDerivatives",
            CS,
            machine::GET_REAL_OUTPUT_DERIVATIVES,
        )?;
        Err(Failure::error(format!(
            "fmi2GetRealOutputDerivatives: {} provides no output derivatives (maxOutputDerivativeOrder=\"0\")",
            M::table().model_identifier
        )))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn do_step<M: Model>(
    c: Fmi2Component,
    current_communication_point: Fmi2Real,
    communication_step_size: Fmi2Real,
    _no_set_fmu_state_prior: Fmi2Boolean,
) -> Fmi2Status {
    call::<M>(c, "fmi2DoStep", |inst| {
        ok(inst.do_step(current_communication_point, communication_step_size))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn cancel_step<M: Model>(c: Fmi2Component) -> Fmi2Status {
    // Steps are synchronous, so there is never one to cancel: the state table rejects it.
    call::<M>(c, "fmi2CancelStep", |inst| {
        inst.require_in("fmi2CancelStep", CS, machine::CANCEL_STEP)?;
        Ok(FMI2_OK)
    })
}

fn status_value<M: Model, T>(
    c: Fmi2Component,
    function: &'static str,
    kind: Fmi2StatusKind,
    value: *mut T,
    answer: impl FnOnce(&Instance<M>, Fmi2StatusKind) -> Option<T>,
) -> Fmi2Status {
    call::<M>(c, function, |inst| {
        inst.require_in(function, CS, machine::GET_STATUS)?;
        if !(FMI2_DO_STEP_STATUS..=FMI2_TERMINATED).contains(&kind) {
            return Err(Failure::error(format!(
                "{function}: unknown status kind {kind}"
            )));
        }
        // SAFETY: checked for NULL and alignment by output_slice.
        let out = unsafe { output_slice(function, "value", value, 1)? };
        match answer(inst, kind) {
            Some(v) => {
                out[0] = v;
                Ok(FMI2_OK)
            }
            None => Err(Failure::discard(format!(
                "{function}: status kind {kind} is not available: steps are never asynchronous"
            ))),
        }
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_status<M: Model>(
    c: Fmi2Component,
    kind: Fmi2StatusKind,
    value: *mut Fmi2Status,
) -> Fmi2Status {
    // Every step completes inside fmi2DoStep, so the last one's status is fmi2OK.
    status_value::<M, _>(c, "fmi2GetStatus", kind, value, |_, k| {
        (k == FMI2_DO_STEP_STATUS).then_some(FMI2_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_real_status<M: Model>(
    c: Fmi2Component,
    kind: Fmi2StatusKind,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    status_value::<M, _>(c, "fmi2GetRealStatus", kind, value, |inst, k| {
        (k == FMI2_LAST_SUCCESSFUL_TIME).then(|| inst.time())
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_integer_status<M: Model>(
    c: Fmi2Component,
    kind: Fmi2StatusKind,
    value: *mut Fmi2Integer,
) -> Fmi2Status {
    status_value::<M, Fmi2Integer>(c, "fmi2GetIntegerStatus", kind, value, |_, _| None)
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_boolean_status<M: Model>(
    c: Fmi2Component,
    kind: Fmi2StatusKind,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    // The slave never asks the master to end the simulation.
    status_value::<M, _>(c, "fmi2GetBooleanStatus", kind, value, |_, k| {
        (k == FMI2_TERMINATED).then_some(FMI2_FALSE)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_string_status<M: Model>(
    c: Fmi2Component,
    kind: Fmi2StatusKind,
    value: *mut Fmi2String,
) -> Fmi2Status {
    status_value::<M, Fmi2String>(c, "fmi2GetStringStatus", kind, value, |_, _| None)
}

// Model Exchange. Each function checks, in this order, the interface type and the state (so
// that an illegal call is refused as such whatever it passes), the array length against the
// model's, then the pointers; nothing is written before every check has passed.

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn enter_event_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    const F: &str = "fmi2EnterEventMode";
    call::<M>(c, F, |inst| {
        inst.require_in(F, ME, machine::ENTER_EVENT_MODE)?;
        inst.enter_event_mode();
        Ok(FMI2_OK)
    })
}

/// The arm has no discrete states, so an event changes nothing: every flag false.
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn new_discrete_states<M: Model>(
    c: Fmi2Component,
    event_info: *mut Fmi2EventInfo,
) -> Fmi2Status {
    const F: &str = "fmi2NewDiscreteStates";
    call::<M>(c, F, |inst| {
        inst.require_in(F, ME, machine::NEW_DISCRETE_STATES)?;
        let info = out_arg(F, "fmi2eventInfo", event_info)?;
        *info = Fmi2EventInfo {
            new_discrete_states_needed: FMI2_FALSE,
            terminate_simulation: FMI2_FALSE,
            nominals_of_continuous_states_changed: FMI2_FALSE,
            values_of_continuous_states_changed: FMI2_FALSE,
            next_event_time_defined: FMI2_FALSE,
            next_event_time: 0.0,
        };
        Ok(FMI2_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn enter_continuous_time_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    const F: &str = "fmi2EnterContinuousTimeMode";
    call::<M>(c, F, |inst| {
        inst.require_in(F, ME, machine::ENTER_CONTINUOUS_TIME_MODE)?;
        inst.enter_continuous_time_mode();
        Ok(FMI2_OK)
    })
}

/// No step events and no request to stop: both out-arguments false
/// (`completedIntegratorStepNotNeeded="true"`, so a host may also never call it).
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn completed_integrator_step<M: Model>(
    c: Fmi2Component,
    _no_set_fmu_state_prior: Fmi2Boolean,
    enter_event_mode: *mut Fmi2Boolean,
    terminate_simulation: *mut Fmi2Boolean,
) -> Fmi2Status {
    const F: &str = "fmi2CompletedIntegratorStep";
    call::<M>(c, F, |inst| {
        inst.require_in(F, ME, machine::COMPLETED_INTEGRATOR_STEP)?;
        let event = out_arg(F, "enterEventMode", enter_event_mode)?;
        let terminate = out_arg(F, "terminateSimulation", terminate_simulation)?;
        *event = FMI2_FALSE;
        *terminate = FMI2_FALSE;
        Ok(FMI2_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_time<M: Model>(c: Fmi2Component, time: Fmi2Real) -> Fmi2Status {
    const F: &str = "fmi2SetTime";
    call::<M>(c, F, |inst| {
        inst.require_in(F, ME, machine::SET_TIME)?;
        ok(inst.set_time(time))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_continuous_states<M: Model>(
    c: Fmi2Component,
    x: *const Fmi2Real,
    nx: usize,
) -> Fmi2Status {
    const F: &str = "fmi2SetContinuousStates";
    call::<M>(c, F, |inst| {
        inst.require_in(F, ME, machine::SET_CONTINUOUS_STATES)?;
        inst.check_nx(F, nx)?;
        let x = input_slice(F, "x[]", x, nx)?;
        ok(inst.set_continuous_states(x))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_derivatives<M: Model>(
    c: Fmi2Component,
    derivatives: *mut Fmi2Real,
    nx: usize,
) -> Fmi2Status {
    const F: &str = "fmi2GetDerivatives";
    call::<M>(c, F, |inst| {
        inst.require_in(F, ME, machine::GET_DERIVATIVES)?;
        inst.check_nx(F, nx)?;
        let out = output_slice(F, "derivatives[]", derivatives, nx)?;
        ok(inst.get_derivatives(out))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_event_indicators<M: Model>(
    c: Fmi2Component,
    indicators: *mut Fmi2Real,
    ni: usize,
) -> Fmi2Status {
    const F: &str = "fmi2GetEventIndicators";
    call::<M>(c, F, |inst| {
        inst.require_in(F, ME, machine::GET_EVENT_INDICATORS)?;
        inst.check_nz(F, ni)?;
        output_slice(F, "eventIndicators[]", indicators, ni)?;
        Ok(FMI2_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_continuous_states<M: Model>(
    c: Fmi2Component,
    x: *mut Fmi2Real,
    nx: usize,
) -> Fmi2Status {
    const F: &str = "fmi2GetContinuousStates";
    call::<M>(c, F, |inst| {
        inst.require_in(F, ME, machine::GET_CONTINUOUS_STATES)?;
        inst.check_nx(F, nx)?;
        let out = output_slice(F, "x[]", x, nx)?;
        inst.get_continuous_states(out);
        Ok(FMI2_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_nominals_of_continuous_states<M: Model>(
    c: Fmi2Component,
    x_nominal: *mut Fmi2Real,
    nx: usize,
) -> Fmi2Status {
    const F: &str = "fmi2GetNominalsOfContinuousStates";
    call::<M>(c, F, |inst| {
        inst.require_in(F, ME, machine::GET_NOMINALS_OF_CONTINUOUS_STATES)?;
        inst.check_nx(F, nx)?;
        let out = output_slice(F, "x_nominal[]", x_nominal, nx)?;
        inst.get_nominals(out);
        Ok(FMI2_OK)
    })
}
