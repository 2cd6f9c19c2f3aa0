//! The FMI 3.0 state machines of Co-Simulation (standard, sections 2.3 and 4.2) and Model
//! Exchange (section 3.3): which call is legal in which state. Each state is one bit so that
//! each function's legal states are one mask.
//!
//! Only the states our FMUs can reach are here. A Co-Simulation instance has no Event Mode
//! (`hasEventMode="false"`: an importer must pass `eventModeUsed = false`, and instantiation
//! refuses anything else); a Model Exchange instance has Event Mode and Continuous-Time Mode
//! and nothing of Co-Simulation's Step Mode. Without structural parameters Configuration and
//! Reconfiguration Mode are never entered; without `providesIntermediateUpdate` the FMU never
//! calls back into Intermediate Update Mode. The functions that belong to those states are
//! legal nowhere. Instantiated, Initialization Mode, Terminated and Fatal are shared, so the
//! mask of a function of both interface types is the union of its two rows, and the
//! instance checks its interface type besides the mask where a row meets a shared state.
//!
//! An `fmi3Error` moves the instance to Terminated (the standard: "If any function called in
//! super state FMU State Setable returns fmi3Error, the FMU enters state Terminated"), where
//! values can still be read and an FMU state restored; `fmi3Fatal` leaves nothing legal but
//! `fmi3FreeInstance`.

use std::fmt;

use fmu_model::shared::Interface;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MachineState {
    Instantiated,
    InitializationMode,
    StepMode,
    Terminated,
    Fatal,
    /// Model Exchange: after initialization and at events (whenever the host asks: the arm
    /// has none of its own).
    EventMode,
    /// Model Exchange: while the host integrates the states.
    ContinuousTimeMode,
}

impl MachineState {
    pub const ALL: [MachineState; 7] = [
        MachineState::Instantiated,
        MachineState::InitializationMode,
        MachineState::StepMode,
        MachineState::Terminated,
        MachineState::Fatal,
        MachineState::EventMode,
        MachineState::ContinuousTimeMode,
    ];

    /// The interface type whose machine alone has this state; `None` for the shared ones.
    pub fn interface(self) -> Option<Interface> {
        match self {
            MachineState::StepMode => Some(Interface::CoSimulation),
            MachineState::EventMode | MachineState::ContinuousTimeMode => {
                Some(Interface::ModelExchange)
            }
            _ => None,
        }
    }

    pub const fn bit(self) -> u8 {
        1 << (self as u8)
    }

    /// The states an FMU state may be captured in and restored to (super state FMU State
    /// Setable).
    pub fn is_restorable(self) -> bool {
        FMU_STATE_CALLS & self.bit() != 0
    }

    pub(crate) fn code(self) -> u8 {
        self as u8
    }

    pub(crate) fn from_code(code: u8) -> Option<MachineState> {
        MachineState::ALL.into_iter().find(|s| s.code() == code)
    }
}

impl fmu_model::shared::MachineCode for MachineState {
    fn code(self) -> u8 {
        MachineState::code(self)
    }
    fn from_code(code: u8) -> Option<MachineState> {
        MachineState::from_code(code)
    }
    fn is_restorable(self) -> bool {
        MachineState::is_restorable(self)
    }
}

impl fmt::Display for MachineState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // The standard's names of the states.
        let name = match self {
            MachineState::Instantiated => "Instantiated",
            MachineState::InitializationMode => "Initialization Mode",
            MachineState::StepMode => "Step Mode",
            MachineState::Terminated => "Terminated",
            MachineState::Fatal => "fatal error",
            MachineState::EventMode => "Event Mode",
            MachineState::ContinuousTimeMode => "Continuous-Time Mode",
        };
        f.write_str(name)
    }
}

use MachineState as S;

const fn mask(states: &[MachineState]) -> u8 {
    let mut m = 0;
    let mut i = 0;
    while i < states.len() {
        m |= states[i].bit();
        i += 1;
    }
    m
}

