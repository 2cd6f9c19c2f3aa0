//! One FMU instance: the state machine, value-reference checks, time keeping and logging,
//! in safe Rust over slices. `entry` turns C pointers into these slices.

use fmu_model::{Model, Phase, LOG_CALLS};
use model_description::table::{ModelTable, VariableDef, VariableType};

use super::machine::{self, MachineState};
use crate::abi::*;
use fmu_model::shared::{
    check_length, check_settable, settable, wrong_interface, Categories, Clock, Interface,
    StateFields,
};
use model_description::table::{Causality, Variability};

pub(crate) use fmu_model::boundary::{to_c_string, CallResult, Failure};
use fmu_model::boundary::{Guarded, Status};

/// The variable types of FMI 3.0, one per `fmi3Get/Set{VariableType}` family.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VariableKind {
    Float32,
    Float64,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Boolean,
    String,
    Binary,
    Clock,
}

impl VariableKind {
    pub fn name(self) -> &'static str {
        match self {
            VariableKind::Float32 => "Float32",
            VariableKind::Float64 => "Float64",
            VariableKind::Int8 => "Int8",
            VariableKind::UInt8 => "UInt8",
            VariableKind::Int16 => "Int16",
            VariableKind::UInt16 => "UInt16",
            VariableKind::Int32 => "Int32",
            VariableKind::UInt32 => "UInt32",
            VariableKind::Int64 => "Int64",
            VariableKind::UInt64 => "UInt64",
            VariableKind::Boolean => "Boolean",
            VariableKind::String => "String",
            VariableKind::Binary => "Binary",
            VariableKind::Clock => "Clock",
        }
    }

    /// The FMI 3.0 type a table's variable is described and accessed as (the same mapping
    /// as the FMI 3.0 model description).
    pub fn of(v: &VariableDef) -> VariableKind {
        match v.variable_type {
            VariableType::Real { .. } => VariableKind::Float64,
            VariableType::Integer { .. } => VariableKind::Int32,
            VariableType::Boolean { .. } => VariableKind::Boolean,
        }
    }
}

/// What a value reference names.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Slot {
    Variable(&'static VariableDef),
    /// The independent variable `time`, which the layer itself serves.
    Time,
}

impl Slot {
    fn kind(self) -> VariableKind {
        match self {
            Slot::Variable(v) => VariableKind::of(v),
            Slot::Time => VariableKind::Float64,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Slot::Variable(v) => v.name,
            Slot::Time => "time",
        }
    }
}

/// Whether the model description gives the variable a `start` attribute: exactly the
/// variables with `initial` exact or approx (inputs, parameters, outputs with a start); never
/// the independent variable, whose start is `startTime`.
fn has_start(slot: Slot) -> bool {
    match slot {
        Slot::Variable(v) => match v.variable_type {
            VariableType::Real { start, .. } => start.is_some(),
            VariableType::Integer { start, .. } => start.is_some(),
            VariableType::Boolean { start } => start.is_some(),
        },
        Slot::Time => false,
    }
}

/// Value reference -> variable, built once so that lookups in the step loop are an index,
/// not a search. FMI 3.0 value references are unique across types, so one index serves all.
struct VrIndex {
    slots: Vec<Option<Slot>>,
    /// Per value reference, its type's bit ([`VariableKind::bit`]) and whether it may be set
    /// before and after initialization, worked out once: the check of each value of a get
    /// or set is one byte tested against one mask.
    flags: Vec<u8>,
}

const SETTABLE_BEFORE: u8 = 8;
const SETTABLE_AFTER: u8 = 16;
/// A continuous input: what Model Exchange's Continuous-Time Mode lets a host set.
const SETTABLE_CONTINUOUS: u8 = 32;

impl VariableKind {
    #[inline]
    const fn bit(self) -> u8 {
        match self {
            VariableKind::Float64 => 1,
            VariableKind::Int32 => 2,
            VariableKind::Boolean => 4,
            // No variable has the types the models do not use: a bit no flags have.
            _ => 128,
        }
    }
}

