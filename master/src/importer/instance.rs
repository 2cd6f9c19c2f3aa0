//! One FMU instance behind a safe interface: every call checks its status, every slice
//! length is checked before the FMU sees a pointer, and the instance is freed exactly once.

use std::ffi::{c_char, c_void, CStr, CString};
use std::ptr::NonNull;
use std::sync::Arc;

use fmi2::abi::*;

use super::error::ImportError;
use super::library::{Fmi2Functions, FmuLibrary};
use super::logger::{cosim_fmi2_logger, status_label, LogMessage, LogSink};
use super::status::{classify, Outcome};
use crate::slave::{FmiVersion, Slave, SlaveError, StepOutcome};

extern "C" {
    // The C allocator, handed to FMUs as allocateMemory/freeMemory: exactly the contract
    // FMI 2.0 asks of them (zeroed memory, free accepts NULL).
    fn calloc(count: usize, size: usize) -> *mut c_void;
    fn free(pointer: *mut c_void);
}

/// The category of messages the master itself adds to an instance's log.
pub const MASTER_CATEGORY: &str = "cosim";

/// At most this many of the FMU's messages are quoted in a [`SlaveError`].
const QUOTED_MESSAGES: usize = 5;

/// How to instantiate.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct InstanceOptions {
    /// The `loggingOn` argument of `fmi2Instantiate`. For FMI 3.0, false asks for the
    /// status categories only (see [`crate::importer::fmi3::Fmi3Instance::instantiate`]).
    pub logging_on: bool,
    /// Print every message to stderr, not only warnings and worse.
    pub verbose: bool,
}

/// A saved FMU state, valid only with the instance that made it.
///
/// Free it with [`Instance::free_fmu_state`]; dropping it without that leaks the FMU's
/// memory for it until the instance is freed (most FMUs release their states then, the
/// standard does not say).
#[must_use = "an FMU state must be freed with Instance::free_fmu_state"]
#[derive(Debug)]
pub struct FmuState {
    pointer: NonNull<c_void>,
    /// The component it belongs to, compared by address: using one instance's state with
    /// another is undefined behaviour in most FMUs, so it is refused.
    owner: usize,
}

/// One instance of an FMU.
///
/// Lifecycle: dropping frees the instance (`fmi2FreeInstance`) and does nothing else, not
/// even `fmi2Terminate`: terminating is a step of the simulation whose status the caller
/// must see, and FMI 2.0 allows freeing in every state but one. That one is after
/// `fmi2Fatal`: the standard declares the FMU's computations irreparably corrupted for all
/// its instances and allows no further call, so after a fatal status on any instance of the
/// same library, every instance refuses calls and its drop does not call into the FMU (the
/// instance's memory is leaked, the process going on is worth more).
pub struct Instance {
    component: NonNull<c_void>,
    name: String,
    sink: Arc<LogSink>,
    // The FMU may keep pointers to the callbacks struct and (against the standard, but it
    // happens) to the strings it was instantiated with: they live as long as the instance.
    _callbacks: Box<Fmi2CallbackFunctions>,
    _arguments: [CString; 3],
    /// The model description's `canInterpolateInputs` (set by [`Fmu::instantiate`]).
    ///
    /// [`Fmu::instantiate`]: super::Fmu::instantiate
    interpolates_inputs: bool,
    /// The model description's `canGetAndSetFMUstate` (set by [`Fmu::instantiate`]).
    ///
    /// [`Fmu::instantiate`]: super::Fmu::instantiate
    saves_state: bool,
    /// The model description's `maxOutputDerivativeOrder` (set by [`Fmu::instantiate`]).
    ///
    /// [`Fmu::instantiate`]: super::Fmu::instantiate
    output_derivative_order: u32,
    /// The state [`Slave::save_state`] keeps, overwritten by each save and freed with the
    /// instance.
    saved: Option<FmuState>,
    // Last: the code the pointers above call into stays loaded until after the free.
    library: Arc<FmuLibrary>,
}

