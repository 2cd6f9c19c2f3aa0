//! What a coupling algorithm needs of one co-simulation slave. An FMU instance loaded in
//! this process implements it, and so can a slave in a child process or a test mock, so
//! the algorithms know nothing of libraries, files or pipes.

use thiserror::Error;

/// A failed call on a slave: which slave, which FMI call, what it returned.
#[derive(Clone, Debug, PartialEq, Error)]
#[error("{slave}: {call} returned {status}{}", detail(call, .message))]
pub struct SlaveError {
    pub slave: String,
    pub call: &'static str,
    /// The FMI status name (`fmi2Error`, `fmi2Discard`, ...) or a description such as
    /// "a NaN output" when the failure was detected by the master.
    pub status: String,
    pub message: String,
}

fn detail(call: &str, message: &str) -> String {
    // An FMU that names the call in its message (ours do) would have it said twice.
    let message = message
        .strip_prefix(call)
        .and_then(|m| m.strip_prefix(": "))
        .unwrap_or(message);
    if message.is_empty() {
        String::new()
    } else {
        format!(": {message}")
    }
}

/// The FMI version a slave's messages speak: the `Slave` trait names its calls as FMI 2.0
/// does, and a slave of another version says them in its own words.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FmiVersion {
    Fmi1,
    #[default]
    Fmi2,
    Fmi3,
}

