//! The C boundary: every exported `fmi3*` function lands here. Each one validates its
//! pointers and array lengths, turns them into slices and runs the instance method through
//! the shared call driver (`fmu_model::boundary`): a panic barrier that maps the outcome to a
//! status (an `fmi3Error` moves the instance to Terminated, a panic to the fatal state, as
//! the standard prescribes).

use std::ffi::c_char;

use fmu_model::boundary::{
    self as b, c_text, c_texts, check_array, guarded, input_slice, install_panic_hook, ok, out_arg,
    output_slice,
};
use fmu_model::{Model, LOG_ERROR};

use super::instance::{
    CallResult, Failure, Instance, Logger, Snapshot, VariableKind, STATE_FIELDS,
};
use super::machine::{self, MachineState};
use crate::abi::*;
use fmu_model::shared::Interface;
use model_description::table::ModelTable;

const CS: Interface = Interface::CoSimulation;
const ME: Interface = Interface::ModelExchange;

/// Runs one FMI call on a live instance of model `M`; anything else gets `fmi3Error`.
fn call<M: Model>(
    c: Fmi3Instance,
    function: &'static str,
    body: impl FnOnce(&mut Instance<M>) -> CallResult<Fmi3Status>,
) -> Fmi3Status {
    b::call::<Instance<M>>(c, function, body)
}

/// Every variable of our models is a scalar, so a call names exactly one value per value
/// reference; `nValues` must say so (the standard passes it for exactly this check).
fn check_n_values<M: Model>(
    function: &str,
    n_value_references: usize,
    n_values: usize,
) -> CallResult {
    if n_values == n_value_references {
        return Ok(());
    }
    Err(Failure::error(format!(
        "{function}: nValues = {n_values}, but the {n_value_references} value reference(s) name {n_value_references} value(s) (every variable of {} is a scalar)",
        M::table().model_identifier
    )))
}

pub fn version() -> *const c_char {
    c"3.0".as_ptr()
}

/// What both instantiation functions check (a name, the token of this build) and then
/// whatever `more` checks of the interface type's own arguments; an instance of `interface`,
/// or NULL with the reason logged.
///
/// # Safety
/// A non-NULL `instance_name` or `instantiation_token` must be a NUL-terminated string (the
/// host's promise).
#[allow(clippy::too_many_arguments)]
unsafe fn instantiate_checked<M: Model>(
    f: &'static str,
    interface: Interface,
    instance_name: Fmi3String,
    instantiation_token: Fmi3String,
    logging_on: Fmi3Boolean,
    instance_environment: Fmi3InstanceEnvironment,
    log_message: Fmi3LogMessageCallback,
    more: impl FnOnce(&ModelTable) -> Result<(), String>,
) -> Fmi3Instance {
    install_panic_hook();
    let created = guarded(|| {
        let table = M::table();
        let display_name = c_text(instance_name).unwrap_or_default();
        let logger = Logger::new(
            table,
            log_message,
            instance_environment,
            display_name.clone(),
            logging_on != FMI3_FALSE,
        );
        let refuse = |message: String| {
            logger.emit(FMI3_ERROR, LOG_ERROR, &message);
            std::ptr::null_mut()
        };
        if display_name.trim().is_empty() {
            return refuse(format!(
                "{f}: instanceName is NULL, empty or only white space"
            ));
        }
        let expected = table.guid();
        match c_text(instantiation_token) {
            Some(token) if token == expected => {}
            Some(token) => {
                return refuse(format!(
                    "{f}: instantiationToken \"{token}\" does not match this FMU's \"{expected}\" (the model description and the binary are from different builds)"
                ))
            }
            None => return refuse(format!("{f}: instantiationToken is NULL")),
        }
        if let Err(message) = more(table) {
            return refuse(message);
        }
        b::create(Instance::<M>::new(logger, interface))
    });
    created.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// Called by an FMI host with the arguments of `fmi3InstantiateCoSimulation`.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: Model>(
    instance_name: Fmi3String,
    instantiation_token: Fmi3String,
    _resource_path: Fmi3String,
    _visible: Fmi3Boolean,
    logging_on: Fmi3Boolean,
    event_mode_used: Fmi3Boolean,
    _early_return_allowed: Fmi3Boolean,
    required_intermediate_variables: *const Fmi3ValueReference,
    n_required_intermediate_variables: usize,
    instance_environment: Fmi3InstanceEnvironment,
    log_message: Fmi3LogMessageCallback,
    _intermediate_update: Fmi3IntermediateUpdateCallback,
) -> Fmi3Instance {
    let f = "fmi3InstantiateCoSimulation";
    instantiate_checked::<M>(
        f,
        CS,
        instance_name,
        instantiation_token,
        logging_on,
        instance_environment,
        log_message,
        |table| {
            if event_mode_used != FMI3_FALSE {
                return Err(format!(
                    "{f}: eventModeUsed = true, but {} has no Event Mode (hasEventMode=\"false\")",
                    table.model_identifier
                ));
            }
            if n_required_intermediate_variables > 0 {
                // SAFETY: the host's array of that length, checked before it is read.
                let vrs = unsafe {
                    input_slice(
                        f,
                        "requiredIntermediateVariables[]",
                        required_intermediate_variables,
                        n_required_intermediate_variables,
                    )
                }
                .map_err(|e| e.message)?;
                return Err(format!(
                    "{f}: requiredIntermediateVariables names value reference {}, but {} has no intermediate variables (providesIntermediateUpdate=\"false\")",
                    vrs[0], table.model_identifier
                ));
            }
            Ok(())
        },
    )
}