fn flags_of(slot: Slot) -> u8 {
    let settable = match slot {
        Slot::Variable(v) => {
            (if settable(v, false) {
                SETTABLE_BEFORE
            } else {
                0
            }) | (if settable(v, true) { SETTABLE_AFTER } else { 0 })
                | if v.causality == Causality::Input && v.variability == Variability::Continuous {
                    SETTABLE_CONTINUOUS
                } else {
                    0
                }
        }
        // Only fmi3DoStep advances the independent variable.
        Slot::Time => 0,
    };
    slot.kind().bit() | settable
}

impl VrIndex {
    fn build(table: &'static ModelTable) -> VrIndex {
        let time = table.time_value_reference();
        let len = table
            .variables
            .iter()
            .map(|v| v.value_reference as usize + 1)
            .chain([time as usize + 1])
            .max()
            .unwrap_or(0);
        let mut slots = vec![None; len];
        for v in table.variables {
            slots[v.value_reference as usize] = Some(Slot::Variable(v));
        }
        slots[time as usize] = Some(Slot::Time);
        let flags = slots.iter().map(|s| s.map_or(0, flags_of)).collect();
        VrIndex { slots, flags }
    }

    #[inline]
    fn get(&self, vr: u32) -> Option<Slot> {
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
    callback: Fmi3LogMessageCallback,
    environment: Fmi3InstanceEnvironment,
    pub display_name: String,
    pub categories: Categories,
}

impl Logger {
    pub fn new(
        table: &ModelTable,
        callback: Fmi3LogMessageCallback,
        environment: Fmi3InstanceEnvironment,
        display_name: String,
        logging_on: bool,
    ) -> Logger {
        Logger {
            callback,
            environment,
            display_name,
            categories: Categories::new(table, |_| logging_on),
        }
    }

    /// Logs only in the categories the host switched on, errors included: FMI 3.0.2 says
    /// that with `loggingOn = fmi3False` "any logging is disabled and the logMessage callback
    /// function must not be called by the FMU", and that logMessage "must only be called for
    /// log categories that were enabled" by `loggingOn` or `fmi3SetDebugLogging`.
    pub fn log(&self, table: &ModelTable, status: Fmi3Status, category: &str, message: &str) {
        if self.categories.is_on(table, category) {
            self.emit(status, category, message);
        }
    }

