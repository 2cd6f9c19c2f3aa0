//! FMI 1.0 Model Exchange: an instance of a binary without an `Implementation` element,
//! made with `fmiInstantiateModel` and integrated by the same [`MeSlave`] as an FMI 2.0 or
//! 3.0 one, through [`ModelExchange`].
//!
//! FMI 1.0 Model Exchange has no modes to enter: `fmiInitialize` ends the phase in which
//! start values are set and runs the initial event iteration itself, giving its
//! `fmiEventInfo`; `fmiEventUpdate` is the event iteration of any later event. So entering
//! event and continuous-time mode call nothing here, the first `update_discrete_states`
//! after `fmiInitialize` answers with that call's event info (and calls `fmiEventUpdate`
//! only while it says the iteration has not converged), and every later one calls
//! `fmiEventUpdate(intermediateResults = fmiFalse)`. As for Co-Simulation
//! ([`super::Fmi1Instance`]), `fmiInitialize` is made by the first call that needs it: a
//! get (the initial exchange reads outputs), or else `exit_initialization_mode`. There is
//! no FMU state to save and no reset: `--adaptive` refuses such an FMU, and a sweep makes a
//! new instance for each run.
//!
//! [`MeSlave`]: crate::importer::model_exchange::MeSlave

use std::ffi::{c_void, CString};
use std::ptr::NonNull;
use std::sync::Arc;

use super::abi::*;
use super::library::{Fmi1MeFunctions, Fmi1MeLibrary};
use super::{c_argument, calloc, fmi_bool, free, logger, status_outcome};
use crate::importer::error::ImportError;
use crate::importer::instance::InstanceOptions;
use crate::importer::logger::{LogMessage, LogSink};
use crate::importer::model_exchange::{finite, EventUpdate, ModelExchange};
use crate::slave::{FmiVersion, Slave, SlaveError, StepOutcome};

/// What `fmiInstantiateModel` gets besides the instance name: FMI 1.0 Model Exchange
/// passes no FMU location.
#[derive(Clone, Debug)]
pub struct Fmi1MeSetup {
    pub guid: String,
}

/// One FMI 1.0 Model Exchange instance. Dropping it calls `fmiFreeModelInstance` and
/// nothing else (after `fmiFatal` on any instance of the library, not even that).
pub struct Fmi1MeInstance {
    component: NonNull<c_void>,
    name: String,
    sink: Arc<LogSink>,
    // Kept for the instance's life, as for Co-Simulation: FMUs have been seen to keep them.
    _arguments: [CString; 2],
    initialized: bool,
    start_time: f64,
    tolerance: Option<f64>,
    /// What `fmiInitialize` said, for the initial event iteration.
    initial_event: Option<FmiEventInfo>,
    // Last: the code the component belongs to stays loaded until after the free.
    library: Arc<Fmi1MeLibrary>,
}

// SAFETY: as for the Co-Simulation `Fmi1Instance`: FMI 1.0 does not tie an instance to a
// thread, only forbids concurrent calls on it, which `&mut self` rules out.
unsafe impl Send for Fmi1MeInstance {}

impl std::fmt::Debug for Fmi1MeInstance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmi1MeInstance")
            .field("name", &self.name)
            .field("library", &self.library.path())
            .finish_non_exhaustive()
    }
}

fn flag(value: FmiBoolean) -> bool {
    value != FMI_FALSE
}