// SAFETY: FMI 2.0 does not tie an instance to the thread that created it; it forbids only
// concurrent calls on one instance, which `&mut self` on every FMU call rules out (no `Sync`).
// The log sink the FMU writes to is behind a Mutex, and the library (function pointers, an
// atomic flag and the loaded library handle) is shareable. So moving an instance to another
// thread, used there by one thread at a time, is sound.
unsafe impl Send for Instance {}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("name", &self.name)
            .field("library", &self.library.path())
            .finish_non_exhaustive()
    }
}

fn c_argument(what: &'static str, value: &str) -> Result<CString, ImportError> {
    CString::new(value).map_err(|_| ImportError::InvalidArgument {
        what,
        value: value.to_owned(),
        reason: "it contains a NUL character",
    })
}

impl Instance {
    /// Calls `fmi2Instantiate` for Co-Simulation, invisible, with `guid` checked by the FMU
    /// and `resource_uri` as `fmuResourceLocation`.
    pub fn instantiate(
        library: Arc<FmuLibrary>,
        name: &str,
        guid: &str,
        resource_uri: &str,
        options: &InstanceOptions,
    ) -> Result<Instance, ImportError> {
        Instance::instantiate_as(
            library,
            name,
            guid,
            resource_uri,
            options,
            FMI2_CO_SIMULATION,
        )
    }

    /// [`Instance::instantiate`] for the interface `fmu_type` (`FMI2_MODEL_EXCHANGE` or
    /// `FMI2_CO_SIMULATION`).
    pub fn instantiate_as(
        library: Arc<FmuLibrary>,
        name: &str,
        guid: &str,
        resource_uri: &str,
        options: &InstanceOptions,
        fmu_type: Fmi2Type,
    ) -> Result<Instance, ImportError> {
        if name.trim().is_empty() {
            return Err(ImportError::InvalidArgument {
                what: "instance name",
                value: name.to_owned(),
                reason: "FMI 2.0 requires a name that is not empty or only whitespace",
            });
        }
        if library.is_fatal() {
            return Err(ImportError::InstantiateFailed {
                instance: name.to_owned(),
                path: library.path().to_owned(),
                log: vec!["not attempted: an instance of this FMU returned fmi2Fatal".into()],
            });
        }
        let arguments = [
            c_argument("instance name", name)?,
            c_argument("GUID", guid)?,
            c_argument("resource URI", resource_uri)?,
        ];
        let sink = LogSink::new(name, options.verbose);
        let callbacks = Box::new(Fmi2CallbackFunctions {
            logger: Some(cosim_fmi2_logger),
            allocate_memory: Some(calloc),
            free_memory: Some(free),
            step_finished: None,
            component_environment: Arc::as_ptr(&sink) as *mut c_void,
        });
        // SAFETY: every pointer is valid for the call and, for the FMU's later use, for the
        // life of the returned instance (see the fields above).
        let component = unsafe {
            (library.functions().instantiate)(
                arguments[0].as_ptr(),
                fmu_type,
                arguments[1].as_ptr(),
                arguments[2].as_ptr(),
                &*callbacks,
                FMI2_FALSE,
                fmi2_bool(options.logging_on),
            )
        };
        let Some(component) = NonNull::new(component) else {
            return Err(ImportError::InstantiateFailed {
                instance: name.to_owned(),
                path: library.path().to_owned(),
                log: sink.messages().iter().map(LogMessage::line).collect(),
            });
        };
        Ok(Instance {
            component,
            name: name.to_owned(),
            sink,
            _callbacks: callbacks,
            _arguments: arguments,
            interpolates_inputs: false,
            saves_state: false,
            output_derivative_order: 0,
            saved: None,
            library,
        })
    }

    /// Declares whether the FMU takes input derivatives (its `canInterpolateInputs`):
    /// [`Slave::can_interpolate_inputs`] answers it.
    pub fn set_interpolates_inputs(&mut self, interpolates: bool) {
        self.interpolates_inputs = interpolates;
    }

    /// Declares whether the FMU can save and restore its state (its
    /// `canGetAndSetFMUstate`): [`Slave::can_save_state`] answers it.
    pub fn set_saves_state(&mut self, saves: bool) {
        self.saves_state = saves;
    }

    /// Declares the FMU's `maxOutputDerivativeOrder`: [`Slave::max_output_derivative_order`]
    /// answers it.
    pub fn set_output_derivative_order(&mut self, order: u32) {
        self.output_derivative_order = order;
    }

