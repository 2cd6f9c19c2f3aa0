//! FMI 1.0 Co-Simulation (`CoSimulation_StandAlone` and `CoSimulation_Tool`): the binary's
//! functions under the model identifier's prefix ([`Fmi1Library`]) and an instance behind
//! the same [`Slave`] interface as an FMI 2.0 one ([`Fmi1Instance`]). FMI 1.0 Model
//! Exchange, whose binary exports another set of functions, is [`model_exchange`]
//! ([`Fmi1MeLibrary`], [`Fmi1MeInstance`]).
//!
//! FMI 1.0 has no `fmi2SetupExperiment` and no initialization mode: one call,
//! `fmiInitializeSlave(tStart, StopTimeDefined, tStop)`, ends the phase in which parameters
//! and start values are set. So the lifecycle of [`Slave`] maps onto it as FMPy's
//! `simulate_fmu` orders its calls for FMI 1.0 (docs/semantics.md, "Initialization"):
//! `setup_experiment` only records the times, `enter_initialization_mode` calls nothing,
//! the sets that follow (parameters, inputs at the start time) reach the FMU before it
//! initializes, and `fmiInitializeSlave` is called by the first call that needs an
//! initialized slave: a get (the initial exchange reads outputs), or else
//! `exit_initialization_mode`.

pub mod abi;
pub mod library;
pub(crate) mod logger;
pub mod model_exchange;

use std::ffi::{c_void, CStr, CString};
use std::ptr::NonNull;
use std::sync::Arc;

use self::abi::*;
pub use self::library::{Fmi1Functions, Fmi1Library, Fmi1MeFunctions, Fmi1MeLibrary};
pub use self::model_exchange::{Fmi1MeInstance, Fmi1MeSetup};
use super::error::ImportError;
use super::instance::{InstanceOptions, MASTER_CATEGORY};
use super::logger::{LogMessage, LogSink};
use crate::slave::{FmiVersion, Slave, SlaveError, StepOutcome};

extern "C" {
    // The C allocator, handed to FMUs as allocateMemory/freeMemory: FMI 1.0 asks for
    // calloc's contract (zeroed memory) and free's.
    pub(crate) fn calloc(count: usize, size: usize) -> *mut c_void;
    pub(crate) fn free(pointer: *mut c_void);
}

/// At most this many of the FMU's messages are quoted in a [`SlaveError`].
const QUOTED_MESSAGES: usize = 5;

/// The standard name of an FMI 1.0 status, or `status N` for a code outside it.
pub fn status_label(status: FmiStatus) -> String {
    status_name(status)
        .map(str::to_owned)
        .unwrap_or_else(|| format!("status {status}"))
}

pub(crate) fn fmi_bool(value: bool) -> FmiBoolean {
    if value {
        FMI_TRUE
    } else {
        FMI_FALSE
    }
}

/// A status other than fmiOK, for either interface: fmiWarning succeeds and is noted in
/// `sink`; fmiFatal calls `mark_fatal`; every other status is the error of `call`, quoting
/// what the FMU logged since `logged_before`.
#[cold]
#[inline(never)]
pub(crate) fn status_outcome(
    sink: &LogSink,
    name: &str,
    call: &'static str,
    status: FmiStatus,
    logged_before: usize,
    mark_fatal: impl FnOnce(),
) -> Result<(), SlaveError> {
    if status == FMI_WARNING {
        sink.push(LogMessage {
            instance: name.to_owned(),
            version: FmiVersion::Fmi1,
            status,
            category: MASTER_CATEGORY.to_owned(),
            message: format!("{call} returned fmiWarning"),
        });
        return Ok(());
    }
    if status == FMI_FATAL {
        mark_fatal();
    }
    let logged = sink.messages_since(logged_before);
    let skip = logged.len().saturating_sub(QUOTED_MESSAGES);
    Err(SlaveError {
        slave: name.to_owned(),
        call,
        status: status_label(status),
        message: logged[skip..]
            .iter()
            .map(|m| m.message.as_str())
            .collect::<Vec<_>>()
            .join("; "),
    })
}

pub(crate) fn c_argument(what: &'static str, value: &str) -> Result<CString, ImportError> {
    CString::new(value).map_err(|_| ImportError::InvalidArgument {
        what,
        value: value.to_owned(),
        reason: "it contains a NUL character",
    })
}

/// Where the instance is in FMI 1.0's lifecycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    /// After `fmiInstantiateSlave` or `fmiResetSlave`: parameters and start values may be
    /// set, nothing else.
    Instantiated,
    /// After `fmiInitializeSlave`.
    Initialized,
}

