//! One FMU instance: the state machine, value-reference checks, time keeping and logging,
//! in safe Rust over slices. `entry` turns C pointers into these slices.

use std::ffi::CString;

use model_description::table::{ModelTable, VariableDef, VariableType};

use super::machine::{self, MachineState};
use super::{Model, Phase};
use crate::abi::*;
use fmu_model::shared::{
    check_length, not_settable, settable, wrong_interface, Categories, Clock, Interface,
    StateFields,
};

pub(crate) use fmu_model::boundary::{to_c_string, CallResult, Failure};
use fmu_model::boundary::{Guarded, Status, ERROR, FATAL};

/// The base types of FMI 2.0 scalar variables, used to index value references.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum BaseType {
    Real,
    Integer,
    Boolean,
}

impl BaseType {
    fn of(v: &VariableDef) -> BaseType {
        match v.variable_type {
            VariableType::Real { .. } => BaseType::Real,
            VariableType::Integer { .. } => BaseType::Integer,
            VariableType::Boolean { .. } => BaseType::Boolean,
        }
    }
    fn name(self) -> &'static str {
        match self {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
            BaseType::Boolean => "Boolean",
        }
    }
}

/// Value reference -> variable, per base type, built once so that lookups in the step loop
/// are an index, not a search.
#[derive(Clone)]
struct VrIndex {
    slots: Vec<Option<&'static VariableDef>>,
    /// Per value reference, [`KNOWN`] and whether it may be set before and after
    /// initialization, worked out once from causality and variability: the check of each
    /// value of a get or set is one byte tested against one mask.
    flags: Vec<u8>,
}

const KNOWN: u8 = 1;
const SETTABLE_BEFORE: u8 = 2;
const SETTABLE_AFTER: u8 = 4;
/// A continuous input: what Model Exchange's Continuous-Time Mode lets a host set.
const SETTABLE_CONTINUOUS: u8 = 8;

impl VrIndex {
    fn build(table: &'static ModelTable, base: BaseType) -> VrIndex {
        let vars = || table.variables.iter().filter(|v| BaseType::of(v) == base);
        let len = vars()
            .map(|v| v.value_reference as usize + 1)
            .max()
            .unwrap_or(0);
        let mut slots = vec![None; len];
        let mut flags = vec![0; len];
        for v in vars() {
            let r = v.value_reference as usize;
            slots[r] = Some(v);
            flags[r] = KNOWN
                | if settable(v, false) {
                    SETTABLE_BEFORE
                } else {
                    0
                }
                | if settable(v, true) { SETTABLE_AFTER } else { 0 }
                | if v.causality == model_description::table::Causality::Input
                    && v.variability == model_description::table::Variability::Continuous
                {
                    SETTABLE_CONTINUOUS
                } else {
                    0
                };
        }
        VrIndex { slots, flags }
    }
    #[inline]
    fn get(&self, vr: u32) -> Option<&'static VariableDef> {
        self.slots.get(vr as usize).copied().flatten()
    }
    /// Whether `vr` has every flag of `mask`.
    #[inline]
    fn allows(&self, vr: u32, mask: u8) -> bool {
        self.flags
            .get(vr as usize)
            .is_some_and(|&f| f & mask == mask)
    }
}

/// The host's logger and which categories it wants.
pub(crate) struct Logger {
    callback: Fmi2CallbackLogger,
    environment: Fmi2ComponentEnvironment,
    pub name: CString,
    pub display_name: String,
    pub categories: Categories,
}

pub use fmu_model::{LOG_CALLS, LOG_ERROR};

impl Logger {
    pub fn new(
        table: &ModelTable,
        callback: Fmi2CallbackLogger,
        environment: Fmi2ComponentEnvironment,
        display_name: String,
        logging_on: bool,
    ) -> Logger {
        // Status messages are on from the start whatever `loggingOn` says: a host that asks for
        // no debug logging still needs to be told why a call failed. Only the call trace
        // follows `loggingOn`.
        Logger {
            callback,
            environment,
            name: to_c_string(&display_name),
            display_name,
            categories: Categories::new(table, |name| name != LOG_CALLS || logging_on),
        }
    }