    /// The raw `fmi2Component`, for tests that make deliberately wrong calls through
    /// [`FmuLibrary::functions`]; everything else goes through the safe methods.
    pub fn component(&self) -> fmi2::abi::Fmi2Component {
        self.component.as_ptr()
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn library(&self) -> &Arc<FmuLibrary> {
        &self.library
    }

    /// The instance's log: everything the FMU logged, plus the master's notes on warnings.
    pub fn log(&self) -> &Arc<LogSink> {
        &self.sink
    }

    fn error(&self, call: &'static str, status: &str, message: String) -> SlaveError {
        SlaveError {
            slave: self.name.clone(),
            call,
            status: status.to_owned(),
            message,
        }
    }

    /// The function table, or a refusal once the FMU went fatal.
    // By reference: the table is some forty pointers, and this runs on every FMU call.
    #[inline]
    fn functions(&self, call: &'static str) -> Result<&Fmi2Functions, SlaveError> {
        if self.library.is_fatal() {
            return Err(self.refused_after_fatal(call));
        }
        Ok(self.library.functions())
    }

    #[cold]
    #[inline(never)]
    fn refused_after_fatal(&self, call: &'static str) -> SlaveError {
        self.error(
            call,
            "refused after fmi2Fatal",
            format!(
                "an instance of {} returned fmi2Fatal earlier; only dropping is allowed",
                self.library.path().display()
            ),
        )
    }

    fn optional<F>(&self, call: &'static str, function: Option<F>) -> Result<F, SlaveError> {
        function.ok_or_else(|| {
            self.error(
                call,
                "not exported",
                format!("{} does not export {call}", self.library.path().display()),
            )
        })
    }

    #[inline]
    fn check_lengths(
        &self,
        call: &'static str,
        vrs: usize,
        values: usize,
    ) -> Result<(), SlaveError> {
        if vrs == values {
            Ok(())
        } else {
            Err(self.length_mismatch(call, vrs, values))
        }
    }

    #[cold]
    #[inline(never)]
    fn length_mismatch(&self, call: &'static str, vrs: usize, values: usize) -> SlaveError {
        self.error(
            call,
            "a length mismatch",
            format!("{vrs} value references but {values} values"),
        )
    }

    /// Runs one FMU call and maps its status; `logged_before` is the sink's count before it,
    /// so the messages the FMU logged during the call can be quoted in the error.
    #[inline]
    fn check(
        &self,
        call: &'static str,
        status: Fmi2Status,
        logged_before: usize,
    ) -> Result<(), SlaveError> {
        // The step loop's case, decided before anything else is set up.
        if status == FMI2_OK {
            return Ok(());
        }
        self.check_not_ok(call, status, logged_before)
    }

    /// [`Instance::check`] of a status other than `fmi2OK`.
    #[cold]
    #[inline(never)]
    fn check_not_ok(
        &self,
        call: &'static str,
        status: Fmi2Status,
        logged_before: usize,
    ) -> Result<(), SlaveError> {
        let quote = |mut error: SlaveError| {
            let logged = self.sink.messages_since(logged_before);
            let skip = logged.len().saturating_sub(QUOTED_MESSAGES);
            error.message = logged[skip..]
                .iter()
                .map(|m| m.message.as_str())
                .collect::<Vec<_>>()
                .join("; ");
            error
        };
        match classify(&self.name, call, status) {
            Outcome::Ok => Ok(()),
            Outcome::Warning => {
                self.sink.push(LogMessage {
                    instance: self.name.clone(),
                    version: FmiVersion::Fmi2,
                    status,
                    category: MASTER_CATEGORY.to_owned(),
                    message: format!("{call} returned {}", status_label(status)),
                });
                Ok(())
            }
            Outcome::Failed(error) => Err(quote(error)),
            Outcome::Fatal(error) => {
                self.library.mark_fatal();
                Err(quote(error))
            }
        }
    }

    /// Calls `f` with the function table and the component, then checks its status.
    #[inline]
    fn call(
        &mut self,
        call: &'static str,
        f: impl FnOnce(&Fmi2Functions, Fmi2Component) -> Fmi2Status,
    ) -> Result<(), SlaveError> {
        let functions = self.functions(call)?;
        let before = self.sink.count();
        let status = f(functions, self.component.as_ptr());
        self.check(call, status, before)
    }

    /// `fmi2SetDebugLogging`; an empty `categories` means all categories.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetDebugLogging";
        let owned = categories
            .iter()
            .map(|c| CString::new(*c))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| {
                self.error(
                    CALL,
                    "an invalid argument",
                    "a category contains NUL".into(),
                )
            })?;
        let pointers: Vec<Fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: `pointers` holds `len` valid strings for the duration of the call.
        self.call(CALL, |f, c| unsafe {
            (f.set_debug_logging)(c, fmi2_bool(on), pointers.len(), pointers.as_ptr())
        })
    }

    /// `fmi2DoStep` as it is; [`Slave::do_step`] decides the last argument and tells a
    /// normal end from a failure.
    fn fmi2_do_step(
        &mut self,
        current_time: f64,
        step_size: f64,
        no_set_fmu_state_prior: bool,
    ) -> Result<(), SlaveError> {
        // SAFETY: plain values only.
        self.call("fmi2DoStep", |f, c| unsafe {
            (f.do_step)(
                c,
                current_time,
                step_size,
                fmi2_bool(no_set_fmu_state_prior),
            )
        })
    }

    pub fn cancel_step(&mut self) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2CancelStep";
        let cancel = self.optional(CALL, self.library.functions().cancel_step)?;
        // SAFETY: the component is live.
        self.call(CALL, |_, c| unsafe { cancel(c) })
    }

    /// `fmi2GetString`, copying each string at once: the FMU's pointers are only valid
    /// until its next call.
    pub fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>, SlaveError> {
        const CALL: &str = "fmi2GetString";
        let mut raw: Vec<Fmi2String> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.get_string)(c, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr())
        })?;
        raw.iter()
            .zip(vrs)
            .map(|(pointer, vr)| {
                if pointer.is_null() {
                    Err(self.error(CALL, "a NULL string", format!("for value reference {vr}")))
                } else {
                    // SAFETY: a non-NULL string from the FMU, valid until its next call.
                    Ok(unsafe { CStr::from_ptr(*pointer) }
                        .to_string_lossy()
                        .into_owned())
                }
            })
            .collect()
    }

    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetString";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let owned = values
            .iter()
            .map(|v| CString::new(*v))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| self.error(CALL, "an invalid argument", "a value contains NUL".into()))?;
        let pointers: Vec<Fmi2String> = owned.iter().map(|s| s.as_ptr()).collect();
        // SAFETY: both buffers hold `vrs.len()` elements; the strings outlive the call.
        self.call(CALL, |f, c| unsafe {
            (f.set_string)(c, vrs.as_ptr(), vrs.len(), pointers.as_ptr())
        })
    }

    fn own_state(&self, call: &'static str, state: &FmuState) -> Result<(), SlaveError> {
        if state.owner == self.component.as_ptr() as usize {
            Ok(())
        } else {
            Err(self.error(
                call,
                "a foreign FMU state",
                "the state was saved by another instance".into(),
            ))
        }
    }

    fn new_state(&self, call: &'static str, pointer: Fmi2FmuState) -> Result<FmuState, SlaveError> {
        NonNull::new(pointer)
            .map(|pointer| FmuState {
                pointer,
                owner: self.component.as_ptr() as usize,
            })
            .ok_or_else(|| self.error(call, "a NULL FMU state", "returned with fmi2OK".into()))
    }

    pub fn get_fmu_state(&mut self) -> Result<FmuState, SlaveError> {
        const CALL: &str = "fmi2GetFMUstate";
        let get = self.optional(CALL, self.library.functions().get_fmu_state)?;
        let mut pointer: Fmi2FmuState = std::ptr::null_mut();
        // SAFETY: NULL asks the FMU for a new state, written to `pointer`.
        self.call(CALL, |_, c| unsafe { get(c, &mut pointer) })?;
        self.new_state(CALL, pointer)
    }

    /// `fmi2GetFMUstate` into `state`, which the FMU overwrites instead of allocating a
    /// new one.
    pub fn get_fmu_state_into(&mut self, state: &mut FmuState) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2GetFMUstate";
        let get = self.optional(CALL, self.library.functions().get_fmu_state)?;
        self.own_state(CALL, state)?;
        let mut pointer: Fmi2FmuState = state.pointer.as_ptr();
        // SAFETY: a state this instance made and has not freed; the standard lets the FMU
        // reuse it and write back the pointer, which may change.
        self.call(CALL, |_, c| unsafe { get(c, &mut pointer) })?;
        *state = self.new_state(CALL, pointer)?;
        Ok(())
    }

    pub fn set_fmu_state(&mut self, state: &FmuState) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetFMUstate";
        let set = self.optional(CALL, self.library.functions().set_fmu_state)?;
        self.own_state(CALL, state)?;
        // SAFETY: a state this instance made and has not freed (freeing consumes it).
        self.call(CALL, |_, c| unsafe { set(c, state.pointer.as_ptr()) })
    }

    /// Frees `state`. If the FMU reports an error the state is considered gone anyway: it
    /// cannot be handed back, and freeing twice would be worse than a leak.
    pub fn free_fmu_state(&mut self, state: FmuState) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2FreeFMUstate";
        let free_state = self.optional(CALL, self.library.functions().free_fmu_state)?;
        self.own_state(CALL, &state)?;
        let mut pointer = state.pointer.as_ptr();
        // SAFETY: a state this instance made, freed once (the `FmuState` is consumed).
        self.call(CALL, |_, c| unsafe { free_state(c, &mut pointer) })
    }

    pub fn serialize_fmu_state(&mut self, state: &FmuState) -> Result<Vec<u8>, SlaveError> {
        const SIZE: &str = "fmi2SerializedFMUstateSize";
        const CALL: &str = "fmi2SerializeFMUstate";
        let size_of = self.optional(SIZE, self.library.functions().serialized_fmu_state_size)?;
        let serialize = self.optional(CALL, self.library.functions().serialize_fmu_state)?;
        self.own_state(CALL, state)?;
        let mut size = 0usize;
        // SAFETY: a live state; the FMU writes the size.
        self.call(SIZE, |_, c| unsafe {
            size_of(c, state.pointer.as_ptr(), &mut size)
        })?;
        let mut bytes = vec![0u8; size];
        // SAFETY: `bytes` holds exactly the `size` bytes the FMU asked for.
        self.call(CALL, |_, c| unsafe {
            serialize(
                c,
                state.pointer.as_ptr(),
                bytes.as_mut_ptr().cast::<c_char>(),
                size,
            )
        })?;
        Ok(bytes)
    }

    pub fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<FmuState, SlaveError> {
        const CALL: &str = "fmi2DeSerializeFMUstate";
        let deserialize = self.optional(CALL, self.library.functions().deserialize_fmu_state)?;
        let mut pointer: Fmi2FmuState = std::ptr::null_mut();
        // SAFETY: `bytes` is valid for its length; NULL asks the FMU for a new state.
        self.call(CALL, |_, c| unsafe {
            deserialize(
                c,
                bytes.as_ptr().cast::<c_char>(),
                bytes.len(),
                &mut pointer,
            )
        })?;
        self.new_state(CALL, pointer)
    }

    /// `fmi2GetStatus`: the status value for `kind` (e.g. `FMI2_DO_STEP_STATUS`).
    pub fn get_status(&mut self, kind: Fmi2StatusKind) -> Result<Fmi2Status, SlaveError> {
        let mut value = FMI2_OK;
        // SAFETY: the FMU writes one status.
        self.call("fmi2GetStatus", |f, c| unsafe {
            (f.get_status)(c, kind, &mut value)
        })?;
        Ok(value)
    }

    /// `fmi2GetRealStatus`, e.g. `FMI2_LAST_SUCCESSFUL_TIME`.
    pub fn get_real_status(&mut self, kind: Fmi2StatusKind) -> Result<f64, SlaveError> {
        let mut value = 0.0;
        // SAFETY: the FMU writes one real.
        self.call("fmi2GetRealStatus", |f, c| unsafe {
            (f.get_real_status)(c, kind, &mut value)
        })?;
        Ok(value)
    }

    pub fn get_integer_status(&mut self, kind: Fmi2StatusKind) -> Result<i32, SlaveError> {
        let mut value = 0;
        // SAFETY: the FMU writes one integer.
        self.call("fmi2GetIntegerStatus", |f, c| unsafe {
            (f.get_integer_status)(c, kind, &mut value)
        })?;
        Ok(value)
    }

    /// `fmi2GetBooleanStatus`, e.g. `FMI2_TERMINATED` (the FMU wants the simulation to end).
    pub fn get_boolean_status(&mut self, kind: Fmi2StatusKind) -> Result<bool, SlaveError> {
        let mut value = FMI2_FALSE;
        // SAFETY: the FMU writes one boolean.
        self.call("fmi2GetBooleanStatus", |f, c| unsafe {
            (f.get_boolean_status)(c, kind, &mut value)
        })?;
        Ok(value != FMI2_FALSE)
    }

    pub fn get_string_status(&mut self, kind: Fmi2StatusKind) -> Result<String, SlaveError> {
        const CALL: &str = "fmi2GetStringStatus";
        let mut value: Fmi2String = std::ptr::null();
        // SAFETY: the FMU writes one string pointer.
        self.call(CALL, |f, c| unsafe {
            (f.get_string_status)(c, kind, &mut value)
        })?;
        if value.is_null() {
            return Err(self.error(CALL, "a NULL string", String::new()));
        }
        // SAFETY: a non-NULL string from the FMU, copied before its next call.
        Ok(unsafe { CStr::from_ptr(value) }
            .to_string_lossy()
            .into_owned())
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if self.library.is_fatal() {
            return;
        }
        if let Some(state) = self.saved.take() {
            // Nothing to report it to: a failure only leaks the state.
            let _ = self.free_fmu_state(state);
        }
        // SAFETY: the component is live and freed exactly here, once.
        unsafe { (self.library.functions().free_instance)(self.component.as_ptr()) };
    }
}