impl Fmi1MeInstance {
    /// `fmiInstantiateModel(name, GUID, callbacks, loggingOn)`.
    pub fn instantiate(
        library: Arc<Fmi1MeLibrary>,
        name: &str,
        setup: &Fmi1MeSetup,
        options: &InstanceOptions,
    ) -> Result<Fmi1MeInstance, ImportError> {
        const CALL: &str = "fmiInstantiateModel";
        if name.trim().is_empty() {
            return Err(ImportError::InvalidArgument {
                what: "instance name",
                value: name.to_owned(),
                reason: "an instance needs a name that is not empty or only whitespace",
            });
        }
        if library.is_fatal() {
            return Err(ImportError::Fmi1InstantiateFailed {
                call: CALL,
                instance: name.to_owned(),
                path: library.path().to_owned(),
                log: vec!["not attempted: an instance of this FMU returned fmiFatal".into()],
            });
        }
        let arguments = [
            c_argument("instance name", name)?,
            c_argument("GUID", &setup.guid)?,
        ];
        let sink = LogSink::new(name, options.verbose);
        let callbacks = FmiMeCallbackFunctions {
            logger: Some(logger::cosim_fmi1_logger),
            allocate_memory: Some(calloc),
            free_memory: Some(free),
        };
        let component = {
            let _routing = logger::Instantiating::new(&sink);
            // SAFETY: the strings are valid for the call and kept for the instance's life;
            // the callbacks are copied by the FMU (passed by value).
            unsafe {
                (library.functions().instantiate_model)(
                    arguments[0].as_ptr(),
                    arguments[1].as_ptr(),
                    callbacks,
                    fmi_bool(options.logging_on),
                )
            }
        };
        let Some(component) = NonNull::new(component) else {
            return Err(ImportError::Fmi1InstantiateFailed {
                call: CALL,
                instance: name.to_owned(),
                path: library.path().to_owned(),
                log: sink.messages().iter().map(LogMessage::line).collect(),
            });
        };
        logger::register(component.as_ptr(), &sink);
        Ok(Fmi1MeInstance {
            component,
            name: name.to_owned(),
            sink,
            _arguments: arguments,
            initialized: false,
            start_time: 0.0,
            tolerance: None,
            initial_event: None,
            library,
        })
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

    fn functions(&self, call: &'static str) -> Result<&Fmi1MeFunctions, SlaveError> {
        if self.library.is_fatal() {
            return Err(self.error(
                call,
                "refused after fmiFatal",
                format!(
                    "an instance of {} returned fmiFatal earlier; only dropping is allowed",
                    self.library.path().display()
                ),
            ));
        }
        Ok(self.library.functions())
    }

    fn call(
        &mut self,
        call: &'static str,
        f: impl FnOnce(&Fmi1MeFunctions, FmiComponent) -> FmiStatus,
    ) -> Result<(), SlaveError> {
        let functions = self.functions(call)?;
        let before = self.sink.count();
        let status = f(functions, self.component.as_ptr());
        if status == FMI_OK {
            return Ok(());
        }
        status_outcome(&self.sink, &self.name, call, status, before, || {
            self.library.mark_fatal()
        })
    }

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

    /// `fmiInitialize(toleranceControlled, relativeTolerance, &eventInfo)` once per
    /// instance, with the tolerance `setup_experiment` gave (see the module's comment).
    fn initialized(&mut self) -> Result<(), SlaveError> {
        const CALL: &str = "fmiInitialize";
        if self.initialized {
            return Ok(());
        }
        let tolerance = self.tolerance;
        let mut info = FmiEventInfo::default();
        // SAFETY: plain values and one fmiEventInfo for the FMU to fill.
        self.call(CALL, |f, c| unsafe {
            (f.initialize)(
                c,
                fmi_bool(tolerance.is_some()),
                tolerance.unwrap_or(0.0),
                &mut info,
            )
        })?;
        self.initialized = true;
        self.initial_event = Some(info);
        Ok(())
    }

    /// A vector the FMU fills, each value of which must be finite; an empty one is not
    /// asked for (a model without states or indicators).
    fn get_vector(
        &mut self,
        call: &'static str,
        what: &str,
        pick: fn(&Fmi1MeFunctions) -> FmiGetVectorFn,
        values: &mut [f64],
    ) -> Result<(), SlaveError> {
        if values.is_empty() {
            return Ok(());
        }
        let f = pick(self.functions(call)?);
        // SAFETY: `values` holds `values.len()` reals for the FMU to write.
        self.call(call, |_, c| unsafe {
            f(c, values.as_mut_ptr(), values.len())
        })?;
        finite(&self.name, call, what, values)
    }
}

/// An `fmiEventInfo` that `call` gave, as the event loop reads it.
fn read_event_info(
    slave: &str,
    call: &'static str,
    info: FmiEventInfo,
) -> Result<EventUpdate, SlaveError> {
    let next = flag(info.upcoming_time_event).then_some(info.next_event_time);
    if let Some(t) = next.filter(|t| !t.is_finite()) {
        return Err(SlaveError {
            slave: slave.to_owned(),
            call,
            status: "a next event time that is not finite".into(),
            message: format!("nextEventTime = {t}"),
        });
    }
    Ok(EventUpdate {
        discrete_states_need_update: !flag(info.iteration_converged),
        terminate_simulation: flag(info.terminate_simulation),
        // Other variables are the states now: their nominals are others too.
        nominals_changed: flag(info.state_value_references_changed),
        values_changed: flag(info.state_values_changed),
        // FMI 1.0 has no nextEventTimeDefined: upcomingTimeEvent says whether it holds.
        next_event_time: next,
    })
}

impl Drop for Fmi1MeInstance {
    fn drop(&mut self) {
        if !self.library.is_fatal() {
            // SAFETY: the component is live and freed exactly here, once.
            unsafe { (self.library.functions().free_model_instance)(self.component.as_ptr()) };
        }
        // After the free, so that what the FMU logs while freeing still finds the instance.
        logger::unregister(self.component.as_ptr());
    }
}

impl Slave for Fmi1MeInstance {
    fn name(&self) -> &str {
        &self.name
    }