    pub fn log(&self, table: &ModelTable, status: Fmi2Status, category: &str, message: &str) {
        let Some(callback) = self.callback else {
            return;
        };
        if !self.categories.is_on(table, category) {
            return;
        }
        let category = to_c_string(category);
        let message = to_c_string(message);
        // The format is always "%s": a '%' in a message or a name must not be interpreted.
        let format = c"%s".as_ptr();
        // SAFETY: the host gave us this callback for exactly this purpose; every string we
        // pass is NUL-terminated and outlives the call.
        unsafe {
            callback(
                self.environment,
                self.name.as_ptr(),
                status,
                category.as_ptr(),
                format,
                message.as_ptr(),
            );
        }
    }

    pub fn set_categories(
        &mut self,
        table: &ModelTable,
        on: bool,
        categories: &[String],
    ) -> CallResult {
        self.categories
            .set("fmi2SetDebugLogging", table, on, categories)
    }
}

/// An FMU state: the model, this layer's state machine, the clock.
pub(crate) type Snapshot<M> = fmu_model::shared::Snapshot<M, MachineState>;

/// The fields this layer adds to the model's in a serialized FMU state.
pub(crate) const STATE_FIELDS: StateFields = StateFields {
    machine_state: "fmi.machineState",
    time: "fmi.time",
    start_time: "fmi.startTime",
    stop_time_defined: "fmi.stopTimeDefined",
    stop_time: "fmi.stopTime",
};

pub(crate) struct Instance<M: Model> {
    pub logger: Logger,
    pub state: MachineState,
    /// What the instance was created for; fixed for its life, `fmi2Reset` included.
    pub interface: Interface,
    pub model: M,
    outputs_stale: bool,
    clock: Clock,
    reals: VrIndex,
    integers: VrIndex,
    booleans: VrIndex,
}

impl<M: Model> Instance<M> {
    pub fn new(logger: Logger, interface: Interface) -> Instance<M> {
        let table = M::table();
        Instance {
            logger,
            state: MachineState::Instantiated,
            interface,
            model: M::new(),
            outputs_stale: true,
            clock: Clock::default(),
            reals: VrIndex::build(table, BaseType::Real),
            integers: VrIndex::build(table, BaseType::Integer),
            booleans: VrIndex::build(table, BaseType::Boolean),
        }
    }