fn fmi2_bool(value: bool) -> Fmi2Boolean {
    if value {
        FMI2_TRUE
    } else {
        FMI2_FALSE
    }
}

mod model_exchange;
#[cfg(test)]
mod tests;

impl Slave for Instance {
    fn name(&self) -> &str {
        &self.name
    }

    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), SlaveError> {
        // SAFETY: plain values only.
        self.call("fmi2SetupExperiment", |f, c| unsafe {
            (f.setup_experiment)(
                c,
                fmi2_bool(tolerance.is_some()),
                tolerance.unwrap_or(0.0),
                start_time,
                fmi2_bool(stop_time.is_some()),
                stop_time.unwrap_or(0.0),
            )
        })
    }

    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        // SAFETY: the component is live.
        self.call("fmi2EnterInitializationMode", |f, c| unsafe {
            (f.enter_initialization_mode)(c)
        })
    }

    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        // SAFETY: the component is live.
        self.call("fmi2ExitInitializationMode", |f, c| unsafe {
            (f.exit_initialization_mode)(c)
        })
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        // SAFETY: the component is live.
        self.call("fmi2Terminate", |f, c| unsafe { (f.terminate)(c) })
    }

    /// `fmi2Reset`, after freeing the state [`Slave::save_state`] kept: a reset instance
    /// is as if new, and its next steps need not keep what going back to that state needs.
    fn reset(&mut self) -> Result<(), SlaveError> {
        if let Some(state) = self.saved.take() {
            self.free_fmu_state(state)?;
        }
        // SAFETY: the component is live.
        self.call("fmi2Reset", |f, c| unsafe { (f.reset)(c) })
    }

    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2GetReal";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.get_real)(c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        })
    }

    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetReal";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.set_real)(c, vrs.as_ptr(), vrs.len(), values.as_ptr())
        })
    }

    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2GetInteger";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.get_integer)(c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        })
    }

    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetInteger";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.set_integer)(c, vrs.as_ptr(), vrs.len(), values.as_ptr())
        })
    }

    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2GetBoolean";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        // fmi2Boolean is an int: read into ints, then convert (nonzero is true).
        let mut raw = vec![FMI2_FALSE; vrs.len()];
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.get_boolean)(c, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr())
        })?;
        for (value, raw) in values.iter_mut().zip(raw) {
            *value = raw != FMI2_FALSE;
        }
        Ok(())
    }

    fn set_text(&mut self, vrs: &[u32], values: &[String]) -> Result<(), SlaveError> {
        let values: Vec<&str> = values.iter().map(String::as_str).collect();
        self.set_string(vrs, &values)
    }

    fn get_text(&mut self, vrs: &[u32], values: &mut [String]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2GetString";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let mut raw: Vec<Fmi2String> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.get_string)(c, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr())
        })?;
        // SAFETY: the FMU's strings, copied before its next call.
        unsafe { super::copy_strings(&raw, values) }
            .map_err(|i| self.error(CALL, "a NULL string", format!("value reference {}", vrs[i])))
    }

    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetBoolean";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let raw: Vec<Fmi2Boolean> = values.iter().map(|v| fmi2_bool(*v)).collect();
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.set_boolean)(c, vrs.as_ptr(), vrs.len(), raw.as_ptr())
        })
    }

    /// `fmi2DoStep`, telling a normal end from a failure: FMI 2.0 lets a slave end the
    /// simulation by returning `fmi2Discard` with `fmi2GetBooleanStatus(fmi2Terminated)`
    /// true, and `fmi2GetRealStatus(fmi2LastSuccessfulTime)` then says when (the standard:
    /// "the end time of the last successfully completed communication step"). Any other
    /// failure, or a discard the FMU does not explain as an end, stays the step's error.
    fn do_step(&mut self, current_time: f64, step_size: f64) -> Result<StepOutcome, SlaveError> {
        // Once a state is saved the master may go back to it from a later point (a
        // rejected pair of steps of --adaptive), so the FMU must keep what that needs.
        let rollback = self.saved.is_some();
        let error = match self.fmi2_do_step(current_time, step_size, !rollback) {
            Ok(()) => return Ok(StepOutcome::Complete),
            Err(e) => e,
        };
        if error.status != status_label(FMI2_DISCARD) || self.library.is_fatal() {
            return Err(error);
        }
        match self.get_boolean_status(FMI2_TERMINATED) {
            Ok(true) => {
                let time = self
                    .get_real_status(FMI2_LAST_SUCCESSFUL_TIME)
                    .ok()
                    .filter(|t| t.is_finite());
                Ok(StepOutcome::Terminated { time })
            }
            _ => Err(error),
        }
    }

    fn can_interpolate_inputs(&self) -> bool {
        self.interpolates_inputs
    }
    fn can_save_state(&self) -> bool {
        self.saves_state
    }
    fn max_output_derivative_order(&self) -> u32 {
        self.output_derivative_order
    }

    /// `fmi2GetRealOutputDerivatives`.
    fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2GetRealOutputDerivatives";
        self.check_lengths(CALL, vrs.len(), orders.len())?;
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let get = self.optional(CALL, self.library.functions().get_real_output_derivatives)?;
        // SAFETY: the three buffers hold `vrs.len()` elements.
        self.call(CALL, |_, c| unsafe {
            get(
                c,
                vrs.as_ptr(),
                vrs.len(),
                orders.as_ptr(),
                values.as_mut_ptr(),
            )
        })
    }

    /// `fmi2SetRealInputDerivatives`.
    fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetRealInputDerivatives";
        self.check_lengths(CALL, vrs.len(), orders.len())?;
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let set = self.optional(CALL, self.library.functions().set_real_input_derivatives)?;
        // SAFETY: the three buffers hold `vrs.len()` elements.
        self.call(CALL, |_, c| unsafe {
            set(c, vrs.as_ptr(), vrs.len(), orders.as_ptr(), values.as_ptr())
        })
    }

    fn save_state(&mut self) -> Result<(), SlaveError> {
        match self.saved.take() {
            Some(mut state) => {
                let result = self.get_fmu_state_into(&mut state);
                self.saved = Some(state);
                result
            }
            None => {
                self.saved = Some(self.get_fmu_state()?);
                Ok(())
            }
        }
    }
    fn restore_state(&mut self) -> Result<(), SlaveError> {
        match self.saved.take() {
            Some(state) => {
                let result = self.set_fmu_state(&state);
                self.saved = Some(state);
                result
            }
            None => Err(self.error(
                "fmi2SetFMUstate",
                "no state saved",
                "restore_state before any save_state".into(),
            )),
        }
    }
}
