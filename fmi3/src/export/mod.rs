//! A generic implementation of the FMI 3.0 Co-Simulation interface, and of Model Exchange
//! for a model whose table declares continuous states, over the shared [`fmu_model::Model`]
//! trait: the same models, variable tables and FMU-state format as the FMI 2.0 layer, behind
//! the FMI 3.0 C API.
//!
//! A model supplies its variable table and its behaviour; this layer supplies everything a
//! host relies on: the standard's state machine, validation of every pointer, array length
//! (`nValueReferences` and `nValues`) and value reference, logging through the host's
//! callback, FMU state capture and serialization, and a panic barrier at every entry point.
//! The `export_fmu!` macro emits the `fmi3*` symbols for one model in a cdylib crate.
//!
//! The variables are those of the table, typed as the FMI 3.0 description types them (Real as
//! Float64, Integer as Int32, Boolean as Boolean), plus the independent variable `time` at
//! [`model_description::table::ModelTable::time_value_reference`], which this layer serves.

mod entry;
mod instance;
pub mod machine;

pub use entry::*;
pub use instance::VariableKind;
pub use machine::MachineState;

/// Emits every function `fmi3Functions.h` declares, for one model type. Call it once, in a
/// crate whose only crate type is `cdylib`.
///
/// An FMU exports the functions of interface types it does not implement too (Scheduled
/// Execution always, Model Exchange for a model without it): the
/// standard (3.0.1 and later, section 2.5 "FMU Distribution") requires an FMU to implement
/// every function declared in `fmi3Functions.h`, "even if they are only needed for interface
/// types or optional capabilities that the FMU does not support", so that an importer can
/// resolve the whole API from any FMU (fmpy 0.3.32 does exactly that, and refuses a library
/// missing any of them). Those functions refuse every call with `fmi3Error` and a message,
/// and the instantiation functions of the other interface types return NULL. Nothing but
/// `fmi3*` functions is exported.
#[macro_export]
macro_rules! export_fmu {
    ($model:ty) => {
        const _: () = {
            use ::std::ffi::c_char;
            use $crate::abi::*;
            use $crate::export as ex;

            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const c_char {
                ex::version()
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                c: Fmi3Instance,
                on: Fmi3Boolean,
                n: usize,
                categories: *const Fmi3String,
            ) -> Fmi3Status {
                ex::set_debug_logging::<$model>(c, on, n, categories)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                name: Fmi3String,
                token: Fmi3String,
                resources: Fmi3String,
                visible: Fmi3Boolean,
                logging_on: Fmi3Boolean,
                environment: Fmi3InstanceEnvironment,
                log_message: Fmi3LogMessageCallback,
            ) -> Fmi3Instance {
                ex::instantiate_model_exchange::<$model>(
                    name,
                    token,
                    resources,
                    visible,
                    logging_on,
                    environment,
                    log_message,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[allow(clippy::too_many_arguments)]
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: Fmi3String,
                token: Fmi3String,
                resources: Fmi3String,
                visible: Fmi3Boolean,
                logging_on: Fmi3Boolean,
                event_mode_used: Fmi3Boolean,
                early_return_allowed: Fmi3Boolean,
                required: *const Fmi3ValueReference,
                n_required: usize,
                environment: Fmi3InstanceEnvironment,
                log_message: Fmi3LogMessageCallback,
                intermediate_update: Fmi3IntermediateUpdateCallback,
            ) -> Fmi3Instance {
                ex::instantiate_co_simulation::<$model>(
                    name,
                    token,
                    resources,
                    visible,
                    logging_on,
                    event_mode_used,
                    early_return_allowed,
                    required,
                    n_required,
                    environment,
                    log_message,
                    intermediate_update,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[allow(clippy::too_many_arguments)]
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                name: Fmi3String,
                token: Fmi3String,
                resources: Fmi3String,
                visible: Fmi3Boolean,
                logging_on: Fmi3Boolean,
                environment: Fmi3InstanceEnvironment,
                log_message: Fmi3LogMessageCallback,
                clock_update: Fmi3ClockUpdateCallback,
                lock: Fmi3LockPreemptionCallback,
                unlock: Fmi3UnlockPreemptionCallback,
            ) -> Fmi3Instance {
                ex::instantiate_other::<$model>(
                    "fmi3InstantiateScheduledExecution",
                    "Scheduled Execution",
                    name,
                    environment,
                    log_message,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: Fmi3Instance) {
                ex::free_instance::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: Fmi3Instance,
                tolerance_defined: Fmi3Boolean,
                tolerance: Fmi3Float64,
                start_time: Fmi3Float64,
                stop_time_defined: Fmi3Boolean,
                stop_time: Fmi3Float64,
            ) -> Fmi3Status {
                ex::enter_initialization_mode::<$model>(
                    c,
                    tolerance_defined,
                    tolerance,
                    start_time,
                    stop_time_defined,
                    stop_time,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: Fmi3Instance) -> Fmi3Status {
                ex::exit_initialization_mode::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterEventMode(c: Fmi3Instance) -> Fmi3Status {
                ex::enter_event_mode::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(c: Fmi3Instance) -> Fmi3Status {
                ex::terminate::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(c: Fmi3Instance) -> Fmi3Status {
                ex::reset::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat32(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3Float32,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_other::<$model, Fmi3Float32>(
                    c,
                    "fmi3GetFloat32",
                    ex::VariableKind::Float32,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat64(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3Float64,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_float64::<$model>(c, vr, nvr, values, n_values)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt8(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3Int8,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_other::<$model, Fmi3Int8>(
                    c,
                    "fmi3GetInt8",
                    ex::VariableKind::Int8,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt8(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3UInt8,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_other::<$model, Fmi3UInt8>(
                    c,
                    "fmi3GetUInt8",
                    ex::VariableKind::UInt8,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt16(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3Int16,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_other::<$model, Fmi3Int16>(
                    c,
                    "fmi3GetInt16",
                    ex::VariableKind::Int16,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt16(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3UInt16,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_other::<$model, Fmi3UInt16>(
                    c,
                    "fmi3GetUInt16",
                    ex::VariableKind::UInt16,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt32(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3Int32,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_int32::<$model>(c, vr, nvr, values, n_values)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt32(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3UInt32,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_other::<$model, Fmi3UInt32>(
                    c,
                    "fmi3GetUInt32",
                    ex::VariableKind::UInt32,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt64(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3Int64,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_other::<$model, Fmi3Int64>(
                    c,
                    "fmi3GetInt64",
                    ex::VariableKind::Int64,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt64(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3UInt64,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_other::<$model, Fmi3UInt64>(
                    c,
                    "fmi3GetUInt64",
                    ex::VariableKind::UInt64,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBoolean(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3Boolean,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_boolean::<$model>(c, vr, nvr, values, n_values)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetString(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3String,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_other::<$model, Fmi3String>(
                    c,
                    "fmi3GetString",
                    ex::VariableKind::String,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                value_sizes: *mut usize,
                values: *mut Fmi3Binary,
                n_values: usize,
            ) -> Fmi3Status {
                ex::get_binary::<$model>(c, vr, nvr, value_sizes, values, n_values)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetClock(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut Fmi3Clock,
            ) -> Fmi3Status {
                ex::clock_values::<$model>(c, "fmi3GetClock", vr, nvr)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat32(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3Float32,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_other::<$model, Fmi3Float32>(
                    c,
                    "fmi3SetFloat32",
                    ex::VariableKind::Float32,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat64(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3Float64,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_float64::<$model>(c, vr, nvr, values, n_values)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt8(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3Int8,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_other::<$model, Fmi3Int8>(
                    c,
                    "fmi3SetInt8",
                    ex::VariableKind::Int8,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt8(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3UInt8,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_other::<$model, Fmi3UInt8>(
                    c,
                    "fmi3SetUInt8",
                    ex::VariableKind::UInt8,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt16(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3Int16,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_other::<$model, Fmi3Int16>(
                    c,
                    "fmi3SetInt16",
                    ex::VariableKind::Int16,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt16(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3UInt16,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_other::<$model, Fmi3UInt16>(
                    c,
                    "fmi3SetUInt16",
                    ex::VariableKind::UInt16,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt32(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3Int32,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_int32::<$model>(c, vr, nvr, values, n_values)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt32(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3UInt32,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_other::<$model, Fmi3UInt32>(
                    c,
                    "fmi3SetUInt32",
                    ex::VariableKind::UInt32,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt64(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3Int64,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_other::<$model, Fmi3Int64>(
                    c,
                    "fmi3SetInt64",
                    ex::VariableKind::Int64,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt64(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3UInt64,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_other::<$model, Fmi3UInt64>(
                    c,
                    "fmi3SetUInt64",
                    ex::VariableKind::UInt64,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBoolean(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3Boolean,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_boolean::<$model>(c, vr, nvr, values, n_values)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetString(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3String,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_other::<$model, Fmi3String>(
                    c,
                    "fmi3SetString",
                    ex::VariableKind::String,
                    vr,
                    nvr,
                    values,
                    n_values,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                value_sizes: *const usize,
                values: *const Fmi3Binary,
                n_values: usize,
            ) -> Fmi3Status {
                ex::set_binary::<$model>(c, vr, nvr, value_sizes, values, n_values)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetClock(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                values: *const Fmi3Clock,
            ) -> Fmi3Status {
                ex::clock_values::<$model>(c, "fmi3SetClock", vr, nvr)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(
                c: Fmi3Instance,
                vr: Fmi3ValueReference,
                n_dependencies: *mut usize,
            ) -> Fmi3Status {
                ex::get_number_of_variable_dependencies::<$model>(c, vr, n_dependencies)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetVariableDependencies(
                c: Fmi3Instance,
                dependent: Fmi3ValueReference,
                element_indices_of_dependent: *mut usize,
                independents: *mut Fmi3ValueReference,
                element_indices_of_independents: *mut usize,
                dependency_kinds: *mut Fmi3DependencyKind,
                n_dependencies: usize,
            ) -> Fmi3Status {
                ex::get_variable_dependencies::<$model>(
                    c,
                    dependent,
                    element_indices_of_dependent,
                    independents,
                    element_indices_of_independents,
                    dependency_kinds,
                    n_dependencies,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(
                c: Fmi3Instance,
                state: *mut Fmi3FmuState,
            ) -> Fmi3Status {
                ex::get_fmu_state::<$model>(c, state)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(
                c: Fmi3Instance,
                state: Fmi3FmuState,
            ) -> Fmi3Status {
                ex::set_fmu_state::<$model>(c, state)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(
                c: Fmi3Instance,
                state: *mut Fmi3FmuState,
            ) -> Fmi3Status {
                ex::free_fmu_state::<$model>(c, state)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                c: Fmi3Instance,
                state: Fmi3FmuState,
                size: *mut usize,
            ) -> Fmi3Status {
                ex::serialized_fmu_state_size::<$model>(c, state, size)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                c: Fmi3Instance,
                state: Fmi3FmuState,
                bytes: *mut Fmi3Byte,
                size: usize,
            ) -> Fmi3Status {
                ex::serialize_fmu_state::<$model>(c, state, bytes, size)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: Fmi3Instance,
                bytes: *const Fmi3Byte,
                size: usize,
                state: *mut Fmi3FmuState,
            ) -> Fmi3Status {
                ex::deserialize_fmu_state::<$model>(c, bytes, size, state)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[allow(clippy::too_many_arguments)]
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
                c: Fmi3Instance,
                _unknowns: *const Fmi3ValueReference,
                _n_unknowns: usize,
                _knowns: *const Fmi3ValueReference,
                _n_knowns: usize,
                _seed: *const Fmi3Float64,
                _n_seed: usize,
                _sensitivity: *mut Fmi3Float64,
                _n_sensitivity: usize,
            ) -> Fmi3Status {
                ex::partial_derivative::<$model>(c, "fmi3GetDirectionalDerivative")
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[allow(clippy::too_many_arguments)]
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetAdjointDerivative(
                c: Fmi3Instance,
                _unknowns: *const Fmi3ValueReference,
                _n_unknowns: usize,
                _knowns: *const Fmi3ValueReference,
                _n_knowns: usize,
                _seed: *const Fmi3Float64,
                _n_seed: usize,
                _sensitivity: *mut Fmi3Float64,
                _n_sensitivity: usize,
            ) -> Fmi3Status {
                ex::partial_derivative::<$model>(c, "fmi3GetAdjointDerivative")
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterConfigurationMode(c: Fmi3Instance) -> Fmi3Status {
                ex::configuration_mode::<$model>(c, "fmi3EnterConfigurationMode")
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitConfigurationMode(c: Fmi3Instance) -> Fmi3Status {
                ex::configuration_mode::<$model>(c, "fmi3ExitConfigurationMode")
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalDecimal(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                _intervals: *mut Fmi3Float64,
                _qualifiers: *mut Fmi3IntervalQualifier,
            ) -> Fmi3Status {
                ex::clock_timing::<$model>(c, "fmi3GetIntervalDecimal", vr, nvr)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalFraction(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                _counters: *mut Fmi3UInt64,
                _resolutions: *mut Fmi3UInt64,
                _qualifiers: *mut Fmi3IntervalQualifier,
            ) -> Fmi3Status {
                ex::clock_timing::<$model>(c, "fmi3GetIntervalFraction", vr, nvr)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftDecimal(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                _shifts: *mut Fmi3Float64,
            ) -> Fmi3Status {
                ex::clock_timing::<$model>(c, "fmi3GetShiftDecimal", vr, nvr)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftFraction(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                _counters: *mut Fmi3UInt64,
                _resolutions: *mut Fmi3UInt64,
            ) -> Fmi3Status {
                ex::clock_timing::<$model>(c, "fmi3GetShiftFraction", vr, nvr)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalDecimal(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                _intervals: *const Fmi3Float64,
            ) -> Fmi3Status {
                ex::clock_timing::<$model>(c, "fmi3SetIntervalDecimal", vr, nvr)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalFraction(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                _counters: *const Fmi3UInt64,
                _resolutions: *const Fmi3UInt64,
            ) -> Fmi3Status {
                ex::clock_timing::<$model>(c, "fmi3SetIntervalFraction", vr, nvr)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftDecimal(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                _shifts: *const Fmi3Float64,
            ) -> Fmi3Status {
                ex::clock_timing::<$model>(c, "fmi3SetShiftDecimal", vr, nvr)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftFraction(
                c: Fmi3Instance,
                vr: *const Fmi3ValueReference,
                nvr: usize,
                _counters: *const Fmi3UInt64,
                _resolutions: *const Fmi3UInt64,
            ) -> Fmi3Status {
                ex::clock_timing::<$model>(c, "fmi3SetShiftFraction", vr, nvr)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(c: Fmi3Instance) -> Fmi3Status {
                ex::evaluate_discrete_states::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
                c: Fmi3Instance,
                discrete_states_need_update: *mut Fmi3Boolean,
                terminate_simulation: *mut Fmi3Boolean,
                nominals_changed: *mut Fmi3Boolean,
                values_changed: *mut Fmi3Boolean,
                next_event_time_defined: *mut Fmi3Boolean,
                next_event_time: *mut Fmi3Float64,
            ) -> Fmi3Status {
                ex::update_discrete_states::<$model>(
                    c,
                    discrete_states_need_update,
                    terminate_simulation,
                    nominals_changed,
                    values_changed,
                    next_event_time_defined,
                    next_event_time,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: Fmi3Instance) -> Fmi3Status {
                ex::enter_continuous_time_mode::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
                c: Fmi3Instance,
                no_set_fmu_state_prior: Fmi3Boolean,
                enter_event_mode: *mut Fmi3Boolean,
                terminate_simulation: *mut Fmi3Boolean,
            ) -> Fmi3Status {
                ex::completed_integrator_step::<$model>(
                    c,
                    no_set_fmu_state_prior,
                    enter_event_mode,
                    terminate_simulation,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetTime(c: Fmi3Instance, time: Fmi3Float64) -> Fmi3Status {
                ex::set_time::<$model>(c, time)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetContinuousStates(
                c: Fmi3Instance,
                states: *const Fmi3Float64,
                n: usize,
            ) -> Fmi3Status {
                ex::set_continuous_states::<$model>(c, states, n)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
                c: Fmi3Instance,
                values: *mut Fmi3Float64,
                n: usize,
            ) -> Fmi3Status {
                ex::get_continuous_state_derivatives::<$model>(c, values, n)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetEventIndicators(
                c: Fmi3Instance,
                values: *mut Fmi3Float64,
                n: usize,
            ) -> Fmi3Status {
                ex::get_event_indicators::<$model>(c, values, n)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStates(
                c: Fmi3Instance,
                values: *mut Fmi3Float64,
                n: usize,
            ) -> Fmi3Status {
                ex::get_continuous_states::<$model>(c, values, n)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
                c: Fmi3Instance,
                values: *mut Fmi3Float64,
                n: usize,
            ) -> Fmi3Status {
                ex::get_nominals_of_continuous_states::<$model>(c, values, n)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(
                c: Fmi3Instance,
                n: *mut usize,
            ) -> Fmi3Status {
                ex::get_number_of::<$model>(c, "fmi3GetNumberOfEventIndicators", n)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(
                c: Fmi3Instance,
                n: *mut usize,
            ) -> Fmi3Status {
                ex::get_number_of::<$model>(c, "fmi3GetNumberOfContinuousStates", n)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterStepMode(c: Fmi3Instance) -> Fmi3Status {
                ex::enter_step_mode::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetOutputDerivatives(
                c: Fmi3Instance,
                _vr: *const Fmi3ValueReference,
                _nvr: usize,
                _orders: *const Fmi3Int32,
                _values: *mut Fmi3Float64,
                _n_values: usize,
            ) -> Fmi3Status {
                ex::get_output_derivatives::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[allow(clippy::too_many_arguments)]
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                c: Fmi3Instance,
                t: Fmi3Float64,
                h: Fmi3Float64,
                no_set_prior: Fmi3Boolean,
                event_handling_needed: *mut Fmi3Boolean,
                terminate_simulation: *mut Fmi3Boolean,
                early_return: *mut Fmi3Boolean,
                last_successful_time: *mut Fmi3Float64,
            ) -> Fmi3Status {
                ex::do_step::<$model>(
                    c,
                    t,
                    h,
                    no_set_prior,
                    event_handling_needed,
                    terminate_simulation,
                    early_return,
                    last_successful_time,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ActivateModelPartition(
                c: Fmi3Instance,
                _clock: Fmi3ValueReference,
                _time: Fmi3Float64,
            ) -> Fmi3Status {
                ex::other_interface::<$model>(
                    c,
                    "fmi3ActivateModelPartition",
                    "Scheduled Execution",
                )
            }
        };
    };
}