/// What `fmiInstantiateSlave` gets besides the instance name.
#[derive(Clone, Debug)]
pub struct Fmi1Setup {
    pub guid: String,
    /// The `file://` URI of the unpacked FMU's folder (FMI 1.0's `fmuLocation`).
    pub fmu_location: String,
    /// `application/x-fmu-sharedlibrary` for a standalone slave, the `Model` type for a
    /// tool.
    pub mime_type: String,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
}

/// One FMI 1.0 Co-Simulation instance. Dropping it calls `fmiFreeSlaveInstance` and
/// nothing else (after `fmiFatal` on any instance of the library, not even that).
pub struct Fmi1Instance {
    component: NonNull<c_void>,
    name: String,
    sink: Arc<LogSink>,
    // FMI 1.0 copies the callbacks, but FMUs have been seen to keep the strings they were
    // instantiated with: they live as long as the instance.
    _arguments: [CString; 4],
    phase: Phase,
    start_time: f64,
    stop_time: Option<f64>,
    interpolates_inputs: bool,
    output_derivative_order: u32,
    // Last: the code the component belongs to stays loaded until after the free.
    library: Arc<Fmi1Library>,
}

// SAFETY: as for the FMI 2.0 `Instance`: FMI 1.0 does not tie an instance to a thread, only
// forbids concurrent calls on it, which `&mut self` rules out; the sink is behind a Mutex
// and the library is shareable.
unsafe impl Send for Fmi1Instance {}

impl std::fmt::Debug for Fmi1Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmi1Instance")
            .field("name", &self.name)
            .field("library", &self.library.path())
            .finish_non_exhaustive()
    }
}

impl Fmi1Instance {
    /// `fmiInstantiateSlave(name, GUID, fmuLocation, mimeType, timeout = 0, visible =
    /// false, interactive = false, callbacks, loggingOn)`.
    pub fn instantiate(
        library: Arc<Fmi1Library>,
        name: &str,
        setup: &Fmi1Setup,
        options: &InstanceOptions,
    ) -> Result<Fmi1Instance, ImportError> {
        if name.trim().is_empty() {
            return Err(ImportError::InvalidArgument {
                what: "instance name",
                value: name.to_owned(),
                reason: "an instance needs a name that is not empty or only whitespace",
            });
        }
        if library.is_fatal() {
            return Err(ImportError::Fmi1InstantiateFailed {
                call: "fmiInstantiateSlave",
                instance: name.to_owned(),
                path: library.path().to_owned(),
                log: vec!["not attempted: an instance of this FMU returned fmiFatal".into()],
            });
        }
        let arguments = [
            c_argument("instance name", name)?,
            c_argument("GUID", &setup.guid)?,
            c_argument("FMU location", &setup.fmu_location)?,
            c_argument("MIME type", &setup.mime_type)?,
        ];
        let sink = LogSink::new(name, options.verbose);
        let callbacks = FmiCallbackFunctions {
            logger: Some(logger::cosim_fmi1_logger),
            allocate_memory: Some(calloc),
            free_memory: Some(free),
            step_finished: None,
        };
        let component = {
            let _routing = logger::Instantiating::new(&sink);
            // SAFETY: the strings are valid for the call and kept for the instance's life;
            // the callbacks are copied by the FMU (passed by value).
            unsafe {
                (library.functions().instantiate_slave)(
                    arguments[0].as_ptr(),
                    arguments[1].as_ptr(),
                    arguments[2].as_ptr(),
                    arguments[3].as_ptr(),
                    0.0,
                    FMI_FALSE,
                    FMI_FALSE,
                    callbacks,
                    fmi_bool(options.logging_on),
                )
            }
        };
        let Some(component) = NonNull::new(component) else {
            return Err(ImportError::Fmi1InstantiateFailed {
                call: "fmiInstantiateSlave",
                instance: name.to_owned(),
                path: library.path().to_owned(),
                log: sink.messages().iter().map(LogMessage::line).collect(),
            });
        };
        logger::register(component.as_ptr(), &sink);
        Ok(Fmi1Instance {
            component,
            name: name.to_owned(),
            sink,
            _arguments: arguments,
            phase: Phase::Instantiated,
            start_time: 0.0,
            stop_time: None,
            interpolates_inputs: setup.can_interpolate_inputs,
            output_derivative_order: setup.max_output_derivative_order,
            library,
        })
    }