    fn fmi_version(&self) -> FmiVersion {
        FmiVersion::Fmi1
    }

    /// Records the start time for `fmiSetTime` and the tolerance for `fmiInitialize`;
    /// FMI 1.0 Model Exchange takes no stop time.
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        _stop_time: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.functions("fmiInitialize")?;
        self.tolerance = tolerance;
        self.start_time = start_time;
        Ok(())
    }

    /// `fmiSetTime(tStart)`: the time `fmiInitialize` initializes at. Start values are set
    /// after it, before `fmiInitialize`, as for Co-Simulation.
    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        let start = self.start_time;
        // SAFETY: a plain value.
        self.call("fmiSetTime", |f, c| unsafe { (f.set_time)(c, start) })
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
            *value = flag(raw);
        }
        Ok(())
    }

    fn set_text(&mut self, vrs: &[u32], values: &[String]) -> Result<(), SlaveError> {
        const CALL: &str = "fmiSetString";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        let set = self.library.functions().set_string.ok_or_else(|| {
            self.error(
                CALL,
                "not exported",
                "the binary has no fmiSetString".into(),
            )
        })?;
        let owned = values
            .iter()
            .map(|v| CString::new(v.as_str()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| self.error(CALL, "an invalid argument", "a value contains NUL".into()))?;
        let pointers: Vec<FmiString> = owned.iter().map(|s| s.as_ptr()).collect();
        // SAFETY: both buffers hold `vrs.len()` elements; the strings outlive the call.
        self.call(CALL, |_, c| unsafe {
            set(c, vrs.as_ptr(), vrs.len(), pointers.as_ptr())
        })
    }

    fn get_text(&mut self, vrs: &[u32], values: &mut [String]) -> Result<(), SlaveError> {
        const CALL: &str = "fmiGetString";
        self.check_lengths(CALL, vrs.len(), values.len())?;
        self.initialized()?;
        let get = self.library.functions().get_string.ok_or_else(|| {
            self.error(
                CALL,
                "not exported",
                "the binary has no fmiGetString".into(),
            )
        })?;
        let mut raw: Vec<FmiString> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: both buffers hold `vrs.len()` elements.
        self.call(CALL, |_, c| unsafe {
            get(c, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr())
        })?;
        // SAFETY: the FMU's strings, copied before its next call.
        unsafe { crate::importer::copy_strings(&raw, values) }
            .map_err(|i| self.error(CALL, "a NULL string", format!("value reference {}", vrs[i])))
    }

    /// A Model Exchange instance takes no steps: the [`MeSlave`] around it integrates.
    ///
    /// [`MeSlave`]: crate::importer::model_exchange::MeSlave
    fn do_step(&mut self, _current_time: f64, _step_size: f64) -> Result<StepOutcome, SlaveError> {
        Err(self.error(
            "fmiDoStep",
            "not supported",
            "an FMI 1.0 Model Exchange instance is integrated by the master, not stepped".into(),
        ))
    }

    /// `fmiTerminate`, which FMI 1.0 allows only after `fmiInitialize`.
    fn terminate(&mut self) -> Result<(), SlaveError> {
        if !self.initialized {
            return Ok(());
        }
        // SAFETY: the component is live.
        self.call("fmiTerminate", |f, c| unsafe { (f.terminate)(c) })
    }

    fn reset(&mut self) -> Result<(), SlaveError> {
        Err(self.error(
            "fmiInstantiateModel",
            "not supported",
            "FMI 1.0 Model Exchange has no reset: a new instance is needed".into(),
        ))
    }
}