    /// Calls the host's logger whatever the categories say. Only a failed instantiation
    /// logs this way: the standard requires the reason for a NULL instance to be logged,
    /// and there is no instance whose logging `loggingOn` could switch off. Every message
    /// starts with the instance name, since FMI 3.0's callback, unlike FMI 2.0's, does not
    /// pass it.
    pub fn emit(&self, status: Fmi3Status, category: &str, message: &str) {
        let Some(callback) = self.callback else {
            return;
        };
        let category = to_c_string(category);
        let message = to_c_string(&format!("{}: {message}", self.display_name));
        // SAFETY: the host gave us this callback for exactly this purpose; both strings are
        // NUL-terminated and outlive the call.
        unsafe {
            callback(
                self.environment,
                status,
                category.as_ptr(),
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
            .set("fmi3SetDebugLogging", table, on, categories)
    }
}

/// An FMU state: the model, this layer's state machine, the clock.
pub(crate) type Snapshot<M> = fmu_model::shared::Snapshot<M, MachineState>;

/// The fields this layer adds to the model's in a serialized FMU state.
pub(crate) const STATE_FIELDS: StateFields = StateFields {
    machine_state: "fmi3.machineState",
    time: "fmi3.time",
    start_time: "fmi3.startTime",
    stop_time_defined: "fmi3.stopTimeDefined",
    stop_time: "fmi3.stopTime",
};

pub(crate) struct Instance<M: Model> {
    pub logger: Logger,
    pub state: MachineState,
    /// What the instance was created for; fixed for its life, `fmi3Reset` included.
    pub interface: Interface,
    pub model: M,
    outputs_stale: bool,
    clock: Clock,
    index: VrIndex,
}

impl<M: Model> Instance<M> {
    pub fn new(logger: Logger, interface: Interface) -> Instance<M> {
        Instance {
            logger,
            state: MachineState::Instantiated,
            interface,
            model: M::new(),
            outputs_stale: true,
            clock: Clock::default(),
            index: VrIndex::build(M::table()),
        }
    }

    pub fn table(&self) -> &'static ModelTable {
        M::table()
    }

    pub fn log(&self, status: Fmi3Status, category: &str, message: &str) {
        self.logger.log(M::table(), status, category, message);
    }

    #[inline]
    pub fn trace(&self, message: impl FnOnce() -> String) {
        if self.logger.categories.calls_on {
            self.log(FMI3_OK, LOG_CALLS, &message());
        }
    }

    /// Checks the call against the state table of the standard.
    #[inline]
    pub fn require(&self, function: &str, legal: u8) -> CallResult {
        if legal & self.state.bit() != 0 {
            Ok(())
        } else {
            Err(self.illegal(function))
        }
    }

    /// Checks a call of one interface type only: the instance is of that type and in a state
    /// the type's table allows.
    #[inline]
    pub fn require_in(&self, function: &str, interface: Interface, legal: u8) -> CallResult {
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

    /// The variable `vr` names, which must be of type `kind`.
    #[inline]
    pub fn variable(&self, function: &str, kind: VariableKind, vr: u32) -> CallResult<Slot> {
        match self.index.get(vr) {
            Some(slot) if slot.kind() == kind => Ok(slot),
            found => Err(Self::wrong_variable(function, kind, vr, found)),
        }
    }

    /// Why [`Instance::variable`] refused `vr`.
    #[cold]
    #[inline(never)]
    fn wrong_variable(function: &str, kind: VariableKind, vr: u32, found: Option<Slot>) -> Failure {
        let model = M::table().model_identifier;
        match found {
            None => Failure::error(format!(
                "{function}: unknown value reference {vr}: {model} has no variable with it"
            )),
            Some(slot) => Failure::error(format!(
                "{function}: value reference {vr} is the {} variable \"{}\" of {model}, not of type {}",
                slot.kind().name(),
                slot.name(),
                kind.name()
            )),
        }
    }

    /// Every value reference of a call, checked before any value moves, so that a rejected
    /// call leaves the instance as it was.
    #[inline]
    fn variables(&self, function: &str, kind: VariableKind, vrs: &[u32]) -> CallResult {
        for &vr in vrs {
            if !self.index.allows(vr, kind.bit()) {
                self.variable(function, kind, vr)?;
            }
        }
        Ok(())
    }

    /// Checks a read's value references and brings the outputs up to date for it. In
    /// Instantiated the standard lets an importer read start values only, so a variable
    /// without one (a calculated output, the independent variable) is refused there, and
    /// nothing is calculated: the values read are the ones the instance was created with or
    /// the importer set since.
    fn readable(&mut self, function: &str, kind: VariableKind, vrs: &[u32]) -> CallResult {
        if self.state != MachineState::Instantiated {
            self.variables(function, kind, vrs)?;
            return self.refresh_outputs(function);
        }
        for &vr in vrs {
            let slot = self.variable(function, kind, vr)?;
            if !has_start(slot) {
                return Err(Self::no_start_value(function, vr, slot));
            }
        }
        Ok(())
    }

    #[cold]
    #[inline(never)]
    fn no_start_value(function: &str, vr: u32, slot: Slot) -> Failure {
        Failure::error(format!(
            "{function}: \"{}\" (value reference {vr}) has no start value, and in state Instantiated only start values can be read; it has a value from fmi3EnterInitializationMode on",
            slot.name()
        ))
    }

    /// Whether the variable may be set in the current state (standard, section 2.3 and the
    /// Step Mode table): before initialization ends, parameters and inputs; in Step Mode
    /// only inputs and tunable parameters; the independent variable never.
    #[inline]
    fn check_settable(&self, function: &str, slot: Slot) -> CallResult {
        let v = match slot {
            Slot::Variable(v) => v,
            Slot::Time => {
                return Err(Failure::error(format!(
                    "{function}: cannot set \"time\" (value reference {}): it is the independent variable, which only fmi3DoStep advances",
                    M::table().time_value_reference()
                )))
            }
        };
        let initialized = matches!(
            self.state,
            MachineState::StepMode | MachineState::EventMode | MachineState::ContinuousTimeMode
        );
        check_settable(function, v, initialized, self.state)?;
        if self.state == MachineState::ContinuousTimeMode
            && !(v.causality == Causality::Input && v.variability == Variability::Continuous)
        {
            return Err(Failure::error(format!(
                "{function}: cannot set \"{}\" (value reference {}) in Continuous-Time Mode: only continuous inputs can be set there",
                v.name, v.value_reference
            )));
        }
        Ok(())
    }

    /// Inline, with the model's failure out of line: every read passes here, and after the
    /// first read of a step there is nothing to do but test the flag.
    #[inline]
    fn refresh_outputs(&mut self, function: &str) -> CallResult {
        if self.outputs_stale {
            self.calculate_outputs(function)?;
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

    /// Reading in Step Mode right after setting inputs gives the outputs of the new inputs,
    /// as this project's FMI 2.0 FMUs do. The standard forbids an importer that sequence
    /// (Step Mode: "calling fmi3Get{VariableType} is not allowed after fmi3Set{VariableType}
    /// without calling fmi3DoStep in between") but not an FMU answering it, and the project's
    /// master reads the controller's direct-feedthrough torque that way.
    ///
    /// The get and set functions and `do_step` check value references, settability and the
    /// arrays' contents; the state machine is checked by their caller (`entry`), before it
    /// makes the arrays, so that an illegal call is refused as such whatever it passes.
    pub fn get_float64(&mut self, vrs: &[u32], out: &mut [f64]) -> CallResult {
        let f = "fmi3GetFloat64";
        self.readable(f, VariableKind::Float64, vrs)?;
        let time_vr = M::table().time_value_reference();
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = if vr == time_vr {
                self.clock.time
            } else {
                self.model.get_real(vr)
            };
        }
        Ok(())
    }

    pub fn get_int32(&mut self, vrs: &[u32], out: &mut [i32]) -> CallResult {
        let f = "fmi3GetInt32";
        self.readable(f, VariableKind::Int32, vrs)?;
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = self.model.get_integer(vr);
        }
        Ok(())
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [Fmi3Boolean]) -> CallResult {
        let f = "fmi3GetBoolean";
        self.readable(f, VariableKind::Boolean, vrs)?;
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = if self.model.get_boolean(vr) {
                FMI3_TRUE
            } else {
                FMI3_FALSE
            };
        }
        Ok(())
    }

    /// A get or set of a type no variable of the model has: legal in the states of its
    /// family, and an unknown value reference for any reference it names.
    pub fn no_variables_of(
        &self,
        function: &str,
        legal: u8,
        kind: VariableKind,
        vrs: &[u32],
    ) -> CallResult {
        self.require(function, legal)?;
        self.variables(function, kind, vrs)
    }

    #[inline]
    fn settable(&self, function: &str, kind: VariableKind, vrs: &[u32]) -> CallResult {
        let mask = kind.bit()
            | match self.state {
                MachineState::StepMode | MachineState::EventMode => SETTABLE_AFTER,
                MachineState::ContinuousTimeMode => SETTABLE_AFTER | SETTABLE_CONTINUOUS,
                _ => SETTABLE_BEFORE,
            };
        for &vr in vrs {
            if !self.index.allows(vr, mask) {
                self.not_settable(function, kind, vr)?;
            }
        }
        Ok(())
    }

    /// Why [`Instance::settable`] refused `vr`: the full checks, which the flags summarize.
    #[cold]
    #[inline(never)]
    fn not_settable(&self, function: &str, kind: VariableKind, vr: u32) -> CallResult {
        let slot = self.variable(function, kind, vr)?;
        self.check_settable(function, slot)
    }

    pub fn set_float64(&mut self, vrs: &[u32], values: &[f64]) -> CallResult {
        self.settable("fmi3SetFloat64", VariableKind::Float64, vrs)?;
        for (&vr, &value) in vrs.iter().zip(values) {
            self.model.set_real(vr, value);
        }
        self.outputs_stale |= !vrs.is_empty();
        Ok(())
    }

    pub fn set_int32(&mut self, vrs: &[u32], values: &[i32]) -> CallResult {
        self.settable("fmi3SetInt32", VariableKind::Int32, vrs)?;
        for (&vr, &value) in vrs.iter().zip(values) {
            self.model.set_integer(vr, value);
        }
        self.outputs_stale |= !vrs.is_empty();
        Ok(())
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[Fmi3Boolean]) -> CallResult {
        self.settable("fmi3SetBoolean", VariableKind::Boolean, vrs)?;
        for (&vr, &value) in vrs.iter().zip(values) {
            self.model.set_boolean(vr, value != FMI3_FALSE);
        }
        self.outputs_stale |= !vrs.is_empty();
        Ok(())
    }

    pub fn enter_initialization_mode(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> CallResult {
        let f = "fmi3EnterInitializationMode";
        self.require(f, machine::ENTER_INITIALIZATION_MODE)?;
        self.clock.start(f, start_time, stop_time)?;
        self.state = MachineState::InitializationMode;
        self.outputs_stale = true;
        Ok(())
    }

    /// Co-Simulation always to Step Mode (instantiation refused `eventModeUsed = true`),
    /// Model Exchange always to Event Mode.
    pub fn exit_initialization_mode(&mut self) -> CallResult {
        let f = "fmi3ExitInitializationMode";
        self.require(f, machine::EXIT_INITIALIZATION_MODE)?;
        self.model
            .exit_initialization_mode(self.clock.start_time)
            .map_err(|e| Failure::error(format!("{f}: {}", e.0)))?;
        self.state = match self.interface {
            Interface::CoSimulation => MachineState::StepMode,
            Interface::ModelExchange => MachineState::EventMode,
        };
        self.outputs_stale = true;
        Ok(())
    }

    /// Steps to exactly `t + h` and returns that time (the step's `lastSuccessfulTime`).
    pub fn do_step(&mut self, t: f64, h: f64) -> CallResult<f64> {
        let f = "fmi3DoStep";
        let end = self
            .clock
            .check_step(f, t, h, "fmi3EnterInitializationMode")?;
        self.model
            .do_step(t, h)
            .map_err(|e| Failure::error(format!("{f} at t = {t}: {}", e.0)))?;
        self.clock.time = end;
        self.outputs_stale = true;
        Ok(end)
    }

    pub fn terminate(&mut self) -> CallResult {
        self.require("fmi3Terminate", machine::TERMINATE)?;
        self.state = MachineState::Terminated;
        Ok(())
    }

    pub fn reset(&mut self) -> CallResult {
        self.require("fmi3Reset", machine::RESET)?;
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

    /// Restoring an FMU state is also the standard's way back from an error: the instance
    /// takes the state machine's state the snapshot was taken in, which must be one of its
    /// own interface type's (or a shared one).
    pub fn restore(&mut self, function: &str, s: &Snapshot<M>) -> CallResult {
        if s.machine.interface().is_some_and(|i| i != self.interface) {
            return Err(Failure::error(format!(
                "{function}: the FMU state was taken in {} of another interface type, and instance \"{}\" is a {} instance",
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
    // (`require_in`) before making the arrays; these check lengths and contents.

    pub fn check_nx(&self, function: &str, n: usize) -> CallResult {
        check_length(
            function,
            "nContinuousStates",
            n,
            M::continuous_state_count(),
            M::table().model_identifier,
            "continuous states",
        )
    }

    pub fn check_nz(&self, function: &str, n: usize) -> CallResult {
        check_length(
            function,
            "nEventIndicators",
            n,
            0,
            M::table().model_identifier,
            "event indicators",
        )
    }

    pub fn set_time(&mut self, time: f64) -> CallResult {
        if !time.is_finite() {
            return Err(Failure::error(format!(
                "fmi3SetTime: time = {time} is not finite"
            )));
        }
        self.clock.time = time;
        self.outputs_stale = true;
        Ok(())
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> CallResult {
        self.model
            .set_continuous_states(x)
            .map_err(|e| Failure::error(format!("fmi3SetContinuousStates: {}", e.0)))?;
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
                    "fmi3GetContinuousStateDerivatives at t = {}: {}",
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
            // Fatal is final: nothing moves an instance out of it but fmi3FreeInstance.
            FMI3_ERROR if self.state != MachineState::Fatal => {
                self.state = MachineState::Terminated
            }
            FMI3_FATAL => self.state = MachineState::Fatal,
            _ => {}
        }
    }
}