    /// The raw `fmiComponent`, for tests that make deliberately wrong calls.
    pub fn component(&self) -> FmiComponent {
        self.component.as_ptr()
    }

    pub fn library(&self) -> &Arc<Fmi1Library> {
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

    #[inline]
    fn functions(&self, call: &'static str) -> Result<&Fmi1Functions, SlaveError> {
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
            "refused after fmiFatal",
            format!(
                "an instance of {} returned fmiFatal earlier; only dropping is allowed",
                self.library.path().display()
            ),
        )
    }

    fn optional<F>(&self, call: &'static str, function: Option<F>) -> Result<F, SlaveError> {
        function.ok_or_else(|| {
            self.error(
                call,
                "not exported",
                format!(
                    "{} does not export {call} (under its model identifier's prefix)",
                    self.library.path().display()
                ),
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
            Err(self.error(
                call,
                "a length mismatch",
                format!("{vrs} value references but {values} values"),
            ))
        }
    }

    /// Maps the status of one call; `logged_before` is the sink's count before it, so what
    /// the FMU logged during the call is quoted in the error. As for FMI 2.0: fmiWarning
    /// succeeds and is noted in the log; fmiDiscard, fmiError, fmiPending (cosim never asks
    /// for asynchronous steps) and codes outside the standard fail; fmiFatal fails and
    /// marks the library, so no instance of it is called again.
    #[inline]
    fn check(
        &self,
        call: &'static str,
        status: FmiStatus,
        logged_before: usize,
    ) -> Result<(), SlaveError> {
        if status == FMI_OK {
            return Ok(());
        }
        self.check_not_ok(call, status, logged_before)
    }

    #[cold]
    #[inline(never)]
    fn check_not_ok(
        &self,
        call: &'static str,
        status: FmiStatus,
        logged_before: usize,
    ) -> Result<(), SlaveError> {
        status_outcome(&self.sink, &self.name, call, status, logged_before, || {
            self.library.mark_fatal()
        })
    }

    #[inline]
    fn call(
        &mut self,
        call: &'static str,
        f: impl FnOnce(&Fmi1Functions, FmiComponent) -> FmiStatus,
    ) -> Result<(), SlaveError> {
        let functions = self.functions(call)?;
        let before = self.sink.count();
        let status = f(functions, self.component.as_ptr());
        self.check(call, status, before)
    }

    /// `fmiInitializeSlave(tStart, StopTimeDefined, tStop)` with the times
    /// `setup_experiment` gave, once per run: what a get or the end of initialization needs
    /// first (see the module's comment).
    #[inline]
    fn initialized(&mut self) -> Result<(), SlaveError> {
        if self.phase == Phase::Initialized {
            return Ok(());
        }
        let (start, stop) = (self.start_time, self.stop_time);
        // SAFETY: plain values only.
        self.call("fmiInitializeSlave", |f, c| unsafe {
            (f.initialize_slave)(c, start, fmi_bool(stop.is_some()), stop.unwrap_or(0.0))
        })?;
        self.phase = Phase::Initialized;
        Ok(())
    }

    /// `fmiSetDebugLogging`.
    pub fn set_debug_logging(&mut self, on: bool) -> Result<(), SlaveError> {
        const CALL: &str = "fmiSetDebugLogging";
        let set = self.optional(CALL, self.library.functions().set_debug_logging)?;
        // SAFETY: plain values only.
        self.call(CALL, |_, c| unsafe { set(c, fmi_bool(on)) })
    }

    /// `fmiGetString`, copying each string at once: the FMU's pointers are only valid until
    /// its next call.
    pub fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>, SlaveError> {
        const CALL: &str = "fmiGetString";
        let get = self.optional(CALL, self.library.functions().get_string)?;
        self.initialized()?;
        let mut raw: Vec<FmiString> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |_, c| unsafe {
            get(c, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr())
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

    /// `fmiSetString`.
    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<(), SlaveError> {
        const CALL: &str = "fmiSetString";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let set = self.optional(CALL, self.library.functions().set_string)?;
        let owned = values
            .iter()
            .map(|v| CString::new(*v))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| self.error(CALL, "an invalid argument", "a value contains NUL".into()))?;
        let pointers: Vec<FmiString> = owned.iter().map(|s| s.as_ptr()).collect();
        // SAFETY: both buffers hold `vrs.len()` elements; the strings outlive the call.
        self.call(CALL, |_, c| unsafe {
            set(c, vrs.as_ptr(), vrs.len(), pointers.as_ptr())
        })
    }

    /// `fmiGetRealStatus`, e.g. [`FMI_LAST_SUCCESSFUL_TIME`].
    pub fn get_real_status(&mut self, kind: FmiStatusKind) -> Result<f64, SlaveError> {
        const CALL: &str = "fmiGetRealStatus";
        let get = self.optional(CALL, self.library.functions().get_real_status)?;
        let mut value = 0.0;
        // SAFETY: the FMU writes one real.
        self.call(CALL, |_, c| unsafe { get(c, kind, &mut value) })?;
        Ok(value)
    }

    /// `fmiGetStatus`, e.g. [`FMI_DO_STEP_STATUS`].
    pub fn get_status(&mut self, kind: FmiStatusKind) -> Result<FmiStatus, SlaveError> {
        const CALL: &str = "fmiGetStatus";
        let get = self.optional(CALL, self.library.functions().get_status)?;
        let mut value = FMI_OK;
        // SAFETY: the FMU writes one status.
        self.call(CALL, |_, c| unsafe { get(c, kind, &mut value) })?;
        Ok(value)
    }
}

impl Drop for Fmi1Instance {
    fn drop(&mut self) {
        if !self.library.is_fatal() {
            // SAFETY: the component is live and freed exactly here, once.
            unsafe { (self.library.functions().free_slave_instance)(self.component.as_ptr()) };
        }
        // After the free, so that what the FMU logs while freeing still finds the instance.
        logger::unregister(self.component.as_ptr());
    }
}

impl Slave for Fmi1Instance {
    fn name(&self) -> &str {
        &self.name
    }

    fn fmi_version(&self) -> FmiVersion {
        FmiVersion::Fmi1
    }

    /// Records the start and stop time for `fmiInitializeSlave`; FMI 1.0 Co-Simulation
    /// takes no tolerance.
    fn setup_experiment(
        &mut self,
        _tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.functions("fmiInitializeSlave")?;
        self.start_time = start_time;
        self.stop_time = stop_time;
        Ok(())
    }

    /// Nothing to call: until `fmiInitializeSlave` the instance takes parameters and start
    /// values, which is what initialization mode is for.
    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        self.functions("fmiInitializeSlave").map(|_| ())
    }

    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        self.initialized()
    }

    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        const CALL: &str = "fmiSetReal";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.set_real)(c, vrs.as_ptr(), vrs.len(), values.as_ptr())
        })
    }

    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        const CALL: &str = "fmiGetReal";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        self.initialized()?;
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.get_real)(c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        })
    }

    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), SlaveError> {
        const CALL: &str = "fmiSetInteger";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.set_integer)(c, vrs.as_ptr(), vrs.len(), values.as_ptr())
        })
    }

    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), SlaveError> {
        const CALL: &str = "fmiGetInteger";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        self.initialized()?;
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.get_integer)(c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        })
    }

    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), SlaveError> {
        const CALL: &str = "fmiSetBoolean";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        // fmiBoolean is a char.
        let raw: Vec<FmiBoolean> = values.iter().map(|v| fmi_bool(*v)).collect();
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.set_boolean)(c, vrs.as_ptr(), vrs.len(), raw.as_ptr())
        })
    }

    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), SlaveError> {
        const CALL: &str = "fmiGetBoolean";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        self.initialized()?;
        let mut raw = vec![FMI_FALSE; vrs.len()];
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |f, c| unsafe {
            (f.get_boolean)(c, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr())
        })?;
        for (value, raw) in values.iter_mut().zip(raw) {
            *value = raw != FMI_FALSE;
        }
        Ok(())
    }

    fn set_text(&mut self, vrs: &[u32], values: &[String]) -> Result<(), SlaveError> {
        let values: Vec<&str> = values.iter().map(String::as_str).collect();
        self.set_string(vrs, &values)
    }

    fn get_text(&mut self, vrs: &[u32], values: &mut [String]) -> Result<(), SlaveError> {
        const CALL: &str = "fmiGetString";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        self.initialized()?;
        let get = self.optional(CALL, self.library.functions().get_string)?;
        let mut raw: Vec<FmiString> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |_, c| unsafe {
            get(c, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr())
        })?;
        // SAFETY: the FMU's strings, copied before its next call.
        unsafe { crate::importer::copy_strings(&raw, values) }
            .map_err(|i| self.error(CALL, "a NULL string", format!("value reference {}", vrs[i])))
    }

    /// `fmiDoStep(t, h, newStep = fmiTrue)`. FMI 1.0 has no status that says a slave ended
    /// the simulation; what it has is `fmiDiscard` ("the slave computed successfully only a
    /// subinterval of the communication step") with `fmiGetRealStatus(fmiLastSuccessfulTime)`
    /// saying how far it got. cosim cannot repeat a step of an FMI 1.0 slave (it has no
    /// state to go back to), so such a step ends the run at that time, as FMI 2.0's
    /// terminated slave does. A discard the FMU does not explain with a time within the
    /// step, and every other failure, stays the step's error.
    fn do_step(&mut self, current_time: f64, step_size: f64) -> Result<StepOutcome, SlaveError> {
        self.initialized()?;
        // SAFETY: plain values only.
        let error = match self.call("fmiDoStep", |f, c| unsafe {
            (f.do_step)(c, current_time, step_size, FMI_TRUE)
        }) {
            Ok(()) => return Ok(StepOutcome::Complete),
            Err(e) => e,
        };
        if error.status != status_label(FMI_DISCARD) || self.library.is_fatal() {
            return Err(error);
        }
        match self.get_real_status(FMI_LAST_SUCCESSFUL_TIME) {
            Ok(time) if (current_time..=current_time + step_size).contains(&time) => {
                Ok(StepOutcome::Terminated { time: Some(time) })
            }
            _ => Err(error),
        }
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        // SAFETY: the component is live.
        self.call("fmiTerminateSlave", |f, c| unsafe {
            (f.terminate_slave)(c)
        })
    }

    /// `fmiResetSlave`: back to the state after instantiation, so the next run calls
    /// `fmiInitializeSlave` again.
    fn reset(&mut self) -> Result<(), SlaveError> {
        const CALL: &str = "fmiResetSlave";
        let reset = self.optional(CALL, self.library.functions().reset_slave)?;
        // SAFETY: the component is live.
        self.call(CALL, |_, c| unsafe { reset(c) })?;
        self.phase = Phase::Instantiated;
        Ok(())
    }

    fn can_interpolate_inputs(&self) -> bool {
        self.interpolates_inputs
    }

    fn max_output_derivative_order(&self) -> u32 {
        self.output_derivative_order
    }

    /// `fmiSetRealInputDerivatives`.
    fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<(), SlaveError> {
        const CALL: &str = "fmiSetRealInputDerivatives";
        self.check_lengths(CALL, vrs.len(), orders.len())?;
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let set = self.optional(CALL, self.library.functions().set_real_input_derivatives)?;
        // SAFETY: the three buffers hold `vrs.len()` elements.
        self.call(CALL, |_, c| unsafe {
            set(c, vrs.as_ptr(), vrs.len(), orders.as_ptr(), values.as_ptr())
        })
    }

    /// `fmiGetRealOutputDerivatives`.
    fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<(), SlaveError> {
        const CALL: &str = "fmiGetRealOutputDerivatives";
        self.check_lengths(CALL, vrs.len(), orders.len())?;
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let get = self.optional(CALL, self.library.functions().get_real_output_derivatives)?;
        self.initialized()?;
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_status_has_its_fmi1_name() {
        let names: Vec<String> = (-1..=6).map(status_label).collect();
        assert_eq!(
            names,
            [
                "status -1",
                "fmiOK",
                "fmiWarning",
                "fmiDiscard",
                "fmiError",
                "fmiFatal",
                "fmiPending",
                "status 6"
            ]
        );
    }

    #[test]
    fn the_table_has_every_co_simulation_function_of_the_standard() {
        let mut names = Fmi1Functions::NAMES.to_vec();
        names.sort_unstable();
        let mut standard = vec![
            "fmiGetTypesPlatform",
            "fmiGetVersion",
            "fmiSetDebugLogging",
            "fmiGetReal",
            "fmiGetInteger",
            "fmiGetBoolean",
            "fmiGetString",
            "fmiSetReal",
            "fmiSetInteger",
            "fmiSetBoolean",
            "fmiSetString",
            "fmiInstantiateSlave",
            "fmiInitializeSlave",
            "fmiTerminateSlave",
            "fmiResetSlave",
            "fmiFreeSlaveInstance",
            "fmiSetRealInputDerivatives",
            "fmiGetRealOutputDerivatives",
            "fmiCancelStep",
            "fmiDoStep",
            "fmiGetStatus",
            "fmiGetRealStatus",
            "fmiGetIntegerStatus",
            "fmiGetBooleanStatus",
            "fmiGetStringStatus",
        ];
        standard.sort_unstable();
        assert_eq!(names, standard);
    }
}