impl ModelExchange for Fmi1MeInstance {
    fn set_time(&mut self, time: f64) -> Result<(), SlaveError> {
        // SAFETY: a plain value.
        self.call("fmiSetTime", |f, c| unsafe { (f.set_time)(c, time) })
    }

    fn set_continuous_states(&mut self, states: &[f64]) -> Result<(), SlaveError> {
        if states.is_empty() {
            return Ok(());
        }
        // SAFETY: `states` holds `states.len()` reals.
        self.call("fmiSetContinuousStates", |f, c| unsafe {
            (f.set_continuous_states)(c, states.as_ptr(), states.len())
        })
    }

    fn get_derivatives(&mut self, derivatives: &mut [f64]) -> Result<(), SlaveError> {
        self.get_vector(
            "fmiGetDerivatives",
            "derivative",
            |f| f.get_derivatives,
            derivatives,
        )
    }

    fn get_event_indicators(&mut self, indicators: &mut [f64]) -> Result<(), SlaveError> {
        self.get_vector(
            "fmiGetEventIndicators",
            "event indicator",
            |f| f.get_event_indicators,
            indicators,
        )
    }

    fn get_continuous_states(&mut self, states: &mut [f64]) -> Result<(), SlaveError> {
        self.get_vector(
            "fmiGetContinuousStates",
            "state",
            |f| f.get_continuous_states,
            states,
        )
    }

    fn get_nominals_of_continuous_states(
        &mut self,
        nominals: &mut [f64],
    ) -> Result<(), SlaveError> {
        const CALL: &str = "fmiGetNominalContinuousStates";
        self.get_vector(
            CALL,
            "nominal",
            |f| f.get_nominal_continuous_states,
            nominals,
        )?;
        match nominals.iter().position(|n| *n == 0.0) {
            Some(i) => Err(self.error(
                CALL,
                "a zero nominal",
                format!("the nominal of state {i} is 0, which leaves no absolute tolerance"),
            )),
            None => Ok(()),
        }
    }

    /// FMI 1.0 has no event mode: `fmiEventUpdate` is called at the event itself.
    fn enter_event_mode(&mut self) -> Result<(), SlaveError> {
        self.functions("fmiEventUpdate").map(|_| ())
    }

    /// The event info of `fmiInitialize` once, then `fmiEventUpdate(intermediateResults =
    /// fmiFalse)`, which iterates inside the FMU until it converges.
    fn update_discrete_states(&mut self) -> Result<EventUpdate, SlaveError> {
        if let Some(info) = self.initial_event.take() {
            return read_event_info(&self.name, "fmiInitialize", info);
        }
        const CALL: &str = "fmiEventUpdate";
        let mut info = FmiEventInfo::default();
        // SAFETY: a plain value and one fmiEventInfo for the FMU to fill.
        self.call(CALL, |f, c| unsafe {
            (f.event_update)(c, FMI_FALSE, &mut info)
        })?;
        read_event_info(&self.name, CALL, info)
    }

