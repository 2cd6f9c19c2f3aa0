//! A generic implementation of the FMI 2.0 API over the small [`Model`] trait: Co-Simulation
//! for every model, and Model Exchange for a model whose table declares continuous states.
//!
//! A model supplies its variable table and its behaviour; this layer supplies everything a
//! host relies on: the state machine of the standard, validation of every pointer, array
//! length and value reference, logging through the host's callback, FMU state capture and
//! serialization, and a panic barrier at every entry point. The `export_fmu!` macro emits the
//! `fmi2*` symbols for one model in a cdylib crate.

mod entry;
mod instance;
pub mod machine;

pub use entry::*;
pub use machine::MachineState;

// The model side is shared with the FMI 3.0 layer; re-exported so that `fmi2::export::Model`
// and friends keep naming the same items.
pub use fmu_model::{
    Model, ModelError, Phase, StateError, StateReader, StateWriter, CAPABILITIES, LOG_CATEGORIES,
};

/// The FMU-state format (shared with the FMI 3.0 layer).
pub mod state {
    pub use fmu_model::state::*;
}

/// Emits every `fmi2*` function of the Co-Simulation and Model Exchange APIs for one model
/// type (the Model Exchange ones refuse every call for a model without Model Exchange). Call
/// it once, in a crate whose only crate type is `cdylib`.
#[macro_export]
macro_rules! export_fmu {
    ($model:ty) => {
        const _: () = {
            use ::std::ffi::c_char;
            use $crate::abi::*;
            use $crate::export as ex;

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                ex::types_platform()
            }
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                ex::version()
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: Fmi2Component,
                on: Fmi2Boolean,
                n: usize,
                categories: *const Fmi2String,
            ) -> Fmi2Status {
                ex::set_debug_logging::<$model>(c, on, n, categories)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: Fmi2String,
                fmu_type: Fmi2Type,
                guid: Fmi2String,
                resources: Fmi2String,
                functions: *const Fmi2CallbackFunctions,
                visible: Fmi2Boolean,
                logging_on: Fmi2Boolean,
            ) -> Fmi2Component {
                ex::instantiate::<$model>(
                    name, fmu_type, guid, resources, functions, visible, logging_on,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
                ex::free_instance::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: Fmi2Component,
                tolerance_defined: Fmi2Boolean,
                tolerance: Fmi2Real,
                start_time: Fmi2Real,
                stop_time_defined: Fmi2Boolean,
                stop_time: Fmi2Real,
            ) -> Fmi2Status {
                ex::setup_experiment::<$model>(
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
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
                ex::enter_initialization_mode::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
                ex::exit_initialization_mode::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
                ex::terminate::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
                ex::reset::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *mut Fmi2Real,
            ) -> Fmi2Status {
                ex::get_real::<$model>(c, vr, nvr, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *mut Fmi2Integer,
            ) -> Fmi2Status {
                ex::get_integer::<$model>(c, vr, nvr, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                ex::get_boolean::<$model>(c, vr, nvr, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *mut Fmi2String,
            ) -> Fmi2Status {
                ex::get_string::<$model>(c, vr, nvr, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *const Fmi2Real,
            ) -> Fmi2Status {
                ex::set_real::<$model>(c, vr, nvr, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *const Fmi2Integer,
            ) -> Fmi2Status {
                ex::set_integer::<$model>(c, vr, nvr, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *const Fmi2Boolean,
            ) -> Fmi2Status {
                ex::set_boolean::<$model>(c, vr, nvr, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *const Fmi2String,
            ) -> Fmi2Status {
                ex::set_string::<$model>(c, vr, nvr, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: Fmi2Component,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                ex::get_fmu_state::<$model>(c, state)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: Fmi2Component,
                state: Fmi2FmuState,
            ) -> Fmi2Status {
                ex::set_fmu_state::<$model>(c, state)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: Fmi2Component,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                ex::free_fmu_state::<$model>(c, state)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: Fmi2Component,
                state: Fmi2FmuState,
                size: *mut usize,
            ) -> Fmi2Status {
                ex::serialized_fmu_state_size::<$model>(c, state, size)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: Fmi2Component,
                state: Fmi2FmuState,
                bytes: *mut Fmi2Byte,
                size: usize,
            ) -> Fmi2Status {
                ex::serialize_fmu_state::<$model>(c, state, bytes, size)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: Fmi2Component,
                bytes: *const Fmi2Byte,
                size: usize,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                ex::deserialize_fmu_state::<$model>(c, bytes, size, state)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: Fmi2Component,
                unknown: *const Fmi2ValueReference,
                n_unknown: usize,
                known: *const Fmi2ValueReference,
                n_known: usize,
                dv_known: *const Fmi2Real,
                dv_unknown: *mut Fmi2Real,
            ) -> Fmi2Status {
                ex::get_directional_derivative::<$model>(
                    c, unknown, n_unknown, known, n_known, dv_known, dv_unknown,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                order: *const Fmi2Integer,
                value: *const Fmi2Real,
            ) -> Fmi2Status {
                ex::set_real_input_derivatives::<$model>(c, vr, nvr, order, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                order: *const Fmi2Integer,
                value: *mut Fmi2Real,
            ) -> Fmi2Status {
                ex::get_real_output_derivatives::<$model>(c, vr, nvr, order, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: Fmi2Component,
                current_communication_point: Fmi2Real,
                communication_step_size: Fmi2Real,
                no_set_fmu_state_prior: Fmi2Boolean,
            ) -> Fmi2Status {
                ex::do_step::<$model>(
                    c,
                    current_communication_point,
                    communication_step_size,
                    no_set_fmu_state_prior,
                )
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
                ex::cancel_step::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: Fmi2Component,
                kind: Fmi2StatusKind,
                value: *mut Fmi2Status,
            ) -> Fmi2Status {
                ex::get_status::<$model>(c, kind, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: Fmi2Component,
                kind: Fmi2StatusKind,
                value: *mut Fmi2Real,
            ) -> Fmi2Status {
                ex::get_real_status::<$model>(c, kind, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: Fmi2Component,
                kind: Fmi2StatusKind,
                value: *mut Fmi2Integer,
            ) -> Fmi2Status {
                ex::get_integer_status::<$model>(c, kind, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: Fmi2Component,
                kind: Fmi2StatusKind,
                value: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                ex::get_boolean_status::<$model>(c, kind, value)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterEventMode(c: Fmi2Component) -> Fmi2Status {
                ex::enter_event_mode::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2NewDiscreteStates(
                c: Fmi2Component,
                event_info: *mut Fmi2EventInfo,
            ) -> Fmi2Status {
                ex::new_discrete_states::<$model>(c, event_info)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: Fmi2Component) -> Fmi2Status {
                ex::enter_continuous_time_mode::<$model>(c)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
                c: Fmi2Component,
                no_set_fmu_state_prior: Fmi2Boolean,
                enter_event_mode: *mut Fmi2Boolean,
                terminate_simulation: *mut Fmi2Boolean,
            ) -> Fmi2Status {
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
            pub unsafe extern "C" fn fmi2SetTime(c: Fmi2Component, time: Fmi2Real) -> Fmi2Status {
                ex::set_time::<$model>(c, time)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetContinuousStates(
                c: Fmi2Component,
                x: *const Fmi2Real,
                nx: usize,
            ) -> Fmi2Status {
                ex::set_continuous_states::<$model>(c, x, nx)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDerivatives(
                c: Fmi2Component,
                derivatives: *mut Fmi2Real,
                nx: usize,
            ) -> Fmi2Status {
                ex::get_derivatives::<$model>(c, derivatives, nx)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetEventIndicators(
                c: Fmi2Component,
                indicators: *mut Fmi2Real,
                ni: usize,
            ) -> Fmi2Status {
                ex::get_event_indicators::<$model>(c, indicators, ni)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetContinuousStates(
                c: Fmi2Component,
                x: *mut Fmi2Real,
                nx: usize,
            ) -> Fmi2Status {
                ex::get_continuous_states::<$model>(c, x, nx)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
                c: Fmi2Component,
                x_nominal: *mut Fmi2Real,
                nx: usize,
            ) -> Fmi2Status {
                ex::get_nominals_of_continuous_states::<$model>(c, x_nominal, nx)
            }
            /// # Safety
            /// Called by an FMI host; every pointer is validated before use.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: Fmi2Component,
                kind: Fmi2StatusKind,
                value: *mut Fmi2String,
            ) -> Fmi2Status {
                ex::get_string_status::<$model>(c, kind, value)
            }
        };
    };
}