/// `fmi3InstantiateModelExchange`: an instance for a model whose table offers Model Exchange,
/// else no instance and a message saying why, as for any interface type not implemented.
///
/// # Safety
/// Called by an FMI host with the arguments of `fmi3InstantiateModelExchange`.
pub unsafe fn instantiate_model_exchange<M: Model>(
    instance_name: Fmi3String,
    instantiation_token: Fmi3String,
    _resource_path: Fmi3String,
    _visible: Fmi3Boolean,
    logging_on: Fmi3Boolean,
    instance_environment: Fmi3InstanceEnvironment,
    log_message: Fmi3LogMessageCallback,
) -> Fmi3Instance {
    let f = "fmi3InstantiateModelExchange";
    if M::table().model_exchange().is_none() {
        return instantiate_other::<M>(
            f,
            "Model Exchange",
            instance_name,
            instance_environment,
            log_message,
        );
    }
    instantiate_checked::<M>(
        f,
        ME,
        instance_name,
        instantiation_token,
        logging_on,
        instance_environment,
        log_message,
        |_| Ok(()),
    )
}

/// The instantiation function of an interface type this FMU does not implement: no instance,
/// and a message saying why.
///
/// # Safety
/// A non-NULL `instance_name` must be a NUL-terminated string (the host's promise).
pub unsafe fn instantiate_other<M: Model>(
    function: &'static str,
    interface: &str,
    instance_name: Fmi3String,
    instance_environment: Fmi3InstanceEnvironment,
    log_message: Fmi3LogMessageCallback,
) -> Fmi3Instance {
    install_panic_hook();
    let _ = guarded(|| {
        let table = M::table();
        let name = c_text(instance_name).unwrap_or_default();
        let logger = Logger::new(table, log_message, instance_environment, name, false);
        logger.emit(
            FMI3_ERROR,
            LOG_ERROR,
            &format!(
                "{function}: {} does not implement {interface} (its modelDescription.xml has no <{}> element)",
                table.model_identifier,
                interface.replace(' ', "")
            ),
        );
    });
    std::ptr::null_mut()
}

