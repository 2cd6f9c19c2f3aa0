//! The version-neutral half of an export layer's instance: the log categories a host
//! switched on, the instance's time and its checks, which variable may be set when, and an
//! FMU state (capture, restore, serialization in the [`crate::state`] format). Each layer
//! keeps its own state machine and C types and names its own state fields.

use std::fmt::Display;

use model_description::table::{Causality, ModelTable, Variability, VariableDef};

use crate::boundary::{CallResult, Failure};
use crate::{Model, StateReader, StateWriter, LOG_CALLS};

/// Which log categories are on, by the table's order.
pub struct Categories {
    enabled: Vec<bool>,
    /// Whether `logCalls` is on, kept apart from `enabled` because every call asks.
    pub calls_on: bool,
}

impl Categories {
    /// `initially` says, by name, which categories start on.
    pub fn new(table: &ModelTable, initially: impl Fn(&str) -> bool) -> Categories {
        let mut c = Categories {
            enabled: table
                .log_categories
                .iter()
                .map(|c| initially(c.name))
                .collect(),
            calls_on: false,
        };
        c.calls_on = c.is_on(table, LOG_CALLS);
        c
    }

    pub fn is_on(&self, table: &ModelTable, category: &str) -> bool {
        table
            .log_categories
            .iter()
            .position(|c| c.name == category)
            .is_some_and(|i| self.enabled.get(i).copied().unwrap_or(false))
    }

    /// Switches the named categories (all of them for an empty list) on or off; an unknown
    /// name refuses the whole call.
    pub fn set(
        &mut self,
        function: &str,
        table: &ModelTable,
        on: bool,
        categories: &[String],
    ) -> CallResult {
        if categories.is_empty() {
            self.enabled.iter_mut().for_each(|e| *e = on);
            self.calls_on = self.is_on(table, LOG_CALLS);
            return Ok(());
        }
        let mut indices = Vec::with_capacity(categories.len());
        for name in categories {
            let i = table
                .log_categories
                .iter()
                .position(|c| c.name == name)
                .ok_or_else(|| {
                    let known: Vec<&str> = table.log_categories.iter().map(|c| c.name).collect();
                    Failure::error(format!(
                        "{function}: unknown log category \"{name}\" (known: {})",
                        known.join(", ")
                    ))
                })?;
            indices.push(i);
        }
        for i in indices {
            if let Some(e) = self.enabled.get_mut(i) {
                *e = on;
            }
        }
        self.calls_on = self.is_on(table, LOG_CALLS);
        Ok(())
    }
}

/// The relative tolerance on `currentCommunicationPoint`: hosts that add h repeatedly or count
/// integer nanoseconds drift from `t0 + k h` by far less than this (docs/semantics.md,
/// "Communication point tolerance").
const TIME_TOLERANCE: f64 = 1e-9;

fn time_tolerance(t: f64) -> f64 {
    TIME_TOLERANCE * t.abs().max(1.0)
}

/// The instance's time, and the experiment the host set up.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Clock {
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
}

impl Clock {
    /// Sets up the experiment, after checking it: a finite start, a stop at or after it.
    pub fn start(&mut self, function: &str, start_time: f64, stop_time: Option<f64>) -> CallResult {
        if !start_time.is_finite() {
            return Err(Failure::error(format!(
                "{function}: startTime = {start_time} is not finite"
            )));
        }
        if let Some(stop) = stop_time {
            if !(stop.is_finite() && stop >= start_time) {
                return Err(Failure::error(format!(
                    "{function}: stopTime = {stop} is not a finite time at or after startTime = {start_time}"
                )));
            }
        }
        *self = Clock {
            time: start_time,
            start_time,
            stop_time,
        };
        Ok(())
    }

    /// Checks a step from `t` by `h` and returns where it ends: `h` positive and finite, `t`
    /// the instance's time (within the tolerance), the end not after the stop time that
    /// `stop_source` set.
    ///
    /// Inline, with the messages out of line: every `fmi2DoStep` passes here, and the
    /// checks are a handful of comparisons next to the call and the error's construction.
    #[inline]
    pub fn check_step(&self, function: &str, t: f64, h: f64, stop_source: &str) -> CallResult<f64> {
        let end = t + h;
        // Finite as at most f64::MAX in magnitude (NaN fails every comparison): the compiler
        // turns `is_finite` and comparisons with infinity into a dozen tests on the floats'
        // bits, and these into two comparisons each.
        let on_time = h > 0.0
            && h <= f64::MAX
            && t.abs() <= f64::MAX
            && (t - self.time).abs() <= time_tolerance(self.time);
        let before_stop = self
            .stop_time
            .is_none_or(|stop| end <= stop + time_tolerance(stop));
        if on_time && before_stop {
            Ok(end)
        } else {
            Err(self.step_refused(function, t, h, stop_source))
        }
    }

    /// Why [`Clock::check_step`] refused: the first of its checks that failed.
    #[cold]
    #[inline(never)]
    fn step_refused(&self, function: &str, t: f64, h: f64, stop_source: &str) -> Failure {
        if !(h.is_finite() && h > 0.0) {
            return Failure::error(format!(
                "{function}: communicationStepSize = {h} must be positive and finite"
            ));
        }
        if !t.is_finite() || (t - self.time).abs() > time_tolerance(self.time) {
            return Failure::error(format!(
                "{function}: currentCommunicationPoint = {t} is not the instance's current time {} (tolerance {:e})",
                self.time,
                time_tolerance(self.time)
            ));
        }
        let stop = self.stop_time.unwrap_or(f64::NAN);
        Failure::error(format!(
            "{function}: step from {t} by {h} ends at {}, after stopTime = {stop} given to {stop_source}",
            t + h
        ))
    }
}

