//! What a model provides to the FMI export layers, with no FMI version in it: the [`Model`]
//! trait, the FMU-state format both layers frame their states with ([`state`]), and the log
//! categories and capabilities both layers implement for every model.
//!
//! A model crate (the arm, the controller, the test models) depends on this crate only; the
//! `fmi2` and `fmi3` crates turn any [`Model`] into an FMU of their version. One model, one
//! variable table, two FMUs that cannot drift apart.

pub mod boundary;
pub mod shared;
pub mod state;

pub use state::{StateError, StateReader, StateWriter};

use model_description::table::{CoSimulationCapabilities, LogCategoryDef, ModelTable};

/// Categories every model declares and both layers log under.
pub const LOG_CALLS: &str = "logCalls";
pub const LOG_WARNING: &str = "logStatusWarning";
pub const LOG_ERROR: &str = "logStatusError";
pub const LOG_FATAL: &str = "logStatusFatal";

/// The log categories the export layers log under; every model declares exactly these.
pub static LOG_CATEGORIES: [LogCategoryDef; 4] = [
    LogCategoryDef {
        name: LOG_WARNING,
        description: "Warnings",
    },
    LogCategoryDef {
        name: LOG_ERROR,
        description: "Errors, with the call and the offending value",
    },
    LogCategoryDef {
        name: LOG_FATAL,
        description: "Fatal errors (internal failures)",
    },
    LogCategoryDef {
        name: LOG_CALLS,
        description: "A trace of every FMI call (debug logging)",
    },
];

/// The Co-Simulation capabilities both export layers implement, for every model.
pub const CAPABILITIES: CoSimulationCapabilities = CoSimulationCapabilities {
    can_handle_variable_communication_step_size: true,
    can_get_and_set_fmu_state: true,
    can_serialize_fmu_state: true,
    can_interpolate_inputs: false,
    max_output_derivative_order: 0,
    provides_directional_derivative: false,
    model_exchange: None,
};

/// A model error reported to the host as an error status, logged with the calling function's
/// name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelError(pub String);

impl<T: std::fmt::Display> From<T> for ModelError {
    fn from(e: T) -> ModelError {
        ModelError(e.to_string())
    }
}

/// What a model provides. The export layer has already checked, before any of these is
/// called, that the call is legal in the current state and that every value reference names
/// a variable of the right type that may be set now; the model only maps value references to
/// its fields and does its physics.
pub trait Model: Clone + Send + 'static {
    /// The variable table: the same static the model description is generated from.
    fn table() -> &'static ModelTable;

    /// A fresh instance holding every variable's start value.
    fn new() -> Self;

    fn get_real(&self, vr: u32) -> f64;
    fn set_real(&mut self, vr: u32, value: f64);

    fn get_integer(&self, _vr: u32) -> i32 {
        0
    }
    fn set_integer(&mut self, _vr: u32, _value: i32) {}

    fn get_boolean(&self, _vr: u32) -> bool {
        false
    }
    fn set_boolean(&mut self, _vr: u32, _value: bool) {}

    /// The highest order of input time derivatives [`Model::set_real_input_derivative`]
    /// takes: 0 (the default) for a model that holds its inputs over a step. A model that
    /// returns more declares `canInterpolateInputs` in its table's capabilities.
    fn max_input_derivative_order() -> i32 {
        0
    }

    /// Sets the `order`-th time derivative of the real input `vr` at the current
    /// communication point, for the next step (FMI 2.0 `fmi2SetRealInputDerivatives`). The
    /// export layer has checked that `vr` is a real input and `1 <= order <=
    /// max_input_derivative_order()`.
    fn set_real_input_derivative(&mut self, _vr: u32, _order: i32, _value: f64) {}

    /// Brings outputs up to date with the inputs and parameters set since the last call, at
    /// the instance's current `time` (the start time in initialization mode); called before
    /// values are read. An error here (for example a non-finite input feeding a
    /// direct-feedthrough output) fails the read instead of handing out NaN.
    fn calculate_outputs(&mut self, _time: f64, _phase: Phase) -> Result<(), ModelError> {
        Ok(())
    }

    /// Validates the parameters and sets up the initial state at `start_time`.
    fn exit_initialization_mode(&mut self, start_time: f64) -> Result<(), ModelError>;

    /// Advances over `[current_time, current_time + step_size]`, `step_size > 0`.
    fn do_step(&mut self, current_time: f64, step_size: f64) -> Result<(), ModelError>;

    /// Writes every field that `restore` needs to continue bit for bit.
    fn save(&self, out: &mut StateWriter);
    fn restore(&mut self, input: &mut StateReader) -> Result<(), StateError>;

    // Model Exchange. A model offers it by declaring its states in its table
    // (`capabilities.model_exchange`) and implementing the methods below; the defaults are
    // those of a model without continuous states, for which the export layers never call
    // them. The layers have checked the call, its state and every array's length
    // (`continuous_state_count`) before any of these is called; the model computes, at the
    // time it is given, from its own state and inputs.

    /// The number of continuous states: the table's, which the array lengths of every Model
    /// Exchange call are checked against.
    fn continuous_state_count() -> usize {
        Self::table().continuous_state_count()
    }

    /// The continuous states, in the table's order, into `out` (of length
    /// [`Model::continuous_state_count`]); in initialization mode those the parameters give.
    fn continuous_states(&self, _out: &mut [f64]) {}

    /// Sets the continuous states from `x` (the solver's), in the table's order. A value the
    /// model cannot take (not finite) is refused and leaves the states as they were.
    fn set_continuous_states(&mut self, _x: &[f64]) -> Result<(), ModelError> {
        Ok(())
    }

    /// The time derivatives of the continuous states at `time`, for the current states and
    /// inputs, into `out`, in the table's order.
    fn continuous_state_derivatives(&self, _time: f64, _out: &mut [f64]) -> Result<(), ModelError> {
        Ok(())
    }

    /// The nominal magnitude of each state, for a solver's error weights: 1 unless the
    /// model knows better.
    fn nominals_of_continuous_states(&self, out: &mut [f64]) {
        out.fill(1.0);
    }
}

/// Whether the model has been initialized: before the end of initialization mode, outputs are
/// the initial values computed from parameters (hosts propagate them in initialization mode).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Initialization,
    Simulation,
}