/// # Safety
/// Called by an FMI host; `c` is validated against the live instances before use.
pub unsafe fn free_instance<M: Model>(c: Fmi3Instance) {
    b::destroy::<Instance<M>>(c)
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_debug_logging<M: Model>(
    c: Fmi3Instance,
    on: Fmi3Boolean,
    n: usize,
    categories: *const Fmi3String,
) -> Fmi3Status {
    call::<M>(c, "fmi3SetDebugLogging", |inst| {
        let f = "fmi3SetDebugLogging";
        inst.require(f, machine::SET_DEBUG_LOGGING)?;
        let list = c_texts(f, "categories", categories, n)?;
        let table = inst.table();
        ok(inst.logger.set_categories(table, on != FMI3_FALSE, &list))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn enter_initialization_mode<M: Model>(
    c: Fmi3Instance,
    _tolerance_defined: Fmi3Boolean,
    _tolerance: Fmi3Float64,
    start_time: Fmi3Float64,
    stop_time_defined: Fmi3Boolean,
    stop_time: Fmi3Float64,
) -> Fmi3Status {
    call::<M>(c, "fmi3EnterInitializationMode", |inst| {
        // The tolerance has no use: the integrator's accuracy is fixed by design (a
        // Co-Simulation FMU "might ignore this argument").
        let stop = (stop_time_defined != FMI3_FALSE).then_some(stop_time);
        ok(inst.enter_initialization_mode(start_time, stop))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn exit_initialization_mode<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    call::<M>(c, "fmi3ExitInitializationMode", |inst| {
        ok(inst.exit_initialization_mode())
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn enter_event_mode<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    call::<M>(c, "fmi3EnterEventMode", |inst| {
        if inst.interface == ME {
            inst.require_in("fmi3EnterEventMode", ME, machine::ENTER_EVENT_MODE)?;
            inst.enter_event_mode();
            return Ok(FMI3_OK);
        }
        Err(Failure::error(format!(
            "fmi3EnterEventMode: {} has no Event Mode (hasEventMode=\"false\"), and instance \"{}\" was instantiated with eventModeUsed = false",
            inst.table().model_identifier,
            inst.logger.display_name
        )))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn terminate<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    call::<M>(c, "fmi3Terminate", |inst| ok(inst.terminate()))
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn reset<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    call::<M>(c, "fmi3Reset", |inst| ok(inst.reset()))
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_float64<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *mut Fmi3Float64,
    n_values: usize,
) -> Fmi3Status {
    call::<M>(c, "fmi3GetFloat64", |inst| {
        let f = "fmi3GetFloat64";
        inst.require(f, machine::GET_VALUES)?;
        let vrs = input_slice(f, "valueReferences[]", vr, nvr)?;
        let out = output_slice(f, "values[]", values, n_values)?;
        check_n_values::<M>(f, nvr, n_values)?;
        ok(inst.get_float64(vrs, out))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_int32<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *mut Fmi3Int32,
    n_values: usize,
) -> Fmi3Status {
    call::<M>(c, "fmi3GetInt32", |inst| {
        let f = "fmi3GetInt32";
        inst.require(f, machine::GET_VALUES)?;
        let vrs = input_slice(f, "valueReferences[]", vr, nvr)?;
        let out = output_slice(f, "values[]", values, n_values)?;
        check_n_values::<M>(f, nvr, n_values)?;
        ok(inst.get_int32(vrs, out))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_boolean<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *mut Fmi3Boolean,
    n_values: usize,
) -> Fmi3Status {
    call::<M>(c, "fmi3GetBoolean", |inst| {
        let f = "fmi3GetBoolean";
        inst.require(f, machine::GET_VALUES)?;
        let vrs = input_slice(f, "valueReferences[]", vr, nvr)?;
        let out = output_slice(f, "values[]", values, n_values)?;
        check_n_values::<M>(f, nvr, n_values)?;
        ok(inst.get_boolean(vrs, out))
    })
}

/// `fmi3Get{VariableType}` of a type no variable of the model has (every integer type but
/// Int32, Float32, String): checked like the others, then every value reference is unknown.
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_other<M: Model, T>(
    c: Fmi3Instance,
    function: &'static str,
    kind: VariableKind,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *mut T,
    n_values: usize,
) -> Fmi3Status {
    call::<M>(c, function, |inst| {
        inst.require(function, machine::GET_VALUES)?;
        let vrs = input_slice(function, "valueReferences[]", vr, nvr)?;
        output_slice(function, "values[]", values, n_values)?;
        check_n_values::<M>(function, nvr, n_values)?;
        ok(inst.no_variables_of(function, machine::GET_VALUES, kind, vrs))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_float64<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *const Fmi3Float64,
    n_values: usize,
) -> Fmi3Status {
    call::<M>(c, "fmi3SetFloat64", |inst| {
        let f = "fmi3SetFloat64";
        inst.require(f, machine::SET_VALUES)?;
        let vrs = input_slice(f, "valueReferences[]", vr, nvr)?;
        let values = input_slice(f, "values[]", values, n_values)?;
        check_n_values::<M>(f, nvr, n_values)?;
        ok(inst.set_float64(vrs, values))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_int32<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *const Fmi3Int32,
    n_values: usize,
) -> Fmi3Status {
    call::<M>(c, "fmi3SetInt32", |inst| {
        let f = "fmi3SetInt32";
        inst.require(f, machine::SET_VALUES)?;
        let vrs = input_slice(f, "valueReferences[]", vr, nvr)?;
        let values = input_slice(f, "values[]", values, n_values)?;
        check_n_values::<M>(f, nvr, n_values)?;
        ok(inst.set_int32(vrs, values))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_boolean<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *const Fmi3Boolean,
    n_values: usize,
) -> Fmi3Status {
    call::<M>(c, "fmi3SetBoolean", |inst| {
        let f = "fmi3SetBoolean";
        inst.require(f, machine::SET_VALUES)?;
        let vrs = input_slice(f, "valueReferences[]", vr, nvr)?;
        let values = input_slice(f, "values[]", values, n_values)?;
        check_n_values::<M>(f, nvr, n_values)?;
        ok(inst.set_boolean(vrs, values))
    })
}

/// `fmi3Set{VariableType}` of a type no variable of the model has.
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_other<M: Model, T>(
    c: Fmi3Instance,
    function: &'static str,
    kind: VariableKind,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *const T,
    n_values: usize,
) -> Fmi3Status {
    call::<M>(c, function, |inst| {
        inst.require(function, machine::SET_VALUES)?;
        let vrs = input_slice(function, "valueReferences[]", vr, nvr)?;
        input_slice(function, "values[]", values, n_values)?;
        check_n_values::<M>(function, nvr, n_values)?;
        ok(inst.no_variables_of(function, machine::SET_VALUES, kind, vrs))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_binary<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    value_sizes: *mut usize,
    values: *mut Fmi3Binary,
    n_values: usize,
) -> Fmi3Status {
    let f = "fmi3GetBinary";
    call::<M>(c, f, |inst| {
        inst.require(f, machine::GET_VALUES)?;
        let vrs = input_slice(f, "valueReferences[]", vr, nvr)?;
        output_slice(f, "valueSizes[]", value_sizes, n_values)?;
        output_slice(f, "values[]", values, n_values)?;
        check_n_values::<M>(f, nvr, n_values)?;
        ok(inst.no_variables_of(f, machine::GET_VALUES, VariableKind::Binary, vrs))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_binary<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    value_sizes: *const usize,
    values: *const Fmi3Binary,
    n_values: usize,
) -> Fmi3Status {
    let f = "fmi3SetBinary";
    call::<M>(c, f, |inst| {
        inst.require(f, machine::SET_VALUES)?;
        let vrs = input_slice(f, "valueReferences[]", vr, nvr)?;
        input_slice(f, "valueSizes[]", value_sizes, n_values)?;
        input_slice(f, "values[]", values, n_values)?;
        check_n_values::<M>(f, nvr, n_values)?;
        ok(inst.no_variables_of(f, machine::SET_VALUES, VariableKind::Binary, vrs))
    })
}

/// `fmi3GetClock` and `fmi3SetClock`: legal only in Event Mode (of a Model Exchange instance
/// here), and about clocks, of which the models have none.
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn clock_values<M: Model>(
    c: Fmi3Instance,
    function: &'static str,
    vr: *const Fmi3ValueReference,
    nvr: usize,
) -> Fmi3Status {
    call::<M>(c, function, |inst| {
        inst.require(function, machine::CLOCK_VALUES)?;
        let vrs = input_slice(function, "valueReferences[]", vr, nvr)?;
        ok(inst.no_variables_of(function, machine::CLOCK_VALUES, VariableKind::Clock, vrs))
    })
}

/// The interval and shift functions of clocks (`fmi3{Get,Set}{Interval,Shift}{Decimal,
/// Fraction}`): legal in Initialization Mode (and Event Mode), and about clocks, of which
/// this FMU has none. The value arrays are never touched.
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn clock_timing<M: Model>(
    c: Fmi3Instance,
    function: &'static str,
    vr: *const Fmi3ValueReference,
    nvr: usize,
) -> Fmi3Status {
    call::<M>(c, function, |inst| {
        let legal = MachineState::InitializationMode.bit();
        inst.require(function, legal)?;
        let vrs = input_slice(function, "valueReferences[]", vr, nvr)?;
        ok(inst.no_variables_of(function, legal, VariableKind::Clock, vrs))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_number_of_variable_dependencies<M: Model>(
    c: Fmi3Instance,
    _vr: Fmi3ValueReference,
    _n_dependencies: *mut usize,
) -> Fmi3Status {
    variable_dependencies::<M>(c, "fmi3GetNumberOfVariableDependencies")
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
#[allow(clippy::too_many_arguments)]
pub unsafe fn get_variable_dependencies<M: Model>(
    c: Fmi3Instance,
    _dependent: Fmi3ValueReference,
    _element_indices_of_dependent: *mut usize,
    _independents: *mut Fmi3ValueReference,
    _element_indices_of_independents: *mut usize,
    _dependency_kinds: *mut Fmi3DependencyKind,
    _n_dependencies: usize,
) -> Fmi3Status {
    variable_dependencies::<M>(c, "fmi3GetVariableDependencies")
}

fn variable_dependencies<M: Model>(c: Fmi3Instance, function: &'static str) -> Fmi3Status {
    call::<M>(c, function, |inst| {
        inst.require(function, machine::VARIABLE_DEPENDENCIES)?;
        Err(Failure::error(format!(
            "{function}: {} does not provide per-element dependencies (providesPerElementDependencies=\"false\"); ModelStructure in its modelDescription.xml lists them",
            M::table().model_identifier
        )))
    })
}

/// The FMU state `state` names, if it is a live one of model `M`.
fn snapshot_ptr<M: Model>(function: &str, state: Fmi3FmuState) -> CallResult<*mut Snapshot<M>> {
    b::state_ptr(function, "FMUState", M::table().model_identifier, state)
}

/// # Safety
/// `slot` must be non-NULL and point to a writable `fmi3FMUState` (checked by the caller).
unsafe fn store_snapshot<M: Model>(
    function: &str,
    slot: *mut Fmi3FmuState,
    snapshot: Snapshot<M>,
) -> CallResult {
    b::store_state(
        function,
        "FMUState",
        M::table().model_identifier,
        slot,
        snapshot,
    )
}

fn check_slot(function: &str, slot: *mut Fmi3FmuState) -> CallResult {
    check_array(function, "FMUState", slot.cast_const(), 1)
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_fmu_state<M: Model>(c: Fmi3Instance, state: *mut Fmi3FmuState) -> Fmi3Status {
    call::<M>(c, "fmi3GetFMUState", |inst| {
        inst.require("fmi3GetFMUState", machine::FMU_STATE_CALLS)?;
        check_slot("fmi3GetFMUState", state)?;
        ok(store_snapshot("fmi3GetFMUState", state, inst.snapshot()))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_fmu_state<M: Model>(c: Fmi3Instance, state: Fmi3FmuState) -> Fmi3Status {
    call::<M>(c, "fmi3SetFMUState", |inst| {
        inst.require("fmi3SetFMUState", machine::FMU_STATE_CALLS)?;
        let ptr = snapshot_ptr::<M>("fmi3SetFMUState", state)?;
        ok(inst.restore("fmi3SetFMUState", &*ptr))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn free_fmu_state<M: Model>(c: Fmi3Instance, state: *mut Fmi3FmuState) -> Fmi3Status {
    call::<M>(c, "fmi3FreeFMUState", |inst| {
        inst.require("fmi3FreeFMUState", machine::FMU_STATE_CALLS)?;
        check_slot("fmi3FreeFMUState", state)?;
        ok(b::free_state::<Snapshot<M>>(
            "fmi3FreeFMUState",
            "FMUState",
            M::table().model_identifier,
            state,
        ))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: Fmi3Instance,
    state: Fmi3FmuState,
    size: *mut usize,
) -> Fmi3Status {
    let f = "fmi3SerializedFMUStateSize";
    call::<M>(c, f, |inst| {
        inst.require(f, machine::FMU_STATE_CALLS)?;
        let ptr = snapshot_ptr::<M>(f, state)?;
        let out = out_arg(f, "size", size)?;
        *out = (*ptr).serialize(&STATE_FIELDS).len();
        Ok(FMI3_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: Fmi3Instance,
    state: Fmi3FmuState,
    bytes: *mut Fmi3Byte,
    size: usize,
) -> Fmi3Status {
    let f = "fmi3SerializeFMUState";
    call::<M>(c, f, |inst| {
        inst.require(f, machine::FMU_STATE_CALLS)?;
        let ptr = snapshot_ptr::<M>(f, state)?;
        let data = (*ptr).serialize(&STATE_FIELDS);
        if size != data.len() {
            return Err(Failure::error(format!(
                "{f}: size = {size}, but the serialized state is {} bytes (ask fmi3SerializedFMUStateSize)",
                data.len()
            )));
        }
        let out = output_slice(f, "serializedState", bytes, size)?;
        out.copy_from_slice(&data);
        Ok(FMI3_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: Fmi3Instance,
    bytes: *const Fmi3Byte,
    size: usize,
    state: *mut Fmi3FmuState,
) -> Fmi3Status {
    let f = "fmi3DeserializeFMUState";
    call::<M>(c, f, |inst| {
        inst.require(f, machine::FMU_STATE_CALLS)?;
        check_slot(f, state)?;
        let raw = input_slice(f, "serializedState", bytes, size)?;
        let snapshot = Snapshot::<M>::deserialize(raw, &STATE_FIELDS)
            .map_err(|e| Failure::error(format!("{f}: {e}")))?;
        ok(store_snapshot(f, state, snapshot))
    })
}

/// `fmi3GetDirectionalDerivative` and `fmi3GetAdjointDerivative`.
///
/// # Safety
/// Called by an FMI host; no pointer is dereferenced.
pub unsafe fn partial_derivative<M: Model>(c: Fmi3Instance, function: &'static str) -> Fmi3Status {
    call::<M>(c, function, |inst| {
        inst.require(function, machine::PARTIAL_DERIVATIVES)?;
        let capability = if function == "fmi3GetAdjointDerivative" {
            "providesAdjointDerivatives"
        } else {
            "providesDirectionalDerivatives"
        };
        Err(Failure::error(format!(
            "{function}: {} provides no partial derivatives ({capability}=\"false\")",
            M::table().model_identifier
        )))
    })
}

/// `fmi3EnterConfigurationMode` and `fmi3ExitConfigurationMode`.
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn configuration_mode<M: Model>(c: Fmi3Instance, function: &'static str) -> Fmi3Status {
    call::<M>(c, function, |inst| {
        if function == "fmi3ExitConfigurationMode" {
            // Legal only in (Re)Configuration Mode, which is never entered.
            inst.require(function, 0)?;
        }
        Err(Failure::error(format!(
            "{function}: {} has no structural parameters, so no Configuration Mode",
            M::table().model_identifier
        )))
    })
}

/// `fmi3EvaluateDiscreteStates`, legal only in Event Mode.
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn evaluate_discrete_states<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    call::<M>(c, "fmi3EvaluateDiscreteStates", |inst| {
        ok(inst.require("fmi3EvaluateDiscreteStates", machine::EVENT_MODE_ONLY))
    })
}

/// Event Mode (only a Model Exchange instance gets there): the arm has no discrete states, so
/// every flag is false.
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn update_discrete_states<M: Model>(
    c: Fmi3Instance,
    discrete_states_need_update: *mut Fmi3Boolean,
    terminate_simulation: *mut Fmi3Boolean,
    nominals_changed: *mut Fmi3Boolean,
    values_changed: *mut Fmi3Boolean,
    next_event_time_defined: *mut Fmi3Boolean,
    next_event_time: *mut Fmi3Float64,
) -> Fmi3Status {
    let f = "fmi3UpdateDiscreteStates";
    call::<M>(c, f, |inst| {
        // Co-Simulation's Event Mode has this call too, so a Co-Simulation instance is told
        // its state (it never has Event Mode), not that the call is of another interface.
        inst.require(f, machine::UPDATE_DISCRETE_STATES)?;
        let flags = [
            out_arg(f, "discreteStatesNeedUpdate", discrete_states_need_update)?,
            out_arg(f, "terminateSimulation", terminate_simulation)?,
            out_arg(f, "nominalsOfContinuousStatesChanged", nominals_changed)?,
            out_arg(f, "valuesOfContinuousStatesChanged", values_changed)?,
            out_arg(f, "nextEventTimeDefined", next_event_time_defined)?,
        ];
        let time = out_arg(f, "nextEventTime", next_event_time)?;
        for flag in flags {
            *flag = FMI3_FALSE;
        }
        *time = 0.0;
        Ok(FMI3_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn enter_step_mode<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    // Legal only in Event Mode: after initialization the instance is already in Step Mode.
    call::<M>(c, "fmi3EnterStepMode", |inst| {
        ok(inst.require_in("fmi3EnterStepMode", CS, machine::EVENT_MODE_ONLY))
    })
}

/// # Safety
/// Called by an FMI host; no pointer is dereferenced.
pub unsafe fn get_output_derivatives<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    let f = "fmi3GetOutputDerivatives";
    call::<M>(c, f, |inst| {
        inst.require_in(f, CS, machine::GET_OUTPUT_DERIVATIVES)?;
        Err(Failure::error(format!(
            "{f}: {} provides no output derivatives (maxOutputDerivativeOrder=\"0\")",
            M::table().model_identifier
        )))
    })
}

/// Steps to exactly `currentCommunicationPoint + communicationStepSize`. The out-arguments
/// are checked before the step (none may be NULL) and always written: on success no event,
/// no request to terminate, no early return and `lastSuccessfulTime` the end of the step; on
/// a failure the same flags and the time the instance still is at.
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    c: Fmi3Instance,
    current_communication_point: Fmi3Float64,
    communication_step_size: Fmi3Float64,
    _no_set_fmu_state_prior_to_current_point: Fmi3Boolean,
    event_handling_needed: *mut Fmi3Boolean,
    terminate_simulation: *mut Fmi3Boolean,
    early_return: *mut Fmi3Boolean,
    last_successful_time: *mut Fmi3Float64,
) -> Fmi3Status {
    let f = "fmi3DoStep";
    call::<M>(c, f, |inst| {
        inst.require_in(f, CS, machine::DO_STEP)?;
        let event = out_arg(f, "eventHandlingNeeded", event_handling_needed)?;
        let terminate = out_arg(f, "terminateSimulation", terminate_simulation)?;
        let early = out_arg(f, "earlyReturn", early_return)?;
        let last = out_arg(f, "lastSuccessfulTime", last_successful_time)?;
        let result = inst.do_step(current_communication_point, communication_step_size);
        *event = FMI3_FALSE;
        *terminate = FMI3_FALSE;
        *early = FMI3_FALSE;
        *last = match result {
            Ok(end) => end,
            Err(_) => inst.time(),
        };
        result.map(|_| FMI3_OK)
    })
}

// Model Exchange. Each function checks, in this order, the interface type and the state (so
// that an illegal call is refused as such whatever it passes), the array length against the
// model's, then the pointers; nothing is written before every check has passed.

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn enter_continuous_time_mode<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    let f = "fmi3EnterContinuousTimeMode";
    call::<M>(c, f, |inst| {
        inst.require_in(f, ME, machine::ENTER_CONTINUOUS_TIME_MODE)?;
        inst.enter_continuous_time_mode();
        Ok(FMI3_OK)
    })
}

/// No step events and no request to stop (`needsCompletedIntegratorStep="false"`).
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn completed_integrator_step<M: Model>(
    c: Fmi3Instance,
    _no_set_fmu_state_prior: Fmi3Boolean,
    enter_event_mode: *mut Fmi3Boolean,
    terminate_simulation: *mut Fmi3Boolean,
) -> Fmi3Status {
    let f = "fmi3CompletedIntegratorStep";
    call::<M>(c, f, |inst| {
        inst.require_in(f, ME, machine::COMPLETED_INTEGRATOR_STEP)?;
        let event = out_arg(f, "enterEventMode", enter_event_mode)?;
        let terminate = out_arg(f, "terminateSimulation", terminate_simulation)?;
        *event = FMI3_FALSE;
        *terminate = FMI3_FALSE;
        Ok(FMI3_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_time<M: Model>(c: Fmi3Instance, time: Fmi3Float64) -> Fmi3Status {
    let f = "fmi3SetTime";
    call::<M>(c, f, |inst| {
        inst.require_in(f, ME, machine::SET_TIME)?;
        ok(inst.set_time(time))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn set_continuous_states<M: Model>(
    c: Fmi3Instance,
    states: *const Fmi3Float64,
    n: usize,
) -> Fmi3Status {
    let f = "fmi3SetContinuousStates";
    call::<M>(c, f, |inst| {
        inst.require_in(f, ME, machine::SET_CONTINUOUS_STATES)?;
        inst.check_nx(f, n)?;
        let x = input_slice(f, "continuousStates[]", states, n)?;
        ok(inst.set_continuous_states(x))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_continuous_state_derivatives<M: Model>(
    c: Fmi3Instance,
    derivatives: *mut Fmi3Float64,
    n: usize,
) -> Fmi3Status {
    let f = "fmi3GetContinuousStateDerivatives";
    call::<M>(c, f, |inst| {
        inst.require_in(f, ME, machine::EVALUATE_MODEL)?;
        inst.check_nx(f, n)?;
        let out = output_slice(f, "derivatives[]", derivatives, n)?;
        ok(inst.get_derivatives(out))
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_event_indicators<M: Model>(
    c: Fmi3Instance,
    indicators: *mut Fmi3Float64,
    n: usize,
) -> Fmi3Status {
    let f = "fmi3GetEventIndicators";
    call::<M>(c, f, |inst| {
        inst.require_in(f, ME, machine::EVALUATE_MODEL)?;
        inst.check_nz(f, n)?;
        output_slice(f, "eventIndicators[]", indicators, n)?;
        Ok(FMI3_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_continuous_states<M: Model>(
    c: Fmi3Instance,
    states: *mut Fmi3Float64,
    n: usize,
) -> Fmi3Status {
    let f = "fmi3GetContinuousStates";
    call::<M>(c, f, |inst| {
        inst.require_in(f, ME, machine::EVALUATE_MODEL)?;
        inst.check_nx(f, n)?;
        let out = output_slice(f, "continuousStates[]", states, n)?;
        inst.get_continuous_states(out);
        Ok(FMI3_OK)
    })
}

/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_nominals_of_continuous_states<M: Model>(
    c: Fmi3Instance,
    nominals: *mut Fmi3Float64,
    n: usize,
) -> Fmi3Status {
    let f = "fmi3GetNominalsOfContinuousStates";
    call::<M>(c, f, |inst| {
        inst.require_in(f, ME, machine::EVALUATE_MODEL)?;
        inst.check_nx(f, n)?;
        let out = output_slice(f, "nominals[]", nominals, n)?;
        inst.get_nominals(out);
        Ok(FMI3_OK)
    })
}

/// `fmi3GetNumberOfContinuousStates` and `fmi3GetNumberOfEventIndicators`: the numbers the
/// arrays of the calls above must have (fixed: the models have no structural parameters).
///
/// # Safety
/// Called by an FMI host; every pointer is validated before use.
pub unsafe fn get_number_of<M: Model>(
    c: Fmi3Instance,
    function: &'static str,
    n: *mut usize,
) -> Fmi3Status {
    call::<M>(c, function, |inst| {
        inst.require_in(function, ME, machine::GET_NUMBERS)?;
        let out = out_arg(function, "n", n)?;
        *out = if function == "fmi3GetNumberOfContinuousStates" {
            M::continuous_state_count()
        } else {
            0
        };
        Ok(FMI3_OK)
    })
}

/// A function of Scheduled Execution, which no model implements, called on an instance.
///
/// # Safety
/// Called by an FMI host; no pointer is dereferenced.
pub unsafe fn other_interface<M: Model>(
    c: Fmi3Instance,
    function: &'static str,
    interface: &'static str,
) -> Fmi3Status {
    call::<M>(c, function, |inst| {
        Err(Failure::error(format!(
            "{function}: instance \"{}\" is a {} instance; {function} belongs to {interface}, which {} does not implement",
            inst.logger.display_name,
            inst.interface.name(),
            M::table().model_identifier
        )))
    })
}