impl FmiVersion {
    /// This version's name of the call FMI 2.0 names `fmi2_call` (the vocabulary of
    /// [`Slave`]); a name this version does not rename is returned as it is.
    pub fn call(self, fmi2_call: &'static str) -> &'static str {
        match self {
            FmiVersion::Fmi1 => match fmi2_call {
                "fmi2Instantiate" => "fmiInstantiateSlave",
                // FMI 1.0 has one call where 2.0 has three.
                "fmi2SetupExperiment"
                | "fmi2EnterInitializationMode"
                | "fmi2ExitInitializationMode" => "fmiInitializeSlave",
                "fmi2SetReal" => "fmiSetReal",
                "fmi2GetReal" => "fmiGetReal",
                "fmi2SetInteger" => "fmiSetInteger",
                "fmi2GetInteger" => "fmiGetInteger",
                "fmi2SetBoolean" => "fmiSetBoolean",
                "fmi2GetBoolean" => "fmiGetBoolean",
                "fmi2GetString" => "fmiGetString",
                "fmi2SetString" => "fmiSetString",
                "fmi2DoStep" => "fmiDoStep",
                "fmi2Terminate" => "fmiTerminateSlave",
                "fmi2Reset" => "fmiResetSlave",
                "fmi2FreeInstance" => "fmiFreeSlaveInstance",
                "fmi2SetRealInputDerivatives" => "fmiSetRealInputDerivatives",
                "fmi2GetRealOutputDerivatives" => "fmiGetRealOutputDerivatives",
                other => other,
            },
            FmiVersion::Fmi2 => fmi2_call,
            FmiVersion::Fmi3 => match fmi2_call {
                "fmi2Instantiate" => "fmi3InstantiateCoSimulation",
                // FMI 3.0 passes the experiment to fmi3EnterInitializationMode.
                "fmi2SetupExperiment" | "fmi2EnterInitializationMode" => {
                    "fmi3EnterInitializationMode"
                }
                "fmi2ExitInitializationMode" => "fmi3ExitInitializationMode",
                "fmi2SetReal" => "fmi3SetFloat64",
                "fmi2GetReal" => "fmi3GetFloat64",
                "fmi2SetInteger" => "fmi3SetInt32",
                "fmi2GetInteger" => "fmi3GetInt32",
                "fmi2SetBoolean" => "fmi3SetBoolean",
                "fmi2GetBoolean" => "fmi3GetBoolean",
                "fmi2GetString" => "fmi3GetString",
                "fmi2SetString" => "fmi3SetString",
                "fmi2DoStep" => "fmi3DoStep",
                "fmi2Terminate" => "fmi3Terminate",
                "fmi2Reset" => "fmi3Reset",
                "fmi2GetFMUstate" => "fmi3GetFMUState",
                "fmi2SetFMUstate" => "fmi3SetFMUState",
                "fmi2FreeInstance" => "fmi3FreeInstance",
                "fmi2GetRealOutputDerivatives" => "fmi3GetOutputDerivatives",
                other => other,
            },
        }
    }

    /// This version's name of a status code, or `status N` for one outside the standard.
    pub fn status(self, status: i32) -> String {
        let name = match self {
            // FMI 1.0's fmiStatus has FMI 2.0's codes under its own names.
            FmiVersion::Fmi1 => fmi2::abi::status_name(status)
                .and_then(|name| name.strip_prefix("fmi2"))
                .map(|bare| match bare {
                    "OK" => "fmiOK",
                    "Warning" => "fmiWarning",
                    "Discard" => "fmiDiscard",
                    "Error" => "fmiError",
                    "Fatal" => "fmiFatal",
                    _ => "fmiPending",
                }),
            FmiVersion::Fmi2 => fmi2::abi::status_name(status),
            FmiVersion::Fmi3 => fmi3::abi::status_name(status),
        };
        name.map(str::to_owned)
            .unwrap_or_else(|| format!("status {status}"))
    }
}

/// How one `fmi2DoStep` ended, when it did not fail.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepOutcome {
    /// The slave is at the end of the step.
    Complete,
    /// The slave ended the simulation during the step: `fmi2DoStep` returned `fmi2Discard`
    /// and `fmi2GetBooleanStatus(fmi2Terminated)` said true, which is how FMI 2.0 lets a
    /// slave stop a run normally (a model that reached its final state). `time` is what
    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)` answered, `None` when the slave gave no
    /// usable answer.
    Terminated { time: Option<f64> },
}

fn unsupported(slave: &str, call: &'static str, message: &str) -> SlaveError {
    SlaveError {
        slave: slave.to_string(),
        call,
        status: "not supported".into(),
        message: message.into(),
    }
}

const NO_STATE: &str = "this slave cannot save and restore its state";

pub trait Slave {
    /// The instance name, used in every message about this slave.
    fn name(&self) -> &str;
    /// Whose names its calls go by in messages about it ([`FmiVersion::call`]).
    fn fmi_version(&self) -> FmiVersion {
        FmiVersion::Fmi2
    }
    /// `fmi2SetupExperiment`; `tolerance` is the relative tolerance (`toleranceDefined`
    /// when it is `Some`).
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), SlaveError>;
    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError>;
    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError>;
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError>;
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError>;
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), SlaveError>;
    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), SlaveError>;
    /// FMI 3.0 Int64/UInt64 values; only an FMI 3.0 slave has variables that take them.
    fn set_integer64(&mut self, _vrs: &[u32], _values: &[i128]) -> Result<(), SlaveError> {
        Err(self.no_integer64("fmi3SetInt64"))
    }
    fn get_integer64(&mut self, _vrs: &[u32], _values: &mut [i128]) -> Result<(), SlaveError> {
        Err(self.no_integer64("fmi3GetInt64"))
    }
    #[doc(hidden)]
    fn no_integer64(&self, call: &'static str) -> SlaveError {
        SlaveError {
            slave: self.name().to_owned(),
            call,
            status: "not supported".into(),
            message: "this slave carries no Int64/UInt64 values".into(),
        }
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), SlaveError>;
    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), SlaveError>;
    /// The values of String variables, and of FMI 3.0 Binary ones as lowercase hexadecimal
    /// (two digits a byte, as the Reference FMUs' results write them), each replacing the
    /// text in its slot so that a recorder's buffers are reused. For recording: the master
    /// exchanges no String values.
    /// Sets String variables (FMI 3.0 Binary ones from hexadecimal): start values and
    /// input-file columns; no connection carries text.
    fn set_text(&mut self, _vrs: &[u32], _values: &[String]) -> Result<(), SlaveError> {
        Err(unsupported(
            self.name(),
            self.fmi_version().call("fmi2SetString"),
            "this slave takes no String values",
        ))
    }
    fn get_text(&mut self, _vrs: &[u32], _values: &mut [String]) -> Result<(), SlaveError> {
        Err(unsupported(
            self.name(),
            self.fmi_version().call("fmi2GetString"),
            "this slave gives no String values",
        ))
    }
    /// `fmi2DoStep`; a slave that ends the simulation normally is not an error (see
    /// [`StepOutcome::Terminated`]).
    fn do_step(&mut self, current_time: f64, step_size: f64) -> Result<StepOutcome, SlaveError>;
    fn terminate(&mut self) -> Result<(), SlaveError>;
    /// `fmi2Reset`: back to the state right after instantiation, so that a run can follow
    /// another on the same instance (a sweep does). Refused by a slave that cannot; its
    /// caller then makes a new one.
    fn reset(&mut self) -> Result<(), SlaveError> {
        Err(unsupported(
            self.name(),
            self.fmi_version().call("fmi2Reset"),
            "this slave cannot be reset",
        ))
    }

    /// Whether the slave takes input derivatives (FMI 2.0 `canInterpolateInputs`): false
    /// unless it says so, and then a master passes it the plain held values.
    fn can_interpolate_inputs(&self) -> bool {
        false
    }
    /// `fmi2SetRealInputDerivatives`: `values[i]` is the `orders[i]`-th time derivative of
    /// the real input `vrs[i]` at the current communication point. Refused by a slave that
    /// does not implement it.
    fn set_real_input_derivatives(
        &mut self,
        _vrs: &[u32],
        _orders: &[i32],
        _values: &[f64],
    ) -> Result<(), SlaveError> {
        Err(SlaveError {
            slave: self.name().to_string(),
            call: self.fmi_version().call("fmi2SetRealInputDerivatives"),
            status: "not supported".into(),
            message: "this slave takes no input derivatives".into(),
        })
    }

    /// The highest order of time derivative of its Real outputs the slave computes (FMI
    /// 2.0 `maxOutputDerivativeOrder`); 0 when it computes none.
    fn max_output_derivative_order(&self) -> u32 {
        0
    }
    /// `fmi2GetRealOutputDerivatives`: `values[i]` gets the `orders[i]`-th time derivative
    /// of the real output `vrs[i]` at the current communication point.
    fn get_real_output_derivatives(
        &mut self,
        _vrs: &[u32],
        _orders: &[i32],
        _values: &mut [f64],
    ) -> Result<(), SlaveError> {
        Err(SlaveError {
            slave: self.name().to_string(),
            call: self.fmi_version().call("fmi2GetRealOutputDerivatives"),
            status: "not supported".into(),
            message: "this slave computes no output derivatives".into(),
        })
    }

    /// Whether the slave can save and restore its state (FMI `canGetAndSetFMUstate`),
    /// which retrying a rejected communication step needs.
    fn can_save_state(&self) -> bool {
        false
    }
    /// Saves the slave's current state, replacing the one saved before and reusing its
    /// memory (`fmi2GetFMUstate` on the previous state), so that saving at every point
    /// allocates nothing after the first.
    fn save_state(&mut self) -> Result<(), SlaveError> {
        Err(unsupported(
            self.name(),
            self.fmi_version().call("fmi2GetFMUstate"),
            NO_STATE,
        ))
    }
    /// Returns the slave to the state saved last ([`Slave::save_state`]).
    fn restore_state(&mut self) -> Result<(), SlaveError> {
        Err(unsupported(
            self.name(),
            self.fmi_version().call("fmi2SetFMUstate"),
            NO_STATE,
        ))
    }

    /// Makes [`Slave::do_step`] return at each event of a step, once just before the event
    /// is handled and once just after (unless it falls on the step's end), so that a caller
    /// can record the slave there, as FMPy's `record_events` does; the caller then steps on
    /// from [`Slave::paused_at`] to the same end. Returns whether the slave does (a Model
    /// Exchange slave in this process does; a Co-Simulation one has no events to show).
    fn pause_at_events(&mut self, _on: bool) -> bool {
        false
    }
    /// Where the last [`Slave::do_step`] paused at an event, or `None` when it reached
    /// the end of its step.
    fn paused_at(&self) -> Option<f64> {
        None
    }

    // Batching, for a slave in another process, where a round trip costs far more than
    // the call. In-process these do nothing and every call takes effect when made.

    /// Lets the slave hold back its `set_*` calls, [`Slave::save_state`] and
    /// [`Slave::restore_state`] (they return `Ok`) and send them with its next other call,
    /// whose result is then the first failure among them and it. A caller
    /// that turns this on calls [`Slave::flush`] wherever an error must surface where the
    /// set was made: before a call on another slave that could fail, and before a row is
    /// recorded. Returns whether the slave holds sets back (an in-process slave never does,
    /// so a caller whose slaves all say no need not flush).
    fn hold_sets(&mut self, _hold: bool) -> bool {
        false
    }
    /// The outcome of the calls held back: the first that failed, named as itself.
    fn flush(&mut self) -> Result<(), SlaveError> {
        Ok(())
    }
    /// Whether calls are held back whose outcome [`Slave::flush`] has not told yet (so
    /// that a caller can keep their order against other slaves' without a flush where
    /// none is needed).
    fn holding(&self) -> bool {
        false
    }
    /// Sends `fmi2DoStep(current_time, step_size)` ahead, so that the slaves step at once
    /// while the caller records; the next call must be [`Slave::do_step`] with the same
    /// arguments (or [`Slave::flush`] before it), which returns the step's outcome.
    fn start_step(&mut self, _current_time: f64, _step_size: f64) {}
    /// Sends [`Slave::save_state`] ahead, as [`Slave::start_step`] sends a step: the next
    /// call but [`Slave::flush`] and [`Slave::start_step`] must be `save_state`, which
    /// then holds back (or tells) the outcome of the save already made; a flush before it
    /// does not tell that outcome.
    fn start_save(&mut self) {}
}