    /// FMI 1.0 has no continuous-time mode to enter.
    fn enter_continuous_time_mode(&mut self) -> Result<(), SlaveError> {
        self.functions("fmiEventUpdate").map(|_| ())
    }

    /// `fmiCompletedIntegratorStep(&callEventUpdate)`: FMI 1.0 cannot end the simulation
    /// there, only ask for an event.
    fn completed_integrator_step(
        &mut self,
        _no_set_fmu_state_prior: bool,
    ) -> Result<(bool, bool), SlaveError> {
        let mut call_event_update = FMI_FALSE;
        // SAFETY: one out-pointer to a local.
        self.call("fmiCompletedIntegratorStep", |f, c| unsafe {
            (f.completed_integrator_step)(c, &mut call_event_update)
        })?;
        Ok((flag(call_event_update), false))
    }

    fn update_call(&self) -> &'static str {
        "fmiEventUpdate"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_every_model_exchange_function_of_the_standard() {
        let mut names = Fmi1MeFunctions::NAMES.to_vec();
        names.sort_unstable();
        // fmiModelFunctions.h of FMI 1.0, in its order.
        let mut standard = vec![
            "fmiGetModelTypesPlatform",
            "fmiGetVersion",
            "fmiInstantiateModel",
            "fmiFreeModelInstance",
            "fmiSetDebugLogging",
            "fmiSetTime",
            "fmiSetContinuousStates",
            "fmiCompletedIntegratorStep",
            "fmiSetReal",
            "fmiSetInteger",
            "fmiSetBoolean",
            "fmiSetString",
            "fmiInitialize",
            "fmiGetDerivatives",
            "fmiGetEventIndicators",
            "fmiGetReal",
            "fmiGetInteger",
            "fmiGetBoolean",
            "fmiGetString",
            "fmiEventUpdate",
            "fmiGetContinuousStates",
            "fmiGetNominalContinuousStates",
            "fmiGetStateValueReferences",
            "fmiTerminate",
        ];
        standard.sort_unstable();
        assert_eq!(names, standard);
    }

    #[test]
    fn the_event_info_is_read_as_fmi_1_0_defines_it() {
        let info = FmiEventInfo {
            iteration_converged: FMI_FALSE,
            state_value_references_changed: FMI_TRUE,
            state_values_changed: FMI_TRUE,
            terminate_simulation: FMI_FALSE,
            upcoming_time_event: FMI_TRUE,
            next_event_time: 2.5,
        };
        let update = read_event_info("m", "fmiEventUpdate", info).unwrap();
        assert_eq!(
            update,
            EventUpdate {
                discrete_states_need_update: true,
                terminate_simulation: false,
                nominals_changed: true,
                values_changed: true,
                next_event_time: Some(2.5),
            }
        );
        // Without upcomingTimeEvent the time is not one, whatever it holds.
        let done = FmiEventInfo {
            iteration_converged: FMI_TRUE,
            terminate_simulation: FMI_TRUE,
            next_event_time: f64::NAN,
            ..FmiEventInfo::default()
        };
        let update = read_event_info("m", "fmiEventUpdate", done).unwrap();
        assert!(!update.discrete_states_need_update && update.terminate_simulation);
        assert_eq!(update.next_event_time, None);
        let bad = FmiEventInfo {
            upcoming_time_event: FMI_TRUE,
            next_event_time: f64::INFINITY,
            ..done
        };
        let error = read_event_info("m", "fmiEventUpdate", bad).unwrap_err();
        assert_eq!(error.status, "a next event time that is not finite");
    }

    #[test]
    fn the_event_info_has_the_c_layout() {
        // Five chars, padding to the double's alignment, the double.
        assert_eq!(std::mem::size_of::<FmiEventInfo>(), 16);
        assert_eq!(std::mem::offset_of!(FmiEventInfo, next_event_time), 8);
        assert_eq!(std::mem::size_of::<FmiMeCallbackFunctions>(), 24);
    }
}