    pub fn table(&self) -> &'static ModelTable {
        M::table()
    }

    pub fn log(&self, status: Fmi2Status, category: &str, message: &str) {
        self.logger.log(M::table(), status, category, message);
    }

    #[inline]
    pub fn trace(&self, message: impl FnOnce() -> String) {
        if self.logger.categories.calls_on {
            self.log(FMI2_OK, LOG_CALLS, &message());
        }
    }

    /// Checks the call against the state table of the standard.
    #[inline]
    pub fn require(&self, function: &str, legal: u16) -> CallResult {
        if legal & self.state.bit() != 0 {
            Ok(())
        } else {
            Err(self.illegal(function))
        }
    }

    /// Checks a call of one interface type only: the instance is of that type and in a state
    /// the type's table allows.
    #[inline]
    pub fn require_in(&self, function: &str, interface: Interface, legal: u16) -> CallResult {
        if self.interface == interface && legal & self.state.bit() != 0 {
            Ok(())
        } else {
            Err(self.refused_in(function, interface))
        }
    }

    #[cold]
    #[inline(never)]
    fn refused_in(&self, function: &str, interface: Interface) -> Failure {
        if self.interface == interface {
            self.illegal(function)
        } else {
            wrong_interface(
                function,
                &self.logger.display_name,
                self.interface,
                interface,
            )
        }
    }

    #[cold]
    #[inline(never)]
    fn illegal(&self, function: &str) -> Failure {
        Failure::error(format!(
            "{function}: illegal call sequence: instance \"{}\" is in state {}",
            self.logger.display_name, self.state
        ))
    }

    #[inline]
    fn index(&self, base: BaseType) -> &VrIndex {
        match base {
            BaseType::Real => &self.reals,
            BaseType::Integer => &self.integers,
            BaseType::Boolean => &self.booleans,
        }
    }

    #[inline]
    fn variable(
        &self,
        function: &str,
        base: BaseType,
        vr: u32,
    ) -> CallResult<&'static VariableDef> {
        match self.index(base).get(vr) {
            Some(v) => Ok(v),
            None => Err(Self::unknown(function, base, vr)),
        }
    }

    /// Every value reference of a get call known, checked before anything is calculated.
    #[inline]
    fn check_known(&self, function: &str, base: BaseType, vrs: &[u32]) -> CallResult {
        let index = self.index(base);
        for &vr in vrs {
            if !index.allows(vr, KNOWN) {
                return Err(Self::unknown(function, base, vr));
            }
        }
        Ok(())
    }

    #[cold]
    #[inline(never)]
    fn unknown(function: &str, base: BaseType, vr: u32) -> Failure {
        Failure::error(format!(
            "{function}: unknown value reference {vr}: {} has no {} variable with it",
            M::table().model_identifier,
            base.name()
        ))
    }

    /// Every value reference of a set call known and settable in the current state
    /// (standard, section 2.2.7 and the state table: after initialization only inputs and
    /// tunable parameters), by the index's table instead of the variable's causality and
    /// variability on every value.
    #[inline]
    fn check_settable(&self, function: &str, base: BaseType, vrs: &[u32]) -> CallResult {
        let mask = match self.state {
            MachineState::StepComplete | MachineState::EventMode => KNOWN | SETTABLE_AFTER,
            MachineState::ContinuousTimeMode => KNOWN | SETTABLE_AFTER | SETTABLE_CONTINUOUS,
            _ => KNOWN | SETTABLE_BEFORE,
        };
        let index = self.index(base);
        for &vr in vrs {
            if !index.allows(vr, mask) {
                return Err(self.not_settable(function, base, vr));
            }
        }
        Ok(())
    }

    /// Why [`Instance::check_settable`] refused `vr`.
    #[cold]
    #[inline(never)]
    fn not_settable(&self, function: &str, base: BaseType, vr: u32) -> Failure {
        match self.variable(function, base, vr) {
            Ok(v) if self.state == MachineState::ContinuousTimeMode && settable(v, true) => {
                Failure::error(format!(
                    "{function}: cannot set \"{}\" (value reference {vr}) in continuousTimeMode: only continuous inputs can be set there",
                    v.name
                ))
            }
            Ok(v) => not_settable(function, v, format_args!("state {}", self.state)),
            Err(unknown) => unknown,
        }
    }

    /// Brings the outputs up to date for a read of `vrs`, whose value references the read
    /// loop checks as it goes (one pass over them, not a pass of checks and one of reads).
    /// A model that cannot calculate is reported only once every reference proved known,
    /// so that an unknown one is named first, as a separate pass of checks would. Inline,
    /// with the model's failure out of line: after the first read of a step there is
    /// nothing to do but test the flag.
    #[inline]
    fn refresh_outputs(&mut self, function: &str, base: BaseType, vrs: &[u32]) -> CallResult {
        if self.outputs_stale {
            if let Err(failure) = self.calculate_outputs(function) {
                self.check_known(function, base, vrs)?;
                return Err(failure);
            }
        }
        Ok(())
    }

    fn calculate_outputs(&mut self, function: &str) -> CallResult {
        let phase = if self.state == MachineState::InitializationMode {
            Phase::Initialization
        } else {
            Phase::Simulation
        };
        match self.model.calculate_outputs(self.clock.time, phase) {
            Ok(()) => {
                self.outputs_stale = false;
                Ok(())
            }
            Err(e) => Err(Self::model_failed(function, e)),
        }
    }

    #[cold]
    #[inline(never)]
    fn model_failed(function: &str, e: fmu_model::ModelError) -> Failure {
        Failure::error(format!("{function}: {}", e.0))
    }

    // The get and set functions below check value references, settability and the
    // arrays' contents; the state machine is checked by their caller (`entry`), before it
    // makes the arrays, so that an illegal call is refused as such whatever it passes.

    // A read refused for an unknown value reference may have written the values before
    // it: the standard leaves the values of a failed call undefined (docs/semantics.md,
    // "Calls are checked").

    #[inline]
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> CallResult {
        self.refresh_outputs("fmi2GetReal", BaseType::Real, vrs)?;
        for (o, &vr) in out.iter_mut().zip(vrs) {
            if !self.reals.allows(vr, KNOWN) {
                return Err(Self::unknown("fmi2GetReal", BaseType::Real, vr));
            }
            *o = self.model.get_real(vr);
        }
        Ok(())
    }

    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> CallResult {
        self.refresh_outputs("fmi2GetInteger", BaseType::Integer, vrs)?;
        for (o, &vr) in out.iter_mut().zip(vrs) {
            if !self.integers.allows(vr, KNOWN) {
                return Err(Self::unknown("fmi2GetInteger", BaseType::Integer, vr));
            }
            *o = self.model.get_integer(vr);
        }
        Ok(())
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> CallResult {
        self.refresh_outputs("fmi2GetBoolean", BaseType::Boolean, vrs)?;
        for (o, &vr) in out.iter_mut().zip(vrs) {
            if !self.booleans.allows(vr, KNOWN) {
                return Err(Self::unknown("fmi2GetBoolean", BaseType::Boolean, vr));
            }
            *o = if self.model.get_boolean(vr) {
                FMI2_TRUE
            } else {
                FMI2_FALSE
            };
        }
        Ok(())
    }

    /// The models have no String variables: any value reference is unknown.
    pub fn get_string(&mut self, vrs: &[u32]) -> CallResult {
        self.no_strings("fmi2GetString", vrs)
    }

    pub fn set_string(&mut self, vrs: &[u32]) -> CallResult {
        self.no_strings("fmi2SetString", vrs)
    }

    fn no_strings(&self, function: &str, vrs: &[u32]) -> CallResult {
        match vrs.first() {
            None => Ok(()),
            Some(vr) => Err(Failure::error(format!(
                "{function}: unknown value reference {vr}: {} has no String variables",
                M::table().model_identifier
            ))),
        }
    }

    /// All value references are checked before any value is written, so a rejected call
    /// leaves the instance as it was.
    #[inline]
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> CallResult {
        self.check_settable("fmi2SetReal", BaseType::Real, vrs)?;
        for (&vr, &value) in vrs.iter().zip(values) {
            self.model.set_real(vr, value);
        }
        self.outputs_stale |= !vrs.is_empty();
        Ok(())
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> CallResult {
        self.check_settable("fmi2SetInteger", BaseType::Integer, vrs)?;
        for (&vr, &value) in vrs.iter().zip(values) {
            self.model.set_integer(vr, value);
        }
        self.outputs_stale |= !vrs.is_empty();
        Ok(())
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> CallResult {
        self.check_settable("fmi2SetBoolean", BaseType::Boolean, vrs)?;
        for (&vr, &value) in vrs.iter().zip(values) {
            self.model.set_boolean(vr, value != FMI2_FALSE);
        }
        self.outputs_stale |= !vrs.is_empty();
        Ok(())
    }

    /// `fmi2SetRealInputDerivatives`: every value reference a real input and every order
    /// one the model takes, checked before any is set.
    pub fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> CallResult {
        const F: &str = "fmi2SetRealInputDerivatives";
        let max = M::max_input_derivative_order();
        for (&vr, &order) in vrs.iter().zip(orders) {
            let v = self.variable(F, BaseType::Real, vr)?;
            if v.causality != model_description::table::Causality::Input {
                return Err(Failure::error(format!(
                    "{F}: {} (value reference {vr}) is not an input",
                    v.name
                )));
            }
            if !(1..=max).contains(&order) {
                return Err(Failure::error(format!(
                    "{F}: order {order} for {}: {} takes input derivatives of order 1 to {max}",
                    v.name,
                    M::table().model_identifier
                )));
            }
        }
        for ((&vr, &order), &value) in vrs.iter().zip(orders).zip(values) {
            self.model.set_real_input_derivative(vr, order, value);
        }
        Ok(())
    }

    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> CallResult {
        self.require("fmi2SetupExperiment", machine::SETUP_EXPERIMENT)?;
        self.clock
            .start("fmi2SetupExperiment", start_time, stop_time)?;
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) -> CallResult {
        self.require(
            "fmi2EnterInitializationMode",
            machine::ENTER_INITIALIZATION_MODE,
        )?;
        self.clock.time = self.clock.start_time;
        self.state = MachineState::InitializationMode;
        self.outputs_stale = true;
        Ok(())
    }

    pub fn exit_initialization_mode(&mut self) -> CallResult {
        self.require(
            "fmi2ExitInitializationMode",
            machine::EXIT_INITIALIZATION_MODE,
        )?;
        self.model
            .exit_initialization_mode(self.clock.start_time)
            .map_err(|e| Failure::error(format!("fmi2ExitInitializationMode: {}", e.0)))?;
        self.state = match self.interface {
            Interface::CoSimulation => MachineState::StepComplete,
            Interface::ModelExchange => MachineState::EventMode,
        };
        self.outputs_stale = true;
        Ok(())
    }

    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> CallResult {
        self.require_in("fmi2DoStep", Interface::CoSimulation, machine::DO_STEP)?;
        let end = self
            .clock
            .check_step("fmi2DoStep", t, h, "fmi2SetupExperiment")?;
        self.model
            .do_step(t, h)
            .map_err(|e| Failure::error(format!("fmi2DoStep at t = {t}: {}", e.0)))?;
        self.clock.time = end;
        self.outputs_stale = true;
        Ok(())
    }

    pub fn terminate(&mut self) -> CallResult {
        self.require("fmi2Terminate", machine::TERMINATE)?;
        self.state = MachineState::Terminated;
        Ok(())
    }

    /// Back to Instantiated, of the same interface type.
    pub fn reset(&mut self) -> CallResult {
        self.require("fmi2Reset", machine::RESET)?;
        self.model = M::new();
        self.state = MachineState::Instantiated;
        self.clock = Clock::default();
        self.outputs_stale = true;
        Ok(())
    }

    pub fn time(&self) -> f64 {
        self.clock.time
    }

    pub fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            model: self.model.clone(),
            machine: self.state,
            clock: self.clock,
        }
    }

    /// Restoring an FMU state is also the standard's way out of the error state: the instance
    /// takes the state machine's state the snapshot was taken in, which must be one of its
    /// own interface type's (or a shared one).
    pub fn restore(&mut self, function: &str, s: &Snapshot<M>) -> CallResult {
        if s.machine.interface().is_some_and(|i| i != self.interface) {
            return Err(Failure::error(format!(
                "{function}: the FMU state was taken in state {} of another interface type, and instance \"{}\" is a {} instance",
                s.machine,
                self.logger.display_name,
                self.interface.name()
            )));
        }
        self.model = s.model.clone();
        self.state = s.machine;
        self.clock = s.clock;
        self.outputs_stale = true;
        Ok(())
    }

    // Model Exchange. The entry functions have checked the interface type and the state
    // (`require_in`) before making the arrays; these check the arrays' lengths and contents.

    pub fn check_nx(&self, function: &str, nx: usize) -> CallResult {
        check_length(
            function,
            "nx",
            nx,
            M::continuous_state_count(),
            M::table().model_identifier,
            "continuous states",
        )
    }

    pub fn check_nz(&self, function: &str, nz: usize) -> CallResult {
        check_length(
            function,
            "ni",
            nz,
            0,
            M::table().model_identifier,
            "event indicators",
        )
    }

    pub fn set_time(&mut self, time: f64) -> CallResult {
        if !time.is_finite() {
            return Err(Failure::error(format!(
                "fmi2SetTime: time = {time} is not finite"
            )));
        }
        self.clock.time = time;
        self.outputs_stale = true;
        Ok(())
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> CallResult {
        let f = "fmi2SetContinuousStates";
        self.model
            .set_continuous_states(x)
            .map_err(|e| Failure::error(format!("{f}: {}", e.0)))?;
        self.outputs_stale = true;
        Ok(())
    }

    pub fn get_continuous_states(&self, out: &mut [f64]) {
        self.model.continuous_states(out);
    }

    pub fn get_nominals(&self, out: &mut [f64]) {
        self.model.nominals_of_continuous_states(out);
    }

    pub fn get_derivatives(&self, out: &mut [f64]) -> CallResult {
        self.model
            .continuous_state_derivatives(self.clock.time, out)
            .map_err(|e| {
                Failure::error(format!(
                    "fmi2GetDerivatives at t = {}: {}",
                    self.clock.time, e.0
                ))
            })
    }

    pub fn enter_event_mode(&mut self) {
        self.state = MachineState::EventMode;
    }

    pub fn enter_continuous_time_mode(&mut self) {
        self.state = MachineState::ContinuousTimeMode;
    }
}

impl<M: Model> Guarded for Instance<M> {
    #[inline]
    fn trace_call(&self, function: &'static str) {
        self.trace(|| function.to_string());
    }

    fn log(&self, status: Status, category: &str, message: &str) {
        Instance::log(self, status, category, message);
    }

    fn failed(&mut self, status: Status) {
        match status {
            // Fatal is final: nothing moves an instance out of it but fmi2FreeInstance.
            ERROR if self.state != MachineState::Fatal => self.state = MachineState::Error,
            FATAL => self.state = MachineState::Fatal,
            _ => {}
        }
    }
}