/// Super state FMU State Setable: everywhere between instantiation and free, except after a
/// fatal error.
pub const FMU_STATE_SETABLE: u8 = mask(&[
    S::Instantiated,
    S::InitializationMode,
    S::StepMode,
    S::Terminated,
    S::EventMode,
    S::ContinuousTimeMode,
]);
pub const SET_DEBUG_LOGGING: u8 = FMU_STATE_SETABLE;
pub const RESET: u8 = FMU_STATE_SETABLE;
pub const FMU_STATE_CALLS: u8 = FMU_STATE_SETABLE;
pub const ENTER_INITIALIZATION_MODE: u8 = mask(&[S::Instantiated]);
pub const EXIT_INITIALIZATION_MODE: u8 = mask(&[S::InitializationMode]);
/// Super state Initialized: Step Mode, or Event and Continuous-Time Mode.
pub const TERMINATE: u8 = mask(&[S::StepMode, S::EventMode, S::ContinuousTimeMode]);
/// In Instantiated only start values may be read (the standard's table for the state: "Get
/// variable start values as defined in modelDescription.xml"), which is checked per
/// variable.
pub const GET_VALUES: u8 = FMU_STATE_SETABLE;
/// Which variable may be set in which of these states is checked per variable: in
/// Continuous-Time Mode only continuous inputs.
pub const SET_VALUES: u8 = mask(&[
    S::Instantiated,
    S::InitializationMode,
    S::StepMode,
    S::EventMode,
    S::ContinuousTimeMode,
]);
pub const DO_STEP: u8 = mask(&[S::StepMode]);
/// Legal in Step Mode and Terminated; refused there as a capability this FMU lacks
/// (`maxOutputDerivativeOrder="0"`).
pub const GET_OUTPUT_DERIVATIVES: u8 = mask(&[S::StepMode, S::Terminated]);
/// Legal in Initialization Mode, Event Mode, Continuous-Time Mode and Terminated (and Step
/// Mode for Co-Simulation); refused there as a capability this FMU lacks.
pub const PARTIAL_DERIVATIVES: u8 = mask(&[
    S::InitializationMode,
    S::StepMode,
    S::EventMode,
    S::ContinuousTimeMode,
    S::Terminated,
]);
pub const VARIABLE_DEPENDENCIES: u8 = FMU_STATE_SETABLE;
/// The functions of Co-Simulation's Event Mode (fmi3EnterStepMode, fmi3EvaluateDiscreteStates):
/// a Co-Simulation instance is never there, a Model Exchange one has no Step Mode to enter
/// and no `providesEvaluateDiscreteStates`.
pub const EVENT_MODE_ONLY: u8 = 0;
/// fmi3GetClock and fmi3SetClock: Event Mode (of Model Exchange here), where every value
/// reference is unknown, since the models have no clocks.
pub const CLOCK_VALUES: u8 = mask(&[S::EventMode]);

// Model Exchange only.
pub const ENTER_EVENT_MODE: u8 = mask(&[S::ContinuousTimeMode]);
pub const UPDATE_DISCRETE_STATES: u8 = mask(&[S::EventMode]);
pub const ENTER_CONTINUOUS_TIME_MODE: u8 = mask(&[S::EventMode]);
pub const COMPLETED_INTEGRATOR_STEP: u8 = mask(&[S::ContinuousTimeMode]);
pub const SET_TIME: u8 = mask(&[S::EventMode, S::ContinuousTimeMode]);
pub const SET_CONTINUOUS_STATES: u8 = mask(&[S::ContinuousTimeMode]);
/// fmi3GetContinuousStateDerivatives, fmi3GetEventIndicators, fmi3GetContinuousStates,
/// fmi3GetNominalsOfContinuousStates.
pub const EVALUATE_MODEL: u8 = mask(&[
    S::InitializationMode,
    S::EventMode,
    S::ContinuousTimeMode,
    S::Terminated,
]);
/// fmi3GetNumberOfContinuousStates and fmi3GetNumberOfEventIndicators: any state.
pub const GET_NUMBERS: u8 = FMU_STATE_SETABLE;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_bits_are_distinct() {
        let mut seen = 0u8;
        for s in MachineState::ALL {
            assert_eq!(MachineState::from_code(s.code()), Some(s));
            assert_eq!(seen & s.bit(), 0);
            seen |= s.bit();
        }
        assert_eq!(MachineState::from_code(MachineState::ALL.len() as u8), None);
    }

    #[test]
    fn only_step_mode_may_step_and_fatal_allows_nothing() {
        for s in MachineState::ALL {
            assert_eq!(DO_STEP & s.bit() != 0, s == MachineState::StepMode);
        }
        for m in [
            FMU_STATE_SETABLE,
            ENTER_INITIALIZATION_MODE,
            EXIT_INITIALIZATION_MODE,
            TERMINATE,
            GET_VALUES,
            SET_VALUES,
            DO_STEP,
            GET_OUTPUT_DERIVATIVES,
            PARTIAL_DERIVATIVES,
            CLOCK_VALUES,
            ENTER_EVENT_MODE,
            UPDATE_DISCRETE_STATES,
            ENTER_CONTINUOUS_TIME_MODE,
            COMPLETED_INTEGRATOR_STEP,
            SET_TIME,
            SET_CONTINUOUS_STATES,
            EVALUATE_MODEL,
            GET_NUMBERS,
        ] {
            assert_eq!(m & MachineState::Fatal.bit(), 0);
        }
        assert!(!MachineState::Fatal.is_restorable());
    }

    #[test]
    fn model_exchange_only_functions_stay_out_of_step_mode() {
        for m in [
            ENTER_EVENT_MODE,
            UPDATE_DISCRETE_STATES,
            ENTER_CONTINUOUS_TIME_MODE,
            COMPLETED_INTEGRATOR_STEP,
            SET_TIME,
            SET_CONTINUOUS_STATES,
            EVALUATE_MODEL,
        ] {
            assert_eq!(m & MachineState::StepMode.bit(), 0);
        }
        assert_eq!(DO_STEP & MachineState::ContinuousTimeMode.bit(), 0);
    }
}