/// Whether a variable may be set (the standards' tables agree): before initialization ends,
/// parameters and inputs; after it, only inputs and tunable parameters. `state` describes
/// where the instance is, for the message.
#[inline]
pub fn check_settable(
    function: &str,
    v: &VariableDef,
    initialized: bool,
    state: impl Display,
) -> CallResult {
    if settable(v, initialized) {
        Ok(())
    } else {
        Err(not_settable(function, v, state))
    }
}

/// Whether `v` may be set, before (`initialized` false) or after initialization.
#[inline]
pub fn settable(v: &VariableDef, initialized: bool) -> bool {
    match v.causality {
        Causality::Input => true,
        Causality::Parameter => !initialized || v.variability == Variability::Tunable,
        _ => false,
    }
}

/// Why [`check_settable`] refused.
#[cold]
#[inline(never)]
pub fn not_settable(function: &str, v: &VariableDef, state: impl Display) -> Failure {
    let why = if v.causality == Causality::Parameter {
        format!("it is a fixed parameter and the instance is in {state} (after initialization)")
    } else {
        format!("its causality is {:?}, not input or parameter", v.causality).to_lowercase()
    };
    Failure::error(format!(
        "{function}: cannot set \"{}\" (value reference {}): {why}",
        v.name, v.value_reference
    ))
}

/// A layer's state machine, as an FMU state stores it.
pub trait MachineCode: Copy + 'static {
    fn code(self) -> u8;
    fn from_code(code: u8) -> Option<Self>;
    /// The states an FMU state may be captured in and restored to.
    fn is_restorable(self) -> bool;
}

/// The names a layer gives the fields it adds to the model's: each layer its own, so that a
/// state of one layer is refused by the other with a message naming the field.
pub struct StateFields {
    pub machine_state: &'static str,
    pub time: &'static str,
    pub start_time: &'static str,
    pub stop_time_defined: &'static str,
    pub stop_time: &'static str,
}

/// Everything an FMU state must capture besides the model itself.
#[derive(Clone)]
pub struct Snapshot<M, S> {
    pub model: M,
    pub machine: S,
    pub clock: Clock,
}

impl<M: Model, S: MachineCode> Snapshot<M, S> {
    pub fn serialize(&self, fields: &StateFields) -> Vec<u8> {
        let table = M::table();
        let mut w = StateWriter::new();
        w.integer(fields.machine_state, i32::from(self.machine.code()));
        w.real(fields.time, self.clock.time);
        w.real(fields.start_time, self.clock.start_time);
        w.boolean(fields.stop_time_defined, self.clock.stop_time.is_some());
        w.real(fields.stop_time, self.clock.stop_time.unwrap_or(0.0));
        self.model.save(&mut w);
        w.finish(table.model_identifier, &table.guid())
    }

    pub fn deserialize(bytes: &[u8], fields: &StateFields) -> Result<Snapshot<M, S>, String> {
        let table = M::table();
        let guid = table.guid();
        let mut r = StateReader::open(bytes, table.model_identifier, &guid).map_err(|e| e.0)?;
        let code = r.integer(fields.machine_state).map_err(|e| e.0)?;
        let machine = u8::try_from(code)
            .ok()
            .and_then(S::from_code)
            .filter(|m| m.is_restorable())
            .ok_or_else(|| {
                format!("serialized FMU state holds machine state {code}, which cannot be restored")
            })?;
        let time = r.real(fields.time).map_err(|e| e.0)?;
        let start_time = r.real(fields.start_time).map_err(|e| e.0)?;
        let stop_defined = r.boolean(fields.stop_time_defined).map_err(|e| e.0)?;
        let stop = r.real(fields.stop_time).map_err(|e| e.0)?;
        if !(time.is_finite() && start_time.is_finite() && stop.is_finite()) {
            return Err(format!(
                "serialized FMU state holds non-finite times (time {time}, start {start_time}, stop {stop})"
            ));
        }
        let mut model = M::new();
        model.restore(&mut r).map_err(|e| e.0)?;
        r.finish().map_err(|e| e.0)?;
        Ok(Snapshot {
            model,
            machine,
            clock: Clock {
                time,
                start_time,
                stop_time: stop_defined.then_some(stop),
            },
        })
    }
}

/// The interface type an instance was created for. One binary serves both for a model that
/// offers Model Exchange; each instance keeps to the calls of its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

impl Interface {
    /// The standard's name, for messages.
    pub fn name(self) -> &'static str {
        match self {
            Interface::CoSimulation => "Co-Simulation",
            Interface::ModelExchange => "Model Exchange",
        }
    }
}

/// Why a call of one interface type was refused on an instance of the other.
#[cold]
#[inline(never)]
pub fn wrong_interface(
    function: &str,
    instance: &str,
    is: Interface,
    belongs_to: Interface,
) -> Failure {
    Failure::error(format!(
        "{function}: instance \"{instance}\" is a {} instance; {function} belongs to {}",
        is.name(),
        belongs_to.name()
    ))
}

/// The array length a Model Exchange call was given against the one the model has: `what`
/// names the argument (`nx`, `nz`), `count` what the model has.
#[inline]
pub fn check_length(
    function: &str,
    what: &str,
    given: usize,
    count: usize,
    model: &str,
    of_what: &str,
) -> CallResult {
    if given == count {
        Ok(())
    } else {
        Err(Failure::error(format!(
            "{function}: {what} = {given}, but {model} has {count} {of_what}"
        )))
    }
}
