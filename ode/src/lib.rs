//! Solvers for an ODE `dx/dt = f(t, x)` with event indicators `z(t, x)`, for the master's
//! Model Exchange slaves. Nothing here knows FMI: a [`System`] is whatever gives derivatives
//! and indicators at a time and state; the slave that wraps an ME FMU is one, a test's
//! closed-form ODE another.
//!
//! [`Euler`] is forward Euler with a fixed step, FMPy's and fmusim's `euler`; [`Cvode`] is
//! SUNDIALS' CVODE, built from the sources `sundials-sys` vendors (so building this crate needs
//! cmake and libclang), with the root finder locating an indicator's zero crossing.

mod cvode;
mod euler;

pub use cvode::Cvode;
pub use euler::Euler;

use thiserror::Error;

/// What a solver integrates. Each call gets the time and the state it is asked at, so an
/// implementation that forwards to an FMU sets both before it asks.
pub trait System {
    fn derivatives(
        &mut self,
        time: f64,
        states: &[f64],
        derivatives: &mut [f64],
    ) -> Result<(), String>;
    /// The event indicators; a sign change between two solver steps is a state event.
    fn event_indicators(
        &mut self,
        time: f64,
        states: &[f64],
        indicators: &mut [f64],
    ) -> Result<(), String>;
}

/// Sizes and tolerances, fixed for a solver's life.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub states: usize,
    pub indicators: usize,
    pub relative_tolerance: f64,
    /// One per state.
    pub absolute_tolerances: Vec<f64>,
}

/// Where one [`Solver::step_to`] stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reached {
    pub time: f64,
    /// True when it stopped early at an event indicator's zero crossing (at `time`), false
    /// when it reached the time it was asked for.
    pub crossing: bool,
}

/// Counters of the work done since the solver was made, for the bench and a run's summary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Statistics {
    pub steps: u64,
    pub derivative_calls: u64,
    pub indicator_calls: u64,
    pub restarts: u64,
}

#[derive(Clone, Debug, PartialEq, Error)]
pub enum SolverError {
    /// The system's own call failed; its message says why.
    #[error("{0}")]
    System(String),
    /// The solver gave up (CVODE's flag name, such as `CV_TOO_MUCH_WORK`, and its message).
    #[error("{solver} failed at t = {time}: {flag}{}", if .message.is_empty() { String::new() } else { format!(" ({})", .message) })]
    Failed {
        solver: &'static str,
        time: f64,
        flag: String,
        message: String,
    },
    #[error("{0}")]
    Settings(String),
}

pub trait Solver: Send {
    /// Starts, or restarts after an event or a jump in the inputs, at `time` with `states`.
    fn reinit(&mut self, time: f64, states: &[f64]) -> Result<(), SolverError>;
    /// Integrates from the current time towards `stop`, never past it (the system's inputs
    /// may change there), stopping early at the first zero crossing of an event indicator.
    /// `states` gets the state at the time reached.
    fn step_to(
        &mut self,
        system: &mut dyn System,
        stop: f64,
        states: &mut [f64],
    ) -> Result<Reached, SolverError>;
    fn statistics(&self) -> Statistics;
}
